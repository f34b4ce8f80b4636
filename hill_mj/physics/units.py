"""Every unit conversion hill_mj makes, in one place.

The Hill model works in *normalised* units, as Hill (1938), Barclay et al. (1993) and Holmes (2006)
do: lengths are fractions of the initial muscle–tendon length L0, forces are stresses (force per
cross-sectional area, mN/mm²) and time is in seconds. The MuJoCo rig uses the same numbers: one
MuJoCo length unit is one L0 and one MuJoCo force unit is one mN/mm².

Products of these units are energies and powers *per unit volume* of muscle:

* stress × strain        1 mN/mm² × 1 L0/L0 = 1 mN·mm/mm³ = 1 kJ/m³      (energy density)
* stress × strain rate   1 mN/mm² × 1 L0/s  = 1 mN·mm/(mm³·s) = 1 kW/m³  (power density)

Physiologists report energetics per unit *mass* (mW/g, mJ/g). Dividing by the muscle density ρ
converts: 1 kW/m³ ÷ ρ [kg/m³] = (1000/ρ) W/kg = (1000/ρ) mW/g. With ρ = 1060 kg/m³
(Mendez & Keys 1960), 1 mN/mm²·L0/s = 0.9434 mW/g.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "MUSCLE_DENSITY_KG_M3",
    "power_density_to_mW_per_g",
    "mW_per_g_to_power_density",
    "energy_density_to_mJ_per_g",
    "mJ_per_g_to_energy_density",
    "stress_to_force_N",
    "force_N_to_stress",
]

#: Density of mammalian skeletal muscle, kg/m³ (Mendez & Keys 1960, Metabolism 9:184).
MUSCLE_DENSITY_KG_M3 = 1060.0

# 1 mN/mm² × 1 /s = 1e3 W/m³; W/m³ ÷ kg/m³ = W/kg = mW/g.
_W_PER_M3_PER_STRESS_RATE = 1.0e3
# F [N] = stress [mN/mm²] × area [mm²] × 1e-3 N/mN.
_N_PER_MN = 1.0e-3


def power_density_to_mW_per_g(
    stress_rate: ArrayLike, density_kg_m3: float = MUSCLE_DENSITY_KG_M3
) -> np.ndarray | float:
    """Power per volume, mN/mm²·L0/s (= kW/m³), to power per mass, mW/g."""
    return np.asarray(stress_rate, dtype=float) * (_W_PER_M3_PER_STRESS_RATE / density_kg_m3)


def mW_per_g_to_power_density(
    power_mW_g: ArrayLike, density_kg_m3: float = MUSCLE_DENSITY_KG_M3
) -> np.ndarray | float:
    """Power per mass, mW/g, to power per volume, mN/mm²·L0/s (= kW/m³)."""
    return np.asarray(power_mW_g, dtype=float) * (density_kg_m3 / _W_PER_M3_PER_STRESS_RATE)


def energy_density_to_mJ_per_g(
    stress_strain: ArrayLike, density_kg_m3: float = MUSCLE_DENSITY_KG_M3
) -> np.ndarray | float:
    """Energy per volume, mN/mm²·L0 (= kJ/m³), to energy per mass, mJ/g."""
    return np.asarray(stress_strain, dtype=float) * (_W_PER_M3_PER_STRESS_RATE / density_kg_m3)


def mJ_per_g_to_energy_density(
    energy_mJ_g: ArrayLike, density_kg_m3: float = MUSCLE_DENSITY_KG_M3
) -> np.ndarray | float:
    """Energy per mass, mJ/g, to energy per volume, mN/mm²·L0 (= kJ/m³)."""
    return np.asarray(energy_mJ_g, dtype=float) * (density_kg_m3 / _W_PER_M3_PER_STRESS_RATE)


def stress_to_force_N(stress_mN_mm2: ArrayLike, area_mm2: float) -> np.ndarray | float:
    """Stress, mN/mm², acting on a cross-section of ``area_mm2`` mm², to force in newtons."""
    return np.asarray(stress_mN_mm2, dtype=float) * area_mm2 * _N_PER_MN


def force_N_to_stress(force_N: ArrayLike, area_mm2: float) -> np.ndarray | float:
    """Force in newtons on a cross-section of ``area_mm2`` mm², to stress in mN/mm²."""
    return np.asarray(force_N, dtype=float) / (area_mm2 * _N_PER_MN)
