"""The supervisor's change test (``change_test`` = 1, rfdi_fmu/change_test.py) measured (issue 12):

* ``--misses``: the 26 misses of the 2000-run campaign (seed 1; docs/campaign_conditions/README.md
  section 5: 13 observable frozen link encoders, 7 observable external forces, 3 unobservable,
  3 latent), each re-run alone with the campaign's RunSpec (:func:`apvsea.campaign.sample_runs`)
  under the default policy with ``change_test`` 0 and 1: detected? isolated as what, when?
  The unobservable and latent ones must stay missed (a "catch" there is a false alarm in
  disguise: the fault-free twin is run too and must stay quiet).
* ``--fault-free N``: N fault-free runs of the held, human, steps, sine_slow and sine_fast
  conditions (seed ``--seed``, not the soak), ``change_test`` = 1: alarms, hours, the 95 %
  Poisson upper bound on the false-alarm rate, the largest ratio of a block-mean change to its
  bound over all runs (``ChangeTest.worst``; 1 = alarm), and the torque change test's
  (``ForceTest.worst``, ``force_worst``).
* ``--faults N``: N faulty runs of every fault mode (seed ``--seed``), both settings: the change
  test must not turn a right decision wrong.

Runs are co-simulated in process (Python plant and supervisor, the campaign's master: the
torque of the previous step under Jacobi), the way benchmarks/kinematic_change_test.py ran its
fault-free runs; ``--fmus DIR`` re-runs the misses through the FMUs instead
(:func:`apvsea.campaign.run_one`, the campaign's own path; ``--compiled``: the compiled pair,
bit for bit the pythonfmu pair, tests/test_supervisor_c_fmu.py).

    nice -n 5 python -m benchmarks.change_test_campaign --misses --fault-free 200
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

from apvsea import campaign
from apvsea.run import profile
from common.names import COMPONENTS, NORMAL, isolated_label
from plant_model.plant import APVSEAPlant
from rfdi_fmu.settings import POLICIES
from rfdi_fmu.supervisor import Supervisor

MISSES = {  # docs/campaign_conditions/README.md section 5: run -> class
    104: "observable", 224: "observable", 599: "observable", 678: "observable", 741: "observable",
    803: "observable", 1037: "unobservable", 1056: "observable",
    221: "observable", 245: "unobservable", 345: "latent", 513: "observable", 534: "observable",
    622: "observable", 952: "latent", 1286: "observable", 1298: "observable", 1348: "observable",
    1390: "latent", 1603: "observable", 1688: "observable", 1742: "observable", 1744: "observable",
    1813: "observable", 1880: "observable", 45: "unobservable"}
DEFAULT_POLICY = POLICIES.index("cusum")
FREE_CONDITIONS = ("held", "human", "steps", "sine_slow", "sine_fast")


def simulate(spec, change_test: int, fault: bool = True, period: float = 1e-3) -> dict:
    """Co-simulate ``spec`` in process; returns the supervisor's decision and the change test's figures."""
    params = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    plant = APVSEAPlant(params, theta_o0=spec.plant.get("theta_o_start", 0.0))
    sup = Supervisor(dict(spec.supervisor, policy=DEFAULT_POLICY, change_test=change_test), period)
    ref = profile(spec.reference) if spec.reference else (lambda t: 0.0)
    hand = profile(spec.human) if spec.human else (lambda t: 0.0)
    jacobi = spec.master == "jacobi"
    faulty = fault and spec.component != "none"
    stop = spec.fault_time + campaign.POST_FAULT if spec.component != "none" else (spec.duration or
                                                                                  campaign.FAULT_FREE_STOP)
    n = int(round(stop / period))
    y, tau_prev = plant.readings, 0.0
    applied = False
    for k in range(n):
        t = k * period
        if faulty and not applied and t >= spec.fault_time - 1e-9:      # as apvsea.held.held_run
            applied = True
            if spec.component != "external_force":
                setattr(plant, f"fault_{spec.component}", int(spec.value))
        tau = sup.step(*y, ref(t), t=t)
        ext = spec.value if (faulty and spec.component == "external_force" and applied) else 0.0
        y = plant.step(period, tau_prev if jacobi else tau, hand(t), ext)
        tau_prev = tau
    return {"alarm_at": None if math.isnan(sup.first_alarm_time) else sup.first_alarm_time,
            "switch_at": None if math.isnan(sup.switch_time) else sup.switch_time,
            "isolated": isolated_label(sup.isolated), "mode": sup.mode_name(), "candidates": sup.candidates,
            "change_at": None if math.isnan(sup.change_time) else sup.change_time,
            "change_worst": sup.change.worst, "force_worst": sup.force.worst, "hours": n * period / 3600.0,
            "normal": sup.mode == NORMAL}


def poisson_upper(k: int, conf: float = 0.95) -> float:
    """Upper ``conf`` bound on a Poisson mean after ``k`` events (k = 0: -ln(1 - conf))."""
    from scipy.stats import chi2
    return float(chi2.ppf(conf, 2 * (k + 1)) / 2)


def misses(specs, fmus=None, compiled=False) -> list[dict]:
    rows = []
    for i in sorted(MISSES, key=lambda i: (specs[i].component, i)):
        s = specs[i]
        row = {"run": i, "component": s.component, "condition": s.condition, "master": s.master,
               "fault_time": s.fault_time, "value": s.value, "class": MISSES[i]}
        for ct in (0, 1):
            if fmus:
                spec = dataclasses.replace(s, supervisor=dict(s.supervisor, change_test=ct))
                r = campaign.run_one(spec, fmus, ("cusum",), compiled=compiled)["policies"]["cusum"]
                row[f"ct{ct}"] = {k: r.get(k) for k in ("detected_at", "isolated", "mode")}
                if "trace" in r:        # missed: today's class of the run (the recorded one predates
                    o = r["trace"].get("observability") or {}      # the plants' shared noise stream)
                    row[f"ct{ct}"]["class_now"] = campaign.miss_class(r["trace"])
                    row[f"ct{ct}"]["llr"] = o.get("llr")
                    row[f"ct{ct}"]["disturbance"] = o.get("needed")
            else:
                row[f"ct{ct}"] = simulate(s, ct)
        row["twin"] = simulate(s, 1, fault=False)
        r1 = row["ct1"]
        det = r1.get("alarm_at", r1.get("detected_at"))
        row["detected"] = det is not None and det >= s.fault_time
        row["right"] = row["detected"] and r1["isolated"] == s.component
        print(f"run {i} {s.component} ({s.condition}, {s.master}, {MISSES[i]}): ct0 {_d(row['ct0'], s)}; "
              f"ct1 {_d(r1, s)}; twin ct1 {_d(row['twin'], s)}", flush=True)
        rows.append(row)
    return rows


def _d(r, s) -> str:
    det = r.get("alarm_at", r.get("detected_at"))
    if det is None:
        extra = f" (worst {r['change_worst']:.2f})" if "change_worst" in r else ""
        if "class_now" in r:
            extra += f" [today: {r['class_now']}, llr {r['llr']}, {r['disturbance']}]"
        return "no alarm" + extra
    rel = f"+{1e3 * (det - s.fault_time):.0f} ms" if s.fault_time is not None else f"at {det:.3f} s"
    return f"alarm {rel} -> {r['isolated']} ({r['mode']})"


def fault_free(n: int, seed: int, duration: float | None = None, conditions=FREE_CONDITIONS,
               progress: bool = False) -> dict:
    specs = campaign.sample_runs(n, seed, conditions=conditions, components=("none",), duration=duration)
    alarms, hours, worst, force, t0, per = 0, 0.0, 0.0, 0.0, time.time(), {}
    for s in specs:
        r = simulate(s, 1)
        hours += r["hours"]
        worst = max(worst, r["change_worst"])
        force = max(force, r["force_worst"])
        c = per.setdefault(s.condition, {"runs": 0, "alarms": 0, "hours": 0.0, "worst": 0.0, "force_worst": 0.0})
        c["runs"] += 1
        c["hours"] += r["hours"]
        c["worst"] = max(c["worst"], r["change_worst"])
        c["force_worst"] = max(c["force_worst"], r["force_worst"])
        if progress:
            print(f"fault-free run {s.index} ({s.condition}, {s.master}, {r['hours'] * 3600:.0f} s): "
                  f"{'ALARM' if r['alarm_at'] is not None else 'quiet'}, worst {r['change_worst']:.3f}; "
                  f"{hours:.3f} h so far", flush=True)
        if r["alarm_at"] is not None or not r["normal"]:
            alarms += 1
            c["alarms"] += 1
            print(f"fault-free run {s.index} ({s.condition}, {s.master}): ALARM at {r['alarm_at']} "
                  f"(change test {r['change_at']}) -> {r['isolated']}", flush=True)
    out = {"runs": n, "seed": seed, "conditions": conditions, "duration": duration, "alarms": alarms, "hours": hours,
           "rate_per_h": alarms / hours, "rate_95_upper_per_h": poisson_upper(alarms) / hours,
           "worst_ratio": worst, "force_worst_ratio": force, "per_condition": per, "seconds": time.time() - t0}
    print(json.dumps(out, indent=1), flush=True)
    return out


def faults(n: int, seed: int) -> dict:
    specs = [s for s in campaign.sample_runs(n, seed, conditions=FREE_CONDITIONS, components=COMPONENTS)]
    changed, same, t0 = [], 0, time.time()
    for s in specs:
        a, b = simulate(s, 0), simulate(s, 1)
        key = ("isolated", "mode")
        if {k: a[k] for k in key} == {k: b[k] for k in key}:
            same += 1
        else:
            changed.append((s.index, s.component, s.condition, a["isolated"], b["isolated"], b["change_at"]))
            print(f"run {s.index} {s.component} ({s.condition}): ct0 {_d(a, s)}; ct1 {_d(b, s)}", flush=True)
    out = {"runs": n, "same_decision": same, "changed": changed, "seconds": time.time() - t0}
    print(json.dumps(out), flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--misses", action="store_true")
    ap.add_argument("--fmus", default=None)
    ap.add_argument("--compiled", action="store_true", help="with --fmus: the compiled pair (C plant and supervisor)")
    ap.add_argument("--fault-free", type=int, default=0)
    ap.add_argument("--faults", type=int, default=0)
    ap.add_argument("--seed", type=int, default=101)
    ap.add_argument("--duration", type=float, default=None, help="length of each fault-free run [s] (default: "
                    "the campaign's)")
    ap.add_argument("--conditions", nargs="+", default=list(FREE_CONDITIONS))
    ap.add_argument("--json", default=None, help="write the results here")
    a = ap.parse_args(argv)
    res = {}
    if a.misses:
        specs = campaign.sample_runs(2000, 1)
        rows = misses(specs, a.fmus, a.compiled)
        link = [r for r in rows if r["component"] == "link_encoder" and r["class"] == "observable"]
        force = [r for r in rows if r["component"] == "external_force" and r["class"] == "observable"]
        other = [r for r in rows if r["class"] != "observable"]
        res["misses"] = rows
        res["summary"] = {
            "link_encoder_observable": len(link), "link_detected": sum(r["detected"] for r in link),
            "link_isolated_right": sum(r["right"] for r in link),
            "force_observable": len(force), "force_detected": sum(r["detected"] for r in force),
            "force_isolated_right": sum(r["right"] for r in force),
            "unobservable_or_latent": len(other), "caught_by_luck": sum(r["detected"] for r in other),
            "twin_alarms": sum(r["twin"]["alarm_at"] is not None for r in rows)}
        print(json.dumps(res["summary"]), flush=True)
    if a.fault_free:
        res["fault_free"] = fault_free(a.fault_free, a.seed, a.duration, tuple(a.conditions), progress=True)
    if a.faults:
        res["faults"] = faults(a.faults, a.seed + 1)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1, default=str)


if __name__ == "__main__":
    main()
