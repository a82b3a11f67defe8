"""How much of the held condition's detection delay is the fault's own latency (issue 12: the p95
target of 150 ms, missed in ``held``).

A frozen sensor on a link held still reads what the truth is until the truth moves by one
resolution; a seized potentiometer likewise.  No detector can alarm before the fault leaves a
trace, so each detected fault of the ``held`` condition of a finished campaign (``RUNS_JSON``,
the ``runs.json`` a campaign wrote) is re-run alone (:func:`apvsea.campaign.run_one` decides
as recorded: checked) and traced with :func:`apvsea.campaign.trace`: ``first_s``, when a
reading first left the truth (a failed sensor) or the fault-free twin (any other fault) by more
than one resolution, and, for a frozen encoder, ``crossed_s``, when the likelihood ratio of an
ideal detector meeting the false-alarm target first crossed its threshold
(:func:`apvsea.observability.encoder_observability`).  Written: per run the delay from the onset,
from the first trace and from the ideal detector's crossing; their medians and 95th percentiles.

    nice -n 5 python -m benchmarks.held_latency RUNS_JSON OUT.json --fmus fmus [--compiled]
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from apvsea import campaign
from apvsea.run import run
from rfdi_fmu.settings import POLICIES
from plant_model.parameters import resolve


def retrace(spec, fmu_dir: str, policy: str, compiled: bool) -> dict:
    """Re-run ``spec`` under ``policy``; its summary with the fault's :func:`campaign.trace`."""
    sc = spec.scenario()
    sup = dict(spec.supervisor, policy=POLICIES.index(policy))
    result = run(sc, Path(fmu_dir), supervisor=sup, truth=spec.plant, progress=False, compiled=compiled, reuse=True)
    summary = campaign.summarize(result, sc)
    twin = None
    if spec.component not in campaign.SENSOR_OF:
        twin = run(replace(sc, component=campaign.NONE, fault_time=None), Path(fmu_dir), supervisor=sup,
                   truth=spec.plant, progress=False, compiled=compiled, reuse=True)
    rig = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    summary["trace"] = campaign.trace(result, twin, spec.component, spec.fault_time, resolve(rig),
                                      supervisor=sup, value=spec.value)
    return summary


def percentiles(values) -> dict:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if not v.size:
        return {"n": 0}
    return {"n": int(v.size), "median_ms": float(np.median(v)), "p95_ms": float(np.percentile(v, 95)),
            "max_ms": float(v.max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs_json", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--fmus", type=Path, default=Path("fmus"))
    ap.add_argument("--compiled", action="store_true")
    a = ap.parse_args(argv)
    data = json.loads(a.runs_json.read_text())
    meta, runs = data["meta"], data["runs"]
    policy = meta["default_policy"]
    specs = campaign.sample_runs(meta["runs"], meta["seed"], meta["mismatch"], meta.get("plant") or None,
                                 tuple(meta.get("conditions", campaign.CONDITIONS)),
                                 tuple(meta.get("masters", campaign.MASTERS)))
    held = [r for r in runs if r["condition"] == "held" and r["component"] != "none"
            and r["policies"][policy]["detected_at"] is not None]
    rows = []
    for n, r in enumerate(held, 1):
        spec = specs[r["index"]]
        s = retrace(spec, str(a.fmus), policy, a.compiled)
        recorded = r["policies"][policy]
        if s["detected_at"] != recorded["detected_at"] or s["isolated"] != recorded["isolated"]:
            print(f"run {r['index']}: the re-run decides otherwise ({s['detected_at']}, {s['isolated']}) than "
                  f"recorded ({recorded['detected_at']}, {recorded['isolated']})", file=sys.stderr)
            return 1
        tr = s["trace"]
        delay = 1e3 * (s["detected_at"] - spec.fault_time)
        first = None if tr["first_s"] is None else 1e3 * tr["first_s"]
        obs = tr.get("observability") or {}
        crossed = None if obs.get("crossed_s") is None else 1e3 * obs["crossed_s"]
        rows.append({"index": r["index"], "component": r["component"], "value": r["value"], "master": r["master"],
                     "delay_ms": delay, "first_trace_ms": first,
                     "after_trace_ms": None if first is None else delay - first,
                     "ideal_crossed_ms": crossed, "after_ideal_ms": None if crossed is None else delay - crossed})
        print(f"[{n}/{len(held)}] run {r['index']} {r['component']}:{r['value']}: delay {delay:.0f} ms, "
              f"first trace {first if first is None else round(first)} ms, ideal {crossed if crossed is None else round(crossed)} ms",
              flush=True)
    out = {"campaign": {k: meta[k] for k in ("runs", "seed", "policies", "compiled") if k in meta},
           "policy": policy,
           "from_onset": percentiles(r["delay_ms"] for r in rows),
           "from_first_trace": percentiles(r["after_trace_ms"] if r["after_trace_ms"] is not None else r["delay_ms"]
                                           for r in rows),
           "no_trace_before_detection": sum(1 for r in rows if r["first_trace_ms"] is None
                                            or r["first_trace_ms"] > r["delay_ms"]),
           "encoders_after_ideal": percentiles(r["after_ideal_ms"] for r in rows),
           "runs": rows}
    a.out.write_text(json.dumps(out, indent=1))
    print(json.dumps({k: v for k, v in out.items() if k != "runs"}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
