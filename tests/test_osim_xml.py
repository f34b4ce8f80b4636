"""hill_mj.limbs.osim_xml: .osim files that strict XML refuses and OpenSim reads (OpenSim 3.x ``A::B`` element
names, a commented-out block that holds a comment), written here; OpenSim's own reading of them is
checked when opensim is installed (marked `opensim`)."""

from __future__ import annotations

import pytest

from hill_mj.engine.model import ModelError
from hill_mj.limbs.osim import from_osim, read_osim
from hill_mj.limbs.osim_xml import OsimXmlError, parse_osim_xml

#: An OpenSim 3.x document (Version 30000, as the osim-rl gait models): a HuntCrossleyForce whose nested
#: class is written by its C++ name, and a commented-out block whose inner comment ends it early.
OPENSIM3 = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
  <Model name="m">
    <BodySet><objects>
      <Body name="ground"><mass>0</mass><mass_center>0 0 0</mass_center><inertia_xx>0</inertia_xx>
        <inertia_yy>0</inertia_yy><inertia_zz>0</inertia_zz><inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz>
        <inertia_yz>0</inertia_yz><Joint /><VisibleObject /><WrapObjectSet><objects /></WrapObjectSet></Body>
      <Body name="b"><mass>1</mass><mass_center>0 0 0</mass_center><inertia_xx>1</inertia_xx>
        <inertia_yy>1</inertia_yy><inertia_zz>1</inertia_zz><inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz>
        <inertia_yz>0</inertia_yz>
        <Joint><CustomJoint name="j"><parent_body>ground</parent_body><location_in_parent>0 0 0</location_in_parent>
          <orientation_in_parent>0 0 0</orientation_in_parent><location>0 0 0</location><orientation>0 0 0</orientation>
          <CoordinateSet><objects><Coordinate name="x"><motion_type>translational</motion_type>
            <default_value>0.3</default_value><range>0 1</range></Coordinate></objects></CoordinateSet>
          <SpatialTransform>
            <TransformAxis name="rotation1"><coordinates /><axis>1 0 0</axis></TransformAxis>
            <TransformAxis name="rotation2"><coordinates /><axis>0 1 0</axis></TransformAxis>
            <TransformAxis name="rotation3"><coordinates /><axis>0 0 1</axis></TransformAxis>
            <TransformAxis name="translation1"><coordinates>x</coordinates><axis>1 0 0</axis>
              <function><LinearFunction><coefficients> 1 0</coefficients></LinearFunction></function></TransformAxis>
            <TransformAxis name="translation2"><coordinates /><axis>0 1 0</axis></TransformAxis>
            <TransformAxis name="translation3"><coordinates /><axis>0 0 1</axis></TransformAxis>
          </SpatialTransform></CustomJoint></Joint>
        <VisibleObject /><WrapObjectSet><objects /></WrapObjectSet></Body>
    </objects></BodySet>
    <ForceSet><objects>
      <Thelen2003Muscle name="th">
        <GeometryPath><PathPointSet><objects>
          <PathPoint name="o"><location>0 0 0</location><body>ground</body></PathPoint>
          <PathPoint name="i"><location>0 0 0</location><body>b</body></PathPoint>
        </objects></PathPointSet></GeometryPath>
        <max_isometric_force>600</max_isometric_force><optimal_fiber_length>0.1</optimal_fiber_length>
        <tendon_slack_length>0.15</tendon_slack_length><Af>0.3</Af>
      </Thelen2003Muscle>
      <HuntCrossleyForce name="contact">
        <isDisabled>false</isDisabled>
        <HuntCrossleyForce::ContactParametersSet name="contact_parameters">
          <objects>
            <HuntCrossleyForce::ContactParameters>
              <geometry></geometry><stiffness>1e7</stiffness><dissipation>0.1</dissipation>
            </HuntCrossleyForce::ContactParameters>
          </objects>
        </HuntCrossleyForce::ContactParametersSet>
      </HuntCrossleyForce>
    </objects></ForceSet>
    <!--
    <!--Markers in the model (a commented-out block: its inner comment ends it).-->
    <MarkerSet><objects /><groups /></MarkerSet>
  </Model>
</OpenSimDocument>
"""


def test_opensim3_names_and_lax_comments_parse():
    root = parse_osim_xml(OPENSIM3.encode())
    force = root.find("Model/ForceSet/objects/HuntCrossleyForce")
    assert force.find("HuntCrossleyForce::ContactParametersSet").get("name") == "contact_parameters"
    assert root.find("Model/MarkerSet") is not None  # after the comment that ends at its first -->


def test_read_osim_reads_an_opensim3_file_that_strict_xml_refuses(tmp_path):
    import xml.etree.ElementTree as ET

    path = tmp_path / "m.osim"
    path.write_text(OPENSIM3)
    with pytest.raises(ET.ParseError):  # what read_osim used to report: "not well-formed (invalid token)"
        ET.parse(path)
    (muscle,), others = read_osim(path)
    assert (muscle.name, muscle.max_force_N, muscle.properties["Af"], others) == ("th", 600.0, 0.3, {})


@pytest.mark.parametrize("text, where", [
    ("<OpenSimDocument><Model name='m'><a></b></Model></OpenSimDocument>", "mismatched tag: line 1, column"),
    ("<OpenSimDocument>\n<Model name='m'>\n<!-- open", "line 3"),
])
def test_what_is_not_xml_for_opensim_either_names_its_line(tmp_path, text, where):
    with pytest.raises(OsimXmlError, match=where):
        parse_osim_xml(text.encode())
    path = tmp_path / "bad.osim"
    path.write_text(text)
    with pytest.raises(ModelError, match=f"bad.osim'.*is not well-formed XML: .*{where}"):
        read_osim(path)


@pytest.mark.opensim
def test_opensim_reads_the_same_file_and_the_same_muscle(tmp_path):
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("error")
    path = tmp_path / "m.osim"
    path.write_text(OPENSIM3)
    model = osim.Model(str(path))
    model.initSystem()
    muscles = model.getMuscles()
    assert [muscles.get(i).getName() for i in range(muscles.getSize())] == ["th"]
    th = osim.Thelen2003Muscle.safeDownCast(muscles.get(0))
    (read,), _ = read_osim(path)
    assert (th.getMaxIsometricForce(), th.get_Af()) == (read.max_force_N, read.properties["Af"])
    assert model.getForceSet().contains("contact")


def test_from_osim_puts_the_muscle_of_an_opensim3_file_on(tmp_path):
    import mujoco

    path = tmp_path / "m.osim"
    path.write_text(OPENSIM3)
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="b")
    body.add_joint(name="q", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0], ref=0.3)
    body.add_geom(size=[0.01, 0.0, 0.0], mass=0.1)
    spec.add_tendon(name="th").wrap_joint("q", 1.0)
    (mapped,) = from_osim(path, spec).mapped
    assert (mapped.name, mapped.curves) == ("th", "thelen2003")
