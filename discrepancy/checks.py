"""Options and logs the diagnosis cannot use, refused before any fit with one line naming them.

Sits between reading (:mod:`discrepancy.data`) and the conventions check
(:mod:`discrepancy.conventions`): a window outside :data:`MIN_WINDOW_SAMPLES` samples .. a
quarter of the log's part, a log shorter than four windows per part, a constant channel, a
torque that never moves the motor, values far beyond any physical size.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from discrepancy import DataError
from discrepancy.data import REQUIRED, Log

#: Fewest samples per replay window: below it the window cannot show a force as a position error.
MIN_WINDOW_SAMPLES = 20
#: Fewest windows in each of the training and held-out parts.
MIN_WINDOWS = 4
#: Share of the log held out when there is no validation log.
HELDOUT_FRACTION = 0.3
#: Largest magnitude of any channel [its SI unit]: beyond it squares overflow in the fit.
MAX_ABS = 1e12
#: Largest plausible motor torque [N m] of an APVSEA log.
MAX_TORQUE = 1e3
#: Fewest motor encoder counts the motor must move over the log (APVSEA).
MIN_MOTOR_COUNTS = 20


def window_samples(window_s: float, dt: float) -> int:
    """Samples per window of ``window_s`` [s] at ``dt`` [s]; raises :class:`DataError` for a
    non-finite window or one under :data:`MIN_WINDOW_SAMPLES` samples."""
    if not math.isfinite(window_s) or window_s <= 0.0:
        raise DataError(f"--window {window_s:g}: the replay window must be a finite number of seconds > 0")
    n = int(round(window_s / dt))
    if n < MIN_WINDOW_SAMPLES:
        raise DataError(f"--window {window_s:g}: {n} sample(s) at dt = {dt:g} s; a window needs at least "
                        f"{MIN_WINDOW_SAMPLES} samples ({MIN_WINDOW_SAMPLES * dt:g} s)")
    return n


def check_length(log: Log, validation: Log | None, length: int, window_s: float) -> None:
    """Each part (training, held-out) holds at least :data:`MIN_WINDOWS` windows."""
    if validation is None:
        cut = int(round(len(log) * (1.0 - HELDOUT_FRACTION)))
        parts = [(log.path, cut), (log.path, len(log) - cut)]
    else:
        parts = [(log.path, len(log)), (validation.path, len(validation))]
    for label, n in parts:
        if n < MIN_WINDOWS * length:
            raise DataError(f"{label}: {n} samples for this part, fewer than {MIN_WINDOWS} windows of "
                            f"{length} samples ({window_s:g} s); record a longer log or pass a shorter --window")


def check_usable(log: Log, model: str, params: Mapping[str, float]) -> None:
    """Refuse constant channels, a non-exciting input and values beyond :data:`MAX_ABS`."""
    for name in REQUIRED[model][1:]:
        v = log[name]
        big = np.flatnonzero(np.abs(v) > (MAX_TORQUE if name == "tau_m" else MAX_ABS))
        if big.size:
            r = int(big[0])
            unit = "N m, implausible for the motor torque" if name == "tau_m" else "far beyond any physical size"
            raise DataError(f"{log.path}: column {name!r}, line {log.line(r)}: {v[r]:g} ({unit})")
        if np.ptp(v) == 0.0:
            what = {"tau_m": "the torque never excites the plant", "u": "the input never excites the axis"}
            raise DataError(f"{log.path}: column {name!r} is constant ({v[0]:g} throughout): "
                            f"{what.get(name, 'nothing to fit')}")
    if model == "apvsea":
        counts = float(np.ptp(log["theta_m"])) / (2.0 * math.pi / params["enc_m_cpr"])
        if counts < MIN_MOTOR_COUNTS:
            raise DataError(f"{log.path}: column 'theta_m' moves only {counts:.0f} encoder count(s) over the log: "
                            f"the torque does not excite the plant (at least {MIN_MOTOR_COUNTS} needed)")
