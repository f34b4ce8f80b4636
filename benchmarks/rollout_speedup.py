"""mujoco.rollout of a many-muscle model with hill_mj's compiled callback: 1 thread against several.

    python benchmarks/rollout_speedup.py [--muscles 100] [--batch 32] [--steps 500]

The compiled kernel keeps no state and finds the muscles in the model itself, so rollout's
threads can all run it at once; a Python callback would serialise them on the GIL.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

import hill_mj
from hill_mj.engine import fast

sys.path.insert(0, str(Path(__file__).parent))
from step_cost import rig  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--muscles", type=int, default=100)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    if not fast.available():
        sys.exit(f"the compiled kernel is not available: {fast.why_unavailable()}")
    m = rig(args.muscles, "hill", "euler")
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d0 = mujoco.MjData(m)
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d0, state, spec)
    initial = np.tile(state, (args.batch, 1))
    initial[:, 1:1 + m.nq] += np.linspace(-0.05, 0.05, args.batch)[:, None]
    threads = sorted({1, os.cpu_count() or 1})
    times = {n: [] for n in threads}
    with hill_mj.installed("compiled"):
        for n in threads:
            datas = [mujoco.MjData(m) for _ in range(n)]
            rollout.rollout(m, datas, initial, nstep=20)  # warm up
            for _ in range(args.repeats):
                start = time.perf_counter()
                rollout.rollout(m, datas, initial, nstep=args.steps)
                times[n].append(time.perf_counter() - start)
    base = statistics.median(times[1])
    print(f"rollout of {args.batch} x {args.steps} steps, {args.muscles} Hill muscles, compiled callback, "
          f"median of {args.repeats}")
    for n in threads:
        t = statistics.median(times[n])
        print(f"  {n} thread(s): {t:.3f} s  speed-up {base / t:.2f}x")


if __name__ == "__main__":
    main()
