"""Experiments on the MTU rig: length clamps, isometric, isovelocity, isotonic, force–velocity, work loops,
and the size of a run before it starts.

Modules: clamps, rig, workloop, budget."""

import importlib as _importlib

_MODULES = ('clamps', 'rig', 'workloop', 'budget')


def __getattr__(name: str):
    if name in _MODULES:
        value = _importlib.import_module(f"{__name__}.{name}")
        globals()[name] = value
        return value
    if not name.startswith("__"):
        return getattr(_importlib.import_module(f"{__name__}.rig"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
