"""Many worlds at once: native MuJoCo muscles against hill_mj's, CPU ``mujoco.rollout`` against MuJoCo Warp.

    python benchmarks/batch.py                        # 1, 64, 1024 worlds, 50 steps each
    python benchmarks/batch.py --worlds 1 64 1024 8192 --steps 50

Two models, each with MuJoCo's own muscles (native) and with hill_mj's (hill): the slider rig
(``benchmarks/step_cost.py``'s, one muscle with activation dynamics, Euler, 1 ms) and the arms
(``models/arms.xml``, 28 muscles, implicitfast, 2 ms; hill: converted with the default curves, MuJoCo's,
backward-Euler update). Every world is excited at 0.5. Engines: CPU MuJoCo's ``rollout`` with one
thread per core (hill_mj's compiled callback), and MuJoCo Warp on Warp's default device (CUDA graph
replay on a GPU), compiled and warmed up before timing. Prints the device, then world-steps per second
and microseconds per world-step for every (model, muscles, engine, worlds), and hill / native per row.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

import hill_mj
from hill_mj.limbs.convert import convert_muscles
from hill_mj.models import realistic

sys.path.insert(0, str(Path(__file__).parent))
from step_cost import rig  # noqa: E402

EXCITATION = 0.5
#: CPU rollouts are short and noisy on a shared machine: the median of this many.
CPU_REPEATS = 5


def models() -> dict[tuple[str, str], mujoco.MjModel]:
    """(model, muscles) -> compiled model."""
    spec = mujoco.MjSpec.from_file(str(realistic.path(realistic.ARMS)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the conversion's notes on its fallbacks
        convert_muscles(spec)
    return {
        ("rig", "native"): rig(1, "native", "euler"),
        ("rig", "hill"): rig(1, "hill-act", "euler"),
        ("arms", "native"): mujoco.MjModel.from_xml_path(str(realistic.path(realistic.ARMS))),
        ("arms", "hill"): spec.compile(),
    }


def cpu_seconds(m: mujoco.MjModel, nworld: int, steps: int) -> float:
    """Wall time of ``steps`` steps of ``nworld`` worlds with mujoco.rollout, one thread per core (median
    of CPU_REPEATS)."""
    nthread = min(os.cpu_count() or 1, nworld)
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, datas[0], state, kind)
    initial = np.tile(state, (nworld, 1))
    control = np.full((nworld, steps, m.nu), EXCITATION)
    times = []
    with hill_mj.installed("compiled"):
        rollout.rollout(m, datas, initial, control[:, :2], nstep=2)  # warm up
        for _ in range(CPU_REPEATS):
            start = time.perf_counter()
            rollout.rollout(m, datas, initial, control, nstep=steps)
            times.append(time.perf_counter() - start)
    return float(np.median(times))


def warp_seconds(m: mujoco.MjModel, nworld: int, steps: int) -> float:
    """Wall time of ``steps`` MuJoCo Warp steps of ``nworld`` worlds (hill_mj's update installed if the
    model has Hill muscles), after compiling and warming up; CUDA graph replay on a GPU."""
    import mujoco_warp as mjw
    import warp as wp

    from hill_mj.engine import warp as hw

    if hill_mj.muscles(m):
        m_w, d_w = hw.put(m, nworld=nworld)
    else:
        m_w, d_w = mjw.put_model(m), mjw.put_data(m, mujoco.MjData(m), nworld=nworld)
    d_w.ctrl.fill_(EXCITATION)
    mjw.step(m_w, d_w)  # compiles on first use
    step = lambda: mjw.step(m_w, d_w)  # noqa: E731
    if wp.get_device().is_cuda:
        with wp.ScopedCapture() as capture:
            mjw.step(m_w, d_w)
        step = lambda: wp.capture_launch(capture.graph)  # noqa: E731
    step()
    wp.synchronize()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    wp.synchronize()
    return time.perf_counter() - start


def device_name() -> str:
    try:
        import warp as wp

        device = wp.get_device()
        warp_name = f"Warp {wp.__version__} on {device.alias} ({device.name})"
    except ImportError:
        warp_name = "Warp not installed (pip install 'hill_mj[warp]')"
    cpu = platform.processor() or platform.machine()
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                   if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"CPU: {cpu}, {os.cpu_count()} cores; {warp_name}; MuJoCo {mujoco.__version__}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", type=int, nargs="+", default=[1, 64, 1024])
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--engines", nargs="+", choices=("cpu", "warp"), default=["cpu", "warp"])
    parser.add_argument("--models", nargs="+", choices=("rig", "arms"), default=["rig", "arms"])
    args = parser.parse_args(argv)
    if any(n < 1 for n in args.worlds) or args.steps < 1:
        parser.error(f"--worlds {args.worlds} and --steps {args.steps} must be positive")
    print(device_name(), flush=True)
    table = models()
    print(f"{'model':5s} {'muscles':7s} {'engine':6s} {'worlds':>6s} {'world-steps/s':>14s} {'us/world-step':>14s} "
          f"{'hill/native':>11s}")
    for name in args.models:
        for engine in args.engines:
            timer = cpu_seconds if engine == "cpu" else warp_seconds
            for n in args.worlds:
                cost = {}
                for kind in ("native", "hill"):
                    seconds = timer(table[(name, kind)], n, args.steps)
                    cost[kind] = seconds / (n * args.steps)
                    ratio = f"{cost['hill'] / cost['native']:11.2f}" if kind == "hill" else ""
                    print(f"{name:5s} {kind:7s} {engine:6s} {n:6d} {1.0 / cost[kind]:14.0f} {cost[kind] * 1e6:14.1f} "
                          f"{ratio}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
