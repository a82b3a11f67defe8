"""Fault campaigns: many co-simulation runs with sampled faults, mismatch, noise, references
and human torque, evaluated under every decision policy.

Sampling (per run, from its own generator spawned from the campaign seed, so the runs do
not depend on how they are split over workers):

* component: one of the six of plant_model.faults.COMPONENTS or ``none``, uniformly;
* onset time U(1.5, 4.5) s; fault mode uniformly among the component's modes; for the
  external force a step torque of magnitude U(2, 5) tau_h_max with random sign — an
  *unexpected* external force is by definition one beyond the bound ``tau_h_max`` that the
  supervisor is told for the human interaction torque;
* the plant's true k, b, I_o, W each off the supervisor's nominal value by U(-m, m)
  (m = 10 % by default; the supervisor is told these bounds as its delta_k, ...);
* the sensor noise seed; the sine reference: amplitude U(0.2, 0.8) rad, frequency U(0.2, 1) Hz;
* a human torque tau_h = A sin(2 pi f t), A U(0, 1) tau_h_max, f U(0.2, 1.5) Hz;
* optionally, plant parameters fixed for every run (``apvsea campaign --pot-spikes RATE AMP``:
  potentiometer spikes, to compare the policies' robustness to outliers).

A faulty run stops 1 s after the onset; a fault-free run lasts 6 s.

Nothing is lost (:class:`Checkpoint`): every completed run is appended to
``OUT/checkpoint.jsonl`` beside ``OUT/campaign.json`` (what was asked for), so that
``apvsea campaign ... --resume`` runs only the missing ones (each run depends only on the
seed and its index: the metrics are those of an uninterrupted campaign).  A new campaign
first removes an older campaign's files from ``OUT``; the report files are written to a
temporary file and renamed.
"""
from __future__ import annotations

import io
import json
import math
import os
import signal
import tempfile
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cosim import Interrupted, watching_interrupt
from cosim.execution import interrupt_requested
from common.names import COMPONENTS, MODES, NONE, NORMAL, STOP_TIME, STRATEGY, UNMATCHED_LABEL
from plant_model.faults import BY_COMPONENT
from plant_model.parameters import defaults, resolve
from rfdi_fmu.settings import BY_NAME as SUP
from rfdi_fmu.settings import POLICIES

from .run import run, summarize
from .scenarios import FaultScenario

EXPECTED_MODE = dict(STRATEGY, **{NONE: MODES[NORMAL]})
"""The mode a right FTC ends in: table II for a fault, normal for a fault-free run."""
CHOICES = COMPONENTS + (NONE,)
MISMATCHED = ("k", "b", "I_o", "W")
POST_FAULT = 1.0
FAULT_FREE_STOP = STOP_TIME


@dataclass(frozen=True)
class RunSpec:
    index: int
    component: str
    fault_time: float | None
    value: float
    plant: dict = field(default_factory=dict)
    supervisor: dict = field(default_factory=dict)
    human: tuple = ()

    def scenario(self) -> FaultScenario:
        if self.component == NONE:
            return FaultScenario(f"run{self.index}", "fault-free", stop_time=FAULT_FREE_STOP, human=self.human)
        inp = "tau_ext" if self.component == "external_force" else f"fault_{self.component}"
        return FaultScenario(f"run{self.index}", f"{self.component} at {self.fault_time:.3f} s", self.component,
                             self.fault_time, inp, self.value, stop_time=self.fault_time + POST_FAULT,
                             human=self.human)


def sample_runs(n: int, seed: int, mismatch: float = 0.10, plant: dict | None = None) -> list[RunSpec]:
    """``n`` run specifications; run ``i`` depends only on (seed, i).  ``plant``: plant
    parameters set in every run as they are (e.g. ``pot_spike_rate`` / ``pot_spike_amp``),
    checked by name and range."""
    fixed = dict(plant or {})
    resolve(fixed)
    nominal = defaults()
    tau_h_max = SUP["tau_h_max"].default
    specs = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(n)):
        g = np.random.default_rng(child)
        comp = CHOICES[int(g.integers(len(CHOICES)))]
        t_f = float(np.round(g.uniform(1.5, 4.5), 3)) if comp != NONE else None
        if comp == "external_force":
            value = float(g.uniform(2.0, 5.0) * tau_h_max * g.choice([-1.0, 1.0]))
        elif comp != NONE:
            modes = [m for m in BY_COMPONENT[comp].modes if m != 0]
            value = int(modes[int(g.integers(len(modes)))])
        else:
            value = 0
        plant = {p: nominal[p] * (1.0 + float(g.uniform(-mismatch, mismatch))) for p in MISMATCHED}
        plant["seed"] = int(g.integers(2**31 - 1))
        plant.update(fixed)
        sup = {"ref_internal": 1, "ref_amplitude": float(g.uniform(0.2, 0.8)),
               "ref_frequency": float(g.uniform(0.2, 1.0))}
        sup.update({f"delta_{p}": max(SUP[f"delta_{p}"].default, mismatch) for p in MISMATCHED})
        human = (float(g.uniform(0.0, 1.0) * tau_h_max), float(g.uniform(0.2, 1.5)))
        specs.append(RunSpec(i, comp, t_f, value, plant, sup, human))
    return specs


def run_one(spec: RunSpec, fmu_dir: str, policies: tuple[str, ...]) -> dict:
    """Co-simulate one run under every policy; return its per-policy summaries."""
    sc = spec.scenario()
    out = {"index": spec.index, "component": spec.component, "fault_time": spec.fault_time,
           "duration": sc.stop_time, "policies": {}}
    for name in policies:
        sup = dict(spec.supervisor, policy=POLICIES.index(name))
        result = run(sc, Path(fmu_dir), supervisor=sup, truth=spec.plant, progress=False)
        out["policies"][name] = summarize(result, sc)
    return out


def _run_packed(args):
    return run_one(*args)


def _worker_init():
    """Workers leave SIGINT to the parent, which stops them (the terminal sends it to all)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


REPORT_FILES = ("metrics.json", "runs.json", "report.md", "confusion.png", "delays.png")
"""What :func:`write_report` writes."""


def write_atomic(path: Path, data: bytes | str) -> Path:
    """Write ``path`` through a temporary file in its folder and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


class Checkpoint:
    """The completed runs of a campaign in ``out``: ``campaign.json`` (the request) and
    ``checkpoint.jsonl`` (one completed run per line, appended and flushed as it ends)."""

    def __init__(self, out: Path, request: dict, resume: bool = False):
        self.out = Path(out)
        self.request = json.loads(json.dumps(request))
        self.done: dict[int, dict] = {}
        self.out.mkdir(parents=True, exist_ok=True)
        journal, header = self.out / "checkpoint.jsonl", self.out / "campaign.json"
        if resume:
            if not header.exists():
                raise ValueError(f"--resume: {self.out} holds no interrupted campaign ({header.name} missing)")
            old = json.loads(header.read_text())
            diff = [k for k in sorted(set(old) | set(self.request)) if old.get(k) != self.request.get(k)]
            if diff:
                raise ValueError(f"--resume: the campaign in {self.out} was started with other "
                                 + ", ".join(f"{k} ({old.get(k)!r}, not {self.request.get(k)!r})" for k in diff))
            if journal.exists():
                for line in journal.read_text().splitlines():
                    try:
                        r = json.loads(line)
                    except json.JSONDecodeError:     # the last line of a killed process
                        continue
                    self.done[r["index"]] = r
        else:
            for name in REPORT_FILES + (journal.name,):
                (self.out / name).unlink(missing_ok=True)
            write_atomic(header, json.dumps(self.request, indent=1) + "\n")
        self._journal = open(journal, "a", encoding="utf-8")

    def add(self, result: dict) -> None:
        self.done[result["index"]] = result
        self._journal.write(json.dumps(result) + "\n")
        self._journal.flush()
        os.fsync(self._journal.fileno())

    def finish(self) -> None:
        """The report is written: the journal and header are no longer needed."""
        self._journal.close()
        for name in ("checkpoint.jsonl", "campaign.json"):
            (self.out / name).unlink(missing_ok=True)

    def close(self) -> None:
        self._journal.close()


def run_campaign(specs: list[RunSpec], fmu_dir: Path, policies: tuple[str, ...], workers: int = 1,
                 dask_address: str | None = None, progress=None, checkpoint: Checkpoint | None = None) -> list[dict]:
    """Run every spec (local worker processes, or a Dask cluster); results in spec order.

    With ``checkpoint``, runs it holds are not run again and each completed run is added to
    it.  :class:`cosim.Interrupted` after :func:`cosim.request_interrupt` (the runs
    completed until then are in the checkpoint; local workers are stopped)."""
    done = dict(checkpoint.done) if checkpoint else {}
    jobs = [(s, str(fmu_dir), tuple(policies)) for s in specs]
    results: list[dict | None] = [done.get(s.index) for s in specs]
    todo = [k for k, r in enumerate(results) if r is None]

    def finished(k, r):
        results[k] = r
        if checkpoint:
            checkpoint.add(r)
        if progress:
            progress(sum(x is not None for x in results), len(jobs))

    if dask_address:
        from dask.distributed import Client, as_completed
        with Client(dask_address) as client:
            futures = {client.submit(_run_packed, jobs[k], pure=False): k for k in todo}
            for fut in as_completed(futures):
                finished(futures[fut], fut.result())
                if interrupt_requested():
                    raise Interrupted(math.nan)
    elif workers <= 1:
        for k in todo:
            finished(k, _run_packed(jobs[k]))
    else:
        pool = get_context("spawn").Pool(workers, initializer=_worker_init)
        try:
            with watching_interrupt():
                pending = {k: pool.apply_async(_run_packed, (jobs[k],)) for k in todo}
                while pending:
                    for k, a in list(pending.items()):
                        if a.ready():
                            finished(k, a.get())
                            del pending[k]
                    if interrupt_requested():
                        raise Interrupted(math.nan)
                    if pending:
                        next(iter(pending.values())).wait(0.05)
        finally:
            pool.terminate()
            pool.join()
    return results


def metrics(results: list[dict], policies: tuple[str, ...]) -> dict:
    """Per policy: false alarms per hour of fault-free operation, missed-detection rate,
    detection delay (median, p95, max) [s], isolation confusion matrix, isolation accuracy,
    rate of correct FTC action."""
    labels = list(CHOICES) + [UNMATCHED_LABEL]
    out = {}
    for pol in policies:
        fault_free_s = 0.0
        false_alarms = 0
        delays, missed, faulty, correct_iso, correct_ftc = [], 0, 0, 0, 0
        confusion = {a: {b: 0 for b in labels} for a in CHOICES}
        per_component = {c: {"runs": 0, "detected": 0, "isolated": 0, "delays": []} for c in COMPONENTS}
        for r in results:
            s = r["policies"][pol]
            t_f = r["fault_time"]
            fault_free_s += r["duration"] if t_f is None else t_f
            false_alarms += s["false_alarms"]
            iso = s["isolated"]
            confusion[r["component"]][iso] += 1
            if s["mode"] == EXPECTED_MODE[r["component"]]:
                correct_ftc += 1
            if r["component"] == NONE:
                continue
            faulty += 1
            pc = per_component[r["component"]]
            pc["runs"] += 1
            if s["detected_at"] is None:
                missed += 1
                continue
            pc["detected"] += 1
            delays.append(s["detected_at"] - t_f)
            pc["delays"].append(s["detected_at"] - t_f)
            if iso == r["component"]:
                correct_iso += 1
                pc["isolated"] += 1
        for pc in per_component.values():
            dc = np.array(pc.pop("delays") or [math.nan])
            pc.update(delay_median_s=float(np.median(dc)), delay_p95_s=float(np.percentile(dc, 95)),
                      delay_max_s=float(np.max(dc)))
        d = np.array(delays) if delays else np.array([math.nan])
        out[pol] = {
            "runs": len(results),
            "fault_free_hours": fault_free_s / 3600.0,
            "false_alarms": false_alarms,
            "false_alarms_per_hour": false_alarms / (fault_free_s / 3600.0) if fault_free_s else math.nan,
            "missed_detection_rate": missed / faulty if faulty else math.nan,
            "isolation_accuracy": correct_iso / faulty if faulty else math.nan,
            "correct_ftc_rate": correct_ftc / len(results) if results else math.nan,
            "delay_median_s": float(np.median(d)),
            "delay_p95_s": float(np.percentile(d, 95)),
            "delay_max_s": float(np.max(d)),
            "per_component": per_component,
            "confusion": confusion,
        }
    return out


def write_report(results: list[dict], m: dict, out: Path, meta: dict) -> list[Path]:
    """``metrics.json``, ``runs.json``, ``report.md`` and the plots, each written to a
    temporary file and renamed; return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "metrics.json", out / "runs.json", out / "report.md"]
    write_atomic(paths[0], json.dumps(m, indent=2) + "\n")
    write_atomic(paths[1], json.dumps({"meta": meta, "runs": results}, indent=1) + "\n")
    policies = list(m)
    labels = list(CHOICES) + [UNMATCHED_LABEL]
    fig = Figure(figsize=(4.2 * len(policies), 4.2))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(policies), squeeze=False)
    for ax, pol in zip(axes[0], policies):
        mat = np.array([[m[pol]["confusion"][a][b] for b in labels] for a in CHOICES])
        ax.imshow(mat, cmap="Blues")
        for i in range(mat.shape[0]):
            for j in range(mat.shape[1]):
                if mat[i, j]:
                    ax.text(j, i, str(mat[i, j]), ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(labels)), labels, rotation=70, fontsize=6)
        ax.set_yticks(range(len(CHOICES)), CHOICES, fontsize=6)
        ax.set_title(pol, fontsize=9)
        ax.set_xlabel("isolated")
    axes[0][0].set_ylabel("true fault")
    fig.tight_layout()
    paths.append(out / "confusion.png")
    _save_figure(fig, paths[-1])
    fig = Figure(figsize=(7, 4))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for pol in policies:
        d = [r["policies"][pol]["detected_at"] - r["fault_time"] for r in results
             if r["fault_time"] is not None and r["policies"][pol]["detected_at"] is not None]
        if d:
            ax.hist(1e3 * np.array(d), bins=30, histtype="step", label=pol)
    ax.set_xlabel("detection delay [ms]")
    ax.set_ylabel("runs")
    ax.legend()
    fig.tight_layout()
    paths.append(out / "delays.png")
    _save_figure(fig, paths[-1])
    lines = [f"# Fault campaign: {meta['runs']} runs, seed {meta['seed']}", "",
             f"Parameter mismatch +-{100 * meta['mismatch']:.0f} % on {', '.join(MISMATCHED)}; "
             + (f"in every run {', '.join(f'{k} = {v:g}' for k, v in meta['plant'].items())}; " if meta.get("plant") else "")
             + "definitions in apvsea/campaign.py.", "", table(m), "",
             "## Per component (default policy: " + meta["default_policy"] + ")", "",
             "| component | runs | detected | isolated right | delay median [ms] | p95 [ms] | max [ms] |",
             "|---|---|---|---|---|---|---|"]
    for c, v in m[meta["default_policy"]]["per_component"].items():
        lines.append(f"| {c} | {v['runs']} | {v['detected']} | {v['isolated']} | {1e3 * v['delay_median_s']:.0f} | "
                     f"{1e3 * v['delay_p95_s']:.0f} | {1e3 * v['delay_max_s']:.0f} |")
    lines += ["", "![confusion](confusion.png)", "", "![delays](delays.png)", ""]
    write_atomic(paths[2], "\n".join(lines))
    return paths


def _save_figure(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, dpi=100, format="png")
    write_atomic(path, buf.getvalue())


def table(m: dict) -> str:
    """The comparison table (markdown) of the policies."""
    rows = ["| policy | false alarms / h | missed | isolation accuracy | correct FTC | delay median [ms] | p95 [ms] | max [ms] |",
            "|---|---|---|---|---|---|---|---|"]
    for pol, v in m.items():
        rows.append(f"| {pol} | {v['false_alarms_per_hour']:.1f} | {100 * v['missed_detection_rate']:.1f} % | "
                    f"{100 * v['isolation_accuracy']:.1f} % | {100 * v['correct_ftc_rate']:.1f} % | "
                    f"{1e3 * v['delay_median_s']:.0f} | {1e3 * v['delay_p95_s']:.0f} | {1e3 * v['delay_max_s']:.0f} |")
    return "\n".join(rows)
