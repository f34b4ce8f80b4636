"""The single-joint arm (``elbow.xml``) with a Hill flexor and extensor on its wrapping tendons."""

from __future__ import annotations

from pathlib import Path

import mujoco

from hill_mj.limbs.attach import attach_muscle, tendon_lengths_at_reset

__all__ = ["XML_PATH", "JOINT", "FLEXOR", "EXTENSOR", "MUSCLES", "spec", "compile_model"]

XML_PATH = Path(__file__).with_name("elbow.xml")
JOINT = "elbow"  # hinge; 0 = forearm horizontal (90 degrees of flexion), positive flexes
FLEXOR = "flexor"  # on tendon flexor_path, in front of the elbow
EXTENSOR = "extensor"  # on tendon extensor_path, behind it
#: name -> (tendon, fibre preset, F0 [N], optimal fibre length [m]). The tendon slack length is
#: the tendon's length at the initial pose minus the optimal fibre length, so both muscles start
#: at their optimal length.
MUSCLES = {
    FLEXOR: ("flexor_path", "edl", 800.0, 0.12),
    EXTENSOR: ("extensor_path", "soleus", 1000.0, 0.10),
}


def spec(*, load_kg: float = 2.0, force_length: bool = True, timestep_s: float = 0.001) -> mujoco.MjSpec:
    """The arm with ``load_kg`` in the hand and its two Hill muscles (fibre activation dynamics)."""
    if not (isinstance(load_kg, (int, float)) and load_kg >= 0):
        raise ValueError(f"load_kg = {load_kg!r} kg: must be >= 0")
    s = mujoco.MjSpec.from_file(str(XML_PATH))
    s.option.timestep = timestep_s
    s.geom("load").mass = float(load_kg) if load_kg > 0 else 1e-6
    lengths = tendon_lengths_at_reset(s)
    for name, (tendon, fiber, force, optimal) in MUSCLES.items():
        attach_muscle(s, name=name, tendon=tendon, fiber=fiber, max_force_N=force, optimal_length_m=optimal,
                      tendon_slack_length_m=lengths[tendon] - optimal, force_length=force_length,
                      tendon_length_m=lengths[tendon])
    return s


def compile_model(**options) -> mujoco.MjModel:
    """The compiled arm; keyword options as for :func:`spec`."""
    return spec(**options).compile()
