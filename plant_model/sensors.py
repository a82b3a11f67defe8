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


class Xoshiro:
    """xoshiro256** seeded by splitmix64, uniform in (0, 1]: the generator of the C FMU
    (``fmus/me_c/apvsea_fmi2.c``), so both plants draw the same spikes."""

    _M = (1 << 64) - 1

    def __init__(self, seed: int):
        m, s = self._M, []
        for _ in range(4):
            seed = (seed + 0x9E3779B97F4A7C15) & m
            z = seed
            z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
            z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
            s.append(z ^ (z >> 31))
        self.s = s

    def uniform(self) -> float:
        m = self._M
        s0, s1, s2, s3 = self.s
        x = (s1 * 5) & m
        r = ((((x << 7) | (x >> 57)) & m) * 9) & m
        t = (s1 << 17) & m
        s2 ^= s0
        s3 ^= s1
        s1 ^= s2
        s0 ^= s3
        s2 ^= t
        s3 = ((s3 << 45) | (s3 >> 19)) & m
        self.s = [s0, s1, s2, s3]
        return ((r >> 11) + 1) * 2.0 ** -53


#: Offset of the spike generator's seed from the noise seed ("SPIKE").
SPIKE_SEED = 0x5350494B45

#: splitmix64's increment (the golden ratio in 64 bits).
GAMMA = 0x9E3779B97F4A7C15


def noise_uniforms(seed: int, start: int, n: int) -> np.ndarray:
    """Uniforms ``u_j`` in (0, 1] for ``j = start + 1 .. start + n`` of the counter-based
    generator of the potentiometer's noise: ``u_j = ((mix(seed + j GAMMA) >> 11) + 1) 2^-53``,
    ``mix`` splitmix64's output function, all mod 2^64.  ``u_j`` is the ``j``-th output of
    splitmix64 seeded with ``seed``, so the C plant (``fmus/me_c/apvsea_fmi2.c``) draws the
    same numbers one at a time; here a block at once (numpy's uint64 arithmetic wraps)."""
    z = np.arange(start + 1, start + n + 1, dtype=np.uint64) * np.uint64(GAMMA) + np.uint64(int(seed) & Xoshiro._M)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z ^= z >> np.uint64(31)
    return ((z >> np.uint64(11)) + np.uint64(1)).astype(np.float64) * 2.0 ** -53


def box_muller(u1: float, u2: float) -> float:
    """A standard normal number from two uniforms in (0, 1]: sqrt(-2 ln u1) cos(2 pi u2), with
    libm's functions in the C plant's order of operations (same bits on the same machine)."""
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


class Potentiometer:
    """Linear potentiometer on the spring, read by a ``bits``-bit ADC over +-``range`` [m].

    reading = clip(round((x(t - delay) + n + s) / q) q, -range, range), q = 2 range / 2^bits,
    n = noise g, g the next standard normal number of the seeded noise stream: Box-Muller
    (:func:`box_muller`) on consecutive pairs of :func:`noise_uniforms` (same seed, same
    readings; the C plant's stream, so both plants read the same).  ``delay`` [s] is
    realised on the sample history by linear interpolation.  ``s`` is a spike: in each sample,
    with probability ``spike_rate * step`` [1/s * s], ``+-spike_amp`` [m] (either sign equally
    likely) from a :class:`Xoshiro` stream seeded by ``seed ^ SPIKE_SEED`` (the C FMU's, so
    that both give the same spikes).  Mode 1 reads -range (wiper open), mode 2 holds the last
    reading.
    """

    _BLOCK = 4096

    def __init__(self, range_: float, bits: int, noise: float, delay: float, seed: int,
                 spike_rate: float = 0.0, spike_amp: float = 0.0):
        self.range = range_
        self.q = 2.0 * range_ / (1 << int(bits))
        self.noise = noise
        self.delay = delay
        self.seed = int(seed)
        self._drawn = 0               # uniforms of the noise stream used so far (blocks)
        self._n = self._gaussians()
        self._i = 0
        self._hist: list[float] = []
        self.last = 0.0
        self.spike_rate, self.spike_amp = spike_rate, spike_amp
        self._spikes = Xoshiro(int(seed) ^ SPIKE_SEED) if spike_rate > 0.0 and spike_amp > 0.0 else None

    def _spike(self, step: float) -> float:
        if self._spikes is None:
            return 0.0
        u = self._spikes.uniform()
        prob = min(self.spike_rate * step, 1.0)
        return self.spike_amp if u <= 0.5 * prob else (-self.spike_amp if u <= prob else 0.0)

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

    def _gaussians(self) -> list[float]:
        """The next :data:`_BLOCK` standard normal numbers of the noise stream."""
        u = noise_uniforms(self.seed, self._drawn, 2 * self._BLOCK).tolist()
        self._drawn += 2 * self._BLOCK
        return [box_muller(a, b) for a, b in zip(u[0::2], u[1::2])]

    def _noise(self) -> float:
        if self._i == self._BLOCK:
            self._n = self._gaussians()
            self._i = 0
        v = self._n[self._i]
        self._i += 1
        return v

    def read(self, x: float, mode: int, step: float) -> float:
        xd = self._delayed(x, step)
        n = self._noise() * self.noise
        spike = self._spike(step)
        if mode == 0:
            v = round((xd + n + spike) / self.q) * self.q
            self.last = min(max(v, -self.range), self.range)
        elif mode == 1:
            self.last = -self.range
        return self.last
