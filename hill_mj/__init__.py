"""hill_mj: the classical Hill muscle–tendon model as a real actuator in stock MuJoCo.

Quick start::

    import hill_mj
    trace = hill_mj.isometric(hill_mj.HillParams.soleus(), duration_s=2.0)
    trace.to_csv("soleus_isometric.csv")

The pieces, bottom to top: :mod:`~hill_mj.units`, :mod:`~hill_mj.params`, :mod:`~hill_mj.hill`
(closed forms), :mod:`~hill_mj.curves` (curve families), :mod:`~hill_mj.energetics`;
:mod:`~hill_mj.model` (MjSpec), :mod:`~hill_mj.actuator` (the callback), :mod:`~hill_mj.plugin`
(the model marker and health check), :mod:`~hill_mj.clamps`; :mod:`~hill_mj.attach`,
:mod:`~hill_mj.convert`, :mod:`~hill_mj.compare` (limb models); :mod:`~hill_mj.protocols`, :mod:`~hill_mj.workloop`;
:mod:`~hill_mj.trace`, :mod:`~hill_mj.recording`; :mod:`~hill_mj.cli`, :mod:`~hill_mj.view`.
"""

from hill_mj import curves, energetics, hill, plugin, units  # plugin: registers hill_mj's MuJoCo plugin
from hill_mj._io import OutputError
from hill_mj.actuator import act_dyn, forget, install, installed, is_installed, uninstall, update
from hill_mj.attach import AttachedMuscle, attach_muscle
from hill_mj.convert import convert_muscles, load, save
from hill_mj.clamps import ClampError, ConstantVelocity, Isometric, LengthTrajectory, Sinusoid
from hill_mj.curves import MuJoCoCurves
from hill_mj.model import ModelError, Muscle, add_muscle, check_time_step, muscle, muscles, relax
from hill_mj.params import ACTIVATION_PRESETS, PRESETS, Activation, HillParams, ParameterError, preset
from hill_mj.protocols import (
    NotSettledError,
    ProtocolError,
    Simulation,
    SimulationError,
    force_velocity,
    isometric,
    isotonic,
    isovelocity,
    velocities_for_points,
)
from hill_mj.trace import ForceVelocityCurve, Trace
from hill_mj.workloop import WorkLoop, work_loop

__version__ = "0.1.0"

__all__ = [
    # physics without MuJoCo
    "units",
    "plugin",
    "hill",
    "energetics",
    "curves",
    "MuJoCoCurves",
    "HillParams",
    "PRESETS",
    "preset",
    "Activation",
    "ACTIVATION_PRESETS",
    # MuJoCo binding
    "add_muscle",
    "attach_muscle",
    "AttachedMuscle",
    "convert_muscles",
    "save",
    "load",
    "muscles",
    "muscle",
    "Muscle",
    "relax",
    "check_time_step",
    "act_dyn",
    "update",
    "install",
    "uninstall",
    "installed",
    "is_installed",
    "forget",
    # clamps and protocols
    "Isometric",
    "ConstantVelocity",
    "LengthTrajectory",
    "Sinusoid",
    "Simulation",
    "isometric",
    "isovelocity",
    "isotonic",
    "force_velocity",
    "velocities_for_points",
    "work_loop",
    # results
    "Trace",
    "ForceVelocityCurve",
    "WorkLoop",
    # errors
    "ParameterError",
    "ModelError",
    "ClampError",
    "ProtocolError",
    "SimulationError",
    "NotSettledError",
    "OutputError",
]
