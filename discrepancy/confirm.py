"""Confirm the extended APVSEA model through the plant FMU with our master.

The fitting runs through the FMI-free core (:mod:`discrepancy.apvsea`); here the written
parameter file is loaded into ``APVSEA_Plant.fmu`` (built by :func:`fmus.build.build_plant`
into a temporary folder, once per process), which is co-simulated by
:func:`cosim.simulate_system` as a one-component system, the measured torque command fed to
``plant.tau_m`` before every step.  The FMU can only start at rest (static equilibrium at
``theta_o_start``), so the comparison is model against model on the same input and start:
the FMU from rest at the record's first link angle against the FMI-free core from the same
state (:meth:`plant_model.plant.APVSEAPlant.equilibrium`) with the FMU's own sub-step.  The
true outputs (``*_true``) must agree to rounding; the sensor readings within the sensors'
resolution and noise.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from fmus.build import build_plant
from fmus.build import build_axis
from cosim import System, simulate_system
from plant_model.plant import APVSEAPlant
from plant_model.plant import substeps as plant_substeps
from discrepancy.apvsea import CHANNELS, Model, quanta, simulate

#: Duration of the comparison [s].
CONFIRM_S = 2.0
#: True outputs must agree within this fraction of the channel's noise floor.
TRUE_TOLERANCE = 1e-3
_BUILT: dict[str, Path] = {}


class InputProfile:
    """Manipulator: ``variable = values[k]`` before the step that starts at grid index ``k``."""

    def __init__(self, variable: str, values: np.ndarray):
        self.variable, self.values = variable, np.asarray(values, float)

    def start(self, execution, k, k_end):
        self._execution = execution
        return k

    def commence(self, k, t):
        self._execution.set_value(self.variable, float(self.values[min(k, len(self.values) - 1)]))
        return k + 1


def plant_fmu() -> Path:
    """``APVSEA_Plant.fmu`` built into a temporary folder (once per process)."""
    if "plant" not in _BUILT:
        tmp = tempfile.mkdtemp(prefix="diagnose_fmu_")
        _BUILT["plant"] = build_plant(Path(tmp))
    return _BUILT["plant"]


def confirm_fmu(model: Model, rec, params_file: dict, seconds: float = CONFIRM_S) -> dict:
    """Run ``params_file`` in the plant FMU on the first ``seconds`` of ``rec``'s torque and
    compare with the FMI-free core (module doc); returns the JSON-ready comparison."""
    dt = rec.dt
    n = int(min(len(rec), round(seconds / dt) + 1))
    tau = rec.tau[:n]
    theta0 = float(rec.y["theta_o"][0])
    fmu = plant_fmu()
    system = System(components={"plant": fmu}, parameters={"plant": {**params_file, "theta_o_start": theta0}},
                    step=dt, name="diagnose_confirm")
    names = [f"plant.{c}" for c in CHANNELS] + [f"plant.{c}_true" for c in CHANNELS]
    res = simulate_system(system, stop_time=(n - 1) * dt, algorithm="jacobi",
                          manipulators=[InputProfile("plant.tau_m", tau)], record=names, progress=False)
    res = res[:n]
    plant = APVSEAPlant(model.params, theta0)
    substeps = plant_substeps(model.params, dt)
    core = simulate([model], plant.X[:, None], tau[None, :], dt, substeps)[:, 0, :len(res)]
    undelayed = simulate([model.with_values({"pot_delay": 0.0})], plant.X[:, None], tau[None, :], dt,
                         substeps)[:, 0, :len(res)]
    q = quanta(model.params)
    out = {"fmu": fmu.name, "master": "cosim.simulate_system (one-component system, jacobi)",
           "seconds": (len(res) - 1) * dt, "theta_o_start": theta0, "channels": {}}
    ok = True
    for i, c in enumerate(CHANNELS):
        true_diff = float(np.max(np.abs(res[f"plant.{c}_true"] - undelayed[i])))
        if c == "x":
            bound = 0.5 * q[c] + 6.0 * model.params["pot_noise"]
            reading_diff = float(np.max(np.abs(res[f"plant.{c}"] - core[i])))
        else:
            bound = 0.0
            reading_diff = float(np.max(np.abs(res[f"plant.{c}"] - np.floor(core[i] / q[c]) * q[c])))
        tol = TRUE_TOLERANCE * rec.noise[c]
        agree = true_diff <= tol and reading_diff <= bound + 1e-12 + (q[c] if c != "x" else 0.0)
        ok &= agree
        out["channels"][c] = {"max_abs_diff_true": true_diff, "tolerance_true": tol,
                              "max_abs_diff_reading": reading_diff, "reading_bound": bound + (q[c] if c != "x" else 0.0),
                              "agree": bool(agree)}
    out["confirmed"] = bool(ok)
    return out


#: The axis FMU must reproduce the FMI-free core to this [m] (both run the same update).
AXIS_TOLERANCE = 1e-9


def axis_fmu() -> Path:
    """``APVSEA_Axis.fmu`` built into a temporary folder (once per process)."""
    if "axis" not in _BUILT:
        _BUILT["axis"] = build_axis(Path(tempfile.mkdtemp(prefix="diagnose_axis_fmu_")))
    return _BUILT["axis"]


def confirm_axis_fmu(axis, rec, seconds: float = CONFIRM_S) -> dict:
    """Run the extended ``axis`` in ``APVSEA_Axis.fmu`` with our master on the first
    ``seconds`` of ``rec``'s input, from its first measured position and velocity estimate,
    against :meth:`plant_model.axis.Axis.run` from the same state; JSON-ready comparison."""
    dt = rec.dt
    n = int(min(len(rec), round(seconds / dt) + 1))
    u = rec.u[:n]
    y0, v0 = float(rec.y[0]), float(rec.v[0])
    start = dict(axis.params, y0=y0, v0=v0)
    for name, values in axis.effects.items():
        start[f"{name}_on"] = 1
        start.update({f"{name}_{k}": v for k, v in values.items()})
    fmu = axis_fmu()
    system = System(components={"axis": fmu}, parameters={"axis": start}, step=dt, name="diagnose_axis_confirm")
    res = simulate_system(system, stop_time=(n - 1) * dt, algorithm="jacobi",
                          manipulators=[InputProfile("axis.u", u)], record=["axis.y"], progress=False)[:n]
    core = axis.run(axis.delayed_input(u, dt), dt, y0, v0)[:len(res)]
    diff = float(np.max(np.abs(res["axis.y"] - core)))
    return {"fmu": fmu.name, "master": "cosim.simulate_system (one-component system, jacobi)",
            "seconds": (len(res) - 1) * dt, "y0": y0, "v0": v0, "max_abs_diff_y": diff,
            "tolerance": AXIS_TOLERANCE, "confirmed": bool(diff <= AXIS_TOLERANCE)}
