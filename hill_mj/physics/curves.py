"""Curve families of the contractile element: how its force depends on its length and velocity.

A Hill muscle's fibre (CE) and tendon (SE) are in series, so the tendon stress P is also the
fibre's: P = P_passive(Lce) + P_active(Lce, v_ce, A). Each family gives the fibre's *velocity law*,
v_ce as a function of the tendon stress, the fibre length and the activation A (the inverse of its
force–velocity curve); the engines (:mod:`hill_mj.engine.actuator`, ``_kernel.c``) integrate it, explicitly
or by backward Euler (:func:`hill_mj.engine.actuator.solve_backward_euler`). A muscle's family is stored in
its actuator (``gainprm[6]``, :data:`FAMILY_CODES`). Velocities are shortening-positive, lengths in
L0 (the model's length unit), stresses in mN/mm².

``hill`` (code 0): Hill's (1938) hyperbola, today's behaviour
    v_ce = b (q P0 - Pa) / (a + Pa),   q = A f_L(Lce),   Pa = P - P_passive
    with the optional Gaussian force–length f_L = exp(-(Lce/Lopt - 1)² / shape) (Thelen 2003) and
    the optional lengthening branch of :func:`hill_mj.engine.model.add_muscle` (Katz 1939). Where the
    passive element carries more than the tendon (Pa < 0), the CE shortens at least fast enough
    to follow a shortening MTU while the difference relaxes within YIELD_TIME_S (the mirror of the
    lengthening branch's floor); without a passive element this never happens.

``mujoco`` (code 1): MuJoCo's own muscle curves (MuJoCo documentation, "Muscles"; the functions
``mju_muscleGain`` and ``mju_muscleBias``), on the fibre length instead of MuJoCo's rigid-tendon
estimate of it. With x = Lce/Lopt and V = -v_ce / (vmax Lopt) (lengthening positive):

    P = P0 [A FL(x) FV(V) + FP(x)] + beta P0 V                          (force balance)
    (x = Lce/Lopt plus the muscle's ``length_offset``, 0 unless a conversion needed one)
    FL(x): 0 outside [lmin, lmax]; two half-parabolas either side of x = 1 meeting the ends at
           a = (lmin + 1)/2 and c = (1 + lmax)/2: 0.5 ((x - lmin)/(a - lmin))² up to a,
           1 - 0.5 ((1 - x)/(1 - a))² up to 1, 1 - 0.5 ((x - 1)/(c - 1))² up to c,
           0.5 ((lmax - x)/(lmax - c))² up to lmax
    FV(V): 0 for V <= -1, (V + 1)² up to 0, fvmax - (y - V)²/y up to y = fvmax - 1, fvmax beyond
    FP(x): 0 for x <= 1, fpmax 0.5 ((x - 1)/(c - 1))² up to c, fpmax (0.5 + (x - c)/(c - 1)) beyond

    The fibre damping beta (:data:`MUJOCO_FIBER_DAMPING`, 1e-4: 0.01 % of F0 at vmax) is the one
    addition: it makes the velocity law single-valued where MuJoCo's curves are flat (a relaxed
    fibre, FV beyond -1 and y), as Millard et al. (2013) do with their damped fibre. Given P, the
    velocity V solves q FV(V) + beta V = (P - P0 FP)/P0 with q = A FL: piecewise a quadratic or a
    line, solved in closed form (:func:`mujoco_velocity`).

``degroote2016`` (code 2): the analytic curves of De Groote, Kinney, Rao & Fregly (2016), with the
constants and modifications of OpenSim's ``DeGrooteFregly2016Muscle`` (opensim-core,
OpenSim/Actuators/DeGrooteFregly2016Muscle.h: b11 and d1, d4 adjusted so that FL(1) = 1, FV(-1) = 0
and FV(0) = 1; the passive curve shifted to be 0 at the minimum fibre length 0.2 Lopt; the tendon
curve's c2 = 1, c3 = 0.2 so that it is 0 at zero strain). With l = Lce/Lopt and V the normalised
lengthening velocity (units of ``max_contraction_velocity`` Lopt/s, V = -v_ce / vmax):

    P = P0 [A FL(l) FV(V) + FP(l) + beta V]                              (force balance, no pennation;
            with pennation P / cos(alpha) on the left, l the fibre's l_M / Lopt: :mod:`hill_mj.physics.pennation`)
    FL(l) = sum_i b1i exp(-0.5 (y - b2i)² / (b3i + b4i y)²),  y = (l - 1)/w + 1
            (w: ``active_force_width_scale``; b_ji in :data:`DEGROOTE_ACTIVE_FL`)
    FP(l) = (exp(kPE (l - 1)/e0) - exp(kPE (0.2 - 1)/e0)) / (exp(kPE) - exp(kPE (0.2 - 1)/e0)),
            kPE = 4, e0 = ``passive_fiber_strain_at_one_norm_force`` (FP(1 + e0) = 1)
    FV(V) = d1 log(d2 V + d3 + sqrt((d2 V + d3)² + 1)) + d4 = d1 asinh(d2 V + d3) + d4,
            its inverse V = (sinh((FV - d4)/d1) - d3)/d2
    FT(lT) = c1 exp(kT (lT - 1)) - c3, kT = log((1 + c3)/c1) / e_T,  lT = tendon length / slack length,
            e_T = ``tendon_strain_at_one_norm_force`` (FT(1 + e_T) = 1)

    beta is OpenSim's ``fiber_damping`` (0 by default in OpenSim 4.6). Given P, V solves
    q FV(V) + beta V = P/P0 - FP with q = A FL: with w = -asinh(d2 V + d3) this is
    q |d1| w + (beta/|d2|) sinh w = P/P0 - FP - q d4 + beta d3/|d2|, odd and increasing in w,
    solved by Newton's method from an upper bound of |w| (:func:`degroote_velocity`); beta = 0 gives
    the closed-form inverse. hill_mj's SE stays linear (MuJoCo's fixed gain and affine bias),
    through FT's point (1 + e_T, 1): :func:`degroote_tendon_force` is the published curve, for
    comparison, not used by the engines.

``thelen2003`` (code 3): the curves of Thelen (2003) as OpenSim 4.6's ``Thelen2003Muscle`` computes
them (opensim-core, OpenSim/Actuators/Thelen2003Muscle.cpp: ``calcfal``, ``calcfpe``, ``calcdlceN``,
``calcfse``). With l = Lce/Lopt, a = max(A, minimum_activation) (OpenSim clamps the activation it
reads to [minimum_activation, 1]), q = a FL(l), c = 0.25 + 0.75 a (the activation-dependent
vmax, Thelen's eq. 6) and V the normalised lengthening velocity (units of
``max_contraction_velocity`` Lopt/s):

    P = P0 [Fm + FP(l)],   Fm = q FV(V)                            (force balance, no pennation, no damping;
            with pennation P / cos(alpha) on the left, l the fibre's l_M / Lopt, OpenSim's
            ``fse/cosphi - fpe``: :mod:`hill_mj.physics.pennation`)
    FL(l) = exp(-(l - 1)² / KshapeActive)
    FP(l) = (exp(KshapePassive (l - 1)/FmaxMuscleStrain) - 1) / (exp(KshapePassive) - 1) for l > 1, else 0
    V(Fm) = c (Fm - q) / B,   B = q + Fm/Af                          (0 < Fm <= q: shortening)
                              B = (2 + 2/Af)(q Flen - Fm)/(Flen - 1)  (q < Fm < t q Flen: lengthening)
    and beyond those, V on its tangent at Fm = 0 or at Fm = t q Flen (t = fv_linear_extrap_threshold):
    V = -c + c (1 + 1/Af) Fm / q for Fm <= 0; V = V_t + V'_t (Fm - t q Flen) beyond.

    The velocity law is this V(Fm) itself (OpenSim's ``calcdlceN``, explicit in the force), so
    :func:`thelen_velocity` is closed form; the force–velocity curve is its inverse,
    :func:`thelen_force_velocity`: Fm = Af q (c + V)/(c Af - V) for -c <= V <= 0 (Hill's hyperbola
    with a/F0 = Af and b = Af c vmax, so hill_mj stores a = Af P0 and b = Af vmax and reads
    vmax = b P0 / a), Fm = q (c + k Flen V)/(c + k V) with k = (2 + 2/Af)/(Flen - 1) for
    0 <= V <= V_t, lines beyond. OpenSim's Thelen2003Muscle has no fibre damping; with the
    activation floor a >= minimum_activation > 0 and FL > 0 the velocity is defined everywhere. Its
    published tendon curve (an exponential toe to strain 0.609 e_T carrying 0.33 F0, then linear
    through (e_T, F0)) is :func:`thelen_tendon_force`, for comparison: hill_mj's SE is linear
    through (FmaxTendonStrain, F0).

    Backward Euler: with FL and FP held over the step and the linear SE (P = P_s - k P0 V over a step,
    k = alpha dt vmax / P0), each branch's V(Fm) = V(f_s - k V) is a quadratic in V (the line
    branches linear), but FL and FP change with the fibre length over the step; as for
    ``degroote2016``, the engines solve the step's own equation x - s - dt v(x) = 0 instead, by the
    bracketed Illinois search of :func:`hill_mj.engine.actuator.solve_backward_euler` (v falls with x:
    the SE pulls harder and the passive element less as the fibre shortens), measured 5.1
    evaluations of the law per step on the engine-agreement run of tests/test_fast.py (De Groote's:
    5.3).

``millard2012`` (code 4): the curves of Millard, Uchida, Seth & Delp (2013) as OpenSim 4.6's
``Millard2012EquilibriumMuscle`` computes them (opensim-core, OpenSim/Actuators/Millard2012EquilibriumMuscle.cpp;
the curves ActiveForceLengthCurve, ForceVelocityCurve, ForceVelocityInverseCurve, FiberForceLengthCurve and
TendonForceLengthCurve, each a C2 chain of quintic Bézier corners that OpenSim's SmoothSegmentedFunctionFactory
builds from a few knots: :mod:`hill_mj.physics.bezier`, :func:`millard_active_knots` etc.). With l = l_M/Lopt,
a = max(A, minimum_activation) (OpenSim's clampActivation), q = a FL(l), V the normalised lengthening velocity
(max_contraction_velocity Lopt/s) and beta = fiber_damping:

    P / cos(alpha) = P0 [q FV(V) + FP(l) + beta V]       (the damped model, Millard et al. 2013 eq. 8; OpenSim's
                                                          default, beta = 0.1: FL's minimum 0 and FV's slopes at
                                                          vmax 0, as OpenSim 4.6 forces them)
    V = FVinv((P / (P0 cos(alpha)) - FP(l)) / q)         (the undamped model, beta < 0.001, eq. 6: FL's minimum
                                                          0.1, FVinv the ForceVelocityInverseCurve with slopes at
                                                          vmax 0.5 x those near vmax, minimum_activation >= 0.01)
    FT(lT): the TendonForceLengthCurve (tendon_curve="millard2012"): a Bézier toe to 2/3 F0, then the line of
            slope 1.375/e_T through (1 + e_T, 1)

    The damped balance rises with V; the engines find the force-velocity segment holding the root from its
    knots' exact values and solve a x(u) + b y(u) = c in that segment's parameter u (a = beta, b = q:
    :func:`hill_mj.physics.bezier.root`), with no nested solve for FV; beyond V = -1 and 1 FV is 0 and fmaxE. OpenSim
    never lets a fibre be shorter than its minimum_fiber_length, max(min_norm_active_fiber_length Lopt, the
    pennation bound h / sin(acos 0.1)): it stops a fibre there from shortening further (isFiberStateClamped),
    raises any fibre length it sets or reads to it (clampFiberLength), and its equilibrium stops there, the
    tendon slack where the MTU is shorter than the slack length plus that fibre. The engines do the same: the
    velocity is 0 there, no backward-Euler step ends beyond it, and :func:`hill_mj.equilibrate` starts no fibre
    beyond it (:func:`hill_mj.engine.actuator.shortening_limit`). (Before they did, a muscle that started there, its
    fibre where the tendon is just taut, 0.18-0.43 Lopt, was pulled out by its damping alone and left OpenSim's
    forward runs by up to 3.7 % F0 at any step: tests/test_millard_opensim.py.) Backward Euler and pennation as
    the other families. Per muscle: :class:`MillardCurves` (what OpenSim's example models vary); every other curve
    property is OpenSim's default, the MILLARD_* constants below.

Every family keeps a parallel elastic (passive) element: MuJoCo's FP with its ``fpmax`` and
``lmax`` (``fpmax = 0`` switches it off, the default for the ``hill`` family's slider rig).

Adding a family: its velocity law here (equations and sources), the same arithmetic in
``_kernel.c`` and in :func:`hill_mj.engine.actuator.ce_velocity`, a code in :data:`FAMILY_CODES`, and a line
in the engine-agreement tests.

References:
    De Groote F, Kinney AL, Rao AV, Fregly BJ (2016) Ann Biomed Eng 44:2922–2936.
    OpenSim DeGrooteFregly2016Muscle (opensim-core, OpenSim/Actuators/DeGrooteFregly2016Muscle.h).
    Hill AV (1938) Proc R Soc Lond B 126:136–195.
    Katz B (1939) J Physiol 96:45–64.
    Thelen DG (2003) J Biomech Eng 125:70–77.
    OpenSim Thelen2003Muscle (opensim-core, OpenSim/Actuators/Thelen2003Muscle.cpp).
    Millard M, Uchida T, Seth A, Delp SL (2013) J Biomech Eng 135:021005.
    OpenSim Millard2012EquilibriumMuscle and its curves (opensim-core, OpenSim/Actuators/; OpenSim/Common/
    SmoothSegmentedFunctionFactory.cpp, SegmentedQuinticBezierToolkit.cpp).
    MuJoCo documentation, Modeling → Muscles (mujoco.readthedocs.io).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from hill_mj.physics import bezier
from hill_mj.physics.bezier import ROOT_EPS
from hill_mj.physics.params import ParameterError

__all__ = [
    "FAMILIES",
    "FAMILY_CODES",
    "DeGrooteCurves",
    "degroote_tendon_stiffness",
    "degroote_force_length",
    "degroote_force_velocity",
    "degroote_force_velocity_inverse",
    "degroote_passive",
    "degroote_tendon_force",
    "degroote_velocity",
    "DEGROOTE_SPEED_LIMIT",
    "DEGROOTE_W_MAX",
    "MuJoCoCurves",
    "MUJOCO_FIBER_DAMPING",
    "mujoco_force_length",
    "mujoco_force_velocity",
    "mujoco_passive",
    "mujoco_velocity",
    "passive_rest_stress",
    "ThelenCurves",
    "thelen_force_length",
    "thelen_force_velocity",
    "thelen_passive",
    "thelen_tendon_force",
    "thelen_velocity",
    "THELEN_SPEED_LIMIT",
    "MillardCurves",
    "millard_force_length",
    "millard_force_velocity",
    "millard_force_velocity_inverse",
    "millard_passive",
    "millard_tendon_force",
    "MILLARD_SPEED_LIMIT",
]

#: Curve families by name, with the code stored in a Hill actuator's gainprm[6].
FAMILY_CODES = {"hill": 0.0, "mujoco": 1.0, "degroote2016": 2.0, "thelen2003": 3.0, "millard2012": 4.0}
FAMILIES = tuple(FAMILY_CODES)
#: Fibre damping of the ``mujoco`` family, normalised force per normalised lengthening velocity
#: (F0 per vmax Lopt/s): it makes a relaxed fibre's velocity well defined (Millard et al. 2013 use 0.1
#: for the same reason) while changing the force by 0.01 % of F0 at vmax. Measured on MyoSuite's arm and
#: legs with a nearly rigid tendon: 0.01 moved the joints by up to 5 % of their range from the native
#: model's in 1 s, 1e-4 by 1.4 %; the backward-Euler root is in closed form, so a small beta costs
#: nothing in the solve.
MUJOCO_FIBER_DAMPING = 1e-4


@dataclasses.dataclass(frozen=True)
class MuJoCoCurves:
    """The curve parameters of a MuJoCo muscle (its ``gainprm[0:2]`` and ``[4:9]``), MuJoCo's defaults.

    Attributes:
        range0, range1: MuJoCo's operating range of normalised fibre lengths (used to read a
            muscle's lengths, not by the curves).
        lmin, lmax: normalised fibre lengths where the active force–length curve reaches 0.
        vmax_Lopt_s: maximal shortening velocity, optimal fibre lengths per second.
        fpmax: scale of the passive force, in F0: fpmax/2 at x = (1 + lmax)/2, 1.5 fpmax at lmax,
            rising linearly beyond (MuJoCo's definition); 0 = no passive element.
        fvmax: force of a fast-lengthening fibre, in F0 (the lengthening plateau).
        length_offset: what MuJoCo's curves add to the physical normalised fibre length,
            x = Lce/Lopt + length_offset. 0 for a real tendon; a conversion sets it where MuJoCo's
            lengthrange and range describe a fibre longer than the whole MTU (a negative tendon
            slack length), so that the converted fibre sees the native curves at the native
            lengths while its tendon stays physical.
    """

    range0: float = 0.75
    range1: float = 1.05
    lmin: float = 0.5
    lmax: float = 1.6
    vmax_Lopt_s: float = 1.5
    fpmax: float = 1.3
    fvmax: float = 1.2
    length_offset: float = 0.0

    def __post_init__(self) -> None:
        def check(name: str, ok: bool, allowed: str) -> None:
            value = getattr(self, name)
            if not ok:
                raise ParameterError(f"MuJoCoCurves.{name} = {value!r} is not allowed: it must be {allowed}")

        for name in dataclasses.fields(self):
            value = getattr(self, name.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParameterError(f"MuJoCoCurves.{name.name} = {value!r} is not a finite number")
            object.__setattr__(self, name.name, float(value))
        check("lmin", 0 <= self.lmin < 1, "in [0, 1)")
        check("lmax", self.lmax > 1, "above 1")
        check("vmax_Lopt_s", self.vmax_Lopt_s > 0, "positive")
        check("fpmax", self.fpmax >= 0, "zero or positive")
        check("fvmax", self.fvmax >= 1, "at least 1")
        check("range1", self.range1 > self.range0, f"above range0 = {self.range0!r}")

    @classmethod
    def from_gainprm(cls, gainprm: ArrayLike) -> "MuJoCoCurves":
        """The curves of a MuJoCo muscle actuator from its gainprm (range, force, scale, lmin, lmax,
        vmax, fpmax, fvmax)."""
        g = [float(x) for x in np.asarray(gainprm)[:9]]
        return cls(g[0], g[1], g[4], g[5], g[6], g[7], g[8])


def mujoco_force_length(x: ArrayLike, lmin: float, lmax: float) -> np.ndarray:
    """MuJoCo's active force–length curve FL at normalised fibre length x (mju_muscleGainLength)."""
    x = np.asarray(x, dtype=float)
    a, c = 0.5 * (lmin + 1.0), 0.5 * (1.0 + lmax)
    out = np.where(x <= a, 0.5 * ((x - lmin) / (a - lmin)) ** 2,
                   np.where(x <= 1.0, 1.0 - 0.5 * ((1.0 - x) / (1.0 - a)) ** 2,
                            np.where(x <= c, 1.0 - 0.5 * ((x - 1.0) / (c - 1.0)) ** 2,
                                     0.5 * ((lmax - x) / (lmax - c)) ** 2)))
    return np.where((x < lmin) | (x > lmax), 0.0, out)


def mujoco_force_velocity(V: ArrayLike, fvmax: float) -> np.ndarray:
    """MuJoCo's force–velocity curve FV at normalised lengthening velocity V (units of vmax Lopt/s)."""
    V = np.asarray(V, dtype=float)
    y = fvmax - 1.0
    lengthening = fvmax - (y - V) ** 2 / y if y > 0.0 else np.full_like(V, fvmax)  # fvmax = 1: flat
    return np.where(V <= -1.0, 0.0, np.where(V <= 0.0, (V + 1.0) ** 2, np.where(V <= y, lengthening, fvmax)))


def mujoco_passive(x: ArrayLike, lmax: float) -> np.ndarray:
    """MuJoCo's passive force–length curve per unit fpmax, FP/fpmax, at normalised fibre length x."""
    x = np.asarray(x, dtype=float)
    c = 0.5 * (1.0 + lmax)
    return np.where(x <= 1.0, 0.0, np.where(x <= c, 0.5 * ((x - 1.0) / (c - 1.0)) ** 2, 0.5 + (x - c) / (c - 1.0)))


def mujoco_velocity(f: float, q: float, fvmax: float, beta: float = MUJOCO_FIBER_DAMPING) -> float:
    """The normalised lengthening velocity V with q FV(V) + beta V = f (q >= 0, beta > 0).

    The left side increases strictly with V, and is a line or a quadratic on each of MuJoCo's
    pieces, so V follows in closed form: below V = -1 (FV = 0) V = f / beta; on (-1, 0]
    q (V + 1)² + beta V = f; on (0, y] q (fvmax - (y - V)²/y) + beta V = f; beyond y
    q fvmax + beta V = f. This is the scalar reference the engines reproduce.
    """
    y = fvmax - 1.0
    if f <= -beta:  # at or beyond V = -1: FV = 0
        return f / beta
    if f <= q:  # (-1, 0]: q w² + beta w - (f + beta) = 0 with w = V + 1 in (0, 1]
        if q <= 0.0:
            return f / beta
        rhs = f + beta
        w = 2.0 * rhs / (beta + math.sqrt(beta * beta + 4.0 * q * rhs))
        return w - 1.0
    top = q * fvmax + beta * y
    if f <= top:  # (0, y]: with z = y - V in [0, y): (q/y) z² + beta z - (q fvmax + beta y - f) = 0
        rhs = top - f
        qy = q / y
        z = 2.0 * rhs / (beta + math.sqrt(beta * beta + 4.0 * qy * rhs))
        return y - z
    return (f - q * fvmax) / beta


def passive_rest_stress(fibre_length_L0: float, optimal_length_L0: float, P0: float, alpha: float,
                        curves: "MuJoCoCurves | DeGrooteCurves", *, fibre_width_L0: float = 0.0) -> float:
    """The stress P a relaxed fibre's passive element pulls against its SE at rest, in P0's units:
    the root of P = P0 fpmax FP(x), x = (Lce - P / alpha) / Lopt + length_offset, where Lce
    (``fibre_length_L0``) is the fibre length with the SE carrying nothing and alpha the SE's
    stiffness (stress per L0). The left side rises with P and the right falls, so the root is
    unique, in [0, the passive stress at Lce]; 0 where the fibre is not stretched beyond its optimum
    (for MuJoCo's curves; De Groote's passive curve pulls from 0.2 Lopt on).

    A pennated De Groote fibre of thickness ``fibre_width_L0`` = h > 0 (:mod:`hill_mj.physics.pennation`): Lce
    is its length along the tendon, and the balance P = P0 FP(l_M / Lopt) cos(alpha) with l_M, alpha
    those of the projected length Lce - P / alpha (the tendon carries the passive force's component)."""
    from hill_mj.physics.pennation import fibre_geometry

    def excess(P: float) -> float:
        if isinstance(curves, DeGrooteCurves):  # FP < 0 below 0.2 Lopt: no pull there
            projected = fibre_length_L0 - P / alpha
            if fibre_width_L0 > 0.0:
                lm, cos = fibre_geometry(projected, fibre_width_L0)
                return P - P0 * cos * float(degroote_passive(lm / optimal_length_L0,
                                                             curves.passive_fiber_strain_at_one_norm_force))
            x = projected / optimal_length_L0
            return P - P0 * float(degroote_passive(x, curves.passive_fiber_strain_at_one_norm_force))
        x = (fibre_length_L0 - P / alpha) / optimal_length_L0 + curves.length_offset
        return P - P0 * curves.fpmax * float(mujoco_passive(x, curves.lmax))

    top = -excess(0.0)
    return 0.0 if top <= 0.0 else float(brentq(excess, 0.0, top, xtol=1e-14, rtol=1e-15))


# --- De Groote et al. 2016 (OpenSim's DeGrooteFregly2016Muscle) --------------------------------------

#: The active force–length curve's Gaussian-like terms (b1i, b2i, b3i, b4i), i = 1, 2, 3: De Groote et
#: al. (2016) supplement, with OpenSim's b11 (FL(1) = 1); dimensionless (l in Lopt).
DEGROOTE_ACTIVE_FL = (
    (0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
    (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
    (0.1, 1.0, 0.353553390593274, 0.0),  # b33 = 0.5 sqrt(0.5)
)
#: The force–velocity curve's d1..d4 (OpenSim's d1, d4: FV(-1) = 0, FV(0) = 1); V in max_contraction_velocity.
DEGROOTE_D1, DEGROOTE_D2, DEGROOTE_D3, DEGROOTE_D4 = -0.3211346127989808, -8.149, -0.374, 0.8825327733249912
#: The passive curve's exponential shape kPE and the fibre length, Lopt, at which it is 0.
DEGROOTE_KPE, DEGROOTE_MIN_FIBER_LENGTH = 4.0, 0.2
#: The tendon curve's c1, c2, c3 (OpenSim's: FT(1) = 0).
DEGROOTE_C1, DEGROOTE_C2, DEGROOTE_C3 = 0.2, 1.0, 0.2
#: The fastest a degroote2016 fibre shortens or lengthens, in max_contraction_velocity (as
#: MUJOCO_SPEED_LIMIT for MuJoCo's curves: a relaxed, lightly damped fibre follows any path jump).
DEGROOTE_SPEED_LIMIT = 1000.0


def _as_finite_floats(curves) -> None:
    """Every field of the frozen dataclass ``curves`` made a float, or a ParameterError naming it."""
    for field in dataclasses.fields(curves):
        value = getattr(curves, field.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f"{type(curves).__name__}.{field.name} = {value!r} is not a finite number")
        object.__setattr__(curves, field.name, float(value))


def _check_rules(curves, rules) -> None:
    """A ParameterError naming the first (field, ok, what is allowed) of ``rules`` that does not hold."""
    for name, ok, allowed in rules:
        if not ok:
            raise ParameterError(f"{type(curves).__name__}.{name} = {getattr(curves, name)!r} is not allowed: it "
                                 f"must be {allowed}")


@dataclasses.dataclass(frozen=True)
class DeGrooteCurves:
    """The curve parameters of a ``degroote2016`` muscle, OpenSim's names and defaults
    (DeGrooteFregly2016Muscle's properties).

    Attributes:
        max_contraction_velocity: vmax, optimal fibre lengths per second (OpenSim's default 10).
        passive_fiber_strain_at_one_norm_force: e0, the fibre strain at which the passive force is F0
            (dimensionless, default 0.6).
        active_force_width_scale: w >= 1 widens the active force–length curve w-fold about l = 1
            (dimensionless, default 1).
        fiber_damping: beta, the fibre's linear damping, F0 per (vmax Lopt/s) (default 0, OpenSim 4.6's;
            some older OpenSim versions had 0.01). Without it a relaxed fibre (A FL = 0) has no defined
            velocity: it moves at DEGROOTE_SPEED_LIMIT until its passive force balances its tendon.
        tendon_strain_at_one_norm_force: e_T, the tendon strain at F0 (default 0.049). hill_mj's
            tendon is linear: :func:`hill_mj.attach_muscle` makes it pass through (e_T, F0) unless
            given a tendon_strain; :func:`degroote_tendon_force` is the published curve.
    """

    max_contraction_velocity: float = 10.0
    passive_fiber_strain_at_one_norm_force: float = 0.6
    active_force_width_scale: float = 1.0
    fiber_damping: float = 0.0
    tendon_strain_at_one_norm_force: float = 0.049

    def __post_init__(self) -> None:
        _as_finite_floats(self)
        _check_rules(self, (
            ("max_contraction_velocity", self.max_contraction_velocity > 0, "positive (optimal fibre lengths/s)"),
            ("passive_fiber_strain_at_one_norm_force", self.passive_fiber_strain_at_one_norm_force > 0, "positive"),
            ("active_force_width_scale", self.active_force_width_scale >= 1, "at least 1 (OpenSim's range)"),
            ("fiber_damping", self.fiber_damping >= 0, "zero or positive (F0 per vmax Lopt/s)"),
            ("tendon_strain_at_one_norm_force", self.tendon_strain_at_one_norm_force > 0, "positive"),
        ))


def degroote_force_length(l: ArrayLike, active_force_width_scale: float = 1.0) -> np.ndarray:
    """De Groote's active force–length multiplier FL at normalised fibre length l (Lopt)."""
    y = (np.asarray(l, dtype=float) - 1.0) / active_force_width_scale + 1.0
    return sum(b1 * np.exp(-0.5 * (y - b2) ** 2 / (b3 + b4 * y) ** 2) for b1, b2, b3, b4 in DEGROOTE_ACTIVE_FL)


def degroote_passive(l: ArrayLike, passive_fiber_strain_at_one_norm_force: float = 0.6) -> np.ndarray:
    """De Groote's passive force–length multiplier FP at normalised fibre length l (OpenSim's form:
    0 at l = 0.2, 1 at l = 1 + e0, negative below 0.2)."""
    e0 = passive_fiber_strain_at_one_norm_force
    offset = math.exp(DEGROOTE_KPE * (DEGROOTE_MIN_FIBER_LENGTH - 1.0) / e0)
    return (np.exp(DEGROOTE_KPE * (np.asarray(l, dtype=float) - 1.0) / e0) - offset) / (math.exp(DEGROOTE_KPE) - offset)


def degroote_force_velocity(V: ArrayLike) -> np.ndarray:
    """De Groote's force–velocity multiplier FV at normalised lengthening velocity V (vmax Lopt/s):
    0 at V = -1, 1 at V = 0, increasing without bound (d1 asinh), about 1.79 at V = 1."""
    # log(t + sqrt(t² + 1)) is asinh(t), which numpy computes without the form's cancellation at t << 0
    return DEGROOTE_D1 * np.arcsinh(DEGROOTE_D2 * np.asarray(V, dtype=float) + DEGROOTE_D3) + DEGROOTE_D4


def degroote_force_velocity_inverse(fv: ArrayLike) -> np.ndarray:
    """The inverse of :func:`degroote_force_velocity`: V = (sinh((FV - d4)/d1) - d3)/d2 (OpenSim's
    corrected form; the supplement of De Groote et al. misses the -d3)."""
    return (np.sinh((np.asarray(fv, dtype=float) - DEGROOTE_D4) / DEGROOTE_D1) - DEGROOTE_D3) / DEGROOTE_D2


def degroote_tendon_force(normalized_tendon_length: ArrayLike, tendon_strain_at_one_norm_force: float = 0.049) -> np.ndarray:
    """De Groote's tendon force–length multiplier FT at tendon length / slack length lT (OpenSim's c1,
    c2, c3): 0 at lT = 1, 1 at lT = 1 + e_T, -c3 = -0.2 as lT falls (not clipped here; the engines'
    ``tendon_curve="degroote2016"`` SE is this curve, tension-only: max(FT, 0))."""
    kT = degroote_tendon_stiffness(tendon_strain_at_one_norm_force)
    return DEGROOTE_C1 * np.exp(kT * (np.asarray(normalized_tendon_length, dtype=float) - DEGROOTE_C2)) - DEGROOTE_C3


def degroote_tendon_stiffness(tendon_strain_at_one_norm_force: float) -> float:
    """De Groote's kT = ln((1 + c3) / c1) / (1 + e_T - c2), so that FT(1 + e_T) = 1 (OpenSim's
    DeGrooteFregly2016Muscle)."""
    return math.log((1.0 + DEGROOTE_C3) / DEGROOTE_C1) / (1.0 + tendon_strain_at_one_norm_force - DEGROOTE_C2)


def degroote_velocity(f: float, q: float, fiber_damping: float) -> float:
    """The normalised lengthening velocity V with q FV(V) + beta V = f (q >= 0, beta = fiber_damping
    >= 0), FV De Groote's: the scalar reference the engines reproduce (module docstring).

    With w = -asinh(d2 V + d3) the equation is c1 w + c2 sinh w = R, c1 = q |d1|, c2 = beta/|d2|,
    R = f - q d4 - c2 d3: the left side is odd, increasing, and convex for w > 0, so w = sign(R) w+
    with w+ the root for |R|, which Newton's method reaches monotonically from the upper bound
    min(|R|/c1, asinh(|R|/c2)). V = (sinh w + d3)/|d2|. |w| stops at DEGROOTE_W_MAX (|V| about 6e7,
    far beyond DEGROOTE_SPEED_LIMIT, at which the engines cap it), so that sinh never overflows. With
    q = beta = 0 the velocity is not defined: +/- inf (capped by the engines), 0 for f = 0.
    """
    return degroote_velocity_scaled(f, q, fiber_damping / -DEGROOTE_D2)


def degroote_velocity_scaled(f: float, q: float, c2: float) -> float:
    """:func:`degroote_velocity` with c2 = fiber_damping / |d2| given (the engines store c2, not beta)."""
    c1 = q * -DEGROOTE_D1
    R = f - q * DEGROOTE_D4 - c2 * DEGROOTE_D3
    a = R if R > 0.0 else -R
    if c2 == 0.0:
        if c1 == 0.0:
            return math.inf if f > 0.0 else (-math.inf if f < 0.0 else 0.0)
        w = a / c1
    elif c1 == 0.0:
        w = math.asinh(a / c2)
    else:
        w = min(a / c1, math.asinh(a / c2))
        newton = True
        if w > DEGROOTE_W_MAX:  # start at W_MAX if the root is below it, else stop there (beyond any cap)
            newton = c1 * DEGROOTE_W_MAX + c2 * math.sinh(DEGROOTE_W_MAX) >= a
            w = DEGROOTE_W_MAX
        if newton:
            for _ in range(DEGROOTE_NEWTON_STEPS):
                step = (c1 * w + c2 * math.sinh(w) - a) / (c1 + c2 * math.cosh(w))
                w = w - step
                if step <= 1e-15 * w:
                    break
    if w > DEGROOTE_W_MAX:
        w = DEGROOTE_W_MAX
    if R < 0.0:
        w = -w
    return (math.sinh(w) + DEGROOTE_D3) / -DEGROOTE_D2


#: The most Newton steps :func:`degroote_velocity` takes (it converges quadratically in 5-8).
DEGROOTE_NEWTON_STEPS = 60
#: The largest |w| = |asinh(d2 V + d3)| :func:`degroote_velocity` returns: |V| = 5.9e7 vmax, beyond
#: DEGROOTE_SPEED_LIMIT (sinh(20) = 2.4e8: no overflow, in float32 either).
DEGROOTE_W_MAX = 20.0



# --- Thelen 2003 (OpenSim's Thelen2003Muscle) ----------------------------------------------------------

#: The fastest a thelen2003 fibre shortens or lengthens, in max_contraction_velocity (as
#: DEGROOTE_SPEED_LIMIT: a fibre pulled beyond its extrapolated force–velocity line follows any
#: path jump; the engines cap the velocity there, and the health check's bound is the force at it).
THELEN_SPEED_LIMIT = 1000.0


@dataclasses.dataclass(frozen=True)
class ThelenCurves:
    """The curve parameters of a ``thelen2003`` muscle, OpenSim's names and defaults (Thelen2003Muscle's
    properties in OpenSim 4.6).

    Attributes:
        max_contraction_velocity: vmax at full activation, optimal fibre lengths per second (default 10);
            at activation a the fibre's is (0.25 + 0.75 a) vmax.
        FmaxMuscleStrain: e0, the passive fibre strain at which the passive force is F0 (default 0.6).
        KshapeActive: the active force–length Gaussian's shape (dimensionless, default 0.45).
        KshapePassive: the passive curve's exponential shape kPE (dimensionless, default 5).
        Af: the force–velocity shape factor (Hill's a/F0 of the shortening branch, default 0.25).
        Flen: the lengthening force plateau, F0 per unit active force (above 1, default 1.4).
        fv_linear_extrap_threshold: t, the fraction of Flen beyond which the lengthening curve is
            extrapolated linearly (above 1/Flen, default 0.95).
        minimum_activation: the activation OpenSim never goes below in the curves (default 0.01;
            OpenSim 4.6 accepts at least 0.01, hill_mj any value in (0, 1)).
        FmaxTendonStrain: e_T, the tendon strain at F0 (default 0.04). hill_mj's tendon is linear:
            :func:`hill_mj.attach_muscle` makes it pass through (e_T, F0) unless given a tendon_strain;
            :func:`thelen_tendon_force` is the published curve.
    """

    max_contraction_velocity: float = 10.0
    FmaxMuscleStrain: float = 0.6
    KshapeActive: float = 0.45
    KshapePassive: float = 5.0
    Af: float = 0.25
    Flen: float = 1.4
    fv_linear_extrap_threshold: float = 0.95
    minimum_activation: float = 0.01
    FmaxTendonStrain: float = 0.04

    def __post_init__(self) -> None:
        _as_finite_floats(self)
        _check_rules(self, (
            ("max_contraction_velocity", self.max_contraction_velocity > 0, "positive (optimal fibre lengths/s)"),
            ("FmaxMuscleStrain", self.FmaxMuscleStrain > 0, "positive"),
            ("KshapeActive", self.KshapeActive > 0, "positive"),
            ("KshapePassive", self.KshapePassive > 0, "positive"),
            ("Af", self.Af > 0, "positive"),
            ("Flen", self.Flen > 1, "above 1"),
            ("fv_linear_extrap_threshold", 1.0 / self.Flen < self.fv_linear_extrap_threshold < 1.0,
             f"above 1/Flen = {1.0 / self.Flen!r} (OpenSim's rule) and below 1 (where the curve has its asymptote)"),
            ("minimum_activation", 0 < self.minimum_activation < 1, "in (0, 1)"),
            ("FmaxTendonStrain", self.FmaxTendonStrain > 0, "positive"),
        ))


def thelen_force_length(l: ArrayLike, KshapeActive: float = 0.45) -> np.ndarray:
    """Thelen's active force–length multiplier FL = exp(-(l - 1)² / KshapeActive) at normalised fibre
    length l (Lopt)."""
    x = np.asarray(l, dtype=float) - 1.0
    return np.exp(-x * x / KshapeActive)


def thelen_passive(l: ArrayLike, KshapePassive: float = 5.0, FmaxMuscleStrain: float = 0.6) -> np.ndarray:
    """Thelen's passive force–length multiplier FP at normalised fibre length l: 0 up to l = 1, then
    (exp(kPE (l - 1)/e0) - 1)/(exp(kPE) - 1), 1 at l = 1 + e0 (OpenSim's, no linear extension)."""
    l = np.asarray(l, dtype=float)
    fp = (np.exp(KshapePassive * (l - 1.0) / FmaxMuscleStrain) - 1.0) / math.expm1(KshapePassive)
    return np.where(l > 1.0, fp, 0.0)


def thelen_velocity(active_force: float, activation: float, fl: float, curves: ThelenCurves = ThelenCurves()) -> float:
    """OpenSim's ``calcdlceN``: the normalised lengthening velocity V (max_contraction_velocity Lopt/s)
    of a Thelen fibre carrying the active force Fm = ``active_force`` (F0: the fibre force less the
    passive) at activation ``activation`` (clamped to [minimum_activation, 1] as OpenSim does) and
    active force–length factor ``fl`` (module docstring). The scalar form the engines reproduce is
    :func:`thelen_velocity_scaled`."""
    a = min(max(float(activation), curves.minimum_activation), 1.0)
    k = (2.0 + 2.0 / curves.Af) / (curves.Flen - 1.0)
    return thelen_velocity_scaled(float(active_force), a * float(fl), 0.25 + 0.75 * a, 1.0 / curves.Af, k,
                                  curves.Flen, curves.fv_linear_extrap_threshold * curves.Flen)


def thelen_velocity_scaled(f: float, q: float, c: float, inv_af: float, k: float, flen: float, top: float) -> float:
    """:func:`thelen_velocity` with the engines' constants: active force f (F0), q = a FL, c = 0.25 + 0.75 a,
    1/Af, k = (2 + 2/Af)/(Flen - 1), Flen and top = t Flen. q = 0 (FL underflowed, |l - 1| beyond 18
    for KshapeActive 0.45) has no defined velocity: +/- inf (capped by the engines), 0 for f = 0."""
    if q <= 0.0:
        return math.inf if f > 0.0 else (-math.inf if f < 0.0 else 0.0)
    edge = top * q
    if 0.0 < f < edge:
        if f <= q:  # shortening: Thelen's eq. 6 with eq. 7's concentric denominator
            return c * (f - q) / (q + f * inv_af)
        return c * (f - q) / (k * (q * flen - f))  # lengthening
    if f <= 0.0:  # the tangent at Fm = 0: V = -c there, slope c (1 + 1/Af)/q
        return c * (1.0 + inv_af) / q * f - c
    # the tangent at Fm = t q Flen, with b0 = k (q Flen - t q Flen) = w q: its value c (t Flen - 1)/w and
    # slope c (1 + (t Flen - 1)/(Flen - t Flen))/(w q), q divided out last (no b0², which underflows for a
    # fibre whose FL has nearly vanished)
    w = k * (flen - top)
    return c * (top - 1.0) / w + c * (1.0 + (top - 1.0) / (flen - top)) / w * (f - edge) / q


def thelen_force_velocity(V: ArrayLike, activation: float = 1.0, curves: ThelenCurves = ThelenCurves()) -> np.ndarray:
    """Thelen's force–velocity multiplier FV = Fm/(a FL) at normalised lengthening velocity V, the
    inverse of :func:`thelen_velocity` (it does not depend on FL): Hill's hyperbola
    Af (c + V)/(c Af - V) for -c <= V <= 0, (c + k Flen V)/(c + k V) for 0 <= V <= V_t, lines beyond
    (module docstring). 0 at V = -c, 1 at V = 0, t Flen at V_t."""
    V = np.asarray(V, dtype=float)
    a = min(max(float(activation), curves.minimum_activation), 1.0)
    c, Af, Flen, t = 0.25 + 0.75 * a, curves.Af, curves.Flen, curves.fv_linear_extrap_threshold
    k = (2.0 + 2.0 / Af) / (Flen - 1.0)
    V_t = c * (t * Flen - 1.0) / (k * (Flen - t * Flen))  # the velocity at Fm = t Flen (q = 1)
    b0 = k * (Flen - t * Flen)
    slope_t = c / b0 + c * (t * Flen - 1.0) * k / (b0 * b0)
    with np.errstate(divide="ignore", invalid="ignore"):
        shortening = Af * (c + V) / (c * Af - V)
        lengthening = (c + k * Flen * V) / (c + k * V)
    return np.where(V < -c, (V + c) / (c * (1.0 + 1.0 / Af)),
                    np.where(V <= 0.0, shortening,
                             np.where(V <= V_t, lengthening, t * Flen + (V - V_t) / slope_t)))


def thelen_tendon_force(normalized_tendon_length: ArrayLike, FmaxTendonStrain: float = 0.04) -> np.ndarray:
    """Thelen's (2003) tendon force–length multiplier at tendon length / slack length lT, OpenSim's
    ``calcfse``: an exponential toe, F = 0.33 (exp(3 e/e_toe) - 1)/(exp(3) - 1) up to the strain
    e_toe = 99 e_T e³/(166 e³ - 67) (the paper's 0.609 e_T, exactly), then the line of slope
    k_lin = 0.67/(e_T - e_toe) through (e_toe, 0.33) and (e_T, 1); 0 for a slack tendon. For
    comparison: hill_mj's own SE is linear and tension-only."""
    e = np.asarray(normalized_tendon_length, dtype=float) - 1.0
    e3 = math.exp(3.0)
    e_toe = 99.0 * FmaxTendonStrain * e3 / (166.0 * e3 - 67.0)
    k_lin = 0.67 / (FmaxTendonStrain - e_toe)
    toe = 0.33 / (e3 - 1.0) * np.expm1(3.0 * e / e_toe)
    return np.where(e > e_toe, k_lin * (e - e_toe) + 0.33, np.where(e > 0.0, toe, 0.0))


# --- Millard et al. 2013 (OpenSim's Millard2012EquilibriumMuscle) ------------------------------------------

#: OpenSim 4.6's defaults of the Millard curve properties hill_mj keeps fixed (not per muscle): the
#: ActiveForceLengthCurve's min_norm_active_fiber_length, max_norm_active_fiber_length and
#: shallow_ascending_slope (its curviness is 1 and its x2 = 1, as OpenSim passes them), the
#: ForceVelocityCurve's slopes near vmax and at isometric and its curvinesses, the
#: FiberForceLengthCurve's strain_at_zero_force and its fitted stiffness at low force and curviness
#: (stiffness at F0: 2 / (e1 - e0)), the TendonForceLengthCurve's norm_force_at_toe_end and curviness
#: (its stiffness at F0: 1.375 / e_T). Dimensionless (lengths in Lopt or tendon slack lengths,
#: velocities in max_contraction_velocity, forces in F0). The C kernel holds the same doubles.
MILLARD_FL_MIN_ACTIVE, MILLARD_FL_MAX_ACTIVE, MILLARD_FL_SHALLOW_SLOPE = 0.4441, 1.8123, 0.8616
MILLARD_FL_CURVINESS = 1.0
MILLARD_FV_NEAR_C, MILLARD_FV_ISO, MILLARD_FV_NEAR_E = 0.25, 5.0, 0.15
MILLARD_FV_CURVINESS_C, MILLARD_FV_CURVINESS_E = 0.6, 0.9
MILLARD_FP_STRAIN_AT_ZERO, MILLARD_FP_LOW_STIFFNESS, MILLARD_FP_CURVINESS = 0.0, 0.2, 0.75
MILLARD_FT_TOE_FORCE, MILLARD_FT_CURVINESS, MILLARD_FT_STIFFNESS_STRAIN = 2.0 / 3.0, 0.5, 1.375
#: OpenSim's MIN_NONZERO_DAMPING_COEFFICIENT: a fiber_damping below it is OpenSim's undamped ("classic
#: Hill") model, with damping 0.
MILLARD_MIN_DAMPING = 0.001
#: The fastest a millard2012 fibre shortens or lengthens, in max_contraction_velocity (as
#: DEGROOTE_SPEED_LIMIT: the damped fibre beyond vmax is held by its damping alone).
MILLARD_SPEED_LIMIT = 1000.0


def millard_curviness(curviness: float) -> float:
    """OpenSim's scaleCurviness: the corner construction's c = 0.1 + 0.8 × curviness."""
    return 0.1 + 0.8 * curviness


@dataclasses.dataclass(frozen=True)
class MillardCurves:
    """The curve parameters of a ``millard2012`` muscle that real OpenSim models vary, OpenSim's names and
    4.6 defaults (Millard2012EquilibriumMuscle and its curve objects); every other curve property is
    OpenSim's default (the MILLARD_* constants above).

    Attributes:
        max_contraction_velocity: vmax, optimal fibre lengths per second (default 10).
        fiber_damping: beta, F0 per (vmax Lopt/s) (default 0.1, the damped model). 0, or any value below
            OpenSim's 0.001 (MILLARD_MIN_DAMPING), which OpenSim then sets to 0: the undamped ("classic
            Hill") model, whose velocity is the ForceVelocityInverseCurve's.
        minimum_activation: the floor OpenSim clamps the activation to in the curves (default 0.01; the
            undamped model needs at least 0.01).
        passive_fiber_strain_at_one_norm_force: the FiberForceLengthCurve's strain_at_one_norm_force, e_P
            (default 0.7; below 5 so that its fixed stiffness at low force, 0.2, stays below 1/e_P).
        tendon_strain_at_one_norm_force: the TendonForceLengthCurve's strain_at_one_norm_force, e_T
            (default 0.049).
        max_eccentric_velocity_force_multiplier: the ForceVelocityCurve's fmaxE (default 1.4; above
            1 + its eccentric slope near vmax, 0.15).
        transition_norm_fiber_length: the ActiveForceLengthCurve's end of the steep ascending limb, Lopt
            (default 0.73; OpenSim's example models use 0.6259).
    """

    max_contraction_velocity: float = 10.0
    fiber_damping: float = 0.1
    minimum_activation: float = 0.01
    passive_fiber_strain_at_one_norm_force: float = 0.7
    tendon_strain_at_one_norm_force: float = 0.049
    max_eccentric_velocity_force_multiplier: float = 1.4
    transition_norm_fiber_length: float = 0.73

    def __post_init__(self) -> None:
        _as_finite_floats(self)
        damped = self.fiber_damping >= MILLARD_MIN_DAMPING
        if 0.0 <= self.fiber_damping < MILLARD_MIN_DAMPING:  # OpenSim's rule: the undamped model
            object.__setattr__(self, "fiber_damping", 0.0)
        low = MILLARD_FL_MIN_ACTIVE + ROOT_EPS
        _check_rules(self, (
            ("max_contraction_velocity", self.max_contraction_velocity > 0, "positive (optimal fibre lengths/s)"),
            ("fiber_damping", self.fiber_damping >= 0, "zero or positive (F0 per vmax Lopt/s)"),
            ("minimum_activation", (0 <= self.minimum_activation < 1) if damped else
             (0.01 <= self.minimum_activation < 1),
             "in [0, 1)" if damped else "in [0.01, 1) for the undamped model (fiber_damping 0: OpenSim's rule)"),
            ("passive_fiber_strain_at_one_norm_force", 0 < self.passive_fiber_strain_at_one_norm_force
             < 1.0 / MILLARD_FP_LOW_STIFFNESS, "in (0, 5) (the fixed stiffness at low force, 0.2, below 1/e_P)"),
            ("tendon_strain_at_one_norm_force", self.tendon_strain_at_one_norm_force > 0, "positive"),
            ("max_eccentric_velocity_force_multiplier", self.max_eccentric_velocity_force_multiplier
             > 1.0 + MILLARD_FV_NEAR_E, f"above 1 + the eccentric slope near vmax = {1.0 + MILLARD_FV_NEAR_E!r}"),
            ("transition_norm_fiber_length", low < self.transition_norm_fiber_length < 1.0 - ROOT_EPS,
             f"between min_norm_active_fiber_length = {MILLARD_FL_MIN_ACTIVE!r} and 1 (OpenSim's rule)"),
        ))

    @property
    def damped(self) -> bool:
        """Whether this is OpenSim's damped model (fiber_damping >= 0.001) rather than the classic one."""
        return self.fiber_damping > 0.0


def millard_active_knots(transition: float, damped: bool = True) -> tuple:
    """The ActiveForceLengthCurve's six knots ((x, y, dy/dx), ...) as OpenSim 4.6's
    createFiberActiveForceLengthCurve places them, x0 = MILLARD_FL_MIN_ACTIVE, x1 = ``transition``,
    x2 = 1, x3 = MILLARD_FL_MAX_ACTIVE, slope s = MILLARD_FL_SHALLOW_SLOPE: the shoulder half-width
    d = 0.05 x2, y1 = 1 - s (x2 - d - x1); (x0, ylow, 0), (x0 + (x1 - x0)/2, y1/2, 1.25 y1 / (x1 - x0)),
    (x1 + (x2 - d - x1)/2, y1 + (1 - y1)/2, s), (x2, 1, 0), ((x2 + d) + (x3 - (x2 + d))/2, 1/2,
    -1 / ((x3 - d) - (x2 + d))), (x3, ylow, 0). ylow, the curve's minimum_value, is what OpenSim 4.6
    forces: 0 in the damped model, 0.1 in the undamped one."""
    x0, x1, x2, x3, s = MILLARD_FL_MIN_ACTIVE, transition, 1.0, MILLARD_FL_MAX_ACTIVE, MILLARD_FL_SHALLOW_SLOPE
    ylow = 0.0 if damped else 0.1
    d = 0.05 * x2
    xs = x2 - d
    y1 = 1.0 - s * (xs - x1)
    x01, y01, k01 = x0 + 0.5 * (x1 - x0), 0.0 + 0.5 * (y1 - 0.0), 1.25 * (y1 - 0.0) / (x1 - x0)
    x1s, y1s = x1 + 0.5 * (xs - x1), y1 + 0.5 * (1.0 - y1)
    x23, y23 = (x2 + d) + 0.5 * (x3 - (x2 + d)), 1.0 + 0.5 * (0.0 - 1.0)
    k23 = (0.0 - 1.0) / ((x3 - d) - (x2 + d))
    return ((x0, ylow, 0.0), (x01, y01, k01), (x1s, y1s, s), (x2, 1.0, 0.0), (x23, y23, k23), (x3, ylow, 0.0))


def millard_velocity_knots(fmax_e: float, slope_c: float = 0.0, slope_e: float = 0.0) -> tuple:
    """The ForceVelocityCurve's five knots as createFiberForceVelocityCurve places them, V lengthening
    positive in vmax: (-1, 0, kC), (-0.9, 0.05 (nearC + kC), nearC), (0, 1, iso),
    (0.9, fmaxE - 0.05 (nearE + kE), nearE), (1, fmaxE, kE), kC and kE the slopes at vmax (0 in the
    damped model; the ForceVelocityInverseCurve has 0.5 × the near slopes)."""
    near_c, near_e = MILLARD_FV_NEAR_C, MILLARD_FV_NEAR_E
    y_near_c = 0.0 + 0.5 * near_c * (-0.9 - -1.0) + 0.5 * slope_c * (-0.9 - -1.0)
    y_near_e = fmax_e + 0.5 * near_e * (0.9 - 1.0) + 0.5 * slope_e * (0.9 - 1.0)
    return ((-1.0, 0.0, slope_c), (-0.9, y_near_c, near_c), (0.0, 1.0, MILLARD_FV_ISO), (0.9, y_near_e, near_e),
            (1.0, fmax_e, slope_e))


def millard_passive_knots(strain: float) -> tuple:
    """The FiberForceLengthCurve's three knots (createFiberForceLengthCurve with OpenSim's fitted
    stiffnesses): e0 = MILLARD_FP_STRAIN_AT_ZERO, kIso = 2/(e1 - e0), kLow = 0.2,
    d = min(0.1/kIso, 0.1 (e1 - e0)): (1 + e0, 0, 0), (1 + e0 + d, kLow d/2, kLow), (1 + e1, 1, kIso)."""
    e0, e1 = MILLARD_FP_STRAIN_AT_ZERO, strain
    k_iso, k_low = 2.0 / (e1 - e0), MILLARD_FP_LOW_STIFFNESS
    x_zero, x_iso = 1.0 + e0, 1.0 + e1
    d = min(0.1 * (1.0 / k_iso), 0.1 * (x_iso - x_zero))
    x_low = x_zero + d
    x_foot = x_zero + 0.5 * (x_low - x_zero)
    return ((x_zero, 0.0, 0.0), (x_low, 0.0 + k_low * (x_low - x_foot), k_low), (x_iso, 1.0, k_iso))


def millard_tendon_knots(strain: float) -> tuple:
    """The TendonForceLengthCurve's three knots (createTendonForceLengthCurve with OpenSim's defaults
    kIso = 1.375/e_T, fToe = 2/3): xToe = 1 + e_T + (fToe - 1)/kIso, the foot xFoot = 1 + (xToe - 1)/10,
    the mid-toe point xToeMid = 1 + e_T + (fToe/2 - 1)/kIso with slope k = (fToe/2)/(xToeMid - xFoot), its
    control point xToeCtrl = xFoot + (xToeMid - xFoot)/2: (1, 0, 0), (xToeCtrl, k (xToeCtrl - xFoot), k),
    (xToe, fToe, kIso); beyond xToe the line of slope kIso."""
    k_iso, y_toe = MILLARD_FT_STIFFNESS_STRAIN / strain, MILLARD_FT_TOE_FORCE
    x_iso = 1.0 + strain
    x_toe = (y_toe - 1.0) / k_iso + x_iso
    x_foot = 1.0 + (x_toe - 1.0) / 10.0
    y_mid = y_toe * 0.5
    x_mid = (y_mid - 1.0) / k_iso + x_iso
    k_mid = (y_mid - 0.0) / (x_mid - x_foot)
    x_ctrl = x_foot + 0.5 * (x_mid - x_foot)
    return ((1.0, 0.0, 0.0), (x_ctrl, 0.0 + k_mid * (x_ctrl - x_foot), k_mid), (x_toe, y_toe, k_iso))


def millard_segment(knots: tuple, i: int, c: float) -> tuple:
    """The control points of segment i (between knots i and i + 1) at scaled curviness c (bezier.corner)."""
    (x0, y0, k0), (x1, y1, k1) = knots[i], knots[i + 1]
    return bezier.corner(x0, y0, k0, x1, y1, k1, c)


def millard_curve_value(knots: tuple, curviness: tuple, x: float, derivative: bool = False) -> float:
    """A smooth segmented curve (OpenSim's SmoothSegmentedFunction) at x: the Bézier segment holding x,
    its u with x(u) = x (bezier.root), y(u); beyond the first and last knots the end tangents.
    ``curviness[i]`` is segment i's scaled curviness. ``derivative``: dy/dx instead."""
    xs = tuple(k[0] for k in knots)
    i = bezier.segment_index(xs, x)
    if i < 0 or i == len(knots) - 1:
        x_end, y_end, k_end = knots[0] if i < 0 else knots[-1]
        return k_end if derivative else y_end + k_end * (x - x_end)
    seg = millard_segment(knots, i, curviness[i])
    u = bezier.root(seg, 1.0, 0.0, x)
    if derivative:
        return bezier.slope(*seg[4:], u) / bezier.slope(*seg[:4], u)
    return bezier.value(*seg[4:], u)


def _curvinesses(family: str) -> tuple:
    if family == "active":
        return (millard_curviness(MILLARD_FL_CURVINESS),) * 5
    if family == "velocity":
        c, e = millard_curviness(MILLARD_FV_CURVINESS_C), millard_curviness(MILLARD_FV_CURVINESS_E)
        return (c, c, e, e)
    return (millard_curviness(MILLARD_FP_CURVINESS if family == "passive" else MILLARD_FT_CURVINESS),) * 2


def _vectorised(f, x: ArrayLike) -> np.ndarray:
    return np.vectorize(f, otypes=[float])(np.asarray(x, dtype=float))


def millard_force_length(l: ArrayLike, transition_norm_fiber_length: float = 0.73, damped: bool = True,
                         derivative: bool = False) -> np.ndarray:
    """Millard's active force–length multiplier (OpenSim's ActiveForceLengthCurve with minimum_value 0,
    as the damped model forces, or 0.1, the undamped one's) at normalised fibre length l (Lopt)."""
    knots, c = millard_active_knots(transition_norm_fiber_length, damped), _curvinesses("active")
    return _vectorised(lambda x: millard_curve_value(knots, c, x, derivative), l)


def millard_force_velocity(V: ArrayLike, max_eccentric_velocity_force_multiplier: float = 1.4,
                           derivative: bool = False) -> np.ndarray:
    """Millard's force–velocity multiplier (OpenSim's ForceVelocityCurve with the slopes at vmax 0, as
    the damped model forces) at normalised lengthening velocity V (vmax Lopt/s): 0 at V <= -1, 1 at 0,
    fmaxE at V >= 1."""
    knots = millard_velocity_knots(max_eccentric_velocity_force_multiplier)
    return _vectorised(lambda x: millard_curve_value(knots, _curvinesses("velocity"), x, derivative), V)


def millard_force_velocity_inverse(fv: ArrayLike, max_eccentric_velocity_force_multiplier: float = 1.4) -> np.ndarray:
    """OpenSim 4.6's ForceVelocityInverseCurve of a Millard muscle (the undamped model's velocity law):
    the ForceVelocityCurve with its slopes at vmax 0.5 × those near vmax, x and y swapped, at force
    multiplier fv; beyond 0 and fmaxE its end tangents, slopes 1/(0.5 nearC) and 1/(0.5 nearE)."""
    knots = millard_velocity_knots(max_eccentric_velocity_force_multiplier, 0.5 * MILLARD_FV_NEAR_C,
                                   0.5 * MILLARD_FV_NEAR_E)
    inverse = tuple((y, x, 1.0 / k) for x, y, k in knots)
    c = _curvinesses("velocity")

    def one(f: float) -> float:
        i = bezier.segment_index(tuple(k[0] for k in inverse), f)
        if i < 0 or i == len(inverse) - 1:
            x_end, y_end, k_end = inverse[0] if i < 0 else inverse[-1]
            return y_end + k_end * (f - x_end)
        seg = millard_segment(knots, i, c[i])  # the forward segment: solve FV = y(u) = f, V = x(u)
        return bezier.value(*seg[:4], bezier.root(seg, 0.0, 1.0, f))

    return _vectorised(one, fv)


def millard_passive(l: ArrayLike, passive_fiber_strain_at_one_norm_force: float = 0.7,
                    derivative: bool = False) -> np.ndarray:
    """Millard's passive force–length multiplier (OpenSim's FiberForceLengthCurve with its fitted
    stiffnesses) at normalised fibre length l: 0 up to 1, 1 at 1 + e_P, its tangent beyond."""
    knots = millard_passive_knots(passive_fiber_strain_at_one_norm_force)
    return _vectorised(lambda x: millard_curve_value(knots, _curvinesses("passive"), x, derivative), l)


def millard_tendon_force(normalized_tendon_length: ArrayLike, tendon_strain_at_one_norm_force: float = 0.049,
                         derivative: bool = False) -> np.ndarray:
    """Millard's tendon force–length multiplier (OpenSim's TendonForceLengthCurve with its default toe)
    at tendon length / slack length lT: 0 up to 1, a toe to 2/3 F0, then the line of slope
    1.375/e_T through (1 + e_T, 1); the engines' ``tendon_curve="millard2012"``."""
    knots = millard_tendon_knots(tendon_strain_at_one_norm_force)
    return _vectorised(lambda x: millard_curve_value(knots, _curvinesses("tendon"), x, derivative),
                       normalized_tendon_length)
