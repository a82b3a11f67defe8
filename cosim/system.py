"""A declared co-simulation system: components, connections, parameters, communication step.

A :class:`System` is pure data. It is built from a Python dict, a TOML file or an SSP 1.0
``SystemStructure.ssd`` file, and written back to ``.ssd``. Variables are named
``"component.variable"``: the component name is everything before the first dot (component
names may not contain dots), the FMU variable name is the rest (it may contain dots).

SSD conventions (what :meth:`System.to_ssd` writes and :meth:`System.from_ssd` reads):

- one ``ssd:Component`` per component, ``source`` relative to the ``.ssd`` file's folder,
  declaring every FMU input and output, and every bound parameter, as an ``ssd:Connector``;
- every connection as ``startElement``/``startConnector``/``endElement``/``endConnector``
  (libcosim's loader needs ``startElement``);
- parameter values inline as ``ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/
  ssv:ParameterSet``;
- the communication step as libcosim's ``osp:FixedStepAlgorithm baseStepSize`` annotation of
  ``ssd:DefaultExperiment`` (SSP 1.0's schema has no standard element for it); start and stop
  time as ``DefaultExperiment`` attributes.
"""
from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Union

from fmpy import read_model_description
from lxml import etree

Value = Union[float, int, bool, str]

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_NSMAP = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS}
_FMU_TYPE = "application/x-fmu-sharedlibrary"
_TYPES = ("Real", "Integer", "Boolean", "String")


def split_name(name: str) -> tuple[str, str]:
    """Split ``"component.variable"`` at its first dot into ``(component, variable)``."""
    component, dot, variable = name.partition(".")
    if not dot or not component or not variable:
        raise ValueError(f"variable name {name!r} is not of the form 'component.variable'")
    return component, variable


def convert_value(value: Value, type_name: str) -> Value:
    """Cast a value to the Python type of an FMI type: Real float, Integer/Enumeration int
    (refusing a fractional value), Boolean bool (also from "true"/"false"), String str."""
    if type_name == "Real":
        return float(value)
    if type_name in ("Integer", "Enumeration"):
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f"{value!r} is not an Integer")
        return int(value)
    if type_name == "Boolean":
        if isinstance(value, str):
            if value.lower() not in ("true", "false", "1", "0"):
                raise ValueError(f"{value!r} is not a Boolean")
            return value.lower() in ("true", "1")
        return bool(value)
    return str(value)


def _literal(value: Value) -> str:
    """XML literal of a value: ``repr`` for floats (exact round trip), ``true``/``false``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


@dataclass
class System:
    """A co-simulation system.

    Attributes:
        components: component name -> FMU file path.
        connections: ``(source, target)`` pairs, ``"comp.output"`` -> ``"comp.input"``;
            an output may feed several inputs, an input has at most one source.
        parameters: component name -> {variable name: value}, set in initialisation mode
            (parameters, or start values of inputs).
        step: communication step size [s].
        name: system name.
        start_time: start time [s].
        stop_time: default stop time [s], or None.
    """

    components: dict[str, Path]
    connections: list[tuple[str, str]] = field(default_factory=list)
    parameters: dict[str, dict[str, Value]] = field(default_factory=dict)
    step: float = 1e-3
    name: str = "system"
    start_time: float = 0.0
    stop_time: float | None = None

    def __post_init__(self):
        self.components = {str(n): Path(p) for n, p in self.components.items()}
        self.connections = [(str(a), str(b)) for a, b in self.connections]
        self.parameters = {str(c): dict(v) for c, v in self.parameters.items()}
        self.step = float(self.step)
        self.start_time = float(self.start_time)
        if self.stop_time is not None:
            self.stop_time = float(self.stop_time)
        self._check()

    def _check(self):
        if not self.step > 0:
            raise ValueError(f"communication step must be > 0 s, got {self.step}")
        for name in self.components:
            if not name or "." in name:
                raise ValueError(f"component name {name!r} must be non-empty and contain no dot")
        targets = set()
        for source, target in self.connections:
            for end in (source, target):
                component, _ = split_name(end)
                if component not in self.components:
                    raise ValueError(f"connection {source} -> {target}: no component {component!r}")
            if target in targets:
                raise ValueError(f"input {target} is connected more than once")
            targets.add(target)
        for component in self.parameters:
            if component not in self.components:
                raise ValueError(f"parameters given for unknown component {component!r}")

    # --- Python dict / TOML ---------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base_dir: str | os.PathLike | None = None) -> System:
        """Build a system from a dict (the TOML layout below); relative FMU paths are taken
        relative to ``base_dir`` (default: the current directory).

        ``connections`` is either a list of ``[source, target]`` pairs or a mapping
        ``source -> target`` (or ``source -> [targets]``)::

            name = "loop"
            step = 0.001            # [s]
            stop_time = 6.0         # [s], optional
            [components]
            plant = "fmus/APVSEA_Plant.fmu"
            [connections]
            "plant.theta_m" = "supervisor.theta_m"
            [parameters.plant]
            k = 2.5e4
        """
        base = Path(base_dir) if base_dir is not None else Path()
        components = {n: Path(os.path.normpath(base / p)) for n, p in data["components"].items()}
        raw = data.get("connections", [])
        if isinstance(raw, Mapping):
            connections = [(s, t) for s, ts in raw.items() for t in ([ts] if isinstance(ts, str) else ts)]
        else:
            connections = [tuple(c) for c in raw]
        return cls(components=components, connections=connections,
                   parameters=data.get("parameters", {}), step=data.get("step", 1e-3),
                   name=data.get("name", "system"), start_time=data.get("start_time", 0.0),
                   stop_time=data.get("stop_time"))

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> System:
        """Read a system from a TOML file (layout of :meth:`from_dict`)."""
        path = Path(path)
        with open(path, "rb") as f:
            return cls.from_dict(tomllib.load(f), base_dir=path.parent)

    # --- SSP 1.0 SystemStructure.ssd ------------------------------------------------------

    def to_ssd(self, path: str | os.PathLike) -> Path:
        """Write the system as an SSP 1.0 ``.ssd`` file; reads each FMU's model description
        for the connector kinds and types. Returns the path written."""
        path = Path(path)
        root = etree.Element(f"{{{SSD_NS}}}SystemStructureDescription", nsmap=_NSMAP,
                             name=self.name, version="1.0")
        system = etree.SubElement(root, f"{{{SSD_NS}}}System", name=self.name)
        elements = etree.SubElement(system, f"{{{SSD_NS}}}Elements")
        for name, fmu in self.components.items():
            variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
            bound = self.parameters.get(name, {})
            unknown = [p for p in bound if p not in variables]
            if unknown:
                raise ValueError(f"{name}: no variables {unknown} in {fmu}")
            source = os.path.relpath(fmu.resolve(), path.parent.resolve())
            comp = etree.SubElement(elements, f"{{{SSD_NS}}}Component", name=name,
                                    type=_FMU_TYPE, source=Path(source).as_posix())
            connectors = etree.SubElement(comp, f"{{{SSD_NS}}}Connectors")
            for v in variables.values():
                if v.causality in ("input", "output") or v.name in bound:
                    kind = v.causality if v.causality in ("input", "output") else "parameter"
                    if v.type not in _TYPES:
                        raise ValueError(f"{name}.{v.name}: type {v.type} has no SSD mapping here")
                    con = etree.SubElement(connectors, f"{{{SSD_NS}}}Connector", name=v.name, kind=kind)
                    etree.SubElement(con, f"{{{SSC_NS}}}{v.type}")
            if bound:
                bindings = etree.SubElement(comp, f"{{{SSD_NS}}}ParameterBindings")
                binding = etree.SubElement(bindings, f"{{{SSD_NS}}}ParameterBinding")
                values = etree.SubElement(binding, f"{{{SSD_NS}}}ParameterValues")
                pset = etree.SubElement(values, f"{{{SSV_NS}}}ParameterSet", version="1.0", name=name)
                params = etree.SubElement(pset, f"{{{SSV_NS}}}Parameters")
                for pname, value in bound.items():
                    vtype = variables[pname].type
                    p = etree.SubElement(params, f"{{{SSV_NS}}}Parameter", name=pname)
                    etree.SubElement(p, f"{{{SSV_NS}}}{vtype}", value=_literal(convert_value(value, vtype)))
        connections = etree.SubElement(system, f"{{{SSD_NS}}}Connections")
        for source, target in self.connections:
            (sc, sv), (tc, tv) = split_name(source), split_name(target)
            etree.SubElement(connections, f"{{{SSD_NS}}}Connection", startElement=sc,
                             startConnector=sv, endElement=tc, endConnector=tv)
        experiment = etree.SubElement(root, f"{{{SSD_NS}}}DefaultExperiment",
                                      startTime=repr(self.start_time))
        if self.stop_time is not None:
            experiment.set("stopTime", repr(self.stop_time))
        annotations = etree.SubElement(experiment, f"{{{SSD_NS}}}Annotations")
        annotation = etree.SubElement(annotations, f"{{{SSC_NS}}}Annotation", type="com.opensimulationplatform")
        algorithm = etree.SubElement(annotation, f"{{{OSP_NS}}}Algorithm")
        etree.SubElement(algorithm, f"{{{OSP_NS}}}FixedStepAlgorithm", baseStepSize=repr(self.step))
        etree.ElementTree(root).write(str(path), xml_declaration=True, encoding="UTF-8", pretty_print=True)
        return path

    @classmethod
    def from_ssd(cls, path: str | os.PathLike) -> System:
        """Read a system from an SSP 1.0 ``.ssd`` file written by :meth:`to_ssd` (or alike:
        a flat system of FMU components with inline parameter values)."""
        path = Path(path)
        root = etree.parse(str(path)).getroot()
        ns = _NSMAP
        system = root.find("ssd:System", ns)
        components, parameters = {}, {}
        for comp in system.findall("ssd:Elements/ssd:Component", ns):
            name = comp.get("name")
            components[name] = Path(os.path.normpath(path.parent / comp.get("source")))
            for p in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/"
                                  "ssv:ParameterSet/ssv:Parameters/ssv:Parameter", ns):
                typed = next(iter(p))
                vtype = etree.QName(typed).localname
                parameters.setdefault(name, {})[p.get("name")] = convert_value(typed.get("value"), vtype)
        connections = [(f"{c.get('startElement')}.{c.get('startConnector')}",
                        f"{c.get('endElement')}.{c.get('endConnector')}")
                       for c in system.findall("ssd:Connections/ssd:Connection", ns)]
        step = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/"
                         "osp:FixedStepAlgorithm", ns)
        step_size = float(step.get("baseStepSize")) if step is not None else 1e-3
        experiment = root.find("ssd:DefaultExperiment", ns)
        start = float(experiment.get("startTime", 0.0)) if experiment is not None else 0.0
        stop = experiment.get("stopTime") if experiment is not None else None
        return cls(components=components, connections=connections, parameters=parameters,
                   step=step_size, name=root.get("name", "system"), start_time=start,
                   stop_time=float(stop) if stop is not None else None)


def load_system(source: System | Mapping[str, Any] | str | os.PathLike) -> System:
    """A :class:`System` from a System, a dict, or a ``.toml`` / ``.ssd`` file path."""
    if isinstance(source, System):
        return source
    if isinstance(source, Mapping):
        return System.from_dict(source)
    path = Path(source)
    if path.suffix == ".toml":
        return System.from_toml(path)
    if path.suffix == ".ssd":
        return System.from_ssd(path)
    raise ValueError(f"{path}: expected a .toml or .ssd file")
