"""Generated code: every generated module is what the generator gives today, runs no source
text, and the run-time packages need neither the generator nor sympy."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

import codegen
from fmus.build import SOURCES

ROOT = Path(__file__).resolve().parent.parent
GENERATED = codegen.files()
SOURCE_DIRS = ("codegen", "plant_model", "rfdi_fmu", "cosim", "fmus", "discrepancy", "apvsea", "common",
               "tests", "benchmarks")


@pytest.mark.parametrize("path", sorted(GENERATED), ids=lambda p: str(p.relative_to(ROOT)))
def test_generated_file_is_up_to_date(path):
    """Rerun ``python -m codegen`` after changing the bond graph or a declaration."""
    assert path.read_text() == GENERATED[path], f"{path.relative_to(ROOT)} is stale: run python -m codegen"


def _project_files():
    for d in SOURCE_DIRS:
        yield from sorted(p for p in (ROOT / d).rglob("*.py") if "__pycache__" not in p.parts)


def test_no_project_file_calls_exec_or_eval():
    calls = []
    for path in _project_files():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
                if name in ("exec", "eval"):
                    calls.append(f"{path.relative_to(ROOT)}:{node.lineno} {name}()")
    assert not calls, calls


def test_run_time_imports_neither_codegen_nor_sympy():
    """The cores, the slaves' packages and the diagnosis load without the build-time generator."""
    code = ("import sys; import plant_model.plant, plant_model.outputs, rfdi_fmu.supervisor, discrepancy.apvsea; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('codegen', 'sympy')); print(bad)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_fmus_bundle_their_packages_but_not_the_generator():
    bundled = {p.name for _, packages in SOURCES.values() for p in packages}
    assert "codegen" not in bundled and {"plant_model", "rfdi_fmu"} <= bundled
