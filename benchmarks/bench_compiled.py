"""The compiled pair against the pythonfmu pair (issue 13 item 3): wall time of a coupled 1 ms
step through our master, and campaign runs per worker.

    python benchmarks/bench_compiled.py [--repeat 3] [--runs 8] [--campaign-repeat 2] [--placeholder]

Rows of the coupled step (10 s at 1 ms, Gauss-Seidel supervisor then plant as ``apvsea
simulate``, every output recorded; best of ``repeat`` interleaved rounds, set-up included,
divided by the 10 000 steps; ``steady``: the 10 s from 2 s to 12 s of one execution, timed
alone, divided by 10 000: the step without the set-up), each on our master's C step loop (``cosim.native``) and, rows
ending in ``_python_loop``, on its Python loop (``Execution(native=False)``):

- ``pythonfmu_pair``: APVSEA_Plant.fmu + RFDI_Supervisor.fmu;
- ``me_plant_pythonfmu_supervisor``: APVSEA_Plant_ME.fmu (CS) + RFDI_Supervisor.fmu;
- ``compiled_pair``: APVSEA_Plant_ME.fmu + RFDI_Supervisor_C.fmu (target <= 15 us) -- only
  when the generated core is complete (``SUPERVISOR_STEP_COMPLETE 1``).  With
  ``--placeholder`` and an incomplete core: ``compiled_pair_on_the_placeholder_step``, the
  C supervisor FMU built for the glue's tests, whose step only counts: the floor of our
  master and the two compiled FMUs' FMI calls, NOT the supervisor's cost.

Campaign (``--runs`` runs of ``apvsea.campaign.sample_runs(seed=2024)``, every policy, one
worker, instances reused from run to run; best of ``--campaign-repeat`` interleaved rounds):
runs per second of the pythonfmu pair and of the compiled pair (when complete; target ratio >= 8),
and of the compiled pair on the Python loop (``COSIM_NATIVE=0``).  Writes
benchmarks/results_compiled.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from apvsea import campaign  # noqa: E402
from apvsea.run import close_reused  # noqa: E402
from apvsea.system import ORDER, coupled_system, defaults_for  # noqa: E402
from cosim import Execution, GaussSeidel, TimeSeriesObserver, native, simulate_system  # noqa: E402
from fmus.build import build_plant, build_supervisor  # noqa: E402
from fmus.build_me import build_plant_me  # noqa: E402
from fmus.build_sup_c import build_supervisor_c, core_complete  # noqa: E402
from rfdi_fmu.settings import POLICIES  # noqa: E402

STOP, H = 10.0, 1e-3
N = round(STOP / H)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--campaign-repeat", type=int, default=2, help="interleaved campaign rounds (best of)")
    ap.add_argument("--placeholder", action="store_true",
                    help="with an incomplete core: time the C supervisor's placeholder step (a floor, not the supervisor)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results_compiled.json")
    args = ap.parse_args(argv)
    complete = core_complete()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmu = {"plant": build_plant(tmp), "sup": build_supervisor(tmp), "me": build_plant_me(tmp)}
        if complete or args.placeholder:
            fmu["sup_c"] = build_supervisor_c(tmp, allow_incomplete=not complete)
        pairs = {"pythonfmu_pair": ("plant", "sup"), "me_plant_pythonfmu_supervisor": ("me", "sup")}
        if "sup_c" in fmu:
            pairs["compiled_pair" if complete else "compiled_pair_on_the_placeholder_step"] = ("me", "sup_c")
        systems = {name: coupled_system(fmu[p], fmu[s], step=H, parameters=defaults_for(fmu[s]))
                   for name, (p, s) in pairs.items()}
        rows = [(name, system, flag) for name, system in systems.items()
                for flag in ((None, False) if name != "me_plant_pythonfmu_supervisor" else (None,))]
        label = {(name, flag): name + ("_python_loop" if flag is False else "") for name, _, flag in rows}

        def seconds(system, stop, flag):
            t = time.perf_counter()
            with Execution(system, GaussSeidel(list(ORDER)), native=flag) as ex:
                simulate_system(system, stop, progress=False, execution=ex)
            return time.perf_counter() - t
        def steady_seconds(system, flag):
            """The 10 s from 2 s to 12 s of one execution (every output recorded): no set-up."""
            with Execution(system, GaussSeidel(list(ORDER)), native=flag) as ex:
                ex.add_observer(TimeSeriesObserver())
                ex.simulate_until(2.0)
                t = time.perf_counter()
                ex.simulate_until(2.0 + STOP)
                return time.perf_counter() - t
        per_step = {label[n, f]: float("inf") for n, _, f in rows}
        steady = dict(per_step)
        for _ in range(args.repeat):           # interleaved: the machine's other load hits every row alike
            for name, system, flag in rows:
                key = label[name, flag]
                per_step[key] = min(per_step[key], seconds(system, STOP, flag) / N)
                steady[key] = min(steady[key], steady_seconds(system, flag) / N)
        specs = campaign.sample_runs(args.runs, seed=2024)
        labels = [("pythonfmu_pair", False, "1")] + ([("compiled_pair", True, "1"), ("compiled_pair_python_loop", True, "0")]
                                                     if complete else [])
        runs_per_s = {label: 0.0 for label, _, _ in labels}
        for label_, compiled, _ in labels:
            folder = tmp / label_
            folder.mkdir()
            for name in (("APVSEA_Plant_ME.fmu", "RFDI_Supervisor_C.fmu") if compiled
                         else ("APVSEA_Plant.fmu", "RFDI_Supervisor.fmu")):
                src = {"APVSEA_Plant.fmu": "plant", "RFDI_Supervisor.fmu": "sup", "APVSEA_Plant_ME.fmu": "me",
                       "RFDI_Supervisor_C.fmu": "sup_c"}[name]
                (folder / name).write_bytes(fmu[src].read_bytes())
        for _ in range(args.campaign_repeat):            # interleaved rounds, best of
            for label_, compiled, flag in labels:
                os.environ["COSIM_NATIVE"] = flag
                t = time.perf_counter()
                campaign.run_campaign(specs, tmp / label_, POLICIES, workers=1, compiled=compiled)
                runs_per_s[label_] = max(runs_per_s[label_], args.runs / (time.perf_counter() - t))
                close_reused()
        os.environ.pop("COSIM_NATIVE", None)
    ratios = {f"{k} / pythonfmu_pair (step time)": v / per_step["pythonfmu_pair"] for k, v in per_step.items()
              if k != "pythonfmu_pair"}
    ratios |= {f"{k} / pythonfmu_pair (steady step time)": v / steady["pythonfmu_pair"] for k, v in steady.items()
               if k != "pythonfmu_pair"}
    if "compiled_pair" in runs_per_s:
        ratios["campaign runs/s compiled / pythonfmu (1 worker)"] = runs_per_s["compiled_pair"] / runs_per_s["pythonfmu_pair"]
        ratios["campaign runs/s compiled, python loop / pythonfmu (1 worker)"] = (
            runs_per_s["compiled_pair_python_loop"] / runs_per_s["pythonfmu_pair"])
    result = {"stop_time_s": STOP, "step_s": H, "steps": N, "repeat": args.repeat, "campaign_runs": args.runs,
              "campaign_repeat": args.campaign_repeat, "core_complete": complete, "native_loop": native.available(),
              "cpus": os.cpu_count(), "load_average_1min_before": load_before,
              "load_average_1min_after": os.getloadavg()[0],
              "python": platform.python_version(), "machine": platform.machine(),
              "seconds_per_step": per_step, "seconds_per_step_steady": steady,
              "campaign_runs_per_s_1_worker": runs_per_s, "ratios": ratios,
              "targets": {"compiled_pair us/step <=": 15.0, "campaign compiled / pythonfmu >=": 8.0}}
    print(f"{'coupled 1 ms step, our master':<44}{'us/step':>10}{'steady':>10}")
    for k, v in per_step.items():
        print(f"{k:<44}{v * 1e6:>10.1f}{steady[k] * 1e6:>10.1f}")
    for k, v in runs_per_s.items():
        print(f"{'campaign ' + k:<44}{v:>10.3f} runs/s")
    for k, v in ratios.items():
        print(f"{k:<60}{v:>8.3f}")
    if not complete:
        print("compiled pair not measured: the generated core's Supervisor_step is a placeholder")
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
