"""OpenSim against MuJoCo + hill_mj, side by side: the same muscles on the same MTU trajectories.

    python benchmarks/opensim.py [--muscles 1 10 100] [--seconds 0.5] [--excitation 0.5]

Needs the ``opensim`` package (``pip install -e ".[opensim]"``); without it the script says so and
exits 0. For N = 1, 10, 100: N DeGrooteFregly2016Muscles (F0 1000 N, L_opt 0.1 m, tendon slack
0.2 m, OpenSim's default curves, pennation 0, ``ignore_activation_dynamics``: activation =
excitation, held at ``--excitation``), each between the ground and its own body on a SliderJoint
whose coordinate is prescribed, a sinusoid of 0.05 L_opt at 2 Hz around a fibre of 1.0 L_opt, each
muscle with its own phase. Built with the opensim API and saved as .osim; hill_mj reads that file
with ``hill_mj.from_osim`` onto a MuJoCo model of N sliders whose tendon lengths are set to the same
L(t) every step (the ``tests/test_opensim_forward.py`` rig), both started in equilibrium
(``equilibrateMuscles`` / ``hill_mj.equilibrate(moving=True)``).

Timed, in one run (OpenSim's runs and hill_mj's alternate per N):

* OpenSim's Manager with its default integrator (RungeKuttaMerson) at its default accuracy and at
  1e-5, integrating to each 10 ms of a recording grid; the reference is the same at 1e-9.
* MuJoCo + hill_mj (compiled engine, backward-Euler update) at 1 ms and 0.1 ms steps; "per
  muscle-step" is the step time beyond the same loop over the same sliders without muscles, per
  muscle. The loop is Python (it imposes the MTU lengths: one numpy assignment per step), as the
  OpenSim runs are driven from Python too.

Accuracy: the largest |tendon force - reference| over the grid, in F0. hill_mj's is given twice: against
its own model's converged run (dt 10 µs; the integration error alone) and against OpenSim's reference
(that plus the model difference: none with De Groote's tendon, from_osim's default here, see
"From OpenSim" in README). Wall times are one run on whatever else the machine is doing; the ratios
are what to read.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

import hill_mj
from hill_mj.engine import fast
from hill_mj.limbs.osim import from_osim

F0_N, L_OPT_M, SLACK_M, E_T = 1000.0, 0.1, 0.2, 0.049
L_MID_M = 1.03 * SLACK_M + 1.0 * L_OPT_M  # MTU length around which each sinusoid swings, m
AMP_M, HZ = 0.05 * L_OPT_M, 2.0
RECORD_S = 0.01
REFERENCE_ACCURACY = 1e-9


def phases(n: int) -> np.ndarray:
    return 2.0 * math.pi * np.arange(n) / max(n, 1)


def mtu_lengths_m(t: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The N MTU lengths (m) and their rates (m/s) at time t."""
    w = 2.0 * math.pi * HZ
    p = phases(n)
    return L_MID_M + AMP_M * np.sin(w * t + p), AMP_M * w * np.cos(w * t + p)


def opensim_model(osim, n: int, excitation: float, path: Path):
    """N DeGroote muscles on prescribed sliders, saved to ``path``; returns the model."""
    model = osim.Model()
    controller = osim.PrescribedController()
    controller.setName("u")
    for i, p in enumerate(phases(n)):
        body = osim.Body(f"b{i}", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
        model.addBody(body)
        joint = osim.SliderJoint(f"q{i}", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0),
                                 osim.Vec3(0))
        coordinate = joint.updCoordinate()
        length = osim.Sine(AMP_M, 2.0 * math.pi * HZ, float(p), L_MID_M)
        coordinate.set_default_value(length.calcValue(osim.Vector(1, 0.0)))
        coordinate.setPrescribedFunction(length)
        coordinate.set_prescribed(True)
        model.addJoint(joint)
        muscle = osim.DeGrooteFregly2016Muscle()
        muscle.setName(f"m{i}")
        muscle.set_max_isometric_force(F0_N)
        muscle.set_optimal_fiber_length(L_OPT_M)
        muscle.set_tendon_slack_length(SLACK_M)
        muscle.set_tendon_strain_at_one_norm_force(E_T)
        muscle.set_pennation_angle_at_optimal(0.0)
        muscle.set_ignore_activation_dynamics(True)
        muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
        muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
        model.addForce(muscle)
        controller.addActuator(muscle)
        controller.prescribeControlForActuator(f"m{i}", osim.Constant(excitation))
    model.addController(controller)
    model.finalizeConnections()
    model.printToXML(str(path))
    return model


def opensim_run(osim, model, n: int, seconds: float, accuracy: float | None) -> tuple[np.ndarray, float, int]:
    """OpenSim's forward run: (tendon forces N, grid x N), wall seconds of the integration, integrator
    steps taken (the rows of the Manager's state storage: the initial state, then one per step; at
    least one per grid interval)."""
    state = model.initSystem()
    model.equilibrateMuscles(state)
    muscles = [osim.DeGrooteFregly2016Muscle.safeDownCast(model.getMuscles().get(i)) for i in range(n)]
    manager = osim.Manager(model)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    if accuracy is not None:
        manager.setIntegratorAccuracy(accuracy)
    manager.initialize(state)
    grid = np.arange(0.0, seconds + 1e-9, RECORD_S)
    rows, wall = [], 0.0
    for t in grid:
        if t > 0.0:
            start = time.perf_counter()
            state = manager.integrate(float(t))
            wall += time.perf_counter() - start
        model.realizeDynamics(state)
        rows.append([mu.getTendonForce(state) for mu in muscles])
    return np.array(rows), wall, manager.getStateStorage().getSize() - 1  # a row per step, and the start


MJCF_BODY = """<body name="b{i}"><joint name="q{i}" type="slide" axis="1 0 0" ref="{ref}" armature="1e9"/>
  <geom size="0.01" mass="0.001" contype="0" conaffinity="0"/></body>"""
MJCF = """<mujoco><option timestep="{dt}" gravity="0 0 0"/><worldbody>{bodies}</worldbody>
  <tendon>{tendons}</tendon></mujoco>"""


def mujoco_spec(n: int, dt: float) -> mujoco.MjSpec:
    ref = mtu_lengths_m(0.0, n)[0]
    bodies = "".join(MJCF_BODY.format(i=i, ref=repr(float(ref[i]))) for i in range(n))
    tendons = "".join(f'<fixed name="m{i}"><joint joint="q{i}" coef="1"/></fixed>' for i in range(n))
    return mujoco.MjSpec.from_string(MJCF.format(dt=dt, bodies=bodies, tendons=tendons))


def hill_run(path: Path | None, n: int, dt: float, seconds: float, excitation: float) -> tuple[np.ndarray, float]:
    """MuJoCo + hill_mj (or, with ``path`` None, the same sliders without muscles): (tendon forces N on
    the grid, grid x N), wall seconds of the stepping loop."""
    spec = mujoco_spec(n, dt)
    if path is not None:
        from_osim(path, spec)
    m = spec.compile()
    d = mujoco.MjData(m)
    muscles = [hill_mj.muscle(m, f"m{i}") for i in range(n)] if path is not None else []
    ids = [mu.actuator for mu in muscles]
    d.qpos[:], d.qvel[:] = mtu_lengths_m(0.0, n)
    if muscles:
        d.ctrl[ids] = excitation
        hill_mj.equilibrate(m, d, moving=True)
    steps = round(seconds / dt)
    every = round(RECORD_S / dt)
    lengths = np.array([mtu_lengths_m(k * dt, n) for k in range(steps + 1)])  # (steps + 1) x 2 x N
    # The SE force of the state (the CE state s in act, the MTU length L): the muscle's own tendon
    # (Muscle.tendon_stress: De Groote's curve, from_osim's default here, or the line) at the SE stretch
    # L/X - L_ref + s (MuJoCo's own force reads act + dt act_dot, the step ahead).
    s_index = np.array([mu.ce_adr for mu in muscles], dtype=int)

    def tendon_forces_N() -> np.ndarray:
        return np.array([mu.tendon_stress(L / mu.length_scale_m - mu.length_ref_L0 + d.act[j]) * mu.force_scale_N
                         for mu, L, j in zip(muscles, lengths_now, s_index)])

    rows, wall = [], 0.0
    with hill_mj.installed():
        for k in range(steps + 1):
            if k % every == 0:
                lengths_now = lengths[k, 0]
                rows.append(tendon_forces_N() if muscles else [])
            if k == steps:
                break
            start = time.perf_counter()
            d.qpos[:] = lengths[k, 0]
            d.qvel[:] = lengths[k, 1]
            mujoco.mj_step(m, d)
            wall += time.perf_counter() - start
    return np.array(rows), wall


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--muscles", type=int, nargs="+", default=[1, 10, 100])
    parser.add_argument("--seconds", type=float, default=0.5, help="simulated time per run, s")
    parser.add_argument("--excitation", type=float, default=0.5)
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of each, interleaved; the median is shown")
    args = parser.parse_args(argv)
    # This file is called opensim.py (the name for it), and Python puts its folder first on
    # sys.path: import the opensim package, not this script.
    here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here]
    sys.modules.pop("opensim", None)
    try:
        import opensim as osim
    except ImportError:
        print("benchmarks/opensim.py needs the opensim package: pip install -e \".[opensim]\"")
        return 0
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    print(f"opensim {osim.__version__}, mujoco {mujoco.__version__}, hill_mj engine {'compiled' if fast.available() else 'python'}; "
          f"{args.seconds:g} s simulated, excitation {args.excitation:g}, sinusoid {AMP_M / L_OPT_M:g} L_opt at {HZ:g} Hz")
    header = (f"{'N':>4} {'run':<26} {'steps':>7} {'wall s':>8} {'µs / sim s / muscle':>20} {'µs / muscle-step':>17} "
              f"{'max |dF| F0':>12} {'vs OpenSim ref':>15}")
    print(header)
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.muscles:
            path = Path(tmp) / f"sliders{n}.osim"
            model = opensim_model(osim, n, args.excitation, path)
            reference, _, _ = opensim_run(osim, model, n, args.seconds, REFERENCE_ACCURACY)
            own, _ = hill_run(path, n, 1e-5, args.seconds, args.excitation)
            runs = {}  # label -> (forces, [wall s], steps, [bare wall s])
            for _ in range(args.repeats):  # interleaved
                for label, accuracy in (("OpenSim, default accuracy", None), ("OpenSim, accuracy 1e-5", 1e-5)):
                    forces, wall, steps = opensim_run(osim, model, n, args.seconds, accuracy)
                    runs.setdefault(label, (forces, [], steps, []))[1].append(wall)
                for dt in (1e-3, 1e-4):
                    label = f"hill_mj, dt {dt * 1e3:g} ms"
                    _, bare = hill_run(None, n, dt, args.seconds, args.excitation)
                    forces, wall = hill_run(path, n, dt, args.seconds, args.excitation)
                    entry = runs.setdefault(label, (forces, [], round(args.seconds / dt), []))
                    entry[1].append(wall)
                    entry[3].append(bare)
            rows = []
            for label, (forces, walls, steps, bares) in runs.items():
                wall = statistics.median(walls)
                if bares:  # hill_mj: the muscles' share of the step, and errors against both references
                    extra = statistics.median(w - b for w, b in zip(walls, bares))
                    rows.append((label, steps, wall, extra / (steps * n), f"{np.max(np.abs(forces - own)) / F0_N:12.2e}",
                                 f"{np.max(np.abs(forces - reference)) / F0_N:15.2e}"))
                else:
                    rows.append((label, steps, wall, wall / (steps * n),
                                 f"{np.max(np.abs(forces - reference)) / F0_N:12.2e}", ""))
            for label, steps, wall, per_step, err, err_os in rows:
                print(f"{n:>4} {label:<26} {steps:>7} {wall:>8.3f} {wall / args.seconds / n * 1e6:>20.1f} "
                      f"{per_step * 1e6:>17.3f} {err} {err_os}")
    print("max |dF|: against OpenSim's run at accuracy 1e-9 for OpenSim's rows, against hill_mj's own run at "
          "dt 10 µs for hill_mj's (its integration error); 'vs OpenSim ref': hill_mj against OpenSim's reference "
          "(integration error, De Groote's tendon on both sides).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
