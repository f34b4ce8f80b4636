"""The compiled kernel: built by the install, bit for bit the Python reference, usable by rollout."""

import mujoco
import numpy as np
import pytest
from mujoco import rollout

import hill_mj
from hill_mj import actuator, energetics, fast
from hill_mj.model import FORCE_LENGTH_SHAPE
from hill_mj.params import ACTIVATION_PRESETS
from conftest import slider_spec


def test_the_compiled_kernel_is_built_and_trusted():
    assert fast.available(), fast.why_unavailable()
    hill_mj.install()
    try:
        assert actuator.engine() == "compiled"
    finally:
        hill_mj.uninstall()


KINDS = [
    {},
    {"activation": ACTIVATION_PRESETS["edl"]},
    {"activation": ACTIVATION_PRESETS["soleus"], "force_length_shape": FORCE_LENGTH_SHAPE},
    {"heat_model": energetics.ShorteningHeat(25.0, velocity_coefficient=0.7)},
    {"heat_model": energetics.Umberger2003(0.5), "activation": ACTIVATION_PRESETS["edl"]},
]


def _mixed_model(integrator="Euler"):
    spec = slider_spec(len(KINDS), integrator)
    for i, kind in enumerate(KINDS):
        hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name=f"m{i}", tendon=f"mtu{i}", **kind)
    return spec.compile()


def _run(m, engine, steps=300):
    d = mujoco.MjData(m)
    excitation = [a for a in range(m.nu) if m.actuator_actnum[a] == 3]  # muscles with activation dynamics
    with hill_mj.installed(engine):
        for k in range(steps):
            d.ctrl[excitation] = 0.5 + 0.5 * np.sin(0.05 * k)
            d.qpos[:] = 1.0 - 0.3 * d.time
            d.qvel[:] = -0.3
            mujoco.mj_step(m, d)
    return d


@pytest.mark.parametrize("integrator", ["Euler", "RK4"])
def test_compiled_equals_python_bit_for_bit(integrator):
    m = _mixed_model(integrator)
    py, c = _run(m, "python"), _run(m, "compiled")
    np.testing.assert_array_equal(py.act, c.act)
    np.testing.assert_array_equal(py.act_dot, c.act_dot)
    np.testing.assert_array_equal(py.actuator_force, c.actuator_force)
    assert np.all(py.act != 0)


def test_a_whole_protocol_is_the_same_with_either_engine(monkeypatch):
    p = hill_mj.HillParams.soleus()
    traces = {}
    for engine in ("python", "compiled"):
        monkeypatch.setattr(actuator, "DEFAULT_ENGINE", engine)
        traces[engine] = hill_mj.isovelocity(p, 0.5, hold_s=0.3, duration_s=0.3)
    for field in ("force_mN_mm2", "ce_length_L0", "heat_density"):
        np.testing.assert_array_equal(getattr(traces["python"], field), getattr(traces["compiled"], field))


def test_rollout_over_many_initial_states_equals_stepping_one_by_one():
    m = _mixed_model()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    rng = np.random.default_rng(4)
    initial = []
    for _ in range(8):
        d = mujoco.MjData(m)
        d.qpos[:] = 1.0 + rng.uniform(-0.1, 0.05, m.nq)
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        initial.append(state)
    initial = np.array(initial)
    control = np.full((len(initial), 200, m.nu), 0.7)
    with hill_mj.installed("compiled"):
        states, _ = rollout.rollout(m, [mujoco.MjData(m) for _ in range(2)], initial, control)
        for b in range(len(initial)):
            d = mujoco.MjData(m)
            mujoco.mj_setState(m, d, initial[b], spec)
            for k in range(200):
                d.ctrl[:] = control[b, k]
                mujoco.mj_step(m, d)
                if k == 199:
                    final = np.empty(mujoco.mj_stateSize(m, spec))
                    mujoco.mj_getState(m, d, final, spec)
            np.testing.assert_array_equal(states[b, -1], final)
    assert np.any(states[:, -1, 1 + m.nq + m.nv:] != 0)  # the muscles moved their act


def test_engine_choice_is_checked():
    with pytest.raises(ValueError, match="engine = 'numba': choose one of auto, compiled, python"):
        hill_mj.install("numba")
