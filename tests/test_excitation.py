"""The excitation a Hill muscle's update reads (hill_mj.engine.actuator.excitation): its ctrl, at its ctrl address,
clamped to its ctrlrange where it is ctrllimited (unless mjDSBL_CLAMPCTRL), then to [0, 1], as MuJoCo's own muscle
sees it (mj_fwdActuation clamps ctrl, mju_muscleDynamics clips it). MyoSuite's legacy elbows limit their muscles'
ctrl to [0.001, 1]: there the native muscles activate at ctrl 0, and a conversion that read ctrl unclamped stayed
at activation 0 (0.1-0.2 % of the joint range off with a rigid tendon)."""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pytest

import hill_mj
from hill_mj.limbs.convert import convert_muscles

NATIVE = """
<mujoco>
  <option timestep="0.002" gravity="0 0 0"/>
  <worldbody>
    <body><joint name="j" type="slide" axis="0 0 1" range="-0.5 0.5" armature="1e9"/><geom size="0.01" mass="1"/>
      <site name="s"/></body>
    <site name="o" pos="0 0 0.3"/>
  </worldbody>
  <tendon><spatial name="t"><site site="o"/><site site="s"/></spatial></tendon>
  <actuator>
    <motor name="first" joint="j" ctrlrange="-1 1"/>
    <muscle name="m" tendon="t" force="100" lengthrange="0.25 0.34" ctrlrange="RANGE"/>
  </actuator>
</mujoco>
"""


def _pair(ctrlrange: str, strain: float = 0.0) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    text = NATIVE.replace("RANGE", ctrlrange)
    spec = mujoco.MjSpec.from_string(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        convert_muscles(spec, tendon_strain=strain)
    return mujoco.MjModel.from_xml_string(text), spec.compile()


def _run(m: mujoco.MjModel, u: np.ndarray, engine: str = "compiled") -> tuple[np.ndarray, np.ndarray]:
    d = mujoco.MjData(m)
    acts, forces = [], []
    with hill_mj.installed(engine, on_fault="raise"):
        for k in range(len(u)):
            d.ctrl[1] = u[k]
            mujoco.mj_step(m, d)
            acts.append(d.act[0])
            forces.append(d.actuator_force[1])
    return np.array(acts), np.array(forces)


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_converted_muscle_sees_its_ctrl_clamped_to_its_ctrlrange_as_mujocos_does(engine):
    # ctrl from -0.5 to 1.5 against ctrlrange [0.2, 0.6]: both activations follow the clamped excitation
    native, hill = _pair("0.2 0.6")
    assert tuple(hill.actuator_ctrlrange[1]) == (0.2, 0.6)  # the conversion keeps the native ctrlrange
    u = np.concatenate([np.full(100, -0.5), np.full(100, 1.5), np.linspace(-0.5, 1.5, 100)])
    a_native, f_native = _run(native, u)
    a_hill, f_hill = _run(hill, u, engine)
    np.testing.assert_array_equal(a_hill, a_native)  # MuJoCo's own activation step, bit for bit
    assert 0.19 < a_native[99] <= 0.2 and 0.59 < a_native[199] <= 0.6
    np.testing.assert_allclose(f_hill, f_native, rtol=0, atol=1e-12 * 100)  # the rigid tendon: MuJoCo's force


def test_the_legacy_lower_bound_activates_the_muscle_at_ctrl_0():
    native, hill = _pair("0.001 1")
    a_native, _ = _run(native, np.zeros(200))
    a_hill, _ = _run(hill, np.zeros(200))
    assert a_native[-1] == pytest.approx(0.001, rel=1e-3)
    np.testing.assert_array_equal(a_hill, a_native)


def test_with_clamping_disabled_the_ctrl_is_only_clipped_to_0_1():
    native, hill = _pair("0.2 0.6")
    for m in (native, hill):
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL
    u = np.full(300, 0.9)
    a_native, _ = _run(native, u)
    a_hill, _ = _run(hill, u)
    assert a_native[-1] > 0.85  # beyond the 0.6 the range would allow
    np.testing.assert_array_equal(a_hill, a_native)


def test_a_muscle_whose_activation_follows_its_excitation_reports_the_clamped_one():
    spec = mujoco.MjSpec.from_string(NATIVE.replace("RANGE", "0 1"))
    spec.delete(spec.actuator("m"))
    hill_mj.attach_muscle(spec, name="m", tendon="t", fiber="edl", max_force_N=100.0, optimal_length_m=0.2,
                          tendon_slack_length_m=0.1, activation=hill_mj.EXCITATION, curves="mujoco", implicit=True)
    spec.actuator("m").ctrlrange = [0.1, 0.3]
    m = spec.compile()
    mu = hill_mj.muscle(m, "m")
    assert mu.ctrl_range == (0.1, 0.3) and mu.ctrl_adr == 1
    d = mujoco.MjData(m)
    for u, want in ((0.0, 0.1), (0.2, 0.2), (0.9, 0.3), (-2.0, 0.1)):
        d.ctrl[1] = u
        assert mu.activation_level(d) == want and mu.excitation(d) == want
