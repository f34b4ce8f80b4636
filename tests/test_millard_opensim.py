"""The millard2012 family against OpenSim 4.6's own Millard2012EquilibriumMuscle (marked `opensim`; skipped without it).

One Millard2012EquilibriumMuscle (F0 600 N, L_opt 0.09 m, tendon slack 0.2 m, vmax 9 L_opt/s) with every curve
parameter hill_mj keeps per muscle off its default (fiber_damping 0.05, minimum_activation 0.02, tendon strain at
F0 0.035, passive strain at F0 0.55, max_eccentric_velocity_force_multiplier 1.6, transition_norm_fiber_length
0.6259 as OpenSim's example models have it) is built with the opensim API on a slider and saved as .osim; hill_mj
reads it with ``from_osim`` (the millard2012 family and Millard's tendon, its defaults).

* The fibre state: at fibre lengths 0.5-1.6 L_opt, tendon strains 0.005-0.05 and activations 1, 0.5, 0.2 and
  0.01 (below the minimum), OpenSim's active and passive force-length multipliers, tendon force and normalised
  fibre velocity (its Newton solve of the damped balance, Millard et al. 2013 eq. 8; with fiber_damping 0, the
  undamped model, its ForceVelocityInverseCurve, eq. 6) equal hill_mj's (hill_mj.engine.actuator.ce_velocity on the same
  state) at 192 states: the curves within 3e-14, the velocity within 8.1e-10 damped (OpenSim's Newton stops at a
  force error of 1e-10 F0) and 2.1e-12 undamped (16 of its states beyond hill_mj's 1000 vmax cap, which holds).
* Forward (OpenSim's Manager, RungeKuttaMerson at accuracy 1e-8; hill_mj's backward Euler at 1 ms and 0.1 ms, the MTU
  length prescribed, both from equilibrium at the excitation, held, so the activation stays still on both sides):
  isometric at 0.8, 1.0 and 1.2 L_opt and a shortening ramp at 0.5 L_opt/s from 1.1 L_opt for 0.2 s, at
  excitations 1 and 0.5, both started in the static equilibrium (OpenSim's equilibrateMuscles leaves the fibre
  still at t = 0; so does hill_mj.equilibrate without ``moving``). Isometric: the same balance, within 1e-8 F0
  (measured 4.1e-10 F0, 2.7e-11 L_opt). The ramp: hill_mj's first-order step error (FORWARD_RAMP below:
  0.86 % F0 at 1 ms, 0.086 % at 0.1 ms).
* The fibre at OpenSim's shortest (minimum_fiber_length, below which OpenSim never lets a Millard fibre go): from an
  MTU too short for that fibre and the slack tendon together (damped, undamped, pennated at the pennation bound, and
  from a fibre set shorter still), stretched and released on a cosine: OpenSim's forward run within 0.13-0.23 % F0
  at 0.1 ms, first order in dt (CLAMP_GAP).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.engine import actuator
from hill_mj.physics.curves import MILLARD_FL_MIN_ACTIVE, MILLARD_SPEED_LIMIT, MillardCurves
from hill_mj.limbs.osim import from_osim
from hill_mj.physics.pennation import MIN_PENNATION_COS
from _opensim import attach, manager_rows, prescribed_slider
from test_osim import _slider_model

pytestmark = pytest.mark.opensim

F0_N, L_OPT_M, SLACK_M, VMAX = 600.0, 0.09, 0.2, 9.0
CURVES = MillardCurves(max_contraction_velocity=VMAX, fiber_damping=0.05, minimum_activation=0.02,
                       passive_fiber_strain_at_one_norm_force=0.55, tendon_strain_at_one_norm_force=0.035,
                       max_eccentric_velocity_force_multiplier=1.6, transition_norm_fiber_length=0.6259)


def millard(osim, name: str = "mi", damping: float = CURVES.fiber_damping, pennation_rad: float = 0.0):
    muscle = osim.Millard2012EquilibriumMuscle(name, F0_N, L_OPT_M, SLACK_M, pennation_rad)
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
    """hill_mj's model of the .osim at ``path``: the slider's qpos0 (where from_osim sizes the muscle) at
    ``length_m``, m."""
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
    law = actuator.velocity_law(mj.actuator_dynprm[0], mj.actuator_gainprm[0], hill_mj.engine.model.tendon_slots(mj, 0))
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


def _forward(osim, path, L0: float, v: float, u: float, dt: float, *, rise_m: float = 0.0, duration_s: float = DURATION_S,
             damping: float = CURVES.fiber_damping, pennation_rad: float = 0.0, fibre_m: float | None = None):
    """OpenSim's and hill_mj's runs of the MTU at L0 + v t (m), or, with ``rise_m``, at
    L0 + rise_m (1 - cos(2 pi t / duration_s)) / 2 (up and back down over the run), at constant excitation u,
    both from equilibrium, or with ``fibre_m`` from that fibre length (OpenSim's setFiberLength, hill_mj's
    act, no equilibrium): (OpenSim's tendon forces N, fibre lengths m, activations; hill_mj's forces, fibre
    lengths) on the RECORD_S grid."""
    w = 2.0 * math.pi / duration_s

    def length(t):
        if rise_m:
            return L0 + 0.5 * rise_m * (1.0 - math.cos(w * t)), 0.5 * rise_m * w * math.sin(w * t)
        return L0 + v * t, v

    if rise_m:  # OpenSim's Sine: A sin(w t + phase) + offset
        prescribed = osim.Sine(-0.5 * rise_m, w, 0.5 * math.pi, L0 + 0.5 * rise_m)
    else:
        prescribed = osim.LinearFunction(v, L0) if v else osim.Constant(L0)
    model, body = prescribed_slider(osim, prescribed, L0)
    attach(osim, model, body, millard(osim, damping=damping, pennation_rad=pennation_rad), path, osim.Constant(u))
    state = model.initSystem()
    m = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(0))
    m.setActivation(state, u)
    if fibre_m is None:
        model.equilibrateMuscles(state)
    else:
        m.setFiberLength(state, fibre_m)
    theirs = manager_rows(osim, model, state, lambda s: (m.getTendonForce(s), m.getFiberLength(s), m.getActivation(s)),
                          np.arange(0.0, duration_s + 1e-9, RECORD_S), 1e-8)

    mj, mu = _hill(path, SLACK_M + L_OPT_M * math.cos(pennation_rad) if rise_m else L0, dt, damping)
    d = mujoco.MjData(mj)

    def clamp(t):
        d.qpos[0], d.qvel[0] = length(t)
        d.ctrl[mu.actuator] = u

    clamp(0.0)
    hill_mj.equilibrate(mj, d, activation=u)  # static, as OpenSim's equilibrateMuscles (its fibre still at t = 0)
    if fibre_m is not None:  # the fibre itself, along the tendon: s = Lce_ref - l_p
        h = L_OPT_M * math.sin(pennation_rad)
        d.act[mu.ce_adr] = mu.ce_length_ref_L0 - math.sqrt(fibre_m**2 - h**2) / mu.length_scale_m
        mujoco.mj_fwdPosition(mj, d)
        d.act[mu.force_adr] = mu.tendon_stress(mu.se_length(d) - mu.params.Lse0_L0)
    every, n = round(RECORD_S / dt), round(duration_s / dt)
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
            d.qpos[0] = length((k + 1) * dt)[0]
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


# --- the fibre at OpenSim's shortest (Millard2012EquilibriumMuscle's minimum_fiber_length) ---------------------------
#
# OpenSim never lets a Millard fibre be shorter than its minimum_fiber_length, max(min_norm_active_fiber_length Lopt,
# the pennation bound h / sin(acos 0.1)) (clampFiberLength on every fibre length it sets or reads; its equilibrium
# stops there too, "at its minimum fiber length"). Where the MTU is shorter than the tendon slack length plus that
# fibre (along the tendon), OpenSim's fibre waits at that length beside a slack tendon until the MTU has taken up
# the slack. Each case starts there (or from a fibre set shorter still, which OpenSim's setFiberLength raises to it)
# and stretches the MTU by CLAMP_RISE_M on a cosine over 0.6 s, up and back down, at excitation 0.5: the tendon goes taut,
# the fibre is pulled out and loaded, and the tendon goes slack again on the way back.

CLAMP_DURATION_S, CLAMP_RISE_M = 0.6, 0.08
#: The cases: (damping, pennation angle, rad, starting MTU length, m, fibre length set at the start, m or None).
#: 0.23 m < 0.2 + 0.4441 x 0.09 = 0.240 m; pennated at 0.6 rad the pennation bound (0.5675 Lopt, 0.0051 m along the
#: tendon) is the shortest fibre, and 0.203 m < 0.2051 m.
CLAMP_CASES = {
    "damped": (CURVES.fiber_damping, 0.0, 0.23, None),
    "undamped": (0.0, 0.0, 0.23, None),
    "pennated": (CURVES.fiber_damping, 0.6, 0.203, None),
    "set-shorter": (CURVES.fiber_damping, 0.0, 0.23, 0.3 * L_OPT_M),
}
#: The largest gaps to OpenSim's tendon force, F0, at 1 ms / 0.1 ms, as measured (the bounds: these + 15 %, and
#: 1 % F0 at 0.1 ms): damped 0.0128 / 0.00128, undamped 0.0225 / 0.00234, pennated 0.0112 / 0.00112, set-shorter
#: 0.0128 / 0.00128, 9.6-10.0x per tenfold step: hill_mj's first-order step error. Before hill_mj kept its fibres
#: at OpenSim's shortest (its equilibrium put the fibre where the tendon is just taut, 0.333 Lopt, pennated 0.003 m
#: along the tendon against the bound's 0.0051 m; its update let a fibre set shorter stay there, pulled out by its damping alone) the gaps were
#: 0.0164 / 0.0167, 0.0745 / 0.0746, 0.0280 / 0.0281 and 0.0407 / 0.0187 F0: a model difference, not shrinking with dt.
CLAMP_GAP = {"damped": {1e-3: 0.0128, 1e-4: 0.00128}, "undamped": {1e-3: 0.0226, 1e-4: 0.00235},
             "pennated": {1e-3: 0.0113, 1e-4: 0.00113}, "set-shorter": {1e-3: 0.0128, 1e-4: 0.00128}}


@pytest.mark.parametrize("case", list(CLAMP_CASES))
def test_a_fibre_at_opensims_shortest_follows_opensims_forward_run(osim, tmp_path, case):
    damping, pennation, L0, fibre = CLAMP_CASES[case]
    shortest = max(MILLARD_FL_MIN_ACTIVE * L_OPT_M, L_OPT_M * math.sin(pennation) / math.sqrt(1.0 - MIN_PENNATION_COS**2))
    # a fibre set shorter: hill_mj's first record is the state as set (OpenSim's setFiberLength has already raised
    # its fibre to the shortest); the first step takes it there
    start = 0 if fibre is None else 1
    gaps, fibres = {}, {}
    for dt in (1e-3, 1e-4):
        f_os, l_os, a_os, f_mj, l_mj = _forward(osim, tmp_path / "mi.osim", L0, 0.0, 0.5, dt, rise_m=CLAMP_RISE_M,
                                                duration_s=CLAMP_DURATION_S, damping=damping, pennation_rad=pennation,
                                                fibre_m=fibre)
        gaps[dt] = np.max(np.abs(f_mj[start:] - f_os[start:])) / F0_N
        fibres[dt] = (l_mj[start], np.min(l_mj[start:]))
        assert l_os[0] == pytest.approx(shortest, rel=1e-9) and f_os[0] == 0.0  # OpenSim's: its shortest, slack
        assert f_os.max() > 0.5 * F0_N and f_os[-1] == 0.0  # loaded, and slack again at the end
    assert gaps[1e-4] < 0.01 and all(gaps[dt] < 1.15 * CLAMP_GAP[case][dt] for dt in gaps), gaps
    assert 8.0 < gaps[1e-3] / gaps[1e-4] < 12.0, gaps  # first order in dt: the step's error, nothing else
    for first, least in fibres.values():  # hill_mj's fibre starts at OpenSim's shortest and is never shorter
        assert first == pytest.approx(shortest, rel=1e-9) and least > shortest * (1.0 - 1e-9), (first, least, shortest)
