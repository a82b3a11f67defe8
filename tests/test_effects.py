"""Each optional physical effect: off by default, and when on it changes what it should."""
import math

import numpy as np
import pytest
import sympy as sp

from plant_model.bondgraph import BELT_VARIANTS, apvsea, derive
from plant_model.effects import EFFECTS, active
from plant_model.parameters import defaults
from plant_model.plant import APVSEAPlant
from plant_model.units import UnitError, all_units, check_rates, dimension

DT = 1e-3


def run(params, seconds, torque, theta0=0.0, tau_h=lambda t: 0.0):
    pl = APVSEAPlant(params, theta_o0=theta0)
    rows = []
    for i in range(int(round(seconds / DT))):
        t = i * DT
        read = pl.step(DT, torque(t, pl), tau_h(t))
        rows.append((*pl.X, *read, pl.tau_act))
    return pl, np.array(rows)


def hold(pl):
    return pl.params["beta"] * pl.params["k"] * pl.equilibrium(0.4)[4]


def test_all_effects_off_by_default():
    assert active(defaults()) == []
    for e in EFFECTS:
        assert all(defaults()[p] == 0.0 for p in e.params[:1])


@pytest.mark.parametrize("variant", BELT_VARIANTS)
def test_state_equations_pass_the_units_check(variant):
    check_rates(derive(apvsea(variant)))


def test_units_check_catches_the_papers_eq_6():
    s = {n: sp.Symbol(n) for n in ("W", "l_c", "k", "alpha")}
    assert dimension(s["W"] * s["l_c"] / s["k"], all_units()) == (0, 2, 0)          # m^2, not m
    assert dimension(s["W"] * s["l_c"] / (s["alpha"] * s["k"]), all_units()) == (0, 1, 0)
    with pytest.raises(UnitError):
        dimension(s["W"] + s["k"], all_units())


def test_coulomb_friction_at_the_link_dissipates_a_free_swing():
    torque = lambda t, pl: hold(pl)
    kick = lambda t: 0.5 if t < 0.1 else 0.0              # a human push starts the swing
    _, base = run({}, 3.0, torque, theta0=0.4, tau_h=kick)
    _, fric = run({"tau_c_link": 0.05}, 3.0, torque, theta0=0.4, tau_h=kick)
    swing = lambda r: np.ptp(r[1000:1500, 2])
    assert swing(base) > 0.01
    assert swing(fric) < 0.5 * swing(base)


def test_coulomb_friction_at_the_screw_holds_the_motor_against_a_small_torque():
    F_c = 20.0
    small = 0.5 * defaults()["beta"] * F_c                      # half the breakaway torque
    _, base = run({"b": 100.0}, 0.5, lambda t, pl: small)
    _, fric = run({"F_c_screw": F_c}, 0.5, lambda t, pl: small)
    assert abs(fric[-1, 0]) < 0.02 * abs(base[-1, 0])


def test_cubic_stiffening_shortens_the_static_deflection():
    p = defaults()
    k3 = 5e9
    pl = APVSEAPlant({"k3": k3})
    x = pl.equilibrium(1.0)[4]
    load = p["W"] * p["l_c"] * math.sin(1.0) / p["alpha"]
    assert p["k"] * x + k3 * x ** 3 == pytest.approx(load, rel=1e-9)
    assert x < 0.95 * load / p["k"]


def test_backlash_lets_the_motor_move_without_the_link():
    """At the bottom (no gravity load) a small motor oscillation inside the gap leaves the link
    almost still; with a rigid belt the link follows it."""
    gap = 0.05
    amp = 4e-4
    torque = lambda t, pl: amp * math.sin(2 * math.pi * 3 * t)
    _, rigid = run({}, 2.0, torque)
    _, bl = run({"backlash": gap}, 2.0, torque)
    assert np.ptp(rigid[500:, 2]) > 10 * np.ptp(bl[500:, 2])
    assert np.ptp(bl[500:, 0]) > 0.5 * np.ptp(rigid[500:, 0])        # the motor still moves


def test_potentiometer_delay_shifts_the_reading():
    d = 0.02
    torque = lambda t, pl: hold(pl) + 0.01 * math.sin(2 * math.pi * 2 * t)
    _, r = run({"pot_delay": d, "pot_noise": 0.0}, 2.0, torque, theta0=0.4)
    x_true, x_read = r[:, 4], r[:, 8]
    lag = int(round(d / DT))
    q = 2 * defaults()["pot_range"] / 2 ** defaults()["pot_bits"]
    assert np.abs(x_read[lag + 10:] - x_true[10:-lag]).max() <= q
    assert np.abs(x_read[lag + 10:] - x_true[lag + 10:]).max() > 5 * q


def test_torque_saturation_clips_the_applied_torque():
    _, r = run({"tau_max": 0.01}, 0.2, lambda t, pl: 0.05 * math.sin(20 * t))
    assert np.abs(r[:, 9]).max() == pytest.approx(0.01)
    _, free = run({}, 0.2, lambda t, pl: 0.05 * math.sin(20 * t))
    assert np.abs(free[:, 9]).max() > 0.04


def test_potentiometer_spikes_have_the_declared_rate_size_and_seed():
    """Single-sample spikes of +-pot_spike_amp at pot_spike_rate [1/s], either sign, seeded;
    off by default, and switching them on leaves the Gaussian noise sequence as it was."""
    from plant_model.sensors import Potentiometer
    amp, rate, n = 1e-4, 50.0, 40000
    pot = Potentiometer(0.01, 12, 2e-6, 0.0, 5, spike_rate=rate, spike_amp=amp)
    quiet = Potentiometer(0.01, 12, 2e-6, 0.0, 5)
    r = np.array([pot.read(1e-3, 0, 1e-3) for _ in range(n)])
    r0 = np.array([quiet.read(1e-3, 0, 1e-3) for _ in range(n)])
    d = r - r0
    hits = np.abs(d) > 0.5 * amp
    assert abs(hits.sum() - rate * n * 1e-3) < 4 * math.sqrt(rate * n * 1e-3)
    assert np.all(np.abs(np.abs(d[hits]) - amp) <= pot.q)            # the declared size, quantised
    assert abs(np.mean(d[hits] > 0) - 0.5) < 0.1
    np.testing.assert_array_equal(r[~hits], r0[~hits])                # the noise is untouched
    again = Potentiometer(0.01, 12, 2e-6, 0.0, 5, spike_rate=rate, spike_amp=amp)
    np.testing.assert_array_equal(r, [again.read(1e-3, 0, 1e-3) for _ in range(n)])
    assert APVSEAPlant().pot._spikes is None             # off by default (same stream as the C
    # FMU's: tests/test_me_fmu.py::test_potentiometer_spikes_are_the_python_plants)
