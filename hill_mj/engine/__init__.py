"""The MuJoCo binding and its engines: the parameter slots, the Python reference update, the C kernel,
the MuJoCo Warp kernel, the marker plugin and health check, the equilibrium start.

Modules: model, actuator, equilibrium, fast, plugin, warp."""

import importlib as _importlib

_MODULES = ('model', 'actuator', 'equilibrium', 'fast', 'plugin', 'warp')


def __getattr__(name: str):
    if name in _MODULES:
        value = _importlib.import_module(f"{__name__}.{name}")
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
