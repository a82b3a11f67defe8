"""Least-squares fit of axis parameters through the windowed replay.

A :class:`Free` parameter is a nominal one (``effect is None``: ``m``, ``c``, ``k``) or an
effect's.  Each is optimised as ``value / scale`` so that all unknowns are of order one; the
bounds come from the declared physical ranges unless narrowed.  The covariance is
``s^2 (J^T J)^-1`` from the final Jacobian (white-residual form); callers inflate it by
``N / N_eff`` (:func:`effective_samples`) because the windowed residual is correlated in
time, so that the reported uncertainties are not the optimistic white-noise ones.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from plant_model.axis import BY_NAME, EFFECTS, Axis
from discrepancy.replay import Record, replay


@dataclass(frozen=True)
class Free:
    """One fitted parameter: ``effect`` (``None`` for a nominal one), ``name``, ``scale``
    [its unit] and optional bounds narrower than the declared range."""

    effect: str | None
    name: str
    scale: float
    low: float | None = None
    high: float | None = None

    @property
    def label(self) -> str:
        return self.name if self.effect is None else f"{self.effect}.{self.name}"

    def bounds(self) -> tuple[float, float]:
        decl = BY_NAME[self.name] if self.effect is None else EFFECTS[self.effect].by_name[self.name]
        lo = decl.low if self.low is None else max(decl.low, self.low)
        hi = decl.high if self.high is None else min(decl.high, self.high)
        return lo, hi


@dataclass(frozen=True)
class Fit:
    """Result: the fitted ``axis``, values and white-residual standard deviations by label,
    ``rss`` [m^2] and ``n`` residual samples of the training record."""

    axis: Axis
    values: dict[str, float]
    sigma: dict[str, float]
    rss: float
    n: int

    @property
    def rmse(self) -> float:
        return float(np.sqrt(self.rss / self.n))


def with_values(axis: Axis, free: list[Free], values: np.ndarray) -> Axis:
    """``axis`` with the ``free`` parameters set to ``values`` (their own units)."""
    params = dict(axis.params)
    effects = {k: dict(v) for k, v in axis.effects.items()}
    for f, val in zip(free, values):
        if f.effect is None:
            params[f.name] = float(val)
        else:
            effects.setdefault(f.effect, {})[f.name] = float(val)
    return Axis.from_dict(params, effects)


def effective_samples(residual: np.ndarray) -> float:
    """``N / (1 + 2 sum rho_k)`` for the ``(W, L)`` windowed residual, summing the
    within-window autocorrelation ``rho_k`` up to its first drop below 0.05."""
    W, L = residual.shape
    e = residual - residual.mean()
    var = float(np.mean(e * e))
    if var <= 0.0:
        return float(residual.size)
    tau = 1.0
    for k in range(1, L):
        rho = float(np.mean(e[:, k:] * e[:, :-k])) / var
        if rho < 0.05:
            break
        tau += 2.0 * rho
    return float(np.clip(residual.size / tau, W, residual.size))


def fit(axis: Axis, free: list[Free], x0: list[float], rec: Record, length: int,
        max_nfev: int = 40) -> Fit:
    """Minimise the windowed replay residual of ``rec`` over the ``free`` parameters.

    ``x0`` are starting values (clipped into the bounds).  Raises ``ValueError`` if the
    record is shorter than one window.
    """
    scale = np.array([f.scale for f in free])
    lo = np.array([f.bounds()[0] for f in free]) / scale
    hi = np.array([f.bounds()[1] for f in free]) / scale
    z0 = np.clip(np.asarray(x0, dtype=float) / scale, lo, hi)

    def fun(z):
        return replay(with_values(axis, free, z * scale), rec, length).residual.ravel()

    res = least_squares(fun, z0, bounds=(lo, hi), method="trf", diff_step=1e-4,
                        x_scale=1.0, max_nfev=max_nfev, ftol=1e-6, xtol=1e-6, gtol=1e-8)
    x = res.x * scale
    r = res.fun
    n, p = r.size, len(free)
    rss = float(r @ r)
    J = res.jac / scale[None, :]          # d residual / d value
    cov = np.linalg.pinv(J.T @ J) * rss / max(n - p, 1)
    sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    fitted = with_values(axis, free, x)
    return Fit(fitted, {f.label: float(v) for f, v in zip(free, x)},
               {f.label: float(s) for f, s in zip(free, sig)}, rss, n)
