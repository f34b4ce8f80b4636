"""Figure hygiene shared by every figure: legends placed where they cover no data, and axis limits
that never magnify numerical noise into apparent motion.

* :func:`place_legend` draws a legend at the first spot (inside the axes, then beside or below it)
  whose box, in display coordinates, covers no plotted point, line segment, annotation, other
  legend or (outside the axes) other axes; :func:`covered_data` is the test it uses, and the one
  the tests use on finished figures.
* :func:`noise_floor` widens an axis whose view spans less than a meaningful resolution, so a
  quantity constant to within rounding (an elbow locked at 90 degrees moving by 1e-10 degrees) is
  drawn as the flat line it is; :func:`floor_limits` is its arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import Collection, LineCollection
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.transforms import Bbox

__all__ = [
    "RELATIVE_RESOLUTION", "ANGLE_RESOLUTION_DEG", "floor_limits", "noise_floor", "covered_data", "place_legend",
    "INSIDE", "OUTSIDE",
]

#: Smallest span of an axis as a fraction of the largest |value| on it: float64 simulations carry
#: rounding of order 1e-12 of the scale, and a change below 1e-6 of it is below any figure's pixels.
RELATIVE_RESOLUTION = 1e-6
#: Smallest span of a joint-angle axis [deg]: a goniometer's resolution; a locked joint's 1e-10 deg
#: of solver noise is drawn flat inside it.
ANGLE_RESOLUTION_DEG = 1.0

#: Inside spots tried in order (matplotlib location names).
INSIDE = ("upper right", "upper left", "lower right", "lower left", "center right", "center left",
          "upper center", "lower center", "center")
#: Outside spots tried after them: beside the axes on the right, then below its x label.
OUTSIDE = ("right", "below")

_PAD_PX = 2.0  # clearance kept between a legend's frame and a data point [display pixels]


def floor_limits(lo: float, hi: float, *, min_span: float = 0.0,
                 relative: float = RELATIVE_RESOLUTION) -> tuple[float, float]:
    """``(lo, hi)`` widened about its middle to at least ``max(min_span, relative * max(|lo|, |hi|))``;
    unchanged if it already spans that much. ``min_span`` is in the axis's unit."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo:
        raise ValueError(f"limits ({lo!r}, {hi!r}): must be finite with lo <= hi")
    if min_span < 0 or relative < 0:
        raise ValueError(f"min_span = {min_span!r}, relative = {relative!r}: must be >= 0")
    need = max(min_span, relative * max(abs(lo), abs(hi)))
    if hi - lo >= need:
        return lo, hi
    mid = 0.5 * (lo + hi)
    return mid - 0.5 * need, mid + 0.5 * need


def noise_floor(ax: Axes, *, min_span: float = 0.0, relative: float = RELATIVE_RESOLUTION,
                axis: str = "y") -> tuple[float, float]:
    """Widen ``ax``'s ``axis`` ("x" or "y") view to :func:`floor_limits` of it; returns the limits.

    Call it after everything is plotted and any limits are set, and before :func:`place_legend`.
    """
    if axis not in ("x", "y"):
        raise ValueError(f"axis = {axis!r}: must be 'x' or 'y'")
    get, set_ = (ax.get_ylim, ax.set_ylim) if axis == "y" else (ax.get_xlim, ax.set_xlim)
    if (ax.get_yscale() if axis == "y" else ax.get_xscale()) != "linear":
        return get()
    lo, hi = sorted(get())
    new = floor_limits(lo, hi, min_span=min_span, relative=relative)
    if new != (lo, hi):
        set_(*new)
    return get()


# --- what is drawn, in display coordinates ------------------------------------------------------


def _clip(p0: np.ndarray, p1: np.ndarray, box: Bbox) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Liang–Barsky: segments p0→p1 (N×2) clipped to ``box``; returns (q0, q1, inside mask)."""
    d = p1 - p0
    t0, t1 = np.zeros(len(p0)), np.ones(len(p0))
    keep = np.ones(len(p0), bool)
    for axis, lo, hi in ((0, box.x0, box.x1), (1, box.y0, box.y1)):
        for p, q in ((-d[:, axis], p0[:, axis] - lo), (d[:, axis], hi - p0[:, axis])):
            parallel = p == 0
            keep &= ~(parallel & (q < 0))
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
            t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
            t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
    keep &= t0 <= t1
    return p0 + t0[:, None] * d, p0 + t1[:, None] * d, keep


def _finite(xy: np.ndarray) -> np.ndarray:
    return xy[np.all(np.isfinite(xy), axis=1)]


def _drawn(ax: Axes, renderer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Everything ``ax`` draws as (points N×2, their radii N [px], segments M×2×2), in display
    coordinates and clipped to the axes: line vertices and markers, line segments, scatter offsets,
    line-collection (error bar) segments."""
    frame = ax.get_window_extent(renderer)
    points, radii, segments = [], [], []
    px_per_pt = ax.figure.dpi / 72.0
    for line in ax.lines:
        if not line.get_visible():
            continue
        xy = line.get_transform().transform(np.asarray(line.get_xydata(), float))
        marker = line.get_marker()
        if marker not in (None, "", " ", "None", "none"):
            pts = _finite(xy)
            points.append(pts)
            radii.append(np.full(len(pts), 0.5 * line.get_markersize() * px_per_pt + line.get_markeredgewidth()))
        if line.get_linestyle() not in ("None", "none", "", " ") and len(xy) > 1:
            seg = np.stack([xy[:-1], xy[1:]], axis=1)
            segments.append(seg[np.all(np.isfinite(seg), axis=(1, 2))])
    for coll in ax.collections:
        if not coll.get_visible():
            continue
        if isinstance(coll, LineCollection):
            for seg in coll.get_segments():
                xy = coll.get_transform().transform(np.asarray(seg, float))
                if len(xy) > 1:
                    s = np.stack([xy[:-1], xy[1:]], axis=1)
                    segments.append(s[np.all(np.isfinite(s), axis=(1, 2))])
        elif isinstance(coll, Collection):
            offsets = np.asarray(coll.get_offsets(), float)
            if offsets.size:
                pts = _finite(coll.get_offset_transform().transform(offsets))
                sizes = coll.get_sizes() if hasattr(coll, "get_sizes") else np.array([36.0])
                r = 0.5 * np.sqrt(np.max(sizes) if len(sizes) else 36.0) * px_per_pt
                points.append(pts)
                radii.append(np.full(len(pts), r))
    pts = np.concatenate(points) if points else np.zeros((0, 2))
    rad = np.concatenate(radii) if radii else np.zeros(0)
    inside = ((pts[:, 0] >= frame.x0) & (pts[:, 0] <= frame.x1) & (pts[:, 1] >= frame.y0) & (pts[:, 1] <= frame.y1))
    segs = np.concatenate(segments) if segments else np.zeros((0, 2, 2))
    q0, q1, keep = _clip(segs[:, 0], segs[:, 1], frame)
    return pts[inside], rad[inside], np.stack([q0[keep], q1[keep]], axis=1)


def covered_data(fig: Figure, box: Bbox, *, pad_px: float = _PAD_PX, drawn=None) -> int:
    """How many plotted points and line segments of any axes of ``fig`` a display-coordinate box
    (e.g. a legend's window extent) covers or touches, with ``pad_px`` of clearance. ``drawn``:
    what :func:`_drawn` gives for each axes, if already at hand."""
    if drawn is None:
        renderer = fig.canvas.get_renderer()
        drawn = [_drawn(ax, renderer) for ax in fig.axes]
    n = 0
    for pts, rad, segs in drawn:
        grown = rad + pad_px
        n += int(np.sum((pts[:, 0] >= box.x0 - grown) & (pts[:, 0] <= box.x1 + grown)
                        & (pts[:, 1] >= box.y0 - grown) & (pts[:, 1] <= box.y1 + grown)))
        if len(segs):
            _, _, hit = _clip(segs[:, 0], segs[:, 1], box.padded(pad_px))
            n += int(hit.sum())
    return n


def _obstacles(fig: Figure, ax: Axes, legend: Legend, renderer, outside: bool) -> list[Bbox]:
    """Boxes a legend must not overlap: annotations and other legends; outside its axes, also the
    other axes with their labels."""
    boxes = []
    for other in fig.axes:
        for text in other.texts:
            if text.get_visible() and text.get_text():
                boxes.append(text.get_window_extent(renderer))
        if other.get_legend() is not None and other.get_legend() is not legend:
            boxes.append(other.get_legend().get_window_extent(renderer))
        if outside and other is not ax and other.get_visible():
            boxes.append(other.get_tightbbox(renderer))
    boxes += [lg.get_window_extent(renderer) for lg in fig.legends if lg is not legend]
    return boxes


def _unique(handles, labels):
    seen, h_out, l_out = set(), [], []
    for h, lab in zip(handles, labels):
        if lab and not lab.startswith("_") and lab not in seen:
            seen.add(lab)
            h_out.append(h)
            l_out.append(lab)
    return h_out, l_out


def place_legend(ax: Axes, handles=None, labels=None, *, candidates: tuple[str, ...] = INSIDE + OUTSIDE,
                 draw: bool = True, **legend_kw) -> Legend:
    """Put ``ax``'s legend (one entry per distinct label) at the first of ``candidates`` where it
    covers no data of any axes in the figure (:func:`covered_data`), no annotation or other legend,
    and, beside or below the axes ("right", "below"), no other axes; if every spot covers
    something, at the one covering least. Call it after the figure's layout and limits are final;
    ``draw=False`` when the figure has been drawn since they were (it fixes autoscaled limits).
    """
    fig = ax.figure
    if handles is None:
        handles, labels = ax.get_legend_handles_labels()
    handles, labels = _unique(handles, labels)
    if draw:
        fig.canvas.draw()  # fixes autoscaled limits and text extents before anything is measured
    renderer = fig.canvas.get_renderer()
    drawn = [_drawn(other, renderer) for other in fig.axes]  # the data do not move while the legend does
    best = None
    for where in candidates:
        if where == "right":
            kw = {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0), "borderaxespad": 0.0}
        elif where == "below":
            frame, tight = ax.get_window_extent(renderer), ax.get_tightbbox(renderer)
            y = (tight.y0 - frame.y0) / frame.height - 0.02
            kw = {"loc": "upper center", "bbox_to_anchor": (0.5, y), "borderaxespad": 0.0}
        else:
            kw = {"loc": where}
        legend = ax.legend(handles, labels, **{**legend_kw, **kw})
        box = legend.get_window_extent(renderer)
        outside = where in OUTSIDE
        obstacles = _obstacles(fig, ax, legend, renderer, outside)
        clash = covered_data(fig, box, drawn=drawn) + sum(box.overlaps(b) for b in obstacles)
        if clash == 0:
            return legend
        if best is None or clash < best[0]:
            best = (clash, kw)
    return ax.legend(handles, labels, **{**legend_kw, **best[1]})
