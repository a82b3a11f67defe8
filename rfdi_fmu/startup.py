"""The filters' discretisation in a fixed operation order, so that C computes the same bits.

:func:`rfdi_fmu.differentiator.discretise` gives ``(Phi, G_prev, G_now)`` of ``wc^n / (s + wc)^n``
at period ``T`` [s] from the matrix exponential of the augmented system.  :class:`Discretisation`
is that arithmetic with every sum left to right and one rounding per operation (numpy products
would use the CPU's OpenBLAS kernel, whose bits depend on the machine: docs/rfdi.md, "No BLAS in
the supervisor"), in the subset that :mod:`codegen.pyc` translates (the compiled supervisor's
start-up, ``fmus/sup_c/rfdi_core_generated.h``).  ``discretise`` and the noise gains
(``differentiator.l1_gain``) are computed by it; the numpy version
(``differentiator.discretise_blas``) agrees to about 1e-12 relative.
"""
from __future__ import annotations

import math

N_MAX = 5
"""Largest augmented system: filter order 3 + the two hold states."""


class Discretisation:
    """``Discretisation(order, wc, period, foh)``: ``phi`` (``order x order``), ``g_prev``, ``g_now``
    (``order``) as flat row-major lists, as :func:`rfdi_fmu.differentiator.discretise` with the
    hold ``"foh"`` (``foh`` true) or ``"zoh"``; wc [rad/s], period [s]."""

    def __init__(self, order: int, wc: float, period: float, foh: bool):
        self.m = [0.0] * 25
        self.e = [0.0] * 25
        self.term = [0.0] * 25
        self.prod = [0.0] * 25
        self.phi = [0.0] * 9
        self.g_prev = [0.0] * 3
        self.g_now = [0.0] * 3
        self.z = [0.0] * 3
        self.zn = [0.0] * 3
        n = order
        self.order = order
        size = n + 2
        self.size = size
        # companion form of wc^n / (s + wc)^n (differentiator.companion), times the period
        binom = 1
        for j in range(n):
            if j > 0:
                binom = binom * (n - j + 1) // j
            self.m[(n - 1) * size + j] = -(binom * wc ** (n - j)) * period
        for i in range(n - 1):
            self.m[i * size + i + 1] = 1.0 * period
        self.m[(n - 1) * size + n] = wc ** n * period
        self.m[n * size + n + 1] = 1.0 / period * period
        self.expm()
        for i in range(n):
            for j in range(n):
                self.phi[i * n + j] = self.e[i * size + j]
            if foh:
                self.g_prev[i] = self.e[i * size + n] - self.e[i * size + n + 1]
                self.g_now[i] = self.e[i * size + n + 1]
            else:
                self.g_prev[i] = 0.0
                self.g_now[i] = self.e[i * size + n]

    def matmul(self, which: int) -> None:
        """``prod = term @ m`` (which 0) or ``prod = e @ e`` (which 1), sums left to right."""
        size = self.size
        for i in range(size):
            for j in range(size):
                acc = 0.0
                for k in range(size):
                    if which == 0:
                        acc = acc + self.term[i * size + k] * self.m[k * size + j]
                    else:
                        acc = acc + self.e[i * size + k] * self.e[k * size + j]
                self.prod[i * size + j] = acc

    def expm(self) -> None:
        """``e = exp(m)``: scaling and squaring of the 18-term Taylor series (differentiator.expm)."""
        size = self.size
        norm = 0.0
        for i in range(size):
            row = 0.0
            for j in range(size):
                row = row + abs(self.m[i * size + j])
            norm = max(norm, row)
        s = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
        scale = 1.0
        for _ in range(s):
            scale = scale * 2.0
        for i in range(size * size):
            self.m[i] = self.m[i] / scale
            self.e[i] = 0.0
            self.term[i] = 0.0
        for i in range(size):
            self.e[i * size + i] = 1.0
            self.term[i * size + i] = 1.0
        for t in range(1, 19):
            self.matmul(0)
            for i in range(size * size):
                self.term[i] = self.prod[i] / t
                self.e[i] = self.e[i] + self.term[i]
        for _ in range(s):
            self.matmul(1)
            for i in range(size * size):
                self.e[i] = self.prod[i]

    def l1_gain(self, c0: float, c1: float, c2: float, samples: int) -> float:
        """``sum_k |c0 h[k, 0] + c1 h[k, 1] + c2 h[k, 2]|`` over the first ``samples`` samples of the
        impulse response ``h[k, j]`` of output ``s^j H`` to a unit sample of this hold at k = 0
        (:meth:`rfdi_fmu.differentiator.Differentiator.impulse_response`; the coefficients beyond
        the order are ignored): the bound of ``|sum_j c_j s^j H e|`` per unit bound on ``|e|``, as
        the thresholds' noise part uses it, summed left to right."""
        n = self.order
        for i in range(n):
            self.z[i] = self.g_now[i]
        total = 0.0
        for k in range(samples):
            y = c0 * self.z[0]
            if n > 1:
                y = y + c1 * self.z[1]
            if n > 2:
                y = y + c2 * self.z[2]
            total = total + abs(y)
            for i in range(n):
                acc = 0.0
                for j in range(n):
                    acc = acc + self.phi[i * n + j] * self.z[j]
                self.zn[i] = acc + self.g_prev[i] if k == 0 else acc
            for i in range(n):
                self.z[i] = self.zn[i]
        return total
