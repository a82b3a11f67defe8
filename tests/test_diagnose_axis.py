"""Hidden-effect tests of ``diagnose --model axis``: synthesise, diagnose blind, check the cause.

Each log is an 8 s closed-loop run at 1 kHz of a free axis (``k = 0``, a pure integrator) with
random mass, friction and effect parameters drawn from a seed, encoder noise and
quantisation, and a rig file whose nominal parameters are off by 2-5 %.  The synthetic
diagnoses run once per module, two at a time in worker processes (:func:`runs`), and the
tests check their reports.
"""
from __future__ import annotations

import json
import math
import os
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pytest

from plant_model.axis import Axis, save_axis
from discrepancy.cli import main
from discrepancy.data import write_log
from discrepancy.synthetic import closed_loop_log

DT = 1e-3
DURATION = 8.0
AMPLITUDE = 0.1        # [m] reference moves
NOISE = 2e-6           # [m] encoder noise std
QUANTUM = 1e-6         # [m] encoder resolution


def _emps_dir() -> Path:
    """The EMPS benchmark's folder: ``$APVSEA_EMPS_DIR``, else ``shared/data/emps`` beside the
    checkout or beside any folder above it (a clone in /work/main, a worktree in /work/wt/x,
    a CI clone elsewhere under /work all find /work/shared)."""
    if os.environ.get("APVSEA_EMPS_DIR"):
        return Path(os.environ["APVSEA_EMPS_DIR"])
    for up in Path(__file__).resolve().parents[1:]:
        if (up / "shared" / "data" / "emps" / "DATA_EMPS.mat").exists():
            return up / "shared" / "data" / "emps"
    return Path(__file__).resolve().parents[2] / "shared" / "data" / "emps"


EMPS_DIR = _emps_dir()


def _hidden(effect: str, rng: np.random.Generator, pilot: dict) -> dict:
    """Random parameters of ``effect``, sized from a pilot run without it."""
    fs = float(np.std(pilot["u"]))
    if effect == "coulomb_friction":
        return {"Fc": rng.uniform(0.1, 0.3) * fs, "v_s": 2e-4}
    if effect == "offset":
        return {"F0": rng.choice([-1, 1]) * rng.uniform(0.1, 0.3) * fs}
    if effect == "cubic_stiffness":
        return {"k3": rng.uniform(0.2, 0.5) * fs / AMPLITUDE ** 3}
    if effect == "backlash":
        return {"width": rng.uniform(2e-4, 1e-3)}
    if effect == "sensor_delay":
        return {"tau": rng.uniform(2e-3, 8e-3)}
    if effect == "torque_saturation":
        # a limit reached by 2-10 % of the training samples (the first 70 % of the log)
        train = pilot["u"][:int(0.7 * len(pilot["u"]))]
        return {"u_max": float(np.quantile(np.abs(train), rng.uniform(0.9, 0.98)))}
    raise AssertionError(effect)


def _diagnose(tmp_path: Path, seed: int, effect: str | None = None, disturbance=None):
    """Write a synthetic log and rig, run the CLI blind, return (report, true effect params)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    true = {"m": rng.uniform(2.0, 10.0), "c": rng.uniform(5.0, 40.0), "k": 0.0, "gain": 1.0}
    hidden = {}
    if effect:
        pilot = closed_loop_log(Axis.from_dict(true), DURATION, DT, seed, AMPLITUDE, NOISE, QUANTUM)
        hidden = {effect: _hidden(effect, rng, pilot)}
    log = closed_loop_log(Axis.from_dict(true, hidden), DURATION, DT, seed, AMPLITUDE, NOISE, QUANTUM,
                          disturbance=disturbance)
    write_log(tmp_path / "log.csv", {k: log[k] for k in ("time", "u", "y")})
    off = {k: v * (1.0 + rng.choice([-1, 1]) * rng.uniform(0.02, 0.05)) for k, v in true.items() if k in "mc"}
    save_axis(Axis.from_dict({**true, **off}), tmp_path / "rig.json")
    rc = main(["diagnose", str(tmp_path / "log.csv"), "--model", "axis", "--params", str(tmp_path / "rig.json"),
               "--out", str(tmp_path / "out")])
    assert rc == 0
    return json.loads((tmp_path / "out" / "report.json").read_text()), hidden


MAIN_PARAM = {"coulomb_friction": "Fc", "offset": "F0", "cubic_stiffness": "k3", "backlash": "width",
              "sensor_delay": "tau", "torque_saturation": "u_max"}


def cogging(y: float, v: float) -> float:
    """Position-periodic force ripple [N] of period 20 mm: no library effect has this shape."""
    return 3.0 * math.sin(2.0 * math.pi * y / 0.02)


def _friction_and_offset(tmp_path: Path) -> dict:
    """The benchmark's 20 s case (see :func:`test_friction_and_offset_together_bring_no_third_cause`)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    true = Axis.from_dict({"m": 5.0, "c": 20.0}, {"coulomb_friction": {"Fc": 1.5, "v_s": 2e-4},
                                                  "offset": {"F0": -0.5}})
    log = closed_loop_log(true, 20.0, DT, seed=1, amplitude=AMPLITUDE, noise_std=NOISE, quantum=QUANTUM)
    write_log(tmp_path / "log.csv", {k: log[k] for k in ("time", "u", "y")})
    save_axis(Axis.from_dict({"m": 5.2, "c": 19.2}), tmp_path / "rig.json")
    assert main(["diagnose", str(tmp_path / "log.csv"), "--model", "axis", "--params", str(tmp_path / "rig.json"),
                 "--out", str(tmp_path / "out"), "--no-fmu"]) == 0
    return json.loads((tmp_path / "out" / "report.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every synthetic diagnosis of this module, keyed by case, computed two at a time in
    worker processes (longest first); each value is (report, hidden effect params, folder)."""
    base = tmp_path_factory.mktemp("axis")
    jobs = {"friction_and_offset": (_friction_and_offset,), "ripple": (_diagnose, 7, None, cogging),
            "none_a": (_diagnose, 3), "none_b": (_diagnose, 3),
            **{e: (_diagnose, 10 + i, e) for i, e in enumerate(MAIN_PARAM)}}
    with ProcessPoolExecutor(max_workers=2, mp_context=get_context("fork")) as pool:
        futures = {k: pool.submit(fn, base / k, *args) for k, (fn, *args) in jobs.items()}
        out = {}
        for k, f in futures.items():
            r = f.result()
            out[k] = (*(r if isinstance(r, tuple) else (r, {})), base / k)
    return out


@pytest.mark.parametrize("effect", MAIN_PARAM)
def test_hidden_effect_is_named_with_a_gain(runs, effect):
    report, hidden, tmp_path = runs[effect]
    assert report["verdict"] == "explained", report["candidates"]
    assert report["causes"][0]["effect"] == effect
    name = MAIN_PARAM[effect]
    fitted, truth = report["causes"][0]["params"][name], hidden[effect][name]
    assert fitted == pytest.approx(truth, rel=0.2)
    assert report["gain"]["rmse_reduction_pct"] > 10.0
    assert report["extended"]["rmse"] < report["baseline"]["rmse"]
    for key in ("model", "verdict", "baseline", "causes", "extended", "gain"):
        assert key in report
    ext = json.loads((tmp_path / "out" / report["extended"]["params_file"]).read_text())
    assert ext["effects"][effect][name] == pytest.approx(fitted)
    for png in ("replay.png", "residual_vs_state.png", "spectrum.png", "candidates.png"):
        assert (tmp_path / "out" / png).stat().st_size > 1000
    assert "verdict **explained**" in (tmp_path / "out" / "report.md").read_text()


def test_no_effect_gives_none_and_is_deterministic(runs):
    report, _, path_a = runs["none_a"]
    assert report["verdict"] == "none"
    assert report["causes"] == []
    assert report["baseline"]["ratio_to_noise"] < 1.5
    again, _, path_b = runs["none_b"]                # the same log, diagnosed in another process
    same = json.dumps(again).replace(str(path_b), "DIR")
    assert same == json.dumps(report).replace(str(path_a), "DIR")


def test_effect_outside_the_library_names_no_confident_cause(runs):
    # position-periodic force ripple (cogging) of period 20 mm: no library effect has this shape
    report, _, _ = runs["ripple"]
    assert report["baseline"]["ratio_to_noise"] > 3.0        # the residual is clearly structured
    assert report["verdict"] == "unknown"
    assert report["causes"] == []


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _rows(n: int, fn) -> str:
    return "".join(fn(i) for i in range(n))


@pytest.mark.parametrize("name,text,model,needles", [
    ("missing", "time,u\n" + _rows(200, lambda i: f"{i * 1e-3},0\n"), "axis", ["'y'", "missing"]),
    ("decreasing", "time,u,y\n" + _rows(200, lambda i: f"{(i if i != 50 else 48) * 1e-3},0,0\n"), "axis",
     ["'time'", "line 52", "not increasing"]),
    ("irregular", "time,u,y\n" + _rows(200, lambda i: f"{(i + (0.5 if i >= 120 else 0)) * 1e-3},0,0\n"), "axis",
     ["'time'", "line 122", "not uniformly"]),
    ("gap", "time,u,y\n" + _rows(200, lambda i: f"{i * 1e-3},0,{'' if 30 <= i < 35 else 0}\n"), "axis",
     ["'y'", "lines 32-36", "gap"]),
    ("text", "time,u,y\n" + _rows(200, lambda i: f"{i * 1e-3},{'abc' if i == 7 else 0},0\n"), "axis",
     ["'u'", "line 9", "not a number"]),
    ("degrees", "time,tau_m,theta_m,theta_o,x\n" + _rows(200, lambda i: f"{i * 1e-3},0,0,{i * 0.5},0\n"),
     "apvsea", ["'theta_o'", "degrees"]),
])
def test_bad_input_gives_a_clear_message(tmp_path, capsys, name, text, model, needles):
    path = _write(tmp_path / f"{name}.csv", text)
    rc = main(["diagnose", str(path), "--model", model, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err


def test_malformed_map_too_short_apvsea_log_and_bad_rig_are_refused(tmp_path, capsys):
    text = "t,force,pos\n" + _rows(200, lambda i: f"{i * 1e-3},0,0\n")
    path = _write(tmp_path / "renamed.csv", text)
    rc = main(["diagnose", str(path), "--model", "axis", "--map", "t=time", "--map", "force=u",
               "--map", "pos", "--out", str(tmp_path / "out")])
    assert rc == 2 and "COLUMN=NAME" in capsys.readouterr().err
    apv = _write(tmp_path / "apv.csv", "time,tau_m,theta_m,theta_o,x\n" + _rows(200, lambda i: f"{i * 1e-3},0,0,0,0\n"))
    rc = main(["diagnose", str(apv), "--model", "apvsea", "--out", str(tmp_path / "out")])
    assert rc == 2 and "fewer than 4 windows" in capsys.readouterr().err
    bad_rig = _write(tmp_path / "rig.json", json.dumps({"m": -1}))
    rc = main(["diagnose", str(path), "--model", "axis", "--map", "t=time", "--map", "force=u", "--map",
               "pos=y", "--params", str(bad_rig), "--out", str(tmp_path / "out")])
    assert rc == 2 and "'m'" in capsys.readouterr().err


@pytest.mark.skipif(not (EMPS_DIR / "DATA_EMPS.mat").exists(), reason="EMPS data not available")
def test_emps_real_data_names_coulomb_friction_and_offset(tmp_path, capsys):
    from discrepancy.emps import convert
    files = convert(EMPS_DIR, tmp_path)
    rc = main(["diagnose", str(files["emps_estimation.csv"]), "--validation", str(files["emps_validation.csv"]),
               "--model", "axis", "--params", str(files["emps_rig.json"]), "--out", str(tmp_path / "out")])
    assert rc == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    named = [c["effect"] for c in report["causes"]]
    assert report["verdict"] == "explained"
    assert named[0] == "coulomb_friction" and "offset" in named
    assert report["fmu"]["confirmed"] and report["fmu"]["fmu"] == "APVSEA_Axis.fmu"   # through the FMU
    params = {c["effect"]: c["params"] for c in report["causes"]}
    # the benchmark's IDIM-LS estimates (EMPS_Description.pdf): Fc = 20.4 N, offset = -3.16 N
    assert params["coulomb_friction"]["Fc"] == pytest.approx(20.4, rel=0.15)
    assert params["offset"]["F0"] == pytest.approx(-3.16, rel=0.3)
    assert report["extended"]["params"]["m"] == pytest.approx(95.1, rel=0.1)
    assert report["gain"]["rmse_reduction_pct"] > 50.0
    with capsys.disabled():
        g = report["gain"]
        print(f"\nEMPS validation (DATA_EMPS_PULSES): RMSE {g['rmse_baseline']:.4g} m -> "
              f"{g['rmse_extended']:.4g} m, {g['rmse_reduction_pct']:.1f} % reduction")


def test_friction_and_offset_together_bring_no_third_cause(runs):
    """The benchmark's case (benchmarks/bench_diagnose.py, its 20 s log): a sharp Coulomb friction
    (v_s = 0.2 mm/s) and an offset.  With v_s held at the candidate's own value the friction's
    shape mismatch was left at every reversal and a backlash was named as a third cause;
    v_s is fitted now, and the causes are the two hidden ones."""
    report, _, _ = runs["friction_and_offset"]
    assert report["verdict"] == "explained"
    assert sorted(c["effect"] for c in report["causes"]) == ["coulomb_friction", "offset"]
    params = {c["effect"]: c["params"] for c in report["causes"]}
    assert params["coulomb_friction"]["Fc"] == pytest.approx(1.5, rel=0.15)
    assert params["offset"]["F0"] == pytest.approx(-0.5, rel=0.15)


@pytest.mark.parametrize("fc,seed", [(5.0, 41), (8.0, 2)])
def test_a_large_coulomb_friction_is_named(tmp_path, fc, seed):
    """A Coulomb friction of 0.7-0.85 std(u) (5-8 N on a 6 kg axis, the rig 3-4 % off): the
    windowed replay of the sticking axis is rough in Fc, and from the one start 0.05 std(u)
    the fit stalled far below (4.9 N for 8 N) and the verdict was "unknown"; the inverse
    model's least-squares friction is a start too, and the friction is named alone."""
    true = Axis.from_dict({"m": 6.0, "c": 15.0}, {"coulomb_friction": {"Fc": fc, "v_s": 2e-4}})
    log = closed_loop_log(true, DURATION, DT, seed, AMPLITUDE, NOISE, QUANTUM)
    write_log(tmp_path / "log.csv", {k: log[k] for k in ("time", "u", "y")})
    save_axis(Axis.from_dict({"m": 6.0 * 1.04, "c": 15.0 * 0.97}), tmp_path / "rig.json")
    assert main(["diagnose", str(tmp_path / "log.csv"), "--model", "axis", "--params", str(tmp_path / "rig.json"),
                 "--out", str(tmp_path / "out"), "--no-fmu"]) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["verdict"] == "explained", report["candidates"][:2]
    assert [c["effect"] for c in report["causes"]] == ["coulomb_friction"]
    assert report["causes"][0]["params"]["Fc"] == pytest.approx(fc, rel=0.1)
    assert report["gain"]["rmse_reduction_pct"] > 80.0
