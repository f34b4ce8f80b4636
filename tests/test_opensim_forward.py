"""Forward simulations against OpenSim's own: one DeGrooteFregly2016Muscle on a prescribed MTU length.

The muscle (F0 1000 N, L_opt 0.1 m, tendon slack 0.2 m, OpenSim's default curves: e_T 0.049, vmax
10 L_opt/s, fibre damping 0; pennation 0, and 0.4 rad in the ``pen-`` cases; ``ignore_activation_dynamics``, so
activation = excitation on both sides and the comparison is the fibre-tendon dynamics alone) is
built with the opensim API between the ground and a body on a SliderJoint whose coordinate is
prescribed (Constant, LinearFunction, Sine), excited by a PrescribedController (Constant, or a
StepFunction 0.3 -> 1 over 50-60 ms), saved as .osim, started with ``equilibrateMuscles`` and run
by OpenSim's Manager: RungeKuttaMerson at accuracy 1e-8 (within 1.2e-8 F0 of itself at 1e-11).
hill_mj reads the .osim with ``from_osim`` onto a MuJoCo slider whose tendon length is set to L(t)
every step (qpos, and qvel = dL/dt), starts with ``hill_mj.equilibrate(moving=True)`` and steps at
1 ms and 0.1 ms (backward Euler, the default of ``from_osim``). Cases: isometric at fibres near 0.8,
1.0 and 1.2 L_opt (MTU length 1.03 slack + f L_opt) at excitation 1, 0.3 and the step, 0.2 s;
isovelocity shortening and lengthening at 0.5 L_opt/s from 1.0 L_opt, 0.2 s; a sinusoid of 0.05
L_opt at 2 Hz, one cycle; and five of them pennated at 0.4 rad (``pen-``, PENNATED_MEASURED, with the pennation
angle compared too). Compared every 2 ms: tendon force and fibre length.

With De Groote's tendon curve (``tendon_curve="degroote2016"``, from_osim's default for this class: the
force slot) the gap is hill_mj's backward-Euler step error alone (NONLINEAR_MEASURED: none from equilibrium
at constant excitation, 2e-11-7e-11 F0; elsewhere first order in dt, 0.03-0.23 % F0 at 0.1 ms, 0.34-2.3 % at
1 ms). The table below is the linear tendon's (``from_osim(..., linear_tendon=True)``, hill_run's default
here), measured, max over the run of |hill_mj - OpenSim| (force F0 / fibre length L_opt):

==============  ===============  ===============  =========================
case            dt 1 ms          dt 0.1 ms        of it, the tendon (exact)
==============  ===============  ===============  =========================
iso-0.8-1.0     0.0097 / 0.0083  0.0097 / 0.0083  0.0097 / 0.0083
iso-0.8-0.3     0.0066 / 0.0194  0.0066 / 0.0194  0.0066 / 0.0194
iso-0.8-step    0.0467 / 0.0214  0.0384 / 0.0199  0.0375 / 0.0197
iso-1.0-1.0     0.0000 / 0.0000  0.0000 / 0.0000  0.0000 / 0.0000
iso-1.0-0.3     0.0025 / 0.0207  0.0025 / 0.0207  0.0025 / 0.0207
iso-1.0-step    0.1002 / 0.0224  0.0907 / 0.0208  0.0897 / 0.0207
iso-1.2-1.0     0.0072 / 0.0051  0.0072 / 0.0051  0.0072 / 0.0051
iso-1.2-0.3     0.0019 / 0.0210  0.0019 / 0.0210  0.0019 / 0.0210
iso-1.2-step    0.0926 / 0.0229  0.0842 / 0.0214  0.0833 / 0.0212
shorten-1.0     0.0071 / 0.0087  0.0114 / 0.0083  0.0118 / 0.0082
shorten-0.3     0.0023 / 0.0207  0.0050 / 0.0203  0.0055 / 0.0202
lengthen-1.0    0.0085 / 0.0079  0.0063 / 0.0075  0.0067 / 0.0074
lengthen-0.3    0.0070 / 0.0208  0.0029 / 0.0213  0.0033 / 0.0214
sine-1.0        0.0221 / 0.0075  0.0227 / 0.0070  0.0229 / 0.0070
sine-0.3        0.0096 / 0.0210  0.0055 / 0.0210  0.0054 / 0.0210
==============  ===============  ===============  =========================

The last column is the same ODE solved by scipy (Radau, rtol 1e-10) with hill_mj's linear tendon
against it with De Groote's exponential one; the latter equals OpenSim's run to 1.2e-8 F0. So every
difference is the tendon curve, plus hill_mj's step error (its run at 0.1 ms is within 0.19 % F0
of the exact linear-tendon ODE, at 1 ms 1.8 % in the rise after a step and 0.6 % elsewhere). The
tendons agree at F0 (both through (e_T, F0)) and at slack; in between De Groote's toe stretches more
below F0 (at 0.3 F0 a strain of 0.0251 against the line's 0.0147: 2.1 mm, the 0.02 L_opt shorter
fibre of every 0.3 case) and is stiffer above 0.36 F0 (2.15x at F0), so OpenSim's force rises
faster after the excitation step (up to 9 % F0 ahead) and swings more in the sinusoid (2.3 % F0).
The 1 % F0 target holds at constant excitation from equilibrium, isometric (every case) and
isovelocity (every case but shortening at full excitation: 1.1 % F0 at 0.1 ms, 0.7 % at 1 ms), and
in the sinusoid at 0.3; it fails after an excitation step (3.8-10 % F0) and in the sinusoid at full
excitation (2.2 %), where the tests assert the measured values with a 15 % margin. The 1 % L_opt
fibre-length target holds at full excitation only (0.5-0.9 %; 1.9-2.3 % at 0.3 and after the step). No
single linear tendon does better: hill_mj's e_T chosen to match De Groote's stiffness at F0
(0.0228) makes the step case 12 % F0 and the static full-activation case 2.1 % F0 apart, at 0.65 F0
(0.0322) 4.9 % and 1.6 %, with fibres 0.03-0.05 L_opt off (measured, not used).

With activation dynamics on (the ``act-`` cases, ACT_CASES, at the end: De Groote's law with OpenSim's
defaults on both sides, an excitation step 0.1 -> 1 -> 0.1 and a 4 Hz sinusoidal excitation, isometric at
1.0 L_opt and on the MTU sinusoid) hill_mj's activation is within 3.4e-4 of OpenSim's at 1 ms and 3.4e-6
at 0.1 ms (ACT_MEASURED); the force is 3.2-6.9 % F0 apart, the tendon curve again: scipy with De Groote's
tendon and the activation ODE reproduces OpenSim within 2.6e-8 F0, with the linear one hill_mj within
0.17 % F0.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.physics.curves import degroote_tendon_force
from hill_mj.limbs.osim import from_osim
from _opensim import attach, manager_rows, prescribed_slider

pytestmark = pytest.mark.opensim

F0_N, L_OPT_M, SLACK_M = 1000.0, 0.1, 0.2
E_T = 0.049  # De Groote's (and OpenSim's) default tendon strain at F0
RECORD_S = 0.002  # the comparison grid, s
OSIM_ACCURACY = 1e-8  # OpenSim's integrator accuracy (RungeKuttaMerson, its default method)


#: The pennation angle at optimal fibre length of the ``pen-`` cases, rad.
PENNATION_RAD = 0.4


def mtu_length_m(fibre_Lopt: float, pennation: float = 0.0) -> float:
    """An MTU length at which the fibre is near ``fibre_Lopt`` L_opt (the tendon 3 % beyond slack), its
    projection on the tendon sqrt(l_M² - h²) with h = L_opt sin(pennation)."""
    return 1.03 * SLACK_M + math.sqrt((fibre_Lopt * L_OPT_M) ** 2 - (L_OPT_M * math.sin(pennation)) ** 2)


def _split(name: str) -> tuple[str, float]:
    """A case name -> (the case without its ``pen-`` prefix, its pennation angle, rad)."""
    return (name[4:], PENNATION_RAD) if name.startswith("pen-") else (name, 0.0)


L1 = mtu_length_m(1.0)  # the moving cases' MTU length at t = 0, m (unpennated)
V_ISO_M_S = 0.5 * L_OPT_M  # 0.5 L_opt/s
SINE_AMP_M, SINE_HZ = 0.05 * L_OPT_M, 2.0
STEP_T0_S, STEP_T1_S = 0.05, 0.06  # the excitation step 0.3 -> 1, OpenSim's smooth StepFunction


def _smooth_step(t: float) -> float:
    """OpenSim's StepFunction from 0.3 to 1 between STEP_T0_S and STEP_T1_S (the quintic it uses)."""
    if t <= STEP_T0_S:
        return 0.3
    if t >= STEP_T1_S:
        return 1.0
    x = (t - STEP_T0_S) / (STEP_T1_S - STEP_T0_S)
    return 0.3 + 0.7 * x**3 * (10.0 - 15.0 * x + 6.0 * x**2)


def _case(name: str):
    """Case ``name`` (see CASES) -> (t -> (MTU length m, its rate m/s), t -> excitation, duration s).
    OpenSim gets the same functions as its Function objects (:func:`_osim_functions`); the tests
    check that its MTU lengths and activations are these."""
    name, pennation = _split(name)
    L1 = mtu_length_m(1.0, pennation)
    kind, _, rest = name.partition("-")
    if kind == "iso":  # iso-<fibre>-<excitation>
        fibre, u = rest.split("-")
        L = mtu_length_m(float(fibre), pennation)
        length = (lambda t: (L, 0.0))
        excitation = _smooth_step if u == "step" else (lambda t, u=float(u): u)
        return length, excitation, 0.2
    if kind in ("shorten", "lengthen"):  # <kind>-<excitation>
        v = -V_ISO_M_S if kind == "shorten" else V_ISO_M_S
        return (lambda t: (L1 + v * t, v)), (lambda t, u=float(rest): u), 0.2
    if kind == "sine":
        w = 2.0 * math.pi * SINE_HZ
        return (lambda t: (L1 + SINE_AMP_M * math.sin(w * t), SINE_AMP_M * w * math.cos(w * t))), \
            (lambda t, u=float(rest): u), 0.5
    raise ValueError(name)


CASES = ([f"iso-{f}-{u}" for f in ("0.8", "1.0", "1.2") for u in ("1.0", "0.3", "step")]
         + [f"{k}-{u}" for k in ("shorten", "lengthen", "sine") for u in ("1.0", "0.3")])


def _opensim():
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    return osim


def _osim_functions(osim, name: str):
    name, pennation = _split(name)
    L1 = mtu_length_m(1.0, pennation)
    kind, _, rest = name.partition("-")
    if kind == "iso":
        fibre, u = rest.split("-")
        length = osim.Constant(mtu_length_m(float(fibre), pennation))
        excitation = osim.StepFunction(STEP_T0_S, STEP_T1_S, 0.3, 1.0) if u == "step" else osim.Constant(float(u))
    elif kind in ("shorten", "lengthen"):
        v = -V_ISO_M_S if kind == "shorten" else V_ISO_M_S
        length, excitation = osim.LinearFunction(v, L1), osim.Constant(float(rest))
    else:
        length = osim.Sine(SINE_AMP_M, 2.0 * math.pi * SINE_HZ, 0.0, L1)
        excitation = osim.Constant(float(rest))
    return length, excitation


def _osim_slider_run(osim, path, length, excitation, duration: float, configure, row) -> np.ndarray:
    """OpenSim's forward run of the slider: a DeGrooteFregly2016Muscle (F0_N, L_OPT_M, SLACK_M, E_T; then
    ``configure(muscle)``) between the ground and a body on a SliderJoint whose coordinate follows the
    Function ``length``, excited by the Function ``excitation``, saved to ``path``, started with
    equilibrateMuscles and run by the Manager (RungeKuttaMerson, OSIM_ACCURACY): ``row(muscle, state)`` at
    every RECORD_S up to ``duration``, as an array."""
    model, body = prescribed_slider(osim, length, length.calcValue(osim.Vector(1, 0.0)))
    muscle = osim.DeGrooteFregly2016Muscle()
    muscle.setName("m")
    muscle.set_max_isometric_force(F0_N)
    muscle.set_optimal_fiber_length(L_OPT_M)
    muscle.set_tendon_slack_length(SLACK_M)
    muscle.set_tendon_strain_at_one_norm_force(E_T)
    configure(muscle)
    attach(osim, model, body, muscle, path, excitation)
    state = model.initSystem()
    model.equilibrateMuscles(state)
    m = osim.DeGrooteFregly2016Muscle.safeDownCast(model.getMuscles().get(0))
    times = np.arange(0.0, duration + 1e-9, RECORD_S)
    return np.array(manager_rows(osim, model, state, lambda s: row(m, s), times, OSIM_ACCURACY))


def opensim_run(osim, name: str, path):
    """OpenSim's forward simulation of case ``name``, the model saved to ``path`` (.osim): (times s,
    tendon forces N, fibre lengths m, activations, MTU lengths m, pennation angles rad) on the RECORD_S grid."""
    _, _, duration = _case(name)
    length, excitation = _osim_functions(osim, name)

    def configure(muscle):
        muscle.set_pennation_angle_at_optimal(_split(name)[1])
        muscle.set_ignore_activation_dynamics(True)  # activation = excitation on both sides

    rows = _osim_slider_run(osim, path, length, excitation, duration, configure,
                            lambda m, s: (m.getTendonForce(s), m.getFiberLength(s), m.getActivation(s), m.getLength(s),
                                          m.getPennationAngle(s)))
    return np.arange(len(rows)) * RECORD_S, rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4]


MJCF = """<mujoco><option timestep="{dt}" gravity="0 0 0"/>
  <worldbody><body name="b"><joint name="q" type="slide" axis="1 0 0" ref="{ref}" armature="1e9"/>
  <geom size="0.01" mass="0.001"/></body></worldbody>
  <tendon><fixed name="m"><joint joint="q" coef="1"/></fixed></tendon></mujoco>"""


def _hill_slider(path, dt: float, ref: float, linear_tendon: bool):
    """The muscle of ``path`` read with from_osim (``linear_tendon``) onto the MJCF slider (timestep ``dt``, the
    joint's ref ``ref``): (model, data, muscle "m")."""
    spec = mujoco.MjSpec.from_string(MJCF.format(dt=dt, ref=ref))
    from_osim(path, spec, linear_tendon=linear_tendon)
    m = spec.compile()
    return m, mujoco.MjData(m), hill_mj.muscle(m, "m")


def hill_run(name: str, path, dt: float, tendon: str = "linear"):
    """hill_mj's run of case ``name``: the muscle read from ``path`` with from_osim onto a MuJoCo
    slider whose tendon ``m`` (length = qpos) follows L(t), started with hill_mj.equilibrate at
    the excitation (and, moving, at the MTU's velocity), MuJoCo steps of ``dt`` s: (times s, tendon
    forces N, fibre lengths m, MTU lengths m, pennation angles rad) on the RECORD_S grid. Each recorded state is the
    step's end: act after mj_step (the backward-Euler CE state) with the tendon length then.
    ``tendon``: "linear" (from_osim's linear_tendon=True: the line through (e_T, F0), its force computed
    from the SE length) or "degroote2016" (from_osim's default for this class: De Groote's curve, the force
    that of the muscle's force slot, F z, z = P_T at the step's end)."""
    length, excitation, duration = _case(name)
    m, d, mu = _hill_slider(path, dt, length(0.0)[0], tendon == "linear")
    assert mu.follows_excitation  # ignore_activation_dynamics read as A = u
    assert mu.tendon_curve == tendon

    def clamp(t):
        d.qpos[0], d.qvel[0] = length(t)
        d.ctrl[mu.actuator] = excitation(t)

    clamp(0.0)
    hill_mj.equilibrate(m, d, moving=True)
    every = round(RECORD_S / dt)
    n = round(duration / dt)
    rows = []
    with hill_mj.installed():
        for k in range(n + 1):
            if k % every == 0:
                mujoco.mj_fwdPosition(m, d)
                lse_m = mu.se_length(d) * mu.length_scale_m
                force = (F0_N * max(lse_m - SLACK_M, 0.0) / (E_T * SLACK_M) if tendon == "linear"
                         else float(d.act[mu.force_adr]) * mu.force_scale_N)
                rows.append((force, mu.fibre_length_m(d), mu.length_m(d), mu.pennation_rad(d)))
            if k == n:
                break
            clamp(k * dt)
            mujoco.mj_step(m, d)
            d.qpos[0] = length((k + 1) * dt)[0]  # the step's end: the MTU where L(t) puts it
    rows = np.array(rows)
    return np.arange(len(rows)) * RECORD_S, rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]


def differences(name: str, dt: float, tmp_path, tendon: str = "linear"):
    osim = _opensim()
    path = tmp_path / "m.osim"
    t, f_os, l_os, a_os, L_os, p_os = opensim_run(osim, name, path)
    _, f_mj, l_mj, L_mj, p_mj = hill_run(name, path, dt, tendon)
    _, excitation, _ = _case(name)
    np.testing.assert_allclose(a_os, [excitation(x) for x in t], atol=1e-9)  # OpenSim's activation is u
    np.testing.assert_allclose(L_mj, L_os, atol=1e-12)  # the same MTU lengths
    if _split(name)[1] == 0.0:
        assert np.all(p_os == 0.0) and np.all(p_mj == 0.0)
    return np.max(np.abs(f_mj - f_os)) / F0_N, np.max(np.abs(l_mj - l_os)) / L_OPT_M, np.max(np.abs(p_mj - p_os))


#: Measured max |hill_mj - OpenSim| over each run (force F0, fibre length L_opt), at dt 1 ms and 0.1 ms
#: (the module docstring's table); each test asserts the 1 % target where the measurement is within
#: it, else the measured value with a 15 % margin.
MEASURED = {  # name: ((dF 1 ms, dl 1 ms), (dF 0.1 ms, dl 0.1 ms))
    "iso-0.8-1.0": ((0.0097, 0.0083), (0.0097, 0.0083)),
    "iso-0.8-0.3": ((0.0066, 0.0194), (0.0066, 0.0194)),
    "iso-0.8-step": ((0.0467, 0.0214), (0.0384, 0.0199)),
    "iso-1.0-1.0": ((0.0000, 0.0000), (0.0000, 0.0000)),
    "iso-1.0-0.3": ((0.0025, 0.0207), (0.0025, 0.0207)),
    "iso-1.0-step": ((0.1002, 0.0224), (0.0907, 0.0208)),
    "iso-1.2-1.0": ((0.0072, 0.0051), (0.0072, 0.0051)),
    "iso-1.2-0.3": ((0.0019, 0.0210), (0.0019, 0.0210)),
    "iso-1.2-step": ((0.0926, 0.0229), (0.0842, 0.0214)),
    "shorten-1.0": ((0.0071, 0.0087), (0.0114, 0.0083)),
    "shorten-0.3": ((0.0023, 0.0207), (0.0050, 0.0203)),
    "lengthen-1.0": ((0.0085, 0.0079), (0.0063, 0.0075)),
    "lengthen-0.3": ((0.0070, 0.0208), (0.0029, 0.0213)),
    "sine-1.0": ((0.0221, 0.0075), (0.0227, 0.0070)),
    "sine-0.3": ((0.0096, 0.0210), (0.0055, 0.0210)),
}
TARGET_F0, TARGET_LOPT = 0.01, 0.01


def bound(measured: float, target: float) -> float:
    return target if measured < target else 1.15 * measured


@pytest.mark.parametrize("dt", [1e-3, 1e-4], ids=["1ms", "0.1ms"])
@pytest.mark.parametrize("name", CASES)
def test_tendon_force_and_fibre_length_follow_opensims_forward_simulation(tmp_path, name, dt):
    df, dl, _ = differences(name, dt, tmp_path)
    want_f, want_l = MEASURED[name][0 if dt == 1e-3 else 1]
    assert df < bound(want_f, TARGET_F0), (df, want_f)
    assert dl < bound(want_l, TARGET_LOPT), (dl, want_l)


#: Pennated cases (PENNATION_RAD = 0.4 rad), the same protocols at the MTU lengths of the same fibre lengths.
PENNATED_CASES = ["pen-iso-0.8-1.0", "pen-iso-1.2-0.3", "pen-shorten-1.0", "pen-lengthen-0.3", "pen-sine-1.0"]
#: Measured max |hill_mj - OpenSim| over each pennated run (force F0, fibre length L_opt, pennation angle
#: rad), at dt 1 ms and 0.1 ms. As without pennation the gap is the tendon curve
#: (test_the_gap_is_the_tendon_curve: scipy on the pennated ODE with De Groote's tendon is OpenSim's run
#: within 1.4e-8 F0, with hill_mj's linear one hill_mj's within 0.06 % F0); the fibre's angle follows
#: its length (d alpha / d l_M = -tan(alpha) / l_M: 0.0104 L_opt is 0.0044 rad at 1.0 L_opt).
PENNATED_MEASURED = {  # name: ((dF, dl, dalpha) at 1 ms, the same at 0.1 ms)
    "pen-iso-0.8-1.0": ((0.0132, 0.0104, 0.0076), (0.0132, 0.0104, 0.0076)),
    "pen-iso-1.2-0.3": ((0.0012, 0.0196, 0.0054), (0.0012, 0.0196, 0.0054)),
    "pen-shorten-1.0": ((0.0080, 0.0100, 0.0054), (0.0122, 0.0096, 0.0052)),
    "pen-lengthen-0.3": ((0.0078, 0.0193, 0.0078), (0.0036, 0.0197, 0.0078)),
    "pen-sine-1.0": ((0.0161, 0.0091, 0.0043), (0.0168, 0.0087, 0.0041)),
}
TARGET_RAD = 0.01


@pytest.mark.parametrize("dt", [1e-3, 1e-4], ids=["1ms", "0.1ms"])
@pytest.mark.parametrize("name", PENNATED_CASES)
def test_a_pennated_muscle_follows_opensims_forward_simulation(tmp_path, name, dt):
    df, dl, dp = differences(name, dt, tmp_path)
    want_f, want_l, want_p = PENNATED_MEASURED[name][0 if dt == 1e-3 else 1]
    assert df < bound(want_f, TARGET_F0), (df, want_f)
    assert dl < bound(want_l, TARGET_LOPT), (dl, want_l)
    assert dp < bound(want_p, TARGET_RAD), (dp, want_p)


#: With De Groote's tendon curve (from_osim's default for a DeGrooteFregly2016Muscle: ``tendon_curve=
#: "degroote2016"``, the force slot), measured max |hill_mj - OpenSim| over each run (force F0, fibre length
#: L_opt, pennation angle rad) at dt 1 ms and 0.1 ms. What is left is hill_mj's backward-Euler step error,
#: first order in dt (10x the step, 9.7-10.3x the gap), and none at all from an equilibrium at constant
#: excitation (both sides solve the same balance: 2e-11-7e-11 F0, under 1e-11 L_opt).
NONLINEAR_MEASURED = {  # name: ((dF, dl, dalpha) at 1 ms, the same at 0.1 ms)
    "iso-0.8-1.0": ((6.49e-11, 3.52e-12, 0), (6.49e-11, 3.52e-12, 0)),
    "iso-0.8-0.3": ((2.02e-11, 2.39e-12, 0), (2.02e-11, 2.39e-12, 0)),
    "iso-0.8-step": ((0.0197, 0.00176, 0), (0.00201, 0.00018, 0)),
    "iso-1.0-1.0": ((4.25e-12, 1.94e-13, 0), (4.25e-12, 1.94e-13, 0)),
    "iso-1.0-0.3": ((2.08e-11, 2.19e-12, 0), (2.08e-11, 2.19e-12, 0)),
    "iso-1.0-step": ((0.0228, 0.00178, 0), (0.00234, 0.000182, 0)),
    "iso-1.2-1.0": ((5.5e-11, 2.71e-12, 0), (5.5e-11, 2.71e-12, 0)),
    "iso-1.2-0.3": ((3.42e-11, 3.69e-12, 0), (3.42e-11, 3.69e-12, 0)),
    "iso-1.2-step": ((0.0211, 0.00174, 0), (0.00216, 0.000178, 0)),
    "shorten-1.0": ((0.00852, 0.000481, 0), (0.000845, 4.81e-05, 0)),
    "shorten-0.3": ((0.00357, 0.000489, 0), (0.000352, 4.89e-05, 0)),
    "lengthen-1.0": ((0.00954, 0.000507, 0), (0.000944, 5.07e-05, 0)),
    "lengthen-0.3": ((0.00374, 0.000506, 0), (0.000365, 5.06e-05, 0)),
    "sine-1.0": ((0.012, 0.000598, 0), (0.00119, 5.98e-05, 0)),
    "sine-0.3": ((0.00467, 0.000612, 0), (0.000455, 6.12e-05, 0)),
    "pen-iso-0.8-1.0": ((4.58e-11, 2.39e-12, 1.76e-12), (4.58e-11, 2.39e-12, 1.76e-12)),
    "pen-iso-1.2-0.3": ((6.08e-11, 6.43e-12, 1.8e-12), (6.08e-11, 6.43e-12, 1.8e-12)),
    "pen-shorten-1.0": ((0.0079, 0.000438, 0.000236), (0.000783, 4.38e-05, 2.36e-05)),
    "pen-lengthen-0.3": ((0.00344, 0.00047, 0.000183), (0.000335, 4.7e-05, 1.83e-05)),
    "pen-sine-1.0": ((0.0109, 0.000548, 0.000251), (0.00108, 5.49e-05, 2.51e-05)),
}
#: The equilibrium cases' bound: both sides solve the same static balance (to 1e-12 L_opt here, OpenSim's
#: equilibrateMuscles to its own tolerance), and the state does not move.
EQUILIBRIUM_F0, EQUILIBRIUM_LOPT = 1e-9, 1e-10


@pytest.mark.parametrize("name", CASES + PENNATED_CASES)
def test_with_de_groote_tendon_hill_mj_follows_opensim_to_its_first_order_step_error(tmp_path, name):
    """With OpenSim's own tendon curve the whole gap is hill_mj's backward-Euler step error: none from
    equilibrium at constant excitation (isometric: within 1e-9 F0), and elsewhere first order in dt (the gap
    at 1 ms 8-12x the gap at 0.1 ms); the 1 % F0 and 1 % L_opt targets hold at 0.1 ms in every case (at most
    0.23 % F0, after the excitation step), at 1 ms everywhere but after the excitation step (2.0-2.3 % F0)
    and the sinusoid at full excitation (1.2 % F0; 1.1 % pennated), where the measured values are asserted
    with a 15 % margin. The fibre lengths are within 0.18 % L_opt at 1 ms."""
    (f1, l1, p1), (f01, l01, p01) = (differences(name, dt, tmp_path, "degroote2016") for dt in (1e-3, 1e-4))
    (want_f1, want_l1, want_p1), (want_f01, want_l01, want_p01) = NONLINEAR_MEASURED[name]
    if "iso" in name and not name.endswith("step"):  # from equilibrium, at rest: nothing to integrate
        assert max(f1, f01) < EQUILIBRIUM_F0 and max(l1, l01) < EQUILIBRIUM_LOPT and max(p1, p01) < EQUILIBRIUM_LOPT
        return
    for got, want, target in ((f1, want_f1, TARGET_F0), (l1, want_l1, TARGET_LOPT), (p1, want_p1, TARGET_RAD),
                              (f01, want_f01, TARGET_F0), (l01, want_l01, TARGET_LOPT), (p01, want_p01, TARGET_RAD)):
        assert got < bound(want, target), (name, got, want)
    assert f01 < TARGET_F0 and l01 < TARGET_LOPT  # the targets at 0.1 ms, every case
    assert 8.0 < f1 / f01 < 12.0 and 8.0 < l1 / l01 < 12.0  # first order in dt


@pytest.mark.parametrize("fibre", ["0.8", "1.0", "1.2"])
def test_after_an_excitation_step_opensims_force_rises_faster_by_its_stiffer_tendon_not_by_the_step(tmp_path, fibre):
    """The step cases' gap is the tendon: above 0.36 F0 De Groote's exponential tendon is stiffer than
    hill_mj's line through (e_T, F0) (its stiffness k_T (F + 0.2) F0 per unit strain against 1/e_T:
    2.15x at F0; softer below), so once past 0.5 F0 OpenSim's force rises ahead of hill_mj's; and the
    gap is the model, not hill_mj's step: hill_mj at 1 ms and 0.1 ms differ by under half their gap to
    OpenSim (measured 16 N against 38 N at 0.8 L_opt, where the gap is smallest)."""
    name = f"iso-{fibre}-step"
    t, f_os, _, _, _, _ = opensim_run(_opensim(), name, tmp_path / "m.osim")
    _, f_1, _, _, _ = hill_run(name, tmp_path / "m.osim", 1e-3)
    _, f_01, _, _, _ = hill_run(name, tmp_path / "m.osim", 1e-4)
    rise = (f_os > 0.5 * F0_N) & (t < 0.1)
    assert np.all(f_os[rise] > f_01[rise]) and np.all(f_os[rise] > f_1[rise])
    assert np.max(np.abs(f_1 - f_01)) < np.max(np.abs(f_os - f_01)) / 2.0


def reference(name: str, fibre0_m: float, tendon: str):
    """The same muscle's ODE solved by scipy (Radau, rtol 1e-10): the fibre length l with
    dl/dt = vmax L_opt FV^-1((F_T/(F0 cos) - FP(l)) / (u FL(l))), F_T the tendon force at L(t) - l cos of
    ``tendon`` "degroote" (De Groote's curve, OpenSim's) or "linear" (hill_mj's line through
    (e_T, F0)), from ``fibre0_m``: (times s, tendon forces N, fibre lengths m) on the RECORD_S grid.
    Pennated (``pen-`` cases): l cos = sqrt(l² - h²), h = L_opt sin(PENNATION_RAD), written out here,
    not hill_mj.physics.pennation's."""
    from scipy.integrate import solve_ivp

    from hill_mj.physics.curves import (degroote_force_length, degroote_force_velocity_inverse, degroote_passive,
                                degroote_tendon_force)

    length, excitation, duration = _case(name)
    h = L_OPT_M * math.sin(_split(name)[1])

    def tendon_force(t, l):
        strain = (length(t)[0] - math.sqrt(l * l - h * h)) / SLACK_M - 1.0
        return float(degroote_tendon_force(1.0 + strain, E_T)) if tendon == "degroote" else max(strain, 0.0) / E_T

    def rhs(t, y):
        l = y[0] / L_OPT_M
        active = excitation(t) * float(degroote_force_length(l))
        cos = math.sqrt(y[0] ** 2 - h * h) / y[0]
        fv = (tendon_force(t, y[0]) / cos - float(degroote_passive(l))) / active
        return [10.0 * L_OPT_M * float(degroote_force_velocity_inverse(fv))]

    times = np.arange(0.0, duration + 1e-9, RECORD_S)
    pieces = [(0.0, duration)] if not name.endswith("step") else [(0.0, STEP_T0_S), (STEP_T0_S, STEP_T1_S),
                                                                   (STEP_T1_S, duration)]
    t_all, l_all, y0 = [], [], [fibre0_m]
    for start, stop in pieces:  # each piece of u(t) smooth
        grid = times[(times >= start - 1e-12) & (times < stop - 1e-12)]
        sol = solve_ivp(rhs, (start, stop), y0, method="Radau", t_eval=np.append(grid, stop), rtol=1e-10, atol=1e-13,
                        max_step=1e-3)
        assert sol.success, sol.message
        t_all.append(sol.t[:-1])
        l_all.append(sol.y[0, :-1])
        y0 = sol.y[:, -1]
    t_all.append([duration])
    l_all.append(y0)
    t, l = np.concatenate(t_all), np.concatenate(l_all)
    return t, F0_N * np.array([tendon_force(x, y) for x, y in zip(t, l)]), l


@pytest.mark.parametrize("name", ["iso-1.0-step", "iso-0.8-step", "shorten-1.0", "lengthen-0.3", "sine-1.0", "sine-0.3",
                                  "pen-iso-0.8-1.0", "pen-sine-1.0"])
def test_the_gap_is_the_tendon_curve(tmp_path, name):
    """The whole gap is the tendon: the muscle's ODE solved by scipy with De Groote's tendon curve
    reproduces OpenSim's forward simulation within 1e-7 F0 and 1e-8 L_opt (measured 1.2e-8 F0, 8e-10
    L_opt: the same model, OpenSim's curves being hill_mj.physics.curves'); with hill_mj's linear tendon it
    reproduces hill_mj at 0.1 ms within 0.25 % F0 and 3e-4 L_opt (measured 0.19 % F0, 2e-4 L_opt; pennated
    1.4e-8 F0 and 6e-10 L_opt to OpenSim, 0.06 % F0 and 5e-5 L_opt to hill_mj:
    hill_mj's backward-Euler step error, 1.8 % F0 at 1 ms in the rise after a step). OpenSim's states also satisfy
    hill_mj.physics.curves.degroote_tendon_force to 1e-12 (its tendon force at its tendon length), and
    OpenSim at accuracy 1e-8 is within 1e-6 F0 of itself at 1e-11 (measured 1.2e-8)."""
    osim = _opensim()
    t, f_os, l_os, _, L_os, _ = opensim_run(osim, name, tmp_path / "m.osim")
    h = L_OPT_M * math.sin(_split(name)[1])  # the tendon is the MTU less the fibre's projection sqrt(l² - h²)
    np.testing.assert_allclose(degroote_tendon_force((L_os - np.sqrt(l_os**2 - h**2)) / SLACK_M, E_T), f_os / F0_N,
                               rtol=0, atol=1e-12)
    _, f_mj, l_mj, _, _ = hill_run(name, tmp_path / "m.osim", 1e-4)
    _, f_dg, l_dg = reference(name, l_os[0], "degroote")
    _, f_lin, l_lin = reference(name, l_mj[0], "linear")
    assert np.max(np.abs(f_dg - f_os)) < 1e-7 * F0_N and np.max(np.abs(l_dg - l_os)) < 1e-8 * L_OPT_M
    assert np.max(np.abs(f_lin - f_mj)) < 2.5e-3 * F0_N and np.max(np.abs(l_lin - l_mj)) < 3e-4 * L_OPT_M
    global OSIM_ACCURACY
    saved, OSIM_ACCURACY = OSIM_ACCURACY, 1e-11
    try:
        _, f_tight, _, _, _, _ = opensim_run(osim, name, tmp_path / "tight.osim")
    finally:
        OSIM_ACCURACY = saved
    assert np.max(np.abs(f_tight - f_os)) < 1e-6 * F0_N



# --- activation dynamics on: De Groote's law in OpenSim and in hill_mj -------------------------------
#
# The same muscle with its activation dynamics (OpenSim's defaults: tau_act 15 ms, tau_deact 60 ms,
# activation_dynamics_smoothing b = 0.1, hill_mj's Activation.degroote2016() as from_osim reads them),
# the excitation a Function of time in OpenSim (PrescribedController) and, in hill_mj, the same function
# sampled at the middle of each step (ctrl, held over the step: the hold that keeps a smooth u(t)
# second-order accurate). Both start in equilibrium at A = u(0) (OpenSim's default_activation,
# equilibrateMuscles; hill_mj's act A, equilibrate). OpenSim 4.6 applies the first b it computes with
# to every DeGrooteFregly2016Muscle of the process (tests/test_activation_degroote.py), so every case
# here keeps OpenSim's default b.

#: Excitation of the activation cases, (time s, excitation) corners of a piecewise-linear u(t): up from
#: 0.1 to 1 in 2 ms at 50 ms and back down at 150 ms.
ACT_STEP_POINTS = ((0.0, 0.1), (0.05, 0.1), (0.052, 1.0), (0.15, 1.0), (0.152, 0.1), (1.0, 0.1))
#: ... or a sinusoid between 0.1 and 0.9 at ACT_SINE_HZ.
ACT_SINE_HZ = 4.0
#: Case -> (excitation kind, whether the MTU length follows the sinusoid of the "sine" cases), 0.3 s each.
ACT_CASES = {"act-iso-step": ("step", False), "act-iso-sine": ("sine", False), "act-sine-sine": ("sine", True)}
ACT_DURATION_S = 0.3


def _act_excitation(kind: str):
    """(u(t) in Python, a builder of the same OpenSim Function) of excitation ``kind``."""
    if kind == "step":
        times, values = zip(*ACT_STEP_POINTS)

        def build(osim):
            f = osim.PiecewiseLinearFunction()
            for t, u in ACT_STEP_POINTS:
                f.addPoint(t, u)
            return f

        return (lambda t: float(np.interp(t, times, values))), build
    w = 2.0 * math.pi * ACT_SINE_HZ
    return (lambda t: 0.5 + 0.4 * math.sin(w * t)), (lambda osim: osim.Sine(0.4, w, 0.0, 0.5))


def _act_length(moving: bool):
    """(t -> (MTU length m, its rate m/s), a builder of the same OpenSim Function)."""
    if not moving:
        L = mtu_length_m(1.0)
        return (lambda t: (L, 0.0)), (lambda osim: osim.Constant(L))
    w = 2.0 * math.pi * SINE_HZ
    return ((lambda t: (L1 + SINE_AMP_M * math.sin(w * t), SINE_AMP_M * w * math.cos(w * t))),
            (lambda osim: osim.Sine(SINE_AMP_M, w, 0.0, L1)))


def opensim_run_activated(osim, name: str, path):
    """OpenSim's forward simulation of activation case ``name`` (ACT_CASES), the model saved to ``path``:
    (times s, tendon forces N, fibre lengths m, activations, excitations) on the RECORD_S grid."""
    kind, moving = ACT_CASES[name]
    u, excitation = _act_excitation(kind)
    _, length = _act_length(moving)

    def configure(muscle):
        muscle.set_ignore_activation_dynamics(False)  # its own activation dynamics, OpenSim's default constants
        muscle.set_default_activation(u(0.0))  # at rest in activation at t = 0

    rows = _osim_slider_run(osim, path, length(osim), excitation(osim), ACT_DURATION_S, configure,
                            lambda m, s: (m.getTendonForce(s), m.getFiberLength(s), m.getActivation(s),
                                          m.getExcitation(s)))
    return np.arange(len(rows)) * RECORD_S, rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]


def hill_run_activated(name: str, path, dt: float, linear_tendon: bool = True):
    """hill_mj's run of activation case ``name``: the muscle read from ``path`` with from_osim onto the
    slider of MJCF (with the linear tendon, or with ``linear_tendon=False`` De Groote's, from_osim's
    default), its excitation u at the middle of each step, started at A = u(0) in equilibrium:
    (times s, tendon forces N, fibre lengths m, activations) on the RECORD_S grid, each the step's end."""
    kind, moving = ACT_CASES[name]
    u, _ = _act_excitation(kind)
    length, _ = _act_length(moving)
    m, d, mu = _hill_slider(path, dt, length(0.0)[0], linear_tendon)
    assert mu.activation == hill_mj.Activation.degroote2016() and mu.activation_update == "log-rk4"
    d.qpos[0], d.qvel[0] = length(0.0)
    d.act[mu.activation_adr] = d.ctrl[mu.actuator] = u(0.0)
    hill_mj.equilibrate(m, d, moving=True)
    every, n = round(RECORD_S / dt), round(ACT_DURATION_S / dt)
    rows = []
    with hill_mj.installed():
        for k in range(n + 1):
            if k % every == 0:
                mujoco.mj_fwdPosition(m, d)
                lse_m = mu.se_length(d) * mu.length_scale_m
                stretch = max(lse_m - SLACK_M, 0.0)
                force = (F0_N * stretch / (E_T * SLACK_M) if linear_tendon else
                         F0_N * max(float(degroote_tendon_force(1.0 + stretch / SLACK_M, E_T)), 0.0))
                rows.append((force, mu.ce_length_m(d), d.act[mu.activation_adr]))
            if k == n:
                break
            d.qpos[0], d.qvel[0] = length(k * dt)
            d.ctrl[mu.actuator] = u((k + 0.5) * dt)
            mujoco.mj_step(m, d)
            d.qpos[0] = length((k + 1) * dt)[0]
    rows = np.array(rows)
    return np.arange(len(rows)) * RECORD_S, rows[:, 0], rows[:, 1], rows[:, 2]


def activated_reference(name: str, fibre0_m: float, tendon: str):
    """The muscle's ODE with its activation, solved by scipy (Radau, rtol 1e-10): (l, A) with
    dl/dt = vmax L_opt FV^-1((F_T/F0 - FP(l)) / (A FL(l))) as in :func:`reference` and De Groote's
    dA/dt = [(f + 1/2)/(tau_a c) + c (1/2 - f)/tau_d] (u(t) - A), f = 1/2 tanh(b (u - A)), c = 1/2 + 3/2 A,
    written out here, with ``tendon`` "degroote" or "linear": (times s, tendon forces N, fibre
    lengths m, activations) on the RECORD_S grid."""
    from scipy.integrate import solve_ivp

    from hill_mj.physics.curves import (degroote_force_length, degroote_force_velocity_inverse, degroote_passive,
                                degroote_tendon_force)

    kind, moving = ACT_CASES[name]
    u, _ = _act_excitation(kind)
    length, _ = _act_length(moving)
    tau_a, tau_d, b = 0.015, 0.06, 0.1

    def tendon_force(t, l):
        strain = (length(t)[0] - l) / SLACK_M - 1.0
        return float(degroote_tendon_force(1.0 + strain, E_T)) if tendon == "degroote" else max(strain, 0.0) / E_T

    def rhs(t, y):
        l, a = y[0] / L_OPT_M, y[1]
        fv = (tendon_force(t, y[0]) - float(degroote_passive(l))) / (a * float(degroote_force_length(l)))
        f, c = 0.5 * math.tanh(b * (u(t) - a)), 0.5 + 1.5 * a
        return [10.0 * L_OPT_M * float(degroote_force_velocity_inverse(fv)),
                ((f + 0.5) / (tau_a * c) + c * (0.5 - f) / tau_d) * (u(t) - a)]

    times = np.arange(0.0, ACT_DURATION_S + 1e-9, RECORD_S)
    corners = [t for t, _ in ACT_STEP_POINTS if 0.0 < t < ACT_DURATION_S] if kind == "step" else []
    edges = [0.0, *corners, ACT_DURATION_S]
    t_all, y_all, y0 = [], [], [fibre0_m, u(0.0)]
    for start, stop in zip(edges[:-1], edges[1:]):  # each piece of u(t) smooth
        grid = times[(times >= start - 1e-12) & (times < stop - 1e-12)]
        sol = solve_ivp(rhs, (start, stop), y0, method="Radau", t_eval=np.append(grid, stop), rtol=1e-10,
                        atol=1e-13, max_step=1e-3)
        assert sol.success, sol.message
        t_all.append(sol.t[:-1])
        y_all.append(sol.y[:, :-1])
        y0 = sol.y[:, -1]
    t_all.append([ACT_DURATION_S])
    y_all.append(y0[:, None])
    t, y = np.concatenate(t_all), np.concatenate(y_all, axis=1)
    return t, F0_N * np.array([tendon_force(x, l) for x, l in zip(t, y[0])]), y[0], y[1]



#: Measured max |hill_mj - OpenSim| over each activation case, (activation, tendon force F0, fibre length
#: L_opt), at dt 1 ms and 0.1 ms. The activation is within ACT_TARGET everywhere: its error is the hold of
#: u over the step (second order: the step's corners at 1 ms, 3.4e-4, fall to 3.4e-6 at 0.1 ms) plus the
#: log-RK4 step's own (under 3e-6 at 1 ms, b = 0.1). The force and fibre gaps are the tendon, as without
#: activation dynamics, larger here because the activation keeps the force near 0.5 F0, where the two
#: tendons differ most (test_with_activation_dynamics_the_gap_is_still_the_tendon_curve).
ACT_MEASURED = {  # name: ((dA, dF, dl) at 1 ms, the same at 0.1 ms)
    "act-iso-step": ((3.44e-4, 0.0694, 0.0208), (3.44e-6, 0.0557, 0.0204)),
    "act-iso-sine": ((3.15e-5, 0.0377, 0.0211), (3.15e-7, 0.0315, 0.0206)),
    "act-sine-sine": ((3.15e-5, 0.0416, 0.0216), (3.15e-7, 0.0355, 0.0207)),
}
ACT_TARGET = 1e-3


@pytest.mark.parametrize("dt", [1e-3, 1e-4], ids=["1ms", "0.1ms"])
@pytest.mark.parametrize("name", list(ACT_CASES))
def test_with_activation_dynamics_the_activation_follows_opensims(tmp_path, name, dt):
    osim = _opensim()
    t, f_os, l_os, a_os, u_os = opensim_run_activated(osim, name, tmp_path / "m.osim")
    u, _ = _act_excitation(ACT_CASES[name][0])
    np.testing.assert_allclose(u_os, [u(x) for x in t], rtol=0, atol=1e-12)  # the same excitation
    _, f_mj, l_mj, a_mj = hill_run_activated(name, tmp_path / "m.osim", dt)
    assert a_os[0] == a_mj[0] == u(0.0) and np.ptp(a_os) > 0.5  # from rest, through most of the range
    da, df, dl = (np.max(np.abs(a_mj - a_os)), np.max(np.abs(f_mj - f_os)) / F0_N,
                  np.max(np.abs(l_mj - l_os)) / L_OPT_M)
    want_a, want_f, want_l = ACT_MEASURED[name][0 if dt == 1e-3 else 1]
    assert da < ACT_TARGET and da < 1.3 * want_a, (da, want_a)
    assert df < bound(want_f, TARGET_F0), (df, want_f)
    assert dl < bound(want_l, TARGET_LOPT), (dl, want_l)


@pytest.mark.parametrize("name", list(ACT_CASES))
def test_with_activation_dynamics_the_gap_is_still_the_tendon_curve(tmp_path, name):
    """scipy on the muscle's ODE with its activation (written out in activated_reference) and De Groote's
    tendon reproduces OpenSim's run within 1e-7 F0, 1e-8 L_opt and 1e-8 in activation (measured 2.6e-8 F0,
    2e-9 L_opt, 3.6e-9); with hill_mj's linear tendon it reproduces hill_mj at 0.1 ms within 0.25 % F0,
    3e-4 L_opt and 1e-5 (measured 0.17 % F0, 1.7e-4 L_opt, 3.4e-6). The tendon curve alone then accounts
    for 5.4 % F0 (step), 3.1 % (sinusoidal excitation) and 3.5 % (and a moving MTU) of the gap."""
    osim = _opensim()
    _, f_os, l_os, a_os, _ = opensim_run_activated(osim, name, tmp_path / "m.osim")
    _, f_mj, l_mj, a_mj = hill_run_activated(name, tmp_path / "m.osim", 1e-4)
    _, f_dg, l_dg, a_dg = activated_reference(name, l_os[0], "degroote")
    _, f_lin, l_lin, a_lin = activated_reference(name, l_mj[0], "linear")
    assert np.max(np.abs(f_dg - f_os)) < 1e-7 * F0_N and np.max(np.abs(l_dg - l_os)) < 1e-8 * L_OPT_M
    assert np.max(np.abs(a_dg - a_os)) < 1e-8
    assert np.max(np.abs(f_lin - f_mj)) < 2.5e-3 * F0_N and np.max(np.abs(l_lin - l_mj)) < 3e-4 * L_OPT_M
    assert np.max(np.abs(a_lin - a_mj)) < 1e-5
    assert np.max(np.abs(f_lin - f_dg)) > 0.02 * F0_N  # the two tendons' runs do differ

if __name__ == "__main__":
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        for name in CASES + PENNATED_CASES:
            for tendon in ("linear", "degroote2016"):
                out = [differences(name, dt, Path(tmp), tendon) for dt in (1e-3, 1e-4)]
                print(f"{name:20s} {tendon:13s} " + "  ".join(f"{f:.4f} {l:.4f} {p:.4f}" for f, l, p in out), flush=True)


#: With De Groote's tendon (from_osim's default) and activation dynamics on, measured max |hill_mj - OpenSim|
#: over each run: (activation, tendon force F0, fibre length L_opt) at dt 1 ms and 0.1 ms. Every gap falls 10x
#: with the step: the backward-Euler step and the excitation's hold over it, no model difference left.
ACT_MEASURED_DEGROOTE_TENDON = {
    "act-iso-step": ((3.44e-4, 0.01683, 0.001754), (3.44e-6, 0.001698, 1.773e-4)),
    "act-iso-sine": ((3.15e-5, 0.008486, 8.109e-4), (3.15e-7, 8.473e-4, 8.111e-5)),
    "act-sine-sine": ((3.15e-5, 0.01339, 0.001183), (3.15e-7, 0.001345, 1.183e-4)),
}


@pytest.mark.parametrize("name", list(ACT_CASES))
def test_with_de_grootes_tendon_and_activation_dynamics_the_gap_is_the_step_error(tmp_path, name):
    osim = _opensim()
    t, f_os, l_os, a_os, _ = opensim_run_activated(osim, name, tmp_path / "m.osim")
    gaps = []
    for k, dt in enumerate((1e-3, 1e-4)):
        _, f_mj, l_mj, a_mj = hill_run_activated(name, tmp_path / "m.osim", dt, linear_tendon=False)
        da, df, dl = (np.max(np.abs(a_mj - a_os)), np.max(np.abs(f_mj - f_os)) / F0_N,
                      np.max(np.abs(l_mj - l_os)) / L_OPT_M)
        want_a, want_f, want_l = ACT_MEASURED_DEGROOTE_TENDON[name][k]
        assert da < 1.3 * want_a and df < 1.15 * want_f and dl < 1.15 * want_l, (dt, da, df, dl)
        gaps.append(df)
    assert gaps[1] < 0.01  # the 1 % F0 at 0.1 ms
    assert 8.0 < gaps[0] / gaps[1] < 12.0  # first order in dt: the step's error
