"""What runs produce, for people: traces and their CSVs, rerun recordings, figures, the validation report,
fits.

Modules: trace, recording, plots, layout, report, fit."""

import importlib as _importlib

_MODULES = ('trace', 'recording', 'plots', 'layout', 'report', 'fit')


def __getattr__(name: str):
    if name in _MODULES:
        value = _importlib.import_module(f"{__name__}.{name}")
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
