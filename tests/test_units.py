"""Unit conversions, checked by hand against their definitions."""

import numpy as np
import pytest

from hill_mj.physics import units


def test_power_density_to_mass_specific():
    # 1 mN/mm² × 1 /s = 1 kW/m³; ÷ 1060 kg/m³ = 0.9434 W/kg = 0.9434 mW/g.
    assert units.power_density_to_mW_per_g(1.0) == pytest.approx(1000 / 1060, rel=1e-15)
    assert units.power_density_to_mW_per_g(1.0, density_kg_m3=1000.0) == pytest.approx(1.0, rel=1e-15)


def test_energy_density_to_mass_specific():
    assert units.energy_density_to_mJ_per_g(2.0) == pytest.approx(2000 / 1060, rel=1e-15)


@pytest.mark.parametrize("density", [1000.0, 1060.0, 1100.0])
def test_round_trips(density):
    x = np.array([0.0, 1e-3, 26.8, 134.2, 5e4])
    np.testing.assert_allclose(
        units.power_density_to_mW_per_g(units.mW_per_g_to_power_density(x, density), density), x, rtol=1e-15
    )
    np.testing.assert_allclose(
        units.energy_density_to_mJ_per_g(units.mJ_per_g_to_energy_density(x, density), density), x, rtol=1e-15
    )


def test_stress_and_force():
    # 227.6 mN/mm² on 1 mm² is 0.2276 N.
    assert units.stress_to_force_N(227.6, 1.0) == pytest.approx(0.2276, rel=1e-15)
    assert units.force_N_to_stress(units.stress_to_force_N(172.2, 0.7), 0.7) == pytest.approx(172.2, rel=1e-15)
