"""1,024 force–velocity clamps as one batch on MuJoCo Warp: 16 fibres (a/P0 from 0.1 to 0.6, the EDL's
P0, b and tendon) x 64 shortening velocities (2-90 % of each fibre's Vmax), one world each.

Every world is the slider rig (Euler, 1 ms, the muscle's backward-Euler update) with its own muscle
(``hill_mj.engine.warp.put(..., variants=)``): isometric at the plateau, then shortening at its velocity
until its force has settled (``steps_to_settle``; each world starts so that all end together), so
that its force is the steady P(v) (the update's fixed point is exact: the CE shortens by v dt per
step exactly when v_ce = v). Checked against Hill's closed form
for every world and against CPU MuJoCo + hill_mj for a sample of worlds; writes
``batch_sweep.png`` (the curves, and each world's deviation from the closed form) and
``batch_sweep.csv``.

    python experiments/batch_sweep.py [OUT_DIR] [--quick]      # --quick: 4 fibres x 16 velocities
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import hill_mj  # noqa: E402
from hill_mj.physics import hill  # noqa: E402
from hill_mj._io import OutputError, atomic_open  # noqa: E402
from hill_mj.models import mtu  # noqa: E402
from hill_mj.outputs.plots import save_figure  # noqa: E402

#: The relaxation is followed for this many e-folds of its (linearised) rate: exp(-16) = 1e-7 of the
#: force's remaining gap; the CPU sample and the closed-form check measure what is left.
SETTLE_TIME_CONSTANTS = 16.0
#: Worlds also run on CPU MuJoCo + hill_mj, spread over the batch.
CPU_SAMPLE = 8
EPS32 = float(np.finfo(np.float32).eps)


def fibres(n: int) -> list[hill_mj.HillParams]:
    """``n`` fibres: the EDL with a/P0 from 0.1 to 0.6."""
    edl = hill_mj.HillParams.edl()
    return [edl.replace(a=float(r * edl.P0_mN_mm2)) for r in np.linspace(0.1, 0.6, n)]


def rig(p: hill_mj.HillParams) -> mujoco.MjModel:
    """The slider rig (Euler, 1 ms) with the muscle's backward-Euler update: stable however fast its
    force relaxes (a small a/P0 at a high velocity relaxes within a step, beyond the explicit update)."""
    spec = mujoco.MjSpec.from_file(str(mtu.XML_PATH))
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER  # (mtu.xml: 1 ms)
    hill_mj.add_muscle(spec, p, name=mtu.MUSCLE, tendon=mtu.TENDON, implicit=True)
    return spec.compile()


def steps_to_settle(p: hill_mj.HillParams, v: float, dt: float) -> int:
    """Steps from the isometric plateau to the steady force P(v): the SE unloads from P0 to P(v) at
    the MTU's speed, then the force error shrinks by 1/(1 + r dt) per backward-Euler step, r the
    relaxation rate (hill.relaxation_rate), for SETTLE_TIME_CONSTANTS e-folds."""
    unload_s = (p.P0_mN_mm2 - float(hill.steady_force(p, v))) / (p.alpha_mN_mm2_per_L0 * v)
    rate_dt = float(hill.relaxation_rate(p, v)) * dt
    return int(np.ceil(unload_s / dt) + np.ceil(SETTLE_TIME_CONSTANTS / np.log1p(rate_dt)))


def plateau(p: hill_mj.HillParams) -> float:
    """CE shortening s, L0, at the isometric plateau of the rig at L0 (SE stretched by P0/alpha)."""
    return p.P0_mN_mm2 / p.alpha_mN_mm2_per_L0


def run_warp(models: list[mujoco.MjModel], params: list[hill_mj.HillParams], v: np.ndarray) -> tuple[np.ndarray, int]:
    """Each world's steady force, mN/mm², on MuJoCo Warp, and the number of steps."""
    import mujoco_warp as mjw

    from hill_mj.engine import warp as hw

    m = models[0]
    dt = m.opt.timestep
    m_w, d_w = hw.put(m, nworld=len(models), variants=models)
    mu = hill_mj.muscles(m)[0]
    act = d_w.act.numpy()
    act[:, mu.ce_adr] = [plateau(p) for p in params]
    d_w.act.assign(act)
    settle = np.array([steps_to_settle(p, vk, dt) for p, vk in zip(params, v)])
    total = int(settle.max())
    start = total - settle  # world w shortens over its last settle[w] steps
    qvel = np.zeros((len(models), 1), dtype=np.float32)
    for k in range(total):
        starting = start == k
        if starting.any():
            qvel[starting, 0] = -v[starting]
            d_w.qvel.assign(qvel)  # the armature (1e9) holds it from here
        mjw.step(m_w, d_w)
    mjw.forward(m_w, d_w)
    return hw.forces_N(m, d_w)[:, 0], total  # the rig's force scale is 1: N are mN/mm² here


def run_cpu(model: mujoco.MjModel, p: hill_mj.HillParams, v: float) -> float:
    """The same clamp on CPU MuJoCo + hill_mj (float64), shortening over the same steps."""
    d = mujoco.MjData(model)
    mu = hill_mj.muscles(model)[0]
    d.act[mu.ce_adr] = plateau(p)
    d.qvel[0] = -v
    with hill_mj.installed("compiled"):
        for _ in range(steps_to_settle(p, v, model.opt.timestep)):
            mujoco.mj_step(model, d)
        mujoco.mj_forward(model, d)
    return mu.force(d)


def figure(params, ratio, v_rel, force_rel, closed_rel, sample, cpu_rel, path: Path) -> Path:
    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    colours = plt.cm.viridis((ratio - ratio.min()) / max(np.ptp(ratio), 1e-12))
    for r in np.unique(ratio):
        rows = ratio == r
        c = colours[np.argmax(rows)]
        order = np.argsort(v_rel[rows])
        ax.plot(v_rel[rows][order], closed_rel[rows][order], color=c, lw=1.0)
        ax.plot(v_rel[rows], force_rel[rows], "o", color=c, ms=2.5)
    ax.plot([], [], "k-", lw=1.0, label="Hill's closed form P(v)")
    ax.plot([], [], "ko", ms=2.5, label="MuJoCo Warp, one world per point")
    ax.plot(v_rel[sample], cpu_rel, "x", color="crimson", ms=6, label="CPU MuJoCo + hill_mj (sample)")
    ax.set_xlabel("shortening velocity v / Vmax [1]")
    ax.set_ylabel("steady force P / P0 [1]")
    ax.set_title(f"{len(v_rel)} clamps in one batch, a/P0 {ratio.min():.2f}–{ratio.max():.2f}")
    ax.legend(loc="upper right", fontsize=8)
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(ratio.min(), ratio.max()))
    fig.colorbar(sm, ax=ax, label="a / P0 [1]")
    ax_err.semilogy(v_rel, np.maximum(np.abs(force_rel - closed_rel), 1e-10), ".", ms=3, color="0.3",
                    label="|MuJoCo Warp − closed form|")
    ax_err.semilogy(v_rel[sample], np.maximum(np.abs(force_rel[sample] - cpu_rel), 1e-10), "x", color="crimson",
                    ms=6, label="|MuJoCo Warp − CPU MuJoCo|")
    ax_err.set_xlabel("shortening velocity v / Vmax [1]")
    ax_err.set_ylabel("force difference / P0 [1] (differences of 0 drawn at 1e-10)")
    ax_err.set_title("float32 on the device against float64")
    ax_err.set_ylim(bottom=1e-11)  # room below the data for the legend
    ax_err.legend(loc="lower right", fontsize=8)
    return save_figure(fig, path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", nargs="?", default="results", help="output folder (default: results)")
    parser.add_argument("--quick", action="store_true", help="4 fibres x 16 velocities instead of 16 x 64")
    args = parser.parse_args(argv)
    try:
        import hill_mj.engine.warp  # noqa: F401
    except ImportError as exc:
        print(f"batch_sweep: {exc}", file=sys.stderr)
        return 2
    n_fibres, n_velocities = (4, 16) if args.quick else (16, 64)
    table = fibres(n_fibres)
    compiled = [rig(p) for p in table]
    fraction = np.linspace(0.02, 0.9, n_velocities)
    params = [table[i // n_velocities] for i in range(n_fibres * n_velocities)]
    models = [compiled[i // n_velocities] for i in range(n_fibres * n_velocities)]
    v = np.array([p.Vmax_L0_s * fraction[i % n_velocities] for i, p in enumerate(params)])
    started = time.perf_counter()
    force, steps = run_warp(models, params, v)
    seconds = time.perf_counter() - started
    closed = np.array([float(hill.steady_force(p, vk)) for p, vk in zip(params, v)])
    P0 = np.array([p.P0_mN_mm2 for p in params])
    sample = np.linspace(0, len(params) - 1, CPU_SAMPLE).round().astype(int)
    cpu = np.array([run_cpu(models[i], params[i], v[i]) for i in sample])
    # The float32 bound of tests/test_warp.py's isovelocity test, per world.
    alpha = np.array([p.alpha_mN_mm2_per_L0 for p in params])
    dP_dv = np.array([(p.a_mN_mm2 + c) / (p.b_L0_s + vk) for p, c, vk in zip(params, closed, v)])
    bound = dP_dv * EPS32 / models[0].opt.timestep + 4 * EPS32 * alpha + 1e-5 * P0
    worst = np.max(np.abs(force - closed) / bound)
    if worst > 1.0:  # nothing is written for a batch that did not reproduce the closed form
        print(f"batch_sweep: a world's steady force is off the closed form by {worst:.2f} times the float32 bound",
              file=sys.stderr)
        return 1
    ratio = np.array([p.a_mN_mm2 / p.P0_mN_mm2 for p in params])
    out = Path(args.out)
    try:
        write(out, params, ratio, v, force, closed, sample, cpu)
    except (OSError, OutputError) as exc:
        print(f"batch_sweep: cannot write {out}: {exc}", file=sys.stderr)
        return 2
    print(f"{len(params)} worlds x {steps} steps on MuJoCo Warp in {seconds:.1f} s; steady force against the "
          f"closed form: max {np.max(np.abs(force - closed) / P0):.2e} P0 ({worst:.2f} of the float32 bound); "
          f"against CPU MuJoCo ({len(sample)} worlds): max {np.max(np.abs(force[sample] - cpu) / P0[sample]):.2e} P0")
    print(f"wrote {out / 'batch_sweep.png'} and {out / 'batch_sweep.csv'}")
    return 0


def write(out: Path, params, ratio, v, force, closed, sample, cpu) -> None:
    """batch_sweep.csv and batch_sweep.png in ``out``."""
    P0 = np.array([p.P0_mN_mm2 for p in params])
    out.mkdir(parents=True, exist_ok=True)
    with atomic_open(out / "batch_sweep.csv", "CSV", newline="") as f:
        w = csv.writer(f)
        w.writerow(["a_over_P0", "b_L0_s", "velocity_L0_s", "velocity_over_Vmax", "force_warp_mN_mm2",
                    "force_closed_form_mN_mm2", "force_cpu_mN_mm2"])
        cpu_of = dict(zip(sample.tolist(), cpu))
        for i, p in enumerate(params):
            w.writerow([f"{ratio[i]:.6g}", f"{p.b_L0_s:.6g}", f"{v[i]:.6g}", f"{v[i] / p.Vmax_L0_s:.6g}",
                        f"{force[i]:.7g}", f"{closed[i]:.10g}", f"{cpu_of[i]:.10g}" if i in cpu_of else ""])
    v_rel = v / np.array([p.Vmax_L0_s for p in params])
    figure(params, ratio, v_rel, force / P0, closed / P0, sample, cpu / P0[sample], out / "batch_sweep.png")


if __name__ == "__main__":
    sys.exit(main())
