"""``diagnose`` before any fit: conventions (sign, unit, offset of each channel), degenerate
logs and options, strict readers, and a noise floor that broadband excitation does not fool.

Each convention error is hidden in a synthetic log (APVSEA: the supervisor's closed loop of
:func:`discrepancy.synthetic.apvsea_closed_loop_log`, 6 s; axis: the PD loop of
:func:`discrepancy.synthetic.closed_loop_log`) and the check must name the channel and the fix.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from plant_model.axis import Axis, AxisParameterError, load_axis, save_axis
from plant_model.parameters import ParameterError, defaults
from discrepancy.apvsea import load_rig
from discrepancy.cli import main
from discrepancy.data import write_log
from discrepancy.synthetic import apvsea_closed_loop_log, closed_loop_log, multisine, open_loop_log

DT = 1e-3
COLUMNS = ("time", "tau_m", "theta_m", "theta_o", "x", "theta_ref")


@pytest.fixture(scope="module")
def apvsea_log():
    d = defaults()
    truth = {k: d[k] for k in ("J_m", "b_m", "k", "b", "I_o", "b_o", "W")}
    log = apvsea_closed_loop_log(truth, truth, 6.0, DT, seed=3, ref_amplitude=0.6, ref_frequency=0.4)
    return {k: log[k] for k in COLUMNS}


def _run(tmp_path: Path, cols: dict, *extra: str, model: str = "apvsea") -> int:
    write_log(tmp_path / "log.csv", cols)
    rc = main(["diagnose", str(tmp_path / "log.csv"), "--model", model, "--out", str(tmp_path / "out"),
               "--no-fmu", *extra])
    return rc


HIDDEN = {  # how the rig logged it -> the line the check must print
    "mirrored_x": (lambda c: {**c, "x": -c["x"]}, "--map x=-x"),
    "x_in_mm": (lambda c: {**c, "x": 1000.0 * c["x"]}, "--map x=0.001*x"),
    "theta_o_in_degrees": (lambda c: {**c, "theta_o": np.degrees(c["theta_o"])}, "--map theta_o=0.01745329252*theta_o"),
    "mirrored_theta_o": (lambda c: {**c, "theta_o": -c["theta_o"]}, "--map theta_o=-theta_o"),
    "link_encoder_offset": (lambda c: {**c, "theta_o": c["theta_o"] + 0.2}, "--map theta_o=theta_o-0.2"),
    "motor_encoder_offset": (lambda c: {**c, "theta_m": c["theta_m"] + 3.0}, "--map theta_m=theta_m-3"),
    "potentiometer_offset": (lambda c: {**c, "x": c["x"] + 1e-3}, "--map x=x-0.001"),
    "mirrored_torque": (lambda c: {**c, "tau_m": -c["tau_m"]}, "--map tau_m=-tau_m"),
}


@pytest.mark.parametrize("name", HIDDEN)
def test_a_hidden_convention_error_is_named_with_its_fix(tmp_path, capsys, apvsea_log, name):
    change, fix = HIDDEN[name]
    rc = _run(tmp_path, change(apvsea_log))
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    # offsets are estimated: compare the number to 1 %
    want_ch, want_expr = fix.split()[1].split("=", 1)
    assert f"column {want_ch!r}" in lines[0] and "--map " + want_ch + "=" in lines[0], err
    got = lines[0].split("--map ")[1].split()[0].split("=", 1)[1]
    if want_expr[len(want_ch):].startswith(("+", "-")) and not want_expr.startswith("-"):
        assert float(got[len(want_ch):]) == pytest.approx(float(want_expr[len(want_ch):]), rel=0.02), err
    else:
        assert got == want_expr, err


def test_fix_conventions_applies_the_fix_and_reports_it(tmp_path, apvsea_log):
    cols = {**apvsea_log, "x": -1000.0 * apvsea_log["x"]}
    write_log(tmp_path / "log.csv", cols)
    from discrepancy import cli
    path = str(tmp_path / "log.csv")
    log = cli.read_log(path, "apvsea")
    fixed, _, report = cli.prepare(log, None, "apvsea", defaults(), 0.25, True)
    assert np.allclose(fixed["x"], apvsea_log["x"])
    applied = [f["fix"] for f in report["applied"][str(tmp_path / "log.csv")]]
    assert applied == ["--map x=0.001*x", "--map x=-x"]
    # and --map with the named expression gives the same log, with nothing left to fix
    log2 = cli.read_log(path, "apvsea", cli.parse_map(["x=-0.001*x"]))
    fixed2, _, report2 = cli.prepare(log2, None, "apvsea", defaults(), 0.25, False)
    assert np.allclose(fixed2["x"], apvsea_log["x"]) and report2["applied"] == {}
    assert report2["maps"] == {"x": "-0.001*x"}


def test_fix_conventions_end_to_end_names_it_in_report_json_and_md(tmp_path):
    true = Axis.from_dict({"m": 5.0, "c": 20.0})
    log = closed_loop_log(true, 4.0, DT, 4, 0.1, 2e-6, 1e-6)
    write_log(tmp_path / "log.csv", {"time": log["time"], "u": -log["u"], "y": log["y"]})
    save_axis(Axis.from_dict({"m": 5.1, "c": 19.5}), tmp_path / "rig.json")
    args = ["diagnose", str(tmp_path / "log.csv"), "--model", "axis", "--params", str(tmp_path / "rig.json"),
            "--out", str(tmp_path / "out"), "--no-fmu", "--window", "0.2"]
    assert main(args) == 2
    assert main(args + ["--fix-conventions"]) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert [f["fix"] for f in report["conventions"]["applied"][str(tmp_path / "log.csv")]] == ["--map u=-u"]
    assert "--map u=-u" in (tmp_path / "out" / "report.md").read_text()
    assert report["verdict"] == "none"


def test_axis_input_in_other_units_is_named(tmp_path, capsys):
    true = Axis.from_dict({"m": 5.0, "c": 20.0})
    log = closed_loop_log(true, 4.0, DT, 4, 0.1, 2e-6, 1e-6)
    save_axis(true, tmp_path / "rig.json")
    write_log(tmp_path / "log.csv", {"time": log["time"], "u": 1000.0 * log["u"], "y": log["y"]})
    rc = main(["diagnose", str(tmp_path / "log.csv"), "--model", "axis", "--params", str(tmp_path / "rig.json"),
               "--out", str(tmp_path / "out"), "--no-fmu"])
    err = capsys.readouterr().err
    assert rc == 2 and "--map u=0.001*u" in err, err


def test_map_expressions_are_parsed_not_evaluated(tmp_path, capsys, apvsea_log):
    for bad in ("x=__import__('os').getcwd()", "x=x**2", "x=1/0*x", "x=x/0", "x=y=z", "1x=x"):
        rc = _run(tmp_path, apvsea_log, "--map", bad)
        err = capsys.readouterr().err
        assert rc == 2 and "--map" in err and "Traceback" not in err, (bad, err)


# ----------------------------------------------------------------------------- degenerate

def _apv(n=2000, **over):
    cols = {"time": np.arange(n) * DT, "tau_m": 0.01 * np.sin(np.arange(n) * 0.01),
            "theta_m": np.sin(np.arange(n) * 0.01) * 5, "theta_o": 0.1 * np.sin(np.arange(n) * 0.01),
            "x": 1e-4 * np.sin(np.arange(n) * 0.01)}
    cols.update(over)
    return cols


@pytest.mark.parametrize("args,cols,needles", [
    (["--window", "1e-9"], _apv(), ["--window 1e-09", "at least 20 samples"]),
    (["--window", "nan"], _apv(), ["--window nan", "finite"]),
    (["--window", "inf"], _apv(), ["--window inf", "finite"]),
    (["--window", "1.0"], _apv(), ["fewer than 4 windows", "--window"]),
    ([], _apv(6000, tau_m=np.zeros(6000), theta_m=np.zeros(6000), theta_o=np.zeros(6000), x=np.zeros(6000)),
     ["'tau_m'", "constant", "never excites"]),
    ([], _apv(6000, tau_m=np.full(6000, 0.3)), ["'tau_m'", "constant", "never excites"]),
    ([], _apv(6000, tau_m=np.full(6000, 1e300)), ["'tau_m'", "line 2", "implausible"]),
    ([], _apv(6000, theta_m=np.full(6000, 1e-5) + np.arange(6000) * 1e-9), ["'theta_m'", "encoder count", "excite"]),
    ([], _apv(1500), ["fewer than 4 windows"]),
])
def test_degenerate_logs_and_options_are_refused_in_one_line(tmp_path, capsys, args, cols, needles):
    rc = _run(tmp_path, cols, *args)
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err


# ----------------------------------------------------------------------------- readers

def _csv(tmp_path: Path, text: str | bytes) -> Path:
    path = tmp_path / "log.csv"
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    return path


def _diag(path: Path, model="axis") -> int:
    return main(["diagnose", str(path), "--model", model, "--out", str(path.parent / "out"), "--no-fmu"])


ROWS = "".join(f"{i * 1e-3:g},{math.sin(i / 20):.6f},{math.sin(i / 25):.6f}\n" for i in range(300))


@pytest.mark.parametrize("text,needles", [
    ("time,u,y,y\n" + "".join(f"{i * 1e-3:g},0,0,0\n" for i in range(300)), ["line 1", "'y' appears twice"]),
    ("time,u,y\n" + ROWS + "0.3,0.1", ["line 302", "2 field(s)", "truncated"]),
    ("time,u,y\n" + ROWS + "0.3,0.1,0.0", ["line 302", "no line end", "truncated"]),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe" * 50, ["log.csv", "binary"]),
    (b"time,u,y\n\xff\xfe\x00garbage", ["log.csv", "binary"]),
    ("x" * 200_000, ["line 1", "longer than"]),
])
def test_strict_csv_reader_refuses_by_line(tmp_path, capsys, text, needles):
    rc = _diag(_csv(tmp_path, text))
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


def test_a_utf8_byte_order_mark_is_accepted(tmp_path, capsys):
    from discrepancy.data import read_log
    path = _csv(tmp_path, "\ufefftime,u,y\n" + ROWS)
    log = read_log(path, "axis")
    assert len(log) == 300 and log.line(0) == 2


def test_an_oversized_log_is_refused_before_reading(tmp_path, capsys, monkeypatch):
    from discrepancy import data
    monkeypatch.setattr(data, "MAX_LOG_BYTES", 1000)
    rc = _diag(_csv(tmp_path, "time,u,y\n" + ROWS))
    err = capsys.readouterr().err
    assert rc == 2 and "larger than the limit" in err, err


@pytest.mark.parametrize("content", ['{"k": true}', '{"J_m": 1e-5, "k": false}'])
def test_a_boolean_in_a_rig_file_is_not_a_number(tmp_path, content):
    path = tmp_path / "rig.json"
    path.write_text(content)
    with pytest.raises(ParameterError, match=r"'k'.*boolean"):
        load_rig(path)


def test_a_boolean_in_an_axis_effect_is_not_a_number(tmp_path):
    path = tmp_path / "rig.json"
    path.write_text('{"m": 2.0, "effects": {"offset": {"F0": true}}}')
    with pytest.raises(AxisParameterError, match="boolean"):
        load_axis(path)


# ----------------------------------------------------------------------------- noise floor

def test_broadband_excitation_does_not_fool_the_noise_floor(tmp_path):
    """An axis on a spring driven open loop by a multisine up to 0.3 fs, with a hidden cubic
    stiffness: a local fit of the position calls most of the excitation noise (floor 2e-5 m
    against a true 1e-7 m, above the calibrated model's residual); the spectral floor does
    not, the stiffening is named and the gain on a log of another amplitude is >= 70 %."""
    true = {"m": 2.0, "c": 20.0, "k": 2e4, "gain": 1.0}
    axis = Axis.from_dict(true, {"cubic_stiffness": {"k3": 1.2e8}})
    for name, seed, rms in (("train", 1, 20.0), ("val", 2, 12.0)):
        write_log(tmp_path / f"{name}.csv", open_loop_log(axis, multisine(8.0, DT, seed, rms), DT, seed, 1e-7, 1e-8))
    save_axis(Axis.from_dict({"m": 2.06, "c": 19.4, "k": 2.05e4, "gain": 1.0}), tmp_path / "rig.json")
    assert main(["diagnose", str(tmp_path / "train.csv"), "--validation", str(tmp_path / "val.csv"), "--model", "axis",
                 "--params", str(tmp_path / "rig.json"), "--out", str(tmp_path / "out"), "--no-fmu"]) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    floor = report["noise_floor"]["y"]
    assert floor["method"] == "spectrum_floor" and floor["value"] == pytest.approx(1e-7, rel=0.2)
    assert floor["savitzky_golay"] > 50 * floor["value"]
    assert report["verdict"] == "explained"
    assert [c["effect"] for c in report["causes"]] == ["cubic_stiffness"]
    assert report["causes"][0]["params"]["k3"] == pytest.approx(1.2e8, rel=0.1)
    assert report["gain"]["rmse_reduction_pct"] >= 70.0
    assert "spectrum_floor" in (tmp_path / "out" / "report.md").read_text()


def test_broadband_torque_does_not_fool_the_apvsea_noise_floors():
    """The supervisor's loop with a multisine torque dither up to 0.3 fs: a local fit of the motor
    encoder calls the motion noise (10x its quantisation); the spectral floor finds the
    encoder's q / sqrt(12)."""
    from discrepancy.analysis import noise_estimate
    d = defaults()
    truth = {k: d[k] for k in ("J_m", "b_m", "k", "b", "I_o", "b_o", "W")}
    log = apvsea_closed_loop_log(truth, truth, 6.0, DT, seed=3, ref_amplitude=0.6, ref_frequency=0.4,
                                 dither=multisine(6.0, DT, 5, 0.05))
    value, method, both = noise_estimate(log["theta_m"])
    q = 2 * math.pi / d["enc_m_cpr"] / math.sqrt(12.0)
    assert method == "spectrum_floor" and value == pytest.approx(q, rel=0.25)
    assert both["savitzky_golay"] > 5 * q


@pytest.mark.parametrize("row,size", [(700, 1e-3), (2500, -3e-4)])
def test_a_one_sample_glitch_is_refused_naming_its_line_and_despike_repairs_it(tmp_path, capsys, row, size):
    """One sample of the position off its trend (a rig log's glitch): refused naming the column,
    the file line and the time (exit 2, before any fit); with --despike it is replaced by its
    neighbours' trend, reported, and the diagnosis is the clean log's (verdict, causes)."""
    true = Axis.from_dict({"m": 5.0, "c": 20.0})
    log = closed_loop_log(true, 4.0, DT, 4, 0.1, 2e-6, 1e-6)
    save_axis(true, tmp_path / "rig.json")
    clean = {"time": log["time"], "u": log["u"], "y": log["y"]}
    y = np.array(log["y"], copy=True)
    y[row] += size
    args = lambda name, out: ["diagnose", str(tmp_path / name), "--model", "axis", "--params",  # noqa: E731
                              str(tmp_path / "rig.json"), "--out", str(tmp_path / out), "--no-fmu", "--window", "0.2"]
    write_log(tmp_path / "clean.csv", clean)
    write_log(tmp_path / "glitch.csv", {**clean, "y": y})
    assert main(args("clean.csv", "clean_out")) == 0
    capsys.readouterr()
    assert main(args("glitch.csv", "refused")) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "column 'y'" in err and f"line {row + 2}" in err and "--despike" in err
    assert not (tmp_path / "refused" / "report.json").exists()
    assert main(args("glitch.csv", "repaired") + ["--despike"]) == 0
    rep = json.loads((tmp_path / "repaired" / "report.json").read_text())
    ref = json.loads((tmp_path / "clean_out" / "report.json").read_text())
    found = rep["conventions"]["despiked"][str(tmp_path / "glitch.csv")]
    assert [(g["channel"], g["line"]) for g in found] == [("y", row + 2)]
    assert abs(found[0]["trend"] - log["y"][row]) < 1e-5
    assert "despiked" in (tmp_path / "repaired" / "report.md").read_text()
    assert rep["verdict"] == ref["verdict"] and [c["effect"] for c in rep["causes"]] == [c["effect"] for c in ref["causes"]]


def test_a_glitch_in_the_potentiometer_is_refused_and_sharp_motion_is_not(tmp_path, capsys, apvsea_log):
    """APVSEA: a 0.5 mm one-sample glitch of x is refused naming 'x'; the glitch check passes the
    clean closed-loop log, and a two-sample shift (a step that stays) is no glitch."""
    from discrepancy import checks
    from discrepancy.data import Log
    cols = {k: np.asarray(v, dtype=float) for k, v in apvsea_log.items()}
    assert checks.find_glitches(Log("clean", cols, DT), "apvsea") == []
    stepped = np.array(cols["theta_o"], copy=True)
    stepped[3000:] += 0.05                                      # a jump that stays: not a glitch
    assert checks.find_glitches(Log("step", {**cols, "theta_o": stepped}, DT), "apvsea") == []
    x = np.array(cols["x"], copy=True)
    x[4000] += 5e-4
    rc = _run(tmp_path, {**cols, "x": x})
    err = capsys.readouterr().err
    assert rc == 2 and "column 'x'" in err and "line 4002" in err and "Traceback" not in err


def test_an_output_path_that_is_a_file_is_refused_before_any_fit(tmp_path, capsys):
    true = Axis.from_dict({"m": 5.0, "c": 20.0})
    log = closed_loop_log(true, 4.0, DT, 4, 0.1, 2e-6, 1e-6)
    write_log(tmp_path / "log.csv", {"time": log["time"], "u": log["u"], "y": log["y"]})
    (tmp_path / "taken").write_text("not a directory")
    rc = main(["diagnose", str(tmp_path / "log.csv"), "--model", "axis", "--out", str(tmp_path / "taken"), "--no-fmu"])
    err = capsys.readouterr().err
    assert rc == 2 and "--out" in err and "not a directory" in err and "verdict" not in capsys.readouterr().out
    assert (tmp_path / "taken").read_text() == "not a directory"


def _axis_log(tmp_path: Path, name: str, true: Axis, seed: int, seconds: float = 4.0) -> dict:
    log = closed_loop_log(true, seconds, DT, seed, 0.1, 2e-6, 1e-6)
    return {k: log[k] for k in ("time", "u", "y")}


@pytest.mark.parametrize("m,c,seed", [(5.0, 20.0, 4), (60.0, 150.0, 9)])
def test_an_axis_position_in_millimetres_names_y_not_u(tmp_path, capsys, m, c, seed):
    """y logged in mm makes m y'' + c y' + k y of the rig ~1000 times gain u, just as u in kN
    would; |y| of 100 "m" tells them apart.  The hint named u (--map u=728*u on EMPS) and
    --fix-conventions then aborted on a backlash range; it names y and the fit runs."""
    true = Axis.from_dict({"m": m, "c": c}, {"coulomb_friction": {"Fc": 1.0, "v_s": 2e-4}})
    save_axis(Axis.from_dict({"m": 1.03 * m, "c": 0.97 * c}), tmp_path / "rig.json")
    cols = _axis_log(tmp_path, "log", true, seed)
    write_log(tmp_path / "log.csv", {**cols, "y": 1000.0 * cols["y"]})
    args = ["diagnose", str(tmp_path / "log.csv"), "--model", "axis", "--params", str(tmp_path / "rig.json"),
            "--no-fmu"]
    assert main([*args, "--out", str(tmp_path / "refused")]) == 2
    err = capsys.readouterr().err
    assert "column 'y'" in err and "--map y=0.001*y" in err and "millimetres" in err, err
    assert main([*args, "--fix-conventions", "--out", str(tmp_path / "fixed")]) == 0, capsys.readouterr().err
    report = json.loads((tmp_path / "fixed" / "report.json").read_text())
    assert [f["fix"] for f in report["conventions"]["applied"][str(tmp_path / "log.csv")]] == ["--map y=0.001*y"]
    assert report["extended"]["params"]["m"] == pytest.approx(m, rel=0.1)     # y in m: the mass is the axis's


@pytest.mark.parametrize("fix", [False, True])
def test_an_axis_scale_without_a_rig_file_is_refused_asking_for_one(tmp_path, capsys, fix):
    """Against the default parameters (m = 1 kg, c = 0) a 100 kg axis reads as u 100 times
    too large: no unit error, another rig.  --fix-conventions rescaled u per file (0.00504
    and 0.00498 on EMPS); the scale is refused, naming --params, fix or not."""
    true = Axis.from_dict({"m": 100.0, "c": 200.0})
    write_log(tmp_path / "log.csv", _axis_log(tmp_path, "log", true, 5))
    rc = main(["diagnose", str(tmp_path / "log.csv"), "--model", "axis", "--out", str(tmp_path / "out"),
               "--no-fmu", *(["--fix-conventions"] if fix else [])])
    err = capsys.readouterr().err
    assert rc == 2 and "--params RIG.json" in err and "default parameters" in err and "column 'u'" in err, err
    assert not (tmp_path / "out" / "report.json").exists()


def test_an_axis_force_scale_is_one_factor_for_the_fit_and_held_out_logs(tmp_path):
    """u logged in mN on a rig with Coulomb friction: each log alone gives a slightly different
    factor (the friction biases the regression); both logs are rescaled by the data log's."""
    true = Axis.from_dict({"m": 5.0, "c": 20.0}, {"coulomb_friction": {"Fc": 2.0, "v_s": 2e-4}})
    save_axis(Axis.from_dict({"m": 5.1, "c": 19.5}), tmp_path / "rig.json")
    for name, seed in (("train", 6), ("val", 7)):
        cols = _axis_log(tmp_path, name, true, seed)
        write_log(tmp_path / f"{name}.csv", {**cols, "u": 1000.0 * cols["u"]})
    assert main(["diagnose", str(tmp_path / "train.csv"), "--validation", str(tmp_path / "val.csv"),
                 "--model", "axis", "--params", str(tmp_path / "rig.json"), "--fix-conventions", "--no-fmu",
                 "--out", str(tmp_path / "out")]) == 0
    applied = json.loads((tmp_path / "out" / "report.json").read_text())["conventions"]["applied"]
    train, val = (applied[str(tmp_path / f"{n}.csv")] for n in ("train", "val"))
    assert [f["fix"] for f in train] == [f["fix"] for f in val] and train[0]["fix"].startswith("--map u=")
    scale = float(train[0]["fix"].split("=")[1].split("*")[0])
    assert scale == pytest.approx(1e-3, rel=0.3)
