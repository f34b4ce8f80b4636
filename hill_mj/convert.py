"""Replace a model's MuJoCo muscles with Hill muscles, save the result, and load it back ready to step.

MuJoCo's muscle (``<muscle>``, or ``<general>`` with muscle gain) has a rigid tendon. Its
parameters are read as MuJoCo defines them (MuJoCo documentation, "Muscles"): with
``lengthrange`` [Lmin, Lmax] and the operating ``range`` [r0, r1] of normalised fibre lengths,

    optimal fibre length   L_opt = (Lmax - Lmin) / (r1 - r0)
    tendon (slack) length  L_slack = Lmin - r0 L_opt     (the rigid tendon of the original)
    maximal force          F0 = ``force``, or ``scale`` / acc0 when force < 0

and the activation time constants are the muscle's own ``timeconst``. Each becomes a Hill MTU on
the same tendon (:func:`hill_mj.attach.attach_muscle`), in place: the actuator keeps its name,
its position among the actuators (so ctrl indices and keyframe ctrl stay valid) and its ctrl
stays the muscle's excitation. The fibre preset gives the shape (a/P0, b, heat per mass).

The Hill parameters are stored in the MJCF itself (a ``<custom><numeric name="hill_mj/NAME">``
record per muscle and the constants in the actuator's parameter slots, see :mod:`hill_mj.model`),
so :func:`load` needs nothing but the file.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Iterable

import mujoco
import numpy as np

from hill_mj import actuator
from hill_mj._io import atomic_open
from hill_mj.attach import AttachedMuscle, attach_muscle, tendon_lengths_at_reset
from hill_mj.model import ModelError, check_time_step, muscles, relax
from hill_mj.params import Activation, ParameterError

__all__ = ["mujoco_muscles", "convert_muscles", "save", "load", "MuscleData"]


class MuscleData(dict):
    """The parameters of one MuJoCo muscle as :func:`mujoco_muscles` reads them (a dict)."""


def mujoco_muscles(model: mujoco.MjModel) -> dict[str, MuscleData]:
    """Every MuJoCo muscle actuator of a compiled model: name → its parameters (SI units)."""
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
            tau_deact_s=float(model.actuator_dynprm[i, 1]), gear=float(model.actuator_gear[i, 0]),
        )
    return found


#: When a MuJoCo muscle's lengthrange and range leave no tendon (slack length <= 0: its optimal fibre
#: length, as MuJoCo defines it, is longer than the whole MTU, as with MuJoCo's default range and a
#: wide lengthrange), the converted muscle gets a tendon slack length of this fraction of the
#: tendon's length at the initial pose, and fibres of optimal length there.
DEFAULT_TENDON_FRACTION = 0.5


def _unconvertible(model: mujoco.MjModel, mu: MuscleData, name: str) -> str | None:
    """Why a MuJoCo muscle cannot become a Hill muscle, or None."""
    if mu["tendon"] is None:
        return (f"muscle {name!r} acts on a joint or site, not a tendon; a Hill muscle needs a tendon for its "
                f"series-elastic element")
    if mu["gear"] != 1.0:
        return f"muscle {name!r} has gear {mu['gear']:g}; hill_mj needs gear 1 on the tendon"
    if not mu["optimal_length_m"] > 0:
        lr = model.actuator_lengthrange[mu["id"]].tolist()
        rng = model.actuator_gainprm[mu["id"], :2].tolist()
        return (f"muscle {name!r} has lengthrange {lr} and range {rng}, which give no positive fibre length "
                f"(L_opt = (Lmax - Lmin) / (r1 - r0))")
    return None


def convert_muscles(
    spec: mujoco.MjSpec,
    *,
    fiber: str = "edl",
    only: Iterable[str] | None = None,
    force_length: bool = False,
    tendon_strain: float | None = None,
    tendon_fraction: float = DEFAULT_TENDON_FRACTION,
    skip_unconvertible: bool = False,
) -> list[AttachedMuscle]:
    """Replace the MuJoCo muscles of ``spec`` (all, or those named in ``only``) with Hill MTUs, in place.

    Args:
        fiber: the fibre preset giving the muscles' shape (a/P0, b, P0, heat rate).
        only: the names to convert (default: every MuJoCo muscle).
        force_length: add the Gaussian force–length relation.
        tendon_strain: the SE's strain at the maximal force (default
            :data:`hill_mj.attach.DEFAULT_TENDON_STRAIN`).
        tendon_fraction: for muscles whose MuJoCo parameters leave no tendon (see
            :data:`DEFAULT_TENDON_FRACTION`), the tendon slack length as a fraction of the tendon's
            length at the initial pose; a RuntimeWarning names those muscles.
        skip_unconvertible: leave muscles that cannot be converted (on a joint or site, gear not 1)
            as MuJoCo muscles, with a RuntimeWarning naming them, instead of raising.

    Keyframes keep their ctrl (the actuators keep their order); their act is rebuilt, each Hill
    muscle at rest in the keyframe's pose (:func:`hill_mj.relax`), other actuators' act kept.

    Raises :class:`~hill_mj.model.ModelError`, naming the muscle, for a name that is not a MuJoCo
    muscle, or (without ``skip_unconvertible``) one that cannot be converted.
    """
    try:
        original = spec.compile()  # MuJoCo computes the lengthranges
    except ValueError as exc:
        raise ModelError(f"convert_muscles: the model does not compile: {exc}") from None
    if not (isinstance(tendon_fraction, (int, float)) and 0 < tendon_fraction < 1):
        raise ParameterError(f"convert_muscles: tendon_fraction = {tendon_fraction!r}: must be between 0 and 1")
    table = mujoco_muscles(original)
    names = list(table) if only is None else list(only)
    unknown = [n for n in names if n not in table]
    if unknown:
        raise ModelError(f"convert_muscles: {', '.join(repr(n) for n in unknown)} not a MuJoCo muscle of the model; "
                         f"its muscles are: {', '.join(repr(n) for n in table) or '(none)'}")
    reasons = {n: r for n in names if (r := _unconvertible(original, table[n], n)) is not None}
    if reasons and not skip_unconvertible:
        first = next(iter(reasons.values()))
        raise ModelError(f"convert_muscles: {first}; leave it out (only=... / hill-mj convert --only) or skip every "
                         f"such muscle (skip_unconvertible=True / --skip-unconvertible)")
    if reasons:
        warnings.warn("convert_muscles: left as MuJoCo muscles: " + "; ".join(reasons.values()),
                      RuntimeWarning, stacklevel=2)
        names = [n for n in names if n not in reasons]
    lengths = tendon_lengths_at_reset(spec)
    old_act = {original.actuator(i).name: (int(original.actuator_actadr[i]), int(original.actuator_actnum[i]))
               for i in range(original.nu)}
    old_keys = [(key, np.array(key.act, dtype=float)) for key in spec.keys]
    attached, split = [], []
    for n in names:
        mu = table[n]
        X = lengths[mu["tendon"]]
        L_opt, slack = mu["optimal_length_m"], mu["tendon_slack_length_m"]
        if slack <= 0 or slack >= X:
            split.append(f"{n!r} (MuJoCo: slack {slack:.4g} m, L_opt {L_opt:.4g} m, tendon {X:.4g} m)")
            slack = tendon_fraction * X
            L_opt = X - slack
        attached.append(attach_muscle(
            spec, name=n, tendon=mu["tendon"], fiber=fiber, max_force_N=mu["max_force_N"],
            optimal_length_m=L_opt, tendon_slack_length_m=slack, tendon_strain=tendon_strain,
            activation=Activation(mu["tau_act_s"], mu["tau_deact_s"]), force_length=force_length,
            tendon_length_m=X, replace=True,
        ))
    if split:
        warnings.warn(f"convert_muscles: MuJoCo's lengthrange and range leave no tendon (or no fibre) at the initial "
                      f"pose for {', '.join(split)}; they get a tendon slack length of {tendon_fraction:g} x the tendon "
                      f"length there and optimal fibres (tendon_fraction)", RuntimeWarning, stacklevel=2)
    for key, _ in old_keys:
        key.act = []  # the old act no longer fits the actuators' new act dimensions
    model = spec.compile()
    _rebuild_keyframes(model, old_keys, old_act)
    for problem in check_time_step(model):
        warnings.warn(f"convert_muscles: {problem}", RuntimeWarning, stacklevel=2)
    return attached


def _rebuild_keyframes(model: mujoco.MjModel, old_keys, old_act: dict[str, tuple[int, int]]) -> None:
    """Each keyframe's act for the converted ``model``: Hill muscles at rest in the keyframe's
    pose, the other actuators' act as it was."""
    if not old_keys:
        return
    data = mujoco.MjData(model)
    hill = {mu.name for mu in muscles(model)}
    for key, act in old_keys:
        new = np.zeros(model.na)
        for i in range(model.nu):
            name = model.actuator(i).name
            adr, num = int(model.actuator_actadr[i]), int(model.actuator_actnum[i])
            if name not in hill and num and len(act) and name in old_act and old_act[name][1] == num:
                new[adr:adr + num] = act[old_act[name][0]:old_act[name][0] + num]
        data.qpos[:] = key.qpos if len(key.qpos) else model.qpos0
        data.act[:] = new
        relax(model, data)
        key.act = data.act.copy()


def save(spec: mujoco.MjSpec, path: str | os.PathLike, *, source_dir: str | os.PathLike | None = None) -> Path:
    """Write ``spec`` as MJCF to ``path`` atomically. With ``source_dir`` (the original file's
    folder), asset folders are made absolute so the new file finds the same meshes and textures."""
    path = Path(path)
    if source_dir is not None:
        for attr in ("meshdir", "texturedir"):
            folder = getattr(spec, attr, "") or ""
            setattr(spec, attr, str((Path(source_dir) / folder).resolve()))
    text = spec.to_xml()
    with atomic_open(path, "model file") as f:
        f.write(text)
    return path


def load(path: str | os.PathLike, *, install: bool = True) -> mujoco.MjModel:
    """The compiled model of an MJCF file with Hill muscles, checked, with the callback installed."""
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ModelError(f"cannot load {str(path)!r}: {exc}") from None
    if not muscles(model):
        warnings.warn(f"{str(path)!r} has no Hill muscles", RuntimeWarning, stacklevel=2)
    for problem in check_time_step(model):
        warnings.warn(f"{str(path)!r}: {problem}", RuntimeWarning, stacklevel=2)
    if install and not actuator.is_installed():
        actuator.install()
    return model
