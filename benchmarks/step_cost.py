"""Cost of an mj_step with hill_mj muscles, as a ratio to a bare mj_step of the same model.

Every variant is the same rig (N slider MTUs, each with its fixed tendon) with a different
actuator on each tendon, all measured in one run, interleaved, median over repetitions:

* bare       a motor with constant ctrl (no callback): the reference
* native     MuJoCo's own <muscle> actuator (rigid tendon, no heat, activation dynamics)
* empty-cb   the motor plus a Python mjcb_control that does nothing: the floor any Python
             callback pays for MuJoCo calling into Python
* hill-py    the Hill muscle (maximal activation) with hill_mj's pure-Python callback (the reference)
* hill-C     the same with hill_mj's compiled callback (the default when it is built)
* hill-C-act the Hill muscle with activation dynamics (excitation 1), compiled: what a converted
             <muscle> costs

    python benchmarks/step_cost.py                 # N = 1, Euler
    python benchmarks/step_cost.py --muscles 1 10 100 1000 --integrator rk4
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco

import hill_mj
from hill_mj.engine import plugin
from hill_mj.engine import fast
from hill_mj.engine.model import INTEGRATORS


def rig(n: int, actuator: str, integrator: str) -> mujoco.MjModel:
    """N copies of the slider MTU, each tendon driven by ``actuator``."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.001
    spec.option.integrator = INTEGRATORS[integrator]
    spec.option.gravity = [0, 0, 0]
    params = hill_mj.HillParams.soleus()
    for i in range(n):
        body = spec.worldbody.add_body(name=f"end{i}", pos=[1, 0.1 * i, 0])
        # A spring keeps the free end near L0 when the muscle pulls.
        body.add_joint(name=f"length{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], ref=1.0,
                       stiffness=1e4, springref=1.0)
        body.add_geom(size=[0.02, 0, 0], mass=1.0)
        tendon = spec.add_tendon(name=f"mtu{i}")
        tendon.wrap_joint(f"length{i}", 1.0)
        if actuator in ("hill", "hill-act"):
            activation = hill_mj.ACTIVATION_PRESETS["edl"] if actuator == "hill-act" else None
            hill_mj.add_muscle(spec, params, name=f"muscle{i}", tendon=f"mtu{i}", activation=activation)
        elif actuator == "native":
            native = spec.add_actuator(name=f"muscle{i}", trntype=mujoco.mjtTrn.mjTRN_TENDON, target=f"mtu{i}",
                                       lengthrange=[0.8, 1.2])
            native.set_to_muscle(
                timeconst=[0.01, 0.04], tausmooth=0.0, range=[0.75, 1.05], force=params.P0_mN_mm2,
                scale=200.0, lmin=0.5, lmax=1.6, vmax=1.5, fpmax=1.3, fvmax=1.2)
        else:
            spec.add_actuator(name=f"motor{i}", trntype=mujoco.mjtTrn.mjTRN_TENDON, target=f"mtu{i}")
    return spec.compile()


def _empty_callback(m, d):
    pass


def seconds_per_step(m: mujoco.MjModel, d: mujoco.MjData, slot: str, callback, steps: int) -> float:
    """Mean wall time of one mj_step with ``callback`` in MuJoCo's ``slot`` ("control" or "act_dyn")."""
    get, set_ = getattr(mujoco, f"get_mjcb_{slot}"), getattr(mujoco, f"set_mjcb_{slot}")
    previous = get()
    set_(callback)
    if slot == "act_dyn":  # tell hill_mj's plugin that this is its update (as hill_mj.install does)
        plugin.set_update_installed(plugin.act_dyn_address())
    try:
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        return (time.perf_counter() - start) / steps
    finally:
        set_(previous)
        plugin.set_update_installed(None)


HILL = ("hill-py", "hill-C", "hill-C-act")


def measure(n: int, integrator: str, steps: int, repeats: int) -> dict[str, float]:
    compiled = fast.kernel().hill_mj_act_dyn if fast.available() else None
    variants = {}
    for name, actuator, slot, callback in (
        ("bare", "motor", "control", None),
        ("native", "native", "control", None),
        ("empty-cb", "motor", "control", _empty_callback),
        ("hill-py", "hill", "act_dyn", hill_mj.act_dyn),
        ("hill-C", "hill", "act_dyn", compiled),
        ("hill-C-act", "hill-act", "act_dyn", compiled),
    ):
        m = rig(n, actuator, integrator)
        d = mujoco.MjData(m)
        d.ctrl[:] = -100.0 if actuator == "motor" else 1.0
        variants[name] = (m, d, slot, callback)
    times = {name: [] for name in variants}
    for name, (m, d, slot, cb) in variants.items():  # warm up, and build hill_mj's cache
        seconds_per_step(m, d, slot, cb, steps // 10)
    for _ in range(repeats):
        for name, (m, d, slot, cb) in variants.items():
            times[name].append(seconds_per_step(m, d, slot, cb, steps))
    bare = times["bare"]
    result = {"bare_us": statistics.median(bare) * 1e6}
    for name, t in times.items():
        result[name] = statistics.median(x / b for x, b in zip(t, bare))
    for name in ("native", *HILL):
        result[f"{name} ns"] = statistics.median((h - b) / n * 1e9 for h, b in zip(times[name], bare))
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--muscles", type=int, nargs="+", default=[1])
    parser.add_argument("--integrator", choices=sorted(INTEGRATORS), default="euler")
    parser.add_argument("--steps", type=int, default=30000)
    parser.add_argument("--repeats", type=int, default=21)
    args = parser.parse_args()
    print(f"mujoco {mujoco.__version__}, integrator {args.integrator}, {args.steps} steps x {args.repeats} repeats, "
          f"median of per-repeat ratios to the bare step")
    if not fast.available():
        print(f"the compiled kernel is not available ({fast.why_unavailable()}); hill-C measures a bare step")
    print("ratios to the bare step; ns = (step - bare step) / N, the added cost per muscle-step")
    print(f"{'N':>5} {'bare µs':>9} {'native':>8} {'empty-cb':>9} {'hill-py':>8} {'hill-C':>8} {'hill-C-act':>11}"
          f" {'native ns':>10} {'py ns':>7} {'C ns':>6} {'C-act ns':>9}")
    for n in args.muscles:
        r = measure(n, args.integrator, max(args.steps // n, 200), args.repeats)
        print(f"{n:>5} {r['bare_us']:>9.3f} {r['native']:>7.3f}x {r['empty-cb']:>8.3f}x {r['hill-py']:>7.3f}x "
              f"{r['hill-C']:>7.3f}x {r['hill-C-act']:>10.3f}x {r['native ns']:>10.1f} {r['hill-py ns']:>7.1f} "
              f"{r['hill-C ns']:>6.1f} {r['hill-C-act ns']:>9.1f}")


if __name__ == "__main__":
    main()
