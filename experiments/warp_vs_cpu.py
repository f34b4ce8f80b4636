"""A model with MuJoCo muscles, converted to hill_mj, on MuJoCo Warp against CPU MuJoCo + hill_mj.

    python experiments/warp_vs_cpu.py MODEL.xml [--worlds 64] [--seconds 1] [--compare 4] [--seed 0]

Converts every MuJoCo muscle of MODEL.xml with hill_mj's defaults, puts the model on MuJoCo Warp
with --worlds worlds, each with its own random excitations (uniform 0-0.5, held 50 ms), runs
--seconds at the model's own time step, then runs --compare of those worlds (the first, the second,
the middle and the last, ...) on CPU MuJoCo + hill_mj with the same excitations and prints, per
world, the largest joint difference (rad or m, and as a fraction of the joint's range) and the
largest muscle-force difference / F0. Needs the warp extra (``pip install -e ".[warp]"``).
Exit code 2 with a message for a model that cannot be read, converted or put on the device.
"""

from __future__ import annotations

import argparse
import sys
import warnings

import mujoco
import numpy as np

import hill_mj

HOLD_S = 0.05  # each excitation is held this long, as experiments/check_conversion.py's


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", metavar="MODEL.xml")
    parser.add_argument("--worlds", type=int, default=64, help="worlds on the device (default 64)")
    parser.add_argument("--seconds", type=float, default=1.0, help="run length, s (default 1)")
    parser.add_argument("--compare", type=int, default=4, help="worlds also run on the CPU (default 4)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if not 1 <= args.worlds <= 65536:
        parser.error(f"--worlds {args.worlds}: must be in [1, 65536]")
    if not 0.0 < args.seconds <= 60.0:
        parser.error(f"--seconds {args.seconds:g}: must be in (0, 60]")
    if not 1 <= args.compare <= args.worlds:
        parser.error(f"--compare {args.compare}: must be in [1, --worlds = {args.worlds}]")
    try:
        import mujoco_warp as mjw

        import hill_mj.engine.warp as hw
    except ImportError as exc:
        print(f"warp_vs_cpu: error: {exc}", file=sys.stderr)
        return 2
    hw.wp.config.log_level = hw.wp.LOG_WARNING  # no line per compiled module
    try:
        spec = mujoco.MjSpec.from_file(args.model)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # convert's trial-run notes; this script reports its own figures
            hill_mj.convert_muscles(spec)
        m = spec.compile()
        m_w, d_w = hw.put(m, nworld=args.worlds)
    except (ValueError, OSError, mujoco.FatalError, hill_mj.ModelError) as exc:
        print(f"warp_vs_cpu: {args.model}: error: {exc}", file=sys.stderr)
        return 2
    steps = int(round(args.seconds / m.opt.timestep))
    hold = max(1, int(round(HOLD_S / m.opt.timestep)))
    rng = np.random.default_rng(args.seed)
    # float32 excitations, so that the CPU worlds get exactly what the device got
    ctrl = rng.uniform(0.0, 0.5, (steps // hold + 1, args.worlds, m.nu)).astype(np.float32)
    for k in range(steps):
        if k % hold == 0:
            d_w.ctrl.assign(ctrl[k // hold])
        mjw.step(m_w, d_w)
    q_device = d_w.qpos.numpy().astype(float)
    f_device = hw.forces_N(m, d_w)
    table = hill_mj.muscles(m)
    F0 = np.array([mu.params.P0_mN_mm2 * mu.force_scale_N for mu in table])
    hinge_slide = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    ranged = [j for j in range(m.njnt) if int(m.jnt_type[j]) in hinge_slide
              and m.jnt_limited[j] and m.jnt_range[j, 1] > m.jnt_range[j, 0]]
    worlds = sorted(set(np.linspace(0, args.worlds - 1, args.compare).round().astype(int).tolist()))
    print(f"{args.model}: {len(table)} Hill muscles, {args.worlds} worlds on {hw.wp.get_device()}, "
          f"{steps} steps of {m.opt.timestep * 1e3:g} ms; CPU MuJoCo + hill_mj for worlds {worlds}")
    print(f"  {'world':>5} {'max |dq| [rad or m]':>20} {'max |dq| [% of range]':>22} {'max |dF| [F0]':>14}")
    with hill_mj.installed():
        for w in worlds:
            d = mujoco.MjData(m)
            for k in range(steps):
                if k % hold == 0:
                    d.ctrl[:] = ctrl[k // hold, w]
                mujoco.mj_step(m, d)
            dq = np.abs(q_device[w] - d.qpos)
            of_range = max((dq[m.jnt_qposadr[j]] / (m.jnt_range[j, 1] - m.jnt_range[j, 0]) for j in ranged), default=np.nan)
            dF = np.abs(f_device[w] - np.array([mu.force_N(d) for mu in table])) / F0
            share = "no ranged joint" if np.isnan(of_range) else f"{100 * of_range:.3g}"
            print(f"  {w:5d} {dq.max():20.3g} {share:>22} {dF.max():14.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
