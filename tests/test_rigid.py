"""The rigid tendon (``tendon_curve="rigid"``, OpenSim's ``ignore_tendon_compliance``): the fibre's projection is
the MTU length less the slack length, it moves with the MTU, and the force slot holds the fibre's force along the
tendon, P0 (a FL FV(V) + FP + beta V) cos(alpha), at the MTU's velocity (hill_mj.engine.actuator.rigid_stress).

Against OpenSim 4.6 (marker ``opensim``): DeGrooteFregly2016Muscle and Millard2012EquilibriumMuscle (damped and
undamped), pennation 0 and 0.3 rad, on a slider set to each length and speed, at each activation: OpenSim's
tendon force (nothing integrated) against hill_mj's after ``equilibrate(moving=True)`` and ``mj_forward``,
measured within 1e-14 F0, asserted to 1e-9 F0, except that a damped DeGrooteFregly2016Muscle's rigid tendon
pushes (down to -0.025 F0 at fibre_damping 0.05 shortening at 0.5 vmax) where hill_mj's, tension-only like
every hill_mj tendon and like Millard's rigid one in OpenSim, gives 0. Thelen2003Muscle has no rigid tendon in OpenSim 4.6 (initSystem
throws "not currently implemented"), so hill_mj's is checked in closed form only. Forward runs on a sinusoidal
MTU (OpenSim's RungeKuttaMerson at 1e-8 against hill_mj at 1 ms): at constant excitation (activation =
excitation on both sides) the force is a function of the state and the gap is rounding (asserted 1e-9 F0);
after an excitation step with De Groote's activation dynamics it is the activation's step error: hill_mj's force
re-evaluated at OpenSim's activation is OpenSim's force to 1e-9 F0, and the gap (activation 0.012, force
0.010 F0 at 1 ms; 0.0012 and 0.00099 F0 at 0.1 ms) is first order in dt.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.limbs.osim import from_osim
from hill_mj.physics import curves
from hill_mj.physics.params import Activation, HillParams, ParameterError
from hill_mj.engine.actuator import rigid_stress, velocity_law
from hill_mj.engine.model import tendon_slots
from _opensim import attach, manager_rows

F0_N, L_OPT_M, SLACK_M = 1000.0, 0.1, 0.2
ROOT = Path(__file__).resolve().parents[1]

MJCF = """<mujoco><option timestep="{dt}" gravity="0 0 0" integrator="{integrator}"/>
  <worldbody><body name="b"><joint name="q" type="slide" axis="1 0 0" ref="{ref}" armature="1e9"/>
  <geom size="0.01" mass="0.001"/></body></worldbody>
  <tendon><fixed name="m"><joint joint="q" coef="1"/></fixed></tendon></mujoco>"""


def _slider(dt: float = 1e-3, integrator: str = "Euler", ref: float = SLACK_M + L_OPT_M) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_string(MJCF.format(dt=dt, integrator=integrator, ref=ref))


def _attach(curves_name: str, pennation: float = 0.0, integrator: str = "Euler", **extra):
    spec = _slider(integrator=integrator)
    vmax = 10.0
    kwargs = {"degroote2016": {"degroote_curves": curves.DeGrooteCurves(max_contraction_velocity=vmax,
                                                                         fiber_damping=0.02)},
              "thelen2003": {"thelen_curves": curves.ThelenCurves(max_contraction_velocity=vmax)},
              "millard2012": {"millard_curves": curves.MillardCurves(max_contraction_velocity=vmax)}}[curves_name]
    hill_mj.attach_muscle(spec, name="m", tendon="m", max_force_N=F0_N, optimal_length_m=L_OPT_M,
                          tendon_slack_length_m=SLACK_M, curves=curves_name, tendon_curve="rigid",
                          pennation_angle_rad=pennation, activation=Activation(0.015, 0.06), **kwargs, **extra)
    m = spec.compile()
    return m, mujoco.MjData(m), hill_mj.muscle(m, "m")


def _force_N(m, d, mu, length_m: float, speed_m_s: float, activation: float) -> float:
    """hill_mj's tendon force, N, at MTU length and lengthening speed and activation (equilibrate, mj_forward)."""
    d.qpos[0], d.qvel[0] = length_m, speed_m_s
    hill_mj.equilibrate(m, d, activation=activation, moving=True)
    with hill_mj.installed(on_fault="raise"):
        mujoco.mj_forward(m, d)
    return mu.force(d) * mu.force_scale_N


def _closed_form_N(family: str, mu, length_m: float, speed_m_s: float, a: float, pennation: float) -> float:
    """The family's force along the tendon from hill_mj.physics.curves' public curves: the fibre at
    l_p = L - L_slack along the tendon, l_M = sqrt(l_p² + h²), cos = l_p / l_M, V = speed cos / (vmax Lopt)."""
    h = L_OPT_M * math.sin(pennation)
    lp = length_m - SLACK_M
    lm = math.hypot(lp, h)
    cos, l = lp / lm, lm / L_OPT_M
    V = speed_m_s * cos / (10.0 * L_OPT_M)
    if family == "degroote2016":
        f = (a * curves.degroote_force_length(l) * curves.degroote_force_velocity(V) + curves.degroote_passive(l)
             + 0.02 * V)
    elif family == "thelen2003":
        c = mu.thelen_curves
        q = max(a, c.minimum_activation)
        f = q * curves.thelen_force_length(l) * curves.thelen_force_velocity(V, q, c) + curves.thelen_passive(l)
    else:
        q = max(a, mu.millard_curves.minimum_activation)
        f = (q * curves.millard_force_length(l) * curves.millard_force_velocity(V) + curves.millard_passive(l)
             + mu.millard_curves.fiber_damping * V)
    return max(float(f) * cos * F0_N, 0.0)


@pytest.mark.parametrize("pennation", [0.0, 0.3])
@pytest.mark.parametrize("family", ["degroote2016", "thelen2003", "millard2012"])
def test_the_force_is_the_familys_force_length_velocity_at_the_mtus_velocity(family, pennation):
    m, d, mu = _attach(family, pennation)
    assert mu.tendon_curve == "rigid" and mu.force_adr == int(m.actuator_actadr[0]) + 3  # act = [A, H, s, z]
    worst = 0.0
    for fibre in (0.6, 0.85, 1.0, 1.15, 1.4):
        L = SLACK_M + fibre * L_OPT_M * math.cos(pennation)
        for speed_Lopt in (-4.0, -0.5, 0.0, 0.7, 3.0):  # MTU lengthening, L_opt/s (vmax 10)
            for a in (0.0, 0.3, 1.0):
                got = _force_N(m, d, mu, L, speed_Lopt * L_OPT_M, a)
                want = _closed_form_N(family, mu, L, speed_Lopt * L_OPT_M, a, pennation)
                worst = max(worst, abs(got - want) / F0_N)
                # the fibre is where the MTU puts it: the projection L - L_slack, the SE at its slack length
                assert mu.se_length(d) * mu.length_scale_m == pytest.approx(SLACK_M, abs=1e-12)
    assert worst < 1e-9


@pytest.mark.parametrize("family", ["degroote2016", "thelen2003", "millard2012"])
def test_mj_forward_is_idempotent_and_reset_restores_the_force(family):
    m, d, mu = _attach(family, 0.3)
    d.qpos[0], d.qvel[0], d.act[mu.activation_adr], d.ctrl[0] = SLACK_M + 1.1 * L_OPT_M, 0.2, 0.6, 0.6
    with hill_mj.installed(on_fault="raise"):
        mujoco.mj_forward(m, d)
        first = (d.actuator_force.copy(), d.act_dot.copy())
        for _ in range(3):
            mujoco.mj_forward(m, d)
        assert np.array_equal(d.actuator_force, first[0]) and np.array_equal(d.act_dot, first[1])
        # the force is a function of the state: a stale force slot (here 0, as after mj_resetData) changes nothing
        d.act[mu.force_adr] = 0.0
        mujoco.mj_forward(m, d)
        assert np.array_equal(d.actuator_force, first[0])
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        reset = float(d.actuator_force[0])
        # at reset the pose is the reference, still, activation 0: the passive force at rest, as equilibrate gives
        assert -reset == pytest.approx(_force_N(m, d, mu, float(d.qpos[0]), 0.0, 0.0), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("integrator", ["Euler", "RK4"])
@pytest.mark.parametrize("family", ["degroote2016", "thelen2003", "millard2012"])
def test_under_euler_and_rk4_the_fibre_follows_the_mtu_and_the_force_its_state(family, integrator):
    m, d, mu = _attach(family, 0.3, integrator=integrator)
    dt, w = m.opt.timestep, 2 * math.pi * 2.0
    L1 = SLACK_M + L_OPT_M * math.cos(0.3)
    law = velocity_law(m.actuator_dynprm[0], m.actuator_gainprm[0], tendon_slots(m, 0))
    activations = []
    with hill_mj.installed(on_fault="raise"):
        for k in range(500):
            t = k * dt
            d.qpos[0], d.qvel[0] = L1 + 0.02 * math.sin(w * t), 0.02 * w * math.cos(w * t)
            d.ctrl[0] = 0.8 if t > 0.1 else 0.2
            mujoco.mj_forward(m, d)
            A = mu.activation_level(d)
            activations.append(A)
            e, v = mu.length(d) - mu.length_ref_L0, float(d.actuator_velocity[0]) / mu.length_scale_m
            assert mu.force(d) == pytest.approx(rigid_stress(law, e, v, A), rel=1e-12, abs=1e-12)
            assert mu.force(d) * mu.force_scale_N == pytest.approx(
                _closed_form_N(family, mu, float(d.qpos[0]), float(d.qvel[0]), A, 0.3), rel=1e-9, abs=1e-9)
            mujoco.mj_step(m, d)
            # the CE state is the fibre's projection where the MTU was at the step's start (Euler: exactly)
            if integrator == "Euler":
                assert mu.length(d) - mu.ce_length(d) == pytest.approx(mu.params.Lse0_L0, abs=1e-12)
    assert np.ptp(activations) > 0.5 and mu.force(d) > 0.2 * mu.params.P0_mN_mm2


def test_bad_rigid_tendon_requests_are_refused_naming_the_parameter():
    spec = _slider()
    with pytest.raises(ParameterError, match="tendon_curve = 'rigid' needs curves='degroote2016' or 'thelen2003' "
                                             "or 'millard2012' or 'mujoco', not curves='hill'"):
        hill_mj.add_muscle(spec, HillParams.edl(), name="x", tendon="m", implicit=True, tendon_curve="rigid")
    m, d, mu = _attach("degroote2016")
    with pytest.raises(hill_mj.ModelError, match="rigid tendon never stretches"):
        mu.tendon_stress(0.0)


# --- against OpenSim 4.6 ---------------------------------------------------------------------------------------

def _opensim():
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    return osim


def _osim_model(osim, cls: str, pennation: float, path, *, damping: float | None = None, length=None,
                excitation=None, dynamics: bool = False):
    """A ``cls`` muscle with ``ignore_tendon_compliance`` on a slider (prescribed by the Function ``length`` if
    given, else free), excited by the Function ``excitation`` if given; ``dynamics``: activation dynamics on."""
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
    model.addBody(body)
    joint = osim.SliderJoint("q", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0))
    coordinate = joint.updCoordinate()
    coordinate.setRangeMin(SLACK_M + 0.5 * L_OPT_M)  # the poses check_osim draws: fibres 0.5-1.6 L_opt long
    coordinate.setRangeMax(SLACK_M + 1.6 * L_OPT_M)
    coordinate.set_clamped(False)  # the tests set lengths beyond it too
    coordinate.set_default_value(SLACK_M + L_OPT_M if length is None else length.calcValue(osim.Vector(1, 0.0)))
    if length is not None:
        coordinate.setPrescribedFunction(length)
        coordinate.set_prescribed(True)
    model.addJoint(joint)
    muscle = getattr(osim, cls)()
    muscle.setName("m")
    muscle.set_max_isometric_force(F0_N)
    muscle.set_optimal_fiber_length(L_OPT_M)
    muscle.set_tendon_slack_length(SLACK_M)
    muscle.set_pennation_angle_at_optimal(pennation)
    muscle.set_ignore_tendon_compliance(True)
    muscle.set_ignore_activation_dynamics(not dynamics)
    if dynamics and excitation is not None:  # start at the excitation's first value, at rest
        muscle.set_default_activation(excitation.calcValue(osim.Vector(1, 0.0)))
    if damping is not None:
        muscle.set_fiber_damping(damping)
    attach(osim, model, body, muscle, path, excitation)
    return model


OSIM_CASES = [("DeGrooteFregly2016Muscle", None), ("DeGrooteFregly2016Muscle", 0.05),
              ("Millard2012EquilibriumMuscle", None), ("Millard2012EquilibriumMuscle", 0.0)]


@pytest.mark.opensim
@pytest.mark.parametrize("pennation", [0.0, 0.3])
@pytest.mark.parametrize("cls, damping", OSIM_CASES)
def test_the_rigid_tendons_force_is_opensims_at_every_length_speed_and_activation(tmp_path, cls, damping, pennation):
    osim = _opensim()
    path = tmp_path / "rigid.osim"
    model = _osim_model(osim, cls, pennation, path, damping=damping, dynamics=True)
    state = model.initSystem()
    muscle, coordinate = model.getMuscles().get(0), model.getCoordinateSet().get(0)
    spec = _slider()
    (mapped,) = from_osim(path, spec).mapped
    assert not any("ignore_tendon_compliance" in n or "linear" in n for n in mapped.notes)
    m = spec.compile()
    d, mu = mujoco.MjData(m), hill_mj.muscle(m, "m")
    assert mu.tendon_curve == "rigid"
    worst, loaded, pushes = 0.0, 0, 0
    for fibre in (0.3, 0.45, 0.6, 0.9, 1.0, 1.2, 1.5, 1.9):  # from below the shortest fibre to beyond 1.8 L_opt
        L = SLACK_M + fibre * L_OPT_M * math.cos(pennation)
        for speed in (-0.5, 0.0, 0.3):  # vmax
            for a in (0.05, 0.4, 1.0):
                coordinate.setValue(state, L)
                coordinate.setSpeedValue(state, speed * 10.0 * L_OPT_M)
                muscle.setActivation(state, a)
                model.realizeDynamics(state)
                want = muscle.getTendonForce(state)
                # OpenSim's DeGrooteFregly2016Muscle pushes (a negative tendon force) where the damping of a fast
                # shortening fibre outweighs its active and passive force (down to -0.025 F0 here); hill_mj's
                # tendon, rigid or not, is tension-only (as Millard2012EquilibriumMuscle's rigid tendon is)
                pushes += want < 0.0
                want = max(want, 0.0)
                got = _force_N(m, d, mu, L, speed * 10.0 * L_OPT_M, a)
                worst = max(worst, abs(got - want) / F0_N)
                loaded += want > 0.05 * F0_N
    assert loaded > 30  # most states carry force
    assert worst < 1e-9  # measured 1e-14
    assert (pushes > 0) == (cls == "DeGrooteFregly2016Muscle" and bool(damping))


@pytest.mark.opensim
def test_opensims_thelen_muscle_has_no_rigid_tendon(tmp_path):
    """Why hill_mj's Thelen rigid tendon is checked in closed form only (and from_osim maps the flag anyway)."""
    osim = _opensim()
    model = _osim_model(osim, "Thelen2003Muscle", 0.0, tmp_path / "thelen.osim", dynamics=True)
    with pytest.raises(RuntimeError, match="ignore_tendon_compliance flag is not currently implemented"):
        model.initSystem()


def _forward(osim, cls: str, tmp_path, dynamics: bool, dt: float, pennation: float = 0.3):
    """OpenSim's and hill_mj's runs on a 2 Hz MTU sinusoid (0.02 m about the optimal fibre), 0.5 s: constant
    excitation 0.6 (activation = excitation) or, with ``dynamics``, a step 0.2 -> 1 at 0.1-0.12 s with De
    Groote's activation law. Every 2 ms: (OpenSim force N, activation; hill_mj force N, activation, and its
    force re-evaluated at OpenSim's activation)."""
    L1 = SLACK_M + L_OPT_M * math.cos(pennation)
    amp, w, T = 0.02, 2 * math.pi * 2.0, 0.5
    length = osim.Sine(amp, w, 0.0, L1)
    excitation = osim.StepFunction(0.1, 0.12, 0.2, 1.0) if dynamics else osim.Constant(0.6)
    path = tmp_path / "forward.osim"
    model = _osim_model(osim, cls, pennation, path, length=length, excitation=excitation, dynamics=dynamics)
    state = model.initSystem()
    model.equilibrateMuscles(state)
    muscle = model.getMuscles().get(0)
    every = round(0.002 / dt)
    grid = np.arange(0, round(T / dt) + 1, every) * dt
    os_rows = manager_rows(osim, model, state, lambda s: (muscle.getTendonForce(s), muscle.getActivation(s)), grid,
                           1e-8)
    spec = _slider(dt=dt)
    from_osim(path, spec)
    m = spec.compile()
    d, mu = mujoco.MjData(m), hill_mj.muscle(m, "m")
    law = velocity_law(m.actuator_dynprm[0], m.actuator_gainprm[0], tendon_slots(m, 0))

    def u(t):
        return excitation.calcValue(osim.Vector(1, float(t)))

    def pose(t):
        d.qpos[0], d.qvel[0] = L1 + amp * math.sin(w * t), amp * w * math.cos(w * t)
        d.ctrl[0] = u(t)

    pose(0.0)
    hill_mj.equilibrate(m, d, activation=u(0.0) if dynamics else None, moving=True)
    rows = []
    with hill_mj.installed(on_fault="raise"):
        for k in range(round(T / dt) + 1):
            t = k * dt
            pose(t)
            mujoco.mj_forward(m, d)
            if k % every == 0:
                A = mu.activation_level(d)
                A_os = os_rows[len(rows)][1]
                e, v = mu.length(d) - mu.length_ref_L0, float(d.actuator_velocity[0]) / mu.length_scale_m
                rows.append((mu.force(d) * mu.force_scale_N, A, rigid_stress(law, e, v, A_os) * mu.force_scale_N))
            mujoco.mj_step(m, d)
    return np.array(os_rows), np.array(rows)


@pytest.mark.opensim
@pytest.mark.parametrize("cls", ["DeGrooteFregly2016Muscle", "Millard2012EquilibriumMuscle"])
def test_on_a_moving_mtu_at_constant_excitation_the_force_is_opensims(tmp_path, cls):
    osim = _opensim()
    os_rows, rows = _forward(osim, cls, tmp_path, dynamics=False, dt=1e-3)
    assert np.ptp(os_rows[:, 0]) > 0.2 * F0_N  # the sinusoid moved the force
    assert np.max(np.abs(rows[:, 0] - os_rows[:, 0])) / F0_N < 1e-9  # a function of the state: no step error


@pytest.mark.opensim
def test_after_an_excitation_step_the_gap_is_the_activations_step_error(tmp_path):
    osim = _opensim()
    gaps = {}
    for dt in (1e-3, 1e-4):
        os_rows, rows = _forward(osim, "DeGrooteFregly2016Muscle", tmp_path, dynamics=True, dt=dt)
        # hill_mj's force at OpenSim's activation is OpenSim's: the rest of the gap is the activation's
        assert np.max(np.abs(rows[:, 2] - os_rows[:, 0])) / F0_N < 1e-9
        gaps[dt] = (np.max(np.abs(rows[:, 1] - os_rows[:, 1])), np.max(np.abs(rows[:, 0] - os_rows[:, 0])) / F0_N)
    # measured: activation 0.0120 / 0.00118 apart, force 0.0100 / 0.00099 F0 at 1 / 0.1 ms: first order in dt (the
    # excitation, OpenSim's smooth 20 ms step, is held over each hill_mj step)
    assert gaps[1e-3][0] < 0.014 and gaps[1e-3][1] < 0.012
    for k in (0, 1):
        assert 0.08 < gaps[1e-4][k] / gaps[1e-3][k] < 0.12


@pytest.mark.opensim
def test_check_osim_runs_on_a_file_with_rigid_tendons(tmp_path):
    osim = _opensim()
    path = tmp_path / "rigid.osim"
    _osim_model(osim, "DeGrooteFregly2016Muscle", 0.3, path, dynamics=True)
    done = subprocess.run([sys.executable, str(ROOT / "experiments" / "check_osim.py"), str(path), "--poses", "3",
                           "--forward", "--duration", "0.3"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "1 of 1 muscles mapped" in done.stdout and "1 of 1 within 2% F0" in done.stdout, done.stdout


@pytest.mark.parametrize("family", ["degroote2016", "thelen2003", "millard2012"])
def test_the_health_checks_force_bound_holds_on_a_fast_wide_stretch(family):
    """Fibres from 0.5 to 1.7 L_opt at up to 19 L_opt/s (1.9 vmax), the excitation switched on and off every
    0.3 s: the health check (on_fault="raise") finds nothing, while the force goes well beyond F0."""
    m, d, mu = _attach(family, 0.3)
    w, peak = 2 * math.pi * 5.0, 0.0
    with hill_mj.installed(on_fault="raise"):
        for k in range(3000):
            t = k * m.opt.timestep
            d.qpos[0] = SLACK_M + L_OPT_M * (1.1 + 0.6 * math.sin(w * t))
            d.qvel[0] = L_OPT_M * 0.6 * w * math.cos(w * t)
            d.ctrl[0] = 1.0 if (k // 300) % 2 else 0.0
            mujoco.mj_step(m, d)
            peak = max(peak, mu.force(d) * mu.force_scale_N)
    assert peak > 1.4 * F0_N  # measured 1.5-3.2 F0
