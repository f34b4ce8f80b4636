"""Bhargava, Pandy & Anderson 2004 (hill_mj.physics.energetics.Bhargava2004): closed forms at the states where
each option acts, the callback's arithmetic against the equations, and OpenSim 4's own
Bhargava2004MuscleMetabolicsProbe on the same states (tests marked ``opensim``)."""

import math

import numpy as np
import pytest

import hill_mj
from hill_mj.physics.energetics import (BHARGAVA_ALL_OPTIONS, BHARGAVA_DEFAULT_OPTIONS, BHARGAVA_OPTIONS, Bhargava2004,
                                bhargava_heat_rate_W_kg, bhargava_maintenance_length_dependence)

from _opensim import block_muscle, put_state
from conftest import at_states, state_model

FORCE_DEPENDENT = BHARGAVA_OPTIONS["use_force_dependent_shortening_prop_constant"]


def _without(*names, base=BHARGAVA_DEFAULT_OPTIONS):
    return base - sum(BHARGAVA_OPTIONS[n] for n in names if base & BHARGAVA_OPTIONS[n])


# --- closed forms ------------------------------------------------------------------------------


def test_maintenance_length_dependence_is_opensims_default_curve():
    """(0, 0.5), (0.5, 0.5), (1, 1), (1.5, 0), (2, 0), flat outside: values at the knots, midpoints
    and beyond the ends."""
    l = np.array([-1.0, 0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 3.0])
    expected = [0.5, 0.5, 0.5, 0.5, 0.75, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(bhargava_maintenance_length_dependence(l), expected, rtol=0, atol=1e-15)


def test_full_excitation_isometric_heat_is_the_fibre_weighted_constants():
    """u = 1, v = 0, l = 1: slow = r, fast = 1 - r, so heat = (40 + 74) r + (133 + 111)(1 - r) W/kg
    (Bhargava's constants), whatever the force; the shortening heat is 0 at v = 0."""
    for r in (0.0, 0.3, 1.0):
        got = bhargava_heat_rate_W_kg(0.0, 1.0, 1.0, 1.0, 1.0, 5.0, 1.0, slow_twitch_fraction=r,
                                      max_isometric_force_J_kg=236.0)
        assert float(got) == pytest.approx(114.0 * r + 244.0 * (1 - r), rel=1e-15)


def test_recruitment_of_slow_fibres_first():
    """At u = 1/2, slow = r sin(pi/4) and fast = (1 - r)(1 - cos(pi/4)): for r = 1/2 the slow
    fibres' share of the activation heat is 40 sin(pi/4) / (40 sin(pi/4) + 133 (1 - cos(pi/4)))."""
    s, f = 0.5 * math.sin(math.pi / 4), 0.5 * (1 - math.cos(math.pi / 4))
    only_activation = BHARGAVA_OPTIONS["activation_rate_on"]
    got = float(bhargava_heat_rate_W_kg(0.0, 0.5, 0.5, slow_twitch_fraction=0.5, max_isometric_force_J_kg=1.0,
                                        options=only_activation))
    assert got == pytest.approx(40 * s + 133 * f, rel=1e-15)
    assert float(bhargava_heat_rate_W_kg(0.3, 0.0, 0.0, slow_twitch_fraction=0.5, max_isometric_force_J_kg=1.0,
                                         options=only_activation)) == 0.0  # no excitation, no activation heat


def test_shortening_heat_constants_with_and_without_force_dependence():
    """Shortening at v: 0.25 (F_CE + F_PE) v, or (0.16 a F_L F0 + 0.18 (F_CE + F_PE)) v with the
    force-dependent constant; lengthening: 0, or 0.157 (F_CE + F_PE) v (negative)."""
    only_shortening = BHARGAVA_OPTIONS["shortening_rate_on"]
    kw = dict(slow_twitch_fraction=0.4, max_isometric_force_J_kg=200.0)
    Fa, Fp, a, fl = 60.0, 15.0, 0.7, 0.8
    for v in (0.5, -0.5):
        plain = float(bhargava_heat_rate_W_kg(v, 0.7, a, 1.0, fl, Fa, Fp, options=only_shortening, **kw))
        forced = float(bhargava_heat_rate_W_kg(v, 0.7, a, 1.0, fl, Fa, Fp, options=only_shortening + FORCE_DEPENDENT, **kw))
        if v > 0:
            assert plain == pytest.approx(0.25 * (Fa + Fp) * v, rel=1e-15)
            assert forced == pytest.approx((0.16 * a * fl * 200.0 + 0.18 * (Fa + Fp)) * v, rel=1e-15)
        else:
            assert plain == 0.0
            assert forced == pytest.approx(0.157 * (Fa + Fp) * v, rel=1e-15)


def test_forbid_negative_total_power_makes_heat_plus_work_zero_in_a_fast_stretch():
    """A fast stretch under force: heat + CE work (F_CE v < 0) would be negative, so the shortening
    heat is raised until heat = -W exactly (above the 1 W/kg floor); without negative work the
    total cannot be negative and nothing is raised; without the option the heat is the raw sum."""
    kw = dict(slow_twitch_fraction=0.5, max_isometric_force_J_kg=200.0)
    v, Fa, Fp = -2.0, 300.0, 20.0  # W = -600 W/kg
    state = (v, 1.0, 1.0, 1.0, 1.0, Fa, Fp)
    clamped = float(bhargava_heat_rate_W_kg(*state, **kw))
    assert clamped == pytest.approx(-Fa * v, rel=1e-15)
    raw = 114 * 0.5 + 244 * 0.5  # Adot + Mdot at u = 1, l = 1; Sdot = 0 lengthening (plain constant)
    assert float(bhargava_heat_rate_W_kg(*state, options=_without("forbid_negative_total_power"), **kw)) == pytest.approx(raw)
    assert float(bhargava_heat_rate_W_kg(*state, options=_without("include_negative_mechanical_work"), **kw)) == pytest.approx(raw)


def test_minimum_heat_rate_only_with_all_three_rates():
    """A relaxed muscle (u = 0) shortening without force: heat 0, raised to 1 W/kg by the floor, which
    OpenSim applies only when the activation, maintenance and shortening rates are all on."""
    kw = dict(slow_twitch_fraction=0.5, max_isometric_force_J_kg=200.0)
    assert float(bhargava_heat_rate_W_kg(0.2, 0.0, 0.0, **kw)) == 1.0
    assert float(bhargava_heat_rate_W_kg(0.2, 0.0, 0.0, options=_without("enforce_minimum_heat_rate_per_muscle"), **kw)) == 0.0
    assert float(bhargava_heat_rate_W_kg(0.2, 0.0, 0.0, options=_without("maintenance_rate_on"), **kw)) == 0.0


def test_options_round_trip_and_bad_options():
    m = Bhargava2004(0.2, use_force_dependent_shortening_prop_constant=True, forbid_negative_total_power=False,
                     muscle_effort_scaling_factor=0.8)
    assert Bhargava2004.from_options(0.2, m.options, 0.8) == m
    assert Bhargava2004(0.2).options == BHARGAVA_DEFAULT_OPTIONS == 119  # OpenSim's defaults
    assert hill_mj.physics.energetics.from_numeric(3, m.numeric()) == m
    with pytest.raises(hill_mj.ParameterError, match=r"Bhargava2004 options = 128.0: must be an integer in \[0, 127\]"):
        Bhargava2004.from_options(0.2, 128.0)
    with pytest.raises(hill_mj.ParameterError, match=r"Bhargava2004.slow_twitch_fraction = 1.5: must be in \[0, 1\]"):
        Bhargava2004(1.5)
    with pytest.raises(hill_mj.ParameterError, match=r"Bhargava2004.shortening_rate_on = 1: must be True or False"):
        Bhargava2004(0.2, shortening_rate_on=1)
    with pytest.raises(hill_mj.ParameterError, match=r"Bhargava2004.muscle_effort_scaling_factor = -0.5: must be finite and >= 0"):
        Bhargava2004(0.2, muscle_effort_scaling_factor=-0.5)


# --- against OpenSim's own Bhargava2004MuscleMetabolicsProbe (when opensim is installed) ------------

#: (path length m, lengthening speed m/s, activation, excitation) of a muscle with l_opt = 0.1 m and a
#: rigid tendon of 0.2 m, so l = (length - 0.2) / 0.1: fibres short (0.7, on the flat part of the
#: maintenance curve), at optimum and stretched (1.2, 1.35: passive force, falling curve; 1.6: past
#: its end), shortening and lengthening, partial activation rising and falling, no excitation, a fast
#: stretch at full force (the total-power clamp), nearly relaxed (the 1 W/kg floor).
OPENSIM_STATES = [(0.27, -0.3, 1.0, 1.0), (0.30, 0.2, 0.7, 0.7), (0.32, -0.2, 0.4, 0.2), (0.335, -0.1, 0.4, 0.8),
                  (0.30, -0.05, 0.5, 0.0), (0.32, 2.0, 1.0, 1.0), (0.31, 1.0, 0.6, 0.9), (0.28, 0.0, 0.0, 0.0),
                  (0.36, 0.3, 0.3, 0.3), (0.29, -0.6, 0.02, 0.01)]
OPENSIM_MASS_KG, OPENSIM_VMAX, OPENSIM_F0_N, OPENSIM_LOPT_M = 0.7, 10.0, 1000.0, 0.1
#: OpenSim probe property -> hill_mj option (each rate's switch is a probe property; basal and work off)
RATES = ("activation_rate_on", "maintenance_rate_on", "shortening_rate_on")


def _opensim_probe(osim, r, options, effort=1.0):
    """A one-muscle OpenSim model (Millard 2012 fibre, rigid tendon) with a Bhargava2004 probe whose
    basal and mechanical-work rates are off: its output is the muscle's heat rate in W."""
    model, joint, muscle = block_muscle(osim, OPENSIM_F0_N, OPENSIM_LOPT_M, OPENSIM_VMAX)
    on = {name: bool(options & bit) for name, bit in BHARGAVA_OPTIONS.items()}
    probe = osim.Bhargava2004MuscleMetabolicsProbe(*(on[name] for name in RATES), False, False)
    probe.setName("bhargava")
    for name in ("use_force_dependent_shortening_prop_constant", "include_negative_mechanical_work",
                 "forbid_negative_total_power", "enforce_minimum_heat_rate_per_muscle"):
        getattr(probe, f"set_{name}")(on[name])
    probe.set_muscle_effort_scaling_factor(effort)
    model.addProbe(probe)
    probe.addMuscle("m", r, 40.0, 133.0, 74.0, 111.0, OPENSIM_MASS_KG)
    state = model.initSystem()
    return model, muscle, joint.getCoordinate(), probe, state


def _opensim_and_hill_mj(osim, r, options, effort=1.0):
    """Rows (OpenSim's heat W/kg, hill_mj's, l, passive force N, v) at OPENSIM_STATES."""
    model, muscle, coordinate, probe, s = _opensim_probe(osim, r, options, effort)
    per_kg = OPENSIM_LOPT_M / OPENSIM_MASS_KG  # F -> F Lopt / m
    rows = []
    for length, speed, a, u in OPENSIM_STATES:
        put_state(model, coordinate, muscle, s, length, speed, a, u)
        lopt = muscle.getOptimalFiberLength()
        v = -muscle.getFiberVelocity(s) / lopt  # OpenSim: lengthening positive; hill_mj: shortening positive
        ours = bhargava_heat_rate_W_kg(
            v, muscle.getControl(s), muscle.getActivation(s), muscle.getNormalizedFiberLength(s),
            muscle.getActiveForceLengthMultiplier(s), muscle.getActiveFiberForce(s) * per_kg,
            muscle.getPassiveFiberForce(s) * per_kg, slow_twitch_fraction=r,
            max_isometric_force_J_kg=muscle.getMaxIsometricForce() * per_kg, options=options,
            muscle_effort_scaling_factor=effort)
        rows.append((probe.getProbeOutputs(s).get(0) / OPENSIM_MASS_KG, float(ours),
                     muscle.getNormalizedFiberLength(s), muscle.getPassiveFiberForce(s), v))
    return np.array(rows)


def _osim():
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()  # OpenSim would write opensim.log into the working directory
    osim.Logger.setLevelString("warn")
    return osim


#: OpenSim's defaults, then each option flipped from them.
OPTION_SETS = {"defaults": BHARGAVA_DEFAULT_OPTIONS,
               **{f"flip_{name}": BHARGAVA_DEFAULT_OPTIONS ^ bit for name, bit in BHARGAVA_OPTIONS.items()}}


@pytest.mark.opensim
@pytest.mark.parametrize("r", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("options", list(OPTION_SETS.values()), ids=list(OPTION_SETS))
def test_bhargava_equals_opensims_probe(r, options):
    """hill_mj's Bhargava model, given the OpenSim muscle's state (excitation, activation, l, F_L,
    v, active and passive fibre force), gives OpenSim 4's probe heat rate to 1e-12, with its
    defaults and with each option flipped, at states where the options act."""
    rows = _opensim_and_hill_mj(_osim(), r, options)
    np.testing.assert_allclose(rows[:, 1], rows[:, 0], rtol=1e-12, atol=1e-12)
    assert np.any(rows[:, 3] > 1.0) and np.any(rows[:, 2] > 1.5) and np.any(rows[:, 2] < 0.9)


@pytest.mark.opensim
@pytest.mark.parametrize("effort", [0.0, 0.6, 1.3])
@pytest.mark.parametrize("options", [BHARGAVA_DEFAULT_OPTIONS, BHARGAVA_ALL_OPTIONS], ids=["defaults", "force_dependent"])
def test_bhargava_with_a_muscle_effort_scaling_factor_equals_opensims_probe(effort, options):
    """OpenSim's muscle_effort_scaling_factor f (excitation, activation and active force taken f
    times): the same heat rate as the probe's, and a different one from f = 1."""
    osim = _osim()
    rows = _opensim_and_hill_mj(osim, 0.3, options, effort)
    np.testing.assert_allclose(rows[:, 1], rows[:, 0], rtol=1e-12, atol=1e-12)
    unscaled = _opensim_and_hill_mj(osim, 0.3, options)[:, 0]
    assert np.max(np.abs(rows[:, 0] / unscaled - 1)) > 0.05


@pytest.mark.opensim
def test_each_option_changes_opensims_heat_at_these_states():
    """The states above are ones where every option acts (else the equality test could not fail
    for it): flipping each changes OpenSim's own heat rate by more than 1 % at some state."""
    osim = _osim()
    base = _opensim_and_hill_mj(osim, 0.3, BHARGAVA_DEFAULT_OPTIONS)[:, 0]
    for name, bit in BHARGAVA_OPTIONS.items():
        flipped = _opensim_and_hill_mj(osim, 0.3, BHARGAVA_DEFAULT_OPTIONS ^ bit)[:, 0]
        assert np.max(np.abs(flipped - base) / np.maximum(np.abs(base), 1.0)) > 0.01, name


# --- the callback's arithmetic and both engines, at muscle states where each option matters -------

import mujoco  # noqa: E402

from hill_mj.engine import actuator  # noqa: E402
from hill_mj.physics import curves
from hill_mj.physics.curves import DeGrooteCurves, MuJoCoCurves  # noqa: E402
from hill_mj.engine.model import FORCE_LENGTH_SHAPE  # noqa: E402
from hill_mj.physics.params import ACTIVATION_PRESETS  # noqa: E402


def test_the_callbacks_bhargava_arithmetic_equals_the_equations_for_every_option_set():
    """hill_mj.engine.actuator.bhargava_heat (what the C kernel mirrors bit for bit) against
    bhargava_heat_rate_W_kg at random states, for all 128 option sets."""
    rng = np.random.default_rng(11)
    p = hill_mj.HillParams.soleus()
    lopt, to_model = 0.65, p.density_kg_m3 / 1000
    per_kg = lopt / to_model
    for options in range(BHARGAVA_ALL_OPTIONS + 1):
        for r in (0.0, 0.4, 1.0):
            f = rng.choice([1.0, rng.uniform(0.0, 1.5)])
            k = actuator.bhargava_constants(options, r, f, to_model, lopt, p.P0_mN_mm2)
            for _ in range(12):
                v, a, u = rng.uniform(-3, 3), rng.uniform(0, 1), rng.choice([0.0, rng.uniform(0, 1), 1.0])
                l, fl = rng.uniform(0.3, 1.8), rng.uniform(0, 1)
                stress, passive = rng.uniform(0, 2 * p.P0_mN_mm2), rng.choice([0.0, rng.uniform(0, p.P0_mN_mm2)])
                expected = bhargava_heat_rate_W_kg(
                    v / lopt, u, a, l, fl, stress * per_kg, passive * per_kg, slow_twitch_fraction=r,
                    max_isometric_force_J_kg=p.P0_mN_mm2 * per_kg, options=options, muscle_effort_scaling_factor=f) * to_model
                got = actuator.bhargava_heat(k, v, a, u, l, fl, stress, passive)
                assert got == pytest.approx(float(expected), rel=1e-13, abs=1e-11)


#: name -> (add_muscle options, MTU length L0, CE shortening s L0, activation, excitation): fibres
#: short, stretched (falling maintenance curve, passive force) and past 1.5 Lopt, partial and rising
#: activation, a fast stretch at high force (the total-power clamp), every curve family.
STATES = {
    "short_fibre_force_dependent": (dict(heat_model=Bhargava2004(0.5, use_force_dependent_shortening_prop_constant=True),
                                         force_length_shape=FORCE_LENGTH_SHAPE, optimal_length_L0=0.9), 1.0, 0.03, None, None),
    "stretched_fibre": (dict(heat_model=Bhargava2004(0.5), force_length_shape=0.45, optimal_length_L0=0.5), 1.0, 0.02,
                        None, None),
    "partial_activation": (dict(heat_model=Bhargava2004(0.3), activation=ACTIVATION_PRESETS["edl"]), 1.0, 0.03, 0.6, 0.3),
    "activating": (dict(heat_model=Bhargava2004(0.3, use_force_dependent_shortening_prop_constant=True),
                        activation=ACTIVATION_PRESETS["soleus"]), 1.0, 0.03, 0.2, 0.9),
    "lengthening_at_high_force": (dict(heat_model=Bhargava2004(0.0), eccentric_force_ratio=1.8), 1.25, 0.0, None, None),
    "mujoco_curves_passive": (dict(heat_model=Bhargava2004(0.3, use_force_dependent_shortening_prop_constant=True),
                                   curves="mujoco", implicit=True, optimal_length_L0=0.55,
                                   activation=ACTIVATION_PRESETS["soleus"]), 1.05, 0.01, 0.5, 0.9),
    "hill_passive_past_1_5": (dict(heat_model=Bhargava2004(0.8), mujoco_curves=MuJoCoCurves(fpmax=1.3, lmax=1.8),
                                   implicit=True, force_length_shape=FORCE_LENGTH_SHAPE, optimal_length_L0=0.44),
                              1.02, 0.0, None, None),
    "degroote_passive": (dict(heat_model=Bhargava2004(0.5, forbid_negative_total_power=False, muscle_effort_scaling_factor=0.7),
                              curves="degroote2016",
                              implicit=True, optimal_length_L0=0.62, activation=ACTIVATION_PRESETS["edl"],
                              degroote_curves=DeGrooteCurves(max_contraction_velocity=hill_mj.HillParams.edl().Vmax_L0_s / 0.62,
                                                             passive_fiber_strain_at_one_norm_force=0.4)),
                         1.0, 0.0, 0.7, 0.7),
    "degroote_pennated_passive": (dict(heat_model=Bhargava2004(0.5, use_force_dependent_shortening_prop_constant=True),
                                       curves="degroote2016", implicit=True, optimal_length_L0=0.62, pennation_angle_rad=0.4,
                                       activation=ACTIVATION_PRESETS["edl"],
                                       degroote_curves=DeGrooteCurves(max_contraction_velocity=hill_mj.HillParams.edl().Vmax_L0_s / 0.62,
                                                                      passive_fiber_strain_at_one_norm_force=0.4)),
                                  1.0, 0.0, 0.7, 0.7),
    "thelen_stretched_passive": (dict(heat_model=Bhargava2004(0.4), curves="thelen2003", implicit=True, optimal_length_L0=0.55,
                                      activation=ACTIVATION_PRESETS["edl"]), 1.0, 0.0, 0.6, 0.8),
}


def _state_model():
    return state_model(STATES)


def _heat_rates(engine):
    return at_states(STATES, engine)


def _fibre(mu, p, length, x):
    """(l, F_L, CE stress, passive stress) of the muscle at CE shortening x, from hill_mj.physics.curves."""
    stress = p.alpha_mN_mm2_per_L0 * (length - mu.length_ref_L0 + x)
    l = (mu.ce_length_ref_L0 - x) / mu.optimal_length_L0
    if mu.curves == "mujoco":
        c = mu.mujoco_curves
        l = l + c.length_offset
        fl, passive = float(curves.mujoco_force_length(l, c.lmin, c.lmax)), p.P0_mN_mm2 * c.fpmax * float(curves.mujoco_passive(l, c.lmax))
    elif mu.curves == "degroote2016":
        c = mu.degroote_curves
        if getattr(mu, "pennation_angle_rad", 0.0):  # the fibre's own length and stress (hill_mj.physics.pennation)
            from hill_mj.physics.pennation import fibre_geometry, fibre_width

            lm, cos = fibre_geometry(mu.ce_length_ref_L0 - x, fibre_width(mu.optimal_length_L0, mu.pennation_angle_rad))
            l, stress = lm / mu.optimal_length_L0, stress / cos
        fl = float(curves.degroote_force_length(l, c.active_force_width_scale))
        passive = p.P0_mN_mm2 * float(curves.degroote_passive(l, c.passive_fiber_strain_at_one_norm_force))
    elif mu.curves == "thelen2003":
        c = mu.thelen_curves
        fl = float(curves.thelen_force_length(l, c.KshapeActive))
        passive = p.P0_mN_mm2 * float(curves.thelen_passive(l, c.KshapePassive, c.FmaxMuscleStrain))
    else:
        fl = math.exp(-(l - 1) ** 2 / mu.force_length_shape) if mu.force_length_shape else 1.0
        c = mu.mujoco_curves
        passive = p.P0_mN_mm2 * c.fpmax * float(curves.mujoco_passive(l, c.lmax)) if c is not None else 0.0
    return l, fl, max(stress - passive, 0.0), passive


@pytest.mark.parametrize("name", list(STATES))
def test_bhargava_in_the_callback_against_its_equations(name):
    """The heat rate both engines write (bit for bit the same) equals the equations
    (hill_mj.physics.energetics) at the fibre's own state: l = Lce/Lopt, its force-length factor, its CE and
    passive stresses and velocity, the activation and excitation."""
    m, p, d = _heat_rates("python")
    _, _, d_c = _heat_rates("compiled")
    np.testing.assert_array_equal(d.act_dot, d_c.act_dot)
    mu = hill_mj.muscle(m, name)
    options, length, s, a, u = STATES[name]
    v = float(d.act_dot[mu.ce_adr])
    x = s + m.opt.timestep * v if mu.implicit else s  # the state the velocity belongs to
    l, fl, stress, passive = _fibre(mu, p, length, x)
    if getattr(mu, "pennation_angle_rad", 0.0):  # the heat reads the fibre's velocity v_M = v cos(alpha)
        from hill_mj.physics.pennation import fibre_geometry, fibre_width

        v = v * fibre_geometry(mu.ce_length_ref_L0 - x, fibre_width(mu.optimal_length_L0, mu.pennation_angle_rad))[1]
    model = options["heat_model"]
    A = 1.0 if a is None else a
    expected = float(model.heat_rate(p, v, A, excitation=1.0 if u is None else u, fiber_length_Lopt=l,
                                     force_length=fl, active_stress_mN_mm2=stress, passive_stress_mN_mm2=passive,
                                     optimal_length_L0=mu.optimal_length_L0))
    assert d.act_dot[mu.heat_adr] == pytest.approx(expected, rel=1e-12)
    if name == "lengthening_at_high_force":  # the CE is stretched so hard that heat = -(work rate)
        assert v < 0 and stress > 1.8 * p.P0_mN_mm2
        assert d.act_dot[mu.heat_adr] == pytest.approx(-stress * v, rel=1e-13)
    if name in ("mujoco_curves_passive", "degroote_passive", "hill_passive_past_1_5", "degroote_pennated_passive",
                "thelen_stretched_passive"):
        assert passive > 0.02 * p.P0_mN_mm2  # the passive force counts in the shortening heat
    if name == "hill_passive_past_1_5":
        assert l > 1.5  # no maintenance heat
    if name == "short_fibre_force_dependent":
        assert 0.5 < l < 1.0 and v > 0


def test_bhargava_compiled_equals_python_bit_for_bit_over_a_run():
    """300 steps of every state's muscle under a varying excitation and a moving MTU: act, act_dot
    and forces equal in the two engines."""
    m, _ = _state_model()
    runs = {}
    for engine in ("python", "compiled"):
        d = mujoco.MjData(m)
        excited = [a for a in range(m.nu) if m.actuator_actnum[a] == 3]
        with hill_mj.installed(engine):
            for k in range(300):
                d.ctrl[excited] = 0.5 + 0.5 * np.sin(0.05 * k)
                d.qpos[:] = 1.0 - 0.3 * d.time + 0.05 * np.sin(20 * d.time)
                d.qvel[:] = -0.3 + np.cos(20 * d.time)
                mujoco.mj_step(m, d)
        runs[engine] = d
    np.testing.assert_array_equal(runs["python"].act, runs["compiled"].act)
    np.testing.assert_array_equal(runs["python"].act_dot, runs["compiled"].act_dot)
    assert np.all(runs["python"].act != 0)


def test_energy_balance_under_euler():
    """Under Euler the heat in act is the sum of dt × the model's heat rate at each sample (the
    trace's heat-rate column, which reads the rig's CE length for the maintenance curve)."""
    p = hill_mj.HillParams.edl()
    model = Bhargava2004(0.4)
    tr = hill_mj.isovelocity(p, 0.4 * p.Vmax_L0_s, hold_s=0.2, duration_s=0.1, integrator="euler", heat_model=model)
    dt = np.diff(tr.time_s)
    rate = energetics_to_model(p, tr.heat_rate_mW_g[:-1])
    assert tr.heat_density[-1] == pytest.approx(np.sum(rate * dt), rel=1e-12)
    assert np.ptp(tr.ce_length_L0) > 0.05 * p.Lce0_L0  # the fibre shortened: g(l) varied


def energetics_to_model(p, mW_g):
    from hill_mj.physics import units

    return units.mW_per_g_to_power_density(mW_g, p.density_kg_m3)


def test_the_heat_rate_column_integrates_to_the_heat_mujoco_integrated_in_a_work_loop():
    """A stimulated work loop (excitation switching, CE shortening and lengthening): the trace's
    heat-rate column integrates to the heat in act (first order in dt)."""
    p = hill_mj.preset("edl")
    r = hill_mj.work_loop(p, frequency_Hz=5.0, strain_amplitude_L0=0.02, cycles=4, activation=hill_mj.Activation(),
                          phase=0.1, duty=0.4, heat_model=hill_mj.physics.energetics.bhargava2004("edl"), dt_s=1e-4)
    tr = r.trace
    integral = np.sum(0.5 * (tr.heat_rate_mW_g[1:] + tr.heat_rate_mW_g[:-1]) * np.diff(tr.time_s))
    assert integral == pytest.approx(tr.heat_mJ_g[-1], rel=1e-3)


def test_a_bhargava_muscle_round_trips_through_its_numeric_and_xml():
    """The heat model (r and every option) is read back from a compiled model and from its saved XML."""
    from conftest import slider_spec

    spec = slider_spec(1)
    model = Bhargava2004(0.35, use_force_dependent_shortening_prop_constant=True, include_negative_mechanical_work=False,
                         enforce_minimum_heat_rate_per_muscle=False, muscle_effort_scaling_factor=0.6)
    hill_mj.add_muscle(spec, hill_mj.HillParams.soleus(), name="m", tendon="mtu0", heat_model=model)
    m = spec.compile()
    assert hill_mj.muscle(m, "m").heat_model == model
    again = mujoco.MjModel.from_xml_string(spec.to_xml())
    assert hill_mj.muscle(again, "m").heat_model == model


def test_the_cli_runs_bhargava2004_with_the_fibres_slow_twitch_fraction(tmp_path):
    """--energetics bhargava2004: EDL as pure fast fibre (r = 0), so its isometric rate at u = 1 and
    l = 1 is 133 + 111 = 244 mW/g; the CSV's heat rises throughout."""
    import csv
    import io

    from hill_mj.cli import main

    out, err = io.StringIO(), io.StringIO()
    code = main(["isovelocity", "--fiber", "edl", "--energetics", "bhargava2004", "--velocity", "2",
                 "--csv", str(tmp_path / "run.csv")], output=out, errors=err)
    assert code == 0, err.getvalue()
    assert "bhargava2004 heat model, isometric rate 244 mW/g" in out.getvalue()
    with open(tmp_path / "run.csv", newline="") as f:
        heat = np.array([float(row["heat_mJ_g"]) for row in csv.DictReader(f)])
    assert heat[-1] > 0 and np.all(np.diff(heat) > 0)


def _opensim_smoothed(osim, r, options):
    """OpenSim 4.6's Bhargava2004SmoothedMuscleMetabolics (use_smoothing off, its default) on the same
    one-muscle model and states: the muscle's heat rate, W/kg, from its total less the basal and
    mechanical-work rates it reports (the class has no switches for the three heat rates)."""
    model, joint, muscle = block_muscle(osim, OPENSIM_F0_N, OPENSIM_LOPT_M, OPENSIM_VMAX)
    metabolics = osim.Bhargava2004SmoothedMuscleMetabolics()
    metabolics.setName("metabolics")
    assert not metabolics.get_use_smoothing()
    for name in ("use_force_dependent_shortening_prop_constant", "include_negative_mechanical_work",
                 "forbid_negative_total_power", "enforce_minimum_heat_rate_per_muscle"):
        getattr(metabolics, f"set_{name}")(bool(options & BHARGAVA_OPTIONS[name]))
    metabolics.addMuscle("m", muscle)
    parameters = metabolics.upd_muscle_parameters(0)
    parameters.set_ratio_slow_twitch_fibers(r)
    parameters.set_use_provided_muscle_mass(True)
    parameters.set_provided_muscle_mass(OPENSIM_MASS_KG)
    model.addComponent(metabolics)
    s = model.initSystem()
    coordinate, basal_W = joint.getCoordinate(), metabolics.get_basal_coefficient() * 1.0  # body mass 1 kg
    heat = []
    for length, speed, a, u in OPENSIM_STATES:
        put_state(model, coordinate, muscle, s, length, speed, a, u)
        total = metabolics.getTotalMetabolicRate(s) - basal_W - metabolics.getTotalMechanicalWorkRate(s)
        heat.append(total / OPENSIM_MASS_KG)
    return np.array(heat)


@pytest.mark.opensim
@pytest.mark.parametrize("r", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("options", [o for o in OPTION_SETS.values() if o & 7 == 7],
                         ids=[k for k, o in OPTION_SETS.items() if o & 7 == 7])
def test_bhargava_equals_opensims_smoothed_metabolics_without_smoothing(r, options):
    """OpenSim's other implementation, Bhargava2004SmoothedMuscleMetabolics with its smoothing off,
    gives the same heat rate at the same states (to 1e-12 of the largest rate: its heat is read from
    a total that includes the work and basal rates)."""
    osim = _osim()
    theirs = _opensim_smoothed(osim, r, options)
    ours = _opensim_and_hill_mj(osim, r, options)[:, 1]
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12 * np.abs(theirs).max())
