"""The APVSEA as a bond graph held as data, its causality, and the state equations it implies.

A bond graph here is a set of :class:`Element` (sources, storages, resistors, transformers,
junctions) joined by directed :class:`Bond` (half arrow from ``tail`` to ``head``; power is
positive in that direction).  Constitutive laws are strings in the parameter names of
:mod:`plant_model.parameters`, parsed by sympy.

* :func:`assign_causality` is the sequential causality assignment procedure (SCAP, Karnopp):
  fixed-causality sources first, then storages in integral causality, then resistors, each
  followed by propagation through junctions and transformers.
* :func:`derive` walks the causal graph and returns every bond's effort and flow, and the
  derivative of every state, as sympy expressions of the states and inputs: the state
  equations "follow from" the graph and are never typed in a second time.

Sign conventions (SI): motor angle ``theta_m`` [rad], output-link angle ``theta_o`` [rad]
(0 = link hanging straight down, positive in the direction the motor drives it), spring
compression ``x = beta*theta_m - alpha*theta_o`` [m] (positive when the nut pushes the
link), and the spring force ``F = k x + k3 x^3 + b dx/dt`` [N].
"""
from __future__ import annotations


from dataclasses import dataclass, field
from functools import lru_cache
from typing import Iterable

import sympy as sp

from .parameters import BY_NAME

KINDS = {"Se", "Sf", "I", "C", "R", "TF", "0", "1"}


@dataclass(frozen=True)
class Element:
    """A bond-graph element.

    ``law``: Se/Sf the source value; I the inertia (flow = momentum / law); C the effort as a
    function of the displacement ``q``; R the effort as a function of the flow ``f``; TF the
    modulus ``r`` with ``f_head = r f_tail`` and ``e_tail = r e_head``.  ``state`` names the
    storage's state (an I's is its flow, a C's its displacement).
    """

    name: str
    kind: str
    law: str = ""
    state: str = ""
    label: str = ""


@dataclass(frozen=True)
class Bond:
    number: int
    tail: str
    head: str


@dataclass(frozen=True)
class BondGraph:
    """Elements, bonds, and the junction displacements measured by position sensors."""

    name: str
    elements: tuple[Element, ...]
    bonds: tuple[Bond, ...]
    displacements: dict = field(default_factory=dict)  # state name -> 1-junction whose flow it integrates
    inputs: tuple[str, ...] = ()

    def element(self, name: str) -> Element:
        for e in self.elements:
            if e.name == name:
                return e
        raise KeyError(name)

    def bonds_of(self, name: str) -> list[Bond]:
        return [b for b in self.bonds if name in (b.tail, b.head)]

    def validate(self) -> None:
        """Check kinds, bond ends and element arities; raise ValueError naming the fault."""
        names = [e.name for e in self.elements]
        if len(set(names)) != len(names):
            raise ValueError(f"bond graph {self.name}: duplicate element names")
        for e in self.elements:
            if e.kind not in KINDS:
                raise ValueError(f"element {e.name}: unknown kind {e.kind}")
            n = len(self.bonds_of(e.name))
            if e.kind in ("Se", "Sf", "I", "C", "R") and n != 1:
                raise ValueError(f"element {e.name} ({e.kind}) needs one bond, has {n}")
            if e.kind == "TF" and n != 2:
                raise ValueError(f"element {e.name} (TF) needs two bonds, has {n}")
        for b in self.bonds:
            for end in (b.tail, b.head):
                if end not in names:
                    raise ValueError(f"bond {b.number}: unknown element {end}")


def _apvsea(belt: str) -> BondGraph:
    """The APVSEA bond graph (figure 7 of the paper, extended; see docs/model.md).

    ``belt``: ``"rigid"`` timing belt 02 (nominal), ``"broken"`` (the belt's bond to the
    link replaced by a zero-force source on the moving plant), ``"backlash"`` (a compliant
    contact with a dead zone in series with timing belt 02).
    """
    E = Element
    el = [
        E("MSe_m", "Se", "tau_act", label="motor-01 torque (after cable, saturation)"),
        E("1_m", "1", label="motor-01 speed"),
        E("I_Jm", "I", "J_m", state="omega_m", label="motor-side inertia"),
        E("R_bm", "R", "b_m*f + beta*F_c_screw*tanh(beta*f/(alpha*omega_s))"
          " + brake*tau_brake*tanh((k_brake*(theta_m - theta_brake) + c_brake*f)/tau_brake)",
          label="motor/screw friction, holding brake (brake = 1)"),
        E("TF_beta", "TF", "beta", label="timing belt 01 + ball screw"),
        E("0_s", "0", label="spring force"),
        E("1_k", "1", label="spring compression rate"),
        E("C_k", "C", "k*q + k3*q**3", state="x", label="series spring"),
        E("R_b", "R", "b*f", label="spring damper"),
        E("1_o", "1", label="output-link speed"),
        E("I_Io", "I", "I_o", state="omega_o", label="output link (and moving plant)"),
        E("R_bo", "R", "b_o*f + tau_c_link*tanh(f/omega_s)", label="link joint friction"),
        E("R_stop", "R", "k_stop*(Max(theta_o - theta_stop, 0) + Min(theta_o + theta_stop, 0))"
          " + b_stop*f*(Max(theta_o - theta_stop, 0) - Min(theta_o + theta_stop, 0))",
          label="end stops of the joint range (Hunt-Crossley contact)"),
        E("MSe_g", "Se", "-W*l_c*sin(theta_o)", label="gravity torque"),
        E("Se_h", "Se", "tau_h", label="human torque"),
        E("Se_ext", "Se", "tau_ext", label="unexpected external torque"),
    ]
    B = Bond
    bonds = [
        B(1, "MSe_m", "1_m"), B(2, "1_m", "I_Jm"), B(3, "1_m", "R_bm"), B(4, "1_m", "TF_beta"),
        B(5, "TF_beta", "0_s"), B(6, "0_s", "1_k"), B(14, "1_k", "C_k"), B(15, "1_k", "R_b"),
        B(9, "1_o", "I_Io"), B(10, "1_o", "R_bo"), B(11, "MSe_g", "1_o"), B(12, "Se_h", "1_o"),
        B(13, "Se_ext", "1_o"), B(19, "1_o", "R_stop"),
    ]
    if belt == "rigid":
        el.append(E("TF_alpha", "TF", "1/alpha", label="timing belt 02"))
        bonds += [B(7, "0_s", "TF_alpha"), B(8, "TF_alpha", "1_o")]
    elif belt == "broken":
        el.append(E("Se_0", "Se", "0", label="broken belt 02: no force on the moving plant"))
        bonds += [B(7, "Se_0", "0_s")]
    elif belt == "backlash":
        el += [E("1_p", "1", label="moving-plant speed (massless)"),
               E("0_bl", "0", label="belt-02 contact force"),
               E("C_bl", "C", "k_belt*(Max(q - backlash*alpha/2, 0) + Min(q + backlash*alpha/2, 0))",
                 state="delta", label="belt-02 contact with dead zone"),
               E("TF_alpha", "TF", "1/alpha", label="timing belt 02")]
        bonds += [B(7, "0_s", "1_p"), B(16, "1_p", "0_bl"), B(17, "0_bl", "C_bl"),
                  B(18, "0_bl", "TF_alpha"), B(8, "TF_alpha", "1_o")]
    else:
        raise ValueError(f"belt variant {belt!r}: expected rigid, broken or backlash")
    return BondGraph(name=f"APVSEA ({belt} belt 02)", elements=tuple(el), bonds=tuple(bonds),
                     displacements={"theta_m": "1_m", "theta_o": "1_o"},
                     inputs=("tau_act", "tau_h", "tau_ext", "brake", "theta_brake"))


BELT_VARIANTS = ("rigid", "broken", "backlash")
SPRING_BOND = 6
"""The bond ``0_s -> 1_k`` of every variant: its effort is the spring force F [N]."""


@lru_cache(maxsize=None)
def apvsea(belt: str = "rigid") -> BondGraph:
    bg = _apvsea(belt)
    bg.validate()
    return bg


@lru_cache(maxsize=None)
def derived(belt: str = "rigid") -> StateEquations:
    """``derive(apvsea(belt))``, once per process: the generators ask for each variant many
    times (build time only; the result is shared, so callers must not mutate it)."""
    return derive(apvsea(belt))


# ----------------------------------------------------------------------------- causality

@dataclass
class Causality:
    """``effort_from[bond] = element that imposes the bond's effort`` (the other end imposes
    the flow); ``derivative`` lists storages that ended in derivative causality."""

    effort_from: dict
    derivative: list


def assign_causality(bg: BondGraph) -> Causality:
    """Sequential causality assignment (SCAP) with integral causality preferred.

    Raises ValueError if a junction gets conflicting causality or a bond stays unassigned.
    """
    eff: dict[int, str] = {}
    derivative: list[str] = []

    def other(b: Bond, name: str) -> str:
        return b.head if b.tail == name else b.tail

    def set_effort(b: Bond, setter: str) -> bool:
        if b.number in eff:
            if eff[b.number] != setter:
                raise ValueError(f"causality conflict on bond {b.number} ({bg.name})")
            return False
        eff[b.number] = setter
        return True

    def propagate() -> None:
        changed = True
        while changed:
            changed = False
            for e in bg.elements:
                bs = bg.bonds_of(e.name)
                if e.kind == "0":   # exactly one bond imposes the effort on the junction
                    inward = [b for b in bs if b.number in eff and eff[b.number] != e.name]
                    if len(inward) > 1:
                        raise ValueError(f"0-junction {e.name}: two efforts imposed ({bg.name})")
                    if inward:
                        for b in bs:
                            if b is not inward[0]:
                                changed |= set_effort(b, e.name)
                    else:
                        free = [b for b in bs if b.number not in eff]
                        if len(free) == 1 and len(bs) > 1:
                            changed |= set_effort(free[0], other(free[0], e.name))
                elif e.kind == "1":   # exactly one bond imposes the flow (junction sets its effort)
                    strong = [b for b in bs if b.number in eff and eff[b.number] == e.name]
                    if len(strong) > 1:
                        raise ValueError(f"1-junction {e.name}: two flows imposed ({bg.name})")
                    if strong:
                        for b in bs:
                            if b is not strong[0]:
                                changed |= set_effort(b, other(b, e.name))
                    else:
                        free = [b for b in bs if b.number not in eff]
                        if len(free) == 1 and len(bs) > 1:
                            changed |= set_effort(free[0], e.name)
                elif e.kind == "TF":   # effort passes through: one side in, other side out
                    b1, b2 = bs
                    for a, c in ((b1, b2), (b2, b1)):
                        if a.number in eff and c.number not in eff:
                            changed |= set_effort(c, e.name if eff[a.number] != e.name else other(c, e.name))

    for e in bg.elements:                      # 1. sources
        if e.kind in ("Se", "Sf"):
            (b,) = bg.bonds_of(e.name)
            set_effort(b, e.name if e.kind == "Se" else other(b, e.name))
            propagate()
    for e in bg.elements:                      # 2. storages, integral causality preferred
        if e.kind in ("I", "C"):
            (b,) = bg.bonds_of(e.name)
            if b.number in eff:
                integral = (eff[b.number] != e.name) if e.kind == "I" else (eff[b.number] == e.name)
                if not integral:
                    derivative.append(e.name)
                continue
            set_effort(b, other(b, e.name) if e.kind == "I" else e.name)
            propagate()
    for e in bg.elements:                      # 3. resistors: whatever is left, resistance causality
        if e.kind == "R":
            (b,) = bg.bonds_of(e.name)
            if b.number not in eff:
                set_effort(b, e.name)
                propagate()
    missing = [b.number for b in bg.bonds if b.number not in eff]
    if missing:
        raise ValueError(f"{bg.name}: bonds {missing} have no causality")
    return Causality(eff, derivative)


# ----------------------------------------------------------------------------- equations

def symbols_of(names: Iterable[str]) -> dict[str, sp.Symbol]:
    return {n: sp.Symbol(n, real=True) for n in names}


@dataclass(frozen=True)
class StateEquations:
    """What :func:`derive` returns: ``rates[state]`` and every bond's effort and flow."""

    graph: BondGraph
    states: tuple[str, ...]
    rates: dict
    effort: dict
    flow: dict
    symbols: dict


def derive(bg: BondGraph) -> StateEquations:
    """Effort and flow of every bond and the rate of every state, from the causal bond graph.

    Storages must be in integral causality (the APVSEA's are, in all three belt variants);
    a resistor that receives an effort must have a law linear in its flow.
    """
    caus = assign_causality(bg)
    if caus.derivative:
        raise ValueError(f"{bg.name}: storages in derivative causality: {caus.derivative}")
    names = set(BY_NAME) | set(bg.inputs) | set(bg.displacements)
    names |= {e.state for e in bg.elements if e.state}
    sym = symbols_of(names)
    ns = dict(sym, Max=sp.Max, Min=sp.Min, sin=sp.sin, cos=sp.cos, tanh=sp.tanh)
    bonds = {b.number: b for b in bg.bonds}
    e_cache: dict[int, sp.Expr] = {}
    f_cache: dict[int, sp.Expr] = {}

    def law(el: Element, **extra) -> sp.Expr:
        return sp.sympify(el.law, locals=dict(ns, **{k: v for k, v in extra.items()}))

    def junction_sum(j: Element, skip: Bond, value) -> sp.Expr:
        """Signed sum at a junction: inward bonds +, outward -, solved for bond ``skip``."""
        total = 0
        for b in bg.bonds_of(j.name):
            if b is skip:
                continue
            sign = 1 if b.head == j.name else -1
            total += sign * value(b.number)
        sign_skip = 1 if skip.head == j.name else -1
        return -total / sign_skip

    def effort(n: int) -> sp.Expr:
        if n not in e_cache:
            b = bonds[n]
            el = bg.element(caus.effort_from[n])
            if el.kind == "Se":
                v = law(el)
            elif el.kind == "C":
                v = law(el, q=sym[el.state])
            elif el.kind == "R":
                v = law(el, f=flow(n))
            elif el.kind == "0":
                v = effort(next(x.number for x in bg.bonds_of(el.name)
                                if x.number != n and caus.effort_from[x.number] != el.name))
            elif el.kind == "1":
                v = junction_sum(el, b, effort)
            elif el.kind == "TF":
                (o,) = [x for x in bg.bonds_of(el.name) if x.number != n]
                r = law(el)
                v = r * effort(o.number) if b.head == el.name else effort(o.number) / r
            else:
                raise ValueError(f"{el.name} cannot impose an effort")
            e_cache[n] = v
        return e_cache[n]

    def flow(n: int) -> sp.Expr:
        if n not in f_cache:
            b = bonds[n]
            setter = b.head if caus.effort_from[n] == b.tail else b.tail
            el = bg.element(setter)
            if el.kind == "I":
                v = sym[el.state]
            elif el.kind == "R":
                f = sp.Symbol("f")
                sol = sp.solve(sp.Eq(law(el, f=f), effort(n)), f)
                if len(sol) != 1:
                    raise ValueError(f"{el.name}: law not invertible for its flow")
                v = sol[0]
            elif el.kind == "1":
                v = flow(next(x.number for x in bg.bonds_of(el.name)
                              if x.number != n and caus.effort_from[x.number] == el.name))
            elif el.kind == "0":
                v = junction_sum(el, b, flow)
            elif el.kind == "TF":
                (o,) = [x for x in bg.bonds_of(el.name) if x.number != n]
                r = law(el)
                v = r * flow(o.number) if b.tail == el.name else flow(o.number) / r
            else:
                raise ValueError(f"{el.name} cannot impose a flow")
            f_cache[n] = v
        return f_cache[n]

    rates: dict[str, sp.Expr] = {}
    for el in bg.elements:
        if el.kind == "I":
            (b,) = bg.bonds_of(el.name)
            rates[el.state] = effort(b.number) / law(el)   # d(flow)/dt = e / I
        elif el.kind == "C":
            (b,) = bg.bonds_of(el.name)
            rates[el.state] = flow(b.number)
    for state, junction in bg.displacements.items():
        b = bg.bonds_of(junction)[0]
        rates[state] = flow(b.number)
    for n in bonds:
        effort(n), flow(n)
    states = tuple(bg.displacements) + tuple(e.state for e in bg.elements if e.state)
    return StateEquations(bg, states, rates, dict(e_cache), dict(f_cache), sym)
