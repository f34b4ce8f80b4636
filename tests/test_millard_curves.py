"""The millard2012 curves: the quintic Bézier corner construction in closed form (end points and slopes,
C2 joints, the root's stopping rule), the curves' defining points, the inverse pair, parameter checks,
and each curve against OpenSim 4.6's own curve objects at default and changed parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hill_mj.physics import bezier
from hill_mj.physics.curves import (MILLARD_FL_MAX_ACTIVE, MILLARD_FL_MIN_ACTIVE, MILLARD_FV_NEAR_C, MILLARD_FV_NEAR_E,
                            MillardCurves, millard_active_knots, millard_curve_value, millard_curviness,
                            millard_force_length, millard_force_velocity, millard_force_velocity_inverse,
                            millard_passive, millard_passive_knots, millard_segment, millard_tendon_force,
                            millard_tendon_knots, millard_velocity_knots)
from hill_mj.physics.params import ParameterError

#: Every curve and its knots, scaled curvinesses and parameters (defaults and changed ones).
CURVES = {
    "active": (lambda: millard_active_knots(0.73), (millard_curviness(1.0),) * 5),
    "active changed": (lambda: millard_active_knots(0.6259, damped=False), (millard_curviness(1.0),) * 5),
    "velocity": (lambda: millard_velocity_knots(1.4), (millard_curviness(0.6),) * 2 + (millard_curviness(0.9),) * 2),
    "velocity changed": (lambda: millard_velocity_knots(1.8, 0.125, 0.075),
                         (millard_curviness(0.6),) * 2 + (millard_curviness(0.9),) * 2),
    "passive": (lambda: millard_passive_knots(0.7), (millard_curviness(0.75),) * 2),
    "passive changed": (lambda: millard_passive_knots(0.45), (millard_curviness(0.75),) * 2),
    "tendon": (lambda: millard_tendon_knots(0.049), (millard_curviness(0.5),) * 2),
    "tendon changed": (lambda: millard_tendon_knots(0.033), (millard_curviness(0.5),) * 2),
}


@pytest.mark.parametrize("name", CURVES)
def test_each_segment_starts_and_ends_at_its_knots_along_their_slopes(name):
    knots, c = CURVES[name][0](), CURVES[name][1]
    for i in range(len(knots) - 1):
        seg = millard_segment(knots, i, c[i])
        xs, ys = seg[:4], seg[4:]
        assert (bezier.value(*xs, 0.0), bezier.value(*ys, 0.0)) == pytest.approx(knots[i][:2], abs=1e-15)
        assert (bezier.value(*xs, 1.0), bezier.value(*ys, 1.0)) == pytest.approx(knots[i + 1][:2], abs=1e-15)
        for u, k in ((0.0, knots[i][2]), (1.0, knots[i + 1][2])):
            assert bezier.slope(*ys, u) / bezier.slope(*xs, u) == pytest.approx(k, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name", CURVES)
def test_the_curves_are_c2_at_every_knot_and_into_their_end_lines(name):
    # Value, slope and curvature from either side of each knot, by differences of the evaluated curve
    # (steps 1e-4 and 1e-5 of the span): equal within the differences' error; the curvature 0 at the knots.
    knots, c = CURVES[name][0](), CURVES[name][1]
    span = knots[-1][0] - knots[0][0]
    h = 1e-4 * span

    def f(x):
        return millard_curve_value(knots, c, x)

    for x, y, k in knots:
        assert f(x) == pytest.approx(y, abs=1e-14)
        left, right = (f(x) - f(x - h)) / h, (f(x + h) - f(x)) / h
        assert left == pytest.approx(k, abs=2e-3 * (1 + abs(k))) and right == pytest.approx(k, abs=2e-3 * (1 + abs(k)))
        g = 0.1 * h  # the curvature grows linearly away from the knot: a tenth of the step
        curvature = (f(x + g) - 2 * f(x) + f(x - g)) / (g * g)
        # away from the knot the curvature is of order slope change / segment width; at the knot ~0
        scale = max(abs(k2 - k1) / (x2 - x1) for (x1, _, k1), (x2, _, k2) in zip(knots, knots[1:]))
        assert abs(curvature) < 0.02 * scale, (x, curvature, scale)


def test_the_root_solves_a_x_plus_b_y_and_stops_by_its_fixed_rule():
    seg = millard_segment(millard_velocity_knots(1.4), 1, millard_curviness(0.6))
    for a, b, c in ((1.0, 0.0, -0.5), (0.0, 1.0, 0.4), (0.1, 0.7, 0.2)):
        u = bezier.root(seg, a, b, c)
        h = a * bezier.value(*seg[:4], u) + b * bezier.value(*seg[4:], u) - c
        assert abs(h) < 1e-15
    assert bezier.root(seg, 1.0, 0.0, seg[0] - 1.0) == 0.0 and bezier.root(seg, 1.0, 0.0, seg[3] + 1.0) == 1.0


def test_the_defining_points():
    assert float(millard_force_length(1.0)) == pytest.approx(1.0, abs=1e-15)
    assert float(millard_force_length(MILLARD_FL_MIN_ACTIVE - 0.1)) == 0.0
    assert float(millard_force_length(MILLARD_FL_MAX_ACTIVE + 0.1, damped=False)) == pytest.approx(0.1, abs=1e-15)
    assert float(millard_force_velocity(0.0)) == pytest.approx(1.0, abs=1e-15)
    assert float(millard_force_velocity(-1.5)) == 0.0 and float(millard_force_velocity(1.5, 1.6)) == pytest.approx(1.6)
    assert float(millard_passive(1.0)) == 0.0 and float(millard_passive(1.7)) == pytest.approx(1.0, abs=1e-15)
    assert float(millard_passive(1.8, derivative=True)) == pytest.approx(2.0 / 0.7)  # its line beyond 1 + e_P
    assert float(millard_tendon_force(1.0 + 0.049)) == pytest.approx(1.0, abs=1e-14)
    assert float(millard_tendon_force(1.0)) == 0.0 and float(millard_tendon_force(0.99)) == 0.0
    assert float(millard_tendon_force(1.06, derivative=True)) == pytest.approx(1.375 / 0.049)


def test_the_inverse_curve_undoes_the_force_velocity_curve_with_its_own_end_slopes():
    # The inverse curve is the force-velocity curve with slopes 0.5 x near at vmax, x and y swapped.
    knots = millard_velocity_knots(1.4, 0.5 * MILLARD_FV_NEAR_C, 0.5 * MILLARD_FV_NEAR_E)
    c = (millard_curviness(0.6),) * 2 + (millard_curviness(0.9),) * 2
    V = np.linspace(-1.2, 1.2, 97)
    fv = [millard_curve_value(knots, c, v) for v in V]
    np.testing.assert_allclose(millard_force_velocity_inverse(fv), V, atol=1e-13)


@pytest.mark.parametrize("field, value, match", [
    ("fiber_damping", -0.1, "zero or positive"),
    ("minimum_activation", 1.0, r"in \[0, 1\)"),
    ("passive_fiber_strain_at_one_norm_force", 5.0, r"in \(0, 5\)"),
    ("tendon_strain_at_one_norm_force", 0.0, "positive"),
    ("max_eccentric_velocity_force_multiplier", 1.1, "above 1 \\+ the eccentric slope"),
    ("transition_norm_fiber_length", 0.4, "min_norm_active_fiber_length"),
    ("max_contraction_velocity", math.nan, "not a finite number"),
])
def test_bad_curve_parameters_are_refused_by_name(field, value, match):
    with pytest.raises(ParameterError, match=field + ".*" + match if field != "max_contraction_velocity" else match):
        MillardCurves(**{field: value})


def test_small_damping_is_opensims_undamped_model():
    assert MillardCurves(fiber_damping=0.0005).fiber_damping == 0.0 and not MillardCurves(fiber_damping=0.0).damped
    with pytest.raises(ParameterError, match="minimum_activation.*undamped"):
        MillardCurves(fiber_damping=0.0, minimum_activation=0.005)


# --- against OpenSim's own curve objects -----------------------------------------------------------------

#: OpenSim's curves and hill_mj's agree to this (both solve the same Bézier segment for u; measured
#: 2e-14 to 5e-13 in the values, 2e-11 in the tendon curve's slope, whose line is 28 F0 per strain).
OPENSIM_TOL = 1e-12


def _osim_curve(osim, name):
    build = {
        "active": lambda: _set(osim.ActiveForceLengthCurve(), minimum_value=0.0),
        "active changed": lambda: _set(osim.ActiveForceLengthCurve(), minimum_value=0.1,
                                       transition_norm_fiber_length=0.6259),
        "velocity": lambda: osim.ForceVelocityCurve(),
        "velocity changed": lambda: _set(osim.ForceVelocityCurve(), max_eccentric_velocity_force_multiplier=1.8),
        "inverse": lambda: _set(osim.ForceVelocityInverseCurve(), concentric_slope_at_vmax=0.125,
                                eccentric_slope_at_vmax=0.075),
        "inverse changed": lambda: _set(osim.ForceVelocityInverseCurve(), concentric_slope_at_vmax=0.125,
                                        eccentric_slope_at_vmax=0.075, max_eccentric_velocity_force_multiplier=1.8),
        "passive": lambda: osim.FiberForceLengthCurve(),
        "passive changed": lambda: _set(osim.FiberForceLengthCurve(), strain_at_one_norm_force=0.45),
        "tendon": lambda: osim.TendonForceLengthCurve(),
        "tendon changed": lambda: _set(osim.TendonForceLengthCurve(), strain_at_one_norm_force=0.033),
    }
    return build[name]()


def _set(curve, **properties):
    for name, value in properties.items():
        getattr(curve, f"set_{name}")(value)
    curve.ensureCurveUpToDate()
    return curve


OURS = {
    "active": (lambda x, d: millard_force_length(x, derivative=d), np.linspace(0.2, 2.2, 201)),
    "active changed": (lambda x, d: millard_force_length(x, 0.6259, damped=False, derivative=d), np.linspace(0.2, 2.2, 201)),
    "velocity": (lambda x, d: millard_force_velocity(x, derivative=d), np.linspace(-1.3, 1.3, 201)),
    "velocity changed": (lambda x, d: millard_force_velocity(x, 1.8, derivative=d), np.linspace(-1.3, 1.3, 201)),
    "inverse": (lambda x, d: millard_force_velocity_inverse(x), np.linspace(-0.2, 1.6, 201)),
    "inverse changed": (lambda x, d: millard_force_velocity_inverse(x, 1.8), np.linspace(-0.2, 2.0, 201)),
    "passive": (lambda x, d: millard_passive(x, derivative=d), np.linspace(0.8, 2.0, 201)),
    "passive changed": (lambda x, d: millard_passive(x, 0.45, derivative=d), np.linspace(0.8, 2.0, 201)),
    "tendon": (lambda x, d: millard_tendon_force(x, derivative=d), np.linspace(0.95, 1.1, 201)),
    "tendon changed": (lambda x, d: millard_tendon_force(x, 0.033, derivative=d), np.linspace(0.95, 1.1, 201)),
}


@pytest.mark.opensim
@pytest.mark.parametrize("name", OURS)
def test_each_curve_is_opensims(name):
    osim = pytest.importorskip("opensim")
    curve, (ours, xs) = _osim_curve(osim, name), OURS[name]
    theirs = np.array([curve.calcValue(float(x)) for x in xs])
    np.testing.assert_allclose(ours(xs, False), theirs, rtol=0, atol=OPENSIM_TOL)
    if not name.startswith("inverse"):
        slopes = np.array([curve.calcDerivative(float(x), 1) for x in xs])
        np.testing.assert_allclose(ours(xs, True), slopes, rtol=OPENSIM_TOL, atol=OPENSIM_TOL * 50)
