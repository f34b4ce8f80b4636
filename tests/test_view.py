"""hill-mj view: refuses clearly where it cannot open a window, and opens a Hill model with the update installed."""

import io
import warnings

import mujoco
import mujoco.viewer
import pytest

import hill_mj
from hill_mj import view as view_module
from hill_mj.cli import main
from conftest import slider_spec


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    return main(list(argv), output=out, errors=err), out.getvalue(), err.getvalue()


@pytest.fixture
def model_file(tmp_path):
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0",
                       activation=hill_mj.ACTIVATION_PRESETS["edl"])
    path = tmp_path / "hill.xml"
    path.write_text(spec.to_xml())
    return path


def test_without_a_display_it_says_so(model_file, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    code, out, err = run("view", str(model_file))
    assert code == 2 and out == ""
    assert err == ("hill-mj view: error: no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are unset): "
                   "run it in a desktop session, or over ssh -X\n")


def test_a_missing_file(tmp_path):
    code, _, err = run("view", str(tmp_path / "nope.xml"))
    assert code == 2
    assert err == f"hill-mj view: error: no model file {str(tmp_path / 'nope.xml')!r}\n"


def test_a_window_system_that_cannot_start(model_file, monkeypatch):
    import glfw

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(glfw, "init", lambda: warnings.warn("(65550) b'X11: Failed to open display :99'") or False)
    code, _, err = run("view", str(model_file))
    assert code == 2
    assert err == "hill-mj view: error: MuJoCo's viewer cannot open a window: X11: Failed to open display :99\n"


def test_a_window_that_cannot_open_is_an_error_not_a_traceback(model_file, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(view_module, "_check_window_system", lambda: None)

    def no_window(model, data):
        raise RuntimeError("GLFW: failed to open display")

    monkeypatch.setattr(mujoco.viewer, "launch", no_window)
    code, _, err = run("view", str(model_file))
    assert code == 2
    assert err == "hill-mj view: error: MuJoCo's viewer could not open a window: GLFW: failed to open display\n"
    assert not hill_mj.is_installed()


def test_the_viewer_steps_live_muscles(model_file, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(view_module, "_check_window_system", lambda: None)
    seen = {}

    def fake_launch(model, data):  # what the viewer does: the user drags the excitation, physics steps
        data.ctrl[0] = 1.0
        for _ in range(100):
            mujoco.mj_step(model, data)
        seen["force"] = hill_mj.muscle(model, "m").force(data)

    monkeypatch.setattr(mujoco.viewer, "launch", fake_launch)
    view_module.view(model_file)
    assert seen["force"] > 10.0
    assert not hill_mj.is_installed()
