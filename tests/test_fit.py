"""Least-squares fitting of Hill's hyperbola."""

import math

import numpy as np
import pytest

from hill_mj import hill
from hill_mj.fit import FitError, fit_hyperbola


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


def test_slack_points_are_left_out(params):
    v = np.array([0.1, 0.3, 0.5, 0.7, 1.2]) * params.Vmax_L0_s
    fit = fit_hyperbola(v, hill.steady_force(params, v))
    assert fit.points_used == 4
    assert fit.b_L0_s == pytest.approx(params.b_L0_s, rel=1e-9)


@pytest.mark.parametrize(
    "v, P, match",
    [
        ([0.1, 0.2], [100.0, 80.0], "at least 3 distinct velocities"),
        ([0.1, 0.1, 0.1, 0.2], [100.0, 100.0, 100.0, 80.0], "at least 3 distinct velocities"),
        ([0.1, 0.2, math.nan], [100.0, 80.0, 60.0], "must be finite"),
        ([0.1, 0.2, 0.3], [100.0, 80.0], "1-D of equal length"),
    ],
)
def test_bad_points(v, P, match):
    with pytest.raises(FitError, match=match):
        fit_hyperbola(v, P)
