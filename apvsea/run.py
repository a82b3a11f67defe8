"""Run a paper scenario on the coupled plant + supervisor FMUs with our master; summarise.

The system is :func:`apvsea.system.apvsea_system` stepped Gauss-Seidel in
:data:`apvsea.system.ORDER`; the figures are :mod:`apvsea.figures`.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from fmpy.util import write_csv

from common.names import SENSORS, isolated_label, mode_label
from cosim import GaussSeidel, Scenario, simulate_system
from rfdi_fmu.residuals import ARRS

from .figures import plot
from .scenarios import FaultScenario
from .system import ORDER, apvsea_system


class HumanTorque:
    """Manipulator: ``plant.tau_h = amplitude sin(2 pi f t)`` [N m] before every step."""

    def __init__(self, amplitude: float, frequency: float, variable: str = "plant.tau_h"):
        self.amplitude, self.frequency, self.variable = amplitude, frequency, variable

    def start(self, execution, k, k_end):
        self._execution = execution
        return k

    def commence(self, k, t):
        self._execution.set_value(self.variable, self.amplitude * math.sin(2 * math.pi * self.frequency * t))
        return k + 1


def record_names() -> list[str]:
    names = [f"plant.{s}" for s in SENSORS]
    names += ["plant.theta_o_true", "plant.x_true", "plant.tau_act_true", "plant.tau_ext", "plant.tau_h"]
    names += ["supervisor.tau_m", "supervisor.theta_ref_used", "supervisor.mode", "supervisor.isolated"]
    for i in range(1, len(ARRS) + 1):
        names += [f"supervisor.r{i}", f"supervisor.thr{i}", f"supervisor.alarm{i}", f"supervisor.doubt{i}"]
    return names


def run(scenario: FaultScenario, fmu_dir: Path, stop_time: float | None = None,
        rig: dict | None = None, supervisor: dict | None = None, truth: dict | None = None,
        progress=None) -> np.ndarray:
    """Co-simulate ``scenario`` (parameters as in :func:`apvsea_system`, the scenario's own
    ``truth`` and ``supervisor`` settings first); return the recorded structured array
    (fields "comp.var")."""
    system = apvsea_system(fmu_dir, rig, dict(scenario.supervisor, **(supervisor or {})),
                           dict(scenario.truth, **(truth or {})))
    hooks = Scenario(scenario.events(), name=scenario.name)
    stop = scenario.stop_time if stop_time is None else stop_time
    human = [HumanTorque(*scenario.human)] if scenario.human else []
    return simulate_system(system, stop_time=stop, algorithm=GaussSeidel(list(ORDER)),
                           scenario=hooks, manipulators=human, record=record_names(), progress=progress)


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
    }


def write(result: np.ndarray, scenario: FaultScenario, out: Path) -> tuple[dict, list[Path]]:
    """``out/result.csv``, ``out/summary.json`` and the figures; return (summary, paths)."""
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(result, scenario)
    write_csv(str(out / "result.csv"), result)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary, [out / "result.csv", out / "summary.json", *plot(result, scenario, out)]
