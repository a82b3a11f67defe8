"""Run a :class:`~cosim.system.System` in libcosim (Open Simulation Platform, via libcosimpy):
another master to cross-check ours against.

libcosim's fixed-step algorithm is Jacobi: every slave takes its inputs from the outputs at
``t_k``, then all step (our ``algorithm="jacobi"``).  Parameters are set as libcosim initial
values, connections as libcosim connections.  Scenario events go through an override
manipulator, set between calls to ``execution.step`` at the grid point the event falls on
(the rule of :mod:`cosim.manipulator`: the first grid point not earlier than the event time), so
they act from the step starting there; an override holds until the next event on the same
variable.  A buffered time-series observer records the chosen variables at every step, the
initial values included; the result is a structured array of the layout of
:func:`cosim.simulate_system`.
"""
from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from .execution import grid_index
from .manipulator import Event, Scenario
from .system import convert_value, load_system, split_name

_NS = 1_000_000_000
_RESULT = {"Real": np.float64, "Integer": np.int32, "Boolean": np.bool_}


def _ns(t: float) -> int:
    """Time [s] -> libcosim's integer nanoseconds."""
    return int(round(t * _NS))


def simulate_libcosim(system, stop_time: float | None = None, step: float | None = None,
                      scenario: Scenario | Iterable[Event | tuple] | None = None,
                      record: Sequence[str] | None = None, log_level: str = "WARNING") -> np.ndarray:
    """Co-simulate ``system`` in libcosim on a fixed grid and return the recorded variables.

    Args:
        system: a :class:`~cosim.system.System`, dict, ``.toml`` or ``.ssd`` path.
        stop_time: stop time [s] (default: the system's); the run ends at the first grid
            point at or after it.
        step: communication step [s] (default: the system's).
        scenario: timed events ``(time [s], "comp.var", value)`` on unconnected inputs or
            tunable parameters.
        record: ``"comp.var"`` names to record (Real, Integer, Boolean; default: every output).
        log_level: libcosim's console log level (``"TRACE"`` ... ``"ERROR"``, ``"OFF"``).

    Returns:
        Structured array, ``time`` [s] first, one row per communication point from the start.

    Raises:
        RuntimeError: libcosim refused a call or failed a step (with its last error message).
    """
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    system = load_system(system)
    h = system.step if step is None else float(step)
    stop_time = system.stop_time if stop_time is None else stop_time
    if stop_time is None:
        raise ValueError("no stop time given and none in the system")
    t0 = system.start_time
    if t0 != 0.0:
        raise ValueError("libcosim runs start at t = 0 here")
    n_steps = grid_index(stop_time, t0, h)
    log_output_level(getattr(CosimLogLevel, log_level))

    def check(ok, what):
        if not ok:
            raise RuntimeError(f"libcosim: {what} failed (libcosim logs the reason on the console)")

    execution = CosimExecution.from_step_size(_ns(h))
    index, variables = {}, {}
    slaves = []   # CosimLocalSlave objects must outlive the execution's use of them
    for name, path in system.components.items():
        slave = CosimLocalSlave(fmu_path=str(path.resolve()), instance_name=name)
        slaves.append(slave)
        i = execution.add_local_slave(slave)
        check(i >= 0, f"adding {name} ({path})")
        index[name] = i
        variables[name] = {v.name.decode(): v for v in execution.slave_variables(i)}
    types = {CosimVariableType.REAL.value: "Real", CosimVariableType.INTEGER.value: "Integer",
             CosimVariableType.BOOLEAN.value: "Boolean", CosimVariableType.STRING.value: "String"}

    def lookup(full: str):
        component, var = split_name(full)
        if component not in variables or var not in variables[component]:
            raise ValueError(f"no variable {full!r} in the system")
        v = variables[component][var]
        return index[component], v.reference, types[v.type]

    for component, values in system.parameters.items():
        for var, value in values.items():
            i, ref, t = lookup(f"{component}.{var}")
            setter = {"Real": execution.real_initial_value, "Integer": execution.integer_initial_value,
                      "Boolean": execution.boolean_initial_value, "String": execution.string_initial_value}[t]
            check(setter(i, ref, convert_value(value, t)), f"initial value of {component}.{var}")
    for source, target in system.connections:
        (i, a, ta), (j, b, tb) = lookup(source), lookup(target)
        if ta != tb:
            raise ValueError(f"connection {source} -> {target}: types {ta} -> {tb}")
        connect = {"Real": execution.connect_real_variables, "Integer": _integer_connector(execution),
                   "Boolean": execution.connect_boolean_variables}[ta]
        check(connect(i, a, j, b) == 0, f"connection {source} -> {target}")

    if record is None:
        record = [f"{c}.{n}" for c in system.components for n, v in variables[c].items()
                  if v.causality == CosimVariableCausality.OUTPUT.value and types[v.type] != "String"]
    observer = CosimObserver.create_time_series(buffer_size=n_steps + 2)
    check(execution.add_observer(observer), "adding the observer")
    plan = []
    for name in record:
        i, ref, t = lookup(name)
        if t not in ("Real", "Integer"):
            raise ValueError(f"{name}: libcosim's time series records Real and Integer, not {t}")
        check(observer.start_time_series(i, ref, getattr(CosimVariableType, t.upper())), f"observing {name}")
        plan.append((name, i, ref, t))

    manipulator = CosimManipulator.create_override()
    check(execution.add_manipulator(manipulator), "adding the manipulator")
    events = sorted((e if isinstance(e, Event) else Event(*e) for e in
                     (scenario.events if isinstance(scenario, Scenario) else scenario or [])),
                    key=lambda e: e.time)
    due = [(grid_index(e.time, t0, h), e) for e in events]
    setters = {"Real": manipulator.slave_real_values, "Integer": manipulator.slave_integer_values,
               "Boolean": manipulator.slave_boolean_values}

    k = 0
    for k_event, event in due + [(n_steps, None)]:
        k_event = max(k_event, 0)
        if k_event >= n_steps and event is not None:
            continue
        if k_event > k:
            check(execution.step(k_event - k), f"stepping from t = {k * h:.9g} s")
            k = k_event
        if event is not None:
            i, ref, t = lookup(event.variable)
            check(setters[t](i, [ref], [convert_value(event.value, t)]), f"event {event}")
    if k < n_steps:
        check(execution.step(n_steps - k), f"stepping from t = {k * h:.9g} s")

    n = n_steps + 1
    out = np.zeros(n, dtype=[("time", np.float64)] + [(name, _RESULT[t]) for name, *_, t in plan])
    for column, (name, i, ref, t) in enumerate(plan):
        times, steps, values = _samples(observer, i, ref, t, n)
        if len(values) != n:
            raise RuntimeError(f"libcosim: {len(values)} samples of {name}, expected {n}")
        out[name] = values
        if column == 0:
            out["time"] = np.asarray(times, dtype=np.float64) / _NS
            if not np.array_equal(np.asarray(steps), np.arange(n)):
                raise RuntimeError("libcosim's samples are not one per step from step 0")
    del execution, slaves
    return out


def _samples(observer, index: int, ref: int, type_name: str, n: int) -> tuple[list, list, list]:
    """The ``n`` samples from step 0 of one variable of a time-series observer, as
    ``(times [ns], steps, values)``.

    libcosimpy 0.0.6's ``time_series_*_samples`` trims its result by the number of zero step
    numbers, so the sample of step 0 costs the last one: the first call gets steps
    0..n-2, a second call from step n-1 the last (measured; public API only)."""
    read = observer.time_series_real_samples if type_name == "Real" else observer.time_series_integer_samples
    times, steps, values = read(index, ref, 0, n)
    if n > 1 and len(values) == n - 1:
        t_last, s_last, v_last = read(index, ref, n - 1, 1)
        times, steps, values = [*times, *t_last], [*steps, *s_last], [*values, *v_last]
    return list(times), list(steps), list(values)


def _integer_connector(execution):
    """``connect_integer_variables`` of a libcosimpy execution.  libcosimpy 0.0.6's own method
    calls ``self.__connect_integer_variables`` while the C function is stored as
    ``__connect_int_variables`` (AttributeError on every Integer connection, measured): then
    the stored C wrapper is called with the execution's pointer, as the method would."""
    if hasattr(execution, "_CosimExecution__connect_integer_variables"):    # a fixed libcosimpy
        return execution.connect_integer_variables
    wrapped = getattr(execution, "_CosimExecution__connect_int_variables")
    pointer = getattr(execution, "_CosimExecution__ptr")
    return lambda i, a, j, b: wrapped(pointer, i, a, j, b)
