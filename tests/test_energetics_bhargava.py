"""Bhargava, Pandy & Anderson 2004 (hill_mj.energetics.Bhargava2004): closed forms at the states where
each option acts, the callback's arithmetic against the equations, and OpenSim 4's own
Bhargava2004MuscleMetabolicsProbe on the same states (tests marked ``opensim``)."""

import math

import numpy as np
import pytest

import hill_mj
from hill_mj.energetics import (BHARGAVA_ALL_OPTIONS, BHARGAVA_DEFAULT_OPTIONS, BHARGAVA_OPTIONS, Bhargava2004,
                                bhargava_heat_rate_W_kg, bhargava_maintenance_length_dependence)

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
    m = Bhargava2004(0.2, use_force_dependent_shortening_prop_constant=True, forbid_negative_total_power=False)
    assert Bhargava2004.from_options(0.2, m.options) == m
    assert Bhargava2004(0.2).options == BHARGAVA_DEFAULT_OPTIONS == 119  # OpenSim's defaults
    assert hill_mj.energetics.from_numeric(3, m.numeric()) == m
    with pytest.raises(hill_mj.ParameterError, match=r"Bhargava2004 options = 128.0: must be an integer in \[0, 127\]"):
        Bhargava2004.from_options(0.2, 128.0)
    with pytest.raises(hill_mj.ParameterError, match=r"Bhargava2004.slow_twitch_fraction = 1.5: must be in \[0, 1\]"):
        Bhargava2004(1.5)
    with pytest.raises(hill_mj.ParameterError, match=r"Bhargava2004.shortening_rate_on = 1: must be True or False"):
        Bhargava2004(0.2, shortening_rate_on=1)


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


def _opensim_probe(osim, r, options):
    """A one-muscle OpenSim model (Millard 2012 fibre, rigid tendon) with a Bhargava2004 probe whose
    basal and mechanical-work rates are off: its output is the muscle's heat rate in W."""
    model = osim.Model()
    body = osim.Body("block", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
    model.addBody(body)
    joint = osim.SliderJoint("slide", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0))
    model.addJoint(joint)
    muscle = osim.Millard2012EquilibriumMuscle("m", OPENSIM_F0_N, OPENSIM_LOPT_M, 0.2, 0.0)
    muscle.set_ignore_tendon_compliance(True)
    muscle.set_max_contraction_velocity(OPENSIM_VMAX)
    muscle.set_minimum_activation(0.0)
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(muscle)
    on = {name: bool(options & bit) for name, bit in BHARGAVA_OPTIONS.items()}
    probe = osim.Bhargava2004MuscleMetabolicsProbe(*(on[name] for name in RATES), False, False)
    probe.setName("bhargava")
    for name in ("use_force_dependent_shortening_prop_constant", "include_negative_mechanical_work",
                 "forbid_negative_total_power", "enforce_minimum_heat_rate_per_muscle"):
        getattr(probe, f"set_{name}")(on[name])
    model.addProbe(probe)
    probe.addMuscle("m", r, 40.0, 133.0, 74.0, 111.0, OPENSIM_MASS_KG)
    state = model.initSystem()
    return model, muscle, joint.getCoordinate(), probe, state


def _opensim_and_hill_mj(osim, r, options):
    """Rows (OpenSim's heat W/kg, hill_mj's, l, passive force N, v) at OPENSIM_STATES."""
    model, muscle, coordinate, probe, s = _opensim_probe(osim, r, options)
    per_kg = OPENSIM_LOPT_M / OPENSIM_MASS_KG  # F -> F Lopt / m
    rows = []
    for length, speed, a, u in OPENSIM_STATES:
        coordinate.setValue(s, length)
        coordinate.setSpeedValue(s, speed)
        muscle.setActivation(s, a)
        model.realizeVelocity(s)
        controls = model.updControls(s)
        controls.set(0, u)
        model.setControls(s, controls)
        model.realizeDynamics(s)
        lopt = muscle.getOptimalFiberLength()
        v = -muscle.getFiberVelocity(s) / lopt  # OpenSim: lengthening positive; hill_mj: shortening positive
        ours = bhargava_heat_rate_W_kg(
            v, muscle.getControl(s), muscle.getActivation(s), muscle.getNormalizedFiberLength(s),
            muscle.getActiveForceLengthMultiplier(s), muscle.getActiveFiberForce(s) * per_kg,
            muscle.getPassiveFiberForce(s) * per_kg, slow_twitch_fraction=r,
            max_isometric_force_J_kg=muscle.getMaxIsometricForce() * per_kg, options=options)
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
def test_each_option_changes_opensims_heat_at_these_states():
    """The states above are ones where every option acts (else the equality test could not fail
    for it): flipping each changes OpenSim's own heat rate by more than 1 % at some state."""
    osim = _osim()
    base = _opensim_and_hill_mj(osim, 0.3, BHARGAVA_DEFAULT_OPTIONS)[:, 0]
    for name, bit in BHARGAVA_OPTIONS.items():
        flipped = _opensim_and_hill_mj(osim, 0.3, BHARGAVA_DEFAULT_OPTIONS ^ bit)[:, 0]
        assert np.max(np.abs(flipped - base) / np.maximum(np.abs(base), 1.0)) > 0.01, name
