"""The supervisor's ARRs as Python: ``rfdi_fmu/_arrs.py``, from the ARRs derived in :mod:`rfdi_fmu.arr`.

Every ARR is linear in *channel terms* ``D^n g(t)``: ``g`` one of :data:`CHANNELS` (the three
sensor readings, ``sin(theta_o)`` and the torque command), ``D^n`` its n-th time derivative
(n <= 2).  The generated module gives, as plain Python in the parameter values:

* ``residual_terms(p)``: per ARR the list ``(channel, order, coefficient)`` of the nominal
  residual (the bounded inputs at zero);
* ``uncertainty_terms(p)``: per ARR ``{parameter: [(channel, order, coefficient), ...]}``, the
  Djeziri uncertain parts ``z_i = p_i dr/dp_i`` of a multiplicative uncertainty on ``p_i``;
* ``bound_terms(p)``: per ARR ``{bound: coefficient}``: unknown-but-bounded quantities
  (``tau_h`` in ARR1, the spring deflection ``x`` left out of ARR3) and their gains;
* ``SIGNATURES``, ``STRUCTURE``, ``FILTERED`` (ARRs with derivatives, evaluated through the
  filtered differentiator), ``UNITS``, ``FILTER_ORDER`` (order of that filter);
* ``fused_fdi(p, phi, g_prev, g_now, floor)``: the per-sample work of the supervisor's
  detection as straight-line float code: the residual filter's update on every channel
  (:class:`rfdi_fmu.differentiator.Differentiator`), the residuals (``Residuals.update``) and
  the adaptive thresholds (``Thresholds.adaptive``), with only the terms the ARRs contain.
  Same operations as the matrix form, summed left to right instead of by BLAS (the results
  agree to rounding).

``tests/test_codegen.py`` regenerates the module and compares, so it cannot drift from the
bond graph.  Run ``python -m codegen`` after changing the graph.
"""
from __future__ import annotations

from pathlib import Path

import sympy as sp

from plant_model.parameters import PARAMETERS
from rfdi_fmu.arr import (BOUNDED, FAULT_EQUATIONS, TORQUE_GAIN, derive_arrs, measured, signature_matrix, t,
                          uncertain_parameters)

from .printer import Printer

CHANNELS = ("theta_m", "theta_o", "x", "sin_theta_o", "tau_cmd")
FILTER_ORDER = 3
"""Order of the residuals' filter H(s) = (wc/(s+wc))^n: s^2 H must stay proper."""
TARGET = Path(__file__).resolve().parent.parent / "rfdi_fmu" / "_arrs.py"


def _channel_of(dep: sp.Expr) -> tuple[int, int]:
    """``dep`` = D^n g(t) -> (channel index, n)."""
    order = 0
    if isinstance(dep, sp.Derivative):
        order = sum(c for _, c in dep.variable_count)
        dep = dep.expr
    for i, name in enumerate(CHANNELS):
        if name == "sin_theta_o":
            g = sp.sin(measured("theta_o"))
        else:
            g = measured(name)
        if dep == g:
            return i, order
    raise ValueError(f"{dep} is not a channel term")


def decompose(expr: sp.Expr):
    """``expr`` -> (channel terms [(channel, order, coef)], {bounded symbol name: coef})."""
    terms, bounded = [], {}
    for term in sp.Add.make_args(sp.expand(expr)):
        coef, dep = term.as_independent(t, as_Add=False)
        if dep == 1:
            (s,) = coef.free_symbols & {sp.Symbol(n, real=True) for n in BOUNDED}
            bounded[s.name] = sp.simplify(coef / s)
            continue
        ch, order = _channel_of(dep)
        terms.append((ch, order, coef))
    return sorted(terms, key=lambda x: (x[0], x[1])), bounded


_PR = Printer("math")


def _coef(expr) -> str:
    expr = sp.simplify(expr.subs(sp.Symbol(TORQUE_GAIN, real=True), 1))
    return _PR.doprint(expr)


def _terms_src(terms) -> str:
    return "[" + ", ".join(f"({c}, {o}, {_coef(k)})" for c, o, k in terms) + "]"


def fused_model():
    """(plant parameter names, ARR names, filtered flags, nominal terms per ARR, uncertain parts
    per ARR as [(parameter, terms)], bounded inputs per ARR {name: coefficient}): what
    ``rfdi_fmu/_arrs.py`` is printed from (and the C of :mod:`codegen.supervisor_c`)."""
    arrs = derive_arrs()
    names = tuple(p.name for p in PARAMETERS if p.group == "plant")
    terms, unc, filtered, bounds = [], [], [], []
    for a in arrs:
        tt, bounded = decompose(a.expr)
        if any(o >= FILTER_ORDER for _, o, _ in tt):
            raise ValueError(f"{a.spec.name}: derivative order >= the filter order {FILTER_ORDER}")
        terms.append(tt)
        filtered.append(any(o > 0 for _, o, _ in tt))
        balance = sp.expand(a.expr / a.scale)          # the junction relation itself
        unc.append([])
        for p in uncertain_parameters(balance):
            sym = sp.Symbol(p, real=True)
            z, _ = decompose(sp.expand(a.scale * sym * sp.diff(balance, sym)))
            unc[-1].append((p, z))
        b = {k: v for k, v in bounded.items() if k != "tau_ext"}     # tau_ext is the fault
        if a.spec.form == "bound":
            b["x_max"] = sp.Abs(a.scale)
        bounds.append(b)
    return names, [a.spec.name for a in arrs], filtered, terms, unc, bounds


def generate() -> str:
    arrs = derive_arrs()
    names, _, filtered, fused_terms, fused_unc, bounds = fused_model()
    nominal = [_terms_src(tt) for tt in fused_terms]
    unc = ["{" + ", ".join(f"{p!r}: {_terms_src(z)}" for p, z in entries) + "}" for entries in fused_unc]
    bnd = ["{" + ", ".join(f"{k!r}: {_coef(v)}" for k, v in b.items()) + "}" for b in bounds]
    sig = signature_matrix()
    lines = [
        '"""GENERATED by codegen/arrs.py from the bond graph (rfdi_fmu/arr.py) -- do not edit."""',
        "",
        "from math import sin",
        "",
        f"CHANNELS = {CHANNELS!r}",
        f"ARRS = {tuple(a.spec.name for a in arrs)!r}",
        f"UNITS = {tuple(a.spec.unit for a in arrs)!r}",
        f"FILTERED = {tuple(filtered)!r}",
        f"EXPRESSIONS = {tuple(str(a.expr.subs(sp.Symbol(TORQUE_GAIN, real=True), 1)) for a in arrs)!r}",
        f"STRUCTURE = {tuple(tuple(sorted(a.structure)) for a in arrs)!r}",
        f"FAULT_EQUATIONS = {FAULT_EQUATIONS!r}",
        f"SIGNATURES = {sig!r}",
        f"PARAMETERS = {names!r}",
        f"FILTER_ORDER = {FILTER_ORDER!r}",
        "",
        "",
        "def residual_terms(p):",
        '    """Per ARR: [(channel, derivative order, coefficient)] of the nominal residual."""',
        f"    {', '.join(names)} = (p[n] for n in PARAMETERS)",
        f"    return [{', '.join(nominal)}]",
        "",
        "",
        "def uncertainty_terms(p):",
        '    """Per ARR: {parameter: [(channel, order, coefficient)]} of z_i = p_i dr/dp_i."""',
        f"    {', '.join(names)} = (p[n] for n in PARAMETERS)",
        f"    return [{', '.join(unc)}]",
        "",
        "",
        "def bound_terms(p):",
        '    """Per ARR: {bounded quantity: gain} (human torque tau_h, the deflection bound x_max)."""',
        f"    {', '.join(names)} = (p[n] for n in PARAMETERS)",
        f"    return [{', '.join(bnd)}]",
        "",
        "",
        *_fused_src(names, [a.spec.name for a in arrs], filtered, fused_terms, fused_unc),
    ]
    return "\n".join(lines)


def _fused_src(names, arr_names, filtered, terms, unc) -> list[str]:
    """Source lines of ``fused_fdi`` (see the module doc)."""
    n, ch = FILTER_ORDER, CHANNELS
    state = [f"h{j}_{c}" for c in ch for j in range(n)] + [f"u_{c}" for c in ch]

    def value(i, c, o):
        return f"h{o}_{ch[c]}" if filtered[i] else ch[c]

    def linear(i, tt, prefix):
        return " + ".join(f"{prefix}_{k} * {value(i, c, o)}" for k, (c, o, _) in enumerate(tt)) or "0.0"

    out = [
        "def fused_fdi(p, phi, g_prev, g_now, floor):",
        '    """Residual filter, residuals and adaptive thresholds of one sample in plain floats.',
        "",
        "    ``p``: the parameters (``p['delta_<name>']`` the uncertainty bounds); ``phi``, ``g_prev``,",
        "    ``g_now``: the filter's discretisation (:class:`rfdi_fmu.differentiator.Differentiator`,",
        "    channels in CHANNELS order); ``floor``: the thresholds' sensor and bound part per ARR.",
        "    Returns ``(load, step, state, evaluate)``: ``load(z, u_prev)`` sets the filter state (``z[j][c]``,",
        "    ``u_prev[c]``); ``step(theta_m, theta_o, x, tau_cmd)`` advances it by one sample and returns",
        "    ``(r_1..r_n, a_1..a_n)``; ``state()`` returns ``(z, u_prev)`` as lists; ``evaluate(theta_m,",
        "    theta_o, x)`` returns ``(r_1..r_n, a_1..a_n)`` of the state as it is (the unfiltered ARRs on",
        "    these readings).",
        '    """',
        f"    {', '.join(names)} = (p[n] for n in PARAMETERS)",
        f"    if len(phi) != {n}:",
        f"        raise ValueError(f'filter order {{len(phi)}}: the fused code is generated for {n}')",
    ]
    out.append(f"    ({'), ('.join(', '.join(f'f{j}_{i}' for i in range(n)) for j in range(n))}), = "
               f"[[float(v) for v in row] for row in phi]")
    for g in ("g_prev", "g_now"):
        tag = "gp" if g == "g_prev" else "gn"
        out.append(f"    ({'), ('.join(', '.join(f'{tag}{j}_{c}' for c in ch) for j in range(n))}), = "
                   f"[[float(v) for v in row] for row in {g}]")
    out.append(f"    {', '.join(f'floor_{i}' for i in range(len(arr_names)))}, = (float(v) for v in floor)")
    for i, tt in enumerate(terms):
        if tt:
            out.append(f"    {', '.join(f'c{i}_{k}' for k in range(len(tt)))}, = "
                       f"({', '.join(f'float({_coef(k)})' for _, _, k in tt)},)")
        for m, (name, zt) in enumerate(unc[i]):
            out.append(f"    d{i}_{m} = float(p[{'delta_' + name!r}])")
            out.append(f"    {', '.join(f'c{i}_{m}_{k}' for k in range(len(zt)))}, = "
                       f"({', '.join(f'float({_coef(k)})' for _, _, k in zt)},)")
    out.append(f"    {' = '.join(state)} = 0.0")
    out += [
        "",
        "    def load(z, u_prev):",
        f"        nonlocal {', '.join(state)}",
    ]
    for c in range(len(ch)):
        out.append(f"        {', '.join(f'h{j}_{ch[c]}' for j in range(n))} = "
                   f"{', '.join(f'float(z[{j}][{c}])' for j in range(n))}")
    out.append(f"        {', '.join(f'u_{c}' for c in ch)} = {', '.join(f'float(u_prev[{c}])' for c in range(len(ch)))}")
    out += [
        "",
        "    def state():",
        f"        return ([{'], ['.join(', '.join(f'h{j}_{c}' for c in ch) for j in range(n))}], "
        f"[{', '.join(f'u_{c}' for c in ch)}])",
        "",
        "    def step(theta_m, theta_o, x, tau_cmd):",
        f"        nonlocal {', '.join(state)}",
        "        sin_theta_o = sin(theta_o)",
    ]
    for c in ch:
        rows = [" + ".join(f"f{j}_{i} * h{i}_{c}" for i in range(n)) + f" + gp{j}_{c} * u_{c} + gn{j}_{c} * {c}"
                for j in range(n)]
        out.append(f"        {', '.join(f'h{j}_{c}' for j in range(n))} = (")
        out += [f"            {r}," for r in rows]
        out.append("        )")
        out.append(f"        u_{c} = {c}")
    k = range(len(arr_names))
    tail = []
    for i, name in enumerate(arr_names):
        tail.append(f"        r{i} = {linear(i, terms[i], f'c{i}')}")
        parts = [f"d{i}_{m} * abs({linear(i, zt, f'c{i}_{m}')})" for m, (_, zt) in enumerate(unc[i])]
        tail.append(f"        a{i} = {' + '.join(parts + [f'floor_{i}'])}")
    tail.append(f"        return ({', '.join(f'r{i}' for i in k)}, {', '.join(f'a{i}' for i in k)})")
    out += tail
    out += [
        "",
        "    def evaluate(theta_m, theta_o, x):",
        '        """Residuals and thresholds of the current state (no step): the first sample."""',
        *tail,
        "",
        "    return load, step, state, evaluate",
        "",
    ]
    return out


def files() -> dict[Path, str]:
    """Generated path -> text."""
    return {TARGET: generate()}
