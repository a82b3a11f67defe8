"""The RFDI + FTC supervisor: residuals, thresholds, decision, isolation, controller switching.

``Supervisor(params, period).step(theta_m, theta_o, x, theta_ref) -> tau_m`` once per control
period [s] with the sensor readings (motor angle [rad], link angle [rad], spring compression
[m]) and the link reference [rad]; returns the motor torque command [N m] for the next
period.  After the call: ``mode`` (0 normal, 1 zgc, 2 estop), ``isolated`` (0 none, 1..6 the
component in :data:`plant_model.faults.COMPONENTS` order, -1 alarm pattern matching no single
fault), ``r``, ``thresholds``, ``alarms``, ``doubt``, ``cusum`` (arrays over ARR1..ARR4).

FTC (table II): normal -> zgc for the motor encoder, link encoder, potentiometer or external
force; normal -> estop for the timing belt, the cable or an unmatched pattern.  Latched: the
mode never returns to normal; decision and isolation are frozen at the switch (alarms,
doubt and CUSUM hold their values; residuals and thresholds keep being computed).

Bad input: a reading that is not finite, or outside what its sensor can report (encoders:
the 32-bit counter range; potentiometer: beyond its range by more than one count), marks
that sensor failed at once (latched) and its last valid value is held in the filters.  In
normal mode this isolates the sensor and switches to ZGC without it; with two failed sensors,
or a non-finite torque, the supervisor stops (zero torque).  A non-finite reference (or one
beyond the link encoder's range) holds the last valid one.  ``step`` never raises on sensor values; the torque is always finite
and ``|tau_m| <= tau_limit``.

Sensor substitution in ZGC (eqs. 20-21): link encoder failed -> ``th_o = (beta th_m - x)/alpha``;
potentiometer failed -> ``x = beta th_m - alpha th_o``; the compression rate comes from the
encoders (``beta w_m - alpha w_o``) unless one of them failed, then from the potentiometer.
Encoder readings (floor quantisation) are used at mid-count, ``theta + pi/cpr``.

Speed: the per-sample arithmetic runs on plain floats.  ``residuals`` (filter, channel vector,
term matrix), ``thresholds_model`` and ``rates`` define the filters and relations; the
generated straight-line code of :func:`rfdi_fmu._arrs.fused_fdi` (residual filter, residuals,
adaptive thresholds; its ``evaluate`` on the first sample) and
:meth:`Differentiator.scalar_stepper` (rate filter) carry the state (``residuals.filter`` is
never stepped; ``_fdi_state()`` gives the current state).  No numpy/BLAS product anywhere in
the numbers: every sum left to right, so the results are the same bits on every CPU and in the
compiled supervisor (docs/rfdi.md, "No BLAS in the supervisor").
"""
from __future__ import annotations

import functools
import math
from typing import Mapping

import numpy as np

from common.names import COMPONENTS, ESTOP, MODES, NORMAL, SENSORS, STRATEGY, UNMATCHED, ZGC, isolated_label

from . import _arrs
from . import controllers as ctl
from .change_test import LAG_MAX, ChangeTest
from .decision import Decision
from .align import Align
from .force_test import ForceTest
from .differentiator import Differentiator
from .residuals import ARRS, CHANNELS, Residuals, slot
from .settings import resolve
from .isolation import MultipleModel
from .thresholds import Thresholds

N_SENSORS = len(SENSORS)
MAX_COMMANDS = 11
"""Capacity of the delay line: ``torque_delay`` <= 10 (rfdi_fmu.settings)."""
if len(ARRS) != 4:
    raise ImportError("the supervisor's step is written for 4 ARRs")
STOP_COMPONENTS = {c for c, mode in STRATEGY.items() if mode == MODES[ESTOP]}
TASK, MOTOR_OFF, HAND_GUIDING = 0, 1, 2
"""Operator commands (input ``command``): run the task (follow the reference), motor off
with the brake released (the user moves the link), hand guiding under ZGC.  They choose the
controller in normal mode; fault detection runs on, and a fault's reaction (table II) wins."""
TAU = CHANNELS.index("tau_cmd")
DELAY_LLR = 20.0
"""Log-likelihood ratio that switches the detected torque delay (docs/rfdi.md, masters): far
beyond a white residual's ln 100, since the filtered r4 is correlated over its filter's ~20
samples; reached within 50 samples after the warm-up on a held link, 10 on a moving one."""
DELAY_LOCK = 200.0
"""Log-likelihood ratio at which the detected delay is final: within 0.2 s after the warm-up
(held link, our rig and one 12 % off it; a moving link: within 30 ms)."""


class Supervisor:
    def __init__(self, params: Mapping[str, float] | None = None, period: float | None = None):
        p = resolve(params)
        period = p["control_period"] if period is None else period
        if not period > 0.0:
            raise ValueError(f"period {period} s: must be > 0")
        self.params = p
        self.period = float(period)
        self.residuals = Residuals(p, self.period)
        self.thresholds_model = Thresholds(p, self.residuals)
        self.decision = Decision(p, len(ARRS))
        stop = {COMPONENTS.index(c) for c in STOP_COMPONENTS}
        self.isolator = MultipleModel(p, self.period, stop, lookback=round(10.0 / p["fdi_cutoff"] / self.period) + 40,
                                      min_wait=round(p["isolation_window"] / self.period),
                                      max_wait=max(1, round(p["isolation_wait"] / self.period)))
        self.pid = ctl.CompressionPID(p, self.period)
        self.reference = ctl.SineReference(p["ref_amplitude"], p["ref_frequency"], p["ref_ramp"])
        self.rates = Differentiator(2, p["ctrl_cutoff"], self.period, ("foh",) * 4)
        cpr = (p["enc_m_cpr"], p["enc_o_cpr"])
        self.half_count = (math.pi / cpr[0], math.pi / cpr[1], 0.0)
        self.limits = (2.0 ** 31 * 2 * math.pi / cpr[0], 2.0 ** 31 * 2 * math.pi / cpr[1],
                       p["pot_range"] * (1.0 + 2.0 / (1 << int(p["pot_bits"]))))
        self.warmup = round(10.0 / p["fdi_cutoff"] / self.period)
        self.failed = [False, False, False]
        self.held = [0.0, 0.0, 0.0]
        self.unchanged = [0, 0, 0]
        self.last_raw = [math.nan] * 3
        self.theta_ref = 0.0
        delay = int(p["torque_delay"])
        self.delay_auto = delay < 0
        """``torque_delay`` = -1: the master's delay (0 or 1 sample) is detected (:meth:`_delay`)."""
        self.n_commands = 2 if self.delay_auto else delay + 1
        self.commands = [0.0] * MAX_COMMANDS
        """The delay line: ``commands[0]`` acted over the period that just ended (first ``n_commands``)."""
        self.torque_delay = 0 if self.delay_auto else delay
        # delay detection: H[tau(k-2) - tau(k-1)] through the residual filter's zoh discretisation
        # (ARR4's coefficient of tau is 1), and its correlation with r4 before the first alarm
        d = Differentiator(3, p["fdi_cutoff"], self.period, ("zoh",))
        self._dphi = tuple(float(v) for v in d.phi.ravel())
        self._dgn = tuple(float(v) for v in d.g_now[:, 0])
        self._dz = [0.0, 0.0, 0.0]
        self.delay_rr = self.delay_rh = self.delay_hh = 0.0
        self.delay_n = 0
        self.delay_locked = False
        self.monitor_only = bool(p["monitor_only"])
        self._change_on = bool(p["change_test"])
        """``change_test`` = 1: the pose-referenced kinematic change test (rfdi_fmu.change_test)."""
        self.change = ChangeTest(p, self.period)
        if self.change.lag > LAG_MAX:
            raise ValueError(f"pot_delay {p['pot_delay']} s is {self.change.lag} control periods of {self.period} s: "
                             f"the change test aligns at most {LAG_MAX}; lower pot_delay or raise control_period")
        self.align = Align(p, self.period)
        """The fault detection's readings at the potentiometer's instant (``pot_delay``)."""
        self._align_on = self.align.lag > 0
        self.change_alarm = 0
        """1 once the change test alarmed (reported as ARR2's alarm at that sample)."""
        self.change_time = math.nan
        self._force_on = bool(p["force_test"])
        """``force_test`` = 1: the pose-referenced torque change test on ARR1 (rfdi_fmu.force_test)."""
        self.force = ForceTest(p, self.period)
        iso = self.isolator        # the residual filter's first-order-hold discretisation
        for i in range(9):
            self.force.phi[i] = iso.phi[i]
        for i in range(3):
            self.force.gp[i] = iso.gp_foh[i]
            self.force.gn[i] = iso.gn_foh[i]
        self.force.prepare()
        self.force_alarm = 0
        """1 once the torque change test alarmed (reported as ARR1's alarm at that sample)."""
        self.force_time = math.nan
        self.torque_failed = False
        self.tau_applied = 0.0
        self.k = 0
        self.mode = NORMAL
        self.isolated = 0
        self.switch_time = math.nan
        self.first_alarm_time = math.nan
        self.tau = 0.0
        self.command = 0
        self.overspeed_time = math.nan
        self._omega_stop = p["omega_stop"]
        self._overspeed_samples = round(p["overspeed_time"] / self.period)
        self._overspeed = 0
        # per-sample state as plain floats (``r``, ``thresholds``, ``alarms`` give numpy arrays)
        self._floor = tuple(float(v) for v in self.thresholds_model.floor)
        self._constant = tuple(float(v) for v in self.thresholds_model.constant)
        self.r_values = (0.0,) * len(ARRS)
        self._thr = self._floor
        self.active_values = self._constant if self.decision.policy == 0 else self._thr
        self.alarm_values = (0,) * len(ARRS)
        # the per-sample arithmetic, fused: residual filter + residuals + adaptive thresholds
        # (generated, rfdi_fmu._arrs.fused_fdi) and the controllers' rate filter
        flt = self.residuals.filter
        self._fdi_load, self._fdi_step, self._fdi_state, self._fdi_evaluate = _arrs.fused_fdi(
            p, flt.phi, flt.g_prev, flt.g_now, self.thresholds_model.floor)
        self._fdi_started = False
        self._tau_coef = float(self.residuals.R[len(ARRS) - 1][slot(TAU, 0, True)])
        """ARR4's coefficient of the torque (1): the first sample's torque at rest."""
        self._rates = self.rates.scalar_stepper(1)
        self._decide = functools.partial(self.decision.update_fn, self.decision)   # Decision.update
        self._ref_internal = bool(p["ref_internal"])
        self._tau_limit = p["tau_limit"]
        self._beta, self._alpha = p["beta"], p["alpha"]
        self._x_ref = ctl.CompressionReference(p, self.period)
        self._dg_tau = float(p["delta_g_tau"])
        self._policy = self.decision.policy
        self._stop_code = [int(c in STOP_COMPONENTS) for c in COMPONENTS]
        """Per component (1..6 at index 0..5): 1 if its fault needs the emergency stop (table II)."""
        self._raw = [0.0, 0.0, 0.0]

    @property
    def r(self) -> np.ndarray:
        return np.array(self.r_values)

    @property
    def thresholds(self) -> np.ndarray:
        return np.array(self._thr)

    @property
    def alarms(self) -> np.ndarray:
        return np.array(self.alarm_values, dtype=int)

    # ------------------------------------------------------------------ helpers
    @property
    def doubt(self) -> np.ndarray:
        return self.decision.doubt

    @property
    def cusum(self) -> np.ndarray:
        return self.decision.cusum

    @property
    def time(self) -> float:
        """Time of the last sample [s]."""
        return (self.k - 1) * self.period

    def _readings(self, values) -> int:
        """The valid readings into ``held`` (the last valid value for failed sensors); returns the
        first sensor that failed just now (-1: none)."""
        first = -1
        failed, held, unchanged, last_raw = self.failed, self.held, self.unchanged, self.last_raw
        for i, v in enumerate(values):
            try:
                v = float(v)
            except (TypeError, ValueError):
                v = math.nan
            lim = self.limits[i]
            if not failed[i] and not -lim <= v <= lim:      # not finite, or beyond the sensor
                failed[i] = True
                if first < 0:
                    first = i
            unchanged[i] = unchanged[i] + 1 if v == last_raw[i] else 0
            last_raw[i] = v
            if not failed[i]:
                held[i] = v + self.half_count[i]
        return first

    def _switch(self, component: int) -> None:
        """Leave normal mode for ``component`` (1..6 or UNMATCHED), table II."""
        self.isolated = component
        self._iso_decide(component)
        if 1 <= component <= N_SENSORS:
            self.failed[component - 1] = True
        self.mode = ESTOP if (component == UNMATCHED or self._stop_code[component - 1]) else ZGC
        self.switch_time = self.time
        self._check_sensors()

    def _check_sensors(self) -> None:
        if self.mode == ZGC and sum(self.failed) > 1:
            self.mode = ESTOP

    # ------------------------------------------------------------------ step
    def step(self, theta_m: float, theta_o: float, x: float, theta_ref: float = 0.0,
             t: float | None = None, tau_applied: float = 0.0) -> float:
        """One control period; returns the motor torque command [N m] (see the module doc).
        ``tau_applied`` [N m]: the torque the host commands over the coming period, used by
        ARR4 instead of the supervisor's own command when ``monitor_only``.  ``t`` [s]: the
        sample's time (None: ``(k - 1) period``).  Values that are not numbers count as NaN."""
        now = math.nan if t is None else float(t)
        try:
            ref = float(theta_ref)
        except (TypeError, ValueError):
            ref = math.nan
        try:
            applied = float(tau_applied)
        except (TypeError, ValueError):
            applied = math.nan
        raw = self._raw
        raw[0], raw[1], raw[2] = theta_m, theta_o, x          # converted (or NaN) by _readings
        return self._step(ref, now, applied)

    def _step(self, theta_ref: float, t: float, tau_applied: float) -> float:
        """:meth:`step` on numbers (the readings in ``_raw``; ``t`` NaN: not given), in the subset
        that codegen/pyc.py translates (the compiled supervisor's ``Supervisor_step``)."""
        self.k += 1
        now = (self.k - 1) * self.period if t != t else t
        first = self._readings(self._raw)
        held = self.held
        th_m, th_o, xs = held[0], held[1], held[2]
        if self._ref_internal:
            ref = self.reference(now)[0]
        else:
            lim = self.limits[1]
            ref = theta_ref if -lim <= theta_ref <= lim else self.theta_ref      # finite and in range
        self.theta_ref = ref
        if first >= 0:
            if self.mode == NORMAL:
                self._switch(first + 1)
            self._check_sensors()

        # the fault detection's encoders and torques at the potentiometer's instant (rfdi_fmu.align)
        fm, fo, older, newer = th_m, th_o, self.commands[0], self.commands[1]
        if self._align_on:
            self.align.push(th_m, th_o, older, newer)
            fm, fo, older, newer = self.align.value(0), self.align.value(1), self.align.value(2), self.align.value(3)
        if self.delay_auto:
            applied = self._delay_step(fm, fo, xs, older, newer)
        else:
            applied = older
            self._residuals(fm, fo, xs, applied)
        if self._force_on and self.mode == NORMAL and self.force_alarm == 0 and self.k <= self.warmup:
            self.force.step(fo, xs, 0)                  # its filter runs from the first sample
        if self.mode == NORMAL and self.k > self.warmup:
            alarms = self._decide(self.r_values, self._thr, self._constant)
            a0, a1, a2, a3 = alarms[0] != 0, alarms[1] != 0, alarms[2] != 0, alarms[3] != 0
            self.alarm_values = (1 if a0 else 0, 1 if a1 else 0, 1 if a2 else 0, 1 if a3 else 0)
            alarm = a0 or a1 or a2 or a3
            if self._change_on and not alarm and self.change_alarm == 0 and not self._iso_active():
                if self.change.step(th_m, th_o, xs) != 0:
                    # the kinematics changed since an earlier block: ARR2's relation, so the
                    # isolation rejects the candidates that keep r2 (cable, external force)
                    self.change_alarm = 1
                    self.change_time = now
                    self.alarm_values = (self.alarm_values[0], 1, self.alarm_values[2], self.alarm_values[3])
                    alarm = True
            if self._force_on and self.force_alarm == 0:
                armed = 1 if not alarm and not self._iso_active() else 0
                if self.force.step(fo, xs, armed) != 0:
                    # ARR1's relation changed beyond the hand's swing and the tolerances' share:
                    # the isolation rejects the candidates that keep r1 (motor encoder, belt, cable)
                    self.force_alarm = 1
                    self.force_time = now
                    self.alarm_values = (1, self.alarm_values[1], self.alarm_values[2], self.alarm_values[3])
                    alarm = True
            if alarm and math.isnan(self.first_alarm_time):
                self.first_alarm_time = now
            if self._iso_active():
                result = self._iso_update(fm, fo, xs, applied)
                if result != 0:
                    self._switch(result)
            else:
                self._iso_record(fm, fo, xs, applied)
                if alarm:
                    self._iso_start()

        rates = self._rates(th_m, th_o, xs, ref)
        tau = self._control(th_m, th_o, xs, ref, rates)
        if not math.isfinite(tau):
            self.mode = ESTOP
            tau = 0.0
        lim = self._tau_limit
        tau = min(max(tau, -lim), lim)
        self.tau = tau
        command = self._applied(tau_applied) if self.monitor_only else tau
        n = self.n_commands
        c = self.commands
        if n == 2:
            c[0] = c[1]
        else:
            for i in range(n - 1):
                c[i] = c[i + 1]
        c[n - 1] = command
        return tau

    # ------------------------------------------------------------------ the isolator
    # (the C calls the translated MultipleModel directly: codegen.supervisor_c.EXTERNS)
    def _iso_active(self) -> bool:
        return self.isolator.active

    def _iso_record(self, th_m, th_o, xs, applied) -> None:
        self.isolator.record(th_m, th_o, xs, applied, self.r_values, self._thr, self.decision.cusum_state,
                             self.unchanged)

    def _iso_start(self) -> None:
        self.isolator.start(self.alarm_values)

    def _iso_update(self, th_m, th_o, xs, applied) -> int:
        """The isolator's decision this sample: 0 undecided, else the component code."""
        return self.isolator.update(th_m, th_o, xs, applied, self.r_values, self._thr, self.decision.cusum_state,
                                    self.unchanged, self.alarm_values)

    def _iso_decide(self, component) -> None:
        self.isolator.decide_external(component)

    def _fdi_start(self, th_m, th_o, xs, sin_th_o, tau) -> None:
        """The residual filter in steady state at this sample (derivatives 0)."""
        u = [th_m, th_o, xs, sin_th_o, tau]
        zero = [0.0] * len(CHANNELS)
        self._fdi_load([u, zero, zero], u)

    def _delay_step(self, th_m, th_o, xs, older, newer) -> float:
        """Residuals with the master's torque delay detected; returns the torque paired with
        this sample.  Both hypotheses at once: the fused residuals take the previous command
        (delay 0, Gauss-Seidel); with delay 1 (Jacobi) r4 differs by exactly ``H[e]``,
        ``e = tau(k-2) - tau(k-1)`` (ARR4 is linear in the torque, coefficient 1), and its
        threshold by at most ``delta_g_tau |H[e]|``.  In normal mode, after the warm-up and
        before the first alarm, the sums of squared r4 under each hypothesis, ``S0`` and ``S1``,
        over the ``n`` samples so far give the log-likelihood ratio ``n/2 ln(S0/S1)`` (Gaussian
        residual of unknown variance); beyond ``+DELAY_LLR`` the delay is 1, below
        ``-DELAY_LLR`` it is 0, in between it stays (0 at the start); once ``|llr|`` reaches
        ``DELAY_LOCK`` the delay is final (a fault's residual, before it alarms, cannot move it).
        ``older``, ``newer``: ``commands[0]``, ``commands[1]`` (of ``pot_delay`` ago: rfdi_fmu.align)."""
        self._residuals(th_m, th_o, xs, newer)
        e = older - newer
        z0, z1, z2 = self._dz
        f = self._dphi
        g0, g1, g2 = self._dgn
        z0, z1, z2 = (f[0] * z0 + f[1] * z1 + f[2] * z2 + g0 * e,
                      f[3] * z0 + f[4] * z1 + f[5] * z2 + g1 * e,
                      f[6] * z0 + f[7] * z1 + f[8] * z2 + g2 * e)
        self._dz[0], self._dz[1], self._dz[2] = z0, z1, z2
        r = self.r_values
        if (not self.delay_locked and self.mode == NORMAL and self.k > self.warmup
                and self.first_alarm_time != self.first_alarm_time):
            r4 = r[3]
            self.delay_rr += r4 * r4
            self.delay_rh += r4 * z0
            self.delay_hh += z0 * z0
            self.delay_n += 1
            s1 = self.delay_rr + 2.0 * self.delay_rh + self.delay_hh
            if s1 > 0.0 and self.delay_rr > 0.0:
                llr = 0.5 * self.delay_n * math.log(self.delay_rr / s1)
                if llr > DELAY_LLR:
                    self.torque_delay = 1
                elif llr < -DELAY_LLR:
                    self.torque_delay = 0
                self.delay_locked = abs(llr) >= DELAY_LOCK
        if not self.torque_delay:
            return newer
        self.r_values = (r[0], r[1], r[2], r[3] + z0)
        thr = self._thr
        self._thr = (thr[0], thr[1], thr[2], thr[3] + self._dg_tau * abs(z0))
        if self._policy != 0:
            self.active_values = self._thr
        return older

    def _applied(self, tau_applied) -> float:
        """The host's torque (monitor mode), checked like a sensor reading: not finite or
        beyond ``100 tau_limit`` -> failed (latched), the last valid value held; without a
        torque there is no motor-side relation, so the recommendation is the stop."""
        try:
            v = float(tau_applied)
        except (TypeError, ValueError):
            v = math.nan
        if not self.torque_failed and not abs(v) <= 100.0 * self._tau_limit:
            self.torque_failed = True
            if self.mode == NORMAL:
                self.isolated = UNMATCHED
                self.switch_time = self.time
            self.mode = ESTOP
        if not self.torque_failed:
            self.tau_applied = v
        return self.tau_applied

    @property
    def candidates(self) -> int:
        """Bitmask of the components still consistent (bit i: component i + 1)."""
        return self.isolator.candidates

    def _residuals(self, th_m, th_o, xs, applied) -> None:
        if self._fdi_started:
            out = self._fdi_step(th_m, th_o, xs, applied)
        else:
            # the first sample: the filter starts in steady state at this sample (derivatives 0) ...
            self._fdi_started = True
            s_o = math.sin(th_o)
            self._fdi_start(th_m, th_o, xs, s_o, applied)
            out = self._fdi_evaluate(th_m, th_o, xs)
            # ... and at rest: the held torque that balances ARR4 (the spring's static load)
            z0 = applied - out[3] / self._tau_coef
            self._fdi_start(th_m, th_o, xs, s_o, z0)
            out = self._fdi_evaluate(th_m, th_o, xs)
        # left to right (sum() of floats compensates, C would not)
        total = out[0] + out[1] + out[2] + out[3] + out[4] + out[5] + out[6] + out[7]
        if total - total != 0.0:              # some value is not finite (a finite sum proves all are)
            floor = self._floor
            ok0 = math.isfinite(out[0]) and math.isfinite(out[4])
            ok1 = math.isfinite(out[1]) and math.isfinite(out[5])
            ok2 = math.isfinite(out[2]) and math.isfinite(out[6])
            ok3 = math.isfinite(out[3]) and math.isfinite(out[7])
            self.r_values = (out[0] if ok0 else 0.0, out[1] if ok1 else 0.0, out[2] if ok2 else 0.0,
                             out[3] if ok3 else 0.0)
            self._thr = (out[4] if ok0 else floor[0], out[5] if ok1 else floor[1], out[6] if ok2 else floor[2],
                         out[7] if ok3 else floor[3])
        else:
            self.r_values = (out[0], out[1], out[2], out[3])
            self._thr = (out[4], out[5], out[6], out[7])
        if self._policy != 0:
            self.active_values = self._thr

    @property
    def brake(self) -> int:
        """Holding brake command: 1 (engaged) in the emergency stop, else 0 (released)."""
        return 1 if self.mode == ESTOP else 0

    def _control(self, th_m, th_o, xs, ref, rates) -> float:
        if self.mode == ESTOP:
            return 0.0
        beta, alpha = self._beta, self._alpha
        w_m, w_o, x_dot, w_ref = rates
        motor, link, pot = self.failed
        if link:
            th_o = (beta * th_m - xs) / alpha                      # eq. (20)
            w_o = (beta * w_m - x_dot) / alpha
        command = self.command
        if (self.mode == ZGC or command) and abs(w_o) > self._omega_stop:
            self._overspeed += 1
            if self._overspeed > self._overspeed_samples:
                self.mode = ESTOP                                   # speed supervision: stop, brake
                self.overspeed_time = self.time
                if math.isnan(self.switch_time):
                    self.switch_time = self.time
                return 0.0
        else:
            self._overspeed = 0
        if self.mode == NORMAL and command == MOTOR_OFF:
            return 0.0
        if pot:
            xs = beta * th_m - alpha * th_o                        # eq. (20) for the potentiometer
        x_rate = x_dot if (motor or link) else beta * w_m - alpha * w_o
        if self.mode == NORMAL and command != HAND_GUIDING:
            if self._ref_internal:
                w_ref = self.reference((self.k - 1) * self.period)[1]
            x_ref = self._x_ref.nominal(th_o, w_o, ref, w_ref)
        else:
            x_ref = self._x_ref.zgc(th_o, w_o)                      # eqs. (6), (21)
        return self.pid.torque(x_ref, xs, x_rate)

    # ------------------------------------------------------------------ reporting
    def active_thresholds(self) -> np.ndarray:
        """Thresholds of the active policy: constant for policy 0, else adaptive a(t)."""
        return self.thresholds_model.constant if self.decision.policy == 0 else np.array(self._thr)

    def mode_name(self) -> str:
        return MODES[self.mode]

    def isolated_name(self) -> str:
        return isolated_label(self.isolated)
