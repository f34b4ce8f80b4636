"""Hill muscles in MuJoCo models: add one to a tendon of an MjSpec, and find them in a compiled model.

A Hill muscle called ``name`` on a tendon is one MuJoCo actuator of that name and one custom
numeric:

``name`` (trntype tendon, dyntype ``user``, actdim 2, or 3 with activation dynamics)
    Its ``act`` holds the muscle's state, ``[H, s]`` or ``[A, H, s]``:

    * A, the activation in [0, 1] (only with activation dynamics, see
      :class:`~hill_mj.physics.params.Activation`; without them A = 1 throughout, or, for a muscle whose
      activation follows its excitation (``activation=EXCITATION``), A = u at every evaluation);
    * H, the heat produced since reset, mN/mm²·L0;
    * s = Lce_ref - Lce, the CE shortening since reset, L0 (0 at reset, positive when the CE
      has shortened, like every velocity here). For a pennated fibre Lce is its length along the
      tendon, l_M cos(alpha) (:mod:`hill_mj.physics.pennation`), so that the SE equation below holds as it is.

    Its ctrl is the excitation u in [0, 1] (yours to set, as for a MuJoCo muscle; unused
    without activation dynamics unless the activation follows it). MuJoCo integrates ``act``
    from the ``act_dot`` that hill_mj's ``mjcb_act_dyn`` callback writes (:mod:`hill_mj.engine.actuator`):
    dA/dt, dH/dt and ds/dt = v_ce.

    MuJoCo itself computes the SE force from the last act, s: with the fixed gain -alpha F and
    the affine bias (alpha F L_ref, -alpha F / X, 0) the actuator force is
    -F alpha (L/X - L_ref + s) = -F P, a pull of P = alpha (L - Lce - Lse0) on the tendon, and
    ``forcerange = [-FORCE_LIMIT, 0]`` makes the SE tension-only. F and X are the force and
    length scales below (1 in the slider rig).

    A nonlinear tendon (``tendon_curve="degroote2016"``, :data:`TENDON_CURVES`: De Groote's exponential,
    degroote2016 family, Thelen's and Millard's for theirs, backward-Euler update only) cannot be an affine
    bias, so it has a force slot:
    act = ``[(A,) H, s, z]`` (actdim 3 or 4), z the SE stress, mN/mm², last; the gain is -F, the bias type
    none (biasprm[0:3] = (tendon code, Lse0, kT) instead, :func:`tendon_slots`), so MuJoCo's force is -F z
    taken from act + dt act_dot (actearly), and the update writes act_dot[z] = (P_T(e + x) - z)/dt with x
    the backward-Euler CE state: the force is P_T at the step's end, whatever z was (a reset's 0 too), and
    mj_forward stays idempotent. ``Muscle.force_adr`` is z's index (-1 for a linear tendon). A rigid tendon
    (``tendon_curve="rigid"``, code 4, biasprm[0:3] = (4, Lse0, e_T)) is the same slot with another rule: x = -e
    (the SE at its slack length), act_dot[s] = (x - s)/dt, act_dot[z] = (P_rigid - z)/dt with P_rigid the
    fibre's force along the tendon at the MTU's velocity (:func:`hill_mj.engine.actuator.rigid_stress`).
``hill_mj/name`` (custom numeric)
    The parameters in the order of :data:`NUMERIC_FIELDS`: the muscle's own record, from which
    :func:`muscles` rebuilds it.

The Hill model runs in normalised units (lengths in L0, forces as stresses, see
:mod:`hill_mj.physics.units`); a muscle in a model with physical units carries two scales: F, newtons per
unit of model stress (its cross-sectional area in mm² × 1e-3), and X, metres per L0 (its
reference MTU length). In the slider rig both are 1 and the model is in normalised units.

The callback does not read the numeric: each Hill actuator carries the constants of the update in
parameter slots its own dynamics, gain and bias types leave unused (:func:`kernel_constants`), and
is tagged with :data:`TAG` in ``dynprm[0]``, so that a compiled callback can recognise every
muscle of any model by itself, with no lookup and no cache:

    dynprm  = [TAG, P0, a, b, alpha, L_ref, Lce_ref, 1/X, fl_shape, Lopt]   (the CE and SE; fl_shape:
              the hill family's Gaussian force-length shape, the mujoco family's length_offset)
    gainprm = [-alpha F, plateau, v_cap, tau_act, tau_deact, tau_yield, family, fpmax, lmin, lmax]
              (fixed gain reads [0]; plateau: the hill family's eccentric_force_ratio, the mujoco
              family's fvmax, the degroote2016 family's largest active and damping force, F0, at its
              speed limit (FV(DEGROOTE_SPEED_LIMIT) + beta DEGROOTE_SPEED_LIMIT: the health check's
              bound); tau_yield: the mujoco family's activation smoothing width; family,
              fpmax, lmin, lmax: :mod:`hill_mj.physics.curves`; for the degroote2016 family (code 2) the
              last three hold its passive_fiber_strain_at_one_norm_force, active_force_width_scale
              and fiber_damping, and dynprm[8] its pennation angle at optimal fibre length, rad,
              :mod:`hill_mj.physics.pennation`: 0 for none; for the thelen2003 family (code 3): dynprm[2:4]
              a = Af P0 and b = Af vmax (so b P0 / a is vmax and a/P0 Thelen's Af), dynprm[8] KshapeActive,
              plateau Flen, v_cap its pennation angle at optimal fibre length, rad (0 for none: the cap
              of this family is always THELEN_SPEED_LIMIT × vmax, which every engine rebuilds from
              dynprm[1:4], so its slot holds the angle; :func:`hill_mj.engine.actuator.velocity_law`),
              tau_yield fv_linear_extrap_threshold, and fpmax, lmin, lmax its
              FmaxMuscleStrain, KshapePassive and minimum_activation; the health check computes its
              bound from these, :func:`hill_mj.physics.curves.thelen_velocity` at THELEN_SPEED_LIMIT; for the
              millard2012 family (code 4, :class:`hill_mj.physics.curves.MillardCurves`): dynprm[8] its pennation
              angle at optimal fibre length, rad, plateau its max_eccentric_velocity_force_multiplier,
              v_cap MILLARD_SPEED_LIMIT × vmax, tau_yield its minimum_activation, fpmax, lmin, lmax its
              passive_fiber_strain_at_one_norm_force, fiber_damping (0: the undamped model) and
              transition_norm_fiber_length; every other Millard curve property is OpenSim's default, a
              constant (hill_mj.physics.curves.MILLARD_*), and the engines build the knots of each curve from these
              slots and then, per evaluation, the control points of the one Bézier segment they need;
              the health check's bound is F0 (fmaxE + beta MILLARD_SPEED_LIMIT + the passive curve's
              upper line))
    biasprm = [alpha F L_ref, -alpha F / X, 0, h, c, heat_code, x1, x2, x3, act_update]
              (affine reads [0:3]; act_update 1: the activation's exact solution over the step,
              0: MuJoCo's own Euler step of it; actdim 2 with code 0 or 1: A = 1; 2 (actdim 2): A = u;
              -b < 0: De Groote's activation law with smoothing b, its log-RK4 step
              (:data:`ACTIVATION_LOG_RK4`; the numeric keeps code 3 and b in activation_smoothing);
              the heat model, :data:`HEAT_LINEAR` etc.:
              code 0: h, c; code 1: h, c0, x1 = c1/Vmax; code 2, Umberger 2003: h = its option
              bits (:data:`hill_mj.physics.energetics.UMBERGER_OPTIONS`, 31 = all, OpenSim's defaults),
              c = 0, x1 = r, x2 = S, x3 = density/1000 (W/kg to the model's unit); code 3, Bhargava
              2004: h = its option bits (:data:`hill_mj.physics.energetics.BHARGAVA_OPTIONS`, 119: OpenSim's
              defaults), c = r, x1 = its muscle_effort_scaling_factor f, x2 = 0, x3 = density/1000)

The actuator's ``actearly`` flag says how the fibre–tendon loop is integrated: off, explicitly
(act_dot = v_ce at the current state, as the slider rig of the paper's reproduction does); on, by
backward Euler (act_dot = (x - s)/dt with x the implicit solution over the step; MuJoCo then
computes the SE force from act + dt act_dot, the force at the end of the step: stable at any time
step, see :func:`hill_mj.engine.actuator.solve_backward_euler`). :func:`muscles` checks that these
constants and the numeric agree.

``L_ref`` is the MTU length (in L0) at which the SE is just taut while the CE has its reference
length ``L_ref - Lse0``; in the slider rig it is L0 = 1. Storing s rather than Lce in ``act``
makes ``mj_resetData`` (which zeroes ``act``) restore the initial state.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from hill_mj.defaults import INTEGRATOR_NAMES, TAG
from hill_mj.physics.curves import (DEGROOTE_D1, DEGROOTE_D2, DEGROOTE_D3, DEGROOTE_SPEED_LIMIT, FAMILY_CODES,
                            MILLARD_FV_ISO, MILLARD_SPEED_LIMIT, MUJOCO_FIBER_DAMPING, THELEN_SPEED_LIMIT,
                            DeGrooteCurves, MillardCurves, MuJoCoCurves, ThelenCurves, millard_tendon_force,
                            degroote_force_velocity, degroote_tendon_force, degroote_tendon_stiffness,
                            passive_rest_stress, thelen_tendon_force)
from hill_mj.physics.energetics import Bhargava2004, HeatModel, Hill1938, ShorteningHeat, Umberger2003, from_numeric
from hill_mj.physics.params import Activation, HillParams, ParameterError
from hill_mj.physics.pennation import PENNATION_FAMILIES, check_pennation_angle, fibre_geometry, fibre_width

__all__ = [
    "Muscle",
    "ModelError",
    "add_muscle",
    "muscles",
    "muscle",
    "relax",
    "rest_shortening",
    "EXCITATION",
    "check_time_step",
    "loop_rate_per_s",
    "kernel_constants",
    "INTEGRATORS",
    "NUMERIC_PREFIX",
    "NUMERIC_FIELDS",
    "TAG",
    "FORCE_LENGTH_SHAPE",
]

NUMERIC_PREFIX = "hill_mj/"
#: Layout of the custom numeric ``hill_mj/<name>``: a layout version, then the fields below.
#: Version 6: ``heat_p3`` of an Umberger 2003 heat model holds its option bits (version 5 had 0 there,
#: and no options; such numerics are refused, every other version-5 numeric has the same layout and
#: meaning and loads). Version 7 appends ``pennation_angle_rad``; versions 5 and 6, one value
#: shorter, load as pennation 0.
#: Version 8 appends ``tendon_curve`` (:data:`TENDON_CURVES`); versions 5-7 load as the linear tendon.
NUMERIC_VERSION = 8.0
_LOADABLE_VERSIONS = (5.0, 6.0, 7.0, NUMERIC_VERSION)
NUMERIC_FIELDS = tuple(f.name for f in dataclasses.fields(HillParams)) + (
    "length_ref_L0",
    "heat_model", "heat_p1", "heat_p2", "heat_p3",  # HeatModel.code and .numeric(); Umberger: r, S, option bits; Bhargava: r, f, option bits
    "tau_act_s", "tau_deact_s",  # 0, 0: no activation dynamics (maximal activation)
    "force_length_shape", "optimal_length_L0",  # shape 0: no force-length relation
    "eccentric_force_ratio",  # 0: Hill's hyperbola for lengthening too
    "force_scale_N", "length_scale_m", "mass_kg",  # mass 0: not given
    "curve_family", "fpmax", "lmin", "lmax", "fvmax",  # hill_mj.physics.curves; fpmax 0: no passive element
    # (degroote2016: fpmax, lmin, lmax hold e0, the width scale and the fibre damping; fvmax 0;
    # thelen2003: force_length_shape KshapeActive, eccentric_force_ratio Flen, fpmax, lmin, lmax
    # FmaxMuscleStrain, KshapePassive, minimum_activation, fvmax fv_linear_extrap_threshold;
    # millard2012: eccentric_force_ratio fmaxE, fpmax, lmin, lmax e_P, fiber_damping, transition_norm_fiber_length,
    # fvmax minimum_activation; its tendon strain is P0 / (alpha Lse0) as for every family)
    "implicit",  # 1: backward-Euler update (actearly), 0: explicit
    "activation_update",  # ACTIVATION_UPDATES code, or ACTIVATION_EXCITATION (A = u, no dynamics)
    "length_offset",  # the mujoco family's MuJoCoCurves.length_offset (kept in dynprm[8])
    "activation_smoothing",  # Activation.smoothing_width (the mujoco family's gainprm[5])
    "pennation_angle_rad",  # pennation angle at optimal fibre length, rad (hill_mj.physics.pennation; degroote2016's
    # and millard2012's dynprm[8], thelen2003's gainprm[2])
    "tendon_curve",  # TENDON_CURVES code: 0 linear (MuJoCo's affine bias), 1-3 De Groote's, Thelen's, Millard's, 4 rigid (the force slot)
)
#: The SE's force–strain curve, by name, and its code (biasprm[0] of a muscle with a nonlinear tendon):
#: "linear", the line through (Lse0, 0) and (Lse0 (1 + P0 / (alpha Lse0)), P0) that MuJoCo's affine bias
#: applies; "degroote2016", De Groote et al. 2016's exponential (hill_mj.physics.curves.degroote_tendon_force) with
#: its tendon_strain_at_one_norm_force e_T = P0 / (alpha Lse0), through the same two points.
#: "thelen2003", Thelen 2003's exponential toe and line (hill_mj.physics.curves.thelen_tendon_force) with its
#: FmaxTendonStrain e_T = P0 / (alpha Lse0).
#: "millard2012", Millard's TendonForceLengthCurve (hill_mj.physics.curves.millard_tendon_force: OpenSim's quintic Bézier
#: toe to 2/3 F0, then its line) with its strain_at_one_norm_force e_T = P0 / (alpha Lse0).
#: "rigid", OpenSim's ``ignore_tendon_compliance``: the tendon never stretches, the fibre's projection is the MTU
#: length less the slack length and moves with the MTU, and z is the fibre's force along the tendon at the MTU's
#: velocity (hill_mj.engine.actuator.rigid_stress), for every family with a nonlinear tendon and the mujoco family (MuJoCo's
#: own muscle on the fibre: the limit of its compliant update as the tendon strain goes to 0, without its fibre damping).
TENDON_CURVES = {"linear": 0.0, "degroote2016": 1.0, "thelen2003": 2.0, "millard2012": 3.0, "rigid": 4.0}
TENDON_LINEAR, TENDON_DEGROOTE, TENDON_THELEN, TENDON_MILLARD, TENDON_RIGID = (
    TENDON_CURVES[c] for c in ("linear", "degroote2016", "thelen2003", "millard2012", "rigid"))
#: The curve families each nonlinear tendon belongs to (add_muscle's ``curves``).
_TENDON_FAMILIES = {"degroote2016": ("degroote2016",), "thelen2003": ("thelen2003",), "millard2012": ("millard2012",),
                    "rigid": ("degroote2016", "thelen2003", "millard2012", "mujoco")}
#: Curve-family codes in gainprm[6] (hill_mj.physics.curves.FAMILY_CODES).
FAMILY_HILL, FAMILY_MUJOCO, FAMILY_DEGROOTE = FAMILY_CODES["hill"], FAMILY_CODES["mujoco"], FAMILY_CODES["degroote2016"]
FAMILY_THELEN, FAMILY_MILLARD = FAMILY_CODES["thelen2003"], FAMILY_CODES["millard2012"]
#: The families that need implicit=True (the stiffness that rules the explicit update out) and take their
#: curves from their own argument, not from the hill family's options or mujoco_curves (add_muscle's checks).
_IMPLICIT_FAMILIES = {
    "degroote2016": ("a relaxed fibre's damping alone sets its speed", "degroote_curves"),
    "thelen2003": ("a fibre at the minimum activation yields on a steep line", "thelen_curves"),
    "millard2012": ("a relaxed damped fibre's damping alone sets its speed", "millard_curves"),
}
#: How the activation is integrated (biasprm[9]): MuJoCo's Euler step, as for its own muscles, or the
#: exact solution of the same ODE over the step (excitation held), accurate at any time step; for De
#: Groote's law (Activation(law="degroote2016")) its own update, "log-rk4"
#: (:func:`hill_mj.engine.actuator.degroote_activation_after`), code 3 in the numeric and -b in biasprm[9].
ACTIVATION_EULER, ACTIVATION_EXACT = 0.0, 1.0
ACTIVATION_LOG_RK4 = 3.0
ACTIVATION_UPDATES = {"euler": ACTIVATION_EULER, "exact": ACTIVATION_EXACT, "log-rk4": ACTIVATION_LOG_RK4}
#: ``activation=EXCITATION``: a muscle without activation dynamics whose activation is its excitation,
#: A = clip(u, 0, 1) at every evaluation (code ACTIVATION_EXCITATION in biasprm[9], actdim 2), as
#: distinct from ``activation=None``, maximal activation throughout (code 0, actdim 2).
EXCITATION = "excitation"
ACTIVATION_EXCITATION = 2.0
#: Every code biasprm[9] (and the numeric's activation_update) may hold, by name.
_ACTIVATION_CODES = {**ACTIVATION_UPDATES, EXCITATION: ACTIVATION_EXCITATION}
#: Heat-model codes in biasprm[5]: dH/dt = max(A (h + c v), 0) (0), Hill's with a velocity-dependent
#: coefficient (1), Umberger 2003 (2), Bhargava 2004 (3).
HEAT_LINEAR, HEAT_VELOCITY_DEPENDENT, HEAT_UMBERGER, HEAT_BHARGAVA = 0.0, 1.0, 2.0, 3.0
#: Shape factor of the optional Gaussian force–length relation, f_L = exp(-(Lce/Lopt - 1)² / shape)
#: (Thelen 2003, J Biomech Eng 125:70, gamma = 0.45).
FORCE_LENGTH_SHAPE = 0.45
#: Eccentric plateau of the optional lengthening branch: the force a lengthening CE approaches, as a
#: multiple of its isometric force (about 1.8 in Katz 1939, J Physiol 96:45; Hill-type models use
#: 1.4-1.8). A relaxed CE (no capacity) then yields, at up to ECCENTRIC_SPEED_LIMIT × Vmax.
ECCENTRIC_FORCE_RATIO = 1.8
ECCENTRIC_SPEED_LIMIT = 10.0
#: The fastest a fibre with MuJoCo's curves shortens or lengthens, in vmax: far beyond any physiological
#: speed (MuJoCo's own curves have no limit), so that, pulled beyond its lengthening plateau, it
#: lengthens as fast as a tendon path that jumps longer within a step (a wrapping surface switching
#: sides) instead of loading its tendon further, while keeping the backward-Euler solve's bracket
#: finite. (Unloaded, it shortens at vmax: a path that jumps shorter leaves the tendon slack meanwhile,
#: hill_mj.limbs.convert.PATH_JUMP_FRACTION.)
MUJOCO_SPEED_LIMIT = 1000.0
#: Time constant, s, with which a yielding CE lets its SE relax onto the isometric force (see
#: add_muscle's ``eccentric_force_ratio``): the lengthening branch's slope is bounded by it, so that
#: a weakly active or relaxed muscle being stretched stays a smooth, non-stiff ODE for explicit
#: integrators with time steps up to about this long.
YIELD_TIME_S = 0.005
#: Lower end of the actuator's forcerange: effectively unlimited tension, finite so that
#: ``MjSpec.to_xml`` writes it back faithfully.
FORCE_LIMIT = 1.0e30
#: hill_mj.save writes every number in full, but MJCF written by MjSpec.to_xml itself keeps 6
#: significant digits, so copies of one value in such a file may differ by this much.
_MJCF_RTOL = 1e-5

#: Integrator names accepted across hill_mj (hill_mj.defaults.INTEGRATOR_NAMES), mapped to MuJoCo's.
INTEGRATORS = {name: getattr(mujoco.mjtIntegrator, f"mjINT_{name.upper()}") for name in INTEGRATOR_NAMES}


class ModelError(ValueError):
    """A model, tendon or muscle name is wrong, or a model's Hill data is inconsistent."""


def kernel_constants(params: HillParams, heat_model: HeatModel, length_ref: float, activation: Activation | None,
                     force_length_shape: float, optimal_length: float, eccentric: float, force_scale: float,
                     length_scale: float, family: float = 0.0, fpmax: float = 0.0, lmin: float = 0.0,
                     lmax: float = 0.0, fvmax: float = 0.0, implicit: bool = False,
                     activation_update: float = 0.0, pennation: float = 0.0,
                     tendon: float = TENDON_LINEAR) -> tuple[list[float], list[float], list[float]]:
    """The dynprm, gainprm and biasprm of a Hill actuator (see the module docstring; ``tendon``: a
    :data:`TENDON_CURVES` code, for a nonlinear one gainprm[0] = -F and biasprm[0:3] = (code, Lse0, kT) for
    De Groote's, (code, Lse0, e_T) for Thelen's)."""
    p, F, X = params, force_scale, length_scale
    alpha = p.alpha_mN_mm2_per_L0
    dynprm = [TAG, p.P0_mN_mm2, p.a_mN_mm2, p.b_L0_s, alpha, length_ref, length_ref - p.Lse0_L0, 1.0 / X,
              pennation if family in (FAMILY_DEGROOTE, FAMILY_MILLARD) else force_length_shape, optimal_length]
    taus = [activation.tau_act_s, activation.tau_deact_s] if activation is not None else [0.0, 0.0]
    plateau = fvmax if family == FAMILY_MUJOCO else eccentric
    if family == FAMILY_DEGROOTE:  # lmax: the fibre damping
        plateau = float(degroote_force_velocity(DEGROOTE_SPEED_LIMIT)) + lmax * DEGROOTE_SPEED_LIMIT
    capped = eccentric > 0 or fpmax > 0 or implicit or family != FAMILY_HILL
    limit = {FAMILY_MUJOCO: MUJOCO_SPEED_LIMIT, FAMILY_DEGROOTE: DEGROOTE_SPEED_LIMIT,
             FAMILY_THELEN: THELEN_SPEED_LIMIT, FAMILY_MILLARD: MILLARD_SPEED_LIMIT}.get(family, ECCENTRIC_SPEED_LIMIT)
    vcap = limit * p.Vmax_L0_s if capped else 0.0
    if family == FAMILY_THELEN:  # gainprm[2]: the pennation angle (the engines rebuild vcap = THELEN_SPEED_LIMIT vmax)
        vcap = pennation
    tau_y = YIELD_TIME_S if family == FAMILY_HILL and (eccentric > 0 or fpmax > 0) else 0.0
    if family in (FAMILY_THELEN, FAMILY_MILLARD):  # gainprm[5]: fv_linear_extrap_threshold (plateau: Flen, the
        tau_y = fvmax  # eccentric ratio); millard2012: minimum_activation (plateau: fmaxE)
    if family == FAMILY_MUJOCO:  # gainprm[5]: the activation's smoothing width (no yield floor there)
        tau_y = activation.smoothing_width if activation is not None else 0.0
    gainprm = [-alpha * F, plateau, vcap, *taus, tau_y, family, fpmax, lmin, lmax]
    linear = heat_model.linear(p)
    if linear is not None:
        heat = [linear[0], linear[1], HEAT_LINEAR]
    elif isinstance(heat_model, ShorteningHeat):
        heat = [heat_model._maintenance(p), heat_model.coefficient_mN_mm2, HEAT_VELOCITY_DEPENDENT,
                heat_model.velocity_coefficient / p.Vmax_L0_s]
    elif isinstance(heat_model, Bhargava2004):
        heat = [float(heat_model.options), heat_model.slow_twitch_fraction, HEAT_BHARGAVA,
                heat_model.muscle_effort_scaling_factor, 0.0, p.density_kg_m3 / 1000.0]
    else:
        heat = [float(heat_model.options), 0.0, HEAT_UMBERGER, heat_model.slow_twitch_fraction,
                heat_model.aerobic_factor, p.density_kg_m3 / 1000.0]
    biasprm = [alpha * F * length_ref, -alpha * F / X, 0.0, *heat]
    if activation_update == ACTIVATION_LOG_RK4:  # De Groote's law: biasprm[9] = -b
        activation_update = -activation.smoothing
    if tendon != TENDON_LINEAR:  # the force slot: MuJoCo's force is -F z, biastype none
        gainprm[0] = -F
        strain = p.P0_mN_mm2 / (alpha * p.Lse0_L0)  # e_T, the tendon strain at F0
        biasprm[:3] = [tendon, p.Lse0_L0, degroote_tendon_stiffness(strain) if tendon == TENDON_DEGROOTE else strain]
        # (Thelen's and Millard's: e_T itself)
    biasprm = biasprm + [0.0] * (9 - len(biasprm)) + [activation_update]
    return dynprm + [0.0] * (10 - len(dynprm)), gainprm + [0.0] * (10 - len(gainprm)), biasprm


def _positive(name: str, value: object, unit: str, owner: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < math.inf):
        raise ParameterError(f"{owner}: {name} = {value!r} {unit} is not allowed: it must be positive and finite")
    return float(value)


def check_curves_argument(owner: str, option: str, value: object, cls: type, label: str,
                          family: str | None, curves: str) -> None:
    """The checks of a curve-family argument ``option`` (mujoco_curves, degroote_curves, ...): None, or a
    ``cls`` (called ``label`` in the message; TypeError otherwise) given with ``curves == family``
    (ParameterError otherwise; no such check where family is None)."""
    if value is None:
        return
    if not isinstance(value, cls):
        raise TypeError(f"{owner}: {option} must be a {label} or None, got {type(value).__name__}")
    if family is not None and curves != family:
        raise ParameterError(f"{owner}: {option} belongs to curves={family!r}, not curves={curves!r}")


def _check_curves_vmax(owner: str, option: str, value, params: HillParams, vmax_lopt: float) -> None:
    """add_muscle's check that a given curve-family argument ``option`` (None: not given) has params' Vmax,
    ``vmax_lopt`` in Lopt/s, as its max_contraction_velocity (the De Groote and Millard families)."""
    if value is not None and not math.isclose(value.max_contraction_velocity, vmax_lopt, rel_tol=1e-9):
        raise ParameterError(
            f"{owner}: {option}.max_contraction_velocity = {value.max_contraction_velocity!r} "
            f"Lopt/s differs from params' Vmax = b P0 / a = {params.Vmax_L0_s!r} L0/s = {vmax_lopt!r} Lopt/s; "
            f"set b_L0_s = max_contraction_velocity × Lopt × a / P0 (attach_muscle does)")


def add_muscle(
    spec: mujoco.MjSpec,
    params: HillParams,
    *,
    name: str = "muscle",
    tendon: str,
    length_ref_L0: float = 1.0,
    heat_model: HeatModel | None = None,
    activation: Activation | None = None,
    force_length_shape: float = 0.0,
    optimal_length_L0: float | None = None,
    eccentric_force_ratio: float = 0.0,
    force_scale_N: float = 1.0,
    length_scale_m: float = 1.0,
    mass_kg: float | None = None,
    curves: str = "hill",
    mujoco_curves: MuJoCoCurves | None = None,
    degroote_curves: DeGrooteCurves | None = None,
    thelen_curves: ThelenCurves | None = None,
    millard_curves: MillardCurves | None = None,
    implicit: bool = False,
    activation_update: str | None = None,
    replace: bool = False,
    initial_activation: float | None = None,
    initial_length_L0: float | None = None,
    pennation_angle_rad: float = 0.0,
    tendon_curve: str = "linear",
) -> None:
    """Add a Hill muscle–tendon unit called ``name`` acting on the tendon ``tendon`` of ``spec``.

    Args:
        params: the muscle, in normalised units (L0 = ``length_scale_m`` metres).
        length_ref_L0: L_ref, the MTU length in L0 at which the SE is just taut with the CE at its
            reference length (the CE's optimal length when a force–length relation is on).
        heat_model: one of :mod:`hill_mj.physics.energetics`'s (default: Hill 1938).
        activation: first-order activation dynamics (MuJoCo's law or De Groote's,
            :class:`~hill_mj.physics.params.Activation`); None means maximal activation throughout
            (the muscle then has no excitation input); :data:`EXCITATION` ("excitation") means no
            activation dynamics with the activation equal to the excitation, A = ctrl (clipped to
            [0, 1]) at once.
        force_length_shape: 0 for none (the default), else the Gaussian shape factor of
            f_L = exp(-(Lce/Lopt - 1)² / shape) scaling the CE's force capacity
            (:data:`FORCE_LENGTH_SHAPE` is Thelen's 0.45).
        optimal_length_L0: Lopt of the force–length relation, L0; None: the CE reference length
            ``length_ref_L0 - Lse0``.
        eccentric_force_ratio: 0 (the default) keeps Hill's hyperbola for a lengthening CE too,
            where it can never lengthen faster than b; otherwise the plateau F (> 1, e.g.
            :data:`ECCENTRIC_FORCE_RATIO`) of a lengthening branch v = v_e (q P0 - P)/(F q P0 - P),
            with v_e = b (F - 1) q P0 / (a + q P0) so that both branches meet with the same slope at
            P = q P0. The CE never lengthens faster than the floor
            v_floor = -max(dL/dt, 0) - (P - q P0) / (alpha tau_y), tau_y = :data:`YIELD_TIME_S`: it
            follows a lengthening MTU while its SE relaxes onto q P0, which bounds the branch's
            slope (a weakly active CE's branch is otherwise nearly vertical, a stiff ODE) and is
            what a relaxed CE (q = 0) does; and never faster than :data:`ECCENTRIC_SPEED_LIMIT`
            × Vmax. Limb models need it: without it a relaxed antagonist brakes every movement.
        force_scale_N, length_scale_m: F and X of the module docstring (1 for the slider rig).
        mass_kg: the muscle's mass, for reports; None if not known.
        curves: the CE's curve family (:mod:`hill_mj.physics.curves`): "hill" (Hill's hyperbola with the
            options above), "mujoco" (MuJoCo's own force–length, force–velocity and passive
            curves, with ``mujoco_curves``; its vmax is ``params``' Vmax = b P0 / a, and the
            force-length and lengthening options above do not apply) or
            "degroote2016" (De Groote et al. 2016's curves as OpenSim has them, with
            ``degroote_curves``; its vmax is ``params``' Vmax, which must equal
            ``degroote_curves.max_contraction_velocity`` × Lopt if ``degroote_curves`` is given) or
            "thelen2003" (Thelen 2003's curves as OpenSim's Thelen2003Muscle has them, with
            ``thelen_curves``; its vmax is ``params``' Vmax and its Af is ``params``' a/P0, which must
            equal ``thelen_curves``' max_contraction_velocity × Lopt and Af if it is given).
        mujoco_curves: the "mujoco" family's curves (default: MuJoCo's defaults); for the "hill"
            family, its ``fpmax`` and ``lmax`` give the passive element (None: no passive element).
        degroote_curves: the "degroote2016" family's curves (:class:`hill_mj.physics.curves.DeGrooteCurves`;
            default OpenSim's defaults, with params' vmax).
        thelen_curves: the "thelen2003" family's curves (:class:`hill_mj.physics.curves.ThelenCurves`;
            default OpenSim's defaults, with params' vmax and a/P0 as Af).
        millard_curves: the "millard2012" family's curves (:class:`hill_mj.physics.curves.MillardCurves`: Millard et
            al. 2013 as OpenSim 4.6's Millard2012EquilibriumMuscle, its damped model unless fiber_damping is
            0; default OpenSim's defaults with params' vmax, which its max_contraction_velocity × Lopt must
            equal if given; its tendon strain is params' P0 / (alpha Lse0), attach_muscle sets it).
        implicit: integrate the fibre–tendon loop by backward Euler (stable at any time step; MuJoCo's
            ``actearly``) instead of explicitly (the default here, as in the paper's reproduction;
            required for the "mujoco", "degroote2016" and "thelen2003" families).
        activation_update: "euler", MuJoCo's own Euler step of the activation (as for its
            muscles), or "exact", the exact solution of the same ODE over the step with the
            excitation held (:func:`hill_mj.engine.actuator.activation_after`; needs ``implicit``): these two
            for MuJoCo's law, "euler" its default; for De Groote's law (``Activation(law="degroote2016")``)
            "log-rk4", its only update and its default (:func:`hill_mj.engine.actuator.degroote_activation_after`:
            RK4 on the log of the distance to u, stable at any dt; needs ``implicit``).
        replace: turn the existing actuator ``name`` into the Hill muscle, in place (keeping its
            position among the actuators, hence its ctrl index, and its ctrlrange if it has one);
            otherwise ``name`` must be new.
        initial_activation: None (default): the muscle's reset state (s = 0) has the SE just taut at
            MTU length ``length_ref_L0``. A value in [0, 1]: L_ref is shifted (and ``length_ref_L0``
            stored as shifted) so that the reset state is the muscle's equilibrium at that activation
            with the MTU ``initial_length_L0`` long and still (:func:`hill_mj.engine.equilibrium.balance_shortening`):
            its SE force is what the CE carries there. The optimal length is the unshifted one.
            ``mj_resetData`` zeroes an activation state A, so give it this activation (act A, and
            ctrl) for the reset state to be at rest.
        initial_length_L0: the MTU length at the reset pose, L0 (default ``length_ref_L0``); only
            with ``initial_activation``.
        pennation_angle_rad: the fibre's pennation angle at its optimal length, rad, in [0, pi/2)
            (OpenSim's ``pennation_angle_at_optimal``; 0, the default: none), with the constant-thickness
            model of :mod:`hill_mj.physics.pennation`: the CE state is then the fibre's length along the tendon,
            ``length_ref_L0 - Lse0`` at reset. The "degroote2016" and "thelen2003" families have a slot
            for it (:data:`hill_mj.physics.pennation.PENNATION_FAMILIES`).
        tendon_curve: the SE's force–strain curve (:data:`TENDON_CURVES`): "linear" (the default), the
            line through slack and (e_T = P0 / (alpha Lse0), P0) that MuJoCo's affine bias applies from
            act = [(A,) H, s]; "degroote2016" (only with curves="degroote2016"), De Groote et al.'s
            exponential through the same two points, or "thelen2003" (only with curves="thelen2003"),
            Thelen's exponential toe and line through them, tension only: the actuator then has a force slot,
            act = [(A,) H, s, z], z the SE stress, MuJoCo's force -F z (gain -F, no bias), which the
            backward-Euler update sets to P_T at the step's end (act_dot[z] = (P_T - z)/dt, actearly); "rigid"
            (with curves="degroote2016", "thelen2003" or "millard2012": OpenSim's ``ignore_tendon_compliance``; with
            curves="mujoco": MuJoCo's own muscle on the fibre, without the compliant update's fibre damping), a tendon that never
            stretches: the CE state is the fibre's projection where the MTU puts it and z the fibre's force along
            the tendon at the MTU's velocity (:func:`hill_mj.engine.actuator.rigid_stress`).
    """
    owner = f"add_muscle({name!r})"
    heat_model = Hill1938() if heat_model is None else heat_model
    if not isinstance(params, HillParams):
        raise TypeError(f"{owner}: params must be a HillParams, got {type(params).__name__}")
    if not isinstance(heat_model, (Hill1938, ShorteningHeat, Umberger2003, Bhargava2004)):
        raise TypeError(f"{owner}: heat_model must be a heat model of hill_mj.physics.energetics, got {type(heat_model).__name__}")
    follows = isinstance(activation, str) and activation == EXCITATION
    if follows:
        activation = None
    elif activation is not None and not isinstance(activation, Activation):
        raise TypeError(f"{owner}: activation must be a hill_mj.Activation, {EXCITATION!r} or None, "
                        f"got {activation!r}")
    tendons = [t.name for t in spec.tendons]
    if tendon not in tendons:
        raise ModelError(
            f"{owner}: tendon {tendon!r} not in the model; its tendons are: "
            f"{', '.join(repr(t) for t in tendons) or '(none)'}"
        )
    taken = {a.name for a in spec.actuators}
    if not name or (name in taken) != replace:
        raise ModelError(f"{owner}: actuator name {name!r} is empty or already in the model" if not replace
                         else f"{owner}: replace=True, but the model has no actuator {name!r} to replace")
    if not (isinstance(length_ref_L0, (int, float)) and math.isfinite(length_ref_L0) and length_ref_L0 > params.Lse0_L0):
        raise ParameterError(
            f"{owner}: length_ref_L0 = {length_ref_L0!r} must be finite and longer than the SE "
            f"slack length Lse0 = {params.Lse0_L0} L0"
        )
    if not (isinstance(force_length_shape, (int, float)) and 0 <= force_length_shape < math.inf):
        raise ParameterError(f"{owner}: force_length_shape = {force_length_shape!r}: must be 0 (off) or positive")
    if not (isinstance(eccentric_force_ratio, (int, float)) and (eccentric_force_ratio == 0 or 1 < eccentric_force_ratio < math.inf)):
        raise ParameterError(f"{owner}: eccentric_force_ratio = {eccentric_force_ratio!r}: must be 0 (off) or above 1")
    if curves not in FAMILY_CODES:
        raise ParameterError(f"{owner}: curves = {curves!r}: choose one of {', '.join(FAMILY_CODES)}")
    for option, value, cls, family in (("degroote_curves", degroote_curves, DeGrooteCurves, "degroote2016"),
                                       ("thelen_curves", thelen_curves, ThelenCurves, "thelen2003"),
                                       ("millard_curves", millard_curves, MillardCurves, "millard2012"),
                                       ("mujoco_curves", mujoco_curves, MuJoCoCurves, None)):
        check_curves_argument(owner, option, value, cls, f"hill_mj.physics.curves.{cls.__name__}", family, curves)
    if not isinstance(implicit, bool):
        raise TypeError(f"{owner}: implicit must be True or False, got {implicit!r}")
    degroote_law = activation is not None and activation.law == "degroote2016"
    if activation_update is None:
        activation_update = "log-rk4" if degroote_law else "euler"
    if activation_update not in ACTIVATION_UPDATES:
        raise ParameterError(f"{owner}: activation_update = {activation_update!r}: choose one of "
                             f"{', '.join(ACTIVATION_UPDATES)}")
    if degroote_law != (activation_update == "log-rk4"):
        raise ParameterError(f"{owner}: activation_update = {activation_update!r} does not fit activation = "
                             f"{activation!r}: De Groote's law (law='degroote2016') has one update, 'log-rk4', and "
                             f"'log-rk4' is only De Groote's; leave activation_update out for the law's default")
    if activation is not None and activation.smoothing_width and (curves != "mujoco" or activation_update == "exact"):
        raise ParameterError(f"{owner}: activation.smoothing_width = {activation.smoothing_width!r} needs "
                             f"curves='mujoco' and activation_update='euler'")
    if activation_update in ("exact", "log-rk4") and not implicit:
        raise ParameterError(f"{owner}: activation_update = {activation_update!r} needs implicit=True")
    if follows and activation_update != "euler":
        raise ParameterError(f"{owner}: activation_update = {activation_update!r} does not apply to "
                             f"activation = {EXCITATION!r} (no activation dynamics to update)")
    update_code = ACTIVATION_EXCITATION if follows else ACTIVATION_UPDATES[activation_update]
    family = FAMILY_CODES[curves]
    if not isinstance(tendon_curve, str) or tendon_curve not in TENDON_CURVES:
        raise ParameterError(f"{owner}: tendon_curve = {tendon_curve!r}: choose one of {', '.join(TENDON_CURVES)}")
    tendon_code = TENDON_CURVES[tendon_curve]
    if tendon_code != TENDON_LINEAR and curves not in _TENDON_FAMILIES[tendon_curve]:
        raise ParameterError(f"{owner}: tendon_curve = {tendon_curve!r} needs curves="
                             f"{' or '.join(map(repr, _TENDON_FAMILIES[tendon_curve]))}, not curves={curves!r} (each nonlinear tendon belongs "
                             f"to its family; the hill family keeps the linear tendon, the mujoco family the linear one, which its closed-form "
                             f"backward-Euler root assumes, or the rigid one); use tendon_curve='linear'")
    pennation = check_pennation_angle(pennation_angle_rad, owner)
    if pennation != 0.0 and curves not in PENNATION_FAMILIES:
        raise ParameterError(f"{owner}: pennation_angle_rad = {pennation_angle_rad!r} rad needs curves="
                             f"{', '.join(repr(f) for f in PENNATION_FAMILIES[:-1])} or {PENNATION_FAMILIES[-1]!r} (the {curves!r} family has no "
                             f"parameter slot for a pennation angle); use 0")
    if family == FAMILY_MUJOCO:
        if not implicit:
            raise ParameterError(f"{owner}: curves = 'mujoco' needs implicit=True (MuJoCo's curves are flat where "
                                 f"a relaxed fibre yields, too stiff for an explicit update)")
        if force_length_shape or eccentric_force_ratio:
            raise ParameterError(f"{owner}: force_length_shape and eccentric_force_ratio belong to the 'hill' family; "
                                 f"the 'mujoco' family takes its curves from mujoco_curves")
        mujoco_curves = MuJoCoCurves() if mujoco_curves is None else mujoco_curves
    if curves in _IMPLICIT_FAMILIES:
        stiff, own = _IMPLICIT_FAMILIES[curves]
        if not implicit:
            raise ParameterError(f"{owner}: curves = {curves!r} needs implicit=True ({stiff}, too stiff for an "
                                 f"explicit update)")
        if force_length_shape or eccentric_force_ratio or mujoco_curves is not None:
            raise ParameterError(f"{owner}: force_length_shape, eccentric_force_ratio and mujoco_curves do not apply "
                                 f"to curves={curves!r}; it takes its curves from {own}")
    offset = mujoco_curves.length_offset if family == FAMILY_MUJOCO else 0.0
    if family == FAMILY_HILL and mujoco_curves is not None and mujoco_curves.length_offset:
        raise ParameterError(f"{owner}: mujoco_curves.length_offset belongs to the 'mujoco' curves")
    lopt = float(length_ref_L0 - params.Lse0_L0) if optimal_length_L0 is None else _positive(
        "optimal_length_L0", optimal_length_L0, "L0", owner)
    if initial_activation is not None and (isinstance(initial_activation, bool) or not isinstance(
            initial_activation, (int, float)) or not 0.0 <= initial_activation <= 1.0):
        raise ParameterError(f"{owner}: initial_activation = {initial_activation!r} is not allowed: it must be None "
                             f"or in [0, 1]")
    if initial_length_L0 is not None and initial_activation is None:
        raise ParameterError(f"{owner}: initial_length_L0 = {initial_length_L0!r} needs initial_activation")
    start_length = float(length_ref_L0) if initial_length_L0 is None else _positive(
        "initial_length_L0", initial_length_L0, "L0", owner)
    if family == FAMILY_DEGROOTE:
        vmax_lopt = params.Vmax_L0_s / lopt
        _check_curves_vmax(owner, "degroote_curves", degroote_curves, params, vmax_lopt)
        c = degroote_curves or DeGrooteCurves(max_contraction_velocity=vmax_lopt)
        curve = (family, c.passive_fiber_strain_at_one_norm_force, c.active_force_width_scale, c.fiber_damping, 0.0)
    elif family == FAMILY_THELEN:
        vmax_lopt, af = params.Vmax_L0_s / lopt, params.a_mN_mm2 / params.P0_mN_mm2
        if thelen_curves is not None:
            for what, given, own, rule in (
                    ("max_contraction_velocity", thelen_curves.max_contraction_velocity, vmax_lopt,
                     f"params' Vmax = b P0 / a = {params.Vmax_L0_s!r} L0/s in Lopt/s"),
                    ("Af", thelen_curves.Af, af, "params' a/P0")):
                if not math.isclose(given, own, rel_tol=1e-9):
                    raise ParameterError(
                        f"{owner}: thelen_curves.{what} = {given!r} differs from {rule} = {own!r}; set a_mN_mm2 = "
                        f"Af × P0 and b_L0_s = Af × max_contraction_velocity × Lopt (attach_muscle does)")
        c = thelen_curves or ThelenCurves(max_contraction_velocity=vmax_lopt, Af=af)
        thelen_curves = c
        force_length_shape, eccentric_force_ratio = c.KshapeActive, c.Flen  # dynprm[8], gainprm[1]
        curve = (family, c.FmaxMuscleStrain, c.KshapePassive, c.minimum_activation, c.fv_linear_extrap_threshold)
    elif family == FAMILY_MILLARD:
        vmax_lopt = params.Vmax_L0_s / lopt
        _check_curves_vmax(owner, "millard_curves", millard_curves, params, vmax_lopt)
        c = millard_curves or MillardCurves(max_contraction_velocity=vmax_lopt)
        eccentric_force_ratio = c.max_eccentric_velocity_force_multiplier  # gainprm[1]
        # gainprm[7:10] = e_P, beta, transition; gainprm[5] = minimum_activation (kernel_constants' fvmax)
        curve = (family, c.passive_fiber_strain_at_one_norm_force, c.fiber_damping, c.transition_norm_fiber_length,
                 c.minimum_activation)
    elif mujoco_curves is None:
        curve = (family, 0.0, 0.0, 0.0, 0.0)
    else:
        curve = (
        family, mujoco_curves.fpmax, mujoco_curves.lmin if family == FAMILY_MUJOCO else 0.0, mujoco_curves.lmax,
        mujoco_curves.fvmax if family == FAMILY_MUJOCO else 0.0)
    F = _positive("force_scale_N", force_scale_N, "N per mN/mm²", owner)
    X = _positive("length_scale_m", length_scale_m, "m per L0", owner)
    mass = 0.0 if mass_kg is None else _positive("mass_kg", mass_kg, "kg", owner)
    def constants(length_ref: float) -> tuple[list[float], list[float], list[float]]:
        return kernel_constants(params, heat_model, length_ref, activation, float(force_length_shape) or offset, lopt,
                                float(eccentric_force_ratio), F, X, *curve, implicit, update_code, pennation,
                                tendon_code)

    length_ref_L0 = float(length_ref_L0)
    dynprm, gainprm, biasprm = constants(length_ref_L0)
    if initial_activation is not None:  # s = 0 at the equilibrium: L_ref shorter by its CE shortening there
        from hill_mj.engine.actuator import velocity_law  # here: hill_mj.engine.actuator imports this module
        from hill_mj.engine.equilibrium import balance_shortening

        x = balance_shortening(velocity_law(dynprm, gainprm, _tendon_slots(tendon_code, biasprm)),
                               start_length - length_ref_L0, 0.0,
                               float(initial_activation), owner=owner)
        length_ref_L0 -= x
        dynprm, gainprm, biasprm = constants(length_ref_L0)

    act = spec.actuator(name) if replace else spec.add_actuator(name=name)
    act.trntype, act.target = mujoco.mjtTrn.mjTRN_TENDON, tendon
    act.gear = [1.0, 0, 0, 0, 0, 0]
    act.dyntype, act.gaintype, act.biastype = mujoco.mjtDyn.mjDYN_USER, mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
    if tendon_code != TENDON_LINEAR:  # the force slot: force = gainprm[0] act[last], biasprm[0:3] the tendon's
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
    act.actdim = (3 if activation is not None else 2) + (tendon_code != TENDON_LINEAR)
    act.dynprm, act.gainprm, act.biasprm = dynprm, gainprm, biasprm
    # A muscle pulls (force <= 0), at most FORCE_LIMIT; a replaced actuator's own forcerange, if it had one, narrows
    # that (MuJoCo clamps its muscle's force to it, after gain and bias, as it clamps this one's)
    low, high = -FORCE_LIMIT, 0.0
    if replace and act.forcelimited != mujoco.mjtLimited.mjLIMITED_FALSE and act.forcerange[0] < act.forcerange[1]:
        low, high = max(low, float(act.forcerange[0])), min(high, float(act.forcerange[1]))
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [low, high]
    act.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE
    act.actearly = implicit
    if activation is not None or follows:
        # A replaced actuator keeps a ctrlrange of its own (MuJoCo's muscle sees its ctrl clamped to it, as the
        # Hill update does: hill_mj.engine.actuator.excitation); otherwise excitations are limited to [0, 1].
        own_range = replace and act.ctrllimited != mujoco.mjtLimited.mjLIMITED_FALSE and act.ctrlrange[0] < act.ctrlrange[1]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        if not own_range:
            act.ctrlrange = [0.0, 1.0]

    record = [getattr(params, f.name) for f in dataclasses.fields(HillParams)] + [
        length_ref_L0, heat_model.code, *heat_model.numeric(),
        *((activation.tau_act_s, activation.tau_deact_s) if activation else (0.0, 0.0)),
        float(force_length_shape), lopt, float(eccentric_force_ratio), F, X, mass, *curve, float(implicit),
        update_code, offset, activation.smoothing_width if activation else 0.0, pennation, tendon_code,
    ]
    if degroote_law:  # the numeric's activation_smoothing holds De Groote's b for its law
        record[NUMERIC_FIELDS.index("activation_smoothing")] = activation.smoothing
    spec.add_numeric(name=NUMERIC_PREFIX + name, data=[NUMERIC_VERSION, *record])
    from hill_mj.engine.plugin import add_marker  # here: hill_mj.engine.plugin imports this module

    add_marker(spec)  # plain MuJoCo refuses the model, and stepping it without hill_mj's update fails


@dataclasses.dataclass(frozen=True)
class Muscle:
    """One Hill muscle of a compiled model: where its state lives and its parameters.

    The accessors read an ``MjData`` whose position stage is current (after ``mj_forward`` or
    ``mj_step``'s own forward pass). Those without a unit in their name use the Hill model's
    normalised units (L0, mN/mm²); the ``_N``, ``_m`` and ``_J`` ones are physical.
    """

    name: str
    params: HillParams
    heat_model: HeatModel
    length_ref_L0: float
    activation: Activation | None
    force_length_shape: float
    optimal_length_L0: float
    eccentric_force_ratio: float
    force_scale_N: float
    length_scale_m: float
    mass_kg: float | None
    curves: str  # the curve family (hill_mj.physics.curves)
    mujoco_curves: MuJoCoCurves | None  # the mujoco family's curves, or the hill family's passive element
    implicit: bool  # backward-Euler update (actearly) rather than explicit
    activation_update: str  # "euler" (MuJoCo's) or "exact"; "log-rk4" (De Groote's law); "excitation": no dynamics, A = u
    actuator: int  # the muscle's actuator: its ctrl is the excitation, its force the SE force
    ce_adr: int  # index in d.act (and d.act_dot) of the CE shortening s = Lce_ref - Lce
    heat_adr: int  # index in d.act of H
    activation_adr: int  # index in d.act of the activation A, else -1
    degroote_curves: DeGrooteCurves | None = None  # the degroote2016 family's curves
    pennation_angle_rad: float = 0.0  # pennation angle at optimal fibre length, rad (hill_mj.physics.pennation)
    thelen_curves: ThelenCurves | None = None  # the thelen2003 family's curves
    tendon_curve: str = "linear"  # the SE's force-strain curve (TENDON_CURVES)
    force_adr: int = -1  # index in d.act of the SE stress z (the force slot) of a nonlinear tendon, else -1
    millard_curves: MillardCurves | None = None  # the millard2012 family's curves
    ctrl_adr: int = -1  # index in d.ctrl of the excitation (MuJoCo >= 4.1: actuator_ctrladr), -1: d.ctrl[actuator]
    ctrl_range: tuple[float, float] | None = None  # the ctrlrange the excitation is clamped to, if ctrllimited

    def tendon_stress(self, stretch_L0: float) -> float:
        """The SE stress, mN/mm², at SE stretch ``stretch_L0`` = Lse - Lse0 (L0), tension only: alpha
        times it (linear) or P0 FT(1 + stretch / Lse0) (De Groote's, hill_mj.physics.curves.degroote_tendon_force)."""
        p = self.params
        if self.tendon_curve == "rigid":
            raise ModelError(f"Hill muscle {self.name!r}: a rigid tendon never stretches, its stress is the fibre's "
                             f"force at the MTU's length, velocity and activation (its force slot, d.act[force_adr], "
                             f"hill_mj.engine.actuator.rigid_stress), not a function of the stretch")
        if self.tendon_curve == "linear":
            P = p.alpha_mN_mm2_per_L0 * stretch_L0
        elif self.tendon_curve == "millard2012":
            P = p.P0_mN_mm2 * float(millard_tendon_force(1.0 + stretch_L0 / p.Lse0_L0,
                                                         p.P0_mN_mm2 / (p.alpha_mN_mm2_per_L0 * p.Lse0_L0)))
        elif self.tendon_curve == "thelen2003":
            P = p.P0_mN_mm2 * float(thelen_tendon_force(1.0 + stretch_L0 / p.Lse0_L0,
                                                        p.P0_mN_mm2 / (p.alpha_mN_mm2_per_L0 * p.Lse0_L0)))
        else:
            P = p.P0_mN_mm2 * float(degroote_tendon_force(1.0 + stretch_L0 / p.Lse0_L0,
                                                          p.P0_mN_mm2 / (p.alpha_mN_mm2_per_L0 * p.Lse0_L0)))
        return P if P > 0.0 else 0.0

    @property
    def max_force_N(self) -> float:
        """Maximal isometric force F0, N (P0 times the force scale)."""
        return self.params.P0_mN_mm2 * self.force_scale_N

    @property
    def ce_length_ref_L0(self) -> float:
        """CE length at reset (s = 0), L0."""
        return self.length_ref_L0 - self.params.Lse0_L0

    def length(self, d: mujoco.MjData) -> float:
        """MTU (tendon) length L, L0."""
        return float(d.actuator_length[self.actuator]) * (1.0 / self.length_scale_m)

    def ce_length(self, d: mujoco.MjData) -> float:
        """CE length Lce, L0: with pennation, the fibre's length along the tendon, l_M cos(alpha)
        (:meth:`fibre_length` is the fibre's own)."""
        return self.ce_length_ref_L0 - float(d.act[self.ce_adr])

    @property
    def fibre_width_L0(self) -> float:
        """The pennated fibre's constant thickness h = Lopt sin(alpha_opt), L0 (0 without pennation)."""
        return fibre_width(self.optimal_length_L0, self.pennation_angle_rad)

    def _geometry(self, d: mujoco.MjData) -> tuple[float, float]:
        h, lp = self.fibre_width_L0, self.ce_length(d)
        return fibre_geometry(lp, h) if h > 0.0 else (lp, 1.0)

    def fibre_length(self, d: mujoco.MjData) -> float:
        """Fibre length l_M, L0: sqrt(Lce² + h²) with pennation (:mod:`hill_mj.physics.pennation`), else Lce."""
        return self._geometry(d)[0]

    def pennation_rad(self, d: mujoco.MjData) -> float:
        """The fibre's present pennation angle, rad (0 without pennation)."""
        return math.acos(min(self._geometry(d)[1], 1.0))

    def fibre_velocity(self, d: mujoco.MjData) -> float:
        """Fibre shortening velocity v_M = v_ce cos(alpha), L0/s, at the present act (:meth:`ce_velocity`
        is that of the fibre's projection on the tendon)."""
        return self.ce_velocity(d) * self._geometry(d)[1]

    def se_length(self, d: mujoco.MjData) -> float:
        """SE length Lse = L - Lce, L0."""
        return self.length(d) - self.ce_length(d)

    def force(self, d: mujoco.MjData) -> float:
        """SE (= muscle) force P >= 0, mN/mm², as MuJoCo applied it."""
        return -float(d.actuator_force[self.actuator]) / self.force_scale_N

    def ce_velocity(self, d: mujoco.MjData) -> float:
        """CE shortening velocity v_ce, L0/s, as the callback last wrote it (d.act_dot)."""
        return float(d.act_dot[self.ce_adr])

    def heat(self, d: mujoco.MjData) -> float:
        """Heat produced since reset, mN/mm²·L0 (see :func:`hill_mj.physics.energetics.to_mJ_per_g`)."""
        return float(d.act[self.heat_adr])

    @property
    def follows_excitation(self) -> bool:
        """Whether the activation is the excitation, A = u (``activation=EXCITATION``: no dynamics)."""
        return self.activation_update == EXCITATION

    def excitation(self, d: mujoco.MjData) -> float:
        """The excitation u in [0, 1] as the Hill update reads it (:func:`hill_mj.engine.actuator.excitation`): the
        actuator's ctrl clamped to its ctrlrange (if ctrllimited, and clamping was enabled when the model was read),
        then to [0, 1]."""
        return clamp_excitation(float(d.ctrl[self.actuator if self.ctrl_adr < 0 else self.ctrl_adr]), self.ctrl_range)

    def activation_level(self, d: mujoco.MjData) -> float:
        """Activation A in [0, 1] (1 for a muscle without activation dynamics; the clipped ctrl for
        one whose activation follows its excitation)."""
        if self.follows_excitation:
            return self.excitation(d)
        return 1.0 if self.activation_adr < 0 else float(d.act[self.activation_adr])

    def force_N(self, d: mujoco.MjData) -> float:
        """Muscle (tendon) force, N."""
        return -float(d.actuator_force[self.actuator])

    def length_m(self, d: mujoco.MjData) -> float:
        """MTU (tendon) length, m."""
        return float(d.actuator_length[self.actuator])

    def ce_length_m(self, d: mujoco.MjData) -> float:
        """CE length along the tendon, m (the fibre length without pennation)."""
        return self.ce_length(d) * self.length_scale_m

    def fibre_length_m(self, d: mujoco.MjData) -> float:
        """Fibre length l_M, m (:meth:`fibre_length`)."""
        return self.fibre_length(d) * self.length_scale_m

    def ce_velocity_m_s(self, d: mujoco.MjData) -> float:
        """CE shortening velocity along the tendon, m/s (the fibre's without pennation)."""
        return self.ce_velocity(d) * self.length_scale_m

    def heat_J(self, d: mujoco.MjData) -> float:
        """Heat produced since reset, J."""
        return self.heat(d) * self.force_scale_N * self.length_scale_m


def ctrl_clamp_range(model: mujoco.MjModel, i: int) -> tuple[float, float] | None:
    """The range MuJoCo clamps actuator i's ctrl to (mj_fwdActuation): its ctrlrange if ctrllimited and clamping
    is enabled (no mjDSBL_CLAMPCTRL), else None."""
    if model.actuator_ctrllimited[i] and not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL:
        lo, hi = model.actuator_ctrlrange[i]
        return float(lo), float(hi)
    return None


def clamp_excitation(u: float, ctrl_range: tuple[float, float] | None) -> float:
    """A Hill muscle's excitation from its ctrl u, as MuJoCo's muscle sees it: clamped to ``ctrl_range`` (None:
    not at all), then to [0, 1] (mju_muscleDynamics)."""
    if ctrl_range is not None:
        lo, hi = ctrl_range
        u = lo if u < lo else (hi if u > hi else u)
    return 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)


def _check(condition: bool, numeric_name: str, what: str) -> None:
    if not condition:
        raise ModelError(f"Hill muscle {numeric_name[len(NUMERIC_PREFIX):]!r}: {what}; build muscles with "
                         f"hill_mj.add_muscle (or attach_muscle / convert_muscles) rather than editing them")


def _close(a, b) -> bool:
    return bool(np.allclose(a, b, rtol=_MJCF_RTOL, atol=0.0))


def muscles(model: mujoco.MjModel) -> tuple[Muscle, ...]:
    """Every Hill muscle of ``model``, in the order their numerics appear."""
    found = []
    for i in range(model.nnumeric):
        numeric_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i)
        if not numeric_name or not numeric_name.startswith(NUMERIC_PREFIX):
            continue
        name = numeric_name[len(NUMERIC_PREFIX):]
        adr, size = model.numeric_adr[i], model.numeric_size[i]
        data = model.numeric_data[adr:adr + size]
        # 7: no tendon_curve; 5, 6: nor pennation
        fields = {NUMERIC_VERSION: NUMERIC_FIELDS, 7.0: NUMERIC_FIELDS[:-1]}.get(data[0] if size else None,
                                                                               NUMERIC_FIELDS[:-2])
        if size != 1 + len(fields) or data[0] not in _LOADABLE_VERSIONS:
            raise ModelError(
                f"numeric {numeric_name!r} has {size} values (version {data[0] if size else '?'}); "
                f"hill_mj expects {1 + len(NUMERIC_FIELDS)}: version {NUMERIC_VERSION:g}, "
                f"{', '.join(NUMERIC_FIELDS)}; rebuild the muscle with this hill_mj"
            )
        values = {"pennation_angle_rad": 0.0, "tendon_curve": TENDON_LINEAR,
                  **dict(zip(fields, (float(x) for x in data[1:])))}
        if data[0] == 5.0 and values["heat_model"] == HEAT_UMBERGER:
            raise ModelError(
                f"numeric {numeric_name!r} was written by an older hill_mj (numeric version 5), whose "
                f"umberger2003 heat model had none of OpenSim's options (force-length dependence, Bhargava "
                f"recruitment, non-negative total power, the 1 W/kg floor as an option); rebuild the muscle "
                f"with this hill_mj (add_muscle / attach_muscle with heat_model=hill_mj.physics.energetics.Umberger2003(r))"
            )
        record = {f.name: values[f.name] for f in dataclasses.fields(HillParams)}
        try:
            params = HillParams(**record)
            heat_model = from_numeric(values["heat_model"], (values["heat_p1"], values["heat_p2"], values["heat_p3"]))
            taus, smoothing = (values["tau_act_s"], values["tau_deact_s"]), values["activation_smoothing"]
            if not (taus[0] > 0 or taus[1] > 0):
                activation = None
            elif values["activation_update"] == ACTIVATION_LOG_RK4:  # De Groote's law: its b
                activation = Activation(*taus, law="degroote2016", smoothing=smoothing)
            else:  # MuJoCo's: its smoothing width
                activation = Activation(*taus, smoothing)
        except ParameterError as exc:
            raise ModelError(f"numeric {numeric_name!r}: {exc}") from None
        length_ref, shape, lopt = values["length_ref_L0"], values["force_length_shape"], values["optimal_length_L0"]
        ecc, F, X = values["eccentric_force_ratio"], values["force_scale_N"], values["length_scale_m"]
        family, fpmax, lmin, lmax, fvmax = (values[f] for f in ("curve_family", "fpmax", "lmin", "lmax", "fvmax"))
        pennation = values["pennation_angle_rad"]
        _check(0.0 <= pennation < 0.5 * math.pi and (pennation == 0.0 or family in (FAMILY_DEGROOTE, FAMILY_THELEN,
                                                                                      FAMILY_MILLARD)),
               numeric_name, f"pennation_angle_rad = {pennation!r} must be in [0, pi/2), and 0 unless the family is "
               f"one of {PENNATION_FAMILIES}")
        implicit = values["implicit"] == 1.0
        tendons = {code: name for name, code in TENDON_CURVES.items()}
        _check(values["tendon_curve"] in tendons and (
            values["tendon_curve"] == TENDON_LINEAR or (implicit and family in [
                FAMILY_CODES[f] for f in _TENDON_FAMILIES[tendons[values["tendon_curve"]]]])), numeric_name,
               f"tendon_curve code {values['tendon_curve']!r} is not one of {TENDON_CURVES}, or is nonlinear for a "
               f"muscle not of its family ({_TENDON_FAMILIES}) with the backward-Euler update")
        tendon_code = values["tendon_curve"]
        nonlinear = tendon_code != TENDON_LINEAR
        updates = {code: name for name, code in _ACTIVATION_CODES.items()}
        _check(values["activation_update"] in updates, numeric_name,
               f"activation_update code {values['activation_update']!r} is not one of {_ACTIVATION_CODES}")
        _check(not (activation and values["activation_update"] == ACTIVATION_EXCITATION), numeric_name,
               "activation_update 'excitation' (A = u) excludes activation time constants")
        _check(activation is not None or values["activation_update"] != ACTIVATION_LOG_RK4, numeric_name,
               "activation_update 'log-rk4' (De Groote's law) needs activation time constants")
        activation_update = updates[values["activation_update"]]
        names = {code: name for name, code in FAMILY_CODES.items()}
        _check(family in names, numeric_name, f"curve family code {family!r} is not one of {FAMILY_CODES}")
        curves = names[family]
        offset = values["length_offset"]
        degroote_curves = thelen_curves = millard_curves = None
        if family == FAMILY_MILLARD:
            try:
                millard_curves = MillardCurves(
                    max_contraction_velocity=params.Vmax_L0_s / lopt, fiber_damping=lmin, minimum_activation=fvmax,
                    passive_fiber_strain_at_one_norm_force=fpmax,
                    tendon_strain_at_one_norm_force=params.P0_mN_mm2 / (params.alpha_mN_mm2_per_L0 * params.Lse0_L0),
                    max_eccentric_velocity_force_multiplier=ecc, transition_norm_fiber_length=lmax)
            except ParameterError as exc:
                raise ModelError(f"numeric {numeric_name!r}: {exc}") from None
            mujoco_curves = None
        elif family == FAMILY_THELEN:
            try:
                thelen_curves = ThelenCurves(
                    max_contraction_velocity=params.Vmax_L0_s / lopt, FmaxMuscleStrain=fpmax, KshapeActive=shape,
                    KshapePassive=lmin, Af=params.a_mN_mm2 / params.P0_mN_mm2, Flen=ecc,
                    fv_linear_extrap_threshold=fvmax, minimum_activation=lmax,
                    FmaxTendonStrain=params.P0_mN_mm2 / (params.alpha_mN_mm2_per_L0 * params.Lse0_L0))
            except ParameterError as exc:
                raise ModelError(f"numeric {numeric_name!r}: {exc}") from None
            mujoco_curves = None
        elif family == FAMILY_DEGROOTE:
            try:
                degroote_curves = DeGrooteCurves(params.Vmax_L0_s / lopt, fpmax, lmin, lmax,
                                                 params.P0_mN_mm2 / (params.alpha_mN_mm2_per_L0 * params.Lse0_L0))
            except ParameterError as exc:
                raise ModelError(f"numeric {numeric_name!r}: {exc}") from None
            mujoco_curves = None
        elif family == FAMILY_MUJOCO:
            mujoco_curves = MuJoCoCurves(lmin=lmin, lmax=lmax, vmax_Lopt_s=params.Vmax_L0_s / lopt, fpmax=fpmax,
                                         fvmax=fvmax, length_offset=offset)
        elif fpmax > 0:
            mujoco_curves = MuJoCoCurves(lmax=lmax, fpmax=fpmax)
        else:
            mujoco_curves = None

        k = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if k < 0:
            raise ModelError(f"numeric {numeric_name!r} describes a Hill muscle, but actuator {name!r} is missing")
        actdim = (3 if activation else 2) + nonlinear
        bias = mujoco.mjtBias.mjBIAS_NONE if nonlinear else mujoco.mjtBias.mjBIAS_AFFINE
        _check(model.actuator_dyntype[k] == mujoco.mjtDyn.mjDYN_USER and model.actuator_actnum[k] == actdim
               and model.actuator_gaintype[k] == mujoco.mjtGain.mjGAIN_FIXED
               and model.actuator_biastype[k] == bias
               and model.actuator_trntype[k] == mujoco.mjtTrn.mjTRN_TENDON, numeric_name,
               f"actuator {name!r} must act on a tendon with dyntype user, actdim {actdim}, a fixed gain "
               f"and {'no bias (its tendon is nonlinear)' if nonlinear else 'an affine bias'}")
        # MuJoCo's own SE force, and the constants the callback reads, must both match the record.
        expected = kernel_constants(params, heat_model, length_ref, activation, shape or offset, lopt, ecc, F, X,
                                    family, fpmax, lmin, lmax, fvmax, implicit, _ACTIVATION_CODES[activation_update],
                                    pennation, tendon_code)
        _check(bool(model.actuator_actearly[k]) == implicit, numeric_name,
               f"actuator {name!r} has actearly = {bool(model.actuator_actearly[k])}, but its numeric says "
               f"implicit = {implicit} (actearly is on exactly for the backward-Euler update)")
        gain, bias = float(model.actuator_gainprm[k, 0]), model.actuator_biasprm[k, :3]
        _check(_close([gain, *bias], [expected[1][0], *expected[2][:3]]), numeric_name,
               f"gainprm[0] = {gain!r} and biasprm[:3] = {bias.tolist()} do not match alpha = "
               f"{params.alpha_mN_mm2_per_L0!r}, L_ref = {length_ref!r}, F = {F!r}, X = {X!r} (expected "
               + ("-F and [tendon code, Lse0, kT or e_T]" if nonlinear else "-alpha F and [alpha F L_ref, -alpha F / X, 0]")
               + ")")
        _check(all(_close(getattr(model, f"actuator_{kind}prm")[k], prm)
                   for kind, prm in zip(("dyn", "gain", "bias"), expected)), numeric_name,
               "the constants in its actuator's dynprm, gainprm and biasprm do not match its numeric")
        first = int(model.actuator_actadr[k])
        found.append(
            Muscle(
                name=name,
                params=params,
                heat_model=heat_model,
                length_ref_L0=length_ref,
                activation=activation,
                force_length_shape=shape,
                optimal_length_L0=lopt,
                eccentric_force_ratio=ecc,
                force_scale_N=F,
                length_scale_m=X,
                mass_kg=values["mass_kg"] or None,
                curves=curves,
                mujoco_curves=mujoco_curves,
                implicit=implicit,
                activation_update=activation_update,
                actuator=k,
                ce_adr=first + actdim - 1 - nonlinear,
                heat_adr=first + actdim - 2 - nonlinear,
                activation_adr=first if activation else -1,
                degroote_curves=degroote_curves,
                pennation_angle_rad=pennation,
                thelen_curves=thelen_curves,
                tendon_curve=tendons[tendon_code],
                force_adr=first + actdim - 1 if nonlinear else -1,
                millard_curves=millard_curves,
                ctrl_adr=int(model.actuator_ctrladr[k]) if hasattr(model, "actuator_ctrladr") else k,
                ctrl_range=ctrl_clamp_range(model, k),
            )
        )
    return tuple(found)


def _tendon_slots(code: float, biasprm) -> tuple[float, float, float]:
    """The tendon constants a velocity law carries (:func:`hill_mj.engine.actuator.velocity_law`): biasprm[0:3]
    = (code, Lse0, kT) for a nonlinear tendon, (0, 0, 0) for the linear one (whose biasprm[0:3] are
    MuJoCo's affine bias)."""
    return (float(biasprm[0]), float(biasprm[1]), float(biasprm[2])) if code != TENDON_LINEAR else (0.0, 0.0, 0.0)


def tendon_slots(model: mujoco.MjModel, i: int) -> tuple[float, float, float]:
    """:func:`_tendon_slots` of actuator ``i`` of a compiled model (nonlinear: biastype none)."""
    nonlinear = model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_NONE
    return _tendon_slots(model.actuator_biasprm[i, 0] if nonlinear else TENDON_LINEAR, model.actuator_biasprm[i])


def muscle(model: mujoco.MjModel, name: str) -> Muscle:
    """The Hill muscle called ``name`` in ``model``."""
    table = muscles(model)
    for m in table:
        if m.name == name:
            return m
    raise ModelError(
        f"no Hill muscle {name!r} in the model; its Hill muscles are: "
        f"{', '.join(repr(m.name) for m in table) or '(none)'}"
    )


def selected_muscles(model: mujoco.MjModel, names: list[str] | str | None, owner: str) -> tuple[Muscle, ...]:
    """The Hill muscles of ``model`` (:func:`muscles`) named in ``names`` (one name, a list, or None:
    all), or a ModelError from ``owner`` naming those the model does not have."""
    table = muscles(model)
    if names is None:
        return table
    if isinstance(names, str):
        names = [names]
    known = {mu.name for mu in table}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ModelError(f"{owner}: no Hill muscle {', '.join(repr(n) for n in unknown)} in the model; its "
                         f"Hill muscles are: {', '.join(repr(n) for n in sorted(known)) or '(none)'}")
    return tuple(mu for mu in table if mu.name in names)


def relax(model: mujoco.MjModel, data: mujoco.MjData, names: list[str] | str | None = None) -> None:
    """Put Hill muscles (all, or those in ``names``) at rest in ``data``'s current pose.

    A muscle at rest has no activation and its SE carries what its passive element pulls (nothing
    without one: the SE is just taut, s = L_ref - L): :func:`rest_shortening`. Muscles are built at
    rest in the model's initial pose (``mj_resetData`` restores that); call this after posing a
    model elsewhere (``qpos``), before stepping, or the first step meets an SE stretched or slack
    by the change in tendon length. The heat stays as it was. Positions are brought up to date
    first (``mj_fwdPosition``). This rest is the equilibrium at activation 0; for one at any
    activation (or with the MTU moving), :func:`hill_mj.equilibrate`.
    """
    from hill_mj.engine.equilibrium import slot_stress  # here: hill_mj.engine.equilibrium imports this module

    table = selected_muscles(model, names, "relax")
    mujoco.mj_fwdPosition(model, data)
    for mu in table:
        length = mu.length(data)
        data.act[mu.ce_adr] = s = rest_shortening(mu, length)
        if mu.force_adr >= 0:  # the force slot: the SE stress at that state
            data.act[mu.force_adr] = slot_stress(model, mu, length, s, 0.0, 0.0)
        if mu.activation_adr >= 0:
            data.act[mu.activation_adr] = 0.0


def rest_shortening(mu: Muscle, length_L0: float) -> float:
    """The CE shortening s, L0, of a relaxed muscle at rest at MTU length ``length_L0``: its SE
    stress alpha (L - L_ref + s), tension only, equals its passive element's P0 fpmax FP(Lce/Lopt),
    Lce = Lce_ref - s (:mod:`hill_mj.physics.curves`). The left side rises with s and the right falls, so
    the root is unique; without a passive element it is s = L_ref - L (the SE just taut). A nonlinear
    tendon (``tendon_curve``) has its own stress, P_T(L - L_ref + s), on the left."""
    taut = mu.length_ref_L0 - length_L0
    if mu.tendon_curve == "rigid":  # the fibre where the MTU puts it, at any activation
        return taut
    if mu.tendon_curve == "degroote2016":  # the balance of the muscle's own law (with its tendon) at A = 0
        from hill_mj.engine.actuator import velocity_law  # here: hill_mj.engine.actuator imports this module
        from hill_mj.engine.equilibrium import balance_shortening

        c = mu.degroote_curves
        dynprm, gainprm, biasprm = kernel_constants(
            mu.params, mu.heat_model, mu.length_ref_L0, mu.activation, 0.0, mu.optimal_length_L0, 0.0,
            mu.force_scale_N, mu.length_scale_m, FAMILY_DEGROOTE, c.passive_fiber_strain_at_one_norm_force,
            c.active_force_width_scale, c.fiber_damping, 0.0, mu.implicit, pennation=mu.pennation_angle_rad,
            tendon=TENDON_CURVES[mu.tendon_curve])
        law = velocity_law(dynprm, gainprm, _tendon_slots(TENDON_CURVES[mu.tendon_curve], biasprm))
        return balance_shortening(law, length_L0 - mu.length_ref_L0, 0.0, 0.0, owner=f"rest of Hill muscle {mu.name!r}")
    if mu.millard_curves is not None:  # Millard's fibre has its minimum activation too: its balance at A = 0
        from hill_mj.engine.actuator import velocity_law  # here: hill_mj.engine.actuator imports this module
        from hill_mj.engine.equilibrium import balance_shortening

        c, tendon = mu.millard_curves, TENDON_CURVES[mu.tendon_curve]
        dynprm, gainprm, biasprm = kernel_constants(
            mu.params, mu.heat_model, mu.length_ref_L0, mu.activation, 0.0, mu.optimal_length_L0,
            c.max_eccentric_velocity_force_multiplier, mu.force_scale_N, mu.length_scale_m, FAMILY_MILLARD,
            c.passive_fiber_strain_at_one_norm_force, c.fiber_damping, c.transition_norm_fiber_length,
            c.minimum_activation, mu.implicit, pennation=mu.pennation_angle_rad, tendon=tendon)
        law = velocity_law(dynprm, gainprm, _tendon_slots(tendon, biasprm))
        return balance_shortening(law, length_L0 - mu.length_ref_L0, 0.0, 0.0, owner=f"rest of Hill muscle {mu.name!r}")
    if mu.thelen_curves is not None:  # Thelen's fibre is never fully relaxed (minimum_activation): its balance at A = 0
        from hill_mj.engine.actuator import velocity_law  # here: hill_mj.engine.actuator imports this module
        from hill_mj.engine.equilibrium import balance_shortening

        tendon = TENDON_CURVES[mu.tendon_curve]
        dynprm, gainprm, biasprm = kernel_constants(
            mu.params, mu.heat_model, mu.length_ref_L0, mu.activation, mu.force_length_shape, mu.optimal_length_L0,
            mu.eccentric_force_ratio, mu.force_scale_N, mu.length_scale_m, FAMILY_THELEN,
            mu.thelen_curves.FmaxMuscleStrain, mu.thelen_curves.KshapePassive, mu.thelen_curves.minimum_activation,
            mu.thelen_curves.fv_linear_extrap_threshold, mu.implicit, pennation=mu.pennation_angle_rad, tendon=tendon)
        law = velocity_law(dynprm, gainprm, _tendon_slots(tendon, biasprm))
        return balance_shortening(law, length_L0 - mu.length_ref_L0, 0.0, 0.0, owner=f"rest of Hill muscle {mu.name!r}")
    c = mu.degroote_curves or mu.mujoco_curves
    if c is None or (isinstance(c, MuJoCoCurves) and c.fpmax == 0.0):
        return taut
    # With the SE just taut (s = taut) the fibre is Lce_ref - taut long; carrying P it is P / alpha shorter.
    alpha = mu.params.alpha_mN_mm2_per_L0
    P = passive_rest_stress(mu.ce_length_ref_L0 - taut, mu.optimal_length_L0, mu.params.P0_mN_mm2, alpha, c,
                            fibre_width_L0=mu.fibre_width_L0)
    return taut + P / alpha


#: Largest rate of the fibre–tendon loop times the time step that hill_mj accepts without a
#: warning: an explicit Euler step multiplies the distance to the isometric force by
#: (1 - rate × dt), so beyond 1 the force overshoots, beyond 2 it diverges (see :func:`check_time_step`).
MAX_RATE_TIMES_STEP = 1.0


def loop_rate_per_s(mu: Muscle) -> float:
    """The rate, 1/s, at which a muscle's SE force settles onto its isometric force: with
    dP/dt = alpha (dL/dt + v_ce(P)), alpha |dv_ce/dP| at P = P0, which on Hill's hyperbola is
    alpha b / (a + P0) (with the lengthening branch's floor, at least 1 / YIELD_TIME_S), and on
    MuJoCo's curves alpha vmax / (P0 (2 + beta)) at full activation (Thelen's: Hill's, its shortening
    branch being Hill's hyperbola) (FV'(0) = 2; faster at lower
    activation, 2 q in place of 2). An explicit step longer than 1/rate overshoots the isometric
    force, beyond 2/rate it diverges; the backward-Euler update (``implicit``) has no such limit.
    (Near P = 0 the loop is faster still, but there the tension-only SE bounds any overshoot.)"""
    p = mu.params
    if mu.curves == "degroote2016":  # FV'(0) = d1 d2 / sqrt(1 + d3²); pennation: dv_p/dP = dv_M/dF_M / cos²
        slope = DEGROOTE_D1 * DEGROOTE_D2 / math.sqrt(1.0 + DEGROOTE_D3 * DEGROOTE_D3)
        cos2 = math.cos(mu.pennation_angle_rad) ** 2
        return p.alpha_mN_mm2_per_L0 * p.Vmax_L0_s / (p.P0_mN_mm2 * (slope + mu.degroote_curves.fiber_damping) * cos2)
    if mu.curves == "millard2012":  # FV'(0) = the isometric slope, plus the damping; pennation as De Groote's
        cos2 = math.cos(mu.pennation_angle_rad) ** 2
        return p.alpha_mN_mm2_per_L0 * p.Vmax_L0_s / (p.P0_mN_mm2 * (MILLARD_FV_ISO + mu.millard_curves.fiber_damping)
                                                      * cos2)
    if mu.curves == "mujoco":  # |dv/dP| at P0: vmax / (P0 (FV'(0) + beta)), FV'(0) = 2
        return p.alpha_mN_mm2_per_L0 * p.Vmax_L0_s / (p.P0_mN_mm2 * (2.0 + MUJOCO_FIBER_DAMPING))
    rate = p.alpha_mN_mm2_per_L0 * p.b_L0_s / (p.a_mN_mm2 + p.P0_mN_mm2)
    if mu.curves == "thelen2003":  # Thelen's shortening branch is Hill's hyperbola (a = Af P0, b = Af vmax);
        return rate / math.cos(mu.pennation_angle_rad) ** 2  # pennation: dv_p/dP = dv_M/dF_M / cos²
    return max(rate, 1.0 / YIELD_TIME_S) if mu.eccentric_force_ratio > 0 else rate


def check_time_step(model: mujoco.MjModel) -> list[str]:
    """One message per Hill muscle whose fibre–tendon loop is too fast for the model's time step
    (:func:`loop_rate_per_s` × timestep > :data:`MAX_RATE_TIMES_STEP`); empty if all are fine.
    Such a muscle's force overshoots and oscillates, or diverges, without any MuJoCo warning.
    Muscles with the backward-Euler update (``implicit``) are stable at any time step and pass."""
    dt = float(model.opt.timestep)
    problems = []
    for mu in muscles(model):
        if mu.implicit:
            continue
        rate = loop_rate_per_s(mu)
        if rate * dt > MAX_RATE_TIMES_STEP:
            problems.append(
                f"Hill muscle {mu.name!r}: its fibre-tendon loop relaxes in {1e3 / rate:.3g} ms, less than the "
                f"time step of {dt * 1e3:g} ms, so its force will overshoot and oscillate"
                f"{' and diverge' if rate * dt > 2 else ''}; use timestep <= {MAX_RATE_TIMES_STEP / rate * 1e3:.3g} ms, "
                f"a more compliant tendon (a larger tendon_strain or slack length), or the backward-Euler update "
                f"(implicit=True), stable at any time step")
    return problems
