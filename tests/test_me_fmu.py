"""The compiled plant FMU (APVSEA_Plant_ME.fmu, FMI 2.0 ME + CS) against the pythonfmu plant.

Tolerances, and why:
* CS interface vs the pythonfmu plant: bit-equal states and readings.  Both run the same
  generated sub-step (same expressions, same operation order, same libm), so any difference
  is a bug, not round-off.
* ME with CVode (rtol 1e-10) vs the pythonfmu plant at h_int = 0.125 ms, over 5 s with timing
  belt 02 broken at 2.5 s: link angle 2e-6 rad (0.005 link-encoder counts), motor angle 1e-5 rad,
  spring compression 2e-7 m (0.04 potentiometer LSB), speeds 2e-5 / 5e-5 rad/s.  Measured:
  3.2e-7, 1.8e-6, 3.8e-8, 2.9e-6, 8.9e-6, so the bounds keep a margin of about 5.  What is left
  is the fixed-step midpoint rule's O(h^2) error: halving h_int divides it by about 4 (asserted).
* readings: one count/LSB apart at most where the two true states straddle a quantisation edge.
* noise: both plants draw the potentiometer noise from the same counter-based splitmix64 stream
  with Box-Muller (plant_model.sensors.noise_uniforms): same seed, bit-equal readings through
  the CS interface (before, numpy's generator against xoshiro256**: 2266 of 5001 readings of
  a 5 s staircase run differed, by up to 3 LSB).
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from fmus.build_me import CompilerNotFoundError, build_plant_me, find_compiler
from plant_model.parameters import defaults
from tests.conftest import assert_same_bits, fmpy_cli

P = defaults()
STEP = 1e-3
STOP = 5.0
T_FAULT = 2.5
Q_ENC_M = 2 * math.pi / P["enc_m_cpr"]
Q_ENC_O = 2 * math.pi / P["enc_o_cpr"]
Q_POT = 2 * P["pot_range"] / 2 ** P["pot_bits"]
STATES = ("theta_m_true", "omega_m_true", "theta_o_true", "omega_o_true", "x_true")
TOL_ME = {"theta_m_true": 1e-5, "omega_m_true": 5e-5, "theta_o_true": 2e-6, "omega_o_true": 2e-5,
          "x_true": 2e-7}

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler")


@pytest.fixture(scope="module")
def me_fmu(fmu_dir) -> Path:
    return build_plant_me(fmu_dir)


def staircase(stop=STOP, fault=None, t_fault=T_FAULT, period=0.05, amplitude=0.01, theta0=0.4):
    """Piecewise-constant inputs (changes every ``period`` [s] as duplicate rows), so that ME
    (fmpy interpolates) and CS (zero-order hold) see the same signal."""
    hold = P["beta"] * P["W"] * P["l_c"] * math.sin(theta0) / P["alpha"]
    t_ch = np.round(np.arange(0.0, stop + 1e-9, period), 9)
    tau = lambda t: hold + amplitude * math.sin(2 * math.pi * t) + 0.5 * amplitude * math.sin(2 * math.pi * 3.3 * t)
    name = fault or "fault_cable"
    rows = []
    for i, t in enumerate(t_ch):
        for s in ((t_ch[i - 1],) if i else ()) + (t,):
            rows.append((t, tau(s), 0.05 * math.sin(3 * s), int(fault is not None and s >= t_fault)))
    return np.array(rows, dtype=[("time", "f8"), ("tau_m", "f8"), ("tau_h", "f8"), (name, "i4")])


def run_cs(fmu, u, stop=STOP, **start):
    kind = {"fmi_type": "CoSimulation"} if "Plant_ME" in str(fmu) else {}
    return simulate_fmu(str(fmu), stop_time=stop, step_size=STEP, output_interval=STEP, input=u,
                        start_values=start, **kind)


def run_me(fmu, u, stop=STOP, rtol=1e-10, output=None, **start):
    return simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=stop, output_interval=STEP,
                        relative_tolerance=rtol, record_events=False, input=u, start_values=start, output=output)


START = dict(theta_o_start=0.4, pot_noise=0.0)


@pytest.fixture(scope="module")
def belt_runs(me_fmu, plant_fmu):
    u = staircase(fault="fault_timing_belt")
    return {"me": run_me(me_fmu, u, **START),
            "py": run_cs(plant_fmu, u, **START, h_int=1.25e-4),
            "py_default": run_cs(plant_fmu, u, **START),
            "c_default": run_cs(me_fmu, u, **START),
            "c_fine": run_cs(me_fmu, u, **START, h_int=2.5e-4)}


# ------------------------------------------------------------------ generation and compliance

def test_fmpy_validate_reports_no_problems(me_fmu):
    r = fmpy_cli("validate", str(me_fmu))
    assert r.returncode == 0 and "No problems found" in r.stdout, r.stdout + r.stderr


def test_fmu_carries_sources_and_a_linux64_binary(me_fmu):
    import zipfile
    names = set(zipfile.ZipFile(me_fmu).namelist())
    assert {"modelDescription.xml", "binaries/linux64/APVSEA_Plant_ME.so", "sources/apvsea_fmi2.c",
            "sources/apvsea_generated.h", "sources/apvsea_guid.h", "sources/fmi2Functions.h"} <= names


def test_no_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", "no-such-compiler")
    with pytest.raises(CompilerNotFoundError, match="no C compiler"):
        find_compiler()
    with pytest.raises(CompilerNotFoundError):
        build_plant_me(tmp_path)
    assert not (tmp_path / "APVSEA_Plant_ME.fmu").exists()


def test_fmpy_cli_simulates_the_me_interface(tmp_path):
    """fmpy's command line picks Co-Simulation when an FMU has both: the ME-only build."""
    me_only = build_plant_me(tmp_path, co_simulation=False)
    assert "<CoSimulation" not in __import__("zipfile").ZipFile(me_only).read("modelDescription.xml").decode()
    assert fmpy_cli("validate", str(me_only)).returncode == 0
    out = tmp_path / "out.csv"
    r = fmpy_cli("simulate", str(me_only), "--solver", "CVode", "--stop-time", "0.5",
                 "--start-values", "theta_o_start", "0.3", "--output-file", str(out))
    assert r.returncode == 0, r.stderr
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data["time"][-1] == pytest.approx(0.5)
    assert np.ptp(data["theta_o_true"]) > 1e-3      # no torque: the link falls from 0.3 rad


# ------------------------------------------------------------------ CS interface = the Python plant

def test_cs_interface_is_bit_equal_to_the_pythonfmu_plant(belt_runs):
    c, py = belt_runs["c_default"], belt_runs["py_default"]
    for name in STATES + ("theta_m", "theta_o", "x", "F_true", "tau_act_true"):
        np.testing.assert_array_equal(c[name], py[name], err_msg=name)
    assert np.abs(c["energy_true"] - py["energy_true"]).max() < 1e-12   # summed in another order
    assert np.ptp(py["theta_o_true"]) > 0.5                            # the run moves the link


def test_cs_interface_with_every_effect_and_the_delay_is_the_python_plant(me_fmu, plant_fmu):
    u = staircase(stop=2.0, fault="fault_cable", t_fault=1.2)
    start = dict(theta_o_start=0.4, pot_noise=0.0, backlash=0.01, tau_c_link=0.05, F_c_screw=5.0, k3=2e9,
                 tau_max=0.025, pot_delay=0.0075)
    c, py = run_cs(me_fmu, u, 2.0, **start), run_cs(plant_fmu, u, 2.0, **start)
    for name in STATES + ("theta_m", "theta_o", "x", "F_true", "tau_act_true"):
        np.testing.assert_array_equal(c[name], py[name], err_msg=name)
    assert np.any(py["tau_act_true"] == 0.025)                          # saturation active


# ------------------------------------------------------------------ ME with CVode vs the Python plant

def test_me_with_cvode_agrees_with_the_pythonfmu_plant_through_a_belt_fault(belt_runs):
    me, py = belt_runs["me"], belt_runs["py"]
    np.testing.assert_allclose(me["time"], py["time"], atol=1e-12)
    for name, tol in TOL_ME.items():
        err = np.abs(me[name] - py[name]).max()
        assert err < tol, (name, err)
    k = int(round(T_FAULT / STEP))
    assert np.all(me["F_true"][k:] == 0.0) and np.all(py["F_true"][k + 1:] == 0.0)
    assert np.abs(me["F_true"][:k] - py["F_true"][:k]).max() < 1e-3     # 0.003 % of its range
    # CS reports the torque applied over the step just ended, ME the torque applied now
    np.testing.assert_array_equal(me["tau_act_true"][:-1], py["tau_act_true"][1:])


def test_the_remaining_difference_is_the_midpoint_rules_h2_error(belt_runs):
    me = belt_runs["me"]
    for name in ("theta_o_true", "x_true"):
        coarse = np.abs(belt_runs["c_default"][name] - me[name]).max()     # h_int 0.5 ms
        fine = np.abs(belt_runs["c_fine"][name] - me[name]).max()          # h_int 0.25 ms
        assert 3.0 < coarse / fine < 5.0, (name, coarse, fine)


def test_me_sensors_quantise_like_the_python_plant(belt_runs):
    me, py = belt_runs["me"], belt_runs["py"]
    # each ME reading is the sensor law of its own true state, exactly
    np.testing.assert_array_equal(me["theta_m"], np.floor(me["theta_m_true"] / Q_ENC_M) * Q_ENC_M)
    np.testing.assert_array_equal(me["theta_o"], np.floor(me["theta_o_true"] / Q_ENC_O) * Q_ENC_O)
    pot = np.clip(np.round(me["x_true"] / Q_POT) * Q_POT, -P["pot_range"], P["pot_range"])
    np.testing.assert_array_equal(me["x"], pot)
    # against the Python plant: at most one count apart, and only at quantisation edges
    for name, q in (("theta_m", Q_ENC_M), ("theta_o", Q_ENC_O), ("x", Q_POT)):
        d = np.abs(me[name] - py[name])
        assert d.max() <= q * (1 + 1e-9), name
        assert np.mean(d == 0) > 0.99, (name, np.mean(d == 0))


@pytest.mark.parametrize("fault,signal,mode", [("fault_link_encoder", "theta_o", 1), ("fault_motor_encoder", "theta_m", 2),
                                               ("fault_potentiometer", "x", 1), ("fault_potentiometer", "x", 2)])
def test_me_sensor_faults_act_from_the_next_sample(me_fmu, fault, signal, mode):
    u = staircase(stop=1.0, fault=fault, t_fault=0.5)
    u[fault] *= mode
    r = run_me(me_fmu, u, 1.0, rtol=1e-8, **START)
    k = 500
    expected = {1: r[signal][k], 2: 0.0}[mode] if signal != "x" else {1: -P["pot_range"], 2: r[signal][k]}[mode]
    assert np.all(r[signal][k + 1:] == expected)
    healthy = {"theta_m": lambda v: math.floor(v / Q_ENC_M) * Q_ENC_M, "theta_o": lambda v: math.floor(v / Q_ENC_O) * Q_ENC_O,
               "x": lambda v: round(v / Q_POT) * Q_POT}[signal]
    assert r[signal][k] == healthy(r[f"{signal}_true"][k])             # the sample at the fault time is healthy
    assert np.ptp(r[f"{signal}_true"][k:]) > 0                          # the mechanism still moves


def test_me_backlash_contact_edges_are_state_events(me_fmu, plant_fmu):
    """Link hanging down, torque reversing around zero: belt 02 crosses its dead zone on every
    reversal.  ME (events at the edges, contact modes frozen between) vs the Python plant."""
    t = np.round(np.arange(0.0, 2.0 + 1e-9, 0.05), 9)
    tau = lambda s: 0.01 * math.sin(2 * math.pi * 2.0 * s)
    rows = [(ti, tau(s), 0.0) for i, ti in enumerate(t) for s in ((t[i - 1],) if i else ()) + (ti,)]
    u = np.array(rows, dtype=[("time", "f8"), ("tau_m", "f8"), ("tau_h", "f8")])
    start = dict(theta_o_start=0.0, pot_noise=0.0, backlash=0.02)
    me = run_me(me_fmu, u, 2.0, output=["theta_o_true", "x_true", "F_true", "delta_true"], **start)
    py = run_cs(plant_fmu, u, 2.0, **start, h_int=1.25e-4)
    half_gap = P["alpha"] * 0.02 / 2
    inside = np.abs(me["delta_true"]) < half_gap
    assert np.count_nonzero(np.diff(inside.astype(int))) >= 8              # many passes through the gap
    assert np.all(me["F_true"][inside] == 0.0)
    assert np.abs(me["theta_o_true"] - py["theta_o_true"]).max() < 2e-5    # 0.05 link-encoder counts
    assert np.abs(me["x_true"] - py["x_true"]).max() < 1e-6


def test_potentiometer_noise_is_seeded_gaussian(me_fmu):
    u = staircase(stop=1.0)
    noise = 20 * Q_POT        # large against the LSB, so quantisation adds little (q^2/12)
    a = run_cs(me_fmu, u, 1.0, theta_o_start=0.4, pot_noise=noise, seed=3)
    b = run_cs(me_fmu, u, 1.0, theta_o_start=0.4, pot_noise=noise, seed=3)
    c = run_cs(me_fmu, u, 1.0, theta_o_start=0.4, pot_noise=noise, seed=4)
    np.testing.assert_array_equal(a["x"], b["x"])
    assert np.any(a["x"] != c["x"])
    e = a["x"] - a["x_true"]
    assert abs(np.mean(e)) < 4 * noise / math.sqrt(len(e))                # unbiased (4 sigma)
    assert np.std(e) == pytest.approx(math.sqrt(noise ** 2 + Q_POT ** 2 / 12), rel=0.08)


@pytest.mark.parametrize("seed", [0, 7, 2**31 - 1])
def test_noise_is_the_python_plants(me_fmu, plant_fmu, seed):
    """Same seed, same noise: the CS interface reads exactly what the pythonfmu plant reads with
    the default noise (and a large one, and spikes on top), every sample, over 5 s."""
    u = staircase()
    for extra in ({}, {"pot_noise": 20 * Q_POT, "pot_spike_rate": 40.0, "pot_spike_amp": 60 * Q_POT}):
        start = dict(theta_o_start=0.4, seed=seed, **extra)
        c, py = run_cs(me_fmu, u, **start), run_cs(plant_fmu, u, **start)
        for name in ("theta_m", "theta_o", "x") + STATES:
            assert_same_bits(c[name], py[name], err_msg=f"{name}, {start}")
        assert np.count_nonzero(py["x"] != np.round(py["x_true"] / Q_POT) * Q_POT) > 100   # the noise is there


# ------------------------------------------------------------------ errors

def test_bad_parameter_is_refused_with_its_name(me_fmu):
    log = []
    with pytest.raises(FMICallException):
        simulate_fmu(str(me_fmu), fmi_type="ModelExchange", stop_time=0.01, start_values={"k": -5.0},
                     logger=lambda *a: log.append(a[-1].decode()), debug_logging=True)
    assert any("'k'" in m and "physical range" in m for m in log), log


def test_nan_torque_fails_the_step_naming_the_input(me_fmu):
    log = []
    with pytest.raises(FMICallException, match="fmi2DoStep"):
        simulate_fmu(str(me_fmu), fmi_type="CoSimulation", stop_time=0.1, step_size=STEP,
                     input=np.array([(0.0, 0.0), (0.05, math.nan), (0.1, math.nan)],
                                    dtype=[("time", "f8"), ("tau_m", "f8")]),
                     logger=lambda *a: log.append(a[-1].decode()), debug_logging=True)
    assert any("tau_m" in m and "not finite" in m for m in log), log


# ------------------------------------------------------------------ in our master

class _Torque:
    """Manipulator: plant.tau_m = hold + 0.01 sin(2 pi t) [N m] before every step."""

    def start(self, execution, k, k_end):
        self._e = execution
        return k

    def commence(self, k, t):
        hold = P["beta"] * P["W"] * P["l_c"] * math.sin(0.4) / P["alpha"]
        self._e.set_value("plant.tau_m", hold + 0.01 * math.sin(2 * math.pi * t))
        return k + 1


def test_runs_in_our_master_like_the_pythonfmu_plant(me_fmu, plant_fmu):
    from cosim import System, simulate_system
    out = {}
    for name, fmu in (("c", me_fmu), ("py", plant_fmu)):
        system = System(components={"plant": str(fmu)}, parameters={"plant": dict(START)}, step=STEP)
        out[name] = simulate_system(system, 3.0, scenario=[(1.5, "plant.fault_timing_belt", 1),
                                                           (2.2, "plant.fault_link_encoder", 1)],
                                    manipulators=[_Torque()], progress=False,
                                    record=[f"plant.{n}" for n in STATES + ("theta_o", "F_true")])
    for n in out["py"].dtype.names:
        np.testing.assert_array_equal(out["c"][n], out["py"][n], err_msg=n)
    assert out["c"]["plant.F_true"][-1] == 0.0


def test_runs_in_libcosim_like_the_pythonfmu_plant(me_fmu, plant_fmu):
    """libcosim (Open Simulation Platform) as the importer: the CS interface, no Python inside."""
    pytest.importorskip("libcosimpy")
    from cosim import System
    from cosim.libcosim import simulate_libcosim
    rec = [f"plant.{n}" for n in STATES + ("theta_o", "F_true")]
    out = {}
    for name, fmu in (("c", me_fmu), ("py", plant_fmu)):
        system = System(components={"plant": str(fmu)}, parameters={"plant": dict(START)}, step=STEP)
        out[name] = simulate_libcosim(system, 2.0, scenario=[(0.5, "plant.tau_m", 0.03),
                                                             (1.0, "plant.fault_timing_belt", 1)], record=rec)
    for n in rec:
        np.testing.assert_array_equal(out["c"][n], out["py"][n], err_msg=n)
    assert np.ptp(out["c"]["plant.theta_o_true"]) > 0.1


SUPERVISOR = Path(__file__).resolve().parent.parent / "rfdi_fmu" / "rfdi_supervisor_slave.py"


@pytest.mark.skipif(not SUPERVISOR.exists(), reason="rfdi_fmu/rfdi_supervisor_slave.py not written yet")
@pytest.mark.parametrize("noise", ["off", "default"])
def test_paper_scenarios_give_the_same_decisions_with_the_compiled_plant(me_fmu, fmu_dir, noise, pair_runs):
    """The coupled plant + supervisor on the paper's fault scenarios, with either plant.
    Noise off (the nominal run and the two physical faults) and default noise (every
    scenario): the same runs, the CS interface being the Python plant and both plants drawing
    the same noise -- every recorded signal bit-equal, so the same summaries."""
    from apvsea.scenarios import PAPER_SCENARIOS
    from apvsea.run import run, summarize
    from fmus.build import build_plant, build_supervisor
    dirs = {"py": fmu_dir / "with_python_plant", "c": fmu_dir / "with_compiled_plant"}
    for d in dirs.values():
        if not (d / "RFDI_Supervisor.fmu").exists():
            build_supervisor(d)
    if not (dirs["py"] / "APVSEA_Plant.fmu").exists():
        build_plant(dirs["py"])
    shutil.copy(me_fmu, dirs["c"] / "APVSEA_Plant.fmu")    # the system takes its plant by file name
    plant_params = {"pot_noise": 0.0} if noise == "off" else {}
    scenarios = [sc for sc in PAPER_SCENARIOS if noise == "default" or sc.name in ("nominal", "timing_belt", "cable")]
    # default noise: the pythonfmu pair's runs with no parameters are tests/conftest.py's pair_runs
    # (computed once per test run; the same FMUs, the same call)
    shared = pair_runs([sc.name for sc in scenarios]) if not plant_params else {}
    for sc in scenarios:
        py = shared[sc.name] if sc.name in shared else run(sc, dirs["py"], None, plant_params, progress=False)
        results = [py, run(sc, dirs["c"], None, plant_params, progress=False)]
        for name in results[0].dtype.names:
            assert_same_bits(results[1][name], results[0][name], err_msg=f"{sc.name}: {name}")
        assert summarize(results[0], sc) == summarize(results[1], sc), sc.name


def test_potentiometer_spikes_are_the_python_plants(me_fmu, plant_fmu):
    """Spikes come from the same xoshiro256** stream in both plants: with the Gaussian noise
    off, the CS interface reads exactly what the pythonfmu plant reads, spikes included."""
    u = staircase(stop=1.0)
    start = dict(theta_o_start=0.4, pot_noise=0.0, pot_spike_rate=40.0, pot_spike_amp=60 * Q_POT, seed=11)
    c, py = run_cs(me_fmu, u, 1.0, **start), run_cs(plant_fmu, u, 1.0, **start)
    np.testing.assert_array_equal(c["x"], py["x"])
    jumps = np.abs(py["x"] - np.round(py["x_true"] / Q_POT) * Q_POT)
    n = int(np.count_nonzero(jumps > 30 * Q_POT))
    assert 20 <= n <= 65, n                       # 40 /s over 1 s (Poisson: 40 +- 19 at 3 sigma)


def test_brake_and_end_stop_bit_equal_to_the_python_plant(me_fmu):
    """Issue 15: the holding brake (engage, hold, release) and an end-stop contact do the same
    floating-point operations in C (CS interface) as in the Python plant."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from plant_model.plant import APVSEAPlant
    md = read_model_description(str(me_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(me_fmu)), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="brake")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["theta_o_start"]], [1.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    plant = APVSEAPlant(theta_o0=1.0)
    states = [vr[n] for n in ("theta_m_true", "omega_m_true", "theta_o_true", "omega_o_true", "x_true")]
    for k in range(3000):
        brake, tau_ext = (1 if 500 <= k < 2000 else 0), (3.0 if k >= 2000 else 0.0)
        fmu.setInteger([vr["brake"]], [brake])
        fmu.setReal([vr["tau_m"], vr["tau_ext"]], [0.02, tau_ext])
        fmu.doStep(k * 1e-3, 1e-3)
        plant.brake = brake
        plant.step(1e-3, 0.02, 0.0, tau_ext)
        assert fmu.getReal(states) == [float(v) for v in plant.X[:5]], k
    assert plant.X[2] > 2.5           # pressed into the end stop, not through it
    fmu.terminate()
    fmu.freeInstance()


# ------------------------------------------------------------------ other hosts, other builds

C_HOST = Path(__file__).parent / "c_host" / "fmi2_cs_host.c"
HOST_START = {"theta_o_start": 0.4, "tau_m": 0.03, "tau_h": 0.02}


def _fmpy_reference(fmu, outputs):
    return simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=1.0, step_size=STEP, output_interval=STEP,
                        start_values=HOST_START, output=outputs)


def test_a_plain_c_host_runs_it_like_fmpy(me_fmu, tmp_path):
    """dlopen + the FMI 2.0 C API from a host compiled here with the system's cc, no Python in
    the process: 1 s of co-simulation, every Real output bit-equal to fmpy's run."""
    import subprocess
    from fmpy import extract, read_model_description
    from fmus.build_me import fmi2_headers
    host = tmp_path / "host"
    r = subprocess.run([find_compiler(), "-std=c99", "-O1", "-I", str(fmi2_headers()), "-o", str(host), str(C_HOST),
                        "-ldl"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    md = read_model_description(str(me_fmu))
    unzip = Path(extract(str(me_fmu), unzipdir=str(tmp_path / "unzip")))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    args = [str(unzip / "binaries" / "linux64" / "APVSEA_Plant_ME.so"), (unzip / "resources").as_uri(), md.guid,
            repr(STEP), "1.0", *(f"r:{vr[n]}={v!r}" for n, v in HOST_START.items()), *(f"o:{vr[n]}" for n in outputs)]
    r = subprocess.run([str(host), *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    rows = np.array([[float(x) for x in line.split(",")] for line in r.stdout.splitlines()])
    ref = _fmpy_reference(me_fmu, outputs)
    assert rows.shape == (len(ref), len(outputs) + 1)
    np.testing.assert_array_equal(rows[:, 0], ref["time"])
    for i, name in enumerate(outputs):
        np.testing.assert_array_equal(rows[:, i + 1], ref[name], err_msg=name)
    assert np.ptp(ref["theta_o_true"]) > 1e-3           # the link moved: a real comparison
    # a wrong GUID is refused
    bad = subprocess.run([str(host), args[0], args[1], "{00000000-0000-0000-0000-000000000000}", *args[3:]],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and "wrong GUID" in bad.stderr


def test_fmpy_compile_rebuilds_it_from_its_shipped_sources(me_fmu, tmp_path):
    """`fmpy compile` (CMake, the <SourceFiles> of the description) in a copy: the rebuilt
    binary replaces the shipped one and gives the same outputs bit for bit."""
    import zipfile
    copy = tmp_path / "APVSEA_Plant_ME.fmu"
    shutil.copy2(me_fmu, copy)
    with zipfile.ZipFile(copy) as z:
        shipped = z.read("binaries/linux64/APVSEA_Plant_ME.so")
    r = fmpy_cli("compile", str(copy))
    assert r.returncode == 0, r.stdout + r.stderr
    with zipfile.ZipFile(copy) as z:
        assert z.read("binaries/linux64/APVSEA_Plant_ME.so") != shipped
    outputs = ["theta_m", "theta_o", "x", "theta_o_true", "F_true", "energy_true", "tau_act_true"]
    a, b = _fmpy_reference(me_fmu, outputs), _fmpy_reference(copy, outputs)
    for name in outputs:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert fmpy_cli("validate", str(copy)).returncode == 0
