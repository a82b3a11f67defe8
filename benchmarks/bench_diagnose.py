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

``python benchmarks/bench_diagnose.py --matrix [--rigs 1,2,3] [--effects a,b] [--durations 20,200]
[--spread 0.3] [OUT_DIR]``: every rig (true nominal parameters drawn +-``spread`` around the
defaults from the rig seed, the rig file 2-5 % off them) with every effect (and ``none``) at
every duration; each diagnosis runs in a fresh process (``--one``), the log written beforehand,
and reports its wall time, CPU time (user + system, all threads and child processes), the
main thread's share of it (100 %: single-threaded) and peak resident memory.
Prints a markdown table and checks the targets on the CPU time (on a shared machine the wall
time says little; the diagnosis runs on one thread, so an idle machine's wall time is close to
its CPU time): 20 s in <= 60 s, 200 s in <= 12 x the 20 s time of the same rig and effect,
peak memory <= 1 GB (exit status 1 if one is missed).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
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


def write_apvsea_case(out: Path, duration: float = DURATION_S, effect: str = "F_c_screw", rig_seed: int = 0,
                      spread: float = 0.1) -> None:
    """The log (``effect`` hidden, ``none``: nothing) and rig file of ``rig_seed`` in ``out``."""
    rng = np.random.default_rng(rig_seed or 1)
    d = defaults()
    truth = {k: d[k] * (1.0 + (rng.uniform(-spread, spread) if rig_seed else 0.0))
             for k in ("J_m", "b_m", "k", "b", "I_o", "b_o", "W")}
    rig = {k: v * (1.0 + rng.choice([-1, 1]) * rng.uniform(0.02, 0.05)) for k, v in truth.items()}
    ref = {"ref_amplitude": 0.6, "ref_frequency": 0.4}
    hidden = {effect: EFFECTS[effect]} if effect != "none" else {}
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


def one(out: Path, model: str = "apvsea") -> dict:
    """Diagnose the log already in ``out`` in this process; wall, CPU [s], peak RSS [MB], verdict."""
    def cpu():
        return sum(r.ru_utime + r.ru_stime for r in map(resource.getrusage, (resource.RUSAGE_SELF,
                                                                            resource.RUSAGE_CHILDREN)))
    def children():
        r = resource.getrusage(resource.RUSAGE_CHILDREN)
        return r.ru_utime + r.ru_stime
    t0, c0, m0, k0 = time.perf_counter(), cpu(), time.thread_time(), children()
    rc = main(["diagnose", str(out / "log.csv"), "--model", model, "--params", str(out / "rig.json"),
               "--out", str(out / "report")])
    wall, c1, m1, k1 = time.perf_counter() - t0, cpu(), time.thread_time(), children()
    if rc != 0:
        raise SystemExit(f"diagnose failed with status {rc}")
    report = json.loads((out / "report" / "report.json").read_text())
    return {"wall_s": wall, "cpu_s": c1 - c0, "main_thread_cpu_s": m1 - m0, "children_cpu_s": k1 - k0,
            "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "verdict": report["verdict"],
            "causes": [c["effect"] + " (" + c["location"] + ")" for c in report["causes"]],
            "gain_pct": report["gain"]["rmse_reduction_pct"],
            "fmu": report.get("fmu", {}).get("confirmed")}


def matrix(root: Path, rigs: list[int], effects: list[str], durations: list[float], spread: float) -> int:
    """Run every case of the matrix (module doc), each diagnosis in a fresh process; print the
    table; 0 if every target is met."""
    rows, ok = [], True
    for rig in rigs:
        for effect in effects:
            times = {}
            for duration in durations:
                out = root / f"rig{rig}_{effect}_{duration:g}s"
                if not (out / "log.csv").exists():
                    out.mkdir(parents=True, exist_ok=True)
                    write_apvsea_case(out, duration, effect, rig, spread)
                r = subprocess.run([sys.executable, __file__, "--one", str(out)], capture_output=True, text=True,
                                   env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
                if r.returncode != 0:
                    print(f"rig {rig} {effect} {duration:g} s: failed\n{r.stderr[-2000:]}", file=sys.stderr)
                    ok = False
                    continue
                res = json.loads(r.stdout.strip().splitlines()[-1])
                times[duration] = res["cpu_s"]
                # 20 s (or shorter) in 60 s; longer logs in 12 x the 20 s time of the same case; on
                # the CPU time (what an idle machine's wall time would be close to: the process
                # runs on one thread), the wall time of a shared machine says little
                limit = TARGET_S if duration <= DURATION_S else 12.0 * times.get(DURATION_S, float("inf"))
                met = res["cpu_s"] <= limit and res["peak_mb"] <= 1024
                ok &= met
                rows.append(f"| {rig} | {effect} | {duration:g} | {res['wall_s']:.1f} | {res['cpu_s']:.1f} | "
                            f"{100 * res['main_thread_cpu_s'] / max(res['cpu_s'], 1e-9):.0f} | "
                            f"{res['peak_mb']:.0f} | {res['verdict']} | {', '.join(res['causes']) or '-'} | "
                            f"{res['gain_pct']:.1f} | {'yes' if met else 'NO'} |")
                print(rows[-1], flush=True)
    print("\n| rig seed | hidden effect | log [s] | wall [s] | CPU [s] | main thread [% of CPU] | peak RSS [MB] | "
          "verdict | causes | gain [%] | target met |\n|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    return 0 if ok else 1


if __name__ == "__main__":
    if sys.argv[1:2] == ["--one"]:
        print(json.dumps(one(Path(sys.argv[2]))))
        sys.exit(0)
    if "--matrix" in sys.argv:
        ap = argparse.ArgumentParser(description="diagnosis cost over rigs, effects and durations")
        ap.add_argument("--matrix", action="store_true")
        ap.add_argument("--rigs", default="1,2,3", help="rig seeds (comma-separated)")
        ap.add_argument("--effects", default=",".join(["none", *EFFECTS]), help="hidden effects (comma-separated)")
        ap.add_argument("--durations", default="20,200", help="log durations [s] (comma-separated)")
        ap.add_argument("--spread", type=float, default=0.3, help="true nominal parameters +- this fraction")
        ap.add_argument("out", nargs="?")
        a = ap.parse_args()
        root = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="bench_diagnose_matrix_"))
        sys.exit(matrix(root, [int(v) for v in a.rigs.split(",")], a.effects.split(","),
                        [float(v) for v in a.durations.split(",")], a.spread))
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
