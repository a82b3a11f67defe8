"""Shared fixtures: FMUs are built once per test session into a temporary folder."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fmus")


@pytest.fixture(scope="session")
def plant_fmu(fmu_dir) -> Path:
    from fmus.build import build_plant
    return build_plant(fmu_dir)


def fmpy_cli(*args: str) -> subprocess.CompletedProcess:
    """Run fmpy's own command line (``python -m fmpy.cli``) in this interpreter."""
    return subprocess.run([sys.executable, "-m", "fmpy.cli", *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
