"""Residuals r1..r4: the generated ARRs (:mod:`rfdi_fmu._arrs`) evaluated on sampled signals.

Each ARR is ``r = sum c_j D^n_j g_j`` over channels ``g`` (theta_m [rad], theta_o [rad], x [m],
sin theta_o [1], tau_cmd [N m]).  ARRs with derivatives (ARR1, ARR4) are evaluated entirely
through the filtered differentiator, every term with the same ``H(s)``, so ``r1 = H[ARR1]``
[N m], ``r4 = H[ARR4]`` [N m]; ARR2 [N] and ARR3 [rad] have no derivative and use the raw
samples (no lag).  The channel vector ``V`` (``V[4 c + j] = s^j H g_c`` for j = 0..2,
``V[4 c + 3] = g_c``) is shared with :mod:`rfdi_fmu.thresholds`.
"""
from __future__ import annotations

import math

import numpy as np

from . import _arrs
from .differentiator import Differentiator

CHANNELS = _arrs.CHANNELS
ARRS = _arrs.ARRS
SLOTS = 4          # per channel: H g, s H g, s^2 H g, raw g
RAW = 3
HOLDS = tuple("zoh" if c == "tau_cmd" else "foh" for c in CHANNELS)


def slot(channel: int, order: int, filtered: bool) -> int:
    if not filtered:
        if order:
            raise ValueError("an unfiltered ARR cannot contain derivatives")
        return SLOTS * channel + RAW
    return SLOTS * channel + order


def term_matrix(rows: list, filtered: tuple) -> np.ndarray:
    """rows: [(arr index, [(channel, order, coef), ...])] -> matrix over the channel vector."""
    m = np.zeros((len(rows), SLOTS * len(CHANNELS)))
    for i, (arr, terms) in enumerate(rows):
        for ch, order, coef in terms:
            m[i, slot(ch, order, filtered[arr])] += coef
    return m


class Residuals:
    """``update(theta_m, theta_o, x, tau_cmd)`` -> residuals r1..r4 at this sample.

    ``tau_cmd`` is the torque that acted over the period that just ended [N m].
    """

    def __init__(self, params: dict, period: float):
        self.params = params
        self.period = period
        self.filter = Differentiator(3, params["fdi_cutoff"], period, HOLDS)
        self.R = term_matrix(list(enumerate(_arrs.residual_terms(params))), _arrs.FILTERED)
        self.V = np.zeros(SLOTS * len(CHANNELS))
        self.r = np.zeros(len(ARRS))

    def update(self, theta_m: float, theta_o: float, x: float, tau_cmd: float) -> np.ndarray:
        g = (theta_m, theta_o, x, math.sin(theta_o), tau_cmd)
        z = self.filter.step(g)
        v = self.V.reshape(len(CHANNELS), SLOTS)
        v[:, :3] = z.T
        v[:, RAW] = g
        self.r = self.R @ self.V
        return self.r
