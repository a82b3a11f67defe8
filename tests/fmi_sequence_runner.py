"""Run FMI call sequences on a co-simulation FMU through fmpy's FMU2Slave (a subprocess of
tests/test_fmu_hostile.py, so that a crash of the host is seen as a signal, not lost).

stdin: JSON ``{"fmu": path, "sequences": [[[call, arg], ...], ...]}``; stdout: JSON list, per
sequence, per call ``[status, values or None]`` (status 0 OK ... 4 Fatal)."""
import json
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def main():
    job = json.load(sys.stdin)
    md = read_model_description(job["fmu"])
    unzipdir = extract(job["fmu"])
    real = [v for v in md.modelVariables if v.type == "Real"]
    outputs = [v.valueReference for v in real if v.causality == "output"]
    inputs = [v.valueReference for v in real if v.causality == "input"] or outputs[:1]
    fixed = [v.valueReference for v in real if v.variability == "fixed"]
    fixed_start = {v.valueReference: float(v.start) for v in real if v.variability == "fixed"}
    report = []
    for seq in job["sequences"]:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="hostile")
        fmu.instantiate()
        t, states, out = 0.0, [], []
        for call, arg in seq:
            values = None
            try:
                if call == "setup":
                    fmu.setupExperiment(startTime=0.0)
                elif call == "enter":
                    fmu.enterInitializationMode()
                elif call == "exit":
                    fmu.exitInitializationMode()
                elif call == "step":
                    at = t + arg["offset"]
                    fmu.doStep(at, arg["h"])
                    t = at + arg["h"]
                elif call == "set_fixed":
                    vr = fixed[arg % len(fixed)]
                    fmu.setReal([vr], [fixed_start[vr]])
                elif call == "set_input":
                    fmu.setReal([inputs[arg["i"] % len(inputs)]], [arg["value"]])
                elif call == "get":
                    values = fmu.getReal(outputs)
                elif call == "terminate":
                    fmu.terminate()
                elif call == "reset":
                    fmu.reset()
                    t = 0.0
                status = 0
            except Exception as e:                 # fmpy raises on a status above Warning
                status = getattr(e, "status", 99)
            out.append([status, values])
        fmu.freeInstance()
        report.append(out)
    print("\nREPORT " + json.dumps(report))


if __name__ == "__main__":
    main()
