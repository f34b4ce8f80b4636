"""The paper's reproduction: every simulation behind Barclay et al. (1993) Figs 2–4 and Holmes
(2006) Table 1, run in MuJoCo, analysed, and written (figures, CSVs, report, rerun recording).

One function per protocol (:func:`run_force_velocity`, :func:`run_isometric`,
:func:`run_holmes_table1`), one that derives every reported quantity from the simulated data
(:func:`analyse`), and :func:`reproduce`, which does it all and writes the files. Nothing in the
analysis uses the closed forms of :mod:`hill_mj.hill`; they appear only as references.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Mapping, TextIO

import numpy as np

from hill_mj import energetics, protocols
from hill_mj._io import OutputError
from hill_mj.fit import HyperbolaFit, fit_hyperbola
from hill_mj.params import HillParams, preset
from hill_mj.references import HOLMES_2006_TABLE1
from hill_mj.trace import ForceVelocityCurve, Trace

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
#: Heat models compared; the first (Hill 1938) is the model of every other result.
ENERGETICS_OPTIONS = tuple(energetics.ENERGETICS)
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


class Progress:
    """One line per protocol on a stream; updated in place on a terminal, silent if ``quiet``."""

    def __init__(self, stream: TextIO, quiet: bool):
        self.stream, self.quiet = stream, quiet
        self.tty = hasattr(stream, "isatty") and stream.isatty()

    def start(self, label: str) -> float:
        if not self.quiet:
            self.stream.write(f"{label} …" + ("" if self.tty else "\n"))
            self.stream.flush()
        return time.perf_counter()

    def update(self, label: str, i: int, n: int, detail: str) -> None:
        if not self.quiet and self.tty:
            self.stream.write(f"\r{label}: {i + 1}/{n} {detail}\033[K")
            self.stream.flush()

    def done(self, label: str, started: float, detail: str = "") -> None:
        if not self.quiet:
            line = f"{label}: done in {time.perf_counter() - started:.1f} s{(' — ' + detail) if detail else ''}"
            self.stream.write(("\r" + line + "\033[K\n") if self.tty else f"  {line}\n")
            self.stream.flush()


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


def _prepare_output_dir(out: Path) -> Path:
    if out.exists() and not out.is_dir():
        raise OutputError(f"cannot write the reproduction to {str(out)!r}: it is a file, not a directory")
    if not out.exists():
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir():
            raise OutputError(
                f"cannot write the reproduction to {str(out)!r}: directory {str(parent)!r} does not exist"
            )
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"cannot create {str(out)!r}: directory {str(parent)!r} is not writable")
    elif not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write the reproduction to {str(out)!r}: the directory is not writable")
    return out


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
) -> tuple[Reproduction, list[Path]]:
    """Run, analyse and write the whole reproduction into ``out_dir``; returns it and the files.

    ``steady_rtol`` is the force–velocity clamps' steady-state tolerance (see :mod:`hill_mj.protocols`).

    Files are first written to a staging directory inside ``out_dir`` and moved into place only
    when all of them are complete, so a failure leaves ``out_dir`` as it was.
    """
    from hill_mj import plots, report  # the output layer, imported where it is used

    out = _prepare_output_dir(Path(out_dir))
    stream = output or sys.stdout
    progress = Progress(stream, quiet)
    params = paper_params(overrides)
    if isinstance(points, bool) or not isinstance(points, int) or points < 3:
        raise protocols.ProtocolError(f"points = {points!r}: must be an integer >= 3 (a hyperbola has 3 constants)")
    steady_rtol = protocols.check_steady_rtol(steady_rtol)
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

    out.mkdir(exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".reproduce-", dir=out))
    written: list[str] = []
    pending = None
    try:
        if record:
            from hill_mj import recording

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
        report.write_validation_md(result, rows, staging / "validation.md")
        timings["tables"] = time.perf_counter() - t0

        if pending is not None:
            t0 = time.perf_counter()
            pending.finish()
            pending = None
            timings["recording"] += time.perf_counter() - t0

        for path in sorted(staging.iterdir()):
            os.replace(path, out / path.name)
            written.append(path.name)
    finally:
        if pending is not None:
            pending.finish()  # close the file before its directory goes
        shutil.rmtree(staging, ignore_errors=True)

    files = [out / name for name in written]
    if not quiet:
        stream.write(f"\nwrote {len(files)} files to {out}:\n")
        for path in files:
            stream.write(f"  {path.name:<28} {path.stat().st_size / 1024:>9.1f} KiB\n")
        stream.write("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in timings.items()) + "\n")
    return result, files
