"""Decision: from residuals and thresholds to alarms, by one of four policies.

* 0 ``constant``: ``c_i = |r_i| > thr_const_i`` (eq. 3 with constant delta_i);
* 1 ``adaptive``: ``R_i = |r_i| > a_i(t)`` (Djeziri thresholds, :mod:`rfdi_fmu.thresholds`);
* 2 ``doubt``: the doubt index of eq. (18), ``D_i(T) = R_i(T) (1 + D_i(T-1))`` (the number of
  consecutive samples above the adaptive threshold), alarm when ``D_i >= doubt_limit``
  (100 samples = 0.1 s at 1 kHz, section 4.4);
* 3 ``cusum``: a one-sided CUSUM on the residual normalised by its threshold, each sample's
  contribution capped (a robust CUSUM): ``g_i(T) = max(0, g_i(T-1) + min(|r_i|/a_i, c) - nu)``,
  alarm when ``g_i >= h``.  With ``nu = 1`` a residual inside its band never accumulates, a
  short excursion just above it is absorbed (it needs ``h`` threshold-widths of excess), and
  a large fault alarms within ``h / (c - nu)`` samples (2 with the defaults ``c = 3``,
  ``h = 4``): the delay is about ``h / (min(|r|/a, c) - nu)`` samples instead of the doubt
  index's fixed 100.  The cap is what keeps a single outlying sample (a potentiometer spike)
  from alarming: uncapped, one sample at 5x its threshold alarmed at once, and 500 runs with
  spikes gave 125 false alarms per hour (the isolation then took the lone ARR2 alarm for a
  broken belt and stopped the robot).  ``c = 0`` switches the cap off.

The doubt index and the CUSUM statistic are computed whatever the policy (they are outputs).
"""
from __future__ import annotations

import numpy as np

from ._decision import UPDATE
from .settings import POLICIES


class Decision:
    def __init__(self, params: dict, n: int):
        self.policy = int(params["policy"])
        if not 0 <= self.policy < len(POLICIES):
            raise ValueError(f"policy {self.policy}: expected 0..{len(POLICIES) - 1} ({', '.join(POLICIES)})")
        self.doubt_limit = float(params["doubt_limit"])
        self.nu = float(params["cusum_drift"])
        self.h = float(params["cusum_h"])
        cap = float(params["cusum_cap"])
        self.cap = cap if cap > 0.0 else float("inf")
        self.n = n
        # plain floats: the supervisor calls :meth:`update` once per sample on four values
        self.doubt_state = [0.0] * n
        self.cusum_state = [0.0] * n
        self.alarm_state = (False,) * n
        try:
            self.update_fn = UPDATE[n, self.policy]
        except KeyError:
            raise ValueError(f"decision over {n} ARRs: generated for {sorted({k for k, _ in UPDATE})} "
                             "(codegen.unrolled.DECISION_SIZES, then python -m codegen)") from None

    @property
    def doubt(self) -> np.ndarray:
        return np.array(self.doubt_state)

    @property
    def cusum(self) -> np.ndarray:
        return np.array(self.cusum_state)

    @property
    def alarms(self) -> np.ndarray:
        return np.array(self.alarm_state, dtype=bool)

    def step(self, r: np.ndarray, adaptive: np.ndarray, constant: np.ndarray) -> np.ndarray:
        """Alarms (bool per ARR) at this sample; ``r`` [ARR units], thresholds > 0."""
        return np.array(self.update(r, adaptive, constant), dtype=bool)

    def update(self, r, adaptive, constant) -> tuple[bool, ...]:
        """:meth:`step` on plain sequences of ``n`` floats; returns a tuple of bools.

        Element by element as numpy would: ``doubt = where(|r| > a, doubt + 1, 0)``,
        ``cusum = maximum(0, cusum + minimum(|r| / maximum(a, 1e-300), cap) - nu)`` (NaN
        propagates like ``np.maximum``).  Straight-line code for this ``n`` and policy,
        generated (:mod:`rfdi_fmu._decision`)."""
        return self.update_fn(self, r, adaptive, constant)

