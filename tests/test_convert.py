"""Converting MuJoCo muscles to Hill muscles, saving and loading the result."""

import dataclasses
import io
import os
import re
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

import hill_mj
import hill_mj.models
from hill_mj import ModelError
from hill_mj.cli import main
from hill_mj.limbs.convert import convert_muscles, mujoco_muscles
from hill_mj.physics.curves import MuJoCoCurves, mujoco_force_length, mujoco_passive
from hill_mj.engine.model import check_time_step, loop_rate_per_s, rest_shortening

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
    conversion = convert_muscles(converted, fiber="soleus", only=["biceps"])
    assert conversion.fallbacks == {}  # the biceps' MuJoCo ranges leave a tendon: no length offset
    by_hand = _spec()
    by_hand.delete(by_hand.actuator("biceps"))
    native = _spec().compile()
    bi = mujoco_muscles(native)["biceps"]
    # What a conversion builds: MuJoCo's own curves (read here from the native gainprm, not through
    # convert), the backward-Euler fibre-tendon update and MuJoCo's Euler activation step; the
    # length reference (rest at the passive equilibrium) follows from these in attach_muscle.
    hill_mj.attach_muscle(by_hand, name="biceps", tendon="flexor", fiber="soleus", max_force_N=300.0,
                          optimal_length_m=bi["optimal_length_m"], tendon_slack_length_m=bi["tendon_slack_length_m"],
                          activation=hill_mj.Activation(0.01, 0.04), curves="mujoco",
                          mujoco_curves=MuJoCoCurves.from_gainprm(native.actuator_gainprm[bi["id"]]),
                          implicit=True, activation_update="euler")
    records = []
    forces = []
    for spec in (converted, by_hand):
        m = spec.compile()
        d = mujoco.MjData(m)
        mu = hill_mj.muscle(m, "biceps")
        # the same muscle record, apart from where its actuator and state sit in the model
        records.append(dataclasses.replace(mu, actuator=0, ce_adr=0, heat_adr=0, activation_adr=0, ctrl_adr=0))
        with hill_mj.installed():
            for k in range(400):
                d.ctrl[m.actuator("biceps").id] = 0.5 + 0.5 * np.sin(0.02 * k)
                mujoco.mj_step(m, d)
                forces.append((mu.force_N(d), d.qpos[0]))
    assert records[0] == records[1]
    assert records[0].curves == "mujoco" and records[0].implicit and records[0].activation_update == "euler"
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
    spec.add_key(name="flexed", qpos=[2.0], ctrl=ctrl, act=[0.0] * m.na)  # the triceps well stretched
    convert_muscles(spec, only=["biceps", "triceps"])
    m = spec.compile()
    assert m.nkey == 2 and m.key("k").qpos[0] == 0.8
    np.testing.assert_array_equal(m.key("k").ctrl, ctrl)  # same actuators, same order: ctrl still valid
    pulls = {}
    for key in range(m.nkey):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, key)
        mujoco.mj_forward(m, d)
        for mu in hill_mj.muscles(m):
            # At rest in the keyframe's pose, not stretched from qpos0's: MuJoCo's passive force is
            # kept, so "at rest" is the passive equilibrium (hill_mj.engine.model.rest_shortening) — the
            # tendon carries exactly what the passive element of the fibre, at its length in this
            # state, pulls — not a zero force.
            c = mu.mujoco_curves
            assert d.act[mu.ce_adr] == pytest.approx(rest_shortening(mu, mu.length(d)), rel=1e-12, abs=1e-15)
            x = mu.ce_length(d) / mu.optimal_length_L0 + c.length_offset
            passive_N = mu.max_force_N * c.fpmax * float(mujoco_passive(x, c.lmax))
            assert mu.force_N(d) == pytest.approx(passive_N, rel=1e-6, abs=1e-9) and mu.activation_level(d) == 0.0
            pulls[m.key(key).name, mu.name] = mu.force_N(d)
    # The equilibrium is not trivially zero: the triceps is beyond its optimal length in both poses,
    # and flexing further stretches it further (MuJoCo's FP rises with the fibre length).
    assert 0.0 < pulls["k", "triceps"] and pulls["flexed", "triceps"] > max(5 * pulls["k", "triceps"], 0.01 * 400)


@pytest.mark.parametrize("curves", ["mujoco", "hill"])
def test_muscles_that_leave_no_tendon_get_the_tendon_fraction(curves):
    # MuJoCo's default range [0.75, 1.05] with a wide lengthrange puts the optimal fibre length
    # beyond the whole MTU (slack = Lmin - 0.75 L_opt < 0), as in many MuJoCo models. This
    # lengthrange also puts the native fibre beyond its optimal length at the initial pose, so the
    # native muscle pulls passively there and the fallback has a force to reproduce.
    spec = mujoco.MjSpec.from_string(ARM.replace('lengthrange="0.24 0.31"', 'lengthrange="0.1 0.25"'))
    native_model = spec.compile()
    native = mujoco_muscles(native_model)["biceps"]
    assert native["tendon_slack_length_m"] < 0
    with pytest.warns(RuntimeWarning, match=r"'biceps' converted with a fallback: MuJoCo's lengthrange and range leave no "
                                            r"tendon .* tendon slack length (of )?0.4 x the tendon's shortest length"):
        conversion = convert_muscles(spec, only=["biceps"], tendon_fraction=0.4, curves=curves, tendon_strain=0.001)
    (att,) = conversion
    assert "tendon_fraction" in conversion.fallbacks["biceps"]
    X = att.length_scale_m
    slack = 0.4 * min(X, 0.1)  # 0.4 x the tendon's shortest length, here lengthrange[0] = 0.1 m < X
    assert att.params.Lse0_L0 * X == pytest.approx(slack, rel=1e-12)
    # The native muscle's normalised fibre length at the initial pose, MuJoCo's r0 + (X - Lmin) / L_opt.
    L_opt = native["optimal_length_m"]
    x_native = 0.75 + (X - 0.1) / L_opt
    assert 1.0 < x_native < 1.6
    m = spec.compile()
    mu = hill_mj.muscle(m, "biceps")
    offset = mu.mujoco_curves.length_offset
    if curves == "mujoco":
        # MuJoCo's optimal length is kept; the curves read Lce / L_opt + offset with offset
        # (new slack - native slack) / L_opt, so they see the native normalised length.
        assert mu.optimal_length_L0 * X == pytest.approx(L_opt, rel=1e-12)
        assert offset == pytest.approx((slack - native["tendon_slack_length_m"]) / L_opt, rel=1e-12)
        assert (1 - slack / X) / mu.optimal_length_L0 + offset == pytest.approx(x_native, rel=1e-9)
    else:  # the hill family: no offset, L_opt scaled so the fibres start at the native normalised length
        assert offset == 0.0
        assert (1 - slack / X) / mu.optimal_length_L0 == pytest.approx(x_native, rel=1e-9)
    # Physically, at rest at zero excitation (with a nearly rigid tendon, strain 0.001): the
    # converted muscle pulls the native muscle's passive force, at the native normalised length.
    # With the mujoco curves this holds in any pose (the same L_opt maps tendon length changes to
    # the same fibre length changes); the hill family rescales L_opt, so only at the initial pose.
    for q in (0.0, 0.5) if curves == "mujoco" else (0.0,):
        dn = mujoco.MjData(native_model)
        dn.qpos[0] = q
        mujoco.mj_forward(native_model, dn)
        passive_N = -dn.actuator_force[native["id"]]
        x_native_q = 0.75 + (dn.actuator_length[native["id"]] - 0.1) / L_opt
        d = mujoco.MjData(m)
        d.qpos[0] = q
        with hill_mj.installed():
            hill_mj.relax(m, d)
            mujoco.mj_forward(m, d)
        assert passive_N > 0.01 * 300
        assert mu.force_N(d) == pytest.approx(passive_N, rel=0.01)
        assert mu.ce_length(d) / mu.optimal_length_L0 + offset == pytest.approx(x_native_q, abs=1e-3)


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


def _biceps_at_10_ms(implicit):
    """The ARM at a 10 ms step with the biceps built as a conversion sizes it, but with the hill
    curves (the mujoco curves need the implicit update) and the chosen fibre-tendon update."""
    spec = _spec()
    spec.option.timestep = 0.01
    native = spec.compile()
    bi = mujoco_muscles(native)["biceps"]
    hill_mj.attach_muscle(spec, name="biceps", tendon="flexor", fiber="edl", max_force_N=bi["max_force_N"],
                          optimal_length_m=bi["optimal_length_m"], tendon_slack_length_m=bi["tendon_slack_length_m"],
                          activation=hill_mj.Activation(bi["tau_act_s"], bi["tau_deact_s"]), curves="hill",
                          mujoco_curves=MuJoCoCurves.from_gainprm(native.actuator_gainprm[bi["id"]]),
                          implicit=implicit, replace=True)
    return spec.compile()


def test_a_stiff_muscle_for_the_time_step_is_warned_about():
    # Conversions now build implicit (backward-Euler) muscles, stable at any time step, so the
    # warning concerns explicit muscles only: the same muscle, explicit, is warned about; implicit,
    # it is not, although its loop is just as fast.
    warning = (r"Hill muscle 'biceps': its fibre-tendon loop relaxes in .* less than the time step of 10 ms, so its "
               r"force will overshoot and oscillate")
    explicit, implicit = _biceps_at_10_ms(False), _biceps_at_10_ms(True)
    (problem,) = check_time_step(explicit)
    assert re.match(warning, problem)
    mu = hill_mj.muscle(implicit, "biceps")
    assert mu.implicit and loop_rate_per_s(mu) * implicit.opt.timestep > 1.0  # as fast a loop ...
    assert check_time_step(implicit) == []  # ... but stable, so not warned about
    # and the conversion itself (implicit) warns about no time step.
    spec = _spec()
    spec.option.timestep = 0.01
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        conversion = convert_muscles(spec, only=["biceps"])
    assert conversion.time_step_problems == []
    # The physical reason: at a constant excitation, with the elbow held near 0.5 rad by a narrowed
    # joint range, the explicit force overshoots and flips from step to step at 10 ms (and hill_mj's
    # health check calls it unstable); the implicit force rises onto its plateau without a reversal.
    swings = []
    for m in (explicit, implicit):
        d = mujoco.MjData(m)
        m.jnt_range[0] = [0.5, 0.5 + 1e-9]
        d.qpos[0] = 0.5
        forces = []
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with hill_mj.installed():
                hill_mj.relax(m, d)
                for _ in range(100):
                    d.ctrl[m.actuator("biceps").id] = 0.5
                    mujoco.mj_step(m, d)
                    forces.append(hill_mj.muscle(m, "biceps").force_N(d) / 300.0)
        unstable = [w for w in caught if "the integration is unstable" in str(w.message)]
        dF = np.diff(forces)
        flips = int(np.sum((dF[1:] * dF[:-1] < 0) & (np.abs(dF[1:]) > 0.01) & (np.abs(dF[:-1]) > 0.01)))
        swings.append((flips, len(unstable)))
    assert swings[0][0] > 10 and swings[0][1] > 0
    assert swings[1] == (0, 0)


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
    assert stretch_m == pytest.approx(hill_mj.limbs.convert.MAX_TENDON_STRETCH_FRACTION * (X - slack), rel=1e-9)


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
    real = hill_mj.limbs.convert.check_time_step

    def diverging(model):  # whatever the kernel, make the check report a diverging muscle
        return real(model) + ["Hill muscle 'biceps': its fibre-tendon loop relaxes in 0.1 ms, less than the time step "
                              "of 2 ms, so its force will overshoot and oscillate and diverge"]

    monkeypatch.setattr(hill_mj.limbs.convert, "check_time_step", diverging)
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
    # A 10 ms step and a stiff tendon: every converted loop relaxes more than twice per step, where an
    # explicit update diverges (rate dt > 2); the conversion's implicit muscles are not flagged, and
    # the command writes the model exactly when the check finds no diverging muscle.
    source = tmp_path / "arm.xml"
    text = ARM.replace('timestep="0.002"', 'timestep="0.01"').replace(
        '<muscle name="on_joint" joint="elbow" force="50" lengthrange="-1 1"/>', "")
    source.write_text(text)
    spec = mujoco.MjSpec.from_string(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        conversion = convert_muscles(spec, tendon_strain=0.001)
    m = spec.compile()
    assert all(mu.implicit and loop_rate_per_s(mu) * m.opt.timestep > 2.0 for mu in hill_mj.muscles(m))
    expected_diverging = bool(conversion.diverging)
    assert not expected_diverging
    code = main(["convert", str(source), str(tmp_path / "hill.xml"), "--tendon-strain", "0.001"],
                output=io.StringIO(), errors=io.StringIO())
    assert code == (2 if expected_diverging else 0)
    assert (tmp_path / "hill.xml").exists() != expected_diverging


@pytest.mark.parametrize("curves", ["mujoco", "hill"])
def test_conversion_keeps_mujocos_passive_force_at_rest(curves):
    # The biceps stretched beyond its optimal length at the initial pose (lengthrange chosen so that
    # MuJoCo's normalised length there is about 1.11): MuJoCo's passive force pulls at zero excitation;
    # the converted muscle, at rest, carries (nearly) the same force.
    text = ARM.replace('force="300" lengthrange="0.24 0.31"', 'force="300" lengthrange="0.16 0.26" range="0.75 1.05"')
    native = mujoco.MjSpec.from_string(text).compile()
    d = mujoco.MjData(native)
    mujoco.mj_forward(native, d)
    passive_N = -d.actuator_force[native.actuator("biceps").id]
    assert passive_N > 0.05 * 300  # a passive-force-dominated rest pose
    bi = mujoco_muscles(native)["biceps"]
    x_native = bi["range0"] + (d.actuator_length[bi["id"]] - bi["lengthrange"][0]) / bi["optimal_length_m"]
    spec = mujoco.MjSpec.from_string(text)
    # (no tendon left by MuJoCo's ranges: a compliant one of tendon_fraction, as asked; by default, with MuJoCo's
    # curves, a rigid one: test_a_no_tendon_muscle_gets_a_rigid_tendon_by_default)
    (att,) = convert_muscles(spec, only=["biceps"], curves=curves, tendon_strain=0.001, tendon_fraction=0.5)
    m = spec.compile()
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "biceps")
    assert mu.tendon_curve == "linear"
    with hill_mj.installed():
        hill_mj.relax(m, d)
        mujoco.mj_forward(m, d)
        assert mu.force_N(d) == pytest.approx(passive_N, rel=0.05)
    # "Nearly" is the tendon's stretch (measured 0.07 % and 0.18 % below passive_N, mujoco and hill): at rest
    # the SE's strain 0.001 x slack x F/F0 shortens the fibre from MuJoCo's normalised length, so F is MuJoCo's
    # passive force there, F = F0 fpmax FP(x_native - 0.001 slack (F/F0) / L_opt), solved by iteration (the
    # 5 % above also passed a conversion that dropped tendon_strain for the default 0.04: 2.6 % off, mujoco)
    X = mu.length_scale_m
    slack, L_opt = att.params.Lse0_L0 * X, mu.optimal_length_L0 * X
    expected = passive_N
    for _ in range(100):
        expected = 300.0 * bi["fpmax"] * float(mujoco_passive(x_native - 0.001 * slack * expected / 300.0 / L_opt,
                                                              bi["lmax"]))
    assert mu.force_N(d) == pytest.approx(expected, rel=1e-9)
    assert passive_N - expected > 1e-4 * passive_N  # the tendon's share is resolved


@pytest.mark.parametrize("strain", [None, 0.001])
def test_a_no_tendon_muscle_gets_a_rigid_tendon_by_default(strain):
    # The same biceps, whose MuJoCo ranges leave no tendon, converted with the defaults and MuJoCo's curves: a rigid
    # tendon (the native muscle has none), whatever the strain asked for the others, so that it is MuJoCo's own
    # muscle: over 0.4 s of a varying excitation its force is the native one to rounding, while the triceps (a
    # tendon left) gets the compliant tendon asked for. With Hill's curves (no rigid form) it gets the compliant
    # fallback of DEFAULT_TENDON_FRACTION.
    text = ARM.replace('force="300" lengthrange="0.24 0.31"', 'force="300" lengthrange="0.16 0.26" range="0.75 1.05"')
    spec = mujoco.MjSpec.from_string(text)
    with pytest.warns(RuntimeWarning, match=r"'biceps' converted with a fallback: .* leave no tendon .* a rigid "
                                            r"tendon, as the native muscle has none .* give tendon_fraction"):
        conversion = convert_muscles(spec, only=["biceps", "triceps"], tendon_strain=strain)
    assert "triceps" not in conversion.fallbacks
    m, native = spec.compile(), mujoco.MjSpec.from_string(text).compile()
    table = {mu.name: mu for mu in hill_mj.muscles(m)}
    assert table["biceps"].tendon_curve == "rigid" and table["triceps"].tendon_curve == "linear"
    d, dn = mujoco.MjData(m), mujoco.MjData(native)
    i, j = m.actuator("biceps").id, native.actuator("biceps").id
    worst = 0.0
    with hill_mj.installed(on_fault="raise"):
        for k in range(200):
            d.qpos[:] = dn.qpos[:] = 0.3 + 0.5 * np.sin(0.03 * k)  # the same pose for both, moving
            d.qvel[:] = dn.qvel[:] = 0.015 * np.cos(0.03 * k) / m.opt.timestep
            d.ctrl[i] = dn.ctrl[j] = 0.5 + 0.5 * np.sin(0.05 * k)
            mujoco.mj_step(m, d)
            mujoco.mj_step(native, dn)
            worst = max(worst, abs(d.actuator_force[i] - dn.actuator_force[j]) / 300.0)
    assert worst < 1e-12 and -dn.actuator_force[j] > 0.1 * 300.0
    hill_spec = mujoco.MjSpec.from_string(text)
    with pytest.warns(RuntimeWarning, match=r"tendon slack length 0.5 x the tendon's shortest length"):
        convert_muscles(hill_spec, only=["biceps"], curves="hill", tendon_strain=strain)
    assert hill_mj.muscle(hill_spec.compile(), "biceps").tendon_curve == "linear"


UNNAMED_FREE_SLIDER = """<mujoco><worldbody><body><joint type="slide" axis="1 0 0"/><geom type="sphere" size=".1"/>
  <site name="site"/></body><site name="siteworld" pos="1 0 0"/></worldbody>
  <tendon><spatial name="spatial"><site site="site"/><site site="siteworld"/></spatial></tendon>
  <actuator><muscle tendon="spatial" lengthrange="0 1"/><muscle tendon="spatial" lengthrange="0 1" force="50"/>
  </actuator></mujoco>"""


def test_unnamed_muscles_are_named_and_a_rigid_fibre_spans_the_mtu():
    # MuJoCo Warp's test muscle (test_data/actuation/muscle.xml), twice: unnamed, on a free slider, lengthrange
    # [0, 1] m with MuJoCo's default range, so no tendon (slack -2.5 m) and a force-length curve that pulls at any
    # length down to 0. The conversion names them (hill_mj keeps each muscle's parameters under its name) and, by
    # default, gives them rigid tendons of 1e-3 of their 1 m MTU: under random excitations the slider runs to MTU
    # lengths below 0.5 m, where a rigid tendon of half the shortest length (0.5 m: lengthrange[0] is 0) left the
    # fibre no length and no force while the native muscle pulled 39 N; here the force is the native one throughout.
    spec = mujoco.MjSpec.from_string(UNNAMED_FREE_SLIDER)
    with pytest.warns(RuntimeWarning, match=r"'muscle0' converted with a fallback: unnamed in the model \(actuator 0\): "
                                            r"named 'muscle0'"):
        conversion = convert_muscles(spec)
    assert [a.name for a in conversion] == ["muscle0", "muscle1"]
    m, native = spec.compile(), mujoco.MjModel.from_xml_string(UNNAMED_FREE_SLIDER)
    assert [mu.tendon_curve for mu in hill_mj.muscles(m)] == ["rigid", "rigid"]
    d, dn = mujoco.MjData(m), mujoco.MjData(native)
    u = np.random.default_rng(2).uniform(0.0, 1.0, (600, 2))
    shortest, worst, pulled = 1.0, 0.0, 0.0
    with hill_mj.installed(on_fault="raise"):
        for k in range(600):
            d.ctrl[:] = dn.ctrl[:] = u[k // 25 * 25]
            mujoco.mj_step(m, d)
            mujoco.mj_step(native, dn)
            if dn.actuator_length[0] < 2e-3:  # the sphere at the site (MuJoCo's muscle pulls there too; a
                break                         # fibre spanning 0.999 of the MTU has no length left below 1 mm)
            worst = max(worst, np.max(np.abs(d.actuator_force - dn.actuator_force)))
            shortest = min(shortest, dn.actuator_length[0])
            if dn.actuator_length[0] < 0.45:
                pulled = max(pulled, -dn.actuator_force[0])
    assert shortest < 0.1 and pulled > 100.0  # below half the shortest MTU of the lengthrange, the native pulls
    assert worst < 1e-9 * 200  # N (F0 = scale / acc0 = 200 / 0.24 = 838 N and 50 N)
    # the names are the conversion's only: a refused conversion leaves the spec as it was
    text = UNNAMED_FREE_SLIDER.replace('<joint type="slide"', '<joint name="j" type="slide"').replace(
        "</actuator>", '<muscle name="on_joint" joint="j" lengthrange="-1 1"/></actuator>')
    spec = mujoco.MjSpec.from_string(text)
    with pytest.raises(ModelError, match="'on_joint' acts on a joint"):
        convert_muscles(spec)
    assert [a.name for a in spec.actuators] == ["", "", "on_joint"]


#: MuJoCo muscles written in every way a third-party file may: a <general> one with MuJoCo's muscle gain, bias and
#: dynamics and a forcerange of its own (-25 N, a quarter of its F0), one with tausmooth, an unnamed one without ctrllimited and without a lengthrange (MuJoCo computes it at
#: compile by simulating the model), a motor, a muscle with gear 2 that hill_mj cannot take, and one with no
#: activation dynamics (dyntype none: MuJoCo's muscle force follows the ctrl; hill_mj's activation=EXCITATION).
ODD_MUSCLES = """<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <body name="arm"><joint name="hinge" type="hinge" axis="0 1 0" range="-90 90"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
      <site name="a" pos="0.1 0 0.03"/><site name="b" pos="0.1 0 -0.03"/></body>
    <site name="oa" pos="-0.1 0 0.05"/><site name="ob" pos="-0.1 0 -0.05"/>
  </worldbody>
  <tendon>
    <spatial name="ta"><site site="oa"/><site site="a"/></spatial>
    <spatial name="tb"><site site="ob"/><site site="b"/></spatial>
  </tendon>
  <actuator>
    <general name="gen" tendon="ta" dyntype="muscle" gaintype="muscle" biastype="muscle" dynprm="0.01 0.04 0.1"
             gainprm="0.75 1.05 100 200 0.5 1.6 1.5 1.3 1.2" biasprm="0.75 1.05 100 200 0.5 1.6 1.5 1.3 1.2"
             lengthrange="0.18 0.26" ctrllimited="true" ctrlrange="0 1" forcelimited="true" forcerange="-25 0"/>
    <muscle name="smooth" tendon="tb" force="80" tausmooth="0.2" lengthrange="0.18 0.26"/>
    <muscle tendon="tb" force="30" ctrllimited="false"/>
    <motor name="m" joint="hinge" gear="1"/>
    <muscle name="geared" tendon="ta" gear="2" force="10"/>
    <general name="nodyn" tendon="tb" dyntype="none" gaintype="muscle" biastype="muscle" lengthrange="0.18 0.26"
             gainprm="0.75 1.05 20 200 0.5 1.6 1.5 1.3 1.2" biasprm="0.75 1.05 20 200 0.5 1.6 1.5 1.3 1.2"/>
  </actuator>
</mujoco>"""


def test_odd_muscles_convert_and_with_a_rigid_tendon_are_mujocos_own(tmp_path):
    # The muscle left as MuJoCo's (gear 2) had no lengthrange in the file: MuJoCo computed it by simulating the
    # model, and compiling the converted model did it again with Hill muscles in it, which refuse to step without
    # hill_mj's update ("internal error" from hill-mj convert). Its computed lengthrange is now written into the
    # spec; the three others convert (the unnamed one named), and with rigid tendons the run is the native one.
    source, target = tmp_path / "odd.xml", tmp_path / "out.xml"
    source.write_text(ODD_MUSCLES)
    errors = io.StringIO()
    assert main(["convert", str(source), str(target), "--tendon-strain", "0", "--skip-unconvertible", "--quiet"],
                output=io.StringIO(), errors=errors) == 0, errors.getvalue()
    assert "left as a MuJoCo muscle: muscle 'geared' has gear 2" in errors.getvalue()
    native = mujoco.MjModel.from_xml_string(ODD_MUSCLES)
    m = hill_mj.load(target, install=False)
    assert [mu.name for mu in hill_mj.muscles(m)] == ["gen", "smooth", "muscle2", "nodyn"]
    assert hill_mj.muscle(m, "nodyn").follows_excitation
    geared = m.actuator("geared").id
    np.testing.assert_array_equal(m.actuator_lengthrange[geared], native.actuator_lengthrange[geared])
    d, dn = mujoco.MjData(m), mujoco.MjData(native)
    u = np.random.default_rng(5).uniform(0.0, 1.0, (20, native.nu)).repeat(25, axis=0)
    u[:, 3] = 0.05 * (u[:, 3] - 0.5)  # the motor, N m
    swing, pulled = 0.0, np.zeros(native.nu)
    with hill_mj.installed(on_fault="raise"):
        for k in range(len(u)):
            d.ctrl[:] = dn.ctrl[:] = u[k]
            mujoco.mj_step(m, d)
            mujoco.mj_step(native, dn)
            swing, pulled = max(swing, abs(dn.qpos[0])), np.maximum(pulled, np.abs(dn.actuator_force))
    assert abs(d.qpos[0] - dn.qpos[0]) < 1e-12 * np.ptp(native.jnt_range[0])
    np.testing.assert_allclose(d.actuator_force, dn.actuator_force, rtol=0, atol=1e-9)
    assert swing > 0.1 and np.all(pulled[[0, 1, 2, 5]] > 0.1)  # rad; N: the arm swings, every converted muscle pulls
    assert pulled[0] == 25.0  # at its own forcerange's limit, as the native one


def test_what_a_conversion_does_not_model_is_said_per_muscle():
    text = ODD_MUSCLES.replace('<general name="gen"', '<general name="gen" actearly="true" actlimited="true" actrange="0 0.5"')
    spec = mujoco.MjSpec.from_string(text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        conversion = convert_muscles(spec, skip_unconvertible=True)
    note = conversion.fallbacks["gen"]
    assert "actearly (its force from the activation at the step's end) is not modelled" in note
    assert "actrange [0, 0.5] is not modelled" in note
    assert any("'gen' converted with a fallback" in str(w.message) and "actrange" in str(w.message) for w in caught)
    assert "actearly" not in conversion.fallbacks["smooth"]


def test_convert_refuses_a_model_that_fails_its_trial_run(tmp_path):
    # The spine under implicitfast with light joints (armature 0.001) and a nearly rigid tendon relies on
    # MuJoCo's implicit damping of its own muscles, which hill_mj's cannot have: converted, it chatters
    # (README, "What still differs"). hill-mj convert's trial run under the per-step health check finds it
    # and writes nothing, unless --allow-unstable; the model as shipped (Euler, armature 0.01) passes.
    from hill_mj.models import realistic

    text = realistic.path("spine").read_text()
    light = tmp_path / "spine_light.xml"
    light.write_text(text.replace('integrator="Euler"', 'integrator="implicitfast"').replace('armature="0.01"', 'armature="0.001"'))
    out = tmp_path / "out.xml"
    errors = io.StringIO()
    assert main(["convert", str(light), str(out), "--tendon-strain", "0.001", "--quiet"], output=io.StringIO(),
                errors=errors) == 2
    assert "failed hill_mj's own health check in a 0.2 s trial run" in errors.getvalue() and "chatters" in errors.getvalue()
    assert not out.exists()
    errors = io.StringIO()
    assert main(["convert", str(light), str(out), "--tendon-strain", "0.001", "--quiet", "--allow-unstable"],
                output=io.StringIO(), errors=errors) == 0
    assert out.exists() and "trial run: hill_mj: Hill muscle" in errors.getvalue()
    errors = io.StringIO()
    assert main(["convert", str(realistic.path("spine")), str(tmp_path / "ok.xml"), "--tendon-strain", "0.001",
                 "--quiet"], output=io.StringIO(), errors=errors) == 0
    assert "trial run" not in errors.getvalue()


def test_a_muscle_without_a_positive_fibre_length_gets_optimal_fibres_on_the_tendon_fraction():
    # MuJoCo's lengthrange and range can define no optimal fibre length (L_opt = (Lmax - Lmin)/(r1 - r0)
    # not positive, or NaN); the conversion then puts optimal fibres on a tendon of tendon_fraction at
    # the initial pose, and says so, rather than leaving the muscle out.
    from hill_mj.limbs.convert import MuscleData, _sizes

    mu = MuscleData(optimal_length_m=float("nan"), tendon_slack_length_m=float("nan"), lengthrange=[0.3, 0.3],
                    range0=0.75, range1=0.75, passive_own=False, tausmooth=0.0, fvmax=1.2)
    L_opt, slack, strain, offset, notes, _, rigid = _sizes(mu, 0.4, 0.5, 0.04, "mujoco")
    assert not rigid
    assert (L_opt, slack, offset) == (0.2, 0.2, 0.0) and strain == 0.04
    assert len(notes) == 1 and "no positive optimal fibre length" in notes[0] and "tendon_fraction" in notes[0]


def test_path_jumps_are_what_the_velocity_does_not_account_for():
    # A smooth path: the trapezoid rule's error, |L'''| dt^3 / 12 at most (here A w^3 dt^3 / 12).
    # A step of 5 mm between two samples: exactly 5 mm there and nothing elsewhere.
    from hill_mj.limbs.convert import path_jumps

    dt, A, w = 0.002, 0.01, 20.0
    t = np.arange(0.0, 0.5, dt)
    smooth = path_jumps(0.1 + A * np.sin(w * t), A * w * np.cos(w * t), dt)
    assert smooth.max() <= A * w ** 3 * dt ** 3 / 12 * 1.0001
    L = 0.1 + 0.02 * t + np.where(t >= 0.25, -0.005, 0.0)
    jumped = path_jumps(L, np.full_like(t, 0.02), dt)
    k = int(np.argmax(jumped))
    assert t[k + 1] == pytest.approx(0.25) and jumped[k] == pytest.approx(0.005, rel=1e-9)
    assert np.delete(jumped, k).max() < 1e-12


JUMPING_PATH = """
<mujoco>
  <option timestep="0.002" gravity="0 9.81 0"/>
  <worldbody>
    <site name="a" pos="0.180 -0.142 0.179"/>
    <body name="arm">
      <joint name="hinge" type="hinge" axis="0 0 1" damping="0.01"/>
      <geom name="wrap" type="sphere" size="0.03" contype="0" conaffinity="0" mass="0.1"/>
      <geom type="sphere" size="0.01" pos="0.1 0 0" contype="0" conaffinity="0" mass="1"/>
      <site name="side" pos="-0.011 0.006 -0.057"/>
      <site name="c" pos="-0.075 -0.031 0.131"/>
    </body>
  </worldbody>
  <tendon><spatial name="path"><site site="a"/><geom geom="wrap" sidesite="side"/><site site="c"/></spatial></tendon>
  <actuator><muscle name="m" tendon="path" force="1" lengthrange="0.18 0.53"/></actuator>
</mujoco>
"""


def test_the_trial_run_names_a_muscle_whose_path_jumps(tmp_path):
    # A pendulum swings a sphere that the muscle's path wraps, with a side site; at about 1.3 rad
    # (t = 0.176 s) MuJoCo's wrapping switches and the path shortens by 0.34 m within one step. The
    # conversion still succeeds (exit 0), and says once which muscle's path jumps, by how much and when. (Its
    # MuJoCo ranges leave no tendon: a compliant one asked for, --tendon-fraction; the default rigid tendon
    # follows the jump at once, test_convert_rigid.py.)
    source = tmp_path / "jump.xml"
    source.write_text(JUMPING_PATH)
    native = mujoco.MjModel.from_xml_path(str(source))
    data = mujoco.MjData(native)
    lengths = []
    for _ in range(100):
        mujoco.mj_step(native, data)
        lengths.append(data.ten_length[0])
    steps = np.abs(np.diff(lengths))
    jump_m, jump_t = steps.max(), (int(np.argmax(steps)) + 2) * native.opt.timestep
    assert jump_m > 0.3  # the model's own path jumps, once
    assert np.sort(steps)[-2] < 0.01 * jump_m
    errors = io.StringIO()
    assert main(["convert", str(source), str(tmp_path / "out.xml"), "--quiet", "--tendon-fraction", "0.5"],
                output=io.StringIO(), errors=errors) == 0
    lines = [ln for ln in errors.getvalue().splitlines() if "jumps by" in ln]
    assert len(lines) == 1 and "'m'" in lines[0]
    size = re.search(r"jumps by ([0-9.]+) mm \(([0-9.]+) L_opt\) within one step at t = ([0-9.]+) s", lines[0])
    # the converted model swings (almost) as the native one: the same jump, at the same step (2 ms)
    assert float(size.group(1)) * 1e-3 == pytest.approx(jump_m, rel=0.02)
    assert float(size.group(3)) == pytest.approx(jump_t, abs=1.5 * native.opt.timestep)
    mu = hill_mj.muscle(hill_mj.load(tmp_path / "out.xml", install=False), "m")
    L_opt = mu.length_scale_m * mu.optimal_length_L0
    assert float(size.group(2)) == pytest.approx(float(size.group(1)) * 1e-3 / L_opt, rel=0.05)
    # a smooth model says nothing of the kind
    from hill_mj.models import realistic

    errors = io.StringIO()
    assert main(["convert", str(realistic.path("arms")), str(tmp_path / "arms.xml"), "--quiet"],
                output=io.StringIO(), errors=errors) == 0
    assert "jumps by" not in errors.getvalue()


#: One MuJoCo muscle (100 N) on a held slider whose MTU is 0.3 m long at the initial pose, its lengthrange given.
SLIDER_MUSCLE = """<mujoco><option timestep="0.002" gravity="0 0 0"/><worldbody><body>
  <joint name="j" type="slide" axis="0 0 1" range="-0.5 0.5" armature="1e9"/><geom size="0.01" mass="1"/>
  <site name="s"/></body><site name="o" pos="0 0 0.3"/></worldbody>
  <tendon><spatial name="t"><site site="o"/><site site="s"/></spatial></tendon>
  <actuator><muscle name="m" tendon="t" force="100" lengthrange="{lengthrange}"/></actuator></mujoco>"""


@pytest.mark.parametrize("strain", [0.04, 0.001])
def test_a_slack_length_of_zero_up_to_rounding_gets_the_no_tendon_fallback(strain):
    # lengthrange [0.25, 0.35] m with MuJoCo's default range [0.75, 1.05]: L_opt = 1/3 m and the
    # slack length Lmin - 0.75 L_opt is zero up to rounding (about 1e-16 m). Taken as it is, such an
    # SE (1e20 times stiffer than the fibre) cancels to no force at all; the conversion treats it as no
    # tendon, says so, and the muscle pulls what the native one does (0.92 F0 after 0.4 s at full
    # excitation, held isometric) but for its compliant tendon: with the fallback's slack length
    # (0.5 x the tendon's shortest length, lengthrange[0] = 0.25 m), the SE stretch strain x slack x F/F0 shortens the fibre from MuJoCo's
    # normalised 0.9, so F/F0 = FL(0.9 - strain slack (F/F0) / L_opt), solved here by iteration.
    text = SLIDER_MUSCLE.format(lengthrange="0.25 0.35")
    native = mujoco.MjModel.from_xml_string(text)
    assert abs(mujoco_muscles(native)["m"]["tendon_slack_length_m"]) < 1e-12
    spec = mujoco.MjSpec.from_string(text)
    with pytest.warns(RuntimeWarning, match=r"'m' converted with a fallback: MuJoCo's lengthrange and range leave no tendon"):
        conversion = convert_muscles(spec, tendon_strain=strain, tendon_fraction=0.5)
    assert "tendon_fraction" in conversion.fallbacks["m"]
    m = spec.compile()
    d, dn = mujoco.MjData(m), mujoco.MjData(native)
    with hill_mj.installed():
        for _ in range(200):
            d.ctrl[0] = dn.ctrl[0] = 1.0
            mujoco.mj_step(m, d)
            mujoco.mj_step(native, dn)
    native_F0 = -dn.actuator_force[0] / 100.0
    x_native, L_opt, slack = 0.75 + (0.3 - 0.25) / (1 / 3), 1 / 3, 0.5 * 0.25  # 0.5 x lengthrange[0] (< 0.3 m)
    assert native_F0 == pytest.approx(float(mujoco_force_length(x_native, 0.5, 1.6)), abs=1e-3)
    expected = native_F0
    for _ in range(50):
        expected = float(mujoco_force_length(x_native - strain * slack * expected / L_opt, 0.5, 1.6))
    # within 1e-6 F0 (measured 1.7e-7 at both strains: the activation's last 2e-7 of its rise), below the
    # tendon's share, native_F0 - expected (6.6e-4 F0 at strain 0.001, 0.028 at 0.04): a tolerance of 1e-3 F0
    # passed a conversion with a 100x stiffer tendon at strain 0.001
    assert hill_mj.muscle(m, "m").force_N(d) / 100.0 == pytest.approx(expected, abs=1e-6)
    assert native_F0 - expected > 0.5 * strain  # the tendon's share is visible


@pytest.mark.parametrize("strain", [0.04, 0.001])
def test_a_no_tendon_muscle_pulls_as_the_native_one_where_it_is_shorter_than_the_tendon_fraction(strain):
    # lengthrange [0.1, 0.35] m with MuJoCo's default range: L_opt = 0.25 / 0.3 m and no tendon (slack
    # 0.1 - 0.75 L_opt < 0). The MTU is 0.3 m at the initial pose and is then shortened to 0.12 m, inside
    # the lengthrange, where the native muscle pulls FL(0.75 + 0.02 / L_opt) = 0.59 F0 at full excitation.
    # A slack length of tendon_fraction x 0.3 m (0.15 m, the rule before) left that tendon slack, with no
    # force at all (as MyoSuite's Ps_L2_TP_l, 0 against 0.5 F0 for 180 ms); 0.5 x lengthrange[0] (0.05 m)
    # leaves the fibre 0.07 m, and the force is the native one but for the tendon's stretch, solved here
    # by iteration of F/F0 = FL(x_native - strain slack (F/F0) / L_opt).
    text = SLIDER_MUSCLE.format(lengthrange="0.1 0.35")
    native = mujoco.MjModel.from_xml_string(text)
    assert mujoco_muscles(native)["m"]["tendon_slack_length_m"] < 0
    spec = mujoco.MjSpec.from_string(text)
    with pytest.warns(RuntimeWarning, match=r"'m' converted with a fallback: MuJoCo's lengthrange and range leave no tendon"):
        convert_muscles(spec, tendon_strain=strain, tendon_fraction=0.5)
    m = spec.compile()
    L_opt, slack = 0.25 / 0.3, 0.5 * 0.1
    assert hill_mj.muscle(m, "m").params.Lse0_L0 * 0.3 == pytest.approx(slack, rel=1e-12)
    d, dn = mujoco.MjData(m), mujoco.MjData(native)
    d.qpos[0] = dn.qpos[0] = 0.18  # the MTU 0.12 m long
    with hill_mj.installed():
        hill_mj.relax(m, d)
        for _ in range(300):
            d.ctrl[0] = dn.ctrl[0] = 1.0
            mujoco.mj_step(m, d)
            mujoco.mj_step(native, dn)
    assert dn.actuator_length[0] == pytest.approx(0.12, abs=1e-5)  # held (armature 1e9 kg m^2)
    assert d.actuator_length[0] == pytest.approx(dn.actuator_length[0], abs=1e-7)
    x_native = 0.75 + (dn.actuator_length[0] - 0.1) / L_opt
    native_F0 = -dn.actuator_force[0] / 100.0
    assert native_F0 == pytest.approx(float(mujoco_force_length(x_native, 0.5, 1.6)), abs=1e-4)
    expected = native_F0
    for _ in range(50):
        expected = float(mujoco_force_length(x_native - strain * slack * expected / L_opt, 0.5, 1.6))
    assert hill_mj.muscle(m, "m").force_N(d) / 100.0 == pytest.approx(expected, abs=1e-5)
    assert native_F0 > 0.5


def test_only_takes_one_name_as_a_string():
    """only="biceps" is the muscle biceps, not the letters b, i, c, e, p, s (which are no muscles)."""
    spec = _spec()
    conversion = convert_muscles(spec, only="biceps")
    assert [a.name for a in conversion] == ["biceps"]
    assert [mu.name for mu in hill_mj.muscles(spec.compile())] == ["biceps"]
    with pytest.raises(ModelError, match=r"'deltoid' not a MuJoCo muscle of the model"):
        convert_muscles(_spec(), only="deltoid")


# --- saved models keep full precision ----------------------------------------------------------


def _forces_F0(model, seconds=0.2, seed=3):
    """Every Hill muscle's force / F0 at every step of a run under random excitations."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    mus = hill_mj.muscles(model)
    forces = []
    with hill_mj.installed():
        for i in range(int(round(seconds / model.opt.timestep))):
            if i % 20 == 0:
                data.ctrl[:] = rng.uniform(0.0, 1.0, model.nu)
            mujoco.mj_step(model, data)
            forces.append([mu.force_N(data) / mu.max_force_N for mu in mus])
    return np.array(forces)


def _converted_hand():
    spec = mujoco.MjSpec.from_file(str(Path(hill_mj.models.__file__).parent / "hand.xml"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hill_mj.convert_muscles(spec)
    return spec


def _built_elbow():
    from hill_mj.models import elbow

    return elbow.spec()


@pytest.mark.parametrize("make", [_converted_hand, _built_elbow], ids=["converted hand", "built elbow"])
def test_a_saved_and_reloaded_model_gives_the_same_forces(make, tmp_path):
    # MuJoCo writes 6 significant digits by default: the reloaded models' forces then differ by up to
    # 1.5e-2 F0 (hand) and 8.3e-5 F0 (elbow) within 0.2 s of random excitation. hill_mj.save writes
    # every number in full, and the forces agree to the bit.
    spec = make()
    original = spec.compile()
    hill_mj.save(spec, tmp_path / "saved.xml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reloaded = hill_mj.load(tmp_path / "saved.xml", install=False)
    a, b = _forces_F0(original), _forces_F0(reloaded)
    assert a.shape == b.shape and a.shape[1] >= 2 and np.abs(a).max() > 0.05  # the muscles pull
    assert np.abs(a - b).max() <= 1e-9
    for field in ("actuator_gainprm", "actuator_biasprm", "actuator_dynprm", "numeric_data", "tendon_lengthspring"):
        np.testing.assert_array_equal(getattr(original, field), getattr(reloaded, field))


def test_saved_numbers_are_written_in_their_shortest_exact_form(tmp_path):
    from hill_mj.limbs.convert import to_xml

    spec = mujoco.MjSpec.from_string('<mujoco><worldbody><body name="b"><joint/><geom name="g1" size="0.1" '
                                     'rgba="0.9 0.1 0.2 1"/></body></worldbody></mujoco>')
    spec.geom("g1").size[0] = 1.0 / 3.0
    text = to_xml(spec)
    assert 'rgba="0.9 0.1 0.2 1"' in text  # float32 colours as written, not 0.8999999761581421
    assert f'size="{1.0 / 3.0!r}"' in text  # a double in full: 0.3333333333333333
    assert mujoco.MjSpec.from_string(text).compile().geom_size[0, 0] == 1.0 / 3.0
