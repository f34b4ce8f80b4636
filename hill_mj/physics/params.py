"""The validated Hill muscle parameter set and the published presets.

Units follow :mod:`hill_mj.physics.units`: lengths in L0 (the initial muscle–tendon length), forces as
stresses in mN/mm², time in s. Every field name carries its unit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Mapping

from hill_mj.physics import units

__all__ = [
    "HillParams",
    "ParameterError",
    "PRESETS",
    "preset",
    "as_params",
    "SE_STRAIN_AT_P0_L0",
    "SE_SLACK_LENGTH_L0",
]

#: SE stretch that carries P0 in every preset, L0: alpha = P0 / 0.1 (Holmes 2006).
SE_STRAIN_AT_P0_L0 = 0.1
#: SE slack length in every preset, L0; at t = 0 the SE is just taut, so Lce = 1 - 0.3 = 0.7 L0.
SE_SLACK_LENGTH_L0 = 0.3


class ParameterError(ValueError):
    """A Hill parameter is outside its physical range."""


@dataclasses.dataclass(frozen=True)
class HillParams:
    """Parameters of one Hill muscle–tendon unit (maximal activation).

    The model (Hill 1938; Holmes 2006)::

        L = Lce + Lse                      MTU length = CE length + SE length      [L0]
        P = alpha * (Lse - Lse0), P >= 0   SE force, tension only                  [mN/mm²]
        v_ce = b * (P0 - P) / (a + P)      CE shortening velocity (> 0 shortens)   [L0/s]
        dH/dt = k + a * v_ce               heat rate: maintenance + shortening     [mN/mm²·L0/s]

    Attributes:
        P0_mN_mm2: maximal isometric stress P0, mN/mm². Positive, finite.
        a_mN_mm2: Hill's force constant a, mN/mm² (a/P0 is dimensionless). Positive, finite.
        b_L0_s: Hill's velocity constant b, L0/s. Positive, finite. Vmax = b * P0 / a.
        alpha_mN_mm2_per_L0: SE stiffness, stress per L0 of SE stretch. Positive, finite.
        Lse0_L0: SE slack length, L0. In (0, 1).
        k_mW_g: isometric (maintenance) heat rate per unit mass, mW/g. Zero or positive.
        density_kg_m3: muscle density used to convert per-volume to per-mass energetics, kg/m³.

    The SE must be stiff enough that at P0 it leaves the CE a positive length:
    P0 / alpha < 1 - Lse0.
    """

    P0_mN_mm2: float
    a_mN_mm2: float
    b_L0_s: float
    alpha_mN_mm2_per_L0: float
    Lse0_L0: float = SE_SLACK_LENGTH_L0
    k_mW_g: float = 0.0
    density_kg_m3: float = units.MUSCLE_DENSITY_KG_M3

    #: Short symbols accepted by :meth:`replace` and the command line (``--set b=0.5``).
    SYMBOLS = {
        "P0": "P0_mN_mm2",
        "a": "a_mN_mm2",
        "b": "b_L0_s",
        "alpha": "alpha_mN_mm2_per_L0",
        "Lse0": "Lse0_L0",
        "k": "k_mW_g",
        "density": "density_kg_m3",
    }
    #: Unit of each field, as printed in messages.
    UNITS = {
        "P0_mN_mm2": "mN/mm²",
        "a_mN_mm2": "mN/mm²",
        "b_L0_s": "L0/s",
        "alpha_mN_mm2_per_L0": "mN/mm² per L0",
        "Lse0_L0": "L0",
        "k_mW_g": "mW/g",
        "density_kg_m3": "kg/m³",
    }

    def __post_init__(self) -> None:
        for name in ("P0_mN_mm2", "a_mN_mm2", "b_L0_s", "alpha_mN_mm2_per_L0", "density_kg_m3"):
            self._check(name, lambda x: x > 0, "positive and finite (> 0)")
        self._check("k_mW_g", lambda x: x >= 0, "zero or positive and finite (>= 0)")
        self._check("Lse0_L0", lambda x: 0 < x < 1, "strictly between 0 and 1 L0")
        se_stretch_at_P0 = self.P0_mN_mm2 / self.alpha_mN_mm2_per_L0
        if se_stretch_at_P0 >= self.Lce0_L0:
            raise ParameterError(
                f"HillParams.alpha_mN_mm2_per_L0 = {self.alpha_mN_mm2_per_L0!r} mN/mm² per L0 is too "
                f"soft: at P0 the SE would stretch by P0/alpha = {se_stretch_at_P0:.4g} L0, leaving "
                f"the CE no length (1 - Lse0 = {self.Lce0_L0:.4g} L0); alpha must exceed "
                f"P0/(1 - Lse0) = {self.P0_mN_mm2 / self.Lce0_L0:.4g}"
            )

    def _check(self, name: str, ok: Callable[[float], bool], allowed: str) -> None:
        value = getattr(self, name)
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ParameterError(
                f"HillParams.{name} = {value!r} is not a number; it must be {allowed}, "
                f"in {self.UNITS[name]}"
            ) from None
        if isinstance(value, bool) or not math.isfinite(number) or not ok(number):
            raise ParameterError(
                f"HillParams.{name} = {value!r} {self.UNITS[name]} is not allowed: it must be {allowed}"
            )
        object.__setattr__(self, name, number)

    # --- derived quantities -------------------------------------------------------------------
    @property
    def a_rel(self) -> float:
        """a/P0, dimensionless (Hill's curvature constant)."""
        return self.a_mN_mm2 / self.P0_mN_mm2

    @property
    def Vmax_L0_s(self) -> float:
        """Unloaded shortening velocity Vmax = b·P0/a, L0/s."""
        return self.b_L0_s * self.P0_mN_mm2 / self.a_mN_mm2

    @property
    def Lce0_L0(self) -> float:
        """CE length at t = 0, L0: the SE is just taut, so Lce0 = 1 - Lse0."""
        return 1.0 - self.Lse0_L0

    @property
    def k_power_density(self) -> float:
        """Isometric heat rate k per unit volume, mN/mm²·L0/s (the model's own unit)."""
        return float(units.mW_per_g_to_power_density(self.k_mW_g, self.density_kg_m3))

    # --- construction -------------------------------------------------------------------------
    def replace(self, **changes: float) -> "HillParams":
        """A validated copy with some fields changed; keys are field names or :attr:`SYMBOLS`.

        Fields are independent: changing P0 does not change alpha.
        """
        fields = {}
        for key, value in changes.items():
            name = self.SYMBOLS.get(key, key)
            if name not in self.UNITS:
                allowed = ", ".join(f"{s} ({f}, {self.UNITS[f]})" for s, f in self.SYMBOLS.items())
                raise ParameterError(f"unknown Hill parameter {key!r}; allowed: {allowed}")
            fields[name] = value
        return dataclasses.replace(self, **fields)

    def as_dict(self) -> dict[str, float]:
        """Field name → value, in the units the names carry."""
        return dataclasses.asdict(self)

    @classmethod
    def soleus(cls) -> "HillParams":
        """Mouse soleus (slow-twitch), 21 °C: the published constants.

        Barclay, Constable & Gibbs (1993) J Physiol 472:61–80, mean values: P0 = 227.6 mN/mm²,
        a/P0 = 0.142, b = 0.34 L0/s, isometric heat rate k = 26.8 mW/g. SE as in every preset:
        alpha = P0/0.1, Lse0 = 0.3 L0.
        """
        P0 = 227.6
        return cls(P0, 0.142 * P0, 0.34, P0 / SE_STRAIN_AT_P0_L0, SE_SLACK_LENGTH_L0, 26.8)

    @classmethod
    def edl(cls) -> "HillParams":
        """Mouse extensor digitorum longus (fast-twitch), 21 °C: the published constants.

        Barclay, Constable & Gibbs (1993) J Physiol 472:61–80, mean values: P0 = 172.2 mN/mm²,
        a/P0 = 0.340, b = 1.97 L0/s, isometric heat rate k = 134.2 mW/g. SE as in every preset:
        alpha = P0/0.1, Lse0 = 0.3 L0.
        """
        P0 = 172.2
        return cls(P0, 0.340 * P0, 1.97, P0 / SE_STRAIN_AT_P0_L0, SE_SLACK_LENGTH_L0, 134.2)

    @classmethod
    def holmes2006(cls) -> "HillParams":
        """Frog sartorius at 0 °C as simulated by Holmes (2006) Adv Physiol Educ 30:67–72.

        Holmes takes Hill's (1938) constants: a = 37.24 mN/mm², b = 0.325 L0/s, a/P0 = 0.257
        (so P0 = a/0.257 = 144.9 mN/mm²), SE alpha = P0/0.1, Lse0 = 0.3 L0, and a maintenance
        heat rate k = a/25. Holmes works in his own heat units, stress × L0 (mN/mm²·L0 = kJ/m³),
        so k = a/25 = 1.4896 mN/mm²·L0/s = 1.4896 kW/m³, which is 1.405 mW/g at 1060 kg/m³.
        """
        a = 37.24
        P0 = a / 0.257
        k_power_density = a / 25.0
        k_mW_g = float(units.power_density_to_mW_per_g(k_power_density))
        return cls(P0, a, 0.325, P0 / SE_STRAIN_AT_P0_L0, SE_SLACK_LENGTH_L0, k_mW_g)


#: Preset name → constructor, for the command line and :func:`preset`.
PRESETS: Mapping[str, Callable[[], HillParams]] = {
    "soleus": HillParams.soleus,
    "edl": HillParams.edl,
    "holmes2006": HillParams.holmes2006,
}


def preset(name: str) -> HillParams:
    """The preset called ``name`` (one of :data:`PRESETS`)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ParameterError(
            f"unknown fiber preset {name!r}; choose one of: {', '.join(PRESETS)}"
        ) from None


def as_params(value: "HillParams | str", owner: str, name: str = "params") -> HillParams:
    """``value`` if it is a HillParams, the preset it names if it is a preset name; else ParameterError.

    ``owner`` (the function) and ``name`` (its argument) are named in the error.
    """
    if isinstance(value, HillParams):
        return value
    if isinstance(value, str):
        if value in PRESETS:
            return PRESETS[value]()
        raise ParameterError(f"{owner}: {name} = {value!r} is not a preset name; use one of {', '.join(PRESETS)}, "
                             f"or a HillParams (e.g. hill_mj.HillParams.edl())")
    raise ParameterError(f"{owner}: {name} = {value!r} is a {type(value).__name__}; expected a HillParams "
                         f"(e.g. hill_mj.HillParams.edl(), or hill_mj.physics.params.load_params(file)) or a preset name "
                         f"({', '.join(PRESETS)})")


# --- parameter files -----------------------------------------------------------------------------

#: Format version of parameter files written by :func:`save_params`.
PARAMS_FILE_VERSION = 1


def save_params(params: HillParams, path, *, name: str, source: str, extra: dict | None = None):
    """Write ``params`` as a JSON parameter file that every command accepts (``--params FILE``).

    The file names every field with its unit; ``extra`` (e.g. a fit's uncertainties) is kept
    beside the parameters for the reader and ignored when loading.
    """
    import json

    from hill_mj._io import atomic_open

    document = {
        "hill_mj_params": PARAMS_FILE_VERSION,
        "name": name,
        "source": source,
        "params": params.as_dict(),
        "units": dict(HillParams.UNITS),
        **({"extra": extra} if extra else {}),
    }
    with atomic_open(path, "parameter file") as f:
        json.dump(document, f, indent=2, ensure_ascii=False)
        f.write("\n")
    return path


def load_params(path) -> HillParams:
    """The validated HillParams of a parameter file written by :func:`save_params`."""
    import json

    try:
        with open(path) as f:
            document = json.load(f)
    except OSError as exc:
        raise ParameterError(f"cannot read the parameter file {str(path)!r}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ParameterError(f"{str(path)!r} is not a hill_mj parameter file (invalid JSON: {exc})") from None
    if not isinstance(document, dict) or document.get("hill_mj_params") != PARAMS_FILE_VERSION:
        raise ParameterError(f"{str(path)!r} is not a hill_mj parameter file of version {PARAMS_FILE_VERSION} "
                             f"(write one with `hill-mj fit ... --params-out FILE`)")
    values = document.get("params")
    fields = {f.name for f in dataclasses.fields(HillParams)}
    if not isinstance(values, dict) or set(values) != fields:
        given = set(values) if isinstance(values, dict) else set()
        raise ParameterError(
            f"{str(path)!r}: 'params' must give exactly {', '.join(sorted(fields))}; "
            f"missing {', '.join(sorted(fields - given)) or 'none'}, unknown {', '.join(sorted(given - fields)) or 'none'}"
        )
    try:
        return HillParams(**values)
    except ParameterError as exc:
        raise ParameterError(f"{str(path)!r}: {exc}") from None


# --- activation dynamics -------------------------------------------------------------------------


#: The activation laws an :class:`Activation` can follow (``Activation.law``).
ACTIVATION_LAWS = ("mujoco", "degroote2016")
#: De Groote et al.'s (2016) smoothing b of the switch between activation and deactivation, 1 per
#: unit of excitation: OpenSim's default ``activation_dynamics_smoothing`` (as published; OpenSim's
#: documentation recommends 10 for speeds closer to the time constants').
DEGROOTE_ACTIVATION_SMOOTHING = 0.1


@dataclasses.dataclass(frozen=True)
class Activation:
    """First-order activation dynamics from an excitation u in [0, 1] to an activation A in [0, 1].

    ``law="mujoco"`` (the default), MuJoCo's own muscle dynamics (an actuator with dyntype
    ``muscle``): dA/dt = (u - A) / tau, with tau = tau_act (0.5 + 1.5 A) while u > A and
    tau_deact / (0.5 + 1.5 A) otherwise (Millard et al. 2013, J Biomech Eng 135:021005, as MuJoCo
    implements it). With a smoothing width w > 0 (MuJoCo's ``tausmooth``) tau passes smoothly
    between the two, tau = tau_d + (tau_a - tau_d) S(du/w + 1/2), S MuJoCo's quintic sigmoid.

    ``law="degroote2016"``, De Groote et al.'s (2016) smoothed switch, as OpenSim's
    DeGrooteFregly2016Muscle has it::

        dA/dt = [ (f + 1/2) / (tau_act (1/2 + 3/2 A)) + (1/2 + 3/2 A) (1/2 - f) / tau_deact ] (u - A)
        f = 1/2 tanh(b (u - A)),   b = ``smoothing`` (OpenSim's activation_dynamics_smoothing)

    As b grows it becomes MuJoCo's law without smoothing (f = +-1/2); at OpenSim's default b = 0.1
    f stays within +-0.05, so activation and deactivation both run at nearly the mean of the two
    rates. hill_mj clips u to [0, 1] (OpenSim does not clip its control). Its update over a step is
    :func:`hill_mj.engine.actuator.degroote_activation_after` (``activation_update="log-rk4"``).

    Attributes:
        tau_act_s: activation time constant, s. Positive, finite.
        tau_deact_s: deactivation time constant, s. Positive, finite.
        smoothing_width: MuJoCo's ``tausmooth``, in excitation units; 0 (the default) switches
            at u = A. Zero or positive (MuJoCo's law and curves only, see hill_mj.engine.model.add_muscle).
        law: "mujoco" or "degroote2016" (:data:`ACTIVATION_LAWS`).
        smoothing: De Groote's b, per unit of excitation, positive and finite; None (the default)
            takes :data:`DEGROOTE_ACTIVATION_SMOOTHING` (0.1, OpenSim's default) for the
            "degroote2016" law. Only for that law.
    """

    tau_act_s: float = 0.01
    tau_deact_s: float = 0.04
    smoothing_width: float = 0.0
    law: str = "mujoco"
    smoothing: float | None = None

    def __post_init__(self) -> None:
        for name in ("tau_act_s", "tau_deact_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < math.inf):
                raise ParameterError(f"Activation.{name} = {value!r} s is not allowed: it must be positive and finite")
        w = self.smoothing_width
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (0 <= w < math.inf):
            raise ParameterError(f"Activation.smoothing_width = {w!r} is not allowed: it must be zero or positive and "
                                 f"finite")
        if self.law not in ACTIVATION_LAWS:
            raise ParameterError(f"Activation.law = {self.law!r} is not allowed: choose one of "
                                 f"{', '.join(ACTIVATION_LAWS)}")
        b = self.smoothing
        if self.law == "mujoco":
            if b is not None:
                raise ParameterError(f"Activation.smoothing = {b!r} belongs to law='degroote2016' (De Groote's b); "
                                     f"MuJoCo's law is smoothed by smoothing_width")
            return
        if w:
            raise ParameterError(f"Activation.smoothing_width = {w!r} belongs to law='mujoco' (MuJoCo's tausmooth); "
                                 f"De Groote's law is smoothed by smoothing (its b)")
        if b is None:
            b = DEGROOTE_ACTIVATION_SMOOTHING
        if isinstance(b, bool) or not isinstance(b, (int, float)) or not (0 < b < math.inf):
            raise ParameterError(f"Activation.smoothing = {b!r} (De Groote's b, per unit of excitation) is not "
                                 f"allowed: it must be positive and finite")
        object.__setattr__(self, "smoothing", float(b))

    @classmethod
    def degroote2016(cls, tau_act_s: float = 0.015, tau_deact_s: float = 0.06,
                     smoothing: float = DEGROOTE_ACTIVATION_SMOOTHING) -> "Activation":
        """De Groote, Kinney, Rao & Fregly (2016) Ann Biomed Eng 44:2922: their activation dynamics with
        the published constants, OpenSim's DeGrooteFregly2016Muscle defaults: tau_act 15 ms, tau_deact
        60 ms, b = 0.1."""
        return cls(tau_act_s, tau_deact_s, law="degroote2016", smoothing=smoothing)


#: Fibre-type activation time constants. EDL (fast): MuJoCo's default muscle time constants,
#: 0.01 s and 0.04 s (MuJoCo documentation, after Millard et al. 2013). Soleus (slow) and the
#: frog at 0 °C: three times slower, an assumption in line with the roughly threefold slower
#: twitch of mouse soleus than EDL, not a measured activation constant.
ACTIVATION_PRESETS: Mapping[str, Activation] = {
    "edl": Activation(0.01, 0.04),
    "soleus": Activation(0.03, 0.12),
    "holmes2006": Activation(0.03, 0.12),
}
