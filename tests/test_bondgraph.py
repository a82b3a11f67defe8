import pytest
import sympy as sp

from plant_model.bondgraph import BELT_VARIANTS, SPRING_BOND, Bond, BondGraph, Element, apvsea, assign_causality, derive


@pytest.mark.parametrize("variant", BELT_VARIANTS)
def test_every_storage_gets_integral_causality(variant):
    bg = apvsea(variant)
    caus = assign_causality(bg)
    assert caus.derivative == []
    assert set(caus.effort_from) == {b.number for b in bg.bonds}


def test_rigid_graph_gives_the_two_inertia_sea():
    eq = derive(apvsea("rigid"))
    s = eq.symbols
    F = s["k"] * s["x"] + s["k3"] * s["x"] ** 3 + s["b"] * (s["beta"] * s["omega_m"] - s["alpha"] * s["omega_o"])
    over, under = sp.Max(s["theta_o"] - s["theta_stop"], 0), sp.Min(s["theta_o"] + s["theta_stop"], 0)
    stop = s["k_stop"] * (over + under) + s["b_stop"] * s["omega_o"] * (over - under)
    link = (s["alpha"] * F - s["b_o"] * s["omega_o"] - s["W"] * s["l_c"] * sp.sin(s["theta_o"])
            - s["tau_c_link"] * sp.tanh(s["omega_o"] / s["omega_s"]) - stop + s["tau_h"] + s["tau_ext"]) / s["I_o"]
    assert sp.simplify(eq.rates["omega_o"] - link) == 0
    assert sp.simplify(eq.rates["x"] - (s["beta"] * s["omega_m"] - s["alpha"] * s["omega_o"])) == 0


def test_broken_belt_sheds_the_spring_force():
    eq = derive(apvsea("broken"))
    assert eq.effort[SPRING_BOND] == 0          # the 0_s junction's force
    assert "alpha" not in str(eq.rates["omega_o"])


def test_malformed_graph_is_refused():
    bg = BondGraph("bad", (Element("I1", "I", "J_m", state="w"), Element("j", "1")),
                   (Bond(1, "j", "I1"), Bond(2, "j", "I1")))
    with pytest.raises(ValueError, match="I1"):
        bg.validate()
