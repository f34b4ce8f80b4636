"""What runs produce, for people: traces and their CSVs, rerun recordings, figures, the validation report,
fits.

Modules: trace, recording, plots, layout, report, fit."""

from hill_mj import _layer_getattr

__getattr__ = _layer_getattr(__name__)
