"""An FMU that `apvsea build` may skip (the compiled ones): the tests that need it skip only when
no C compiler is found; with one, a missing FMU is a build failure (``apvsea build`` turns any
BuildError into a warning, which a skip would hide: a variable-table mismatch once did)."""
from __future__ import annotations

from pathlib import Path

import pytest

from fmus.compiler import CompilerNotFoundError, find_compiler


def built_or_skip(fmus, name: str) -> Path:
    """``name`` among ``fmus`` (a folder or a list of built paths)."""
    found = [p for p in (Path(fmus).iterdir() if isinstance(fmus, (str, Path)) else fmus) if Path(p).name == name]
    if found:
        return Path(found[0])
    try:
        find_compiler()
    except CompilerNotFoundError:
        pytest.skip(f"{name} not built (no C compiler)")
    pytest.fail(f"{name} not built although a C compiler is there: see apvsea build's warning")
