"""Dimensional analysis of the derived equations: every term of every state rate must carry
the unit of d(state)/dt.  Units are read from the parameter declarations.

A dimension is a vector of exponents over (kg, m, s); rad and counts are dimensionless.
"""
from __future__ import annotations

import sympy as sp

from .parameters import BY_NAME

_BASE = {"kg": (1, 0, 0), "m": (0, 1, 0), "s": (0, 0, 1), "N": (1, 1, -2), "J": (1, 2, -2),
         "rad": (0, 0, 0), "rev": (0, 0, 0), "1": (0, 0, 0)}
STATE_UNITS = {"theta_m": "rad", "theta_o": "rad", "omega_m": "rad/s", "omega_o": "rad/s",
               "x": "m", "delta": "m", "tau_act": "N m", "tau_h": "N m", "tau_ext": "N m",
               "brake": "1", "theta_brake": "rad"}   # brake: engaged 0/1; theta_brake: its anchor angle


class UnitError(ValueError):
    pass


def parse(unit: str) -> tuple[int, int, int]:
    """'N m s/rad' -> (1, 2, -1)."""
    num, _, den = unit.partition("/")
    total = [0, 0, 0]
    for sign, part in ((1, num), (-1, den)):
        for tok in part.split():
            name, _, exp = tok.partition("^")
            if name not in _BASE:
                raise UnitError(f"unknown unit {name!r} in {unit!r}")
            e = int(exp or 1)
            for i in range(3):
                total[i] += sign * e * _BASE[name][i]
    return tuple(total)


def dimension(expr: sp.Expr, units: dict) -> tuple:
    """Dimension of ``expr``; raises UnitError on a sum of unlike terms or a dimensioned
    argument of sin/cos/tanh."""
    if expr.is_Number:
        return (0, 0, 0)
    if expr.is_Symbol:
        return units[expr.name]
    if expr.is_Add:
        dims = {dimension(a, units) for a in expr.args}
        if len(dims) != 1:
            raise UnitError(f"terms of unlike units in {expr}: {dims}")
        return dims.pop()
    if expr.is_Mul:
        d = (0, 0, 0)
        for a in expr.args:
            d = tuple(x + y for x, y in zip(d, dimension(a, units)))
        return d
    if expr.is_Pow:
        base, ex = expr.args
        if not ex.is_Number:
            raise UnitError(f"symbolic exponent in {expr}")
        return tuple(int(x * ex) for x in dimension(base, units))
    if isinstance(expr, (sp.sin, sp.cos, sp.tanh)):
        if dimension(expr.args[0], units) != (0, 0, 0):
            raise UnitError(f"argument of {expr.func.__name__} has a unit: {expr}")
        return (0, 0, 0)
    if isinstance(expr, (sp.Max, sp.Min)):
        dims = {dimension(a, units) for a in expr.args if not a.is_zero}
        if len(dims) > 1:
            raise UnitError(f"unlike arguments in {expr}")
        return dims.pop() if dims else (0, 0, 0)
    raise UnitError(f"cannot check the unit of {expr}")


def all_units() -> dict:
    units = {name: parse(p.unit) for name, p in BY_NAME.items()}
    units.update({name: parse(u) for name, u in STATE_UNITS.items()})
    return units


def check_rates(eq) -> dict:
    """{state: dimension of its rate} for a :class:`StateEquations`, checked against
    unit(state)/s; raises UnitError naming the first inconsistent equation."""
    units = all_units()
    out = {}
    for state, rate in eq.rates.items():
        want = tuple(a - b for a, b in zip(units[state], (0, 0, 1)))
        got = dimension(sp.expand(rate), units)
        if rate != 0 and got != want:
            raise UnitError(f"d{state}/dt has unit {got}, expected {want}: {rate}")
        out[state] = got
    return out
