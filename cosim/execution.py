"""The execution: owns the FMU slaves of a system, initialises them and runs the step loop.

In the manner of libcosim, an :class:`Execution` owns the slaves (fmpy's low-level
:class:`fmpy.fmi2.FMU2Slave`), an algorithm (:mod:`cosim.algorithm`) steps them, observers
(:mod:`cosim.observer`) record after every step, and manipulators (:mod:`cosim.manipulator`)
change variables before a step. The loop itself knows nothing about what manipulators do.

Communication grid: ``t_k = t0 + k h`` with ``h`` the system's communication step [s]. A time
``t`` maps to grid index ``k = ceil((t - t0) / h - 1e-9)``: the first communication point not
earlier than ``t`` (up to a rounding tolerance of 1e-9 steps). Stop times and scenario events
use this rule, so a run to ``stop_time`` ends at the first grid point at or after it.

The slaves themselves (FMI calls, hot path, logs) are :mod:`cosim.slave`.  Where it can, the
step loop runs in C (:mod:`cosim.native`: the same FMI calls in the same order, the same
results bit for bit); ``Execution(native=False)`` or ``COSIM_NATIVE=0`` keeps it in Python.
:meth:`Execution.simulate_until` (to a time) and :meth:`Execution.advance` (a number of steps,
for a caller that steps often: a System FMU's doStep) run the same loop.
"""
from __future__ import annotations

import dataclasses
import math
import shutil
import sys
import threading
import warnings
from ctypes import byref, c_int, c_long
from typing import Any, Protocol

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import fmi2Terminated

from . import native
from .algorithm import make_algorithm
from .slave import _DISCARD, DTYPES, TYPES, SimulationError, Slave, TerminateRequest
from .system import System, Value, load_system, split_name

#: "No further wake-up" for step hooks.
NEVER = sys.maxsize
#: Rounding tolerance of the grid rule, in steps.
GRID_TOLERANCE = 1e-9
#: The step loop looks at the interrupt flag every this many steps (a power of two).
INTERRUPT_EVERY = 64
_interrupt = threading.Event()


class Interrupted(Exception):
    """The run was stopped by :func:`request_interrupt` (e.g. from a SIGINT handler).

    Attributes:
        time: the communication point reached [s] (every step before it is complete).
        result: results recorded until then, set by :func:`cosim.simulate_system`.
    """

    def __init__(self, time: float):
        super().__init__(f"interrupted at t = {time:.9g} s")
        self.time = time
        self.result = None


def request_interrupt() -> None:
    """Ask every running step loop to stop at its next check (safe from a signal handler);
    :class:`Interrupted` is raised from :meth:`Execution.simulate_until`."""
    _interrupt.set()


def clear_interrupt() -> None:
    """Forget an earlier :func:`request_interrupt`."""
    _interrupt.clear()


def interrupt_requested() -> bool:
    """Whether :func:`request_interrupt` was called (and not cleared since)."""
    return _interrupt.is_set()


_watching = [0]


class watching_interrupt:
    """Context manager: code that checks :func:`interrupt_requested` often runs inside it
    (the step loop, a campaign's wait for its workers); see :func:`interrupt_watched`."""

    def __enter__(self):
        _watching[0] += 1
        return self

    def __exit__(self, *exc):
        _watching[0] -= 1


def interrupt_watched() -> bool:
    """Whether some running code checks the interrupt flag (so a SIGINT handler may just set
    it; otherwise it should raise KeyboardInterrupt)."""
    return _watching[0] > 0


def grid_index(time: float, start: float, step: float) -> int:
    """The grid rule: index of the first communication point ``start + k step`` not earlier
    than ``time`` [s] (up to :data:`GRID_TOLERANCE` steps)."""
    return math.ceil((time - start) / step - GRID_TOLERANCE)


class StepHook(Protocol):
    """What the execution calls before steps (manipulators, progress reporters).

    ``start`` is called when a run begins at grid index ``k`` and will end at ``k_end``;
    ``commence`` before the step starting at grid index ``k`` (time ``t`` [s]). Both return
    the grid index before which the hook wants to be called next (:data:`NEVER` for never).
    """

    def start(self, execution: Execution, k: int, k_end: int) -> int: ...

    def commence(self, k: int, t: float) -> int: ...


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
        native: False: step in Python; None (default): step in C (:mod:`cosim.native`) where
            the compiled loop is available and the algorithm, observers and manipulators allow
            it, with the same results bit for bit.
    """

    def __init__(self, system: System | Any, algorithm: Any = "jacobi", *, log_size: int = 100,
                 native: bool | None = None):
        self.system = load_system(system)
        self.native = native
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
        self._bare_plan: _NativePlan | None = None   # the C loop's program without observers or tables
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
        return grid_index(time, self.start_time, self.step_size)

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
        returns early (``terminated_by`` set, a warning issued) if a slave asks to terminate;
        raises :class:`Interrupted` within :data:`INTERRUPT_EVERY` steps of
        :func:`request_interrupt`.
        """
        self._check_running()
        if not math.isfinite(stop_time):
            raise ValueError(f"stop time {stop_time} s is not a finite number")
        k_end = self.grid_index(stop_time)
        if k_end < self.step_count:
            raise ValueError(f"stop time {stop_time} s is before the current time {self.time} s")
        self._run(k_end, progress, watch=True)

    def advance(self, n: int):
        """``n`` steps from the current time (grid index ``k`` to ``k + n``), for a caller that
        steps often, e.g. one ``doStep`` of a host (:mod:`fmus.apvsea_system_slave`): the loop
        of :meth:`simulate_until` (manipulators, observers, the C step loop, failures), without
        its per-call set-up where nothing needs it (no observer, no time table: the C loop's
        program is built once).  Two differences, both left to the caller: the interrupt flag
        is not looked at (the caller's own loop does), and a terminate request gives no
        warning (``terminated_by`` is set; the step that asked starts at :attr:`time`).
        """
        self._check_running()
        if n < 0:
            raise ValueError(f"cannot advance by {n} steps")
        self._run(self.step_count + n, None, watch=False)

    def _check_running(self):
        if not self._initialized:
            self.initialize()
        if self.terminated_by is not None:
            raise RuntimeError(f"execution was terminated by {self.terminated_by}")

    def _run(self, k_end: int, progress: StepHook | None, watch: bool):
        """The step loop: grid index ``step_count`` to ``k_end``.  ``watch``: look at the
        interrupt flag every :data:`INTERRUPT_EVERY` steps and warn of a terminate request."""
        k = self.step_count
        observers = self.observers
        for o in observers:
            o.reserve(k_end - k)
        hooks = self.manipulators + [progress] if progress is not None else list(self.manipulators)
        wakes = [hook.start(self, k, k_end) for hook in hooks] if hooks else []
        plan = self._native_plan(k_end)
        if plan is not None and plan.table_hooks:  # the time tables are set by the C loop
            hooks = [hook for i, hook in enumerate(hooks) if i not in plan.table_hooks]
            wakes = [w for i, w in enumerate(wakes) if i not in plan.table_hooks]
        wake = min(wakes, default=NEVER)
        every = INTERRUPT_EVERY if watch else NEVER
        t0, h = self.start_time, self.step_size
        step = self.algorithm.step
        observe = [o.observe for o in observers] if observers else ()
        t = t0 + k * h
        interrupted = _interrupt.is_set if watch else bool
        _watching[0] += watch
        try:
            while k < k_end:
                if not k % every and interrupted():
                    raise Interrupted(t)
                if k >= wake:
                    for i, hook in enumerate(hooks):
                        if wakes[i] <= k:
                            wakes[i] = hook.commence(k, t)
                    wake = min(wakes)
                if plan is None:
                    step(t, h)
                    k += 1
                    t = t0 + k * h
                    for f in observe:
                        f(t)
                else:                          # a block of steps in C, to the next wake-up or check
                    stop = min(k_end, max(wake, k + 1), (k // every + 1) * every)
                    try:
                        plan.run(k, stop)
                    finally:
                        k = plan.k
                        t = t0 + k * h
        except TerminateRequest as request:
            self.terminated_by = request.component
            if watch:
                warnings.warn(f"{request.component} asked to terminate the simulation in the step from "
                              f"t = {t:.9g} s", RuntimeWarning, stacklevel=3)
        except SimulationError as e:
            e.time = t
            raise
        finally:
            _watching[0] -= watch
            self.step_count = k
            if progress is not None and hasattr(progress, "finish"):
                progress.finish(k, t)

    def _native_plan(self, k_end: int) -> _NativePlan | None:
        """The C step loop's program for this run (:mod:`cosim.native`), or None for the Python
        loop: no compiled loop, ``native`` off, or an algorithm or observer that cannot say
        what it does as FMI calls.  Time tables (:class:`cosim.manipulator.TimeTable` of a Real
        or Integer variable) among the manipulators after the last other one are set from C;
        hooks before them stay Python (their order against the tables is kept).

        Without observers and time tables the program is only the algorithm's calls, fixed for
        the execution's life (the slaves' functions, instances and buffers): it is built once
        and reused by every such run (a host's doStep of a step or a few, :meth:`advance`); a
        run without observers and manipulators takes it without looking again (``COSIM_NATIVE``
        is read when a program is built)."""
        plan = self._bare_plan
        if (plan is not None and not self.observers and not self.manipulators and self.native is not False
                and plan.algorithm is self.algorithm):
            return plan
        if self.native is False or not hasattr(self.algorithm, "program"):
            return None
        if not all(hasattr(o, "native_records") and hasattr(o, "advance") for o in self.observers):
            return None
        lib = native.library()
        if lib is None:
            return None
        tables = []
        for i in range(len(self.manipulators) - 1, -1, -1):
            hook = self.manipulators[i]
            if getattr(hook, "native_table", False) is not True:
                break
            slave, v = self.variable(hook.variable)
            if v.type not in ("Real", "Integer"):
                break
            tables.append((i, hook, slave, v))
        tables.reverse()
        if tables or self.observers:
            return _NativePlan(self, lib, tables, k_end)
        plan = self._bare_plan
        if plan is None or plan.lib is not lib or plan.algorithm is not self.algorithm:
            plan = self._bare_plan = _NativePlan(self, lib, [], k_end)
        return plan

    def set_value(self, name: str, value: Value):
        """Set one variable now (outside the hot path), e.g. from a manipulator."""
        slave, v = self.variable(name)
        slave.set_values({v.name: value})

    def setter(self, name: str):
        """A fast ``f(value)`` setting one Real or Integer variable now, e.g. for a manipulator
        that changes an input before every step (the same effect as :meth:`set_value`)."""
        slave, v = self.variable(name)
        if v.type == "Real":
            return slave.writer("Real", v.name)
        if v.type == "Integer":
            write = slave.writer("Integer", v.name)
            return lambda value: write(int(value))
        return lambda value: slave.set_values({v.name: value})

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

    def reset(self, parameters: dict | None = None):
        """Back to before :meth:`initialize` for another run on the same instances: each is
        terminated (if initialised) and reset (fmi2Reset: no new extraction, no new
        instantiation), the time back to the start, observers and manipulators removed, the
        shared outputs zeroed; ``parameters`` (``{component: {name: value}}``) replace the
        system's.  An instance left by fmi2Fatal cannot be reset (SimulationError)."""
        for s in self.slaves.values():
            if s.state == "fatal":
                raise SimulationError(s.name, "fmi2Reset", 4, list(s.log))
            if s.state == "initialized":
                s.call("terminate")
            s.call("reset")
            s.state = "instantiated"
        if parameters is not None:
            self.system = dataclasses.replace(self.system, parameters=parameters)
            for component, values in parameters.items():
                for var in values:
                    _, v = self.variable(f"{component}.{var}")
                    if v.causality not in ("parameter", "input") or v.variability == "constant":
                        raise ValueError(f"{component}.{var} ({v.causality}, {v.variability}) cannot be "
                                         "given a value: only parameters and input start values can")
        self.step_count = 0
        self.terminated_by = None
        self._initialized = False
        self.observers.clear()
        self.manipulators.clear()
        for a in self.outputs.values():
            a[:] = 0

    def close(self):
        """Terminate and free every instance, delete the extracted FMUs. Idempotent."""
        self._bare_plan = None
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


TABLE_BLOCK = 8192
"""Steps of time-table values computed at a time for the C step loop."""


class _NativePlan:
    """One run's program for the C step loop: ``run(k, stop)`` steps from grid index ``k``
    towards ``stop`` and returns the grid index reached, or raises what the Python loop would
    (``self.k`` then the grid index reached, observers advanced by the rows they completed)."""

    def __init__(self, execution: Execution, lib, tables: list, k_end: int):
        self.lib = lib
        self.execution = execution
        self.algorithm = execution.algorithm
        self.table_hooks = {i for i, *_ in tables}
        entries = []                           # (Op, kind, slave, function name, observer index)
        self.keep = []
        self.tables = []                       # (position in ops, hook, dtype, cast of each value)
        for _, hook, slave, v in tables:
            fn, vrs = slave.native_write(v.type, [v.name])
            self.keep.append(vrs)
            self.tables.append((len(entries), hook, DTYPES[v.type], int if v.type == "Integer" else None))
            entries.append((native.Op(kind=native.OP_TABLE, real=int(v.type == "Real"), fn=native.address(fn),
                                      component=slave._c.value, vr=native.address(vrs), n=1),
                            native.OP_TABLE, slave, f"fmi2Set{v.type}", -1))
        for slave, action in execution.algorithm.program():
            for op, fname, keep in slave.native_ops(action):
                self.keep.append(keep)
                entries.append((op, op.kind, slave, fname, -1))
        self.records = []                      # per observer: [(position, base address, bytes per row)]
        for j, o in enumerate(execution.observers):
            mine = []
            for op, fname, slave, keep in o.native_records():
                self.keep.append(keep)
                row_bytes = 8 if op.kind == native.OP_RECORD_TIME else op.stride * (8 if op.real else 4)
                mine.append((len(entries), op.dst, row_bytes))
                entries.append((op, op.kind, slave, fname, j))
            self.records.append(mine)
        self.ops = (native.Op * len(entries))(*(e[0] for e in entries))
        self.meta = [e[1:] for e in entries]
        self.blocks = {}
        self.table_end = -1
        self.k_end = k_end
        self.k = execution.step_count
        self._done, self._status = c_long(), c_int()
        self._results = byref(self._done), byref(self._status)

    def run(self, k: int, stop: int) -> int:
        """Steps ``k`` .. ``stop - 1`` (fewer if the time tables' block ends first); ``self.k``
        is then the grid index reached."""
        ex, ops = self.execution, self.ops
        self.k = k
        if self.tables:
            if k >= self.table_end:
                n = min(TABLE_BLOCK, self.k_end - k)
                for position, hook, dtype, cast in self.tables:
                    values = hook.values(k, n)
                    block = self.blocks[position] = np.array([cast(v) for v in values] if cast else values, dtype)
                    ops[position].src, ops[position].first = block.ctypes.data, k
                self.table_end = k + n
            stop = min(stop, self.table_end)
        observers = ex.observers
        for j, mine in enumerate(self.records):
            rows = len(observers[j])
            for position, base, row_bytes in mine:
                ops[position].dst = base + rows * row_bytes
        failed = self.lib.cosim_run(ops, len(ops), k, stop, ex.start_time, ex.step_size, 0, *self._results)
        done = self._done.value
        if failed < 0:
            for o in observers:
                o.advance(done)
            self.k = stop
            return stop
        kind, slave, fname, owner = self.meta[failed]
        if kind in native.RECORD_KINDS:        # the step is complete, its row only in earlier observers
            for j, o in enumerate(observers):
                o.advance(done + (j < owner))
            self.k = k + done + 1
        else:
            for o in observers:
                o.advance(done)
            self.k = k + done
        status = self._status.value
        if kind == native.OP_STEP:
            if status == _DISCARD and slave.fmu.getBooleanStatus(fmi2Terminated):
                raise TerminateRequest(slave.name)
            slave.fail("fmi2DoStep", status)
        slave.fail(fname, status)
