"""Heat and energy rates of a Hill muscle: four heat models, per unit volume and per unit mass.

Hill's heat model (the default, :class:`Hill1938`): a maintenance (isometric) heat rate k plus a
heat of shortening proportional to the CE shortening velocity, with the same constant a as the
force–velocity relation:

    dH/dt = k + a v_ce                                      [mN/mm²·L0/s = kW/m³]

:class:`ShorteningHeat` gives the heat of shortening a coefficient of its own, optionally rising
with velocity, and its own maintenance rate; :func:`barclay1993_shortening_heat` fits it to the
energy rates Barclay et al. (1993) measured. :class:`Umberger2003` is the activation-maintenance +
shortening heat model OpenSim users know (Umberger, Gerritsen & Martin 2003) with the options of
OpenSim's Umberger2010MuscleMetabolicsProbe (force–length dependence, Bhargava's recruitment,
non-negative total power), on by default as in OpenSim. :class:`Bhargava2004` is Bhargava, Pandy &
Anderson's (2004) activation + maintenance + shortening heat model as OpenSim's
Bhargava2004MuscleMetabolicsProbe computes it, with that probe's options and defaults.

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
    Bhargava LJ, Pandy MG, Anderson FC (2004) J Biomech 37:81–88 (the recruitment model).
    Uchida TK, Hicks JL, Dembia CL, Delp SL (2016) PLoS ONE 11:e0150378 (the OpenSim probes).
    opensim-core, OpenSim/Simulation/Model/Umberger2010MuscleMetabolicsProbe.{h,cpp} and
    Bhargava2004MuscleMetabolicsProbe.{h,cpp} (OpenSim 4.x).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Union

import numpy as np
from numpy.typing import ArrayLike

from hill_mj.physics import units
from hill_mj.physics.params import HillParams, ParameterError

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
    "UMBERGER_OPTIONS",
    "umberger_heat_rate_W_kg",
    "bhargava_slow_twitch_fraction",
    "barclay1993_shortening_heat",
    "shortening_heat_note",
    "umberger2003",
    "Bhargava2004",
    "BHARGAVA_OPTIONS",
    "BHARGAVA_ALL_OPTIONS",
    "BHARGAVA_DEFAULT_OPTIONS",
    "BHARGAVA_CONSTANTS_W_KG",
    "bhargava_heat_rate_W_kg",
    "bhargava_maintenance_length_dependence",
    "bhargava2004",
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


#: Options of :class:`Umberger2003`, as bits of one number (the muscle's numeric ``heat_p3`` and its
#: actuator's ``biasprm[3]``, :mod:`hill_mj.engine.model`); all on is OpenSim's probe with its defaults.
UMBERGER_OPTIONS = {
    "fiber_length_dependence": 1,
    "use_bhargava_recruitment_model": 2,
    "forbid_negative_total_power": 4,
    "enforce_minimum_heat_rate_per_muscle": 8,
    "include_negative_mechanical_work": 16,
}
UMBERGER_ALL_OPTIONS = sum(UMBERGER_OPTIONS.values())


def bhargava_slow_twitch_fraction(slow_twitch_fraction: float, excitation: ArrayLike) -> np.ndarray:
    """The fraction of slow-twitch fibres among those recruited at excitation u (Bhargava, Pandy &
    Anderson 2004, as OpenSim's Umberger2010MuscleMetabolicsProbe uses it), dimensionless:

        u_slow = r sin(pi u / 2),   u_fast = (1 - r)(1 - cos(pi u / 2)),
        r(u) = u_slow / (u_slow + u_fast),   r(0) = 1,

    so slow fibres are recruited first: for r > 0, r(u) falls from 1 at u -> 0 to the muscle's own r
    at u = 1."""
    u = np.asarray(excitation, dtype=float)
    r = float(slow_twitch_fraction)
    slow = r * np.sin(0.5 * math.pi * u)
    fast = (1.0 - r) * (1.0 - np.cos(0.5 * math.pi * u))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(u == 0.0, 1.0, slow / (slow + fast))


def umberger_heat_rate_W_kg(
    velocity_Lopt_s: ArrayLike,
    activation: ArrayLike = 1.0,
    excitation: ArrayLike | None = None,
    fiber_length_Lopt: ArrayLike = 1.0,
    force_length: ArrayLike = 1.0,
    work_rate_W_kg: ArrayLike = 0.0,
    *,
    slow_twitch_fraction: float,
    vmax_Lopt_s: float,
    aerobic_factor: float = 1.5,
    options: int = UMBERGER_ALL_OPTIONS,
) -> np.ndarray:
    """The heat rate of Umberger et al.'s (2003) model with OpenSim's options, W/kg (= mW/g).

    Args (shortening positive, as everywhere in hill_mj; OpenSim's sign is the opposite):
        velocity_Lopt_s: the CE shortening velocity v in optimal CE lengths per second.
        activation, excitation: a and u in [0, 1]; excitation None takes u = a.
        fiber_length_Lopt: the CE length over its optimal length, l.
        force_length: the active force–length factor F_iso(l) of the CE (1 without one).
        work_rate_W_kg: the CE's mechanical power W = F_active v per kg (negative when it
            lengthens under force), for ``forbid_negative_total_power``.
        slow_twitch_fraction: r; vmax_Lopt_s: the fast-twitch maximal velocity, l_opt/s;
        aerobic_factor: S; options: the bits of :data:`UMBERGER_OPTIONS` that are on.

    The equations (all rates W/kg):

        A = u if u > a, else (u + a) / 2                         (Umberger et al. 2003)
        r_u = r, or with use_bhargava_recruitment_model :func:`bhargava_slow_twitch_fraction`(r, u)
        AM  = S A^0.6 (128 (1 - r_u) + 25) F_AM,   F_AM = 0.4 + 0.6 F_iso for l > 1 (else 1)
        SH  = S A² [min(alpha_ST v, 100) r_u + alpha_FT v (1 - r_u)] F_SH              v >= 0
        SH  = S A c_L alpha_ST |v| F_SH,   c_L = 4 (include_negative_mechanical_work) or 0.3,   v < 0
              with alpha_ST = 100 / (Vmax / 2.5), alpha_FT = 153 / Vmax, F_SH = F_iso for l > 1
              (else 1); F_AM = F_SH = 1 without fiber_length_dependence
        forbid_negative_total_power: if AM + SH + W < 0, SH -> SH - (AM + SH + W)   (W = 0 for
              v < 0 without include_negative_mechanical_work), so heat + work >= 0
        heat = AM + SH, at least 1 W/kg with enforce_minimum_heat_rate_per_muscle

    Sources: Umberger, Gerritsen & Martin (2003), eqs. for AM and SH, the 1 W/kg floor and A;
    OpenSim's Umberger2010MuscleMetabolicsProbe (opensim-core, Umberger2010MuscleMetabolicsProbe.cpp
    and its doxygen; Uchida et al. 2016) for the force–length dependence (F_AM, F_SH), the
    recruitment model, the lengthening coefficient and the non-negative total power.
    """
    opts = int(options)
    r = float(slow_twitch_fraction)
    S = float(aerobic_factor)
    a = np.asarray(activation, dtype=float)
    u = a if excitation is None else np.asarray(excitation, dtype=float)
    A = np.where(u > a, u, (u + a) * 0.5)
    ru = bhargava_slow_twitch_fraction(r, u) if opts & UMBERGER_OPTIONS["use_bhargava_recruitment_model"] else r
    v = np.asarray(velocity_Lopt_s, dtype=float)
    fl = np.asarray(force_length, dtype=float)
    stretched = (np.asarray(fiber_length_Lopt, dtype=float) > 1.0) & bool(opts & UMBERGER_OPTIONS["fiber_length_dependence"])
    alpha_st, alpha_ft = 100.0 / (vmax_Lopt_s / 2.5), 153.0 / vmax_Lopt_s
    am0 = 128.0 * (1.0 - ru) + 25.0
    am = A**0.6 * (S * np.where(stretched, am0 * (0.4 + 0.6 * fl), am0))
    c_lengthening = 4.0 if opts & UMBERGER_OPTIONS["include_negative_mechanical_work"] else 0.3
    shortening = S * A * A * (np.minimum(alpha_st * v, 100.0) * ru + alpha_ft * v * (1.0 - ru))
    lengthening = S * A * c_lengthening * alpha_st * -v
    sh = np.where(v >= 0, shortening, lengthening)
    sh = np.where(stretched, sh * fl, sh)
    if opts & UMBERGER_OPTIONS["forbid_negative_total_power"]:
        w = np.asarray(work_rate_W_kg, dtype=float)
        if not opts & UMBERGER_OPTIONS["include_negative_mechanical_work"]:
            w = np.where(v < 0, 0.0, w)
        total = am + sh + w
        sh = np.where(total < 0, sh - total, sh)
    heat = am + sh
    if opts & UMBERGER_OPTIONS["enforce_minimum_heat_rate_per_muscle"]:
        heat = np.maximum(heat, 1.0)
    return heat


class _PerKilogramHeat:
    """What the two OpenSim probe models share: rates computed per kilogram (``heat_rate_W_kg``, which
    reads the fibre's state), given in the model's unit, and no linear form."""

    def heat_rate(self, p: HillParams, ce_velocity_L0_s: ArrayLike, activation: ArrayLike = 1.0, **state) -> np.ndarray:
        """:meth:`heat_rate_W_kg` in the model's unit, mN/mm²·L0/s (the same keyword arguments)."""
        return units.mW_per_g_to_power_density(self.heat_rate_W_kg(p, ce_velocity_L0_s, activation, **state),
                                               p.density_kg_m3)

    def linear(self, p: HillParams) -> tuple[float, float] | None:
        return None

    def scalar(self, p: HillParams) -> Callable[..., float]:
        """:meth:`heat_rate` for one float (same arguments), as a plain float."""
        return lambda v, activation=1.0, **state: float(self.heat_rate(p, v, activation, **state))


@dataclasses.dataclass(frozen=True)
class Umberger2003(_PerKilogramHeat):
    """Umberger et al.'s (2003) activation-maintenance + shortening heat model, with the options of
    OpenSim's Umberger2010MuscleMetabolicsProbe, all on by default as in OpenSim; the equations are
    in :func:`umberger_heat_rate_W_kg`.

    In a Hill muscle, v is the CE velocity per optimal CE length (the muscle's
    ``optimal_length_L0``; for the slider rig and :meth:`heat_rate`, the CE length at t = 0,
    (1 - Lse0) L0); Vmax, taken as the fast-twitch maximal velocity as OpenSim does, is the Hill
    curve's b P0 / a per optimal CE length; l is Lce / Lopt (for MuJoCo's curves, the fibre length
    they read, with its ``length_offset``); F_iso is the force–length factor of the muscle's CE
    (Gaussian for the hill family, MuJoCo's FL for the mujoco family, De Groote's and Thelen's FL for
    theirs, 1 without one); W is the CE's
    stress, the SE stress less the passive element's (at least 0, as in OpenSim), times v_ce, per kg
    through the muscle's density; u is the excitation (ctrl) and a the activation (both 1 for a
    muscle without activation dynamics). At full activation (u = a = 1), l <= 1 and W >= 0 the
    options change nothing. The callback's own clamp dH/dt >= 0 ("no heat is absorbed") bounds the
    heat alone and never acts here (the rate is at least 1 W/kg, or AM + SH >= 0 without the floor);
    ``forbid_negative_total_power`` bounds heat + CE work, the muscle's total energy rate. The model was built for human muscle at 37 °C; applied to mouse
    muscle at 21 °C it is a comparison, not a fit.

    Attributes:
        slow_twitch_fraction: r, the fraction of slow-twitch fibres, in [0, 1].
        aerobic_factor: S, 1.5 for aerobic activity (OpenSim's default), 1.0 for anaerobic.
        fiber_length_dependence: scale AM and SH with the force–length factor where l > 1
            (OpenSim always does).
        use_bhargava_recruitment_model: recruit slow fibres first (OpenSim's default, true).
        forbid_negative_total_power: raise SH so that heat + CE work >= 0 (OpenSim's default, true).
        enforce_minimum_heat_rate_per_muscle: heat >= 1 W/kg (OpenSim's default, true).
        include_negative_mechanical_work: lengthening heat 4 alpha_ST |v| and negative work in the
            total (OpenSim's default, true); off: 0.3 alpha_ST |v|, as published in Umberger 2010.
    """

    slow_twitch_fraction: float
    aerobic_factor: float = 1.5
    fiber_length_dependence: bool = True
    use_bhargava_recruitment_model: bool = True
    forbid_negative_total_power: bool = True
    enforce_minimum_heat_rate_per_muscle: bool = True
    include_negative_mechanical_work: bool = True

    name = "umberger2003"
    code = 2

    def __post_init__(self) -> None:
        r, S = self.slow_twitch_fraction, self.aerobic_factor
        if isinstance(r, bool) or not (isinstance(r, (int, float)) and 0 <= r <= 1):
            raise ParameterError(f"Umberger2003.slow_twitch_fraction = {r!r}: must be in [0, 1]")
        if isinstance(S, bool) or not (isinstance(S, (int, float)) and math.isfinite(S) and S > 0):
            raise ParameterError(f"Umberger2003.aerobic_factor = {S!r}: must be positive and finite")
        for option in UMBERGER_OPTIONS:
            value = getattr(self, option)
            if not isinstance(value, bool):
                raise ParameterError(f"Umberger2003.{option} = {value!r}: must be True or False")

    @property
    def options(self) -> int:
        """The options that are on, as the bits of :data:`UMBERGER_OPTIONS`."""
        return sum(bit for option, bit in UMBERGER_OPTIONS.items() if getattr(self, option))

    @classmethod
    def from_options(cls, slow_twitch_fraction: float, aerobic_factor: float, options: int) -> "Umberger2003":
        """The model with the options given as bits (see :data:`UMBERGER_OPTIONS`)."""
        if not (float(options).is_integer() and 0 <= options <= UMBERGER_ALL_OPTIONS):
            raise ParameterError(f"Umberger2003 options = {options!r}: must be an integer in [0, {UMBERGER_ALL_OPTIONS}] "
                                 f"(the sum of {UMBERGER_OPTIONS})")
        bits = int(options)
        return cls(float(slow_twitch_fraction), float(aerobic_factor),
                   **{option: bool(bits & bit) for option, bit in UMBERGER_OPTIONS.items()})

    def heat_rate_W_kg(self, p: HillParams, ce_velocity_L0_s: ArrayLike, activation: ArrayLike = 1.0, *,
                       excitation: ArrayLike | None = None, fiber_length_Lopt: ArrayLike = 1.0,
                       force_length: ArrayLike = 1.0, active_stress_mN_mm2: ArrayLike | None = None,
                       optimal_length_L0: float | None = None) -> np.ndarray:
        """The heat rate in Umberger's own unit, W/kg (= mW/g), at CE velocity v_ce (L0/s).

        ``optimal_length_L0`` (default (1 - Lse0), the slider rig's) converts v_ce to l_opt/s;
        ``active_stress_mN_mm2`` is the CE's stress for the work rate (default: the stress on Hill's
        hyperbola at v_ce for the force capacity activation × force_length, as the hill family's
        CE without a lengthening branch has it; none beyond v_ce <= -b)."""
        lopt = p.Lce0_L0 if optimal_length_L0 is None else float(optimal_length_L0)
        v = np.asarray(ce_velocity_L0_s, dtype=float)
        if active_stress_mN_mm2 is None:
            q = np.asarray(activation, dtype=float) * np.asarray(force_length, dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                hyperbola = (p.b_L0_s * q * p.P0_mN_mm2 - p.a_mN_mm2 * v) / (p.b_L0_s + v)
            stress = np.where(v > -p.b_L0_s, np.maximum(hyperbola, 0.0), math.inf)
        else:
            stress = np.maximum(np.asarray(active_stress_mN_mm2, dtype=float), 0.0)
        with np.errstate(invalid="ignore"):
            work = np.where(v == 0.0, 0.0, stress * v) / (p.density_kg_m3 / 1000.0)
        return umberger_heat_rate_W_kg(
            v / lopt, activation, excitation, fiber_length_Lopt, force_length, work,
            slow_twitch_fraction=self.slow_twitch_fraction, vmax_Lopt_s=p.Vmax_L0_s / lopt,
            aerobic_factor=self.aerobic_factor, options=self.options)

    def numeric(self) -> tuple[float, float, float]:
        return (self.slow_twitch_fraction, self.aerobic_factor, float(self.options))


#: Options of :class:`Bhargava2004`, as bits of one number (the muscle's numeric ``heat_p3`` and its
#: actuator's ``biasprm[3]``, :mod:`hill_mj.engine.model`), named as the properties of OpenSim's
#: Bhargava2004MuscleMetabolicsProbe; :data:`BHARGAVA_DEFAULT_OPTIONS` is that probe's defaults.
BHARGAVA_OPTIONS = {
    "activation_rate_on": 1,
    "maintenance_rate_on": 2,
    "shortening_rate_on": 4,
    "use_force_dependent_shortening_prop_constant": 8,
    "include_negative_mechanical_work": 16,
    "forbid_negative_total_power": 32,
    "enforce_minimum_heat_rate_per_muscle": 64,
}
BHARGAVA_ALL_OPTIONS = sum(BHARGAVA_OPTIONS.values())
#: OpenSim's defaults: every option on but the force-dependent shortening constant.
BHARGAVA_DEFAULT_OPTIONS = BHARGAVA_ALL_OPTIONS - BHARGAVA_OPTIONS["use_force_dependent_shortening_prop_constant"]
#: The activation and maintenance constants of slow- and fast-twitch fibres, W/kg (Bhargava et al.
#: 2004; OpenSim's defaults for every muscle; hill_mj uses these, not per-muscle values).
BHARGAVA_CONSTANTS_W_KG = {"activation_slow": 40.0, "activation_fast": 133.0,
                           "maintenance_slow": 74.0, "maintenance_fast": 111.0}


def bhargava_maintenance_length_dependence(fiber_length_Lopt: ArrayLike) -> np.ndarray:
    """g(l), dimensionless: OpenSim's default normalized_fiber_length_dependence_on_maintenance_rate,
    the piecewise-linear curve through (0, 0.5), (0.5, 0.5), (1, 1), (1.5, 0), (2, 0), flat beyond
    its ends (its end segments are flat), evaluated as y_i + slope_i (l - x_i) as OpenSim does."""
    l = np.asarray(fiber_length_Lopt, dtype=float)
    return np.where(l < 0.5, 0.5, np.where(l < 1.0, 0.5 + (l - 0.5),
                                           np.where(l < 1.5, 1.0 + -2.0 * (l - 1.0), 0.0)))


def bhargava_heat_rate_W_kg(
    velocity_Lopt_s: ArrayLike,
    excitation: ArrayLike = 1.0,
    activation: ArrayLike = 1.0,
    fiber_length_Lopt: ArrayLike = 1.0,
    force_length: ArrayLike = 1.0,
    active_force_J_kg: ArrayLike = 0.0,
    passive_force_J_kg: ArrayLike = 0.0,
    *,
    slow_twitch_fraction: float,
    max_isometric_force_J_kg: float,
    options: int = BHARGAVA_DEFAULT_OPTIONS,
    muscle_effort_scaling_factor: float = 1.0,
) -> np.ndarray:
    """The heat rate of Bhargava et al.'s (2004) model as OpenSim 4's Bhargava2004MuscleMetabolicsProbe
    computes it, W/kg (= mW/g): activation + maintenance + shortening heat, without the mechanical
    work rate (hill_mj adds the CE's work itself) and without the basal rate (a whole-body rate,
    OpenSim's basal_coefficient × body mass^basal_exponent, not a muscle's).

    Args (shortening positive, as everywhere in hill_mj; OpenSim's sign is the opposite):
        velocity_Lopt_s: the CE shortening velocity v, optimal CE lengths per second.
        excitation: u in [0, 1] (the activation and maintenance heat read only u).
        activation: a in [0, 1] (only the isometric force F_iso = a F_L F0 reads it).
        fiber_length_Lopt: l = Lce / Lopt; force_length: the active force–length factor F_L(l).
        active_force_J_kg, passive_force_J_kg, max_isometric_force_J_kg: the CE's active force
            F_CE (>= 0), the passive element's F_PE and F0, each as F Lopt / m (J/kg), so that
            F v / m is force_J_kg × v_Lopt_s (for a muscle given by stresses: stress × Lopt / density).
        slow_twitch_fraction: r; options: the bits of :data:`BHARGAVA_OPTIONS` that are on.
        muscle_effort_scaling_factor: f, OpenSim's property of that name (default 1): u, a and F_CE
            are taken f times (to discount excessive co-activation), F_PE is not.

    The equations (rates W/kg, forces J/kg as above; u, a, F_CE already scaled by f):

        slow = r sin(pi u / 2),   fast = (1 - r)(1 - cos(pi u / 2))
        Adot = 40 slow + 133 fast
        Mdot = g(l) (74 slow + 111 fast),   g: :func:`bhargava_maintenance_length_dependence`
        Sdot = alpha v, with F = F_CE + F_PE and F_iso = a F_L F0:
               v >= 0: alpha = 0.16 F_iso + 0.18 F (use_force_dependent_shortening_prop_constant), else 0.25 F
               v <  0: alpha = 0.157 F (use_force_dependent_shortening_prop_constant), else 0
        W = F_CE v, or 0 for v < 0 without include_negative_mechanical_work
        forbid_negative_total_power: if Adot + Mdot + Sdot + W < 0, Sdot -> Sdot - (Adot + Mdot + Sdot + W)
        heat = Adot + Mdot + Sdot with all three rates on, at least 1 W/kg with
               enforce_minimum_heat_rate_per_muscle; otherwise the sum of the rates that are on
               (the clamp of forbid_negative_total_power having acted on Sdot), with no floor.

    Sources: Bhargava, Pandy & Anderson (2004) for the constants and the recruitment of slow fibres
    first; OpenSim's Bhargava2004MuscleMetabolicsProbe (opensim-core, its doxygen and .cpp) for
    the fibre-length curve, the shortening constants, the options and their defaults.
    """
    opts = int(options)
    on = {name: bool(opts & bit) for name, bit in BHARGAVA_OPTIONS.items()}
    r, f = float(slow_twitch_fraction), float(muscle_effort_scaling_factor)
    u = f * np.asarray(excitation, dtype=float)
    v = np.asarray(velocity_Lopt_s, dtype=float)
    slow = r * np.sin(0.5 * math.pi * u)
    fast = (1.0 - r) * (1.0 - np.cos(0.5 * math.pi * u))
    c = BHARGAVA_CONSTANTS_W_KG
    adot = c["activation_slow"] * slow + c["activation_fast"] * fast
    mdot = bhargava_maintenance_length_dependence(fiber_length_Lopt) * (c["maintenance_slow"] * slow
                                                                      + c["maintenance_fast"] * fast)
    active = f * np.asarray(active_force_J_kg, dtype=float)
    total = active + np.asarray(passive_force_J_kg, dtype=float)
    if on["use_force_dependent_shortening_prop_constant"]:
        f_iso = f * np.asarray(activation, dtype=float) * np.asarray(force_length, dtype=float) * max_isometric_force_J_kg
        alpha = np.where(v >= 0.0, 0.16 * f_iso + 0.18 * total, 0.157 * total)
    else:
        alpha = np.where(v >= 0.0, 0.25 * total, 0.0)
    sdot = alpha * v
    if on["forbid_negative_total_power"]:
        w = active * v
        if not on["include_negative_mechanical_work"]:
            w = np.where(v >= 0.0, w, 0.0)
        energy = adot + mdot + sdot + w
        sdot = np.where(energy < 0.0, sdot - energy, sdot)
    if on["activation_rate_on"] and on["maintenance_rate_on"] and on["shortening_rate_on"]:
        heat = adot + mdot + sdot
        if on["enforce_minimum_heat_rate_per_muscle"]:
            heat = np.maximum(heat, 1.0)
        return heat
    heat = np.zeros(np.broadcast(adot, mdot, sdot).shape)
    for name, rate in (("activation_rate_on", adot), ("maintenance_rate_on", mdot), ("shortening_rate_on", sdot)):
        if on[name]:
            heat = heat + rate
    return heat


@dataclasses.dataclass(frozen=True)
class Bhargava2004(_PerKilogramHeat):
    """Bhargava, Pandy & Anderson's (2004) activation + maintenance + shortening heat model, as OpenSim
    4's Bhargava2004MuscleMetabolicsProbe computes it, with that probe's options (OpenSim's property
    names and defaults); the equations are in :func:`bhargava_heat_rate_W_kg`.

    In a Hill muscle, v is the CE velocity per optimal CE length (``optimal_length_L0``; for the
    slider rig and :meth:`heat_rate`, the CE length at t = 0, (1 - Lse0) L0), l = Lce / Lopt as the
    fibre's curves read it, F_L the CE's active force–length factor (1 without one), u the
    excitation (ctrl) and a the activation (both 1 for a muscle without activation dynamics), F_CE
    the CE's stress (the SE stress less the passive element's, at least 0), F_PE the passive
    element's stress, F0 = P0; forces per unit mass through the muscle's density, as for
    :class:`Umberger2003`: per kilogram of the muscle's volume PCSA × L0, hill_mj's convention for
    every heat model (OpenSim's muscle mass is PCSA × Lopt × density, so in watts the activation and
    maintenance heats of a hill_mj muscle are L0 / Lopt times OpenSim's for the same muscle). The activation and
    maintenance constants are Bhargava's (40, 133, 74, 111 W/kg, OpenSim's defaults) and the
    fibre-length curve of the maintenance heat OpenSim's default: neither is a per-muscle
    parameter here. Not modelled: OpenSim's basal rate (a whole-body rate, not a muscle's),
    mechanical_work_rate_on (the heat rate here never holds the work; the total energy rate is
    heat + CE work, as for every heat model).
    The callback's own clamp dH/dt >= 0 ("no heat is absorbed") acts only where OpenSim's heat is
    negative: with forbid_negative_total_power off and a force-dependent constant, a lengthening CE.

    Attributes:
        slow_twitch_fraction: r, the fraction of slow-twitch fibres, in [0, 1].
        activation_rate_on, maintenance_rate_on, shortening_rate_on: which heat rates count (True).
        use_force_dependent_shortening_prop_constant: alpha = 0.16 F_iso + 0.18 F shortening and
            0.157 F lengthening, instead of 0.25 F and 0 (OpenSim's default: False).
        include_negative_mechanical_work: W < 0 counts in the non-negative total power (True).
        forbid_negative_total_power: raise Sdot so that heat + CE work >= 0 (True).
        enforce_minimum_heat_rate_per_muscle: heat >= 1 W/kg when all three rates are on (True).
        muscle_effort_scaling_factor: f >= 0, the excitation, activation and CE force the model reads
            are f times the muscle's (OpenSim's default 1). It scales only the heat model's inputs:
            the CE work hill_mj adds to the heat stays the muscle's own.
    """

    slow_twitch_fraction: float
    activation_rate_on: bool = True
    maintenance_rate_on: bool = True
    shortening_rate_on: bool = True
    use_force_dependent_shortening_prop_constant: bool = False
    include_negative_mechanical_work: bool = True
    forbid_negative_total_power: bool = True
    enforce_minimum_heat_rate_per_muscle: bool = True
    muscle_effort_scaling_factor: float = 1.0

    name = "bhargava2004"
    code = 3

    def __post_init__(self) -> None:
        r = self.slow_twitch_fraction
        if isinstance(r, bool) or not (isinstance(r, (int, float)) and 0 <= r <= 1):
            raise ParameterError(f"Bhargava2004.slow_twitch_fraction = {r!r}: must be in [0, 1]")
        f = self.muscle_effort_scaling_factor
        if isinstance(f, bool) or not (isinstance(f, (int, float)) and math.isfinite(f) and f >= 0):
            raise ParameterError(f"Bhargava2004.muscle_effort_scaling_factor = {f!r}: must be finite and >= 0")
        for option in BHARGAVA_OPTIONS:
            value = getattr(self, option)
            if not isinstance(value, bool):
                raise ParameterError(f"Bhargava2004.{option} = {value!r}: must be True or False")

    @property
    def options(self) -> int:
        """The options that are on, as the bits of :data:`BHARGAVA_OPTIONS`."""
        return sum(bit for option, bit in BHARGAVA_OPTIONS.items() if getattr(self, option))

    @classmethod
    def from_options(cls, slow_twitch_fraction: float, options: int,
                     muscle_effort_scaling_factor: float = 1.0) -> "Bhargava2004":
        """The model with the options given as bits (see :data:`BHARGAVA_OPTIONS`)."""
        if not (float(options).is_integer() and 0 <= options <= BHARGAVA_ALL_OPTIONS):
            raise ParameterError(f"Bhargava2004 options = {options!r}: must be an integer in [0, {BHARGAVA_ALL_OPTIONS}] "
                                 f"(the sum of {BHARGAVA_OPTIONS})")
        bits = int(options)
        return cls(float(slow_twitch_fraction), **{option: bool(bits & bit) for option, bit in BHARGAVA_OPTIONS.items()},
                   muscle_effort_scaling_factor=float(muscle_effort_scaling_factor))

    def heat_rate_W_kg(self, p: HillParams, ce_velocity_L0_s: ArrayLike, activation: ArrayLike = 1.0, *,
                       excitation: ArrayLike | None = None, fiber_length_Lopt: ArrayLike = 1.0,
                       force_length: ArrayLike = 1.0, active_stress_mN_mm2: ArrayLike | None = None,
                       passive_stress_mN_mm2: ArrayLike = 0.0, optimal_length_L0: float | None = None) -> np.ndarray:
        """The heat rate in W/kg (= mW/g) at CE velocity v_ce (L0/s); excitation None takes u = a.

        ``optimal_length_L0`` (default (1 - Lse0), the slider rig's) converts v_ce to l_opt/s;
        ``active_stress_mN_mm2`` is the CE's stress (default: on Hill's hyperbola at v_ce for the
        force capacity activation × force_length, as for :meth:`Umberger2003.heat_rate_W_kg`)."""
        lopt = p.Lce0_L0 if optimal_length_L0 is None else float(optimal_length_L0)
        v = np.asarray(ce_velocity_L0_s, dtype=float)
        a = np.asarray(activation, dtype=float)
        if active_stress_mN_mm2 is None:
            q = a * np.asarray(force_length, dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                hyperbola = (p.b_L0_s * q * p.P0_mN_mm2 - p.a_mN_mm2 * v) / (p.b_L0_s + v)
            stress = np.where(v > -p.b_L0_s, np.maximum(hyperbola, 0.0), math.inf)
        else:
            stress = np.maximum(np.asarray(active_stress_mN_mm2, dtype=float), 0.0)
        per_kg = lopt / (p.density_kg_m3 / 1000.0)  # stress (mN/mm²) -> F Lopt / m (J/kg)
        return bhargava_heat_rate_W_kg(
            v / lopt, a if excitation is None else excitation, a, fiber_length_Lopt, force_length,
            stress * per_kg, np.asarray(passive_stress_mN_mm2, dtype=float) * per_kg,
            slow_twitch_fraction=self.slow_twitch_fraction, max_isometric_force_J_kg=p.P0_mN_mm2 * per_kg,
            options=self.options, muscle_effort_scaling_factor=self.muscle_effort_scaling_factor)

    def numeric(self) -> tuple[float, float, float]:
        return (self.slow_twitch_fraction, self.muscle_effort_scaling_factor, float(self.options))


HeatModel = Union[Hill1938, ShorteningHeat, Umberger2003, Bhargava2004]
_BY_CODE = {0: Hill1938, 1: ShorteningHeat, 2: Umberger2003, 3: Bhargava2004}


def from_numeric(code: float, values) -> HeatModel:
    """The heat model stored in a muscle's numeric (see :mod:`hill_mj.engine.model`)."""
    kind = _BY_CODE.get(int(code)) if float(code).is_integer() else None
    if kind is None:
        raise ParameterError(f"unknown heat model code {code!r}; hill_mj knows {sorted(_BY_CODE)}")
    if kind is Hill1938:
        return Hill1938()
    if kind is ShorteningHeat:
        c0, c1, m = values
        return ShorteningHeat(float(c0), float(c1), None if m < 0 else float(m))
    if kind is Bhargava2004:
        r, f, options = values
        return Bhargava2004.from_options(r, options, f)
    return Umberger2003.from_options(*values)


# --- fibre-type energetics ----------------------------------------------------------------------

#: Slow-twitch fractions used with Umberger's model: Barclay's "slow-twitch" soleus and "fast-twitch"
#: EDL taken as pure types (mouse soleus is in fact mixed; set your own with Umberger2003(r)).
SLOW_TWITCH_FRACTION = {"soleus": 1.0, "edl": 0.0, "holmes2006": 1.0}


def barclay1993_shortening_heat(fiber: str, params: HillParams | None = None) -> ShorteningHeat:
    """A constant shortening-heat coefficient fitted to Barclay et al.'s (1993) energy rates.

    At v = 0.95 Vmax Barclay measured (heat rate + power) / isometric heat rate = 5.21 (soleus)
    and 1.62 (EDL). With dH/dt = k + c v and the steady force P(v) of the muscle's hyperbola,
    that ratio R gives c = ((R - 1) k - P v) / v, solved exactly: for the presets 51.1 mN/mm² for
    soleus (Hill's a is 32.3) and 13.8 mN/mm² for EDL (a = 58.5). One ratio per fibre fixes one
    coefficient; the velocity dependence c1 stays 0 (Barclay found the extra heat rate
    proportional to velocity).

    ``params`` (default: the fibre's preset) are the muscle's own: the coefficient is fitted to
    them, so a muscle whose constants were changed (``--set``, ``--params``) keeps Barclay's ratio
    (:func:`shortening_heat_note` says what changed). Parameters for which the ratio needs a
    negative coefficient (the work rate alone already exceeds it) are refused.
    """
    from hill_mj.physics import hill
    from hill_mj.physics.params import preset
    from hill_mj.physics.references import BARCLAY_1993

    if fiber not in BARCLAY_1993:
        raise ParameterError(f"no Barclay 1993 energy rates for {fiber!r}; they exist for {', '.join(BARCLAY_1993)}")
    p = preset(fiber) if params is None else params
    ratio = BARCLAY_1993[fiber]["energy_rate_ratio_095"].value
    v = 0.95 * p.Vmax_L0_s
    P = float(hill.steady_force(p, v))
    c = ((ratio - 1.0) * p.k_power_density - P * v) / v
    if not c >= 0.0:
        raise ParameterError(
            f"shortening_heat for {fiber}: with these parameters (a = {p.a_mN_mm2:.4g} mN/mm², b = {p.b_L0_s:.4g} L0/s, "
            f"P0 = {p.P0_mN_mm2:.4g} mN/mm², k = {p.k_mW_g:.4g} mW/g) the power at 0.95 Vmax alone exceeds "
            f"Barclay's (heat + power) = {ratio} × the isometric heat rate, so no shortening-heat coefficient >= 0 "
            f"fits (c would be {c:.4g} mN/mm²); use another --energetics or other parameters")
    return ShorteningHeat(c)


def shortening_heat_note(fiber: str, params: HillParams) -> str | None:
    """What :func:`barclay1993_shortening_heat` did for ``params`` that differ from the fibre's
    preset (None if they do not): the coefficient refitted, with the preset's for comparison."""
    from hill_mj.physics.params import preset
    from hill_mj.physics.references import BARCLAY_1993

    if fiber not in BARCLAY_1993 or params == preset(fiber):
        return None
    mine = barclay1993_shortening_heat(fiber, params).coefficient_mN_mm2
    theirs = barclay1993_shortening_heat(fiber).coefficient_mN_mm2
    ratio = BARCLAY_1993[fiber]["energy_rate_ratio_095"].value
    return (f"shortening_heat: the coefficient is refitted to these {fiber} parameters, so that (heat rate + "
            f"power) / isometric heat rate at 0.95 Vmax stays Barclay 1993's {ratio}: c = {mine:.4g} mN/mm² "
            f"(the {fiber} preset's: {theirs:.4g})")


def umberger2003(fiber: str) -> Umberger2003:
    """Umberger's model with the fibre's slow-twitch fraction (:data:`SLOW_TWITCH_FRACTION`)."""
    try:
        return Umberger2003(SLOW_TWITCH_FRACTION[fiber])
    except KeyError:
        raise ParameterError(f"no slow-twitch fraction for {fiber!r}; known: {', '.join(SLOW_TWITCH_FRACTION)}") from None


def bhargava2004(fiber: str) -> Bhargava2004:
    """Bhargava's model with the fibre's slow-twitch fraction (:data:`SLOW_TWITCH_FRACTION`) and
    OpenSim's default options."""
    try:
        return Bhargava2004(SLOW_TWITCH_FRACTION[fiber])
    except KeyError:
        raise ParameterError(f"no slow-twitch fraction for {fiber!r}; known: {', '.join(SLOW_TWITCH_FRACTION)}") from None


#: Energetics option name → (fibre, its parameters or None for the preset's) → heat model.
ENERGETICS: dict[str, Callable[[str, HillParams | None], HeatModel]] = {
    "hill1938": lambda fiber, params=None: Hill1938(),
    "shortening_heat": barclay1993_shortening_heat,
    "umberger2003": lambda fiber, params=None: umberger2003(fiber),
    "bhargava2004": lambda fiber, params=None: bhargava2004(fiber),
}


def energetics_for(option: str, fiber: str, params: HillParams | None = None) -> HeatModel:
    """The heat model of energetics ``option`` for ``fiber`` with parameters ``params`` (None: the
    fibre's preset; only ``shortening_heat`` depends on them, its coefficient being fitted)."""
    if option not in ENERGETICS:
        raise ParameterError(f"unknown energetics option {option!r}; choose one of {', '.join(ENERGETICS)}")
    return ENERGETICS[option](fiber, params)


# --- steady-state energetics of a model --------------------------------------------------------


def steady_heat_rate(model: HeatModel, p: HillParams, velocity_L0_s: ArrayLike) -> np.ndarray:
    """Heat rate in a steady constant-velocity shortening (v_ce = v), mN/mm²·L0/s."""
    return model.heat_rate(p, velocity_L0_s)


def mechanical_efficiency(model: HeatModel, p: HillParams, velocity_L0_s: ArrayLike) -> np.ndarray:
    """Steady work / (heat + work) = P v / (dH/dt + P v) on Hill's curve, dimensionless."""
    from hill_mj.physics import hill

    v = np.asarray(velocity_L0_s, dtype=float)
    power = hill.power(p, v)
    return power / (model.heat_rate(p, v) + power)


def energy_rate_ratio(model: HeatModel, p: HillParams, velocity_L0_s: ArrayLike) -> np.ndarray:
    """(heat rate + power) at velocity v over the isometric heat rate, dimensionless."""
    from hill_mj.physics import hill

    v = np.asarray(velocity_L0_s, dtype=float)
    return (model.heat_rate(p, v) + hill.power(p, v)) / model.heat_rate(p, 0.0)
