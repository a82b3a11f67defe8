"""pythonfmu slave of the RFDI + FTC supervisor: maps FMI variables onto
:class:`rfdi_fmu.supervisor.Supervisor`, no diagnosis logic.

Parameters are generated from :mod:`rfdi_fmu.settings` (the plant's model and sensor
parameters under the plant's names, then the supervisor's tunables; those of
``settings.LATE`` after the outputs, so that adding them moved no value reference).  The supervisor's
control period is its parameter ``control_period`` (the DefaultExperiment's stepSize); a
communication step of another size is refused (fmi2Error, logged with the step and the
period); ``do_step(t, h)`` takes the inputs at
``t`` and leaves the outputs computed from them (the torque to apply over ``[t, t + h]``).
Units are given in each description (pythonfmu 0.7 has no unit attribute).

``get_real`` / ``get_integer`` / ``set_real`` / ``set_integer`` are pythonfmu's, without its
per-call type checks and getter chains: a table per value reference built once (outputs read
the supervisor's plain-float state directly); a value reference of the wrong type or unknown
goes through pythonfmu's own code, so it fails with the same error.
"""
import math

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Integer, Real

from common.slave_table import TableAccess
from rfdi_fmu.residuals import ARRS
from rfdi_fmu.settings import LATE, PARAMETERS, ParameterError
from rfdi_fmu.supervisor import Supervisor

C, V, I = Fmi2Causality, Fmi2Variability, Fmi2Initial
_UNITS = ("N m", "N", "rad", "N m")

INPUTS = (
    ("theta_m", "motor-01 encoder reading [rad]"),
    ("theta_o", "output-link encoder reading [rad]"),
    ("x", "potentiometer reading of the spring compression [m]"),
    ("theta_ref", "output-link reference angle [rad] (ignored when ref_internal = 1)"),
    ("tau_applied", "motor torque the host's controller commands over the coming step [N m] "
     "(used by ARR4 when monitor_only = 1)"),
)


def _fast_outputs(slave):
    """Per output name, a getter without arguments reading ``slave._sup`` (which must exist):
    the values :func:`_outputs` computes, from the supervisor's plain-float state."""
    out = {"tau_m": lambda: slave._sup.tau, "theta_ref_used": lambda: slave._sup.theta_ref,
           "mode": lambda: slave._sup.mode, "isolated": lambda: slave._sup.isolated,
           "candidates": lambda: slave._sup.isolator.candidates, "brake": lambda: slave._sup.brake}
    for i in range(len(ARRS)):
        out[f"r{i + 1}"] = lambda i=i: slave._sup.r_values[i]
        out[f"thr{i + 1}"] = lambda i=i: slave._sup.active_values[i]
        out[f"alarm{i + 1}"] = lambda i=i: slave._sup.alarm_values[i]
        out[f"doubt{i + 1}"] = lambda i=i: slave._sup.decision.doubt_state[i]
        out[f"cusum{i + 1}"] = lambda i=i: slave._sup.decision.cusum_state[i]
    return out


def _outputs():
    out = [("tau_m", Real, V.continuous, "motor-01 torque command [N m]", lambda s: s.tau),
           ("theta_ref_used", Real, V.continuous, "reference the link controller follows (the input or "
            "the internal sine) [rad]", lambda s: s.theta_ref),
           ("mode", Integer, V.discrete, "supervisor mode: 0 normal, 1 zgc, 2 estop", lambda s: s.mode),
           ("isolated", Integer, V.discrete, "isolated component: 0 none, 1 motor_encoder, 2 link_encoder, "
            "3 potentiometer, 4 timing_belt, 5 cable, 6 external_force, -1 unmatched pattern",
            lambda s: s.isolated),
           ("candidates", Integer, V.discrete, "components still consistent with the evidence, bitmask: "
            "bit i-1 set = component i of 'isolated' (1 motor_encoder ... 6 external_force); 0 before an alarm",
            lambda s: s.candidates),
           ("brake", Integer, V.discrete, "holding brake command to the plant: 1 engaged (emergency stop), "
            "0 released", lambda s: s.brake)]
    for i, name in enumerate(ARRS):
        u = _UNITS[i]
        out += [(f"r{i + 1}", Real, V.continuous, f"residual of {name} [{u}]", lambda s, i=i: float(s.r[i])),
                (f"thr{i + 1}", Real, V.continuous, f"threshold of {name} (active policy) [{u}]",
                 lambda s, i=i: float(s.active_thresholds()[i])),
                (f"alarm{i + 1}", Integer, V.discrete, f"alarm of {name} (0/1)", lambda s, i=i: int(s.alarms[i])),
                (f"doubt{i + 1}", Real, V.discrete, f"doubt index of {name} (eq. 18) [samples]",
                 lambda s, i=i: float(s.doubt[i])),
                (f"cusum{i + 1}", Real, V.discrete, f"CUSUM statistic of {name} on |r|/a [1]",
                 lambda s, i=i: float(s.cusum[i]))]
    return out


INPUT_WARNINGS = {
    "theta_m": "the motor encoder's reading is taken as failed (latched, the last valid value held)",
    "theta_o": "the link encoder's reading is taken as failed (latched, the last valid value held)",
    "x": "the potentiometer's reading is taken as failed (latched, the last valid value held)",
    "theta_ref": "ignored: the previous reference is kept",
    "tau_applied": "in monitor mode the host's torque is lost (latched): the recommendation is the stop",
}
"""What the supervisor makes of a non-finite input (logged once per input as a warning)."""


class RFDI_Supervisor(TableAccess, Fmi2Slave):
    author = "apvsea-rfdi"
    description = ("RFDI + FTC supervisor of the APVSEA (Cheng & Huang): bond-graph residuals, adaptive "
                   "thresholds, doubt index / CUSUM, fault isolation, nominal / zero-gravity / stop control. SI units.")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        period = next(p.default for p in PARAMETERS if p.name == "control_period")
        # stop = 1000 periods: without a step option fmpy doubles the DefaultExperiment's stepSize
        # until a run has at most 1000 steps, so a bare `fmpy simulate` steps at the period
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=1000 * period, step_size=period)
        self._sup = None
        self._warned = set()
        self._register_parameters([p for p in PARAMETERS if p.name not in LATE], self._param_setter)
        for name, desc in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=C.input, variability=V.continuous, start=0.0,
                                        description=desc))
        self.command = 0
        self.register_variable(Integer("command", causality=C.input, variability=V.discrete, start=0,
                                       description="operator command: 0 run the task, 1 motor off and brake "
                                       "released (the user moves the link), 2 hand guiding under ZGC",
                                       setter=self._command_setter))
        for name, kind, var, desc, get in _outputs():
            self.register_variable(kind(name, causality=C.output, variability=var, initial=I.exact,
                                        description=desc, getter=self._getter(get)))
        self._register_parameters([p for p in PARAMETERS if p.name in LATE], self._param_setter)
        self._build_tables(_fast_outputs(self))

    def _ready(self) -> bool:
        return self._sup is not None

    def _param_setter(self, prm):
        def set_(value):
            try:
                value = prm.check(value)
            except ParameterError as e:
                self.log(str(e), Fmi2Status.error)
                raise
            setattr(self, prm.name, value)
            self._sup = None
        return set_

    def _command_setter(self, value):
        if value not in (0, 1, 2):
            msg = f"input command: {value!r} is not 0 (task), 1 (motor off) or 2 (hand guiding)"
            self.log(msg, Fmi2Status.error)
            raise ValueError(msg)
        self.command = int(value)

    def _getter(self, get):
        return lambda: get(self.supervisor())

    def supervisor(self) -> Supervisor:
        """The supervisor for the current parameters (rebuilt after a parameter changes)."""
        if self._sup is None:
            self._sup = Supervisor({prm.name: getattr(self, prm.name) for prm in PARAMETERS})
            self._warned = set()
        return self._sup

    def exit_initialization_mode(self):
        self.supervisor()

    def do_step(self, current_time, step_size):
        sup = self._sup or self.supervisor()
        if abs(sup.period - step_size) > 1e-9 * sup.period:
            msg = (f"t = {current_time:.6f} s: communication step {step_size} s refused: the supervisor is made "
                   f"for its control_period {sup.period} s (filters, thresholds and gains); step at "
                   f"{sup.period} s or set control_period")
            self.log(msg, Fmi2Status.error)
            raise ValueError(msg)
        sup.command = self.command
        self._warn_inputs(current_time)
        sup.step(self.theta_m, self.theta_o, self.x, self.theta_ref, current_time, self.tau_applied)
        return True

    def _warn_inputs(self, t: float) -> None:
        """A non-finite input, logged once per input with what the supervisor makes of it
        (:data:`INPUT_WARNINGS`; the compiled FMU's glue logs the same)."""
        try:
            total = self.theta_m + self.theta_o + self.x + self.theta_ref + self.tau_applied
            if total - total == 0.0:          # a finite sum proves every input finite (the step's hot path)
                return
        except TypeError:
            pass
        for name, what in INPUT_WARNINGS.items():
            v = getattr(self, name)
            try:
                finite = math.isfinite(float(v))
            except (TypeError, ValueError):
                finite = False
            if not finite and name not in self._warned:
                self._warned.add(name)
                if name == "tau_applied" and not self._sup.monitor_only:
                    continue
                self.log(f"{self.instance_name}: t = {t:.6f} s: input '{name}' is {v}: {what}", Fmi2Status.warning)
