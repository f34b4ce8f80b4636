"""Pennation (hill_mj.physics.pennation): the constant-thickness geometry, and pennated De Groote and Thelen fibres
in the engines, against closed forms, an energy balance and an independent solver on the fibre length."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hill_mj
from hill_mj.engine import actuator
from hill_mj.engine.actuator import ce_velocity, velocity_law
from hill_mj.physics.curves import (THELEN_SPEED_LIMIT, DeGrooteCurves, ThelenCurves, degroote_force_length,
                            degroote_force_velocity, degroote_force_velocity_inverse, degroote_passive,
                            thelen_force_length, thelen_force_velocity, thelen_passive, thelen_velocity)
from hill_mj.engine.model import NUMERIC_FIELDS, NUMERIC_PREFIX, ModelError
from hill_mj.physics.params import ParameterError
from hill_mj.physics.pennation import (MAX_PENNATION_ANGLE_RAD, MIN_PENNATION_COS, fibre_geometry, fibre_length,
                               fibre_width, pennation_angle, projected_length)
from conftest import slider_spec

#: Pennation angles at optimal fibre length, rad: OpenSim models' range (0.2-0.5 rad).
ANGLES = (0.2, 0.35, 0.5)
EDL = hill_mj.HillParams.edl()
LOPT = 0.7  # the slider rig's optimal (and reference projected) fibre length, L0: L_ref 1 - Lse0 0.3


# --- the geometry ------------------------------------------------------------------------------------

@pytest.mark.parametrize("alpha_opt", ANGLES)
def test_the_thickness_stays_constant_and_the_fibre_projects_onto_the_tendon(alpha_opt):
    h = fibre_width(LOPT, alpha_opt)
    assert h == LOPT * math.sin(alpha_opt)
    lm, cos = fibre_geometry(LOPT * math.cos(alpha_opt), h)  # the optimal fibre: its angle is alpha_opt
    assert lm == pytest.approx(LOPT, rel=1e-15) and math.acos(cos) == pytest.approx(alpha_opt, rel=1e-13)
    for lp in np.linspace(0.2, 1.5, 27) * LOPT:
        lm, cos = fibre_geometry(lp, h)
        sin = math.sqrt(1.0 - cos * cos)
        assert lm * sin == pytest.approx(h, rel=1e-12)  # h = l_M sin(alpha): constant
        assert lm * cos == pytest.approx(lp, rel=1e-15)  # l_p = l_M cos(alpha)
        assert projected_length(lm, h) == pytest.approx(lp, rel=1e-14)
        assert math.sin(pennation_angle(lp, h)) * fibre_length(lp, h) == pytest.approx(h, rel=1e-12)
        # the velocity relation: dl_M/dl_p = cos(alpha), so v_p = v_M / cos(alpha)
        d = 1e-6 * lp
        slope = (fibre_length(lp + d, h) - fibre_length(lp - d, h)) / (2 * d)
        assert slope == pytest.approx(cos, rel=1e-8)


def test_the_angle_is_bounded_at_acos_0_1_and_no_pennation_is_the_identity():
    h = fibre_width(LOPT, 0.5)
    for lp in (0.1 * h, 0.0, -0.3):  # shorter than h cot(acos(0.1)) = 0.1005 h
        lm, cos = fibre_geometry(lp, h)
        assert cos == pytest.approx(MIN_PENNATION_COS, rel=1e-15)
        assert lm == pytest.approx(h / math.sin(MAX_PENNATION_ANGLE_RAD), rel=1e-15)
    assert MAX_PENNATION_ANGLE_RAD == math.acos(0.1)
    assert fibre_width(LOPT, 0.0) == 0.0 and fibre_length(0.63, 0.0) == 0.63 and pennation_angle(0.63, 0.0) == 0.0


# --- a pennated muscle on the slider rig -------------------------------------------------------------

def pennated_model(alpha_opt: float, *, integrator: str = "Euler", timestep: float = 0.001,
                   curves: str = "degroote2016", **options):
    spec = slider_spec(1, integrator)
    spec.option.timestep = timestep
    options.setdefault("activation", hill_mj.Activation())
    hill_mj.add_muscle(spec, EDL, name="m", tendon="mtu0", curves=curves, implicit=True,
                       pennation_angle_rad=alpha_opt, **options)
    return spec.compile()


def fibre_law_force(l_M: float, V: float, A: float, curves: DeGrooteCurves) -> float:
    """The fibre force F_M / P0 of De Groote's curves at normalised fibre length and lengthening velocity."""
    return (A * float(degroote_force_length(l_M, curves.active_force_width_scale)) * float(degroote_force_velocity(V))
            + float(degroote_passive(l_M, curves.passive_fiber_strain_at_one_norm_force)) + curves.fiber_damping * V)


@pytest.mark.parametrize("alpha_opt", ANGLES)
@pytest.mark.parametrize("activation", [1.0, 0.5])
def test_the_equilibrium_tendon_force_is_the_fibre_force_times_cos_alpha(engine, alpha_opt, activation):
    m = pennated_model(alpha_opt)
    mu = hill_mj.muscle(m, "m")
    curves, h = mu.degroote_curves, LOPT * math.sin(alpha_opt)
    for L in (0.86, 0.98, 1.1):  # fibres from about 0.8 to 1.3 Lopt
        d = mujoco.MjData(m)
        d.qpos[0] = L
        hill_mj.equilibrate(m, d, activation=activation)
        with hill_mj.installed(engine):
            mujoco.mj_forward(m, d)
        l_p = mu.ce_length_ref_L0 - d.act[mu.ce_adr]
        l_M = math.sqrt(l_p**2 + h**2)
        cos = l_p / l_M
        P = mu.force(d)
        assert P == pytest.approx(EDL.P0_mN_mm2 * fibre_law_force(l_M / LOPT, 0.0, activation, curves) * cos,
                                  abs=1e-9 * EDL.P0_mN_mm2)
        assert abs(d.act_dot[mu.ce_adr]) < 1e-6  # at rest
        assert mu.fibre_length(d) == pytest.approx(l_M, rel=1e-15)
        assert mu.pennation_rad(d) == pytest.approx(math.asin(h / l_M), rel=1e-12)
        assert mu.fibre_length(d) > mu.ce_length(d)


@pytest.mark.parametrize("alpha_opt", ANGLES)
def test_the_velocity_law_gives_the_projection_the_fibre_velocity_over_cos_alpha(alpha_opt):
    m = pennated_model(alpha_opt)
    mu = hill_mj.muscle(m, "m")
    law = velocity_law(m.actuator_dynprm[mu.actuator], m.actuator_gainprm[mu.actuator])
    h, vmax = LOPT * math.sin(alpha_opt), EDL.Vmax_L0_s
    rng = np.random.default_rng(3)
    for _ in range(40):
        x, A = rng.uniform(-0.25, 0.2), rng.uniform(0.3, 1.0)  # fibres 0.75-1.3 Lopt along the tendon
        l_p = mu.ce_length_ref_L0 - x
        l_M, cos = math.hypot(l_p, h), l_p / math.hypot(l_p, h)
        l = l_M / LOPT
        q = A * float(degroote_force_length(l))
        F_M = rng.uniform(0.1, 1.6) * q * EDL.P0_mN_mm2 + EDL.P0_mN_mm2 * float(degroote_passive(l))  # fibre stress
        e = F_M * cos / EDL.alpha_mN_mm2_per_L0 - x  # the MTU length giving that tendon stress P = F_M cos
        V = float(degroote_force_velocity_inverse((F_M / EDL.P0_mN_mm2 - float(degroote_passive(l))) / q))
        v_M = -V * vmax  # fibre shortening velocity, L0/s (no damping: OpenSim's inverse curve)
        assert ce_velocity(law, e, 0.0, x, A) == pytest.approx(v_M / cos, rel=1e-9, abs=1e-12 * vmax)


def _two_stretch_shorten_cycles(m: mujoco.MjModel, dt: float):
    """Muscle "m" of ``m`` from equilibrium at excitation 0.8 through two 0.2 s cycles of the MTU at
    1 + 0.05 sin(w t), stepped by ``dt`` with the compiled engine: per step (the tendon stress, the change of the
    fibre's projection, the change of the fibre length, the fibre length, the fibre velocity), as arrays."""
    mu = hill_mj.muscle(m, "m")
    d = mujoco.MjData(m)
    d.ctrl[0] = 0.8
    hill_mj.equilibrate(m, d, activation=0.8)
    w = 2 * np.pi / 0.2

    def length(t):
        return 1.0 + 0.05 * np.sin(w * t), 0.05 * w * np.cos(w * t)

    rows = []
    with hill_mj.installed("compiled"):
        for _ in range(2000):  # two cycles
            d.qpos[0], d.qvel[0] = length(d.time + dt)  # the step's end: backward Euler solves there
            lp0, lm0 = mu.ce_length(d), mu.fibre_length(d)
            mujoco.mj_step(m, d)  # its force: the step's end state's (actearly), as the fibre velocity
            rows.append((mu.force(d), mu.ce_length(d) - lp0, mu.fibre_length(d) - lm0, mu.fibre_length(d),
                         mu.fibre_velocity(d)))
    return tuple(np.array(c) for c in zip(*rows))


def test_the_power_through_the_tendon_is_the_fibres_over_a_whole_run():
    """Energy: along two stretch-shorten cycles, the work the tendon does on the fibre's projection,
    sum P dl_p, equals the work of the fibre force of De Groote's law along the fibre, sum F_M dl_M
    (F_T v_p = F_M v_M): it fails if the tendon carried F_M rather than F_M cos(alpha), or if the fibre
    moved as its projection does. Measured: 1.2e-5 of sum |P dl_p| (the steps' first-order error)."""
    dt = 1e-4
    m = pennated_model(0.45, timestep=dt, activation=hill_mj.EXCITATION)
    mu = hill_mj.muscle(m, "m")
    curves = mu.degroote_curves
    P, dlp, dlm, lm, vm = _two_stretch_shorten_cycles(m, dt)
    F_M = np.array([EDL.P0_mN_mm2 * fibre_law_force(l / LOPT, -v / EDL.Vmax_L0_s, 0.8, curves) for l, v in zip(lm, vm)])
    on_projection = np.sum(P * dlp)
    along_fibre = np.sum(F_M * dlm)
    scale = np.sum(np.abs(P * dlp))
    assert abs(on_projection - along_fibre) < 1e-4 * scale, (on_projection, along_fibre, scale)
    assert np.ptp(lm) > 0.02  # the fibre moved ...
    assert P.max() > 0.5 * EDL.P0_mN_mm2  # ... under load


@pytest.mark.parametrize("alpha_opt", [0.25, 0.5])
def test_a_moving_pennated_muscle_follows_an_independent_solver_on_the_fibre_length(alpha_opt):
    """scipy's solve_ivp integrates the same muscle with the fibre length l_M as the state (not the
    engines' projected shortening): l_p = sqrt(l_M² - h²), P = alpha_SE (L - l_p - Lse0), the fibre
    stress P / cos(alpha) into De Groote's inverse force-velocity curve, dl_M/dt = -v_M. MuJoCo's
    backward-Euler run at 0.1 ms follows it within 0.1 % P0 (its error is first order in dt; measured
    0.021 % P0 at 0.25 and 0.5 rad)."""
    A = 0.7

    def lengthening_rate(fibre_stress_P0, l):  # De Groote's inverse force-velocity curve, Lopt/s
        f = fibre_stress_P0 - float(degroote_passive(l))
        return float(degroote_force_velocity_inverse(f / (A * float(degroote_force_length(l)))))

    gap, swing = _gap_to_the_fibre_length_solver(pennated_model(alpha_opt, timestep=1e-4, activation=hill_mj.EXCITATION),
                                                 alpha_opt, A, lengthening_rate)
    assert gap < 1e-3, gap
    assert swing > 0.3 * EDL.P0_mN_mm2  # the force swung


def _gap_to_the_fibre_length_solver(m, alpha_opt: float, A: float, lengthening_rate) -> tuple[float, float]:
    """A pennated muscle of ``m`` at excitation A on a 4 Hz MTU sinusoid, 0.25 s from equilibrium: MuJoCo's
    run (compiled engine) against scipy's solve_ivp with the fibre length l_M as the state (l_p = sqrt(l_M²
    - h²), P = alpha_SE (L - l_p - Lse0), dl_M/dt = vmax ``lengthening_rate(P / cos(alpha) / P0, l_M/Lopt)``,
    the family's inverse force-velocity curve): (largest force gap / P0, the reference force's swing,
    mN/mm²)."""
    dt = m.opt.timestep
    mu = hill_mj.muscle(m, "m")
    h = LOPT * math.sin(alpha_opt)
    w = 2 * np.pi / 0.25

    def length(t):
        return 1.0 - 0.04 * np.sin(w * t), -0.04 * w * np.cos(w * t)

    d = mujoco.MjData(m)
    d.ctrl[0] = A
    d.qpos[0] = 1.0
    hill_mj.equilibrate(m, d, activation=A)
    lm0 = mu.fibre_length(d)
    steps = 2500
    force = np.empty(steps)
    with hill_mj.installed("compiled"):
        for k in range(steps):
            d.qpos[0], d.qvel[0] = length((k + 1) * dt)
            mujoco.mj_step(m, d)
            force[k] = mu.force(d)  # MuJoCo's SE force from the step's end state (actearly)
    lref = mu.length_ref_L0

    def rhs(t, y):
        l_p = math.sqrt(y[0] ** 2 - h**2)
        P = max(EDL.alpha_mN_mm2_per_L0 * (length(t)[0] - lref + mu.ce_length_ref_L0 - l_p), 0.0)
        return [lengthening_rate(P * y[0] / l_p / EDL.P0_mN_mm2, y[0] / LOPT) * EDL.Vmax_L0_s]

    t = (np.arange(steps) + 1) * dt
    sol = solve_ivp(rhs, (0.0, t[-1]), [lm0], t_eval=t, method="LSODA", rtol=1e-10, atol=1e-12)
    assert sol.success
    l_p = np.sqrt(sol.y[0] ** 2 - h**2)
    P_ref = np.maximum(EDL.alpha_mN_mm2_per_L0 * (length(t)[0] - lref + mu.ce_length_ref_L0 - l_p), 0.0)
    return np.abs(force - P_ref).max() / EDL.P0_mN_mm2, np.ptp(P_ref)


# --- parameters, numerics, families --------------------------------------------------------------------

@pytest.mark.parametrize("value, match", [
    (-0.1, r"pennation_angle_rad = -0.1 rad is not allowed: it must be in \[0, pi/2\)"),
    (math.pi / 2, r"pennation_angle_rad = 1.57\d* rad is not allowed"),
    (float("nan"), r"pennation_angle_rad = nan rad is not allowed"),
    (True, r"pennation_angle_rad = True rad is not allowed"),
    ("0.2", r"pennation_angle_rad = '0.2' rad is not allowed"),
])
def test_a_bad_pennation_angle_is_refused_naming_it(value, match):
    with pytest.raises(ParameterError, match=match):
        pennated_model(value)
    spec = mujoco.MjSpec.from_string("<mujoco><worldbody><site name='a'/><body pos='0.3 0 0'><joint type='slide'/>"
                                     "<geom size='0.01' mass='1'/><site name='b'/></body></worldbody><tendon>"
                                     "<spatial name='t'><site site='a'/><site site='b'/></spatial></tendon></mujoco>")
    with pytest.raises(ParameterError, match=match.replace("pennation", r"attach_muscle\('m'\): pennation")):
        hill_mj.attach_muscle(spec, name="m", tendon="t", max_force_N=100.0, optimal_length_m=0.1,
                              tendon_slack_length_m=0.15, curves="degroote2016", pennation_angle_rad=value)


@pytest.mark.parametrize("curves", ["hill", "mujoco"])
def test_families_without_a_slot_refuse_pennation_naming_the_parameter(curves):
    spec = slider_spec(1)
    with pytest.raises(ParameterError, match=rf"pennation_angle_rad = 0.3 rad needs curves='degroote2016', "
                                             rf"'thelen2003' or 'millard2012' \(the '{curves}' family has no parameter slot"):
        hill_mj.add_muscle(spec, EDL, name="m", tendon="mtu0", curves=curves, implicit=True, pennation_angle_rad=0.3)
    assert not spec.actuators  # nothing was added


def test_the_numeric_stores_the_angle_and_older_versions_load_as_pennation_0():
    m = pennated_model(0.3)
    mu = hill_mj.muscle(m, "m")
    assert mu.pennation_angle_rad == 0.3 and NUMERIC_FIELDS[-2] == "pennation_angle_rad"
    assert m.actuator_dynprm[mu.actuator, 8] == 0.3
    assert mu.fibre_width_L0 == pytest.approx(LOPT * math.sin(0.3), rel=1e-15)
    # a version-6 numeric (no pennation field) of an unpennated muscle still loads, as pennation 0
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, EDL, name="m", tendon="mtu0", curves="degroote2016", implicit=True)
    numeric = spec.numeric(NUMERIC_PREFIX + "m")
    data = list(numeric.data)
    assert data[0] == 8.0 and data[-2] == 0.0 and len(data) == 1 + len(NUMERIC_FIELDS)
    numeric.data = [6.0, *data[1:-2]]  # nor tendon_curve (version 8)
    old = hill_mj.muscle(spec.compile(), "m")
    assert old.pennation_angle_rad == 0.0 and old.fibre_width_L0 == 0.0
    # a numeric that says pennated while its actuator is not is refused
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, EDL, name="m", tendon="mtu0", curves="degroote2016", implicit=True)
    data = list(spec.numeric(NUMERIC_PREFIX + "m").data)
    spec.numeric(NUMERIC_PREFIX + "m").data = [*data[:-2], 0.3, data[-1]]  # pennation_angle_rad, then tendon_curve
    with pytest.raises(ModelError, match="do not match its numeric"):
        hill_mj.muscles(spec.compile())


def test_heat_reads_the_fibre_velocity_not_the_projection():
    """Hill 1938 heat, dH/dt = A (h + a v): with pennation v is the fibre's v_M = v_p cos(alpha)."""
    m = pennated_model(0.5)
    mu = hill_mj.muscle(m, "m")
    d = mujoco.MjData(m)
    d.qpos[0], d.qvel[0] = 0.97, -0.3
    hill_mj.equilibrate(m, d, activation=1.0)
    d.act[mu.ce_adr] -= 0.002  # off equilibrium, the tendon less stretched: the fibre shortens
    with hill_mj.installed("python"):
        mujoco.mj_forward(m, d)
    v_p, A = d.act_dot[mu.ce_adr], d.act[mu.activation_adr]
    x = d.act[mu.ce_adr] + m.opt.timestep * v_p  # the backward-Euler step's end, where v_p belongs
    l_p = mu.ce_length_ref_L0 - x
    cos = l_p / math.hypot(l_p, LOPT * math.sin(0.5))
    h, c = m.actuator_biasprm[mu.actuator, 3:5]
    assert v_p > 0.05
    assert d.act_dot[mu.heat_adr] == pytest.approx(A * (h + c * v_p * cos), rel=1e-12)
    assert d.act_dot[mu.heat_adr] != pytest.approx(A * (h + c * v_p), rel=1e-3)


def _attached_at_rest(curves: str, alpha_opt: float):
    """attach_muscle's pennated ``curves`` muscle (500 N, L_opt 0.12 m, tendon slack 0.15 m) on a 0.3 m spatial
    tendon, in its initial pose after one compiled mj_forward: (model, muscle, data)."""
    spec = mujoco.MjSpec.from_string("<mujoco><worldbody><site name='a'/><body pos='0.3 0 0'><joint type='slide'/>"
                                     "<geom size='0.01' mass='1'/><site name='b'/></body></worldbody><tendon>"
                                     "<spatial name='t'><site site='a'/><site site='b'/></spatial></tendon></mujoco>")
    hill_mj.attach_muscle(spec, name="m", tendon="t", max_force_N=500.0, optimal_length_m=0.12,
                          tendon_slack_length_m=0.15, curves=curves, pennation_angle_rad=alpha_opt)
    m = spec.compile()
    mu = hill_mj.muscle(m, "m")
    d = mujoco.MjData(m)
    with hill_mj.installed("compiled"):
        mujoco.mj_forward(m, d)
    return m, mu, d


@pytest.mark.parametrize("alpha_opt", ANGLES)
def test_a_relaxed_pennated_muscle_rests_where_its_passive_pull_along_the_tendon_balances(alpha_opt):
    """relax (rest_shortening: the passive element's pull times cos(alpha) against the SE, solved by
    curves.passive_rest_stress) and equilibrate at activation 0 (the velocity law) find the same rest;
    attach_muscle builds a pennated muscle at that rest in the initial pose."""
    m = pennated_model(alpha_opt)
    mu = hill_mj.muscle(m, "m")
    for L in (0.95, 1.05, 1.15):  # the fibre stretched: De Groote's passive curve pulls
        s_rest = hill_mj.engine.model.rest_shortening(mu, L)
        s_eq = hill_mj.equilibrium_shortening(m, mu, L, 0.0)
        assert s_rest == pytest.approx(s_eq, abs=1e-11)
        l_p = mu.ce_length_ref_L0 - s_rest
        l_M = math.hypot(l_p, mu.fibre_width_L0)
        P = EDL.alpha_mN_mm2_per_L0 * (L - mu.length_ref_L0 + s_rest)
        assert P == pytest.approx(EDL.P0_mN_mm2 * float(degroote_passive(l_M / LOPT)) * l_p / l_M, rel=1e-9)
    m, mu, d = _attached_at_rest("degroote2016", alpha_opt)
    assert mu.pennation_angle_rad == alpha_opt
    assert mu.ce_length_m(d) == pytest.approx(0.3 - 0.15 - mu.force_N(d) / (500.0 / (0.049 * 0.15)), rel=1e-12)
    assert abs(d.act_dot[mu.ce_adr]) < 1e-9  # at rest: relaxed (A = 0 at reset), its passive pull balanced
    assert mu.force_N(d) > 0.0  # the fibre, 0.15 m along the tendon, is beyond 0.2 L_opt: De Groote's FP pulls


def test_the_health_check_bounds_a_pennated_fibre_by_its_own_length_not_its_projection():
    """The health check (hill_mj/engine/_plugin.c) bounds the tendon force by what the fibre can carry: its
    plateau plus its passive force, at the fibre length l_M (longer than its projection l_p). A relaxed
    muscle held far stretched (the MTU 6 L0, fibre 2.17 Lopt, 42 P0 in the passive element along the
    tendon) is healthy; the passive force at l_p would bound it at 36 P0 and report a false fault."""
    m = pennated_model(0.5)
    mu = hill_mj.muscle(m, "m")
    d = mujoco.MjData(m)
    d.qpos[0] = 6.0
    hill_mj.relax(m, d)
    with hill_mj.installed("compiled", on_fault="raise"):
        for _ in range(20):
            d.qpos[0], d.qvel[0] = 6.0, 0.0
            mujoco.mj_step(m, d)  # raises if the health check finds the force beyond its bound
    P0, plateau = EDL.P0_mN_mm2, m.actuator_gainprm[mu.actuator, 1]
    projected_bound = P0 * ((plateau + float(degroote_passive(mu.ce_length(d) / LOPT))) * 1.05 + 0.01)
    assert mu.force(d) > projected_bound  # the bound on l_p (BOUND_MARGIN 1.05, BOUND_SLACK 0.01) would fail
    assert mu.fibre_length(d) / LOPT == pytest.approx(2.165, abs=0.005)


def test_umbergers_heat_reads_the_fibres_length_and_stress():
    """actuator.fibre_state, what Umberger's heat model reads: with pennation the fibre's own length
    l_M / Lopt, its force-length factor there, and its active stress P / cos(alpha) - P0 FP(l_M)."""
    m = pennated_model(0.4)
    mu = hill_mj.muscle(m, "m")
    law = velocity_law(m.actuator_dynprm[mu.actuator], m.actuator_gainprm[mu.actuator])
    for x, e in ((-0.1, 0.15), (0.0, 0.06), (0.12, -0.05)):
        l_p = mu.ce_length_ref_L0 - x
        l_M = math.hypot(l_p, LOPT * math.sin(0.4))
        P = EDL.alpha_mN_mm2_per_L0 * (e + x)
        want = (l_M / LOPT, float(degroote_force_length(l_M / LOPT)),
                max(P * l_M / l_p - EDL.P0_mN_mm2 * float(degroote_passive(l_M / LOPT)), 0.0))
        np.testing.assert_allclose(actuator.fibre_state(law, e, x), want, rtol=1e-13)
        assert want[2] > 0.0


# --- pennated Thelen fibres (the thelen2003 family: the angle in gainprm[2]) ---------------------------

def thelen_model(alpha_opt: float, *, integrator: str = "Euler", timestep: float = 0.001, **options):
    return pennated_model(alpha_opt, integrator=integrator, timestep=timestep, curves="thelen2003", **options)


def thelen_fibre_force(l_M: float, V: float, A: float, curves: ThelenCurves) -> float:
    """The fibre force F_M / P0 of Thelen's curves (OpenSim's Thelen2003Muscle) at normalised fibre length
    l_M and lengthening velocity V (vmax): a FL(l) FV(V, a) + FP(l), a = max(A, minimum_activation), FV the
    forward force-velocity curve (not the inverse the engines evaluate)."""
    a = max(A, curves.minimum_activation)
    return (a * float(thelen_force_length(l_M, curves.KshapeActive)) * float(thelen_force_velocity(V, a, curves))
            + float(thelen_passive(l_M, curves.KshapePassive, curves.FmaxMuscleStrain)))


def test_the_thelen_angle_lives_in_the_velocity_cap_slot_and_the_cap_is_rebuilt():
    """gainprm[2] holds the angle; every engine's law has the cap THELEN_SPEED_LIMIT vmax, the same double
    an unpennated muscle's law has, and the two laws differ in the thickness h alone."""
    pennated, plain = thelen_model(0.44), thelen_model(0.0)
    mu = hill_mj.muscle(pennated, "m")
    assert pennated.actuator_gainprm[mu.actuator, 2] == 0.44 and plain.actuator_gainprm[0, 2] == 0.0
    assert pennated.actuator_dynprm[mu.actuator, 8] == mu.thelen_curves.KshapeActive  # its slot unchanged
    law = velocity_law(pennated.actuator_dynprm[mu.actuator], pennated.actuator_gainprm[mu.actuator])
    law0 = velocity_law(plain.actuator_dynprm[0], plain.actuator_gainprm[0])
    assert law[9] == law0[9] == THELEN_SPEED_LIMIT * EDL.Vmax_L0_s
    assert law[23] == LOPT * math.sin(0.44) and law0[23] == 0.0
    assert law[:23] == law0[:23]
    assert mu.pennation_angle_rad == 0.44 and mu.fibre_width_L0 == LOPT * math.sin(0.44)
    # a numeric that says pennated while its actuator is not is refused
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, EDL, name="m", tendon="mtu0", curves="thelen2003", implicit=True)
    data = list(spec.numeric(NUMERIC_PREFIX + "m").data)
    spec.numeric(NUMERIC_PREFIX + "m").data = [*data[:-2], 0.3, data[-1]]  # pennation_angle_rad, then tendon_curve
    with pytest.raises(ModelError, match="do not match its numeric"):
        hill_mj.muscles(spec.compile())


@pytest.mark.parametrize("alpha_opt", ANGLES)
@pytest.mark.parametrize("activation", [1.0, 0.5])
def test_a_pennated_thelen_fibre_balances_its_tendon_at_the_fibre_force_times_cos_alpha(engine, alpha_opt, activation):
    m = thelen_model(alpha_opt)
    mu = hill_mj.muscle(m, "m")
    curves, h = mu.thelen_curves, LOPT * math.sin(alpha_opt)
    lengths = []
    for L in (0.9, 1.02, 1.18):  # fibres from about 0.8 to 1.3 Lopt
        d = mujoco.MjData(m)
        d.qpos[0] = L
        hill_mj.equilibrate(m, d, activation=activation)
        with hill_mj.installed(engine):
            mujoco.mj_forward(m, d)
        l_p = mu.ce_length_ref_L0 - d.act[mu.ce_adr]
        l_M = math.sqrt(l_p**2 + h**2)
        cos = l_p / l_M
        assert mu.force(d) == pytest.approx(EDL.P0_mN_mm2 * thelen_fibre_force(l_M / LOPT, 0.0, activation, curves) * cos,
                                            abs=1e-9 * EDL.P0_mN_mm2)
        assert abs(d.act_dot[mu.ce_adr]) < 1e-6  # at rest
        assert mu.fibre_length(d) == pytest.approx(l_M, rel=1e-15)
        assert mu.pennation_rad(d) == pytest.approx(math.asin(h / l_M), rel=1e-12)
        lengths.append(l_M / LOPT)
    assert min(lengths) < 0.95 and max(lengths) > 1.13  # both sides of the optimum, and the passive curve


@pytest.mark.parametrize("alpha_opt", ANGLES)
def test_thelens_velocity_law_gives_the_projection_the_fibre_velocity_over_cos_alpha(alpha_opt):
    """From a fibre velocity V drawn on every branch of Thelen's curve (the linear extension beyond
    the shortening asymptote, Hill's hyperbola, the lengthening branch, its linear extrapolation), the
    fibre stress of the forward curve FV(V), carried along the tendon as P = F_M cos(alpha): the engines'
    law gives back v_p = v_M / cos(alpha)."""
    m = thelen_model(alpha_opt)
    mu = hill_mj.muscle(m, "m")
    curves = mu.thelen_curves
    law = velocity_law(m.actuator_dynprm[mu.actuator], m.actuator_gainprm[mu.actuator])
    h, vmax = LOPT * math.sin(alpha_opt), EDL.Vmax_L0_s
    rng = np.random.default_rng(4)
    for V in np.concatenate([rng.uniform(-1.2, -0.05, 20), rng.uniform(0.01, 0.6, 20)]):
        x, A = rng.uniform(-0.25, 0.2), rng.uniform(0.3, 1.0)  # fibres 0.75-1.3 Lopt along the tendon
        c = 0.25 + 0.75 * A
        V = max(V * c, -1.2 * c)  # the curve's speeds scale with c = 0.25 + 0.75 a
        l_p = mu.ce_length_ref_L0 - x
        l_M, cos = math.hypot(l_p, h), l_p / math.hypot(l_p, h)
        F_M = EDL.P0_mN_mm2 * thelen_fibre_force(l_M / LOPT, V, A, curves)
        e = F_M * cos / EDL.alpha_mN_mm2_per_L0 - x  # the MTU length giving that tendon stress P = F_M cos
        if e + x <= 0.0:  # beyond the shortening asymptote with no passive pull: the tendon would be slack
            continue
        assert ce_velocity(law, e, 0.0, x, A) == pytest.approx(-V * vmax / cos, rel=1e-9, abs=1e-12 * vmax)


def test_the_power_through_a_thelen_tendon_is_the_fibres_over_a_whole_run():
    """Energy, as for De Groote's fibres: sum P dl_p along the tendon equals sum F_M dl_M along the fibre,
    F_M from Thelen's forward curve at the fibre's own length and velocity (measured: 1.1e-5 of
    sum |P dl_p|, the steps' first-order error; the tendon carrying F_M, not F_M cos, would miss by 1.9e-2)."""
    dt = 1e-4
    m = thelen_model(0.44, timestep=dt, activation=hill_mj.EXCITATION)
    mu = hill_mj.muscle(m, "m")
    curves = mu.thelen_curves
    P, dlp, dlm, lm, vm = _two_stretch_shorten_cycles(m, dt)
    F_M = np.array([EDL.P0_mN_mm2 * thelen_fibre_force(l / LOPT, -v / EDL.Vmax_L0_s, 0.8, curves)
                    for l, v in zip(lm, vm)])
    on_projection, along_fibre, scale = np.sum(P * dlp), np.sum(F_M * dlm), np.sum(np.abs(P * dlp))
    assert abs(on_projection - along_fibre) < 1e-4 * scale, (on_projection, along_fibre, scale)
    # the tendon carrying F_M instead (no cos) would break the balance by far more than that
    assert abs(np.sum(F_M * dlp) - along_fibre) > 1e-2 * scale
    assert np.ptp(lm) > 0.02 and P.max() > 0.5 * EDL.P0_mN_mm2  # the fibre moved under load


def test_a_moving_pennated_thelen_muscle_follows_an_independent_solver_on_the_fibre_length():
    """solve_ivp with the fibre length l_M as the state: l_p = sqrt(l_M² - h²), P = alpha_SE (L - l_p - Lse0),
    Fm = P / cos(alpha) / P0 - FP(l_M) into OpenSim's calcdlceN (hill_mj.physics.curves.thelen_velocity), dl_M/dt =
    V vmax. MuJoCo's backward-Euler run at 0.1 ms follows it within 0.1 % P0 (measured 0.024 % P0)."""
    alpha_opt, A = 0.44, 0.7
    m = thelen_model(alpha_opt, timestep=1e-4, activation=hill_mj.EXCITATION)
    curves = hill_mj.muscle(m, "m").thelen_curves

    def lengthening_rate(fibre_stress_P0, l):  # OpenSim's calcdlceN, Lopt/s
        Fm = fibre_stress_P0 - float(thelen_passive(l, curves.KshapePassive, curves.FmaxMuscleStrain))
        return thelen_velocity(Fm, A, float(thelen_force_length(l, curves.KshapeActive)), curves)

    gap, swing = _gap_to_the_fibre_length_solver(m, alpha_opt, A, lengthening_rate)
    assert gap < 1e-3, gap
    assert swing > 0.3 * EDL.P0_mN_mm2  # the force swung


def test_thelen_heat_reads_the_fibres_velocity_length_and_stress():
    """Hill 1938 heat reads v_M = v_p cos(alpha); Umberger's (actuator.fibre_state) the fibre's l_M / Lopt,
    Thelen's FL there and the active stress P / cos(alpha) - P0 FP(l_M)."""
    m = thelen_model(0.5)
    mu = hill_mj.muscle(m, "m")
    d = mujoco.MjData(m)
    d.qpos[0], d.qvel[0] = 0.97, -0.3
    hill_mj.equilibrate(m, d, activation=1.0)
    d.act[mu.ce_adr] -= 0.004  # off equilibrium, the tendon less stretched: the fibre shortens
    with hill_mj.installed("python"):
        mujoco.mj_forward(m, d)
    v_p, A = d.act_dot[mu.ce_adr], d.act[mu.activation_adr]
    x = d.act[mu.ce_adr] + m.opt.timestep * v_p
    l_p = mu.ce_length_ref_L0 - x
    cos = l_p / math.hypot(l_p, LOPT * math.sin(0.5))
    h, c = m.actuator_biasprm[mu.actuator, 3:5]
    assert v_p > 0.05
    assert d.act_dot[mu.heat_adr] == pytest.approx(A * (h + c * v_p * cos), rel=1e-12)
    assert d.act_dot[mu.heat_adr] != pytest.approx(A * (h + c * v_p), rel=1e-3)
    curves = mu.thelen_curves
    law = velocity_law(m.actuator_dynprm[mu.actuator], m.actuator_gainprm[mu.actuator])
    for x, e in ((-0.1, 0.15), (0.0, 0.06), (0.12, -0.05)):
        l_p = mu.ce_length_ref_L0 - x
        l_M = math.hypot(l_p, LOPT * math.sin(0.5))
        P = EDL.alpha_mN_mm2_per_L0 * (e + x)
        l = l_M / LOPT
        want = (l, float(thelen_force_length(l, curves.KshapeActive)),
                max(P * l_M / l_p - EDL.P0_mN_mm2 * float(thelen_passive(l, curves.KshapePassive,
                                                                          curves.FmaxMuscleStrain)), 0.0))
        np.testing.assert_allclose(actuator.fibre_state(law, e, x), want, rtol=1e-13)
        assert want[2] > 0.0


@pytest.mark.parametrize("alpha_opt", ANGLES)
def test_a_relaxed_pennated_thelen_muscle_rests_at_its_minimum_activation_balance(alpha_opt):
    """Thelen's fibre is never fully relaxed (minimum_activation 0.01): relax (rest_shortening) puts it where
    P = P0 (0.01 FL(l_M) + FP(l_M)) cos(alpha); attach_muscle builds a pennated Thelen muscle at that rest."""
    m = thelen_model(alpha_opt)
    mu = hill_mj.muscle(m, "m")
    for L in (0.95, 1.05, 1.15):
        s_rest = hill_mj.engine.model.rest_shortening(mu, L)
        l_p = mu.ce_length_ref_L0 - s_rest
        l_M = math.hypot(l_p, mu.fibre_width_L0)
        P = EDL.alpha_mN_mm2_per_L0 * (L - mu.length_ref_L0 + s_rest)
        assert P == pytest.approx(EDL.P0_mN_mm2 * thelen_fibre_force(l_M / LOPT, 0.0, 0.0, mu.thelen_curves)
                                  * l_p / l_M, rel=1e-9)
    m, mu, d = _attached_at_rest("thelen2003", alpha_opt)
    assert mu.pennation_angle_rad == alpha_opt
    assert abs(d.act_dot[mu.ce_adr]) < 1e-9  # at rest at activation 0 (A = 0 at reset)
    l_M = mu.fibre_length_m(d) / 0.12
    want = 500.0 * thelen_fibre_force(l_M, 0.0, 0.0, mu.thelen_curves) * mu.ce_length_m(d) / mu.fibre_length_m(d)
    assert mu.force_N(d) == pytest.approx(want, rel=1e-9)
    assert mu.force_N(d) > 0.0 and 1.2 < l_M < 1.35  # the fibre, 0.15 m along the tendon, is stretched


def test_the_health_check_bounds_a_pennated_thelen_fibre_by_its_own_length_not_its_projection():
    """The Thelen bound (hill_mj/engine/_plugin.c) is the active force at THELEN_SPEED_LIMIT (243 F0 for these
    curves) plus the passive force, at the fibre length l_M. A relaxed fibre with a steep passive
    curve (FmaxMuscleStrain 0.1) held at 1.22 Lopt on a stiff tendon (4000 P0 per L0), 0.5 rad pennate, pulls
    374 P0 along the tendon and is healthy; the passive force at l_p (1.12 Lopt) would bound it at 257 P0, a
    false fault."""
    alpha_opt, l_M = 0.5, 1.22
    params = dataclasses.replace(EDL, alpha_mN_mm2_per_L0=4000.0 * EDL.P0_mN_mm2)
    curves = ThelenCurves(max_contraction_velocity=EDL.Vmax_L0_s / LOPT, Af=EDL.a_mN_mm2 / EDL.P0_mN_mm2,
                          FmaxMuscleStrain=0.1)
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0", curves="thelen2003", implicit=True,
                       thelen_curves=curves, pennation_angle_rad=alpha_opt, activation=hill_mj.Activation())
    m = spec.compile()
    mu = hill_mj.muscle(m, "m")
    h = LOPT * math.sin(alpha_opt)
    l_p = math.sqrt((l_M * LOPT) ** 2 - h**2)
    P_rest = params.P0_mN_mm2 * thelen_fibre_force(l_M, 0.0, 0.0, curves) * l_p / (l_M * LOPT)
    L = mu.length_ref_L0 - mu.ce_length_ref_L0 + l_p + P_rest / params.alpha_mN_mm2_per_L0  # MTU length, L0
    d = mujoco.MjData(m)
    d.qpos[0] = L
    hill_mj.relax(m, d)
    with hill_mj.installed("compiled", on_fault="raise"):
        for _ in range(20):
            d.qpos[0], d.qvel[0] = L, 0.0
            mujoco.mj_step(m, d)  # raises if the health check finds the force beyond its bound
    P0, flen, edge = params.P0_mN_mm2, curves.Flen, curves.fv_linear_extrap_threshold * curves.Flen
    kk = (2.0 + 2.0 / curves.Af) / (flen - 1.0)
    b0 = kk * (flen - edge)
    active = edge + (THELEN_SPEED_LIMIT - (edge - 1.0) / b0) / (1.0 / b0 + (edge - 1.0) * kk / (b0 * b0))
    passive = float(thelen_passive(mu.ce_length(d) / LOPT, curves.KshapePassive, curves.FmaxMuscleStrain))
    projected_bound = P0 * ((active + passive) * 1.05 + 0.01)
    assert mu.force(d) > projected_bound  # the bound on l_p (BOUND_MARGIN 1.05, BOUND_SLACK 0.01) would fail
    assert mu.force(d) == pytest.approx(P_rest, rel=1e-6)  # at rest where the closed form puts it
    assert mu.fibre_length(d) / LOPT == pytest.approx(l_M, rel=1e-9)


@pytest.mark.parametrize("alpha_opt", [0.0, 0.44])
def test_the_thelen_loop_rate_is_the_laws_slope_along_the_tendon(alpha_opt):
    """loop_rate_per_s: alpha_SE |dv_p/dP| at the isometric optimum, b/(a + P0) on Thelen's shortening
    branch (Hill's hyperbola) over cos²(alpha_opt), from the law itself by a one-sided difference in P."""
    m = thelen_model(alpha_opt)
    mu = hill_mj.muscle(m, "m")
    law = velocity_law(m.actuator_dynprm[mu.actuator], m.actuator_gainprm[mu.actuator])
    x = mu.ce_length_ref_L0 - LOPT * math.cos(alpha_opt)  # the fibre at Lopt, its angle alpha_opt
    e = EDL.P0_mN_mm2 * math.cos(alpha_opt) / EDL.alpha_mN_mm2_per_L0 - x  # P = P0 cos: isometric at A = 1
    assert ce_velocity(law, e, 0.0, x, 1.0) == pytest.approx(0.0, abs=1e-12)
    de = -1e-7 * EDL.P0_mN_mm2 / EDL.alpha_mN_mm2_per_L0  # the shortening side of the kink at Fm = q
    slope = ce_velocity(law, e + de, 0.0, x, 1.0) / de  # dv_p/de = alpha dv_p/dP
    assert hill_mj.engine.model.loop_rate_per_s(mu) == pytest.approx(-slope, rel=1e-5)
