"""Closed-form Hill relations: the oracles the simulation is tested against.

All functions take a :class:`~hill_mj.physics.params.HillParams` and numpy-broadcastable arrays, in the
units of :mod:`hill_mj.physics.units` (L0, L0/s, mN/mm², s). Shortening velocities are positive.

Hill's force–velocity relation, (P + a)(v + b) = b (P0 + a), gives the steady force at a
constant shortening velocity v and, read the other way, the CE velocity at a force P:

    P(v)    = (b P0 - a v) / (b + v)         P(0) = P0, P(Vmax) = 0
    v_ce(P) = b (P0 - P) / (a + P)           v_ce(0) = Vmax = b P0 / a, v_ce(P0) = 0

With a linear SE of stiffness alpha held at constant length, dP/dt = alpha v_ce(P); integrated
from P = 0 this gives the isometric rise time

    t(P) = [(P0 + a) ln(P0 / (P0 - P)) - P] / (alpha b).

References:
    Hill AV (1938) Proc R Soc Lond B 126:136–195.
    Holmes JW (2006) Adv Physiol Educ 30:67–72.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from hill_mj.physics.params import HillParams

__all__ = [
    "ce_velocity",
    "steady_force",
    "vmax",
    "power",
    "PeakPower",
    "peak_power",
    "isometric_rise_time",
    "isometric_force",
    "relaxation_rate",
]


def ce_velocity(p: HillParams, force_mN_mm2: ArrayLike) -> np.ndarray:
    """CE shortening velocity v_ce = b (P0 - P) / (a + P) at SE force P >= 0, L0/s."""
    P = np.asarray(force_mN_mm2, dtype=float)
    return p.b_L0_s * (p.P0_mN_mm2 - P) / (p.a_mN_mm2 + P)


def vmax(p: HillParams) -> float:
    """Unloaded shortening velocity Vmax = b P0 / a, L0/s."""
    return p.Vmax_L0_s


def steady_force(p: HillParams, velocity_L0_s: ArrayLike) -> np.ndarray:
    """Steady force at constant shortening velocity v, mN/mm².

    P(v) = (b P0 - a v) / (b + v) for v < Vmax. At v >= Vmax the CE cannot keep up, the SE goes
    slack and the (tension-only) force is 0. Hill's relation is for shortening; for v <= -b it
    has no finite value and is refused.
    """
    v = np.asarray(velocity_L0_s, dtype=float)
    if np.any(v <= -p.b_L0_s):
        raise ValueError(
            f"velocity_L0_s must exceed -b = {-p.b_L0_s} L0/s, where Hill's hyperbola diverges; "
            f"got min {np.min(v)}"
        )
    P = (p.b_L0_s * p.P0_mN_mm2 - p.a_mN_mm2 * v) / (p.b_L0_s + v)
    return np.maximum(P, 0.0)


def power(p: HillParams, velocity_L0_s: ArrayLike) -> np.ndarray:
    """Steady mechanical power P(v)·v per unit volume, mN/mm²·L0/s (see :mod:`hill_mj.physics.units`)."""
    v = np.asarray(velocity_L0_s, dtype=float)
    return steady_force(p, v) * v


class PeakPower(NamedTuple):
    """Where Hill's power–velocity curve peaks."""

    force_mN_mm2: float
    velocity_L0_s: float
    power_density: float  # mN/mm²·L0/s


def peak_power(p: HillParams) -> PeakPower:
    """Maximum of P(v)·v: with s = sqrt(1 + P0/a), v* = b (s - 1), P* = a (s - 1), P*v* = a b (s - 1)²."""
    s1 = np.sqrt(1.0 + p.P0_mN_mm2 / p.a_mN_mm2) - 1.0
    return PeakPower(p.a_mN_mm2 * s1, p.b_L0_s * s1, p.a_mN_mm2 * p.b_L0_s * s1 * s1)


def isometric_rise_time(p: HillParams, force_mN_mm2: ArrayLike) -> np.ndarray:
    """Time for the isometric force to rise from 0 to P (0 <= P < P0), s."""
    P = np.asarray(force_mN_mm2, dtype=float)
    if np.any((P < 0) | (P >= p.P0_mN_mm2)):
        raise ValueError(f"force_mN_mm2 must lie in [0, P0 = {p.P0_mN_mm2}) mN/mm²")
    P0, a = p.P0_mN_mm2, p.a_mN_mm2
    return ((P0 + a) * np.log(P0 / (P0 - P)) - P) / (p.alpha_mN_mm2_per_L0 * p.b_L0_s)


def isometric_force(p: HillParams, time_s: ArrayLike) -> np.ndarray:
    """Isometric force at time t >= 0 after the start of a tetanus, mN/mm²: the inverse of t(P).

    With y = ln(P0 / (P0 - P)), t(P) becomes f(y) = [(P0 + a) y - P0 (1 - e^-y)] / (alpha b),
    convex and increasing, with f(y) >= a y / (alpha b). Newton's method started at
    y = alpha b t / a (right of the root) therefore converges monotonically.
    """
    t = np.asarray(time_s, dtype=float)
    if np.any(t < 0):
        raise ValueError("time_s must be >= 0")
    P0, a, ab = p.P0_mN_mm2, p.a_mN_mm2, p.alpha_mN_mm2_per_L0 * p.b_L0_s
    target = ab * t
    y = target / a
    for _ in range(100):
        e = np.exp(-y)
        step = ((P0 + a) * y - P0 * (1.0 - e) - target) / ((P0 + a) - P0 * e)
        y = y - step
        if np.all(np.abs(step) <= 1e-15 * np.maximum(y, 1.0)):
            break
    return P0 * -np.expm1(-y)


def relaxation_rate(p: HillParams, velocity_L0_s: ArrayLike) -> np.ndarray:
    """Rate at which the force settles onto P(v) in a constant-velocity clamp, 1/s.

    Linearising dP/dt = alpha (v_ce(P) - v) about P(v) gives a decay rate
    alpha (b + v)² / (b (P0 + a)); the force error shrinks by e every 1/rate seconds.
    """
    v = np.asarray(velocity_L0_s, dtype=float)
    return p.alpha_mN_mm2_per_L0 * (p.b_L0_s + v) ** 2 / (p.b_L0_s * (p.P0_mN_mm2 + p.a_mN_mm2))
