"""The protocols against closed-form Hill results: steady force, isometric rise, heat, energy balance."""

import math

import numpy as np
import pytest

import hill_mj
from hill_mj import NotSettledError, ProtocolError, SimulationError
from hill_mj.physics import energetics, hill
from hill_mj.protocols.rig import DEFAULT_STEADY_RTOL, ISOTONIC_STEADY_RTOL, remaining_error_bound

# Ten velocities from 0.05 to 0.95 Vmax. The steady force is read where the criterion of
# hill_mj.protocols.rig says it has settled (estimated remaining error < 1e-7 of P), so the
# 1e-6 tolerance below leaves a factor of 10 for the estimate.
FRACTIONS_OF_VMAX = np.linspace(0.05, 0.95, 10)
STEADY_RTOL_IN_TESTS = 1e-6

# User-fitted and unusual parameters: a/P0 from 0.1 to 0.6, b from 0.3x to 3x the preset's.
UNUSUAL = [
    ("soleus", {}), ("edl", {}), ("holmes2006", {}),
    ("soleus", {"a_rel": 0.1}), ("edl", {"a_rel": 0.45}), ("edl", {"a_rel": 0.6}), ("holmes2006", {"a_rel": 0.6}),
    ("soleus", {"b_factor": 0.3}), ("edl", {"b_factor": 3.0}), ("holmes2006", {"b_factor": 3.0}),
    ("soleus", {"a_rel": 0.6, "b_factor": 3.0}),
]


def _unusual(fiber, change):
    p = hill_mj.preset(fiber)
    return p.replace(a=change.get("a_rel", p.a_rel) * p.P0_mN_mm2, b=change.get("b_factor", 1.0) * p.b_L0_s)


def test_steady_force_matches_hill_at_ten_velocities(params, record_property):
    v = FRACTIONS_OF_VMAX * params.Vmax_L0_s
    curve = hill_mj.force_velocity(params, v)
    expected = hill.steady_force(params, v)
    rel = np.abs(curve.force_mN_mm2 - expected) / expected
    record_property("max_relative_error", float(rel.max()))
    record_property("max_shortening_distance_L0", float(curve.shortening_distance_L0.max()))
    assert np.all(rel < STEADY_RTOL_IN_TESTS), rel
    assert np.all(curve.steady_error_estimate <= DEFAULT_STEADY_RTOL)
    # Each run needed a stated distance, and never more than the MTU has before L reaches Lse0.
    assert np.all((curve.shortening_distance_L0 > 0) & (curve.shortening_distance_L0 < 1 - params.Lse0_L0))
    np.testing.assert_allclose(curve.force_rel, expected / params.P0_mN_mm2, rtol=STEADY_RTOL_IN_TESTS)
    np.testing.assert_allclose(curve.velocity_rel, FRACTIONS_OF_VMAX, rtol=1e-14)


@pytest.mark.parametrize("integrator", ["euler", "implicitfast"])
def test_other_integrators_give_the_same_steady_forces(integrator):
    # Euler and implicitfast integrate act explicitly; their fixed point is Hill's P(v) too.
    p = hill_mj.HillParams.edl()
    v = np.array([0.1, 0.5, 0.9]) * p.Vmax_L0_s
    rk4 = hill_mj.force_velocity(p, v, integrator="rk4").force_mN_mm2
    other = hill_mj.force_velocity(p, v, integrator=integrator).force_mN_mm2
    np.testing.assert_allclose(other, hill.steady_force(p, v), rtol=STEADY_RTOL_IN_TESTS)
    np.testing.assert_allclose(other, rk4, rtol=STEADY_RTOL_IN_TESTS)


def test_steady_force_does_not_depend_on_the_time_step():
    p = hill_mj.HillParams.soleus()
    v = 0.3 * p.Vmax_L0_s
    forces = [hill_mj.isovelocity(p, v, dt_s=dt, integrator="euler").meta["steady_force_mN_mm2"]
              for dt in (0.002, 0.001, 0.0005)]
    np.testing.assert_allclose(forces, float(hill.steady_force(p, v)), rtol=STEADY_RTOL_IN_TESTS)


def _rise_error(p, dt, integrator, duration=0.5):
    tr = hill_mj.isometric(p, duration_s=duration, dt_s=dt, integrator=integrator)
    return float(np.max(np.abs(tr.force_mN_mm2 - hill.isometric_force(p, tr.time_s)))) / p.P0_mN_mm2


def test_isometric_rise_within_one_percent_at_1ms(params, record_property):
    # The default integrator (RK4) at 1 ms: max |P - P(t)| over the rise, relative to P0.
    error = _rise_error(params, 0.001, "rk4")
    record_property("rk4_1ms_max_error_rel_P0", error)
    assert error < 0.01
    assert error < 1e-5  # in fact far inside it


def test_isometric_rise_times_match_the_closed_form(params):
    # 0.1 ms samples, so that interpolating between them costs less than the tolerance.
    tr = hill_mj.isometric(params, duration_s=2.0, dt_s=1e-4)
    for fraction in (0.1, 0.5, 0.9, 0.99):
        level = fraction * params.P0_mN_mm2
        t_sim = float(np.interp(level, tr.force_mN_mm2, tr.time_s))
        assert t_sim == pytest.approx(float(hill.isometric_rise_time(params, level)), rel=1e-3)


@pytest.mark.parametrize("integrator, order", [("euler", 1), ("rk4", 4)])
def test_isometric_rise_converges_as_dt_shrinks(params, integrator, order, record_property):
    dts = (0.002, 0.001, 0.0005)
    errors = [_rise_error(params, dt, integrator) for dt in dts]
    record_property("errors", errors)
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    # Halving dt divides the error by about 2**order (allow 20 %).
    for r in ratios:
        assert 0.8 * 2**order < r < 1.25 * 2**order, (errors, ratios)
    if integrator == "euler":
        # Explicit Euler at 1 ms: within 1 % of P0 for soleus and Holmes, 1.1 % for EDL (stated in README).
        assert errors[1] < 0.012


def test_isometric_heat_slope_is_k(params):
    tr = hill_mj.isometric(params, duration_s=8.0)
    late = tr.time_s > 6.0
    assert tr.force_mN_mm2[late].min() > 0.999 * params.P0_mN_mm2
    slope = np.polyfit(tr.time_s[late], tr.heat_mJ_g[late], 1)[0]
    assert slope == pytest.approx(params.k_mW_g, rel=1e-4)


@pytest.mark.parametrize("integrator", ["euler", "rk4", "implicitfast"])
def test_heat_is_maintenance_plus_a_times_shortening(params, integrator):
    """H = k t + a (Lce0 - Lce) exactly: MuJoCo integrates heat and CE length with one scheme."""
    v = 0.3 * params.Vmax_L0_s
    tr = hill_mj.isovelocity(params, v, duration_s=0.3 / v, hold_s=0.2, integrator=integrator)
    expected = params.k_power_density * tr.time_s + params.a_mN_mm2 * (params.Lce0_L0 - tr.ce_length_L0)
    np.testing.assert_allclose(tr.heat_density, expected, rtol=1e-12, atol=1e-12)


def test_energy_balance_to_round_off_under_euler(params):
    """Heat + CE work equals the integrated total energy rate k + b (P0 - P), to round-off.

    Under explicit Euler each step adds dt × the rates at its start, so the left sums below are
    exactly what MuJoCo integrated.
    """
    v = 0.4 * params.Vmax_L0_s
    tr = hill_mj.isovelocity(params, v, duration_s=0.3 / v, hold_s=0.3, integrator="euler")
    dt = np.diff(tr.time_s)
    P, v_ce = tr.force_mN_mm2[:-1], tr.ce_velocity_L0_s[:-1]
    ce_work = np.sum(P * v_ce * dt)
    total = np.sum(energetics.total_energy_rate(params, P) * dt)
    assert tr.heat_density[-1] + ce_work == pytest.approx(total, rel=1e-12)


@pytest.mark.parametrize("integrator, order", [("euler", 1), ("rk4", 2)])
def test_energy_balance_through_the_series_elastic_element(integrator, order):
    """Heat + work at the MTU ends + SE energy = integral of k + b (P0 - P), as dt -> 0.

    The work and the integral are trapezoid sums of the sampled rates, so the residual shrinks
    with the integrator's order (RK4's is limited by the trapezoid rule, order 2).
    """
    p = hill_mj.HillParams.soleus()
    residuals = []
    for dt in (0.001, 0.0005):
        tr = hill_mj.isovelocity(p, 0.5, duration_s=0.5, hold_s=0.3, dt_s=dt, integrator=integrator)
        t, P, v = tr.time_s, tr.force_mN_mm2, tr.velocity_L0_s
        trap = lambda y: np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t))  # noqa: E731
        work = np.sum(0.5 * (P[1:] + P[:-1]) * v[:-1] * np.diff(t))  # v is constant over each step
        total = trap(energetics.total_energy_rate(p, P))
        se = float(energetics.se_energy(p, P[-1] - 0.0) - energetics.se_energy(p, P[0]))
        residuals.append(abs(tr.heat_density[-1] + work + se - total) / total)
    assert residuals[0] < 2e-3
    assert residuals[0] / residuals[1] > 0.8 * 2**order


def test_divergence_stops_with_when_and_why_and_keeps_the_trace():
    p = hill_mj.HillParams.edl().replace(alpha=1e6)  # a loop 500x stiffer than Euler at 1 ms can take
    with pytest.warns(RuntimeWarning, match="longer than the fastest CE–SE time constant"):
        with pytest.raises(SimulationError, match=r"diverged at t = 0\.\d+ s \(step \d+\): the force keeps swinging") as info:
            hill_mj.isometric(p, duration_s=1.0, integrator="euler")
    trace = info.value.trace
    assert 10 < len(trace) < 1000 and np.all(np.isfinite(trace.force_mN_mm2))
    assert "use a smaller dt" in str(info.value)


def test_a_muscle_that_cannot_settle_says_the_CE_ran_out_and_what_to_change():
    # A soft SE (stretch 0.5 L0 at P0) leaves the CE 0.2 L0 at the plateau and relaxes 5x more slowly.
    p = hill_mj.HillParams.edl().replace(alpha=2 * 172.2)
    with pytest.raises(NotSettledError, match=r"not steady within steady_rtol = 1e-07 .* the CE ran out of length: "
                                              r"it shortened from 0.20\d+ L0 to 0.00\d+ L0 .*attempt 4, released") as info:
        hill_mj.isovelocity(p, 0.5 * p.Vmax_L0_s)
    message = str(info.value)
    assert "--steady-rtol" in message and "a slower velocity" in message and "MTU ran out" not in message
    assert len(info.value.trace) > 100 and info.value.trace.ce_length_L0.min() > 0


def test_isovelocity_records_its_protocol():
    p = hill_mj.HillParams.soleus()
    tr = hill_mj.isovelocity(p, 0.6)
    m = tr.meta
    assert m["protocol"] == "isovelocity" and m["steady"] and m["velocity_L0_s"] == 0.6
    assert tr.force_mN_mm2[int(np.searchsorted(tr.time_s, m["hold_s"]))] >= 0.99 * p.P0_mN_mm2
    assert m["shortening_distance_L0"] == pytest.approx(0.6 * m["settle_time_s"], rel=1e-12)
    assert tr.length_L0[-1] == pytest.approx(1.0 - m["shortening_distance_L0"], rel=1e-9)


def test_fixed_hold_and_duration():
    p = hill_mj.HillParams.soleus()
    tr = hill_mj.isovelocity(p, 0.5, hold_s=0.25, duration_s=0.5)
    assert tr.time_s[-1] == pytest.approx(0.75, abs=1e-9)
    assert tr.length_L0[-1] == pytest.approx(0.75, abs=1e-9)
    assert tr.meta["hold_s"] == pytest.approx(0.25, abs=1e-9)


def test_velocities_for_points():
    p = hill_mj.HillParams.edl()
    np.testing.assert_allclose(hill_mj.velocities_for_points(p, 3), [0, 0.475 * p.Vmax_L0_s, 0.95 * p.Vmax_L0_s])


def test_fork_is_independent():
    sim = hill_mj.Simulation(hill_mj.HillParams.soleus())
    sim.run(hill_mj.Isometric(), 0.1)
    twin = sim.fork()
    twin.run(hill_mj.ConstantVelocity(0.5, start_s=twin.time_s), 0.1)
    assert sim.time_s == pytest.approx(0.1) and twin.time_s == pytest.approx(0.2)
    sim.run(hill_mj.Isometric(), 0.1)
    assert sim.trace().length_L0[-1] == 1.0 and twin.trace().length_L0[-1] == pytest.approx(0.95)


@pytest.mark.parametrize(
    "call, error, match",
    [
        (lambda p: hill_mj.isovelocity(p, -0.1), ProtocolError, r"velocity_L0_s = -0.1 L0/s: must be >= 0"),
        (lambda p: hill_mj.isovelocity(p, math.nan), ProtocolError, r"velocity_L0_s = nan L0/s: must be a finite"),
        (lambda p: hill_mj.isovelocity(p, 1.0, duration_s=5.0), hill_mj.ClampError,
         r"shortening at 1 L0/s for 5 s would take the MTU to L = -4 L0"),
        (lambda p: hill_mj.isometric(p, dt_s=0.0), ProtocolError, r"dt_s = 0.0 s: must be positive and finite"),
        (lambda p: hill_mj.isometric(p, dt_s=math.inf), ProtocolError, r"dt_s = inf s"),
        (lambda p: hill_mj.isometric(p, duration_s=-1.0), ProtocolError, r"duration_s = -1.0 s"),
        (lambda p: hill_mj.isometric(p, duration_s=1e-5), ProtocolError, r"shorter than one step"),
        (lambda p: hill_mj.isometric(p, integrator="leapfrog"), ProtocolError, r"integrator = 'leapfrog': choose one of euler"),
        (lambda p: hill_mj.isovelocity(p, 0.5, hold_s=0.0), ProtocolError, r"hold_s = 0.0 s"),
        (lambda p: hill_mj.isovelocity(p, 0.5, steady_rtol=0.0), ProtocolError, r"steady_rtol = 0.0"),
        (lambda p: hill_mj.isovelocity(p, 0.5, plateau_fraction=1.0), ProtocolError, r"plateau_fraction = 1.0"),
        (lambda p: hill_mj.force_velocity(p, []), ProtocolError, r"velocities_L0_s is empty"),
        (lambda p: hill_mj.force_velocity(p, [0.5], steady_rtol=2.0), ProtocolError, r"steady_rtol = 2.0"),
        (lambda p: hill_mj.velocities_for_points(p, 1), ProtocolError, r"points = 1: must be an integer >= 2"),
    ],
)
def test_bad_protocol_arguments(call, error, match):
    with pytest.raises(error, match=match):
        call(hill_mj.HillParams.soleus())


@pytest.mark.parametrize("fraction", [0.05, 0.2, 0.3, 0.6, 0.9])
def test_isotonic_velocity_against_load_is_hills_hyperbola(params, fraction, record_property):
    """Hill's own experiment: MuJoCo's dynamics set the velocity; it settles on v_ce(load), within the bound."""
    load = fraction * params.P0_mN_mm2
    tr = hill_mj.isotonic(params, load)
    v = tr.meta["steady_velocity_L0_s"]
    expected = float(hill.ce_velocity(params, load))
    record_property("relative_error", (v - expected) / expected)
    assert tr.meta["steady"] and tr.meta["steady_error_estimate"] <= ISOTONIC_STEADY_RTOL
    # The detector's figure bounds the true error of the oscillating transient.
    assert abs(v - expected) / expected <= tr.meta["steady_error_estimate"]
    # The load really was lifted: free motion after the release, the force near the load at the end.
    after = tr.time_s > tr.meta["release_s"]
    assert np.all(np.diff(tr.length_L0[after]) <= 1e-12)
    assert tr.force_mN_mm2[-1] == pytest.approx(load, rel=0.01)


@pytest.mark.parametrize("fraction", [0.05, 0.2, 0.6, 0.9])
def test_isotonic_hold_is_isometric_and_releases_on_the_step_the_force_reaches_the_load(params, fraction):
    load = fraction * params.P0_mN_mm2
    tr = hill_mj.isotonic(params, load)
    m, dt = tr.meta, tr.meta["dt_s"]
    # The clamp motor holds the end: within every clamped step it moved by less than 1e-12 L0 (4.8e-4 L0 before).
    assert m["clamp_max_deviation_L0"] < 1e-12
    hold = tr.time_s <= m["release_s"] + 1e-12
    np.testing.assert_array_equal(tr.length_L0[hold], 1.0)
    np.testing.assert_allclose(tr.force_mN_mm2[hold], hill.isometric_force(params, tr.time_s[hold]),
                               atol=1e-5 * params.P0_mN_mm2)
    # Released on the first step after which the force has reached the load: t(load) of the closed form
    # rounded up to the step (allowing for RK4's 1e-6 P0 error in the rise).
    t_load = float(hill.isometric_rise_time(params, load))
    assert t_load - 1e-3 * dt <= m["release_s"] < t_load + dt
    assert tr.force_mN_mm2[hold][-2] < load <= tr.force_mN_mm2[hold][-1]


@pytest.mark.parametrize("fiber, change", UNUSUAL)
@pytest.mark.parametrize("fraction", [0.2, 0.6])
def test_isotonic_velocity_of_unusual_muscles_within_the_bound(fiber, change, fraction):
    p = _unusual(fiber, change)
    load = fraction * p.P0_mN_mm2
    tr = hill_mj.isotonic(p, load)
    expected = float(hill.ce_velocity(p, load))
    assert tr.meta["steady"] and tr.meta["steady_error_estimate"] <= ISOTONIC_STEADY_RTOL
    assert abs(tr.meta["steady_velocity_L0_s"] - expected) / expected <= tr.meta["steady_error_estimate"]
    assert tr.ce_length_L0.min() > 0


def test_isotonic_that_cannot_settle_says_the_CE_ran_out():
    # A soft SE (stretch 0.5 L0 at P0): the lift's oscillation is slower and the CE shorter.
    p = hill_mj.HillParams.edl().replace(alpha=2 * 172.2)
    with pytest.raises(NotSettledError, match=r"isotonic at 34.44 mN/mm²: the velocity was not steady within "
                                              r"steady_rtol = 1e-06 .*the CE ran out of length.*attempt 4") as info:
        hill_mj.isotonic(p, 0.2 * p.P0_mN_mm2, steady_rtol=1e-6)
    assert "clamp" not in str(info.value) and len(info.value.trace) > 100


def test_isotonic_refuses_a_load_above_P0():
    p = hill_mj.HillParams.edl()
    with pytest.raises(ProtocolError, match=r"can lift only loads below P0"):
        hill_mj.isotonic(p, 1.1 * p.P0_mN_mm2)


def test_a_preset_name_is_taken_where_a_hillparams_is_expected():
    """hill_mj.isovelocity("edl", ...) runs the EDL preset: same steady force as with the HillParams."""
    edl = hill_mj.HillParams.edl()
    by_name = hill_mj.isovelocity("edl", 0.5 * edl.Vmax_L0_s)
    assert by_name.params == edl
    assert by_name.meta["steady_force_mN_mm2"] == hill_mj.isovelocity(edl, 0.5 * edl.Vmax_L0_s).meta["steady_force_mN_mm2"]
    assert by_name.meta["steady_force_mN_mm2"] == pytest.approx(float(hill.steady_force(edl, 0.5 * edl.Vmax_L0_s)), rel=1e-6)
    np.testing.assert_allclose(hill_mj.velocities_for_points("soleus", 3),
                               np.array([0, 0.475, 0.95]) * hill_mj.HillParams.soleus().Vmax_L0_s, rtol=1e-15)
    assert hill_mj.Simulation("holmes2006").params == hill_mj.HillParams.holmes2006()
    assert hill_mj.isometric(params="soleus", duration_s=0.05).params == hill_mj.HillParams.soleus()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: hill_mj.isovelocity("EDL", 1.0), r"isovelocity: params = 'EDL' is not a preset name; use one of soleus, edl"),
        (lambda: hill_mj.isometric(None), r"isometric: params = None is a NoneType; expected a HillParams"),
        (lambda: hill_mj.isotonic({"P0": 1}, 50.0), r"isotonic: params = \{'P0': 1\} is a dict; expected a HillParams"),
        (lambda: hill_mj.force_velocity(3.0, [1.0]), r"force_velocity: params = 3.0 is a float"),
        (lambda: hill_mj.velocities_for_points("x", 3), r"velocities_for_points: params = 'x' is not a preset name"),
        (lambda: hill_mj.Simulation(["edl"]), r"Simulation: params = \['edl'\] is a list"),
    ],
)
def test_anything_else_where_a_hillparams_is_expected_is_refused_by_name(call, match):
    with pytest.raises(hill_mj.ParameterError, match=match):
        call()


# --- steady-state detection: one detector, a bound from the CE's own relaxation rate -------------------


@pytest.mark.parametrize("sigma, omega", [(30.0, 0.0), (16.6, 223.0), (1.8, 104.0), (45.0, 300.0)])
def test_remaining_error_bound_bounds_a_decaying_mode(sigma, omega):
    """x = x* + e^(-sigma t) cos(omega t + phi): max |x_i - x_(i-lag)| / (e^(sigma W) - 1) >= |x_last - x*|."""
    dt, x_star = 1e-3, 3.0
    period = 2 * math.pi / omega if omega else 0.02
    span = max(20, int(math.ceil(period / dt)))
    t = np.arange(4 * span) * dt
    growth = math.expm1(sigma * span * dt)
    for phi in np.linspace(0, 2 * math.pi, 13):
        x = x_star + np.exp(-sigma * t) * np.cos(omega * t + phi)
        bound = remaining_error_bound(x, lag_steps=span, span_steps=span, growth=growth)
        envelope = math.exp(-sigma * t[-1])
        assert abs(x[-1] - x_star) <= bound * (1 + 1e-12)
        # Not a wild over-estimate either: at most the envelope one window earlier, times
        # |1 - e^(sigma W) e^(-i omega W)| / (e^(sigma W) - 1) for an oscillation.
        q = math.exp(sigma * span * dt)
        assert bound <= q * envelope * ((q + 1) / (q - 1) if omega else 1.0) * (1 + 1e-9)
    # A real mode is bounded exactly by its last change.
    x = x_star + np.exp(-sigma * t)
    bound = remaining_error_bound(x, lag_steps=span, span_steps=1, growth=growth)
    assert bound == pytest.approx(x[-1] - x_star, rel=1e-9)
    assert remaining_error_bound(x[:span], lag_steps=span, span_steps=1, growth=growth) == math.inf


@pytest.mark.parametrize("fiber, change", UNUSUAL)
def test_steady_forces_of_unusual_muscles_match_hill_within_the_bound(fiber, change):
    p = _unusual(fiber, change)
    v = np.array([0.0, 0.2, 0.5, 0.8, 0.95]) * p.Vmax_L0_s
    curve = hill_mj.force_velocity(p, v)
    expected = hill.steady_force(p, v)
    rel = np.abs(curve.force_mN_mm2 - expected) / expected
    assert curve.all_steady and np.all(curve.steady_error_estimate <= DEFAULT_STEADY_RTOL)
    # The detector's figure is a bound on the true error (round-off of the fixed point aside).
    assert np.all(rel <= curve.steady_error_estimate + 1e-12), (rel, curve.steady_error_estimate)
    for trace in curve.traces:  # no run ever took the CE below zero length
        assert trace.ce_length_L0.min() > 0


def test_a_muscle_that_needs_more_shortening_than_the_CE_has_settles_on_a_second_attempt():
    # EDL with a/P0 = 0.45 (hill-mj force-velocity --fiber edl --set a=77.5 --points 10): at 0.5 Vmax the
    # force needs ~0.64 L0 of shortening to reach 1e-7 from the plateau; the CE has 0.6 L0.
    p = hill_mj.HillParams.edl().replace(a=77.5)
    v = 0.5 * p.Vmax_L0_s
    tr = hill_mj.isovelocity(p, v)
    m = tr.meta
    assert m["steady"] and m["attempts"] == 2
    assert m["steady_force_mN_mm2"] == pytest.approx(float(hill.steady_force(p, v)), rel=DEFAULT_STEADY_RTOL)
    # The second attempt: one step from L0 down by release_L0, then shortening at v.
    i = int(np.searchsorted(tr.time_s, m["hold_s"] + 1e-12))
    assert tr.length_L0[i - 1] == 1.0 and tr.length_L0[i] == pytest.approx(1.0 - m["release_L0"], abs=1e-12)
    np.testing.assert_allclose(tr.velocity_L0_s[i:-1], v, rtol=1e-9)
    # The release put the force within 1e-4 of the steady one at once (the first attempt's estimate).
    assert abs(tr.force_mN_mm2[i] / m["steady_force_mN_mm2"] - 1) < 1e-4
    assert m["shortening_distance_L0"] == pytest.approx(1.0 - tr.length_L0[-1], abs=1e-12)


def test_a_fixed_duration_too_short_to_settle_is_marked_not_steady(tmp_path):
    p = hill_mj.HillParams.soleus()
    curve = hill_mj.force_velocity(p, [1.0, 0.5], duration_s=0.01)
    assert list(curve.steady) == [False, False] and not curve.all_steady
    assert np.all(curve.steady_error_estimate > DEFAULT_STEADY_RTOL)
    # The bound is still a bound: the force after 10 ms is 6x the steady one, and the bound says more.
    rel = np.abs(curve.force_mN_mm2 / hill.steady_force(p, curve.velocity_L0_s) - 1)
    assert np.all(rel > 1) and np.all(rel <= curve.steady_error_estimate)
    assert [t.meta["steady"] for t in curve.traces] == [False, False]
    curve.to_csv(tmp_path / "fv.csv")
    header = (tmp_path / "fv.csv").read_text().splitlines()[0].split(",")
    assert header[-1] == "steady"
    assert np.loadtxt(tmp_path / "fv.csv", delimiter=",", skiprows=1)[:, -1].tolist() == [0.0, 0.0]


@pytest.mark.parametrize("integrator, dt_s", [("euler", 0.001), ("implicitfast", 0.001), ("rk4", 0.003)])
def test_the_bound_holds_for_every_integrator_and_step(integrator, dt_s):
    # The bound uses the integrator's own per-step contraction (Euler 1 - x, RK4 its quartic).
    p = _unusual("edl", {"a_rel": 0.6, "b_factor": 3.0})
    v = np.array([0.2, 0.5, 0.95]) * p.Vmax_L0_s
    curve = hill_mj.force_velocity(p, v, integrator=integrator, dt_s=dt_s)
    rel = np.abs(curve.force_mN_mm2 / hill.steady_force(p, v) - 1)
    assert curve.all_steady and np.all(rel <= curve.steady_error_estimate + 1e-12), (rel, curve.steady_error_estimate)
