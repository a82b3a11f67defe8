"""The CLI under hostile use (issue 14): numeric options checked in one line with exit 2,
runs too long to record refused with the memory they need, SIGINT keeps what was computed."""
from __future__ import annotations

import contextlib
import io
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from apvsea.cli import _parser, main
from cosim import RecordLimitError, TimeSeriesObserver
from tests.conftest import SIGINT_CPU_BOUND, cpu_seconds_after_sigint

ROOT = Path(__file__).resolve().parent.parent

BAD = [
    ["simulate", "--scenario", "motor_encoder", "--stop-time", "nan"],
    ["simulate", "--scenario", "motor_encoder", "--stop-time", "inf"],
    ["simulate", "--scenario", "motor_encoder", "--stop-time", "-1"],
    ["campaign", "--runs", "2", "--seed", "-1", "--out", "x"],
    ["campaign", "--runs", "2", "--mismatch", "nan", "--out", "x"],
    ["campaign", "--runs", "2", "--mismatch", "2", "--out", "x"],
    ["campaign", "--runs", "0", "--out", "x"],
    ["campaign", "--runs", "2", "--workers", "0", "--out", "x"],
    ["campaign", "--runs", "2", "--pot-spikes", "inf", "0.001", "--out", "x"],
    ["plant", "--stop-time", "nan", "--out", "x"],
    ["plant", "--fault-time", "-inf", "--out", "x"],
]


@pytest.mark.parametrize("argv", BAD, ids=lambda a: " ".join(a[:1] + a[-4:-2]))
def test_bad_numeric_option_is_one_line_naming_it_with_exit_2(argv, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2
    assert len(err.splitlines()) == 1
    bad = next(i for i, a in enumerate(argv) if a in ("nan", "inf", "-inf", "-1", "0")
               or (a == "2" and argv[i - 1] == "--mismatch"))
    assert f"argument {argv[bad - 1]}" in err


@settings(max_examples=60, deadline=None)
@given(value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20),
                       st.text(max_size=6)),
       option=st.sampled_from(["--runs", "--workers", "--seed", "--mismatch", "--pot-spikes"]))
def test_campaign_options_accepted_in_range_or_refused_in_one_line(value, option):
    """Any value of a numeric option: parsed to a finite number in its range, or refused in one
    line (naming the option) with exit 2; never a traceback."""
    argv = ["campaign", "--out", "x"] + (["--runs", "1"] if option != "--runs" else [])
    argv += [option, str(value)] + (["0.001"] if option == "--pot-spikes" else [])
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            args = _parser().parse_args(argv)
    except SystemExit as e:
        assert e.code == 2
        line, = err.getvalue().strip().splitlines()
        assert f"argument {option}" in line
        return
    got = getattr(args, option[2:].replace("-", "_"))
    for v in (got if isinstance(got, list) else [got]):
        assert math.isfinite(v)
    assert args.runs >= 1 and args.workers >= 1 and args.seed >= 0 and 0 <= args.mismatch <= 0.5


def test_observer_refuses_a_run_it_cannot_hold_with_the_memory_needed():
    obs = TimeSeriesObserver(max_bytes=10**6)
    obs.names, obs._data, obs._time, obs._n = ["a"], {"Real": np.zeros((1, 3))}, np.zeros(1), 0
    obs.reserve(1000)
    with pytest.raises(RecordLimitError, match=r"needs .* GiB"):
        obs.reserve(10**9)


def _fresh_pair(plant_fmu, fmu_dir) -> None:
    """The session's plant and supervisor FMUs, fresh: the command under test builds nothing
    (whatever ran before in this process or worker) and prints only its own lines."""
    from fmus.build import build_supervisor, is_fresh
    if not is_fresh(fmu_dir / "RFDI_Supervisor.fmu"):
        build_supervisor(fmu_dir)


@pytest.mark.slow
def test_simulate_stop_time_1e9_refused_at_once_naming_the_memory(tmp_path, plant_fmu, fmu_dir):
    _fresh_pair(plant_fmu, fmu_dir)
    r = subprocess.run([sys.executable, "-m", "apvsea.cli", "simulate", "--scenario", "motor_encoder",
                        "--stop-time", "1e9", "--fmus", str(fmu_dir), "--out", str(tmp_path)],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 2, r.stderr
    assert "GiB" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "result.csv").exists()          # refused before the first step


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the CPU time from /proc")
def test_sigint_stops_simulate_within_a_second_and_writes_the_rows_so_far(tmp_path, plant_fmu, fmu_dir):
    _fresh_pair(plant_fmu, fmu_dir)
    for wait in (8.0, 20.0, 45.0):         # imports, FMU loading, the first steps (longer if loaded)
        p = subprocess.Popen([sys.executable, "-m", "apvsea.cli", "simulate", "--scenario", "motor_encoder",
                              "--stop-time", "600", "--fmus", str(fmu_dir), "--out", str(tmp_path)], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(wait)
        assert p.poll() is None, p.communicate()[1]
        cpu, out, err = cpu_seconds_after_sigint(p)
        assert cpu < SIGINT_CPU_BOUND, err
        assert p.returncode == 130, err
        if "interrupted at t =" in err:
            break             # else it was still loading (a busy machine): the same, waiting longer
    assert (tmp_path / "result.csv").is_file(), err
    rows = (tmp_path / "result.csv").read_text().splitlines()
    assert len(rows) > 10 and "interrupted at t =" in err


@pytest.mark.parametrize("command", [["simulate", "--scenario", "nominal"], ["campaign", "--runs", "2"],
                                     ["soak", "--hours", "0.01"]])
def test_compiled_refuses_while_the_c_supervisor_cannot_be_built(tmp_path, command, capsys, monkeypatch):
    """--compiled never silently runs something else: without a complete generated core
    (fmus/sup_c/README.md; here pretended) it stops with one line saying why."""
    from apvsea.cli import main
    from fmus import build_sup_c
    monkeypatch.setattr(build_sup_c, "core_complete", lambda src=build_sup_c.SRC: False)
    assert main([*command, "--compiled", "--out", str(tmp_path / "o"), "--fmus", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [err[0]] and "--compiled: RFDI_Supervisor_C.fmu cannot be built yet" in err[0]
    assert not (tmp_path / "f").exists()                       # nothing was built
