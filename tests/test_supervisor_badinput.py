"""Bad input (issue item 7): NaN, infinite, absurd or frozen readings never make the
supervisor raise or command a NaN / out-of-limit torque, and a non-finite reading isolates
its sensor with a safe action."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plant_model.plant import APVSEAPlant
from rfdi_fmu.isolation import LOOKBACK_MAX
from rfdi_fmu.supervisor import ESTOP, NORMAL, ZGC, Supervisor

T = 1e-3
LIMIT = Supervisor().params["tau_limit"]
anything = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([math.nan, math.inf, -math.inf,
                                                                                        1e308, -1e308, 0.0]))
REST = APVSEAPlant({}, theta_o0=0.4).readings       # readings of the link at rest at 0.4 rad


def _outputs_ok(sup, tau):
    assert isinstance(tau, float) and math.isfinite(tau) and abs(tau) <= LIMIT
    assert sup.mode in (NORMAL, ZGC, ESTOP) and -1 <= sup.isolated <= 6
    assert np.all(np.isfinite(sup.r)) and np.all(np.isfinite(sup.thresholds))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(anything, anything, anything, anything), min_size=1, max_size=60),
       st.integers(0, 3))
def test_random_streams_never_raise_nor_give_bad_torque(stream, policy):
    sup = Supervisor({"policy": policy}, T)
    for reading in stream:
        _outputs_ok(sup, sup.step(*reading))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2), st.integers(0, 80), st.sampled_from([math.nan, math.inf, -math.inf, 1e300]),
       st.lists(st.floats(-1e-4, 1e-4), min_size=120, max_size=120))
def test_non_finite_reading_isolates_its_sensor(sensor, start, bad, jitter):
    """Plausible readings (rest plus tiny jitter), then one sensor goes bad: that sensor is
    isolated at once and the supervisor switches to ZGC without it."""
    sup = Supervisor({}, T)
    for k, j in enumerate(jitter):
        y = [REST[0], REST[1], REST[2] + 1e-3 * j]
        if k >= start:
            y[sensor] = bad
        tau = sup.step(*y, 0.4)
        _outputs_ok(sup, tau)
        if k == start:
            assert sup.isolated == sensor + 1 and sup.mode == ZGC
    assert sup.isolated == sensor + 1 and sup.mode == ZGC


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(0, 2), min_size=2, max_size=2, unique=True), st.integers(0, 50))
def test_two_bad_sensors_stop_the_motor(sensors, start):
    sup = Supervisor({}, T)
    for k in range(100):
        y = list(REST)
        if k >= start:
            y[sensors[0]] = math.nan
        if k >= start + 10:
            y[sensors[1]] = math.inf
        tau = sup.step(*y, 0.4)
        _outputs_ok(sup, tau)
    assert sup.mode == ESTOP and tau == 0.0


def test_non_finite_reference_holds_the_last_one():
    sup = Supervisor({}, T)
    for _ in range(10):
        sup.step(*REST, 0.4)
    sup.step(*REST, math.nan)
    assert sup.theta_ref == 0.4 and sup.mode == NORMAL


def test_a_filter_too_slow_for_the_isolation_buffer_is_refused_naming_it():
    """The isolation replays at most LOOKBACK_MAX samples (fixed-size, as the compiled
    supervisor): 10 / (fdi_cutoff period) + 40 beyond it is one clear ValueError; at the limit it
    builds."""
    with pytest.raises(ValueError, match=r"isolation lookback 1632 samples .* at most 1024; raise fdi_cutoff"):
        Supervisor({"fdi_cutoff": 6.28}, 1e-3)
    wc = 10.0 / ((LOOKBACK_MAX - 40) * 1e-3)
    assert Supervisor({"fdi_cutoff": wc}, 1e-3).isolator.lookback == LOOKBACK_MAX
