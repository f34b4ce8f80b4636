"""Every figure hill_mj and its experiments write, drawn from small real runs and inspected as drawn
(display coordinates after ``fig.canvas.draw()``): no legend covers a plotted point or line, every
line and marker is labelled in a legend or by an annotation, every axis label carries a unit, and
no axis is zoomed into rounding noise. Also the helpers behind that (hill_mj.outputs.layout).

The figures are caught where they are saved (``save_figure`` wrapped), so the tests exercise the
same calls that ``hill-mj reproduce``, ``hill-mj fit --plot`` and the experiments make."""

import importlib.util
import re
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

import hill_mj  # noqa: E402
from hill_mj.outputs import layout, plots  # noqa: E402
from hill_mj import reproduce
from hill_mj.outputs.fit import fit_hyperbola  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
UNIT = re.compile(r"\[[^\]]+\]")  # "[mN/mm²]", "[s]", "[1]" for a ratio


def _experiment(name):
    spec = importlib.util.spec_from_file_location(f"{name}_experiment", ROOT / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _catcher(figures, original):
    """``original`` (a save_figure) that also keeps each figure in ``figures`` under its file name."""
    def catch(fig, path, **kw):
        figures[Path(path).name] = fig
        return original(fig, path, **kw)
    return catch


@pytest.fixture
def caught(monkeypatch):
    """{file name: Figure} of every figure saved through hill_mj.outputs.plots.save_figure while the test runs."""
    figures = {}
    monkeypatch.setattr(plots, "save_figure", _catcher(figures, plots.save_figure))
    return figures


def _drawn(fig):
    """The figure on a fresh Agg canvas (save_figure closed it), drawn, and its renderer."""
    FigureCanvasAgg(fig)
    fig.canvas.draw()
    return fig.canvas.get_renderer()


# --- the checks, written independently of hill_mj.outputs.layout: dense samples, not clipped segments ----


def _samples(ax, renderer):
    """Display-coordinate samples of everything ``ax`` draws inside its frame, as (points, radii):
    every line sampled every pixel along its path, every marker and scatter point with its radius."""
    frame = ax.get_window_extent(renderer)
    px_per_pt = ax.figure.dpi / 72.0
    pts, rad = [], []

    def along(xy):
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if len(xy) < 2:
            return
        a, d = xy[:-1], np.diff(xy, axis=0)
        n = np.ceil(np.hypot(d[:, 0], d[:, 1])).astype(int) + 1  # a sample at least every pixel
        seg = np.repeat(np.arange(len(a)), n)
        t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n - 1, n)
        pts.append(a[seg] + t[:, None] * d[seg])
        rad.append(np.zeros(len(seg)))

    for line in ax.lines:
        xy = line.get_transform().transform(np.asarray(line.get_xydata(), float))
        if line.get_linestyle() not in ("None", "", " "):
            along(xy)
        if line.get_marker() not in (None, "", " ", "None", "none"):
            ok = np.all(np.isfinite(xy), axis=1)
            pts.append(xy[ok])
            rad.append(np.full(ok.sum(), 0.5 * line.get_markersize() * px_per_pt))
    for coll in ax.collections:
        if isinstance(coll, LineCollection):
            for seg in coll.get_segments():
                along(coll.get_transform().transform(np.asarray(seg, float)))
        elif len(coll.get_offsets()):
            xy = coll.get_offset_transform().transform(np.asarray(coll.get_offsets(), float))
            pts.append(xy)
            rad.append(np.full(len(xy), 0.5 * np.sqrt(np.max(coll.get_sizes())) * px_per_pt))
    p = np.concatenate(pts) if pts else np.zeros((0, 2))
    r = np.concatenate(rad) if rad else np.zeros(0)
    inside = (p[:, 0] >= frame.x0) & (p[:, 0] <= frame.x1) & (p[:, 1] >= frame.y0) & (p[:, 1] <= frame.y1)
    return p[inside], r[inside]


def _legends(fig):
    return [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)


def legend_overlaps(fig, renderer=None):
    """(legend's first entry, axes title, how many samples) for every legend box over drawn data."""
    renderer = renderer or _drawn(fig)
    drawn = [(ax, *_samples(ax, renderer)) for ax in fig.axes]
    found = []
    for legend in _legends(fig):
        box = legend.get_window_extent(renderer)
        for ax, p, r in drawn:
            dx = np.maximum(np.maximum(box.x0 - p[:, 0], p[:, 0] - box.x1), 0.0)
            dy = np.maximum(np.maximum(box.y0 - p[:, 1], p[:, 1] - box.y1), 0.0)
            n = int(np.sum(np.hypot(dx, dy) <= r))
            if n:
                found.append((legend.get_texts()[0].get_text(), ax.get_title(loc="left") or ax.get_title(), n))
    return found


def unlabelled(fig):
    """Lines and collections whose label is in no legend of the figure and no annotation of their axes."""
    in_legends = {t.get_text() for lg in _legends(fig) for t in lg.get_texts()}
    missing = []
    for ax in fig.axes:
        annotations = {t.get_text() for t in ax.texts}
        owner = {id(child): c.get_label() for c in ax.containers for child in c.get_children()}
        for artist in [*ax.lines, *ax.collections]:
            label = owner.get(id(artist), artist.get_label())
            if label not in in_legends and label not in annotations:
                missing.append((ax.get_title(loc="left") or ax.get_title(), label))
    return missing


def unitless_axes(fig):
    """Axis labels without a unit in brackets, on every axis whose tick labels are shown (after a draw)."""
    bad = []
    for ax in fig.axes:
        for which, label, ticks in (("x", ax.get_xlabel(), ax.get_xticklabels()),
                                    ("y", ax.get_ylabel(), ax.get_yticklabels())):
            if any(t.get_visible() and t.get_text() for t in ticks) and not UNIT.search(label):
                bad.append((ax.get_title(loc="left") or ax.get_title(), which, label))
    return bad


def floored(fig):
    """True when every axis spans at least the relative resolution of its largest value."""
    return all(np.ptp(lim) >= layout.RELATIVE_RESOLUTION * np.max(np.abs(lim)) * (1 - 1e-12)
               for ax in fig.axes for lim in (ax.get_xlim(), ax.get_ylim()))


def check(fig):
    renderer = _drawn(fig)
    assert legend_overlaps(fig, renderer) == []
    assert unlabelled(fig) == []
    assert unitless_axes(fig) == []
    assert floored(fig)


# --- figures from small real runs ----------------------------------------------------------------


@pytest.fixture(scope="module")
def reproduction_figures(tmp_path_factory):
    """The four figures of ``hill-mj reproduce`` at 5 clamps per fibre."""
    out = tmp_path_factory.mktemp("figures")
    with pytest.MonkeyPatch.context() as mp:
        figures = {}
        mp.setattr(plots, "save_figure", _catcher(figures, plots.save_figure))
        reproduce.reproduce(out, points=5, record=False, quiet=True)
    return figures


@pytest.mark.parametrize("name", ["fig2_force_velocity.png", "fig3_power_velocity.png", "fig4_isometric.png",
                                  "fig5_energetics.png"])
def test_the_reproduction_figures(reproduction_figures, name):
    assert len(reproduction_figures) == 4, sorted(reproduction_figures)
    check(reproduction_figures[name])


def test_fig5_has_few_series_per_panel(reproduction_figures):
    # Three heat models and one of Barclay's measurements per panel: each fibre in its own column.
    fig = reproduction_figures["fig5_energetics.png"]
    for ax in fig.axes:
        _, labels = ax.get_legend_handles_labels()
        assert len(set(labels)) <= 4, (ax.get_title(loc="left"), labels)


@pytest.mark.parametrize("protocol", ["isometric", "isovelocity"])
def test_trace_figures(caught, tmp_path, protocol):
    figures = caught
    p = hill_mj.preset("edl")
    if protocol == "isometric":
        trace = hill_mj.isometric(p, duration_s=0.5, meta={"fiber": "edl"})
    else:
        trace = hill_mj.isovelocity(p, 0.3 * p.Vmax_L0_s, meta={"fiber": "edl"})
    plots.plot_trace(trace, tmp_path / "trace.png")
    check(figures["trace.png"])


def test_force_velocity_figure(caught, tmp_path):
    figures = caught
    p = hill_mj.preset("soleus")
    curve = hill_mj.force_velocity(p, np.linspace(0.0, 0.9, 5) * p.Vmax_L0_s, meta={"fiber": "soleus"})
    plots.plot_force_velocity(curve, tmp_path / "fv.png")
    check(figures["fv.png"])


@pytest.mark.parametrize("stimulated", [False, True])
def test_work_loop_figure(caught, tmp_path, stimulated):
    figures = caught
    p = hill_mj.preset("edl")
    kw = dict(activation=hill_mj.Activation(), phase=0.1, duty=0.4) if stimulated else {}
    result = hill_mj.work_loop(p, frequency_Hz=5.0, strain_amplitude_L0=0.05, cycles=4, meta={"fiber": "edl"}, **kw)
    plots.plot_work_loop(result, tmp_path / "loop.png")
    check(figures["loop.png"])


@pytest.mark.parametrize("with_sd", [True, False])
def test_fit_figure(caught, tmp_path, with_sd):
    figures = caught
    p = hill_mj.preset("holmes2006")
    curve = hill_mj.force_velocity(p, np.linspace(0.0, 0.9, 6) * p.Vmax_L0_s)
    sd = np.full(len(curve), 0.01 * p.P0_mN_mm2) if with_sd else None
    fit = fit_hyperbola(curve.velocity_L0_s, curve.force_mN_mm2, sd)
    plots.plot_fit(fit, tmp_path / "fit.png")
    check(figures["fit.png"])


@pytest.fixture(scope="module")
def elbow_runs():
    module = _experiment("elbow")
    return module, {name: run(**module.QUICK[name]) for name, run in module.EXPERIMENTS.items()}


@pytest.mark.parametrize("name", ["isometric", "isotonic", "alternate"])
def test_elbow_figures(elbow_runs, monkeypatch, tmp_path, name):
    module, runs = elbow_runs
    figures = {}
    monkeypatch.setattr(module, "save_figure", _catcher(figures, module.save_figure))
    module.plot(name, runs[name], tmp_path / f"elbow_{name}.png")
    check(figures[f"elbow_{name}.png"])


def test_the_locked_elbow_is_drawn_flat_not_as_a_step(elbow_runs, monkeypatch, tmp_path):
    # The lock holds the angle to ~1e-10 deg; drawn on its own scale that noise looked like a 1e-10 deg
    # "step". The angle axis spans at least ANGLE_RESOLUTION_DEG.
    module, runs = elbow_runs
    angle = runs["isometric"]["angle_deg"]
    assert 0 < np.ptp(angle) < 1e-6
    figures = {}
    monkeypatch.setattr(module, "save_figure", _catcher(figures, module.save_figure))
    module.plot("isometric", runs["isometric"], tmp_path / "iso.png")
    angle_axes = figures["iso.png"].axes[0]
    assert np.ptp(angle_axes.get_ylim()) >= layout.ANGLE_RESOLUTION_DEG
    assert angle_axes.get_ylim()[0] < angle.min() and angle.max() < angle_axes.get_ylim()[1]


@pytest.fixture(scope="module")
def arms_comparisons():
    from hill_mj.limbs.compare import compare
    from hill_mj.models import realistic

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return {s: compare(realistic.path(realistic.ARMS), tendon_strain=s, seconds=0.3, repeats=1, timing_steps=5)
                for s in (0.001, None)}


def test_comparison_figure(arms_comparisons, caught, tmp_path):
    figures = caught
    arms_comparisons[None].plot(tmp_path / "joints.png")
    check(figures["joints.png"])


def test_native_vs_converted_figure(arms_comparisons):
    fig, rows = _experiment("native_vs_converted").draw(arms_comparisons, 3)
    assert len(rows) == 4
    check(fig)


# --- the helpers ------------------------------------------------------------------------------------


def test_floor_limits_widens_only_spans_below_the_resolution():
    lo, hi = layout.floor_limits(-2e-10, 7e-10, min_span=1.0)  # the locked elbow's angle [deg]
    assert hi - lo == pytest.approx(1.0) and (lo + hi) / 2 == pytest.approx(2.5e-10)
    assert layout.floor_limits(-30.0, 50.0, min_span=1.0) == (-30.0, 50.0)  # a real motion, untouched
    # Relative: a force constant at 172 mN/mm² to 1e-12 of itself spans 1e-6 of it; 1 % is left alone.
    lo, hi = layout.floor_limits(172.0, 172.0 + 1.7e-10)
    assert hi - lo == pytest.approx(172.0 * layout.RELATIVE_RESOLUTION, rel=1e-9)
    assert layout.floor_limits(170.0, 172.0) == (170.0, 172.0)


@pytest.mark.parametrize("args, match", [
    ((1.0, 0.0), "lo <= hi"), ((0.0, np.nan), "finite"), ((0.0, 1.0, -1.0), "min_span"),
])
def test_floor_limits_refuses_bad_input(args, match):
    lo, hi, *span = args
    with pytest.raises(ValueError, match=match):
        layout.floor_limits(lo, hi, min_span=span[0] if span else 0.0)


def test_noise_floor_sets_the_axis():
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [0.0, 1e-10, -2e-10], label="noise")
    lo, hi = layout.noise_floor(ax, min_span=1.0)
    assert hi - lo == pytest.approx(1.0)
    with pytest.raises(ValueError, match="axis"):
        layout.noise_floor(ax, axis="z")
    plt.close(fig)


def _full_figure(n=25):
    """One axes with points in every inside legend spot."""
    fig, ax = plt.subplots(figsize=(5, 4))
    g = np.linspace(0, 1, n)
    x, y = np.meshgrid(g, g)
    ax.plot(x.ravel(), y.ravel(), "o", ms=3, label="a grid of points over the whole axes")
    return fig, ax


def test_place_legend_avoids_data_and_goes_outside_when_it_must():
    fig, ax = plt.subplots(figsize=(5, 4))
    x = np.linspace(0, 1, 50)
    ax.plot(x, 1 - 0.1 * x, label="high line")  # runs along the top: the upper spots are taken
    ax.plot(x, 0.1 * x, label="low line")  # and along the bottom
    ax.set_ylim(-0.05, 1.05)
    for loc in ("upper right", "lower left"):  # where matplotlib would put it, it covers a line
        ax.legend(loc=loc)
        assert legend_overlaps(fig)
    layout.place_legend(ax)
    assert legend_overlaps(fig) == []
    renderer = _drawn(fig)
    assert ax.get_window_extent(renderer).contains(*ax.get_legend().get_window_extent(renderer).get_points()[0])
    plt.close(fig)

    fig, ax = _full_figure()
    layout.place_legend(ax)
    renderer = _drawn(fig)
    assert ax.get_legend().get_window_extent(renderer).x0 > ax.get_window_extent(renderer).x1  # beside it
    assert legend_overlaps(fig) == []
    plt.close(fig)


def test_the_checks_see_a_covering_legend_and_an_unlabelled_line():
    # The checks themselves: matplotlib's own legend over a full axes covers points, and a line
    # without a label is reported.
    fig, ax = _full_figure()
    ax.legend(loc="upper right")
    ax.plot([0, 1], [0.5, 0.5])
    _drawn(fig)
    assert legend_overlaps(fig) and unlabelled(fig) and unitless_axes(fig)
    assert layout.covered_data(fig, ax.get_legend().get_window_extent(fig.canvas.get_renderer())) > 0
    plt.close(fig)


def test_place_legend_keeps_clear_of_annotations():
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot([0, 1], [0, 0.2], label="a line low down")
    ax.set_ylim(0, 1)
    note = ax.annotate("a note where the legend would go", (0.98, 0.95), xycoords="axes fraction", ha="right",
                       va="top")
    layout.place_legend(ax)
    renderer = _drawn(fig)
    assert not ax.get_legend().get_window_extent(renderer).overlaps(note.get_window_extent(renderer))
    assert legend_overlaps(fig) == []
    plt.close(fig)
