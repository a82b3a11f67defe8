"""The pose-referenced kinematic change test (supervisor parameter ``change_test`` = 1).

ARR2's band is the declared worst case of ``r2 = k (beta th_m - alpha th_o - x)`` at every
sample in absolute terms; at a held pose it is dominated by the transmission tolerances times
the absolute angles (``delta_alpha alpha |th_o| + delta_beta beta |th_m|``), in which a frozen
link encoder on a held link is invisible.  A ratio error cannot change while the pose stays,
so this test looks at the *change* of the kinematic mismatch

    y = x - (beta th_m - alpha th_o)   [m]   (= -r2 / k, from the readings)

between block means of ``BLOCK`` samples up to ``HORIZON`` blocks apart.  Fault-free, the
difference of two block means ``yb_j - yb_i`` is bounded by (every term from a declared
parameter; docs/rfdi.md, "Change test"):

* the two encoders' counts, ``alpha q_o + beta q_m`` (the readings are used at mid-count: each
  sample's error lies in an interval of that width, so does a block mean's);
* the potentiometer's dither bias, twice ``|E[e]|`` of one reading's error ``e`` (the worst
  position within an LSB), and ``Z`` standard deviations of the difference of two means of
  ``BLOCK`` independent readings, ``Z sqrt(2 var / BLOCK)`` (white Gaussian ``pot_noise``
  before a rounding ADC: :func:`pot_error_bounds`);
* what the transmission tolerances change with the pose: ``delta_beta beta |D th_m| +
  delta_alpha alpha |D th_o|`` for the change of the block means, plus each block's own spread
  (max - min of the angles within it) and one count of reading error per term.

``Z`` = 6.5: at one comparison per block pair (2500 per second at 1 kHz) the union bound gives
at most 2500 * 3600 * P(|N(0,1)| > 6.5) = 7e-4 false alarms per hour, below the 0.01 per hour
the observability analysis is held to (docs/campaign_conditions/README.md section 5); with the
long comparisons below, 1.4e-3 per hour.

:meth:`ChangeTest.step` once per sample (normal mode, after the warm-up, no isolation under
way); it returns 1 at the block end where the supervisor's decision policy alarms on the test.

Decision: the test answers to the same policy as the ARRs.  A block end where some comparison
exceeds its bound (a "hit") is already a decisive event (a Z = 6.5 bound on top of every
declared worst case), so the policy sets how long it must be confirmed: the time the policy
takes to alarm on a residual at its largest weight, a block standing for its ``BLOCK``
samples.  Policies 0 and 1 (constant, adaptive) alarm at the first hit; the doubt index (2)
once consecutive block ends have hit for ``doubt_limit`` samples from the first hitting block's
end (6 block ends = 0.1 s after the first with the defaults: a persistence in time, as the
index itself); the CUSUM (3) once ``run BLOCK (cusum_cap - cusum_drift) >= cusum_h`` for ``run``
consecutive hitting block ends (the first with the defaults, 20 * 2 >= 4; never when
``cusum_drift >= cusum_cap``, and ``cusum_h`` at its maximum switches it off with the ARRs').
A hit is needed in every case, so the alarms are a subset of those of the plain rule "any
comparison beyond its bound" that the soak measured.
Sensor delay: the bound assumes the three readings are of one instant.  A potentiometer channel
that lags the encoders (an anti-alias filter, an ADC pipeline) makes ``y`` follow the
compression rate; declared as ``pot_delay`` [s] (the plant's name, so one rig file sets both),
the encoder readings enter the test ``round(pot_delay / period)`` samples late (at most
``LAG_MAX``), at the potentiometer's instant; the rounding leaves at most half a period of skew.
Outliers: a sample whose ``y`` is farther than ``jump`` (the counts' width plus twice the
potentiometer's per-sample bound ``LSB/2 + noise_sigmas pot_noise``, the ARRs' own, plus the
pose term) from both its neighbours is no healthy reading; it enters its block as the median
of the three (one sample of delay).  A potentiometer spike (100 um) would otherwise move a
block mean by 5 um; a change of the kinematics that persists is not touched.
Long comparisons (count-referenced; issue 12 item 5).  On a held link the weakest frozen link
encoders move ``y`` by only 1-3 um beyond the two counts' width, inside the blocks' noise term
(5.3 um), and a link dithering between two counts mixes both in every block, which hides the
one fact that pins the alignment: the samples read at the upper count have ``y`` near one end
of the width, those at the lower count near the other.  Each block's samples are therefore
also summed by link count (two cells per block, the first two counts it meets; a block with a
third is not kept), the last ``LONG`` = 100 blocks (2 s) in a ring.  At each block end the
recent window of the last 5, 10 and 20 blocks (100, 200, 400 samples), pooled by link count,
is compared with the older blocks of the ring, pooled by link count: each recent cell of at
least ``NMIN`` = 20 samples against the older cells of the same count and of the two next to
it (at least ``NMIN`` samples each), when the longest window spans at most ``SPAN`` + 1 = 5
counts (a link held still: one or two).  The bound is the blocks' own: every sample's
``y - c(pose)`` lies in an interval of width ``alpha q_o + beta q_m`` (mid-count readings), so
does the mean of any set of samples, whatever their counts; so two cells' means differ by at
most ``width`` (as above) + each cell's motor spread times ``delta_beta beta`` + the change of
the pose between them (``delta_beta beta |D mean th_m| + delta_alpha alpha |D count| q_o``) +
``Z sqrt(var (1/n_a + 1/n_b))`` for the noise of two means of ``n_a``, ``n_b`` readings.  The
cells are chosen by the encoder readings, which a sample's own potentiometer noise does not
move (Doob's optional skipping: the selected errors are independent with the same bounds);
their sizes depend on the path through the control loop and the bound treats them as given.
False alarms: at most 3 windows x 5 cells x 3 comparisons = 45 per block end, 8.1e6 per hour
at 1 kHz; with ``Z`` = 6.5 the union bound gives 6.5e-4 per hour, 1.4e-3 with the blocks' own
(docs/rfdi.md, "Long comparisons").  A block end where a long comparison exceeds its bound is
a hit like the blocks' (the decision policy as above).
Written in the subset :mod:`codegen.pyc` translates, ``__init__`` included (the compiled
supervisor's ``ChangeTest_init`` / ``ChangeTest_step``).
"""
from __future__ import annotations

import math

BLOCK = 20
"""Samples per block mean (20 ms at 1 kHz)."""
HORIZON = 50
"""Earlier blocks each block is compared with (1 s at 1 kHz)."""
Z = 6.5
"""Standard deviations of a block-mean difference's noise in the bound (module doc)."""
LAG_MAX = 63
"""Most control periods the declared ``pot_delay`` may span."""
LAG_LEN = 64
"""Length of the encoders' delay line (``LAG_MAX + 1``)."""
LONG = 100
"""Blocks the count-referenced long comparisons keep (2 s at 1 kHz; module doc, "Long comparisons")."""
SLOTS = 200
"""Cells of the ring of the long comparisons (two per block: ``2 LONG``)."""
RECENT = 5
"""Blocks of the shortest recent window of the long comparisons (100 samples); the others are
2 and 4 times as long (``SCALES`` windows: 100, 200, 400 samples)."""
SCALES = 3
"""Recent windows of the long comparisons (``RECENT << i`` blocks, i < SCALES)."""
SPAN = 4
"""Most link counts the longest recent window may span beyond its first for the long comparisons
to run (a link held still spans one or two; a moving link is the short comparisons' case)."""
CELLS = 7
"""Link counts a long comparison's tables hold (``SPAN + 3``: the recent ones and one on each side)."""
NMIN = 20
"""Fewest samples a cell of a long comparison must hold (``BLOCK``: the short blocks' Gaussian
approximation of a mean, no less)."""
TERMS = 8
"""Terms of the dither series in :func:`pot_error_bounds` (used only where ``exp(-c) < 0.5``:
the rest is below ``exp(-0.69 * 81)`` of the first)."""


class ChangeTest:
    """``ChangeTest(p, period)``: ``step(th_m, th_o, x) -> 1`` when the kinematic mismatch's
    block mean has changed beyond what the declared tolerances and sensors explain (module doc);
    ``alarm`` latches the first, ``excess`` [m] is that comparison's ``|D yb|`` beyond its bound,
    ``worst`` the largest ratio ``|D yb| / bound`` of any comparison so far (1 = the bound; the
    blocks' and the long comparisons'), ``worst_long`` that of the long comparisons alone,
    ``long_hits`` the block ends where only a long comparison exceeded its bound."""

    def __init__(self, p: dict, period: float):
        self.alpha = p["alpha"]
        self.beta = p["beta"]
        q_m = 2.0 * math.pi / p["enc_m_cpr"]
        q_o = 2.0 * math.pi / p["enc_o_cpr"]
        lsb = 2.0 * p["pot_range"] / 2.0 ** p["pot_bits"]
        sigma = p["pot_noise"]
        # one potentiometer reading's error e = round((x + n)/lsb) lsb - x, n ~ N(0, sigma^2):
        # bounds without dither (Minkowski; |E e| <= lsb/2) ...
        var = (sigma + 0.5 * lsb) * (sigma + 0.5 * lsb)
        bias = 0.5 * lsb
        c = 2.0 * math.pi * math.pi * sigma * sigma / (lsb * lsb)
        if c > 0.7:
            # ... and the dither series (Fourier series of the rounding error, Poisson summation
            # of the Gaussian; every cosine at its worst): with rho_k = exp(-c k^2),
            # |E e| <= lsb/pi sum rho_k / k, E e^2 <= sigma^2 + lsb^2/12 + lsb^2/pi^2 sum rho_k / k^2
            # + 4 sigma^2 sum rho_k (the cross term E[n eps] by Stein's lemma)
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for k in range(TERMS):
                kf = float(k + 1)
                r = math.exp(-c * (kf * kf))
                s0 = s0 + r
                s1 = s1 + r / kf
                s2 = s2 + r / (kf * kf)
            v = sigma * sigma + lsb * lsb / 12.0 + lsb * lsb / (math.pi * math.pi) * s2 + 4.0 * sigma * sigma * s0
            b = lsb / math.pi * s1
            var = min(var, v)
            bias = min(bias, b)
        self.var = var
        self.bias = bias
        self.gain_m = p["delta_beta"] * self.beta
        self.gain_o = p["delta_alpha"] * self.alpha
        self.width = self.alpha * q_o + self.beta * q_m + 2.0 * bias + 3.0 * (self.gain_m * q_m + self.gain_o * q_o)
        """The constant part of the bound [m]: two counts, twice the dither bias, the drift terms'
        reading error (one count in the means' change, one in each block's spread)."""
        self.noise = Z * math.sqrt(2.0 * var / BLOCK)
        eps_x = 0.5 * lsb + p["noise_sigmas"] * sigma
        self.jump = self.alpha * q_o + self.beta * q_m + 2.0 * eps_x
        """Largest fault-free change of ``y`` from one sample to the next [m] (the pose term
        added per sample): the counts' width and twice the potentiometer's per-sample bound
        (``LSB/2 + noise_sigmas pot_noise``, the ARRs' own)."""
        self.lag = math.floor(p["pot_delay"] / period + 0.5)
        """The declared potentiometer delay in control periods: the encoder readings enter the
        test that many samples late, at the potentiometer's instant (module doc)."""
        self.lag_m = [0.0] * LAG_LEN
        self.lag_o = [0.0] * LAG_LEN
        self.late_m = 0.0
        self.late_o = 0.0
        self.lag_n = 0
        self.lag_head = 0
        self.started = 0
        self.y0 = 0.0
        self.y1 = 0.0
        self.m1 = 0.0
        self.o1 = 0.0
        self.outliers = 0
        self.n = 0
        self.sy = 0.0
        self.sm = 0.0
        self.so = 0.0
        self.lo_m = 0.0
        self.hi_m = 0.0
        self.lo_o = 0.0
        self.hi_o = 0.0
        self.y = [0.0] * HORIZON
        self.m = [0.0] * HORIZON
        self.o = [0.0] * HORIZON
        self.w = [0.0] * HORIZON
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
        # the long comparisons (module doc, "Long comparisons"): the current block's samples by
        # link count (two cells; a third count makes the block "wide": not kept) ...
        self.q_o = q_o
        self.c_idx = [0.0] * 2
        self.c_n = [0.0] * 2
        self.c_sy = [0.0] * 2
        self.c_sm = [0.0] * 2
        self.c_lo = [0.0] * 2
        self.c_hi = [0.0] * 2
        self.c_wide = 0
        # ... the last LONG blocks' cells (2 per block; n = 0: none) ...
        self.l_idx = [0.0] * SLOTS
        self.l_n = [0.0] * SLOTS
        self.l_sy = [0.0] * SLOTS
        self.l_sm = [0.0] * SLOTS
        self.l_lo = [0.0] * SLOTS
        self.l_hi = [0.0] * SLOTS
        self.l_count = 0
        self.l_head = 0
        # ... and the tables of one block end's comparisons, by link count: all LONG blocks (t_)
        # and the recent window (r_)
        self.t_n = [0.0] * CELLS
        self.t_sy = [0.0] * CELLS
        self.t_sm = [0.0] * CELLS
        self.t_lo = [0.0] * CELLS
        self.t_hi = [0.0] * CELLS
        self.r_n = [0.0] * CELLS
        self.r_sy = [0.0] * CELLS
        self.r_sm = [0.0] * CELLS
        self.r_lo = [0.0] * CELLS
        self.r_hi = [0.0] * CELLS
        self.worst_long = 0.0
        """The largest ratio ``|D y| / bound`` of the long comparisons alone (1 = the bound)."""
        self.long_hits = 0
        """Block ends where a long comparison exceeded its bound (and no short one did)."""

    def step(self, th_m: float, th_o: float, x: float) -> int:
        """One sample of the readings (motor angle [rad], link angle [rad], compression [m], as
        the supervisor holds them); 1 at the block end that alarms, else 0.  The samples enter
        the blocks one sample late: a sample farther than ``jump`` from both its neighbours is
        an outlier no healthy sensor gives (a potentiometer spike) and enters as the median of
        the three.  With a declared ``pot_delay`` the encoder readings are taken ``lag``
        samples back (the oldest one until that many were seen)."""
        if self.lag > 0:
            self._align(th_m, th_o)
            th_m = self.late_m
            th_o = self.late_o
        y_new = x - (self.beta * th_m - self.alpha * th_o)
        if self.started == 0:
            self.started = 1
            self.y0 = y_new
            self.y1 = y_new
            self.m1 = th_m
            self.o1 = th_o
            return 0
        y = self.y1
        lim = self.jump + self.gain_m * abs(th_m - self.m1) + self.gain_o * abs(th_o - self.o1)
        if abs(y - self.y0) > lim and abs(y - y_new) > lim:
            y = max(min(self.y0, y_new), min(max(self.y0, y_new), y))
        self.outliers = self.outliers + (1 if y != self.y1 else 0)
        th_m_d = self.m1
        th_o_d = self.o1
        self.y0 = y
        self.y1 = y_new
        self.m1 = th_m
        self.o1 = th_o
        return self._block(th_m_d, th_o_d, y)

    def _align(self, th_m: float, th_o: float) -> None:
        """``late_m``, ``late_o``: the encoder readings of ``lag`` samples ago (a delay line of
        ``lag + 1`` samples)."""
        n = self.lag + 1
        self.lag_m[self.lag_head] = th_m
        self.lag_o[self.lag_head] = th_o
        if self.lag_n < n:
            self.lag_n = self.lag_n + 1
        self.lag_head = self.lag_head + 1
        if self.lag_head >= n:
            self.lag_head = 0
        old = self.lag_head if self.lag_n == n else 0
        self.late_m = self.lag_m[old]
        self.late_o = self.lag_o[old]

    def _block(self, th_m: float, th_o: float, y: float) -> int:
        """One (cleaned, delayed) sample into the current block; at its end the comparisons."""
        if self.n == 0:
            self.sy = y
            self.sm = th_m
            self.so = th_o
            self.lo_m = th_m
            self.hi_m = th_m
            self.lo_o = th_o
            self.hi_o = th_o
        else:
            self.sy = self.sy + y
            self.sm = self.sm + th_m
            self.so = self.so + th_o
            self.lo_m = min(self.lo_m, th_m)
            self.hi_m = max(self.hi_m, th_m)
            self.lo_o = min(self.lo_o, th_o)
            self.hi_o = max(self.hi_o, th_o)
        self.n = self.n + 1
        self._cell(th_m, th_o, y)
        if self.n < BLOCK:
            return 0
        self.n = 0
        yb = self.sy / BLOCK
        mb = self.sm / BLOCK
        ob = self.so / BLOCK
        wb = self.gain_m * (self.hi_m - self.lo_m) + self.gain_o * (self.hi_o - self.lo_o)
        hit = 0
        for i in range(self.count):
            bound = (self.width + self.noise + wb + self.w[i] + self.gain_m * abs(mb - self.m[i])
                     + self.gain_o * abs(ob - self.o[i]))
            d = abs(yb - self.y[i])
            ratio = d / bound
            if ratio > self.worst:
                self.worst = ratio
            if d > bound:
                if hit == 0 or d - bound > self.excess:
                    self.excess = d - bound
                hit = 1
        self._keep()
        if self._long() != 0 and hit == 0:
            hit = 1
            self.long_hits = self.long_hits + 1
        alarm = self._decide(hit)
        if self.count < HORIZON:
            pos = self.count
            self.count = self.count + 1
        else:
            pos = self.head
            self.head = self.head + 1
            if self.head >= HORIZON:
                self.head = 0
        self.y[pos] = yb
        self.m[pos] = mb
        self.o[pos] = ob
        self.w[pos] = wb
        if alarm != 0:
            self.alarm = 1
        return alarm

    def _cell(self, th_m: float, th_o: float, y: float) -> None:
        """One sample into the current block's cell of its link count (the first two counts
        the block meets; a third makes the block wide)."""
        v = th_o / self.q_o
        idx = v - math.fmod(v, 1.0)                 # floor(v) as a float (exact; no int range)
        if idx > v:
            idx = idx - 1.0
        s = -1
        if self.c_n[0] == 0.0 or idx == self.c_idx[0]:
            s = 0
        elif self.c_n[1] == 0.0 or idx == self.c_idx[1]:
            s = 1
        else:
            self.c_wide = 1
        if s < 0:
            return
        if self.c_n[s] == 0.0:
            self.c_idx[s] = idx
            self.c_n[s] = 1.0
            self.c_sy[s] = y
            self.c_sm[s] = th_m
            self.c_lo[s] = th_m
            self.c_hi[s] = th_m
        else:
            self.c_n[s] = self.c_n[s] + 1.0
            self.c_sy[s] = self.c_sy[s] + y
            self.c_sm[s] = self.c_sm[s] + th_m
            self.c_lo[s] = min(self.c_lo[s], th_m)
            self.c_hi[s] = max(self.c_hi[s], th_m)

    def _keep(self) -> None:
        """The block's two cells into the ring of the last ``LONG`` blocks (a wide block's as
        empty); the current cells emptied."""
        pos = self.l_head
        self.l_head = self.l_head + 1
        if self.l_head >= LONG:
            self.l_head = 0
        if self.l_count < LONG:
            self.l_count = self.l_count + 1
        for s in range(2):
            i = 2 * pos + s
            self.l_idx[i] = self.c_idx[s]
            self.l_n[i] = 0.0 if self.c_wide != 0 else self.c_n[s]
            self.l_sy[i] = self.c_sy[s]
            self.l_sm[i] = self.c_sm[s]
            self.l_lo[i] = self.c_lo[s]
            self.l_hi[i] = self.c_hi[s]
            self.c_n[s] = 0.0
        self.c_wide = 0

    def _long(self) -> int:
        """The long comparisons at this block end (module doc, "Long comparisons"): 1 if one
        exceeded its bound.  The recent window of ``RECENT << i`` blocks (the newest first),
        pooled by link count, against the older blocks of the ring pooled by link count, each
        recent count with the older cells of the same count and the two next to it."""
        longest = RECENT << (SCALES - 1)
        if self.l_count <= RECENT:
            return 0
        l_idx = self.l_idx
        l_n = self.l_n
        l_sy = self.l_sy
        l_sm = self.l_sm
        l_lo = self.l_lo
        l_hi = self.l_hi
        head = self.l_head
        n_rec = min(longest, self.l_count)
        lo = 0.0
        hi = 0.0
        seen = 0
        for a in range(n_rec):
            pos = head - 1 - a
            if pos < 0:
                pos = pos + LONG
            for s in range(2):
                i = 2 * pos + s
                if l_n[i] > 0.0:
                    if seen == 0:
                        lo = l_idx[i]
                        hi = l_idx[i]
                        seen = 1
                    else:
                        if l_idx[i] < lo:
                            lo = l_idx[i]
                        if l_idx[i] > hi:
                            hi = l_idx[i]
        if seen == 0 or hi - lo > SPAN:
            return 0
        base = lo - 1.0
        top = base + CELLS
        t_n = self.t_n
        t_sy = self.t_sy
        t_sm = self.t_sm
        t_lo = self.t_lo
        t_hi = self.t_hi
        r_n = self.r_n
        r_sy = self.r_sy
        r_sm = self.r_sm
        r_lo = self.r_lo
        r_hi = self.r_hi
        for u in range(CELLS):
            t_n[u] = 0.0
            t_sy[u] = 0.0
            t_sm[u] = 0.0
            r_n[u] = 0.0
            r_sy[u] = 0.0
            r_sm[u] = 0.0
        for a in range(self.l_count):
            pos = head - 1 - a
            if pos < 0:
                pos = pos + LONG
            for s in range(2):
                i = 2 * pos + s
                if l_n[i] > 0.0 and base <= l_idx[i] < top:
                    u = int(l_idx[i] - base)
                    if t_n[u] == 0.0:
                        t_n[u] = l_n[i]
                        t_sy[u] = l_sy[i]
                        t_sm[u] = l_sm[i]
                        t_lo[u] = l_lo[i]
                        t_hi[u] = l_hi[i]
                    else:
                        t_n[u] = t_n[u] + l_n[i]
                        t_sy[u] = t_sy[u] + l_sy[i]
                        t_sm[u] = t_sm[u] + l_sm[i]
                        if l_lo[i] < t_lo[u]:
                            t_lo[u] = l_lo[i]
                        if l_hi[i] > t_hi[u]:
                            t_hi[u] = l_hi[i]
        hit = 0
        k = RECENT
        for a in range(n_rec):
            pos = head - 1 - a
            if pos < 0:
                pos = pos + LONG
            for s in range(2):
                i = 2 * pos + s
                if l_n[i] > 0.0:
                    u = int(l_idx[i] - base)
                    if r_n[u] == 0.0:
                        r_n[u] = l_n[i]
                        r_sy[u] = l_sy[i]
                        r_sm[u] = l_sm[i]
                        r_lo[u] = l_lo[i]
                        r_hi[u] = l_hi[i]
                    else:
                        r_n[u] = r_n[u] + l_n[i]
                        r_sy[u] = r_sy[u] + l_sy[i]
                        r_sm[u] = r_sm[u] + l_sm[i]
                        if l_lo[i] < r_lo[u]:
                            r_lo[u] = l_lo[i]
                        if l_hi[i] > r_hi[u]:
                            r_hi[u] = l_hi[i]
            if a + 1 == k:
                if self._compare() != 0:
                    hit = 1
                k = k + k
        return hit

    def _compare(self) -> int:
        """Every recent cell of at least ``NMIN`` samples against the older cells (the ring's
        less the recent window's) of its link count and the two next to it, of at least
        ``NMIN`` samples: 1 if one exceeded its bound (``width``, the noise of the two means,
        each cell's motor spread, the pose change between them)."""
        t_n = self.t_n
        t_sy = self.t_sy
        t_sm = self.t_sm
        t_lo = self.t_lo
        t_hi = self.t_hi
        r_n = self.r_n
        r_sy = self.r_sy
        r_sm = self.r_sm
        r_lo = self.r_lo
        r_hi = self.r_hi
        width = self.width
        var = self.var
        gain_m = self.gain_m
        step_o = self.gain_o * self.q_o
        hit = 0
        for u in range(CELLS):
            na = r_n[u]
            if na >= NMIN:
                ya = r_sy[u] / na
                ma = r_sm[u] / na
                wa = gain_m * (r_hi[u] - r_lo[u])
                for dv in range(3):
                    v = u + dv - 1
                    if 0 <= v < CELLS:
                        nb = t_n[v] - r_n[v]
                        if nb >= NMIN:
                            yb = (t_sy[v] - r_sy[v]) / nb
                            mb = (t_sm[v] - r_sm[v]) / nb
                            bound = (width + Z * math.sqrt(var * (1.0 / na + 1.0 / nb)) + wa
                                     + gain_m * (t_hi[v] - t_lo[v]) + gain_m * abs(ma - mb)
                                     + step_o * abs(float(dv - 1)))
                            d = abs(ya - yb)
                            ratio = d / bound
                            if ratio > self.worst_long:
                                self.worst_long = ratio
                            if ratio > self.worst:
                                self.worst = ratio
                            if d > bound:
                                if hit == 0 or d - bound > self.excess:
                                    self.excess = d - bound
                                hit = 1
        return hit

    def _decide(self, hit: int) -> int:
        """The supervisor's decision policy on this block end (``hit``: some comparison beyond
        its bound; module doc, "Decision"): ``run`` counts the consecutive block ends that hit;
        policies 0 and 1 alarm at the first; the doubt index (2) once the hits have lasted
        ``doubt_limit`` samples, ``(run - 1) BLOCK + 1 >= doubt_limit`` (counted from the first
        hitting block's end: that block may hold only a few samples after the onset); the CUSUM
        (3) once ``run BLOCK (cusum_cap - cusum_drift) >= cusum_h`` (a hitting block brings the
        evidence of its ``BLOCK`` samples at the cap; never when ``cusum_drift >= cusum_cap``,
        as the CUSUM itself)."""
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


def pot_error_bounds(p: dict) -> tuple[float, float]:
    """``(variance bound [m^2], |mean| bound [m])`` of one potentiometer reading's error, as
    :class:`ChangeTest` computes them (for reports and tests)."""
    t = ChangeTest(p, 1e-3)
    return t.var, t.bias
