"""Analytical redundancy relations (ARRs) of the APVSEA, derived from its bond graph.

The rigid-belt graph of :func:`plant_model.bondgraph.apvsea` is turned into a set of
*tagged* equations (every junction relation, every constitutive law, the three sensor
equations), with the sensors in derivative causality: the measured angles ``theta_m``,
``theta_o`` [rad] and the measured spring compression ``x`` [m] are known functions of time,
every bond's effort and flow is unknown.  The balances of the junctions that carry a second
source of information (see :data:`ARR_SPECS`) are set aside; all other equations are solved
one unknown at a time (ranking), which determines every unknown exactly once; substituting
into each set-aside balance gives an ARR in measured signals only, and the union of the tags
of the equations used is its *structure* (which the fault signature matrix is built from).

* ARR1 (1_o effort balance, [N m]): ``alpha (k x + b x') - I_o th_o'' - b_o th_o' - W l_c sin th_o
  + tau_h + tau_ext`` -- the paper's eq. (11) with the modelled gravity in place of ``u_hat``.
* ARR2 (0_s flow balance, integrated and scaled by the spring stiffness, [N]):
  ``k (beta th_m - alpha th_o - x)`` -- the paper's eq. (12) with ``alpha`` restored and
  without its ``b`` term (the derivative of the same relation: adds noise, no information).
* ARR3 (ARR2 without the potentiometer, in motor angle, [rad]): ``th_m - gamma th_o``,
  ``gamma = alpha/beta``; consistent while ``|x| <= x_max``, i.e. ``|r3| <= x_max / beta``
  (the paper's eq. (16), signed and with the spring deflection in the band).
* ARR4 (1_m effort balance, [N m]): ``g_tau tau_cmd - J_m th_m'' - b_m th_m' - beta (k x + b x')``
  (new: needed for Mb = Ib = 1, cable and motor side).

The supervisor's model is the nominal plant: effect parameters (group ``effect``) are at
their defaults, which switch the effects off.  ``g_tau`` is the motor's torque gain
(applied / commanded torque, nominal 1), the handle for the torque-constant uncertainty.
Only the build-time generator :mod:`codegen.arrs` imports this module (sympy is not needed at run time).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp
from sympy.core.function import AppliedUndef

from plant_model.bondgraph import BondGraph, apvsea
from plant_model.parameters import BY_NAME, PARAMETERS

t = sp.Symbol("t", real=True)
MEASURED = ("theta_m", "theta_o", "x")
"""Sensor readings [rad, rad, m] (known functions of time in the ARRs)."""
INPUT_CMD = "tau_cmd"
"""The supervisor's own motor torque command [N m] (known)."""
BOUNDED = ("tau_h", "tau_ext")
"""Inputs that are unknown but nominally zero: the human torque (bounded by ``tau_h_max``)
and the unexpected external torque (a fault)."""
TORQUE_GAIN = "g_tau"

POT_ELEMENT = "C_k"
"""The potentiometer measures the displacement of this C element."""


@dataclass(frozen=True)
class ARRSpec:
    name: str
    junction: str
    balance: str          # "effort" (1-junction) or "flow" (0-junction)
    form: str = "as_is"   # "as_is", "position" (integrate, scale by stiffness), "bound" (ARR2 w/o pot)
    unit: str = ""
    description: str = ""


ARR_SPECS: tuple[ARRSpec, ...] = (
    ARRSpec("ARR1", "1_o", "effort", unit="N m", description="output-link torque balance"),
    ARRSpec("ARR2", "0_s", "flow", "position", unit="N",
            description="spring kinematics: k (beta th_m - alpha th_o - x)"),
    ARRSpec("ARR3", "0_s", "flow", "bound", unit="rad",
            description="transmission ratio: th_m - gamma th_o, band x_max/beta"),
    ARRSpec("ARR4", "1_m", "effort", unit="N m", description="motor-side torque balance"),
)

FAULT_EQUATIONS = {
    "motor_encoder": "sensor:theta_m",
    "link_encoder": "sensor:theta_o",
    "potentiometer": "sensor:x",
    "timing_belt": "TF_alpha:flow",
    "cable": "MSe_m:law",
    "external_force": "Se_ext:law",
}
"""The one equation each component's fault invalidates.  The broken timing belt 02 breaks
the *flow* relation of TF_alpha; with the massless moving plant its effort relation stays
true (no force on either side), so ARR1 and ARR4 stay consistent."""


@dataclass(frozen=True)
class Equation:
    tag: str
    expr: sp.Expr       # expr == 0


@dataclass(frozen=True)
class DerivedARR:
    spec: ARRSpec
    expr: sp.Expr                  # in measured functions of t, parameter symbols, tau_h, tau_ext
    structure: frozenset           # tags of the equations used
    scale: sp.Expr                 # the factor the junction balance was multiplied by


def _fn(name: str):
    return sp.Function(name, real=True)(t)


def measured(name: str):
    """The sensor reading ``name`` as a function of time (``theta_m``, ``theta_o``, ``x``, ``tau_cmd``)."""
    return _fn(f"{name}_meas") if name in MEASURED else _fn(name)


def param_symbols() -> dict[str, sp.Symbol]:
    return {p.name: sp.Symbol(p.name, real=True) for p in PARAMETERS}


def equations(bg: BondGraph) -> list[Equation]:
    """Every junction relation, constitutive law and sensor equation of ``bg``, tagged
    ``<element>:<relation>`` or ``sensor:<signal>``."""
    P = param_symbols()
    e = {b.number: _fn(f"e{b.number}") for b in bg.bonds}
    f = {b.number: _fn(f"f{b.number}") for b in bg.bonds}
    disp = {name: _fn(f"{name}_disp") for name in bg.displacements}
    effects_off = {P[p.name]: p.default for p in PARAMETERS if p.group == "effect"}
    # the supervisor's model: the link inside its joint range (no end-stop torque), the
    # brake released (fault detection runs only while the motor drives, docs/rfdi.md)
    effects_off.update({P[p.name]: 0 for p in PARAMETERS if p.group == "safety"})
    ns = dict(P, sin=sp.sin, brake=sp.Integer(0), cos=sp.cos, tanh=sp.tanh, Max=sp.Max, Min=sp.Min,
              theta_o=disp["theta_o"], theta_m=disp["theta_m"],
              tau_act=sp.Symbol(TORQUE_GAIN, real=True) * measured(INPUT_CMD),
              **{n: sp.Symbol(n, real=True) for n in BOUNDED})
    out: list[Equation] = []

    def law(el, **extra):
        return sp.sympify(el.law, locals=dict(ns, **extra)).subs(effects_off)

    for el in bg.elements:
        bonds = bg.bonds_of(el.name)
        if el.kind in ("Se", "Sf", "I", "C", "R"):
            (b,) = bonds
            n = b.number
            if el.kind == "Se":
                out.append(Equation(f"{el.name}:law", e[n] - law(el)))
            elif el.kind == "I":
                out.append(Equation(f"{el.name}:law", e[n] - law(el) * sp.Derivative(f[n], t)))
            elif el.kind == "R":
                fl = sp.Symbol("f")
                out.append(Equation(f"{el.name}:law", e[n] - law(el, f=fl).subs(fl, f[n])))
            elif el.kind == "C":
                q = _fn(f"q_{el.name}")
                qs = sp.Symbol("q")
                out.append(Equation(f"{el.name}:law", e[n] - law(el, q=qs).subs(qs, q)))
                out.append(Equation(f"{el.name}:displacement", f[n] - sp.Derivative(q, t)))
                if el.name == POT_ELEMENT:
                    out.append(Equation("sensor:x", q - measured("x")))
            else:
                raise ValueError(f"{el.name}: {el.kind} not supported")
        elif el.kind == "TF":
            b1, b2 = bonds
            tail, head = (b1, b2) if b1.head == el.name else (b2, b1)   # tail bond points into the TF
            r = law(el)
            out.append(Equation(f"{el.name}:flow", f[head.number] - r * f[tail.number]))
            out.append(Equation(f"{el.name}:effort", e[tail.number] - r * e[head.number]))
        elif el.kind in ("0", "1"):
            same, summed = (e, f) if el.kind == "0" else (f, e)
            for a, c in zip(bonds, bonds[1:]):
                out.append(Equation(f"{el.name}:{'effort' if el.kind == '0' else 'flow'}",
                                    same[a.number] - same[c.number]))
            total = sum((1 if b.head == el.name else -1) * summed[b.number] for b in bonds)
            out.append(Equation(f"{el.name}:{'flow' if el.kind == '0' else 'effort'}:balance", total))
    for name, junction in bg.displacements.items():
        b = bg.bonds_of(junction)[0]
        out.append(Equation(f"{junction}:displacement", f[b.number] - sp.Derivative(disp[name], t)))
        out.append(Equation(f"sensor:{name}", disp[name] - measured(name)))
    return out


def _unknowns(expr: sp.Expr, unknown: set) -> set:
    return {a for a in expr.atoms(AppliedUndef) if a in unknown}


def _rank(eqs: list[Equation], unknown: set):
    """Solve the equations one unknown at a time; return ``{unknown: (expr, tags)}``.

    Raises ValueError if an unknown stays undetermined or an equation is left over (the set
    aside balances must be the only redundant equations).
    """
    solved: dict = {}
    pending = list(eqs)
    progress = True
    while pending and progress:
        progress = False
        for eq in list(pending):
            expr = eq.expr
            tags = {eq.tag}
            for u in _unknowns(expr, set(solved)):
                tags |= solved[u][1]
            expr = expr.subs({u: solved[u][0] for u in _unknowns(expr, set(solved))}).doit()
            left = _unknowns(expr, unknown - set(solved))
            if len(left) != 1:
                if not left:
                    raise ValueError(f"equation {eq.tag} is redundant: an extra ARR {sp.simplify(expr)}")
                continue
            (u,) = left
            if expr.has(sp.Derivative(u, t)):
                continue      # only under a derivative: it would need integral causality
            sol = sp.solve(expr, u)
            if len(sol) != 1:
                raise ValueError(f"equation {eq.tag} not solvable for {u}")
            solved[u] = (sp.expand(sol[0]), frozenset(tags))
            pending.remove(eq)
            progress = True
    missing = unknown - set(solved)
    if missing or pending:
        raise ValueError(f"ranking incomplete: unknowns {missing}, equations {[e.tag for e in pending]}")
    return solved


def _substitute(eq: Equation, solved: dict) -> tuple[sp.Expr, frozenset]:
    expr, tags = eq.expr, {eq.tag}
    for u in _unknowns(expr, set(solved)):
        tags |= solved[u][1]
    expr = expr.subs({u: v for u, (v, _) in solved.items()}).doit()
    return sp.expand(expr), frozenset(tags)


@lru_cache(maxsize=None)
def derive_arrs() -> tuple[DerivedARR, ...]:
    """The ARRs of :data:`ARR_SPECS` from the rigid-belt APVSEA bond graph."""
    bg = apvsea("rigid")
    eqs = equations(bg)
    balances = {f"{s.junction}:{s.balance}:balance" for s in ARR_SPECS}
    unknown = set()
    for eq in eqs:
        unknown |= {a for a in eq.expr.atoms(AppliedUndef)
                    if not str(a.func).endswith("_meas") and str(a.func) != INPUT_CMD}
    solved = _rank([q for q in eqs if q.tag not in balances], unknown)
    P = param_symbols()
    out = []
    for spec in ARR_SPECS:
        (eq,) = [q for q in eqs if q.tag == f"{spec.junction}:{spec.balance}:balance"]
        expr, tags = _substitute(eq, solved)
        # orient effort balances so that the source term of the junction is positive
        scale = sp.Integer(1)
        if spec.form in ("position", "bound"):
            pos = sp.integrate(expr, t)
            if sp.simplify(sp.diff(pos, t) - expr) != 0 or pos.has(sp.Integral):
                raise ValueError(f"{spec.name}: flow balance is not the derivative of a position relation")
            pos = sp.expand(pos)
            x = measured("x")
            # orient: positive when the measured compression is smaller than the kinematic one
            sign = -sp.sign(pos.coeff(x))
            pos = sign * pos
            if spec.form == "position":
                stiffness = sp.diff(sp.sympify(bg.element(POT_ELEMENT).law, locals={**P, "q": sp.Symbol("q")}),
                                    sp.Symbol("q")).subs({P[p.name]: p.default for p in PARAMETERS
                                                          if p.group == "effect"}).subs(sp.Symbol("q"), 0)
                scale = stiffness
                expr = sp.expand(stiffness * pos)
            else:
                beta = P["beta"]
                expr = sp.expand((pos + x).subs(x, 0) / beta)    # the encoders' prediction of x, in motor rad
                tags = (tags - {"sensor:x"}) | {f"{POT_ELEMENT}:bound"}
                scale = 1 / beta
        else:
            g = sp.Symbol(TORQUE_GAIN, real=True)
            src = expr.coeff(measured(INPUT_CMD)) if expr.has(measured(INPUT_CMD)) else expr.coeff(
                sp.Symbol("tau_ext", real=True))
            if src.subs(g, 1).is_negative:
                expr, scale = -expr, sp.Integer(-1)
        out.append(DerivedARR(spec, expr, tags, scale))
    return tuple(out)


def signature_matrix() -> dict[str, tuple[int, ...]]:
    """``{component: (s1, .., s4)}``: 1 when the ARR uses the equation the fault invalidates."""
    arrs = derive_arrs()
    return {c: tuple(int(tag in a.structure) for a in arrs) for c, tag in FAULT_EQUATIONS.items()}


def uncertain_parameters(expr: sp.Expr) -> list[str]:
    """Plant parameters (and ``g_tau``) in ``expr`` whose uncertainty enters the threshold."""
    names = sorted(s.name for s in expr.free_symbols if s.name in BY_NAME or s.name == TORQUE_GAIN)
    return names
