"""``hill-mj view``: MuJoCo's interactive viewer on a model with Hill muscles, their update installed."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import mujoco

__all__ = ["view", "ViewError"]


class ViewError(RuntimeError):
    """The viewer cannot be opened (no model file, no display)."""


def _check_window_system() -> None:
    """Raise ViewError if GLFW cannot start (MuJoCo's viewer would end the process instead)."""
    import warnings

    import glfw  # a dependency of mujoco's viewer

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ok = glfw.init()
    if not ok:
        # glfw's warnings read "(65550) b'X11: Failed to open display :99'"
        why = "; ".join(re.sub(r"^\(\d+\) b'(.*)'$", r"\1", str(w.message)) for w in caught) or "glfw.init() failed"
        raise ViewError(f"MuJoCo's viewer cannot open a window: {why}")
    glfw.terminate()


def view(path: str | os.PathLike) -> None:
    """Open ``path`` (MJCF) in ``mujoco.viewer.launch`` with hill_mj's update installed, until the window
    is closed; the ctrl sliders (Control panel) are the muscles' excitations."""
    from hill_mj.engine.actuator import installed
    from hill_mj.limbs.convert import load

    path = Path(path)
    if not path.is_file():
        raise ViewError(f"no model file {str(path)!r}")
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewError("no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are unset): run it in a "
                        "desktop session, or over ssh -X")
    model = load(path, install=False)
    data = mujoco.MjData(model)
    _check_window_system()
    from mujoco import viewer  # here: it loads GLFW

    with installed():
        try:
            viewer.launch(model, data)
        except Exception as exc:  # GLFW could not open a window, or no OpenGL
            raise ViewError(f"MuJoCo's viewer could not open a window: {exc}") from None
