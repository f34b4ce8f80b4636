"""The slider muscle–tendon rig (``mtu.xml``) with one Hill muscle on its tendon."""

from __future__ import annotations

from pathlib import Path

import mujoco

from hill_mj.physics.energetics import HeatModel
from hill_mj.engine.model import ECCENTRIC_FORCE_RATIO, INTEGRATORS, add_muscle
from hill_mj.physics.params import Activation, HillParams

__all__ = ["XML_PATH", "JOINT", "TENDON", "MUSCLE", "REST_KEY", "CLAMP_ARMATURE", "spec", "compile_model"]

XML_PATH = Path(__file__).with_name("mtu.xml")
JOINT = "length"  # slide joint; qpos = MTU length in L0
TENDON = "mtu"  # fixed tendon on JOINT; its length is the MTU length
MUSCLE = "muscle"  # name of the Hill muscle the rig carries
REST_KEY = "rest"  # keyframe: MTU at L0, CE at its initial length, no heat
#: Armature of the slide joint in mtu.xml: the length-clamp motor's inertia. hill_mj.protocols.rig
#: engages it on the isotonic rig too while a clamp holds the length (the afterloaded hold).
CLAMP_ARMATURE = float(mujoco.MjSpec.from_file(str(XML_PATH)).joint(JOINT).armature)


def spec(
    params: HillParams,
    *,
    timestep_s: float = 0.001,
    integrator: str = "rk4",
    heat_model: HeatModel | None = None,
    load_mass: float | None = None,
    gravity_L0_s2: float = 981.0,
    activation: Activation | None = None,
) -> mujoco.MjSpec:
    """The rig as an MjSpec, with a Hill muscle of ``params`` (and ``heat_model``, default Hill 1938)
    on its tendon and a ``rest`` key.

    With ``load_mass`` the rig is turned for Hill's afterloaded (isotonic) experiment: the MTU
    hangs from the origin along -z with a mass of ``load_mass`` (model units: mN/mm² s²/L0) at its
    end, under gravity ``gravity_L0_s2`` (981 L0/s² is 9.81 m/s² for an MTU of L0 = 1 cm, the size
    of a mouse soleus), and the clamp motor's armature is gone (hill_mj.protocols.rig engages
    CLAMP_ARMATURE again while a clamp holds the length), so the muscle lifts a load of
    load_mass × gravity mN/mm².

    With ``activation`` the muscle has activation dynamics (its ctrl is the excitation) and, as a
    muscle that can relax must, the lengthening branch of :func:`hill_mj.engine.model.add_muscle`
    (``eccentric_force_ratio`` = :data:`~hill_mj.engine.model.ECCENTRIC_FORCE_RATIO`); without it (the
    default) the muscle is maximally active throughout, with Hill's hyperbola for lengthening too.
    """
    if not (isinstance(timestep_s, (int, float)) and 0 < timestep_s < float("inf")):
        raise ValueError(f"timestep_s = {timestep_s!r} s: must be positive and finite")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator = {integrator!r}: choose one of {', '.join(INTEGRATORS)}")
    s = mujoco.MjSpec.from_file(str(XML_PATH))
    s.option.timestep = float(timestep_s)
    s.option.integrator = INTEGRATORS[integrator]
    if load_mass is not None:
        if not (isinstance(load_mass, (int, float)) and 0 < load_mass < float("inf")):
            raise ValueError(f"load_mass = {load_mass!r}: must be positive and finite")
        end = s.body("end")
        end.pos = [0, 0, -1]
        joint = s.joint(JOINT)
        joint.axis = [0, 0, -1]
        joint.armature = 0.0
        s.geom("end").mass = float(load_mass)
        s.option.gravity = [0, 0, -float(gravity_L0_s2)]
    add_muscle(s, params, name=MUSCLE, tendon=TENDON, length_ref_L0=1.0, heat_model=heat_model, activation=activation,
               eccentric_force_ratio=ECCENTRIC_FORCE_RATIO if activation is not None else 0.0)
    s.add_key(name=REST_KEY, qpos=[1.0])
    return s


def compile_model(params: HillParams, **options) -> mujoco.MjModel:
    """The compiled rig; keyword options as for :func:`spec`."""
    return spec(params, **options).compile()
