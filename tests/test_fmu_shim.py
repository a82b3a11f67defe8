"""The FMI shim of the pythonfmu FMUs (fmus/shim.py): what it is generated from and how it
enters the build's freshness check.  Its behaviour under FMI calls: tests/test_fmu_hostile.py."""
from __future__ import annotations

from pathlib import Path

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
