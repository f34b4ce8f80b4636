"""The degroote2016 curve family: De Groote et al. (2016)'s published equations at their defining
points, OpenSim's own DeGrooteFregly2016Muscle curves (to 1e-12), the velocity law's inverse, the
engines' scalar curves, parameter checks, and a muscle's steady states against the force balance."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj import actuator
from hill_mj.curves import (DEGROOTE_SPEED_LIMIT, DeGrooteCurves, degroote_force_length, degroote_force_velocity,
                            degroote_force_velocity_inverse, degroote_passive, degroote_tendon_force, degroote_velocity)
from hill_mj.params import ParameterError

from conftest import slider_spec

LENGTHS = np.linspace(0.2, 1.8, 161)  # OpenSim's fibre-length domain, Lopt
VELOCITIES = np.linspace(-1.0, 1.0, 81)  # its force-velocity domain, vmax Lopt/s


# --- the published equations at their defining points ----------------------------------------------

def test_the_curves_pass_through_their_defining_points():
    # OpenSim's constants make FL(1) = 1, FV(-1) = 0, FV(0) = 1; the passive curve is 0 at 0.2 Lopt and
    # 1 at 1 + e0; the tendon curve is 0 at its slack length and 1 at 1 + e_T.
    assert float(degroote_force_length(1.0)) == pytest.approx(1.0, abs=1e-12)
    assert float(degroote_force_velocity(-1.0)) == pytest.approx(0.0, abs=1e-12)
    assert float(degroote_force_velocity(0.0)) == pytest.approx(1.0, abs=1e-12)
    for e0 in (0.3, 0.6, 1.0):
        assert float(degroote_passive(0.2, e0)) == pytest.approx(0.0, abs=1e-15)
        assert float(degroote_passive(1.0 + e0, e0)) == pytest.approx(1.0, abs=1e-12)
    for eT in (0.033, 0.049, 0.1):
        assert float(degroote_tendon_force(1.0, eT)) == pytest.approx(0.0, abs=1e-15)
        assert float(degroote_tendon_force(1.0 + eT, eT)) == pytest.approx(1.0, abs=1e-12)


def test_the_closed_forms_of_the_published_equations():
    # FV(V) = d1 asinh(d2 V + d3) + d4 (the log form is asinh); FP is exponential: FP + offset/denom
    # doubles every e0 ln2 / kPE of stretch; FL is a sum of three Gaussian-like terms, the third
    # exactly 0.1 exp(-4 (l - 1)²) (b33 = 0.5 sqrt(0.5)).
    V = VELOCITIES
    np.testing.assert_allclose(degroote_force_velocity(V), -0.3211346127989808 * np.arcsinh(-8.149 * V - 0.374)
                               + 0.8825327733249912, rtol=0, atol=1e-14)
    e0 = 0.6
    offset = math.exp(4.0 * (0.2 - 1.0) / e0) / (math.exp(4.0) - math.exp(4.0 * (0.2 - 1.0) / e0))
    l = LENGTHS
    np.testing.assert_allclose(degroote_passive(l + e0 * math.log(2) / 4.0, e0) + offset,
                               2.0 * (degroote_passive(l, e0) + offset), rtol=1e-12)
    # FL: the supplement's three Gaussian-like terms b1 exp(-(l - b2)² / (2 (b3 + b4 l)²)), its constants
    # (b11 as OpenSim adjusted it), written out here independently of hill_mj.curves.
    table = [(0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
             (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
             (0.1, 1.0, 0.5 * math.sqrt(0.5), 0.0)]
    expected = [sum(b1 * math.exp(-((x - b2) ** 2) / (2.0 * (b3 + b4 * x) ** 2)) for b1, b2, b3, b4 in table) for x in l]
    np.testing.assert_allclose(degroote_force_length(l), expected, rtol=1e-14)


@pytest.mark.parametrize("scale", [1.0, 1.5, 3.0])
def test_the_width_scale_stretches_the_active_curve_about_its_peak(scale):
    l = LENGTHS
    np.testing.assert_allclose(degroote_force_length(1.0 + scale * (l - 1.0), scale), degroote_force_length(l),
                               rtol=1e-14, atol=1e-300)


def test_the_force_velocity_inverse_inverts_it():
    np.testing.assert_allclose(degroote_force_velocity_inverse(degroote_force_velocity(VELOCITIES)), VELOCITIES,
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("q", [0.0, 1e-6, 0.3, 1.0])
@pytest.mark.parametrize("beta", [0.0, 1e-4, 0.01, 0.1])
def test_degroote_velocity_solves_the_force_balance(q, beta):
    # q FV(V) + beta V = f, for tendon forces from a slack-ish fibre to far beyond the lengthening plateau.
    if q == 0.0 and beta == 0.0:  # no defined velocity: +/- inf (the engines cap it), 0 at f = 0
        assert degroote_velocity(0.5, q, beta) == math.inf and degroote_velocity(-0.5, q, beta) == -math.inf
        assert degroote_velocity(0.0, q, beta) == 0.0
        return
    solved = 0
    for f in np.linspace(-2.0, 3.0, 101) * (q if beta == 0.0 else 1.0):  # (undamped: forces of the fibre's size)
        V = degroote_velocity(f, q, beta)
        if abs(V) >= 1e6:  # |w| at DEGROOTE_W_MAX: beyond any speed the engines allow (1000 vmax)
            assert abs(V) > 1e3 * DEGROOTE_SPEED_LIMIT
            continue
        solved += 1
        fv = float(degroote_force_velocity(V))
        scale = max(1.0, abs(f), q * abs(fv), beta * abs(V))
        assert q * fv + beta * V - f == pytest.approx(0.0, abs=1e-12 * scale), (f, V)
    assert solved > 50
    if beta == 0.0:  # the closed-form inverse
        f = np.linspace(0.05, 1.5, 30) * q
        np.testing.assert_allclose([degroote_velocity(x, q, 0.0) for x in f], degroote_force_velocity_inverse(f / q),
                                   rtol=1e-12, atol=1e-12)


# --- OpenSim's own curves ---------------------------------------------------------------------------

def _opensim_muscle(osim, curves: DeGrooteCurves):
    osim.Logger.removeFileSink()  # OpenSim would write opensim.log into the working directory
    osim.Logger.setLevelString("warn")
    m = osim.DeGrooteFregly2016Muscle()
    m.setName("m")
    m.set_max_contraction_velocity(curves.max_contraction_velocity)
    m.set_passive_fiber_strain_at_one_norm_force(curves.passive_fiber_strain_at_one_norm_force)
    m.set_active_force_width_scale(curves.active_force_width_scale)
    m.set_fiber_damping(curves.fiber_damping)
    m.set_tendon_strain_at_one_norm_force(curves.tendon_strain_at_one_norm_force)
    m.finalizeFromProperties()
    return m


OPENSIM_CURVES = [DeGrooteCurves(), DeGrooteCurves(passive_fiber_strain_at_one_norm_force=0.4,
                                                   active_force_width_scale=1.7, fiber_damping=0.01,
                                                   tendon_strain_at_one_norm_force=0.033)]


@pytest.mark.opensim
@pytest.mark.parametrize("curves", OPENSIM_CURVES, ids=["defaults", "changed"])
def test_the_curves_are_opensims_own(curves):
    osim = pytest.importorskip("opensim")
    m = _opensim_muscle(osim, curves)
    M = osim.DeGrooteFregly2016Muscle
    ours = {
        "active force-length": (degroote_force_length(LENGTHS, curves.active_force_width_scale),
                                [m.calcActiveForceLengthMultiplier(x) for x in LENGTHS]),
        "passive": (degroote_passive(LENGTHS, curves.passive_fiber_strain_at_one_norm_force),
                    [m.calcPassiveForceMultiplier(x) for x in LENGTHS]),
        "force-velocity": (degroote_force_velocity(VELOCITIES), [M.calcForceVelocityMultiplier(v) for v in VELOCITIES]),
        "force-velocity inverse": (degroote_force_velocity_inverse(np.linspace(0.0, 1.7, 35)),
                                   [M.calcForceVelocityInverseCurve(f) for f in np.linspace(0.0, 1.7, 35)]),
        "tendon": (degroote_tendon_force(np.linspace(0.98, 1.08, 41), curves.tendon_strain_at_one_norm_force),
                   [m.calcTendonForceMultiplier(x) for x in np.linspace(0.98, 1.08, 41)]),
    }
    for name, (hill, opensim) in ours.items():
        np.testing.assert_allclose(hill, opensim, rtol=0, atol=1e-12, err_msg=name)


@pytest.mark.opensim
def test_the_defaults_are_opensims():
    osim = pytest.importorskip("opensim")
    m = osim.DeGrooteFregly2016Muscle()
    c = DeGrooteCurves()
    assert (c.max_contraction_velocity, c.passive_fiber_strain_at_one_norm_force, c.active_force_width_scale,
            c.fiber_damping, c.tendon_strain_at_one_norm_force) == (
        m.get_max_contraction_velocity(), m.get_passive_fiber_strain_at_one_norm_force(),
        m.get_active_force_width_scale(), m.get_fiber_damping(), m.get_tendon_strain_at_one_norm_force())
