"""Finish the modelDescription.xml of every FMU we build: a GUID that is a hash of what the FMU
contains, units as FMI 2.0 unit definitions, output dependencies, and our generation tool.

* **GUID** (:func:`content_guid`): a name-based UUID (uuid5) of the SHA-256 of the model
  description without its ``guid`` attribute and of every file under ``sources/`` and
  ``resources/`` (path and bytes; an FMU nested in the resources counts by its own GUID, not
  by its zip bytes, which carry time stamps).  Binaries are left out: they are compiled on
  the build machine (the C shim, the compiled plant), and the same sources must give the same
  GUID on every machine.  The same sources thus give the same GUID across builds; any change
  of a variable, a default, a bundled module or a C source gives another.  pythonfmu 0.7's
  ``fmi2Instantiate`` (``pythonfmu-export/src/pythonfmu/fmi2.cpp``) ignores the GUID it is
  given, so rewriting it after pythonfmu built the FMU keeps instantiation working; the
  compiled plant compares it (``MODEL_GUID`` in the shipped ``sources/apvsea_guid.h``,
  written by :mod:`fmus.build_me` from :func:`content_guid` before compiling).
* **Units** (:func:`base_unit`): every Real variable gets a ``unit``; every unit a
  ``<BaseUnit>`` with its SI exponents (kg, m, s, A, K, mol, cd, rad) where the unit is made of
  SI symbols ('1', 'samples': dimensionless).  A pythonfmu slave writes each variable's unit
  in brackets at the end of its description (pythonfmu 0.7 has no unit attribute), taken
  from the parameter tables (``plant_model.parameters``, ``rfdi_fmu.settings``,
  ``plant_model.outputs``, ``common.names.SENSOR_UNITS``); :func:`description_unit` reads it
  back.  A Real variable without one fails the build, naming it.
* **Dependencies**: each output of a pythonfmu FMU lists the inputs it depends on directly
  (FMI 2.0 section 2.2.8; for co-simulation the knowns are the inputs).  The slaves compute
  their outputs in ``doStep`` and their getters read that stored state, so an output depends
  on no input (``dependencies=""``), except where a getter reads an input
  (:data:`FEEDTHROUGH`).  ``tests/test_fmu_metadata.py`` checks the lists by setting every
  input and watching every output, at t = 0 and after a step.  The compiled plant's lists
  come from its generator (:mod:`codegen.plant_c`).
* **Initial values**: pythonfmu declares every output ``initial="exact"`` with a start value,
  which is not what the slaves do (their outputs after initialisation follow the parameters);
  they become ``initial="calculated"``, listed in <InitialUnknowns> as FMI requires
  (:func:`calculated_outputs`).
* **generationTool**: ``apvsea-rfdi <version> (<what built it>)``; pythonfmu's
  ``generationDateAndTime`` is dropped, so that the same sources give the same description.
"""
from __future__ import annotations

import hashlib
import io
import math
import os
import re
import uuid
import xml.etree.ElementTree as ET
import zipfile
from importlib import metadata as _importlib_metadata
from pathlib import Path
from typing import Iterable, Mapping

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "apvsea-rfdi"
GUID_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_URL, "https://github.com/apvsea-rfdi/fmu-content")
"""Namespace of the content GUIDs (uuid5)."""

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
"""The exponents of an FMI 2.0 <BaseUnit>."""
_SYMBOLS: dict[str, tuple[dict[str, int], float]] = {
    "1": ({}, 1.0), "samples": ({}, 1.0),
    "kg": ({"kg": 1}, 1.0), "m": ({"m": 1}, 1.0), "s": ({"s": 1}, 1.0), "A": ({"A": 1}, 1.0),
    "K": ({"K": 1}, 1.0), "mol": ({"mol": 1}, 1.0), "cd": ({"cd": 1}, 1.0), "rad": ({"rad": 1}, 1.0),
    "rev": ({"rad": 1}, 2 * math.pi), "Hz": ({"s": -1}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0), "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0), "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0),
}
"""Unit symbols: SI exponents and factor to SI (a unit string multiplies them)."""

FEEDTHROUGH: dict[str, dict[str, tuple[str, ...]]] = {
    "APVSEA_Plant": {"tau_act_true": ("tau_m", "fault_cable")},
}
"""Per model name: the outputs whose getter reads inputs, and those inputs (every other output
depends on no input).  The plant's applied torque is computed from the command and the cable
fault before the first step (``APVSEA_Plant._applied_torque``)."""


class MetadataError(ValueError):
    """A model description that cannot be finished (a Real variable without a unit, ...)."""


def version() -> str:
    """This package's version: pyproject.toml's in a checkout, else the installed one."""
    pyproject = ROOT / "pyproject.toml"
    if pyproject.exists():
        m = re.search(r'^version\s*=\s*"([^"]+)"', pyproject.read_text(encoding="utf-8"), re.M)
        if m:
            return m.group(1)
    return _importlib_metadata.version(PACKAGE)


def generation_tool(builder: str) -> str:
    """``apvsea-rfdi <version> (<builder>)``, e.g. ``apvsea-rfdi 0.1.0 (pythonfmu 0.7.0)``."""
    return f"{PACKAGE} {version()} ({builder})"


def pythonfmu_builder() -> str:
    """``pythonfmu <its version>``."""
    return f"pythonfmu {_importlib_metadata.version('pythonfmu')}"


def base_unit(unit: str) -> dict[str, str] | None:
    """The <BaseUnit> attributes of ``unit`` (SI exponents, and ``factor`` if not 1), or None
    when a symbol is not SI (e.g. ``unit of u``).  Grammar: factors ``sym`` or ``sym^n``
    separated by spaces multiply; each ``/`` divides by the factors after it
    (``N m s/rad^2``, ``rad/s/s``) or by a parenthesised group (``N m/(m s)``); ``1`` is
    dimensionless."""
    exponents = dict.fromkeys(BASE, 0)
    factor = 1.0
    flat = re.sub(r"/\(([^()]*)\)", lambda m: "/" + "/".join(m.group(1).split()), unit)   # a/(b c) = a/b/c
    if "(" in flat or ")" in flat:
        return None
    for i, part in enumerate(flat.split("/")):
        sign = 1 if i == 0 else -1
        tokens = part.split()
        if not tokens:
            return None
        for tok in tokens:
            name, _, exp = tok.partition("^")
            if name not in _SYMBOLS or not re.fullmatch(r"-?\d*", exp):
                return None
            e = sign * int(exp or 1)
            dims, f = _SYMBOLS[name]
            for k, v in dims.items():
                exponents[k] += e * v
            factor *= f ** e
    attrs = {k: str(v) for k, v in exponents.items() if v}
    if factor != 1.0:
        attrs["factor"] = repr(factor)
    return attrs


def description_unit(description: str) -> str | None:
    """The unit a pythonfmu slave wrote in brackets in a description (the last ``[...]``)."""
    found = re.findall(r"\[([^\[\]]+)\]", description or "")
    return found[-1].strip() if found else None


# ----------------------------------------------------------------------------- the XML

def _variables(root: ET.Element) -> list[ET.Element]:
    return root.findall("ModelVariables/ScalarVariable")


def set_units(root: ET.Element) -> None:
    """``unit`` on every Real variable (from its description where missing) and a
    <UnitDefinitions> with each unit's <BaseUnit> (module doc)."""
    used = []
    for sv in _variables(root):
        real = sv.find("Real")
        if real is None:
            continue
        unit = real.get("unit") or description_unit(sv.get("description", ""))
        if not unit:
            raise MetadataError(f"{root.get('modelName')}: Real variable {sv.get('name')!r} has no unit "
                                "(no unit attribute, no [unit] at the end of its description)")
        real.set("unit", unit)
        used.append(unit)
    old = root.find("UnitDefinitions")
    index = list(root).index(old) if old is not None else _unit_definitions_position(root)
    if old is not None:
        used += [u.get("name") for u in old.findall("Unit")]
        root.remove(old)
    if not used:
        return
    defs = ET.Element("UnitDefinitions")
    for name in sorted(set(used)):
        unit = ET.SubElement(defs, "Unit", name=name)
        attrs = base_unit(name)
        if attrs is not None:
            ET.SubElement(unit, "BaseUnit", attrs)
    root.insert(index, defs)


def _unit_definitions_position(root: ET.Element) -> int:
    """Index of <UnitDefinitions> in the schema's element order: after the interfaces."""
    children = list(root)
    after = [i for i, c in enumerate(children) if c.tag in ("ModelExchange", "CoSimulation")]
    return after[-1] + 1 if after else 0


def set_output_dependencies(root: ET.Element, feedthrough: Mapping[str, Iterable[str]]) -> None:
    """``dependencies`` on every <Outputs> entry that has none: the indices of the inputs
    ``feedthrough[output name]`` (empty: none)."""
    variables = _variables(root)
    index = {sv.get("name"): i + 1 for i, sv in enumerate(variables)}
    for name, inputs in feedthrough.items():
        for inp in inputs:
            if variables[index[inp] - 1].get("causality") != "input":
                raise MetadataError(f"{root.get('modelName')}: {name} depends on {inp}, which is not an input")
    outputs = root.find("ModelStructure/Outputs")
    for unknown in (outputs if outputs is not None else ()):
        if unknown.get("dependencies") is not None:
            continue
        name = variables[int(unknown.get("index")) - 1].get("name")
        unknown.set("dependencies", " ".join(str(index[i]) for i in feedthrough.get(name, ())))


def calculated_outputs(root: ET.Element) -> None:
    """Declare the outputs ``initial="calculated"`` (no start value) and list them in
    <InitialUnknowns> (FMI 2.0 section 2.2.8), depending on every known (no ``dependencies``
    attribute: the values after initialisation follow the parameters and inputs).

    pythonfmu 0.7 declares outputs ``initial="exact"`` with a start value, which claims the
    value after initialisation is that start value whatever the parameters (false: the plant's
    angles follow ``theta_o_start``, the supervisor's thresholds its settings)."""
    variables = _variables(root)
    calculated = []
    for i, sv in enumerate(variables):
        if sv.get("causality") != "output" or sv.get("initial") not in (None, "exact"):
            continue
        sv.set("initial", "calculated")
        for typed in sv:
            typed.attrib.pop("start", None)
        calculated.append(i + 1)
    if not calculated:
        return
    structure = root.find("ModelStructure")
    old = structure.find("InitialUnknowns")
    listed = {int(u.get("index")): u for u in (old if old is not None else ())}
    if old is not None:
        structure.remove(old)
    unknowns = ET.SubElement(structure, "InitialUnknowns")
    for index in sorted(set(listed) | set(calculated)):
        unknowns.append(listed.get(index, ET.Element("Unknown", index=str(index))))


def set_source_files(root: ET.Element, files: Iterable[str]) -> None:
    """<SourceFiles> (FMI 2.0 section 3.3 / 4.3) in every interface element: the C files under
    ``sources/`` that ``fmpy compile`` and other importers compile."""
    for interface in root.findall("ModelExchange") + root.findall("CoSimulation"):
        for old in interface.findall("SourceFiles"):
            interface.remove(old)
        sources = ET.SubElement(interface, "SourceFiles")
        for name in files:
            ET.SubElement(sources, "File", name=name)


def finish_description(text: str | bytes, builder: str, feedthrough: Mapping[str, Iterable[str]] | None = None,
                       source_files: Iterable[str] = (), calculated: bool = False) -> ET.Element:
    """The parsed model description with units, dependencies, source files and generation tool
    set (module doc), the outputs made ``initial="calculated"`` if ``calculated``
    (:func:`calculated_outputs`); the GUID is set by :func:`set_guid`."""
    root = ET.fromstring(text)
    if calculated:
        calculated_outputs(root)
    root.set("generationTool", generation_tool(builder))
    root.attrib.pop("generationDateAndTime", None)
    set_units(root)
    if feedthrough is None:
        feedthrough = FEEDTHROUGH.get(root.get("modelName"), {})
    set_output_dependencies(root, feedthrough)
    if source_files:
        set_source_files(root, source_files)
    return root


def to_xml(root: ET.Element) -> bytes:
    """The model description as UTF-8 bytes, indented."""
    ET.indent(root, "  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode").encode() + b"\n"


def content_guid(root: ET.Element, files: Mapping[str, bytes]) -> str:
    """``{uuid}``: uuid5 of the SHA-256 of the description without its guid and of ``files``
    (archive path -> bytes; only ``sources/`` and ``resources/`` count; an ``.fmu`` in the
    resources counts by its GUID)."""
    h = hashlib.sha256()
    attrs = dict(root.attrib)
    root.attrib.pop("guid", None)
    try:
        h.update(to_xml(root))
    finally:
        root.attrib.clear()
        root.attrib.update(attrs)
    for name in sorted(files):
        if not name.startswith(("sources/", "resources/")) or name.endswith("/"):
            continue
        data = files[name]
        if name.endswith(".fmu"):
            data = b"guid:" + nested_guid(data).encode()
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return "{" + str(uuid.uuid5(GUID_NAMESPACE, h.hexdigest())) + "}"


def nested_guid(fmu_bytes: bytes) -> str:
    """The GUID in an FMU's model description (the FMU given as its zip bytes)."""
    with zipfile.ZipFile(io.BytesIO(fmu_bytes)) as z:
        return ET.fromstring(z.read("modelDescription.xml")).get("guid")


def set_guid(root: ET.Element, files: Mapping[str, bytes]) -> str:
    """Set the content GUID (:func:`content_guid`) on ``root``; return it."""
    guid = content_guid(root, files)
    root.set("guid", guid)
    return guid


def finish_fmu(fmu: Path) -> Path:
    """Finish the model description of the pythonfmu-built ``fmu`` in place (module doc):
    the archive is rewritten beside it and renamed over it."""
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as z:
        members = [(info, z.read(info)) for info in z.infolist()]
    files = {info.filename: data for info, data in members}
    root = finish_description(files["modelDescription.xml"], pythonfmu_builder(), calculated=True)
    set_guid(root, files)
    xml = to_xml(root)
    tmp = fmu.with_name(fmu.name + ".meta")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in members:
            z.writestr(info, xml if info.filename == "modelDescription.xml" else data,
                       compress_type=zipfile.ZIP_DEFLATED)
    os.replace(tmp, fmu)
    return fmu


def finished_by_this_version(description: bytes) -> bool:
    """Whether a pythonfmu FMU's description (bytes) names today's generation tool (this
    package's and pythonfmu's versions): FMUs built before or by another version are stale."""
    try:
        tool = ET.fromstring(description).get("generationTool")
    except ET.ParseError:
        return False
    return tool == generation_tool(pythonfmu_builder())


def read_guid(fmu: Path) -> str:
    """The GUID of an FMU file."""
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml")).get("guid")
