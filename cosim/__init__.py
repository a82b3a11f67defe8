"""Co-simulation master on fmpy: systems, execution, algorithms, observers, scenarios."""
from .algorithm import GaussSeidel, Jacobi, gauss_seidel_order
from .execution import Execution, SimulationError
from .observer import TimeSeriesObserver
from .progress import ProgressBar
from .scenario import Event, Scenario
from .simulation import simulate_system
from .system import System, load_system

__all__ = ["Event", "Execution", "GaussSeidel", "Jacobi", "ProgressBar", "Scenario",
           "SimulationError", "System", "TimeSeriesObserver", "gauss_seidel_order",
           "load_system", "simulate_system"]
