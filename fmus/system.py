"""The coupled APVSEA system as artefacts: one FMU (``APVSEA_System.fmu``) and an SSP
(``APVSEA_System.ssp``).

Connection graph (:func:`coupled_system`): ``plant.theta_m/theta_o/x -> supervisor.theta_m/
theta_o/x`` and ``supervisor.tau_m -> plant.tau_m``; every other input is left to the
scenario (fault inputs, ``tau_h``, ``tau_ext``, the supervisor's ``theta_ref`` if it has one).

The system FMU is a pythonfmu slave running our master (:class:`cosim.Execution`) on the two
FMUs bundled as resources, with the algorithm of ``apvsea simulate`` (Gauss-Seidel,
supervisor first, then plant; see :data:`ORDER`), so ``fmpy simulate APVSEA_System.fmu``
reproduces our master's run exactly.  fmpy's own container FMU (``fmpy.container_fmu``) was
not used: it only steps Jacobi (every component steps, then all connections are copied), so
it cannot give the supervisor-first Gauss-Seidel result of ``apvsea simulate``.

The SSP adds a third component, ``faults`` (:mod:`fmus.apvsea_fault_source`), whose outputs
feed every input the graph leaves open.  Measured in fmpy 0.3.32 (``fmpy/ssp/ssd.py``,
``get_connections``): the source path of an input is a loop variable that leaks from the
previous input, so an unconnected input is silently wired to the source of the input
before it (or, if it is the first, the run fails with a NameError).  fmpy's SSP runner also
ignores parameter bindings: a scenario in the SSP (bindings of the source's
``<input>_value`` / ``<input>_time``) acts in libcosim; for fmpy pass
:func:`fmpy_parameter_set` as ``parameter_set``.
"""
from __future__ import annotations

import json
import shutil
import tempfile
import zipfile
from pathlib import Path

from fmpy import read_model_description
from .isolate import build_fmu

ROOT = Path(__file__).resolve().parent.parent
SENSORS = ("theta_m", "theta_o", "x")
CONNECTIONS = [(f"plant.{s}", f"supervisor.{s}") for s in SENSORS] + [("supervisor.tau_m", "plant.tau_m")]
ORDER = ("supervisor", "plant")
"""Gauss-Seidel order of ``apvsea simulate``: the supervisor reads the sensors at ``t_k``,
the plant then steps with the command computed from them."""
STEP = 1e-3
"""Communication step [s] of the inner master."""
DEFAULTS = {"supervisor": {"ref_internal": 1}}
"""Parameter values the system FMU starts from where they differ from its components': the
supervisor follows its internal sine reference (the paper's tracking task), so a plain
``fmpy simulate`` runs the nominal scenario.  Only those the supervisor has are used."""
_TYPES = ("Real", "Integer", "Boolean", "String")


def coupled_system(plant_fmu, supervisor_fmu, step: float = STEP, faults_fmu=None, parameters=None):
    """The coupled system as a :class:`cosim.System` (components ``plant``, ``supervisor`` and,
    if ``faults_fmu`` is given, ``faults`` feeding every open input; ValueError if one stays
    open)."""
    from cosim import System

    components = {"plant": Path(plant_fmu), "supervisor": Path(supervisor_fmu)}
    connections = list(CONNECTIONS)
    if faults_fmu is not None:
        from fmus.apvsea_fault_source import OUTPUTS
        components["faults"] = Path(faults_fmu)
        inputs = {c: {v.name for v in read_model_description(str(components[c])).modelVariables
                      if v.causality == "input"} for c in ("plant", "supervisor")}
        connections += [(f"faults.{name}", f"{target}.{name}") for name, _, _, target in OUTPUTS
                        if name in inputs[target]]
        fed = {t for _, t in connections}
        open_inputs = sorted(f"{c}.{n}" for c, names in inputs.items() for n in names if f"{c}.{n}" not in fed)
        if open_inputs:
            raise ValueError(f"inputs {open_inputs} have no source (fmpy.ssp would wire them wrongly)")
    return System(components=components, connections=connections, parameters=parameters or {},
                  step=step, name="APVSEA_System", stop_time=6.0)


def defaults_for(supervisor_fmu) -> dict:
    """The entries of :data:`DEFAULTS` that the supervisor FMU has."""
    names = {v.name for v in read_model_description(str(supervisor_fmu)).modelVariables}
    return {c: {n: v for n, v in values.items() if n in names} for c, values in DEFAULTS.items()}


def _interface(components: dict[str, Path], connections, overrides: dict) -> list[dict]:
    """Variables the system FMU shows: outputs, open inputs, parameters, as "comp.var"."""
    connected = {target for _, target in connections}
    out = []
    for name, fmu in components.items():
        for v in read_model_description(str(fmu)).modelVariables:
            full = f"{name}.{v.name}"
            if v.type not in _TYPES or v.causality not in ("output", "input", "parameter"):
                continue
            if v.causality == "input" and full in connected:
                continue
            if v.causality == "parameter" and v.variability not in ("fixed", "tunable"):
                continue
            start = v.start if v.start is not None else {"Real": 0.0, "Integer": 0, "Boolean": False,
                                                           "String": ""}[v.type]
            if v.type == "Boolean" and isinstance(start, str):
                start = start.lower() in ("true", "1")
            start = overrides.get(name, {}).get(v.name, start)
            out.append({"name": full, "type": v.type, "causality": v.causality,
                        "variability": v.variability or "continuous",
                        "start": start, "description": v.description or ""})
    return out


def build_system_fmu(dest, plant_fmu, supervisor_fmu, algorithm: str = "gauss-seidel",
                     order=ORDER, step: float = STEP, parameters: dict | None = None) -> Path:
    """Write ``dest/APVSEA_System.fmu``: plant + supervisor as one FMI 2.0 co-simulation FMU.

    Args:
        dest: output folder.
        plant_fmu, supervisor_fmu: the component FMUs (copied into the FMU's resources).
        algorithm: ``"gauss-seidel"`` (in ``order``) or ``"jacobi"``.
        order: Gauss-Seidel order of the component names.
        step: inner communication step [s]; the host's step must be a multiple of it.
        parameters: component -> {parameter: value}, the system FMU's start values where
            they differ from the components' (default :func:`defaults_for`).

    Returns:
        The path written.
    """
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    plant_fmu, supervisor_fmu = Path(plant_fmu), Path(supervisor_fmu)
    parameters = defaults_for(supervisor_fmu) if parameters is None else parameters
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        files = {"plant": tmp / "plant.fmu", "supervisor": tmp / "supervisor.fmu"}
        shutil.copy2(plant_fmu, files["plant"])
        shutil.copy2(supervisor_fmu, files["supervisor"])
        config = {"name": "APVSEA_System", "step": step, "stop_time": 6.0,
                  "components": {n: p.name for n, p in files.items()},
                  "connections": CONNECTIONS, "algorithm": algorithm, "order": list(order),
                  "parameters": parameters, "variables": _interface(files, CONNECTIONS, parameters)}
        (tmp / "system.json").write_text(json.dumps(config, indent=1), encoding="utf-8")
        out = build_fmu(ROOT / "fmus" / "apvsea_system_slave.py", [ROOT / "cosim"], dest,
                        extra_files=[*files.values(), tmp / "system.json"],
                        canHandleVariableCommunicationStepSize=False)
    return Path(out)


def build_fault_source(dest) -> Path:
    """Write ``dest/APVSEA_FaultSource.fmu`` (the SSP's scenario component)."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    return build_fmu(ROOT / "fmus" / "apvsea_fault_source.py", [], dest)


def scenario_parameters(events) -> dict:
    """Fault-source parameters for ``(time [s], "component.input", value)`` events (one event
    per input)."""
    params = {}
    for time, variable, value in events:
        component, _, name = variable.partition(".")
        from fmus.apvsea_fault_source import OUTPUTS
        if (name, component) not in {(n, target) for n, _, _, target in OUTPUTS}:
            raise ValueError(f"{variable}: the fault source does not feed it")
        if f"{name}_time" in params:
            raise ValueError(f"{variable}: the fault source takes one step per input")
        params[f"{name}_time"] = float(time)
        params[f"{name}_value"] = value
    return params


def build_system_ssp(dest, plant_fmu, supervisor_fmu, faults_fmu=None, events=(), step: float = STEP,
                     parameters: dict | None = None) -> Path:
    """Write ``dest/APVSEA_System.ssp``: ``SystemStructure.ssd`` and ``resources/*.fmu``.

    Components ``plant``, ``supervisor`` and ``faults`` (the fault source, built if
    ``faults_fmu`` is None), every plant input fed by a connection; ``events`` become
    parameter bindings of ``faults`` (see :func:`scenario_parameters`); ``parameters``
    (default :func:`defaults_for`) bindings of the others.
    """
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        res = tmp / "resources"
        res.mkdir()
        if faults_fmu is None:
            faults_fmu = build_fault_source(tmp)
        paths = {}
        for name, src in (("plant", plant_fmu), ("supervisor", supervisor_fmu), ("faults", faults_fmu)):
            paths[name] = res / Path(src).name
            shutil.copy2(src, paths[name])
        bindings = {c: dict(v) for c, v in (defaults_for(supervisor_fmu) if parameters is None
                                             else parameters).items() if v}
        if events:
            bindings["faults"] = scenario_parameters(events)
        system = coupled_system(paths["plant"], paths["supervisor"], step, paths["faults"], parameters=bindings)
        ssd = system.to_ssd(tmp / "SystemStructure.ssd")
        out = dest / "APVSEA_System.ssp"
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(ssd, "SystemStructure.ssd")
            for p in paths.values():
                z.write(p, f"resources/{p.name}")
    return out


def fmpy_parameter_set(ssp):
    """The SSD's parameter bindings as the ``parameter_set`` argument of
    ``fmpy.ssp.simulation.simulate_ssp`` (which ignores the bindings themselves)."""
    from types import SimpleNamespace

    from cosim.system import System

    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(ssp) as z:
            z.extract("SystemStructure.ssd", tmp)
        system = System.from_ssd(Path(tmp) / "SystemStructure.ssd")
    return SimpleNamespace(parameters=[SimpleNamespace(name=f"{c}.{n}", value=v)
                                       for c, values in system.parameters.items() for n, v in values.items()])


def build_system_artifacts(dest=Path("fmus")) -> list[Path]:
    """Build ``APVSEA_System.fmu``, ``APVSEA_System.ssp`` (and ``APVSEA_FaultSource.fmu``) in
    ``dest`` from ``dest/APVSEA_Plant.fmu`` and ``dest/RFDI_Supervisor.fmu``; return the paths."""
    dest = Path(dest)
    plant, supervisor = dest / "APVSEA_Plant.fmu", dest / "RFDI_Supervisor.fmu"
    for p in (plant, supervisor):
        if not p.exists():
            raise FileNotFoundError(f"{p} does not exist: build the component FMUs first")
    faults = build_fault_source(dest)
    return [build_system_fmu(dest, plant, supervisor), build_system_ssp(dest, plant, supervisor, faults), faults]
