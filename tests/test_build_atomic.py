"""FMU files (issue 14): a corrupt or truncated FMU is named in one line; builds publish by
rename under a lock (no half-written FMU is ever visible)."""
from __future__ import annotations

import threading
import zipfile
from pathlib import Path

import pytest

from fmus.isolate import CorruptFMUError, atomic_output, build_lock, check_fmu_file, publish


def _fmu(path: Path) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>" * 200)
    return path


def test_truncated_fmu_is_named_in_one_line(tmp_path):
    good = _fmu(tmp_path / "A.fmu")
    check_fmu_file(good)
    bad = tmp_path / "B.fmu"
    bad.write_bytes(good.read_bytes()[:-40])
    with pytest.raises(CorruptFMUError) as e:
        check_fmu_file(bad)
    assert str(bad) in str(e.value) and "\n" not in str(e.value)


def test_publish_renames_a_complete_file_into_place(tmp_path):
    with atomic_output(tmp_path) as staging:
        out = publish(_fmu(staging / "X.fmu"), tmp_path)
    assert out == tmp_path / "X.fmu" and sorted(p.name for p in tmp_path.iterdir()) == ["X.fmu"]


def test_build_lock_is_reentrant_and_exclusive_between_threads_of_work(tmp_path):
    order = []
    with build_lock(tmp_path):
        with build_lock(tmp_path):           # reentrant in one process
            order.append("inner")

    def other():
        import fcntl
        with open(tmp_path / ".build.lock", "a+") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            order.append("other")
    with build_lock(tmp_path):
        t = threading.Thread(target=other)
        t.start()
        t.join(0.3)
        order.append("held")
    t.join(5)
    assert order == ["inner", "held", "other"]
