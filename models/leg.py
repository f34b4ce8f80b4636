"""The planar walker (``leg.xml``) with MuJoCo's own muscles, and the same walker converted to hill_mj.

The native model is the "original" of a conversion: 20 ``<muscle>`` actuators on spatial tendons,
floor contacts, two shoulder position servos and a lumbar motor. :func:`hill_spec` converts every
muscle with :func:`hill_mj.convert_muscles`, leaving the other actuators as they are.
"""

from __future__ import annotations

from pathlib import Path

import mujoco

from hill_mj.limbs.convert import convert_muscles

__all__ = ["XML_PATH", "MUSCLES", "OTHER_ACTUATORS", "native_spec", "hill_spec"]

XML_PATH = Path(__file__).with_name("leg.xml")
_LEG = ("iliopsoas", "gluteus", "hamstrings", "rectus_femoris", "vasti", "biceps_short", "gastrocnemius", "soleus",
        "tibialis")
#: The muscles, in actuator order.
MUSCLES = ("erector_spinae", "rectus_abdominis") + tuple(f"{m}_l" for m in _LEG) + tuple(f"{m}_r" for m in _LEG)
OTHER_ACTUATORS = ("shoulder_l", "shoulder_r", "lumbar_assist")


def native_spec(*, timestep_s: float | None = None) -> mujoco.MjSpec:
    """The walker with MuJoCo's muscles (rigid tendons)."""
    s = mujoco.MjSpec.from_file(str(XML_PATH))
    if timestep_s is not None:
        s.option.timestep = timestep_s
    return s


def hill_spec(*, fiber: str = "edl", force_length: bool = True, timestep_s: float | None = None) -> mujoco.MjSpec:
    """The walker with every muscle a hill_mj muscle (compliant tendon, heat, same names and order)."""
    s = native_spec(timestep_s=timestep_s)
    convert_muscles(s, fiber=fiber, force_length=force_length)
    return s
