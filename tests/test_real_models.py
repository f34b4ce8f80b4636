"""Conversions of MyoSuite-like models (models/realistic.py: hand, spine, arms; models/leg.xml), each at its
own time step: every muscle converts with the defaults; at zero and at random 0-0.5 excitations the
converted muscles stay at or below 2 F0 without step-to-step chatter; with a nearly rigid tendon
(tendon_strain 0.001) the converted model follows the native joint trajectories within 1 % of each
joint's range. These need an implicit fibre-tendon update (the hand and spine have loops faster than
their steps) and MuJoCo's curves including the passive force (the arms rest on it)."""

import mujoco
import numpy as np
import pytest

from hill_mj.limbs.compare import CONDITIONS, chatter_counts, compare
from hill_mj.limbs.convert import convert_muscles, mujoco_muscles
from hill_mj.physics.curves import MUJOCO_FIBER_DAMPING
from hill_mj.models import leg, realistic

MODELS = {name: realistic.path(name) for name in realistic.MODELS} | {"leg": leg.XML_PATH}
SECONDS = {"hand": 1.0, "spine": 0.5, "arms": 1.0, "leg": 0.5}


def test_the_models_are_what_they_claim():
    for name, path in MODELS.items():
        m = mujoco.MjModel.from_xml_path(str(path))
        table = mujoco_muscles(m)
        assert 20 <= len(table) <= 300, name
        assert 0.001 <= m.opt.timestep <= 0.002 and m.opt.gravity[2] < 0, name
        assert all(mu["tendon"] for mu in table.values()), name
        if name != "leg":  # the walker's root joints are free
            assert np.all(m.jnt_limited), name
    # Other actuators beside the muscles.
    m = mujoco.MjModel.from_xml_path(str(leg.XML_PATH))
    assert m.nu - len(mujoco_muscles(m)) == 3


def test_the_hand_and_spine_have_fibre_tendon_loops_faster_than_their_step():
    from hill_mj.engine.model import loop_rate_per_s, muscles

    for name in ("hand", "spine"):
        spec = mujoco.MjSpec.from_file(str(MODELS[name]))
        conversion = convert_muscles(spec)
        m = spec.compile()
        # loop_rate_per_s is the rate at full activation; MuJoCo's curves relax faster at activation q,
        # alpha vmax / (P0 (2 q + beta)) (FV'(0) = 2 q): at the random runs' excitations, up to 0.5,
        rates = np.array([loop_rate_per_s(mu) for mu in muscles(m)]) * (2.0 + MUJOCO_FIBER_DAMPING) / (1.0 + MUJOCO_FIBER_DAMPING)
        assert np.mean(rates * m.opt.timestep > 1.0) > 0.5, name  # most loops faster than one step
        # ... which the backward-Euler update handles: no time-step problem is reported
        assert all(mu.implicit for mu in muscles(m)) and conversion.time_step_problems == []


def test_the_arms_rest_on_the_passive_force():
    m = mujoco.MjModel.from_xml_path(str(MODELS["arms"]))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    F0 = np.array([mu["max_force_N"] for mu in mujoco_muscles(m).values()])
    passive = -d.actuator_force / F0
    assert np.mean(passive > 0.1) > 0.8  # most muscles pull > 0.1 F0 at zero activation
    for _ in range(int(0.3 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.max(np.abs(d.qpos)) > 0.2  # rad: the passive forces moved the arms


def test_chatter_measure_counts_oscillations_not_ramps():
    t = np.arange(200)
    ramp = np.minimum(t * 0.1, 1.0)[:, None]  # fast but monotonic rise
    zigzag = (0.5 + 0.2 * (-1.0) ** t)[:, None]
    assert chatter_counts(ramp)[0] == 0
    assert chatter_counts(zigzag)[0] == 198


@pytest.fixture(scope="module", params=list(MODELS))
def default_comparison(request):
    name = request.param
    return compare(MODELS[name], seconds=SECONDS[name], repeats=1, timing_steps=50)


@pytest.fixture(scope="module", params=list(MODELS))
def rigid_comparison(request):
    name = request.param
    return compare(MODELS[name], tendon_strain=0.001, seconds=SECONDS[name], repeats=1, timing_steps=50)


def test_every_muscle_converts_with_the_defaults(default_comparison):
    c = default_comparison
    assert c.converted == c.muscles and not c.skipped


@pytest.mark.parametrize("condition", CONDITIONS)
def test_forces_stay_below_two_F0_without_chatter(default_comparison, condition):
    c = default_comparison
    run = c.hill[condition]
    assert run.finite and run.bad_qacc_warnings == 0
    assert run.max_force_F0 <= 2.0, f"{c.name} {condition}: max force {run.max_force_F0:.3g} F0"
    assert run.chatter == 0, f"{c.name} {condition}: {run.chatter} step-to-step force reversals > 0.05 F0"


@pytest.mark.parametrize("condition", CONDITIONS)
def test_a_nearly_rigid_tendon_follows_the_native_joints(rigid_comparison, condition):
    c = rigid_comparison
    assert c.hill[condition].finite
    worst = max(((d / r, n) for n, _, r, d in c.joint_differences(condition) if r), default=(0.0, None))
    assert worst[0] <= 0.01, f"{c.name} {condition}: joint {worst[1]} off by {100 * worst[0]:.3g} % of its range"


def test_the_figure_draws_the_joint_furthest_off_in_both_panels(default_comparison, tmp_path):
    # One set of joints for both panels (so one legend serves both), led by the one the titles' "max
    # joint diff" is about, whichever condition it comes from.
    c = default_comparison
    drawn = c.plotted_joints(4)
    off = {}
    for condition in CONDITIONS:
        for n, kind, r, d in c.joint_differences(condition):
            if kind == "hinge" and r:
                off.setdefault(n, []).append(d / r)
    assert len(drawn) == min(4, sum(kind == "hinge" for _, kind, _, _ in c.joints))
    assert all(max(off[drawn[0][0]]) >= max(v) for v in off.values())
    assert c.plot(tmp_path / "joints.png").stat().st_size > 10_000
