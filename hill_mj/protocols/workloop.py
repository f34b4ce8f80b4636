"""Work loops (Josephson's method): net work and mean power per cycle of the MTU under a sinusoidal length.

The MTU rig of :mod:`hill_mj.protocols.rig` is driven through L(t) = L0 (1 + e sin(2 pi f t))
(:class:`~hill_mj.protocols.clamps.Sinusoid`: each cycle starts at L0 while lengthening) from rest, and each
cycle's net work -∮ P dL is read from the samples with the trapezoid rule
(:attr:`hill_mj.outputs.trace.Trace.step_work_density`: exact for MuJoCo's Euler path, second order under
RK4). Positive net work is work the muscle did on the clamp: its force–length loop runs
anticlockwise (higher force while shortening than while lengthening); a loop that runs clockwise
absorbs work (negative net work).

By default the rig's muscle has no activation dynamics: it is maximally active throughout every
cycle, as in every other protocol here, and :func:`work_loop` refuses a stimulus phase or duty.
Given activation dynamics (``activation=``), it is stimulated as in Josephson's experiments: the
excitation is 1 for ``duty`` of each cycle from ``phase`` of the cycle after its start (both
fractions of the cycle; the cycle starts at L0 lengthening, so phase 0.25 is at peak length, the
onset of shortening), else 0; such a muscle can relax, so it also gets the lengthening branch of
:func:`hill_mj.engine.model.add_muscle` (a relaxed CE follows a stretch). A fully active Hill muscle absorbs work in a
sinusoidal loop: the CE's force is higher while it lengthens than while it shortens. For small
amplitudes it is a Maxwell element, a dashpot of (a + P0)/b in series with the SE's spring alpha,
whose net work per cycle is -pi e² alpha w tau / (1 + (w tau)²), w = 2 pi f, tau = (a + P0)/(b alpha)
(:func:`maxwell_net_work`).

Periodic steady state is detected, not assumed: the net work per cycle approaches its periodic
value geometrically, so from three successive cycles the tail |dW| rho / (1 - rho) (rho the ratio
of successive changes) estimates how far a cycle's net work still is from it, relative to the
cycle's |net work| (or, for a loop whose net work nearly cancels, to :data:`NET_WORK_FLOOR` of its
gross work ∮ |P dL| if that is larger). A cycle is periodic when that estimate is at most ``periodic_rtol``
and the previous cycle's was at most 10 × ``periodic_rtol``. Values of cycles that are not
periodic are returned marked (:attr:`WorkLoop.periodic`); :attr:`WorkLoop.steady_net_work_mJ_g`
refuses to give one.

References:
    Josephson RK (1985) Mechanical power output from striated muscle during cyclic contraction.
    J Exp Biol 114:493–512.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from hill_mj.physics import energetics
from hill_mj.protocols.clamps import Sinusoid
from hill_mj.physics.energetics import HeatModel
from hill_mj.physics.params import Activation, HillParams
from hill_mj.protocols.rig import DEFAULT_DT_S, DEFAULT_INTEGRATOR, NotSettledError, ProtocolError, Simulation, takes_params
from hill_mj.outputs.trace import Trace, _write_csv

__all__ = [
    "WorkLoop",
    "work_loop",
    "maxwell_net_work",
    "stimulus_excitation",
    "WORK_LOOP_COLUMNS",
    "DEFAULT_PERIODIC_RTOL",
    "NET_WORK_FLOOR",
    "MAX_CYCLES",
    "MIN_CYCLES",
    "MIN_STEPS_PER_CYCLE",
    "MAX_STEPS",
]

#: Estimated remaining change of a cycle's net work, relative to it, at which the loop counts as
#: periodic.
DEFAULT_PERIODIC_RTOL = 1e-4
#: Run until periodic, but never more cycles than this.
MAX_CYCLES = 200
#: Periodicity is judged from three successive cycles, and the cycle before must agree too.
MIN_CYCLES = 4
#: A cycle must span at least this many time steps (20 samples per sinusoid).
MIN_STEPS_PER_CYCLE = 20
#: No run longer than this many MuJoCo steps (about a minute on one core).
MAX_STEPS = 5_000_000
#: The periodicity test is relative to a cycle's |net work|, but never to less than this fraction of
#: its gross work (where the positive and negative work nearly cancel).
NET_WORK_FLOOR = 1e-3
#: A cycle boundary within this fraction of a step from a sample falls on the sample.
_ON_SAMPLE = 1e-6
#: Changes of a cycle's net work below this fraction of its gross work are rounding, not a trend.
_ROUNDING = 1e-11

#: CSV columns of the per-cycle table, in order.
WORK_LOOP_COLUMNS = (
    "cycle",
    "start_time_s",
    "net_work_mJ_g",
    "net_work_mN_mm2_L0",
    "mean_power_mW_g",
    "heat_mJ_g",
    "periodic_error_estimate",
    "periodic",
)


def maxwell_net_work(params: HillParams, frequency_Hz: float, strain_amplitude_L0: float) -> float:
    """Net work per cycle of a fully active Hill MTU at small amplitude, mN/mm²·L0 (negative: absorbed).

    Linearised about P0, Hill's CE is a dashpot: dP/dv = -(a + P0)/b at v = 0. In series with the
    SE (stiffness alpha) it is a Maxwell element with time constant tau = (a + P0)/(b alpha), and
    a sinusoid of amplitude e at w = 2 pi f costs it pi e² alpha w tau / (1 + (w tau)²) per cycle
    (its loss modulus). Valid while e w is small against b and e alpha against a + P0.
    """
    p = params
    tau = (p.a_mN_mm2 + p.P0_mN_mm2) / (p.b_L0_s * p.alpha_mN_mm2_per_L0)
    wt = 2.0 * math.pi * frequency_Hz * tau
    return -math.pi * strain_amplitude_L0**2 * p.alpha_mN_mm2_per_L0 * wt / (1.0 + wt * wt)


@dataclasses.dataclass(frozen=True, eq=False)
class WorkLoop:
    """A work loop's cycles: per-cycle net work, mean power and heat, and whether each was periodic.

    Arrays have one entry per cycle (``periodic_error_estimate``: the estimated remaining change of
    the cycle's net work, relative to it, see the module docstring); cycle k runs from ``cycle_start_s[k]`` for one period.
    Energies are per unit mass (mJ/g) or per unit volume (mN/mm²·L0 = kJ/m³); positive net work is
    done by the muscle. ``trace`` holds every sample of the run.
    """

    params: HillParams
    frequency_Hz: float
    strain_amplitude_L0: float
    trace: Trace
    cycle_start_s: np.ndarray
    net_work_mN_mm2_L0: np.ndarray
    gross_work_mN_mm2_L0: np.ndarray
    heat_mN_mm2_L0: np.ndarray
    periodic_error_estimate: np.ndarray
    periodic_rtol: float
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def period_s(self) -> float:
        return 1.0 / self.frequency_Hz

    @property
    def cycles(self) -> int:
        return len(self.net_work_mN_mm2_L0)

    def __len__(self) -> int:
        return self.cycles

    @property
    def cycle(self) -> np.ndarray:
        """Cycle numbers, 1 = the first."""
        return np.arange(1, self.cycles + 1)

    @property
    def start_time_s(self) -> np.ndarray:
        return self.cycle_start_s

    @property
    def net_work_mJ_g(self) -> np.ndarray:
        """Net work per cycle, -∮ P dL, mJ/g (positive: done by the muscle)."""
        return energetics.to_mJ_per_g(self.params, self.net_work_mN_mm2_L0)

    @property
    def mean_power_mW_g(self) -> np.ndarray:
        """Mean power per cycle, net work / period, mW/g."""
        return energetics.to_mW_per_g(self.params, self.net_work_mN_mm2_L0 * self.frequency_Hz)

    @property
    def heat_mJ_g(self) -> np.ndarray:
        """Heat produced per cycle, mJ/g."""
        return energetics.to_mJ_per_g(self.params, self.heat_mN_mm2_L0)

    @property
    def periodic(self) -> np.ndarray:
        """Whether each cycle's net work is periodic within ``periodic_rtol`` (module docstring)."""
        e = self.periodic_error_estimate
        ok = e <= self.periodic_rtol
        ok[1:] &= e[:-1] <= 10 * self.periodic_rtol
        ok[:1] = False
        return ok

    @property
    def steady(self) -> bool:
        """Whether the last cycle reached the periodic steady state."""
        return bool(self.periodic[-1])

    def _steady(self, values: np.ndarray, what: str) -> float:
        if not self.steady:
            raise NotSettledError(
                f"work loop at {self.frequency_Hz:g} Hz, amplitude {self.strain_amplitude_L0:g} L0: the {what} of the "
                f"last of {self.cycles} cycles is not periodic (estimated remaining change "
                f"{self.periodic_error_estimate[-1]:.3g} of its net work > periodic_rtol = {self.periodic_rtol:g}); "
                f"run more cycles (cycles=None runs until periodic) or loosen periodic_rtol",
                self.trace,
            )
        return float(values[-1])

    @property
    def steady_net_work_mJ_g(self) -> float:
        """Net work of the last cycle, mJ/g, if it is periodic; else :class:`NotSettledError`."""
        return self._steady(self.net_work_mJ_g, "net work")

    @property
    def steady_mean_power_mW_g(self) -> float:
        """Mean power of the last cycle, mW/g, if it is periodic; else :class:`NotSettledError`."""
        return self._steady(self.mean_power_mW_g, "mean power")

    def cycle_samples(self, k: int = -1) -> slice:
        """Indices of ``trace`` samples within cycle ``k`` (0-based, negative from the end), both ends
        included where a sample falls on them."""
        k = range(self.cycles)[k]
        t = self.trace.time_s
        half = 0.5 * float(self.meta["dt_s"])
        start = self.cycle_start_s[k]
        lo = int(np.searchsorted(t, start - half))
        hi = int(np.searchsorted(t, start + self.period_s + half))
        return slice(lo, hi)

    def column(self, name: str) -> np.ndarray:
        """One of :data:`WORK_LOOP_COLUMNS` by name."""
        if name not in WORK_LOOP_COLUMNS:
            raise KeyError(f"unknown work-loop column {name!r}; columns are {', '.join(WORK_LOOP_COLUMNS)}")
        if name == "periodic":
            return self.periodic.astype(float)
        return np.asarray(getattr(self, name), dtype=float)

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write :data:`WORK_LOOP_COLUMNS`, one row per cycle, to ``path`` atomically (periodic: 1 or 0)."""
        return _write_csv(path, WORK_LOOP_COLUMNS, [self.column(c) for c in WORK_LOOP_COLUMNS], "work-loop CSV")


def _at(trace: Trace, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cumulative net work, gross work and heat (mN/mm²·L0) at ``times`` within the trace.

    Between samples the force is linear and the length moves along the clamp's straight line, as
    for :attr:`Trace.step_work_density`, so a boundary within a step gets the exact share of that
    step's trapezoid; the heat is interpolated linearly.
    """
    t, P, L, H = trace.time_s, trace.force_mN_mm2, trace.length_L0, trace.heat_density
    steps = trace.step_work_density
    work = np.concatenate([[0.0], np.cumsum(steps)])
    gross = np.concatenate([[0.0], np.cumsum(np.abs(steps))])
    n = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    theta = np.clip((times - t[n]) / (t[n + 1] - t[n]), 0.0, 1.0)
    # A boundary within rounding of a sample (MuJoCo's clock adds dt step by step) is that sample.
    theta = np.where(theta < _ON_SAMPLE, 0.0, np.where(theta > 1.0 - _ON_SAMPLE, 1.0, theta))
    dL, P_end = theta * (L[n + 1] - L[n]), P[n] + theta * (P[n + 1] - P[n])
    part = -0.5 * (P[n] + P_end) * dL

    def at(cumulative: np.ndarray, within: np.ndarray) -> np.ndarray:  # exactly the sample's value on a sample
        return np.where(theta == 0.0, cumulative[n], np.where(theta == 1.0, cumulative[n + 1], cumulative[n] + within))

    return at(work, part), at(gross, np.abs(part)), at(H, theta * (H[n + 1] - H[n]))


def _periodic_errors(net: np.ndarray, gross: np.ndarray) -> np.ndarray:
    """Estimated remaining change of each cycle's net work, relative to its |net work| or NET_WORK_FLOOR of
    its gross work, whichever is larger (inf: not known yet, or not converging)."""
    errors = np.full(len(net), math.inf)
    for j in range(2, len(net)):
        d1, d0 = net[j] - net[j - 1], net[j - 1] - net[j - 2]
        scale = max(abs(net[j]), NET_WORK_FLOOR * gross[j])
        if abs(d1) <= _ROUNDING * gross[j]:
            errors[j] = abs(d1) / scale
        elif d0 != 0.0 and abs(d1 / d0) < 1.0:
            rho = abs(d1 / d0)
            errors[j] = abs(d1) * rho / (1.0 - rho) / scale
    return errors


def _cycle_table(trace: Trace, period_s: float, cycles: int) -> tuple[np.ndarray, ...]:
    bounds = period_s * np.arange(cycles + 1)
    work, gross, heat = _at(trace, bounds)
    net, g = np.diff(work), np.diff(gross)
    return bounds[:-1], net, g, np.diff(heat), _periodic_errors(net, g)


def stimulus_excitation(time_s: np.ndarray, frequency_Hz: float, phase: float, duty: float) -> np.ndarray:
    """Josephson's stimulus: 1 from phase × period after each cycle's start for duty × period, else 0.

    Times within 1e-9 of a cycle of an edge count as past it (so that edges at whole steps are
    not lost to the rounding of the step times)."""
    x = np.mod(np.asarray(time_s, dtype=float) * frequency_Hz - phase + 1e-9, 1.0)
    return (x < duty).astype(float)


def _number(name: str, value: object, unit: str, low: float, high: float, *, low_open: bool = True,
            high_open: bool = True) -> float:
    ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    if ok:
        ok = (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        lo, hi = ("(" if low_open else "["), (")" if high_open else "]")
        raise ProtocolError(f"{name} = {value!r}{' ' + unit if unit else ''}: must be a finite number in "
                            f"{lo}{low:g}, {high:g}{hi}")
    return float(value)


@takes_params
def work_loop(
    params: HillParams,
    *,
    frequency_Hz: float,
    strain_amplitude_L0: float,
    cycles: int | None = None,
    activation: Activation | None = None,
    phase: float | None = None,
    duty: float | None = None,
    periodic_rtol: float = DEFAULT_PERIODIC_RTOL,
    dt_s: float = DEFAULT_DT_S,
    integrator: str = DEFAULT_INTEGRATOR,
    heat_model: HeatModel | None = None,
    meta: dict | None = None,
) -> WorkLoop:
    """Josephson's work loop on the MTU rig: sinusoidal length about L0 from rest, stimulated in phase
    with it or (without ``activation``) maximally active throughout.

    Args:
        frequency_Hz: cycle frequency, Hz (> 0; a cycle must span at least
            :data:`MIN_STEPS_PER_CYCLE` steps of ``dt_s``).
        strain_amplitude_L0: amplitude of the sinusoid, L0 (half the peak-to-peak excursion), in
            (0, 1 - Lse0): the MTU must stay longer than the SE's slack length, or the CE would
            have no length left.
        cycles: how many cycles to run (at least :data:`MIN_CYCLES`); None runs until the net work
            is periodic (see the module docstring), at most :data:`MAX_CYCLES`.
        activation: activation dynamics for the muscle (e.g. ``hill_mj.ACTIVATION_PRESETS["edl"]``),
            which then also gets the lengthening branch (:func:`hill_mj.models.mtu.spec`); None (the
            default): no activation dynamics, the muscle maximally active throughout every cycle.
        phase, duty: with ``activation`` (and only then), both required. Each cycle the excitation is 1
            from ``phase`` × period after the cycle's start (L0, lengthening; 0.25 is peak length, the
            onset of shortening) for ``duty`` × period, else 0. phase in [0, 1), duty in (0, 1]. The
            excitation is sampled at each step's start and held over the step (MuJoCo's ctrl), so the
            stimulus edges fall on the first steps at or after those times.
        periodic_rtol: tolerance of the periodicity test, relative to a cycle's net work, in (0, 1).
        dt_s, integrator, heat_model, meta: as for :class:`hill_mj.protocols.rig.Simulation`.

    Returns a :class:`WorkLoop`; cycles that are not periodic are marked, never reported as plain.
    Raises :class:`ProtocolError` for bad arguments and :class:`~hill_mj.protocols.rig.SimulationError`
    if the run goes wrong.
    """
    if not isinstance(params, HillParams):
        raise TypeError(f"work_loop: params must be a HillParams (e.g. hill_mj.preset('soleus')), got "
                        f"{type(params).__name__} {params!r}")
    if activation is None:
        for name, value in (("phase", phase), ("duty", duty)):
            if value is not None:
                raise ProtocolError(
                    f"{name} = {value!r}: without activation dynamics the MTU rig's muscle is maximally active "
                    f"throughout every cycle, so there is no stimulus whose phase or duty could be set; leave "
                    f"phase and duty unset, or give activation= (e.g. hill_mj.ACTIVATION_PRESETS['soleus'])"
                )
    else:
        if not isinstance(activation, Activation):
            raise TypeError(f"work_loop: activation must be a hill_mj.Activation or None, got "
                            f"{type(activation).__name__}")
        if phase is None or duty is None:
            raise ProtocolError(f"phase = {phase!r}, duty = {duty!r}: a stimulated work loop (activation given) needs "
                                f"both, as fractions of the cycle: phase in [0, 1), duty in (0, 1]")
        phase = _number("phase", phase, "of the cycle", 0.0, 1.0, low_open=False)
        duty = _number("duty", duty, "of the cycle", 0.0, 1.0, high_open=False)
    f = _number("frequency_Hz", frequency_Hz, "Hz", 0.0, math.inf)
    limit = 1.0 - params.Lse0_L0
    try:
        amplitude = _number("strain_amplitude_L0", strain_amplitude_L0, "L0", 0.0, limit)
    except ProtocolError as exc:
        raise ProtocolError(f"{exc} (1 - Lse0 = {limit:g}): the MTU must stay longer than the SE's slack length "
                            f"Lse0 = {params.Lse0_L0:g} L0, or the CE would have no length left") from None
    rtol = _number("periodic_rtol", periodic_rtol, "", 0.0, 1.0)
    dt = _number("dt_s", dt_s, "s", 0.0, math.inf)
    period = 1.0 / f
    if period / dt < MIN_STEPS_PER_CYCLE:
        raise ProtocolError(
            f"frequency_Hz = {frequency_Hz!r} Hz with dt_s = {dt_s!r} s gives {period / dt:.3g} steps per cycle; at "
            f"least {MIN_STEPS_PER_CYCLE} are needed: lower the frequency to at most "
            f"{1.0 / (MIN_STEPS_PER_CYCLE * dt):.4g} Hz or use dt_s <= {period / MIN_STEPS_PER_CYCLE:.3g} s"
        )
    if cycles is not None and (isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)) or not
                               MIN_CYCLES <= cycles <= MAX_CYCLES):
        raise ProtocolError(f"cycles = {cycles!r}: must be None (until periodic) or an integer in "
                            f"[{MIN_CYCLES}, {MAX_CYCLES}]")
    most = MAX_CYCLES if cycles is None else int(cycles)
    steps = math.ceil(most * period / dt)
    if steps > MAX_STEPS:
        raise ProtocolError(
            f"{most} cycles at {f:g} Hz with dt_s = {dt:g} s would take {steps:,} steps, more than "
            f"{MAX_STEPS:,}: use fewer cycles, a higher frequency or a larger dt_s"
        )

    clamp = Sinusoid(f, amplitude)
    stimulus = None if activation is None else {"phase": phase, "duty": duty, "tau_act_s": activation.tau_act_s,
                                                "tau_deact_s": activation.tau_deact_s}
    sim = Simulation(params, dt_s=dt, integrator=integrator, heat_model=heat_model, activation=activation,
                     meta={"protocol": "work_loop", "frequency_Hz": f, "strain_amplitude_L0": amplitude,
                           "stimulus": stimulus, **(meta or {})})
    excitation = None if activation is None else (lambda t: stimulus_excitation(t, f, phase, duty))
    done = 0
    for k in range(1, most + 1):
        target = math.ceil(k * period / dt - 1e-9)  # the first sample at or after the cycle's end
        sim.run(clamp, (target - done) * dt, excitation=excitation)
        done = target
        if cycles is None and k >= MIN_CYCLES:
            *_, errors = _cycle_table(sim.trace(ce_velocities=False), period, k)
            if errors[-1] <= rtol and errors[-2] <= 10 * rtol:
                break
    trace = sim.trace()
    starts, net, gross, heat, errors = _cycle_table(trace, period, k)
    return WorkLoop(params=params, frequency_Hz=f, strain_amplitude_L0=amplitude, trace=trace, cycle_start_s=starts,
                    net_work_mN_mm2_L0=net, gross_work_mN_mm2_L0=gross, heat_mN_mm2_L0=heat,
                    periodic_error_estimate=errors, periodic_rtol=rtol,
                    meta={**trace.meta, "cycles_requested": cycles})
