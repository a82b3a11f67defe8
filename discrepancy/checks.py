"""Options and logs the diagnosis cannot use, refused before any fit with one line naming them.

Sits between reading (:mod:`discrepancy.data`) and the conventions check
(:mod:`discrepancy.conventions`): a window outside :data:`MIN_WINDOW_SAMPLES` samples .. a
quarter of the log's part, a log shorter than four windows per part, a constant channel, a
torque that never moves the motor, values far beyond any physical size, and isolated one-sample
glitches of a measured position (:func:`find_glitches`: refused, or repaired with ``--despike``).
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


#: Measured positions checked for glitches, per model (inputs may legitimately be impulsive).
GLITCH_CHANNELS = {"axis": ("y",), "apvsea": ("theta_m", "theta_o", "x")}
#: A glitch sits this many times beyond the disagreement of the trends on its two sides ...
GLITCH_FACTOR = 3.0
#: ... and this many times beyond the 99th percentile of the channel's cubic-interpolation residual.
TYPICAL_FACTOR = 10.0


def find_glitches(log: Log, model: str) -> list[dict]:
    """Isolated one-sample glitches of the measured positions (:data:`GLITCH_CHANNELS`).

    A body's position cannot leave the trend of the samples on both its sides and come back
    within one sample.  For row ``i``, three predictions from its neighbours [the channel's SI
    unit]: the linear trends of the two samples before and of the two after, ``pL = 2 v[i-1] -
    v[i-2]`` and ``pR = 2 v[i+1] - v[i+2]``, and the cubic through the four, ``pC = (-v[i-2] +
    4 v[i-1] + 4 v[i+1] - v[i+2]) / 6``.  Row ``i`` is a glitch when it is off all three to the
    same side by more than :data:`GLITCH_FACTOR` times ``|pL - pR|`` (the trends agree) and
    :data:`TYPICAL_FACTOR` times the 99th percentile of ``|v - pC|`` over the log (noise and a
    quantised sensor's counts: the cubic follows smooth motion; of the nonzero values, beyond
    1e-9 of the channel's largest value, the rounding of the file's digits; without the rows a
    first, liberal pass finds, so that many glitches do not hide each other), and neither
    neighbour is one (a run of them is a vibration at the sampling rate).  What it tells apart:
    a corner, a reversal or an impact makes the linear trends disagree or meet the sample; an
    acceleration moves both trends alike but not the cubic.  A glitch smaller than the
    motion's own curvature over one sample (``a dt^2``) or of two or more samples is not
    found.  Returns one entry per glitch: channel, row, file line, time [s], value, the trends'
    prediction ``(pL + pR) / 2`` and the excess."""
    out = []
    for name in GLITCH_CHANNELS[model]:
        if name not in log.columns or len(log) < 5:
            continue
        v = np.asarray(log[name], dtype=float)
        i = np.arange(2, len(v) - 2)
        p_l = 2.0 * v[i - 1] - v[i - 2]
        p_r = 2.0 * v[i + 1] - v[i + 2]
        p_c = (-v[i - 2] + 4.0 * v[i - 1] + 4.0 * v[i + 1] - v[i + 2]) / 6.0
        e_l, e_r, e_c = v[i] - p_l, v[i] - p_r, v[i] - p_c
        a_c = np.abs(e_c)
        real = a_c > 1e-9 * float(np.max(np.abs(v)))     # not the rounding of the file's digits
        if not real.any():
            continue
        off = np.minimum(np.minimum(np.abs(e_l), np.abs(e_r)), a_c)
        spread = GLITCH_FACTOR * np.abs(p_l - p_r)
        same = (np.sign(e_l) == np.sign(e_r)) & (np.sign(e_l) == np.sign(e_c))
        # the typical cubic residual without the candidates' own (a liberal first pass)
        candidate = same & (off > np.maximum(spread, 20.0 * float(np.median(a_c[real]))))
        keep = real.copy()
        for k in np.flatnonzero(candidate):
            keep[max(k - 2, 0):k + 3] = False
        typical = float(np.quantile(a_c[keep] if keep.any() else a_c[real], 0.99))
        hit = same & (off > np.maximum(spread, TYPICAL_FACTOR * typical))
        flagged = np.zeros(len(v), dtype=bool)
        flagged[i] = hit
        isolated = flagged.copy()
        isolated[1:] &= ~flagged[:-1]
        isolated[:-1] &= ~flagged[1:]
        for r in np.flatnonzero(isolated):
            k = r - 2
            pred = 0.5 * (p_l[k] + p_r[k])
            out.append({"channel": name, "row": int(r), "line": log.line(int(r)), "time": float(log["time"][r]),
                        "value": float(v[r]), "trend": float(pred), "off": float(v[r] - pred),
                        "trends_disagree_by": float(abs(p_l[k] - p_r[k])), "typical": typical})
    return out


def refuse_glitches(log: Log, found: list[dict]) -> None:
    """Raise :class:`DataError` naming the glitches (the first three, and how many)."""
    if not found:
        return
    lines = [f"{log.path}: column {g['channel']!r}, line {g['line']} (t = {g['time']:g} s): {g['value']:g} is "
             f"{g['off']:+.3g} off the trend of the samples on both its sides (which agree within "
             f"{max(g['trends_disagree_by'], g['typical']):.3g}): a one-sample glitch" for g in found[:3]]
    more = f" ({len(found)} in all)" if len(found) > 3 else ""
    lines.append(f"{log.path}: {len(found)} glitch(es){more}: repair or drop the rows, or pass --despike to "
                 f"replace each by its neighbours' trend (reported)")
    raise DataError("\n".join(lines))


def despike(log: Log, found: list[dict]) -> Log:
    """``log`` with each glitch replaced by its neighbours' trend ``(pL + pR) / 2``."""
    if not found:
        return log
    cols = {k: np.array(v, dtype=float, copy=True) for k, v in log.columns.items()}
    for g in found:
        cols[g["channel"]][g["row"]] = g["trend"]
    return Log(log.path, cols, log.dt, log.lines, dict(log.maps))
