"""Pennation: the constant-thickness (fixed-width) model of a pennate fibre, as OpenSim's MuscleFixedWidthPennationModel.

A pennate fibre of length l_M pulls on its tendon at the pennation angle alpha. The constant-thickness
model keeps the muscle's thickness, the fibre's extent across the tendon, constant as the fibre
shortens (OpenSim: MuscleFixedWidthPennationModel; Millard et al. 2013, J Biomech Eng 135:021005,
eq. 4-6; Zajac 1989, Crit Rev Biomed Eng 17:359):

    h = Lopt sin(alpha_opt)                  the thickness, constant (alpha_opt: OpenSim's
                                             ``pennation_angle_at_optimal``, rad; Lopt the optimal
                                             fibre length)
    l_p = l_M cos(alpha) = sqrt(l_M² - h²)   the fibre's length along the tendon (projected)
    l_M = sqrt(l_p² + h²),  cos(alpha) = l_p / l_M,  sin(alpha) = h / l_M
    F_T = F_M cos(alpha)                     the tendon force: the fibre force's component along it
    v_p = v_M / cos(alpha)                   from l_M dl_M = l_p dl_p (differentiate l_M² = l_p² + h²):
                                             the projected velocity (shortening positive, like v_M)
    F_T v_p = F_M v_M                        so the power through the tendon is the fibre's.

**Which state hill_mj integrates.** A Hill muscle's CE state s (:mod:`hill_mj.engine.model`) is the shortening
of the *projected* fibre, s = Lce_ref - l_p, with Lce_ref the projected length at reset. The MTU is
then l_p + the tendon length, as without pennation, so the tendon (SE) equation stays MuJoCo's own
fixed gain and affine bias, P = alpha_SE (L - L_ref + s), and ds/dt = v_p. The engines map the state
to the fibre once per evaluation of the velocity law: l_M and cos(alpha) from l_p, the fibre stress
F_M = P / cos(alpha) into the family's force balance at l = l_M / Lopt, the fibre velocity v_M it
gives back to v_p = v_M / cos(alpha). Heat models read the fibre, not its projection: v_M, l_M and
F_M (the work rate F_M v_M equals P v_p). Pennation 0 (h = 0) skips all of this, so a muscle without
pennation gives the same bits as before pennation existed.

**The angle's bound.** As l_p goes to 0 the angle goes to pi/2, cos(alpha) to 0, and F_M = P / cos and
v_p = v_M / cos grow without bound. OpenSim's MuscleFixedWidthPennationModel (Millard2012EquilibriumMuscle
and Thelen2003Muscle) stops the fibre at its ``maximum_pennation_angle``, acos(0.1) by default;
OpenSim's DeGrooteFregly2016Muscle has no such bound (its fibre is sqrt(l_p² + h²) at any l_p). hill_mj
bounds the angle at :data:`MAX_PENNATION_ANGLE_RAD` = acos(0.1) for every family: the geometry is
taken at l_p = max(l_p, h cot(alpha_max)), where cos(alpha) = 0.1. It binds only where the fibre is
shorter than h / sin(alpha_max) = 1.005 h: at alpha_opt = 0.5 rad below 0.482 Lopt, where De Groote's
active force-length factor is 0.045; at alpha_opt below 0.2 rad only below OpenSim's DeGroote fibre
domain (0.2 Lopt). Beyond it the fibre's length and angle stay at the bound's while its projection moves
on (v_p = v_M / 0.1), and hill_mj and OpenSim's DeGroote muscle part; no comparison here comes near it
(fibres 0.8-1.2 Lopt).

Where the angle lives: ``dynprm[8]`` of a ``degroote2016`` or ``millard2012`` actuator, ``gainprm[2]`` of a ``thelen2003`` one
(whose velocity cap, always THELEN_SPEED_LIMIT × vmax, the engines rebuild; :mod:`hill_mj.engine.model`), and the
numeric's ``pennation_angle_rad``; :data:`PENNATION_FAMILIES` lists the families with that slot (the others refuse a
pennation angle). The engines carry h = Lopt sin(alpha_opt) (:func:`fibre_width`) as the last constant of
their velocity law (:func:`hill_mj.engine.actuator.law_width`; ``Law.width`` in ``_kernel.c`` and
:mod:`hill_mj.engine.warp`), so that a family's law only calls :func:`fibre_geometry` on its projected length and
divides by cos(alpha) as above: nothing here knows any curve family, and a family that gains a slot for
the angle needs one line in ``law_width`` (and its kernels' copies) and those calls in its branch.

References:
    Millard M, Uchida T, Seth A, Delp SL (2013) J Biomech Eng 135:021005 (the fixed-width model, eq. 4-6).
    OpenSim MuscleFixedWidthPennationModel (opensim-core, OpenSim/Simulation/Model/MuscleFixedWidthPennationModel.h).
    OpenSim DeGrooteFregly2016Muscle (opensim-core, OpenSim/Actuators/DeGrooteFregly2016Muscle.h).
    Zajac FE (1989) Crit Rev Biomed Eng 17:359-411.
"""

from __future__ import annotations

import math

__all__ = ["MAX_PENNATION_ANGLE_RAD", "MIN_PENNATION_COS", "PENNATION_COT_MAX", "fibre_width", "fibre_geometry",
           "fibre_length", "pennation_angle", "projected_length", "check_pennation_angle", "PENNATION_FAMILIES"]

#: cos of the largest pennation angle: OpenSim's MuscleFixedWidthPennationModel default
#: (``maximum_pennation_angle`` = acos(0.1)).
MIN_PENNATION_COS = 0.1
#: The largest pennation angle, rad: acos(0.1) = 1.4706 rad (84.3 deg).
MAX_PENNATION_ANGLE_RAD = math.acos(MIN_PENNATION_COS)
#: cot(MAX_PENNATION_ANGLE_RAD): the shortest projected fibre length is h times this (0.1005 h). The
#: compiled kernel and the Warp kernel hold the same double (hill_mj/engine/_kernel.c PENNATION_COT_MAX).
PENNATION_COT_MAX = MIN_PENNATION_COS / math.sqrt(1.0 - MIN_PENNATION_COS * MIN_PENNATION_COS)
#: The curve families with a slot for the pennation angle (others refuse pennation != 0).
PENNATION_FAMILIES = ("degroote2016", "thelen2003", "millard2012")


def check_pennation_angle(value: object, owner: str) -> float:
    """``value`` as a float if it is an allowed pennation angle at optimal fibre length, rad
    (0 <= alpha_opt < pi/2, finite), else a ParameterError from ``owner`` naming it."""
    from hill_mj.physics.params import ParameterError

    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0.0 <= value < 0.5 * math.pi):
        raise ParameterError(f"{owner}: pennation_angle_rad = {value!r} rad is not allowed: it must be in [0, pi/2) "
                             f"(0: no pennation; OpenSim's pennation_angle_at_optimal)")
    return float(value)


def fibre_width(optimal_length: float, pennation_angle_rad: float) -> float:
    """The constant thickness h = Lopt sin(alpha_opt), in Lopt's unit (0 without pennation)."""
    return optimal_length * math.sin(pennation_angle_rad) if pennation_angle_rad != 0.0 else 0.0


def fibre_geometry(projected: float, width: float) -> tuple[float, float]:
    """(l_M, cos alpha) of a fibre of thickness ``width`` = h > 0 whose length along the tendon is
    ``projected`` (same unit): l_M = sqrt(l_p² + h²), cos = l_p / l_M, with l_p bounded below by
    h PENNATION_COT_MAX (the angle at most MAX_PENNATION_ANGLE_RAD). One scalar, in the operation order
    the compiled and Warp kernels use."""
    shortest = width * PENNATION_COT_MAX
    lp = projected if projected > shortest else shortest
    lm = math.sqrt(lp * lp + width * width)
    return lm, lp / lm


def fibre_length(projected: float, width: float) -> float:
    """The fibre length l_M of :func:`fibre_geometry` (``projected`` itself for width 0)."""
    return fibre_geometry(projected, width)[0] if width > 0.0 else projected


def pennation_angle(projected: float, width: float) -> float:
    """The pennation angle alpha, rad, of :func:`fibre_geometry` (0 for width 0)."""
    return math.acos(fibre_geometry(projected, width)[1]) if width > 0.0 else 0.0


def projected_length(fibre: float, width: float) -> float:
    """The fibre's length along the tendon, sqrt(l_M² - h²), for a fibre ``fibre`` long (l_M >= h)
    of thickness ``width``: the inverse of :func:`fibre_length` where the angle is within its bound."""
    if fibre < width:
        from hill_mj.physics.params import ParameterError

        raise ParameterError(f"projected_length: fibre length {fibre!r} is shorter than the thickness {width!r}")
    return math.sqrt(fibre * fibre - width * width)
