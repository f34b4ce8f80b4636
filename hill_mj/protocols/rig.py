"""Experiments on the MTU rig: isometric tetanus, constant-velocity (isovelocity) clamp, isotonic lift, force–velocity.

Each protocol builds the rig of :mod:`hill_mj.models.mtu`, steps it in MuJoCo with the Hill
callback installed while a clamp holds the length, and returns what was sampled as a
:class:`~hill_mj.outputs.trace.Trace` (or a :class:`~hill_mj.outputs.trace.ForceVelocityCurve`).

Steady state is detected, not assumed, by one detector (:func:`remaining_error_bound`) for both
the isovelocity force and the isotonic velocity. Near its steady value x*, a quantity x of a
linear(ised) system decays like Re(C e^(-sigma + i omega) t) with a decay rate sigma >= the lower
bound the CE's own Hill law gives (isovelocity: sigma = alpha |dv_ce/dP| at the largest force
between P and its steady value, exact by the mean value theorem for the 1-D CE–SE loop;
isotonic: the real part of the slowest root of the mass–SE–CE loop linearised at the load, with
|dv_ce/dP| at the largest force of the last window). Then for any lag W,
|x(t) - x(t - W)| >= |x(t) - x*| (e^(sigma W) - 1), so the largest such change over the last
window (at least one period of the oscillation) divided by e^(sigma W) - 1 bounds what is left.
The run is steady when that bound, relative to the value, is below ``steady_rtol``. Both MuJoCo's
Euler and RK4 keep Hill's P(v) as their exact fixed point, so the steady force does not depend
on the time step.

A run has only the CE's length to settle in (0.7 L0 minus the SE's stretch, for the presets). If
the CE runs out first, the run is repeated from the end of the isometric hold (up to
:data:`MAX_ATTEMPTS` in all), started at the previous attempt's last value (isovelocity: a
one-step release that puts the SE force at it; isotonic: a one-step release to a force equal to
the load, the load let go already moving at it), so that only that value's error has to decay;
every attempt is judged by the same detector, on its own samples. A run that still cannot settle
raises :class:`NotSettledError` with the figures; a fixed ``duration_s`` returns a Trace whose
``meta["steady"]`` says whether it settled.

A run that goes wrong stops with :class:`SimulationError`, whose ``trace`` holds everything
sampled up to the last good step.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import math
import warnings
from typing import Callable, Sequence

import mujoco
import numpy as np

from hill_mj.engine import actuator
from hill_mj.physics.energetics import HeatModel
from hill_mj.defaults import (  # noqa: F401  (re-exported)
    DEFAULT_DT_S,
    DEFAULT_INTEGRATOR,
    DEFAULT_STEADY_RTOL,
    FV_MAX_FRACTION_OF_VMAX,
    MAX_ISOMETRIC_S,
)
from hill_mj.protocols.clamps import Clamp, ClampError, ConstantVelocity, Isometric, check_lengths
from hill_mj.engine.model import INTEGRATORS, muscle
from hill_mj.models import mtu
from hill_mj.physics.params import Activation, HillParams, as_params
from hill_mj.outputs.trace import ForceVelocityCurve, Trace

__all__ = [
    "Simulation",
    "SimulationError",
    "NotSettledError",
    "CELengthError",
    "ProtocolError",
    "isometric",
    "isovelocity",
    "isotonic",
    "force_velocity",
    "velocities_for_points",
    "remaining_error_bound",
    "check_steady_rtol",
    "fastest_time_constant_s",
    "takes_params",
    "DEFAULT_DT_S",
    "DEFAULT_INTEGRATOR",
    "DEFAULT_STEADY_RTOL",
    "ISOTONIC_STEADY_RTOL",
    "DEFAULT_PLATEAU_FRACTION",
    "FV_MAX_FRACTION_OF_VMAX",
]

#: Steady-state tolerance of the isotonic experiment, whose mass–spring transient decays far more
#: slowly (at alpha |dv_ce/dP| / 2 instead of alpha |dv_ce/dP|) while the load moves at v_ce(load):
#: its velocity is read once the bound on the remaining relative error is 1e-4.
ISOTONIC_STEADY_RTOL = 1e-4
#: The isometric hold before shortening ends when the force reaches this fraction of P0.
DEFAULT_PLATEAU_FRACTION = 0.99
#: Window over which force changes are compared for steady state, s (at least 10 steps).
STEADY_WINDOW_S = 0.02
#: Attempts at a steady state before giving up: the first from the isometric hold, each further one
#: from the end of the hold again, started at the previous attempt's last value (see the module docstring).
MAX_ATTEMPTS = 4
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
    """A run (isovelocity force, isotonic velocity) could not become steady within steady_rtol."""


class CELengthError(SimulationError):
    """The CE shortened by all of its length (or the MTU down to the SE slack length)."""


def _positive_finite(name: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < math.inf):
        raise ProtocolError(f"{name} = {value!r} {unit}: must be positive and finite")
    return float(value)


def takes_params(function: Callable) -> Callable:
    """Let ``function``'s first argument, ``params``, be a HillParams or a preset name ("edl")."""
    @functools.wraps(function)
    def wrapper(params, *args, **kwargs):
        return function(as_params(params, function.__name__), *args, **kwargs)

    return wrapper


def fastest_time_constant_s(p: HillParams) -> float:
    """Shortest time constant of the CE–SE loop, s: 1/(alpha |dv_ce/dP|) at P = 0."""
    return p.a_mN_mm2**2 / (p.alpha_mN_mm2_per_L0 * p.b_L0_s * (p.P0_mN_mm2 + p.a_mN_mm2))


class Simulation:
    """The MTU rig with one Hill muscle, stepped segment by segment under clamps, sampling every step.

    Args:
        params: the muscle (a HillParams, or a preset name such as ``"edl"``).
        dt_s: MuJoCo time step, s.
        integrator: one of ``euler``, ``rk4``, ``implicit``, ``implicitfast``.
        heat_model: a heat model of :mod:`hill_mj.physics.energetics` (default: Hill 1938).
        load_mass, gravity_L0_s2: turn the rig for the isotonic experiment (see
            :func:`hill_mj.models.mtu.spec`); clamps still hold the length while they run.
        activation: activation dynamics for the rig's muscle (with the lengthening branch, see
            :func:`hill_mj.models.mtu.spec`); its excitation is then given to :meth:`run`. None
            (the default): maximally active throughout.
        meta: labels copied into every Trace (e.g. ``fiber``, ``protocol``).
    """

    def __init__(
        self,
        params: HillParams | str,
        *,
        dt_s: float = DEFAULT_DT_S,
        integrator: str = DEFAULT_INTEGRATOR,
        heat_model: HeatModel | None = None,
        load_mass: float | None = None,
        gravity_L0_s2: float = 981.0,
        activation: Activation | None = None,
        meta: dict | None = None,
    ):
        params = as_params(params, "Simulation")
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
                                       load_mass=load_mass, gravity_L0_s2=gravity_L0_s2, activation=activation)
        self.data = mujoco.MjData(self.model)
        self.muscle = muscle(self.model, mtu.MUSCLE)
        self.heat_model = self.muscle.heat_model
        self.meta = {"dt_s": dt_s, "integrator": integrator, "heat_model": self.heat_model.name, **(meta or {})}
        self._chunks: list[tuple[np.ndarray, ...]] = []  # (time, L, CE shortening s, heat, v, A, u) per segment
        self._target_L0 = 1.0  # where the clamp has put the MTU at the current time
        self._max_deviation_L0 = 0.0
        self._dof = int(self.model.jnt_dofadr[self.model.joint(mtu.JOINT).id])
        self._qpos_adr = int(self.model.jnt_qposadr[self.model.joint(mtu.JOINT).id])
        # The clamp motor's armature, engaged while a clamp holds the length, so that the end cannot
        # move within a step also on the isotonic rig, whose own armature is 0 (the free lift).
        # MuJoCo keeps armature plus the constant body inertia in dof_M0 (what mj_crb starts from).
        dof = self._dof
        self._free_inertia = (float(self.model.dof_armature[dof]), float(self.model.dof_M0[dof]))
        extra = mtu.CLAMP_ARMATURE - self._free_inertia[0]
        self._clamp_inertia = (mtu.CLAMP_ARMATURE, self._free_inertia[1] + max(extra, 0.0))

    #: Called with the simulated time, s, every few steps (at the health checks) while a segment runs.
    progress: Callable[[float], None] | None = None

    def fork(self) -> "Simulation":
        """An independent copy that continues from the current state and record."""
        twin = copy.copy(self)
        twin.data = copy.copy(self.data)
        twin._chunks = list(self._chunks)
        twin.meta = dict(self.meta)
        return twin

    @contextlib.contextmanager
    def _clamp_motor(self):
        """The clamp motor's inertia on the slide for as long as a clamp holds the length."""
        m, dof = self.model, self._dof
        m.dof_armature[dof], m.dof_M0[dof] = self._clamp_inertia
        try:
            yield
        finally:
            m.dof_armature[dof], m.dof_M0[dof] = self._free_inertia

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
        excitation: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> bool:
        """Step for ``duration_s`` under ``clamp``, or until a stop condition holds.

        ``excitation(times)`` (a muscle with activation dynamics only) gives the excitation u in
        [0, 1] at each step's start; MuJoCo holds ctrl over the step. Without it the ctrl stays
        as it is (0 from reset).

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
        u = self._excitation(excitation, times[:-1])
        a_rec = np.empty(n)
        ctrl, j_act, k_act = memoryview(d.ctrl), self.muscle.activation_adr, self.muscle.actuator
        check = check_every_steps or max(10, int(round(STEADY_WINDOW_S / dt)))

        t_rec, s_rec, h_rec = np.empty(n), np.empty(n), np.empty(n)  # time, CE shortening, heat
        qpos, qvel, act = memoryview(d.qpos), memoryview(d.qvel), memoryview(d.act)
        j = m.jnt_qposadr[m.joint(mtu.JOINT).id]
        jv = m.jnt_dofadr[m.joint(mtu.JOINT).id]
        ce, heat = mu.ce_adr, mu.heat_adr
        alpha, l_ref = p.alpha_mN_mm2_per_L0, mu.length_ref_L0
        stopped, done, checked, max_dev, error = False, 0, 0, 0.0, None

        with actuator.installed(), self._clamp_motor():
            for i in range(n):
                qpos[j] = L[i]
                qvel[jv] = qvel_next[i]
                if excitation is not None:
                    ctrl[k_act] = u[i]
                t_rec[i], s_rec[i], h_rec[i] = d.time, act[ce], act[heat]
                a_rec[i] = act[j_act] if j_act >= 0 else 1.0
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
            good, message, kind = error
            self._chunks.append((t_rec[:good], L[:good], s_rec[:good], h_rec[:good], velocity[:good], a_rec[:good],
                                 u[:good]))
            raise kind(message, self.trace(final=False))
        self._chunks.append((t_rec[:done], L[:done], s_rec[:done], h_rec[:done], velocity[:done], a_rec[:done],
                             u[:done]))
        self._target_L0 = float(L[done])
        self._max_deviation_L0 = max(self._max_deviation_L0, max_dev)
        return stopped

    def run_free(
        self,
        duration_s: float,
        *,
        until: Callable[[np.ndarray, np.ndarray], bool] | None = None,
        check_every_steps: int | None = None,
        history_steps: int | None = None,
    ) -> bool:
        """Step for ``duration_s`` with no clamp: the MTU's end moves as MuJoCo's dynamics say.

        ``until(velocity, force)`` is asked every ``check_every_steps`` steps with the shortening
        velocities (L0/s) and forces (mN/mm²) of the last ``history_steps`` (default
        ``2 * check_every_steps + 1``) samples of this segment.
        Returns True if it stopped the segment. The CE running out of length stops the run with a
        :class:`CELengthError`, a non-finite state with a :class:`SimulationError`.
        """
        m, d, mu, p = self.model, self.data, self.muscle, self.params
        dt = self.dt_s
        n = int(round(_positive_finite("duration_s", duration_s, "s") / dt))
        check = check_every_steps or max(10, int(round(STEADY_WINDOW_S / dt)))
        history = history_steps or 2 * check + 1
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
                                           f"down to the SE slack length Lse0 = {p.Lse0_L0:g} L0"), CELengthError
                    if error is not None:
                        break
                    recent = slice(max(0, done - history), done)
                    if until is not None and until(v_rec[recent], self._forces(L_rec[recent], s_rec[recent])):
                        stopped = True
                        break
        good = error[0] if error is not None else done
        A, u = self._activation_now(), float(d.ctrl[mu.actuator])
        self._chunks.append((t_rec[:good], L_rec[:good], s_rec[:good], h_rec[:good], v_rec[:good], np.full(good, A),
                             np.full(good, u)))
        if error is not None:
            raise error[2](error[1], self.trace(final=False))
        self._target_L0 = float(qpos[j])
        return stopped

    def _forces(self, L: np.ndarray, s: np.ndarray) -> np.ndarray:
        """SE force at MTU lengths L and CE shortenings s, mN/mm²."""
        return np.maximum(self.params.alpha_mN_mm2_per_L0 * (L - self.muscle.length_ref_L0 + s), 0.0)

    def _health(self, t, L, s, h, times, start: int, stop: int) -> tuple[int, str, type] | None:
        """(index of the first bad sample, why, error class) if samples ``start:stop`` show the run went wrong."""
        p, mu = self.params, self.muscle
        new = slice(start, stop)
        bad = ~(np.isfinite(s[new]) & np.isfinite(h[new]))
        if np.any(bad):
            i = start + int(np.argmax(bad))
            return i, f"simulation diverged at t = {t[i]:.6g} s (step {i}): the muscle state is not finite", SimulationError
        slip = np.abs(t[new] - times[new]) > 0.5 * self.dt_s
        if np.any(slip):  # MuJoCo resets the data (and its clock) when accelerations blow up
            i = start + int(np.argmax(slip))
            return i, f"simulation diverged at t = {times[i]:.6g} s (step {i}): MuJoCo reset the data", SimulationError
        lce = mu.ce_length_ref_L0 - s[new]
        gone = lce <= 0
        if np.any(gone):
            i = start + int(np.argmax(gone))
            return i, (
                f"the CE ran out of length at t = {t[i]:.6g} s (step {i}): its length reached {lce[i - start]:.4g} L0 "
                f"(from {mu.ce_length_ref_L0:.4g} L0 at rest) with the MTU shortened to L = {L[i]:.4g} L0"
            ), CELengthError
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
                ), SimulationError
        return None

    def trace(self, *, final: bool = True, ce_velocities: bool = True, **meta) -> Trace:
        """Everything sampled so far, plus (if ``final``) the current state, as a Trace.

        With activation dynamics the CE velocity of every sample is evaluated by the callback
        (one mj_forward per sample); ``ce_velocities=False`` skips that, for a look at the run so
        far: the Trace's ``ce_velocity_L0_s`` is then NaN."""
        t, L, s, h, v, A, u = (np.concatenate([c[k] for c in self._chunks]) if self._chunks else np.empty(0)
                               for k in range(7))
        if final:
            d, mu = self.data, self.muscle
            t = np.append(t, d.time)
            L = np.append(L, self._target_L0)
            s = np.append(s, d.act[mu.ce_adr])
            h = np.append(h, d.act[mu.heat_adr])
            v = np.append(v, v[-1] if len(v) else 0.0)
            A = np.append(A, self._activation_now())
            u = np.append(u, u[-1] if len(u) else float(d.ctrl[mu.actuator]))
        activated = self.muscle.activation is not None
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
            activation=A if activated else None,
            excitation=u if activated else None,
            ce_velocity_samples=(self._ce_velocities(L, v, s, h, A, u) if ce_velocities else np.full(len(L), np.nan))
            if activated else None,
        )

    def _activation_now(self) -> float:
        mu = self.muscle
        return float(self.data.act[mu.activation_adr]) if mu.activation_adr >= 0 else 1.0

    def _excitation(self, excitation: Callable[[np.ndarray], np.ndarray] | None, times: np.ndarray) -> np.ndarray:
        """The excitation at each step start, checked; the current ctrl where none is given."""
        if excitation is None:
            return np.full(len(times), float(self.data.ctrl[self.muscle.actuator]))
        if self.muscle.activation is None:
            raise ProtocolError("an excitation was given, but the rig's muscle has no activation dynamics (it is "
                                "maximally active throughout): create the Simulation with activation=...")
        u = np.asarray(excitation(times), dtype=float)
        if u.shape != times.shape or not np.all((u >= 0.0) & (u <= 1.0)):
            raise ProtocolError(f"the excitation must give one value in [0, 1] per time (shape {times.shape}), got "
                                f"shape {u.shape}" + (f", values {u.min():g} to {u.max():g}" if u.size else ""))
        return u

    def _ce_velocities(self, L, v, s, h, A, u) -> np.ndarray:
        """CE shortening velocity at each sample as the callback computes it (activation, lengthening branch), L0/s."""
        m, mu = self.model, self.muscle
        d = mujoco.MjData(m)
        j = m.jnt_qposadr[m.joint(mtu.JOINT).id]
        jv = m.jnt_dofadr[m.joint(mtu.JOINT).id]
        out = np.empty(len(L))
        with actuator.installed():
            for i in range(len(L)):
                d.qpos[j], d.qvel[jv] = L[i], -v[i]
                d.act[mu.ce_adr], d.act[mu.heat_adr], d.act[mu.activation_adr] = s[i], h[i], A[i]
                d.ctrl[mu.actuator] = u[i]
                mujoco.mj_forward(m, d)
                out[i] = d.act_dot[mu.ce_adr]
        return out


# --- protocols -------------------------------------------------------------------------------


@takes_params
def isometric(
    params: HillParams | str,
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


def check_steady_rtol(steady_rtol: object) -> float:
    """``steady_rtol`` as a float, or a ProtocolError if it is not a number in (0, 1)."""
    if isinstance(steady_rtol, bool) or not isinstance(steady_rtol, (int, float)) or not 0 < steady_rtol < 1:
        raise ProtocolError(f"steady_rtol = {steady_rtol!r}: must be a number in (0, 1), the bound on the remaining "
                            f"relative error at which a run counts as steady (e.g. {DEFAULT_STEADY_RTOL:g})")
    return float(steady_rtol)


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


def _window_steps(dt_s: float) -> int:
    """Steps per steady-state window: STEADY_WINDOW_S, and at least 10."""
    return max(10, int(round(STEADY_WINDOW_S / dt_s)))


def remaining_error_bound(values: np.ndarray, *, lag_steps: int, span_steps: int, growth: float) -> float:
    """Bound on |x_last - x_steady| from the changes of x over the last ``span_steps`` samples.

    For x(t) - x* = Re(C e^((-sigma + i omega) t)) (one real or one oscillating mode, decay rate
    at least sigma), |x(t) - x(t - W)| >= |C| e^(-sigma t) (e^(sigma W) - 1) at the peaks of the
    oscillation, which any window of one period contains (every sample, for a real mode). So
    max |x_i - x_(i - lag)| over the window divided by ``growth`` = e^(sigma W) - 1 (W the lag)
    bounds the remaining |x - x*|. Returns inf if there are fewer than lag + span samples.
    """
    x = np.asarray(values, dtype=float)
    if lag_steps < 1 or span_steps < 1 or len(x) < lag_steps + span_steps or not growth > 0:
        return math.inf
    change = np.abs(x[-span_steps:] - x[-span_steps - lag_steps:len(x) - lag_steps])
    return float(np.max(change)) / growth


def _growth(exponent: float) -> float:
    """e^exponent - 1, capped where it would overflow (the bound is then 0 to round-off anyway)."""
    return math.expm1(min(exponent, 700.0))


def _relative(bound: float, value: float) -> float:
    """A bound on |x - x*| / |x*| from a bound on |x - x*| at a sample x."""
    if bound == 0.0:
        return 0.0
    return bound / (abs(value) - bound) if abs(value) > bound else math.inf


def _isovelocity_growth(sim: Simulation, force: np.ndarray, lag: int) -> float:
    """e^(sigma W) - 1 over ``lag`` steps for the CE–SE loop of a constant-velocity clamp.

    dP/dt = alpha (v_ce(P) - v) has its rate alpha |dv_ce/dP| = alpha b (P0 + a) / (a + P)^2 falling
    with P, so between P and the steady force it is at least its value at the larger of the two:
    the current force when the force falls, P0 (>= every steady force) when it rises. A step of
    the integrator multiplies the error by its stability function R(-x), x = sigma dt (RK4:
    1 - x + x²/2 - x³/6 + x⁴/24, a little above e^-x; Euler, which also integrates act under
    implicit and implicitfast: 1 - x); the weaker of |R(-x)| and e^-x is used, and no bound (0)
    if a step would not contract at all.
    """
    p = sim.params
    rising = force[-1] > force[-1 - lag]
    top = p.P0_mN_mm2 if rising else max(float(force[-1]), 0.0)
    rate = p.alpha_mN_mm2_per_L0 * p.b_L0_s * (p.P0_mN_mm2 + p.a_mN_mm2) / (p.a_mN_mm2 + top) ** 2
    x = rate * sim.dt_s
    if sim.integrator == "rk4":
        stability = 1.0 - x + x * x / 2.0 - x**3 / 6.0 + x**4 / 24.0
    else:
        stability = 1.0 - x
    per_step = max(abs(stability), math.exp(-x))
    return _growth(-lag * math.log(per_step)) if per_step < 1.0 else 0.0


def _force_error(sim: Simulation, force: np.ndarray, lag: int) -> float:
    """Bound on the relative distance of the last force from its steady value (inf if unknown)."""
    if len(force) < lag + 1:
        return math.inf
    bound = remaining_error_bound(force, lag_steps=lag, span_steps=1, growth=_isovelocity_growth(sim, force, lag))
    return _relative(bound, float(force[-1]))


def _settle(sim: Simulation, velocity: float, length_L0: float, steady_rtol: float
            ) -> tuple[bool, list[float], str, bool]:
    """Shorten at ``velocity`` from ``length_L0`` until the force is steady or the CE runs out of length.

    Returns (steady, the bound at each check, why it stopped unsteady, whether the length ran out).
    """
    p = sim.params
    window = _window_steps(sim.dt_s)
    errors: list[float] = []

    def steady(force: np.ndarray) -> bool:
        errors.append(_force_error(sim, force, window))
        return errors[-1] <= steady_rtol

    clamp = ConstantVelocity(velocity, start_s=sim.time_s, length_L0=length_L0)
    ce_start = float(sim.trace().ce_length_L0[-1])
    # As long as the length allows: stop one step before L would reach Lse0.
    budget = MAX_ISOMETRIC_S if velocity == 0 else (length_L0 - p.Lse0_L0) / velocity - sim.dt_s
    try:
        settled = sim.run(clamp, max(budget, sim.dt_s), until=steady, check_every_steps=window)
    except CELengthError as exc:
        tr = exc.trace
        return False, errors, (f"the CE ran out of length: it shortened from {ce_start:.4g} L0 to "
                               f"{tr.ce_length_L0[-1]:.3g} L0 by t = {tr.time_s[-1]:.4g} s, the MTU from "
                               f"{length_L0:.4g} to {tr.length_L0[-1]:.4g} L0"), True
    if settled:
        return True, errors, "", False
    if velocity == 0:
        return False, errors, f"the isometric force was still changing after {MAX_ISOMETRIC_S:g} s", False
    return False, errors, (f"the MTU shortened from {length_L0:.4g} to {sim._target_L0:.4g} L0, one step from the SE "
                           f"slack length Lse0 = {p.Lse0_L0:g} L0, with the CE at {sim.trace().ce_length_L0[-1]:.3g} L0"), True


def _release_to(base: Simulation, velocity: float, force_mN_mm2: float) -> tuple[Simulation, float]:
    """A copy of ``base`` released in one step so that its SE force is ``force_mN_mm2``; (copy, release, L0).

    The release shortens the MTU by (P_now - P_target)/alpha plus what the CE takes up during the
    step; that is found by Newton's method on trial steps, on the SE's stretch force (not clamped at
    zero, so that a trial that overshoots to a slack SE still says by how much): its slope in the
    release is -alpha exactly under Euler, nearly so under RK4.
    """
    p, dt, start = base.params, base.dt_s, base.time_s
    alpha, tolerance = p.alpha_mN_mm2_per_L0, 1e-13 * p.P0_mN_mm2

    def stretch_force(sim: Simulation) -> float:
        return alpha * (sim._target_L0 - sim.muscle.length_ref_L0 + float(sim.data.act[sim.muscle.ce_adr]))

    step = max((base.force() - force_mN_mm2) / alpha, 0.0)
    for _ in range(8):
        trial = base.fork()
        trial.run(ConstantVelocity(step / dt, start_s=start), dt)
        miss = stretch_force(trial) - force_mN_mm2
        step += miss / alpha
        if abs(miss) <= tolerance:
            break
    released = base.fork()
    released.run(ConstantVelocity(step / dt, start_s=start), dt)
    return released, step


def _shorten(
    sim: Simulation,
    velocity: float,
    duration_s: float | None,
    steady_rtol: float,
) -> tuple[Simulation, dict]:
    """Constant-velocity phase from the current state; returns the simulation that ran it and the Trace's meta."""
    p = sim.params
    start = sim.time_s
    window = _window_steps(sim.dt_s)
    release = 0.0
    attempts = 1
    if duration_s is not None:
        sim.run(ConstantVelocity(velocity, start_s=start), _positive_finite("duration_s", duration_s, "s"))
        n = int(round(duration_s / sim.dt_s))
        force = sim.trace().force_mN_mm2[-(n + 1):]
        error = _force_error(sim, force, min(window, n))
        settled = error <= steady_rtol
    else:
        base = sim.fork()
        settled, errors, why, ran_out = _settle(sim, velocity, 1.0, steady_rtol)
        first, first_why = (errors[-1] if errors else math.inf), why
        while not settled and ran_out and velocity > 0 and attempts < MAX_ATTEMPTS:
            # Again from the end of the hold, released in one step to the last attempt's final force.
            estimate = float(sim.trace(final=False).force_mN_mm2[-1])
            sim, release = _release_to(base, velocity, estimate)
            attempts += 1
            settled, errors, why, ran_out = _settle(sim, velocity, 1.0 - release, steady_rtol)
        if not settled:
            tr = sim.trace(final=False)
            second = (f"; attempt {attempts}, released in one step by {release:.4g} L0 to the previous one's last "
                      f"force ({estimate:.6g} mN/mm²), stopped because {why}, with the bound at "
                      f"{errors[-1] if errors else math.inf:.3g}" if attempts > 1 else "")
            raise NotSettledError(
                f"isovelocity at {velocity:g} L0/s: the force was not steady within steady_rtol = {steady_rtol:g} "
                f"(bound on the remaining relative force error) when the run had to stop: {first_why}, with the "
                f"bound at {first:.3g}{second}. Use a looser steady_rtol (hill-mj: --steady-rtol), a slower "
                f"velocity, or a stiffer SE (a larger alpha: the force settles at a rate proportional to alpha); "
                f"a fixed duration_s (hill-mj isovelocity and force-velocity: --duration) returns the force "
                f"marked as not steady",
                tr,
            )
        error = errors[-1]
    settle = sim.time_s - start
    return sim, {
        "velocity_L0_s": velocity,
        "hold_s": start,
        "settle_time_s": settle,
        "shortening_distance_L0": velocity * settle + release if attempts == 1 else 1.0 - sim._target_L0,
        "release_L0": release,
        "attempts": attempts,
        "velocity_phase_start_s": start if attempts == 1 else start + sim.dt_s,
        "steady": bool(settled),
        "steady_rtol": steady_rtol,
        "steady_error_estimate": float(error),
        "steady_force_mN_mm2": sim.force(),
    }


@takes_params
def isovelocity(
    params: HillParams | str,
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
            module docstring: a second attempt from the first's estimate if the CE runs out of
            length first) and raises :class:`NotSettledError` if it cannot settle.
        steady_rtol: bound on the remaining relative force error at which the force is steady.
        hold_s: isometric hold before shortening, s; None holds until the force reaches
            ``plateau_fraction`` × P0.

    The Trace's ``meta`` records ``hold_s``, ``settle_time_s``, ``shortening_distance_L0``,
    ``release_L0`` (the one-step release of a second attempt, else 0), ``attempts``,
    ``velocity_phase_start_s`` (when shortening at ``velocity_L0_s`` began), ``steady``,
    ``steady_rtol``, ``steady_error_estimate`` (the bound on the remaining relative error) and
    ``steady_force_mN_mm2``. ``progress(t)`` is called with the simulated time, s, every few
    steps.
    """
    velocity = _check_velocity(params, velocity_L0_s)
    steady_rtol = check_steady_rtol(steady_rtol)
    if duration_s is not None:
        _check_shortening(params, velocity, _positive_finite("duration_s", duration_s, "s"))
    sim = Simulation(
        params, dt_s=dt_s, integrator=integrator, heat_model=heat_model,
        meta={"protocol": "isovelocity", **(meta or {})},
    )
    sim.progress = progress
    _hold(sim, hold_s, plateau_fraction)
    sim, info = _shorten(sim, velocity, duration_s, steady_rtol)
    return sim.trace(**info)


def _isotonic_mode(params: HillParams, mass: float, force: float) -> tuple[float, float]:
    """(decay rate sigma in 1/s, angular frequency omega in rad/s) of the lifted load's transient.

    Linearised at the steady state (force = load, shortening at v_ce(load)), p = P - load and
    w = u - v_ce(load) follow dp/dt = -alpha c p - alpha w, m dw/dt = p, with c = |dv_ce/dP|:
    s² + alpha c s + alpha/m = 0, with c = b (P0 + a)/(a + P)² taken at ``force``. sigma rises
    with c while the loop is underdamped (alpha c / 2) and falls with it once overdamped (the slow
    root), so over a range of forces its smallest value is at one end of the range.
    """
    p = params
    c = p.b_L0_s * (p.P0_mN_mm2 + p.a_mN_mm2) / (p.a_mN_mm2 + max(force, 0.0)) ** 2
    damping, stiffness = p.alpha_mN_mm2_per_L0 * c, p.alpha_mN_mm2_per_L0 / mass
    disc = damping * damping - 4.0 * stiffness
    if disc < 0:
        return damping / 2.0, math.sqrt(-disc) / 2.0
    return (damping - math.sqrt(disc)) / 2.0, 0.0


def _lift(sim: Simulation, load: float, mass: float, start_velocity: float, steady_rtol: float
          ) -> tuple[bool, list[float], str, bool]:
    """Release the load moving at ``start_velocity`` (L0/s, shortening) and run until its velocity is steady.

    Returns (steady, the bound at each check, why it stopped unsteady, whether the CE ran out of length).
    """
    p = sim.params
    window = _window_steps(sim.dt_s)
    # A window holds at least one period of the oscillation (1.25 periods of the linearised one).
    _, omega = _isotonic_mode(p, mass, load)
    span = window if omega == 0 else max(window, int(math.ceil(1.25 * 2.0 * math.pi / omega / sim.dt_s)))
    errors: list[float] = []

    def steady(velocity: np.ndarray, force: np.ndarray) -> bool:
        # Changes over a lag of one span (shorter while the run is younger than two spans, down to a
        # step: the bound holds for any lag, it is only tightest at a whole period).
        lag = min(span, len(velocity) - span)
        if lag < 1:
            errors.append(math.inf)
            return False
        # The smallest decay rate over the forces of the window (the transient is nonlinear).
        recent = force[-(span + lag):]
        sigma = min(_isotonic_mode(p, mass, float(np.max(recent)))[0], _isotonic_mode(p, mass, float(np.min(recent)))[0])
        bound = remaining_error_bound(velocity, lag_steps=lag, span_steps=span, growth=_growth(sigma * lag * sim.dt_s))
        errors.append(_relative(bound, float(velocity[-1])))
        return errors[-1] <= steady_rtol

    sim.data.qpos[sim._qpos_adr] = sim._target_L0  # where the clamp held it (it moved < 1e-13 L0)
    sim.data.qvel[sim._dof] = -start_velocity  # the slide's qvel is lengthening
    try:
        settled = sim.run_free(MAX_ISOMETRIC_S, until=steady, check_every_steps=window, history_steps=2 * span + 1)
    except CELengthError as exc:
        return False, errors, str(exc), True
    return settled, errors, "" if settled else f"the velocity was still changing after {MAX_ISOMETRIC_S:g} s", False


@takes_params
def isotonic(
    params: HillParams | str,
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

    The mass (load / gravity) rests on a support, the MTU held at L0 by the clamp motor (the hold
    is isometric: the end does not move), until the isometric force reaches the load; on that
    step it is released, and MuJoCo's dynamics alone set the shortening velocity, which settles
    where the force equals the load (detected as in the module docstring, on the velocity; if the
    CE runs out of length first, the load is released again from the end of the hold by a one-step
    quick release to a force equal to the load, already moving at the previous attempt's last
    velocity, up to MAX_ATTEMPTS in all). The Trace's ``meta`` holds ``load_mN_mm2``, ``release_s`` (end of the hold),
    ``release_velocity_L0_s`` and ``release_L0`` (0 on the first attempt), ``attempts``,
    ``steady_velocity_L0_s``, ``steady``, ``steady_rtol`` and ``steady_error_estimate`` (bound on
    the remaining relative error).
    """
    load = _positive_finite("load_mN_mm2", load_mN_mm2, "mN/mm²")
    if load >= params.P0_mN_mm2:
        raise ProtocolError(f"load_mN_mm2 = {load:g} mN/mm²: the muscle can lift only loads below P0 = "
                            f"{params.P0_mN_mm2:g} mN/mm²")
    steady_rtol = check_steady_rtol(steady_rtol)
    g = _positive_finite("gravity_L0_s2", gravity_L0_s2, "L0/s²")
    mass = load / g
    sim = Simulation(params, dt_s=dt_s, integrator=integrator, heat_model=heat_model, load_mass=mass,
                     gravity_L0_s2=g, meta={"protocol": "isotonic", **(meta or {})})
    if not sim.run(Isometric(), MAX_ISOMETRIC_S, until_force_mN_mm2=load):
        raise SimulationError(f"the isometric force never reached the load {load:g} mN/mm²", sim.trace())
    release = sim.time_s
    base = sim.fork()
    start_velocity, attempts, release_step = 0.0, 1, 0.0
    settled, errors, why, ran_out = _lift(sim, load, mass, start_velocity, steady_rtol)
    first, first_why = (errors[-1] if errors else math.inf), why
    while not settled and ran_out and attempts < MAX_ATTEMPTS:
        # From the end of the hold: one clamped step that brings the force down to the load (the hold
        # ends up to one step's rise above it), then the load let go at the last attempt's final velocity.
        start_velocity = float(sim.trace(final=False).velocity_L0_s[-1])
        sim, release_step = _release_to(base, start_velocity, load)
        attempts += 1
        settled, errors, why, ran_out = _lift(sim, load, mass, start_velocity, steady_rtol)
    if not settled:
        second = (f"; attempt {attempts}, released by {release_step:.3g} L0 in one step to a force equal to the load "
                  f"and let go moving at the previous one's last velocity ({start_velocity:.6g} L0/s), stopped because "
                  f"{why}, with the bound at {errors[-1] if errors else math.inf:.3g}" if attempts > 1 else "")
        raise NotSettledError(
            f"isotonic at {load:g} mN/mm²: the velocity was not steady within steady_rtol = {steady_rtol:g} (bound "
            f"on the remaining relative velocity error) when the run had to stop: {first_why}, with the bound at "
            f"{first:.3g}{second}. Use a looser steady_rtol, a heavier load (it rises more slowly), or a stiffer "
            f"SE (a larger alpha)",
            sim.trace(final=False),
        )
    trace = sim.trace()
    return sim.trace(load_mN_mm2=load, release_s=release, release_velocity_L0_s=start_velocity,
                     release_L0=release_step, attempts=attempts,
                     steady_velocity_L0_s=float(trace.velocity_L0_s[-2]), steady=True, steady_rtol=steady_rtol,
                     steady_error_estimate=float(errors[-1]))


@takes_params
def velocities_for_points(params: HillParams | str, points: int) -> np.ndarray:
    """``points`` velocities spread evenly over [0, 0.95 Vmax], L0/s."""
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise ProtocolError(f"points = {points!r}: must be an integer >= 2")
    return np.linspace(0.0, FV_MAX_FRACTION_OF_VMAX * params.Vmax_L0_s, points)


@takes_params
def force_velocity(
    params: HillParams | str,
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
    steady_rtol = check_steady_rtol(steady_rtol)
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
        sim, info = _shorten(base.fork(), v, duration_s, steady_rtol)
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
        steady=np.array([r["steady"] for r in rows], dtype=bool),
        traces=tuple(traces),
        meta={"protocol": "force_velocity", "dt_s": dt_s, "integrator": integrator,
              "heat_model": base.heat_model.name, "steady_rtol": steady_rtol, "duration_s": duration_s,
              **(meta or {})},
    )
