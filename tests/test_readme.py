"""The README's Python quick start runs as written (with a stand-in for the user's model file)."""

import re
import shlex
from pathlib import Path

import pytest

import hill_mj
from hill_mj import hill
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
        import mujoco_warp  # noqa: F401  (hill_mj.warp's names need the optional warp extra)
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
