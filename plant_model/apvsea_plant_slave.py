"""pythonfmu slave of the APVSEA plant: maps FMI variables onto :class:`APVSEAPlant`, no physics.

Variables are generated from the declarations in :mod:`plant_model.parameters` and
:mod:`plant_model.faults`.  Units are given in each description (pythonfmu 0.7 has no unit
attribute).

``get_real`` / ``get_integer`` / ``set_real`` / ``set_integer`` are pythonfmu's, without its
per-call type checks and getter chains: a table per value reference built once (outputs read
the plant directly); a value reference of the wrong type or unknown goes through pythonfmu's
own code, so it fails with the same error.
"""
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Integer, Real

from plant_model.faults import FAULT_INPUTS
from common.slave_table import TableAccess
from plant_model.outputs import OUTPUTS
from plant_model.parameters import PARAMETERS, ParameterError
from plant_model.plant import APVSEAPlant, InputError

C, V, I = Fmi2Causality, Fmi2Variability, Fmi2Initial
_FAULT_NAMES = tuple(f.name for f in FAULT_INPUTS)

class APVSEA_Plant(TableAccess, Fmi2Slave):
    author = "apvsea-rfdi"
    description = ("APVSEA actuator (Cheng & Huang): motor 01, timing belt 01, ball screw, series "
                   "spring, timing belt 02, output link; sensors and fault inputs. SI units.")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=6.0, step_size=1e-3)
        self._plant = None
        self._register_parameters(PARAMETERS, self._param_setter)
        self.theta_o_start = 0.0
        self.register_variable(Real("theta_o_start", causality=C.parameter, variability=V.fixed,
                                    description="initial output-link angle, at static equilibrium [rad]",
                                    setter=self._param_setter(None, "theta_o_start")))
        for name, desc in (("tau_m", "motor-01 torque command [N m]"),
                           ("tau_h", "human torque on the output link [N m]"),
                           ("tau_ext", "unexpected external torque on the output link [N m]")):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=C.input, variability=V.continuous, start=0.0,
                                        description=desc))
        self.brake = 0
        self.register_variable(Integer("brake", causality=C.input, variability=V.discrete, start=0,
                                       description="holding brake on motor 01: 0 released, 1 engaged "
                                       "(spring-applied, power-off; holding torque tau_brake)",
                                       setter=self._brake_setter))
        for f in FAULT_INPUTS:
            setattr(self, f.name, 0)
            modes = "; ".join(f"{k} {m}" for k, m in f.modes.items())
            self.register_variable(Integer(f.name, causality=C.input, variability=V.discrete, start=0,
                                           description=f"fault mode of {f.component}: {modes}",
                                           setter=self._fault_setter(f)))
        for name, unit, desc in OUTPUTS:
            self.register_variable(Real(name, causality=C.output, variability=V.continuous,
                                        initial=I.exact, description=f"{desc} [{unit}]",
                                        getter=self._output_getter(name)))
        self._build_tables(self._fast_outputs())

    def _fast_outputs(self):
        """Getters of the outputs that read ``self._plant`` (which must exist) directly; the
        others keep their registered getter."""
        out = {}
        for i, name in enumerate(("theta_m", "theta_o", "x")):
            out[name] = lambda i=i: float(self._plant.readings[i])
        for i, name in enumerate(("theta_m_true", "omega_m_true", "theta_o_true", "omega_o_true", "x_true")):
            out[name] = lambda i=i: float(self._plant.X[i])
        out["F_true"] = lambda: float(self._plant.spring_force())
        out["energy_true"] = lambda: float(self._plant.energy())
        return out

    def _ready(self) -> bool:
        return self._plant is not None

    # -------------------------------------------------------------- variable plumbing
    def _param_setter(self, prm, name=None):
        def set_(value):
            if prm is not None:
                try:
                    value = prm.check(value)
                except ParameterError as e:
                    self.log(str(e), Fmi2Status.error)
                    raise
            setattr(self, name or prm.name, value)
            self._plant = None
        return set_

    def _fault_setter(self, f):
        def set_(value):
            try:
                setattr(self, f.name, f.check(value))
            except ValueError as e:
                self.log(str(e), Fmi2Status.error)
                raise
        return set_

    def _brake_setter(self, value):
        if value not in (0, 1):
            msg = f"input brake: {value!r} is not 0 (released) or 1 (engaged)"
            self.log(msg, Fmi2Status.error)
            raise ValueError(msg)
        self.brake = int(value)

    def plant(self) -> APVSEAPlant:
        """The plant for the current parameters (rebuilt after a parameter changes)."""
        if self._plant is None:
            params = {prm.name: getattr(self, prm.name) for prm in PARAMETERS}
            try:
                self._plant = APVSEAPlant(params, theta_o0=self.theta_o_start)
            except ParameterError as e:
                self.log(str(e), Fmi2Status.error)
                raise
        return self._plant

    def _output_getter(self, name):
        index = {"theta_m_true": 0, "omega_m_true": 1, "theta_o_true": 2, "omega_o_true": 3, "x_true": 4}
        sensors = {"theta_m": 0, "theta_o": 1, "x": 2}
        if name in sensors:
            i = sensors[name]
            return lambda: self.plant().readings[i]
        if name in index:
            i = index[name]
            return lambda: float(self.plant().X[i])
        if name == "F_true":
            return lambda: self.plant().spring_force()
        if name == "tau_act_true":
            return self._applied_torque
        return lambda: self.plant().energy()

    def _applied_torque(self) -> float:
        plant = self.plant()
        plant.fault_cable = self.fault_cable
        return plant.applied_torque(self.tau_m) if plant.time == 0.0 else plant.tau_act

    # -------------------------------------------------------------- FMI calls
    def exit_initialization_mode(self):
        self.plant()

    def do_step(self, current_time, step_size):
        plant = self._plant if self._plant is not None else self.plant()
        for name in _FAULT_NAMES:
            setattr(plant, name, getattr(self, name))
        plant.brake = self.brake
        try:
            plant.step(step_size, self.tau_m, self.tau_h, self.tau_ext)
        except (InputError, FloatingPointError) as e:
            # pythonfmu turns the exception into fmi2Fatal (a False return would be fmi2Discard,
            # which invites the master to retry a step that can never succeed)
            self.log(f"t = {current_time:.6f} s: {e}", Fmi2Status.error)
            raise
        return True
