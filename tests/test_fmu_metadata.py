"""The metadata of every FMU we build (fmus/metadata.py): fmu-manipulation-toolbox's checker
clean, content GUIDs stable across builds and folders and changed by any source change, units
as FMI unit definitions, output dependencies that hold when probed, our generation tool."""
from __future__ import annotations

import logging
import math
import re
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from tests.built import built_or_skip
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from common.names import SENSOR_UNITS
from fmus import metadata
from fmus.build_me import build_plant_me, find_compiler, CompilerNotFoundError
from fmus.isolate import STATE_OPTIONS, build_fmu
from plant_model.parameters import PARAMETERS as PLANT_PARAMETERS

ROOT = Path(__file__).resolve().parent.parent
FMUS = ("APVSEA_Plant.fmu", "RFDI_Supervisor.fmu", "APVSEA_Axis.fmu", "APVSEA_System.fmu",
        "APVSEA_FaultSource.fmu", "APVSEA_Plant_ME.fmu", "RFDI_Supervisor_C.fmu")
PYTHONFMU = FMUS[:-2]


def _fmu(all_fmus, name) -> Path:
    return built_or_skip(all_fmus, name)


def _root(path) -> ET.Element:
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def toolbox_check(path) -> list[str]:
    """Errors that fmu-manipulation-toolbox's checkers (XSD schema and FMI semantics) log."""
    from fmu_manipulation_toolbox.checker import get_checkers
    from fmu_manipulation_toolbox.operations import FMU

    class Errors(logging.Handler):
        def __init__(self):
            super().__init__(logging.ERROR)
            self.messages = []

        def emit(self, record):
            self.messages.append(record.getMessage())

    log = logging.getLogger("fmu_manipulation_toolbox")
    errors = Errors()
    log.addHandler(errors)
    try:
        with FMU(str(path)) as fmu:
            for checker in get_checkers():
                fmu.apply_operation(checker())
    finally:
        log.removeHandler(errors)
    return errors.messages


# ------------------------------------------------------------------ the checker

@pytest.mark.parametrize("name", FMUS)
def test_fmu_manipulation_toolbox_checker_is_clean(all_fmus, name):
    assert toolbox_check(_fmu(all_fmus, name)) == []


def test_the_checker_finds_a_broken_dependency(all_fmus, tmp_path):
    """Negative control: the checker does report what it should."""
    src = _fmu(all_fmus, "APVSEA_Plant.fmu")
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(bad, "w") as out:
        for info in z.infolist():
            data = z.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'<Unknown index="44"[^>]*/>', b"", data)
            out.writestr(info, data)
    assert any("'theta_m' is not listed" in e for e in toolbox_check(bad))


# ------------------------------------------------------------------ GUID

def test_guids_are_distinct_content_hashes(all_fmus):
    guids = {name: _root(_fmu(all_fmus, name)).get("guid") for name in PYTHONFMU}
    assert len(set(guids.values())) == len(guids)
    for name in PYTHONFMU:
        path = _fmu(all_fmus, name)
        with zipfile.ZipFile(path) as z:
            files = {n: z.read(n) for n in z.namelist()}
        root = _root(path)
        assert metadata.content_guid(root, files) == guids[name]
        # binaries do not count (they are compiled on the build machine)
        files = {n: (b"other" if n.startswith("binaries/") else d) for n, d in files.items()}
        assert metadata.content_guid(root, files) == guids[name]


def test_pythonfmu_ignores_the_guid_it_is_instantiated_with(all_fmus):
    """pythonfmu 0.7's fmi2Instantiate never reads its GUID argument (fmi2.cpp): rewriting the
    GUID after pythonfmu built the FMU cannot break instantiation, and a host's GUID check
    is the host's (fmpy, libcosim pass the description's)."""
    path = _fmu(all_fmus, "APVSEA_FaultSource.fmu")
    md = read_model_description(str(path))
    unzip = extract(str(path))
    fmu = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="any")
    fmu.instantiate()
    fmu.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)


def _build_plant_from(folder: Path, dest: Path) -> str:
    return metadata.read_guid(build_fmu(folder / "apvsea_plant_slave.py",
                                        [folder / "plant_model", folder / "common"], dest, **STATE_OPTIONS))


def test_same_sources_same_guid_in_any_folder_and_a_changed_source_another(all_fmus, tmp_path):
    copy = tmp_path / "src"
    for pkg in ("plant_model", "common"):
        shutil.copytree(ROOT / pkg, copy / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "plant_model" / "apvsea_plant_slave.py", copy)
    official = _root(_fmu(all_fmus, "APVSEA_Plant.fmu")).get("guid")
    first = _build_plant_from(copy, tmp_path / "a")
    assert first == _build_plant_from(copy, tmp_path / "b") == official
    with open(copy / "plant_model" / "parameters.py", "a") as f:
        f.write("# a changed source\n")
    changed = _build_plant_from(copy, tmp_path / "c")
    assert changed != first


def test_compiled_plant_guid_is_stable_follows_its_sources_and_is_checked(tmp_path, monkeypatch):
    try:
        find_compiler()
    except CompilerNotFoundError:
        pytest.skip("no C compiler")
    import fmus.build_me as build_me
    a = metadata.read_guid(build_plant_me(tmp_path / "a"))
    assert a == metadata.read_guid(build_plant_me(tmp_path / "b"))
    src = tmp_path / "me_c"
    shutil.copytree(build_me.SRC, src)
    with open(src / "apvsea_fmi2.c", "a") as f:
        f.write("/* a changed source */\n")
    monkeypatch.setattr(build_me, "SRC", src)
    changed = build_plant_me(tmp_path / "c")
    assert metadata.read_guid(changed) != a
    with zipfile.ZipFile(changed) as z:
        assert metadata.read_guid(changed).encode() in z.read("sources/apvsea_guid.h")
    md = read_model_description(str(changed))
    unzip = extract(str(changed))
    for guid, ok in ((md.guid, True), (a, False)):
        fmu = FMU2Slave(guid=guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="p")
        if ok:
            fmu.instantiate()
            fmu.freeInstance()
        else:
            with pytest.raises(Exception):
                fmu.instantiate()
    shutil.rmtree(unzip, ignore_errors=True)


# ------------------------------------------------------------------ units

def test_base_units_of_our_unit_strings():
    assert metadata.base_unit("N m s/rad^2") == {"kg": "1", "m": "2", "s": "-1", "rad": "-2"}
    assert metadata.base_unit("rad/s/s") == {"s": "-2", "rad": "1"}
    assert metadata.base_unit("kg m^2") == {"kg": "1", "m": "2"}
    assert metadata.base_unit("N/m^3") == {"kg": "1", "m": "-2", "s": "-2"}
    assert metadata.base_unit("N m/(m s)") == {"kg": "1", "m": "1", "s": "-3"}
    assert metadata.base_unit("1") == {} == metadata.base_unit("samples")
    assert metadata.base_unit("1/rev") == {"rad": "-1", "factor": repr((2 * math.pi) ** -1)}
    assert metadata.base_unit("unit of u") is None and metadata.base_unit("N/unit of u") is None


@pytest.mark.parametrize("name", FMUS)
def test_every_real_variable_has_a_defined_unit_with_its_base_unit(all_fmus, name):
    root = _root(_fmu(all_fmus, name))
    units = {u.get("name"): u for u in root.findall("UnitDefinitions/Unit")}
    for sv in root.iter("ScalarVariable"):
        real = sv.find("Real")
        if real is None:
            continue
        unit = real.get("unit")
        assert unit in units, sv.get("name")
        base = units[unit].find("BaseUnit")
        if metadata.base_unit(unit) is None:      # only the axis's input unit, the rig's own
            assert name == "APVSEA_Axis.fmu" and "unit of u" in unit
        else:
            assert base is not None and dict(base.attrib) == metadata.base_unit(unit), unit


def test_units_are_the_tables_units(all_fmus):
    plant = {sv.get("name"): sv.find("Real").get("unit")
             for sv in _root(_fmu(all_fmus, "APVSEA_Plant.fmu")).iter("ScalarVariable") if sv.find("Real") is not None}
    for prm in PLANT_PARAMETERS:
        if not prm.integer:
            assert plant[prm.name] == prm.unit
    sup = {sv.get("name"): sv.find("Real").get("unit")
           for sv in _root(_fmu(all_fmus, "RFDI_Supervisor.fmu")).iter("ScalarVariable") if sv.find("Real") is not None}
    me = {sv.get("name"): sv.find("Real").get("unit")
          for sv in _root(_fmu(all_fmus, "APVSEA_Plant_ME.fmu")).iter("ScalarVariable") if sv.find("Real") is not None}
    for sensor, unit in SENSOR_UNITS.items():
        assert plant[sensor] == sup[sensor] == me[sensor] == unit
    assert {n: u for n, u in plant.items() if n in me} == {n: u for n, u in me.items() if n in plant}
    assert plant["tau_m"] == sup["tau_m"] == "N m" and sup["r1"] == "N m"


def test_generation_tool_names_our_package_and_version(all_fmus):
    import pythonfmu
    for name in FMUS:
        root = _root(_fmu(all_fmus, name))
        builder = (f"pythonfmu {pythonfmu.__version__}" if name in PYTHONFMU else
                   "codegen/plant_c.py" if name == "APVSEA_Plant_ME.fmu" else "codegen/supervisor_c.py")
        assert root.get("generationTool") == f"apvsea-rfdi {metadata.version()} ({builder})"
        assert root.get("generationDateAndTime") is None


# ------------------------------------------------------------------ dependencies

def _probe(path):
    """Per input name: the outputs whose value changes when that input alone is set, right
    after initialisation and after one step (co-simulation), from every Real input at 0.2."""
    md = read_model_description(str(path))
    unzip = extract(str(path))
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    get = {"Real": "getReal", "Integer": "getInteger", "Boolean": "getBoolean"}
    put = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean"}
    nudge = {"Real": lambda s: float(s or 0) + 0.37, "Integer": lambda s: 1, "Boolean": lambda s: True}
    changed = {v.name: set() for v in inputs}
    step = float(md.defaultExperiment.stepSize) if md.defaultExperiment and md.defaultExperiment.stepSize else 1e-3
    for steps in (0, 1):
        for inp in inputs:
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName="probe")
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            real = [v.valueReference for v in inputs if v.type == "Real"]
            fmu.setReal(real, [0.2] * len(real))       # a state where every input acts
            fmu.exitInitializationMode()
            for _ in range(steps):
                fmu.doStep(0.0, step)

            def read():
                return [getattr(fmu, get[o.type])([o.valueReference])[0] for o in outputs]
            before = read()
            getattr(fmu, put[inp.type])([inp.valueReference], [nudge[inp.type](inp.start)])
            after = read()
            changed[inp.name] |= {o.name for o, a, b in zip(outputs, before, after) if a != b}
            fmu.terminate()
            fmu.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)
    return md, changed


@pytest.mark.parametrize("name", FMUS)
def test_every_output_lists_dependencies_that_cover_what_a_probe_sees(all_fmus, name):
    path = _fmu(all_fmus, name)
    md, changed = _probe(path)
    index = {i + 1: v.name for i, v in enumerate(md.modelVariables)}
    root = _root(path)
    declared = {}
    for unknown in root.findall("ModelStructure/Outputs/Unknown"):
        deps = unknown.get("dependencies")
        assert deps is not None, index[int(unknown.get("index"))]
        declared[index[int(unknown.get("index"))]] = {index[int(d)] for d in deps.split()}
    assert set(declared) == {v.name for v in md.modelVariables if v.causality == "output"}
    for inp, outs in changed.items():
        for out in outs:
            assert inp in declared[out], f"{out} changes with {inp} but does not list it"
    if name in ("APVSEA_Plant.fmu", "APVSEA_Plant_ME.fmu"):   # the one feedthrough is seen
        assert {"tau_m", "fault_cable"} <= {i for i, outs in changed.items() if "tau_act_true" in outs}


# ------------------------------------------------------------------ what a host must provide

RUNTIME = {"APVSEA_Plant.fmu": ["numpy"], "RFDI_Supervisor.fmu": ["numpy"], "APVSEA_Axis.fmu": ["numpy"],
           "APVSEA_FaultSource.fmu": [], "APVSEA_System.fmu": ["FMPy", "attrs", "lxml", "numpy"]}
"""The distributions each pythonfmu FMU imports at run time (the README's table)."""


@pytest.mark.parametrize("name", PYTHONFMU)
def test_pythonfmu_fmus_import_only_what_the_readme_says(all_fmus, name):
    import json
    import subprocess
    import sys
    r = subprocess.run([sys.executable, str(Path(__file__).parent / "fmu_runtime_imports.py"),
                        str(_fmu(all_fmus, name))], capture_output=True, text=True, timeout=120, cwd="/")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[-1]) == RUNTIME[name]


@pytest.mark.parametrize("name", PYTHONFMU)
def test_outputs_are_calculated_at_initialisation_and_listed_as_initial_unknowns(all_fmus, name):
    """pythonfmu's initial="exact" would claim the start value is the value after
    initialisation whatever the parameters."""
    root = _root(_fmu(all_fmus, name))
    variables = root.findall("ModelVariables/ScalarVariable")
    outputs = [i + 1 for i, sv in enumerate(variables) if sv.get("causality") == "output"]
    for i in outputs:
        sv = variables[i - 1]
        assert sv.get("initial") == "calculated" and sv[0].get("start") is None, sv.get("name")
    listed = [int(u.get("index")) for u in root.findall("ModelStructure/InitialUnknowns/Unknown")]
    assert listed == outputs


def test_an_fmu_finished_by_another_version_is_stale(all_fmus, tmp_path):
    from fmus.build import is_fresh
    src = _fmu(all_fmus, "APVSEA_Plant.fmu")
    assert is_fresh(src)
    old = tmp_path / "APVSEA_Plant.fmu"         # as pythonfmu alone wrote it, before fmus.metadata
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(old, "w") as out:
        for info in z.infolist():
            data = z.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'generationTool="[^"]*"', b'generationTool="PythonFMU 0.7.0"', data)
            out.writestr(info, data)
    assert not is_fresh(old)
