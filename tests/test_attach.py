"""Hill muscles sized in physical units on any tendon; activation dynamics; the force–length relation."""

import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj import ModelError, ParameterError
from hill_mj.physics import hill
from hill_mj.limbs.attach import attach_muscle

# A spatial tendon from a fixed site to a site on a slider, 0.25 m long at the initial pose.
SPATIAL = """
<mujoco>
  <option gravity="0 0 0" timestep="0.001" integrator="RK4"/>
  <worldbody>
    <site name="origin" pos="0 0 0"/>
    <body name="end" pos="0.25 0 0">
      <joint name="slide" type="slide" axis="1 0 0" armature="1e9"/>
      <geom size="0.01" mass="0.1"/>
      <site name="insertion"/>
    </body>
  </worldbody>
  <tendon><spatial name="t"><site site="origin"/><site site="insertion"/></spatial></tendon>
</mujoco>
"""
X = 0.25


def _soleus_like(**overrides):
    """Physical sizes that make the normalised muscle exactly the soleus preset."""
    options = dict(name="sol", tendon="t", fiber="soleus", max_force_N=30.0, optimal_length_m=0.7 * X,
                   tendon_slack_length_m=0.3 * X, tendon_strain=1 / 3, activation=None)
    options.update(overrides)
    spec = mujoco.MjSpec.from_string(SPATIAL)
    return spec, attach_muscle(spec, **options)


def _locked_run(m, seconds, excitation=None):
    d = mujoco.MjData(m)
    mu = hill_mj.muscles(m)[0]
    out = []
    with hill_mj.installed():
        for _ in range(int(round(seconds / m.opt.timestep))):
            d.qpos[:] = 0.0
            d.qvel[:] = 0.0
            if excitation is not None:
                d.ctrl[mu.actuator] = excitation(d.time)
            mujoco.mj_step(m, d)
            mujoco.mj_forward(m, d)
            out.append((d.time, mu.force_N(d), mu.activation_level(d)))
    return np.array(out)


def test_attached_spatial_muscle_reproduces_the_slider_isometric_rise():
    spec, att = _soleus_like(implicit=False)  # the slider rig's explicit update (RK4)
    p = hill_mj.HillParams.soleus()
    for field in ("P0_mN_mm2", "a_mN_mm2", "b_L0_s", "alpha_mN_mm2_per_L0", "Lse0_L0", "k_mW_g"):
        assert getattr(att.params, field) == pytest.approx(getattr(p, field), rel=1e-12), field
    assert att.length_scale_m == pytest.approx(X, rel=1e-12)
    run = _locked_run(spec.compile(), 0.5)
    t, force_N = run[:, 0], run[:, 1]
    expected_N = hill.isometric_force(p, t) * att.force_scale_N
    assert np.max(np.abs(force_N - expected_N)) < 1e-5 * att.max_force_N
    assert force_N[-1] == pytest.approx(float(hill.isometric_force(p, 0.5)) * 30.0 / 227.6, rel=1e-6)


def test_physical_accessors_and_mass():
    spec, att = _soleus_like()
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    mu = hill_mj.muscle(m, "sol")
    assert mu.length_m(d) == pytest.approx(X, rel=1e-12) and mu.length(d) == pytest.approx(1.0, rel=1e-12)
    assert mu.ce_length_m(d) == pytest.approx(0.7 * X, rel=1e-12)
    area_m2 = 30.0 / 227.6e3  # F0 / P0 in N per N/m²... 227.6 mN/mm² = 227.6 kPa
    assert att.mass_kg == pytest.approx(1060 * area_m2 * 0.7 * X, rel=1e-12)


def test_zero_activation_gives_no_active_force_and_excitation_raises_it_with_its_time_constants():
    act = hill_mj.Activation(0.02, 0.08)
    spec, att = _soleus_like(activation=act)
    m = spec.compile()
    resting = _locked_run(m, 0.2, excitation=lambda t: 0.0)
    assert np.all(resting[:, 1] == 0.0) and np.all(resting[:, 2] == 0.0)
    stepped = _locked_run(m, 0.3, excitation=lambda t: 1.0 if t < 0.2 else 0.0)
    # MuJoCo's (Millard 2013) dynamics, integrated here independently: dA/dt = (u - A)/tau(u, A).
    A, dt, expected = 0.0, 1e-5, []
    for k in range(1, int(round(0.3 / dt)) + 1):
        u = 1.0 if (k - 1) * dt < 0.2 else 0.0
        tau = act.tau_act_s * (0.5 + 1.5 * A) if u > A else act.tau_deact_s / (0.5 + 1.5 * A)
        A += dt * (u - A) / tau
        expected.append(A)
    expected = np.array(expected)[np.round(stepped[:, 0] / dt).astype(int) - 1]
    assert np.max(np.abs(stepped[:, 2] - expected)) < 0.02  # RK4 at 1 ms vs a fine Euler reference
    assert stepped[int(0.2 / 0.001) - 1, 2] > 0.99  # activated
    assert stepped[-1, 2] < 0.3  # and relaxing with the slower deactivation
    assert np.all(np.diff(stepped[: int(0.2 / 0.001), 1]) >= -1e-12)  # force rises while excited


def test_full_activation_reproduces_maximal_activation_exactly():
    spec_a, _ = _soleus_like(activation=hill_mj.Activation(1e-9, 1e-9))
    spec_m, _ = _soleus_like()
    m_a, m_m = spec_a.compile(), spec_m.compile()
    d = mujoco.MjData(m_a)
    mu = hill_mj.muscle(m_a, "sol")
    d.act[mu.activation_adr] = 1.0
    d.ctrl[mu.actuator] = 1.0  # fully excited: the activation stays 1 over the step
    d.qpos[:] = 0.01
    d2 = mujoco.MjData(m_m)
    d2.qpos[:] = 0.01
    with hill_mj.installed():
        mujoco.mj_forward(m_a, d)
        mujoco.mj_forward(m_m, d2)
    np.testing.assert_array_equal(d.act_dot[1:], d2.act_dot)  # [H, s] rates, bit for bit
    np.testing.assert_array_equal(d.actuator_force, d2.actuator_force)


def test_activation_dynamics_are_mujocos_own(engine):
    # dA/dt is MuJoCo's muscle activation (mju_muscleDynamics, Millard 2013), to the bit, for
    # excitations and activations inside and outside [0, 1].
    act = hill_mj.Activation(0.015, 0.06)
    spec, _ = _soleus_like(activation=act, activation_update="euler")
    m = spec.compile()
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "sol")
    rng = np.random.default_rng(1)
    with hill_mj.installed(engine):
        for u, a in rng.uniform(-0.2, 1.2, (50, 2)):
            d.ctrl[mu.actuator], d.act[mu.activation_adr] = u, a
            mujoco.mj_forward(m, d)
            expected = mujoco.mju_muscleDynamics(u, a, np.array([act.tau_act_s, act.tau_deact_s, 0.0]))
            assert d.act_dot[mu.activation_adr] == expected


def test_force_length_relation_scales_the_capacity():
    spec, _ = _soleus_like(force_length=True, implicit=False)  # the velocity law itself
    m = spec.compile()
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "sol")
    p = mu.params
    # A CE 20 % longer than optimal: capacity exp(-0.2²/0.45); a slack SE (P = 0) shortens it at that
    # fraction of Vmax.
    d.act[mu.ce_adr] = -0.2 * mu.optimal_length_L0
    d.qpos[:] = -0.5  # make the SE slack
    with hill_mj.installed():
        mujoco.mj_forward(m, d)
    assert mu.force(d) == 0.0
    assert mu.ce_velocity(d) == pytest.approx(p.Vmax_L0_s * math.exp(-0.04 / 0.45), rel=1e-12)


BAD = [
    (dict(max_force_N=-3.0), ParameterError, r"attach_muscle\('sol'\): max_force_N = -3.0 N is not allowed"),
    (dict(pcsa_mm2=10.0), ParameterError, r"give exactly one of max_force_N and pcsa_mm2"),
    (dict(optimal_length_m=0.0), ParameterError, r"optimal_length_m = 0.0 m is not allowed"),
    (dict(tendon="nope"), ModelError, r"tendon 'nope' not in the model; its tendons are: 't'"),
    (dict(tendon_strain=3.0), ParameterError, r"the tendon would stretch by .* at least the whole fibre length"),
    (dict(tendon_strain=0.04, se_stiffness_N_m=1e4), ParameterError, r"give at most one of tendon_strain and se_stiffness_N_m"),
    (dict(fiber="gastroc"), ParameterError, r"unknown fiber preset 'gastroc'"),
    (dict(activation="slow"), ParameterError, r"activation = 'slow': use 'fiber', an Activation, 'excitation' or None"),
]


@pytest.mark.parametrize("overrides, error, match", BAD)
def test_bad_inputs_name_the_muscle_and_the_field(overrides, error, match):
    with pytest.raises(error, match=match):
        _soleus_like(**overrides)


def test_pcsa_gives_the_fibres_force():
    _, att = _soleus_like(max_force_N=None, pcsa_mm2=100.0)
    assert att.max_force_N == pytest.approx(100.0 * 227.6e-3, rel=1e-12)


# --- the optional lengthening (eccentric) branch -----------------------------------------------------


def _eccentric_rig(activation=None, F=1.8):
    from conftest import slider_spec

    spec = slider_spec(1, "RK4")
    hill_mj.add_muscle(spec, hill_mj.HillParams.soleus(), name="m", tendon="mtu0", eccentric_force_ratio=F,
                       activation=activation)
    m = spec.compile()
    return m, mujoco.MjData(m), hill_mj.muscle(m, "m")


def _branch(p, F, P):
    """Closed form of the lengthening branch at full activation, L0/s (negative: lengthening)."""
    v_e = p.b_L0_s * (F - 1.0) * p.P0_mN_mm2 / (p.a_mN_mm2 + p.P0_mN_mm2)
    return v_e * (p.P0_mN_mm2 - P) / (F * p.P0_mN_mm2 - P)


def test_lengthening_branch_meets_hills_hyperbola_with_the_same_slope():
    m, d, mu = _eccentric_rig()
    p = mu.params
    rates = {}
    for P in (0.999 * p.P0_mN_mm2, p.P0_mN_mm2, 1.001 * p.P0_mN_mm2, 1.5 * p.P0_mN_mm2):
        d.act[mu.ce_adr] = P / p.alpha_mN_mm2_per_L0  # SE stretch P / alpha with the MTU at L0
        with hill_mj.installed():
            mujoco.mj_forward(m, d)
        rates[P / p.P0_mN_mm2] = mu.ce_velocity(d)
    assert rates[1.0] == 0.0
    assert rates[0.999] == pytest.approx(float(hill.ce_velocity(p, 0.999 * p.P0_mN_mm2)), rel=1e-12)
    assert rates[1.001] == pytest.approx(_branch(p, 1.8, 1.001 * p.P0_mN_mm2), rel=1e-12)
    assert rates[1.001] == pytest.approx(-rates[0.999], rel=2e-3)  # the same slope on both sides
    assert rates[1.5] == pytest.approx(_branch(p, 1.8, 1.5 * p.P0_mN_mm2), rel=1e-12)


@pytest.mark.parametrize("speed_L0_s", [0.05, 0.2])
def test_steady_lengthening_force_is_the_branchs(speed_L0_s):
    # Stretched at a constant speed r, the force settles where the branch's velocity is -r:
    # P = P0 (v_e + r F) / (v_e + r), between P0 and the plateau F P0.
    m, d, mu = _eccentric_rig()
    p = mu.params
    v_e = p.b_L0_s * 0.8 * p.P0_mN_mm2 / (p.a_mN_mm2 + p.P0_mN_mm2)
    expected = p.P0_mN_mm2 * (v_e + speed_L0_s * 1.8) / (v_e + speed_L0_s)
    d.act[mu.ce_adr] = p.P0_mN_mm2 / p.alpha_mN_mm2_per_L0  # start isometric at P0
    with hill_mj.installed():
        for _ in range(4000):  # 17 of the slowest (0.05 L0/s) approach's time constants, 0.23 s
            d.qpos[0], d.qvel[0] = 1.0 + speed_L0_s * d.time, speed_L0_s
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
    assert p.P0_mN_mm2 < mu.force(d) < 1.8 * p.P0_mN_mm2
    assert mu.force(d) == pytest.approx(expected, rel=1e-6)


def test_a_relaxed_muscle_being_stretched_yields_smoothly():
    # No activation: the CE follows the MTU and its SE relaxes (YIELD_TIME_S), with no chatter.
    m, d, mu = _eccentric_rig(activation=hill_mj.Activation(0.01, 0.04))
    p = mu.params
    speed = 3.0 * p.Vmax_L0_s
    forces = []
    with hill_mj.installed():
        for _ in range(100):
            d.qpos[0], d.qvel[0] = 1.0 + speed * d.time, speed
            mujoco.mj_step(m, d)
            forces.append(mu.force(d))
    forces = np.array(forces)
    # The first step stretches the SE by at most speed × dt; from then on the force only falls,
    # with the time constant YIELD_TIME_S (5 ms): no chatter.
    assert forces[0] <= p.alpha_mN_mm2_per_L0 * speed * m.opt.timestep
    assert np.all(np.diff(forces) < 0)
    assert forces[25] < 0.01 * p.P0_mN_mm2 and forces[-1] < 1e-6 * p.P0_mN_mm2
    assert mu.heat(d) == 0.0  # a relaxed muscle being stretched neither produces nor absorbs heat


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 5e-3, 2e-2])
def test_the_exact_activation_update_solves_mujocos_activation_ode(engine, dt):
    # activation_update="exact": MuJoCo's Euler step of A is replaced by the ODE's solution over the
    # step (excitation held), checked against scipy's DOP853 on mju_muscleDynamics itself.
    from scipy.integrate import solve_ivp

    act = hill_mj.Activation(0.01, 0.04)
    spec, _ = _soleus_like(activation=act)  # implicit, so the exact update is the default
    spec.option.timestep = dt
    m = spec.compile()
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "sol")
    assert mu.activation_update == "exact"
    prm = np.array([act.tau_act_s, act.tau_deact_s, 0.0])
    with hill_mj.installed(engine):
        for u, a in [(1.0, 0.0), (0.3, 0.0), (0.7, 0.5), (0.0, 1.0), (0.2, 0.9), (0.5, 0.5)]:
            d.ctrl[mu.actuator], d.act[mu.activation_adr] = u, a
            mujoco.mj_forward(m, d)
            after = a + dt * d.act_dot[mu.activation_adr]
            ref = solve_ivp(lambda t, y: [mujoco.mju_muscleDynamics(u, y[0], prm)], (0.0, dt), [a], method="DOP853",
                            rtol=1e-12, atol=1e-14).y[0, -1]
            assert after == pytest.approx(ref, abs=1e-10)
            assert min(a, u) - 1e-15 <= after <= max(a, u) + 1e-15  # never overshoots the excitation


def test_activation_smoothing_is_mujocos_own(engine):
    # MuJoCo's tausmooth (Activation.smoothing_width, MuJoCo's curves): dA/dt equals
    # mju_muscleDynamics with the same smoothing width, to the bit, inside and outside [0, 1].
    act = hill_mj.Activation(0.015, 0.06, 0.2)
    spec = mujoco.MjSpec.from_string(SPATIAL)
    attach_muscle(spec, name="sol", tendon="t", fiber="soleus", max_force_N=30.0, optimal_length_m=0.7 * X,
                  tendon_slack_length_m=0.3 * X, activation=act, curves="mujoco", activation_update="euler")
    m = spec.compile()
    d = mujoco.MjData(m)
    mu = hill_mj.muscle(m, "sol")
    assert mu.activation == act
    rng = np.random.default_rng(2)
    smooth = 0
    with hill_mj.installed(engine):
        for u, a in rng.uniform(-0.2, 1.2, (60, 2)):
            d.ctrl[mu.actuator], d.act[mu.activation_adr] = u, a
            mujoco.mj_forward(m, d)
            prm = np.array([act.tau_act_s, act.tau_deact_s, act.smoothing_width])
            assert d.act_dot[mu.activation_adr] == mujoco.mju_muscleDynamics(u, a, prm)
            smooth += abs(min(max(u, 0), 1) - a) < act.smoothing_width / 2  # where the smoothing acts
    assert smooth > 5
    with pytest.raises(ParameterError, match="smoothing_width = 0.2 needs curves='mujoco'"):
        attach_muscle(mujoco.MjSpec.from_string(SPATIAL), name="h", tendon="t", fiber="soleus", max_force_N=30.0,
                      optimal_length_m=0.7 * X, tendon_slack_length_m=0.3 * X, activation=act)


def test_a_tendon_too_stiff_to_resolve_is_refused_by_name():
    # An SE whose stretch at F0 is below MIN_SE_STRETCH_FRACTION of the tendon length has a force
    # that rounding decides: refused, naming the slack length and what to change.
    from hill_mj.limbs.attach import MIN_SE_STRETCH_FRACTION

    spec = mujoco.MjSpec.from_string(SPATIAL)
    with pytest.raises(hill_mj.ParameterError, match=r"tendon would stretch by only .*below MIN_SE_STRETCH_FRACTION.*"
                                                      r"tendon_slack_length_m"):
        hill_mj.attach_muscle(spec, name="m", tendon="t", max_force_N=100.0, optimal_length_m=0.05,
                              tendon_slack_length_m=1e-12, tendon_strain=1e-3)
    assert 1e-3 * 1e-12 / X < MIN_SE_STRETCH_FRACTION
    # a slack length of 1e-6 m at the same strain (a stretch of 4e-12 x the tendon length) is accepted
    hill_mj.attach_muscle(spec, name="m", tendon="t", max_force_N=100.0, optimal_length_m=0.05,
                          tendon_slack_length_m=1e-6, tendon_strain=1e-3)
