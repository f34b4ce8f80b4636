"""Nonlinear tendons (``tendon_curve="degroote2016"``, ``"thelen2003"``): the force slot z in act = [(A,) H, s, z].

MuJoCo's force is -F z (gain -F, no bias); the backward-Euler update writes act_dot[z] = (P_T(e + x) - z)/dt,
so that with actearly the force is P_T at the step's end, whatever z was. Checked here against closed forms
(the equilibrium balance, the curve's two points), an independent solver (scipy's Radau on the same ODE,
written out with hill_mj.physics.curves' published curves, converging first order in dt), mj_forward's
idempotence, reset and the numeric's round trip; the engines against each other in tests/test_fast.py and
tests/test_warp.py, and against OpenSim 4.6 in tests/test_opensim_forward.py.
"""

from __future__ import annotations

import dataclasses
import math
import re

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hill_mj
from hill_mj.physics.curves import (degroote_force_length, degroote_force_velocity, degroote_force_velocity_inverse,
                            degroote_passive, degroote_tendon_force, thelen_force_length, thelen_passive, thelen_tendon_force)
from hill_mj.physics.params import ParameterError

from conftest import slider_spec

E_T = 0.049  # De Groote's (OpenSim's) default tendon strain at F0
EDL = hill_mj.HillParams.edl()
#: The EDL preset with a tendon of OpenSim's default strain at F0 (alpha = P0 / (e_T Lse0)).
PARAMS = dataclasses.replace(EDL, alpha_mN_mm2_per_L0=EDL.P0_mN_mm2 / (E_T * EDL.Lse0_L0))
LOPT = 1.0 - PARAMS.Lse0_L0  # the fibre's optimal length, L0 (the CE's reference length)


def _model(dt: float = 1e-3, integrator: str = "Euler", **options) -> mujoco.MjModel:
    spec = slider_spec(1, integrator)
    spec.option.timestep = dt
    kw = dict(curves="degroote2016", implicit=True, tendon_curve="degroote2016", activation=hill_mj.Activation(0.01, 0.04))
    kw.update(options)
    hill_mj.add_muscle(spec, PARAMS, name="m", tendon="mtu0", **kw)
    return spec.compile()


def _tendon_stress(stretch_L0: float) -> float:
    """De Groote's tendon stress, mN/mm², at SE stretch Lse - Lse0 (L0), tension only (hill_mj.physics.curves)."""
    return max(PARAMS.P0_mN_mm2 * float(degroote_tendon_force(1.0 + stretch_L0 / PARAMS.Lse0_L0, E_T)), 0.0)


def _fibre_stress(mu, x: float, shortening_rate_L0_s: float, activation: float) -> float:
    """De Groote's fibre stress, mN/mm², P0 (A FL(l) FV(V) + FP(l)) at CE state x (l = (Lce_ref - x)/Lopt)
    shortening at ``shortening_rate_L0_s`` (V = -rate / Vmax, lengthening positive; no fibre damping), from
    hill_mj.physics.curves: what the backward-Euler step's end must balance against P_T."""
    l_fibre = (mu.ce_length_ref_L0 - x) / LOPT
    V = -shortening_rate_L0_s / PARAMS.Vmax_L0_s
    return PARAMS.P0_mN_mm2 * (activation * float(degroote_force_length(l_fibre)) * float(degroote_force_velocity(V))
                               + float(degroote_passive(l_fibre)))


def test_the_layout_is_a_force_slot_after_the_ce_state():
    m = _model()
    mu = hill_mj.muscle(m, "m")
    assert mu.tendon_curve == "degroote2016" and m.na == 4 and m.actuator_actnum[0] == 4
    assert (mu.activation_adr, mu.heat_adr, mu.ce_adr, mu.force_adr) == (0, 1, 2, 3)
    assert m.actuator_biastype[0] == mujoco.mjtBias.mjBIAS_NONE and m.actuator_gainprm[0, 0] == -mu.force_scale_N
    # the curve passes through slack (0) and (e_T Lse0, P0), as the linear tendon of the same alpha does
    assert mu.tendon_stress(0.0) == 0.0 and mu.tendon_stress(-0.01) == 0.0
    assert mu.tendon_stress(E_T * PARAMS.Lse0_L0) == pytest.approx(PARAMS.P0_mN_mm2, rel=1e-12)
    linear = hill_mj.muscle(_model(tendon_curve="linear"), "m")
    assert linear.tendon_curve == "linear" and linear.force_adr == -1 and linear.ce_adr == 2


@pytest.mark.parametrize("activation", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("length", [0.96, 1.0, 1.04])
def test_equilibrium_balances_de_grootes_tendon_against_the_fibre_in_closed_form(activation, length):
    """At equilibrium P_T(L - L_ref + s) = P0 (A FL(l) + FP(l)), l = (Lce_ref - s)/Lopt (no fibre damping,
    v = 0), within 1e-9 P0; the force slot holds P_T, and MuJoCo applies -F P_T."""
    m = _model()
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "m")
    d.qpos[0] = length
    hill_mj.equilibrate(m, d, activation=activation)
    s = float(d.act[mu.ce_adr])
    l_fibre = (mu.ce_length_ref_L0 - s) / LOPT
    fibre = PARAMS.P0_mN_mm2 * (activation * float(degroote_force_length(l_fibre)) + float(degroote_passive(l_fibre)))
    tendon = _tendon_stress(length - mu.length_ref_L0 + s)
    assert tendon == pytest.approx(fibre, abs=1e-9 * PARAMS.P0_mN_mm2)
    assert d.act[mu.force_adr] == pytest.approx(tendon, abs=1e-12 * PARAMS.P0_mN_mm2)
    with hill_mj.installed():
        mujoco.mj_forward(m, d)
    assert mu.force(d) == pytest.approx(tendon, abs=1e-9 * PARAMS.P0_mN_mm2)
    assert tendon > 0.0


#: The EDL preset with a tendon of Thelen's (OpenSim's) default FmaxTendonStrain 0.04 and Af = a/P0.
THELEN_E_T = 0.04
THELEN_PARAMS = dataclasses.replace(EDL, alpha_mN_mm2_per_L0=EDL.P0_mN_mm2 / (THELEN_E_T * EDL.Lse0_L0))


@pytest.mark.parametrize("activation", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("length", [0.97, 1.0, 1.03])
def test_thelens_tendon_balances_the_fibre_at_equilibrium_in_closed_form(activation, length):
    """tendon_curve="thelen2003" (toe and line, hill_mj.physics.curves.thelen_tendon_force): at equilibrium
    P_T = P0 (a FL(l) + FP(l)) with a = max(A, minimum_activation) (OpenSim's defaults), within 1e-9 P0; the
    force slot holds P_T, and the line meets (e_T, P0) as the linear tendon does."""
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, THELEN_PARAMS, name="m", tendon="mtu0", curves="thelen2003", implicit=True,
                       tendon_curve="thelen2003", activation=hill_mj.Activation(0.01, 0.04))
    m = spec.compile()
    mu = hill_mj.muscle(m, "m")
    c = mu.thelen_curves
    assert mu.tendon_curve == "thelen2003" and mu.force_adr == 3
    assert mu.tendon_stress(THELEN_E_T * EDL.Lse0_L0) == pytest.approx(EDL.P0_mN_mm2, rel=1e-12)
    d = mujoco.MjData(m)
    d.qpos[0] = length
    hill_mj.equilibrate(m, d, activation=activation)
    s = float(d.act[mu.ce_adr])
    l_fibre = (mu.ce_length_ref_L0 - s) / mu.optimal_length_L0
    a = max(activation, c.minimum_activation)
    fibre = EDL.P0_mN_mm2 * (a * float(thelen_force_length(l_fibre, c.KshapeActive))
                             + float(thelen_passive(l_fibre, c.KshapePassive, c.FmaxMuscleStrain)))
    tendon = EDL.P0_mN_mm2 * float(thelen_tendon_force(1.0 + (length - mu.length_ref_L0 + s) / EDL.Lse0_L0,
                                                       THELEN_E_T))
    assert tendon == pytest.approx(fibre, abs=1e-9 * EDL.P0_mN_mm2) and tendon > 0.0
    assert d.act[mu.force_adr] == pytest.approx(tendon, abs=1e-12 * EDL.P0_mN_mm2)
    with hill_mj.installed():
        mujoco.mj_forward(m, d)
    assert mu.force(d) == pytest.approx(tendon, abs=1e-9 * EDL.P0_mN_mm2)


def test_relax_puts_the_force_slot_at_the_rest_stress():
    m = _model()
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "m")
    d.qpos[0] = 1.03
    hill_mj.relax(m, d)
    s = float(d.act[mu.ce_adr])
    l_fibre = (mu.ce_length_ref_L0 - s) / LOPT
    rest = _tendon_stress(1.03 - mu.length_ref_L0 + s)
    assert rest == pytest.approx(PARAMS.P0_mN_mm2 * float(degroote_passive(l_fibre)), abs=1e-9 * PARAMS.P0_mN_mm2)
    assert d.act[mu.force_adr] == pytest.approx(rest, abs=1e-12 * PARAMS.P0_mN_mm2) and d.act[mu.activation_adr] == 0.0


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_mj_forward_is_idempotent_and_applies_the_tendon_stress_at_the_steps_end(engine):
    """From an arbitrary state (z not P_T): mj_forward twice gives the same act_dot and force, leaves act
    alone, and MuJoCo's force is -F P_T(e + s + dt v), the stress at the backward-Euler step's end."""
    m = _model()
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "m")
    d.qpos[0], d.qvel[0], d.ctrl[0] = 1.01, -0.3, 0.8
    d.act[:] = [0.6, 2.0, 0.01, 55.0]
    before = d.act.copy()
    with hill_mj.installed(engine):
        mujoco.mj_forward(m, d)
        first = (d.act_dot.copy(), d.actuator_force.copy())
        mujoco.mj_forward(m, d)
    assert np.array_equal(d.act, before)
    assert np.array_equal(d.act_dot, first[0]) and np.array_equal(d.actuator_force, first[1])
    x = before[mu.ce_adr] + m.opt.timestep * d.act_dot[mu.ce_adr]
    P = _tendon_stress(1.01 - mu.length_ref_L0 + x)
    assert P > 0.2 * PARAMS.P0_mN_mm2
    assert mu.force(d) == pytest.approx(P, rel=1e-12)
    assert d.act_dot[mu.force_adr] == pytest.approx((P - 55.0) / m.opt.timestep, rel=1e-9)
    # x is the backward-Euler step's end: there the fibre, at the step-start activation 0.6 and the step's
    # velocity act_dot[s], carries P_T (the checks above hold for any act_dot[s]; this one does not)
    assert P == pytest.approx(_fibre_stress(mu, x, d.act_dot[mu.ce_adr], 0.6), abs=1e-8 * PARAMS.P0_mN_mm2)


def test_after_a_reset_the_force_is_the_tendons_not_the_zeroed_slot():
    m = _model(activation=None)  # fully active throughout: the fibre holds the stretched tendon
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "m")
    d.qpos[0] = 1.02  # the SE stretched by 0.02 L0 at reset's s = 0 (beyond slack: L_ref is the rest length)
    mujoco.mj_resetData(m, d)
    d.qpos[0] = 1.02
    with hill_mj.installed():
        mujoco.mj_forward(m, d)
    assert d.act[mu.force_adr] == 0.0
    x = m.opt.timestep * d.act_dot[mu.ce_adr]
    assert mu.force(d) == pytest.approx(_tendon_stress(1.02 - mu.length_ref_L0 + x), rel=1e-12)
    assert mu.force(d) > 0.5 * PARAMS.P0_mN_mm2
    # and the fully active fibre at the step's end balances it (closed form; the line above holds for any act_dot)
    assert mu.force(d) == pytest.approx(_fibre_stress(mu, x, d.act_dot[mu.ce_adr], 1.0), abs=1e-8 * PARAMS.P0_mN_mm2)


def _hill_sine(dt: float, duration: float):
    """hill_mj's run on an MTU sinusoid L = 1 + 0.02 sin(2 pi 3 t) L0 at full activation (no activation
    dynamics), from equilibrium: (times s, the SE stress at each step's end, P_T of the CE state s then and
    the MTU length L(t) then)."""
    m = _model(dt, activation=None)
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "m")
    w = 2.0 * math.pi * 3.0

    def clamp(t):
        d.qpos[0], d.qvel[0] = 1.0 + 0.02 * math.sin(w * t), 0.02 * w * math.cos(w * t)

    clamp(0.0)
    hill_mj.equilibrate(m, d, moving=True)
    n = round(duration / dt)
    out = np.empty(n)
    with hill_mj.installed():
        for k in range(n):
            clamp(k * dt)
            mujoco.mj_step(m, d)
            # the state at the step's end: the CE state s then, with the MTU where L(t) puts it then
            out[k] = _tendon_stress(1.0 + 0.02 * math.sin(w * (k + 1) * dt) - mu.length_ref_L0 + d.act[mu.ce_adr])
    return (np.arange(n) + 1) * dt, out, mu, float(d.act[mu.ce_adr])


def _radau_sine(mu, times: np.ndarray) -> np.ndarray:
    """The same muscle's ODE by scipy (Radau, rtol 1e-11), written out with hill_mj.physics.curves: the fibre
    length l (Lopt) with dl/dt = vmax FV^-1((P_T/P0 - FP(l)) / FL(l)) (lengthening positive, vmax in
    Lopt/s, no fibre damping), P_T De Groote's at the SE stretch L(t) - Lse0 - l Lopt, from the fibre
    length of the static equilibrium at t = 0 with the MTU moving (found here by brentq on the same
    balance): the SE stress at ``times``."""
    from scipy.optimize import brentq

    w = 2.0 * math.pi * 3.0
    vmax = PARAMS.Vmax_L0_s / LOPT

    def stress(t, l):
        return _tendon_stress(1.0 + 0.02 * math.sin(w * t) - PARAMS.Lse0_L0 - l * LOPT)

    def rate(t, l):  # (Radau's trial states may reach fibre forces whose FV^-1 overflows: inf, rejected)
        f = (stress(t, l) / PARAMS.P0_mN_mm2 - float(degroote_passive(l))) / float(degroote_force_length(l))
        with np.errstate(over="ignore"):
            return vmax * float(degroote_force_velocity_inverse(f))

    # equilibrium moving: the fibre lengthens with the MTU, dl/dt = dL/dt / Lopt = 0.02 w / Lopt at t = 0
    l0 = brentq(lambda l: rate(0.0, l) - 0.02 * w / LOPT, 0.5, 1.5, xtol=1e-14)
    sol = solve_ivp(lambda t, y: [rate(t, y[0])], (0.0, times[-1]), [l0], method="Radau", t_eval=times,
                    rtol=1e-11, atol=1e-13, max_step=1e-3)
    assert sol.success, sol.message
    return np.array([stress(t, l) for t, l in zip(sol.t, sol.y[0])])


def test_a_sinusoid_converges_to_scipys_solution_of_the_same_ode_at_first_order():
    """hill_mj's backward-Euler run against Radau on the ODE written out with the published curves:
    the force error halves with the step (first order: ratios 1.8-2.2, measured 2.02 and 2.01), so hill_mj
    converges to that solution; measured 6.2 % P0 at 1 ms, 3.1 % at 0.5 ms, 1.5 % at 0.25 ms. (This tendon,
    Lse0 = 0.43 Lopt at e_T = 0.049, is 4.7x stiffer against its fibre than tests/test_opensim_forward.py's,
    Lse0 = 2 Lopt, whose sinusoid at 1 ms is 1.2 % F0 from OpenSim: the step error scales with it.)"""
    errors = []
    for dt in (1e-3, 5e-4, 2.5e-4):  # (prints the measured errors with -s)
        t, f, mu, _ = _hill_sine(dt, 0.3)
        ref = _radau_sine(mu, t)
        errors.append(np.max(np.abs(f - ref)) / PARAMS.P0_mN_mm2)
    print("max |hill_mj - Radau| / P0 at 1, 0.5, 0.25 ms:", errors)
    assert np.ptp(ref) > 0.3 * PARAMS.P0_mN_mm2  # the force swung
    assert 1.8 < errors[0] / errors[1] < 2.2 and 1.8 < errors[1] / errors[2] < 2.2, errors
    assert errors[2] < 0.02, errors


def test_the_numeric_round_trips_and_older_versions_load_as_linear():
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, PARAMS, name="m", tendon="mtu0", curves="degroote2016", implicit=True,
                       tendon_curve="degroote2016")
    m = mujoco.MjModel.from_xml_string(spec.to_xml())
    assert hill_mj.muscle(m, "m").tendon_curve == "degroote2016"
    # a version-7 numeric (no tendon_curve) of a linear muscle loads as linear
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, PARAMS, name="m", tendon="mtu0", curves="degroote2016", implicit=True)
    numeric = spec.numeric("hill_mj/m")
    data = list(numeric.data)
    assert data[0] == 8.0 and data[-1] == 0.0 and len(data) == 1 + len(hill_mj.engine.model.NUMERIC_FIELDS)
    numeric.data = [7.0, *data[1:-1]]
    mu = hill_mj.muscle(spec.compile(), "m")
    assert mu.tendon_curve == "linear" and mu.force_adr == -1


def test_bad_tendon_curves_are_refused_with_the_parameter_named():
    with pytest.raises(ParameterError, match=r"tendon_curve = 'exponential': choose one of linear, degroote2016, "
                                             r"thelen2003"):
        _model(tendon_curve="exponential")
    for curves, extra in (("mujoco", {}), ("hill", {}), ("thelen2003", {})):
        with pytest.raises(ParameterError, match=rf"tendon_curve = 'degroote2016' needs curves='degroote2016', not "
                                                 rf"curves='{curves}'"):
            _model(curves=curves, **extra)
    with pytest.raises(ParameterError, match=r"tendon_curve = 'thelen2003' needs curves='thelen2003', not "
                                             r"curves='degroote2016'"):
        _model(tendon_curve="thelen2003")
    with pytest.raises(ParameterError, match=re.escape("add_muscle('m'): curves = 'degroote2016' needs implicit=True")):
        _model(implicit=False)
