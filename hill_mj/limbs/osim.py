"""Muscles read from an OpenSim model (.osim) onto the same body's MuJoCo model, as Hill muscles.

:func:`read_osim` parses the ``.osim`` XML with :mod:`xml.etree` (no ``opensim`` needed): every
``<Millard2012EquilibriumMuscle>``, ``<Thelen2003Muscle>`` and ``<DeGrooteFregly2016Muscle>``
wherever it sits in the model (its ``<ForceSet>``, ``Model/ForceSet/objects``, or a ``components`` list;
not the default objects of ``<defaults>``), and of each these properties (its child elements; OpenSim
writes only those that differ from the class default, so an absent or empty one takes the file's
default object of the class if it has one, else OpenSim 4.6's class default, :data:`OSIM_DEFAULTS`,
checked against ``opensim`` in the tests):

=================================  ==================================================================
hill_mj                            OpenSim property (all three classes unless named)
=================================  ==================================================================
max force F0, N                    ``max_isometric_force``
optimal fibre length, m            ``optimal_fiber_length``
tendon slack length, m             ``tendon_slack_length``
pennation angle at optimal, rad    ``pennation_angle_at_optimal`` (constant thickness, :mod:`hill_mj.physics.pennation`)
vmax, L_opt/s                      ``max_contraction_velocity``
angle bound acos(0.1), rad          Thelen, Millard ``maximum_pennation_angle`` (reported if it differs)
activation, deactivation tau, s    ``activation_time_constant``, ``deactivation_time_constant``
no activation dynamics (A = u)     ``ignore_activation_dynamics`` true
De Groote's activation law, its b  DeGroote ``activation_dynamics_smoothing`` (Activation.degroote2016)
tendon strain at F0                DeGroote ``tendon_strain_at_one_norm_force``; Thelen
                                   ``FmaxTendonStrain``; Millard ``TendonForceLengthCurve`` /
                                   ``strain_at_one_norm_force``
passive fibre strain at F0         DeGroote ``passive_fiber_strain_at_one_norm_force``; Thelen
                                   ``FmaxMuscleStrain``; Millard ``FiberForceLengthCurve`` /
                                   ``strain_at_one_norm_force``
active force width scale           DeGroote ``active_force_width_scale``
fibre damping                      DeGroote ``fiber_damping``
Thelen's curve shapes              Thelen ``KshapeActive``, ``KshapePassive``, ``Af``, ``Flen``,
                                   ``fv_linear_extrap_threshold``, ``minimum_activation``
Millard's curves                   Millard ``fiber_damping``, ``minimum_activation``,
                                   ``ForceVelocityCurve`` / ``max_eccentric_velocity_force_multiplier``,
                                   ``ActiveForceLengthCurve`` / ``transition_norm_fiber_length``
=================================  ==================================================================

:func:`from_osim` puts each on the MuJoCo tendon of the same name (else ``name + "_tendon"``) as a
Hill muscle (:func:`hill_mj.attach_muscle`), replacing the one actuator on that tendon if there is
one (a MuJoCo muscle converted by MyoConverter, say; it takes the OpenSim name). A
DeGrooteFregly2016Muscle gets the ``degroote2016`` family, a Thelen2003Muscle the ``thelen2003``
family with its own curve parameters (:class:`hill_mj.physics.curves.ThelenCurves`, Af as a/P0), a
Millard2012EquilibriumMuscle the ``millard2012`` family (:class:`hill_mj.physics.curves.MillardCurves`: its damped
or undamped model, OpenSim's Bézier curves with the parameters above; every other curve property at OpenSim's
default, :data:`MILLARD_FIXED`, reported where a file sets it otherwise). Each gets its own tendon curve
(``linear_tendon``: the line through the muscle's (strain at F0, F0)); a muscle with ``ignore_tendon_compliance``
the rigid tendon (``tendon_curve="rigid"``) unless ``linear_tendon``. What hill_mj does not
model is reported per muscle, never dropped silently (pennation is carried over for all three classes,
its angle bounded at acos(0.1), Thelen's and Millard's ``maximum_pennation_angle`` default): the linear
tendon if asked for, Millard's curve properties beyond those
above, and that Thelen's and Millard's minimum activation acts in the curves only. MuJoCo actuators with no OpenSim muscle are left as they are (:attr:`OsimImport.untouched`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import re

import mujoco
import numpy as np

from hill_mj.engine.model import ModelError
from hill_mj.limbs.osim_xml import OsimXmlError, parse_osim_xml
from hill_mj.physics.params import ParameterError
from hill_mj.physics.pennation import MAX_PENNATION_ANGLE_RAD

__all__ = ["OSIM_CLASSES", "OSIM_DEFAULTS", "OSIM_OPTIONAL", "OsimMuscle", "MappedMuscle", "OsimImport", "read_osim", "from_osim",
           "TENDON_SUFFIX"]

#: The OpenSim muscle classes read.
OSIM_CLASSES = ("DeGrooteFregly2016Muscle", "Thelen2003Muscle", "Millard2012EquilibriumMuscle")

#: The suffix tried after the exact name when looking for a muscle's MuJoCo tendon.
TENDON_SUFFIX = "_tendon"

_COMMON = {"max_isometric_force": 1000.0, "optimal_fiber_length": 0.1, "tendon_slack_length": 0.2,
           "pennation_angle_at_optimal": 0.0, "max_contraction_velocity": 10.0,
           "ignore_tendon_compliance": False, "ignore_activation_dynamics": False, "appliesForce": True}

#: OpenSim 4.6's class defaults of the properties read (what an absent property means).
OSIM_DEFAULTS = {
    "DeGrooteFregly2016Muscle": {**_COMMON, "activation_time_constant": 0.015, "deactivation_time_constant": 0.06,
                                 "tendon_strain_at_one_norm_force": 0.049,
                                 "passive_fiber_strain_at_one_norm_force": 0.6, "active_force_width_scale": 1.0,
                                 "fiber_damping": 0.0, "activation_dynamics_smoothing": 0.1},
    "Thelen2003Muscle": {**_COMMON, "activation_time_constant": 0.015, "deactivation_time_constant": 0.05,
                         "FmaxTendonStrain": 0.04, "FmaxMuscleStrain": 0.6, "KshapeActive": 0.45,
                         "KshapePassive": 5.0, "Af": 0.25, "Flen": 1.4, "fv_linear_extrap_threshold": 0.95,
                         "minimum_activation": 0.01, "maximum_pennation_angle": MAX_PENNATION_ANGLE_RAD},
    "Millard2012EquilibriumMuscle": {**_COMMON, "activation_time_constant": 0.01, "deactivation_time_constant": 0.04,
                                     "TendonForceLengthCurve/strain_at_one_norm_force": 0.049,
                                     "FiberForceLengthCurve/strain_at_one_norm_force": 0.7,
                                     "fiber_damping": 0.1, "minimum_activation": 0.01,
                                     "maximum_pennation_angle": MAX_PENNATION_ANGLE_RAD,
                                     "ForceVelocityCurve/max_eccentric_velocity_force_multiplier": 1.4,
                                     "ActiveForceLengthCurve/transition_norm_fiber_length": 0.73,
                                     **{f"{curve}/{prop}": value for curve, props in (
                                         ("ActiveForceLengthCurve", (("min_norm_active_fiber_length", 0.4441),
                                                                     ("max_norm_active_fiber_length", 1.8123),
                                                                     ("shallow_ascending_slope", 0.8616))),
                                         ("ForceVelocityCurve", (("concentric_slope_near_vmax", 0.25),
                                                                 ("isometric_slope", 5.0),
                                                                 ("eccentric_slope_near_vmax", 0.15),
                                                                 ("concentric_curviness", 0.6),
                                                                 ("eccentric_curviness", 0.9))),
                                         ("FiberForceLengthCurve", (("strain_at_zero_force", 0.0),)))
                                        for prop, value in props}},
}
#: Optional properties OpenSim leaves empty by default and then fits itself (the curve's stiffnesses and
#: curviness): read where a file gives them (their value None otherwise), by class.
OSIM_OPTIONAL = {"Millard2012EquilibriumMuscle": (
    "FiberForceLengthCurve/stiffness_at_low_force", "FiberForceLengthCurve/stiffness_at_one_norm_force",
    "FiberForceLengthCurve/curviness", "TendonForceLengthCurve/stiffness_at_one_norm_force",
    "TendonForceLengthCurve/norm_force_at_toe_end", "TendonForceLengthCurve/curviness")}
#: The Millard curve properties hill_mj keeps at OpenSim's defaults (hill_mj.physics.curves.MILLARD_*): one that a
#: file sets to another value is reported, not carried over, and so is any optional one (OSIM_OPTIONAL) a file
#: gives. Not read: the active curve's minimum_value and the force-velocity curve's slopes at vmax, which
#: OpenSim 4.6 itself sets by the model (damped: 0 and 0; undamped: at least 0.1, and the inverse curve's 0.5 x the
#: near slopes), as hill_mj's millard2012 family does.
MILLARD_FIXED = tuple(p for p in OSIM_DEFAULTS["Millard2012EquilibriumMuscle"] if "/" in p and p not in (
    "TendonForceLengthCurve/strain_at_one_norm_force", "FiberForceLengthCurve/strain_at_one_norm_force",
    "ForceVelocityCurve/max_eccentric_velocity_force_multiplier", "ActiveForceLengthCurve/transition_norm_fiber_length",
)) + OSIM_OPTIONAL["Millard2012EquilibriumMuscle"]

#: Properties that OpenSim 3.x files (e.g. opensim-models' gait2392_millard2012muscle.osim) give inside a Millard
#: muscle's ``<MuscleFirstOrderActivationDynamicModel>``, and OpenSim 4 on the muscle itself.
_ACTIVATION_MODEL_PROPERTIES = ("minimum_activation", "activation_time_constant", "deactivation_time_constant")

#: Each class's names of the two strains (tendon at F0, passive fibre at F0).
_STRAINS = {
    "DeGrooteFregly2016Muscle": ("tendon_strain_at_one_norm_force", "passive_fiber_strain_at_one_norm_force"),
    "Thelen2003Muscle": ("FmaxTendonStrain", "FmaxMuscleStrain"),
    "Millard2012EquilibriumMuscle": ("TendonForceLengthCurve/strain_at_one_norm_force",
                                     "FiberForceLengthCurve/strain_at_one_norm_force"),
}


@dataclasses.dataclass(frozen=True)
class OsimMuscle:
    """One OpenSim muscle as read from the .osim file (absent properties at OpenSim's class defaults).

    ``properties`` holds every property of :data:`OSIM_DEFAULTS` for its class, by OpenSim's name;
    ``given`` the names the file set explicitly."""

    name: str
    osim_class: str
    properties: dict
    given: frozenset

    @property
    def max_force_N(self) -> float:
        return self.properties["max_isometric_force"]

    @property
    def optimal_length_m(self) -> float:
        return self.properties["optimal_fiber_length"]

    @property
    def tendon_slack_length_m(self) -> float:
        return self.properties["tendon_slack_length"]

    @property
    def pennation_rad(self) -> float:
        return self.properties["pennation_angle_at_optimal"]

    @property
    def vmax_Lopt_s(self) -> float:
        return self.properties["max_contraction_velocity"]

    @property
    def tendon_strain(self) -> float:
        """The tendon strain at F0 of the muscle's tendon curve."""
        return self.properties[_STRAINS[self.osim_class][0]]

    @property
    def passive_strain(self) -> float:
        """The fibre strain at which the passive force reaches F0."""
        return self.properties[_STRAINS[self.osim_class][1]]


@dataclasses.dataclass(frozen=True)
class MappedMuscle:
    """One OpenSim muscle put on the MuJoCo model: where, what it replaced, and what did not carry over."""

    name: str
    osim_class: str
    tendon: str
    replaced: str | None  # the MuJoCo actuator it replaced (its old name), or None if added
    attached: object  # hill_mj.AttachedMuscle
    notes: tuple[str, ...]
    osim: OsimMuscle | None = None  # what was read
    curves: str = "degroote2016"  # the hill_mj curve family it got (hill_mj.physics.curves)


@dataclasses.dataclass
class OsimImport:
    """What :func:`from_osim` did: ``mapped`` (in file order), ``skipped`` (OpenSim name -> why, only
    with ``skip_unmatched``) and ``untouched`` (the MuJoCo actuators no OpenSim muscle replaced)."""

    mapped: list
    skipped: dict
    untouched: list


def _fail(path, what: str) -> ModelError:
    return ModelError(f"{os.fspath(path)!r}: {what}")


def _number(path, muscle: str, prop: str, text) -> float:
    try:
        value = float((text or "").strip())
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise _fail(path, f"muscle {muscle!r}: property {prop} = {text!r} is not a finite number")
    return value


def _flag(path, muscle: str, prop: str, text) -> bool:
    word = (text or "").strip().lower()
    if word not in ("true", "false"):
        raise _fail(path, f"muscle {muscle!r}: property {prop} = {text!r} is not true or false")
    return word == "true"


#: The element names of OpenSim's muscle classes (and their deprecated ones): ...Muscle, ...Muscle_Deprecated.
_MUSCLE_TAG = re.compile(r"\w*Muscle(_Deprecated)?")


def _muscle_elements(node):
    """Every muscle element under ``node``, in file order, wherever it sits (``ForceSet/objects``, the
    model's ``components``, a component's own), except the default objects (``<defaults>``)."""
    for child in node:
        if child.tag == "defaults":
            continue
        if child.tag in OSIM_CLASSES or _MUSCLE_TAG.fullmatch(child.tag):
            yield child
        else:
            yield from _muscle_elements(child)


def _property(element, prop: str):
    """The element of property ``prop`` of the muscle ``element``, or None where it is absent or empty
    (OpenSim ignores an empty property, with a warning: it keeps the default). A curve object's property
    is "Curve/leaf" (<Curve name=...><leaf>; older files nest <Curve><Curve>)."""
    if "/" in prop:
        curve, leaf = prop.split("/")
        nodes = (n for c in element.findall(curve) for n in c.iter(leaf))
    else:
        nodes = iter(element.findall(prop))
    return next((n for n in nodes if (n.text or "").strip()), None)


def read_osim(path) -> tuple[list[OsimMuscle], dict[str, str]]:
    """The muscles of the OpenSim model file ``path``: (the muscles of :data:`OSIM_CLASSES`, in file
    order; its other muscles, name -> their class). A muscle is read wherever it sits in the model (its
    ForceSet, its ``components``); a property absent or empty takes the value of the file's default object
    of the class (``<defaults>``, as OpenSim does), else OpenSim's class default. Raises
    :class:`~hill_mj.engine.model.ModelError` naming the file for a file that cannot be read or parsed, a
    document with no Model, a property that is not a number, or a muscle name given twice."""
    try:
        with open(path, "rb") as f:
            root = parse_osim_xml(f.read())  # as OpenSim reads it: OpenSim 3's A::B names, lax comments
    except OSError as exc:
        raise _fail(path, f"cannot read the OpenSim model: {exc.strerror or exc}") from None
    except OsimXmlError as exc:
        raise _fail(path, f"is not well-formed XML: {exc}") from None
    model = root if root.tag == "Model" else root.find("Model")
    if model is None:
        raise _fail(path, f"has no <Model> (root element <{root.tag}>): not an OpenSim model")
    defaults = {d.tag: d for d in model.findall("defaults/*")}  # OpenSim's default objects of this file
    found, others = [], {}
    for element in _muscle_elements(model):
        name = element.get("name", "")
        if element.tag not in OSIM_CLASSES:
            others[name] = element.tag
            continue
        if not name:
            raise _fail(path, f"a <{element.tag}> has no name")
        if any(m.name == name for m in found):
            raise _fail(path, f"muscle name {name!r} appears twice")
        props = {**OSIM_DEFAULTS[element.tag], **dict.fromkeys(OSIM_OPTIONAL.get(element.tag, ()))}
        given = set()
        for prop, default in dict(props).items():
            node = _property(element, prop)
            if node is None and prop in _ACTIVATION_MODEL_PROPERTIES:  # OpenSim 3.x files nest them
                node = _property(element, f"MuscleFirstOrderActivationDynamicModel/{prop}")
            if node is None and element.tag in defaults:  # the file's default object of the class
                node = _property(defaults[element.tag], prop)
            if node is None and prop == "appliesForce":  # before OpenSim 4: isDisabled, its negation
                off = _property(element, "isDisabled")
                if off is not None and _flag(path, name, "isDisabled", off.text):
                    props[prop] = False
                    given.add(prop)
            if node is None:
                continue
            given.add(prop)
            parse = _flag if isinstance(default, bool) else _number
            props[prop] = parse(path, name, prop, node.text)
        found.append(OsimMuscle(name, element.tag, props, frozenset(given)))
    return found, others


def _notes(m: OsimMuscle, tendon_curve: str = "linear") -> list[str]:
    """What of ``m`` hill_mj does not model, one phrase each (``tendon_curve``: the one it was given)."""
    p, notes = m.properties, []
    if m.osim_class == "Millard2012EquilibriumMuscle":
        defaults = OSIM_DEFAULTS[m.osim_class]
        for prop in MILLARD_FIXED:
            if p[prop] != defaults.get(prop):
                kept = "OpenSim's fitted value" if prop not in defaults else f"OpenSim's default {defaults[prop]:.6g}"
                notes.append(f"{prop} = {p[prop]:.6g} not carried over (hill_mj's millard2012 curves keep {kept})")
    if m.pennation_rad != 0.0 and m.osim_class == "DeGrooteFregly2016Muscle":
        notes.append(f"pennation {m.pennation_rad:.6g} rad: its angle is bounded at acos(0.1) "
                     f"(hill_mj.physics.pennation), OpenSim's DeGroote muscle has no bound")
    elif m.pennation_rad != 0.0 and p.get("maximum_pennation_angle", MAX_PENNATION_ANGLE_RAD) != MAX_PENNATION_ANGLE_RAD:
        notes.append(f"maximum_pennation_angle {p['maximum_pennation_angle']:.6g} rad not carried over: hill_mj "
                     f"bounds the angle at acos(0.1) = {MAX_PENNATION_ANGLE_RAD:.6g} rad")
    if tendon_curve == "linear":
        rigid = " (and rigid: ignore_tendon_compliance)" if p["ignore_tendon_compliance"] else ""
        notes.append(f"tendon linear through strain {m.tendon_strain:.6g} at F0 (OpenSim's tendon curve is nonlinear"
                     f"{rigid})")
    if tendon_curve == "rigid" and m.osim_class == "Thelen2003Muscle":
        notes.append("ignore_tendon_compliance: hill_mj's rigid tendon, which OpenSim 4.6's Thelen2003Muscle does not "
                     "implement (its initSystem refuses the flag): no OpenSim run to compare with")
    if not p.get("appliesForce", True):
        notes.append("appliesForce false (isDisabled) in the .osim: OpenSim's muscle pulls nothing, hill_mj's does")
    if (m.osim_class == "Thelen2003Muscle" or (m.osim_class == "Millard2012EquilibriumMuscle"
                                               and p["minimum_activation"] > 0.0)) and not p["ignore_activation_dynamics"]:
        notes.append(f"minimum_activation {p['minimum_activation']:.6g} acts in the curves (as OpenSim's); hill_mj's "
                     f"activation state itself decays towards the excitation, also below it")
    elif p.get("minimum_activation", 0.0) > 0.0 and not p["ignore_activation_dynamics"]:
        notes.append(f"minimum_activation {p['minimum_activation']:.6g} not modelled (hill_mj's activation goes to 0)")
    return notes


def _targets(model, name: str):
    """(tendon, its actuators) for the OpenSim muscle ``name`` in the compiled ``model``, or (None, why)."""
    for tendon in (name, name + TENDON_SUFFIX):
        tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, tendon)
        if tid >= 0:
            on = [model.actuator(i).name for i in range(model.nu)
                  if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_TENDON and model.actuator_trnid[i, 0] == tid]
            return tendon, on
    return None, f"no MuJoCo tendon named {name!r} or {name + TENDON_SUFFIX!r}"


def from_osim(osim_path, spec, *, skip_unmatched: bool = False, initial_activation: float | None = None,
              fiber: str = "edl", linear_tendon: bool = False) -> OsimImport:
    """Put every muscle of the OpenSim model ``osim_path`` on the MuJoCo ``spec`` (in place) as a Hill muscle.

    Each OpenSim muscle (:func:`read_osim`) goes on the tendon of its name, else of ``name +
    "_tendon"``, as a Hill muscle (:func:`hill_mj.attach_muscle`) named as in OpenSim, with its F0,
    optimal fibre length, tendon slack length, vmax, time constants and curve parameters: a Thelen2003Muscle
    a ``thelen2003`` one, a Millard2012EquilibriumMuscle a ``millard2012`` one, a DeGrooteFregly2016Muscle a
    ``degroote2016`` one (see the module docstring). One actuator on that tendon is replaced (renamed to the OpenSim
    name; keyframes keep its ctrl, their act is rebuilt in equilibrium as :func:`hill_mj.convert_muscles`
    does); with none, the muscle is added (keyframe ctrl 0).

    Args:
        skip_unmatched: skip (and list in ``skipped``, with why) every muscle that cannot be put on the
            model: another OpenSim muscle class, no tendon of its name, several actuators on it, an
            actuator of its name elsewhere, a gear other than 1, parameters attach_muscle refuses. Without it such muscles
            raise one :class:`~hill_mj.engine.model.ModelError` naming them (up to three) and why, before
            ``spec`` changes, except for a refusal of attach_muscle, which can come after earlier
            muscles were put on (it names its muscle).
        initial_activation: as :func:`hill_mj.attach_muscle`'s (None: each muscle starts at rest).
        fiber: the fibre preset of the heat rate and a/P0 (:func:`hill_mj.attach_muscle`; the curves
            and vmax are the file's; a Thelen muscle's a/P0 is its Af).
        linear_tendon: False (default): a DeGrooteFregly2016Muscle gets De Groote's tendon curve
            (``tendon_curve="degroote2016"``, OpenSim's own), a Thelen2003Muscle Thelen's
            (``"thelen2003"``), a Millard2012EquilibriumMuscle Millard's (``"millard2012"``); True: the linear
            tendon through the same strain at F0 (hill_mj.add_muscle's ``tendon_curve``). A muscle with
            ``ignore_tendon_compliance`` true gets the rigid tendon (``tendon_curve="rigid"``) unless
            ``linear_tendon``.

    A muscle slack at the initial pose (its tendon no longer than the slack length, or too little longer to
    reach F0) is put on too: :func:`hill_mj.attach_muscle` then normalises it by its nominal length and
    starts it in the slack state, tendon force 0 and the fibre at its shortest
    (:mod:`hill_mj.engine.equilibrium`), so that it is right wherever the MTU later lengthens.
    """
    from hill_mj.limbs.attach import attach_muscle
    from hill_mj.limbs.convert import _rebuild_keyframes
    from hill_mj.physics.curves import DeGrooteCurves, MillardCurves, ThelenCurves
    from hill_mj.engine.model import EXCITATION
    from hill_mj.physics.params import Activation

    read, others = read_osim(osim_path)
    try:
        original = spec.compile()
    except ValueError as exc:
        raise ModelError(f"from_osim: the MuJoCo model does not compile: {exc}") from None
    data = mujoco.MjData(original)
    mujoco.mj_forward(original, data)
    lengths = {original.tendon(i).name: float(data.ten_length[i]) for i in range(original.ntendon)}
    actuators = [original.actuator(i).name for i in range(original.nu)]
    skipped = {n: f"OpenSim class {c} is not one of {', '.join(OSIM_CLASSES)}" for n, c in others.items()}
    plan = []
    for m in read:
        tendon, on = _targets(original, m.name)
        why = None
        if tendon is None:
            why = on
        elif len(on) > 1:
            why = f"tendon {tendon!r} has {len(on)} actuators ({', '.join(map(repr, on))}); from_osim replaces one"
        elif m.name in actuators and on != [m.name]:
            why = f"the MuJoCo model has an actuator {m.name!r} that is not on tendon {tendon!r}"
        elif on and original.actuator_gear[actuators.index(on[0]), 0] != 1.0:
            why = (f"actuator {on[0]!r} on tendon {tendon!r} has gear "
                   f"{original.actuator_gear[actuators.index(on[0]), 0]:g}; hill_mj needs gear 1")
        if why is None:
            plan.append((m, tendon, on[0] if on else None))
        else:
            skipped[m.name] = why
    if skipped and not skip_unmatched:
        listed = "; ".join(f"{name!r}: {why}" for name, why in list(skipped.items())[:3])
        more = f" and {len(skipped) - 3} more" if len(skipped) > 3 else ""
        raise ModelError(f"from_osim: {len(skipped)} OpenSim muscle(s) cannot be put on the MuJoCo model "
                         f"(nothing changed): {listed}{more}; skip_unmatched=True / --skip-unmatched skips them")
    old_act = {original.actuator(i).name: (int(original.actuator_actadr[i]), int(original.actuator_actnum[i]))
               for i in range(original.nu)}
    old_keys = [(key, np.array(key.act, dtype=float)) for key in spec.keys]
    mapped = []
    for m, tendon, old in plan:
        p = m.properties
        try:
            if m.osim_class == "Thelen2003Muscle":
                family = {"curves": "thelen2003", "thelen_curves": ThelenCurves(
                    max_contraction_velocity=m.vmax_Lopt_s, FmaxMuscleStrain=p["FmaxMuscleStrain"],
                    KshapeActive=p["KshapeActive"], KshapePassive=p["KshapePassive"], Af=p["Af"], Flen=p["Flen"],
                    fv_linear_extrap_threshold=p["fv_linear_extrap_threshold"],
                    minimum_activation=p["minimum_activation"], FmaxTendonStrain=p["FmaxTendonStrain"])}
                if not linear_tendon:
                    family["tendon_curve"] = "thelen2003"
            elif m.osim_class == "Millard2012EquilibriumMuscle":
                family = {"curves": "millard2012", "millard_curves": MillardCurves(
                    max_contraction_velocity=m.vmax_Lopt_s, fiber_damping=p["fiber_damping"],
                    minimum_activation=p["minimum_activation"], passive_fiber_strain_at_one_norm_force=m.passive_strain,
                    tendon_strain_at_one_norm_force=m.tendon_strain,
                    max_eccentric_velocity_force_multiplier=p["ForceVelocityCurve/max_eccentric_velocity_force_multiplier"],
                    transition_norm_fiber_length=p["ActiveForceLengthCurve/transition_norm_fiber_length"])}
                if not linear_tendon:
                    family["tendon_curve"] = "millard2012"
            else:
                family = {"curves": "degroote2016", "degroote_curves": DeGrooteCurves(
                    max_contraction_velocity=m.vmax_Lopt_s, tendon_strain_at_one_norm_force=m.tendon_strain,
                    passive_fiber_strain_at_one_norm_force=m.passive_strain,
                    active_force_width_scale=p["active_force_width_scale"],
                    fiber_damping=p["fiber_damping"])}
                if not linear_tendon:
                    family["tendon_curve"] = "degroote2016"
            if p["ignore_tendon_compliance"] and not linear_tendon:  # OpenSim's rigid tendon
                family["tendon_curve"] = "rigid"
            activation = (EXCITATION if p["ignore_activation_dynamics"] else
                          Activation(p["activation_time_constant"], p["deactivation_time_constant"]))
            if m.osim_class == "DeGrooteFregly2016Muscle" and not p["ignore_activation_dynamics"]:  # its own law
                activation = Activation.degroote2016(p["activation_time_constant"], p["deactivation_time_constant"],
                                                     p["activation_dynamics_smoothing"])
            if old is not None and old != m.name:
                spec.actuator(old).name = m.name
            attached = attach_muscle(
                spec, name=m.name, tendon=tendon, max_force_N=m.max_force_N, optimal_length_m=m.optimal_length_m,
                tendon_slack_length_m=m.tendon_slack_length_m, **family, activation=activation, fiber=fiber,
                tendon_length_m=lengths[tendon], replace=old is not None, initial_activation=initial_activation,
                pennation_angle_rad=m.pennation_rad)
        except (ParameterError, ModelError) as exc:
            if old is not None and old != m.name:
                spec.actuator(m.name).name = old
            if not skip_unmatched:
                raise ModelError(f"from_osim: OpenSim muscle {m.name!r} cannot be put on tendon {tendon!r}: {exc} "
                                 f"(skip_unmatched=True / --skip-unmatched skips it)") from None
            skipped[m.name] = str(exc)
            continue
        mapped.append(MappedMuscle(m.name, m.osim_class, tendon, old, attached,
                                   tuple(_notes(m, family.get("tendon_curve", "linear"))), m, family["curves"]))
    done = {mm.replaced for mm in mapped}
    untouched = [a for a in actuators if a not in done]
    if old_keys:
        for key, _ in old_keys:
            key.act = []
            if len(key.ctrl):  # added muscles come last: their excitation 0
                key.ctrl = np.concatenate([key.ctrl, np.zeros(len(spec.actuators) - len(key.ctrl))])
        for mm in mapped:  # _rebuild_keyframes finds the old act by the actuator's name
            if mm.replaced is not None and mm.replaced in old_act and mm.replaced != mm.name:
                old_act[mm.name] = old_act.pop(mm.replaced)
        _rebuild_keyframes(spec.compile(), old_keys, old_act)
    return OsimImport(mapped, skipped, untouched)
