"""hill_mj.limbs.osim_check: every muscle of an .osim model against OpenSim on the slider bench. The bench and
the script's refusals need no opensim; the comparisons (marked `opensim`) run on a small two-joint arm
the test writes with the opensim API: Thelen and DeGroote muscles, pennated and not, with via points."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.limbs.osim import OsimMuscle
from hill_mj.limbs.osim_check import ACTIVATIONS, bench_spec

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "check_osim.py"


def _muscle(name: str, slack: float, lopt: float, penn: float) -> OsimMuscle:
    props = {"max_isometric_force": 500.0, "optimal_fiber_length": lopt, "tendon_slack_length": slack,
             "pennation_angle_at_optimal": penn}
    return OsimMuscle(name, "DeGrooteFregly2016Muscle", props, frozenset(props))


def test_the_bench_has_one_slider_per_muscle_whose_tendon_length_is_its_qpos():
    muscles = [_muscle("a", 0.2, 0.1, 0.0), _muscle("b", 0.15, 0.08, 0.3)]
    spec = bench_spec(muscles, timestep_s=2e-4)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert m.opt.timestep == 2e-4 and m.ntendon == 2 and [m.tendon(i).name for i in range(2)] == ["a", "b"]
    # qpos0: the nominal length slack + L_opt cos(pennation), where from_osim sizes the muscle
    np.testing.assert_allclose(d.ten_length, [0.3, 0.15 + 0.08 * math.cos(0.3)], rtol=0, atol=1e-15)
    d.qpos[:] = [0.27, 0.31]
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.ten_length, [0.27, 0.31], rtol=0, atol=1e-15)


def test_the_script_refuses_clearly_without_opensim(tmp_path):
    code = ("import sys, runpy; sys.modules['opensim'] = None; sys.argv = ['check_osim.py', 'm.osim']\n"
            f"runpy.run_path({str(SCRIPT)!r}, run_name='__main__')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == ("check_osim.py: checking a model against OpenSim needs OpenSim's Python package: "
                                   "pip install opensim (or pip install -e \".[opensim]\")")


def test_the_script_documents_its_options():
    done = subprocess.run([sys.executable, str(SCRIPT), "--help"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0
    for option in ("--poses", "--seed", "--forward", "--duration", "--excitation", "--span", "--linear-tendon"):
        assert option in done.stdout


@pytest.mark.parametrize("args, message", [
    (["--poses", "-1", "m.osim"], "--poses = -1 is not allowed: it must be 0 or more"),
    (["missing.osim"], "'missing.osim': no such file"),
    (["--span", "0", "m.osim"], "--span = 0.0 is not allowed: it must be in (0, 1]"),
])
def test_the_script_refuses_bad_arguments_with_one_line(tmp_path, args, message):
    pytest.importorskip("opensim")
    done = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("call, message", [
    (lambda c: c.check_model("m.osim", n_poses=-1), "n_poses = -1 is not allowed"),
    (lambda c: c.check_model("m.osim", n_poses=2.5), "n_poses = 2.5 is not allowed"),
    (lambda c: c.check_model("m.osim", activations=(1.0, 1.5)), r"activations = \(1.0, 1.5\) is not allowed"),
    (lambda c: c.check_model("m.osim", activations=()), r"activations = \(\) is not allowed"),
    (lambda c: c.forward_check("m.osim", excitation=2.0), "excitation = 2.0 is not allowed"),
    (lambda c: c.forward_check("m.osim", span=0.0), "span = 0.0 is not allowed"),
    (lambda c: c.forward_check("m.osim", duration_s=0.003), "duration_s = 0.003 is not allowed: it must be a positive "
                                                           "multiple of RECORD_S"),
    (lambda c: c.forward_check("m.osim", dts_s=(3e-4,)), "dts_s holds 0.0003, not allowed"),
])
def test_bad_arguments_are_refused_naming_them_before_opensim_is_needed(call, message):
    from hill_mj.limbs import osim_check

    with pytest.raises(hill_mj.ModelError, match=message):
        call(osim_check)


# --- against OpenSim ---------------------------------------------------------------------------------------

def two_joint_arm(osim, path: Path) -> Path:
    """An upper arm hanging from a shoulder PinJoint, a forearm on an elbow PinJoint (both coordinates
    with ranges; a third, locked, carrying nothing), and four muscles: Thelen and DeGroote, one of each
    pennated, two crossing both joints over a via point on the upper arm; saved to ``path``."""
    model = osim.Model()
    model.setName("two_joint_arm")
    upper = osim.Body("upper", 2.0, osim.Vec3(0, -0.15, 0), osim.Inertia(0.02))
    fore = osim.Body("fore", 1.5, osim.Vec3(0, -0.12, 0), osim.Inertia(0.015))
    spare = osim.Body("spare", 0.1, osim.Vec3(0), osim.Inertia(1e-3))
    for b in (upper, fore, spare):
        model.addBody(b)
    shoulder = osim.PinJoint("shoulder", model.getGround(), osim.Vec3(0, 1.0, 0), osim.Vec3(0), upper,
                             osim.Vec3(0), osim.Vec3(0))
    elbow = osim.PinJoint("elbow", upper, osim.Vec3(0, -0.3, 0), osim.Vec3(0), fore, osim.Vec3(0), osim.Vec3(0))
    wrist = osim.PinJoint("wrist", fore, osim.Vec3(0, -0.25, 0), osim.Vec3(0), spare, osim.Vec3(0), osim.Vec3(0))
    for joint, (lo, hi, default) in [(shoulder, (-0.6, 0.9, 0.1)), (elbow, (0.0, 1.8, 0.6)), (wrist, (-1, 1, 0.3))]:
        c = joint.updCoordinate()
        c.setRangeMin(lo)
        c.setRangeMax(hi)
        c.set_default_value(default)
        model.addJoint(joint)
    wrist.updCoordinate().set_locked(True)

    def thelen(name, F0, lopt, slack, penn):
        m = osim.Thelen2003Muscle(name, F0, lopt, slack, penn)
        m.set_Af(0.3)
        m.set_FmaxTendonStrain(0.033)
        return m

    def degroote(name, F0, lopt, slack, penn):
        m = osim.DeGrooteFregly2016Muscle()
        m.setName(name)
        m.set_max_isometric_force(F0)
        m.set_optimal_fiber_length(lopt)
        m.set_tendon_slack_length(slack)
        m.set_pennation_angle_at_optimal(penn)
        m.set_tendon_strain_at_one_norm_force(0.04)
        return m

    g = model.getGround()
    for m, points in [
        (thelen("flexor", 700.0, 0.12, 0.226, 0.0),  # shoulder and elbow, over a via point
         [(g, (0.03, 1.05, 0)), (upper, (0.03, -0.10, 0)), (fore, (0.02, -0.05, 0))]),
        (thelen("extensor", 900.0, 0.10, 0.245, 0.25),
         [(g, (-0.03, 1.05, 0)), (upper, (-0.03, -0.12, 0)), (fore, (-0.025, 0.03, 0))]),
        (degroote("brachialis", 1000.0, 0.09, 0.039, 0.0), [(upper, (0.02, -0.18, 0)), (fore, (0.015, -0.04, 0))]),
        (degroote("anconeus", 400.0, 0.05, 0.032, 0.35), [(upper, (-0.02, -0.22, 0)), (fore, (-0.02, 0.02, 0))]),
    ]:
        for i, (body, xyz) in enumerate(points):
            m.addNewPathPoint(f"{m.getName()}_{i}", body, osim.Vec3(*xyz))
        model.addForce(m)
    model.finalizeConnections()
    model.printToXML(str(path))
    return path


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    from hill_mj.limbs.osim_check import import_opensim

    pytest.importorskip("opensim")
    return two_joint_arm(import_opensim(), tmp_path_factory.mktemp("arm") / "two_joint_arm.osim")


#: With each class's own curves and tendon (from_osim's defaults) the equilibria are OpenSim's: the same
#: balance solved on both sides. Measured on the arm: every muscle within 7.7e-9 F0 (6 poses x 4 activations).
SAME_CURVES_F0 = 1e-6


@pytest.mark.opensim
def test_every_muscle_of_the_arm_is_opensims_at_every_pose_and_activation(arm):
    from hill_mj.limbs.osim_check import check_model, format_check

    check = check_model(arm, n_poses=5, seed=1)
    assert [m.name for m in check.muscles] == ["flexor", "extensor", "brachialis", "anconeus"]
    assert [m.family for m in check.muscles] == ["thelen2003", "thelen2003", "degroote2016", "degroote2016"]
    assert len(check.poses) == 6 and check.activations == ACTIVATIONS
    assert all(p["wrist_coord_0"] == 0.3 for p in check.poses)  # the locked coordinate stays at its default
    assert len({p["elbow_coord_0"] for p in check.poses}) == 6
    for m in check.muscles:
        assert m.failed == 0 and m.slack == 0 and not m.misread, m
        assert m.max_gap_F0 < SAME_CURVES_F0, m
    text = format_check(check)
    assert "summary: 4 of 4 muscles mapped" in text and "4 of 4 within 2% F0" in text


@pytest.mark.opensim
def test_the_linear_tendon_is_further_from_opensim_and_said_so(arm):
    """With hill_mj's linear tendon in place of each class's own the same comparison finds the tendons'
    difference (so the test above is no tautology): measured 0.72-3.0 % F0 on the arm (the linear tendon is
    stiffer than either toe below F0), and the report names the tendon where a muscle is beyond 2 % F0."""
    from hill_mj.limbs.osim_check import check_model, format_check

    check = check_model(arm, n_poses=2, seed=1, linear_tendon=True)
    gaps = [m.max_gap_F0 for m in check.muscles]
    assert min(gaps) > 5e-3 and max(gaps) < 0.035, gaps
    worst = max(check.muscles, key=lambda m: m.max_gap_F0)
    assert f"{worst.name} " in format_check(check) and "tendon linear" in format_check(check)


#: Forward runs (excitation 0.5; OpenSim RungeKuttaMerson at 1e-8): isometric over 0.2 s, the same
#: equilibrium held (measured within 6.2e-10 F0); moving over 1 s, hill_mj's backward-Euler step error,
#: first order (measured: 0.14-0.67 % F0 at 1 ms, 0.014-0.067 % at 0.1 ms, 9.9-10.0x).
ISOMETRIC_F0 = 1e-8
MOVING_F0 = {1e-3: 0.01, 1e-4: 0.001}


@pytest.mark.opensim
def test_forward_runs_follow_opensims(arm):
    from hill_mj.limbs.osim_check import forward_check, format_forward

    iso = forward_check(arm, moving=False, duration_s=0.2)
    assert set(iso.gaps) == {"flexor", "extensor", "brachialis", "anconeus"} and not iso.skipped
    for name, g in iso.gaps.items():
        assert max(g.values()) < ISOMETRIC_F0, (name, g)
    moving = forward_check(arm, moving=True, duration_s=1.0)
    assert moving.coordinates == {"shoulder_coord_0": pytest.approx((-0.225, 0.525)),
                                  "elbow_coord_0": pytest.approx((0.45, 1.35))}
    for name, g in moving.gaps.items():
        assert g[1e-3] < MOVING_F0[1e-3] and g[1e-4] < MOVING_F0[1e-4], (name, g)
        assert 9.0 < g[1e-3] / g[1e-4] < 11.0, (name, g)  # first order in dt: the step's error, no model gap
    assert "summary: max |dF|/F0" in format_forward(moving)
