"""Length clamps: the MTU length L(t) an experiment imposes, in L0, and how it is written to MuJoCo.

A clamp is a function of time. Before a segment runs, the clamp is sampled at every step time
and checked (:func:`check_lengths`); a clamp that would take the MTU to or below the SE slack
length, or to a non-finite length, is refused before the first step. At step n the rig's slide
joint is set to qpos = L_n and qvel = (L_{n+1} - L_n)/dt, so every integrator, including RK4's
intermediate stages, moves the end along the straight line between consecutive samples and lands
on L_{n+1}; the rig's large armature keeps the muscle force from bending that line (the
deviation is measured and reported in every Trace).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Protocol

import numpy as np
from numpy.typing import ArrayLike

from hill_mj.physics.params import HillParams

__all__ = [
    "Clamp",
    "ClampError",
    "Isometric",
    "ConstantVelocity",
    "LengthTrajectory",
    "Sinusoid",
    "check_lengths",
]


class ClampError(ValueError):
    """A clamp is ill-formed or would drive the MTU past a physical limit."""


class Clamp(Protocol):
    """Anything that gives the MTU length at given times."""

    def lengths(self, time_s: np.ndarray) -> np.ndarray:
        """MTU length L(t), L0, at each of ``time_s``."""
        ...


def _finite(name: str, value: float, owner: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ClampError(f"{owner}.{name} = {value!r}: must be a finite number")
    return float(value)


@dataclasses.dataclass(frozen=True)
class Isometric:
    """L(t) = length_L0 (default L0 = 1): the MTU held at constant length."""

    length_L0: float = 1.0

    def __post_init__(self) -> None:
        _finite("length_L0", self.length_L0, "Isometric")

    def lengths(self, time_s: np.ndarray) -> np.ndarray:
        return np.full(np.shape(time_s), float(self.length_L0))

    def __str__(self) -> str:
        return f"isometric at {self.length_L0:g} L0"


@dataclasses.dataclass(frozen=True)
class ConstantVelocity:
    """Isometric at ``length_L0`` until ``start_s``, then shortening at ``velocity_L0_s``.

    L(t) = length_L0 - velocity_L0_s * max(t - start_s, 0). Shortening velocities are positive.
    """

    velocity_L0_s: float
    start_s: float = 0.0
    length_L0: float = 1.0

    def __post_init__(self) -> None:
        _finite("velocity_L0_s", self.velocity_L0_s, "ConstantVelocity")
        _finite("length_L0", self.length_L0, "ConstantVelocity")
        if _finite("start_s", self.start_s, "ConstantVelocity") < 0:
            raise ClampError(f"ConstantVelocity.start_s = {self.start_s!r} s: must be >= 0")

    def lengths(self, time_s: np.ndarray) -> np.ndarray:
        t = np.asarray(time_s, dtype=float)
        return self.length_L0 - self.velocity_L0_s * np.maximum(t - self.start_s, 0.0)

    def __str__(self) -> str:
        return f"shortening at {self.velocity_L0_s:g} L0/s from {self.length_L0:g} L0 at t = {self.start_s:g} s"


@dataclasses.dataclass(frozen=True)
class Sinusoid:
    """L(t) = length_L0 + amplitude_L0 sin(2 pi frequency_Hz t): a work loop's length (Josephson 1985).

    Each cycle starts at ``length_L0`` while lengthening, reaches length_L0 + amplitude_L0 a quarter
    cycle later and length_L0 - amplitude_L0 at three quarters. ``amplitude_L0`` is half the
    peak-to-peak excursion.
    """

    frequency_Hz: float
    amplitude_L0: float
    length_L0: float = 1.0

    def __post_init__(self) -> None:
        if _finite("frequency_Hz", self.frequency_Hz, "Sinusoid") <= 0:
            raise ClampError(f"Sinusoid.frequency_Hz = {self.frequency_Hz!r} Hz: must be positive")
        if _finite("amplitude_L0", self.amplitude_L0, "Sinusoid") < 0:
            raise ClampError(f"Sinusoid.amplitude_L0 = {self.amplitude_L0!r} L0: must be >= 0")
        _finite("length_L0", self.length_L0, "Sinusoid")

    @property
    def period_s(self) -> float:
        return 1.0 / self.frequency_Hz

    def lengths(self, time_s: np.ndarray) -> np.ndarray:
        t = np.asarray(time_s, dtype=float)
        return self.length_L0 + self.amplitude_L0 * np.sin(2.0 * math.pi * self.frequency_Hz * t)

    def __str__(self) -> str:
        return f"sinusoid of {self.amplitude_L0:g} L0 at {self.frequency_Hz:g} Hz about {self.length_L0:g} L0"


@dataclasses.dataclass(frozen=True)
class LengthTrajectory:
    """An arbitrary length L(t): a vectorised function of time (s) returning lengths (L0)."""

    function: Callable[[np.ndarray], ArrayLike]
    description: str = "L(t)"

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise ClampError(f"LengthTrajectory.function = {self.function!r}: must be callable")

    @classmethod
    def from_samples(cls, time_s: ArrayLike, length_L0: ArrayLike) -> "LengthTrajectory":
        """Linear interpolation through samples (times strictly increasing); constant outside them."""
        t = np.asarray(time_s, dtype=float)
        L = np.asarray(length_L0, dtype=float)
        if t.ndim != 1 or t.shape != L.shape or t.size < 2:
            raise ClampError(
                f"LengthTrajectory.from_samples: time_s and length_L0 must be 1-D of equal length >= 2, "
                f"got shapes {t.shape} and {L.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
            raise ClampError("LengthTrajectory.from_samples: time_s must be finite and strictly increasing")
        return cls(lambda x: np.interp(x, t, L), f"samples at {t.size} times")

    def lengths(self, time_s: np.ndarray) -> np.ndarray:
        t = np.asarray(time_s, dtype=float)
        L = np.asarray(self.function(t), dtype=float)
        if L.shape != t.shape:
            raise ClampError(
                f"LengthTrajectory ({self.description}) returned shape {L.shape} for times of "
                f"shape {t.shape}; the function must be vectorised"
            )
        return L

    def __str__(self) -> str:
        return f"length trajectory {self.description}"


def check_lengths(p: HillParams, time_s: np.ndarray, length_L0: np.ndarray, clamp: object) -> None:
    """Refuse clamp samples that are not finite or reach the SE slack length Lse0."""
    bad = ~np.isfinite(length_L0)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ClampError(f"the clamp ({clamp}) gives a non-finite length {float(length_L0[i])!r} at t = {time_s[i]:.6g} s")
    short = length_L0 <= p.Lse0_L0
    if np.any(short):
        i = int(np.argmax(short))
        raise ClampError(
            f"the clamp ({clamp}) would take the MTU to L = {length_L0[i]:.6g} L0 at t = {time_s[i]:.6g} s, "
            f"at or below the SE slack length Lse0 = {p.Lse0_L0:g} L0, where the CE would have no "
            f"length left; shorten less (smaller velocity or duration) or start longer"
        )
