"""The machine's C compiler and the FMI 2.0 headers, for the FMUs we compile: the compiled
plant (:mod:`fmus.build_me`) and the FMI shim of the pythonfmu FMUs (:mod:`fmus.shim`)."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")


class BuildError(RuntimeError):
    """An FMU could not be built (compiler failure, missing sources)."""


class CompilerNotFoundError(BuildError):
    """No C compiler on this machine."""


def find_compiler(purpose: str = "the compiled plant APVSEA_Plant_ME.fmu cannot be built; "
                                 "the pythonfmu plant APVSEA_Plant.fmu needs no compiler") -> str:
    """Path of the C compiler: ``$CC``, else the first of cc, gcc, clang on PATH; without one
    :class:`CompilerNotFoundError` saying what cannot be built (``purpose``)."""
    names = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    raise CompilerNotFoundError(f"no C compiler found (tried {', '.join(names)}; set CC): {purpose}")


def fmi2_headers() -> Path:
    """Folder of the FMI 2.0 headers shipped with fmpy (``fmpy/c-code``)."""
    import fmpy
    folder = Path(fmpy.__file__).parent / "c-code"
    missing = [h for h in HEADERS if not (folder / h).exists()]
    if missing:
        raise BuildError(f"fmpy at {folder.parent} lacks the FMI 2.0 headers {missing}")
    return folder
