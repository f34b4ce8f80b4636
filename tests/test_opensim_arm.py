"""A one-joint arm under gravity against OpenSim's forward simulation: two DeGrooteFregly2016Muscles on
path points, read from the .osim with from_osim onto a hand-built MuJoCo twin.

The arm (built here with the opensim API and saved as .osim): a forearm body (1.5 kg, centre of mass
0.2 m out along its x axis, inertia 0.001, 0.02, 0.02 kg m² about it) on a PinJoint about z at the
origin, gravity 9.80665 m/s² along -y, q = 0 horizontal; a flexor (F0 400 N, L_opt 0.1 m, slack 0.19 m)
from (0.03, 0.3) on the ground to (0.05, 0) on the forearm and an extensor (300 N, 0.1 m, 0.17 m) from
(-0.03, 0.28) to (-0.02, 0), OpenSim's default curves (e_T 0.049, vmax 10 L_opt/s, no damping, no
pennation) and activation dynamics (De Groote's law, tau 15/60 ms, b 0.1), each excited by a
PrescribedController. The MuJoCo twin (MJCF below): the same body as an <inertial>, a hinge about z,
the muscles' path points as sites and each path as a two-site spatial tendon of the muscle's name;
``hill_mj.from_osim`` puts the muscles on it (backward-Euler fibres, log-RK4 activation). Both start at
rest at q = 0 with the muscles in equilibrium at A = u(0) (``equilibrateMuscles``, ``hill_mj.equilibrate``)
and run 1 s. OpenSim: Manager, RungeKuttaMerson at accuracy 1e-8. MuJoCo: its Euler integrator
(semi-implicit) at 1 ms and 0.5 ms, the excitation sampled at the middle of each step. Compared every
2 ms: the joint angle, both tendon forces, the activations.

What they share is checked first: the path lengths at any angle (to 1e-15 m) and the arm's free swing
(MuJoCo's RK4 at 1 ms within 1e-6 rad of OpenSim over 1 s; its Euler, which the muscles use, converges
to it at first order: 4.3e-3 rad at 1 ms, 4.3e-4 at 0.1 ms). The gap with muscles is the tendon curve,
as on the slider (tests/test_opensim_forward.py): scipy on the arm's ODE (written out here) with De
Groote's tendon reproduces OpenSim's run, with hill_mj's linear tendon hill_mj's (ARM_MEASURED has the
figures and the tests the bounds).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.physics.curves import degroote_tendon_force

pytestmark = pytest.mark.opensim

GRAVITY_M_S2 = 9.80665
MASS_KG, COM_M, INERTIA_KG_M2 = 1.5, (0.2, 0.0, 0.0), (0.001, 0.02, 0.02)
E_T = 0.049  # OpenSim's default tendon strain at F0
#: The muscles: F0 N, L_opt m, tendon slack m, origin on the ground and insertion on the forearm, m.
MUSCLES = {
    "flexor": dict(F0=400.0, L_opt=0.1, slack=0.19, origin=(0.03, 0.3, 0.0), insertion=(0.05, 0.0, 0.0)),
    "extensor": dict(F0=300.0, L_opt=0.1, slack=0.17, origin=(-0.03, 0.28, 0.0), insertion=(-0.02, 0.0, 0.0)),
}
DURATION_S, RECORD_S = 1.0, 0.002
OSIM_ACCURACY = 1e-8
STEP_T0_S, STEP_T1_S = 0.3, 0.31  # the flexor's excitation step (OpenSim's smooth StepFunction)


def _smooth_step(t0: float, t1: float, u0: float, u1: float):
    """OpenSim's StepFunction from u0 to u1 between t0 and t1 (its quintic), as a Python function."""
    def u(t: float) -> float:
        if t <= t0:
            return u0
        if t >= t1:
            return u1
        x = (t - t0) / (t1 - t0)
        return u0 + (u1 - u0) * x**3 * (10.0 - 15.0 * x + 6.0 * x**2)
    return u


#: Case -> muscle -> (u(t), a builder of the same OpenSim Function): constant excitation (the flexor at
#: 0.3 lifts the arm through about 1.2 rad and lets it swing back), and a step of the flexor's 0.1 -> 0.6
#: at 0.3 s with the extensor at 0.2 (the arm first drops, then is lifted through 2.2 rad).
CASES = {
    "constant": {"flexor": ((lambda t: 0.3), lambda osim: osim.Constant(0.3)),
                 "extensor": ((lambda t: 0.1), lambda osim: osim.Constant(0.1))},
    "step": {"flexor": (_smooth_step(STEP_T0_S, STEP_T1_S, 0.1, 0.6),
                        lambda osim: osim.StepFunction(STEP_T0_S, STEP_T1_S, 0.1, 0.6)),
             "extensor": ((lambda t: 0.2), lambda osim: osim.Constant(0.2))},
}


def _opensim():
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    return osim


def opensim_arm(osim, case: str | None, path):
    """OpenSim's forward simulation of ``case`` (None: the arm without muscles, swinging freely), the
    model saved to ``path``: rows (q rad, then per muscle: tendon force N, activation, MTU length m, fibre
    length m) on the RECORD_S grid."""
    model = osim.Model()
    model.setGravity(osim.Vec3(0.0, -GRAVITY_M_S2, 0.0))
    body = osim.Body("forearm", MASS_KG, osim.Vec3(*COM_M), osim.Inertia(*INERTIA_KG_M2))
    model.addBody(body)
    model.addJoint(osim.PinJoint("elbow", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0),
                                 osim.Vec3(0)))
    if case is not None:
        controller = osim.PrescribedController()
        controller.setName("u")
        for name, p in MUSCLES.items():
            muscle = osim.DeGrooteFregly2016Muscle()
            muscle.setName(name)
            muscle.set_max_isometric_force(p["F0"])
            muscle.set_optimal_fiber_length(p["L_opt"])
            muscle.set_tendon_slack_length(p["slack"])
            muscle.set_tendon_strain_at_one_norm_force(E_T)
            muscle.set_default_activation(CASES[case][name][0](0.0))
            muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(*p["origin"]))
            muscle.addNewPathPoint("insertion", body, osim.Vec3(*p["insertion"]))
            model.addForce(muscle)
            controller.addActuator(muscle)
        for name in MUSCLES:
            controller.prescribeControlForActuator(name, CASES[case][name][1](osim))
        model.addController(controller)
    model.finalizeConnections()
    model.printToXML(str(path))
    state = model.initSystem()
    if case is not None:
        model.equilibrateMuscles(state)
    manager = osim.Manager(model)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(OSIM_ACCURACY)
    manager.initialize(state)
    coordinate = model.getCoordinateSet().get("elbow_coord_0")
    rows = []
    for t in np.arange(0.0, DURATION_S + 1e-9, RECORD_S):
        if t > 0.0:
            state = manager.integrate(float(t))
        model.realizeDynamics(state)
        row = [coordinate.getValue(state)]
        for name in MUSCLES if case is not None else ():
            m = model.getMuscles().get(name)
            row += [m.getTendonForce(state), m.getActivation(state), m.getLength(state), m.getFiberLength(state)]
        rows.append(row)
    return np.array(rows)


MJCF = """<mujoco><option timestep="{dt}" gravity="0 -{g!r} 0" integrator="{integrator}"/>
  <worldbody>
    <site name="flexor_origin" pos="{fo}"/><site name="extensor_origin" pos="{eo}"/>
    <body name="forearm"><joint name="elbow" type="hinge" axis="0 0 1"/>
      <inertial pos="{com}" mass="{mass!r}" diaginertia="{inertia}"/>
      <site name="flexor_insertion" pos="{fi}"/><site name="extensor_insertion" pos="{ei}"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="flexor"><site site="flexor_origin"/><site site="flexor_insertion"/></spatial>
    <spatial name="extensor"><site site="extensor_origin"/><site site="extensor_insertion"/></spatial>
  </tendon></mujoco>"""


def mujoco_spec(dt: float, integrator: str = "Euler") -> mujoco.MjSpec:
    """The MuJoCo twin of the arm, no actuators."""
    v = lambda x: " ".join(repr(float(c)) for c in x)  # noqa: E731 - every digit, as OpenSim has them
    return mujoco.MjSpec.from_string(MJCF.format(
        dt=dt, g=GRAVITY_M_S2, integrator=integrator, com=v(COM_M), mass=MASS_KG, inertia=v(INERTIA_KG_M2),
        fo=v(MUSCLES["flexor"]["origin"]), eo=v(MUSCLES["extensor"]["origin"]),
        fi=v(MUSCLES["flexor"]["insertion"]), ei=v(MUSCLES["extensor"]["insertion"])))


def hill_arm(case: str | None, path, dt: float, integrator: str = "Euler", linear_tendon: bool = True):
    """The MuJoCo twin's run of ``case`` with the muscles of ``path`` (from_osim; None: no muscles),
    steps of ``dt`` s, the excitation at each step's middle: rows as :func:`opensim_arm`'s, each the
    step's end (the tendon force from the SE stretch of the backward-Euler state, through the linear
    tendon's line or, with ``linear_tendon=False``, De Groote's curve, from_osim's default)."""
    spec = mujoco_spec(dt, integrator)
    if case is not None:
        hill_mj.from_osim(path, spec, linear_tendon=linear_tendon)
    m = spec.compile()
    d = mujoco.MjData(m)
    table = [hill_mj.muscle(m, name) for name in MUSCLES] if case is not None else []
    for mu in table:
        assert mu.activation == hill_mj.Activation.degroote2016()
        d.act[mu.activation_adr] = d.ctrl[mu.actuator] = CASES[case][mu.name][0](0.0)
    if table:
        hill_mj.equilibrate(m, d)
    every, n = round(RECORD_S / dt), round(DURATION_S / dt)
    rows = []
    with hill_mj.installed():
        for k in range(n + 1):
            if k % every == 0:
                mujoco.mj_fwdPosition(m, d)
                row = [float(d.qpos[0])]
                for mu in table:
                    p = MUSCLES[mu.name]
                    stretch = max(mu.se_length(d) * mu.length_scale_m - p["slack"], 0.0)
                    force = (p["F0"] * stretch / (E_T * p["slack"]) if linear_tendon else
                             p["F0"] * max(float(degroote_tendon_force(1.0 + stretch / p["slack"], E_T)), 0.0))
                    row += [force, float(d.act[mu.activation_adr]),
                            mu.length_m(d), mu.ce_length_m(d)]
                rows.append(row)
            if k == n:
                break
            for mu in table:
                d.ctrl[mu.actuator] = CASES[case][mu.name][0]((k + 0.5) * dt)
            mujoco.mj_step(m, d)
    return np.array(rows)


def _geometry(q: float, p: dict) -> tuple[float, float]:
    """The straight path from the muscle's origin to its insertion rotated by q: (length m, moment arm
    m = -dL/dq)."""
    c, s = math.cos(q), math.sin(q)
    (xi, yi, _), (xo, yo, _) = p["insertion"], p["origin"]
    dx, dy = xi * c - yi * s - xo, xi * s + yi * c - yo
    length = math.hypot(dx, dy)
    return length, -(dx * (-xi * s - yi * c) + dy * (xi * c - yi * s)) / length


def reference(case: str, tendon: str, fibres0_m: list[float]):
    """The arm's ODE solved by scipy (Radau, rtol 1e-10), written out here: I q'' = sum F_T r(q) -
    m g x_com cos(q) (I = I_zz + m x_com²), each fibre l' = vmax L_opt FV^-1((F_T/F0 - FP(l))/(A FL(l))),
    A' = De Groote's law at b 0.1, F_T the ``tendon`` curve ("degroote" or "linear") at L(q) - l; from
    rest at q = 0 with the fibres ``fibres0_m``: rows as :func:`opensim_arm`'s."""
    from scipy.integrate import solve_ivp

    from hill_mj.physics.curves import (degroote_force_length, degroote_force_velocity_inverse, degroote_passive,
                                degroote_tendon_force)

    names, u = list(MUSCLES), {n: CASES[case][n][0] for n in MUSCLES}
    inertia = INERTIA_KG_M2[2] + MASS_KG * COM_M[0] ** 2

    def tendon_force(p, length, l):
        strain = (length - l) / p["slack"] - 1.0
        unit = float(degroote_tendon_force(1.0 + strain, E_T)) if tendon == "degroote" else max(strain, 0.0) / E_T
        return p["F0"] * unit

    def rhs(t, y):
        q, torque = y[0], -MASS_KG * GRAVITY_M_S2 * COM_M[0] * math.cos(y[0])
        fibres, activations = [], []
        for i, name in enumerate(names):
            p, l, a = MUSCLES[name], y[2 + i], y[4 + i]
            length, arm = _geometry(q, p)
            force = tendon_force(p, length, l)
            torque += force * arm
            x = l / p["L_opt"]
            fv = (force / p["F0"] - float(degroote_passive(x))) / (a * float(degroote_force_length(x)))
            fibres.append(10.0 * p["L_opt"] * float(degroote_force_velocity_inverse(fv)))
            e = u[name](t)
            f, c = 0.5 * math.tanh(0.1 * (e - a)), 0.5 + 1.5 * a
            activations.append(((f + 0.5) / (0.015 * c) + c * (0.5 - f) / 0.06) * (e - a))
        return [y[1], torque / inertia, *fibres, *activations]

    times = np.arange(0.0, DURATION_S + 1e-9, RECORD_S)
    edges = [0.0, STEP_T0_S, STEP_T1_S, DURATION_S] if case == "step" else [0.0, DURATION_S]
    y0 = [0.0, 0.0, *fibres0_m, *(u[n](0.0) for n in names)]
    t_all, y_all = [], []
    for start, stop in zip(edges[:-1], edges[1:]):  # each piece of u(t) smooth
        grid = times[(times >= start - 1e-12) & (times < stop - 1e-12)]
        sol = solve_ivp(rhs, (start, stop), y0, method="Radau", t_eval=np.append(grid, stop), rtol=1e-10,
                        atol=1e-12, max_step=2e-3)
        assert sol.success, sol.message
        t_all.append(sol.t[:-1])
        y_all.append(sol.y[:, :-1])
        y0 = sol.y[:, -1]
    t_all.append([DURATION_S])
    y_all.append(y0[:, None])
    t, y = np.concatenate(t_all), np.concatenate(y_all, axis=1)
    rows = []
    for k in range(len(t)):
        row = [y[0, k]]
        for i, name in enumerate(names):
            length, _ = _geometry(y[0, k], MUSCLES[name])
            row += [tendon_force(MUSCLES[name], length, y[2 + i, k]), y[4 + i, k], length, y[2 + i, k]]
        rows.append(row)
    return np.array(rows)


#: Columns of a run's rows: the joint angle, then each muscle's (tendon force, activation, MTU length,
#: fibre length).
Q = 0
FORCE, ACTIVATION, LENGTH, FIBRE = ({n: 1 + 4 * i + k for i, n in enumerate(MUSCLES)} for k in range(4))


def test_the_twins_paths_have_the_same_lengths_and_moment_arms(tmp_path):
    osim = _opensim()
    opensim_arm(osim, "constant", tmp_path / "arm.osim")  # writes the model
    model = osim.Model(str(tmp_path / "arm.osim"))
    state = model.initSystem()
    coordinate = model.getCoordinateSet().get("elbow_coord_0")
    m = mujoco_spec(1e-3).compile()
    d = mujoco.MjData(m)
    for q in np.linspace(-1.0, 2.5, 8):
        coordinate.setValue(state, float(q))
        model.realizePosition(state)
        d.qpos[0] = q
        mujoco.mj_fwdPosition(m, d)
        jacobian = np.zeros((m.ntendon, m.nv))  # dL/dq of each tendon (MuJoCo keeps it sparse)
        mujoco.mju_sparse2dense(jacobian, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        for name in MUSCLES:
            muscle, t = model.getMuscles().get(name), mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, name)
            assert d.ten_length[t] == pytest.approx(muscle.getLength(state), abs=1e-15)
            # OpenSim's moment arm is -dL/dq
            assert -jacobian[t, 0] == pytest.approx(muscle.computeMomentArm(state, coordinate), abs=1e-12)
            assert _geometry(q, MUSCLES[name]) == pytest.approx((d.ten_length[t], -jacobian[t, 0]), abs=1e-15)


#: The free swing from q = 0 (no muscles), max |MuJoCo - OpenSim| over 1 s, rad: RK4 at 1 ms 7.4e-11 (the
#: same body, joint and gravity), Euler (semi-implicit, what the muscles need) 4.29e-3 at 1 ms and
#: 4.29e-4 at 0.1 ms (first order).
FREE_SWING_MEASURED = {("RK4", 1e-3): 7.4e-11, ("Euler", 1e-3): 4.29e-3, ("Euler", 1e-4): 4.29e-4}


def test_the_twins_swing_alike_without_muscles(tmp_path):
    q_os = opensim_arm(_opensim(), None, tmp_path / "free.osim")[:, Q]
    assert q_os.min() < -3.0  # it swung down through the vertical
    for (integrator, dt), measured in FREE_SWING_MEASURED.items():
        gap = np.max(np.abs(hill_arm(None, None, dt, integrator)[:, Q] - q_os))
        assert gap < (1e-8 if integrator == "RK4" else 1.15 * measured), (integrator, dt, gap)


#: Measured max |hill_mj - OpenSim| over each run: (joint angle rad, flexor's tendon force F0, extensor's
#: F0, activation), at dt 1 ms and 0.5 ms. The activation is within 1e-3 (at constant excitation it stays
#: at u, exactly; after the step it is the hold of u over the step, second order). The angle and forces
#: are the tendon curve: test_the_arms_gap_is_the_tendon_curve (the arm swings through 1.2 and 3 rad with
#: forces of 0.1-0.5 F0, where De Groote's toe stretches up to 0.01 slack lengths more than the line
#: through (e_T, F0), 1.9 mm of the flexor's moment arm of 4-5 cm).
ARM_MEASURED = {  # case: ((dq, dF flexor, dF extensor, dA) at 1 ms, the same at 0.5 ms)
    "constant": ((0.1321, 0.0205, 0.0121, 0.0), (0.1333, 0.0231, 0.0130, 0.0)),
    "step": ((0.0999, 0.1178, 0.0180, 2.42e-4), (0.0991, 0.1123, 0.0129, 6.0e-5)),
}


@pytest.mark.parametrize("dt", [1e-3, 5e-4], ids=["1ms", "0.5ms"])
@pytest.mark.parametrize("case", list(CASES))
def test_the_arm_follows_opensims_forward_simulation(tmp_path, case, dt):
    os_rows = opensim_arm(_opensim(), case, tmp_path / "arm.osim")
    mj_rows = hill_arm(case, tmp_path / "arm.osim", dt)
    assert np.ptp(os_rows[:, Q]) > 1.0  # it moved
    dq = np.max(np.abs(mj_rows[:, Q] - os_rows[:, Q]))
    df = [np.max(np.abs(mj_rows[:, FORCE[n]] - os_rows[:, FORCE[n]])) / MUSCLES[n]["F0"] for n in MUSCLES]
    da = max(np.max(np.abs(mj_rows[:, ACTIVATION[n]] - os_rows[:, ACTIVATION[n]])) for n in MUSCLES)
    want_q, want_flexor, want_extensor, want_a = ARM_MEASURED[case][0 if dt == 1e-3 else 1]
    assert dq < 1.15 * want_q, (dq, want_q)
    assert df[0] < 1.15 * want_flexor and df[1] < 1.15 * want_extensor, (df, want_flexor, want_extensor)
    assert da < 1e-3 and da <= 1.3 * want_a, (da, want_a)


@pytest.mark.parametrize("case", list(CASES))
def test_the_arms_gap_is_the_tendon_curve(tmp_path, case):
    """scipy on the arm's ODE (:func:`reference`) with De Groote's tendon reproduces OpenSim's run within
    1e-7 rad and 1e-4 N (measured 2.1e-9 rad, 3.6e-6 N); with hill_mj's linear tendon, from hill_mj's
    equilibrium, hill_mj's run within 2e-3 rad and 10 N at 0.5 ms (measured 1.3e-3 rad, 6.6 N; first order
    in dt: MuJoCo's Euler step, 2.6e-3 rad at 1 ms). The two references then differ by what separates
    hill_mj from OpenSim: 0.135 rad (constant excitation) and 0.098 rad (the step)."""
    os_rows = opensim_arm(_opensim(), case, tmp_path / "arm.osim")
    mj_rows = hill_arm(case, tmp_path / "arm.osim", 5e-4)
    degroote = reference(case, "degroote", [os_rows[0, FIBRE[n]] for n in MUSCLES])
    linear = reference(case, "linear", [mj_rows[0, FIBRE[n]] for n in MUSCLES])
    forces = list(FORCE.values())
    # the linear reference starts from hill_mj's own fibres: check them independently, at rest (v = 0, FV = 1)
    # on the line, F0 max(strain, 0)/e_T = F0 (A FL(l) + FP(l)) with A = u(0) (measured 5e-13 F0), so
    # neither side's start is only the other's
    from hill_mj.physics.curves import degroote_force_length, degroote_passive
    for name in MUSCLES:
        p, l = MUSCLES[name], mj_rows[0, FIBRE[name]] / MUSCLES[name]["L_opt"]
        strain = (_geometry(0.0, p)[0] - mj_rows[0, FIBRE[name]]) / p["slack"] - 1.0
        fibre = p["F0"] * (CASES[case][name][0](0.0) * float(degroote_force_length(l)) + float(degroote_passive(l)))
        assert p["F0"] * max(strain, 0.0) / E_T == pytest.approx(fibre, abs=1e-9 * p["F0"]), name
        assert mj_rows[0, FORCE[name]] == pytest.approx(fibre, abs=1e-9 * p["F0"]), name
    assert np.max(np.abs(degroote[:, Q] - os_rows[:, Q])) < 1e-7
    assert np.max(np.abs(degroote[:, forces] - os_rows[:, forces])) < 1e-4
    assert np.max(np.abs(linear[:, Q] - mj_rows[:, Q])) < 2e-3
    assert np.max(np.abs(linear[:, forces] - mj_rows[:, forces])) < 10.0
    tendon_gap = np.max(np.abs(linear[:, Q] - degroote[:, Q]))
    hill_gap = np.max(np.abs(mj_rows[:, Q] - os_rows[:, Q]))
    assert abs(hill_gap - tendon_gap) < 2e-3, (hill_gap, tendon_gap)  # the tendon accounts for the gap


#: With De Groote's tendon (from_osim's default), measured max |hill_mj - OpenSim| over each run: (joint angle
#: rad, flexor's tendon force F0, extensor's F0) at dt 1 ms and 0.5 ms; 0.1 ms gave 2.4e-4 / 2.2e-4 rad and
#: 0.10-0.27 % F0: first order in dt, MuJoCo's Euler step and the backward-Euler update, with no model gap left.
ARM_MEASURED_DEGROOTE_TENDON = {
    "constant": ((2.444e-3, 0.01038, 0.004071), (1.222e-3, 0.005218, 0.002028)),
    "step": ((2.199e-3, 0.02641, 0.0128), (1.104e-3, 0.01339, 0.006355)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_with_de_grootes_tendon_the_arm_follows_opensim_to_the_step_error(tmp_path, case):
    os_rows = opensim_arm(_opensim(), case, tmp_path / "arm.osim")
    gaps = []
    for k, dt in enumerate((1e-3, 5e-4)):
        mj_rows = hill_arm(case, tmp_path / "arm.osim", dt, linear_tendon=False)
        dq = np.max(np.abs(mj_rows[:, Q] - os_rows[:, Q]))
        df = [np.max(np.abs(mj_rows[:, FORCE[n]] - os_rows[:, FORCE[n]])) / MUSCLES[n]["F0"] for n in MUSCLES]
        want_q, want_flexor, want_extensor = ARM_MEASURED_DEGROOTE_TENDON[case][k]
        assert dq < 1.15 * want_q and df[0] < 1.15 * want_flexor and df[1] < 1.15 * want_extensor, (dt, dq, df)
        gaps.append(dq)
    assert 1.8 < gaps[0] / gaps[1] < 2.2  # halving the step halves the gap: the step's error, not the model's
