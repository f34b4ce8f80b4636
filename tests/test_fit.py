"""Least-squares fitting of Hill's hyperbola."""

import math

import numpy as np
import pytest

import hill_mj
from hill_mj import hill
from hill_mj.fit import FitError, FitWarning, fit_hyperbola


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
        ([0.0, 0.5, 1.0], [100.0, -10.0, 30.0], None,
         r"force_mN_mm2 = -10.0 at point 2 is negative beyond noise; .* down to -5 mN/mm² \(0.05 of the largest"),
        ([0.0, 0.5, 1.0], [100.0, 30.0, -3.5], [1.0, 1.0, 1.0], r"-3.5 at point 3 .* down to -3 mN/mm² \(3 × its force_sd"),
        ([0.0, 0.5, 1.0], [-1.0, 0.0, -2.0], None, r"no force is positive"),
        ([0.0, 0.5, 1.0], [100.0, math.nan, 30.0], None, r"force_mN_mm2 is not a finite number at point 2"),
        ([0.0, -0.5, 1.0], [100.0, 50.0, 30.0], None, r"velocity_L0_s = -0.5 at point 2 is negative \(lengthening\)"),
        ([0.0, 0.5], [100.0, 50.0], None, r"need at least 3 distinct velocities"),
        ([0.5, 0.7, 1.0], [50.0, 40.0, 30.0], None, r"no point near isometric: the slowest velocity, 0.5 L0/s"),
        ([0.0, 0.5, 1.0], [100.0, 50.0, 30.0], [1.0, 0.0, 1.0], r"force_sd = 0.0 at point 2 must be positive"),
    ],
)
def test_data_that_cannot_be_fitted(v, P, sd, match):
    from hill_mj.fit import check_data

    with pytest.raises(FitError, match=match):
        check_data(v, P, sd)


def test_reading_data_files(tmp_path):
    from hill_mj.fit import read_force_velocity_csv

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
    from hill_mj.params import load_params, save_params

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
