"""Issue 12: the supervisor decides right wherever it is dropped.

* the link held at 0, 0.5, -0.8 rad through ``theta_ref`` (``ref_internal = 0``) under a Jacobi
  coupling (the plant applies each command one step late, the supervisor left at its default
  ``torque_delay = -1``, as a user would: it detects the delay), every fault mode of every
  component: the right
  component, or, where physics leaves the faults apart only by motion that is not there,
  the safe side (the stop) with the true component among ``candidates`` -- never ZGC for a
  fault that needs the stop; the frozen link encoder on the held link at 0.5 / -0.8 rad
  isolated by the change test, and missed without it (``MISSED_WITHOUT_CHANGE_TEST``);
* the master's torque delay detected (0 under Gauss-Seidel, 1 under Jacobi), bit-identical to
  the declared 0 where it finds 0, and a declared ``torque_delay`` taking precedence;
* a communication step other than ``control_period`` refused at the first doStep;
* monitor mode: a closed-loop log of a small PD controller (not ours) on a rig off our
  defaults, replayed through the supervisor FMU with the rig's parameters as start values.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from apvsea.held import held_run
from benchmarks import held_sweep
from common.names import COMPONENTS
from plant_model.plant import APVSEAPlant
from rfdi_fmu.supervisor import ESTOP, NORMAL, ZGC, Supervisor
from tests.conftest_system import real_supervisor_fmu  # noqa: F401

STOP = {"timing_belt", "cable"}
MISSED_WITHOUT_CHANGE_TEST = {("link_encoder:1", 0.5), ("link_encoder:1", -0.8)}
"""Link encoder frozen on the held link.  Not latent by physics: the true link creeps about 3
counts from the frozen reading within 0.8 s, which the potentiometer path shows (likelihood
ratio 1.7e3-3.6e4 nats against 19.7, apvsea.observability), but inside r2's absolute band
(docs/campaign_conditions/README.md, section 5): missed with ``change_test`` = 0, caught and
isolated by the change test (the default since 2026-12-16; docs/rfdi.md, change test)."""
AMBIGUOUS = {("link_encoder:1", 0.0), ("link_encoder:2", 0.0)}
"""At 0 rad gravity gives no torque: a link encoder that stops while the link creeps 2 counts
and a broken belt (link still, motor drifting) differ only by r1 ~1e-3 N m inside its
human-torque band and a compression of ~1.2 um (a quarter of the potentiometer's LSB), so the
supervisor stops (safe side) with the link encoder still a candidate (docs/rfdi.md, section 4)."""


@pytest.mark.parametrize("angle", held_sweep.ANGLES)
@pytest.mark.parametrize("case", held_sweep.fault_cases(), ids=lambda c: c[0])
def test_held_link_under_jacobi_isolates_each_fault_mode(case, angle):
    label, component, name, value = case
    sup = _held(angle, 2.5, name, value)
    if (label, angle) in AMBIGUOUS:
        assert sup.mode == ESTOP
        assert sup.candidates & (1 << COMPONENTS.index(component))
        return
    assert sup.isolated == COMPONENTS.index(component) + 1, (label, angle, sup.isolated_name())
    assert sup.mode == (ESTOP if component in STOP else ZGC)
    assert sup.switch_time > 2.5
    assert sup.candidates & (1 << COMPONENTS.index(component))
    if sup.candidates != 1 << COMPONENTS.index(component):    # undecided at isolation_wait
        assert sup.mode == ESTOP or not sup.candidates & sum(1 << COMPONENTS.index(c) for c in STOP)


@pytest.mark.parametrize("label, angle", sorted(MISSED_WITHOUT_CHANGE_TEST))
def test_held_frozen_link_encoder_missed_without_the_change_test(label, angle):
    case = next(c for c in held_sweep.fault_cases() if c[0] == label)
    sup = _held(angle, 2.5, case[2], case[3], sup_params={"change_test": 0})
    assert sup.mode == NORMAL and sup.isolated == 0


def _held(angle, t_fault, name, value, algorithm="jacobi", sup_params=None):
    """The sweep's in-process loop (:func:`apvsea.held.held_run`), returning the supervisor."""
    return held_run(angle, t_fault, name, value, algorithm, sup_params=sup_params, stop_after=0.6, settle=0.02)


def test_held_link_no_alarm_without_fault():
    for angle in held_sweep.ANGLES:
        sup = _held(angle, 10.0, "fault_cable", 0)
        assert sup.mode == NORMAL and math.isnan(sup.first_alarm_time) and sup.candidates == 0


@pytest.mark.parametrize("algorithm, delay", [("gauss-seidel", 0), ("jacobi", 1)])
@pytest.mark.parametrize("sup_params", [{}, {"ref_internal": 1}], ids=["held", "sine"])
def test_master_delay_detected(algorithm, delay, sup_params):
    """``torque_delay`` not set (-1): the supervisor finds the master's delay from ARR4 before
    the first alarm, on our rig and on one off the supervisor's defaults."""
    for rig in ({}, RIG):
        seen = set()
        sup = held_run(0.5, 10.0, "fault_cable", 0, algorithm, sup_params=dict(sup_params, **rig), stop_after=-9.4,
                       plant_params=rig, observe=lambda t, s: seen.add(s.torque_delay) if s.k > s.warmup + 50 else None)
        assert seen == {delay}, (rig, seen)             # decided within 50 ms after the warm-up
        assert sup.delay_locked and sup.delay_n <= 200   # final within 0.2 s
        assert sup.mode == NORMAL and math.isnan(sup.first_alarm_time)


def test_detected_delay_under_gauss_seidel_is_bit_identical_to_declared_0():
    """Where the detection finds 0 the supervisor is the one with ``torque_delay = 0``, bit for bit
    (through a fault after the lock, whose residual before the alarm pulled an unlocked
    detection to 1)."""
    runs = []
    for params in ({}, {"torque_delay": 0}):
        log = []
        sup = held_run(-0.8, 0.8, "fault_motor_encoder", 1, "gauss-seidel", sup_params=params,
                       observe=lambda t, s: log.append((s.tau, s.r_values, s._thr, s.mode, s.isolated)))
        runs.append(log)
    assert sup.isolated == COMPONENTS.index("motor_encoder") + 1
    assert runs[0] == runs[1]


def test_declared_torque_delay_overrides_the_detection():
    sup = held_run(0.5, 10.0, "fault_cable", 0, "jacobi", sup_params={"torque_delay": 0}, stop_after=-9.0)
    assert sup.torque_delay == 0 and not sup.delay_auto


@pytest.mark.parametrize("case", [("potentiometer:1", "fault_potentiometer", 1, 0.0, "potentiometer"),
                                  ("timing_belt:1", "fault_timing_belt", 1, -0.8, "timing_belt"),
                                  ("motor_encoder:1", "fault_motor_encoder", 1, 0.0, "motor_encoder")],
                         ids=lambda c: c[0])
def test_held_link_fmus_in_libcosim(case, plant_fmu, real_supervisor_fmu, monkeypatch):  # noqa: F811
    """The issue's three wrong cases, our two FMUs in libcosim (Jacobi)."""
    pytest.importorskip("libcosimpy")
    monkeypatch.setattr(held_sweep, "FMUS", (str(plant_fmu), str(real_supervisor_fmu)))
    _, name, value, angle, component = case
    iso, mode, _, t_switch = held_sweep.run_libcosim(angle, 2.2, name, value)
    assert iso == COMPONENTS.index(component) + 1
    assert mode == (ESTOP if component in STOP else ZGC) and t_switch > 2.2


def test_other_communication_step_refused(real_supervisor_fmu):  # noqa: F811
    from fmpy import simulate_fmu
    messages = []
    with pytest.raises(Exception):
        # fmpy steps a CS FMU at output_interval; pythonfmu 0.7 turns the raised error into
        # fmi2Fatal (not fmi2Error) and forwards the log only with debug logging
        simulate_fmu(str(real_supervisor_fmu), stop_time=0.1, output_interval=0.01, debug_logging=True,
                     logger=lambda *args: messages.append(args[-1].decode() if isinstance(args[-1], bytes)
                                                          else str(args[-1])))
    text = "\n".join(messages)
    assert "communication step 0.01 s refused" in text and "control_period 0.001 s" in text, text


def test_default_experiment_step_is_the_control_period(real_supervisor_fmu):  # noqa: F811
    assert_fmpy_steps_at_the_period(real_supervisor_fmu)


def assert_fmpy_steps_at_the_period(fmu):
    """``fmpy simulate`` with no step option steps a supervisor FMU at its period: the
    DefaultExperiment's stepSize is the period and its run 1000 periods (fmpy doubles the step
    until a run has at most 1000; a 6 s run gave 8 ms, refused), and the FMU declares that it
    cannot take other steps (fmpy then does not cut a step at an input event)."""
    from fmpy import read_model_description, simulate_fmu
    md = read_model_description(str(fmu))
    assert float(md.defaultExperiment.stepSize) == 1e-3
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False
    result = simulate_fmu(str(fmu), output=["mode", "tau_m"])
    dt = np.diff(result["time"])
    assert result["time"][-1] == pytest.approx(float(md.defaultExperiment.stopTime))
    assert np.allclose(dt, 1e-3) and len(result) == 1001


def test_monitor_only_outside_0_1_refused():
    from rfdi_fmu.settings import ParameterError, resolve
    with pytest.raises(ParameterError, match="monitor_only"):
        resolve({"monitor_only": 2})


RIG = {"k": 2.2e4, "I_o": 0.028, "W": 15.5, "b": 80.0, "b_o": 0.012}
"""A rig off our defaults (the supervisor is given these as start values)."""


def pd_log(fault=None, t_fault=2.0, stop=3.5):
    """Closed-loop log of a plain PD on the motor angle (not our controller) with gravity
    feed-forward, following a slow sine; columns ``time, tau_applied, theta_m, theta_o, x``."""
    plant = APVSEAPlant(RIG, theta_o0=0.0)
    p = plant.params
    h = 1e-3
    n = int(round(stop / h))
    log = np.zeros(n, dtype=[("time", "f8"), ("tau_applied", "f8"), ("theta_m", "f8"),
                             ("theta_o", "f8"), ("x", "f8")])
    y, th_prev = plant.readings, plant.readings[0]
    for k in range(n):
        t = k * h
        if fault and t >= t_fault - 1e-9:
            setattr(plant, fault[0], fault[1])
        ref = 0.4 * math.sin(2 * math.pi * 0.3 * t) * min(1.0, t / 0.5)
        grav = p["W"] * p["l_c"] * math.sin(y[1])
        th_m_des = (p["alpha"] * ref + grav / (p["alpha"] * p["k"])) / p["beta"]
        w = (y[0] - th_prev) / h
        tau = 0.02 * (th_m_des - y[0]) - 2e-4 * w + p["beta"] * grav / p["alpha"]
        tau = min(max(tau, -0.5), 0.5)
        log[k] = (t, tau, *y)
        th_prev = y[0]
        y = plant.step(h, tau)
    return log


def replay(log, fmu):
    from fmpy import simulate_fmu
    start = dict(RIG, monitor_only=1, ref_internal=0)
    return simulate_fmu(str(fmu), stop_time=float(log["time"][-1]), output_interval=1e-3, input=log,
                        start_values=start, output=["mode", "isolated", "candidates", "alarm4"])


def test_monitor_replay_of_a_pd_log_fault_free(real_supervisor_fmu):  # noqa: F811
    log = pd_log()
    res = replay(log, real_supervisor_fmu)
    assert not res["alarm4"].any() and res["mode"][-1] == NORMAL and res["isolated"][-1] == 0


@pytest.mark.parametrize("fault, component", [(("fault_potentiometer", 1), "potentiometer"),
                                              (("fault_cable", 1), "cable")], ids=["potentiometer", "cable"])
def test_monitor_replay_of_a_pd_log_isolates(fault, component, real_supervisor_fmu):  # noqa: F811
    res = replay(pd_log(fault), real_supervisor_fmu)
    assert res["isolated"][-1] == COMPONENTS.index(component) + 1
    assert res["time"][np.flatnonzero(res["mode"] != 0)[0]] > 2.0


def test_monitor_tau_applied_not_finite_stops():
    sup = Supervisor({"monitor_only": 1})
    plant = APVSEAPlant({})
    y = plant.readings
    for k in range(400):
        tau = sup.step(*y, 0.0, tau_applied=math.nan if k == 300 else 0.0)
        y = plant.step(1e-3, 0.0)
    assert sup.mode == ESTOP and sup.isolated == -1 and tau == 0.0


SOFT = {"k": 2.1e4, "I_o": 0.032, "W": 17.0, "b": 70.0, "b_o": 0.01, "l_c": 0.15, "J_m": 5e-5}
"""A softer, heavier rig within the parameter ranges (an outside probe's rig C): its gravity
compression at 90 deg is W l_c / (alpha k) = 4.05 mm, beyond the 4 mm x_max of our rig."""


def hold_log(angle, hand, stop=3.0):
    """A host's PD (on the motor angle, gravity feed-forward from the declared SOFT values)
    holding the SOFT rig's link at ``angle`` [rad], the true plant off within the tolerances
    (k -4 %, W +1.8 %, l_c -1.5 %), a hand torque ``hand`` [N m] from 1 s; columns ``time,
    tau_applied, theta_m, theta_o, x``."""
    true = dict(SOFT, k=SOFT["k"] * 0.96, W=SOFT["W"] * 1.018, l_c=SOFT["l_c"] * 0.985)
    plant = APVSEAPlant(true, theta_o0=angle)
    p = dict(plant.params, **SOFT)
    h = 1e-3
    n = int(round(stop / h))
    log = np.zeros(n, dtype=[("time", "f8"), ("tau_applied", "f8"), ("theta_m", "f8"), ("theta_o", "f8"),
                             ("x", "f8")])
    y, th_prev = plant.readings, plant.readings[0]
    for k in range(n):
        t = k * h
        grav = p["W"] * p["l_c"] * math.sin(y[1])
        th_m_des = (p["alpha"] * angle + grav / (p["alpha"] * p["k"])) / p["beta"]
        w = (y[0] - th_prev) / h
        tau = min(max(0.02 * (th_m_des - y[0]) - 2e-4 * w + p["beta"] * grav / p["alpha"], -0.5), 0.5)
        log[k] = (t, tau, *y)
        th_prev = y[0]
        y = plant.step(h, tau, hand if t >= 1.0 else 0.0, 0.0)
    return log


def _monitor(log, params):
    sup = Supervisor(dict(params, monitor_only=1, ref_internal=0))
    for row in log:
        sup.step(row["theta_m"], row["theta_o"], row["x"], 0.0, t=row["time"], tau_applied=row["tau_applied"])
    return sup


def test_x_max_follows_the_rig_so_a_soft_rigs_healthy_compression_is_no_fault():
    """x_max = 0 (the default) is the rig's: 4 mm times its static compression (gravity at 90 deg,
    the hand, the friction bound) over our rig's, exactly 4 mm on ours.  A host holding the SOFT
    rig at 1.5 rad (a hand of 0.25 N m from 1 s) compresses the spring 4.4 mm: with x_max = 4 mm
    (every rig's until 2026-12-22) ARR3 alarms and the supervisor calls it an external force;
    with the rig's x_max (5.4 mm) nothing is alarmed."""
    from rfdi_fmu.settings import resolve, x_max_auto
    assert resolve({})["x_max"] == 4e-3 and resolve({"x_max": 3e-3})["x_max"] == 3e-3
    assert resolve(SOFT)["x_max"] == pytest.approx(x_max_auto(resolve(SOFT))) and resolve(SOFT)["x_max"] > 5e-3
    log = hold_log(1.5, 0.25)
    assert 4.2e-3 < np.abs(log["x"]).max() < 5e-3
    old = _monitor(log, dict(SOFT, x_max=4e-3))
    assert old.mode != NORMAL and old.isolated == COMPONENTS.index("external_force") + 1
    new = _monitor(log, SOFT)
    assert new.mode == NORMAL and math.isnan(new.first_alarm_time), new.isolated_name()
