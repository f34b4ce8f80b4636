"""The closed-form oracles, checked against their defining properties and independent numerics."""

import numpy as np
import pytest

from hill_mj.physics import hill


def test_hyperbola_end_points(params):
    assert hill.steady_force(params, 0.0) == pytest.approx(params.P0_mN_mm2, rel=1e-15)
    assert hill.steady_force(params, params.Vmax_L0_s) == pytest.approx(0.0, abs=1e-12)
    assert hill.ce_velocity(params, 0.0) == pytest.approx(params.Vmax_L0_s, rel=1e-15)
    assert hill.ce_velocity(params, params.P0_mN_mm2) == 0.0
    assert hill.vmax(params) == params.b_L0_s * params.P0_mN_mm2 / params.a_mN_mm2


def test_force_velocity_are_inverses(params):
    v = np.linspace(0.0, params.Vmax_L0_s, 50)
    np.testing.assert_allclose(hill.ce_velocity(params, hill.steady_force(params, v)), v, atol=1e-12)


def test_hills_equation_holds(params):
    # (P + a)(v + b) = b (P0 + a) along the curve.
    v = np.linspace(0.0, 0.99 * params.Vmax_L0_s, 20)
    P = hill.steady_force(params, v)
    np.testing.assert_allclose(
        (P + params.a_mN_mm2) * (v + params.b_L0_s), params.b_L0_s * (params.P0_mN_mm2 + params.a_mN_mm2), rtol=1e-14
    )


def test_slack_beyond_vmax(params):
    assert hill.steady_force(params, 2 * params.Vmax_L0_s) == 0.0


def test_peak_power_is_the_maximum(params):
    peak = hill.peak_power(params)
    v = np.linspace(0, params.Vmax_L0_s, 200001)
    power = hill.power(params, v)
    i = int(np.argmax(power))
    assert peak.power_density == pytest.approx(power[i], rel=1e-9)
    assert peak.velocity_L0_s == pytest.approx(v[i], abs=2 * (v[1] - v[0]))
    assert peak.force_mN_mm2 == pytest.approx(float(hill.steady_force(params, peak.velocity_L0_s)), rel=1e-12)


def test_isometric_rise_time_solves_the_ode(params):
    # dt/dP must be 1 / (alpha v_ce(P)), and t(0) = 0.
    P = np.linspace(0.01, 0.99, 30) * params.P0_mN_mm2
    h = 1e-6 * params.P0_mN_mm2
    slope = (hill.isometric_rise_time(params, P + h) - hill.isometric_rise_time(params, P - h)) / (2 * h)
    np.testing.assert_allclose(slope, 1.0 / (params.alpha_mN_mm2_per_L0 * hill.ce_velocity(params, P)), rtol=1e-6)
    assert hill.isometric_rise_time(params, 0.0) == 0.0


def test_isometric_rise_against_independent_integration(params):
    # A fine fixed-step RK4 of dP/dt = alpha b (P0 - P)/(a + P), independent of hill_mj and MuJoCo.
    f = lambda P: params.alpha_mN_mm2_per_L0 * hill.ce_velocity(params, P)  # noqa: E731
    dt, P, t = 1e-5, 0.0, 0.0
    t_end = float(hill.isometric_rise_time(params, 0.9 * params.P0_mN_mm2))
    while t < t_end - 1e-12:
        k1 = f(P); k2 = f(P + dt / 2 * k1); k3 = f(P + dt / 2 * k2); k4 = f(P + dt * k3)  # noqa: E702
        P += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    assert P == pytest.approx(float(hill.isometric_force(params, t)), rel=1e-9)


def test_isometric_force_inverts_rise_time(params):
    P = np.linspace(0, 0.999999, 40) * params.P0_mN_mm2
    np.testing.assert_allclose(hill.isometric_force(params, hill.isometric_rise_time(params, P)), P,
                               rtol=1e-12, atol=1e-12)


def test_relaxation_rate_is_the_linearised_decay(params):
    v = 0.3 * params.Vmax_L0_s
    P = float(hill.steady_force(params, v))
    h = 1e-6 * P
    dv_dP = (hill.ce_velocity(params, P + h) - hill.ce_velocity(params, P - h)) / (2 * h)
    assert hill.relaxation_rate(params, v) == pytest.approx(-params.alpha_mN_mm2_per_L0 * dv_dP, rel=1e-7)


def test_bad_arguments(params):
    with pytest.raises(ValueError, match="must exceed -b"):
        hill.steady_force(params, -params.b_L0_s)
    with pytest.raises(ValueError, match=r"force_mN_mm2 must lie in \[0, P0"):
        hill.isometric_rise_time(params, params.P0_mN_mm2)
    with pytest.raises(ValueError, match="time_s must be >= 0"):
        hill.isometric_force(params, -1.0)
