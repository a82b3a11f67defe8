"""Acceptance: the paper's fault scenarios through our master on the two FMUs (issue 4)."""
import json

import numpy as np
import pytest

from apvsea import run as run_scenario
from common.names import STRATEGY
from apvsea.scenarios import PAPER_SCENARIOS
from apvsea.regression import REFERENCE_DIR, compare, read_reference
from plant_model.faults import COMPONENTS

BY_NAME = {s.name: s for s in PAPER_SCENARIOS}


@pytest.fixture(scope="session")
def system_fmus(fmu_dir, plant_fmu):
    from fmus.build import build_supervisor
    build_supervisor(fmu_dir)
    return fmu_dir


@pytest.fixture(scope="session")
def runs(system_fmus):
    return {s.name: run_scenario.run(s, system_fmus, progress=False) for s in PAPER_SCENARIOS}


def test_nominal_run_raises_no_alarm(runs):
    s = run_scenario.summarize(runs["nominal"], BY_NAME["nominal"])
    assert s["false_alarms"] == 0 and s["detected_at"] is None
    assert s["mode"] == "normal" and s["isolated"] == "none"
    r = runs["nominal"]
    err = r["plant.theta_o_true"] - r["supervisor.theta_ref_used"]
    assert np.abs(err[r["time"] > 1.0]).max() < 0.1        # the link really tracks the sine


@pytest.mark.parametrize("component", COMPONENTS)
def test_fault_detected_isolated_and_handled(runs, component):
    sc = BY_NAME[component]
    s = run_scenario.summarize(runs[sc.name], sc)
    assert s["false_alarms"] == 0, s
    assert s["detected_at"] is not None and sc.fault_time < s["detected_at"] <= sc.fault_time + 0.2, s
    assert s["isolated"] == component, s
    assert s["mode"] == STRATEGY[component], s
    assert s["mode_switch_at"] is not None and s["mode_switch_at"] <= sc.fault_time + 0.2, s


def test_outputs_written(runs, tmp_path):
    summary, paths = run_scenario.write(runs["cable"], BY_NAME["cable"], tmp_path)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    assert set(summary) == {"scenario", "fault", "fault_time", "detected_at", "isolated", "mode",
                            "mode_switch_at", "false_alarms"}
    assert all(p.exists() and p.stat().st_size > 0 for p in paths)


@pytest.mark.parametrize("name", list(BY_NAME))
def test_regression_against_reference(runs, name):
    ref = REFERENCE_DIR / f"{name}.csv"
    if not ref.exists():
        pytest.fail(f"no reference {ref}: run `python -m apvsea.regression --regenerate`")
    assert compare(runs[name], read_reference(ref)) == []
