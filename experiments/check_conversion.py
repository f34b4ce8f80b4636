"""Check a conversion of a model with MuJoCo muscles to hill_mj (hill_mj.limbs.compare).

    python experiments/check_conversion.py MODEL.xml [MODEL2.xml ...] [--tendon-strain 0.001]
        [--curves mujoco|hill] [--seconds 1] [--seed 0] [--out DIR]

For each model: muscles converted / skipped (with reasons) / converted with a fallback, the max muscle
force / F0, chatter (max over muscles of the number of step-to-step force reversals larger than 0.05 F0)
and the largest step-to-step force change / F0, NaN, the max joint difference native vs converted as a
fraction of each joint's range, and the step cost converted / native, at the model's own time step, at
zero and at random 0-0.5 excitations (held 50 ms). Writes DIR/<model>_summary.csv,
DIR/<model>_joints.csv and DIR/<model>_joints.png (native vs converted angles of the joints that move
most). Exit code 2 with a message for a model that cannot be read or converted.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hill_mj.limbs.compare import CONDITIONS, compare
from hill_mj.limbs.convert import CURVES, DEFAULT_CURVES
from hill_mj.engine.model import ModelError
from hill_mj.physics.params import ParameterError


def report(c, out=sys.stdout) -> None:
    strain = "default" if c.tendon_strain is None else f"{c.tendon_strain:g}"
    out.write(f"{c.name}: {len(c.muscles)} muscles, dt {c.timestep_s * 1e3:g} ms, {c.curves} curves, tendon strain "
              f"{strain}: converted {len(c.converted)} ({len(c.fallbacks)} with a fallback), skipped {len(c.skipped)}\n")
    for n, why in c.skipped.items():
        out.write(f"  skipped {n}: {why}\n")
    if c.time_step_problems:
        out.write(f"  time-step check: {len(c.time_step_problems)} muscle(s) flagged, "
                  f"{sum('diverge' in p for p in c.time_step_problems)} as diverging\n")
    no_range = [n for n, _, r, _ in c.joints if r is None]
    if no_range:
        out.write(f"  joints without a range (absolute differences only): {', '.join(no_range)}\n")
    out.write(f"  {'condition':<9} {'model':<10} {'max F/F0':>9} {'chatter':>8} {'max dF/F0':>10} {'finite':>7} "
              f"{'badqacc':>8} {'max joint diff % range':>23}\n")
    for cond in CONDITIONS:
        for which, run in (("native", c.native[cond]), ("converted", c.hill[cond])):
            diff = f"{100 * c.max_joint_difference_of_range(cond):.3g}" if which == "converted" else ""
            out.write(f"  {cond:<9} {which:<10} {run.max_force_F0:9.3g} {run.chatter:8d} {run.max_step_change_F0:10.3g} "
                      f"{str(run.finite):>7} {run.bad_qacc_warnings:8d} {diff:>23}\n")
        ranged = [(d / r, n) for n, _, r, d in c.joint_differences(cond) if r]
        if ranged:
            worst = max(ranged)
            out.write(f"  {cond}: joint furthest off: {worst[1]} ({100 * worst[0]:.3g} % of its range)\n")
        else:
            out.write(f"  {cond}: no hinge or slide joint with a range to compare\n")
    out.write(f"  step cost converted / native: {c.step_ratio:.3f} ({c.hill_step_s * 1e6:.1f} vs "
              f"{c.native_step_s * 1e6:.1f} µs/step, median of interleaved repeats)\n")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("models", nargs="+", metavar="MODEL.xml")
    parser.add_argument("--tendon-strain", type=float, default=None, metavar="STRAIN",
                        help="tendon strain at F0 (default: hill_mj's, 0.04; 0: a rigid tendon, MuJoCo's own muscle plus heat)")
    parser.add_argument("--curves", choices=CURVES, default=DEFAULT_CURVES)
    parser.add_argument("--fiber", default="edl")
    parser.add_argument("--seconds", type=float, default=1.0, metavar="S", help="run length, s (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=5, help="timing repeats (default: %(default)s)")
    parser.add_argument("--out", default=None, metavar="DIR", help="write CSVs and a figure per model here")
    args = parser.parse_args(argv)
    if not args.seconds > 0:
        parser.error(f"--seconds = {args.seconds!r}: must be positive")
    out_dir = Path(args.out) if args.out else None
    if out_dir:
        out_dir.mkdir(parents=True, exist_ok=True)
    code = 0
    for path in args.models:
        try:
            c = compare(path, fiber=args.fiber, tendon_strain=args.tendon_strain, curves=args.curves,
                        seconds=args.seconds, seed=args.seed, repeats=args.repeats)
        except (ModelError, ParameterError, ValueError, OSError) as exc:
            sys.stderr.write(f"check_conversion: {path}: error: {exc}\n")
            code = 2
            continue
        report(c)
        if out_dir:
            stem = c.name + ("" if args.tendon_strain is None else f"_strain{args.tendon_strain:g}")
            for p in (c.write_csv(out_dir / f"{stem}_summary.csv"), c.write_joint_csv(out_dir / f"{stem}_joints.csv"),
                      c.plot(out_dir / f"{stem}_joints.png")):
                print(f"  wrote {p}")
    return code


if __name__ == "__main__":
    sys.exit(main())
