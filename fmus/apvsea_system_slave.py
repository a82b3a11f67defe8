"""pythonfmu slave of the coupled APVSEA system: our master (:class:`cosim.Execution`) inside one
FMU, stepping the plant and supervisor FMUs bundled in its resources.

``resources/system.json`` (written by :func:`fmus.system_fmu.build_system_fmu`) names the inner
FMUs, the connections, the algorithm and its order, the communication step [s], and the
variables this FMU shows: every output of every component, every input no connection feeds
(the fault inputs and disturbance torques pass through), every parameter; named
``"component.variable"``.  One ``doStep`` of length ``H`` runs ``H / h`` steps of the inner
master (``h`` the inner step; ``H`` must be a multiple of it): :meth:`cosim.Execution.advance`,
the master's own step loop, in C where the compiled loop is available (:mod:`cosim.native`).  The host needs numpy, lxml and
fmpy (the inner master is built on fmpy).  The FMUs inside are named in ``system.json``
(``inside``) and in the modelDescription's description.

Outputs are read from the inner master's shared output arrays (``Execution.outputs``): a get
of outputs only is one ``numpy.take`` per call, planned once per list of value references
(a host reads the same list after every step), and nothing is recorded inside: the host
records what it reads.
"""
import json
import os

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

from common.slave_table import FmiGuard

_KINDS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_CAST = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class APVSEA_System(FmiGuard, Fmi2Slave):
    author = "apvsea-rfdi"
    can_save_state = False      # the inner FMUs' states are not saved: refused (FmiGuard)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        with open(os.path.join(self.resources, "system.json"), encoding="utf-8") as f:
            self._config = json.load(f)
        cfg = self._config
        self.description = cfg.get("description")   # names the FMUs inside (an instance attribute:
        # pythonfmu writes a class attribute over it)
        self._plans = {}        # (FMI type, value references) -> indices into the inner outputs
        self._output_of = {}    # value reference -> (FMI type, output name) of every output
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=cfg["stop_time"],
                                                    step_size=cfg["step"])
        self._values = {}       # value of each variable before the inner execution exists
        # parameters and inputs to set in the inner FMUs: the system's own defaults, then
        # whatever the host sets before initialisation
        self._changed = {f"{c}.{n}": v for c, values in cfg["parameters"].items() for n, v in values.items()}
        self._execution = None
        self._start_time = 0.0
        for v in cfg["variables"]:
            self._values[v["name"]] = _CAST[v["type"]](v["start"])
            kwargs = dict(causality=getattr(Fmi2Causality, v["causality"]),
                          variability=getattr(Fmi2Variability, v["variability"]),
                          description=v.get("description", ""),
                          getter=self._getter(v["name"], v["type"], v["causality"]))
            if v["causality"] == "output":
                kwargs["initial"] = Fmi2Initial.exact
            else:
                kwargs["setter"] = self._setter(v["name"], v["type"])
            self.register_variable(_KINDS[v["type"]](v["name"], start=self._values[v["name"]], **kwargs),
                                   nested=False)
        for vr, var in self.vars.items():
            if var.causality == Fmi2Causality.output:
                self._output_of[vr] = (type(var).__name__, var.name)

    # ------------------------------------------------------------------ fast output gets
    def _plan(self, type_name, vrs):
        """Indices into ``outputs[type_name]`` of the inner master for ``vrs``, or None
        unless every one is an output of that type (then pythonfmu's own get answers)."""
        ex = self._execution
        index = []
        for vr in vrs:
            kind, name = self._output_of.get(vr, (None, None))
            where = ex.output_index(name) if kind == type_name else None
            if where is None or where[0] != type_name:
                return None
            index.append(where[1])
        return np.array(index, dtype=np.intp)

    def _outputs(self, type_name, vrs):
        """Current values of the outputs ``vrs`` (all of ``type_name``) as Python numbers, or
        None when the slow path must answer (before initialisation, or not only outputs)."""
        ex = self._execution
        if ex is None:
            return None
        key = (type_name, tuple(vrs))
        plan = self._plans.get(key, False)
        if plan is False:
            plan = self._plans[key] = self._plan(type_name, key[1])
        if plan is None:
            return None
        return ex.outputs[type_name].take(plan).tolist()

    def get_real(self, vrs):
        values = self._outputs("Real", vrs)
        return super().get_real(vrs) if values is None else values

    def get_integer(self, vrs):
        values = self._outputs("Integer", vrs)
        return super().get_integer(vrs) if values is None else values

    def get_boolean(self, vrs):
        values = self._outputs("Boolean", vrs)      # held as int32 inside
        return super().get_boolean(vrs) if values is None else [v != 0 for v in values]

    # ------------------------------------------------------------------ variable plumbing
    def _getter(self, name, type_name, causality):
        def get():
            ex = self._execution
            if ex is None:
                return self._values[name]
            if causality == "output":
                t, i = ex.output_index(name)
                return ex.outputs[t][i]
            return ex.get_value(name)
        return get

    def _setter(self, name, type_name):
        cast = _CAST[type_name]

        def set_(value):
            value = cast(value)
            if self._execution is None:
                self._values[name] = value
                self._changed[name] = value
            else:
                self._call(self._execution.set_value, name, value)
        return set_

    def _call(self, fn, *args):
        """Call into the inner master; log its error (with the inner FMU's log, or a doStep
        after an inner FMU ended the run) and re-raise."""
        try:
            return fn(*args)
        except (RuntimeError, ValueError) as e:     # SimulationError is a RuntimeError
            self.log(str(e), Fmi2Status.error)
            raise

    def _advance(self, n: int):
        """``n`` inner steps: :meth:`cosim.Execution.advance` (the master's step loop, in C
        where it can be; its program is built once, the inner execution has no observers and
        no manipulators: the host records what it reads, inputs are set between doSteps); a
        terminate request of an inner FMU is logged as a warning."""
        ex = self._execution
        self._call(ex.advance, n)
        if ex.terminated_by is not None:
            self.log(f"{ex.terminated_by} asked to terminate the simulation in the step from "
                     f"t = {ex.time:.9g} s", Fmi2Status.warning)

    # ------------------------------------------------------------------ FMI calls
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start_time = float(start_time)

    def exit_initialization_mode(self):
        from cosim import Execution, GaussSeidel, System

        cfg = self._config
        parameters = {}
        for name, value in self._changed.items():
            component, _, var = name.partition(".")
            parameters.setdefault(component, {})[var] = value
        system = System(components={n: os.path.join(self.resources, f) for n, f in cfg["components"].items()},
                        connections=[tuple(c) for c in cfg["connections"]], parameters=parameters,
                        step=cfg["step"], start_time=self._start_time, name=cfg["name"])
        algorithm = GaussSeidel(cfg["order"]) if cfg["algorithm"] == "gauss-seidel" else cfg["algorithm"]
        self._execution = self._call(Execution, system, algorithm)
        self._call(self._execution.initialize)

    def do_step(self, current_time, step_size):
        ex = self._execution
        n = step_size / ex.step_size
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            self.log(f"communication step {step_size} s is not a multiple of the inner step "
                     f"{ex.step_size} s", Fmi2Status.error)
            raise ValueError("step size not a multiple of the inner step")
        if abs(current_time - ex.time) > 1e-6 * ex.step_size + 1e-12 * abs(current_time):
            self.log(f"doStep at t = {current_time} s, but the inner master is at {ex.time} s",
                     Fmi2Status.error)
            raise ValueError("doStep not at the current time")
        self._advance(round(n))
        return ex.terminated_by is None

    def terminate(self):
        if self._execution is not None:
            self._execution.close()
