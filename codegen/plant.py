"""The APVSEA plant's state equations as Python: ``plant_model/_equations.py`` (``math``) and its
numpy twin ``plant_model/_equations_np.py`` (the same text, functions from numpy, so every
argument may be an array over a batch: :mod:`discrepancy.apvsea`).

The state equations of every belt variant (:data:`plant_model.bondgraph.BELT_VARIANTS`) and
their Jacobians are derived symbolically (:func:`plant_model.bondgraph.derive`) and printed by
:class:`codegen.printer.Printer`, so the simulation needs no sympy at run time and the
equations cannot drift from the graph (``tests/test_codegen.py`` regenerates and compares).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from plant_model.bondgraph import BELT_VARIANTS, SPRING_BOND, derived
from plant_model.parameters import PARAMETERS
from plant_model.plant import NEWTON_ITERATIONS

from .printer import Printer

STATES = ("theta_m", "omega_m", "theta_o", "omega_o", "x", "delta")
INPUTS = ("tau_act", "tau_h", "tau_ext", "brake", "theta_brake")
ROOT = Path(__file__).resolve().parent.parent
TARGETS = {"math": ROOT / "plant_model" / "_equations.py", "numpy": ROOT / "plant_model" / "_equations_np.py"}
IMPORTS = {"math": "from math import sin, cos, tanh",
           "numpy": "from numpy import sin, cos, tanh, maximum, minimum, where"}


def _head(signature: str, doc: str) -> list[str]:
    return [f"def {signature}:", f'    """{doc}"""',
            f"    {', '.join(STATES)} = X",
            f"    {', '.join(INPUTS)} = u",
            f"    {', '.join(q.name for q in PARAMETERS)} = p"]


def _function(pr: Printer, name: str, exprs: list, doc: str, flat: bool = True) -> str:
    reps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_c"), optimizations="basic")
    lines = _head(f"{name}(X, u, p)", doc)
    for s, e in reps:
        lines.append(f"    {s} = {pr.doprint(e)}")
    out = [pr.doprint(r) for r in reduced]
    lines.append(f"    return [{', '.join(out)}]" if flat else f"    return {out[0]}")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class Substep:
    """One linearly implicit midpoint sub-step, symbolically: ``pre`` (common subexpressions
    of the rates and Jacobian entries), ``b`` (``(symbol, e)``: ``b = h e``, e a rate), ``J``
    (``(symbol, entry)`` for the structurally non-zero, non-constant Jacobian entries),
    ``solve`` (common subexpressions of the solution) and ``k`` (the increment of each state)."""

    pre: list
    b: list
    J: list
    solve: list
    k: list


def substep(rates: list, jac: sp.Matrix) -> Substep:
    """(I - h/2 J) k = h f solved by an LU factorisation done symbolically on the Jacobian's
    sparsity pattern (no pivoting: the diagonal of I - h/2 J is >= 1 for this graph, every
    diagonal Jacobian entry being a damping rate <= 0).  Printed as Python here and as C by
    :mod:`codegen.plant_c`, so both plants do the same floating-point operations."""
    n = len(STATES)
    h = sp.Symbol("h")
    js = {(i, j): sp.Symbol(f"_J{i}{j}") for i in range(n) for j in range(n)
          if jac[i, j] != 0 and not jac[i, j].is_Number}
    Js = sp.Matrix(n, n, lambda i, j: js.get((i, j), jac[i, j]))
    bs = [sp.Symbol(f"_b{i}") for i in range(n)]
    k = (sp.eye(n) - h / 2 * Js).LUsolve(sp.Matrix(bs))
    reps, red = sp.cse(list(rates) + [jac[i, j] for (i, j) in js], symbols=sp.numbered_symbols("_c"),
                       optimizations="basic")
    reps2, red2 = sp.cse(list(k), symbols=sp.numbered_symbols("_s"), optimizations="basic")
    return Substep(reps, list(zip(bs, red[:n])), list(zip(js.values(), red[n:])), reps2, red2)


def _substep(pr: Printer, name: str, st: Substep, doc: str) -> str:
    """:func:`substep` as straight-line Python."""
    lines = _head(f"{name}(X, u, p, h)", doc)
    lines += [f"    {a} = {pr.doprint(e)}" for a, e in st.pre]
    lines += [f"    {b} = h*({pr.doprint(e)})" for b, e in st.b]
    lines += [f"    {j} = {pr.doprint(e)}" for j, e in st.J]
    lines += [f"    {a} = {pr.doprint(e)}" for a, e in st.solve]
    lines.append(f"    return [{', '.join(f'{x} + {pr.doprint(e)}' for x, e in zip(STATES, st.k))}]")
    return "\n".join(lines) + "\n"


def variant_equations(variant: str):
    """(derived equations, rates in :data:`STATES` order, their Jacobian) of a belt variant."""
    eq = derived(variant)
    sym = eq.symbols
    rates = [eq.rates.get(s, sp.Integer(0)) for s in STATES]
    X = [sym[s] if s in sym else sp.Symbol(s, real=True) for s in STATES]
    return eq, rates, sp.Matrix(rates).jacobian(X)


def symbols_of(eq):
    """The derived equations' symbols, with every state and input present."""
    sym = dict(eq.symbols)
    for s in STATES + INPUTS:
        sym.setdefault(s, sp.Symbol(s, real=True))
    return sym


def storage_energy(eq) -> sp.Expr:
    """Stored energy [J]: 1/2 I f^2 of each I, the integral of each C law from q = 0, and the
    potential -integral(e d theta) of each source modulated by a displacement (gravity)."""
    sym, bg = symbols_of(eq), eq.graph
    ns = dict(sym, Max=sp.Max, Min=sp.Min, sin=sp.sin, cos=sp.cos, tanh=sp.tanh)
    q = sp.Symbol("q", real=True)
    total = sp.Integer(0)
    for el in bg.elements:
        if el.kind == "I":
            total += sp.sympify(el.law, locals=ns) * sym[el.state] ** 2 / 2
        elif el.kind == "C":
            law = sp.sympify(el.law, locals=dict(ns, q=q))
            total += antiderivative(law, q, sym[el.state])
        elif el.kind == "Se":
            law = sp.sympify(el.law, locals=ns)
            (b,) = bg.bonds_of(el.name)
            junction = b.head if b.tail == el.name else b.tail
            for disp, j in bg.displacements.items():
                if j == junction and sym[disp] in law.free_symbols:
                    th = sp.Symbol("th", real=True)
                    total += -sp.integrate(law.subs(sym[disp], th), (th, 0, sym[disp]))
    return total


def antiderivative(law, q, Q):
    """integral_0^Q law dq for a law polynomial in q plus terms c Max(0, s q + a0) / c Min(...)."""
    atoms = law.atoms(sp.Max, sp.Min)
    dummies = {a: sp.Dummy() for a in atoms}
    lin = sp.expand(law.xreplace(dummies))
    rest = lin
    total = sp.Integer(0)
    for a, d in dummies.items():
        c = lin.coeff(d)
        if q in c.free_symbols:
            raise ValueError(f"{law}: coefficient of {a} depends on q")
        (inner,) = [x for x in a.args if x != 0]
        s = sp.diff(inner, q)
        if q in s.free_symbols or s == 0:
            raise ValueError(f"{law}: {a} is not linear in q")
        total += c * (a.subs(q, Q) ** 2 - a.subs(q, 0) ** 2) / (2 * s)
        rest -= c * d
    return sp.integrate(rest, (q, 0, Q)) + total


def static_equations():
    """The static state at a link angle, symbolically, from the rigid graph: ``(g, dg, x0,
    theta_m)`` with ``g(x)`` the link's rate at rest (zero at equilibrium), ``dg`` its
    derivative in x, ``x0`` the root of its linearisation at 0 (Newton's start) and
    ``theta_m(x, theta_o)`` from the kinematic relation.  Printed as Python here and as C by
    :mod:`codegen.plant_c`, so both plants start from the same floats."""
    eq = derived("rigid")
    s = symbols_of(eq)
    rest = {s["omega_m"]: 0, s["omega_o"]: 0, s["tau_act"]: 0, s["tau_h"]: 0, s["tau_ext"]: 0, s["brake"]: 0}
    g = sp.sympify(eq.rates["omega_o"]).subs(rest)
    dg = sp.diff(g, s["x"])
    x0 = sp.solve(sp.Eq(g.subs(s["x"], 0) + dg.subs(s["x"], 0) * s["x"], 0), s["x"])[0]
    kin = sp.sympify(eq.rates["x"]).subs({s["omega_m"]: s["theta_m"], s["omega_o"]: s["theta_o"]})
    (theta_m,) = sp.solve(sp.Eq(kin, s["x"]), s["theta_m"])
    return g, dg, x0, theta_m


def _static(pr: Printer) -> str:
    g, dg, x0, _ = static_equations()
    lines = ["def static_compression(theta_o, p):",
             '    """Spring compression x [m] at rest at link angle theta_o [rad]: Newton on the link\'s',
             f'    rate at rest (the rigid graph), {NEWTON_ITERATIONS} steps from its linearisation."""',
             f"    {', '.join(q.name for q in PARAMETERS)} = p",
             f"    x = {pr.doprint(x0)}",
             f"    for _ in range({NEWTON_ITERATIONS}):",
             f"        g = {pr.doprint(g)}",
             f"        dg = {pr.doprint(dg)}",
             "        x -= g / dg",
             "    return x"]
    return "\n".join(lines) + "\n"


def generate(flavour: str = "math") -> str:
    """Source text of the generated module in ``flavour`` (``math`` or ``numpy``)."""
    pr = Printer(flavour)
    twin = " (numpy twin: every argument may be an array)" if flavour == "numpy" else ""
    parts = [
        f'"""GENERATED by codegen/plant.py from the bond graph{twin} -- do not edit."""',
        IMPORTS[flavour],
        "",
        f"STATES = {STATES!r}",
        f"INPUTS = {INPUTS!r}",
        f"PARAMETERS = {tuple(q.name for q in PARAMETERS)!r}",
        "",
    ]
    for variant in BELT_VARIANTS:
        eq, rates, jac = variant_equations(variant)
        parts.append(_function(pr, f"rhs_{variant}", rates,
                               f"dX/dt [SI] of the {variant}-belt APVSEA, X = {', '.join(STATES)}."))
        parts.append(_function(pr, f"jac_{variant}", list(jac), f"d(rhs_{variant})/dX, 36 entries, row-major."))
        parts.append(_function(pr, f"force_{variant}", [eq.effort[SPRING_BOND]],
                               "Spring force F = k x + k3 x^3 + b dx/dt [N].", flat=False))
        parts.append(_function(pr, f"energy_{variant}", [storage_energy(eq)],
                               "Stored energy [J]: kinetic, spring, belt-02 contact, gravity (0 hanging down); "
                               "derived from the graph's storages and displacement-modulated sources.", flat=False))
        parts.append(_substep(pr, f"substep_{variant}", substep(rates, jac),
                              f"X after one sub-step h [s] of the linearly implicit midpoint rule ({variant} belt)."))
    if flavour == "math":
        parts.append(_static(pr))
    return "\n".join(parts[:7]) + "\n\n" + "\n\n".join(parts[7:])


def files() -> dict[Path, str]:
    """Generated path -> text."""
    return {path: generate(flavour) for flavour, path in TARGETS.items()}
