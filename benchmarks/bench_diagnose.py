"""Time one blind diagnosis of a 20 s log at 1 kHz (target: < 60 s on 2 cores).

``python benchmarks/bench_diagnose.py [--model axis|apvsea] [OUT_DIR]``:

* ``axis`` (default): a closed-loop log of a free axis with hidden Coulomb friction and an
  offset (plus encoder noise and quantisation), a rig file 4 % off;
* ``apvsea``: a closed-loop log of the APVSEA plant with hidden Coulomb friction at the
  ball-screw nut under the supervisor's sine tracking (sensor quantisation and noise), a
  rig file whose nominal parameters are 2-5 % off; the diagnosis includes confirming the
  extended model through the plant FMU (built into a temporary folder).

Writes the log and rig file, runs ``diagnose`` through the CLI, and prints the wall time of
the diagnosis (CSV reading to written report) and its verdict.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from plant_model.axis import Axis, save_axis
from plant_model.parameters import defaults
from discrepancy.cli import main
from discrepancy.data import write_log
from discrepancy.synthetic import apvsea_closed_loop_log, closed_loop_log

TARGET_S = 60.0
DURATION_S = 20.0


def write_axis_case(out: Path) -> None:
    true = Axis.from_dict({"m": 5.0, "c": 20.0}, {"coulomb_friction": {"Fc": 1.5, "v_s": 2e-4},
                                                  "offset": {"F0": -0.5}})
    log = closed_loop_log(true, DURATION_S, 1e-3, seed=1, amplitude=0.1, noise_std=2e-6, quantum=1e-6)
    write_log(out / "log.csv", {k: log[k] for k in ("time", "u", "y")})
    save_axis(Axis.from_dict({"m": 5.2, "c": 19.2}), out / "rig.json")


def write_apvsea_case(out: Path) -> None:
    rng = np.random.default_rng(1)
    d = defaults()
    truth = {k: d[k] for k in ("J_m", "b_m", "k", "b", "I_o", "b_o", "W")}
    rig = {k: v * (1.0 + rng.choice([-1, 1]) * rng.uniform(0.02, 0.05)) for k, v in truth.items()}
    log = apvsea_closed_loop_log({**truth, "F_c_screw": 15.0}, rig, DURATION_S, 1e-3, seed=1,
                                 ref_amplitude=0.6, ref_frequency=0.4)
    write_log(out / "log.csv", {k: log[k] for k in ("time", "tau_m", "theta_m", "theta_o", "x", "theta_ref")})
    (out / "rig.json").write_text(json.dumps(rig))


def bench(out: Path, model: str = "axis") -> float:
    """Diagnose the benchmark log of ``model`` in ``out``; return the wall time [s]."""
    out.mkdir(parents=True, exist_ok=True)
    (write_apvsea_case if model == "apvsea" else write_axis_case)(out)
    t0 = time.perf_counter()
    rc = main(["diagnose", str(out / "log.csv"), "--model", model, "--params", str(out / "rig.json"),
               "--out", str(out / "report")])
    wall = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"diagnose failed with status {rc}")
    return wall


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", choices=("axis", "apvsea"), default="axis")
    ap.add_argument("out", nargs="?", help="output folder (default: a new temporary one)")
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix=f"bench_diagnose_{args.model}_"))
    wall = bench(out, args.model)
    report = json.loads((out / "report" / "report.json").read_text())
    extra = f", FMU confirmed {report['fmu']['confirmed']}" if "fmu" in report else ""
    print(f"{DURATION_S:.0f} s {args.model} log at 1 kHz ({report['data']['train_samples']} training samples): "
          f"diagnosis in {wall:.1f} s (target < {TARGET_S:.0f} s); verdict {report['verdict']}, causes "
          f"{[(c['effect'], c['location']) for c in report['causes']]}, gain "
          f"{report['gain']['rmse_reduction_pct']:.1f} %{extra}")
    sys.exit(0 if wall < TARGET_S else 1)
