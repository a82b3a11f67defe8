"""Single mechanical axis ``m y'' + c y' + k y + F_eff(y, y') = gain u_eff`` and its effect library.

FMI-free physics of a rigid axis (a mass on a screw, a motor on a load): the position ``y``
[m] is driven by the input ``u`` (a force command [N], or a voltage with ``gain`` [N/V]).
Every parameter (name, unit, default, physical range) is declared once below, the nominal
ones in :data:`PARAMETERS` and each optional effect's in :data:`EFFECTS`.  Effects are off
unless listed in an :class:`Axis`'s ``effects`` mapping:

``coulomb_friction``  ``F = Fc_dir * tanh(v / v_s)`` with ``Fc_dir = Fc + dFc`` for ``v > 0``
                      and ``Fc - dFc`` for ``v < 0`` (asymmetric when ``dFc != 0``).  ``v_s``
                      [m/s] is the velocity below which the sign is smoothed.
``offset``            a constant force ``F0`` [N] on the force side, the EMPS convention
                      ``tau = M q'' + Fv q' + Fc sign(q') + offset``.
``cubic_stiffness``   ``F = k3 y^3`` [N], a stiffening (or softening, ``k3 < 0``) spring about
                      ``y = 0``.
``backlash``          a play of total ``width`` [m] between the driven mass and the position
                      sensor: the measured position follows the mass only once the gap is closed.
``sensor_delay``      the measured position lags the true one by ``tau`` [s].
``torque_saturation`` the actuator delivers ``gain * clip(u, -u_max, u_max)``.

The integrator is a fixed-step linearly implicit trapezoidal rule (second order, A-stable)
with the input held over each step (zero-order hold, as a digital controller's output is):
for the linear part it is exact for a pure integrator with ZOH input, so it adds no spurious
delay, and the implicit friction slope ``Fc / v_s`` cannot make it unstable.  All functions
work on batches: many windows (or parameter sets) advance together in one numpy loop.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from plant_model.parameters import Parameter as _Parameter
from plant_model.parameters import ParameterError, read_parameter_file


class AxisParameterError(ParameterError):
    """An axis or effect parameter is unknown, not a number, or outside its physical range."""


class Parameter(_Parameter):
    """A declared axis parameter (:class:`plant_model.parameters.Parameter`) whose check
    raises :class:`AxisParameterError` and names the axis."""

    def check(self, value, owner: str = "axis") -> float:
        return super().check(value, owner, AxisParameterError)


PARAMETERS: tuple[Parameter, ...] = (
    Parameter("m", "kg", 1.0, 1e-9, 1e6, "moving mass (or inertia) of the axis"),
    Parameter("c", "N s/m", 0.0, 0.0, 1e7, "viscous friction coefficient"),
    Parameter("k", "N/m", 0.0, 0.0, 1e9, "linear stiffness; 0 for a free axis (pure integrator)"),
    Parameter("gain", "N/unit of u", 1.0, 1e-9, 1e9, "actuator gain from the input u to the force"),
)
BY_NAME: dict[str, Parameter] = {p.name: p for p in PARAMETERS}


@dataclass(frozen=True)
class AxisEffect:
    """An optional physical effect: where it acts and its declared parameters."""

    name: str
    location: str
    parameters: tuple[Parameter, ...]
    description: str

    @property
    def by_name(self) -> dict[str, Parameter]:
        return {p.name: p for p in self.parameters}


EFFECTS: dict[str, AxisEffect] = {e.name: e for e in (
    AxisEffect("coulomb_friction", "guide/screw friction", (
        Parameter("Fc", "N", 0.0, -1e6, 1e6, "mean Coulomb friction force"),
        Parameter("dFc", "N", 0.0, -1e6, 1e6, "asymmetry: Fc + dFc for v > 0, Fc - dFc for v < 0"),
        Parameter("v_s", "m/s", 1e-3, 1e-9, 1e3, "velocity scale of the smooth sign tanh(v / v_s)"),
    ), "F = Fc_dir tanh(v / v_s) opposing the motion"),
    AxisEffect("offset", "force measurement/actuator", (
        Parameter("F0", "N", 0.0, -1e6, 1e6, "constant force on the force side (EMPS 'offset')"),
    ), "F = F0"),
    AxisEffect("cubic_stiffness", "spring/guide", (
        Parameter("k3", "N/m^3", 0.0, -1e15, 1e15, "cubic stiffness, F = k3 y^3"),
    ), "F = k3 y^3"),
    AxisEffect("backlash", "transmission to the position sensor", (
        Parameter("width", "m", 0.0, 0.0, 1.0, "total play between the mass and the sensor"),
    ), "measured position = play operator of the mass position"),
    AxisEffect("sensor_delay", "position sensor", (
        Parameter("tau", "s", 0.0, 0.0, 1.0, "delay of the measured position"),
    ), "y_meas(t) = y(t - tau)"),
    AxisEffect("torque_saturation", "actuator input", (
        Parameter("u_max", "unit of u", 1e300, 0.0, 1e300, "input limit |u| <= u_max"),
    ), "force = gain clip(u, -u_max, u_max)"),
)}


def resolve_effect(name: str, values: Mapping[str, float] | None = None) -> dict[str, float]:
    """Parameters of effect ``name``: declared defaults overridden by ``values``, each checked."""
    if name not in EFFECTS:
        raise AxisParameterError(f"unknown axis effect {name!r}; known: {', '.join(EFFECTS)}")
    eff = EFFECTS[name]
    out = {p.name: p.default for p in eff.parameters}
    for key, value in (values or {}).items():
        if key not in eff.by_name:
            raise AxisParameterError(
                f"effect {name!r} has no parameter {key!r}; known: {', '.join(eff.by_name)}")
        out[key] = eff.by_name[key].check(value, owner=f"effect {name!r}")
    return out


@dataclass
class Axis:
    """Nominal parameters (``m``, ``c``, ``k``, ``gain``) plus the effects switched on.

    ``effects`` maps an effect name of :data:`EFFECTS` to its parameter values; a missing
    parameter takes its declared default.  Construct with :meth:`from_dict` to validate.
    """

    params: dict[str, float] = field(default_factory=lambda: {p.name: p.default for p in PARAMETERS})
    effects: dict[str, dict[str, float]] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, params: Mapping[str, float] | None = None,
                  effects: Mapping[str, Mapping[str, float]] | None = None) -> "Axis":
        """Validated axis: defaults overridden by ``params``; ``effects`` resolved one by one."""
        p = {q.name: q.default for q in PARAMETERS}
        for key, value in (params or {}).items():
            if key not in BY_NAME:
                raise AxisParameterError(f"unknown axis parameter {key!r}; known: {', '.join(BY_NAME)}")
            p[key] = BY_NAME[key].check(value)
        return cls(p, {name: resolve_effect(name, vals) for name, vals in (effects or {}).items()})

    def to_dict(self) -> dict:
        """JSON-ready ``{m, c, k, gain, effects: {...}}``, readable by :func:`load_axis`."""
        return {**self.params, "effects": {n: dict(v) for n, v in self.effects.items()}}

    def with_effects(self, effects: Mapping[str, Mapping[str, float]]) -> "Axis":
        """A copy with ``effects`` added (or replaced)."""
        return Axis.from_dict(self.params, {**self.effects, **effects})

    # --- simulation -------------------------------------------------------------------
    def delayed_input(self, u: np.ndarray, dt: float) -> np.ndarray:
        """Input seen by the plant when the sensor lags by ``tau``: ``u(t - tau)``.

        A sensor delay on the output and the same delay on the input give the same
        input-to-measurement map for a time-invariant plant; the replay uses the input form,
        so that every window starts from the measured position.  Linear interpolation between
        samples (the mean of the shifted ZOH input over a step); ``u`` before the record is
        held at its first value.  ``u`` [unit of u] has time on its last axis; ``dt`` [s].
        """
        tau = self.effects.get("sensor_delay", {}).get("tau", 0.0)
        if tau <= 0.0:
            return u
        s = tau / dt
        j = int(math.floor(s))
        f = s - j
        pad = np.repeat(u[..., :1], j + 1, axis=-1)
        ext = np.concatenate([pad, u], axis=-1)
        n = u.shape[-1]
        return (1.0 - f) * ext[..., 1:n + 1] + f * ext[..., 0:n]   # u[n-j], u[n-j-1]

    def slack_options(self, count: int = 7) -> np.ndarray:
        """Possible offsets [m] of the true position from the sensor reading at a start:
        without backlash only 0; with a play of ``width`` anywhere in ``[-width/2, width/2]``
        (``count`` evenly spaced values, the ends being the engaged states)."""
        w = self.effects.get("backlash", {}).get("width", 0.0)
        return np.linspace(-0.5 * w, 0.5 * w, count) if w > 0.0 else np.zeros(1)

    def run(self, u: np.ndarray, dt: float, y0, v0, substeps: int = 1,
            out0=None, return_state: bool = False):
        """Integrate a batch of input records and return the measured positions [m].

        ``u`` [unit of u]: shape ``(B, L)`` (or ``(L,)``), already delayed (see
        :meth:`delayed_input`); sample ``n`` is held from ``t_n`` to ``t_n + dt``.  ``y0``
        [m] and ``v0`` [m/s] are the true initial states, ``out0`` [m] the initial sensor
        reading (backlash play state; default ``y0``).  ``substeps`` splits each sample
        period.  Output ``(B, L)``: the reading at ``t_0 ... t_{L-1}``; with ``return_state``
        also the final ``(y, v, out)`` arrays, to continue a run sample by sample.
        """
        u = np.asarray(u, dtype=float)
        squeeze = u.ndim == 1
        u2 = np.atleast_2d(u)
        B, L = u2.shape
        p = self.params
        m, c, k, g = p["m"], p["c"], p["k"], p["gain"]
        e = self.effects
        sat = e.get("torque_saturation")
        force_in = g * (np.clip(u2, -sat["u_max"], sat["u_max"]) if sat else u2)
        cf, off, cub = e.get("coulomb_friction"), e.get("offset"), e.get("cubic_stiffness")
        w = e.get("backlash", {}).get("width", 0.0)
        F0 = off["F0"] if off else 0.0
        h = dt / substeps
        y = np.broadcast_to(np.asarray(y0, dtype=float), (B,)).copy()
        v = np.broadcast_to(np.asarray(v0, dtype=float), (B,)).copy()
        out = y.copy() if out0 is None else np.broadcast_to(np.asarray(out0, dtype=float), (B,)).copy()
        res = np.empty((B, L))
        res[:, 0] = out
        for n in range(L - 1):
            fin = force_in[:, n] - F0
            for _ in range(substeps):
                f = fin - c * v - k * y
                C = c
                K = k
                if cf is not None:
                    th = np.tanh(v / cf["v_s"])
                    fc = cf["Fc"] + cf["dFc"] * np.sign(v)
                    f = f - fc * th
                    C = C + fc * (1.0 - th * th) / cf["v_s"]
                if cub is not None:
                    f = f - cub["k3"] * y ** 3
                    K = K + 3.0 * cub["k3"] * y * y
                a = f / m
                hc = 0.5 * h * C / m
                hk = 0.5 * h * K / m
                det = 1.0 + hc + 0.5 * h * hk
                dv = h * (a - hk * v) / det
                y = y + h * ((1.0 + hc) * v + 0.5 * h * a) / det
                v = v + dv
            if w > 0.0:
                out = np.clip(out, y - 0.5 * w, y + 0.5 * w)
            else:
                out = y
            res[:, n + 1] = out
        res = res[0] if squeeze else res
        return (res, (y, v, out)) if return_state else res


def load_axis(path: str | Path) -> Axis:
    """Read a rig JSON: ``{"m":..,"c":..,"k":..,"gain":..}``, optionally ``"effects": {...}``.

    Missing nominal parameters take their defaults; raises :class:`AxisParameterError`
    naming the file and the faulty entry.
    """
    raw = read_parameter_file(path, "axis parameter", AxisParameterError)
    effects = raw.pop("effects", {}) or {}
    try:
        return Axis.from_dict(raw, effects)
    except AxisParameterError as exc:
        raise AxisParameterError(f"{path}: {exc}") from None


def save_axis(axis: Axis, path: str | Path) -> None:
    """Write ``axis`` as a rig JSON readable by :func:`load_axis`."""
    Path(path).write_text(json.dumps(axis.to_dict(), indent=2) + "\n")
