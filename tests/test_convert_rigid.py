"""Converting with ``tendon_strain=0``: rigid tendons with MuJoCo's curves, MuJoCo's own muscle plus heat.

A MuJoCo muscle converted with strain 0 gets ``tendon_curve="rigid"`` (hill_mj.engine.actuator.rigid_stress): its
fibre is where the MTU puts it, and its force is MuJoCo's muscle at that fibre's normalised length and velocity,
without the compliant update's fibre damping (MUJOCO_FIBER_DAMPING). Checked here against MuJoCo itself
(``mju_muscleGain``/``mju_muscleBias`` with the native actuator's lengthrange, acc0, gainprm and biasprm) at random
states, and over whole runs of a converted fixed-base model against the native one, which it follows to rounding in
both engines.
"""

from __future__ import annotations

import io
import math
import warnings

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.cli import main
from hill_mj.limbs.compare import excitation_sequence
from hill_mj.models import realistic
from hill_mj.physics.params import ParameterError

#: Four native muscles on sliders (the slider's qpos is the MTU length, m): MuJoCo's defaults with a lengthrange
#: that leaves no tendon (slack Lmin - r0 L_opt = 0: the conversion's fallback, a rigid tendon of RIGID_SLACK_FRACTION
#: of the initial MTU, so that the fibre spans the MTU, and a length_offset of 1e-3); custom curves (lmin, lmax, vmax,
#: fpmax, fvmax, range); a force from scale / acc0 with fvmax 1 (MuJoCo's flat lengthening curve); MuJoCo's defaults
#: again, with a negative slack (-0.05 m) and the initial pose long (x = 1.23): a tendon of half its shortest MTU
#: (0.1 m) would leave its fibre no length below x = 0.45, and one of half the initial pose's (0.18 m) none from
#: x = 0.69 down to lmin = 0.5, where MuJoCo's muscle has force.
NATIVE = """<mujoco>
  <option timestep="0.002" gravity="0 0 0" integrator="Euler"/>
  <worldbody>
    <body name="b0"><joint name="q0" type="slide" axis="1 0 0" armature="1e5" ref="0.3333333333333333"/><geom size="0.01" mass="0.2"/></body>
    <body name="b1" pos="0 0.1 0"><joint name="q1" type="slide" axis="1 0 0" armature="1e5" ref="0.34"/><geom size="0.01" mass="0.2"/></body>
    <body name="b2" pos="0 0.2 0"><joint name="q2" type="slide" axis="1 0 0" armature="1e5" ref="0.44"/><geom size="0.01" mass="0.2"/></body>
    <body name="b3" pos="0 0.3 0"><joint name="q3" type="slide" axis="1 0 0" armature="1e5" ref="0.36"/><geom size="0.01" mass="0.2"/></body>
  </worldbody>
  <tendon>
    <fixed name="t0"><joint joint="q0" coef="1"/></fixed>
    <fixed name="t1"><joint joint="q1" coef="1"/></fixed>
    <fixed name="t2"><joint joint="q2" coef="1"/></fixed>
    <fixed name="t3"><joint joint="q3" coef="1"/></fixed>
  </tendon>
  <actuator>
    <muscle name="m0" tendon="t0" force="1000" lengthrange="0.25 0.35"/>
    <muscle name="m1" tendon="t1" force="500" range="0.6 1.3" lengthrange="0.3 0.37" lmin="0.4" lmax="1.8" vmax="3"
            fpmax="0.8" fvmax="1.6"/>
    <muscle name="m2" tendon="t2" scale="0.003" range="0.8 1.1" lengthrange="0.4 0.46" fvmax="1" fpmax="2"/>
    <muscle name="m3" tendon="t3" force="800" lengthrange="0.2 0.3"/>
  </actuator>
</mujoco>"""


def _convert(spec: mujoco.MjSpec, **options) -> hill_mj.Conversion:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the conversion's one-line notes on its fallbacks
        return hill_mj.convert_muscles(spec, **options)


def _native_force_N(native: mujoco.MjModel, i: int, length_m: float, velocity_m_s: float, act: float) -> float:
    """MuJoCo's own muscle force (tension positive), N: -(gain act + bias) from mju_muscleGain/mju_muscleBias."""
    lengthrange, acc0 = native.actuator_lengthrange[i], native.actuator_acc0[i]
    gain = mujoco.mju_muscleGain(length_m, velocity_m_s, lengthrange, acc0, native.actuator_gainprm[i, :9])
    bias = mujoco.mju_muscleBias(length_m, lengthrange, acc0, native.actuator_biasprm[i, :9])
    return -(gain * act + bias)


def test_the_rigid_muscles_force_is_mujocos_own_at_random_states():
    spec = mujoco.MjSpec.from_string(NATIVE)
    native = spec.compile()
    conversion = _convert(spec, tendon_strain=0)
    assert conversion.tendon_curve == "rigid" and list(conversion.fallbacks) == ["m0", "m3"]  # no tendon: an offset
    m = spec.compile()
    d = mujoco.MjData(m)
    table = {mu.name: mu for mu in hill_mj.muscles(m)}
    assert all(mu.tendon_curve == "rigid" and mu.curves == "mujoco" for mu in table.values())
    assert table["m0"].mujoco_curves.length_offset == pytest.approx(1e-3, rel=1e-9)  # 1e-3 X / L_opt, X = L_opt
    assert table["m3"].mujoco_curves.length_offset == pytest.approx((0.36e-3 + 0.05) / (0.1 / 0.3), rel=1e-9)
    rng = np.random.default_rng(7)
    worst, pieces, fast, loaded, slack_states = 0.0, set(), 0, 0, 0
    for i in range(native.nu):
        mu = table[native.actuator(i).name]
        g = native.actuator_gainprm[i]
        r0, r1, lmin, lmax, vmax, fvmax = g[0], g[1], g[4], g[5], g[6], g[8]
        lr = native.actuator_lengthrange[i]
        L0 = (lr[1] - lr[0]) / (r1 - r0)  # MuJoCo's optimal fibre length, m
        F0 = mu.max_force_N
        for _ in range(300):
            x = rng.uniform(lmin - 0.3, lmax + 0.3)  # MuJoCo's normalised length: below lmin to beyond lmax
            V = rng.uniform(-2.5, 2.5)  # normalised lengthening velocity: beyond -1 (FV = 0) and beyond fvmax - 1
            A = rng.uniform(0.0, 1.0)
            length, velocity = lr[0] + (x - r0) * L0, V * vmax * L0
            d.qpos[:], d.qvel[:], d.act[:] = 0.3, 0.0, 0.0
            d.qpos[i], d.qvel[i], d.act[mu.activation_adr] = length, velocity, A
            with hill_mj.installed(on_fault="raise"):
                mujoco.mj_forward(m, d)
            got = mu.force_N(d)
            want = _native_force_N(native, i, length, velocity, A)
            # MuJoCo's force (never a push: FL, FV, FP >= 0); a fibre with no length left would pull 0 (the rigid
            # fallback tendons of m0 and m3 are 1e-3 of their MTUs, far shorter than any length drawn here)
            slack = length <= mu.params.Lse0_L0 * mu.length_scale_m
            assert not slack or want == 0.0
            assert got == pytest.approx(want, rel=0, abs=1e-12 * F0), (mu.name, x, V, A, got, want)
            slack_states += slack
            worst = max(worst, abs(got - want) / F0)
            pieces.add(int(np.searchsorted([lmin, 0.5 * (lmin + 1), 1.0, 0.5 * (1 + lmax), lmax], x)))
            fast += abs(V) > 1.0
            loaded += want > 0.5 * F0
    assert pieces == set(range(6))  # every piece of FL (and beyond it on both sides)
    assert fast > 100 and loaded > 100 and slack_states == 0
    assert worst <= 1e-12


def test_the_health_checks_bound_holds_for_a_rigid_muscle_at_its_speed_limit():
    """A rigid muscle with fvmax 1 at its optimal length, fully active, stretched at 2000 vmax: its force is F0 (FV
    = fvmax = 1 on the lengthening side); stretched beyond lmax, where the passive force dominates, and with a length
    offset (m0), where the bound must read the offset. on_fault="raise" finds nothing."""
    spec = mujoco.MjSpec.from_string(NATIVE)
    _convert(spec, tendon_strain=0)
    m = spec.compile()
    table = {mu.name: mu for mu in hill_mj.muscles(m)}
    mu = table["m2"]  # fvmax 1: FV = 1 for lengthening
    d = mujoco.MjData(m)
    native = mujoco.MjSpec.from_string(NATIVE).compile()
    lr, g = native.actuator_lengthrange[2], native.actuator_gainprm[2]
    L0 = (lr[1] - lr[0]) / (g[1] - g[0])
    forces = []
    with hill_mj.installed(on_fault="raise"):
        for x, V in ((1.0, 2000.0), (g[5] + 0.4, 2000.0)):  # optimal; beyond lmax (FL = 0, FP on its line)
            mujoco.mj_resetData(m, d)
            d.qpos[2], d.qvel[2] = lr[0] + (x - g[0]) * L0, V * g[6] * L0
            d.act[mu.activation_adr] = d.ctrl[mu.actuator] = 1.0
            mujoco.mj_step(m, d)  # the plugin checks the force against its bound after the step
            forces.append(mu.force_N(d) / mu.max_force_N)
    assert forces[0] == pytest.approx(1.0, rel=1e-12)
    passive = g[7] * (1.5 + 0.4 / (0.5 * (g[5] - 1.0)))  # fpmax FP(lmax + 0.4), MuJoCo's line beyond (1 + lmax)/2
    assert forces[1] == pytest.approx(passive, rel=1e-12)
    # m0 has a length offset (1e-3): its passive force at the native x = 2.2 is what the bound reads there
    mu0 = table["m0"]
    lr0, g0 = native.actuator_lengthrange[0], native.actuator_gainprm[0]
    L00 = (lr0[1] - lr0[0]) / (g0[1] - g0[0])
    with hill_mj.installed(on_fault="raise"):
        mujoco.mj_resetData(m, d)
        d.qpos[0], d.qvel[0] = lr0[0] + (2.2 - g0[0]) * L00, 0.0
        mujoco.mj_step(m, d)
    fp = g0[7] * (0.5 + (2.2 - 0.5 * (1 + g0[5])) / (0.5 * (g0[5] - 1.0)))
    assert mu0.force_N(d) / mu0.max_force_N == pytest.approx(fp, rel=1e-12) and fp > 2.0


def _hand(strain: float | None) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """models/hand.xml (24 muscles on a fixed-base hand, Euler at 2 ms), native and converted."""
    spec = mujoco.MjSpec.from_file(str(realistic.path("hand")))
    native = spec.compile()
    _convert(spec, tendon_strain=strain)
    return native, spec.compile()


def _run(m: mujoco.MjModel, u: np.ndarray, engine: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """qpos and actuator forces after each step of ``m`` under the excitations ``u`` (steps x nu)."""
    d = mujoco.MjData(m)
    qpos, force = [], []
    with hill_mj.installed(engine, on_fault="raise"):
        for k in range(len(u)):
            d.ctrl[:] = u[k]
            mujoco.mj_step(m, d)
            qpos.append(d.qpos.copy())
            force.append(d.actuator_force.copy())
    return np.array(qpos), np.array(force)


def _excitations(m: mujoco.MjModel, seconds: float) -> np.ndarray:
    """Each muscle's excitation varying in time: random levels in [0, 0.5] held 50 ms, plus a 3 Hz sinusoid."""
    steps = int(round(seconds / m.opt.timestep))
    t = np.arange(steps)[:, None] * m.opt.timestep
    return excitation_sequence(steps, m.opt.timestep, m.nu, seed=3) + 0.25 * (1 + np.sin(2 * np.pi * 3.0 * t + np.arange(m.nu)))


def _ranges(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """The qpos addresses of the hinge and slide joints with a range, and the ranges."""
    kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    joints = [j for j in range(m.njnt) if int(m.jnt_type[j]) in kinds and m.jnt_limited[j]]
    return m.jnt_qposadr[joints], np.ptp(m.jnt_range[joints], axis=1)


def test_a_converted_hand_follows_the_native_joint_trajectories_for_1_s():
    native, rigid = _hand(0)
    _, compliant = _hand(0.001)
    u = np.clip(_excitations(native, 1.0), 0.0, 1.0)
    adr, span = _ranges(native)
    q_native, f_native = _run(native, u)
    q_rigid, f_rigid = _run(rigid, u)
    q_compliant, _ = _run(compliant, u)
    off = np.max(np.abs(q_rigid[:, adr] - q_native[:, adr]), axis=0) / span
    off_compliant = np.max(np.abs(q_compliant[:, adr] - q_native[:, adr]), axis=0) / span
    assert np.max(np.ptp(q_native[:, adr], axis=0) / span) > 0.2  # the excitations move the fingers
    assert np.max(off) < 1e-11  # the native joints to rounding, over 1 s
    assert np.max(off_compliant) > 1e-3  # a nearly rigid compliant tendon lags (measured 3e-3)
    ids = [mu.actuator for mu in hill_mj.muscles(rigid)]
    F0 = np.array([mu.max_force_N for mu in hill_mj.muscles(rigid)])
    assert np.max(np.abs(f_rigid[:, ids] - f_native[:, ids]) / F0) < 1e-11


def test_the_python_reference_gives_the_native_hand_too():
    """The rigid conversion's joints and forces under the Python reference are the native model's to rounding over
    a whole run (the activation integrated as MuJoCo does)."""
    native, rigid = _hand(0)
    u = np.clip(_excitations(native, 0.4), 0.0, 1.0)
    adr, span = _ranges(native)
    q_native, f_native = _run(native, u)
    q_rigid, f_rigid = _run(rigid, u, "python")
    ids = [mu.actuator for mu in hill_mj.muscles(rigid)]
    F0 = np.array([mu.max_force_N for mu in hill_mj.muscles(rigid)])
    assert np.max(np.abs(q_rigid[:, adr] - q_native[:, adr]) / span) < 1e-11  # measured ~1e-14
    assert np.max(np.abs(f_rigid[:, ids] - f_native[:, ids]) / F0) < 1e-11
    assert np.max(-f_native[:, ids] / F0) > 0.3


def test_compiled_equals_python_bit_for_bit_over_a_converted_run():
    _, rigid = _hand(0)
    u = np.clip(_excitations(rigid, 0.3), 0.0, 1.0)
    runs = {}
    for engine in ("python", "compiled"):
        d = mujoco.MjData(rigid)
        rows = []
        with hill_mj.installed(engine, on_fault="raise"):
            for k in range(len(u)):
                d.ctrl[:] = u[k]
                mujoco.mj_step(rigid, d)
                rows.append(np.concatenate([d.qpos, d.act, d.act_dot, d.actuator_force]))
        runs[engine] = np.array(rows)
    np.testing.assert_array_equal(runs["python"], runs["compiled"])
    assert np.max(np.abs(runs["python"][:, -rigid.nu:])) > 0  # the muscles pulled


# --- the option's input checks and the command line ----------------------------------------------------------

@pytest.mark.parametrize("strain", [-0.01, math.nan, math.inf, -math.inf, True])
def test_a_bad_strain_is_refused_naming_it_and_what_is_allowed(strain):
    spec = mujoco.MjSpec.from_string(NATIVE)
    with pytest.raises(ParameterError, match=rf"convert_muscles: tendon_strain = {strain!r}: must be >= 0 and finite "
                                             r"\(0: a rigid tendon\)"):
        hill_mj.convert_muscles(spec, tendon_strain=strain)
    assert spec.compile().actuator_gaintype[0] == mujoco.mjtGain.mjGAIN_MUSCLE  # the spec is as it was


def test_hills_curves_with_strain_0_are_refused():
    spec = mujoco.MjSpec.from_string(NATIVE)
    with pytest.raises(ParameterError, match=r"tendon_strain = 0 \(a rigid tendon\) needs curves='mujoco', not "
                                             r"curves='hill': Hill's hyperbola has no rigid-tendon form"):
        hill_mj.convert_muscles(spec, tendon_strain=0, curves="hill")


def test_the_command_writes_a_rigid_model_that_hill_mj_load_runs(tmp_path):
    source, target = tmp_path / "native.xml", tmp_path / "rigid.xml"
    source.write_text(NATIVE)
    out, err = io.StringIO(), io.StringIO()
    assert main(["convert", str(source), str(target), "--tendon-strain", "0"], output=out, errors=err) == 0, err.getvalue()
    assert "rigid tendon (--tendon-strain 0): MuJoCo's own muscle plus heat" in out.getvalue()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m = hill_mj.load(target)
    try:
        table = hill_mj.muscles(m)
        assert [mu.tendon_curve for mu in table] == ["rigid"] * 4
        d = mujoco.MjData(m)
        d.ctrl[:] = 1.0
        for _ in range(100):
            mujoco.mj_step(m, d)
        assert all(mu.force_N(d) > 0.1 * mu.max_force_N for mu in table) and np.all(np.isfinite(d.act))
        assert all(mu.heat_J(d) > 0 for mu in table)  # the heat the native muscle lacks
    finally:
        hill_mj.uninstall()


@pytest.mark.parametrize("args, message", [
    (["--tendon-strain", "-0.5"], "tendon_strain = -0.5: must be >= 0 and finite (0: a rigid tendon)"),
    (["--tendon-strain", "nan"], "tendon_strain = nan: must be >= 0 and finite"),
    (["--tendon-strain", "inf"], "tendon_strain = inf: must be >= 0 and finite"),
    (["--tendon-strain", "0", "--curves", "hill"], "tendon_strain = 0 (a rigid tendon) needs curves='mujoco'"),
])
def test_the_command_refuses_a_bad_strain_with_exit_2_and_writes_nothing(tmp_path, args, message):
    source, target = tmp_path / "native.xml", tmp_path / "rigid.xml"
    source.write_text(NATIVE)
    err = io.StringIO()
    assert main(["convert", str(source), str(target), *args], output=io.StringIO(), errors=err) == 2
    assert message in err.getvalue() and "Traceback" not in err.getvalue()
    assert len(err.getvalue().strip().splitlines()) == 1
    assert not target.exists()


def test_check_conversion_runs_with_a_rigid_tendon(tmp_path):
    """experiments/check_conversion.py --tendon-strain 0 (hill_mj.limbs.compare): the report, CSVs and figure."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "experiments" / "check_conversion.py"
    done = subprocess.run([sys.executable, str(script), str(realistic.path("hand")), "--tendon-strain", "0",
                           "--seconds", "0.2", "--repeats", "1", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "tendon strain 0: converted 24 (0 with a fallback), skipped 0" in done.stdout, done.stdout
    rows = [line.split() for line in done.stdout.splitlines() if line.strip().startswith(("zero", "random"))]
    converted = [float(r[-1]) for r in rows if r[1] == "converted"]  # max joint difference, % of range
    assert len(converted) == 2 and max(converted) < 1e-6  # the native joints to rounding
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hand_strain0_joints.csv", "hand_strain0_joints.png",
                                                            "hand_strain0_summary.csv"]


def test_a_rigid_muscle_follows_a_jumping_path_at_once_and_the_trial_run_says_nothing(tmp_path):
    """The pendulum of test_convert's path-jump test (its path shortens by 0.34 m within one step at 0.176 s): the
    compliant conversion's fibre takes the jump up at a finite speed (the trial run names it); a rigid one is where
    the path puts it at every step, so its force on the native trajectory is MuJoCo's throughout, and the trial run
    has nothing to say."""
    from test_convert import JUMPING_PATH

    source = tmp_path / "jump.xml"
    source.write_text(JUMPING_PATH)
    errors = io.StringIO()
    assert main(["convert", str(source), str(tmp_path / "out.xml"), "--tendon-strain", "0", "--quiet"],
                output=io.StringIO(), errors=errors) == 0
    assert "jumps by" not in errors.getvalue()
    native = mujoco.MjModel.from_xml_path(str(source))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m = hill_mj.load(tmp_path / "out.xml", install=False)
    mu = hill_mj.muscle(m, "m")
    dn, d = mujoco.MjData(native), mujoco.MjData(m)
    worst, jumped = 0.0, 0.0
    with hill_mj.installed(on_fault="raise"):
        for k in range(150):
            dn.ctrl[0] = 0.8
            mujoco.mj_step(native, dn)
            mujoco.mj_forward(native, dn)  # the native force at the state the step ended in
            d.qpos[:], d.qvel[:], d.act[mu.activation_adr] = dn.qpos, dn.qvel, dn.act[0]  # the native state
            mujoco.mj_forward(m, d)
            gap = abs(mu.force_N(d) + dn.actuator_force[0])
            worst = max(worst, gap / mu.max_force_N)
            if k:
                jumped = max(jumped, abs(dn.actuator_length[0] - previous))
            previous = dn.actuator_length[0]
    assert jumped > 0.3  # the path jumped within the run
    assert worst < 1e-12
