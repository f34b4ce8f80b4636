"""rerun recordings of Traces: whole runs sent column-wise, series named and coloured, files atomic.

Entity paths are ``<fiber>/<protocol>[/v<velocity>]/<quantity>``, e.g.
``soleus/isovelocity/v0.42/force``; each quantity is a scalar series on the ``time`` timeline
(a duration, s) with its unit in its name; the three lengths share the entity ``lengths``. A
force–velocity table goes under ``<fiber>/force_velocity/<quantity>`` on the ``velocity_point``
sequence timeline. Its clamps all continue one simulated isometric hold, so the hold is recorded
once, as ``<fiber>/isovelocity/hold``, and each run from the moment it starts to shorten. Runs
with a heat model other than Hill 1938 carry its name after the protocol
(``edl/isovelocity/umberger2003/v2.3/heat``).

Everything is built as rerun chunks and sent in one call: the series of one run share one Arrow
batch (split per entity by rerun's ``Chunk.from_record_batch``), and each entity gets one static
style chunk, which keeps the recording's cost an order of magnitude below the simulation's.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Iterable, Union

import mujoco
import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk

from hill_mj._io import atomic_path
from hill_mj.outputs.trace import ForceVelocityCurve, Trace

__all__ = ["TRACE_SERIES", "FORCE_VELOCITY_SERIES", "entity_root", "trace_chunks", "curve_chunks", "write_rrd",
           "PendingRecording", "start_reproduction", "write_reproduction", "VELOCITY_TIMELINE"]

#: Every time series of a Trace: (entity leaf, Trace attributes, series names with units, RGB
#: colours). Quantities sharing a unit share an entity, one series (instance) each.
TRACE_SERIES = (
    ("lengths", ("length_L0", "ce_length_L0", "se_length_L0"),
     ("MTU length L [L0]", "CE length Lce [L0]", "SE length Lse [L0]"),
     ((31, 119, 180), (255, 127, 14), (44, 160, 44))),
    ("force", ("force_mN_mm2",), ("force P [mN/mm²]",), ((214, 39, 40),)),
    ("ce_velocity", ("ce_velocity_L0_s",), ("CE shortening velocity v_ce [L0/s]",), ((148, 103, 189),)),
    ("heat", ("heat_mJ_g",), ("heat H [mJ/g]",), ((140, 86, 75),)),
    ("power", ("power_mW_g",), ("power P·v [mW/g]",), ((227, 119, 194),)),
)
#: The same for the columns of a force–velocity table.
FORCE_VELOCITY_SERIES = (
    ("velocity", ("velocity_L0_s",), ("shortening velocity v [L0/s]",), ((31, 119, 180),)),
    ("force", ("force_mN_mm2",), ("steady force P [mN/mm²]",), ((214, 39, 40),)),
    ("power", ("power_mW_g",), ("steady power P·v [mW/g]",), ((227, 119, 194),)),
    ("steady", ("steady",), ("force steady within steady_rtol [1 yes, 0 no]",), ((127, 127, 127),)),
)

Recordable = Union[Trace, ForceVelocityCurve]


def entity_root(item: Recordable) -> str:
    """Where an item is logged: fiber, protocol, heat model unless Hill 1938, and an isovelocity run's velocity."""
    fiber = item.meta.get("fiber", "muscle")
    protocol = item.meta.get("protocol", "run")
    root = f"{fiber}/{protocol}"
    if item.meta.get("heat_model", "hill1938") != "hill1938":
        root += f"/{item.meta['heat_model']}"
    if isinstance(item, Trace) and protocol == "isovelocity" and "velocity_L0_s" in item.meta:
        root += f"/v{item.meta['velocity_L0_s']:.4g}"
    return root


@functools.lru_cache(maxsize=None)
def _style(names: tuple[str, ...], colours: tuple, points: bool = False):
    """The static style columns of one kind of series, built once and sent to every entity of that kind."""
    n = [len(names)]  # one static row holding one instance per series
    if points:
        return rr.SeriesPoints.columns(colors=list(colours), names=list(names), marker_sizes=[5.0] * n[0]).partition(n)
    return rr.SeriesLines.columns(colors=list(colours), names=list(names)).partition(n)


def _index(timeline: str, values) -> tuple[pa.Field, pa.Array]:
    """An index column: ``time`` as a duration (given in s), anything else as an integer sequence."""
    meta = {"rerun:kind": "index", "rerun:index_name": timeline}
    if timeline == "time":
        ns = np.rint(np.asarray(values, dtype=np.float64) * 1e9).astype(np.int64)
        return pa.field(timeline, pa.duration("ns"), metadata=meta), pa.array(ns, pa.duration("ns"))
    return pa.field(timeline, pa.int64(), metadata=meta), pa.array(np.asarray(values, dtype=np.int64))


_SCALARS = {"rerun:archetype": "rerun.archetypes.Scalars", "rerun:component": "Scalars:scalars",
            "rerun:component_type": "rerun.components.Scalar", "rerun:kind": "data"}


def _scalar_chunks(index: tuple[pa.Field, pa.Array], entities: list[tuple[str, np.ndarray, tuple, tuple, bool]]
                   ) -> list[Chunk]:
    """Chunks for several scalar entities sharing one index: one Arrow batch, split per entity by rerun.

    ``entities`` holds (entity path, values (n,) or (n, k), series names, colours, as points?).
    """
    fields, arrays, chunks = [index[0]], [index[1]], []
    for path, values, names, colours, points in entities:
        path = "/" + path.lstrip("/")
        values = np.asarray(values, dtype=np.float64)
        if values.ndim == 1:
            array = pa.array(values)
        else:  # k instances per row: one series each
            k = values.shape[1]
            array = pa.ListArray.from_arrays(pa.array(np.arange(0, values.size + 1, k, dtype=np.int32)),
                                             pa.array(values.ravel()))
        fields.append(pa.field(f"{path}:Scalars:scalars", array.type, metadata={"rerun:entity_path": path, **_SCALARS}))
        arrays.append(array)
        chunks.append(Chunk.from_columns(path, [], _style(names, colours, points)))
    return Chunk.from_record_batch(pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields))) + chunks


def _chunks(root: str, series, source, timeline: str, index_values, rows: slice = slice(None)) -> list[Chunk]:
    entities = []
    for leaf, attributes, names, colours in series:
        columns = [np.asarray(getattr(source, a), dtype=np.float64)[rows] for a in attributes]
        values = columns[0] if len(columns) == 1 else np.column_stack(columns)
        entities.append((f"{root}/{leaf}", values, names, colours, False))
    return _scalar_chunks(_index(timeline, index_values), entities)


def trace_chunks(trace: Trace, root: str | None = None, start_s: float | None = None) -> list[Chunk]:
    """Every series of ``trace`` (from ``start_s`` on, if given) under ``root``."""
    rows = slice(None) if start_s is None else slice(int(np.searchsorted(trace.time_s, start_s - 1e-12)), None)
    return _chunks(root or entity_root(trace), TRACE_SERIES, trace, "time", trace.time_s[rows], rows)


def curve_chunks(curve: ForceVelocityCurve) -> list[Chunk]:
    """A force–velocity table, its shared isometric hold once, and each run from its start of shortening."""
    chunks = _chunks(entity_root(curve), FORCE_VELOCITY_SERIES, curve, "velocity_point", np.arange(len(curve)))
    if curve.traces:
        first = curve.traces[0]
        held = slice(0, int(np.searchsorted(first.time_s, first.meta["hold_s"] + 1e-12)))
        hold_root = f"{entity_root(first).rsplit('/', 1)[0]}/hold"
        chunks += _chunks(hold_root, TRACE_SERIES, first, "time", first.time_s[held], held)
        for trace in curve.traces:
            chunks += trace_chunks(trace, start_s=trace.meta["hold_s"])
    return chunks


class PendingRecording:
    """An .rrd file that rerun's own threads are still encoding and writing; :meth:`finish` waits."""

    def __init__(self, path: str | os.PathLike, chunks: list[Chunk], application_id: str, blueprint=None):
        self.path = Path(path)
        self._rec = rr.RecordingStream(application_id)
        self._rec.save(self.path, default_blueprint=blueprint)
        self._rec.send_chunks(chunks)  # returns once queued; encoding and writing go on in the background

    def finish(self) -> Path:
        """Block until every chunk is in the file, and close it."""
        self._rec.disconnect()
        return self.path


def _write(path: str | os.PathLike, chunks: list[Chunk], application_id: str, blueprint=None) -> Path:
    with atomic_path(path, "rerun recording") as tmp:
        PendingRecording(tmp, chunks, application_id, blueprint).finish()
    return Path(path)


def write_rrd(path: str | os.PathLike, items: Iterable[Recordable], *, application_id: str = "hill_mj",
              blueprint=None) -> Path:
    """Write ``items`` (Traces, and force–velocity tables with all their runs) to an .rrd file.

    The file appears only once it is complete.
    """
    chunks: list[Chunk] = []
    for item in items:
        chunks += curve_chunks(item) if isinstance(item, ForceVelocityCurve) else trace_chunks(item)
    return _write(path, chunks, application_id, blueprint)


# --- the reproduction's recording --------------------------------------------------------------

#: Sequence timeline of the force–velocity panels: velocity in thousandths of Barclay's Vmax.
VELOCITY_TIMELINE = "velocity_per_mille_of_vmax"
_COLOURS = {"soleus": (214, 39, 40), "edl": (31, 119, 180)}


def _velocity_chunks(path: str, per_mille, values, name: str, colour, points: bool) -> list[Chunk]:
    return _scalar_chunks(_index(VELOCITY_TIMELINE, per_mille), [(path, values, (name,), (tuple(colour),), points)])


def _figure_chunks(fibers) -> list[Chunk]:
    """The panels of Figs 2–4 as series, on the velocity timeline (Figs 2, 3) or on time (Fig 4)."""
    from hill_mj.physics import energetics, hill
    from hill_mj.physics.params import preset
    from hill_mj.physics.references import BARCLAY_1993

    chunks: list[Chunk] = []
    dense = np.arange(0, 1001)
    for fiber, r in fibers.items():
        ref, colour = preset(fiber), _COLOURS.get(fiber, (80, 80, 80))
        vmax = ref.Vmax_L0_s
        sim = np.rint(r.curve.velocity_L0_s / vmax * 1000)
        v = dense / 1000 * vmax
        chunks += _velocity_chunks(f"fig2/{fiber}/simulated", sim, r.curve.force_mN_mm2 / ref.P0_mN_mm2,
                                   f"{fiber}: MuJoCo steady P/P0", colour, points=True)
        chunks += _velocity_chunks(f"fig2/{fiber}/hill_reference", dense, hill.steady_force(ref, v) / ref.P0_mN_mm2,
                                   f"{fiber}: Hill's hyperbola, Barclay 1993 constants", (0, 0, 0), points=False)
        chunks += _velocity_chunks(f"fig3/{fiber}/simulated", sim, r.curve.power_mW_g,
                                   f"{fiber}: MuJoCo power [mW/g]", colour, points=True)
        chunks += _velocity_chunks(f"fig3/{fiber}/fitted", dense, energetics.to_mW_per_g(r.params, r.fit.force(v) * v),
                                   f"{fiber}: fitted hyperbola power [mW/g]", colour, points=False)
        chunks += _velocity_chunks(f"fig3/{fiber}/model_peak", [round(r.peak_velocity_L0_s / vmax * 1000)],
                                   [r.peak_power_mW_g], f"{fiber}: model peak {r.peak_power_mW_g:.1f} mW/g", colour,
                                   points=True)
        reported = BARCLAY_1993.get(fiber, {}).get("peak_power")
        if reported is not None:
            chunks += _velocity_chunks(f"fig3/{fiber}/reported_peak", [0, 1000], [reported.value] * 2,
                                       f"{fiber}: reported peak {reported.value:g} mW/g", (120, 120, 120), points=False)
        heat = BARCLAY_1993.get(fiber, {}).get("isometric_heat_rate")
        if heat is not None:
            t0, t1 = r.heat_slope_window_s
            h0 = float(np.interp(t0, r.isometric.time_s, r.isometric.heat_mJ_g))
            chunks += _scalar_chunks(_index("time", [t0, t1]), [(
                f"fig4/{fiber}/measured_heat_rate", [h0, h0 + heat.value * (t1 - t0)],
                (f"{fiber}: measured {heat.value:g} mW/g",), ((0, 0, 0),), False)])
    return chunks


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


def start_reproduction(path: str | os.PathLike, fibers, holmes: Trace) -> PendingRecording:
    """Begin writing every run of the reproduction, the figure panels and a blueprint to ``path``.

    The caller does other work (the figures) while rerun writes, then calls ``finish()``; the
    file is complete only after that, so write it somewhere temporary first.
    """
    about = ("Figs 2 and 3 are plotted against the timeline `" + VELOCITY_TIMELINE + "` (velocity in "
             "thousandths of Barclay's Vmax); Fig 4 and every run against `time` (s). Pick the timeline "
             "in the time panel at the bottom.")
    chunks = [Chunk.from_columns("about", [], rr.TextDocument.columns(text=[about], media_type=["text/markdown"]))]
    for r in fibers.values():
        chunks += curve_chunks(r.curve) + trace_chunks(r.isometric)
        for option, er in r.energetics.items():
            if option != "hill1938":  # the Hill 1938 runs are the ones above
                chunks += curve_chunks(er.curve)
    chunks += trace_chunks(holmes) + _figure_chunks(fibers)
    return PendingRecording(path, chunks, "hill_mj reproduce", reproduction_blueprint(list(fibers)))


def write_reproduction(path: str | os.PathLike, fibers, holmes: Trace) -> Path:
    """:func:`start_reproduction` and wait for it, atomically."""
    with atomic_path(path, "rerun recording") as tmp:
        start_reproduction(tmp, fibers, holmes).finish()
    return Path(path)


# --- MuJoCo scenes -----------------------------------------------------------------------------


def _geom_shape(model: mujoco.MjModel, g: int):
    """A rerun archetype for geom ``g`` in its body's frame (None for types not drawn)."""
    G = mujoco.mjtGeom
    kind, size = model.geom_type[g], model.geom_size[g]
    pos, quat = model.geom_pos[g], model.geom_quat[g]
    rot = [float(quat[1]), float(quat[2]), float(quat[3]), float(quat[0])]  # MuJoCo w-first -> xyzw
    colour = [int(x) for x in np.clip(model.geom_rgba[g], 0, 1) * 255]
    if kind == G.mjGEOM_CAPSULE:
        start = np.zeros(3)
        mujoco.mju_rotVecQuat(start, np.array([0.0, 0.0, -size[1]]), quat)  # rerun's capsule starts at its origin
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[pos + start], quaternions=[rot],
                             colors=[colour])
    if kind == G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=[rot], colors=[colour])
    if kind == G.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], colors=[colour], fill_mode="solid")
    if kind == G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[rot], colors=[colour], fill_mode="solid")
    return None


def log_scene(rec: rr.RecordingStream, model: mujoco.MjModel, root: str, time_s: np.ndarray,
              body_xpos: np.ndarray, body_xquat: np.ndarray, tendon_paths: dict[str, list[np.ndarray]]) -> None:
    """The model's geometry in 3D under ``root``: every capsule, cylinder, sphere and box as a static
    shape in its body's frame (``root/<body>/<geom>``), each body's world pose over ``time_s``
    (``body_xpos``: T x nbody x 3, ``body_xquat``: T x nbody x 4, w first as MuJoCo has them), and
    each tendon's path (``tendon_paths``: name -> T arrays of points) as a line strip."""
    index = rr.TimeColumn("time", duration=np.asarray(time_s, dtype=np.float64))
    rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for b in range(1, model.nbody):
        body = model.body(b).name or f"body{b}"
        xyzw = body_xquat[:, b][:, [1, 2, 3, 0]]
        rec.send_columns(f"{root}/{body}", indexes=[index],
                         columns=rr.Transform3D.columns(translation=body_xpos[:, b], quaternion=xyzw), strict=True)
        for g in np.flatnonzero(model.geom_bodyid == b):
            shape = _geom_shape(model, int(g))
            if shape is not None:
                rec.log(f"{root}/{body}/{model.geom(int(g)).name or f'geom{g}'}", shape, static=True)
    for tendon, paths in tendon_paths.items():
        strips = rr.LineStrips3D.columns(strips=[np.asarray(p, dtype=np.float32) for p in paths]).partition(
            [1] * len(paths))
        rec.send_columns(f"{root}/tendons/{tendon}", indexes=[index], columns=strips, strict=True)


def tendon_path(model: mujoco.MjModel, data: mujoco.MjData, tendon: int) -> np.ndarray:
    """The world points of a spatial tendon's current path (sites and wrap tangent points)."""
    start, count = data.ten_wrapadr[tendon], data.ten_wrapnum[tendon]
    return np.array(data.wrap_xpos.reshape(-1, 3)[start:start + count], dtype=float)
