"""Candidate effects: how each is fitted, and the evidence that it explains the residual.

Every effect of :data:`plant_model.axis.EFFECTS` is a candidate.  A candidate is fitted
jointly with the nominal parameters (and any effect already accepted), from the best of a
few starting values where its residual is not convex in the parameter (delay, play, limit).
The evidence against the current model:

* ``variance_explained``: fraction of the current training RSS removed;
* ``delta_aic`` / ``delta_bic``: ``N_eff ln(RSS_new / RSS_cur) + penalty`` with ``N_eff`` the
  effective number of independent residual samples (the residual is correlated in time) and
  the penalty counting the effect's parameters plus any unknown it adds per window;
* the fitted parameters with standard deviations inflated by ``sqrt(N / N_eff)``.

A candidate is accepted only if all :data:`RULES` hold: strong information-criterion
support, a material share of the residual, parameters distinguishable from "effect off",
and, for the saturation, a limit that is actually reached.  Nothing is accepted by default.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plant_model.axis import EFFECTS, Axis
from discrepancy.calibrate import Fit, Free, fit
from discrepancy.replay import Record, replay

RULES = {
    "max_delta_bic": -10.0,          # "very strong" evidence on the Kass-Raftery scale
    "min_variance_explained": 0.05,  # of the current model's training RSS
    "min_share_of_baseline": 0.01,   # of the calibrated nominal model's excess RSS over noise
    "min_z": 3.0,                    # |parameter| / sigma for parameters whose null is 0
    "min_saturated_fraction": 0.005, # share of samples with |u| > u_max
}


@dataclass(frozen=True)
class Candidate:
    """An effect with its fitted parameters, fixed parameters and starting points;
    ``per_window`` counts the extra unknowns it brings to every replay window (the
    backlash's unmeasured position in the play), penalised like parameters."""

    effect: str
    free: tuple[Free, ...]
    fixed: dict[str, float]
    starts: tuple[dict[str, float], ...]
    null_zero: tuple[str, ...]
    per_window: int = 0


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


def candidates(rec: Record, axis: Axis) -> list[Candidate]:
    """The library's candidates, scaled to the record: force scale ``std(gain u)`` [N],
    position scale ``max|y|`` [m], travel ``ptp(y)`` [m], speed ``rms(v)`` [m/s]."""
    fs = max(float(np.std(axis.params["gain"] * rec.u)), 1e-12)
    ymax = max(float(np.max(np.abs(rec.y))), 1e-12)
    travel = max(float(np.ptp(rec.y)), 1e-12)
    vrms = max(float(np.sqrt(np.mean(rec.v ** 2))), 1e-12)
    umax = max(float(np.max(np.abs(rec.u))), 1e-12)
    dt = rec.dt
    return [
        Candidate("coulomb_friction", (Free("coulomb_friction", "Fc", fs),),
                  # v_s: 1 % of the record's rms speed, sharp against the motion, smooth
                  # enough for the implicit integrator at the sample step
                  {"dFc": 0.0, "v_s": 0.01 * vrms}, ({"Fc": 0.05 * fs},), ("Fc",)),
        Candidate("offset", (Free("offset", "F0", fs),), {}, ({"F0": 0.0},), ("F0",)),
        Candidate("cubic_stiffness", (Free("cubic_stiffness", "k3", fs / ymax ** 3),), {},
                  ({"k3": 0.0},), ("k3",)),
        Candidate("backlash", (Free("backlash", "width", 1e-3 * travel, high=0.05 * travel),), {},
                  tuple({"width": f * travel} for f in (0.0, *np.geomspace(1e-4, 2e-2, 10))), ("width",),
                  per_window=1),
        Candidate("sensor_delay", (Free("sensor_delay", "tau", dt, high=50 * dt),), {},
                  tuple({"tau": f * dt} for f in (0.0, 0.5, 1, 2, 4, 8, 16)), ("tau",)),
        Candidate("torque_saturation", (Free("torque_saturation", "u_max", umax, high=umax),), {},
                  tuple({"u_max": float(np.quantile(np.abs(rec.u), q))}
                        for q in (0.5, 0.7, 0.8, 0.9, 0.95, 0.99)), ()),
    ]


def try_candidate(cand: Candidate, current: Fit, current_free: list[Free], rec: Record,
                  length: int, n_eff: float, baseline_excess: float) -> tuple[Fit, Evidence]:
    """Fit ``cand`` on top of ``current`` (all of ``current_free`` refitted too);
    ``baseline_excess`` [m^2] is the calibrated nominal model's RSS above the noise."""
    base = current.axis.with_effects({cand.effect: cand.fixed})
    best_start, best_rss = cand.starts[0], np.inf
    for start in cand.starts:
        r = replay(base.with_effects({cand.effect: {**cand.fixed, **start}}), rec, length).residual
        rss = float(np.sum(r * r))
        if rss < best_rss:
            best_start, best_rss = start, rss
    free = list(current_free) + list(cand.free)
    x0 = [current.values[f.label] for f in current_free] + [best_start[f.name] for f in cand.free]
    res = fit(base, free, x0, rec, length)
    infl = np.sqrt(res.n / n_eff)
    params = {f.name: res.values[f.label] for f in cand.free}
    sigma = {f.name: res.sigma[f.label] * infl for f in cand.free}
    ratio = max(res.rss, 1e-300) / max(current.rss, 1e-300)
    dp = len(cand.free) + cand.per_window * (len(rec) // length)
    ev = Evidence(cand.effect, EFFECTS[cand.effect].location, {**cand.fixed, **params}, sigma, res.rmse,
                  1.0 - ratio, n_eff * np.log(ratio) + 2 * dp, n_eff * np.log(ratio) + dp * np.log(n_eff),
                  False)
    if ev.delta_bic > RULES["max_delta_bic"]:
        ev.reasons.append(f"delta BIC {ev.delta_bic:.1f} > {RULES['max_delta_bic']}")
    if ev.variance_explained < RULES["min_variance_explained"]:
        ev.reasons.append(f"explains {100 * ev.variance_explained:.1f} % < "
                          f"{100 * RULES['min_variance_explained']:.0f} % of the residual variance")
    share = (current.rss - res.rss) / max(baseline_excess, 1e-300)
    if share < RULES["min_share_of_baseline"]:
        ev.reasons.append(f"removes only {100 * share:.2f} % of the nominal model's excess residual")
    for name in cand.null_zero:
        z = abs(params[name]) / max(sigma[name], 1e-300)
        if z < RULES["min_z"]:
            ev.reasons.append(f"{name} = {params[name]:.3g} +- {sigma[name]:.2g} is not distinguishable from 0")
    if cand.effect == "torque_saturation":
        frac = float(np.mean(np.abs(rec.u) > params["u_max"]))
        if frac < RULES["min_saturated_fraction"]:
            ev.reasons.append(f"the limit is reached by only {100 * frac:.2f} % of the samples")
    ev.accepted = not ev.reasons
    return res, ev


def select(baseline: Fit, baseline_free: list[Free], rec: Record, length: int, n_eff: float,
           noise: float, adequate_ratio: float,
           max_effects: int = 3) -> tuple[Fit, list[Free], list[Evidence], list[Evidence]]:
    """Greedy forward selection: add the accepted candidate with the lowest BIC, refit, repeat
    until none is accepted, the model is adequate (``rmse <= adequate_ratio * noise``, the
    noise std [m]) or ``max_effects`` are in.  Returns the final fit, its free parameters,
    the first-round ranking (best first) and the evidence of each selected effect."""
    excess = max(baseline.rss - baseline.n * noise ** 2, 1e-300)
    current, free = baseline, list(baseline_free)
    ranking: list[Evidence] = []
    chosen: list[Evidence] = []
    pool = candidates(rec, baseline.axis)
    for round_ in range(max_effects):
        trials = [(c, *try_candidate(c, current, free, rec, length, n_eff, excess)) for c in pool]
        trials.sort(key=lambda t: t[2].delta_bic)
        if round_ == 0:
            ranking = [t[2] for t in trials]
        ok = [t for t in trials if t[2].accepted]
        if not ok:
            break
        cand, current, ev = ok[0]
        chosen.append(ev)
        free += list(cand.free)
        pool = [c for c in pool if c.effect != cand.effect]
        if current.rmse <= adequate_ratio * noise:
            break
    return current, free, ranking, chosen
