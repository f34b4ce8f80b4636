"""The paper's reproduction: every simulation behind Barclay et al. (1993) Figs 2–4 and Holmes
(2006) Table 1, run in MuJoCo, analysed, and written (figures, CSVs, report, rerun recording).

One function per protocol (:func:`run_force_velocity`, :func:`run_isometric`,
:func:`run_holmes_table1`), one that derives every reported quantity from the simulated data
(:func:`analyse`), and :func:`reproduce`, which does it all and writes the files. Nothing in the
analysis uses the closed forms of :mod:`hill_mj.physics.hill`; they appear only as references.
"""

from __future__ import annotations

import dataclasses
import datetime
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Mapping, TextIO

import numpy as np

from hill_mj.physics import energetics
from hill_mj.protocols import rig as protocols
from hill_mj.protocols import budget
from hill_mj._io import OutputError, pid_alive, remove_stale
from hill_mj.outputs.fit import HyperbolaFit, fit_hyperbola
from hill_mj.physics.params import HillParams, preset
from hill_mj.progress import Progress
from hill_mj.physics.references import HOLMES_2006_TABLE1
from hill_mj.outputs.trace import ForceVelocityCurve, Trace

__all__ = [
    "PAPER_FIBERS",
    "DEFAULT_POINTS",
    "FiberResults",
    "Reproduction",
    "run_force_velocity",
    "run_isometric",
    "run_holmes_table1",
    "run_energetics",
    "analyse",
    "analyse_energetics",
    "EnergeticsResults",
    "ENERGETICS_OPTIONS",
    "simulate",
    "reproduce",
]

PAPER_FIBERS = ("soleus", "edl")
#: Heat models compared; the first (Hill 1938) is the model of every other result. (bhargava2004, an
#: --energetics choice too, is not part of the paper's comparison: its figures and tables are unchanged.)
ENERGETICS_OPTIONS = ("hill1938", "shortening_heat", "umberger2003")
#: Velocities of the force–velocity clamps: ``points`` of them over this range of Vmax.
FV_RANGE_OF_VMAX = (0.02, 0.95)
DEFAULT_POINTS = 15
#: The isometric tetanus of Fig. 4, and the window after the plateau where its heat slope is read.
ISOMETRIC_DURATION_S = 3.0
HEAT_SLOPE_WINDOW_S = (2.0, 3.0)
#: Fraction of the steady shortening run (its end) over which the heat rate is read.
STEADY_HEAT_WINDOW_S = 0.05


@dataclasses.dataclass(frozen=True)
class EnergeticsResults:
    """One fibre under one heat model: its simulated energy rates and efficiencies."""

    fiber: str
    option: str
    heat_model: energetics.HeatModel
    curve: ForceVelocityCurve  # clamps simulated with this heat model
    isometric_heat_rate_mW_g: float  # simulated heat slope 2-3 s into an isometric tetanus
    heat_rate_mW_g: np.ndarray  # simulated heat slope at the steady end of each clamp
    efficiency: np.ndarray  # power / (heat rate + power) at each clamp
    energy_rate_ratio: np.ndarray  # (heat rate + power) / isometric heat rate at each clamp
    peak_efficiency: float  # maximum over the fitted hyperbola (see analyse_energetics)
    peak_efficiency_velocity_L0_s: float


@dataclasses.dataclass(frozen=True)
class FiberResults:
    """What the reproduction measured for one fibre, every number from its simulations."""

    fiber: str
    params: HillParams
    curve: ForceVelocityCurve
    isometric: Trace
    fit: HyperbolaFit
    isometric_heat_rate_mW_g: float  # slope of the simulated heat after the plateau
    heat_slope_window_s: tuple[float, float]  # where that slope was read
    peak_force_mN_mm2: float  # peak of the hyperbola fitted to the simulated points
    peak_velocity_L0_s: float
    peak_power_mW_g: float
    energy_rate_ratio_095: float  # (heat rate + power) at 0.95 Vmax / isometric heat rate
    time_to_half_P0_s: float
    time_to_90_P0_s: float
    energetics: dict = dataclasses.field(default_factory=dict)  # option -> EnergeticsResults


@dataclasses.dataclass(frozen=True)
class Reproduction:
    fibers: dict[str, FiberResults]
    holmes: Trace
    timings_s: dict[str, float]


# --- one function per protocol ---------------------------------------------------------------


def run_force_velocity(
    params: HillParams,
    fiber: str,
    points: int = DEFAULT_POINTS,
    *,
    dt_s: float = protocols.DEFAULT_DT_S,
    integrator: str = protocols.DEFAULT_INTEGRATOR,
    progress: Callable[[int, int, float], None] | None = None,
    steady_rtol: float = protocols.DEFAULT_STEADY_RTOL,
) -> ForceVelocityCurve:
    """Constant-velocity clamps at ``points`` velocities over 0.02–0.95 Vmax, each until steady (within ``steady_rtol``)."""
    if isinstance(points, bool) or not isinstance(points, int) or points < 3:
        raise protocols.ProtocolError(f"points = {points!r}: must be an integer >= 3 (a hyperbola has 3 constants)")
    velocities = np.linspace(*FV_RANGE_OF_VMAX, points) * params.Vmax_L0_s
    return protocols.force_velocity(params, velocities, dt_s=dt_s, integrator=integrator, steady_rtol=steady_rtol,
                                    meta={"fiber": fiber}, progress=progress)


def run_isometric(
    params: HillParams,
    fiber: str,
    *,
    dt_s: float = protocols.DEFAULT_DT_S,
    integrator: str = protocols.DEFAULT_INTEGRATOR,
) -> Trace:
    """The isometric tetanus of Fig. 4: 3 s at L0."""
    return protocols.isometric(params, duration_s=ISOMETRIC_DURATION_S, dt_s=dt_s, integrator=integrator,
                               meta={"fiber": fiber})


def run_holmes_table1(params: HillParams) -> Trace:
    """Holmes's Table 1 run: isometric tetanus, 1000 explicit Euler steps over 5 s (dt = 5 ms)."""
    table = HOLMES_2006_TABLE1
    return protocols.isometric(params, duration_s=table["duration_s"],
                               dt_s=table["duration_s"] / table["steps"], integrator="euler",
                               meta={"fiber": "holmes2006"})


def run_energetics(
    params: HillParams,
    fiber: str,
    option: str,
    points: int = DEFAULT_POINTS,
    *,
    dt_s: float = protocols.DEFAULT_DT_S,
    integrator: str = protocols.DEFAULT_INTEGRATOR,
    steady_rtol: float = protocols.DEFAULT_STEADY_RTOL,
) -> tuple[ForceVelocityCurve, Trace]:
    """The force–velocity clamps and the isometric tetanus again, with heat model ``option``."""
    model = energetics.energetics_for(option, fiber, params)
    velocities = np.linspace(*FV_RANGE_OF_VMAX, points) * params.Vmax_L0_s
    meta = {"fiber": fiber, "energetics": option}
    curve = protocols.force_velocity(params, velocities, dt_s=dt_s, integrator=integrator, heat_model=model, meta=meta,
                                     steady_rtol=steady_rtol)
    iso = protocols.isometric(params, duration_s=ISOMETRIC_DURATION_S, dt_s=dt_s, integrator=integrator,
                              heat_model=model, meta=meta)
    return curve, iso


# --- analysis ----------------------------------------------------------------------------------


def _steady_end(trace: Trace) -> np.ndarray:
    """Samples of the last STEADY_HEAT_WINDOW_S of a clamp, none before it shortened at its velocity."""
    begin = max(trace.time_s[-1] - STEADY_HEAT_WINDOW_S, trace.meta.get("velocity_phase_start_s", -np.inf))
    return trace.time_s >= begin


def _end_rate(trace: Trace) -> tuple[float, float]:
    """(heat rate, power) over the steady end of a clamp, mW/g: heat slope and mean power."""
    end = _steady_end(trace)
    return _slope(trace.time_s[end], trace.heat_mJ_g[end]), float(np.mean(trace.power_mW_g[end]))


def analyse_energetics(fiber: str, option: str, params: HillParams, curve: ForceVelocityCurve, isometric: Trace,
                       fit: HyperbolaFit) -> EnergeticsResults:
    """Energy rates and efficiencies of one fibre under one heat model, from its simulated runs.

    At each clamp the heat rate is the slope of the simulated heat over the steady end and the power
    is P v; efficiency is power / (heat rate + power). The peak efficiency is the maximum of that
    ratio along the hyperbola fitted to the simulated forces, with the heat model's steady rate.
    """
    late = (isometric.time_s >= HEAT_SLOPE_WINDOW_S[0]) & (isometric.time_s <= HEAT_SLOPE_WINDOW_S[1])
    iso_rate = _slope(isometric.time_s[late], isometric.heat_mJ_g[late])
    rates = np.array([_end_rate(t) for t in curve.traces])
    heat, power = rates[:, 0], rates[:, 1]
    model = curve.traces[0].heat_model
    v = np.linspace(0.0, fit.Vmax_L0_s, 4001)[1:-1]
    fine_power = energetics.to_mW_per_g(params, fit.force(v) * v)
    fine_heat = energetics.to_mW_per_g(params, model.heat_rate(params, v))
    efficiency = fine_power / (fine_heat + fine_power)
    i = int(np.argmax(efficiency))
    return EnergeticsResults(fiber, option, model, curve, iso_rate, heat, power / (heat + power),
                             (heat + power) / iso_rate, float(efficiency[i]), float(v[i]))



def _slope(t: np.ndarray, y: np.ndarray) -> float:
    return float(np.polyfit(t, y, 1)[0])


def _crossing_time(trace: Trace, level: float) -> float:
    """First time the (monotonically rising) isometric force reaches ``level``, interpolated."""
    P, t = trace.force_mN_mm2, trace.time_s
    i = int(np.argmax(P >= level))
    if P[i] < level:
        return float("nan")
    return float(np.interp(level, P[i - 1:i + 1], t[i - 1:i + 1])) if i > 0 else float(t[0])


def analyse(fiber: str, params: HillParams, curve: ForceVelocityCurve, isometric: Trace) -> FiberResults:
    """Every quantity the report compares, read from the simulated runs."""
    fit = fit_hyperbola(curve.velocity_L0_s, curve.force_mN_mm2)
    # Peak power of the fitted hyperbola: s = sqrt(1 + P0/a); v* = b (s - 1), P* = a (s - 1).
    s1 = np.sqrt(1.0 + fit.P0_mN_mm2 / fit.a_mN_mm2) - 1.0
    peak_v, peak_P = fit.b_L0_s * s1, fit.a_mN_mm2 * s1
    late = (isometric.time_s >= HEAT_SLOPE_WINDOW_S[0]) & (isometric.time_s <= HEAT_SLOPE_WINDOW_S[1])
    iso_heat_rate = _slope(isometric.time_s[late], isometric.heat_mJ_g[late])
    # The run at 0.95 Vmax (the last velocity): heat slope and power over its steady end.
    fastest = curve.traces[-1]
    end = _steady_end(fastest)
    heat_rate = _slope(fastest.time_s[end], fastest.heat_mJ_g[end])
    power = float(np.mean(fastest.power_mW_g[end]))
    return FiberResults(
        fiber=fiber,
        params=params,
        curve=curve,
        isometric=isometric,
        fit=fit,
        energetics={"hill1938": analyse_energetics(fiber, "hill1938", params, curve, isometric, fit)},
        isometric_heat_rate_mW_g=iso_heat_rate,
        heat_slope_window_s=HEAT_SLOPE_WINDOW_S,
        peak_force_mN_mm2=float(peak_P),
        peak_velocity_L0_s=float(peak_v),
        peak_power_mW_g=float(energetics.to_mW_per_g(params, peak_P * peak_v)),
        energy_rate_ratio_095=(heat_rate + power) / iso_heat_rate,
        time_to_half_P0_s=_crossing_time(isometric, 0.5 * params.P0_mN_mm2),
        time_to_90_P0_s=_crossing_time(isometric, 0.9 * params.P0_mN_mm2),
    )


# --- everything --------------------------------------------------------------------------------


def paper_params(overrides: Mapping[str, Mapping[str, float]] | None = None) -> dict[str, HillParams]:
    """The presets of the reproduction (soleus, edl, holmes2006) with ``{fiber: {name: value}}`` changes."""
    overrides = dict(overrides or {})
    params = {}
    for fiber in (*PAPER_FIBERS, "holmes2006"):
        params[fiber] = preset(fiber).replace(**overrides.pop(fiber, {}))
    if overrides:
        raise protocols.ProtocolError(
            f"parameter changes for unknown fibre(s) {', '.join(map(repr, overrides))}; "
            f"the reproduction simulates {', '.join((*PAPER_FIBERS, 'holmes2006'))}"
        )
    return params


def simulate(
    params: Mapping[str, HillParams],
    *,
    points: int = DEFAULT_POINTS,
    dt_s: float = protocols.DEFAULT_DT_S,
    integrator: str = protocols.DEFAULT_INTEGRATOR,
    progress: Progress | None = None,
    steady_rtol: float = protocols.DEFAULT_STEADY_RTOL,
) -> tuple[dict[str, tuple[ForceVelocityCurve, Trace]], Trace]:
    """Run every simulation: per paper fibre its force–velocity clamps and isometric tetanus; Holmes's run."""
    progress = progress or Progress(sys.stdout, quiet=True)
    runs = {}
    for fiber in PAPER_FIBERS:
        p = params[fiber]
        label = f"{fiber} force–velocity ({points} clamps)"
        started = progress.start(label)
        curve = run_force_velocity(p, fiber, points, dt_s=dt_s, integrator=integrator, steady_rtol=steady_rtol,
                                   progress=lambda i, n, v: progress.update(label, i, n, f"at {v:.3g} L0/s"))
        progress.done(label, started, f"longest shortening {curve.shortening_distance_L0.max():.3f} L0")
        label = f"{fiber} isometric tetanus ({ISOMETRIC_DURATION_S:g} s)"
        started = progress.start(label)
        iso = run_isometric(p, fiber, dt_s=dt_s, integrator=integrator)
        progress.done(label, started)
        runs[fiber] = (curve, iso)
    label = "holmes2006 Table 1 (1000 Euler steps)"
    started = progress.start(label)
    holmes = run_holmes_table1(params["holmes2006"])
    progress.done(label, started)
    return runs, holmes


def simulate_energetics(
    params: Mapping[str, HillParams],
    *,
    points: int = DEFAULT_POINTS,
    dt_s: float = protocols.DEFAULT_DT_S,
    integrator: str = protocols.DEFAULT_INTEGRATOR,
    progress: Progress | None = None,
    steady_rtol: float = protocols.DEFAULT_STEADY_RTOL,
) -> dict[tuple[str, str], tuple[ForceVelocityCurve, Trace]]:
    """The runs of every heat model other than Hill 1938 (whose runs :func:`simulate` made)."""
    progress = progress or Progress(sys.stdout, quiet=True)
    runs = {}
    for fiber in PAPER_FIBERS:
        for option in ENERGETICS_OPTIONS[1:]:
            label = f"{fiber} energetics: {option} ({points} clamps and a tetanus)"
            started = progress.start(label)
            runs[fiber, option] = run_energetics(params[fiber], fiber, option, points, dt_s=dt_s, integrator=integrator,
                                                 steady_rtol=steady_rtol)
            progress.done(label, started)
    return runs


#: The files a reproduction writes (``runs.rrd`` only with the recording), and the manifest that
#: lists them in the folder, so that the next run knows which files it may replace.
OUTPUT_FILES = (
    "fig2_force_velocity.png", "fig3_power_velocity.png", "fig4_isometric.png", "fig5_energetics.png",
    "soleus_force_velocity.csv", "soleus_isometric.csv", "edl_force_velocity.csv", "edl_isometric.csv",
    "holmes2006_isometric.csv", "shortening_runs.csv", "energetics.csv", "validation.csv", "validation.md",
    "runs.rrd",
)
MANIFEST = ".hill-mj-reproduce"


def _manifest_names(folder: Path) -> set[str]:
    try:
        lines = (folder / MANIFEST).read_text().splitlines()
    except OSError:
        return set()
    return {line.strip() for line in lines[1:] if line.strip()}


def _prepare_output_dir(out_dir: str | os.PathLike, inputs=()) -> Path:
    """Check, before any simulation, that ``out_dir`` can be replaced as a whole; return its real path.

    The folder is written beside itself and swapped in at the end, so its parent must be writable,
    and it must hold nothing but an earlier reproduction's files (nothing of the user's is deleted).
    """
    if str(out_dir) == "":
        raise OutputError("the output folder is empty (--out \"\"): give a folder name, e.g. results")
    out = Path(out_dir)
    shown = str(out_dir)
    target = out.resolve()  # a symlink to a folder: the folder is replaced, the link stays
    cwd = Path.cwd().resolve()
    if target == cwd or target in cwd.parents or target == Path.home().resolve() or target == Path(target.anchor):
        raise OutputError(f"cannot write the reproduction to {shown!r}: it is the current folder, one of its "
                          f"parents or your home folder, and the output folder is replaced as a whole; give a "
                          f"folder of its own, e.g. results")
    if target.exists() and not target.is_dir():
        raise OutputError(f"cannot write the reproduction to {shown!r}: it is a file, not a directory")
    parent = target.parent
    if not parent.is_dir():
        raise OutputError(f"cannot write the reproduction to {shown!r}: directory {str(out.parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or (target.exists() and not os.access(target, os.W_OK | os.X_OK)):
        raise OutputError(f"cannot write the reproduction to {shown!r}: directory "
                          f"{str(out.parent if not target.exists() else out)!r} is not writable (the folder is "
                          f"written beside itself and swapped in)")
    for path in inputs:
        real = Path(path).resolve()
        if real == target or target in real.parents:
            raise OutputError(f"the input {str(path)!r} is inside the output folder {shown!r}, which is replaced "
                              f"as a whole: move it, or choose another --out")
    if target.is_dir():
        allowed = {*OUTPUT_FILES, MANIFEST, *_manifest_names(target)}
        foreign = sorted(set(os.listdir(target)) - allowed)
        if foreign:
            listed = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
            raise OutputError(f"cannot write the reproduction to {shown!r}: it holds files hill-mj reproduce did not "
                              f"write ({listed}), and the folder is replaced as a whole; move them, or choose "
                              f"another --out")
    return target


def _recover(target: Path) -> None:
    """Undo what killed earlier runs left: the old folder set aside but the new one not yet in place
    (renamed back), staging folders and set-aside folders of processes that no longer run (removed)."""
    parent, name = target.parent, target.name
    if not target.exists():
        for old in sorted(parent.glob(f".{name}.old-*")):
            pid = old.name[len(f".{name}.old-"):].split("-", 1)[0]
            if pid.isdigit() and not pid_alive(int(pid)):
                os.rename(old, target)
                break
    remove_stale(parent, f".{name}.staging-")
    remove_stale(parent, f".{name}.old-")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _swap_in(staging: Path, target: Path) -> None:
    """Put ``staging`` where ``target`` is: two renames in one directory, the old folder removed after."""
    if not target.exists():
        os.rename(staging, target)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-{os.getpid()}-", dir=target.parent))
    os.rmdir(old)
    os.rename(target, old)
    try:
        os.rename(staging, target)
    except BaseException:
        os.rename(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def estimate(params: Mapping[str, HillParams], *, points: int, dt_s: float) -> budget.Estimate:
    """The reproduction's work: per paper fibre and heat model its clamps and tetanus; Holmes's run."""
    total = budget.Estimate(HOLMES_2006_TABLE1["steps"], HOLMES_2006_TABLE1["steps"])
    for fiber in PAPER_FIBERS:
        p = params[fiber]
        velocities = np.linspace(*FV_RANGE_OF_VMAX, points) * p.Vmax_L0_s
        one = budget.force_velocity_steps(p, velocities, dt_s) + budget.isometric_steps(ISOMETRIC_DURATION_S, dt_s)
        total = total + budget.Estimate(one.steps * len(ENERGETICS_OPTIONS), one.samples * len(ENERGETICS_OPTIONS))
    return total


def reproduce(
    out_dir: str | os.PathLike,
    *,
    points: int = DEFAULT_POINTS,
    overrides: Mapping[str, Mapping[str, float]] | None = None,
    dt_s: float = protocols.DEFAULT_DT_S,
    integrator: str = protocols.DEFAULT_INTEGRATOR,
    record: bool = True,
    output: TextIO | None = None,
    quiet: bool = False,
    steady_rtol: float = protocols.DEFAULT_STEADY_RTOL,
    inputs=(),
    yes: bool = False,
    dated: bool = False,
) -> tuple[Reproduction, list[Path]]:
    """Run, analyse and write the whole reproduction into ``out_dir``; returns it and the files.

    All or nothing: the files are written into a staging folder beside ``out_dir`` and, once all
    are complete, the staging folder replaces ``out_dir`` (two renames; a run killed between them
    is undone by the next run, which also removes staging folders that killed runs left). So an
    error, Ctrl-C or a kill at any moment leaves ``out_dir`` as it was or wholly new, never a mix.
    ``out_dir`` must hold nothing but an earlier reproduction's files (listed in its
    :data:`MANIFEST`), and none of ``inputs`` (files the caller read). Runs estimated beyond
    :mod:`hill_mj.protocols.budget`'s limits are refused unless ``yes``. ``dated`` puts today's date in
    validation.md (off by default, so that the report is byte-identical from day to day).
    ``steady_rtol`` is the force–velocity clamps' steady-state tolerance (see :mod:`hill_mj.protocols.rig`).
    """
    from hill_mj.outputs import plots, report  # the output layer, imported where it is used

    out = _prepare_output_dir(out_dir, inputs)
    stream = output or sys.stdout
    progress = Progress(stream, quiet)
    params = paper_params(overrides)
    if isinstance(points, bool) or not isinstance(points, int) or points < 3:
        raise protocols.ProtocolError(f"points = {points!r}: must be an integer >= 3 (a hyperbola has 3 constants)")
    steady_rtol = protocols.check_steady_rtol(steady_rtol)
    budget.check(estimate(params, points=points, dt_s=dt_s), f"this reproduction ({points} clamps per fibre)", yes=yes,
                 advice="use fewer --points or a longer --dt")
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    runs, holmes = simulate(params, points=points, dt_s=dt_s, integrator=integrator, progress=progress,
                            steady_rtol=steady_rtol)
    energetics_runs = simulate_energetics(params, points=points, dt_s=dt_s, integrator=integrator, progress=progress,
                                          steady_rtol=steady_rtol)
    timings["simulation"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    fibers = {f: analyse(f, params[f], *runs[f]) for f in PAPER_FIBERS}
    for (f, option), (curve, iso) in energetics_runs.items():
        fibers[f].energetics[option] = analyse_energetics(f, option, params[f], curve, iso, fibers[f].fit)
    rows = report.validation_rows(fibers, holmes)
    timings["fitting"] = time.perf_counter() - t0
    result = Reproduction(fibers, holmes, timings)

    _recover(out)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-{os.getpid()}-", dir=out.parent))
    pending = None
    try:
        os.chmod(staging, (out.stat().st_mode & 0o7777) if out.is_dir() else 0o777 & ~_umask())
        if record:
            from hill_mj.outputs import recording

            # rerun encodes and writes the file in its own threads while the figures are drawn.
            t0 = time.perf_counter()
            pending = recording.start_reproduction(staging / "runs.rrd", fibers, holmes)
            timings["recording"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        label = "figures"
        started = progress.start(label)
        plots.figure2_force_velocity(fibers, staging / "fig2_force_velocity.png")
        plots.figure3_power_velocity(fibers, staging / "fig3_power_velocity.png")
        plots.figure4_isometric(fibers, staging / "fig4_isometric.png")
        plots.figure5_energetics(fibers, staging / "fig5_energetics.png")
        progress.done(label, started)
        timings["plotting"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        for f, r in fibers.items():
            r.curve.to_csv(staging / f"{f}_force_velocity.csv")
            r.isometric.to_csv(staging / f"{f}_isometric.csv")
        holmes.to_csv(staging / "holmes2006_isometric.csv")
        report.write_shortening_runs(fibers, staging / "shortening_runs.csv")
        report.write_energetics_csv(fibers, staging / "energetics.csv")
        report.write_validation_csv(rows, staging / "validation.csv")
        report.write_validation_md(result, rows, staging / "validation.md",
                                   date=datetime.date.today() if dated else None)
        timings["tables"] = time.perf_counter() - t0

        if pending is not None:
            t0 = time.perf_counter()
            pending.finish()
            pending = None
            timings["recording"] += time.perf_counter() - t0

        written = sorted(path.name for path in staging.iterdir())
        with open(staging / MANIFEST, "w") as f:
            f.write("hill-mj reproduce wrote these files; the next run replaces the folder as a whole:\n")
            f.write("".join(f"{name}\n" for name in written))
            f.flush()
            os.fsync(f.fileno())
        _swap_in(staging, out)
    finally:
        if pending is not None:
            pending.finish()  # close the file before its directory goes
        shutil.rmtree(staging, ignore_errors=True)

    out_shown = Path(out_dir)
    files = [out_shown / name for name in written]
    if not quiet:
        stream.write(f"\nwrote {len(files)} files to {out_shown}:\n")
        for path in files:
            stream.write(f"  {path.name:<28} {path.stat().st_size / 1024:>9.1f} KiB\n")
        stream.write("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in timings.items()) + "\n")
    return result, files
