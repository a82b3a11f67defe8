"""Diagnosis of a measured log: calibrate, analyse the residual, name the cause, measure the gain.

The steps are the same for both models (:func:`diagnose_axis`, :func:`diagnose_apvsea`,
sharing :func:`run_steps`); what differs is the model's :class:`~discrepancy.calibrate.Problem`
(:mod:`discrepancy.models`), the nominal parameters calibrated, and the report's channels.

1. Calibrate the nominal parameters by least squares through the windowed replay on the
   training data.  Axis: ``m``, ``c``, and ``k`` unless it is nominally 0 (a free axis);
   ``gain`` is held (only ``m/gain``, ``c/gain``, ``k/gain`` are identifiable from ``u`` to
   ``y``).  APVSEA: see :data:`APVSEA_CALIBRATED`.
2. Compare the calibrated model's residual with the measurement noise floor: within
   :data:`ADEQUATE_RATIO` of it, the model is adequate (verdict ``none``).  (APVSEA: the
   residual of each channel is divided by its noise floor, so the floor is 1.)
3. Otherwise rank and select library effects (:mod:`discrepancy.effects`).  Verdict
   ``explained`` when the selected effects remove at least :data:`MIN_EXCESS_EXPLAINED` of
   the residual variance above the noise on the training data *and* lower the RMSE on the
   held-out data; ``unknown`` otherwise: the causes list stays empty (no cause is forced)
   and the effects selected so far are reported as ``partial_causes``.
4. The gain: RMSE of the calibrated nominal model and of the extended one on the held-out
   data (the validation log, else the final :data:`HELDOUT_FRACTION` of the log).

Both run with OpenBLAS on one thread (:func:`discrepancy.kernel.one_blas_thread`): the
diagnosis is single-threaded.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from plant_model.axis import Axis
from discrepancy import DataError, kernel
from discrepancy.confirm import confirm_axis_fmu
from discrepancy.apvsea import ApvseaRecord
from discrepancy.analysis import LARGE_QUANTILE, large, reversal_mask
from discrepancy.band import residual_band
from discrepancy.models import APVSEA
from discrepancy.confirm import confirm_fmu
from discrepancy.analysis import axis_masks, noise_estimate, summary
from discrepancy.checks import HELDOUT_FRACTION
from discrepancy.calibrate import Fit, Free, Problem, effective_samples, fit
from discrepancy.data import Log
from discrepancy.effects import RULES, Evidence, select
from discrepancy.models import AXIS
from discrepancy.replay import WINDOW_S, AxisRecord, window_length

ADEQUATE_RATIO = 1.5
MIN_EXCESS_EXPLAINED = 0.9


@dataclass
class Diagnosis:
    """Everything the report needs: records, fits, replays and the JSON-ready ``report``."""

    train: Any
    held: Any
    nominal: Any
    baseline: Fit
    extended: Fit
    replays: dict[str, Any]
    report: dict
    extra: dict = field(default_factory=dict)


@dataclass
class Steps:
    """What :func:`run_steps` finds (see the module doc)."""

    baseline: Fit
    extended: Fit
    ranking: list[Evidence]
    chosen: list[Evidence]
    verdict: str
    n_eff: float
    ratio: float
    explained_excess: float
    replays: dict[str, Any]


def split(log: Log, validation: Log | None, make: Callable[[Log, str], Any], length: int,
          window_s: float) -> tuple[Any, Any, str]:
    """Training and held-out records (``make(log, label)``) and where the gain is measured."""
    if validation is not None:
        if abs(validation.dt - log.dt) > 1e-3 * log.dt:
            raise DataError(f"{validation.path}: sampling step {validation.dt:g} s differs from "
                            f"{log.path}'s {log.dt:g} s")
        train, held = make(log, log.path), make(validation, validation.path)
        gain_on = f"validation log {validation.path}"
    else:
        cut = int(round(len(log) * (1.0 - HELDOUT_FRACTION)))
        train, held = make(log.segment(0, cut, log.path), log.path), make(log.segment(cut, len(log), log.path), log.path)
        gain_on = f"final {100 * HELDOUT_FRACTION:.0f} % of {log.path} (t >= {log['time'][cut]:g} s)"
    for rec in (train, held):
        if len(rec) < 4 * length:
            raise DataError(f"{rec.label}: {len(rec)} samples for this part, fewer than 4 windows of "
                            f"{length} samples ({window_s:g} s); record a longer log")
    return train, held, gain_on


#: Windows of the training record used to calibrate and rank (spread evenly over it); every
#: window enters only the final fit and the report, so that the cost is linear in the log
#: with a small slope.  APVSEA: 32 windows (8 s at the default window); axis: 128.
WINDOW_BUDGET = {"apvsea": 32, "axis": 128}
#: Evaluations of the final fit on every window (it starts at the budget's optimum).
FINAL_NFEV = 10


def budget_record(rec: Any, length: int, budget: int) -> Any:
    """``rec`` itself if it has at most ``budget`` windows, else a record of ``budget`` of its
    windows evenly spread (each window's samples kept whole; derived signals such as the
    velocity estimates and the noise floors are those of the whole record)."""
    W = len(rec) // length
    if W <= budget:
        return rec
    pick = np.unique(np.linspace(0, W - 1, budget).round().astype(int))
    idx = (pick[:, None] * length + np.arange(length)[None, :]).ravel()
    n = len(rec)

    def take(v):
        if isinstance(v, np.ndarray) and v.shape == (n,):
            return v[idx]
        if isinstance(v, dict) and all(isinstance(a, np.ndarray) and a.shape == (n,) for a in v.values()):
            return {k: a[idx] for k, a in v.items()}
        return v
    return dataclasses.replace(rec, **{f.name: take(getattr(rec, f.name)) for f in dataclasses.fields(rec)})


def run_steps(problem: Problem, nominal: Any, free: list[Free], train: Any, held: Any, length: int,
              noise: float) -> Steps:
    """Steps 1-4 of the module doc; ``noise`` is the noise std in the residual's unit.
    Calibration and ranking use :data:`WINDOW_BUDGET` windows (:func:`budget_record`); with
    a longer training record the baseline and the extended model are then refitted on every
    window (:data:`FINAL_NFEV` evaluations from the budget's optimum)."""
    sub = budget_record(train, length, WINDOW_BUDGET[problem.name])
    baseline = fit(problem, nominal, free, [nominal.params[f.name] for f in free], sub, length)
    n_eff = effective_samples(problem.replay(baseline.model, sub, length).residual)
    extended, ext_free, ranking, chosen = select(problem, baseline, free, sub, length, n_eff, noise, ADEQUATE_RATIO,
                                                 anchors=(nominal,))
    if sub is not train:
        baseline = fit(problem, baseline.model, free, [baseline.values[f.label] for f in free], train, length,
                       max_nfev=FINAL_NFEV)
        extended = (fit(problem, extended.model, ext_free, [extended.values[f.label] for f in ext_free], train,
                        length, max_nfev=FINAL_NFEV) if chosen else baseline)
    base_rep = problem.replay(baseline.model, train, length)
    if sub is not train:
        n_eff = effective_samples(base_rep.residual)
        for ev in chosen:       # the causes' parameters as the final fit has them
            for f in ext_free:
                if f.effect is not None and f.name in ev.params:
                    ev.params[f.name] = extended.values[f.label]
                    ev.sigma[f.name] = extended.sigma[f.label] * np.sqrt(extended.n / n_eff)
    ratio = baseline.rmse / max(noise, 1e-300)
    adequate = ratio <= ADEQUATE_RATIO
    if adequate:
        extended, chosen = baseline, []
    noise_rss = baseline.n * noise ** 2
    excess = max(baseline.rss - noise_rss, 1e-300)
    explained_excess = float((baseline.rss - extended.rss) / excess)
    reps = {"baseline_train": base_rep, "extended_train": problem.replay(extended.model, train, length),
            "baseline_held": problem.replay(baseline.model, held, length),
            "extended_held": problem.replay(extended.model, held, length)}
    rmse_base, rmse_ext = reps["baseline_held"].rmse, reps["extended_held"].rmse
    gain_pct = 100.0 * (1.0 - rmse_ext / rmse_base) if rmse_base > 0 else 0.0
    if adequate:
        verdict = "none"
    elif chosen and explained_excess >= MIN_EXCESS_EXPLAINED and gain_pct > 0.0:
        verdict = "explained"
    else:
        verdict = "unknown"
    return Steps(baseline, extended, ranking, chosen, verdict, n_eff, ratio, explained_excess, reps)


def common_report(model: str, s: Steps, train: Any, held: Any, length: int, gain_on: str) -> dict:
    """The keys both models' reports share (``baseline``/``extended`` get their summaries later)."""
    rmse_base, rmse_ext = s.replays["baseline_held"].rmse, s.replays["extended_held"].rmse
    return {
        "model": model,
        "verdict": s.verdict,
        "data": {"train": train.label, "train_samples": len(train), "held_out_samples": len(held),
                 "dt_s": train.dt, "window_s": length * train.dt, "windows_train": len(train) // length,
                 "windows_calibration": min(len(train) // length, WINDOW_BUDGET[model])},
        "n_eff": s.n_eff,
        "candidates": [e.to_json() for e in s.ranking],
        "causes": [e.to_json() for e in s.chosen] if s.verdict == "explained" else [],
        "partial_causes": [e.to_json() for e in s.chosen] if s.verdict == "unknown" else [],
        "selected": [e.effect for e in s.chosen],
        "gain": {"on": gain_on, "rmse_baseline": rmse_base, "rmse_extended": rmse_ext,
                 "rmse_reduction_pct": 100.0 * (1.0 - rmse_ext / rmse_base) if rmse_base > 0 else 0.0},
        "rules": {"adequate_ratio": ADEQUATE_RATIO, "min_excess_explained": MIN_EXCESS_EXPLAINED, **RULES},
    }


def _record(log: Log, label: str) -> AxisRecord:
    return AxisRecord.from_arrays(label, log["u"], log["y"], log.dt)


@kernel.single_threaded
def diagnose_axis(log: Log, nominal: Axis, validation: Log | None = None,
                  window_s: float = WINDOW_S, confirm: bool = True) -> Diagnosis:
    """Run steps 1-4 (module doc) on ``log`` with the rig's ``nominal`` axis.  With
    ``confirm``, the extended axis is re-run through ``APVSEA_Axis.fmu`` with our master
    (:func:`discrepancy.confirm.confirm_axis_fmu`)."""
    L = window_length(log.dt, window_s)
    train, held, gain_on = split(log, validation, _record, L, window_s)
    p0 = nominal.params
    free = [Free(None, "m", p0["m"]), Free(None, "c", p0["c"] if p0["c"] > 0 else p0["m"] / window_s)]
    if p0["k"] > 0:
        free.append(Free(None, "k", p0["k"]))
    noise, method, detail = noise_estimate(train.y)
    s = run_steps(AXIS, nominal, free, train, held, L, noise)
    infl = np.sqrt(s.baseline.n / s.n_eff)
    rep = s.replays
    report = common_report("axis", s, train, held, L, gain_on)
    report.update({
        "noise_rms": noise,
        "noise_floor": {"y": {"value": noise, "method": method, **detail}},
        "nominal": {"params": dict(nominal.params),
                    "rmse_train": AXIS.replay(nominal, train, L).rmse, "rmse": AXIS.replay(nominal, held, L).rmse},
        "baseline": {"params": dict(s.baseline.model.params),
                     "sigma": {k: v * infl for k, v in s.baseline.sigma.items()},
                     "rmse_train": s.baseline.rmse, "ratio_to_noise": s.ratio,
                     **summary(rep["baseline_held"], held.dt, axis_masks(held)),
                     "train": summary(rep["baseline_train"], train.dt, axis_masks(train))},
        "extended": {"params": dict(s.extended.model.params), "effects": s.extended.model.effects,
                     "rmse_train": s.extended.rmse, "excess_variance_explained": s.explained_excess,
                     **summary(rep["extended_held"], held.dt, axis_masks(held))},
    })
    if confirm:
        report["fmu"] = confirm_axis_fmu(s.extended.model, held)
    return Diagnosis(train, held, nominal, s.baseline, s.extended, rep, report)


#: APVSEA parameters calibrated by default, with their bounds relative to the rig's value.
#: ``W`` and ``l_c`` enter the model only as the gravity torque ``W l_c``: ``W`` is fitted with
#: ``l_c`` held (the product is what the data determine).  The transmissions ``beta`` (screw
#: lead) and ``alpha`` (pulley radius) are held: geometry known to about 0.1 % (the
#: supervisor's own ``delta_beta``, ``delta_alpha``), and with ``x`` measured in metres they
#: would only trade against the sensor scales.  With the torque known in N m and all three
#: readings, the remaining seven are identifiable one by one (the motor balance gives
#: ``J_m``, ``b_m`` and ``beta (k x + b x')``, the link balance ``I_o``, ``b_o``, ``W l_c``).
APVSEA_CALIBRATED = ("J_m", "b_m", "k", "b", "I_o", "b_o", "W")
APVSEA_BOUNDS = (0.1, 10.0)


def apvsea_record(params: dict) -> Callable[[Log, str], Any]:
    return lambda log, label: ApvseaRecord.from_columns(label, log.columns, log.dt, params)


def apvsea_masks(rec: Any) -> dict[str, np.ndarray]:
    """Regions of an APVSEA record: link-velocity reversals, large spring deflection
    ``|x|``, large link angle ``|theta_o|``, large link speed ``|omega_o|``."""
    return {"velocity_reversals": reversal_mask(rec.w_o, rec.dt), "large_deflection": large(rec.y["x"]),
            "large_angle": large(rec.y["theta_o"]),
            "large_speed": np.abs(rec.w_o) > np.quantile(np.abs(rec.w_o), LARGE_QUANTILE)}


def channel_summaries(rep: Any, rec: Any) -> dict:
    """Per channel (its SI unit) RMSE, fit %, regions, spectral peak."""
    masks = apvsea_masks(rec)
    return {c: summary(r, rec.dt, masks) for c, r in rep.channels.items()}


@kernel.single_threaded
def diagnose_apvsea(log: Log, nominal: Any, validation: Log | None = None, window_s: float = WINDOW_S,
                    rig: dict | None = None, confirm: bool = True) -> Diagnosis:
    """Steps 1-4 (module doc) on an APVSEA ``log`` with the rig's ``nominal``
    :class:`discrepancy.apvsea.Model`; ``rig`` the rig file's raw entries (kept in the
    extended parameter file).  With ``confirm``, the extended model is re-simulated through
    the plant FMU with our master (:mod:`discrepancy.confirm`).  The supervisor's residual
    band on the held-out data is measured by :mod:`discrepancy.band`."""
    L = window_length(log.dt, window_s)
    train, held, gain_on = split(log, validation, apvsea_record(nominal.params), L, window_s)
    lo, hi = APVSEA_BOUNDS
    free = []
    for name in APVSEA_CALIBRATED:
        v = nominal.params[name]
        if v > 0.0:
            free.append(Free(None, name, v, low=lo * v, high=hi * v))
    s = run_steps(APVSEA, nominal, free, train, held, L, 1.0)
    infl = np.sqrt(s.baseline.n / s.n_eff)
    rep = s.replays
    nominal_held = APVSEA.replay(nominal, held, L)
    report = common_report("apvsea", s, train, held, L, gain_on)
    per = {name: channel_summaries(rep[name], held if name.endswith("held") else train) for name in rep}
    nom = channel_summaries(nominal_held, held)

    def rmse(ch):
        return {c: v["rmse"] for c, v in ch.items()}

    report["gain"].update({
        "unit": "noise-weighted RMSE over theta_m, theta_o, x (1 = noise floor)",
        "channels": {c: {"rmse_baseline": per["baseline_held"][c]["rmse"], "rmse_extended": per["extended_held"][c]["rmse"],
                         "rmse_reduction_pct": 100.0 * (1.0 - per["extended_held"][c]["rmse"]
                                                        / max(per["baseline_held"][c]["rmse"], 1e-300))}
                     for c in per["baseline_held"]}})
    floors = {c: noise_estimate(train.y[c]) for c in train.noise}
    report.update({
        "noise_rms": dict(train.noise),
        "noise_floor": {c: {"value": train.noise[c], "method": m if train.noise[c] == v else "quantisation (q / sqrt 12)",
                            **d} for c, (v, m, d) in floors.items()},
        "units": {"theta_m": "rad", "theta_o": "rad", "x": "m"},
        "nominal": {"params": {n: nominal.params[n] for n in APVSEA_CALIBRATED},
                    "rmse": rmse(nom), "rmse_weighted": nominal_held.rmse},
        "baseline": {"params": {f.name: s.baseline.model.params[f.name] for f in free},
                     "calibrated": [f.name for f in free],
                     "sigma": {k: v * infl for k, v in s.baseline.sigma.items()},
                     "rmse": rmse(per["baseline_held"]), "rmse_weighted": rep["baseline_held"].rmse,
                     "rmse_train_weighted": s.baseline.rmse, "ratio_to_noise": s.ratio,
                     "channels": per["baseline_held"], "train": {"channels": per["baseline_train"]}},
        "extended": {"params": {f.name: s.extended.model.params[f.name] for f in free},
                     "effects": s.extended.model.effects,
                     "rmse": rmse(per["extended_held"]), "rmse_weighted": rep["extended_held"].rmse,
                     "rmse_train_weighted": s.extended.rmse, "excess_variance_explained": s.explained_excess,
                     "channels": per["extended_held"]},
    })
    extra = {"rig": dict(rig or {}), "params_file": s.extended.model.to_file(rig)}
    report["band"] = residual_band(held, nominal, s.baseline.model, s.extended.model)
    if confirm:
        report["fmu"] = confirm_fmu(s.extended.model, held, extra["params_file"])
    return Diagnosis(train, held, nominal, s.baseline, s.extended, rep, report, extra)
