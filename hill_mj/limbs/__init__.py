"""Hill muscles in limb models: attach one to any tendon, convert MuJoCo muscles, read OpenSim muscles,
and check a conversion against its original.

Modules: attach, convert, compare, osim_xml, osim, osim_check."""

import importlib as _importlib

_MODULES = ('attach', 'convert', 'compare', 'osim_xml', 'osim', 'osim_check')


def __getattr__(name: str):
    if name in _MODULES:
        value = _importlib.import_module(f"{__name__}.{name}")
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
