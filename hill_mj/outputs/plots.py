"""matplotlib figures of Traces, force–velocity tables, fits and the paper's figures, saved
atomically; nothing here steps MuJoCo.

Each figure has a ``draw_*`` function that returns the Figure (what the tests inspect) and a
function that draws and saves it. Every axis is labelled with its unit ("[1]" for a ratio), every
line and marker is labelled, legends go where :func:`hill_mj.outputs.layout.place_legend` finds no data,
and :func:`hill_mj.outputs.layout.noise_floor` keeps rounding noise from being drawn as motion.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: figures are files, never windows

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hill_mj.physics import energetics, hill  # noqa: E402
from hill_mj._io import atomic_path  # noqa: E402
from hill_mj.outputs.layout import noise_floor, place_legend  # noqa: E402
from hill_mj.outputs.trace import ForceVelocityCurve, Trace  # noqa: E402

__all__ = [
    "save_figure", "finish",
    "draw_trace", "plot_trace", "draw_force_velocity", "plot_force_velocity", "draw_fit", "plot_fit", "draw_work_loop", "plot_work_loop",
    "draw_figure2", "figure2_force_velocity", "draw_figure3", "figure3_power_velocity",
    "draw_figure4", "figure4_isometric", "draw_figure5", "figure5_energetics",
]


def save_figure(fig: plt.Figure, path: str | os.PathLike, *, dpi: int = 150) -> Path:
    """Save ``fig`` to ``path`` (format from the suffix) atomically, and close it."""
    path = Path(path)
    try:
        with atomic_path(path, "figure") as tmp:
            fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return path


def finish(fig: plt.Figure, legends=(), *, floors=None, fontsize: float = 8, **legend_kw) -> plt.Figure:
    """The last step of every figure: :func:`noise_floor` on every axes (``floors`` maps an axes to
    its ``min_span`` in its y unit; the others get the relative floor only), then a legend on each
    axes of ``legends`` where it covers no data. Returns ``fig``."""
    floors = floors or {}
    for ax in fig.axes:
        noise_floor(ax, min_span=floors.get(ax, 0.0))
    fig.canvas.draw()  # the limits final, once for all the legends
    for ax in legends:
        place_legend(ax, fontsize=fontsize, draw=False, **legend_kw)
    return fig


def draw_trace(trace: Trace, *, title: str | None = None) -> plt.Figure:
    """Lengths, force (with the closed-form isometric rise for an isometric run) and heat against time."""
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 7.5), sharex=True)
    t = trace.time_s
    axes[0].plot(t, trace.length_L0, label="MTU length L")
    axes[0].plot(t, trace.ce_length_L0, label="CE length Lce")
    axes[0].plot(t, trace.se_length_L0, label="SE length Lse")
    axes[0].set_ylabel("length [L0]")
    axes[1].plot(t, trace.force_mN_mm2, label="MuJoCo")
    if trace.meta.get("protocol") == "isometric":
        axes[1].plot(t, hill.isometric_force(trace.params, t), "k--", lw=1, label="closed form")
    axes[1].set_ylabel("force P [mN/mm²]")
    axes[2].plot(t, trace.heat_mJ_g, label="heat")
    axes[2].plot(t, trace.work_mJ_g, label="work at MTU ends")
    axes[2].set_ylabel("energy [mJ/g]")
    axes[2].set_xlabel("time [s]")
    fig.suptitle(title or f"{trace.meta.get('fiber', '')} {trace.meta.get('protocol', '')}".strip())
    return finish(fig, axes)


def plot_trace(trace: Trace, path: str | os.PathLike, *, title: str | None = None) -> Path:
    """:func:`draw_trace` saved to ``path``."""
    return save_figure(draw_trace(trace, title=title), path)


def draw_force_velocity(curve: ForceVelocityCurve, *, title: str | None = None) -> plt.Figure:
    """Steady force and power against velocity: simulated points over Hill's hyperbola."""
    p = curve.params
    v = np.linspace(0, p.Vmax_L0_s, 400)
    fig, (ax_f, ax_p) = plt.subplots(1, 2, figsize=(10, 4))
    ax_f.plot(v, hill.steady_force(p, v), "k-", lw=1, label="Hill's hyperbola")
    ax_f.plot(curve.velocity_L0_s, curve.force_mN_mm2, "o", label="MuJoCo, steady force")
    ax_f.set_xlabel("shortening velocity v [L0/s]")
    ax_f.set_ylabel("force P [mN/mm²]")
    ax_p.plot(v, energetics.to_mW_per_g(p, hill.power(p, v)), "k-", lw=1, label="P(v)·v")
    ax_p.plot(curve.velocity_L0_s, curve.power_mW_g, "o", label="MuJoCo")
    ax_p.set_xlabel("shortening velocity v [L0/s]")
    ax_p.set_ylabel("power [mW/g]")
    fig.suptitle(title or f"{curve.meta.get('fiber', '')} force–velocity".strip())
    fig.tight_layout()
    return finish(fig, (ax_f, ax_p))


def plot_force_velocity(curve: ForceVelocityCurve, path: str | os.PathLike, *, title: str | None = None) -> Path:
    """:func:`draw_force_velocity` saved to ``path``."""
    return save_figure(draw_force_velocity(curve, title=title), path)


def draw_fit(fit, *, title: str = "Hill hyperbola fitted to force–velocity data") -> plt.Figure:
    """Data (with SDs), the fitted hyperbola, and the residuals below it."""
    fig, (ax, ax_r) = plt.subplots(2, 1, figsize=(6.5, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    v = np.linspace(0, max(fit.Vmax_L0_s, fit.velocity_L0_s.max()), 400)
    errors = fit.force_sd if fit.force_sd is not None else None
    with_sd = " ± SD" if errors is not None else ""
    ax.errorbar(fit.velocity_L0_s, fit.force_mN_mm2, yerr=errors, fmt="o", capsize=3, label=f"data{with_sd}")
    s = fit.summary()
    ax.plot(v, fit.force(v), "k-", lw=1,
            label=f"fit: P0 = {s['P0'][0]:.4g} ± {s['P0'][1]:.2g} mN/mm², a/P0 = {s['a/P0'][0]:.3g} ± "
                  f"{s['a/P0'][1]:.2g},\n     b = {s['b'][0]:.3g} ± {s['b'][1]:.2g} L0/s, Vmax = {s['Vmax'][0]:.3g} L0/s")
    ax.set_ylabel("force P [mN/mm²]")
    lowest = np.min(fit.force_mN_mm2 - (errors if errors is not None else 0.0))
    ax.set_ylim(bottom=min(0.0, 1.1 * lowest))  # a slightly negative (noisy) force near Vmax stays in view
    ax.set_title(title)
    ax_r.axhline(0, color="k", lw=0.8, label="zero residual")
    ax_r.errorbar(fit.velocity_L0_s, fit.residuals_mN_mm2, yerr=errors, fmt="o", capsize=3,
                  label=f"data − fit{with_sd}")
    ax_r.set_xlabel("shortening velocity v [L0/s]")
    ax_r.set_ylabel("residual [mN/mm²]")
    return finish(fig, (ax, ax_r))


def plot_fit(fit, path: str | os.PathLike, *, title: str = "Hill hyperbola fitted to force–velocity data") -> Path:
    """:func:`draw_fit` saved to ``path``."""
    return save_figure(draw_fit(fit, title=title), path)


def draw_work_loop(result, *, title: str | None = None) -> plt.Figure:
    """A work loop (:class:`hill_mj.protocols.workloop.WorkLoop`): force against MTU length, every cycle (the last in
    colour, arrows along its direction, the sign of its net work labelled), and the net work per cycle."""
    tr = result.trace
    fig, (ax_l, ax_w) = plt.subplots(1, 2, figsize=(11, 4.6), gridspec_kw={"width_ratios": [1.25, 1]})
    if result.cycles > 1:  # the earlier cycles as one line, broken between cycles
        pieces = [(tr.length_L0[result.cycle_samples(k)], tr.force_mN_mm2[result.cycle_samples(k)])
                  for k in range(result.cycles - 1)]
        ax_l.plot(np.concatenate([np.append(L, np.nan) for L, _ in pieces]),
                  np.concatenate([np.append(P, np.nan) for _, P in pieces]), color="0.75", lw=0.8,
                  label="earlier cycles")
    sl = result.cycle_samples(-1)
    L, P = tr.length_L0[sl], tr.force_mN_mm2[sl]
    work, power = result.net_work_mJ_g[-1], result.mean_power_mW_g[-1]
    periodic = "periodic" if result.steady else "NOT periodic"
    ax_l.plot(L, P, color="tab:red", lw=1.6, label=f"cycle {result.cycles} ({periodic})")
    if tr.excitation is not None:  # the stimulated part of the last cycle
        on = tr.excitation[sl] > 0
        ax_l.plot(np.where(on, L, np.nan), np.where(on, P, np.nan), color="k", lw=4, alpha=0.45, solid_capstyle="butt",
                  label="stimulus on")
    for fraction in (0.125, 0.375, 0.625, 0.875):  # arrows along the last cycle's direction
        i = int(fraction * (len(L) - 1))
        j = min(i + max(1, len(L) // 40), len(L) - 1)
        ax_l.annotate("", xy=(L[j], P[j]), xytext=(L[i], P[i]),
                      arrowprops=dict(arrowstyle="-|>", color="tab:red", lw=1.4, mutation_scale=14))
    ax_l.plot([L[0]], [P[0]], "o", color="tab:red", ms=5, label="cycle start (L0, lengthening)")
    sense = ("anticlockwise: net work done by the muscle" if work > 0 else
             "clockwise: net work absorbed by the muscle")
    ax_l.set_title(f"{sense}\nnet work {work:.4g} mJ/g, mean power {power:.4g} mW/g (cycle {result.cycles})",
                   fontsize=9)
    ax_l.set_xlabel("MTU length L [L0]")
    ax_l.set_ylabel("force P [mN/mm²]")
    ok = result.periodic
    cycles = result.cycle
    ax_w.plot(cycles, result.net_work_mJ_g, "-", color="0.6", lw=0.8, label="net work, cycle by cycle")
    ax_w.plot(cycles[ok], result.net_work_mJ_g[ok], "o", color="tab:blue", label="periodic")
    ax_w.plot(cycles[~ok], result.net_work_mJ_g[~ok], "o", mfc="white", color="tab:blue", label="not periodic")
    ax_w.axhline(0.0, color="k", lw=0.6, label="zero net work")
    ax_w.set_xlabel("cycle [1]")
    ax_w.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax_w.set_ylabel("net work per cycle [mJ/g]  (> 0: done by the muscle)")
    m = result.meta
    stimulus = m.get("stimulus")
    how = ("maximal activation" if not stimulus else
           f"stimulated {stimulus['phase']:g}–{stimulus['phase'] + stimulus['duty']:g} of the cycle")
    fig.suptitle(title or f"{m.get('fiber', '')} work loop: {result.frequency_Hz:g} Hz, amplitude "
                          f"{result.strain_amplitude_L0:g} L0, {how}, dt = {m['dt_s']:g} s "
                          f"({m['integrator']})".strip(), y=1.04)
    return finish(fig, (ax_l, ax_w))


def plot_work_loop(result, path: str | os.PathLike, *, title: str | None = None) -> Path:
    """:func:`draw_work_loop` saved to ``path``."""
    return save_figure(draw_work_loop(result, title=title), path)


# --- the paper's figures -----------------------------------------------------------------------

_FIBER_COLOURS = {"soleus": "tab:red", "edl": "tab:blue"}
_FIBER_NAMES = {"soleus": "soleus (slow)", "edl": "EDL (fast)"}


def _name(fiber: str) -> str:
    return _FIBER_NAMES.get(fiber, fiber)


def draw_figure2(fibers) -> plt.Figure:
    """Fig. 2: P/P0 against V/Vmax, simulated steady forces over Hill's hyperbola from Barclay's constants."""
    from hill_mj.physics.params import preset

    fig, axes = plt.subplots(1, len(fibers), figsize=(5 * len(fibers), 4.2), sharey=True, squeeze=False)
    for ax, (letter, (fiber, r)) in zip(axes[0], zip("AB", fibers.items())):
        ref = preset(fiber)
        x = np.linspace(0, 1, 400)
        ax.plot(x, hill.steady_force(ref, x * ref.Vmax_L0_s) / ref.P0_mN_mm2, "k-", lw=1,
                label=f"Hill's hyperbola, Barclay 1993 constants\n(a/P0 = {ref.a_rel:g}, b = {ref.b_L0_s:g} L0/s)")
        ax.plot(r.curve.velocity_L0_s / ref.Vmax_L0_s, r.curve.force_mN_mm2 / ref.P0_mN_mm2, "o",
                color=_FIBER_COLOURS.get(fiber), label=f"MuJoCo, steady force ({len(r.curve)} clamps)")
        ax.set_title(f"{letter}  {_name(fiber)}", loc="left")
        ax.set_xlabel(f"V / Vmax [1]  (Vmax = {ref.Vmax_L0_s:.3g} L0/s)")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.05)
    axes[0][0].set_ylabel("P / P0 [1]")
    fig.suptitle("Force–velocity: simulated isovelocity clamps against Hill's hyperbola")
    fig.tight_layout()
    return finish(fig, axes[0])


def figure2_force_velocity(fibers, path: str | os.PathLike) -> Path:
    """:func:`draw_figure2` saved to ``path``."""
    return save_figure(draw_figure2(fibers), path)


def draw_figure3(fibers) -> plt.Figure:
    """Fig. 3: power in mW/g (from the physics) against V/Vmax; model peak and reported peaks marked."""
    from hill_mj.physics.params import preset
    from hill_mj.physics.references import BARCLAY_1993

    fig, ax = plt.subplots(figsize=(7, 4.8))
    for fiber, r in fibers.items():
        ref, colour = preset(fiber), _FIBER_COLOURS.get(fiber)
        x = np.linspace(0, 1, 400)
        ax.plot(r.curve.velocity_L0_s / ref.Vmax_L0_s, r.curve.power_mW_g, "o", color=colour,
                label=f"{_name(fiber)}: MuJoCo, steady power")
        ax.plot(x, energetics.to_mW_per_g(r.params, r.fit.force(x * ref.Vmax_L0_s) * x * ref.Vmax_L0_s), "-",
                color=colour, lw=1, alpha=0.7, label=f"{_name(fiber)}: hyperbola fitted to the points")
        ax.plot([r.peak_velocity_L0_s / ref.Vmax_L0_s], [r.peak_power_mW_g], "*", ms=14, color=colour, mec="k",
                label=f"{_name(fiber)}: model peak {r.peak_power_mW_g:.1f} mW/g")
        reported = BARCLAY_1993.get(fiber, {}).get("peak_power")
        if reported is not None:
            ax.axhline(reported.value, color=colour, ls="--", lw=1.2,
                       label=f"{_name(fiber)}: reported peak {reported.value:g} mW/g "
                             f"(model {100 * (r.peak_power_mW_g / reported.value - 1):+.0f} %)")
    ax.set_xlabel("V / Vmax [1]  (Vmax from Barclay 1993 constants)")
    ax.set_ylabel("power [mW/g]  (stress × strain rate ÷ 1060 kg/m³)")
    ax.set_xlim(0, 1)
    ax.set_ylim(bottom=0)
    ax.set_title("Power–velocity: not rescaled to the reported peaks")
    return finish(fig, (ax,))


def figure3_power_velocity(fibers, path: str | os.PathLike) -> Path:
    """:func:`draw_figure3` saved to ``path``."""
    return save_figure(draw_figure3(fibers), path)


def draw_figure4(fibers) -> plt.Figure:
    """Fig. 4: isometric tetanus force (A) and heat (B); heat slopes after the plateau vs measured rates."""
    from hill_mj.physics.references import BARCLAY_1993

    fig, (ax_f, ax_h) = plt.subplots(1, 2, figsize=(11, 4.2))
    for fiber, r in fibers.items():
        tr, colour = r.isometric, _FIBER_COLOURS.get(fiber)
        ax_f.plot(tr.time_s, tr.force_mN_mm2, color=colour, label=f"{_name(fiber)}, MuJoCo")
        ax_h.plot(tr.time_s, tr.heat_mJ_g, color=colour,
                  label=f"{_name(fiber)}, MuJoCo: slope {r.isometric_heat_rate_mW_g:.1f} mW/g")
    for fiber, r in fibers.items():  # the references over the simulations, and after them in the legends
        tr = r.isometric
        ax_f.plot(tr.time_s, hill.isometric_force(r.params, tr.time_s), "k:", lw=1, label="closed form t(P)")
        reported = BARCLAY_1993.get(fiber, {}).get("isometric_heat_rate")
        if reported is not None:
            t0, t1 = r.heat_slope_window_s
            h0 = float(np.interp(t0, tr.time_s, tr.heat_mJ_g))
            h1 = h0 + reported.value * (t1 - t0)
            ax_h.plot([t0, t1], [h0, h1], "--", color="k", lw=1.2, label="measured isometric heat rate (Barclay 1993)")
            ax_h.annotate(f"measured {reported.value:g} mW/g", (t0, h0), textcoords="offset points",
                          xytext=(-6, 6), ha="right", fontsize=8)
    ax_f.set_title("A  isometric tetanus force", loc="left")
    ax_f.set_xlabel("time [s]")
    ax_f.set_ylabel("force P [mN/mm²]")
    ax_h.set_title("B  heat (dashed: measured isometric heat rate after the plateau)", loc="left", fontsize=10)
    ax_h.set_xlabel("time [s]")
    ax_h.set_ylabel("heat [mJ/g]")
    fig.tight_layout()
    return finish(fig, (ax_f, ax_h))


def figure4_isometric(fibers, path: str | os.PathLike) -> Path:
    """:func:`draw_figure4` saved to ``path``."""
    return save_figure(draw_figure4(fibers), path)


_HEAT_STYLES = {  # heat model -> (colour, line style, marker), the same in every panel of Fig. 5
    "hill1938": ("k", "-", "o"),
    "shortening_heat": ("tab:orange", "--", "s"),
    "umberger2003": ("tab:green", ":", "^"),
}


#: Fig. 5's y axes reach this multiple of their highest point, leaving the legends room inside.
FIG5_HEADROOM = 1.3


def draw_figure5(fibers) -> plt.Figure:
    """Fig. 5: mechanical efficiency (top row) and energy rate over the isometric rate (bottom row)
    against V/Vmax, one column per fibre, one line per heat model, with Barclay's peak efficiencies
    (1996) and 0.95 Vmax energy ratios (1993)."""
    from hill_mj.physics.params import preset
    from hill_mj.physics.references import BARCLAY_1993, BARCLAY_1996

    fig, axes = plt.subplots(2, len(fibers), figsize=(5.2 * len(fibers), 8), sharex=True, squeeze=False)
    for col, (fiber, r) in enumerate(fibers.items()):
        ax_e, ax_r = axes[0][col], axes[1][col]
        ref = preset(fiber)
        for option, er in r.energetics.items():
            colour, ls, marker = _HEAT_STYLES.get(option, ("tab:gray", "-", "o"))
            x = er.curve.velocity_L0_s / ref.Vmax_L0_s
            ax_e.plot(x, er.efficiency, ls, marker=marker, ms=4, color=colour,
                      label=f"{option}: peak {er.peak_efficiency:.3f}")
            ax_r.plot(x, er.energy_rate_ratio, ls, marker=marker, ms=4, color=colour, label=option)
        peak = BARCLAY_1996.get(fiber, {}).get("peak_efficiency")
        if peak is not None:
            ax_e.axhline(peak.value, color=_FIBER_COLOURS.get(fiber, "tab:gray"), lw=2, alpha=0.4,
                         label=f"Barclay 1996 peak {peak.value:g} (25 °C)")
        ratio = BARCLAY_1993.get(fiber, {}).get("energy_rate_ratio_095")
        if ratio is not None:
            ax_r.errorbar([0.95], [ratio.value], yerr=[ratio.spread], fmt="D", ms=8,
                          color=_FIBER_COLOURS.get(fiber, "tab:gray"), mec="k", capsize=4,
                          label=f"Barclay 1993, {ratio.value:g} ± {ratio.spread:g}")
        letter = "AB"[col] if col < 2 else str(col + 1)
        ax_e.set_title(f"{letter}1  {_name(fiber)}: mechanical efficiency", loc="left", fontsize=10)
        ax_r.set_title(f"{letter}2  {_name(fiber)}: energy rate ratio", loc="left", fontsize=10)
        ax_e.set_ylabel("efficiency = work / (heat + work) [1]")
        ax_r.set_ylabel("(heat rate + power) / isometric heat rate [1]")
        ax_r.set_xlabel("V / Vmax [1]  (Vmax from Barclay 1993 constants)")
        ax_r.set_xlim(0, 1)
    for row in axes:  # one scale per row, so the fibres compare at a glance, with room for the legends
        top = FIG5_HEADROOM * max(ax.dataLim.y1 for ax in row)
        for ax in row:
            ax.set_ylim(0, top)
    fig.suptitle("Energetics of the three heat models (--energetics) against Barclay's measurements")
    fig.tight_layout()
    return finish(fig, [ax for row in axes for ax in row])


def figure5_energetics(fibers, path: str | os.PathLike) -> Path:
    """:func:`draw_figure5` saved to ``path``."""
    return save_figure(draw_figure5(fibers), path)
