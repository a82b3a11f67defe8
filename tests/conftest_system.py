"""Fixtures for the coupled-system tests (imported by test_system_fmu.py, test_libcosim.py):
the supervisor FMU (the real one when rfdi_fmu/rfdi_supervisor_slave.py exists, else a
stand-in with its interface), the fault source, all built once per session."""
from pathlib import Path

import pytest
from pythonfmu.builder import FmuBuilder

ROOT = Path(__file__).resolve().parent.parent
REAL_SUPERVISOR = ROOT / "rfdi_fmu" / "rfdi_supervisor_slave.py"
STANDIN = Path(__file__).parent / "standin_supervisor.py"


@pytest.fixture(scope="session")
def standin_fmu(fmu_dir) -> Path:
    return Path(FmuBuilder.build_FMU(STANDIN, dest=fmu_dir))


@pytest.fixture(scope="session")
def real_supervisor_fmu(fmu_dir) -> Path:
    if not REAL_SUPERVISOR.exists():
        pytest.skip(f"the real supervisor is not there yet ({REAL_SUPERVISOR.relative_to(ROOT)} is absent)")
    from fmus.build import build_supervisor
    return build_supervisor(fmu_dir)


@pytest.fixture(scope="session")
def supervisor_fmu(request) -> Path:
    """The real supervisor if its slave exists, else the stand-in."""
    return request.getfixturevalue("real_supervisor_fmu" if REAL_SUPERVISOR.exists() else "standin_fmu")


@pytest.fixture(scope="session")
def fault_source_fmu(fmu_dir) -> Path:
    from fmus.system_fmu import build_fault_source
    return build_fault_source(fmu_dir)


@pytest.fixture(scope="session")
def system_fmu(fmu_dir, plant_fmu, supervisor_fmu) -> Path:
    from apvsea.system import build_apvsea_system_fmu
    return build_apvsea_system_fmu(fmu_dir, plant_fmu, supervisor_fmu)
