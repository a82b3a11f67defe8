import math

import pytest

from plant_model.parameters import BY_NAME, PARAMETERS, ParameterError, resolve


def test_defaults_are_inside_their_ranges_and_documented():
    for p in PARAMETERS:
        assert p.check(p.default) == p.default
        assert p.unit and p.source and p.description


@pytest.mark.parametrize("name,value", [("k", -5.0), ("I_o", 0.0), ("J_m", math.nan), ("b", math.inf),
                                        ("alpha", 0.0), ("enc_m_cpr", 10.5), ("W", "heavy")])
def test_out_of_range_values_are_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        resolve({name: value})


def test_unknown_parameter_is_named():
    with pytest.raises(ParameterError, match="'stiffness'"):
        resolve({"stiffness": 1.0})


def test_backlash_needs_damper():
    with pytest.raises(ParameterError, match="'b'"):
        resolve({"backlash": 0.01, "b": 0.0})


def test_plant_parameter_names_match_design():
    for name in ("J_m", "b_m", "beta", "alpha", "k", "b", "I_o", "b_o", "W", "l_c"):
        assert BY_NAME[name].group == "plant"
