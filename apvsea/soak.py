"""Soak test: hours of fault-free operation, and the false-alarm rate with its bound.

A soak is a campaign (:mod:`apvsea.campaign`) whose every run is fault-free: each run draws
its operating condition (link held, slow and fast sines, steps, chirps, a human hand, the
supervisor's own sine), its master (Gauss-Seidel or Jacobi), its plant mismatch and its
noise seed from (seed, run index) exactly as the campaign does, and lasts ``run_length``
[s] (the steps and the chirp span the whole run).  The supervisor runs its default policy.

Counted: every alarm (``false_alarms`` of :func:`apvsea.run.summarize`) and every run that
ends stopped (unsafe: a fault-free robot stopped).  The rate is alarms per hour of simulated
operation with its exact 95 % Poisson interval (:func:`apvsea.confidence.poisson_rate`): 0
alarms in ``H`` hours bound the rate by ``3.69 / H`` per hour, so a bound of 0.1 per hour needs
at least 37 h without an alarm.
"""
from __future__ import annotations

import json
import math
import shlex
from pathlib import Path

from common.names import NONE

from . import campaign
from .confidence import LEVEL, poisson_rate

RUN_LENGTH = 60.0
"""Default length of one soak run [s]."""
SOAK_FILES = ("soak.json", "report.md")


def soak_runs(hours: float, seed: int, run_length: float = RUN_LENGTH, mismatch: float = 0.10,
              conditions: tuple[str, ...] = campaign.CONDITIONS,
              masters: tuple[str, ...] = campaign.MASTERS) -> list[campaign.RunSpec]:
    """The fault-free runs covering ``hours`` [h] of operation, ``run_length`` [s] each (the
    last one whole: the soak may run up to one run longer than asked)."""
    if not (math.isfinite(hours) and hours > 0):
        raise ValueError(f"hours {hours!r}: expected a finite positive number of hours")
    if not (math.isfinite(run_length) and run_length > 0):
        raise ValueError(f"run length {run_length!r} s: expected a finite positive length")
    n = math.ceil(hours * 3600.0 / run_length - 1e-9)
    return campaign.sample_runs(n, seed, mismatch, conditions=conditions, masters=masters,
                                components=(NONE,), duration=run_length)


def summary(results: list[dict], policy: str) -> dict:
    """Alarms, stops and hours of ``results`` under ``policy``; the rate per hour with its
    95 % interval, overall and per operating condition and master."""
    m = campaign.metrics(results, (policy,))[policy]

    def part(b: dict) -> dict:
        return {"runs": b["runs"], "hours": b["fault_free_hours"], "false_alarms": b["false_alarms"],
                "false_alarms_per_hour": b["false_alarms_per_hour"],
                "false_alarms_per_hour_ci95": b["false_alarms_per_hour_ci95"]}
    out = dict(part(m), policy=policy, level=LEVEL, unsafe=m["unsafe"],
               stopped=[c for c in m["cases"]["unsafe"]],
               alarmed=[{"index": r["index"], "condition": r["condition"], "master": r["master"],
                         "false_alarms": r["policies"][policy]["false_alarms"],
                         "detected_at": r["policies"][policy]["detected_at"],
                         "isolated": r["policies"][policy]["isolated"]}
                        for r in results if r["policies"][policy]["false_alarms"]])
    out["upper_bound_per_hour"] = out["false_alarms_per_hour_ci95"][1]
    out["per_condition"] = {k: part(b) for k, b in m["per_condition"].items()}
    out["per_master"] = {k: part(b) for k, b in m["per_master"].items()}
    return out


def report_text(s: dict, meta: dict) -> str:
    """``report.md`` of a soak."""
    lines = [f"# Soak: {s['hours']:.3g} h of fault-free operation, {s['runs']} runs of {meta['run_length']:g} s, "
             f"seed {meta['seed']}, policy {s['policy']}", "",
             f"Command: `{meta['command']}`", "",
             f"False alarms: {s['false_alarms']} in {s['hours']:.3g} h = {s['false_alarms_per_hour']:.3g} per hour, "
             f"{100 * s['level']:.0f} % interval [{s['false_alarms_per_hour_ci95'][0]:.3g}, "
             f"{s['false_alarms_per_hour_ci95'][1]:.3g}] per hour (exact Poisson); fault-free runs stopped: "
             f"{s['unsafe']}.", "",
             "| condition / master | runs | hours | false alarms | per hour [95 % CI] |", "|---|---|---|---|---|"]
    for name, b in list(s["per_condition"].items()) + [(f"master: {k}", b) for k, b in s["per_master"].items()]:
        lo, hi = b["false_alarms_per_hour_ci95"]
        lines.append(f"| {name} | {b['runs']} | {b['hours']:.3g} | {b['false_alarms']} | "
                     f"{b['false_alarms_per_hour']:.3g} [{lo:.3g}, {hi:.3g}] |")
    if s["alarmed"]:
        lines += ["", "## Runs with an alarm", "", "| run | condition | master | alarms | first at [s] | isolated |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {a['index']} | {a['condition']} | {a['master']} | {a['false_alarms']} | {a['detected_at']} | "
                  f"{a['isolated']} |" for a in s["alarmed"]]
    return "\n".join(lines) + "\n"


def write(results: list[dict], policy: str, out: Path, meta: dict) -> list[Path]:
    """``soak.json`` (summary and meta) and ``report.md``, each written atomically."""
    s = summary(results, policy)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / SOAK_FILES[0], out / SOAK_FILES[1]]
    campaign.write_atomic(paths[0], json.dumps({"meta": meta, "summary": s}, indent=1) + "\n")
    campaign.write_atomic(paths[1], report_text(s, meta))
    return paths


def command_line(argv: list[str]) -> str:
    """The command that made a soak, for its report."""
    return "apvsea " + " ".join(shlex.quote(a) for a in argv)
