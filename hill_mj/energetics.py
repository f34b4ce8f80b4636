"""Heat and energy rates of a Hill muscle: three heat models, per unit volume and per unit mass.

Hill's heat model (the default, :class:`Hill1938`): a maintenance (isometric) heat rate k plus a
heat of shortening proportional to the CE shortening velocity, with the same constant a as the
force–velocity relation:

    dH/dt = k + a v_ce                                      [mN/mm²·L0/s = kW/m³]

:class:`ShorteningHeat` gives the heat of shortening a coefficient of its own, optionally rising
with velocity, and its own maintenance rate; :func:`barclay1993_shortening_heat` fits it to the
energy rates Barclay et al. (1993) measured. :class:`Umberger2003` is the activation-maintenance +
shortening heat model OpenSim users know (Umberger, Gerritsen & Martin 2003; OpenSim's
Umberger2010MuscleMetabolicsProbe), evaluated at full activation on the plateau of the
force–length curve.

The CE's mechanical power is P v_ce, so by Hill's relation (P + a) v_ce = b (P0 - P) the total
energy rate of the CE (heat + CE work) is

    dE/dt = k + (a + P) v_ce = k + b (P0 - P).

The work delivered at the ends of the MTU differs from the CE's work by the energy stored in the
linear SE, E_se = P² / (2 alpha): P v_ce = P v + dE_se/dt, with v = -dL/dt.

Every model gives a heat rate in the model's unit, mN/mm²·L0/s; the total energy rate is the
heat rate plus the CE's mechanical power P v_ce, and mechanical efficiency is power / total.

References:
    Hill AV (1938) Proc R Soc Lond B 126:136–195.
    Barclay CJ, Constable JK, Gibbs CL (1993) J Physiol 472:61–80.
    Umberger BR, Gerritsen KGM, Martin PE (2003) Comput Methods Biomech Biomed Eng 6:99–111.
    Uchida TK, Hicks JL, Dembia CL, Delp SL (2016) PLoS ONE 11:e0150378 (the OpenSim probes).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Union

import numpy as np
from numpy.typing import ArrayLike

from hill_mj import units
from hill_mj.params import HillParams, ParameterError

__all__ = [
    "heat_rate",
    "total_energy_rate",
    "se_energy",
    "to_mW_per_g",
    "to_mJ_per_g",
    "HeatModel",
    "Hill1938",
    "ShorteningHeat",
    "Umberger2003",
    "barclay1993_shortening_heat",
    "umberger2003",
    "ENERGETICS",
    "energetics_for",
    "steady_heat_rate",
    "mechanical_efficiency",
    "energy_rate_ratio",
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


# --- heat models -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Hill1938:
    """dH/dt = A (k + a v_ce): Hill's (1938) model, with the force–velocity constant a as the
    coefficient of the heat of shortening (for lengthening too, v_ce < 0). At submaximal
    activation A both terms are taken proportional to A, as the force capacity that a scales
    with is (A = 1 in Hill's experiments); the rate is never negative (a fast stretch absorbs
    no heat; a relaxed muscle being stretched produces none)."""

    name = "hill1938"
    code = 0

    def heat_rate(self, p: HillParams, ce_velocity_L0_s: ArrayLike, activation: ArrayLike = 1.0) -> np.ndarray:
        v = np.asarray(ce_velocity_L0_s, dtype=float)
        return np.maximum(np.asarray(activation, dtype=float) * (p.k_power_density + p.a_mN_mm2 * v), 0.0)

    def linear(self, p: HillParams) -> tuple[float, float] | None:
        """(h, c) when dH/dt = max(A (h + c v_ce), 0), in the model's units."""
        return p.k_power_density, p.a_mN_mm2

    def numeric(self) -> tuple[float, float, float]:
        return (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class ShorteningHeat:
    """A heat of shortening with its own coefficient:

        dH/dt = max(A (h_m + c(v) v_ce), 0),   c(v) = c0 (1 + c1 max(v_ce, 0) / Vmax)

    Attributes:
        coefficient_mN_mm2: c0, the shortening-heat coefficient, mN/mm² (Hill's model has c0 = a).
        velocity_coefficient: c1, dimensionless; 0 makes the heat rate linear in velocity, as
            Barclay et al. (1993) found it.
        maintenance_mW_g: h_m, mW/g; None takes the muscle's isometric heat rate k.
    """

    coefficient_mN_mm2: float
    velocity_coefficient: float = 0.0
    maintenance_mW_g: float | None = None

    name = "shortening_heat"
    code = 1

    def __post_init__(self) -> None:
        for field, value, ok, allowed in (
            ("coefficient_mN_mm2", self.coefficient_mN_mm2, lambda x: x >= 0, ">= 0"),
            ("velocity_coefficient", self.velocity_coefficient, lambda x: x > -1, "> -1"),
        ):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and ok(value)):
                raise ParameterError(f"ShorteningHeat.{field} = {value!r}: must be finite and {allowed}")
        m = self.maintenance_mW_g
        if m is not None and not (isinstance(m, (int, float)) and math.isfinite(m) and m >= 0):
            raise ParameterError(f"ShorteningHeat.maintenance_mW_g = {m!r} mW/g: must be None or finite and >= 0")

    def _maintenance(self, p: HillParams) -> float:
        if self.maintenance_mW_g is None:
            return p.k_power_density
        return float(units.mW_per_g_to_power_density(self.maintenance_mW_g, p.density_kg_m3))

    def heat_rate(self, p: HillParams, ce_velocity_L0_s: ArrayLike, activation: ArrayLike = 1.0) -> np.ndarray:
        v = np.asarray(ce_velocity_L0_s, dtype=float)
        c = self.coefficient_mN_mm2 * (1.0 + self.velocity_coefficient * np.maximum(v, 0.0) / p.Vmax_L0_s)
        return np.maximum(np.asarray(activation, dtype=float) * (self._maintenance(p) + c * v), 0.0)

    def linear(self, p: HillParams) -> tuple[float, float] | None:
        return (self._maintenance(p), self.coefficient_mN_mm2) if self.velocity_coefficient == 0 else None

    def scalar(self, p: HillParams) -> Callable[[float], float]:
        """:meth:`heat_rate` for one float, in plain Python (what the Python callback calls)."""
        h, c0, c1_per_vmax = self._maintenance(p), self.coefficient_mN_mm2, self.velocity_coefficient / p.Vmax_L0_s
        return lambda v, activation=1.0: max(activation * (h + c0 * (1.0 + c1_per_vmax * (v if v > 0.0 else 0.0)) * v), 0.0)

    def numeric(self) -> tuple[float, float, float]:
        m = -1.0 if self.maintenance_mW_g is None else self.maintenance_mW_g  # -1: the muscle's k
        return (self.coefficient_mN_mm2, self.velocity_coefficient, m)


@dataclasses.dataclass(frozen=True)
class Umberger2003:
    """Umberger et al. (2003) heat rates at activation A and l_CE <= l_opt, in W/kg:

        activation-maintenance   AM = S A^0.6 (128 (1 - r) + 25)
        shortening (v_ce >= 0)   SH = S A² [min(alpha_ST v, 100) r + alpha_FT v (1 - r)]
        lengthening (v_ce < 0)   SH = S A 4 alpha_ST |v|
        heat rate                max(AM + SH, 1)

    with v the CE velocity in optimal CE lengths per second, alpha_ST = 100 / (Vmax / 2.5) and
    alpha_FT = 153 / Vmax W/kg per (l_opt/s), where Vmax, taken as the fast-twitch maximal
    velocity as OpenSim does, is the Hill curve's b P0 / a expressed per CE length; the optimal
    CE length is the CE length at t = 0, (1 - Lse0) L0. This is OpenSim's
    Umberger2010MuscleMetabolicsProbe with its defaults (negative work included). The model was
    built for human muscle at 37 °C; applied to mouse muscle at 21 °C it is a comparison, not a fit.

    Attributes:
        slow_twitch_fraction: r, the fraction of slow-twitch fibres, in [0, 1].
        aerobic_factor: S, 1.5 for aerobic activity (OpenSim's default), 1.0 for anaerobic.
    """

    slow_twitch_fraction: float
    aerobic_factor: float = 1.5

    name = "umberger2003"
    code = 2

    def __post_init__(self) -> None:
        r, S = self.slow_twitch_fraction, self.aerobic_factor
        if not (isinstance(r, (int, float)) and 0 <= r <= 1):
            raise ParameterError(f"Umberger2003.slow_twitch_fraction = {r!r}: must be in [0, 1]")
        if not (isinstance(S, (int, float)) and math.isfinite(S) and S > 0):
            raise ParameterError(f"Umberger2003.aerobic_factor = {S!r}: must be positive and finite")

    def heat_rate_W_kg(self, p: HillParams, ce_velocity_L0_s: ArrayLike, activation: ArrayLike = 1.0) -> np.ndarray:
        """The heat rate in Umberger's own unit, W/kg (= mW/g)."""
        r, S = self.slow_twitch_fraction, self.aerobic_factor
        A = np.asarray(activation, dtype=float)
        v = np.asarray(ce_velocity_L0_s, dtype=float) / p.Lce0_L0  # l_opt/s
        vmax = p.Vmax_L0_s / p.Lce0_L0
        alpha_st, alpha_ft = 100.0 / (vmax / 2.5), 153.0 / vmax
        shortening = A * A * (np.minimum(alpha_st * v, 100.0) * r + alpha_ft * v * (1.0 - r))
        lengthening = A * 4.0 * alpha_st * -v
        heat = S * A**0.6 * (128.0 * (1.0 - r) + 25.0) + S * np.where(v >= 0, shortening, lengthening)
        return np.maximum(heat, 1.0)

    def heat_rate(self, p: HillParams, ce_velocity_L0_s: ArrayLike, activation: ArrayLike = 1.0) -> np.ndarray:
        return units.mW_per_g_to_power_density(self.heat_rate_W_kg(p, ce_velocity_L0_s, activation), p.density_kg_m3)

    def linear(self, p: HillParams) -> tuple[float, float] | None:
        return None

    def scalar(self, p: HillParams) -> Callable[[float], float]:
        """:meth:`heat_rate` for one float, in plain Python (what the Python callback calls)."""
        r, S, lopt = self.slow_twitch_fraction, self.aerobic_factor, p.Lce0_L0
        vmax = p.Vmax_L0_s / lopt
        alpha_st, alpha_ft = 100.0 / (vmax / 2.5), 153.0 / vmax
        maintenance = S * (128.0 * (1.0 - r) + 25.0)
        to_model = p.density_kg_m3 / 1000.0  # W/kg -> mN/mm²·L0/s

        def rate(v_L0_s: float, activation: float = 1.0) -> float:
            v, A = v_L0_s / lopt, activation
            if v >= 0.0:
                heat = A**0.6 * maintenance + S * A * A * (min(alpha_st * v, 100.0) * r + alpha_ft * v * (1.0 - r))
            else:
                heat = A**0.6 * maintenance + S * A * 4.0 * alpha_st * -v
            return (heat if heat > 1.0 else 1.0) * to_model

        return rate

    def numeric(self) -> tuple[float, float, float]:
        return (self.slow_twitch_fraction, self.aerobic_factor, 0.0)


HeatModel = Union[Hill1938, ShorteningHeat, Umberger2003]
_BY_CODE = {0: Hill1938, 1: ShorteningHeat, 2: Umberger2003}


def from_numeric(code: float, values) -> HeatModel:
    """The heat model stored in a muscle's numeric (see :mod:`hill_mj.model`)."""
    kind = _BY_CODE.get(int(code)) if float(code).is_integer() else None
    if kind is None:
        raise ParameterError(f"unknown heat model code {code!r}; hill_mj knows {sorted(_BY_CODE)}")
    if kind is Hill1938:
        return Hill1938()
    if kind is ShorteningHeat:
        c0, c1, m = values
        return ShorteningHeat(float(c0), float(c1), None if m < 0 else float(m))
    return Umberger2003(float(values[0]), float(values[1]))


# --- fibre-type energetics ----------------------------------------------------------------------

#: Slow-twitch fractions used with Umberger's model: Barclay's "slow-twitch" soleus and "fast-twitch"
#: EDL taken as pure types (mouse soleus is in fact mixed; set your own with Umberger2003(r)).
SLOW_TWITCH_FRACTION = {"soleus": 1.0, "edl": 0.0, "holmes2006": 1.0}


def barclay1993_shortening_heat(fiber: str) -> ShorteningHeat:
    """A constant shortening-heat coefficient fitted to Barclay et al.'s (1993) energy rates.

    At v = 0.95 Vmax Barclay measured (heat rate + power) / isometric heat rate = 5.21 (soleus)
    and 1.62 (EDL). With dH/dt = k + c v and the steady force P(v) of the preset's hyperbola,
    that ratio R gives c = ((R - 1) k - P v) / v, solved exactly: 51.1 mN/mm² for soleus
    (Hill's a is 32.3) and 13.8 mN/mm² for EDL (a = 58.5). One ratio per fibre fixes one
    coefficient; the velocity dependence c1 stays 0 (Barclay found the extra heat rate
    proportional to velocity).
    """
    from hill_mj import hill
    from hill_mj.params import preset
    from hill_mj.references import BARCLAY_1993

    if fiber not in BARCLAY_1993:
        raise ParameterError(f"no Barclay 1993 energy rates for {fiber!r}; they exist for {', '.join(BARCLAY_1993)}")
    p = preset(fiber)
    ratio = BARCLAY_1993[fiber]["energy_rate_ratio_095"].value
    v = 0.95 * p.Vmax_L0_s
    P = float(hill.steady_force(p, v))
    return ShorteningHeat(((ratio - 1.0) * p.k_power_density - P * v) / v)


def umberger2003(fiber: str) -> Umberger2003:
    """Umberger's model with the fibre's slow-twitch fraction (:data:`SLOW_TWITCH_FRACTION`)."""
    try:
        return Umberger2003(SLOW_TWITCH_FRACTION[fiber])
    except KeyError:
        raise ParameterError(f"no slow-twitch fraction for {fiber!r}; known: {', '.join(SLOW_TWITCH_FRACTION)}") from None


#: Energetics option name → fibre → heat model.
ENERGETICS: dict[str, Callable[[str], HeatModel]] = {
    "hill1938": lambda fiber: Hill1938(),
    "shortening_heat": barclay1993_shortening_heat,
    "umberger2003": umberger2003,
}


def energetics_for(option: str, fiber: str) -> HeatModel:
    """The heat model of energetics ``option`` for ``fiber``."""
    if option not in ENERGETICS:
        raise ParameterError(f"unknown energetics option {option!r}; choose one of {', '.join(ENERGETICS)}")
    return ENERGETICS[option](fiber)


# --- steady-state energetics of a model --------------------------------------------------------


def steady_heat_rate(model: HeatModel, p: HillParams, velocity_L0_s: ArrayLike) -> np.ndarray:
    """Heat rate in a steady constant-velocity shortening (v_ce = v), mN/mm²·L0/s."""
    return model.heat_rate(p, velocity_L0_s)


def mechanical_efficiency(model: HeatModel, p: HillParams, velocity_L0_s: ArrayLike) -> np.ndarray:
    """Steady work / (heat + work) = P v / (dH/dt + P v) on Hill's curve, dimensionless."""
    from hill_mj import hill

    v = np.asarray(velocity_L0_s, dtype=float)
    power = hill.power(p, v)
    return power / (model.heat_rate(p, v) + power)


def energy_rate_ratio(model: HeatModel, p: HillParams, velocity_L0_s: ArrayLike) -> np.ndarray:
    """(heat rate + power) at velocity v over the isometric heat rate, dimensionless."""
    from hill_mj import hill

    v = np.asarray(velocity_L0_s, dtype=float)
    return (model.heat_rate(p, v) + hill.power(p, v)) / model.heat_rate(p, 0.0)
