"""Sign, unit and offset conventions of a measured log, checked against the model's own
relations before anything is fitted.

A log from another rig may carry a channel mirrored, in other units or shifted; a fit would
then bend every parameter to mimic it (a mirrored ``x`` made ``k`` 8 times too large).  Each
check names the channel and the ``--map`` expression (:func:`discrepancy.data.parse_expr`)
that restores the convention of ``../shared/DESIGN.md``:

APVSEA (nominal parameters ``beta``, ``alpha`` of the rig):

* magnitude: ``theta_o`` / ``theta_ref`` beyond one turn are degrees, ``x`` beyond 0.1 m
  millimetres (:data:`UNIT_LIMITS`);
* kinematics: the transmission makes ``x = beta theta_m - alpha theta_o`` exact (up to the
  belt's play and the sensors' resolution).  Every combination of ``x`` mirrored or in mm,
  ``theta_o`` mirrored or in degrees, ``theta_m`` in degrees is scored by the rms of
  ``x - beta theta_m + alpha theta_o`` about its mean, relative to the rms of its two sides; a combination that makes it
  :data:`PLAIN_FACTOR` times smaller than the log as read is a convention error;
* offset: a constant left in that relation, :data:`PLAIN_FACTOR` times its scatter, is a zero
  offset of ``x``, ``theta_o`` or ``theta_m``: the one whose correction best fits the two
  torque balances with the rig's parameters (a ``theta_o`` offset moves the gravity torque
  ``W l_c sin theta_o``, an ``x`` offset the spring force, a ``theta_m`` offset neither);
* torque sign: ``tau_m`` against ``J_m theta_m'' + b_m theta_m' + beta (k x + b x')``.

Axis: ``gain u`` against ``m y'' + c y' + k y`` of the rig: a negative regression
coefficient is a mirrored ``u``, a coefficient beyond a decade a scaled one: ``u``, or ``y``
in mm (or um) when ``|y|`` also exceeds :data:`AXIS_Y_LIMIT` (a position of 246 "m" logged
in mm made ``m y''`` 728 times ``u``, and rescaling ``u`` left a travel no backlash range
allows).  The scale is measured against the rig's ``m``, ``c``, ``k``, ``gain``: without a
rig file it means nothing, and :func:`discrepancy.cli.prepare` refuses it.

:func:`check` returns the :class:`Finding` s; :func:`fix` applies them to the log.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from scipy.signal import savgol_filter

from discrepancy import DataError
from discrepancy.data import Affine, Log

#: Largest plausible magnitude of a channel in its SI unit, and the fix beyond it.
UNIT_LIMITS: dict[str, tuple[float, float, str]] = {
    "theta_o": (2.0 * math.pi, math.pi / 180.0, "rad; the values suggest degrees"),
    "theta_ref": (2.0 * math.pi, math.pi / 180.0, "rad; the values suggest degrees"),
    "x": (0.1, 1e-3, "m; the values suggest millimetres"),
}
#: A convention error is "plain" when its correction shrinks the relation's misfit this much.
PLAIN_FACTOR = 5.0
#: Largest plausible |y| [m] of one axis: beyond it, with ``m y'' + c y' + k y`` of the rig more
#: than a decade above ``gain u``, the position (not the force) is named as in other units.
AXIS_Y_LIMIT = 1.0
#: Savitzky-Golay window [samples] (cubic) of the derivatives in the balances.
SG_SAMPLES = 51


class ConventionError(DataError):
    """A channel's sign, unit or offset contradicts the model's relations (see :func:`check`)."""


@dataclass(frozen=True)
class Finding:
    """``channel`` should be ``fix`` (an expression of the channel as read); ``reason`` why."""

    channel: str
    fix: Affine
    reason: str
    #: "scale" for a factor measured against the rig's parameters (axis), else "".
    kind: str = ""

    @property
    def option(self) -> str:
        return f"--map {self.channel}={self.fix}"

    def line(self, path: str) -> str:
        return f"{path}: column {self.channel!r}: {self.reason}; rerun with {self.option} (or --fix-conventions)"

    def to_json(self) -> dict:
        return {"channel": self.channel, "fix": self.option, "reason": self.reason}


#: What :func:`check_units` and :func:`check` look at, per model (for the report).
CHECKS = {"apvsea": ["magnitudes (theta_o, theta_ref in degrees, x in mm)",
                     "kinematics beta theta_m - alpha theta_o = x (sign, mm, degrees)",
                     "zero offsets of x, theta_o, theta_m", "sign of tau_m against the motion"],
          "axis": ["sign and scale of u against m y'' + c y' + k y"]}


def check_units(log: Log, model: str) -> list[Finding]:
    """Channels whose magnitude is implausible in their SI unit (:data:`UNIT_LIMITS`)."""
    return _magnitudes(log) if model == "apvsea" else []


def check(log: Log, model: str, params: Mapping[str, float]) -> list[Finding]:
    """Every plain convention error of ``log`` found from the model's relations (see the
    module doc; the magnitudes are :func:`check_units`'), in the order found; each later
    check runs on the log with the earlier findings applied."""
    if model == "axis":
        return _axis(log, params)
    found = _kinematics(log, params)
    found += _offset(fix(log, found), params)
    found += _torque_sign(fix(log, found), params)
    return found


def fix(log: Log, found: list[Finding]) -> Log:
    """``log`` with the findings applied (several on one channel compose)."""
    for f in found:
        log = log.mapped({f.channel: Affine(f.channel, f.fix.scale, f.fix.offset)})
    return log


def refuse(log: Log, found: list[Finding]) -> None:
    """Raise :class:`ConventionError`: one line per finding."""
    if found:
        raise ConventionError("\n".join(f.line(log.path) for f in found))


def _magnitudes(log: Log) -> list[Finding]:
    out = []
    for name, (limit, scale, hint) in UNIT_LIMITS.items():
        if name in log.columns:
            big = np.flatnonzero(np.abs(log[name]) > limit)
            if big.size:
                r = int(big[0])
                out.append(Finding(name, Affine(name, scale),
                                   f"line {log.line(r)}: |{log[name][r]:g}| exceeds {limit:g}, implausible in {hint}"))
    return out


def _rms_dev(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean((r - r.mean()) ** 2)))


def _kinematics(log: Log, p: Mapping[str, float]) -> list[Finding]:
    beta, alpha = p["beta"], p["alpha"]
    x, th_m, th_o = log["x"], log["theta_m"], log["theta_o"]
    deg = math.pi / 180.0
    best, asread = None, None
    for sx, sm, so in itertools.product((1.0, -1.0, 1e-3, -1e-3), (1.0, deg), (1.0, -1.0, deg, -deg)):
        kin = beta * sm * th_m - alpha * so * th_o
        # relative misfit in [0, 1]: shrinking every channel must not look like a better fit
        cost = _rms_dev(sx * x - kin) / max(_rms_dev(sx * x) + _rms_dev(kin), 1e-300)
        if (sx, sm, so) == (1.0, 1.0, 1.0):
            asread = cost
        if best is None or cost < best[0]:
            best = (cost, sx, sm, so)
    cost, sx, sm, so = best
    if not asread > PLAIN_FACTOR * max(cost, 1e-300):
        return []
    why = (f"the kinematic relation beta theta_m - alpha theta_o = x misfits by {100 * cost:.2g} % "
           f"with the fix, {100 * asread:.2g} % without")
    words = {-1.0: "mirrored", 1e-3: "in millimetres", -1e-3: "mirrored and in millimetres",
             deg: "in degrees", -deg: "mirrored and in degrees"}
    return [Finding(name, Affine(name, s), f"{words[s]}: {why}")
            for name, s in (("x", sx), ("theta_m", sm), ("theta_o", so)) if s != 1.0]


def _sg(y: np.ndarray, d: int, dt: float) -> np.ndarray:
    n = min(SG_SAMPLES, len(y) - (1 - len(y) % 2))
    return savgol_filter(y, n, 3, deriv=d, delta=dt)


def _balances(th_m, th_o, x, tau, p, dt) -> float:
    """Rms of the motor and link torque balances with the rig's parameters, each relative to
    its torque scale (``std(tau_m)``, ``W l_c``)."""
    F = p["k"] * _sg(x, 0, dt) + p["b"] * _sg(x, 1, dt)
    motor = tau - p["J_m"] * _sg(th_m, 2, dt) - p["b_m"] * _sg(th_m, 1, dt) - p["beta"] * F
    link = (p["alpha"] * F - p["I_o"] * _sg(th_o, 2, dt) - p["b_o"] * _sg(th_o, 1, dt)
            - p["W"] * p["l_c"] * np.sin(_sg(th_o, 0, dt)))
    return (float(np.sqrt(np.mean(motor ** 2))) / max(float(np.std(tau)), 1e-12)
            + float(np.sqrt(np.mean(link ** 2))) / max(p["W"] * p["l_c"], 1e-12))


def _offset(log: Log, p: Mapping[str, float]) -> list[Finding]:
    beta, alpha = p["beta"], p["alpha"]
    x, th_m, th_o, tau = log["x"], log["theta_m"], log["theta_o"], log["tau_m"]
    # encoders floor-quantised: read at mid-count, so that half a count is not taken for an offset
    q_m, q_o = 2 * math.pi / p["enc_m_cpr"], 2 * math.pi / p["enc_o_cpr"]
    r = x - beta * (th_m + 0.5 * q_m) + alpha * (th_o + 0.5 * q_o)
    c = float(np.mean(r))
    qx = 2 * p["pot_range"] / (1 << int(p["pot_bits"]))
    if not (abs(c) > PLAIN_FACTOR * _rms_dev(r) and abs(c) > 3.0 * qx):
        return []
    tau_mid = np.concatenate([[tau[0]], 0.5 * (tau[1:] + tau[:-1])])
    options = {"x": (Affine("x", 1.0, -c), _balances(th_m, th_o, x - c, tau_mid, p, log.dt)),
               "theta_o": (Affine("theta_o", 1.0, -c / alpha), _balances(th_m, th_o - c / alpha, x, tau_mid, p, log.dt)),
               "theta_m": (Affine("theta_m", 1.0, c / beta), _balances(th_m, th_o, x, tau_mid, p, log.dt))}
    name = min(options, key=lambda n: options[n][1])
    return [Finding(name, options[name][0],
                    f"offset: x - beta theta_m + alpha theta_o is {c:.4g} m throughout (scatter "
                    f"{_rms_dev(r):.2g} m); the torque balances fit best with the zero of {name!r} moved")]


def _torque_sign(log: Log, p: Mapping[str, float]) -> list[Finding]:
    x, th_m, tau = log["x"], log["theta_m"], log["tau_m"]
    dt = log.dt
    pred = (p["J_m"] * _sg(th_m, 2, dt) + p["b_m"] * _sg(th_m, 1, dt)
            + p["beta"] * (p["k"] * _sg(x, 0, dt) + p["b"] * _sg(x, 1, dt)))
    t = tau - tau.mean()
    pr = pred - pred.mean()
    den = float(np.sqrt(np.sum(t * t) * np.sum(pr * pr)))
    corr = float(np.sum(t * pr)) / den if den > 0 else 0.0
    if corr < -0.5:
        return [Finding("tau_m", Affine("tau_m", -1.0),
                        f"mirrored: the torque is opposed to the motion and spring force it produces "
                        f"(correlation {corr:.2f} with J_m theta_m'' + b_m theta_m' + beta (k x + b x'))")]
    return []


def _axis(log: Log, p: Mapping[str, float]) -> list[Finding]:
    y, u, dt = log["y"], log["u"], log.dt
    pred = p["m"] * _sg(y, 2, dt) + p["c"] * _sg(y, 1, dt) + p["k"] * _sg(y, 0, dt)
    f = p["gain"] * _sg(u, 0, dt)
    f, pred = f - f.mean(), pred - pred.mean()
    den = float(np.sum(f * f))
    if den <= 0.0 or float(np.sum(pred * pred)) <= 0.0:
        return []
    corr = float(np.sum(f * pred)) / math.sqrt(den * float(np.sum(pred * pred)))
    if corr < -0.5:
        return [Finding("u", Affine("u", -1.0),
                        f"mirrored against y: gain u and m y'' + c y' + k y of the rig are opposed "
                        f"(correlation {corr:.2f})")]
    if corr < 0.5:
        return []
    g = float(np.sum(f * pred)) / den       # pred ~ g * gain u: u is 1/g times too small
    if g > 10.0 or g < 0.1:
        ymax = float(np.max(np.abs(y)))
        if g > 10.0 and ymax > AXIS_Y_LIMIT:
            # the relation cannot tell u too small from y too large; a position beyond
            # AXIS_Y_LIMIT in metres can: y is in mm (or um), by the power of 1000 nearest 1/g
            s = 1000.0 ** -max(1, round(math.log10(g) / 3.0))
            name = {1e-3: "millimetres", 1e-6: "micrometres"}.get(s, f"units {1 / s:g} times a metre")
            return [Finding("y", Affine("y", s),
                            f"in {name}: |y| reaches {ymax:.4g}, implausible in m on one axis, and m y'' + c y' + k y "
                            f"of the rig is {g:.3g} times gain u (correlation {corr:.2f}; if y is in m, "
                            f"u is scaled instead: --map u={Affine('u', float(f'{g:.3g}'))})", "scale")]
        s = 10.0 ** round(math.log10(g)) if abs(math.log10(g) - round(math.log10(g))) < 0.05 else float(f"{g:.3g}")
        return [Finding("u", Affine("u", s),
                        f"scaled: m y'' + c y' + k y of the rig is {g:.3g} times gain u (correlation {corr:.2f})",
                        "scale")]
    return []
