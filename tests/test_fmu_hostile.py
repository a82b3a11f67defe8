"""The FMUs under hostile use (issues 13 item 5 and 14): an illegal FMI call is never answered
OK and never crashes the host; FMU state restores exactly (or is refused).

pythonfmu's wrapper turns every exception of a slave into fmi2Fatal (it has no path from
Python to fmi2Error: common/slave_table.py), so the pythonfmu FMUs refuse with Fatal; the
compiled ME FMU with fmi2Error.  Every FMU runs in a subprocess: a segfault shows as a signal.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

ROOT = Path(__file__).resolve().parent.parent
RUNNER = Path(__file__).with_name("fmi_sequence_runner.py")
pytestmark = pytest.mark.slow
H = 1e-3


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    from apvsea.build import build_all
    d = tmp_path_factory.mktemp("fmus")
    build_all(d)
    return d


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
         "APVSEA_Plant_ME.fmu"]


@pytest.mark.parametrize("name", NAMES)
def test_illegal_calls_are_refused_and_never_crash(fmus, name):
    report = _run(fmus / name, list(ILLEGAL.values()))
    for (what, seq), statuses in zip(ILLEGAL.items(), report):
        first_bad = next(i for i, (s, _) in enumerate(statuses) if s != 0)
        expected = {"fixed parameter after initialization": 4, "negative step": 3,
                    "communication point not the current time": 4, "doStep after terminate": 5,
                    "doStep before initialization": 1, "retried doStep and terminate after a fatal status": 3}[what]
        assert first_bad == expected, f"{name}, {what}: {statuses}"
        after = [(s, c) for (s, _), (c, _) in zip(statuses[first_bad:], seq[first_bad:])
                 if not (c == "get" and statuses[first_bad][0] == 3)]   # gets are allowed after fmi2Error
        assert all(s != 0 for s, _ in after), f"{name}, {what}: OK after a refusal {statuses}"
        assert statuses[first_bad][0] in (3, 4), f"{name}, {what}: {statuses}"    # Error or Fatal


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
    r = subprocess.run([sys.executable, "-c", STATE_SCRIPT, str(fmus / name)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    if "refused" in got:
        assert got["refused"] in (3, 4) and not got["declared"], got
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
        if call == "reset":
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
        elif call == "get":
            ok = True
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
@pytest.mark.parametrize("name", ["APVSEA_Plant.fmu", "RFDI_Supervisor.fmu", "APVSEA_Plant_ME.fmu"])
def test_random_call_sequences_no_crash_no_ok_for_illegal_outputs_finite(fmus, name, batch):
    for seq, statuses in zip(batch, _run(fmus / name, [START[:0] + s for s in batch])):
        for (call, arg), ok, (status, values) in zip(seq, _expected(seq), statuses):
            if not ok and not (call == "get" and name.endswith("_ME.fmu")):
                assert status != 0, f"{name}: OK for the illegal {call} {arg} in {seq}"
            if status == 0 and values is not None:
                assert all(math.isfinite(v) for v in values), f"{name}: non-finite output after {seq}"
