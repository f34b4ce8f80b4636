"""The MuJoCo binding and its engines: the parameter slots, the Python reference update, the C kernel,
the MuJoCo Warp kernel, the marker plugin and health check, the equilibrium start.

Modules: model, actuator, equilibrium, fast, plugin, warp."""

from hill_mj import _layer_getattr

__getattr__ = _layer_getattr(__name__)
