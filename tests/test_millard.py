"""The millard2012 family in the engines without OpenSim: the velocity law against the force balance written with
hill_mj.physics.curves' own curves (damped and undamped, pennated), OpenSim's activation floor and shortest-fibre clamp (the
velocity, the equilibrium and the step), the backward-Euler residual, a held muscle's steady state and equilibrate
against the balance in closed form, an isometric rise against scipy's solution of the same ODE, the numeric's round
trip and bad input. (The curves themselves: tests/test_millard_curves.py; against OpenSim:
tests/test_millard_opensim.py, test_osim.py.)"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.engine import actuator
from hill_mj.physics.curves import (MILLARD_FL_MIN_ACTIVE, MILLARD_SPEED_LIMIT, MillardCurves, millard_force_length, millard_force_velocity,
                            millard_force_velocity_inverse, millard_passive, millard_tendon_force)
from hill_mj.physics.params import ParameterError
from hill_mj.physics.pennation import MIN_PENNATION_COS, fibre_geometry

from conftest import isometric_rise, slider_spec

EDL = hill_mj.HillParams.edl()
CHANGED = MillardCurves(max_contraction_velocity=8.0, fiber_damping=0.05, minimum_activation=0.02,
                        passive_fiber_strain_at_one_norm_force=0.5, tendon_strain_at_one_norm_force=0.033,
                        max_eccentric_velocity_force_multiplier=1.7, transition_norm_fiber_length=0.6259)
UNDAMPED = dataclasses.replace(CHANGED, fiber_damping=0.0)


def _attached(curves: MillardCurves = CHANGED, dt: float = 1e-3, pennation: float = 0.0,
              tendon_curve: str = "millard2012", **options):
    spec = slider_spec(1)
    spec.option.timestep = dt
    hill_mj.attach_muscle(spec, name="m", tendon="mtu0", fiber="edl", max_force_N=1000.0, optimal_length_m=0.4,
                          tendon_slack_length_m=0.55, curves="millard2012", millard_curves=curves,
                          pennation_angle_rad=pennation, tendon_curve=tendon_curve, **options)
    m = spec.compile()
    return m, hill_mj.muscle(m, "m")


def _law(m):
    return actuator.velocity_law(m.actuator_dynprm[0], m.actuator_gainprm[0], hill_mj.engine.model.tendon_slots(m, 0))


# --- the velocity law ---------------------------------------------------------------------------

@pytest.mark.parametrize("curves", [CHANGED, UNDAMPED], ids=["damped", "undamped"])
@pytest.mark.parametrize("pennation", [0.0, 0.35])
def test_the_velocity_law_meets_millards_force_balance(curves, pennation):
    # At fibre lengths 0.6-1.5 Lopt, tendon stretches on the toe and the line, activations below and above the
    # minimum: the law's velocity V (lengthening, vmax) satisfies q FV(V) + beta V = P/(P0 cos) - FP(l) (damped,
    # Millard et al. 2013 eq. 8) or V = FVinv((P/(P0 cos) - FP)/q) (undamped, eq. 6), with q = max(A, a_min) FL(l),
    # each curve evaluated by hill_mj.physics.curves' own functions; the fibre's velocity along the tendon is V vmax / cos.
    m, mu = _attached(curves, pennation=pennation)
    law = _law(m)
    c, lopt, h = mu.millard_curves, mu.optimal_length_L0, mu.fibre_width_L0
    checked = capped = 0
    for A in (0.0, 0.3, 1.0):
        for l in np.linspace(0.6, 1.5, 7):
            lp = math.sqrt((l * lopt) ** 2 - h * h)
            x = mu.ce_length_ref_L0 - lp
            for strain in (0.01, 0.03, 0.045):
                e = strain * mu.params.Lse0_L0 - x  # SE stretch e + x
                P = float(mu.tendon_stress(e + x))
                lm, cos = fibre_geometry(lp, h) if h > 0 else (lp, 1.0)
                assert lm / lopt == pytest.approx(l, rel=1e-12)
                V = -actuator.ce_velocity(law, e, 0.0, x, A) * cos / mu.params.Vmax_L0_s
                q = max(A, c.minimum_activation) * float(millard_force_length(l, c.transition_norm_fiber_length,
                                                                              c.damped))
                f = P / (mu.params.P0_mN_mm2 * cos) - float(millard_passive(l, c.passive_fiber_strain_at_one_norm_force))
                if c.damped:
                    fv = float(millard_force_velocity(V, c.max_eccentric_velocity_force_multiplier))
                    want = (f - q * fv) / c.fiber_damping  # V, unless the balance puts it beyond the cap
                    residual = q * fv + c.fiber_damping * V - f
                else:
                    want = float(millard_force_velocity_inverse(f / q, c.max_eccentric_velocity_force_multiplier))
                    residual = V - want
                if abs(V) >= (1 - 1e-12) * MILLARD_SPEED_LIMIT * cos:  # the cap on the projected velocity: the balance beyond it
                    assert abs(want) > MILLARD_SPEED_LIMIT
                    capped += 1
                else:
                    assert residual == pytest.approx(0.0, abs=1e-12 * max(1.0, abs(V)))
                checked += 1
    assert checked == 63 and capped < 10


def test_the_shortest_fibre_stops_shortening_as_opensims():
    # OpenSim's isFiberStateClamped: at or below the shortest fibre (min_norm_active_fiber_length, or the
    # pennation bound) a shortening fibre stops; lengthening it still may.
    m, mu = _attached(CHANGED)
    law = _law(m)
    x = mu.ce_length_ref_L0 - 0.99 * MILLARD_FL_MIN_ACTIVE * mu.optimal_length_L0
    assert actuator.ce_velocity(law, 0.0 - x, 0.0, x, 1.0) == 0.0  # slack tendon, relaxed fibre: would shorten
    assert actuator.ce_velocity(law, 0.05 - x, 0.0, x, 1.0) < 0.0  # pulled hard: it lengthens


@pytest.mark.parametrize("curves", [CHANGED, UNDAMPED], ids=["damped", "undamped"])
@pytest.mark.parametrize("pennation", [0.0, 0.35, 0.6])  # at 0.6 rad the pennation bound is the shortest fibre
def test_no_equilibrium_or_step_leaves_a_fibre_shorter_than_opensims_shortest(curves, pennation):
    # OpenSim's clampFiberLength: a Millard fibre is never shorter than its minimum_fiber_length, max(0.4441 Lopt,
    # h / sin(acos 0.1)). An MTU shorter than the tendon slack length plus that fibre (along the tendon): the
    # equilibrium is that fibre beside a slack tendon (force 0), not the fibre that just takes up the slack.
    m, mu = _attached(curves, pennation=pennation)
    h = mu.fibre_width_L0
    shortest = max(MILLARD_FL_MIN_ACTIVE, h / math.sqrt(1.0 - MIN_PENNATION_COS**2) / mu.optimal_length_L0)
    along = math.sqrt((shortest * mu.optimal_length_L0) ** 2 - h * h)  # its projection on the tendon, L0
    d = mujoco.MjData(m)
    for A in (1.0, 0.5, 0.0):
        d.qpos[0] = mu.params.Lse0_L0 + 0.6 * along  # the SE just taut would leave 0.6 of that fibre's projection
        d.ctrl[0] = A
        hill_mj.equilibrate(m, d, activation=A)
        mujoco.mj_fwdPosition(m, d)
        assert mu.fibre_length(d) / mu.optimal_length_L0 == pytest.approx(shortest, rel=1e-12)
        assert mu.se_length(d) < mu.params.Lse0_L0 and mu.tendon_stress(mu.se_length(d) - mu.params.Lse0_L0) == 0.0
    # a fibre set shorter still (an MTU at rest a little longer): the first step ends at the shortest, then it stays
    d.qpos[0] = mu.params.Lse0_L0 + 0.8 * along
    d.act[mu.ce_adr] = mu.ce_length_ref_L0 - 0.5 * along
    with hill_mj.installed():
        for _ in range(5):
            mujoco.mj_step(m, d)
            mujoco.mj_fwdPosition(m, d)
            assert mu.fibre_length(d) / mu.optimal_length_L0 == pytest.approx(shortest, rel=1e-12)


@pytest.mark.parametrize("curves", [CHANGED, UNDAMPED], ids=["damped", "undamped"])
@pytest.mark.parametrize("A, e, lengthening, dt", [(1.0, 0.02, 0.0, 1e-3), (0.3, -0.03, -0.5, 2e-3),
                                                   (0.0, 0.05, 1.0, 5e-3), (0.7, 0.0, 0.2, 1e-4)])
def test_the_backward_euler_step_solves_its_equation(curves, A, e, lengthening, dt):
    m, _ = _attached(curves)
    law = _law(m)
    for s in (-0.05, 0.0, 0.04):
        x = actuator.solve_backward_euler(law, e, lengthening, s, A, dt)
        residual = x - s - dt * actuator.ce_velocity(law, e, lengthening, x, A)
        slope = 1.0 + dt * abs((actuator.ce_velocity(law, e, lengthening, x + 1e-7, A)
                                - actuator.ce_velocity(law, e, lengthening, x - 1e-7, A)) / 2e-7)
        assert abs(residual) <= max(actuator.X_TOL_L0 * slope, 1e-13), (s, x, residual)


# --- a held muscle, equilibrate, a transient --------------------------------------------------------

@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("A", [1.0, 0.4, 0.0])
@pytest.mark.parametrize("length", [0.93, 1.0, 1.1])
def test_a_held_muscle_settles_on_the_force_balance_and_equilibrate_puts_it_there(engine, A, length):
    # Held isometric at activation A (A = u), the fibre comes to rest (V = 0, FV = 1) where Millard's tendon carries
    # F0 (max(A, a_min) FL(l) + FP(l)); equilibrate puts it there at once.
    m, mu = _attached(activation=hill_mj.EXCITATION)
    d = mujoco.MjData(m)
    d.ctrl[0] = A
    d.qpos[0] = length
    hill_mj.relax(m, d)
    c = CHANGED
    with hill_mj.installed(engine, on_fault="raise"):
        for _ in range(1500):
            mujoco.mj_step(m, d)
            d.qpos[0], d.qvel[0] = length, 0.0
    l = mu.ce_length(d) / mu.optimal_length_L0
    fibre = mu.max_force_N * (max(A, c.minimum_activation) * float(millard_force_length(l, c.transition_norm_fiber_length))
                              + float(millard_passive(l, c.passive_fiber_strain_at_one_norm_force)))
    stretch = mu.se_length(d) - mu.params.Lse0_L0
    tendon = mu.max_force_N * float(millard_tendon_force(1.0 + stretch / mu.params.Lse0_L0,
                                                        c.tendon_strain_at_one_norm_force))
    assert abs(mu.ce_velocity(d)) < 1e-9
    assert mu.force_N(d) == pytest.approx(fibre, rel=1e-8) and mu.force_N(d) == pytest.approx(tendon, rel=1e-9)
    settled = mu.force_N(d)
    hill_mj.relax(m, d)
    hill_mj.equilibrate(m, d)  # A: its ctrl
    with hill_mj.installed(engine):
        mujoco.mj_forward(m, d)
    assert mu.force_N(d) == pytest.approx(settled, rel=1e-8)


def _isometric_rise(dt: float):
    m, mu = _attached(dt=dt, activation=hill_mj.EXCITATION)
    return (*isometric_rise(m, mu, dt), mu)


def test_an_isometric_rise_follows_an_independent_solution_of_the_same_ode():
    # From rest to full activation at a fixed MTU length: hill_mj's backward-Euler runs against scipy's Radau on
    # dl/dt = vmax Lopt V(l), V the root of FL(l) FV(V) + beta V = FT(L - l)/F0 - FP(l) (brentq on hill_mj.physics.curves'
    # curves), first order in dt.
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    l0, times, ours, mu = _isometric_rise(1e-4)
    _, _, finer, _ = _isometric_rise(1e-5)
    c, F0, X = CHANGED, mu.max_force_N, mu.length_scale_m
    L_m, slack_m, lopt_m = 1.0 * X, 0.55, 0.4

    def tendon(l):
        return F0 * float(millard_tendon_force((L_m - l) / slack_m, c.tendon_strain_at_one_norm_force))

    def rhs(t, y):
        l = y[0] / lopt_m
        q = float(millard_force_length(l, c.transition_norm_fiber_length))
        f = tendon(y[0]) / F0 - float(millard_passive(l, c.passive_fiber_strain_at_one_norm_force))
        V = brentq(lambda V: q * float(millard_force_velocity(V, c.max_eccentric_velocity_force_multiplier))
                   + c.fiber_damping * V - f, -200.0, 200.0, xtol=1e-14)
        return [c.max_contraction_velocity * lopt_m * V]

    sol = solve_ivp(rhs, (0.0, times[-1]), [l0], method="Radau", t_eval=times, rtol=1e-10, atol=1e-13)
    theirs = np.array([tendon(l) for l in sol.y[0]])
    assert theirs[-1] > 0.9 * F0 and theirs[0] < 0.6 * F0  # a rise, to near F0
    error, error_fine = np.max(np.abs(ours - theirs)), np.max(np.abs(finer - theirs))
    assert error < 0.01 * F0
    assert 5.0 < error / error_fine < 20.0  # first-order convergence onto scipy's solution


# --- the numeric, options ---------------------------------------------------------------------------

def test_attached_curves_round_trip_through_the_compiled_model_and_its_xml():
    m, mu = _attached(pennation=0.2)
    assert mu.curves == "millard2012" and mu.tendon_curve == "millard2012" and mu.pennation_angle_rad == 0.2
    got = dataclasses.asdict(mu.millard_curves)
    assert got == pytest.approx(dataclasses.asdict(CHANGED), rel=1e-12)
    g = m.actuator_gainprm[mu.actuator]
    assert (g[6], g[1], g[5], g[7], g[8], g[9]) == (4.0, 1.7, 0.02, 0.5, 0.05, 0.6259)  # the slot map
    assert m.actuator_dynprm[mu.actuator, 8] == 0.2 and m.actuator_biasprm[mu.actuator, 0] == 3.0
    spec = slider_spec(1)
    hill_mj.attach_muscle(spec, name="m", tendon="mtu0", max_force_N=1000.0, optimal_length_m=0.4,
                          tendon_slack_length_m=0.55, curves="millard2012", millard_curves=CHANGED)
    again = hill_mj.muscle(mujoco.MjModel.from_xml_string(spec.to_xml()), "m")
    assert dataclasses.asdict(again.millard_curves) == pytest.approx(dataclasses.asdict(CHANGED), rel=1e-5)


@pytest.mark.parametrize("options, message", [
    (dict(curves="millard2012"), "curves = 'millard2012' needs implicit=True"),
    (dict(curves="millard2012", implicit=True, force_length_shape=0.45), "do not apply to curves='millard2012'"),
    (dict(curves="hill", millard_curves=MillardCurves()), "millard_curves belongs to curves='millard2012'"),
    (dict(curves="millard2012", implicit=True, millard_curves=MillardCurves()), "millard_curves.max_contraction_velocity"),
    (dict(curves="degroote2016", implicit=True, tendon_curve="millard2012"),
     "tendon_curve = 'millard2012' needs curves='millard2012', not curves='degroote2016'"),
])
def test_add_muscle_refuses_inconsistent_millard_options(options, message):
    spec = slider_spec(1)
    with pytest.raises(ParameterError, match=message):
        hill_mj.add_muscle(spec, EDL, name="m", tendon="mtu0", **options)


@pytest.mark.parametrize("options", [dict(b_per_s=3.0), dict(force_length=True),
                                     dict(thelen_curves=hill_mj.ThelenCurves())])
def test_attach_muscle_refuses_options_that_millards_curves_set(options):
    spec = slider_spec(1)
    with pytest.raises(ParameterError, match="does not apply to curves='millard2012'|belongs to curves='thelen2003'"):
        hill_mj.attach_muscle(spec, name="m", tendon="mtu0", max_force_N=1000.0, optimal_length_m=0.4,
                              tendon_slack_length_m=0.55, curves="millard2012", **options)


def test_the_health_check_passes_a_working_muscle():
    # A muscle swung fast at full activation stays within its health-check bound (on_fault="raise" would raise;
    # the flagged case: tests/test_plugin.py).
    m, mu = _attached(activation=hill_mj.EXCITATION)
    d = mujoco.MjData(m)
    d.ctrl[0] = 1.0
    hill_mj.relax(m, d)
    peak = 0.0
    with hill_mj.installed(on_fault="raise"):
        for k in range(300):
            d.qpos[0], d.qvel[0] = 1.0 + 0.05 * math.sin(60.0 * k * 1e-3), 3.0 * math.cos(60.0 * k * 1e-3)
            mujoco.mj_step(m, d)
            peak = max(peak, mu.force_N(d))
    assert peak > 1.2 * mu.max_force_N  # lengthening under full activation: beyond F0, within the bound
