"""Draw a bond graph from its data (layout computed, nothing placed by hand).

Junctions and transformers form the backbone, laid out left to right in breadth-first order
from the first source; a junction hanging off the backbone goes below its parent; one-port
elements are spread around their junction.  Bonds carry a half arrow at the head (power
direction), a causal stroke at the end that receives the effort, and their number.
"""
from __future__ import annotations

import math
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .bondgraph import BondGraph, assign_causality


def layout(bg: BondGraph) -> dict:
    multi = [e.name for e in bg.elements if e.kind in ("0", "1", "TF")]
    nbrs = {n: [] for n in multi}
    for b in bg.bonds:
        if b.tail in nbrs and b.head in nbrs:
            nbrs[b.tail].append(b.head)
            nbrs[b.head].append(b.tail)
    start = next(b.head for b in bg.bonds if bg.element(b.tail).kind == "Se")
    # backbone: the longest simple path from the start through multiport elements
    best: list = []

    def walk(path):
        nonlocal best
        if len(path) > len(best):
            best = list(path)
        for n in nbrs[path[-1]]:
            if n not in path:
                walk(path + [n])
    walk([start])
    pos = {n: (2.2 * i, 0.0) for i, n in enumerate(best)}
    pending = [n for n in multi if n not in pos]
    while pending:                       # branches below their parent, loose parts to the right
        n = next((m for m in pending if any(p in pos for p in nbrs[m])), pending[0])
        parent = next((p for p in nbrs[n] if p in pos), None)
        if parent is None:
            pos[n] = (max(x for x, _ in pos.values()) + 3.0, 0.0)
        else:
            pos[n] = (pos[parent][0], pos[parent][1] - 1.8)
        pending.remove(n)
    for j in multi:                      # one-ports around their junction
        leaves = [b.tail if b.head == j else b.head for b in bg.bonds_of(j)]
        leaves = [l for l in leaves if l not in pos]
        free = [90, 270, 135, 45, 225, 315, 180, 0]
        if pos[j][1] < 0:
            free = [270, 225, 315, 180, 0, 135, 45]
        for leaf, ang in zip(leaves, free):
            r = 1.25
            pos[leaf] = (pos[j][0] + r * math.cos(math.radians(ang)), pos[j][1] + r * math.sin(math.radians(ang)))
    return pos


def label(el) -> str:
    if el.kind in ("0", "1"):
        return el.kind
    short = {"Se": "Se", "I": "I", "C": "C", "R": "R", "TF": "TF"}[el.kind]
    name = el.name.split("_", 1)[1] if "_" in el.name else el.name
    return f"{'MSe' if el.name.startswith('MSe') else short}:{name}"


def draw(bg: BondGraph, path: Path) -> Path:
    pos = layout(bg)
    caus = assign_causality(bg)
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    fig = Figure(figsize=(1.4 * (max(xs) - min(xs) + 2), 1.4 * (max(ys) - min(ys) + 2)))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for b in bg.bonds:
        (x0, y0), (x1, y1) = pos[b.tail], pos[b.head]
        d = math.hypot(x1 - x0, y1 - y0)
        ux, uy = (x1 - x0) / d, (y1 - y0) / d
        sh = 0.32
        ax0, ay0, ax1, ay1 = x0 + sh * ux, y0 + sh * uy, x1 - sh * ux, y1 - sh * uy
        ax.plot([ax0, ax1], [ay0, ay1], "k-", lw=1.2)
        px, py = -uy, ux                                     # half arrow at the head
        ax.plot([ax1, ax1 - 0.18 * ux + 0.12 * px], [ay1, ay1 - 0.18 * uy + 0.12 * py], "k-", lw=1.2)
        setter = caus.effort_from[b.number]                  # stroke where the effort arrives
        sx, sy = (ax1, ay1) if setter == b.tail else (ax0, ay0)
        ax.plot([sx - 0.12 * px, sx + 0.12 * px], [sy - 0.12 * py, sy + 0.12 * py], "r-", lw=2)
        ax.text((ax0 + ax1) / 2 - 0.15 * px, (ay0 + ay1) / 2 - 0.15 * py, str(b.number), color="tab:blue",
                fontsize=8, ha="center", va="center")
    for el in bg.elements:
        x, y = pos[el.name]
        ax.text(x, y, label(el), ha="center", va="center", fontsize=10 if el.kind in "01" else 9,
                fontweight="bold" if el.kind in ("0", "1") else None)
    for state, junction in bg.displacements.items():
        x, y = pos[junction]
        ax.text(x + 0.35, y + 0.3, f"Df:{state}", fontsize=7, color="tab:green")
    x, y = pos["C_k"]
    ax.text(x + 0.1, y - 0.35, "Df:x (potentiometer)", fontsize=7, color="tab:green")
    ax.set_title(bg.name + " - causal strokes red, bond numbers blue")
    ax.set_aspect("equal")
    ax.axis("off")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


if __name__ == "__main__":
    from .bondgraph import BELT_VARIANTS, apvsea
    here = Path(__file__).resolve().parent.parent / "docs" / "figures"
    for v in BELT_VARIANTS:
        print(draw(apvsea(v), here / f"bondgraph_{v}.png"))
