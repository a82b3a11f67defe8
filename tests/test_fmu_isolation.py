"""Our pythonfmu FMUs run their own bundled code, whatever the host process has imported.

pythonfmu imports an FMU's Python code through the host's ``sys.path`` / ``sys.modules``
(:mod:`fmus.isolate`).  Here a host first imports decoy packages named ``plant_model`` and
``rfdi_fmu`` (which break anything that uses them), then runs the plant and the supervisor
FMUs with fmpy: the results must be those of a clean process, bit for bit.  Also: two plant
FMUs built from different sources, loaded into one process, each run their own physics.
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus.build import SOURCES, is_fresh, stale
from fmus.isolate import rewrite_imports, source_tag
from tests.conftest_system import real_supervisor_fmu  # noqa: F401  (fixture)

ROOT = Path(__file__).resolve().parent.parent

RUN = textwrap.dedent("""
    import json, sys
    import numpy as np
    from fmpy import simulate_fmu
    plant, supervisor, out = sys.argv[1:4]
    res = {}
    r = simulate_fmu(plant, stop_time=0.2, step_size=1e-3, output_interval=1e-3,
                     start_values={"theta_o_start": 0.3, "backlash": 0.004}, output=["theta_m_true", "x_true"])
    res["plant"] = [float(v) for v in r["x_true"]] + [float(v) for v in r["theta_m_true"]]
    r = simulate_fmu(supervisor, stop_time=0.2, step_size=1e-3, output_interval=1e-3,
                     start_values={"ref_internal": 1}, output=["tau_m", "r1"])
    res["supervisor"] = [float(v) for v in r["tau_m"]] + [float(v) for v in r["r1"]]
    json.dump(res, open(out, "w"))
""")

DECOY = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv.pop(1))
    import common, plant_model, rfdi_fmu              # the decoys, now in sys.modules
    assert common.DECOY and plant_model.DECOY and rfdi_fmu.DECOY
""")


def _decoys(folder: Path) -> Path:
    for name in ("common", "plant_model", "rfdi_fmu"):
        pkg = folder / name
        pkg.mkdir(parents=True)
        (pkg / "__init__.py").write_text("DECOY = True\n")
        for mod in ("plant", "parameters", "faults", "names", "slave_table", "sensors", "supervisor", "settings",
                    "residuals"):
            (pkg / f"{mod}.py").write_text(f"raise ImportError('decoy {name}.{mod} imported by an FMU')\n")
    return folder


def _run(tmp: Path, plant: Path, supervisor: Path, decoy: Path | None = None) -> dict:
    out = tmp / ("decoy.json" if decoy else "clean.json")
    code = (DECOY if decoy else "") + RUN
    args = [sys.executable, "-c", code] + ([str(decoy)] if decoy else []) + [str(plant), str(supervisor), str(out)]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(out.read_text())


def test_fmus_ignore_the_hosts_packages_of_the_same_name(tmp_path, plant_fmu, real_supervisor_fmu):
    clean = _run(tmp_path, plant_fmu, real_supervisor_fmu)
    decoyed = _run(tmp_path, plant_fmu, real_supervisor_fmu, _decoys(tmp_path / "decoys"))
    assert decoyed == clean
    assert np.ptp(clean["plant"]) > 0 and np.ptp(clean["supervisor"]) > 0


def test_the_bundled_packages_carry_the_source_tag(plant_fmu):
    with zipfile.ZipFile(plant_fmu) as z:
        names = z.namelist()
        module = z.read("resources/slavemodule.txt").decode().strip()
    script, packages = SOURCES["APVSEA_Plant.fmu"]
    tag = source_tag(script, packages)
    assert module == f"apvsea_plant_slave_{tag}"
    assert f"resources/plant_model_{tag}/plant.py" in names
    assert f"resources/common_{tag}/names.py" in names
    assert not any(n.startswith(("resources/plant_model/", "resources/common/")) for n in names)
    assert is_fresh(plant_fmu)                        # how the CLI tells a stale FMU


def test_an_fmu_from_other_sources_is_stale(tmp_path, plant_fmu):
    old = tmp_path / "APVSEA_Plant.fmu"
    with zipfile.ZipFile(plant_fmu) as src, zipfile.ZipFile(old, "w") as dst:
        for item in src.infolist():
            name = item.filename
            if name.startswith("resources/apvsea_plant_slave_"):
                name = "resources/apvsea_plant_slave_0000000000.py"
            dst.writestr(name, src.read(item))
    assert not is_fresh(old) and stale(tmp_path) == ["APVSEA_Plant.fmu", "RFDI_Supervisor.fmu"]


def test_two_plant_fmus_from_different_sources_run_side_by_side(tmp_path):
    """A copy of plant_model whose default motor inertia is doubled: built next to the real
    one, both loaded in this very process (which has imported the real plant_model too)."""
    from fmpy import simulate_fmu
    from fmus.isolate import build_fmu
    src = tmp_path / "src" / "plant_model"
    import shutil
    shutil.copytree(ROOT / "plant_model", src, ignore=shutil.ignore_patterns("__pycache__"))
    params = src / "parameters.py"
    text = params.read_text()
    assert '_P("J_m", "kg m^2", 4.0e-5,' in text
    params.write_text(text.replace('_P("J_m", "kg m^2", 4.0e-5,', '_P("J_m", "kg m^2", 8.0e-5,'))
    heavy = build_fmu(src / "apvsea_plant_slave.py", [src], tmp_path / "heavy")
    normal = build_fmu(ROOT / "plant_model" / "apvsea_plant_slave.py", [ROOT / "plant_model"], tmp_path / "normal")
    u = np.array([(0.0, 0.01), (0.1, 0.01)], dtype=[("time", "f8"), ("tau_m", "f8")])
    runs = {}
    for name, fmu in (("normal", normal), ("heavy", heavy), ("normal_again", normal)):
        r = simulate_fmu(str(fmu), stop_time=0.1, step_size=1e-3, output_interval=1e-3, input=u,
                         output=["theta_m_true"], start_values={"pot_noise": 0.0})
        runs[name] = r["theta_m_true"]
    np.testing.assert_array_equal(runs["normal"], runs["normal_again"])
    assert abs(runs["heavy"][-1]) < 0.8 * abs(runs["normal"][-1])       # twice the inertia: slower


def test_rewrite_imports_renames_only_import_statements_of_the_staged_packages():
    names = {"plant_model": "plant_model_abc", "cosim": "cosim_abc"}
    src = ("from plant_model.plant import X\nimport plant_model\n    from cosim import System\n"
           "import plant_models\nfrom rfdi_fmu import y\nx = 'plant_model'\nfrom . import z\n"
           "import plant_model.parameters as P\n")
    assert rewrite_imports(src, names) == (
        "from plant_model_abc.plant import X\nimport plant_model_abc\n    from cosim_abc import System\n"
        "import plant_models\nfrom rfdi_fmu import y\nx = 'plant_model'\nfrom . import z\n"
        "import plant_model_abc.parameters as P\n")


@pytest.mark.parametrize("pkg", ["plant_model", "rfdi_fmu", "cosim"])
def test_no_bundled_module_imports_a_staged_package_by_another_route(pkg):
    """``importlib`` / ``__import__`` by name would bypass the rewrite."""
    for f in (ROOT / pkg).rglob("*.py"):
        text = f.read_text()
        assert "import_module(" not in text and "__import__(" not in text, f
