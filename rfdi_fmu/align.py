"""The fault detection's readings at the potentiometer's instant (supervisor parameter
``pot_delay``, declared; docs/rfdi.md "A sensor delay the model lacks").

A potentiometer read ``pot_delay`` [s] late (an anti-alias filter, an ADC pipeline) makes every
relation that pairs the compression with the encoders or the torque wrong by about ``k
pot_delay dx/dt`` (ARR2; ARR1 and ARR4 likewise), which no band holds: a fault-free 1 Hz sine
with 2 ms declared was stopped.  So the residuals, the isolator and the torque change test
take the encoder readings and the torques ``lag = round(pot_delay / period)`` samples late,
with the potentiometer's reading of now: all of one instant, ``lag`` samples ago (the oldest
seen until that many were).  The control loop keeps the readings of now; the change test
aligns its own (rfdi_fmu.change_test).  ``lag`` = 0: nothing is delayed (the supervisor as
before, bit for bit).

Written in the subset :mod:`codegen.pyc` translates, ``__init__`` included.
"""
from __future__ import annotations

import math

from .change_test import LAG_LEN


class Align:
    """``Align(p, period)``; :meth:`push` the encoder readings [rad] and the two torques [N m] of
    the delay line (the one that acted over the period that just ended, the one before) every
    sample; ``m``, ``o``, ``c0``, ``c1`` (:meth:`value` 0..3) are then those of ``lag`` samples ago."""

    def __init__(self, p: dict, period: float):
        self.lag = math.floor(p["pot_delay"] / period + 0.5)
        """The declared potentiometer delay in control periods (at most LAG_MAX: the supervisor
        refuses more)."""
        self.buf_m = [0.0] * LAG_LEN
        self.buf_o = [0.0] * LAG_LEN
        self.buf_c0 = [0.0] * LAG_LEN
        self.buf_c1 = [0.0] * LAG_LEN
        self.n = 0
        self.head = 0
        self.m = 0.0
        self.o = 0.0
        self.c0 = 0.0
        self.c1 = 0.0

    def push(self, th_m: float, th_o: float, c0: float, c1: float) -> None:
        """This sample's values in; ``m``, ``o``, ``c0``, ``c1``: those of ``lag`` samples ago."""
        n = self.lag + 1
        h = self.head
        self.buf_m[h] = th_m
        self.buf_o[h] = th_o
        self.buf_c0[h] = c0
        self.buf_c1[h] = c1
        if self.n < n:
            self.n = self.n + 1
        self.head = h + 1
        if self.head >= n:
            self.head = 0
        old = self.head if self.n == n else 0
        self.m = self.buf_m[old]
        self.o = self.buf_o[old]
        self.c0 = self.buf_c0[old]
        self.c1 = self.buf_c1[old]

    def value(self, i: int) -> float:
        """``m``, ``o``, ``c0``, ``c1`` for ``i`` = 0, 1, 2, 3."""
        if i == 0:
            return self.m
        if i == 1:
            return self.o
        if i == 2:
            return self.c0
        return self.c1
