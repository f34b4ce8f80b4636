"""hill_mj: the classical Hill muscle–tendon model as a real actuator in stock MuJoCo.

Quick start::

    import hill_mj
    trace = hill_mj.isometric(hill_mj.HillParams.soleus(), duration_s=2.0)
    trace.to_csv("soleus_isometric.csv")

The pieces, bottom to top: :mod:`~hill_mj.units`, :mod:`~hill_mj.params`, :mod:`~hill_mj.hill`
(closed forms), :mod:`~hill_mj.curves` (curve families), :mod:`~hill_mj.pennation`, :mod:`~hill_mj.energetics`;
:mod:`~hill_mj.model` (MjSpec), :mod:`~hill_mj.actuator` (the callback), :mod:`~hill_mj.equilibrium`
(equilibrium start), :mod:`~hill_mj.plugin`
(the model marker and health check), :mod:`~hill_mj.clamps`; :mod:`~hill_mj.attach`,
:mod:`~hill_mj.convert`, :mod:`~hill_mj.compare` (limb models); :mod:`~hill_mj.protocols`, :mod:`~hill_mj.workloop`;
:mod:`~hill_mj.trace`, :mod:`~hill_mj.recording`; :mod:`~hill_mj.cli`, :mod:`~hill_mj.view`.
"""

import importlib
import importlib.util
import sys

# Every name below is imported on first use (PEP 562), so that `import hill_mj` and `hill-mj --help`
# load neither MuJoCo nor SciPy nor matplotlib. hill_mj's MuJoCo plugin is registered as soon as
# MuJoCo is imported, by hill_mj or by you, before or after hill_mj (see _register_with_mujoco).
_LAZY = {
    "hill_mj._io": ("OutputError",),
    "hill_mj.actuator": ("act_dyn", "forget", "install", "installed", "is_installed", "uninstall", "update"),
    "hill_mj.attach": ("AttachedMuscle", "attach_muscle"),
    "hill_mj.convert": ("convert_muscles", "load", "save"),
    "hill_mj.clamps": ("ClampError", "ConstantVelocity", "Isometric", "LengthTrajectory", "Sinusoid"),
    "hill_mj.curves": ("DeGrooteCurves", "MillardCurves", "MuJoCoCurves", "ThelenCurves"),
    "hill_mj.equilibrium": ("equilibrate", "equilibrium_shortening"),
    "hill_mj.model": ("ModelError", "Muscle", "add_muscle", "check_time_step", "muscle", "muscles", "relax",
                      "EXCITATION"),
    "hill_mj.osim": ("from_osim", "read_osim"),
    "hill_mj.params": ("ACTIVATION_PRESETS", "PRESETS", "Activation", "HillParams", "ParameterError", "preset"),
    "hill_mj.protocols": ("NotSettledError", "ProtocolError", "Simulation", "SimulationError", "force_velocity",
                          "isometric", "isotonic", "isovelocity", "velocities_for_points"),
    "hill_mj.trace": ("ForceVelocityCurve", "Trace"),
    "hill_mj.workloop": ("WorkLoop", "work_loop"),
}
_SUBMODULES = ("curves", "energetics", "hill", "plugin", "units")
_WHERE = {name: module for module, names in _LAZY.items() for name in names}


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
    elif name in _SUBMODULES or importlib.util.find_spec(f"hill_mj.{name}") is not None:
        value = importlib.import_module(f"hill_mj.{name}")  # any submodule, as `import hill_mj` gave them
    else:
        raise AttributeError(f"module 'hill_mj' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted({*globals(), *__all__})


class _RegisterWithMuJoCo:
    """Import hook: once ``mujoco`` has been imported (by anyone), register hill_mj's plugin, so that
    MuJoCo can load Hill models from then on, as if hill_mj had imported MuJoCo itself."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "mujoco":
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not self]  # once is enough
        spec = importlib.util.find_spec("mujoco")
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader

        def exec_then_register(module):
            del loader.exec_module  # back to the loader's own method
            loader.exec_module(module)
            importlib.import_module("hill_mj.plugin")  # registers the plugin

        loader.exec_module = exec_then_register
        return spec


def _register_with_mujoco() -> None:
    if "mujoco" in sys.modules:
        importlib.import_module("hill_mj.plugin")
    elif not any(isinstance(f, _RegisterWithMuJoCo) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterWithMuJoCo())


_register_with_mujoco()

__version__ = "0.1.0"

__all__ = [
    # physics without MuJoCo
    "units",
    "plugin",
    "hill",
    "energetics",
    "curves",
    "DeGrooteCurves",
    "MuJoCoCurves",
    "ThelenCurves",
    "MillardCurves",
    "HillParams",
    "PRESETS",
    "preset",
    "Activation",
    "ACTIVATION_PRESETS",
    # MuJoCo binding
    "add_muscle",
    "attach_muscle",
    "AttachedMuscle",
    "convert_muscles",
    "from_osim",
    "read_osim",
    "save",
    "load",
    "muscles",
    "muscle",
    "Muscle",
    "relax",
    "equilibrate",
    "equilibrium_shortening",
    "EXCITATION",
    "check_time_step",
    "act_dyn",
    "update",
    "install",
    "uninstall",
    "installed",
    "is_installed",
    "forget",
    # clamps and protocols
    "Isometric",
    "ConstantVelocity",
    "LengthTrajectory",
    "Sinusoid",
    "Simulation",
    "isometric",
    "isovelocity",
    "isotonic",
    "force_velocity",
    "velocities_for_points",
    "work_loop",
    # results
    "Trace",
    "ForceVelocityCurve",
    "WorkLoop",
    # errors
    "ParameterError",
    "ModelError",
    "ClampError",
    "ProtocolError",
    "SimulationError",
    "NotSettledError",
    "OutputError",
]
