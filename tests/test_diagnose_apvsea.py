"""Hidden-effect tests of ``diagnose --model apvsea``: synthesise, diagnose blind, check the cause.

Each log is a 6 s closed-loop run at 1 kHz of the APVSEA plant (:class:`plant_model.plant.APVSEAPlant`,
encoders floor-quantised, 12-bit potentiometer with noise) under the RFDI supervisor tracking
its internal sine (amplitude and frequency drawn from the seed), with nominal parameters drawn
+-10 % around the defaults and a rig file whose nominal parameters are off by 2-5 %.  The
diagnosis runs through the CLI without the FMU confirmation (``--no-fmu``) except for the
screw-friction case, whose report the FMU test reads.  The diagnoses run once per module, two
at a time in worker processes (:func:`runs`), and the tests check their reports.  One case
adds a broadband torque (a random-phase multisine up to 0.3 fs) to the supervisor's command
and is judged on a validation log of another seed and amplitude.
"""
from __future__ import annotations

import json
import math
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pytest

from plant_model.parameters import defaults, resolve
from discrepancy.cli import main
from discrepancy.data import write_log
from discrepancy.synthetic import apvsea_closed_loop_log, multisine
from tests.test_diagnose_axis import _rows, _write

DT = 1e-3
DURATION = 6.0
NOMINAL = ("J_m", "b_m", "k", "b", "I_o", "b_o", "W")
COLUMNS = ("time", "tau_m", "theta_m", "theta_o", "x", "theta_ref")


def _setup(seed: int):
    rng = np.random.default_rng(seed)
    d = defaults()
    truth = {k: d[k] * (1.0 + rng.uniform(-0.1, 0.1)) for k in NOMINAL}
    rig = {k: v * (1.0 + rng.choice([-1, 1]) * rng.uniform(0.02, 0.05)) for k, v in truth.items()}
    ref = {"ref_amplitude": rng.uniform(0.45, 0.7), "ref_frequency": rng.uniform(0.3, 0.5)}
    return rng, truth, rig, ref


#: Effects whose size :func:`_hidden` takes from a pilot run without them.
PILOTED = {"k3", "tau_max"}


def _hidden(effect: str, rng: np.random.Generator, pilot: dict) -> dict:
    """Random parameters of ``effect``, sized from a pilot run without it."""
    if effect == "tau_c_link":
        return {"tau_c_link": rng.uniform(0.08, 0.2)}
    if effect == "F_c_screw":
        return {"F_c_screw": rng.uniform(10.0, 25.0)}
    if effect == "k3":
        xmax = float(np.max(np.abs(pilot["x"])))
        return {"k3": rng.uniform(0.15, 0.4) * defaults()["k"] / xmax ** 2}
    if effect == "backlash":
        return {"backlash": rng.uniform(0.004, 0.008)}
    if effect == "pot_delay":
        return {"pot_delay": rng.uniform(0.002, 0.006)}
    if effect == "tau_max":
        train = np.abs(pilot["tau_m"][:int(0.7 * len(pilot["tau_m"]))])
        return {"tau_max": float(np.quantile(train, rng.uniform(0.9, 0.96)))}
    raise AssertionError(effect)


def _diagnose(tmp_path: Path, seed: int, effect: str | tuple | None = None, human=None, fmu: bool = False):
    """Write a synthetic log and rig (``effect``: a hidden parameter of :func:`_hidden`, or
    several), run the CLI blind; return (report, hidden effect params)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    rng, truth, rig, ref = _setup(seed)
    hidden = {}
    if effect:
        effects = (effect,) if isinstance(effect, str) else effect
        # only the stiffening and the saturation are sized from a pilot run (the rest: no pilot)
        pilot = apvsea_closed_loop_log(truth, rig, DURATION, DT, seed, **ref) if set(effects) & PILOTED else {}
        for e in effects:
            hidden.update(_hidden(e, rng, pilot))
    log = apvsea_closed_loop_log({**truth, **hidden}, rig, DURATION, DT, seed, human=human, **ref)
    write_log(tmp_path / "log.csv", {k: log[k] for k in COLUMNS})
    (tmp_path / "rig.json").write_text(json.dumps(rig))
    rc = main(["diagnose", str(tmp_path / "log.csv"), "--model", "apvsea", "--params", str(tmp_path / "rig.json"),
               "--out", str(tmp_path / "out")] + ([] if fmu else ["--no-fmu"]))
    assert rc == 0
    return json.loads((tmp_path / "out" / "report.json").read_text()), hidden


#: Broadband case: seed, multisine torque rms [N m] of the training and validation logs.
BROADBAND = (30, 0.05, 0.03)


def _diagnose_broadband(tmp_path: Path):
    """Training and validation logs of the supervisor's loop with a multisine torque dither up
    to 0.3 fs (seeds ``s`` and ``s + 100``, two amplitudes) and a hidden link friction; the CLI
    blind with ``--validation``.  Returns (report, hidden params)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    seed, rms_train, rms_val = BROADBAND
    rng, truth, rig, ref = _setup(seed)
    hidden = _hidden("tau_c_link", rng, {})
    for name, s, rms in (("train", seed, rms_train), ("val", seed + 100, rms_val)):
        log = apvsea_closed_loop_log({**truth, **hidden}, rig, DURATION, DT, s,
                                     dither=multisine(DURATION, DT, s, rms), **ref)
        write_log(tmp_path / f"{name}.csv", {k: log[k] for k in COLUMNS})
    (tmp_path / "rig.json").write_text(json.dumps(rig))
    rc = main(["diagnose", str(tmp_path / "train.csv"), "--validation", str(tmp_path / "val.csv"), "--model", "apvsea",
               "--params", str(tmp_path / "rig.json"), "--out", str(tmp_path / "out"), "--no-fmu"])
    assert rc == 0
    return json.loads((tmp_path / "out" / "report.json").read_text()), hidden


CASES = {  # hidden parameter -> (effect, location)
    "tau_c_link": ("coulomb_friction", "output-link joint"),
    "F_c_screw": ("coulomb_friction", "ball-screw nut"),
    "k3": ("cubic_stiffness", "series spring"),
    "backlash": ("backlash", "timing belt 02"),
    "pot_delay": ("sensor_delay", "potentiometer"),
    "tau_max": ("torque_saturation", "motor 01"),
}
SEEDS = {name: 20 + i for i, name in enumerate(CASES)}
#: Two effects hidden together: seed, hidden parameters, and where each must be named.
TWO = {"friction_and_delay": (26, ("tau_c_link", "pot_delay"), {"tau_c_link": CASES["tau_c_link"],
                                                                 "pot_delay": CASES["pot_delay"]}),
       "stiffening_and_backlash": (27, ("k3", "backlash"), {"k3": CASES["k3"], "backlash": CASES["backlash"]})}


def ripple(t: float, theta_o: float, omega_o: float) -> float:
    """A position-periodic torque ripple on the link [N m] (period 0.25 rad): outside the library."""
    return 0.08 * math.sin(2.0 * math.pi * theta_o / 0.25)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every diagnosis of this module, keyed by case, computed two at a time (longest first)."""
    base = tmp_path_factory.mktemp("apvsea")
    jobs = {"backlash": (SEEDS["backlash"], "backlash"), "F_c_screw": (SEEDS["F_c_screw"], "F_c_screw", None, True),
            "ripple": (7, None, ripple), "none_a": (3,), "none_b": (3,),
            **{name: (seed, hidden) for name, (seed, hidden, _) in TWO.items()}}
    jobs.update({n: (SEEDS[n], n) for n in CASES if n not in jobs})
    with ProcessPoolExecutor(max_workers=2, mp_context=get_context("fork")) as pool:
        futures = {k: pool.submit(_diagnose, base / k, *args) for k, args in jobs.items()}
        futures["broadband"] = pool.submit(_diagnose_broadband, base / "broadband")
        out = {k: (*f.result(), base / k) for k, f in futures.items()}
    return out


@pytest.mark.parametrize("name", CASES)
def test_hidden_effect_is_named_with_a_gain(runs, name):
    report, hidden, path = runs[name]
    effect, location = CASES[name]
    assert report["model"] == "apvsea"
    assert report["verdict"] == "explained", report["candidates"]
    cause = report["causes"][0]
    assert (cause["effect"], cause["location"]) == (effect, location)
    assert cause["params"][name] == pytest.approx(hidden[name], rel=0.2)
    assert report["gain"]["rmse_reduction_pct"] > 10.0
    assert report["extended"]["rmse_weighted"] < report["baseline"]["rmse_weighted"]
    for key in ("model", "verdict", "baseline", "causes", "extended", "gain", "band"):
        assert key in report
    assert set(report["baseline"]["rmse"]) == {"theta_m", "theta_o", "x"}
    ext = json.loads((path / "out" / report["extended"]["params_file"]).read_text())
    resolve(ext)                                   # a parameter file `apvsea simulate --params` takes
    assert ext[name] == pytest.approx(report["extended"]["effects"][f"{effect} @ {location}"][name])
    for png in ("replay.png", "residual_vs_state.png", "spectrum.png", "candidates.png"):
        assert (path / "out" / png).stat().st_size > 1000
    assert "verdict **explained**" in (path / "out" / "report.md").read_text()


def test_backlash_is_named_alone_and_its_width_is_close(runs):
    """The play is a per-window unknown; with the belt contact resolved in time (the plant's
    sub-step rule) the fitted width lands within a few per cent and nothing else is taken."""
    report, hidden, _ = runs["backlash"]
    assert [(c["effect"], c["location"]) for c in report["causes"]] == [("backlash", "timing belt 02")]
    assert report["partial_causes"] == []
    assert report["causes"][0]["params"]["backlash"] == pytest.approx(hidden["backlash"], rel=0.05)
    assert report["extended"]["rmse_train_weighted"] < 1.5                 # down to the noise floor


@pytest.mark.parametrize("name", TWO)
def test_two_hidden_effects_are_both_named(runs, name):
    """Two effects hidden together.  Link friction + potentiometer delay: the friction
    dominates (the nominal model is 32x the noise, 3.2x with the friction alone); the delay,
    a small share of the original residual, is still taken because it brings the model down
    to the noise floor.  Cubic stiffening + backlash: both act on the spring path."""
    report, hidden, _ = runs[name]
    assert report["verdict"] == "explained"
    named = {(c["effect"], c["location"]): c["params"] for c in report["causes"]}
    expected = TWO[name][2]
    assert set(named) == set(expected.values())
    for param, key in expected.items():
        assert named[key][param] == pytest.approx(hidden[param], rel=0.05), param
    for cause in report["causes"]:          # the causes carry the final model's values
        key = f"{cause['effect']} @ {cause['location']}"
        for p, value in cause["params"].items():
            assert report["extended"]["effects"][key][p] == pytest.approx(value, rel=1e-12)
    assert report["extended"]["rmse_train_weighted"] < 1.5


def test_no_effect_gives_none_and_is_deterministic(runs):
    report, _, path_a = runs["none_a"]
    assert report["verdict"] == "none"
    assert report["causes"] == []
    assert report["baseline"]["ratio_to_noise"] < 1.5
    # the calibration moved the rig's 2-5 % errors back towards the truth
    _, truth, rig, _ = _setup(3)
    for name in ("J_m", "k", "I_o", "W"):
        assert abs(report["baseline"]["params"][name] / truth[name] - 1.0) < abs(rig[name] / truth[name] - 1.0)
    again, _, path_b = runs["none_b"]                # the same log, diagnosed in another process
    assert json.dumps(again).replace(str(path_b), "DIR") == json.dumps(report).replace(str(path_a), "DIR")


def test_broadband_torque_hidden_link_friction_is_named_and_the_floor_is_not_fooled(runs):
    """A multisine torque up to 0.3 fs on the closed loop: a local fit of the motor encoder
    takes the motion for noise (many times the encoder's quantisation); the floors reported
    stay at the sensors' own (quantisation, potentiometer noise), no candidate is refused for
    an overestimated floor, and the link friction is named with a gain on the validation log
    of another seed and amplitude."""
    report, hidden, _ = runs["broadband"]
    assert report["verdict"] == "explained", report["candidates"]
    cause = report["causes"][0]
    assert (cause["effect"], cause["location"]) == CASES["tau_c_link"]
    assert cause["params"]["tau_c_link"] == pytest.approx(hidden["tau_c_link"], rel=0.1)
    assert report["gain"]["on"].startswith("validation log")
    assert report["gain"]["rmse_reduction_pct"] >= 70.0
    d = defaults()
    quantum = {"theta_m": 2 * math.pi / d["enc_m_cpr"], "theta_o": 2 * math.pi / d["enc_o_cpr"],
               "x": 2 * d["pot_range"] / 2 ** d["pot_bits"]}
    for ch, q in quantum.items():     # the sensors' own floor: quantisation and (x) the white noise
        own = math.sqrt(q * q / 12.0 + (d["pot_noise"] ** 2 if ch == "x" else 0.0))
        assert report["noise_floor"][ch]["value"] <= 1.5 * own, (ch, report["noise_floor"][ch])
    assert report["noise_floor"]["theta_m"]["savitzky_golay"] > 5.0 * report["noise_floor"]["theta_m"]["value"]
    for cand in report["candidates"]:
        assert not any("no residual above the noise" in r for r in cand["evidence"]["reasons"]), cand


def test_effect_outside_the_library_names_no_confident_cause(runs):
    report, _, _ = runs["ripple"]
    assert report["baseline"]["ratio_to_noise"] > 3.0        # the residual is clearly structured
    assert report["verdict"] == "unknown"
    assert report["causes"] == []


def test_extended_model_is_confirmed_through_the_plant_fmu_and_tightens_the_band(runs):
    report, _, _ = runs["F_c_screw"]
    assert report["verdict"] == "explained"
    fmu = report["fmu"]
    assert fmu["confirmed"]
    for ch in fmu["channels"].values():
        assert ch["max_abs_diff_true"] <= ch["tolerance_true"]
        assert ch["max_abs_diff_reading"] <= ch["reading_bound"]
    # ARR4 (motor torque balance) carries the screw friction: its band must get much tighter
    arr4 = report["band"]["arrs"]["ARR4"]
    assert arr4["p99_reduction_pct"]["effects"] > 50.0
    assert arr4["extended"]["p99"] < arr4["calibrated"]["p99"]


HEADER = "time,tau_m,theta_m,theta_o,x\n"


@pytest.mark.parametrize("name,text,needles", [
    ("missing", "time,tau_m,theta_m,theta_o\n" + _rows(200, lambda i: f"{i * 1e-3},0,0,0\n"), ["'x'", "missing"]),
    ("degrees", HEADER + _rows(200, lambda i: f"{i * 1e-3},0,0,{i * 0.5},0\n"), ["'theta_o'", "degrees", "line"]),
    ("millimetres", HEADER + _rows(200, lambda i: f"{i * 1e-3},0,0,0,{1.5 + 0.01 * i}\n"),
     ["'x'", "millimetres", "line 2"]),
    ("gap", HEADER + _rows(200, lambda i: f"{i * 1e-3},{'nan' if 40 <= i < 43 else 0},0,0,0\n"),
     ["'tau_m'", "lines 42-44", "gap"]),
    ("irregular", HEADER + _rows(200, lambda i: f"{(i + (0.5 if i >= 120 else 0)) * 1e-3},0,0,0,0\n"),
     ["'time'", "line 122", "not uniformly"]),
    ("text", HEADER + _rows(200, lambda i: f"{i * 1e-3},0,{'abc' if i == 7 else 0},0,0\n"),
     ["'theta_m'", "line 9", "not a number"]),
])
def test_bad_input_gives_a_clear_message(tmp_path, capsys, name, text, needles):
    path = _write(tmp_path / f"{name}.csv", text)
    rc = main(["diagnose", str(path), "--model", "apvsea", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err


def test_bad_rig_file_and_short_log_give_a_clear_message(tmp_path, capsys):
    log = _write(tmp_path / "log.csv", HEADER + _rows(300, lambda i: f"{i * 1e-3},0,0,0,0\n"))
    rig = _write(tmp_path / "rig.json", json.dumps({"J_m": -1.0}))
    rc = main(["diagnose", str(log), "--model", "apvsea", "--params", str(rig), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "'J_m'" in err and "rig.json" in err
    rig = _write(tmp_path / "rig2.json", json.dumps({"J_mm": 1e-5}))
    rc = main(["diagnose", str(log), "--model", "apvsea", "--params", str(rig), "--out", str(tmp_path / "o")])
    assert rc == 2 and "'J_mm'" in capsys.readouterr().err
    rc = main(["diagnose", str(log), "--model", "apvsea", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "fewer than 4 windows" in err and "Traceback" not in err
