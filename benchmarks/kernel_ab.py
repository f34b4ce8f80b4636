"""Two builds of the compiled Hill update timed against each other inside one converted model, interleaved
with the native model in one run: what a change of hill_mj/engine/_kernel.c costs or saves.

    python benchmarks/kernel_ab.py MODEL.xml [--base REV] [--steps 600] [--pairs 21]

Builds hill_mj/engine/_kernel.c as it is at git revision REV (default HEAD) and as it is in the working
tree, with setup.py's compiler flags, into a temporary directory; converts MODEL.xml with the defaults
(hill_mj.convert_muscles); then, pair after pair, steps the converted model with the REV kernel, the native
model, the converted model with the working kernel, and the converted model with the working kernel and
the per-step health check off (on_fault="ignore"), each from the initial state under the same random 0-0.5
excitations. Prints the medians of converted / native for each, the median of the paired differences
(working - REV, and the health check's share), and whether the two kernels' runs ended in bit-identical
states (a layout change should; a change of the arithmetic need not).

Separate runs of the same code scatter by about +-0.03 on a shared machine; the paired difference of two
kernels in one run scatters by about +-0.003 (MyoTorso, 21 pairs of 600 steps).
"""

from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np

import hill_mj
from hill_mj.engine import plugin
from hill_mj.limbs.compare import excitation_sequence
from hill_mj.limbs.convert import convert_muscles

ROOT = Path(__file__).resolve().parents[1]
KERNEL = "hill_mj/engine/_kernel.c"
FLAGS = ["-O2", "-ffp-contract=off", "-fPIC", "-shared"]  # setup.py's extra_compile_args, as a shared library


def build(source: str, out: Path) -> ctypes.CDLL:
    """Compile the kernel's source text into the shared library ``out`` and load it."""
    c = out.with_suffix(".c")
    c.write_text(source)
    cc = (sysconfig.get_config_var("CC") or "cc").split()
    includes = [sysconfig.get_paths()["include"], os.path.join(os.path.dirname(mujoco.__file__), "include")]
    cmd = cc + FLAGS + [f"-I{p}" for p in includes] + [str(c), "-o", str(out), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"kernel_ab: compiling {c.name} failed:\n{done.stderr}")
    return ctypes.CDLL(str(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", metavar="MODEL.xml")
    parser.add_argument("--base", default="HEAD", metavar="REV", help="git revision of the other kernel (default HEAD)")
    parser.add_argument("--steps", type=int, default=600, help="steps per timed run (default 600)")
    parser.add_argument("--pairs", type=int, default=21, help="interleaved repetitions (default 21)")
    args = parser.parse_args()
    if args.steps < 1 or args.pairs < 1:
        raise SystemExit(f"kernel_ab: --steps = {args.steps}, --pairs = {args.pairs}: both must be at least 1")
    if shutil.which("git") is None:
        raise SystemExit("kernel_ab: needs git to read the kernel at --base")
    shown = subprocess.run(["git", "-C", str(ROOT), "show", f"{args.base}:{KERNEL}"], capture_output=True, text=True)
    if shown.returncode != 0:
        raise SystemExit(f"kernel_ab: --base = {args.base!r}: git cannot show {KERNEL} there ({shown.stderr.strip()})")
    try:
        native = mujoco.MjModel.from_xml_path(args.model)
        spec = mujoco.MjSpec.from_file(args.model)
    except Exception as error:  # MuJoCo's own message names the file and the problem
        raise SystemExit(f"kernel_ab: cannot read {args.model}: {error}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        convert_muscles(spec)
    conv = spec.compile()
    ids = np.array([i for i in range(native.nu) if native.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_MUSCLE])
    u = excitation_sequence(args.steps, native.opt.timestep, len(ids))

    with tempfile.TemporaryDirectory() as tmp:
        base = build(shown.stdout, Path(tmp) / "kernel_base.so")
        work = build((ROOT / KERNEL).read_text(), Path(tmp) / "kernel_work.so")

        def run(m: mujoco.MjModel) -> tuple[float, mujoco.MjData]:
            d = mujoco.MjData(m)
            start = time.perf_counter()
            for k in range(args.steps):
                d.ctrl[ids] = u[k]
                mujoco.mj_step(m, d)
            return time.perf_counter() - start, d

        def use(lib: ctypes.CDLL) -> None:
            mujoco.set_mjcb_act_dyn(lib.hill_mj_act_dyn)
            plugin.set_update_installed(plugin.act_dyn_address())

        ratios = {"base": [], "work": [], "work, no health check": []}
        with hill_mj.installed():
            ours = mujoco.get_mjcb_act_dyn()
            try:
                for p in range(args.pairs + 1):  # the first pair warms up
                    use(base)
                    t_base, d_base = run(conv)
                    t_native, _ = run(native)
                    use(work)
                    t_work, d_work = run(conv)
                    plugin.set_on_fault("ignore")
                    t_quiet, _ = run(conv)
                    plugin.set_on_fault("warn")
                    if p == 0:
                        same = all(np.array_equal(getattr(d_base, f), getattr(d_work, f)) for f in ("qpos", "qvel", "act"))
                        continue
                    for key, t in (("base", t_base), ("work", t_work), ("work, no health check", t_quiet)):
                        ratios[key].append(t / t_native)
            finally:
                plugin.set_on_fault("warn")
                mujoco.set_mjcb_act_dyn(ours)
                plugin.set_update_installed(plugin.act_dyn_address())
    r = {k: np.array(v) for k, v in ratios.items()}
    print(f"{Path(args.model).name}: {len(ids)} muscles, dt = {native.opt.timestep * 1e3:g} ms, mujoco {mujoco.__version__}, "
          f"{args.pairs} interleaved pairs of {args.steps} steps")
    for key, v in r.items():
        kernel = f"{args.base} kernel" if key == "base" else f"working kernel{key[4:]}"
        print(f"  converted / native, {kernel:<40} {statistics.median(v):.4f}")
    print(f"  working - {args.base}: {statistics.median(r['work'] - r['base']):+.4f}   "
          f"health check: {statistics.median(r['work'] - r['work, no health check']):+.4f}   "
          f"bit-identical runs: {'yes' if same else 'no'}")


if __name__ == "__main__":
    sys.exit(main())
