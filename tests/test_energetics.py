"""Hill 1938 energetics: the rate identities and the per-mass conversion."""

import numpy as np
import pytest

from hill_mj import energetics, hill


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
from hill_mj.energetics import Hill1938, ShorteningHeat, Umberger2003  # noqa: E402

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
