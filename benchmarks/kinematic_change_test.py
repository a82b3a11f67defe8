"""Offline prototype (not in the supervisor): a pose-referenced kinematic test that would see
a frozen link encoder on a held link, and its false alarms on fault-free runs (issue 12,
docs/campaign_conditions/README.md section 5).

From the readings only: ``y = x - (beta th_m - alpha th_o)`` [m] (``-r2/k``).  Fault-free,
the mean of ``y`` lies in ``[c - alpha q_o, c + beta q_m]`` (floor encoders) with ``c`` the
transmission tolerances' offset, which changes only with the pose (``delta_beta beta
|D th_m| + delta_alpha alpha |D th_o|``).  So two block means of ``y`` (``BLOCK`` samples)
within ``HORIZON`` blocks of each other differ by at most the two counts' width ``alpha q_o +
beta q_m``, the pose drift between them and twice the potentiometer's dither bias, plus
noise: alarm beyond that plus ``Z`` standard deviations of the difference.  A frozen link
encoder lets the true angle creep while the reading stays: ``y`` moves.

    python -m benchmarks.kinematic_change_test --fault-free 200 --misses /tmp/s12
"""
from __future__ import annotations

import argparse
import glob
import math
import pickle
import time

import numpy as np

from apvsea import campaign
from apvsea.observability import pot_error_moments
from apvsea.run import profile
from plant_model.parameters import resolve
from plant_model.plant import APVSEAPlant
from rfdi_fmu.settings import BY_NAME as SUP
from rfdi_fmu.supervisor import NORMAL, Supervisor

BLOCK, HORIZON, Z, WARM_UP = 20, 50, 6.5, 0.5


def detect(t, r_m, r_o, x, p, sup, start=WARM_UP):
    """First time [s] the test alarms on the readings, or None."""
    alpha, beta = p["alpha"], p["beta"]
    q_m, q_o = 2 * math.pi / p["enc_m_cpr"], 2 * math.pi / p["enc_o_cpr"]
    var, bias = pot_error_moments(2 * p["pot_range"] / 2 ** p["pot_bits"], p["pot_noise"])
    y = x - (beta * r_m - alpha * r_o)
    k0 = int(np.searchsorted(t, start))
    n = (len(t) - k0) // BLOCK
    if n < 2:
        return None
    sl = slice(k0, k0 + n * BLOCK)
    yb = y[sl].reshape(n, BLOCK).mean(axis=1)
    mb = r_m[sl].reshape(n, BLOCK).mean(axis=1)
    ob = r_o[sl].reshape(n, BLOCK).mean(axis=1)
    width = alpha * q_o + beta * q_m + 2 * bias
    noise = Z * math.sqrt(2 * var / BLOCK)
    d_a, d_b = sup["delta_alpha"], sup["delta_beta"]
    for j in range(1, n):
        i = slice(max(0, j - HORIZON), j)
        drift = d_b * beta * np.abs(mb[j] - mb[i]) + d_a * alpha * np.abs(ob[j] - ob[i])
        # the pose also moves within a block: allow the largest within-block change
        if np.any(np.abs(yb[j] - yb[i]) > width + drift + noise + _within(r_m, r_o, sl, j, beta, alpha, d_a, d_b)):
            return float(t[k0 + (j + 1) * BLOCK - 1])
    return None


def _within(r_m, r_o, sl, j, beta, alpha, d_a, d_b):
    a = sl.start + j * BLOCK
    return d_b * beta * np.ptp(r_m[a:a + BLOCK]) + d_a * alpha * np.ptp(r_o[a:a + BLOCK])


def fault_free(spec):
    """Co-simulate the fault-free ``spec`` in process (Python plant and supervisor); return
    (time, readings, supervisor alarmed)."""
    params = {k: v for k, v in spec.plant.items() if k != "theta_o_start"}
    plant = APVSEAPlant(params, theta_o0=spec.plant.get("theta_o_start", 0.0))
    sup = Supervisor(dict(spec.supervisor), 1e-3)
    ref = profile(spec.reference) if spec.reference else (lambda t: 0.0)
    hand = profile(spec.human) if spec.human else (lambda t: 0.0)
    jacobi = spec.master == "jacobi"
    y, tau_prev = plant.readings, 0.0
    n = int(round((spec.duration or campaign.FAULT_FREE_STOP) / 1e-3))
    rows = np.zeros((n, 4))
    alarmed = False
    for k in range(n):
        t = k * 1e-3
        rows[k] = (t, *y)
        tau = sup.step(*y, ref(t), t=t)
        alarmed |= bool(np.any(sup.alarms)) or sup.mode != NORMAL
        y = plant.step(1e-3, tau_prev if jacobi else tau, hand(t), 0.0)
        tau_prev = tau
    return rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], alarmed, resolve(params)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--fault-free", type=int, default=200)
    ap.add_argument("--seed", type=int, default=101)
    ap.add_argument("--misses", default=None, help="folder of pickled campaign runs (run<i>.pkl)")
    a = ap.parse_args(argv)
    sd = {k: v.default for k, v in SUP.items()}
    if a.misses:
        for f in sorted(glob.glob(f"{a.misses}/run*.pkl"), key=lambda s: int(s.split("run")[-1][:-4])):
            spec, rec, twin = pickle.load(open(f, "rb"))
            if spec.component != "link_encoder":
                continue
            p = resolve({k: v for k, v in spec.plant.items() if k != "theta_o_start"})
            sup = dict(sd, **spec.supervisor)
            args = [rec[c] for c in ("time", "plant.theta_m", "plant.theta_o", "plant.x")]
            det = detect(*args, p, sup)
            targs = [twin[c] for c in ("time", "plant.theta_m", "plant.theta_o", "plant.x")]
            fa = detect(*targs, p, sup)
            print(f"run {spec.index}: frozen link encoder at {spec.fault_time:.3f} s: "
                  f"{'alarm at +%.0f ms' % (1e3 * (det - spec.fault_time)) if det and det >= spec.fault_time else ('ALARM BEFORE THE ONSET at %.3f s' % det if det else 'no alarm')}; "
                  f"twin: {'FALSE ALARM at %.3f s' % fa if fa else 'no alarm'}", flush=True)
    specs = campaign.sample_runs(a.fault_free, a.seed, conditions=("held", "human", "steps"), components=("none",))
    false, t0, hours = 0, time.time(), 0.0
    for s in specs:
        t, r_m, r_o, x, alarmed, p = fault_free(s)
        fa = detect(t, r_m, r_o, x, p, dict(sd, **s.supervisor))
        hours += (t[-1] - WARM_UP) / 3600
        false += fa is not None
        if fa is not None or alarmed:
            print(f"fault-free run {s.index} ({s.condition}, {s.master}): test {'alarm at %.3f s' % fa if fa else 'quiet'}"
                  f", supervisor {'alarmed' if alarmed else 'quiet'}", flush=True)
    print(f"{len(specs)} fault-free runs (held/human/steps, seed {a.seed}, {hours:.3f} h): {false} with an alarm of the "
          f"test ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
