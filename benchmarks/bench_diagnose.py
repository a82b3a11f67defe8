"""Time one blind diagnosis of a 20 s axis log at 1 kHz (target: < 60 s on 2 cores).

``python benchmarks/bench_diagnose.py [OUT_DIR]``: synthesises a closed-loop log of a free
axis with hidden Coulomb friction and an offset (plus encoder noise and quantisation),
writes it with a rig file 4 % off, runs ``diagnose --model axis`` through the CLI, and
prints the wall time of the diagnosis (CSV reading to written report) and its verdict.
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

from plant_model.axis import Axis, save_axis
from discrepancy.cli import main
from discrepancy.data import write_log
from discrepancy.synthetic import closed_loop_log

TARGET_S = 60.0


def bench(out: Path) -> float:
    """Diagnose the benchmark log in ``out``; return the wall time [s]."""
    out.mkdir(parents=True, exist_ok=True)
    true = Axis.from_dict({"m": 5.0, "c": 20.0}, {"coulomb_friction": {"Fc": 1.5, "v_s": 2e-4},
                                                  "offset": {"F0": -0.5}})
    log = closed_loop_log(true, 20.0, 1e-3, seed=1, amplitude=0.1, noise_std=2e-6, quantum=1e-6)
    write_log(out / "log.csv", {k: log[k] for k in ("time", "u", "y")})
    save_axis(Axis.from_dict({"m": 5.2, "c": 19.2}), out / "rig.json")
    t0 = time.perf_counter()
    rc = main(["diagnose", str(out / "log.csv"), "--model", "axis", "--params", str(out / "rig.json"),
               "--out", str(out / "report")])
    wall = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"diagnose failed with status {rc}")
    return wall


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="bench_diagnose_"))
    wall = bench(out)
    report = json.loads((out / "report" / "report.json").read_text())
    print(f"20 s log at 1 kHz ({report['data']['train_samples']} training samples): diagnosis in {wall:.1f} s "
          f"(target < {TARGET_S:.0f} s); verdict {report['verdict']}, causes "
          f"{[c['effect'] for c in report['causes']]}")
    sys.exit(0 if wall < TARGET_S else 1)
