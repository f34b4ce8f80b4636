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
