"""The ``hill_mj`` MuJoCo plugin: no tool steps a Hill model's muscles dead, and each step checks their health."""

from __future__ import annotations

import ctypes
import glob
import os
import re
import warnings
from pathlib import Path

import mujoco

from hill_mj.defaults import TAG

__all__ = ["NAME", "INSTANCE", "MODES", "HOWTO", "register", "available", "why_unavailable", "add_marker",
           "has_marker", "strip_marker", "strip_marker_xml", "model_from_xml_path", "header_comment",
           "set_update_installed", "act_dyn_address", "set_on_fault"]

#: How to load and step a Hill model; part of every message about a model stepped without hill_mj's update.
HOWTO = ("load it with hill_mj.load(path), or step it inside `with hill_mj.installed():`, "
         "or view it with `hill-mj view FILE`")
#: The plugin's name, chosen so that MuJoCo's own refusal reads as the instructions:
#: "XML Error: plugin hill_mj (...) not found".
NAME = "hill_mj (Hill muscles: pip install hill_mj, then open the model with hill_mj.load(path) or hill-mj view FILE)"
#: The name of the one, model-level instance that marks a model with Hill muscles.
INSTANCE = "hill_mj"
#: What a step does when a Hill muscle's health check fails (see :func:`set_on_fault`).
MODES = {"ignore": 0, "warn": 1, "raise": 2}

_state: dict = {}  # "lib", "report" (kept alive), "slot" once registered; "why" if not


def _libmujoco() -> ctypes.CDLL:
    """The libmujoco that ``mujoco`` itself loaded (dlopen of the same file returns the same library)."""
    found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so.*"))
                   + glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.dylib")))
    if not found:
        raise OSError(f"no libmujoco next to {mujoco.__file__}")
    return ctypes.CDLL(found[-1])


@ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_char_p)
def _report(message: bytes) -> int:
    """Called from the plugin, inside mj_step, to warn; returns 1 to fail the step instead (when
    warnings are errors)."""
    try:
        warnings.warn(message.decode(), RuntimeWarning, stacklevel=2)
    except Exception:
        return 1
    return 0


def register() -> bool:
    """Register the plugin with MuJoCo (once; later calls return the first answer): True if it is available."""
    if "slot" in _state or "why" in _state:
        return "slot" in _state
    try:
        from hill_mj.engine import _plugin
    except ImportError as exc:
        _state["why"] = f"the hill_mj plugin was not built ({exc})"
        return False
    if _plugin.mujoco_version() != mujoco.mj_version():
        _state["why"] = (f"the hill_mj plugin was built for MuJoCo {_plugin.mujoco_version()}, but MuJoCo "
                         f"{mujoco.mj_version()} is running; reinstall hill_mj")
        return False
    lib = _libmujoco()
    lib.mjp_getPlugin.restype = ctypes.c_void_p
    lib.mjp_getPlugin.argtypes = [ctypes.c_char_p, ctypes.c_void_p]
    if lib.mjp_getPlugin(NAME.encode(), None):  # e.g. a second copy of hill_mj in the process
        _state["why"] = "another copy of hill_mj registered the plugin already"
        return False

    def address(symbol: str) -> int:
        return ctypes.cast(getattr(lib, symbol), ctypes.c_void_p).value

    slot = ctypes.addressof(ctypes.c_void_p.in_dll(lib, "mjcb_act_dyn"))
    _state["slot"] = _plugin.register(NAME, address("mjp_registerPlugin"), address("mju_error"), slot,
                                      ctypes.cast(_report, ctypes.c_void_p).value, TAG, HOWTO)
    _state["lib"], _state["module"] = lib, _plugin
    return True


def available() -> bool:
    """Whether the plugin is registered (else models carry no marker and are not checked)."""
    return register()


def why_unavailable() -> str:
    """Why :func:`available` is False ('' if it is True)."""
    return "" if register() else _state["why"]


def has_marker(spec: mujoco.MjSpec) -> bool:
    """Whether ``spec`` carries the plugin instance."""
    return any(p.plugin_name == NAME for p in spec.plugins)


def add_marker(spec: mujoco.MjSpec) -> None:
    """Give ``spec`` the plugin instance (once; nothing if the plugin is not available)."""
    if available() and not has_marker(spec):
        spec.activate_plugin(NAME)
        spec.add_plugin(name=INSTANCE, plugin_name=NAME, active=False)


def strip_marker(spec: mujoco.MjSpec) -> None:
    """Remove the plugin instance from ``spec``, if it has one."""
    for p in [p for p in spec.plugins if p.plugin_name == NAME]:
        spec.delete(p)


_MARKER_XML = re.compile(r'\s*<plugin\s+plugin="' + re.escape(NAME) + r'"\s*(?:/>|>.*?</plugin>)', re.DOTALL)


def strip_marker_xml(text: str) -> str:
    """``text`` (MJCF) without the plugin, for loading it where the plugin is not available."""
    text = _MARKER_XML.sub("", text)
    return re.sub(r"\s*<extension>\s*</extension>", "", text)


def model_from_xml_path(path: str | os.PathLike) -> mujoco.MjModel:
    """``mujoco.MjModel.from_xml_path``, also where the plugin is not available (the marker is then
    stripped, and the model is not checked)."""
    if available():
        return mujoco.MjModel.from_xml_path(str(path))
    spec = mujoco.MjSpec.from_string(strip_marker_xml(Path(path).read_text()))
    spec.modelfiledir = str(Path(path).resolve().parent)
    return spec.compile()


def header_comment() -> str:
    """An XML comment for the top of a saved Hill model, saying how to open it."""
    return ("<!-- Hill muscles: plain MuJoCo cannot step them. Install hill_mj (pip install hill_mj), then open "
            "this file with hill_mj.load(path) or `hill-mj view FILE`, or step it inside "
            "`with hill_mj.installed():`. -->\n")


def set_update_installed(pointer: int | None) -> None:
    """Tell the plugin the address now in MuJoCo's ``mjcb_act_dyn`` that is hill_mj's update (None: not
    installed, so a step of a Hill model fails)."""
    if available():
        _state["module"].set_expected(int(pointer or 0))


def act_dyn_address() -> int | None:
    """The address in MuJoCo's ``mjcb_act_dyn`` slot now, None if it is empty."""
    return ctypes.c_void_p.in_dll(_state.get("lib") or _libmujoco(), "mjcb_act_dyn").value


def set_on_fault(mode: str) -> None:
    """What a step does when a Hill muscle's state is not finite, its force exceeds what its fibres
    can carry, or its force chatters: "warn" (a RuntimeWarning, once per muscle and reset), "raise"
    (the step fails with mujoco.FatalError) or "ignore"."""
    if mode not in MODES:
        raise ValueError(f"on_fault = {mode!r} is not allowed: choose one of {', '.join(map(repr, MODES))}")
    if available():
        _state["module"].set_mode(MODES[mode])


register()
