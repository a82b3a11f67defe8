"""pythonfmu slave of the single-axis model (:mod:`plant_model.axis`): the measured-data
workflow's ``--model axis`` as an FMU, so its extended model can be confirmed through FMI.

Parameters: ``m``, ``c``, ``k``, ``gain`` and every effect parameter as ``<effect>_<name>``
(e.g. ``coulomb_friction_Fc``); an effect is on when ``<effect>_on`` = 1.  Initial state
``y0`` [m], ``v0`` [m/s].  Input ``u``; outputs the measured position ``y`` (after backlash and
sensor delay) and the true ``y_true`` [m], ``v_true`` [m/s].  Each step holds ``u`` (ZOH) and
advances the axis by exactly :meth:`plant_model.axis.Axis.run`'s update.
"""
import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Integer, Real

from common.slave_table import FmiGuard
from plant_model.axis import EFFECTS, PARAMETERS, Axis, AxisParameterError

C, V, I = Fmi2Causality, Fmi2Variability, Fmi2Initial


class APVSEA_Axis(FmiGuard, Fmi2Slave):
    author = "apvsea-rfdi"
    description = "single mechanical axis m y'' + c y' + k y = gain u with optional effects (SI)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)
        self._axis = None
        for p in PARAMETERS:
            self._param(p.name, p.default, f"{p.description} [{p.unit}]")
        for e in EFFECTS.values():
            setattr(self, f"{e.name}_on", 0)
            self.register_variable(Integer(f"{e.name}_on", causality=C.parameter, variability=V.fixed,
                                           start=0, description=f"1: effect {e.name} ({e.location}) on",
                                           setter=self._setter(f"{e.name}_on")))
            for p in e.parameters:
                self._param(f"{e.name}_{p.name}", p.default, f"{e.name}: {p.description} [{p.unit}]")
        self._param("y0", 0.0, "initial position [m]")
        self._param("v0", 0.0, "initial velocity [m/s]")
        self.u = 0.0
        self.register_variable(Real("u", causality=C.input, variability=V.continuous, start=0.0,
                                    description="input [unit of u], held over each step"))
        self.y = self.y_true = self.v_true = 0.0
        for name, desc in (("y", "measured position [m]"), ("y_true", "true position [m]"),
                           ("v_true", "true velocity [m/s]")):
            self.register_variable(Real(name, causality=C.output, variability=V.continuous,
                                        initial=I.exact, description=desc))

    def _param(self, name, default, description):
        setattr(self, name, default)
        self.register_variable(Real(name, causality=C.parameter, variability=V.fixed, start=default,
                                    description=description, setter=self._setter(name)))

    def _setter(self, name):
        def set_(value):
            setattr(self, name, value)
            self._axis = None
        return set_

    def axis(self) -> Axis:
        """The validated axis for the current parameters (a bad value is logged and refused)."""
        if self._axis is None:
            effects = {e.name: {p.name: getattr(self, f"{e.name}_{p.name}") for p in e.parameters}
                       for e in EFFECTS.values() if getattr(self, f"{e.name}_on")}
            try:
                self._axis = Axis.from_dict({p.name: getattr(self, p.name) for p in PARAMETERS}, effects)
            except AxisParameterError as err:
                self.log(str(err), Fmi2Status.error)
                raise
            self._state = (np.array([self.y0]), np.array([self.v0]), np.array([self.y0]))
            self._u_hist = []
            self.y, self.y_true, self.v_true = self.y0, self.y0, self.v0
        return self._axis

    def exit_initialization_mode(self):
        self.axis()

    def do_step(self, current_time, step_size):
        axis = self.axis()
        if not np.isfinite(self.u):
            self.log(f"t = {current_time:.6f} s: input u = {self.u} is not finite", Fmi2Status.error)
            raise ValueError("input u is not finite")
        self._u_hist.append(self.u)
        tau = axis.effects.get("sensor_delay", {}).get("tau", 0.0)
        keep = int(tau / step_size) + 2
        del self._u_hist[:-keep]
        u_now = axis.delayed_input(np.array([self._u_hist[0]] * keep + self._u_hist), step_size)[-1]
        y, v, out = self._state
        res, self._state = axis.run(np.array([[u_now, u_now]]), step_size, y, v, out0=out, return_state=True)
        self.y, self.y_true, self.v_true = float(res[0, 1]), float(self._state[0][0]), float(self._state[1][0])
        return True
