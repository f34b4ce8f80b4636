"""Curve families of the contractile element: how its force depends on its length and velocity.

A Hill muscle's fibre (CE) and tendon (SE) are in series, so the tendon stress P is also the
fibre's: P = P_passive(Lce) + P_active(Lce, v_ce, A). Each family gives the fibre's *velocity law*,
v_ce as a function of the tendon stress, the fibre length and the activation A (the inverse of its
force–velocity curve); the engines (:mod:`hill_mj.actuator`, ``_kernel.c``) integrate it, explicitly
or by backward Euler (:func:`hill_mj.actuator.solve_backward_euler`). A muscle's family is stored in
its actuator (``gainprm[6]``, :data:`FAMILY_CODES`). Velocities are shortening-positive, lengths in
L0 (the model's length unit), stresses in mN/mm².

``hill`` (code 0): Hill's (1938) hyperbola, today's behaviour
    v_ce = b (q P0 - Pa) / (a + Pa),   q = A f_L(Lce),   Pa = P - P_passive
    with the optional Gaussian force–length f_L = exp(-(Lce/Lopt - 1)² / shape) (Thelen 2003) and
    the optional lengthening branch of :func:`hill_mj.model.add_muscle` (Katz 1939). Where the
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

Both families keep a parallel elastic (passive) element: MuJoCo's FP with its ``fpmax`` and
``lmax`` (``fpmax = 0`` switches it off, the default for the ``hill`` family's slider rig).

Adding a family: its velocity law here (equations and sources), the same arithmetic in
``_kernel.c`` and in :func:`hill_mj.actuator.ce_velocity`, a code in :data:`FAMILY_CODES`, and a line
in the engine-agreement tests.

References:
    Hill AV (1938) Proc R Soc Lond B 126:136–195.
    Katz B (1939) J Physiol 96:45–64.
    Thelen DG (2003) J Biomech Eng 125:70–77.
    Millard M, Uchida T, Seth A, Delp SL (2013) J Biomech Eng 135:021005.
    MuJoCo documentation, Modeling → Muscles (mujoco.readthedocs.io).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from hill_mj.params import ParameterError

__all__ = [
    "FAMILIES",
    "FAMILY_CODES",
    "MuJoCoCurves",
    "MUJOCO_FIBER_DAMPING",
    "mujoco_force_length",
    "mujoco_force_velocity",
    "mujoco_passive",
    "mujoco_velocity",
    "passive_rest_stress",
]

#: Curve families by name, with the code stored in a Hill actuator's gainprm[6].
FAMILY_CODES = {"hill": 0.0, "mujoco": 1.0}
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
                        curves: "MuJoCoCurves") -> float:
    """The stress P a relaxed fibre's passive element pulls against its SE at rest, in P0's units:
    the root of P = P0 fpmax FP(x), x = (Lce - P / alpha) / Lopt + length_offset, where Lce
    (``fibre_length_L0``) is the fibre length with the SE carrying nothing and alpha the SE's
    stiffness (stress per L0). The left side rises with P and the right falls, so the root is
    unique, in [0, the passive stress at Lce]; 0 where the fibre is not stretched beyond its optimum."""

    def excess(P: float) -> float:
        x = (fibre_length_L0 - P / alpha) / optimal_length_L0 + curves.length_offset
        return P - P0 * curves.fpmax * float(mujoco_passive(x, curves.lmax))

    top = -excess(0.0)
    return 0.0 if top <= 0.0 else float(brentq(excess, 0.0, top, xtol=1e-14, rtol=1e-15))
