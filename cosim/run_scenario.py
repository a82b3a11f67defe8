"""Run a fault scenario on the coupled plant + supervisor FMUs with our master; summarise; plot.

The system (:func:`fmus.system.coupled_system`): plant sensor outputs ``theta_m``,
``theta_o``, ``x`` feed the supervisor, the supervisor's ``tau_m`` drives the plant.
Gauss-Seidel with the supervisor first (:data:`fmus.system.ORDER`): the torque computed from
the samples at ``t_k`` acts over ``[t_k, t_k+1]``, as on a real 1 kHz controller with
negligible computing time.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from plant_model.faults import COMPONENTS

from .algorithm import GaussSeidel
from .fault_scenarios import FaultScenario
from .scenario import Scenario
from .simulation import simulate_system
from .system import System

MODES = ("normal", "zgc", "estop")
N_ARR = 4
SENSORS = ("theta_m", "theta_o", "x")


def isolated_name(code: int) -> str:
    """Component name of the supervisor's ``isolated`` output (0 none, -1 unknown pattern)."""
    if code == 0:
        return "none"
    if 1 <= code <= len(COMPONENTS):
        return COMPONENTS[code - 1]
    return "unknown"


def apvsea_system(fmu_dir: Path, rig: dict | None = None, supervisor: dict | None = None,
                  truth: dict | None = None, step: float = 1e-3) -> System:
    """The coupled system (:func:`fmus.system.coupled_system`) of ``fmu_dir/APVSEA_Plant.fmu``
    and ``fmu_dir/RFDI_Supervisor.fmu``, the supervisor following its internal sine
    reference.  ``rig`` parameters configure the plant and, where it has the same name, the
    supervisor's model (one rig file for both); ``truth`` overrides the plant only (a plant
    off its model); ``supervisor`` parameters go to the supervisor only."""
    from fmus.system import DEFAULTS, coupled_system
    from rfdi_fmu.settings import BY_NAME as SUPERVISOR_PARAMETERS
    fmu_dir = Path(fmu_dir)
    for name in ("APVSEA_Plant.fmu", "RFDI_Supervisor.fmu"):
        if not (fmu_dir / name).exists():
            raise FileNotFoundError(f"{fmu_dir / name} does not exist: run `apvsea build` first")
    rig = dict(rig or {})
    plant = dict(rig, **(truth or {}))
    shared = {k: v for k, v in rig.items() if k in SUPERVISOR_PARAMETERS}
    sup = dict(DEFAULTS["supervisor"], **shared, **(supervisor or {}))
    return coupled_system(fmu_dir / "APVSEA_Plant.fmu", fmu_dir / "RFDI_Supervisor.fmu", step=step,
                          parameters={"plant": plant, "supervisor": sup})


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
    for i in range(1, N_ARR + 1):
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
    from fmus.system import ORDER
    return simulate_system(system, stop_time=stop, algorithm=GaussSeidel(list(ORDER)),
                           scenario=hooks, manipulators=human, record=record_names(), progress=progress)


def summarize(result: np.ndarray, scenario: FaultScenario) -> dict:
    """The keys of ``summary.json``: what was detected, isolated and done, and when."""
    t = result["time"]
    alarms = np.zeros(len(t), dtype=bool)
    for i in range(1, N_ARR + 1):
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
        "isolated": isolated_name(int(result["supervisor.isolated"][-1])),
        "mode": MODES[int(mode[-1])] if 0 <= int(mode[-1]) < len(MODES) else str(int(mode[-1])),
        "mode_switch_at": float(t[switched[0]]) if len(switched) else None,
        "false_alarms": int(len(onsets)),
    }


def plot(result: np.ndarray, scenario: FaultScenario, out: Path) -> list[Path]:
    """The paper's kind of figures: residuals with thresholds; alarms and doubt indices;
    mode, isolated component and torque."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = result["time"]
    paths = []
    tf = scenario.fault_time

    def mark(ax):
        if tf is not None:
            ax.axvline(tf, color="k", ls=":", lw=1)

    fig, axes = plt.subplots(N_ARR, 1, sharex=True, figsize=(9, 8))
    for i, ax in enumerate(axes, start=1):
        r, a = result[f"supervisor.r{i}"], result[f"supervisor.thr{i}"]
        ax.plot(t, r, lw=0.8, label=f"r{i}")
        ax.plot(t, a, "g", lw=0.8, label="threshold")
        ax.plot(t, -a, "r", lw=0.8)
        finite = np.isfinite(a) & (t < (tf if tf is not None else t[-1]))
        if finite.any():
            lim = 3 * max(np.abs(a[finite]).max(), 1e-12)
            ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"ARR{i}")
        mark(ax)
        ax.legend(loc="upper left", fontsize=7)
    paths.append(_finish(fig, axes, f"{scenario.name}: residuals and adaptive thresholds ({scenario.paper})",
                         out / "residuals.png"))

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
    for i in range(1, N_ARR + 1):
        axes[0].step(t, result[f"supervisor.alarm{i}"] + 1.2 * (i - 1), where="post", label=f"A{i}")
        axes[1].plot(t, result[f"supervisor.doubt{i}"], lw=0.8, label=f"D{i}")
    axes[0].set_ylabel("alarm index (offset)")
    axes[0].legend(loc="upper left", fontsize=7, ncol=4)
    axes[1].set_ylabel("doubt index")
    axes[1].legend(loc="upper left", fontsize=7, ncol=4)
    axes[2].step(t, result["supervisor.mode"], where="post", label="mode (0 normal, 1 zgc, 2 estop)")
    axes[2].step(t, result["supervisor.isolated"], where="post", label="isolated (1..6)")
    axes[2].legend(loc="upper left", fontsize=7)
    for ax in axes:
        mark(ax)
    paths.append(_finish(fig, axes, f"{scenario.name}: alarm indices, doubt indices, supervision", out / "alarms.png"))

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 5.5))
    axes[0].plot(t, result["supervisor.theta_ref_used"], "k--", lw=0.8, label="theta_ref")
    axes[0].plot(t, result["plant.theta_o_true"], lw=1, label="theta_o (true)")
    axes[0].plot(t, result["plant.theta_o"], lw=0.8, alpha=0.7, label="theta_o (encoder)")
    axes[0].set_ylabel("link angle [rad]")
    axes[0].legend(loc="upper left", fontsize=7)
    axes[1].plot(t, result["supervisor.tau_m"], lw=0.8, label="torque command")
    axes[1].plot(t, result["plant.tau_act_true"], lw=0.8, label="applied torque")
    axes[1].set_ylabel("motor torque [N m]")
    axes[1].legend(loc="upper left", fontsize=7)
    for ax in axes:
        mark(ax)
    paths.append(_finish(fig, axes, f"{scenario.name}: tracking and fault-tolerant control", out / "control.png"))
    return paths


def _finish(fig, axes, title: str, path: Path) -> Path:
    """Time axis label, title, save as PNG, close; return the path."""
    import matplotlib.pyplot as plt
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write(result: np.ndarray, scenario: FaultScenario, out: Path) -> tuple[dict, list[Path]]:
    """``out/result.csv``, ``out/summary.json`` and the figures; return (summary, paths)."""
    from fmpy.util import write_csv
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(result, scenario)
    write_csv(str(out / "result.csv"), result)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary, [out / "result.csv", out / "summary.json", *plot(result, scenario, out)]
