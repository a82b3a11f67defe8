"""Synthetic closed-loop logs of an axis, for tests and benchmarks.

The axis (with any effects) is position-controlled at the sample rate by a PD law like the
EMPS's, ``u = (Kp (r - y_m) - Kd v_m) / gain`` with ``v_m = (y_m[n] - y_m[n-2]) / (2 dt)``,
tracking random point-to-point moves (minimum-jerk profiles).  The measurement ``y_m`` is
the sensor reading (after backlash and sensor delay), plus white noise, then quantised.
The sensor delay is applied to the output here, physically; the replay models it on the
input, which is equivalent for a time-invariant plant.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from plant_model.axis import Axis
from plant_model.plant import APVSEAPlant
from rfdi_fmu.settings import BY_NAME as SUPERVISOR_NAMES
from rfdi_fmu.supervisor import Supervisor


def reference(duration: float, dt: float, amplitude: float, rng: np.random.Generator) -> np.ndarray:
    """Random point-to-point moves [m] between targets in ``[-amplitude, amplitude]``.

    Each move lasts 0.25-0.8 s (minimum-jerk ``10 s^3 - 15 s^4 + 6 s^5``), each dwell 0.05-0.4 s.
    """
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    r = np.zeros(n)
    pos, t0 = 0.0, 0.2
    while t0 < duration:
        target = rng.uniform(-amplitude, amplitude)
        T = rng.uniform(0.25, 0.8)
        s = np.clip((t - t0) / T, 0.0, 1.0)
        prof = 10 * s**3 - 15 * s**4 + 6 * s**5
        later = t >= t0
        r[later] = pos + (target - pos) * prof[later]
        pos = target
        t0 += T + rng.uniform(0.05, 0.4)
    return r


def closed_loop_log(axis: Axis, duration: float, dt: float, seed: int, amplitude: float,
                    noise_std: float, quantum: float, bandwidth_hz: float = 5.0, substeps: int = 4,
                    disturbance: Callable[[float, float], float] | None = None) -> dict[str, np.ndarray]:
    """Simulate ``duration`` [s] sampled at ``dt`` [s]; return ``time``, ``u``, ``y`` (and ``r``).

    ``noise_std`` [m] and ``quantum`` [m] shape the measurement; ``bandwidth_hz`` [Hz] sets
    ``Kp = m w^2``, ``Kd = 1.4 m w`` from the axis's own mass.  ``disturbance(y, v)`` [N], an
    extra force outside the effect library, is evaluated once per sample from the true state.
    """
    rng = np.random.default_rng(seed)
    r = reference(duration, dt, amplitude, rng)
    n = len(r)
    tau = axis.effects.get("sensor_delay", {}).get("tau", 0.0)
    core = Axis.from_dict(axis.params, {k: v for k, v in axis.effects.items() if k != "sensor_delay"})
    m, g = axis.params["m"], axis.params["gain"]
    w = 2.0 * math.pi * bandwidth_hz
    kp, kd = m * w * w, 1.4 * m * w
    noise = rng.normal(0.0, noise_std, n)
    reading = np.zeros(n)          # sensor reading before delay, noise and quantisation
    y_m = np.zeros(n)
    u = np.zeros(n)
    state = (np.zeros(1), np.zeros(1), np.zeros(1))
    d_int, d_frac = divmod(tau / dt, 1.0)
    d_int = int(d_int)
    for i in range(n):
        j = i - d_int
        now = reading[max(j, 0)]
        before = reading[max(j - 1, 0)]
        y_m[i] = np.round(((1.0 - d_frac) * now + d_frac * before + noise[i]) / quantum) * quantum
        v_m = (y_m[i] - y_m[max(i - 2, 0)]) / (2.0 * dt)
        u[i] = (kp * (r[i] - y_m[i]) - kd * v_m) / g
        if i + 1 == n:
            break
        extra = disturbance(float(state[0][0]), float(state[1][0])) / g if disturbance else 0.0
        out, state = core.run(np.array([u[i] + extra, 0.0]), dt, state[0], state[1], substeps=substeps,
                              out0=state[2], return_state=True)
        reading[i + 1] = out[1]
    return {"time": np.arange(n) * dt, "u": u, "y": y_m, "r": r}


def apvsea_closed_loop_log(truth: dict, rig: dict, duration: float, dt: float = 1e-3, seed: int = 0,
                           ref_amplitude: float = 0.5, ref_frequency: float = 0.5,
                           human: Callable[[float, float, float], float] | None = None,
                           supervisor: dict | None = None, dither: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Closed-loop APVSEA log of ``duration`` [s]: the plant with the ``truth`` parameters
    (effects included) driven by the supervisor (configured by the ``rig`` parameters, so its
    model is the rig's nominal one) tracking its internal sine reference
    (``ref_amplitude`` [rad], ``ref_frequency`` [Hz]); ``dither`` [N m], one value per sample,
    is added to the supervisor's command (broadband excitation, e.g. :func:`multisine`) and
    logged with it.  ``human(t, theta_o, omega_o)`` [N m],
    evaluated once per sample from the true link state, is the torque of a person guiding the
    link (unmeasured, as on the rig).  Fault decisions are switched off (``cusum_h`` at its
    maximum): the log is of fault-free operation.  The sensor noise is seeded by ``seed``.
    Returns ``time``, ``tau_m``, ``theta_m``, ``theta_o``, ``x``, ``theta_ref`` (SI; row ``n``'s
    command acts over ``[t_n, t_n+1)``) and the true ``tau_h``.
    """
    plant = APVSEAPlant({**rig, **truth, "seed": seed})
    sup_params = {k: v for k, v in rig.items() if k in SUPERVISOR_NAMES}
    sup_params.update({"ref_internal": 1, "ref_amplitude": ref_amplitude, "ref_frequency": ref_frequency,
                       "policy": 3, "cusum_h": 1e6}, **(supervisor or {}))
    sup = Supervisor(sup_params, dt)
    n = int(round(duration / dt)) + 1
    cols = {k: np.zeros(n) for k in ("tau_m", "theta_m", "theta_o", "x", "theta_ref", "tau_h")}
    reading = plant.readings
    for i in range(n):
        t = i * dt
        tau = sup.step(*reading, 0.0) + (float(dither[i]) if dither is not None else 0.0)
        cols["theta_m"][i], cols["theta_o"][i], cols["x"][i] = reading
        cols["tau_m"][i] = tau
        cols["theta_ref"][i] = sup.theta_ref
        th = human(t, float(plant.X[2]), float(plant.X[3])) if human else 0.0
        cols["tau_h"][i] = th
        if i + 1 < n:
            reading = plant.step(dt, tau, th)
    return {"time": np.arange(n) * dt, **cols}


def multisine(duration: float, dt: float, seed: int, rms: float, f_max_frac: float = 0.3) -> np.ndarray:
    """A random-phase multisine [unit of the input]: equal lines at every multiple of
    ``1 / duration`` up to ``f_max_frac / dt``, scaled to the standard deviation ``rms``."""
    rng = np.random.default_rng(seed)
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    lines = np.arange(1, int(f_max_frac * duration / dt) + 1) / duration
    u = np.zeros(n)
    for f, ph in zip(lines, rng.uniform(0.0, 2.0 * math.pi, len(lines))):
        u += np.cos(2.0 * math.pi * f * t + ph)
    return rms * u / np.std(u)


def open_loop_log(axis: Axis, u: np.ndarray, dt: float, seed: int, noise_std: float, quantum: float,
                  substeps: int = 4) -> dict[str, np.ndarray]:
    """The axis driven open loop by ``u`` from rest; ``y`` the reading plus white noise
    ``noise_std`` [m], quantised to ``quantum`` [m].  Returns ``time``, ``u``, ``y``."""
    rng = np.random.default_rng(seed)
    y = axis.run(u[None, :], dt, 0.0, 0.0, substeps=substeps)[0]
    y = np.round((y + rng.normal(0.0, noise_std, len(y))) / quantum) * quantum
    return {"time": np.arange(len(u)) * dt, "u": u, "y": y}
