"""What remains after a replay: noise floor, error by region of the state space, spectrum
(one channel at a time)."""
from __future__ import annotations

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter, welch

from discrepancy.replay import AxisRecord, Replay

#: Half-width of the neighbourhood of a velocity reversal [s].
REVERSAL_HALF_WIDTH_S = 0.02
#: "Large" |y| or |v|: above this quantile of the record.
LARGE_QUANTILE = 0.8


#: The Savitzky-Golay floor is trusted while it is at most this multiple of the spectral one.
OVERSAMPLED_RATIO = 2.0
#: Bands of the spectrum searched for the white floor.
SPECTRUM_BANDS = 16


def noise_estimate(y: np.ndarray) -> tuple[float, str, dict]:
    """Measurement noise std [unit of y], the method used and both estimates.

    * ``savitzky_golay``: residual of a cubic Savitzky-Golay fit over 21 samples, corrected for
      the fit's own share ``h_00`` of white noise (``sqrt(1 - h_00)``).  Valid where the signal
      is oversampled (smooth over 21 samples);
    * ``spectrum_floor``: the white floor of the Welch spectrum, the lowest mean power spectral
      density of :data:`SPECTRUM_BANDS` bands between 0 and the Nyquist frequency (a white noise
      of std ``s`` has the one-sided density ``2 s^2 / fs``).  Broadband excitation (a multisine
      up to 0.3 fs) passes through a local fit as "noise", but leaves the bands above it, or
      the quiet ones between its lines, at the floor.

    The local fit is used unless it exceeds :data:`OVERSAMPLED_RATIO` times the spectral
    floor: then the signal is not oversampled and the spectral floor is used."""
    n = min(21, len(y) - (1 - len(y) % 2))
    h00 = savgol_coeffs(n, 3)[n // 2]
    r = y - savgol_filter(y, n, 3)
    sg = float(np.sqrt(np.mean(r * r) / (1.0 - h00)))
    f, p = welch(y, fs=1.0, nperseg=min(256, len(y)), detrend="linear")
    bands = np.array_split(p[1:], SPECTRUM_BANDS)
    spec = float(np.sqrt(min(float(np.mean(b)) for b in bands if b.size) / 2.0))
    detail = {"savitzky_golay": sg, "spectrum_floor": spec}
    if sg <= OVERSAMPLED_RATIO * spec:
        return sg, "savitzky_golay", detail
    return spec, "spectrum_floor", detail


def noise_floor(y: np.ndarray) -> float:
    """Measurement noise std [unit of y] (:func:`noise_estimate`)."""
    return noise_estimate(y)[0]


def reversal_mask(v: np.ndarray, dt: float) -> np.ndarray:
    """Samples within :data:`REVERSAL_HALF_WIDTH_S` of a sign change of the velocity ``v``
    (any unit); speeds below 5 % of the rms speed count as neither sign."""
    vrms = float(np.sqrt(np.mean(v * v)))
    s = np.where(np.abs(v) > 0.05 * vrms, np.sign(v), 0.0)
    nz = np.flatnonzero(s)
    mask = np.zeros(len(v), bool)
    if nz.size < 2:
        return mask
    flips = np.flatnonzero(s[nz[1:]] != s[nz[:-1]])
    half = int(round(REVERSAL_HALF_WIDTH_S / dt))
    for f in flips:
        centre = (nz[f] + nz[f + 1]) // 2
        mask[max(centre - half, 0):centre + half + 1] = True
    return mask


def large(signal: np.ndarray) -> np.ndarray:
    """Samples where ``|signal - median|`` exceeds its :data:`LARGE_QUANTILE` quantile."""
    d = np.abs(signal - np.median(signal))
    return d > np.quantile(d, LARGE_QUANTILE)


def axis_masks(rec: AxisRecord) -> dict[str, np.ndarray]:
    """Regions of an axis record: velocity reversals, large |y|, large |v|."""
    return {"velocity_reversals": reversal_mask(rec.v, rec.dt), "large_abs_y": large(rec.y),
            "large_abs_v": np.abs(rec.v) > np.quantile(np.abs(rec.v), LARGE_QUANTILE)}


def regions(rep: Replay, masks: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Where the residual concentrates: for each region (a boolean mask over the record's
    samples) its share of samples and ``concentration`` = rms residual inside / rms overall
    (1 = no concentration)."""
    e = rep.residual.ravel()
    idx = rep.index.ravel()
    total = float(np.sqrt(np.mean(e * e))) or 1e-300
    out = {}
    for name, full in masks.items():
        mk = full[idx]
        share = float(np.mean(mk))
        rms = float(np.sqrt(np.mean(e[mk] ** 2))) if mk.any() else 0.0
        out[name] = {"share_of_samples": share, "concentration": rms / total}
    return out


def spectrum(rep: Replay, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Welch power spectral density of the residual [unit^2/Hz] against frequency [Hz],
    segments of one window (so that window joints do not enter a segment)."""
    L = rep.residual.shape[1]
    f, p = welch(rep.residual, fs=1.0 / dt, nperseg=L, axis=1, detrend="linear")
    return f, p.mean(axis=0)


def summary(rep: Replay, dt: float, masks: dict[str, np.ndarray]) -> dict:
    """RMSE [unit of the channel], fit [%], regions and the residual's dominant frequency [Hz]."""
    f, p = spectrum(rep, dt)
    return {"rmse": rep.rmse, "fit_pct": rep.fit_pct, "regions": regions(rep, masks),
            "spectrum_peak_hz": float(f[1:][np.argmax(p[1:])])}
