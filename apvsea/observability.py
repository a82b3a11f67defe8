"""Could any detector have seen a missed fault?  Observability of a campaign miss from the
physics of the run and the uncertainty the supervisor is told of (issue 12, item 5: a miss
with a physical trace is a supervisor miss only if the trace can be told from admissible
fault-free behaviour at all).

Two tests, each computed from the run's recorded truth (the plant's true angles, compression
and torques), independently of the supervisor's residuals:

* **A frozen encoder** (motor or link, :func:`encoder_observability`).  Its true angle is
  seen only through the other two sensors, by the kinematic relation
  ``x = beta theta_m - alpha theta_o``.  Fault-free ("tracking"), each encoder reads the
  bottom of the count its true angle is in (``plant_model.sensors.Encoder``: ``theta`` in
  ``[R, R + q)``), so the true compression lies in the interval
  ``[beta R_m - alpha (R_o + q_o), beta (R_m + q_m) - alpha R_o] + c`` given both readings,
  where ``c = d_beta beta theta_m - d_alpha alpha theta_o`` is the offset the declared
  transmission tolerances (``delta_alpha``, ``delta_beta``) allow: an unknown constant
  ``|c0| <= delta_beta beta |theta_m| + delta_alpha alpha |theta_o|`` at the pose of the
  onset, plus at most ``delta_beta beta |D theta_m| + delta_alpha alpha |D theta_o|`` as the
  pose moves by ``D`` (that part widens the interval sample by sample).  The only noisy
  sensor on the path is the potentiometer: white Gaussian noise ``pot_noise`` before the ADC,
  so one reading's error has the variance and largest mean of :func:`pot_error_moments`
  (the mean widens the interval).  Frozen, the true compression leaves that interval.  The
  expected log-likelihood ratio of "frozen" against the best-fitting "tracking" explanation
  (Kullback-Leibler information, the most any test can accumulate on average) is

      L = min_{c0} sum_t dist(x_true(t), interval_t + c0)^2 / (2 var)

  over the whole run, from its start (any detector has those samples; the pre-onset ones pin
  ``c0``: the parameters do not change with the fault, and a count change of a healthy
  encoder before the onset fixes where the truth lies within its counts).  A sequential test with
  ``ARL0`` samples between false alarms needs a log-likelihood threshold of ``ln ARL0``
  (Lorden's bound for the CUSUM): :func:`llr_threshold`, from
  :data:`FALSE_ALARM_TARGET_PER_HOUR`.  ``L`` below it: unobservable with these sensors and
  this declared uncertainty — no detector meeting the false-alarm target sees the fault in
  this run, on average.

* **An external torque** (:func:`force_observability`).  ARR1, the link's torque balance,
  ``alpha (k x + b x') - I_o th'' - b_o th' - W l_c sin th + u = 0`` holds fault-free for
  every parameter within its declared tolerance (``delta_*``, constant over the run) and
  every disturbance ``|u(t)| <= tau_h_max + tau_f_max`` (the human and the joint friction,
  any time course).  Along the run's true trajectory the disturbance an admissible parameter
  set needs is ``u(t) = (C* - C) . f(t) + tau_h(t) + tau_ext(t)`` (``f = (x, x', -th'', -th',
  -sin th)``, ``C* `` the true, ``C`` the assumed coefficients ``(alpha k, alpha b, I_o, b_o,
  W l_c)``).  A linear programme finds the parameters that need the least ``s* = max_t
  |u(t)|``.  ``s* <= tau_h_max + tau_f_max``: an admissible fault-free plant produces the same
  trajectory, the same readings — no robust detector can tell the force from a human hand
  and the declared mismatch.  The envelope reported is ``|tau_ext| + U - s*``, the largest
  step of that torque the declared uncertainty explains at the run's operating point (to
  first order: the trajectory would change with the torque).

Units: SI (rad, m, N m); log-likelihoods in nats.
"""
from __future__ import annotations

import math

import numpy as np

FALSE_ALARM_TARGET_PER_HOUR = 0.01
"""False alarms per hour a detector may raise (one per 100 h of operation: two orders below
what the 2000-run campaign can show, whose 95 % bound is 1.9 /h)."""
PRE_ONSET = math.inf
"""[s] how long before the onset the encoder test looks (default: the whole run).  Less
history pins the offset less: over the 2000-run campaign's misses 0.5 s gave the same
classes with smaller ratios; 0 s (the post-onset samples alone) would call four of the
observable frozen link encoders unobservable."""
COEFFICIENTS = ("alpha k", "alpha b", "I_o", "b_o", "W l_c")
BALANCE_TOL = 0.01
"""[N m] the force test drops the samples at which the true link balance, by finite
differences of the true trajectory, is off by more than this (the sample of a torque step:
about one per run; a smooth run's error is below 1e-3 N m)."""


def llr_threshold(period: float = 1e-3, rate_per_hour: float = FALSE_ALARM_TARGET_PER_HOUR) -> float:
    """``ln ARL0`` [nats]: the log-likelihood threshold of a sequential test sampled every
    ``period`` [s] that raises at most ``rate_per_hour`` false alarms per hour."""
    if not (period > 0 and rate_per_hour > 0):
        raise ValueError(f"period {period!r} s and false-alarm rate {rate_per_hour!r} /h must be positive")
    return math.log(3600.0 / period / rate_per_hour)


def pot_error_moments(lsb: float, sigma: float, points: int = 200) -> tuple[float, float]:
    """``(variance, |mean| max)`` [m^2, m] of one potentiometer reading's error
    ``round((x + n)/lsb) lsb - x``, ``n ~ N(0, sigma^2)``, the worst over the position of ``x``
    within an LSB (``sigma`` = 0: the rounding as a bounded error, variance 0, mean lsb/2)."""
    if sigma <= 0:
        return 0.0, lsb / 2
    u = (np.arange(points) + 0.5) / points * lsb                       # x within one LSB
    k = np.arange(-int(8 * sigma / lsb) - 2, int(8 * sigma / lsb) + 3)  # codes reachable
    from scipy.special import ndtr as cdf                                 # the standard normal CDF
    edges = (k[:, None] * lsb + lsb / 2 - u[None, :]) / sigma
    p = np.diff(np.vstack([np.zeros(len(u)), cdf(edges)]), axis=0)     # P(code k) per position
    p[-1] += 1 - p.sum(axis=0)
    err = k[:, None] * lsb - u[None, :]
    mean = (p * err).sum(axis=0)
    var = (p * err ** 2).sum(axis=0) - mean ** 2
    return float(var.max()), float(np.abs(mean).max())


SENSOR_OF = {"motor_encoder": "theta_m", "link_encoder": "theta_o"}


def encoder_observability(rec: np.ndarray, component: str, fault_time: float, plant: dict, sup: dict,
                          period: float = 1e-3, grid: int = 801) -> dict:
    """The frozen-encoder test of the module doc on the recorded run ``rec`` (fields
    ``plant.theta_m``, ``plant.theta_o`` (readings), ``plant.x_true``, ``time``); ``plant``:
    the rig's parameters, ``sup``: the supervisor's (``delta_alpha``, ``delta_beta``).
    Returns ``llr`` (L [nats]), ``threshold``, ``observable``, ``crossed_s`` (when the running
    L first reaches the threshold [s after the onset], None: never), ``excess_m`` (the largest
    distance of the true compression from the best tracking explanation [m]) and ``sigma_m``
    (one potentiometer reading's standard deviation [m])."""
    if component not in SENSOR_OF:
        raise ValueError(f"encoder_observability: {component!r} is not an encoder ({', '.join(SENSOR_OF)})")
    t = rec["time"]
    keep = t >= fault_time - PRE_ONSET - 1e-9
    t = t[keep]
    r_m, r_o, x = rec["plant.theta_m"][keep], rec["plant.theta_o"][keep], rec["plant.x_true"][keep]
    alpha, beta = plant["alpha"], plant["beta"]
    q_m, q_o = 2 * math.pi / plant["enc_m_cpr"], 2 * math.pi / plant["enc_o_cpr"]
    lsb = 2 * plant["pot_range"] / 2 ** plant["pot_bits"]
    var, bias = pot_error_moments(lsb, plant["pot_noise"])
    if var <= 0:
        raise ValueError("encoder_observability: a potentiometer without noise gives no likelihood "
                         "(pot_noise = 0); the bounded-error case is not modelled")
    d_a, d_b = sup.get("delta_alpha", 0.0), sup.get("delta_beta", 0.0)
    k0 = int(np.searchsorted(t, fault_time - 1e-9))
    k0 = min(k0, len(t) - 1)
    drift = d_b * beta * np.abs(r_m - r_m[k0]) + d_a * alpha * np.abs(r_o - r_o[k0])
    lo = beta * r_m - alpha * (r_o + q_o) - drift - bias
    hi = beta * (r_m + q_m) - alpha * r_o + drift + bias
    c_max = d_b * beta * abs(r_m[k0]) + d_a * alpha * abs(r_o[k0])
    c = np.linspace(-c_max, c_max, grid) if c_max > 0 else np.zeros(1)

    def distance(cols):
        """Distance of the true compression from [lo + c, hi + c], per offset (rows) and sample."""
        near = lo[None, :] + cols[:, None]
        near -= x[None, :]
        far = hi[None, :] + cols[:, None]
        np.subtract(x[None, :], far, out=far)
        np.maximum(near, far, out=near)
        return np.maximum(0.0, near, out=near)
    # by blocks of offsets that stay in the cache (the running sums are sequential per offset,
    # so the figures are those of the whole offsets x samples array at once, bit for bit)
    llr_t, final, best = None, None, 0
    for j in range(0, len(c), ENCODER_BLOCK):
        d = distance(c[j:j + ENCODER_BLOCK])
        running = np.cumsum(np.square(d, out=d), axis=1)
        running /= 2 * var
        low = running.min(axis=0)
        llr_t = low if llr_t is None else np.minimum(llr_t, low)   # the best tracking explanation so far
        i = int(np.argmin(running[:, -1]))
        if final is None or running[i, -1] < final:                # the first offset of the least sum
            final, best = running[i, -1], j + i
    h = llr_threshold(period)
    over = np.flatnonzero(llr_t >= h)
    return {"llr": float(llr_t[-1]), "threshold": h, "observable": bool(llr_t[-1] >= h),
            "crossed_s": float(t[over[0]] - fault_time) if over.size else None,
            "excess_m": float(distance(c[best:best + 1])[0].max()), "sigma_m": math.sqrt(var)}


ENCODER_BLOCK = 32
"""Offsets of the encoder test computed at a time (:func:`encoder_observability`)."""


def force_observability(rec: np.ndarray, tau_ext: float, truth: dict, nominal: dict, sup: dict) -> dict:
    """The external-torque test of the module doc on the recorded run ``rec`` (true
    ``plant.theta_o_true``, ``plant.omega_o_true``, ``plant.x_true``, ``plant.tau_h``,
    ``plant.tau_ext``, ``time``); ``truth``: the plant's parameters, ``nominal``: the
    supervisor's model, ``sup``: its settings (``delta_*``, ``tau_h_max``, ``tau_f_max``).
    Returns ``needed`` (s* [N m]), ``bound`` (U [N m]), ``envelope`` (the largest torque of
    the run's kind the declared uncertainty explains [N m]), ``observable`` (s* > U)."""
    from scipy.optimize import linprog
    t = rec["time"]
    dt = np.gradient(t)
    th, w, x = rec["plant.theta_o_true"], rec["plant.omega_o_true"], rec["plant.x_true"]
    f = np.column_stack([x, np.gradient(x) / dt, -np.gradient(w) / dt, -w, -np.sin(th)])

    def coefficients(p):
        return np.array([p["alpha"] * p["k"], p["alpha"] * p["b"], p["I_o"], p["b_o"], p["W"] * p["l_c"]])

    def d(name):
        return float(sup.get(f"delta_{name}", 0.0))
    c_true, c_nom = coefficients(truth), coefficients(nominal)
    tol = [((1 - d("alpha")) * (1 - d("k")), (1 + d("alpha")) * (1 + d("k"))),
           ((1 - d("alpha")) * (1 - d("b")), (1 + d("alpha")) * (1 + d("b"))),
           (1 - d("I_o"), 1 + d("I_o")), (1 - d("b_o"), 1 + d("b_o")),
           ((1 - d("W")) * (1 - d("l_c")), (1 + d("W")) * (1 + d("l_c")))]
    torque = rec["plant.tau_h"] + rec["plant.tau_ext"]
    # u(t) = (C* - C) . f + tau_h + tau_ext = known - C . f; ``known`` = f . C* + tau_h + tau_ext
    # is the true balance, 0 up to the differences' error except next to a torque step (a
    # central difference across it): those samples are dropped
    known = f @ c_true + torque
    ok = np.abs(known - 0.0) <= BALANCE_TOL
    f, known, t = f[ok], known[ok], t[ok]
    # variables: C (5), s; minimise s with -s <= known - f C <= s
    n = len(t)
    a_ub = np.vstack([np.column_stack([-f, -np.ones(n)]), np.column_stack([f, -np.ones(n)])])
    b_ub = np.concatenate([-known, known])
    bounds = [(c * lo, c * hi) for c, (lo, hi) in zip(c_nom, tol)] + [(0, None)]
    res = linprog(np.r_[np.zeros(5), 1.0], A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status != 0:
        raise RuntimeError(f"force_observability: the linear programme failed ({res.message})")
    needed = float(res.x[-1])
    bound = float(sup["tau_h_max"] + sup.get("tau_f_max", 0.0))
    return {"needed": needed, "bound": bound, "envelope": abs(tau_ext) + bound - needed,
            "observable": needed > bound, "dropped": int(np.count_nonzero(~ok))}
