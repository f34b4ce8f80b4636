"""Shared fixtures: presets, inline MJCF models, and a guard that no test leaks a callback."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.engine import fast

PRESET_NAMES = tuple(hill_mj.PRESETS)

# A slider MTU written inline, as MuJoCo's own tests do: joint qpos = tendon length (ref = 1).
SLIDER_XML = """
<mujoco>
  <option timestep="0.001" integrator="{integrator}" gravity="0 0 0"/>
  <worldbody>
    <body name="end{i}" pos="1 {y} 0">
      <joint name="slide{i}" type="slide" axis="1 0 0" ref="1" armature="1e9"/>
      <geom size="0.02" mass="0.001"/>
    </body>
  </worldbody>
  <tendon>
    <fixed name="mtu{i}"><joint joint="slide{i}" coef="1"/></fixed>
  </tendon>
</mujoco>
"""


def slider_spec(n: int = 1, integrator: str = "Euler") -> mujoco.MjSpec:
    """``n`` independent slider MTUs (bodies end0.., joints slide0.., tendons mtu0..), no actuators."""
    spec = mujoco.MjSpec.from_string(SLIDER_XML.format(i=0, y=0, integrator=integrator))
    for i in range(1, n):
        body = spec.worldbody.add_body(name=f"end{i}", pos=[1, 0.1 * i, 0])
        body.add_joint(name=f"slide{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], ref=1.0, armature=1e9)
        body.add_geom(size=[0.02, 0, 0], mass=0.001)
        spec.add_tendon(name=f"mtu{i}").wrap_joint(f"slide{i}", 1.0)
    return spec


def state_model(states: dict) -> tuple[mujoco.MjModel, hill_mj.HillParams]:
    """One EDL muscle per slider for each entry ``name: (add_muscle options, ...)`` of ``states``."""
    spec = slider_spec(len(states))
    p = hill_mj.HillParams.edl()
    for i, (name, (options, *_)) in enumerate(states.items()):
        hill_mj.add_muscle(spec, p, name=name, tendon=f"mtu{i}", **options)
    return spec.compile(), p


def at_states(states: dict, engine: str) -> tuple[mujoco.MjModel, hill_mj.HillParams, mujoco.MjData]:
    """:func:`state_model` with each muscle put at its state ``(options, MTU length, CE shortening s,
    activation or None, excitation)`` and one mj_forward under ``engine``: (model, params, data)."""
    m, p = state_model(states)
    d = mujoco.MjData(m)
    for i, (name, (_, length, s, a, u)) in enumerate(states.items()):
        mu = hill_mj.muscle(m, name)
        d.qpos[i] = length
        d.act[mu.ce_adr] = s
        if a is not None:
            d.act[mu.activation_adr], d.ctrl[mu.actuator] = a, u
    with hill_mj.installed(engine):
        mujoco.mj_forward(m, d)
    return m, p, d


def one_muscle_model(params: hill_mj.HillParams, integrator: str = "Euler") -> mujoco.MjModel:
    spec = slider_spec(1, integrator)
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0")
    return spec.compile()


def isometric_rise(m: mujoco.MjModel, mu, dt: float):
    """The slider MTU of ``m`` held at length 1, muscle ``mu`` (excitation-driven) from rest to full excitation,
    stepped by ``dt`` for 0.1 s: (the initial fibre length m, times s and tendon forces N
    every 2 ms)."""
    d = mujoco.MjData(m)
    d.ctrl[0] = 0.0
    hill_mj.relax(m, d)
    l0 = mu.ce_length_m(d)
    d.ctrl[0] = 1.0
    every = round(0.002 / dt)
    times, forces = [], []
    with hill_mj.installed():
        for k in range(round(0.1 / dt)):
            mujoco.mj_step(m, d)
            d.qpos[0], d.qvel[0] = 1.0, 0.0
            if (k + 1) % every == 0:
                mujoco.mj_fwdPosition(m, d)
                times.append((k + 1) * dt)
                forces.append(mu.force_N(d))
    return l0, np.array(times), np.array(forces)


@pytest.fixture(scope="module")
def osim():
    """The opensim module, quiet (warnings only, no opensim.log); the test skipped without it."""
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()  # OpenSim would write opensim.log into the working directory
    osim.Logger.setLevelString("warn")
    return osim


@pytest.fixture(params=PRESET_NAMES)
def preset_name(request) -> str:
    return request.param


@pytest.fixture
def params(preset_name) -> hill_mj.HillParams:
    return hill_mj.preset(preset_name)


@pytest.fixture(params=["python", "compiled"])
def engine(request) -> str:
    """Each of hill_mj's engines. The compiled one is built by the install, so its absence fails
    the test rather than skipping it."""
    if request.param == "compiled" and not fast.available():
        pytest.fail(f"the compiled kernel is not available: {fast.why_unavailable()}")
    return request.param


@pytest.fixture(autouse=True)
def no_leftover_callback():
    """Every test starts and ends with MuJoCo's act_dyn and control slots empty."""
    mujoco.set_mjcb_act_dyn(None)
    mujoco.set_mjcb_control(None)
    yield
    leftover = mujoco.get_mjcb_act_dyn(), mujoco.get_mjcb_control()
    mujoco.set_mjcb_act_dyn(None)
    mujoco.set_mjcb_control(None)
    hill_mj.engine.actuator._installed.clear()
    assert leftover == (None, None), f"a test left (mjcb_act_dyn, mjcb_control) = {leftover!r} installed"
