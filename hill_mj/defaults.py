"""Option names and defaults shared by the library and the command line, importable without MuJoCo.

``hill-mj --help`` builds its parser from these without loading MuJoCo, SciPy or matplotlib; the
modules that use them (:mod:`~hill_mj.engine.model`, :mod:`~hill_mj.protocols.rig`, :mod:`~hill_mj.limbs.convert`)
import them from here.
"""

from __future__ import annotations

__all__ = ["TAG", "INTEGRATOR_NAMES", "DEFAULT_DT_S", "DEFAULT_INTEGRATOR", "DEFAULT_STEADY_RTOL", "FV_MAX_FRACTION_OF_VMAX", "MAX_ISOMETRIC_S",
           "CURVES",
           "DEFAULT_CURVES"]

#: Tag in dynprm[0] of a Hill actuator (6 significant digits, so that it survives MjSpec.to_xml;
#: the layout number is in the decimals). Here, not in hill_mj.engine.model, because hill_mj.engine.plugin needs it
#: while MuJoCo is still being imported (hill_mj's import hook registers the plugin then).
TAG = 1938.05
#: Integrator names accepted across hill_mj (hill_mj.engine.model.INTEGRATORS maps them to MuJoCo's).
INTEGRATOR_NAMES = ("euler", "rk4", "implicit", "implicitfast")
#: MuJoCo time step of the slider protocols, s.
DEFAULT_DT_S = 0.001
#: RK4: the isometric rise is within 1e-6 P0 of the closed form at 1 ms; Euler is first order.
DEFAULT_INTEGRATOR = "rk4"
#: Bound on the remaining relative force error at which a constant-velocity clamp counts as steady.
DEFAULT_STEADY_RTOL = 1e-7
#: Longest isometric hold or isometric-at-v=0 run before giving up, s.
MAX_ISOMETRIC_S = 60.0
#: ``--points N`` spreads velocities over [0, 0.95 Vmax], the range of Barclay et al. (1993).
FV_MAX_FRACTION_OF_VMAX = 0.95
#: Curve families for the converted muscles (see hill_mj.limbs.convert's docstring).
CURVES = ("mujoco", "hill")
#: The default: the converted muscle is the native one plus a compliant tendon and heat.
DEFAULT_CURVES = "mujoco"
