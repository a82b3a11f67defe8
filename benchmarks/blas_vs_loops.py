"""How far the Python supervisor moves if its numpy/BLAS linear algebra is done in C's order.

    python benchmarks/blas_vs_loops.py

The compiled supervisor (issue 13 item 1) must compute the start-up constants (the filters'
discretisation by ``expm``, impulse-response noise gains) and the isolation's replay filter
itself.  The Python supervisor does these with numpy matrix products, i.e. OpenBLAS kernels
chosen per CPU at run time (DYNAMIC_ARCH; FMA, several accumulators), which C loops do not
reproduce bit for bit.  This script counts the constants that differ when the same formulas
are summed left to right (one rounding per operation, as the generated C does), and runs the
paper's fault scenarios in process (Python plant + supervisor, 1 ms) both ways: the largest
output difference against the regression band (``apvsea.regression.REL_BAND`` x range), and
whether any decision (first alarm, isolated component, mode, switch time) changes.
"""
from __future__ import annotations

import contextlib
import math
from unittest import mock

import numpy as np

from apvsea.regression import REL_BAND
from apvsea.scenarios import EXTERNAL_TORQUE
from plant_model.plant import APVSEAPlant
from rfdi_fmu import differentiator as dm
from rfdi_fmu import thresholds
from rfdi_fmu.startup import Discretisation
from rfdi_fmu.supervisor import Supervisor

T = 1e-3
RUNS = [(None, None, 0), ("motor_encoder", 2.3, 1), ("link_encoder", 3.2, 1), ("potentiometer", 2.2, 1),
        ("external_force", 4.1, EXTERNAL_TORQUE), ("cable", 3.2, 1), ("timing_belt", 3.0, 1)]


def matmul(a, b):
    """``a @ b`` with every sum left to right, one rounding per operation."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    vec = b.ndim == 1
    b2 = b[:, None] if vec else b
    out = np.zeros((a.shape[0], b2.shape[1]))
    for i in range(a.shape[0]):
        for j in range(b2.shape[1]):
            s = 0.0
            for k in range(a.shape[1]):
                s = s + float(a[i, k]) * float(b2[k, j])
            out[i, j] = s
    return out[:, 0] if vec else out


def discretise(order, wc, period, hold):
    """:func:`rfdi_fmu.differentiator.discretise` by :class:`rfdi_fmu.startup.Discretisation`
    (the compiled supervisor's start-up, sums left to right)."""
    if hold not in ("foh", "zoh"):
        raise ValueError(hold)
    d = Discretisation(order, wc, period, hold == "foh")
    return (np.array(d.phi[:order * order]).reshape(order, order), np.array(d.g_prev[:order]),
            np.array(d.g_now[:order]))


def sum_lr(v):
    s = 0.0
    for x in np.ravel(v):
        s = s + float(x)
    return s


def impulse_response(self, hold, samples=None):
    if samples is None:
        samples = int(40.0 * self.order / (self.wc * self.period)) + 10
    phi, gp, gn = discretise(self.order, self.wc, self.period, hold)
    out = np.zeros((samples, self.order))
    z = gn.copy()
    out[0] = z
    z = matmul(phi, z) + gp
    for k in range(1, samples):
        out[k] = z
        z = matmul(phi, z)
    return out


def step(self, u):
    u = np.asarray(u, dtype=float)
    if not self.started:
        self.reset(u)
        return self.z
    self.z = matmul(self.phi, self.z) + self.g_prev * self.u_prev + self.g_now * u
    self.u_prev = u
    return self.z


class _L1:
    """``np.sum(np.abs(m @ c))`` of the noise gains, left to right."""

    def __init__(self):
        self.real_sum = np.sum

    def __call__(self, v, *args, **kw):
        if args or kw:
            return self.real_sum(v, *args, **kw)
        return sum_lr(v)


def closed_loop(component, t_fault, value, stop, c_order=False):
    """In-process run; ``c_order``: the supervisor built and its isolation filter stepped with
    the linear algebra in C's order (the plant untouched)."""
    plant = APVSEAPlant({}, theta_o0=0.0)
    with contextlib.ExitStack() as stack:
        for p in (init_patches() if c_order else []):
            stack.enter_context(p)
        sup = Supervisor({}, T)
    if c_order:
        stack = contextlib.ExitStack()
        stack.enter_context(mock.patch.object(dm.Differentiator, "step", step))
    else:
        stack = contextlib.ExitStack()
    with stack:
        return _loop(plant, sup, component, t_fault, value, stop)


def _loop(plant, sup, component, t_fault, value, stop):
    y = plant.readings
    rows = []
    for k in range(int(round(stop / T))):
        t = k * T
        tau = sup.step(*y, 0.5 * math.sin(2 * math.pi * 0.5 * t))
        rows.append((tau, *sup.r_values, *sup._thr))
        tau_ext = 0.0
        if component is not None and t >= t_fault - 1e-9:
            if component == "external_force":
                tau_ext = value
            else:
                setattr(plant, f"fault_{component}", value)
        plant.brake = sup.brake
        y = plant.step(T, tau, 0.0, tau_ext)
    return sup, np.array(rows)


def constants(sup):
    flt, rates = sup.residuals.filter, sup.rates
    return np.concatenate([flt.phi.ravel(), flt.g_prev.ravel(), flt.g_now.ravel(), rates.phi.ravel(),
                           rates.g_prev.ravel(), rates.g_now.ravel(), sup.thresholds_model.floor,
                           list(sup.isolator.extra.values())])


def init_patches():
    """Patches: the supervisor's start-up linear algebra in C's order."""
    l1 = _L1()
    return [mock.patch.object(dm, "discretise", discretise),
            mock.patch.object(dm.Differentiator, "impulse_response", impulse_response),
            mock.patch.object(thresholds.np, "sum", l1)]


def main():
    blas = constants(Supervisor({}, T))
    with contextlib.ExitStack() as stack:
        for p in init_patches():
            stack.enter_context(p)
        mine = constants(Supervisor({}, T))
    diff = blas != mine
    print(f"start-up constants: {int(diff.sum())} of {blas.size} differ, largest relative difference "
          f"{np.max(np.abs(blas - mine) / np.maximum(np.abs(blas), 1e-300)):.2g}")
    names = ["tau_m", "r1", "r2", "r3", "r4", "thr1", "thr2", "thr3", "thr4"]
    for component, t_fault, value in RUNS:
        stop = 6.0 if component is None else t_fault + 0.5
        s1, a = closed_loop(component, t_fault, value, stop)
        s2, b = closed_loop(component, t_fault, value, stop, c_order=True)
        band = REL_BAND * np.ptp(a, axis=0) + 1e-12
        worst = np.max(np.abs(a - b) / band, axis=0)
        same = [(s.first_alarm_time, s.isolated, s.mode, s.switch_time) for s in (s1, s2)]
        j = int(np.argmax(worst))
        print(f"{component or 'nominal':15s} samples differing {int(np.any(a != b, axis=1).sum()):5d}/{len(a)}, "
              f"largest |diff| / band {worst[j]:.2g} ({names[j]}), decisions {'same' if same[0] == same[1] else same}")


if __name__ == "__main__":
    main()
