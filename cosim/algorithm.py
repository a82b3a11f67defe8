"""Fixed-step co-simulation algorithms: Jacobi and Gauss-Seidel.

Both advance every slave from ``t`` to ``t + h`` once per communication step ``h`` [s]
(no step rejection, no iteration). With ``y_j`` a slave's outputs and ``u_i`` the inputs fed
by them:

- Jacobi: every slave takes its inputs from the outputs at ``t``,
  ``u_i = y_j(t)``, then all slaves step (the order does not matter).
- Gauss-Seidel: slaves step one after another in a fixed order; each takes its inputs from
  the latest outputs, ``u_i = y_j(t + h)`` if ``j`` stepped before ``i`` in this step, else
  ``y_j(t)``.

The Gauss-Seidel order comes from the connection graph (:func:`gauss_seidel_order`).
"""
from __future__ import annotations

from typing import Iterable, Sequence

from .system import split_name


def gauss_seidel_order(components: Sequence[str], connections: Iterable[tuple[str, str]]) -> list[str]:
    """Order in which Gauss-Seidel steps the components.

    Graph: an edge ``a -> b`` for every connection from an output of ``a`` to an input of
    ``b`` (self-loops ignored). The strongly connected components (Tarjan) are placed in
    topological order, so every component steps after all the components that feed it,
    except inside a cycle. A cycle is broken deterministically: among its not yet placed
    members, the one with the fewest inputs from other not yet placed members goes next
    (ties: declaration order). Edges from a member placed later to one placed earlier are the
    broken ones: they carry the previous step's value. Between independent parts,
    declaration order decides.
    """
    names = list(components)
    rank = {n: i for i, n in enumerate(names)}
    succ: dict[str, set[str]] = {n: set() for n in names}
    for source, target in connections:
        a, b = split_name(source)[0], split_name(target)[0]
        if a != b:
            succ[a].add(b)
    pred: dict[str, set[str]] = {n: set() for n in names}
    for a, bs in succ.items():
        for b in bs:
            pred[b].add(a)

    # Tarjan's strongly connected components, visiting in declaration order.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    sccs: list[list[str]] = []

    def visit(v: str):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(succ[v], key=rank.get):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.append(w)
                if w == v:
                    break
            sccs.append(sorted(scc, key=rank.get))

    for v in names:
        if v not in index:
            visit(v)

    # Kahn's algorithm on the condensation; ties by the first-declared member.
    scc_of = {v: i for i, scc in enumerate(sccs) for v in scc}
    scc_pred = [{scc_of[u] for v in scc for u in pred[v]} - {i} for i, scc in enumerate(sccs)]
    placed: set[int] = set()
    order: list[str] = []
    while len(placed) < len(sccs):
        ready = [i for i in range(len(sccs)) if i not in placed and scc_pred[i] <= placed]
        i = min(ready, key=lambda j: rank[sccs[j][0]])
        placed.add(i)
        members = list(sccs[i])
        while members:
            nxt = min(members, key=lambda v: (len(pred[v] & set(members)), rank[v]))
            members.remove(nxt)
            order.append(nxt)
    return order


class Jacobi:
    """Jacobi: set every slave's inputs from the outputs at ``t``, then step all slaves."""

    name = "jacobi"

    def setup(self, execution):
        """Bind to the execution's slaves (declaration order)."""
        self._slaves = list(execution.slaves.values())

    def program(self) -> list[tuple]:
        """The calls of one step in order, ``(slave, "set" | "step" | "get")``, for the C step
        loop (:mod:`cosim.native`); :meth:`step` makes the same calls."""
        return [(s, "set") for s in self._slaves] + [(s, a) for s in self._slaves for a in ("step", "get")]

    def step(self, t: float, h: float):
        """One communication step from ``t`` to ``t + h`` [s]."""
        slaves = self._slaves
        for s in slaves:
            s.set_inputs()
        for s in slaves:
            s.do_step(t, h)
            s.get_outputs()


class GaussSeidel:
    """Gauss-Seidel: per slave in ``order``, set its inputs from the latest outputs, step it,
    read its outputs.

    Args:
        order: component names in stepping order; default :func:`gauss_seidel_order` of the
            system's connection graph.
    """

    name = "gauss-seidel"

    def __init__(self, order: Sequence[str] | None = None):
        self.order = list(order) if order is not None else None

    def setup(self, execution):
        """Resolve the order (kept as ``sequence``) and bind to the execution's slaves."""
        sequence = self.order
        if sequence is None:
            sequence = gauss_seidel_order(list(execution.slaves), execution.system.connections)
        if sorted(sequence) != sorted(execution.slaves):
            raise ValueError(f"Gauss-Seidel order {sequence} is not a permutation of the components")
        self.sequence = sequence
        self._slaves = [execution.slaves[n] for n in sequence]
        self._calls = [(s.set_inputs, s.do_step, s.get_outputs) for s in self._slaves]

    def program(self) -> list[tuple]:
        """The calls of one step in order, ``(slave, "set" | "step" | "get")``, for the C step
        loop (:mod:`cosim.native`); :meth:`step` makes the same calls."""
        return [(s, a) for s in self._slaves for a in ("set", "step", "get")]

    def step(self, t: float, h: float):
        """One communication step from ``t`` to ``t + h`` [s]."""
        for set_inputs, do_step, get_outputs in self._calls:
            set_inputs()
            do_step(t, h)
            get_outputs()


ALGORITHMS = {"jacobi": Jacobi, "gauss-seidel": GaussSeidel}


def make_algorithm(algorithm) -> Jacobi | GaussSeidel:
    """An algorithm object from its name (``"jacobi"``, ``"gauss-seidel"``) or as given."""
    if isinstance(algorithm, str):
        try:
            return ALGORITHMS[algorithm.lower()]()
        except KeyError:
            raise ValueError(f"unknown algorithm {algorithm!r}; choose from {sorted(ALGORITHMS)}") from None
    return algorithm
