"""matplotlib figures of Traces and force–velocity tables, saved atomically; nothing here steps MuJoCo."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: figures are files, never windows

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hill_mj import energetics, hill  # noqa: E402
from hill_mj._io import atomic_path  # noqa: E402
from hill_mj.trace import ForceVelocityCurve, Trace  # noqa: E402

__all__ = ["save_figure", "plot_trace", "plot_force_velocity"]


def save_figure(fig: plt.Figure, path: str | os.PathLike, *, dpi: int = 150) -> Path:
    """Save ``fig`` to ``path`` (format from the suffix) atomically, and close it."""
    path = Path(path)
    try:
        with atomic_path(path, "figure") as tmp:
            fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return path


def plot_trace(trace: Trace, path: str | os.PathLike, *, title: str | None = None) -> Path:
    """Lengths, force (with the closed-form isometric rise for an isometric run) and heat against time."""
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 7.5), sharex=True)
    t = trace.time_s
    axes[0].plot(t, trace.length_L0, label="MTU L")
    axes[0].plot(t, trace.ce_length_L0, label="CE Lce")
    axes[0].plot(t, trace.se_length_L0, label="SE Lse")
    axes[0].set_ylabel("length [L0]")
    axes[0].legend(loc="best")
    axes[1].plot(t, trace.force_mN_mm2, label="MuJoCo")
    if trace.meta.get("protocol") == "isometric":
        axes[1].plot(t, hill.isometric_force(trace.params, t), "k--", lw=1, label="closed form")
        axes[1].legend(loc="lower right")
    axes[1].set_ylabel("force P [mN/mm²]")
    axes[2].plot(t, trace.heat_mJ_g, label="heat")
    axes[2].plot(t, trace.work_mJ_g, label="work at MTU ends")
    axes[2].set_ylabel("energy [mJ/g]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="best")
    fig.suptitle(title or f"{trace.meta.get('fiber', '')} {trace.meta.get('protocol', '')}".strip())
    return save_figure(fig, path)


def plot_force_velocity(curve: ForceVelocityCurve, path: str | os.PathLike, *, title: str | None = None) -> Path:
    """Steady force and power against velocity: simulated points over Hill's hyperbola."""
    p = curve.params
    v = np.linspace(0, p.Vmax_L0_s, 400)
    fig, (ax_f, ax_p) = plt.subplots(1, 2, figsize=(10, 4))
    ax_f.plot(v, hill.steady_force(p, v), "k-", lw=1, label="Hill's hyperbola")
    ax_f.plot(curve.velocity_L0_s, curve.force_mN_mm2, "o", label="MuJoCo, steady force")
    ax_f.set_xlabel("shortening velocity v [L0/s]")
    ax_f.set_ylabel("force P [mN/mm²]")
    ax_f.legend(loc="best")
    ax_p.plot(v, energetics.to_mW_per_g(p, hill.power(p, v)), "k-", lw=1, label="P(v)·v")
    ax_p.plot(curve.velocity_L0_s, curve.power_mW_g, "o", label="MuJoCo")
    ax_p.set_xlabel("shortening velocity v [L0/s]")
    ax_p.set_ylabel("power [mW/g]")
    ax_p.legend(loc="best")
    fig.suptitle(title or f"{curve.meta.get('fiber', '')} force–velocity".strip())
    return save_figure(fig, path)


# --- the paper's figures -----------------------------------------------------------------------

_FIBER_COLOURS = {"soleus": "tab:red", "edl": "tab:blue"}
_FIBER_NAMES = {"soleus": "soleus (slow)", "edl": "EDL (fast)"}


def figure2_force_velocity(fibers, path: str | os.PathLike) -> Path:
    """Fig. 2: P/P0 against V/Vmax, simulated steady forces over Hill's hyperbola from Barclay's constants."""
    from hill_mj.params import preset

    fig, axes = plt.subplots(1, len(fibers), figsize=(5 * len(fibers), 4.2), sharey=True, squeeze=False)
    for ax, (letter, (fiber, r)) in zip(axes[0], zip("AB", fibers.items())):
        ref = preset(fiber)
        x = np.linspace(0, 1, 400)
        ax.plot(x, hill.steady_force(ref, x * ref.Vmax_L0_s) / ref.P0_mN_mm2, "k-", lw=1,
                label=f"Hill's hyperbola, Barclay 1993 constants\n(a/P0 = {ref.a_rel:g}, b = {ref.b_L0_s:g} L0/s)")
        ax.plot(r.curve.velocity_L0_s / ref.Vmax_L0_s, r.curve.force_mN_mm2 / ref.P0_mN_mm2, "o",
                color=_FIBER_COLOURS.get(fiber), label=f"MuJoCo, steady force ({len(r.curve)} clamps)")
        ax.set_title(f"{letter}  {_FIBER_NAMES.get(fiber, fiber)}", loc="left")
        ax.set_xlabel(f"V / Vmax  (Vmax = {ref.Vmax_L0_s:.3g} L0/s)")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.05)
        ax.legend(loc="upper right", fontsize=8)
    axes[0][0].set_ylabel("P / P0")
    fig.suptitle("Force–velocity: simulated isovelocity clamps against Hill's hyperbola")
    return save_figure(fig, path)


def figure3_power_velocity(fibers, path: str | os.PathLike) -> Path:
    """Fig. 3: power in mW/g (from the physics) against V/Vmax; model peak and reported peaks marked."""
    from hill_mj.params import preset
    from hill_mj.references import BARCLAY_1993

    fig, ax = plt.subplots(figsize=(7, 4.8))
    for fiber, r in fibers.items():
        ref, colour = preset(fiber), _FIBER_COLOURS.get(fiber)
        x = np.linspace(0, 1, 400)
        ax.plot(x, energetics.to_mW_per_g(r.params, r.fit.force(x * ref.Vmax_L0_s) * x * ref.Vmax_L0_s), "-",
                color=colour, lw=1, alpha=0.7)
        ax.plot(r.curve.velocity_L0_s / ref.Vmax_L0_s, r.curve.power_mW_g, "o", color=colour,
                label=f"{_FIBER_NAMES.get(fiber, fiber)}: MuJoCo (line: fitted hyperbola)")
        ax.plot([r.peak_velocity_L0_s / ref.Vmax_L0_s], [r.peak_power_mW_g], "*", ms=14, color=colour, mec="k",
                label=f"model peak {r.peak_power_mW_g:.1f} mW/g")
        reported = BARCLAY_1993.get(fiber, {}).get("peak_power")
        if reported is not None:
            ax.axhline(reported.value, color=colour, ls="--", lw=1.2,
                       label=f"reported peak {reported.value:g} mW/g "
                             f"(model {100 * (r.peak_power_mW_g / reported.value - 1):+.0f} %)")
    ax.set_xlabel("V / Vmax  (Vmax from Barclay 1993 constants)")
    ax.set_ylabel("power [mW/g]  (stress × strain rate ÷ 1060 kg/m³)")
    ax.set_xlim(0, 1)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("Power–velocity: not rescaled to the reported peaks")
    return save_figure(fig, path)


def figure4_isometric(fibers, path: str | os.PathLike) -> Path:
    """Fig. 4: isometric tetanus force (A) and heat (B); heat slopes after the plateau vs measured rates."""
    from hill_mj.references import BARCLAY_1993

    fig, (ax_f, ax_h) = plt.subplots(1, 2, figsize=(11, 4.2))
    for fiber, r in fibers.items():
        tr, colour = r.isometric, _FIBER_COLOURS.get(fiber)
        ax_f.plot(tr.time_s, tr.force_mN_mm2, color=colour, label=f"{_FIBER_NAMES.get(fiber, fiber)}, MuJoCo")
        ax_f.plot(tr.time_s, hill.isometric_force(r.params, tr.time_s), "k:", lw=1)
        ax_h.plot(tr.time_s, tr.heat_mJ_g, color=colour,
                  label=f"{_FIBER_NAMES.get(fiber, fiber)}: slope {r.isometric_heat_rate_mW_g:.1f} mW/g")
        reported = BARCLAY_1993.get(fiber, {}).get("isometric_heat_rate")
        if reported is not None:
            t0, t1 = r.heat_slope_window_s
            h0 = float(np.interp(t0, tr.time_s, tr.heat_mJ_g))
            h1 = h0 + reported.value * (t1 - t0)
            ax_h.plot([t0, t1], [h0, h1], "--", color="k", lw=1.2)
            ax_h.annotate(f"measured {reported.value:g} mW/g", (t0, h0), textcoords="offset points",
                          xytext=(-6, 6), ha="right", fontsize=8)
    ax_f.plot([], [], "k:", lw=1, label="closed form t(P)")
    ax_f.set_title("A  isometric tetanus force", loc="left")
    ax_f.set_xlabel("time [s]")
    ax_f.set_ylabel("force P [mN/mm²]")
    ax_f.legend(fontsize=8, loc="lower right")
    ax_h.set_title("B  heat (dashed: measured isometric heat rate after the plateau)", loc="left", fontsize=10)
    ax_h.set_xlabel("time [s]")
    ax_h.set_ylabel("heat [mJ/g]")
    ax_h.legend(fontsize=8, loc="upper left")
    return save_figure(fig, path)


def plot_fit(fit, path: str | os.PathLike, *, title: str = "Hill hyperbola fitted to force–velocity data") -> Path:
    """Data (with SDs), the fitted hyperbola, and the residuals below it."""
    fig, (ax, ax_r) = plt.subplots(2, 1, figsize=(6.5, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    v = np.linspace(0, max(fit.Vmax_L0_s, fit.velocity_L0_s.max()), 400)
    errors = fit.force_sd if fit.force_sd is not None else None
    ax.errorbar(fit.velocity_L0_s, fit.force_mN_mm2, yerr=errors, fmt="o", capsize=3, label="data")
    s = fit.summary()
    ax.plot(v, fit.force(v), "k-", lw=1,
            label=f"fit: P0 = {s['P0'][0]:.4g} ± {s['P0'][1]:.2g} mN/mm², a/P0 = {s['a/P0'][0]:.3g} ± "
                  f"{s['a/P0'][1]:.2g},\n     b = {s['b'][0]:.3g} ± {s['b'][1]:.2g} L0/s, Vmax = {s['Vmax'][0]:.3g} L0/s")
    ax.set_ylabel("force P [mN/mm²]")
    lowest = np.min(fit.force_mN_mm2 - (errors if errors is not None else 0.0))
    ax.set_ylim(bottom=min(0.0, 1.1 * lowest))  # a slightly negative (noisy) force near Vmax stays in view
    ax.legend(fontsize=8)
    ax.set_title(title)
    ax_r.axhline(0, color="k", lw=0.8)
    ax_r.errorbar(fit.velocity_L0_s, fit.residuals_mN_mm2, yerr=errors, fmt="o", capsize=3)
    ax_r.set_xlabel("shortening velocity v [L0/s]")
    ax_r.set_ylabel("residual [mN/mm²]")
    return save_figure(fig, path)


def figure5_energetics(fibers, path: str | os.PathLike) -> Path:
    """Fig. 5: mechanical efficiency (A) and energy rate over the isometric rate (B) against V/Vmax,
    for each heat model, with Barclay's peak efficiencies (1996) and 0.95 Vmax energy ratios (1993)."""
    from hill_mj.params import preset
    from hill_mj.references import BARCLAY_1993, BARCLAY_1996

    styles = {"hill1938": "-", "shortening_heat": "--", "umberger2003": ":"}
    markers = {"hill1938": "o", "shortening_heat": "s", "umberger2003": "^"}
    fig, (ax_e, ax_r) = plt.subplots(1, 2, figsize=(12, 4.6))
    for fiber, r in fibers.items():
        ref, colour = preset(fiber), _FIBER_COLOURS.get(fiber)
        for option, er in r.energetics.items():
            x = er.curve.velocity_L0_s / ref.Vmax_L0_s
            label = f"{_FIBER_NAMES.get(fiber, fiber)}, {option}"
            ax_e.plot(x, er.efficiency, styles.get(option, "-"), marker=markers.get(option, "o"), ms=4,
                      color=colour, label=f"{label}: peak {er.peak_efficiency:.3f}")
            ax_r.plot(x, er.energy_rate_ratio, styles.get(option, "-"), marker=markers.get(option, "o"), ms=4,
                      color=colour, label=label)
        peak = BARCLAY_1996.get(fiber, {}).get("peak_efficiency")
        if peak is not None:
            ax_e.axhline(peak.value, color=colour, lw=2, alpha=0.35,
                         label=f"{_FIBER_NAMES.get(fiber, fiber)}: Barclay 1996 peak {peak.value:g} (25 °C)")
        ratio = BARCLAY_1993.get(fiber, {}).get("energy_rate_ratio_095")
        if ratio is not None:
            ax_r.errorbar([0.95], [ratio.value], yerr=[ratio.spread], fmt="D", ms=8, color=colour, mec="k", capsize=4,
                          label=f"{_FIBER_NAMES.get(fiber, fiber)}: Barclay 1993, {ratio.value:g} ± {ratio.spread:g}")
    ax_e.set_title("A  mechanical efficiency = work / (heat + work)", loc="left")
    ax_e.set_xlabel("V / Vmax  (Vmax from Barclay 1993 constants)")
    ax_e.set_ylabel("efficiency")
    ax_e.set_xlim(0, 1)
    ax_e.set_ylim(bottom=0)
    ax_e.legend(fontsize=7, loc="upper right")
    ax_r.set_title("B  (heat rate + power) / isometric heat rate", loc="left")
    ax_r.set_xlabel("V / Vmax")
    ax_r.set_ylabel("energy rate ratio")
    ax_r.set_xlim(0, 1)
    ax_r.set_ylim(bottom=0)
    ax_r.legend(fontsize=7, loc="lower right")
    return save_figure(fig, path)
