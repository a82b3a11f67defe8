"""The plant FMU: compliance, fmpy's command line, physics and faults through FMI."""
import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from plant_model.parameters import defaults
from tests.conftest import fmpy_cli

P = defaults()
STEP = 1e-3


def sim(fmu, stop, inputs=None, **start):
    """simulate_fmu with a structured input built from {name: function of time}."""
    t = np.round(np.arange(0, stop + STEP / 2, STEP), 9)
    inputs = inputs or {}
    dtype = [("time", "f8")] + [(n, "i4" if n.startswith("fault") else "f8") for n in inputs]
    u = np.zeros(len(t), dtype=dtype)
    u["time"] = t
    for n, f in inputs.items():
        u[n] = f(t)
    return simulate_fmu(str(fmu), stop_time=stop, step_size=STEP, output_interval=STEP,
                        input=u if inputs else None, start_values=start)


def test_fmpy_validate_reports_no_problems(plant_fmu):
    r = fmpy_cli("validate", str(plant_fmu))
    assert r.returncode == 0 and "No problems found" in r.stdout, r.stdout + r.stderr


def test_fmpy_simulate_cli_with_input_file(plant_fmu, tmp_path):
    t = np.arange(0, 1.0005, 0.001)
    rows = ["time,tau_m,fault_link_encoder"] + [f"{ti:.3f},{0.02 * math.sin(6 * ti):.6f},{int(ti >= 0.5)}"
                                                  for ti in t]
    (tmp_path / "in.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "out.csv"
    r = fmpy_cli("simulate", str(plant_fmu), "--input-file", str(tmp_path / "in.csv"),
                 "--output-file", str(out), "--stop-time", "1.0", "--step-size", "0.001")
    assert r.returncode == 0, r.stderr
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data["time"][-1] == pytest.approx(1.0)
    late = data[data["time"] > 0.6]
    assert np.ptp(late["theta_o"]) == 0.0 and np.ptp(late["theta_o_true"]) > 1e-3


@pytest.mark.parametrize("theta", [0.5, -0.8])
def test_static_equilibrium_under_gravity(plant_fmu, theta):
    """Constant torque tau settles to x = W l_c sin(theta_o) / (alpha k) = tau / (beta k)."""
    tau = P["beta"] * P["W"] * P["l_c"] * math.sin(theta) / P["alpha"]
    r = sim(plant_fmu, 12.0, {"tau_m": lambda t: np.full_like(t, tau)})
    end = r[-1]
    assert end["theta_o_true"] == pytest.approx(theta, abs=1e-4)
    expect = P["W"] * P["l_c"] * math.sin(end["theta_o_true"]) / (P["alpha"] * P["k"])
    assert end["x_true"] == pytest.approx(expect, rel=1e-4)
    assert end["x"] == pytest.approx(expect, abs=2 * P["pot_range"] / 2 ** P["pot_bits"] + 5 * P["pot_noise"])
    assert abs(end["omega_o_true"]) < 1e-4


def test_energy_balance_with_the_dampers_off(plant_fmu):
    tau = 0.01
    r = sim(plant_fmu, 5.0, {"tau_m": lambda t: np.full_like(t, tau)}, b=0.0, b_m=0.0, b_o=0.0,
            theta_o_start=0.6)
    work = tau * (r["theta_m_true"] - r["theta_m_true"][0])   # the only power source
    balance = r["energy_true"] - r["energy_true"][0] - work
    assert np.ptp(r["energy_true"]) > 0.05                    # energy really moves around
    assert np.abs(balance).max() < 1e-4 * np.abs(r["energy_true"]).max() + 1e-6


def _healthy_and_faulty(fmu, fault, mode=1, t_fault=0.5, stop=1.0):
    torque = {"tau_m": lambda t: 0.015 + 0.01 * np.sin(2 * np.pi * 2 * t)}
    base = sim(fmu, stop, torque, theta_o_start=0.4)
    faulty = sim(fmu, stop, dict(torque, **{f"fault_{fault}": lambda t: (t >= t_fault) * mode}),
                 theta_o_start=0.4)
    return base, faulty, int(round(t_fault / STEP))


@pytest.mark.parametrize("mode", [1, 2])
@pytest.mark.parametrize("sensor,signal", [("motor_encoder", "theta_m"), ("link_encoder", "theta_o")])
def test_encoder_faults(plant_fmu, sensor, signal, mode):
    base, bad, k = _healthy_and_faulty(plant_fmu, sensor, mode)
    assert np.array_equal(base[signal][:k + 1], bad[signal][:k + 1])   # acts from the next step
    after = bad[signal][k + 1:]
    expected = bad[signal][k] if mode == 1 else 0.0
    assert np.all(after == expected)
    assert np.ptp(bad[f"{signal}_true"][k + 1:]) > 1e-3                 # the mechanism still moves


def test_potentiometer_faults(plant_fmu):
    base, open_, k = _healthy_and_faulty(plant_fmu, "potentiometer", 1)
    assert np.all(open_["x"][k + 1:] == -P["pot_range"])
    _, seized, k = _healthy_and_faulty(plant_fmu, "potentiometer", 2)
    assert np.all(seized["x"][k + 1:] == seized["x"][k]) and np.ptp(seized["x_true"][k:]) > 1e-5


def test_broken_timing_belt_frees_the_link_and_relaxes_the_spring(plant_fmu):
    base, bad, k = _healthy_and_faulty(plant_fmu, "timing_belt")
    tau_relax = P["b"] / P["k"]
    j = k + int(10 * tau_relax / STEP)
    assert abs(bad["x_true"][j]) < 1e-3 * abs(bad["x_true"][k])
    assert np.all(bad["F_true"][k + 1:] == 0.0)
    # the link now swings as a free pendulum: below its loaded trajectory
    assert bad["theta_o_true"][-1] < base["theta_o_true"][-1] - 0.1


def test_broken_cable_removes_the_motor_torque(plant_fmu):
    base, bad, k = _healthy_and_faulty(plant_fmu, "cable")
    assert np.all(bad["tau_act_true"][k + 1:] == 0.0)
    assert np.all(base["tau_act_true"][k + 1:] > 0.0)
    assert abs(bad["theta_o_true"][-1] - base["theta_o_true"][-1]) > 0.05


def test_unexpected_external_torque_moves_the_link(plant_fmu):
    torque = lambda t: np.full_like(t, 0.01)
    base = sim(plant_fmu, 1.0, {"tau_m": torque})
    push = sim(plant_fmu, 1.0, {"tau_m": torque, "tau_ext": lambda t: (t >= 0.5) * 1.5})
    k = 500
    assert np.array_equal(base["theta_o_true"][:k + 1], push["theta_o_true"][:k + 1])
    assert push["theta_o_true"][-1] - base["theta_o_true"][-1] > 0.05


def test_bad_parameter_is_refused_with_its_name(plant_fmu):
    log = []
    with pytest.raises(FMICallException):
        simulate_fmu(str(plant_fmu), stop_time=0.01, start_values={"k": -5.0},
                     logger=lambda *a: log.append(a[-1].decode()), debug_logging=True)
    assert any("'k'" in m and "physical range" in m for m in log), log


def test_nan_torque_ends_the_step_with_an_error_naming_the_input(plant_fmu):
    log = []
    with pytest.raises(FMICallException, match="fmi2DoStep"):
        sim_log = simulate_fmu(str(plant_fmu), stop_time=0.1, step_size=STEP,
                               input=np.array([(0.0, 0.0), (0.05, math.nan), (0.1, math.nan)],
                                              dtype=[("time", "f8"), ("tau_m", "f8")]),
                               logger=lambda *a: log.append(a[-1].decode()), debug_logging=True)
    assert any("tau_m" in m and "not finite" in m for m in log), log
