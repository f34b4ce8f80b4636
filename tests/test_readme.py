"""The README's Python quick start runs as written (with a stand-in for the user's model file)."""

import re
import shlex
from pathlib import Path

import pytest

import hill_mj
from hill_mj.physics import hill
from hill_mj.cli import build_parser

README = Path(__file__).resolve().parents[1] / "README.md"

USER_MODEL = """
<mujoco>
  <worldbody>
    <body name="forearm" pos="1 0 0">
      <joint name="elbow" type="slide" axis="1 0 0" ref="1" armature="1e9"/>
      <geom size="0.02" mass="0.001"/>
    </body>
  </worldbody>
  <tendon><fixed name="flexor_tendon"><joint joint="elbow" coef="1"/></fixed></tendon>
</mujoco>
"""


def test_python_quick_start(tmp_path, monkeypatch, capsys):
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    (tmp_path / "my_model.xml").write_text(USER_MODEL)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out.split()
    steady, closed = float(printed[0]), float(printed[1])
    assert abs(steady - closed) < 1e-6 * closed
    # The muscle on the user's tendon pulls: 0.1 s into a tetanus, the closed-form isometric rise.
    flexor = float(printed[2])
    p = hill_mj_params()
    assert abs(flexor - float(hill.isometric_force(p, 0.1))) < 0.01 * p.P0_mN_mm2
    assert (tmp_path / "edl_2.0.csv").exists()


ARM = """
<mujoco>
  <worldbody>
    <site name="shoulder" pos="0 0 0"/>
    <body name="forearm" pos="0 0 -0.32">
      <joint name="elbow" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
      <site name="insertion" pos="0.03 0 0"/>
    </body>
  </worldbody>
  <tendon><spatial name="biceps_path"><site site="shoulder"/><site site="insertion"/></spatial></tendon>
</mujoco>
"""


def test_limb_model_example(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    code = next(b for b in blocks if "attach_muscle" in b)
    (tmp_path / "arm.xml").write_text(ARM)
    monkeypatch.chdir(tmp_path)
    exec(compile("import mujoco\nimport hill_mj\n" + code, "README.md", "exec"), {})
    force_N, activation, ce_length_m, heat_J = (float(x) for x in capsys.readouterr().out.split())
    assert force_N > 100.0 and 0.9 < activation <= 1.0 and 0.0 < ce_length_m < 0.32 and heat_J > 0.0


def hill_mj_params():
    return hill_mj.HillParams.edl().replace(b=1.5)  # the quick start's


def test_every_hill_mj_name_in_the_readme_exists():
    names = set(re.findall(r"(?<![\w/])hill_mj\.([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)", README.read_text()))
    assert "check_time_step" in names
    try:
        import mujoco_warp  # noqa: F401  (hill_mj.engine.warp's names need the optional warp extra)
    except ImportError:
        names = {n for n in names if n.split(".")[0] != "warp"}  # (CI installs it: checked there)
    for name in sorted(names):
        obj = hill_mj
        for part in name.split("."):
            obj = getattr(obj, part)  # AttributeError names what the README shows but hill_mj lacks


def _readme_commands():
    for block in re.findall(r"```bash\n(.*?)```", README.read_text(), re.S):
        for line in block.splitlines():
            for part in line.split("#")[0].split("&&"):
                if part.strip().startswith("hill-mj "):
                    yield part.strip()


@pytest.mark.parametrize("command", list(_readme_commands()))
def test_every_command_in_the_readme_parses(command):
    build_parser().parse_args(shlex.split(command)[1:])  # argparse exits with 2 on an unknown option


ARM_ORIGINS = {"flexor": (0.02, 0.30, 0.0), "extensor": (-0.03, 0.28, 0.0)}
ARM_INSERTIONS = {"flexor": (0.05, 0.02, 0.0), "extensor": (-0.025, 0.0, 0.0)}
ARM_SIZES = {"flexor": (700.0, 0.11, 0.17), "extensor": (500.0, 0.10, 0.17)}  # F0 N, L_opt m, slack m


@pytest.mark.opensim
def test_the_opensim_example_runs_and_its_forces_are_opensims(tmp_path, monkeypatch, capsys):
    # The "From OpenSim" example on a two-muscle arm written with the opensim API (a DeGroote flexor, a
    # Thelen extensor, pennated) and its MuJoCo twin (the same path points; a heavy forearm, so that 0.5 s
    # of muscle pull leaves the pose as it was): its printed forces are OpenSim's equilibrium forces at
    # that pose and activation, within 2 % F0 (the linear tendon's share: README).
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("warn")
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    code = next(b for b in blocks if "from_osim" in b)
    model = osim.Model()
    body = osim.Body("forearm", 1.0, osim.Vec3(0.15, 0, 0), osim.Inertia(1e-2))
    model.addBody(body)
    model.addJoint(osim.PinJoint("elbow", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0),
                                 osim.Vec3(0)))
    for name, (F0, lopt, slack) in ARM_SIZES.items():
        if name == "flexor":
            muscle = osim.DeGrooteFregly2016Muscle()
            muscle.setName(name)
            muscle.set_max_isometric_force(F0)
            muscle.set_optimal_fiber_length(lopt)
            muscle.set_tendon_slack_length(slack)
            muscle.set_pennation_angle_at_optimal(0.2)
        else:
            muscle = osim.Thelen2003Muscle(name, F0, lopt, slack, 0.0)
        muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(*ARM_ORIGINS[name]))
        muscle.addNewPathPoint("insertion", body, osim.Vec3(*ARM_INSERTIONS[name]))
        model.addForce(muscle)
    model.finalizeConnections()
    model.printToXML(str(tmp_path / "arm.osim"))
    sites = lambda points, s: "".join(f'<site name="{n}_{s}" pos="{" ".join(map(str, p))}"/>' for n, p in points.items())
    tendons = "".join(f'<spatial name="{n}"><site site="{n}_o"/><site site="{n}_i"/></spatial>' for n in ARM_SIZES)
    (tmp_path / "arm.xml").write_text(
        f'<mujoco><option timestep="0.001" gravity="0 0 0"/><worldbody>{sites(ARM_ORIGINS, "o")}'
        f'<body name="forearm"><joint name="elbow" type="hinge" axis="0 0 1" armature="1e7"/>'
        f'<geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>{sites(ARM_INSERTIONS, "i")}</body>'
        f'</worldbody><tendon>{tendons}</tendon></mujoco>')
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("flexor DeGrooteFregly2016Muscle -> degroote2016")
    assert printed[1].startswith("extensor Thelen2003Muscle -> thelen2003")
    forces = eval(printed[-1])  # {name: N}
    state = model.initSystem()
    for i in range(2):
        osim.Muscle.safeDownCast(model.getMuscles().get(i)).setActivation(state, 0.2)
    model.equilibrateMuscles(state)
    model.realizeDynamics(state)
    for i, name in enumerate(ARM_SIZES):
        opensim_N = osim.Muscle.safeDownCast(model.getMuscles().get(i)).getTendonForce(state)
        assert abs(forces[name] - opensim_N) < 0.02 * ARM_SIZES[name][0], (name, forces[name], opensim_N)
