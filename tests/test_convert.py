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
    native = mujoco_muscles(spec.compile())["biceps"]
    with pytest.warns(RuntimeWarning, match=r"'biceps' converted with a fallback: MuJoCo's lengthrange and range leave no "
                                            r"tendon .* tendon slack length 0.4 x the tendon length"):
        conversion = convert_muscles(spec, only=["biceps"], tendon_fraction=0.4)
    (att,) = conversion
    assert "tendon_fraction" in conversion.fallbacks["biceps"]
    X = att.length_scale_m
    assert att.params.Lse0_L0 == pytest.approx(0.4, rel=1e-12)  # slack 0.4 X, fibres 0.6 X
    # The fibres start at the native muscle's normalised length, MuJoCo's r0 + (X - Lmin) / L_opt.
    x_native = 0.75 + (X - 0.2) / native["optimal_length_m"]
    m = spec.compile()
    assert 0.5 < x_native < 1.6
    assert 0.6 / hill_mj.muscle(m, "biceps").optimal_length_L0 == pytest.approx(x_native, rel=1e-9)


def test_unconvertible_muscles_can_be_skipped():
    spec = _spec()
    with pytest.warns(RuntimeWarning, match=r"left as a MuJoCo muscle: muscle 'on_joint' acts on a joint"):
        attached = convert_muscles(spec, skip_unconvertible=True)
    assert [a.name for a in attached] == ["biceps", "triceps"]
    assert list(attached.skipped) == ["on_joint"] and "acts on a joint or site" in attached.skipped["on_joint"]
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
    assert "converted 2 muscle(s)" in text and "1 left as MuJoCo muscles" in text
    assert "note: the Hill muscles" in text
    motors = tmp_path / "motors.xml"
    motors.write_text('<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/></body></worldbody>'
                      '<actuator><motor joint="j"/></actuator></mujoco>')
    err = io.StringIO()
    assert main(["convert", str(motors), str(tmp_path / "x.xml")], output=io.StringIO(), errors=err) == 2
    assert "has no MuJoCo muscle to convert (nothing written)" in err.getvalue()
    assert not (tmp_path / "x.xml").exists()


def test_skipped_reasons_go_to_stderr_even_when_quiet(tmp_path):
    source = tmp_path / "arm.xml"
    source.write_text(ARM)
    out, err = io.StringIO(), io.StringIO()
    assert main(["convert", str(source), str(tmp_path / "hill.xml"), "--skip-unconvertible", "--quiet"], output=out,
                errors=err) == 0
    assert out.getvalue() == ""
    lines = [line for line in err.getvalue().splitlines() if "left as a MuJoCo muscle" in line]
    assert len(lines) == 1 and "'on_joint'" in lines[0] and "acts on a joint or site" in lines[0]


def test_mujoco_curve_parameters_are_read():
    spec = mujoco.MjSpec.from_string(ARM.replace('force="300" lengthrange="0.24 0.31"',
                                                 'force="300" lengthrange="0.24 0.31" lmin="0.4" lmax="1.7" vmax="2" '
                                                 'fpmax="0.7" fvmax="1.5" range="0.7 1.1"'))
    bi = mujoco_muscles(spec.compile())["biceps"]
    assert (bi["range0"], bi["range1"], bi["lmin"], bi["lmax"], bi["vmax_Lopt_s"], bi["fpmax"], bi["fvmax"]) == \
        pytest.approx((0.7, 1.1, 0.4, 1.7, 2.0, 0.7, 1.5), rel=1e-12)
    tri = mujoco_muscles(spec.compile())["triceps"]  # MuJoCo's defaults
    assert (tri["lmin"], tri["lmax"], tri["vmax_Lopt_s"], tri["fpmax"], tri["fvmax"]) == pytest.approx((0.5, 1.6, 1.5, 1.3, 1.2))


LONG_TENDON = """
<mujoco>
  <option timestep="0.001"/>
  <worldbody>
    <body name="b">
      <joint name="j" type="slide" axis="0 0 1" range="-0.01 0.01"/>
      <geom size="0.02" mass="0.1"/>
      <site name="ins"/>
    </body>
    <site name="orig" pos="0 0 0.3"/>
  </worldbody>
  <tendon><spatial name="t"><site site="orig"/><site site="ins"/></spatial></tendon>
  <actuator>
    <!-- a 0.3 m MTU with 10 mm fibres: the tendon (0.29 m) at 4 % strain would stretch 11.6 mm -->
    <muscle name="short_fibres" tendon="t" force="10" lengthrange="0.295 0.305" range="0.5 1.5"/>
  </actuator>
</mujoco>
"""


def test_a_tendon_that_would_stretch_by_the_whole_fibre_gets_stiffer_with_a_warning():
    spec = mujoco.MjSpec.from_string(LONG_TENDON)
    mu = mujoco_muscles(spec.compile())["short_fibres"]
    slack = mu["tendon_slack_length_m"]
    X = 0.3
    assert 0.04 * slack > X - slack  # attach_muscle alone refuses it
    with pytest.raises(hill_mj.ParameterError, match="whole fibre length"):
        hill_mj.attach_muscle(mujoco.MjSpec.from_string(LONG_TENDON), name="m2", tendon="t", max_force_N=10.0,
                              optimal_length_m=mu["optimal_length_m"], tendon_slack_length_m=slack)
    with pytest.warns(RuntimeWarning, match=r"'short_fibres' converted with a fallback: .* would stretch by .* tendon "
                                            r"strain .* instead, a stretch of 0.25 x the fibre length"):
        (att,) = convert_muscles(spec, fiber="edl")
    stretch_m = att.params.P0_mN_mm2 / att.params.alpha_mN_mm2_per_L0 * att.length_scale_m
    assert att.length_scale_m == pytest.approx(X, rel=1e-9)
    assert stretch_m == pytest.approx(hill_mj.convert.MAX_TENDON_STRETCH_FRACTION * (X - slack), rel=1e-9)


def test_any_refused_muscle_is_skipped_or_named_whatever_the_cause():
    # A zero activation time constant is refused by attach_muscle (not by convert's own checks).
    text = ARM.replace('timeconst="0.02 0.06"', 'timeconst="0 0.06"')
    with pytest.raises(ModelError, match=r"muscle 'triceps' cannot be converted: .*--skip-unconvertible"):
        convert_muscles(mujoco.MjSpec.from_string(text), only=["biceps", "triceps"])
    spec = mujoco.MjSpec.from_string(text)
    with pytest.warns(RuntimeWarning, match=r"left as a MuJoCo muscle: muscle 'triceps'"):
        conversion = convert_muscles(spec, skip_unconvertible=True)
    assert [a.name for a in conversion] == ["biceps"] and set(conversion.skipped) == {"triceps", "on_joint"}
    m = spec.compile()
    assert m.actuator_gaintype[m.actuator("triceps").id] == mujoco.mjtGain.mjGAIN_MUSCLE
    d = mujoco.MjData(m)
    with hill_mj.installed():
        for _ in range(200):
            d.ctrl[[m.actuator("biceps").id, m.actuator("triceps").id]] = 0.5
            mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.act))


def test_bad_curves_are_refused_by_name():
    with pytest.raises(hill_mj.ParameterError, match=r"curves = 'bezier' is not allowed: use one of 'mujoco', 'hill'"):
        convert_muscles(_spec(), curves="bezier", only=["biceps"])
    err = io.StringIO()
    assert main(["convert", "a.xml", "b.xml", "--curves", "bezier"], output=io.StringIO(), errors=err) == 2
    assert "invalid choice: 'bezier'" in err.getvalue()


def test_convert_refuses_to_write_a_model_its_check_says_will_diverge(tmp_path, monkeypatch):
    source = tmp_path / "arm.xml"
    source.write_text(ARM.replace('<muscle name="on_joint" joint="elbow" force="50" lengthrange="-1 1"/>', ""))
    real = hill_mj.convert.check_time_step

    def diverging(model):  # whatever the kernel, make the check report a diverging muscle
        return real(model) + ["Hill muscle 'biceps': its fibre-tendon loop relaxes in 0.1 ms, less than the time step "
                              "of 2 ms, so its force will overshoot and oscillate and diverge"]

    monkeypatch.setattr(hill_mj.convert, "check_time_step", diverging)
    target = tmp_path / "hill.xml"
    err = io.StringIO()
    assert main(["convert", str(source), str(target), "--quiet"], output=io.StringIO(), errors=err) == 2
    assert "would diverge at the model's time step 2 ms" in err.getvalue() and "--allow-unstable" in err.getvalue()
    assert "warning:" in err.getvalue() and not target.exists()  # the warning itself also reached stderr
    err = io.StringIO()
    assert main(["convert", str(source), str(target), "--quiet", "--allow-unstable"], output=io.StringIO(),
                errors=err) == 0
    assert target.exists() and "diverge" in err.getvalue()


def test_the_real_check_and_the_command_agree(tmp_path):
    # A 10 ms step and a stiff tendon: the command writes the model exactly when the check finds no
    # diverging muscle.
    source = tmp_path / "arm.xml"
    text = ARM.replace('timestep="0.002"', 'timestep="0.01"').replace(
        '<muscle name="on_joint" joint="elbow" force="50" lengthrange="-1 1"/>', "")
    source.write_text(text)
    spec = mujoco.MjSpec.from_string(text)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        expected_diverging = bool(convert_muscles(spec, tendon_strain=0.001).diverging)
    code = main(["convert", str(source), str(tmp_path / "hill.xml"), "--tendon-strain", "0.001"],
                output=io.StringIO(), errors=io.StringIO())
    assert code == (2 if expected_diverging else 0)
    assert (tmp_path / "hill.xml").exists() != expected_diverging


@pytest.mark.parametrize("curves", ["mujoco", "hill"])
def test_conversion_keeps_mujocos_passive_force_at_rest(curves):
    # The biceps stretched beyond its optimal length at the initial pose (lengthrange chosen so that
    # MuJoCo's normalised length there is about 1.45): MuJoCo's passive force pulls at zero excitation;
    # the converted muscle, at rest, carries (nearly) the same force.
    text = ARM.replace('force="300" lengthrange="0.24 0.31"', 'force="300" lengthrange="0.16 0.26" range="0.75 1.05"')
    native = mujoco.MjSpec.from_string(text).compile()
    d = mujoco.MjData(native)
    mujoco.mj_forward(native, d)
    passive_N = -d.actuator_force[native.actuator("biceps").id]
    assert passive_N > 0.05 * 300  # a passive-force-dominated rest pose
    spec = mujoco.MjSpec.from_string(text)
    convert_muscles(spec, only=["biceps"], curves=curves, tendon_strain=0.001)
    m = spec.compile()
    d = mujoco.MjData(m)
    with hill_mj.installed():
        hill_mj.relax(m, d)
        mujoco.mj_forward(m, d)
        assert hill_mj.muscle(m, "biceps").force_N(d) == pytest.approx(passive_N, rel=0.05)
