"""Every FMU that `apvsea build` writes passes `fmpy validate` with no problems."""
import re

import pytest

from tests.conftest import fmpy_cli

from fmus.build_sup_c import core_complete

COMPILED = {"APVSEA_Plant_ME.fmu"} | ({"RFDI_Supervisor_C.fmu"} if core_complete() else set())
"""The compiled FMUs (the supervisor's once its generated core is complete: fmus/sup_c/README.md)."""
EXPECTED = {"APVSEA_Plant.fmu", "RFDI_Supervisor.fmu", "APVSEA_Axis.fmu", "APVSEA_System.fmu", "APVSEA_System.ssp",
            "APVSEA_FaultSource.fmu"} | COMPILED


@pytest.fixture(scope="module")
def built(all_fmus):
    return all_fmus


def test_build_writes_every_artefact(built):
    assert {p.name for p in built} == EXPECTED
    assert all(p.stat().st_size > 0 for p in built)


@pytest.mark.parametrize("name", sorted(n for n in EXPECTED if n.endswith(".fmu")))
def test_fmpy_validate_is_clean(built, name):
    (path,) = [p for p in built if p.name == name]
    r = fmpy_cli("validate", str(path))
    assert r.returncode == 0 and "No problems found" in r.stdout, r.stdout + r.stderr


def test_without_a_compiler_everything_but_the_compiled_plant_builds(tmp_path, monkeypatch):
    from apvsea.build import build_all
    monkeypatch.setenv("CC", "no-such-compiler")
    with pytest.warns(RuntimeWarning) as warned:
        built = build_all(tmp_path)
    assert {p.name for p in built} == EXPECTED - COMPILED
    messages = [str(w.message) for w in warned]
    assert any(re.match("APVSEA_Plant_ME.fmu not built: .*compiler", m) for m in messages), messages
    assert any(re.match("RFDI_Supervisor_C.fmu not built: .*(compiler|placeholder)", m) for m in messages), messages
    assert any(m.startswith("APVSEA_Plant.fmu built without its FMI shim (no C compiler") for m in messages), messages
    from fmpy import read_model_description
    (system,) = [p for p in built if p.name == "APVSEA_System.fmu"]      # the pythonfmu pair inside
    assert "inside: APVSEA_Plant.fmu + RFDI_Supervisor.fmu (pythonfmu)" in read_model_description(str(system)).description
