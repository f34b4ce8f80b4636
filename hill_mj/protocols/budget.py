"""The size of a run before it starts: steps, memory and time, and refusal beyond a sane size.

The slider protocols sample every step, so memory and time grow with the number of steps: about
:data:`BYTES_PER_STEP` bytes and :data:`SECONDS_PER_STEP` seconds each (measured: 112-144 B peak
per step of an isometric run with its Trace, tracemalloc; 45 us per RK4 step and 22 us per Euler
step on a 2-core machine). A run whose estimate exceeds :data:`MAX_MEMORY_BYTES` or
:data:`MAX_TIME_S` is refused unless the caller says yes (``--yes`` on the command line).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from hill_mj.physics import hill
from hill_mj.defaults import MAX_ISOMETRIC_S
from hill_mj.physics.params import HillParams

__all__ = ["RunTooLargeError", "Estimate", "BYTES_PER_STEP", "SECONDS_PER_STEP", "MAX_MEMORY_BYTES", "MAX_TIME_S",
           "isometric_steps", "isovelocity_steps", "force_velocity_steps", "check"]

#: Memory per sampled step, bytes (the run's buffers and its Trace; rounded up from 144 B).
BYTES_PER_STEP = 160
#: Wall time per step, s (RK4, the default integrator; Euler takes half).
SECONDS_PER_STEP = 50e-6
#: Largest run done without asking: 1 GiB of samples, 10 minutes.
MAX_MEMORY_BYTES = 2**30
MAX_TIME_S = 600.0


class RunTooLargeError(ValueError):
    """A run would need more memory or time than the limits, and was not confirmed."""


@dataclasses.dataclass(frozen=True)
class Estimate:
    """One command's work: steps simulated, steps kept in memory at once, and their cost."""

    steps: float  # steps simulated
    samples: float  # steps whose samples are kept at once (force-velocity keeps every run)

    @property
    def memory_bytes(self) -> float:
        return self.samples * BYTES_PER_STEP

    @property
    def time_s(self) -> float:
        return self.steps * SECONDS_PER_STEP

    def __add__(self, other: Estimate) -> Estimate:
        return Estimate(self.steps + other.steps, self.samples + other.samples)

    def describe(self) -> str:
        from hill_mj.progress import format_duration

        return (f"{self.steps:.3g} steps, about {self.memory_bytes / 2**20:,.0f} MiB of memory and "
                f"{format_duration(self.time_s)}")


def _steps(duration_s: float, dt_s: float) -> float:
    try:
        return duration_s / dt_s if dt_s > 0 else math.nan
    except (TypeError, ZeroDivisionError, OverflowError):
        return math.nan


def hold_time_s(params: HillParams, hold_s: float | None, plateau_fraction: float = 0.99) -> float:
    """The isometric hold before shortening: ``hold_s``, or the closed-form rise to the plateau."""
    if hold_s is not None:
        return hold_s
    return min(float(hill.isometric_rise_time(params, plateau_fraction * params.P0_mN_mm2)), MAX_ISOMETRIC_S)


#: A clamp run until steady settles in about this many time constants of the CE-SE loop at its
#: steady force (the remaining error falls as exp(-t/tau); 1e-7 is 16 tau, plus the detector's windows).
SETTLE_TIME_CONSTANTS = 25.0


def shortening_time_s(params: HillParams, velocity_L0_s: float, duration_s: float | None) -> float:
    """How long a clamp shortens: ``duration_s``; else about :data:`SETTLE_TIME_CONSTANTS` time constants
    tau = (a + P)^2 / (alpha b (P0 + a)) of the CE-SE loop at the steady force P(v), and never longer
    than the MTU's length allows (down to Lse0) or the protocol's limit at v = 0."""
    if duration_s is not None:
        return duration_s
    if not (isinstance(velocity_L0_s, (int, float)) and 0 <= velocity_L0_s < math.inf):
        return math.nan  # the protocol refuses it, with its own message
    p = params
    P = max(float(hill.steady_force(p, velocity_L0_s)), 0.0)
    tau = (p.a_mN_mm2 + P) ** 2 / (p.alpha_mN_mm2_per_L0 * p.b_L0_s * (p.P0_mN_mm2 + p.a_mN_mm2))
    limit = MAX_ISOMETRIC_S if velocity_L0_s <= 0 else (1.0 - p.Lse0_L0) / velocity_L0_s
    return min(SETTLE_TIME_CONSTANTS * tau + 0.1, limit)


def isometric_steps(duration_s: float, dt_s: float) -> Estimate:
    n = _steps(duration_s, dt_s)
    return Estimate(n, n)


def isovelocity_steps(params: HillParams, velocity_L0_s: float, dt_s: float, *, hold_s: float | None = None,
                      duration_s: float | None = None) -> Estimate:
    n = _steps(hold_time_s(params, hold_s) + shortening_time_s(params, velocity_L0_s, duration_s), dt_s)
    return Estimate(n, n)


def force_velocity_steps(params: HillParams, velocities_L0_s: Sequence[float], dt_s: float, *,
                         hold_s: float | None = None, duration_s: float | None = None) -> Estimate:
    """One hold, then each velocity's clamp; every clamp's Trace keeps a copy of the hold."""
    hold = _steps(hold_time_s(params, hold_s), dt_s)
    if duration_s is not None:
        shortening = _steps(duration_s, dt_s) * len(velocities_L0_s)
    else:  # many velocities (--points 1000000) are estimated at a sample of them
        v = np.asarray(velocities_L0_s, dtype=float)
        sample = v if v.size <= 1000 else v[np.linspace(0, v.size - 1, 1000).astype(int)]
        per = np.mean([_steps(shortening_time_s(params, float(x), None), dt_s) for x in sample]) if v.size else 0.0
        shortening = float(per) * v.size
    return Estimate(hold + shortening, hold * len(velocities_L0_s) + shortening)


def check(estimate: Estimate, what: str, *, yes: bool = False, advice: str = "") -> Estimate:
    """Refuse ``estimate`` beyond the limits unless ``yes``; return it. An estimate that is not a
    positive finite number (from a time step or duration the protocol itself refuses) passes."""
    if yes or not (0 < estimate.steps < math.inf and 0 <= estimate.samples < math.inf):
        return estimate
    if estimate.memory_bytes > MAX_MEMORY_BYTES or estimate.time_s > MAX_TIME_S:
        raise RunTooLargeError(
            f"{what} could take up to {estimate.describe()}, beyond the limits of "
            f"{MAX_MEMORY_BYTES / 2**20:,.0f} MiB and {MAX_TIME_S / 60:g} min"
            f"{': ' + advice if advice else ''}; or pass --yes to run it anyway"
        )
    return estimate
