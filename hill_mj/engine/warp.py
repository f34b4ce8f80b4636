"""The Hill update on MuJoCo Warp: one Warp kernel serving every Hill muscle of every world.

The third engine of the same update (after the Python reference :mod:`hill_mj.engine.actuator` and the C
kernel ``hill_mj/engine/_kernel.c``): it reads the same parameter slots (the layout in :mod:`hill_mj.engine.model`'s
docstring) and repeats the C kernel's arithmetic, in MuJoCo Warp's float32. Its ``act_dyn`` callback
(MuJoCo Warp's ``Model.callback.act_dyn``) launches one kernel over (world, Hill muscle) that writes

    act_dot = [dA/dt,] dH/dt, ds/dt     as the CPU engines do (explicit or backward Euler, per actearly)
    actuator_force = gain (s or s + dt ds/dt) + bias, within forcerange   (see below)

Install it with :func:`install` on a ``mujoco_warp`` model, or put a compiled hill_mj model on the
device with its Hill state in one call with :func:`put`; read each world's muscles with
:func:`forces_N`, :func:`activations`, :func:`ce_lengths_m`, :func:`heat_J`.

Two things MuJoCo Warp (checked: 4.0.0 and 4.1.0) does differently from MuJoCo, and what is done here:

1. It never integrates the activations of a user-dyntype actuator: its ``next_act`` returns them
   unchanged, so a Hill muscle would stay at rest with no force. :func:`install` relabels the Hill
   actuators' dyntype as ``integrator`` on the device copy only (their act_dot still comes from this
   kernel; integrator's update act + dt act_dot is MuJoCo's for dyntype user), for the versions listed
   in :data:`USER_DYNTYPE_NOT_INTEGRATED` (README: "Thousands of worlds").
2. It calls ``act_dyn`` after its actuator-force kernel, where MuJoCo calls it before, so an actearly
   actuator's force is computed before its act_dot is known. The kernel therefore writes every Hill
   muscle's force itself, as MuJoCo computes it (fixed gain, affine bias, forcerange).

A model-level plugin instance (hill_mj's marker, :mod:`hill_mj.engine.plugin`) also makes ``put_model`` fail
(it keeps only geom plugins but sizes their arrays by ``nplugin``); :func:`put_model` works around it.

Float32: MuJoCo Warp's state is float32, so this kernel is too. The C kernel's stopping tolerances in
L0 (X_TOL_L0 = 1e-11) lie below float32's resolution of a CE shortening; the iterations here stop
where the change is within :data:`ULPS` float32 steps of the iterate instead (or after the same
maximal number of evaluations), which changes the result by less than float32 can represent.
"""

from __future__ import annotations

import dataclasses
import re
import weakref
from typing import Callable, Sequence

import math

import mujoco
import numpy as np

try:
    import mujoco_warp as mjw
    import warp as wp
    from mujoco_warp._src import io as _mjw_io
except ImportError as exc:  # pragma: no cover - the optional extra
    raise ImportError(
        f"hill_mj.engine.warp needs MuJoCo Warp and Warp ({exc}); install them with: pip install 'hill_mj[warp]'"
    ) from exc

from hill_mj.engine import actuator as _reference
from hill_mj.physics.curves import (DEGROOTE_ACTIVE_FL, DEGROOTE_C1, DEGROOTE_C2, DEGROOTE_C3, DEGROOTE_D1, DEGROOTE_D2, DEGROOTE_D3, DEGROOTE_D4, DEGROOTE_KPE,
                            DEGROOTE_MIN_FIBER_LENGTH, DEGROOTE_NEWTON_STEPS, DEGROOTE_W_MAX, MUJOCO_FIBER_DAMPING,
                            THELEN_SPEED_LIMIT)
from hill_mj.physics.pennation import PENNATION_COT_MAX
from hill_mj.physics import bezier as _bezier
from hill_mj.physics.curves import (MILLARD_FL_MAX_ACTIVE, MILLARD_FL_MIN_ACTIVE, MILLARD_FL_SHALLOW_SLOPE, MILLARD_FP_LOW_STIFFNESS,
                            MILLARD_FP_STRAIN_AT_ZERO, MILLARD_FT_STIFFNESS_STRAIN, MILLARD_FT_TOE_FORCE, MILLARD_FV_ISO,
                            MILLARD_FV_NEAR_C, MILLARD_FV_NEAR_E)
from hill_mj.physics.energetics import BHARGAVA_CONSTANTS_W_KG, BHARGAVA_OPTIONS, UMBERGER_OPTIONS
from hill_mj.engine.model import (
    ACTIVATION_EXACT,
    ACTIVATION_EXCITATION,
    FAMILY_DEGROOTE,
    FAMILY_MILLARD,
    FAMILY_THELEN,
    FAMILY_MUJOCO,
    HEAT_BHARGAVA,
    HEAT_LINEAR,
    HEAT_VELOCITY_DEPENDENT,
    ModelError,
    muscles,
)

__all__ = ["put", "put_model", "install", "uninstall", "hill_actuators", "forces_N", "activations",
           "ce_lengths_m", "ce_lengths_L0", "heat_J", "set_muscle_parameters", "USER_DYNTYPE_NOT_INTEGRATED",
           "user_dyntype_integrated", "WarpModelError", "ULPS"]


class WarpModelError(ModelError):
    """A model cannot be put on MuJoCo Warp with hill_mj's update as asked."""


#: MuJoCo Warp versions measured to leave a user-dyntype actuator's act unchanged (see the module
#: docstring); the Hill actuators are relabelled on their device copy for these (and any older).
USER_DYNTYPE_NOT_INTEGRATED = ("4.0.0", "4.1.0")
#: Iterations stop when the iterate moves by at most this many float32 steps of itself.
ULPS = 4.0
_EPS32 = float(np.finfo(np.float32).eps)

# The C kernel's constants (hill_mj/engine/_kernel.c), from the Python reference that defines them.
_SECANT_TRUST = _reference.SECANT_TRUST
_FROZEN_FORCE_TOL = _reference.FROZEN_FORCE_TOL
_SECANT_TRUST_L0 = _reference.SECANT_TRUST_L0
_SECANT_STEPS = _reference.SECANT_STEPS
_X_TOL = _reference.X_TOL_L0
_MAX_ITERATIONS = _reference.MAX_ITERATIONS
_MIN_TAU = 1e-15  # mjMINVAL, as in MuJoCo's muscle dynamics

vec10 = wp.types.vector(length=10, dtype=wp.float32)
vec8 = wp.types.vector(length=8, dtype=wp.float32)
#: Millard's knots (x, y, dy/dx) in one matrix: rows 0-5 the active force-length curve, 6-10 the force-velocity
#: curve (or the inverse curve's), 11-13 the passive curve, 14-16 the tendon curve (hill_mj.engine.actuator.millard_constants).
mat173 = wp.types.matrix(shape=(17, 3), dtype=wp.float32)
_MI_FL, _MI_FV, _MI_FP, _MI_FT = 0, 6, 11, 14
_MI_C_FL, _MI_C_FV_C, _MI_C_FV_E = _reference._C_FL, _reference._C_FV_C, _reference._C_FV_E
_MI_C_FP, _MI_C_FT = _reference._C_FP, _reference._C_FT
#: The Bézier root's stopping rule in float32: a Newton step of at most 2 float32 epsilons in u (hill_mj.physics.bezier.U_TOL
#: is 1e-15 in double); at most hill_mj.physics.bezier.MAX_STEPS steps.
_BZ_U_TOL_32 = 2.0 * float(np.finfo(np.float32).eps)


def _version_tuple(text: str) -> tuple[int, ...]:
    return tuple(int(x) for x in re.findall(r"\d+", text)[:3])


def user_dyntype_integrated(version: str | None = None) -> bool:
    """Whether MuJoCo Warp ``version`` (default: the installed one) is taken to integrate the act of a
    user-dyntype actuator: False up to the last version in :data:`USER_DYNTYPE_NOT_INTEGRATED`."""
    version = mjw.__version__ if version is None else version
    return _version_tuple(version) > max(_version_tuple(v) for v in USER_DYNTYPE_NOT_INTEGRATED)


# --- the update, in Warp -------------------------------------------------------------------------

# Umberger's option bits (biasprm[3]), from hill_mj.physics.energetics: one source for every engine.
_UMBERGER_FIBER_LENGTH = UMBERGER_OPTIONS["fiber_length_dependence"]
_UMBERGER_RECRUITMENT = UMBERGER_OPTIONS["use_bhargava_recruitment_model"]
_UMBERGER_FORBID_NEGATIVE = UMBERGER_OPTIONS["forbid_negative_total_power"]
_UMBERGER_MINIMUM = UMBERGER_OPTIONS["enforce_minimum_heat_rate_per_muscle"]
_UMBERGER_NEGATIVE_WORK = UMBERGER_OPTIONS["include_negative_mechanical_work"]
# Bhargava's option bits and constants (W/kg), from hill_mj.physics.energetics likewise.
_BHARGAVA_ACTIVATION = BHARGAVA_OPTIONS["activation_rate_on"]
_BHARGAVA_MAINTENANCE = BHARGAVA_OPTIONS["maintenance_rate_on"]
_BHARGAVA_SHORTENING = BHARGAVA_OPTIONS["shortening_rate_on"]
_BHARGAVA_RATES = _BHARGAVA_ACTIVATION | _BHARGAVA_MAINTENANCE | _BHARGAVA_SHORTENING
_BHARGAVA_FORCE_DEPENDENT = BHARGAVA_OPTIONS["use_force_dependent_shortening_prop_constant"]
_BHARGAVA_NEGATIVE_WORK = BHARGAVA_OPTIONS["include_negative_mechanical_work"]
_BHARGAVA_FORBID_NEGATIVE = BHARGAVA_OPTIONS["forbid_negative_total_power"]
_BHARGAVA_MINIMUM = BHARGAVA_OPTIONS["enforce_minimum_heat_rate_per_muscle"]
_BHARGAVA_A_SLOW, _BHARGAVA_A_FAST = BHARGAVA_CONSTANTS_W_KG["activation_slow"], BHARGAVA_CONSTANTS_W_KG["activation_fast"]
_BHARGAVA_M_SLOW, _BHARGAVA_M_FAST = BHARGAVA_CONSTANTS_W_KG["maintenance_slow"], BHARGAVA_CONSTANTS_W_KG["maintenance_fast"]
_FAMILY_HILL = _reference.FAMILY_HILL  # (hill_mj.engine.model.FAMILY_HILL, for _passive_stress)
_TENDON_THELEN = _reference.TENDON_THELEN  # (hill_mj.engine.model.TENDON_THELEN)
THELEN_E3 = _reference.THELEN_E3

@wp.struct
class Law:
    """The constants of one muscle's velocity law (hill_mj.engine.actuator._build's ``law``)."""

    family: float
    P0: float
    a: float
    b: float
    alpha: float
    lce_ref: float
    lopt: float
    shape: float
    ecc: float
    vcap: float
    tau_y: float
    fpmax: float
    lmin: float
    lmax: float
    vmax: float
    inv_lopt: float
    inv_P0: float
    fa: float
    fc: float
    i1: float
    i3: float
    y: float
    inv_y: float
    width: float  # the pennated fibre's thickness h = Lopt sin(alpha_opt), L0; 0: no pennation
    tendon: float  # a nonlinear tendon's code, Lse0 and kT (biasprm[0:3], hill_mj.engine.model.tendon_slots); 0: linear
    lse: float
    kT: float
    damped: float  # millard2012: 1 for the damped model; its knots (mat173) and shortest fibre, Lopt
    knots: mat173
    shortest: float


@wp.func
def _bz_value(p0: float, m0: float, m1: float, p1: float, u: float) -> float:
    """hill_mj.physics.bezier.value."""
    w = 1.0 - u
    u2 = u * u
    w2 = w * w
    return (p0 * (w2 * w2 * w) + m0 * (5.0 * w2 * w2 * u + 10.0 * w2 * w * u2)
            + m1 * (10.0 * w2 * u2 * u + 5.0 * w * u2 * u2) + p1 * (u2 * u2 * u))


@wp.func
def _bz_slope(p0: float, m0: float, m1: float, p1: float, u: float) -> float:
    """hill_mj.physics.bezier.slope."""
    w = 1.0 - u
    u2 = u * u
    w2 = w * w
    return 5.0 * (m0 - p0) * (w2 * w2) + 30.0 * (m1 - m0) * (w2 * u2) + 5.0 * (p1 - m1) * (u2 * u2)


@wp.func
def _bz_corner(K: mat173, i: int, c: float) -> vec8:
    """hill_mj.physics.bezier.corner of knots i and i + 1 (rows of K)."""
    x0 = K[i, 0]
    y0 = K[i, 1]
    k0 = K[i, 2]
    x1 = K[i + 1, 0]
    y1 = K[i + 1, 1]
    k1 = K[i + 1, 2]
    xc = (x1 + x0) / 2.0
    if wp.abs(k0 - k1) > wp.static(_bezier.ROOT_EPS):
        xc = (y1 - y0 - x1 * k1 + x0 * k0) / (k0 - k1)
    yc = (xc - x1) * k1 + y1
    return vec8(x0, x0 + c * (xc - x0), x1 + c * (xc - x1), x1, y0, y0 + c * (yc - y0), y1 + c * (yc - y1), y1)


@wp.func
def _bz_root(g: vec8, a: float, b: float, c: float) -> float:
    """hill_mj.physics.bezier.root: the u in [0, 1] with a x(u) + b y(u) = c (float32 stopping rule, _BZ_U_TOL_32)."""
    h0 = a * g[0] + b * g[4] - c
    h1 = a * g[3] + b * g[7] - c
    if h0 >= 0.0:
        return 0.0
    if h1 <= 0.0:
        return 1.0
    lo = float(0.0)
    hi = float(1.0)
    u = h0 / (h0 - h1)
    for _it in range(wp.static(_bezier.MAX_STEPS)):
        h = a * _bz_value(g[0], g[1], g[2], g[3], u) + b * _bz_value(g[4], g[5], g[6], g[7], u) - c
        if h == 0.0:
            return u
        if h < 0.0:
            lo = u
        else:
            hi = u
        dh = a * _bz_slope(g[0], g[1], g[2], g[3], u) + b * _bz_slope(g[4], g[5], g[6], g[7], u)
        step = float(2.0)
        if dh > 0.0:
            step = h / dh
        nu = u - step
        if not (lo < nu and nu < hi):
            nu = 0.5 * (lo + hi)
        du = nu - u
        u = nu
        if wp.abs(du) <= wp.static(_BZ_U_TOL_32):
            break
    return u


@wp.func
def _millard_value(K: mat173, start: int, n: int, c: float, x: float) -> float:
    """hill_mj.engine.actuator._millard_value: the curve of knots start .. start + n at x."""
    if x < K[start, 0]:
        return K[start, 1] + K[start, 2] * (x - K[start, 0])
    last = start + n
    if x >= K[last, 0]:
        if x > K[last, 0]:
            return K[last, 1] + K[last, 2] * (x - K[last, 0])
        return K[last, 1]
    i = start
    while i < last - 1 and not (x < K[i + 1, 0]):
        i = i + 1
    g = _bz_corner(K, i, c)
    return _bz_value(g[4], g[5], g[6], g[7], _bz_root(g, 1.0, 0.0, x))


@wp.func
def _millard_velocity(f: float, q: float, beta: float, K: mat173) -> float:
    """hill_mj.engine.actuator._millard_velocity: the damped model's V with q FV(V) + beta V = f."""
    o = wp.static(_MI_FV)
    if q * K[o, 1] + beta * K[o, 0] - f >= 0.0:
        return (f - q * K[o, 1]) / beta
    if q * K[o + 4, 1] + beta * K[o + 4, 0] - f <= 0.0:
        return (f - q * K[o + 4, 1]) / beta
    i = int(0)
    while i < 3 and q * K[o + i + 1, 1] + beta * K[o + i + 1, 0] - f < 0.0:
        i = i + 1
    c = wp.static(_MI_C_FV_C)
    if i >= 2:
        c = wp.static(_MI_C_FV_E)
    g = _bz_corner(K, o + i, c)
    return _bz_value(g[0], g[1], g[2], g[3], _bz_root(g, beta, q, f))


@wp.func
def _millard_inverse_velocity(value: float, K: mat173) -> float:
    """hill_mj.engine.actuator._millard_inverse_velocity: the undamped model's V = ForceVelocityInverseCurve(value)."""
    o = wp.static(_MI_FV)
    if value < K[o, 1]:
        return K[o, 0] + (value - K[o, 1]) / K[o, 2]
    if not (value < K[o + 4, 1]):
        return K[o + 4, 0] + (value - K[o + 4, 1]) / K[o + 4, 2]
    i = int(0)
    while i < 3 and not (value < K[o + i + 1, 1]):
        i = i + 1
    c = wp.static(_MI_C_FV_C)
    if i >= 2:
        c = wp.static(_MI_C_FV_E)
    g = _bz_corner(K, o + i, c)
    return _bz_value(g[0], g[1], g[2], g[3], _bz_root(g, 0.0, 1.0, value))


@wp.func
def _set_row(K: mat173, r: int, x: float, y: float, d: float) -> mat173:
    out = K
    out[r, 0] = x
    out[r, 1] = y
    out[r, 2] = d
    return out


@wp.func
def _millard_knots(family: float, tendon: float, fmax_e: float, e_p: float, beta: float, transition: float,
                   e_t: float) -> mat173:
    """hill_mj.engine.actuator.millard_constants' knots (hill_mj.physics.curves.millard_*_knots), in float32."""
    K = mat173()
    if tendon == wp.static(_reference.TENDON_MILLARD):
        k_iso = wp.static(MILLARD_FT_STIFFNESS_STRAIN) / e_t
        y_toe = wp.static(MILLARD_FT_TOE_FORCE)
        x_iso = 1.0 + e_t
        x_toe = (y_toe - 1.0) / k_iso + x_iso
        x_foot = 1.0 + (x_toe - 1.0) / 10.0
        y_mid = y_toe * 0.5
        x_mid = (y_mid - 1.0) / k_iso + x_iso
        k_mid = y_mid / (x_mid - x_foot)
        x_ctrl = x_foot + 0.5 * (x_mid - x_foot)
        K = _set_row(K, wp.static(_MI_FT), 1.0, 0.0, 0.0)
        K = _set_row(K, wp.static(_MI_FT + 1), x_ctrl, k_mid * (x_ctrl - x_foot), k_mid)
        K = _set_row(K, wp.static(_MI_FT + 2), x_toe, y_toe, k_iso)
    if family == wp.static(FAMILY_MILLARD):
        x0 = wp.static(MILLARD_FL_MIN_ACTIVE)
        x3 = wp.static(MILLARD_FL_MAX_ACTIVE)
        sl = wp.static(MILLARD_FL_SHALLOW_SLOPE)
        ylow = float(0.1)
        slope_c = wp.static(0.5 * MILLARD_FV_NEAR_C)
        slope_e = wp.static(0.5 * MILLARD_FV_NEAR_E)
        if beta > 0.0 or tendon == wp.static(_reference.TENDON_RIGID):  # damped, or a rigid tendon's curves
            ylow = 0.0
            slope_c = 0.0
            slope_e = 0.0
        d = 0.05
        xs = 1.0 - d
        y1 = 1.0 - sl * (xs - transition)
        K = _set_row(K, 0, x0, ylow, 0.0)
        K = _set_row(K, 1, x0 + 0.5 * (transition - x0), 0.5 * y1, 1.25 * y1 / (transition - x0))
        K = _set_row(K, 2, transition + 0.5 * (xs - transition), y1 + 0.5 * (1.0 - y1), sl)
        K = _set_row(K, 3, 1.0, 1.0, 0.0)
        K = _set_row(K, 4, (1.0 + d) + 0.5 * (x3 - (1.0 + d)), 0.5, -1.0 / ((x3 - d) - (1.0 + d)))
        K = _set_row(K, 5, x3, ylow, 0.0)
        near_c = wp.static(MILLARD_FV_NEAR_C)
        near_e = wp.static(MILLARD_FV_NEAR_E)
        o = wp.static(_MI_FV)
        K = _set_row(K, o, -1.0, 0.0, slope_c)
        K = _set_row(K, o + 1, -0.9, 0.5 * near_c * 0.1 + 0.5 * slope_c * 0.1, near_c)
        K = _set_row(K, o + 2, 0.0, 1.0, wp.static(MILLARD_FV_ISO))
        K = _set_row(K, o + 3, 0.9, fmax_e - 0.5 * near_e * 0.1 - 0.5 * slope_e * 0.1, near_e)
        K = _set_row(K, o + 4, 1.0, fmax_e, slope_e)
        e0 = wp.static(MILLARD_FP_STRAIN_AT_ZERO)
        k_iso_p = 2.0 / (e_p - e0)
        x_zero = 1.0 + e0
        x_iso_p = 1.0 + e_p
        dd = wp.min(0.1 / k_iso_p, 0.1 * (x_iso_p - x_zero))
        x_low = x_zero + dd
        x_foot_p = x_zero + 0.5 * (x_low - x_zero)
        p = wp.static(_MI_FP)
        K = _set_row(K, p, x_zero, 0.0, 0.0)
        K = _set_row(K, p + 1, x_low, wp.static(MILLARD_FP_LOW_STIFFNESS) * (x_low - x_foot_p),
                     wp.static(MILLARD_FP_LOW_STIFFNESS))
        K = _set_row(K, p + 2, x_iso_p, 1.0, k_iso_p)
    return K


@wp.func
def _tendon_stress(k: Law, stretch: float) -> float:
    """hill_mj.engine.actuator.tendon_stress before its tension-only clip: alpha stretch, or De Groote's P0 FT."""
    if k.tendon == wp.static(_reference.TENDON_MILLARD):  # Millard's toe and line (the knots' rows 14-16)
        return k.P0 * _millard_value(k.knots, wp.static(_MI_FT), 2, wp.static(_MI_C_FT), 1.0 + stretch / k.lse)
    if k.tendon == wp.static(_TENDON_THELEN):  # Thelen's toe and line; kT holds e_T
        strain = stretch / k.lse
        e_toe = 99.0 * k.kT * wp.static(THELEN_E3) / wp.static(166.0 * THELEN_E3 - 67.0)
        if strain > e_toe:
            return k.P0 * (0.67 / (k.kT - e_toe) * (strain - e_toe) + 0.33)
        if strain > 0.0:
            return k.P0 * (wp.static(0.33 / (THELEN_E3 - 1.0)) * (wp.exp(3.0 * strain / e_toe) - 1.0))
        return 0.0
    if k.tendon != 0.0:
        return k.P0 * (wp.static(DEGROOTE_C1) * wp.exp(k.kT * ((1.0 + stretch / k.lse) - wp.static(DEGROOTE_C2)))
                       - wp.static(DEGROOTE_C3))
    return k.alpha * stretch


@wp.func
def _fibre_geometry(projected: float, width: float) -> wp.vec2:
    """hill_mj.physics.pennation.fibre_geometry: (l_M, cos alpha) of a fibre of thickness width > 0 whose
    length along the tendon is ``projected``, the angle bounded at acos(0.1)."""
    lp = wp.max(projected, width * wp.static(PENNATION_COT_MAX))
    lm = wp.sqrt(lp * lp + width * width)
    return wp.vec2(lm, lp / lm)


@wp.func
def _fibre_length(k: Law, projected: float) -> wp.vec2:
    """hill_mj.engine.actuator._fibre_length: (l = l_M / Lopt, cos alpha) of the fibre whose projection on the
    tendon is ``projected``: pennated (k.width > 0) the fibre's own, else the projection and cos = 1."""
    if k.width > 0.0:
        geo = _fibre_geometry(projected, k.width)
        return wp.vec2(geo[0] * k.inv_lopt, geo[1])
    return wp.vec2(projected * k.inv_lopt, 1.0)


@wp.func
def _clip01(x: float) -> float:
    return wp.min(wp.max(x, 0.0), 1.0)


@wp.func
def _converged(change: float, x: float) -> bool:
    """The iteration's stop: the C kernel's X_TOL_L0, or a change within ULPS float32 steps of x."""
    return wp.abs(change) <= wp.max(wp.static(_X_TOL), wp.static(ULPS * _EPS32) * wp.abs(x))


@wp.func
def _force_length(x: float, k: Law) -> float:
    if x < k.lmin or x > k.lmax:
        return 0.0
    t = float(0.0)
    if x <= k.fa:
        t = (x - k.lmin) * k.i1
        return 0.5 * t * t
    if x <= 1.0:
        t = (1.0 - x) * k.i1
        return 1.0 - 0.5 * t * t
    if x <= k.fc:
        t = (x - 1.0) * k.i3
        return 1.0 - 0.5 * t * t
    t = (k.lmax - x) * k.i3
    return 0.5 * t * t


@wp.func
def _passive_slope(x: float, k: Law) -> float:
    if x <= 1.0:
        return 0.0
    if x <= k.fc:
        return (x - 1.0) * k.i3 * k.i3
    return k.i3


@wp.func
def _passive(x: float, k: Law) -> float:
    if x <= 1.0:
        return 0.0
    if x <= k.fc:
        t = (x - 1.0) * k.i3
        return 0.5 * t * t
    return 0.5 + (x - k.fc) * k.i3


@wp.func
def _mujoco_velocity(f: float, q: float, k: Law, beta: float) -> float:
    """hill_mj.physics.curves.mujoco_velocity: the inverse of q FV(V) + beta V = f."""
    if f <= -beta:
        return f / beta
    if f <= q:
        if q <= 0.0:
            return f / beta
        rhs = f + beta
        return 2.0 * rhs / (beta + wp.sqrt(beta * beta + 4.0 * q * rhs)) - 1.0
    top = q * k.ecc + beta * k.y
    if f <= top:
        rhs2 = top - f
        return k.y - 2.0 * rhs2 / (beta + wp.sqrt(beta * beta + 4.0 * (q * k.inv_y) * rhs2))
    return (f - q * k.ecc) / beta


@wp.func
def _mujoco_force_velocity(V: float, k: Law) -> float:
    """hill_mj.engine.actuator._mujoco_force_velocity: MuJoCo's force-velocity curve at V (k.ecc = fvmax, k.y = fvmax - 1)."""
    if V <= -1.0:
        return 0.0
    if V <= 0.0:
        return (V + 1.0) * (V + 1.0)
    if V <= k.y:
        return k.ecc - (k.y - V) * (k.y - V) / k.y
    return k.ecc


(_B11, _B21, _B31, _B41), (_B12, _B22, _B32, _B42), (_B13, _B23, _B33, _B43) = DEGROOTE_ACTIVE_FL


@wp.func
def _degroote_force_length(x: float, inv_width: float) -> float:
    """hill_mj.engine.actuator._degroote_force_length: De Groote's active force-length curve."""
    y = (x - 1.0) * inv_width + 1.0
    t1 = (y - wp.static(_B21)) / (wp.static(_B31) + wp.static(_B41) * y)
    t2 = (y - wp.static(_B22)) / (wp.static(_B32) + wp.static(_B42) * y)
    t3 = (y - wp.static(_B23)) / (wp.static(_B33) + wp.static(_B43) * y)
    return (wp.static(_B11) * wp.exp(-0.5 * t1 * t1) + wp.static(_B12) * wp.exp(-0.5 * t2 * t2)
            + wp.static(_B13) * wp.exp(-0.5 * t3 * t3))


@wp.func
def _asinh(z: float) -> float:
    """asinh(z) for z >= 0 (Warp has no asinh): log(z + sqrt(z² + 1)), log(2 z) where z² would overflow."""
    if z > 1.0e8:
        return wp.log(2.0 * z)
    return wp.log(z + wp.sqrt(z * z + 1.0))


@wp.func
def _degroote_velocity(f: float, q: float, c2: float) -> float:
    """hill_mj.engine.actuator._degroote_velocity: V with q FV(V) + beta V = f (c2 = beta / |d2|); Newton's
    steps stop within ULPS float32 steps of w. With q = beta = 0, +/- 1e30 (capped by the caller)."""
    c1 = q * wp.static(-DEGROOTE_D1)
    R = f - q * wp.static(DEGROOTE_D4) - c2 * wp.static(DEGROOTE_D3)
    a = wp.abs(R)
    w = float(0.0)
    if c2 == 0.0:
        if c1 == 0.0:
            if f > 0.0:
                return 1.0e30
            if f < 0.0:
                return -1.0e30
            return 0.0
        w = a / c1
    elif c1 == 0.0:
        w = _asinh(a / c2)
    else:
        w = wp.min(a / c1, _asinh(a / c2))
        newton = bool(True)
        if w > wp.static(DEGROOTE_W_MAX):
            newton = c1 * wp.static(DEGROOTE_W_MAX) + c2 * wp.static(math.sinh(DEGROOTE_W_MAX)) >= a
            w = wp.static(DEGROOTE_W_MAX)
        if newton:
            for _it in range(wp.static(DEGROOTE_NEWTON_STEPS)):
                step = (c1 * w + c2 * wp.sinh(w) - a) / (c1 + c2 * wp.cosh(w))
                w = w - step
                if step <= wp.static(ULPS * _EPS32) * w:
                    break
    w = wp.min(w, wp.static(DEGROOTE_W_MAX))
    if R < 0.0:
        w = -w
    return (wp.sinh(w) + wp.static(DEGROOTE_D3)) / wp.static(-DEGROOTE_D2)


@wp.func
def _thelen_velocity(f: float, q: float, c: float, inv_af: float, kk: float, flen: float, top: float) -> float:
    """hill_mj.physics.curves.thelen_velocity_scaled: OpenSim's calcdlceN. With q = 0, +/- 1e30 (capped by the caller)."""
    if q <= 0.0:
        if f > 0.0:
            return 1.0e30
        if f < 0.0:
            return -1.0e30
        return 0.0
    edge = top * q
    if f > 0.0 and f < edge:
        if f <= q:
            return c * (f - q) / (q + f * inv_af)
        return c * (f - q) / (kk * (q * flen - f))
    if f <= 0.0:
        return c * (1.0 + inv_af) / q * f - c
    w = kk * (flen - top)  # the tangent at t q Flen, q divided out last (hill_mj.physics.curves)
    return c * (top - 1.0) / w + c * (1.0 + (top - 1.0) / (flen - top)) / w * (f - edge) / q


@wp.func
def ce_velocity(k: Law, e: float, lengthening: float, x: float, A: float) -> float:
    """hill_mj.engine.actuator.ce_velocity: the CE shortening velocity, L0/s, at CE shortening x."""
    P = wp.max(_tendon_stress(k, e + x), 0.0)
    v = float(0.0)
    if k.family == wp.static(FAMILY_MILLARD):  # tau_y, lmin: minimum activation, beta (hill_mj.engine.actuator.ce_velocity)
        geom = _fibre_length(k, k.lce_ref - x)
        xm = geom[0]
        cosm = geom[1]
        qm = wp.max(A, k.tau_y) * _millard_value(k.knots, wp.static(_MI_FL), 5, wp.static(_MI_C_FL), xm)
        fm = P / cosm * k.inv_P0 - _millard_value(k.knots, wp.static(_MI_FP), 2, wp.static(_MI_C_FP), xm)
        V = float(0.0)
        if k.damped > 0.0:
            V = _millard_velocity(fm, qm, k.lmin, k.knots)
        else:
            V = _millard_inverse_velocity(fm / qm, k.knots)
        if xm <= k.shortest and V <= 0.0:  # OpenSim's isFiberStateClamped
            V = 0.0
        v = -V * k.vmax / cosm
    elif k.family == wp.static(FAMILY_MUJOCO):
        xl = (k.lce_ref - x) * k.inv_lopt + k.shape  # shape: the curves' length_offset
        q = A * _force_length(xl, k)
        f = P * k.inv_P0 - k.fpmax * _passive(xl, k)
        v = -_mujoco_velocity(f, q, k, wp.static(MUJOCO_FIBER_DAMPING)) * k.vmax
    elif k.family == wp.static(FAMILY_DEGROOTE):  # fa, fc, i1, i3, y: kPE/e0, offset, 1/(e^kPE - offset), 1/w, beta/|d2|
        geo = _fibre_length(k, k.lce_ref - x)  # the fibre's law at l_M, F_M = P / cos, v = v_M / cos
        xd = geo[0]
        cosa = geo[1]
        qd = A * _degroote_force_length(xd, k.i3)
        fd = P / cosa * k.inv_P0 - (wp.exp(k.fa * (xd - 1.0)) - k.fc) * k.i1
        v = -_degroote_velocity(fd, qd, k.y) * k.vmax / cosa
    elif k.family == wp.static(FAMILY_THELEN):  # ecc, tau_y, lmax: Flen, t, minimum activation; fa, fc, i1, i3, y: kPE/e0, 1/(e^kPE - 1), 1/Af, k, t Flen
        geot = _fibre_length(k, k.lce_ref - x)  # the fibre's law at l_M, F_M = P / cos, v = v_M / cos
        xt = geot[0]
        cost = geot[1]
        Am = wp.max(A, k.lmax)  # OpenSim's activation floor
        xx = xt - 1.0
        qt = Am * wp.exp(-xx * xx / k.shape)
        ft = P / cost * k.inv_P0
        if xt > 1.0:
            ft = ft - (wp.exp(k.fa * xx) - 1.0) * k.fc
        v = -_thelen_velocity(ft, qt, 0.25 + 0.75 * Am, k.i1, k.i3, k.ecc, k.y) * k.vmax / cost
    else:
        q = A
        if k.shape > 0.0:
            xx = (k.lce_ref - x) / k.lopt - 1.0
            q = A * wp.exp(-xx * xx / k.shape)
        if k.fpmax > 0.0:
            P = P - k.P0 * k.fpmax * _passive((k.lce_ref - x) * k.inv_lopt, k)
        qP0 = q * k.P0
        if k.ecc > 0.0 and P > qP0:  # lengthening branch, towards the eccentric plateau ecc q P0
            floor = -wp.max(lengthening, 0.0) - (P - qP0) / (k.alpha * k.tau_y)
            den = k.ecc * qP0 - P
            v = floor
            if den > 0.0:
                v = k.b * (k.ecc - 1.0) * qP0 / (k.a + qP0) * (qP0 - P) / den
            v = wp.max(v, floor)
        elif P < 0.0:  # the passive element pulls harder than the SE: the CE recoils
            ceiling = wp.max(-lengthening, 0.0) - P / (k.alpha * k.tau_y)
            v = wp.max(k.b * qP0 / k.a, ceiling)
        else:
            v = k.b * (qP0 - P) / (k.a + P)
    if k.vcap > 0.0:
        v = wp.clamp(v, -k.vcap, k.vcap)
    return v


@wp.func
def _illinois(k: Law, e: float, lengthening: float, s: float, A: float, dt: float, lo_in: float,
              f_lo_in: float, hi_in: float, f_hi_in: float) -> float:
    """hill_mj.engine.actuator._illinois: the root of x - s - dt v(x) between lo and hi."""
    lo = lo_in
    f_lo = f_lo_in
    hi = hi_in
    f_hi = f_hi_in
    x = hi
    for _it in range(wp.static(_MAX_ITERATIONS)):
        x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        f_x = x - s - dt * ce_velocity(k, e, lengthening, x, A)
        if wp.abs(f_x) <= wp.static(_X_TOL) or _converged(x - hi, x):
            break
        if (f_x > 0.0) != (f_hi > 0.0):
            lo = hi
            f_lo = f_hi
        else:
            f_lo = 0.5 * f_lo
        hi = x
        f_hi = f_x
    return x


@wp.func
def _frozen_root(k: Law, ps: float, kk: float, s: float, x_lengths: float, A: float, dt: float) -> float:
    """hill_mj.engine.actuator._mujoco_frozen_root: G(x_lengths), the backward-Euler root with FL held
    there and FP on its tangent there (ps = P_s/P0, kk = alpha dt vmax / P0)."""
    xl = (k.lce_ref - x_lengths) * k.inv_lopt + k.shape
    q = A * _force_length(xl, k)
    fp = k.fpmax * _passive(xl, k)
    slope = k.fpmax * _passive_slope(xl, k) * k.inv_lopt
    rest = fp + slope * (x_lengths - s)
    stiffness = slope * dt * k.vmax
    V = _mujoco_velocity(ps - rest, q, k, wp.static(MUJOCO_FIBER_DAMPING) + kk + stiffness)
    if ps - kk * V < 0.0:  # the SE goes slack over the step
        V = _mujoco_velocity(-rest, q, k, wp.static(MUJOCO_FIBER_DAMPING) + stiffness)
    v = wp.clamp(-V * k.vmax, -k.vcap, k.vcap)
    return s + dt * v


@wp.func
def solve_backward_euler(k: Law, e: float, lengthening: float, s: float, A: float, dt: float) -> float:
    """hill_mj.engine.actuator.solve_backward_euler: the root x of x - s - dt v(x)."""
    if k.family == wp.static(FAMILY_MUJOCO):
        ps = k.alpha * (e + s) * k.inv_P0
        kk = k.alpha * dt * k.vmax * k.inv_P0
        shortening = -lengthening  # the first guess: the fibre moving with the MTU, capped
        if k.vcap > 0.0:
            shortening = wp.clamp(shortening, -k.vcap, k.vcap)
        xg = s + dt * shortening
        x0 = _frozen_root(k, ps, kk, s, xg, A, dt)
        xs = (k.lce_ref - xg) * k.inv_lopt + k.shape
        x_0 = (k.lce_ref - x0) * k.inv_lopt + k.shape
        dq = A * (_force_length(x_0, k) - _force_length(xs, k))
        dfp = k.fpmax * (_passive(x_0, k) - _passive(xs, k) - _passive_slope(xs, k) * (x_0 - xs))
        if wp.abs(dq) * k.ecc + wp.abs(dfp) <= wp.static(_FROZEN_FORCE_TOL):
            return x0
        x1 = _frozen_root(k, ps, kk, s, x0, A, dt)
        stiffness_P0 = k.alpha / k.P0
        xa = xg
        ha = x0 - xg
        xb = x0
        hb = x1 - x0
        for _it in range(wp.static(_SECANT_STEPS)):
            a_a = wp.abs(ha)
            a_b = wp.abs(hb)
            if a_b <= wp.static(_X_TOL) or _converged(hb, xb):
                return xb + hb
            if not (2.0 * a_b < a_a):  # G does not contract here: the bracketed search
                break
            if 10.0 * stiffness_P0 * a_b * a_b <= wp.static(_FROZEN_FORCE_TOL) * (a_a - a_b):
                return xb + hb
            xc = xb - hb * (xb - xa) / (hb - ha)
            if a_b < wp.static(_SECANT_TRUST) * a_a and a_b <= wp.static(_SECANT_TRUST_L0):
                return xc
            hc = _frozen_root(k, ps, kk, s, xc, A, dt) - xc
            xa = xb
            ha = hb
            xb = xc
            hb = hc
    v0 = ce_velocity(k, e, lengthening, s, A)
    if v0 == 0.0:
        return s
    lo = s
    f_lo = -dt * v0
    hi = s + dt * v0
    f_hi = hi - s - dt * ce_velocity(k, e, lengthening, hi, A)
    if f_hi == 0.0:
        return hi
    if (f_hi > 0.0) == (f_lo > 0.0):  # v does not fall with x here: the bracket v_cap gives
        span = dt * wp.abs(v0)
        if k.vcap > 0.0:
            span = dt * k.vcap
        lo = s - span
        hi = s + span
        f_lo = lo - s - dt * ce_velocity(k, e, lengthening, lo, A)
        f_hi = hi - s - dt * ce_velocity(k, e, lengthening, hi, A)
        if (f_hi > 0.0) == (f_lo > 0.0):  # no sign change (only with v beyond its cap): Euler's
            return s + dt * v0
    return _illinois(k, e, lengthening, s, A, dt, lo, f_lo, hi, f_hi)


@wp.func
def activation_after(u: float, a0: float, tau_act: float, tau_deact: float, dt: float) -> float:
    """hill_mj.engine.actuator.activation_after: MuJoCo's activation ODE solved exactly over dt, u held."""
    if u > a0:
        w = u - a0
        c = 0.5 + 1.5 * u
        T = dt / tau_act
        y = T / (0.5 + 1.5 * a0)
        for _it in range(wp.static(_MAX_ITERATIONS)):
            ey = wp.exp(-y)
            step = (c * y - 1.5 * w * (1.0 - ey) - T) / (c - 1.5 * w * ey)
            y = y - step
            if step <= wp.static(ULPS * _EPS32) * y:
                break
        return u - w * wp.exp(-y)
    if u < a0:
        R = wp.exp((0.5 + 1.5 * u) * dt / tau_deact) * (0.5 + 1.5 * a0) / (a0 - u)
        return (0.5 + R * u) / (R - 1.5)
    return a0


@wp.func
def degroote_activation_rate(u: float, a: float, tau_act: float, tau_deact: float, b: float) -> float:
    """hill_mj.engine.actuator.degroote_activation_rate: R in De Groote's dA/dt = R (u - A), A clipped in c."""
    c = 0.5 + 1.5 * _clip01(a)
    f = 0.5 * wp.tanh(b * (u - a))
    return (f + 0.5) / (tau_act * c) + c * (0.5 - f) / tau_deact


@wp.func
def degroote_activation_after(u: float, a0: float, tau_act: float, tau_deact: float, b: float, dt: float) -> float:
    """hill_mj.engine.actuator.degroote_activation_after: De Groote's activation ODE over dt, u held, by RK4
    on w = ln((u - a0)/(u - A))."""
    w0 = u - a0
    if w0 == 0.0:
        return a0
    k1 = degroote_activation_rate(u, a0, tau_act, tau_deact, b)
    k2 = degroote_activation_rate(u, u - w0 * wp.exp(-0.5 * dt * k1), tau_act, tau_deact, b)
    k3 = degroote_activation_rate(u, u - w0 * wp.exp(-0.5 * dt * k2), tau_act, tau_deact, b)
    k4 = degroote_activation_rate(u, u - w0 * wp.exp(-dt * k3), tau_act, tau_deact, b)
    return u - w0 * wp.exp(-(dt * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0))


@wp.func
def _fibre_state(k: Law, e: float, x: float, stress: float, given: int) -> wp.vec3:
    """hill_mj.engine.actuator.fibre_state: (l = Lce/Lopt, the force-length factor F_iso(l), the CE stress
    >= 0, mN/mm²) at CE shortening x, for Umberger's heat (_kernel.c fibre_state); ``given``: the SE stress is
    ``stress`` (a rigid tendon's), not P_T(e + x)."""
    P = stress
    if given == 0:
        P = wp.max(_tendon_stress(k, e + x), 0.0)
    length = float(0.0)
    fl = float(1.0)
    if k.family == wp.static(FAMILY_MILLARD):
        geo = _fibre_length(k, k.lce_ref - x)  # the fibre's length and stress, F_M = P / cos
        length = geo[0]
        P = P / geo[1]
        fl = _millard_value(k.knots, wp.static(_MI_FL), 5, wp.static(_MI_C_FL), length)
        P = P - k.P0 * _millard_value(k.knots, wp.static(_MI_FP), 2, wp.static(_MI_C_FP), length)
    elif k.family == wp.static(FAMILY_MUJOCO):
        length = (k.lce_ref - x) * k.inv_lopt + k.shape  # shape: the curves' length_offset
        fl = _force_length(length, k)
        P = P - k.P0 * k.fpmax * _passive(length, k)
    elif k.family == wp.static(FAMILY_DEGROOTE):
        geo = _fibre_length(k, k.lce_ref - x)  # the fibre's length and stress, F_M = P / cos
        length = geo[0]
        P = P / geo[1]
        fl = _degroote_force_length(length, k.i3)
        P = P - k.P0 * ((wp.exp(k.fa * (length - 1.0)) - k.fc) * k.i1)
    elif k.family == wp.static(FAMILY_THELEN):
        geo = _fibre_length(k, k.lce_ref - x)  # the fibre's length and stress, F_M = P / cos
        length = geo[0]
        P = P / geo[1]
        xx = length - 1.0
        fl = wp.exp(-xx * xx / k.shape)
        if length > 1.0:
            P = P - k.P0 * ((wp.exp(k.fa * xx) - 1.0) * k.fc)
    else:
        length = (k.lce_ref - x) / k.lopt
        if k.shape > 0.0:
            xx = length - 1.0
            fl = wp.exp(-xx * xx / k.shape)
        if k.fpmax > 0.0:
            P = P - k.P0 * k.fpmax * _passive((k.lce_ref - x) * k.inv_lopt, k)
    return wp.vec3(length, fl, wp.max(P, 0.0))


@wp.func
def _umberger(options: int, r_in: float, S: float, to_model: float, v: float, a: float, u: float, f: wp.vec3,
              lopt: float, vmax: float) -> float:
    """Umberger et al. 2003 with OpenSim's options (bits of biasprm[3], hill_mj.physics.energetics.UMBERGER_OPTIONS),
    in _kernel.c umberger's order of operations."""
    r = r_in
    vmax_opt = vmax / lopt
    alpha_st = 100.0 / (vmax_opt / 2.5)
    alpha_ft = 153.0 / vmax_opt
    A = (u + a) * 0.5
    if u > a:
        A = u
    if (options & wp.static(_UMBERGER_RECRUITMENT)) != 0:  # Bhargava et al. 2004: slow fibres first
        if u == 0.0:
            r = 1.0
        else:
            slow = r * wp.sin(0.5 * wp.pi * u)
            r = slow / (slow + (1.0 - r) * (1.0 - wp.cos(0.5 * wp.pi * u)))
    am0 = 128.0 * (1.0 - r) + 25.0
    stretched = (options & wp.static(_UMBERGER_FIBER_LENGTH)) != 0 and f[0] > 1.0
    if stretched:
        am0 = am0 * (0.4 + 0.6 * f[1])
    am = wp.pow(A, 0.6) * (S * am0)
    vn = v / lopt
    sh = float(0.0)
    if vn >= 0.0:
        sh = S * A * A * (wp.min(alpha_st * vn, 100.0) * r + alpha_ft * vn * (1.0 - r))
    else:
        coefficient = float(0.3)
        if (options & wp.static(_UMBERGER_NEGATIVE_WORK)) != 0:
            coefficient = 4.0
        sh = S * A * coefficient * alpha_st * -vn
    if stretched:
        sh = sh * f[1]
    if (options & wp.static(_UMBERGER_FORBID_NEGATIVE)) != 0:  # heat + CE work >= 0
        w = float(0.0)
        if vn >= 0.0 or (options & wp.static(_UMBERGER_NEGATIVE_WORK)) != 0:
            w = f[2] * v / to_model
        total = am + sh + w
        if total < 0.0:
            sh = sh - total
    rate = am + sh
    if (options & wp.static(_UMBERGER_MINIMUM)) != 0 and rate < 1.0:
        rate = 1.0
    return rate * to_model


@wp.func
def _passive_stress(k: Law, x: float, length: float) -> float:
    """hill_mj.engine.actuator.passive_stress: the passive element's stress (mN/mm²) at CE shortening x and
    _fibre_state's l there."""
    if k.family == wp.static(FAMILY_MILLARD):
        return k.P0 * _millard_value(k.knots, wp.static(_MI_FP), 2, wp.static(_MI_C_FP), length)
    if k.family == wp.static(FAMILY_MUJOCO):
        return k.P0 * k.fpmax * _passive(length, k)
    if k.family == wp.static(FAMILY_DEGROOTE):
        return k.P0 * ((wp.exp(k.fa * (length - 1.0)) - k.fc) * k.i1)
    if k.family == wp.static(FAMILY_THELEN):
        if length > 1.0:
            return k.P0 * ((wp.exp(k.fa * (length - 1.0)) - 1.0) * k.fc)
        return 0.0
    if k.family == wp.static(_FAMILY_HILL) and k.fpmax > 0.0:
        return k.P0 * k.fpmax * _passive((k.lce_ref - x) * k.inv_lopt, k)
    return 0.0


@wp.func
def _bhargava(options: int, r: float, effort: float, to_model: float, v: float, a_in: float, u_in: float, f: wp.vec3,
              passive: float, P0: float) -> float:
    """Bhargava et al. 2004 as OpenSim's probe (bits of biasprm[3], hill_mj.physics.energetics.BHARGAVA_OPTIONS),
    in _kernel.c bhargava's order of operations."""
    u = effort * u_in  # OpenSim's muscle_effort_scaling_factor
    a = effort * a_in
    stress = effort * f[2]
    slow = r * wp.sin(0.5 * wp.pi * u)
    fast = (1.0 - r) * (1.0 - wp.cos(0.5 * wp.pi * u))
    adot = wp.static(_BHARGAVA_A_SLOW) * slow + wp.static(_BHARGAVA_A_FAST) * fast
    length = f[0]
    g = float(0.0)  # OpenSim's default fibre-length dependence of the maintenance heat
    if length < 0.5:
        g = 0.5
    elif length < 1.0:
        g = 0.5 + (length - 0.5)
    elif length < 1.5:
        g = 1.0 + -2.0 * (length - 1.0)
    mdot = g * (wp.static(_BHARGAVA_M_SLOW) * slow + wp.static(_BHARGAVA_M_FAST) * fast)
    total = stress + passive
    force_dependent = (options & wp.static(_BHARGAVA_FORCE_DEPENDENT)) != 0
    alpha = float(0.0)
    if v >= 0.0:  # shortening or isometric
        if force_dependent:
            alpha = 0.16 * (a * f[1] * P0) + 0.18 * total
        else:
            alpha = 0.25 * total
    elif force_dependent:
        alpha = 0.157 * total
    sdot = alpha * v / to_model
    if (options & wp.static(_BHARGAVA_FORBID_NEGATIVE)) != 0:  # heat + CE work >= 0
        w = float(0.0)
        if v >= 0.0 or (options & wp.static(_BHARGAVA_NEGATIVE_WORK)) != 0:
            w = stress * v / to_model
        energy = adot + mdot + sdot + w
        if energy < 0.0:
            sdot = sdot - energy
    rate = float(0.0)
    if (options & wp.static(_BHARGAVA_RATES)) == wp.static(_BHARGAVA_RATES):
        rate = adot + mdot + sdot
        if (options & wp.static(_BHARGAVA_MINIMUM)) != 0 and rate < 1.0:
            rate = 1.0
    else:
        if (options & wp.static(_BHARGAVA_ACTIVATION)) != 0:
            rate = rate + adot
        if (options & wp.static(_BHARGAVA_MAINTENANCE)) != 0:
            rate = rate + mdot
        if (options & wp.static(_BHARGAVA_SHORTENING)) != 0:
            rate = rate + sdot
    return rate * to_model


@wp.func
def _thelen_force_velocity(V: float, c: float, inv_af: float, kk: float, flen: float, top: float) -> float:
    """hill_mj.engine.actuator._thelen_force_velocity: Thelen's FV at V, the inverse of its velocity law."""
    if V < -c:
        return (V + c) / (c * (1.0 + inv_af))
    if V <= 0.0:
        return (c + V) / (c - V * inv_af)
    w = kk * (flen - top)
    V_t = c * (top - 1.0) / w
    if V <= V_t:
        return (c + kk * flen * V) / (c + kk * V)
    return top + (V - V_t) / (c / w + c * (top - 1.0) / (w * (flen - top)))


@wp.func
def _millard_force_velocity(K: mat173, V: float) -> float:
    """hill_mj.engine.actuator._millard_force_velocity: Millard's ForceVelocityCurve at V (the knots' rows 6-10)."""
    o = wp.static(_MI_FV)
    if V < K[o, 0]:
        return K[o, 1] + K[o, 2] * (V - K[o, 0])
    if not (V < K[o + 4, 0]):
        return K[o + 4, 1] + K[o + 4, 2] * (V - K[o + 4, 0])
    i = int(0)
    while i < 3 and not (V < K[o + i + 1, 0]):
        i = i + 1
    c = wp.static(_MI_C_FV_C)
    if i >= 2:
        c = wp.static(_MI_C_FV_E)
    g = _bz_corner(K, o + i, c)
    return _bz_value(g[4], g[5], g[6], g[7], _bz_root(g, 1.0, 0.0, V))


@wp.func
def _rigid_stress(k: Law, e: float, lengthening: float, A: float) -> float:
    """hill_mj.engine.actuator.rigid_stress: a rigid tendon's stress, the fibre's force along the tendon with its
    projection lce_ref + e moving with the MTU; tension only, 0 where the tendon is slack (MuJoCo's curves: MuJoCo's own
    muscle on the fibre, without the compliant update's fibre damping)."""
    projected = k.lce_ref + e
    shortest = k.width * wp.static(PENNATION_COT_MAX)  # hill_mj.engine.actuator.shortest_projection
    if k.family == wp.static(FAMILY_MILLARD):
        lm_min = k.shortest * k.lopt
        shortest = wp.sqrt(lm_min * lm_min - k.width * k.width)
    if projected <= shortest:
        return 0.0
    geo = _fibre_length(k, projected)
    xl = geo[0]
    cosa = geo[1]
    V = wp.clamp(lengthening * cosa, -k.vcap, k.vcap) / k.vmax
    f = float(0.0)
    if k.family == wp.static(FAMILY_MILLARD):
        Am = wp.max(A, k.tau_y)
        f = (Am * _millard_value(k.knots, wp.static(_MI_FL), 5, wp.static(_MI_C_FL), xl) * _millard_force_velocity(k.knots, V)
             + _millard_value(k.knots, wp.static(_MI_FP), 2, wp.static(_MI_C_FP), xl) + k.lmin * V)
    elif k.family == wp.static(FAMILY_MUJOCO):  # shape: the curves' length_offset; MuJoCo's muscle, no damping
        xm = xl + k.shape
        f = A * _force_length(xm, k) * _mujoco_force_velocity(V, k) + k.fpmax * _passive(xm, k)
    elif k.family == wp.static(FAMILY_THELEN):
        Am = wp.max(A, k.lmax)
        xx = xl - 1.0
        f = Am * wp.exp(-xx * xx / k.shape) * _thelen_force_velocity(V, 0.25 + 0.75 * Am, k.i1, k.i3, k.ecc, k.y)
        if xl > 1.0:
            f = f + (wp.exp(k.fa * xx) - 1.0) * k.fc
    else:
        t = wp.static(DEGROOTE_D2) * V + wp.static(DEGROOTE_D3)
        sinh_inv = _asinh(wp.abs(t))  # asinh is odd
        if t < 0.0:
            sinh_inv = -sinh_inv
        f = (A * _degroote_force_length(xl, k.i3) * (wp.static(DEGROOTE_D1) * sinh_inv + wp.static(DEGROOTE_D4))
             + (wp.exp(k.fa * (xl - 1.0)) - k.fc) * k.i1 + k.lmax * V)
    return wp.max(k.P0 * f * cosa, 0.0)


@wp.func
def heat_rate(bp: vec10, k: Law, e: float, x: float, v: float, A: float, u: float, stress: float,
              given: int) -> float:
    """dH/dt >= 0, mN/mm²·L0/s, of the heat model in biasprm ``bp`` (code bp[5]; h, c in bp[3:5];
    Umberger's options, r, S, density/1000 in bp[3], bp[6:9]; Bhargava's options, r, effort factor,
    density/1000 in bp[3], bp[4], bp[6], bp[8]; see hill_mj.engine.model.kernel_constants) at
    CE shortening x (the step's end for the implicit update), its velocity v (L0/s), activation A
    and excitation u (``given``: the SE stress is ``stress``, a rigid tendon's): in _kernel.c's order of operations.
    The one place the Warp engine computes heat."""
    code = bp[5]
    rate = float(0.0)
    if code == wp.static(HEAT_LINEAR):
        rate = A * (bp[3] + bp[4] * v)
    elif code == wp.static(HEAT_VELOCITY_DEPENDENT):
        rate = A * (bp[3] + bp[4] * (1.0 + bp[6] * wp.max(v, 0.0)) * v)
    elif code == wp.static(HEAT_BHARGAVA):  # options, r, effort factor, density/1000 in bp[3], bp[4], bp[6], bp[8]
        f = _fibre_state(k, e, x, stress, given)
        rate = _bhargava(int(bp[3]), bp[4], bp[6], bp[8], v, A, u, f, _passive_stress(k, x, f[0]), k.P0)
    else:
        rate = _umberger(int(bp[3]), bp[6], bp[7], bp[8], v, A, u, _fibre_state(k, e, x, stress, given), k.lopt,
                           k.vmax)
    return wp.max(rate, 0.0)  # no heat is absorbed


@wp.func
def _excitation(u: float, limited: bool, ctrlrange: wp.vec2, disableflags: int):
    # hill_mj.engine.actuator.excitation: ctrl clamped to its ctrlrange where ctrllimited (unless mjDSBL_CLAMPCTRL),
    # then to [0, 1]
    v = u
    if limited and (disableflags & wp.static(int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL))) == 0:
        v = wp.clamp(u, ctrlrange[0], ctrlrange[1])
    return _clip01(v)


@wp.kernel
def _hill_kernel(
    hill: wp.array(dtype=int),
    tendon_flag: wp.array(dtype=int),
    timestep: wp.array(dtype=float),
    actuator_ctrladr: wp.array(dtype=int),
    actuator_ctrllimited: wp.array(dtype=bool),
    actuator_ctrlrange: wp.array2d(dtype=wp.vec2),
    disableflags: int,
    actuator_actadr: wp.array(dtype=int),
    actuator_actnum: wp.array(dtype=int),
    actuator_actearly: wp.array(dtype=bool),
    actuator_dynprm: wp.array2d(dtype=vec10),
    actuator_gainprm: wp.array2d(dtype=vec10),
    actuator_biasprm: wp.array2d(dtype=vec10),
    actuator_forcerange: wp.array2d(dtype=wp.vec2),
    act: wp.array2d(dtype=float),
    ctrl: wp.array2d(dtype=float),
    actuator_length: wp.array2d(dtype=float),
    actuator_velocity: wp.array2d(dtype=float),
    act_dot: wp.array2d(dtype=float),
    actuator_force: wp.array2d(dtype=float),
):
    world, j = wp.tid()
    i = hill[j]
    k = actuator_dynprm[world % actuator_dynprm.shape[0], i]  # TAG P0 a b alpha l_ref lce_ref 1/X shape lopt
    g = actuator_gainprm[world % actuator_gainprm.shape[0], i]  # -alpha F, plateau, vcap, tau_act, tau_deact, ...
    bp = actuator_biasprm[world % actuator_biasprm.shape[0], i]  # alpha F L_ref, -alpha F / X, 0, h c code x1 x2 x3
    dt = timestep[world % timestep.shape[0]]
    first = actuator_actadr[i]
    nonlinear = tendon_flag[j]  # 1: a nonlinear tendon, act = [(A,) H, s, z], no bias (hill_mj.engine.model.TENDON_CURVES)
    n = actuator_actnum[i] - nonlinear

    law = Law()
    law.family = g[6]
    law.P0 = k[1]
    law.a = k[2]
    law.b = k[3]
    law.alpha = k[4]
    law.lce_ref = k[6]
    law.lopt = k[9]
    law.shape = k[8]
    law.ecc = g[1]
    law.vcap = g[2]
    law.tau_y = g[5]
    law.fpmax = g[7]
    law.lmin = g[8]
    law.lmax = g[9]
    law.vmax = law.b * law.P0 / law.a  # hill_mj.engine.actuator.curve_constants
    law.inv_lopt = 1.0 / law.lopt
    law.inv_P0 = 1.0 / law.P0
    law.fa = 0.5 * (law.lmin + 1.0)
    law.fc = 0.5 * (1.0 + law.lmax)
    law.i1 = 0.0
    if law.lmin < 1.0:
        law.i1 = 2.0 / (1.0 - law.lmin)
    law.i3 = 0.0
    if law.lmax > 1.0:
        law.i3 = 2.0 / (law.lmax - 1.0)
    law.y = law.ecc - 1.0
    law.inv_y = 0.0
    if law.y > 0.0:
        law.inv_y = 1.0 / law.y
    if law.family == wp.static(FAMILY_THELEN):  # hill_mj.engine.actuator.curve_constants, the thelen2003 family
        inv_af = law.P0 / law.a
        law.fa = law.lmin / law.fpmax
        law.fc = 1.0 / (wp.exp(law.lmin) - 1.0)
        law.i1 = inv_af
        law.i3 = (2.0 + 2.0 * inv_af) / (law.ecc - 1.0)
        law.y = law.tau_y * law.ecc
        law.inv_y = 0.0
    if law.family == wp.static(FAMILY_DEGROOTE):  # hill_mj.engine.actuator.curve_constants, the degroote2016 family
        offset = wp.exp(wp.static(DEGROOTE_KPE * (DEGROOTE_MIN_FIBER_LENGTH - 1.0)) / law.fpmax)
        law.fa = wp.static(DEGROOTE_KPE) / law.fpmax
        law.fc = offset
        law.i1 = 1.0 / (wp.static(math.exp(DEGROOTE_KPE)) - offset)
        law.i3 = 1.0 / law.lmin
        law.y = law.lmax / wp.static(-DEGROOTE_D2)
        law.inv_y = 0.0
    law.width = 0.0
    if law.family == wp.static(FAMILY_DEGROOTE) and k[8] != 0.0:  # hill_mj.engine.actuator.law_width: dynprm[8] the angle
        law.width = law.lopt * wp.sin(k[8])
    if law.family == wp.static(FAMILY_THELEN):  # hill_mj.engine.actuator.velocity_law: gainprm[2] the angle, the cap rebuilt
        if g[2] != 0.0:
            law.width = law.lopt * wp.sin(g[2])
        law.vcap = wp.static(THELEN_SPEED_LIMIT) * law.vmax
    law.tendon = 0.0
    law.lse = 0.0
    law.kT = 0.0
    if nonlinear == 1:
        law.tendon = bp[0]
        law.lse = bp[1]
        law.kT = bp[2]
    law.damped = 0.0
    law.shortest = 0.0
    if law.family == wp.static(FAMILY_MILLARD) or law.tendon == wp.static(_reference.TENDON_MILLARD):
        law.knots = _millard_knots(law.family, law.tendon, law.ecc, law.fpmax, law.lmin, law.lmax, law.kT)
        if law.lmin > 0.0:
            law.damped = 1.0
        if law.family == wp.static(FAMILY_MILLARD):  # dynprm[8] the angle (hill_mj.engine.actuator.law_width)
            if k[8] != 0.0:
                law.width = law.lopt * wp.sin(k[8])
            law.shortest = wp.static(MILLARD_FL_MIN_ACTIVE)
            if law.width > 0.0:
                law.shortest = wp.max(law.shortest, _fibre_geometry(0.0, law.width)[0] / law.lopt)

    s = act[world, first + n - 1]
    A = float(1.0)
    u = float(1.0)  # the excitation (1 without activation dynamics, as the C kernel's)
    if n == 3:  # activation dynamics: MuJoCo's law, or De Groote's (biasprm[9] < 0)
        a_raw = act[world, first]
        u = _excitation(ctrl[world, actuator_ctrladr[i]], actuator_ctrllimited[i], actuator_ctrlrange[world % actuator_ctrlrange.shape[0], i], disableflags)
        Ac = _clip01(a_raw)
        du = u - a_raw
        tau = float(0.0)
        if g[6] == wp.static(FAMILY_MUJOCO) and g[5] > 0.0:  # MuJoCo's smooth switch
            tau_d = g[4] / (0.5 + 1.5 * Ac)
            z = du / g[5] + 0.5
            if z <= 0.0:
                z = 0.0
            elif z >= 1.0:
                z = 1.0
            else:
                z = z * z * z * (3.0 * z * (2.0 * z - 5.0) + 10.0)
            tau = tau_d + (g[3] * (0.5 + 1.5 * Ac) - tau_d) * z
        elif du > 0.0:
            tau = g[3] * (0.5 + 1.5 * Ac)
        else:
            tau = g[4] / (0.5 + 1.5 * Ac)
        da = du / wp.max(tau, wp.static(_MIN_TAU))
        if bp[9] == wp.static(ACTIVATION_EXACT) and a_raw >= 0.0 and a_raw <= 1.0:
            da = (activation_after(u, a_raw, g[3], g[4], dt) - a_raw) / dt
        elif bp[9] < 0.0:  # De Groote's law, its log-RK4 step
            da = (degroote_activation_after(u, a_raw, g[3], g[4], -bp[9], dt) - a_raw) / dt
        act_dot[world, first] = da
        A = Ac
    elif bp[9] == wp.static(ACTIVATION_EXCITATION):  # no activation dynamics: A = u
        u = _excitation(ctrl[world, actuator_ctrladr[i]], actuator_ctrllimited[i], actuator_ctrlrange[world % actuator_ctrlrange.shape[0], i], disableflags)
        A = u
    L = actuator_length[world, i]
    e = L * k[7] - k[5]
    lengthening = actuator_velocity[world, i] * k[7]
    v = float(0.0)
    x = s
    early = actuator_actearly[i]
    rigid = int(0)
    stress = float(0.0)  # a rigid tendon's stress (the fibre's force along the tendon)
    if law.tendon == wp.static(_reference.TENDON_RIGID):  # the fibre where the MTU puts it, moving with the MTU
        rigid = 1
        x = -e
        stress = _rigid_stress(law, e, lengthening, A)
        act_dot[world, first + n - 1] = (x - s) / dt
        v = -lengthening
    elif early:
        x = solve_backward_euler(law, e, lengthening, s, A, dt)
        shortest = law.lce_ref - law.width * wp.static(PENNATION_COT_MAX)  # hill_mj.engine.actuator.stop_at_shortest
        if law.family == wp.static(FAMILY_MILLARD):  # Millard's own shortest fibre; a fibre set shorter is raised there
            lm = law.shortest * law.lopt
            shortest = law.lce_ref - wp.sqrt(lm * lm - law.width * law.width)
            x = wp.min(x, shortest)
        elif x > shortest and x > s:
            x = wp.max(shortest, s)
        v = (x - s) / dt
    else:
        v = ce_velocity(law, e, lengthening, s, A)
    if rigid == 0:
        act_dot[world, first + n - 1] = v
    v_fibre = v  # heat models read the fibre's velocity v_M = v cos(alpha)
    if law.width > 0.0:
        v_fibre = v * _fibre_geometry(law.lce_ref - x, law.width)[1]
    act_dot[world, first + n - 2] = heat_rate(bp, law, e, x, v_fibre, A, u, stress, rigid)
    # The SE force as MuJoCo computes it: fixed gain on act (on act + dt act_dot with actearly), affine bias.
    s_force = s
    if early:
        s_force = s + dt * v  # (unused with a rigid tendon: its force is the slot's)
    frc = float(0.0)
    if nonlinear == 1:  # the force slot z: gain -F on z + dt act_dot[z] = P_T at the step's end, no bias
        z = act[world, first + n]
        if rigid == 0:
            stress = wp.max(_tendon_stress(law, e + x), 0.0)
        z_dot = (stress - z) / dt
        act_dot[world, first + n] = z_dot
        z_force = z
        if early:
            z_force = z + dt * z_dot
        frc = g[0] * z_force
    else:
        frc = g[0] * s_force + (bp[0] + bp[1] * L + bp[2] * actuator_velocity[world, i])
    fr = actuator_forcerange[world % actuator_forcerange.shape[0], i]
    actuator_force[world, i] = wp.clamp(frc, fr[0], fr[1])


# --- installing it on a MuJoCo Warp model ---------------------------------------------------------

def hill_actuators(model: mujoco.MjModel) -> np.ndarray:
    """The actuator ids of the Hill muscles of ``model`` (tagged, dyntype user, actdim 2 or 3), the
    ones the kernel serves (checked against their numerics by :func:`hill_mj.muscles`)."""
    table = muscles(model)
    return np.array([mu.actuator for mu in table], dtype=np.int32)


@dataclasses.dataclass
class _Callback:
    """MuJoCo Warp's ``act_dyn``: the previous callback (for other user actuators), then the Hill kernel."""

    hill: wp.array
    previous: Callable | None
    tendon: wp.array  # per entry of hill: 1 for a nonlinear tendon (its force slot), else 0

    def __call__(self, m, d) -> None:
        if self.previous is not None:
            self.previous(m, d)
        wp.launch(
            _hill_kernel,
            dim=(d.nworld, self.hill.shape[0]),
            inputs=[self.hill, self.tendon, m.opt.timestep, m.actuator_ctrladr, m.actuator_ctrllimited,
                    m.actuator_ctrlrange, int(m.opt.disableflags), m.actuator_actadr, m.actuator_actnum,
                    m.actuator_actearly, m.actuator_dynprm, m.actuator_gainprm, m.actuator_biasprm,
                    m.actuator_forcerange, d.act, d.ctrl, d.actuator_length, d.actuator_velocity],
            outputs=[d.act_dot, d.actuator_force],
        )


_installed: dict[int, tuple] = {}  # id(device model) -> (callback, original dyntypes)


def install(m_warp, model: mujoco.MjModel, *, workaround: bool | None = None) -> None:
    """Make the MuJoCo Warp model ``m_warp`` (``mujoco_warp.put_model(model)``) run hill_mj's update
    for every Hill muscle of ``model``, in every world. A callback already in
    ``m_warp.callback.act_dyn`` keeps running first (for other user-dyntype actuators).

    ``workaround``: relabel the Hill actuators' dyntype as integrator on the device copy (see the
    module docstring); default: for the MuJoCo Warp versions that need it
    (:func:`user_dyntype_integrated`). False leaves MuJoCo Warp as it is (the test of the upstream
    behaviour uses it).
    """
    if id(m_warp) in _installed:
        raise WarpModelError("hill_mj.engine.warp.install: hill_mj's update is already installed on this MuJoCo Warp model")
    ids = hill_actuators(model)
    if ids.size == 0:
        raise WarpModelError("hill_mj.engine.warp.install: the model has no Hill muscles (build them with hill_mj.add_muscle, "
                             "attach_muscle or convert_muscles)")
    if m_warp.nu != model.nu or m_warp.na != model.na:
        raise WarpModelError(f"hill_mj.engine.warp.install: the MuJoCo Warp model (nu {m_warp.nu}, na {m_warp.na}) is not a "
                             f"copy of this model (nu {model.nu}, na {model.na})")
    workaround = not user_dyntype_integrated() if workaround is None else bool(workaround)
    dyntypes = m_warp.actuator_dyntype.numpy()
    original = dyntypes.copy()
    if workaround:
        dyntypes[ids] = int(mujoco.mjtDyn.mjDYN_INTEGRATOR)
        m_warp.actuator_dyntype.assign(dyntypes)
    device = m_warp.actuator_dyntype.device
    nonlinear = np.array([mu.force_adr >= 0 for mu in muscles(model)], dtype=np.int32)
    callback = _Callback(wp.array(ids, dtype=int, device=device), m_warp.callback.act_dyn,
                         wp.array(nonlinear, dtype=int, device=device))
    m_warp.callback.act_dyn = callback
    _installed[id(m_warp)] = (callback, original)
    weakref.finalize(m_warp, _installed.pop, id(m_warp), None)


def uninstall(m_warp) -> None:
    """Undo :func:`install`: the previous ``act_dyn`` callback and the original dyntypes come back."""
    entry = _installed.get(id(m_warp))
    if entry is None or m_warp.callback.act_dyn is not entry[0]:
        raise WarpModelError("hill_mj.engine.warp.uninstall: hill_mj's update is not the act_dyn callback of this model")
    callback, original = _installed.pop(id(m_warp))
    m_warp.callback.act_dyn = callback.previous
    m_warp.actuator_dyntype.assign(original)


# --- putting a hill_mj model on the device ---------------------------------------------------------

_PARAMETER_FIELDS = ("actuator_dynprm", "actuator_gainprm", "actuator_biasprm")


def put_model(model: mujoco.MjModel, *, batch_sizes: dict[str, int] | None = None):
    """``mujoco_warp.put_model(model)``, also for a model carrying model-level plugin instances
    (hill_mj's marker): MuJoCo Warp keeps only geom plugins but sizes their arrays by ``nplugin``;
    here they are sized by the plugins it keeps. No Hill update is installed (see :func:`install`)."""
    geom_plugins = int(np.count_nonzero(model.geom_plugin != -1))
    if model.nplugin == geom_plugins:
        return mjw.put_model(model, batch_sizes=batch_sizes)
    original = _mjw_io._create_array

    def create_array(data, spec, sizes, batch_size=1):
        if getattr(spec, "shape", None) == ("nplugin",) and data is not None:
            sizes = {**sizes, "nplugin": len(data)}
        return original(data, spec, sizes, batch_size)

    _mjw_io._create_array = create_array
    try:
        m_warp = mjw.put_model(model, batch_sizes=batch_sizes)
    finally:
        _mjw_io._create_array = original
    m_warp.nplugin = len(m_warp.plugin)
    return m_warp


def put(model: mujoco.MjModel, *, nworld: int = 1, data: mujoco.MjData | None = None,
        per_world: bool = False, variants: Sequence[mujoco.MjModel] | None = None,
        nconmax: int | None = None, njmax: int | None = None):
    """``model`` (a compiled hill_mj model) on MuJoCo Warp with ``nworld`` worlds and hill_mj's
    update installed: returns ``(m_warp, d_warp)``, ready for ``mujoco_warp.step(m_warp, d_warp)``.

    Every world starts from the state in ``data`` (default: ``mujoco.MjData(model)``, the model's
    initial state, muscles at rest; ``data`` is copied, not changed). ``per_world``: give the Hill muscles' parameter
    slots one copy per world, to be set with :func:`set_muscle_parameters`; ``variants``: one model per
    world whose Hill muscles that world gets (implies ``per_world``). ``nconmax``, ``njmax``:
    as for ``mujoco_warp.put_data``. Excitations go in ``d_warp.ctrl`` (nworld x nu), as for MuJoCo.
    """
    if isinstance(nworld, bool) or not isinstance(nworld, (int, np.integer)) or nworld < 1:
        raise ValueError(f"hill_mj.engine.warp.put: nworld = {nworld!r} is not allowed: it must be a positive integer")
    if data is None:
        data = mujoco.MjData(model)
    if variants is not None:
        variants = list(variants)
        if len(variants) != nworld:
            raise ValueError(f"hill_mj.engine.warp.put: {len(variants)} variants for nworld = {nworld}: give one model per world")
        per_world = True
    batch = {name: int(nworld) for name in _PARAMETER_FIELDS} if per_world and nworld > 1 else None
    m_warp = put_model(model, batch_sizes=batch)
    d_warp = mjw.put_data(model, data, nworld=int(nworld), nconmax=nconmax, njmax=njmax)
    install(m_warp, model)
    if variants is not None:
        set_muscle_parameters(m_warp, model, range(nworld), variants)
    return m_warp, d_warp


def set_muscle_parameters(m_warp, model: mujoco.MjModel, world: int | Sequence[int],
                          variant: mujoco.MjModel | Sequence[mujoco.MjModel]) -> None:
    """Give world ``world`` of ``m_warp`` (put with ``per_world=True``) the Hill muscles of
    ``variant``: a model with the same structure as ``model`` whose Hill muscles have other
    parameters (e.g. the same MJCF converted with another fibre preset or tendon strain). Their
    parameter slots are copied, MuJoCo's SE force and the Hill update alike. A sequence of worlds
    takes a sequence of variants, one each. The worlds' state is not changed: set their act to each
    variant's rest state yourself if it differs (e.g. from ``mujoco.MjData(variant)``)."""
    worlds = [world] if isinstance(world, (int, np.integer)) else list(world)
    variants = [variant] if isinstance(variant, mujoco.MjModel) else list(variant)
    if len(worlds) != len(variants):
        raise ValueError(f"hill_mj.engine.warp.set_muscle_parameters: {len(worlds)} worlds but {len(variants)} variants")
    ids = hill_actuators(model)
    for v in variants:
        if not np.array_equal(hill_actuators(v), ids) or v.nu != model.nu or v.na != model.na:
            raise WarpModelError("hill_mj.engine.warp.set_muscle_parameters: every variant must have the same actuators "
                                 "and Hill muscles as model")
    for name in _PARAMETER_FIELDS:
        field = getattr(m_warp, name)
        bad = [w for w in worlds if not (isinstance(w, (int, np.integer)) and 0 <= w < field.shape[0])]
        if bad:
            hint = "; put the model with per_world=True" if field.shape[0] == 1 else ""
            raise ValueError(f"hill_mj.engine.warp.set_muscle_parameters: world = {bad[0]!r} is not allowed: the model has "
                             f"{field.shape[0]} copies of {name} (worlds 0 to {field.shape[0] - 1}){hint}")
        values = field.numpy()
        for w, v in zip(worlds, variants):
            values[w, ids] = getattr(v, name)[ids]
        field.assign(values)


# --- reading each world's muscles -----------------------------------------------------------------

def _table(model: mujoco.MjModel):
    table = muscles(model)
    if not table:
        raise WarpModelError("the model has no Hill muscles")
    return table


def forces_N(model: mujoco.MjModel, d_warp) -> np.ndarray:
    """Muscle (tendon) forces, N, nworld x muscles (in the order of :func:`hill_mj.muscles`)."""
    table = _table(model)
    return -d_warp.actuator_force.numpy()[:, [mu.actuator for mu in table]].astype(float)


def activations(model: mujoco.MjModel, d_warp) -> np.ndarray:
    """Activations A in [0, 1], nworld x muscles (1 for a muscle without activation dynamics, the
    clipped ctrl for one whose activation follows its excitation)."""
    table = _table(model)
    act = d_warp.act.numpy()
    ctrl = d_warp.ctrl.numpy()
    return np.stack([act[:, mu.activation_adr].astype(float) if mu.activation_adr >= 0
                     else np.clip(np.clip(ctrl[:, mu.ctrl_adr].astype(float), *(mu.ctrl_range or (-np.inf, np.inf))), 0.0, 1.0)
                     if mu.follows_excitation
                     else np.ones(act.shape[0]) for mu in table], axis=1)


def ce_lengths_L0(model: mujoco.MjModel, d_warp) -> np.ndarray:
    """CE lengths along the tendon (the fibre lengths without pennation), L0 of each muscle, nworld x muscles."""
    table = _table(model)
    act = d_warp.act.numpy()
    return np.stack([mu.ce_length_ref_L0 - act[:, mu.ce_adr].astype(float) for mu in table], axis=1)


def ce_lengths_m(model: mujoco.MjModel, d_warp) -> np.ndarray:
    """CE lengths along the tendon (the fibre lengths without pennation), m, nworld x muscles."""
    table = _table(model)
    return ce_lengths_L0(model, d_warp) * np.array([mu.length_scale_m for mu in table])


def heat_J(model: mujoco.MjModel, d_warp) -> np.ndarray:
    """Heat produced since reset, J, nworld x muscles."""
    table = _table(model)
    act = d_warp.act.numpy()
    return np.stack([act[:, mu.heat_adr].astype(float) * mu.force_scale_N * mu.length_scale_m for mu in table], axis=1)
