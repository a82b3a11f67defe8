import math

import pytest

from plant_model.parameters import BY_NAME, PARAMETERS, ParameterError, resolve


def test_defaults_are_inside_their_ranges_and_documented():
    for p in PARAMETERS:
        assert p.check(p.default) == p.default
        assert p.unit and p.source and p.description


@pytest.mark.parametrize("name,value", [("k", -5.0), ("I_o", 0.0), ("J_m", math.nan), ("b", math.inf),
                                        ("alpha", 0.0), ("enc_m_cpr", 10.5), ("W", "heavy")])
def test_out_of_range_values_are_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        resolve({name: value})


def test_unknown_parameter_is_named():
    with pytest.raises(ParameterError, match="'stiffness'"):
        resolve({"stiffness": 1.0})


def test_backlash_needs_damper():
    with pytest.raises(ParameterError, match="'b'"):
        resolve({"backlash": 0.01, "b": 0.0})


def test_plant_parameter_names_match_design():
    for name in ("J_m", "b_m", "beta", "alpha", "k", "b", "I_o", "b_o", "W", "l_c"):
        assert BY_NAME[name].group == "plant"


@pytest.mark.parametrize("content,needle", [(None, "cannot read"), ("{k: 1", "not valid JSON"),
                                            ("[1, 2]", "got list"), (b"\xff\xfe{", "not valid JSON")])
def test_parameter_files_that_cannot_be_read_are_refused_naming_the_file(tmp_path, content, needle):
    """The one reader behind rig files (``diagnose --params``), axis files and
    ``apvsea simulate --params``: the file's path and what is wrong, never a traceback."""
    from plant_model.axis import AxisParameterError, load_axis
    from discrepancy.apvsea import load_rig
    from plant_model.parameters import read_parameter_file
    path = tmp_path / "rig.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    for reader, error in ((read_parameter_file, ParameterError), (load_rig, ParameterError),
                          (load_axis, AxisParameterError)):
        with pytest.raises(error) as exc:
            reader(path)
        assert str(path) in str(exc.value) and needle in str(exc.value), str(exc.value)


def test_apvsea_simulate_with_a_missing_params_file_says_so(tmp_path, capsys):
    from apvsea.cli import main
    rc = main(["simulate", "--scenario", "motor_encoder", "--params", str(tmp_path / "nope.json"),
               "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc != 0 and "nope.json" in err and "cannot read" in err and "Traceback" not in err


def test_apvsea_simulate_refuses_a_rig_the_supervisor_cannot_take(tmp_path, capsys):
    """A plant parameter within the plant's range that the supervisor cannot follow (a
    potentiometer delay beyond the change test's 63-period delay line): one line naming the
    file and the parameter, exit 2, before any FMU is built."""
    from apvsea.cli import main
    (tmp_path / "rig.json").write_text('{"pot_delay": 0.1}')
    rc = main(["simulate", "--scenario", "motor_encoder", "--params", str(tmp_path / "rig.json"),
               "--out", str(tmp_path / "out"), "--fmus", str(tmp_path / "fmus")])
    err = capsys.readouterr().err
    assert rc == 2 and "rig.json" in err and "pot_delay 0.1 s is 100 control periods" in err
    assert "Traceback" not in err and not (tmp_path / "fmus").exists()
