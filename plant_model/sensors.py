"""Sensors of the APVSEA: two incremental encoders and the spring potentiometer.

All are sampled at the communication points (default every 1 ms).  Each sensor maps the true
value to a reading through its resolution, noise and fault mode (see :mod:`plant_model.faults`).
"""
from __future__ import annotations

import math

import numpy as np


class Encoder:
    """Incremental encoder of ``cpr`` counts per revolution: reading = floor(theta / q) q,
    q = 2 pi / cpr [rad].  Mode 1 holds the last count, mode 2 reads 0."""

    def __init__(self, cpr: int):
        self.q = 2.0 * math.pi / cpr
        self.last = 0.0

    def read(self, theta: float, mode: int) -> float:
        if mode == 0:
            self.last = math.floor(theta / self.q) * self.q
        elif mode == 2:
            self.last = 0.0
        return self.last


class Potentiometer:
    """Linear potentiometer on the spring, read by a ``bits``-bit ADC over +-``range`` [m].

    reading = clip(round((x(t - delay) + n) / q) q, -range, range), q = 2 range / 2^bits,
    n ~ N(0, noise^2) from a seeded generator (same seed, same readings).  ``delay`` [s] is
    realised on the sample history by linear interpolation.  Mode 1 reads -range (wiper open),
    mode 2 holds the last reading.
    """

    _BLOCK = 4096

    def __init__(self, range_: float, bits: int, noise: float, delay: float, seed: int):
        self.range = range_
        self.q = 2.0 * range_ / (1 << int(bits))
        self.noise = noise
        self.delay = delay
        self._rng = np.random.default_rng(seed)
        self._n = self._rng.standard_normal(self._BLOCK)
        self._i = 0
        self._hist: list[float] = []
        self.last = 0.0

    def _delayed(self, x: float, step: float) -> float:
        if self.delay <= 0.0:
            return x
        self._hist.append(x)
        lag = self.delay / step
        n = len(self._hist)
        keep = int(lag) + 2
        if n > keep:
            del self._hist[: n - keep]
            n = keep
        pos = max(n - 1 - lag, 0.0)
        i = int(pos)
        frac = pos - i
        return self._hist[i] if i + 1 >= n else (1 - frac) * self._hist[i] + frac * self._hist[i + 1]

    def _noise(self) -> float:
        if self._i == self._BLOCK:
            self._n = self._rng.standard_normal(self._BLOCK)
            self._i = 0
        v = self._n[self._i]
        self._i += 1
        return float(v)

    def read(self, x: float, mode: int, step: float) -> float:
        xd = self._delayed(x, step)
        n = self._noise() * self.noise
        if mode == 0:
            v = round((xd + n) / self.q) * self.q
            self.last = min(max(v, -self.range), self.range)
        elif mode == 1:
            self.last = -self.range
        return self.last
