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
