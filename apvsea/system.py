"""The coupled APVSEA system: which outputs feed which inputs, the stepping order, the
defaults, and the artefacts built from it (``APVSEA_System.fmu``, ``APVSEA_System.ssp``).

Connection graph (:func:`coupled_system`): ``plant.theta_m/theta_o/x -> supervisor.theta_m/
theta_o/x`` and ``supervisor.tau_m -> plant.tau_m``, ``supervisor.brake -> plant.brake``; every other input is left to the
scenario (fault inputs, ``tau_h``, ``tau_ext``, the supervisor's ``theta_ref`` if it has one).
Gauss-Seidel with the supervisor first (:data:`ORDER`): the torque computed from the samples
at ``t_k`` acts over ``[t_k, t_k+1]``, as on a real 1 kHz controller with negligible computing
time.  The generic builders of the system FMU and the SSP are :mod:`fmus.system_fmu`.

``APVSEA_System.fmu`` shows the pythonfmu pair's variables and runs the compiled pair
(:data:`COMPILED_PAIR`) inside when it is built, else the pythonfmu pair (:func:`system_pair`);
its description names which.  The two give the same outputs bit for bit, the compiled pair in
about a third of the whole ``fmpy simulate`` process (README, "Speed").
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from fmpy import read_model_description

from common.names import PERIOD, SENSORS, STOP_TIME
from cosim import System
from fmus.build import is_fresh
from fmus.fault_source_slave import OUTPUTS as FAULT_SOURCE_OUTPUTS
from fmus.system_fmu import build_fault_source, build_system_fmu, build_system_ssp, scenario_parameters
from rfdi_fmu.settings import BY_NAME as SUPERVISOR_PARAMETERS

NAME = "APVSEA_System"
CONNECTIONS = [(f"plant.{s}", f"supervisor.{s}") for s in SENSORS] + [("supervisor.tau_m", "plant.tau_m"),
                                                                        ("supervisor.brake", "plant.brake")]
ORDER = ("supervisor", "plant")
"""Gauss-Seidel order of ``apvsea simulate``: the supervisor reads the sensors at ``t_k``,
the plant then steps with the command computed from them."""
STEP = PERIOD
"""Communication step [s] of the coupled system."""
DEFAULTS = {"supervisor": {"ref_internal": 1}}
"""Parameter values the system starts from where they differ from its components': the
supervisor follows its internal sine reference (the paper's tracking task), so a plain
``fmpy simulate`` runs the nominal scenario.  Only those the supervisor has are used."""


def coupled_system(plant_fmu, supervisor_fmu, step: float = STEP, faults_fmu=None, parameters=None) -> System:
    """The coupled system as a :class:`cosim.System` (components ``plant``, ``supervisor`` and,
    if ``faults_fmu`` is given, ``faults`` feeding every open input; ValueError if one stays
    open)."""
    components = {"plant": Path(plant_fmu), "supervisor": Path(supervisor_fmu)}
    connections = list(CONNECTIONS)
    if faults_fmu is not None:
        components["faults"] = Path(faults_fmu)
        inputs = {c: {v.name for v in read_model_description(str(components[c])).modelVariables
                      if v.causality == "input"} for c in ("plant", "supervisor")}
        connections += [(f"faults.{name}", f"{target}.{name}") for name, _, _, target in FAULT_SOURCE_OUTPUTS
                        if name in inputs[target]]
        fed = {t for _, t in connections}
        open_inputs = sorted(f"{c}.{n}" for c, names in inputs.items() for n in names if f"{c}.{n}" not in fed)
        if open_inputs:
            raise ValueError(f"inputs {open_inputs} have no source (fmpy.ssp would wire them wrongly)")
    return System(components=components, connections=connections, parameters=parameters or {},
                  step=step, name=NAME, stop_time=STOP_TIME)


def defaults_for(supervisor_fmu) -> dict:
    """The entries of :data:`DEFAULTS` that the supervisor FMU has."""
    names = {v.name for v in read_model_description(str(supervisor_fmu)).modelVariables}
    return {c: {n: v for n, v in values.items() if n in names} for c, values in DEFAULTS.items()}


PAIR = ("APVSEA_Plant.fmu", "RFDI_Supervisor.fmu")
"""The pythonfmu plant and supervisor (file names in the FMU folder)."""
COMPILED_PAIR = ("APVSEA_Plant_ME.fmu", "RFDI_Supervisor_C.fmu")
"""The compiled plant (its Co-Simulation interface) and supervisor: ``--compiled``."""


def apvsea_system(fmu_dir: Path, rig: dict | None = None, supervisor: dict | None = None,
                  truth: dict | None = None, step: float = STEP, compiled: bool = False) -> System:
    """The coupled system of ``fmu_dir/APVSEA_Plant.fmu`` and ``fmu_dir/RFDI_Supervisor.fmu``
    (``compiled``: :data:`COMPILED_PAIR`), the supervisor following its internal sine
    reference.  ``rig`` parameters configure the plant and, where it has the same name, the
    supervisor's model (one rig file for both); ``truth`` overrides the plant only (a plant
    off its model); ``supervisor`` parameters go to the supervisor only."""
    fmu_dir = Path(fmu_dir)
    names = COMPILED_PAIR if compiled else PAIR
    for name in names:
        if not (fmu_dir / name).exists():
            raise FileNotFoundError(f"{fmu_dir / name} does not exist: run `apvsea build` first")
    rig = dict(rig or {})
    plant = dict(rig, **(truth or {}))
    shared = {k: v for k, v in rig.items() if k in SUPERVISOR_PARAMETERS}
    sup = dict(DEFAULTS["supervisor"], **shared, **(supervisor or {}))
    return coupled_system(fmu_dir / names[0], fmu_dir / names[1], step=step,
                          parameters={"plant": plant, "supervisor": sup})


SYSTEM_DESCRIPTION = ("APVSEA actuator and RFDI+FTC supervisor co-simulated as one FMU by the project's "
                      "master, inside: {plant} + {supervisor}{how}; fault inputs pass through. SI units.")
"""The System FMU's modelDescription description (names the FMUs inside)."""


def build_apvsea_system_fmu(dest, plant_fmu, supervisor_fmu, algorithm: str = "gauss-seidel",
                            order=ORDER, step: float = STEP, parameters: dict | None = None,
                            interface: tuple | None = None) -> Path:
    """Write ``dest/APVSEA_System.fmu``: plant + supervisor (run inside) as one FMI 2.0
    co-simulation FMU running our master (``algorithm`` in ``order``, inner step ``step``
    [s]); ``parameters`` are its start values where they differ from the components'
    (default :func:`defaults_for`); ``interface``: the ``(plant, supervisor)`` FMUs whose
    variables it shows (default the two inside), e.g. the pythonfmu pair's with the compiled
    pair inside."""
    system = coupled_system(plant_fmu, supervisor_fmu, step,
                            parameters=defaults_for(supervisor_fmu) if parameters is None else parameters)
    shown = None if interface is None else dict(zip(("plant", "supervisor"), map(Path, interface)))
    names = (Path(plant_fmu).name, Path(supervisor_fmu).name)
    how = " (compiled)" if names == COMPILED_PAIR else " (pythonfmu)" if names == PAIR else ""
    description = SYSTEM_DESCRIPTION.format(plant=names[0], supervisor=names[1], how=how)
    return build_system_fmu(dest, system, algorithm, order, interface=shown, description=description)


def system_pair(dest) -> tuple[Path, Path]:
    """The pair the System FMU runs inside: :data:`COMPILED_PAIR` when both are built in
    ``dest`` and fresh, else :data:`PAIR` (the pythonfmu pair: no C compiler, or the
    compiled supervisor's core incomplete)."""
    dest = Path(dest)
    compiled = tuple(dest / n for n in COMPILED_PAIR)
    if all(is_fresh(p) for p in compiled):
        return compiled
    return tuple(dest / n for n in PAIR)


def build_apvsea_system_ssp(dest, plant_fmu, supervisor_fmu, faults_fmu=None, events=(), step: float = STEP,
                            parameters: dict | None = None) -> Path:
    """Write ``dest/APVSEA_System.ssp``: components ``plant``, ``supervisor`` and ``faults``
    (the fault source, built if ``faults_fmu`` is None) feeding every open input; ``events``
    become parameter bindings of ``faults`` (:func:`fmus.system_fmu.scenario_parameters`),
    ``parameters`` (default :func:`defaults_for`) bindings of the others."""
    bindings = {c: dict(v) for c, v in (defaults_for(supervisor_fmu) if parameters is None
                                         else parameters).items() if v}
    if events:
        bindings["faults"] = scenario_parameters(events)
    with tempfile.TemporaryDirectory() as tmp:
        faults = build_fault_source(tmp) if faults_fmu is None else faults_fmu
        system = coupled_system(plant_fmu, supervisor_fmu, step, faults, parameters=bindings)
        return build_system_ssp(dest, system)


def build_system_artifacts(dest=Path("fmus")) -> list[Path]:
    """Build ``APVSEA_System.fmu``, ``APVSEA_System.ssp`` (and ``APVSEA_FaultSource.fmu``) in
    ``dest`` from ``dest/APVSEA_Plant.fmu`` and ``dest/RFDI_Supervisor.fmu``; return the paths.
    The System FMU shows the pythonfmu pair's variables and runs :func:`system_pair` inside
    (the compiled pair when it is built: build it first); the SSP holds the pythonfmu pair."""
    dest = Path(dest)
    plant, supervisor = dest / "APVSEA_Plant.fmu", dest / "RFDI_Supervisor.fmu"
    for p in (plant, supervisor):
        if not p.exists():
            raise FileNotFoundError(f"{p} does not exist: build the component FMUs first")
    faults = build_fault_source(dest)
    inner = system_pair(dest)
    return [build_apvsea_system_fmu(dest, *inner, interface=(plant, supervisor)),
            build_apvsea_system_ssp(dest, plant, supervisor, faults), faults]
