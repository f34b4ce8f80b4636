"""The thelen2003 family against OpenSim 4.6's own Thelen2003Muscle (marked `opensim`; skipped without it).

One Thelen2003Muscle (F0 600 N, L_opt 0.09 m, tendon slack 0.2 m, pennation 0 unless said,
and every curve parameter off its default: vmax 9 L_opt/s, FmaxTendonStrain 0.035,
FmaxMuscleStrain 0.55, KshapeActive 0.5, KshapePassive 4.5, Af 0.3, Flen 1.6,
fv_linear_extrap_threshold 0.9; minimum_activation 0.01) is built with the opensim API on a slider
and saved as .osim; hill_mj reads it with ``from_osim``.

* Curves: at fibre lengths 0.5-1.6 L_opt, tendon strains 0.005-0.05 and activations 1, 0.5, 0.2 and
  0.005 (below the minimum), OpenSim's active and passive force-length multipliers, tendon force,
  normalised fibre velocity (from its inverted force-velocity curve at that force state) and
  force-velocity multiplier equal hill_mj.physics.curves' to 1e-12 (measured: 3e-16, 3e-15, 1e-14, 4e-15 and
  2e-13).
* Equilibrium (``equilibrateMuscles`` against ``hill_mj.equilibrate``) at fibres near 0.8-1.2 L_opt
  (MTU 1.03 slack + f L_opt) and activations 1, 0.5, 0.2: tendon force within 2 % F0 (measured
  -0.02 to +1.07 % F0; +0.19 % at most at full activation), fibre length within 0.03 L_opt (measured
  0.0025 L_opt at full activation, 0.016 at 0.5, 0.024 at 0.2).
* A one-joint arm (a PinJoint elbow, a flexor and an extensor Thelen2003Muscle at OpenSim's default
  curves, straight paths between the same points as a MuJoCo hinge arm's spatial tendons): at elbow
  angles -0.6 to 0.6 rad (fibres 0.72-1.27 L_opt) and activations 1, 0.5, 0.2, every muscle's
  equilibrium tendon force within 2 % F0 of OpenSim's (measured 0.70 % F0 at most), its MTU length
  equal to 1e-12 m.
* Forward (OpenSim's Manager, RungeKuttaMerson at accuracy 1e-8; hill_mj backward Euler at 1 ms,
  the MTU length prescribed, both started in equilibrium at the excitation, held constant, so
  the activation dynamics stay still on both sides: OpenSim's activation varied by 0 over each run):
  isometric at 0.8, 1.0 and 1.2 L_opt and a shortening ramp at 0.5 L_opt/s from 1.1 L_opt, 0.2 s, at
  excitations 1, 0.5 and 0 (OpenSim's and hill_mj's minimum activation 0.01): tendon force within
  1.5 % F0 (measured at most 0.69 % F0 at 1 ms, 0.14 % at 0.1 ms in the ramp; 1.38 % in the relaxed
  1.2 L_opt case, the passive force on the tendon's toe), fibre length within 0.025 L_opt (measured
  0.021 at most, the ramp at 0.5).
* Pennation (``pennation_angle_at_optimal`` 0.2, 0.35 and 0.5 rad; hill_mj's thelen2003 family keeps the
  angle in gainprm[2]): equilibrium at fibres near 0.8, 1.0 and 1.2 L_opt and activations 1 and 0.5:
  tendon force within 1.5 % F0 (measured -0.04 to +0.81 % F0, the largest at 0.5 rad), fibre length
  within 0.03 L_opt (measured +0.0006 to +0.0167 L_opt, the largest at activation 0.5 as without
  pennation) and pennation angle within 0.02 rad (measured 0.0139 rad at most, hill_mj's smaller: its
  fibre is the longer). The same static balance with Thelen's tendon curve in place of hill_mj's line,
  solved here with brentq on hill_mj.physics.curves' Thelen curves and the constant-thickness geometry, gives
  OpenSim's fibre length to 7.5e-11 L_opt and tendon force to 1.9e-9 F0: the tendon is all of the gap.
  Forward, the shortening ramp at 0.44 rad: within 0.58 % F0 (0.12 % at 0.1 ms), 0.008 L_opt and
  0.0037 rad.

What limits the agreement is the tendon: hill_mj's is linear, through OpenSim's (FmaxTendonStrain,
F0); Thelen's has an exponential toe up to 0.609 FmaxTendonStrain (hill_mj.physics.curves.thelen_tendon_force)
and is stiffer beyond it. At F0 both stretch alike; below it the toe stretches more (at 0.5 F0 a
strain of 0.0253 against the line's 0.0175: 1.6 mm, the 0.016 L_opt longer fibre of hill_mj at
activation 0.5), so hill_mj's fibre is longer, and where FL or the passive curve slopes the force
differs by that slope times the length (at 1.2 L_opt and activation 0.2: 1.07 % F0). With the
curves equal to 1e-12 above, no other difference remains at a static pose.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.physics.curves import (ThelenCurves, thelen_force_length, thelen_force_velocity, thelen_passive,
                            thelen_tendon_force, thelen_velocity)
from hill_mj.limbs.osim import from_osim
from scipy.optimize import brentq
from _opensim import attach, equilibrium, manager_rows, prescribed_slider
from test_osim import _slider_model, mjcf

pytestmark = pytest.mark.opensim

F0_N, L_OPT_M, SLACK_M = 600.0, 0.09, 0.2
#: The muscle's curve parameters, all off OpenSim's defaults (but minimum_activation, 0.01).
SETTINGS = {"max_contraction_velocity": 9.0, "FmaxTendonStrain": 0.035, "FmaxMuscleStrain": 0.55,
            "KshapeActive": 0.5, "KshapePassive": 4.5, "Af": 0.3, "Flen": 1.6, "fv_linear_extrap_threshold": 0.9}
CURVES = ThelenCurves(**SETTINGS)


def thelen(osim, name: str = "th"):
    muscle = osim.Thelen2003Muscle(name, F0_N, L_OPT_M, SLACK_M, 0.0)
    for prop, value in SETTINGS.items():
        getattr(muscle, f"set_{prop}")(value)
    return muscle


def test_thelens_curves_are_opensims_to_rounding(osim):
    model = _slider_model(osim, [(thelen(osim), 0.3)])
    state = model.initSystem()
    m = osim.Thelen2003Muscle.safeDownCast(model.getMuscles().get(0))
    worst = dict.fromkeys(("FL", "FP", "tendon", "V", "FV"), 0.0)
    states = 0
    for a in (1.0, 0.5, 0.2, 0.005):  # 0.005: below the minimum activation, which both clamp to 0.01
        for l in np.linspace(0.5, 1.6, 12):
            for strain in (0.005, 0.02, 0.035, 0.05):  # the tendon's toe, its line, beyond F0
                model.getCoordinateSet().get(0).setValue(state, SLACK_M * (1.0 + strain) + l * L_OPT_M)
                m.setActivation(state, a)
                m.setFiberLength(state, l * L_OPT_M)
                model.realizeDynamics(state)
                fl, fp = m.getActiveForceLengthMultiplier(state), m.getPassiveForceMultiplier(state)
                ft = m.getTendonForce(state) / F0_N
                V = m.getNormalizedFiberVelocity(state)  # OpenSim's fibre velocity at this force state
                worst["FL"] = max(worst["FL"], abs(fl - float(thelen_force_length(l, CURVES.KshapeActive))))
                worst["FP"] = max(worst["FP"], abs(fp - float(thelen_passive(l, CURVES.KshapePassive,
                                                                             CURVES.FmaxMuscleStrain))))
                worst["tendon"] = max(worst["tendon"], abs(ft - float(thelen_tendon_force(1.0 + strain,
                                                                                          CURVES.FmaxTendonStrain))))
                worst["V"] = max(worst["V"], abs(V - thelen_velocity(ft - fp, a, fl, CURVES)) / max(1.0, abs(V)))
                worst["FV"] = max(worst["FV"], abs(m.getForceVelocityMultiplier(state)
                                                   - float(thelen_force_velocity(V, a, CURVES))))
                states += 1
    assert states == 192
    assert max(worst.values()) < 1e-12, worst


#: MTU lengths of the static and isometric comparisons: fibres near 0.8-1.2 L_opt.
FIBRES = (0.8, 0.9, 1.0, 1.1, 1.2)


def _hill_muscle(path, length_m: float, tendon: str = "linear"):
    spec = mujoco.MjSpec.from_string(mjcf({"th": length_m}))
    result = from_osim(path, spec, linear_tendon=tendon == "linear")
    assert [m.name for m in result.mapped] == ["th"] and result.mapped[0].attached is not None
    mj = spec.compile()
    mu = hill_mj.muscle(mj, "th")
    assert mu.curves == "thelen2003" and mu.tendon_curve == tendon
    got, want = dataclasses.asdict(mu.thelen_curves), dataclasses.asdict(ThelenCurves(**SETTINGS))
    assert got == pytest.approx(want, rel=1e-12)  # (vmax and the tendon strain come back from b P0 / a and alpha)
    return mj, mu


#: With Thelen's own tendon curve (tendon_curve="thelen2003", from_osim's default) the equilibrium is OpenSim's:
#: the same balance on both sides (measured: equilibrium forces within 8.4e-10 F0 and fibre lengths within 3.8e-11
#: L_opt at fibres 0.8-1.2 L_opt and activations 1, 0.5, 0.2; the isometric forward runs within 8.4e-10 F0 and
#: 2.2e-10 L_opt).
SAME_TENDON_F0, SAME_TENDON_LOPT = 1e-8, 1e-9


@pytest.mark.parametrize("tendon", ["linear", "thelen2003"])
@pytest.mark.parametrize("activation", [1.0, 0.5, 0.2])
def test_the_equilibrium_tendon_force_is_opensims_within_2_percent_of_F0(osim, tmp_path, activation, tendon):
    """With the linear tendon (linear_tendon=True) within 2 % F0 and 0.03 L_opt (0.3 % and 0.004 at full
    activation); with Thelen's tendon within SAME_TENDON_F0 and SAME_TENDON_LOPT."""
    forces, fibres = [], []
    for fibre in FIBRES:
        L = 1.03 * SLACK_M + fibre * L_OPT_M
        path = tmp_path / "th.osim"
        model = _slider_model(osim, [(thelen(osim), L)])
        model.printToXML(str(path))
        state, m = equilibrium(model, osim.Muscle, activation)
        mj, mu = _hill_muscle(path, L, tendon)
        d = mujoco.MjData(mj)
        d.ctrl[:] = activation
        hill_mj.equilibrate(mj, d, activation=activation)
        with hill_mj.installed():
            mujoco.mj_forward(mj, d)  # the actuator force of the equilibrium state
        forces.append((mu.force_N(d) - m.getTendonForce(state)) / F0_N)
        fibres.append(mu.ce_length_m(d) / L_OPT_M - m.getNormalizedFiberLength(state))
    if tendon == "thelen2003":
        assert np.max(np.abs(forces)) < SAME_TENDON_F0 and np.max(np.abs(fibres)) < SAME_TENDON_LOPT, (forces, fibres)
        return
    assert np.max(np.abs(forces)) < 0.02, forces
    assert np.max(np.abs(fibres)) < 0.03, fibres
    if activation == 1.0:  # near F0 the two tendons stretch alike: closer still
        assert np.max(np.abs(forces)) < 0.003 and np.max(np.abs(fibres)) < 0.004, (forces, fibres)


#: The arm: the muscles' path points (m; origins on the ground, insertions on the forearm, which turns
#: about z at the origin) and (F0 N, L_opt m, tendon slack m).
ORIGINS = {"flexor": (0.02, 0.30, 0.0), "extensor": (-0.03, 0.28, 0.0)}
INSERTIONS = {"flexor": (0.05, 0.02, 0.0), "extensor": (-0.025, 0.0, 0.0)}
ARM_MUSCLES = {"flexor": (700.0, 0.11, 0.17), "extensor": (500.0, 0.10, 0.17)}
ARM_MJCF = """<mujoco><option timestep="0.001" gravity="0 0 0"/>
  <worldbody>{origins}<body name="forearm"><joint name="elbow" type="hinge" axis="0 0 1" armature="1e3"/>
  <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>{insertions}</body></worldbody>
  <tendon>{tendons}</tendon></mujoco>"""


def _arm_mjcf() -> str:
    def sites(points, suffix):
        return "".join(f'<site name="{n}_{suffix}" pos="{" ".join(map(str, p))}"/>' for n, p in points.items())

    tendons = "".join(f'<spatial name="{n}"><site site="{n}_o"/><site site="{n}_i"/></spatial>' for n in ORIGINS)
    return ARM_MJCF.format(origins=sites(ORIGINS, "o"), insertions=sites(INSERTIONS, "i"), tendons=tendons)


@pytest.mark.parametrize("tendon", ["linear", "thelen2003"])
def test_every_muscle_of_an_arm_is_within_2_percent_of_F0_of_opensims_at_several_poses(osim, tmp_path, tendon):
    model = osim.Model()
    body = osim.Body("forearm", 1.0, osim.Vec3(0.15, 0, 0), osim.Inertia(1e-2))
    model.addBody(body)
    model.addJoint(osim.PinJoint("elbow", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0),
                                 osim.Vec3(0)))
    for name, (F0, lopt, slack) in ARM_MUSCLES.items():
        muscle = osim.Thelen2003Muscle(name, F0, lopt, slack, 0.0)  # OpenSim's default curves
        muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(*ORIGINS[name]))
        muscle.addNewPathPoint("insertion", body, osim.Vec3(*INSERTIONS[name]))
        model.addForce(muscle)
    model.finalizeConnections()
    path = tmp_path / "arm.osim"
    model.printToXML(str(path))
    state = model.initSystem()
    spec = mujoco.MjSpec.from_string(_arm_mjcf())
    assert [m.curves for m in from_osim(path, spec, linear_tendon=tendon == "linear").mapped] == ["thelen2003"] * 2
    mj = spec.compile()
    d = mujoco.MjData(mj)
    gaps, fibres = [], []
    for activation in (1.0, 0.5, 0.2):
        for angle in (-0.6, -0.3, 0.0, 0.3, 0.6):
            model.getCoordinateSet().get(0).setValue(state, angle)
            for i in range(2):
                osim.Muscle.safeDownCast(model.getMuscles().get(i)).setActivation(state, activation)
            model.equilibrateMuscles(state)
            model.realizeDynamics(state)
            d.qpos[0] = angle
            d.ctrl[:] = activation
            hill_mj.equilibrate(mj, d, activation=activation)
            mujoco.mj_forward(mj, d)
            for i, name in enumerate(ARM_MUSCLES):
                m, mu = osim.Muscle.safeDownCast(model.getMuscles().get(i)), hill_mj.muscle(mj, name)
                assert mu.length_m(d) == pytest.approx(m.getLength(state), abs=1e-12)  # the same geometry
                gaps.append((mu.force_N(d) - m.getTendonForce(state)) / ARM_MUSCLES[name][0])
                fibres.append(m.getNormalizedFiberLength(state))
    assert min(fibres) < 0.75 and max(fibres) > 1.25  # both sides of the plateau, and the passive curve
    # with Thelen's tendon the same balance as OpenSim's: measured 6.4e-9 F0 (the arm's geometry to 1e-12 m)
    assert np.max(np.abs(gaps)) < (0.02 if tendon == "linear" else 2e-8), gaps


FORWARD_MJCF = """<mujoco><option timestep="{dt}" gravity="0 0 0"/>
  <worldbody><body name="b"><joint name="q" type="slide" axis="1 0 0" ref="{ref}" armature="1e9"/>
  <geom size="0.01" mass="0.001"/></body></worldbody>
  <tendon><fixed name="m"><joint joint="q" coef="1"/></fixed></tendon></mujoco>"""
RECORD_S, DURATION_S = 0.002, 0.2


def _forward(osim, path, L0: float, v: float, u: float, dt: float, pennation: float = 0.0, tendon: str = "linear"):
    """OpenSim's and hill_mj's runs of the MTU at L0 + v t (m) at constant excitation u, both from
    equilibrium: (OpenSim's tendon forces N, fibre lengths m, activations, pennation angles rad; hill_mj's
    forces, fibre lengths, pennation angles) on the RECORD_S grid."""
    model, body = prescribed_slider(osim, osim.LinearFunction(v, L0) if v else osim.Constant(L0), L0)
    muscle = thelen(osim, "m")
    muscle.set_pennation_angle_at_optimal(pennation)
    attach(osim, model, body, muscle, path, osim.Constant(u))
    state = model.initSystem()
    m = osim.Thelen2003Muscle.safeDownCast(model.getMuscles().get(0))
    m.setActivation(state, max(u, 0.01))  # OpenSim's excitation and activation never go below 0.01
    model.equilibrateMuscles(state)
    theirs = manager_rows(osim, model, state, lambda s: (m.getTendonForce(s), m.getFiberLength(s), m.getActivation(s),
                                                         m.getPennationAngle(s)),
                          np.arange(0.0, DURATION_S + 1e-9, RECORD_S), 1e-8)

    spec = mujoco.MjSpec.from_string(FORWARD_MJCF.format(dt=dt, ref=L0))
    from_osim(path, spec, linear_tendon=tendon == "linear")  # (Thelen's tendon: the force slot's F z)
    mj = spec.compile()
    d = mujoco.MjData(mj)
    mu = hill_mj.muscle(mj, "m")

    def clamp(t):
        d.qpos[0], d.qvel[0] = L0 + v * t, v
        d.ctrl[mu.actuator] = u

    clamp(0.0)
    hill_mj.equilibrate(mj, d, activation=u, moving=True)
    every, n = round(RECORD_S / dt), round(DURATION_S / dt)
    ours = []
    with hill_mj.installed():
        for k in range(n + 1):
            if k % every == 0:  # the step's end: act after mj_step with the MTU where L(t) puts it
                mujoco.mj_fwdPosition(mj, d)
                stretch_m = mu.se_length(d) * mu.length_scale_m - SLACK_M
                force = (F0_N * max(stretch_m, 0.0) / (CURVES.FmaxTendonStrain * SLACK_M) if tendon == "linear"
                         else float(d.act[mu.force_adr]) * mu.force_scale_N)
                ours.append((force, mu.fibre_length_m(d), mu.pennation_rad(d)))
            if k == n:
                break
            clamp(k * dt)
            mujoco.mj_step(mj, d)
            d.qpos[0] = L0 + v * (k + 1) * dt
    theirs, ours = np.array(theirs), np.array(ours)
    return theirs[:, 0], theirs[:, 1], theirs[:, 2], theirs[:, 3], ours[:, 0], ours[:, 1], ours[:, 2]


@pytest.mark.parametrize("u", [1.0, 0.5, 0.0])
@pytest.mark.parametrize("case", ["iso-0.8", "iso-1.0", "iso-1.2", "shorten"])
def test_a_forward_simulation_follows_opensims(osim, tmp_path, case, u):
    if case == "shorten":  # 0.5 L_opt/s from 1.1 L_opt: 0.1 L_opt shorter after 0.2 s
        L0, v = 1.03 * SLACK_M + 1.1 * L_OPT_M, -0.5 * L_OPT_M
    else:
        L0, v = 1.03 * SLACK_M + float(case.split("-")[1]) * L_OPT_M, 0.0
    f_os, l_os, a_os, _, f_mj, l_mj, _ = _forward(osim, tmp_path / "m.osim", L0, v, u, 1e-3)
    assert np.ptp(a_os) < 1e-9 and a_os[0] == pytest.approx(max(u, 0.01))  # the activation held still
    assert np.max(np.abs(f_mj - f_os)) / F0_N < 0.015
    assert np.max(np.abs(l_mj - l_os)) / L_OPT_M < 0.025
    if case == "shorten":  # the fibre did move, and the force fell with its speed on both sides
        assert l_os[0] - l_os[-1] > 0.05 * L_OPT_M and l_mj[0] - l_mj[-1] > 0.05 * L_OPT_M


#: With Thelen's tendon, the shortening ramp's max |hill_mj - OpenSim| tendon force, F0, at 1 ms and 0.1 ms, per
#: excitation (measured). Below 1 ms it shrinks with dt but levels off at 10 µs at 7.8e-4, 4.0e-4 and 2.6e-4 F0
#: (fibre 3.6e-5, 1.8e-5, 8.4e-5 L_opt): the start, not the tendon nor the dynamics. At t = 0 the two sides'
#: equilibria of the moving MTU differ by that much (hill_mj.equilibrate(moving=True) has the fibre move with
#: the MTU, OpenSim's equilibrateMuscles splits the velocity otherwise), and the gap decays to 2e-7 F0 by 0.2 s
#: (measured at 10 µs, full excitation); the isometric runs agree to 1e-8 F0.
THELEN_TENDON_SHORTENING = {1.0: (0.0104, 0.00165), 0.5: (0.0088, 0.00057), 0.0: (0.00067, 0.00026)}


@pytest.mark.parametrize("u", [1.0, 0.5, 0.0])
@pytest.mark.parametrize("case", ["iso-0.8", "iso-1.0", "iso-1.2", "shorten"])
def test_with_thelens_tendon_a_forward_simulation_follows_opensims(osim, tmp_path, case, u):
    """With Thelen's own tendon curve (from_osim's default) the isometric runs from equilibrium stay at
    OpenSim's (within 1e-8 F0 and 1e-9 L_opt, the same balance); the shortening ramp is within
    THELEN_TENDON_SHORTENING (15 % margin): at 0.1 ms within 0.17 % F0, at 1 ms 1.04 % F0 at full excitation
    (the 1 % target missed there by the step error), and its fibre-length gap shrinks 5-10x from 1 ms to 0.1 ms."""
    if case == "shorten":
        L0, v = 1.03 * SLACK_M + 1.1 * L_OPT_M, -0.5 * L_OPT_M
    else:
        L0, v = 1.03 * SLACK_M + float(case.split("-")[1]) * L_OPT_M, 0.0
    gaps = []
    for dt in (1e-3, 1e-4):
        f_os, l_os, _, _, f_mj, l_mj, _ = _forward(osim, tmp_path / "m.osim", L0, v, u, dt, tendon="thelen2003")
        gaps.append((np.max(np.abs(f_mj - f_os)) / F0_N, np.max(np.abs(l_mj - l_os)) / L_OPT_M))
    (f1, l1), (f01, l01) = gaps
    if case != "shorten":
        assert max(f1, f01) < SAME_TENDON_F0 and max(l1, l01) < SAME_TENDON_LOPT, gaps
        return
    want1, want01 = THELEN_TENDON_SHORTENING[u]
    assert f1 < 1.15 * want1 and f01 < 1.15 * want01 and f01 < 0.01, gaps
    assert l01 < 0.2 * l1 and l1 < 0.001, gaps


# --- pennation (the thelen2003 family: the angle in gainprm[2]) -----------------------------------------

#: Pennated Thelen muscles against OpenSim's equilibrium: tendon force within PENNATED_FORCE_TOL F0, fibre
#: length within PENNATED_FIBRE_TOL L_opt and pennation angle within PENNATED_ANGLE_TOL rad of OpenSim's,
#: at pennation_angle_at_optimal 0.2, 0.35 and 0.5 rad, fibres near 0.8, 1.0 and 1.2 L_opt and activations
#: 1 and 0.5 (module docstring: measured values and what limits them).
PENNATED_FORCE_TOL, PENNATED_FIBRE_TOL, PENNATED_ANGLE_TOL = 0.015, 0.03, 0.02
PENNATIONS = (0.2, 0.35, 0.5)


def _pennated_l(fibre: float, pennation: float) -> float:
    """The MTU length, m, that puts a fibre near ``fibre`` L_opt at a tendon strain of 0.03."""
    h = L_OPT_M * np.sin(pennation)
    return 1.03 * SLACK_M + float(np.sqrt((fibre * L_OPT_M) ** 2 - h**2))


def _balance_with_thelens_tendon(L: float, activation: float, pennation: float) -> float:
    """The fibre length l_M, m, of a static pennated Thelen muscle at MTU length L with OpenSim's own tendon
    curve: F0 fse((L - l_M cos)/slack) = F0 (a FL(l) + FP(l)) cos, cos = sqrt(l_M² - h²)/l_M (FV(0) = 1)."""
    h = L_OPT_M * np.sin(pennation)
    a = max(activation, CURVES.minimum_activation)

    def excess(l_M):
        l_p = np.sqrt(l_M**2 - h**2)
        l = l_M / L_OPT_M
        fibre = a * float(thelen_force_length(l, CURVES.KshapeActive)) + float(
            thelen_passive(l, CURVES.KshapePassive, CURVES.FmaxMuscleStrain))
        return float(thelen_tendon_force((L - l_p) / SLACK_M, CURVES.FmaxTendonStrain)) - fibre * l_p / l_M

    # the tendon stretched far beyond F0 at the shortest fibre, slack at the longest
    longest = np.sqrt((L - SLACK_M) ** 2 + h**2)
    return float(brentq(excess, 1.001 * h, longest, xtol=1e-14, rtol=1e-15))


@pytest.mark.parametrize("pennation", PENNATIONS)
def test_a_pennated_muscles_equilibrium_is_opensims(osim, tmp_path, pennation):
    h = L_OPT_M * np.sin(pennation)
    gaps = []
    for fibre in (0.8, 1.0, 1.2):
        L = _pennated_l(fibre, pennation)
        path = tmp_path / "th.osim"
        muscle = thelen(osim)
        muscle.set_pennation_angle_at_optimal(pennation)
        model = _slider_model(osim, [(muscle, L)])
        model.printToXML(str(path))
        mj, mu = _hill_muscle(path, L)
        assert mu.pennation_angle_rad == pennation
        for activation in (1.0, 0.5):
            state, m = equilibrium(model, osim.Muscle, activation)
            d = mujoco.MjData(mj)
            d.ctrl[:] = activation
            hill_mj.equilibrate(mj, d, activation=activation)
            mujoco.mj_forward(mj, d)
            gaps.append(((mu.force_N(d) - m.getTendonForce(state)) / F0_N,
                         mu.fibre_length_m(d) / L_OPT_M - m.getNormalizedFiberLength(state),
                         mu.pennation_rad(d) - m.getPennationAngle(state)))
            # each side's own geometry: h = l_M sin(alpha) on both
            assert m.getFiberLength(state) * np.sin(m.getPennationAngle(state)) == pytest.approx(h, rel=1e-9)
            assert mu.fibre_length_m(d) * np.sin(mu.pennation_rad(d)) == pytest.approx(h, rel=1e-9)
            # the gap is the tendon's: the same balance, fibre force times cos(alpha) against Thelen's tendon
            # curve instead of hill_mj's line, solved here with brentq, is OpenSim's equilibrium
            l_M = _balance_with_thelens_tendon(L, activation, pennation)
            assert l_M == pytest.approx(m.getFiberLength(state), abs=1e-7 * L_OPT_M)
            tendon = F0_N * float(thelen_tendon_force((L - np.sqrt(l_M**2 - h**2)) / SLACK_M, CURVES.FmaxTendonStrain))
            assert tendon == pytest.approx(m.getTendonForce(state), abs=1e-6 * F0_N)
    force, fibre, angle = np.array(gaps).T
    assert np.all(np.abs(force) < PENNATED_FORCE_TOL), force
    assert np.all(np.abs(fibre) < PENNATED_FIBRE_TOL), fibre
    assert np.all(np.abs(angle) < PENNATED_ANGLE_TOL), angle


def test_a_pennated_forward_simulation_follows_opensims(osim, tmp_path):
    """The shortening ramp of the forward comparison above (0.5 L_opt/s from a fibre near 1.1 L_opt, 0.2 s,
    full excitation) with pennation_angle_at_optimal 0.44 rad (a gait model's largest): the fibre shortens
    and its angle grows by 0.038 rad. Tendon force within 1.5 % F0, fibre length within 0.025 L_opt and
    pennation angle within 0.01 rad of OpenSim's throughout (measured: 0.58 % F0, 0.008 L_opt, 0.0037 rad
    at 1 ms; 0.12 % F0 at 0.1 ms, against the unpennated ramp's 0.69 and 0.14 %)."""
    pennation = 0.44
    L0 = _pennated_l(1.1, pennation)
    f_os, l_os, a_os, p_os, f_mj, l_mj, p_mj = _forward(osim, tmp_path / "m.osim", L0, -0.5 * L_OPT_M, 1.0, 1e-3,
                                                        pennation)
    assert np.ptp(a_os) < 1e-9  # the activation held still
    assert np.max(np.abs(f_mj - f_os)) / F0_N < 0.015
    assert np.max(np.abs(l_mj - l_os)) / L_OPT_M < 0.025
    assert np.max(np.abs(p_mj - p_os)) < 0.01
    assert p_os[-1] - p_os[0] > 0.02 and p_mj[-1] - p_mj[0] > 0.02  # the angle grew as the fibre shortened
    assert l_os[0] - l_os[-1] > 0.05 * L_OPT_M and l_mj[0] - l_mj[-1] > 0.05 * L_OPT_M
