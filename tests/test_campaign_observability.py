"""Could any detector have seen a missed fault (issue 12, item 5; apvsea.observability): the
two tests on constructed runs whose answer is known both ways, and the campaign's classes."""
import math

import numpy as np
import pytest

from apvsea import campaign
from apvsea import observability as ob
from plant_model.parameters import defaults, resolve
from rfdi_fmu.settings import BY_NAME

SUP = {k: v.default for k, v in BY_NAME.items()} | {f"delta_{p}": 0.10 for p in campaign.MISMATCHED}
P = resolve({})
T_F, STOP, DT = 2.0, 3.0, 1e-3


def _floor(v, q):
    return np.floor(v / q) * q


def _encoder_run(theta_o, x, frozen="link_encoder"):
    """A recorded run: true link angle ``theta_o(t)`` and compression ``x(t)`` [rad, m], the
    motor angle from the kinematics, the encoders reading the bottom of their count, the
    encoder ``frozen`` holding its count from ``T_F`` on."""
    t = np.arange(0.0, STOP + DT / 2, DT)
    th_o, xx = theta_o(t), x(t)
    th_m = (xx + P["alpha"] * th_o) / P["beta"]
    r_o = _floor(th_o, 2 * math.pi / P["enc_o_cpr"])
    r_m = _floor(th_m, 2 * math.pi / P["enc_m_cpr"])
    k = int(round(T_F / DT))
    r = r_o if frozen == "link_encoder" else r_m
    r[k:] = r[k]
    rec = np.zeros(len(t), dtype=[("time", float), ("plant.theta_m", float), ("plant.theta_o", float),
                                  ("plant.x_true", float), ("plant.theta_o_true", float)])
    rec["time"], rec["plant.theta_m"], rec["plant.theta_o"] = t, r_m, r_o
    rec["plant.x_true"], rec["plant.theta_o_true"] = xx, th_o
    return rec


def test_the_threshold_follows_the_false_alarm_target():
    assert ob.llr_threshold(1e-3, 0.01) == pytest.approx(math.log(3.6e8))
    assert ob.llr_threshold(1e-3, 1.0) < ob.llr_threshold(1e-3, 0.01)
    with pytest.raises(ValueError, match="positive"):
        ob.llr_threshold(0.0)


def test_potentiometer_error_moments():
    lsb = 2 * P["pot_range"] / 2 ** P["pot_bits"]
    var, bias = ob.pot_error_moments(lsb, P["pot_noise"])
    # dithered by 0.41 LSB of noise: variance about sigma^2 + LSB^2/12, the mean nearly unbiased
    assert P["pot_noise"] ** 2 < var < P["pot_noise"] ** 2 + lsb ** 2 / 6
    assert bias < 0.05 * lsb
    assert ob.pot_error_moments(lsb, 0.0) == (0.0, lsb / 2)
    assert ob.pot_error_moments(lsb, 2 * lsb)[1] < 1e-6 * lsb       # large noise: no bias left


def test_a_frozen_link_encoder_on_a_moving_link_is_observable():
    """The link moves 20 mrad/s (52 counts/s) after the freeze: the other two sensors see it."""
    rec = _encoder_run(lambda t: 0.5 + 0.02 * np.maximum(t - T_F, 0.0), lambda t: 1e-3 + 0 * t)
    o = ob.encoder_observability(rec, "link_encoder", T_F, P, SUP)
    assert o["observable"] and o["llr"] > 100 * o["threshold"]
    assert 0.0 < o["crossed_s"] < 0.1
    assert campaign.miss_class({"latent": False, "observability": o}) == "missed"


def test_a_frozen_link_encoder_within_its_count_is_unobservable():
    """The held link creeps 0.4 count after the freeze, within the count it reads: a healthy
    encoder would read the same; likewise a frozen motor encoder while the motor creeps less
    than the link count's reach through the relation."""
    q_o = 2 * math.pi / P["enc_o_cpr"]
    start = (math.floor(0.5 / q_o) + 0.3) * q_o
    rec = _encoder_run(lambda t: start + 0.4 * q_o * np.clip(t - T_F, 0.0, 1.0), lambda t: 1e-3 + 0 * t)
    o = ob.encoder_observability(rec, "link_encoder", T_F, P, SUP)
    assert not o["observable"] and o["llr"] == 0.0 and o["crossed_s"] is None
    assert campaign.miss_class({"latent": False, "observability": o}) == "unobservable"
    q_m = 2 * math.pi / P["enc_m_cpr"]
    rec = _encoder_run(lambda t: start + 0 * t,
                       lambda t: 1e-3 + 10 * q_m * P["beta"] * np.clip(t - T_F, 0.0, 1.0), "motor_encoder")
    assert not ob.encoder_observability(rec, "motor_encoder", T_F, P, SUP)["observable"]
    # the same motor creeping 100 counts (3.4 link counts through the relation) is seen
    rec = _encoder_run(lambda t: start + 0 * t,
                       lambda t: 1e-3 + 100 * q_m * P["beta"] * np.clip(t - T_F, 0.0, 1.0), "motor_encoder")
    assert ob.encoder_observability(rec, "motor_encoder", T_F, P, SUP)["observable"]


def _force_run(tau, angle=0.8, mismatch=None):
    """A link held at ``angle`` [rad] while a step torque ``tau`` [N m] acts from ``T_F``: the
    spring carries gravity and the torque (true parameters ``mismatch`` over the nominal)."""
    truth = dict(P, **(mismatch or {}))
    t = np.arange(0.0, STOP + DT / 2, DT)
    ext = np.where(t >= T_F - 1e-9, tau, 0.0)
    x = (truth["W"] * truth["l_c"] * math.sin(angle) - ext) / (truth["alpha"] * truth["k"])
    rec = np.zeros(len(t), dtype=[("time", float), ("plant.theta_o_true", float), ("plant.omega_o_true", float),
                                  ("plant.x_true", float), ("plant.tau_h", float), ("plant.tau_ext", float)])
    rec["time"], rec["plant.theta_o_true"], rec["plant.x_true"], rec["plant.tau_ext"] = t, angle, x, ext
    return rec, truth


def test_an_external_torque_far_beyond_the_envelope_is_observable():
    mis = {"k": P["k"] * 1.05, "W": P["W"] * 0.97}
    rec, truth = _force_run(2.0, mismatch=mis)
    o = ob.force_observability(rec, 2.0, truth, P, SUP)
    assert o["observable"] and o["needed"] > 2 * o["bound"] and o["envelope"] < 1.0
    assert o["dropped"] <= 2
    assert campaign.miss_class({"latent": False, "observability": o}) == "missed"


def test_a_torque_step_a_hand_and_the_mismatch_explain_is_within_the_envelope():
    """0.4 N m is beyond tau_h_max = 0.3 N m, but a hand going from about -0.2 to +0.2 N m with
    the parameters in their tolerances reproduces the run: no robust detector can tell."""
    mis = {"k": P["k"] * 1.05, "W": P["W"] * 0.97}
    rec, truth = _force_run(0.4, mismatch=mis)
    o = ob.force_observability(rec, 0.4, truth, P, SUP)
    assert not o["observable"] and o["needed"] <= o["bound"] and o["envelope"] >= 0.4
    # about half the step (the hand at -s before, +s after); k's tolerance could take up at most
    # 2 delta_k of it, and W's (true W 3 % low, told +-10 %) limits how far the hand can start low
    assert (0.4 - 2 * 0.10 * 0.4) / 2 < o["needed"] < 0.4 / 2 * 1.1
    assert campaign.miss_class({"latent": False, "observability": o}) == "unobservable"
    # without the hand's bound the same step is seen
    o = ob.force_observability(rec, 0.4, truth, P, dict(SUP, tau_h_max=0.05))
    assert o["observable"]


def _fake(component, kind):
    trace = {"counts": {"theta_o": 3.0}, "first_s": 0.1, "latent": kind == "latent", "band": {"r2": 0.5}}
    if kind != "latent":
        trace["observability"] = {"llr": 5.0 if kind == "unobservable" else 500.0, "threshold": 19.7,
                                  "observable": kind == "missed", "crossed_s": 0.2 if kind == "missed" else None,
                                  "excess_m": 1e-5, "sigma_m": 2.6e-6}
    s = {"detected_at": None, "isolated": "none", "mode": "normal", "false_alarms": 0, "trace": trace}
    return {"index": 0, "component": component, "fault_time": 2.0, "value": 1, "condition": "held",
            "master": "jacobi", "duration": 3.0, "policies": {"p": s}}


def test_the_campaign_counts_unobservable_misses_apart():
    from apvsea.confidence import clopper_pearson
    results = [_fake("link_encoder", "latent"), _fake("link_encoder", "unobservable"),
               _fake("link_encoder", "unobservable"), _fake("link_encoder", "missed")]
    m = campaign.metrics(results, ("p",))["p"]
    assert (m["missed"], m["latent_misses"], m["unobservable_misses"], m["missed_observable"]) == (4, 1, 2, 1)
    assert m["unobservable_miss_rate"] == 0.5 and m["unobservable_miss_rate_ci95"] == pytest.approx(
        clopper_pearson(2, 4))
    assert m["missed_observable_rate_ci95"] == pytest.approx(clopper_pearson(1, 4))
    assert m["per_condition"]["held"]["unobservable_misses"] == 2
    assert m["per_component"]["link_encoder"]["unobservable_misses"] == 2
    assert [len(m["cases"][k]) for k in ("latent", "unobservable", "missed")] == [1, 2, 1]
    assert m["cases"]["unobservable"][0]["reason"].startswith("unobservable: trace from +100 ms")
    assert "no detector can tell it from a healthy encoder" in m["cases"]["unobservable"][0]["reason"]
    assert "observable: through the other two sensors" in m["cases"]["missed"][0]["reason"]
    assert "| held | 4 | 4 | 0 |" in campaign.condition_table(m)
    assert "4 (1, 2)" in campaign.condition_table(m)
    text = campaign.cases_text(m)
    assert "### Unobservable misses (a physical trace no detector can tell from admissible behaviour): 2" in text


def test_no_likelihood_without_the_noise_model_it_assumes():
    rec = _encoder_run(lambda t: 0.5 + 0.02 * np.maximum(t - T_F, 0.0), lambda t: 1e-3 + 0 * t)
    with pytest.raises(ValueError, match="pot_noise = 0"):
        ob.encoder_observability(rec, "link_encoder", T_F, dict(P, pot_noise=0.0), SUP)
    with pytest.raises(ValueError, match="not an encoder"):
        ob.encoder_observability(rec, "potentiometer", T_F, P, SUP)
    # the campaign then leaves the miss unclassified (a supervisor miss), it does not fail
    assert campaign.observability(rec, "link_encoder", T_F, 1, dict(P, pot_noise=0.0)) is None
    spikes = dict(P, pot_spike_rate=2.0, pot_spike_amp=1e-4)
    assert campaign.observability(rec, "link_encoder", T_F, 1, spikes) is None
    assert campaign.observability(rec, "cable", T_F, 1, P) is None
    assert campaign.observability(rec, "link_encoder", T_F, 1, P)["observable"]
