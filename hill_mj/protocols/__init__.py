"""Experiments on the MTU rig: length clamps, isometric, isovelocity, isotonic, force–velocity, work loops,
and the size of a run before it starts.

Modules: clamps, rig, workloop, budget."""

from hill_mj import _layer_getattr

__getattr__ = _layer_getattr(__name__, fallback="rig")
