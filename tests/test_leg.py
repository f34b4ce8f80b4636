"""A real model converted: the planar walker's 20 MuJoCo muscles become hill_mj muscles beside its servos,
motor and floor contacts; it steps without NaN, warnings or drift, and composes with another model."""

import io

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.cli import main
from hill_mj.limbs.compare import chatter_counts
from hill_mj.models import elbow, leg


def _excitation(t, n):
    return 0.5 + 0.5 * np.sin(2 * np.pi * (1.5 * t + np.arange(n) / n))


def _run(m, seconds, excite=True):
    d = mujoco.MjData(m)
    ids = [m.actuator(n).id for n in leg.MUSCLES]
    forces, contacts = [], 0
    with hill_mj.installed():
        for _ in range(int(round(seconds / m.opt.timestep))):
            d.ctrl[ids] = _excitation(d.time, len(ids)) if excite else 0.0
            mujoco.mj_step(m, d)
            forces.append(-d.actuator_force[ids])
            contacts += d.ncon > 0
    return d, np.array(forces), contacts


def test_conversion_keeps_every_actuator_in_place():
    native, converted = leg.native_spec().compile(), leg.hill_spec().compile()
    assert converted.nu == native.nu
    assert [converted.actuator(i).name for i in range(converted.nu)] == [native.actuator(i).name for i in range(native.nu)]
    assert [mu.name for mu in hill_mj.muscles(converted)] == list(leg.MUSCLES)
    for name in leg.OTHER_ACTUATORS:
        i = native.actuator(name).id
        for field in ("gainprm", "biasprm", "gear", "ctrlrange", "dyntype"):
            np.testing.assert_array_equal(getattr(converted, f"actuator_{field}")[i], getattr(native, f"actuator_{field}")[i])
    # The maximal forces are the <muscle> forces.
    table = hill_mj.limbs.convert.mujoco_muscles(native)
    for mu in hill_mj.muscles(converted):
        assert mu.params.P0_mN_mm2 * mu.force_scale_N == pytest.approx(table[mu.name]["max_force_N"], rel=1e-12)


def test_excited_walker_moves_with_sensible_forces_and_no_nan():
    m = leg.hill_spec().compile()
    d, forces, contacts = _run(m, 2.0)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.act))
    assert all(w.number == 0 for w in d.warning)
    assert contacts > 0.5 * len(forces)  # feet (and more) on the floor most of the time
    F0 = np.array([mu.params.P0_mN_mm2 * mu.force_scale_N for mu in hill_mj.muscles(m)])
    assert np.all(forces >= 0.0)  # tension only
    assert np.all(forces <= 1.8 * F0 * (1 + 1e-9))  # at most the eccentric plateau
    assert np.all(forces.max(axis=0) > 0.2 * F0)  # every muscle pulls
    joints = [m.joint(n).qposadr[0] for n in ("hip_l", "knee_l", "ankle_l", "hip_r", "knee_r", "ankle_r")]
    assert np.ptp(np.array([d.qpos[j] for j in joints])) > 0.3  # rad: the legs moved


def test_relaxed_walker_comes_to_rest():
    # No excitation: the walker folds onto the floor and stays there. The converted muscles keep
    # MuJoCo's passive force (fpmax), so relaxed muscles stretched by the fold DO pull (up to about
    # 0.9 F0 here; the old "< 0.2 F0, mean < 0.2 % F0" described muscles without a passive element).
    # The right statement is that each relaxed muscle's force follows the native muscle's passive
    # force, run from the same state; they differ by the compliant tendon (4 % strain at F0, so
    # the fibres, and the posture, settle slightly differently) and briefly on impacts.
    m = leg.hill_spec().compile()
    native = leg.native_spec().compile()
    F0 = np.array([mu.params.P0_mN_mm2 * mu.force_scale_N for mu in hill_mj.muscles(m)])
    d, forces, _ = _run(m, 3.0, excite=False)
    dn, native_forces, _ = _run(native, 3.0, excite=False)
    relative, native_relative = forces / F0, native_forces / F0
    assert np.all(np.isfinite(forces)) and np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.act))
    assert all(w.number == 0 for w in d.warning)
    assert np.all(forces >= 0.0)  # tension only
    # The passive force is there, and as large as the native one: the most stretched muscle pulls
    # more than half F0 in both models, within 0.25 F0 of each other.
    assert native_relative.max() > 0.5 and relative.max() > 0.5
    assert abs(relative.max() - native_relative.max()) < 0.25
    difference = np.abs(relative - native_relative)
    assert difference.mean(axis=0).max() < 0.06  # F0, each muscle over the run
    last = int(round(0.5 / m.opt.timestep))
    assert difference[-last:].max() < 0.1  # F0, each muscle over the last 0.5 s, at rest
    # Muscles the native walker never stretches into its passive range stay (nearly) relaxed.
    slack = native_relative.max(axis=0) < 0.005
    assert slack.any() and relative[:, slack].max() < 0.01
    # No chatter: no step-to-step force change reverses sign with both changes above 2 % F0.
    assert chatter_counts(relative, threshold_F0=0.02).max() == 0
    mujoco.mj_energyPos(m, d)
    mujoco.mj_energyVel(m, d)
    assert np.max(np.abs(d.qvel)) < 0.05 and d.energy[1] < 1e-3  # J: at rest


def test_hill_mj_convert_command_on_the_walker(tmp_path):
    out = tmp_path / "walker_hill.xml"
    code = main(["convert", str(leg.XML_PATH), str(out), "--fiber", "soleus"], output=io.StringIO(), errors=io.StringIO())
    assert code == 0
    m = hill_mj.load(out)
    try:
        assert [mu.name for mu in hill_mj.muscles(m)] == list(leg.MUSCLES)
        d = mujoco.MjData(m)
        for _ in range(500):
            d.ctrl[[m.actuator(n).id for n in leg.MUSCLES]] = 0.5
            mujoco.mj_step(m, d)
        assert np.all(np.isfinite(d.qpos)) and hill_mj.muscle(m, "vasti_l").force_N(d) > 0
    finally:
        hill_mj.uninstall()


def test_two_hill_mj_models_in_one_process():
    # The walker and the elbow, stepped alternately, are each what they are stepped alone.
    walker, arm = leg.hill_spec().compile(), elbow.compile_model()

    def stepper(m):
        d = mujoco.MjData(m)
        ids = [mu.actuator for mu in hill_mj.muscles(m)]

        def step():
            d.ctrl[ids] = _excitation(d.time, len(ids))
            mujoco.mj_step(m, d)
            return d.qpos.copy()

        return step

    with hill_mj.installed():
        w, a = stepper(walker), stepper(arm)
        alone_w = np.array([w() for _ in range(300)])
        alone_a = np.array([a() for _ in range(300)])
        w, a = stepper(walker), stepper(arm)
        together = [(w(), a()) for _ in range(300)]
    np.testing.assert_array_equal(alone_w, np.array([x for x, _ in together]))
    np.testing.assert_array_equal(alone_a, np.array([y for _, y in together]))
