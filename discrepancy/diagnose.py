"""Diagnosis of a measured axis log: calibrate, analyse the residual, name the cause, measure the gain.

1. Calibrate the nominal parameters (``m``, ``c``, and ``k`` unless it is nominally 0, i.e. a
   free axis) by least squares through the windowed replay on the training data; ``gain`` is
   held (only ``m/gain``, ``c/gain``, ``k/gain`` are identifiable from ``u`` to ``y``).
2. Compare the calibrated model's residual with the measurement noise floor: within
   :data:`ADEQUATE_RATIO` of it, the model is adequate (verdict ``none``).
3. Otherwise rank and select library effects (:mod:`discrepancy.effects`).  Verdict
   ``explained`` when the selected effects remove at least :data:`MIN_EXCESS_EXPLAINED` of
   the residual variance above the noise on the training data *and* lower the RMSE on the
   held-out data; ``unknown`` otherwise: the causes list stays empty (no cause is forced)
   and the effects selected so far are reported as ``partial_causes``.
4. The gain: RMSE of the calibrated nominal model and of the extended one on the held-out
   data (the validation log, else the final :data:`HELDOUT_FRACTION` of the log).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant_model.axis import Axis
from discrepancy import DataError
from discrepancy.analysis import noise_floor, summary
from discrepancy.calibrate import Fit, Free, effective_samples, fit
from discrepancy.data import Log
from discrepancy.effects import RULES, select
from discrepancy.replay import WINDOW_S, Record, Replay, replay, window_length

ADEQUATE_RATIO = 1.5
MIN_EXCESS_EXPLAINED = 0.9
HELDOUT_FRACTION = 0.3


@dataclass
class Diagnosis:
    """Everything the report needs: records, fits, replays and the JSON-ready ``report``."""

    train: Record
    held: Record
    nominal: Axis
    baseline: Fit
    extended: Fit
    replays: dict[str, Replay]
    report: dict


def _record(log: Log, label: str) -> Record:
    return Record.from_arrays(label, log["u"], log["y"], log.dt)


def diagnose_axis(log: Log, nominal: Axis, validation: Log | None = None,
                  window_s: float = WINDOW_S) -> Diagnosis:
    """Run steps 1-4 (module doc) on ``log`` with the rig's ``nominal`` axis."""
    L = window_length(log.dt, window_s)
    if validation is not None:
        if abs(validation.dt - log.dt) > 1e-3 * log.dt:
            raise DataError(f"{validation.path}: sampling step {validation.dt:g} s differs from "
                            f"{log.path}'s {log.dt:g} s")
        train, held = _record(log, log.path), _record(validation, validation.path)
        gain_on = f"validation log {validation.path}"
    else:
        cut = int(round(len(log) * (1.0 - HELDOUT_FRACTION)))
        train, held = _record(log.segment(0, cut, log.path), log.path), \
            _record(log.segment(cut, len(log), log.path), log.path)
        gain_on = f"final {100 * HELDOUT_FRACTION:.0f} % of {log.path} (t >= {log['time'][cut]:g} s)"
    for rec in (train, held):
        if len(rec) < 4 * L:
            raise DataError(f"{rec.label}: {len(rec)} samples for this part, fewer than 4 windows of "
                            f"{L} samples ({window_s:g} s); record a longer log")

    p0 = nominal.params
    free = [Free(None, "m", p0["m"]), Free(None, "c", p0["c"] if p0["c"] > 0 else p0["m"] / window_s)]
    if p0["k"] > 0:
        free.append(Free(None, "k", p0["k"]))
    baseline = fit(nominal, free, [p0[f.name] for f in free], train, L)
    base_rep = replay(baseline.axis, train, L)
    n_eff = effective_samples(base_rep.residual)
    noise = noise_floor(train.y)
    ratio = baseline.rmse / max(noise, 1e-300)
    adequate = ratio <= ADEQUATE_RATIO

    extended, _, ranking, chosen = select(baseline, free, train, L, n_eff, noise, ADEQUATE_RATIO)
    if adequate:
        extended, chosen = baseline, []
    noise_rss = baseline.n * noise ** 2
    excess = max(baseline.rss - noise_rss, 1e-300)
    explained_excess = float((baseline.rss - extended.rss) / excess)

    reps = {"baseline_train": base_rep, "extended_train": replay(extended.axis, train, L),
            "baseline_held": replay(baseline.axis, held, L), "extended_held": replay(extended.axis, held, L)}
    rmse_base, rmse_ext = reps["baseline_held"].rmse, reps["extended_held"].rmse
    gain_pct = 100.0 * (1.0 - rmse_ext / rmse_base) if rmse_base > 0 else 0.0
    if adequate:
        verdict = "none"
    elif chosen and explained_excess >= MIN_EXCESS_EXPLAINED and gain_pct > 0.0:
        verdict = "explained"
    else:
        verdict = "unknown"

    infl = np.sqrt(baseline.n / n_eff)
    report = {
        "model": "axis",
        "verdict": verdict,
        "data": {"train": train.label, "train_samples": len(train), "held_out_samples": len(held),
                 "dt_s": train.dt, "window_s": L * train.dt, "windows_train": len(train) // L},
        "noise_rms": noise,
        "n_eff": n_eff,
        "nominal": {"params": dict(nominal.params),
                    "rmse_train": replay(nominal, train, L).rmse, "rmse": replay(nominal, held, L).rmse},
        "baseline": {"params": dict(baseline.axis.params),
                     "sigma": {k: v * infl for k, v in baseline.sigma.items()},
                     "rmse_train": baseline.rmse, "ratio_to_noise": ratio,
                     **summary(reps["baseline_held"], held),
                     "train": summary(base_rep, train)},
        "candidates": [e.to_json() for e in ranking],
        "causes": [e.to_json() for e in chosen] if verdict == "explained" else [],
        "partial_causes": [e.to_json() for e in chosen] if verdict == "unknown" else [],
        "selected": [e.effect for e in chosen],
        "extended": {"params": dict(extended.axis.params), "effects": extended.axis.effects,
                     "rmse_train": extended.rmse, "excess_variance_explained": explained_excess,
                     **summary(reps["extended_held"], held)},
        "gain": {"on": gain_on, "rmse_baseline": rmse_base, "rmse_extended": rmse_ext,
                 "rmse_reduction_pct": gain_pct},
        "rules": {"adequate_ratio": ADEQUATE_RATIO, "min_excess_explained": MIN_EXCESS_EXPLAINED,
                  **RULES},
    }
    return Diagnosis(train, held, nominal, baseline, extended, reps, report)

