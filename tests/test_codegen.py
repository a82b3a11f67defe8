"""Generated code: every generated module is what the generator gives today, runs no source
text, and the run-time packages need neither the generator nor sympy."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

import codegen
from fmus.build import SOURCES
from tests.project_sources import parsed, python_files

ROOT = Path(__file__).resolve().parent.parent
SOURCE_DIRS = ("codegen", "plant_model", "rfdi_fmu", "cosim", "fmus", "discrepancy", "apvsea", "common",
               "tests", "benchmarks")


@pytest.mark.parametrize("generator", codegen.GENERATORS, ids=lambda g: g.__name__.rsplit(".", 1)[-1])
def test_generated_files_are_up_to_date(generator):
    """Rerun ``python -m codegen`` after changing the bond graph or a declaration.  (The
    generators run here, not at collection: sympy takes tens of seconds for the plant.)"""
    files = generator.files()
    assert files, generator.__name__
    stale = [str(p.relative_to(ROOT)) for p, text in files.items() if not p.is_file() or p.read_text() != text]
    assert not stale, f"stale: {stale}: run python -m codegen"


def _project_files():
    for d in SOURCE_DIRS:
        yield from python_files(d)


def test_no_project_file_calls_exec_or_eval():
    calls = []
    for path in _project_files():
        for node in ast.walk(parsed(path)):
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
