"""Equilibrium start (hill_mj.equilibrate): the fibre and tendon forces balance at any activation and pose."""

import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj import ModelError
from hill_mj.physics.curves import MuJoCoCurves, mujoco_force_length, mujoco_passive
from hill_mj.engine.equilibrium import balance_shortening, equilibrium_shortening
from hill_mj.engine.model import FORCE_LENGTH_SHAPE, rest_shortening
from hill_mj.physics.params import ACTIVATION_PRESETS

from conftest import slider_spec

EDL = ACTIVATION_PRESETS["edl"]
#: The slider rig (qpos = MTU length, L0) with a passive element and a force-length relation, so that
#: the balance depends on the fibre length; the optimal length 0.65 L0 puts the fibre at rest (s = 0,
#: Lce = 1 - Lse0 = 0.83 L0 for the EDL) beyond it, the passive element stretched at the longer poses.
FAMILIES = {
    "hill": dict(mujoco_curves=MuJoCoCurves(fpmax=1.3, lmax=1.4), force_length_shape=FORCE_LENGTH_SHAPE,
                 optimal_length_L0=0.75, eccentric_force_ratio=1.8),
    "mujoco": dict(curves="mujoco", implicit=True, optimal_length_L0=0.75),
}
POSES_L0 = (0.85, 0.95, 1.0, 1.05)
ACTIVATIONS = (0.0, 0.3, 1.0)
#: |v_ce| after equilibrate, L0/s: the root's tolerance (EQUILIBRIUM_XTOL_L0) times the slope of the
#: velocity law (up to about 1e4 /s for these tendons), with a margin; the backward-Euler update's
#: own tolerance (X_TOL_L0 / dt = 1e-8 L0/s) for the implicit muscles.
VELOCITY_TOL_L0_S = 2e-8
#: The SE stress against the closed-form balance, in P0.
FORCE_TOL_P0 = 1e-9


def _model(family, integrator="Euler", activation=EDL):
    spec = slider_spec(1, integrator)
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", activation=activation,
                       **FAMILIES[family])
    m = spec.compile()
    return m, hill_mj.muscle(m, "m")


def _closed_form_stress(mu, lce, A, v=0.0):
    """The SE stress that balances the CE at length lce (L0), activation A and shortening velocity v:
    hill: q b P0 - a v over b + v (Hill's hyperbola solved for P) plus the passive pull, q = A f_L;
    mujoco at v = 0: P0 (A FL(x) + fpmax FP(x)) (FV(0) = 1, no damping force)."""
    p, c = mu.params, mu.mujoco_curves
    if mu.curves == "mujoco":
        assert v == 0.0
        x = lce / mu.optimal_length_L0 + c.length_offset
        return p.P0_mN_mm2 * (A * float(mujoco_force_length(x, c.lmin, c.lmax)) + c.fpmax * float(mujoco_passive(x, c.lmax)))
    q = A * math.exp(-((lce / mu.optimal_length_L0 - 1.0) ** 2) / mu.force_length_shape)
    active = (p.b_L0_s * q * p.P0_mN_mm2 - p.a_mN_mm2 * v) / (p.b_L0_s + v)
    return active + p.P0_mN_mm2 * c.fpmax * float(mujoco_passive(lce / mu.optimal_length_L0, c.lmax))


@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("family", list(FAMILIES))
def test_after_equilibrate_the_ce_is_still_and_the_force_is_the_closed_form_balance(family, engine):
    m, mu = _model(family)
    d = mujoco.MjData(m)
    slack = taut = 0
    for L in POSES_L0:
        for A in ACTIVATIONS:
            d.qpos[0] = L
            hill_mj.equilibrate(m, d, activation=A)
            assert d.act[mu.activation_adr] == A
            with hill_mj.installed(engine):
                mujoco.mj_forward(m, d)
            assert abs(mu.ce_velocity(d)) < VELOCITY_TOL_L0_S, (L, A)
            P = mu.force(d)
            expected = _closed_form_stress(mu, mu.ce_length(d), A)
            if expected == 0.0:  # a relaxed fibre, not stretched beyond its optimum: the tendon is (just) slack
                assert P == pytest.approx(0.0, abs=FORCE_TOL_P0 * mu.params.P0_mN_mm2)  # rounding of L - L_ref + s
                assert d.act[mu.ce_adr] == pytest.approx(mu.length_ref_L0 - L, abs=1e-15)
                slack += 1
            else:
                assert P == pytest.approx(expected, rel=0, abs=FORCE_TOL_P0 * mu.params.P0_mN_mm2), (L, A)
                taut += 1
    assert slack >= 2 and taut >= 8  # both cases were met


@pytest.mark.parametrize("family", list(FAMILIES))
def test_at_zero_activation_the_equilibrium_is_the_passive_rest(family):
    # Two solvers: the generic root on the velocity law, and rest_shortening's closed passive balance.
    m, mu = _model(family)
    for L in np.linspace(0.8, 1.1, 13):
        assert equilibrium_shortening(m, mu, float(L), 0.0) == pytest.approx(rest_shortening(mu, float(L)),
                                                                               rel=1e-10, abs=1e-13)


@pytest.mark.parametrize("v_L0_s", [-0.8, -0.2, 0.3, 1.2])
def test_the_ce_moves_with_the_mtu_at_the_hyperbolas_force(v_L0_s):
    # The explicit update writes act_dot = v_ce at the state itself: after equilibrate(moving=True)
    # it equals the MTU's shortening velocity, and shortening the force is Hill's hyperbola at that speed.
    spec = slider_spec(1, "Euler")
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", activation=EDL,
                       **{k: v for k, v in FAMILIES["hill"].items()})
    m = spec.compile()
    mu = hill_mj.muscle(m, "m")
    d = mujoco.MjData(m)
    for L in POSES_L0:
        d.qpos[0], d.qvel[0] = L, -v_L0_s  # qvel: lengthening
        hill_mj.equilibrate(m, d, activation=0.6, moving=True)
        with hill_mj.installed():
            mujoco.mj_forward(m, d)
        assert mu.ce_velocity(d) == pytest.approx(v_L0_s, abs=VELOCITY_TOL_L0_S)
        if v_L0_s > 0:
            expected = _closed_form_stress(mu, mu.ce_length(d), 0.6, v_L0_s)
            assert mu.force(d) == pytest.approx(expected, abs=FORCE_TOL_P0 * mu.params.P0_mN_mm2)
        else:  # lengthening: beyond the isometric balance, below the eccentric plateau
            assert _closed_form_stress(mu, mu.ce_length(d), 0.6) < mu.force(d)


def test_no_equilibrium_is_an_error_that_says_why():
    spec = slider_spec(1, "Euler")
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0")  # Hill's hyperbola only
    m = spec.compile()
    mu = hill_mj.muscle(m, "m")
    b = mu.params.b_L0_s
    # Hill's hyperbola never lengthens faster than b: a faster stretch has no equilibrium.
    with pytest.raises(ModelError, match=r"Hill muscle 'm'.*lengthening at .* no equilibrium exists"):
        equilibrium_shortening(m, mu, 1.0, 1.0, 1.5 * b)
    assert equilibrium_shortening(m, mu, 1.0, 1.0, 0.5 * b) > 0  # slower: one exists
    # An MTU shorter than the tendon slack length: the slack state, the fibre at its shortest (no
    # pennation: no length), whatever the activation (tests/test_slack.py checks it against OpenSim).
    for a in (0.0, 0.5, 1.0):
        assert equilibrium_shortening(m, mu, 0.9 * mu.params.Lse0_L0, a) == mu.ce_length_ref_L0
    for bad in (-0.1, 1.5, math.nan, True):
        with pytest.raises(ModelError, match=r"activation = .* must be in \[0, 1\]"):
            equilibrium_shortening(m, mu, 1.0, bad)
    with pytest.raises(ModelError, match=r"length_L0 = inf is not allowed"):
        equilibrium_shortening(m, mu, math.inf, 0.5)


def test_equilibrate_checks_names_and_activations_and_writes_nothing_on_error():
    spec = slider_spec(3, "Euler")
    p = hill_mj.HillParams.edl()
    hill_mj.add_muscle(spec, p, name="dyn", tendon="mtu0", activation=EDL)
    hill_mj.add_muscle(spec, p, name="on", tendon="mtu1")  # no activation dynamics: A = 1
    hill_mj.add_muscle(spec, p, name="exc", tendon="mtu2", activation=hill_mj.EXCITATION)
    m = spec.compile()
    d = mujoco.MjData(m)
    before = d.act.copy()
    with pytest.raises(ModelError, match=r"no Hill muscle 'biceps' in the model; its Hill muscles are: 'dyn', 'exc', 'on'"):
        hill_mj.equilibrate(m, d, ["biceps"])
    with pytest.raises(ModelError, match=r"'on' cannot be given activation 0.3: it has no activation dynamics"):
        hill_mj.equilibrate(m, d, activation=0.3)
    with pytest.raises(ModelError, match=r"'exc' cannot be given activation 0.3: its activation is its ctrl, now 0"):
        hill_mj.equilibrate(m, d, activation={"dyn": 0.3, "exc": 0.3})
    with pytest.raises(ModelError, match=r"activation = 2 for Hill muscle 'dyn' is not allowed"):
        hill_mj.equilibrate(m, d, "dyn", activation=2)
    with pytest.raises(ModelError, match=r"activation names 'nope', not among"):
        hill_mj.equilibrate(m, d, activation={"nope": 0.3})
    np.testing.assert_array_equal(d.act, before)  # all or nothing
    d.ctrl[2] = 0.3
    hill_mj.equilibrate(m, d, activation={"dyn": 0.3})  # the others at their own: 1 and their ctrl
    mus = {mu.name: mu for mu in hill_mj.muscles(m)}
    with hill_mj.installed():
        mujoco.mj_forward(m, d)
    for name, A in (("dyn", 0.3), ("on", 1.0), ("exc", 0.3)):
        mu = mus[name]
        assert mu.activation_level(d) == A
        assert abs(mu.ce_velocity(d)) < VELOCITY_TOL_L0_S
        assert mu.force(d) == pytest.approx(A * p.P0_mN_mm2, rel=1e-9)  # Hill's hyperbola at v = 0: q P0


# --- the reset state: attach_muscle and convert_muscles with initial_activation --------------------

ARM = """
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <body name="upper">
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03"/>
      <site name="sh_front" pos="0.03 0 0"/>
      <site name="sh_back" pos="-0.03 0 0"/>
      <body name="fore" pos="0 0 -0.3">
        <joint name="elbow" type="hinge" axis="0 -1 0" range="0 140"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.025" mass="1"/>
        <site name="ins_front" pos="0.05 0 0.02"/>
        <site name="ins_back" pos="-0.03 0 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="flexor"><site site="sh_front"/><site site="ins_front"/></spatial>
    <spatial name="extensor"><site site="sh_back"/><site site="ins_back"/></spatial>
  </tendon>
  <actuator>
    <muscle name="biceps" tendon="flexor" force="300" lengthrange="0.24 0.31"/>
    <muscle name="triceps" tendon="extensor" force="400" lengthrange="0.25 0.33" timeconst="0.02 0.06"/>
  </actuator>
</mujoco>
"""


@pytest.mark.parametrize("curves", ["mujoco", "hill"])
def test_attach_initial_activation_zero_is_todays_rest_and_none_changes_nothing(curves):
    def numeric(**extra):
        spec = mujoco.MjSpec.from_string(ARM)
        for key in ("biceps", "triceps"):
            spec.delete(spec.actuator(key))
        hill_mj.attach_muscle(spec, name="m", tendon="extensor", max_force_N=400.0, optimal_length_m=0.1,
                              tendon_slack_length_m=0.15, curves=curves, mujoco_curves=MuJoCoCurves(), **extra)
        m = spec.compile()
        return m.numeric_data.copy(), hill_mj.muscle(m, "m")

    today, mu = numeric()
    assert mu.mujoco_curves.fpmax > 0
    np.testing.assert_array_equal(numeric(initial_activation=None)[0], today)
    at_zero, mu0 = numeric(initial_activation=0.0)
    assert mu0.length_ref_L0 == pytest.approx(mu.length_ref_L0, rel=1e-12)


@pytest.mark.parametrize("curves", ["mujoco", "hill"])
def test_an_always_on_attached_muscle_started_at_full_activation_holds_its_force_from_reset(curves):
    # activation=None: A = 1 from reset on, so initial_activation=1 makes mj_resetData's state itself the
    # equilibrium; the default (at rest) starts the isometric rise instead.
    def run(**extra):
        spec = mujoco.MjSpec.from_string(ARM)
        for key in ("biceps", "triceps"):
            spec.delete(spec.actuator(key))
        hill_mj.attach_muscle(spec, name="m", tendon="flexor", max_force_N=300.0, optimal_length_m=0.08,
                              tendon_slack_length_m=0.2, curves=curves, mujoco_curves=MuJoCoCurves(),
                              activation=None, force_length=curves == "hill", **extra)
        m = spec.compile()
        forces, F0 = _locked_forces(m, None, 10)
        return forces[:, 0], F0[0], hill_mj.muscle(m, "m"), m

    rest, F0, _, _ = run()
    held, _, mu, m = run(initial_activation=1.0)
    assert np.max(np.abs(np.diff(held))) / F0 < TRANSIENT_TOL_F0
    assert np.max(np.abs(np.diff(rest))) / F0 > 1e-2
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    lce = mu.ce_length(d)
    assert d.act[mu.ce_adr] == 0.0 and held[0] == pytest.approx(
        _closed_form_stress(mu, lce, 1.0) * mu.force_scale_N, abs=FORCE_TOL_P0 * F0)


def _converted(initial_activation):
    spec = mujoco.MjSpec.from_string(ARM)
    hill_mj.convert_muscles(spec, initial_activation=initial_activation)
    return spec.compile()


def _locked_forces(m, A, steps):
    """Muscle forces, N, over ``steps`` steps from the reset state with act A and ctrl set to A (None:
    as reset) and the elbow held at its initial pose (so any change of force is the muscles' own transient)."""
    d = mujoco.MjData(m)
    table = hill_mj.muscles(m)
    for mu in table:
        if A is not None:
            d.act[mu.activation_adr] = A
            d.ctrl[mu.actuator] = A
    out = []
    with hill_mj.installed(on_fault="ignore"):
        for _ in range(steps):
            d.qpos[:] = m.qpos0
            d.qvel[:] = 0.0
            mujoco.mj_step(m, d)
            out.append([mu.force_N(d) for mu in table])
    return np.array(out), np.array([mu.max_force_N for mu in table])


#: The step-to-step force change allowed over the first steps of an equilibrium start, in F0.
TRANSIENT_TOL_F0 = 1e-9


def test_a_converted_model_started_at_equilibrium_has_no_force_transient():
    A, steps = 0.5, 20
    today, F0 = _locked_forces(_converted(None), A, steps)
    started, F0_eq = _locked_forces(_converted(A), A, steps)
    np.testing.assert_array_equal(F0, F0_eq)
    change_today = np.max(np.abs(np.diff(today, axis=0)), axis=0) / F0
    change_eq = np.max(np.abs(np.diff(started, axis=0)), axis=0) / F0
    assert np.all(change_eq < TRANSIENT_TOL_F0), change_eq
    assert np.all(change_today > 1e-3), change_today  # today's rest start: the fibre shortens, the force climbs
    # ... and the equilibrium start is at the force today's start climbs towards (its plateau).
    plateau, _ = _locked_forces(_converted(None), A, 1000)
    np.testing.assert_allclose(started[0], plateau[-1], rtol=1e-8)


def test_keyframes_start_in_equilibrium_at_their_pose_and_native_activation():
    spec = mujoco.MjSpec.from_string(ARM)
    m = spec.compile()
    spec.add_key(name="half", qpos=[0.8], ctrl=[0.5, 0.5], act=[0.5, 0.2])
    spec.add_key(name="flexed", qpos=[2.0], ctrl=[0.0, 1.0], act=[0.0, 1.0])
    hill_mj.convert_muscles(spec)
    m = spec.compile()
    for key, acts in (("half", (0.5, 0.2)), ("flexed", (0.0, 1.0))):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key(key).id)
        with hill_mj.installed():
            mujoco.mj_forward(m, d)
        for mu, A in zip(hill_mj.muscles(m), acts):
            assert mu.activation_level(d) == A
            assert abs(mu.ce_velocity(d)) < VELOCITY_TOL_L0_S, (key, mu.name)
            expected = _closed_form_stress(mu, mu.ce_length(d), A)
            assert mu.force(d) == pytest.approx(expected, abs=FORCE_TOL_P0 * mu.params.P0_mN_mm2), (key, mu.name)


# --- activation = excitation ---------------------------------------------------------------------

@pytest.mark.parametrize("family", list(FAMILIES))
def test_activation_follows_excitation_at_once_and_differs_from_always_on(family):
    m, mu = _model(family, activation=hill_mj.EXCITATION)
    assert mu.activation is None and mu.follows_excitation and mu.activation_adr < 0
    assert m.actuator_actnum[mu.actuator] == 2 and tuple(m.actuator_ctrlrange[mu.actuator]) == (0.0, 1.0)
    d = mujoco.MjData(m)
    d.qpos[0] = 1.0
    hill_mj.equilibrate(m, d)  # at its ctrl: 0
    runs = {}
    for engine in ("python", "compiled"):
        e = mujoco.MjData(m)
        e.qpos[:], e.act[:] = d.qpos, d.act
        rows = []
        with hill_mj.installed(engine):
            for k in range(60):
                e.ctrl[0] = [0.0, 1.0, 0.3, 2.0, -1.0][k // 12]  # clipped to [0, 1]
                mujoco.mj_step(m, e)
                e.qpos[0] = 1.0
                rows.append(np.concatenate([e.act, e.act_dot, e.actuator_force, [mu.activation_level(e)]]))
        runs[engine] = np.array(rows)
    np.testing.assert_array_equal(runs["python"], runs["compiled"])  # bit for bit
    A = runs["python"][:, -1]
    np.testing.assert_array_equal(A, np.repeat([0.0, 1.0, 0.3, 1.0, 0.0], 12))
    # A = 0: at rest, nothing moves; A = 1 from the first step on: the CE shortens at once at the
    # hyperbola's (or MuJoCo's) speed for the present force (no activation rise).
    v = runs["python"][:, m.na + mu.ce_adr]
    assert np.all(np.abs(v[:12]) < VELOCITY_TOL_L0_S) and v[12] > 0.1 * mu.params.Vmax_L0_s
    # The same muscle always fully on (activation=None) shortens from the first step at ctrl 0.
    m_on, mu_on = _model(family, activation=None)
    d_on = mujoco.MjData(m_on)
    d_on.qpos[0] = 1.0
    hill_mj.relax(m_on, d_on)
    with hill_mj.installed():
        mujoco.mj_step(m_on, d_on)
    assert d_on.act_dot[mu_on.ce_adr] > 0.1 * mu.params.Vmax_L0_s


def test_a_bad_activation_mode_is_refused():
    spec = slider_spec(1, "Euler")
    with pytest.raises(TypeError, match=r"activation must be a hill_mj.Activation, 'excitation' or None, got 'instant'"):
        hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", activation="instant")
    with pytest.raises(hill_mj.ParameterError, match=r"activation_update = 'exact' does not apply to activation = 'excitation'"):
        hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", activation="excitation",
                           implicit=True, activation_update="exact")


def test_balance_shortening_is_the_same_root_as_equilibrium_shortening():
    m, mu = _model("mujoco")
    from hill_mj.engine.actuator import velocity_law

    law = velocity_law(m.actuator_dynprm[mu.actuator], m.actuator_gainprm[mu.actuator])
    assert balance_shortening(law, 1.02 - mu.length_ref_L0, 0.0, 0.4) == equilibrium_shortening(m, mu, 1.02, 0.4)


def test_hill_mj_convert_initial_activation(tmp_path):
    import io

    from hill_mj.cli import main

    source = tmp_path / "arm.xml"
    source.write_text(ARM)
    out, err = io.StringIO(), io.StringIO()
    assert main(["convert", str(source), str(tmp_path / "bad.xml"), "--initial-activation", "1.5"], output=out,
                errors=err) == 2
    assert "initial_activation = 1.5: must be None or in [0, 1]" in err.getvalue()
    assert not (tmp_path / "bad.xml").exists()
    code = main(["convert", str(source), str(tmp_path / "arm_hill.xml"), "--initial-activation", "0.5", "--quiet"],
                output=out, errors=err)
    assert code == 0, err.getvalue()
    m = hill_mj.load(tmp_path / "arm_hill.xml", install=False)
    forces, F0 = _locked_forces(m, 0.5, 5)
    assert np.all(np.max(np.abs(np.diff(forces, axis=0)), axis=0) / F0 < TRANSIENT_TOL_F0)
    np.testing.assert_array_equal(forces[0], _locked_forces(_converted(0.5), 0.5, 1)[0][0])  # the file is the model
