"""Adding Hill muscles with MjSpec and reading them back from compiled models."""

import mujoco
import numpy as np
import pytest

import hill_mj
from conftest import one_muscle_model, slider_spec
from hill_mj import ModelError, ParameterError
from hill_mj.engine.model import NUMERIC_PREFIX, TAG


def test_layout(params):
    m = one_muscle_model(params)
    (mu,) = hill_mj.muscles(m)
    assert mu.name == "m" and mu.params == params and mu.length_ref_L0 == 1.0
    assert m.nu == 1 and m.actuator(mu.actuator).name == "m"  # one actuator per muscle
    assert m.actuator_dyntype[0] == mujoco.mjtDyn.mjDYN_USER and m.actuator_dynprm[0, 0] == TAG
    assert m.na == 2 and (mu.heat_adr, mu.ce_adr) == (0, 1) and mu.activation_adr == -1
    assert tuple(m.actuator_forcerange[0]) == (-hill_mj.engine.model.FORCE_LIMIT, 0.0)  # tension only


def test_layout_with_activation(params):
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0", activation=hill_mj.Activation(0.01, 0.04))
    m = spec.compile()
    (mu,) = hill_mj.muscles(m)
    assert m.nu == 1 and m.na == 3 and (mu.activation_adr, mu.heat_adr, mu.ce_adr) == (0, 1, 2)
    assert m.actuator_ctrllimited[0] and tuple(m.actuator_ctrlrange[0]) == (0.0, 1.0)
    assert mu.ce_length_ref_L0 == pytest.approx(params.Lce0_L0, rel=1e-15)


def test_parameters_survive_an_xml_round_trip(params):
    # MjSpec.to_xml writes 6 significant digits; the saved model must still be a consistent muscle.
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0", length_ref_L0=1.0 / 3.0 + 0.5)
    again = mujoco.MjModel.from_xml_string(spec.to_xml())
    (mu,) = hill_mj.muscles(again)
    for field, value in params.as_dict().items():
        assert getattr(mu.params, field) == pytest.approx(value, rel=5e-6), field
    assert mu.length_ref_L0 == pytest.approx(1.0 / 3.0 + 0.5, rel=5e-6)
    # The callback's SE force and MuJoCo's are then the same numbers.
    assert mu.params.alpha_mN_mm2_per_L0 == -again.actuator_gainprm[mu.actuator, 0]
    assert again.actuator_forcerange[mu.actuator, 1] == 0.0  # tension only, still


def test_unknown_tendon_lists_the_tendons(params):
    with pytest.raises(ModelError, match=r"tendon 'nope' not in the model; its tendons are: 'mtu0'"):
        hill_mj.add_muscle(slider_spec(1), params, name="m", tendon="nope")


def test_duplicate_name(params):
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0")
    with pytest.raises(ModelError, match="actuator name 'm' is empty or already in the model"):
        hill_mj.add_muscle(spec, params, name="m", tendon="mtu0")


def test_reference_length_must_exceed_slack_length(params):
    with pytest.raises(ParameterError, match=r"length_ref_L0 = 0.2 must be finite and longer than the SE slack"):
        hill_mj.add_muscle(slider_spec(1), params, name="m", tendon="mtu0", length_ref_L0=0.2)


def test_params_type_checked():
    with pytest.raises(TypeError, match="params must be a HillParams"):
        hill_mj.add_muscle(slider_spec(1), {"P0": 1}, name="m", tendon="mtu0")


def test_edited_gain_is_detected(params):
    m = one_muscle_model(params)
    m.actuator_gainprm[0, 0] *= 2
    with pytest.raises(ModelError, match=r"Hill muscle 'm': gainprm\[0\] = .* do not match alpha"):
        hill_mj.muscles(m)


def test_edited_kernel_constants_are_detected(params):
    m = one_muscle_model(params)
    m.actuator_dynprm[0, 3] *= 2  # b, in the callback's copy only
    with pytest.raises(ModelError, match=r"the constants in its actuator's dynprm, gainprm and biasprm do not match"):
        hill_mj.muscles(m)
    m = one_muscle_model(params)
    m.actuator_biasprm[0, 3] *= 2  # the heat rate h
    with pytest.raises(ModelError, match=r"do not match its numeric"):
        hill_mj.muscles(m)


def test_changed_dynamics_type_is_detected(params):
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0")
    spec.actuator("m").dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR
    spec.actuator("m").actdim = -1
    with pytest.raises(ModelError, match="must act on a tendon with dyntype user, actdim 2"):
        hill_mj.muscles(spec.compile())


def test_replace_turns_an_actuator_into_the_muscle_in_place(params):
    spec = slider_spec(1)
    spec.add_actuator(name="first", trntype=mujoco.mjtTrn.mjTRN_TENDON, target="mtu0")
    spec.add_actuator(name="m", trntype=mujoco.mjtTrn.mjTRN_TENDON, target="mtu0", gear=[2, 0, 0, 0, 0, 0])
    spec.add_actuator(name="last", trntype=mujoco.mjtTrn.mjTRN_TENDON, target="mtu0")
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0", replace=True)
    m = spec.compile()
    assert [m.actuator(i).name for i in range(m.nu)] == ["first", "m", "last"]
    assert hill_mj.muscle(m, "m").actuator == 1 and m.actuator_gear[1, 0] == 1.0
    with pytest.raises(ModelError, match="replace=True, but the model has no actuator 'x' to replace"):
        hill_mj.add_muscle(spec, params, name="x", tendon="mtu0", replace=True)


def test_wrong_numeric_size_is_detected(params):
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0")
    spec.numeric(NUMERIC_PREFIX + "m").data = [1.0, 2.0]
    with pytest.raises(ModelError, match=r"numeric 'hill_mj/m' has 2 values"):
        hill_mj.muscles(spec.compile())


def test_missing_actuator_is_detected(params):
    spec = slider_spec(1)
    hill_mj.add_muscle(spec, params, name="m", tendon="mtu0")
    spec.delete(spec.actuator("m"))
    with pytest.raises(ModelError, match="actuator 'm' is missing"):
        hill_mj.muscles(spec.compile())


def test_unknown_muscle_lists_the_muscles(params):
    with pytest.raises(ModelError, match=r"no Hill muscle 'x' in the model; its Hill muscles are: 'm'"):
        hill_mj.muscle(one_muscle_model(params), "x")


def test_model_without_hill_muscles():
    m = slider_spec(1).compile()
    assert hill_mj.muscles(m) == ()


def test_rig_model_has_rest_key(params):
    from hill_mj.models import mtu

    m = mtu.compile_model(params)
    assert m.nkey == 1 and m.key(mtu.REST_KEY).qpos[0] == 1.0
    np.testing.assert_array_equal(m.key(mtu.REST_KEY).act, np.zeros(m.na))


def test_relax_and_equilibrate_take_one_name_as_a_string():
    # one muscle selection for both (hill_mj.engine.model.selected_muscles): "m0" is the muscle m0, not the
    # letters m and 0
    from conftest import slider_spec

    spec = slider_spec(2)
    for i in range(2):
        hill_mj.add_muscle(spec, hill_mj.preset("edl"), name=f"m{i}", tendon=f"mtu{i}")
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[:] = [0.97, 0.98]
    hill_mj.relax(m, d, "m0")
    mu0, mu1 = hill_mj.muscles(m)
    assert d.act[mu0.ce_adr] == hill_mj.engine.model.rest_shortening(mu0, mu0.length(d)) != 0.0
    assert d.act[mu1.ce_adr] == 0.0  # the other muscle left alone
    with pytest.raises(hill_mj.ModelError, match=r"equilibrate: no Hill muscle 'm9' in the model"):
        hill_mj.equilibrate(m, d, "m9")
