"""De Groote et al.'s (2016) activation dynamics (Activation(law="degroote2016")) and its log-RK4 step."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hill_mj
from hill_mj.engine.actuator import activation_after, degroote_activation_after
from hill_mj.physics.params import DEGROOTE_ACTIVATION_SMOOTHING, Activation, ParameterError
from conftest import slider_spec

TAU_ACT_S, TAU_DEACT_S = 0.015, 0.06  # De Groote's (and OpenSim's) defaults


def published_rate(u: float, a: float, b: float, tau_act: float = TAU_ACT_S, tau_deact: float = TAU_DEACT_S) -> float:
    """dA/dt of De Groote et al. 2016 (their smoothed first-order dynamics), written out here."""
    f = 0.5 * math.tanh(b * (u - a))
    return ((f + 0.5) / (tau_act * (0.5 + 1.5 * a)) + (0.5 + 1.5 * a) * (0.5 - f) / tau_deact) * (u - a)


def exact_run(u_per_step: np.ndarray, a0: float, b: float, dt: float) -> np.ndarray:
    """The activation at the end of every step of the ODE with the excitation held over each step,
    solved by scipy (DOP853, rtol 1e-12) step by step."""
    out, a = np.empty(len(u_per_step)), a0
    for k, u in enumerate(u_per_step):
        sol = solve_ivp(lambda t, y: [published_rate(u, y[0], b)], (0.0, dt), [a], method="DOP853", rtol=1e-12,
                        atol=1e-14)
        a = out[k] = sol.y[0, -1]
    return out


def excitation_per_step(dt: float) -> np.ndarray:
    """0.3 s of excitation, one value per step: a step 0 -> 1, a step down to 0.2 at 0.1 s, then from
    0.2 s a 5 Hz sinusoid between 0.1 and 0.9 (every kind of change the law meets in a run)."""
    t = np.arange(round(0.3 / dt)) * dt
    return np.where(t < 0.1, 1.0, np.where(t < 0.2, 0.2, 0.5 + 0.4 * np.sin(2 * np.pi * 5.0 * (t - 0.2))))


def discrete_run(u_per_step: np.ndarray, a0: float, b: float, dt: float) -> np.ndarray:
    out, a = np.empty(len(u_per_step)), a0
    for k, u in enumerate(u_per_step):
        a = out[k] = degroote_activation_after(float(u), a, TAU_ACT_S, TAU_DEACT_S, b, dt)
    return out


#: Measured max |log-RK4 - exact| over the run of excitation_per_step from A = 0, by (b, dt): at 2 ms
#: 3.8e-5 (b = 0.1) and 2.8e-4 (b = 10 and 1000: the switch is then complete, and the error is the
#: activating rate's change with A, 133/s at A = 0 to 33/s at A = 1); at 1 ms 2.4e-6 and 2.4e-5; at
#: 0.5 ms 1.5e-7 and 1.5e-6. Bounds: these with a 30 % margin. The error is fourth order: halving dt
#: divides it by 12 (2 -> 1 ms, b >= 10) to 16.
STEP_ERROR = {(0.1, 2e-3): 3.8e-5, (10.0, 2e-3): 2.84e-4, (1000.0, 2e-3): 2.84e-4,
              (0.1, 1e-3): 2.43e-6, (10.0, 1e-3): 2.40e-5, (1000.0, 1e-3): 2.40e-5,
              (0.1, 5e-4): 1.47e-7, (10.0, 5e-4): 1.49e-6, (1000.0, 5e-4): 1.49e-6}


@pytest.mark.parametrize("b", [0.1, 10.0, 1000.0])
def test_the_log_rk4_step_follows_the_ode_at_half_to_two_ms(b):
    errors = {}
    for dt in (2e-3, 1e-3, 5e-4):
        u = excitation_per_step(dt)
        errors[dt] = np.max(np.abs(discrete_run(u, 0.0, b, dt) - exact_run(u, 0.0, b, dt)))
        assert errors[dt] < 1.3 * STEP_ERROR[(b, dt)], (dt, errors[dt])
    assert errors[2e-3] / errors[1e-3] > 10 and errors[1e-3] / errors[5e-4] > 10  # fourth order


@pytest.mark.parametrize("dt", [1e-3, 0.05, 1.0, 100.0])
def test_the_step_never_passes_the_excitation_at_any_time_step(dt):
    # Stable at any dt: A moves from a0 towards u and never beyond it, so it stays in [0, 1]; after
    # many time constants it is u.
    grid = np.linspace(0.0, 1.0, 11)
    for b in (0.1, 10.0, 1e4):
        for a0 in grid:
            for u in grid:
                a1 = degroote_activation_after(u, a0, TAU_ACT_S, TAU_DEACT_S, b, dt)
                assert min(a0, u) <= a1 <= max(a0, u), (b, a0, u, a1)
                if dt >= 100.0:  # the slowest rate, c / tau_deact at c = 1/2, is 8.3/s: e^-833 of the way is left
                    assert a1 == u
                if u != a0 and dt <= 1e-3:  # it moves, towards u
                    assert (a1 - a0) * (u - a0) > 0


def test_the_sharp_switch_is_mujocos_law_solved_exactly():
    # As b grows f = 1/2 tanh(b (u - A)) becomes +-1/2 and the law becomes MuJoCo's without smoothing, whose
    # exact solution over a step is hill_mj.engine.actuator.activation_after (a closed form and a Newton solve).
    worst = 0.0
    for a0, u in ((0.0, 1.0), (0.1, 0.6), (0.9, 0.0), (1.0, 0.3), (0.4, 0.45)):
        for dt in (1e-3, 2e-3):
            rk4 = degroote_activation_after(u, a0, TAU_ACT_S, TAU_DEACT_S, 1e9, dt)
            worst = max(worst, abs(rk4 - activation_after(u, a0, TAU_ACT_S, TAU_DEACT_S, dt)))
    assert worst < 1.3 * STEP_ERROR[(1000.0, 2e-3)]  # one step's RK4 error (measured 2.8e-4, activating from 0 at 2 ms)
    assert worst > 1e-5  # (the two are different solutions: the comparison can see them differ)


def test_a_tiny_step_is_the_odes_rate():
    for b in (0.1, 10.0):
        for a0, u in ((0.0, 1.0), (0.5, 0.2), (0.3, 0.31), (1.0, 0.0)):
            dt = 1e-9
            slope = (degroote_activation_after(u, a0, TAU_ACT_S, TAU_DEACT_S, b, dt) - a0) / dt
            assert slope == pytest.approx(published_rate(u, a0, b), rel=1e-6)


# --- in MuJoCo, every engine -------------------------------------------------------------------------

def _model(activation: Activation, dt: float, curves: str = "degroote2016") -> mujoco.MjModel:
    spec = slider_spec(1)
    spec.option.timestep = dt
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", curves=curves, implicit=True,
                       activation=activation)
    return spec.compile()


@pytest.mark.parametrize("curves", ["degroote2016", "mujoco", "hill"])
def test_a_muscle_in_mujoco_follows_the_ode(engine, curves):
    # The whole path: the callback's act_dot, MuJoCo's Euler update of act, every curve family.
    dt, b = 1e-3, 10.0
    m = _model(Activation.degroote2016(smoothing=b), dt, curves)
    mu = hill_mj.muscle(m, "m")
    assert mu.activation == Activation(TAU_ACT_S, TAU_DEACT_S, law="degroote2016", smoothing=b)
    assert mu.activation_update == "log-rk4" and m.actuator_biasprm[mu.actuator, 9] == -b
    d = mujoco.MjData(m)
    hill_mj.relax(m, d)
    u = excitation_per_step(dt)
    got = np.empty(len(u))
    with hill_mj.installed(engine):
        for k, uk in enumerate(u):
            d.ctrl[mu.actuator] = uk
            mujoco.mj_step(m, d)
            got[k] = d.act[mu.activation_adr]
    assert np.max(np.abs(got - exact_run(u, 0.0, b, dt))) < 1.3 * STEP_ERROR[(b, dt)]
    assert np.ptp(got) > 0.8  # it swept the range


def test_the_law_and_its_smoothing_survive_saving_and_loading(tmp_path):
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", curves="degroote2016", implicit=True,
                       activation=Activation.degroote2016(0.02, 0.07, 3.5))
    path = hill_mj.save(spec, tmp_path / "m.xml")
    mu = hill_mj.muscle(hill_mj.load(path, install=False), "m")
    assert mu.activation == Activation(0.02, 0.07, law="degroote2016", smoothing=3.5)
    assert mu.activation_update == "log-rk4"


def test_attach_muscle_gives_de_grootes_law_its_update():
    spec = slider_spec(1)
    hill_mj.attach_muscle(spec, name="m", tendon="mtu0", max_force_N=100.0, optimal_length_m=0.5,
                          tendon_slack_length_m=0.45, curves="degroote2016", activation=Activation.degroote2016())
    mu = hill_mj.muscle(spec.compile(), "m")
    assert mu.activation.law == "degroote2016" and mu.activation_update == "log-rk4"


# --- bad input ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    ({"law": "thelen"}, r"Activation.law = 'thelen' is not allowed: choose one of mujoco, degroote2016"),
    ({"smoothing": 0.1}, r"Activation.smoothing = 0.1 belongs to law='degroote2016'"),
    ({"law": "degroote2016", "smoothing_width": 0.2}, r"smoothing_width = 0.2 belongs to law='mujoco'"),
    ({"law": "degroote2016", "smoothing": 0.0}, r"Activation.smoothing = 0.0 .* must be positive and finite"),
    ({"law": "degroote2016", "smoothing": math.inf}, r"Activation.smoothing = inf .* must be positive and finite"),
    ({"law": "degroote2016", "smoothing": True}, r"Activation.smoothing = True .* must be positive and finite"),
    ({"law": "degroote2016", "smoothing": "10"}, r"Activation.smoothing = '10' .* must be positive and finite"),
])
def test_bad_activation_laws_are_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Activation(**kwargs)


def test_the_default_smoothing_is_opensims():
    assert Activation(law="degroote2016").smoothing == DEGROOTE_ACTIVATION_SMOOTHING == 0.1
    assert Activation.degroote2016() == Activation(0.015, 0.06, law="degroote2016", smoothing=0.1)
    assert Activation().smoothing is None  # MuJoCo's law has none


@pytest.mark.parametrize("kwargs, match", [
    ({"activation": Activation.degroote2016(), "activation_update": "exact"},
     r"activation_update = 'exact' does not fit .* De Groote's law \(law='degroote2016'\) has one update, 'log-rk4'"),
    ({"activation": Activation(), "activation_update": "log-rk4"},
     r"activation_update = 'log-rk4' does not fit .* 'log-rk4' is only De Groote's"),
    ({"activation": None, "activation_update": "log-rk4"}, r"activation_update = 'log-rk4' does not fit"),
    ({"activation": Activation.degroote2016(), "implicit": False}, r"activation_update = 'log-rk4' needs implicit=True"),
])
def test_add_muscle_refuses_a_law_with_anothers_update(kwargs, match):
    spec = slider_spec(1)
    options = {"implicit": True, **kwargs}
    with pytest.raises(ParameterError, match=match):
        hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", **options)


# --- against OpenSim ----------------------------------------------------------------------------------

#: Prints OpenSim's DeGrooteFregly2016Muscle activation derivative dA/dt at a grid of (A, u) in [0, 1]
#: for tau_act 12 ms, tau_deact 70 ms and the smoothing b given as argv[1], one "A u dA/dt" line each.
OPENSIM_RATES = """
import sys
import numpy as np
import opensim as osim
osim.Logger.setLevelString("error")
b = float(sys.argv[1])
model = osim.Model()
body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
model.addBody(body)
joint = osim.SliderJoint("q", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0))
joint.updCoordinate().set_default_value(0.31)
model.addJoint(joint)
muscle = osim.DeGrooteFregly2016Muscle()
muscle.setName("m")
muscle.set_activation_time_constant(0.012)
muscle.set_deactivation_time_constant(0.07)
muscle.set_activation_dynamics_smoothing(b)
muscle.addNewPathPoint("o", model.getGround(), osim.Vec3(0))
muscle.addNewPathPoint("i", body, osim.Vec3(0))
model.addForce(muscle)
state = model.initSystem()
for a in np.linspace(0.0, 1.0, 6):
    for u in np.linspace(0.0, 1.0, 6):
        muscle.setActivation(state, float(a))
        controls = model.updControls(state)
        controls.set(0, float(u))
        model.setControls(state, controls)
        model.realizeAcceleration(state)
        print(repr(float(a)), repr(float(u)), repr(muscle.getStateVariableDerivativeValue(state, "activation")))
"""


@pytest.mark.opensim
@pytest.mark.parametrize("b", [0.1, 10.0, 300.0])
def test_the_rate_is_opensims_derivative(b):
    """OpenSim's own DeGrooteFregly2016Muscle activation derivative at a grid of 36 activations and
    excitations in [0, 1] equals hill_mj's rate to rounding (1e-12 relative), at b = 0.1, 10 and 300.
    Each b in a fresh interpreter: OpenSim 4.6 uses the activation_dynamics_smoothing of the first
    DeGrooteFregly2016Muscle whose derivative it computes for every later one in the process (measured:
    a model with b = 10 built after one with 0.1 gives 0.1's rates, also two muscles in one model)."""
    pytest.importorskip("opensim")
    import subprocess
    import sys

    from hill_mj.engine.actuator import degroote_activation_rate

    run = subprocess.run([sys.executable, "-c", OPENSIM_RATES, repr(b)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    rows = [tuple(float(x) for x in line.split()) for line in run.stdout.splitlines() if line.strip()]
    assert len(rows) == 36
    for a, u, theirs in rows:
        ours = degroote_activation_rate(u, a, 0.012, 0.07, b) * (u - a)
        assert ours == pytest.approx(theirs, rel=1e-12, abs=1e-12), (b, a, u)


@pytest.mark.opensim
def test_from_osim_maps_de_grootes_activation_properties(tmp_path):
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
    model.addBody(body)
    model.addJoint(osim.SliderJoint("q", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0),
                                    osim.Vec3(0)))
    for name, ignore in (("dyn", False), ("none", True)):
        muscle = osim.DeGrooteFregly2016Muscle()
        muscle.setName(name)
        muscle.set_activation_time_constant(0.011)
        muscle.set_deactivation_time_constant(0.055)
        muscle.set_activation_dynamics_smoothing(7.5)
        muscle.set_ignore_activation_dynamics(ignore)
        muscle.addNewPathPoint("o", model.getGround(), osim.Vec3(0))
        muscle.addNewPathPoint("i", body, osim.Vec3(0))
        model.addForce(muscle)
    model.finalizeConnections()
    model.printToXML(str(tmp_path / "m.osim"))
    spec = mujoco.MjSpec.from_string("""<mujoco><worldbody><body><joint name="q" type="slide" ref="0.31"/>
      <geom size="0.01" mass="1"/></body></worldbody><tendon><fixed name="dyn"><joint joint="q" coef="1"/></fixed>
      <fixed name="none"><joint joint="q" coef="1"/></fixed></tendon></mujoco>""")
    result = hill_mj.from_osim(tmp_path / "m.osim", spec)
    table = {mu.name: mu for mu in hill_mj.muscles(spec.compile())}
    assert table["dyn"].activation == Activation.degroote2016(0.011, 0.055, 7.5)
    assert table["dyn"].activation_update == "log-rk4"
    assert table["none"].follows_excitation  # ignore_activation_dynamics: A = u, as before
    assert not any("smoothing" in note for mm in result.mapped for note in mm.notes)  # modelled, not reported
