"""Architecture: packages import only downwards, and imports sit at module level.

Layers, bottom up (docs/architecture.md): ``common`` < ``plant_model`` < ``rfdi_fmu`` <
``codegen`` (build time only) < ``cosim`` (the generic master: nothing of ours) < ``fmus`` <
``discrepancy`` < ``apvsea``.  A project import inside a function is allowed only in FMU
slave scripts (pythonfmu imports them from an FMU's resources) and the CLI's lazy dispatch.
"""
from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

from tests.project_sources import parsed, python_files

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("common", "plant_model", "rfdi_fmu", "codegen", "cosim", "fmus", "discrepancy", "apvsea")
RANK = {name: i for i, name in enumerate(LAYERS)}
LAZY_ALLOWED = ("apvsea/cli.py",)


def _sources():
    for pkg in LAYERS:
        for f in python_files(pkg):
            yield pkg, f


def _imports(pkg: str, tree: ast.AST):
    """``(project package imported, node, inside a function)`` for every import."""
    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    top = alias.name.split(".")[0]
                    if top in RANK:
                        yield top, child, in_function
            elif isinstance(child, ast.ImportFrom):
                top = pkg if child.level else (child.module or "").split(".")[0]
                if top in RANK:
                    yield top, child, in_function
            yield from visit(child, inner)
    yield from visit(tree, False)


@functools.lru_cache(maxsize=None)
def _violations():
    upward, lazy = [], []
    for pkg, f in _sources():
        rel = f.relative_to(ROOT).as_posix()
        tree = parsed(f)
        for top, node, in_function in _imports(pkg, tree):
            where = f"{rel}:{node.lineno}"
            if top != pkg and (RANK[top] > RANK[pkg] or pkg == "cosim"):
                upward.append(f"{where}: {pkg} imports {top}")
            if in_function and not f.name.endswith("_slave.py") and rel not in LAZY_ALLOWED:
                lazy.append(f"{where}: import of {top} inside a function")
    return tuple(upward), tuple(lazy)


def test_packages_import_only_downwards():
    upward, _ = _violations()
    assert not upward, "\n".join(upward)


def test_no_project_import_hidden_in_a_function():
    _, lazy = _violations()
    assert not lazy, "\n".join(lazy)


@pytest.mark.parametrize("pkg", [p for p in LAYERS if (ROOT / p).is_dir()])
def test_every_layer_is_installed(pkg):
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert f'"{pkg}"' in text, f"{pkg} missing from pyproject.toml's package list"


def test_the_checker_sees_an_upward_import(tmp_path):
    tree = ast.parse("from apvsea import cli\n\ndef f():\n    from . import x\n")
    found = list(_imports("plant_model", tree))
    assert [(t, lazy) for t, _, lazy in found] == [("apvsea", False), ("plant_model", True)]
