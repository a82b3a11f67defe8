"""The project's own Python files, each read and parsed once per test session (the layer and
generated-code checks walk the same trees)."""
from __future__ import annotations

import ast
import functools
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def python_files(folder: str) -> list[Path]:
    """Every ``*.py`` under ``ROOT / folder`` (sorted; none if it is not a folder)."""
    base = ROOT / folder
    return sorted(p for p in base.rglob("*.py") if "__pycache__" not in p.parts) if base.is_dir() else []


@functools.lru_cache(maxsize=None)
def parsed(path: Path) -> ast.Module:
    """The syntax tree of ``path`` (shared: do not modify it)."""
    return ast.parse(path.read_text(encoding="utf-8"), str(path.relative_to(ROOT)))
