"""Results of protocols, with units: a time series (Trace) and a force–velocity table, and their CSVs."""

from __future__ import annotations

import csv
import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from hill_mj.physics import energetics, hill
from hill_mj._io import atomic_open
from hill_mj.physics.params import HillParams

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
#: Further CSV columns of a time series with activation dynamics (dimensionless, in [0, 1]).
ACTIVATION_COLUMNS = ("activation", "excitation")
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
    #: With activation dynamics: the activation A and the excitation u (held over the step that
    #: follows) at each sample, and the CE velocity as the callback computed it; None: maximal
    #: activation, Hill's hyperbola.
    activation: np.ndarray | None = None
    excitation: np.ndarray | None = None
    ce_velocity_samples: np.ndarray | None = None

    @property
    def columns(self) -> tuple[str, ...]:
        """The CSV's columns: :data:`TRACE_COLUMNS`, and ``activation``, ``excitation`` with activation dynamics."""
        return TRACE_COLUMNS + (ACTIVATION_COLUMNS if self.activation is not None else ())

    # --- derived, all in the units their names carry -------------------------------------------
    @property
    def se_length_L0(self) -> np.ndarray:
        return self.length_L0 - self.ce_length_L0

    @property
    def ce_velocity_L0_s(self) -> np.ndarray:
        """CE shortening velocity, L0/s: on Hill's curve at the sampled force, or with activation
        dynamics as the callback computed it at the sample."""
        if self.ce_velocity_samples is not None:
            return self.ce_velocity_samples
        return hill.ce_velocity(self.params, self.force_mN_mm2)

    @property
    def heat_mJ_g(self) -> np.ndarray:
        """Heat produced since t = 0, mJ/g."""
        return energetics.to_mJ_per_g(self.params, self.heat_density)

    @property
    def heat_rate_mW_g(self) -> np.ndarray:
        """Heat rate of the run's heat model at the sampled CE velocity (Hill 1938: k + a v_ce), mW/g,
        with the sampled activation and (for Umberger's and Bhargava's models, whose activation terms
        read it) the excitation and the CE stress (the slider rig has no passive element: the SE's),
        and for Bhargava's the CE length over its length at t = 0 (the rig's Lopt). The heat
        MuJoCo integrated is :attr:`heat_mJ_g`."""
        A = 1.0 if self.activation is None else self.activation
        state = {}
        if isinstance(self.heat_model, (energetics.Umberger2003, energetics.Bhargava2004)):
            state["active_stress_mN_mm2"] = self.force_mN_mm2  # the rig's CE carries the SE's stress
            if self.excitation is not None:
                state["excitation"] = self.excitation
        if isinstance(self.heat_model, energetics.Bhargava2004):  # its maintenance heat reads l = Lce / Lopt
            state["fiber_length_Lopt"] = self.ce_length_L0 / self.params.Lce0_L0
        return energetics.to_mW_per_g(self.params, self.heat_model.heat_rate(self.params, self.ce_velocity_L0_s, A,
                                                                             **state))

    @property
    def power_mW_g(self) -> np.ndarray:
        """Mechanical power delivered at the MTU ends at each sample, P·v, mW/g.

        P is the force at the sample and v the MTU shortening velocity of :attr:`velocity_L0_s` (for
        a clamp, that of the step that follows the sample). It is the integrand of the work, not a
        step's mean power: its left sum is first-order biased (over a work loop it does not cancel);
        the work is :attr:`work_mJ_g`, and a mean power over an interval is its work / duration.
        """
        return energetics.to_mW_per_g(self.params, self.force_mN_mm2 * self.velocity_L0_s)

    @property
    def step_work_density(self) -> np.ndarray:
        """Work delivered at the MTU ends over each step, -(P_n + P_n+1)/2 · (L_n+1 - L_n), mN/mm²·L0.

        The force is taken linear between consecutive samples (the trapezoid rule on the samples).
        That is exactly the path MuJoCo's Euler update takes within a step: the clamp moves the
        end along the straight line from L_n to L_n+1 and act, hence the SE force while the SE is
        taut, moves linearly too; so under Euler this is the exact work of the integrated state,
        and it keeps the discrete energy identity CE work = MTU work + change of SE energy. Under
        RK4 it is second order in dt, as the clamp's straight-line path between samples is
        (measured on 5 % work loops at 10 Hz, 1 ms: within 0.1 % of an independent DOP853
        solution, 0.06 % of it from the path itself). One entry per step (len - 1).
        """
        P, L = self.force_mN_mm2, self.length_L0
        return -0.5 * (P[1:] + P[:-1]) * np.diff(L)

    @property
    def work_mJ_g(self) -> np.ndarray:
        """Work delivered at the MTU ends since t = 0, -∫ P dL, mJ/g: the cumulative sum of
        :attr:`step_work_density` (trapezoid rule; exact for MuJoCo's Euler path, see there)."""
        return energetics.to_mJ_per_g(self.params, np.concatenate([[0.0], np.cumsum(self.step_work_density)]))

    def __len__(self) -> int:
        return len(self.time_s)

    def column(self, name: str) -> np.ndarray:
        """One of :attr:`columns` by name."""
        if name not in self.columns:
            raise KeyError(f"unknown trace column {name!r}; columns are {', '.join(self.columns)}")
        return np.asarray(getattr(self, name))

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write :attr:`columns` to ``path`` atomically."""
        return _write_csv(path, self.columns, [self.column(c) for c in self.columns], "time-series CSV")


@dataclasses.dataclass(frozen=True, eq=False)
class ForceVelocityCurve:
    """Steady forces of constant-velocity clamps, one row per velocity.

    ``settle_time_s`` is how long each clamp shortened before its force was steady and
    ``shortening_distance_L0`` how far; ``steady_error_estimate`` is the detector's bound on the
    remaining |P - P_steady| / P_steady (see :mod:`hill_mj.protocols.rig`). ``steady`` says, per row,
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
