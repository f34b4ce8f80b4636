"""hill_mj: the classical Hill muscle–tendon model as a real actuator in stock MuJoCo.

Quick start::

    import hill_mj
    trace = hill_mj.isometric(hill_mj.HillParams.soleus(), duration_s=2.0)
    trace.to_csv("soleus_isometric.csv")

The layers, bottom to top (README "Layout"; ``tests/test_layers.py`` keeps every import going down):
:mod:`hill_mj.physics` (units, params, closed forms, curve families, pennation, heat models; no MuJoCo),
:mod:`hill_mj.engine` (the parameter slots, the Python reference update, the C and Warp kernels, the marker
plugin and health check, the equilibrium start), :mod:`hill_mj.outputs` (traces, figures, reports, fits),
:mod:`hill_mj.protocols` (clamps and the rig's experiments, work loops), :mod:`hill_mj.limbs` (attach,
convert, compare, OpenSim files), and the faces :mod:`~hill_mj.reproduce`, :mod:`~hill_mj.cli`,
:mod:`~hill_mj.view`. Every module keeps its short name: ``hill_mj.curves`` is ``hill_mj.physics.curves``,
``from hill_mj.model import add_muscle`` works as before.
"""

import importlib
import importlib.util
import sys

# Every name below is imported on first use (PEP 562), so that `import hill_mj` and `hill-mj --help`
# load neither MuJoCo nor SciPy nor matplotlib. hill_mj's MuJoCo plugin is registered as soon as
# MuJoCo is imported, by hill_mj or by you, before or after hill_mj (see _register_with_mujoco).
_LAZY = {
    "hill_mj._io": ("OutputError",),
    "hill_mj.engine.actuator": ("act_dyn", "forget", "install", "installed", "is_installed", "uninstall", "update"),
    "hill_mj.limbs.attach": ("AttachedMuscle", "attach_muscle"),
    "hill_mj.limbs.convert": ("convert_muscles", "load", "save"),
    "hill_mj.protocols.clamps": ("ClampError", "ConstantVelocity", "Isometric", "LengthTrajectory", "Sinusoid"),
    "hill_mj.physics.curves": ("DeGrooteCurves", "MillardCurves", "MuJoCoCurves", "ThelenCurves"),
    "hill_mj.engine.equilibrium": ("equilibrate", "equilibrium_shortening"),
    "hill_mj.engine.model": ("ModelError", "Muscle", "add_muscle", "check_time_step", "muscle", "muscles", "relax",
                      "EXCITATION"),
    "hill_mj.limbs.osim": ("from_osim", "read_osim"),
    "hill_mj.physics.params": ("ACTIVATION_PRESETS", "PRESETS", "Activation", "HillParams", "ParameterError", "preset"),
    "hill_mj.protocols.rig": ("NotSettledError", "ProtocolError", "Simulation", "SimulationError", "force_velocity",
                          "isometric", "isotonic", "isovelocity", "velocities_for_points"),
    "hill_mj.outputs.trace": ("ForceVelocityCurve", "Trace"),
    "hill_mj.protocols.workloop": ("WorkLoop", "work_loop"),
}
#: Each module's home in the layer subpackages, by its short name (hill_mj.curves and every short name keep
#: working; hill_mj.protocols is the subpackage, which gives the names of its rig module as the module did).
_MOVED = {
    "units": "physics.units",
    "params": "physics.params",
    "hill": "physics.hill",
    "bezier": "physics.bezier",
    "curves": "physics.curves",
    "pennation": "physics.pennation",
    "energetics": "physics.energetics",
    "references": "physics.references",
    "model": "engine.model",
    "actuator": "engine.actuator",
    "equilibrium": "engine.equilibrium",
    "fast": "engine.fast",
    "plugin": "engine.plugin",
    "warp": "engine.warp",
    "clamps": "protocols.clamps",
    "workloop": "protocols.workloop",
    "budget": "protocols.budget",
    "attach": "limbs.attach",
    "convert": "limbs.convert",
    "compare": "limbs.compare",
    "osim_xml": "limbs.osim_xml",
    "osim": "limbs.osim",
    "osim_check": "limbs.osim_check",
    "trace": "outputs.trace",
    "recording": "outputs.recording",
    "plots": "outputs.plots",
    "layout": "outputs.layout",
    "report": "outputs.report",
    "fit": "outputs.fit",
}
_WHERE = {name: module for module, names in _LAZY.items() for name in names}


class _MovedModules:
    """Import hook: a module's path from before the layer subpackages (``hill_mj.engine.model``) imports the
    same module object as its path now (``hill_mj.engine.model``), so code written for it still works."""

    def find_spec(self, fullname, path=None, target=None):
        old = fullname[len("hill_mj."):] if fullname.startswith("hill_mj.") else None
        if old not in _MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, _Alias(importlib.import_module(f"hill_mj.{_MOVED[old]}")))


class _Alias:
    def __init__(self, module):
        self.module = module

    def create_module(self, spec):
        self.own_spec = self.module.__spec__
        return self.module

    def exec_module(self, module):
        module.__spec__ = self.own_spec  # the import system set the old name's spec on it


if not any(isinstance(f, _MovedModules) for f in sys.meta_path):
    sys.meta_path.append(_MovedModules())


def _layer_getattr(package: str, fallback: str | None = None):
    """The PEP 562 ``__getattr__`` of a layer subpackage (``hill_mj.engine`` etc.): its modules imported on
    first use, as ``import hill_mj`` gives the package's; with ``fallback``, any other public name is that
    module's (``hill_mj.protocols.isometric`` is ``hill_mj.protocols.rig.isometric``, as before the folders)."""

    def __getattr__(name: str):
        module = sys.modules[package]
        if not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}") is not None:
            value = importlib.import_module(f"{package}.{name}")
            setattr(module, name, value)
            return value
        if fallback is not None and not name.startswith("__"):
            return getattr(importlib.import_module(f"{package}.{fallback}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
    elif name in _MOVED:  # a module by its short name: hill_mj.physics.curves is hill_mj.physics.curves
        value = importlib.import_module(f"hill_mj.{_MOVED[name]}")
    elif importlib.util.find_spec(f"hill_mj.{name}") is not None:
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
            importlib.import_module("hill_mj.engine.plugin")  # registers the plugin

        loader.exec_module = exec_then_register
        return spec


def _register_with_mujoco() -> None:
    if "mujoco" in sys.modules:
        importlib.import_module("hill_mj.engine.plugin")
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
