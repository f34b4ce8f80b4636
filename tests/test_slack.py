"""Muscles slack at a pose: attached slack and then stretched as if attached taut; the slack state of
hill_mj.equilibrate against OpenSim 4.6's (marked `opensim`); from_osim on a model whose muscle is slack
at its default pose."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.limbs.attach import attach_muscle
from hill_mj.physics.curves import MILLARD_FL_MIN_ACTIVE
from hill_mj.engine.equilibrium import equilibrate
from hill_mj.limbs.osim import from_osim
from hill_mj.physics.pennation import PENNATION_COT_MAX

F0_N, L_OPT_M, SLACK_M = 1000.0, 0.1, 0.2
#: MTU lengths, m: slack (shorter than the slack length), nearly slack (a taut tendon beside a fibre
#: shorter than any the curves hold up) and taut.
LENGTHS_M = (0.15, 0.199, 0.2003, 0.205, 0.24, 0.28, 0.31)
ACTIVATIONS = (0.0, 0.3, 1.0)
#: Each curve family, as attach_muscle takes it (pennated where the family has the slot).
FAMILIES = {
    "hill": dict(curves="hill", force_length=True),
    "mujoco": dict(curves="mujoco"),
    "degroote2016": dict(curves="degroote2016", tendon_curve="degroote2016", pennation_angle_rad=0.3),
    "thelen2003": dict(curves="thelen2003", tendon_curve="thelen2003", pennation_angle_rad=0.3),
    "millard2012": dict(curves="millard2012", tendon_curve="millard2012", pennation_angle_rad=0.3),
}
#: Equal physics normalised by different lengths: the equilibria agree to the solver's tolerance.
EQUILIBRIUM_TOL_F0 = 1e-9
#: The same run from the same state, normalised by different lengths, MuJoCo steps of 1 ms.
RUN_TOL_F0 = 1e-7


def slider(length_m: float, timestep_s: float = 1e-3) -> mujoco.MjSpec:
    """One slide joint whose qpos is the length of fixed tendon ``t``, m, ``length_m`` at the initial pose."""
    spec = mujoco.MjSpec()
    spec.option.timestep, spec.option.gravity = timestep_s, [0.0, 0.0, 0.0]
    body = spec.worldbody.add_body(name="b")
    body.add_joint(name="q", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0], armature=1e9, ref=length_m)
    body.add_geom(size=[0.01, 0.0, 0.0], mass=0.001)
    spec.add_tendon(name="t").wrap_joint("q", 1.0)
    return spec


def attached(family: str, pose_m: float):
    spec = slider(pose_m)
    attach_muscle(spec, name="m", tendon="t", max_force_N=F0_N, optimal_length_m=L_OPT_M,
                  tendon_slack_length_m=SLACK_M, **FAMILIES[family])
    m = spec.compile()
    return m, mujoco.MjData(m), hill_mj.muscle(m, "m")


def state_force_N(mu, d) -> float:
    """The tendon force of ``d``'s state, N (the force slot of a nonlinear tendon, else the linear SE's
    stress at its length; after mj_fwdPosition), not MuJoCo's force one backward-Euler step ahead."""
    if mu.force_adr >= 0:
        return float(d.act[mu.force_adr]) * mu.force_scale_N
    return mu.tendon_stress(mu.se_length(d) - mu.params.Lse0_L0) * mu.force_scale_N


def equilibrium(m, d, mu, length_m: float, activation: float) -> tuple[float, float]:
    """(tendon force, N; fibre length along the tendon, m) of the equilibrium at ``length_m``."""
    d.qpos[0], d.qvel[0] = length_m, 0.0
    d.ctrl[mu.actuator] = activation
    equilibrate(m, d, mu.name, activation=activation)
    mujoco.mj_fwdPosition(m, d)
    return state_force_N(mu, d), mu.ce_length_m(d)


@pytest.mark.parametrize("family", FAMILIES)
def test_a_muscle_attached_slack_is_the_one_attached_taut_at_every_length(family):
    slack, taut = attached(family, 0.15), attached(family, 0.30)
    assert slack[2].length_scale_m == pytest.approx(SLACK_M + L_OPT_M * math.cos(FAMILIES[family].get(
        "pennation_angle_rad", 0.0)))  # normalised by its nominal length, not the slack pose
    mujoco.mj_fwdPosition(slack[0], slack[1])
    assert state_force_N(slack[2], slack[1]) == 0.0  # reset: the slack state
    seen = []
    for L in LENGTHS_M:
        for a in ACTIVATIONS:
            (f_s, l_s), (f_t, l_t) = equilibrium(*slack, L, a), equilibrium(*taut, L, a)
            assert f_s == pytest.approx(f_t, abs=EQUILIBRIUM_TOL_F0 * F0_N), (L, a)
            assert l_s == pytest.approx(l_t, abs=1e-9 * L_OPT_M), (L, a)
            seen.append(f_s)
            if L <= SLACK_M:
                assert f_s == 0.0
    assert max(seen) > 0.5 * F0_N  # taut lengths were reached


@pytest.mark.parametrize("family", FAMILIES)
def test_a_muscle_attached_slack_then_stretched_runs_as_the_one_attached_taut(family):
    """From its reset (the slack state at 0.15 m), excited at 0.5, the MTU lengthened to 0.30 m in 0.4 s
    and held: the same forces as the muscle attached at 0.30 m started in the same (slack) state."""
    runs = []
    for pose in (0.15, 0.30):
        m, d, mu = attached(family, pose)
        d.qpos[0] = 0.15
        if mu.activation_adr >= 0:
            d.act[mu.activation_adr] = 0.5
        d.ctrl[mu.actuator] = 0.5
        equilibrate(m, d, "m")
        forces = []
        with hill_mj.installed():
            for k in range(800):
                t = k * m.opt.timestep
                d.qpos[0] = 0.15 + 0.15 * min(t / 0.4, 1.0)
                d.qvel[0] = 0.15 / 0.4 if t < 0.4 else 0.0
                mujoco.mj_step(m, d)
                forces.append(mu.force_N(d))
        runs.append(np.array(forces))
    assert np.all(np.isfinite(runs[0]))
    assert np.max(np.abs(runs[0] - runs[1])) <= RUN_TOL_F0 * F0_N
    assert runs[0][0] == 0.0 and runs[0][-1] > 0.3 * F0_N  # slack at first, then pulling


def test_the_slack_state_has_the_fibre_at_its_shortest_whatever_the_activation():
    from hill_mj.physics.pennation import PENNATION_COT_MAX, fibre_width

    m, d, mu = attached("thelen2003", 0.30)
    h_m = fibre_width(L_OPT_M, 0.3)  # the fibre's width, m
    for a in ACTIVATIONS:
        force, along_m = equilibrium(m, d, mu, 0.15, a)
        assert force == 0.0
        assert along_m == pytest.approx(h_m * PENNATION_COT_MAX, rel=1e-12)
        assert mu.fibre_length_m(d) == pytest.approx(h_m / math.sin(math.acos(0.1)), rel=1e-12)


OSIM = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><Model name="m">
<BodySet name="bodyset"><objects><Body name="b"><mass>1</mass><mass_center>0 0 0</mass_center>
<inertia>1 1 1 0 0 0</inertia></Body></objects></BodySet>
<JointSet name="jointset"><objects><SliderJoint name="j"><socket_parent_frame>/ground</socket_parent_frame>
<socket_child_frame>/bodyset/b</socket_child_frame><coordinates><Coordinate name="x"><default_value>0.15</default_value>
<range>0.1 0.4</range></Coordinate></coordinates></SliderJoint></objects></JointSet>
<ForceSet name="forceset"><objects>{muscles}</objects><groups /></ForceSet></Model></OpenSimDocument>"""
PATH = """<GeometryPath name="geometrypath"><PathPointSet><objects><PathPoint name="p1">
<socket_parent_frame>/ground</socket_parent_frame><location>0 0 0</location></PathPoint><PathPoint name="p2">
<socket_parent_frame>/bodyset/b</socket_parent_frame><location>0 0 0</location></PathPoint></objects></PathPointSet>
</GeometryPath>"""


def osim_muscle(cls: str, name: str, pennation_rad: float) -> str:
    return (f'<{cls} name="{name}">{PATH}<max_isometric_force>{F0_N}</max_isometric_force>'
            f'<optimal_fiber_length>{L_OPT_M}</optimal_fiber_length><tendon_slack_length>{SLACK_M}'
            f'</tendon_slack_length><pennation_angle_at_optimal>{pennation_rad}</pennation_angle_at_optimal></{cls}>')


def test_from_osim_puts_on_a_muscle_slack_at_its_default_pose(tmp_path):
    """Its default pose (0.15 m) is shorter than its slack length (0.2 m): put on, slack at reset, and
    at taut lengths the same as the muscle read onto a taut pose."""
    path = tmp_path / "slack.osim"
    path.write_text(OSIM.format(muscles=osim_muscle("Thelen2003Muscle", "th", 0.2)))
    models = []
    for pose in (0.15, 0.30):
        spec = slider(pose)
        spec.tendon("t").name = "th"
        result = from_osim(path, spec)  # no skip_unmatched: nothing is refused
        assert [mm.name for mm in result.mapped] == ["th"] and not result.skipped
        m = spec.compile()
        models.append((m, mujoco.MjData(m), hill_mj.muscle(m, "th")))
    m, d, mu = models[0]
    mujoco.mj_fwdPosition(m, d)
    assert state_force_N(mu, d) == 0.0
    for L in LENGTHS_M:
        for a in ACTIVATIONS:
            (f_s, _), (f_t, _) = (equilibrium_named(*mod, L, a) for mod in models)
            assert f_s == pytest.approx(f_t, abs=EQUILIBRIUM_TOL_F0 * F0_N), (L, a)


equilibrium_named = equilibrium


@pytest.fixture(scope="module")
def osim():
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("error")  # "at its minimum fiber length" warnings are what is tested
    return osim


#: MTU lengths of the OpenSim comparison, m: slack, and nearly slack where OpenSim's fibre stops at its minimum.
OSIM_LENGTHS_M = (0.15, 0.1995, 0.2005, 0.201, 0.203, 0.21, 0.25)


def opensim_equilibrium(osim, path, length_m: float, activation: float):
    """OpenSim's (tendon force, N; fibre length, m; fibre velocity, m/s) at ``length_m``, or None where
    equilibrateMuscles throws."""
    model = osim.Model(str(path))
    state = model.initSystem()
    model.getCoordinateSet().get("x").setValue(state, length_m)
    muscle = model.getMuscles().get(0)
    muscle.setActivation(state, activation)
    try:
        model.equilibrateMuscles(state)
    except Exception:  # OpenSim raises its own types through SWIG
        return None
    model.realizeDynamics(state)
    return muscle.getTendonForce(state), muscle.getFiberLength(state), muscle.getFiberVelocity(state)


@pytest.mark.opensim
@pytest.mark.parametrize("pennation_rad", [0.0, 0.3])
def test_equilibrium_at_slack_and_near_slack_poses_is_opensims_thelen(osim, tmp_path, pennation_rad):
    """Thelen2003Muscle: its fibre stops at its minimum length, h / sin(acos(0.1)) (0 unpennated); slack,
    the tendon carries 0; a little longer, what the tendon's stretch beside that fibre gives (measured
    here: the same forces to 1e-6 F0 and fibre lengths to 1e-7 L_opt, except where OpenSim's state is
    no equilibrium, below)."""
    path = tmp_path / "th.osim"
    path.write_text(OSIM.format(muscles=osim_muscle("Thelen2003Muscle", "th", pennation_rad)))
    spec = slider(0.15)
    spec.tendon("t").name = "th"
    from_osim(path, spec)
    m = spec.compile()
    mine = (m, mujoco.MjData(m), hill_mj.muscle(m, "th"))
    for L in OSIM_LENGTHS_M:
        for a in (0.01, 0.5, 1.0):  # 0.01: Thelen's minimum activation
            theirs = opensim_equilibrium(osim, path, L, a)
            assert theirs is not None, (L, a)
            force, _ = equilibrium_named(*mine, L, a)
            if abs(theirs[2]) > 1e-4 * L_OPT_M * 10.0:  # 1e-4 of its vmax (10 L_opt/s): not still
                # No equilibrium there: OpenSim's Newton stopped at the fibre's lower bound (length 0) with
                # the fibre lengthening (its weakly active fibre pulls 1.1 N, the tendon beside it 6-15 N).
                # hill_mj gives the static balance, its fibre a little longer and still.
                assert (pennation_rad, a, theirs[1]) == (0.0, 0.01, 0.0) and theirs[2] > 0.0, (L, a)
                with hill_mj.installed():
                    mujoco.mj_forward(*mine[:2])
                assert mine[2].ce_velocity(mine[1]) == pytest.approx(0.0, abs=1e-9)
                assert 0.0 < force < theirs[0]
                continue
            assert force == pytest.approx(theirs[0], abs=1e-6 * F0_N), (L, a)
            assert mine[2].fibre_length_m(mine[1]) == pytest.approx(theirs[1], abs=1e-7 * L_OPT_M), (L, a)
            if L <= SLACK_M:
                assert force == 0.0 == theirs[0]


@pytest.mark.opensim
@pytest.mark.parametrize("cls", ["Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle"])
def test_at_a_slack_pose_the_other_classes_give_no_force_as_opensim_or_no_state(osim, tmp_path, cls):
    """Millard2012EquilibriumMuscle: tendon force 0, its fibre at its own minimum, and hill_mj's at the same;
    DeGrooteFregly2016Muscle: OpenSim finds no equilibrium (it throws). hill_mj: force 0, the fibre at its
    shortest (the stated convention)."""
    path = tmp_path / "other.osim"
    path.write_text(OSIM.format(muscles=osim_muscle(cls, "mu", 0.3)))
    spec = slider(0.15)
    spec.tendon("t").name = "mu"
    from_osim(path, spec)
    m = spec.compile()
    mine = (m, mujoco.MjData(m), hill_mj.muscle(m, "mu"))
    for L in (0.15, 0.1995):
        for a in (0.0, 0.5, 1.0):
            force, _ = equilibrium_named(*mine, L, a)
            assert force == 0.0
            theirs = opensim_equilibrium(osim, path, L, a)
            if cls == "DeGrooteFregly2016Muscle":
                assert theirs is None, (L, a)
            else:
                # Millard's own shortest fibre on both sides (min_norm_active_fiber_length L_opt here)
                assert theirs[0] == 0.0 and theirs[1] == pytest.approx(mine[2].fibre_length_m(mine[1]), abs=1e-12)


@pytest.mark.parametrize("family", FAMILIES)
def test_an_active_fibre_in_a_slack_mtu_stays_at_its_shortest_and_pulls_nothing(family):
    """MTU held at 0.199 m, shorter than its slack length, fully excited for 0.3 s: before, the fibre
    shortened through its shortest (to negative lengths unpennated) and pulled its tendon taut."""
    m, d, mu = attached(family, 0.30)
    d.qpos[0] = 0.199
    d.ctrl[mu.actuator] = 1.0
    equilibrate(m, d, "m", activation=1.0 if mu.activation_adr >= 0 else None)
    lengths, forces = [], []
    with hill_mj.installed():
        for _ in range(300):
            d.qpos[0], d.qvel[0] = 0.199, 0.0
            mujoco.mj_step(m, d)
            forces.append(mu.force_N(d))
            lengths.append(mu.ce_length_m(d))
    assert max(forces) == 0.0
    h_m = mu.fibre_width_L0 * mu.length_scale_m
    shortest_m = h_m * PENNATION_COT_MAX  # along the tendon: the fibre at the pennation bound
    if family == "millard2012":  # Millard's own shortest fibre, OpenSim's 0.4441 L_opt (longer than that bound here)
        shortest_m = math.sqrt((MILLARD_FL_MIN_ACTIVE * L_OPT_M) ** 2 - h_m**2)
    assert np.allclose(lengths, shortest_m, rtol=0.0, atol=1e-12)
