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
"""
from __future__ import annotations

import math
from collections import deque


from common.names import COMPONENTS, UNMATCHED

from . import _arrs
from .differentiator import Differentiator, l1_gain
from .residuals import HOLDS

ME, LE, POT, BELT, CABLE, EXT = range(6)
R1, R2, R4 = 0, 1, 3
ONSET_GRID = tuple(range(-24, 7, 2))
"""Cable onset candidates [samples] around the CUSUM's change-time estimate."""
SENSOR_OF = {ME: 0, LE: 1, POT: 2}


def _dot(cs, z, col, n):
    """``sum_j cs[j] z[j, col]`` left to right (no ``sum()``: Python 3.12+ compensates it)."""
    acc = cs[0] * float(z[0, col])
    for j in range(1, n):
        acc = acc + cs[j] * float(z[j, col])
    return acc


def _coefs(row, channel, order):
    out = [0.0] * order
    for ch, o, c in row:
        if ch == channel:
            out[o] += c
    return out


class MultipleModel:
    """``record(...)`` every sample; ``start(k, cusum_history)`` at the first alarm;
    ``update(...)`` every sample after it -> None or the isolated component code."""

    def __init__(self, p: dict, period: float, stop: set, lookback: int, min_wait: int, max_wait: int):
        self.p = p
        self.stop = stop                      # candidate indices that need the emergency stop
        self.min_wait, self.max_wait = min_wait, max_wait
        self.buffer = deque(maxlen=lookback)
        self.nu, self.h = float(p["cusum_drift"]), float(p["cusum_h"])
        cap = float(p["cusum_cap"])
        self.cap = cap if cap > 0.0 else math.inf
        self.beta, self.alpha = p["beta"], p["alpha"]
        terms = _arrs.residual_terms(p)
        ch = {n: i for i, n in enumerate(_arrs.CHANNELS)}
        n = _arrs.FILTER_ORDER
        self.order = n
        a1, a4 = terms[R1], terms[R4]
        self.c = {"m4": _coefs(a4, ch["theta_m"], n), "o1": _coefs(a1, ch["theta_o"], n),
                  "s1": _coefs(a1, ch["sin_theta_o"], n), "x1": _coefs(a1, ch["x"], n),
                  "x4": _coefs(a4, ch["x"], n), "t4": _coefs(a4, ch["tau_cmd"], n)}
        self.filter_args = (n, p["fdi_cutoff"], period)
        # substitutes' error bounds -> extra band per repaired residual
        eps_m, eps_o = math.pi / p["enc_m_cpr"], math.pi / p["enc_o_cpr"]
        lsb = 2.0 * p["pot_range"] / (1 << int(p["pot_bits"]))
        eps_x = lsb / 2 + p["noise_sigmas"] * p["pot_noise"]
        self.eps_x = eps_x
        self.pot_noisy = p["pot_noise"] >= lsb / 4
        """A healthy potentiometer changes its reading within ``frozen_samples`` samples."""
        self.frozen_samples = int(p["frozen_samples"])
        if n != 3:
            raise ValueError(f"filter order {n}: the isolation's gains are written for 3")
        wc = p["fdi_cutoff"]
        l1 = lambda cs: l1_gain(n, wc, period, True, cs[0], cs[1], cs[2])  # noqa: E731
        e_m = (eps_x + self.alpha * eps_o) / self.beta
        e_o = (self.beta * eps_m + eps_x) / self.alpha
        e_x = self.beta * eps_m + self.alpha * eps_o
        self.extra = {(ME, R4): l1(self.c["m4"]) * e_m,
                      (LE, R1): l1(self.c["o1"]) * e_o + l1(self.c["s1"]) * e_o,
                      (POT, R1): l1(self.c["x1"]) * e_x, (POT, R4): l1(self.c["x4"]) * e_x}
        self.relax = max(1, round(5.0 * p["b"] / p["k"] / period)) + 2 if p["k"] > 0 else 2
        self.reset()

    def reset(self) -> None:
        self.active = False
        self.elapsed = -1
        self.rejected = [False] * 6
        self.score = [0.0] * 6
        self.samples = 0
        self.decided = None

    @property
    def candidates(self) -> int:
        """Bitmask: bit i set = component i + 1 still consistent (0 before the first alarm)."""
        if not self.active and self.decided is None:
            return 0
        return sum(1 << i for i in range(6) if not self.rejected[i])

    def record(self, th_m, th_o, x, tau, r, thr, cusum, unchanged) -> None:
        self.buffer.append((th_m, th_o, x, tau, r, thr, cusum, tuple(unchanged)))

    # ------------------------------------------------------------------ start
    def start(self, alarms) -> None:
        """At the first alarm: estimate the onset (the last sample with every alarmed ARR's
        CUSUM at 0), set the filters up from the start of the buffer, replay to now."""
        buf = list(self.buffer)
        now = len(buf) - 1
        onset = now
        for i, a in enumerate(alarms):
            if a:
                j = now
                while j > 0 and buf[j - 1][6][i] > 0.0:
                    j -= 1
                onset = min(onset, j)
        self.onset = onset
        self.k_alarm = now
        self.active = True
        self.elapsed = 0
        self.alarmed = [bool(a) for a in alarms]
        self.grid = [onset + g for g in ONSET_GRID if 0 < onset + g <= now]
        holds = ("foh",) * 4 + (HOLDS[_arrs.CHANNELS.index("tau_cmd")],) * len(self.grid)
        self.flt = Differentiator(*self.filter_args, holds)
        n_grid = len(self.grid)
        self.g = {key: 0.0 for key in ((ME, R4), (LE, R1), (POT, R1), (POT, R4), (BELT, "x"))}
        self.g_cable = [0.0] * n_grid
        self.score_cable = [0.0] * n_grid
        self.k = -1
        self.x_const = 0
        for sample in buf:
            self._advance(sample)

    # ------------------------------------------------------------------ per sample
    def _cusum(self, g, r, a):
        z = abs(r) / (a if a > 1e-300 else 1e-300)
        g = g + (self.cap if z > self.cap else z) - self.nu
        return 0.0 if g <= 0.0 else g, z

    def _advance(self, sample) -> None:
        self.k += 1
        k = self.k
        th_m, th_o, x, tau, r, thr, _, unchanged = sample
        beta, alpha = self.beta, self.alpha
        d_m = (x + alpha * th_o) / beta - th_m
        th_o_hat = (beta * th_m - x) / alpha
        d_o = th_o_hat - th_o
        d_s = math.sin(th_o_hat) - math.sin(th_o)
        d_x = beta * th_m - alpha * th_o - x
        u = [d_m, d_o, d_s, d_x] + [tau if k >= t0 else 0.0 for t0 in self.grid]
        z = self.flt.step(u)
        c = self.c
        f = lambda cs, col: _dot(cs, z, col, self.order)  # noqa: E731
        since = k >= self.onset
        rep = {(ME, R4): r[R4] + f(c["m4"], 0),
               (LE, R1): r[R1] + f(c["o1"], 1) + f(c["s1"], 2),
               (POT, R1): r[R1] + f(c["x1"], 3), (POT, R4): r[R4] + f(c["x4"], 3)}
        zs = {cand: [] for cand in range(6)}
        for key, value in rep.items():
            a = thr[key[1]] + self.extra[key]
            self.g[key], zz = self._cusum(self.g[key], value, a)
            zs[key[0]].append(zz)
        # unrepaired residuals the candidates keep
        norm = [abs(r[i]) / max(thr[i], 1e-300) for i in range(len(r))]
        zs[ME].append(norm[R1])
        zs[LE].append(norm[R4])
        zs[BELT] += [norm[R1], norm[R4]]
        zs[EXT] += [norm[R2], norm[R4]]
        if since:
            # timing belt: the spring relaxes, x -> 0 (after 5 b/k); a noisy pot shows noise
            if k >= self.onset + self.relax:
                self.g[(BELT, "x")], zz = self._cusum(self.g[(BELT, "x")], x, 2.0 * self.eps_x)
                zs[BELT].append(zz)
            for j, t0 in enumerate(self.grid):
                r4c = r[R4] - f(c["t4"], 4 + j)
                self.g_cable[j], zz = self._cusum(self.g_cable[j], r4c, thr[R4])
                if k >= t0:
                    self.score_cable[j] += (min(zz, self.cap) ** 2 + norm[R1] ** 2 + norm[R2] ** 2) / 3
            self.samples += 1
            for cand in range(6):
                if cand != CABLE and zs[cand]:
                    total = 0.0
                    for v in zs[cand]:
                        total = total + min(v, self.cap) ** 2
                    self.score[cand] += total / len(zs[cand])
            if self.score_cable:
                self.score[CABLE] = min(self.score_cable)
        # rejections
        if k >= self.k_alarm:
            rej = self.rejected
            for key, g in self.g.items():
                if g >= self.h:
                    rej[key[0]] = True
            if not self.grid or all(g >= self.h for g in self.g_cable):
                rej[CABLE] = True
            n_since = k - max(self.onset, self.k_alarm - 3)
            for cand, s in SENSOR_OF.items():
                if unchanged[s] < n_since:          # its reading moved since the onset
                    rej[cand] = True
            if self.pot_noisy and unchanged[2] >= self.frozen_samples and unchanged[2] >= n_since:
                rej[BELT] = True                    # a healthy, noisy potentiometer never reads still

    def update(self, sample, alarms) -> int | None:
        """One sample after the first alarm: None while undecided, else the component code
        (1..6) or ``UNMATCHED``."""
        self._advance(sample)
        self.elapsed += 1
        rej = self.rejected
        for i, a in enumerate(alarms):
            self.alarmed[i] = self.alarmed[i] or bool(a)
        # an unrepaired residual a candidate keeps alarmed in the detection itself
        al = self.alarmed
        if al[R1]:
            rej[ME] = rej[BELT] = rej[CABLE] = True
        if al[R2]:
            rej[CABLE] = rej[EXT] = True
        if al[R4]:
            rej[LE] = rej[BELT] = rej[EXT] = True
        left = [i for i in range(6) if not rej[i]]
        if not left:
            return self._decide(UNMATCHED)
        if len(left) == 1 and self.elapsed >= self.min_wait:
            return self._decide(left[0] + 1)
        if self.elapsed >= self.max_wait:
            stops = [i for i in left if i in self.stop]
            pool = stops or left
            best = min(pool, key=lambda i: self.score[i])
            return self._decide(best + 1)
        return None

    def _decide(self, code: int) -> int:
        self.decided = code
        self.active = False
        return code

    def name(self, code: int) -> str:
        return "unmatched" if code == UNMATCHED else COMPONENTS[code - 1]
