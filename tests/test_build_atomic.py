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


ROOT = Path(__file__).resolve().parent.parent


def test_three_concurrent_simulates_after_a_source_change_build_once(tmp_path):
    """Issue 14 item 6: three ``apvsea simulate`` started together on a folder whose FMUs are
    from other sources (what a source change leaves: :func:`fmus.build.stale` tells it by the
    source tag) all succeed; one builds, the others wait for its lock and find the FMUs fresh;
    nobody reads a half-written FMU (seen before: BadZipFile in 2 of 4 trials)."""
    import subprocess
    import sys
    from fmus.build import is_fresh, stale
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    for name, slave in (("APVSEA_Plant.fmu", "apvsea_plant_slave"), ("RFDI_Supervisor.fmu", "rfdi_supervisor_slave")):
        with zipfile.ZipFile(fmus / name, "w") as z:          # built from other sources: stale
            z.writestr("modelDescription.xml", "<fmiModelDescription/>")
            z.writestr(f"resources/{slave}_0000000000.py", "")
    assert stale(fmus) == ["APVSEA_Plant.fmu", "RFDI_Supervisor.fmu"]
    procs = [subprocess.Popen([sys.executable, "-m", "apvsea.cli", "simulate", "--scenario", "motor_encoder",
                               "--stop-time", "0.2", "--fmus", str(fmus), "--out", str(tmp_path / f"out{i}")],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(3)]
    results = [p.communicate(timeout=900) for p in procs]
    errs = [err for _, err in results]
    assert [p.returncode for p in procs] == [0, 0, 0], errs
    assert not any("BadZipFile" in e or "Traceback" in e for e in errs), errs
    assert sum("building the FMUs into" in e for e in errs) == 1, errs      # built once
    assert is_fresh(fmus / "APVSEA_Plant.fmu") and is_fresh(fmus / "RFDI_Supervisor.fmu")
    for f in fmus.glob("*.fmu"):
        check_fmu_file(f)
    assert not list(fmus.glob(".tmp_build_*"))                              # no staging left behind
    rows = [(tmp_path / f"out{i}" / "result.csv").read_text() for i in range(3)]
    assert rows[0] == rows[1] == rows[2] and len(rows[0].splitlines()) > 100   # same seed, same run
