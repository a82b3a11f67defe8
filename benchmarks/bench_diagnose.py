"""Time one blind diagnosis of a 20 s log at 1 kHz (target: < 60 s on 2 cores; 200 s in at
most 12 times the 20 s time, peak memory <= 1 GB).

``python benchmarks/bench_diagnose.py [--model axis|apvsea] [--duration S] [--effect NAME]
[--rig-seed N] [OUT_DIR]``:

* ``axis`` (default): a closed-loop log of a free axis with hidden Coulomb friction and an
  offset (plus encoder noise and quantisation), a rig file 4 % off;
* ``apvsea``: a closed-loop log of the APVSEA plant with hidden Coulomb friction at the
  ball-screw nut under the supervisor's sine tracking (sensor quantisation and noise), a
  rig file whose nominal parameters are 2-5 % off; the diagnosis includes confirming the
  extended model through the plant FMU (built into a temporary folder).

``--effect`` (apvsea) hides another effect instead of the screw friction (a plant parameter of
:data:`EFFECTS`, sized as the hidden-effect tests size it), ``--rig-seed`` draws the true
nominal parameters +-10 % around the defaults (0: the defaults).

Writes the log and rig file, runs ``diagnose`` through the CLI, and prints the wall time of
the diagnosis (CSV reading to written report), the process's peak resident memory and the
verdict.
"""
from __future__ import annotations

import argparse
import json
import resource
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
#: Hidden APVSEA effects (plant parameter -> value; ``tau_max`` is a quantile of |tau_m|).
EFFECTS = {"F_c_screw": 15.0, "tau_c_link": 0.12, "k3": 0.25, "backlash": 0.006, "pot_delay": 0.004, "tau_max": 0.93}


def write_axis_case(out: Path, duration: float = DURATION_S) -> None:
    true = Axis.from_dict({"m": 5.0, "c": 20.0}, {"coulomb_friction": {"Fc": 1.5, "v_s": 2e-4},
                                                  "offset": {"F0": -0.5}})
    log = closed_loop_log(true, duration, 1e-3, seed=1, amplitude=0.1, noise_std=2e-6, quantum=1e-6)
    write_log(out / "log.csv", {k: log[k] for k in ("time", "u", "y")})
    save_axis(Axis.from_dict({"m": 5.2, "c": 19.2}), out / "rig.json")


def write_apvsea_case(out: Path, duration: float = DURATION_S, effect: str = "F_c_screw", rig_seed: int = 0) -> None:
    rng = np.random.default_rng(rig_seed or 1)
    d = defaults()
    truth = {k: d[k] * (1.0 + (rng.uniform(-0.1, 0.1) if rig_seed else 0.0)) for k in ("J_m", "b_m", "k", "b", "I_o", "b_o", "W")}
    rig = {k: v * (1.0 + rng.choice([-1, 1]) * rng.uniform(0.02, 0.05)) for k, v in truth.items()}
    ref = {"ref_amplitude": 0.6, "ref_frequency": 0.4}
    hidden = {effect: EFFECTS[effect]}
    if effect in ("k3", "tau_max"):
        pilot = apvsea_closed_loop_log(truth, rig, min(duration, 6.0), 1e-3, seed=1, **ref)
        if effect == "k3":
            hidden = {"k3": EFFECTS["k3"] * truth["k"] / float(np.max(np.abs(pilot["x"]))) ** 2}
        else:
            hidden = {"tau_max": float(np.quantile(np.abs(pilot["tau_m"]), EFFECTS["tau_max"]))}
    log = apvsea_closed_loop_log({**truth, **hidden}, rig, duration, 1e-3, seed=1, **ref)
    write_log(out / "log.csv", {k: log[k] for k in ("time", "tau_m", "theta_m", "theta_o", "x", "theta_ref")})
    (out / "rig.json").write_text(json.dumps(rig))


def bench(out: Path, model: str = "axis", duration: float = DURATION_S, effect: str = "F_c_screw",
          rig_seed: int = 0) -> float:
    """Diagnose the benchmark log of ``model`` in ``out``; return the wall time [s]."""
    out.mkdir(parents=True, exist_ok=True)
    if model == "apvsea":
        write_apvsea_case(out, duration, effect, rig_seed)
    else:
        write_axis_case(out, duration)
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
    ap.add_argument("--duration", type=float, default=DURATION_S, help="log duration [s] (default 20)")
    ap.add_argument("--effect", choices=tuple(EFFECTS), default="F_c_screw", help="hidden APVSEA effect")
    ap.add_argument("--rig-seed", type=int, default=0, help="true nominal parameters drawn +-10 %% (0: defaults)")
    ap.add_argument("out", nargs="?", help="output folder (default: a new temporary one)")
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix=f"bench_diagnose_{args.model}_"))
    wall = bench(out, args.model, args.duration, args.effect, args.rig_seed)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    report = json.loads((out / "report" / "report.json").read_text())
    extra = f", FMU confirmed {report['fmu']['confirmed']}" if "fmu" in report else ""
    print(f"{args.duration:.0f} s {args.model} log at 1 kHz ({report['data']['train_samples']} training samples): "
          f"diagnosis in {wall:.1f} s (target < {TARGET_S * args.duration / DURATION_S:.0f} s), peak memory "
          f"{peak_mb:.0f} MB; verdict {report['verdict']}, causes "
          f"{[(c['effect'], c['location']) for c in report['causes']]}, gain "
          f"{report['gain']['rmse_reduction_pct']:.1f} %{extra}")
    sys.exit(0 if wall < TARGET_S * args.duration / DURATION_S else 1)
