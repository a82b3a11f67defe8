"""The least-squares core of the measured-data workflow (:mod:`discrepancy.calibrate`)."""
import numpy as np

from discrepancy.calibrate import Free, fit


class Linear:
    """y = a u1 + b u2 + noise: residuals of a batch of (a, b) models; any scales."""

    batched = False

    def __init__(self, u, y):
        self.u, self.y = u, y

    def bounds(self, free):
        return free.narrowed(-np.inf, np.inf)

    def with_values(self, model, free, values):
        return dict(model, **{f.name: float(v) for f, v in zip(free, values)})

    def residuals(self, models, rec, length):
        return [self.y - (m["a"] * self.u[0] + m["b"] * self.u[1]) for m in models]


def test_uncertainties_hold_when_the_parameters_differ_by_many_decades():
    """sigma from the fit equals the textbook s^2 (X^T X)^-1 even with b ~ 1e12 next to
    a ~ 1e-5 (as k3 [N/m^3] next to J_m [kg m^2]); taking the pseudo-inverse in the
    parameters' own units had reported sigma ~ 0 for the weak direction."""
    rng = np.random.default_rng(0)
    n = 400
    u = np.stack([rng.normal(size=n), 1e-17 * rng.normal(size=n)])
    a, b = 2e-5, 3e12
    y = a * u[0] + b * u[1] + 1e-6 * rng.normal(size=n)
    prob = Linear(u, y)
    res = fit(prob, {"a": 0.0, "b": 0.0}, [Free(None, "a", 1e-5), Free(None, "b", 1e12)], [1e-5, 1e12], None, n,
              max_nfev=50, tol=1e-12)
    D = np.array([1.0, 1e17])                 # the reference solved with unit-sized columns
    Xs = u.T * D
    cs, *_ = np.linalg.lstsq(Xs, y, rcond=None)
    coef = cs * D
    r = y - Xs @ cs
    cov = np.linalg.inv(Xs.T @ Xs) * (r @ r) / (n - 2) * np.outer(D, D)
    np.testing.assert_allclose([res.values["a"], res.values["b"]], coef, rtol=1e-6)
    np.testing.assert_allclose([res.sigma["a"], res.sigma["b"]], np.sqrt(np.diag(cov)), rtol=1e-3)
