"""The Hill callback: one stateless function serving every Hill muscle of every model.

A Hill muscle is one MuJoCo actuator with dyntype "user" (:mod:`hill_mj.engine.model`), so MuJoCo asks
``mjcb_act_dyn(m, d, i)`` for its ``act_dot`` each time it evaluates the dynamics (once per Euler
step, four times per RK4 step, and from ``mj_forward``). :func:`act_dyn` reads the muscle's MTU
length L (``d.actuator_length``, metres, times 1/X), its state ``act = [(A,) H, s]`` and its
excitation u (``d.ctrl``), and writes

    dA/dt = (u - A) / tau(u, A)                  MuJoCo's muscle activation dynamics, or De Groote's (if any)
    dH/dt = max(A (h + c v_ce), 0)               (Hill 1938: h = k, c = a; or the muscle's heat model)
    ds/dt = v_ce = b (q P0 - P) / (a + P),       P = max(alpha (L - L_ref + s), 0)

where q = A f_L(Lce) is the CE's force capacity (f_L = 1 without a force–length relation). A
pennated fibre (:mod:`hill_mj.physics.pennation`) has s the shortening of its projection on the tendon and
ds/dt = v_M / cos(alpha); its heat reads the fibre velocity v_M.
MuJoCo then integrates ``act`` and applies the SE force -P itself. A muscle with a nonlinear tendon
(``tendon_curve``, :data:`hill_mj.engine.model.TENDON_CURVES`) has P = P_T(L - L_ref + s), De Groote's curve, in
the velocity law, and a force slot z last in act, with dz/dt = (P_T(e + x) - z)/dt (x the backward-Euler
CE state) so that MuJoCo's force -F z, taken at the step's end (actearly), is P_T there. Nothing about the muscle is
kept in Python: the parameters come from the model and the state from ``d``, so the callback may
be called any number of times per step, from any of MuJoCo's entry points.

What *is* cached, per ``MjData``, is how to reach its arrays and each Hill actuator's constants as
plain floats, because building them costs more than the update. The cache entry is dropped when
the ``MjData`` is garbage collected; call :func:`forget` after editing a model's Hill parameters.

The formulas are those of :func:`hill_mj.physics.hill.ce_velocity` and :mod:`hill_mj.physics.energetics`, written
out inline because a function call costs as much as the arithmetic; the tests check that they
agree, and that the compiled kernel (:mod:`hill_mj.engine.fast`, the default engine) gives the same bits.

``mjcb_act_dyn`` is a single global slot. :func:`install` keeps whatever callback was there and
hands it every user-dyntype actuator that is not a Hill muscle; :func:`uninstall` puts it back.
hill_mj leaves ``mjcb_control`` to you.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import weakref
from typing import Callable, Iterator

import mujoco

from hill_mj.physics.curves import (DEGROOTE_ACTIVE_FL, DEGROOTE_C1, DEGROOTE_C2, DEGROOTE_C3, DEGROOTE_D1, DEGROOTE_D2,
                            DEGROOTE_D3, DEGROOTE_D4, DEGROOTE_KPE, DEGROOTE_MIN_FIBER_LENGTH,
                            MUJOCO_FIBER_DAMPING, THELEN_SPEED_LIMIT, degroote_velocity_scaled,
                            thelen_velocity_scaled)
from hill_mj.physics import bezier
from hill_mj.engine import plugin
from hill_mj.physics.curves import (MILLARD_FL_MIN_ACTIVE, MILLARD_FV_NEAR_C, MILLARD_FV_NEAR_E, MILLARD_SPEED_LIMIT,
                            millard_active_knots, millard_curviness, millard_passive_knots, millard_segment,
                            millard_tendon_knots, millard_velocity_knots, MILLARD_FL_CURVINESS, MILLARD_FP_CURVINESS,
                            MILLARD_FT_CURVINESS, MILLARD_FV_CURVINESS_C, MILLARD_FV_CURVINESS_E)
from hill_mj.physics.pennation import PENNATION_COT_MAX, fibre_geometry as _fibre_geometry, fibre_width
from hill_mj.engine.model import TENDON_MILLARD, TENDON_RIGID, TENDON_THELEN, clamp_excitation, ctrl_clamp_range, tendon_slots
from hill_mj.engine.model import FAMILY_MILLARD
from hill_mj.engine.model import ACTIVATION_EXACT, ACTIVATION_EXCITATION, FAMILY_DEGROOTE, FAMILY_HILL, FAMILY_MUJOCO, FAMILY_THELEN, HEAT_BHARGAVA, HEAT_LINEAR, HEAT_UMBERGER, HEAT_VELOCITY_DEPENDENT, muscles

__all__ = ["act_dyn", "update", "umberger_heat", "bhargava_heat", "fibre_state", "install", "uninstall", "installed", "is_installed", "engine", "forget",
           "ENGINES", "DEFAULT_ENGINE"]

# Cache: id(MjData) -> one row per actuator: None, or a Hill muscle's views and constants (see _build).
_cache: dict[int, tuple] = {}

#: For MuJoCo's curves the backward-Euler solve is the secant method on h(x) = G(x) - x; it takes a
#: secant root unchecked where the last try's |h| is below SECANT_TRUST of the one before and below
#: SECANT_TRUST_L0 (the secant's error is then a few per cent of that |h|, within X_TOL_L0), and falls
#: back to the bracketed search after SECANT_STEPS more evaluations of G or where G does not contract.
SECANT_TRUST = 0.02
#: Where holding the length factors at the step's start changes the force balance by less than this,
#: in F0, the closed-form root is taken as it is (its SE stress is then within this many P0 of the
#: exact backward-Euler root's): slow or relaxed fibres, most of a model's muscles at most steps.
FROZEN_FORCE_TOL = 1e-4
SECANT_TRUST_L0 = 1e-6
SECANT_STEPS = 6
#: The backward-Euler solve stops when its estimate of the CE shortening x moves by less than this,
#: L0 (an error in the tendon stress of alpha times it: 2e-8 P0 for a tendon stretched 0.1 % of its
#: slack length at P0, 5e-10 P0 at the default 4 %), or the residual x - s - dt v(x) is below it; it never takes more than
#: MAX_ITERATIONS evaluations. (The residual alone cannot serve: with a stiff tendon r'(x) is 1e4-1e5,
#: so rounding leaves residuals near 1e-12 at the root.)
X_TOL_L0 = 1e-11
MAX_ITERATIONS = 60


def _build(m: mujoco.MjModel, d: mujoco.MjData) -> list:
    """Cache for ``d``: one row per actuator, None or a Hill muscle's views of ``d``'s arrays and
    its constants, read from its parameter slots, where the compiled kernel reads them too (see
    :mod:`hill_mj.engine.model`). A row is (what the rig's plain muscle needs, the rest)."""
    table = muscles(m)  # finds the muscles and checks that their records agree
    # memoryviews index to plain Python floats, faster than numpy scalars.
    length, act, ctrl, dot, velocity = (memoryview(x) for x in (d.actuator_length, d.act, d.ctrl, d.act_dot,
                                                                d.actuator_velocity))
    rows: list = [None] * m.nu
    for mu in table:
        i = mu.actuator
        _, P0, a, b, alpha, l_ref, lce_ref, inv_x, shape, lopt = (float(x) for x in m.actuator_dynprm[i])
        _, ecc, vcap, tau_act, tau_deact, tau_y, family, fpmax, lmin, lmax = (float(x) for x in m.actuator_gainprm[i])
        h, c, code, x1, x2, x3 = (float(x) for x in m.actuator_biasprm[i, 3:9])
        if code == HEAT_UMBERGER:
            heat = umberger_constants(h, x1, x2, x3, lopt, b * P0 / a)
        elif code == HEAT_BHARGAVA:
            heat = bhargava_constants(h, c, x1, x3, lopt, P0)
        else:
            heat = None if code == HEAT_LINEAR else _nonlinear_heat(code, h, c, x1, x2, x3, lopt, b * P0 / a)
        implicit = bool(m.actuator_actearly[i])
        exact_activation = float(m.actuator_biasprm[i, 9])  # ACTIVATION_EXACT, or ACTIVATION_EXCITATION: A = u
        smoothing = tau_y if family == FAMILY_MUJOCO else 0.0  # gainprm[5]: the activation's smoothing width
        plain = (mu.activation is None and not mu.follows_excitation and shape == 0.0 and ecc == 0.0 and heat is None and family == FAMILY_HILL
                 and fpmax == 0.0 and not implicit)
        law = velocity_law(m.actuator_dynprm[i], m.actuator_gainprm[i], tendon_slots(m, i))
        rows[i] = ((plain, length, act, dot, mu.ce_adr, mu.heat_adr, alpha, l_ref, inv_x, P0, a, b, h, c),
                   (ctrl, velocity, mu.activation_adr, tau_act, tau_deact, smoothing, heat, implicit, exact_activation,
                    mu.force_adr, mu.ctrl_adr, law))
    _cache[id(d)] = rows
    # Dropped when d dies, before its id can be reused by another MjData.
    weakref.finalize(d, forget_id, id(d))
    return rows


def excitation(m: mujoco.MjModel, ctrl, i: int, adr: int) -> float:
    """Actuator i's excitation as MuJoCo's own muscle sees it (mj_fwdActuation, mju_muscleDynamics): ctrl[adr]
    clamped to the actuator's ctrlrange where it is ctrllimited (unless mjDSBL_CLAMPCTRL, read at each call),
    then to [0, 1] (hill_mj.engine.model.clamp_excitation)."""
    return clamp_excitation(ctrl[adr], ctrl_clamp_range(m, i))


def forget_id(key: int) -> None:
    _cache.pop(key, None)


def act_dyn(m: mujoco.MjModel, d: mujoco.MjData, i: int, _cache: dict = _cache, _id: Callable = id) -> float:
    """``mjcb_act_dyn`` for Hill muscles: write actuator ``i``'s act_dot if it is a Hill muscle.

    :func:`install` makes MuJoCo call it; call it yourself from your own ``mjcb_act_dyn`` if you
    prefer to manage the slot. Returns 1.0 for a Hill muscle (MuJoCo ignores the value for its
    actdim > 1) and 0.0 for any other actuator (what MuJoCo takes as act_dot of a one-dimensional
    user actuator, as if there were no callback), so the value also says whether it was one.
    """
    try:
        row = _cache[_id(d)][i]
    except KeyError:
        row = _build(m, d)[i]
    if row is None:
        return 0.0
    plain, length, act, dot, j_ce, j_heat, alpha, l_ref, inv_x, P0, a, b, h, c = row[0]
    s = act[j_ce]
    if plain:  # maximal activation, Hill's heat, explicit, no force-length, passive or lengthening branch: the rig
        P = alpha * (length[i] * inv_x - l_ref + s)
        if P < 0.0:
            P = 0.0
        v = b * (P0 - P) / (a + P)
        dot[j_ce] = v
        rate = h + c * v
        dot[j_heat] = rate if rate > 0.0 else 0.0  # no heat is absorbed
        return 1.0
    ctrl, velocity, j_act, tau_act, tau_deact, smoothing, heat, implicit, exact_activation, j_force, j_ctrl, law = row[1]
    A = u = 1.0
    dt = m.opt.timestep
    if j_act >= 0:  # MuJoCo's muscle activation dynamics (mju_muscleDynamics, no smoothing)
        u = excitation(m, ctrl, i, j_ctrl)
        a_raw = act[j_act]
        A = 0.0 if a_raw < 0.0 else (1.0 if a_raw > 1.0 else a_raw)
        du = u - a_raw
        if exact_activation < 0.0:  # De Groote's law (biasprm[9] = -b), its log-RK4 step
            dot[j_act] = (degroote_activation_after(u, a_raw, tau_act, tau_deact, -exact_activation, dt) - a_raw) / dt
        else:
            if smoothing > 0.0:  # MuJoCo's smooth switch: tau_d + (tau_a - tau_d) sigmoid(du / w + 1/2)
                tau_d = tau_deact / (0.5 + 1.5 * A)
                z = du / smoothing + 0.5
                z = 0.0 if z <= 0.0 else (1.0 if z >= 1.0 else z * z * z * (3.0 * z * (2.0 * z - 5.0) + 10.0))
                tau = tau_d + (tau_act * (0.5 + 1.5 * A) - tau_d) * z
            else:
                tau = tau_act * (0.5 + 1.5 * A) if du > 0.0 else tau_deact / (0.5 + 1.5 * A)
            da = du / (tau if tau > 1e-15 else 1e-15)
            if exact_activation == ACTIVATION_EXACT and 0.0 <= a_raw <= 1.0:  # the ODE's own solution over the step
                da = (activation_after(u, a_raw, tau_act, tau_deact, dt) - a_raw) / dt
            dot[j_act] = da
    elif exact_activation == ACTIVATION_EXCITATION:  # no activation dynamics: A = u
        A = u = excitation(m, ctrl, i, j_ctrl)
    e = length[i] * inv_x - l_ref  # MTU length beyond L_ref, L0: the SE stretch is e + s
    lengthening = velocity[i] * inv_x
    stress = None  # the tendon's stress where the SE stretch does not give it (a rigid tendon)
    if law[24] == TENDON_RIGID:  # the fibre where the MTU puts it (SE stretch 0), moving with the MTU
        x = -e
        dot[j_ce] = (x - s) / dt
        stress = rigid_stress(law, e, lengthening, A)
        dot[j_force] = (stress - act[j_force]) / dt
        v = -lengthening
    else:
        if implicit:
            x = stop_at_shortest(law, s, solve_backward_euler(law, e, lengthening, s, A, dt))
            v = (x - s) / dt
        else:
            x = s
            v = ce_velocity(law, e, lengthening, s, A)
        dot[j_ce] = v
        if j_force >= 0:  # the force slot: MuJoCo's force (from act + dt act_dot, actearly) is P_T at the step's end
            dot[j_force] = (tendon_stress(law, e + x) - act[j_force]) / dt
    width = law[23]
    if width > 0.0:  # heat models read the fibre's velocity v_M = v cos(alpha), not its projection's
        v = v * _fibre_geometry(law[5] - x, width)[1]
    if heat is None:
        rate = A * (h + c * v)
    elif type(heat) is tuple:  # Umberger 2003 at the state the velocity belongs to (x: the step's end if implicit)
        rate = umberger_heat(heat, v, A, u, *fibre_state(law, e, x, stress))
    elif type(heat) is BhargavaConstants:  # Bhargava 2004, at that state too
        length, fl, stress = fibre_state(law, e, x, stress)
        rate = bhargava_heat(heat, v, A, u, length, fl, stress, passive_stress(law, x, length))
    else:
        rate = heat(v, A)
    dot[j_heat] = rate if rate > 0.0 else 0.0  # no heat is absorbed
    return 1.0


def velocity_law(dynprm, gainprm, tendon: tuple = (0.0, 0.0, 0.0)) -> tuple:
    """The constants of a Hill actuator's velocity law (what :func:`ce_velocity` and
    :func:`solve_backward_euler` read), from its dynprm and gainprm (:mod:`hill_mj.engine.model`), and last
    its tendon's (code, Lse0, kT) (:func:`hill_mj.engine.model.tendon_slots`; (0, 0, 0): linear, alpha)."""
    _, P0, a, b, alpha, _, lce_ref, _, shape, lopt = (float(x) for x in dynprm[:10])
    _, ecc, vcap, _, _, tau_y, family, fpmax, lmin, lmax = (float(x) for x in gainprm[:10])
    width = law_width(family, shape, vcap, lopt)
    if family == FAMILY_THELEN:  # gainprm[2] holds the pennation angle; the cap is THELEN_SPEED_LIMIT vmax
        vcap = THELEN_SPEED_LIMIT * (b * P0 / a)
    law = (family, P0, a, b, alpha, lce_ref, lopt, shape, ecc, vcap, tau_y, fpmax, lmin, lmax,
           *curve_constants(P0, a, b, lopt, lmin, lmax, tau_y if family == FAMILY_THELEN else ecc, family, fpmax, ecc),
           width, float(tendon[0]), float(tendon[1]), float(tendon[2]))
    if family == FAMILY_MILLARD or float(tendon[0]) == TENDON_MILLARD:
        return law + (millard_constants(law),)
    return law


def millard_constants(law: tuple) -> tuple:
    """What the millard2012 family's law needs beyond the slots, built from them once (the C kernel builds
    the same per call, ``millard_build``): (damped, the active force-length knots, the force-velocity knots
    (damped: slopes 0 at vmax; undamped: the ForceVelocityInverseCurve's, 0.5 x those near vmax), the
    passive knots, the tendon knots (None without Millard's tendon), the shortest fibre length OpenSim lets
    shorten, Lopt: max(min_norm_active_fiber_length, the pennation bound h / sin(acos 0.1) / Lopt))."""
    family, lopt, ecc, fpmax, lmin, lmax, width, tendon, kT = (law[0], law[6], law[8], law[11], law[12], law[13],
                                                                law[23], law[24], law[26])
    tendon_knots = millard_tendon_knots(kT) if tendon == TENDON_MILLARD else None
    if family != FAMILY_MILLARD:
        return (True, None, None, None, tendon_knots, 0.0)
    damped = lmin > 0.0
    fv = (millard_velocity_knots(ecc) if damped or tendon == TENDON_RIGID else  # a rigid tendon's: the forward curve
          millard_velocity_knots(ecc, 0.5 * MILLARD_FV_NEAR_C, 0.5 * MILLARD_FV_NEAR_E))
    shortest = MILLARD_FL_MIN_ACTIVE
    if width > 0.0:
        pennated = _fibre_geometry(0.0, width)[0] / lopt  # the fibre at the angle's bound
        shortest = pennated if pennated > shortest else shortest
    # (a rigid tendon's active curve has minimum_value 0 in OpenSim 4.6 undamped too: measured, tests/test_rigid.py)
    return (damped, millard_active_knots(lmax, damped or tendon == TENDON_RIGID), fv, millard_passive_knots(fpmax),
            tendon_knots, shortest)


#: The scaled curvinesses (bezier.corner's c) of Millard's curves: OpenSim's 0.1 + 0.8 × curviness.
_C_FL = millard_curviness(MILLARD_FL_CURVINESS)
_C_FV_C, _C_FV_E = millard_curviness(MILLARD_FV_CURVINESS_C), millard_curviness(MILLARD_FV_CURVINESS_E)
_C_FP, _C_FT = millard_curviness(MILLARD_FP_CURVINESS), millard_curviness(MILLARD_FT_CURVINESS)


def _millard_value(knots: tuple, c: float, x: float) -> float:
    """A Millard curve with every segment at curviness c (all but the force-velocity curve) at x: the
    segment holding x (bezier.segment_index, as OpenSim's calcIndex), its u (bezier.root), y(u); its end
    tangents beyond the knots. One scalar evaluation, the C kernel's millard_value."""
    n = len(knots) - 1
    if x < knots[0][0]:
        x0, y0, k0 = knots[0]
        return y0 + k0 * (x - x0)
    i = 0
    while i < n and not x < knots[i + 1][0]:
        i += 1
    if i == n and not x == knots[n][0]:
        x1, y1, k1 = knots[n]
        return y1 + k1 * (x - x1)
    if i == n:
        i = n - 1
    seg = millard_segment(knots, i, c)
    return bezier.value(seg[4], seg[5], seg[6], seg[7], bezier.root(seg, 1.0, 0.0, x))


def _millard_velocity(f: float, q: float, beta: float, fv: tuple) -> float:
    """The damped model's normalised lengthening velocity V with q FV(V) + beta V = f (q >= 0, beta > 0):
    Millard et al. 2013's eq. 8, which OpenSim solves by Newton's method from the inverse curve's guess.
    The left side rises with V; at the knots it is known exactly, so the segment holding the root is found
    from their signs and the root solved along it in the Bézier parameter u (bezier.root with a = beta,
    b = q: no nested solve for FV); beyond V = -1 FV = 0 (V = f/beta), beyond V = 1 FV = fmaxE."""
    if q * fv[0][1] + beta * fv[0][0] - f >= 0.0:
        return (f - q * fv[0][1]) / beta
    if q * fv[4][1] + beta * fv[4][0] - f <= 0.0:
        return (f - q * fv[4][1]) / beta
    i = 0
    while i < 3 and q * fv[i + 1][1] + beta * fv[i + 1][0] - f < 0.0:
        i += 1
    seg = millard_segment(fv, i, _C_FV_C if i < 2 else _C_FV_E)
    return bezier.value(seg[0], seg[1], seg[2], seg[3], bezier.root(seg, beta, q, f))


def _millard_inverse_velocity(fv_value: float, fv: tuple) -> float:
    """The undamped model's V = ForceVelocityInverseCurve(fv) (Millard et al. 2013, eq. 6), ``fv`` the
    inverse curve's knots in (V, FV, slope) form: the segment whose FV range holds the value, V = x(u) at
    y(u) = fv; beyond FV = 0 and fmaxE the inverse's end tangents, slopes 1/(0.5 near slope)."""
    if fv_value < fv[0][1]:
        return fv[0][0] + (fv_value - fv[0][1]) / fv[0][2]
    if not fv_value < fv[4][1]:
        return fv[4][0] + (fv_value - fv[4][1]) / fv[4][2]
    i = 0
    while i < 3 and not fv_value < fv[i + 1][1]:
        i += 1
    seg = millard_segment(fv, i, _C_FV_C if i < 2 else _C_FV_E)
    return bezier.value(seg[0], seg[1], seg[2], seg[3], bezier.root(seg, 0.0, 1.0, fv_value))


#: exp(3), Thelen's tendon toe constant, as a double (the C kernel has the same literal).
THELEN_E3 = 20.085536923187668
#: Largest exponent of De Groote's tendon curve that is evaluated; beyond it the stress is taken as
#: infinite (as the C kernel's exp overflows to), where Python's math.exp would raise.
TENDON_EXPONENT_MAX = 700.0


def tendon_stress(law: tuple, stretch: float) -> float:
    """The SE stress, mN/mm², at SE stretch ``stretch`` = Lse - Lse0 (L0), tension only: alpha stretch
    for the linear tendon, P0 (c1 exp(kT (lT - c2)) - c3), lT = 1 + stretch / Lse0, for De Groote's
    (hill_mj.physics.curves.degroote_tendon_force), Thelen's toe and line at the strain e = stretch / Lse0
    (hill_mj.physics.curves.thelen_tendon_force: e_toe = 99 e_T E3 / (166 E3 - 67), E3 = exp(3))."""
    P = _tendon_stress(law, stretch)
    return P if P > 0.0 else 0.0


def _tendon_stress(law: tuple, stretch: float) -> float:
    """:func:`tendon_stress` before its tension-only clip (``_kernel.c``'s tendon_stress), which
    :func:`ce_velocity` and :func:`fibre_state` apply as ``if P < 0: P = 0``."""
    if law[24] == TENDON_MILLARD:  # Millard's toe and line (hill_mj.physics.curves.millard_tendon_force)
        return law[1] * _millard_value(law[27][4], _C_FT, 1.0 + stretch / law[25])
    if law[24] == TENDON_THELEN:
        strain, e_T = stretch / law[25], law[26]
        e_toe = 99.0 * e_T * THELEN_E3 / (166.0 * THELEN_E3 - 67.0)
        if strain > e_toe:
            return law[1] * (0.67 / (e_T - e_toe) * (strain - e_toe) + 0.33)
        if strain > 0.0:
            return law[1] * (0.33 / (THELEN_E3 - 1.0) * math.expm1(3.0 * strain / e_toe))
        return 0.0
    if law[24] != 0.0:
        z = law[26] * ((1.0 + stretch / law[25]) - DEGROOTE_C2)
        return law[1] * (DEGROOTE_C1 * math.exp(z) - DEGROOTE_C3) if z < TENDON_EXPONENT_MAX else math.inf
    return law[4] * stretch


def _fibre_length(projected: float, width: float, inv_lopt: float) -> tuple[float, float]:
    """(l = l_M / Lopt, cos(alpha)) of the fibre whose projection on the tendon is ``projected``, L0
    (``_kernel.c``'s fibre_length): pennated (width h > 0) the fibre's own length and angle
    (:func:`hill_mj.physics.pennation.fibre_geometry`), else the projection and cos = 1, by which the
    callers' P / cos and v / cos leave the unpennated values exact."""
    if width > 0.0:
        lm, cos = _fibre_geometry(projected, width)
        return lm * inv_lopt, cos
    return projected * inv_lopt, 1.0


def shortest_projection(law: tuple) -> float:
    """The shortest fibre's length along the tendon, L0 (:func:`hill_mj.engine.equilibrium.shortest_fibre_projection_L0`
    has the rule and its sources): h cot(acos(0.1)), h the fibre's width (0 without pennation); Millard's own
    shortest fibre (:func:`millard_constants`) for the millard2012 family."""
    if law[0] == FAMILY_MILLARD:
        lm = law[27][5] * law[6]
        return math.sqrt(lm * lm - law[23] * law[23])
    return law[23] * PENNATION_COT_MAX


def rigid_stress(law: tuple, e: float, lengthening: float, A: float) -> float:
    """A rigid tendon's stress, mN/mm² (``tendon_curve="rigid"``, OpenSim's ``ignore_tendon_compliance``): the
    fibre's force along the tendon with its projection where the MTU puts it, lce_ref + e = L - Lse0 (L0),
    moving with the MTU (lengthening rate ``lengthening``, L0/s): P0 (q FV(V) + FP(l) + beta V) cos(alpha),
    l = l_M / Lopt, V = lengthening cos(alpha) / vmax the fibre's normalised lengthening velocity
    (:mod:`hill_mj.physics.pennation`: v_M = v_p cos(alpha); capped at the family's speed limit, v_cap, as its
    velocity law is, so that the health check's bound holds), q = A FL(l) (Thelen's and Millard's A at least
    their minimum_activation), FV the family's force-velocity curve (the inverse of its velocity law:
    hill_mj.physics.curves.degroote_force_velocity, thelen_force_velocity, millard_force_velocity,
    mujoco_force_velocity), beta its fiber_damping (0 for Thelen's); tension only, as the SE. An MTU no longer
    than the slack length plus the shortest fibre's projection (:func:`shortest_projection`) leaves the tendon
    slack: 0.

    For the mujoco family (no pennation, cos = 1) this is MuJoCo's own muscle on the fibre, exactly:
    P0 (A FL(l) FV(V) + fpmax FP(l)) with MuJoCo's FL, FV, FP (``mju_muscleGain``, ``mju_muscleBias``) and
    l = (L - Lse0)/Lopt + length_offset (the length the family's velocity law reads). Without the fibre damping
    (MUJOCO_FIBER_DAMPING) of the family's compliant update: there it makes the fibre's velocity defined where
    A FL = 0; a rigid fibre's velocity is the MTU's, so there is nothing to define, and without it the rigid muscle
    is MuJoCo's step for step (tests/test_convert_rigid.py). So it is the compliant update's limit as the strain
    goes to 0 with that damping left out (1e-4 F0 per vmax)."""
    (family, P0, a, b, alpha, lce_ref, lopt, shape, ecc, vcap, tau_y, fpmax, lmin, lmax,
     vmax, inv_lopt, inv_P0, fa, fc, i1, i3, y, inv_y, width) = law[:24]
    projected = lce_ref + e
    if projected <= shortest_projection(law):
        return 0.0
    xl, cos = _fibre_length(projected, width, inv_lopt)
    vm = lengthening * cos  # the fibre's lengthening rate, capped as every velocity law is (the health check's bound)
    V = (vcap if vm > vcap else (-vcap if vm < -vcap else vm)) / vmax
    if family == FAMILY_MILLARD:  # gainprm[5], [7:10]: minimum activation, e_P, beta, transition
        knots = law[27]
        Am = A if A > tau_y else tau_y
        f = (Am * _millard_value(knots[1], _C_FL, xl) * _millard_force_velocity(knots[2], V)
             + _millard_value(knots[3], _C_FP, xl) + lmin * V)
    elif family == FAMILY_MUJOCO:  # shape: the curves' length_offset; ecc: fvmax; y = fvmax - 1
        xl = xl + shape
        f = (A * _mujoco_force_length(xl, lmin, lmax, fa, fc, i1, i3) * _mujoco_force_velocity(V, ecc, y)
             + fpmax * _mujoco_passive(xl, fc, i3))
    elif family == FAMILY_THELEN:  # ecc, tau_y, lmax: Flen, t, minimum activation; i1, i3, y: 1/Af, k, t Flen
        Am = A if A > lmax else lmax
        xx = xl - 1.0
        f = (Am * math.exp(-xx * xx / shape) * _thelen_force_velocity(V, 0.25 + 0.75 * Am, i1, i3, ecc, y)
             + ((math.exp(fa * xx) - 1.0) * fc if xl > 1.0 else 0.0))
    else:  # degroote2016: lmax the fibre damping beta
        f = (A * _degroote_force_length(xl, i3) * (DEGROOTE_D1 * math.asinh(DEGROOTE_D2 * V + DEGROOTE_D3) + DEGROOTE_D4)
             + (math.exp(fa * (xl - 1.0)) - fc) * i1 + lmax * V)
    P = P0 * f * cos
    return P if P > 0.0 else 0.0


def _thelen_force_velocity(V: float, c: float, inv_af: float, k: float, flen: float, top: float) -> float:
    """hill_mj.physics.curves.thelen_force_velocity, one value, with the engines' constants (c = 0.25 + 0.75 a,
    1/Af, k = (2 + 2/Af)/(Flen - 1), Flen, top = t Flen): the inverse of :func:`_thelen_velocity`."""
    if V < -c:  # the tangent at FV = 0
        return (V + c) / (c * (1.0 + inv_af))
    if V <= 0.0:  # Hill's hyperbola, Af (c + V)/(c Af - V)
        return (c + V) / (c - V * inv_af)
    w = k * (flen - top)
    V_t = c * (top - 1.0) / w  # the velocity at FV = t Flen
    if V <= V_t:
        return (c + k * flen * V) / (c + k * V)
    return top + (V - V_t) / (c / w + c * (top - 1.0) / (w * (flen - top)))


def _millard_force_velocity(fv: tuple, V: float) -> float:
    """Millard's ForceVelocityCurve (hill_mj.physics.curves.millard_force_velocity), one value at V, its knots
    ``fv``: curviness MILLARD_FV_CURVINESS_C on the concentric segments, _E on the eccentric ones; beyond
    V = -1 and 1 its end tangents."""
    if V < fv[0][0]:
        return fv[0][1] + fv[0][2] * (V - fv[0][0])
    if not V < fv[4][0]:
        return fv[4][1] + fv[4][2] * (V - fv[4][0])
    i = 0
    while i < 3 and not V < fv[i + 1][0]:
        i += 1
    seg = millard_segment(fv, i, _C_FV_C if i < 2 else _C_FV_E)
    return bezier.value(seg[4], seg[5], seg[6], seg[7], bezier.root(seg, 1.0, 0.0, V))


def law_width(family: float, dynprm8: float, gainprm2: float, lopt: float) -> float:
    """The fibre thickness h = Lopt sin(alpha_opt), L0, that a velocity law carries last
    (:mod:`hill_mj.physics.pennation`): from the pennation angle in dynprm[8] for the degroote2016 family, in
    gainprm[2] for the thelen2003 family (whose velocity cap is THELEN_SPEED_LIMIT vmax, rebuilt by
    :func:`velocity_law`), else 0 (no pennation)."""
    if family in (FAMILY_DEGROOTE, FAMILY_MILLARD):
        return fibre_width(lopt, dynprm8)
    if family == FAMILY_THELEN:
        return fibre_width(lopt, gainprm2)
    return 0.0


def curve_constants(P0: float, a: float, b: float, lopt: float, lmin: float, lmax: float, fvmax: float,
                    family: float = FAMILY_MUJOCO, fpmax: float = 0.0, plateau: float = 0.0) -> tuple:
    """What the velocity law needs besides the slots, computed once: vmax = b P0 / a, 1/Lopt, 1/P0,
    the force-length curve's joints (lmin + 1)/2 and (1 + lmax)/2 with 2/(1 - lmin) and
    2/(lmax - 1) (the reciprocal half-widths of its pieces), and y = fvmax - 1 with 1/y (0 if y = 0:
    MuJoCo's curve is then flat for lengthening). The compiled kernel computes the same, per call.

    For the degroote2016 family (fpmax = e0, lmin = width scale w, lmax = damping beta) the four
    joint slots hold kPE/e0, the passive curve's offset exp(kPE (0.2 - 1)/e0), 1/(exp(kPE) - offset)
    and 1/w, and y, 1/y hold beta/|d2| and 0.

    For the thelen2003 family (a = Af P0, fvmax = fv_linear_extrap_threshold t, fpmax = e0,
    lmin = KshapePassive, lmax = minimum_activation) they hold KshapePassive/e0, 1/(exp(KshapePassive) - 1),
    1/Af = P0/a, k = (2 + 2/Af)/(Flen - 1) with Flen the plateau slot, t Flen and 0."""
    if family == FAMILY_MILLARD:  # its curves' knots come from millard_constants
        return (b * P0 / a, 1.0 / lopt, 1.0 / P0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if family == FAMILY_THELEN:
        inv_af = P0 / a
        return (b * P0 / a, 1.0 / lopt, 1.0 / P0, lmin / fpmax, 1.0 / math.expm1(lmin), inv_af,
                (2.0 + 2.0 * inv_af) / (plateau - 1.0), fvmax * plateau, 0.0)
    if family == FAMILY_DEGROOTE:
        offset = math.exp(DEGROOTE_KPE * (DEGROOTE_MIN_FIBER_LENGTH - 1.0) / fpmax)
        return (b * P0 / a, 1.0 / lopt, 1.0 / P0, DEGROOTE_KPE / fpmax, offset,
                1.0 / (math.exp(DEGROOTE_KPE) - offset), 1.0 / lmin, lmax / -DEGROOTE_D2, 0.0)
    y = fvmax - 1.0
    return (b * P0 / a, 1.0 / lopt, 1.0 / P0, 0.5 * (lmin + 1.0), 0.5 * (1.0 + lmax),
            2.0 / (1.0 - lmin) if lmin < 1.0 else 0.0, 2.0 / (lmax - 1.0) if lmax > 1.0 else 0.0,
            y, 1.0 / y if y > 0.0 else 0.0)


def ce_velocity(law: tuple, e: float, lengthening: float, x: float, A: float) -> float:
    """The CE shortening velocity, L0/s, of a muscle with constants ``law`` (see :func:`_build`) at
    CE shortening x (L0), MTU length beyond L_ref e (L0), MTU lengthening rate (L0/s) and
    activation A: the velocity law of its curve family (:mod:`hill_mj.physics.curves`). With pennation (the
    law's last constant, the fibre thickness h > 0) x is the shortening of the fibre's projection on
    the tendon and the velocity that projection's, v_M / cos(alpha) (:mod:`hill_mj.physics.pennation`)."""
    (family, P0, a, b, alpha, lce_ref, lopt, shape, ecc, vcap, tau_y, fpmax, lmin, lmax,
     vmax, inv_lopt, inv_P0, fa, fc, i1, i3, y, inv_y, width, tendon, lse, kT) = law[:27]
    P = _tendon_stress(law, e + x)
    if P < 0.0:
        P = 0.0
    if family == FAMILY_MILLARD:  # gainprm[5], [7:10]: minimum activation, e_P, beta, transition (hill_mj.engine.model)
        damped, fl_knots, fv_knots, fp_knots, _, shortest = law[27]
        xl, cos = _fibre_length(lce_ref - x, width, inv_lopt)  # the fibre's law at l_M, F_M = P / cos, v = v_M / cos
        Am = A if A > tau_y else tau_y  # OpenSim's clampActivation: [minimum_activation, 1]
        q = Am * _millard_value(fl_knots, _C_FL, xl)
        f = P / cos * inv_P0 - _millard_value(fp_knots, _C_FP, xl)
        V = _millard_velocity(f, q, lmin, fv_knots) if damped else _millard_inverse_velocity(f / q, fv_knots)
        if xl <= shortest and V <= 0.0:  # OpenSim's isFiberStateClamped: the shortest fibre stops shortening
            V = 0.0
        v = -V * vmax / cos
    elif family == FAMILY_MUJOCO:  # (shape holds the curves' length_offset)
        xl = (lce_ref - x) * inv_lopt + shape
        q = A * _mujoco_force_length(xl, lmin, lmax, fa, fc, i1, i3)
        f = P * inv_P0 - fpmax * _mujoco_passive(xl, fc, i3)
        v = -_mujoco_velocity(f, q, ecc, MUJOCO_FIBER_DAMPING, y, inv_y) * vmax
    elif family == FAMILY_DEGROOTE:  # fa, fc, i1, i3, y: kPE/e0, offset, 1/(e^kPE - offset), 1/w, beta/|d2|
        xl, cos = _fibre_length(lce_ref - x, width, inv_lopt)  # the fibre's law at l_M, F_M = P / cos, v = v_M / cos
        q = A * _degroote_force_length(xl, i3)
        f = P / cos * inv_P0 - (math.exp(fa * (xl - 1.0)) - fc) * i1
        v = -_degroote_velocity(f, q, y) * vmax / cos
    elif family == FAMILY_THELEN:  # ecc, tau_y, lmax: Flen, t, minimum activation; fa, fc, i1, i3, y: kPE/e0, 1/(e^kPE - 1), 1/Af, k, t Flen
        Am = A if A > lmax else lmax  # OpenSim's activation floor
        xl, cos = _fibre_length(lce_ref - x, width, inv_lopt)  # the fibre's law at l_M, F_M = P / cos, v = v_M / cos
        xx = xl - 1.0
        q = Am * math.exp(-xx * xx / shape)
        f = P / cos * inv_P0 - ((math.exp(fa * xx) - 1.0) * fc if xl > 1.0 else 0.0)
        v = -_thelen_velocity(f, q, 0.25 + 0.75 * Am, i1, i3, ecc, y) * vmax / cos
    else:
        q = A  # force capacity: activation times the force-length factor
        if shape > 0.0:
            xx = (lce_ref - x) / lopt - 1.0
            q = A * math.exp(-xx * xx / shape)
        if fpmax > 0.0:
            P = P - P0 * fpmax * _mujoco_passive((lce_ref - x) * inv_lopt, fc, i3)
        qP0 = q * P0
        if ecc > 0.0 and P > qP0:  # lengthening branch, towards the eccentric plateau ecc q P0
            floor = -(lengthening if lengthening > 0.0 else 0.0) - (P - qP0) / (alpha * tau_y)
            den = ecc * qP0 - P
            v = b * (ecc - 1.0) * qP0 / (a + qP0) * (qP0 - P) / den if den > 0.0 else floor
            if v < floor:  # the CE follows a lengthening MTU while its SE relaxes onto q P0
                v = floor
        elif P < 0.0:  # the passive element pulls harder than the SE: the CE recoils (hill_mj.physics.curves)
            ceiling = (-lengthening if lengthening < 0.0 else 0.0) - P / (alpha * tau_y)
            v = b * qP0 / a
            if v < ceiling:
                v = ceiling
        else:
            v = b * (qP0 - P) / (a + P)
    if vcap > 0.0:
        if v < -vcap:
            v = -vcap
        elif v > vcap:
            v = vcap
    return v


def stop_at_shortest(law: tuple, s: float, x: float) -> float:
    """The step's end state x, stopped where the fibre is at its shortest: a fibre shortening beyond
    Lce_ref - h cot(acos(0.1)) (its projection at the pennation bound; no length without pennation,
    :func:`hill_mj.engine.equilibrium.shortest_fibre_projection_L0`) stays there, as OpenSim's Thelen2003Muscle
    clamps its fibre at its minimum length, so that a slack MTU's active fibre does not shorten through
    nothing and pull its tendon taut; a millard2012 fibre stops at Millard's own shortest (min_norm_active_fiber_length
    Lopt or the pennation bound, :func:`millard_constants`), and a Millard fibre set shorter than that is
    raised to it by the step, as OpenSim's clampFiberLength does. Otherwise a step that lengthens the fibre is
    left alone."""
    if law[0] == FAMILY_MILLARD:  # OpenSim's Millard2012EquilibriumMuscle: its own shortest fibre (millard_constants)
        lm = law[27][5] * law[6]
        shortest = law[5] - math.sqrt(lm * lm - law[23] * law[23])
        return shortest if x > shortest else x  # a fibre set shorter is raised there (OpenSim's clampFiberLength)
    shortest = law[5] - law[23] * PENNATION_COT_MAX
    if x > shortest and x > s:
        return shortest if shortest > s else s
    return x


def solve_backward_euler(law: tuple, e: float, lengthening: float, s: float, A: float, dt: float) -> float:
    """The CE shortening x at the end of a step of ``dt`` from ``s``: the root of
    r(x) = x - s - dt v(x), v the velocity law (:func:`ce_velocity`) at the step's MTU length.

    So MuJoCo's Euler update s + dt act_dot with act_dot = (x - s)/dt is the backward-Euler
    (implicit) step of the fibre–tendon loop: stable at any dt, since the SE force it gives
    (MuJoCo computes it from act + dt act_dot, ``actearly``) is the one the CE's law balances.

    For MuJoCo's curves the root with the fibre's length-dependent factors (FL, FP) held at x is
    in closed form, G(x) (:func:`_mujoco_frozen_root`), and the root is the fixed point of G,
    which changes little over a step (|G'| of 0.01-0.1). G(xg), with xg the fibre moved with the
    MTU over the step (a rigid tendon's guess), is taken where holding the factors at xg changes
    the force balance by at most FROZEN_FORCE_TOL F0 (94 % of MyoTorso's muscle-steps under random
    excitation, against 44 % with the factors held at s); else secant steps on h(x) = G(x) - x, stopping where G's contraction bounds the
    SE stress error to FROZEN_FORCE_TOL / 10 P0 or the secant root is within X_TOL_L0 of the root;
    the bracketed search below where G does not contract. For Hill's, De Groote's and Thelen's curves (and where the tries
    do not settle it) the root is bracketed: where v falls with x (a stiffer SE pull slows the shortening), r rises, and the root
    lies between s (r = -dt v(s)) and the explicit Euler prediction s + dt v(s); otherwise between
    s -/+ dt v_cap, where v is bounded. The Illinois variant of regula falsi keeps the root
    bracketed and converges superlinearly on smooth laws and on their kinks alike.
    """
    if law[0] == FAMILY_MUJOCO:  # the secant method on h(x) = G(x) - x, G the closed-form root
        alpha, vmax, inv_P0 = law[4], law[14], law[16]
        frozen = (alpha * (e + s) * inv_P0, alpha * dt * vmax * inv_P0)
        _, _, _, _, _, lce_ref, _, offset, fvmax, vcap, _, fpmax, lmin, lmax, _, inv_lopt, _, fa, fc, i1, i3 = law[:21]
        # The first guess: the fibre moving with the MTU over the step (a rigid tendon's), capped as
        # the law is; the root's own fibre length when the tendon carries a steady force.
        shortening = -lengthening
        if vcap > 0.0:
            shortening = -vcap if shortening < -vcap else (vcap if shortening > vcap else shortening)
        xg = s + dt * shortening
        x0 = _mujoco_frozen_root(law, frozen, s, xg, A, dt)
        # The force error of holding FL, and FP on its tangent, at xg over the step, in F0 (FV <= fvmax):
        # where it is below FROZEN_FORCE_TOL, x0 meets the force balance within that (its SE stress
        # as close to the exact root's where the tendon is the stiffer; up to 10x further where the
        # fibre's force-length slope cancels much of the tendon's: tests/test_implicit.py).
        xs, x_0 = (lce_ref - xg) * inv_lopt + offset, (lce_ref - x0) * inv_lopt + offset
        dq = A * (_mujoco_force_length(x_0, lmin, lmax, fa, fc, i1, i3) - _mujoco_force_length(xs, lmin, lmax, fa, fc, i1, i3))
        dfp = fpmax * (_mujoco_passive(x_0, fc, i3) - _mujoco_passive(xs, fc, i3)
                       - _mujoco_passive_slope(xs, fc, i3) * (x_0 - xs))
        if (dq if dq > 0.0 else -dq) * fvmax + (dfp if dfp > 0.0 else -dfp) <= FROZEN_FORCE_TOL:
            return x0
        x1 = _mujoco_frozen_root(law, frozen, s, x0, A, dt)
        stiffness_P0 = law[4] / law[1]  # alpha / P0: the SE stress per L0, in P0
        xa, ha, xb, hb = xg, x0 - xg, x0, x1 - x0  # h(x) = G(x) - x at two points
        for _ in range(SECANT_STEPS):
            a_a, a_b = (ha if ha > 0.0 else -ha), (hb if hb > 0.0 else -hb)
            if a_b <= X_TOL_L0:
                return xb + hb
            if not 2.0 * a_b < a_a:  # G does not contract here: the bracketed search
                break
            if 10.0 * stiffness_P0 * a_b * a_b <= FROZEN_FORCE_TOL * (a_a - a_b):
                # G(xb) is within a_b^2 / (a_a - a_b) of the root (G contracts by a_b / a_a), whose SE
                # stress is then within FROZEN_FORCE_TOL P0
                return xb + hb
            xc = xb - hb * (xb - xa) / (hb - ha)  # the secant root
            if a_b < SECANT_TRUST * a_a and a_b <= SECANT_TRUST_L0:
                return xc  # G contracts so strongly that the secant root is as close as X_TOL_L0
            xa, ha, xb, hb = xb, hb, xc, _mujoco_frozen_root(law, frozen, s, xc, A, dt) - xc
    v0 = ce_velocity(law, e, lengthening, s, A)
    if v0 == 0.0:
        return s
    lo, f_lo = s, -dt * v0
    hi = s + dt * v0
    f_hi = hi - s - dt * ce_velocity(law, e, lengthening, hi, A)
    if f_hi == 0.0:
        return hi
    if (f_hi > 0.0) == (f_lo > 0.0):  # v does not fall with x here: the bracket v_cap gives
        vcap = law[9]
        span = dt * (vcap if vcap > 0.0 else abs(v0))
        lo, hi = s - span, s + span
        f_lo = lo - s - dt * ce_velocity(law, e, lengthening, lo, A)
        f_hi = hi - s - dt * ce_velocity(law, e, lengthening, hi, A)
        if (f_hi > 0.0) == (f_lo > 0.0):  # no sign change (only with v beyond its cap): keep Euler's
            return s + dt * v0
    return _illinois(law, e, lengthening, s, A, dt, lo, f_lo, hi, f_hi)


def _illinois(law: tuple, e: float, lengthening: float, s: float, A: float, dt: float, lo: float, f_lo: float,
              hi: float, f_hi: float) -> float:
    """The root of r(x) = x - s - dt v(x) between lo and hi (r(lo), r(hi) of opposite signs)."""
    x = hi
    for _ in range(MAX_ITERATIONS):
        x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        f_x = x - s - dt * ce_velocity(law, e, lengthening, x, A)
        change = x - hi
        if (f_x if f_x > 0.0 else -f_x) <= X_TOL_L0 or (change if change > 0.0 else -change) <= X_TOL_L0:
            break
        if (f_x > 0.0) != (f_hi > 0.0):  # the root lies between x and hi
            lo, f_lo = hi, f_hi
        else:
            f_lo = 0.5 * f_lo  # Illinois: halve the stale end's residual
        hi, f_hi = x, f_x
    return x


def _mujoco_frozen_root(law: tuple, frozen: tuple, s: float, x_lengths: float, A: float, dt: float) -> float:
    """G(x_lengths): the backward-Euler root for MuJoCo's curves with FL taken at CE shortening
    ``x_lengths`` and FP on its tangent there. With v = -V vmax, x = s + dt v, the SE stress
    P = P_s - k P0 V (``frozen`` = (P_s/P0, k), P_s = alpha (e + s), k = alpha dt vmax / P0) and
    FP = rest + S V, the force balance q FV(V) + beta V = P/P0 - FP becomes
    q FV(V) + (beta + k + S) V = P_s/P0 - rest: :func:`hill_mj.physics.curves.mujoco_velocity` with a
    larger damping (the tendon's and the passive element's stiffness over the step, implicit).
    If that leaves the SE slack, q FV(V) + (beta + S) V = -rest with P = 0. The velocity is capped
    at +/- v_cap as the law is."""
    (_, _, _, _, _, lce_ref, _, offset, fvmax, vcap, _, fpmax, lmin, lmax, vmax, inv_lopt, _, fa, fc, i1, i3, y,
     inv_y) = law[:23]
    ps, k = frozen
    xl = (lce_ref - x_lengths) * inv_lopt + offset
    q = A * _mujoco_force_length(xl, lmin, lmax, fa, fc, i1, i3)
    fp = fpmax * _mujoco_passive(xl, fc, i3)
    slope = fpmax * _mujoco_passive_slope(xl, fc, i3) * inv_lopt  # -dFP/dx: FP on its tangent at x_lengths
    rest = fp + slope * (x_lengths - s)  # ... is rest + stiffness V at x = s - dt vmax V
    stiffness = slope * dt * vmax
    damping = MUJOCO_FIBER_DAMPING + k + stiffness
    V = _mujoco_velocity(ps - rest, q, fvmax, damping, y, inv_y)
    if ps - k * V < 0.0:  # the SE goes slack over the step
        V = _mujoco_velocity(-rest, q, fvmax, MUJOCO_FIBER_DAMPING + stiffness, y, inv_y)
    v = -V * vmax
    if v < -vcap:
        v = -vcap
    elif v > vcap:
        v = vcap
    return s + dt * v


def activation_after(u: float, a0: float, tau_act: float, tau_deact: float, dt: float) -> float:
    """The activation after ``dt`` of MuJoCo's muscle activation dynamics from a0 in [0, 1] at a
    constant excitation u in [0, 1], solved exactly rather than by an Euler step:

    activating (u > a0), dA/dt = (u - A) / (tau_act (0.5 + 1.5 A)): with y = ln((u - a0)/(u - A)),
        dt / tau_act = (0.5 + 1.5 u) y - 1.5 (u - a0) (1 - e^-y), convex and increasing in y and
        above (0.5 + 1.5 a0) y, so Newton's method from y = dt / (tau_act (0.5 + 1.5 a0)) (right
        of the root) converges monotonically;
    deactivating (u < a0), dA/dt = (u - A)(0.5 + 1.5 A) / tau_deact: by partial fractions
        (0.5 + 1.5 A)/(A - u) = R = e^((0.5 + 1.5 u) dt / tau_deact) (0.5 + 1.5 a0)/(a0 - u), so
        A = (0.5 + R u) / (R - 1.5).
    """
    if u > a0:
        w, c, T = u - a0, 0.5 + 1.5 * u, dt / tau_act
        y = T / (0.5 + 1.5 * a0)
        for _ in range(MAX_ITERATIONS):
            ey = math.exp(-y)
            step = (c * y - 1.5 * w * (1.0 - ey) - T) / (c - 1.5 * w * ey)
            y = y - step
            if step <= 1e-15 * y:
                break
        return u - w * math.exp(-y)
    if u < a0:
        R = math.exp((0.5 + 1.5 * u) * dt / tau_deact) * (0.5 + 1.5 * a0) / (a0 - u)
        return (0.5 + R * u) / (R - 1.5)
    return a0


def degroote_activation_rate(u: float, a: float, tau_act: float, tau_deact: float, smoothing: float) -> float:
    """R in De Groote et al.'s (2016) activation dynamics dA/dt = R(u, A) (u - A), 1/s
    (:class:`hill_mj.physics.params.Activation`, law "degroote2016"):
    R = (f + 1/2) / (tau_act c) + c (1/2 - f) / tau_deact, f = 1/2 tanh(b (u - A)), c = 1/2 + 3/2 A
    with A clipped to [0, 1] in c (so R > 0 for any A), b = ``smoothing``."""
    c = 0.5 + 1.5 * (0.0 if a < 0.0 else (1.0 if a > 1.0 else a))
    f = 0.5 * math.tanh(smoothing * (u - a))
    return (f + 0.5) / (tau_act * c) + c * (0.5 - f) / tau_deact


def degroote_activation_after(u: float, a0: float, tau_act: float, tau_deact: float, smoothing: float,
                              dt: float) -> float:
    """The activation after ``dt`` of De Groote et al.'s (2016) activation dynamics from a0 at a constant
    excitation u (:func:`degroote_activation_rate`), by the classical fourth-order Runge-Kutta step on
    w = ln((u - a0) / (u - A)), the log of how much nearer u the activation has come:

        dw/dt = R(u, A(w)),   A(w) = u - (u - a0) e^-w,   A(dt) = u - (u - a0) e^-W,
        W = dt (k1 + 2 k2 + 2 k3 + k4) / 6,  k1 = R(A(0)), k2 = R(A(dt k1 / 2)), k3 = R(A(dt k2 / 2)), k4 = R(A(dt k3)).

    In w the ODE is not stiff (R, within (0, 1/(tau_act/2) + 2/tau_deact], changes slowly with w),
    so the step is accurate at a few ms (against scipy on the ODE, for OpenSim's default time constants
    and b from 0.1 to 1e4, over whole step and ramp runs: within 4e-5 at 2 ms for b = 0.1 and 3e-4 for
    b >= 10, 2.4e-5 at 1 ms; tests/test_activation_degroote.py), exact for a constant R, and stable at
    any dt: every k is positive, so W > 0 and A moves from a0 towards u without ever passing it (for
    a0 in [0, 1] it stays in [0, 1])."""
    w0 = u - a0
    if w0 == 0.0:
        return a0
    k1 = degroote_activation_rate(u, a0, tau_act, tau_deact, smoothing)
    k2 = degroote_activation_rate(u, u - w0 * math.exp(-0.5 * dt * k1), tau_act, tau_deact, smoothing)
    k3 = degroote_activation_rate(u, u - w0 * math.exp(-0.5 * dt * k2), tau_act, tau_deact, smoothing)
    k4 = degroote_activation_rate(u, u - w0 * math.exp(-dt * k3), tau_act, tau_deact, smoothing)
    return u - w0 * math.exp(-(dt * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0))


def _mujoco_force_length(x: float, lmin: float, lmax: float, fa: float, fc: float, i1: float, i3: float) -> float:
    """MuJoCo's active force-length curve (hill_mj.physics.curves.mujoco_force_length), one value, with the
    joints fa, fc and reciprocal half-widths i1, i3 of :func:`curve_constants`."""
    if x < lmin or x > lmax:
        return 0.0
    if x <= fa:
        t = (x - lmin) * i1
        return 0.5 * t * t
    if x <= 1.0:
        t = (1.0 - x) * i1
        return 1.0 - 0.5 * t * t
    if x <= fc:
        t = (x - 1.0) * i3
        return 1.0 - 0.5 * t * t
    t = (lmax - x) * i3
    return 0.5 * t * t


def _mujoco_passive_slope(x: float, fc: float, i3: float) -> float:
    """The slope of :func:`_mujoco_passive` in x."""
    if x <= 1.0:
        return 0.0
    if x <= fc:
        return (x - 1.0) * i3 * i3
    return i3


def _mujoco_passive(x: float, fc: float, i3: float) -> float:
    """MuJoCo's passive force-length curve per unit fpmax (hill_mj.physics.curves.mujoco_passive), one value."""
    if x <= 1.0:
        return 0.0
    if x <= fc:
        t = (x - 1.0) * i3
        return 0.5 * t * t
    return 0.5 + (x - fc) * i3


def _mujoco_force_velocity(V: float, fvmax: float, y: float) -> float:
    """MuJoCo's force-velocity curve (hill_mj.physics.curves.mujoco_force_velocity, mju_muscleGain's FV), one value at
    the normalised lengthening velocity V, with y = fvmax - 1: 0 up to V = -1, (V + 1)² up to 0,
    fvmax - (y - V)²/y up to y, fvmax beyond (fvmax = 1: flat from V = 0)."""
    if V <= -1.0:
        return 0.0
    if V <= 0.0:
        return (V + 1.0) * (V + 1.0)
    if V <= y:
        return fvmax - (y - V) * (y - V) / y
    return fvmax


def _mujoco_velocity(f: float, q: float, fvmax: float, beta: float, y: float, inv_y: float) -> float:
    """hill_mj.physics.curves.mujoco_velocity with y = fvmax - 1 and 1/y given."""
    if f <= -beta:
        return f / beta
    if f <= q:
        if q <= 0.0:
            return f / beta
        rhs = f + beta
        return 2.0 * rhs / (beta + math.sqrt(beta * beta + 4.0 * q * rhs)) - 1.0
    top = q * fvmax + beta * y
    if f <= top:
        rhs = top - f
        return y - 2.0 * rhs / (beta + math.sqrt(beta * beta + 4.0 * (q * inv_y) * rhs))
    return (f - q * fvmax) / beta


def _degroote_force_length(x: float, inv_width: float) -> float:
    """hill_mj.physics.curves.degroote_force_length, one value, with 1/active_force_width_scale given."""
    y = (x - 1.0) * inv_width + 1.0
    t1 = (y - _B21) / (_B31 + _B41 * y)
    t2 = (y - _B22) / (_B32 + _B42 * y)
    t3 = (y - _B23) / (_B33 + _B43 * y)
    return _B11 * math.exp(-0.5 * t1 * t1) + _B12 * math.exp(-0.5 * t2 * t2) + _B13 * math.exp(-0.5 * t3 * t3)


(_B11, _B21, _B31, _B41), (_B12, _B22, _B32, _B42), (_B13, _B23, _B33, _B43) = DEGROOTE_ACTIVE_FL


#: hill_mj.physics.curves.degroote_velocity with c2 = fiber_damping / |d2| given: one scalar for every caller.
_degroote_velocity = degroote_velocity_scaled
#: hill_mj.physics.curves.thelen_velocity with the law's constants given (OpenSim's calcdlceN).
_thelen_velocity = thelen_velocity_scaled


def update(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """Write the act_dot of every Hill muscle of ``m`` for the state in ``d`` (as MuJoCo's calls
    to :func:`act_dyn` would, without running the rest of the dynamics)."""
    for mu in muscles(m):
        act_dyn(m, d, mu.actuator)


def _nonlinear_heat(code: float, h: float, c: float, x1: float, x2: float, x3: float, lopt: float,
                    vmax: float) -> Callable[[float, float], float]:
    """dH/dt(v_ce, A) of a nonlinear heat model from its kernel constants, in the order of
    operations the compiled kernel uses (the tests compare both with hill_mj.physics.energetics)."""
    if code == HEAT_VELOCITY_DEPENDENT:  # h, c0 and c1/Vmax

        def heat(v: float, A: float) -> float:
            return A * (h + c * (1.0 + x1 * (v if v > 0.0 else 0.0)) * v)

        return heat
    raise ValueError(f"unknown heat model code {code!r} in a Hill actuator")


# --- Umberger 2003 with OpenSim's options: the one place of its arithmetic (the C kernel's `umberger`) ---

#: Option bits of the Umberger heat model in biasprm[3] (hill_mj.physics.energetics.UMBERGER_OPTIONS).
UMBERGER_FIBER_LENGTH, UMBERGER_RECRUITMENT, UMBERGER_FORBID_NEGATIVE, UMBERGER_MINIMUM, UMBERGER_NEGATIVE_WORK = (
    1, 2, 4, 8, 16)


def umberger_constants(options: float, r: float, S: float, to_model: float, lopt: float, vmax: float) -> tuple:
    """The constants :func:`umberger_heat` needs, from the slots (biasprm[3], [6:9]), Lopt (dynprm[9])
    and Vmax = b P0 / a (L0/s): (option bits, r, S, W/kg -> model unit, Lopt, alpha_ST, alpha_FT),
    alpha in W/kg per (Lopt/s), computed as the C kernel does."""
    vmax_opt = vmax / lopt
    return (int(options), r, S, to_model, lopt, 100.0 / (vmax_opt / 2.5), 153.0 / vmax_opt)


def fibre_state(law: tuple, e: float, x: float, stress: float | None = None) -> tuple[float, float, float]:
    """What the Umberger heat model reads of a fibre at CE shortening x (L0) and MTU length beyond
    L_ref e (L0): (l = Lce/Lopt, as the fibre's curves read it; the active force-length factor
    F_iso(l), 1 without one; the CE's stress, the SE stress less the passive element's, >= 0). With
    pennation (:mod:`hill_mj.physics.pennation`) l is the fibre's l_M / Lopt and the stress the fibre's,
    P / cos(alpha) less the passive element's. ``stress``: the SE stress, mN/mm², where its stretch does not
    give it (a rigid tendon's, :func:`rigid_stress`); None: P_T(e + x)."""
    (family, P0, a, b, alpha, lce_ref, lopt, shape, ecc, vcap, tau_y, fpmax, lmin, lmax,
     vmax, inv_lopt, inv_P0, fa, fc, i1, i3, y, inv_y, width, tendon, lse, kT) = law[:27]
    P = _tendon_stress(law, e + x) if stress is None else stress
    if P < 0.0:
        P = 0.0
    if family == FAMILY_MILLARD:
        length, cos = _fibre_length(lce_ref - x, width, inv_lopt)  # the fibre's length and stress, F_M = P / cos
        P = P / cos
        fl = _millard_value(law[27][1], _C_FL, length)
        P = P - P0 * _millard_value(law[27][3], _C_FP, length)
    elif family == FAMILY_MUJOCO:  # (shape holds the curves' length_offset)
        length = (lce_ref - x) * inv_lopt + shape
        fl = _mujoco_force_length(length, lmin, lmax, fa, fc, i1, i3)
        P = P - P0 * fpmax * _mujoco_passive(length, fc, i3)
    elif family == FAMILY_DEGROOTE:
        length, cos = _fibre_length(lce_ref - x, width, inv_lopt)  # the fibre's length and stress, F_M = P / cos
        P = P / cos
        fl = _degroote_force_length(length, i3)
        P = P - P0 * ((math.exp(fa * (length - 1.0)) - fc) * i1)
    elif family == FAMILY_THELEN:
        length, cos = _fibre_length(lce_ref - x, width, inv_lopt)  # the fibre's length and stress, F_M = P / cos
        P = P / cos
        xx = length - 1.0
        fl = math.exp(-xx * xx / shape)
        if length > 1.0:
            P = P - P0 * ((math.exp(fa * xx) - 1.0) * fc)
    else:
        length = (lce_ref - x) / lopt
        fl = 1.0
        if shape > 0.0:
            xx = length - 1.0
            fl = math.exp(-xx * xx / shape)
        if fpmax > 0.0:
            P = P - P0 * fpmax * _mujoco_passive((lce_ref - x) * inv_lopt, fc, i3)
    return length, fl, (P if P > 0.0 else 0.0)


def umberger_heat(k: tuple, v: float, a: float, u: float, length: float, fl: float, stress: float) -> float:
    """dH/dt, mN/mm²·L0/s, of Umberger et al.'s (2003) model with OpenSim's options
    (hill_mj.physics.energetics.umberger_heat_rate_W_kg has the equations and sources), for constants ``k``
    (:func:`umberger_constants`), CE shortening velocity v (L0/s), activation a, excitation u and
    the :func:`fibre_state` (l, F_iso, CE stress). Plain arithmetic on floats, in the order the C
    kernel's ``umberger`` uses."""
    options, r, S, to_model, lopt, alpha_st, alpha_ft = k
    A = u if u > a else (u + a) * 0.5
    if options & UMBERGER_RECRUITMENT:  # Bhargava et al. 2004: slow fibres recruited first
        if u == 0.0:
            r = 1.0
        else:
            slow = r * math.sin(0.5 * math.pi * u)
            r = slow / (slow + (1.0 - r) * (1.0 - math.cos(0.5 * math.pi * u)))
    am0 = 128.0 * (1.0 - r) + 25.0
    stretched = (options & UMBERGER_FIBER_LENGTH) and length > 1.0
    if stretched:
        am0 = am0 * (0.4 + 0.6 * fl)
    am = A**0.6 * (S * am0)
    vn = v / lopt
    if vn >= 0.0:
        slow = alpha_st * vn
        sh = S * A * A * ((slow if slow < 100.0 else 100.0) * r + alpha_ft * vn * (1.0 - r))
    else:
        sh = S * A * (4.0 if options & UMBERGER_NEGATIVE_WORK else 0.3) * alpha_st * -vn
    if stretched:
        sh = sh * fl
    if options & UMBERGER_FORBID_NEGATIVE:  # heat + CE work >= 0: the work done on the CE becomes heat
        w = stress * v / to_model if (vn >= 0.0 or options & UMBERGER_NEGATIVE_WORK) else 0.0
        total = am + sh + w
        if total < 0.0:
            sh = sh - total
    rate = am + sh
    if options & UMBERGER_MINIMUM and rate < 1.0:
        rate = 1.0
    return rate * to_model


# --- Bhargava 2004 as OpenSim's probe: the one place of its arithmetic (the C kernel's `bhargava`) ---

#: Option bits of the Bhargava heat model in biasprm[3] (hill_mj.physics.energetics.BHARGAVA_OPTIONS).
(BHARGAVA_ACTIVATION, BHARGAVA_MAINTENANCE, BHARGAVA_SHORTENING, BHARGAVA_FORCE_DEPENDENT, BHARGAVA_NEGATIVE_WORK,
 BHARGAVA_FORBID_NEGATIVE, BHARGAVA_MINIMUM) = (1, 2, 4, 8, 16, 32, 64)
_BHARGAVA_RATES = BHARGAVA_ACTIVATION | BHARGAVA_MAINTENANCE | BHARGAVA_SHORTENING


class BhargavaConstants(tuple):
    """(option bits, r, effort factor f, W/kg -> model unit, Lopt (L0), P0 (mN/mm²)): what
    :func:`bhargava_heat` needs."""


def bhargava_constants(options: float, r: float, f: float, to_model: float, lopt: float, P0: float) -> BhargavaConstants:
    """The constants of :func:`bhargava_heat`, from the slots (biasprm[3], [4], [6], [8]), Lopt
    (dynprm[9]) and P0 (dynprm[1])."""
    return BhargavaConstants((int(options), r, f, to_model, lopt, P0))


def passive_stress(law: tuple, x: float, length: float) -> float:
    """The passive element's stress, mN/mm², at CE shortening x (L0) and the fibre length l = Lce/Lopt
    that :func:`fibre_state` returns there: the term it subtracts from the SE stress (0 without a
    passive element). The law is read by position (its first 21 constants)."""
    family, P0, lce_ref, fpmax, inv_lopt, fa, fc, i1, i3 = (law[0], law[1], law[5], law[11], law[15], law[17], law[18],
                                                           law[19], law[20])
    if family == FAMILY_MILLARD:
        return P0 * _millard_value(law[27][3], _C_FP, length)
    if family == FAMILY_MUJOCO:  # (l holds the curves' length_offset)
        return P0 * fpmax * _mujoco_passive(length, fc, i3)
    if family == FAMILY_DEGROOTE:
        return P0 * ((math.exp(fa * (length - 1.0)) - fc) * i1)
    if family == FAMILY_THELEN:
        return P0 * ((math.exp(fa * (length - 1.0)) - 1.0) * fc) if length > 1.0 else 0.0
    if family == FAMILY_HILL and fpmax > 0.0:  # (fibre_state's l is (lce_ref - x) / lopt; the passive reads x)
        return P0 * fpmax * _mujoco_passive((lce_ref - x) * inv_lopt, fc, i3)
    return 0.0


def bhargava_heat(k: tuple, v: float, a: float, u: float, length: float, fl: float, stress: float,
                  passive: float) -> float:
    """dH/dt, mN/mm²·L0/s, of Bhargava et al.'s (2004) model as OpenSim's probe computes it
    (hill_mj.physics.energetics.bhargava_heat_rate_W_kg has the equations and sources), for constants ``k``
    (:func:`bhargava_constants`), CE shortening velocity v (L0/s), activation a, excitation u, the
    :func:`fibre_state` (l, F_L, CE stress) and the :func:`passive_stress`. Plain arithmetic on
    floats, in the order the C kernel's ``bhargava`` uses."""
    options, r, f, to_model, lopt, P0 = k
    u, a, stress = f * u, f * a, f * stress  # OpenSim's muscle_effort_scaling_factor
    slow = r * math.sin(0.5 * math.pi * u)
    fast = (1.0 - r) * (1.0 - math.cos(0.5 * math.pi * u))
    adot = 40.0 * slow + 133.0 * fast
    if length < 0.5:  # OpenSim's default fibre-length dependence of the maintenance heat
        g = 0.5
    elif length < 1.0:
        g = 0.5 + (length - 0.5)
    elif length < 1.5:
        g = 1.0 + -2.0 * (length - 1.0)
    else:
        g = 0.0
    mdot = g * (74.0 * slow + 111.0 * fast)
    total = stress + passive
    if v >= 0.0:  # shortening or isometric
        alpha = 0.16 * (a * fl * P0) + 0.18 * total if options & BHARGAVA_FORCE_DEPENDENT else 0.25 * total
    else:
        alpha = 0.157 * total if options & BHARGAVA_FORCE_DEPENDENT else 0.0
    sdot = alpha * v / to_model
    if options & BHARGAVA_FORBID_NEGATIVE:  # heat + CE work >= 0: the work done on the CE becomes heat
        w = stress * v / to_model if (v >= 0.0 or options & BHARGAVA_NEGATIVE_WORK) else 0.0
        energy = adot + mdot + sdot + w
        if energy < 0.0:
            sdot = sdot - energy
    if options & _BHARGAVA_RATES == _BHARGAVA_RATES:
        rate = adot + mdot + sdot
        if options & BHARGAVA_MINIMUM and rate < 1.0:
            rate = 1.0
    else:
        rate = 0.0
        if options & BHARGAVA_ACTIVATION:
            rate = rate + adot
        if options & BHARGAVA_MAINTENANCE:
            rate = rate + mdot
        if options & BHARGAVA_SHORTENING:
            rate = rate + sdot
    return rate * to_model


def forget(d: mujoco.MjData | None = None) -> None:
    """Drop the cached parameters of ``d`` (all data if None), e.g. after editing Hill parameters."""
    if d is None:
        _cache.clear()
    else:
        forget_id(id(d))


# --- the global slot -------------------------------------------------------------------------

#: Which update :func:`install` uses by default: "auto" (compiled if available, see
#: :mod:`hill_mj.engine.fast`), "compiled" or "python". The environment variable HILL_MJ_ENGINE sets it.
ENGINES = ("auto", "compiled", "python")
DEFAULT_ENGINE = os.environ.get("HILL_MJ_ENGINE", "auto")

_installed: list = []  # stack of (our function, the callback it replaced, engine used)


def _resolve(engine: str):
    """The compiled kernel library for ``engine``, or None for the Python update."""
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}: choose one of {', '.join(ENGINES)}")
    if engine == "python":
        return None
    from hill_mj.engine import fast

    lib = fast.kernel()
    if lib is None and engine == "compiled":
        raise RuntimeError(f"hill_mj: the compiled kernel is not available: {fast.why_unavailable()}")
    return lib


def _chain(previous, lib) -> Callable[[mujoco.MjModel, mujoco.MjData, int], float]:
    """A Python ``mjcb_act_dyn``: the Hill update (compiled with ``lib``, else Python) for Hill
    muscles, ``previous`` (Python or ctypes) for every other user-dyntype actuator."""
    if lib is not None:
        one = lib.hill_mj_act_dyn_one

        def hill(m, d, i):
            return one(m._address, d._address, i)

    else:
        hill = act_dyn
    if isinstance(previous, ctypes._CFuncPtr):  # a compiled callback takes raw pointers

        def chained(m, d, i, _prev=previous):
            return 0.0 if hill(m, d, i) else _prev(m._address, d._address, i)

    else:

        def chained(m, d, i, _prev=previous):
            return 0.0 if hill(m, d, i) else _prev(m, d, i)

    return chained


def install(engine: str | None = None, *, on_fault: str = "warn") -> None:
    """Make MuJoCo call the Hill update from ``mjcb_act_dyn``, keeping any callback already there.

    ``engine`` (default :data:`DEFAULT_ENGINE`): "compiled" installs the C kernel itself as the
    callback (nearly free, and what ``mujoco.rollout`` threads need); a compiled callback that was
    there is called from C for the actuators that are not Hill muscles. A Python callback that was
    there is called from a small Python dispatcher instead. "python" uses :func:`act_dyn`.

    Installing again while installed is a no-op apart from counting, so that nested
    :func:`installed` blocks work; each :func:`install` needs one :func:`uninstall`.

    ``on_fault``: what a step does when a Hill muscle's health check fails, "warn", "raise" or
    "ignore" (:func:`hill_mj.engine.plugin.set_on_fault`).
    """
    plugin.set_on_fault(on_fault)
    current = mujoco.get_mjcb_act_dyn()
    if _installed and current is _installed[-1][0]:
        _installed.append(_installed[-1])
        return
    lib = _resolve(DEFAULT_ENGINE if engine is None else engine)
    if lib is None:
        ours = act_dyn if current is None else _chain(current, None)
    elif current is None or isinstance(current, ctypes._CFuncPtr):
        lib.hill_mj_set_previous(None if current is None else ctypes.cast(current, ctypes.c_void_p))
        ours = lib.hill_mj_act_dyn
    else:
        ours = _chain(current, lib)
    mujoco.set_mjcb_act_dyn(ours)
    plugin.set_update_installed(plugin.act_dyn_address())
    _installed.append((ours, current, lib))


def uninstall() -> None:
    """Undo one :func:`install`; the last one restores the callback that was there before."""
    if not _installed:
        raise RuntimeError("hill_mj.uninstall(): the hill_mj callback is not installed")
    ours, previous, lib = _installed[-1]
    if mujoco.get_mjcb_act_dyn() is not ours:
        raise RuntimeError(
            "hill_mj.uninstall(): mjcb_act_dyn was replaced after hill_mj installed its callback; "
            "restore that callback first (hill_mj will not overwrite it)"
        )
    _installed.pop()
    if not _installed or _installed[-1][0] is not ours:
        mujoco.set_mjcb_act_dyn(previous)
        plugin.set_update_installed(plugin.act_dyn_address() if _installed else None)
        if lib is not None:
            lib.hill_mj_set_previous(None)


def is_installed() -> bool:
    """Whether MuJoCo's ``mjcb_act_dyn`` currently runs hill_mj's update."""
    return bool(_installed) and mujoco.get_mjcb_act_dyn() is _installed[-1][0]


def engine() -> str | None:
    """The update the installed callback runs ("compiled" or "python"), None if not installed."""
    if not is_installed():
        return None
    return "python" if _installed[-1][2] is None else "compiled"


@contextlib.contextmanager
def installed(engine: str | None = None, *, on_fault: str = "warn") -> Iterator[None]:
    """``with hill_mj.installed(): ...`` installs the callback and always uninstalls it."""
    install(engine, on_fault=on_fault)
    try:
        yield
    finally:
        uninstall()
