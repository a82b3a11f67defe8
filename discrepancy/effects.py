"""Candidate effects: how each is fitted, and the evidence that it explains the residual.

Every effect of a model's library is a candidate (the model's problem lists them:
:mod:`discrepancy.models`, the axis's from :data:`plant_model.axis.EFFECTS`, the APVSEA's
from :data:`plant_model.effects.EFFECTS`).  A candidate is fitted
jointly with the nominal parameters (and any effect already accepted), from the best of a
few starting values where its residual is not convex in the parameter (delay, play, limit).
The evidence against the current model:

* ``variance_explained``: fraction of the current training RSS removed;
* ``delta_aic`` / ``delta_bic``: ``N_eff ln(RSS_new / RSS_cur) + penalty`` with ``N_eff`` the
  effective number of independent residual samples (the residual is correlated in time) and
  the penalty counting the effect's parameters plus any unknown it adds per window;
* the fitted parameters with standard deviations inflated by ``sqrt(N / N_eff)``.

A candidate is accepted only if all :data:`RULES` hold: strong information-criterion
support, a material share of the residual (5 % of the current training RSS, and 1 % of the
calibrated nominal model's excess over the noise unless the effect makes the model adequate:
a second effect that takes a much improved model down to the noise floor is not refused for
being small against the first, one that only mops up part of a small remainder is),
parameters distinguishable from "effect off",
and, for the saturation, a limit that is actually reached.  Nothing is accepted by default.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from discrepancy.calibrate import Fit, Free, Problem, fit

RULES = {
    "max_delta_bic": -10.0,          # "very strong" evidence on the Kass-Raftery scale
    "min_variance_explained": 0.05,  # of the current model's training RSS
    "min_share_of_baseline": 0.01,   # of the calibrated nominal model's excess RSS over noise,
                                     # unless the effect makes the model adequate
    "min_z": 3.0,                    # |parameter| / sigma for parameters whose null is 0
    "min_saturated_fraction": 0.005, # share of samples with |u| > u_max
}


@dataclass(frozen=True)
class Candidate:
    """An effect at a ``location`` with its fitted parameters, fixed parameters and starting
    points; ``per_window`` counts the extra unknowns it brings to every replay window (the
    backlash's unmeasured position in the play), penalised like parameters;
    ``active_fraction(params)``, if given, is the share of samples in which the fitted effect
    acts (the saturation's limit reached), checked against ``min_saturated_fraction``;
    ``from_anchor``: fit it from the anchors (see :func:`try_candidate`), not from the
    calibrated model; ``both_origins``: fit it from the calibrated model and from the anchors,
    and keep the fit of lower RSS."""

    effect: str
    location: str
    free: tuple[Free, ...]
    fixed: dict[str, float]
    starts: tuple[dict[str, float], ...]
    null_zero: tuple[str, ...]
    per_window: int = 0
    active_fraction: Callable[[dict], float] | None = None
    from_anchor: bool = False
    both_origins: bool = False

    @property
    def key(self) -> tuple[str, str]:
        return self.effect, self.location


@dataclass
class Evidence:
    """How well one candidate explains the current residual (see module doc)."""

    effect: str
    location: str
    params: dict[str, float]
    sigma: dict[str, float]
    rmse: float
    variance_explained: float
    delta_aic: float
    delta_bic: float
    accepted: bool
    reasons: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"effect": self.effect, "location": self.location, "params": self.params,
                "evidence": {"sigma": self.sigma, "rmse_train": self.rmse,
                             "variance_explained": self.variance_explained,
                             "delta_aic": self.delta_aic, "delta_bic": self.delta_bic,
                             "accepted": self.accepted, "reasons": self.reasons}}


def try_candidate(problem: Problem, cand: Candidate, current: Fit, current_free: list[Free], rec: Any,
                  length: int, n_eff: float, baseline_excess: float, anchors: tuple = (),
                  adequate_rmse: float = 0.0) -> tuple[Fit, Evidence]:
    """Fit ``cand`` on top of ``current`` (all of ``current_free`` refitted too);
    ``baseline_excess`` (squared residual units) is the calibrated nominal model's RSS above
    the noise; ``adequate_rmse`` the training RMSE at which a model is adequate.  The fit
    starts from the best of the candidate's starts on ``current``, or, for a candidate marked
    ``from_anchor`` when ``anchors`` are given, on them instead (models whose
    ``current_free`` values are the origin, e.g. the rig's nominal model: a calibration
    without the effect may have moved its parameters far to mimic it, away from the effect's
    basin, so the candidate is calibrated from where the nominal calibration started)."""
    calibrated = [(current.model, [current.values[f.label] for f in current_free])]
    if cand.both_origins and anchors:
        groups = [calibrated, [(a, [a.params[f.name] for f in current_free]) for a in anchors]]
    else:
        anchors = anchors if (cand.from_anchor or getattr(problem, "from_anchor", False)) else ()
        groups = [[(a, [a.params[f.name] for f in current_free]) for a in anchors] or calibrated]
    free = list(current_free) + list(cand.free)
    res = None
    for origins in groups:          # each group: its best start fitted; the lower RSS kept
        trials = [(problem.switch_on(model, cand, cand.fixed), values, start)
                  for model, values in origins for start in cand.starts]
        models = [problem.switch_on(problem.with_values(base, current_free, values), cand, {**cand.fixed, **start})
                  for base, values, start in trials]
        rss = [float(r @ r) for r in problem.residuals(models, rec, length)]
        base, values, best_start = trials[int(np.argmin(rss))]
        got = fit(problem, base, free, list(values) + [best_start[f.name] for f in cand.free], rec, length,
                  tol=getattr(problem, "candidate_tol", 1e-6), max_nfev=getattr(problem, "candidate_nfev", 40))
        if res is None or got.rss < res.rss:
            res = got
    infl = np.sqrt(res.n / n_eff)
    params = {f.name: res.values[f.label] for f in cand.free}
    sigma = {f.name: res.sigma[f.label] * infl for f in cand.free}
    ratio = max(res.rss, 1e-300) / max(current.rss, 1e-300)
    dp = len(cand.free) + cand.per_window * (len(rec) // length)
    ev = Evidence(cand.effect, cand.location, {**cand.fixed, **params}, sigma, res.rmse,
                  1.0 - ratio, n_eff * np.log(ratio) + 2 * dp, n_eff * np.log(ratio) + dp * np.log(n_eff),
                  False)
    if ev.delta_bic > RULES["max_delta_bic"]:
        ev.reasons.append(f"delta BIC {ev.delta_bic:.1f} > {RULES['max_delta_bic']}")
    if ev.variance_explained < RULES["min_variance_explained"]:
        ev.reasons.append(f"explains {100 * ev.variance_explained:.1f} % < "
                          f"{100 * RULES['min_variance_explained']:.0f} % of the residual variance")
    if baseline_excess > 0.0:
        share = (current.rss - res.rss) / baseline_excess
        if share < RULES["min_share_of_baseline"] and not res.rmse <= adequate_rmse:
            ev.reasons.append(f"removes only {100 * share:.2f} % of the nominal model's excess residual")
    else:
        ev.reasons.append("the calibrated nominal model has no residual above the noise")
    for name in cand.null_zero:
        z = abs(params[name]) / max(sigma[name], 1e-300)
        if z < RULES["min_z"]:
            ev.reasons.append(f"{name} = {params[name]:.3g} +- {sigma[name]:.2g} is not distinguishable from 0")
    if cand.active_fraction is not None:
        frac = cand.active_fraction(params)
        if frac < RULES["min_saturated_fraction"]:
            ev.reasons.append(f"the limit is reached by only {100 * frac:.2f} % of the samples")
    ev.accepted = not ev.reasons
    return res, ev


def select(problem: Problem, baseline: Fit, baseline_free: list[Free], rec: Any, length: int, n_eff: float,
           noise: float, adequate_ratio: float, max_effects: int = 3,
           anchors: tuple = ()) -> tuple[Fit, list[Free], list[Evidence], list[Evidence]]:
    """Greedy forward selection: add the accepted candidate with the lowest BIC, refit, repeat
    until none is accepted, the model is adequate (``rmse <= adequate_ratio * noise``, the
    noise std in the residual's unit) or ``max_effects`` are in.  Returns the final fit, its
    free parameters, the first-round ranking (best first) and the evidence of each selected
    effect (its parameters and uncertainties those of the final fit, its other evidence that
    of the round in which it was selected).  ``anchors`` (see :func:`try_candidate`) serve
    the first round only."""
    excess = max(baseline.rss - baseline.n * noise ** 2, 0.0)
    current, free = baseline, list(baseline_free)
    ranking: list[Evidence] = []
    chosen: list[tuple[Candidate, Evidence]] = []
    pool = problem.candidates(rec, baseline.model)
    for round_ in range(max_effects):
        trials = [(c, *try_candidate(problem, c, current, free, rec, length, n_eff, excess,
                                     anchors if round_ == 0 else (), adequate_ratio * noise)) for c in pool]
        trials.sort(key=lambda t: t[2].delta_bic)
        if round_ == 0:
            ranking = [t[2] for t in trials]
        ok = [t for t in trials if t[2].accepted]
        if not ok:
            break
        cand, current, ev = ok[0]
        free += list(cand.free)
        if hasattr(problem, "candidate_tol"):     # ranked on a looser fit: finish it
            current = fit(problem, current.model, free, [current.values[f.label] for f in free], rec, length)
            ev.params.update({f.name: current.values[f.label] for f in cand.free})
            ev.sigma.update({f.name: current.sigma[f.label] * np.sqrt(current.n / n_eff) for f in cand.free})
            ev.rmse = current.rmse
        chosen.append((cand, replace(ev, params=dict(ev.params), sigma=dict(ev.sigma), reasons=list(ev.reasons))))
        pool = [c for c in pool if c.key != cand.key]
        if current.rmse <= adequate_ratio * noise:
            break
    for cand, ev in chosen:       # every selected effect's parameters as the final model has them
        ev.params.update({f.name: current.values[f.label] for f in cand.free})
        ev.sigma.update({f.name: current.sigma[f.label] * np.sqrt(current.n / n_eff) for f in cand.free})
    return current, free, ranking, [ev for _, ev in chosen]
