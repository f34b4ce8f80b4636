"""A real model: the planar walker (models/leg.xml: 20 muscles on spatial tendons, two wrapping,
floor contacts, two position servos and a motor) with MuJoCo's own muscles against the same walker
converted to hill_mj, stepped with the same excitations, in one run, interleaved, median over
repetitions.

    python benchmarks/real_model.py [--steps 3000] [--repeats 11] [--integrator implicitfast]
    python benchmarks/real_model.py --models [MODEL.xml ...]

Prints each model's step time, the ratio hill_mj / native, the added cost per muscle-step, and how
much of the run had contacts (so that the comparison includes the constraint solver's work).

With ``--models``: for the models of models/realistic.py, the walker and any MJCF paths given, the
converted / native step ratio at the model's own time step (interleaved, one run, median of the
pairs) beside the stability figures at that step (max muscle force / F0 and chatter, at zero and
random 0-0.5 excitations, hill_mj.limbs.compare): a speed figure counts only where the muscles are stable
(finite, no force above both 2 F0 and 1.05 x the native model's own maximum, chatter within 5 reversals of the
native model's).
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

import hill_mj
from hill_mj.engine import fast
from hill_mj.engine.model import INTEGRATORS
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


#: How many more step-to-step force reversals (> 0.05 F0) than the native model's a stable conversion may have in 1 s.
CHATTER_MARGIN = 5


def models_table(paths: list[str], repeats: int, seconds: float) -> None:
    """Step ratio and stability at each model's own time step."""
    from hill_mj.limbs.compare import compare
    from hill_mj.models import realistic

    paths = paths or [str(realistic.path(n)) for n in realistic.MODELS] + [str(leg.XML_PATH)]
    print(f"mujoco {mujoco.__version__}, hill_mj engine: {'compiled' if fast.available() else 'python'}, "
          f"{seconds:g} s runs, {repeats} interleaved timing repeats")
    print(f"{'model':<28} {'muscles':>7} {'dt ms':>6} {'conv':>5} {'skip':>5} {'ratio':>6} "
          f"{'maxF/F0 zero':>12} {'maxF/F0 rand':>12} {'chatter zero':>12} {'chatter rand':>12} {'finite':>6}")
    for p in paths:
        c = compare(p, seconds=seconds, repeats=repeats)
        z, r = c.hill["zero"], c.hill["random"]
        print(f"{c.name[:28]:<28} {len(c.muscles):>7} {c.timestep_s * 1e3:>6g} {len(c.converted):>5} {len(c.skipped):>5} "
              f"{c.step_ratio:>6.3f} {z.max_force_F0:>12.3g} {r.max_force_F0:>12.3g} {z.chatter:>12d} {r.chatter:>12d} "
              f"{str(z.finite and r.finite):>6}")
        # Stable: finite, no force beyond both 2 F0 and 1.05 x the native model's own maximum (MyoSuite's torso and
        # full-body models rest at up to 5.2 F0 on MuJoCo's passive force, and so do their conversions, moving a
        # little differently), and chatter within CHATTER_MARGIN reversals of the native model's (an unstable update
        # chatters every step: hundreds of reversals a second)
        why = []
        for label, run in (("zero", z), ("random", r)):
            native_run = c.native[label]
            if not run.finite:
                why.append(f"{label}: not finite")
            elif run.max_force_F0 > max(2.0, 1.05 * native_run.max_force_F0):
                why.append(f"{label}: {run.max_force_F0:.3g} F0, above 2 F0 and 1.05 x the native {native_run.max_force_F0:.3g} F0")
            if run.chatter > native_run.chatter + CHATTER_MARGIN:
                why.append(f"{label}: chatter {run.chatter} against the native {native_run.chatter}")
        if why:
            print(f"{'':<28} the step ratio does not count, the converted muscles are not stable at this step: "
                  f"{'; '.join(why)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=11)
    parser.add_argument("--integrator", choices=sorted(INTEGRATORS), default="implicitfast")
    parser.add_argument("--models", nargs="*", default=None, metavar="MODEL.xml",
                        help="the realistic models (or these files): step ratio and stability at their own step")
    parser.add_argument("--seconds", type=float, default=1.0, help="run length for --models, s")
    args = parser.parse_args()
    if args.models is not None:
        models_table(args.models, min(args.repeats, 5), args.seconds)
        return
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
