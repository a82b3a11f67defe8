"""The supervisor's pose-referenced kinematic change test (parameter ``change_test``, default 1;
rfdi_fmu/change_test.py, docs/rfdi.md "Change test"): a frozen link encoder on a held link,
missed by the absolute bands, caught and isolated with ``change_test`` = 1; no alarm on
fault-free held runs; on by default and refused outside {0, 1}; with 1, a run it does not
alarm on is bit for bit the run without it; its alarm answers to the decision policy."""
from __future__ import annotations

import math

import pytest

from apvsea.held import held_run
from apvsea.observability import pot_error_moments
from benchmarks import held_sweep
from common.names import COMPONENTS
from plant_model.plant import APVSEAPlant
from rfdi_fmu.change_test import ChangeTest, pot_error_bounds
from rfdi_fmu.settings import ParameterError, resolve
from rfdi_fmu.supervisor import ESTOP, NORMAL, ZGC, Supervisor
from tests.test_supervisor_c_core import harness  # noqa: F401  (the C core harness fixture)

LINK = COMPONENTS.index("link_encoder") + 1


def _held(angle, t_fault, name, value, change_test, algorithm="jacobi"):
    return held_run(angle, t_fault, name, value, algorithm, sup_params={"change_test": change_test},
                    stop_after=0.6, settle=0.02)


def test_change_test_outside_0_1_refused():
    with pytest.raises(ParameterError, match="change_test"):
        resolve({"change_test": 2})
    with pytest.raises(ParameterError, match="change_test"):
        Supervisor({"change_test": -1})
    assert resolve({})["change_test"] == 1          # on by default since 2026-12-16


@pytest.mark.parametrize("angle", [0.5, -0.8])
def test_frozen_link_encoder_on_a_held_link_caught_and_isolated(angle):
    """The held sweep's two misses (tests/test_supervisor_held.py MISSED_WITHOUT_CHANGE_TEST): with 0 no alarm
    (the behaviour before the change test), with 1 the change test alarms and the isolation names the link
    encoder (ZGC), after the fault."""
    off = _held(angle, 2.5, "fault_link_encoder", 1, 0)
    assert off.mode == NORMAL and off.isolated == 0 and math.isnan(off.first_alarm_time)
    assert off.change_alarm == 0 and off.change.worst == 0.0          # not even stepped
    on = _held(angle, 2.5, "fault_link_encoder", 1, 1)
    assert on.change_alarm == 1 and on.change_time > 2.5
    assert on.isolated == LINK and on.mode == ZGC, on.isolated_name()
    assert on.candidates == 1 << (LINK - 1)
    assert 2.5 < on.switch_time < 2.5 + 0.6


def test_frozen_link_encoder_of_the_campaign_caught_gauss_seidel():
    """Campaign run 1813 of seed 1 (held at -1.0 rad, Gauss-Seidel: an observable miss of the
    2000-run campaign), in process: missed with 0, isolated as the link encoder with 1."""
    from benchmarks.change_test_campaign import simulate
    from apvsea.campaign import sample_runs
    spec = sample_runs(1814, 1)[1813]
    assert spec.component == "link_encoder" and spec.condition == "held"
    off, on = simulate(spec, 0), simulate(spec, 1)
    assert off["alarm_at"] is None and off["isolated"] == "none"
    assert on["change_at"] is not None and spec.fault_time < on["alarm_at"] < spec.fault_time + 0.6
    assert on["isolated"] == "link_encoder" and on["mode"] == "zgc"


def test_held_fault_free_no_alarm():
    """Held at the sweep's angles (Jacobi and Gauss-Seidel), 3 s: no alarm, the statistic below
    its bound."""
    for angle in held_sweep.ANGLES:
        for algorithm in ("jacobi", "gauss-seidel"):
            sup = held_run(angle, 3.0, "fault_cable", 0, algorithm, sup_params={"change_test": 1},
                           stop_after=0.0)
            assert sup.mode == NORMAL and math.isnan(sup.first_alarm_time), (angle, algorithm)
            assert sup.change_alarm == 0 and 0.0 < sup.change.worst < 1.0


def test_without_an_alarm_the_run_is_the_run_without_the_test():
    """change_test only observes until it alarms: a fault-free sine run gives the same torque,
    residuals and thresholds, bit for bit, with 0 and 1."""
    runs = []
    for ct in (0, 1):
        plant = APVSEAPlant({}, theta_o0=0.0)
        sup = Supervisor({"change_test": ct, "ref_internal": 1})
        y, out = plant.readings, []
        for k in range(2500):
            tau = sup.step(*y, 0.0, t=k * 1e-3)
            out.append((tau, *sup.r_values, *sup._thr, *sup.alarm_values, sup.mode))
            y = plant.step(1e-3, tau)
        runs.append(out)
        assert sup.change_alarm == 0
    assert runs[0] == runs[1]


def test_pot_error_bounds_are_the_numerical_worst_case():
    """The dither series' bounds on one potentiometer reading's error (variance, |mean|) against
    the numerical worst case over the position within an LSB (apvsea.observability): never
    below it; within 1e-5 where the series is used (pot_noise >= 0.19 LSB)."""
    for sigma in (1e-6, 2e-6, 3e-6, 5e-6):
        p = resolve({"pot_noise": sigma})
        lsb = 2 * p["pot_range"] / 2 ** p["pot_bits"]
        var, bias = pot_error_bounds(p)
        v, b = pot_error_moments(lsb, sigma, points=2000)
        assert v <= var <= v * (1 + 1e-5), sigma
        assert b <= bias <= b * 1.05 + 1e-18, sigma
    p = resolve({"pot_noise": 0.0})                 # no dither: the rounding as a bounded error
    var, bias = pot_error_bounds(p)
    assert bias == 2 * p["pot_range"] / 2 ** p["pot_bits"] / 2


def test_a_step_of_the_kinematics_alarms_and_a_pose_change_does_not():
    """The test itself: a constant mismatch never alarms, nor does a pose change with exact
    kinematics, nor one potentiometer spike of 100 um (20 LSB: taken out as an outlier); a
    persistent step of 3.5 times the two counts' width alarms at a block end (one sample late)."""
    p = resolve({"pot_noise": 0.0})
    t = ChangeTest(p, 1e-3)
    alpha, beta = p["alpha"], p["beta"]
    width = alpha * 2 * math.pi / p["enc_o_cpr"] + beta * 2 * math.pi / p["enc_m_cpr"]
    for k in range(1000):                                # 1 s at rest, a constant offset
        assert t.step(0.3 / beta * alpha, 0.3, 1e-4) == 0
    for k in range(1000):                                # the link turns 0.2 rad, kinematics exact
        th_o = 0.3 + 0.2 * k / 1000
        assert t.step(th_o * alpha / beta, th_o, 1e-4) == 0
    spike = [t.step(0.5 * alpha / beta, 0.5, 1e-4 + (1e-4 if k == 7 else 0.0)) for k in range(40)]
    assert sum(spike) == 0 and t.alarm == 0 and t.outliers == 1    # one 100 um spike: taken out
    hits = [t.step(0.5 * alpha / beta, 0.5, 1e-4 + 3.5 * width) for k in range(40)]
    assert sum(hits) >= 1 and hits.index(1) in (20, 40) and t.alarm == 1 and t.outliers == 1


def _first_alarm(params: dict, n: int = 2000) -> int | None:
    """Sample index at which a :class:`ChangeTest` under ``params`` alarms on a persistent step
    of the kinematics (3.5 times the two counts' width from sample 1000 on, the link at rest),
    None if it does not within ``n`` samples; and the first block end that hit before it (None:
    it alarmed at the first)."""
    p = resolve({"pot_noise": 0.0, **params})
    t = ChangeTest(p, 1e-3)
    alpha, beta = p["alpha"], p["beta"]
    width = alpha * 2 * math.pi / p["enc_o_cpr"] + beta * 2 * math.pi / p["enc_m_cpr"]
    first_hit = None
    for k in range(n):
        before = t.run
        if t.step(0.5 * alpha / beta, 0.5, 1e-4 + (3.5 * width if k >= 1000 else 0.0)):
            return k, first_hit
        if t.run > before and first_hit is None:
            first_hit = k
    return None, first_hit


def test_the_change_test_answers_to_the_decision_policy():
    """The same persistent step under each policy: constant, adaptive and CUSUM (defaults: one
    block's 20 samples at the cap, 40 >= h = 4) alarm at the first block end that hits; the doubt
    index only once the hits have lasted ``doubt_limit`` samples (its 0.1 s); ``cusum_h`` at its
    maximum (how discrepancy.synthetic logs fault-free operation) and a drift at the cap switch
    it off, as they switch off the ARRs' CUSUM; a smaller ``doubt_limit`` shortens the wait."""
    first = {}
    for policy in (0, 1, 3):
        at, hit = _first_alarm({"policy": policy})
        assert hit is None and at is not None and 1000 < at <= 1041, (policy, at, hit)   # at the first hit
        first[policy] = at
    assert first[0] == first[1] == first[3]
    at, hit = _first_alarm({"policy": 2})
    assert hit == first[1] and at == hit + 100, (at, hit)     # 6 block ends: 101 samples, from the first hit's end
    at, hit = _first_alarm({"policy": 2, "doubt_limit": 1})
    assert at == first[1]
    at, hit = _first_alarm({"policy": 2, "doubt_limit": 41})
    assert at == first[1] + 40
    assert _first_alarm({"policy": 3, "cusum_h": 1e6})[0] is None
    assert _first_alarm({"policy": 3, "cusum_drift": 3.0})[0] is None      # drift = cap: the CUSUM never alarms
    assert _first_alarm({"policy": 3, "cusum_h": 41.0})[0] == first[3] + 20        # two blocks' evidence
    assert _first_alarm({"policy": 3, "cusum_cap": 0.0, "cusum_h": 1e5})[0] == first[3]   # no cap


def test_held_frozen_link_encoder_under_the_doubt_index_waits_its_persistence():
    """In closed loop (link held at 0.5 rad, Jacobi): the doubt index's change-test alarm comes
    0.1 s after the adaptive policy's (the first hit) and isolates the same link encoder."""
    runs = {policy: held_run(0.5, 2.5, "fault_link_encoder", 1, "jacobi", stop_after=0.8, settle=0.02,
                             sup_params={"policy": policy, "change_test": 1}) for policy in (1, 2)}
    adaptive, doubt = runs[1], runs[2]
    assert adaptive.change_alarm == 1 and doubt.change_alarm == 1
    assert doubt.change_time - adaptive.change_time == pytest.approx(0.1, abs=1.5e-3)
    for sup in (adaptive, doubt):
        assert sup.isolated == LINK and sup.mode == ZGC, sup.isolated_name()


def test_a_declared_potentiometer_delay_is_aligned():
    """The link in a 0.5 Hz sine, the spring compression in a 2 Hz one, the kinematics exact, the
    potentiometer 4 samples behind the encoders: undeclared, ``y`` follows the compression rate
    and the test alarms; with
    ``pot_delay`` = 4 ms declared (4.3 ms: rounded to 4 periods) it does not, and a persistent
    step of the kinematics still alarms."""
    lag = 4

    def run(params, step_at=None, n=1500):
        p = resolve({"pot_noise": 0.0, **params})
        t = ChangeTest(p, 1e-3)
        alpha, beta = p["alpha"], p["beta"]
        width = alpha * 2 * math.pi / p["enc_o_cpr"] + beta * 2 * math.pi / p["enc_m_cpr"]
        def x(k):                       # the spring compression [m]: 1 mm at 2 Hz
            return 1e-3 * math.sin(2 * math.pi * 2.0 * max(k, 0) * 1e-3)
        for k in range(n):
            th_o = 0.3 * math.sin(2 * math.pi * 0.5 * k * 1e-3)
            th_m = (alpha * th_o + x(k)) / beta
            x_late = x(k - lag)
            if step_at is not None and k >= step_at:
                x_late += 3.5 * width
            if t.step(th_m, th_o, x_late):
                return k
        return None

    assert run({}) is not None                                   # undeclared: the lag looks like a fault
    assert run({"pot_delay": 0.0043}) is None
    assert run({"pot_delay": 0.0043}, step_at=1000) is not None
    with pytest.raises(ParameterError, match="pot_delay"):
        resolve({"pot_delay": -0.001})                           # the plant's range
    with pytest.raises(ValueError, match="pot_delay 0.1 s is 100 control periods"):
        Supervisor({"pot_delay": 0.1})                           # beyond the 63-period delay line
    with pytest.raises(ValueError, match="pot_delay"):
        Supervisor({"pot_delay": 0.02, "control_period": 2e-4})
    assert Supervisor({"pot_delay": 0.063}).change.lag == 63


def test_a_rig_with_a_potentiometer_delay_keeps_running_when_it_is_declared():
    """The measured-data tests' rig of seed 24 in sine tracking with a 4 ms potentiometer delay:
    undeclared, the change test alarms and the supervisor stops a healthy actuator (docs/rfdi.md,
    "A sensor delay the model lacks"); declared (``pot_delay``, the plant's name: the rig file of
    the delay the measured-data workflow found), no alarm in 6 s."""
    from discrepancy.synthetic import SUPERVISOR_NAMES
    from tests.test_diagnose_apvsea import _setup
    runs = {}
    for declared in (False, True):
        _, truth, rig, ref = _setup(24)
        plant = APVSEAPlant({**rig, **truth, "pot_delay": 0.004, "seed": 24})
        params = {k: v for k, v in rig.items() if k in SUPERVISOR_NAMES}
        params.update({"ref_internal": 1, **ref}, **({"pot_delay": 0.004} if declared else {}))
        sup = Supervisor(params, 1e-3)
        y = plant.readings
        for _ in range(6000):
            y = plant.step(1e-3, sup.step(*y, 0.0))
        runs[declared] = sup
    assert runs[False].change_alarm == 1 and runs[False].mode == ESTOP
    assert runs[True].change_alarm == 0 and runs[True].mode == NORMAL and math.isnan(runs[True].first_alarm_time)
    assert runs[True].change.worst < 0.5


@pytest.mark.slow
@pytest.mark.parametrize("angle", held_sweep.ANGLES)
@pytest.mark.parametrize("case", held_sweep.fault_cases(), ids=lambda c: c[0])
def test_held_sweep_with_the_change_test(case, angle):
    """Every fault mode on the held link under Jacobi (tests/test_supervisor_held.py's sweep) with
    ``change_test`` = 1: the same decisions, and the two frozen link encoders missed there
    (its MISSED_WITHOUT_CHANGE_TEST) isolated; at 0 rad the frozen link encoder and the broken belt stay
    inseparable: the stop, the link encoder among the candidates (its AMBIGUOUS)."""
    from tests.test_supervisor_held import AMBIGUOUS, STOP
    label, component, name, value = case
    sup = _held(angle, 2.5, name, value, 1)
    bit = 1 << COMPONENTS.index(component)
    if (label, angle) in AMBIGUOUS:
        assert sup.mode == ESTOP and sup.candidates & bit
        return
    assert sup.isolated == COMPONENTS.index(component) + 1, (label, angle, sup.isolated_name())
    assert sup.mode == (ESTOP if component in STOP else ZGC)
    assert sup.switch_time > 2.5 and sup.candidates & bit


# ---------------------------------------------------------------- the long comparisons (issue 12 item 5)
def _held_stream(t: ChangeTest, p: dict, n: int, seed: int, frozen_at: int | None = None, creep: float = 0.0,
                 edge: float = 0.02, motor_edge: bool = False) -> list[int]:
    """A link held on the boundary between two link counts, read as the supervisor holds the
    readings (mid-count) and through the potentiometer's ADC (white Gaussian ``pot_noise``, then
    rounding to an LSB); exact kinematics (``x = beta th_m - alpha th_o``).  The true link angle
    sits ``edge`` counts on either side of the boundary, 7 samples on each (so every 20-sample
    block holds both counts).  ``frozen_at``: from that sample on, the link reading stays at the
    lower count while the truth sits ``creep`` counts beyond the boundary (a frozen link encoder
    whose truth has crept).  ``motor_edge``: the motor too on a count boundary, in step with the
    link (the fault-free worst case of the two counts' width).  Returns the sample that alarmed
    (the stream stops there, as the supervisor stops stepping the test), or []."""
    import random
    rng = random.Random(seed)
    alpha, beta = p["alpha"], p["beta"]
    q_o, q_m = 2 * math.pi / p["enc_o_cpr"], 2 * math.pi / p["enc_m_cpr"]
    lsb = 2 * p["pot_range"] / 2 ** p["pot_bits"]
    b_o, b_m = 1000 * q_o, 30000 * q_m           # the boundaries (0.38 rad; 23.6 rad of motor)
    alarms, low = [], math.floor(b_o / q_o - 0.5) * q_o + 0.5 * q_o
    for k in range(n):
        upper = (k // 7) % 2 == 1
        th_o = b_o + (edge if upper else -edge) * q_o
        th_m = b_m + ((-1e-3 if upper else 1e-3) * q_m if motor_edge else 0.0)
        if frozen_at is not None and k >= frozen_at:
            th_o = b_o + creep * q_o
        x = beta * th_m - alpha * th_o
        r_o = math.floor(th_o / q_o) * q_o + 0.5 * q_o
        if frozen_at is not None and k >= frozen_at:
            r_o = low
        r_m = math.floor(th_m / q_m) * q_m + 0.5 * q_m
        r_x = round((x + rng.gauss(0.0, p["pot_noise"])) / lsb) * lsb
        if t.step(r_m, r_o, r_x):
            alarms.append(k)
            break                                # the supervisor stops stepping it at its alarm
    return alarms


def test_long_comparisons_catch_a_frozen_count_the_blocks_cannot_see():
    """A held link dithering between two counts, then its encoder frozen at the lower count
    while the truth sits 0.19 count beyond the boundary: the change of ``y`` exceeds the two
    counts' width by 1.3 um, inside the 20-sample blocks' noise term (5.3 um), and every block
    mixes both counts.  The count-referenced long comparisons (the frozen count's recent cell
    against the older cell of the count above) alarm, after the onset and within 0.5 s; no
    short comparison hit (the CUSUM policy alarms at the first hit: the alarm is the long ones')."""
    p = resolve({})
    t = ChangeTest(p, 1e-3)
    onset, excess_counts = 2000, 0.19
    alarms = _held_stream(t, p, 3000, seed=5, frozen_at=onset, creep=excess_counts)
    alpha, q_o = p["alpha"], 2 * math.pi / p["enc_o_cpr"]
    excess = alpha * q_o * (1 - 0.02 + excess_counts) - t.width      # beyond the two counts' width
    assert 1.0e-6 < excess < 1.6e-6 and t.noise > 3 * excess           # what the blocks cannot resolve
    assert alarms and onset < alarms[0] < onset + 500, alarms[:3]
    assert t.alarm == 1 and t.long_hits == 1 and t.worst_long > 1.0


def test_long_comparisons_no_alarm_on_the_worst_fault_free_dither():
    """The fault-free worst case of the same held link: both encoders on a count boundary, in
    step (the two counts' cells differ by almost the whole width ``alpha q_o + beta q_m``), 30 s
    at the default potentiometer noise: no alarm; the long comparisons' largest ratio close to
    1 (they see it: above 0.8) but below."""
    p = resolve({})
    t = ChangeTest(p, 1e-3)
    alarms = _held_stream(t, p, 30000, seed=6, edge=1e-3, motor_edge=True)
    assert alarms == [] and t.alarm == 0
    assert 0.8 < t.worst_long < 1.0, t.worst_long


def test_long_comparisons_false_alarm_budget():
    """The union bound of docs/rfdi.md ("Long comparisons"): at most SCALES (SPAN + 1) 3
    comparisons per block end (each recent cell of >= NMIN samples against three older cells),
    and the blocks' HORIZON, each with P(|N(0,1)| > Z): together under the 0.01 false alarms
    per hour the observability analysis is held to at 1 kHz (with a margin of 5: still under it
    at a 0.2 ms control period, five times as many block ends)."""
    from apvsea.observability import FALSE_ALARM_TARGET_PER_HOUR
    from rfdi_fmu import change_test as ct
    assert ct.SLOTS == 2 * ct.LONG and ct.CELLS == ct.SPAN + 3 and ct.NMIN >= ct.BLOCK
    assert ct.RECENT << (ct.SCALES - 1) < ct.LONG           # the longest recent window leaves older blocks
    tail = math.erfc(ct.Z / math.sqrt(2.0))                 # P(|N(0,1)| > Z)
    period = 1e-3
    ends = 3600.0 / (ct.BLOCK * period)                     # block ends per hour
    short = ends * ct.HORIZON * tail
    long = ends * ct.SCALES * (ct.SPAN + 1) * 3 * tail
    assert short + long < 0.2 * FALSE_ALARM_TARGET_PER_HOUR, (short, long)
    assert (short + long) * period / 2e-4 < FALSE_ALARM_TARGET_PER_HOUR     # still at 5 kHz


@pytest.mark.parametrize("index", [1688, 1742])
def test_weakest_frozen_link_encoders_of_the_campaign_caught_and_isolated(index):
    """Two of the five frozen link encoders the 2000-run campaign (seed 1) still missed with the
    20-sample blocks alone (runs 1688 under Jacobi, 1742 under Gauss-Seidel: likelihood ratios
    94 and 122 nats, the weakest): in process, the long comparisons alarm after the onset, the
    multiple-model isolation names the link encoder (ZGC); their fault-free twins stay quiet."""
    from apvsea.campaign import sample_runs
    spec = sample_runs(index + 1, 1)[index]
    assert spec.component == "link_encoder" and spec.condition == "held"
    rig = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    angle = spec.plant["theta_o_start"]
    sup_params = dict(spec.supervisor, change_test=1)
    on = held_run(angle, spec.fault_time, "fault_link_encoder", int(spec.value), spec.master, sup_params=sup_params,
                  stop_after=1.0, settle=0.02, plant_params=rig)
    assert on.change_alarm == 1 and spec.fault_time < on.change_time < spec.fault_time + 0.5
    assert on.change.long_hits == 1                        # the long comparisons' alarm
    assert on.isolated == LINK and on.mode == ZGC, on.isolated_name()
    twin = held_run(angle, spec.fault_time, "fault_link_encoder", 0, spec.master, sup_params=sup_params,
                    stop_after=1.0, settle=0.02, plant_params=rig)
    assert twin.mode == NORMAL and math.isnan(twin.first_alarm_time) and twin.change.worst_long < 1.0



@pytest.mark.slow
def test_c_core_matches_python_through_a_long_comparison_alarm(harness, tmp_path):
    """Campaign run 1742 (seed 1, held, Gauss-Seidel; missed by the 20-sample blocks alone) in
    the C core harness (tests/test_supervisor_c_core.py): the translated ChangeTest with its long
    comparisons through their alarm, the isolation and the switch to ZGC, every output and the
    state bit for bit."""
    from apvsea.campaign import sample_runs
    from apvsea.run import profile
    from tests import test_supervisor_c_core as core
    spec = sample_runs(1743, 1)[1742]
    rig = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    stop = spec.fault_time + 0.35
    lines = []
    sup = core.step_run(lines, dict(spec.supervisor, change_test=1, policy=3),
                        ("fault_link_encoder", spec.fault_time, spec.value), stop=stop, jacobi=False,
                        plant_params=rig, theta_o0=spec.plant["theta_o_start"], reference=profile(spec.reference))
    assert sup.change_alarm == 1 and sup.change.long_hits == 1 and sup.change_time > spec.fault_time
    assert sup.isolated_name() == "link_encoder" and sup.mode == ZGC
    core._replay_ok(harness, tmp_path, lines, int(stop / core.T) - 1)
