"""What the project's pythonfmu slaves share (mixins; no physics): the FMI call sequence
checked (:class:`FmiGuard`), the whole state saved and restored, declared parameters as FMU
parameters, and fast FMI get/set (:class:`TableAccess`).

How pythonfmu 0.7's C wrapper (``pythonfmu-export``, ``fmi2.cpp`` / ``PySlaveInstance.cpp``)
passes a slave's answers on: a method that returns gives fmi2OK (``do_step`` returning False
gives fmi2Discard); a method that raises gives fmi2Fatal, with the exception's repr and the
slave's queued log messages sent to the host's logger.  No Python answer becomes fmi2Error.
So the FMUs we build have a C shim in front of the wrapper (:mod:`fmus.shim`) that keeps the
FMI state machine itself and answers illegal calls fmi2Error without calling Python.  This
guard is the second line, for what only Python can check (a value out of range, a step the
model refuses) and for an FMU built without the shim: an illegal call raises
:class:`FmiCallError`; every exception of an FMI method is logged with status fmi2Error
(naming the call and why) and, from then on, every call but fmi2Reset, fmi2SetFMUstate and
fmi2FreeInstance is refused the same way.  The shim answers fmi2Error for a Fatal that comes
with that log line (the instance is intact, see below); without the shim the host sees fmi2Fatal.

The wrapper also releases its references to the slave, its class and its log queue on every
exception (``cleanPyObject``) but keeps using them: a second call after a fatal one then runs
on freed objects and crashes the host (seen: a retried doStep, then fmi2Terminate,
segfault).  :func:`_compensate` gives each of the three one reference back before the
exception leaves, so the wrapper's count stays right whatever the host calls next.

FMU state (fmi2GetFMUstate / fmi2SetFMUstate and serialisation): the state is a pickle of
the slave's instance dictionary without the FMI plumbing (variables, tables, log queue,
instance name), i.e. the whole core object (plant or supervisor with its filters, delay lines
and random generators), the variable values and the guard's phase and time.  A slave that
cannot save its state sets ``can_save_state = False`` and refuses.  The bytes are trusted
(pickle): they must come from the same FMU, as FMI requires.
"""
from __future__ import annotations

import ctypes
import functools
import importlib
import io
import marshal
import math
import pickle
import sys
import types

from pythonfmu import Fmi2Causality, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Integer, Real

#: FMI phases of an instance, as the guard tracks them.
INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, FAILED = (
    "instantiated", "initialization mode", "step mode", "terminated", "failed")
_BEFORE_START = (INSTANTIATED, INITIALIZATION)
#: Tolerance of "the communication point is the current time", in steps (and relative to t).
TIME_TOLERANCE = 1e-9
_NOT_STATE = frozenset({"vars", "log_queue", "instance_name", "resources", "visible", "guid",
                        "_get_r", "_get_i", "_set_r", "_set_i", "_fmi_depth", "_settable_running"})
_STATE_TAG = b"apvsea-fmu-state-1\0"


def _empty_cell():
    return types.CellType()


def _set_cell(cell, contents):
    cell.cell_contents = contents
    return cell


def _make_function(code, globals_, name, defaults, closure):
    return types.FunctionType(code, globals_, name, defaults, closure)


def _set_function(fn, state):
    for attr, value in state.items():
        setattr(fn, attr, value)
    return fn


def _importable(fn) -> bool:
    """Whether pickle finds ``fn`` by its module and qualified name."""
    owner = sys.modules.get(fn.__module__)
    for part in fn.__qualname__.split("."):
        owner = getattr(owner, part, None)
    return owner is fn


class _StatePickler(pickle.Pickler):
    """Pickles a core object whole, closures included: a function as its code (marshal), its
    globals (a module's by name) and its closure cells (shared cells stay shared); modules
    and code objects by reference (they do not change while running)."""

    def __init__(self, file):
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self._modules = {id(m.__dict__): n for n, m in list(sys.modules.items()) if m is not None}

    def persistent_id(self, obj):
        if isinstance(obj, types.ModuleType):
            return ("module", obj.__name__)
        if isinstance(obj, types.CodeType):
            return ("code", marshal.dumps(obj))
        if type(obj) is dict and id(obj) in self._modules:
            return ("globals", self._modules[id(obj)])
        return None

    def reducer_override(self, obj):
        if isinstance(obj, types.CellType):
            try:
                contents = obj.cell_contents
            except ValueError:        # an empty cell
                return _empty_cell, ()
            return _empty_cell, (), contents, None, None, _set_cell
        if isinstance(obj, types.FunctionType):
            if _importable(obj):
                return NotImplemented
            state = {"__qualname__": obj.__qualname__, "__module__": obj.__module__,
                     "__kwdefaults__": obj.__kwdefaults__, "__dict__": obj.__dict__}
            return (_make_function, (obj.__code__, obj.__globals__, obj.__name__, obj.__defaults__,
                                         obj.__closure__), state, None, None, _set_function)
        return NotImplemented


class _StateUnpickler(pickle.Unpickler):
    def persistent_load(self, pid):
        kind, value = pid
        if kind == "module":
            return importlib.import_module(value)
        if kind == "code":
            return marshal.loads(value)
        return importlib.import_module(value).__dict__


def dump_state(obj) -> bytes:
    """``obj`` as bytes, closures included (:class:`_StatePickler`); read by :func:`load_state`."""
    f = io.BytesIO()
    _StatePickler(f).dump(obj)
    return f.getvalue()


def load_state(data: bytes):
    """The object :func:`dump_state` wrote (a deep copy of it)."""
    return _StateUnpickler(io.BytesIO(data)).load()


class FmiCallError(RuntimeError):
    """An FMI call that is illegal in the instance's phase, or with these arguments."""


def _compensate(slave) -> None:
    """One reference each to the slave, its class and its log queue: what pythonfmu's
    wrapper releases on an exception while keeping its pointers (module doc)."""
    for obj in (slave, type(slave), slave.log_queue):
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


_AFTER = {"fmi2ExitInitializationMode": STEPPING, "fmi2Terminate": TERMINATED}


def _guarded(name, check, method):
    """``method`` with the guard's ``check`` before it, the phase or time it leads to after
    it, and the failure handling around it (module doc)."""
    after = _AFTER.get(name)

    @functools.wraps(method)
    def call(self, *args):
        if self._fmi_depth:                       # a guarded method calling another
            return method(self, *args)
        self._fmi_depth = 1
        try:
            if self._fmi_phase == FAILED and name != "fmi2SetFMUstate":
                raise FmiCallError(f"{name} after an earlier error: only fmi2Reset, fmi2SetFMUstate and "
                                   "fmi2FreeInstance are allowed now")
            check(self, *args)
            out = method(self, *args)
            if after is not None:
                self._fmi_phase = after
            elif name == "fmi2DoStep":
                self._fmi_time = args[0] + args[1]
            return out
        except BaseException as e:
            self._fmi_phase = FAILED
            why = str(e) if isinstance(e, FmiCallError) else f"{name} failed: {type(e).__name__}: {e}"
            self.log(f"{self.instance_name}: {why}", Fmi2Status.error)   # the shim's sign (module doc)
            _compensate(self)
            raise
        finally:
            self._fmi_depth = 0
    call.__fmi_guarded__ = True
    return call


def _guard_methods(cls) -> None:
    """Wrap every FMI entry point ``cls`` defines itself (:data:`_CHECKS`)."""
    for attr, (name, check) in _CHECKS.items():
        method = cls.__dict__.get(attr)
        if method is not None and not getattr(method, "__fmi_guarded__", False):
            setattr(cls, attr, _guarded(name, check, method))


class FmiGuard:
    """Mixin before ``Fmi2Slave``: every FMI entry point (the ones the subclass defines too)
    checked against the instance's phase (module doc):

    * fixed parameters only before initialization ends; outputs and constants never;
    * setupExperiment and enterInitializationMode once, before initialization; exit once;
    * doStep only in step mode, with a finite positive step from the current time;
    * fmi2Terminate once; after it only gets (and fmi2Reset / fmi2FreeInstance);
    * after any failed call nothing but fmi2Reset / fmi2SetFMUstate (FMI 2.0 section 2.1.3:
      back to a state saved before) / fmi2FreeInstance.
    """

    can_save_state = True
    """Whether fmi2GetFMUstate / fmi2SetFMUstate save and restore the whole state."""

    _fmi_phase = INSTANTIATED
    _fmi_time = 0.0
    _fmi_depth = 0

    # ------------------------------------------------------------------ checks
    def _phase_in(self, name, *phases):
        if self._fmi_phase not in phases:
            raise FmiCallError(f"{name} is not allowed in {self._fmi_phase}")

    def _check_set(self, vrs, values):
        phase = self._fmi_phase
        if phase == STEPPING:
            ok = self.__dict__.get("_settable_running")
            if ok is None:
                ok = self._settable_running = frozenset(
                    vr for vr, v in self.vars.items() if v.causality in (Fmi2Causality.input, Fmi2Causality.parameter)
                    and v.variability not in (Fmi2Variability.fixed, Fmi2Variability.constant))
            if ok.issuperset(vrs):
                return
        elif phase not in _BEFORE_START:
            raise FmiCallError(f"setting variables is not allowed in {phase}")
        for vr in vrs:
            v = self.vars.get(vr)
            if v is None:
                raise FmiCallError(f"unknown value reference {vr}")
            if v.causality not in (Fmi2Causality.input, Fmi2Causality.parameter) \
                    or v.variability == Fmi2Variability.constant:
                raise FmiCallError(f"{v.name} ({v.causality.name}, {v.variability.name}) cannot be set")
            if phase == STEPPING:
                raise FmiCallError(f"{v.name} is a {v.variability.name} parameter: it cannot be set after "
                                   "initialization")

    def _check_setup(self, start_time, stop_time, tolerance):
        self._phase_in("fmi2SetupExperiment", INSTANTIATED)
        if not math.isfinite(start_time):
            raise FmiCallError(f"fmi2SetupExperiment: start time {start_time} is not finite")
        self._fmi_time = float(start_time)

    def _check_enter(self):
        self._phase_in("fmi2EnterInitializationMode", INSTANTIATED)
        self._fmi_phase = INITIALIZATION

    def _check_exit(self):
        self._phase_in("fmi2ExitInitializationMode", INITIALIZATION)

    def _check_step(self, t, h):
        self._phase_in("fmi2DoStep", STEPPING)
        if not (math.isfinite(h) and h > 0.0):
            raise FmiCallError(f"fmi2DoStep at t = {t} s: communication step {h} s is not a finite positive number")
        now = self._fmi_time
        if not (abs(t - now) <= TIME_TOLERANCE * (h + abs(now))):
            raise FmiCallError(f"fmi2DoStep at t = {t} s, but the instance is at t = {now} s")

    def _check_terminate(self):
        self._phase_in("fmi2Terminate", INITIALIZATION, STEPPING)

    def _check_get(self, vrs):
        pass                                      # allowed in every phase but FAILED

    def _check_state(self, *args):
        if not self.can_save_state:
            raise FmiCallError(f"{type(self).__name__} cannot save or restore its FMU state "
                               "(canGetAndSetFMUstate = false)")

    # ------------------------------------------------------------------ FMI entry points
    def setup_experiment(self, start_time, stop_time, tolerance):
        return super().setup_experiment(start_time, stop_time, tolerance)

    def enter_initialization_mode(self):
        return super().enter_initialization_mode()

    def exit_initialization_mode(self):
        return super().exit_initialization_mode()

    def terminate(self):
        return super().terminate()

    def get_real(self, vrs):
        return super().get_real(vrs)

    def get_integer(self, vrs):
        return super().get_integer(vrs)

    def get_boolean(self, vrs):
        return super().get_boolean(vrs)

    def get_string(self, vrs):
        return super().get_string(vrs)

    def set_real(self, vrs, values):
        return super().set_real(vrs, values)

    def set_integer(self, vrs, values):
        return super().set_integer(vrs, values)

    def set_boolean(self, vrs, values):
        return super().set_boolean(vrs, values)

    def set_string(self, vrs, values):
        return super().set_string(vrs, values)

    def _get_fmu_state(self):
        state = {k: v for k, v in self.__dict__.items() if k not in _NOT_STATE}
        return _STATE_TAG + dump_state(state)

    def _set_fmu_state(self, state):
        if not isinstance(state, bytes) or not state.startswith(_STATE_TAG):
            raise FmiCallError("fmi2SetFMUstate: not a state of this FMU")
        self.__dict__.update(load_state(state[len(_STATE_TAG):]))

    # pythonfmu calls these two on the class, not the instance: they must never raise
    # (an exception there would be a fatal error without an instance to mark).  The state is
    # already bytes; a foreign byte string is refused by _set_fmu_state.
    @staticmethod
    def _fmu_state_to_bytes(state):
        return state if isinstance(state, bytes) else b""

    @staticmethod
    def _fmu_state_from_bytes(state):
        return bytes(state)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        _guard_methods(cls)


_CHECKS = {"setup_experiment": ("fmi2SetupExperiment", FmiGuard._check_setup),
           "enter_initialization_mode": ("fmi2EnterInitializationMode", FmiGuard._check_enter),
           "exit_initialization_mode": ("fmi2ExitInitializationMode", FmiGuard._check_exit),
           "do_step": ("fmi2DoStep", FmiGuard._check_step),
           "terminate": ("fmi2Terminate", FmiGuard._check_terminate),
           **{f"get_{t}": (f"fmi2Get{t.capitalize()}", FmiGuard._check_get)
              for t in ("real", "integer", "boolean", "string")},
           **{f"set_{t}": (f"fmi2Set{t.capitalize()}", FmiGuard._check_set)
              for t in ("real", "integer", "boolean", "string")},
           "_get_fmu_state": ("fmi2GetFMUstate", FmiGuard._check_state),
           "_set_fmu_state": ("fmi2SetFMUstate", FmiGuard._check_state)}
"""Per FMI entry point (method name): the FMI function's name and the guard's check."""
_guard_methods(FmiGuard)


class TableAccess(FmiGuard):
    """Mixin before ``Fmi2Slave`` (with the guard of :class:`FmiGuard`): call :meth:`_build_tables` at the end of ``__init__``;
    ``_ready()`` says whether the fast getters may be used (the core object exists)."""

    def _ready(self) -> bool:
        raise NotImplementedError

    def _register_parameters(self, parameters, make_setter) -> None:
        """Each declared parameter (``name``, ``unit``, ``default``, ``description``,
        ``integer``) as a fixed FMU parameter starting at its default; ``make_setter(prm)``
        gives the setter that checks the value."""
        for prm in parameters:
            setattr(self, prm.name, prm.default)
            kind = Integer if prm.integer else Real
            self.register_variable(kind(
                prm.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                start=prm.default, description=f"{prm.description} [{prm.unit}]", setter=make_setter(prm)))

    def _build_tables(self, fast: dict) -> None:
        """Per value reference: the getter (``fast[name]`` when given, else the registered
        getter cast to the FMI type) and the setter of each Real and Integer variable."""
        self._get_r, self._get_i, self._set_r, self._set_i = {}, {}, {}, {}
        for vr, v in self.vars.items():
            if isinstance(v, Real):
                get, put, cast = self._get_r, self._set_r, float
            elif isinstance(v, Integer):
                get, put, cast = self._get_i, self._set_i, int
            else:
                continue
            get[vr] = fast.get(v.name) or (lambda g=v.getter, c=cast: c(g()))
            if v.setter is not None:
                put[vr] = v.setter

    def _get(self, table, vrs, fallback):
        if self._ready():
            try:
                return [table[vr]() for vr in vrs]
            except KeyError:           # not of this type: pythonfmu's own error
                pass
        return fallback(vrs)

    def _set(self, table, vrs, values, fallback):
        for vr, value in zip(vrs, values):
            f = table.get(vr)
            if f is None:
                fallback([vr], [value])          # raises pythonfmu's error
            else:
                f(value)

    def get_real(self, vrs):
        return self._get(self._get_r, vrs, super().get_real)

    def get_integer(self, vrs):
        return self._get(self._get_i, vrs, super().get_integer)

    def set_real(self, vrs, values):
        self._set(self._set_r, vrs, values, super().set_real)

    def set_integer(self, vrs, values):
        self._set(self._set_i, vrs, values, super().set_integer)
