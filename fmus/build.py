"""Build the project's FMUs with pythonfmu into ``fmus/`` (or another folder).

Each slave script is a thin FMI layer; the package it wraps is bundled into the FMU's
resources so the FMU runs in any Python host that has numpy (pythonfmu does not bundle
third-party dependencies), under names tagged with the sources' hash so that it never runs
a host's package of the same name (:mod:`fmus.isolate`).
"""
from __future__ import annotations

from pathlib import Path

from .isolate import build_fmu

ROOT = Path(__file__).resolve().parent.parent
FMU_DIR = Path("fmus")


def build_plant(dest: Path = FMU_DIR) -> Path:
    """Write ``dest/APVSEA_Plant.fmu`` (FMI 2.0 co-simulation) and return its path."""
    pkg = ROOT / "plant_model"
    return build_fmu(pkg / "apvsea_plant_slave.py", [pkg], Path(dest))


def build_axis(dest: Path = FMU_DIR) -> Path:
    """Write ``dest/APVSEA_Axis.fmu``, the single-axis model of the measured-data workflow."""
    pkg = ROOT / "plant_model"
    return build_fmu(pkg / "axis_slave.py", [pkg], Path(dest))


def build_supervisor(dest: Path = FMU_DIR) -> Path:
    """Write ``dest/RFDI_Supervisor.fmu`` (FMI 2.0 co-simulation) and return its path."""
    return build_fmu(ROOT / "rfdi_fmu" / "rfdi_supervisor_slave.py",
                  [ROOT / "rfdi_fmu", ROOT / "plant_model"], Path(dest))


def build_all(dest: Path = FMU_DIR) -> list[Path]:
    """Build every artefact of the project into ``dest``; return the written paths.

    The compiled Model Exchange plant needs a C compiler; without one it is skipped with a
    warning and everything else still builds."""
    import warnings
    from .build_me import BuildError, build_plant_me
    from .system import build_system_artifacts
    dest = Path(dest)
    out = [build_plant(dest), build_supervisor(dest), build_axis(dest)]
    out += build_system_artifacts(dest)
    try:
        out.append(build_plant_me(dest))
    except BuildError as e:
        warnings.warn(f"APVSEA_Plant_ME.fmu not built: {e}", RuntimeWarning, stacklevel=2)
    return out
