"""Acceptance: the paper's fault scenarios through our master on the two FMUs (issue 4)."""
import json

import numpy as np
import pytest

from apvsea import run as run_scenario
from common.names import STRATEGY
from apvsea.scenarios import PAPER_SCENARIOS, all_scenarios
from apvsea.regression import REFERENCE_DIR, compare, read_reference
from common.names import ESTOP, NORMAL, ZGC
from plant_model.faults import COMPONENTS
from plant_model.parameters import defaults
from rfdi_fmu.settings import BY_NAME as SUPERVISOR

BY_NAME = {s.name: s for s in PAPER_SCENARIOS}
ALL = {s.name: s for s in all_scenarios()}


@pytest.fixture(scope="session")
def runs(pair_runs):
    """Every scenario through our master on the pythonfmu pair (tests/conftest.py: pair_runs)."""
    return pair_runs(list(ALL))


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


@pytest.mark.parametrize("name", list(ALL))
def test_safe_after_every_switch(runs, name):
    """Issue 15: after the switch (and in every run) the link stays inside its end stops, a
    ZGC link does not whirl (it rests, or moves below omega_safe, at the end), the emergency
    stop engages the brake from the step after the switch and only it does; a broken cable's
    stop holds the link within 0.05 rad, a broken belt 02's cannot (the link falls)."""
    r, sc = runs[name], ALL[name]
    th, w, mode, brake = (r[f] for f in ("plant.theta_o_true", "plant.omega_o_true", "supervisor.mode",
                                         "plant.brake"))
    assert np.abs(th).max() <= defaults()["theta_stop"] + 0.05
    switched = np.flatnonzero(mode != NORMAL)
    if not len(switched):
        assert (brake == 0).all()
        return
    k = switched[0]
    last = r["time"] > r["time"][-1] - 0.5
    if mode[-1] == ESTOP:
        assert (brake[k + 1:] == 1).all() and (brake[:k] == 0).all()
    else:
        assert mode[-1] == ZGC and (brake == 0).all()
        assert np.abs(w[last]).max() < SUPERVISOR["omega_safe"].default
    if sc.component == "cable":
        assert np.abs(th[k:] - th[k]).max() <= 0.05
    if sc.component == "timing_belt":
        assert np.abs(th[k:] - th[k]).max() > 0.2          # falls: the brake holds motor 01 only


def test_fig15_holds_the_released_link(runs, tmp_path):
    sc = ALL["fig15"]
    summary, paths = run_scenario.write(runs["fig15"], sc, tmp_path)
    assert summary["released_at"] == sc.released_at and summary["false_alarms"] == 0
    assert abs(summary["hold_drift_rad"]) <= 0.02, summary
    assert summary["mode"] == "normal" and (tmp_path / "zgc.png").exists()


@pytest.mark.parametrize("name", list(BY_NAME))
def test_regression_against_reference(runs, name):
    ref = REFERENCE_DIR / f"{name}.csv"
    if not ref.exists():
        pytest.fail(f"no reference {ref}: run `python -m apvsea.regression --regenerate`")
    assert compare(runs[name], read_reference(ref)) == []
