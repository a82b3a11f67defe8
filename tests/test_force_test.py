"""The supervisor's pose-referenced torque change test on ARR1 (parameter ``force_test``, default 1;
rfdi_fmu/force_test.py, docs/rfdi.md "Torque change test"): an external torque inside the absolute
ARR1 band but beyond the hand's swing plus the tolerances' share of the change, caught and
isolated; the hand's full swing at the bound and fault-free motion not alarmed; ARR1's own
coefficients; its filter the residuals'; the decision policy; refused outside {0, 1}."""
from __future__ import annotations

import math

import pytest

from apvsea.campaign import POST_FAULT, sample_runs
from apvsea.held import held_run
from apvsea.run import profile
from common.names import COMPONENTS
from plant_model.parameters import BY_NAME as PLANT
from plant_model.plant import APVSEAPlant
from rfdi_fmu import _arrs
from rfdi_fmu.force_test import BLOCK, ForceTest
from rfdi_fmu.settings import POLICIES, ParameterError, resolve
from rfdi_fmu.supervisor import NORMAL, ZGC, Supervisor

EXT = COMPONENTS.index("external_force") + 1
OFF_RIG = {"k": PLANT["k"].default * 1.05, "W": PLANT["W"].default * 0.98, "l_c": PLANT["l_c"].default * 0.98}
"""A plant within the declared tolerances (k +5 %, W and l_c -2 % each: delta_k, delta_W, delta_l_c
at their bounds), so that ARR1 sits off zero at a loaded pose and a push the other way stays inside
its absolute band."""
CUSUM = POLICIES.index("cusum")


def test_force_test_outside_0_1_refused():
    with pytest.raises(ParameterError, match="force_test"):
        resolve({"force_test": 2})
    with pytest.raises(ParameterError, match="force_test"):
        Supervisor({"force_test": -1})
    assert resolve({})["force_test"] == 1


@pytest.mark.parametrize("rig", [{}, {"alpha": 0.04, "k": 4.0e4, "b": 50.0, "I_o": 0.05, "b_o": 0.1, "W": 20.0,
                                      "l_c": 0.2}], ids=["default", "other-rig"])
def test_its_coefficients_are_arr1s(rig):
    """ARR1 of the bond-graph derivation (rfdi_fmu._arrs) is the test's relation term for term, and
    every parameter whose tolerance enters ARR1's band has its share in the test's bound."""
    p = resolve(rig)
    f = ForceTest(p, 1e-3)
    th_o, x, sin_o = (_arrs.CHANNELS.index(c) for c in ("theta_o", "x", "sin_theta_o"))
    ours = sorted([(x, 0, f.c_k), (x, 1, f.c_b), (th_o, 2, -f.c_i), (th_o, 1, -f.c_o), (sin_o, 0, -f.c_g)])
    assert sorted(_arrs.residual_terms(p)[0]) == ours
    assert set(_arrs.uncertainty_terms(p)[0]) == {"alpha", "k", "b", "I_o", "b_o", "W", "l_c"}
    assert f.e_k == pytest.approx(p["delta_alpha"] + p["delta_k"] + p["delta_alpha"] * p["delta_k"])
    assert f.e_g == pytest.approx(p["delta_W"] + p["delta_l_c"] + p["delta_W"] * p["delta_l_c"])


def test_its_filter_is_the_residual_filter():
    """On a sine run the test's own ARR1 (its filter's states times ARR1's coefficients) is the
    supervisor's r1 to rounding: the same H, the same signs."""
    plant = APVSEAPlant({})
    sup = Supervisor({})
    f = sup.force
    y, worst = plant.readings, 0.0
    for k in range(1500):
        t = k * 1e-3
        tau = sup.step(*y, 0.5 * math.sin(2 * math.pi * 0.5 * t), t=t)
        mine = f.c_k * f.z[3] + f.c_b * f.z[4] - f.c_i * f.z[2] - f.c_o * f.z[1] - f.c_g * f.z[6]
        if k > sup.warmup:
            worst = max(worst, abs(mine - sup.r_values[0]))
        y = plant.step(1e-3, tau, 0.0, 0.0)
    assert sup.mode == NORMAL and f.worst > 0.0
    assert worst < 1e-9, worst


def _fed(p, before, after, angle=0.7, steps=3000, at=1500):
    """The test fed directly: a held link at ``angle``, the compression at the nominal
    equilibrium plus ``before`` / ``after`` N m of spring torque (ARR1's block mean ``before``,
    then ``after`` from sample ``at``).  (first alarming sample or None, largest ratio)."""
    sup = Supervisor(p)
    f = sup.force
    x0 = f.c_g * math.sin(angle) / f.c_k
    first = None
    for k in range(steps):
        level = before if k < at else after
        if f.step(angle, x0 + level / f.c_k, 1 if k >= 200 else 0) and first is None:
            first = k
    return first, f.worst


def test_a_step_of_arr1_beyond_the_hands_swing_alarms_and_within_it_does_not():
    """Fed directly (a held link, the compression stepping so that ARR1 steps by ``alpha k dx``):
    from +0.31 to -0.31 N m (a hand from one bound to the other: each level within the hand and
    the sensors, the step within their swing) never alarms, and comes close; 0 to 0.9 N m alarms
    at a block end after the step; 0 to 0.6 N m too, though the change alone is within the hand's
    swing: at ARR1 = 0 before it the hand was not at its far bound (the tolerances' share of the
    level, `e_k`, `e_g` times the 1.42 N m the spring and gravity carry here, is 0.13 N m, not 0.3)."""
    p = resolve({"policy": CUSUM})
    first, worst = _fed(p, 0.31, -0.31)
    assert first is None and 0.85 < worst < 1.0, (first, worst)
    first, worst = _fed(p, -0.31, 0.31)
    assert first is None and 0.85 < worst < 1.0, (first, worst)
    first, worst = _fed(p, 0.0, 0.9)
    assert first is not None and 1500 < first <= 1500 + 5 * BLOCK and worst > 1.2, (first, worst)
    first, worst = _fed(p, 0.0, 0.6)
    assert first is not None and 1500 < first <= 1500 + 5 * BLOCK, (first, worst)
    first, worst = _fed(p, 0.0, 0.0)
    assert first is None and worst < 0.1, (first, worst)


def test_a_push_from_rest_alarms_from_the_threshold_the_level_pins():
    """Fed directly (a held link at 0.7 rad, ARR1 at 0 before: the nominal coefficients, no hand),
    the two-block set membership puts the threshold of a push ``F`` the spring takes at
    ``F (1 - e_k) = half + (e_k + e_g) T`` (``T``: the spring's and gravity's torque; module doc):
    3 % below it no alarm, 3 % above it an alarm, both close to the bound."""
    p = resolve({"policy": CUSUM})
    f = Supervisor(p).force
    e_k, e_g = f.e[0], f.e[4]
    threshold = (f.half + (e_k + e_g) * f.c_g * math.sin(0.7)) / (1.0 - e_k)
    assert 0.45 < threshold < 0.5                         # below the change bound's 2 half + e_k F
    first, worst = _fed(p, 0.0, 0.97 * threshold)
    assert first is None and 0.95 < worst < 1.0, (first, worst)
    first, worst = _fed(p, 0.0, 1.03 * threshold)
    assert first is not None and 1.0 < worst < 1.05, (first, worst)


def _pair_feasible(f, m_i, m_j):
    """Is there a coefficient error within the tolerance box that puts both blocks' ARR1 within
    the half width?  The linear programme (scipy's HiGHS): min t subject to
    ``|rb + sum_p sigma_p d_p m_p| <= half + t`` for both blocks, ``|d_p| <= e_p``; t*."""
    from scipy.optimize import linprog
    sig = [1.0, 1.0, -1.0, -1.0, -1.0]
    rows, rhs = [], []
    for m in (m_i, m_j):
        rb = sum(sg * v for sg, v in zip(sig, m))
        a = [sg * v for sg, v in zip(sig, m)]
        rows.append(a + [-1.0])
        rhs.append(f.half - rb)
        rows.append([-v for v in a] + [-1.0])
        rhs.append(f.half + rb)
    res = linprog([0.0] * 5 + [1.0], A_ub=rows, b_ub=rhs, bounds=[(-e, e) for e in f.e] + [(None, None)],
                  method="highs")
    assert res.status == 0, res.message
    return res.fun


def _balanced(m, d, u):
    """Terms ``m`` [N m] with the gravity term set so that ARR1 at the coefficients ``1 + d`` is
    ``-u``: a block a plant with that error and a disturbance ``u`` gives."""
    sig = (1.0, 1.0, -1.0, -1.0, -1.0)
    rest = sum(sig[q] * (1.0 + d[q]) * m[q] for q in range(4))
    out = [float(v) for v in m]
    out[4] = float((u + rest) / (1.0 + d[4]))
    return out


def test_the_pair_comparison_is_exact_against_a_linear_programme():
    """The block comparison alarms exactly when no coefficient error within the declared box
    explains both blocks (module doc, "Set membership"): 400 random pairs of blocks (terms of a
    loaded pose and of motion, a plant with a coefficient error in the box and a disturbance up
    to 3 times the half width), against scipy's LP; both outcomes occur often, and the cases
    within 1e-9 N m of the boundary are left out."""
    import numpy as np
    g = np.random.default_rng(12)
    p = resolve({})
    scale = np.array([3.0, 0.3, 0.3, 0.1, 3.0])
    ref = Supervisor(p).force               # the discretisation of the residual filter
    counts = {True: 0, False: 0}
    for case in range(400):
        d = g.uniform(-1, 1, 5) * np.array(ref.e)                     # a coefficient error in the box
        m_i, m_j = (_balanced(g.uniform(-1, 1, 5) * scale, d, g.uniform(-3.0, 3.0) * ref.half) for _ in range(2))
        f = ForceTest(p, 1e-3)
        f.phi, f.gp, f.gn = list(ref.phi), list(ref.gp), list(ref.gn)
        f.prepare()
        assert f.half == ref.half
        t = _pair_feasible(f, m_i, m_j)
        f.count = 1
        f.r[0] = m_i[0] + m_i[1] - m_i[2] - m_i[3] - m_i[4]
        for q in range(5):
            f.m[q] = m_i[q]
        c = (f.c_k, f.c_b, f.c_i, f.c_o, f.c_g)
        for q in range(5):
            f.s[q] = m_j[q] / c[q] * BLOCK
        f._block()
        # the earlier block alone was checked at its own end: count it in as the LP does
        lone = abs(f.r[0]) > f.half + sum(e * abs(v) for e, v in zip(f.e, m_i))
        if abs(t) < 1e-9:
            continue
        hit = f.worst > 1.0 or lone
        assert hit == (t > 0.0), (case, t, f.worst, lone)
        counts[t > 0.0] += 1
    assert counts[True] > 80 and counts[False] > 80, counts


def _hand_loop(angle, reference, hand, rig, seconds=3.0, jacobi=True):
    plant = APVSEAPlant(dict(rig), theta_o0=angle)
    sup = Supervisor({})
    y, tau_prev = plant.readings, 0.0
    for k in range(int(round(seconds / 1e-3))):
        t = k * 1e-3
        tau = sup.step(*y, reference(t), t=t)
        y = plant.step(1e-3, tau_prev if jacobi else tau, hand(t), 0.0)
        tau_prev = tau
    return sup


@pytest.mark.parametrize("rig", [{}, OFF_RIG], ids=["nominal", "off-rig"])
@pytest.mark.parametrize("angle", [0.0, 1.2, -0.8])
def test_the_hands_full_swing_does_not_alarm(angle, rig):
    """A hand switching between +tau_h_max and -tau_h_max every 0.2 s on a held link (the largest
    change of ARR1 a fault-free hand makes): no alarm, and the test's largest ratio is close to
    its bound: the swing takes more than 3/4 of it (the bound is not loose)."""
    h = resolve({})["tau_h_max"]
    sup = _hand_loop(angle, lambda t: angle, lambda t: h if int(t / 0.2) % 2 else -h, rig)
    assert sup.mode == NORMAL and math.isnan(sup.first_alarm_time), sup.isolated_name()
    assert sup.force_alarm == 0 and 0.75 < sup.force.worst < 1.0, sup.force.worst


def test_a_moving_link_with_a_swinging_hand_does_not_alarm():
    """A fast sine (1 rad, 2 Hz) with the hand switching at its bound on the off-default rig."""
    h = resolve({})["tau_h_max"]
    sup = _hand_loop(0.0, lambda t: 1.0 * math.sin(2 * math.pi * 2.0 * t), lambda t: h if int(t / 0.13) % 2 else -h,
                     OFF_RIG, jacobi=False)
    assert sup.mode == NORMAL and math.isnan(sup.first_alarm_time), sup.isolated_name()
    assert sup.force_alarm == 0 and 0.0 < sup.force.worst < 1.0


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("angle,torque", [(1.2, -0.75), (-1.2, 0.75)])
def test_a_push_inside_the_absolute_band_caught_and_isolated(algorithm, angle, torque):
    """A 0.75 N m push against ARR1's offset on the off-default rig: without the test no alarm (the
    behaviour before it), with it the torque change test alarms and the isolation names the
    external force (ZGC)."""
    off = held_run(angle, 2.5, "tau_ext", torque, algorithm, sup_params={"force_test": 0}, plant_params=OFF_RIG,
                   stop_after=0.6, settle=0.02)
    assert off.mode == NORMAL and math.isnan(off.first_alarm_time)
    on = held_run(angle, 2.5, "tau_ext", torque, algorithm, sup_params={"force_test": 1}, plant_params=OFF_RIG,
                  stop_after=0.6, settle=0.02)
    assert on.force_alarm == 1 and 2.5 < on.force_time < 2.5 + 0.2
    assert on.isolated == EXT and on.mode == ZGC and on.candidates == 1 << (EXT - 1), on.isolated_name()


def _campaign_run(spec, force_test, after=0.6):
    rig = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    plant = APVSEAPlant(rig, theta_o0=spec.plant.get("theta_o_start", 0.0))
    sup = Supervisor(dict(spec.supervisor, policy=CUSUM, force_test=force_test))
    ref = profile(spec.reference) if spec.reference else (lambda t: 0.0)
    hand = profile(spec.human) if spec.human else (lambda t: 0.0)
    y, tau_prev = plant.readings, 0.0
    for k in range(int(round((spec.fault_time + after) / 1e-3))):
        t = k * 1e-3
        tau = sup.step(*y, ref(t), t=t)
        ext = spec.value if t >= spec.fault_time - 1e-9 else 0.0
        y = plant.step(1e-3, tau_prev if spec.master == "jacobi" else tau, hand(t), ext)
        tau_prev = tau
    return sup


@pytest.mark.parametrize("index,within", [(224, 0.2), (1056, 0.2), (599, POST_FAULT), (678, POST_FAULT),
                                          (803, POST_FAULT), (104, POST_FAULT)])
def test_the_campaigns_missed_forces_caught(index, within):
    """Runs 224 (a human moving the link, 0.83 N m), 1056 (held, 1.03 N m), 599 (held, 0.65 N m),
    678 and 803 (slow sines, 0.65 and 0.68 N m) and 104 (beside a human, Jacobi, 0.60 N m) of the
    2000-run campaign (seed 1; docs/campaign_conditions/README.md section 5: observable misses), in
    process: missed without the test, isolated as the external force with it, the first two
    within 0.2 s (by their change), the last four within the campaign's second after the onset
    (by the set membership of two blocks, 104 with a block 4.3 s before the push: barely beyond
    the declared uncertainty, so late)."""
    spec = sample_runs(index + 1, 1)[index]
    assert spec.component == "external_force"
    off = _campaign_run(spec, 0, POST_FAULT)
    assert math.isnan(off.first_alarm_time) and off.mode == NORMAL
    on = _campaign_run(spec, 1, POST_FAULT)
    assert on.force_alarm == 1 and spec.fault_time < on.force_time < spec.fault_time + within
    assert on.isolated == EXT and on.mode == ZGC


def test_the_test_answers_to_the_decision_policy():
    """The 0.9 N m step of ARR1 under the doubt index alarms once the hits lasted doubt_limit
    samples (later than the first hit); with cusum_h at its maximum (the ARRs switched off) never."""
    p0 = resolve({"policy": POLICIES.index("doubt")})
    ck = p0["alpha"] * p0["k"]
    firsts = {}
    for name, extra in (("cusum", {}), ("doubt", {}), ("off", {"cusum_h": resolve_max("cusum_h")})):
        pol = "cusum" if name == "off" else name
        sup = Supervisor(dict(extra, policy=POLICIES.index(pol)))
        f = sup.force
        firsts[name] = None
        x0 = f.c_g * math.sin(0.7) / f.c_k
        for k in range(3000):
            x = x0 + (0.9 / ck if k >= 1500 else 0.0)
            if f.step(0.7, x, 1 if k >= 200 else 0) and firsts[name] is None:
                firsts[name] = k
        assert f.worst > 1.2
    assert firsts["off"] is None
    assert firsts["cusum"] is not None and firsts["doubt"] is not None
    assert firsts["doubt"] - firsts["cusum"] >= (math.ceil((p0["doubt_limit"] - 1) / BLOCK)) * BLOCK - BLOCK


def resolve_max(name):
    from rfdi_fmu.settings import BY_NAME
    return BY_NAME[name].high


def test_without_an_alarm_the_run_is_the_run_without_the_test():
    """force_test only observes until it alarms: a fault-free sine run gives the same torque,
    residuals and thresholds, bit for bit, with 0 and 1."""
    runs = []
    for ft in (0, 1):
        plant = APVSEAPlant({})
        sup = Supervisor({"force_test": ft})
        y, trace = plant.readings, []
        for k in range(2000):
            t = k * 1e-3
            tau = sup.step(*y, 0.8 * math.sin(2 * math.pi * 1.0 * t), t=t)
            trace.append((tau, sup.r_values, sup._thr, sup.alarm_values))
            y = plant.step(1e-3, tau, 0.0, 0.0)
        runs.append(trace)
    assert runs[0] == runs[1]
