"""The README's Python quick start runs as written (with a stand-in for the user's model file)."""

import re
from pathlib import Path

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
