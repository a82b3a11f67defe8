"""``apvsea soak``: fault-free runs over the campaign's operating conditions, false alarms per
hour with their exact Poisson bound (issue 13 item 4)."""
from __future__ import annotations

import json
import math

import pytest

from apvsea import campaign, soak
from apvsea.cli import main
from apvsea.confidence import poisson_rate
from apvsea.run import profile
from common.names import NONE


def test_soak_runs_are_fault_free_cover_the_hours_and_depend_on_the_seed_only():
    specs = soak.soak_runs(0.5, seed=4, run_length=40.0)
    assert len(specs) == 45                                   # 1800 s / 40 s
    assert all(s.component == NONE and s.fault_time is None for s in specs)
    assert all(s.scenario().stop_time == 40.0 for s in specs)
    assert soak.soak_runs(0.5, seed=4, run_length=40.0) == specs
    assert soak.soak_runs(0.5, seed=5, run_length=40.0) != specs
    assert len(soak.soak_runs(0.01, seed=4, run_length=40.0)) == 1          # never less than asked
    assert {s.condition for s in specs} == set(campaign.CONDITIONS)
    assert {s.master for s in specs} == set(campaign.MASTERS)


def test_long_runs_stretch_the_steps_and_the_chirp_over_the_whole_run():
    specs = soak.soak_runs(2.0, seed=0, run_length=120.0)
    chirps = [s for s in specs if s.condition == "chirp"]
    steps = [s for s in specs if s.condition == "steps"]
    assert chirps and steps
    for s in chirps:                          # the chirp ends at its top frequency, not 20x beyond it
        kind, off, a, f0, f1, duration, ramp = s.reference
        assert duration == 120.0 and f1 <= 2.5
    for s in steps:
        times = [t for t, _ in s.reference[2:]]
        assert times[-1] > 100.0 and all(abs(v) <= 1.2 for _, v in s.reference[2:])
        f = profile(s.reference)
        assert f(times[-1]) == s.reference[-1][1] and f(times[0] - 0.01) == s.reference[1]


def test_the_campaign_draws_are_unchanged_by_the_soak_options():
    """The component, condition and master of every run as before the soak existed (the
    campaign's regression: the 40-run sample the campaign test pins)."""
    every = campaign.sample_runs(40, seed=11)
    assert [(every[i].component, every[i].condition, every[i].master) for i in (9, 5, 28)] == [
        ("cable", "steps", "jacobi"), ("none", "human", "jacobi"), ("motor_encoder", "steps", "gauss-seidel")]
    assert all(s.duration is None and s.scenario().stop_time == campaign.FAULT_FREE_STOP
               for s in every if s.component == NONE)
    with pytest.raises(ValueError, match="unknown component 'belt'"):
        campaign.sample_runs(3, 0, components=("belt",))


def _result(index, condition, master, duration, alarms, mode="normal"):
    return {"index": index, "component": NONE, "fault_time": None, "value": 0, "condition": condition,
            "master": master, "duration": duration,
            "policies": {"cusum": {"false_alarms": alarms, "detected_at": 1.0 if alarms else None,
                                   "isolated": "none", "mode": mode}}}


def test_summary_counts_alarms_per_hour_with_the_poisson_bound():
    results = [_result(0, "held", "jacobi", 1800.0, 0), _result(1, "chirp", "gauss-seidel", 1800.0, 2),
               _result(2, "held", "gauss-seidel", 3600.0, 0, mode="estop")]
    s = soak.summary(results, "cusum")
    assert s["hours"] == pytest.approx(2.0) and s["false_alarms"] == 2
    assert s["false_alarms_per_hour"] == pytest.approx(1.0)
    assert s["false_alarms_per_hour_ci95"] == pytest.approx(poisson_rate(2, 2.0))
    assert s["upper_bound_per_hour"] == pytest.approx(poisson_rate(2, 2.0)[1])
    assert s["unsafe"] == 1 and [c["index"] for c in s["stopped"]] == [2]
    assert [a["index"] for a in s["alarmed"]] == [1]
    assert s["per_condition"]["held"]["hours"] == pytest.approx(1.5)
    assert s["per_master"]["gauss-seidel"]["false_alarms"] == 2
    text = soak.report_text(s, {"run_length": 1800.0, "seed": 0, "command": "apvsea soak --hours 2 --out x"})
    assert "2 in 2 h" in text and "apvsea soak --hours 2" in text and "| 1 | chirp |" in text


def test_bad_hours_and_run_length_are_refused_by_name():
    with pytest.raises(ValueError, match="hours"):
        soak.soak_runs(math.inf, 0)
    with pytest.raises(ValueError, match="run length"):
        soak.soak_runs(1.0, 0, run_length=-3.0)


@pytest.mark.slow
def test_soak_command_reports_the_bound_and_resumes_to_the_same_summary(tmp_path, capsys, fmu_dir):
    from fmus.build import build_plant, build_supervisor
    build_plant(fmu_dir)
    build_supervisor(fmu_dir)
    args = ["soak", "--hours", "0.005", "--run-length", "9", "--seed", "3", "--fmus", str(fmu_dir)]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "a" / "soak.json").read_text())
    s = data["summary"]
    assert s["runs"] == 2 and s["hours"] == pytest.approx(18.0 / 3600.0)
    assert s["false_alarms"] == 0 and s["unsafe"] == 0
    assert s["upper_bound_per_hour"] == pytest.approx(poisson_rate(0, 18.0 / 3600.0)[1])
    assert "false alarms: 0 in" in out and (tmp_path / "a" / "report.md").is_file()
    assert data["meta"]["command"].startswith("apvsea soak --hours 0.005")
    # an interrupted soak (one run in its checkpoint) resumed gives the same summary
    journal = (tmp_path / "a" / "checkpoint.jsonl")
    assert not journal.exists()                             # finished: the checkpoint is gone
    b = tmp_path / "b"
    ck = campaign.Checkpoint(b, {"soak": True, "hours": 0.005, "seed": 3, "run_length": 9.0, "policy": "cusum",
                                 "fmus": str(fmu_dir.resolve())})
    first = campaign.run_one(soak.soak_runs(0.005, 3, 9.0)[0], str(fmu_dir), ("cusum",))
    ck.add(first)
    ck.close()
    assert main(args + ["--out", str(b), "--resume"]) == 0
    assert "resuming: 1 of 2 runs done" in capsys.readouterr().err
    assert json.loads((b / "soak.json").read_text())["summary"] == s
