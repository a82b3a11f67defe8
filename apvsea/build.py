"""``apvsea build``: every artefact of the project, in dependency order (component FMUs, the
coupled system's FMU and SSP, the compiled plant)."""
from __future__ import annotations

import warnings
from pathlib import Path

from fmus.build import FMU_DIR, build_axis, build_plant, build_supervisor
from fmus.build_me import BuildError, build_plant_me

from .system import build_system_artifacts


def build_all(dest: Path = FMU_DIR) -> list[Path]:
    """Build every artefact of the project into ``dest``; return the written paths.

    The compiled Model Exchange plant needs a C compiler; without one it is skipped with a
    warning and everything else still builds."""
    dest = Path(dest)
    out = [build_plant(dest), build_supervisor(dest), build_axis(dest)]
    out += build_system_artifacts(dest)
    try:
        out.append(build_plant_me(dest))
    except BuildError as e:
        warnings.warn(f"APVSEA_Plant_ME.fmu not built: {e}", RuntimeWarning, stacklevel=2)
    return out
