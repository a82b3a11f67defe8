"""Co-simulation master on fmpy: systems, execution, algorithms, observers, scenarios::

    system = System(components={"plant": "fmus/APVSEA_Plant.fmu", "sup": "fmus/RFDI_Supervisor.fmu"},
                    connections=[("plant.theta_m", "sup.theta_m"), ("sup.tau_m", "plant.tau_m")],
                    parameters={"plant": {"k": 2.5e4}}, step=1e-3)
    result = simulate_system(system, 6.0, algorithm="gauss-seidel",
                             scenario=[(2.3, "plant.fault_motor_encoder", 1)])
    write_csv("result.csv", result)            # = fmpy.util.write_csv, byte for byte, faster

``system.to_ssd(path)`` / ``System.from_ssd(path)`` / ``load_system("x.toml")`` convert the
description; :class:`Execution` is the lower-level, libcosim-like interface.
"""
from .algorithm import GaussSeidel, Jacobi, gauss_seidel_order
from .execution import (Execution, Interrupted, SimulationError, clear_interrupt, interrupt_watched,
                        request_interrupt, watching_interrupt)
from .observer import RecordLimitError, TimeSeriesObserver, write_csv
from .progress import ProgressBar
from .manipulator import Event, Scenario, TimeTable
from .simulation import simulate_system
from .system import System, load_system

__all__ = ["Event", "Execution", "GaussSeidel", "Interrupted", "Jacobi", "ProgressBar", "RecordLimitError",
           "Scenario", "SimulationError", "TimeTable", "clear_interrupt", "interrupt_watched", "request_interrupt", "watching_interrupt", "System", "TimeSeriesObserver", "gauss_seidel_order",
           "load_system", "simulate_system", "write_csv"]
