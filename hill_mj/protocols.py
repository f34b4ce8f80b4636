"""Experiments on the MTU rig: isometric tetanus, constant-velocity (isovelocity) clamp, force–velocity.

Each protocol builds the rig of :mod:`hill_mj.models.mtu`, steps it in MuJoCo with the Hill
callback installed while a clamp holds the length, and returns what was sampled as a
:class:`~hill_mj.trace.Trace` (or a :class:`~hill_mj.trace.ForceVelocityCurve`).

Steady state is detected, not assumed. In a constant-velocity clamp the force relaxes onto
Hill's P(v) geometrically (at the rate :func:`hill_mj.hill.relaxation_rate`), so the changes of
the force over successive windows shrink by a constant ratio rho; their geometric tail
|dP| rho / (1 - rho) estimates how far the force still is from its steady value. The force is
steady when that estimate, relative to the force, is below ``steady_rtol``, having been below
10 × ``steady_rtol`` one window earlier. Both MuJoCo's Euler and RK4 keep Hill's P(v) as their exact fixed point, so the steady force
does not depend on the time step.

A run that goes wrong stops with :class:`SimulationError`, whose ``trace`` holds everything
sampled up to the last good step.
"""

from __future__ import annotations

import copy
import math
import warnings
from typing import Callable, Sequence

import mujoco
import numpy as np

from hill_mj import actuator
from hill_mj.energetics import HeatModel
from hill_mj.defaults import DEFAULT_DT_S, DEFAULT_INTEGRATOR, FV_MAX_FRACTION_OF_VMAX, MAX_ISOMETRIC_S  # noqa: F401
from hill_mj.clamps import Clamp, ClampError, ConstantVelocity, Isometric, check_lengths
from hill_mj.model import INTEGRATORS, muscle
from hill_mj.models import mtu
from hill_mj.params import HillParams
from hill_mj.trace import ForceVelocityCurve, Trace

__all__ = [
    "Simulation",
    "SimulationError",
    "NotSettledError",
    "ProtocolError",
    "isometric",
    "isovelocity",
    "isotonic",
    "force_velocity",
    "velocities_for_points",
    "fastest_time_constant_s",
    "DEFAULT_DT_S",
    "DEFAULT_INTEGRATOR",
    "DEFAULT_STEADY_RTOL",
    "DEFAULT_PLATEAU_FRACTION",
    "FV_MAX_FRACTION_OF_VMAX",
]

#: Estimated remaining relative force error at which a constant-velocity clamp counts as steady.
DEFAULT_STEADY_RTOL = 1e-7
#: Steady-state tolerance of the isotonic experiment, whose mass-spring transient needs more of the
#: MTU's length to die out: its velocity is read once the estimated remaining error is 1e-4.
ISOTONIC_STEADY_RTOL = 1e-4
#: The isometric hold before shortening ends when the force reaches this fraction of P0.
DEFAULT_PLATEAU_FRACTION = 0.99
#: Window over which force changes are compared for steady state, s (at least 10 steps).
STEADY_WINDOW_S = 0.02
#: Oscillation detector: over the last 2 × this many steps, at least this many / 2 reversals of
#: the force's direction, with a swing that is not dying out, mean the integration has gone unstable.
_OSCILLATION_STEPS = 16


class ProtocolError(ValueError):
    """A protocol argument (velocity, duration, time step, ...) is not allowed."""


class SimulationError(RuntimeError):
    """A simulation stopped because it went wrong; ``trace`` keeps what was sampled until then."""

    def __init__(self, message: str, trace: Trace):
        super().__init__(message)
        self.trace = trace


class NotSettledError(SimulationError):
    """A constant-velocity clamp ran out of length before its force was steady."""


def _positive_finite(name: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < math.inf):
        raise ProtocolError(f"{name} = {value!r} {unit}: must be positive and finite")
    return float(value)


def fastest_time_constant_s(p: HillParams) -> float:
    """Shortest time constant of the CE–SE loop, s: 1/(alpha |dv_ce/dP|) at P = 0."""
    return p.a_mN_mm2**2 / (p.alpha_mN_mm2_per_L0 * p.b_L0_s * (p.P0_mN_mm2 + p.a_mN_mm2))


class Simulation:
    """The MTU rig with one Hill muscle, stepped segment by segment under clamps, sampling every step.

    Args:
        params: the muscle.
        dt_s: MuJoCo time step, s.
        integrator: one of ``euler``, ``rk4``, ``implicit``, ``implicitfast``.
        heat_model: a heat model of :mod:`hill_mj.energetics` (default: Hill 1938).
        load_mass, gravity_L0_s2: turn the rig for the isotonic experiment (see
            :func:`hill_mj.models.mtu.spec`); clamps still hold the length while they run.
        meta: labels copied into every Trace (e.g. ``fiber``, ``protocol``).
    """

    def __init__(
        self,
        params: HillParams,
        *,
        dt_s: float = DEFAULT_DT_S,
        integrator: str = DEFAULT_INTEGRATOR,
        heat_model: HeatModel | None = None,
        load_mass: float | None = None,
        gravity_L0_s2: float = 981.0,
        meta: dict | None = None,
    ):
        dt_s = _positive_finite("dt_s", dt_s, "s")
        if integrator not in INTEGRATORS:
            raise ProtocolError(f"integrator = {integrator!r}: choose one of {', '.join(INTEGRATORS)}")
        fastest = fastest_time_constant_s(params)
        if dt_s > fastest:
            warnings.warn(
                f"dt_s = {dt_s:g} s is longer than the fastest CE–SE time constant "
                f"a²/(alpha b (P0 + a)) = {fastest:.3g} s: force transients will be inaccurate, and "
                f"explicit Euler goes unstable near zero force above twice that; steady forces are unaffected",
                RuntimeWarning,
                stacklevel=2,
            )
        self.params = params
        self.dt_s = dt_s
        self.integrator = integrator
        self.model = mtu.compile_model(params, timestep_s=dt_s, integrator=integrator, heat_model=heat_model,
                                       load_mass=load_mass, gravity_L0_s2=gravity_L0_s2)
        self.data = mujoco.MjData(self.model)
        self.muscle = muscle(self.model, mtu.MUSCLE)
        self.heat_model = self.muscle.heat_model
        self.meta = {"dt_s": dt_s, "integrator": integrator, "heat_model": self.heat_model.name, **(meta or {})}
        self._chunks: list[tuple[np.ndarray, ...]] = []  # (time, L, CE shortening s, heat, v) per segment
        self._target_L0 = 1.0  # where the clamp has put the MTU at the current time
        self._max_deviation_L0 = 0.0

    #: Called with the simulated time, s, every few steps (at the health checks) while a segment runs.
    progress: Callable[[float], None] | None = None

    def fork(self) -> "Simulation":
        """An independent copy that continues from the current state and record."""
        twin = copy.copy(self)
        twin.data = copy.copy(self.data)
        twin._chunks = list(self._chunks)
        twin.meta = dict(self.meta)
        return twin

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def force(self) -> float:
        """SE force of the current state, mN/mm² (the formula MuJoCo's actuator evaluates)."""
        mu, p = self.muscle, self.params
        P = p.alpha_mN_mm2_per_L0 * (self._target_L0 - mu.length_ref_L0 + self.data.act[mu.ce_adr])
        return max(float(P), 0.0)

    def run(
        self,
        clamp: Clamp,
        duration_s: float,
        *,
        until_force_mN_mm2: float | None = None,
        until: Callable[[np.ndarray], bool] | None = None,
        check_every_steps: int | None = None,
    ) -> bool:
        """Step for ``duration_s`` under ``clamp``, or until a stop condition holds.

        ``until_force_mN_mm2`` stops at the first step after which the force has reached that
        value; ``until(force)`` is asked every ``check_every_steps`` steps with this segment's
        forces of the last ``2 * check_every_steps + 1`` samples. Returns True if a stop condition
        ended the segment.
        """
        m, d, mu, p = self.model, self.data, self.muscle, self.params
        dt = self.dt_s
        n = int(round(_positive_finite("duration_s", duration_s, "s") / dt))
        if n < 1:
            raise ProtocolError(f"duration_s = {duration_s!r} s is shorter than one step (dt = {dt} s)")
        times = d.time + dt * np.arange(n + 1)
        L = clamp.lengths(times)
        check_lengths(p, times, L, clamp)
        velocity = np.diff(L) / -dt + 0.0  # shortening positive; + 0.0 turns -0.0 into 0.0
        qvel_next = -velocity
        check = check_every_steps or max(10, int(round(STEADY_WINDOW_S / dt)))

        t_rec, s_rec, h_rec = np.empty(n), np.empty(n), np.empty(n)  # time, CE shortening, heat
        qpos, qvel, act = memoryview(d.qpos), memoryview(d.qvel), memoryview(d.act)
        j = m.jnt_qposadr[m.joint(mtu.JOINT).id]
        jv = m.jnt_dofadr[m.joint(mtu.JOINT).id]
        ce, heat = mu.ce_adr, mu.heat_adr
        alpha, l_ref = p.alpha_mN_mm2_per_L0, mu.length_ref_L0
        stopped, done, checked, max_dev, error = False, 0, 0, 0.0, None

        with actuator.installed():
            for i in range(n):
                qpos[j] = L[i]
                qvel[jv] = qvel_next[i]
                t_rec[i], s_rec[i], h_rec[i] = d.time, act[ce], act[heat]
                mujoco.mj_step(m, d)
                done = i + 1
                dev = abs(qpos[j] - L[i + 1])
                if dev > max_dev:
                    max_dev = dev
                if until_force_mN_mm2 is not None and alpha * (L[i + 1] - l_ref + act[ce]) >= until_force_mN_mm2:
                    stopped = True
                    break
                if done % check == 0 or done == n:
                    error = self._health(t_rec, L, s_rec, h_rec, times, checked, done)
                    checked = done
                    if error is not None:
                        break
                    if self.progress is not None:
                        self.progress(d.time)
                    recent = slice(max(0, done - 2 * check - 1), done)
                    if until is not None and until(self._forces(L[recent], s_rec[recent])):
                        stopped = True
                        break

        if error is None and checked < done:
            error = self._health(t_rec, L, s_rec, h_rec, times, checked, done)
        if error is not None:
            good, message = error
            self._chunks.append((t_rec[:good], L[:good], s_rec[:good], h_rec[:good], velocity[:good]))
            raise SimulationError(message, self.trace(final=False))
        self._chunks.append((t_rec[:done], L[:done], s_rec[:done], h_rec[:done], velocity[:done]))
        self._target_L0 = float(L[done])
        self._max_deviation_L0 = max(self._max_deviation_L0, max_dev)
        return stopped

    def run_free(
        self,
        duration_s: float,
        *,
        until: Callable[[np.ndarray], bool] | None = None,
        check_every_steps: int | None = None,
    ) -> bool:
        """Step for ``duration_s`` with no clamp: the MTU's end moves as MuJoCo's dynamics say.

        ``until(velocity)`` is asked every ``check_every_steps`` steps with the shortening
        velocities of the last ``2 * check_every_steps + 1`` samples. Returns True if it stopped
        the segment. The CE running out of length or a non-finite state stops the run with a
        :class:`SimulationError`.
        """
        m, d, mu, p = self.model, self.data, self.muscle, self.params
        dt = self.dt_s
        n = int(round(_positive_finite("duration_s", duration_s, "s") / dt))
        check = check_every_steps or max(10, int(round(STEADY_WINDOW_S / dt)))
        times = d.time + dt * np.arange(n + 1)
        t_rec, L_rec, s_rec, h_rec, v_rec = (np.empty(n) for _ in range(5))
        qpos, qvel, act = memoryview(d.qpos), memoryview(d.qvel), memoryview(d.act)
        j = m.jnt_qposadr[m.joint(mtu.JOINT).id]
        jv = m.jnt_dofadr[m.joint(mtu.JOINT).id]
        ce, heat = mu.ce_adr, mu.heat_adr
        stopped, done, checked, error = False, 0, 0, None
        with actuator.installed():
            for i in range(n):
                t_rec[i], L_rec[i], v_rec[i] = d.time, qpos[j], -qvel[jv]
                s_rec[i], h_rec[i] = act[ce], act[heat]
                mujoco.mj_step(m, d)
                done = i + 1
                if done % check == 0 or done == n:
                    error = self._health(t_rec, L_rec, s_rec, h_rec, times, checked, done)
                    checked = done
                    if error is None and qpos[j] <= p.Lse0_L0:
                        error = done - 1, (f"the MTU shortened to L = {qpos[j]:.4g} L0 at t = {d.time:.6g} s, "
                                           f"down to the SE slack length Lse0 = {p.Lse0_L0:g} L0")
                    if error is not None:
                        break
                    recent = slice(max(0, done - 2 * check - 1), done)
                    if until is not None and until(v_rec[recent]):
                        stopped = True
                        break
        good = error[0] if error is not None else done
        self._chunks.append((t_rec[:good], L_rec[:good], s_rec[:good], h_rec[:good], v_rec[:good]))
        if error is not None:
            raise SimulationError(error[1], self.trace(final=False))
        self._target_L0 = float(qpos[j])
        return stopped

    def _forces(self, L: np.ndarray, s: np.ndarray) -> np.ndarray:
        """SE force at MTU lengths L and CE shortenings s, mN/mm²."""
        return np.maximum(self.params.alpha_mN_mm2_per_L0 * (L - self.muscle.length_ref_L0 + s), 0.0)

    def _health(self, t, L, s, h, times, start: int, stop: int) -> tuple[int, str] | None:
        """(index of the first bad sample, why) if samples ``start:stop`` show the run went wrong."""
        p, mu = self.params, self.muscle
        new = slice(start, stop)
        bad = ~(np.isfinite(s[new]) & np.isfinite(h[new]))
        if np.any(bad):
            i = start + int(np.argmax(bad))
            return i, f"simulation diverged at t = {t[i]:.6g} s (step {i}): the muscle state is not finite"
        slip = np.abs(t[new] - times[new]) > 0.5 * self.dt_s
        if np.any(slip):  # MuJoCo resets the data (and its clock) when accelerations blow up
            i = start + int(np.argmax(slip))
            return i, f"simulation diverged at t = {times[i]:.6g} s (step {i}): MuJoCo reset the data"
        lce = mu.ce_length_ref_L0 - s[new]
        gone = lce <= 0
        if np.any(gone):
            i = start + int(np.argmax(gone))
            return i, (
                f"the CE length reached {lce[i - start]:.4g} L0 at t = {t[i]:.6g} s (step {i}): the "
                f"clamp shortened the MTU (L = {L[i]:.4g} L0) further than the CE can take up"
            )
        tail = slice(max(0, stop - 2 * _OSCILLATION_STEPS), stop)
        P = self._forces(L[tail], s[tail])
        if len(P) == 2 * _OSCILLATION_STEPS:
            dP = np.diff(P)
            reversals = int(np.count_nonzero(dP[1:] * dP[:-1] < 0))
            older, recent = np.ptp(P[:_OSCILLATION_STEPS]), np.ptp(P[_OSCILLATION_STEPS:])
            if reversals >= _OSCILLATION_STEPS // 2 and recent >= 0.5 * older and recent > 1e-6 * p.P0_mN_mm2:
                i = stop - 1
                return i, (
                    f"simulation diverged at t = {t[i]:.6g} s (step {i}): the force keeps swinging "
                    f"between {P[_OSCILLATION_STEPS:].min():.4g} and {P[_OSCILLATION_STEPS:].max():.4g} mN/mm², "
                    f"reversing {reversals} times in {len(P)} steps, so dt = {self.dt_s:g} s is too "
                    f"long for the stiff CE–SE loop with the {self.integrator} integrator (explicit "
                    f"Euler needs dt < 2a²/(alpha b (P0 + a)) = {2 * fastest_time_constant_s(p):.3g} s "
                    f"near zero force with these parameters); use a smaller dt"
                )
        return None

    def trace(self, *, final: bool = True, **meta) -> Trace:
        """Everything sampled so far, plus (if ``final``) the current state, as a Trace."""
        t, L, s, h, v = (np.concatenate([c[k] for c in self._chunks]) if self._chunks else np.empty(0) for k in range(5))
        if final:
            d, mu = self.data, self.muscle
            t = np.append(t, d.time)
            L = np.append(L, self._target_L0)
            s = np.append(s, d.act[mu.ce_adr])
            h = np.append(h, d.act[mu.heat_adr])
            v = np.append(v, v[-1] if len(v) else 0.0)
        return Trace(
            params=self.params,
            time_s=t,
            length_L0=L,
            ce_length_L0=self.muscle.ce_length_ref_L0 - s,
            force_mN_mm2=self._forces(L, s),
            velocity_L0_s=v,
            heat_density=h,
            meta={**self.meta, "clamp_max_deviation_L0": self._max_deviation_L0, **meta},
            heat_model=self.heat_model,
        )


# --- protocols -------------------------------------------------------------------------------


def isometric(
    params: HillParams,
    *,
    duration_s: float = 2.0,
    length_L0: float = 1.0,
    dt_s: float = DEFAULT_DT_S,
    integrator: str = DEFAULT_INTEGRATOR,
    heat_model: HeatModel | None = None,
    meta: dict | None = None,
    progress: Callable[[float], None] | None = None,
) -> Trace:
    """Isometric tetanus: the MTU held at ``length_L0`` for ``duration_s`` from rest.
    ``progress(t)`` is called with the simulated time, s, every few steps."""
    sim = Simulation(params, dt_s=dt_s, integrator=integrator, heat_model=heat_model,
                     meta={"protocol": "isometric", **(meta or {})})
    sim.progress = progress
    sim.run(Isometric(length_L0), duration_s)
    return sim.trace()


def _check_velocity(params: HillParams, velocity_L0_s: object) -> float:
    if isinstance(velocity_L0_s, bool) or not isinstance(velocity_L0_s, (int, float)) or not math.isfinite(velocity_L0_s):
        raise ProtocolError(f"velocity_L0_s = {velocity_L0_s!r} L0/s: must be a finite number")
    if velocity_L0_s < 0:
        raise ProtocolError(
            f"velocity_L0_s = {velocity_L0_s!r} L0/s: must be >= 0 (shortening is positive); "
            f"Hill's hyperbola describes shortening, lengthening is not modelled"
        )
    return float(velocity_L0_s)


def _check_rtol(steady_rtol: object) -> None:
    if isinstance(steady_rtol, bool) or not isinstance(steady_rtol, (int, float)) or not 0 < steady_rtol < 1:
        raise ProtocolError(f"steady_rtol = {steady_rtol!r}: must be in (0, 1)")


def _check_shortening(params: HillParams, velocity: float, duration_s: float) -> None:
    """Refuse, before any step, a shortening that would take the MTU to Lse0 or below."""
    end = 1.0 - velocity * duration_s
    if end <= params.Lse0_L0:
        raise ClampError(
            f"shortening at {velocity:g} L0/s for {duration_s:g} s would take the MTU to "
            f"L = {end:.4g} L0, at or below the SE slack length Lse0 = {params.Lse0_L0:g} L0; "
            f"the longest allowed duration is {(1.0 - params.Lse0_L0) / velocity:.4g} s"
        )


def _hold(sim: Simulation, hold_s: float | None, plateau_fraction: float) -> float:
    """Isometric phase: for ``hold_s``, or until the force reaches plateau_fraction P0."""
    if hold_s is not None:
        sim.run(Isometric(), _positive_finite("hold_s", hold_s, "s"))
    else:
        if not (0 < plateau_fraction < 1):
            raise ProtocolError(f"plateau_fraction = {plateau_fraction!r}: must be in (0, 1)")
        reached = sim.run(
            Isometric(), MAX_ISOMETRIC_S, until_force_mN_mm2=plateau_fraction * sim.params.P0_mN_mm2
        )
        if not reached:
            raise SimulationError(
                f"the isometric force did not reach {plateau_fraction:g} P0 within {MAX_ISOMETRIC_S:g} s",
                sim.trace(),
            )
    return sim.time_s


def _steady_error(force: np.ndarray, window: int) -> float:
    """Estimated |P - P_steady| / P from the last three samples ``window`` steps apart."""
    if len(force) < 2 * window + 1:
        return math.inf
    p2, p1, p0 = force[-1], force[-1 - window], force[-1 - 2 * window]
    d1, d0 = p2 - p1, p1 - p0
    if d1 == 0.0:
        return 0.0
    if d0 == 0.0:
        return math.inf
    rho = abs(d1 / d0)
    if rho >= 1.0 or p2 <= 0.0:
        return math.inf
    return abs(d1) * rho / (1.0 - rho) / p2


def _shorten(
    sim: Simulation,
    velocity: float,
    duration_s: float | None,
    steady_rtol: float,
) -> dict:
    """Constant-velocity phase from the current state; returns what the Trace's meta records."""
    p = sim.params
    start = sim.time_s
    clamp = ConstantVelocity(velocity, start_s=start)
    window = max(10, int(round(STEADY_WINDOW_S / sim.dt_s)))
    last_errors: list[float] = []

    def steady(force: np.ndarray) -> bool:
        last_errors.append(_steady_error(force, window))
        # Below tolerance now, and already decaying geometrically one window earlier.
        return len(last_errors) >= 2 and last_errors[-1] <= steady_rtol and last_errors[-2] <= 10 * steady_rtol

    if duration_s is not None:
        sim.run(clamp, _positive_finite("duration_s", duration_s, "s"))
        force = sim.trace().force_mN_mm2
        error = _steady_error(force[force.size - int(round(duration_s / sim.dt_s)) - 1:], window)
        settled = error <= steady_rtol
    else:
        # As long as the length allows: stop one step before L would reach Lse0.
        budget = MAX_ISOMETRIC_S if velocity == 0 else (1.0 - p.Lse0_L0) / velocity - sim.dt_s
        try:
            settled = sim.run(clamp, max(budget, sim.dt_s), until=steady, check_every_steps=window)
        except SimulationError as exc:
            if "CE length" not in str(exc):
                raise
            settled = False
        if not settled:
            tr = sim.trace(final=False) if sim._chunks else sim.trace()
            raise NotSettledError(
                f"isovelocity at {velocity:g} L0/s: the force was not steady (estimated error "
                f"{last_errors[-1] if last_errors else math.inf:.3g} > steady_rtol = {steady_rtol:g}) "
                f"before the MTU ran out of length (L = {tr.length_L0[-1]:.4g} L0 after shortening "
                f"{1.0 - tr.length_L0[-1]:.4g} L0); use a looser steady_rtol or a slower velocity",
                tr,
            )
        error = last_errors[-1]
    settle = sim.time_s - start
    return {
        "velocity_L0_s": velocity,
        "hold_s": start,
        "settle_time_s": settle,
        "shortening_distance_L0": velocity * settle,
        "steady": bool(settled),
        "steady_error_estimate": float(error),
        "steady_force_mN_mm2": sim.force(),
    }


def isovelocity(
    params: HillParams,
    velocity_L0_s: float,
    *,
    duration_s: float | None = None,
    hold_s: float | None = None,
    plateau_fraction: float = DEFAULT_PLATEAU_FRACTION,
    steady_rtol: float = DEFAULT_STEADY_RTOL,
    dt_s: float = DEFAULT_DT_S,
    integrator: str = DEFAULT_INTEGRATOR,
    heat_model: HeatModel | None = None,
    meta: dict | None = None,
    progress: Callable[[float], None] | None = None,
) -> Trace:
    """Isometric until the force plateaus, then shortening at a constant velocity (Barclay 1993).

    Args:
        velocity_L0_s: shortening velocity, L0/s (>= 0).
        duration_s: how long to shorten, s; None shortens until the force is steady (see the
            module docstring) and raises :class:`NotSettledError` if the length runs out first.
        hold_s: isometric hold before shortening, s; None holds until the force reaches
            ``plateau_fraction`` × P0.

    The Trace's ``meta`` records ``hold_s``, ``settle_time_s``, ``shortening_distance_L0``,
    ``steady``, ``steady_error_estimate`` and ``steady_force_mN_mm2``. ``progress(t)`` is called
    with the simulated time, s, every few steps.
    """
    velocity = _check_velocity(params, velocity_L0_s)
    _check_rtol(steady_rtol)
    if duration_s is not None:
        _check_shortening(params, velocity, _positive_finite("duration_s", duration_s, "s"))
    sim = Simulation(
        params, dt_s=dt_s, integrator=integrator, heat_model=heat_model,
        meta={"protocol": "isovelocity", **(meta or {})},
    )
    sim.progress = progress
    _hold(sim, hold_s, plateau_fraction)
    info = _shorten(sim, velocity, duration_s, steady_rtol)
    return sim.trace(**info)


def isotonic(
    params: HillParams,
    load_mN_mm2: float,
    *,
    gravity_L0_s2: float = 981.0,
    steady_rtol: float = ISOTONIC_STEADY_RTOL,
    dt_s: float = DEFAULT_DT_S,
    integrator: str = DEFAULT_INTEGRATOR,
    heat_model: HeatModel | None = None,
    meta: dict | None = None,
) -> Trace:
    """Hill's afterloaded experiment: a mass hangs on the MTU and is lifted once the force reaches it.

    The mass (load / gravity) rests on a support, the MTU held at L0, until the isometric force
    reaches the load; then it is released, and MuJoCo's dynamics alone set the shortening
    velocity, which settles where the force equals the load (detected as in the module
    docstring, on the velocity). The Trace's ``meta`` holds ``load_mN_mm2``, ``release_s``,
    ``steady_velocity_L0_s``, ``steady`` and ``steady_error_estimate``.
    """
    load = _positive_finite("load_mN_mm2", load_mN_mm2, "mN/mm²")
    if load >= params.P0_mN_mm2:
        raise ProtocolError(f"load_mN_mm2 = {load:g} mN/mm²: the muscle can lift only loads below P0 = "
                            f"{params.P0_mN_mm2:g} mN/mm²")
    _check_rtol(steady_rtol)
    g = _positive_finite("gravity_L0_s2", gravity_L0_s2, "L0/s²")
    sim = Simulation(params, dt_s=dt_s, integrator=integrator, heat_model=heat_model, load_mass=load / g,
                     gravity_L0_s2=g, meta={"protocol": "isotonic", **(meta or {})})
    if not sim.run(Isometric(), MAX_ISOMETRIC_S, until_force_mN_mm2=load):
        raise SimulationError(f"the isometric force never reached the load {load:g} mN/mm²", sim.trace())
    release = sim.time_s
    sim.data.qvel[:] = 0.0
    window = max(10, int(round(STEADY_WINDOW_S / sim.dt_s)))
    errors: list[float] = []

    def steady(velocity: np.ndarray) -> bool:
        errors.append(_steady_error(velocity, window))
        return len(errors) >= 2 and errors[-1] <= steady_rtol and errors[-2] <= 10 * steady_rtol

    try:
        settled = sim.run_free(MAX_ISOMETRIC_S, until=steady, check_every_steps=window)
    except SimulationError as exc:
        raise NotSettledError(f"isotonic at {load:g} mN/mm²: the velocity was not steady before the run stopped: {exc}",
                              exc.trace) from None
    if not settled:
        raise NotSettledError(f"isotonic at {load:g} mN/mm²: the velocity was not steady within {MAX_ISOMETRIC_S:g} s",
                              sim.trace())
    trace = sim.trace()
    return sim.trace(load_mN_mm2=load, release_s=release, steady_velocity_L0_s=float(trace.velocity_L0_s[-2]),
                     steady=True, steady_error_estimate=float(errors[-1]))


def velocities_for_points(params: HillParams, points: int) -> np.ndarray:
    """``points`` velocities spread evenly over [0, 0.95 Vmax], L0/s."""
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise ProtocolError(f"points = {points!r}: must be an integer >= 2")
    return np.linspace(0.0, FV_MAX_FRACTION_OF_VMAX * params.Vmax_L0_s, points)


def force_velocity(
    params: HillParams,
    velocities_L0_s: Sequence[float],
    *,
    duration_s: float | None = None,
    hold_s: float | None = None,
    plateau_fraction: float = DEFAULT_PLATEAU_FRACTION,
    steady_rtol: float = DEFAULT_STEADY_RTOL,
    dt_s: float = DEFAULT_DT_S,
    integrator: str = DEFAULT_INTEGRATOR,
    heat_model: HeatModel | None = None,
    meta: dict | None = None,
    progress: Callable[[int, int, float], None] | None = None,
) -> ForceVelocityCurve:
    """Steady force of a constant-velocity clamp at each velocity (shortening until steady).

    ``duration_s`` (s) fixes how long each clamp shortens instead of shortening until steady.
    The isometric hold is simulated once; every velocity continues from a copy of the MjData at
    its end. ``progress(i, n, v)`` is called before each velocity.
    """
    velocities = [_check_velocity(params, v) for v in velocities_L0_s]
    _check_rtol(steady_rtol)
    if not velocities:
        raise ProtocolError("velocities_L0_s is empty: give at least one velocity")
    if duration_s is not None:
        _check_shortening(params, max(velocities), _positive_finite("duration_s", duration_s, "s"))
    base = Simulation(
        params, dt_s=dt_s, integrator=integrator, heat_model=heat_model,
        meta={"protocol": "isovelocity", **(meta or {})},
    )
    _hold(base, hold_s, plateau_fraction)
    traces, rows = [], []
    for i, v in enumerate(velocities):
        if progress is not None:
            progress(i, len(velocities), v)
        sim = base.fork()
        info = _shorten(sim, v, duration_s, steady_rtol)
        traces.append(sim.trace(**info))
        rows.append(info)
    col = lambda key: np.array([r[key] for r in rows], dtype=float)  # noqa: E731
    return ForceVelocityCurve(
        params=params,
        velocity_L0_s=np.array(velocities),
        force_mN_mm2=col("steady_force_mN_mm2"),
        settle_time_s=col("settle_time_s"),
        shortening_distance_L0=col("shortening_distance_L0"),
        steady_error_estimate=col("steady_error_estimate"),
        traces=tuple(traces),
        meta={"protocol": "force_velocity", "dt_s": dt_s, "integrator": integrator,
              "heat_model": base.heat_model.name, "steady_rtol": steady_rtol, "duration_s": duration_s,
              **(meta or {})},
    )
