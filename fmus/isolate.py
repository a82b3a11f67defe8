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
"""
from __future__ import annotations

import hashlib
import re
import shutil
from pathlib import Path
from typing import Sequence

TAG_LENGTH = 10


def _sources(package: Path):
    return sorted(f for f in package.rglob("*") if f.is_file() and "__pycache__" not in f.parts)


def source_tag(script: Path, packages: Sequence[Path]) -> str:
    """Hex digest (:data:`TAG_LENGTH` characters) of the script and every file of the packages."""
    h = hashlib.sha256()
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
    output is swallowed; returns the FMU's path."""
    import contextlib
    import io
    import sys
    import tempfile
    from pythonfmu.builder import FmuBuilder
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="apvsea_stage_") as tmp:
        staged_script, staged = stage(Path(script), packages, Path(tmp))
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                out = FmuBuilder.build_FMU(staged_script, dest=dest, project_files=[*staged, *extra_files], **options)
        finally:   # the builder leaves the staging folder on sys.path
            while tmp in sys.path:
                sys.path.remove(tmp)
    return Path(out)
