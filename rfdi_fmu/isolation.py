"""Multiple-model isolation: after detection, each fault's own model tested on the samples
since the onset (GLR style), instead of deciding on which residuals crossed first.

Every candidate says how the ARRs must be repaired if it is the fault, and what its
readings must then look like (docs/rfdi.md, section 4):

| candidate | repaired residuals that must stay in their band | its pattern |
|---|---|---|
| motor_encoder | r1, r4 with ``th_m := (x + alpha th_o)/beta`` | reading constant (frozen, reset to 0) |
| link_encoder | r1 with ``th_o := (beta th_m - x)/alpha``, r4 | reading constant (frozen, reset to 0) |
| potentiometer | r1, r4 with ``x := beta th_m - alpha th_o`` | reading constant (rail, seized) |
| timing_belt (01 or 02) | r1, r4 as measured (no force through the broken chain) | ``x -> 0`` within ``5 b/k``; a noisy potentiometer keeps its noise |
| cable | r1, r2, r4 with the applied torque 0 from the onset ``t0`` (fitted on a grid) | |
| external_force | r2, r4 (r1 carries the unknown torque) | |

A sensor candidate's ARR2 is dropped (its reading is unknown), so a sensor that reads still
while the other two agree the mechanism is still changes nothing when substituted: it does
not explain an alarm, and its repaired residuals reject it like any other.  The repaired
residuals are the ARRs by superposition: ``r' = r + sum_j c_j s^j H[d]`` with ``d`` the
substituted signal minus the reading (the ARRs are linear in each channel; ``sin th_o`` is
its own channel), through a filter like the residuals' own, replayed from a buffer of the
last ``lookback`` samples at the first alarm and stepped on from there.  Each repaired
residual's band is the residual's own plus the substitute's sensor error bound through the
same filter; its test is the detection's robust CUSUM (``nu``, ``h``, cap).  A residual kept
unrepaired rejects the candidate when it alarms in the detection itself.

Decision (:meth:`MultipleModel.update`): the candidates not rejected are ``candidates``; one
left after ``min_wait`` samples -> that component; none -> ``UNMATCHED``; several at
``max_wait`` -> the best by score (mean squared normalised repaired residual since the
onset), but an emergency-stop candidate among them wins (the safe side).

Written in the subset that :mod:`codegen.pyc` translates (the compiled supervisor's isolation):
fixed-size arrays (a ring buffer of at most ``LOOKBACK_MAX`` samples, at most ``GRID_N`` cable
onsets, the filter's state as flat lists), no dicts, deques or lambdas, every sum left to right.
"""
from __future__ import annotations

import math

from common.names import COMPONENTS, UNMATCHED

from . import _arrs
from .differentiator import l1_gain
from .startup import Discretisation

ME, LE, POT, BELT, CABLE, EXT = range(6)
N_CANDIDATES = 6
R1, R2, R4 = 0, 1, 3
GRID_FIRST_S, GRID_STEP_S, GRID_N = -0.024, 0.002, 16
"""Cable onset candidates around the CUSUM's change-time estimate: ``GRID_N`` of them, from
``GRID_FIRST_S`` [s] on, ``GRID_STEP_S`` [s] apart, in samples of the control period (at 1 ms
-24, -22, ..., +6 samples).  In samples until 2026-12-22, so at 0.25 ms they spanned 7.5 ms
instead of 30 and every cable break was isolated ``unmatched`` (an outside probe)."""


def grid_samples(period: float) -> tuple[int, int]:
    """(first, step) of the cable onset grid [samples] at ``period`` [s]."""
    return round(GRID_FIRST_S / period), max(1, round(GRID_STEP_S / period))


SENSOR_OF = {ME: 0, LE: 1, POT: 2}
LOOKBACK_MAX = 1024
"""Most samples the replay buffer holds: ``lookback = round(10 / (fdi_cutoff period)) + 40`` must
fit (fdi_cutoff >= 10.2 rad/s at 1 ms; the default 62.8 rad/s needs 199)."""
ROW = 19
"""A buffer row: th_m, th_o, x, tau, r[4], thr[4], cusum[4], unchanged[3]."""
STILL_PROBABILITY = 1e-6
"""A broken timing belt is rejected when the potentiometer has read bit-identical for so long that
a healthy one would do so with at most this probability: with Gaussian noise ``pot_noise`` before
an ADC that rounds to steps of ``LSB``, a reading whose truth is still at the middle of a step
stays on it with probability ``P = erf(LSB / (2 sqrt(2) pot_noise))`` per sample (the most:
anywhere else in the step, or moving, it changes sooner), so ``ceil(ln 1e-6 / ln P)`` samples
(our rig, 2 um on 4.88 um steps: 55; 10 um on 39 um steps: 265).  It was ``frozen_samples`` (25)
whenever ``pot_noise >= LSB / 4``: at ``LSB / 4`` a healthy reading stays 25 samples with
probability 0.31, and a broken belt became a frozen potentiometer under ZGC (an outside probe,
2026-12-22: 28 of 300 belt faults on a rig with a 10-bit potentiometer).  Not at a rail: a
reading at the end of the range stays there healthy."""
STILL_NEVER = 1 << 30
"""``still_samples`` when the noise never moves the reading (no noise)."""
CHANNELS_MAX = 4 + GRID_N
"""The replay filter's channels: 4 substitutions (foh) + one cable torque per onset (zoh)."""


def _coefs(row, channel, order):
    out = [0.0] * order
    for ch, o, c in row:
        if ch == channel:
            out[o] += c
    return out


class MultipleModel:
    """``record(...)`` every sample; ``start(alarms)`` at the first alarm; ``update(...)`` every
    sample after it -> 0 (undecided) or the isolated component code."""

    def __init__(self, p: dict, period: float, stop: set, lookback: int, min_wait: int, max_wait: int):
        if not 1 <= lookback <= LOOKBACK_MAX:
            raise ValueError(f"isolation lookback {lookback} samples (10 / (fdi_cutoff control_period) + 40): "
                             f"at most {LOOKBACK_MAX}; raise fdi_cutoff or control_period")
        self.p = p
        self.stop = [int(i in stop) for i in range(N_CANDIDATES)]
        """1 for the candidate indices that need the emergency stop."""
        self.min_wait, self.max_wait = min_wait, max_wait
        self.lookback = lookback
        self.nu, self.h = float(p["cusum_drift"]), float(p["cusum_h"])
        cap = float(p["cusum_cap"])
        self.cap = cap if cap > 0.0 else math.inf
        self.beta, self.alpha = p["beta"], p["alpha"]
        terms = _arrs.residual_terms(p)
        ch = {n: i for i, n in enumerate(_arrs.CHANNELS)}
        n = _arrs.FILTER_ORDER
        if n != 3:
            raise ValueError(f"filter order {n}: the isolation is written for 3")
        a1, a4 = terms[R1], terms[R4]
        self.c_m4 = _coefs(a4, ch["theta_m"], n)
        self.c_o1 = _coefs(a1, ch["theta_o"], n)
        self.c_s1 = _coefs(a1, ch["sin_theta_o"], n)
        self.c_x1 = _coefs(a1, ch["x"], n)
        self.c_x4 = _coefs(a4, ch["x"], n)
        self.c_t4 = _coefs(a4, ch["tau_cmd"], n)
        # substitutes' error bounds -> extra band per repaired residual
        eps_m, eps_o = math.pi / p["enc_m_cpr"], math.pi / p["enc_o_cpr"]
        lsb = 2.0 * p["pot_range"] / (1 << int(p["pot_bits"]))
        eps_x = lsb / 2 + p["noise_sigmas"] * p["pot_noise"]
        self.eps_x = eps_x
        sigma = p["pot_noise"]
        stay = math.erf(lsb / (2.0 * math.sqrt(2.0) * sigma)) if sigma > 0.0 else 1.0
        self.pot_noisy = stay < 1.0
        """The potentiometer's noise moves a healthy reading (module doc of :data:`STILL_PROBABILITY`)."""
        still = math.ceil(math.log(STILL_PROBABILITY) / math.log(stay)) if stay < 1.0 else STILL_NEVER
        self.still_samples = max(int(p["frozen_samples"]), min(still, STILL_NEVER))
        """Samples a healthy, noisy potentiometer reads bit-identical for with probability at most
        :data:`STILL_PROBABILITY` (and at least ``frozen_samples``)."""
        self.x_rail = p["pot_range"]
        wc = p["fdi_cutoff"]
        l1 = lambda cs: l1_gain(n, wc, period, True, cs[0], cs[1], cs[2])  # noqa: E731
        e_m = (eps_x + self.alpha * eps_o) / self.beta
        e_o = (self.beta * eps_m + eps_x) / self.alpha
        e_x = self.beta * eps_m + self.alpha * eps_o
        self.extra = [l1(self.c_m4) * e_m, l1(self.c_o1) * e_o + l1(self.c_s1) * e_o,
                      l1(self.c_x1) * e_x, l1(self.c_x4) * e_x]
        """Extra band of the repaired residuals: motor encoder r4, link encoder r1, potentiometer r1, r4."""
        self.relax = max(1, round(5.0 * p["b"] / p["k"] / period)) + 2 if p["k"] > 0 else 2
        # the replay filter: the residuals' H (order 3) for the substitutions (foh) and the cable torques (zoh)
        foh, zoh = Discretisation(n, wc, period, True), Discretisation(n, wc, period, False)
        self.phi = [float(v) for v in foh.phi]
        self.gp_foh, self.gn_foh = [float(v) for v in foh.g_prev], [float(v) for v in foh.g_now]
        self.gp_zoh, self.gn_zoh = [float(v) for v in zoh.g_prev], [float(v) for v in zoh.g_now]
        self.buf = [0.0] * (LOOKBACK_MAX * ROW)
        self.buf_head = 0
        self.buf_n = 0
        self.grid_first, self.grid_step = grid_samples(period)
        """The cable onset grid in samples (:func:`grid_samples`)."""
        self.grid = [0] * GRID_N
        self.n_grid = 0
        self.g_cable = [0.0] * GRID_N
        self.score_cable = [0.0] * GRID_N
        self.g = [0.0] * 5
        """CUSUMs of the repaired residuals: motor encoder r4, link encoder r1, potentiometer r1, r4; belt x."""
        self.z = [0.0] * (3 * CHANNELS_MAX)
        """Replay filter state, ``z[j * CHANNELS_MAX + c] = s^j H u_c``."""
        self.u_prev = [0.0] * CHANNELS_MAX
        self.u = [0.0] * CHANNELS_MAX
        self.f_started = False
        self.row_r = [0.0] * 4
        self.row_thr = [0.0] * 4
        self.row_unchanged = [0, 0, 0]
        self.alarmed = [False] * 4
        self.onset = 0
        self.k_alarm = 0
        self.k = -1
        self.rejected = [False] * N_CANDIDATES
        self.score = [0.0] * N_CANDIDATES
        self.reset()

    def reset(self) -> None:
        self.active = False
        self.elapsed = -1
        for i in range(N_CANDIDATES):
            self.rejected[i] = False
            self.score[i] = 0.0
        self.samples = 0
        self.decided = 0
        """The decision: 0 none yet, else the component code (1..6 or UNMATCHED)."""

    @property
    def candidates(self) -> int:
        """Bitmask: bit i set = component i + 1 still consistent (0 before the first alarm)."""
        if not self.active and self.decided == 0:
            return 0
        out = 0
        for i in range(N_CANDIDATES):
            if not self.rejected[i]:
                out = out + (1 << i)
        return out

    def decide_external(self, component: int) -> None:
        """Decided by the supervisor itself (bad input), not by the fault models: only that
        component stays a candidate (unless the models decided already)."""
        if self.decided == 0:
            self.decided = component
            for i in range(N_CANDIDATES):
                self.rejected[i] = i + 1 != component

    def record(self, th_m, th_o, x, tau, r, thr, cusum, unchanged) -> None:
        """One sample into the ring buffer (the oldest dropped beyond ``lookback``)."""
        if self.buf_n < self.lookback:
            pos = self.buf_head + self.buf_n
            if pos >= self.lookback:
                pos = pos - self.lookback
            self.buf_n += 1
        else:
            pos = self.buf_head
            self.buf_head += 1
            if self.buf_head >= self.lookback:
                self.buf_head = 0
        b = self.buf
        o = pos * ROW
        b[o], b[o + 1], b[o + 2], b[o + 3] = th_m, th_o, x, tau
        b[o + 4], b[o + 5], b[o + 6], b[o + 7] = r[0], r[1], r[2], r[3]
        b[o + 8], b[o + 9], b[o + 10], b[o + 11] = thr[0], thr[1], thr[2], thr[3]
        b[o + 12], b[o + 13], b[o + 14], b[o + 15] = cusum[0], cusum[1], cusum[2], cusum[3]
        b[o + 16], b[o + 17], b[o + 18] = unchanged[0], unchanged[1], unchanged[2]

    def _row(self, i: int) -> int:
        """Offset in ``buf`` of the i-th oldest sample."""
        pos = self.buf_head + i
        if pos >= self.lookback:
            pos = pos - self.lookback
        return pos * ROW

    # ------------------------------------------------------------------ start
    def start(self, alarms) -> None:
        """At the first alarm: estimate the onset (the last sample with every alarmed ARR's
        CUSUM at 0), set the filters up from the start of the buffer, replay to now."""
        now = self.buf_n - 1
        onset = now
        for i in range(4):
            if alarms[i]:
                j = now
                while j > 0 and self.buf[self._row(j - 1) + 12 + i] > 0.0:
                    j -= 1
                onset = min(onset, j)
        self.onset = onset
        self.k_alarm = now
        self.active = True
        self.elapsed = 0
        for i in range(4):
            self.alarmed[i] = alarms[i] != 0
        self.n_grid = 0
        for m in range(GRID_N):
            t0 = onset + self.grid_first + self.grid_step * m
            if 0 < t0 <= now:
                self.grid[self.n_grid] = t0
                self.n_grid += 1
        self.f_started = False
        for i in range(5):
            self.g[i] = 0.0
        for j in range(GRID_N):
            self.g_cable[j] = 0.0
            self.score_cable[j] = 0.0
        self.k = -1
        b = self.buf
        for m in range(self.buf_n):
            o = self._row(m)
            for i in range(4):
                self.row_r[i] = b[o + 4 + i]
                self.row_thr[i] = b[o + 8 + i]
            for i in range(3):
                self.row_unchanged[i] = int(b[o + 16 + i])
            self._advance(b[o], b[o + 1], b[o + 2], b[o + 3], self.row_r, self.row_thr, self.row_unchanged)

    # ------------------------------------------------------------------ per sample
    def _cusum_z(self, r: float, a: float) -> float:
        return abs(r) / (a if a > 1e-300 else 1e-300)

    def _cusum_g(self, g: float, z: float) -> float:
        g = g + (self.cap if z > self.cap else z) - self.nu
        return 0.0 if g <= 0.0 else g

    def _filter(self, nch: int) -> None:
        """One step of the replay filter on ``u`` (the first one starts it at rest), ``Phi z``
        summed left to right (as :meth:`rfdi_fmu.differentiator.Differentiator.step`)."""
        z, u, up, f = self.z, self.u, self.u_prev, self.phi
        w = CHANNELS_MAX
        if not self.f_started:
            self.f_started = True
            for c in range(nch):
                z[c] = u[c]
                z[w + c] = 0.0
                z[2 * w + c] = 0.0
                up[c] = u[c]
            return
        for c in range(nch):
            if c < 4:
                gp0, gp1, gp2 = self.gp_foh[0], self.gp_foh[1], self.gp_foh[2]
                gn0, gn1, gn2 = self.gn_foh[0], self.gn_foh[1], self.gn_foh[2]
            else:
                gp0, gp1, gp2 = self.gp_zoh[0], self.gp_zoh[1], self.gp_zoh[2]
                gn0, gn1, gn2 = self.gn_zoh[0], self.gn_zoh[1], self.gn_zoh[2]
            z0, z1, z2 = z[c], z[w + c], z[2 * w + c]
            z[c] = f[0] * z0 + f[1] * z1 + f[2] * z2 + gp0 * up[c] + gn0 * u[c]
            z[w + c] = f[3] * z0 + f[4] * z1 + f[5] * z2 + gp1 * up[c] + gn1 * u[c]
            z[2 * w + c] = f[6] * z0 + f[7] * z1 + f[8] * z2 + gp2 * up[c] + gn2 * u[c]
            up[c] = u[c]

    def _dot(self, which: int, c: int) -> float:
        """``sum_j cs[j] (s^j H u_c)`` left to right, ``cs`` the coefficients of ``which``: 0 m4,
        1 o1, 2 s1, 3 x1, 4 x4, 5 t4."""
        if which == 0:
            c0, c1, c2 = self.c_m4[0], self.c_m4[1], self.c_m4[2]
        elif which == 1:
            c0, c1, c2 = self.c_o1[0], self.c_o1[1], self.c_o1[2]
        elif which == 2:
            c0, c1, c2 = self.c_s1[0], self.c_s1[1], self.c_s1[2]
        elif which == 3:
            c0, c1, c2 = self.c_x1[0], self.c_x1[1], self.c_x1[2]
        elif which == 4:
            c0, c1, c2 = self.c_x4[0], self.c_x4[1], self.c_x4[2]
        else:
            c0, c1, c2 = self.c_t4[0], self.c_t4[1], self.c_t4[2]
        w = CHANNELS_MAX
        return c0 * self.z[c] + c1 * self.z[w + c] + c2 * self.z[2 * w + c]

    def _advance(self, th_m, th_o, x, tau, r, thr, unchanged) -> None:
        self.k += 1
        k = self.k
        beta, alpha = self.beta, self.alpha
        d_m = (x + alpha * th_o) / beta - th_m
        th_o_hat = (beta * th_m - x) / alpha
        d_o = th_o_hat - th_o
        d_s = math.sin(th_o_hat) - math.sin(th_o)
        d_x = beta * th_m - alpha * th_o - x
        u = self.u
        u[0], u[1], u[2], u[3] = d_m, d_o, d_s, d_x
        for j in range(self.n_grid):
            u[4 + j] = tau if k >= self.grid[j] else 0.0
        self._filter(4 + self.n_grid)
        since = k >= self.onset
        cap = self.cap
        g = self.g
        # the repaired residuals against their bands (motor encoder r4, link encoder r1, pot r1, r4)
        z_me4 = self._cusum_z(r[R4] + self._dot(0, 0), thr[R4] + self.extra[0])
        g[0] = self._cusum_g(g[0], z_me4)
        z_le1 = self._cusum_z(r[R1] + self._dot(1, 1) + self._dot(2, 2), thr[R1] + self.extra[1])
        g[1] = self._cusum_g(g[1], z_le1)
        z_pot1 = self._cusum_z(r[R1] + self._dot(3, 3), thr[R1] + self.extra[2])
        g[2] = self._cusum_g(g[2], z_pot1)
        z_pot4 = self._cusum_z(r[R4] + self._dot(4, 3), thr[R4] + self.extra[3])
        g[3] = self._cusum_g(g[3], z_pot4)
        # unrepaired residuals the candidates keep
        n1 = abs(r[R1]) / max(thr[R1], 1e-300)
        n2 = abs(r[R2]) / max(thr[R2], 1e-300)
        n4 = abs(r[R4]) / max(thr[R4], 1e-300)
        if since:
            # timing belt: the spring relaxes, x -> 0 (after 5 b/k); a noisy pot shows noise
            belt = min(n1, cap) ** 2 + min(n4, cap) ** 2
            n_belt = 2
            if k >= self.onset + self.relax:
                z_x = self._cusum_z(x, 2.0 * self.eps_x)
                g[4] = self._cusum_g(g[4], z_x)
                belt = belt + min(z_x, cap) ** 2
                n_belt = 3
            for j in range(self.n_grid):
                z_c = self._cusum_z(r[R4] - self._dot(5, 4 + j), thr[R4])
                self.g_cable[j] = self._cusum_g(self.g_cable[j], z_c)
                if k >= self.grid[j]:
                    self.score_cable[j] += (min(z_c, cap) ** 2 + n1 ** 2 + n2 ** 2) / 3
            self.samples += 1
            sc = self.score
            sc[ME] += (min(z_me4, cap) ** 2 + min(n1, cap) ** 2) / 2
            sc[LE] += (min(z_le1, cap) ** 2 + min(n4, cap) ** 2) / 2
            sc[POT] += (min(z_pot1, cap) ** 2 + min(z_pot4, cap) ** 2) / 2
            sc[BELT] += belt / n_belt
            sc[EXT] += (min(n2, cap) ** 2 + min(n4, cap) ** 2) / 2
            if self.n_grid > 0:
                best = self.score_cable[0]
                for j in range(1, self.n_grid):
                    if self.score_cable[j] < best:
                        best = self.score_cable[j]
                sc[CABLE] = best
        # rejections
        if k >= self.k_alarm:
            rej = self.rejected
            h = self.h
            if g[0] >= h:
                rej[ME] = True
            if g[1] >= h:
                rej[LE] = True
            if g[2] >= h:
                rej[POT] = True
            if g[3] >= h:
                rej[POT] = True
            if g[4] >= h:
                rej[BELT] = True
            every = True
            for j in range(self.n_grid):
                if not self.g_cable[j] >= h:
                    every = False
            if self.n_grid == 0 or every:
                rej[CABLE] = True
            n_since = k - max(self.onset, self.k_alarm - 3)
            if unchanged[0] < n_since:              # its reading moved since the onset
                rej[ME] = True
            if unchanged[1] < n_since:
                rej[LE] = True
            if unchanged[2] < n_since:
                rej[POT] = True
            if (self.pot_noisy and unchanged[2] >= self.still_samples and unchanged[2] >= n_since
                    and -self.x_rail < x < self.x_rail):
                rej[BELT] = True                    # a healthy, noisy potentiometer does not read still

    def update(self, th_m, th_o, x, tau, r, thr, cusum, unchanged, alarms) -> int:
        """One sample after the first alarm: 0 while undecided, else the component code
        (1..6) or ``UNMATCHED``."""
        self._advance(th_m, th_o, x, tau, r, thr, unchanged)
        self.elapsed += 1
        rej = self.rejected
        al = self.alarmed
        for i in range(4):
            if alarms[i]:
                al[i] = True
        # an unrepaired residual a candidate keeps alarmed in the detection itself
        if al[R1]:
            rej[ME] = True
            rej[BELT] = True
            rej[CABLE] = True
        if al[R2]:
            rej[CABLE] = True
            rej[EXT] = True
        if al[R4]:
            rej[LE] = True
            rej[BELT] = True
            rej[EXT] = True
        n_left = 0
        last = -1
        n_stops = 0
        for i in range(N_CANDIDATES):
            if not rej[i]:
                n_left += 1
                last = i
                if self.stop[i]:
                    n_stops += 1
        if n_left == 0:
            return self._decide(UNMATCHED)
        if n_left == 1 and self.elapsed >= self.min_wait:
            return self._decide(last + 1)
        if self.elapsed >= self.max_wait:
            best = -1                           # the lowest score, among the stop candidates if any
            for i in range(N_CANDIDATES):
                if not rej[i] and (n_stops == 0 or self.stop[i]):
                    if best < 0 or self.score[i] < self.score[best]:
                        best = i
            return self._decide(best + 1)
        return 0

    def _decide(self, code: int) -> int:
        self.decided = code
        self.active = False
        return code

    def name(self, code: int) -> str:
        return "unmatched" if code == UNMATCHED else COMPONENTS[code - 1]
