"""Least-squares fitting of Hill's hyperbola."""

import math

import numpy as np
import pytest

import hill_mj
from hill_mj.physics import hill
from hill_mj.outputs.fit import FitError, FitWarning, _hyperbola, fit_hyperbola


def test_recovers_exact_points(params):
    v = np.linspace(0.02, 0.95, 12) * params.Vmax_L0_s
    fit = fit_hyperbola(v, hill.steady_force(params, v))
    assert fit.P0_mN_mm2 == pytest.approx(params.P0_mN_mm2, rel=1e-9)
    assert fit.a_rel == pytest.approx(params.a_rel, rel=1e-9)
    assert fit.b_L0_s == pytest.approx(params.b_L0_s, rel=1e-9)
    assert fit.Vmax_L0_s == pytest.approx(params.Vmax_L0_s, rel=1e-9)
    assert np.max(np.abs(fit.residuals_mN_mm2)) < 1e-9 * params.P0_mN_mm2


def test_noisy_points_within_their_standard_errors(params):
    rng = np.random.default_rng(7)
    v = np.linspace(0.0, 0.9, 40) * params.Vmax_L0_s
    sd = 0.01 * params.P0_mN_mm2
    P = hill.steady_force(params, v) + rng.normal(0, sd, v.size)
    fit = fit_hyperbola(v, P, force_sd=np.full(v.size, sd))
    for value, se, true in ((fit.P0_mN_mm2, fit.P0_se, params.P0_mN_mm2), (fit.a_mN_mm2, fit.a_se, params.a_mN_mm2),
                            (fit.b_L0_s, fit.b_se, params.b_L0_s)):
        assert 0 < se < 0.2 * true
        assert abs(value - true) < 4 * se


def test_slack_points_are_left_out_and_said_so(params):
    v = np.array([0.0, 0.3, 0.5, 0.7, 1.2, 1.5]) * params.Vmax_L0_s
    with pytest.warns(FitWarning, match=r"left out 2 point\(s\) with a force of exactly 0 \(at v = "):
        fit = fit_hyperbola(v, hill.steady_force(params, v))
    assert fit.points_used == 4
    np.testing.assert_allclose(fit.left_out_velocity_L0_s, v[4:])
    assert fit.b_L0_s == pytest.approx(params.b_L0_s, rel=1e-9)


@pytest.mark.parametrize(
    "v, P, match",
    [
        ([0.1, 0.2], [100.0, 80.0], "at least 3 distinct velocities"),
        ([0.1, 0.1, 0.1, 0.2], [100.0, 100.0, 100.0, 80.0], "at least 3 distinct velocities"),
        ([0.1, 0.2, math.nan], [100.0, 80.0, 60.0], "velocity_L0_s is not a finite number at point 3"),
        ([0.1, 0.2, 0.3], [100.0, 80.0], "1-D of equal length"),
    ],
)
def test_bad_points(v, P, match):
    with pytest.raises(FitError, match=match):
        fit_hyperbola(v, P)


COVERAGE_TRIALS = 300


def _coverage(with_sd, trials=COVERAGE_TRIALS, points=6, noise=0.01):
    """Fraction of seeded noisy EDL data sets whose 95 % intervals hold the true constants, with the fit's
    quantile and with the other one (Student's t(n - 3) if the SDs are known, the normal quantile if not)."""
    from scipy import stats

    p = hill_mj.HillParams.edl()
    v = np.linspace(0.0, 0.9, points) * p.Vmax_L0_s
    sd = np.full(v.size, noise * p.P0_mN_mm2)
    truth = {"P0": p.P0_mN_mm2, "a": p.a_mN_mm2, "b": p.b_L0_s, "a/P0": p.a_rel, "Vmax": p.Vmax_L0_s}
    other_q = stats.t.ppf(0.975, points - 3) if with_sd else stats.norm.ppf(0.975)
    covered, covered_other = dict.fromkeys(truth, 0), dict.fromkeys(truth, 0)
    rng = np.random.default_rng(2024)
    for _ in range(trials):
        fit = fit_hyperbola(v, hill.steady_force(p, v) + rng.normal(0, sd), force_sd=sd if with_sd else None)
        for name, (value, se, (lo, hi), _) in fit.summary().items():
            covered[name] += lo <= truth[name] <= hi
            covered_other[name] += abs(value - truth[name]) <= other_q * se
    return ({k: c / trials for k, c in covered.items()}, {k: c / trials for k, c in covered_other.items()})


@pytest.mark.parametrize("with_sd", [True, False], ids=["force_sd known: normal quantile", "no force_sd: Student's t"])
def test_95_percent_intervals_cover_the_truth_95_percent_of_the_time(with_sd, record_property):
    """300 seeded data sets (6 points, SD 1 % of P0): coverage within 3 binomial SEs of 95 %.

    The tolerance, 3 sqrt(0.95 0.05 / 300) = 0.038, excludes the other quantile: with known SDs,
    Student's t(3) = 3.18 (the quantile before) covers ~100 %; without them, 1.96 covers ~87 %.
    """
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)  # e.g. Vmax not bounded above in a few draws
        coverage, other = _coverage(with_sd)
    record_property("coverage", coverage)
    tolerance = 3 * math.sqrt(0.95 * 0.05 / COVERAGE_TRIALS)
    assert all(abs(c - 0.95) <= tolerance for c in coverage.values()), (coverage, tolerance)
    assert all(abs(c - 0.95) > tolerance for c in other.values()), (other, tolerance)


def test_agrees_with_an_independent_least_squares_fit(params):
    from scipy.optimize import least_squares

    rng = np.random.default_rng(3)
    v = np.linspace(0.0, 0.9, 15) * params.Vmax_L0_s
    sd = rng.uniform(0.5, 2.0, v.size)
    P = hill.steady_force(params, v) + rng.normal(0, sd)
    fit = fit_hyperbola(v, P, force_sd=sd)
    model = lambda x: (x[2] * x[0] - x[1] * v) / (x[2] + v)  # noqa: E731
    ref = least_squares(lambda x: (P - model(x)) / sd, x0=[P.max(), 0.3 * P.max(), 1.0], xtol=1e-15, ftol=1e-15)
    np.testing.assert_allclose([fit.P0_mN_mm2, fit.a_mN_mm2, fit.b_L0_s], ref.x, rtol=1e-6)
    J = ref.jac
    np.testing.assert_allclose(fit.covariance, np.linalg.inv(J.T @ J), rtol=1e-4)


@pytest.mark.parametrize(
    "v, P, sd, match",
    [
        ([0.0, 0.5, 1.0], [100.0, -10.5, 30.0], None,
         r"force_mN_mm2 = -10.5 at point 2 is negative beyond noise; .* down to -10 mN/mm² \(0.1 of the largest"),
        ([0.0, 0.5, 1.0], [100.0, 30.0, -3.5], [1.0, 1.0, 1.0], r"-3.5 at point 3 .* down to -3 mN/mm² \(3 × its force_sd"),
        ([0.0, 0.5, 1.0], [-1.0, 0.0, -2.0], None, r"no force is positive"),
        ([], [], None, r"no points; need at least 3 distinct velocities"),
        ([0.0, 0.5, 1.0], [1e300, 5e299, 3e299], None, r"the largest force, 1e\+300 mN/mm², is outside 1e-100–1e\+100"),
        ([0.0, 0.5e-200, 1e-200], [100.0, 50.0, 30.0], None, r"the largest velocity, 1e-200 L0/s, is outside"),
        ([0.0, 0.5, 1.0], [100.0, math.nan, 30.0], None, r"force_mN_mm2 is not a finite number at point 2"),
        ([0.0, -0.5, 1.0], [100.0, 50.0, 30.0], None, r"velocity_L0_s = -0.5 at point 2 is negative \(lengthening\)"),
        ([0.0, 0.5], [100.0, 50.0], None, r"need at least 3 distinct velocities"),
        ([0.5, 0.7, 1.0], [50.0, 40.0, 30.0], None, r"no point near isometric: the slowest velocity, 0.5 L0/s"),
        ([0.0, 0.5, 1.0], [100.0, 50.0, 30.0], [1.0, 0.0, 1.0], r"force_sd = 0.0 at point 2 must be positive"),
    ],
)
def test_data_that_cannot_be_fitted(v, P, sd, match):
    from hill_mj.outputs.fit import check_data

    with pytest.raises(FitError, match=match):
        check_data(v, P, sd)


def test_reading_data_files(tmp_path):
    from hill_mj.outputs.fit import read_force_velocity_csv

    good = tmp_path / "good.csv"
    good.write_text("# a comment line\nvelocity_L0_s,force_mN_mm2\n0,100\n0.5,50\n1.0,30\n")
    v, P, sd = read_force_velocity_csv(good)
    assert v.tolist() == [0, 0.5, 1.0] and P.tolist() == [100, 50, 30] and sd is None
    bad = tmp_path / "bad.csv"
    bad.write_text("velocity,force\n0,1\n")
    with pytest.raises(FitError, match=r"missing column\(s\) velocity_L0_s, force_mN_mm2; its header is velocity, force"):
        read_force_velocity_csv(bad)
    bad.write_text("velocity_L0_s,force_mN_mm2\n0,100\n0.5,fifty\n")
    with pytest.raises(FitError, match=r"line 3: force_mN_mm2 = 'fifty' is not a number"):
        read_force_velocity_csv(bad)
    with pytest.raises(FitError, match="cannot read"):
        read_force_velocity_csv(tmp_path / "missing.csv")


def test_fitted_preset_round_trips_through_the_simulation(tmp_path):
    """Simulate force-velocity with a fitted preset, fit the simulated points again: same constants."""
    import hill_mj
    from hill_mj.physics.params import load_params, save_params

    p = hill_mj.HillParams.soleus()
    rng = np.random.default_rng(11)
    v = np.linspace(0.0, 0.9, 10) * p.Vmax_L0_s
    first = fit_hyperbola(v, hill.steady_force(p, v) + rng.normal(0, 2.0, v.size))
    path = save_params(first.as_params(p), tmp_path / "fit.json", name="fit", source="test")
    fitted = load_params(path)
    assert fitted.P0_mN_mm2 == first.P0_mN_mm2 and fitted.alpha_mN_mm2_per_L0 == pytest.approx(first.P0_mN_mm2 / 0.1)
    curve = hill_mj.force_velocity(fitted, np.linspace(0.02, 0.95, 10) * fitted.Vmax_L0_s)
    again = fit_hyperbola(curve.velocity_L0_s, curve.force_mN_mm2)
    for name in ("P0_mN_mm2", "a_mN_mm2", "b_L0_s"):
        assert getattr(again, name) == pytest.approx(getattr(first, name), rel=1e-3)


# --- refusals of data that are not a hyperbola ---------------------------------------------------

V6 = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
NOISE6 = np.array([1.0, -1.0, 0.5, -0.3, 0.8, -1.2])


@pytest.mark.parametrize("with_sd", [False, True], ids=["no SDs", "SDs 1"])
@pytest.mark.parametrize(
    "P, match",
    [
        (np.full(6, 100.0), r"do not change with velocity \(flat: all equal\)"),
        (100.0 + NOISE6, r"\(flat\): neither Hill's hyperbola nor a straight line explains them better than a constant force at the 95 % "
                           r"level \(a hyperbola: (F|χ²) = .* p = 0.\d+; a straight line: (F|χ²) = .* p = 0.\d+\)"),
        (100.0 + 10.0 * V6, r"rise with velocity: .* w = 1/Vmax = -0.1 s/L0"),
        (20.0 + 80.0 / (1.0 + V6), r"level off at a positive force instead of falling to 0 \(a < 0\)"),
        (100.0 - 30.0 * V6, r"lie on a straight line .* u = 1/b = .*95 % interval \[-"),
        (100.0 - 30.0 * V6 + NOISE6, r"lie on a straight line .* u = 1/b = -0.0039"),
        (100.0 * (1.0 - (V6 / 3.0) ** 2), r"bend downward \(concave\): .* u = 1/b = -0.238"),
    ],
    ids=["flat", "flat, noisy", "rising", "levelling off", "straight", "straight, noisy", "concave"],
)
def test_data_that_are_not_a_hyperbola_are_refused(P, match, with_sd):
    with pytest.raises(FitError, match=match):
        fit_hyperbola(V6, P, np.ones(6) if with_sd else None)


@pytest.mark.parametrize("force_unit, velocity_unit", [(1e-90, 1.0), (1e90, 1.0), (1.0, 1e-90), (1.0, 1e90), (1e3, 1e-3)])
def test_any_magnitude_of_the_numbers_fits_the_same(force_unit, velocity_unit):
    """The fit is solved in units of the data's largest force and fastest velocity: scaling the data scales
    the constants, nothing else (to 1e-7: least squares pins its optimum to about sqrt(machine epsilon))."""
    P = (2.0 * 100.0 - 30.0 * V6) / (2.0 + V6) + NOISE6
    ref = fit_hyperbola(V6, P)
    fit = fit_hyperbola(V6 * velocity_unit, P * force_unit)
    assert fit.P0_mN_mm2 == pytest.approx(ref.P0_mN_mm2 * force_unit, rel=1e-7)
    assert fit.a_mN_mm2 == pytest.approx(ref.a_mN_mm2 * force_unit, rel=1e-7)
    assert fit.b_L0_s == pytest.approx(ref.b_L0_s * velocity_unit, rel=1e-7)
    assert fit.a_rel_se == pytest.approx(ref.a_rel_se, rel=1e-6)


def test_the_same_points_on_a_hyperbola_are_fitted():
    """The refusals above are of the shape, not of the velocities or noise: a hyperbola with that noise fits."""
    P = (2.0 * 100.0 - 30.0 * V6) / (2.0 + V6)
    for sd in (None, np.ones(6)):
        fit = fit_hyperbola(V6, P + NOISE6, sd)
        assert abs(fit.b_L0_s - 2.0) < 3 * fit.b_se and abs(fit.a_mN_mm2 - 30.0) < 3 * fit.a_se


def test_three_points_no_warnings_and_intervals_as_the_statistics_allow():
    import warnings

    v, P = [0.0, 0.5, 1.0], [100.0, 50.0, 30.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any numpy, scipy or hill_mj warning fails the test
        bare = fit_hyperbola(v, P)
        rows = bare.summary()
        known = fit_hyperbola(v, P, [1.0, 1.0, 1.0])
        known_rows = known.summary()
    # Exactly through 3 points: P0 = 100, and b, a from the two other points (closed form).
    assert bare.P0_mN_mm2 == pytest.approx(100.0) and bare.b_L0_s == pytest.approx(2 / 3) and bare.a_rel == pytest.approx(1 / 6)
    assert all(se == math.inf and ci == (-math.inf, math.inf) for _, se, ci, _ in rows.values())
    # With known SDs nothing needs estimating: finite SEs, normal-quantile intervals.
    for value, se, (lo, hi), _ in known_rows.values():
        assert 0 < se < math.inf and (hi - value) == pytest.approx(1.959964 * se, rel=1e-6) and lo < value
    assert known.dof == 0 and known.check_p is None


# --- noisy forces near Vmax -----------------------------------------------------------------------

def test_slightly_negative_forces_near_vmax_are_fitted_like_any_point():
    p = hill_mj.HillParams.edl()
    v = np.linspace(0.0, 1.0, 12) * p.Vmax_L0_s  # the last point at Vmax, where P = 0
    P = hill.steady_force(p, v) + np.random.default_rng(8).normal(0, 0.015 * p.P0_mN_mm2, v.size)
    P[-1] = -0.02 * p.P0_mN_mm2  # noise: within 0.1 of the largest force, and within 3 SDs of 1.5 % P0
    for sd in (None, np.full(v.size, 0.015 * p.P0_mN_mm2)):
        fit = fit_hyperbola(v, P, sd)
        assert fit.points_used == 12 and fit.force_mN_mm2[-1] == P[-1]
        assert abs(fit.Vmax_L0_s - p.Vmax_L0_s) < 3 * fit.Vmax_se


# --- residual checks ----------------------------------------------------------------------------

def _edl_points(n, sd, seed):
    p = hill_mj.HillParams.edl()
    v = np.linspace(0.0, 0.9, n) * p.Vmax_L0_s
    return v, hill.steady_force(p, v) + np.random.default_rng(seed).normal(0, sd, n)


def test_no_heteroscedasticity_warning_for_equal_scatter():
    import warnings

    v, P = _edl_points(30, 2.0, seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitWarning)
        fit = fit_hyperbola(v, P)
    assert fit.check_p > 0.01


def test_heteroscedasticity_warning_for_scatter_proportional_to_the_force():
    """SD 5 % of the force (30× larger at P0 than at 0.9 Vmax), 30 points: the test's power, measured 0.76
    over these 100 seeded sets, must be at least 0.6 (0.76 less 3 binomial SEs, 0.13)."""
    p = hill_mj.HillParams.edl()
    v = np.linspace(0.0, 0.9, 30) * p.Vmax_L0_s
    P = hill.steady_force(p, v)
    with pytest.warns(FitWarning, match=r"scatter changes with the force \(Glejser test, p = .* < 0.01\).*force_sd"):
        p_values = [fit_hyperbola(v, P + np.random.default_rng(seed).normal(0, 0.05 * P)).check_p
                    for seed in range(100)]
    assert np.mean(np.array(p_values) < 0.01) >= 0.6


def test_heteroscedasticity_test_has_its_stated_false_alarm_rate():
    """Over 300 seeded equal-scatter data sets (12 points), p < 0.01 in at most 1 % + 3 binomial SEs."""
    import warnings

    p_values = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        for seed in range(300):
            p_values.append(fit_hyperbola(*_edl_points(12, 2.0, seed)).check_p)
    rate = np.mean(np.array(p_values) < 0.01)
    assert rate <= 0.01 + 3 * math.sqrt(0.01 * 0.99 / 300), rate
    # and the p-values are spread over (0, 1] as a calibrated test's are, not piled up at 1
    assert 0.4 < np.median(p_values) < 0.6


def test_force_sd_that_contradicts_the_scatter_is_warned_of():
    import warnings

    v, P = _edl_points(12, 3.0, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitWarning)
        fit_hyperbola(v, P, np.full(v.size, 3.0))  # the true SD: no warning
    with pytest.warns(FitWarning, match=r"scatter 3.\d times as much as force_sd says .* too narrow"):
        fit_hyperbola(v, P, np.full(v.size, 1.0))
    with pytest.warns(FitWarning, match=r"too wide"):
        fit_hyperbola(v, P, np.full(v.size, 10.0))


def test_reading_a_file_with_a_byte_order_mark_and_refusing_one_not_utf8(tmp_path):
    from hill_mj.outputs.fit import read_force_velocity_csv

    path = tmp_path / "excel.csv"
    path.write_bytes("velocity_L0_s,force_mN_mm2,force_sd\r\n0,100,1\r\n0.5,50,1\r\n1.0,30,1\r\n".encode("utf-8-sig"))
    v, P, sd = read_force_velocity_csv(path)
    assert v.tolist() == [0, 0.5, 1.0] and P.tolist() == [100, 50, 30] and sd.tolist() == [1, 1, 1]
    path.write_bytes(b"velocity_L0_s,force_mN_mm2\n0,100\n0.5,\xb550\n")
    with pytest.raises(FitError, match=r"is not UTF-8 text"):
        read_force_velocity_csv(path)
    path.write_text("velocity_L0_s;force_mN_mm2\n0;100\n")
    with pytest.raises(FitError, match=r"missing column.*the columns must be separated by commas"):
        read_force_velocity_csv(path)
    path.write_text("velocity_L0_s,force_mN_mm2\n")
    with pytest.raises(FitError, match=r"no points"):
        read_force_velocity_csv(path)
    path.write_text("# measured 2024\nvelocity_L0_s,force_mN_mm2\n\n0,100\n# a note\n0.5,x\n")
    with pytest.raises(FitError, match=r"line 6: force_mN_mm2 = 'x' is not a number"):
        read_force_velocity_csv(path)


def test_a_vmax_the_data_do_not_bound_is_warned_of():
    """a/P0 = 0.25, b = 0.5 L0/s (Vmax = 2 L0/s), SD 3 % of P0: points only up to 0.25 Vmax leave Vmax
    unbounded (its 1/Vmax interval reaches 0); the same noise over 0–0.9 Vmax does not."""
    import warnings

    P0, a, b = 100.0, 25.0, 0.5
    noise = np.random.default_rng(0).normal(0, 3.0, 8)
    near = np.linspace(0.0, 0.5, 8)
    with pytest.warns(FitWarning, match=r"Vmax is not bounded above by the data: 1/Vmax = .* includes 0"):
        fit_hyperbola(near, _hyperbola(near, P0, a, b) + noise, np.full(8, 3.0))
    whole = np.linspace(0.0, 1.8, 8)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitWarning)
        fit = fit_hyperbola(whole, _hyperbola(whole, P0, a, b) + noise, np.full(8, 3.0))
    assert abs(fit.Vmax_L0_s - 2.0) < 3 * fit.Vmax_se
