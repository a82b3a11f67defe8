"""The plant's parameters, each declared once: name, SI unit, default, physical range, source.

Every other place (the state equations, the FMU variables, the supervisor's model, rig files)
takes names, units and defaults from this table.  The paper (Cheng & Huang) gives no numbers;
the defaults are those of a small ball-screw series-elastic actuator of the APVSEA's size
(the project design notes, "Parameters are not given in the paper").
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping


class ParameterError(ValueError):
    """A parameter value is outside its physical range, not a number, or unknown."""


#: Largest parameter file read [bytes] (a rig file is a few hundred bytes).
MAX_FILE_BYTES = 16 * 2**20


def read_parameter_file(path, what: str = "parameter", error: type[ParameterError] | None = None) -> dict:
    """The JSON object in the file ``path`` (names to values, not yet checked); ``error``
    (default :class:`ParameterError`) names the file when it cannot be read, is not JSON or
    not an object; ``what`` says what the file holds (``"rig parameter"``, ``"axis parameter"``)."""
    error = error or ParameterError
    try:
        if Path(path).stat().st_size > MAX_FILE_BYTES:
            raise error(f"{path}: larger than {MAX_FILE_BYTES // 2**20} MB, not a {what} file")
        raw = json.loads(Path(path).read_text(encoding="utf-8-sig"))
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} file: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: the {what} file is not valid JSON ({exc})") from None
    if not isinstance(raw, dict):
        raise error(f"{path}: expected a JSON object of {what} names to values, got {type(raw).__name__}")

    def no_booleans(entries: dict, where: str) -> None:
        # JSON true/false would pass float() as 1/0: a boolean is not a number
        for name, value in entries.items():
            if isinstance(value, bool):
                raise error(f"{path}: entry {where}{name!r}: {json.dumps(value)} is a boolean, not a number")
            if isinstance(value, dict):
                no_booleans(value, f"{where}{name!r} > ")
    no_booleans(raw, "")
    return raw


@dataclass(frozen=True)
class Parameter:
    """One declared parameter (of the APVSEA plant here, of the single axis in
    :mod:`plant_model.axis`).

    ``low``/``high`` bound the physical range (inclusive unless ``low_open``); ``source`` says
    where the default comes from; ``group`` is ``plant`` (model parameters shared with the
    supervisor), ``sensor``, ``effect`` or ``numerics``; ``integer`` marks a count.
    """

    name: str
    unit: str
    default: float
    low: float
    high: float
    description: str
    source: str = ""
    group: str = "plant"
    low_open: bool = False
    integer: bool = False

    def check(self, value, owner: str = "", error: type[ParameterError] | None = None) -> float:
        """Return ``value`` as float (int for counts) or raise ``error`` (default
        :class:`ParameterError`) naming the parameter, prefixed by ``owner`` (e.g. ``"axis"``)."""
        error = error or ParameterError
        who = f"{owner} parameter {self.name!r}" if owner else f"parameter {self.name!r}"
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise error(f"{who}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise error(f"{who} [{self.unit}]: {v} is not finite")
        too_low = v <= self.low if self.low_open else v < self.low
        if too_low or v > self.high:
            lo = "(" if self.low_open else "["
            raise error(
                f"{who} [{self.unit}] = {v:g} is outside its physical range "
                f"{lo}{self.low:g}, {self.high:g}]: {self.description}")
        if self.integer:
            if v != int(v):
                raise error(f"{who}: {v:g} is not an integer")
            return int(v)
        return v


_P = Parameter
_SEA = "typical small ball-screw SEA (DESIGN.md)"

PARAMETERS: tuple[Parameter, ...] = (
    # --- the bond-graph elements (shared with the supervisor's model) ---
    _P("J_m", "kg m^2", 4.0e-5, 0.0, 1.0, "motor-01 side inertia: rotor, pulleys of timing belt 01, ball screw",
       "BLDC rotor 1e-5..1e-4 kg m^2 plus pulleys and screw; " + _SEA, low_open=True),
    _P("b_m", "N m s/rad", 1.0e-4, 0.0, 1.0, "motor-side viscous friction (bearings, screw)",
       "order of the no-load current times Kt over the no-load speed of a 100 W motor", ),
    _P("beta", "m/rad", 0.004 / (2 * math.pi), 0.0, 0.1,
       "timing belt 01 + ball screw: nut travel per motor radian (lead 4 mm, belt 01 1:1)",
       "ball-screw lead 3-5 mm; " + _SEA, low_open=True),
    _P("alpha", "m/rad", 0.03, 0.0, 1.0,
       "timing belt 02: belt travel per output-link radian (link pulley radius 30 mm)",
       "pulley radius of a 20-40 mm timing pulley; " + _SEA, low_open=True),
    _P("k", "N/m", 2.5e4, 0.0, 1.0e8, "linear stiffness of the series spring",
       "SEA springs 2e4-3e4 N/m (DESIGN.md)", low_open=True),
    _P("b", "N s/m", 100.0, 0.0, 1.0e6, "viscous damping parallel to the spring",
       "link-side damping ratio about 0.05 with the defaults; " + _SEA),
    _P("I_o", "kg m^2", 0.025, 0.0, 100.0,
       "output-link inertia about its joint, including the reflected moving plant (alpha^2 m_p)",
       "1.5 kg link and load with radius of gyration about 0.13 m", low_open=True),
    _P("b_o", "N m s/rad", 0.02, 0.0, 100.0, "viscous friction of the output-link joint",
       "order of a small bearing joint; " + _SEA),
    _P("W", "N", 14.7, 0.0, 1.0e4, "weight of the output link and its load",
       "1.5 kg times g = 9.81 m/s^2"),
    _P("l_c", "m", 0.15, 0.0, 10.0, "distance from the joint to the centroid of link and load",
       "half of a 0.3 m link"),
    # --- sensors ---
    _P("enc_m_cpr", "1/rev", 8000, 1, 1 << 24, "motor-01 encoder counts per revolution (2000 lines, x4)",
       "typical optical motor encoder", group="sensor", integer=True),
    _P("enc_o_cpr", "1/rev", 16384, 1, 1 << 24, "output-link encoder counts per revolution (4096 lines, x4)",
       "typical joint encoder", group="sensor", integer=True),
    _P("pot_range", "m", 0.01, 0.0, 1.0, "potentiometer measuring range, +- this deflection",
       "linear potentiometer of 20 mm stroke", group="sensor", low_open=True),
    _P("pot_bits", "1", 12, 1, 32, "ADC resolution of the potentiometer channel",
       "12-bit microcontroller ADC", group="sensor", integer=True),
    _P("pot_noise", "m", 2.0e-6, 0.0, 1.0e-2, "standard deviation of the potentiometer's white noise",
       "about 0.4 LSB of the 12-bit channel", group="sensor"),
    _P("seed", "1", 0, 0, 2**31 - 1, "seed of the sensor noise generator",
       "any", group="sensor", integer=True),
    _P("pot_spike_rate", "1/s", 0.0, 0.0, 1000.0,
       "mean rate of single-sample spikes on the potentiometer reading (0 = off)",
       "EMI / ADC glitches on a long sensor cable; off by default", group="sensor"),
    _P("pot_spike_amp", "m", 0.0, 0.0, 1.0, "size of a potentiometer spike, added with random sign",
       "a few 10 to 100 LSB; off by default", group="sensor"),
    # --- optional physical effects: all off (zero) by default ---
    _P("tau_c_link", "N m", 0.0, 0.0, 100.0, "Coulomb friction torque of the output-link joint (0 = off)",
       "effect coulomb_friction, off by default", group="effect"),
    _P("F_c_screw", "N", 0.0, 0.0, 1.0e4, "Coulomb friction force at the ball-screw nut (0 = off)",
       "effect coulomb_friction, off by default", group="effect"),
    _P("omega_s", "rad/s", 0.01, 0.0, 10.0,
       "velocity scale of the smooth sign tanh(omega/omega_s) of Coulomb friction (link-angle equivalent)",
       "numerical regularisation, well below the sine tracking speeds", group="effect", low_open=True),
    _P("k3", "N/m^3", 0.0, 0.0, 1.0e14, "cubic stiffening of the spring, F = k x + k3 x^3 (0 = off)",
       "effect cubic_stiffness, off by default", group="effect"),
    _P("backlash", "rad", 0.0, 0.0, 0.5, "total backlash of timing belt 02, in output-link angle (0 = off)",
       "effect backlash, off by default", group="effect"),
    _P("k_belt", "N/m", 2.0e6, 0.0, 1.0e10,
       "contact stiffness of timing belt 02 once the backlash is taken up (used only with backlash > 0)",
       "tensioned timing belt of a 0.1 m span", group="effect", low_open=True),
    _P("pot_delay", "s", 0.0, 0.0, 1.0, "delay of the potentiometer channel (0 = off)",
       "effect sensor_delay, off by default (filter / ADC pipeline)", group="effect"),
    _P("tau_max", "N m", 0.0, 0.0, 100.0, "motor torque saturation |tau| <= tau_max (0 = off)",
       "effect torque_saturation, off by default (current limit times Kt)", group="effect"),
    # --- safety hardware: end stops of the joint range, holding brake on motor 01 ---
    _P("theta_stop", "rad", 2.5, 0.0, 10.0, "end stops of the output-link joint at +- theta_stop "
       "(0 = hanging down)", "elbow-like joint range +-143 deg, inside the human elbow's 0-145 deg "
       "(docs/model.md, end stops)", group="safety", low_open=True),
    _P("k_stop", "N m/rad", 500.0, 0.0, 1.0e7, "stiffness of an end-stop bumper (link-angle penetration)",
       "polyurethane bumper: 5 N m at 0.01 rad; a 1 rad/s impact of the link penetrates 0.007 rad "
       "(docs/model.md, end stops)", group="safety"),
    _P("b_stop", "N m s/rad^2", 500.0, 0.0, 1.0e9, "Hunt-Crossley damping of an end stop: torque "
       "b_stop |penetration| omega_o", "restitution about 0.5 at 1 rad/s (docs/model.md, end stops)",
       group="safety"),
    _P("tau_brake", "N m", 0.318, 0.0, 100.0, "holding torque of the spring-applied, power-off brake "
       "on motor 01 (input brake = 1)", "100 W servomotor holding brake, e.g. Yaskawa SGM7J-01 "
       "0.318 N m; holds 15 N m at the link through beta/alpha", group="safety", low_open=True),
    _P("k_brake", "N m/rad", 100.0, 0.0, 1.0e7, "torsional stiffness of the engaged brake (armature hub, "
       "motor shaft) seen by motor 01", "motor shaft 8 mm x 30 mm (about 1e3 N m/rad) in series with the "
       "hub's spline play (docs/model.md, brake)", group="safety", low_open=True),
    _P("c_brake", "N m s/rad", 0.05, 0.0, 100.0, "damping of the engaged brake's torsional mode",
       "damping ratio 0.4 with k_brake and J_m (docs/model.md, brake)", group="safety"),
    # --- numerics ---
    _P("h_int", "s", 5.0e-4, 0.0, 0.01, "internal fixed integration sub-step (rounded to divide the step)",
       "accuracy test against solve_ivp (tests/test_integration.py)", group="numerics", low_open=True),
)

BY_NAME: dict[str, Parameter] = {p.name: p for p in PARAMETERS}
PLANT_NAMES: tuple[str, ...] = tuple(p.name for p in PARAMETERS if p.group == "plant")


def defaults() -> dict[str, float]:
    """All parameters at their default values."""
    return {p.name: p.default for p in PARAMETERS}


def resolve(values: Mapping[str, float] | None = None) -> dict[str, float]:
    """Defaults overridden by ``values``, each checked against its range.

    Raises :class:`ParameterError` naming the first unknown or out-of-range parameter, then
    the cross-parameter rules (backlash needs spring damping ``b > 0``).
    """
    out = defaults()
    for name, value in (values or {}).items():
        if name not in BY_NAME:
            raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(BY_NAME)}")
        out[name] = BY_NAME[name].check(value)
    check_consistency(out)
    return out


def check_consistency(p: Mapping[str, float]) -> None:
    """Rules between parameters: the massless moving plant with backlash needs ``b > 0``."""
    if p["backlash"] > 0.0 and p["b"] <= 0.0:
        raise ParameterError("parameter 'b' must be > 0 when 'backlash' > 0: the moving plant is "
                             "massless, so within the gap only the damper sets its speed")
