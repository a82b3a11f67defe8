"""Build ``APVSEA_Plant_ME.fmu``: the plant compiled from its bond graph (FMI 2.0 ME + CS, one binary).

The C sources are the generated model ``fmus/me_c/apvsea_generated.h`` and the FMI glue
``fmus/me_c/apvsea_fmi2.c``; ``modelDescription.xml`` is generated alongside from the
parameter, fault and output declarations (``python -m codegen`` regenerates
all three, ``tests/test_codegen.py`` checks they are current).  The build needs no sympy: it
compiles the committed sources with the machine's C compiler (``$CC``, else ``cc``/``gcc``/
``clang``) against the FMI 2.0 headers that fmpy ships, and zips::

    modelDescription.xml
    binaries/linux64/APVSEA_Plant_ME.so
    sources/apvsea_fmi2.c  sources/apvsea_generated.h  sources/fmi2*.h  sources/buildDescription.xml

Without a compiler :class:`CompilerNotFoundError` is raised (the pythonfmu plant,
``fmus.build.build_plant``, does not need one).
"""
from __future__ import annotations

import platform
import re
import subprocess
import tempfile
import zipfile
from pathlib import Path

from .compiler import HEADERS, BuildError, CompilerNotFoundError, find_compiler, fmi2_headers  # noqa: F401 (public here too)
from .isolate import atomic_output, build_lock, publish

SRC = Path(__file__).resolve().parent / "me_c"
MODEL_IDENTIFIER = "APVSEA_Plant_ME"
FMU_NAME = f"{MODEL_IDENTIFIER}.fmu"
SOURCES = ("apvsea_fmi2.c", "apvsea_generated.h")
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99", "-D_DEFAULT_SOURCE", "-fvisibility=default")


def _platform() -> tuple[str, str]:
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        raise BuildError(f"building {FMU_NAME} is set up for linux64 only (this is "
                         f"{platform.system()} {platform.machine()}); compile sources/ by hand elsewhere")
    return "linux64", ".so"


def _build_description() -> str:
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<fmiBuildDescription fmiVersion="3.0">\n'
            '  <BuildConfiguration modelIdentifier="APVSEA_Plant_ME">\n'
            '    <SourceFileSet language="C99">\n'
            '      <SourceFile name="apvsea_fmi2.c"/>\n'
            '    </SourceFileSet>\n'
            '    <Library name="m"/>\n'
            '  </BuildConfiguration>\n'
            '</fmiBuildDescription>\n')


def build_plant_me(dest: Path = Path("fmus"), co_simulation: bool = True) -> Path:
    """Compile and write ``dest/APVSEA_Plant_ME.fmu``; return its path.

    ``co_simulation=False`` leaves the CoSimulation interface out of modelDescription.xml
    (same binary), for importers that would otherwise pick it, e.g. ``fmpy simulate``.

    Raises :class:`CompilerNotFoundError` without a C compiler, :class:`BuildError` if the
    compilation fails (with the compiler's messages).
    """
    cc = find_compiler()
    headers = fmi2_headers()
    plat, ext = _platform()
    for name in SOURCES + ("modelDescription.xml",):
        if not (SRC / name).exists():
            raise BuildError(f"{SRC / name} is missing: run `python -m codegen`")
    dest = Path(dest)
    with build_lock(dest), atomic_output(dest) as staging, tempfile.TemporaryDirectory() as tmp:
        lib = Path(tmp) / f"{MODEL_IDENTIFIER}{ext}"
        cmd = [cc, *CFLAGS, "-I", str(SRC), "-I", str(headers), "-o", str(lib), str(SRC / "apvsea_fmi2.c"), "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise BuildError(f"compiling {FMU_NAME} failed ({' '.join(cmd)}):\n{r.stderr}")
        out = staging / FMU_NAME          # written aside, then renamed into dest (fmus.isolate)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            md = (SRC / "modelDescription.xml").read_text()
            if not co_simulation:
                md = re.sub(r"\n  <CoSimulation [^>]*/>", "", md)
            z.writestr("modelDescription.xml", md)
            z.write(lib, f"binaries/{plat}/{lib.name}")
            for name in SOURCES:
                z.write(SRC / name, f"sources/{name}")
            for name in HEADERS:
                z.write(headers / name, f"sources/{name}")
            z.writestr("sources/buildDescription.xml", _build_description())
        return publish(out, dest)


if __name__ == "__main__":
    print(build_plant_me())
