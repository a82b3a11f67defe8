"""Campaign throughput: runs per second with 1 and 2 local workers, and scaling efficiency.

    python benchmarks/bench_campaign.py [--runs 16] [--fmus fmus]

Each run is co-simulated under every decision policy (4 co-simulations per run), with the
pythonfmu plant and with the compiled plant (APVSEA_Plant_ME.fmu through its CS interface).
Writes benchmarks/results_campaign.json.
"""
import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from apvsea import campaign
from rfdi_fmu.settings import POLICIES


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--fmus", default="fmus")
    args = ap.parse_args()
    fmus = Path(args.fmus).resolve()
    if not (fmus / "RFDI_Supervisor.fmu").exists():
        from apvsea.build import build_all
        build_all(fmus)
    specs = campaign.sample_runs(args.runs, seed=2024)
    out = {"runs": args.runs, "policies": list(POLICIES), "cpus": os.cpu_count(),
           "loadavg_before": os.getloadavg()}
    compiled = Path(tempfile.mkdtemp(prefix="compiled_plant_"))
    shutil.copy(fmus / "APVSEA_Plant_ME.fmu", compiled / "APVSEA_Plant.fmu")
    shutil.copy(fmus / "RFDI_Supervisor.fmu", compiled / "RFDI_Supervisor.fmu")
    for label, folder in (("pythonfmu", fmus), ("compiled", compiled)):
        for workers in (1, 2):
            t0 = time.perf_counter()
            campaign.run_campaign(specs, folder, POLICIES, workers=workers)
            wall = time.perf_counter() - t0
            out[f"{label}_workers{workers}"] = {"wall_s": wall, "runs_per_s": args.runs / wall}
            print(f"{label} plant, {workers} worker(s): {wall:.1f} s, {args.runs / wall:.3f} runs/s")
        out[f"{label}_scaling_efficiency"] = (out[f"{label}_workers2"]["runs_per_s"]
                                              / (2 * out[f"{label}_workers1"]["runs_per_s"]))
        print(f"{label}: scaling efficiency with 2 workers {100 * out[f'{label}_scaling_efficiency']:.0f} %")
    out["compiled_speedup_1_worker"] = out["pythonfmu_workers1"]["wall_s"] / out["compiled_workers1"]["wall_s"]
    print(f"compiled plant: campaign {out['compiled_speedup_1_worker']:.2f}x faster (1 worker)")
    Path(__file__).with_name("results_campaign.json").write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
