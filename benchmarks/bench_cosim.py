"""Wall time per macro step: a 10 s run at 1 ms of plant + supervisor, recording every output.

Rows:
- ``ours``: :func:`cosim.simulate_system`, Gauss-Seidel (supervisor, plant) as ``apvsea
  simulate``, and Jacobi;
- ``libcosim``: :func:`cosim.libcosim.simulate_libcosim` (Jacobi), a time-series
  observer on the same variables;
- ``bare``: the same FMI calls in a plain loop on fmpy's FMU2Slave (ctypes functions with
  pre-built arrays, one set/get per type and component, outputs copied into numpy rows):
  the floor of any master in this process;
- ``python work``: the FMUs' own Python per step, without FMI: each pythonfmu slave's
  ``do_step`` called in-process, and the core classes' ``step`` (APVSEAPlant, Supervisor).

Run: ``python benchmarks/bench_cosim.py [--repeat N]``; writes
``benchmarks/results_cosim.json``.  Times are the best of N interleaved rounds (default 3),
set-up (instantiation, initialisation) included; the whole-run rows are divided by the
10 000 steps.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from ctypes import POINTER, c_double, c_int, c_uint, c_void_p
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim import GaussSeidel, simulate_system  # noqa: E402
from fmus.build import build_plant, build_supervisor  # noqa: E402
from apvsea.system import ORDER, coupled_system, defaults_for  # noqa: E402

STOP, H = 10.0, 1e-3
N = round(STOP / H)


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bare_loop(system) -> np.ndarray:
    """Gauss-Seidel (supervisor, plant) with direct FMI calls; returns the recorded rows."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    slaves = {}
    for name, path in system.components.items():
        unzip = extract(str(path))
        md = read_model_description(unzip)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        variables = {v.name: v for v in md.modelVariables}
        for k, v in system.parameters.get(name, {}).items():
            (fmu.setInteger if variables[k].type == "Integer" else fmu.setReal)([variables[k].valueReference], [v])
        fmu.exitInitializationMode()
        slaves[name] = (fmu, variables, md)

    def vrs(names, variables):
        return (c_uint * len(names))(*(variables[n].valueReference for n in names))

    ops = {}
    for name, (fmu, variables, md) in slaves.items():
        real = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        integer = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Integer"]
        ops[name] = dict(fmu=fmu, c=c_void_p(fmu.component), real=real, integer=integer,
                         real_vr=vrs(real, variables), int_vr=vrs(integer, variables),
                         real_buf=np.zeros(len(real)), int_buf=np.zeros(len(integer), np.int32))
    p, s = ops["plant"], ops["supervisor"]
    pv = slaves["plant"][1]
    sv = slaves["supervisor"][1]
    sensors = ["theta_m", "theta_o", "x"]
    s_in_vr = vrs(sensors, sv)
    s_in = np.zeros(3)
    p_in_vr = vrs(["tau_m"], pv)
    p_in = np.zeros(1)
    sensor_idx = np.array([p["real"].index(n) for n in sensors])
    tau_idx = s["real"].index("tau_m")
    rows_real = np.zeros((N + 1, len(p["real"]) + len(s["real"])))
    rows_int = np.zeros((N + 1, len(s["int_buf"])), np.int32)
    ptr = lambda a, t: a.ctypes.data_as(POINTER(t))  # noqa: E731
    p_real, s_real, s_int = ptr(p["real_buf"], c_double), ptr(s["real_buf"], c_double), ptr(s["int_buf"], c_int)
    s_in_p, p_in_p = ptr(s_in, c_double), ptr(p_in, c_double)
    pdll, sdll = p["fmu"].dll, s["fmu"].dll
    p_get, s_get, s_geti = pdll.fmi2GetReal, sdll.fmi2GetReal, sdll.fmi2GetInteger
    p_set, s_set, p_step, s_step = pdll.fmi2SetReal, sdll.fmi2SetReal, pdll.fmi2DoStep, sdll.fmi2DoStep
    pc, sc = p["c"], s["c"]
    npr, nsr, nsi = len(p["real"]), len(s["real"]), len(s["integer"])
    p_get(pc, p["real_vr"], npr, p_real)
    s_get(sc, s["real_vr"], nsr, s_real)
    s_geti(sc, s["int_vr"], nsi, s_int)
    rows_real[0, :npr], rows_real[0, npr:], rows_int[0] = p["real_buf"], s["real_buf"], s["int_buf"]
    for k in range(N):
        t = k * H
        np.take(p["real_buf"], sensor_idx, out=s_in)
        assert s_set(sc, s_in_vr, 3, s_in_p) == 0
        assert s_step(sc, t, H, 1) == 0
        s_get(sc, s["real_vr"], nsr, s_real)
        s_geti(sc, s["int_vr"], nsi, s_int)
        p_in[0] = s["real_buf"][tau_idx]
        p_set(pc, p_in_vr, 1, p_in_p)
        assert p_step(pc, t, H, 1) == 0
        p_get(pc, p["real_vr"], npr, p_real)
        rows_real[k + 1, :npr], rows_real[k + 1, npr:], rows_int[k + 1] = p["real_buf"], s["real_buf"], s["int_buf"]
    for fmu, _, _ in slaves.values():
        fmu.terminate()
        fmu.freeInstance()
    return rows_real


def python_work(system, fmu_dir: Path, repeat: int) -> dict:
    """Per-step time of the FMUs' Python: the slaves' do_step in-process, the core classes."""
    from plant_model.apvsea_plant_slave import APVSEA_Plant
    from plant_model.plant import APVSEAPlant
    from rfdi_fmu.rfdi_supervisor_slave import RFDI_Supervisor
    from rfdi_fmu.supervisor import Supervisor

    sup_params = system.parameters.get("supervisor", {})
    ref = coupled_system(system.components["plant"], system.components["supervisor"], parameters=system.parameters)
    trace = simulate_system(ref, STOP, algorithm=GaussSeidel(list(ORDER)), progress=False,
                            record=["plant.theta_m", "plant.theta_o", "plant.x", "supervisor.tau_m"])
    th_m, th_o, x, tau = (trace[n] for n in ("plant.theta_m", "plant.theta_o", "plant.x", "supervisor.tau_m"))

    def core_plant():
        plant = APVSEAPlant()
        for k in range(N):
            plant.step(H, tau[k + 1])

    def core_sup():
        sup = Supervisor(sup_params or None, period=H)
        for k in range(N):
            sup.step(th_m[k], th_o[k], x[k], 0.0, t=k * H)

    def slave_plant():
        sl = APVSEA_Plant(instance_name="p", resources=str(fmu_dir))
        sl.enter_initialization_mode()              # the slaves keep the FMI 2.0 call order
        sl.exit_initialization_mode()
        for k in range(N):
            sl.tau_m = tau[k + 1]
            sl.do_step(k * H, H)

    def slave_sup():
        sl = RFDI_Supervisor(instance_name="s", resources=str(fmu_dir))
        for name, v in sup_params.items():
            setattr(sl, name, v)
        sl.enter_initialization_mode()
        sl.exit_initialization_mode()
        for k in range(N):
            sl.theta_m, sl.theta_o, sl.x = th_m[k], th_o[k], x[k]
            sl.do_step(k * H, H)

    return {name: best(fn, repeat) / N for name, fn in
            (("plant_core_step", core_plant), ("supervisor_core_step", core_sup),
             ("plant_slave_do_step", slave_plant), ("supervisor_slave_do_step", slave_sup))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results_cosim.json")
    args = ap.parse_args(argv)
    from cosim.libcosim import simulate_libcosim

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        plant, sup = build_plant(tmp), build_supervisor(tmp)
        system = coupled_system(plant, sup, step=H, parameters=defaults_for(sup))
        gs = GaussSeidel(list(ORDER))
        ours_gs = simulate_system(system, STOP, algorithm=gs, progress=False)
        bare = bare_loop(system)
        assert np.array_equal(bare[:, 0], ours_gs["plant.theta_m"]), "bare loop is not the same run"
        runs = {
            "ours_gauss_seidel": lambda: simulate_system(system, STOP, algorithm=GaussSeidel(list(ORDER)),
                                                         progress=False),
            "ours_jacobi": lambda: simulate_system(system, STOP, algorithm="jacobi", progress=False),
            "libcosim_jacobi": lambda: simulate_libcosim(system, STOP),
            "bare_fmi_loop": lambda: bare_loop(system),
        }
        # interleaved, best of `repeat` rounds: the machine's other load hits every run alike
        per_step = {name: float("inf") for name in runs}
        for _ in range(args.repeat):
            for name, fn in runs.items():
                per_step[name] = min(per_step[name], best(fn, 1) / N)
        work = python_work(system, tmp, args.repeat)
    fmu_python = work["plant_slave_do_step"] + work["supervisor_slave_do_step"]
    ratios = {
        "ours_gs / libcosim": per_step["ours_gauss_seidel"] / per_step["libcosim_jacobi"],
        "ours_jacobi / libcosim": per_step["ours_jacobi"] / per_step["libcosim_jacobi"],
        "ours_gs / bare": per_step["ours_gauss_seidel"] / per_step["bare_fmi_loop"],
        "ours_jacobi / bare": per_step["ours_jacobi"] / per_step["bare_fmi_loop"],
        "fmu python work / bare": fmu_python / per_step["bare_fmi_loop"],
    }
    import os
    result = {"stop_time_s": STOP, "step_s": H, "steps": N, "repeat": args.repeat,
              "load_average_1min_after": os.getloadavg()[0], "cpus": os.cpu_count(),
              "python": platform.python_version(), "machine": platform.machine(),
              "seconds_per_step": per_step, "fmu_python_seconds_per_step": work, "ratios": ratios,
              "targets": {"ours / libcosim <=": 0.5, "ours / bare <=": 1.5}}
    print(f"{'run':<28}{'us/step':>10}")
    for k, v in per_step.items():
        print(f"{k:<28}{v * 1e6:>10.1f}")
    for k, v in work.items():
        print(f"{'  ' + k:<28}{v * 1e6:>10.1f}")
    for k, v in ratios.items():
        print(f"{k:<28}{v:>10.3f}")
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
