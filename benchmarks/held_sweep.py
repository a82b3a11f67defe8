"""Held-link sweep (issue 12): the supervisor follows its ``theta_ref`` input
(``ref_internal = 0``) held at an angle, every fault mode of every component at a few fault
times, under a Jacobi or a Gauss-Seidel coupling; prints isolated against expected.

Backends: ``inprocess`` (:func:`apvsea.held.held_run`: APVSEAPlant + Supervisor in one loop,
the fast one to iterate on),
``master`` (our two FMUs in :func:`cosim.simulate_system`), ``libcosim`` (our two FMUs in
libcosim, Jacobi).  The supervisor keeps its defaults (``torque_delay`` -1: the master's delay
detected), as a user who drops it into a Jacobi master would, unless ``--torque-delay`` declares it.

    python -m benchmarks.held_sweep --backend inprocess --algorithm jacobi
    python -m benchmarks.held_sweep --backend libcosim --times 2.2 2.5 2.8
"""
from __future__ import annotations

import argparse
import itertools
import math
import sys
import time

from common.names import COMPONENTS
from plant_model.faults import FAULT_INPUTS

ANGLES = (0.0, 0.5, -0.8)
TIMES = (2.2, 2.5, 2.8)
EXTERNAL_TORQUE = 1.5
STOP_AFTER = 0.8
"""Run until this long after the fault [s]."""
ESTOP_COMPONENTS = {"timing_belt", "cable"}


def fault_cases():
    """(label, component, plant input, value) for every fault mode of every component."""
    out = []
    for f in FAULT_INPUTS:
        for mode in f.modes:
            if mode:
                out.append((f"{f.component}:{mode}", f.component, f.name, mode))
    out.append(("external_force", "external_force", "tau_ext", EXTERNAL_TORQUE))
    return out


def run_inprocess(angle, t_fault, fault_input, value, algorithm="jacobi", step=1e-3, sup_params=None):
    from apvsea.held import held_run
    sup = held_run(angle, t_fault, fault_input, value, algorithm, step, sup_params, STOP_AFTER)
    return sup.isolated, sup.mode, sup.first_alarm_time, sup.switch_time


FMUS = ("fmus/APVSEA_Plant.fmu", "fmus/RFDI_Supervisor.fmu")
"""Plant and supervisor FMUs the FMU backends run (a test may point them elsewhere)."""


def _system(angle, step, sup_params):
    from apvsea.system import coupled_system
    params = {"plant": {"theta_o_start": angle},
              "supervisor": dict({"ref_internal": 0}, **(sup_params or {}))}
    system = coupled_system(*FMUS, step=step,
                            parameters=params)
    return system


RECORD = ["supervisor.mode", "supervisor.isolated"]


def _summarise(result, t_fault):
    import numpy as np
    moved = np.flatnonzero(result["supervisor.mode"] != 0)
    if not moved.size:
        return 0, 0, math.nan, math.nan
    k = moved[0]
    return (int(result["supervisor.isolated"][-1]), int(result["supervisor.mode"][-1]), math.nan,
            float(result["time"][k]))


def run_master(angle, t_fault, fault_input, value, algorithm="jacobi", step=1e-3, sup_params=None):
    from cosim import GaussSeidel, simulate_system
    from apvsea.system import ORDER
    system = _system(angle, step, sup_params)
    events = [(0.0, "supervisor.theta_ref", angle), (t_fault, f"plant.{fault_input}", value)]
    alg = GaussSeidel(list(ORDER)) if algorithm == "gauss-seidel" else "jacobi"
    res = simulate_system(system, t_fault + STOP_AFTER, algorithm=alg, scenario=events, record=RECORD,
                          progress=False)
    return _summarise(res, t_fault)


def run_libcosim(angle, t_fault, fault_input, value, algorithm="jacobi", step=1e-3, sup_params=None):
    from cosim.libcosim import simulate_libcosim
    if algorithm != "jacobi":
        raise ValueError("libcosim steps Jacobi")
    system = _system(angle, step, sup_params)
    events = [(0.0, "supervisor.theta_ref", angle), (t_fault, f"plant.{fault_input}", value)]
    res = simulate_libcosim(system, t_fault + STOP_AFTER, scenario=events, record=RECORD)
    return _summarise(res, t_fault)


BACKENDS = {"inprocess": run_inprocess, "master": run_master, "libcosim": run_libcosim}


def sweep(backend="inprocess", algorithm="jacobi", angles=ANGLES, times=TIMES, step=1e-3, sup_params=None,
          out=sys.stdout):
    """Run every case; print one row per case and the counts; return (right, wrong, rows)."""
    run = BACKENDS[backend]
    rows = []
    right = missed = 0
    for (label, comp, name, value), angle, t_fault in itertools.product(fault_cases(), angles, times):
        iso, mode, _, t_switch = run(angle, t_fault, name, value, algorithm, step, sup_params)
        got = COMPONENTS[iso - 1] if iso > 0 else ("unmatched" if iso < 0 else "none")
        ok = got == comp
        right += ok
        missed += got == "none"
        delay = t_switch - t_fault if math.isfinite(t_switch) else math.nan
        rows.append((label, angle, t_fault, got, mode, delay, ok))
        print(f"{label:18s} {angle:+5.2f} {t_fault:4.2f}  {got:15s} mode {mode}  "
              f"switch +{delay * 1e3:6.1f} ms  {'ok' if ok else 'WRONG'}", file=out, flush=True)
    print(f"{backend} {algorithm} step {step}: {right} right, {len(rows) - right - missed} wrong, "
          f"{missed} not detected, of {len(rows)}", file=out)
    return right, len(rows) - right, rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", choices=sorted(BACKENDS), default="inprocess")
    ap.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"), default="jacobi")
    ap.add_argument("--times", type=float, nargs="+", default=list(TIMES))
    ap.add_argument("--angles", type=float, nargs="+", default=list(ANGLES))
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--torque-delay", type=int, default=None)
    a = ap.parse_args(argv)
    sup = {} if a.torque_delay is None else {"torque_delay": a.torque_delay}
    t0 = time.perf_counter()
    sweep(a.backend, a.algorithm, a.angles, a.times, a.step, sup)
    print(f"{time.perf_counter() - t0:.1f} s wall")


if __name__ == "__main__":
    main()
