"""hill_mj.limbs.osim: OpenSim muscles read from .osim files onto MuJoCo models (XML-only tests, then
tests against OpenSim itself, marked `opensim`, when it is installed)."""

from __future__ import annotations

import io
import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.cli import main
from hill_mj.limbs.osim import OSIM_CLASSES, OSIM_DEFAULTS, OSIM_OPTIONAL, from_osim, read_osim

from _opensim import equilibrium

# Three independent sliders, a fixed tendon on each: joint qpos = tendon length (ref = the initial length).
MJCF = """
<mujoco>
  <option timestep="0.001" gravity="0 0 0"/>
  <worldbody>
    {bodies}
  </worldbody>
  <tendon>{tendons}</tendon>
  {actuators}
</mujoco>
"""
BODY = """<body name="b_{n}" pos="0 {y} 0"><joint name="q_{n}" type="slide" axis="1 0 0" ref="{L}" armature="1e9"/>
      <geom size="0.01" mass="0.001"/></body>"""


def mjcf(lengths: dict[str, float], *, tendon_names=None, actuators: str = "") -> str:
    names = tendon_names or {n: n for n in lengths}
    bodies = "\n    ".join(BODY.format(n=n, y=0.1 * i, L=L) for i, (n, L) in enumerate(lengths.items()))
    tendons = "".join(f'<fixed name="{names[n]}"><joint joint="q_{n}" coef="1"/></fixed>' for n in lengths)
    return MJCF.format(bodies=bodies, tendons=tendons, actuators=f"<actuator>{actuators}</actuator>" if actuators else "")


def osim_xml(muscles: str) -> str:
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600"><Model name="m"><ForceSet name="forceset"><objects>{muscles}</objects>
<groups /></ForceSet></Model></OpenSimDocument>"""


HAND = osim_xml("""
<DeGrooteFregly2016Muscle name="dg"><max_isometric_force>800</max_isometric_force>
  <optimal_fiber_length>0.12</optimal_fiber_length><tendon_slack_length>0.15</tendon_slack_length>
  <tendon_strain_at_one_norm_force>0.04</tendon_strain_at_one_norm_force></DeGrooteFregly2016Muscle>
<Thelen2003Muscle name="th"><pennation_angle_at_optimal>0.1</pennation_angle_at_optimal></Thelen2003Muscle>
<Millard2012EquilibriumMuscle name="mi"><TendonForceLengthCurve name="mi_t">
  <strain_at_one_norm_force>0.045</strain_at_one_norm_force><curviness>0.6</curviness>
  <stiffness_at_one_norm_force></stiffness_at_one_norm_force></TendonForceLengthCurve>
  <ActiveForceLengthCurve name="mi_a"><transition_norm_fiber_length>0.6259</transition_norm_fiber_length>
  <shallow_ascending_slope>0.9</shallow_ascending_slope></ActiveForceLengthCurve></Millard2012EquilibriumMuscle>
<RigidTendonMuscle name="rt"/>
<CoordinateActuator name="motor"/>""")


@pytest.fixture
def hand(tmp_path):
    path = tmp_path / "hand.osim"
    path.write_text(HAND)
    return path


# --- reading the XML (no opensim) -------------------------------------------------------------------

def test_read_takes_given_properties_and_opensims_defaults_for_the_rest(hand):
    found, others = read_osim(hand)
    assert [(m.name, m.osim_class) for m in found] == [("dg", "DeGrooteFregly2016Muscle"), ("th", "Thelen2003Muscle"),
                                                       ("mi", "Millard2012EquilibriumMuscle")]
    assert others == {"rt": "RigidTendonMuscle"}  # a muscle of another class; the CoordinateActuator is no muscle
    dg, th, mi = found
    assert (dg.max_force_N, dg.optimal_length_m, dg.tendon_slack_length_m, dg.tendon_strain) == (800, 0.12, 0.15, 0.04)
    assert dg.vmax_Lopt_s == 10.0 and dg.passive_strain == 0.6 and dg.given == {
        "max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "tendon_strain_at_one_norm_force"}
    assert th.pennation_rad == 0.1 and th.tendon_strain == 0.04 and th.passive_strain == 0.6
    assert th.properties["activation_time_constant"] == 0.015 and th.properties["deactivation_time_constant"] == 0.05
    assert mi.tendon_strain == 0.045 and mi.passive_strain == 0.7  # the curve object's property, and its default
    assert mi.properties["deactivation_time_constant"] == 0.04


def test_an_opensim_3_millard_muscle_nests_its_activation_properties(tmp_path):
    # OpenSim 3.x files (opensim-models' gait2392_millard2012muscle.osim) keep minimum_activation and the time
    # constants in a <MuscleFirstOrderActivationDynamicModel>; OpenSim 4 on the muscle itself (read first).
    path = tmp_path / "old.osim"
    path.write_text(osim_xml('<Millard2012EquilibriumMuscle name="gl"><MuscleFirstOrderActivationDynamicModel>'
                             '<minimum_activation>0</minimum_activation><deactivation_time_constant>0.05'
                             '</deactivation_time_constant></MuscleFirstOrderActivationDynamicModel>'
                             '<ActiveForceLengthCurve><minimum_value>0</minimum_value></ActiveForceLengthCurve>'
                             '</Millard2012EquilibriumMuscle>'))
    (gl,), _ = read_osim(path)
    assert (gl.properties["minimum_activation"], gl.properties["deactivation_time_constant"],
            gl.properties["activation_time_constant"]) == (0.0, 0.05, 0.01)
    assert gl.given == {"minimum_activation", "deactivation_time_constant"}  # (minimum_value: set by OpenSim's model)


@pytest.mark.parametrize("text, message", [
    ("<Model>", "not well-formed XML"),
    ("<mujoco/>", "has no <Model>"),
    (osim_xml('<Thelen2003Muscle name="a"><max_isometric_force>lots</max_isometric_force></Thelen2003Muscle>'),
     "property max_isometric_force = 'lots' is not a finite number"),
    (osim_xml('<Thelen2003Muscle name="a"><ignore_tendon_compliance>maybe</ignore_tendon_compliance>'
              '</Thelen2003Muscle>'), "ignore_tendon_compliance = 'maybe' is not true or false"),
    (osim_xml('<Thelen2003Muscle name="a"/><DeGrooteFregly2016Muscle name="a"/>'), "'a' appears twice"),
])
def test_read_refuses_bad_files_naming_what_is_wrong(tmp_path, text, message):
    path = tmp_path / "bad.osim"
    path.write_text(text)
    with pytest.raises(hill_mj.ModelError, match=message):
        read_osim(path)
    with pytest.raises(hill_mj.ModelError, match="cannot read"):
        read_osim(tmp_path / "missing.osim")


def _spec_for_hand(**kw) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_string(mjcf({"dg": 0.29, "th": 0.32, "mi": 0.32}, **kw))


def test_from_osim_maps_every_parameter_and_reports_what_it_cannot(hand):
    spec = _spec_for_hand(tendon_names={"dg": "dg", "th": "th_tendon", "mi": "mi"},
                          actuators='<muscle name="mi_native" tendon="mi" lengthrange="0.25 0.4"/><motor name="m" joint="q_dg"/>')
    with pytest.raises(hill_mj.ModelError, match="'rt': OpenSim class RigidTendonMuscle"):
        from_osim(hand, spec)
    result = from_osim(hand, spec, skip_unmatched=True)
    assert list(result.skipped) == ["rt"] and result.untouched == ["m"]
    assert [(m.name, m.tendon, m.replaced, m.curves) for m in result.mapped] == [
        ("dg", "dg", None, "degroote2016"), ("th", "th_tendon", None, "thelen2003"), ("mi", "mi", "mi_native", "millard2012")]
    model = spec.compile()
    assert [model.actuator(i).name for i in range(model.nu)] == ["mi", "m", "dg", "th"]  # replaced in place
    table = {mu.name: mu for mu in hill_mj.muscles(model)}
    found, _ = read_osim(hand)
    for m in found:
        mu = table[m.name]
        assert mu.curves == {"Thelen2003Muscle": "thelen2003", "Millard2012EquilibriumMuscle": "millard2012",
                             "DeGrooteFregly2016Muscle": "degroote2016"}[m.osim_class]
        c = mu.thelen_curves or mu.degroote_curves or mu.millard_curves
        got = (mu.max_force_N, mu.optimal_length_L0 * mu.length_scale_m, mu.params.Lse0_L0 * mu.length_scale_m,
               c.max_contraction_velocity, *((c.FmaxTendonStrain, c.FmaxMuscleStrain) if mu.thelen_curves else
                                             (c.tendon_strain_at_one_norm_force,
                                              c.passive_fiber_strain_at_one_norm_force)),
               mu.activation.tau_act_s, mu.activation.tau_deact_s)
        want = (m.max_force_N, m.optimal_length_m, m.tendon_slack_length_m, m.vmax_Lopt_s, m.tendon_strain,
                m.passive_strain, m.properties["activation_time_constant"], m.properties["deactivation_time_constant"])
        np.testing.assert_allclose(got, want, rtol=1e-12, err_msg=m.name)
        # the linear tendon passes through (strain at F0, F0): its stiffness is F0 / (strain x slack)
        alpha_N_m = mu.params.alpha_mN_mm2_per_L0 * mu.force_scale_N / mu.length_scale_m
        assert alpha_N_m == pytest.approx(m.max_force_N / (m.tendon_strain * m.tendon_slack_length_m), rel=1e-12)
    notes = {m.name: " | ".join(m.notes) for m in result.mapped}
    assert table["th"].pennation_angle_rad == 0.1 and table["dg"].pennation_angle_rad == 0.0  # Thelen's applied
    assert "pennation" not in notes["th"] and "ignored" not in " ".join(notes.values())  # and not reported as lost
    assert "De Groote's" not in notes["th"] and "De Groote's" not in notes["mi"]
    # every class gets its own tendon curve (OpenSim's): nothing to report of the tendons
    assert [table[n].tendon_curve for n in ("dg", "th", "mi")] == ["degroote2016", "thelen2003", "millard2012"]
    assert "tendon linear" not in " ".join(notes.values())
    assert "minimum_activation 0.01 acts in the curves" in notes["th"] and "minimum_activation 0.01 acts" in notes["mi"]
    assert "pennation" not in notes["dg"]
    # Millard's curve parameters: mapped (the transition length, damping, minimum activation) or reported (a
    # property hill_mj keeps at OpenSim's default; an empty optional property is OpenSim's default, not reported)
    mi = table["mi"].millard_curves
    assert (mi.transition_norm_fiber_length, mi.fiber_damping, mi.minimum_activation) == (0.6259, 0.1, 0.01)
    assert "ActiveForceLengthCurve/shallow_ascending_slope = 0.9 not carried over" in notes["mi"]
    assert "TendonForceLengthCurve/curviness = 0.6 not carried over (hill_mj's millard2012 curves keep OpenSim's fitted" \
        in notes["mi"]
    assert "stiffness_at_one_norm_force" not in notes["mi"] and "transition" not in notes["mi"]


def test_a_thelen_muscles_pennation_is_applied_and_a_tighter_angle_bound_is_reported(tmp_path):
    """Thelen's pennation_angle_at_optimal lands in the muscle (thelen2003: gainprm[2]); its
    maximum_pennation_angle, OpenSim's default acos(0.1) being hill_mj's bound, is reported only where it
    differs."""
    path = tmp_path / "th.osim"
    path.write_text(osim_xml('<Thelen2003Muscle name="th"><pennation_angle_at_optimal>0.44</pennation_angle_at_optimal>'
                             '</Thelen2003Muscle><Thelen2003Muscle name="tb"><pennation_angle_at_optimal>0.3'
                             '</pennation_angle_at_optimal><maximum_pennation_angle>1.2</maximum_pennation_angle>'
                             '</Thelen2003Muscle>'))
    spec = mujoco.MjSpec.from_string(mjcf({"th": 0.32, "tb": 0.32}))
    result = from_osim(path, spec)
    model = spec.compile()
    notes = {m.name: " | ".join(m.notes) for m in result.mapped}
    for name, angle in (("th", 0.44), ("tb", 0.3)):
        mu = hill_mj.muscle(model, name)
        assert mu.curves == "thelen2003" and mu.pennation_angle_rad == angle
        assert model.actuator_gainprm[mu.actuator, 2] == angle
    assert "pennation" not in notes["th"]
    assert "maximum_pennation_angle 1.2 rad not carried over: hill_mj bounds the angle at acos(0.1)" in notes["tb"]


def test_from_osim_refuses_before_changing_the_spec(hand):
    spec = _spec_for_hand(tendon_names={"dg": "dg", "th": "elsewhere", "mi": "mi"})
    before = spec.to_xml()
    with pytest.raises(hill_mj.ModelError, match="'th'.*no MuJoCo tendon named 'th' or 'th_tendon'"):
        from_osim(hand, spec)
    assert spec.to_xml() == before


def test_from_osim_keyframes_keep_ctrl_and_get_the_new_act(hand):
    spec = _spec_for_hand(actuators='<muscle name="mi" tendon="mi" lengthrange="0.25 0.4"/>')
    spec.add_key(name="k", qpos=[0.29, 0.32, 0.32], ctrl=[0.5])
    result = from_osim(hand, spec, skip_unmatched=True)
    model = spec.compile()
    assert len(result.mapped) == 3
    np.testing.assert_array_equal(model.key_ctrl[0], [0.5, 0.0, 0.0])  # the added muscles' excitations 0
    assert model.key_act.shape == (1, model.na)


def test_a_keyframe_of_a_de_groote_muscle_holds_its_tendon_stress_in_the_force_slot(hand):
    """The rebuilt keyframe act of a muscle with De Groote's tendon (from_osim's default) is its rest in the
    keyframe's pose (equilibrate at activation 0): the force slot z holds P_T at its CE state, and from the
    keyframe MuJoCo applies that force with the fibre still."""
    spec = _spec_for_hand()
    spec.add_key(name="k", qpos=[0.31, 0.32, 0.32])
    from_osim(hand, spec, skip_unmatched=True)
    model = spec.compile()
    mu = hill_mj.muscle(model, "dg")
    assert mu.tendon_curve == "degroote2016" and mu.force_adr >= 0
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    mujoco.mj_fwdPosition(model, d)
    z = float(d.act[mu.force_adr])
    assert z == pytest.approx(mu.tendon_stress(mu.length(d) - mu.length_ref_L0 + d.act[mu.ce_adr]), rel=1e-12)
    assert z > 1e-3 * mu.params.P0_mN_mm2  # the passive fibre pulls
    with hill_mj.installed():
        mujoco.mj_forward(model, d)
    assert abs(d.act_dot[mu.ce_adr]) < 1e-9 and mu.force(d) == pytest.approx(z, rel=1e-9)


def test_no_activation_dynamics_and_a_rigid_tendon_are_mapped_or_reported(tmp_path):
    path = tmp_path / "flags.osim"
    path.write_text(osim_xml('<DeGrooteFregly2016Muscle name="dg"><ignore_activation_dynamics>true'
                             '</ignore_activation_dynamics><ignore_tendon_compliance>true</ignore_tendon_compliance>'
                             '</DeGrooteFregly2016Muscle>'))
    spec = mujoco.MjSpec.from_string(mjcf({"dg": 0.32}))
    (mapped,) = from_osim(path, spec).mapped
    mu = hill_mj.muscle(spec.compile(), "dg")
    assert mu.activation is None and mu.activation_update == "excitation"  # A = u, as OpenSim without dynamics
    assert mu.tendon_curve == "rigid" and mu.force_adr >= 0  # OpenSim's rigid tendon, the force slot
    assert not any("ignore_tendon_compliance" in n or "rigid" in n for n in mapped.notes)  # mapped, not a note
    assert not any("activation_dynamics_smoothing" in n for n in mapped.notes)  # no dynamics to smooth
    spec = mujoco.MjSpec.from_string(mjcf({"dg": 0.32}))  # linear_tendon keeps the line, and says it was rigid
    (mapped,) = from_osim(path, spec, linear_tendon=True).mapped
    assert hill_mj.muscle(spec.compile(), "dg").tendon_curve == "linear"
    assert any("rigid: ignore_tendon_compliance" in n for n in mapped.notes)


def test_a_rigid_thelen_muscle_is_mapped_and_says_opensim_has_none(tmp_path):
    path = tmp_path / "thelen.osim"
    path.write_text(osim_xml('<Thelen2003Muscle name="th"><ignore_tendon_compliance>true</ignore_tendon_compliance>'
                             '</Thelen2003Muscle>'))
    spec = mujoco.MjSpec.from_string(mjcf({"th": 0.32}))
    (mapped,) = from_osim(path, spec).mapped
    assert hill_mj.muscle(spec.compile(), "th").tendon_curve == "rigid"
    assert any("Thelen2003Muscle does not implement" in n for n in mapped.notes)


def test_a_muscle_slack_at_the_initial_pose_is_put_on_in_its_slack_state(hand):
    short = mjcf({"dg": 0.14, "th": 0.32, "mi": 0.32})  # dg's tendon shorter than its slack length 0.15 m
    spec = mujoco.MjSpec.from_string(short)
    result = from_osim(hand, spec, skip_unmatched=True)
    assert set(result.skipped) == {"rt"} and [m.name for m in result.mapped] == ["dg", "th", "mi"]
    m = spec.compile()
    d = mujoco.MjData(m)
    with hill_mj.installed():
        mujoco.mj_forward(m, d)
    assert hill_mj.muscle(m, "dg").force_N(d) == 0.0  # slack: no force (tests/test_slack.py: then stretched)


def test_a_muscle_attach_muscle_refuses_is_named_or_skipped(tmp_path):
    path = tmp_path / "one.osim"  # at F0 the tendon stretches 0.04 x 0.15 m = 6 mm, more than the 5 mm of fibre
    path.write_text(osim_xml('<DeGrooteFregly2016Muscle name="dg"><tendon_slack_length>0.15</tendon_slack_length>'
                             '<optimal_fiber_length>0.005</optimal_fiber_length>'
                             '<tendon_strain_at_one_norm_force>0.04</tendon_strain_at_one_norm_force>'
                             '</DeGrooteFregly2016Muscle>'))
    spec = mujoco.MjSpec.from_string(mjcf({"dg": 0.155}, actuators='<motor name="dg" tendon="dg"/>'))
    with pytest.raises(hill_mj.ModelError, match="OpenSim muscle 'dg' cannot be put on tendon 'dg'.*stretch"):
        from_osim(path, spec)
    result = from_osim(path, spec, skip_unmatched=True)
    assert list(result.skipped) == ["dg"] and not result.mapped
    assert spec.compile().actuator("dg").dyntype == mujoco.mjtDyn.mjDYN_NONE  # the motor as it was (a Hill muscle: user)


def test_reading_and_mapping_need_no_opensim(hand, tmp_path):
    """The core never imports opensim: with it made unimportable, read_osim and from_osim still work."""
    import subprocess
    import sys

    code = ("import sys; sys.modules['opensim'] = None\n"
            "import mujoco, hill_mj\n"
            f"spec = mujoco.MjSpec.from_string({mjcf({'dg': 0.29, 'th': 0.32, 'mi': 0.32})!r})\n"
            f"r = hill_mj.from_osim({str(hand)!r}, spec, skip_unmatched=True)\n"
            "print(len(r.mapped))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["3"]


# --- the command line -------------------------------------------------------------------------------

def _run(args):
    out, err = io.StringIO(), io.StringIO()
    code = main([str(a) for a in args], output=out, errors=err)
    return code, out.getvalue(), err.getvalue()


def test_cli_from_osim(tmp_path, hand):
    xml = tmp_path / "body.xml"
    xml.write_text(mjcf({"dg": 0.29, "th": 0.32, "mi": 0.32}))
    target = tmp_path / "out.xml"
    code, out, err = _run(["from-osim", hand, xml, target])
    assert code == 2 and "'rt'" in err and "--skip-unmatched" in err and not target.exists()
    code, out, err = _run(["from-osim", hand, xml, target, "--skip-unmatched"])
    assert code == 0, err
    lines = out.splitlines()
    assert sum(line.lstrip().startswith(("dg ", "th ", "mi ", "rt ")) for line in lines) == 4
    assert "skipped" in out
    dg = next(line for line in lines if line.lstrip().startswith("dg "))
    assert "F0 800 N, L_opt 0.12 m, slack 0.15 m, vmax 10 L_opt/s, tau 15/60 ms (De Groote's law, smoothing 0.1)" in dg
    # (the file's and the defaults)
    th = next(line for line in lines if line.lstrip().startswith("th "))
    assert "Thelen2003Muscle -> thelen2003 on tendon 'th'" in th and "-> degroote2016 on tendon 'dg'" in dg
    assert "pennation 0.1 rad;" in th and "ignored" not in out  # every muscle keeps its pennation, Thelen's too
    tendons = {mu.name: mu.tendon_curve for mu in hill_mj.muscles(hill_mj.load(target, install=False))}
    assert tendons == {"dg": "degroote2016", "th": "thelen2003", "mi": "millard2012"}  # each class its own tendon
    mi = next(line for line in lines if line.lstrip().startswith("mi "))
    assert "Millard2012EquilibriumMuscle -> millard2012 on tendon 'mi'" in mi
    assert "ActiveForceLengthCurve/shallow_ascending_slope = 0.9 not carried over" in mi
    code, out, err = _run(["from-osim", hand, xml, tmp_path / "linear.xml", "--skip-unmatched", "--linear-tendon"])
    assert code == 0, err
    assert {mu.tendon_curve for mu in hill_mj.muscles(hill_mj.load(tmp_path / "linear.xml", install=False))} == {"linear"}
    assert "tendon linear" in next(line for line in out.splitlines() if line.lstrip().startswith("dg "))
    code, out, err = _run(["from-osim", hand, xml, tmp_path / "quiet.xml", "--skip-unmatched", "--quiet"])
    assert code == 0 and out == "" and (tmp_path / "quiet.xml").exists()
    code, out, err = _run(["from-osim", hand, xml, xml])  # never over an input
    assert code == 2 and err.count("\n") == 1
    code, out, err = _run(["from-osim", tmp_path / "none.osim", xml, tmp_path / "o2.xml"])
    assert code == 2 and "cannot read" in err and err.count("\n") == 1


# --- against OpenSim itself ---------------------------------------------------------------------------

def _opensim(osim):
    osim.Logger.removeFileSink()  # OpenSim would write opensim.log into the working directory
    osim.Logger.setLevelString("warn")
    return osim


def _slider_model(osim, muscles):
    """An OpenSim model with one body per muscle on a slider from the ground; the muscle runs from
    the ground to the body, so its length is the slider's coordinate."""
    model = osim.Model()
    for i, (muscle, length) in enumerate(muscles):
        name = muscle.getName()
        body = osim.Body(f"b_{name}", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
        model.addBody(body)
        joint = osim.SliderJoint(f"q_{name}", model.getGround(), osim.Vec3(0, 0.1 * i, 0), osim.Vec3(0), body,
                                 osim.Vec3(0), osim.Vec3(0))
        joint.upd_coordinates(0).set_default_value(length)
        model.addJoint(joint)
        muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0, 0.1 * i, 0))
        muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
        model.addForce(muscle)
    model.finalizeConnections()
    return model


def _three(osim):
    dg = osim.DeGrooteFregly2016Muscle()
    dg.setName("dg")
    for setter, value in [("max_isometric_force", 800.0), ("optimal_fiber_length", 0.12), ("tendon_slack_length", 0.15),
                          ("max_contraction_velocity", 8.0), ("activation_time_constant", 0.02),
                          ("deactivation_time_constant", 0.07), ("tendon_strain_at_one_norm_force", 0.04),
                          ("passive_fiber_strain_at_one_norm_force", 0.5), ("active_force_width_scale", 1.2),
                          ("fiber_damping", 0.01)]:
        getattr(dg, f"set_{setter}")(value)
    th = osim.Thelen2003Muscle("th", 600.0, 0.09, 0.2, 0.1)
    for setter, value in [("max_contraction_velocity", 9.0), ("activation_time_constant", 0.012),
                          ("deactivation_time_constant", 0.045), ("FmaxTendonStrain", 0.035),
                          ("FmaxMuscleStrain", 0.55), ("KshapeActive", 0.5), ("KshapePassive", 4.5), ("Af", 0.3),
                          ("Flen", 1.6), ("fv_linear_extrap_threshold", 0.9), ("minimum_activation", 0.02)]:
        getattr(th, f"set_{setter}")(value)
    th.setMinControl(0.02)  # OpenSim: min_control at least minimum_activation
    mi = osim.Millard2012EquilibriumMuscle("mi", 1200.0, 0.11, 0.18, 0.0)
    for setter, value in [("max_contraction_velocity", 11.0), ("activation_time_constant", 0.011),
                          ("deactivation_time_constant", 0.042)]:
        getattr(mi, f"set_{setter}")(value)
    mi.upd_TendonForceLengthCurve().set_strain_at_one_norm_force(0.045)
    mi.upd_FiberForceLengthCurve().set_strain_at_one_norm_force(0.65)
    return [(dg, 0.27), (th, 0.29), (mi, 0.29)]


@pytest.mark.opensim
def test_the_defaults_are_opensims():
    osim = _opensim(pytest.importorskip("opensim"))
    for cls in OSIM_CLASSES:
        m = getattr(osim, cls)()
        for prop, default in OSIM_DEFAULTS[cls].items():
            if "/" in prop:
                curve, leaf = prop.split("/")
                value = getattr(getattr(m, f"get_{curve}")(), f"get_{leaf}")()
            else:
                value = getattr(m, f"get_{prop}")()
            assert value == default, (cls, prop)
        for prop in OSIM_OPTIONAL.get(cls, ()):  # optional properties OpenSim fits itself: empty by default
            curve, leaf = prop.split("/")
            assert getattr(m, f"get_{curve}")().getPropertyByName(leaf).size() == 0, (cls, prop)


@pytest.mark.opensim
def test_every_parameter_of_an_opensim_written_model_lands_in_the_hill_muscle(tmp_path):
    osim = _opensim(pytest.importorskip("opensim"))
    muscles = _three(osim)
    path = tmp_path / "three.osim"
    model = _slider_model(osim, muscles)  # owns the muscles: keep it alive while they are read
    model.printToXML(str(path))
    spec = mujoco.MjSpec.from_string(mjcf({m.getName(): L for m, L in muscles}))
    result = from_osim(path, spec)
    assert not result.skipped and len(result.mapped) == 3
    table = {mu.name: mu for mu in hill_mj.muscles(spec.compile())}
    strains = {"dg": (0.04, 0.5), "th": (0.035, 0.55), "mi": (0.045, 0.65)}
    for m, _ in muscles:
        mu = table[m.getName()]
        c = mu.thelen_curves or mu.degroote_curves or mu.millard_curves
        got = (mu.max_force_N, mu.optimal_length_L0 * mu.length_scale_m, mu.params.Lse0_L0 * mu.length_scale_m,
               c.max_contraction_velocity, mu.activation.tau_act_s, mu.activation.tau_deact_s,
               *((c.FmaxTendonStrain, c.FmaxMuscleStrain) if mu.thelen_curves else
                 (c.tendon_strain_at_one_norm_force, c.passive_fiber_strain_at_one_norm_force)),
               mu.pennation_angle_rad)
        want = (m.getMaxIsometricForce(), m.getOptimalFiberLength(), m.getTendonSlackLength(),
                m.getMaxContractionVelocity(), m.get_activation_time_constant(), m.get_deactivation_time_constant(),
                *strains[m.getName()],
                m.getPennationAngleAtOptimalFiberLength())
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0, err_msg=m.getName())
    dg = table["dg"].degroote_curves
    assert (dg.active_force_width_scale, dg.fiber_damping) == (1.2, 0.01)
    assert table["mi"].millard_curves.fiber_damping == 0.1  # Millard's own damping
    th, osim_th = table["th"].thelen_curves, muscles[1][0]
    assert (th.KshapeActive, th.KshapePassive, th.Af, th.Flen, th.fv_linear_extrap_threshold, th.minimum_activation) == (
        osim_th.get_KshapeActive(), osim_th.get_KshapePassive(), osim_th.get_Af(), osim_th.get_Flen(),
        osim_th.get_fv_linear_extrap_threshold(), osim_th.get_minimum_activation())
    assert table["th"].params.a_mN_mm2 / table["th"].params.P0_mN_mm2 == pytest.approx(th.Af, rel=1e-12)
    notes = {m.name: m.notes for m in result.mapped}
    assert table["th"].pennation_angle_rad == 0.1  # applied (thelen2003: the angle in gainprm[2]), so not a note
    assert not any("pennation" in n for n in notes["th"])


#: MTU lengths of the isometric comparison, m, for the DeGroote muscle (L_opt 0.12 m, slack 0.15 m):
#: fibres near 0.8, 1.0 and 1.2 L_opt.
ISOMETRIC_LENGTHS_M = (0.252, 0.276, 0.300)


#: With De Groote's tendon curve (from_osim's default for this class) hill_mj's equilibrium is OpenSim's:
#: the same balance solved on both sides (measured: forces within 7.2e-11 F0 and fibre lengths within 4.1e-12
#: L_opt at activations 1, 0.5, 0.2; pennated at 0.2-0.5 rad, forces within 6.5e-11 F0).
SAME_TENDON_F0, SAME_TENDON_LOPT = 1e-8, 1e-9


@pytest.mark.opensim
@pytest.mark.parametrize("tendon", ["linear", "degroote2016"])
@pytest.mark.parametrize("activation", [1.0, 0.5, 0.2])
def test_isometric_force_equals_opensims_equilibrium_for_the_degroote_muscle(tmp_path, activation, tendon):
    """The muscle's equilibrium tendon force (hill_mj.equilibrate) matches OpenSim's (equilibrateMuscles,
    getTendonForce): with De Groote's tendon (``tendon_curve="degroote2016"``, from_osim's default) within
    SAME_TENDON_F0 and its fibre length within SAME_TENDON_LOPT. With the linear tendon (linear_tendon=True),
    within 1 % F0 and 0.02 L_opt: the tendons differ (hill_mj's linear, through OpenSim's (e_T, F0); De
    Groote's exponential, with a toe): at F0 they stretch alike, below it hill_mj's stretches less, so its
    fibre is longer. Measured: force differences -0.11 to +0.26 % F0 at full activation, +0.06 to +0.61 % F0
    at 0.5 and 0.2; fibre lengths within 0.003 L_opt at full activation, 0.010 L_opt at 0.5 and 0.2."""
    osim = _opensim(pytest.importorskip("opensim"))
    muscle, _ = _three(osim)[0]
    F0, L_opt = muscle.getMaxIsometricForce(), muscle.getOptimalFiberLength()
    muscle.set_fiber_damping(0.0)  # a static pose: no velocity, so no damping either way
    forces, fibres = [], []
    for L in ISOMETRIC_LENGTHS_M:
        path = tmp_path / "dg.osim"
        model = _slider_model(osim, [(muscle.clone(), L)])
        model.printToXML(str(path))
        state, m = equilibrium(model, osim.DeGrooteFregly2016Muscle, activation)

        spec = mujoco.MjSpec.from_string(mjcf({"dg": L}))
        from_osim(path, spec, linear_tendon=tendon == "linear")
        mj = spec.compile()
        d = mujoco.MjData(mj)
        d.ctrl[:] = activation
        hill_mj.equilibrate(mj, d, activation=activation)
        with hill_mj.installed():
            mujoco.mj_forward(mj, d)  # the actuator force of the equilibrium state
        mu = hill_mj.muscle(mj, "dg")
        assert mu.tendon_curve == tendon
        forces.append((mu.force(d) * mu.force_scale_N - m.getTendonForce(state)) / F0)
        fibres.append(mu.ce_length(d) * mu.length_scale_m / L_opt - m.getNormalizedFiberLength(state))
    bounds = (0.01, 0.02) if tendon == "linear" else (SAME_TENDON_F0, SAME_TENDON_LOPT)
    assert np.all(np.abs(forces) < bounds[0]), forces
    assert np.all(np.abs(fibres) < bounds[1]), fibres


#: A Millard muscle (the millard2012 family, Millard's tendon: from_osim's defaults) against OpenSim's own
#: isometric equilibrium (equilibrateMuscles, getTendonForce) at fibres near 0.8, 1.0 and 1.2 L_opt,
#: activations 1, 0.5 and 0.2, pennation 0 and 0.3 rad, in OpenSim's damped (its default, fiber_damping 0.1)
#: and undamped models: the same curves and balance on both sides. Measured: within 5.1e-9 F0 (OpenSim's
#: equilibrium solve stops at its own tolerance; with De Groote's curves in their place, before the
#: millard2012 family, this gap was -2.7 to +2.0 % F0), the fibre lengths within 4.7e-10 L_opt.
MILLARD_EQUILIBRIUM_F0, MILLARD_EQUILIBRIUM_LOPT = 1e-6, 1e-6


@pytest.mark.opensim
@pytest.mark.parametrize("damping", [0.1, 0.0], ids=["damped", "undamped"])
@pytest.mark.parametrize("pennation", [0.0, 0.3])
def test_a_millard_muscles_equilibrium_is_opensims(tmp_path, pennation, damping):
    osim = _opensim(pytest.importorskip("opensim"))
    muscle, _ = _three(osim)[2]
    muscle.set_pennation_angle_at_optimal(pennation)
    muscle.set_fiber_damping(damping)
    F0, L_opt, slack = muscle.getMaxIsometricForce(), muscle.getOptimalFiberLength(), muscle.getTendonSlackLength()
    h = L_opt * math.sin(pennation)
    forces, fibres = [], []
    for activation in (1.0, 0.5, 0.2):
        for fibre in (0.8, 1.0, 1.2):
            L = 1.03 * slack + math.sqrt((fibre * L_opt) ** 2 - h**2)
            path = tmp_path / "mi.osim"
            model = _slider_model(osim, [(muscle.clone(), L)])
            model.printToXML(str(path))
            state, m = equilibrium(model, osim.Millard2012EquilibriumMuscle, activation)
            spec = mujoco.MjSpec.from_string(mjcf({"mi": L}))
            result = from_osim(path, spec)
            mj = spec.compile()
            d = mujoco.MjData(mj)
            d.ctrl[:] = activation
            hill_mj.equilibrate(mj, d, activation=activation)
            with hill_mj.installed():
                mujoco.mj_forward(mj, d)
            mu = hill_mj.muscle(mj, "mi")
            assert (mu.curves, mu.tendon_curve, mu.pennation_angle_rad) == ("millard2012", "millard2012", pennation)
            assert mu.millard_curves.fiber_damping == damping and not result.mapped[0].notes[1:]  # nothing lost
            forces.append((mu.force(d) * mu.force_scale_N - m.getTendonForce(state)) / F0)
            fibres.append(mu.fibre_length(d) * mu.length_scale_m / L_opt - m.getNormalizedFiberLength(state))
    assert np.all(np.abs(forces) < MILLARD_EQUILIBRIUM_F0), forces
    assert np.all(np.abs(fibres) < MILLARD_EQUILIBRIUM_LOPT), fibres


#: Pennated DeGroote muscles against OpenSim's equilibrium: the hill_mj muscle's tendon force within
#: PENNATED_FORCE_TOL F0, its fibre length within PENNATED_FIBRE_TOL L_opt and its pennation angle within
#: PENNATED_ANGLE_TOL rad of OpenSim's, at fibres near 0.8, 1.0 and 1.2 L_opt and activations 1 and 0.5.
#: What limits the agreement is the tendon: hill_mj's is linear through OpenSim's (e_T, F0), De Groote's
#: exponential with a toe, so below F0 hill_mj's stretches less and its fibre is longer, on a different
#: point of the force-length curve (the geometry itself agrees to rounding where the fibre lengths are
#: the same: test_pennation.py), and the fibre's angle follows its length. Measured at 0.2, 0.35 and 0.5 rad:
#: force -0.15 to +0.66 % F0, fibre +0.0003 to +0.0100 L_opt, angle within 0.0032, 0.0056, 0.0078 rad.
PENNATED_FORCE_TOL, PENNATED_FIBRE_TOL, PENNATED_ANGLE_TOL = 0.01, 0.02, 0.01


@pytest.mark.opensim
@pytest.mark.parametrize("tendon", ["linear", "degroote2016"])
@pytest.mark.parametrize("pennation", [0.2, 0.35, 0.5])
def test_a_pennated_degroote_muscles_equilibrium_is_opensims(tmp_path, pennation, tendon):
    """(PENNATED_*_TOL with the linear tendon; with De Groote's, SAME_TENDON_F0 and SAME_TENDON_LOPT, the angle
    within SAME_TENDON_LOPT rad.)"""
    osim = _opensim(pytest.importorskip("opensim"))
    muscle, _ = _three(osim)[0]
    muscle.set_fiber_damping(0.0)  # a static pose
    muscle.set_pennation_angle_at_optimal(pennation)
    F0, L_opt, slack = muscle.getMaxIsometricForce(), muscle.getOptimalFiberLength(), muscle.getTendonSlackLength()
    h = L_opt * math.sin(pennation)
    gaps = []
    for fibre in (0.8, 1.0, 1.2):
        L = 1.02 * slack + math.sqrt((fibre * L_opt) ** 2 - h**2)  # the fibre near `fibre` L_opt
        path = tmp_path / "dg.osim"
        model = _slider_model(osim, [(muscle.clone(), L)])
        model.printToXML(str(path))
        spec = mujoco.MjSpec.from_string(mjcf({"dg": L}))
        result = from_osim(path, spec, linear_tendon=tendon == "linear")
        mj = spec.compile()
        mu = hill_mj.muscle(mj, "dg")
        assert mu.tendon_curve == tendon
        assert mu.pennation_angle_rad == pennation and "bounded at acos(0.1)" in " ".join(result.mapped[0].notes)
        for activation in (1.0, 0.5):
            state, m = equilibrium(model, osim.DeGrooteFregly2016Muscle, activation)
            d = mujoco.MjData(mj)
            d.ctrl[:] = activation
            hill_mj.equilibrate(mj, d, activation=activation)
            mujoco.mj_forward(mj, d)
            gaps.append(((mu.force(d) * mu.force_scale_N - m.getTendonForce(state)) / F0,
                         mu.fibre_length_m(d) / L_opt - m.getNormalizedFiberLength(state),
                         mu.pennation_rad(d) - m.getPennationAngle(state)))
            # each side's own geometry: h = l_M sin(alpha) on both
            assert m.getFiberLength(state) * math.sin(m.getPennationAngle(state)) == pytest.approx(h, rel=1e-9)
            assert mu.fibre_length_m(d) * math.sin(mu.pennation_rad(d)) == pytest.approx(h, rel=1e-9)
    force, fibre, angle = np.array(gaps).T
    tols = ((PENNATED_FORCE_TOL, PENNATED_FIBRE_TOL, PENNATED_ANGLE_TOL) if tendon == "linear"
            else (SAME_TENDON_F0, SAME_TENDON_LOPT, SAME_TENDON_LOPT))
    assert np.all(np.abs(force) < tols[0]), force
    assert np.all(np.abs(fibre) < tols[1]), fibre
    assert np.all(np.abs(angle) < tols[2]), angle
