"""The parameter type: published presets, derived quantities, and a clear error for every bad value."""

import math

import pytest

import hill_mj
from hill_mj import HillParams, ParameterError


def test_soleus_is_barclay_1993():
    p = HillParams.soleus()
    assert (p.P0_mN_mm2, p.b_L0_s, p.k_mW_g) == (227.6, 0.34, 26.8)
    assert p.a_rel == pytest.approx(0.142, rel=1e-15)
    assert p.Vmax_L0_s == pytest.approx(0.34 / 0.142, rel=1e-15)


def test_edl_is_barclay_1993():
    p = HillParams.edl()
    assert (p.P0_mN_mm2, p.b_L0_s, p.k_mW_g) == (172.2, 1.97, 134.2)
    assert p.a_rel == pytest.approx(0.340, rel=1e-15)


def test_holmes2006():
    p = HillParams.holmes2006()
    assert p.a_mN_mm2 == 37.24 and p.b_L0_s == 0.325
    assert p.P0_mN_mm2 == pytest.approx(37.24 / 0.257, rel=1e-15)
    # k = a/25 in Holmes's stress·L0/s, i.e. kW/m³.
    assert p.k_power_density == pytest.approx(37.24 / 25, rel=1e-14)


@pytest.mark.parametrize("name", list(hill_mj.PRESETS))
def test_common_series_elastic_element(name):
    p = hill_mj.preset(name)
    assert p.alpha_mN_mm2_per_L0 == pytest.approx(p.P0_mN_mm2 / 0.1, rel=1e-15)
    assert p.Lse0_L0 == 0.3 and p.Lce0_L0 == pytest.approx(0.7, rel=1e-15)
    assert p.density_kg_m3 == 1060.0


def test_replace_accepts_symbols_and_names():
    p = HillParams.soleus().replace(b=0.5, k_mW_g=10.0)
    assert p.b_L0_s == 0.5 and p.k_mW_g == 10.0 and p.P0_mN_mm2 == 227.6


BAD = [
    ({"P0_mN_mm2": 0.0}, r"P0_mN_mm2 = 0.0 mN/mm² is not allowed: it must be positive"),
    ({"P0_mN_mm2": -5.0}, r"P0_mN_mm2 = -5.0"),
    ({"a_mN_mm2": math.inf}, r"a_mN_mm2 = inf mN/mm² is not allowed"),
    ({"b_L0_s": math.nan}, r"b_L0_s = nan L0/s is not allowed"),
    ({"b_L0_s": -1.0}, r"b_L0_s = -1.0 L0/s is not allowed: it must be positive and finite"),
    ({"alpha_mN_mm2_per_L0": 0.0}, r"alpha_mN_mm2_per_L0 = 0.0"),
    ({"k_mW_g": -0.1}, r"k_mW_g = -0.1 mW/g is not allowed: it must be zero or positive"),
    ({"Lse0_L0": 0.0}, r"Lse0_L0 = 0.0 L0 is not allowed: it must be strictly between 0 and 1"),
    ({"Lse0_L0": 1.0}, r"Lse0_L0 = 1.0 L0"),
    ({"density_kg_m3": 0.0}, r"density_kg_m3 = 0.0 kg/m³"),
    ({"b_L0_s": "fast"}, r"b_L0_s = 'fast' is not a number"),
    ({"b_L0_s": True}, r"b_L0_s = True"),
    ({"alpha_mN_mm2_per_L0": 300.0}, r"too soft: at P0 the SE would stretch by P0/alpha"),
]


@pytest.mark.parametrize("change, match", BAD)
def test_bad_values_are_refused(change, match):
    with pytest.raises(ParameterError, match=match):
        HillParams.soleus().replace(**change)


def test_unknown_parameter_lists_the_allowed():
    with pytest.raises(ParameterError, match=r"unknown Hill parameter 'c'; allowed: P0 \(P0_mN_mm2, mN/mm²\)"):
        HillParams.soleus().replace(c=1.0)


def test_unknown_preset_lists_the_presets():
    with pytest.raises(ParameterError, match="unknown fiber preset 'gastroc'; choose one of: soleus, edl, holmes2006"):
        hill_mj.preset("gastroc")


def test_frozen():
    with pytest.raises(AttributeError):
        HillParams.soleus().b_L0_s = 1.0


def test_parameter_file_round_trip(tmp_path):
    from hill_mj.physics.params import load_params, save_params

    p = HillParams.edl().replace(b=1.234567890123)
    path = save_params(p, tmp_path / "p.json", name="test", source="a test", extra={"note": 1})
    assert load_params(path) == p


@pytest.mark.parametrize(
    "text, match",
    [
        ("not json", "invalid JSON"),
        ('{"hill_mj_params": 2, "params": {}}', "is not a hill_mj parameter file of version 1"),
        ('{"hill_mj_params": 1, "params": {"P0_mN_mm2": 1}}', "missing Lse0_L0, a_mN_mm2"),
    ],
)
def test_bad_parameter_files(tmp_path, text, match):
    from hill_mj.physics.params import load_params

    path = tmp_path / "p.json"
    path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        load_params(path)


def test_parameter_file_values_are_validated(tmp_path):
    import json

    from hill_mj.physics.params import load_params, save_params

    path = save_params(HillParams.soleus(), tmp_path / "p.json", name="x", source="y")
    doc = json.loads(path.read_text())
    doc["params"]["b_L0_s"] = -1
    path.write_text(json.dumps(doc))
    with pytest.raises(ParameterError, match=r"p.json': HillParams.b_L0_s = -1 L0/s is not allowed"):
        load_params(path)
