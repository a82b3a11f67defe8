"""The two models the workflow diagnoses, as :class:`~discrepancy.calibrate.Problem` objects:
how to set their parameters, their declared ranges, their windowed replay and their library
of candidate effects.  Everything else (calibration, ranking, verdict, report) is shared.

* :data:`AXIS`: :class:`plant_model.axis.Axis` replayed by :mod:`discrepancy.replay`;
* :data:`APVSEA`: the APVSEA plant (:mod:`plant_model.parameters`, effects of
  :mod:`plant_model.effects`) replayed by :mod:`discrepancy.apvsea`, batched.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.signal import savgol_filter

from plant_model import axis as axis_model
from plant_model import effects as plant_effects
from plant_model.parameters import BY_NAME as PLANT_BY_NAME
from discrepancy import apvsea
from discrepancy.calibrate import Free
from discrepancy.effects import Candidate
from discrepancy.replay import AxisRecord, replay_axis


#: Savitzky-Golay window [samples] (cubic) of the derivatives in :func:`coulomb_ls`.
LS_SG_SAMPLES = 51


def coulomb_ls(rec: AxisRecord, model: axis_model.Axis) -> float:
    """Coulomb friction [N] of the inverse model ``gain u = m y'' + c y' + k y + Fc sign(y') + F0``
    fitted by linear least squares (the EMPS benchmark's IDIM-LS) on the samples moving faster
    than 0.1 ``rms(v)``, derivatives by a cubic Savitzky-Golay filter; ``|Fc|``, or 0 when no
    sample moves."""
    n = min(LS_SG_SAMPLES, len(rec.y) - (1 - len(rec.y) % 2))
    v = savgol_filter(rec.y, n, 3, deriv=1, delta=rec.dt)
    a = savgol_filter(rec.y, n, 3, deriv=2, delta=rec.dt)
    f = model.params["gain"] * savgol_filter(rec.u, n, 3)
    moving = np.abs(v) > 0.1 * np.sqrt(np.mean(v ** 2))
    if np.count_nonzero(moving) < 8:
        return 0.0
    cols = np.column_stack([a, v, rec.y, np.sign(v), np.ones_like(v)])[moving]
    theta = np.linalg.lstsq(cols, f[moving], rcond=None)[0]
    return abs(float(theta[3]))


class AxisProblem:
    """The single axis ``m y'' + c y' + k y = gain u`` and its effects."""

    name = "axis"
    batched = False

    def bounds(self, free: Free) -> tuple[float, float]:
        decl = (axis_model.BY_NAME[free.name] if free.effect is None
                else axis_model.EFFECTS[free.effect].by_name[free.name])
        return free.narrowed(decl.low, decl.high)

    def with_values(self, model: axis_model.Axis, free: Sequence[Free], values) -> axis_model.Axis:
        params = dict(model.params)
        effects = {k: dict(v) for k, v in model.effects.items()}
        for f, val in zip(free, values):
            if f.effect is None:
                params[f.name] = float(val)
            else:
                effects.setdefault(f.effect, {})[f.name] = float(val)
        return axis_model.Axis.from_dict(params, effects)

    def switch_on(self, model: axis_model.Axis, cand: Candidate, values: dict) -> axis_model.Axis:
        return model.with_effects({cand.effect: values})

    def replay(self, model: axis_model.Axis, rec: AxisRecord, length: int):
        return replay_axis(model, rec, length)

    def residuals(self, models, rec: AxisRecord, length: int) -> list[np.ndarray]:
        return [replay_axis(m, rec, length).residual.ravel() for m in models]

    def candidates(self, rec: AxisRecord, model: axis_model.Axis) -> list[Candidate]:
        """The library's candidates, scaled to the record: force scale ``std(gain u)`` [N],
        position scale ``max|y|`` [m], travel ``ptp(y)`` [m], speed ``rms(v)`` [m/s]."""
        fs = max(float(np.std(model.params["gain"] * rec.u)), 1e-12)
        ymax = max(float(np.max(np.abs(rec.y))), 1e-12)
        travel = max(float(np.ptp(rec.y)), 1e-12)
        vrms = max(float(np.sqrt(np.mean(rec.v ** 2))), 1e-12)
        umax = max(float(np.max(np.abs(rec.u))), 1e-12)
        dt = rec.dt
        loc = {name: e.location for name, e in axis_model.EFFECTS.items()}
        return [
            Candidate("coulomb_friction", loc["coulomb_friction"],
                      (Free("coulomb_friction", "Fc", fs),
                       Free("coulomb_friction", "v_s", 0.01 * vrms, low=1e-4 * vrms, high=0.3 * vrms)),
                      # v_s (the speed below which the sign is smoothed) is fitted too: held at
                      # one value, a friction sharper than it left its mismatch at every
                      # reversal, which a backlash then mopped up as a spurious second cause
                      # starts: 0.05 fs and the inverse model's least-squares friction
                      # (coulomb_ls); the windowed replay of a sticking axis is rough in Fc (a
                      # friction of 0.85 fs, 8 N on a 6 kg axis, was fitted from 0.05 fs into a
                      # local minimum at 4.9 N and came out "unknown"), the regression is not
                      {"dFc": 0.0}, tuple({"Fc": a, "v_s": f * vrms} for a in (0.05 * fs, coulomb_ls(rec, model))
                                          for f in (0.01, 0.001)), ("Fc",),
                      # fitted from the calibrated model and from the rig's values: the rigid
                      # calibration mimics a large friction by the mass and damping (8 N on a
                      # 6 kg, 15 N s/m axis: 21 kg, 49 N s/m), and from there the fit stalled;
                      # from the rig's alone, EMPS's friction and offset came out "unknown"
                      both_origins=True),
            Candidate("offset", loc["offset"], (Free("offset", "F0", fs),), {}, ({"F0": 0.0},), ("F0",)),
            Candidate("cubic_stiffness", loc["cubic_stiffness"], (Free("cubic_stiffness", "k3", fs / ymax ** 3),),
                      {}, ({"k3": 0.0},), ("k3",)),
            Candidate("backlash", loc["backlash"], (Free("backlash", "width", 1e-3 * travel, high=0.05 * travel),),
                      {}, tuple({"width": f * travel} for f in (0.0, *np.geomspace(1e-4, 2e-2, 10))), ("width",),
                      per_window=1),
            Candidate("sensor_delay", loc["sensor_delay"], (Free("sensor_delay", "tau", dt, high=50 * dt),), {},
                      tuple({"tau": f * dt} for f in (0.0, 0.5, 1, 2, 4, 8, 16)), ("tau",)),
            Candidate("torque_saturation", loc["torque_saturation"],
                      (Free("torque_saturation", "u_max", umax, high=umax),), {},
                      tuple({"u_max": float(np.quantile(np.abs(rec.u), q))}
                            for q in (0.5, 0.7, 0.8, 0.9, 0.95, 0.99)), (),
                      active_fraction=lambda p: float(np.mean(np.abs(rec.u) > p["u_max"]))),
        ]


class ApvseaProblem:
    """The APVSEA plant: every parameter is a plant parameter name; effects are switched on
    by their parameters (``tau_c_link``, ``F_c_screw``, ``k3``, ``backlash``, ``pot_delay``,
    ``tau_max``); the replay is batched (:func:`discrepancy.apvsea.replay_apvsea`)."""

    name = "apvsea"
    batched = True
    #: Candidates are ranked on fits to this relative tolerance and number of evaluations;
    #: the selected one is then refitted to the default 1e-6 (the rules' margins are far
    #: wider than the difference).
    candidate_tol = 1e-4
    candidate_nfev = 20
    #: Every candidate is calibrated from the rig's values, as the nominal model was: the
    #: rigid calibration can wander far to mimic a missing effect (the link inertia tenfold
    #: for a screw friction in a 20 s log), and from there the effect's fit stalls.
    from_anchor = True

    def bounds(self, free: Free) -> tuple[float, float]:
        decl = PLANT_BY_NAME[free.name]
        low = max(decl.low, 1e-6 * free.scale) if decl.low_open else decl.low
        return free.narrowed(low, decl.high)

    def with_values(self, model: apvsea.Model, free: Sequence[Free], values) -> apvsea.Model:
        return model.with_values({f.name: float(v) for f, v in zip(free, values)})

    def switch_on(self, model: apvsea.Model, cand: Candidate, values: dict) -> apvsea.Model:
        return model.with_values(values)

    def replay(self, model: apvsea.Model, rec: apvsea.ApvseaRecord, length: int) -> apvsea.MultiReplay:
        return apvsea.replay_apvsea([model], rec, length)[0]

    def residuals(self, models, rec: apvsea.ApvseaRecord, length: int) -> list[np.ndarray]:
        """Flat replay residuals; the replay of a single model keeps its starts
        (:class:`discrepancy.apvsea.Starts`) for :meth:`tangents` at the same point."""
        if len(models) == 1:
            rep, self._starts = apvsea.replay_with_starts(models[0], rec, length)
            return [rep.residual.ravel()]
        return [r.residual.ravel() for r in apvsea.replay_apvsea(list(models), rec, length)]

    def tangents(self, model: apvsea.Model, perturbed, rec: apvsea.ApvseaRecord, length: int):
        """Flat first-order residual change from ``model`` to each of ``perturbed``
        (:func:`discrepancy.apvsea.replay_tangents`), or ``None``.  Where the last single-model
        :meth:`residuals` call replayed this very model (the fit evaluates the residual, then
        the Jacobian, at the same point), only the perturbed models are simulated, from its
        kept starts (:func:`discrepancy.apvsea.tangents_at`: the same numbers)."""
        starts = getattr(self, "_starts", None)
        if starts is not None and starts.matches(model, rec, length):
            got = apvsea.tangents_at(starts, perturbed)
            return None if got is None else [t.ravel() for t in got]
        got = apvsea.replay_tangents(model, perturbed, rec, length)
        return None if got is None else [t.ravel() for t in got[1]]

    def candidates(self, rec: apvsea.ApvseaRecord, model: apvsea.Model) -> list[Candidate]:
        """One candidate per effect and location of :data:`plant_model.effects.EFFECTS`, scaled to
        the record: motor torque scale ``std(tau_m)`` [N m] (at the nut ``/ beta`` [N]), link
        torque scale ``W l_c`` [N m], compression ``max|x|`` [m].  ``omega_s`` (Coulomb) and
        ``k_belt`` (backlash) stay at the rig's values: they shape the effect, the data do not
        pin them."""
        p = model.params
        tm = max(float(np.std(rec.tau)), 1e-12)
        to = max(p["W"] * p["l_c"], 1e-12)
        xmax = max(float(np.max(np.abs(rec.y["x"]))), 1e-9)
        tmax = max(float(np.max(np.abs(rec.tau))), 1e-12)
        tmed = float(np.median(np.abs(rec.tau)))
        dt = rec.dt
        spec = {
            "tau_c_link": lambda loc: Candidate(
                "coulomb_friction", loc, (Free("coulomb_friction", "tau_c_link", 0.05 * to),), {},
                tuple({"tau_c_link": f * to} for f in (0.0, 0.01, 0.03, 0.1)), ("tau_c_link",)),
            "F_c_screw": lambda loc: Candidate(
                "coulomb_friction", loc, (Free("coulomb_friction", "F_c_screw", 0.1 * tm / p["beta"]),), {},
                tuple({"F_c_screw": f * tm / p["beta"]} for f in (0.0, 0.03, 0.1, 0.3)), ("F_c_screw",)),
            "k3": lambda loc: Candidate(
                "cubic_stiffness", loc, (Free("cubic_stiffness", "k3", 0.1 * p["k"] / xmax ** 2),), {},
                tuple({"k3": f * p["k"] / xmax ** 2} for f in (0.0, 0.1, 0.3, 1.0)), ("k3",)),
            "backlash": lambda loc: Candidate(
                "backlash", loc, (Free("backlash", "backlash", 1e-3, high=0.1),), {},
                # the residual is V-shaped in the width (from the true nominal values: 6x the
                # noise at half or 1.5 times the width, 1x at it), not smooth at its bottom:
                # a dense grid of starts; fitted from the rig's values (from_anchor), as the
                # rigid calibration may have bent the spring and damper to mimic the play
                tuple({"backlash": w} for w in np.geomspace(1e-4, 3e-2, 16)), ("backlash",), per_window=1,
                from_anchor=True),
            "pot_delay": lambda loc: Candidate(
                "sensor_delay", loc, (Free("sensor_delay", "pot_delay", dt, high=50 * dt),), {},
                tuple({"pot_delay": f * dt} for f in (0.0, 0.5, 1, 2, 4, 8, 16)), ("pot_delay",)),
            "tau_max": lambda loc: Candidate(
                # a limit below the median command would not be a saturation (and the start-up
                # transient can make max|tau_m| many times the working torque)
                "torque_saturation", loc, (Free("torque_saturation", "tau_max", tmax, low=tmed, high=tmax),),
                {}, tuple({"tau_max": float(np.quantile(np.abs(rec.tau), q))} for q in (0.7, 0.8, 0.9, 0.95, 0.99)),
                (), active_fraction=lambda v: float(np.mean(np.abs(rec.tau) > v["tau_max"]))),
        }
        return [spec[e.params[0]](e.location) for e in plant_effects.EFFECTS]


AXIS = AxisProblem()
APVSEA = ApvseaProblem()
