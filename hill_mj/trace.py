"""Results of protocols, with units: a time series (Trace) and a force–velocity table, and their CSVs."""

from __future__ import annotations

import csv
import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from hill_mj import energetics, hill
from hill_mj._io import atomic_open
from hill_mj.params import HillParams

__all__ = ["Trace", "ForceVelocityCurve", "TRACE_COLUMNS", "FORCE_VELOCITY_COLUMNS", "STEADY_COLUMN"]

#: CSV columns of a time series, in order.
TRACE_COLUMNS = (
    "time_s",
    "length_L0",
    "ce_length_L0",
    "se_length_L0",
    "force_mN_mm2",
    "ce_velocity_L0_s",
    "heat_mJ_g",
    "power_mW_g",
)
#: CSV columns of a force–velocity table, in order.
FORCE_VELOCITY_COLUMNS = ("velocity_L0_s", "velocity_rel", "force_mN_mm2", "force_rel", "power_mW_g")
#: Column added to a force–velocity CSV when any of its forces is not steady: 1 steady, 0 not.
STEADY_COLUMN = "steady"

_CSV_FORMAT = "{:.12g}"


def _write_csv(path: str | os.PathLike, columns: tuple[str, ...], arrays: list[np.ndarray], what: str) -> Path:
    with atomic_open(path, what, newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in zip(*arrays):
            writer.writerow([_CSV_FORMAT.format(x) for x in row])
    return Path(path)


@dataclasses.dataclass(frozen=True, eq=False)
class Trace:
    """The state of one MTU sampled at every step start (and after the last step).

    Arrays are 1-D, one entry per sample. ``velocity_L0_s`` is the MTU shortening velocity the
    clamp imposed over the step that follows each sample (-dL/dt); power is P times it.
    Energies and powers are per unit mass, converted with the muscle's density.
    """

    params: HillParams
    time_s: np.ndarray
    length_L0: np.ndarray
    ce_length_L0: np.ndarray
    force_mN_mm2: np.ndarray
    velocity_L0_s: np.ndarray
    heat_density: np.ndarray  # mN/mm²·L0 (kJ/m³), as MuJoCo integrated it in d.act
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)
    heat_model: energetics.HeatModel = dataclasses.field(default_factory=energetics.Hill1938)

    # --- derived, all in the units their names carry -------------------------------------------
    @property
    def se_length_L0(self) -> np.ndarray:
        return self.length_L0 - self.ce_length_L0

    @property
    def ce_velocity_L0_s(self) -> np.ndarray:
        """CE shortening velocity on Hill's curve at the sampled force, L0/s."""
        return hill.ce_velocity(self.params, self.force_mN_mm2)

    @property
    def heat_mJ_g(self) -> np.ndarray:
        """Heat produced since t = 0, mJ/g."""
        return energetics.to_mJ_per_g(self.params, self.heat_density)

    @property
    def heat_rate_mW_g(self) -> np.ndarray:
        """Heat rate of the run's heat model at the sampled CE velocity (Hill 1938: k + a v_ce), mW/g."""
        return energetics.to_mW_per_g(self.params, self.heat_model.heat_rate(self.params, self.ce_velocity_L0_s))

    @property
    def power_mW_g(self) -> np.ndarray:
        """Mechanical power delivered at the MTU ends, P·v, mW/g."""
        return energetics.to_mW_per_g(self.params, self.force_mN_mm2 * self.velocity_L0_s)

    @property
    def work_mJ_g(self) -> np.ndarray:
        """Work delivered at the MTU ends since t = 0 (left Riemann sum of P·v over steps), mJ/g."""
        dt = np.diff(self.time_s)
        steps = self.power_mW_g[:-1] * dt
        return np.concatenate([[0.0], np.cumsum(steps)])

    def __len__(self) -> int:
        return len(self.time_s)

    def column(self, name: str) -> np.ndarray:
        """One of :data:`TRACE_COLUMNS` by name."""
        if name not in TRACE_COLUMNS:
            raise KeyError(f"unknown trace column {name!r}; columns are {', '.join(TRACE_COLUMNS)}")
        return np.asarray(getattr(self, name))

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write :data:`TRACE_COLUMNS` to ``path`` atomically."""
        return _write_csv(path, TRACE_COLUMNS, [self.column(c) for c in TRACE_COLUMNS], "time-series CSV")


@dataclasses.dataclass(frozen=True, eq=False)
class ForceVelocityCurve:
    """Steady forces of constant-velocity clamps, one row per velocity.

    ``settle_time_s`` is how long each clamp shortened before its force was steady and
    ``shortening_distance_L0`` how far; ``steady_error_estimate`` is the detector's bound on the
    remaining |P - P_steady| / P_steady (see :mod:`hill_mj.protocols`). ``steady`` says, per row,
    whether that bound was within the run's ``steady_rtol`` (only a fixed-duration clamp can end
    unsteady); None means every row is steady. A force that is not steady is never a plain value:
    the CSV then carries a ``steady`` column (1/0).
    """

    params: HillParams
    velocity_L0_s: np.ndarray
    force_mN_mm2: np.ndarray
    settle_time_s: np.ndarray
    shortening_distance_L0: np.ndarray
    steady_error_estimate: np.ndarray
    traces: tuple[Trace, ...] = ()
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)
    steady: np.ndarray | None = None

    def __post_init__(self) -> None:
        flags = np.ones(len(self.velocity_L0_s), dtype=bool) if self.steady is None else np.asarray(self.steady, dtype=bool)
        if flags.shape != np.shape(self.velocity_L0_s):
            raise ValueError(f"ForceVelocityCurve.steady has shape {flags.shape}; it needs one flag per velocity, "
                             f"shape {np.shape(self.velocity_L0_s)}")
        object.__setattr__(self, "steady", flags)

    @property
    def all_steady(self) -> bool:
        """True if every force of the table is steady."""
        return bool(np.all(self.steady))

    @property
    def velocity_rel(self) -> np.ndarray:
        """v / Vmax."""
        return self.velocity_L0_s / self.params.Vmax_L0_s

    @property
    def force_rel(self) -> np.ndarray:
        """P / P0."""
        return self.force_mN_mm2 / self.params.P0_mN_mm2

    @property
    def power_mW_g(self) -> np.ndarray:
        """Steady power P·v, mW/g."""
        return energetics.to_mW_per_g(self.params, self.force_mN_mm2 * self.velocity_L0_s)

    def __len__(self) -> int:
        return len(self.velocity_L0_s)

    def column(self, name: str) -> np.ndarray:
        """One of :data:`FORCE_VELOCITY_COLUMNS` by name."""
        if name not in FORCE_VELOCITY_COLUMNS:
            raise KeyError(f"unknown column {name!r}; columns are {', '.join(FORCE_VELOCITY_COLUMNS)}")
        return np.asarray(getattr(self, name))

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write :data:`FORCE_VELOCITY_COLUMNS` to ``path`` atomically, plus :data:`STEADY_COLUMN` if any force is not steady."""
        arrays = [self.column(c) for c in FORCE_VELOCITY_COLUMNS]
        columns = FORCE_VELOCITY_COLUMNS
        if not self.all_steady:
            columns, arrays = columns + (STEADY_COLUMN,), arrays + [self.steady.astype(float)]
        return _write_csv(path, columns, arrays, "force-velocity CSV")
