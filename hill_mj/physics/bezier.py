"""C2 quintic Bézier corner segments, the pieces of Millard's curves, in the arithmetic every engine repeats.

OpenSim's SmoothSegmentedFunctionFactory builds each of Millard's curves (opensim-core,
OpenSim/Common/SmoothSegmentedFunctionFactory.cpp) from a few *knots* (x_i, y_i, dy/dx_i): between
two neighbouring knots one quintic Bézier "corner" segment (SegmentedQuinticBezierToolkit.cpp,
``calcQuinticBezierCornerControlPoints``) whose six control points follow in closed form from the two
ends, their slopes and a curviness c in [0, 1] (already scaled, 0.1 + 0.8 × the user's curviness):

    xC = (y1 - y0 - x1 k1 + x0 k0) / (k0 - k1)   where the end tangents meet ((x0 + x1)/2 if
                                                 |k0 - k1| <= sqrt(eps) = 1.4901161193847656e-8)
    yC = (xC - x1) k1 + y1
    P = (p0, m0, m0, m1, m1, p1),  m0 = p0 + c (C - p0),  m1 = p1 + c (C - p1)   (x and y alike)

With P1 = P2 and P3 = P4 the Bernstein form is, per coordinate,

    B(u)  = p0 (1-u)^5 + m0 [5 (1-u)^4 u + 10 (1-u)^3 u^2] + m1 [10 (1-u)^2 u^3 + 5 (1-u) u^4] + p1 u^5
    B'(u) = 5 (m0 - p0) (1-u)^4 + 30 (m1 - m0) (1-u)^2 u^2 + 5 (p1 - m1) u^4

so B(0) = p0, B(1) = p1, B'(0) = 5 (m0 - p0) and B'(1) = 5 (p1 - m1): the segment leaves p0 along the
slope k0 and reaches p1 along k1. Its second derivative in u at the ends, B''(0) = 20 (P2 - 2 P1 + P0)
= 20 (p0 - m0) and B''(1) = 20 (p1 - m1) lie along the end tangent itself, so
d2y/dx2 = (y'' x' - x'' y') / x'^3 = 0 at every knot: neighbouring segments, and the straight lines
beyond the first and last knots, join with equal value, slope and (zero) curvature, C2
(tests/test_millard_curves.py checks all three numerically).

A curve's value at x needs the segment's u with x(u) = x; more generally the engines need the u with
a x(u) + b y(u) = c (a, b >= 0, not both 0; both coordinates rise with u on Millard's curves):
a = 1, b = 0 is the value at x; a = beta, b = q solves Millard's damped force balance
q FV(V) + beta V = f along the force-velocity curve directly (V = x(u), FV = y(u)); a = 0, b = 1 is
the inverse curve's value. :func:`root` is a safeguarded Newton iteration on [0, 1] with a bisection
fallback and one fixed stopping rule (|du| <= U_TOL, a Newton step |du| <= NEWTON_U_TOL, h = 0, or MAX_STEPS
steps) that the C kernel
(``_kernel.c``, bezier_root) repeats operation for operation, so both give the same bits. OpenSim
iterates Newton to |x(u) - x| <= 100 eps from a spline guess; both land on the same root to rounding.

References:
    Millard M, Uchida T, Seth A, Delp SL (2013) J Biomech Eng 135:021005 (the curves, appendix).
    OpenSim SegmentedQuinticBezierToolkit, SmoothSegmentedFunctionFactory, SmoothSegmentedFunction
    (opensim-core, OpenSim/Common/).
"""

from __future__ import annotations

__all__ = ["corner", "value", "slope", "root", "segment_index", "ROOT_EPS", "U_TOL", "NEWTON_U_TOL", "MAX_STEPS"]

#: OpenSim's test for parallel end tangents in the corner construction: sqrt(machine epsilon).
ROOT_EPS = 1.4901161193847656e-08
#: :func:`root` stops when its step in u is at most U_TOL, or a Newton step at most NEWTON_U_TOL: Newton's
#: method converges quadratically here (h is smooth, h' > 0 on the bracket), so the iterate after a Newton step of
#: 1e-9 is within about |h''/(2 h')| 1e-18 of the root, below rounding (u in [0, 1]); bisection steps must shrink to
#: U_TOL. (Measured: 4.3 steps per root, against 6.0 with U_TOL alone, over 1000 steps of a swung millard muscle.)
U_TOL, NEWTON_U_TOL = 1e-15, 1e-9
#: The most steps :func:`root` takes (Newton converges in 3-6; bisection alone would need 50).
MAX_STEPS = 60


def corner(x0: float, y0: float, k0: float, x1: float, y1: float, k1: float, c: float) -> tuple:
    """The control points of the corner segment from (x0, y0) at slope k0 to (x1, y1) at slope k1 with
    scaled curviness c: (x0, xm0, xm1, x1, y0, ym0, ym1, y1) (the duplicated middle points once)."""
    if abs(k0 - k1) > ROOT_EPS:
        xc = (y1 - y0 - x1 * k1 + x0 * k0) / (k0 - k1)
    else:
        xc = (x1 + x0) / 2.0
    yc = (xc - x1) * k1 + y1
    return (x0, x0 + c * (xc - x0), x1 + c * (xc - x1), x1, y0, y0 + c * (yc - y0), y1 + c * (yc - y1), y1)


def value(p0: float, m0: float, m1: float, p1: float, u: float) -> float:
    """B(u) of one coordinate of a corner segment (module docstring)."""
    w = 1.0 - u
    u2, w2 = u * u, w * w
    return (p0 * (w2 * w2 * w) + m0 * (5.0 * w2 * w2 * u + 10.0 * w2 * w * u2)
            + m1 * (10.0 * w2 * u2 * u + 5.0 * w * u2 * u2) + p1 * (u2 * u2 * u))


def slope(p0: float, m0: float, m1: float, p1: float, u: float) -> float:
    """B'(u), the derivative in u of one coordinate of a corner segment."""
    w = 1.0 - u
    u2, w2 = u * u, w * w
    return 5.0 * (m0 - p0) * (w2 * w2) + 30.0 * (m1 - m0) * (w2 * u2) + 5.0 * (p1 - m1) * (u2 * u2)


def root(seg: tuple, a: float, b: float, c: float) -> float:
    """The u in [0, 1] with a x(u) + b y(u) = c on the segment ``seg`` (:func:`corner`'s tuple), where
    h(u) = a x(u) + b y(u) - c rises from h(0) <= 0 to h(1) >= 0 (the caller picks the segment):
    Newton's method from the secant of the ends, each step kept inside the bracket that h's sign
    maintains (a step outside it is replaced by the bracket's midpoint), until the step is at most U_TOL."""
    x0, xm0, xm1, x1, y0, ym0, ym1, y1 = seg
    h0 = a * x0 + b * y0 - c
    h1 = a * x1 + b * y1 - c
    if h0 >= 0.0:
        return 0.0
    if h1 <= 0.0:
        return 1.0
    lo, hi = 0.0, 1.0
    u = h0 / (h0 - h1)
    for _ in range(MAX_STEPS):  # (a coordinate with a zero weight is not evaluated)
        h = (a * value(x0, xm0, xm1, x1, u) if a != 0.0 else 0.0) + (b * value(y0, ym0, ym1, y1, u) if b != 0.0
                                                                     else 0.0) - c
        if h == 0.0:
            return u
        if h < 0.0:
            lo = u
        else:
            hi = u
        dh = (a * slope(x0, xm0, xm1, x1, u) if a != 0.0 else 0.0) + (b * slope(y0, ym0, ym1, y1, u) if b != 0.0
                                                                       else 0.0)
        step = h / dh if dh > 0.0 else 2.0  # no slope: bisect
        nu = u - step
        newton = lo < nu < hi
        if not newton:
            nu = 0.5 * (lo + hi)
        du = nu - u
        u = nu
        du = du if du > 0.0 else -du
        if du <= U_TOL or (newton and du <= NEWTON_U_TOL):
            break
    return u


def segment_index(xs: tuple, x: float) -> int:
    """The segment of a curve with knot abscissae ``xs`` (rising) that holds x, as OpenSim's
    ``calcIndex``: the first i with xs[i] <= x < xs[i + 1], the last for x = xs[-1]; -1 below the first
    knot and len(xs) - 1 beyond the last (where the curve is its end tangent)."""
    if x < xs[0]:
        return -1
    n = len(xs) - 1
    for i in range(n):
        if x < xs[i + 1]:
            return i
    return n - 1 if x == xs[n] else n
