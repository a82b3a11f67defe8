"""RFDI_Supervisor_C.fmu, the supervisor compiled from C (issue 13 items 1 and 7): built only on a
complete generated core, fmpy validate and fmu-manipulation-toolbox clean, the variables of
RFDI_Supervisor.fmu, no Python in its binary, the FMI state machine and refusals, FMU state,
`fmpy compile`, a plain C host -- and the same outputs bit for bit as RFDI_Supervisor.fmu.

While the generated core's step is a placeholder (``SUPERVISOR_STEP_COMPLETE 0`` in
fmus/sup_c/rfdi_core_generated.h) no FMU is built (`apvsea build` warns); the tests of the
FMI glue then run on a test build of it (``allow_incomplete=True``, in a temporary folder,
its description saying so), with the real Supervisor_init and Supervisor_outputs: the
outputs after initialisation are already the Python supervisor's.  The tests that need the
step itself (bit-identity over the scenarios, outputs that move) are skipped until then.
"""
from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

from fmus import build_sup_c
from fmus.compiler import find_compiler, fmi2_headers
from tests.conftest import assert_same_bits, fmpy_cli

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler")
COMPLETE = build_sup_c.core_complete()
needs_step = pytest.mark.skipif(not COMPLETE, reason="the generated core's Supervisor_step is a placeholder "
                                "(SUPERVISOR_STEP_COMPLETE 0): fmus/sup_c/README.md")
H = 1e-3
PAIR_HOST = Path(__file__).parent / "c_host" / "fmi2_pair_host.c"
ONE_HOST = Path(__file__).parent / "c_host" / "fmi2_cs_host.c"


@pytest.fixture(scope="module")
def sup_c(tmp_path_factory) -> Path:
    return build_sup_c.build_supervisor_c(tmp_path_factory.mktemp("sup_c"), allow_incomplete=not COMPLETE)


@pytest.fixture(scope="module")
def sup_py(tmp_path_factory) -> Path:
    from fmus.build import build_supervisor
    return build_supervisor(tmp_path_factory.mktemp("sup_py"))


@pytest.fixture(scope="module")
def pythonfmu_pair(pair_runs) -> tuple[Path, dict]:
    """A folder with the pythonfmu pair (APVSEA_Plant.fmu, RFDI_Supervisor.fmu) and that pair's
    run of each paper scenario through our master (name -> recorded array; tests/conftest.py:
    pair_runs, computed once per test run): the reference of both bit-identity tests below."""
    from apvsea.scenarios import PAPER_SCENARIOS
    runs = pair_runs([sc.name for sc in PAPER_SCENARIOS])
    return pair_runs.folder, runs


def _root(path) -> ET.Element:
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


# ------------------------------------------------------------------ build

def test_no_fmu_on_a_placeholder_step(tmp_path):
    """The build refuses a core whose step is a placeholder, and so does the C (#error)."""
    src = tmp_path / "src"
    shutil.copytree(build_sup_c.SRC, src)
    core = src / "rfdi_core_generated.h"
    core.write_text(core.read_text().replace("#define SUPERVISOR_STEP_COMPLETE 1", "#define SUPERVISOR_STEP_COMPLETE 0"))
    with pytest.raises(build_sup_c.IncompleteCoreError, match="Supervisor_step is a placeholder"):
        build_sup_c.build_supervisor_c(tmp_path / "out", src=src)
    assert not (tmp_path / "out" / "RFDI_Supervisor_C.fmu").exists()
    (src / "rfdi_guid.h").write_text('#define MODEL_GUID "{x}"\n')
    (src / "rfdi_params.h").write_text(build_sup_c.params_header())
    r = subprocess.run([find_compiler(), "-std=c99", "-c", "-I", str(fmi2_headers()), "-I", str(src), "-o",
                        str(tmp_path / "x.o"), str(src / "rfdi_fmi2.c")], capture_output=True, text=True)
    assert r.returncode != 0 and "placeholder" in r.stderr


def test_fmpy_validate_and_the_toolbox_checker_are_clean(sup_c):
    from tests.test_fmu_metadata import toolbox_check
    r = fmpy_cli("validate", str(sup_c))
    assert r.returncode == 0 and "No problems found" in r.stdout, r.stdout + r.stderr
    assert toolbox_check(sup_c) == []


def test_the_variables_and_structure_of_the_pythonfmu_supervisor(sup_c, sup_py):
    c, py = _root(sup_c), _root(sup_py)
    variables = lambda root: [(sv.attrib, [(t.tag, t.attrib) for t in sv]) for sv in root.iter("ScalarVariable")]
    assert variables(c) == variables(py)
    for tag in ("DefaultExperiment", "UnitDefinitions", "ModelStructure"):
        assert ET.tostring(c.find(tag)) == ET.tostring(py.find(tag)), tag
    cs, pcs = c.find("CoSimulation").attrib, py.find("CoSimulation").attrib
    assert cs["modelIdentifier"] == "RFDI_Supervisor_C" and cs["needsExecutionTool"] == "false"
    assert cs["canGetAndSetFMUstate"] == cs["canSerializeFMUstate"] == "true"
    assert {k: v for k, v in cs.items() if k not in build_sup_c.CO_SIMULATION} == \
        {k: v for k, v in pcs.items() if k not in build_sup_c.CO_SIMULATION}
    assert [f.get("name") for f in c.iter("File")] == ["rfdi_fmi2.c"]
    assert c.get("guid") != py.get("guid")


def test_no_python_in_the_binary(sup_c, tmp_path):
    with zipfile.ZipFile(sup_c) as z:
        names = z.namelist()
        (tmp_path / "lib.so").write_bytes(z.read("binaries/linux64/RFDI_Supervisor_C.so"))
    assert not [n for n in names if n.startswith("resources/") and n.endswith(".py")]
    needed = subprocess.run(["readelf", "-d", str(tmp_path / "lib.so")], capture_output=True, text=True).stdout
    libs = sorted(set(re.findall(r"Shared library: \[([^\]]+)\]", needed)))
    assert libs and all(lib.startswith(("libm.so", "libc.so")) for lib in libs), libs
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(tmp_path / "lib.so")], capture_output=True,
                               text=True).stdout
    assert "Py" not in undefined


def test_the_guid_is_the_content_hash_and_is_checked(sup_c):
    from fmus import metadata
    root = _root(sup_c)
    with zipfile.ZipFile(sup_c) as z:
        guid_h = z.read("sources/rfdi_guid.h").decode()
        files = {n: z.read(n) for n in z.namelist() if n != "sources/rfdi_guid.h"}
    assert root.get("guid") in guid_h
    assert metadata.content_guid(root, files) == root.get("guid")
    if COMPLETE:
        assert build_sup_c.contents()[0].get("guid") == root.get("guid")      # same sources, same GUID
    md = read_model_description(str(sup_c))
    fmu = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=extract(str(sup_c)),
                    modelIdentifier="RFDI_Supervisor_C", instanceName="wrong")
    with pytest.raises(Exception):
        fmu.instantiate()
    assert md.guid == root.get("guid")


# ------------------------------------------------------------------ behaviour

def _slave(fmu_path, logs=None):
    """An instantiated FMU2Slave; the FMU's log messages appended to ``logs`` (text) if given."""
    from ctypes import byref
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy
    md = read_model_description(str(fmu_path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path)), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="t")
    callbacks = None
    if logs is not None:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message:
                                                  logs.append(message.decode()))
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(callbacks))
    fmu.instantiate(callbacks=callbacks)
    return md, fmu, {v.name: v for v in md.modelVariables}


START_CASES = [{}, {"policy": 0}, {"policy": 1}, {"policy": 2, "fdi_cutoff": 40.0}, {"monitor_only": 1},
               {"x_max": 0.003, "noise_sigmas": 3.0, "delta_k": 0.1}, {"control_period": 0.002, "torque_delay": 2},
               {"ref_internal": 1, "ref_amplitude": 0.3}, {"change_test": 1, "pot_noise": 1e-6},
               {"pot_delay": 0.0042}]


@pytest.mark.parametrize("start", START_CASES, ids=lambda s: ",".join(f"{k}={v}" for k, v in s.items()) or "defaults")
def test_outputs_after_initialisation_are_the_python_supervisors(sup_c, sup_py, start):
    """Supervisor_init computes every start-up constant (thresholds' floors, ...) from the
    parameters: the outputs before the first step, bit for bit, for several parameter sets."""
    step = start.get("control_period", H)
    a = simulate_fmu(str(sup_c), stop_time=0.0, output_interval=step, start_values=start)
    b = simulate_fmu(str(sup_py), stop_time=0.0, output_interval=step, start_values=start)
    assert a.dtype.names == b.dtype.names
    for name in a.dtype.names:
        assert_same_bits(a[name][:1], b[name][:1], err_msg=name)
    assert a["thr1"][0] > 0


def test_a_step_other_than_the_period_is_refused_with_both(sup_c):
    logs = []
    _, fmu, var = _slave(sup_c, logs)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(Exception) as e:
        fmu.doStep(0.0, 2e-3)
    assert getattr(e.value, "status", None) == 3
    assert any("communication step 0.002 s" in m and "control_period 0.001" in m for m in logs), logs
    with pytest.raises(Exception):                       # after fmi2Error: refused
        fmu.doStep(0.0, 1e-3)
    assert "only fmi2Get*, fmi2Reset" in logs[-1]
    fmu.reset()                                          # reset recovers
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 1e-3)
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("setter,name,value,message", [
    ("setReal", "J_m", 0.0, "parameter 'J_m' [kg m^2] = 0 is outside its physical range (0, 1]"),
    ("setReal", "fdi_cutoff", math.nan, "parameter 'fdi_cutoff' [rad/s]: nan is not finite"),
    ("setInteger", "policy", 4, "parameter 'policy' [1] = 4 is outside its physical range [0, 3]"),
    ("setInteger", "command", 3, "input command: 3 is not 0 (task), 1 (motor off) or 2 (hand guiding)"),
    ("setReal", "tau_m", 1.0, "tau_m (output, continuous) cannot be set"),
    ("setInteger", "x", 1, "x (value reference 67) is a Real, not Integer"),
])
def test_bad_values_are_refused_naming_them(sup_c, setter, name, value, message):
    logs = []
    _, fmu, var = _slave(sup_c, logs)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    with pytest.raises(Exception) as e:
        getattr(fmu, setter)([var[name].valueReference], [value])
    assert getattr(e.value, "status", None) == 3
    assert any(message in m for m in logs), logs
    fmu.freeInstance()


def test_a_pot_delay_beyond_the_delay_line_is_refused_naming_it(sup_c):
    """pot_delay within its range but beyond the change test's 63 control periods at a 0.2 ms
    period: refused when the supervisor is built, naming the parameter."""
    logs = []
    _, fmu, var = _slave(sup_c, logs)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([var["control_period"].valueReference, var["pot_delay"].valueReference], [2e-4, 0.02])
    with pytest.raises(Exception) as e:
        fmu.exitInitializationMode()
    assert getattr(e.value, "status", None) == 3
    assert any("pot_delay spans more than 63 control periods" in m for m in logs), logs
    fmu.freeInstance()


def test_fixed_parameters_are_refused_after_initialisation(sup_c):
    logs = []
    _, fmu, var = _slave(sup_c, logs)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([var["fdi_cutoff"].valueReference], [50.0])
    fmu.exitInitializationMode()
    assert fmu.getReal([var["fdi_cutoff"].valueReference]) == [50.0]
    with pytest.raises(Exception):
        fmu.setReal([var["fdi_cutoff"].valueReference], [60.0])
    assert "fdi_cutoff is a fixed parameter: it cannot be set after initialization" in logs[-1]
    fmu.freeInstance()


def _run_states(fmu_path):
    """Outputs over [1 s, 2 s] of a run with moving inputs; then again after restoring the state
    saved at 1 s, and after restoring it from its serialised bytes."""
    md, fmu, var = _slave(fmu_path)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    ins = [var[n].valueReference for n in ("theta_m", "theta_o", "x", "theta_ref")]
    outs_r = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    outs_i = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Integer"]
    beta, alpha = 0.004 / (2 * math.pi), 0.03

    def step(k):
        t = k * H
        th_o = 0.3 * math.sin(2 * math.pi * 0.5 * t)
        x = 1e-4 * math.sin(3 * t)
        fmu.setReal(ins, [(x + alpha * th_o) / beta, th_o, x, th_o])
        fmu.doStep(t, H)
        return fmu.getReal(outs_r) + fmu.getInteger(outs_i)

    for k in range(1000):
        step(k)
    state = fmu.getFMUstate()
    data = fmu.serializeFMUstate(state)
    first = [step(k) for k in range(1000, 2000)]
    fmu.setFMUstate(state)
    again = [step(k) for k in range(1000, 2000)]
    fmu.setFMUstate(fmu.deSerializeFMUstate(data))
    serialised = [step(k) for k in range(1000, 2000)]
    fmu.freeFMUstate(state)
    fmu.terminate()
    fmu.freeInstance()
    return first, again, serialised


def test_fmu_state_restores_exactly(sup_c):
    first, again, serialised = _run_states(sup_c)
    assert again == first and serialised == first
    if COMPLETE:
        assert first[0] != first[-1]                  # the outputs moved: a real comparison


def test_a_state_of_another_fmu_is_refused(sup_c):
    logs = []
    _, fmu, _ = _slave(sup_c, logs)
    with pytest.raises(Exception):
        fmu.deSerializeFMUstate(b"\0" * 64)
    assert "bytes, a state of this FMU has" in logs[-1]
    fmu.freeInstance()


def test_fmpy_compile_rebuilds_it_from_its_shipped_sources(sup_c, tmp_path):
    copy = tmp_path / "RFDI_Supervisor_C.fmu"
    shutil.copy2(sup_c, copy)
    with zipfile.ZipFile(copy) as z:
        shipped = z.read("binaries/linux64/RFDI_Supervisor_C.so")
    r = fmpy_cli("compile", str(copy))
    assert r.returncode == 0, r.stdout + r.stderr
    with zipfile.ZipFile(copy) as z:
        assert z.read("binaries/linux64/RFDI_Supervisor_C.so") != shipped
    u = np.array([(0.0, 0.1, 0.0), (2.0, 0.1, 0.0)], dtype=[("time", "f8"), ("theta_ref", "f8"), ("x", "f8")])
    a = simulate_fmu(str(sup_c), stop_time=1.0, input=u)
    b = simulate_fmu(str(copy), stop_time=1.0, input=u)
    for name in a.dtype.names:
        assert_same_bits(a[name], b[name], err_msg=name)
    assert fmpy_cli("validate", str(copy)).returncode == 0


# ------------------------------------------------------------------ hosts

def _compile_host(source: Path, out: Path) -> Path:
    r = subprocess.run([find_compiler(), "-std=c99", "-O1", "-Wall", "-I", str(fmi2_headers()), "-o", str(out),
                        str(source), "-ldl"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out


def test_a_plain_c_host_runs_it_like_fmpy(sup_c, tmp_path):
    host = _compile_host(ONE_HOST, tmp_path / "host")
    md = read_model_description(str(sup_c))
    unzip = Path(extract(str(sup_c), unzipdir=str(tmp_path / "unzip")))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    args = [str(unzip / "binaries" / "linux64" / "RFDI_Supervisor_C.so"), (unzip / "resources").as_uri(), md.guid,
            repr(H), "0.5", f"i:{vr['ref_internal']}=1", f"r:{vr['x']}=0.0001", *(f"o:{vr[n]}" for n in outputs)]
    r = subprocess.run([str(host), *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    rows = np.array([[float(x) for x in line.split(",")] for line in r.stdout.splitlines()])
    ref = simulate_fmu(str(sup_c), stop_time=0.5, output_interval=H, output=outputs,
                       start_values={"ref_internal": 1, "x": 1e-4})
    assert rows.shape == (len(ref), len(outputs) + 1)
    for i, name in enumerate(outputs):
        assert_same_bits(rows[:, i + 1], ref[name], err_msg=name)


def _pair_args(plant, sup, tmp_path, stop):
    """Arguments of the pair host for the APVSEA wiring (apvsea.system.CONNECTIONS), the
    supervisor on its internal sine (apvsea.system.DEFAULTS); printed: every output of both."""
    from apvsea.system import CONNECTIONS, DEFAULTS
    mds = {k: read_model_description(str(p)) for k, p in (("plant", plant), ("supervisor", sup))}
    var = {k: {v.name: v for v in md.modelVariables} for k, md in mds.items()}
    dirs = {k: Path(extract(str(p), unzipdir=str(tmp_path / k))) for k, p in (("plant", plant), ("supervisor", sup))}
    binary = lambda k: str(dirs[k] / "binaries" / "linux64" / f"{mds[k].coSimulation.modelIdentifier}.so")
    args = [repr(H), repr(stop), binary("supervisor"), (dirs["supervisor"] / "resources").as_uri(), mds["supervisor"].guid,
            binary("plant"), (dirs["plant"] / "resources").as_uri(), mds["plant"].guid]
    for name, value in DEFAULTS["supervisor"].items():
        v = var["supervisor"][name]
        args.append(f"s{'i' if v.type == 'Integer' else 'r'}:{v.valueReference}={value}")
    for src, dst in CONNECTIONS:
        (sc, sn), (dc, dn) = src.split("."), dst.split(".")
        s, d = var[sc][sn], var[dc][dn]
        args.append(f"{sc[0]}{dc[0]}{'i' if s.type == 'Integer' else ''}:{s.valueReference}>{d.valueReference}")
    printed = []
    for k in ("supervisor", "plant"):
        for v in mds[k].modelVariables:
            if v.causality == "output" and v.type in ("Real", "Integer"):
                args.append(f"{k[0]}o{'i' if v.type == 'Integer' else ''}:{v.valueReference}")
                printed.append(f"{k}.{v.name}")
    return args, printed


def test_a_plain_c_host_runs_the_compiled_pair_like_our_master(sup_c, tmp_path):
    """The compiled pair (APVSEA_Plant_ME.fmu + RFDI_Supervisor_C.fmu) in a C host with no
    Python: every output of both at every communication point bit-equal to our master's run."""
    from fmus.build_me import build_plant_me
    from apvsea.system import coupled_system, DEFAULTS, ORDER
    from cosim import GaussSeidel, simulate_system
    plant = build_plant_me(tmp_path / "me")
    stop = 1.0
    host = _compile_host(PAIR_HOST, tmp_path / "pair_host")
    args, printed = _pair_args(plant, sup_c, tmp_path, stop)
    r = subprocess.run([str(host), *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rows = np.array([[float(x) for x in line.split(",")] for line in r.stdout.splitlines()])
    system = coupled_system(plant, sup_c, parameters={"supervisor": dict(DEFAULTS["supervisor"])})
    ref = simulate_system(system, stop_time=stop, algorithm=GaussSeidel(list(ORDER)), record=printed)
    assert rows.shape == (len(ref), len(printed) + 1)
    assert_same_bits(rows[:, 0], ref["time"])
    for i, name in enumerate(printed):
        assert_same_bits(rows[:, i + 1], ref[name].astype(float), err_msg=name)
    assert np.ptp(ref["plant.theta_o_true"]) > 1e-3 or not COMPLETE     # the link moved (with the real step)


# ------------------------------------------------------------------ the same outputs as RFDI_Supervisor.fmu

@needs_step
def test_bit_identical_to_the_pythonfmu_supervisor_over_the_paper_scenarios(sup_c, pythonfmu_pair, tmp_path):
    """Each paper scenario through our master with the pythonfmu plant and either supervisor:
    every recorded signal bit-equal."""
    from apvsea.run import run
    from apvsea.scenarios import PAPER_SCENARIOS
    py_dir, py_runs = pythonfmu_pair
    c_dir = tmp_path / "c"
    c_dir.mkdir()
    shutil.copy(py_dir / "APVSEA_Plant.fmu", c_dir / "APVSEA_Plant.fmu")
    shutil.copy(sup_c, c_dir / "RFDI_Supervisor.fmu")      # the system takes its supervisor by file name
    for sc in PAPER_SCENARIOS:
        a, b = py_runs[sc.name], run(sc, c_dir, progress=False)
        for name in a.dtype.names:
            assert_same_bits(b[name], a[name], err_msg=f"{sc.name}: {name}")


@needs_step
def test_the_compiled_pair_reproduces_the_pythonfmu_pair(sup_c, sup_py, pythonfmu_pair, tmp_path):
    """APVSEA_Plant_ME.fmu + RFDI_Supervisor_C.fmu (`--compiled`) against the pythonfmu pair:
    every recorded signal of the paper scenarios bit-equal, and a campaign sample with one run
    per operating condition (both masters, faults and fault-free) gives the same results."""
    from apvsea import campaign
    from apvsea.run import close_reused, run
    from apvsea.scenarios import PAPER_SCENARIOS
    from fmus.build import build_plant
    from fmus.build_me import build_plant_me
    folder = tmp_path / "fmus"
    build_plant(folder)
    build_plant_me(folder)
    shutil.copy(sup_py, folder / "RFDI_Supervisor.fmu")
    shutil.copy(sup_c, folder / "RFDI_Supervisor_C.fmu")
    for sc in PAPER_SCENARIOS:         # the pythonfmu pair's run (the same FMUs): the module's
        a, b = pythonfmu_pair[1][sc.name], run(sc, folder, progress=False, compiled=True)
        for name in a.dtype.names:
            assert_same_bits(b[name], a[name], err_msg=f"{sc.name}: {name}")
    every = campaign.sample_runs(60, seed=11)
    specs = [next(s for s in every if s.condition == c) for c in campaign.CONDITIONS]
    assert {s.master for s in specs} == set(campaign.MASTERS) and len({s.component for s in specs}) > 3
    from rfdi_fmu.settings import POLICIES
    py, c = (campaign.run_campaign(specs, folder, POLICIES, compiled=k) for k in (False, True))
    close_reused()
    assert json.dumps(py) == json.dumps(c)          # repr of every float: -0.0 is not 0.0


@needs_step
def test_apvsea_simulate_compiled_writes_the_pythonfmu_pairs_results(all_fmus, tmp_path):
    """`apvsea simulate --compiled` runs the compiled pair (built by `apvsea build`): the same
    result.csv and summary.json as without it."""
    from apvsea.cli import main
    folder = all_fmus[0].parent
    assert (folder / "RFDI_Supervisor_C.fmu").exists()
    for flag, out in (([], "py"), (["--compiled"], "c")):
        assert main(["simulate", "--scenario", "cable", "--fmus", str(folder), "--out", str(tmp_path / out), *flag]) == 0
    for name in ("result.csv", "summary.json"):
        assert (tmp_path / "c" / name).read_bytes() == (tmp_path / "py" / name).read_bytes(), name


@needs_step
@pytest.mark.parametrize("name", ["motor_encoder", "cable"])
def test_libcosim_runs_the_compiled_pair_as_our_master_runs_the_pythonfmu_pair(sup_c, sup_py, tmp_path, name):
    """Another master (libcosim, Jacobi) on the compiled pair: mode, isolation and every sensor
    reading at every sample bit-equal to our master's Jacobi run of the pythonfmu pair -- what
    tests/test_libcosim.py compares for the pythonfmu pair in both masters (the torque command
    is left out there too; here it differed in its last bits in 5869 of 6001 samples of the
    motor-encoder run, unexplained so far)."""
    pytest.importorskip("libcosimpy")
    from apvsea.scenarios import PAPER_SCENARIOS
    from cosim.libcosim import simulate_libcosim
    from fmus.build import build_plant
    from fmus.build_me import build_plant_me
    from tests.test_libcosim import RECORD, system_for
    sc = next(s for s in PAPER_SCENARIOS if s.name == name)
    plant, me = build_plant(tmp_path / "py"), build_plant_me(tmp_path / "c")
    theirs = simulate_libcosim(system_for(me, sup_c, sc, torque_delay=1), sc.stop_time, scenario=sc.events(),
                               record=RECORD)
    from cosim import simulate_system
    ours = simulate_system(system_for(plant, sup_py, sc, torque_delay=1), sc.stop_time, scenario=sc.events(),
                           record=RECORD, progress=False)
    assert len(theirs) == len(ours)
    for var in ("supervisor.mode", "supervisor.isolated", "plant.theta_m", "plant.theta_o", "plant.x"):
        assert_same_bits(theirs[var], ours[var], var)
    from common.names import COMPONENTS
    assert theirs["supervisor.isolated"][-1] == 1 + list(COMPONENTS).index(name)


def test_fmpy_simulate_steps_the_compiled_supervisor_at_its_period(sup_c):
    """As the pythonfmu supervisor (tests/test_supervisor_held.py): a bare ``fmpy simulate``
    steps at the period, and the description says no other step is taken."""
    from tests.test_supervisor_held import assert_fmpy_steps_at_the_period
    assert_fmpy_steps_at_the_period(sup_c)


@pytest.mark.parametrize("which", ["python", "compiled"])
def test_a_non_finite_input_is_logged_once_naming_it(which, sup_py, sup_c):
    """A NaN reading in a replayed log (an outside probe found it handled silently): each FMU logs
    one warning naming the input, the time and what the supervisor makes of it (the pythonfmu FMU
    forwards its log with debug logging only: pythonfmu 0.7), once however many rows are bad."""
    from fmpy import simulate_fmu
    t = np.arange(0.0, 0.5, 1e-3)
    log = np.zeros(len(t), dtype=[("time", "f8"), ("theta_m", "f8"), ("theta_o", "f8"), ("x", "f8")])
    log["time"] = t
    log["x"][300:303] = np.nan
    log["theta_o"][400] = np.inf
    messages = []
    simulate_fmu(str(sup_py if which == "python" else sup_c), stop_time=0.49, output_interval=1e-3, input=log,
                 output=["mode"], debug_logging=which == "python",
                 logger=lambda *a: messages.append(a[-1].decode() if isinstance(a[-1], bytes) else str(a[-1])))
    found = [m for m in messages if "input '" in m]
    assert len(found) == 2, found
    assert "t = 0.300000 s: input 'x' is nan" in found[0] and "potentiometer" in found[0]
    assert "t = 0.400000 s: input 'theta_o' is inf" in found[1] and "link encoder" in found[1]
