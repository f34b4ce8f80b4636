"""Length clamps: they hold the length exactly, at every integrator stage, and refuse impossible runs."""

import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj import ClampError, ConstantVelocity, Isometric, LengthTrajectory, Simulation
from hill_mj.models import mtu


@pytest.mark.parametrize("integrator", ["euler", "rk4", "implicitfast"])
def test_clamp_holds_the_length_at_every_call(integrator, record_property):
    """What the muscle sees (the tendon length at each callback, RK4 stages included) is the clamp."""
    p = hill_mj.HillParams.edl()
    sim = Simulation(p, integrator=integrator)
    seen = []
    mujoco.set_mjcb_control(lambda m, d: seen.append((d.time, d.ten_length[0])))
    clamp = ConstantVelocity(0.5 * p.Vmax_L0_s, start_s=0.05)
    sim.run(clamp, 0.2)
    mujoco.set_mjcb_control(None)
    t, L = np.array(seen).T
    # Within a step the clamp moves the end linearly between its samples; at the switch from
    # isometric to shortening that line starts at the step after t = start_s.
    target = clamp.lengths(t)
    deviation = float(np.max(np.abs(L - target)))
    record_property("clamp_max_deviation_L0", deviation)
    assert deviation < 1e-9
    assert sim.trace().meta["clamp_max_deviation_L0"] < 1e-9
    assert len(seen) == 200 * (4 if integrator == "rk4" else 1)


def test_trace_lengths_are_the_clamp():
    p = hill_mj.HillParams.soleus()
    sim = Simulation(p)
    wave = LengthTrajectory(lambda t: 1.0 - 0.05 * np.sin(2 * np.pi * 2.0 * t), "2 Hz sine")
    sim.run(wave, 1.0)
    tr = sim.trace()
    np.testing.assert_allclose(tr.length_L0, wave.lengths(tr.time_s), rtol=0, atol=1e-12)
    # The force follows a physical loop: positive throughout, finite.
    assert np.all(np.isfinite(tr.force_mN_mm2)) and tr.force_mN_mm2[-1] > 0


def test_samples_are_interpolated():
    traj = LengthTrajectory.from_samples([0.0, 1.0, 2.0], [1.0, 0.9, 0.95])
    np.testing.assert_allclose(traj.lengths(np.array([0.5, 1.5, 3.0])), [0.95, 0.925, 0.95])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: ConstantVelocity(math.nan), r"ConstantVelocity.velocity_L0_s = nan: must be a finite number"),
        (lambda: ConstantVelocity(0.1, start_s=-1.0), r"start_s = -1.0 s: must be >= 0"),
        (lambda: Isometric(math.inf), r"Isometric.length_L0 = inf: must be a finite number"),
        (lambda: LengthTrajectory(3.0), r"LengthTrajectory.function = 3.0: must be callable"),
        (lambda: LengthTrajectory.from_samples([0, 1], [1.0]), r"must be 1-D of equal length >= 2"),
        (lambda: LengthTrajectory.from_samples([0, 0], [1.0, 1.0]), r"strictly increasing"),
    ],
)
def test_ill_formed_clamps(make, match):
    with pytest.raises(ClampError, match=match):
        make()


@pytest.mark.parametrize(
    "clamp, match",
    [
        (ConstantVelocity(1.0), r"would take the MTU to L = 0.3 L0 at t = 0.7 s, at or below the SE slack length"),
        (Isometric(0.2), r"would take the MTU to L = 0.2 L0 at t = 0 s"),
        (Isometric(-1.0), r"L = -1 L0"),
        (LengthTrajectory(lambda t: np.where(t > 0.5, np.nan, 1.0)), r"non-finite length nan at t = 0.501 s"),
        (LengthTrajectory(lambda t: 1.0), r"returned shape \(\) for times of shape \(1001,\)"),
    ],
)
def test_impossible_clamps_are_refused_before_the_run(clamp, match):
    sim = Simulation(hill_mj.HillParams.soleus())
    with pytest.raises(ClampError, match=match):
        sim.run(clamp, 1.0)
    assert sim.data.time == 0.0 and sim.trace().time_s.tolist() == [0.0]  # not one step taken


def test_rig_length_is_the_joint_position():
    m = mtu.compile_model(hill_mj.HillParams.soleus())
    d = mujoco.MjData(m)
    d.qpos[0] = 0.8
    mujoco.mj_forward(m, d)
    assert d.ten_length[0] == 0.8 and d.actuator_length[0] == 0.8
