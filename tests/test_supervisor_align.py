"""A declared potentiometer delay (``pot_delay``) aligns the fault detection: the residuals, the
isolator and the torque test take the encoders and the torques that many samples late, at the
potentiometer's instant (rfdi_fmu/align.py).  Found by an outside probe (2026-12-22): declared or
not, 2 ms stopped a fault-free 1 Hz sine, since only the change test was aligned."""
from __future__ import annotations

import math

import pytest

from common.names import COMPONENTS
from plant_model.plant import APVSEAPlant
from rfdi_fmu.supervisor import ESTOP, NORMAL, ZGC, Supervisor


def _sine(delay, declared, fault=None, t_fault=3.0, stop=4.5, period=1e-3):
    """Our controller following 0.6 rad at 1 Hz; the plant's potentiometer ``delay`` [s] late,
    the supervisor told ``delay`` if ``declared``; the largest |r_i| / thr_i in normal mode."""
    plant = APVSEAPlant({"pot_delay": delay}, theta_o0=0.0)
    sup = Supervisor({"pot_delay": delay if declared else 0.0, "ref_internal": 0, "control_period": period})
    y, worst = plant.readings, [0.0] * 4
    for k in range(int(round(stop / period))):
        t = k * period
        if fault and t >= t_fault - 1e-9:
            setattr(plant, fault[0], fault[1])
        tau = sup.step(*y, 0.6 * math.sin(2 * math.pi * t) * min(1.0, t / 0.5), t=t)
        if k > sup.warmup and sup.mode == NORMAL:
            worst = [max(w, abs(r) / a) for w, r, a in zip(worst, sup.r_values, sup._thr)]
        plant.brake = sup.brake
        y = plant.step(period, tau, 0.0, 0.0)
    return sup, worst


@pytest.mark.parametrize("delay", [3e-3, 5e-3])
def test_a_declared_potentiometer_delay_raises_no_alarm_in_fast_tracking(delay):
    """Undeclared, the delay stops the healthy actuator; declared, no alarm, and ARR2 within 0.1 of
    its ratio without any delay (0.54 of its band)."""
    off, _ = _sine(delay, False)
    assert off.mode == ESTOP and not math.isnan(off.first_alarm_time)
    on, worst = _sine(delay, True)
    base, ref = _sine(0.0, True)
    assert on.mode == NORMAL and math.isnan(on.first_alarm_time), on.isolated_name()
    assert abs(worst[1] - ref[1]) < 0.1 and worst[1] < 0.7, (worst, ref)


@pytest.mark.parametrize("fault,component,mode", [(("fault_cable", 1), "cable", ESTOP),
                                                  (("fault_link_encoder", 1), "link_encoder", ZGC),
                                                  (("fault_timing_belt", 2), "timing_belt", ESTOP)])
def test_with_a_declared_delay_faults_are_isolated_as_without(fault, component, mode):
    """3 ms declared: the same component and mode, detected at most the delay plus 5 ms later."""
    ref, _ = _sine(0.0, True, fault)
    sup, _ = _sine(3e-3, True, fault)
    assert sup.isolated == ref.isolated == COMPONENTS.index(component) + 1 and sup.mode == mode
    assert 3.0 < sup.first_alarm_time <= ref.first_alarm_time + 0.008
