"""Hill muscles in MuJoCo models: add one to a tendon of an MjSpec, and find them in a compiled model.

A Hill muscle called ``name`` on a tendon is two MuJoCo actuators and one custom numeric:

``name`` (general actuator, dyntype integrator)
    Its activation ``act`` is the CE shortening since reset, s = Lce_ref - Lce (0 at reset,
    positive when the CE has shortened, like every velocity here). MuJoCo itself computes the SE
    force from it: with gain -alpha and an affine bias (alpha L_ref, -alpha, 0) the actuator force
    is -alpha (L - L_ref + s) = -P, a pull of P = alpha (L - Lce - Lse0) on the tendon, and
    ``forcerange = [-FORCE_LIMIT, 0]`` makes the SE tension-only (a slack SE pushes nothing). Its
    ctrl is ds/dt = v_ce, written each step by the control callback (:mod:`hill_mj.actuator`).
``name/heat`` (general actuator, dyntype integrator, zero gain: no force)
    Its ``act`` is the heat produced since reset, H, in mN/mm²·L0; its ctrl is the heat rate.
``hill_mj/name`` (custom numeric)
    The parameters, in the order of :data:`NUMERIC_FIELDS`, and the heat model (a code and its
    three parameters, see :mod:`hill_mj.energetics`); the single source the callback reads.

``L_ref`` is the MTU length at which the SE is just taut while the CE has its reference length
``L_ref - Lse0``; in the slider rig of ``hill_mj.models.mtu`` it is L0 = 1. Storing s rather than
Lce in ``act`` makes ``mj_resetData`` (which zeroes ``act``) restore the initial state.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from hill_mj.energetics import HeatModel, Hill1938, ShorteningHeat, Umberger2003, from_numeric
from hill_mj.params import HillParams, ParameterError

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
]

NUMERIC_PREFIX = "hill_mj/"
HEAT_SUFFIX = "/heat"
#: Layout of the custom numeric ``hill_mj/<name>``: a layout version, then the fields below.
#: Version 1 (no heat model fields: Hill 1938) is still read.
NUMERIC_VERSION = 2.0
NUMERIC_FIELDS = tuple(f.name for f in dataclasses.fields(HillParams)) + (
    "length_ref_L0", "heat_model", "heat_p1", "heat_p2", "heat_p3")
_V1_FIELDS = NUMERIC_FIELDS[:-4]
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


def add_muscle(
    spec: mujoco.MjSpec,
    params: HillParams,
    *,
    name: str = "muscle",
    tendon: str,
    length_ref_L0: float = 1.0,
    heat_model: HeatModel | None = None,
) -> None:
    """Add a Hill muscle–tendon unit called ``name`` acting on the tendon ``tendon`` of ``spec``.

    ``heat_model`` is one of :mod:`hill_mj.energetics`'s (default: Hill 1938).
    """
    heat_model = Hill1938() if heat_model is None else heat_model
    if not isinstance(params, HillParams):
        raise TypeError(f"params must be a HillParams, got {type(params).__name__}")
    if not isinstance(heat_model, (Hill1938, ShorteningHeat, Umberger2003)):
        raise TypeError(f"heat_model must be a heat model of hill_mj.energetics, got {type(heat_model).__name__}")
    tendons = [t.name for t in spec.tendons]
    if tendon not in tendons:
        raise ModelError(
            f"add_muscle: tendon {tendon!r} not in the model; its tendons are: "
            f"{', '.join(repr(t) for t in tendons) or '(none)'}"
        )
    taken = {a.name for a in spec.actuators}
    for new in (name, name + HEAT_SUFFIX):
        if not name or new in taken:
            raise ModelError(f"add_muscle: actuator name {new!r} is empty or already in the model")
    if not (math.isfinite(length_ref_L0) and length_ref_L0 > params.Lse0_L0):
        raise ParameterError(
            f"add_muscle: length_ref_L0 = {length_ref_L0!r} must be finite and longer than the SE "
            f"slack length Lse0 = {params.Lse0_L0} L0"
        )
    alpha = params.alpha_mN_mm2_per_L0

    force = spec.add_actuator(
        name=name,
        trntype=mujoco.mjtTrn.mjTRN_TENDON,
        target=tendon,
        dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
    )
    force.gainprm[0] = -alpha
    force.biasprm[:3] = [alpha * length_ref_L0, -alpha, 0.0]
    force.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    force.forcerange = [-FORCE_LIMIT, 0.0]
    force.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    force.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE

    heat = spec.add_actuator(
        name=name + HEAT_SUFFIX,
        trntype=mujoco.mjtTrn.mjTRN_TENDON,
        target=tendon,
        dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR,
    )
    heat.gainprm[0] = 0.0
    heat.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    heat.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE

    values = [getattr(params, f) for f in _V1_FIELDS[:-1]] + [length_ref_L0, heat_model.code, *heat_model.numeric()]
    spec.add_numeric(name=NUMERIC_PREFIX + name, data=[NUMERIC_VERSION, *values])


@dataclasses.dataclass(frozen=True)
class Muscle:
    """One Hill muscle of a compiled model: where its state lives and its parameters.

    The accessors read an ``MjData`` whose position stage is current (after ``mj_forward`` or
    ``mj_step``'s own forward pass); lengths in L0, forces in mN/mm².
    """

    name: str
    params: HillParams
    heat_model: HeatModel
    length_ref_L0: float
    force_actuator: int  # actuator id of ``name``; ctrl index of ds/dt = v_ce
    heat_actuator: int  # actuator id of ``name/heat``; ctrl index of dH/dt
    ce_adr: int  # index in d.act of the CE shortening s = Lce_ref - Lce
    heat_adr: int  # index in d.act of H

    @property
    def ce_length_ref_L0(self) -> float:
        """CE length at reset (s = 0), L0."""
        return self.length_ref_L0 - self.params.Lse0_L0

    def length(self, d: mujoco.MjData) -> float:
        """MTU (tendon) length L, L0."""
        return float(d.actuator_length[self.force_actuator])

    def ce_length(self, d: mujoco.MjData) -> float:
        """CE length Lce, L0."""
        return self.ce_length_ref_L0 - float(d.act[self.ce_adr])

    def se_length(self, d: mujoco.MjData) -> float:
        """SE length Lse = L - Lce, L0."""
        return self.length(d) - self.ce_length(d)

    def force(self, d: mujoco.MjData) -> float:
        """SE (= muscle) force P >= 0, mN/mm², as MuJoCo applied it (minus the actuator force)."""
        return -float(d.actuator_force[self.force_actuator])

    def heat(self, d: mujoco.MjData) -> float:
        """Heat produced since reset, mN/mm²·L0 (see :func:`hill_mj.energetics.to_mJ_per_g`)."""
        return float(d.act[self.heat_adr])


def _actuator_id(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)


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
        layout = {NUMERIC_VERSION: NUMERIC_FIELDS, 1.0: _V1_FIELDS}.get(float(data[0]) if size else None)
        if layout is None or size != 1 + len(layout):
            raise ModelError(
                f"numeric {numeric_name!r} has {size} values (version {data[0] if size else '?'}); "
                f"hill_mj expects {1 + len(NUMERIC_FIELDS)}: version {NUMERIC_VERSION:g}, {', '.join(NUMERIC_FIELDS)}"
            )
        values = dict(zip(layout, (float(x) for x in data[1:])))
        length_ref = values.pop("length_ref_L0")
        heat = [values.pop(k) for k in ("heat_model", "heat_p1", "heat_p2", "heat_p3") if k in values]
        try:
            heat_model = from_numeric(heat[0], heat[1:]) if heat else Hill1938()
        except ParameterError as exc:
            raise ModelError(f"numeric {numeric_name!r}: {exc}") from None
        params = HillParams(**values)
        force_id = _actuator_id(model, name)
        heat_id = _actuator_id(model, name + HEAT_SUFFIX)
        if force_id < 0 or heat_id < 0:
            raise ModelError(
                f"numeric {numeric_name!r} describes a Hill muscle, but actuator "
                f"{name if force_id < 0 else name + HEAT_SUFFIX!r} is missing"
            )
        for act_id in (force_id, heat_id):
            if model.actuator_dyntype[act_id] != mujoco.mjtDyn.mjDYN_INTEGRATOR:
                raise ModelError(f"Hill actuator {model.actuator(act_id).name!r} must have dyntype integrator")
        # The SE is what MuJoCo applies: take its stiffness and reference length from the
        # actuator, and require the numeric's copies to agree to MJCF's 6 significant digits.
        gain = -float(model.actuator_gainprm[force_id, 0])  # = alpha
        bias = model.actuator_biasprm[force_id, :3]
        length_ref_act = float(bias[0]) / gain if gain > 0 else math.nan
        if not (
            gain > 0
            and bias[1] == -gain
            and bias[2] == 0.0
            and math.isclose(gain, params.alpha_mN_mm2_per_L0, rel_tol=_MJCF_RTOL)
            and math.isclose(length_ref_act, length_ref, rel_tol=_MJCF_RTOL)
        ):
            raise ModelError(
                f"actuator {name!r}: gainprm[0] = {-gain!r} and biasprm[:3] = {bias.tolist()} do not "
                f"match its Hill parameters (alpha = {params.alpha_mN_mm2_per_L0!r}, L_ref = "
                f"{length_ref!r}: expected gainprm[0] = -alpha, biasprm = [alpha L_ref, -alpha, 0]); "
                f"build the muscle with hill_mj.add_muscle instead of editing the actuator"
            )
        if gain != params.alpha_mN_mm2_per_L0:
            params = dataclasses.replace(params, alpha_mN_mm2_per_L0=gain)
        length_ref = length_ref_act
        found.append(
            Muscle(
                name=name,
                params=params,
                heat_model=heat_model,
                length_ref_L0=length_ref,
                force_actuator=force_id,
                heat_actuator=heat_id,
                ce_adr=int(model.actuator_actadr[force_id]),
                heat_adr=int(model.actuator_actadr[heat_id]),
            )
        )
    return tuple(found)


def muscle(model: mujoco.MjModel, name: str) -> Muscle:
    """The Hill muscle called ``name`` in ``model``."""
    for m in muscles(model):
        if m.name == name:
            return m
    names = [m.name for m in muscles(model)]
    raise ModelError(
        f"no Hill muscle {name!r} in the model; its Hill muscles are: "
        f"{', '.join(repr(n) for n in names) or '(none)'}"
    )
