"""The thelen2003 curve family without OpenSim: Thelen (2003)'s equations at their defining points and
in closed form, the velocity law and its inverse, the backward-Euler update's residual, parameter
checks, and a muscle's steady states and a transient against the force balance and an independent
ODE solver. (Against OpenSim itself: tests/test_thelen_opensim.py.)"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.engine import actuator
from hill_mj.physics.curves import (THELEN_SPEED_LIMIT, ThelenCurves, thelen_force_length, thelen_force_velocity,
                            thelen_passive, thelen_tendon_force, thelen_velocity)
from hill_mj.physics.params import ParameterError

from conftest import isometric_rise, slider_spec

DEFAULTS = ThelenCurves()
CHANGED = ThelenCurves(max_contraction_velocity=8.0, FmaxMuscleStrain=0.45, KshapeActive=0.35, KshapePassive=4.0,
                       Af=0.3, Flen=1.8, fv_linear_extrap_threshold=0.9, minimum_activation=0.05,
                       FmaxTendonStrain=0.033)


# --- the equations at their defining points ------------------------------------------------------

@pytest.mark.parametrize("c", [DEFAULTS, CHANGED], ids=["defaults", "changed"])
def test_the_force_length_curves_pass_through_their_defining_points(c):
    # FL(1) = 1, halved at 1 +/- sqrt(K ln 2); FP 0 up to l = 1, 1 at 1 + e0, doubling (+1) every
    # e0 ln2 / kPE beyond 1.
    assert float(thelen_force_length(1.0, c.KshapeActive)) == 1.0
    half = math.sqrt(c.KshapeActive * math.log(2.0))
    np.testing.assert_allclose(thelen_force_length([1.0 - half, 1.0 + half], c.KshapeActive), 0.5, rtol=1e-14)
    assert float(thelen_passive(0.7, c.KshapePassive, c.FmaxMuscleStrain)) == 0.0
    assert float(thelen_passive(1.0, c.KshapePassive, c.FmaxMuscleStrain)) == 0.0
    assert float(thelen_passive(1.0 + c.FmaxMuscleStrain, c.KshapePassive, c.FmaxMuscleStrain)) == pytest.approx(1.0)
    l = np.linspace(1.01, 1.8, 40)
    shifted = thelen_passive(l + c.FmaxMuscleStrain * math.log(2.0) / c.KshapePassive, c.KshapePassive,
                             c.FmaxMuscleStrain)
    unit = 1.0 / math.expm1(c.KshapePassive)
    np.testing.assert_allclose(shifted + unit, 2.0 * (thelen_passive(l, c.KshapePassive, c.FmaxMuscleStrain) + unit),
                               rtol=1e-12)


@pytest.mark.parametrize("eT", [0.033, 0.04, 0.1])
def test_the_tendon_curve_has_its_toe_and_its_line(eT):
    # 0 at slack, 0.33 at the toe's end e_toe = 0.609 e_T (Thelen's rounded figure), 1 at e_T; the line
    # is the toe's tangent there (OpenSim's exact e_toe makes the slope continuous), linear beyond.
    e3 = math.exp(3.0)
    e_toe = 99.0 * eT * e3 / (166.0 * e3 - 67.0)
    assert e_toe / eT == pytest.approx(0.609, abs=5e-4)
    assert float(thelen_tendon_force(1.0, eT)) == 0.0 and float(thelen_tendon_force(0.98, eT)) == 0.0
    assert float(thelen_tendon_force(1.0 + e_toe, eT)) == pytest.approx(0.33, rel=1e-12)
    assert float(thelen_tendon_force(1.0 + eT, eT)) == pytest.approx(1.0, rel=1e-12)
    h = 1e-7 * eT
    below = (float(thelen_tendon_force(1.0 + e_toe, eT)) - float(thelen_tendon_force(1.0 + e_toe - h, eT))) / h
    above = (float(thelen_tendon_force(1.0 + e_toe + h, eT)) - float(thelen_tendon_force(1.0 + e_toe, eT))) / h
    assert below == pytest.approx(above, rel=1e-5) == pytest.approx(0.67 / (eT - e_toe), rel=1e-5)
    e = np.linspace(0.0, e_toe, 20)
    np.testing.assert_allclose(thelen_tendon_force(1.0 + e, eT), 0.33 * np.expm1(3.0 * e / e_toe) / (e3 - 1.0),
                               rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("c", [DEFAULTS, CHANGED], ids=["defaults", "changed"])
@pytest.mark.parametrize("a", [1.0, 0.5, 0.2])
def test_the_force_velocity_curve_is_thelens(c, a):
    # With c_a = 0.25 + 0.75 a (the activation-dependent vmax): FV(0) = 1, FV(-c_a) = 0, Hill's
    # hyperbola (F + Af)(-V + Af c_a) = (1 + Af) Af c_a for shortening, t Flen at the end of the
    # lengthening curve, and lines beyond both ends on the curve's tangent (value and slope continuous).
    ca = 0.25 + 0.75 * a
    fv = lambda V: float(thelen_force_velocity(V, a, c))
    assert fv(0.0) == 1.0 and fv(-ca) == pytest.approx(0.0, abs=1e-15)
    V = np.linspace(-ca, 0.0, 30)
    np.testing.assert_allclose((thelen_force_velocity(V, a, c) + c.Af) * (-V + c.Af * ca), (1.0 + c.Af) * c.Af * ca,
                               rtol=1e-13)
    k = (2.0 + 2.0 / c.Af) / (c.Flen - 1.0)
    t = c.fv_linear_extrap_threshold
    V_t = ca * (t * c.Flen - 1.0) / (k * c.Flen * (1.0 - t))  # eq. 6 at Fm = t Flen
    assert fv(V_t) == pytest.approx(t * c.Flen, rel=1e-12)
    h = 1e-6
    for V0, beyond in ((-ca, -10.0), (V_t, 10.0)):
        left = (fv(V0) - fv(V0 - h)) / h
        right = (fv(V0 + h) - fv(V0)) / h
        assert left == pytest.approx(right, rel=1e-4), V0
        assert fv(V0 + beyond) - fv(V0) == pytest.approx(beyond * right, rel=1e-4)  # a line beyond
    assert fv(0.5 * V_t) < t * c.Flen < c.Flen  # below the plateau Flen on the curve


@pytest.mark.parametrize("c", [DEFAULTS, CHANGED], ids=["defaults", "changed"])
@pytest.mark.parametrize("a", [1.0, 0.5, 0.2, 0.0])
@pytest.mark.parametrize("fl", [1.0, 0.6])
def test_the_velocity_law_inverts_the_force_velocity_curve(c, a, fl):
    # The velocity law (OpenSim's calcdlceN) at the active force q FV(V) gives V back, on every branch;
    # below the minimum activation both read a = minimum_activation.
    am = max(a, c.minimum_activation)
    V = np.linspace(-2.0, 3.0, 501)
    back = [thelen_velocity(am * fl * float(f), a, fl, c) for f in thelen_force_velocity(V, a, c)]
    np.testing.assert_allclose(back, V, rtol=0, atol=1e-12)
    assert thelen_velocity(0.0, a, fl, c) == pytest.approx(-(0.25 + 0.75 * am))  # unloaded: the activation's vmax
    assert thelen_velocity(am * fl, a, fl, c) == 0.0  # isometric at its full active force


def test_the_engines_scalar_law_is_the_curves():
    # hill_mj.engine.actuator.ce_velocity (what the engines compute, bit for bit) at a fibre length and SE stress
    # equals the curves': v = -vmax V(P/P0 - FP, a, FL).
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", curves="thelen2003", implicit=True,
                       optimal_length_L0=0.6)
    m = spec.compile()
    mu = hill_mj.muscle(m, "m")
    c, p = mu.thelen_curves, mu.params
    law = actuator.velocity_law(m.actuator_dynprm[0], m.actuator_gainprm[0])
    vmax = p.Vmax_L0_s
    for A in (1.0, 0.4, 0.0):
        for x in (-0.12, -0.03, 0.0, 0.05, 0.1):  # fibres from 0.88 to 1.2 Lopt
            for e in (-0.4, -0.25, -0.2, -0.15):
                P = max(p.alpha_mN_mm2_per_L0 * (e + x), 0.0)
                l = (mu.ce_length_ref_L0 - x) / mu.optimal_length_L0
                fl = float(thelen_force_length(l, c.KshapeActive))
                fp = float(thelen_passive(l, c.KshapePassive, c.FmaxMuscleStrain))
                expected = -vmax * thelen_velocity(P / p.P0_mN_mm2 - fp, A, fl, c)
                expected = min(max(expected, -THELEN_SPEED_LIMIT * vmax), THELEN_SPEED_LIMIT * vmax)
                got = actuator.ce_velocity(law, e, 0.0, x, A)
                assert got == pytest.approx(expected, rel=1e-12, abs=1e-12 * vmax), (A, x, e)


@pytest.mark.parametrize("A", [1.0, 0.3, 0.0])
@pytest.mark.parametrize("e, lengthening", [(-0.2, 0.0), (-0.3, -2.0), (-0.1, 3.0), (-0.45, 0.0)])
@pytest.mark.parametrize("dt", [1e-4, 1e-3, 1e-2])
def test_the_backward_euler_step_solves_its_equation(A, e, lengthening, dt):
    # The step's end x is the root of x - s - dt v(x) (v the velocity law at the step's MTU length): the
    # residual is within the solver's tolerance, at short and long steps, fibres shortening and lengthening.
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", curves="thelen2003", implicit=True)
    m = spec.compile()
    law = actuator.velocity_law(m.actuator_dynprm[0], m.actuator_gainprm[0])
    for s in (-0.05, 0.0, 0.04):
        x = actuator.solve_backward_euler(law, e, lengthening, s, A, dt)
        residual = x - s - dt * actuator.ce_velocity(law, e, lengthening, x, A)
        slope = 1.0 + dt * abs((actuator.ce_velocity(law, e, lengthening, x + 1e-7, A)
                                - actuator.ce_velocity(law, e, lengthening, x - 1e-7, A)) / 2e-7)
        assert abs(residual) <= max(actuator.X_TOL_L0 * slope, 1e-13), (s, x, residual)
        assert x != s or actuator.ce_velocity(law, e, lengthening, s, A) == 0.0  # it moved where v is not 0


# --- parameters ----------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, message", [
    ("Flen", 1.0, "ThelenCurves.Flen = 1.0 is not allowed: it must be above 1"),
    ("fv_linear_extrap_threshold", 0.7, "ThelenCurves.fv_linear_extrap_threshold = 0.7 is not allowed: it must be "
                                        "above 1/Flen"),
    ("fv_linear_extrap_threshold", 1.0, "and below 1"),
    ("minimum_activation", 0.0, "ThelenCurves.minimum_activation = 0.0 is not allowed: it must be in \\(0, 1\\)"),
    ("Af", -0.25, "ThelenCurves.Af = -0.25 is not allowed: it must be positive"),
    ("KshapeActive", math.nan, "ThelenCurves.KshapeActive = nan is not a finite number"),
    ("FmaxTendonStrain", True, "ThelenCurves.FmaxTendonStrain = True is not a finite number"),
])
def test_thelen_curves_refuse_bad_values(field, value, message):
    with pytest.raises(ParameterError, match=message):
        ThelenCurves(**{field: value})


@pytest.mark.parametrize("options, message", [
    (dict(curves="thelen2003"), "curves = 'thelen2003' needs implicit=True"),
    (dict(curves="thelen2003", implicit=True, force_length_shape=0.45), "do not apply to curves='thelen2003'"),
    (dict(curves="hill", thelen_curves=ThelenCurves()), "thelen_curves belongs to curves='thelen2003'"),
    (dict(curves="thelen2003", implicit=True, thelen_curves=ThelenCurves()), "thelen_curves.max_contraction_velocity"),
    (dict(curves="thelen2003", implicit=True, optimal_length_L0=0.6,
          thelen_curves=ThelenCurves(max_contraction_velocity=hill_mj.HillParams.edl().Vmax_L0_s / 0.6)),
     "thelen_curves.Af = 0.25 differs from params' a/P0"),
])
def test_add_muscle_refuses_inconsistent_thelen_options(options, message):
    spec = slider_spec(1)
    with pytest.raises(ParameterError, match=message):
        hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", **options)


@pytest.mark.parametrize("options", [dict(a_rel=0.3), dict(b_per_s=3.0), dict(force_length=True),
                                     dict(degroote_curves=hill_mj.DeGrooteCurves())])
def test_attach_muscle_refuses_options_that_thelens_curves_set(options):
    spec = slider_spec(1)
    with pytest.raises(ParameterError, match="does not apply to curves='thelen2003'|belongs to curves='degroote2016'"):
        hill_mj.attach_muscle(spec, name="m", tendon="mtu0", max_force_N=1000.0, optimal_length_m=0.4,
                              tendon_slack_length_m=0.55, curves="thelen2003", **options)


def _attached(curves: ThelenCurves | None = CHANGED, dt: float = 1e-3, **options):
    spec = slider_spec(1)
    spec.option.timestep = dt
    hill_mj.attach_muscle(spec, name="m", tendon="mtu0", fiber="edl", max_force_N=1000.0, optimal_length_m=0.4,
                          tendon_slack_length_m=0.55, curves="thelen2003", thelen_curves=curves, **options)
    m = spec.compile()
    return m, hill_mj.muscle(m, "m")


def test_attached_curves_round_trip_through_the_compiled_model():
    m, mu = _attached()
    assert mu.curves == "thelen2003" and mu.implicit and mu.mujoco_curves is None and mu.degroote_curves is None
    assert dataclasses.asdict(mu.thelen_curves) == pytest.approx(dataclasses.asdict(CHANGED), rel=1e-12)
    p = mu.params
    assert p.a_mN_mm2 / p.P0_mN_mm2 == pytest.approx(CHANGED.Af, rel=1e-12)  # Af is Hill's a/P0
    assert p.Vmax_L0_s * mu.length_scale_m / 0.4 == pytest.approx(CHANGED.max_contraction_velocity, rel=1e-12)
    # the linear tendon through (FmaxTendonStrain, F0)
    assert p.alpha_mN_mm2_per_L0 * p.Lse0_L0 * CHANGED.FmaxTendonStrain == pytest.approx(p.P0_mN_mm2, rel=1e-12)
    assert m.actuator_gainprm[mu.actuator, 6] == 3.0 and m.actuator_gainprm[mu.actuator, 1] == CHANGED.Flen


# --- a muscle's steady states and a transient ------------------------------------------------------

@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("A", [1.0, 0.5, 0.0])
@pytest.mark.parametrize("length_m", [0.93, 1.0, 1.1])
def test_a_held_muscle_settles_on_the_force_balance(engine, A, length_m):
    # Held isometric at activation A (A = u, no dynamics), the fibre comes to rest (V = 0, FV = 1) where the
    # tendon's force is F0 (max(A, minimum_activation) FL(l) + FP(l)); equilibrate puts it there at once.
    m, mu = _attached(activation=hill_mj.EXCITATION)
    d = mujoco.MjData(m)
    d.ctrl[0] = A
    d.qpos[0] = length_m
    hill_mj.relax(m, d)
    c = CHANGED
    with hill_mj.installed(engine):
        for _ in range(1500):
            mujoco.mj_step(m, d)
            d.qpos[0], d.qvel[0] = length_m, 0.0
    l = mu.ce_length(d) / mu.optimal_length_L0
    expected = mu.max_force_N * (max(A, c.minimum_activation) * float(thelen_force_length(l, c.KshapeActive))
                                 + float(thelen_passive(l, c.KshapePassive, c.FmaxMuscleStrain)))
    assert abs(mu.ce_velocity(d)) < 1e-9
    assert mu.force_N(d) == pytest.approx(expected, rel=1e-9)
    settled = mu.force_N(d)
    hill_mj.relax(m, d)
    hill_mj.equilibrate(m, d)  # A: its ctrl
    mujoco.mj_forward(m, d)
    assert mu.force_N(d) == pytest.approx(settled, rel=1e-8)


def _isometric_rise(dt: float):
    """hill_mj's run from rest to full activation at a fixed MTU length, the backward-Euler update at
    ``dt``: (the initial fibre length m, times s and tendon forces N every 2 ms for 0.1 s), and the muscle."""
    m, mu = _attached(dt=dt, activation=hill_mj.EXCITATION)
    return (*isometric_rise(m, mu, dt), mu)


def test_an_isometric_rise_follows_an_independent_solution_of_the_same_ode():
    # From rest to full activation at a fixed MTU length: hill_mj's backward-Euler runs against scipy's
    # Radau on the same ODE, dl/dt = vmax Lopt V((F_SE - FP(l))/F0, 1, FL(l)), with the linear tendon
    # F_SE = F0 (L - l - slack)/(e_T slack). Backward Euler is first order: measured 0.26 % F0 apart at
    # 0.1 ms (in the first 2 ms of the rise), ten times closer at 0.01 ms.
    from scipy.integrate import solve_ivp

    l0, times, ours, mu = _isometric_rise(1e-4)
    _, _, finer, _ = _isometric_rise(1e-5)
    c, F0, X = CHANGED, mu.max_force_N, mu.length_scale_m
    L_m, slack_m, lopt_m = 1.0 * X, 0.55, 0.4

    def tendon(l):
        return F0 * max(L_m - l - slack_m, 0.0) / (c.FmaxTendonStrain * slack_m)

    def rhs(t, y):
        l = y[0] / lopt_m
        fl = float(thelen_force_length(l, c.KshapeActive))
        fp = float(thelen_passive(l, c.KshapePassive, c.FmaxMuscleStrain))
        return [c.max_contraction_velocity * lopt_m * thelen_velocity(tendon(y[0]) / F0 - fp, 1.0, fl, c)]

    sol = solve_ivp(rhs, (0.0, times[-1]), [l0], method="Radau", t_eval=times, rtol=1e-10, atol=1e-13)
    theirs = np.array([tendon(l) for l in sol.y[0]])
    assert theirs[-1] > 0.9 * F0 and theirs[0] < 0.6 * F0  # a rise, to near F0
    error, error_fine = np.max(np.abs(ours - theirs)), np.max(np.abs(finer - theirs))
    assert error < 0.003 * F0
    assert 5.0 < error / error_fine < 20.0  # first-order convergence onto scipy's solution


def test_the_velocity_beyond_the_extrapolation_edge_is_the_tangent_and_survives_a_vanished_force_length():
    # Beyond t q Flen the velocity is the tangent there: value c (t Flen - 1)/(k (Flen - t Flen)) (q cancels)
    # and slope the lengthening branch's derivative there, c q (Flen - 1) / (k (q Flen - f)²). A fibre whose force-length
    # factor has underflowed to 2.5e-270 (far off its optimum) carrying 115 F0 gets a huge velocity, not a
    # division by zero (the engines cap it).
    from hill_mj.physics.curves import thelen_velocity_scaled
    Af, Flen, t = 0.25, 1.4, 0.95
    k = (2.0 + 2.0 / Af) / (Flen - 1.0)
    for q, c in ((1.0, 1.0), (0.37, 0.5), (2e-3, 0.3)):
        edge = t * Flen * q
        lengthening = lambda f: c * (f - q) / (k * (q * Flen - f))
        slope = c * q * (Flen - 1.0) / (k * (q * Flen - edge) ** 2)  # d/df of the lengthening branch at the edge
        for f in (edge * 1.01, edge * 1.5, edge * 3.0):
            V = thelen_velocity_scaled(f, q, c, 1.0 / Af, k, Flen, t * Flen)
            assert V == pytest.approx(lengthening(edge) + slope * (f - edge), rel=1e-12)
    V = thelen_velocity_scaled(115.0, 2.5e-270, 0.25, 1.0 / Af, k, Flen, t * Flen)
    assert V > 1e200  # finite or inf, and lengthening
