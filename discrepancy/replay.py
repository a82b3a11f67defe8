"""Drift-free replay of measured inputs through the axis model: multiple shooting.

A plant with a free integrator, measured in closed loop, cannot be replayed open loop over a
whole log: the smallest error in the initial state or in a parameter makes the simulated
position drift away, and drift would look like missing physics.  The record is cut into
consecutive windows of ``length`` samples; each window starts from the measured position
and a Savitzky-Golay velocity, and its initial state ``(y0, v0)`` is then corrected by least
squares (variable projection: the output's sensitivity to ``y0`` and ``v0`` comes from two
perturbed runs in the same batch).  With backlash, the unmeasured position of the mass in
the play is chosen per window among :meth:`~plant_model.axis.Axis.slack_options`.  The windows
run in C (:func:`discrepancy.kernel.axis_run`) where a compiler is at hand, else through
:meth:`~plant_model.axis.Axis.run` in numpy.  What remains in a window is what the model's dynamics
get wrong over ``length * dt`` seconds, never an accumulated drift.  Samples after the last
full window are not used.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from plant_model.axis import Axis
from discrepancy import kernel

#: Default window duration [s]: long enough for a force error to show as a position error
#: well above encoder noise, short enough that the model's errors do not grow large.
WINDOW_S = 0.25
#: Savitzky-Golay window for the measured velocity [samples] (quadratic fit).
SG_SAMPLES = 11


@dataclass(frozen=True)
class AxisRecord:
    """Measured input ``u``, position ``y`` [m], velocity estimate ``v`` [m/s], step ``dt`` [s]."""

    label: str
    u: np.ndarray
    y: np.ndarray
    v: np.ndarray
    dt: float

    @classmethod
    def from_arrays(cls, label: str, u: np.ndarray, y: np.ndarray, dt: float) -> "AxisRecord":
        u = np.asarray(u, dtype=float)
        y = np.asarray(y, dtype=float)
        v = savgol_filter(y, SG_SAMPLES, 2, deriv=1, delta=dt)
        return cls(label, u, y, v, dt)

    def __len__(self) -> int:
        return len(self.y)


@dataclass(frozen=True)
class Replay:
    """Windows of a replay: measured ``y`` and predicted ``pred`` [m], shape ``(W, L)``;
    ``index`` the record sample of each entry."""

    y: np.ndarray
    pred: np.ndarray
    index: np.ndarray

    @property
    def residual(self) -> np.ndarray:
        """Measured minus replayed position [m], shape ``(W, L)``."""
        return self.y - self.pred

    @property
    def rmse(self) -> float:
        """Root-mean-square residual [m]."""
        return float(np.sqrt(np.mean(self.residual ** 2)))

    @property
    def fit_pct(self) -> float:
        """``100 (1 - |e| / |y - window mean of y|)`` [%]: 100 is perfect, 0 no better than
        holding each window's mean position."""
        dev = self.y - self.y.mean(axis=1, keepdims=True)
        return float(100.0 * (1.0 - np.linalg.norm(self.residual) / max(np.linalg.norm(dev), 1e-300)))


def window_length(dt: float, window_s: float = WINDOW_S) -> int:
    """Samples per window for a sampling step ``dt`` [s] (at least 20)."""
    return max(20, int(round(window_s / dt)))


def replay_axis(axis: Axis, rec: AxisRecord, length: int, iterations: int = 2) -> Replay:
    """Replay ``rec.u`` through ``axis`` in windows of ``length`` samples (see module doc);
    ``iterations`` Gauss-Newton updates of each window's initial state."""
    W = len(rec) // length
    if W < 1:
        raise ValueError(f"record {rec.label!r} has {len(rec)} samples, fewer than one window ({length})")
    n = W * length
    ud = axis.delayed_input(rec.u, rec.dt)[:n].reshape(W, length)
    Y = rec.y[:n].reshape(W, length)
    y0 = Y[:, 0]
    v0 = rec.v[:n:length]
    dy = 1e-6 * max(float(np.ptp(rec.y)), 1e-9)
    dv = 1e-4 * max(float(np.std(rec.v)), 1e-9)
    slack = axis.slack_options()
    S = len(slack)
    # every start position in the play at once: windows tiled S times along the batch
    Yt = np.tile(Y, (S, 1))
    y0t, v0t = np.tile(y0, S), np.tile(v0, S)
    pred = _projected(axis, np.tile(ud, (S, 1)), Yt, rec.dt, y0t + np.repeat(slack, W), y0t, v0t,
                      dy, dv, iterations).reshape(S, W, length)
    best = np.argmin(np.sum((Y[None] - pred) ** 2, axis=2), axis=0)
    return Replay(Y, pred[best, np.arange(W)], np.arange(n).reshape(W, length))


def _sensitivities(axis: Axis, ud, dt, yt0, y0, v0, dy, dv):
    """Windows replayed from true position ``yt0``, reading ``y0``, velocity ``v0``, and the
    output's sensitivities to the initial position and velocity (perturbed runs)."""
    B, length = ud.shape
    U = np.concatenate([ud, ud, ud])
    sims = kernel.axis_run(axis, U, dt,
                           y0=np.concatenate([yt0, yt0 + dy, yt0]),
                           v0=np.concatenate([v0, v0, v0 + dv]),
                           out0=np.concatenate([y0, y0 + dy, y0])).reshape(3, B, length)
    base = sims[0]
    return base, (sims[1] - base) / dy, (sims[2] - base) / dv


def _projected(axis: Axis, ud, Y, dt, yt0, y0, v0, dy, dv, iterations: int) -> np.ndarray:
    """Windows replayed from true position ``yt0``, reading ``y0``, velocity ``v0``, then
    corrected by ``iterations`` Gauss-Newton updates of ``(y0, v0)``."""
    for _ in range(iterations):
        base, sy, sv = _sensitivities(axis, ud, dt, yt0, y0, v0, dy, dv)
        c1, c2 = _ls2(sy, sv, Y - base)
        yt0, y0, v0 = yt0 + c1, y0 + c1, v0 + c2
    return base + c1[:, None] * sy + c2[:, None] * sv


def _ls2(sy, sv, e):
    """Per-window least squares of ``e`` on the two columns ``sy``, ``sv``."""
    a11 = np.einsum("wl,wl->w", sy, sy)
    a12 = np.einsum("wl,wl->w", sy, sv)
    a22 = np.einsum("wl,wl->w", sv, sv)
    b1 = np.einsum("wl,wl->w", sy, e)
    b2 = np.einsum("wl,wl->w", sv, e)
    det = a11 * a22 - a12 * a12
    det = np.where(np.abs(det) > 1e-12 * (a11 * a22 + 1e-300), det, np.inf)
    c1 = (a22 * b1 - a12 * b2) / det
    c2 = (a11 * b2 - a12 * b1) / det
    return c1, c2
