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
* the sensor noise seed;
* the operating condition, uniformly among :data:`CONDITIONS` (``apvsea campaign
  --conditions``), each with its own parameters (:func:`condition`): the link held at an
  angle, slow and fast sines, steps, a chirp through ``supervisor.theta_ref``
  (``ref_internal = 0``, the plant starting at rest on the reference's first value), a human
  moving the link by hand, or the supervisor's internal sine with a human sine torque (the
  campaign as it was before operating conditions);
* the master, uniformly among :data:`MASTERS`: Gauss-Seidel in :data:`apvsea.system.ORDER`, or
  Jacobi; the supervisor is told nothing of it (``torque_delay`` left at -1: it detects the
  master's one-step torque delay itself, docs/rfdi.md section 7);
* optionally, plant parameters fixed for every run (``apvsea campaign --pot-spikes RATE AMP``:
  potentiometer spikes, to compare the policies' robustness to outliers).

A faulty run stops 1 s after the onset; a fault-free run lasts 6 s.  A faulty run that is
not detected is re-run without its fault (same noise, same everything): if no sensor reading
differs from that fault-free twin's by more than one count (one LSB for the potentiometer)
over the whole second after the onset, the fault has no physical trace yet — a *latent*
miss, counted apart with that reason; otherwise a miss with a trace (a supervisor miss).
For a failed sensor the test is sharper and needs no twin: its reading against the true
quantity in the same run (a frozen encoder on a link at rest still reads the truth).  A
trace is not yet evidence: a miss of a frozen encoder or an external torque is also tested
for observability (:mod:`apvsea.observability`: could any detector with these sensors and
the declared uncertainty have seen it?), and :func:`miss_class` counts it as ``latent``,
``unobservable`` (a trace no detector can tell from admissible behaviour) or ``missed`` (a
supervisor miss); the observability test decides over the resolution rule where both apply.

Nothing is lost (:class:`Checkpoint`): every completed run is appended to
``OUT/checkpoint.jsonl`` beside ``OUT/campaign.json`` (what was asked for), so that
``apvsea campaign ... --resume`` runs only the missing ones (each run depends only on the
seed and its index: the metrics are those of an uninterrupted campaign).  A new campaign
first removes an older campaign's files from ``OUT``; the report files are written to a
temporary file and renamed.
"""
from __future__ import annotations

import hashlib
import io
import json
import math
import os
import signal
import tempfile
from dataclasses import dataclass, field, replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cosim import Interrupted, watching_interrupt
from cosim.execution import interrupt_requested
from common.names import COMPONENTS, ESTOP, MODES, NONE, NORMAL, STOP_TIME, STRATEGY, UNMATCHED_LABEL, ZGC
from plant_model.faults import BY_COMPONENT
from plant_model.parameters import defaults, resolve
from rfdi_fmu.residuals import ARRS
from rfdi_fmu.settings import BY_NAME as SUP
from rfdi_fmu.settings import POLICIES

from . import observability as obs
from .confidence import clopper_pearson, poisson_rate
from .run import profile, run, summarize
from .scenarios import FaultScenario

EXPECTED_MODE = dict(STRATEGY, **{NONE: MODES[NORMAL]})
"""The mode a right FTC ends in: table II for a fault, normal for a fault-free run."""
CHOICES = COMPONENTS + (NONE,)
MISMATCHED = ("k", "b", "I_o", "W")
POST_FAULT = 1.0
FAULT_FREE_STOP = STOP_TIME
CONDITIONS = ("held", "sine_slow", "sine_fast", "steps", "chirp", "human", "sine_internal")
"""Operating conditions a run samples from (:func:`condition`)."""
MASTERS = ("gauss-seidel", "jacobi")
HELD_RANGE = 1.4
"""Held angles U(-1.4, 1.4) rad (+-80 deg): the gravity compression stays below 2.9 mm of
``x_max`` = 4 mm, the rest is left for the dynamics."""
PEAK_INERTIAL = 0.8
"""Largest inertial torque ``I_o A (2 pi f)^2`` [N m] a fast reference asks for (fast sine,
chirp): with gravity it keeps the spring within ``x_max`` (alpha k x_max = 3 N m)."""
SENSOR_FIELDS = ("theta_m", "theta_o", "x")


@dataclass(frozen=True)
class RunSpec:
    index: int
    component: str
    fault_time: float | None
    value: float
    plant: dict = field(default_factory=dict)
    supervisor: dict = field(default_factory=dict)
    human: tuple = ()
    condition: str = "sine_internal"
    master: str = "gauss-seidel"
    reference: tuple = ()
    duration: float | None = None
    """Length [s] of a fault-free run (default :data:`FAULT_FREE_STOP`; soaks run longer)."""

    def scenario(self) -> FaultScenario:
        common = dict(human=self.human, reference=self.reference, algorithm=self.master)
        if self.component == NONE:
            return FaultScenario(f"run{self.index}", "fault-free", stop_time=self.duration or FAULT_FREE_STOP,
                                 **common)
        inp = "tau_ext" if self.component == "external_force" else f"fault_{self.component}"
        return FaultScenario(f"run{self.index}", f"{self.component} at {self.fault_time:.3f} s", self.component,
                             self.fault_time, inp, self.value, stop_time=self.fault_time + POST_FAULT, **common)


def condition(name: str, g: np.random.Generator, horizon: float = STOP_TIME) -> tuple[tuple, tuple, dict]:
    """``(reference, human, supervisor)`` of operating condition ``name`` drawn with ``g`` for
    a run of ``horizon`` [s] (the steps and the chirp span it):
    the ``theta_ref`` profile (:func:`apvsea.run.profile`; empty for the internal sine), the
    ``tau_h`` profile (empty: none) and supervisor settings.  Angles [rad], frequencies [Hz],
    torques [N m]:

    * ``held``: ``theta_ref`` constant, U(-1.4, 1.4); no human torque (the link at rest: every
      sensor reads still);
    * ``sine_slow``: offset U(-0.3, 0.3), amplitude U(0.2, 1), f U(0.05, 0.2);
    * ``sine_fast``: offset U(-0.5, 0.5), f U(1, 2.5), amplitude U(0.1, 0.4) capped at
      ``PEAK_INERTIAL / (I_o (2 pi f)^2)``;
    * ``steps``: level U(-1, 1), then a step every U(0.3, 1) s from U(0.5, 1) s on, by
      +-U(0.1, 0.5) (kept within +-1.2): true discontinuities of the reference;
    * ``chirp``: offset U(-0.5, 0.5), f from 0.1 to U(1.5, 2.5) over the horizon, amplitude U(0.1, 0.3)
      capped as for the fast sine at the end frequency;
    * ``human``: the supervisor holds U(-1.2, 1.2) while a hand pushes the link: ``tau_h`` a sum
      of 3 sines (f U(0.2, 2), random phases, soft start 0.5 s) whose amplitudes sum to
      U(0.5, 0.95) ``tau_h_max`` — well beyond ARR1's noise, within the bound the supervisor is
      told (a push beyond ``tau_h_max`` is by definition the external-force fault).  The
      nominal controller is a position controller: the hand moves the link against its
      stiffness (``kp_link`` + gravity), by up to ``tau_h_max / kp_link`` = 0.05 rad;
    * ``sine_internal``: the supervisor's own sine (``ref_internal = 1``), amplitude
      U(0.2, 0.8), f U(0.2, 1), and a human sine torque of amplitude U(0, 1) ``tau_h_max``, f
      U(0.2, 1.5) (the campaign before operating conditions).
    """
    tau_h_max = SUP["tau_h_max"].default
    i_o = defaults()["I_o"]
    ramp = SUP["ref_ramp"].default
    if name == "held":
        return ("hold", float(g.uniform(-HELD_RANGE, HELD_RANGE))), (), {}
    if name == "sine_slow":
        return ("sine", float(g.uniform(-0.3, 0.3)), float(g.uniform(0.2, 1.0)), float(g.uniform(0.05, 0.2)),
                ramp), (), {}
    if name == "sine_fast":
        off, f = float(g.uniform(-0.5, 0.5)), float(g.uniform(1.0, 2.5))
        a = min(float(g.uniform(0.1, 0.4)), PEAK_INERTIAL / (i_o * (2 * math.pi * f) ** 2))
        return ("sine", off, a, f, ramp), (), {}
    if name == "steps":
        level = float(g.uniform(-1.0, 1.0))
        steps, t = [], float(g.uniform(0.5, 1.0))
        while t < horizon:
            d = float(g.uniform(0.1, 0.5) * g.choice([-1.0, 1.0]))
            prev = steps[-1][1] if steps else level
            nxt = prev + d if abs(prev + d) <= 1.2 else prev - d
            steps.append((round(t, 3), nxt))
            t += float(g.uniform(0.3, 1.0))
        return ("steps", level, *steps), (), {}
    if name == "chirp":
        off, f1 = float(g.uniform(-0.5, 0.5)), float(g.uniform(1.5, 2.5))
        a = min(float(g.uniform(0.1, 0.3)), PEAK_INERTIAL / (i_o * (2 * math.pi * f1) ** 2))
        return ("chirp", off, a, 0.1, f1, horizon, ramp), (), {}
    if name == "human":
        held = float(g.uniform(-1.2, 1.2))
        w = g.uniform(0.2, 1.0, 3)
        peak = float(g.uniform(0.5, 0.95)) * tau_h_max
        terms = tuple((float(peak * wi / w.sum()), float(g.uniform(0.2, 2.0)), float(g.uniform(0, 2 * math.pi)))
                      for wi in w)
        return ("hold", held), ("multisine", ramp, *terms), {}
    if name == "sine_internal":
        sup = {"ref_internal": 1, "ref_amplitude": float(g.uniform(0.2, 0.8)),
               "ref_frequency": float(g.uniform(0.2, 1.0))}
        return (), (float(g.uniform(0.0, 1.0) * tau_h_max), float(g.uniform(0.2, 1.5))), sup
    raise ValueError(f"unknown operating condition {name!r}; known: {', '.join(CONDITIONS)}")


def sample_runs(n: int, seed: int, mismatch: float = 0.10, plant: dict | None = None,
                conditions: tuple[str, ...] = CONDITIONS, masters: tuple[str, ...] = MASTERS,
                components: tuple[str, ...] = CHOICES, duration: float | None = None) -> list[RunSpec]:
    """``n`` run specifications; run ``i`` depends only on (seed, i) (and the lists of
    conditions, masters and components it draws from).  ``plant``: plant parameters set in
    every run as they are (e.g. ``pot_spike_rate`` / ``pot_spike_amp``), checked by name and
    range.  ``duration`` [s]: the length of the fault-free runs and the horizon of their
    operating condition (default :data:`FAULT_FREE_STOP`; faulty runs end ``POST_FAULT``
    after the fault)."""
    fixed = dict(plant or {})
    resolve(fixed)
    for c in conditions:
        if c not in CONDITIONS:
            raise ValueError(f"unknown operating condition {c!r}; known: {', '.join(CONDITIONS)}")
    for a in masters:
        if a not in MASTERS:
            raise ValueError(f"unknown master {a!r}; known: {', '.join(MASTERS)}")
    for c in components:
        if c not in CHOICES:
            raise ValueError(f"unknown component {c!r}; known: {', '.join(CHOICES)}")
    if not conditions or not masters or not components:
        raise ValueError("at least one operating condition, one master and one component are needed")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"run duration {duration!r} s: expected a finite positive length")
    nominal = defaults()
    tau_h_max = SUP["tau_h_max"].default
    specs = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(n)):
        g = np.random.default_rng(child)
        comp = components[int(g.integers(len(components)))]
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
        cond = conditions[int(g.integers(len(conditions)))]
        master = masters[int(g.integers(len(masters)))]
        reference, human, sup = condition(cond, g, duration or STOP_TIME)
        if reference:
            sup["ref_internal"] = 0
            plant["theta_o_start"] = float(profile(reference)(0.0))
        plant.update(fixed)
        sup.update({f"delta_{p}": max(SUP[f"delta_{p}"].default, mismatch) for p in MISMATCHED})
        specs.append(RunSpec(i, comp, t_f, value, plant, sup, human, cond, master, reference,
                             duration if comp == NONE else None))
    return specs


def run_one(spec: RunSpec, fmu_dir: str, policies: tuple[str, ...], compiled: bool = False,
            reuse: bool = True) -> dict:
    """Co-simulate one run under every policy (``compiled``: on the compiled pair); return its
    per-policy summaries (a missed fault with its :func:`trace` against the fault-free twin
    run).  ``reuse``: the process's instances of the FMUs are reset and reused from run to run
    (:func:`apvsea.run.reused_execution`) instead of extracted and instantiated anew."""
    sc = spec.scenario()
    out = {"index": spec.index, "component": spec.component, "fault_time": spec.fault_time,
           "value": spec.value, "condition": spec.condition, "master": spec.master,
           "duration": sc.stop_time, "policies": {}}
    twin = None
    for name in policies:
        sup = dict(spec.supervisor, policy=POLICIES.index(name))
        result = run(sc, Path(fmu_dir), supervisor=sup, truth=spec.plant, progress=False, compiled=compiled,
                     reuse=reuse)
        summary = summarize(result, sc)
        if spec.component != NONE and summary["detected_at"] is None:
            if twin is None and spec.component not in SENSOR_OF:
                twin = run(replace(sc, component=NONE, fault_time=None), Path(fmu_dir), supervisor=sup,
                           truth=spec.plant, progress=False, compiled=compiled, reuse=reuse)
            rig = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
            summary["trace"] = trace(result, twin, spec.component, spec.fault_time, resolve(rig),
                                     supervisor=sup, value=spec.value)
        out["policies"][name] = summary
    return out


def quanta(plant: dict) -> dict:
    """The resolution of each sensor reading: one encoder count [rad], one potentiometer LSB
    plus its noise bound (``noise_sigmas`` standard deviations) [m]."""
    return {"theta_m": 2 * math.pi / plant["enc_m_cpr"], "theta_o": 2 * math.pi / plant["enc_o_cpr"],
            "x": 2 * plant["pot_range"] / 2 ** plant["pot_bits"] + SUP["noise_sigmas"].default * plant["pot_noise"]}


SENSOR_OF = {"motor_encoder": "theta_m", "link_encoder": "theta_o", "potentiometer": "x"}


def trace(faulty: np.ndarray, twin: np.ndarray | None, component: str, fault_time: float, plant: dict,
          supervisor: dict | None = None, value: float | None = None) -> dict:
    """The fault's physical trace from ``fault_time`` on, in sensor resolutions (:func:`quanta`).

    A failed sensor: the difference between its reading and the true quantity it measures
    in the same run (the motor angle from ``x_true`` and ``theta_o_true``); at most one
    resolution: the sensor still reads the truth, the failure has no trace.  Any other
    fault: the difference between every reading and the fault-free ``twin`` run's (same
    noise); at most one resolution: nothing the fault did reached a sensor.  ``counts`` per
    compared reading, ``first_s`` [s after the onset] when one first exceeded a resolution
    (None: never), ``latent``: it never did; ``band``: per residual its largest ``|r_i| / thr_i``
    after the onset (below 1: a trace, but within what the declared uncertainty allows);
    ``observability`` (:func:`observability`): whether any detector could see the fault, for a
    frozen encoder and an external torque (``value`` [N m]), from ``supervisor``'s settings
    (the defaults where not given)."""
    q = quanta(plant)
    t = faulty["time"]
    if component in SENSOR_OF:
        truth = {"theta_o": faulty["plant.theta_o_true"], "x": faulty["plant.x_true"],
                 "theta_m": (faulty["plant.x_true"] + plant["alpha"] * faulty["plant.theta_o_true"]) / plant["beta"]}
        name = SENSOR_OF[component]
        pairs = {name: (faulty[f"plant.{name}"], truth[name])}
    else:
        n = min(len(faulty), len(twin))
        t = t[:n]
        pairs = {s: (faulty[f"plant.{s}"][:n], twin[f"plant.{s}"][:n]) for s in SENSOR_FIELDS}
    after = t >= fault_time - 1e-9
    counts, first = {}, math.inf
    for s, (a, b) in pairs.items():
        d = np.abs(a - b)[after] / q[s]
        counts[s] = float(np.max(d)) if d.size else 0.0
        beyond = np.flatnonzero(d > 1.0 + 1e-6)
        if beyond.size:
            first = min(first, float(t[after][beyond[0]]) - fault_time)
    latent = all(c <= 1.0 + 1e-6 for c in counts.values())
    post = faulty["time"] >= fault_time - 1e-9
    band = {f"r{i}": float(np.max(np.abs(faulty[f"supervisor.r{i}"][post]) / faulty[f"supervisor.thr{i}"][post]))
            for i in range(1, len(ARRS) + 1)}
    out = {"counts": counts, "first_s": None if latent else first, "latent": latent, "band": band}
    o = observability(faulty, component, fault_time, value, plant, supervisor)
    if o is not None:
        out["observability"] = o
    return out


def observability(rec: np.ndarray, component: str, fault_time: float, value: float | None, plant: dict,
                  supervisor: dict | None = None) -> dict | None:
    """Could any detector have seen the fault of run ``rec``?  The tests of
    :mod:`apvsea.observability` (a frozen encoder: its likelihood ratio through the other
    two sensors; an external torque ``value`` [N m]: the link torque the declared uncertainty
    explains), with the supervisor's declared tolerances (``supervisor`` over the defaults);
    None for a fault they do not model (potentiometer, belt, cable), and for an encoder when
    the potentiometer's errors are not the white Gaussian noise the likelihood ratio assumes
    (``pot_noise`` = 0, or spikes)."""
    sup = {k: v.default for k, v in SUP.items()} | dict(supervisor or {})
    fields = [f for f in OBSERVED if f in (rec.dtype.names or ())]
    declared = {k: v for k, v in sup.items() if k.startswith("delta_") or k in ("tau_h_max", "tau_f_max")}
    key = (component, fault_time, value, repr(sorted(plant.items())), repr(sorted(declared.items())),
           hashlib.sha256(b"".join(np.ascontiguousarray(rec[f]).tobytes() for f in fields)).hexdigest())
    if key not in _observed:
        if len(_observed) >= 16:
            _observed.pop(next(iter(_observed)))
        _observed[key] = _observability(rec, component, fault_time, value, plant, sup)
    return json.loads(_observed[key])


OBSERVED = ("time", "plant.theta_m", "plant.theta_o", "plant.x_true", "plant.theta_o_true", "plant.omega_o_true",
            "plant.tau_h", "plant.tau_ext")
"""The recorded signals the observability tests read (:mod:`apvsea.observability`); of the
supervisor's settings they read the declared tolerances (``delta_*``) and the disturbance
bounds (``tau_h_max``, ``tau_f_max``) only, not the decision policy."""
_observed: dict[tuple, str] = {}
"""The last observability figures by their inputs: the policies of one run often miss a fault
alike, on the same trajectory (no decision, so no different command), and the test is then
computed once (its figures are a function of these inputs only)."""


def _observability(rec, component, fault_time, value, plant, sup) -> str:
    """:func:`observability`'s figures as JSON text."""
    if component in ENCODERS:
        if plant["pot_noise"] <= 0 or (plant["pot_spike_rate"] > 0 and plant["pot_spike_amp"] > 0):
            return "null"
        return json.dumps(obs.encoder_observability(rec, component, fault_time, plant, sup))
    if component == "external_force" and value is not None:
        return json.dumps(obs.force_observability(rec, value, plant, resolve({}), sup))
    return "null"


ENCODERS = tuple(obs.SENSOR_OF)


def miss_class(trace_: dict) -> str:
    """A missed fault's class: ``missed`` (a supervisor miss: where :func:`observability`
    applies, a detector meeting the false-alarm target could have seen it; elsewhere, a
    trace), ``latent`` (not observable, and no reading left one resolution of the truth / the
    twin) or ``unobservable`` (a trace beyond one resolution, but one no detector can tell
    from admissible fault-free behaviour).  The observability test decides over the
    resolution rule where both apply: a frozen reading within one count of the true angle but
    above it is one no healthy encoder (reading the bottom of its count) gives."""
    o = trace_.get("observability")
    if o is not None and o["observable"]:
        return "missed"
    if trace_.get("latent"):
        return "latent"
    return "unobservable" if o is not None else "missed"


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
                 dask_address: str | None = None, progress=None, checkpoint: Checkpoint | None = None,
                 compiled: bool = False) -> list[dict]:
    """Run every spec (local worker processes, or a Dask cluster; ``compiled``: on the compiled
    pair); results in spec order.  Each process reuses its FMU instances from run to run
    (fmi2Reset, :func:`run_one`).

    With ``checkpoint``, runs it holds are not run again and each completed run is added to
    it.  :class:`cosim.Interrupted` after :func:`cosim.request_interrupt` (the runs
    completed until then are in the checkpoint; local workers are stopped)."""
    done = dict(checkpoint.done) if checkpoint else {}
    jobs = [(s, str(fmu_dir), tuple(policies), compiled) for s in specs]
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
        # watched: a SIGINT only sets the flag, which the step loop and this loop check (raised
        # as KeyboardInterrupt it could land inside a pythonfmu FMU's own Python, between the
        # step loops of two runs, and come back as that FMU's fmi2Error)
        with watching_interrupt():
            for k in todo:
                if interrupt_requested():
                    raise Interrupted(math.nan)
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


def _block(results: list[dict], pol: str) -> dict:
    """The rates of ``results`` under policy ``pol``, each proportion with its Clopper-Pearson
    ``_ci95`` and the false alarms per hour with its Poisson ``_ci95``."""
    fault_free_s = 0.0
    false_alarms = faulty = detected = latent = unobservable = missed = correct_iso = correct_ftc = unsafe = 0
    delays = []
    for r in results:
        s = r["policies"][pol]
        t_f = r["fault_time"]
        fault_free_s += r["duration"] if t_f is None else t_f
        false_alarms += s["false_alarms"]
        correct_ftc += s["mode"] == EXPECTED_MODE[r["component"]]
        unsafe += unsafe_reason(r, s) is not None
        if r["component"] == NONE:
            continue
        faulty += 1
        if s["detected_at"] is None:
            missed += 1
            kind = miss_class(s.get("trace", {}))
            latent += kind == "latent"
            unobservable += kind == "unobservable"
            continue
        detected += 1
        delays.append(s["detected_at"] - t_f)
        correct_iso += s["isolated"] == r["component"]
    hours = fault_free_s / 3600.0
    d = np.array(delays) if delays else np.array([math.nan])

    def rate(k, n):
        return k / n if n else math.nan
    out = {"runs": len(results), "faulty": faulty, "detected": detected, "fault_free_hours": hours,
           "false_alarms": false_alarms,
           "false_alarms_per_hour": false_alarms / hours if hours else math.nan,
           "false_alarms_per_hour_ci95": poisson_rate(false_alarms, hours)}
    for key, k, n in (("missed_detection_rate", missed, faulty), ("latent_miss_rate", latent, faulty),
                      ("missed_with_trace_rate", missed - latent, faulty),
                      ("unobservable_miss_rate", unobservable, faulty),
                      ("missed_observable_rate", missed - latent - unobservable, faulty),
                      ("isolation_accuracy", correct_iso, faulty),
                      ("isolation_accuracy_detected", correct_iso, detected),
                      ("correct_ftc_rate", correct_ftc, len(results)), ("unsafe_rate", unsafe, len(results))):
        out[key] = rate(k, n)
        out[key + "_ci95"] = clopper_pearson(k, n)
    out.update(missed=missed, latent_misses=latent, unobservable_misses=unobservable,
               missed_observable=missed - latent - unobservable, unsafe=unsafe, isolated_right=correct_iso,
               delay_median_s=float(np.median(d)), delay_p95_s=float(np.percentile(d, 95)),
               delay_max_s=float(np.max(d)))
    return out


def unsafe_reason(r: dict, s: dict) -> str | None:
    """Why run ``r``'s decision ``s`` is unsafe, or None: a fault that needs the emergency stop
    (table II) handled with ZGC, or a fault-free run stopped."""
    if r["component"] == NONE and s["mode"] == MODES[ESTOP]:
        return f"fault-free run stopped (isolated {s['isolated']})"
    if r["component"] != NONE and STRATEGY[r["component"]] == MODES[ESTOP] and s["mode"] == MODES[ZGC]:
        return f"{r['component']} needs the stop, handled with ZGC (isolated {s['isolated']})"
    return None


def _case(r: dict, s: dict, reason: str) -> dict:
    return {"index": r["index"], "condition": r.get("condition", CONDITIONS[-1]),
            "master": r.get("master", MASTERS[0]), "component": r["component"], "value": r.get("value"),
            "fault_time": r["fault_time"], "detected_at": s["detected_at"], "isolated": s["isolated"],
            "mode": s["mode"], "reason": reason}


def _miss_reason(component: str, t: dict) -> str:
    if not t:
        return "not traced"
    counts = ", ".join(f"{k} {v:.1f}" for k, v in t["counts"].items())
    against = "its true value" if component in SENSOR_OF else "the fault-free twin's"
    o = t.get("observability")
    kind = miss_class(t)
    if t["latent"]:
        if kind == "latent":
            return (f"latent: the readings stay within one resolution of {against} ({counts})"
                    + (f"; {observability_text(o)}" if o else ""))
        return (f"the readings stay within one resolution of {against} ({counts}), not detected; "
                f"{observability_text(o)}")
    band = t.get("band", {})
    peak = max(band, key=band.get) if band else None
    within = (f"; within the residual bands (largest |r|/thr: {peak} {band[peak]:.2f})" if peak and band[peak] < 1
              else f"; {peak} crossed its band ({band[peak]:.2f}) without an alarm" if peak else "")
    head = "unobservable: " if kind == "unobservable" else ""
    return (f"{head}trace from +{1e3 * t['first_s']:.0f} ms (largest difference from {against}: {counts} resolutions)"
            f"{within}, not detected" + (f"; {observability_text(o)}" if o else ""))


def observability_text(o: dict) -> str:
    """One line on a miss's :func:`observability` figure."""
    if "llr" in o:
        through = (f"through the other two sensors the log-likelihood ratio of frozen against tracking "
                   f"reaches {o['llr']:.3g} against the {o['threshold']:.1f} a test of "
                   f"{obs.FALSE_ALARM_TARGET_PER_HOUR:g} false alarms/h needs")
        if o["observable"]:
            return (f"observable: {through} (at +{1e3 * o['crossed_s']:.0f} ms; the true compression up to "
                    f"{o['excess_m'] / o['sigma_m']:.1f} potentiometer sigmas off every tracking explanation)")
        return f"{through}: no detector can tell it from a healthy encoder in this run"
    if o["observable"]:
        return (f"observable: beyond the envelope the declared uncertainty explains ({o['envelope']:.3f} N m at "
                f"this operating point: no admissible parameters explain the run with a disturbance within "
                f"{o['bound']:.2f} N m, {o['needed']:.3f} N m needed)")
    return (f"within the envelope the declared uncertainty explains ({o['envelope']:.3f} N m at this operating "
            f"point: parameters within their tolerances and a disturbance of {o['needed']:.3f} N m <= "
            f"{o['bound']:.2f} N m reproduce the run): no robust detector can tell it from a hand and the mismatch")


def metrics(results: list[dict], policies: tuple[str, ...]) -> dict:
    """Per policy: false alarms per hour of fault-free operation, missed-detection rate (and
    its latent part), detection delay (median, p95, max) [s], isolation confusion matrix,
    isolation accuracy (of all faults and of the detected ones), rate of correct FTC action,
    unsafe decisions; every rate with ``<rate>_ci95``; the same per operating condition, per
    master and per component; and the list of every unsafe, missed and wrongly isolated run
    with its reason."""
    labels = list(CHOICES) + [UNMATCHED_LABEL]
    out = {}
    for pol in policies:
        confusion = {a: {b: 0 for b in labels} for a in CHOICES}
        cases = {"unsafe": [], "latent": [], "unobservable": [], "missed": [], "wrong_isolation": []}
        for r in results:
            s = r["policies"][pol]
            confusion[r["component"]][s["isolated"]] += 1
            why = unsafe_reason(r, s)
            if why:
                cases["unsafe"].append(_case(r, s, why))
            if r["component"] == NONE:
                continue
            if s["detected_at"] is None:
                t = s.get("trace", {})
                cases[miss_class(t)].append(_case(r, s, _miss_reason(r["component"], t)))
            elif s["isolated"] != r["component"]:
                why = f"isolated {s['isolated']}, mode {s['mode']}"
                if s["mode"] == MODES[NORMAL]:
                    why += (f": detected at +{1e3 * (s['detected_at'] - r['fault_time']):.0f} ms, no decision yet"
                            f" when the run ended at +{1e3 * (r['duration'] - r['fault_time']):.0f} ms")
                cases["wrong_isolation"].append(_case(r, s, why))

        def groups(key, names, default):
            present = [n for n in names if any(r.get(key, default) == n for r in results)]
            return {n: _block([r for r in results if r.get(key, default) == n], pol) for n in present}
        block = _block(results, pol)
        per_component = {}
        for c in COMPONENTS:
            b = _block([r for r in results if r["component"] == c], pol)
            per_component[c] = {"runs": b["runs"], "detected": b["detected"], "isolated": b["isolated_right"],
                                "latent_misses": b["latent_misses"],
                                "unobservable_misses": b["unobservable_misses"],
                                "isolation_accuracy_detected": b["isolation_accuracy_detected"],
                                "isolation_accuracy_detected_ci95": b["isolation_accuracy_detected_ci95"],
                                "delay_median_s": b["delay_median_s"], "delay_p95_s": b["delay_p95_s"],
                                "delay_max_s": b["delay_max_s"]}
        out[pol] = dict(block, per_condition=groups("condition", CONDITIONS, CONDITIONS[-1]),
                        per_master=groups("master", MASTERS, MASTERS[0]), per_component=per_component,
                        confusion=confusion, cases=cases)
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
    dv = m[meta["default_policy"]]
    lines += ["", "## Per operating condition (default policy)", "", condition_table(dv), "", cases_text(dv)]
    lines += ["", "![confusion](confusion.png)", "", "![delays](delays.png)", ""]
    write_atomic(paths[2], "\n".join(lines))
    return paths


def _save_figure(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, dpi=100, format="png")
    write_atomic(path, buf.getvalue())


def _pct(v: float, ci: list[float]) -> str:
    return f"{100 * v:.1f} % [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]" if not math.isnan(v) else "-"


def _ms(v: float) -> str:
    return "-" if math.isnan(v) else f"{1e3 * v:.0f}"


def table(m: dict) -> str:
    """The comparison table (markdown) of the policies, each rate with its 95 % interval."""
    rows = ["| policy | false alarms / h [95 % CI] | unsafe | missed (latent, unobservable) | isolation accuracy, detected "
            "[95 % CI] | correct FTC | delay median [ms] | p95 [ms] | max [ms] |",
            "|---|---|---|---|---|---|---|---|---|"]
    for pol, v in m.items():
        fa = v["false_alarms_per_hour_ci95"]
        rows.append(f"| {pol} | {v['false_alarms_per_hour']:.1f} [{fa[0]:.1f}, {fa[1]:.1f}] | {v['unsafe']} | "
                    f"{v['missed']} ({v['latent_misses']}, {v.get('unobservable_misses', 0)}) of {v['faulty']} | "
                    f"{_pct(v['isolation_accuracy_detected'], v['isolation_accuracy_detected_ci95'])} | "
                    f"{100 * v['correct_ftc_rate']:.1f} % | {_ms(v['delay_median_s'])} | {_ms(v['delay_p95_s'])} | "
                    f"{_ms(v['delay_max_s'])} |")
    return "\n".join(rows)


def condition_table(v: dict) -> str:
    """One policy's metrics per operating condition and per master (markdown)."""
    rows = ["| condition | runs | faults | unsafe | false alarms (/h, 95 % CI) | missed (latent, unobservable) | "
            "isolation accuracy, detected [95 % CI] | delay median [ms] | p95 [ms] |",
            "|---|---|---|---|---|---|---|---|---|"]
    groups = list(v["per_condition"].items()) + [(f"master: {k}", b) for k, b in v["per_master"].items()] \
        + [("all", v)]
    for name, b in groups:
        fa = b["false_alarms_per_hour_ci95"]
        rows.append(f"| {name} | {b['runs']} | {b['faulty']} | {b['unsafe']} | {b['false_alarms']} "
                    f"({b['false_alarms_per_hour']:.1f}, [{fa[0]:.1f}, {fa[1]:.1f}]) | "
                    f"{b['missed']} ({b['latent_misses']}, {b.get('unobservable_misses', 0)}) | "
                    f"{_pct(b['isolation_accuracy_detected'], b['isolation_accuracy_detected_ci95'])} | "
                    f"{_ms(b['delay_median_s'])} | {_ms(b['delay_p95_s'])} |")
    return "\n".join(rows)


def cases_text(v: dict) -> str:
    """Every unsafe, latent-missed, missed and wrongly isolated run of one policy (markdown)."""
    lines = []
    for key, title in (("unsafe", "Unsafe decisions"), ("wrong_isolation", "Wrong isolations"),
                       ("missed", "Supervisor misses (a physical trace; where tested, one an ideal detector could see)"),
                       ("unobservable", "Unobservable misses (a physical trace no detector can tell from admissible behaviour)"),
                       ("latent", "Latent misses (no physical trace)")):
        lines += [f"### {title}: {len(v['cases'].get(key, []))}", ""]
        for c in v["cases"].get(key, []):
            when = f"{c['fault_time']:.3f} s" if c["fault_time"] is not None else "-"
            lines.append(f"- run {c['index']} ({c['condition']}, {c['master']}): {c['component']} "
                         f"{c['value']} at {when}: {c['reason']}")
        lines.append("")
    return "\n".join(lines)
