"""The FMI shim of the pythonfmu FMUs (fmus/shim.py): what it is generated from and how it
enters the build's freshness check.  Its behaviour under FMI calls: tests/test_fmu_hostile.py."""
from __future__ import annotations

from pathlib import Path

import pytest

from fmus import isolate, shim

MD = b"""<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="T" guid="g">
  <CoSimulation modelIdentifier="T" canGetAndSetFMUstate="true" canSerializeFMUstate="false"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="1" causality="parameter" variability="tunable"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="c" valueReference="5" causality="local" variability="constant"><Integer start="2"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"""


def test_settable_follows_fmi2_per_causality_and_variability():
    B, S = shim.SET_BEFORE_START, shim.SET_IN_STEP
    assert shim.settable("parameter", "fixed") == B
    assert shim.settable("parameter", "tunable") == B | S
    assert shim.settable("input", "continuous") == B | S
    assert shim.settable("input", "discrete") == B | S
    assert shim.settable("output", "continuous") == 0
    assert shim.settable("local", "constant") == 0
    assert shim.settable("parameter", "constant") == 0


def test_table_has_one_row_per_value_reference_with_type_and_flags():
    h = shim.table_header(MD)
    assert '#define SHIM_ORIGINAL "T.pythonfmu.so"' in h
    assert "#define SHIM_CAN_GET_AND_SET_STATE 1" in h and "#define SHIM_CAN_SERIALIZE_STATE 0" in h
    rows = [line.strip() for line in h.splitlines() if line.startswith("    {")]
    assert rows == ['{1, 1, "k", "parameter", "fixed"},', '{1, 3, "gain", "parameter", "tunable"},',
                    '{1, 3, "u", "input", "continuous"},', '{1, 0, "y", "output", "continuous"},',
                    '{0, 0, "", "", ""},', '{2, 0, "c", "local", "constant"},']


def test_the_shim_sources_are_part_of_the_source_tag(monkeypatch):
    script = Path(isolate.__file__)
    before = isolate.source_tag(script, [])
    monkeypatch.setattr(shim, "digest", lambda: b"another shim")
    assert isolate.source_tag(script, []) != before


@pytest.mark.slow
def test_outputs_through_the_shim_are_bit_identical_to_pythonfmu_alone(tmp_path, monkeypatch):
    """The same sources built with the shim and without it (no compiler) give the same run,
    bit for bit: the shim only forwards legal calls."""
    import warnings
    import zipfile
    import numpy as np
    from apvsea import run as run_scenario
    from apvsea.scenarios import all_scenarios
    from fmus.build import build_plant, build_supervisor
    with_shim, without = tmp_path / "shim", tmp_path / "plain"
    for d in (with_shim, without):
        if d is without:
            monkeypatch.setenv("CC", "no-such-compiler")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            build_plant(d), build_supervisor(d)
    assert "binaries/linux64/APVSEA_Plant.pythonfmu.so" in zipfile.ZipFile(with_shim / "APVSEA_Plant.fmu").namelist()
    assert "binaries/linux64/APVSEA_Plant.pythonfmu.so" not in zipfile.ZipFile(without / "APVSEA_Plant.fmu").namelist()
    scenario = {s.name: s for s in all_scenarios()}["potentiometer"]
    a, b = (run_scenario.run(scenario, d, stop_time=2.0) for d in (with_shim, without))
    assert a.dtype == b.dtype and len(a) > 1000
    assert all(np.array_equal(a[f], b[f]) for f in a.dtype.names)
    assert np.ptp(a["plant.theta_m"]) > 0
