"""The backward-Euler update of the fibre–tendon loop: stable at 0.5–5 ms steps for a loop 10x faster
than the step, within 2 % F0 (2.5 % for De Groote's steeper curves) of an independent stiff solver (scipy's Radau) on the same ODE, and
converging to it as dt -> 0."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hill_mj
from hill_mj.engine import actuator
from hill_mj.physics import hill
from hill_mj.physics.curves import DEGROOTE_D1, DEGROOTE_D2, DEGROOTE_D3, MUJOCO_FIBER_DAMPING, DeGrooteCurves, MuJoCoCurves

from conftest import slider_spec

F0_N = 100.0
OPT_M, SLACK_M = 0.4, 0.6  # the fibre is optimal at the slider's reset length of 1 m
CURVES = MuJoCoCurves(vmax_Lopt_s=1.5, fpmax=1.3, fvmax=1.4)
# De Groote's curves at the same vmax, OpenSim's other defaults (no fibre damping)
DEGROOTE = DeGrooteCurves(max_contraction_velocity=CURVES.vmax_Lopt_s)
# MTU length (m) against time (s): an isometric rise, then one cycle of a raised cosine, shortening then
# lengthening back (a smooth transient: velocity and force are continuous), its peak speed a fraction
# of vmax.
T_HOLD, T_END = 0.15, 0.35
FREQ_HZ = 1.0 / (T_END - T_HOLD)


def mtu_length_m(t: float, peak_vmax: float = 0.3) -> tuple[float, float]:
    """Imposed MTU length, m, and its rate, m/s."""
    if t < T_HOLD:
        return 1.0, 0.0
    w = 2.0 * math.pi * FREQ_HZ
    depth = peak_vmax * CURVES.vmax_Lopt_s * OPT_M / (math.pi * FREQ_HZ)
    return 1.0 - 0.5 * depth * (1.0 - math.cos(w * (t - T_HOLD))), -0.5 * depth * w * math.sin(w * (t - T_HOLD))


def stiffness_for_rate(family: str, rate_per_s: float) -> float:
    """Tendon stiffness, N/m, that makes the loop relax at ``rate_per_s`` at the isometric force."""
    p = hill_mj.preset("edl")
    vmax_L0 = CURVES.vmax_Lopt_s * OPT_M  # X = 1 m: L0 = 1 m
    if family == "hill":
        b = p.b_L0_s / p.Lce0_L0 * OPT_M
        alpha = rate_per_s * (p.a_mN_mm2 + p.P0_mN_mm2) / b  # alpha b / (a + P0)
    elif family == "degroote2016":  # FV'(0) = d1 d2 / sqrt(1 + d3²)
        slope = DEGROOTE_D1 * DEGROOTE_D2 / math.sqrt(1.0 + DEGROOTE_D3**2) + DEGROOTE.fiber_damping
        alpha = rate_per_s * p.P0_mN_mm2 * slope / vmax_L0
    else:
        alpha = rate_per_s * p.P0_mN_mm2 * (2.0 + MUJOCO_FIBER_DAMPING) / vmax_L0  # alpha vmax / (P0 FV'(0))
    return alpha * (F0_N / p.P0_mN_mm2)  # X = 1 m


def build(family: str, dt: float, stiffness_N_m: float) -> mujoco.MjModel:
    spec = slider_spec(1, "Euler")
    spec.option.timestep = dt
    hill_mj.attach_muscle(spec, name="m", tendon="mtu0", fiber="edl", max_force_N=F0_N, optimal_length_m=OPT_M,
                          tendon_slack_length_m=SLACK_M, se_stiffness_N_m=stiffness_N_m, curves=family,
                          **({"degroote_curves": DEGROOTE} if family == "degroote2016" else {"mujoco_curves": CURVES}))
    return spec.compile()


def simulate(m: mujoco.MjModel, peak_vmax: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and muscle forces (N) over the protocol: each force is the one MuJoCo applied over
    the step starting at that time (with the activation and MTU length there, and the CE state
    the backward-Euler step reaches: ``actearly``)."""
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "m")
    times, forces = [], []
    with hill_mj.installed():
        while d.time < T_END - 1e-12:
            # MuJoCo's Euler step moves a joint by dt times its new velocity, so a clamp that moves it
            # as MuJoCo would gives the slider the velocity of its last displacement.
            d.qpos[0] = mtu_length_m(d.time, peak_vmax)[0]
            d.qvel[0] = (d.qpos[0] - mtu_length_m(d.time - m.opt.timestep, peak_vmax)[0]) / m.opt.timestep
            d.ctrl[mu.actuator] = 1.0
            times.append(d.time)
            mujoco.mj_step(m, d)
            forces.append(mu.force_N(d))
    return np.array(times), np.array(forces)


def reference(m: mujoco.MjModel, peak_vmax: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """The same muscle's ODE, dA/dt (MuJoCo's activation dynamics) and ds/dt = v_ce (its velocity
    law), integrated by scipy's Radau at tight tolerances on a fine grid: (times s, forces N)."""
    mu = hill_mj.muscle(m, "m")
    d = mujoco.MjData(m)
    row = actuator._build(m, d)[mu.actuator]
    alpha, l_ref, inv_x = row[0][6], row[0][7], row[0][8]
    law = row[1][-1]
    tau_act = mu.activation.tau_act_s  # the excitation is 1 throughout: the activation only rises

    def rhs(t, y):
        A, s = y
        L, Ldot = mtu_length_m(t, peak_vmax)
        tau = tau_act * (0.5 + 1.5 * A) if A < 1.0 else tau_act * 2.0
        return [(1.0 - A) / tau, actuator.ce_velocity(law, L * inv_x - l_ref, Ldot * inv_x, s, min(max(A, 0.0), 1.0))]

    t_eval = np.arange(0.0, T_END + 1e-5, 1e-5)
    sols = []
    for start, stop in ((0.0, T_HOLD), (T_HOLD, t_eval[-1])):  # each piece of L(t) smooth
        y0 = [0.0, 0.0] if not sols else sols[-1].y[:, -1]
        grid = t_eval[(t_eval >= start) & (t_eval < stop)]
        sols.append(solve_ivp(rhs, (start, stop), y0, method="Radau", t_eval=np.append(grid, stop), rtol=1e-10,
                              atol=1e-13, max_step=1e-3))
        assert sols[-1].success
    t = np.concatenate([sol.t[:-1] for sol in sols])
    s = np.concatenate([sol.y[1, :-1] for sol in sols])
    L = np.array([mtu_length_m(x, peak_vmax)[0] for x in t])
    return t, np.maximum(alpha * (L * inv_x - l_ref + s), 0.0) * mu.force_scale_N


@pytest.fixture(scope="module", params=["hill", "mujoco", "degroote2016"])
def family(request):
    return request.param


# At 5 ms the first-order lag of the velocity behind the continuous one (half a step: MuJoCo's Euler
# velocity is the backward difference of the length) costs MuJoCo's steep force-velocity curve 4.5 % F0
# at a peak speed of 0.3 vmax, as much as it costs MuJoCo's own rigid-tendon muscle under the same clamp
# (4.6 %, test_at_5_ms_the_error_left_is_mujocos_own_velocity_lag); a gentler transient is within 2 %.
@pytest.mark.parametrize("dt, peak_vmax", [(0.5e-3, 0.3), (1e-3, 0.3), (2e-3, 0.3), (5e-3, 0.1)])
def test_a_loop_ten_times_faster_than_the_step_is_stable_and_accurate(family, dt, peak_vmax):
    stiffness = stiffness_for_rate(family, 10.0 / dt)
    m = build(family, dt, stiffness)
    mu = hill_mj.muscle(m, "m")
    assert hill_mj.engine.model.loop_rate_per_s(mu) * dt == pytest.approx(10.0, rel=1e-6)
    assert hill_mj.engine.model.check_time_step(m) == []  # the implicit update needs no shorter step
    t, F = simulate(m, peak_vmax)
    t_ref, F_ref = reference(m, peak_vmax)
    ref = np.interp(t, t_ref, F_ref)
    error = np.abs(F - ref) / F0_N
    # The error is first order in dt (the update's and the clamp's half-step velocity lag); De Groote's
    # force-velocity curve is steeper at V = 0 (FV'(0) = 2.45 against MuJoCo's 2), so the same lag costs
    # it 2.45/2 as much: 0.61, 1.22, 2.43 % F0 at 0.5, 1, 2 ms (MuJoCo's curves 0.47, 0.93, 1.85 %).
    limit = 0.025 if family == "degroote2016" else 0.02
    assert error.max() < limit, f"max |F - F_ref| = {error.max():.4f} F0 at t = {t[np.argmax(error)]:.4f} s"
    # No overshoot: the isometric rise stays below its plateau, the whole run below the reference's peak.
    iso = t < T_HOLD
    assert F[iso].max() <= F_ref[t_ref < T_HOLD].max() * (1 + 1e-6)
    assert F.max() <= F_ref.max() + 0.005 * F0_N
    # Step-to-step changes no larger than the reference's own largest change over one step.
    k = int(round(dt / 1e-5))
    ref_change = np.abs(F_ref[k:] - F_ref[:-k]).max()
    assert np.abs(np.diff(F)).max() <= 1.05 * ref_change + 0.002 * F0_N
    # no chatter: the step-to-step change does not alternate in sign with any size
    dF = np.diff(F)
    flips = (dF[1:] * dF[:-1] < 0) & (np.minimum(abs(dF[1:]), abs(dF[:-1])) > 0.01 * F0_N)
    assert flips.sum() == 0


def test_it_converges_to_the_reference_as_dt_shrinks(family):
    stiffness = stiffness_for_rate(family, 10.0 / 5e-3)
    t_ref, F_ref = reference(build(family, 2e-3, stiffness))  # the ODE does not depend on dt
    errors = []
    for dt in (2e-3, 2e-4, 2e-5):
        t, F = simulate(build(family, dt, stiffness))
        errors.append(np.abs(F - np.interp(t, t_ref, F_ref)).max() / F0_N)
    assert errors[2] < 1e-3 and errors[2] < errors[1] < errors[0]


def test_the_explicit_update_diverges_where_the_implicit_one_does_not():
    # The same fast loop (rate dt = 10) with the explicit update chatters and blows up: what the
    # implicit update replaces.
    dt = 2e-3
    spec = slider_spec(1, "Euler")
    spec.option.timestep = dt
    hill_mj.attach_muscle(spec, name="m", tendon="mtu0", fiber="edl", max_force_N=F0_N, optimal_length_m=OPT_M,
                          tendon_slack_length_m=SLACK_M, se_stiffness_N_m=stiffness_for_rate("hill", 10.0 / dt),
                          implicit=False)
    m = spec.compile()
    assert hill_mj.engine.model.check_time_step(m)  # and the check says so
    t, F = simulate(m)
    assert not np.all(np.isfinite(F)) or np.abs(np.diff(F)).max() > 0.5 * F0_N


def test_the_backward_euler_step_of_hills_hyperbola_is_the_quadratics_root():
    # Hill's hyperbola with a linear SE, held isometric: x = s + dt v(P(x)) is the quadratic
    # alpha dt v² + (a + P_n + alpha dt b) v - b (q P0 - P_n) = 0 (P_n = the SE stress at s).
    p = hill_mj.preset("edl")
    law = (0.0, p.P0_mN_mm2, p.a_mN_mm2, p.b_L0_s, p.alpha_mN_mm2_per_L0, p.Lce0_L0, p.Lce0_L0, 0.0, 0.0,
           10 * p.Vmax_L0_s, 0.0, 0.0, 0.0, 0.0,
           *actuator.curve_constants(p.P0_mN_mm2, p.a_mN_mm2, p.b_L0_s, p.Lce0_L0, 0.0, 0.0, 0.0), 0.0,
           0.0, 0.0, 0.0)  # no pennation, the linear tendon
    for dt in (1e-4, 1e-3, 1e-2):
        for P_n in (0.0, 0.3 * p.P0_mN_mm2, 0.9 * p.P0_mN_mm2, 1.2 * p.P0_mN_mm2):
            for q in (1.0, 0.4):
                s = P_n / p.alpha_mN_mm2_per_L0
                x = actuator.solve_backward_euler(law, 0.0, 0.0, s, q, dt)
                ad = p.alpha_mN_mm2_per_L0 * dt
                B = p.a_mN_mm2 + P_n + ad * p.b_L0_s
                root = 2 * p.b_L0_s * (q * p.P0_mN_mm2 - P_n) / (B + math.sqrt(B * B + 4 * ad * p.b_L0_s * (q * p.P0_mN_mm2 - P_n)))
                # the solver stops when x moves by less than X_TOL_L0 (or r(x) is below it; r'(x) >= 1)
                assert abs(x - (s + dt * root)) <= 2 * actuator.X_TOL_L0
    # and as dt -> 0 it is the explicit velocity, Hill's v_ce(P)
    x = actuator.solve_backward_euler(law, 0.0, 0.0, 0.5 * p.P0_mN_mm2 / p.alpha_mN_mm2_per_L0, 1.0, 1e-9)
    assert (x - 0.5 * p.P0_mN_mm2 / p.alpha_mN_mm2_per_L0) / 1e-9 == pytest.approx(
        float(hill.ce_velocity(p, 0.5 * p.P0_mN_mm2)), rel=1e-5)


def native_muscle_model(dt: float, tau_act_s: float, tau_deact_s: float) -> mujoco.MjModel:
    """MuJoCo's own muscle with the same curves, F0 and optimal fibre on the same slider: a rigid
    tendon of the same slack length (lengthrange chosen so that the fibre is optimal at 1 m)."""
    spec = slider_spec(1, "Euler")
    spec.option.timestep = dt
    act = spec.add_actuator(name="native", target="mtu0", trntype=mujoco.mjtTrn.mjTRN_TENDON)
    lo, hi = 0.75, 1.05
    act.set_to_muscle(timeconst=[tau_act_s, tau_deact_s], tausmooth=0.0, range=[lo, hi], force=F0_N, scale=1.0,
                      lmin=0.5, lmax=1.6, vmax=CURVES.vmax_Lopt_s, fpmax=CURVES.fpmax, fvmax=CURVES.fvmax)
    act.lengthrange = [1.0 - (1.0 - lo) * OPT_M, 1.0 + (hi - 1.0) * OPT_M]
    return spec.compile()


def simulate_native(m: mujoco.MjModel, peak_vmax: float) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`simulate`, for the native muscle: times (s) and tensions (N)."""
    d = mujoco.MjData(m)
    times, forces = [], []
    while d.time < T_END - 1e-12:
        d.qpos[0] = mtu_length_m(d.time, peak_vmax)[0]
        d.qvel[0] = (d.qpos[0] - mtu_length_m(d.time - m.opt.timestep, peak_vmax)[0]) / m.opt.timestep
        d.ctrl[0] = 1.0
        times.append(d.time)
        mujoco.mj_step(m, d)
        forces.append(-d.actuator_force[0])
    return np.array(times), np.array(forces)


def native_reference(t: np.ndarray, peak_vmax: float) -> np.ndarray:
    """The native muscle's tension (N) in continuous time, activation at 1 (the transient starts
    at T_HOLD = 0.15 s, 7 activation time constants after the excitation)."""
    from hill_mj.physics.curves import mujoco_force_length, mujoco_force_velocity, mujoco_passive

    L, Ldot = np.array([mtu_length_m(x, peak_vmax) for x in t]).T
    x = 1.0 + (L - 1.0) / OPT_M  # rigid tendon: the fibre takes every change of the MTU length
    V = Ldot / (OPT_M * CURVES.vmax_Lopt_s)
    return F0_N * (mujoco_force_length(x, 0.5, 1.6) * mujoco_force_velocity(V, CURVES.fvmax)
                   + CURVES.fpmax * mujoco_passive(x, 1.6))


def test_at_5_ms_the_error_left_is_mujocos_own_velocity_lag():
    # The 4.6 % F0 of the 5 ms, 0.3 vmax transient above is not the fibre-tendon update's: MuJoCo's
    # Euler step moves a joint by dt times its new velocity, so the velocity any MuJoCo actuator
    # sees is the backward difference of its length, half a step behind the continuous one, and
    # MuJoCo's own rigid-tendon muscle under the same clamp is as far from its continuous-time
    # force (FV'(0) = 2 per vmax: 2 x 0.3 vmax x 2 pi 5 Hz x 2.5 ms = 4.7 % F0 at the peak).
    dt, peak = 5e-3, 0.3
    hill_m = build("mujoco", dt, stiffness_for_rate("mujoco", 10.0 / dt))
    mu = hill_mj.muscle(hill_m, "m")
    t, F = simulate(hill_m, peak)
    t_ref, F_ref = reference(hill_m, peak)
    moving = t >= T_HOLD
    hill_error = np.abs(F - np.interp(t, t_ref, F_ref))[moving].max() / F0_N
    tn, Fn = simulate_native(native_muscle_model(dt, mu.activation.tau_act_s, mu.activation.tau_deact_s), peak)
    native_error = np.abs(Fn - native_reference(tn, peak))[tn >= T_HOLD].max() / F0_N
    assert native_error == pytest.approx(2 * peak * 2 * math.pi * FREQ_HZ * dt / 2, rel=0.1)
    assert native_error > 0.02  # beyond 2 % F0 for MuJoCo's own muscle too
    assert hill_error <= 1.05 * native_error
    # and with the same clamp at 0.1 vmax, both are within 2 % F0
    t, F = simulate(hill_m, 0.1)
    t_ref, F_ref = reference(hill_m, 0.1)
    assert np.abs(F - np.interp(t, t_ref, F_ref)).max() / F0_N < 0.02


def _mujoco_law(lce_ref: float, vmax_L0_s: float, alpha: float, fpmax: float = 1.3, fvmax: float = 1.4) -> tuple:
    """A velocity law of MuJoCo's curves in normalised units (P0 = 1, Lopt = 1, lmin 0.5, lmax 1.6)."""
    a, b = 0.25, 0.25 * vmax_L0_s  # vmax = b P0 / a
    return (1.0, 1.0, a, b, alpha, lce_ref, 1.0, 0.0, fvmax, 10 * vmax_L0_s, 0.0, fpmax, 0.5, 1.6,
            *actuator.curve_constants(1.0, a, b, 1.0, 0.5, 1.6, fvmax, 1.0, fpmax), 0.0,
            0.0, 0.0, 0.0)  # no pennation, the linear tendon


def test_the_mujoco_curves_root_balances_the_force_within_its_tolerance_at_random_states():
    # The backward-Euler step's force balance is met within FROZEN_FORCE_TOL F0; its SE stress is then
    # that close to the exact root's (found by bracketing r(x) = x - s - dt v(x) with scipy's brentq)
    # where the tendon's stiffness dominates, and up to 10x further where the fibre's force-length
    # slope cancels much of it (measured: 7 of 2000 random states beyond FROZEN_FORCE_TOL, the
    # largest 9.9e-4 P0; holding FL at s as the first guess: 4, 2.2e-3 P0). The first guess is the
    # MTU's own velocity, here random and often far from the fibre's.
    from scipy.optimize import brentq

    rng = np.random.default_rng(7)
    errors = []
    for _ in range(1000):
        alpha = 10.0 ** rng.uniform(0.5, 3.5)  # tendon strain at F0 from 0.03 % to 32 %
        law = _mujoco_law(lce_ref=rng.uniform(0.6, 1.5), vmax_L0_s=rng.uniform(1.0, 10.0), alpha=alpha)
        s, e = rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 1.5) / alpha
        A, dt = rng.uniform(0.0, 1.0), rng.choice([5e-4, 1e-3, 2e-3, 5e-3])
        lengthening = rng.uniform(-2.0, 2.0) * law[14]
        x = actuator.solve_backward_euler(law, e, lengthening, s, A, dt)

        def r(y):
            return y - s - dt * actuator.ce_velocity(law, e, lengthening, y, A)
        span = 1.001 * dt * law[9]  # beyond the capped velocity's reach: r changes sign
        exact = brentq(r, s - span, s + span, xtol=1e-14, rtol=1e-14)
        errors.append(alpha * abs(x - exact))  # SE stress, P0
    errors = np.array(errors)
    assert np.mean(errors > actuator.FROZEN_FORCE_TOL) <= 0.01
    assert errors.max() <= 10 * actuator.FROZEN_FORCE_TOL, errors.max()


def test_a_fibre_moving_with_its_mtu_needs_one_closed_form_root_per_step(monkeypatch):
    # A stiff tendon shortening steadily on the ascending limb (FL changes by 1e-3 per step): the first
    # guess, the fibre moving with the MTU, holds FL where the root is, so one closed-form root per
    # step settles it (holding FL where the fibre starts the step would not: its error, 7e-4 F0,
    # is beyond FROZEN_FORCE_TOL).
    calls = []
    original = actuator._mujoco_frozen_root
    monkeypatch.setattr(actuator, "_mujoco_frozen_root", lambda *args: calls.append(1) or original(*args))
    alpha, dt, speed = 500.0, 2e-3, 0.3  # speed: MTU shortening, L0/s
    law = _mujoco_law(lce_ref=0.8, vmax_L0_s=1.5, alpha=alpha)
    A, s, e = 0.5, 0.0, 0.0
    steps = 0
    for k in range(200):
        x = actuator.solve_backward_euler(law, e, -speed, s, A, dt)
        if k >= 100:  # past the transient to the steady force
            steps += 1
        else:
            calls.clear()
        s, e = x, e - dt * speed
    assert len(calls) == steps
    fl = lambda y: actuator._mujoco_force_length((0.8 - y), 0.5, 1.6, *law[17:21])
    assert A * abs(fl(s) - fl(s - dt * speed)) * law[8] > 5 * actuator.FROZEN_FORCE_TOL
