"""Fitting Hill's hyperbola to force–velocity points by (weighted) nonlinear least squares.

The model is Hill's P(v) = (b P0 - a v) / (b + v) for 0 <= v < Vmax, with unknowns P0, a, b. It is
fitted in the equivalent form P(v) = P0 (1 - w v) / (1 + u v), with u = 1/b (L0⁻¹ s) and
w = 1/Vmax = a / (b P0) (L0⁻¹ s), because this form is finite at every limit the data can reach:
u = 0 is a straight line (a, b → ∞), w = 0 a flat curve (Vmax → ∞), w < 0 rising forces and
u < 0 a curve bending downward. The fit minimises the sum of squared force residuals, each divided
by its standard deviation when one is given (:func:`scipy.optimize.least_squares`,
Levenberg–Marquardt, unconstrained), started from the exact solution of the linear form
P = P0 - (P0 w) v - u P v.

**Refusals** (:class:`FitError`, saying what the data look like, with the numbers; nothing is
fitted, since b = 1/u and Vmax = 1/w would be unbounded or meaningless):

* *flat*: all forces equal, or neither the hyperbola nor a straight line explains significantly
  more of the forces than a constant does: with ``force_sd``, RSS_constant - RSS_model (weighted)
  against χ²(2) (hyperbola) and χ²(1) (line); without, the F tests
  ((RSS_c - RSS_h)/2) / (RSS_h/(n - 3)) against F(2, n - 3) and (RSS_c - RSS_l) / (RSS_l/(n - 2))
  against F(1, n - 2); refused when both p >= 0.05 (the line is there so that forces that fall
  but do not curve like a hyperbola are called what they are, straight or concave, not flat);
* *rising or levelling off*: the best fit must have w Vmax_data > :data:`SHAPE_FLOOR` (a finite
  Vmax > 0; Vmax_data is the fastest velocity);
* *straight or bending down*: u Vmax_data > :data:`SHAPE_FLOOR` and the 95 % interval of u
  (as below) above 0: the curvature of the hyperbola must be significant, or b (and a) are not
  determined. With 3 points and no SDs (no interval) the estimate must be positive.

A 95 % interval of w reaching 0 (Vmax not bounded above by the data) is a :class:`FitWarning`.

**Uncertainties** come from the linearised covariance of the fit, transformed to (P0, a, b) by the
Jacobian of (P0, w, u) → (P0, a = P0 w / u, b = 1/u) (identical to the covariance of a fit in
(P0, a, b) at the same optimum). With ``force_sd`` the variance is known: the covariance is absolute
and the 95 % intervals are estimate ± z(0.975) × SE, the normal quantile (1.96). Without it the
covariance is scaled by the residual variance s² = RSS / (n - 3) and the intervals use Student's
t(0.975, n - 3); with 3 points and no SDs nothing is left to estimate s² and the intervals are
infinite. Standard errors of Vmax = b P0 / a and a/P0 use the same covariance (delta method).

**Diagnostics** (each a :class:`FitWarning`, the fit still returned):

* without ``force_sd``: a test of equal scatter (Glejser's: R² of the leverage-corrected
  residual magnitudes |e_i| / sqrt(1 - h_i) regressed on the fitted force), its p-value from
  :data:`TREND_DRAWS` draws (fixed seed) of the linearised fit's residuals under equal normal
  scatter; p below :data:`HETEROSCEDASTICITY_LEVEL` warns that the SEs, which assume equal scatter,
  are not reliable, and suggests a ``force_sd`` column. Run with at least :data:`TEST_MIN_POINTS`
  points and residuals above :data:`EXACT_RESIDUAL_FRACTION` of the largest force (below that the
  points are numerically exact, e.g. simulated).
* with ``force_sd``: χ² = Σ (residual / sd)² against χ²(n - 3), two-sided at
  :data:`SD_CHECK_LEVEL`: residuals that scatter more (or less) than the SDs say make the intervals
  too narrow (or too wide).

**Forces at zero.** A force exactly 0 is read as a slack muscle (at or beyond Vmax, where a
tension-only SE carries nothing): it is no measurement of the hyperbola, is left out, and a
FitWarning says which points were (``HyperbolaFit.left_out_velocity_L0_s`` lists them). A slightly
negative force is noise around a force near zero and is fitted like any point, if it is no lower
than :data:`NEGATIVE_FORCE_SDS` of its ``force_sd``, or, without SDs,
:data:`NEGATIVE_FORCE_FRACTION` of the largest force; a lower one is refused.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
import os
import warnings

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats
from scipy.optimize import least_squares

from hill_mj.physics.params import HillParams, SE_STRAIN_AT_P0_L0

__all__ = ["HyperbolaFit", "FitError", "FitWarning", "fit_hyperbola", "check_data", "read_force_velocity_csv",
           "NEAR_ISOMETRIC_FRACTION", "DATA_COLUMNS", "CONFIDENCE", "NEGATIVE_FORCE_SDS", "NEGATIVE_FORCE_FRACTION",
           "SHAPE_FLOOR", "HETEROSCEDASTICITY_LEVEL", "SD_CHECK_LEVEL", "TEST_MIN_POINTS",
           "EXACT_RESIDUAL_FRACTION", "TREND_DRAWS", "MAGNITUDES"]

#: Columns of a force–velocity data file (``force_sd`` is optional).
DATA_COLUMNS = ("velocity_L0_s", "force_mN_mm2", "force_sd")
#: Data must include a point at no more than this fraction of its largest velocity: without a
#: point near isometric, P0 is an extrapolation.
NEAR_ISOMETRIC_FRACTION = 0.1
#: Confidence level of the intervals.
CONFIDENCE = 0.95
#: A negative force is accepted as noise down to this many of its force_sd ...
NEGATIVE_FORCE_SDS = 3.0
#: ... or, without force_sd, down to this fraction of the largest force.
NEGATIVE_FORCE_FRACTION = 0.1
#: u and w times the fastest velocity below this are numerically a straight line or flat.
SHAPE_FLOOR = 1e-9
#: The largest force (mN/mm²) and the fastest velocity (L0/s) must be within these (double
#: precision squares and covariances stay finite and normal).
MAGNITUDES = (1e-100, 1e100)
#: Level of the heteroscedasticity test (without force_sd).
HETEROSCEDASTICITY_LEVEL = 0.01
#: Two-sided level of the χ² test of the residuals against the given force_sd.
SD_CHECK_LEVEL = 0.01
#: Fewest points for either test (with fewer, neither has a useful power or a valid χ² law).
TEST_MIN_POINTS = 6
#: Monte Carlo draws of the heteroscedasticity test's null distribution.
TREND_DRAWS = 1000
#: Residuals with an RMS below this fraction of the largest force are numerically exact: no test.
EXACT_RESIDUAL_FRACTION = 1e-6


class FitError(ValueError):
    """The points cannot determine Hill's hyperbola."""


class FitWarning(RuntimeWarning):
    """The fit is returned, but a point was left out or its uncertainties are doubtful."""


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
    #: Velocities of the points left out (force exactly 0: a slack muscle), L0/s.
    left_out_velocity_L0_s: np.ndarray = dataclasses.field(default_factory=lambda: np.empty(0))
    #: p-value of the scatter-trend (Glejser) test (no force_sd) or the two-sided χ² test against force_sd;
    #: None when not run (see the module docstring).
    check_p: float | None = None

    @property
    def points_used(self) -> int:
        return int(self.velocity_L0_s.size)

    @property
    def dof(self) -> int:
        """Degrees of freedom left: points minus the 3 constants."""
        return self.points_used - 3

    @property
    def sd_known(self) -> bool:
        """True when the forces' SDs were given (absolute covariance, normal quantile)."""
        return self.force_sd is not None

    @property
    def quantile(self) -> float:
        """The multiplier of the SE in the 95 % intervals: z(0.975) with known SDs, else t(0.975, n - 3)."""
        return _quantile(self.sd_known, self.dof)

    @property
    def interval_method(self) -> str:
        if self.sd_known:
            return f"normal quantile {self.quantile:.4g} (force_sd known)"
        if self.dof < 1:
            return "none (3 points without force_sd leave no degree of freedom for the scatter)"
        return f"Student's t({self.dof}) quantile {self.quantile:.4g} (scatter from the residuals)"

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
        if not np.all(np.isfinite(self.covariance)):
            return math.inf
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
        """The 95 % confidence interval value ± :attr:`quantile` × se (infinite when undetermined)."""
        half = self.quantile * se
        if not math.isfinite(half):
            return (-math.inf, math.inf)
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


def _negative_tolerance(P: np.ndarray, sd: np.ndarray | None) -> tuple[np.ndarray, str]:
    if sd is not None:
        return NEGATIVE_FORCE_SDS * sd, f"{NEGATIVE_FORCE_SDS:g} × its force_sd"
    return np.full(P.shape, NEGATIVE_FORCE_FRACTION * max(float(P.max()), 0.0)), \
        f"{NEGATIVE_FORCE_FRACTION:g} of the largest force; a force_sd column sets it per point"


def check_data(velocity_L0_s: ArrayLike, force_mN_mm2: ArrayLike, force_sd: ArrayLike | None = None,
               *, source: str = "the data") -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Refuse force–velocity data that cannot be fitted, saying why; return them as arrays.

    Forces exactly 0 (slack) are kept here; :func:`fit_hyperbola` leaves them out and says so. A
    negative force is refused below -:data:`NEGATIVE_FORCE_SDS` force_sd (or, without SDs,
    -:data:`NEGATIVE_FORCE_FRACTION` of the largest force).
    """
    try:
        v = np.asarray(velocity_L0_s, dtype=float)
        P = np.asarray(force_mN_mm2, dtype=float)
        sd = None if force_sd is None else np.asarray(force_sd, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FitError(f"{source}: velocities, forces and SDs must be numbers: {exc}") from None
    if v.ndim != 1 or v.shape != P.shape or (sd is not None and sd.shape != v.shape):
        raise FitError(f"{source}: velocities, forces (and SDs) must be 1-D of equal length, got shapes "
                       f"{v.shape}, {P.shape}" + ("" if sd is None else f", {sd.shape}"))
    for name, x in (("velocity_L0_s", v), ("force_mN_mm2", P)) + ((("force_sd", sd),) if sd is not None else ()):
        bad = ~np.isfinite(x)
        if np.any(bad):
            raise FitError(f"{source}: {name} is not a finite number at point {int(np.argmax(bad)) + 1} "
                           f"({float(x[np.argmax(bad)])!r})")
    if sd is not None and np.any(sd <= 0):
        i = int(np.argmax(sd <= 0))
        raise FitError(f"{source}: force_sd = {float(sd[i])!r} at point {i + 1} must be positive")
    if np.any(v < 0):
        i = int(np.argmax(v < 0))
        raise FitError(f"{source}: velocity_L0_s = {float(v[i])!r} at point {i + 1} is negative (lengthening); "
                       f"Hill's hyperbola describes shortening, remove lengthening points")
    if v.size == 0:
        raise FitError(f"{source}: no points; need at least 3 distinct velocities with a non-zero force")
    if P.max() <= 0:
        raise FitError(f"{source}: no force is positive (the largest is {float(P.max())!r} mN/mm²); "
                       f"a muscle only pulls")
    for what, x, unit in (("force", np.max(np.abs(P)), "mN/mm²"), ("velocity", np.max(v), "L0/s")):
        if x > 0 and not MAGNITUDES[0] <= x <= MAGNITUDES[1]:
            raise FitError(f"{source}: the largest {what}, {x:g} {unit}, is outside {MAGNITUDES[0]:g}–{MAGNITUDES[1]:g} "
                           f"{unit}, beyond what the fit's arithmetic carries; check the column's unit")
    tolerance, rule = _negative_tolerance(P, sd)
    if np.any(P < -tolerance):
        i = int(np.argmax(P < -tolerance))
        raise FitError(f"{source}: force_mN_mm2 = {float(P[i])!r} at point {i + 1} is negative beyond noise; a muscle "
                       f"only pulls: a negative force is accepted as noise around zero down to -{tolerance[i]:.4g} "
                       f"mN/mm² ({rule})")
    measured = P != 0
    distinct = np.unique(v[measured]).size
    if distinct < 3:
        raise FitError(f"{source}: need at least 3 distinct velocities with a non-zero force to fit P0, a and b; "
                       f"got {distinct}")
    slowest, fastest = v[measured].min(), v[measured].max()
    if slowest > NEAR_ISOMETRIC_FRACTION * fastest:
        raise FitError(
            f"{source}: no point near isometric: the slowest velocity, {slowest:g} L0/s, is more than "
            f"{NEAR_ISOMETRIC_FRACTION:g} of the fastest ({fastest:g} L0/s), so P0 would be extrapolated; "
            f"add an isometric (v = 0) or slow point"
        )
    return v, P, sd


def _rational(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    P0, w, u = theta
    return P0 * (1.0 - w * v) / (1.0 + u * v)


def _rational_jacobian(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """d P / d (P0, w, u) of P0 (1 - w v) / (1 + u v)."""
    P0, w, u = theta
    d = 1.0 + u * v
    return np.column_stack([(1.0 - w * v) / d, -P0 * v / d, -P0 * (1.0 - w * v) * v / d**2])


def _interval_text(value: float, se: float, q: float) -> str:
    if not math.isfinite(q * se):
        return "interval undetermined with 3 points and no force_sd"
    return f"95 % interval [{value - q * se:.3g}, {value + q * se:.3g}]"


def _check_falls(v: np.ndarray, P: np.ndarray, weight: np.ndarray, rss: float, dof: int, sd_known: bool) -> None:
    """Raise FitError unless the hyperbola or a straight line explains significantly more than a constant."""
    def rss_of(X: np.ndarray) -> float:
        coef, *_ = np.linalg.lstsq(X * weight[:, None], P * weight, rcond=None)
        return float(np.sum((weight * (P - X @ coef)) ** 2))

    ones = np.ones_like(v)
    rss_flat, rss_line = rss_of(ones[:, None]), rss_of(np.column_stack([ones, v]))
    if sd_known:
        tests = [("hyperbola", "χ²", rss_flat - rss, (2,), stats.chi2.sf(max(rss_flat - rss, 0.0), 2)),
                 ("straight line", "χ²", rss_flat - rss_line, (1,), stats.chi2.sf(max(rss_flat - rss_line, 0.0), 1))]
    elif dof >= 1:
        F_h = math.inf if rss == 0 else (max(rss_flat - rss, 0.0) / 2) / (rss / dof)
        F_l = math.inf if rss_line == 0 else max(rss_flat - rss_line, 0.0) / (rss_line / (dof + 1))
        tests = [("hyperbola", "F", F_h, (2, dof), stats.f.sf(F_h, 2, dof)),
                 ("straight line", "F", F_l, (1, dof + 1), stats.f.sf(F_l, 1, dof + 1))]
    else:
        return  # 3 points without SDs: no scatter to test against; the shape checks decide
    if all(p >= 1 - CONFIDENCE for *_, p in tests):
        detail = "; ".join(f"a {name}: {s} = {x:.3g} for {' and '.join(map(str, dofs))} degrees of freedom, p = {p:.2g}"
                           for name, s, x, dofs, p in tests)
        raise FitError(f"the forces do not change with velocity (flat): neither Hill's hyperbola nor a straight line "
                       f"explains them better than a constant force at the {100 * CONFIDENCE:g} % level ({detail}); "
                       f"Hill's hyperbola needs forces that fall with the shortening velocity; not a hyperbola, "
                       f"nothing fitted")


def _check_shape(theta: np.ndarray, se: np.ndarray, q: float, fastest: float, velocity_unit: float = 1.0) -> None:
    """Raise FitError unless the best fit is (significantly, in its curvature) a Hill hyperbola.

    ``theta`` = (P0, w, u) and ``se`` in velocities of ``velocity_unit`` (L0/s); messages in L0/s.
    """
    P0, w, u = theta
    k = 1.0 / velocity_unit  # w, u and their SEs in s/L0
    if not P0 > 0:
        raise FitError("the best fit has an isometric force P0 <= 0: not Hill's hyperbola, nothing fitted")
    if w * fastest <= SHAPE_FLOOR:
        rising = _rational(theta, np.array([fastest]))[0] > P0
        what = "rise with velocity" if rising else "level off at a positive force instead of falling to 0 (a < 0)"
        raise FitError(
            f"the forces {what}: the best rational fit P0 (1 - w v)/(1 + u v) has w = 1/Vmax = {w * k:.3g} s/L0, so no "
            f"finite Vmax > 0; Hill's hyperbola needs forces that fall to 0 at Vmax; not a hyperbola, nothing fitted")
    upper = u + q * se[2] if math.isfinite(q * se[2]) else u
    lower = u - q * se[2] if math.isfinite(q * se[2]) else u
    if u * fastest <= SHAPE_FLOOR or lower <= 0:
        what = "bend downward (concave)" if upper < 0 or (u <= 0 and lower == upper) else \
            "lie on a straight line within their scatter"
        raise FitError(
            f"the forces {what}: the best rational fit P0 (1 - w v)/(1 + u v) has u = 1/b = {u * k:.3g} s/L0 "
            f"({_interval_text(u * k, se[2] * k, q)}); u must be significantly > 0 for a finite b (b = a = ∞ is a straight "
            f"line); Hill's hyperbola curves upward (convex); not a hyperbola, nothing fitted")


def _scatter_trend_p(residuals: np.ndarray, fitted: np.ndarray, jacobian: np.ndarray) -> float | None:
    """p-value of a trend of the residuals' magnitude with the fitted force (see the module docstring).

    Glejser's statistic: R² of |e_i| / sqrt(1 - h_i) (h: the fit's leverages) regressed on the fitted
    force; its null distribution is drawn (:data:`TREND_DRAWS`, fixed seed) from the linearised fit's
    residuals (I - H) ε with ε independent, normal and of equal variance.
    """
    Q, _ = np.linalg.qr(jacobian)
    leverage = np.sum(Q**2, axis=1)
    if np.any(leverage >= 1 - 1e-9):
        return None
    Qx, _ = np.linalg.qr(np.column_stack([np.ones_like(fitted), fitted]))

    def r2(E: np.ndarray) -> np.ndarray:
        A = np.abs(E) / np.sqrt(1.0 - leverage)
        centred = A - A.mean(axis=1, keepdims=True)
        explained = (A @ Qx) @ Qx.T - A.mean(axis=1, keepdims=True)
        return np.sum(explained**2, axis=1) / np.sum(centred**2, axis=1)

    observed = r2(residuals[None, :])[0]
    null_residuals = np.random.default_rng(0).standard_normal((TREND_DRAWS, residuals.size)) @ (
        np.eye(residuals.size) - Q @ Q.T)
    return float((1 + np.sum(r2(null_residuals) >= observed)) / (TREND_DRAWS + 1))


def fit_hyperbola(velocity_L0_s: ArrayLike, force_mN_mm2: ArrayLike, force_sd: ArrayLike | None = None
                  ) -> HyperbolaFit:
    """Least-squares Hill hyperbola through (v, P) points; ``force_sd`` weights them (1/sd²).

    Raises :class:`FitError` for data :func:`check_data` refuses and for data that are not a
    hyperbola (flat, rising, straight or bending down; see the module docstring). Warns
    (:class:`FitWarning`) of points left out (force exactly 0) and of residuals whose scatter
    contradicts the intervals' assumptions.
    """
    v, P, sd = check_data(velocity_L0_s, force_mN_mm2, force_sd)
    slack = P == 0
    if np.any(slack):
        warnings.warn(
            f"left out {int(slack.sum())} point(s) with a force of exactly 0 (at v = "
            f"{', '.join(f'{x:g}' for x in v[slack])} L0/s): a zero force is read as a slack muscle at or beyond "
            f"Vmax, which says nothing about the hyperbola; give the measured value, even slightly negative, "
            f"to have a point fitted", FitWarning, stacklevel=2)
    left_out = v[slack]
    v, P = v[~slack], P[~slack]
    sd = None if sd is None else sd[~slack]
    weight = np.ones_like(v) if sd is None else 1.0 / sd
    dof = v.size - 3
    if np.ptp(P) <= EXACT_RESIDUAL_FRACTION * np.max(np.abs(P)):
        raise FitError("the forces do not change with velocity (flat: all equal); Hill's hyperbola needs forces "
                       "that fall with the shortening velocity; not a hyperbola, nothing fitted")
    # Solved in units of the largest force and the fastest velocity (any magnitudes of the data give the
    # same conditioning); the weighted residuals, (P - model) / sd, are the same in both units.
    force_unit, velocity_unit = float(np.max(np.abs(P))), float(v.max())
    vn, Pn = v / velocity_unit, P / force_unit
    wn = np.ones_like(v) if sd is None else force_unit / sd
    # Linear form P = P0 - (P0 w) v - u (P v): exact for points on a hyperbola.
    (P0, c, u), *_ = np.linalg.lstsq(np.column_stack([np.ones_like(vn), -vn, -Pn * vn]) * wn[:, None], Pn * wn,
                                     rcond=None)
    start = np.array([P0, c / P0 if P0 != 0 else 0.0, u])
    with np.errstate(all="ignore"):
        result = least_squares(lambda th: (_rational(th, vn) - Pn) * wn, start,
                               jac=lambda th: _rational_jacobian(th, vn) * wn[:, None],
                               method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=10000)
        theta_n = result.x
        residuals_n = Pn - _rational(theta_n, vn)
        J = _rational_jacobian(theta_n, vn) * wn[:, None]
    if result.status <= 0 or not (np.all(np.isfinite(theta_n)) and np.all(np.isfinite(J))):
        raise FitError(f"the hyperbola fit did not converge: {result.message}")
    singular = np.linalg.svd(J, compute_uv=False)
    if singular[-1] <= 1e-12 * singular[0]:
        raise FitError("the points do not determine three constants (the fit's Jacobian is singular); "
                       "add points spread from isometric to near Vmax")
    cov_n = np.linalg.inv(J.T @ J)
    rss_n = float(np.sum((wn * residuals_n) ** 2))
    if sd is None:
        if dof >= 1:
            cov_n = cov_n * rss_n / dof
        else:
            cov_n = np.full((3, 3), np.inf)  # 3 points through a hyperbola: no scatter to estimate
    q = _quantile(sd is not None, dof)
    _check_falls(vn, Pn, wn, rss_n, dof, sd is not None)
    _check_shape(theta_n, np.sqrt(np.diag(cov_n)), q, 1.0, velocity_unit)
    units = np.array([force_unit, 1.0 / velocity_unit, 1.0 / velocity_unit])
    theta = theta_n * units
    with np.errstate(over="ignore", invalid="ignore"):
        cov_theta = cov_n * np.outer(units, units)
    residuals = P - _rational(theta, v)
    P0, w, u = (float(x) for x in theta)
    # (P0, w, u) -> (P0, a, b) = (P0, P0 w / u, 1 / u), and its Jacobian.
    G = np.array([[1.0, 0.0, 0.0], [w / u, P0 / u, -P0 * w / u**2], [0.0, 0.0, -1.0 / u**2]])
    covariance = G @ cov_theta @ G.T if np.all(np.isfinite(cov_theta)) else np.full((3, 3), np.inf)
    if np.isfinite(q * cov_theta[1, 1]) and w - q * math.sqrt(cov_theta[1, 1]) <= 0:
        warnings.warn(
            f"Vmax is not bounded above by the data: 1/Vmax = {w:.3g} s/L0 has the "
            f"{_interval_text(w, math.sqrt(cov_theta[1, 1]), q)}, which includes 0 (Vmax = ∞); Vmax's interval, "
            f"symmetric about {1 / w:.4g} L0/s, understates how large it may be; add points near Vmax",
            FitWarning, stacklevel=2)
    check_p = _residual_check(v, P, sd, residuals, J / wn[:, None])
    return HyperbolaFit(P0, P0 * w / u, 1.0 / u, covariance, v, P, sd, residuals, left_out, check_p)


@functools.lru_cache(maxsize=256)
def _quantile(sd_known: bool, dof: int) -> float:
    """z(0.975) with known SDs, t(0.975, dof) without; infinite with no dof left and no SDs."""
    if sd_known:
        return float(stats.norm.ppf(0.5 + CONFIDENCE / 2))
    return float(stats.t.ppf(0.5 + CONFIDENCE / 2, dof)) if dof >= 1 else math.inf


def _residual_check(v, P, sd, residuals, jacobian) -> float | None:
    """Warn when the residuals contradict the intervals' assumptions; return the test's p-value."""
    dof = v.size - 3
    if v.size < TEST_MIN_POINTS or np.sqrt(np.mean(residuals**2)) < EXACT_RESIDUAL_FRACTION * P.max():
        return None
    if sd is None:
        p = _scatter_trend_p(residuals, P - residuals, jacobian)
        if p is not None and p < HETEROSCEDASTICITY_LEVEL:
            warnings.warn(
                f"the residuals' scatter changes with the force (Glejser test, p = {p:.2g} < "
                f"{HETEROSCEDASTICITY_LEVEL:g}): the SEs and intervals, which assume equal scatter at every point, "
                f"are not reliable; give each force's SD in a force_sd column", FitWarning, stacklevel=3)
        return p
    chi2 = float(np.sum((residuals / sd) ** 2))
    p = float(min(1.0, 2 * min(stats.chi2.sf(chi2, dof), stats.chi2.cdf(chi2, dof))))
    if p < SD_CHECK_LEVEL:
        ratio = math.sqrt(chi2 / dof)
        warnings.warn(
            f"the residuals scatter {ratio:.2g} times as much as force_sd says (χ² = {chi2:.4g} for {dof} degrees of "
            f"freedom, two-sided p = {p:.2g} < {SD_CHECK_LEVEL:g}): the intervals, which take force_sd as exact, are "
            f"too {'narrow' if ratio > 1 else 'wide'}; check that force_sd is each force's SD", FitWarning,
            stacklevel=3)
    return p


def read_force_velocity_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(velocities, forces, SDs or None) from a CSV with columns velocity_L0_s, force_mN_mm2[, force_sd].

    UTF-8 text, with or without a byte-order mark (as spreadsheets write it); lines starting with
    ``#`` and blank lines are skipped; errors name the file's line.
    """
    name = repr(str(path))
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            rows = [(reader.line_num, r) for r in reader if r and any(c.strip() for c in r)
                    and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        raise FitError(f"cannot read {name}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise FitError(f"{name} is not UTF-8 text (byte {exc.start}: {exc.reason}); save it as CSV in UTF-8") from None
    except csv.Error as exc:
        raise FitError(f"{name} is not a readable CSV: {exc}") from None
    if not rows:
        raise FitError(f"{name} is empty; expected a header with {', '.join(DATA_COLUMNS[:2])}")
    header = [h.strip() for h in rows[0][1]]
    missing = [c for c in DATA_COLUMNS[:2] if c not in header]
    if missing:
        hint = "; the columns must be separated by commas" if len(header) == 1 and ";" in header[0] else ""
        raise FitError(f"{name}: missing column(s) {', '.join(missing)}; its header is {', '.join(header)}; "
                       f"expected {', '.join(DATA_COLUMNS[:2])} and optionally force_sd{hint}")
    columns = {c: header.index(c) for c in DATA_COLUMNS if c in header}
    values: dict[str, list[float]] = {c: [] for c in columns}
    for line, row in rows[1:]:
        for c, j in columns.items():
            try:
                values[c].append(float(row[j]))
            except (IndexError, ValueError):
                raise FitError(f"{name}, line {line}: {c} = {row[j] if j < len(row) else ''!r} "
                               f"is not a number") from None
    v, P = np.array(values["velocity_L0_s"]), np.array(values["force_mN_mm2"])
    sd = np.array(values["force_sd"]) if "force_sd" in values else None
    return check_data(v, P, sd, source=name)
