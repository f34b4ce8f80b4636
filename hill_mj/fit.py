"""Fitting Hill's hyperbola to force–velocity points by least squares.

The model is P(v) = (b P0 - a v) / (b + v) for 0 <= v < Vmax, with unknowns P0, a, b. The fit
minimises the sum of squared (optionally weighted) force residuals with
:func:`scipy.optimize.curve_fit`, started from the exact solution of the linear form of Hill's
equation, P v = b P0 - b P - a v, which is itself a linear least-squares problem in
(b P0, b, a). Points at or beyond Vmax (P = 0, a slack SE) carry no information on the
hyperbola and are left out.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import OptimizeWarning, curve_fit

from hill_mj.params import HillParams

__all__ = ["HyperbolaFit", "FitError", "fit_hyperbola"]


class FitError(ValueError):
    """The points cannot determine Hill's hyperbola."""


@dataclasses.dataclass(frozen=True)
class HyperbolaFit:
    """Fitted Hill constants with standard errors (from the fit's covariance), and the residuals."""

    P0_mN_mm2: float
    a_mN_mm2: float
    b_L0_s: float
    P0_se: float
    a_se: float
    b_se: float
    residuals_mN_mm2: np.ndarray
    points_used: int

    @property
    def a_rel(self) -> float:
        """a/P0."""
        return self.a_mN_mm2 / self.P0_mN_mm2

    @property
    def Vmax_L0_s(self) -> float:
        """b P0 / a, L0/s."""
        return self.b_L0_s * self.P0_mN_mm2 / self.a_mN_mm2

    def force(self, velocity_L0_s: ArrayLike) -> np.ndarray:
        """The fitted hyperbola, mN/mm² (0 beyond the fitted Vmax)."""
        v = np.asarray(velocity_L0_s, dtype=float)
        return np.maximum(_hyperbola(v, self.P0_mN_mm2, self.a_mN_mm2, self.b_L0_s), 0.0)

    def as_params(self, like: HillParams) -> HillParams:
        """``like`` with P0, a and b replaced by the fitted values."""
        return like.replace(P0=self.P0_mN_mm2, a=self.a_mN_mm2, b=self.b_L0_s)


def _hyperbola(v, P0, a, b):
    return (b * P0 - a * v) / (b + v)


def fit_hyperbola(
    velocity_L0_s: ArrayLike, force_mN_mm2: ArrayLike, force_sd: ArrayLike | None = None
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
    se = np.sqrt(np.clip(np.diag(pcov), 0.0, np.inf))  # inf (undetermined) with 3 points
    residuals = P - _hyperbola(v, *popt)
    return HyperbolaFit(*(float(x) for x in popt), *(float(x) for x in se), residuals, int(v.size))
