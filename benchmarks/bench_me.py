"""10 s of plant simulation: the compiled plant FMU (C, ME and CS) against the pythonfmu plant.

``python benchmarks/bench_me.py [FMU_DIR]`` builds both plant FMUs into FMU_DIR (default: a
temporary folder) and times, best of 3 (wall clock):

* ``simulate_fmu`` (fmpy's own loop, recording every output at 1 kHz): pythonfmu CS, compiled
  CS, compiled ME with CVode (rtol 1e-6 and 1e-8; sensors sampled at 1 kHz = 10 000 time
  events, each one a CVode restart in fmpy's Python event loop; and at 100 Hz);
* the bare step loop (``fmi2DoStep`` 10 000 times, no recording) of both CS plants: the cost of
  the plant itself without fmpy's per-step Python overhead.

The input is the open-loop test input of ``apvsea.plant_run`` (static torque + 1 Hz sine,
timing belt 02 broken at 5 s).  Prints the times and the ratios to the pythonfmu plant.
"""
from __future__ import annotations

import contextlib
import io
import math
import sys
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

from apvsea.plant_run import test_input
from fmus.build import build_plant
from fmus.build_me import build_plant_me

STOP = 10.0
STEP = 1e-3
START = {"theta_o_start": 0.4}


def _best(f, n=3) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def _inputs():
    u = test_input(STOP, {}, "timing_belt", 5.0, STEP)
    u["tau_m"] += 0.0006366197723675814 * 14.7 * 0.15 * math.sin(0.4) / 0.03
    return u


def bare_loop(fmu: Path) -> float:
    """Wall time [s] of 10 000 set-inputs + fmi2DoStep calls, no recording."""
    md = read_model_description(str(fmu))
    unzip = extract(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    u = _inputs()

    def run():   # a new FMU2Slave each time: fmpy's freeInstance also unloads the library
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="bench")
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setReal([vr["theta_o_start"]], [START["theta_o_start"]])
        slave.exitInitializationMode()
        tau_vr, belt_vr = [vr["tau_m"]], [vr["fault_timing_belt"]]
        for k in range(int(round(STOP / STEP))):
            slave.setReal(tau_vr, [float(u["tau_m"][k])])
            slave.setInteger(belt_vr, [int(u["fault_timing_belt"][k])])
            slave.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=STEP)
        slave.terminate()
        slave.freeInstance()

    t = _best(run)
    return t


def main(argv: list[str]) -> int:
    folder = Path(argv[0]) if argv else Path(tempfile.mkdtemp())
    py_fmu, c_fmu = build_plant(folder), build_plant_me(folder)
    u = _inputs()
    rows = []

    def sim(fmu, start=None, **kw):
        def run():
            with contextlib.redirect_stdout(io.StringIO()):     # fmpy's "missing input" notes
                simulate_fmu(str(fmu), stop_time=STOP, output_interval=STEP, input=u,
                             start_values=dict(START, **(start or {})), **kw)
        return run

    rows.append(("simulate_fmu, pythonfmu CS", _best(sim(py_fmu, step_size=STEP))))
    rows.append(("simulate_fmu, compiled CS", _best(sim(c_fmu, fmi_type="CoSimulation", step_size=STEP))))
    rows.append(("simulate_fmu, compiled ME, CVode rtol 1e-6",
                 _best(sim(c_fmu, fmi_type="ModelExchange", relative_tolerance=1e-6, record_events=False))))
    rows.append(("simulate_fmu, compiled ME, CVode rtol 1e-8",
                 _best(sim(c_fmu, fmi_type="ModelExchange", relative_tolerance=1e-8, record_events=False))))
    rows.append(("simulate_fmu, compiled ME, rtol 1e-6, 10 ms samples",
                 _best(sim(c_fmu, {"sample_period": 0.01}, fmi_type="ModelExchange", relative_tolerance=1e-6,
                           record_events=False))))
    rows.append(("bare doStep loop, pythonfmu CS", bare_loop(py_fmu)))
    rows.append(("bare doStep loop, compiled CS", bare_loop(c_fmu)))
    base = {"simulate_fmu": rows[0][1], "bare": rows[5][1]}
    print(f"10 s of plant simulation (1 ms communication / sample step), best of 3, {folder}")
    for name, t in rows:
        ref = base["bare"] if name.startswith("bare") else base["simulate_fmu"]
        print(f"  {name:52s} {t:7.3f} s   pythonfmu / this = {ref / t:6.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
