"""The controllers follow the rig and the control period (rfdi_fmu/controllers.py; found by an
outside probe on 2026-12-22): fault-free reference steps on a softer-spring, heavier rig rang
with the motor torque saturating and the supervisor stopped (the compression-loop gains were
fixed numbers placed for the default rig), and zero-gravity control at a 2 ms control period
became a growing oscillation (the speed limiter's gain was tuned at 1 ms)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from apvsea.campaign import sample_runs
from apvsea.run import profile
from plant_model.parameters import defaults
from plant_model.plant import APVSEAPlant
from rfdi_fmu.controllers import CompressionPID, CompressionReference
from rfdi_fmu.settings import resolve
from rfdi_fmu.supervisor import NORMAL, ZGC, Supervisor


def _run(spec, rig: dict, h: float, told: dict | None = None) -> tuple[Supervisor, dict]:
    """The campaign's run ``spec`` in process at period ``h`` [s] on ``rig`` (told to plant and
    supervisor; the campaign's mismatch of k, b, I_o, W taken around the rig's values; ``told``: the
    supervisor's own parameters)."""
    d = defaults()
    plant_params = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    for p in ("k", "b", "I_o", "W"):
        if p in rig and p in spec.plant:
            plant_params[p] = rig[p] * spec.plant[p] / d[p]
    plant = APVSEAPlant({**rig, **plant_params}, theta_o0=spec.plant.get("theta_o_start", 0.0))
    sup = Supervisor(dict(spec.supervisor, **rig, **(told or {}), control_period=h))
    ref = profile(spec.reference) if spec.reference else (lambda t: 0.0)
    hand = profile(spec.human) if spec.human else (lambda t: 0.0)
    y, tau_prev, applied = plant.readings, 0.0, False
    n = int(round(6.0 / h))
    rec = {"t": np.empty(n), "w_o": np.empty(n), "x": np.empty(n), "tau": np.empty(n), "mode": np.empty(n, int)}
    for k in range(n):
        t = k * h
        if spec.fault_time is not None and not applied and t >= spec.fault_time - 1e-9:
            applied = True
            setattr(plant, "fault_" + spec.component, int(spec.value))
        tau = sup.step(*y, ref(t), t=t)
        y = plant.step(h, tau_prev if spec.master == "jacobi" else tau, hand(t), 0.0)
        tau_prev = tau
        X = plant.X
        rec["t"][k], rec["w_o"][k], rec["x"][k], rec["tau"][k], rec["mode"][k] = t, X[3], X[4], tau, sup.mode
    return sup, rec


SOFT = {"k": 1.5e4, "I_o": 0.04, "J_m": 9e-5}
"""The probe's softer-spring, heavier rig (its 28 of 40 fault-free stops)."""


def test_gains_keep_the_compression_poles_and_the_default_gains():
    """The gains give the polynomial s^3 + (m b + g kd) s^2 + (m k + g kp) s + g ki of the default
    rig on every rig (g = beta/J_m, m = beta^2/J_m + alpha^2/I_o), and the default rig its
    kp_x, ki_x, kd_x exactly."""
    def coefficients(p, c):
        g = p["beta"] / p["J_m"]
        m = p["beta"] ** 2 / p["J_m"] + p["alpha"] ** 2 / p["I_o"]
        return np.array([m * p["b"] + g * c.kd, m * p["k"] + g * c.kp, g * c.ki])
    p0 = resolve()
    c0 = CompressionPID(p0, 1e-3)
    assert (c0.kp, c0.ki, c0.kd) == (p0["kp_x"], p0["ki_x"], p0["kd_x"])
    want = coefficients(p0, c0)
    for rig in (SOFT, {"k": 2e4, "J_m": 9e-5}, {"k": 3e4, "I_o": 0.02, "b": 60.0, "beta": 5e-4}):
        p = resolve(rig)
        c = CompressionPID(p, 1e-3)
        np.testing.assert_allclose(coefficients(p, c), want, rtol=1e-12)
        assert (c.kp, c.ki, c.kd) != (c0.kp, c0.ki, c0.kd)
    # a rig whose spring alone is stiffer (or damper) than the placed loop: no negative gain
    stiff = CompressionPID(resolve({"k": 2e5, "b": 3000.0}), 1e-3)
    assert stiff.kp == 0.0 and stiff.kd == 0.0 and stiff.ki == c0.ki
    # a user's own gains are placed on the default rig and carried over the same way
    p = resolve({**SOFT, "kp_x": 300.0})
    assert CompressionPID(p, 1e-3).kp < CompressionPID(resolve(SOFT), 1e-3).kp


@pytest.mark.parametrize("rig", [SOFT, {"k": 1.5e4, "I_o": 0.025, "J_m": 9e-5}])
def test_fault_free_steps_on_a_soft_heavy_rig_raise_no_alarm(rig):
    """The probe's case (campaign sampling seed 1212, fault-free steps, run 0, Jacobi), its rig and
    the same with the default link: no alarm, normal mode (before: the compression rang with the
    motor torque at +-0.5 N m to 15.5 / 11.9 mm, ARR3 alarmed and the supervisor stopped at
    1.94 / 4.68 s)."""
    spec = sample_runs(1, 1212, components=("none",), conditions=("steps",))[0]
    sup, rec = _run(spec, rig, 1e-3)
    assert math.isnan(sup.first_alarm_time) and sup.mode == NORMAL, (sup.first_alarm_time, sup.mode_name())


@pytest.mark.parametrize("index", [1, 2])
def test_steps_on_a_soft_rig_told_its_compression_band(index):
    """On the soft rig the gravity load alone compresses the spring by up to W l_c / (alpha k) =
    4.9 mm, beyond the default x_max (4 mm, placed for k = 2.5e4): told x_max for its spring
    (4 mm 2.5e4 / 1.5e4), the fault-free steps runs 1 and 2 raise no alarm (before: stopped at
    5.29 / 3.90 s, the compression ringing to 14.3 / 12.1 mm; runs 0 and 3 passed before too)."""
    spec = sample_runs(index + 1, 1212, components=("none",), conditions=("steps",))[index]
    sup, rec = _run(spec, SOFT, 1e-3, {"x_max": 4e-3 * 2.5e4 / SOFT["k"]})
    assert math.isnan(sup.first_alarm_time) and sup.mode == NORMAL, (sup.first_alarm_time, sup.mode_name())


@pytest.mark.parametrize("index", [36, 148])
def test_zgc_at_2_ms_stays_bounded(index):
    """The probe's two ZGC runs at a 2 ms control period (campaign sampling seed 303: a frozen
    motor encoder at 2.158 s, an open potentiometer at 4.173 s, Gauss-Seidel): ZGC to the end,
    the link within omega_safe and the torque off its limit from 0.25 s after the switch (before:
    the torque alternated at +-0.5 N m, the link at 8-12.8 rad/s, the speed supervision stopped)."""
    spec = sample_runs(index + 1, 303)[index]
    sup, rec = _run(spec, {}, 2e-3)
    assert sup.mode == ZGC and sup.isolated_name() == spec.component, (sup.mode_name(), sup.isolated_name())
    after = rec["t"] >= sup.switch_time + 0.25
    assert np.all(rec["mode"][after] == ZGC)
    assert np.max(np.abs(rec["w_o"][after])) < sup.params["omega_safe"]
    assert np.max(np.abs(rec["tau"][after])) < sup.params["tau_limit"]


@pytest.mark.parametrize("index", [1, 26, 36])
def test_zgc_on_a_light_link_at_1_ms_stays_bounded(index):
    """The limiter's bound scales with the link inertia (crossover G / I_o): told a link of
    I_o 0.015 (the plant the campaign's mismatch around it), the gain is 1.23 at 1 ms and ZGC
    stays (campaign sampling seed 303, runs 1, 26, 36: a link encoder, a potentiometer, a motor
    encoder; before, with 2, the torque rang at its limit, the link reached 17-20 rad/s and two of
    them stopped)."""
    spec = sample_runs(index + 1, 303)[index]
    sup, rec = _run(spec, {"I_o": 0.015}, 1e-3)
    assert sup.mode == ZGC and sup.isolated_name() == spec.component, (sup.mode_name(), sup.isolated_name())
    after = rec["t"] >= sup.switch_time + 0.25
    assert np.max(np.abs(rec["w_o"][after])) < sup.params["omega_safe"]
    assert np.max(np.abs(rec["tau"][after])) < sup.params["tau_limit"]


def test_speed_limiter_gain_from_the_loop_delay():
    """The limiter's gain: zgc_speed_gain, at most SPEED_LAG_BUDGET I_o / (2/ctrl_cutoff + 1.5 h):
    the default 2 N m s/rad kept at 0.25-1 ms, lowered at 2 ms, raised with the link's inertia."""
    p = resolve()
    gains = [CompressionReference(p, h).speed_gain for h in (2.5e-4, 5e-4, 1e-3, 2e-3)]
    assert gains[:3] == [2.0, 2.0, 2.0] and 1.5 < gains[3] < 1.7
    assert CompressionReference(resolve({"I_o": 0.04}), 2e-3).speed_gain == 2.0
    assert CompressionReference(resolve({"zgc_speed_gain": 1.0}), 2e-3).speed_gain == 1.0
