"""Fitting Hill's hyperbola to force–velocity points by (weighted) nonlinear least squares.

The model is P(v) = (b P0 - a v) / (b + v) for 0 <= v < Vmax, with unknowns P0, a, b. The fit
minimises the sum of squared force residuals, each divided by its standard deviation when one is
given, with :func:`scipy.optimize.curve_fit`, started from the exact solution of the linear form of
Hill's equation, P v = b P0 - b P - a v (a linear least-squares problem in b P0, b and a).

Uncertainties come from the linearised covariance of the fit: absolute when the force SDs are
given, scaled by the residual variance otherwise. Standard errors of Vmax = b P0 / a and a/P0 use
the same covariance (delta method). The 95 % confidence intervals are estimate ± t(0.975, n - 3)
× SE, Student's quantile for the n - 3 degrees of freedom left.

Points with P = 0 (at or beyond Vmax, where a tension-only SE is slack) carry no information on
the hyperbola and are left out.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import warnings

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats
from scipy.optimize import OptimizeWarning, curve_fit

from hill_mj.params import HillParams, SE_STRAIN_AT_P0_L0

__all__ = ["HyperbolaFit", "FitError", "fit_hyperbola", "check_data", "read_force_velocity_csv",
           "NEAR_ISOMETRIC_FRACTION", "DATA_COLUMNS"]

#: Columns of a force–velocity data file (``force_sd`` is optional).
DATA_COLUMNS = ("velocity_L0_s", "force_mN_mm2", "force_sd")
#: Data must include a point at no more than this fraction of its largest velocity: without a
#: point near isometric, P0 is an extrapolation.
NEAR_ISOMETRIC_FRACTION = 0.1
CONFIDENCE = 0.95


class FitError(ValueError):
    """The points cannot determine Hill's hyperbola."""


@dataclasses.dataclass(frozen=True)
class HyperbolaFit:
    """Fitted Hill constants, their uncertainties, and the points and residuals of the fit."""

    P0_mN_mm2: float
    a_mN_mm2: float
    b_L0_s: float
    covariance: np.ndarray  # of (P0, a, b)
    velocity_L0_s: np.ndarray  # the points used
    force_mN_mm2: np.ndarray
    force_sd: np.ndarray | None
    residuals_mN_mm2: np.ndarray

    @property
    def points_used(self) -> int:
        return int(self.velocity_L0_s.size)

    @property
    def dof(self) -> int:
        """Degrees of freedom left: points minus the 3 constants."""
        return self.points_used - 3

    @property
    def P0_se(self) -> float:
        return float(np.sqrt(self.covariance[0, 0]))

    @property
    def a_se(self) -> float:
        return float(np.sqrt(self.covariance[1, 1]))

    @property
    def b_se(self) -> float:
        return float(np.sqrt(self.covariance[2, 2]))

    @property
    def a_rel(self) -> float:
        """a/P0."""
        return self.a_mN_mm2 / self.P0_mN_mm2

    @property
    def Vmax_L0_s(self) -> float:
        """b P0 / a, L0/s."""
        return self.b_L0_s * self.P0_mN_mm2 / self.a_mN_mm2

    def _derived_se(self, gradient: np.ndarray) -> float:
        return float(np.sqrt(gradient @ self.covariance @ gradient))

    @property
    def a_rel_se(self) -> float:
        P0, a = self.P0_mN_mm2, self.a_mN_mm2
        return self._derived_se(np.array([-a / P0**2, 1 / P0, 0.0]))

    @property
    def Vmax_se(self) -> float:
        P0, a, b = self.P0_mN_mm2, self.a_mN_mm2, self.b_L0_s
        return self._derived_se(np.array([b / a, -b * P0 / a**2, P0 / a]))

    def interval(self, value: float, se: float) -> tuple[float, float]:
        """The 95 % confidence interval value ± t(0.975, dof) se (infinite with no dof left)."""
        if self.dof < 1 or not math.isfinite(se):
            return (-math.inf, math.inf)
        half = stats.t.ppf(0.5 + CONFIDENCE / 2, self.dof) * se
        return (value - half, value + half)

    def summary(self) -> dict[str, tuple[float, float, tuple[float, float], str]]:
        """name → (value, SE, 95 % CI, unit) for P0, a, b, a/P0 and Vmax."""
        rows = {
            "P0": (self.P0_mN_mm2, self.P0_se, "mN/mm²"),
            "a": (self.a_mN_mm2, self.a_se, "mN/mm²"),
            "b": (self.b_L0_s, self.b_se, "L0/s"),
            "a/P0": (self.a_rel, self.a_rel_se, "1"),
            "Vmax": (self.Vmax_L0_s, self.Vmax_se, "L0/s"),
        }
        return {k: (v, se, self.interval(v, se), unit) for k, (v, se, unit) in rows.items()}

    def force(self, velocity_L0_s: ArrayLike) -> np.ndarray:
        """The fitted hyperbola, mN/mm² (0 beyond the fitted Vmax)."""
        v = np.asarray(velocity_L0_s, dtype=float)
        return np.maximum(_hyperbola(v, self.P0_mN_mm2, self.a_mN_mm2, self.b_L0_s), 0.0)

    def as_params(self, like: HillParams, *, se_strain_at_P0_L0: float = SE_STRAIN_AT_P0_L0) -> HillParams:
        """``like`` with the fitted P0, a and b, and its SE rescaled to stretch the same at P0.

        The SE convention of the presets (``se_strain_at_P0_L0`` of SE stretch carries P0) is kept:
        alpha = P0 / 0.1 with the fitted P0. Lse0, k and the density are ``like``'s.
        """
        return like.replace(P0=self.P0_mN_mm2, a=self.a_mN_mm2, b=self.b_L0_s,
                            alpha=self.P0_mN_mm2 / se_strain_at_P0_L0)


def _hyperbola(v, P0, a, b):
    return (b * P0 - a * v) / (b + v)


def check_data(velocity_L0_s: ArrayLike, force_mN_mm2: ArrayLike, force_sd: ArrayLike | None = None,
               *, source: str = "the data") -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Refuse force–velocity data that cannot be fitted, saying why; return them as arrays."""
    v = np.asarray(velocity_L0_s, dtype=float)
    P = np.asarray(force_mN_mm2, dtype=float)
    sd = None if force_sd is None else np.asarray(force_sd, dtype=float)
    if v.ndim != 1 or v.shape != P.shape or (sd is not None and sd.shape != v.shape):
        raise FitError(f"{source}: velocities, forces (and SDs) must be 1-D of equal length, got shapes "
                       f"{v.shape}, {P.shape}" + ("" if sd is None else f", {sd.shape}"))
    for name, x in (("velocity_L0_s", v), ("force_mN_mm2", P)) + ((("force_sd", sd),) if sd is not None else ()):
        bad = ~np.isfinite(x)
        if np.any(bad):
            raise FitError(f"{source}: {name} is not a finite number at point {int(np.argmax(bad)) + 1} "
                           f"({float(x[np.argmax(bad)])!r})")
    if np.any(P < 0):
        i = int(np.argmax(P < 0))
        raise FitError(f"{source}: force_mN_mm2 = {float(P[i])!r} at point {i + 1} is negative; a muscle only pulls")
    if np.any(v < 0):
        i = int(np.argmax(v < 0))
        raise FitError(f"{source}: velocity_L0_s = {float(v[i])!r} at point {i + 1} is negative (lengthening); "
                       f"Hill's hyperbola describes shortening, remove lengthening points")
    if sd is not None and np.any(sd <= 0):
        i = int(np.argmax(sd <= 0))
        raise FitError(f"{source}: force_sd = {float(sd[i])!r} at point {i + 1} must be positive")
    distinct = np.unique(v[P > 0]).size
    if distinct < 3:
        raise FitError(f"{source}: need at least 3 distinct velocities with a positive force to fit P0, a and b; "
                       f"got {distinct}")
    if v.min() > NEAR_ISOMETRIC_FRACTION * v.max():
        raise FitError(
            f"{source}: no point near isometric: the slowest velocity, {v.min():g} L0/s, is more than "
            f"{NEAR_ISOMETRIC_FRACTION:g} of the fastest ({v.max():g} L0/s), so P0 would be extrapolated; "
            f"add an isometric (v = 0) or slow point"
        )
    return v, P, sd


def fit_hyperbola(velocity_L0_s: ArrayLike, force_mN_mm2: ArrayLike, force_sd: ArrayLike | None = None
                  ) -> HyperbolaFit:
    """Least-squares Hill hyperbola through (v, P) points; ``force_sd`` weights them (1/sd²)."""
    v = np.asarray(velocity_L0_s, dtype=float)
    P = np.asarray(force_mN_mm2, dtype=float)
    if v.shape != P.shape or v.ndim != 1:
        raise FitError(f"velocities and forces must be 1-D of equal length, got {v.shape} and {P.shape}")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(P))):
        raise FitError("velocities and forces must be finite")
    sd = None if force_sd is None else np.asarray(force_sd, dtype=float)
    keep = P > 0
    v, P = v[keep], P[keep]
    sd = None if sd is None else sd[keep]
    if np.unique(v).size < 3:
        raise FitError(f"need at least 3 distinct velocities with a positive force, got {np.unique(v).size}")
    # Linear form: P v = c - b P - a v with c = b P0.
    design = np.column_stack([np.ones_like(v), -P, -v])
    (c, b0, a0), *_ = np.linalg.lstsq(design, P * v, rcond=None)
    guess = (c / b0 if b0 > 0 else P.max(), max(a0, 1e-6 * P.max()), max(b0, 1e-6))
    try:
        with warnings.catch_warnings():
            # With exactly 3 points there are no degrees of freedom left for the covariance.
            warnings.simplefilter("ignore", OptimizeWarning)
            popt, pcov = curve_fit(_hyperbola, v, P, p0=guess, sigma=sd, absolute_sigma=sd is not None,
                                   bounds=(0.0, np.inf), xtol=1e-15, ftol=1e-15, gtol=1e-15, maxfev=10000)
    except RuntimeError as exc:
        raise FitError(f"the hyperbola fit did not converge: {exc}") from None
    if not np.all(np.isfinite(pcov)):
        pcov = np.full((3, 3), np.inf)  # undetermined (3 points, or a degenerate set)
    residuals = P - _hyperbola(v, *popt)
    return HyperbolaFit(*(float(x) for x in popt), pcov, v, P, sd, residuals)


def read_force_velocity_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(velocities, forces, SDs or None) from a CSV with columns velocity_L0_s, force_mN_mm2[, force_sd]."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise FitError(f"cannot read {str(path)!r}: {exc.strerror}") from None
    rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise FitError(f"{str(path)!r} is empty; expected a header with {', '.join(DATA_COLUMNS[:2])}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in DATA_COLUMNS[:2] if c not in header]
    if missing:
        raise FitError(f"{str(path)!r}: missing column(s) {', '.join(missing)}; its header is {', '.join(header)}; "
                       f"expected {', '.join(DATA_COLUMNS[:2])} and optionally force_sd")
    columns = {name: header.index(name) for name in DATA_COLUMNS if name in header}
    values: dict[str, list[float]] = {name: [] for name in columns}
    for line, row in enumerate(rows[1:], start=2):
        for name, j in columns.items():
            try:
                values[name].append(float(row[j]))
            except (IndexError, ValueError):
                raise FitError(f"{str(path)!r}, line {line}: {name} = {row[j] if j < len(row) else ''!r} "
                               f"is not a number") from None
    v, P = np.array(values["velocity_L0_s"]), np.array(values["force_mN_mm2"])
    sd = np.array(values["force_sd"]) if "force_sd" in values else None
    return check_data(v, P, sd, source=repr(str(path)))
