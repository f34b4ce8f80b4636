"""Heat and energy rates of the Hill (1938) model, per unit volume and per unit mass.

Hill's heat model: a maintenance (isometric) heat rate k plus a heat of shortening proportional
to the CE shortening velocity, with the same constant a as the force–velocity relation:

    dH/dt = k + a v_ce                                      [mN/mm²·L0/s = kW/m³]

The CE's mechanical power is P v_ce, so by Hill's relation (P + a) v_ce = b (P0 - P) the total
energy rate of the CE (heat + CE work) is

    dE/dt = k + (a + P) v_ce = k + b (P0 - P).

The work delivered at the ends of the MTU differs from the CE's work by the energy stored in the
linear SE, E_se = P² / (2 alpha): P v_ce = P v + dE_se/dt, with v = -dL/dt.

References:
    Hill AV (1938) Proc R Soc Lond B 126:136–195.
    Barclay CJ, Constable JK, Gibbs CL (1993) J Physiol 472:61–80.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from hill_mj import units
from hill_mj.params import HillParams

__all__ = [
    "heat_rate",
    "total_energy_rate",
    "se_energy",
    "to_mW_per_g",
    "to_mJ_per_g",
]


def heat_rate(p: HillParams, ce_velocity_L0_s: ArrayLike) -> np.ndarray:
    """Hill 1938 heat rate k + a v_ce, mN/mm²·L0/s (kW/m³)."""
    return p.k_power_density + p.a_mN_mm2 * np.asarray(ce_velocity_L0_s, dtype=float)


def total_energy_rate(p: HillParams, force_mN_mm2: ArrayLike) -> np.ndarray:
    """Heat rate + CE power, k + b (P0 - P), mN/mm²·L0/s (kW/m³), for a CE on Hill's curve."""
    return p.k_power_density + p.b_L0_s * (p.P0_mN_mm2 - np.asarray(force_mN_mm2, dtype=float))


def se_energy(p: HillParams, force_mN_mm2: ArrayLike) -> np.ndarray:
    """Elastic energy stored in the linear SE, P² / (2 alpha), mN/mm²·L0 (kJ/m³)."""
    P = np.asarray(force_mN_mm2, dtype=float)
    return P * P / (2.0 * p.alpha_mN_mm2_per_L0)


def to_mW_per_g(p: HillParams, power_density: ArrayLike) -> np.ndarray:
    """A power per volume (mN/mm²·L0/s) of this muscle, in mW/g, using its density."""
    return units.power_density_to_mW_per_g(power_density, p.density_kg_m3)


def to_mJ_per_g(p: HillParams, energy_density: ArrayLike) -> np.ndarray:
    """An energy per volume (mN/mm²·L0) of this muscle, in mJ/g, using its density."""
    return units.energy_density_to_mJ_per_g(energy_density, p.density_kg_m3)
