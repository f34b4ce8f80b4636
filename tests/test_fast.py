"""The compiled kernel: built by the install, bit for bit the Python reference, usable by rollout."""

import math

import mujoco
import numpy as np
import pytest
from mujoco import rollout

import hill_mj
from hill_mj.engine import actuator, fast
from hill_mj.physics import energetics
from hill_mj.physics.curves import MILLARD_FL_MIN_ACTIVE, DeGrooteCurves, MillardCurves, MuJoCoCurves, ThelenCurves
from hill_mj.engine.model import FORCE_LENGTH_SHAPE
from hill_mj.physics.pennation import PENNATION_COT_MAX
from hill_mj.physics.params import ACTIVATION_PRESETS, Activation, HillParams
from hill_mj.physics.pennation import MIN_PENNATION_COS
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
    # Umberger with OpenSim's options where they act: fibres beyond Lopt (force-length dependence),
    # partial excitation (recruitment); and with them off
    {"heat_model": energetics.Umberger2003(0.4), "activation": ACTIVATION_PRESETS["soleus"],
     "force_length_shape": FORCE_LENGTH_SHAPE, "optimal_length_L0": 0.6, "eccentric_force_ratio": 1.8},
    {"heat_model": energetics.Umberger2003(0.4, fiber_length_dependence=False, use_bhargava_recruitment_model=False,
                                           include_negative_mechanical_work=False),
     "activation": ACTIVATION_PRESETS["soleus"], "force_length_shape": FORCE_LENGTH_SHAPE, "optimal_length_L0": 0.6},
    {"heat_model": energetics.Bhargava2004(0.4, use_force_dependent_shortening_prop_constant=True), "curves": "mujoco",
     "implicit": True, "activation": ACTIVATION_PRESETS["soleus"], "optimal_length_L0": 0.6},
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


# --- every curve family and update option, bit for bit over whole runs ------------------------------

EDL = ACTIVATION_PRESETS["edl"]
FEATURES = {
    "mujoco-fvmax1.0": {"curves": "mujoco", "implicit": True, "mujoco_curves": MuJoCoCurves(fvmax=1.0)},
    "mujoco-fvmax1.4": {"curves": "mujoco", "implicit": True, "mujoco_curves": MuJoCoCurves(fvmax=1.4)},
    "mujoco-offset-fvmax1.0": {"curves": "mujoco", "implicit": True,
                               "mujoco_curves": MuJoCoCurves(fvmax=1.0, length_offset=0.15)},  # fibre at 1.15 Lopt
    "mujoco-offset-fvmax1.4": {"curves": "mujoco", "implicit": True,
                               "mujoco_curves": MuJoCoCurves(fvmax=1.4, length_offset=-0.1), "optimal_length_L0": 0.6},  # 1.07
    "hill-passive": {"mujoco_curves": MuJoCoCurves(fpmax=1.3, lmax=1.4), "eccentric_force_ratio": 1.8,
                     "optimal_length_L0": 0.65},
    "hill-passive-implicit": {"mujoco_curves": MuJoCoCurves(fpmax=1.3, lmax=1.4), "implicit": True,
                              "force_length_shape": FORCE_LENGTH_SHAPE, "optimal_length_L0": 0.65},
    "hill-implicit": {"implicit": True},
    "hill-implicit-eccentric": {"implicit": True, "eccentric_force_ratio": 1.8},
    "hill-exact-activation": {"implicit": True, "activation_update": "exact"},
    "mujoco-exact-activation": {"curves": "mujoco", "implicit": True, "activation_update": "exact",
                                "mujoco_curves": MuJoCoCurves(fvmax=1.4)},
    "degroote2016": {"curves": "degroote2016", "implicit": True},  # OpenSim's defaults: no fibre damping
    # De Groote's activation law (its log-RK4 step) at OpenSim's default b, at b = 10, and at a sharp switch
    "degroote2016-degroote-activation": {"curves": "degroote2016", "implicit": True,
                                         "activation": Activation.degroote2016()},
    "mujoco-degroote-activation-b10": {"curves": "mujoco", "implicit": True,
                                       "activation": Activation.degroote2016(smoothing=10.0)},
    "hill-degroote-activation-b1000": {"implicit": True, "activation": Activation.degroote2016(0.01, 0.04, 1000.0)},
    "degroote2016-damped-wide": {"curves": "degroote2016", "implicit": True, "activation_update": "exact",
                                 "optimal_length_L0": 0.62,  # the fibre near 1.06 Lopt: on the passive curve
                                 "degroote_curves": DeGrooteCurves(max_contraction_velocity=HillParams.edl().Vmax_L0_s / 0.62,
                                                                   passive_fiber_strain_at_one_norm_force=0.4,
                                                                   active_force_width_scale=1.5, fiber_damping=0.01)},
    # pennated (hill_mj.physics.pennation): fibres at 0.4 rad, and damped at 0.3 rad with Umberger's heat (it reads
    # the fibre's length, stress and velocity, not their projections on the tendon)
    "degroote2016-pennated": {"curves": "degroote2016", "implicit": True, "pennation_angle_rad": 0.4},
    "degroote2016-pennated-damped-umberger": {
        "curves": "degroote2016", "implicit": True, "activation_update": "exact", "pennation_angle_rad": 0.3,
        "optimal_length_L0": 0.62, "heat_model": energetics.Umberger2003(0.4),
        "degroote_curves": DeGrooteCurves(max_contraction_velocity=HillParams.edl().Vmax_L0_s / 0.62,
                                          passive_fiber_strain_at_one_norm_force=0.4, fiber_damping=0.01)},
    # De Groote's nonlinear tendon (the force slot z, act = [A, H, s, z]): OpenSim's defaults, and pennated,
    # damped, on the passive curve with Bhargava's heat (it reads the tendon's stress)
    "degroote2016-tendon": {"curves": "degroote2016", "implicit": True, "tendon_curve": "degroote2016"},
    "degroote2016-tendon-pennated-damped-bhargava": {
        "curves": "degroote2016", "implicit": True, "tendon_curve": "degroote2016", "activation_update": "exact",
        "pennation_angle_rad": 0.3, "optimal_length_L0": 0.62, "heat_model": energetics.Bhargava2004(0.5),
        "degroote_curves": DeGrooteCurves(max_contraction_velocity=HillParams.edl().Vmax_L0_s / 0.62,
                                          passive_fiber_strain_at_one_norm_force=0.4, fiber_damping=0.01)},
    # Thelen's nonlinear tendon (the force slot): OpenSim's defaults, and pennated with Umberger's heat
    "thelen2003-tendon": {"curves": "thelen2003", "implicit": True, "tendon_curve": "thelen2003"},
    "thelen2003-tendon-pennated-umberger": {
        "curves": "thelen2003", "implicit": True, "tendon_curve": "thelen2003", "activation_update": "exact",
        "pennation_angle_rad": 0.3, "heat_model": energetics.Umberger2003(0.4)},
    "thelen2003": {"curves": "thelen2003", "implicit": True},  # OpenSim's defaults, edl's a/P0 as Af
    "thelen2003-custom-stretched": {
        "curves": "thelen2003", "implicit": True, "activation_update": "exact",
        "optimal_length_L0": 0.62,  # the fibre near 1.06 Lopt: on the passive curve
        "heat_model": energetics.Umberger2003(0.4),  # reads Thelen's FL and passive force
        "thelen_curves": ThelenCurves(max_contraction_velocity=HillParams.edl().Vmax_L0_s / 0.62,
                                      Af=HillParams.edl().a_mN_mm2 / HillParams.edl().P0_mN_mm2,
                                      FmaxMuscleStrain=0.4, KshapeActive=0.3, KshapePassive=4.0, Flen=1.8,
                                      fv_linear_extrap_threshold=0.9, minimum_activation=0.05)},
    # pennated thelen2003 (the angle in gainprm[2], the cap rebuilt as THELEN_SPEED_LIMIT vmax): at 0.44 rad (a gait
    # model's largest), and at 0.3 rad on the passive curve with Umberger's heat (the fibre's length, stress, velocity)
    "thelen2003-pennated": {"curves": "thelen2003", "implicit": True, "pennation_angle_rad": 0.44},
    "thelen2003-pennated-stretched-umberger": {
        "curves": "thelen2003", "implicit": True, "activation_update": "exact", "pennation_angle_rad": 0.3,
        "optimal_length_L0": 0.6, "heat_model": energetics.Umberger2003(0.4),
        "thelen_curves": ThelenCurves(max_contraction_velocity=HillParams.edl().Vmax_L0_s / 0.6,
                                      Af=HillParams.edl().a_mN_mm2 / HillParams.edl().P0_mN_mm2,
                                      FmaxMuscleStrain=0.4, Flen=1.8)},
    # Millard's curves (Bézier segments built on the fly from the slots): OpenSim's defaults (the damped model),
    # with Millard's tendon (the force slot), pennated on the passive curve with changed curves and Bhargava's heat,
    # and the undamped model (the inverse force-velocity curve) with Umberger's heat
    "millard2012": {"curves": "millard2012", "implicit": True},
    "millard2012-tendon": {"curves": "millard2012", "implicit": True, "tendon_curve": "millard2012"},
    "millard2012-tendon-pennated-custom-bhargava": {
        "curves": "millard2012", "implicit": True, "tendon_curve": "millard2012", "activation_update": "exact",
        "pennation_angle_rad": 0.3, "optimal_length_L0": 0.62, "heat_model": energetics.Bhargava2004(0.5),
        "millard_curves": MillardCurves(max_contraction_velocity=HillParams.edl().Vmax_L0_s / 0.62, fiber_damping=0.05,
                                        minimum_activation=0.02, passive_fiber_strain_at_one_norm_force=0.5,
                                        max_eccentric_velocity_force_multiplier=1.8, transition_norm_fiber_length=0.6259)},
    "millard2012-undamped-tendon-umberger": {
        "curves": "millard2012", "implicit": True, "tendon_curve": "millard2012", "heat_model": energetics.Umberger2003(0.4),
        "millard_curves": MillardCurves(max_contraction_velocity=HillParams.edl().Vmax_L0_s / 0.7, fiber_damping=0.0)},
    # the rigid tendon (OpenSim's ignore_tendon_compliance: the force slot holds the fibre's force along the tendon
    # at the MTU's length and velocity) for each family: plain, pennated, damped, with the heat models that read the
    # fibre's stress (which the rigid tendon's force gives, not a stretch)
    "degroote2016-rigid": {"curves": "degroote2016", "implicit": True, "tendon_curve": "rigid"},
    "degroote2016-rigid-pennated-damped-umberger": {
        "curves": "degroote2016", "implicit": True, "tendon_curve": "rigid", "activation_update": "exact",
        "pennation_angle_rad": 0.3, "optimal_length_L0": 0.62, "heat_model": energetics.Umberger2003(0.4),
        "degroote_curves": DeGrooteCurves(max_contraction_velocity=HillParams.edl().Vmax_L0_s / 0.62,
                                          passive_fiber_strain_at_one_norm_force=0.4, fiber_damping=0.01)},
    "thelen2003-rigid-pennated-bhargava": {"curves": "thelen2003", "implicit": True, "tendon_curve": "rigid",
                                           "pennation_angle_rad": 0.3, "heat_model": energetics.Bhargava2004(0.5)},
    "millard2012-rigid": {"curves": "millard2012", "implicit": True, "tendon_curve": "rigid"},
    "millard2012-rigid-pennated-undamped-umberger": {
        "curves": "millard2012", "implicit": True, "tendon_curve": "rigid", "pennation_angle_rad": 0.3,
        "heat_model": energetics.Umberger2003(0.4),
        "millard_curves": MillardCurves(max_contraction_velocity=HillParams.edl().Vmax_L0_s / 0.7, fiber_damping=0.0)},
    # MuJoCo's curves with the rigid tendon (MuJoCo's own muscle on the fibre, plus the fibre damping): lengthening
    # on FV's curved piece (fvmax 1.4), and on its flat one (fvmax 1) with a length offset on the passive curve and
    # Bhargava's heat (it reads the rigid tendon's stress)
    "mujoco-rigid": {"curves": "mujoco", "implicit": True, "tendon_curve": "rigid", "mujoco_curves": MuJoCoCurves(fvmax=1.4)},
    "mujoco-rigid-offset-fvmax1.0-bhargava": {
        "curves": "mujoco", "implicit": True, "tendon_curve": "rigid", "optimal_length_L0": 0.6,
        "mujoco_curves": MuJoCoCurves(fvmax=1.0, length_offset=0.15), "heat_model": energetics.Bhargava2004(0.5)},
}


def _feature_model(options, integrator):
    spec = slider_spec(1, integrator)
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", **{"activation": EDL, **options})
    return spec.compile()


def _record(m, engine, excitation, length, steps):
    """act, act_dot and actuator_force after each of ``steps`` steps, with the excitation and the
    slider's length (L0, and its rate) imposed as functions of the step number and time."""
    d = mujoco.MjData(m)
    hill_mj.relax(m, d)
    out = np.empty((steps, 2 * m.na + m.nu))
    with hill_mj.installed(engine, on_fault="ignore"):
        for k in range(steps):
            d.ctrl[:] = excitation(k)
            d.qpos[0], d.qvel[0] = length(d.time)
            mujoco.mj_step(m, d)
            out[k] = np.concatenate([d.act, d.act_dot, d.actuator_force])
    return out


def _assert_same_bits(py, c, what):
    differs = np.any((py != c) & ~(np.isnan(py) & np.isnan(c)), axis=1)  # NaN == NaN here
    if differs.any():
        k = int(np.argmax(differs))
        pytest.fail(f"{what}: compiled and Python differ first at step {k}: python {py[k].tolist()} "
                    f"compiled {c[k].tolist()}")


def _swing(t):
    """Stretch and shorten the MTU by up to 0.12 L0, at up to about 1.5 L0/s."""
    w = 2 * np.pi / 0.25
    return 1.0 + 0.12 * np.sin(w * t), 0.12 * w * np.cos(w * t)


@pytest.mark.parametrize("integrator", ["Euler", "RK4"])
@pytest.mark.parametrize("feature", list(FEATURES))
def test_every_feature_is_bit_for_bit_over_a_whole_run(feature, integrator):
    m = _feature_model(FEATURES[feature], integrator)
    mu = hill_mj.muscle(m, "m")
    runs = [_record(m, engine, lambda k: 0.5 + 0.5 * np.sin(0.03 * k), _swing, 400) for engine in ("python", "compiled")]
    _assert_same_bits(*runs, feature)
    py = runs[0]
    assert np.all(np.isfinite(py))
    force = -py[:, 2 * m.na + mu.actuator]
    assert force.max() > 0.2 * mu.params.P0_mN_mm2  # the muscle worked ...
    assert np.ptp(py[:, mu.ce_adr]) > 0.01  # ... and its fibre moved
    assert np.ptp(py[:, mu.activation_adr]) > 0.5  # the excitation swept the activation
    if mu.mujoco_curves is not None and mu.mujoco_curves.fpmax > 0:  # the passive element was stretched
        lce = mu.ce_length_ref_L0 - py[:, mu.ce_adr]
        assert np.max(lce / mu.optimal_length_L0 + mu.mujoco_curves.length_offset) > 1.05


@pytest.mark.parametrize("integrator", ["Euler", "RK4"])
@pytest.mark.parametrize("feature", ["mujoco-fvmax1.4", "mujoco-offset-fvmax1.0", "hill-passive", "hill-implicit",
                                     "hill-exact-activation", "thelen2003", "thelen2003-pennated",
                                     "thelen2003-tendon", "millard2012-tendon"])
def test_a_relaxed_muscle_whose_tendon_goes_slack_and_taut_again_is_bit_for_bit(feature, integrator):
    # No excitation; the MTU shortens by 0.15 L0 (the SE goes slack: a relaxed fibre does not follow)
    # and is stretched back beyond its rest length, twice.
    m = _feature_model(FEATURES[feature], integrator)
    mu = hill_mj.muscle(m, "m")

    def length(t):
        w = 2 * np.pi / 0.2
        return 1.0 - 0.075 * (1 - np.cos(w * t)) + 0.03 * np.sin(0.5 * w * t), \
            -0.075 * w * np.sin(w * t) + 0.015 * w * np.cos(0.5 * w * t)

    runs = [_record(m, engine, lambda k: 0.0, length, 400) for engine in ("python", "compiled")]
    _assert_same_bits(*runs, feature)
    force = -runs[0][:, 2 * m.na + mu.actuator]
    slack = force == 0.0
    assert slack.any() and (~slack).any()
    assert np.count_nonzero(np.diff(slack.astype(int))) >= 3  # slack and taut again, more than once


def test_the_whole_run_comparison_sees_a_tiny_change(monkeypatch):
    # The Python reference with the fibre damping larger by 1e-12 (relative) no longer matches the kernel: the
    # comparison above is bit for bit, and it names the step where the runs part.
    m = _feature_model(FEATURES["mujoco-fvmax1.4"], "Euler")
    c = _record(m, "compiled", lambda k: 0.5 + 0.5 * np.sin(0.03 * k), _swing, 400)
    monkeypatch.setattr(actuator, "MUJOCO_FIBER_DAMPING", actuator.MUJOCO_FIBER_DAMPING * (1 + 1e-12))
    py = _record(m, "python", lambda k: 0.5 + 0.5 * np.sin(0.03 * k), _swing, 400)
    with pytest.raises(pytest.fail.Exception, match=r"mujoco-fvmax1.4: compiled and Python differ first at step \d+"):
        _assert_same_bits(py, c, "mujoco-fvmax1.4")


@pytest.mark.parametrize("feature", ["hill-implicit", "degroote2016", "thelen2003-pennated", "thelen2003-tendon"])
def test_an_excited_muscle_whose_mtu_goes_shorter_than_its_slack_length_is_bit_for_bit(feature):
    # Full excitation; the MTU shortens from 1 L0 to 0.9 Lse0 (slack: the fibre shortens onto its shortest
    # and stops there, hill_mj.engine.actuator.stop_at_shortest) and is stretched back, twice.
    m = _feature_model(FEATURES[feature], "Euler")
    mu = hill_mj.muscle(m, "m")
    low = 0.9 * mu.params.Lse0_L0

    def length(t):
        w = 2 * np.pi / 0.2
        return 1.0 - (1.0 - low) / 2 * (1 - np.cos(w * t)), -(1.0 - low) / 2 * w * np.sin(w * t)

    runs = [_record(m, engine, lambda k: 1.0, length, 400) for engine in ("python", "compiled")]
    _assert_same_bits(*runs, feature)
    shortest = mu.ce_length_ref_L0 - mu.fibre_width_L0 * PENNATION_COT_MAX
    assert np.max(runs[0][:, mu.ce_adr]) <= shortest  # never beyond it (before: a pennated fibre went on)
    if mu.fibre_width_L0 > 0.0:
        assert np.max(runs[0][:, mu.ce_adr]) == shortest  # it got there and stopped
    force = -runs[0][:, 2 * m.na + mu.actuator]
    assert np.count_nonzero(np.diff((force == 0.0).astype(int))) >= 3  # slack and taut again, more than once


@pytest.mark.parametrize("feature", ["millard2012", "millard2012-tendon", "millard2012-undamped-tendon-umberger",
                                     "millard2012-tendon-pennated-custom-bhargava"])
def test_a_millard_fibre_set_shorter_than_opensims_shortest_is_bit_for_bit(feature):
    # OpenSim's clampFiberLength: no step ends with a Millard fibre shorter than OpenSim's shortest. A fibre set
    # shorter beside a slack tendon is taken there by the first step and held; the MTU stretched 0.2 s later
    # pulls it out again.
    m = _feature_model(FEATURES[feature], "Euler")
    mu = hill_mj.muscle(m, "m")
    h, lopt = mu.fibre_width_L0, mu.optimal_length_L0  # OpenSim's minimum_fiber_length, Lopt, and its projection, L0
    shortest = max(MILLARD_FL_MIN_ACTIVE, h / math.sqrt(1.0 - MIN_PENNATION_COS**2) / lopt)
    along = math.sqrt((shortest * lopt) ** 2 - h * h)

    def length(t):  # 0.6 of that projection beside the slack length: the tendon slack, then stretched
        short = mu.params.Lse0_L0 + 0.6 * along
        return (short, 0.0) if t < 0.2 else (short + 1.5 * (t - 0.2), 1.5)

    runs, fibres = [], []
    for engine in ("python", "compiled"):
        d = mujoco.MjData(m)
        d.qpos[0] = length(0.0)[0]
        d.act[mu.ce_adr] = mu.ce_length_ref_L0 - 0.5 * along
        out, fibre = [], []
        with hill_mj.installed(engine, on_fault="ignore"):
            for _ in range(400):
                d.ctrl[:] = 0.5
                d.qpos[0], d.qvel[0] = length(d.time)
                mujoco.mj_step(m, d)
                mujoco.mj_fwdPosition(m, d)
                out.append(np.concatenate([d.act, d.act_dot, d.actuator_force]))
                fibre.append(mu.fibre_length(d) / mu.optimal_length_L0)
        runs.append(np.array(out))
        fibres.append(np.array(fibre))
    _assert_same_bits(*runs, feature)
    fibre = fibres[0]
    assert fibre[0] == pytest.approx(shortest, rel=1e-12) and np.min(fibre) >= shortest * (1.0 - 1e-12)
    assert np.all(np.abs(fibre[:200] - shortest) <= 1e-12 * shortest)  # held there while the tendon is slack
    assert fibre[-1] > shortest + 0.05  # and pulled out
