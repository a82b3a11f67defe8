"""Controllers of the FTC: nominal sine tracking, zero-gravity control (ZGC), emergency stop.

All act through the series spring.  The spring-compression loop is shared (so the switch to
ZGC is bumpless):

    tau_m = beta k x_ref + kp_x e + ki_x int(e) dt - kd_x x_rate,   e = x_ref - x  [N m]

(``beta k x_ref`` [N m]: the motor torque that holds the compression ``x_ref`` [m]
statically; the derivative acts on the measured compression rate ``x_rate`` [m/s]).

* Nominal (section 5.3): the link follows ``theta_ref`` with gravity compensation,
  ``tau_link = W l_c sin th_o + kp_link (th_ref - th_o) + kd_link (w_ref - w_o)`` [N m],
  ``x_ref = tau_link / (alpha k)`` [m].
* ZGC (eqs. 5-6 with the transmission ratio restored): the spring carries the modelled
  gravity torque and a light virtual damping,
  ``x_ref = (W l_c sin th_o - zgc_damping w_o) / (alpha k)`` [m]; the user moves a
  weightless link that does not coast away when released (with the paper's pure ZGC,
  ``zgc_damping = 0``, a link released at 1.2 rad/s travelled another 1.5 rad, slowed only
  by the joint friction b_o).  The estimates of ``th_o`` and ``x`` that the supervisor feeds it
  follow the failed sensor (eqs. 20-21; see :class:`rfdi_fmu.supervisor.Supervisor`).
  Beyond ``SPEED_ONSET omega_safe`` a speed-limiting damping opposes the link's motion
  (speed supervision, docs/rfdi.md); the supervisor stops past ``omega_stop``.
* Emergency stop: ``tau_m = 0`` and the holding brake engaged.

The torque is limited to ``|tau_m| <= tau_limit``; the integral is clamped so that its part
alone never exceeds the limit (anti-windup).
"""
from __future__ import annotations

import math


class SineReference:
    """``theta_ref(t) = A s(t) sin(2 pi f t)`` [rad] and its rate [rad/s], with a soft start
    ``s(t) = 3 u^2 - 2 u^3``, ``u = min(t / ramp, 1)``: reference and rate start at zero, so
    the link is not kicked by a step in demanded velocity (a plain sine asks for
    ``A 2 pi f`` rad/s at t = 0: 0.44 N m of torque at once with the default gains)."""

    def __init__(self, amplitude: float, frequency: float, ramp: float = 0.0):
        self.a, self.w, self.ramp = amplitude, 2.0 * math.pi * frequency, ramp

    def __call__(self, t: float) -> tuple[float, float]:
        sin, cos = math.sin(self.w * t), math.cos(self.w * t)
        if self.ramp <= 0.0 or t >= self.ramp:
            return self.a * sin, self.a * self.w * cos
        u = max(t, 0.0) / self.ramp
        s, ds = u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / self.ramp
        return self.a * s * sin, self.a * (ds * sin + s * self.w * cos)


GAIN_RIG_J_M = 4e-05
"""Motor-side inertia J_m [kg m^2] of the rig ``kp_x``, ``ki_x``, ``kd_x`` are given for (the
plant's default rig, plant_model.parameters; with the four below)."""
GAIN_RIG_BETA = 0.0006366197723675814
"""beta [m/rad] of the gains' rig."""
GAIN_RIG_ALPHA = 0.03
"""alpha [m/rad] of the gains' rig."""
GAIN_RIG_K = 25000.0
"""Spring rate k [N/m] of the gains' rig."""
GAIN_RIG_B = 100.0
"""Spring damping b [N s/m] of the gains' rig."""
GAIN_RIG_I_O = 0.025
"""Link inertia I_o [kg m^2] of the gains' rig."""


class CompressionPID:
    """Spring-compression PID with static feedforward; state: the integral [m s].

    The gains follow the rig so that the compression loop keeps its closed-loop poles.  The
    compression obeys ``x'' = g tau_m - m (k x + b x')`` with the motor's torque-to-compression
    gain ``g = beta / J_m`` [m/(kg m^2)] and the mobility ``m = beta^2 / J_m + alpha^2 / I_o``
    [1/kg] of the two inertias seen through the spring; with the PID its characteristic
    polynomial is ``s^3 + (m b + g kd) s^2 + (m k + g kp) s + g ki``.  ``kp_x``, ``ki_x``,
    ``kd_x`` are the gains on the rig they were placed for (``GAIN_RIG_*``: the default rig;
    this model's roots -45 +- 68j, -9.6 rad/s); on another rig (J_m, beta, alpha, I_o, k, b as the supervisor is
    told) the gains give the same three coefficients, hence the same poles:
    ``kp = (g0 kp_x + m0 k0 - m k) / g``, ``kd = (g0 kd_x + m0 b0 - m b) / g``, ``ki = g0 ki_x / g``
    (written so that the default rig gets ``kp_x``, ``ki_x``, ``kd_x`` bit for bit).  A softer
    spring or heavier motor side asks for larger gains (k 1.5e4 N/m, I_o 0.04, J_m 9e-5:
    kp 1006 N m/m, ki 9000, kd 13.8 against 400, 4000, 6); a gain that would come out negative
    (a much stiffer rig) is 0."""

    def __init__(self, p: dict, period: float):
        self.bk = p["beta"] * p["k"]
        g0 = GAIN_RIG_BETA / GAIN_RIG_J_M
        m0 = GAIN_RIG_BETA * GAIN_RIG_BETA / GAIN_RIG_J_M + GAIN_RIG_ALPHA * GAIN_RIG_ALPHA / GAIN_RIG_I_O
        g = p["beta"] / p["J_m"]
        m = p["beta"] * p["beta"] / p["J_m"] + p["alpha"] * p["alpha"] / p["I_o"]
        scale = g0 / g
        self.kp = max(p["kp_x"] * scale + (m0 * GAIN_RIG_K - m * p["k"]) / g, 0.0)
        self.ki = p["ki_x"] * scale
        self.kd = max(p["kd_x"] * scale + (m0 * GAIN_RIG_B - m * p["b"]) / g, 0.0)
        self.limit = p["tau_limit"]
        self.period = period
        self.integral = 0.0

    def torque(self, x_ref: float, x: float, x_rate: float) -> float:
        e = x_ref - x
        if self.ki > 0.0:
            bound = self.limit / self.ki
            self.integral = min(max(self.integral + e * self.period, -bound), bound)
        tau = self.bk * x_ref + self.kp * e + self.ki * self.integral - self.kd * x_rate
        return min(max(tau, -self.limit), self.limit)


X_REF_FRACTION = 0.85
"""The compression the controllers may ask for, as a fraction of ``x_max`` (the largest
compression in fault-free use, ARR3's band): the rest, 0.6 mm at the default, is left to the
compression loop's overshoot and the noise, so that the supervisor's own nominal command never
takes the spring out of the band its ARR3 is told of (the link's torque is then limited to
alpha k 0.85 x_max = 2.55 N m: a large step is followed more slowly, not faster than the
spring allows in fault-free use).  Without it a 0.43 rad reference step at
0.75 rad asked for 5.5 mm (kp_link 0.43 + gravity 1.5 N m over alpha k) and ARR3 alarmed,
fault-free (campaign over operating conditions, docs/campaign_conditions)."""
SPEED_ONSET = 0.5
"""Fraction of ``omega_safe`` at which the speed-limiting damping of ZGC sets in."""
SPEED_LAG_BUDGET = 0.45
"""Phase [rad] the sampled loop's delays may take at the crossover of ZGC's speed limiter.
The limiter is a speed loop on the link, ``I_o dw/dt = -G w`` with crossover ``G / I_o``
[rad/s], closed through the compression loop (same poles on every rig, CompressionPID), the
controllers' velocity filter (group delay ``2 / ctrl_cutoff``) and the sampling (zero-order hold
``h / 2`` and one period from sample to applied torque with a Jacobi master, ``h``): delay
``T = 2 / ctrl_cutoff + 1.5 h`` [s].  The limiter's gain is at most ``SPEED_LAG_BUDGET I_o / T``:
2.05 N m s/rad at 1 ms (the default gain 2, measured stable, 3 unstable), 1.61 at 2 ms (2 at 2 ms:
a growing oscillation with the torque saturating, docs/rfdi.md, speed supervision)."""


class CompressionReference:
    """x_ref [m] of the nominal and the ZGC controllers at the control period [s], parameters bound
    once (per-sample use);
    the nominal one limited to +-:data:`X_REF_FRACTION` ``x_max`` (ZGC is not: after the
    decision ARR3 no longer decides, and the link must be held against gravity)."""

    def __init__(self, p: dict, period: float):
        self.wl = p["W"] * p["l_c"]
        self.ak = p["alpha"] * p["k"]
        self.kp, self.kd, self.damping = p["kp_link"], p["kd_link"], p["zgc_damping"]
        self.x_lim = X_REF_FRACTION * p["x_max"]
        self.onset = SPEED_ONSET * p["omega_safe"]
        delay = 2.0 / p["ctrl_cutoff"] + 1.5 * period
        self.speed_gain = min(p["zgc_speed_gain"], SPEED_LAG_BUDGET * p["I_o"] / delay)

    def nominal(self, theta_o: float, omega_o: float, theta_ref: float, omega_ref: float) -> float:
        """x_ref [m] of the nominal sine-tracking controller: the gravity-compensated PD
        torque on the link, W l_c sin th_o + kp (th_ref - th_o) + kd (w_ref - w_o) [N m],
        carried by the spring through belt 02 (divided by alpha k)."""
        tau = self.wl * math.sin(theta_o) + self.kp * (theta_ref - theta_o) + self.kd * (omega_ref - omega_o)
        return min(max(tau / self.ak, -self.x_lim), self.x_lim)

    def zgc(self, theta_o: float, omega_o: float) -> float:
        """x_ref [m] of zero-gravity control: eq. (6) corrected, W l_c sin th_o / (alpha k), less
        a light virtual damping ``zgc_damping`` omega_o [N m] so that a link released while
        moving comes to rest instead of coasting (``zgc_damping = 0``: the paper's pure ZGC), and
        beyond ``SPEED_ONSET omega_safe`` the speed limiter ``G (|omega_o| - onset)`` [N m]
        against the motion (``G`` = ``zgc_speed_gain``, bounded by the sampled loop's delay) (an external torque that would whirl the link meets it)."""
        tau = self.wl * math.sin(theta_o) - self.damping * omega_o
        excess = abs(omega_o) - self.onset
        if excess > 0.0:
            tau -= math.copysign(self.speed_gain * excess, omega_o)
        return tau / self.ak
