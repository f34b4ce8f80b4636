"""hill_mj.engine.warp, the Hill update on MuJoCo Warp, run on whatever Warp device is present (CPU in CI).

The kernel against the CPU engines at random states for every curve family, heat model and update;
the slider rig against the closed forms (isometric rise, isovelocity steady force and heat) with
per-world muscles; a converted limb model over 1 s against CPU MuJoCo + hill_mj with per-world
excitations and muscle parameters; and the upstream behaviour the workaround exists for.

float32: MuJoCo Warp's state is float32 (eps = 1.19e-7), the CPU engines' float64. The tolerances
below are derived from eps where they can be (each says how); Warp compiles its kernels on first
use (about a minute per model on 2 CPU cores, cached in ~/.cache/warp afterwards).
"""

from __future__ import annotations

import math
import os
import re
import warnings

import mujoco
import numpy as np
import pytest

try:
    import mujoco_warp as mjw

    from hill_mj.engine import warp as hw
except ImportError as exc:  # the optional extra: CI installs it, so there its absence fails
    if os.environ.get("CI"):
        raise
    pytest.skip(f"hill_mj[warp] is not installed ({exc})", allow_module_level=True)

import hill_mj
from hill_mj.physics import energetics, hill
from hill_mj.limbs.compare import excitation_sequence
from hill_mj.limbs.convert import convert_muscles
from hill_mj.physics.curves import MILLARD_FL_MIN_ACTIVE
from hill_mj.models import mtu, realistic
from hill_mj.physics.pennation import MIN_PENNATION_COS

from conftest import slider_spec

pytestmark = pytest.mark.warp

EPS32 = float(np.finfo(np.float32).eps)


def _cpu_forward(m: mujoco.MjModel, states: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """act_dot and actuator_force of CPU MuJoCo + hill_mj (the C kernel) at each state."""
    dots, forces = [], []
    with hill_mj.installed("compiled"):
        for st in states:
            d = mujoco.MjData(m)
            for key, value in st.items():
                getattr(d, key)[:] = value
            mujoco.mj_forward(m, d)
            dots.append(d.act_dot.copy())
            forces.append(d.actuator_force.copy())
    return np.array(dots), np.array(forces)


def _warp_forward(m: mujoco.MjModel, states: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """The same on MuJoCo Warp: one world per state, one forward pass."""
    m_w, d_w = hw.put(m, nworld=len(states))
    for key in states[0]:
        getattr(d_w, key).assign(np.array([st[key] for st in states], dtype=np.float32))
    mjw.forward(m_w, d_w)
    return d_w.act_dot.numpy().astype(float), d_w.actuator_force.numpy().astype(float)


# --- the kernel against the CPU engines, feature by feature ----------------------------------------

#: One slider MTU per feature set: (add_muscle options, the preset).
FEATURES = {
    "plain": ({}, "soleus"),
    "force_length_eccentric_shortening_heat": (
        dict(force_length_shape=0.45, eccentric_force_ratio=1.8, activation=hill_mj.Activation(),
             heat_model=energetics.barclay1993_shortening_heat("edl")), "edl"),
    "passive_umberger_implicit_exact": (
        dict(mujoco_curves=hill_mj.MuJoCoCurves(fpmax=0.5, lmax=1.6), implicit=True, activation=hill_mj.Activation(),
             activation_update="exact", heat_model=energetics.umberger2003("soleus")), "soleus"),
    "hill_implicit_eccentric": (dict(implicit=True, eccentric_force_ratio=1.8), "edl"),
    # De Groote's activation law (its log-RK4 step) on De Groote's curves at OpenSim's default b = 0.1, on
    # MuJoCo's curves at b = 10, on Hill's at a sharp switch
    "degroote2016_degroote_activation": (
        dict(curves="degroote2016", implicit=True, activation=hill_mj.Activation.degroote2016()), "edl"),
    "mujoco_degroote_activation_b10": (
        dict(curves="mujoco", implicit=True, activation=hill_mj.Activation.degroote2016(smoothing=10.0)), "edl"),
    "hill_degroote_activation_b1000": (
        dict(implicit=True, activation=hill_mj.Activation.degroote2016(0.01, 0.04, smoothing=1000.0)), "soleus"),
    "mujoco_smoothing": (
        dict(curves="mujoco", implicit=True, activation=hill_mj.Activation(0.01, 0.04, 0.1)), "edl"),
    "mujoco_exact_umberger": (
        dict(curves="mujoco", implicit=True, activation=hill_mj.Activation(), activation_update="exact",
             heat_model=energetics.umberger2003("edl")), "edl"),
    # De Groote's curves (OpenSim's defaults, no fibre damping), and damped, wide, on the passive curve,
    # with Umberger's heat (it reads De Groote's FL and passive force).
    "degroote2016": (dict(curves="degroote2016", implicit=True, activation=hill_mj.Activation()), "edl"),
    "degroote2016_damped_umberger": (
        dict(curves="degroote2016", implicit=True, activation=hill_mj.Activation(), activation_update="exact",
             optimal_length_L0=0.62, heat_model=energetics.umberger2003("soleus"),
             degroote_curves=hill_mj.DeGrooteCurves(max_contraction_velocity=hill_mj.preset("soleus").Vmax_L0_s / 0.62,
                                                    passive_fiber_strain_at_one_norm_force=0.4,
                                                    active_force_width_scale=1.5, fiber_damping=0.01)), "soleus"),
    # pennated (hill_mj.physics.pennation): 0.4 rad; and 0.3 rad, damped, with Umberger's heat on the fibre velocity
    "degroote2016_pennated": (dict(curves="degroote2016", implicit=True, activation=hill_mj.Activation(),
                                   pennation_angle_rad=0.4), "edl"),
    "degroote2016_pennated_damped_umberger": (
        dict(curves="degroote2016", implicit=True, activation=hill_mj.Activation(), pennation_angle_rad=0.3,
             optimal_length_L0=0.62, heat_model=energetics.umberger2003("soleus"),
             degroote_curves=hill_mj.DeGrooteCurves(max_contraction_velocity=hill_mj.preset("soleus").Vmax_L0_s / 0.62,
                                                    fiber_damping=0.01)), "soleus"),
    # De Groote's nonlinear tendon (the force slot z last in act): OpenSim's defaults, and pennated and damped
    # on the passive curve with Bhargava's heat (it reads the tendon's stress)
    "degroote2016_tendon": (dict(curves="degroote2016", implicit=True, activation=hill_mj.Activation(),
                                 tendon_curve="degroote2016"), "edl"),
    "degroote2016_tendon_pennated_bhargava": (
        dict(curves="degroote2016", implicit=True, activation=hill_mj.Activation(), pennation_angle_rad=0.3,
             tendon_curve="degroote2016", optimal_length_L0=0.62, heat_model=energetics.Bhargava2004(0.5),
             degroote_curves=hill_mj.DeGrooteCurves(max_contraction_velocity=hill_mj.preset("soleus").Vmax_L0_s / 0.62,
                                                    fiber_damping=0.01)), "soleus"),
    # Thelen's nonlinear tendon (toe and line, the force slot), pennated, with Bhargava's heat
    "thelen2003_tendon_pennated_bhargava": (
        dict(curves="thelen2003", implicit=True, activation=hill_mj.Activation(), pennation_angle_rad=0.3,
             tendon_curve="thelen2003", heat_model=energetics.Bhargava2004(0.5)), "edl"),
    # Thelen's curves (OpenSim's defaults, the preset's a/P0 as Af), and custom ones on the passive curve with
    # Umberger's heat (it reads Thelen's FL and passive force).
    "thelen2003": (dict(curves="thelen2003", implicit=True, activation=hill_mj.Activation()), "edl"),
    "thelen2003_custom_umberger": (
        dict(curves="thelen2003", implicit=True, activation=hill_mj.Activation(), activation_update="exact",
             optimal_length_L0=0.62, heat_model=energetics.umberger2003("soleus"),
             thelen_curves=hill_mj.ThelenCurves(max_contraction_velocity=hill_mj.preset("soleus").Vmax_L0_s / 0.62,
                                                Af=hill_mj.preset("soleus").a_mN_mm2 / hill_mj.preset("soleus").P0_mN_mm2,
                                                FmaxMuscleStrain=0.4, KshapeActive=0.3, Flen=1.8,
                                                fv_linear_extrap_threshold=0.9, minimum_activation=0.05)), "soleus"),
    # pennated thelen2003 (the angle in gainprm[2], the cap rebuilt): 0.44 rad; and 0.3 rad on the passive curve
    # with Umberger's heat on the fibre's length, stress and velocity
    "thelen2003_pennated": (dict(curves="thelen2003", implicit=True, activation=hill_mj.Activation(),
                                 pennation_angle_rad=0.44), "edl"),
    "thelen2003_pennated_umberger": (
        dict(curves="thelen2003", implicit=True, activation=hill_mj.Activation(), pennation_angle_rad=0.3,
             optimal_length_L0=0.6, heat_model=energetics.umberger2003("soleus"),
             thelen_curves=hill_mj.ThelenCurves(max_contraction_velocity=hill_mj.preset("soleus").Vmax_L0_s / 0.6,
                                                Af=hill_mj.preset("soleus").a_mN_mm2 / hill_mj.preset("soleus").P0_mN_mm2,
                                                FmaxMuscleStrain=0.4, Flen=1.8)), "soleus"),
    # Umberger's options other than OpenSim's defaults (the bits of biasprm[3]), on a stretched-fibre
    # force-length curve: every branch of the heat function is reached by some option set here or above.
    "umberger_options_off": (
        dict(force_length_shape=0.45, activation=hill_mj.Activation(),
             heat_model=energetics.Umberger2003(0.5, 1.5, use_bhargava_recruitment_model=False,
                                                enforce_minimum_heat_rate_per_muscle=False,
                                                include_negative_mechanical_work=False)), "soleus"),
    # No activation dynamics, the activation equal to the (random) excitation: A = ctrl, not 1.
    "hill_activation_is_excitation": (dict(activation=hill_mj.EXCITATION, force_length_shape=0.45), "edl"),
    "mujoco_activation_is_excitation": (dict(curves="mujoco", implicit=True, activation=hill_mj.EXCITATION,
                                             heat_model=energetics.umberger2003("edl")), "edl"),
    # Bhargava 2004: OpenSim's defaults on stretched MuJoCo fibres (passive force, falling maintenance
    # curve); the force-dependent constant without negative work or floor, and an effort factor, on De
    # Groote's curves; two rates of three, no total-power clamp, on the hill family's passive element.
    "bhargava_mujoco_stretched": (dict(curves="mujoco", implicit=True, activation=hill_mj.Activation(),
                                       optimal_length_L0=0.55, heat_model=energetics.Bhargava2004(0.5)), "soleus"),
    "bhargava_force_dependent_degroote": (
        dict(curves="degroote2016", implicit=True, activation=hill_mj.Activation(), optimal_length_L0=0.62,
             heat_model=energetics.Bhargava2004(0.3, use_force_dependent_shortening_prop_constant=True,
                                                include_negative_mechanical_work=False,
                                                enforce_minimum_heat_rate_per_muscle=False,
                                                muscle_effort_scaling_factor=0.7)), "edl"),
    "bhargava_two_rates_hill_passive": (
        dict(force_length_shape=0.45, activation=hill_mj.Activation(), implicit=True, optimal_length_L0=0.5,
             mujoco_curves=hill_mj.MuJoCoCurves(fpmax=1.3, lmax=1.6),
             heat_model=energetics.Bhargava2004(0.7, maintenance_rate_on=False, forbid_negative_total_power=False,
                                                use_force_dependent_shortening_prop_constant=True)), "edl"),
    "bhargava_thelen_stretched": (dict(curves="thelen2003", implicit=True, activation=hill_mj.Activation(),
                                       optimal_length_L0=0.55, heat_model=energetics.Bhargava2004(0.4)), "edl"),
    # Millard's curves (the damped model, OpenSim's defaults) with Millard's tendon; and changed curves, pennated,
    # on the passive curve, with Bhargava's heat (it reads Millard's FL, passive force and tendon stress)
    "millard2012_tendon": (dict(curves="millard2012", implicit=True, activation=hill_mj.Activation(),
                                tendon_curve="millard2012"), "edl"),
    "millard2012_tendon_pennated_bhargava": (
        dict(curves="millard2012", implicit=True, activation=hill_mj.Activation(), pennation_angle_rad=0.3,
             tendon_curve="millard2012", optimal_length_L0=0.62, heat_model=energetics.Bhargava2004(0.5),
             millard_curves=hill_mj.MillardCurves(max_contraction_velocity=hill_mj.preset("soleus").Vmax_L0_s / 0.62,
                                                  fiber_damping=0.05, minimum_activation=0.02,
                                                  passive_fiber_strain_at_one_norm_force=0.5,
                                                  max_eccentric_velocity_force_multiplier=1.8,
                                                  transition_norm_fiber_length=0.6259)), "soleus"),
    # the rigid tendon (the force slot holds the fibre's force along the tendon at the MTU's length and velocity):
    # De Groote's damped and pennated with Umberger's heat, Thelen's, Millard's undamped pennated with Bhargava's
    "rigid_degroote_pennated_damped_umberger": (
        dict(curves="degroote2016", implicit=True, activation=hill_mj.Activation(), tendon_curve="rigid",
             pennation_angle_rad=0.3, heat_model=energetics.Umberger2003(0.4), optimal_length_L0=0.75,
             degroote_curves=hill_mj.DeGrooteCurves(max_contraction_velocity=hill_mj.preset("edl").Vmax_L0_s / 0.75,
                                                    fiber_damping=0.02)), "edl"),
    "rigid_thelen": (dict(curves="thelen2003", implicit=True, activation=hill_mj.Activation(),
                          tendon_curve="rigid"), "edl"),
    "rigid_millard_undamped_pennated_bhargava": (
        dict(curves="millard2012", implicit=True, activation=hill_mj.Activation(), tendon_curve="rigid",
             pennation_angle_rad=0.3, heat_model=energetics.Bhargava2004(0.5), optimal_length_L0=0.75,
             millard_curves=hill_mj.MillardCurves(max_contraction_velocity=hill_mj.preset("edl").Vmax_L0_s / 0.75,
                                                  fiber_damping=0.0)), "edl"),
    # MuJoCo's curves with the rigid tendon (MuJoCo's own muscle on the fibre, plus the fibre damping), with a length
    # offset on the passive curve and Bhargava's heat; and with the activation's smoothing
    "rigid_mujoco_offset_bhargava": (
        dict(curves="mujoco", implicit=True, activation=hill_mj.Activation(), tendon_curve="rigid", optimal_length_L0=0.6,
             mujoco_curves=hill_mj.MuJoCoCurves(fvmax=1.4, length_offset=0.1), heat_model=energetics.Bhargava2004(0.5)),
        "edl"),
    "rigid_mujoco_smoothing": (dict(curves="mujoco", implicit=True, activation=hill_mj.Activation(0.01, 0.04, 0.1),
                                    tendon_curve="rigid"), "edl"),
}


@pytest.fixture(scope="module")
def feature_model() -> mujoco.MjModel:
    spec = slider_spec(len(FEATURES), "Euler")
    for i, (name, (options, preset)) in enumerate(FEATURES.items()):
        hill_mj.add_muscle(spec, hill_mj.preset(preset), name=name, tendon=f"mtu{i}", **options)
    return spec.compile()


def _random_states(m: mujoco.MjModel, n: int, seed: int = 1) -> list[dict]:
    """Random MTU lengths (0.94-1.04 L0, qpos), lengthening rates (qvel), CE shortenings s (near the
    rest of each length, so that the SE force spans slack to above P0), activations and excitations."""
    rng = np.random.default_rng(seed)
    table = hill_mj.muscles(m)
    states = []
    for _ in range(n):
        qpos = rng.uniform(0.94, 1.04, m.nq)
        act = np.zeros(m.na)
        for mu in table:
            length = qpos[mu.actuator]  # slider i carries muscle i, its tendon length is qpos[i]
            rest = mu.length_ref_L0 - length  # the SE just taut
            act[mu.ce_adr] = rest + rng.uniform(-0.2, 1.3) * mu.params.P0_mN_mm2 / mu.params.alpha_mN_mm2_per_L0
            act[mu.heat_adr] = rng.uniform(0.0, 5.0)
            if mu.activation_adr >= 0:
                act[mu.activation_adr] = rng.uniform(0.0, 1.0)
            if mu.force_adr >= 0:  # the force slot: any stress (the update replaces it by P_T at the step's end)
                act[mu.force_adr] = rng.uniform(0.0, 1.5) * mu.params.P0_mN_mm2
        states.append(dict(qpos=qpos, qvel=rng.uniform(-0.5, 0.5, m.nv), act=act, ctrl=rng.uniform(0.0, 1.0, m.nu)))
    return states


def test_the_kernel_matches_the_c_kernel_for_every_feature(feature_model):
    m = feature_model
    states = _random_states(m, 16)
    # float32 inputs: give the CPU engine the same (rounded) state, so that only the arithmetic differs.
    states = [{k: np.float32(v).astype(float) for k, v in st.items()} for st in states]
    cpu_dot, cpu_force = _cpu_forward(m, states)
    warp_dot, warp_force = _warp_forward(m, states)
    for mu in hill_mj.muscles(m):
        p = mu.params
        # The SE force alpha (L - L_ref + s) (F = X = 1 here) rounds 4 operations on numbers of magnitude
        # <= 1 L0 (L, L_ref), each by at most eps/2: within 2 alpha eps; 4 alpha eps with a margin
        # (measured: 0.2 alpha eps).
        force_tol = 4.0 * EPS32 * p.alpha_mN_mm2_per_L0
        e_T = p.P0_mN_mm2 / (p.alpha_mN_mm2_per_L0 * p.Lse0_L0)
        largest = np.abs(cpu_force[:, mu.actuator]).max()
        if mu.tendon_curve == "degroote2016":  # the stretch's rounding times the largest stiffness here, kT/Lse0
            # (P + c3 P0), plus exp's float32 rounding of P (2 eps P); the least stiffness, at P = 0
            kT = hill_mj.physics.curves.degroote_tendon_stiffness(e_T)
            force_tol = 4.0 * EPS32 * kT / p.Lse0_L0 * (largest + 0.2 * p.P0_mN_mm2) + 2.0 * EPS32 * largest
            least = 0.2 * p.P0_mN_mm2 * kT / p.Lse0_L0
        elif mu.tendon_curve == "thelen2003":  # the toe's stiffness rises to the line's, 0.67 P0 / ((e_T - e_toe) Lse0)
            e_toe = 99.0 * e_T * math.exp(3.0) / (166.0 * math.exp(3.0) - 67.0)
            force_tol = 4.0 * EPS32 * 0.67 * p.P0_mN_mm2 / ((e_T - e_toe) * p.Lse0_L0) + 2.0 * EPS32 * largest
            least = 0.99 * p.P0_mN_mm2 / ((math.exp(3.0) - 1.0) * e_toe * p.Lse0_L0)  # the toe's at 0: 0.33 x 3 / ...
        elif mu.tendon_curve == "millard2012":  # the toe's stiffness rises to the line's, 1.375 P0 / (e_T Lse0), and
            # the Bézier root in float32 (u within 2 eps) adds its rounding of the strain: 4 eps of it more
            force_tol = 8.0 * EPS32 * 1.375 * p.P0_mN_mm2 / (e_T * p.Lse0_L0) + 2.0 * EPS32 * largest
            least = 0.0  # the toe starts at slope 0: the damped law bounds dv/dP instead (below)
        elif mu.tendon_curve == "rigid":  # the fibre's force from L and dL/dt: float32's rounding of the curves
            # (exp, log, the Bézier root) and of L times the fibre's stiffness: measured 0.9e-7-3.1e-7 of
            # max(largest force, P0) (MuJoCo's curves 1.0e-7-2.6e-7); asserted 2e-6
            force_tol = 2e-6 * max(largest, p.P0_mN_mm2)
            least = math.inf  # v_ce = (x - s)/dt does not read the force
        else:
            least = p.alpha_mN_mm2_per_L0
        np.testing.assert_allclose(-warp_force[:, mu.actuator], -cpu_force[:, mu.actuator], rtol=0, atol=force_tol,
                                   err_msg=f"{mu.name}: force")
        # v_ce: that force error times the law's slope |dv/dP|, at most b (P0 + a) / a² on Hill's hyperbola
        # (at P = 0) and at most 1 / (alpha dt) for the backward-Euler update (the SE's stiffness over the
        # step damps it), plus the law's own float32 rounding (1e-5 relative); the backward-Euler v is
        # (x - s)/dt, so the roundings of x and s add 8 eps s / dt.
        v_cpu = cpu_dot[:, mu.ce_adr]
        stiffness = least  # the SE's least stiffness, stress per L0
        slope = (0.0 if stiffness == math.inf else 1.0 / (stiffness * m.opt.timestep) if mu.implicit and stiffness > 0
                 else p.b_L0_s * (p.P0_mN_mm2 + p.a_mN_mm2) / p.a_mN_mm2**2)
        if mu.curves == "millard2012" and stiffness != math.inf:  # |dv/dP| <= vmax / (P0 beta cos²): the damping alone (FV' >= 0)
            slope = p.Vmax_L0_s / (p.P0_mN_mm2 * mu.millard_curves.fiber_damping * math.cos(mu.pennation_angle_rad) ** 2)
        s_max = np.abs([st["act"][mu.ce_adr] for st in states]).max()
        v_tol = slope * force_tol + 1e-5 * np.abs(v_cpu) + (8.0 * EPS32 * s_max / m.opt.timestep if mu.implicit else 0.0)
        np.testing.assert_array_less(np.abs(warp_dot[:, mu.ce_adr] - v_cpu), v_tol + 1e-12, err_msg=f"{mu.name}: v_ce")
        # Heat rates are smooth in v and A: their error is the v error above times dH/dv (c, or Umberger's
        # shortening coefficients) plus float32 rounding: within 1e-4 of the largest rate (measured 1.2e-5).
        np.testing.assert_allclose(warp_dot[:, mu.heat_adr], cpu_dot[:, mu.heat_adr], rtol=1e-4,
                                   atol=1e-4 * np.abs(cpu_dot[:, mu.heat_adr]).max(), err_msg=f"{mu.name}: heat rate")
        if mu.force_adr >= 0:  # (P_T - z)/dt: the force's error and z's rounding over dt
            z_max = np.abs([st["act"][mu.force_adr] for st in states]).max()
            np.testing.assert_allclose(warp_dot[:, mu.force_adr], cpu_dot[:, mu.force_adr], rtol=0,
                                       atol=(force_tol + 4 * EPS32 * z_max) / m.opt.timestep, err_msg=f"{mu.name}: dz/dt")
        if mu.activation_adr >= 0:  # (the exact update divides A's float32 rounding by dt: 8 eps / dt)
            np.testing.assert_allclose(warp_dot[:, mu.activation_adr], cpu_dot[:, mu.activation_adr], rtol=1e-5,
                                       atol=8 * EPS32 / m.opt.timestep, err_msg=f"{mu.name}: dA/dt")
    assert np.all(cpu_dot[:, [mu.ce_adr for mu in hill_mj.muscles(m)]] != 0.0)  # the states are not at rest


def test_a_fibre_at_its_shortest_stops_there_as_on_the_cpu():
    """A slack MTU (0.9 Lse0), fully active fibres at and just short of their shortest: both engines stop
    the step's end at the shortest (hill_mj.engine.actuator.stop_at_shortest), act_dot (shortest - s) / dt, no force."""
    from hill_mj.physics.pennation import PENNATION_COT_MAX

    spec = slider_spec(2, "Euler")
    for i, options in enumerate([dict(curves="thelen2003", pennation_angle_rad=0.4),
                                 dict(curves="degroote2016", pennation_angle_rad=0.2)]):
        hill_mj.add_muscle(spec, hill_mj.preset("edl"), name=f"m{i}", tendon=f"mtu{i}", implicit=True,
                           activation=hill_mj.Activation(), **options)
    m = spec.compile()
    table = hill_mj.muscles(m)
    states = []
    for gap in (0.0, 1e-4, 1e-3):  # the fibre at its shortest, and a little longer, L0
        qpos, act = np.zeros(m.nq), np.zeros(m.na)
        for mu in table:
            qpos[mu.actuator] = 0.9 * mu.params.Lse0_L0
            act[mu.ce_adr] = mu.ce_length_ref_L0 - mu.fibre_width_L0 * PENNATION_COT_MAX - gap
            act[mu.activation_adr] = 1.0
        states.append(dict(qpos=np.float32(qpos).astype(float), qvel=np.zeros(m.nv),
                           act=np.float32(act).astype(float), ctrl=np.ones(m.nu)))
    cpu_dot, cpu_force = _cpu_forward(m, states)
    warp_dot, warp_force = _warp_forward(m, states)
    for mu in table:
        shortest = mu.ce_length_ref_L0 - mu.fibre_width_L0 * PENNATION_COT_MAX
        # (a state rounded to float32 just beyond the shortest stays where it is: act_dot 0)
        expected = np.array([max(shortest - st["act"][mu.ce_adr], 0.0) / m.opt.timestep for st in states])
        np.testing.assert_allclose(cpu_dot[:, mu.ce_adr], expected, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(warp_dot[:, mu.ce_adr], expected, rtol=0, atol=8 * EPS32 / m.opt.timestep)
        assert np.all(cpu_force[:, mu.actuator] == 0.0) and np.all(warp_force[:, mu.actuator] == 0.0)


def test_the_excitation_is_clamped_to_the_ctrlrange_as_on_the_cpu():
    """Muscles with ctrlrange [0.2, 0.6] (hill_mj.engine.actuator.excitation), MuJoCo's activation law and one whose
    activation follows its excitation, at ctrl -0.5 ... 1.5, with clamping on and off (mjDSBL_CLAMPCTRL): the
    activation rate on MuJoCo Warp is the C kernel's, within float32."""
    spec = slider_spec(2, "Euler")
    hill_mj.add_muscle(spec, hill_mj.preset("edl"), name="m0", tendon="mtu0", implicit=True, curves="mujoco",
                       activation=hill_mj.Activation())
    hill_mj.add_muscle(spec, hill_mj.preset("edl"), name="m1", tendon="mtu1", implicit=True, curves="mujoco",
                       activation=hill_mj.EXCITATION)
    for name in ("m0", "m1"):
        spec.actuator(name).ctrlrange = [0.2, 0.6]
    for clamp in (True, False):
        m = spec.compile()
        if not clamp:
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL
        table = hill_mj.muscles(m)
        states = []
        for u in (-0.5, 0.1, 0.4, 0.9, 1.5):
            qpos = np.array([mu.params.Lse0_L0 + mu.ce_length_ref_L0 for mu in table])
            states.append(dict(qpos=np.float32(qpos).astype(float), qvel=np.zeros(m.nv), act=np.zeros(m.na),
                               ctrl=np.full(m.nu, u)))
        cpu_dot, cpu_force = _cpu_forward(m, states)
        warp_dot, warp_force = _warp_forward(m, states)
        a = table[0].activation_adr
        want = [min(max(u, 0.2), 0.6) if clamp else min(max(u, 0.0), 1.0) for u in (-0.5, 0.1, 0.4, 0.9, 1.5)]
        tau = 0.5 * table[0].activation.tau_act_s  # from A = 0: tau_act (0.5 + 1.5 A)
        np.testing.assert_allclose(cpu_dot[:, a], np.array(want) / tau, rtol=1e-12)
        np.testing.assert_allclose(warp_dot[:, a], cpu_dot[:, a], rtol=4 * EPS32)
        np.testing.assert_allclose(warp_force, cpu_force, rtol=1e-5, atol=1e-6 * np.max(np.abs(cpu_force)))


def test_a_millard_fibre_set_shorter_than_opensims_shortest_ends_the_step_there(feature_model):
    # OpenSim's clampFiberLength: the Millard muscles' fibres set shorter than OpenSim's shortest, beside a slack
    # tendon, end the step at the shortest, as in the CPU engines: s + dt v_ce is x_short within float32 (x_short
    # and s rounded, 4 eps of the larger, and v's rounding times dt).
    m = feature_model
    table = [mu for mu in hill_mj.muscles(m) if mu.curves == "millard2012" and mu.tendon_curve != "rigid"]
    assert len(table) == 2  # (a rigid tendon's fibre is where the MTU puts it: tests/test_rigid.py)
    states = _random_states(m, 4, seed=3)
    limits = {}
    for st in states:
        for mu in table:
            h, lopt = mu.fibre_width_L0, mu.optimal_length_L0  # OpenSim's minimum_fiber_length and its projection
            shortest = max(MILLARD_FL_MIN_ACTIVE, h / math.sqrt(1.0 - MIN_PENNATION_COS**2) / lopt)
            along = math.sqrt((shortest * lopt) ** 2 - h * h)
            x_short = mu.ce_length_ref_L0 - along
            st["qpos"][mu.actuator] = mu.params.Lse0_L0 + 0.6 * along  # the tendon slack beside the shortest fibre
            st["act"][mu.ce_adr] = x_short + 0.5 * along  # the fibre's projection half of that: shorter
            limits[mu.name] = x_short
    states = [{k: np.float32(v).astype(float) for k, v in st.items()} for st in states]
    cpu_dot, _ = _cpu_forward(m, states)
    warp_dot, _ = _warp_forward(m, states)
    dt = m.opt.timestep
    for mu in table:
        s = np.array([st["act"][mu.ce_adr] for st in states])
        x_short = limits[mu.name]
        np.testing.assert_allclose(s + dt * cpu_dot[:, mu.ce_adr], x_short, rtol=0, atol=1e-12, err_msg=mu.name)
        tol = 4.0 * EPS32 * max(abs(x_short), np.abs(s).max())
        np.testing.assert_allclose(s + dt * warp_dot[:, mu.ce_adr], x_short, rtol=0, atol=tol, err_msg=mu.name)
        assert np.all(cpu_dot[:, mu.ce_adr] < 0.0)  # the fibre lengthened to get there


# --- the slider rig against the closed forms --------------------------------------------------------

RIG_PRESETS = ("edl", "holmes2006", "soleus")


def _put_rig(presets: tuple[str, ...], integrator: str):
    """The slider rig (1 ms), one world per preset: the host model of world 0, the per-world muscles,
    and the device model and data with each world's muscle parameters."""
    models = [mtu.compile_model(hill_mj.preset(name), integrator=integrator) for name in presets]
    m = models[0]
    m_w, d_w = hw.put(m, nworld=len(models), variants=models)
    return m, [hill_mj.muscles(v)[0] for v in models], m_w, d_w


def test_isometric_rise_against_the_closed_form():
    m, table, m_w, d_w = _put_rig(RIG_PRESETS, "rk4")
    steps = 120
    t = m.opt.timestep * np.arange(1, steps + 1)
    P = np.empty((steps, len(table)))
    alpha = np.array([mu.params.alpha_mN_mm2_per_L0 for mu in table])
    for k in range(steps):
        mjw.step(m_w, d_w)
        # The SE stress at the state after the step, alpha (L - L_ref + s) with L_ref = 1 (d.actuator_force
        # is the one of RK4's last stage).
        P[k] = alpha * (d_w.qpos.numpy()[:, 0] - 1.0 + d_w.act.numpy()[:, table[0].ce_adr])
    for w, mu in enumerate(table):
        p = mu.params
        # RK4 at 1 ms follows the closed form within 1e-5 P0 (the CPU engine's test, test_cli); float32
        # adds a rounding of s at each of the 4 stages of every step, each at most ulp(s)/2 <= eps s_max:
        s_max = p.P0_mN_mm2 / p.alpha_mN_mm2_per_L0
        tol = 1e-5 * p.P0_mN_mm2 + 4 * steps * EPS32 * s_max * p.alpha_mN_mm2_per_L0
        np.testing.assert_allclose(P[:, w], hill.isometric_force(p, t), rtol=0, atol=tol, err_msg=RIG_PRESETS[w])
        assert P[-1, w] > 0.3 * p.P0_mN_mm2  # a real rise, not a force stuck at 0


def test_isovelocity_steady_force_and_heat_against_the_closed_forms():
    # Euler: its fixed point is exact (the CE shortens by v dt per step exactly when v_ce(P) = v).
    m, table, m_w, d_w = _put_rig(("edl", "soleus"), "euler")
    v = np.array([0.5 * mu.params.Vmax_L0_s for mu in table])  # L0/s, shortening
    # From the isometric plateau (the SE stretched by P0/alpha), shortening at v from t = 0: the force
    # settles onto P(v) at about hill.relaxation_rate (the linearised rate; the large first step settles
    # slower). After 16 of its time constants the CPU engine is within 2e-7 (EDL) and 2.4e-6 P0 (soleus)
    # of P(v), inside the 1e-5 P0 allowed below.
    settle_s = max(16.0 / float(hill.relaxation_rate(mu.params, vk)) for mu, vk in zip(table, v))
    steps = int(np.ceil(settle_s / m.opt.timestep))
    act = d_w.act.numpy()
    act[:, table[0].ce_adr] = [mu.params.P0_mN_mm2 / mu.params.alpha_mN_mm2_per_L0 for mu in table]
    d_w.act.assign(act)
    d_w.qvel.assign((-v).reshape(-1, 1).astype(np.float32))  # the armature (1e9) holds it
    for _ in range(steps):
        mjw.step(m_w, d_w)
    mjw.forward(m_w, d_w)
    P = hw.forces_N(m, d_w)[:, 0]  # the rig's F is 1: N are mN/mm² here
    rate = d_w.act_dot.numpy()[:, table[0].heat_adr].astype(float)
    for w, mu in enumerate(table):
        p = mu.params
        # float32 qpos and act integrate L and s (both below 1 L0) with increments rounded by at most
        # eps/2 each step: the MTU's and the CE's velocities are v within eps/(2 dt) each, which moves
        # P(v) by at most |dP/dv| eps/dt; the SE stress itself is
        # within 4 alpha eps (see the kernel test), and 1e-5 P0 for the settling.
        P_v = float(hill.steady_force(p, v[w]))
        dP_dv = (p.a_mN_mm2 + P_v) / (p.b_L0_s + v[w])
        tol = dP_dv * EPS32 / m.opt.timestep + 4 * EPS32 * p.alpha_mN_mm2_per_L0 + 1e-5 * p.P0_mN_mm2
        assert abs(P[w] - P_v) <= tol, (mu.name, P[w], P_v, tol)
        assert P_v < 0.5 * p.P0_mN_mm2  # the force left the plateau
        expected_rate = float(energetics.steady_heat_rate(mu.heat_model, p, v[w]))
        heat_tol = p.a_mN_mm2 * tol / dP_dv + 1e-5 * expected_rate  # dH/dt = h + a v_ce (Hill 1938)
        assert abs(rate[w] - expected_rate) <= heat_tol, (mu.name, rate[w], expected_rate, heat_tol)


# --- a converted limb model over 1 s against CPU MuJoCo + hill_mj ----------------------------------

LIMB_WORLDS = 4
LIMB_TENDON_STRAINS = (None, 0.02, 0.06, 0.03)  # per world: the default strain, then stiffer and more compliant


def _arms(strain):
    """models/arms.xml (28 MuJoCo muscles) converted with the default curves (MuJoCo's, backward Euler)."""
    spec = mujoco.MjSpec.from_file(str(realistic.path(realistic.ARMS)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the conversion's one-line notes on its fallbacks
        convert_muscles(spec, tendon_strain=strain)
    return spec.compile()


def test_a_converted_limb_model_follows_cpu_mujoco_for_1_s():
    models = [_arms(s) for s in LIMB_TENDON_STRAINS]
    m = models[0]
    assert hill_mj.muscles(m) and all(mu.curves == "mujoco" and mu.implicit for mu in hill_mj.muscles(m))
    m_w, d_w = hw.put(m, nworld=LIMB_WORLDS, per_world=True)
    for w, variant in enumerate(models):  # one world at a time here (put's variants= does all at once)
        hw.set_muscle_parameters(m_w, m, w, variant)
    steps = int(round(1.0 / m.opt.timestep))
    u = np.stack([excitation_sequence(steps, m.opt.timestep, m.nu, seed=w) for w in range(LIMB_WORLDS)], axis=1)
    for k in range(steps):
        d_w.ctrl.assign(u[k].astype(np.float32))
        mjw.step(m_w, d_w)
    q_warp, f_warp, h_warp = d_w.qpos.numpy(), hw.forces_N(m, d_w), hw.heat_J(m, d_w)
    with hill_mj.installed("compiled"):
        for w, variant in enumerate(models):
            d = mujoco.MjData(variant)
            for k in range(steps):
                d.ctrl[:] = u[k, w]
                mujoco.mj_step(variant, d)
            table = hill_mj.muscles(variant)
            F0 = np.array([mu.max_force_N for mu in table])
            force = np.array([mu.force_N(d) for mu in table])
            heat = np.array([mu.heat_J(d) for mu in table])
            # Measured: joints within 4e-6 rad, forces within 5e-5 F0, heat within 2e-6 of each muscle's (5e-7
            # of the largest). The bounds: 25x that for the joints and forces, 10x for the heat (2e-5 of each
            # muscle's plus 1e-5 of the largest), far below the differences between worlds (the tendon strains
            # change the joints by > 1e-2 rad) and far above float32's eps. (The heat's bound was 5e-4, 250x
            # what it measures: it passed a Warp heat rate 5e-5 low, which the kernel test's 1e-4 passes too.)
            np.testing.assert_allclose(q_warp[w], d.qpos, rtol=0, atol=1e-4, err_msg=f"world {w}: joints, rad")
            np.testing.assert_array_less(np.abs(f_warp[w] - force) / F0, 1e-3, err_msg=f"world {w}: forces / F0")
            np.testing.assert_allclose(h_warp[w], heat, rtol=2e-5, atol=1e-5 * heat.max(), err_msg=f"world {w}: heat, J")
            assert np.max(force / F0) > 0.1 and heat.max() > 0  # the muscles worked
    # The worlds differ (their excitations and tendons), so agreement is per world, not a broadcast.
    assert np.min(np.abs(q_warp[0] - q_warp[1]).max()) > 1e-2


# --- MuJoCo Warp's own behaviour, which the workaround exists for -----------------------------------

@pytest.mark.xfail(not hw.user_dyntype_integrated(), strict=True,
                   reason="MuJoCo Warp <= 4.1.0 never integrates user-dyntype activations (README)")
def test_upstream_integrates_user_dyntype_activations():
    """Without the workaround, one step of a Hill muscle on MuJoCo Warp must move its act as MuJoCo
    does (act + dt act_dot). Known to fail (strict xfail) up to hill_mj.engine.warp.USER_DYNTYPE_NOT_INTEGRATED:
    act stays at rest. When a release integrates them, this passes there and the workaround is off."""
    m = mtu.compile_model(hill_mj.HillParams.edl(), integrator="euler")
    m_w = hw.put_model(m)
    d_w = mjw.put_data(m, mujoco.MjData(m), nworld=1)
    hw.install(m_w, m, workaround=False)
    mjw.step(m_w, d_w)
    act_dot = d_w.act_dot.numpy()[0]
    assert np.all(act_dot != 0.0)  # the callback ran: heat and shortening rates are positive
    np.testing.assert_allclose(d_w.act.numpy()[0], m.opt.timestep * act_dot, rtol=1e-6)


#: MuJoCo Warp up to the last version checked here (4.1.0), where put_model fails on model-level plugins.
PLUGIN_SIZING_BUG = tuple(int(x) for x in re.findall(r"\d+", mjw.__version__)[:3]) <= (4, 1, 0)


@pytest.mark.xfail(PLUGIN_SIZING_BUG, strict=True, raises=RuntimeError,
                   reason="MuJoCo Warp <= 4.1.0 sizes its plugin arrays by nplugin but keeps only geom plugins (README)")
def test_upstream_puts_a_model_with_a_model_level_plugin():
    """mujoco_warp.put_model itself on a Hill model, which carries hill_mj's marker (a model-level plugin
    instance); hill_mj.engine.warp.put_model works around its failure (README: "Thousands of worlds", 3.)."""
    m = mtu.compile_model(hill_mj.HillParams.edl(), integrator="euler")
    if m.nplugin == 0:
        pytest.skip("hill_mj's marker plugin is not built here, so the model has no plugin instance")
    geom_plugins = int(np.count_nonzero(m.geom_plugin != -1))
    assert m.nplugin > geom_plugins  # the case the bug is about: a plugin instance that is no geom's
    try:
        m_w = mjw.put_model(m)
    except RuntimeError as exc:  # the known failure only (an array of nplugin filled from the geom plugins), not
        # any RuntimeError: another one fails here with an AssertionError, which the xfail does not accept
        assert re.search(rf"cannot reshape array of size {geom_plugins} into shape \({m.nplugin},\)", str(exc)), exc
        raise
    assert m_w.nu == 1


def test_the_workaround_integrates_them_as_mujoco_does():
    m = mtu.compile_model(hill_mj.HillParams.edl(), integrator="euler")
    m_w, d_w = hw.put(m)
    mjw.step(m_w, d_w)
    act_dot = d_w.act_dot.numpy()[0]
    assert np.all(act_dot != 0.0)  # the callback ran (else act = dt act_dot = 0 would pass below)
    np.testing.assert_allclose(d_w.act.numpy()[0], m.opt.timestep * act_dot, rtol=1e-6)
    assert hw.user_dyntype_integrated("4.1.0") is False and hw.user_dyntype_integrated("4.2.0") is True


def test_install_and_uninstall_restore_the_device_model():
    m = mtu.compile_model(hill_mj.HillParams.edl(), integrator="euler")
    m_w = hw.put_model(m)
    before = m_w.actuator_dyntype.numpy().copy()
    hw.install(m_w, m, workaround=True)
    assert m_w.actuator_dyntype.numpy()[0] == mujoco.mjtDyn.mjDYN_INTEGRATOR
    assert m.actuator_dyntype[0] == mujoco.mjtDyn.mjDYN_USER  # the host model is not changed
    with pytest.raises(hw.WarpModelError, match="already installed"):
        hw.install(m_w, m)
    hw.uninstall(m_w)
    assert m_w.callback.act_dyn is None and np.array_equal(m_w.actuator_dyntype.numpy(), before)


@pytest.mark.parametrize("nworld, match", [(0, "nworld = 0"), (2.5, "nworld = 2.5"), (True, "nworld = True")])
def test_put_refuses_a_bad_world_count(nworld, match):
    m = mtu.compile_model(hill_mj.HillParams.edl(), integrator="euler")
    with pytest.raises(ValueError, match=match):
        hw.put(m, nworld=nworld)


def test_install_refuses_a_model_without_hill_muscles():
    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><joint/><geom size='.1'/></body></worldbody></mujoco>")
    with pytest.raises(hw.WarpModelError, match="no Hill muscles"):
        hw.install(hw.put_model(m), m)


def test_the_readme_example_runs(capsys):
    """README's "Thousands of worlds" example as written, with 4 worlds and 10 steps instead of 1024 and 500."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    code = next(b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "hill_mj.warp.put" in b)
    assert "nworld=1024" in code and "range(500)" in code
    code = code.replace("1024", "4").replace("range(500)", "range(10)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the conversion's notes on its fallbacks
        exec(compile(code, "README.md", "exec"), {})
    shape, heat = capsys.readouterr().out.strip().splitlines()[-1].rsplit(")", 1)  # (Warp may print first)
    assert shape.strip() == "(4, 28" and float(heat) > 0.0


def test_per_world_parameters_need_per_world_copies():
    edl = mtu.compile_model(hill_mj.HillParams.edl(), integrator="euler")
    soleus = mtu.compile_model(hill_mj.HillParams.soleus(), integrator="euler")
    m_w, _ = hw.put(edl, nworld=2)  # one copy of the parameters for both worlds
    with pytest.raises(ValueError, match="world = 1 is not allowed.*per_world=True"):
        hw.set_muscle_parameters(m_w, edl, 1, soleus)
    with pytest.raises(ValueError, match="1 variants for nworld = 2"):
        hw.put(edl, nworld=2, variants=[soleus])
    m_w, _ = hw.put(edl, nworld=2, variants=[edl, soleus])
    dynprm = m_w.actuator_dynprm.numpy()
    np.testing.assert_allclose(dynprm[:, 0], np.float32([edl.actuator_dynprm[0], soleus.actuator_dynprm[0]]))
