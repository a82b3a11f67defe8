"""Fault campaigns: sampling, determinism across workers and Dask, metrics (issue 5)."""
import json
import math
from dataclasses import replace

import pytest

from apvsea import campaign
from apvsea.confidence import clopper_pearson, poisson_rate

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
        if s.condition == "sine_internal":
            assert s.human[0] <= 0.3 + 1e-12
    assert campaign.sample_runs(10, seed=3)[:10] == a[:10]               # run i depends on (seed, i) only


def test_every_condition_and_master_is_sampled_within_its_bounds():
    from apvsea.run import profile
    from plant_model.parameters import defaults
    from rfdi_fmu.settings import BY_NAME
    specs = campaign.sample_runs(300, seed=8)
    assert {s.condition for s in specs} == set(campaign.CONDITIONS)
    assert {s.master for s in specs} == set(campaign.MASTERS)
    tau_h_max, i_o = BY_NAME["tau_h_max"].default, defaults()["I_o"]
    t = [0.001 * k for k in range(6000)]
    for s in specs:
        assert "torque_delay" not in s.supervisor          # the supervisor detects the master's delay
        if s.condition == "sine_internal":
            assert s.supervisor["ref_internal"] == 1 and not s.reference
            continue
        assert s.supervisor["ref_internal"] == 0
        reference = profile(s.reference)          # a pure function of time: made once per run
        ref = [reference(x) for x in t]
        assert s.plant["theta_o_start"] == ref[0]                 # the link starts on its reference
        assert max(map(abs, ref)) <= campaign.HELD_RANGE + 1e-12
        if s.condition in ("held", "human"):
            assert len(set(ref)) == 1
        if s.condition in ("sine_fast", "chirp"):
            f = s.reference[3] if s.condition == "sine_fast" else s.reference[4]
            assert i_o * s.reference[2] * (2 * math.pi * f) ** 2 <= campaign.PEAK_INERTIAL + 1e-9
        if s.condition == "steps":
            assert len(set(ref)) > 2
        if s.condition == "human":
            human = profile(s.human)
            hand = [abs(human(x)) for x in t]
            assert 0.5 * 0.5 * tau_h_max < max(hand) <= 0.95 * tau_h_max + 1e-12   # beyond noise, within the bound
        else:
            assert not s.human
    only = campaign.sample_runs(30, seed=8, conditions=("held",), masters=("jacobi",))
    assert {(s.condition, s.master) for s in only} == {("held", "jacobi")}
    with pytest.raises(ValueError, match="spiral"):
        campaign.sample_runs(3, seed=8, conditions=("spiral",))


@pytest.mark.parametrize("k, n, low, high", [(0, 10, 0.0, 0.3085), (5, 10, 0.1871, 0.8129),
                                             (10, 10, 0.6915, 1.0), (1, 100, 0.000253, 0.05446)])
def test_clopper_pearson_against_textbook_values(k, n, low, high):
    from apvsea.confidence import clopper_pearson
    lo, hi = clopper_pearson(k, n)
    assert lo == pytest.approx(low, abs=1e-4, rel=1e-3) and hi == pytest.approx(high, abs=1e-4, rel=1e-3)


@pytest.mark.parametrize("k, low, high", [(0, 0.0, 3.689), (1, 0.02532, 5.5716), (10, 4.7954, 18.3904)])
def test_poisson_interval_against_textbook_values(k, low, high):
    """Garwood's exact interval (e.g. Ulm 1990, table 1), per unit and per 2 h of exposure."""
    from apvsea.confidence import poisson_rate
    lo, hi = poisson_rate(k, 1.0)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, rel=1e-4)
    assert poisson_rate(k, 2.0) == pytest.approx([low / 2, high / 2], abs=1e-4, rel=1e-4)
    assert all(map(math.isnan, poisson_rate(k, 0.0)))


def _fake(component, t_f, detected, isolated, mode, false_alarms=0, duration=None, condition="sine_internal",
          latent=None):
    s = {"detected_at": detected, "isolated": isolated, "mode": mode, "false_alarms": false_alarms}
    if latent is not None:
        s["trace"] = {"counts": {"theta_o": 0.5 if latent else 7.0}, "first_s": None if latent else 0.2,
                      "latent": latent, "band": {"r1": 0.5, "r2": 0.8}}
    return {"index": 0, "component": component, "fault_time": t_f, "value": 1, "condition": condition,
            "master": "gauss-seidel", "duration": duration or (6.0 if t_f is None else t_f + 1.0),
            "policies": {"p": s}}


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
    assert m["isolation_accuracy_detected"] == pytest.approx(1 / 2)
    assert m["isolation_accuracy_detected_ci95"] == pytest.approx(clopper_pearson(1, 2))
    assert m["false_alarms_per_hour_ci95"] == pytest.approx(poisson_rate(1, (6 + 2 + 3 + 2) / 3600))
    for key in [k for k in m if k.endswith("_rate") or k.startswith("isolation_accuracy") and not k.endswith("ci95")]:
        assert len(m[key + "_ci95"]) == 2 and m[key + "_ci95"][0] <= m[key] <= m[key + "_ci95"][1]


def test_metrics_per_condition_unsafe_and_latent_apart():
    from apvsea.confidence import clopper_pearson
    results = [_fake("none", None, 2.0, "cable", "estop", false_alarms=1, condition="held"),
               _fake("timing_belt", 2.0, 2.01, "motor_encoder", "zgc", condition="held"),
               _fake("link_encoder", 2.0, None, "none", "normal", condition="held", latent=True),
               _fake("cable", 2.0, None, "none", "normal", condition="steps", latent=False),
               _fake("cable", 2.0, 2.03, "cable", "estop", condition="steps")]
    m = campaign.metrics(results, ("p",))["p"]
    assert m["unsafe"] == 2 and m["unsafe_rate_ci95"] == pytest.approx(clopper_pearson(2, 5))
    assert [c["reason"].split(",")[0] for c in m["cases"]["unsafe"]] == [
        "fault-free run stopped (isolated cable)", "timing_belt needs the stop"]
    assert m["missed"] == 2 and m["latent_misses"] == 1
    assert m["cases"]["latent"][0]["component"] == "link_encoder"
    assert m["cases"]["latent"][0]["reason"].startswith("latent")
    assert m["cases"]["missed"][0]["reason"].startswith("trace from +200 ms")
    assert "within the residual bands (largest |r|/thr: r2 0.80)" in m["cases"]["missed"][0]["reason"]
    assert [c["index"] for c in m["cases"]["wrong_isolation"]] == [0]
    held, steps = m["per_condition"]["held"], m["per_condition"]["steps"]
    assert list(m["per_condition"]) == ["held", "steps"]
    assert (held["runs"], held["faulty"], held["unsafe"], held["latent_misses"]) == (3, 2, 2, 1)
    assert (steps["missed"], steps["latent_misses"], steps["isolation_accuracy_detected"]) == (1, 0, 1.0)
    assert "| held | 3 | 2 | 2 |" in campaign.condition_table(m)


@pytest.fixture(scope="module")
def fmus(fmu_dir, plant_fmu):
    from fmus.build import build_supervisor
    build_supervisor(fmu_dir)
    return fmu_dir


def test_same_results_for_one_or_two_workers_and_dask(fmus, tmp_path):
    every = campaign.sample_runs(40, seed=11)
    specs = [every[i] for i in (9, 5, 28)]           # cable, steps, Jacobi; none, human; motor encoder, steps, GS
    assert [(s.component, s.condition, s.master) for s in specs] == [
        ("cable", "steps", "jacobi"), ("none", "human", "jacobi"), ("motor_encoder", "steps", "gauss-seidel")]
    one = campaign.run_campaign(specs, fmus, POLICIES, workers=1)
    two = campaign.run_campaign(specs, fmus, POLICIES, workers=2)
    assert json.dumps(one) == json.dumps(two)
    assert json.dumps(campaign.metrics(one, POLICIES)) == json.dumps(campaign.metrics(two, POLICIES))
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


def test_a_latent_miss_is_traced_through_the_fmus(fmus):
    """A frozen link encoder on a link held still reads the truth: not detected, and counted
    as latent (its reading never leaves one count of the true angle, and through the other
    two sensors nothing tells it from a healthy encoder).  Run 952 of seed 1 (with the plants'
    shared noise stream; run 345 was one before it, and is now an observable miss: the creep
    of a held link depends on the readings the controller saw)."""
    spec = campaign.sample_runs(953, seed=1)[952]
    assert (spec.component, spec.value, spec.condition) == ("link_encoder", 1, "held")
    s = campaign.run_one(spec, str(fmus), ("cusum",))["policies"]["cusum"]
    assert s["detected_at"] is None and s["mode"] == "normal"
    assert s["trace"]["latent"] and s["trace"]["counts"]["theta_o"] <= 1.0
    assert max(s["trace"]["band"].values()) < 1.0
    o = s["trace"]["observability"]
    assert not o["observable"] and o["llr"] < o["threshold"]
    assert campaign.miss_class(s["trace"]) == "latent"


def test_a_frozen_reading_within_a_count_but_off_its_count_is_a_miss(fmus):
    """The resolution rule alone would call this one latent (the frozen reading stays within
    0.9 count of the true angle), but the true angle falls below the count the reading
    stands for, which no healthy encoder gives, and the potentiometer path sees it: a miss an
    ideal detector could see (issue 12: physics over the resolution rule).  The change test's
    long comparisons (rfdi_fmu.change_test, since 2026-12-16) catch it: with them it is
    detected and isolated right; the miss, and its class, is the supervisor's without the
    change test."""
    spec = campaign.sample_runs(1, seed=5)[0]
    assert (spec.component, spec.value, spec.condition) == ("link_encoder", 1, "held")
    caught = campaign.run_one(spec, str(fmus), ("cusum",))["policies"]["cusum"]
    assert caught["detected_at"] is not None and caught["detected_at"] > spec.fault_time
    assert caught["isolated"] == "link_encoder" and caught["mode"] == "zgc"
    r = campaign.run_one(replace(spec, supervisor=dict(spec.supervisor, change_test=0)), str(fmus), ("cusum",))
    s = r["policies"]["cusum"]
    assert s["detected_at"] is None
    assert s["trace"]["latent"] and s["trace"]["counts"]["theta_o"] <= 1.0
    o = s["trace"]["observability"]
    assert o["observable"] and o["llr"] > 10 * o["threshold"] and o["crossed_s"] < 0.5
    assert campaign.miss_class(s["trace"]) == "missed"
    m = campaign.metrics([r], ("cusum",))["cusum"]
    assert (m["missed"], m["latent_misses"], m["unobservable_misses"], m["missed_observable"]) == (1, 0, 0, 1)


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


def test_reused_instances_give_the_runs_of_fresh_ones(fmus):
    """A process keeps its FMU instances from run to run (fmi2Reset, no new extraction,
    apvsea.run.reused_execution): every recorded signal of each run bit-equal to the same
    run on fresh instances, whatever ran before on the reused ones."""
    from apvsea import run as run_mod
    every = campaign.sample_runs(40, seed=11)
    specs = [every[i] for i in (9, 5, 28, 9)]        # cable/Jacobi, none/human, motor encoder/GS, cable again
    run_mod.close_reused()
    for spec in specs:
        sc = spec.scenario()
        sup = dict(spec.supervisor, policy=3)
        reused = run_mod.run(sc, fmus, supervisor=sup, truth=spec.plant, progress=False, reuse=True)
        fresh = run_mod.run(sc, fmus, supervisor=sup, truth=spec.plant, progress=False)
        assert reused.dtype == fresh.dtype and len(reused) == len(fresh)
        for name in fresh.dtype.names:
            assert (reused[name] == fresh[name]).all(), (spec.index, name)
    assert len(run_mod._reused) == 2                 # one execution per master, reused
    run_mod.close_reused()


def test_one_worker_watches_the_interrupt_flag_between_and_during_runs(monkeypatch, tmp_path):
    """With one worker a SIGINT must only set the flag throughout (raised as KeyboardInterrupt
    it could land inside a pythonfmu FMU's own Python during a run's set-up and come back as
    that FMU's error): the runs execute watched, and a flag set between runs stops the
    campaign before the next one (Interrupted, the completed runs kept)."""
    from cosim import Interrupted, clear_interrupt, interrupt_watched, request_interrupt
    seen = []

    def fake_run_one(spec, fmu_dir, policies, compiled=False, reuse=True):
        seen.append(interrupt_watched())
        if spec.index == 1:
            request_interrupt()
        return {"index": spec.index}
    monkeypatch.setattr(campaign, "run_one", fake_run_one)
    specs = campaign.sample_runs(4, seed=0)
    try:
        with pytest.raises(Interrupted):
            campaign.run_campaign(specs, tmp_path, ("cusum",), workers=1)
    finally:
        clear_interrupt()
    assert seen == [True, True]
