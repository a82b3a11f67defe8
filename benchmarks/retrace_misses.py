"""Re-trace the misses of a finished campaign with the current trace (issue 12: the
observability classes), without re-running the whole campaign.

Every run depends only on (seed, index), so each missed run of ``RUNS_JSON`` (the
``runs.json`` a campaign wrote) is re-run alone with :func:`apvsea.campaign.run_one` on its
spec from :func:`apvsea.campaign.sample_runs`; its decision must be the recorded one (the
run is refused otherwise), its trace replaces the recorded one, and the report is written
from all runs (``metrics.json``, ``report.md``, plots in ``OUT``; ``runs.json`` too with
``--keep-runs``).  How docs/campaign_conditions/ was regenerated:

    nice -n 5 python -m benchmarks.retrace_misses RUNS_JSON docs/campaign_conditions --fmus fmus
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from apvsea import campaign


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs_json", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--fmus", type=Path, default=Path("fmus"))
    ap.add_argument("--keep-runs", action="store_true", help="also write runs.json")
    a = ap.parse_args(argv)
    data = json.loads(a.runs_json.read_text())
    meta, runs = data["meta"], data["runs"]
    if "of_runs" in meta:
        print(f"{a.runs_json}: an interrupted campaign ({meta['runs']} of {meta['of_runs']} runs)", file=sys.stderr)
        return 2
    specs = campaign.sample_runs(meta["runs"], meta["seed"], meta["mismatch"], meta.get("plant") or None,
                                 tuple(meta.get("conditions", campaign.CONDITIONS)),
                                 tuple(meta.get("masters", campaign.MASTERS)))
    policies = tuple(meta["policies"])
    misses = [r for r in runs if r["component"] != "none"
              and any(r["policies"][p]["detected_at"] is None for p in policies)]
    for n, r in enumerate(misses, 1):
        spec = specs[r["index"]]
        new = campaign.run_one(spec, str(a.fmus), policies)
        for p in policies:
            old, now = r["policies"][p], new["policies"][p]
            same = {k: old[k] for k in old if k != "trace"} == {k: now[k] for k in now if k != "trace"}
            if not same:
                print(f"run {r['index']}, policy {p}: the re-run decides otherwise ({now}) than recorded ({old})",
                      file=sys.stderr)
                return 1
        runs[runs.index(r)] = new
        cls = {p: campaign.miss_class(new["policies"][p].get("trace", {})) for p in policies
               if new["policies"][p]["detected_at"] is None}
        print(f"[{n}/{len(misses)}] run {r['index']} {r['component']}: {cls}", flush=True)
    m = campaign.metrics(runs, policies)
    campaign.write_report(runs, m, a.out, meta)
    if not a.keep_runs:
        (a.out / "runs.json").unlink()
    d = m[meta["default_policy"]]
    print({k: d[k] for k in ("missed", "latent_misses", "unobservable_misses", "missed_observable")})
    return 0


if __name__ == "__main__":
    sys.exit(main())
