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

from hill_mj import actuator
from hill_mj._io import atomic_open
from hill_mj.attach import AttachedMuscle, attach_muscle, tendon_lengths_at_reset
from hill_mj.model import ModelError, muscles
from hill_mj.params import Activation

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


def convert_muscles(
    spec: mujoco.MjSpec,
    *,
    fiber: str = "edl",
    only: Iterable[str] | None = None,
    force_length: bool = False,
) -> list[AttachedMuscle]:
    """Replace the MuJoCo muscles of ``spec`` (all, or those named in ``only``) with Hill MTUs.

    Raises :class:`~hill_mj.model.ModelError`, naming the muscle, for a name that is not a MuJoCo
    muscle, a muscle that does not act on a tendon, or one whose parameters give no fibre length.
    """
    try:
        original = spec.compile()  # MuJoCo computes the lengthranges
    except ValueError as exc:
        raise ModelError(f"convert_muscles: the model does not compile: {exc}") from None
    table = mujoco_muscles(original)
    names = list(table) if only is None else list(only)
    unknown = [n for n in names if n not in table]
    if unknown:
        raise ModelError(f"convert_muscles: {', '.join(repr(n) for n in unknown)} not a MuJoCo muscle of the model; "
                         f"its muscles are: {', '.join(repr(n) for n in table) or '(none)'}")
    for n in names:
        mu = table[n]
        if mu["tendon"] is None:
            raise ModelError(f"convert_muscles: muscle {n!r} acts on a joint or site, not a tendon; a Hill muscle "
                             f"needs a tendon for its series-elastic element (leave it out with only=...)")
        if not mu["optimal_length_m"] > 0 or mu["gear"] != 1.0:
            raise ModelError(f"convert_muscles: muscle {n!r} has lengthrange {original.actuator_lengthrange[mu['id']].tolist()}, "
                             f"range {original.actuator_gainprm[mu['id'], :2].tolist()} and gear {mu['gear']}; "
                             f"hill_mj needs gear 1 and a positive fibre length")
    lengths = tendon_lengths_at_reset(spec)
    for key in spec.keys:
        if len(key.act):
            warnings.warn(f"convert_muscles: keyframe {key.name!r} had act for the old actuators; it is cleared "
                          f"(the Hill muscles start from their reset state)", RuntimeWarning, stacklevel=2)
            key.act = []
    attached = []
    for n in names:
        mu = table[n]
        attached.append(attach_muscle(
            spec, name=n, tendon=mu["tendon"], fiber=fiber, max_force_N=mu["max_force_N"],
            optimal_length_m=mu["optimal_length_m"], tendon_slack_length_m=mu["tendon_slack_length_m"],
            activation=Activation(mu["tau_act_s"], mu["tau_deact_s"]), force_length=force_length,
            tendon_length_m=lengths[mu["tendon"]], replace=True,
        ))
    return attached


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
    if install and not actuator.is_installed():
        actuator.install()
    return model
