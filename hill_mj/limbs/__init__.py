"""Hill muscles in limb models: attach one to any tendon, convert MuJoCo muscles, read OpenSim muscles,
and check a conversion against its original.

Modules: attach, convert, compare, osim_xml, osim, osim_check."""

from hill_mj import _layer_getattr

__getattr__ = _layer_getattr(__name__)
