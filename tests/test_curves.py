"""MuJoCo's muscle curves in hill_mj.physics.curves against MuJoCo's own mju_muscleGain / mju_muscleBias, the
closed-form inverse of the force-velocity balance, the actuator's scalar copies of the curves, the
MuJoCoCurves and add_muscle checks, and the backward-Euler root against brute-force bisection."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.engine import actuator
from hill_mj.physics.curves import (MUJOCO_FIBER_DAMPING, MuJoCoCurves, mujoco_force_length, mujoco_force_velocity,
                            mujoco_passive, mujoco_velocity)
from hill_mj.physics.params import ParameterError

from conftest import slider_spec

# (range0, range1, force, scale, lmin, lmax, vmax, fpmax, fvmax): MuJoCo's defaults (force -1: F0 from
# scale / acc0), then fvmax 1.0 and 1.8, a wide force-length curve, and a positive force.
PRM_SETS = [
    (0.75, 1.05, -1.0, 200.0, 0.5, 1.6, 1.5, 1.3, 1.2),
    (0.75, 1.05, 300.0, 200.0, 0.5, 1.6, 1.5, 1.3, 1.0),
    (0.75, 1.05, 300.0, 200.0, 0.5, 1.6, 1.5, 1.3, 1.8),
    (0.6, 1.2, 150.0, 200.0, 0.3, 2.0, 4.0, 0.5, 1.4),
]
LENGTHRANGE = np.array([0.31, 0.52])  # the MTU lengths, m, at which L = range0 and range1
ACC0 = 2.5
RTOL = 1e-12  # relative; absolute floor RTOL * F0 where a curve is (nearly) zero


def _normalised(prm, length, velocity):
    """MuJoCo's normalised fibre length and lengthening velocity (its documentation, "Muscles")."""
    L0 = (LENGTHRANGE[1] - LENGTHRANGE[0]) / (prm[1] - prm[0])
    return prm[0] + (length - LENGTHRANGE[0]) / L0, velocity / (L0 * prm[6]), L0


@pytest.mark.parametrize("prm", PRM_SETS, ids=["defaults", "fvmax1.0", "fvmax1.8", "wide"])
def test_the_curves_are_mujocos_own(prm):
    prm_a = np.array(prm, dtype=float)
    force = prm[2] if prm[2] > 0 else prm[3] / ACC0
    lmin, lmax, fpmax, fvmax = prm[4], prm[5], prm[7], prm[8]
    L0 = (LENGTHRANGE[1] - LENGTHRANGE[0]) / (prm[1] - prm[0])
    # lengths from below lmin to beyond lmax, velocities from below -1 to beyond fvmax - 1 (normalised)
    x_grid = np.linspace(lmin - 0.2, lmax + 0.3, 157)
    V_grid = np.linspace(-1.4, fvmax - 1.0 + 0.4, 61)
    lengths = LENGTHRANGE[0] + (x_grid - prm[0]) * L0
    velocities = V_grid * L0 * prm[6]
    checked = 0
    for length in lengths:
        x, _, _ = _normalised(prm, length, 0.0)
        bias = mujoco.mju_muscleBias(length, LENGTHRANGE, ACC0, prm_a)
        ours = -force * fpmax * float(mujoco_passive(x, lmax))
        assert ours == pytest.approx(bias, rel=RTOL, abs=RTOL * force)
        for velocity in velocities:
            _, V, _ = _normalised(prm, length, velocity)
            gain = mujoco.mju_muscleGain(length, velocity, LENGTHRANGE, ACC0, prm_a)
            ours = -force * float(mujoco_force_length(x, lmin, lmax)) * float(mujoco_force_velocity(V, fvmax))
            assert ours == pytest.approx(gain, rel=RTOL, abs=RTOL * force), (x, V)
            checked += gain != 0.0
    assert checked > 0.5 * len(lengths) * len(velocities)  # the grid is mostly where the curves are not zero


def test_the_curves_vectorise_like_their_scalars():
    x = np.linspace(0.2, 2.2, 41)
    V = np.linspace(-1.5, 1.0, 41)
    np.testing.assert_array_equal(mujoco_force_length(x, 0.5, 1.6), [float(mujoco_force_length(t, 0.5, 1.6)) for t in x])
    np.testing.assert_array_equal(mujoco_force_velocity(V, 1.4), [float(mujoco_force_velocity(t, 1.4)) for t in V])
    np.testing.assert_array_equal(mujoco_passive(x, 1.6), [float(mujoco_passive(t, 1.6)) for t in x])


@pytest.mark.parametrize("fvmax", [1.0, 1.2, 1.8])
@pytest.mark.parametrize("beta", [1e-4, 0.01, 3.0])
@pytest.mark.parametrize("q", [0.0, 1e-4, 0.3, 1.0])
def test_mujoco_velocity_inverts_the_force_balance(q, beta, fvmax):
    # q FV(V) + beta V = f, to 1e-12 relative to max(1, |f|), over f from -2 to q fvmax + 1
    fs = np.linspace(-2.0, q * fvmax + 1.0, 801)
    fs = np.concatenate([fs, [-beta, 0.0, q, q * fvmax + beta * (fvmax - 1.0)]])  # the pieces' joints
    fs.sort()
    Vs = np.array([mujoco_velocity(f, q, fvmax, beta) for f in fs])
    balance = q * mujoco_force_velocity(Vs, fvmax) + beta * Vs
    np.testing.assert_allclose(balance, fs, rtol=0, atol=1e-12 * np.maximum(1.0, np.abs(fs)).max())
    assert np.all(np.diff(Vs)[np.diff(fs) > 0] > 0)  # V increases with f


def test_mujoco_velocity_defaults_to_the_fibre_damping():
    assert mujoco_velocity(0.7, 0.5, 1.4) == mujoco_velocity(0.7, 0.5, 1.4, MUJOCO_FIBER_DAMPING)
    # beyond the lengthening plateau the fibre yields on its damping alone: a closed form
    assert mujoco_velocity(0.9, 0.5, 1.4) == pytest.approx((0.9 - 0.5 * 1.4) / MUJOCO_FIBER_DAMPING, rel=1e-12)


CURVE_PARAMS = [(0.5, 1.6), (0.3, 2.0), (0.0, 1.05), (0.9, 3.0)]


@pytest.mark.parametrize("lmin, lmax", CURVE_PARAMS)
def test_the_actuators_scalar_curves_are_the_numpy_curves(lmin, lmax):
    _, _, _, fa, fc, i1, i3, _, _ = actuator.curve_constants(250.0, 60.0, 2.0, 0.8, lmin, lmax, 1.4)
    xs = np.linspace(lmin - 0.3, lmax + 0.5, 2001)
    fl = np.array([actuator._mujoco_force_length(x, lmin, lmax, fa, fc, i1, i3) for x in xs])
    fp = np.array([actuator._mujoco_passive(x, fc, i3) for x in xs])
    np.testing.assert_allclose(fl, mujoco_force_length(xs, lmin, lmax), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fp, mujoco_passive(xs, lmax), rtol=1e-12, atol=1e-12)
    # the passive slope is FP's derivative: central differences, exact on each quadratic piece up to
    # rounding (eps / h ~ 1e-10), so 1e-8 relative to the largest slope i3, away from the joints 1 and fc
    h = 1e-5
    away = (np.abs(xs - 1.0) > 2 * h) & (np.abs(xs - fc) > 2 * h)
    slope = np.array([actuator._mujoco_passive_slope(x, fc, i3) for x in xs[away]])
    numeric = (mujoco_passive(xs[away] + h, lmax) - mujoco_passive(xs[away] - h, lmax)) / (2 * h)
    np.testing.assert_allclose(slope, numeric, rtol=0, atol=1e-8 * i3)
    assert np.any(slope > 0) and np.any(slope == i3)  # both of FP's pieces were checked


@pytest.mark.parametrize("fvmax", [1.0, 1.4])
@pytest.mark.parametrize("beta", [MUJOCO_FIBER_DAMPING, 0.05, 2.0])
def test_the_actuators_scalar_velocity_is_mujoco_velocity(fvmax, beta):
    y = fvmax - 1.0
    inv_y = 1.0 / y if y > 0 else 0.0
    for q in (0.0, 1e-4, 0.4, 1.0):
        for f in np.linspace(-1.5, q * fvmax + 0.5, 301):
            ours = actuator._mujoco_velocity(f, q, fvmax, beta, y, inv_y)
            assert ours == pytest.approx(mujoco_velocity(f, q, fvmax, beta), rel=1e-12, abs=1e-12)


# --- MuJoCoCurves and add_muscle's checks ------------------------------------------------------------

@pytest.mark.parametrize("field, value, message", [
    ("lmin", 1.0, "MuJoCoCurves.lmin = 1.0 is not allowed: it must be in [0, 1)"),
    ("lmin", 1.2, "MuJoCoCurves.lmin = 1.2 is not allowed"),
    ("lmin", -0.1, "MuJoCoCurves.lmin = -0.1 is not allowed"),
    ("lmax", 1.0, "MuJoCoCurves.lmax = 1.0 is not allowed: it must be above 1"),
    ("lmax", 0.8, "MuJoCoCurves.lmax = 0.8 is not allowed"),
    ("vmax_Lopt_s", 0.0, "MuJoCoCurves.vmax_Lopt_s = 0.0 is not allowed: it must be positive"),
    ("vmax_Lopt_s", -1.5, "MuJoCoCurves.vmax_Lopt_s = -1.5 is not allowed"),
    ("fpmax", -0.1, "MuJoCoCurves.fpmax = -0.1 is not allowed: it must be zero or positive"),
    ("fvmax", 0.99, "MuJoCoCurves.fvmax = 0.99 is not allowed: it must be at least 1"),
    ("range1", 0.75, "MuJoCoCurves.range1 = 0.75 is not allowed: it must be above range0 = 0.75"),
    ("range1", 0.5, "MuJoCoCurves.range1 = 0.5 is not allowed"),
    ("fvmax", math.nan, "MuJoCoCurves.fvmax = nan is not a finite number"),
    ("lmax", math.inf, "MuJoCoCurves.lmax = inf is not a finite number"),
    ("fpmax", True, "MuJoCoCurves.fpmax = True is not a finite number"),
    ("length_offset", "0.1", "MuJoCoCurves.length_offset = '0.1' is not a finite number"),
])
def test_mujoco_curves_refuse_bad_values(field, value, message):
    with pytest.raises(ParameterError, match=re.escape(message)):
        MuJoCoCurves(**{field: value})


def test_mujoco_curves_accept_the_edges_and_store_floats():
    c = MuJoCoCurves(lmin=0, lmax=2, fpmax=0, fvmax=1)
    assert (c.lmin, c.lmax, c.fpmax, c.fvmax) == (0.0, 2.0, 0.0, 1.0)
    assert all(type(getattr(c, f)) is float for f in ("lmin", "lmax", "fpmax", "fvmax"))


def test_mujoco_curves_from_gainprm_round_trip_through_a_compiled_muscle():
    # a MuJoCo muscle written in MJCF, compiled by MuJoCo: its gainprm is MuJoCo's, not ours
    xml = """
    <mujoco>
      <worldbody><body><joint name="j" type="slide"/><geom size="0.1" mass="1"/></body></worldbody>
      <tendon><fixed name="t"><joint joint="j" coef="1"/></fixed></tendon>
      <actuator>
        <muscle name="default" tendon="t" lengthrange="0.2 0.4"/>
        <muscle name="custom" tendon="t" lengthrange="0.2 0.4" range="0.6 1.2" lmin="0.3" lmax="2.0"
                vmax="4" fpmax="0.5" fvmax="1.8" force="150"/>
      </actuator>
    </mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    assert MuJoCoCurves.from_gainprm(m.actuator_gainprm[0]) == MuJoCoCurves()  # MuJoCo's defaults are ours
    custom = MuJoCoCurves.from_gainprm(m.actuator_gainprm[1])
    assert custom == MuJoCoCurves(range0=0.6, range1=1.2, lmin=0.3, lmax=2.0, vmax_Lopt_s=4.0, fpmax=0.5, fvmax=1.8)
    gainprm = [custom.range0, custom.range1, 150.0, 200.0, custom.lmin, custom.lmax, custom.vmax_Lopt_s,
               custom.fpmax, custom.fvmax, 0.0]
    assert MuJoCoCurves.from_gainprm(gainprm) == custom
    np.testing.assert_array_equal(gainprm[:9], m.actuator_gainprm[1, :9])


@pytest.mark.parametrize("options, message", [
    ({"curves": "mujoco", "implicit": False}, "curves = 'mujoco' needs implicit=True"),
    ({"curves": "mujoco"}, "curves = 'mujoco' needs implicit=True"),  # explicit is add_muscle's default
    ({"curves": "thelen", "implicit": True}, "curves = 'thelen': choose one of hill, mujoco"),
    ({"curves": "Hill"}, "curves = 'Hill': choose one of hill, mujoco"),
    ({"activation_update": "exact"}, "activation_update = 'exact' needs implicit=True"),
    ({"activation_update": "exact", "curves": "mujoco", "implicit": False}, "activation_update = 'exact' needs implicit=True"),
    ({"activation_update": "rk4", "implicit": True}, "activation_update = 'rk4': choose one of euler, exact"),
    ({"mujoco_curves": MuJoCoCurves(length_offset=0.1)}, "mujoco_curves.length_offset belongs to the 'mujoco' curves"),
    ({"mujoco_curves": MuJoCoCurves(length_offset=-0.2), "implicit": True},
     "mujoco_curves.length_offset belongs to the 'mujoco' curves"),
    ({"curves": "mujoco", "implicit": True, "eccentric_force_ratio": 1.8},
     "force_length_shape and eccentric_force_ratio belong to the 'hill' family"),
])
def test_add_muscle_refuses_inconsistent_curve_options(options, message):
    spec = slider_spec(1)
    with pytest.raises(ParameterError, match=re.escape(f"add_muscle('m'): {message}")):
        hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0",
                           activation=hill_mj.ACTIVATION_PRESETS["edl"], **options)
    assert len(spec.actuators) == 0  # nothing half-added


# --- the backward-Euler root -------------------------------------------------------------------------

def _laws(family: str, dt: float) -> list[tuple]:
    """The velocity-law tuples of two real muscles on the slider rig: the default 4 % tendon, and a
    stiff short one (1 %) with a strong passive element."""
    spec = slider_spec(2, "Euler")
    spec.option.timestep = dt
    common = dict(fiber="edl", max_force_N=100.0, optimal_length_m=0.4, curves=family)
    hill_mj.attach_muscle(spec, name="a", tendon="mtu0", tendon_slack_length_m=0.6,
                          mujoco_curves=MuJoCoCurves(fvmax=1.4), **common)
    hill_mj.attach_muscle(spec, name="b", tendon="mtu1", tendon_slack_length_m=0.3, tendon_strain=0.01,
                          mujoco_curves=MuJoCoCurves(fpmax=0.8, lmax=1.4), **common)
    m = spec.compile()
    rows = actuator._build(m, mujoco.MjData(m))
    laws = [rows[i][1][-1] for i in range(m.nu)]
    assert all(law[0] == hill_mj.physics.curves.FAMILY_CODES[family] for law in laws)
    return laws


def _bisect(law, e, lengthening, s, A, dt):
    """The root of r(x) = x - s - dt v(x) by bisection on [s - dt vcap, s + dt vcap] (v is capped at
    +/- vcap there, so r changes sign), to the last bits."""
    def r(x):
        return x - s - dt * actuator.ce_velocity(law, e, lengthening, x, A)

    lo, hi = s - dt * law[9], s + dt * law[9]
    assert r(lo) <= 0.0 <= r(hi)
    while True:
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            return mid
        if r(mid) > 0.0:
            hi = mid
        else:
            lo = mid


def _states(seed: int, law: tuple, n: int = 150):
    """Random states: activation in [0, 1], shortening s, SE stress from slack (-0.5 P0) to 1.5 P0,
    MTU lengthening rate of either sign."""
    rng = np.random.default_rng(seed)
    alpha, P0 = law[4], law[1]
    for _ in range(n):
        A, s = rng.uniform(0.0, 1.0), rng.uniform(-0.05, 0.05)
        e = rng.uniform(-0.5, 1.5) * P0 / alpha - s
        yield e, rng.uniform(-2.0, 2.0), s, A


TOL_L0 = 1e-9


def _check_roots(family, dt):
    worst = 0.0
    for k, law in enumerate(_laws(family, dt)):
        for e, lengthening, s, A in _states(k, law):
            x = actuator.solve_backward_euler(law, e, lengthening, s, A, dt)

            def r(y):
                return y - s - dt * actuator.ce_velocity(law, e, lengthening, y, A)

            # x is a root: r changes sign within TOL_L0 of it. (|r(x)| itself is no measure: where the
            # lengthening branch is steep, r' reaches 1e8 and even the exact root leaves |r| ~ 1e-3.)
            assert r(x - TOL_L0) <= 0.0 <= r(x + TOL_L0), (family, dt, k, e, lengthening, s, A)
            worst = max(worst, abs(x - _bisect(law, e, lengthening, s, A, dt)))
    assert worst <= TOL_L0, f"{family}, dt = {dt * 1e3:g} ms: |x - bisection| up to {worst:.3g} L0"


@pytest.mark.parametrize("dt", [0.5e-3, 2e-3, 5e-3])
def test_the_backward_euler_step_of_hills_curves_is_the_exact_root(dt):
    _check_roots("hill", dt)


@pytest.mark.parametrize("dt", [0.5e-3, 2e-3, 5e-3])
def test_the_backward_euler_step_of_mujocos_curves_is_the_root_within_its_force_tolerance(dt):
    # For MuJoCo's curves the solver stops where the SE stress it gives is within FROZEN_FORCE_TOL P0 of
    # the exact backward-Euler root's (bisection): the force tolerance is the guarantee, not 1e-9 L0.
    worst, exact = 0.0, 0
    for k, law in enumerate(_laws("mujoco", dt)):
        alpha, P0 = law[4], law[1]
        for e, lengthening, s, A in _states(k, law):
            x = actuator.solve_backward_euler(law, e, lengthening, s, A, dt)
            root = _bisect(law, e, lengthening, s, A, dt)
            error = abs(max(alpha * (e + x), 0.0) - max(alpha * (e + root), 0.0)) / P0  # the SE stress, tension only
            worst = max(worst, error)
            exact += abs(x - root) <= 1e-9
    assert worst <= 1.02 * actuator.FROZEN_FORCE_TOL, f"SE stress off the exact root by up to {worst:.3g} P0"
    assert exact > 0  # and where the tolerance does not allow a shortcut, the root itself


@pytest.mark.parametrize("dt", [0.5e-3, 2e-3, 5e-3])
def test_the_exact_root_is_a_fixed_point_of_the_frozen_root(dt):
    # G(x) holds FL at x and FP on its tangent at x: at the exact root x* they are exact, so G(x*) = x*
    # (to rounding: 1e-14 L0, the root's own precision being the last bits of the bisection)
    worst = 0.0
    for k, law in enumerate(_laws("mujoco", dt)):
        alpha, vmax, inv_P0 = law[4], law[14], law[16]
        for e, lengthening, s, A in _states(10 + k, law):
            root = _bisect(law, e, lengthening, s, A, dt)
            frozen = (alpha * (e + s) * inv_P0, alpha * dt * vmax * inv_P0)
            worst = max(worst, abs(actuator._mujoco_frozen_root(law, frozen, s, root, A, dt) - root))
    assert worst <= 1e-14



@pytest.mark.parametrize("fibre", [0.8, 0.9, 1.0, 1.2, 1.5, 2.0])
def test_passive_rest_stress_balances_the_passive_element_and_the_tendon(fibre):
    # P = P0 fpmax FP((Lce - P/alpha)/Lopt + offset): the SE and the passive element in series at rest.
    from hill_mj.physics.curves import passive_rest_stress

    c = MuJoCoCurves(fpmax=1.3, lmax=1.6, length_offset=0.05)
    P0, alpha, lopt = 200.0, 5e3, 0.9
    P = passive_rest_stress(fibre, lopt, P0, alpha, c)
    x_slack = fibre / lopt + c.length_offset
    if x_slack <= 1.0:
        assert P == 0.0  # not stretched beyond its optimum: nothing to pull
    else:
        x = (fibre - P / alpha) / lopt + c.length_offset
        assert P > 0.0 and P == pytest.approx(P0 * c.fpmax * float(mujoco_passive(x, c.lmax)), rel=1e-12)
        assert P < P0 * c.fpmax * float(mujoco_passive(x_slack, c.lmax))  # the SE's stretch relieves the fibre
