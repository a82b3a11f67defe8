"""Causal filtered differentiator: a state-variable filter giving ``H u``, ``s H u``, ``s^2 H u``.

``H(s) = wc^n / (s + wc)^n`` (n = ``order``, unit DC gain, ``n`` real poles at ``-wc``
[rad/s]), realised in controllable canonical form, whose states are exactly ``H u`` and its
first ``n - 1`` time derivatives.  Applying the *same* ``H`` to every term of an ARR keeps
the residual consistent: ``H[r] = sum_i c_i s^k_i H[g_i]`` is zero whenever ``r`` is, so the
filter's lag (group delay ``n / wc`` [s] at low frequency) cancels in the residual instead
of appearing as a false residual.

Discretisation at period ``T`` [s], exact for the hold of each channel:

* ``foh`` (sampled sensor signals): the input is linear between samples (triangle hold),
  ``z[k] = Phi z[k-1] + (E12 - E13) u[k-1] + E13 u[k]`` from the matrix exponential of the
  augmented system;
* ``zoh`` (the torque command): ``z[k] = Phi z[k-1] + Gamma u[k]``, ``u[k]`` the value held
  over the period ``(t[k-1], t[k])`` that just ended.

The noise gain of output ``j`` is the l1 norm of its discrete impulse response: a channel
error bounded by ``eps`` gives an output error bounded by ``eps * gain`` (used by
:mod:`rfdi_fmu.thresholds`).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ._differentiator import STEPPER
from .startup import N_MAX, Discretisation


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of an 18-term Taylor series (small matrices),
    by numpy products (:func:`discretise_blas` only; the supervisor uses :mod:`rfdi_fmu.startup`)."""
    norm = float(np.max(np.sum(np.abs(a), axis=1)))
    s = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    b = a / (2 ** s)
    out = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for i in range(1, 19):
        term = term @ b / i
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def companion(order: int, wc: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ``wc^n / (s + wc)^n``; state ``z_j = s^j H u``, j = 0..n-1."""
    coeffs = [math.comb(order, j) * wc ** (order - j) for j in range(order + 1)]   # of s^j
    a = np.zeros((order, order))
    a[:-1, 1:] = np.eye(order - 1)
    a[-1, :] = [-coeffs[j] for j in range(order)]
    b = np.zeros(order)
    b[-1] = wc ** order
    return a, b


def discretise(order: int, wc: float, period: float, hold: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, G_prev, G_now): ``z[k] = Phi z[k-1] + G_prev u[k-1] + G_now u[k]``, computed by
    :class:`rfdi_fmu.startup.Discretisation` (every sum left to right: the same bits on every
    CPU and in the compiled supervisor; docs/rfdi.md, "No BLAS in the supervisor")."""
    if hold not in ("foh", "zoh"):
        raise ValueError(f"hold {hold!r}: expected 'foh' or 'zoh'")
    if not 1 <= order <= N_MAX - 2:
        raise ValueError(f"filter order {order}: 1..{N_MAX - 2}")
    d = _discretisation(order, wc, period, hold == "foh")
    n = order
    return (np.array(d.phi[:n * n]).reshape(n, n), np.array(d.g_prev[:n]), np.array(d.g_now[:n]))


def discretise_blas(order: int, wc: float, period: float, hold: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`discretise` by numpy's products (:func:`expm`; OpenBLAS, its bits depend on the CPU's
    kernel): the independent reference the tests compare :func:`discretise` with (to ~1e-12)."""
    a, b = companion(order, wc)
    n = order
    m = np.zeros((n + 2, n + 2))
    m[:n, :n] = a
    m[:n, n] = b
    m[n, n + 1] = 1.0 / period
    e = expm(m * period)
    phi, e12, e13 = e[:n, :n], e[:n, n], e[:n, n + 1]
    if hold == "foh":
        return phi, e12 - e13, e13
    if hold == "zoh":
        return phi, np.zeros(n), e12
    raise ValueError(f"hold {hold!r}: expected 'foh' or 'zoh'")


class Differentiator:
    """``order``-th order filtered differentiator over several channels at once.

    ``step(u)`` takes one sample per channel (``u[k]``; for ``zoh`` channels the value held
    over the period that just ended) and returns the array ``Z[j, c] = s^j H u_c`` at
    ``t_k``, j = 0..order-1.  ``reset(u)`` starts in steady state at ``u`` (all derivatives 0).
    """

    def __init__(self, order: int, wc: float, period: float, holds: tuple[str, ...]):
        if order < 1 or wc <= 0.0 or period <= 0.0:
            raise ValueError(f"differentiator: order {order} >= 1, wc {wc} > 0 rad/s, period {period} > 0 s")
        self.order, self.wc, self.period, self.holds = order, wc, period, tuple(holds)
        phi = None
        gp = np.zeros((order, len(holds)))
        gn = np.zeros((order, len(holds)))
        for c, hold in enumerate(holds):
            phi, gp[:, c], gn[:, c] = discretise(order, wc, period, hold)
        self.phi, self.g_prev, self.g_now = phi, gp, gn
        self.z = np.zeros((order, len(holds)))
        self.u_prev = np.zeros(len(holds))
        self.started = False

    def reset(self, u) -> None:
        u = np.asarray(u, dtype=float)
        self.z = np.zeros((self.order, len(self.holds)))
        self.z[0] = u
        self.u_prev = u.copy()
        self.started = True

    def step(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if not self.started:
            self.reset(u)
            return self.z
        # Phi z summed left to right (no BLAS: docs/rfdi.md), as the fused and the generated C code
        phi, z, gp, gn, up = self.phi, self.z, self.g_prev, self.g_now, self.u_prev
        n, m = z.shape
        new = np.empty((n, m))
        for i in range(n):
            for c in range(m):
                acc = phi[i, 0] * z[0, c]
                for j in range(1, n):
                    acc = acc + phi[i, j] * z[j, c]
                new[i, c] = acc + gp[i, c] * up[c] + gn[i, c] * u[c]
        self.z = new
        self.u_prev = u
        return self.z

    def scalar_stepper(self, output: int):
        """The same filter as straight-line float code, for the per-sample loop.

        Returns ``f(u_0, .., u_{m-1}) -> (s^output H u_c for each channel c)`` with its own
        state, started like :meth:`step` (the first sample resets); generated
        (:mod:`rfdi_fmu._differentiator`) for the sizes the supervisor uses.  The same
        operations as :meth:`step`; the matrix product is summed left to right instead of by
        BLAS, so the results agree with it to rounding.
        """
        n, m = self.order, len(self.holds)
        if not 0 <= output < n:
            raise ValueError(f"output {output}: expected 0..{n - 1}")
        try:
            make = STEPPER[n, m, output]
        except KeyError:
            raise ValueError(f"scalar stepper of order {n}, {m} channels, output {output}: generated for "
                             f"{sorted(STEPPER)} (codegen.unrolled.STEPPERS, then python -m codegen)") from None
        consts = ([float(v) for v in self.phi.ravel()] + [float(v) for v in self.g_prev.ravel()]
                  + [float(v) for v in self.g_now.ravel()])
        state = [float(v) for v in self.z.ravel()] + [float(v) for v in self.u_prev]
        return make(*consts, self.started, *state)

    def impulse_response(self, hold: str, samples: int | None = None) -> np.ndarray:
        """Response ``h[k, j]`` of output ``s^j H`` to a unit sample of a ``hold`` channel at
        k = 0 (all other samples 0).  ``sum_k |sum_j c_j h[k, j]|`` bounds ``|sum_j c_j s^j H e|``
        per unit bound on the channel error ``|e[k]|``."""
        if samples is None:
            samples = impulse_samples(self.order, self.wc, self.period)
        return _impulse_response(self.order, self.wc, self.period, hold, samples)


@functools.lru_cache(maxsize=64)
def _discretisation(order: int, wc: float, period: float, foh: bool) -> Discretisation:
    return Discretisation(order, wc, period, foh)


@functools.lru_cache(maxsize=256)
def l1_gain(order: int, wc: float, period: float, foh: bool, c0: float, c1: float, c2: float) -> float:
    """``sum_k |sum_j c_j h[k, j]|`` over :func:`impulse_samples` samples of the impulse response of
    a ``foh`` (else ``zoh``) channel: :meth:`rfdi_fmu.startup.Discretisation.l1_gain` (left to
    right), computed once per filter and coefficients (pure Python: about 0.1 s each)."""
    return _discretisation(order, wc, period, foh).l1_gain(c0, c1, c2, impulse_samples(order, wc, period))


def impulse_samples(order: int, wc: float, period: float) -> int:
    """Samples of an impulse response the noise gains sum over: 40 time constants per order."""
    return int(40.0 * order / (wc * period)) + 10


@functools.lru_cache(maxsize=32)
def _impulse_response(order: int, wc: float, period: float, hold: str, samples: int) -> np.ndarray:
    """:meth:`Differentiator.impulse_response`, computed once per filter (a read-only array:
    every supervisor instance of the same settings shares it); ``Phi z`` summed left to right,
    as :meth:`rfdi_fmu.startup.Discretisation.l1_gain` steps it."""
    d = Discretisation(order, wc, period, hold == "foh")
    n = order
    out = np.zeros((samples, order))
    z = list(d.g_now[:n])              # u[0] = 1 enters as the newest sample
    for k in range(samples):
        out[k] = z
        zn = []
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc = acc + d.phi[i * n + j] * z[j]
            zn.append(acc + d.g_prev[i] if k == 0 else acc)   # ... and then as the previous one (foh)
        z = zn
    out.setflags(write=False)
    return out
