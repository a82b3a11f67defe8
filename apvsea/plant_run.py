"""Run the plant FMU on its own (fmpy's ``simulate_fmu``) on an open-loop test input.

The input holds the link near its start angle with the static motor torque
beta k x_0, adds a 1 Hz sine torque, and fails one component at ``fault_time``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu
from cosim import write_csv

from plant_model.faults import BY_COMPONENT
from plant_model.parameters import resolve

from .figures import subplots


def test_input(stop_time: float, params: dict, fault: str = "none", fault_time: float = 0.0,
               step: float = 1e-3, amplitude: float = 0.01) -> np.ndarray:
    """Structured input array: ``time`` [s], ``tau_m`` [N m] and the fault column."""
    if fault != "none" and fault not in BY_COMPONENT and fault != "external_force":
        raise ValueError(f"fault {fault!r}: expected none, external_force or one of {', '.join(BY_COMPONENT)}")
    resolve(params)            # refuses an unknown or out-of-range parameter by name
    t = np.round(np.arange(0.0, stop_time + step / 2, step), 9)
    names = [("time", "f8"), ("tau_m", "f8")]
    if fault == "external_force":
        names.append(("tau_ext", "f8"))
    elif fault != "none":
        names.append((f"fault_{fault}", "i4"))
    u = np.zeros(len(t), dtype=names)
    u["time"] = t
    u["tau_m"] = amplitude * np.sin(2 * math.pi * t)
    if fault == "external_force":
        u["tau_ext"] = np.where(t >= fault_time, 2.0, 0.0)
    elif fault != "none":
        u[f"fault_{fault}"] = (t >= fault_time).astype(int)
    return u


def run_plant_fmu(fmu: Path, stop_time: float = 4.0, params: dict | None = None, fault: str = "none",
                  fault_time: float = 2.5, step: float = 1e-3, theta_o_start: float = 0.4) -> np.ndarray:
    """Simulate the plant FMU with fmpy and return fmpy's structured result array."""
    if not Path(fmu).exists():
        raise FileNotFoundError(f"{fmu} does not exist: run `apvsea build` first")
    params = dict(params or {})
    p = resolve(params)
    u = test_input(stop_time, params, fault, fault_time, step)
    x0 = p["W"] * p["l_c"] * math.sin(theta_o_start) / (p["alpha"] * p["k"])
    u["tau_m"] += p["beta"] * p["k"] * x0
    start = dict(params, theta_o_start=theta_o_start)
    return simulate_fmu(str(fmu), stop_time=stop_time, step_size=step, output_interval=step,
                        input=u, start_values=start, apply_default_start_values=False)


def write_outputs(result: np.ndarray, out: Path) -> list[Path]:
    """``out/result.csv`` (fmpy.util.write_csv's format) and ``out/plant.png``; return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    csv = out / "result.csv"
    write_csv(str(csv), result)
    t = result["time"]
    fig, ax = subplots(3, (8, 7))
    ax[0].plot(t, result["theta_o_true"], label="theta_o true")
    ax[0].plot(t, result["theta_o"], "--", label="theta_o encoder")
    ax[0].set_ylabel("link angle [rad]")
    ax[1].plot(t, 1e3 * result["x_true"], label="x true")
    ax[1].plot(t, 1e3 * result["x"], "--", label="x potentiometer")
    ax[1].set_ylabel("spring compression [mm]")
    ax[2].plot(t, result["tau_act_true"], label="applied motor torque")
    ax[2].set_ylabel("torque [N m]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", fontsize=8)
    fig.suptitle("APVSEA plant FMU alone (fmpy), open-loop torque input")
    fig.tight_layout()
    png = out / "plant.png"
    fig.savefig(png, dpi=110)
    return [csv, png]
