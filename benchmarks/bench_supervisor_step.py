"""Cost of one supervisor step, in-process and through the FMU, against the 1 ms control period.

Usage: ``python benchmarks/bench_supervisor_step.py [steps]``.  Not a timed test: prints
microseconds per step (median of 5 repetitions) for
  * ``Supervisor.step`` in-process (the plain class);
  * one FMI step through fmpy's FMU2Slave (set the 4 inputs, doStep, get the 23 outputs in
    two batched calls), the supervisor FMU built into a temporary folder.
The inputs are a recorded nominal closed-loop run (the in-process APVSEAPlant).
"""
from __future__ import annotations

import contextlib
import io
import math
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from plant_model.plant import APVSEAPlant  # noqa: E402
from rfdi_fmu.supervisor import Supervisor  # noqa: E402

PERIOD = 1e-3


def record(steps: int) -> list[tuple]:
    plant, sup = APVSEAPlant(), Supervisor()
    y, out = plant.readings, []
    for k in range(steps):
        ref = 0.5 * math.sin(math.pi * k * PERIOD)
        out.append((*y, ref))
        y = plant.step(PERIOD, sup.step(*y, ref))
    return out


def bench_inprocess(data) -> float:
    sup = Supervisor()
    t0 = time.perf_counter()
    for y in data:
        sup.step(*y)
    return (time.perf_counter() - t0) / len(data) * 1e6


def bench_fmu(data) -> float:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from pythonfmu.builder import FmuBuilder

    tmp = Path(tempfile.mkdtemp())
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            fmu = FmuBuilder.build_FMU(ROOT / "rfdi_fmu" / "rfdi_supervisor_slave.py", dest=tmp,
                                       project_files=[ROOT / "rfdi_fmu", ROOT / "plant_model"])
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        unzip = extract(str(fmu), str(tmp / "x"))
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="sup")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        inputs = [vr[n] for n in ("theta_m", "theta_o", "x", "theta_ref")]
        reals = [vr[n] for n in ["tau_m"] + [f"{p}{i}" for p in ("r", "thr", "doubt", "cusum") for i in range(1, 5)]]
        ints = [vr[n] for n in ["mode", "isolated"] + [f"alarm{i}" for i in range(1, 5)]]
        t = 0.0
        t0 = time.perf_counter()
        for y in data:
            s.setReal(inputs, list(y))
            s.doStep(t, PERIOD)
            s.getReal(reals)
            s.getInteger(ints)
            t += PERIOD
        dt = (time.perf_counter() - t0) / len(data) * 1e6
        s.terminate()
        s.freeInstance()
        return dt
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(steps: int = 3000) -> None:
    data = record(steps)
    inproc = statistics.median(bench_inprocess(data) for _ in range(5))
    fmu = statistics.median(bench_fmu(data) for _ in range(3))
    print(f"supervisor step, {steps} steps of a nominal run (period {PERIOD * 1e6:.0f} us):")
    print(f"  in-process Supervisor.step : {inproc:8.1f} us/step  ({inproc / (PERIOD * 1e6):.1%} of the period)")
    print(f"  through the FMU (fmpy)     : {fmu:8.1f} us/step  ({fmu / (PERIOD * 1e6):.1%} of the period)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3000)
