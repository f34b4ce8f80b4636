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
