"""The fixed-step implicit integrator against scipy's solve_ivp at tight tolerance."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant_model.plant import EQUATIONS, APVSEAPlant

DT = 1e-3


def _torque(t, hold):
    return hold + 0.02 * math.sin(2 * math.pi * 1.3 * t) + 0.01 * math.sin(2 * math.pi * 4.1 * t)


def _run(h_int, stop=5.0):
    pl = APVSEAPlant({"h_int": h_int, "tau_c_link": 0.05, "k3": 2e9}, theta_o0=0.3)
    hold = pl.params["beta"] * pl.params["k"] * pl.X[4]
    X0, out = pl.X.copy(), []
    for i in range(int(round(stop / DT))):
        pl.step(DT, _torque(i * DT, hold), tau_h=0.05 * math.sin(3 * i * DT))
        out.append(pl.X.copy())
    return pl, X0, hold, np.array(out)


def _reference(pl, X0, hold, stop=5.0):
    rhs = EQUATIONS["rigid"].rhs
    X, out = X0.copy(), []
    for i in range(int(round(stop / DT))):    # inputs held over each step, as in co-simulation
        u = (_torque(i * DT, hold), 0.05 * math.sin(3 * i * DT), 0.0, 0.0, 0.0)
        s = solve_ivp(lambda t, y: rhs(y, u, pl._p), (i * DT, (i + 1) * DT), X, method="DOP853",
                      rtol=1e-11, atol=1e-13)
        X = s.y[:, -1]
        out.append(X.copy())
    return np.array(out)


@pytest.mark.slow
def test_agrees_with_solve_ivp_over_5_s_and_is_second_order():
    pl, X0, hold, fine = _run(2.5e-4)
    ref = _reference(pl, X0, hold)
    err = np.abs(fine - ref).max(axis=0)
    # bounds: link angle 2e-5 rad (0.05 encoder counts), motor angle 2e-3 rad, compression 1e-7 m
    assert err[2] < 2e-5, err
    assert err[0] < 2e-3, err
    assert err[4] < 1e-7, err
    assert np.ptp(ref[:, 2]) > 0.2            # the run really moves the link
    _, _, _, coarse = _run(5e-4)
    err2 = np.abs(coarse - ref).max(axis=0)
    assert 3.0 < err2[2] / err[2] < 5.0       # halving the step divides the error by about 4


def test_generated_substep_equals_a_dense_linear_solve():
    """The straight-line sub-step (symbolic LU on the Jacobian's sparsity) is the same update
    as solving (I - h/2 J) k = h f with LAPACK, in every belt variant."""
    from plant_model.parameters import PARAMETERS
    names = [q.name for q in PARAMETERS]
    p = list(APVSEAPlant()._p)
    for name, value in (("backlash", 0.02), ("tau_c_link", 0.05), ("F_c_screw", 10.0), ("k3", 1e9)):
        p[names.index(name)] = value
    rng = np.random.default_rng(7)
    for variant, eqs in EQUATIONS.items():
        rhs, jac, substep = eqs.rhs, eqs.jac, eqs.substep
        for _ in range(100):
            X = rng.normal(size=6) * [10, 50, 1, 5, 5e-3, 2e-3]
            u, h = (0.05, 0.1, -0.2, 1.0, X[0] - 1e-3), 5e-4
            J = np.array(jac(X, u, p)).reshape(6, 6)
            ref = X + np.linalg.solve(np.eye(6) - 0.5 * h * J, h * np.array(rhs(X, u, p)))
            assert np.allclose(substep(X, u, p, h), ref, rtol=1e-9, atol=1e-14), variant


def _wobble(t, hold):
    return hold + 0.03 * math.sin(2 * math.pi * 3.0 * t)


def _run_backlash(stop, **extra):
    pl = APVSEAPlant({"backlash": 0.004, **extra}, theta_o0=0.1)
    hold = pl.params["beta"] * pl.params["k"] * pl.X[4]
    X0, out = pl.X.copy(), []
    for i in range(int(round(stop / DT))):
        pl.step(DT, _wobble(i * DT, hold))
        out.append(pl.X.copy())
    return pl, X0, hold, np.array(out)


def test_backlash_contact_is_resolved_at_the_default_step(monkeypatch):
    """Gravity loads belt 02 and the torque wobble reverses it: against solve_ivp the default
    step keeps the compression and the link angle far under one sensor count, because the
    steps across the edge of the play are retaken with contact sub-steps; with only ``h_int`` =
    0.5 ms the belt rings across the edge of the play and the compression is tens of
    potentiometer counts off."""
    import plant_model.plant as plant_mod
    stop = 0.6
    pl, X0, hold, ours = _run_backlash(stop)
    assert plant_mod.contact_substeps(pl.params, DT) == 11         # 2 b / (k + k_belt) = 0.1 ms
    rhs = EQUATIONS["backlash"].rhs
    X, ref = X0.copy(), []
    for i in range(int(round(stop / DT))):
        u = (_wobble(i * DT, hold), 0.0, 0.0, 0.0, 0.0)
        s = solve_ivp(lambda t, y: rhs(y, u, pl._p), (i * DT, (i + 1) * DT), X, method="LSODA",
                      rtol=1e-10, atol=1e-13)
        X = s.y[:, -1]
        ref.append(X.copy())
    ref = np.array(ref)
    half = 0.5 * pl.params["alpha"] * pl.params["backlash"]
    inside = np.abs(ref[:, 5]) < half
    assert 0.05 < inside.mean() < 0.7 and np.count_nonzero(np.diff(inside.astype(int))) >= 3
    q_pot = 2 * pl.params["pot_range"] / 2 ** pl.params["pot_bits"]
    q_enc_o = 2 * math.pi / pl.params["enc_o_cpr"]
    err = np.abs(ours - ref).max(axis=0)
    assert err[4] < 0.05 * q_pot, err          # measured 0.014 counts (the h_int steps between edges)
    assert err[2] < 0.02 * q_enc_o, err        # measured 0.005 counts
    monkeypatch.setattr(plant_mod, "CONTACT_STEP", 1e9)               # h_int alone
    _, _, _, coarse = _run_backlash(stop)
    assert np.abs(coarse - ref).max(axis=0)[4] > 5 * q_pot        # measured 12 counts


def test_backlash_equilibrium_is_at_rest_with_the_play_taken_up():
    """The static start with backlash: belt 02 carries the spring force on the loaded side,
    so nothing moves when the motor holds the static torque."""
    from plant_model.plant import belt_stretch_at_rest
    for theta in (0.4, -0.4):
        pl = APVSEAPlant({"backlash": 0.01, "k3": 1e9}, theta_o0=theta)
        p, X = pl.params, pl.X
        half = 0.5 * p["alpha"] * p["backlash"]
        assert abs(X[5]) > half and math.copysign(1.0, X[5]) == math.copysign(1.0, theta)
        assert X[5] == belt_stretch_at_rest(p, X[4])
        np.testing.assert_allclose(X[4] + X[5], p["beta"] * X[0] - p["alpha"] * X[2], rtol=0, atol=1e-15)
        rates = EQUATIONS["backlash"].rhs(X, (p["beta"] * pl.spring_force(), 0.0, 0.0, 0.0, 0.0), pl._p)
        assert np.abs(rates).max() < 1e-6, rates
    assert belt_stretch_at_rest(APVSEAPlant({"backlash": 0.01}).params, 0.0) == 0.0


def test_energy_derived_from_the_graph_is_the_textbook_sum():
    """1/2 J_m w_m^2 + 1/2 I_o w_o^2 + 1/2 k x^2 + 1/4 k3 x^4 + W l_c (1 - cos th_o) (+ the
    belt-02 contact's 1/2 k_belt stretch^2 outside the play) [J]."""
    rng = np.random.default_rng(3)
    pl = APVSEAPlant({"k3": 1e9, "backlash": 0.02})
    p = pl.params
    for variant in ("rigid", "backlash"):
        for _ in range(50):
            X = rng.normal(size=6) * [10, 50, 1, 5, 5e-3, 2e-3]
            e = (0.5 * p["J_m"] * X[1] ** 2 + 0.5 * p["I_o"] * X[3] ** 2 + 0.5 * p["k"] * X[4] ** 2
                 + 0.25 * p["k3"] * X[4] ** 4 + p["W"] * p["l_c"] * (1.0 - math.cos(X[2])))
            if variant == "backlash":
                half = p["backlash"] * p["alpha"] / 2
                e += 0.5 * p["k_belt"] * (max(X[5] - half, 0.0) + min(X[5] + half, 0.0)) ** 2
            got = EQUATIONS[variant].energy(list(X), (0.0, 0.0, 0.0, 0.0, 0.0), pl._p)
            assert got == pytest.approx(e, rel=1e-12, abs=1e-15)
