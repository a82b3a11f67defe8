"""Fault campaigns: sampling, determinism across workers and Dask, metrics (issue 5)."""
import json
import math

import pytest

from apvsea import campaign

POLICIES = ("doubt", "cusum")


def test_sampling_is_seeded_and_covers_the_design():
    a, b = campaign.sample_runs(300, seed=3), campaign.sample_runs(300, seed=3)
    assert a == b
    assert campaign.sample_runs(5, seed=4)[0] != a[0]
    assert {s.component for s in a} == set(campaign.CHOICES)
    for s in a:
        assert (s.fault_time is None) == (s.component == "none")
        for p in campaign.MISMATCHED:
            from plant_model.parameters import defaults
            assert abs(s.plant[p] / defaults()[p] - 1) <= 0.10
        if s.component == "external_force":
            from rfdi_fmu.settings import BY_NAME
            assert abs(s.value) >= 2 * BY_NAME["tau_h_max"].default      # beyond the human bound
        assert s.human[0] <= 0.3 + 1e-12
    assert campaign.sample_runs(10, seed=3)[:10] == a[:10]               # run i depends on (seed, i) only


def _fake(component, t_f, detected, isolated, mode, false_alarms=0, duration=None):
    s = {"detected_at": detected, "isolated": isolated, "mode": mode, "false_alarms": false_alarms}
    return {"index": 0, "component": component, "fault_time": t_f,
            "duration": duration or (6.0 if t_f is None else t_f + 1.0), "policies": {"p": s}}


def test_metrics_count_what_they_say():
    results = [_fake("none", None, None, "none", "normal", false_alarms=1),
               _fake("cable", 2.0, 2.05, "cable", "estop"),
               _fake("cable", 3.0, 3.02, "timing_belt", "estop"),
               _fake("potentiometer", 2.0, None, "none", "normal")]
    m = campaign.metrics(results, ("p",))["p"]
    assert m["false_alarms_per_hour"] == pytest.approx(1 / ((6 + 2 + 3 + 2) / 3600))
    assert m["missed_detection_rate"] == pytest.approx(1 / 3)
    assert m["isolation_accuracy"] == pytest.approx(1 / 3)
    assert m["delay_median_s"] == pytest.approx(0.035)
    assert m["correct_ftc_rate"] == pytest.approx(3 / 4)
    assert m["confusion"]["cable"]["timing_belt"] == 1


@pytest.fixture(scope="module")
def fmus(fmu_dir, plant_fmu):
    from fmus.build import build_supervisor
    build_supervisor(fmu_dir)
    return fmu_dir


def test_same_results_for_one_or_two_workers_and_dask(fmus, tmp_path):
    specs = [s for s in campaign.sample_runs(40, seed=11) if s.component in ("cable", "none", "link_encoder")][:3]
    one = campaign.run_campaign(specs, fmus, POLICIES, workers=1)
    two = campaign.run_campaign(specs, fmus, POLICIES, workers=2)
    assert json.dumps(one) == json.dumps(two)
    from dask.distributed import LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        via_dask = campaign.run_campaign(specs[:2], fmus, POLICIES, dask_address=cluster.scheduler_address)
    assert json.dumps(via_dask) == json.dumps(one[:2])
    for r in one:
        for pol in POLICIES:
            s = r["policies"][pol]
            if r["component"] == "none":
                assert s["detected_at"] is None and s["false_alarms"] == 0
            else:
                assert s["isolated"] == r["component"]
                assert s["detected_at"] - r["fault_time"] < (0.2 if pol == "doubt" else 0.1)
    paths = campaign.write_report(one, campaign.metrics(one, POLICIES), tmp_path,
                                  {"runs": 3, "seed": 11, "mismatch": 0.1, "default_policy": "cusum"})
    m = json.loads((tmp_path / "metrics.json").read_text())
    for pol in POLICIES:
        assert {"false_alarms_per_hour", "missed_detection_rate", "isolation_accuracy", "delay_median_s",
                "delay_p95_s"} <= set(m[pol])
    assert all(p.exists() for p in paths)
    assert not math.isnan(m["cusum"]["delay_median_s"])


def test_fixed_plant_parameters_reach_every_run_and_are_checked():
    spikes = {"pot_spike_rate": 2.0, "pot_spike_amp": 1e-4}
    a = campaign.sample_runs(20, seed=3, plant=spikes)
    plain = campaign.sample_runs(20, seed=3)
    for s, p in zip(a, plain):
        assert s.plant == {**p.plant, **spikes}                   # the same runs, spikes added
    from plant_model.parameters import ParameterError
    with pytest.raises(ParameterError, match="pot_spike_amp"):
        campaign.sample_runs(2, seed=3, plant={"pot_spike_amp": -1.0})
    with pytest.raises(ParameterError, match="no_such"):
        campaign.sample_runs(2, seed=3, plant={"no_such": 1.0})


def test_potentiometer_spikes_reach_the_supervisor_through_the_fmus(fmus):
    """A fault-free run with 100 um spikes at 5 /s: the constant-threshold policy raises
    false alarms on them; without spikes the same run has none."""
    spikes = {"pot_spike_rate": 5.0, "pot_spike_amp": 1e-4}
    spec = next(s for s in campaign.sample_runs(40, seed=11, plant=spikes) if s.component == "none")
    quiet = next(s for s in campaign.sample_runs(40, seed=11) if s.index == spec.index)
    spiky = campaign.run_one(spec, str(fmus), ("constant",))["policies"]["constant"]
    calm = campaign.run_one(quiet, str(fmus), ("constant",))["policies"]["constant"]
    assert calm["false_alarms"] == 0 and calm["mode"] == "normal"
    assert spiky["false_alarms"] > 0
