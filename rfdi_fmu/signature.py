"""Fault signature matrix (generated from the ARRs' structure) and isolation.

``SIGNATURES[component][i] = 1`` when ARR i uses the equation the component's fault
invalidates (:data:`rfdi_fmu.arr.FAULT_EQUATIONS`); ``Mb = 1`` when the row is not null,
``Ib = 1`` when no other row equals it.

The signature alone does not isolate (issue 12: it decided on the first residuals to cross);
:mod:`rfdi_fmu.isolation` tests each candidate's fault model.  The former rules were: isolation after the first alarm collects the alarms (logical OR per ARR) and decides

* at once, when exactly one signature covers every alarm seen so far (under the no-false-
  alarm assumption the faulty component's row always covers them);
* at once with ``UNMATCHED`` when no signature covers them;
* at once for a sensor whose reading has stayed bit-identical for ``frozen_samples`` while
  ARR2 (the one relation between all three readings) alarms, if its signature covers the
  alarms: a frozen reading is direct evidence (an unplugged encoder or seized wiper);
* otherwise at the end of the isolation window [s]: a row is kept when it covers the alarms
  and every *equality* ARR it contains (ARR1, ARR2, ARR4) has alarmed (exoneration).  ARR3 is
  an inequality (its band covers the whole fault-free deflection), so its silence exonerates
  nothing; its alarm only excludes rows without it.  One row left -> that component, else
  ``UNMATCHED``.
"""
from __future__ import annotations

import numpy as np

from common.names import COMPONENTS, UNMATCHED

from . import _arrs

SIGNATURES = np.array([_arrs.SIGNATURES[c] for c in COMPONENTS], dtype=bool)
KINEMATIC = _arrs.ARRS.index("ARR2")
EXONERATING = np.array([name != "ARR3" for name in _arrs.ARRS])
"""ARRs whose silence clears a component (equalities); ARR3 is the band check."""


def detectable() -> np.ndarray:
    """Mb per component (COMPONENTS order)."""
    return SIGNATURES.any(axis=1)


def isolable() -> np.ndarray:
    """Ib per component: its signature differs from every other one."""
    rows = [tuple(r) for r in SIGNATURES]
    return np.array([rows.count(r) == 1 for r in rows])


def candidates(seen: np.ndarray, exonerate: bool) -> np.ndarray:
    """Indices of the rows consistent with the alarms ``seen``."""
    covers = ~np.any(seen & ~SIGNATURES, axis=1)
    if exonerate:
        covers &= ~np.any(SIGNATURES & EXONERATING & ~seen, axis=1)
    return np.flatnonzero(covers)
