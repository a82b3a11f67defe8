"""How much tighter the supervisor's fault-free residual band becomes with a better model.

The supervisor's residuals r1..r4 (:class:`rfdi_fmu.residuals.Residuals`: the ARRs derived
from the bond graph, ARR1/ARR4 through the filter ``H(s)``) are evaluated on the held-out
record with the measured torque command, for three models: the rig's nominal parameters, the
calibrated nominal ones, and the extended model.  The supervisor's ARRs are those of the
nominal plant (effects off), so for the extended model each ARR gets the named effect's term,
computed from the generated state equations rather than written again:

* ARR1 (link torque balance) ``+= H[I_o (f_omega_o^ext - f_omega_o^nom)]`` and ARR4 (motor
  torque balance) ``+= H[J_m (f_omega_m^ext - f_omega_m^nom)]``, ``f`` the rigid-belt state
  derivative (:func:`plant_model._equations_np.rhs_rigid`) at the measured state
  (encoder angles at mid-count, Savitzky-Golay speeds, the potentiometer's compression) with the applied torque (saturated for
  the extended model): Coulomb friction, cubic stiffness, torque saturation;
* potentiometer delay ``d``: the encoders and the torque are delayed by ``d`` before the
  residuals, so that all channels are aligned (causal);
* backlash ``w``: ARR2 ``k (beta theta_m - alpha theta_o - x)`` and ARR3 ``theta_m - gamma theta_o``
  lose the part of ``delta = beta theta_m - alpha theta_o - x`` that lies inside the play,
  ``clip(delta, -alpha w / 2, alpha w / 2)``.

Reported per ARR: the p99 and the peak of ``|r|`` after :data:`WARMUP_S` (filter start), and
their reductions in % (calibrated against rig nominal; extended against calibrated and
against rig nominal).
"""
from __future__ import annotations

import numpy as np

from rfdi_fmu._arrs import UNITS
from rfdi_fmu.differentiator import Differentiator
from rfdi_fmu.residuals import ARRS, Residuals
from rfdi_fmu.settings import resolve as supervisor_params
from discrepancy.apvsea import RHS, Model, parameter_tuple

#: Samples of the held-out record skipped while the residual filters start [s].
WARMUP_S = 0.25


def _shift(signal: np.ndarray, lag: float) -> np.ndarray:
    """``signal(t - lag dt)`` by linear interpolation; the first value is held before the start."""
    n = np.arange(len(signal), dtype=float)
    return np.interp(n - lag, n, signal)


def residuals(rec, model: Model, effects: bool = False) -> np.ndarray:
    """Supervisor residuals ``(4, N)`` on ``rec`` with ``model``'s nominal parameters, and with
    its effects' terms (module doc) if ``effects``."""
    p = model.params
    sup = supervisor_params({k: p[k] for k in p if k != "seed"})
    res = Residuals(sup, rec.dt)
    th_m, th_o, x = rec.y["theta_m"], rec.y["theta_o"], rec.y["x"]
    applied = np.concatenate([[rec.tau[0]], rec.tau[:-1]])      # the command that acted over the last period
    w_m, w_o = rec.w_m, rec.w_o
    lag = p["pot_delay"] / rec.dt if effects else 0.0
    if lag > 0.0:
        th_m, th_o, applied, w_m, w_o = (_shift(s, lag) for s in (th_m, th_o, applied, w_m, w_o))
    out = np.empty((len(ARRS), len(th_m)))
    for i in range(len(th_m)):
        out[:, i] = res.update(th_m[i], th_o[i], x[i], applied[i])
    if not effects:
        return out
    nominal = model.with_values({n: 0.0 for n in ("tau_c_link", "F_c_screw", "k3", "tau_max", "backlash",
                                                  "pot_delay")})
    rigid = model.with_values({"backlash": 0.0, "pot_delay": 0.0})
    X = [th_m, w_m, th_o, w_o, x, np.zeros_like(th_m)]
    tmax = p["tau_max"]
    f_ext = RHS["rigid"](X, (np.clip(applied, -tmax, tmax) if tmax > 0 else applied, 0.0, 0.0, 0.0, 0.0), parameter_tuple([rigid], 1))
    f_nom = RHS["rigid"](X, (applied, 0.0, 0.0, 0.0, 0.0), parameter_tuple([nominal], 1))
    cutoff = sup["fdi_cutoff"]
    for arr, state, inertia in ((0, 3, p["I_o"]), (3, 1, p["J_m"])):
        delta = inertia * (np.asarray(f_ext[state]) - np.asarray(f_nom[state]))
        if np.any(delta != 0.0):
            h = Differentiator(3, cutoff, rec.dt, ("foh",))
            out[arr] += np.array([h.step([d])[0, 0] for d in delta])
    if p["backlash"] > 0.0:
        delta = p["beta"] * th_m - p["alpha"] * th_o - x
        half = 0.5 * p["alpha"] * p["backlash"]
        inside = np.clip(delta, -half, half)
        out[1] -= p["k"] * inside
        out[2] -= inside / p["beta"]
    return out


def residual_band(rec, rig_nominal: Model, calibrated: Model, extended: Model) -> dict:
    """Per ARR p99 / peak ``|r|`` of the three models on ``rec`` and the reductions (module doc)."""
    skip = int(round(WARMUP_S / rec.dt))
    runs = {"rig_nominal": residuals(rec, rig_nominal), "calibrated": residuals(rec, calibrated),
            "extended": residuals(rec, extended, effects=True)}
    out = {"warmup_s": WARMUP_S, "arrs": {}}
    for i, name in enumerate(ARRS):
        stats = {k: {"p99": float(np.quantile(np.abs(r[i, skip:]), 0.99)), "peak": float(np.max(np.abs(r[i, skip:])))}
                 for k, r in runs.items()}

        def red(a, b, key):
            return 100.0 * (1.0 - stats[a][key] / stats[b][key]) if stats[b][key] > 0 else 0.0

        out["arrs"][name] = {"unit": UNITS[i], **stats,
                             "p99_reduction_pct": {"calibration": red("calibrated", "rig_nominal", "p99"),
                                                   "effects": red("extended", "calibrated", "p99"),
                                                   "total": red("extended", "rig_nominal", "p99")},
                             "peak_reduction_pct": {"calibration": red("calibrated", "rig_nominal", "peak"),
                                                    "effects": red("extended", "calibrated", "peak"),
                                                    "total": red("extended", "rig_nominal", "peak")}}
    return out
