"""The pose-referenced torque change test on ARR1 (supervisor parameter ``force_test`` = 1).

ARR1's band is the declared worst case of the link's torque balance at every sample in
absolute terms: ``tau_h_max + tau_f_max`` for the hand and the joint's friction, plus every
parameter's tolerance times its whole term (``delta_k |alpha k H x| + delta_W |W l_c H sin th|
+ ...``).  At a loaded pose that is 0.6-0.8 N m, and a push of 0.6-1.0 N m that starts while
the hand is off the link stays inside it.  But the parameters do not change during a run: what
the tolerances can explain of a *change* of ARR1 is only their share of the change of each
term, and the hand's share of a change is at most its full swing ``2 (tau_h_max + tau_f_max)``.
So this test compares block means of ARR1 (the nominal relation through the residual filter
``H``, from the readings)

    r = alpha k H[x] + alpha b sH[x] - I_o s^2H[th_o] - b_o sH[th_o] - W l_c H[sin th_o]   [N m]

``BLOCK`` samples long and up to ``HORIZON`` blocks apart.  Fault-free, with the true
coefficients ``c_p (1 + d_p)`` (``|d_p|`` within the declared tolerances, constant) and the
hand and friction ``u``, ``|u| <= tau_h_max + tau_f_max``:

    r = - sum_p d_p c_p H[g_p] - H[u] + H[e]       (e: the readings' errors)

and, ARR1 being linear, the difference of two block means is bounded by

    2 (tau_h_max + tau_f_max) + 2 n_r + sum_p e_p (|D m_p| + 2 n_p)

* ``e_p``: the tolerance of each of ARR1's five coefficients (products exact:
  ``(1 + delta_alpha)(1 + delta_k) - 1`` for ``alpha k``, ``(1 + delta_W)(1 + delta_l_c) - 1``
  for ``W l_c``, ``delta_I_o``, ``delta_b_o``, ``(1 + delta_alpha)(1 + delta_b) - 1``);
* ``D m_p``: the change of that term's block mean (``alpha k H[x]`` ...), from the readings;
* ``n_r``, ``n_p``: the readings' error bounds through the filter (the thresholds' own: encoder
  half a count, potentiometer ``LSB/2 + noise_sigmas pot_noise``, ``sin`` by its Lipschitz
  bound; times the l1 norm of each term's impulse response), for ``r`` and for each ``m_p``;
* ``H`` passes ``u`` with gain at most 1 (its impulse response is positive, sum 1), so
  ``|H[u]|`` and its block means stay within ``tau_h_max + tau_f_max``.

Set membership (since 2026-12-22).  The change bound above uses the blocks' *change* only;
but a block's level says something too: the same derivation for one block gives
``|rb_j + sum_p sigma_p d_p m_p,j| <= half`` (``half = width / 2``: the hand and friction, the
readings' error of ``r``, each term's error times its tolerance; ``sigma`` the terms' signs in
``r``), one slab in the space of the coefficient errors ``d``, which lie in the box
``|d_p| <= e_p`` and are the same for every block.  Fault-free, the slabs of all blocks and the
box share a point (the true ``d``).  The test asks that of each block alone and of each pair
(the new block with each of the ``HORIZON`` before it: 5 s), exactly: the pair's two slabs meet in
the box if and only if the rectangle of the two allowed levels meets the zonotope ``{(A_i d,
A_j d): |d_p| <= e_p}`` (``A = sigma m``), two convex polygons, so they are apart if and only if
one of their edge normals separates them (separating axis theorem): the rectangle's, which is
the block alone, and each generator's ``(A_j,p, -A_i,p)``, which eliminates the term ``p``:

    |m_j,p rb_i - m_i,p rb_j| > (|m_j,p| + |m_i,p|) half + sum_(u != p) e_u |m_j,p m_i,u - m_i,p m_j,u|

(the change bound is the axis ``(1, -1)``, implied by these).  On a held link with a push ``F``
the spring takes, eliminating the spring's term leaves gravity's, whose level before the push
pins how far the hand could have been from its bound: at the nominal coefficients, from rest,
``F (1 - e_k) > half + (e_k + e_g) T`` alarms (``T`` the torque the spring and gravity carry):
0.48 N m at 0.7 rad on our rig (T = 1.42 N m), where the change bound needs ``2 half + e_k F``
= 0.68 N m (a test checks the threshold to 3 %).  A test checks the comparison against a linear programme on random
pairs.

No noise term in standard deviations: every term is a worst case (the potentiometer's at
``noise_sigmas`` per sample), so a fault-free plant within its declared tolerances cannot
hit it whatever the pose, motion or hand.  A hit is ARR1's relation broken: reported as ARR1's
alarm into the multiple-model isolation (which rejects the candidates that keep r1: motor
encoder, timing belt, cable).  What it sees that the absolute band does not: a torque change
beyond the hand's swing plus the tolerances' share of what changed (an external force on a
held link from about ``2 tau_h_max`` + 0.05 N m; docs/rfdi.md, "Torque change test").

The filter: ``H`` of the residuals (order 3, ``fdi_cutoff``, first-order hold), its own state
on ``th_o``, ``x`` and ``sin th_o`` (the supervisor copies the discretisation in:
:meth:`ForceTest.prepare` after setting ``phi``, ``gp``, ``gn``), started at rest on the first
sample and stepped every sample; the blocks start once the supervisor's warm-up is over
(``armed``).  The coefficients are ARR1's from the bond graph (``rfdi_fmu._arrs``; a test
checks them against the derivation).

Decision: as :mod:`rfdi_fmu.change_test` (the same policy rule on consecutive hitting block
ends).  Sensor delay: not aligned (nor are the ARRs: docs/rfdi.md).
Written in the subset :mod:`codegen.pyc` translates, ``__init__`` and ``prepare`` included.
"""
from __future__ import annotations

import math

BLOCK = 20
"""Samples per block mean (20 ms at 1 kHz)."""
HORIZON = 250
"""Earlier blocks each block is compared with (5 s at 1 kHz).  The coefficients are the same
over the whole run, so any earlier block would do: the memory is what the cost allows (the
Python step 46.7 us over a 10 s run against 29.3 with 50 blocks; docs/rfdi.md).  The 2000-run
campaign's run 104 needs a block 4.3 s before the push."""
TERMS = 5
"""ARR1's terms: alpha k H[x], alpha b sH[x], I_o s^2H[th_o], b_o sH[th_o], W l_c H[sin th_o]."""
SPAN = 1250
"""Block means kept per term (``TERMS * HORIZON``)."""


class ForceTest:
    """``ForceTest(p, period)``; set ``phi`` (9), ``gp``, ``gn`` (3 each: the residual filter's
    first-order-hold discretisation) and call :meth:`prepare`; then ``step(th_o, x, armed) -> 1``
    at the block end where no coefficient error within the declared tolerances, with the hand
    and the sensors, explains its ARR1 block mean, alone or with an earlier one (module doc).
    ``alarm`` latches the first; ``excess`` [N m] is that comparison's excess over its bound
    (on the scale of one block's level); ``worst`` the largest ratio of a comparison to its
    bound so far (1 = the bound)."""

    def __init__(self, p: dict, period: float):
        alpha = p["alpha"]
        self.c_k = alpha * p["k"]
        self.c_b = alpha * p["b"]
        self.c_i = p["I_o"]
        self.c_o = p["b_o"]
        self.c_g = p["W"] * p["l_c"]
        self.e_k = (1.0 + p["delta_alpha"]) * (1.0 + p["delta_k"]) - 1.0
        self.e_b = (1.0 + p["delta_alpha"]) * (1.0 + p["delta_b"]) - 1.0
        self.e_i = p["delta_I_o"]
        self.e_o = p["delta_b_o"]
        self.e_g = (1.0 + p["delta_W"]) * (1.0 + p["delta_l_c"]) - 1.0
        self.hand = 2.0 * (p["tau_h_max"] + p["tau_f_max"])
        self.eps_o = math.pi / p["enc_o_cpr"]
        self.eps_x = p["pot_range"] / 2.0 ** p["pot_bits"] + p["noise_sigmas"] * p["pot_noise"]
        self.samples = int(40.0 * 3 / (p["fdi_cutoff"] * period)) + 10
        """Impulse-response samples of the l1 gains (as the thresholds' noise gains)."""
        self.phi = [0.0] * 9
        self.gp = [0.0] * 3
        self.gn = [0.0] * 3
        self.zi = [0.0] * 3
        self.zn = [0.0] * 3
        self.e = [0.0] * TERMS
        self.e[0] = self.e_k
        self.e[1] = self.e_b
        self.e[2] = self.e_i
        self.e[3] = self.e_o
        self.e[4] = self.e_g
        """The terms' tolerances in ARR1's order (``alpha k``, ``alpha b``, ``I_o``, ``b_o``, ``W l_c``)."""
        self.width = 0.0
        """The constant part of the change bound [N m] (:meth:`prepare`): twice :attr:`half`."""
        self.half = 0.0
        """[N m] what ARR1's block mean may be off zero at the true coefficients: the hand and
        friction, the readings' error of ``r`` and each term's times its tolerance (:meth:`prepare`)."""
        self.bj = [0.0] * TERMS
        """The current block's term means [N m]."""
        self.z = [0.0] * 9
        """The filter's state, ``z[3 c + j] = s^j H u_c`` for the channels ``th_o``, ``x``, ``sin th_o``."""
        self.u = [0.0] * 3
        """The channels' previous samples (the first-order hold)."""
        self.started = 0
        self.n = 0
        self.s = [0.0] * TERMS
        """Block sums of the states the terms use: ``H x``, ``sH x``, ``s^2H th_o``, ``sH th_o``, ``H sin th_o``."""
        self.r = [0.0] * HORIZON
        self.m = [0.0] * SPAN
        self.count = 0
        self.head = 0
        self.policy = p["policy"]
        self.doubt_limit = p["doubt_limit"]
        self.nu = p["cusum_drift"]
        self.h = p["cusum_h"]
        cap = p["cusum_cap"]
        if cap <= 0.0:
            cap = 1e300
        self.cap = cap
        self.run = 0.0
        """Consecutive block ends where some comparison exceeded its bound."""
        self.alarm = 0
        self.excess = 0.0
        self.worst = 0.0

    def prepare(self) -> None:
        """The bound's constant part from the filter (``phi``, ``gp``, ``gn`` set): the hand's
        swing, twice the readings' error bound of ``r``, twice each term's times its tolerance."""
        n_k = self._l1(self.c_k, 0.0, 0.0) * self.eps_x
        n_b = self._l1(0.0, self.c_b, 0.0) * self.eps_x
        n_i = self._l1(0.0, 0.0, self.c_i) * self.eps_o
        n_o = self._l1(0.0, self.c_o, 0.0) * self.eps_o
        n_g = self._l1(self.c_g, 0.0, 0.0) * self.eps_o
        n_r = (self._l1(self.c_k, self.c_b, 0.0) * self.eps_x + self._l1(0.0, self.c_o, self.c_i) * self.eps_o
               + n_g)
        self.width = (self.hand + 2.0 * n_r + 2.0 * (self.e_k * n_k + self.e_b * n_b + self.e_i * n_i
                                                     + self.e_o * n_o + self.e_g * n_g))
        self.half = 0.5 * self.width

    def _l1(self, c0: float, c1: float, c2: float) -> float:
        """``sum_k |c0 h0[k] + c1 h1[k] + c2 h2[k]|`` of the filter's response ``h_j = s^j H`` to a
        unit sample at k = 0 (first-order hold), over ``samples`` samples, left to right."""
        for i in range(3):
            self.zi[i] = self.gn[i]
        total = 0.0
        for k in range(self.samples):
            total = total + abs(c0 * self.zi[0] + c1 * self.zi[1] + c2 * self.zi[2])
            for i in range(3):
                acc = self.phi[i * 3] * self.zi[0] + self.phi[i * 3 + 1] * self.zi[1] + self.phi[i * 3 + 2] * self.zi[2]
                self.zn[i] = acc + self.gp[i] if k == 0 else acc
            for i in range(3):
                self.zi[i] = self.zn[i]
        return total

    def step(self, th_o: float, x: float, armed: int) -> int:
        """One sample of the readings (link angle [rad], compression [m], as the supervisor holds
        them): the filter steps; with ``armed`` (the supervisor's normal mode after its warm-up,
        nothing alarmed) the sample enters the blocks.  1 at the block end that alarms, else 0."""
        s = math.sin(th_o)
        z = self.z
        if self.started == 0:
            self.started = 1
            z[0] = th_o
            z[3] = x
            z[6] = s
        else:
            f = self.phi
            f0, f1, f2, f3, f4, f5, f6, f7, f8 = f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7], f[8]
            p0, p1, p2 = self.gp[0], self.gp[1], self.gp[2]
            n0, n1, n2 = self.gn[0], self.gn[1], self.gn[2]
            u = self.u
            z0, z1, z2, up = z[0], z[1], z[2], u[0]
            z[0] = f0 * z0 + f1 * z1 + f2 * z2 + p0 * up + n0 * th_o
            z[1] = f3 * z0 + f4 * z1 + f5 * z2 + p1 * up + n1 * th_o
            z[2] = f6 * z0 + f7 * z1 + f8 * z2 + p2 * up + n2 * th_o
            z0, z1, z2, up = z[3], z[4], z[5], u[1]
            z[3] = f0 * z0 + f1 * z1 + f2 * z2 + p0 * up + n0 * x
            z[4] = f3 * z0 + f4 * z1 + f5 * z2 + p1 * up + n1 * x
            z[5] = f6 * z0 + f7 * z1 + f8 * z2 + p2 * up + n2 * x
            z0, z1, z2, up = z[6], z[7], z[8], u[2]
            z[6] = f0 * z0 + f1 * z1 + f2 * z2 + p0 * up + n0 * s
            z[7] = f3 * z0 + f4 * z1 + f5 * z2 + p1 * up + n1 * s
            z[8] = f6 * z0 + f7 * z1 + f8 * z2 + p2 * up + n2 * s
        self.u[0] = th_o
        self.u[1] = x
        self.u[2] = s
        if armed == 0:
            self.n = 0
            return 0
        # block sums of the filter's states the terms use (the terms are linear in them)
        sm = self.s
        if self.n == 0:
            sm[0] = z[3]
            sm[1] = z[4]
            sm[2] = z[2]
            sm[3] = z[1]
            sm[4] = z[6]
        else:
            sm[0] = sm[0] + z[3]
            sm[1] = sm[1] + z[4]
            sm[2] = sm[2] + z[2]
            sm[3] = sm[3] + z[1]
            sm[4] = sm[4] + z[6]
        self.n = self.n + 1
        if self.n < BLOCK:
            return 0
        self.n = 0
        return self._block()

    def _block(self) -> int:
        """At a block end: its means alone, and with those of each earlier block (module doc,
        "Set membership")."""
        bj = self.bj
        bj[0] = self.c_k * (self.s[0] / BLOCK)
        bj[1] = self.c_b * (self.s[1] / BLOCK)
        bj[2] = self.c_i * (self.s[2] / BLOCK)
        bj[3] = self.c_o * (self.s[3] / BLOCK)
        bj[4] = self.c_g * (self.s[4] / BLOCK)
        rb = bj[0] + bj[1] - bj[2] - bj[3] - bj[4]
        e = self.e
        half = self.half
        hit = 0
        # the block alone: |rb| within the half width and every term's tolerance
        lim = half
        for q in range(TERMS):
            lim = lim + e[q] * abs(bj[q])
        d = abs(rb)
        if d > lim:
            hit = 1
            self.excess = d - lim
        if lim > 0.0 and d / lim > self.worst:
            self.worst = d / lim
        # each earlier block with this one: the two slabs and the tolerance box, separated along
        # the normal of one term's generator (the term's tolerance eliminated)
        j0, j1, j2, j3, j4 = bj[0], bj[1], bj[2], bj[3], bj[4]
        e0, e1, e2, e3, e4 = e[0], e[1], e[2], e[3], e[4]
        m = self.m
        for i in range(self.count):
            o = i * TERMS
            ri = self.r[i]
            i0, i1, i2, i3, i4 = m[o], m[o + 1], m[o + 2], m[o + 3], m[o + 4]
            # |m_j,q m_i,u - m_i,q m_j,u|: the pair's 2 x 2 minors (symmetric in q, u)
            a01 = abs(j0 * i1 - i0 * j1)
            a02 = abs(j0 * i2 - i0 * j2)
            a03 = abs(j0 * i3 - i0 * j3)
            a04 = abs(j0 * i4 - i0 * j4)
            a12 = abs(j1 * i2 - i1 * j2)
            a13 = abs(j1 * i3 - i1 * j3)
            a14 = abs(j1 * i4 - i1 * j4)
            a23 = abs(j2 * i3 - i2 * j3)
            a24 = abs(j2 * i4 - i2 * j4)
            a34 = abs(j3 * i4 - i3 * j4)
            hit = self._axis(hit, abs(j0 * ri - i0 * rb), abs(j0) + abs(i0),
                             (abs(j0) + abs(i0)) * half + e1 * a01 + e2 * a02 + e3 * a03 + e4 * a04)
            hit = self._axis(hit, abs(j1 * ri - i1 * rb), abs(j1) + abs(i1),
                             (abs(j1) + abs(i1)) * half + e0 * a01 + e2 * a12 + e3 * a13 + e4 * a14)
            hit = self._axis(hit, abs(j2 * ri - i2 * rb), abs(j2) + abs(i2),
                             (abs(j2) + abs(i2)) * half + e0 * a02 + e1 * a12 + e3 * a23 + e4 * a24)
            hit = self._axis(hit, abs(j3 * ri - i3 * rb), abs(j3) + abs(i3),
                             (abs(j3) + abs(i3)) * half + e0 * a03 + e1 * a13 + e2 * a23 + e4 * a34)
            hit = self._axis(hit, abs(j4 * ri - i4 * rb), abs(j4) + abs(i4),
                             (abs(j4) + abs(i4)) * half + e0 * a04 + e1 * a14 + e2 * a24 + e3 * a34)
        alarm = self._decide(hit)
        if self.count < HORIZON:
            pos = self.count
            self.count = self.count + 1
        else:
            pos = self.head
            self.head = self.head + 1
            if self.head >= HORIZON:
                self.head = 0
        self.r[pos] = rb
        o = pos * TERMS
        for q in range(TERMS):
            self.m[o + q] = bj[q]
        if alarm != 0:
            self.alarm = 1
        return alarm

    def _axis(self, hit: int, d: float, scale: float, lim: float) -> int:
        """One separating axis of a pair: the projected distance ``d`` against its bound ``lim``
        (``scale``: the axis's weight of one block's level).  Updates ``worst`` and ``excess``;
        returns ``hit`` or 1 if the axis separates."""
        if lim > 0.0:
            ratio = d / lim
            if ratio > self.worst:
                self.worst = ratio
            if d > lim:
                excess = (d - lim) / scale
                if hit == 0 or excess > self.excess:
                    self.excess = excess
                return 1
        return hit

    def _decide(self, hit: int) -> int:
        """The supervisor's decision policy on this block end, as
        :meth:`rfdi_fmu.change_test.ChangeTest._decide` (module doc there, "Decision")."""
        if hit == 0:
            self.run = 0.0
            return 0
        self.run = self.run + 1.0
        if self.policy == 2.0:
            return 1 if (self.run - 1.0) * BLOCK + 1.0 >= self.doubt_limit else 0
        if self.policy == 3.0:
            if self.cap <= self.nu:
                return 0
            return 1 if self.run * BLOCK * (self.cap - self.nu) >= self.h else 0
        return 1
