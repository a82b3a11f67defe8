"""In-process closed loop (APVSEAPlant + Supervisor at 1 ms): the paper's fault runs (section
5.3, appendix A) detected, isolated, and switched per table II; no alarm in the nominal run."""
import math

import numpy as np
import pytest

from apvsea.scenarios import EXTERNAL_TORQUE
from plant_model.faults import COMPONENTS
from plant_model.plant import APVSEAPlant
from rfdi_fmu.supervisor import ESTOP, NORMAL, ZGC, Supervisor

T = 1e-3
AMPLITUDE, FREQUENCY = 0.5, 0.5          # the sine reference of section 5.3 [rad], [Hz]
FAULTS = [  # component, time [s] (the paper's), fault mode, expected supervisor mode
    ("motor_encoder", 2.3, 1, ZGC),
    ("link_encoder", 3.2, 1, ZGC),
    ("potentiometer", 2.2, 1, ZGC),
    ("external_force", 4.1, EXTERNAL_TORQUE, ZGC),
    ("cable", 3.2, 1, ESTOP),
    ("timing_belt", 3.0, 1, ESTOP),
]
MORE_MODES = [("motor_encoder", 2.3, 2, ZGC), ("link_encoder", 3.2, 2, ZGC), ("potentiometer", 2.2, 2, ZGC),
              ("timing_belt", 2.8, 1, ESTOP), ("timing_belt", 2.8, 2, ESTOP)]


def closed_loop(component=None, t_fault=None, value=1, stop=6.0, params=None):
    """Run plant + supervisor; return (supervisor, record) with the record a structured array of
    time, theta_ref, the sensor readings the supervisor got, tau_m, mode, isolated, true theta_o."""
    plant = APVSEAPlant({}, theta_o0=0.0)
    sup = Supervisor(params or {}, T)
    y = plant.readings
    n = int(round(stop / T))
    rec = np.zeros(n, dtype=[("time", "f8"), ("theta_ref", "f8"), ("theta_m", "f8"), ("theta_o", "f8"),
                             ("x", "f8"), ("tau_m", "f8"), ("mode", "i4"), ("isolated", "i4"),
                             ("theta_o_true", "f8"), ("alarms", "i4", 4)])
    for k in range(n):
        t = k * T
        ref = AMPLITUDE * math.sin(2 * math.pi * FREQUENCY * t)
        tau = sup.step(*y, ref)
        rec[k] = (t, ref, *y, tau, sup.mode, sup.isolated, plant.X[2], sup.alarms)
        tau_ext = 0.0
        if component is not None and t >= t_fault - 1e-9:
            if component == "external_force":
                tau_ext = value
            else:
                setattr(plant, f"fault_{component}", value)
        plant.brake = sup.brake
        y = plant.step(T, tau, 0.0, tau_ext)
    return sup, rec


@pytest.mark.parametrize("policy", [0, 1, 2, 3], ids=["constant", "adaptive", "doubt", "cusum"])
def test_nominal_run_raises_no_alarm(policy):
    sup, rec = closed_loop(params={"policy": policy})
    assert sup.mode == NORMAL and sup.isolated == 0 and math.isnan(sup.first_alarm_time)
    assert not rec["alarms"].any()
    err = rec["theta_ref"] - rec["theta_o_true"]
    assert np.abs(err[1000:]).max() < 0.05                     # tracks the sine within 0.05 rad
    assert np.abs(rec["tau_m"]).max() <= sup.params["tau_limit"]


def _check(component, t_fault, value, mode, policy, max_switch=0.2, overspeed=False):
    """``overspeed``: the run may end in the emergency stop of the speed supervision instead
    of ZGC (the link thrown beyond omega_stop before the switch)."""
    sup, rec = closed_loop(component, t_fault, value, stop=t_fault + 0.5, params={"policy": policy})
    delay = sup.first_alarm_time - t_fault
    switch = sup.switch_time - t_fault
    assert 0.0 <= delay <= 0.2, f"detection delay {delay:.3f} s"
    assert switch <= max_switch, f"mode switch after {switch:.3f} s"
    assert sup.isolated == COMPONENTS.index(component) + 1, sup.isolated_name()
    if overspeed and mode == ZGC and sup.mode == ESTOP:
        assert sup.overspeed_time > sup.switch_time and sup.brake == 1
    else:
        assert sup.mode == mode
    before = rec["time"] < t_fault
    assert (rec["mode"][before] == NORMAL).all()
    after = rec["time"] > sup.switch_time
    if mode == ESTOP:
        assert (rec["tau_m"][after] == 0.0).all()
    return sup, rec, delay, switch


@pytest.mark.parametrize("component,t_fault,value,mode", FAULTS + MORE_MODES,
                         ids=[f"{c}-{v}" for c, _, v, _ in FAULTS + MORE_MODES])
def test_fault_detected_isolated_switched_cusum(component, t_fault, value, mode):
    _, _, delay, switch = _check(component, t_fault, value, mode, policy=3)
    assert switch <= 0.1, f"CUSUM policy: switch after {switch:.3f} s"


@pytest.mark.parametrize("component,t_fault,value,mode", FAULTS, ids=[c for c, *_ in FAULTS])
def test_fault_detected_isolated_switched_doubt_index(component, t_fault, value, mode):
    # the doubt index's 0.1 s: the open potentiometer throws the link to 20 rad/s before the
    # switch; the speed supervision then stops it (docs/rfdi.md, speed supervision)
    _, _, delay, _ = _check(component, t_fault, value, mode, policy=2, overspeed=component == "potentiometer")
    assert delay >= 0.099       # the doubt index needs 100 consecutive samples by design


def hold_run(bad_sensor, theta_o0=0.6, stop=2.5, t_bad=0.3):
    """Link at rest at ``theta_o0``; sensor ``bad_sensor`` (0, 1, 2) reads NaN from ``t_bad``."""
    plant = APVSEAPlant({}, theta_o0=theta_o0)
    sup = Supervisor({"ref_internal": 0}, T)
    y = plant.readings
    th = []
    for k in range(int(round(stop / T))):
        t = k * T
        reading = list(y)
        if bad_sensor is not None and t >= t_bad:
            reading[bad_sensor] = math.nan
        tau = sup.step(*reading, theta_o0)
        y = plant.step(T, tau)
        th.append(plant.X[2])
    return sup, np.array(th)


@pytest.mark.parametrize("bad", [0, 1, 2], ids=["motor_encoder", "link_encoder", "potentiometer"])
def test_zgc_holds_the_weightless_link(bad):
    """ZGC with the substitutes of eqs. (20)-(21): the link released at rest at 0.6 rad stays
    there (gravity compensated), whichever sensor is lost; with the stop the brake holds it."""
    sup, th = hold_run(bad)
    assert sup.mode == ZGC and sup.isolated == bad + 1
    assert np.abs(th - 0.6).max() < 0.02
    stop = Supervisor({}, T)
    stop.mode = ESTOP
    plant = APVSEAPlant({}, theta_o0=0.6)
    y = plant.readings
    for _ in range(500):
        tau = stop.step(*y, 0.6)
        plant.brake = stop.brake
        y = plant.step(T, tau)
    assert stop.brake == 1 and abs(plant.X[2] - 0.6) < 0.05


@pytest.mark.parametrize("period", [2.5e-4, 5e-4, 2e-3])
def test_a_broken_cable_is_isolated_at_other_control_periods(period):
    """The cable's onset candidates are spaced in time, not samples (rfdi_fmu/isolation.py
    GRID_FIRST_S): at 0.25 ms the grid of 16 samples spanned 7.5 ms and every cable break was
    isolated ``unmatched`` (an outside probe, 2026-12-22).  The paper's cable break (3.2 s, a sine)
    with the supervisor and plant at ``period`` [s]: isolated as the cable, the stop."""
    plant = APVSEAPlant({}, theta_o0=0.0)
    sup = Supervisor({"control_period": period})
    y = plant.readings
    for k in range(int(round(3.6 / period))):
        t = k * period
        tau = sup.step(*y, AMPLITUDE * math.sin(2 * math.pi * FREQUENCY * t))
        if t >= 3.2 - 1e-9:
            plant.fault_cable = 1
        plant.brake = sup.brake
        y = plant.step(period, tau, 0.0, 0.0)
    assert sup.isolated == COMPONENTS.index("cable") + 1 and sup.mode == ESTOP, sup.isolated_name()
    assert 3.2 < sup.first_alarm_time < 3.3
