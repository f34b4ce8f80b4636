"""Three experiments on the elbow model (models/elbow.xml): each logs the arm in 3D and its muscles to
rerun and writes a figure.

* isometric  the elbow locked at 90 degrees; the flexor excited for 0.6 s, then relaxed
* isotonic   Hill's afterloaded lift: the forearm rests at -30 degrees while the flexor activates,
             and is released once the flexor's moment exceeds the load's; MuJoCo's dynamics then
             set how fast the load rises
* alternate  flexion-extension: flexor and extensor excited in turn, 1 s each

    python experiments/elbow.py [OUT_DIR] [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import rerun as rr  # noqa: E402

import hill_mj  # noqa: E402
from hill_mj._io import atomic_path  # noqa: E402
from hill_mj.models import elbow  # noqa: E402
from hill_mj.outputs.layout import ANGLE_RESOLUTION_DEG  # noqa: E402
from hill_mj.outputs.plots import finish, save_figure  # noqa: E402
from hill_mj.outputs.recording import log_scene, tendon_path  # noqa: E402

#: 3D poses and tendon paths are kept every this many steps (10 ms at 1 ms steps).
SCENE_EVERY = 10


def _simulate(m: mujoco.MjModel, duration_s: float, excite, lock=None, release=None) -> dict:
    """Step the arm, recording muscles every step and the scene every SCENE_EVERY steps.

    ``excite(t) -> (u_flexor, u_extensor)``; ``lock`` an angle (rad) to hold the elbow at, or
    None; ``release(m, d)`` True when a held elbow is to be let go (then it stays free).
    """
    d = mujoco.MjData(m)
    muscles = {name: hill_mj.muscle(m, name) for name in elbow.MUSCLES}
    j = m.joint(elbow.JOINT)
    qadr, dadr = m.jnt_qposadr[j.id], m.jnt_dofadr[j.id]
    if lock is not None:
        d.qpos[qadr] = lock
        hill_mj.relax(m, d)  # the muscles at rest in the starting pose
    tendons = {name: m.tendon(t).id for name, (t, *_) in elbow.MUSCLES.items()}
    rows, scene_t, xpos, xquat = [], [], [], []
    paths = {name: [] for name in tendons}
    held, release_s = lock is not None, None
    steps = int(round(duration_s / m.opt.timestep))
    with hill_mj.installed():
        for k in range(steps):
            u = excite(d.time)
            for (name, mu), uk in zip(muscles.items(), u):
                d.ctrl[mu.actuator] = uk
            if held:
                if release is not None and release(m, d):
                    held, release_s = False, d.time
                else:
                    d.qpos[qadr], d.qvel[dadr] = lock, 0.0
            mujoco.mj_step(m, d)
            row = [d.time, d.qpos[qadr], d.qvel[dadr], d.qfrc_actuator[dadr]]
            for mu in muscles.values():
                row += [mu.force_N(d), mu.activation_level(d), mu.ce_length_m(d),
                        mu.ce_velocity_m_s(d), mu.heat_J(d)]
            rows.append(row)
            if k % SCENE_EVERY == 0:
                mujoco.mj_forward(m, d)
                scene_t.append(d.time)
                xpos.append(d.xpos.copy())
                xquat.append(d.xquat.copy())
                for name, t in tendons.items():
                    paths[name].append(tendon_path(m, d, t))
    table = np.array(rows)
    out = {"time_s": table[:, 0], "angle_deg": np.degrees(table[:, 1]), "angular_velocity_deg_s": np.degrees(table[:, 2]),
           "muscle_torque_N_m": table[:, 3], "release_s": release_s, "model": m,
           "scene": (np.array(scene_t), np.array(xpos), np.array(xquat), paths)}
    for i, name in enumerate(muscles):
        cols = table[:, 4 + 5 * i: 9 + 5 * i].T
        out[name] = dict(zip(("force_N", "activation", "ce_length_m", "ce_velocity_m_s", "heat_J"), cols))
    return out


def isometric(duration_s: float = 1.0) -> dict:
    """The elbow held at 90 degrees; the flexor excited for the first 60 % of the run."""
    s = elbow.spec()
    s.joint(elbow.JOINT).armature = 1e6  # the lock's motor, as in the slider rig
    return _simulate(s.compile(), duration_s, lambda t: (1.0 if t < 0.6 * duration_s else 0.0, 0.0), lock=0.0)


def isotonic(duration_s: float = 0.6, load_kg: float = 4.0) -> dict:
    """Afterloaded lift: rest at -30 degrees until the muscles' moment beats gravity's, then let go."""
    m = elbow.compile_model(load_kg=load_kg)
    j = m.joint(elbow.JOINT)
    start = np.radians(-30.0)

    def beats_gravity(m, d):
        # Net torque on the forearm without the support: muscles plus gravity (qfrc_bias holds -gravity).
        return d.qfrc_actuator[j.dofadr[0]] - d.qfrc_bias[j.dofadr[0]] > 0.0

    return _simulate(m, duration_s, lambda t: (1.0, 0.0), lock=start, release=beats_gravity)


def alternate(duration_s: float = 3.0, period_s: float = 2.0) -> dict:
    """Flexor and extensor excited in turn, half a period each."""
    m = elbow.compile_model()
    return _simulate(m, duration_s, lambda t: (1.0, 0.0) if (t % period_s) < period_s / 2 else (0.0, 1.0))


EXPERIMENTS = {"isometric": isometric, "isotonic": isotonic, "alternate": alternate}
#: Shorter runs for --quick (and the tests): each experiment's keyword arguments.
QUICK = {"isometric": {"duration_s": 0.4}, "isotonic": {"duration_s": 0.4}, "alternate": {"duration_s": 1.2, "period_s": 1.0}}


def record(results: dict[str, dict], path: Path) -> None:
    """One rerun recording: per experiment the arm in 3D and every muscle's time series."""
    with atomic_path(path, "rerun recording") as tmp:
        rec = rr.RecordingStream("hill_mj elbow")
        rec.save(tmp)
        for name, r in results.items():
            root = f"elbow/{name}"
            t_scene, xpos, xquat, paths = r["scene"]
            log_scene(rec, r["model"], f"{root}/world", t_scene, xpos, xquat, paths)
            index = [rr.TimeColumn("time", duration=r["time_s"])]
            series = [("angle [deg]", r["angle_deg"], "joint/angle"),
                      ("muscle torque [N·m]", r["muscle_torque_N_m"], "joint/muscle_torque")]
            for muscle in elbow.MUSCLES:
                for key, unit in (("force_N", "N"), ("activation", "1"), ("ce_length_m", "m"), ("heat_J", "J")):
                    series.append((f"{muscle} {key.rsplit('_', 1)[0] if unit != '1' else key} [{unit}]",
                                   r[muscle][key], f"{muscle}/{key}"))
            for label, values, leaf in series:
                rec.log(f"{root}/{leaf}", rr.SeriesLines(names=[label]), static=True)
                rec.send_columns(f"{root}/{leaf}", indexes=index,
                                 columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)), strict=True)
        rec.disconnect()


def draw(name: str, r: dict) -> plt.Figure:
    """Elbow angle, muscle forces and activations against time; the release, if any, marked."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    t = r["time_s"]
    axes[0].plot(t, r["angle_deg"], "k", label="elbow angle")
    axes[0].set_ylabel("elbow angle [deg]\n(0 = 90° flexion)")
    if r["release_s"] is not None:
        for ax in axes:
            ax.axvline(r["release_s"], color="0.6", ls="--", lw=1, label=f"released at {r['release_s']:.3f} s")
    for muscle, colour in zip(elbow.MUSCLES, ("tab:red", "tab:blue")):
        axes[1].plot(t, r[muscle]["force_N"], color=colour, label=muscle)
        axes[2].plot(t, r[muscle]["activation"], color=colour, label=muscle)
    axes[1].set_ylabel("muscle force [N]")
    axes[2].set_ylabel("activation [1]")
    axes[2].set_xlabel("time [s]")
    fig.suptitle(f"elbow: {name}")
    return finish(fig, axes, floors={axes[0]: ANGLE_RESOLUTION_DEG})


def plot(name: str, r: dict, path: Path) -> Path:
    """:func:`draw` saved to ``path``."""
    return save_figure(draw(name, r), path)


def main(out: Path, quick: bool = False) -> dict[str, dict]:
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name, run in EXPERIMENTS.items():
        results[name] = run(**(QUICK[name] if quick else {}))
        plot(name, results[name], out / f"elbow_{name}.png")
    record(results, out / "elbow.rrd")
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", nargs="?", default="out/elbow", type=Path)
    parser.add_argument("--quick", action="store_true", help="shorter runs (QUICK)")
    args = parser.parse_args()
    for name, r in main(args.out, args.quick).items():
        print(f"{name}: angle {r['angle_deg'][0]:.1f} -> {r['angle_deg'][-1]:.1f} deg, peak flexor force "
              f"{r['flexor']['force_N'].max():.0f} N, peak extensor force {r['extensor']['force_N'].max():.0f} N"
              + (f", released at {r['release_s']:.3f} s" if r["release_s"] is not None else ""))
