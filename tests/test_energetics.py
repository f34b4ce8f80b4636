"""Hill 1938 energetics: the rate identities and the per-mass conversion."""

import numpy as np
import pytest

from hill_mj import energetics, hill


def test_heat_plus_ce_power_is_total_energy_rate(params):
    # k + a v + P v = k + b (P0 - P) on Hill's curve: the identity behind every energy balance.
    P = np.linspace(0, params.P0_mN_mm2, 25)
    v = hill.ce_velocity(params, P)
    np.testing.assert_allclose(
        energetics.heat_rate(params, v) + P * v, energetics.total_energy_rate(params, P), rtol=1e-13
    )


def test_isometric_heat_rate_is_k(params):
    assert float(energetics.to_mW_per_g(params, energetics.heat_rate(params, 0.0))) == pytest.approx(
        params.k_mW_g, rel=1e-14
    )


def test_se_energy(params):
    # P0 stretches the SE by 0.1 L0: stored energy P0 × 0.1 / 2.
    assert float(energetics.se_energy(params, params.P0_mN_mm2)) == pytest.approx(
        params.P0_mN_mm2 * 0.1 / 2, rel=1e-14
    )
