"""The coupled system as artefacts: APVSEA_System.fmu in fmpy's own command line and API,
APVSEA_System.ssp in fmpy.ssp and libcosim, each against our master on the same graph."""
from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

from tests.built import built_or_skip
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv
from fmpy.validation import validate_fmu

from cosim import GaussSeidel, simulate_system
from apvsea.system import CONNECTIONS, ORDER, build_apvsea_system_ssp, coupled_system, defaults_for
from fmus.system_fmu import fmpy_parameter_set, scenario_parameters
from tests.conftest import fmpy_cli
from tests.conftest_system import (fault_source_fmu, real_supervisor_fmu, standin_fmu,  # noqa: F401
                                   supervisor_fmu, system_fmu)


def outputs(result) -> list[str]:
    return [n for n in result.dtype.names if n != "time"]


def assert_same(a, b, names, rows_a=slice(None), rows_b=slice(None), atol=1e-12):
    for n in names:
        x, y = np.asarray(a[n][rows_a], float), np.asarray(b[n][rows_b], float)
        assert x.shape == y.shape, n
        assert np.max(np.abs(x - y), initial=0.0) <= atol, f"{n}: max |diff| {np.max(np.abs(x - y))}"


def test_system_fmu_is_valid_and_passes_inputs_through(system_fmu):
    assert validate_fmu(str(system_fmu)) == []
    md = read_model_description(str(system_fmu))
    assert md.coSimulation is not None and md.fmiVersion == "2.0"
    causality = {v.name: v.causality for v in md.modelVariables}
    connected = {t for _, t in CONNECTIONS}
    for name in ("tau_h", "tau_ext", "fault_motor_encoder", "fault_link_encoder", "fault_potentiometer",
                 "fault_timing_belt", "fault_cable"):
        assert causality[f"plant.{name}"] == "input"
    assert all(t not in causality for t in connected)          # fed inside the system
    for name in ("plant.theta_m", "plant.theta_o", "plant.x", "supervisor.tau_m", "supervisor.mode",
                 "supervisor.isolated"):
        assert causality[name] == "output"
    assert causality["plant.k"] == "parameter"


def test_fmpy_cli_runs_the_system_as_our_master_gauss_seidel(system_fmu, plant_fmu, supervisor_fmu, tmp_path):
    """``fmpy simulate APVSEA_System.fmu --stop-time 6`` = our master, Gauss-Seidel with the
    supervisor first (``apvsea simulate``'s order), to the last bit; Jacobi is different."""
    csv = tmp_path / "system.csv"
    run = fmpy_cli("simulate", str(system_fmu), "--stop-time", "6", "--output-file", str(csv))
    assert run.returncode == 0, run.stderr
    fmu = read_csv(str(csv))
    system = coupled_system(plant_fmu, supervisor_fmu, parameters=defaults_for(supervisor_fmu))
    ours = simulate_system(system, 6.0, algorithm=GaussSeidel(list(ORDER)), progress=False)
    assert fmu["time"][-1] == pytest.approx(6.0)
    h = fmu["time"][1] - fmu["time"][0]                  # fmpy picks 8 ms for 6 s (<= 1000 rows)
    stride = int(round(h / 1e-3))
    assert len(fmu) == 6000 // stride + 1
    names = outputs(fmu)
    assert set(names) == set(outputs(ours))
    assert_same(fmu, ours, names, rows_b=slice(None, None, stride), atol=1e-12)
    assert np.ptp(fmu["plant.theta_o"]) > 0.1                # the run moves
    jacobi = simulate_system(system, 6.0, algorithm="jacobi", progress=False)
    assert np.max(np.abs(jacobi["plant.theta_o"][::stride] - fmu["plant.theta_o"])) > 1e-6


def test_fault_input_passes_through_the_system_fmu(system_fmu, plant_fmu, supervisor_fmu):
    t_fault, stop = 2.3005, 3.0   # between grid points: acts from the step starting at 2.301 s
    signal = np.array([(0.0, 0), (t_fault, 1)], dtype=[("time", "f8"), ("plant.fault_motor_encoder", "i4")])
    fmu = simulate_fmu(str(system_fmu), stop_time=stop, output_interval=1e-3, input=signal)
    ours = simulate_system(coupled_system(plant_fmu, supervisor_fmu, parameters=defaults_for(supervisor_fmu)), stop,
                           algorithm=GaussSeidel(list(ORDER)), progress=False,
                           scenario=[(t_fault, "plant.fault_motor_encoder", 1)])
    assert len(fmu) == len(ours) == 3001
    assert_same(fmu, ours, outputs(fmu), atol=1e-12)
    # the fault acted: the motor encoder froze from the step starting at 2.301 s
    k = int(round(2.301 / 1e-3))
    theta_m = fmu["plant.theta_m"]
    assert np.all(theta_m[k + 1:] == theta_m[k + 1]) and np.ptp(theta_m[:k]) > 0
    nominal = simulate_fmu(str(system_fmu), stop_time=stop, output_interval=1e-3)
    assert np.max(np.abs(nominal["plant.theta_m"][k + 1:] - theta_m[k + 1:])) > 1e-3


EVENTS = [(1.2, "plant.fault_motor_encoder", 1)]


@pytest.fixture(scope="module")
def ssp(tmp_path_factory, plant_fmu, supervisor_fmu, fault_source_fmu):
    return build_apvsea_system_ssp(tmp_path_factory.mktemp("ssp"), plant_fmu, supervisor_fmu, fault_source_fmu,
                            events=EVENTS)


@pytest.fixture(scope="module")
def master_jacobi(ssp, plant_fmu, supervisor_fmu, fault_source_fmu):
    """Our master, Jacobi, on the SSP's own graph (fault source included)."""
    return simulate_system(ssp_system(ssp, plant_fmu, supervisor_fmu, fault_source_fmu), 2.0, progress=False)


def ssp_system(ssp, plant_fmu, supervisor_fmu, fault_source_fmu):
    return coupled_system(plant_fmu, supervisor_fmu, faults_fmu=fault_source_fmu,
                          parameters=dict(defaults_for(supervisor_fmu), faults=scenario_parameters(EVENTS)))


def test_ssp_layout(ssp):
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
    assert "SystemStructure.ssd" in names
    assert {n for n in names if n.startswith("resources/")} == {
        "resources/APVSEA_Plant.fmu", f"resources/{supervisor_name(ssp)}", "resources/APVSEA_FaultSource.fmu"}


def supervisor_name(ssp) -> str:
    with zipfile.ZipFile(ssp) as z:
        return next(n for n in z.namelist() if n.startswith("resources/") and "Plant" not in n
                    and "FaultSource" not in n).split("/", 1)[1]


def test_ssp_runs_in_fmpy_as_our_jacobi_one_row_late(ssp, master_jacobi):
    """fmpy.ssp steps Jacobi and labels each row with the step's start time: its row k is our
    row k + 1.  It ignores the SSD's parameter bindings: the scenario comes as parameter_set.
    Its clock is ``time += step``: after 2000 steps of 1 ms it is just below 2 s, so it takes
    one more step (2001 rows).  That clock, handed to the FMUs as the step's start, differs
    from our ``t0 + k h`` in the last bits; the supervisor's internal sine reference sees it,
    so true states and torques agree to 1e-9 (relative), the quantised sensor readings and
    every Integer output exactly."""
    from fmpy.ssp.simulation import simulate_ssp
    res = simulate_ssp(str(ssp), stop_time=2.0, step_size=1e-3, parameter_set=fmpy_parameter_set(ssp))
    assert len(res) == 2001 and res["time"][2000] < 2.0
    res = res[:2000]
    names = [n for n in outputs(master_jacobi) if n in res.dtype.names]
    assert {"plant.theta_m", "plant.theta_o", "supervisor.tau_m", "supervisor.mode"} <= set(names)
    exact = [n for n in names if n.split(".")[1] in ("theta_m", "theta_o", "x")
             or res.dtype[n].kind == "i" or master_jacobi.dtype[n].kind == "i"]
    assert {"plant.theta_m", "supervisor.mode", "supervisor.isolated"} <= set(exact)
    assert_same(res, master_jacobi, exact, rows_b=slice(1, None), atol=0.0)
    for n in set(names) - set(exact):
        scale = max(1.0, float(np.max(np.abs(master_jacobi[n]))))
        assert_same(res, master_jacobi, [n], rows_b=slice(1, None), atol=1e-9 * scale)
    k = int(round(1.2 / 1e-3))
    # fmpy's row k holds the input connector as set for step k + 1: the step from 1.2 s is the first faulty one
    assert res["plant.fault_motor_encoder"][k - 2] == 0 and res["plant.fault_motor_encoder"][k - 1] == 1
    assert res["supervisor.isolated"][-1] == master_jacobi["supervisor.isolated"][-1] != 0
    # without the workaround fmpy runs the nominal system
    nominal = simulate_ssp(str(ssp), stop_time=2.0, step_size=1e-3)
    assert np.all(nominal["plant.fault_motor_encoder"] == 0)


def test_ssp_runs_in_libcosim_as_our_jacobi(ssp, master_jacobi):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    execution = CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {(c, v.name.decode()): v.reference for c in index for v in execution.slave_variables(index[c])}
    for stop in (1.0, 2.0):   # before and after the fault at 1.2 s
        assert execution.simulate_until(int(round(stop * 1e9)))
        k = int(round(stop / 1e-3))
        for name in ("plant.theta_m", "plant.theta_o", "plant.x", "supervisor.tau_m"):
            c, v = name.split(".")
            assert observer.last_real_values(index[c], [refs[c, v]])[0] == pytest.approx(
                master_jacobi[name][k], abs=1e-12), (stop, name)
        for name in ("faults.fault_motor_encoder", "supervisor.mode", "supervisor.isolated"):
            c, v = name.split(".")
            assert observer.last_integer_values(index[c], [refs[c, v]])[0] == master_jacobi[name][k], (stop, name)
    assert master_jacobi["faults.fault_motor_encoder"][-1] == 1 and master_jacobi["supervisor.isolated"][-1] != 0


# ------------------------------------------------------------------ the compiled pair inside

def _built(all_fmus, name):
    return built_or_skip(all_fmus, name)


@pytest.fixture(scope="module")
def built_system(all_fmus):
    """``apvsea build``'s System FMU and the FMU folder; skipped unless the compiled pair is
    inside (no C compiler: the pythonfmu pair, tested above)."""
    from apvsea.system import COMPILED_PAIR
    for name in COMPILED_PAIR:
        _built(all_fmus, name)
    fmu = _built(all_fmus, "APVSEA_System.fmu")
    return fmu, fmu.parent


def test_apvsea_build_puts_the_compiled_pair_inside_with_the_pythonfmu_variables(built_system, system_fmu):
    fmu, folder = built_system
    md = read_model_description(str(fmu))
    assert "inside: APVSEA_Plant_ME.fmu + RFDI_Supervisor_C.fmu (compiled)" in md.description
    assert "inside: APVSEA_Plant.fmu + RFDI_Supervisor.fmu (pythonfmu)" in read_model_description(
        str(system_fmu)).description
    with zipfile.ZipFile(fmu) as z:
        inner = {n: len(z.read(n)) for n in ("resources/plant.fmu", "resources/supervisor.fmu")}
    assert inner == {"resources/plant.fmu": (folder / "APVSEA_Plant_ME.fmu").stat().st_size,
                     "resources/supervisor.fmu": (folder / "RFDI_Supervisor_C.fmu").stat().st_size}
    # the variables of the System FMU with the pythonfmu pair inside: names, types, causality,
    # variability, start values (the interface does not depend on what runs inside)
    shown = [(v.name, v.type, v.causality, v.variability, v.start) for v in md.modelVariables]
    assert shown == [(v.name, v.type, v.causality, v.variability, v.start)
                     for v in read_model_description(str(system_fmu)).modelVariables]
    assert validate_fmu(str(fmu)) == []


def test_the_compiled_pair_inside_gives_our_master_s_run_bit_for_bit(built_system):
    """fmpy's API on the built System FMU, a fault input passed through, against our master
    on the compiled pair and on the pythonfmu pair (bit-equal to each other): every output,
    every bit."""
    from apvsea.system import COMPILED_PAIR, PAIR
    from tests.conftest import assert_same_bits
    fmu, folder = built_system
    t_fault, stop = 1.2005, 2.5
    signal = np.array([(0.0, 0), (t_fault, 1)], dtype=[("time", "f8"), ("plant.fault_potentiometer", "i4")])
    theirs = simulate_fmu(str(fmu), stop_time=stop, output_interval=1e-3, input=signal)
    assert len(theirs) == 2501
    for pair in (COMPILED_PAIR, PAIR):
        plant, sup = folder / pair[0], folder / pair[1]
        ours = simulate_system(coupled_system(plant, sup, parameters=defaults_for(sup)), stop,
                               algorithm=GaussSeidel(list(ORDER)), progress=False,
                               scenario=[(t_fault, "plant.fault_potentiometer", 1)])
        for name in outputs(theirs):
            assert_same_bits(theirs[name], ours[name], f"{pair}: {name}")
    assert theirs["supervisor.isolated"][-1] != 0                       # the fault was seen


def test_system_pair_falls_back_to_the_pythonfmu_pair(tmp_path, built_system):
    from apvsea.system import system_pair
    _, folder = built_system
    assert [p.name for p in system_pair(folder)] == ["APVSEA_Plant_ME.fmu", "RFDI_Supervisor_C.fmu"]
    for name in ("APVSEA_Plant.fmu", "RFDI_Supervisor.fmu", "APVSEA_Plant_ME.fmu"):
        shutil.copy2(folder / name, tmp_path / name)
    # no compiled supervisor (no C compiler, or its core incomplete): the pythonfmu pair
    assert [p.name for p in system_pair(tmp_path)] == ["APVSEA_Plant.fmu", "RFDI_Supervisor.fmu"]
    (tmp_path / "RFDI_Supervisor_C.fmu").write_bytes(b"not an FMU")            # a broken one: the same
    assert [p.name for p in system_pair(tmp_path)] == ["APVSEA_Plant.fmu", "RFDI_Supervisor.fmu"]


def test_an_fmu_inside_must_have_the_variables_shown(tmp_path, built_system, plant_fmu, supervisor_fmu):
    from apvsea.system import build_apvsea_system_fmu
    _, folder = built_system
    with pytest.raises(ValueError, match=r"^APVSEA_Plant_ME.fmu has no .* as RFDI_Supervisor.fmu has"):
        # the plant's FMU where the supervisor should be: the supervisor's variables are missing
        build_apvsea_system_fmu(tmp_path, folder / "APVSEA_Plant_ME.fmu", folder / "APVSEA_Plant_ME.fmu",
                                parameters={}, interface=(plant_fmu, supervisor_fmu))


# ------------------------------------------------------------------ host steps of several inner steps

@pytest.fixture(scope="module")
def timer_system(tmp_path_factory):
    """A System FMU over two toy timers (``clock.t`` -> ``ramp.u``, inner step 0.1 s) and the
    same system for our master."""
    from pathlib import Path
    from pythonfmu.builder import FmuBuilder
    from cosim import System
    from fmus.system_fmu import build_system_fmu
    out = tmp_path_factory.mktemp("timer_system")
    toy = Path(FmuBuilder.build_FMU(Path(__file__).parent / "toyfmus" / "toy_timer.py", dest=out))

    def system(t_fail=10.0, mode=0):
        return System(components={"clock": toy, "ramp": toy}, connections=[("clock.t", "ramp.u")],
                      parameters={"clock": {"t_fail": t_fail, "mode": mode}, "ramp": {"t_fail": 10.0}}, step=0.1,
                      stop_time=1.2,
                      name="Timers")
    return build_system_fmu(out, system()), system


def test_host_steps_of_several_inner_steps_a_failure_and_a_terminate_request_as_our_master(timer_system):
    """doSteps of 0.3 s = 3 inner steps (cosim.Execution.advance, the C loop where it can):
    every row our master's every third row, bit for bit; an inner FMU that asks to terminate
    in the step from 0.5 s (the third inner step of the doStep from 0.3 s) ends the host's run
    with the outputs our master has at 0.5 s (fmpy labels that last row with pythonfmu's
    fmi2LastSuccessfulTime); one that fails there fails the host's doStep."""
    from fmpy.fmi1 import FMICallException
    from tests.conftest import assert_same_bits
    fmu, system = timer_system
    order = GaussSeidel(["clock", "ramp"])
    theirs = simulate_fmu(str(fmu), stop_time=1.2, output_interval=0.3)
    ours = simulate_system(system(), 1.2, algorithm=order, progress=False)
    assert len(theirs) == 5 and len(ours) == 13 and theirs["ramp.y"][-1] > 0.5
    for name in outputs(theirs):
        assert_same_bits(theirs[name], ours[name][::3], name)

    stop = {"clock.t_fail": 0.55, "clock.mode": 1}
    theirs = simulate_fmu(str(fmu), stop_time=1.2, output_interval=0.3, start_values=stop)
    with pytest.warns(RuntimeWarning, match="clock asked to terminate the simulation in the step from t = 0.5 s"):
        ours = simulate_system(system(0.55, 1), 1.2, algorithm=GaussSeidel(["clock", "ramp"]), progress=False)
    assert len(theirs) == 3 and len(ours) == 6 and theirs["clock.n"].tolist() == [0, 3, 5]
    for name in outputs(theirs):
        assert_same_bits(theirs[name], ours[name][[0, 3, 5]], name)

    with pytest.raises(FMICallException, match="fmi2DoStep"):
        simulate_fmu(str(fmu), stop_time=1.2, output_interval=0.3, start_values=dict(stop, **{"clock.mode": 0}))
