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
from hill_mj.engine import actuator
from hill_mj.physics.curves import (DEGROOTE_D2, DEGROOTE_SPEED_LIMIT, DeGrooteCurves, degroote_force_length, degroote_force_velocity,
                            degroote_force_velocity_inverse, degroote_passive, degroote_tendon_force, degroote_velocity)
from hill_mj.physics.params import ParameterError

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
    # (b11 as OpenSim adjusted it), written out here independently of hill_mj.physics.curves.
    np.testing.assert_allclose(degroote_force_length(l), _published_force_length(l), rtol=1e-14)


#: De Groote's FL constants (b1, b2, b3, b4) per term, b11 as OpenSim adjusted it: the supplement's table.
FL_TABLE = [(0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
            (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
            (0.1, 1.0, 0.5 * math.sqrt(0.5), 0.0)]


def _published_force_length(l) -> list[float]:
    """FL(l) = sum b1 exp(-(l - b2)² / (2 (b3 + b4 l)²)) over FL_TABLE, written out independently of hill_mj.physics.curves."""
    return [sum(b1 * math.exp(-((x - b2) ** 2) / (2.0 * (b3 + b4 * x) ** 2)) for b1, b2, b3, b4 in FL_TABLE)
            for x in np.atleast_1d(l)]


@pytest.mark.parametrize("scale", [1.0, 1.5, 3.0])
def test_the_width_scale_stretches_the_active_curve_about_its_peak(scale):
    l = LENGTHS
    np.testing.assert_allclose(degroote_force_length(1.0 + scale * (l - 1.0), scale), degroote_force_length(l),
                               rtol=1e-14, atol=1e-300)
    # and in closed form (OpenSim's FL(l; w) = FL(1 + (l - 1)/w)): the line above compares the function with
    # itself, and at w = 1 on identical inputs
    np.testing.assert_allclose(degroote_force_length(l, scale), _published_force_length(1.0 + (l - 1.0) / scale),
                               rtol=1e-13, atol=1e-300)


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


# --- the engines' scalar curves ---------------------------------------------------------------------

def _law(curves: DeGrooteCurves, dt: float = 1e-3) -> tuple:
    """The velocity-law constants of a degroote2016 muscle with ``curves`` (hill_mj.engine.actuator._build's law)."""
    spec = slider_spec(1)
    spec.option.timestep = dt
    p = hill_mj.HillParams.edl()
    lopt = 1.0 - p.Lse0_L0
    c = DeGrooteCurves(p.Vmax_L0_s / lopt, curves.passive_fiber_strain_at_one_norm_force, curves.active_force_width_scale,
                       curves.fiber_damping)
    hill_mj.add_muscle(spec, p, name="m", tendon="mtu0", activation=hill_mj.Activation(), curves="degroote2016",
                       degroote_curves=c, implicit=True)
    m = spec.compile()
    return actuator._build(m, mujoco.MjData(m))[0][1][-1]


@pytest.mark.parametrize("curves", OPENSIM_CURVES, ids=["defaults", "changed"])
def test_the_actuators_scalar_curves_are_the_numpy_curves(curves):
    law = _law(curves)
    fa, fc, i1, i3, c2 = law[17], law[18], law[19], law[20], law[21]
    for x in LENGTHS:
        assert actuator._degroote_force_length(x, i3) == pytest.approx(
            float(degroote_force_length(x, curves.active_force_width_scale)), rel=1e-14, abs=1e-300)
        assert (math.exp(fa * (x - 1.0)) - fc) * i1 == pytest.approx(
            float(degroote_passive(x, curves.passive_fiber_strain_at_one_norm_force)), rel=1e-13, abs=1e-16)
    # The engine's velocity is the shared scalar (curves.degroote_velocity_scaled) fed the law's c2: what
    # is checked here is that slot, by the force balance q FV(V) + beta V = f the velocity must solve.
    assert c2 == pytest.approx(curves.fiber_damping / -DEGROOTE_D2, rel=1e-15)
    for q in (0.2, 1.0) if curves.fiber_damping == 0.0 else (0.0, 0.2, 1.0):
        for f in np.linspace(-1.5, 2.5, 41) * (q if curves.fiber_damping == 0.0 else 1.0):
            V = actuator._degroote_velocity(f, q, c2)
            balance = q * float(degroote_force_velocity(V)) + curves.fiber_damping * V
            assert balance == pytest.approx(f, abs=1e-12 * max(1.0, abs(f), curves.fiber_damping * abs(V)))


# --- parameters --------------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, message", [
    ("max_contraction_velocity", 0.0, "max_contraction_velocity = 0.0 is not allowed: it must be positive"),
    ("passive_fiber_strain_at_one_norm_force", -0.1,
     "passive_fiber_strain_at_one_norm_force = -0.1 is not allowed: it must be positive"),
    ("active_force_width_scale", 0.9, "active_force_width_scale = 0.9 is not allowed: it must be at least 1"),
    ("fiber_damping", -0.01, "fiber_damping = -0.01 is not allowed: it must be zero or positive"),
    ("tendon_strain_at_one_norm_force", 0.0, "tendon_strain_at_one_norm_force = 0.0 is not allowed: it must be positive"),
    ("fiber_damping", math.nan, "fiber_damping = nan is not a finite number"),
    ("active_force_width_scale", True, "active_force_width_scale = True is not a finite number"),
])
def test_degroote_curves_refuse_bad_values(field, value, message):
    with pytest.raises(ParameterError, match=re.escape(f"DeGrooteCurves.{message}")):
        DeGrooteCurves(**{field: value})


EDL = hill_mj.ACTIVATION_PRESETS["edl"]


@pytest.mark.parametrize("options, message", [
    ({"curves": "degroote2016"}, "curves = 'degroote2016' needs implicit=True"),
    ({"curves": "degroote2016", "implicit": True, "eccentric_force_ratio": 1.8},
     "force_length_shape, eccentric_force_ratio and mujoco_curves do not apply to curves='degroote2016'"),
    ({"curves": "degroote2016", "implicit": True, "mujoco_curves": hill_mj.MuJoCoCurves()},
     "force_length_shape, eccentric_force_ratio and mujoco_curves do not apply to curves='degroote2016'"),
    ({"curves": "mujoco", "implicit": True, "degroote_curves": DeGrooteCurves()},
     "degroote_curves belongs to curves='degroote2016', not curves='mujoco'"),
    ({"curves": "degroote2016", "implicit": True, "degroote_curves": DeGrooteCurves()},  # vmax 10 Lopt/s
     "degroote_curves.max_contraction_velocity = 10.0 Lopt/s differs from params' Vmax"),
    ({"curves": "degroote2016", "implicit": True, "activation": hill_mj.Activation(0.01, 0.04, 0.1)},
     "activation.smoothing_width = 0.1 needs curves='mujoco'"),
    ({"curves": "DeGroote", "implicit": True}, "curves = 'DeGroote': choose one of hill, mujoco, degroote2016"),
])
def test_add_muscle_refuses_inconsistent_degroote_options(options, message):
    spec = slider_spec(1)
    options = {"activation": EDL, **options}
    with pytest.raises(ParameterError, match=re.escape(f"add_muscle('m'): {message}")):
        hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", **options)
    assert len(spec.actuators) == 0  # nothing half-added


@pytest.mark.parametrize("options, message", [
    ({"b_per_s": 5.0}, "b_per_s = 5.0 does not apply to curves='degroote2016'"),
    ({"force_length": True}, "force_length = True does not apply to curves='degroote2016'"),
    ({"mujoco_curves": hill_mj.MuJoCoCurves()}, "mujoco_curves = MuJoCoCurves("),
])
def test_attach_muscle_refuses_options_of_other_families(options, message):
    spec = slider_spec(1)
    with pytest.raises(ParameterError, match=re.escape(message)):
        hill_mj.attach_muscle(spec, name="m", tendon="mtu0", fiber="edl", max_force_N=1000.0, optimal_length_m=0.4,
                              tendon_slack_length_m=0.55, curves="degroote2016", **options)
    assert len(spec.actuators) == 0


def _attached(curves: DeGrooteCurves | None = None, dt: float = 1e-3, **options):
    spec = slider_spec(1)
    spec.option.timestep = dt
    hill_mj.attach_muscle(spec, name="m", tendon="mtu0", fiber="edl", max_force_N=1000.0, optimal_length_m=0.4,
                          tendon_slack_length_m=0.55, curves="degroote2016", degroote_curves=curves, **options)
    m = spec.compile()
    return m, hill_mj.muscle(m, "m")


def test_attached_curves_round_trip_through_the_compiled_model():
    c = DeGrooteCurves(12.0, 0.45, 1.3, 0.02, 0.06)
    m, mu = _attached(c)
    assert mu.curves == "degroote2016" and mu.implicit and mu.mujoco_curves is None
    for field in ("max_contraction_velocity", "passive_fiber_strain_at_one_norm_force", "active_force_width_scale",
                  "fiber_damping", "tendon_strain_at_one_norm_force"):  # the last: the linear tendon's strain at F0
        assert getattr(mu.degroote_curves, field) == pytest.approx(getattr(c, field), rel=1e-12), field
    assert m.actuator_gainprm[mu.actuator, 6] == 2.0
    # the health check's plateau: FV and the damping at the speed limit
    assert m.actuator_gainprm[mu.actuator, 1] == pytest.approx(
        float(degroote_force_velocity(DEGROOTE_SPEED_LIMIT)) + 0.02 * DEGROOTE_SPEED_LIMIT, rel=1e-12)


# --- a muscle's steady states against the force balance ------------------------------------------

@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("curves", [DeGrooteCurves(), DeGrooteCurves(10.0, 0.4, 1.5, 0.01)], ids=["defaults", "changed"])
@pytest.mark.parametrize("length_m", [0.93, 1.0, 1.08])
def test_isometric_tetanus_and_rest_settle_on_the_force_balance(engine, curves, length_m):
    # Held isometric at full excitation, the fibre comes to rest (V = 0: FV = 1, no damping force) where
    # the tendon's force is F0 (FL(l) + FP(l)); relaxed, where it is F0 FP(l).
    m, mu = _attached(curves, activation=None)
    d = mujoco.MjData(m)
    F0 = mu.max_force_N
    d.qpos[0] = length_m
    hill_mj.relax(m, d)
    with hill_mj.installed(engine):
        for _ in range(1500):
            mujoco.mj_step(m, d)
            d.qpos[0], d.qvel[0] = length_m, 0.0
    l = mu.ce_length(d) / mu.optimal_length_L0
    expected = F0 * (float(degroote_force_length(l, curves.active_force_width_scale))
                     + float(degroote_passive(l, curves.passive_fiber_strain_at_one_norm_force)))
    assert abs(mu.ce_velocity(d)) < 1e-9
    assert mu.force_N(d) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_relaxed_muscle_rests_on_its_passive_curve(engine):
    m, mu = _attached(DeGrooteCurves(10.0, 0.6, 1.0, 0.01))
    d = mujoco.MjData(m)
    for length_m in (0.95, 1.05, 1.12):
        d.qpos[0] = length_m
        hill_mj.relax(m, d)  # rest_shortening: the SE carries exactly the passive pull
        mujoco.mj_forward(m, d)
        l = mu.ce_length(d) / mu.optimal_length_L0
        assert mu.force_N(d) == pytest.approx(mu.max_force_N * float(degroote_passive(l, 0.6)), rel=1e-9)
        with hill_mj.installed(engine):  # and stays there: no excitation, no motion
            for _ in range(50):
                d.qpos[0], d.qvel[0] = length_m, 0.0
                mujoco.mj_step(m, d)
        assert mu.force_N(d) == pytest.approx(mu.max_force_N * float(degroote_passive(l, 0.6)), rel=1e-7)
        # Rest is a fixed point, so an engine that does nothing passes the line above: set off it, the fibre
        # 2e-3 L0 longer (the SE less stretched, FP higher), the engine's fibre (damped, A = 0) goes back onto
        # the passive curve within the 50 steps, where it was (the one rest at this length)
        rest_s = float(d.act[mu.ce_adr])
        d.act[mu.ce_adr] -= 2e-3
        with hill_mj.installed(engine):
            for _ in range(50):
                d.qpos[0], d.qvel[0] = length_m, 0.0
                mujoco.mj_step(m, d)
        l = mu.ce_length(d) / mu.optimal_length_L0
        assert mu.force_N(d) == pytest.approx(mu.max_force_N * float(degroote_passive(l, 0.6)), rel=1e-7)
        assert d.act[mu.ce_adr] == pytest.approx(rest_s, rel=0, abs=1e-9)


@pytest.mark.parametrize("eT", [0.033, 0.049, 0.1])
def test_the_tendon_curve_is_the_exponential_of_its_strain(eT):
    # FT = c1 exp(kT (lT - 1)) - c3 with kT = ln((1 + c3)/c1)/e_T: its slope at F0 is kT (1 + c3) = 1.2 kT
    # (43.9 F0 per unit strain at e_T = 0.049, 2.15x the linear tendon's 1/e_T through the same point).
    kT = math.log(1.2 / 0.2) / eT
    lT = np.linspace(0.97, 1.0 + 1.5 * eT, 61)
    np.testing.assert_allclose(degroote_tendon_force(lT, eT), 0.2 * np.exp(kT * (lT - 1.0)) - 0.2, rtol=1e-13, atol=1e-14)
    h = 1e-6
    slope = (float(degroote_tendon_force(1.0 + eT + h, eT)) - float(degroote_tendon_force(1.0 + eT - h, eT))) / (2 * h)
    assert slope == pytest.approx(1.2 * kT, rel=1e-7)
    if eT == 0.049:
        assert 1.2 * kT * eT == pytest.approx(2.15, abs=0.005)
