"""A real model: the planar walker (models/leg.xml: 20 muscles on spatial tendons, two wrapping,
floor contacts, two position servos and a motor) with MuJoCo's own muscles against the same walker
converted to hill_mj, stepped with the same excitations, in one run, interleaved, median over
repetitions.

    python benchmarks/real_model.py [--steps 3000] [--repeats 11] [--integrator implicitfast]

Prints each model's step time, the ratio hill_mj / native, the added cost per muscle-step, and how
much of the run had contacts (so that the comparison includes the constraint solver's work).
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

import hill_mj
from hill_mj import fast
from hill_mj.model import INTEGRATORS
from hill_mj.models import leg


def excitations(steps: int, dt: float, n: int) -> np.ndarray:
    """Smooth travelling waves in [0, 1], one phase per muscle (steps x n)."""
    t = np.arange(steps)[:, None] * dt
    return 0.5 + 0.5 * np.sin(2 * np.pi * (1.5 * t + np.arange(n)[None, :] / n))


def run(m: mujoco.MjModel, u: np.ndarray, ids: list[int]) -> tuple[float, float]:
    """Seconds per step over the excitation sequence from the initial state, and the share of steps
    with contacts."""
    d = mujoco.MjData(m)
    contact = 0
    start = time.perf_counter()
    for k in range(len(u)):
        d.ctrl[ids] = u[k]
        mujoco.mj_step(m, d)
        contact += d.ncon > 0
    seconds = (time.perf_counter() - start) / len(u)
    if not np.all(np.isfinite(d.qpos)):
        raise RuntimeError("the simulation diverged")
    return seconds, contact / len(u)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=11)
    parser.add_argument("--integrator", choices=sorted(INTEGRATORS), default="implicitfast")
    args = parser.parse_args()
    models = {}
    for name, spec in (("native", leg.native_spec()), ("hill_mj", leg.hill_spec())):
        spec.option.integrator = INTEGRATORS[args.integrator]
        m = spec.compile()
        models[name] = (m, [m.actuator(n).id for n in leg.MUSCLES])
    u = excitations(args.steps, models["native"][0].opt.timestep, len(leg.MUSCLES))
    times = {name: [] for name in models}
    contact = {}
    engine = "compiled" if fast.available() else "python"
    with hill_mj.installed(engine):
        for name, (m, ids) in models.items():  # warm up
            run(m, u[:200], ids)
        for _ in range(args.repeats):
            for name, (m, ids) in models.items():
                seconds, contact[name] = run(m, u, ids)
                times[name].append(seconds)
    native, hill = np.array(times["native"]), np.array(times["hill_mj"])
    m = models["hill_mj"][0]
    print(f"mujoco {mujoco.__version__}, walker with {len(leg.MUSCLES)} muscles, nv = {m.nv}, nu = {m.nu}, "
          f"{args.integrator}, dt = {m.opt.timestep * 1e3:g} ms, {args.steps} steps x {args.repeats} repeats, "
          f"hill_mj engine: {engine}")
    for name in models:
        print(f"  {name:8s} {statistics.median(times[name]) * 1e6:8.2f} µs/step   steps with contacts: "
              f"{contact[name]:.0%}")
    print(f"  hill_mj / native: {statistics.median(hill / native):.3f}x   added cost per muscle-step: "
          f"{statistics.median((hill - native) / len(leg.MUSCLES)) * 1e9:.1f} ns")


if __name__ == "__main__":
    main()
