"""Hill 1938 energetics: the rate identities and the per-mass conversion."""

import numpy as np
import pytest

from hill_mj.physics import energetics, hill


def test_heat_plus_ce_power_is_total_energy_rate(params):
    # k + a v + P v = k + b (P0 - P) on Hill's curve: the identity behind every energy balance.
    P = np.linspace(0, params.P0_mN_mm2, 25)
    v = hill.ce_velocity(params, P)
    np.testing.assert_allclose(
        energetics.heat_rate(params, v) + P * v, energetics.total_energy_rate(params, P), rtol=1e-13
    )


def test_isometric_heat_rate_is_k(params):
    assert float(energetics.to_mW_per_g(params, energetics.heat_rate(params, 0.0))) == pytest.approx(
        params.k_mW_g, rel=1e-14
    )


def test_se_energy(params):
    # P0 stretches the SE by 0.1 L0: stored energy P0 × 0.1 / 2.
    assert float(energetics.se_energy(params, params.P0_mN_mm2)) == pytest.approx(
        params.P0_mN_mm2 * 0.1 / 2, rel=1e-14
    )


# --- the heat models ---------------------------------------------------------------------------

import math  # noqa: E402

import mujoco  # noqa: E402

import hill_mj  # noqa: E402
from hill_mj.physics.energetics import Hill1938, ShorteningHeat, Umberger2003  # noqa: E402

from _opensim import block_muscle, put_state
from conftest import at_states

MODELS = {
    "hill1938": Hill1938(),
    "shortening_heat": ShorteningHeat(45.0),
    "shortening_heat_c1": ShorteningHeat(30.0, velocity_coefficient=0.8, maintenance_mW_g=20.0),
    "umberger2003": Umberger2003(0.3),
}


def test_hill1938_reproduces_earlier_results_bit_for_bit():
    """Values recorded with hill_mj at commit 9939b3e, before heat models existed."""
    recorded = {
        ("soleus", "rk4"): (21.89636225217931, 51.25367973093739, 0.46198785080759086, 5230.3711186282235),
        ("edl", "euler"): (103.83431466982563, 64.03690205369463, 0.14134189605408198, 24098.028165626598),
    }
    for (fiber, integrator), expected in recorded.items():
        p = hill_mj.preset(fiber)
        for model in (None, Hill1938(), ShorteningHeat(p.a_mN_mm2)):  # ShorteningHeat(a) is Hill 1938
            tr = hill_mj.isovelocity(p, 0.3 * p.Vmax_L0_s, hold_s=0.2, duration_s=0.3, integrator=integrator,
                                     heat_model=model)
            got = (float(tr.heat_density[-1]), float(tr.force_mN_mm2[-1]), float(tr.ce_length_L0[-1]),
                   float(tr.heat_density.sum()))
            assert got == expected, (fiber, model)


@pytest.mark.parametrize("name", list(MODELS))
def test_energy_balance_for_every_heat_model(name):
    """Under Euler, heat = sum of dt × the model's heat rate, and heat + CE work = sum of dt ×
    (heat rate + P v_ce), to round-off; the callback integrates exactly the model's rate."""
    p = hill_mj.HillParams.edl()
    model = MODELS[name]
    tr = hill_mj.isovelocity(p, 0.4 * p.Vmax_L0_s, hold_s=0.2, duration_s=0.1, integrator="euler", heat_model=model)
    dt = np.diff(tr.time_s)
    v_ce, P = tr.ce_velocity_L0_s[:-1], tr.force_mN_mm2[:-1]
    rate = model.heat_rate(p, v_ce)
    assert tr.heat_density[-1] == pytest.approx(np.sum(rate * dt), rel=1e-12)
    total = np.sum((rate + P * v_ce) * dt)
    assert tr.heat_density[-1] + np.sum(P * v_ce * dt) == pytest.approx(total, rel=1e-12)


def test_umberger_against_its_published_equations():
    """Umberger et al. 2003 (OpenSim defaults, S = 1.5), by hand at a few states, W/kg."""
    p = hill_mj.HillParams.edl()
    r, S = 0.3, 1.5
    model = Umberger2003(r, S)
    lopt = 1 - p.Lse0_L0
    vmax = p.Vmax_L0_s / lopt  # l_opt/s
    a_st, a_ft = 100 / (vmax / 2.5), 153 / vmax
    am = S * (128 * (1 - r) + 25)
    for v_L0_s in (0.0, 0.05 * p.Vmax_L0_s, 0.9 * p.Vmax_L0_s, -0.2):
        v = v_L0_s / lopt
        if v >= 0:
            expected = am + S * (min(a_st * v, 100) * r + a_ft * v * (1 - r))
        else:
            expected = am + S * 4 * a_st * -v
        assert float(model.heat_rate_W_kg(p, v_L0_s)) == pytest.approx(expected, rel=1e-13)
    # The cap on the slow-twitch shortening heat (100 W/kg) binds at 0.9 Vmax, not at 0.05 Vmax.
    assert a_st * 0.9 * vmax > 100 > a_st * 0.05 * vmax
    # Per-mass to the model's unit: W/kg × density / 1000.
    assert float(model.heat_rate(p, 0.0)) == pytest.approx(am * p.density_kg_m3 / 1000, rel=1e-14)


def test_shortening_heat_with_velocity_dependence():
    p = hill_mj.HillParams.soleus()
    model = MODELS["shortening_heat_c1"]
    v = 0.5 * p.Vmax_L0_s
    expected_mW_g = 20.0 + float(energetics.to_mW_per_g(p, 30.0 * (1 + 0.8 * 0.5) * v))
    assert float(energetics.to_mW_per_g(p, model.heat_rate(p, v))) == pytest.approx(expected_mW_g, rel=1e-13)
    assert model.linear(p) is None and ShorteningHeat(30.0).linear(p) == (p.k_power_density, 30.0)


@pytest.mark.parametrize("fiber, ratio", [("soleus", 5.21), ("edl", 1.62)])
def test_barclay_shortening_heat_reproduces_the_measured_energy_ratio(fiber, ratio):
    p = hill_mj.preset(fiber)
    model = energetics.barclay1993_shortening_heat(fiber)
    assert float(energetics.energy_rate_ratio(model, p, 0.95 * p.Vmax_L0_s)) == pytest.approx(ratio, rel=1e-12)
    # And the simulation, with that coefficient, measures it too.
    tr = hill_mj.isovelocity(p, 0.95 * p.Vmax_L0_s, heat_model=model)
    end = tr.time_s > tr.time_s[-1] - 0.05
    heat_rate = np.polyfit(tr.time_s[end], tr.heat_mJ_g[end], 1)[0]
    assert (heat_rate + tr.power_mW_g[-1]) / p.k_mW_g == pytest.approx(ratio, rel=1e-5)


def test_mechanical_efficiency_closed_form(params):
    v = np.linspace(0.01, 0.99, 50) * params.Vmax_L0_s
    P = hill.steady_force(params, v)
    expected = P * v / (params.k_power_density + params.a_mN_mm2 * v + P * v)
    np.testing.assert_allclose(energetics.mechanical_efficiency(Hill1938(), params, v), expected, rtol=1e-14)


@pytest.mark.parametrize("name", list(MODELS))
def test_heat_model_survives_the_model_and_an_xml_round_trip(name):
    from conftest import slider_spec

    spec = slider_spec(1)
    hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", heat_model=MODELS[name])
    (mu,) = hill_mj.muscles(spec.compile())
    assert mu.heat_model == MODELS[name]
    (again,) = hill_mj.muscles(mujoco.MjModel.from_xml_string(spec.to_xml()))
    assert type(again.heat_model) is type(MODELS[name])


def test_nonlinear_heat_model_in_the_callback():
    from conftest import slider_spec

    p = hill_mj.HillParams.soleus()
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, p, name="m", tendon="mtu0", heat_model=MODELS["umberger2003"])
    m = spec.compile()
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "m")
    d.act[mu.ce_adr] = 0.05  # CE shortened by 0.05 L0: P = alpha (1 - 1 + 0.05) = 0.5 P0
    with hill_mj.installed():
        mujoco.mj_forward(m, d)
    v = float(hill.ce_velocity(p, 0.5 * p.P0_mN_mm2))
    assert d.act_dot[mu.ce_adr] == pytest.approx(v, rel=1e-13)
    assert d.act_dot[mu.heat_adr] == pytest.approx(float(MODELS["umberger2003"].heat_rate(p, v)), rel=1e-13)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: ShorteningHeat(-1.0), r"ShorteningHeat.coefficient_mN_mm2 = -1.0: must be finite and >= 0"),
        (lambda: ShorteningHeat(1.0, velocity_coefficient=-2.0), r"velocity_coefficient = -2.0"),
        (lambda: ShorteningHeat(1.0, maintenance_mW_g=math.nan), r"maintenance_mW_g = nan mW/g"),
        (lambda: Umberger2003(1.5), r"slow_twitch_fraction = 1.5: must be in \[0, 1\]"),
        (lambda: Umberger2003(0.5, aerobic_factor=0.0), r"aerobic_factor = 0.0"),
        (lambda: energetics.energetics_for("bhargava", "soleus"), r"unknown energetics option 'bhargava'"),
        (lambda: energetics.barclay1993_shortening_heat("holmes2006"), r"no Barclay 1993 energy rates for 'holmes2006'"),
    ],
)
def test_bad_heat_models(make, match):
    with pytest.raises(hill_mj.ParameterError, match=match):
        make()


@pytest.mark.parametrize("name", ["shortening_heat_c1", "umberger2003"])
def test_scalar_form_equals_the_vectorised_one(name, params):
    model = MODELS[name]
    rate = model.scalar(params)
    v = np.linspace(-0.5, 1.2, 37) * params.Vmax_L0_s
    np.testing.assert_allclose([rate(float(x)) for x in v], model.heat_rate(params, v), rtol=1e-14, atol=0)


# --- Umberger 2003 with OpenSim's options: closed forms at the states where each one matters -------

from hill_mj.physics.energetics import UMBERGER_OPTIONS, bhargava_slow_twitch_fraction, umberger_heat_rate_W_kg  # noqa: E402

ALL = sum(UMBERGER_OPTIONS.values())
S, VMAX = 1.5, 10.0  # aerobic factor; fast-twitch Vmax, l_opt/s
A_ST, A_FT = 100 / (VMAX / 2.5), 153 / VMAX  # Umberger 2003: alpha_ST, alpha_FT, W/kg per (l_opt/s)


def umb(v, a=1.0, u=None, l=1.0, fl=1.0, w=0.0, r=0.5, off=()):
    options = ALL - sum(UMBERGER_OPTIONS[o] for o in off)
    return float(umberger_heat_rate_W_kg(v, a, u, l, fl, w, slow_twitch_fraction=r, vmax_Lopt_s=VMAX,
                                         aerobic_factor=S, options=options))


def test_umberger_force_length_dependence_beyond_the_optimal_length():
    """OpenSim's probe: for l > 1 the activation-maintenance heat is (0.4 + 0.6 F_iso) of its value
    and the shortening/lengthening heat F_iso of it; for l <= 1 neither is scaled."""
    r, v, fl = 0.5, 0.8, 0.6
    am0 = 128 * (1 - r) + 25
    sh = min(A_ST * v, 100) * r + A_FT * v * (1 - r)
    assert umb(v, l=1.3, fl=fl) == pytest.approx(S * am0 * (0.4 + 0.6 * fl) + S * sh * fl, rel=1e-14)
    assert umb(v, l=1.3, fl=fl, off=["fiber_length_dependence"]) == pytest.approx(S * am0 + S * sh, rel=1e-14)
    assert umb(v, l=0.9, fl=fl) == pytest.approx(S * am0 + S * sh, rel=1e-14)  # short fibres: unscaled
    # lengthening (v < 0): 4 alpha_ST |v|, scaled by F_iso too
    assert umb(-0.5, l=1.3, fl=fl) == pytest.approx(S * am0 * (0.4 + 0.6 * fl) + S * 4 * A_ST * 0.5 * fl, rel=1e-14)
    # the difference is real: 27 % less heat at l = 1.3 with F_iso = 0.6
    assert umb(v, l=1.3, fl=fl) < 0.75 * umb(v, l=1.3, fl=fl, off=["fiber_length_dependence"])


def test_bhargava_recruitment_closed_form():
    r, u = 0.5, 0.3
    slow, fast = r * math.sin(math.pi * u / 2), (1 - r) * (1 - math.cos(math.pi * u / 2))
    assert float(bhargava_slow_twitch_fraction(r, u)) == pytest.approx(slow / (slow + fast), rel=1e-14)
    assert float(bhargava_slow_twitch_fraction(r, 0.0)) == 1.0  # nothing recruited: slow first
    assert float(bhargava_slow_twitch_fraction(r, 1.0)) == pytest.approx(r, rel=1e-14)  # all: the muscle's own
    assert float(bhargava_slow_twitch_fraction(0.0, 0.4)) == 0.0 and float(bhargava_slow_twitch_fraction(1.0, 0.4)) == 1.0
    # In the heat: at u = a = 0.3 the recruited fibres are 81 % slow, not 50 %.
    ru = slow / (slow + fast)
    v = 0.5
    expected = S * u**0.6 * (128 * (1 - ru) + 25) + S * u * u * (min(A_ST * v, 100) * ru + A_FT * v * (1 - ru))
    assert umb(v, a=u, u=u) == pytest.approx(expected, rel=1e-14)
    published = S * u**0.6 * (128 * (1 - r) + 25) + S * u * u * (min(A_ST * v, 100) * r + A_FT * v * (1 - r))
    assert umb(v, a=u, u=u, off=["use_bhargava_recruitment_model"]) == pytest.approx(published, rel=1e-14)
    assert abs(expected - published) > 0.1 * published


def test_umberger_activation_from_excitation_and_activation():
    """Umberger 2003: A = u when u > a (activating), (u + a)/2 otherwise; and a fast EDL that is
    deactivating (u = 0) recruits as slow fibres (r(0) = 1): 25 W/kg of maintenance, not 153."""
    v = 0.4
    for a, u, A in ((0.2, 0.7, 0.7), (0.8, 0.3, 0.55)):
        expected = S * A**0.6 * 89 + S * A * A * (min(A_ST * v, 100) * 0.5 + A_FT * v * 0.5)
        assert umb(v, a=a, u=u, off=["use_bhargava_recruitment_model"]) == pytest.approx(expected, rel=1e-14)
    assert umb(0.0, a=0.6, u=0.0, r=0.0) == pytest.approx(S * 0.3**0.6 * 25, rel=1e-14)
    assert umb(0.0, a=0.6, u=0.0, r=0.0, off=["use_bhargava_recruitment_model"]) == pytest.approx(S * 0.3**0.6 * 153, rel=1e-14)


def test_forbid_negative_total_power_when_lengthening_at_high_force():
    """Fast fibres stretched at 3 l_opt/s under a force whose work rate is -1000 W/kg: AM + SH =
    229.5 + 450 W/kg would leave a total of -320.5 W/kg; OpenSim raises SH so that the total is 0,
    i.e. heat = -W: the work done on the CE leaves as heat."""
    v, w = -3.0, -1000.0
    am, sh = S * 153, S * 4 * A_ST * 3
    assert am + sh + w < 0
    assert umb(v, w=w, r=0.0) == pytest.approx(-w, rel=1e-14)
    assert umb(v, w=w, r=0.0, off=["forbid_negative_total_power"]) == pytest.approx(am + sh, rel=1e-14)
    # where the total is positive anyway it changes nothing
    assert umb(v, w=-500.0, r=0.0) == pytest.approx(am + sh, rel=1e-14)
    # without negative work (Umberger 2010 as published) the lengthening coefficient is 0.3 and W
    # does not count while lengthening
    assert umb(v, w=w, r=0.0, off=["include_negative_mechanical_work"]) == pytest.approx(am + S * 0.3 * A_ST * 3, rel=1e-14)


def test_minimum_heat_rate_of_a_relaxed_muscle():
    assert umb(0.0, a=0.0, u=0.0) == 1.0
    assert umb(0.0, a=0.0, u=0.0, off=["enforce_minimum_heat_rate_per_muscle"]) == 0.0


def test_umberger_options_change_nothing_at_full_activation_short_fibres_and_positive_work():
    """The reproduction's states (u = a = 1, l <= 1, shortening, W >= 0): every option off gives the
    same bits as all on, for pure slow and pure fast fibres."""
    v = np.linspace(0, 1.2 * VMAX, 41)
    for r in (0.0, 1.0):
        on = umberger_heat_rate_W_kg(v, 1.0, 1.0, 1.0, 1.0, 300.0 * v, slow_twitch_fraction=r, vmax_Lopt_s=VMAX)
        none = umberger_heat_rate_W_kg(v, 1.0, 1.0, 1.0, 1.0, 300.0 * v, slow_twitch_fraction=r, vmax_Lopt_s=VMAX,
                                       options=UMBERGER_OPTIONS["enforce_minimum_heat_rate_per_muscle"]
                                       + UMBERGER_OPTIONS["include_negative_mechanical_work"])
        np.testing.assert_array_equal(on, none)


def test_umberger_work_rate_defaults_to_hills_hyperbola():
    """Without an active stress given, the work rate is the hyperbola's: for EDL lengthening at
    0.9 b, P = (b P0 + 0.9 a b)/(0.1 b), and the forbid option makes heat = -P v."""
    p = hill_mj.HillParams.edl()
    v = -0.9 * p.b_L0_s
    P = (p.b_L0_s * p.P0_mN_mm2 - p.a_mN_mm2 * v) / (p.b_L0_s + v)
    model = Umberger2003(0.0)
    to_W_kg = 1000 / p.density_kg_m3
    assert float(model.heat_rate_W_kg(p, v)) == pytest.approx(-P * v * to_W_kg, rel=1e-13)
    assert float(model.heat_rate_W_kg(p, v, active_stress_mN_mm2=0.0)) < 0.5 * -P * v * to_W_kg


def test_umberger_options_round_trip_and_bad_options():
    m = Umberger2003(0.2, 1.0, use_bhargava_recruitment_model=False, forbid_negative_total_power=False)
    assert m.options == ALL - 2 - 4
    assert energetics.from_numeric(2.0, m.numeric()) == m
    assert Umberger2003(0.2).options == ALL  # OpenSim's defaults
    with pytest.raises(hill_mj.ParameterError, match=r"Umberger2003 options = 32.0: must be an integer in \[0, 31\]"):
        energetics.from_numeric(2.0, (0.2, 1.5, 32.0))
    with pytest.raises(hill_mj.ParameterError, match=r"Umberger2003.forbid_negative_total_power = 1: must be True or False"):
        Umberger2003(0.2, forbid_negative_total_power=1)


# --- the same in both engines, at muscle states where each option matters --------------------------

from hill_mj.physics import curves  # noqa: E402
from hill_mj.physics.params import ACTIVATION_PRESETS  # noqa: E402

#: name -> (add_muscle options, MTU length L0, CE shortening s L0, activation, excitation)
STATES = {
    "stretched_fibre": (dict(heat_model=Umberger2003(0.5), force_length_shape=0.45, optimal_length_L0=0.5),
                        1.0, 0.02, None, None),
    "partial_activation": (dict(heat_model=Umberger2003(0.5), activation=ACTIVATION_PRESETS["edl"]), 1.0, 0.03, 0.6, 0.3),
    "lengthening_at_high_force": (dict(heat_model=Umberger2003(0.0), eccentric_force_ratio=1.8), 1.25, 0.0, None, None),
    "mujoco_curves_stretched": (dict(heat_model=Umberger2003(0.3), curves="mujoco", implicit=True,
                                     optimal_length_L0=0.55, activation=ACTIVATION_PRESETS["soleus"]), 1.05, 0.01, 0.5, 0.9),
}


def _heat_rates(engine):
    return at_states(STATES, engine)


@pytest.mark.parametrize("name", list(STATES))
def test_umberger_in_the_callback_against_its_equations(name):
    """The heat rate both engines write equals the published equations (hill_mj.physics.energetics) at the
    fibre's own state: l = Lce/Lopt, its force-length factor, its CE stress and velocity, the
    activation and excitation; and differs from the model without OpenSim's options there."""
    m, p, d = _heat_rates("python")
    _, _, d_c = _heat_rates("compiled")
    np.testing.assert_array_equal(d.act_dot, d_c.act_dot)
    mu = hill_mj.muscle(m, name)
    options, length, s, a, u = STATES[name]
    v = float(d.act_dot[mu.ce_adr])
    x = s + m.opt.timestep * v if mu.implicit else s  # the state the velocity belongs to
    stress = p.alpha_mN_mm2_per_L0 * (length - mu.length_ref_L0 + x)
    if mu.curves == "mujoco":
        c = mu.mujoco_curves
        l = (mu.ce_length_ref_L0 - x) / mu.optimal_length_L0 + c.length_offset
        fl = float(curves.mujoco_force_length(l, c.lmin, c.lmax))
        stress -= p.P0_mN_mm2 * c.fpmax * float(curves.mujoco_passive(l, c.lmax))
    else:
        l = (mu.ce_length_ref_L0 - x) / mu.optimal_length_L0
        fl = math.exp(-(l - 1) ** 2 / mu.force_length_shape) if mu.force_length_shape else 1.0
    model = options["heat_model"]
    state = dict(excitation=1.0 if u is None else u, fiber_length_Lopt=l, force_length=fl,
                 active_stress_mN_mm2=stress, optimal_length_L0=mu.optimal_length_L0)
    A = 1.0 if a is None else a
    expected = float(model.heat_rate(p, v, A, **state))
    assert d.act_dot[mu.heat_adr] == pytest.approx(expected, rel=1e-13)
    published = Umberger2003(model.slow_twitch_fraction, **{o: False for o in UMBERGER_OPTIONS})
    assert abs(expected - float(published.heat_rate(p, v, A, **state))) > 0.05 * expected
    if name == "lengthening_at_high_force":  # the CE is stretched so hard that heat = -(work rate)
        assert v < 0 and stress > 1.8 * p.P0_mN_mm2
        assert d.act_dot[mu.heat_adr] == pytest.approx(-stress * v, rel=1e-13)
    if name == "partial_activation":
        assert d.act_dot[mu.activation_adr] < 0  # deactivating: A = (u + a)/2
    if "stretched" in name:
        assert l > 1 and fl < 0.99


def test_version_5_numerics():
    """Numerics of hill_mj's numeric version 5 load, except those of an Umberger heat model, whose
    options did not exist then (refused with the reason)."""
    from conftest import slider_spec

    for model, loads in ((Hill1938(), True), (Umberger2003(0.5), False)):
        spec = slider_spec(1)
        hill_mj.add_muscle(spec, hill_mj.HillParams.edl(), name="m", tendon="mtu0", heat_model=model)
        numeric = spec.numeric("hill_mj/m")
        numeric.data = [5.0, *list(numeric.data)[1:-2]]  # version 5: no pennation_angle_rad (7), tendon_curve (8)
        m = spec.compile()
        if loads:
            assert hill_mj.muscle(m, "m").heat_model == model
        else:
            with pytest.raises(hill_mj.ModelError, match=r"numeric 'hill_mj/m' was written by an older hill_mj "
                                                         r"\(numeric version 5\), whose umberger2003 heat model"):
                hill_mj.muscles(m)


# --- against OpenSim's own Umberger2010MuscleMetabolicsProbe (when opensim is installed) ------------

#: OpenSim probe property -> hill_mj option (the force-length dependence is always on in OpenSim)
OPENSIM_OPTIONS = ("use_bhargava_recruitment_model", "forbid_negative_total_power",
                   "enforce_minimum_heat_rate_per_muscle", "include_negative_mechanical_work")
#: (path length m, lengthening speed m/s, activation, excitation) of a muscle with l_opt = 0.1 m and a
#: rigid tendon of 0.2 m, so l = (length - 0.2) / 0.1: stretched fibres shortening and lengthening,
#: partial activation rising and falling, zero excitation, a fast stretch at full force, nearly relaxed.
OPENSIM_STATES = [(0.32, -0.3, 1.0, 1.0), (0.33, 0.2, 0.7, 0.7), (0.29, -0.2, 0.4, 0.2), (0.29, -0.1, 0.4, 0.8),
                  (0.30, -0.05, 0.5, 0.0), (0.30, 2.0, 1.0, 1.0), (0.31, 1.0, 0.6, 0.9), (0.28, 0.0, 0.0, 0.0)]
OPENSIM_MASS_KG, OPENSIM_VMAX = 0.7, 10.0


def _opensim_probe(osim, r, off):
    """A one-muscle OpenSim model (Millard 2012 fibre, rigid tendon) with an Umberger2010 probe of
    only the muscle heat (basal and work rates off): its output is AM + SH in W."""
    model, joint, muscle = block_muscle(osim, 1000.0, 0.1, OPENSIM_VMAX)
    probe = osim.Umberger2010MuscleMetabolicsProbe(True, True, False, False)
    probe.setName("umberger")
    for option in OPENSIM_OPTIONS:  # OpenSim's property names, and its defaults unless switched off
        name = "use_Bhargava_recruitment_model" if option == "use_bhargava_recruitment_model" else option
        getattr(probe, f"set_{name}")(option not in off)
    model.addProbe(probe)
    probe.addMuscle("m", r, OPENSIM_MASS_KG)
    state = model.initSystem()
    return model, muscle, joint.getCoordinate(), probe, state


def _opensim_and_hill_mj(osim, r, off, fl_dependence=True):
    model, muscle, coordinate, probe, s = _opensim_probe(osim, r, off)
    rows = []
    for length, speed, a, u in OPENSIM_STATES:
        put_state(model, coordinate, muscle, s, length, speed, a, u)
        lopt = muscle.getOptimalFiberLength()
        v = -muscle.getFiberVelocity(s)  # OpenSim: lengthening positive; hill_mj: shortening positive
        options = sum(bit for o, bit in UMBERGER_OPTIONS.items() if o not in off)
        if not fl_dependence:
            options -= UMBERGER_OPTIONS["fiber_length_dependence"]
        ours = umberger_heat_rate_W_kg(
            v / lopt, muscle.getActivation(s), muscle.getControl(s), muscle.getNormalizedFiberLength(s),
            muscle.getActiveForceLengthMultiplier(s), max(muscle.getActiveFiberForce(s), 0.0) * v / OPENSIM_MASS_KG,
            slow_twitch_fraction=r, vmax_Lopt_s=muscle.getMaxContractionVelocity(), options=options)
        rows.append((probe.getProbeOutputs(s).get(0) / OPENSIM_MASS_KG, float(ours),
                     muscle.getNormalizedFiberLength(s), muscle.getActiveForceLengthMultiplier(s)))
    return np.array(rows)


@pytest.mark.opensim
@pytest.mark.parametrize("r", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("off", [(), *((o,) for o in OPENSIM_OPTIONS)], ids=lambda o: "+".join(o) or "defaults")
def test_umberger_equals_opensims_probe(r, off):
    """hill_mj's Umberger model, given the OpenSim muscle's state (activation, excitation, l, F_iso,
    v and active force), gives OpenSim 4's probe heat rate to 1e-12, with its defaults and with
    each option switched off, at states where the options act."""
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()  # OpenSim would write opensim.log into the working directory
    osim.Logger.setLevelString("warn")
    rows = _opensim_and_hill_mj(osim, r, off)
    np.testing.assert_allclose(rows[:, 1], rows[:, 0], rtol=1e-12, atol=0)
    assert np.any((rows[:, 2] > 1.05) & (rows[:, 3] < 0.95))  # fibres beyond Lopt on the falling FL limb
    if not off and r == 0.3:  # each option changes the heat at some of these states
        for option in UMBERGER_OPTIONS:
            others = _opensim_and_hill_mj(osim, r, (option,) if option in OPENSIM_OPTIONS else (),
                                          fl_dependence=option != "fiber_length_dependence")
            assert np.max(np.abs(others[:, 1] / rows[:, 1] - 1)) > 0.01, option


def test_the_callbacks_umberger_arithmetic_equals_the_equations_for_every_option_set():
    """hill_mj.engine.actuator.umberger_heat (what the C kernel mirrors bit for bit) against
    umberger_heat_rate_W_kg at random states, for all 32 option sets."""
    from hill_mj.engine.actuator import umberger_constants, umberger_heat

    rng = np.random.default_rng(7)
    p = hill_mj.HillParams.soleus()
    lopt, to_model = 0.65, p.density_kg_m3 / 1000
    for options in range(ALL + 1):
        for r in (0.0, 0.4, 1.0):
            k = umberger_constants(options, r, 1.5, to_model, lopt, p.Vmax_L0_s)
            for _ in range(20):
                v, a, u = rng.uniform(-3, 3), rng.uniform(0, 1), rng.choice([0.0, rng.uniform(0, 1), 1.0])
                l, fl, stress = rng.uniform(0.6, 1.5), rng.uniform(0, 1), rng.uniform(0, 2 * p.P0_mN_mm2)
                expected = umberger_heat_rate_W_kg(v / lopt, a, u, l, fl, stress * v / to_model, slow_twitch_fraction=r,
                                                   vmax_Lopt_s=p.Vmax_L0_s / lopt, options=options) * to_model
                assert umberger_heat(k, v, a, u, l, fl, stress) == pytest.approx(float(expected), rel=1e-13, abs=1e-12)
