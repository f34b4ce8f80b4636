"""hill_mj.read_osim on the forms the field's .osim files take (found reading opensim-org/opensim-models):
default objects, empty properties, muscles outside the ForceSet, muscles switched off, other muscle
classes. Each file is written here; what OpenSim itself makes of it is checked when opensim is installed
(marked `opensim`, in a subprocess: OpenSim keeps a file's default objects for the rest of the process)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import hill_mj
from hill_mj.limbs.osim import OSIM_DEFAULTS, from_osim, read_osim

#: A body on a slider (OpenSim 4 format), so that OpenSim can load the files with muscle paths.
BODY = """<BodySet name="bodyset"><objects><Body name="b"><mass>1</mass><mass_center>0 0 0</mass_center>
<inertia>1 1 1 0 0 0</inertia></Body></objects></BodySet>
<JointSet name="jointset"><objects><SliderJoint name="j"><socket_parent_frame>/ground</socket_parent_frame>
<socket_child_frame>/bodyset/b</socket_child_frame><coordinates><Coordinate name="x"><default_value>0.3</default_value>
</Coordinate></coordinates></SliderJoint></objects></JointSet>"""
PATH = """<GeometryPath name="geometrypath"><PathPointSet><objects><PathPoint name="p1">
<socket_parent_frame>/ground</socket_parent_frame><location>0 0 0</location></PathPoint><PathPoint name="p2">
<socket_parent_frame>/bodyset/b</socket_parent_frame><location>0 0 0</location></PathPoint></objects></PathPointSet>
</GeometryPath>"""


def document(forces: str, *, defaults: str = "", components: str = "", probes: str = "") -> str:
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><Model name="m">{f"<defaults>{defaults}</defaults>" if defaults else ""}{BODY}
<ForceSet name="forceset"><objects>{forces}</objects><groups /></ForceSet>
{f"<components>{components}</components>" if components else ""}
{f"<ProbeSet name='probeset'><objects>{probes}</objects></ProbeSet>" if probes else ""}</Model></OpenSimDocument>"""


def muscle(cls: str, name: str, body: str = "") -> str:
    return f'<{cls} name="{name}">{PATH}{body}</{cls}>'


#: Default objects (OpenSim 3 files, e.g. gait models of that era, carry a <defaults> block): their
#: properties are the defaults of their class in that file; a muscle's own values still win.
DEFAULTS = document(
    muscle("Thelen2003Muscle", "plain") + muscle("Thelen2003Muscle", "own", "<Af>0.2</Af>")
    + muscle("Millard2012EquilibriumMuscle", "mi"),
    defaults='<Thelen2003Muscle name="default"><Af>0.3</Af><FmaxTendonStrain>0.033</FmaxTendonStrain>'
             '<max_isometric_force>777</max_isometric_force></Thelen2003Muscle>'
             '<Millard2012EquilibriumMuscle name="default"><TendonForceLengthCurve name="default">'
             '<strain_at_one_norm_force>0.06</strain_at_one_norm_force></TendonForceLengthCurve>'
             '</Millard2012EquilibriumMuscle>')

#: Empty properties (Millard's curves in OpenSim's own example files have <curviness></curviness>):
#: OpenSim ignores them with a warning, so they mean the default.
EMPTY = document(muscle("Thelen2003Muscle", "th", "<Af></Af><KshapeActive> </KshapeActive>")
                 + muscle("Millard2012EquilibriumMuscle", "mi", "<TendonForceLengthCurve name='t'>"
                          "<strain_at_one_norm_force></strain_at_one_norm_force></TendonForceLengthCurve>"))

#: A muscle in the model's components (OpenSim 4's Model::addComponent writes it there): it pulls in the
#: model like one in the ForceSet; and one in a component's own components. A metabolics probe (its class
#: names "Muscle") is no muscle.
COMPONENTS = document(muscle("DeGrooteFregly2016Muscle", "in_forceset"),
                      components=muscle("Thelen2003Muscle", "in_components", "<Af>0.3</Af>")
                      + '<PhysicalOffsetFrame name="holder"><socket_parent>/ground</socket_parent><components>'
                      + muscle("Thelen2003Muscle", "nested") + '</components></PhysicalOffsetFrame>',
                      probes='<Umberger2010MuscleMetabolicsProbe name="metabolics"/>')

#: Muscle classes hill_mj does not map (OpenSim 4.6 still reads them); a muscle switched off.
OTHERS = document(muscle("Schutte1993Muscle_Deprecated", "schutte") + muscle("Delp1990Muscle_Deprecated", "delp")
                  + muscle("RigidTendonMuscle", "rigid") + muscle("Thelen2003Muscle", "off",
                                                                  "<appliesForce>false</appliesForce>"),
                  components=muscle("RigidTendonMuscle", "rigid_component"))


@pytest.fixture
def write(tmp_path):
    def _write(text: str, name: str = "m.osim"):
        path = tmp_path / name
        path.write_text(text)
        return path
    return _write


def test_default_objects_give_the_defaults_of_their_class(write):
    found, _ = read_osim(write(DEFAULTS))
    plain, own, mi = found
    assert [m.name for m in found] == ["plain", "own", "mi"]  # the default objects are no muscles
    assert (plain.properties["Af"], plain.tendon_strain, plain.max_force_N) == (0.3, 0.033, 777.0)
    assert {"Af", "FmaxTendonStrain", "max_isometric_force"} <= plain.given  # set by the file, not OpenSim's class
    assert (own.properties["Af"], own.tendon_strain) == (0.2, 0.033)  # its own value wins
    assert mi.tendon_strain == 0.06 and mi.passive_strain == 0.7  # a curve object's property, and the class default


def test_an_empty_property_means_the_default(write):
    (th, mi), _ = read_osim(write(EMPTY))
    th_defaults = OSIM_DEFAULTS["Thelen2003Muscle"]
    assert (th.properties["Af"], th.properties["KshapeActive"]) == (th_defaults["Af"], th_defaults["KshapeActive"])
    assert not {"Af", "KshapeActive"} & th.given
    assert mi.tendon_strain == OSIM_DEFAULTS["Millard2012EquilibriumMuscle"][
        "TendonForceLengthCurve/strain_at_one_norm_force"]


def test_muscles_outside_the_forceset_are_read_and_probes_are_not_muscles(write):
    found, others = read_osim(write(COMPONENTS))
    assert [m.name for m in found] == ["in_forceset", "in_components", "nested"]
    assert found[1].properties["Af"] == 0.3 and not others


def test_other_muscle_classes_are_listed_and_a_muscle_switched_off_is_said(write, tmp_path):
    found, others = read_osim(write(OTHERS))
    assert others == {"schutte": "Schutte1993Muscle_Deprecated", "delp": "Delp1990Muscle_Deprecated",
                      "rigid": "RigidTendonMuscle", "rigid_component": "RigidTendonMuscle"}
    (off,) = found
    assert off.properties["appliesForce"] is False
    from hill_mj.limbs.osim_check import bench_spec

    spec = bench_spec(found)
    with pytest.raises(hill_mj.ModelError, match="4 OpenSim muscle.*'schutte': OpenSim class Schutte1993Muscle_Dep"):
        from_osim(write(OTHERS), spec)
    result = from_osim(write(OTHERS), spec, skip_unmatched=True)
    assert set(result.skipped) == set(others) and [m.name for m in result.mapped] == ["off"]
    assert any("appliesForce false" in n for n in result.mapped[0].notes)


def test_the_command_line_lists_each_muscle_it_cannot_map_on_one_line(write, tmp_path):
    from hill_mj.cli import main
    from hill_mj.limbs.osim_check import bench_spec
    import io

    path = write(OTHERS)
    source = tmp_path / "bench.xml"
    source.write_text(bench_spec(read_osim(path)[0]).to_xml())
    out, err = io.StringIO(), io.StringIO()
    assert main(["from-osim", str(path), str(source), str(tmp_path / "out.xml")], output=out, errors=err) == 2
    assert "Traceback" not in err.getvalue() and len(err.getvalue().strip().splitlines()) == 1
    out, err = io.StringIO(), io.StringIO()
    assert main(["from-osim", str(path), str(source), str(tmp_path / "out.xml"), "--skip-unmatched"],
                output=out, errors=err) == 0
    lines = out.getvalue().splitlines()
    for name, cls in [("schutte", "Schutte1993Muscle_Deprecated"), ("delp", "Delp1990Muscle_Deprecated"),
                      ("rigid", "RigidTendonMuscle"), ("rigid_component", "RigidTendonMuscle")]:
        assert sum(name == line.split()[0] and "skipped" in line and cls in line for line in lines) == 1, lines


# --- what OpenSim makes of the same files ----------------------------------------------------------------

OPENSIM_READS = r"""
import json, sys
import opensim as osim
osim.Logger.setLevelString("error")
model = osim.Model(sys.argv[1])
out = {}
for c in model.getComponentsList():
    m = osim.Muscle.safeDownCast(c)
    if m is None:
        continue
    cls = m.getConcreteClassName()
    values = {"class": cls, "appliesForce": m.get_appliesForce()}
    m = getattr(osim, cls).safeDownCast(m) if hasattr(osim, cls) else m  # the deprecated ones are not wrapped
    for prop in json.loads(sys.argv[2]).get(cls, []):
        if "/" in prop:
            curve, leaf = prop.split("/")
            values[prop] = getattr(getattr(m, "get_" + curve)(), "get_" + leaf)()
        else:
            values[prop] = getattr(m, "get_" + prop)()
    out[m.getName()] = values
print(json.dumps(out))
"""


def opensim_reads(path) -> dict:
    """Every muscle OpenSim 4 finds in ``path`` (its components, wherever they sit), with its class, its
    appliesForce and the values of the properties read_osim reads, from a fresh process."""
    pytest.importorskip("opensim")
    done = subprocess.run([sys.executable, "-c", OPENSIM_READS, str(path), json.dumps(OSIM_DEFAULTS)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.opensim
@pytest.mark.parametrize("text", [DEFAULTS, EMPTY, COMPONENTS, OTHERS], ids=["defaults", "empty", "components",
                                                                             "others"])
def test_read_osim_finds_what_opensim_finds_with_opensims_values(write, text):
    path = write(text)
    theirs = opensim_reads(path)
    found, others = read_osim(path)
    assert {m.name: m.osim_class for m in found} | others == {n: v["class"] for n, v in theirs.items()}
    for m in found:
        for prop, value in m.properties.items():
            if prop in theirs[m.name]:
                assert value == pytest.approx(theirs[m.name][prop], rel=1e-12), (m.name, prop)
        assert m.properties.get("appliesForce", True) == theirs[m.name]["appliesForce"]
