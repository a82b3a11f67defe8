"""Stand-in for the RFDI supervisor FMU (tests only): the supervisor's interface, a motor-side
PD that places the link by the spring, and one crude residual.

Reference: ``theta_ref`` (input) plus ``A sin(2 pi f t)`` [rad].  Torque command:
``tau_m = K_p (theta_m* - theta_m) - K_d omega_m`` [N m] with ``theta_m* = gamma theta_ref +
W l_c sin(theta_o) / (alpha k beta)`` (the spring carries the gravity torque), ``omega_m`` the
backward difference of ``theta_m``, ``gamma = alpha / beta``.  Residual ``r1 = theta_m - gamma theta_o - x / beta``
[rad] (zero up to quantisation while the sensors agree); ``|r1| > thr1`` latches ``mode = 2`` (estop, zero torque)
and ``isolated = 1`` (and the holding brake, output ``brake`` = 1).
"""
import math

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.variables import Integer, Real

C, V, I = Fmi2Causality, Fmi2Variability, Fmi2Initial


class StandIn_Supervisor(Fmi2Slave):
    description = "test stand-in for the RFDI supervisor (PD on theta_o, one residual)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=6.0, step_size=1e-3)
        for name in ("theta_m", "theta_o", "x", "theta_ref"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=C.input, variability=V.continuous, start=0.0))
        for name, value in (("A", 0.3), ("f", 0.5), ("K_p", 0.4), ("K_d", 0.0056), ("alpha_k", 0.03 * 25000.0), ("beta", 0.0006366197723675814),
                            ("gamma", 0.03 / 0.0006366197723675814),
                            ("W_lc", 14.7 * 0.15), ("thr1", 0.05)):
            setattr(self, name, value)
            self.register_variable(Real(name, causality=C.parameter, variability=V.fixed, start=value))
        for name in ("tau_m", "r1"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=C.output, variability=V.continuous, initial=I.exact, start=0.0))
        for name in ("mode", "isolated", "alarm1", "brake"):
            setattr(self, name, 0)
            self.register_variable(Integer(name, causality=C.output, variability=V.discrete, initial=I.exact, start=0))
        self._last = None

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        omega = 0.0 if self._last is None else (self.theta_m - self._last) / step_size
        self._last = self.theta_m
        self.r1 = self.theta_m - self.gamma * self.theta_o - self.x / self.beta
        if abs(self.r1) > self.thr1:
            self.alarm1 = 1
            if self.mode == 0:
                self.mode, self.isolated = 2, 1
        if self.mode == 2:
            self.tau_m, self.brake = 0.0, 1
        else:
            ref = self.theta_ref + self.A * math.sin(2 * math.pi * self.f * t)
            target = self.gamma * ref + self.W_lc * math.sin(self.theta_o) / (self.alpha_k * self.beta)
            self.tau_m = self.K_p * (target - self.theta_m) - self.K_d * omega
        return True
