"""Decision: from residuals and thresholds to alarms, by one of four policies.

* 0 ``constant``: ``c_i = |r_i| > thr_const_i`` (eq. 3 with constant delta_i);
* 1 ``adaptive``: ``R_i = |r_i| > a_i(t)`` (Djeziri thresholds, :mod:`rfdi_fmu.thresholds`);
* 2 ``doubt``: the doubt index of eq. (18), ``D_i(T) = R_i(T) (1 + D_i(T-1))`` (the number of
  consecutive samples above the adaptive threshold), alarm when ``D_i >= doubt_limit``
  (100 samples = 0.1 s at 1 kHz, section 4.4);
* 3 ``cusum``: a one-sided CUSUM on the residual normalised by its threshold,
  ``g_i(T) = max(0, g_i(T-1) + |r_i|/a_i - nu)``, alarm when ``g_i >= h``.  With ``nu = 1`` a
  residual inside its band never accumulates, a short excursion just above it is absorbed
  (it needs ``h`` threshold-widths of excess), and a large fault alarms at once:
  the delay is about ``h / (|r|/a - nu)`` samples instead of the doubt index's fixed 100.

The doubt index and the CUSUM statistic are computed whatever the policy (they are outputs).
"""
from __future__ import annotations

import numpy as np

from .settings import POLICIES


class Decision:
    def __init__(self, params: dict, n: int):
        self.policy = int(params["policy"])
        if not 0 <= self.policy < len(POLICIES):
            raise ValueError(f"policy {self.policy}: expected 0..{len(POLICIES) - 1} ({', '.join(POLICIES)})")
        self.doubt_limit = float(params["doubt_limit"])
        self.nu = float(params["cusum_drift"])
        self.h = float(params["cusum_h"])
        self.doubt = np.zeros(n)
        self.cusum = np.zeros(n)
        self.alarms = np.zeros(n, dtype=bool)

    def step(self, r: np.ndarray, adaptive: np.ndarray, constant: np.ndarray) -> np.ndarray:
        """Alarms (bool per ARR) at this sample; ``r`` [ARR units], thresholds > 0."""
        mag = np.abs(r)
        exceed = mag > adaptive
        self.doubt = np.where(exceed, self.doubt + 1.0, 0.0)
        self.cusum = np.maximum(0.0, self.cusum + mag / np.maximum(adaptive, 1e-300) - self.nu)
        if self.policy == 0:
            self.alarms = mag > constant
        elif self.policy == 1:
            self.alarms = exceed
        elif self.policy == 2:
            self.alarms = self.doubt >= self.doubt_limit
        else:
            self.alarms = self.cusum >= self.h
        return self.alarms
