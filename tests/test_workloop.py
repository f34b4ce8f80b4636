"""Work loops against an independent solver (DOP853 on the same ODE), a closed form, the energy balance,
and every bad input refused; the CLI's work-loop command."""

import csv
import io
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hill_mj
from hill_mj import NotSettledError, ProtocolError
from hill_mj.physics import energetics
from hill_mj.cli import main
from hill_mj.protocols.workloop import DEFAULT_PERIODIC_RTOL, WORK_LOOP_COLUMNS, maxwell_net_work, stimulus_excitation, work_loop

#: (fiber, frequency Hz, strain amplitude L0): slow and fast fibre, several frequencies and amplitudes.
LOOPS = [("soleus", 10.0, 0.05), ("soleus", 2.0, 0.05), ("edl", 10.0, 0.05), ("edl", 5.0, 0.02)]
CYCLES = 4
#: The check of the issue: net work per cycle within 0.5 % of the independent solution at 1 ms.
NET_WORK_RTOL = 5e-3


def reference(p, frequency_Hz, amplitude_L0, cycles):
    """Net work and heat per cycle (mN/mm²·L0) of the same ODE, solved by DOP853 with the work and the
    heat as extra states: ds/dt = v_ce(P), dW/dt = -P dL/dt, dH/dt = max(k + a v_ce, 0),
    P = max(alpha (L - 1 + s), 0), L(t) = 1 + e sin(2 pi f t) (the smooth sinusoid, not MuJoCo's
    straight lines between steps)."""
    w = 2 * math.pi * frequency_Hz
    alpha, P0, a, b, k = p.alpha_mN_mm2_per_L0, p.P0_mN_mm2, p.a_mN_mm2, p.b_L0_s, p.k_power_density

    def rhs(t, y):
        L, dL = 1 + amplitude_L0 * math.sin(w * t), amplitude_L0 * w * math.cos(w * t)
        P = max(alpha * (L - 1 + y[0]), 0.0)
        v = b * (P0 - P) / (a + P)
        return [v, -P * dL, max(k + a * v, 0.0)]

    T = 1 / frequency_Hz
    sol = solve_ivp(rhs, (0, cycles * T), [0.0, 0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13,
                    t_eval=T * np.arange(cycles + 1), max_step=T / 40)
    assert sol.success
    return np.diff(sol.y[1]), np.diff(sol.y[2])


@pytest.fixture(scope="module")
def references():
    return {loop: reference(hill_mj.preset(loop[0]), loop[1], loop[2], CYCLES) for loop in LOOPS}


def left_sum_work(loop):
    """The old Trace.work_mJ_g: the left Riemann sum of P v over steps, per cycle, mN/mm²·L0."""
    tr = loop.trace
    steps = tr.force_mN_mm2[:-1] * tr.velocity_L0_s[:-1] * np.diff(tr.time_s)
    cycles = [loop.cycle_samples(k) for k in range(loop.cycles)]
    return np.array([steps[c.start:c.stop - 1].sum() for c in cycles])


@pytest.mark.parametrize("loop", LOOPS, ids=lambda x: "-".join(map(str, x)))
@pytest.mark.parametrize("integrator, dt", [("rk4", 1e-3), ("rk4", 1e-4), ("euler", 1e-4)])
def test_net_work_per_cycle_matches_the_independent_solver(loop, integrator, dt, references, record_property):
    fiber, f, e = loop
    result = work_loop(hill_mj.preset(fiber), frequency_Hz=f, strain_amplitude_L0=e, cycles=CYCLES, dt_s=dt,
                       integrator=integrator)
    net, heat = references[loop]
    rel = np.abs(result.net_work_mN_mm2_L0 / net - 1)
    record_property("max_relative_error", float(rel.max()))
    assert np.all(rel < NET_WORK_RTOL), rel
    np.testing.assert_allclose(result.heat_mN_mm2_L0, heat, rtol=NET_WORK_RTOL)
    if dt == 1e-3:  # the old left sum fails the same check on the same samples
        old = np.abs(left_sum_work(result) / net - 1)
        assert np.all(old > NET_WORK_RTOL), old


def test_euler_at_1ms_is_first_order(references):
    """Explicit Euler's own state error at 1 ms: up to 1.36 % in the net work of a cycle after the first
    (EDL), 5.2 % in the first, where the force rises from rest; tenfold less at 0.1 ms, every cycle. The
    work formula adds nothing to it: it is the exact work of Euler's path."""
    for loop in LOOPS:
        fiber, f, e = loop
        errors = [np.abs(work_loop(hill_mj.preset(fiber), frequency_Hz=f, strain_amplitude_L0=e, cycles=CYCLES,
                                   dt_s=dt, integrator="euler").net_work_mN_mm2_L0 / references[loop][0] - 1)
                  for dt in (1e-3, 1e-4)]
        assert errors[0][0] < 0.055 and np.all(errors[0][1:] < 0.014), (loop, errors)
        assert 8 < errors[0].max() / errors[1].max() < 12, (loop, errors)


def _balance_residuals(result, work=None):
    """Per cycle: (heat + net work + change of SE energy) / ∫ (k + b (P0 - P)) dt - 1 (Hill 1938, full activation)."""
    p, tr = result.params, result.trace
    work = result.net_work_mN_mm2_L0 if work is None else work
    out = []
    for k in range(result.cycles):
        sl = result.cycle_samples(k)
        t, P = tr.time_s[sl], tr.force_mN_mm2[sl]
        rate = energetics.total_energy_rate(p, P)
        total = np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))
        se = energetics.se_energy(p, P[-1]) - energetics.se_energy(p, P[0])
        out.append((result.heat_mN_mm2_L0[k] + work[k] + se) / total - 1)
    return np.abs(out)


@pytest.mark.parametrize("loop", LOOPS, ids=lambda x: "-".join(map(str, x)))
def test_energy_balance_closes_over_every_cycle(loop):
    """Heat + work at the MTU ends + change of SE energy = ∫ (k + b (P0 - P)) dt per cycle: within 3e-4
    under RK4 at 1 ms (measured 2.9e-4 at worst), second order; 1.2 % under Euler at 1 ms, first order.
    With the old left-sum work it is off by 0.1 % (EDL, 2 % at 5 Hz) to 18 % (soleus, 5 % at 10 Hz) under RK4
    at 1 ms, in every cycle more than three times that tolerance."""
    fiber, f, e = loop
    p = hill_mj.preset(fiber)
    run = lambda dt, integrator: work_loop(p, frequency_Hz=f, strain_amplitude_L0=e, cycles=CYCLES, dt_s=dt,  # noqa: E731
                                           integrator=integrator)
    rk4 = [run(dt, "rk4") for dt in (1e-3, 2e-4)]
    r1, r2 = (_balance_residuals(r).max() for r in rk4)
    assert r1 < 3e-4 and r1 / r2 > 0.8 * 5**2, (r1, r2)
    euler = _balance_residuals(run(1e-3, "euler")).max()
    assert euler < 0.0125
    assert _balance_residuals(rk4[0], left_sum_work(rk4[0])).min() > 3 * 3e-4


@pytest.mark.parametrize("fiber, frequency_Hz", [("edl", 0.5), ("soleus", 2.0), ("edl", 2.0), ("edl", 20.0)])
def test_small_loops_are_a_maxwell_element(fiber, frequency_Hz):
    """Amplitude 1e-3 L0: the net work of the periodic loop equals -pi e² alpha w tau / (1 + (w tau)²)
    (w tau from 0.2 to 8.5), at 1000 steps per cycle or 1 ms, to 2e-4; measured up to 9.5e-5
    (the rest is the amplitude's nonlinearity)."""
    p = hill_mj.preset(fiber)
    result = work_loop(p, frequency_Hz=frequency_Hz, strain_amplitude_L0=1e-3, dt_s=min(1e-3, 1e-3 / frequency_Hz))
    assert result.steady
    closed = float(energetics.to_mJ_per_g(p, maxwell_net_work(p, frequency_Hz, 1e-3)))
    assert result.steady_net_work_mJ_g == pytest.approx(closed, rel=2e-4)


def test_until_periodic_stops_within_its_tolerance():
    """The periodicity estimate is honest: 60 cycles later the net work has moved by less than
    2 × periodic_rtol of it (soleus at 10 Hz needs 28 cycles: its loop relaxes slowly)."""
    p = hill_mj.preset("soleus")
    auto = work_loop(p, frequency_Hz=10.0, strain_amplitude_L0=0.05)
    long = work_loop(p, frequency_Hz=10.0, strain_amplitude_L0=0.05, cycles=60)
    assert auto.steady and long.steady and 10 < auto.cycles < 60
    # The same run (up to the rounding of the clamp's times at a segment's start).
    np.testing.assert_allclose(long.net_work_mN_mm2_L0[:auto.cycles], auto.net_work_mN_mm2_L0, rtol=1e-9)
    drift = abs(long.net_work_mN_mm2_L0[-1] / auto.net_work_mN_mm2_L0[-1] - 1)
    assert drift < 2 * DEFAULT_PERIODIC_RTOL
    assert auto.periodic[-1] and not auto.periodic[:3].any()


def test_a_loop_that_is_not_periodic_is_marked_and_refused_as_a_plain_value(tmp_path):
    result = work_loop(hill_mj.preset("soleus"), frequency_Hz=10.0, strain_amplitude_L0=0.05, cycles=4)
    assert not result.steady and not result.periodic.any()
    with pytest.raises(NotSettledError, match=r"last of 4 cycles is not periodic .* run more cycles"):
        result.steady_net_work_mJ_g
    with pytest.raises(NotSettledError, match="mean power"):
        result.steady_mean_power_mW_g
    path = result.to_csv(tmp_path / "wl.csv")
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == WORK_LOOP_COLUMNS
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(data[:, WORK_LOOP_COLUMNS.index("periodic")], 0.0)
    np.testing.assert_array_equal(data[:, 0], [1, 2, 3, 4])


def test_units_and_columns():
    p = hill_mj.preset("edl")
    result = work_loop(p, frequency_Hz=5.0, strain_amplitude_L0=0.02)
    density = 1000 / 1060  # mJ/g per mN/mm²·L0
    np.testing.assert_allclose(result.net_work_mJ_g, result.net_work_mN_mm2_L0 * density, rtol=1e-14)
    np.testing.assert_allclose(result.mean_power_mW_g, result.net_work_mJ_g * 5.0, rtol=1e-14)
    np.testing.assert_allclose(result.cycle_start_s, 0.2 * np.arange(result.cycles), rtol=1e-14)
    # The per-cycle works add up to the trace's cumulative work (trapezoid, mJ/g).
    assert result.net_work_mJ_g.sum() == pytest.approx(result.trace.work_mJ_g[-1], rel=1e-9)
    assert result.meta["protocol"] == "work_loop" and result.meta["frequency_Hz"] == 5.0
    # A fully active Hill muscle absorbs work once its force has risen (the first cycle, from rest, need not).
    assert np.all(result.net_work_mJ_g[1:] < 0)
    with pytest.raises(KeyError, match="unknown work-loop column 'work'"):
        result.column("work")


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(frequency_Hz=0.0), ProtocolError, r"frequency_Hz = 0\.0 Hz: must be a finite number in \(0, inf\)"),
    (dict(frequency_Hz=math.nan), ProtocolError, "frequency_Hz = nan Hz"),
    (dict(frequency_Hz=True), ProtocolError, "frequency_Hz = True"),
    (dict(frequency_Hz="5"), ProtocolError, "frequency_Hz = '5'"),
    (dict(frequency_Hz=60.0), ProtocolError, r"gives 16\.7 steps per cycle; at least 20 are needed: lower the "
                                             r"frequency to at most 50 Hz or use dt_s <= 0\.000833 s"),
    (dict(strain_amplitude_L0=0.0), ProtocolError, r"strain_amplitude_L0 = 0\.0 L0: must be a finite number in \(0, 0\.7\)"),
    (dict(strain_amplitude_L0=0.7), ProtocolError, r"strain_amplitude_L0 = 0\.7 L0"),
    (dict(strain_amplitude_L0=-0.05), ProtocolError, r"strain_amplitude_L0 = -0\.05 L0"),
    (dict(cycles=3), ProtocolError, r"cycles = 3: must be None \(until periodic\) or an integer in \[4, 200\]"),
    (dict(cycles=4.0), ProtocolError, r"cycles = 4\.0"),
    (dict(cycles=201), ProtocolError, r"cycles = 201"),
    (dict(phase=0.1), ProtocolError, r"phase = 0\.1: without activation dynamics the MTU rig's muscle is maximally active"),
    (dict(duty=0.5), ProtocolError, r"duty = 0\.5: without activation dynamics .* leave phase and duty unset, or give "
                                    r"activation="),
    (dict(periodic_rtol=0.0), ProtocolError, r"periodic_rtol = 0\.0: must be a finite number in \(0, 1\)"),
    (dict(dt_s=-1e-3), ProtocolError, r"dt_s = -0\.001 s"),
    (dict(frequency_Hz=0.01, cycles=200), ProtocolError, r"200 cycles at 0\.01 Hz .* 20,000,000 steps, more than 5,000,000"),
    (dict(integrator="rk5"), ProtocolError, "integrator = 'rk5': choose one of"),
])
def test_bad_arguments_are_refused(kwargs, error, match):
    args = dict(frequency_Hz=5.0, strain_amplitude_L0=0.05, **{k: v for k, v in kwargs.items()
                                                                if k not in ("frequency_Hz", "strain_amplitude_L0")})
    args.update({k: v for k, v in kwargs.items() if k in ("frequency_Hz", "strain_amplitude_L0")})
    with pytest.raises(error, match=match):
        work_loop(hill_mj.preset("soleus"), **args)


def test_an_excitation_needs_activation_dynamics():
    sim = hill_mj.Simulation(hill_mj.preset("edl"))
    with pytest.raises(ProtocolError, match="an excitation was given, but the rig's muscle has no activation dynamics"):
        sim.run(hill_mj.Sinusoid(5.0, 0.05), 0.1, excitation=lambda t: np.ones_like(t))
    sim = hill_mj.Simulation(hill_mj.preset("edl"), activation=hill_mj.ACTIVATION_PRESETS["edl"])
    with pytest.raises(ProtocolError, match=r"one value in \[0, 1\] per time .* values 2 to 2"):
        sim.run(hill_mj.Sinusoid(5.0, 0.05), 0.1, excitation=lambda t: np.full_like(t, 2.0))
    assert work_loop(hill_mj.preset("edl"), frequency_Hz=5.0, strain_amplitude_L0=0.05, cycles=np.int64(4)).cycles == 4


# --- stimulated loops (activation dynamics) ---------------------------------------------------------

#: add_muscle's lengthening branch (its docstring): plateau F, yield time constant, speed limit in Vmax.
ECCENTRIC_PLATEAU, YIELD_TIME_S, SPEED_LIMIT_VMAX = 1.8, 0.005, 10.0


def stimulated_reference(p, act, f, e, phase, duty, first_cycle, s0, A0, cycles):
    """Net work per cycle of a stimulated loop by DOP853 from the state (s0, A0) at the start of cycle
    ``first_cycle`` (0-based): ds/dt = v_ce, dW/dt = -P dL/dt and Millard's dA/dt = (u - A)/tau, with the
    CE law of add_muscle's docstring (Hill's hyperbola below q P0, q = A; above it the lengthening branch
    v_e (q P0 - P)/(F q P0 - P), v_e = b (F - 1) q P0/(a + q P0), never below the yield floor
    -max(dL/dt, 0) - (P - q P0)/(alpha tau_y)); integrated piecewise between the stimulus edges."""
    w = 2 * math.pi * f
    alpha, P0, a, b = p.alpha_mN_mm2_per_L0, p.P0_mN_mm2, p.a_mN_mm2, p.b_L0_s
    vcap = SPEED_LIMIT_VMAX * p.Vmax_L0_s

    def rhs(t, y, u):
        s, _, A = y
        L, dL = 1 + e * math.sin(w * t), e * w * math.cos(w * t)
        P = max(alpha * (L - 1 + s), 0.0)
        q = min(max(A, 0.0), 1.0)
        qP0 = q * P0
        if P > qP0:
            floor = -max(dL, 0.0) - (P - qP0) / (alpha * YIELD_TIME_S)
            den = ECCENTRIC_PLATEAU * qP0 - P
            v = b * (ECCENTRIC_PLATEAU - 1) * qP0 / (a + qP0) * (qP0 - P) / den if den > 0 else floor
            v = max(v, floor)
        else:
            v = b * (qP0 - P) / (a + P)
        v = min(max(v, -vcap), vcap)
        tau = act.tau_act_s * (0.5 + 1.5 * q) if u > A else act.tau_deact_s / (0.5 + 1.5 * q)
        return [v, -P * dL, (u - A) / tau]

    T = 1 / f
    end = (first_cycle + cycles) * T
    edges = sorted({T * (first_cycle + k + x) for k in range(cycles + 1) for x in (0.0, phase, (phase + duty) % 1.0)})
    edges = [x for x in edges if x <= end + 1e-12]
    y, work = [s0, 0.0, A0], [0.0]
    for t0, t1 in zip(edges[:-1], edges[1:]):
        u = 1.0 if (t0 / T - phase + 1e-9) % 1.0 < duty else 0.0
        sol = solve_ivp(rhs, (t0, t1), y, args=(u,), method="DOP853", rtol=1e-10, atol=1e-12)
        assert sol.success
        y = sol.y[:, -1]
        if abs(t1 / T - round(t1 / T)) < 1e-9:
            work.append(y[1])
    return np.diff(work)


#: (fiber, Hz, amplitude, phase, duty, sign of the net work): stimulated mostly while shortening (positive
#: work) or while being stretched (negative).
STIMULATED = [("edl", 5.0, 0.05, 0.1, 0.4, 1), ("edl", 5.0, 0.05, 0.5, 0.4, -1), ("edl", 10.0, 0.05, 0.2, 0.3, -1),
              ("soleus", 2.0, 0.03, 0.05, 0.3, 1)]


@pytest.mark.parametrize("loop", STIMULATED, ids=lambda x: "-".join(map(str, x)))
@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_stimulated_net_work_matches_the_independent_solver(loop, dt):
    """RK4: cycles 2-4 within 0.5 % of DOP853 started from MuJoCo's state at the start of cycle 2 (measured
    2.3e-4 at 1 ms, 1e-5 at 0.1 ms). The first cycle starts from a fully relaxed muscle, whose SE force
    sits at P = 0, where the relaxed CE's law jumps (the CE follows a stretch only once P > 0): there any
    fixed step is first order (6 % of that cycle's small net work at 1 ms for EDL at 10 Hz, 0.7 % at 0.1 ms)."""
    fiber, f, e, phase, duty, sign = loop
    p, act = hill_mj.preset(fiber), hill_mj.ACTIVATION_PRESETS[fiber]
    result = work_loop(p, frequency_Hz=f, strain_amplitude_L0=e, activation=act, phase=phase, duty=duty, cycles=4,
                       dt_s=dt)
    tr = result.trace
    i = result.cycle_samples(1).start
    net = stimulated_reference(p, act, f, e, phase, duty, 1, p.Lce0_L0 - tr.ce_length_L0[i], tr.activation[i], 3)
    np.testing.assert_allclose(result.net_work_mN_mm2_L0[1:], net, rtol=NET_WORK_RTOL)
    assert np.all(np.sign(net) == sign)


def test_stimulus_and_the_trace_of_a_stimulated_loop(tmp_path):
    """The excitation is 1 for duty of each cycle from phase on, sampled at step starts; the trace carries
    the activation and excitation, and its CE velocity is the callback's (under Euler, the CE length moves
    by exactly dt × it each step)."""
    p, act = hill_mj.preset("edl"), hill_mj.ACTIVATION_PRESETS["edl"]
    result = work_loop(p, frequency_Hz=10.0, strain_amplitude_L0=0.05, activation=act, phase=0.2, duty=0.3,
                       cycles=4, integrator="euler")
    tr = result.trace
    u = tr.excitation[:-1].reshape(4, 100)
    np.testing.assert_array_equal(u, np.tile((np.arange(100) >= 20) & (np.arange(100) < 50), (4, 1)))
    np.testing.assert_array_equal(stimulus_excitation(np.array([0.0, 0.02, 0.0499, 0.05, 0.12]), 10.0, 0.2, 0.3),
                                  [0, 1, 1, 0, 1])
    assert tr.activation[0] == 0.0 and 0.8 < tr.activation.max() < 1.0
    np.testing.assert_allclose(-np.diff(tr.ce_length_L0), 1e-3 * tr.ce_velocity_L0_s[:-1], rtol=1e-9, atol=1e-13)
    header = open(tr.to_csv(tmp_path / "t.csv")).readline().strip().split(",")
    assert header[-2:] == ["activation", "excitation"]
    assert result.meta["stimulus"] == {"phase": 0.2, "duty": 0.3, "tau_act_s": 0.01, "tau_deact_s": 0.04}


@pytest.mark.parametrize("kwargs, match", [
    (dict(phase=0.1), r"phase = 0\.1, duty = None: a stimulated work loop \(activation given\) needs both"),
    (dict(duty=0.5), r"phase = None, duty = 0\.5"),
    (dict(phase=1.0, duty=0.5), r"phase = 1\.0 of the cycle: must be a finite number in \[0, 1\)"),
    (dict(phase=-0.1, duty=0.5), r"phase = -0\.1 of the cycle"),
    (dict(phase=0.1, duty=0.0), r"duty = 0\.0 of the cycle: must be a finite number in \(0, 1\]"),
    (dict(phase=0.1, duty=1.5), r"duty = 1\.5 of the cycle"),
])
def test_bad_stimuli_are_refused(kwargs, match):
    with pytest.raises(ProtocolError, match=match):
        work_loop(hill_mj.preset("edl"), frequency_Hz=5.0, strain_amplitude_L0=0.05,
                  activation=hill_mj.ACTIVATION_PRESETS["edl"], **kwargs)
    with pytest.raises(TypeError, match="activation must be a hill_mj.Activation or None, got str"):
        work_loop(hill_mj.preset("edl"), frequency_Hz=5.0, strain_amplitude_L0=0.05, activation="edl", phase=0.1,
                  duty=0.5)


# --- the command line ------------------------------------------------------------------------------


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), output=out, errors=err)
    return code, out.getvalue(), err.getvalue()


def test_cli_work_loop(tmp_path):
    paths = {k: tmp_path / f"wl.{k}" for k in ("csv", "png", "rrd")}
    code, out, err = run("work-loop", "--fiber", "edl", "--frequency", "5", "--amplitude", "0.02",
                         "--csv", str(paths["csv"]), "--trace-csv", str(tmp_path / "trace.csv"),
                         "--plot", str(paths["png"]), "--rrd", str(paths["rrd"]))
    assert code == 0, err
    expected = work_loop(hill_mj.preset("edl"), frequency_Hz=5.0, strain_amplitude_L0=0.02)
    assert f"{expected.steady_net_work_mJ_g:.5g} mJ/g" in out and f"{expected.steady_mean_power_mW_g:.5g} mW/g" in out
    assert "periodic" in out and "absorbed" in out
    with open(paths["csv"], newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == WORK_LOOP_COLUMNS and len(rows) == expected.cycles + 1
    np.testing.assert_allclose(np.array(rows[1:], dtype=float)[:, 2], expected.net_work_mJ_g, rtol=1e-11)
    for path in (*paths.values(), tmp_path / "trace.csv"):
        assert path.stat().st_size > 0, path


def test_cli_stimulated_work_loop():
    code, out, err = run("work-loop", "--fiber", "edl", "--frequency", "5", "--amplitude", "0.05", "--phase", "0.1",
                         "--duty", "0.4")
    assert code == 0, err
    act = hill_mj.ACTIVATION_PRESETS["edl"]
    expected = work_loop(hill_mj.preset("edl"), frequency_Hz=5.0, strain_amplitude_L0=0.05, activation=act, phase=0.1,
                         duty=0.4)
    assert f"net work {expected.steady_net_work_mJ_g:.5g} mJ/g" in out and "done by the muscle" in out
    assert "stimulated from 0.1 to 0.5 of each cycle" in out and "tau_act 0.01 s, tau_deact 0.04 s" in out


def test_cli_marks_a_loop_that_is_not_periodic():
    code, out, err = run("work-loop", "--fiber", "soleus", "--frequency", "10", "--amplitude", "0.05", "--cycles", "4")
    assert code == 0, err
    assert "NOT periodic" in out and "not periodic" in err


@pytest.mark.parametrize("argv, match", [
    (["--frequency", "0"], r"frequency_Hz = 0\.0 Hz: must be a finite number in \(0, inf\)"),
    (["--amplitude", "0.8"], r"strain_amplitude_L0 = 0\.8 L0"),
    (["--phase", "0.25"], r"phase = 0\.25, duty = None: a stimulated work loop \(activation given\) needs both"),
    (["--cycles", "2"], r"cycles = 2"),
    (["--set", "b=-1"], r"HillParams\.b_L0_s = -1\.0"),
    (["--csv", "x.csv", "--trace-csv", "x.csv"], r"the time-series CSV and the CSV are the same file"),
])
def test_cli_bad_input_exits_2(argv, match, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = {"--frequency": "5", "--amplitude": "0.05"}
    code, out, err = run("work-loop", *[x for k, v in args.items() if k not in argv for x in (k, v)], *argv)
    assert code == 2
    assert "Traceback" not in err
    assert __import__("re").search(match, err), err
    assert list(tmp_path.iterdir()) == []


def test_readme_work_loop_command_prints_what_readme_shows(tmp_path, monkeypatch):
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme[readme.index("## Work loops"):]
    command = re.search(r"```bash\n(hill-mj work-loop [^\n]*)\n```", section).group(1)
    shown = re.search(r"```\n(cycle .*?)```", section, re.S).group(1).splitlines()
    monkeypatch.chdir(tmp_path)
    code, out, err = run(*command.split()[1:])
    assert code == 0, err
    printed = out.splitlines()
    assert printed[1] == shown[0] and printed[2] == shown[1]
    assert shown[-1] in printed and shown[-2] in printed
    assert (tmp_path / "loop.csv").exists() and (tmp_path / "loop.png").exists()


def test_the_heat_rate_column_integrates_to_the_heat_mujoco_integrated_under_umbergers_model():
    # Umberger's activation term reads the excitation and its work term the CE stress: the trace's
    # heat-rate column must use the same state the callback used, so that its integral over a
    # stimulated loop is the heat in act (first order in dt: the excitation switches within a step).
    from hill_mj.physics import energetics

    p = hill_mj.preset("edl")
    r = hill_mj.work_loop(p, frequency_Hz=5.0, strain_amplitude_L0=0.02, cycles=4, activation=hill_mj.Activation(),
                          phase=0.1, duty=0.4, heat_model=energetics.umberger2003("edl"), dt_s=1e-4)
    tr = r.trace
    integral = np.sum(0.5 * (tr.heat_rate_mW_g[1:] + tr.heat_rate_mW_g[:-1]) * np.diff(tr.time_s))
    assert integral == pytest.approx(tr.heat_mJ_g[-1], rel=1e-3)


def test_work_loop_takes_a_preset_name_like_the_other_protocols():
    by_name = hill_mj.work_loop("soleus", frequency_Hz=5.0, strain_amplitude_L0=0.02, cycles=4)
    by_params = hill_mj.work_loop(hill_mj.preset("soleus"), frequency_Hz=5.0, strain_amplitude_L0=0.02, cycles=4)
    assert np.array_equal(by_name.net_work_mJ_g, by_params.net_work_mJ_g)
    with pytest.raises(hill_mj.ParameterError, match="work_loop: params = 'SOL'"):
        hill_mj.work_loop("SOL", frequency_Hz=5.0, strain_amplitude_L0=0.02, cycles=4)
