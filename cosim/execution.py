"""The execution: owns the FMU slaves of a system, initialises them and runs the step loop.

In the manner of libcosim, an :class:`Execution` owns the slaves (fmpy's low-level
:class:`fmpy.fmi2.FMU2Slave`), an algorithm (:mod:`cosim.algorithm`) steps them, observers
(:mod:`cosim.observer`) record after every step, and manipulators (:mod:`cosim.scenario`)
change variables before a step. The loop itself knows nothing about what manipulators do.

Communication grid: ``t_k = t0 + k h`` with ``h`` the system's communication step [s]. A time
``t`` maps to grid index ``k = ceil((t - t0) / h - 1e-9)``: the first communication point not
earlier than ``t`` (up to a rounding tolerance of 1e-9 steps). Stop times and scenario events
use this rule, so a run to ``stop_time`` ends at the first grid point at or after it.

Hot path: every slave keeps, per FMI type (Real, Integer, Boolean), one value-reference array
for its outputs and one for its connected inputs. All outputs of one type live in one numpy
array shared by all slaves (``Execution.outputs[type]``); a slave's inputs are gathered from it
with one ``numpy.take`` and passed with one ``fmi2Set*`` call, its outputs are written into it
by one ``fmi2Get*`` call. Those calls go straight to the FMU's ctypes functions with
pre-built pointers; the status is checked here.

Logging: each instance keeps its most recent log messages. fmpy formats an FMU's variadic
log message in a native proxy that forwards to one process-wide Python logger (the last one
registered with ``fmpy.logging.addLoggerProxy``), so a single module-level logger here routes
the messages by the ``componentEnvironment`` pointer, a distinct number per instance. The
instances are created with ``loggingOn=True``: measured, pythonfmu 0.7 passes none of its
``log()`` messages to the logger otherwise.
"""
from __future__ import annotations

import collections
import itertools
import math
import shutil
import sys
import warnings
from ctypes import POINTER, byref, c_double, c_int, c_uint, c_void_p
from typing import Any, Protocol

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Terminated)
from fmpy.logging import addLoggerProxy

from .algorithm import make_algorithm
from .system import System, Value, convert_value, load_system, split_name

#: FMI types exchanged through connections and recorded, with their numpy and ctypes types.
TYPES = ("Real", "Integer", "Boolean")
DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32}
_CTYPES = {"Real": c_double, "Integer": c_int, "Boolean": c_int}
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_WARNING, _DISCARD, _FATAL = 1, 2, 4
#: "No further wake-up" for step hooks.
NEVER = sys.maxsize
#: Rounding tolerance of the grid rule, in steps.
GRID_TOLERANCE = 1e-9


_logs: dict[int, collections.deque] = {}
_environments = itertools.count(1)
#: Slaves left after fmi2Fatal (no FMI call allowed, not even freeInstance): kept alive so
#: the callbacks the FMU points to stay valid.
_abandoned: list = []


def _route_log(env, instance, status, category, message):
    """Process-wide FMU logger: append the message to its instance's log."""
    log = _logs.get(env)
    if log is not None:
        log.append((STATUS[status] if 0 <= status < len(STATUS) else str(status),
                    category.decode("utf-8", "replace") if category else None,
                    message.decode("utf-8", "replace") if message else ""))


_LOGGER = fmi2CallbackLoggerTYPE(_route_log)


class SimulationError(RuntimeError):
    """An FMU call returned Discard, Error or Fatal: the run stopped.

    Attributes:
        component: component name.
        function: FMI function that failed.
        status: its FMI status code (2 Discard, 3 Error, 4 Fatal).
        time: start of the communication step being computed [s].
        log: the component's recent log messages, ``(status label, category, message)``.
        result: results recorded until the failure (structured array), set by
            :func:`cosim.simulate_system`; None otherwise.
    """

    def __init__(self, component: str, function: str, status: int, log: list, time: float | None = None):
        super().__init__(component, function, status)
        self.component = component
        self.function = function
        self.status = status
        self.log = log
        self.time = time
        self.result = None

    def __str__(self):
        label = STATUS[self.status] if 0 <= self.status < len(STATUS) else str(self.status)
        when = f" at t = {self.time:.9g} s" if self.time is not None else ""
        lines = [f"{self.component}: {self.function} returned {label}{when}"]
        lines += [f"  [{s}] {c or ''}: {m}" for s, c, m in self.log[-10:]]
        return "\n".join(lines)


class _TerminateRequest(Exception):
    """A slave's doStep returned Discard with fmi2Terminated true: it asks to end the run."""

    def __init__(self, component: str):
        super().__init__(component)
        self.component = component


class StepHook(Protocol):
    """What the execution calls before steps (manipulators, progress reporters).

    ``start`` is called when a run begins at grid index ``k`` and will end at ``k_end``;
    ``commence`` before the step starting at grid index ``k`` (time ``t`` [s]). Both return
    the grid index before which the hook wants to be called next (:data:`NEVER` for never).
    """

    def start(self, execution: Execution, k: int, k_end: int) -> int: ...

    def commence(self, k: int, t: float) -> int: ...


class Slave:
    """One FMU instance: its model description, value references and hot-path calls."""

    def __init__(self, name: str, unzipdir: str, model_description, log_size: int):
        self.name = name
        self.model_description = model_description
        self.variables = {v.name: v for v in model_description.modelVariables}
        self.log = collections.deque(maxlen=log_size)
        self.fmu = FMU2Slave(guid=model_description.guid, unzipDirectory=unzipdir,
                             modelIdentifier=model_description.coSimulation.modelIdentifier,
                             instanceName=name)
        self._environment = next(_environments)
        _logs[self._environment] = self.log
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _LOGGER
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks.componentEnvironment = self._environment
        addLoggerProxy(byref(self.callbacks))
        try:
            self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        except Exception as e:
            _logs.pop(self._environment, None)
            raise SimulationError(name, "fmi2Instantiate", 3, list(self.log)) from e
        self.state = "instantiated"
        self._c = c_void_p(self.fmu.component)
        self._do_step = self.fmu.dll.fmi2DoStep
        self._get_ops: list[tuple] = []
        self._set_ops: list[tuple] = []
        self.outputs = {t: [v.name for v in model_description.modelVariables
                            if v.causality == "output" and v.type == t] for t in TYPES}

    def fail(self, function: str, status: int):
        """Raise :class:`SimulationError` for a failed call and mark the instance's state."""
        if self.state != "fatal":
            self.state = "fatal" if status >= _FATAL else "error"
        raise SimulationError(self.name, function, status, list(self.log))

    def call(self, method: str, *args):
        """Call an fmpy FMU2Slave method (outside the hot path), mapping failures."""
        try:
            return getattr(self.fmu, method)(*args)
        except FMICallException as e:
            self.fail(e.function, e.status)

    def bind(self, outputs: dict[str, np.ndarray], offsets: dict[str, int],
             inputs: dict[str, list[tuple[str, int]]]):
        """Pre-build the hot-path calls.

        ``outputs[type]`` is the shared output array, this slave's outputs of that type start
        at ``offsets[type]``; ``inputs[type]`` lists ``(input name, index in outputs[type])``
        for this slave's connected inputs.
        """
        dll = self.fmu.dll
        for t in TYPES:
            names = self.outputs[t]
            if names:
                vrs = (c_uint * len(names))(*(self.variables[n].valueReference for n in names))
                view = outputs[t][offsets[t]:offsets[t] + len(names)]
                # the view rides along to keep the memory behind its pointer alive
                self._get_ops.append((getattr(dll, f"fmi2Get{t}"), vrs, len(names),
                                      view.ctypes.data_as(POINTER(_CTYPES[t])), f"fmi2Get{t}", view))
            connected = inputs.get(t, [])
            if connected:
                vrs = (c_uint * len(connected))(*(self.variables[n].valueReference for n, _ in connected))
                buffer = np.zeros(len(connected), DTYPES[t])
                index = np.array([i for _, i in connected], dtype=np.intp)
                self._set_ops.append((outputs[t].take, index, buffer, getattr(dll, f"fmi2Set{t}"), vrs,
                                      len(connected), buffer.ctypes.data_as(POINTER(_CTYPES[t])),
                                      f"fmi2Set{t}"))

    def set_inputs(self):
        """Connected inputs <- shared outputs: ``u_i = y_src(i)``, one set call per type."""
        c = self._c
        for take, index, buffer, fn, vrs, n, ptr, fname in self._set_ops:
            take(index, out=buffer, mode="clip")
            status = fn(c, vrs, n, ptr)
            if status > _WARNING:
                self.fail(fname, status)

    def get_outputs(self):
        """Shared outputs <- this slave's outputs, one get call per type."""
        c = self._c
        for fn, vrs, n, ptr, fname, _ in self._get_ops:
            status = fn(c, vrs, n, ptr)
            if status > _WARNING:
                self.fail(fname, status)

    def do_step(self, t: float, h: float):
        """Advance the slave from ``t`` to ``t + h`` [s]."""
        status = self._do_step(self._c, t, h, 1)
        if status > _WARNING:
            if status == _DISCARD and self.fmu.getBooleanStatus(fmi2Terminated):
                raise _TerminateRequest(self.name)
            self.fail("fmi2DoStep", status)

    def reader(self, type_name: str, names: list[str]):
        """A function returning the current values of ``names`` (one type) as a numpy array
        it reuses; for recording variables that are not outputs."""
        vrs = (c_uint * len(names))(*(self.variables[n].valueReference for n in names))
        buffer = np.zeros(len(names), DTYPES[type_name])
        ptr = buffer.ctypes.data_as(POINTER(_CTYPES[type_name]))
        fn, fname, c, n = getattr(self.fmu.dll, f"fmi2Get{type_name}"), f"fmi2Get{type_name}", self._c, len(names)

        def read():
            status = fn(c, vrs, n, ptr)
            if status > _WARNING:
                self.fail(fname, status)
            return buffer

        return read

    def set_values(self, values: dict[str, Value]):
        """Set variables by name (outside the hot path), one call per type."""
        by_type: dict[str, tuple[list, list]] = {}
        for name, value in values.items():
            v = self.variables[name]
            vrs, vals = by_type.setdefault(v.type, ([], []))
            vrs.append(v.valueReference)
            vals.append(convert_value(value, v.type))
        for t, (vrs, vals) in by_type.items():
            self.call(f"set{'Integer' if t == 'Enumeration' else t}", vrs, vals)

    def get_value(self, name: str) -> Value:
        """Current value of one variable (outside the hot path)."""
        v = self.variables[name]
        value = self.call(f"get{'Integer' if v.type == 'Enumeration' else v.type}", [v.valueReference])[0]
        return bool(value) if v.type == "Boolean" else value

    def close(self, terminate: bool):
        """Terminate (if asked and healthy) and free the instance; after Fatal no FMI call is
        allowed, so the instance is then left as it is."""
        if self.state == "fatal":
            if self not in _abandoned:
                _abandoned.append(self)
            return
        _logs.pop(self._environment, None)
        try:
            if terminate and self.state == "initialized":
                self.fmu.terminate()
        except FMICallException:
            pass
        finally:
            self.fmu.freeInstance()
            self.state = "freed"


class Execution:
    """Slaves of a :class:`~cosim.system.System` on a fixed communication grid.

    Use as a context manager (or call :meth:`close`)::

        with Execution(system, algorithm="gauss-seidel") as ex:
            ex.add_observer(observer)
            ex.simulate_until(6.0)

    Args:
        system: the system (or anything :func:`~cosim.system.load_system` accepts).
        algorithm: ``"jacobi"``, ``"gauss-seidel"`` or an algorithm object
            (:mod:`cosim.algorithm`).
        log_size: number of recent log messages kept per instance.
    """

    def __init__(self, system: System | Any, algorithm: Any = "jacobi", *, log_size: int = 100):
        self.system = load_system(system)
        self.start_time = self.system.start_time
        self.step_size = self.system.step
        self.step_count = 0
        self.terminated_by: str | None = None
        self.slaves: dict[str, Slave] = {}
        self.manipulators: list[StepHook] = []
        self.observers: list[Any] = []
        self.outputs: dict[str, np.ndarray] = {}
        self._output_index: dict[str, tuple[str, int]] = {}
        self.connected_inputs: set[str] = set()
        self._unzipdirs: dict[str, str] = {}
        self._initialized = False
        try:
            descriptions = {}
            for name, path in self.system.components.items():
                key = str(path.resolve())
                if key not in self._unzipdirs:
                    self._unzipdirs[key] = str(extract(path))
                    descriptions[key] = read_model_description(self._unzipdirs[key])
                md = descriptions[key]
                if md.coSimulation is None:
                    raise ValueError(f"{name}: {path} is not a co-simulation FMU")
                self.slaves[name] = Slave(name, self._unzipdirs[key], md, log_size)
            self._bind()
            self.algorithm = make_algorithm(algorithm)
            self.algorithm.setup(self)
        except BaseException:
            self.close()
            raise

    @property
    def time(self) -> float:
        """Current simulation time ``t0 + k h`` [s]."""
        return self.start_time + self.step_count * self.step_size

    def grid_index(self, time: float) -> int:
        """Grid index of the first communication point not earlier than ``time`` [s]:
        ``k = ceil((time - t0) / h - 1e-9)``."""
        return math.ceil((time - self.start_time) / self.step_size - GRID_TOLERANCE)

    def variable(self, name: str):
        """``(slave, fmpy ScalarVariable)`` of ``"component.variable"``; ValueError if unknown."""
        component, var = split_name(name)
        slave = self.slaves.get(component)
        if slave is None or var not in slave.variables:
            raise ValueError(f"no variable {name!r} in the system")
        return slave, slave.variables[var]

    def _bind(self):
        """Check the connections and lay out the shared output arrays."""
        offsets = {t: {} for t in TYPES}
        size = dict.fromkeys(TYPES, 0)
        for name, slave in self.slaves.items():
            position = {}
            for t in TYPES:
                offsets[t][name] = size[t]
                for out in slave.outputs[t]:
                    position[out] = (t, size[t])
                    size[t] += 1
            for v in slave.model_description.modelVariables:  # model description order
                if v.name in position:
                    self._output_index[f"{name}.{v.name}"] = position[v.name]
        self.outputs = {t: np.zeros(size[t], DTYPES[t]) for t in TYPES}
        inputs: dict[str, dict[str, list]] = {n: {} for n in self.slaves}
        for source, target in self.system.connections:
            _, src = self.variable(source)
            slave, dst = self.variable(target)
            if src.causality != "output" or dst.causality != "input":
                raise ValueError(f"connection {source} -> {target} must go from an output to an input")
            if src.type != dst.type or src.type not in TYPES:
                raise ValueError(f"connection {source} -> {target}: types {src.type} -> {dst.type}; "
                                 f"only equal types among {TYPES} are supported")
            inputs[slave.name].setdefault(src.type, []).append((dst.name, self._output_index[source][1]))
            self.connected_inputs.add(target)
        for component, values in self.system.parameters.items():
            for var in values:
                _, v = self.variable(f"{component}.{var}")
                if v.causality not in ("parameter", "input") or v.variability == "constant":
                    raise ValueError(f"{component}.{var} ({v.causality}, {v.variability}) cannot be "
                                     "given a value: only parameters and input start values can")
        for name, slave in self.slaves.items():
            slave.bind(self.outputs, {t: offsets[t][name] for t in TYPES}, inputs[name])

    def output_names(self) -> list[str]:
        """All recordable outputs (Real, Integer, Boolean) as ``"component.variable"``, by
        component in declaration order, then in model description order."""
        return list(self._output_index)

    def output_index(self, name: str) -> tuple[str, int] | None:
        """``(type, index in outputs[type])`` of an output, None if ``name`` is no output."""
        return self._output_index.get(name)

    def add_manipulator(self, manipulator: StepHook):
        """Add a manipulator (see :class:`StepHook`), called before the steps it asks for."""
        self.manipulators.append(manipulator)

    def add_observer(self, observer):
        """Add an observer: ``observer.attach(execution)`` now, ``observer.reserve(n)`` before a
        run of ``n`` steps, ``observer.observe(t)`` after initialisation and after every step."""
        observer.attach(self)
        self.observers.append(observer)

    def initialize(self):
        """setupExperiment, enterInitializationMode, parameters, initial output exchange,
        exitInitializationMode; then observers record ``t0``.

        Initial exchange: get all outputs, set all connected inputs, get all outputs again;
        repeat until the outputs no longer change, at most ``components + 1`` passes (enough
        for any acyclic chain of direct feedthrough). A warning says if they did not settle
        (an algebraic loop); every connected input is set at least once either way.
        """
        if self._initialized:
            raise RuntimeError("execution already initialised")
        slaves = list(self.slaves.values())
        try:
            for s in slaves:
                s.call("setupExperiment", None, self.start_time, None)
            for s in slaves:
                s.call("enterInitializationMode")
                s.state = "initialization"
            for name, values in self.system.parameters.items():
                self.slaves[name].set_values(values)
            for s in slaves:
                s.get_outputs()
            for _ in range(len(slaves) + 1):
                before = {t: a.copy() for t, a in self.outputs.items()}
                for s in slaves:
                    s.set_inputs()
                for s in slaves:
                    s.get_outputs()
                if all(np.array_equal(before[t], self.outputs[t]) for t in TYPES):
                    break
            else:
                warnings.warn(f"initial output exchange did not settle after {len(slaves) + 1} passes "
                              "(algebraic loop?)", RuntimeWarning, stacklevel=2)
            for s in slaves:
                s.call("exitInitializationMode")
                s.state = "initialized"
            for s in slaves:
                s.get_outputs()
        except SimulationError as e:
            e.time = self.start_time
            raise
        self._initialized = True
        for o in self.observers:
            o.reserve(1)
            o.observe(self.start_time)

    def simulate_until(self, stop_time: float, progress: StepHook | None = None):
        """Step from the current time to grid index ``grid_index(stop_time)``.

        Before the step at grid index ``k`` the manipulators (and ``progress``) that asked for
        it are called; after it the observers record ``t_{k+1}``; at the end
        ``progress.finish(k, t)``, if it has one. Raises
        :class:`SimulationError` if a slave fails (``time`` = start of the failing step);
        returns early (``terminated_by`` set, a warning issued) if a slave asks to terminate.
        """
        if not self._initialized:
            self.initialize()
        if self.terminated_by is not None:
            raise RuntimeError(f"execution was terminated by {self.terminated_by}")
        k, k_end = self.step_count, self.grid_index(stop_time)
        if k_end < k:
            raise ValueError(f"stop time {stop_time} s is before the current time {self.time} s")
        for o in self.observers:
            o.reserve(k_end - k)
        hooks = self.manipulators + ([progress] if progress is not None else [])
        wakes = [hook.start(self, k, k_end) for hook in hooks]
        wake = min(wakes, default=NEVER)
        t0, h = self.start_time, self.step_size
        step = self.algorithm.step
        observe = [o.observe for o in self.observers]
        t = t0 + k * h
        try:
            while k < k_end:
                if k >= wake:
                    for i, hook in enumerate(hooks):
                        if wakes[i] <= k:
                            wakes[i] = hook.commence(k, t)
                    wake = min(wakes)
                step(t, h)
                k += 1
                t = t0 + k * h
                for f in observe:
                    f(t)
        except _TerminateRequest as request:
            self.terminated_by = request.component
            warnings.warn(f"{request.component} asked to terminate the simulation in the step from "
                          f"t = {t:.9g} s", RuntimeWarning, stacklevel=2)
        except SimulationError as e:
            e.time = t
            raise
        finally:
            self.step_count = k
            if progress is not None and hasattr(progress, "finish"):
                progress.finish(k, t)

    def set_value(self, name: str, value: Value):
        """Set one variable now (outside the hot path), e.g. from a manipulator."""
        slave, v = self.variable(name)
        slave.set_values({v.name: value})

    def get_value(self, name: str) -> Value:
        """Read one variable now (outside the hot path)."""
        slave, v = self.variable(name)
        return slave.get_value(v.name)

    def check_settable(self, name: str):
        """ValueError unless ``name`` may be changed during the run: an unconnected input, or a
        tunable parameter."""
        _, v = self.variable(name)
        if name in self.connected_inputs:
            raise ValueError(f"{name} is a connected input: the connection would overwrite it")
        if not (v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")):
            raise ValueError(f"{name} ({v.causality}, {v.variability}) cannot be changed during a run")

    def close(self):
        """Terminate and free every instance, delete the extracted FMUs. Idempotent."""
        for slave in self.slaves.values():
            if slave.state != "freed":
                slave.close(terminate=True)
        for unzipdir in self._unzipdirs.values():
            shutil.rmtree(unzipdir, ignore_errors=True)
        self._unzipdirs.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
