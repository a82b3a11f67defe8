"""Build the project's pythonfmu FMUs into ``fmus/`` (or another folder), and tell whether a
built one is fresh.

Each slave script is a thin FMI layer; the packages it wraps are bundled into the FMU's
resources so the FMU runs in any Python host that has numpy (pythonfmu does not bundle
third-party dependencies), under names tagged with the sources' hash so that it never runs
a host's package of the same name (:mod:`fmus.isolate`).  The tag is also how freshness is
told: an FMU is fresh when it holds its slave script under the tag of today's sources.
"""
from __future__ import annotations

import zipfile
from pathlib import Path

from . import build_me, build_sup_c, shim
from .isolate import STATE_OPTIONS, build_fmu, build_lock, source_tag
from .metadata import finished_by_this_version

ROOT = Path(__file__).resolve().parent.parent
FMU_DIR = Path("fmus")
_PLANT, _SUPERVISOR, _COMMON = ROOT / "plant_model", ROOT / "rfdi_fmu", ROOT / "common"
SOURCES = {
    "APVSEA_Plant.fmu": (_PLANT / "apvsea_plant_slave.py", (_PLANT, _COMMON)),
    "APVSEA_Axis.fmu": (_PLANT / "axis_slave.py", (_PLANT, _COMMON)),
    "RFDI_Supervisor.fmu": (_SUPERVISOR / "rfdi_supervisor_slave.py", (_SUPERVISOR, _PLANT, _COMMON)),
}
"""FMU file -> (slave script, packages bundled with it)."""


FIXED_STEP = {"RFDI_Supervisor.fmu"}
"""FMUs that step only at their period (``canHandleVariableCommunicationStepSize = false``: a
master keeps the step fixed, e.g. fmpy does not cut it at an input event)."""


def _build(name: str, dest: Path) -> Path:
    script, packages = SOURCES[name]
    options = dict(STATE_OPTIONS)
    if name in FIXED_STEP:
        options["canHandleVariableCommunicationStepSize"] = False
    return build_fmu(script, packages, Path(dest), **options)


def build_plant(dest: Path = FMU_DIR) -> Path:
    """Write ``dest/APVSEA_Plant.fmu`` (FMI 2.0 co-simulation) and return its path."""
    return _build("APVSEA_Plant.fmu", dest)


def build_axis(dest: Path = FMU_DIR) -> Path:
    """Write ``dest/APVSEA_Axis.fmu``, the single-axis model of the measured-data workflow."""
    return _build("APVSEA_Axis.fmu", dest)


def build_supervisor(dest: Path = FMU_DIR) -> Path:
    """Write ``dest/RFDI_Supervisor.fmu`` (FMI 2.0 co-simulation) and return its path."""
    return _build("RFDI_Supervisor.fmu", dest)


COMPILED = {"APVSEA_Plant_ME.fmu": build_me.is_fresh, "RFDI_Supervisor_C.fmu": build_sup_c.is_fresh}
"""Compiled FMU file -> its freshness check (the FMU's GUID is today's content GUID)."""
COMPILED_PAIR = ("APVSEA_Plant_ME.fmu", "RFDI_Supervisor_C.fmu")
"""The compiled plant and supervisor (``--compiled``)."""


def is_fresh(fmu: Path) -> bool:
    """Whether ``fmu`` (one of :data:`SOURCES` or :data:`COMPILED`) exists and was built from
    today's sources, the FMI shim's included, with the shim wherever it can be compiled
    (:func:`fmus.shim.is_current`), its description finished by this version of the package
    (:mod:`fmus.metadata`); a compiled one: :data:`COMPILED`."""
    fmu = Path(fmu)
    if fmu.name in COMPILED:
        return COMPILED[fmu.name](fmu)
    script, packages = SOURCES[fmu.name]
    expected = f"resources/{script.stem}_{source_tag(script, packages)}.py"
    try:
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            description = z.read("modelDescription.xml")
    except (OSError, KeyError, zipfile.BadZipFile):
        return False
    return expected in names and finished_by_this_version(description) and shim.is_current(names)


def stale(dest: Path = FMU_DIR, names=("APVSEA_Plant.fmu", "RFDI_Supervisor.fmu")) -> list[str]:
    """The FMUs among ``names`` in ``dest`` that are missing or built from other sources."""
    return [n for n in names if not is_fresh(Path(dest) / n)]
