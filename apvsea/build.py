"""``apvsea build``: every artefact of the project, in dependency order (component FMUs, the
compiled plant and supervisor, the coupled system's FMU -- the compiled pair inside when
built -- and SSP)."""
from __future__ import annotations

import warnings
from pathlib import Path

from fmus.build import FMU_DIR, build_axis, build_plant, build_supervisor
from fmus.build_me import BuildError, build_plant_me
from fmus.build_sup_c import build_supervisor_c

from .system import build_system_artifacts


def build_all(dest: Path = FMU_DIR) -> list[Path]:
    """Build every artefact of the project into ``dest``; return the written paths.

    The compiled plant and supervisor need a C compiler (the supervisor also its complete
    generated core, :mod:`fmus.build_sup_c`); without, each is skipped with a warning and
    everything else still builds."""
    dest = Path(dest)
    out = [build_plant(dest), build_supervisor(dest), build_axis(dest)]
    try:
        out.append(build_plant_me(dest))
    except BuildError as e:
        warnings.warn(f"APVSEA_Plant_ME.fmu not built: {e}", RuntimeWarning, stacklevel=2)
    try:
        out.append(build_supervisor_c(dest))
    except BuildError as e:
        warnings.warn(f"RFDI_Supervisor_C.fmu not built: {e}", RuntimeWarning, stacklevel=2)
    out += build_system_artifacts(dest)     # after the compiled pair: the System FMU runs it inside
    return out
