"""Least-squares fit of model parameters through the windowed replay (any model).

A :class:`Free` parameter is a nominal one (``effect is None``: the axis's ``m``, ``c``, ``k``;
the APVSEA's ``J_m``, ``k``, ...) or an effect's.  Each is optimised as ``value / scale`` so
that all unknowns are of order one; the bounds come from the declared physical ranges (the
model's :class:`Problem` knows them) unless narrowed.  The model itself enters only through
a :class:`Problem`: how to set parameters, the declared ranges and the replay residuals of a
batch of parameter sets (a batched problem gets its Jacobian from one batch of forward
differences, or from the residual's tangents where the problem offers them: the APVSEA's
variable-projection tangents, :func:`discrepancy.apvsea.replay_tangents`; otherwise scipy's
own finite differences are used).  The covariance is
``s^2 (J^T J)^-1`` from the final Jacobian (white-residual form); callers inflate it by
``N / N_eff`` (:func:`effective_samples`) because the windowed residual is correlated in
time, so that the reported uncertainties are not the optimistic white-noise ones.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np
from scipy.optimize import least_squares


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

    def narrowed(self, low: float, high: float) -> tuple[float, float]:
        """The declared range ``[low, high]`` narrowed by this parameter's own bounds."""
        return (low if self.low is None else max(low, self.low),
                high if self.high is None else min(high, self.high))


class Problem(Protocol):
    """What :func:`fit` (and :mod:`discrepancy.effects`) need to know of a model."""

    batched: bool

    def bounds(self, free: Free) -> tuple[float, float]:
        """Declared range of ``free``, narrowed by its own bounds."""

    def with_values(self, model: Any, free: Sequence[Free], values) -> Any:
        """``model`` with the ``free`` parameters set to ``values`` (their own units)."""

    def residuals(self, models: Sequence[Any], rec: Any, length: int) -> list[np.ndarray]:
        """Flat replay residual of ``rec`` for each of ``models`` (one batch)."""

    # optional: tangents(model, perturbed, rec, length) -> list of flat residual changes from
    # ``model`` to each of ``perturbed`` to first order, or None (then forward differences)


@dataclass(frozen=True)
class Fit:
    """Result: the fitted ``model``, values and white-residual standard deviations by label,
    ``rss`` (squared residual units) and ``n`` residual samples of the training record."""

    model: Any
    values: dict[str, float]
    sigma: dict[str, float]
    rss: float
    n: int

    @property
    def rmse(self) -> float:
        return float(np.sqrt(self.rss / self.n))


def effective_samples(residual: np.ndarray) -> float:
    """``N / (1 + 2 sum rho_k)`` for the ``(W, L)`` windowed residual, summing the
    within-window autocorrelation ``rho_k`` up to its first drop below 0.05.  (A
    multi-channel replay stacks its channels' windows along the first axis.)"""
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


def fit(problem: Problem, model: Any, free: list[Free], x0: list[float], rec: Any, length: int,
        max_nfev: int = 40, tol: float = 1e-6) -> Fit:
    """Minimise the windowed replay residual of ``rec`` over the ``free`` parameters of
    ``model`` (a model of ``problem``).

    ``x0`` are starting values (clipped into the bounds); ``tol`` the relative tolerance on
    the cost and the parameters.  Raises ``ValueError`` if the record is shorter than one
    window.
    """
    scale = np.array([f.scale for f in free])
    lo = np.array([problem.bounds(f)[0] for f in free]) / scale
    hi = np.array([problem.bounds(f)[1] for f in free]) / scale
    z0 = np.clip(np.asarray(x0, dtype=float) / scale, lo, hi)
    last: dict = {}
    tangents = getattr(problem, "tangents", None)

    def fun(z):
        r = problem.residuals([problem.with_values(model, free, z * scale)], rec, length)[0]
        last.update(z=z.copy(), r=r)
        return r

    def jac(z):
        # forward differences as scipy's '2-point' (step 1e-4 max(1, |z|), away from a bound)
        h = 1e-4 * np.maximum(1.0, np.abs(z))
        h = np.where(z + h > hi, -h, h)
        zs = [z + h[i] * np.eye(len(z))[i] for i in range(len(z))]
        if tangents is not None:
            got = tangents(problem.with_values(model, free, z * scale),
                           [problem.with_values(model, free, zi * scale) for zi in zs], rec, length)
            if got is not None:
                return np.stack([t / hi_ for t, hi_ in zip(got, h)], axis=1)
        fresh = "z" not in last or not np.array_equal(last["z"], z)
        rs = problem.residuals(([problem.with_values(model, free, z * scale)] if fresh else [])
                               + [problem.with_values(model, free, zi * scale) for zi in zs], rec, length)
        r0 = rs.pop(0) if fresh else last["r"]
        return np.stack([(ri - r0) / hi_ for ri, hi_ in zip(rs, h)], axis=1)

    res = least_squares(fun, z0, jac=jac if problem.batched else "2-point", bounds=(lo, hi), method="trf",
                        diff_step=1e-4, x_scale=1.0, max_nfev=max_nfev, ftol=tol, xtol=tol, gtol=1e-8)
    x = res.x * scale
    r = res.fun
    n, p = r.size, len(free)
    rss = float(r @ r)
    # covariance in the scaled unknowns (all of order one), then in the parameters' units: in
    # the units directly, J^T J spans 30 decades (k3 ~ 1e9 N/m^3 next to J_m ~ 1e-5 kg m^2)
    # and the pseudo-inverse cut off the weakest direction, reporting sigma ~ 0 for it
    Jz = res.jac
    cov = np.linalg.pinv(Jz.T @ Jz) * rss / max(n - p, 1) * np.outer(scale, scale)
    sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    fitted = problem.with_values(model, free, x)
    return Fit(fitted, {f.label: float(v) for f, v in zip(free, x)},
               {f.label: float(s) for f, s in zip(free, sig)}, rss, n)
