"""The Hill model's physics without MuJoCo: units, parameters, closed forms, curve families, pennation, heat.

Modules: units, params, hill, bezier, curves, pennation, energetics, references."""

from hill_mj import _layer_getattr

__getattr__ = _layer_getattr(__name__)
