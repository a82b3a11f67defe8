"""Stage a pythonfmu slave with its packages under names of their own, before building.

pythonfmu runs an FMU's Python code by putting the FMU's ``resources`` folder on the host's
``sys.path`` and importing the slave module, so every module the FMU imports is shared with
the host through ``sys.modules``.  Bundled as ``plant_model`` / ``rfdi_fmu`` / ``cosim``, an
FMU would run whatever version of those packages the host imported first (this project's
own CLI, a user's checkout, a second FMU built from other sources) against its own model
description: seen as ``valueReference=60 is not of type Real``, or silently other physics.

So each build copies the slave script and its packages into a staging folder with a tag
taken from their content: ``plant_model`` becomes ``plant_model_<tag>``, the script
``apvsea_plant_slave.py`` becomes ``apvsea_plant_slave_<tag>.py``, and every import
statement of a staged package is rewritten (relative imports need nothing).  The same
sources give the same tag, so FMUs built from one checkout share identical modules; other
sources give other modules.  (The bundled ``pythonfmu`` runtime keeps its name: it is
pythonfmu's own and the same for all our FMUs.)

An FMU is written to a temporary file in its destination folder and renamed over the old
one (a reader sees the old FMU or the new one, never half of one), under the folder's build
lock (:func:`build_lock`, an advisory ``flock`` on ``DEST/.build.lock``) so that concurrent
commands build one after the other and the later ones find the FMUs fresh.
"""
from __future__ import annotations

import contextlib
import fcntl
import hashlib
import io
import os
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Sequence

from pythonfmu.builder import FmuBuilder

from . import shim
from .metadata import finish_fmu

TAG_LENGTH = 10
STATE_OPTIONS = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
"""Builder options of a slave whose whole state :class:`common.slave_table.FmiGuard` saves."""
_held: dict[str, int] = {}


class CorruptFMUError(ValueError):
    """An FMU file that is not a readable zip archive with a modelDescription.xml."""


def check_fmu_file(path: Path) -> None:
    """:class:`CorruptFMUError` (one line, naming the file) unless ``path`` is a complete FMU
    archive: a zip whose members read back with their checksums, with a modelDescription.xml."""
    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
            names = z.namelist()
    except (zipfile.BadZipFile, EOFError, OSError) as e:
        if isinstance(e, (FileNotFoundError, IsADirectoryError, PermissionError)):
            raise
        raise CorruptFMUError(f"{path}: not a valid FMU (truncated or corrupt zip archive: {e}); "
                              "rebuild it with `apvsea build`") from None
    if bad is not None:
        raise CorruptFMUError(f"{path}: corrupt FMU (member {bad} fails its checksum); rebuild it with `apvsea build`")
    if "modelDescription.xml" not in names:
        raise CorruptFMUError(f"{path}: not an FMU (no modelDescription.xml)")


@contextlib.contextmanager
def build_lock(dest: Path):
    """Hold the build lock of folder ``dest`` (created if missing); reentrant in a process."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    key = str(dest.resolve())
    if _held.get(key):
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    with open(dest / ".build.lock", "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        _held[key] = 1
        try:
            yield
        finally:
            _held[key] = 0
            fcntl.flock(f, fcntl.LOCK_UN)


@contextlib.contextmanager
def atomic_output(dest: Path):
    """A temporary folder inside ``dest`` to write into; :func:`publish` moves its files
    into ``dest`` by rename. Removed on exit whatever happens."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".tmp_build_", dir=dest))
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def publish(built: Path, dest: Path) -> Path:
    """Rename ``built`` (a file in a temporary folder of ``dest``) to ``dest/<its name>``."""
    out = Path(dest) / Path(built).name
    os.replace(built, out)
    return out


def _sources(package: Path):
    return sorted(f for f in package.rglob("*") if f.is_file() and "__pycache__" not in f.parts)


def source_tag(script: Path, packages: Sequence[Path]) -> str:
    """Hex digest (:data:`TAG_LENGTH` characters) of the script, every file of the packages
    and the FMI shim's sources (:func:`fmus.shim.digest`)."""
    h = hashlib.sha256(shim.digest())
    for root, files in [(script.parent, [script])] + [(p.parent, _sources(p)) for p in packages]:
        for f in files:
            h.update(str(f.relative_to(root)).encode())
            h.update(b"\0")
            h.update(f.read_bytes())
    return h.hexdigest()[:TAG_LENGTH]


def rewrite_imports(text: str, names: dict[str, str]) -> str:
    """``text`` with ``import P...`` / ``from P... import`` of each package ``P`` of ``names``
    renamed to ``names[P]`` (at any indentation; other text untouched)."""
    if not names:
        return text
    pattern = re.compile(r"^(\s*(?:from|import)\s+)(" + "|".join(map(re.escape, names)) + r")(?=[\s.]|$)", re.M)
    return pattern.sub(lambda m: m.group(1) + names[m.group(2)], text)


def stage(script: Path, packages: Sequence[Path], staging: Path) -> tuple[Path, list[Path]]:
    """Copy ``script`` and ``packages`` into ``staging`` under tagged names (module doc);
    return the staged script and package folders, for ``FmuBuilder.build_FMU``."""
    script, packages = Path(script), [Path(p) for p in packages]
    tag = source_tag(script, packages)
    names = {p.name: f"{p.name}_{tag}" for p in packages}
    staging.mkdir(parents=True, exist_ok=True)
    staged = []
    for pkg in packages:
        dest = staging / names[pkg.name]
        for f in _sources(pkg):
            out = dest / f.relative_to(pkg)
            out.parent.mkdir(parents=True, exist_ok=True)
            if f.suffix == ".py":
                out.write_text(rewrite_imports(f.read_text(encoding="utf-8"), names), encoding="utf-8")
            else:
                shutil.copy2(f, out)
        staged.append(dest)
    staged_script = staging / f"{script.stem}_{tag}.py"
    staged_script.write_text(rewrite_imports(script.read_text(encoding="utf-8"), names), encoding="utf-8")
    return staged_script, staged


def build_fmu(script: Path, packages: Sequence[Path], dest: Path, extra_files: Sequence[Path] = (),
              **options) -> Path:
    """``FmuBuilder.build_FMU`` of ``script`` with ``packages`` staged under tagged names
    (module doc) and ``extra_files`` (copied into the resources as they are); ``options``
    go to the builder (e.g. ``canHandleVariableCommunicationStepSize``).  pythonfmu's log
    output is swallowed.  The FMI shim is put in front of pythonfmu's library (:mod:`fmus.shim`);
    the model description is finished by :func:`fmus.metadata.finish_fmu` (content GUID,
    units, output dependencies, generation tool).  Written atomically under the build lock
    (module doc); returns the
    FMU's path."""
    dest = Path(dest)
    with build_lock(dest), atomic_output(dest) as out_dir, \
            tempfile.TemporaryDirectory(prefix="apvsea_stage_") as tmp:
        staged_script, staged = stage(Path(script), packages, Path(tmp))
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                out = FmuBuilder.build_FMU(staged_script, dest=out_dir, project_files=[*staged, *extra_files],
                                           **options)
        finally:   # the builder leaves the staging folder on sys.path
            while tmp in sys.path:
                sys.path.remove(tmp)
        shim.install(Path(out))
        return publish(finish_fmu(Path(out)), dest)
