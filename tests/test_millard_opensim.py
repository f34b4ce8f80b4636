"""The millard2012 family against OpenSim 4.6's own Millard2012EquilibriumMuscle (marked `opensim`; skipped without it).

One Millard2012EquilibriumMuscle (F0 600 N, L_opt 0.09 m, tendon slack 0.2 m, vmax 9 L_opt/s) with every curve
parameter hill_mj keeps per muscle off its default (fiber_damping 0.05, minimum_activation 0.02, tendon strain at
F0 0.035, passive strain at F0 0.55, max_eccentric_velocity_force_multiplier 1.6, transition_norm_fiber_length
0.6259 as OpenSim's example models have it) is built with the opensim API on a slider and saved as .osim; hill_mj
reads it with ``from_osim`` (the millard2012 family and Millard's tendon, its defaults).

* The fibre state: at fibre lengths 0.5-1.6 L_opt, tendon strains 0.005-0.05 and activations 1, 0.5, 0.2 and
  0.01 (below the minimum), OpenSim's active and passive force-length multipliers, tendon force and normalised
  fibre velocity (its Newton solve of the damped balance, Millard et al. 2013 eq. 8; with fiber_damping 0, the
  undamped model, its ForceVelocityInverseCurve, eq. 6) equal hill_mj's (hill_mj.actuator.ce_velocity on the same
  state) at 192 states: the curves within 3e-14, the velocity within 8.1e-10 damped (OpenSim's Newton stops at a
  force error of 1e-10 F0) and 2.1e-12 undamped (16 of its states beyond hill_mj's 1000 vmax cap, which holds).
* Forward (OpenSim's Manager, RungeKuttaMerson at accuracy 1e-8; hill_mj's backward Euler at 1 ms and 0.1 ms, the MTU
  length prescribed, both from equilibrium at the excitation, held, so the activation stays still on both sides):
  isometric at 0.8, 1.0 and 1.2 L_opt and a shortening ramp at 0.5 L_opt/s from 1.1 L_opt for 0.2 s, at
  excitations 1 and 0.5, both started in the static equilibrium (OpenSim's equilibrateMuscles leaves the fibre
  still at t = 0; so does hill_mj.equilibrate without ``moving``). Isometric: the same balance, within 1e-8 F0
  (measured 4.1e-10 F0, 2.7e-11 L_opt). The ramp: hill_mj's first-order step error (FORWARD_RAMP below:
  0.86 % F0 at 1 ms, 0.086 % at 0.1 ms).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj import actuator
from hill_mj.curves import MILLARD_SPEED_LIMIT, MillardCurves
from hill_mj.osim import from_osim
from test_osim import _slider_model

pytestmark = pytest.mark.opensim

F0_N, L_OPT_M, SLACK_M, VMAX = 600.0, 0.09, 0.2, 9.0
CURVES = MillardCurves(max_contraction_velocity=VMAX, fiber_damping=0.05, minimum_activation=0.02,
                       passive_fiber_strain_at_one_norm_force=0.55, tendon_strain_at_one_norm_force=0.035,
                       max_eccentric_velocity_force_multiplier=1.6, transition_norm_fiber_length=0.6259)


@pytest.fixture(scope="module")
def osim():
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()  # OpenSim would write opensim.log into the working directory
    osim.Logger.setLevelString("warn")
    return osim


def millard(osim, name: str = "mi", damping: float = CURVES.fiber_damping):
    muscle = osim.Millard2012EquilibriumMuscle(name, F0_N, L_OPT_M, SLACK_M, 0.0)
    muscle.set_max_contraction_velocity(VMAX)
    muscle.set_fiber_damping(damping)
    muscle.set_minimum_activation(CURVES.minimum_activation)
    muscle.setMinControl(CURVES.minimum_activation)  # OpenSim: min_control at least minimum_activation
    muscle.upd_TendonForceLengthCurve().set_strain_at_one_norm_force(CURVES.tendon_strain_at_one_norm_force)
    muscle.upd_FiberForceLengthCurve().set_strain_at_one_norm_force(CURVES.passive_fiber_strain_at_one_norm_force)
    muscle.upd_ForceVelocityCurve().set_max_eccentric_velocity_force_multiplier(
        CURVES.max_eccentric_velocity_force_multiplier)
    muscle.upd_ActiveForceLengthCurve().set_transition_norm_fiber_length(CURVES.transition_norm_fiber_length)
    return muscle


def _hill(path, length_m: float, dt: float = 1e-3, damping: float = CURVES.fiber_damping):
    spec = mujoco.MjSpec.from_string(FORWARD_MJCF.format(dt=dt, ref=length_m))
    result = from_osim(path, spec)
    mj = spec.compile()
    mu = hill_mj.muscle(mj, "mi")
    assert (mu.curves, mu.tendon_curve) == ("millard2012", "millard2012")
    for field in ("fiber_damping", "minimum_activation", "passive_fiber_strain_at_one_norm_force",
                  "tendon_strain_at_one_norm_force", "max_eccentric_velocity_force_multiplier",
                  "transition_norm_fiber_length", "max_contraction_velocity"):
        want = damping if field == "fiber_damping" else getattr(CURVES, field)
        assert getattr(mu.millard_curves, field) == pytest.approx(want, rel=1e-12), field
    assert len(result.mapped[0].notes) == 1  # only the minimum activation's note: nothing lost
    return mj, mu


FORWARD_MJCF = """<mujoco><option timestep="{dt}" gravity="0 0 0"/>
  <worldbody><body name="b"><joint name="q" type="slide" axis="1 0 0" ref="{ref}" armature="1e9"/>
  <geom size="0.01" mass="0.001"/></body></worldbody>
  <tendon><fixed name="mi"><joint joint="q" coef="1"/></fixed></tendon></mujoco>"""


#: OpenSim's fibre-state curves and hill_mj's agree to CURVE_TOL (measured 8e-15 FL, 9e-15 FP, 3e-14 tendon); the
#: fibre velocity to VELOCITY_TOL (measured 8.1e-10 damped, 2.1e-12 undamped): OpenSim's damped velocity is its
#: Newton iterate, stopped at a force error of 1e-10 F0, i.e. up to 1e-10 / (beta + q FV') <= 2e-9 in V for
#: beta = 0.05, against hill_mj's root in u. (Undamped, a few states at the activation floor ask for more than
#: hill_mj's cap, MILLARD_SPEED_LIMIT vmax, where hill_mj's fibre stops at the cap.)
CURVE_TOL, VELOCITY_TOL = 1e-12, 5e-9


@pytest.mark.parametrize("damping", [CURVES.fiber_damping, 0.0], ids=["damped", "undamped"])
def test_the_fibre_state_is_opensims(osim, tmp_path, damping):
    """Damped: OpenSim's Newton solution of eq. 8; undamped: its ForceVelocityInverseCurve at
    (F_T/cos - FP)/(a FL), eq. 6, which hill_mj evaluates in closed form on the same Bézier segment."""
    path = tmp_path / "mi.osim"
    model = _slider_model(osim, [(millard(osim, damping=damping), 0.3)])
    model.printToXML(str(path))
    state = model.initSystem()
    m = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(0))
    assert m.getUseFiberDamping() == (damping > 0.0)
    mj, mu = _hill(path, 0.3, damping=damping)
    law = actuator.velocity_law(mj.actuator_dynprm[0], mj.actuator_gainprm[0], hill_mj.model.tendon_slots(mj, 0))
    vmax_L0 = mu.params.Vmax_L0_s
    worst, states, capped = dict.fromkeys(("FL", "FP", "tendon", "V"), 0.0), 0, 0
    for a in (1.0, 0.5, 0.2, 0.01):
        for l in np.linspace(0.5, 1.6, 12):
            for strain in (0.005, 0.02, 0.035, 0.05):
                L = SLACK_M * (1.0 + strain) + l * L_OPT_M
                model.getCoordinateSet().get(0).setValue(state, L)
                m.setActivation(state, a)
                m.setFiberLength(state, l * L_OPT_M)
                model.realizeDynamics(state)
                # hill_mj's state: MTU L/X beyond L_ref, CE shortening x from the fibre length
                x = mu.ce_length_ref_L0 - l * L_OPT_M / mu.length_scale_m
                e = L / mu.length_scale_m - mu.length_ref_L0
                length, fl, _ = actuator.fibre_state(law, e, x)
                passive = actuator.passive_stress(law, x, length) / mu.params.P0_mN_mm2
                ft = actuator.tendon_stress(law, e + x) / mu.params.P0_mN_mm2
                V = -actuator.ce_velocity(law, e, 0.0, x, a) / vmax_L0
                worst["FL"] = max(worst["FL"], abs(fl - m.getActiveForceLengthMultiplier(state)))
                worst["FP"] = max(worst["FP"], abs(passive - m.getPassiveForceMultiplier(state)))
                worst["tendon"] = max(worst["tendon"], abs(ft - m.getTendonForce(state) / F0_N))
                theirs = m.getNormalizedFiberVelocity(state)
                if abs(theirs) > MILLARD_SPEED_LIMIT:  # beyond hill_mj's cap (undamped, at the activation floor)
                    assert V == pytest.approx(math.copysign(MILLARD_SPEED_LIMIT, theirs), rel=1e-12)
                    capped += 1
                else:
                    worst["V"] = max(worst["V"], abs(V - theirs) / max(1.0, abs(V)))
                states += 1
    assert states == 192 and max(worst["FL"], worst["FP"], worst["tendon"]) < CURVE_TOL and worst["V"] < VELOCITY_TOL, worst
    assert capped < 20, capped


RECORD_S, DURATION_S = 0.002, 0.2


def _forward(osim, path, L0: float, v: float, u: float, dt: float):
    """OpenSim's and hill_mj's runs of the MTU at L0 + v t (m) at constant excitation u, both from
    equilibrium: (OpenSim's tendon forces N, fibre lengths m, activations; hill_mj's forces, fibre
    lengths) on the RECORD_S grid."""
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
    model.addBody(body)
    joint = osim.SliderJoint("q", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0))
    coordinate = joint.updCoordinate()
    coordinate.set_default_value(L0)
    coordinate.setPrescribedFunction(osim.LinearFunction(v, L0) if v else osim.Constant(L0))
    coordinate.set_prescribed(True)
    model.addJoint(joint)
    muscle = millard(osim)
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(muscle)
    controller = osim.PrescribedController()
    controller.setName("u")
    controller.addActuator(muscle)
    controller.prescribeControlForActuator("mi", osim.Constant(u))
    model.addController(controller)
    model.finalizeConnections()
    model.printToXML(str(path))
    state = model.initSystem()
    m = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(0))
    m.setActivation(state, u)
    model.equilibrateMuscles(state)
    manager = osim.Manager(model)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(1e-8)
    manager.initialize(state)
    times = np.arange(0.0, DURATION_S + 1e-9, RECORD_S)
    theirs = []
    for t in times:
        if t > 0.0:
            state = manager.integrate(float(t))
        model.realizeDynamics(state)
        theirs.append((m.getTendonForce(state), m.getFiberLength(state), m.getActivation(state)))

    mj, mu = _hill(path, L0, dt)
    d = mujoco.MjData(mj)

    def clamp(t):
        d.qpos[0], d.qvel[0] = L0 + v * t, v
        d.ctrl[mu.actuator] = u

    clamp(0.0)
    hill_mj.equilibrate(mj, d, activation=u)  # static, as OpenSim's equilibrateMuscles (its fibre still at t = 0)
    every, n = round(RECORD_S / dt), round(DURATION_S / dt)
    ours = []
    with hill_mj.installed():
        for k in range(n + 1):
            if k % every == 0:  # the step's end: act after mj_step with the MTU where L(t) puts it
                mujoco.mj_fwdPosition(mj, d)
                ours.append((float(d.act[mu.force_adr]) * mu.force_scale_N, mu.fibre_length_m(d)))
            if k == n:
                break
            clamp(k * dt)
            mujoco.mj_step(mj, d)
            d.qpos[0] = L0 + v * (k + 1) * dt
    theirs, ours = np.array(theirs), np.array(ours)
    return theirs[:, 0], theirs[:, 1], theirs[:, 2], ours[:, 0], ours[:, 1]


#: The shortening ramp's largest gaps to OpenSim (tendon force in F0, fibre length in L_opt), measured with the
#: same model on both sides (excitations 1 and 0.5: 0.86 and 0.71 % F0 at 1 ms, 0.086 and 0.070 % at 0.1 ms): hill_mj's
#: backward-Euler step error, first order in dt (ratio 10.0 per tenfold step). The bounds are these + 15 %.
FORWARD_RAMP = {1e-3: (0.0086, 0.00051), 1e-4: (0.00086, 5.1e-5)}


@pytest.mark.parametrize("u", [1.0, 0.5])
@pytest.mark.parametrize("case", ["iso-0.8", "iso-1.0", "iso-1.2", "shorten"])
def test_a_forward_simulation_follows_opensims(osim, tmp_path, case, u):
    if case == "shorten":  # 0.5 L_opt/s from 1.1 L_opt: 0.1 L_opt shorter after 0.2 s
        L0, v = 1.03 * SLACK_M + 1.1 * L_OPT_M, -0.5 * L_OPT_M
    else:
        L0, v = 1.03 * SLACK_M + float(case.split("-")[1]) * L_OPT_M, 0.0
    for dt in ((1e-3, 1e-4) if case == "shorten" else (1e-3,)):
        f_os, l_os, a_os, f_mj, l_mj = _forward(osim, tmp_path / "mi.osim", L0, v, u, dt)
        assert np.ptp(a_os) < 1e-9 and a_os[0] == pytest.approx(u)  # the activation held still
        force, fibre = np.max(np.abs(f_mj - f_os)) / F0_N, np.max(np.abs(l_mj - l_os)) / L_OPT_M
        if case == "shorten":
            assert force < 1.15 * FORWARD_RAMP[dt][0] and fibre < 1.15 * FORWARD_RAMP[dt][1], (force, fibre)
            assert l_os[0] - l_os[-1] > 0.05 * L_OPT_M and l_mj[0] - l_mj[-1] > 0.05 * L_OPT_M  # it moved
        else:
            assert force < 1e-8 and fibre < 1e-8, (force, fibre)
