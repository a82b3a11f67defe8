"""The one sympy printer of the project: Python (``math``), numpy and C from the same expressions.

All three flavours share the rules that decide the floating-point operations, so a model
printed as Python, as numpy and as C computes the same numbers bit for bit:

* ``Pow``: ``b**2`` -> ``(b)*(b)``, ``b**-1`` -> ``1.0/(b)``, another integer exponent -> the
  library ``pow`` (``b**n`` in Python and numpy, ``pow(b, n)`` in C: both call C's ``pow``);
* ``Piecewise`` and ``Heaviside(a)`` (= ``Piecewise((1.0, a > 0), (0.0, True))``): a
  conditional, ``(x if c else y)`` in Python, ``where(c, x, y)`` in numpy, ``((c) ? x : y)``
  in C;
* ``Max`` / ``Min`` of two arguments, in sympy's argument order: ``max``/``min``,
  ``maximum``/``minimum``, ``fmax``/``fmin``;
* floats as ``repr(float)`` (the shortest text that reads back as the same double).

Only the spelling differs: the names of the functions (each generated module imports them
unqualified: ``from math import ...``, ``from numpy import ...``, ``<math.h>``) and C's
rational literals ``p.0/q.0`` (integer division otherwise).  Build time only.
"""
from __future__ import annotations

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

FLAVOURS = ("math", "numpy", "c")

_NAMES = {
    "math": {"Max": "max", "Min": "min", "Abs": "abs", "rint": "round"},
    "numpy": {"Max": "maximum", "Min": "minimum", "Abs": "abs", "rint": "rint"},
    "c": {"Max": "fmax", "Min": "fmin", "Abs": "fabs", "rint": "rint"},
}


class rint(sp.Function):
    """Round half to even (C ``rint`` in the default rounding mode, Python's ``round``)."""


class ldexp(sp.Function):
    """``ldexp(m, e) = m 2^e`` (C's ``ldexp``; ``e`` converted to int)."""


class Printer(PythonCodePrinter):
    """sympy expression -> code text in ``flavour`` (one of :data:`FLAVOURS`); see the module doc."""

    def __init__(self, flavour: str = "math"):
        if flavour not in FLAVOURS:
            raise ValueError(f"flavour {flavour!r}: expected one of {', '.join(FLAVOURS)}")
        super().__init__()
        self.flavour = flavour
        self.names = _NAMES[flavour]

    # --- shared rules -------------------------------------------------------------------
    def _print_Pow(self, expr, rational=False):
        base, ex = expr.as_base_exp()
        b = self._print(base)
        if ex == 2:
            return f"({b})*({b})"
        if ex == -1:
            return f"1.0/({b})"
        if ex.is_Integer:
            return f"pow({b}, {int(ex)})" if self.flavour == "c" else super()._print_Pow(expr, rational)
        raise ValueError(f"{expr}: only integer powers are printed")

    def _conditional(self, cond: str, yes: str, no: str) -> str:
        if self.flavour == "math":
            return f"({yes} if {cond} else {no})"
        if self.flavour == "numpy":
            return f"where({cond}, {yes}, {no})"
        return f"(({cond}) ? {yes} : {no})"

    def _print_Piecewise(self, expr):
        if expr.args[-1].cond != True:  # noqa: E712 (sympy's true)
            raise ValueError(f"{expr}: a Piecewise needs a (value, True) default")
        out = self._print(expr.args[-1].expr)
        for e, c in reversed(expr.args[:-1]):
            out = self._conditional(self._print(c), self._print(e), out)
        return out

    def _print_Heaviside(self, expr):
        return self._conditional(f"{self._print(expr.args[0])} > 0", "1.0", "0.0")

    def _print_Relational(self, expr):
        return f"{self._print(expr.lhs)} {expr.rel_op} {self._print(expr.rhs)}"

    def _minmax(self, expr):
        if len(expr.args) != 2:
            raise ValueError(f"{expr}: Max/Min of two arguments only")
        a, b = expr.args
        return f"{self.names[expr.func.__name__]}({self._print(a)}, {self._print(b)})"

    _print_Max = _print_Min = _minmax

    def _print_Float(self, expr):
        return repr(float(expr))

    # --- spelling -------------------------------------------------------------------------
    def _print_Rational(self, expr):
        if self.flavour == "c":
            return f"{int(expr.p)}.0/{int(expr.q)}.0"
        return f"{expr.p}/{expr.q}"

    _print_Half = _print_Rational

    def _plain(self, expr):
        name = "ceil" if expr.func.__name__ == "ceiling" else expr.func.__name__
        return f"{name}({', '.join(self._print(a) for a in expr.args)})"

    _print_sin = _print_cos = _print_tan = _print_tanh = _print_exp = _print_log = _plain
    _print_sqrt = _print_floor = _print_ceiling = _plain

    def _print_Pi(self, expr):
        return "M_PI" if self.flavour == "c" else "pi"

    def _print_Abs(self, expr):
        return f"{self.names['Abs']}({self._print(expr.args[0])})"

    def _print_rint(self, expr):
        return f"{self.names['rint']}({self._print(expr.args[0])})"

    def _print_ldexp(self, expr):
        m, e = (self._print(a) for a in expr.args)
        return f"ldexp({m}, (int)({e}))" if self.flavour == "c" else f"ldexp({m}, int({e}))"


def code(expr, flavour: str = "math") -> str:
    """``expr`` printed in ``flavour``."""
    return Printer(flavour).doprint(expr)
