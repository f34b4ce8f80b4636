"""Converting MuJoCo muscles to Hill muscles, saving and loading the result."""

import io
import os

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj import ModelError
from hill_mj.cli import main
from hill_mj.convert import convert_muscles, mujoco_muscles

ARM = """
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" pos="0 0 -0.8"/>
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
    <motor name="torque" joint="elbow"/>
    <muscle name="biceps" tendon="flexor" force="300" lengthrange="0.24 0.31"/>
    <muscle name="triceps" tendon="extensor" force="400" lengthrange="0.25 0.33" timeconst="0.02 0.06"/>
    <muscle name="on_joint" joint="elbow" force="50" lengthrange="-1 1"/>
    <position name="servo" joint="elbow" kp="10"/>
  </actuator>
</mujoco>
"""


def _spec():
    return mujoco.MjSpec.from_string(ARM)


def test_conversion_keeps_names_counts_and_other_actuators():
    spec = _spec()
    before = spec.compile()
    attached = convert_muscles(spec, fiber="edl", only=["biceps", "triceps"])
    assert [a.name for a in attached] == ["biceps", "triceps"]
    m = spec.compile()
    names = [m.actuator(i).name for i in range(m.nu)]
    assert names == [before.actuator(i).name for i in range(before.nu)]  # same actuators, same order
    assert [mu.actuator for mu in hill_mj.muscles(m)] == [before.actuator("biceps").id, before.actuator("triceps").id]
    assert [mu.name for mu in hill_mj.muscles(m)] == ["biceps", "triceps"]
    assert m.actuator("servo").gainprm[0] == 10  # untouched
    (tri,) = [mu for mu in hill_mj.muscles(m) if mu.name == "triceps"]
    assert (tri.activation.tau_act_s, tri.activation.tau_deact_s) == (0.02, 0.06)  # the muscle's own


def test_parameters_are_read_as_mujoco_defines_them():
    table = mujoco_muscles(_spec().compile())
    bi = table["biceps"]
    # range [0.75, 1.05] (MuJoCo's default): L_opt = (0.31 - 0.24) / 0.3; slack = 0.24 - 0.75 L_opt.
    assert bi["optimal_length_m"] == pytest.approx(0.07 / 0.3, rel=1e-12)
    assert bi["tendon_slack_length_m"] == pytest.approx(0.24 - 0.75 * 0.07 / 0.3, rel=1e-12)
    assert bi["max_force_N"] == 300 and bi["tendon"] == "flexor"
    assert table["on_joint"]["tendon"] is None


def test_converted_forces_equal_a_hand_built_hill_muscle():
    converted = _spec()
    convert_muscles(converted, fiber="soleus", only=["biceps"])
    by_hand = _spec()
    by_hand.delete(by_hand.actuator("biceps"))
    bi = mujoco_muscles(_spec().compile())["biceps"]
    hill_mj.attach_muscle(by_hand, name="biceps", tendon="flexor", fiber="soleus", max_force_N=300.0,
                          optimal_length_m=bi["optimal_length_m"], tendon_slack_length_m=bi["tendon_slack_length_m"],
                          activation=hill_mj.Activation(0.01, 0.04))
    forces = []
    for spec in (converted, by_hand):
        m = spec.compile()
        d = mujoco.MjData(m)
        mu = hill_mj.muscle(m, "biceps")
        with hill_mj.installed():
            for k in range(400):
                d.ctrl[m.actuator("biceps").id] = 0.5 + 0.5 * np.sin(0.02 * k)
                mujoco.mj_step(m, d)
                forces.append((mu.force_N(d), d.qpos[0]))
    a, b = np.array(forces[:400]), np.array(forces[400:])
    np.testing.assert_array_equal(a, b)
    assert a[:, 0].max() > 10.0 and np.all(np.isfinite(a))


def test_errors_name_the_muscle():
    with pytest.raises(ModelError, match=r"muscle 'on_joint' acts on a joint or site, not a tendon.*--skip-unconvertible"):
        convert_muscles(_spec())
    with pytest.raises(ModelError, match=r"'deltoid' not a MuJoCo muscle of the model; its muscles are: 'biceps', 'triceps', 'on_joint'"):
        convert_muscles(_spec(), only=["deltoid"])


def test_keyframes_keep_ctrl_and_start_the_muscles_at_rest_in_their_pose():
    spec = _spec()
    m = spec.compile()
    ctrl = [0.25 * (i + 1) for i in range(m.nu)]
    spec.add_key(name="k", qpos=[0.8], ctrl=ctrl, act=[0.0] * m.na)
    convert_muscles(spec, only=["biceps", "triceps"])
    m = spec.compile()
    assert m.nkey == 1 and m.key("k").qpos[0] == 0.8
    np.testing.assert_array_equal(m.key("k").ctrl, ctrl)  # same actuators, same order: ctrl still valid
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    for mu in hill_mj.muscles(m):  # at rest in the keyframe's pose, not stretched from qpos0's
        assert mu.force_N(d) == pytest.approx(0.0, abs=1e-9) and mu.activation_level(d) == 0.0


def test_muscles_that_leave_no_tendon_get_the_tendon_fraction():
    # MuJoCo's default range [0.75, 1.05] with a wide lengthrange puts the optimal fibre length
    # beyond the whole MTU (slack = Lmin - 0.75 L_opt < 0), as in many MuJoCo models.
    spec = mujoco.MjSpec.from_string(ARM.replace('lengthrange="0.24 0.31"', 'lengthrange="0.2 0.33"'))
    assert mujoco_muscles(spec.compile())["biceps"]["tendon_slack_length_m"] < 0
    with pytest.warns(RuntimeWarning, match=r"leave no tendon .* for 'biceps' .* slack length of 0.4 x"):
        (att,) = convert_muscles(spec, only=["biceps"], tendon_fraction=0.4)
    X = att.length_scale_m
    assert att.params.Lse0_L0 == pytest.approx(0.4, rel=1e-12)  # slack 0.4 X, fibres 0.6 X
    m = spec.compile()
    assert hill_mj.muscle(m, "biceps").optimal_length_L0 == pytest.approx(0.6, rel=1e-12) and X > 0


def test_unconvertible_muscles_can_be_skipped():
    spec = _spec()
    with pytest.warns(RuntimeWarning, match=r"left as MuJoCo muscles: muscle 'on_joint' acts on a joint"):
        attached = convert_muscles(spec, skip_unconvertible=True)
    assert [a.name for a in attached] == ["biceps", "triceps"]
    m = spec.compile()
    assert m.actuator_gaintype[m.actuator("on_joint").id] == mujoco.mjtGain.mjGAIN_MUSCLE  # untouched


def test_gear_is_named_in_its_own_error():
    spec = mujoco.MjSpec.from_string(ARM.replace('<muscle name="biceps" tendon="flexor"', '<muscle name="biceps" tendon="flexor" gear="2"'))
    with pytest.raises(ModelError, match=r"muscle 'biceps' has gear 2; hill_mj needs gear 1 on the tendon"):
        convert_muscles(spec, only=["biceps"])


def test_a_stiff_muscle_for_the_time_step_is_warned_about():
    spec = _spec()
    spec.option.timestep = 0.01
    with pytest.warns(RuntimeWarning, match=r"Hill muscle 'biceps': its fibre-tendon loop relaxes in .* less than the "
                                            r"time step of 10 ms, so its force will overshoot and oscillate"):
        convert_muscles(spec, only=["biceps"])


def test_convert_command_and_load(tmp_path):
    source = tmp_path / "arm.xml"
    source.write_text(ARM.replace('<muscle name="on_joint" joint="elbow" force="50" lengthrange="-1 1"/>', ""))
    out = io.StringIO()
    code = main(["convert", str(source), str(tmp_path / "hill_arm.xml"), "--fiber", "edl", "--only", "biceps,triceps"],
                output=out, errors=io.StringIO())
    assert code == 0
    assert "converted 2 muscle(s)" in out.getvalue()
    m = hill_mj.load(tmp_path / "hill_arm.xml")
    try:
        assert hill_mj.is_installed() and [mu.name for mu in hill_mj.muscles(m)] == ["biceps", "triceps"]
        d = mujoco.MjData(m)
        d.ctrl[m.actuator("biceps").id] = 1.0
        for _ in range(1000):
            mujoco.mj_step(m, d)
        assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.act))
        assert d.qpos[0] > 0.1  # the flexor flexed the elbow against gravity
    finally:
        hill_mj.uninstall()


def test_convert_command_refuses_bad_input(tmp_path):
    source = tmp_path / "arm.xml"
    source.write_text(ARM)
    err = io.StringIO()
    assert main(["convert", str(source), str(tmp_path / "x.xml")], output=io.StringIO(), errors=err) == 2
    assert "acts on a joint or site" in err.getvalue()
    err = io.StringIO()
    assert main(["convert", str(tmp_path / "missing.xml"), str(tmp_path / "x.xml")], output=io.StringIO(), errors=err) == 2
    assert "cannot read the model" in err.getvalue()
    assert sorted(os.listdir(tmp_path)) == ["arm.xml"]


def test_convert_command_skips_reports_and_refuses_a_model_without_muscles(tmp_path):
    source = tmp_path / "arm.xml"
    source.write_text(ARM)
    out = io.StringIO()
    assert main(["convert", str(source), str(tmp_path / "hill.xml"), "--skip-unconvertible"], output=out,
                errors=io.StringIO()) == 0
    text = out.getvalue()
    assert "converted 2 muscle(s)" in text and "warning: convert_muscles: left as MuJoCo muscles: muscle 'on_joint'" in text
    assert "note: MuJoCo's passive fibre force (fpmax)" in text
    motors = tmp_path / "motors.xml"
    motors.write_text('<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/></body></worldbody>'
                      '<actuator><motor joint="j"/></actuator></mujoco>')
    err = io.StringIO()
    assert main(["convert", str(motors), str(tmp_path / "x.xml")], output=io.StringIO(), errors=err) == 2
    assert "has no MuJoCo muscle to convert (nothing written)" in err.getvalue()
    assert not (tmp_path / "x.xml").exists()
