"""Replace a model's MuJoCo muscles with Hill muscles, save the result, and load it back ready to step.

MuJoCo's muscle (``<muscle>``, or ``<general>`` with muscle gain) has a rigid tendon. Its
parameters are read as MuJoCo defines them (MuJoCo documentation, "Muscles"): with
``lengthrange`` [Lmin, Lmax] and the operating ``range`` [r0, r1] of normalised fibre lengths,

    optimal fibre length   L_opt = (Lmax - Lmin) / (r1 - r0)
    tendon (slack) length  L_slack = Lmin - r0 L_opt     (the rigid tendon of the original)
    maximal force          F0 = ``force``, or ``scale`` / acc0 when force < 0

and the activation time constants are the muscle's own ``timeconst``. Each becomes a Hill MTU on
the same tendon (:func:`hill_mj.limbs.attach.attach_muscle`), in place: the actuator keeps its name,
its position among the actuators (so ctrl indices and keyframe ctrl stay valid) and its ctrl
stays the muscle's excitation. The fibre preset gives the shape (a/P0, b, heat per mass).

The Hill parameters are stored in the MJCF itself (a ``<custom><numeric name="hill_mj/NAME">``
record per muscle and the constants in the actuator's parameter slots, see :mod:`hill_mj.engine.model`),
so :func:`load` needs nothing but the file.

Curves (``curves=``): ``"mujoco"`` (default) keeps MuJoCo's own active force–length,
force–velocity and passive curves (its ``gainprm`` lmin, lmax, vmax, fpmax, fvmax, read by
:func:`mujoco_muscles`), so the converted muscle is the native one plus a compliant tendon and
heat; ``"hill"`` uses Hill's hyperbola (optional Gaussian force–length, lengthening branch) and
keeps MuJoCo's passive element (fpmax, lmax). Either way the passive force is kept. With MuJoCo's
curves, ``tendon_strain=0`` gives a rigid tendon instead of a compliant one: each muscle is then the
native one plus heat, step for step under Euler, with no fibre–tendon loop;
Hill's hyperbola has no rigid-tendon form here, so ``curves="hill"`` with strain 0 is refused.

Every muscle that cannot be converted as asked is converted with a stated fallback or, with
``skip_unconvertible``, left as a MuJoCo muscle; one RuntimeWarning line per muscle says which and
why (:class:`Conversion` records them):

* no tendon left by MuJoCo's lengthrange and range (slack <= :data:`MIN_TENDON_SLACK_FRACTION` x
  the tendon's length, or >= it): with MuJoCo's curves and no ``tendon_fraction``, a rigid tendon, as the
  native muscle has none (slack :data:`RIGID_SLACK_FRACTION` x the tendon's length: the fibre spans the MTU);
  otherwise a compliant tendon of slack ``tendon_fraction`` x the tendon's shortest length (the shorter of its
  length at the initial pose and MuJoCo's lengthrange[0], so that it is never slack where the native muscle
  pulls); with MuJoCo's curves the optimal length is kept and the curves read the fibre length plus a
  ``length_offset``, so they see the native normalised lengths (with Hill's curves, an optimal length that
  puts the fibres at the native normalised length at the initial pose);
* no positive optimal fibre length at all: optimal fibres at the initial pose on that tendon;
* an unnamed muscle: named ``muscle<k>`` (k its actuator index), so that its parameters have a name;
* a tendon that would stretch at F0 by more than :data:`MAX_TENDON_STRETCH_FRACTION` of the
  fibre length at the initial pose (attach_muscle refuses a stretch of the whole fibre length):
  a stiffer tendon, stretching by exactly that fraction at F0;
* a passive force with parameters of its own (biasprm differing from gainprm): MuJoCo's passive
  curve on the active curve's lengths, scaled to the native passive force at the initial pose;
  fvmax below 1: fvmax 1; an activation smoothing (tausmooth) with Hill's curves: not modelled,
  said so (MuJoCo's curves keep it);
* on a joint or a site, gear not 1, or anything else attach_muscle refuses: an error naming the
  muscle, or skipped with ``skip_unconvertible``.

:func:`trial_run` is the conversion's own check (``hill-mj convert`` writes nothing that fails it,
unless ``--allow-unstable``): a short run under hill_mj's per-step health check.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import re
import warnings
from pathlib import Path
from typing import Iterable, Iterator

import mujoco
import numpy as np

from hill_mj.engine import actuator, plugin
from hill_mj._io import atomic_open
from hill_mj.physics.curves import MuJoCoCurves, mujoco_passive
from hill_mj.defaults import CURVES, DEFAULT_CURVES  # the curve families and the default
from hill_mj.limbs.attach import DEFAULT_TENDON_STRAIN, attach_muscle, tendon_lengths_at_reset
from hill_mj.engine.equilibrium import equilibrate
from hill_mj.engine.model import EXCITATION, NUMERIC_PREFIX, ModelError, check_time_step, muscles
from hill_mj.physics.params import Activation, ParameterError

__all__ = ["mujoco_muscles", "convert_muscles", "save", "load", "MuscleData", "Conversion", "CURVES",
           "DEFAULT_CURVES", "MAX_TENDON_STRETCH_FRACTION"]


class MuscleData(dict):
    """The parameters of one MuJoCo muscle as :func:`mujoco_muscles` reads them (a dict)."""


def mujoco_muscles(model: mujoco.MjModel) -> dict[str, MuscleData]:
    """Every MuJoCo muscle actuator of a compiled model: name → its parameters (SI units).

    Each record: ``id``, ``tendon`` (None on a joint or site), ``max_force_N``, ``optimal_length_m``,
    ``tendon_slack_length_m``, ``tau_act_s``, ``tau_deact_s``, ``gear`` and MuJoCo's curve
    parameters ``range0, range1`` (gainprm[0:2]), ``lmin, lmax, vmax_Lopt_s, fpmax, fvmax``
    (gainprm[4:9]; vmax in optimal fibre lengths per second, fpmax and fvmax in F0)."""
    found = {}
    for i in range(model.nu):
        if model.actuator_gaintype[i] != mujoco.mjtGain.mjGAIN_MUSCLE:
            continue
        name = model.actuator(i).name
        g = model.actuator_gainprm[i]
        lmin, lmax = model.actuator_lengthrange[i]
        r0, r1 = g[0], g[1]
        L_opt = (lmax - lmin) / (r1 - r0) if r1 > r0 else float("nan")
        force = g[2] if g[2] > 0 else g[3] / model.actuator_acc0[i]
        tendon = model.tendon(model.actuator_trnid[i, 0]).name if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_TENDON else None
        found[name] = MuscleData(
            id=i, tendon=tendon, max_force_N=float(force), optimal_length_m=float(L_opt),
            tendon_slack_length_m=float(lmin - r0 * L_opt), tau_act_s=float(model.actuator_dynprm[i, 0]),
            tau_deact_s=float(model.actuator_dynprm[i, 1]), tausmooth=float(model.actuator_dynprm[i, 2]),
            gear=float(model.actuator_gear[i, 0]),
            dynamics=("muscle" if model.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE else
                      "none" if model.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_NONE else
                      mujoco.mjtDyn(model.actuator_dyntype[i]).name),  # MuJoCo's muscle activation, or the ctrl itself
            actearly=bool(model.actuator_actearly[i]),
            actrange=([float(x) for x in model.actuator_actrange[i]] if model.actuator_actlimited[i] else None),
            range0=float(r0), range1=float(r1), lmin=float(g[4]), lmax=float(g[5]), vmax_Lopt_s=float(g[6]),
            fpmax=float(g[7]) if model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_MUSCLE else 0.0, fvmax=float(g[8]),
            biasprm=[float(x) for x in model.actuator_biasprm[i, :9]], lengthrange=[float(lmin), float(lmax)],
            acc0=float(model.actuator_acc0[i]),
            passive_own=bool(model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_MUSCLE
                             and not np.array_equal(model.actuator_biasprm[i, :9], g[:9])),
        )
    return found


#: When a MuJoCo muscle's lengthrange and range leave no tendon (slack length <= 0: its optimal fibre
#: length, as MuJoCo defines it, is longer than the whole MTU, as with MuJoCo's default range and a
#: wide lengthrange; or slack >= the tendon's length), the converted muscle gets a tendon slack
#: length of this fraction of the tendon's shortest length (the shorter of its length at the initial
#: pose and MuJoCo's lengthrange[0]), and fibres spanning the rest.
DEFAULT_TENDON_FRACTION = 0.5

#: A tendon slack length below this fraction of the tendon's length at the initial pose counts as no
#: tendon (the fallback above). MuJoCo's lengthrange and range can leave a slack length of zero up to
#: rounding (Lmin = r0 L_opt: 1e-16 m for lengthrange [0.25, 0.35] m and the default range), whose
#: SE, 1e20 times stiffer than its fibre, cancels to no force at all. In that example a slack length
#: of 1e-12 m gives the native force within 2 % of F0 (at full excitation, 0.4 s), 1e-9 m within 0.01 %.
MIN_TENDON_SLACK_FRACTION = 1e-6

#: The most a converted muscle's tendon may stretch at F0, as a fraction of the fibre length at the
#: initial pose. A tendon of the requested strain that would stretch more gets stiffer, to exactly
#: this stretch, with a warning. Why 0.25: held isometric at F0, the fibres are then still at 0.75 of
#: their initial length, where MuJoCo's active force-length curve (lmin 0.5) still gives half its
#: peak, so the muscle keeps a working range; a tendon stretching by the whole fibre length (which
#: attach_muscle refuses) would leave the fibres no length at all. It is as compliant as that allows,
#: since a stiffer tendon only makes the fibre-tendon loop faster. Affects few muscles (MyoSuite's
#: models: 0-6 % of their muscles, those with tendons 10-30x longer than their fibres).
MAX_TENDON_STRETCH_FRACTION = 0.25

#: The strain at F0 a converted rigid tendon (``tendon_strain=0``) records in its parameters (its numeric and
#: biasprm[2], the e_T of hill_mj.engine.model.TENDON_CURVES, as from_osim records OpenSim's for its rigid tendons):
#: Thelen's 0.04, like the default compliant tendon; it sizes nothing, since a rigid tendon never stretches.
RIGID_NOMINAL_STRAIN = DEFAULT_TENDON_STRAIN

#: A muscle whose MuJoCo ranges leave no tendon, converted with a rigid tendon (the default with MuJoCo's curves),
#: gets a slack length of this fraction of its length at the initial pose: its fibre spans the MTU, as the native
#: muscle's does, down to an MTU this short (MuJoCo's force-length curve can pull at any length, its lengthrange
#: need not bound the motion: a free slider with lengthrange [0, 1] m pulls 39 N at 0.49 m, where a slack length of
#: half the shortest length, 0.5 m, left the rigid fibre no length and no force).
RIGID_SLACK_FRACTION = 1e-3


def _mujoco_curves(mu: MuscleData, length_offset: float = 0.0) -> MuJoCoCurves:
    """The native muscle's curve parameters as :class:`hill_mj.physics.curves.MuJoCoCurves`."""
    return MuJoCoCurves(range0=mu["range0"], range1=mu["range1"], lmin=mu["lmin"], lmax=mu["lmax"],
                        vmax_Lopt_s=mu["vmax_Lopt_s"], fpmax=mu["fpmax"], fvmax=max(mu["fvmax"], 1.0),
                        length_offset=length_offset)


class Conversion(list):
    """What :func:`convert_muscles` did: a list of the :class:`~hill_mj.limbs.attach.AttachedMuscle` it
    added (in actuator order), plus

    * ``skipped``: name → why it is still a MuJoCo muscle (only with ``skip_unconvertible``);
    * ``fallbacks``: name → the fallback it was converted with, and why;
    * ``time_step_problems``: :func:`hill_mj.check_time_step`'s messages for the converted model;
    * ``curves``: the curve family the muscles got;
    * ``tendon_curve``: their tendon, "linear" (compliant) or "rigid" (``tendon_strain=0``).
    """

    def __init__(self, attached=(), *, skipped=None, fallbacks=None, time_step_problems=(), curves=DEFAULT_CURVES,
                 tendon_curve="linear"):
        super().__init__(attached)
        self.skipped: dict[str, str] = dict(skipped or {})
        self.fallbacks: dict[str, str] = dict(fallbacks or {})
        self.time_step_problems: list[str] = list(time_step_problems)
        self.curves = curves
        self.tendon_curve = tendon_curve

    @property
    def diverging(self) -> list[str]:
        """The time-step problems that say the muscle's force will diverge (not only overshoot)."""
        return [p for p in self.time_step_problems if "diverge" in p]


def _name_unnamed_muscles(spec: mujoco.MjSpec) -> dict[str, tuple[int, object]]:
    """Give each unnamed MuJoCo muscle of ``spec`` a name, ``muscle<k>`` (k its actuator index; a suffix if that is
    taken), so that its Hill parameters can be found by name (the ``hill_mj/NAME`` numeric). Returns name -> (index, actuator)."""
    taken = {a.name for a in spec.actuators if a.name}
    named = {}
    for k, act in enumerate(spec.actuators):
        if act.name or act.gaintype != mujoco.mjtGain.mjGAIN_MUSCLE:
            continue
        name, extra = f"muscle{k}", 1
        while name in taken:
            name, extra = f"muscle{k}_{extra}", extra + 1
        act.name = name
        taken.add(name)
        named[name] = (k, act)
    return named


def _unconvertible(model: mujoco.MjModel, mu: MuscleData, name: str) -> str | None:
    """Why a MuJoCo muscle cannot become a Hill muscle, or None."""
    if mu["tendon"] is None:
        return (f"muscle {name!r} acts on a joint or site, not a tendon; a Hill muscle needs a tendon for its "
                f"series-elastic element")
    if mu["gear"] != 1.0:
        return f"muscle {name!r} has gear {mu['gear']:g}; hill_mj needs gear 1 on the tendon"
    if mu["dynamics"] not in ("muscle", "none"):
        return (f"muscle {name!r} has MuJoCo's muscle gain with dyntype {mu['dynamics']}; hill_mj takes MuJoCo's muscle "
                f"activation (dyntype muscle) or none (the activation is the ctrl)")
    return None


def _sizes(mu: MuscleData, X: float, tendon_fraction: float | None, strain: float,
           curves: str) -> tuple[float, float, float, float, list[str], MuscleData, bool]:
    """Optimal fibre length, tendon slack length (m), tendon strain at F0, the curves' length_offset,
    the fallbacks taken (one phrase each), the muscle's parameters as used (a passive force with a
    curve of its own gets an effective fpmax) and whether its tendon is rigid, for a muscle whose tendon is
    X m long at the initial pose. ``tendon_fraction`` None: a muscle whose MuJoCo ranges leave no tendon gets a
    rigid one with MuJoCo's curves (the native muscle has none), a compliant one of DEFAULT_TENDON_FRACTION with
    Hill's.
    ``strain`` 0 asks for a rigid tendon: the strain returned is then :data:`RIGID_NOMINAL_STRAIN` (within
    :data:`MAX_TENDON_STRETCH_FRACTION`), which a rigid tendon never applies (hill_mj.engine.actuator.rigid_stress)."""
    L_opt, slack = mu["optimal_length_m"], mu["tendon_slack_length_m"]
    notes, offset = [], 0.0
    given = tendon_fraction is not None
    tendon_fraction = tendon_fraction if given else DEFAULT_TENDON_FRACTION
    if not 0 < L_opt < math.inf:
        # MuJoCo's lengthrange and range define no fibre (an empty lengthrange, a muscle that never
        # changes length): fibres of optimal length at the initial pose, on a tendon of tendon_fraction.
        new_slack = tendon_fraction * X
        notes.append(f"MuJoCo's lengthrange {mu['lengthrange']} and range [{mu['range0']:g}, {mu['range1']:g}] give no "
                     f"positive optimal fibre length: a tendon slack length of {tendon_fraction:g} x the tendon length "
                     f"({new_slack:.4g} m) and fibres of optimal length {X - new_slack:.4g} m at the initial pose "
                     f"(tendon_fraction)")
        L_opt, slack = X - new_slack, new_slack
    elif not MIN_TENDON_SLACK_FRACTION * X < slack < X:
        what = "no tendon" if slack < X else "no fibre"
        # The tendon takes tendon_fraction of the MTU at its shortest, the shorter of its length at the
        # initial pose and MuJoCo's lengthrange[0], so that it is never slack where MuJoCo's muscle pulls:
        # with tendon_fraction x X alone, a muscle that shortens below that (MyoSuite's Ps_L2_TP_l, lengthrange
        # from 0.38 X) pulled nothing while the native one pulled 0.5 F0.
        shortest = min(X, mu["lengthrange"][0]) if mu["lengthrange"][0] > 0 else X
        new_slack = tendon_fraction * shortest if given or curves != "mujoco" else RIGID_SLACK_FRACTION * X
        if curves == "mujoco":
            # Keep MuJoCo's optimal length and let the curves see the native fibre length:
            # x = Lce / L_opt + offset with offset = (new slack - native slack) / L_opt.
            offset = (new_slack - slack) / L_opt
            if given:
                notes.append(f"MuJoCo's lengthrange and range leave {what} at the initial pose (slack {slack:.4g} m, "
                             f"L_opt {L_opt:.4g} m, tendon {X:.4g} m): a tendon slack length of {tendon_fraction:g} x "
                             f"the tendon's shortest length, min(initial, lengthrange[0]) ({new_slack:.4g} m), and "
                             f"MuJoCo's curves read the fibre length plus {offset:.4g} L_opt, so they see the native "
                             f"normalised lengths (tendon_fraction)")
            else:  # the native muscle has no tendon: a rigid one, MuJoCo's own muscle plus heat
                strain = 0.0
                notes.append(f"MuJoCo's lengthrange and range leave {what} at the initial pose (slack {slack:.4g} m, "
                             f"L_opt {L_opt:.4g} m, tendon {X:.4g} m): a rigid tendon, as the native muscle has none "
                             f"(MuJoCo's own muscle plus heat), of slack length {RIGID_SLACK_FRACTION:g} x the tendon "
                             f"length ({new_slack:.4g} m: the fibre spans the MTU), MuJoCo's curves reading the fibre "
                             f"length plus {offset:.4g} L_opt; give tendon_fraction (--tendon-fraction) for a compliant "
                             f"tendon of that fraction of the tendon's shortest length instead")
        else:
            # The native muscle's normalised fibre length at the initial pose (MuJoCo: r0 + (L - Lmin) / L_opt).
            x = (X - slack) / L_opt
            x_used = x if 0 < x < math.inf and mu["lmin"] < x < mu["lmax"] else 1.0
            notes.append(f"MuJoCo's lengthrange and range leave {what} at the initial pose (slack {slack:.4g} m, "
                         f"L_opt {L_opt:.4g} m, tendon {X:.4g} m): tendon slack length {tendon_fraction:g} x the "
                         f"tendon's shortest length, min(initial, lengthrange[0]) ({new_slack:.4g} m) and L_opt {X - new_slack:.4g} m / {x_used:.4g} = "
                         f"{(X - new_slack) / x_used:.4g} m, so the fibres start at "
                         f"{'the native normalised length' if x_used == x else 'their optimal length'} "
                         f"{x_used:.4g} (tendon_fraction)")
            L_opt = (X - new_slack) / x_used
        slack = new_slack
    fibre = X - slack
    rigid = strain == 0.0
    if rigid:  # a rigid tendon: no stretch, so no stiffness to cap and nothing to say
        strain = min(RIGID_NOMINAL_STRAIN, MAX_TENDON_STRETCH_FRACTION * fibre / slack)
    elif strain * slack > MAX_TENDON_STRETCH_FRACTION * fibre:
        stiffer = MAX_TENDON_STRETCH_FRACTION * fibre / slack
        notes.append(f"its tendon (slack {slack:.4g} m) at strain {strain:g} would stretch by {strain * slack:.4g} m at F0, "
                     f"{strain * slack / fibre:.2g} x the fibre length {fibre:.4g} m at the initial pose: tendon strain "
                     f"{stiffer:.3g} instead, a stretch of {MAX_TENDON_STRETCH_FRACTION:g} x the fibre length "
                     f"(MAX_TENDON_STRETCH_FRACTION)")
        strain = stiffer
    if mu["passive_own"]:
        # The native passive force has a curve of its own (biasprm differs from gainprm: its own range,
        # force, fpmax): keep MuJoCo's passive shape on the active curve's lengths and scale fpmax so that
        # the passive force at the initial pose is the native one.
        b = mu["biasprm"]
        native = -mujoco.mju_muscleBias(X, np.array(mu["lengthrange"]), mu["acc0"], np.array(b)) / mu["max_force_N"]
        x0 = (X - slack) / L_opt + offset
        unit = float(mujoco_passive(x0, mu["lmax"]))
        force_b = b[2] if b[2] > 0 else b[3] / mu["acc0"]
        fpmax = native / unit if unit > 0 else b[7] * force_b / mu["max_force_N"]
        notes.append(f"MuJoCo's passive force has parameters of its own (biasprm {', '.join(f'{v:.4g}' for v in b)}): "
                     f"the passive element keeps the active curve's lengths with fpmax {fpmax:.4g}, the native passive "
                     f"force at the initial pose ({native:.4g} F0)")
        mu = MuscleData(mu, fpmax=fpmax)
    if mu["tausmooth"] > 0.0 and curves != "mujoco":
        notes.append(f"MuJoCo's activation smoothing tausmooth = {mu['tausmooth']:g} is not modelled: the activation "
                     f"time constant switches between activating and deactivating at u = A")
    if mu.get("actearly"):
        notes.append("MuJoCo's actearly (its force from the activation at the step's end) is not modelled: the Hill "
                     "force reads the activation at the step's start, as MuJoCo's muscle does without actearly")
    if mu.get("actrange") is not None and not (mu["actrange"][0] <= 0.0 and mu["actrange"][1] >= 1.0):
        notes.append(f"MuJoCo's actrange [{mu['actrange'][0]:g}, {mu['actrange'][1]:g}] is not modelled: the activation "
                     f"keeps to [0, 1], where MuJoCo's muscle would have stopped at the range")
    if mu["fvmax"] < 1.0:
        notes.append(f"MuJoCo's fvmax {mu['fvmax']:g} is below 1 (a force that drops when the fibre starts to "
                     f"lengthen): fvmax 1 instead")
    return L_opt, slack, strain, offset, notes, mu, rigid


def convert_muscles(
    spec: mujoco.MjSpec,
    *,
    fiber: str = "edl",
    only: Iterable[str] | str | None = None,
    force_length: bool = False,
    tendon_strain: float | None = None,
    tendon_fraction: float | None = None,
    skip_unconvertible: bool = False,
    curves: str = DEFAULT_CURVES,
    initial_activation: float | None = None,
) -> Conversion:
    """Replace the MuJoCo muscles of ``spec`` (all, or those named in ``only``) with Hill MTUs, in place.

    Args:
        fiber: the fibre preset giving the muscles' shape (a/P0, b, P0, heat rate).
        only: the names to convert, or one name (default: every MuJoCo muscle).
        force_length: add the Gaussian force–length relation (``curves="hill"``; the ``mujoco``
            family has MuJoCo's own).
        tendon_strain: the SE's strain at the maximal force (default
            :data:`hill_mj.limbs.attach.DEFAULT_TENDON_STRAIN`), capped per muscle by
            :data:`MAX_TENDON_STRETCH_FRACTION`; 0 (with ``curves="mujoco"``): a rigid tendon
            (``tendon_curve="rigid"``), so that each muscle is exactly MuJoCo's own, at the fibre length and
            velocity the MTU gives it, plus heat (without the compliant update's fibre damping): no
            fibre–tendon loop, no lag (:func:`hill_mj.engine.actuator.rigid_stress`).
        tendon_fraction: for muscles whose MuJoCo parameters leave no tendon (see
            :data:`DEFAULT_TENDON_FRACTION`): None (default) gives them a rigid tendon with MuJoCo's curves (the
            native muscle has none: MuJoCo's own muscle plus heat) and a compliant one of slack
            DEFAULT_TENDON_FRACTION x the tendon's shortest length with Hill's; a number in (0, 1) gives them a
            compliant tendon of slack that fraction of the tendon's shortest length (the shorter of its length
            at the initial pose and MuJoCo's lengthrange[0]).
        skip_unconvertible: leave every muscle that cannot be converted, whatever the cause (on a
            joint or site, gear not 1, refused by attach_muscle), as a MuJoCo muscle, with a
            RuntimeWarning naming it and the cause, instead of raising.
        curves: ``"mujoco"`` (default: MuJoCo's force–length, force–velocity and passive curves)
            or ``"hill"`` (Hill's hyperbola, MuJoCo's passive element), see the module docstring.
        initial_activation: None (default): each muscle's reset state is its rest at the initial pose
            (its equilibrium at activation 0, the native muscle's activation after ``mj_resetData``).
            A value in [0, 1]: its equilibrium at that activation there
            (:func:`hill_mj.limbs.attach.attach_muscle`'s ``initial_activation``), for a start with the
            activation set to it (act A and ctrl; ``mj_resetData`` zeroes A), free of the force
            transient of a fibre starting at its rest length while active.

    Every fallback taken and every muscle skipped is a RuntimeWarning of one line, naming the muscle.
    Keyframes keep their ctrl (the actuators keep their order); their act is rebuilt, each Hill
    muscle in equilibrium (:func:`hill_mj.equilibrate`) in the keyframe's pose at the keyframe's
    activation of the native muscle (its act; 0 if the keyframe has none), other actuators' act kept.

    Returns a :class:`Conversion` (a list of the added muscles, with what was skipped and why).

    Raises :class:`~hill_mj.engine.model.ModelError`, naming the muscle, for a name that is not a MuJoCo
    muscle, or (without ``skip_unconvertible``) one that cannot be converted.
    """
    if curves not in CURVES:
        raise ParameterError(f"convert_muscles: curves = {curves!r} is not allowed: use one of "
                             f"{', '.join(repr(c) for c in CURVES)}")
    if tendon_fraction is not None and (isinstance(tendon_fraction, bool) or not isinstance(tendon_fraction, (int, float))
                                        or not 0 < tendon_fraction < 1):
        raise ParameterError(f"convert_muscles: tendon_fraction = {tendon_fraction!r}: must be None (a rigid tendon "
                             f"where MuJoCo's ranges leave none, with curves='mujoco') or between 0 and 1")
    if initial_activation is not None and (isinstance(initial_activation, bool) or not isinstance(
            initial_activation, (int, float)) or not 0 <= initial_activation <= 1):
        raise ParameterError(f"convert_muscles: initial_activation = {initial_activation!r}: must be None or in [0, 1]")
    if tendon_strain is not None and (isinstance(tendon_strain, bool) or not isinstance(tendon_strain, (int, float))
                                      or not 0 <= tendon_strain < math.inf):
        raise ParameterError(f"convert_muscles: tendon_strain = {tendon_strain!r}: must be >= 0 and finite "
                             f"(0: a rigid tendon)")
    rigid = tendon_strain == 0
    if rigid and curves != "mujoco":
        raise ParameterError(f"convert_muscles: tendon_strain = 0 (a rigid tendon) needs curves='mujoco', not "
                             f"curves={curves!r}: Hill's hyperbola has no rigid-tendon form in hill_mj; use "
                             f"curves='mujoco' (MuJoCo's own muscle plus heat) or a small positive strain such as 0.001")
    unnamed = _name_unnamed_muscles(spec) if only is None else {}
    try:
        try:
            original = spec.compile()  # MuJoCo computes the lengthranges
        except ValueError as exc:
            raise ModelError(f"convert_muscles: the model does not compile: {exc}") from None
        table = mujoco_muscles(original)
        names = list(table) if only is None else [only] if isinstance(only, str) else list(only)
        unknown = [n for n in names if n not in table]
        if unknown:
            raise ModelError(f"convert_muscles: {', '.join(repr(n) for n in unknown)} not a MuJoCo muscle of the model; "
                             f"its muscles are: {', '.join(repr(n) for n in table) or '(none)'}")
        advice = ("leave it out (only=... / hill-mj convert --only) or skip every such muscle "
                  "(skip_unconvertible=True / --skip-unconvertible)")
        reasons = {n: r for n in names if (r := _unconvertible(original, table[n], n)) is not None}
        if reasons and not skip_unconvertible:
            raise ModelError(f"convert_muscles: {next(iter(reasons.values()))}; {advice}")
    except (ModelError, ParameterError):
        for _, act in unnamed.values():  # the spec as it was
            act.name = ""
        raise
    names = [n for n in names if n not in reasons]
    # The MuJoCo muscles that stay (skipped, or not asked for) keep the lengthranges MuJoCo computed for them:
    # written into the spec, so that later compiles do not compute them again by simulating the model, now with
    # Hill muscles in it (which, without hill_mj's update installed, refuse to step: a model converted with a
    # muscle left that had no lengthrange in its file did not compile).
    for i in range(original.nu):
        if original.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_MUSCLE and original.actuator(i).name not in names:
            spec.actuators[i].lengthrange = [float(x) for x in original.actuator_lengthrange[i]]
    lengths = tendon_lengths_at_reset(spec)
    old_act = {original.actuator(i).name: (int(original.actuator_actadr[i]), int(original.actuator_actnum[i]))
               for i in range(original.nu)}
    old_keys = [(key, np.array(key.act, dtype=float)) for key in spec.keys]
    strain = DEFAULT_TENDON_STRAIN if tendon_strain is None else float(tendon_strain)
    attached, fallbacks = [], {}
    for n in names:
        mu = table[n]
        X = lengths[mu["tendon"]]
        L_opt, slack, strain_n, offset, notes, mu, rigid_n = _sizes(mu, X, tendon_fraction, strain, curves)
        try:
            attached.append(attach_muscle(
                spec, name=n, tendon=mu["tendon"], fiber=fiber, max_force_N=mu["max_force_N"],
                optimal_length_m=L_opt, tendon_slack_length_m=slack, tendon_strain=strain_n,
                activation=(EXCITATION if mu["dynamics"] == "none" else  # dyntype none: the force follows the ctrl
                            Activation(mu["tau_act_s"], mu["tau_deact_s"], mu["tausmooth"] if curves == "mujoco" else 0.0)),
                force_length=force_length,
                tendon_length_m=X, replace=True, curves=curves, mujoco_curves=_mujoco_curves(mu, offset),
                activation_update="euler",  # MuJoCo's own activation step, as the native muscle has
                initial_activation=initial_activation, tendon_curve="rigid" if rigid_n else "linear",
            ))
        except (ParameterError, ModelError) as exc:
            if not skip_unconvertible:
                raise ModelError(f"convert_muscles: muscle {n!r} cannot be converted: {exc}; {advice}") from None
            reasons[n] = f"muscle {n!r}: {exc}"
            continue
        if n in unnamed:
            notes.insert(0, f"unnamed in the model (actuator {unnamed[n][0]}): named {n!r}, so that its Hill "
                            f"parameters have a name (numeric hill_mj/{n})")
        if notes:
            fallbacks[n] = "; ".join(notes)
            warnings.warn(f"convert_muscles: muscle {n!r} converted with a fallback: {fallbacks[n]}",
                          RuntimeWarning, stacklevel=2)
    for n, why in reasons.items():
        warnings.warn(f"convert_muscles: left as a MuJoCo muscle: {why}", RuntimeWarning, stacklevel=2)
    for key, _ in old_keys:
        key.act = []  # the old act no longer fits the actuators' new act dimensions
    model = spec.compile()
    _rebuild_keyframes(model, old_keys, old_act)
    problems = check_time_step(model)
    for problem in problems:
        warnings.warn(f"convert_muscles: {problem}", RuntimeWarning, stacklevel=2)
    return Conversion(attached, skipped={n: reasons[n] for n in table if n in reasons}, fallbacks=fallbacks,
                      time_step_problems=problems, curves=curves, tendon_curve="rigid" if rigid else "linear")


#: How long :func:`trial_run` steps a converted model, s, at each of its excitations.
TRIAL_SECONDS = 0.2

#: A muscle path whose length changes within one step by more than this fraction of the optimal
#: fibre length beyond what its velocity accounts for (trapezoid rule) has jumped: a discontinuity of
#: the model's tendon geometry (a wrapping surface switching sides). MuJoCo's muscle, without state,
#: follows such a jump at once; a Hill muscle's fibre takes it up at a finite speed: a path that jumps
#: shorter leaves the tendon slack until the unloaded fibre, shortening at vmax, catches up (about
#: 0.1 s for MyoSuite's RI2), one that jumps longer loads it to the lengthening plateau for about a
#: step (hill_mj.engine.model.MUJOCO_SPEED_LIMIT), so the two differ there. MyoSuite's hand (RI2, 0.15 L_opt) and legs (gaslat,
#: 0.22 L_opt) have such jumps. Smooth paths stay far below: the trapezoid error is O(dt^3).
PATH_JUMP_FRACTION = 0.02


def path_jumps(lengths_m: np.ndarray, velocities_m_s: np.ndarray, dt_s: float) -> np.ndarray:
    """How far a path's length moved between consecutive samples beyond what its velocity accounts
    for, m: |L[k+1] - L[k] - (V[k] + V[k+1]) dt / 2| (steps - 1 rows, one column per path)."""
    L, V = np.asarray(lengths_m, dtype=float), np.asarray(velocities_m_s, dtype=float)
    return np.abs(np.diff(L, axis=0) - 0.5 * (V[1:] + V[:-1]) * dt_s)


def trial_run(model: mujoco.MjModel, *, seconds: float = TRIAL_SECONDS, seed: int = 0) -> list[str]:
    """What hill_mj's own per-step health check (:mod:`hill_mj.engine.plugin`) reports when ``model`` runs
    ``seconds`` from its initial state at zero excitation and at a seeded random excitation of its Hill
    muscles (each in [0, 0.5], held 50 ms): one message per fault (a non-finite state, a force beyond
    what the fibres can carry, sustained chatter), empty if none. Other actuators keep ctrl 0.

    A muscle path that jumps (:data:`PATH_JUMP_FRACTION`) is not a fault of the conversion but
    makes the converted muscle differ from the native one there: it gets one RuntimeWarning (not a muscle
    with a rigid tendon, whose fibre is where the path puts it at every step, as MuJoCo's)."""
    from hill_mj.limbs.compare import excitation_sequence  # (hill_mj.limbs.compare imports this module)

    table = muscles(model)
    ids = [mu.actuator for mu in table]
    dt = model.opt.timestep
    steps = max(1, int(round(seconds / dt)))
    excitations = excitation_sequence(steps, dt, len(ids), seed=seed)
    problems: list[str] = []
    jump_m, jump_s = np.zeros(len(ids)), np.zeros(len(ids))  # each muscle's largest path jump and its time
    with warnings.catch_warnings(record=True) as caught, actuator.installed(on_fault="warn"):
        warnings.simplefilter("always")
        for excite in (False, True):
            data = mujoco.MjData(model)
            mujoco.mj_forward(model, data)
            lengths, velocities = [data.actuator_length[ids].copy()], [data.actuator_velocity[ids].copy()]
            for k in range(steps):
                data.ctrl[ids] = excitations[k] if excite else 0.0
                mujoco.mj_step(model, data)
                lengths.append(data.actuator_length[ids].copy())
                velocities.append(data.actuator_velocity[ids].copy())
                if not np.all(np.isfinite(data.act)):
                    problems.append(f"the state is not finite at t = {data.time:g} s")
                    break
            moved = path_jumps(np.array(lengths), np.array(velocities), dt)
            if len(moved):
                k = np.argmax(moved, axis=0)
                size = moved[k, np.arange(len(ids))]
                larger = size > jump_m
                jump_m[larger], jump_s[larger] = size[larger], (k[larger] + 1) * dt
    problems += [str(w.message) for w in caught if str(w.message).startswith("hill_mj: Hill muscle")]
    for mu, size, t in zip(table, jump_m, jump_s):
        L_opt = mu.length_scale_m * (mu.optimal_length_L0 or 1.0)
        if size > PATH_JUMP_FRACTION * L_opt and mu.tendon_curve != "rigid":  # (a rigid tendon's fibre follows at once)
            warnings.warn(f"trial run: the path of muscle {mu.name!r} jumps by {size * 1e3:.3g} mm "
                          f"({size / L_opt:.2g} L_opt) within one step at t = {t:.4g} s: a discontinuity of the "
                          f"model's tendon geometry (e.g. a wrapping surface switching sides); MuJoCo's muscle "
                          f"follows it at once, the Hill muscle's fibre at a finite speed (shortening at vmax, its "
                          f"tendon slack meanwhile), so their forces differ there (PATH_JUMP_FRACTION)", RuntimeWarning,
                          stacklevel=2)
    return problems


def _rebuild_keyframes(model: mujoco.MjModel, old_keys, old_act: dict[str, tuple[int, int]]) -> None:
    """Each keyframe's act for the converted ``model``: Hill muscles in equilibrium in the keyframe's
    pose at the native muscle's activation in the keyframe (its one act, clipped to [0, 1]; 0 without
    one), the other actuators' act as it was."""
    if not old_keys:
        return
    data = mujoco.MjData(model)
    table = muscles(model)
    hill = {mu.name: mu for mu in table}
    for key, act in old_keys:
        new = np.zeros(model.na)
        for i in range(model.nu):
            name = model.actuator(i).name
            adr, num = int(model.actuator_actadr[i]), int(model.actuator_actnum[i])
            old = old_act.get(name)
            if name in hill:
                mu = hill[name]
                if mu.activation_adr >= 0 and len(act) and old is not None and old[1] == 1:
                    new[mu.activation_adr] = min(max(float(act[old[0]]), 0.0), 1.0)
            elif num and len(act) and old is not None and old[1] == num:
                new[adr:adr + num] = act[old[0]:old[0] + num]
        data.qpos[:] = key.qpos if len(key.qpos) else model.qpos0
        data.act[:] = new
        data.ctrl[:] = key.ctrl if len(key.ctrl) else 0.0  # an activation that follows its excitation reads it
        try:
            equilibrate(model, data)
        except ModelError as exc:
            raise ModelError(f"convert_muscles: keyframe {key.name!r}: {exc}") from None
        key.act = data.act.copy()


#: Significant digits of the numbers MuJoCo's XML writer prints while :func:`save` writes: 17, enough
#: for every double to read back as the same bits (MuJoCo's default is 6).
_FULL_PRECISION = 17
#: An attribute and its value in MJCF text, and a number in such a value.
_ATTRIBUTE = re.compile(r'([\w:]+)="([^"]*)"')
_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.])")
#: Attributes MuJoCo stores as float32 (colours and material properties): written as the shortest
#: text of their float32 value ("0.9", not the double 0.8999999761581421).
_FLOAT32_ATTRIBUTES = frozenset({"rgba", "emission", "specular", "shininess", "reflectance", "diffuse",
                                 "ambient", "metallic", "roughness"})


@contextlib.contextmanager
def _xml_precision(digits: int) -> Iterator[None]:
    """MuJoCo's XML writer prints numbers with ``digits`` significant digits inside the block (its
    default is 6), through the (thread-local) setting MuJoCo's own tests use for this."""
    lib = plugin._libmujoco()
    getter, setter = lib._mjPRIVATE__get_xml_precision, lib._mjPRIVATE__set_xml_precision
    getter.restype, getter.argtypes = ctypes.c_int, []
    setter.restype, setter.argtypes = None, [ctypes.c_int]
    before = getter()
    setter(digits)
    try:
        yield
    finally:
        setter(before)


def _shortest(text: str, float32: bool) -> str:
    """The shortest text that reads back as the same number ("0.10000000000000001" -> "0.1"); a
    number of fewer than 16 significant digits is left as it is."""
    if sum(c.isdigit() for c in re.split("[eE]", text)[0]) < 16:
        return text
    value = float(text)
    short = str(np.float32(value)) if float32 and float(np.float32(value)) == value else repr(value)
    if short.endswith(".0"):
        short = short[:-2]
    same = np.float32(short) == np.float32(value) if float32 else float(short) == value
    return short if same else text


def _shorten_numbers(mjcf: str) -> str:
    def attribute(match: re.Match) -> str:
        name, value = match.group(1), match.group(2)
        float32 = name in _FLOAT32_ATTRIBUTES
        return f'{name}="{_NUMBER.sub(lambda m: _shortest(m.group(0), float32), value)}"'

    return _ATTRIBUTE.sub(attribute, mjcf)


def to_xml(spec: mujoco.MjSpec) -> str:
    """``spec`` as MJCF with every number at full precision (shortest round-trip form), so that a saved
    and reloaded model has the same bits as the one compiled from ``spec``. MuJoCo's own
    ``MjSpec.to_xml`` keeps 6 significant digits, which moved a reloaded muscle's force by up to 1.5e-2 F0
    (tests/test_convert.py)."""
    try:
        with _xml_precision(_FULL_PRECISION):
            text = spec.to_xml()
    except (AttributeError, OSError):  # a MuJoCo without the setter: its default precision, said so
        warnings.warn("this MuJoCo cannot write MJCF numbers at full precision; the saved model keeps 6 "
                      "significant digits", RuntimeWarning, stacklevel=2)
        return spec.to_xml()
    return _shorten_numbers(text)


def save(spec: mujoco.MjSpec, path: str | os.PathLike, *, source_dir: str | os.PathLike | None = None) -> Path:
    """Write ``spec`` as MJCF to ``path`` atomically, every number at full precision (:func:`to_xml`).
    With ``source_dir`` (the original file's folder), asset folders are made absolute so the new file
    finds the same meshes and textures."""
    path = Path(path)
    if source_dir is not None:
        for attr in ("meshdir", "texturedir"):
            folder = getattr(spec, attr, "") or ""
            setattr(spec, attr, str((Path(source_dir) / folder).resolve()))
    text = to_xml(spec)
    if _has_hill_muscles(text):
        text = plugin.header_comment() + text
    with atomic_open(path, "model file") as f:
        f.write(text)
    return path


def model_files(path: str | os.PathLike) -> list[Path]:
    """The files an MJCF file reads: itself, its ``<include>``d files (recursively) and every
    ``file=`` of its assets (meshes, textures, height fields, skins) that exists, found as MuJoCo
    finds them (relative to the model's folder, or to ``meshdir``/``texturedir``/``assetdir``).
    A file that cannot be parsed is returned alone (MuJoCo reports what is wrong with it)."""
    import xml.etree.ElementTree as ElementTree

    path = Path(path)
    found, pending, folders = [path], [path], [""]
    while pending:
        current = pending.pop()
        try:
            root = ElementTree.parse(current).getroot()
        except (OSError, ElementTree.ParseError):
            continue
        for compiler in root.iter("compiler"):
            folders += [compiler.get(a) for a in ("meshdir", "texturedir", "assetdir") if compiler.get(a)]
        for element in root.iter():
            name = element.get("file")
            if not name:
                continue
            for folder in dict.fromkeys(folders):
                candidate = path.parent / folder / name
                if candidate.is_file() and candidate not in found:
                    found.append(candidate)
                    if element.tag == "include":
                        pending.append(candidate)
                    break
    return found


def _has_hill_muscles(mjcf: str) -> bool:
    """Whether an MJCF text describes Hill muscles (carries their numerics)."""
    return f'name="{NUMERIC_PREFIX}' in mjcf


def load(path: str | os.PathLike, *, install: bool = True) -> mujoco.MjModel:
    """The compiled model of an MJCF file with Hill muscles, checked, with the callback installed."""
    try:
        model = plugin.model_from_xml_path(path)  # also where the plugin marker cannot be registered
    except (ValueError, OSError) as exc:
        raise ModelError(f"cannot load {str(path)!r}: {exc}") from None
    if not muscles(model):
        warnings.warn(f"{str(path)!r} has no Hill muscles", RuntimeWarning, stacklevel=2)
    for problem in check_time_step(model):
        warnings.warn(f"{str(path)!r}: {problem}", RuntimeWarning, stacklevel=2)
    if install and not actuator.is_installed():
        actuator.install()
    return model
