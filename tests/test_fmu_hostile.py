"""The FMUs under hostile use (issues 13 item 5 and 14): an illegal FMI call is answered
fmi2Error (never OK, never Fatal) and never crashes the host; FMU state restores exactly (or
is refused).

The pythonfmu FMUs answer through their FMI shim (fmus/shim.py: pythonfmu's own wrapper
knows only fmi2Fatal), the compiled ME FMU by itself.  Every FMU runs in a subprocess: a
segfault shows as a signal.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from tests.built import built_or_skip
from hypothesis import HealthCheck, given, settings, strategies as st

ROOT = Path(__file__).resolve().parent.parent
RUNNER = Path(__file__).with_name("fmi_sequence_runner.py")
pytestmark = pytest.mark.slow
H = 1e-3


@pytest.fixture(scope="module")
def fmus(all_fmus):
    """The folder of every artefact `apvsea build` writes (the session's ``all_fmus``, read only
    here: the hosts load the FMUs; was a build_all of this module's own, ~12 s of CPU)."""
    return all_fmus[0].parent


def _run(fmu: Path, sequences) -> list:
    r = subprocess.run([sys.executable, str(RUNNER)], input=json.dumps({"fmu": str(fmu), "sequences": sequences}),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"host crashed (status {r.returncode}): {r.stderr[-2000:]}"
    return json.loads(r.stdout.rsplit("REPORT ", 1)[1])


START = [["setup", None], ["enter", None], ["exit", None]]
STEP = ["step", {"offset": 0.0, "h": H}]
ILLEGAL = {
    "fixed parameter after initialization": START + [STEP, ["set_fixed", 0]],
    "negative step": START + [["step", {"offset": 0.0, "h": -H}]],
    "communication point not the current time": START + [STEP, ["step", {"offset": 0.5, "h": H}]],
    "doStep after terminate": START + [STEP, ["terminate", None], STEP],
    "doStep before initialization": [["setup", None], STEP],
    "retried doStep and terminate after a fatal status": START + [["step", {"offset": 0.0, "h": -H}], STEP,
                                                                   ["terminate", None], ["get", None]],
}
NAMES = ["APVSEA_Plant.fmu", "RFDI_Supervisor.fmu", "APVSEA_FaultSource.fmu", "APVSEA_Axis.fmu",
         "APVSEA_Plant_ME.fmu", "RFDI_Supervisor_C.fmu"]


def _built(fmus: Path, name: str) -> Path:
    """``fmus/name``; skipped if `apvsea build` did not write it for want of a C compiler."""
    return built_or_skip(fmus, name)


@pytest.mark.parametrize("name", NAMES)
def test_illegal_calls_are_refused_and_never_crash(fmus, name):
    report = _run(_built(fmus, name), list(ILLEGAL.values()))
    for (what, seq), statuses in zip(ILLEGAL.items(), report):
        first_bad = next(i for i, (s, _) in enumerate(statuses) if s != 0)
        expected = {"fixed parameter after initialization": 4, "negative step": 3,
                    "communication point not the current time": 4, "doStep after terminate": 5,
                    "doStep before initialization": 1, "retried doStep and terminate after a fatal status": 3}[what]
        assert first_bad == expected, f"{name}, {what}: {statuses}"
        assert statuses[first_bad][0] == 3, f"{name}, {what}: not fmi2Error {statuses}"
        after = [s for (s, _), (c, _) in zip(statuses[first_bad:], seq[first_bad:])
                 if c != "get"]                                    # gets are allowed after fmi2Error
        assert all(s == 3 for s in after), f"{name}, {what}: not fmi2Error after a refusal {statuses}"


RECOVER = START + [STEP, ["step", {"offset": 0.0, "h": -H}], STEP, ["reset", None]] + START + [STEP, STEP, ["get", None],
                                                                                             ["terminate", None]]


@pytest.mark.parametrize("name", NAMES)
def test_after_an_error_reset_gives_a_working_instance(fmus, name):
    (statuses,) = _run(_built(fmus, name), [RECOVER])
    assert [s for s, _ in statuses] == [0, 0, 0, 0, 3, 3] + [0] * 8, f"{name}: {statuses}"
    assert all(math.isfinite(v) for v in statuses[-2][1])


def test_a_refusal_by_the_python_slave_is_fmi2error_and_reset_recovers(fmus):
    """The supervisor itself refuses a step other than its control period (a Python exception
    behind the shim): fmi2Error, the log names the step, and the instance works after reset."""
    seq = START + [["step", {"offset": 0.0, "h": 10 * H}], STEP, ["reset", None]] + START + [STEP, ["get", None]]
    r = subprocess.run([sys.executable, str(RUNNER)], capture_output=True, text=True, timeout=300,
                       input=json.dumps({"fmu": str(fmus / "RFDI_Supervisor.fmu"), "sequences": [seq]}))
    assert r.returncode == 0, r.stderr[-2000:]
    (statuses,) = json.loads(r.stdout.rsplit("REPORT ", 1)[1])
    assert [s for s, _ in statuses] == [0, 0, 0, 3, 3, 0, 0, 0, 0, 0, 0], statuses
    log = r.stdout.rsplit("REPORT ", 1)[0]
    assert "fmi2DoStep failed: ValueError" in log and "communication step 0.01 s refused" in log, log
    assert "answered fmi2Error by the FMU's FMI shim" in log, log


def test_the_pythonfmu_fmus_carry_the_shim(fmus):
    import zipfile
    for name in NAMES[:-2] + ["APVSEA_System.fmu"]:
        ident = name[:-len(".fmu")]
        names = zipfile.ZipFile(fmus / name).namelist()
        assert {f"binaries/linux64/{ident}.so", f"binaries/linux64/{ident}.pythonfmu.so"} <= set(names), name


RESTORE_SCRIPT = r"""
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
fixed = [v.valueReference for v in md.modelVariables if v.variability == "fixed" and v.type == "Real"][0]
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="restore")
fmu.instantiate(); fmu.setupExperiment(startTime=0.0); fmu.enterInitializationMode(); fmu.exitInitializationMode()
for k in range(300):
    fmu.doStep(k * 1e-3, 1e-3)
s = fmu.getFMUstate()
b = fmu.serializeFMUstate(s)
statuses = []
for bad in (lambda: fmu.setReal([fixed], [1.0]), lambda: fmu.doStep(0.0, 1e-3)):
    try:
        bad(); statuses.append(0)
    except Exception as e:
        statuses.append(getattr(e, "status", 99))
runs = []
for state in (s, fmu.deSerializeFMUstate(b)):
    fmu.setFMUstate(state)
    row = []
    for k in range(300, 400):
        fmu.doStep(k * 1e-3, 1e-3)
        row.append(fmu.getReal(outs))
    runs.append(row)
fmu.freeFMUstate(s)
fmu.terminate(); fmu.freeInstance()
ref = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="reference")
ref.instantiate(); ref.setupExperiment(startTime=0.0); ref.enterInitializationMode(); ref.exitInitializationMode()
row = []
for k in range(400):
    ref.doStep(k * 1e-3, 1e-3)
    if k >= 300:
        row.append(ref.getReal(outs))
print(json.dumps({"statuses": statuses, "same": runs[0] == row, "same_serialized": runs[1] == row}))
"""


@pytest.mark.parametrize("name", ["APVSEA_Plant.fmu", "RFDI_Supervisor.fmu", "RFDI_Supervisor_C.fmu"])
def test_set_fmu_state_after_an_error_continues_as_without_the_error(fmus, name):
    """FMI 2.0 section 2.1.3: after fmi2Error a state saved before may be set again."""
    r = subprocess.run([sys.executable, "-c", RESTORE_SCRIPT, str(_built(fmus, name))], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got == {"statuses": [3, 3], "same": True, "same_serialized": True}, got


STATE_SCRIPT = r"""
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="state")
fmu.instantiate(); fmu.setupExperiment(startTime=0.0); fmu.enterInitializationMode(); fmu.exitInitializationMode()
var = {v.name: v for v in md.modelVariables}
outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type in ("Real", "Integer")]
ins = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
import math
def step(k):
    if ins:
        fmu.setReal(ins, [0.05 * math.sin(0.003 * k * (i + 1)) for i in range(len(ins))])
    fmu.doStep(k * 1e-3, 1e-3)
    return fmu.getReal([v for v in outs if var_types[v] == "Real"]) + fmu.getInteger([v for v in outs if var_types[v] == "Integer"])
var_types = {v.valueReference: v.type for v in md.modelVariables}
for k in range(1000):
    step(k)
try:
    s = fmu.getFMUstate()
except Exception as e:
    print(json.dumps({"refused": getattr(e, "status", None), "declared": md.coSimulation.canGetAndSetFMUstate}))
    sys.exit(0)
b = fmu.serializeFMUstate(s) if md.coSimulation.canSerializeFMUstate else None
a = [step(k) for k in range(1000, 2000)]
fmu.setFMUstate(s)
again = [step(k) for k in range(1000, 2000)]
de = None
if b is not None:
    fmu.setFMUstate(fmu.deSerializeFMUstate(b))
    de = [step(k) for k in range(1000, 2000)]
print(json.dumps({"declared": md.coSimulation.canGetAndSetFMUstate, "same": a == again,
                  "same_serialized": de == a if de is not None else None, "moved": a[0] != a[-1]}))
"""


@pytest.mark.parametrize("name", NAMES + ["APVSEA_System.fmu"])
def test_fmu_state_restores_exactly_or_is_refused(fmus, name):
    r = subprocess.run([sys.executable, "-c", STATE_SCRIPT, str(_built(fmus, name))], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    if "refused" in got:
        assert got["refused"] == 3 and not got["declared"], got
    else:
        assert got["declared"] and got["same"], got
        assert got["moved"] or name in ("APVSEA_FaultSource.fmu", "APVSEA_Axis.fmu"), got   # inputs drive these
        assert got["same_serialized"] in (True, None), got


# ---------------------------------------------------------------- property-based sequences
CALL = st.one_of(
    st.sampled_from([["setup", None], ["enter", None], ["exit", None], ["get", None], ["terminate", None],
                     ["reset", None]]),
    st.tuples(st.just("step"), st.fixed_dictionaries({
        "offset": st.sampled_from([0.0, 0.0, 0.0, -H, 0.25]),
        "h": st.sampled_from([H, H, H, 2 * H, 0.0, -H, math.inf])})).map(list),
    st.tuples(st.just("set_fixed"), st.integers(0, 50)).map(list),
    st.tuples(st.just("set_input"), st.fixed_dictionaries({
        "i": st.integers(0, 5), "value": st.floats(-1.0, 1.0)})).map(list),
)


def _expected(seq):
    """Per call, whether it is legal (the FMI 2.0 co-simulation state machine)."""
    phase, t, legal = "instantiated", 0.0, []
    for call, arg in seq:
        if call in ("reset", "get"):     # FMI 2.0: gets in every state, after an error "for debugging"
            ok = True
        elif phase == "failed":
            ok = False
        elif call == "setup":
            ok = phase == "instantiated"
        elif call == "enter":
            ok = phase == "instantiated"
        elif call == "exit":
            ok = phase == "init"
        elif call == "step":
            ok = phase == "step" and arg["offset"] == 0.0 and 0.0 < arg["h"] < math.inf
        elif call == "set_fixed":
            ok = phase in ("instantiated", "init")
        elif call == "set_input":
            ok = phase in ("instantiated", "init", "step")
        else:               # terminate
            ok = phase in ("init", "step")
        legal.append(ok)
        if call == "reset":
            phase = "instantiated"
        elif not ok:
            phase = "failed"
        elif call == "enter":
            phase = "init"
        elif call == "exit":
            phase = "step"
        elif call == "terminate":
            phase = "terminated"
    return legal


@settings(max_examples=4, deadline=None, suppress_health_check=list(HealthCheck))
@given(batch=st.lists(st.lists(CALL, min_size=1, max_size=25), min_size=6, max_size=6))
@pytest.mark.parametrize("name", ["APVSEA_Plant.fmu", "RFDI_Supervisor.fmu", "APVSEA_Plant_ME.fmu",
                                  "RFDI_Supervisor_C.fmu"])
def test_random_call_sequences_no_crash_no_ok_for_illegal_outputs_finite(fmus, name, batch):
    for seq, statuses in zip(batch, _run(_built(fmus, name), [START[:0] + s for s in batch])):
        for (call, arg), ok, (status, values) in zip(seq, _expected(seq), statuses):
            assert status in (0, 3), f"{name}: status {status} for {call} {arg} in {seq}"   # never Fatal
            if not ok:
                assert status == 3, f"{name}: OK for the illegal {call} {arg} in {seq}"
            if status == 0 and values is not None:
                assert all(math.isfinite(v) for v in values), f"{name}: non-finite output after {seq}"
