"""Check a conversion: a model with MuJoCo muscles against the same model converted to hill_mj.

:func:`compare` converts a model (:func:`hill_mj.convert_muscles` on its MjSpec), runs the native and
the converted model for ``seconds`` at the model's own time step from its initial state, at zero
excitation and at a seeded random excitation sequence (each muscle a level in [0, max_excitation],
held ``hold_s``; the same sequence for both), inside :func:`hill_mj.installed`, and measures:

* the muscle forces over the run, in F0 (the native muscle's maximal isometric force, which the
  converted muscle keeps): the maximum, and the **chatter**: per muscle, the number of steps where
  the step-to-step force change ΔF reverses sign with both |ΔF| > :data:`CHATTER_THRESHOLD_F0`
  (a force oscillating from step to step); the report gives the maximum over muscles, and the
  largest |ΔF| per step in F0;
* non-finite states, and MuJoCo's bad-acceleration warnings (it resets a diverged simulation);
* the joint trajectories: for each hinge or slide joint with a range, the largest |q_native -
  q_converted| as a fraction of the range; joints without a range (free, ball, unlimited) are listed
  as such;
* the step cost, converted / native: the two models stepped alternately ``repeats`` times over the
  random sequence, the median of the per-pair ratios.

``experiments/check_conversion.py`` is the command-line front end (table, CSV, figure).
"""

from __future__ import annotations

import dataclasses
import statistics
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np

from hill_mj.engine.actuator import installed
from hill_mj.limbs.convert import DEFAULT_CURVES, convert_muscles, mujoco_muscles

__all__ = ["CHATTER_THRESHOLD_F0", "Run", "Comparison", "compare", "excitation_sequence", "chatter_counts"]

#: A step-to-step force change counts towards chatter when its magnitude exceeds this, in F0.
CHATTER_THRESHOLD_F0 = 0.05
CONDITIONS = ("zero", "random")


def excitation_sequence(steps: int, dt_s: float, n: int, *, seed: int = 0, hold_s: float = 0.05,
                        max_excitation: float = 0.5) -> np.ndarray:
    """Random excitations (steps x n), uniform in [0, max_excitation], each held for hold_s."""
    rng = np.random.default_rng(seed)
    hold = max(1, int(round(hold_s / dt_s)))
    levels = rng.uniform(0.0, max_excitation, size=(steps // hold + 1, n))
    return np.repeat(levels, hold, axis=0)[:steps]


def chatter_counts(forces_F0: np.ndarray, threshold_F0: float = CHATTER_THRESHOLD_F0) -> np.ndarray:
    """Per muscle (columns of a steps x n force array in F0), how many times the step-to-step
    change reverses sign with both changes larger than threshold_F0."""
    if len(forces_F0) < 3:
        return np.zeros(forces_F0.shape[1], dtype=int)
    dF = np.diff(forces_F0, axis=0)
    big = np.abs(dF) > threshold_F0
    flips = (dF[1:] * dF[:-1] < 0) & big[1:] & big[:-1]
    return flips.sum(axis=0)


@dataclasses.dataclass
class Run:
    """One model's run under one excitation condition."""

    time_s: np.ndarray
    qpos: np.ndarray  # steps x nq
    forces_F0: np.ndarray  # steps x muscles, tension positive
    finite: bool
    bad_qacc_warnings: int

    @property
    def max_force_F0(self) -> float:
        f = self.forces_F0[np.isfinite(self.forces_F0)]
        return float(f.max()) if f.size else float("nan")

    @property
    def chatter(self) -> int:
        return int(chatter_counts(np.nan_to_num(self.forces_F0)).max(initial=0))

    @property
    def max_step_change_F0(self) -> float:
        if len(self.forces_F0) < 2:
            return 0.0
        return float(np.nanmax(np.abs(np.diff(self.forces_F0, axis=0)), initial=0.0))


@dataclasses.dataclass
class Comparison:
    """What :func:`compare` found for one model."""

    name: str
    timestep_s: float
    muscles: list[str]
    converted: list[str]
    skipped: dict[str, str]
    fallbacks: dict[str, str]
    time_step_problems: list[str]
    curves: str
    tendon_strain: float | None
    joints: list[tuple[str, str, float | None, int]]  # name, type, range (qpos units) or None, qpos address
    native: dict[str, Run]
    hill: dict[str, Run]
    step_ratio: float
    native_step_s: float
    hill_step_s: float

    def joint_differences(self, condition: str) -> list[tuple[str, str, float | None, float]]:
        """(joint, type, range, max |Δq|) for every hinge/slide joint; range None when it has none."""
        a, b = self.native[condition].qpos, self.hill[condition].qpos
        out = []
        for name, kind, rng, adr in self.joints:
            diff = np.abs(a[:, adr] - b[:, adr])
            out.append((name, kind, rng, float(np.nanmax(diff)) if np.all(np.isfinite(diff)) else float("inf")))
        return out

    def max_joint_difference_of_range(self, condition: str) -> float:
        """The largest joint difference as a fraction of its joint's range, over joints with a range."""
        fr = [d / r for _, _, r, d in self.joint_differences(condition) if r]
        return max(fr, default=float("nan"))

    def summary_rows(self) -> list[dict]:
        rows = []
        for c in CONDITIONS:
            for which, run in (("native", self.native[c]), ("converted", self.hill[c])):
                rows.append({
                    "model": self.name, "condition": c, "model_variant": which, "timestep_ms": self.timestep_s * 1e3,
                    "muscles": len(self.muscles), "converted": len(self.converted), "skipped": len(self.skipped),
                    "fallbacks": len(self.fallbacks), "curves": self.curves,
                    "tendon_strain": "" if self.tendon_strain is None else self.tendon_strain,
                    "max_force_F0": run.max_force_F0, "chatter_count": run.chatter,
                    "max_step_change_F0": run.max_step_change_F0, "finite": run.finite,
                    "bad_qacc_warnings": run.bad_qacc_warnings,
                    "max_joint_diff_fraction_of_range": self.max_joint_difference_of_range(c) if which == "converted" else "",
                    "step_ratio_converted_native": self.step_ratio if which == "converted" else "",
                })
        return rows

    def write_csv(self, path: str | Path) -> Path:
        import csv

        path = Path(path)
        rows = self.summary_rows()
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        return path

    def write_joint_csv(self, path: str | Path) -> Path:
        import csv

        path = Path(path)
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["joint", "type", "range_rad_or_m", *[f"max_diff_{c}_rad_or_m" for c in CONDITIONS],
                        *[f"max_diff_{c}_fraction_of_range" for c in CONDITIONS]])
            diffs = {c: self.joint_differences(c) for c in CONDITIONS}
            for i, (name, kind, rng, _) in enumerate(self.joints):
                d = [diffs[c][i][3] for c in CONDITIONS]
                w.writerow([name, kind, "" if rng is None else rng, *d, *[(x / rng if rng else "") for x in d]])
        return path

    def plotted_joints(self, joints: int = 4) -> list[tuple[str, int]]:
        """(name, qpos address) of the hinge joints :meth:`plot` draws, the same in both panels: the
        one furthest off (as a fraction of its range, over both conditions), then those that move
        most in the native model."""
        hinges = [(n, adr) for n, kind, _, adr in self.joints if kind == "hinge"]
        off = {}
        for c in CONDITIONS:
            for n, kind, rng, diff in self.joint_differences(c):
                if kind == "hinge" and rng:
                    off[n] = max(off.get(n, 0.0), diff / rng)
        motion = {n: max(float(np.ptp(self.native[c].qpos[:, adr])) for c in CONDITIONS) for n, adr in hinges}
        moved = sorted(hinges, key=lambda j: -motion[j[0]])
        if off:
            worst = max(off, key=off.get)
            moved = [j for j in moved if j[0] == worst] + [j for j in moved if j[0] != worst]
        return moved[:joints]

    def figure(self, *, joints: int = 4):
        """Native (solid) vs converted (dashed) angles of :meth:`plotted_joints`, one panel per
        condition, one legend beside them; returns the matplotlib Figure."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from hill_mj.outputs.layout import ANGLE_RESOLUTION_DEG, noise_floor

        moved = self.plotted_joints(joints)
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=False)
        for ax, c in zip(axes, CONDITIONS):
            nat, hil = self.native[c], self.hill[c]
            for k, (n, adr) in enumerate(moved):
                color = f"C{k}"
                ax.plot(nat.time_s, np.degrees(nat.qpos[:, adr]), color=color, lw=1.6, label=f"{n} native")
                ax.plot(hil.time_s, np.degrees(hil.qpos[:, adr]), color=color, lw=1.2, ls="--", label=f"{n} converted")
            ax.set_xlabel("time [s]")
            ax.set_ylabel("joint angle [deg]")
            frac = self.max_joint_difference_of_range(c)
            ax.set_title(f"{c} excitation: max joint diff {100 * frac:.2g} % of range", fontsize=10)
            ax.grid(alpha=0.3)
            noise_floor(ax, min_span=ANGLE_RESOLUTION_DEG)
        handles, labels = axes[1].get_legend_handles_labels()
        strain = "default" if self.tendon_strain is None else f"{self.tendon_strain:g}"
        fig.suptitle(f"{self.name}: {len(self.converted)}/{len(self.muscles)} muscles converted ({self.curves} curves, "
                     f"tendon strain {strain}), dt {self.timestep_s * 1e3:g} ms", fontsize=11)
        fig.tight_layout()
        # Beside the right panel, after the layout (which would otherwise squeeze the panels for it).
        fig.legend(handles, labels, loc="center left", bbox_to_anchor=(0.995, 0.5), fontsize=8, frameon=False)
        return fig

    def plot(self, path: str | Path, *, joints: int = 4) -> Path:
        """:meth:`figure` saved to ``path``."""
        from hill_mj.outputs.plots import save_figure

        return save_figure(self.figure(joints=joints), path, dpi=110)


def _run(model: mujoco.MjModel, ids: np.ndarray, F0: np.ndarray, u: np.ndarray | None, steps: int) -> Run:
    d = mujoco.MjData(model)
    qpos = np.empty((steps, model.nq))
    forces = np.empty((steps, len(ids)))
    t = np.empty(steps)
    for k in range(steps):
        d.ctrl[ids] = 0.0 if u is None else u[k]
        mujoco.mj_step(model, d)
        qpos[k] = d.qpos
        forces[k] = -d.actuator_force[ids] / F0
        t[k] = d.time
    finite = bool(np.all(np.isfinite(qpos)) and np.all(np.isfinite(forces)) and np.all(np.isfinite(d.act)))
    return Run(t, qpos, forces, finite, int(d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number))


def _time_steps(model: mujoco.MjModel, ids: np.ndarray, u: np.ndarray) -> float:
    d = mujoco.MjData(model)
    start = time.perf_counter()
    for k in range(len(u)):
        d.ctrl[ids] = u[k]
        mujoco.mj_step(model, d)
    return (time.perf_counter() - start) / len(u)


def _joints(model: mujoco.MjModel) -> list[tuple[str, str, float | None, int]]:
    out = []
    for j in range(model.njnt):
        kind = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide"}.get(int(model.jnt_type[j]))
        if kind is None:
            continue
        lo, hi = model.jnt_range[j]
        rng = float(hi - lo) if model.jnt_limited[j] and hi > lo else None
        out.append((model.joint(j).name or f"joint{j}", kind, rng, int(model.jnt_qposadr[j])))
    return out


def compare(source: str | Path | mujoco.MjSpec, *, name: str | None = None, fiber: str = "edl",
            tendon_strain: float | None = None, curves: str = DEFAULT_CURVES, seconds: float = 1.0, seed: int = 0,
            hold_s: float = 0.05, max_excitation: float = 0.5, repeats: int = 5, timing_steps: int = 500,
            skip_unconvertible: bool = True) -> Comparison:
    """Convert ``source`` (an MJCF path or an MjSpec, left unchanged) and compare it with the native
    model, as the module docstring says. Conversion warnings are collected, not shown."""
    if isinstance(source, mujoco.MjSpec):
        native_spec, hill_spec = source.copy(), source.copy()
        name = name or (source.modelname or "model")
    else:
        native_spec, hill_spec = mujoco.MjSpec.from_file(str(source)), mujoco.MjSpec.from_file(str(source))
        name = name or Path(source).stem
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        conversion = convert_muscles(hill_spec, fiber=fiber, tendon_strain=tendon_strain, curves=curves,
                                     skip_unconvertible=skip_unconvertible)
    native, hill = native_spec.compile(), hill_spec.compile()
    table = mujoco_muscles(native)
    names = list(table)
    ids = np.array([table[n]["id"] for n in names], dtype=int)
    F0 = np.array([table[n]["max_force_N"] for n in names])
    steps = max(1, int(round(seconds / native.opt.timestep)))
    u = excitation_sequence(steps, native.opt.timestep, len(names), seed=seed, hold_s=hold_s,
                            max_excitation=max_excitation)
    runs_native, runs_hill = {}, {}
    with installed():
        for c in CONDITIONS:
            uc = None if c == "zero" else u
            runs_native[c] = _run(native, ids, F0, uc, steps)
            runs_hill[c] = _run(hill, ids, F0, uc, steps)
        ut = u[:timing_steps] if len(u) >= timing_steps else np.resize(u, (timing_steps, len(names)))
        _time_steps(native, ids, ut[:50])
        _time_steps(hill, ids, ut[:50])
        tn, th = [], []
        for _ in range(repeats):
            tn.append(_time_steps(native, ids, ut))
            th.append(_time_steps(hill, ids, ut))
    ratio = statistics.median(h / n for h, n in zip(th, tn))
    return Comparison(
        name=name, timestep_s=float(native.opt.timestep), muscles=names, converted=[a.name for a in conversion],
        skipped=conversion.skipped, fallbacks=conversion.fallbacks, time_step_problems=conversion.time_step_problems,
        curves=conversion.curves, tendon_strain=tendon_strain, joints=_joints(native), native=runs_native,
        hill=runs_hill, step_ratio=float(ratio), native_step_s=statistics.median(tn), hill_step_s=statistics.median(th),
    )
