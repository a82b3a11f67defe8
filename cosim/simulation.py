"""The flat entry point: simulate a system, get a structured array (as ``fmpy.simulate_fmu``)."""
from __future__ import annotations

import contextlib
import dataclasses
from typing import Any, Iterable, Sequence

import numpy as np

from .execution import Execution, Interrupted, SimulationError
from .observer import TimeSeriesObserver
from .progress import ProgressBar
from .manipulator import Event, Scenario, as_scenario
from .system import System, load_system


def simulate_system(system: System | Any, stop_time: float | None = None, step: float | None = None,
                    algorithm: Any = "jacobi", scenario: Scenario | Iterable[Event | tuple] | None = None,
                    record: Sequence[str] | None = None, progress: bool | ProgressBar | None = None,
                    start_time: float | None = None, manipulators: Sequence[Any] = (),
                    execution: Execution | None = None) -> np.ndarray:
    """Co-simulate a system on a fixed communication grid and return the recorded variables.

    Args:
        system: a :class:`~cosim.system.System`, a dict, or a ``.toml`` / ``.ssd`` path.
        stop_time: stop time [s] (default: the system's); the run ends at the first grid
            point at or after it.
        step: communication step [s] (default: the system's).
        algorithm: ``"jacobi"``, ``"gauss-seidel"`` or an algorithm object.
        scenario: timed events ``(time [s], "comp.var", value)`` or a
            :class:`~cosim.manipulator.Scenario`.
        record: ``"comp.var"`` names to record (default: all outputs).
        progress: None or True: a progress bar on stderr if it is a tty and the run lasts
            more than 2 s of wall time; False: none; or a :class:`~cosim.progress.ProgressBar`.
        start_time: start time [s] (default: the system's).
        manipulators: further step hooks (``start``/``commence``, see
            :class:`cosim.execution.StepHook`), e.g. an input profile, applied after ``scenario``.
        execution: run on this :class:`~cosim.execution.Execution` of the same system (e.g.
            one kept for several runs and :meth:`~cosim.execution.Execution.reset` between
            them) instead of a new one; it is left open, and its own algorithm, parameters,
            step and start time apply.

    Returns:
        Structured array, ``time`` [s] first, one field per recorded variable, one row per
        communication point from the start time. If a component asks to terminate, the rows
        until then (with a RuntimeWarning).

    Raises:
        SimulationError: an FMU call failed; ``.result`` holds the rows recorded until then.
        Interrupted: :func:`cosim.request_interrupt` was called; ``.result`` as above.
        RecordLimitError: the run would record more than the observer's memory bound.
    """
    system = load_system(system)
    changes = {k: v for k, v in (("step", step), ("start_time", start_time)) if v is not None}
    if changes:
        system = dataclasses.replace(system, **changes)
    stop_time = system.stop_time if stop_time is None else stop_time
    if stop_time is None:
        raise ValueError("no stop time given and none in the system")
    if progress is None or progress is True:
        progress = ProgressBar()
    elif progress is False:
        progress = None
    observer = TimeSeriesObserver(record)
    with (contextlib.nullcontext(execution) if execution is not None else Execution(system, algorithm)) as execution:
        execution.add_observer(observer)
        scenario = as_scenario(scenario)
        if scenario is not None:
            execution.add_manipulator(scenario)
        for hook in manipulators:
            execution.add_manipulator(hook)
        try:
            execution.simulate_until(stop_time, progress=progress)
        except (SimulationError, Interrupted) as e:
            e.result = observer.result()
            raise
        return observer.result()
