"""Step cost in instructions, not seconds: a model with MuJoCo muscles against its hill_mj conversion,
counted by valgrind's callgrind, so the figure does not move with the load of the machine.

    python benchmarks/instructions.py MODEL.xml [MODEL2.xml ...] [--steps 500] [--ctrl 0.3] [--with-constraints]

For each model and each variant (native; converted with hill_mj's defaults), two processes run under
``valgrind --tool=callgrind``: one takes 100 warm-up steps, the other the same plus --steps more, with
every excitation at --ctrl; the difference of their instruction totals over --steps is the cost of a
step (start-up, compilation and the conversion's trial run cancel). Both variants replay the same
joint trajectory, the native model's (qpos and qvel set before each step). Constraints (contacts,
joint limits) are off by default: with other muscle forces on the same state the constraint solver
iterates differently (the 6-muscle elbow at a joint limit: 157,000 native against 71,000 converted
instructions a step), which says nothing about the muscles; with them off the ratio is the muscles'
share of an unconstrained step, an upper bound of their share of a constrained one.
``--with-constraints`` keeps them.
Prints instructions per step, the ratio converted / native and the added instructions per
actuator-step. Instructions are not time (a division costs more cycles than an addition, a cache
miss far more), so this complements ``benchmarks/real_model.py``'s interleaved timings rather than
replacing them. Needs valgrind on PATH; each model takes a few minutes.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile

WARMUP_STEPS = 100

#: What each counted process runs: load (and for "converted" convert) MODEL, then step it.
_CHILD = r"""
import sys, warnings
warnings.simplefilter("ignore")
import mujoco, hill_mj
path, which, steps, ctrl, constraints = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), sys.argv[6]
if which == "native":
    m = mujoco.MjModel.from_xml_path(path)
else:
    spec = mujoco.MjSpec.from_file(path)
    hill_mj.convert_muscles(spec)
    m = spec.compile()
if constraints == "off":
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
import numpy as np
with np.load(sys.argv[5]) as states:  # the native model's qpos, qvel before each step, read once
    qpos, qvel = states["qpos"], states["qvel"]
d = mujoco.MjData(m)
d.ctrl[:] = ctrl
with hill_mj.installed():
    for k in range(steps):
        d.qpos[:] = qpos[k]
        d.qvel[:] = qvel[k]
        mujoco.mj_step(m, d)
print(m.nu)
"""


def record(model: str, steps: int, ctrl: float, path: str) -> None:
    """The native model's joint state before each of ``steps`` steps at excitation ``ctrl``, to ``path``."""
    import mujoco
    import numpy as np

    m = mujoco.MjModel.from_xml_path(model)
    d = mujoco.MjData(m)
    d.ctrl[:] = ctrl
    qpos, qvel = np.empty((steps, m.nq)), np.empty((steps, m.nv))
    for k in range(steps):
        qpos[k], qvel[k] = d.qpos, d.qvel
        mujoco.mj_step(m, d)
    np.savez(path, qpos=qpos, qvel=qvel)


def count(model: str, which: str, steps: int, ctrl: float, states: str, constraints: bool) -> tuple[int, int]:
    """(instructions, actuators) of one counted process that takes ``steps`` steps along ``states``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "callgrind.out")
        run = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, "-c",
                              _CHILD, model, which, str(steps), repr(ctrl), states, "on" if constraints else "off"],
                             capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"{model} ({which}): {run.stderr.strip().splitlines()[-1] if run.stderr else 'failed'}")
        total = re.search(r"Collected : (\d+)", run.stderr)
        if total is None:
            raise RuntimeError(f"{model} ({which}): callgrind printed no instruction count")
        return int(total.group(1)), int(run.stdout.split()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("models", nargs="+", metavar="MODEL.xml")
    parser.add_argument("--steps", type=int, default=500, help="counted steps (default 500)")
    parser.add_argument("--ctrl", type=float, default=0.3, help="every excitation, in [0, 1] (default 0.3)")
    parser.add_argument("--with-constraints", action="store_true", help="keep contacts and joint limits")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps {args.steps}: must be at least 1")
    if not 0.0 <= args.ctrl <= 1.0:
        parser.error(f"--ctrl {args.ctrl:g}: must be in [0, 1]")
    if shutil.which("valgrind") is None:
        print("instructions: error: valgrind is not on PATH (Debian: apt install valgrind)", file=sys.stderr)
        return 2
    print(f"{'model':<28} {'actuators':>9} {'native instr/step':>18} {'converted':>12} {'ratio':>7} {'added per actuator-step':>24}")
    for model in args.models:
        try:
            per_step = {}
            with tempfile.TemporaryDirectory() as tmp:
                states = os.path.join(tmp, "states.npz")
                record(model, WARMUP_STEPS + args.steps, args.ctrl, states)
                for which in ("native", "converted"):
                    base, n = count(model, which, WARMUP_STEPS, args.ctrl, states, args.with_constraints)
                    more, _ = count(model, which, WARMUP_STEPS + args.steps, args.ctrl, states, args.with_constraints)
                    per_step[which] = (more - base) / args.steps
        except (RuntimeError, OSError, ValueError) as exc:
            print(f"instructions: error: {exc}", file=sys.stderr)
            return 2
        native, converted = per_step["native"], per_step["converted"]
        print(f"{os.path.basename(model):<28} {n:9d} {native:18,.0f} {converted:12,.0f} {converted / native:7.3f} "
              f"{(converted - native) / n:24,.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
