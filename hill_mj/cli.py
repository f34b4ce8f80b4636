"""The ``hill-mj`` command line: isometric, isovelocity, force–velocity and work-loop experiments on the MTU rig.

Arguments, output paths (against each other and the inputs) and the size of the run are all checked
before any simulation runs; the outputs are written at the end, all or none (hill_mj._io). Errors
go to stderr as one line with exit code 2; Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import warnings
from pathlib import Path
from typing import Callable, Sequence, TextIO

import numpy as np

# Only modules that load neither MuJoCo nor SciPy nor matplotlib here, so that `hill-mj --help`
# starts fast (tests/test_cli.py checks it); the others are imported where a command needs them.
from hill_mj.protocols import budget
from hill_mj.physics import energetics, hill
from hill_mj._io import OutputError, OutputPlan, describe_os_error
from hill_mj.defaults import (
    CURVES,
    DEFAULT_CURVES,
    DEFAULT_DT_S,
    DEFAULT_INTEGRATOR,
    DEFAULT_STEADY_RTOL,
    FV_MAX_FRACTION_OF_VMAX,
    INTEGRATOR_NAMES as INTEGRATORS,
)
from hill_mj.physics.energetics import ENERGETICS, energetics_for
from hill_mj.physics.params import PRESETS, HillParams, load_params, preset, save_params
from hill_mj.progress import Progress
from hill_mj.outputs.trace import ForceVelocityCurve, Trace

__all__ = ["main", "build_parser"]

#: The library's errors that mean bad input or a failed run (exit code 2, one line): (module, name).
_USER_ERRORS = (
    ("hill_mj.physics.params", "ParameterError"), ("hill_mj.protocols.rig", "ProtocolError"), ("hill_mj.protocols.clamps", "ClampError"),
    ("hill_mj.engine.model", "ModelError"), ("hill_mj._io", "OutputError"), ("hill_mj.protocols.rig", "SimulationError"),
    ("hill_mj.outputs.fit", "FitError"), ("hill_mj.view", "ViewError"), ("hill_mj.protocols.budget", "RunTooLargeError"),
)
#: Exit code after Ctrl-C (128 + SIGINT, as shells report it) and after SIGTERM (128 + SIGTERM).
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


def _user_errors() -> tuple[type, ...]:
    """The classes of :data:`_USER_ERRORS` whose modules are loaded (the others cannot have raised)."""
    return tuple(getattr(sys.modules[m], name) for m, name in _USER_ERRORS if m in sys.modules)


class _ArgumentParser(argparse.ArgumentParser):
    """argparse that reports errors on our stderr stream (exit code 2, as argparse does)."""

    errors: TextIO = sys.stderr

    def error(self, message: str):  # noqa: D401 - argparse API
        self.print_usage(self.errors)
        self.exit(2, f"{self.prog}: error: {message}\n")

    def exit(self, status: int = 0, message: str | None = None):
        if message:
            self.errors.write(message)
        raise SystemExit(status)


def _assignment(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE (e.g. b=0.5)")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: value {value!r} is not a number") from None


def _fiber_assignment(text: str) -> tuple[str, str, float]:
    target, sep, _ = text.partition("=")
    fiber, dot, _ = target.partition(".")
    if not sep or not dot or not fiber:
        raise argparse.ArgumentTypeError(f"{text!r} is not FIBER.NAME=VALUE (e.g. soleus.b=0.4)")
    name, value = _assignment(text[len(fiber) + 1:])
    return fiber.strip(), name, value


def _fiber_file(text: str) -> tuple[str, str]:
    fiber, sep, path = text.partition("=")
    if not sep or not fiber or not path:
        raise argparse.ArgumentTypeError(f"{text!r} is not FIBER=FILE (e.g. soleus=fit.json)")
    return fiber.strip(), path


def _velocity_list(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers (L0/s)") from None
    if not values:
        raise argparse.ArgumentTypeError("the velocity list is empty")
    return values


def _steady_rtol(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 < value < 1:  # also refuses nan
        raise argparse.ArgumentTypeError(
            f"{text!r}: must be a number in (0, 1), the bound on the remaining relative error at which a force "
            f"counts as steady (default {DEFAULT_STEADY_RTOL:g}; e.g. 1e-5 for muscles that need too much "
            f"shortening to settle further)")
    return value


def _add_steady_rtol(p: argparse.ArgumentParser) -> None:
    p.add_argument("--steady-rtol", type=_steady_rtol, default=DEFAULT_STEADY_RTOL, metavar="R",
                   help="a force is steady once the bound on its remaining relative error (from the CE's own "
                        "relaxation rate) is below R (default: %(default)g)")


_YES_HELP = (f"run even if the estimate exceeds {budget.MAX_MEMORY_BYTES / 2**20:,.0f} MiB of memory or "
             f"{budget.MAX_TIME_S / 60:g} min (without it such runs are refused before they start)")


def build_parser() -> argparse.ArgumentParser:
    common = _ArgumentParser(add_help=False)
    group = common.add_argument_group("muscle and simulation")
    group.add_argument("--fiber", choices=list(PRESETS), default="soleus",
                       help="fibre type and its parameter preset (default: %(default)s)")
    group.add_argument("--params", dest="params_file", metavar="FILE",
                       help="parameters from a file written by `hill-mj fit --params-out`, instead of the "
                            "--fiber preset's (--fiber still names the fibre type)")
    group.add_argument("--energetics", choices=list(ENERGETICS), default="hill1938",
                       help="heat model: Hill 1938 (k + a v), a shortening-heat coefficient fitted to Barclay "
                            "1993, Umberger 2003 or Bhargava 2004, the last two as OpenSim's probes (default: %(default)s)")
    symbols = ", ".join(f"{s} [{HillParams.UNITS[f]}]" for s, f in HillParams.SYMBOLS.items())
    group.add_argument("--set", dest="overrides", metavar="NAME=VALUE", type=_assignment, action="append",
                       default=[], help=f"override a preset parameter; NAME is one of {symbols}")
    group.add_argument("--dt", type=float, default=DEFAULT_DT_S, metavar="S",
                       help="MuJoCo time step, s (default: %(default)s)")
    group.add_argument("--integrator", choices=list(INTEGRATORS), default=DEFAULT_INTEGRATOR,
                       help="MuJoCo integrator (default: %(default)s)")
    out = common.add_argument_group("outputs")
    out.add_argument("--csv", metavar="PATH", help="write the results as CSV")
    out.add_argument("--rrd", metavar="PATH", help="write a rerun recording of every run")
    out.add_argument("--quiet", action="store_true", help="print nothing but errors")
    out.add_argument("--yes", action="store_true", help=_YES_HELP)

    parser = _ArgumentParser(prog="hill-mj", description="Hill muscle–tendon experiments in MuJoCo.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_ArgumentParser)

    p = sub.add_parser("isometric", parents=[common], help="isometric tetanus at L0",
                       description="Isometric tetanus: the MTU held at L0 from rest.")
    p.add_argument("--duration", type=float, default=2.0, metavar="S", help="run length, s (default: %(default)s)")

    p = sub.add_parser("isovelocity", parents=[common], help="isometric hold, then constant-velocity shortening",
                       description="Isometric until the force reaches 0.99 P0 (or for --hold s), then "
                                   "shortening at --velocity until the force is steady (or for --duration s).")
    p.add_argument("--velocity", type=float, required=True, metavar="V", help="shortening velocity, L0/s (>= 0)")
    p.add_argument("--hold", type=float, default=None, metavar="S", help="isometric hold, s (default: until 0.99 P0)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="shortening time, s (default: until the force is steady)")
    _add_steady_rtol(p)

    p = sub.add_parser("force-velocity", parents=[common], help="steady force at several shortening velocities",
                       description="One isovelocity clamp per velocity; the steady force of each.")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--velocities", type=_velocity_list, metavar="V1,V2,...", help="velocities, L0/s")
    which.add_argument("--points", type=int, default=None, metavar="N",
                       help=f"N velocities spread over 0–{FV_MAX_FRACTION_OF_VMAX} Vmax (default: 10)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="shortening time per velocity, s (default: until each force is steady); forces that are "
                        "not steady by then are marked so in the table, the CSV (a steady column) and the recording")
    _add_steady_rtol(p)

    p = sub.add_parser("work-loop", parents=[common], help="Josephson's work loop: net work and power per cycle",
                       description="Sinusoidal length L = L0 (1 + amplitude sin(2 pi f t)) from rest, the muscle maximally "
                                   "active throughout or (--phase, --duty) stimulated once per cycle; prints the net work (-∮ P dL, positive when done by the muscle) "
                                   "and mean power of every cycle, and whether it is periodic. --csv writes the "
                                   "per-cycle table, --trace-csv the time series.")
    p.add_argument("--frequency", type=float, required=True, metavar="HZ", help="cycle frequency, Hz")
    p.add_argument("--amplitude", type=float, required=True, metavar="STRAIN",
                   help="strain amplitude, L0 (half the peak-to-peak excursion; e.g. 0.05)")
    p.add_argument("--cycles", type=int, default=None, metavar="N",
                   help="number of cycles (default: until the net work is periodic, at most 200)")
    p.add_argument("--phase", type=float, default=None, metavar="FRACTION",
                   help="stimulate: onset after the cycle's start (L0, lengthening; 0.25 = peak length), as a fraction "
                        "of the cycle, in [0, 1); with --duty, the muscle gets its fibre's activation dynamics "
                        "(default: no stimulus, maximally active throughout)")
    p.add_argument("--duty", type=float, default=None, metavar="FRACTION",
                   help="stimulus duration as a fraction of the cycle, in (0, 1] (with --phase)")
    p.add_argument("--periodic-rtol", type=float, default=None, metavar="R",
                   help="periodicity tolerance, relative to a cycle's net work (default: 1e-4)")
    p.add_argument("--trace-csv", metavar="PATH", help="write the time series of the whole run as CSV")
    p.add_argument("--plot", metavar="PNG", help="write a figure of the loop (force against length) and the work per cycle")

    p = sub.add_parser("fit", help="fit Hill's P0, a, b to force-velocity data",
                       description="Weighted nonlinear least squares of Hill's hyperbola to a CSV with columns "
                                   "velocity_L0_s, force_mN_mm2 and optionally force_sd; prints each constant with "
                                   "its standard error and 95 % confidence interval, and the residuals.")
    p.add_argument("data", metavar="DATA.csv", help="force-velocity points")
    p.add_argument("--like", choices=list(PRESETS), default="soleus",
                   help="preset giving the constants the data cannot (Lse0, k, density; alpha = P0/0.1) "
                        "(default: %(default)s)")
    p.add_argument("--params-out", metavar="FILE", help="write the fitted parameters as a parameter file (JSON)")
    p.add_argument("--plot", metavar="PNG", help="write a figure of the data, the fit and the residuals")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")

    p = sub.add_parser("convert", help="replace a model's MuJoCo muscles with Hill muscles",
                       description="Read an MJCF model, replace its <muscle> actuators (all, or --only) with Hill "
                                   "muscle-tendon units on the same tendons, keeping their names and excitations, "
                                   "and write a self-describing MJCF (load it with hill_mj.load).")
    p.add_argument("source", metavar="IN.xml")
    p.add_argument("target", metavar="OUT.xml", nargs="?", default=None,
                   help="the converted model (MJCF, .xml); not IN.xml unless --in-place")
    p.add_argument("--in-place", action="store_true", help="replace IN.xml with the converted model")
    p.add_argument("--fiber", choices=list(PRESETS), default="edl", help="fibre preset (default: %(default)s)")
    p.add_argument("--only", type=lambda t: [x.strip() for x in t.split(",") if x.strip()], default=None,
                   metavar="NAME,...", help="convert only these muscles")
    p.add_argument("--force-length", action="store_true", help="add the Gaussian force-length relation")
    p.add_argument("--tendon-strain", type=float, default=None, metavar="STRAIN",
                   help="tendon strain at the maximal force (default: 0.04, Thelen 2003); 0: a rigid tendon, with "
                        "--curves mujoco: MuJoCo's own muscle plus heat, no fibre-tendon loop")
    p.add_argument("--tendon-fraction", type=float, default=None, metavar="F",
                   help="for muscles whose MuJoCo lengthrange and range leave no tendon: a compliant tendon of "
                        "slack length F x the tendon's shortest length (the shorter of its length at the initial "
                        "pose and MuJoCo's lengthrange[0]); default: a rigid tendon with --curves mujoco (the "
                        "native muscle has none), F = 0.5 with --curves hill")
    p.add_argument("--initial-activation", type=float, default=None, metavar="A",
                   help="start each muscle in equilibrium at activation A in [0, 1] at the initial pose (its fibre "
                        "and tendon forces balanced; set act and ctrl to A after a reset); default: at rest")
    p.add_argument("--skip-unconvertible", action="store_true",
                   help="leave every muscle that cannot be converted (on a joint or site, gear not 1, "
                        "refused for its sizes) as a MuJoCo muscle, one line per muscle saying why")
    p.add_argument("--curves", choices=CURVES, default=DEFAULT_CURVES,
                   help="fibre curves: MuJoCo's own force-length, force-velocity and passive curves (the native muscle "
                        "plus a compliant tendon and heat), or Hill's hyperbola with MuJoCo's passive force "
                        "(default: %(default)s)")
    p.add_argument("--allow-unstable", action="store_true",
                   help="write the model even if hill_mj's checks say a muscle will diverge or chatter (the "
                        "time-step check of explicit muscles, and a 0.2 s trial run at zero and random "
                        "excitations under the per-step health check)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors and warnings (on stderr)")

    p = sub.add_parser("from-osim", help="put an OpenSim model's muscles on a MuJoCo model of the same body",
                       description="Read the Millard2012Equilibrium, Thelen2003 and DeGrooteFregly2016 muscles of an "
                                   "OpenSim model (.osim) and put each, with its parameters, as a Hill muscle "
                                   "(its own curve family: thelen2003, millard2012 or degroote2016) on the MuJoCo "
                                   "tendon of its name (or NAME_tendon), replacing the actuator there; print one line "
                                   "per muscle with its family and what did not carry over (curve properties hill_mj "
                                   "keeps at OpenSim's defaults, a rigid tendon), and write a self-describing MJCF.")
    p.add_argument("osim", metavar="MODEL.osim")
    p.add_argument("source", metavar="MUJOCO.xml")
    p.add_argument("target", metavar="OUT.xml", help="the model with the Hill muscles (MJCF, .xml); not an input")
    p.add_argument("--skip-unmatched", action="store_true",
                   help="skip every OpenSim muscle that cannot be put on the model (no tendon of its name, another "
                        "muscle class, sizes refused), one line each saying why, instead of exiting with an error")
    p.add_argument("--linear-tendon", action="store_true",
                   help="give the muscles the linear tendon through their strain at F0 instead of their own tendon "
                        "curves (OpenSim's, the default)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")

    p = sub.add_parser("view", help="open a model with Hill muscles in MuJoCo's interactive viewer",
                       description="MuJoCo's viewer with hill_mj's update installed: drag the ctrl sliders (the "
                                   "muscles' excitations) and watch the muscles. Needs a display.")
    p.add_argument("model", metavar="MODEL.xml")

    p = sub.add_parser("reproduce", help="the paper's reproduction: figures, tables, report, rerun recording",
                       description="Run every simulation of Barclay, Constable & Gibbs 1993 (Figs 2-4) and "
                                   "Holmes 2006 (Table 1) in MuJoCo and write figures, CSVs, validation.md/.csv "
                                   "and runs.rrd into --out.")
    p.add_argument("--out", default="results", metavar="DIR", help="output directory (default: %(default)s)")
    p.add_argument("--points", type=int, default=None, metavar="N",
                   help="force-velocity clamps per fibre, over 0.02-0.95 Vmax (default: 15)")
    p.add_argument("--params", dest="params_files", metavar="FIBER=FILE", type=_fiber_file, action="append",
                   default=[], help="take one fibre's parameters from a parameter file (e.g. soleus=fit.json)")
    p.add_argument("--set", dest="overrides", metavar="FIBER.NAME=VALUE", type=_fiber_assignment,
                   action="append", default=[],
                   help="change a parameter of one fibre (soleus, edl or holmes2006), e.g. soleus.b=0.4")
    p.add_argument("--dt", type=float, default=DEFAULT_DT_S, metavar="S", help="time step, s (default: %(default)s)")
    p.add_argument("--integrator", choices=list(INTEGRATORS), default=DEFAULT_INTEGRATOR,
                   help="integrator of the Barclay runs (Holmes's runs use Euler, as he did)")
    _add_steady_rtol(p)
    p.add_argument("--no-recording", dest="record", action="store_false", help="skip runs.rrd")
    p.add_argument("--date", action="store_true",
                   help="put today's date in validation.md (without it the report is the same on any day)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--yes", action="store_true", help=_YES_HELP)
    return parser


def _params(args: argparse.Namespace) -> HillParams:
    params = load_params(args.params_file) if args.params_file else preset(args.fiber)
    return params.replace(**dict(args.overrides)) if args.overrides else params


def _print_trace_summary(trace: Trace, out: TextIO) -> None:
    p = trace.params
    P = trace.force_mN_mm2
    out.write(f"{len(trace)} samples, t = 0 … {trace.time_s[-1]:.4g} s, dt = {trace.meta['dt_s']:g} s "
              f"({trace.meta['integrator']}); clamp held the length to {trace.meta['clamp_max_deviation_L0']:.2g} L0\n")
    if trace.meta["protocol"] == "isometric":
        closed = hill.isometric_force(p, trace.time_s[-1])
        out.write(f"final force {P[-1]:.6g} mN/mm² (closed form {closed:.6g}, P0 = {p.P0_mN_mm2:.6g})\n")
        for fraction in (0.5, 0.9):
            level = fraction * p.P0_mN_mm2
            if P[-1] >= level:
                t_sim = float(np.interp(level, P, trace.time_s))
                out.write(f"time to {fraction:g} P0: {t_sim:.5g} s (closed form {hill.isometric_rise_time(p, level):.5g} s)\n")
    else:
        m = trace.meta
        v = m["velocity_L0_s"]
        closed = float(hill.steady_force(p, v))
        rel = (m["steady_force_mN_mm2"] - closed) / closed if closed else m["steady_force_mN_mm2"]
        out.write(
            f"held {m['hold_s']:.4g} s, then shortened at {v:g} L0/s for {m['settle_time_s']:.4g} s "
            f"({m['shortening_distance_L0']:.4g} L0{_second_attempt(m)}); force "
            f"{'steady' if m['steady'] else 'NOT steady'} (bound on the remaining relative error "
            f"{m['steady_error_estimate']:.2g}, steady_rtol {m['steady_rtol']:g})\n"
            f"{'steady' if m['steady'] else 'final (NOT steady)'} force {m['steady_force_mN_mm2']:.8g} mN/mm² "
            f"(closed form {closed:.8g}, relative difference {rel:.2g})\n"
        )
    isometric_rate = float(energetics.to_mW_per_g(p, trace.heat_model.heat_rate(p, 0.0)))
    out.write(f"heat {trace.heat_mJ_g[-1]:.5g} mJ/g; heat rate at the end {trace.heat_rate_mW_g[-1]:.5g} mW/g "
              f"({trace.heat_model.name} heat model, isometric rate {isometric_rate:.5g} mW/g)\n")


def _second_attempt(meta: dict) -> str:
    if meta.get("attempts", 1) < 2:
        return ""
    return (f", on a second attempt released by {meta['release_L0']:.3g} L0 in one step to the first attempt's "
            f"estimate, as the CE ran out of length on the first")


def _print_curve_summary(curve: ForceVelocityCurve, out: TextIO) -> None:
    p = curve.params
    closed = hill.steady_force(p, curve.velocity_L0_s)
    out.write(f"Vmax = {p.Vmax_L0_s:.5g} L0/s, P0 = {p.P0_mN_mm2:.5g} mN/mm²\n")
    out.write(f"{'v [L0/s]':>10} {'v/Vmax':>8} {'P [mN/mm²]':>13} {'closed form':>13} {'rel. diff':>10} "
              f"{'power [mW/g]':>13} {'settle [s]':>10} {'distance [L0]':>14} {'attempt':>7} {'steady':>7}\n")
    attempts = [t.meta.get("attempts", 1) for t in curve.traces] if curve.traces else [1] * len(curve)
    for i in range(len(curve)):
        c = closed[i]
        rel = (curve.force_mN_mm2[i] - c) / c if c else curve.force_mN_mm2[i]
        out.write(f"{curve.velocity_L0_s[i]:>10.4g} {curve.velocity_rel[i]:>8.3f} {curve.force_mN_mm2[i]:>13.7g} "
                  f"{c:>13.7g} {rel:>10.2g} {curve.power_mW_g[i]:>13.5g} {curve.settle_time_s[i]:>10.4g} "
                  f"{curve.shortening_distance_L0[i]:>14.4g} {attempts[i]:>7} {'yes' if curve.steady[i] else 'NO':>7}\n")
    if max(attempts) > 1:
        out.write("attempt > 1: the CE ran out of length before the force was steady, so the clamp was run again from "
                  "the end of the hold, released in one step to the previous attempt's last force; settle and "
                  "distance are the last attempt's\n")
    if not curve.all_steady:
        out.write(f"{int(np.count_nonzero(~curve.steady))} of {len(curve)} forces are NOT steady (bound on the "
                  f"remaining relative error above --steady-rtol {curve.meta['steady_rtol']:g}): they are the forces "
                  f"at the end of --duration, not steady values\n")


def _reproduce(args: argparse.Namespace, out: TextIO) -> None:
    from hill_mj.reproduce import DEFAULT_POINTS, reproduce

    overrides: dict[str, dict[str, float]] = {}
    for fiber, path in args.params_files:
        overrides.setdefault(fiber, {}).update(load_params(path).as_dict())
    for fiber, name, value in args.overrides:
        overrides.setdefault(fiber, {})[name] = value
    points = DEFAULT_POINTS if args.points is None else args.points
    reproduce(args.out, points=points, overrides=overrides, dt_s=args.dt, integrator=args.integrator,
              record=args.record, output=out, quiet=args.quiet, steady_rtol=args.steady_rtol,
              inputs=[path for _, path in args.params_files], yes=args.yes, dated=args.date)


def _convert(args: argparse.Namespace, out: TextIO) -> None:
    import mujoco

    from hill_mj.limbs.convert import TRIAL_SECONDS, convert_muscles, model_files, save, trial_run
    from hill_mj.engine.model import ModelError

    if args.target is None and not args.in_place:
        raise OutputError("give the output file OUT.xml, or --in-place to replace IN.xml")
    files = model_files(args.source)  # the model and every file it includes or loads
    target_name = args.source if args.target is None else args.target
    in_place = args.in_place and os.path.exists(target_name) and os.path.samefile(target_name, args.source)
    plan = OutputPlan(inputs=files[1:] if in_place else files)
    target = plan.add(target_name, "converted model", suffixes=(".xml",))
    try:
        spec = mujoco.MjSpec.from_file(args.source)
    except ValueError as exc:
        raise ModelError(f"cannot read the model {args.source!r}: {exc}") from None
    # Warnings (one line per muscle skipped or converted with a fallback, time-step problems) go to
    # stderr through main()'s handler, with or without --quiet.
    conversion = convert_muscles(spec, fiber=args.fiber, only=args.only, force_length=args.force_length,
                                 tendon_strain=args.tendon_strain, tendon_fraction=args.tendon_fraction,
                                 skip_unconvertible=args.skip_unconvertible, curves=args.curves,
                                 initial_activation=args.initial_activation)
    if not conversion:
        raise ModelError(f"{args.source!r} has no MuJoCo muscle to convert (nothing written)")
    if conversion.diverging and not args.allow_unstable:
        raise ModelError(f"{len(conversion.diverging)} converted muscle(s) would diverge at the model's time step "
                         f"{spec.option.timestep * 1e3:g} ms (hill_mj.check_time_step; first: {conversion.diverging[0]}); "
                         f"nothing written: use a smaller timestep or a larger --tendon-strain, or --allow-unstable to "
                         f"write it anyway")
    problems = trial_run(spec.compile())
    if problems and not args.allow_unstable:
        raise ModelError(f"the converted model failed hill_mj's own health check in a {TRIAL_SECONDS:g} s trial run "
                         f"at zero and random excitations ({len(problems)} fault(s); first: {problems[0]}); nothing "
                         f"written: use a smaller timestep, or --allow-unstable to write it anyway")
    for problem in problems:  # written anyway (--allow-unstable): say what the trial found, on stderr
        warnings.warn(f"trial run: {problem}", RuntimeWarning, stacklevel=1)
    source_dir = Path(args.source).resolve().parent
    with plan.commit() as staged:
        save(spec, staged(target), source_dir=None if target.resolve().parent == source_dir else source_dir)
    if not args.quiet:
        out.write(f"converted {len(conversion)} muscle(s) to Hill muscles ({args.fiber} fibres, {conversion.curves} "
                  f"curves), {len(conversion.fallbacks)} with a fallback, {len(conversion.skipped)} left as MuJoCo "
                  f"muscles:\n")
        for a in conversion:
            out.write(f"  {a.name:<16} F0 {a.max_force_N:9.4g} N  L0 {a.length_scale_m:8.4g} m  "
                      f"slack {a.params.Lse0_L0 * a.length_scale_m:8.4g} m  mass {a.mass_kg * 1e3:8.4g} g\n")
        if conversion.curves == "mujoco" and conversion.tendon_curve == "rigid":
            out.write("note: the Hill muscles keep MuJoCo's force-length, force-velocity and passive (fpmax) curves "
                      "with a rigid tendon (--tendon-strain 0): MuJoCo's own muscle plus heat\n")
        elif conversion.curves == "mujoco":
            out.write("note: the Hill muscles keep MuJoCo's force-length, force-velocity and passive (fpmax) curves, "
                      "with a compliant tendon and heat\n")
        else:
            out.write("note: the Hill muscles have Hill's hyperbola and a compliant tendon in place of MuJoCo's "
                      "force-velocity curve (vmax, fvmax)\n")
        out.write(f"wrote {target}\n")


def _from_osim(args: argparse.Namespace, out: TextIO) -> None:
    import mujoco

    from hill_mj.limbs.convert import model_files, save
    from hill_mj.engine.model import ModelError
    from hill_mj.limbs.osim import from_osim

    plan = OutputPlan(inputs=[args.osim, *model_files(args.source)])
    target = plan.add(args.target, "model with the OpenSim muscles", suffixes=(".xml",))
    try:
        spec = mujoco.MjSpec.from_file(args.source)
    except ValueError as exc:
        raise ModelError(f"cannot read the model {args.source!r}: {exc}") from None
    result = from_osim(args.osim, spec, skip_unmatched=args.skip_unmatched, linear_tendon=args.linear_tendon)
    if not result.mapped:
        raise ModelError(f"no OpenSim muscle of {args.osim!r} could be put on {args.source!r} (nothing written)")
    source_dir = Path(args.source).resolve().parent
    with plan.commit() as staged:
        save(spec, staged(target), source_dir=None if target.resolve().parent == source_dir else source_dir)
    if args.quiet:
        return
    out.write(f"put {len(result.mapped)} OpenSim muscle(s) on the model as Hill muscles, skipped "
              f"{len(result.skipped)}:\n")
    for m in result.mapped:
        o, how = m.osim, f"replaced {m.replaced!r}" if m.replaced else "added"
        taus = ("no activation dynamics" if o.properties["ignore_activation_dynamics"] else
                f"tau {o.properties['activation_time_constant'] * 1e3:.4g}/"
                f"{o.properties['deactivation_time_constant'] * 1e3:.4g} ms")
        if "activation_dynamics_smoothing" in o.properties and not o.properties["ignore_activation_dynamics"]:
            taus += f" (De Groote's law, smoothing {o.properties['activation_dynamics_smoothing']:.4g})"
        out.write(f"  {m.name:<16} {m.osim_class} -> {m.curves} on tendon {m.tendon!r} ({how}): F0 {o.max_force_N:.6g} N, L_opt "
                  f"{o.optimal_length_m:.6g} m, slack {o.tendon_slack_length_m:.6g} m, vmax {o.vmax_Lopt_s:.4g} "
                  f"L_opt/s, {taus}, pennation {o.pennation_rad:.4g} rad; {'; '.join(m.notes)}\n")
    for name, why in result.skipped.items():
        out.write(f"  {name:<16} skipped: {why}\n")
    if result.untouched:
        out.write(f"left as they were (no OpenSim muscle of their tendon): {', '.join(result.untouched)}\n")
    out.write(f"wrote {target}\n")


#: Figure formats written by matplotlib that ``--plot`` accepts.
_FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def _fit(args: argparse.Namespace, out: TextIO) -> None:
    from hill_mj.outputs.fit import fit_hyperbola, read_force_velocity_csv

    plan = OutputPlan(inputs=[args.data])
    params_out = plan.add(args.params_out, "parameter file", suffixes=(".json",))
    plot = plan.add(args.plot, "figure", suffixes=_FIGURE_SUFFIXES)
    v, P, sd = read_force_velocity_csv(args.data)
    fit = fit_hyperbola(v, P, sd)
    if not args.quiet:
        weighting = "weighted by 1/force_sd²" if sd is not None else "unweighted; SEs from the residual scatter"
        left_out = f"; {fit.left_out_velocity_L0_s.size} with force exactly 0 left out" if fit.left_out_velocity_L0_s.size else ""
        out.write(f"{fit.points_used} points ({weighting}{left_out}), {fit.dof} degrees of freedom\n")
        out.write(f"95 % confidence intervals: value ± SE × {fit.interval_method}\n")
        out.write(f"{'':6} {'value':>12} {'SE':>10} {'95 % confidence interval':>28}  unit\n")
        for name, (value, se, (lo, hi), unit) in fit.summary().items():
            out.write(f"{name:6} {value:>12.6g} {se:>10.3g}   [{lo:>11.6g}, {hi:>11.6g}]  {unit}\n")
        out.write(f"{'v [L0/s]':>10} {'P [mN/mm²]':>12} {'fit':>12} {'residual':>10}\n")
        for vi, Pi, ri in zip(fit.velocity_L0_s, fit.force_mN_mm2, fit.residuals_mN_mm2):
            out.write(f"{vi:>10.4g} {Pi:>12.6g} {Pi - ri:>12.6g} {ri:>10.3g}\n")
    with plan.commit() as staged:
        if params_out:
            fitted = fit.as_params(preset(args.like))
            json_number = lambda x: x if np.isfinite(x) else None  # noqa: E731  (JSON has no infinity: undetermined)
            summary = {k: {"value": v, "se": json_number(se), "ci95": [json_number(lo), json_number(hi)], "unit": u}
                       for k, (v, se, (lo, hi), u) in fit.summary().items()}
            save_params(fitted, staged(params_out), name=f"fit of {args.data}",
                        source=f"hill-mj fit {args.data}: P0, a, b fitted; Lse0, k, density from the {args.like} "
                               f"preset; alpha = P0/0.1", extra={"fit": summary, "points": fit.points_used,
                                                                  "intervals": fit.interval_method,
                                                                  "left_out_velocity_L0_s": fit.left_out_velocity_L0_s.tolist()})
        if plot:
            from hill_mj.outputs.plots import plot_fit

            plot_fit(fit, staged(plot))
    for path in (params_out, plot):
        if path and not args.quiet:
            out.write(f"wrote {path}\n")


def _work_loop(args: argparse.Namespace, out: TextIO) -> None:
    from hill_mj.physics.params import ACTIVATION_PRESETS
    from hill_mj.protocols.workloop import DEFAULT_PERIODIC_RTOL, MAX_CYCLES, work_loop

    plan = OutputPlan(inputs=[args.params_file])
    paths = {flag: plan.add(value, what, suffixes=suffixes) for flag, value, what, suffixes in (
        ("--csv", args.csv, "CSV", (".csv",)), ("--trace-csv", args.trace_csv, "time-series CSV", (".csv",)),
        ("--rrd", args.rrd, "rerun recording", (".rrd",)), ("--plot", args.plot, "figure", _FIGURE_SUFFIXES))
        if value is not None}
    params = _params(args)
    if isinstance(args.frequency, float) and args.frequency > 0:
        cycles = MAX_CYCLES if args.cycles is None else args.cycles
        budget.check(budget.isometric_steps(cycles / args.frequency, args.dt), "this work loop", yes=args.yes,
                     advice="use fewer --cycles, a higher --frequency or a longer --dt")
    rtol = DEFAULT_PERIODIC_RTOL if args.periodic_rtol is None else args.periodic_rtol
    stimulated = args.phase is not None or args.duty is not None
    activation = ACTIVATION_PRESETS[args.fiber] if stimulated else None
    result = work_loop(params, frequency_Hz=args.frequency, strain_amplitude_L0=args.amplitude, cycles=args.cycles,
                       activation=activation, phase=args.phase, duty=args.duty, periodic_rtol=rtol, dt_s=args.dt,
                       integrator=args.integrator, heat_model=energetics_for(args.energetics, args.fiber),
                       meta={"fiber": args.fiber})
    if not args.quiet:
        e = result.strain_amplitude_L0
        if activation is None:
            how = "maximal activation throughout"
        else:
            how = (f"stimulated from {args.phase:g} to {args.phase + args.duty:g} of each cycle ({args.fiber} activation "
                   f"dynamics: tau_act {activation.tau_act_s:g} s, tau_deact {activation.tau_deact_s:g} s)")
        out.write(f"{args.fiber} work loop: {result.frequency_Hz:g} Hz, amplitude {e:g} L0 (L = {1 - e:g} to {1 + e:g} L0), "
                  f"{how}; dt = {args.dt:g} s ({args.integrator}), {result.cycles} cycles\n")
        out.write(f"{'cycle':>5} {'net work [mJ/g]':>16} {'[mN/mm²·L0]':>12} {'mean power [mW/g]':>18} "
                  f"{'heat [mJ/g]':>12}  periodic (estimated remaining change)\n")
        for k in range(result.cycles):
            mark = "yes" if result.periodic[k] else "NOT periodic"
            out.write(f"{k + 1:>5} {result.net_work_mJ_g[k]:>16.6g} {result.net_work_mN_mm2_L0[k]:>12.6g} "
                      f"{result.mean_power_mW_g[k]:>18.6g} {result.heat_mJ_g[k]:>12.6g}  {mark} "
                      f"({result.periodic_error_estimate[k]:.2g})\n")
        last_work, last_power = result.net_work_mJ_g[-1], result.mean_power_mW_g[-1]
        sense = ("done by the muscle (the loop runs anticlockwise)" if last_work > 0 else
                 "absorbed by the muscle (the loop runs clockwise)")
        status = "periodic" if result.steady else "NOT periodic: run more --cycles (or leave --cycles out)"
        out.write(f"last cycle: net work {last_work:.5g} mJ/g, mean power {last_power:.5g} mW/g, {sense}; {status}\n")
    if not result.steady:
        warnings.warn(f"the last of {result.cycles} cycles is not periodic (estimated remaining change "
                      f"{result.periodic_error_estimate[-1]:.2g} of its net work > {rtol:g}); its values are marked "
                      f"NOT periodic", RuntimeWarning, stacklevel=1)
    say: Callable[[str], None] = (lambda s: None) if args.quiet else out.write
    with plan.commit() as staged:  # every output, or none
        if "--csv" in paths:
            result.to_csv(staged(paths["--csv"]))
        if "--trace-csv" in paths:
            result.trace.to_csv(staged(paths["--trace-csv"]))
        if "--rrd" in paths:
            from hill_mj.outputs.recording import write_rrd

            write_rrd(staged(paths["--rrd"]), [result.trace])
        if "--plot" in paths:
            from hill_mj.outputs.plots import plot_work_loop

            plot_work_loop(result, staged(paths["--plot"]))
    for path in paths.values():
        say(f"wrote {path}\n")


def _view(args: argparse.Namespace, out: TextIO) -> None:
    from hill_mj.view import view

    view(args.model)


#: The subcommands with a handler of their own; the slider protocols share _run's body.
_HANDLERS = {"reproduce": _reproduce, "fit": _fit, "convert": _convert, "from-osim": _from_osim,
             "work-loop": _work_loop, "view": _view}


def _run(args: argparse.Namespace, out: TextIO) -> None:
    handler = _HANDLERS.get(args.command)
    if handler is not None:
        handler(args, out)
        return
    from hill_mj.protocols.rig import force_velocity, isometric, isovelocity, velocities_for_points

    plan = OutputPlan(inputs=[args.params_file])
    csv_path = plan.add(args.csv, "CSV", suffixes=(".csv",))
    rrd_path = plan.add(args.rrd, "rerun recording", suffixes=(".rrd",))
    params = _params(args)
    common = dict(dt_s=args.dt, integrator=args.integrator,
                  heat_model=energetics_for(args.energetics, args.fiber, params), meta={"fiber": args.fiber})
    say: Callable[[str], None] = (lambda s: None) if args.quiet else out.write
    if args.energetics == "shortening_heat":
        note = energetics.shortening_heat_note(args.fiber, params)
        if note:
            say(f"note: {note}\n")
    advice = "use a shorter --duration or a longer --dt"

    if args.command in ("isometric", "isovelocity"):
        if args.command == "isometric":
            size = budget.isometric_steps(args.duration, args.dt)
        else:
            size = budget.isovelocity_steps(params, args.velocity, args.dt, hold_s=args.hold, duration_s=args.duration)
        budget.check(size, f"this {args.command} run", yes=args.yes, advice=advice)
        progress, label = Progress(out, args.quiet or not size.time_s >= LONG_RUN_S), args.command
        started = progress.start(label, f"estimated {size.describe()}")
        run = isometric if args.command == "isometric" else isovelocity
        options = dict(duration_s=args.duration) if args.command == "isometric" else dict(
            velocity_L0_s=args.velocity, hold_s=args.hold, duration_s=args.duration, steady_rtol=args.steady_rtol)
        result: Trace | ForceVelocityCurve = run(params, progress=lambda t: progress.advance(
            label, t, size.steps * args.dt), **options, **common)
        progress.done(label, started)
    else:
        if args.velocities is not None:
            velocities = args.velocities
        else:
            velocities = velocities_for_points(params, 10 if args.points is None else args.points)
        size = budget.check(budget.force_velocity_steps(params, velocities, args.dt, duration_s=args.duration),
                            f"force-velocity at {len(velocities)} velocities", yes=args.yes,
                            advice="use fewer velocities, a shorter --duration or a longer --dt")
        progress = Progress(out, args.quiet)
        label = f"force-velocity ({len(velocities)} clamps)"
        started = progress.start(label, f"estimated {size.describe()}" if size.time_s >= LONG_RUN_S else "")
        result = force_velocity(params, velocities, duration_s=args.duration,
                                progress=lambda i, n, v: progress.update(label, i, n, f"at {v:.4g} L0/s"),
                                steady_rtol=args.steady_rtol, **common)
        progress.done(label, started)
        if not result.all_steady:
            unsteady = ", ".join(f"{v:g}" for v in result.velocity_L0_s[~result.steady])
            warnings.warn(f"the forces at {unsteady} L0/s are not steady after --duration {args.duration:g} s; they "
                          f"are marked so (the table's steady column, a steady column of 0 in the CSV, the recording's "
                          f"steady series): omit --duration to shorten until steady, or give a longer one",
                          RuntimeWarning, stacklevel=1)

    if not args.quiet:
        (_print_curve_summary if isinstance(result, ForceVelocityCurve) else _print_trace_summary)(result, out)
    with plan.commit() as staged:  # every output, or none
        if csv_path:
            result.to_csv(staged(csv_path))
        if rrd_path:
            from hill_mj.outputs.recording import write_rrd  # rerun is only imported when a recording is asked for

            write_rrd(staged(rrd_path), [result])
    for path in (csv_path, rrd_path):
        if path:
            say(f"wrote {path}\n")


#: Single runs estimated to take longer than this (s) show their progress.
LONG_RUN_S = 3.0


def _end_progress_line(out: TextIO) -> str:
    """A newline if ``out`` is a terminal (a progress line may be open there), else nothing."""
    return "\n" if getattr(out, "isatty", None) and out.isatty() else ""


def _exit_now(code: int, argv: Sequence[str] | None) -> int:
    """Return ``code``; but as the program itself (``argv`` None), end the process with it now.

    A Ctrl-C that lands while an extension module runs Python code during its import (MuJoCo's
    bindings do) makes CPython kill itself with SIGINT at exit even though the KeyboardInterrupt
    was handled; there is nothing left to finish (every output was discarded), so exit directly.
    """
    if argv is not None:
        return code
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


class _Terminated(Exception):
    """SIGTERM arrived (``kill``): unwound like Ctrl-C, so that no partial output is left."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def main(argv: Sequence[str] | None = None, *, output: TextIO | None = None, errors: TextIO | None = None) -> int:
    """Run the command line; returns the exit code: 0; 2 for bad input, a failed run or an OS error
    (one line on ``errors``, no traceback); 130 after Ctrl-C, 143 after SIGTERM. Outputs are
    written all or none, so a non-zero exit leaves every output file as it was."""
    out = output or sys.stdout
    err = errors or sys.stderr
    parser = build_parser()
    _ArgumentParser.errors = err
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    except KeyboardInterrupt:
        err.write("hill-mj: interrupted\n")
        return EXIT_INTERRUPTED
    name = f"hill-mj {args.command}"
    handler = None
    if threading.current_thread() is threading.main_thread():
        handler = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.simplefilter("ignore", ResourceWarning)  # e.g. a file an interrupted import left open
            warnings.showwarning = lambda message, *_, **__: err.write(f"{name}: warning: {message}\n")
            _run(args, out)
    except KeyboardInterrupt:
        err.write(f"{_end_progress_line(out)}{name}: interrupted; no output was written or changed\n")
        return _exit_now(EXIT_INTERRUPTED, argv)
    except _Terminated:
        err.write(f"{_end_progress_line(out)}{name}: terminated; no output was written or changed\n")
        return _exit_now(EXIT_TERMINATED, argv)
    except _user_errors() as exc:
        err.write(f"{name}: error: {exc}\n")
        if getattr(exc, "trace", None) is not None and len(exc.trace):  # a SimulationError
            err.write(f"{name}: the run stopped at t = {exc.trace.time_s[-1]:.6g} s; nothing was written\n")
        return 2
    except OSError as exc:  # a full disk, a folder that went away, a broken pipe, ...
        err.write(f"{name}: error: {describe_os_error(exc)}; no output was written or changed\n")
        return 2
    except MemoryError:
        err.write(f"{name}: error: out of memory; no output was written or changed (try a shorter run)\n")
        return 2
    except Exception as exc:  # a bug: one line, unless asked for the traceback
        if os.environ.get("HILL_MJ_TRACEBACK"):
            raise
        err.write(f"{name}: internal error: {type(exc).__name__}: {exc} (a bug in hill_mj: please report it "
                  f"with the command line; HILL_MJ_TRACEBACK=1 shows the traceback); no output was written\n")
        return 2
    finally:
        if handler is not None:
            signal.signal(signal.SIGTERM, handler)
    return 0


if __name__ == "__main__":
    sys.exit(main())
