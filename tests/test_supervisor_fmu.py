"""The supervisor FMU: fmpy validate, and a stand-alone run on recorded sensor data with
``fmpy simulate --input-file`` that switches mode like the in-process supervisor."""
import contextlib
import io

import numpy as np
import pytest
from fmpy import read_csv
from pythonfmu.builder import FmuBuilder

from plant_model.faults import COMPONENTS
from tests.conftest import ROOT, fmpy_cli
from tests.test_supervisor_loop import closed_loop


@pytest.fixture(scope="module")
def supervisor_fmu(tmp_path_factory):
    dest = tmp_path_factory.mktemp("supervisor_fmu")
    with contextlib.redirect_stdout(io.StringIO()):
        out = FmuBuilder.build_FMU(ROOT / "rfdi_fmu" / "rfdi_supervisor_slave.py", dest=dest,
                                   project_files=[ROOT / "rfdi_fmu", ROOT / "plant_model"])
    return out


def test_fmpy_validate_reports_no_problems(supervisor_fmu):
    r = fmpy_cli("validate", str(supervisor_fmu))
    assert r.returncode == 0 and "No problems found" in r.stdout, r.stdout + r.stderr


def test_variables_follow_the_design(supervisor_fmu):
    from fmpy import read_model_description
    md = read_model_description(str(supervisor_fmu))
    var = {v.name: v for v in md.modelVariables}
    assert [n for n, v in var.items() if v.causality == "input"] == ["theta_m", "theta_o", "x", "theta_ref",
                                                                               "tau_applied", "command"]
    for n in ["tau_m", "r1", "r4", "thr1", "thr4", "doubt1", "cusum4"]:
        assert var[n].causality == "output" and var[n].type == "Real"
    for n in ["mode", "isolated", "candidates", "alarm1", "alarm4"]:
        assert var[n].causality == "output" and var[n].type == "Integer"
    for n in ["J_m", "b_m", "beta", "alpha", "k", "b", "I_o", "b_o", "W", "l_c", "enc_m_cpr", "pot_noise",
              "policy", "monitor_only", "change_test", "control_period", "delta_k", "tau_h_max", "doubt_limit", "cusum_h", "kp_x", "ref_amplitude"]:
        assert var[n].causality == "parameter", n


@pytest.mark.parametrize("component,t_fault,mode", [("link_encoder", 3.2, 1), ("cable", 3.2, 2)])
def test_runs_alone_on_recorded_sensor_data(supervisor_fmu, tmp_path, component, t_fault, mode):
    sup, rec = closed_loop(component, t_fault, 1, stop=4.0)
    lines = ["time,theta_m,theta_o,x,theta_ref"] + [
        f"{r['time']:.3f},{r['theta_m']:.17g},{r['theta_o']:.17g},{r['x']:.17g},{r['theta_ref']:.17g}" for r in rec]
    (tmp_path / "in.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.csv"
    r = fmpy_cli("simulate", str(supervisor_fmu), "--input-file", str(tmp_path / "in.csv"),
                 "--output-file", str(out), "--stop-time", "3.999", "--step-size", "0.001",
                 "--output-interval", "0.001")
    assert r.returncode == 0, r.stdout + r.stderr
    res = read_csv(str(out))
    assert res["mode"][res["time"] < t_fault].max() == 0
    assert res["mode"][-1] == mode and res["isolated"][-1] == COMPONENTS.index(component) + 1
    switch = res["time"][np.argmax(res["mode"] > 0)]
    assert 0.0 < switch - t_fault < 0.2
    # the same decisions as the in-process supervisor (same inputs, deterministic)
    assert switch == pytest.approx(sup.switch_time + 1e-3, abs=1.5e-3)
