"""rerun recordings of Traces: whole runs sent column-wise, series named and coloured, files atomic.

Entity paths are ``<fiber>/<protocol>[/v<velocity>]/<quantity>``, e.g.
``soleus/isovelocity/v0.42/force``; each quantity is a scalar series on the ``time`` timeline
(a duration, s) with its unit in its name. A force–velocity table goes under
``<fiber>/force_velocity/<quantity>`` on the ``velocity_point`` sequence timeline.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Union

import numpy as np
import rerun as rr

from hill_mj._io import atomic_path
from hill_mj.trace import ForceVelocityCurve, Trace

__all__ = ["TRACE_SERIES", "FORCE_VELOCITY_SERIES", "entity_root", "log_trace", "log_force_velocity", "write_rrd"]

#: (entity leaf, Trace attribute, series name with unit, RGB colour) for every time series.
TRACE_SERIES = (
    ("length", "length_L0", "MTU length L [L0]", (31, 119, 180)),
    ("ce_length", "ce_length_L0", "CE length Lce [L0]", (255, 127, 14)),
    ("se_length", "se_length_L0", "SE length Lse [L0]", (44, 160, 44)),
    ("force", "force_mN_mm2", "force P [mN/mm²]", (214, 39, 40)),
    ("ce_velocity", "ce_velocity_L0_s", "CE shortening velocity v_ce [L0/s]", (148, 103, 189)),
    ("heat", "heat_mJ_g", "heat H [mJ/g]", (140, 86, 75)),
    ("power", "power_mW_g", "power P·v [mW/g]", (227, 119, 194)),
)
#: The same for the columns of a force–velocity table.
FORCE_VELOCITY_SERIES = (
    ("velocity", "velocity_L0_s", "shortening velocity v [L0/s]", (31, 119, 180)),
    ("force", "force_mN_mm2", "steady force P [mN/mm²]", (214, 39, 40)),
    ("power", "power_mW_g", "steady power P·v [mW/g]", (227, 119, 194)),
)

Recordable = Union[Trace, ForceVelocityCurve]


def entity_root(item: Recordable) -> str:
    """Where an item is logged: fiber, protocol and, for an isovelocity run, its velocity."""
    fiber = item.meta.get("fiber", "muscle")
    protocol = item.meta.get("protocol", "run")
    root = f"{fiber}/{protocol}"
    if isinstance(item, Trace) and protocol == "isovelocity" and "velocity_L0_s" in item.meta:
        root += f"/v{item.meta['velocity_L0_s']:.4g}"
    return root


def _series(rec: rr.RecordingStream, root: str, series, source, index: rr.TimeColumn) -> None:
    for leaf, attribute, name, colour in series:
        path = f"{root}/{leaf}"
        rec.log(path, rr.SeriesLines(colors=[colour], names=[name]), static=True)
        values = np.asarray(getattr(source, attribute), dtype=np.float64)
        # strict: a malformed column raises instead of becoming a warning and a gap in the file.
        rec.send_columns(path, indexes=[index], columns=rr.Scalars.columns(scalars=values), strict=True)


def log_trace(rec: rr.RecordingStream, trace: Trace, root: str | None = None) -> str:
    """Send every series of ``trace`` to ``rec`` in one call per series; returns the entity root."""
    root = root or entity_root(trace)
    _series(rec, root, TRACE_SERIES, trace, rr.TimeColumn("time", duration=np.asarray(trace.time_s)))
    return root


def log_force_velocity(rec: rr.RecordingStream, curve: ForceVelocityCurve, root: str | None = None) -> str:
    """Send the steady-state table of ``curve`` (not its runs) to ``rec``; returns the entity root."""
    root = root or entity_root(curve)
    index = rr.TimeColumn("velocity_point", sequence=np.arange(len(curve)))
    _series(rec, root, FORCE_VELOCITY_SERIES, curve, index)
    return root


def write_rrd(
    path: str | os.PathLike,
    items: Iterable[Recordable],
    *,
    application_id: str = "hill_mj",
    blueprint=None,
) -> Path:
    """Write ``items`` (Traces, and force–velocity tables with all their runs) to an .rrd file.

    The file appears only once it is complete.
    """
    items = list(items)
    with atomic_path(path, "rerun recording") as tmp:
        rec = rr.RecordingStream(application_id)
        rec.save(tmp, default_blueprint=blueprint)
        for item in items:
            if isinstance(item, ForceVelocityCurve):
                log_force_velocity(rec, item)
                for trace in item.traces:
                    log_trace(rec, trace)
            else:
                log_trace(rec, item)
        rec.flush()
        rec.disconnect()
    return Path(path)


# --- the reproduction's recording --------------------------------------------------------------

#: Sequence timeline of the force–velocity panels: velocity in thousandths of Barclay's Vmax.
VELOCITY_TIMELINE = "velocity_per_mille_of_vmax"
_COLOURS = {"soleus": (214, 39, 40), "edl": (31, 119, 180)}


def _velocity_series(rec, path: str, per_mille: np.ndarray, values: np.ndarray, name: str, colour, points: bool):
    style = rr.SeriesPoints(colors=[colour], names=[name], marker_sizes=[4.0]) if points else \
        rr.SeriesLines(colors=[colour], names=[name])
    rec.log(path, style, static=True)
    rec.send_columns(path, indexes=[rr.TimeColumn(VELOCITY_TIMELINE, sequence=per_mille)],
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)), strict=True)


def _log_figure_panels(rec, fibers) -> None:
    from hill_mj import energetics, hill
    from hill_mj.params import preset
    from hill_mj.references import BARCLAY_1993

    dense = np.arange(0, 1001)
    for fiber, r in fibers.items():
        ref, colour = preset(fiber), _COLOURS.get(fiber, (80, 80, 80))
        vmax = ref.Vmax_L0_s
        sim = np.rint(r.curve.velocity_L0_s / vmax * 1000).astype(np.int64)
        _velocity_series(rec, f"fig2/{fiber}/simulated", sim, r.curve.force_mN_mm2 / ref.P0_mN_mm2,
                         f"{fiber}: MuJoCo steady P/P0", colour, points=True)
        _velocity_series(rec, f"fig2/{fiber}/hill_reference", dense,
                         hill.steady_force(ref, dense / 1000 * vmax) / ref.P0_mN_mm2,
                         f"{fiber}: Hill's hyperbola, Barclay 1993 constants", (0, 0, 0), points=False)
        _velocity_series(rec, f"fig3/{fiber}/simulated", sim, r.curve.power_mW_g,
                         f"{fiber}: MuJoCo power [mW/g]", colour, points=True)
        v = dense / 1000 * vmax
        _velocity_series(rec, f"fig3/{fiber}/fitted", dense, energetics.to_mW_per_g(r.params, r.fit.force(v) * v),
                         f"{fiber}: fitted hyperbola power [mW/g]", colour, points=False)
        peak = np.array([int(round(r.peak_velocity_L0_s / vmax * 1000))])
        _velocity_series(rec, f"fig3/{fiber}/model_peak", peak, np.array([r.peak_power_mW_g]),
                         f"{fiber}: model peak {r.peak_power_mW_g:.1f} mW/g", colour, points=True)
        reported = BARCLAY_1993.get(fiber, {}).get("peak_power")
        if reported is not None:
            _velocity_series(rec, f"fig3/{fiber}/reported_peak", np.array([0, 1000]), np.full(2, reported.value),
                             f"{fiber}: reported peak {reported.value:g} mW/g", (120, 120, 120), points=False)
        heat_ref = BARCLAY_1993.get(fiber, {}).get("isometric_heat_rate")
        if heat_ref is not None:
            t0, t1 = r.heat_slope_window_s
            h0 = float(np.interp(t0, r.isometric.time_s, r.isometric.heat_mJ_g))
            path = f"fig4/{fiber}/measured_heat_rate"
            rec.log(path, rr.SeriesLines(colors=[(0, 0, 0)], names=[f"{fiber}: measured {heat_ref.value:g} mW/g"]),
                    static=True)
            rec.send_columns(path, indexes=[rr.TimeColumn("time", duration=np.array([t0, t1]))],
                             columns=rr.Scalars.columns(scalars=np.array([h0, h0 + heat_ref.value * (t1 - t0)])),
                             strict=True)


def reproduction_blueprint(fibers):
    """Tabs that open on the panels of Figs 2–4, then every run."""
    import rerun.blueprint as rrb

    hint = rrb.TextDocumentView(origin="/about", name="how to read")
    fig2 = rrb.Horizontal(
        *[rrb.TimeSeriesView(origin=f"/fig2/{f}", name=f"Fig 2{letter} {f}: P/P0 vs V/Vmax (‰)")
          for letter, f in zip("AB", fibers)],
        name="Fig 2 force–velocity",
    )
    fig3 = rrb.TimeSeriesView(origin="/fig3", name="Fig 3 power [mW/g] vs V/Vmax (‰)")
    fig4 = rrb.Horizontal(
        rrb.TimeSeriesView(name="Fig 4A isometric force [mN/mm²]", contents=[f"/{f}/isometric/force" for f in fibers]),
        rrb.TimeSeriesView(name="Fig 4B heat [mJ/g]",
                           contents=[f"/{f}/isometric/heat" for f in fibers] + ["/fig4/**"]),
        name="Fig 4 isometric",
    )
    runs = rrb.Grid(
        *[rrb.TimeSeriesView(origin=f"/{f}/isovelocity", contents=["$origin/*/force"], name=f"{f} isovelocity force")
          for f in fibers],
        rrb.TimeSeriesView(origin="/holmes2006", name="holmes2006 isometric"),
        name="runs",
    )
    return rrb.Blueprint(
        rrb.Vertical(rrb.Tabs(fig2, fig3, fig4, runs), hint, row_shares=[5, 1]),
        rrb.TimePanel(timeline=VELOCITY_TIMELINE),
        collapse_panels=False,
    )


def write_reproduction(path: str | os.PathLike, fibers, holmes: Trace) -> Path:
    """Every run of the reproduction, the figure panels and a blueprint, in one .rrd file."""
    blueprint = reproduction_blueprint(list(fibers))
    with atomic_path(path, "rerun recording") as tmp:
        rec = rr.RecordingStream("hill_mj reproduce")
        rec.save(tmp, default_blueprint=blueprint)
        rec.log("about", rr.TextDocument(
            "Figs 2 and 3 are plotted against the timeline `" + VELOCITY_TIMELINE + "` (velocity in "
            "thousandths of Barclay's Vmax); Fig 4 and every run against `time` (s). Pick the timeline "
            "in the time panel at the bottom.", media_type="text/markdown"), static=True)
        for fiber, r in fibers.items():
            log_force_velocity(rec, r.curve)
            for trace in r.curve.traces:
                log_trace(rec, trace)
            log_trace(rec, r.isometric)
        log_trace(rec, holmes)
        _log_figure_panels(rec, fibers)
        rec.flush()
        rec.disconnect()
    return Path(path)
