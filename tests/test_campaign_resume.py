"""Campaign checkpoints (issue 14): completed runs kept, ``--resume`` gives the metrics of an
uninterrupted campaign, a new campaign never leaves an older one's files beside its own."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from apvsea.campaign import Checkpoint, write_atomic
from apvsea.cli import main
from tests.conftest import SIGINT_CPU_BOUND, cpu_seconds_after_sigint

ROOT = Path(__file__).resolve().parent.parent
ARGS = ["campaign", "--runs", "3", "--seed", "5", "--policies", "cusum"]


def test_new_campaign_removes_an_older_campaigns_files(tmp_path):
    for name in ("metrics.json", "runs.json", "report.md", "confusion.png", "delays.png"):
        (tmp_path / name).write_text("old")
    Checkpoint(tmp_path, {"runs": 3}).close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["campaign.json", "checkpoint.jsonl"]


def test_resume_refuses_other_options_and_skips_a_truncated_line(tmp_path):
    c = Checkpoint(tmp_path, {"runs": 3, "seed": 1})
    c.add({"index": 0, "x": 1})
    c.close()
    with open(tmp_path / "checkpoint.jsonl", "a") as f:
        f.write('{"index": 1, "x"')                 # a process killed mid-line
    assert set(Checkpoint(tmp_path, {"runs": 3, "seed": 1}, resume=True).done) == {0}
    with pytest.raises(ValueError, match="seed"):
        Checkpoint(tmp_path, {"runs": 3, "seed": 2}, resume=True)


def test_write_atomic_leaves_no_temporary_file(tmp_path):
    write_atomic(tmp_path / "a.json", "{}")
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


@pytest.mark.slow
def test_interrupted_then_resumed_campaign_has_the_uninterrupted_metrics(tmp_path):
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert main(ARGS + ["--out", str(whole)]) == 0
    runs = json.loads((whole / "runs.json").read_text())["runs"]
    # an interruption after the first run: what the checkpoint then holds
    from apvsea.campaign import CONDITIONS, MASTERS
    request = json.loads(json.dumps({"runs": 3, "seed": 5, "mismatch": 0.10, "plant": {}, "policies": ["cusum"],
                                     "conditions": list(CONDITIONS), "masters": list(MASTERS),
                                     "fmus": str((ROOT / "fmus").resolve())}))
    c = Checkpoint(part, request)
    c.add(runs[0])
    c.close()
    assert main(ARGS + ["--out", str(part), "--resume"]) == 0
    assert (part / "metrics.json").read_bytes() == (whole / "metrics.json").read_bytes()
    assert not (part / "checkpoint.jsonl").exists()


@pytest.mark.slow
def test_sigint_keeps_completed_runs_and_resume_finishes(tmp_path, plant_fmu, fmu_dir):
    from fmus.build import build_supervisor, is_fresh
    if not is_fresh(fmu_dir / "RFDI_Supervisor.fmu"):
        build_supervisor(fmu_dir)                     # fresh FMUs: the command builds nothing
    out = tmp_path / "c"
    fmus = ["--fmus", str(fmu_dir)]
    p = subprocess.Popen([sys.executable, "-m", "apvsea.cli", *ARGS[:2], "6", *ARGS[3:], *fmus, "--out", str(out)],
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = out / "checkpoint.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not (journal.exists() and journal.read_text().count("\n") >= 1):
        time.sleep(0.2)
    cpu, _, err = cpu_seconds_after_sigint(p)
    assert cpu < SIGINT_CPU_BOUND and p.returncode == 130, err
    assert not (out / "metrics.json").exists()
    kept = journal.read_text().count("\n")
    assert 1 <= kept < 6
    assert main([*ARGS[:2], "6", *ARGS[3:], *fmus, "--out", str(out), "--resume"]) == 0
    assert len(json.loads((out / "runs.json").read_text())["runs"]) == 6
