"""Supervisor ARRs: derived from the bond graph, zero on fault-free
trajectories; signature matrix; the filtered differentiator; threshold ingredients."""
import math

import numpy as np
import pytest

from plant_model.faults import COMPONENTS
from plant_model.plant import APVSEAPlant
from rfdi_fmu import _arrs
from rfdi_fmu.differentiator import Differentiator
from rfdi_fmu.residuals import Residuals
from rfdi_fmu.settings import resolve
from rfdi_fmu.signature import SIGNATURES, detectable, isolable
from rfdi_fmu.thresholds import Thresholds

P = resolve()
T = 1e-3


def test_signature_matrix_from_structure():
    expected = {"motor_encoder": (0, 1, 1, 1), "link_encoder": (1, 1, 1, 0), "potentiometer": (1, 1, 0, 1),
                "timing_belt": (0, 1, 1, 0), "cable": (0, 0, 0, 1), "external_force": (1, 0, 0, 0)}
    assert _arrs.SIGNATURES == expected
    assert SIGNATURES.tolist() == [[bool(v) for v in expected[c]] for c in COMPONENTS]
    assert detectable().all() and isolable().all()


def test_arr_structure_names_the_physics():
    s1, s2, s3, s4 = (set(s) for s in _arrs.STRUCTURE)
    assert {"I_Io:law", "MSe_g:law", "TF_alpha:effort", "sensor:x", "sensor:theta_o"} <= s1
    assert "TF_alpha:flow" not in s1 and "sensor:theta_m" not in s1
    assert {"TF_alpha:flow", "TF_beta:flow", "sensor:x"} <= s2 and "C_k:law" not in s2
    assert "sensor:x" not in s3 and "C_k:bound" in s3
    assert {"MSe_m:law", "I_Jm:law", "TF_beta:effort"} <= s4 and "sensor:theta_o" not in s4


def test_arr_coefficients_are_the_physics():
    r1, r2, r3, r4 = _arrs.residual_terms(P)
    a, b, k, beta = P["alpha"], P["b"], P["k"], P["beta"]
    assert sorted(r1) == sorted([(1, 1, -P["b_o"]), (1, 2, -P["I_o"]), (2, 0, a * k), (2, 1, a * b),
                                 (3, 0, -P["W"] * P["l_c"])])
    assert sorted(r2) == sorted([(0, 0, beta * k), (1, 0, -a * k), (2, 0, -k)])
    assert r3 == [(0, 0, 1), (1, 0, pytest.approx(-a / beta))]
    assert sorted(r4) == sorted([(0, 1, -P["b_m"]), (0, 2, -P["J_m"]), (2, 0, -beta * k), (2, 1, -b * beta),
                                 (4, 0, 1)])


def _trajectory(sensors: bool, steps=3000):
    """Open-loop plant run with a rich torque; residuals from true states or noise-free sensors."""
    plant = APVSEAPlant({"pot_noise": 0.0, "enc_m_cpr": 1 << 24, "enc_o_cpr": 1 << 24, "pot_bits": 32,
                         "k_stop": 0.0, "b_stop": 0.0},    # the open-loop link whirls: end stops off
                        theta_o0=0.3)
    res = Residuals(P, T)
    out = []
    for k in range(steps):
        t = k * T
        tau = 0.03 + 0.05 * math.sin(2 * math.pi * 0.7 * t) + 0.02 * math.sin(2 * math.pi * 3.1 * t)
        y = plant.step(T, tau)
        X = plant.X
        g = y if sensors else (X[0], X[2], X[4])
        if k == 0:      # start the torque channel consistent (as the supervisor does)
            res.update(*g, plant.tau_act)
            res.filter.reset([g[0], g[1], g[2], math.sin(g[1]), tau])
        out.append(res.update(*g, plant.tau_act).copy())
    return np.array(out), plant


@pytest.mark.parametrize("sensors", [False, True], ids=["true_states", "noise_free_sensors"])
def test_residuals_zero_on_fault_free_trajectories(sensors):
    r, plant = _trajectory(sensors)
    assert abs(plant.X[2]) > 0.5          # the link really moved
    scale = (P["W"] * P["l_c"], P["k"] * 0.003, None, P["beta"] * P["k"] * 0.003)
    r = r[300:]                            # the filter's start (torque channel at rest) has decayed
    assert np.abs(r[:, 0]).max() < 1e-4 * scale[0]
    assert np.abs(r[:, 1]).max() < 1e-4 * scale[1]
    assert np.abs(r[:, 3]).max() < 1e-3 * scale[3]


def test_arr3_is_the_spring_deflection_in_motor_angle():
    r, plant = _trajectory(False, 500)
    assert r[-1, 2] == pytest.approx(plant.X[4] / P["beta"], rel=1e-9, abs=1e-9)


def test_differentiator_gives_lag_consistent_derivatives():
    d = Differentiator(3, 2 * math.pi * 10, T, ("foh",))
    w = 2 * math.pi * 0.5
    for k in range(3000):
        z = d.step([math.sin(w * k * T)])
    t = 2999 * T
    # H[u], s H[u], s^2 H[u] of a sine: the same phase lag on each, so s^2H u = -w^2 H u
    assert z[2, 0] == pytest.approx(-w * w * z[0, 0], abs=1e-4)
    gain = abs(1 / (1 + 1j * w / d.wc)) ** 3
    phase = -3 * math.atan(w / d.wc)
    assert z[0, 0] == pytest.approx(gain * math.sin(w * t + phase), abs=1e-5)
    assert z[1, 0] == pytest.approx(gain * w * math.cos(w * t + phase), abs=1e-4)


def test_differentiator_zoh_is_exact_for_held_input():
    d = Differentiator(2, 50.0, T, ("zoh",))
    d.reset([0.0])
    for _ in range(1000):
        z = d.step([1.0])
    assert z[0, 0] == pytest.approx(1.0, abs=1e-12) and abs(z[1, 0]) < 1e-9


def test_noise_gain_bounds_quantisation_error():
    """The threshold's sensor part bounds the residual of pure quantisation noise."""
    res = Residuals(P, T)
    thr = Thresholds(P, res)
    rng = np.random.default_rng(1)
    q_o, q_m = 2 * math.pi / P["enc_o_cpr"], 2 * math.pi / P["enc_m_cpr"]
    worst = np.zeros(4)
    for k in range(3000):
        e = rng.uniform(-0.5, 0.5, 3) * (q_m, q_o, 2 * thr_x(P))
        r = res.update(e[0], e[1], e[2], 0.0)
        worst = np.maximum(worst, np.abs(r))
    assert np.all(worst <= thr.noise + 1e-12)
    assert worst[0] > 0.1 * thr.noise[0]         # and the bound is not absurdly loose


def thr_x(p):
    return p["pot_range"] / (1 << p["pot_bits"]) + p["noise_sigmas"] * p["pot_noise"]


def test_threshold_has_human_torque_and_deflection_bounds():
    thr = Thresholds(P, Residuals(P, T))
    assert thr.bounds[0] == pytest.approx(P["tau_h_max"])
    assert thr.bounds[2] == pytest.approx(P["x_max"] / P["beta"])
    V = np.zeros_like(Residuals(P, T).V)
    assert np.allclose(thr.adaptive(V), thr.floor)
