"""One FMU instance as the master sees it: fmpy's low-level :class:`fmpy.fmi2.FMU2Slave`, its
value references, the hot-path get/set/doStep calls, its log, and the error it raises.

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
from ctypes import POINTER, byref, c_double, c_int, c_uint, c_void_p

import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Terminated)
from fmpy.logging import addLoggerProxy

from .native import OP_GET, OP_SET, OP_STEP, Op, address
from .system import Value, convert_value

#: FMI types exchanged through connections and recorded, with their numpy and ctypes types.
TYPES = ("Real", "Integer", "Boolean")
DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32}
_CTYPES = {"Real": c_double, "Integer": c_int, "Boolean": c_int}
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_WARNING, _DISCARD, _FATAL = 1, 2, 4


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


class TerminateRequest(Exception):
    """A slave's doStep returned Discard with fmi2Terminated true: it asks to end the run."""

    def __init__(self, component: str):
        super().__init__(component)
        self.component = component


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
        self._native: dict[str, list[tuple]] = {"set": [], "get": []}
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
                self._native["get"].append((t, getattr(dll, f"fmi2Get{t}"), vrs, len(names), None, None, view))
            connected = inputs.get(t, [])
            if connected:
                vrs = (c_uint * len(connected))(*(self.variables[n].valueReference for n, _ in connected))
                buffer = np.zeros(len(connected), DTYPES[t])
                index = np.array([i for _, i in connected], dtype=np.intp)
                self._set_ops.append((outputs[t].take, index, buffer, getattr(dll, f"fmi2Set{t}"), vrs,
                                      len(connected), buffer.ctypes.data_as(POINTER(_CTYPES[t])),
                                      f"fmi2Set{t}"))
                self._native["set"].append((t, getattr(dll, f"fmi2Set{t}"), vrs, len(connected), outputs[t],
                                            index, buffer))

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
                raise TerminateRequest(self.name)
            self.fail("fmi2DoStep", status)

    def native_ops(self, action: str) -> list[tuple]:
        """The hot-path call ``action`` (``"set"``, ``"step"`` or ``"get"``) as operations of
        the C step loop (:mod:`cosim.native`): ``(Op, FMI function name, objects to keep alive)``."""
        c = self._c.value
        if action == "step":
            return [(Op(kind=OP_STEP, fn=address(self._do_step), component=c), "fmi2DoStep", ())]
        ops = []
        for t, fn, vrs, n, src, index, buf in self._native[action]:
            op = Op(kind=OP_SET if action == "set" else OP_GET, real=int(t == "Real"), fn=address(fn),
                    component=c, vr=address(vrs), n=n, dst=address(buf))
            if action == "set":
                op.src, op.index = address(src), address(index)
            ops.append((op, f"fmi2{action.capitalize()}{t}", (vrs, src, index, buf)))
        return ops

    def native_read(self, type_name: str, names: list[str]) -> tuple:
        """``(fmi2Get<type> function, value-reference array)`` to read ``names`` (one type)
        from the C step loop, e.g. for recording variables that are not outputs."""
        vrs = (c_uint * len(names))(*(self.variables[n].valueReference for n in names))
        return getattr(self.fmu.dll, f"fmi2Get{type_name}"), vrs

    def native_write(self, type_name: str, names: list[str]) -> tuple:
        """``(fmi2Set<type> function, value-reference array)`` to set ``names`` (one type)
        from the C step loop (time tables)."""
        vrs = (c_uint * len(names))(*(self.variables[n].valueReference for n in names))
        return getattr(self.fmu.dll, f"fmi2Set{type_name}"), vrs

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

    def writer(self, type_name: str, name: str):
        """A function setting the one variable ``name`` (of type ``type_name``) to a value,
        through pre-built ctypes arguments: for manipulators that set a variable every step."""
        vr = (c_uint * 1)(self.variables[name].valueReference)
        buffer = (_CTYPES[type_name] * 1)()
        fn, fname, c = getattr(self.fmu.dll, f"fmi2Set{type_name}"), f"fmi2Set{type_name}", self._c

        def write(value):
            buffer[0] = value
            status = fn(c, vr, 1, buffer)
            if status > _WARNING:
                self.fail(fname, status)

        return write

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
