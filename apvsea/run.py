"""Run a paper scenario on the coupled plant + supervisor FMUs with our master; summarise.

The system is :func:`apvsea.system.apvsea_system` stepped Gauss-Seidel in
:data:`apvsea.system.ORDER` (or Jacobi, ``scenario.algorithm``); the figures are
:mod:`apvsea.figures`.  Time profiles (:func:`profile`) drive the supervisor's ``theta_ref``
(a manipulated reference, ``ref_internal = 0``) and the plant's ``tau_h`` as step hooks.
"""
from __future__ import annotations

import atexit
import json
import math
from pathlib import Path

import numpy as np

from common.names import SENSORS, isolated_label, mode_label
from cosim import Execution, GaussSeidel, Jacobi, Scenario, SimulationError, TimeTable, simulate_system, write_csv

from rfdi_fmu.residuals import ARRS

from .figures import plot
from .scenarios import FaultScenario
from .system import ORDER, apvsea_system


def _envelope(t: float, ramp: float) -> float:
    """Soft start ``3u^2 - 2u^3``, ``u = t/ramp`` clipped to [0, 1] (1 if ``ramp`` = 0)."""
    if ramp <= 0:
        return 1.0
    u = min(max(t / ramp, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


def profile(spec: tuple):
    """A pure function ``f(t)`` of time [s] from a profile spec ``(kind, *parameters)``:

    * ``("hold", v)``: ``v``;
    * ``("sine", offset, amplitude, f, ramp)``: ``offset + A s(t) sin(2 pi f t)`` (``s`` the
      soft-start envelope over ``ramp`` [s], as the supervisor's internal sine);
    * ``("steps", v0, (t1, v1), (t2, v2), ...)``: ``v0``, then ``v_i`` from ``t_i`` [s] on;
    * ``("chirp", offset, amplitude, f0, f1, duration, ramp)``: linear chirp from ``f0`` to
      ``f1`` [Hz] over ``duration`` [s], ``offset + A s(t) sin(2 pi (f0 t + (f1-f0) t^2/(2 T)))``;
    * ``("multisine", (A1, f1, phi1), ...)`` with ``ramp`` first: ``s(t) sum A_i sin(2 pi f_i t + phi_i)``;
    * ``(amplitude, frequency)``: ``A sin(2 pi f t)`` (the paper scenarios' human torque).

    Units are the driven variable's ([rad] for a reference, [N m] for a torque)."""
    if not isinstance(spec[0], str):
        a, f = spec
        return lambda t: a * math.sin(2 * math.pi * f * t)
    kind, *p = spec
    if kind == "hold":
        v = float(p[0])
        return lambda t: v
    if kind == "sine":
        off, a, f, ramp = p
        return lambda t: off + a * _envelope(t, ramp) * math.sin(2 * math.pi * f * t)
    if kind == "steps":
        v0, *steps = p
        times, levels = [s[0] for s in steps], [s[1] for s in steps]

        def steps_at(t):
            v = v0
            for ti, vi in zip(times, levels):
                if t >= ti - 1e-9:
                    v = vi
            return v
        return steps_at
    if kind == "chirp":
        off, a, f0, f1, dur, ramp = p
        return lambda t: off + a * _envelope(t, ramp) * math.sin(2 * math.pi * (f0 * t + (f1 - f0) * t * t / (2 * dur)))
    if kind == "multisine":
        ramp, *terms = p
        return lambda t: _envelope(t, ramp) * sum(a * math.sin(2 * math.pi * f * t + ph) for a, f, ph in terms)
    raise ValueError(f"unknown profile kind {kind!r}")


def _sines(x: np.ndarray) -> np.ndarray:
    """``math.sin`` of every element (the C library's sine, as :func:`profile` calls it:
    numpy's own may differ in the last bit)."""
    return np.fromiter(map(math.sin, x.tolist()), np.float64, len(x))


def _envelopes(t: np.ndarray, ramp: float):
    """:func:`_envelope` of every element of ``t``, the same operations in the same order."""
    if ramp <= 0:
        return 1.0
    u = np.minimum(np.maximum(t / ramp, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


def profile_block(spec: tuple):
    """:func:`profile` over an array of times: ``f(t)`` -> the array of ``profile(spec)(t_i)``,
    bit for bit (the same floating-point operations in the same order, numpy for the
    arithmetic and ``math.sin`` for the sines), at a fraction of the cost of a Python call
    per value."""
    two_pi = 2 * math.pi
    if not isinstance(spec[0], str):
        a, f = spec
        w = two_pi * f
        return lambda t: a * _sines(w * t)
    kind, *p = spec
    if kind == "hold":
        v = float(p[0])
        return lambda t: np.full(len(t), v)
    if kind == "sine":
        off, a, f, ramp = p
        w = two_pi * f
        return lambda t: off + a * _envelopes(t, ramp) * _sines(w * t)
    if kind == "steps":
        v0, *steps = p

        def steps_at(t):
            v = np.full(len(t), float(v0))
            for ti, vi in steps:
                v[t >= ti - 1e-9] = vi
            return v
        return steps_at
    if kind == "chirp":
        off, a, f0, f1, dur, ramp = p
        df, twice = f1 - f0, 2 * dur
        return lambda t: off + a * _envelopes(t, ramp) * _sines(two_pi * (f0 * t + df * t * t / twice))
    if kind == "multisine":
        ramp, *terms = p

        def multisine(t):
            total = 0
            for a, f, ph in terms:
                total = total + a * _sines(two_pi * f * t + ph)
            return _envelopes(t, ramp) * total
        return multisine
    raise ValueError(f"unknown profile kind {kind!r}")


class Profile(TimeTable):
    """Manipulator: ``variable = f(t)`` before every step (``f`` from :func:`profile`), a time
    table (set from the master's C step loop where it has one; its blocks of values from
    :func:`profile_block`)."""

    def __init__(self, variable: str, spec: tuple):
        super().__init__(variable, profile(spec))
        self._block = profile_block(spec)

    def values(self, k: int, n: int) -> np.ndarray:
        t0, h = self._grid
        return self._block(t0 + np.arange(k, k + n) * h)


class UserTorque(TimeTable):
    """Manipulator: ``plant.tau_h`` [N m] from segments ``(start, end, amplitude, frequency)``:
    ``amplitude sin(2 pi f (t - start))`` inside a segment (a constant for ``f = 0``), 0 outside;
    a time table."""

    def __init__(self, segments, variable: str = "plant.tau_h"):
        self.segments = tuple(segments)
        super().__init__(variable, self.value)

    def value(self, t: float) -> float:
        for t0, t1, amp, f in self.segments:
            if t0 <= t < t1:
                return amp * math.sin(2 * math.pi * f * (t - t0)) if f else amp
        return 0.0


def record_names() -> list[str]:
    names = [f"plant.{s}" for s in SENSORS]
    names += ["plant.theta_o_true", "plant.x_true", "plant.tau_act_true", "plant.tau_ext", "plant.tau_h"]
    names += ["plant.omega_o_true", "plant.theta_m_true", "plant.brake", "supervisor.command"]
    names += ["supervisor.tau_m", "supervisor.theta_ref_used", "supervisor.mode", "supervisor.isolated"]
    for i in range(1, len(ARRS) + 1):
        names += [f"supervisor.r{i}", f"supervisor.thr{i}", f"supervisor.alarm{i}", f"supervisor.doubt{i}"]
    return names


def run(scenario: FaultScenario, fmu_dir: Path, stop_time: float | None = None,
        rig: dict | None = None, supervisor: dict | None = None, truth: dict | None = None,
        progress=None, compiled: bool = False, reuse: bool = False) -> np.ndarray:
    """Co-simulate ``scenario`` (parameters as in :func:`apvsea_system`, the scenario's own
    ``truth`` and ``supervisor`` settings first; ``compiled``: the compiled pair); return the
    recorded structured array (fields "comp.var").  ``reuse``: keep the instances for the
    next run of this process on the same FMUs and master, which then starts them again by
    fmi2Reset instead of extracting and instantiating the FMUs (:func:`reused_execution`)."""
    system = apvsea_system(fmu_dir, rig, dict(scenario.supervisor, **(supervisor or {})),
                           dict(scenario.truth, **(truth or {})), compiled=compiled)
    hooks = Scenario(scenario.events(), name=scenario.name)
    stop = scenario.stop_time if stop_time is None else stop_time
    hooks_more = [Profile("plant.tau_h", scenario.human)] if scenario.human else []
    if scenario.user:
        hooks_more.append(UserTorque(scenario.user))
    if scenario.reference:
        hooks_more.append(Profile("supervisor.theta_ref", scenario.reference))
    algorithm = GaussSeidel(list(ORDER)) if scenario.algorithm == "gauss-seidel" else Jacobi()
    execution = reused_execution(system, algorithm) if reuse else None
    return simulate_system(system, stop_time=stop, algorithm=algorithm, scenario=hooks, manipulators=hooks_more,
                           record=record_names(), progress=progress, execution=execution)


_reused: dict[tuple, Execution] = {}


def reused_execution(system, algorithm) -> Execution:
    """This process's execution of ``system``'s FMUs (path, size and modification time) under
    ``algorithm``, reset (:meth:`cosim.Execution.reset`: fmi2Reset, no new extraction or
    instantiation) to ``system``'s parameters; created on first use, closed at exit."""
    key = (tuple((n, str(p), p.stat().st_size, p.stat().st_mtime_ns) for n, p in system.components.items()),
           tuple(system.connections), algorithm.name)
    execution = _reused.get(key)
    if execution is None:
        if not _reused:
            atexit.register(close_reused)
        execution = _reused[key] = Execution(system, algorithm)
    else:
        try:
            execution.reset(system.parameters)
        except SimulationError:          # an instance left by fmi2Fatal: start afresh
            execution.close()
            execution = _reused[key] = Execution(system, algorithm)
    return execution


def close_reused() -> None:
    """Close every execution kept by :func:`reused_execution`."""
    while _reused:
        _reused.popitem()[1].close()


def summarize(result: np.ndarray, scenario: FaultScenario) -> dict:
    """The keys of ``summary.json``: what was detected, isolated and done, and when."""
    t = result["time"]
    alarms = np.zeros(len(t), dtype=bool)
    for i in range(1, len(ARRS) + 1):
        alarms |= result[f"supervisor.alarm{i}"] != 0
    mode = result["supervisor.mode"]
    t_f = scenario.fault_time if scenario.component != "none" else math.inf
    before = alarms & (t < t_f)
    onsets = np.flatnonzero(before & ~np.concatenate(([False], before[:-1])))
    after = np.flatnonzero(alarms & (t >= t_f))
    switched = np.flatnonzero(mode != 0)
    return {
        "scenario": scenario.name,
        "fault": scenario.component,
        "fault_time": scenario.fault_time,
        "detected_at": float(t[after[0]]) if len(after) else None,
        "isolated": isolated_label(int(result["supervisor.isolated"][-1])),
        "mode": mode_label(int(mode[-1])),
        "mode_switch_at": float(t[switched[0]]) if len(switched) else None,
        "false_alarms": int(len(onsets)),
    } | (hold_summary(result, scenario) if scenario.released_at is not None else {})


HOLD_WINDOW = 1.0
"""[s] figure 15: the hold drift is measured over the last second of the run."""


def hold_summary(result: np.ndarray, scenario: FaultScenario) -> dict:
    """``released_at`` [s] and ``hold_drift_rad``: theta_o (true) at the end less theta_o one
    second before [rad], the window after the release."""
    t, th = result["time"], result["plant.theta_o_true"]
    start = max(scenario.released_at, t[-1] - HOLD_WINDOW)
    k = int(np.searchsorted(t, start))
    return {"released_at": scenario.released_at, "hold_drift_rad": float(th[-1] - th[k])}


def write(result: np.ndarray, scenario: FaultScenario, out: Path, figures: bool = True) -> tuple[dict, list[Path]]:
    """``out/result.csv``, ``out/summary.json`` and (``figures``) the figures; return (summary, paths)."""
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(result, scenario)
    write_csv(str(out / "result.csv"), result)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    paths = [out / "result.csv", out / "summary.json"]
    return summary, paths + (plot(result, scenario, out) if figures else [])
