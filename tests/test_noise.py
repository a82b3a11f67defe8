"""The potentiometer's noise stream (plant_model.sensors): splitmix64 as a counter-based
generator, Box-Muller on consecutive pairs -- the numbers the C plant draws one at a time
(fmus/me_c/apvsea_fmi2.c; the FMU comparison is tests/test_me_fmu.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from plant_model.sensors import GAMMA, Potentiometer, box_muller, noise_uniforms

M64 = (1 << 64) - 1


def splitmix64(seed: int, n: int) -> list[int]:
    """Reference splitmix64 (Vigna's C, in Python integers): the first ``n`` outputs."""
    out = []
    for _ in range(n):
        seed = (seed + GAMMA) & M64
        z = seed
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M64
        out.append(z ^ (z >> 31))
    return out


def test_uniforms_are_splitmix64_outputs():
    assert splitmix64(0, 1) == [0xE220A8397B1DCDAF]          # splitmix64's published first output for seed 0
    for seed in (0, 1, 12345, 2**31 - 1):
        ref = [((z >> 11) + 1) * 2.0 ** -53 for z in splitmix64(seed, 1000)]
        assert noise_uniforms(seed, 0, 1000).tolist() == ref
        assert noise_uniforms(seed, 700, 300).tolist() == ref[700:]      # counter-based: any block


def test_uniforms_lie_in_the_half_open_unit_interval():
    u = noise_uniforms(3, 0, 200_000)
    assert u.min() > 0.0 and u.max() <= 1.0
    assert abs(u.mean() - 0.5) < 4 * math.sqrt(1 / 12 / len(u))


def test_potentiometer_noise_is_box_muller_on_pairs_across_blocks():
    noise, n = 1e-3, 2 * Potentiometer._BLOCK + 10               # crosses two block refills
    pot = Potentiometer(1.0, 32, noise, 0.0, 9)
    got = [pot._noise() for _ in range(n)]
    u = noise_uniforms(9, 0, 2 * n).tolist()
    assert got == [box_muller(u[2 * i], u[2 * i + 1]) for i in range(n)]
    g = np.array(got)
    assert abs(g.mean()) < 4 / math.sqrt(n)                      # standard normal: mean 0 (4 sigma)
    assert abs(g.std() - 1.0) < 0.03
    assert np.mean(np.abs(g) > 1.96) == pytest.approx(0.05, abs=0.01)


def test_same_seed_same_readings_other_seed_other_readings():
    a = Potentiometer(0.01, 12, 2e-5, 0.0, 4)
    b = Potentiometer(0.01, 12, 2e-5, 0.0, 4)
    c = Potentiometer(0.01, 12, 2e-5, 0.0, 5)
    ra, rb, rc = ([p.read(1e-3, 0, 1e-3) for _ in range(2000)] for p in (a, b, c))
    assert ra == rb
    assert ra != rc
