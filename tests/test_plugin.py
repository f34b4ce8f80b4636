"""The hill_mj plugin: plain MuJoCo refuses Hill models, stepping without the update fails, the health check."""

import subprocess
import sys
import warnings

import mujoco
import mujoco.rollout
import numpy as np
import pytest

import hill_mj
from hill_mj.engine import plugin
from conftest import slider_spec

EXPLAINED = "load it with hill_mj.load(path), or step it inside `with hill_mj.installed():`"


def rig(n=1, stiffness=1.0, **options):
    """``n`` slider muscles m0.. (EDL), the SE ``stiffness`` times as stiff as the preset's."""
    spec = slider_spec(n)
    p = hill_mj.HillParams.edl()
    p = p.replace(alpha=p.alpha_mN_mm2_per_L0 * stiffness)
    for i in range(n):
        hill_mj.add_muscle(spec, p, name=f"m{i}", tendon=f"mtu{i}", **options)
    return spec


def steps(m, d, n):
    for _ in range(n):
        mujoco.mj_step(m, d)


def caught_steps(m, d, n):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        steps(m, d, n)
    return [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]


def test_the_plugin_is_built_and_registered():
    assert plugin.available(), plugin.why_unavailable()


def test_every_hill_model_carries_one_marker():
    spec = rig(2)
    assert [(p.name, p.plugin_name) for p in spec.plugins] == [(plugin.INSTANCE, plugin.NAME)]
    plugin.add_marker(spec)
    assert len(spec.plugins) == 1
    assert spec.compile().nplugin == 1
    assert plugin.NAME in spec.to_xml()


def test_plain_mujoco_refuses_a_saved_hill_model_and_says_how_to_open_it(tmp_path):
    path = tmp_path / "hill.xml"
    path.write_text(plugin.header_comment() + rig().to_xml())
    script = (f"import sys, mujoco\nmujoco.MjModel.from_xml_path({str(path)!r})\n"
              f"assert 'hill_mj' not in sys.modules\n")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert run.returncode != 0
    assert ("XML Error: plugin hill_mj (Hill muscles: pip install hill_mj, then open the model with "
            "hill_mj.load(path) or hill-mj view FILE) not found") in run.stderr
    assert "hill_mj" in sys.modules  # and here, with hill_mj imported, it loads
    assert mujoco.MjModel.from_xml_path(str(path)).nplugin == 1


def test_without_the_marker_plain_mujoco_loads_it(tmp_path):
    path = tmp_path / "stripped.xml"
    path.write_text(plugin.strip_marker_xml(rig().to_xml()))
    run = subprocess.run([sys.executable, "-c", f"import mujoco; print(mujoco.MjModel.from_xml_path({str(path)!r}).nu)"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "1"
    spec = rig()
    plugin.strip_marker(spec)
    assert not plugin.has_marker(spec) and spec.compile().nplugin == 0


def test_stepping_without_the_update_fails_with_how_to_load_it():
    m = rig().compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # evaluating is harmless; integrating dead muscles is not
    with pytest.raises(mujoco.FatalError, match=r"Hill muscles \('m0', \.\.\.\), and hill_mj's update is not "
                                                r"installed, so they would be dead") as failure:
        mujoco.mj_step(m, d)
    assert EXPLAINED in str(failure.value) and "hill-mj view FILE" in str(failure.value)
    with hill_mj.installed():
        pass
    with pytest.raises(mujoco.FatalError, match="not installed"):  # and again after uninstalling
        mujoco.mj_step(m, d)


def test_another_act_dyn_callback_is_not_hill_mjs_update():
    m = rig().compile()
    d = mujoco.MjData(m)
    with hill_mj.installed("compiled"):
        mujoco.mj_step(m, d)
        ours = mujoco.get_mjcb_act_dyn()
        mujoco.set_mjcb_act_dyn(None)
        with pytest.raises(mujoco.FatalError, match="not installed"):
            mujoco.mj_step(m, d)
        mujoco.set_mjcb_act_dyn(ours)


def test_a_stable_run_steps_without_a_word(engine):
    spec = rig(2, activation=hill_mj.ACTIVATION_PRESETS["edl"], eccentric_force_ratio=1.8)
    m = spec.compile()
    d = mujoco.MjData(m)
    d.ctrl[:] = 1.0
    with hill_mj.installed(engine):
        assert caught_steps(m, d, 500) == []
    assert -d.actuator_force[0] > 0.9 * hill_mj.HillParams.edl().P0_mN_mm2  # alive


def test_chatter_warns_once_per_muscle():
    m = rig(2, stiffness=150.0).compile()  # a fibre-tendon loop 2.2x faster than the 1 ms Euler step
    d = mujoco.MjData(m)
    with hill_mj.installed():
        messages = caught_steps(m, d, 200)
        assert len(messages) == 2
        for name, message in zip(("m0", "m1"), messages):
            assert message.startswith(f"hill_mj: Hill muscle '{name}' at t = 0.0")
            assert "its force chatters" in message and "use a shorter time step" in message
        mujoco.mj_resetData(m, d)  # a new run warns again
        assert len(caught_steps(m, d, 20)) == 2


def test_chatter_raises_or_is_ignored_as_asked():
    m = rig(1, stiffness=150.0).compile()
    d = mujoco.MjData(m)
    with hill_mj.installed(on_fault="raise"):
        with pytest.raises(mujoco.FatalError, match=r"Hill muscle 'm0' at t = .* its force chatters, swinging by"):
            steps(m, d, 200)
    mujoco.mj_resetData(m, d)
    with hill_mj.installed(on_fault="ignore"):
        assert caught_steps(m, d, 200) == []
    assert d.time == pytest.approx(0.2)


def test_a_force_beyond_what_the_fibres_can_carry():
    m = rig(1, eccentric_force_ratio=1.8).compile()
    d = mujoco.MjData(m)
    d.act[-1] = 0.5  # the SE stretched by 0.5 L0: 5 P0, far beyond the eccentric plateau 1.8 P0
    with hill_mj.installed():
        (message,) = caught_steps(m, d, 3)
    P0 = hill_mj.HillParams.edl().P0_mN_mm2
    bound = P0 * (1.8 * 1.05 + 0.01)  # the plateau, 5 % and 1 % of F0 (F = 1 N per mN/mm² in the rig)
    assert f"Hill muscle 'm0' at t = 0.001 s: its force {5 * P0:g} N is beyond the {bound:g} N its fibres" in message


def test_a_non_finite_state():
    m = rig(1).compile()
    d = mujoco.MjData(m)
    d.act[0] = np.nan
    with hill_mj.installed():
        messages = caught_steps(m, d, 3)
    assert any("Hill muscle 'm0' at t = 0.001 s: its state is not finite (act[0] = nan)" in s for s in messages)


def test_warnings_as_errors_fail_the_step():
    m = rig(1, stiffness=150.0).compile()
    d = mujoco.MjData(m)
    with hill_mj.installed(), warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(mujoco.FatalError, match="chatters"):
            steps(m, d, 200)


def test_on_fault_must_be_a_mode():
    with pytest.raises(ValueError, match=r"on_fault = 'loud' is not allowed: choose one of 'ignore', 'warn', 'raise'"):
        hill_mj.install(on_fault="loud")
    assert not hill_mj.is_installed()


def test_rollout_threads_check_and_warn_too():
    m = rig(1, stiffness=150.0).compile()
    d = mujoco.MjData(m)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(m, full))
    mujoco.mj_getState(m, d, state, full)
    with hill_mj.installed("compiled"), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        states, _ = mujoco.rollout.rollout(m, [mujoco.MjData(m) for _ in range(2)], np.tile(state, (4, 1)), nstep=50)
        steps(m, d, 50)
    assert sum("chatters" in str(w.message) for w in caught) == 4 + 1
    final = np.empty_like(state)
    mujoco.mj_getState(m, d, final, full)
    np.testing.assert_array_equal(states[:, -1], np.tile(final, (4, 1)))  # the plugin state too, bit for bit


def test_without_the_plugin_a_marked_model_still_loads(tmp_path, monkeypatch):
    path = tmp_path / "hill.xml"
    path.write_text(plugin.header_comment() + rig().to_xml())
    assert plugin.model_from_xml_path(path).nplugin == 1
    monkeypatch.setattr(plugin, "available", lambda: False)
    m = plugin.model_from_xml_path(path)
    assert m.nplugin == 0 and m.nu == 1
    spec = rig()
    assert not plugin.has_marker(spec)  # nor do new models get one


def test_a_degroote_force_beyond_what_the_fibres_can_carry():
    # De Groote's FV grows without bound, so the bound is the force at the speed limit: F0 (FV(1000) +
    # beta 1000 + FP(l)), FP(l) = 0 for a fibre shortened below 0.2 Lopt. The SE stretched by 100 L0 cannot
    # relax within a step (the fibre lengthens by at most 1000 vmax dt).
    from hill_mj.physics.curves import DEGROOTE_SPEED_LIMIT, DeGrooteCurves, degroote_force_velocity

    p = hill_mj.HillParams.edl()
    lopt = 1.0 - p.Lse0_L0
    curves = DeGrooteCurves(max_contraction_velocity=p.Vmax_L0_s / lopt, fiber_damping=0.01)
    m = rig(1, curves="degroote2016", implicit=True, degroote_curves=curves).compile()
    d = mujoco.MjData(m)
    d.act[-1] = 100.0
    with hill_mj.installed():
        (message,) = caught_steps(m, d, 1)
    assert d.act[-1] > 90.0  # the fibre still far shorter than 0.2 Lopt: no passive force
    plateau = float(degroote_force_velocity(DEGROOTE_SPEED_LIMIT)) + 0.01 * DEGROOTE_SPEED_LIMIT
    bound = p.P0_mN_mm2 * (plateau * 1.05 + 0.01)
    assert f"its force {-d.actuator_force[0]:g} N is beyond the {bound:g} N its fibres can carry" in message


def test_a_thelen_force_beyond_what_the_fibres_can_carry():
    # Thelen's lengthening curve goes on as a line beyond t Flen, so the bound is the force at the speed
    # limit at full activation (the largest at any activation: it scales with a / (0.25 + 0.75 a)):
    # F0 (FV(1000) + FP(l)), FV the forward curve, FP = 0 for a fibre shorter than Lopt. The SE stretched
    # by 1e4 L0 cannot relax within a step; by 0.5 L0 (5 F0) the fibre yields within the bound, unreported.
    from hill_mj.physics.curves import THELEN_SPEED_LIMIT, ThelenCurves, thelen_force_velocity

    p = hill_mj.HillParams.edl()
    lopt = 1.0 - p.Lse0_L0
    curves = ThelenCurves(max_contraction_velocity=p.Vmax_L0_s / lopt, Af=p.a_mN_mm2 / p.P0_mN_mm2, Flen=1.6)
    m = rig(1, curves="thelen2003", implicit=True, thelen_curves=curves).compile()
    d = mujoco.MjData(m)
    d.act[-1] = 0.5
    with hill_mj.installed():
        assert caught_steps(m, d, 1) == []
    mujoco.mj_resetData(m, d)
    d.act[-1] = 1e4
    with hill_mj.installed():
        (message,) = caught_steps(m, d, 1)
    assert d.act[-1] > 0.9e4  # the fibre still far shorter than Lopt: no passive force
    bound = p.P0_mN_mm2 * (float(thelen_force_velocity(THELEN_SPEED_LIMIT, 1.0, curves)) * 1.05 + 0.01)
    assert f"its force {-d.actuator_force[0]:g} N is beyond the {bound:g} N its fibres can carry" in message


def test_a_millard_force_beyond_what_the_fibres_can_carry():
    # Millard's damped fibre carries at most F0 (fmaxE + beta 1000) at the speed limit, plus its passive force,
    # which is at most 1 up to 1 + e_P and on its line of slope 2/e_P beyond (so 1 for a fibre shorter than that).
    # The SE stretched by 100 L0 (the MTU, not the fibre: a fibre set shorter than OpenSim's shortest is raised to
    # it within the step, as OpenSim's clampFiberLength) cannot relax within a step of 10 us: the fibre lengthens
    # by at most MILLARD_SPEED_LIMIT vmax dt = 0.058 L0, staying short of 1 + e_P. (Without the family's own
    # bound the check read Millard's slots as the hill family's: fmaxE plus MuJoCo's passive curve, 1.75 P0 here,
    # below what the damped fibre carries when stretched fast.)
    from hill_mj.physics.curves import MillardCurves

    p = hill_mj.HillParams.edl()
    lopt = 1.0 - p.Lse0_L0
    curves = MillardCurves(max_contraction_velocity=p.Vmax_L0_s / lopt)
    m = rig(1, curves="millard2012", implicit=True, millard_curves=curves).compile()
    d = mujoco.MjData(m)
    d.act[-1] = 0.01
    with hill_mj.installed():
        assert caught_steps(m, d, 3) == []  # a working muscle: unreported
    mujoco.mj_resetData(m, d)
    d.qpos[0] += 100.0
    m.opt.timestep = 1e-5
    with hill_mj.installed():
        (message,) = caught_steps(m, d, 1)
    bound = p.P0_mN_mm2 * ((1.4 + 0.1 * 1000.0 + 1.0) * 1.05 + 0.01)
    assert f"its force {-d.actuator_force[0]:g} N is beyond the {bound:g} N its fibres can carry" in message


def test_every_public_name_loads_first_in_a_fresh_interpreter():
    # hill_mj's import hook registers the plugin while MuJoCo is being imported; a name whose module
    # imports MuJoCo (hill_mj.ModelError, first thing in a session) once hit a circular import there.
    import subprocess
    import sys

    import hill_mj

    first = {}  # one name per module behind hill_mj's lazy names: the first access imports the module
    for name in hill_mj.__all__:
        first.setdefault(hill_mj._WHERE.get(name, "hill_mj"), name)
    assert "hill_mj.engine.model" in first
    for module, name in first.items():
        run = subprocess.run([sys.executable, "-c", f"import hill_mj; hill_mj.{name}"], capture_output=True, text=True)
        assert run.returncode == 0, f"hill_mj.{name} ({module}): {run.stderr.strip().splitlines()[-1]}"
