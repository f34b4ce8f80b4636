"""The elbow example (models/elbow.xml, experiments/elbow.py): isometric, isotonic and alternating runs
with physically sensible forces and motion, plots, and a rerun recording with the arm in 3D."""

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from rerun.chunk import RrdReader

import hill_mj
from hill_mj.models import elbow

ROOT = Path(__file__).resolve().parents[1]


def _experiment():
    spec = importlib.util.spec_from_file_location("elbow_experiment", ROOT / "experiments" / "elbow.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("elbow")
    return out, _experiment().main(out, quick=True)


def test_files_are_written_and_the_recording_verifies(run):
    out, _ = run
    assert sorted(p.name for p in out.iterdir()) == [
        "elbow.rrd", "elbow_alternate.png", "elbow_isometric.png", "elbow_isotonic.png"]
    result = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(out / "elbow.rrd")],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_recording_holds_the_arm_in_3d_and_the_muscle_series(run):
    out, _ = run
    entities = {chunk.entity_path for chunk in RrdReader(str(out / "elbow.rrd")).stream()}
    for experiment in ("isometric", "isotonic", "alternate"):
        root = f"/elbow/{experiment}"
        assert {f"{root}/world/forearm", f"{root}/world/forearm/forearm", f"{root}/world/hand/load",
                f"{root}/world/tendons/flexor", f"{root}/world/tendons/extensor",
                f"{root}/flexor/force_N", f"{root}/extensor/activation", f"{root}/joint/angle"} <= entities


def test_isometric_holds_the_joint_and_reaches_the_flexors_maximal_force(run):
    r = run[1]["isometric"]
    assert np.max(np.abs(r["angle_deg"])) < 1e-9
    peak = r["flexor"]["force_N"].max()
    # F0 = 800 N at the optimal fibre length; the tendon's 4 % stretch shortens the fibres a little,
    # which the force-length relation charges for.
    assert 0.95 * 800.0 < peak <= 800.0
    assert np.max(np.abs(r["extensor"]["force_N"])) < 1e-6  # N: never excited, hardly stretched
    assert r["flexor"]["activation"][-1] < 0.5 * r["flexor"]["activation"].max()  # relaxing at the end
    assert np.all(np.diff(r["flexor"]["heat_J"]) >= 0) and r["flexor"]["heat_J"][-1] > 0


def test_isotonic_lift_is_released_once_the_flexor_beats_the_load_and_then_rises(run):
    r = run[1]["isotonic"]
    t, angle = r["time_s"], r["angle_deg"]
    release = r["release_s"]
    assert release is not None and 0.0 < release < t[-1]
    held = t < release
    # The support resets the pose every step; within a step the arm sags by under a millidegree.
    np.testing.assert_allclose(angle[held], -30.0, atol=1e-3)
    after = (t > release + 0.02) & (angle < 55.0)  # before the joint limit at 60 degrees
    assert np.all(np.diff(angle[after]) > 0) and angle[-1] > 0.0
    assert np.all(r["flexor"]["ce_velocity_m_s"][after] > 0)  # the flexor's fibres shorten as it lifts


def test_alternate_flexes_and_extends(run):
    r = run[1]["alternate"]
    assert r["angle_deg"].max() > 30.0 and r["angle_deg"].min() < -30.0
    for muscle in elbow.MUSCLES:
        assert np.all(np.isfinite(r[muscle]["force_N"])) and r[muscle]["force_N"].max() > 100.0
        assert np.all(r[muscle]["force_N"] >= 0.0)  # tension only


def test_relax_puts_muscles_at_rest_in_a_new_pose():
    m = elbow.compile_model()
    d = mujoco.MjData(m)
    d.qpos[0] = math.radians(-40.0)
    d.act[:] = 0.3
    hill_mj.relax(m, d)
    mujoco.mj_forward(m, d)
    for mu in hill_mj.muscles(m):
        assert mu.force_N(d) == pytest.approx(0.0, abs=1e-9)  # SE just taut
        assert mu.activation_level(d) == 0.0 and mu.heat(d) == 0.3  # heat left alone
    with pytest.raises(hill_mj.ModelError, match=r"relax: no Hill muscle 'biceps' in the model"):
        hill_mj.relax(m, d, ["biceps"])


def test_load_must_be_physical():
    with pytest.raises(ValueError, match=r"load_kg = -1.0 kg: must be >= 0"):
        elbow.spec(load_kg=-1.0)
