"""A co-simulation system as artefacts: one FMU running our master over the component FMUs
(:func:`build_system_fmu`, shell :mod:`fmus.apvsea_system_slave`) and an SSP
(:func:`build_system_ssp`), for any :class:`cosim.System`; the APVSEA's wiring is
:mod:`apvsea.system`.

The system FMU is a pythonfmu slave running our master (:class:`cosim.Execution`) on the
component FMUs bundled as resources, with a given algorithm and order, so ``fmpy simulate``
of it reproduces our master's run exactly.  The variables it shows may come from other FMUs
than the ones inside (``interface``): the APVSEA system shows the pythonfmu pair's variables
and runs the compiled pair inside when it was built (bit-equal outputs, a fraction of the
time per step; :mod:`apvsea.system`).  Its modelDescription's ``description`` names the FMUs
inside.  fmpy's own container FMU (``fmpy.container_fmu``)
was not used: it only steps Jacobi (every component steps, then all connections are copied),
so it cannot give a supervisor-first Gauss-Seidel result.

An SSP's open inputs must all be fed: measured in fmpy 0.3.32 (``fmpy/ssp/ssd.py``,
``get_connections``), the source path of an input is a loop variable that leaks from the
previous input, so an unconnected input is silently wired to the source of the input before
it (or, if it is the first, the run fails with a NameError).  The fault source
(:mod:`fmus.fault_source_slave`) feeds them.  fmpy's SSP runner also ignores parameter
bindings: a scenario in the SSP (bindings of the source's ``<input>_value`` /
``<input>_time``) acts in libcosim; for fmpy pass :func:`fmpy_parameter_set` as
``parameter_set``.
"""
from __future__ import annotations

import dataclasses
import json
import shutil
import tempfile
import zipfile
from pathlib import Path
from types import SimpleNamespace

from fmpy import read_model_description

from cosim import System
from .fault_source_slave import OUTPUTS as FAULT_SOURCE_OUTPUTS
from .isolate import STATE_OPTIONS, build_fmu

ROOT = Path(__file__).resolve().parent.parent
_TYPES = ("Real", "Integer", "Boolean", "String")
_ZERO = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}


def _interface(components: dict[str, Path], connections, overrides: dict,
               inside: dict[str, Path] | None = None) -> list[dict]:
    """Variables the system FMU shows: outputs, open inputs, parameters of ``components``, as
    "comp.var".  ``inside``: the FMUs that run instead (default the same); each shown variable
    must be there with the same type and causality, a parameter with the same variability
    (ValueError naming the first that is not; an output may be discrete inside where it is
    continuous outside, as the compiled plant's sampled sensors are)."""
    connected = {target for _, target in connections}
    out = []
    for name, fmu in components.items():
        inner = None
        if inside is not None:
            inner = {v.name: v for v in read_model_description(str(inside[name])).modelVariables}
        for v in read_model_description(str(fmu)).modelVariables:
            full = f"{name}.{v.name}"
            if v.type not in _TYPES or v.causality not in ("output", "input", "parameter"):
                continue
            if v.causality == "input" and full in connected:
                continue
            if v.causality == "parameter" and v.variability not in ("fixed", "tunable"):
                continue
            if inner is not None:
                w = inner.get(v.name)
                same = w is not None and (w.type, w.causality) == (v.type, v.causality) and (
                    w.variability == v.variability or v.causality != "parameter")
                if not same:
                    raise ValueError(f"{inside[name].name} has no {v.type} {v.causality} "
                                     f"{v.variability if v.causality == 'parameter' else ''} {v.name!r} as "
                                     f"{fmu.name} has: it cannot run in its place")
            start = v.start if v.start is not None else _ZERO[v.type]
            if v.type == "Boolean" and isinstance(start, str):
                start = start.lower() in ("true", "1")
            start = overrides.get(name, {}).get(v.name, start)
            out.append({"name": full, "type": v.type, "causality": v.causality,
                        "variability": v.variability or "continuous",
                        "start": start, "description": v.description or ""})
    return out


def build_system_fmu(dest, system: System, algorithm: str = "gauss-seidel", order=None,
                     interface: dict | None = None, description: str | None = None) -> Path:
    """Write ``dest/<system.name>.fmu``: the system as one FMI 2.0 co-simulation FMU.

    Args:
        dest: output folder.
        system: components (their FMUs are copied into the FMU's resources and run inside),
            connections, inner communication step [s] (the host's step must be a multiple of
            it), stop time, and the parameters the FMU starts from where they differ from the
            components'.
        algorithm: ``"gauss-seidel"`` (in ``order``) or ``"jacobi"``.
        order: Gauss-Seidel order of the component names (default: the system's order).
        interface: ``{component: FMU}`` whose variables the system FMU shows (default: the
            components themselves); each FMU inside must have every shown variable, with the
            same type and causality (parameters: variability too; ValueError otherwise).
        description: the modelDescription's ``description`` (default: the slave's, naming
            the FMUs inside).

    Returns:
        The path written.
    """
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    order = list(system.components) if order is None else list(order)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        files = {n: tmp / f"{n}.fmu" for n in system.components}
        for n, fmu in system.components.items():
            shutil.copy2(fmu, files[n])
        shown = files if interface is None else {n: Path(interface[n]) for n in system.components}
        inside = ", ".join(f"{n} = {Path(p).name}" for n, p in system.components.items())
        config = {"name": system.name, "step": system.step, "stop_time": system.stop_time,
                  "components": {n: p.name for n, p in files.items()},
                  "inside": {n: Path(p).name for n, p in system.components.items()},
                  "description": description or f"{system.name}: our master over {inside}",
                  "connections": system.connections, "algorithm": algorithm, "order": order,
                  "parameters": system.parameters,
                  "variables": _interface(shown, system.connections, system.parameters,
                                          None if interface is None else
                                          {n: Path(f) for n, f in system.components.items()})}
        (tmp / "system.json").write_text(json.dumps(config, indent=1), encoding="utf-8")
        out = build_fmu(ROOT / "fmus" / "apvsea_system_slave.py", [ROOT / "cosim", ROOT / "common"], dest,
                        extra_files=[*files.values(), tmp / "system.json"],
                        canHandleVariableCommunicationStepSize=False)
    return Path(out)


def build_fault_source(dest) -> Path:
    """Write ``dest/APVSEA_FaultSource.fmu`` (the SSP's scenario component)."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    return build_fmu(ROOT / "fmus" / "fault_source_slave.py", [ROOT / "common"], dest, **STATE_OPTIONS)


def scenario_parameters(events) -> dict:
    """Fault-source parameters for ``(time [s], "component.input", value)`` events (one event
    per input)."""
    fed = {(n, target) for n, _, _, target in FAULT_SOURCE_OUTPUTS}
    params = {}
    for time, variable, value in events:
        component, _, name = variable.partition(".")
        if (name, component) not in fed:
            raise ValueError(f"{variable}: the fault source does not feed it")
        if f"{name}_time" in params:
            raise ValueError(f"{variable}: the fault source takes one step per input")
        params[f"{name}_time"] = float(time)
        params[f"{name}_value"] = value
    return params


def build_system_ssp(dest, system: System) -> Path:
    """Write ``dest/<system.name>.ssp``: ``SystemStructure.ssd`` and ``resources/*.fmu`` (each
    component's FMU, under its file name), the system's parameters as bindings."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        res = tmp / "resources"
        res.mkdir()
        paths = {}
        for name, src in system.components.items():
            paths[name] = res / Path(src).name
            shutil.copy2(src, paths[name])
        parameters = {c: dict(v) for c, v in system.parameters.items() if v}
        ssd = dataclasses.replace(system, components=paths, parameters=parameters).to_ssd(tmp / "SystemStructure.ssd")
        out = dest / f"{system.name}.ssp"
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(ssd, "SystemStructure.ssd")
            for p in paths.values():
                z.write(p, f"resources/{p.name}")
    return out


def fmpy_parameter_set(ssp):
    """The SSD's parameter bindings as the ``parameter_set`` argument of
    ``fmpy.ssp.simulation.simulate_ssp`` (which ignores the bindings themselves)."""
    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(ssp) as z:
            z.extract("SystemStructure.ssd", tmp)
        system = System.from_ssd(Path(tmp) / "SystemStructure.ssd")
    return SimpleNamespace(parameters=[SimpleNamespace(name=f"{c}.{n}", value=v)
                                       for c, values in system.parameters.items() for n, v in values.items()])
