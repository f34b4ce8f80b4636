"""Hill muscles in MuJoCo models: add one to a tendon of an MjSpec, and find them in a compiled model.

A Hill muscle called ``name`` on a tendon is two or three MuJoCo actuators, in this order, and one
custom numeric:

``name`` (only with activation dynamics; dyntype ``muscle``, zero gain: no force)
    Its ctrl is the excitation u in [0, 1] (yours to set, as for a MuJoCo muscle); MuJoCo
    integrates the activation A in its ``act`` (see :class:`~hill_mj.params.Activation`).
``name`` without activation dynamics, ``name/se`` with them (dyntype integrator)
    The series-elastic element. Its ``act`` is the CE shortening since reset, s = Lce_ref - Lce
    (0 at reset, positive when the CE has shortened, like every velocity here). MuJoCo itself
    computes the SE force from it: with gain -alpha F and an affine bias (alpha F L_ref,
    -alpha F / X, 0) the actuator force is -F alpha (L/X - L_ref + s) = -F P, a pull of
    P = alpha (L - Lce - Lse0) on the tendon, and ``forcerange = [-FORCE_LIMIT, 0]`` makes the SE
    tension-only. Its ctrl is ds/dt = v_ce, written each step by the control callback
    (:mod:`hill_mj.actuator`). F and X are the force and length scales below (1 in the rig).
``name/heat`` (dyntype integrator, zero gain: no force)
    Its ``act`` is the heat produced since reset, H; its ctrl is the heat rate. Its gear is 1/X,
    so its ``actuator_length`` is the MTU length in L0, which the callback reads.
``hill_mj/name`` (custom numeric)
    The parameters in the order of :data:`NUMERIC_FIELDS`: the muscle's own record, from which
    :func:`muscles` rebuilds it.

The Hill model runs in normalised units (lengths in L0, forces as stresses, see
:mod:`hill_mj.units`); a muscle in a model with physical units carries two scales: F, newtons per
unit of model stress (its cross-sectional area in mm² × 1e-3), and X, metres per L0 (its
reference MTU length). In the slider rig both are 1 and the model is in normalised units.

The control callback does not read the numeric: each Hill SE actuator carries the constants the
update needs in its ``dynprm`` (unused by integrator dynamics), tagged with :data:`SE_TAG`, and
the heat actuator after it its heat model, tagged with :data:`HEAT_TAG`, so that a compiled
callback can find every muscle of any model by itself. :func:`muscles` checks that the two
records agree.

``L_ref`` is the MTU length (in L0) at which the SE is just taut while the CE has its reference
length ``L_ref - Lse0``; in the slider rig it is L0 = 1. Storing s rather than Lce in ``act``
makes ``mj_resetData`` (which zeroes ``act``) restore the initial state.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from hill_mj.energetics import HeatModel, Hill1938, ShorteningHeat, Umberger2003, from_numeric
from hill_mj.params import Activation, HillParams, ParameterError

__all__ = [
    "Muscle",
    "ModelError",
    "add_muscle",
    "muscles",
    "muscle",
    "INTEGRATORS",
    "NUMERIC_PREFIX",
    "NUMERIC_FIELDS",
    "HEAT_SUFFIX",
    "SE_SUFFIX",
    "SE_TAG",
    "HEAT_TAG",
    "FORCE_LENGTH_SHAPE",
]

NUMERIC_PREFIX = "hill_mj/"
HEAT_SUFFIX = "/heat"
SE_SUFFIX = "/se"
#: Layout of the custom numeric ``hill_mj/<name>``: a layout version, then the fields below.
NUMERIC_VERSION = 3.0
NUMERIC_FIELDS = tuple(f.name for f in dataclasses.fields(HillParams)) + (
    "length_ref_L0",
    "heat_model", "heat_p1", "heat_p2", "heat_p3",
    "tau_act_s", "tau_deact_s",  # 0, 0: no activation dynamics (maximal activation)
    "force_length_shape", "optimal_length_L0",  # shape 0: no force-length relation
    "eccentric_force_ratio",  # 0: Hill's hyperbola for lengthening too
    "force_scale_N", "length_scale_m", "mass_kg",  # mass 0: not given
)
#: Tags in dynprm[0] of a Hill SE actuator and of its heat actuator (6 significant digits, so
#: that they survive MjSpec.to_xml).
SE_TAG = 1938.01
HEAT_TAG = 1938.02
#: Heat-model codes in the heat actuator's dynprm[3]: dH/dt = A h + c v (0), Hill's with a
#: velocity-dependent coefficient (1), Umberger 2003 (2).
HEAT_LINEAR, HEAT_VELOCITY_DEPENDENT, HEAT_UMBERGER = 0.0, 1.0, 2.0
#: Shape factor of the optional Gaussian force–length relation, f_L = exp(-(Lce/Lopt - 1)² / shape)
#: (Thelen 2003, J Biomech Eng 125:70, gamma = 0.45).
FORCE_LENGTH_SHAPE = 0.45
#: Eccentric plateau of the optional lengthening branch: the force a lengthening CE approaches, as a
#: multiple of its isometric force (about 1.8 in Katz 1939, J Physiol 96:45; Hill-type models use
#: 1.4-1.8). A relaxed CE (no capacity) then yields, at up to ECCENTRIC_SPEED_LIMIT × Vmax.
ECCENTRIC_FORCE_RATIO = 1.8
ECCENTRIC_SPEED_LIMIT = 10.0
#: Lower end of the force actuator's forcerange: effectively unlimited tension, finite so that
#: ``MjSpec.to_xml`` writes it back faithfully.
FORCE_LIMIT = 1.0e30
#: MJCF files store numbers to 6 significant digits (MjSpec.to_xml), so copies of one value in a
#: saved model may differ by this much.
_MJCF_RTOL = 1e-5

#: Integrator names accepted across hill_mj, mapped to MuJoCo's.
INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


class ModelError(ValueError):
    """A model, tendon or muscle name is wrong, or a model's Hill data is inconsistent."""


def _kernel(params: HillParams, heat_model: HeatModel, length_ref: float, has_activation: bool,
            force_length_shape: float, optimal_length: float, eccentric: float) -> tuple[list[float], list[float]]:
    """The dynprm of the SE actuator and of the heat actuator: what the control callback reads."""
    p = params
    se = [SE_TAG, p.P0_mN_mm2, p.a_mN_mm2, p.b_L0_s, p.alpha_mN_mm2_per_L0, length_ref,
          length_ref - p.Lse0_L0, 1.0 if has_activation else 0.0, force_length_shape, optimal_length]
    linear = heat_model.linear(p)
    if linear is not None:
        heat = [HEAT_TAG, linear[0], linear[1], HEAT_LINEAR, 0.0, 0.0, 0.0]
    elif isinstance(heat_model, ShorteningHeat):
        heat = [HEAT_TAG, heat_model._maintenance(p), heat_model.coefficient_mN_mm2, HEAT_VELOCITY_DEPENDENT,
                heat_model.velocity_coefficient / p.Vmax_L0_s, 0.0, 0.0]
    else:
        heat = [HEAT_TAG, 0.0, 0.0, HEAT_UMBERGER, heat_model.slow_twitch_fraction, heat_model.aerobic_factor,
                p.density_kg_m3 / 1000.0]
    heat += [0.0] * (7 - len(heat))
    return se, heat + [eccentric, ECCENTRIC_SPEED_LIMIT * p.Vmax_L0_s if eccentric > 0 else 0.0, 0.0]


def _positive(name: str, value: object, unit: str, owner: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < math.inf):
        raise ParameterError(f"{owner}: {name} = {value!r} {unit} is not allowed: it must be positive and finite")
    return float(value)


def add_muscle(
    spec: mujoco.MjSpec,
    params: HillParams,
    *,
    name: str = "muscle",
    tendon: str,
    length_ref_L0: float = 1.0,
    heat_model: HeatModel | None = None,
    activation: Activation | None = None,
    force_length_shape: float = 0.0,
    optimal_length_L0: float | None = None,
    eccentric_force_ratio: float = 0.0,
    force_scale_N: float = 1.0,
    length_scale_m: float = 1.0,
    mass_kg: float | None = None,
) -> None:
    """Add a Hill muscle–tendon unit called ``name`` acting on the tendon ``tendon`` of ``spec``.

    Args:
        params: the muscle, in normalised units (L0 = ``length_scale_m`` metres).
        length_ref_L0: L_ref, the MTU length in L0 at which the SE is just taut with the CE at its
            reference length (the CE's optimal length when a force–length relation is on).
        heat_model: one of :mod:`hill_mj.energetics`'s (default: Hill 1938).
        activation: first-order activation dynamics; None means maximal activation throughout
            (the muscle then has no excitation input).
        force_length_shape: 0 for none (the default), else the Gaussian shape factor of
            f_L = exp(-(Lce/Lopt - 1)² / shape) scaling the CE's force capacity
            (:data:`FORCE_LENGTH_SHAPE` is Thelen's 0.45).
        optimal_length_L0: Lopt of the force–length relation, L0; None: the CE reference length
            ``length_ref_L0 - Lse0``.
        eccentric_force_ratio: 0 (the default) keeps Hill's hyperbola for a lengthening CE too,
            where it can never lengthen faster than b; otherwise the plateau F (> 1, e.g.
            :data:`ECCENTRIC_FORCE_RATIO`) of a lengthening branch v = v_e (q P0 - P)/(F q P0 - P),
            with v_e = b (F - 1) q P0 / (a + q P0) so that both branches meet with the same slope at
            P = q P0; beyond F q P0, or without capacity (q = 0), the CE yields at
            :data:`ECCENTRIC_SPEED_LIMIT` × Vmax. Limb models need it: without it a relaxed
            antagonist brakes every movement.
        force_scale_N, length_scale_m: F and X of the module docstring (1 for the slider rig).
        mass_kg: the muscle's mass, for reports; None if not known.
    """
    owner = f"add_muscle({name!r})"
    heat_model = Hill1938() if heat_model is None else heat_model
    if not isinstance(params, HillParams):
        raise TypeError(f"{owner}: params must be a HillParams, got {type(params).__name__}")
    if not isinstance(heat_model, (Hill1938, ShorteningHeat, Umberger2003)):
        raise TypeError(f"{owner}: heat_model must be a heat model of hill_mj.energetics, got {type(heat_model).__name__}")
    if activation is not None and not isinstance(activation, Activation):
        raise TypeError(f"{owner}: activation must be a hill_mj.Activation or None, got {type(activation).__name__}")
    tendons = [t.name for t in spec.tendons]
    if tendon not in tendons:
        raise ModelError(
            f"{owner}: tendon {tendon!r} not in the model; its tendons are: "
            f"{', '.join(repr(t) for t in tendons) or '(none)'}"
        )
    names = [name, name + SE_SUFFIX, name + HEAT_SUFFIX] if activation else [name, name + HEAT_SUFFIX]
    taken = {a.name for a in spec.actuators}
    for new in names:
        if not name or new in taken:
            raise ModelError(f"{owner}: actuator name {new!r} is empty or already in the model")
    if not (isinstance(length_ref_L0, (int, float)) and math.isfinite(length_ref_L0) and length_ref_L0 > params.Lse0_L0):
        raise ParameterError(
            f"{owner}: length_ref_L0 = {length_ref_L0!r} must be finite and longer than the SE "
            f"slack length Lse0 = {params.Lse0_L0} L0"
        )
    if not (isinstance(force_length_shape, (int, float)) and 0 <= force_length_shape < math.inf):
        raise ParameterError(f"{owner}: force_length_shape = {force_length_shape!r}: must be 0 (off) or positive")
    if not (isinstance(eccentric_force_ratio, (int, float)) and (eccentric_force_ratio == 0 or 1 < eccentric_force_ratio < math.inf)):
        raise ParameterError(f"{owner}: eccentric_force_ratio = {eccentric_force_ratio!r}: must be 0 (off) or above 1")
    lopt = float(length_ref_L0 - params.Lse0_L0) if optimal_length_L0 is None else _positive(
        "optimal_length_L0", optimal_length_L0, "L0", owner)
    F = _positive("force_scale_N", force_scale_N, "N per mN/mm²", owner)
    X = _positive("length_scale_m", length_scale_m, "m per L0", owner)
    mass = 0.0 if mass_kg is None else _positive("mass_kg", mass_kg, "kg", owner)
    alpha = params.alpha_mN_mm2_per_L0
    se_dynprm, heat_dynprm = _kernel(params, heat_model, float(length_ref_L0), activation is not None,
                                     float(force_length_shape), lopt, float(eccentric_force_ratio))
    common = dict(trntype=mujoco.mjtTrn.mjTRN_TENDON, target=tendon)

    if activation is not None:
        act = spec.add_actuator(name=name, dyntype=mujoco.mjtDyn.mjDYN_MUSCLE, **common)
        act.dynprm[:3] = [activation.tau_act_s, activation.tau_deact_s, 0.0]
        act.gainprm[0] = 0.0
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [0.0, 1.0]

    force = spec.add_actuator(
        name=names[-2],
        dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        **common,
    )
    force.dynprm[:] = se_dynprm
    force.gainprm[0] = -alpha * F
    force.biasprm[:3] = [alpha * F * length_ref_L0, -alpha * F / X, 0.0]
    force.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    force.forcerange = [-FORCE_LIMIT, 0.0]
    force.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    force.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE

    heat = spec.add_actuator(name=names[-1], dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR, **common)
    heat.dynprm[:] = heat_dynprm
    heat.gear[0] = 1.0 / X
    heat.gainprm[0] = 0.0
    heat.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    heat.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE

    record = [getattr(params, f.name) for f in dataclasses.fields(HillParams)] + [
        float(length_ref_L0), heat_model.code, *heat_model.numeric(),
        *((activation.tau_act_s, activation.tau_deact_s) if activation else (0.0, 0.0)),
        float(force_length_shape), lopt, float(eccentric_force_ratio), F, X, mass,
    ]
    spec.add_numeric(name=NUMERIC_PREFIX + name, data=[NUMERIC_VERSION, *record])


@dataclasses.dataclass(frozen=True)
class Muscle:
    """One Hill muscle of a compiled model: where its state lives and its parameters.

    The accessors read an ``MjData`` whose position stage is current (after ``mj_forward`` or
    ``mj_step``'s own forward pass). Those without a unit in their name use the Hill model's
    normalised units (L0, mN/mm²); the ``_N``, ``_m`` and ``_J`` ones are physical.
    """

    name: str
    params: HillParams
    heat_model: HeatModel
    length_ref_L0: float
    activation: Activation | None
    force_length_shape: float
    optimal_length_L0: float
    eccentric_force_ratio: float
    force_scale_N: float
    length_scale_m: float
    mass_kg: float | None
    force_actuator: int  # the SE actuator; ctrl index of ds/dt = v_ce
    heat_actuator: int  # ``name/heat``; ctrl index of dH/dt
    activation_actuator: int  # ``name`` when there are activation dynamics, else -1
    ce_adr: int  # index in d.act of the CE shortening s = Lce_ref - Lce
    heat_adr: int  # index in d.act of H
    activation_adr: int  # index in d.act of the activation A, else -1

    @property
    def ce_length_ref_L0(self) -> float:
        """CE length at reset (s = 0), L0."""
        return self.length_ref_L0 - self.params.Lse0_L0

    def length(self, d: mujoco.MjData) -> float:
        """MTU (tendon) length L, L0."""
        return float(d.actuator_length[self.heat_actuator])

    def ce_length(self, d: mujoco.MjData) -> float:
        """CE length Lce, L0."""
        return self.ce_length_ref_L0 - float(d.act[self.ce_adr])

    def se_length(self, d: mujoco.MjData) -> float:
        """SE length Lse = L - Lce, L0."""
        return self.length(d) - self.ce_length(d)

    def force(self, d: mujoco.MjData) -> float:
        """SE (= muscle) force P >= 0, mN/mm², as MuJoCo applied it."""
        return -float(d.actuator_force[self.force_actuator]) / self.force_scale_N

    def heat(self, d: mujoco.MjData) -> float:
        """Heat produced since reset, mN/mm²·L0 (see :func:`hill_mj.energetics.to_mJ_per_g`)."""
        return float(d.act[self.heat_adr])

    def activation_level(self, d: mujoco.MjData) -> float:
        """Activation A in [0, 1] (1 for a muscle without activation dynamics)."""
        return 1.0 if self.activation_adr < 0 else float(d.act[self.activation_adr])

    def force_N(self, d: mujoco.MjData) -> float:
        """Muscle (tendon) force, N."""
        return -float(d.actuator_force[self.force_actuator])

    def length_m(self, d: mujoco.MjData) -> float:
        """MTU (tendon) length, m."""
        return float(d.actuator_length[self.force_actuator])

    def ce_length_m(self, d: mujoco.MjData) -> float:
        """CE (fibre) length, m."""
        return self.ce_length(d) * self.length_scale_m

    def heat_J(self, d: mujoco.MjData) -> float:
        """Heat produced since reset, J."""
        return self.heat(d) * self.force_scale_N * self.length_scale_m


def _actuator_id(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)


def _check(condition: bool, numeric_name: str, what: str) -> None:
    if not condition:
        raise ModelError(f"Hill muscle {numeric_name[len(NUMERIC_PREFIX):]!r}: {what}; build muscles with "
                         f"hill_mj.add_muscle (or attach_muscle / convert_muscles) rather than editing them")


def _close(a, b) -> bool:
    return bool(np.allclose(a, b, rtol=_MJCF_RTOL, atol=0.0))


def muscles(model: mujoco.MjModel) -> tuple[Muscle, ...]:
    """Every Hill muscle of ``model``, in the order their numerics appear."""
    found = []
    for i in range(model.nnumeric):
        numeric_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i)
        if not numeric_name or not numeric_name.startswith(NUMERIC_PREFIX):
            continue
        name = numeric_name[len(NUMERIC_PREFIX):]
        adr, size = model.numeric_adr[i], model.numeric_size[i]
        data = model.numeric_data[adr:adr + size]
        if size != 1 + len(NUMERIC_FIELDS) or data[0] != NUMERIC_VERSION:
            raise ModelError(
                f"numeric {numeric_name!r} has {size} values (version {data[0] if size else '?'}); "
                f"hill_mj expects {1 + len(NUMERIC_FIELDS)}: version {NUMERIC_VERSION:g}, "
                f"{', '.join(NUMERIC_FIELDS)}; rebuild the muscle with this hill_mj"
            )
        values = dict(zip(NUMERIC_FIELDS, (float(x) for x in data[1:])))
        record = {f.name: values[f.name] for f in dataclasses.fields(HillParams)}
        try:
            params = HillParams(**record)
            heat_model = from_numeric(values["heat_model"], (values["heat_p1"], values["heat_p2"], values["heat_p3"]))
            activation = (Activation(values["tau_act_s"], values["tau_deact_s"])
                          if values["tau_act_s"] > 0 or values["tau_deact_s"] > 0 else None)
        except ParameterError as exc:
            raise ModelError(f"numeric {numeric_name!r}: {exc}") from None
        length_ref, shape, lopt = values["length_ref_L0"], values["force_length_shape"], values["optimal_length_L0"]
        F, X = values["force_scale_N"], values["length_scale_m"]

        names = [name, name + SE_SUFFIX, name + HEAT_SUFFIX] if activation else [name, name + HEAT_SUFFIX]
        ids = [_actuator_id(model, n) for n in names]
        missing = [n for n, k in zip(names, ids) if k < 0]
        if missing:
            raise ModelError(f"numeric {numeric_name!r} describes a Hill muscle, but actuator "
                             f"{', '.join(repr(n) for n in missing)} is missing")
        _check(ids == list(range(ids[0], ids[0] + len(ids))), numeric_name,
               f"its actuators {', '.join(names)} must be consecutive, in that order")
        se_id, heat_id = ids[-2], ids[-1]
        act_id = ids[0] if activation else -1
        for k in (se_id, heat_id):
            _check(model.actuator_dyntype[k] == mujoco.mjtDyn.mjDYN_INTEGRATOR, numeric_name,
                   f"actuator {model.actuator(k).name!r} must have dyntype integrator")
        if activation:
            _check(model.actuator_dyntype[act_id] == mujoco.mjtDyn.mjDYN_MUSCLE, numeric_name,
                   f"actuator {name!r} must have dyntype muscle (its activation dynamics)")
        # MuJoCo's own SE force, and the constants the callback reads, must both match the record.
        alpha = params.alpha_mN_mm2_per_L0
        gain = float(model.actuator_gainprm[se_id, 0])
        bias = model.actuator_biasprm[se_id, :3]
        _check(_close([gain, *bias], [-alpha * F, alpha * F * length_ref, -alpha * F / X, 0.0]), numeric_name,
               f"gainprm[0] = {gain!r} and biasprm[:3] = {bias.tolist()} do not match alpha = {alpha!r}, "
               f"L_ref = {length_ref!r}, F = {F!r}, X = {X!r} (expected -alpha F and "
               f"[alpha F L_ref, -alpha F / X, 0])")
        ecc = values["eccentric_force_ratio"]
        se_k, heat_k = _kernel(params, heat_model, length_ref, activation is not None, shape, lopt, ecc)
        _check(_close(model.actuator_dynprm[se_id], se_k) and _close(model.actuator_dynprm[heat_id], heat_k),
               numeric_name, "the constants in its actuators' dynprm do not match its numeric")
        found.append(
            Muscle(
                name=name,
                params=params,
                heat_model=heat_model,
                length_ref_L0=length_ref,
                activation=activation,
                force_length_shape=shape,
                optimal_length_L0=lopt,
                eccentric_force_ratio=ecc,
                force_scale_N=F,
                length_scale_m=X,
                mass_kg=values["mass_kg"] or None,
                force_actuator=se_id,
                heat_actuator=heat_id,
                activation_actuator=act_id,
                ce_adr=int(model.actuator_actadr[se_id]),
                heat_adr=int(model.actuator_actadr[heat_id]),
                activation_adr=int(model.actuator_actadr[act_id]) if activation else -1,
            )
        )
    return tuple(found)


def muscle(model: mujoco.MjModel, name: str) -> Muscle:
    """The Hill muscle called ``name`` in ``model``."""
    table = muscles(model)
    for m in table:
        if m.name == name:
            return m
    raise ModelError(
        f"no Hill muscle {name!r} in the model; its Hill muscles are: "
        f"{', '.join(repr(m.name) for m in table) or '(none)'}"
    )
