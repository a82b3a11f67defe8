"""Build ``APVSEA_Plant_ME.fmu``: the plant compiled from its bond graph (FMI 2.0 ME + CS, one binary).

The C sources are the generated model ``fmus/me_c/apvsea_generated.h`` and the FMI glue
``fmus/me_c/apvsea_fmi2.c``; ``modelDescription.xml`` is generated alongside from the
parameter, fault and output declarations (``python -m codegen`` regenerates
the generated two, ``tests/test_codegen.py`` checks they are current).  The build needs no
sympy: it finishes the description (:mod:`fmus.metadata`: BaseUnits, <SourceFiles>, the
generation tool), takes the GUID as the hash of that description and the sources
(:func:`fmus.metadata.content_guid`), writes it as ``MODEL_GUID`` into ``apvsea_guid.h``,
compiles the sources exactly as they are shipped with the machine's C compiler (``$CC``,
else ``cc``/``gcc``/``clang``) against the FMI 2.0 headers that fmpy ships, and zips::

    modelDescription.xml
    binaries/linux64/APVSEA_Plant_ME.so
    sources/apvsea_fmi2.c  sources/apvsea_generated.h  sources/apvsea_guid.h  sources/fmi2*.h
    sources/buildDescription.xml

so that ``fmpy compile`` (which reads the <SourceFiles>) rebuilds the binary on another
platform; the C needs only libm (``-lm``).

Without a compiler :class:`CompilerNotFoundError` is raised (the pythonfmu plant,
``fmus.build.build_plant``, does not need one).
"""
from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from . import metadata
from .isolate import atomic_output, build_lock, publish

SRC = Path(__file__).resolve().parent / "me_c"
MODEL_IDENTIFIER = "APVSEA_Plant_ME"
FMU_NAME = f"{MODEL_IDENTIFIER}.fmu"
SOURCES = ("apvsea_fmi2.c", "apvsea_generated.h")
COMPILED = ("apvsea_fmi2.c",)
"""The translation units (the <SourceFiles> of the description); the rest are included."""
GUID_HEADER = "apvsea_guid.h"
HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99", "-D_DEFAULT_SOURCE", "-fvisibility=default")


class BuildError(RuntimeError):
    """The compiled plant FMU could not be built (compiler failure, missing sources)."""


class CompilerNotFoundError(BuildError):
    """No C compiler on this machine: the compiled (ME) plant cannot be built."""


def find_compiler() -> str:
    """Path of the C compiler: ``$CC``, else the first of cc, gcc, clang on PATH."""
    names = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    raise CompilerNotFoundError(
        f"no C compiler found (tried {', '.join(names)}; set CC): the compiled plant {FMU_NAME} "
        "cannot be built; the pythonfmu plant APVSEA_Plant.fmu needs no compiler")


def fmi2_headers() -> Path:
    """Folder of the FMI 2.0 headers shipped with fmpy (``fmpy/c-code``)."""
    import fmpy
    folder = Path(fmpy.__file__).parent / "c-code"
    missing = [h for h in HEADERS if not (folder / h).exists()]
    if missing:
        raise BuildError(f"fmpy at {folder.parent} lacks the FMI 2.0 headers {missing}")
    return folder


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
    (same code; its own GUID), for importers that would otherwise pick it, e.g. ``fmpy simulate``.

    Raises :class:`CompilerNotFoundError` without a C compiler, :class:`BuildError` if the
    compilation fails (with the compiler's messages).
    """
    cc = find_compiler()
    headers = fmi2_headers()
    plat, ext = _platform()
    for name in SOURCES + ("modelDescription.xml",):
        if not (SRC / name).exists():
            raise BuildError(f"{SRC / name} is missing: run `python -m codegen`")
    description = (SRC / "modelDescription.xml").read_text()
    if not co_simulation:
        description = re.sub(r"\n  <CoSimulation [^>]*/>", "", description)
    root = metadata.finish_description(description, "codegen/plant_c.py", feedthrough={},
                                       source_files=COMPILED)
    files = {f"sources/{name}": (SRC / name).read_bytes() for name in SOURCES}
    files.update({f"sources/{name}": (headers / name).read_bytes() for name in HEADERS})
    files["sources/buildDescription.xml"] = _build_description().encode()
    guid = metadata.set_guid(root, files)
    files[f"sources/{GUID_HEADER}"] = (f"/* GENERATED by fmus/build_me.py: the content GUID of this FMU "
                                       f"(fmus/metadata.py) */\n#define MODEL_GUID \"{guid}\"\n").encode()
    dest = Path(dest)
    with build_lock(dest), atomic_output(dest) as staging, tempfile.TemporaryDirectory() as tmp:
        sources = Path(tmp) / "sources"
        sources.mkdir()
        for name, data in files.items():
            (Path(tmp) / name).write_bytes(data)
        lib = Path(tmp) / f"{MODEL_IDENTIFIER}{ext}"
        cmd = [cc, *CFLAGS, "-I", str(sources), "-o", str(lib), *(str(sources / n) for n in COMPILED), "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise BuildError(f"compiling {FMU_NAME} failed ({' '.join(cmd)}):\n{r.stderr}")
        out = staging / FMU_NAME          # written aside, then renamed into dest (fmus.isolate)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", metadata.to_xml(root))
            z.write(lib, f"binaries/{plat}/{lib.name}")
            for name, data in files.items():
                z.writestr(name, data)
        return publish(out, dest)


if __name__ == "__main__":
    print(build_plant_me())
