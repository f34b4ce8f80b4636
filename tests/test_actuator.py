"""The Hill callback (mjcb_act_dyn): formulas, statelessness, reset and state round trips, chaining,
several models."""

import contextlib
import ctypes
import gc

import mujoco
import numpy as np
import pytest

import hill_mj
from conftest import one_muscle_model, slider_spec
from hill_mj.engine import actuator
from hill_mj.physics import energetics, hill


def _set_state(m, d, length_L0, ce_length_L0):
    mu = hill_mj.muscle(m, "m")
    d.qpos[0] = length_L0
    d.act[mu.ce_adr] = mu.ce_length_ref_L0 - ce_length_L0  # CE shortening since reset
    return mu


@pytest.mark.parametrize("length, ce_length", [(1.0, 0.69), (1.0, 0.62), (0.95, 0.6), (1.02, 0.55)])
def test_force_and_rates_match_the_closed_form(params, length, ce_length):
    m = one_muscle_model(params)
    d = mujoco.MjData(m)
    mu = _set_state(m, d, length, ce_length)
    with hill_mj.installed():
        mujoco.mj_forward(m, d)
    P = params.alpha_mN_mm2_per_L0 * (length - ce_length - params.Lse0_L0)
    assert mu.force(d) == pytest.approx(P, rel=1e-13)
    v = float(hill.ce_velocity(params, P))
    assert d.act_dot[mu.ce_adr] == pytest.approx(v, rel=1e-13) and mu.ce_velocity(d) == d.act_dot[mu.ce_adr]
    # Hill 1938, never negative in the model (no heat absorbed by a fast stretch)
    assert d.act_dot[mu.heat_adr] == pytest.approx(max(float(energetics.heat_rate(params, v)), 0.0), rel=1e-13)
    assert mu.se_length(d) == pytest.approx(length - ce_length, rel=1e-14)


def test_slack_se_carries_no_force(params):
    m = one_muscle_model(params)
    d = mujoco.MjData(m)
    mu = _set_state(m, d, 0.9, 0.7)  # SE length 0.2 < Lse0 = 0.3
    with hill_mj.installed():
        mujoco.mj_forward(m, d)
    assert d.actuator_force[mu.actuator] == 0.0
    assert d.act_dot[mu.ce_adr] == pytest.approx(params.Vmax_L0_s, rel=1e-14)


def test_forward_is_idempotent(params):
    m = one_muscle_model(params)
    d = mujoco.MjData(m)
    with hill_mj.installed():
        for _ in range(50):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        first = (d.actuator_force.copy(), d.ctrl.copy(), d.act.copy(), d.act_dot.copy())
        mujoco.mj_forward(m, d)
        mujoco.mj_forward(m, d)
    for a, b in zip(first, (d.actuator_force, d.ctrl, d.act, d.act_dot)):
        np.testing.assert_array_equal(a, b)
    assert first[0][0] < 0  # the muscle is pulling


def test_reset_and_keyframe_restore_the_initial_state(params):
    from hill_mj.models import mtu

    m = mtu.compile_model(params)
    d = mujoco.MjData(m)
    fresh = mujoco.MjData(m)
    mu = hill_mj.muscle(m, mtu.MUSCLE)
    with hill_mj.installed():
        mujoco.mj_forward(m, fresh)
        for _ in range(100):
            mujoco.mj_step(m, d)
        assert mu.force(d) > 0 and mu.heat(d) > 0
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        for field in ("qpos", "qvel", "act", "ctrl", "actuator_force", "time"):
            np.testing.assert_array_equal(getattr(d, field), getattr(fresh, field), err_msg=field)
        assert mu.ce_length(d) == pytest.approx(params.Lce0_L0, rel=1e-15) and mu.force(d) == 0.0
        for _ in range(100):
            mujoco.mj_step(m, d)
        mujoco.mj_resetDataKeyframe(m, d, m.key(mtu.REST_KEY).id)
        mujoco.mj_forward(m, d)
        for field in ("qpos", "act", "actuator_force", "time"):
            np.testing.assert_array_equal(getattr(d, field), getattr(fresh, field), err_msg=field)


@pytest.mark.parametrize("integrator", ["Euler", "RK4", "implicitfast"])
def test_get_set_state_round_trips_a_run(params, integrator):
    m = one_muscle_model(params, integrator)
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, spec))

    def run(n):
        forces = []
        for _ in range(n):
            d.qpos[0] = 1.0 - 0.1 * d.time  # a length clamp, written each step
            d.qvel[0] = -0.1
            mujoco.mj_step(m, d)
            forces.append(d.actuator_force[0])
        return np.array(forces)

    with hill_mj.installed():
        run(200)
        mujoco.mj_getState(m, d, state, spec)
        first = run(300)
        mujoco.mj_setState(m, d, state, spec)
        second = run(300)
    np.testing.assert_array_equal(first, second)


def _with_user_actuator(params, integrator="Euler"):
    """A Hill muscle plus the user's own first-order filter, a user-dyntype actuator of theirs."""
    spec = slider_spec(1, integrator)
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0")
    spec.add_actuator(name="filter", trntype=mujoco.mjtTrn.mjTRN_TENDON, target="mtu0",
                      dyntype=mujoco.mjtDyn.mjDYN_USER, gainprm=[0.0] * 10)
    return spec.compile()


@pytest.mark.parametrize("integrator, calls_per_step", [("Euler", 1), ("implicitfast", 1), ("RK4", 4)])
def test_callback_calls_per_step(params, integrator, calls_per_step):
    # The callback is stateless, so being called 4 times per RK4 step is harmless; count to be sure
    # (through the user's callback, which hill_mj calls for the user's own actuator).
    m = _with_user_actuator(params, integrator)
    d = mujoco.MjData(m)
    calls = []
    mujoco.set_mjcb_act_dyn(lambda m_, d_, i: calls.append(i) or 0.0)
    with hill_mj.installed():
        for _ in range(10):
            mujoco.mj_step(m, d)
    mujoco.set_mjcb_act_dyn(None)
    assert calls == [m.actuator("filter").id] * (10 * calls_per_step)


def test_install_chains_and_restores_the_users_callbacks(params, engine):
    m = _with_user_actuator(params)
    d = mujoco.MjData(m)
    f = m.actuator("filter").id
    d.ctrl[f] = 2.0

    def user_dyn(m_, d_, i):  # the user's filter: act' = (u - act) / 0.1
        return (d_.ctrl[i] - d_.act[m_.actuator_actadr[i]]) / 0.1

    def user_control(m_, d_):  # and a control callback of theirs, which hill_mj never touches
        d_.ctrl[f] = 3.0

    mujoco.set_mjcb_act_dyn(user_dyn)
    mujoco.set_mjcb_control(user_control)
    hill_mj.install(engine)
    assert hill_mj.is_installed() and mujoco.get_mjcb_act_dyn() is not user_dyn
    assert mujoco.get_mjcb_control() is user_control
    mujoco.mj_forward(m, d)
    mu = hill_mj.muscle(m, "m")
    assert d.act_dot[m.actuator_actadr[f]] == pytest.approx(30.0)  # the user's dynamics, with their ctrl
    assert d.act_dot[mu.ce_adr] == pytest.approx(params.Vmax_L0_s, rel=1e-14)  # and hill_mj's
    hill_mj.uninstall()
    assert mujoco.get_mjcb_act_dyn() is user_dyn and not hill_mj.is_installed()
    mujoco.set_mjcb_act_dyn(None)
    mujoco.set_mjcb_control(None)


def test_chains_a_compiled_callback(params, engine):
    m = _with_user_actuator(params)
    d = mujoco.MjData(m)
    seen = []
    prototype = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int)
    compiled = prototype(lambda mp, dp, i: seen.append((mp, dp, i)) or 7.0)
    mujoco.set_mjcb_act_dyn(compiled)
    with hill_mj.installed(engine):
        mujoco.mj_forward(m, d)
    f = m.actuator("filter").id
    assert seen == [(m._address, d._address, f)]  # called for the user's actuator only
    assert d.act_dot[m.actuator_actadr[f]] == 7.0
    assert d.act_dot[hill_mj.muscle(m, "m").ce_adr] == pytest.approx(params.Vmax_L0_s, rel=1e-14)
    assert mujoco.get_mjcb_act_dyn() is compiled
    mujoco.set_mjcb_act_dyn(None)


def test_nested_install(params):
    with hill_mj.installed():
        ours = mujoco.get_mjcb_act_dyn()
        with hill_mj.installed():
            assert mujoco.get_mjcb_act_dyn() is ours
        assert mujoco.get_mjcb_act_dyn() is ours
    assert mujoco.get_mjcb_act_dyn() is None


def test_uninstall_refuses_to_clobber_a_later_callback():
    hill_mj.install()
    later = lambda m, d, i: 0.0  # noqa: E731
    mujoco.set_mjcb_act_dyn(later)
    with pytest.raises(RuntimeError, match="mjcb_act_dyn was replaced after hill_mj installed"):
        hill_mj.uninstall()
    assert mujoco.get_mjcb_act_dyn() is later
    mujoco.set_mjcb_act_dyn(None)
    hill_mj.engine.actuator._installed.clear()


def test_uninstall_without_install():
    with pytest.raises(RuntimeError, match="not installed"):
        hill_mj.uninstall()


def _clamped_forces(m, d, steps):
    forces = []
    for _ in range(steps):
        d.qpos[0] = 1.0 - 0.2 * d.time
        d.qvel[0] = -0.2
        mujoco.mj_step(m, d)
        forces.append(d.actuator_force[0])
    return np.array(forces)


def test_two_models_in_one_process():
    # Different muscles, integrators and time steps, stepped alternately, match each stepped alone.
    ma = one_muscle_model(hill_mj.HillParams.soleus(), "RK4")
    mb = one_muscle_model(hill_mj.HillParams.edl(), "Euler")
    mb.opt.timestep = 0.0005
    with hill_mj.installed():
        alone_a = _clamped_forces(ma, mujoco.MjData(ma), 300)
        alone_b = _clamped_forces(mb, mujoco.MjData(mb), 300)
        da, db = mujoco.MjData(ma), mujoco.MjData(mb)
        together_a, together_b = [], []
        for _ in range(300):
            together_a.append(_clamped_forces(ma, da, 1)[0])
            together_b.append(_clamped_forces(mb, db, 1)[0])
    np.testing.assert_array_equal(alone_a, together_a)
    np.testing.assert_array_equal(alone_b, together_b)
    assert not np.array_equal(alone_a, alone_b)


def _many_muscle_model(n):
    spec = slider_spec(n)
    base = hill_mj.HillParams.edl()
    for i in range(n):
        p = base.replace(P0=150.0 + 10 * i, a=40.0 + i, b=1.0 + 0.1 * i, alpha=2000.0 + 50 * i, k=10.0 * i)
        hill_mj.add_muscle(spec, p, name=f"m{i}", tendon=f"mtu{i}")
    return spec.compile()


@pytest.mark.parametrize("n", [3, 40])
def test_every_muscle_of_a_model_is_updated(n):
    m = _many_muscle_model(n)
    d = mujoco.MjData(m)
    d.qpos[:] = np.linspace(0.95, 1.03, n)
    with hill_mj.installed():
        for _ in range(5):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
    for mu in hill_mj.muscles(m):
        P = max(mu.params.alpha_mN_mm2_per_L0 * (mu.length(d) - mu.ce_length(d) - mu.params.Lse0_L0), 0.0)
        v = float(hill.ce_velocity(mu.params, P))
        assert mu.force(d) == pytest.approx(P, rel=1e-12, abs=1e-12)
        assert d.act_dot[mu.ce_adr] == pytest.approx(v, rel=1e-13)
        assert d.act_dot[mu.heat_adr] == pytest.approx(float(energetics.heat_rate(mu.params, v)), rel=1e-13)


def test_model_without_hill_muscles_is_left_alone(engine):
    # A model with only the user's own user-dyntype actuator (no callback of theirs): stepping it
    # with hill_mj installed gives the very states of stepping it without.
    spec = slider_spec(1)
    spec.add_actuator(name="filter", trntype=mujoco.mjtTrn.mjTRN_TENDON, target="mtu0",
                      dyntype=mujoco.mjtDyn.mjDYN_USER, gainprm=[1.0] + [0.0] * 9)
    m = spec.compile()
    runs = []
    for install in (False, True):
        d = mujoco.MjData(m)
        d.act[:] = 0.5
        with hill_mj.installed(engine) if install else contextlib.nullcontext():
            for _ in range(20):
                mujoco.mj_step(m, d)
        runs.append((d.qpos.copy(), d.act.copy(), d.act_dot.copy()))
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
    assert runs[0][0][0] != 1.0  # the actuator's force (gain 1 x act 0.5) moved the slider


def test_cache_entry_dies_with_its_data(params):
    m = one_muscle_model(params)
    d = mujoco.MjData(m)
    hill_mj.update(m, d)
    key = id(d)
    assert key in actuator._cache
    del d
    gc.collect()
    assert key not in actuator._cache


def test_forget_rereads_the_model(params):
    m = one_muscle_model(params)
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "m")
    hill_mj.update(m, d)
    v_before = d.act_dot[mu.ce_adr]
    m.numeric_data[1 + 2] *= 2.0  # b, the third field of the record, doubled: Vmax doubles
    m.actuator_dynprm[0, 3] *= 2.0  # and its copy among the callback's constants
    hill_mj.update(m, d)
    assert d.act_dot[mu.ce_adr] == v_before  # cached
    hill_mj.forget(d)
    hill_mj.update(m, d)
    assert d.act_dot[mu.ce_adr] == pytest.approx(2 * v_before, rel=1e-14)
