"""The Hill model's physics without MuJoCo: units, parameters, closed forms, curve families, pennation, heat.

Modules: units, params, hill, bezier, curves, pennation, energetics, references."""

import importlib as _importlib

_MODULES = ('units', 'params', 'hill', 'bezier', 'curves', 'pennation', 'energetics', 'references')


def __getattr__(name: str):
    if name in _MODULES:
        value = _importlib.import_module(f"{__name__}.{name}")
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
