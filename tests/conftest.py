"""Shared fixtures: FMUs are built once per test session into a temporary folder."""
import os
import subprocess
import sys

# One BLAS thread per test process (set before numpy is first imported; worker processes
# inherit it): the suite runs diagnoses two processes at a time on a 2-core machine, and
# OpenBLAS's own threads on top made the fits' SVDs about 10x slower in wall time (measured).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fmus")


@pytest.fixture(scope="session")
def plant_fmu(fmu_dir) -> Path:
    from fmus.build import build_plant
    return build_plant(fmu_dir)


@pytest.fixture(scope="session")
def all_fmus(tmp_path_factory) -> list[Path]:
    """Every artefact `apvsea build` writes (the paths ``build_all`` returned), built once per
    test run into a folder of its own that the pytest-xdist workers share (:func:`_shared_dir`):
    the first worker to get here builds it under a lock (``flock``; its warnings, e.g. a
    compiled FMU skipped, are that worker's) and records the list, the others take that list
    (was one ``build_all`` per worker: about 12 s of CPU each).  Nothing writes into the folder
    afterwards: the tests read the FMUs or copy them; a command given the folder finds them
    fresh and builds nothing."""
    import fcntl
    import json
    folder = _shared_dir(tmp_path_factory) / "all"
    folder.mkdir(exist_ok=True)
    listing = folder / ".all_fmus.json"
    with open(folder / ".all_fmus.lock", "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not listing.exists():
                from apvsea.build import build_all
                names = [str(Path(p).relative_to(folder)) for p in build_all(folder)]
                tmp = folder / f".all_fmus.{os.getpid()}.json"
                tmp.write_text(json.dumps(names))
                os.replace(tmp, listing)
            names = json.loads(listing.read_text())
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return [folder / n for n in names]


# ------------------------------------------------- the pythonfmu pair's scenario runs, shared
def _shared_dir(tmp_path_factory) -> Path:
    """A folder shared by this test run's pytest-xdist workers (one run: xdist's
    ``PYTEST_XDIST_TESTRUNUID``), else this session's own."""
    uid = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    base = tmp_path_factory.getbasetemp()
    folder = base.parent / f"shared-{uid}" if uid and os.environ.get("PYTEST_XDIST_WORKER") else base / "shared"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture(scope="session")
def pair_runs(tmp_path_factory):
    """``pair_runs(names)`` -> {name: the recorded array of ``apvsea.run.run(scenario,
    folder, progress=False)``} for scenarios of ``apvsea.scenarios.all_scenarios()`` on the
    pythonfmu pair (APVSEA_Plant.fmu + RFDI_Supervisor.fmu built from today's sources).

    Several modules compare against these runs (test_scenarios, test_supervisor_c_fmu,
    test_me_fmu); each run is deterministic, so it is computed once per test run, by
    whichever worker gets to it first, and saved (``np.save``: the same bits) into a folder
    the workers share: per scenario a lock (``flock``; a worker holding it computes the run)
    and the ``.npy`` written aside and renamed.  A worker skips a scenario whose lock another
    holds, computes the others, then waits for the rest."""
    import fcntl

    import numpy as np
    folder = _shared_dir(tmp_path_factory) / "pythonfmu_pair"
    folder.mkdir(exist_ok=True)
    with open(folder / ".fmus.lock", "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / ".built").exists():
            from fmus.build import build_plant, build_supervisor
            build_plant(folder)
            build_supervisor(folder)
            (folder / ".built").touch()
        fcntl.flock(lock, fcntl.LOCK_UN)

    def one(name: str, wait: bool):
        """The run of ``name``: loaded, or computed under its lock; None if another worker
        holds the lock and ``wait`` is false."""
        done = folder / f"{name}.npy"
        if done.exists():
            return np.load(done)
        with open(folder / f".{name}.lock", "a+") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            except BlockingIOError:
                return None
            try:
                if done.exists():
                    return np.load(done)
                from apvsea.run import run
                from apvsea.scenarios import all_scenarios
                sc = next(s for s in all_scenarios() if s.name == name)
                result = run(sc, folder, progress=False)
                tmp = folder / f".{name}.{os.getpid()}.npy"
                np.save(tmp, result, allow_pickle=False)
                os.replace(tmp, done)
                return result
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    def get(names) -> dict:
        out, pending = {}, list(names)
        while pending:
            for name in list(pending):                 # what no other worker is computing
                r = one(name, wait=False)
                if r is not None:
                    out[name] = r
                    pending.remove(name)
            if pending:                                # the rest: wait for the first of them
                out[pending[0]] = one(pending[0], wait=True)
                pending.pop(0)
        return {n: out[n] for n in names}
    get.folder = folder                                # the pair's FMUs
    return get


def assert_same_bits(actual, expected, err_msg: str = "") -> None:
    """Two arrays equal bit for bit: floats compared by their 64 bits (-0.0 is not 0.0, which
    ``np.testing.assert_array_equal`` would accept), other types by value."""
    import numpy as np
    a, b = np.asarray(actual), np.asarray(expected)
    assert a.shape == b.shape, f"{err_msg}: shapes {a.shape} and {b.shape}"
    if a.dtype.kind == "f" or b.dtype.kind == "f":
        a, b = a.astype(np.float64), b.astype(np.float64)
        differ = a.view(np.uint64) != b.view(np.uint64)
        assert not differ.any(), (f"{err_msg}: {int(differ.sum())} of {a.size} values differ in their bits, "
                                  f"first at {int(np.flatnonzero(differ.ravel())[0])}: "
                                  f"{a.ravel()[differ.ravel()][:3]!r} vs {b.ravel()[differ.ravel()][:3]!r}")
    else:
        np.testing.assert_array_equal(a, b, err_msg=err_msg)


# ------------------------------------------------------------- fmpy's process-wide log proxy
# fmpy formats an FMU's variadic log message in a native proxy that forwards to ONE
# process-wide Python callback: the last one given to `fmpy.logging.addLoggerProxy`.
# `fmpy.simulate_fmu(..., logger=f)` registers a callback that lives only during that call,
# so afterwards the proxy points at freed memory, and the next FMU in the same process that
# logs through fmpy's default callbacks crashes it (seen: a segfault of a pytest-xdist worker
# in fmi2Instantiate of a wrong-GUID test, after test_me_fmu's logger test had run in the
# same worker).  After every test the proxy is pointed back at a callback that lives as long
# as the process.
def _print_log(env, instance, status, category, message):
    from fmpy.fmi1 import printLogMessage
    printLogMessage(env, instance, status, category, message)


_LIVE = {}


@pytest.fixture(autouse=True)
def _fmpy_log_proxy_stays_alive():
    yield
    if "fmpy" not in sys.modules:
        return
    from ctypes import byref
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy
    if not _LIVE:
        _LIVE["logger"] = fmi2CallbackLoggerTYPE(_print_log)        # lives as long as the process
        _LIVE["callbacks"] = fmi2CallbackFunctions()
    _LIVE["callbacks"].logger = _LIVE["logger"]
    addLoggerProxy(byref(_LIVE["callbacks"]))


def fmpy_cli(*args: str) -> subprocess.CompletedProcess:
    """Run fmpy's own command line (``python -m fmpy.cli``) in this interpreter."""
    return subprocess.run([sys.executable, "-m", "fmpy.cli", *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


#: Bound [s] on the CPU time (user + system) a command spends after SIGINT.  The step loops
#: check the flag every 64 steps (about 5 ms), then the rows are written (about 2.5 us per
#: value: ~1.5 s for 10 s of a run's 60 columns) and the interpreter ends.  CPU time, not wall
#: time: on a loaded 2-core machine the wall time is several times longer and says nothing of
#: the command (a wall bound of 10 s flaked at 15 s under a load average of 10); an ignored
#: SIGINT would run on for minutes.
SIGINT_CPU_BOUND = 10.0


def cpu_seconds_after_sigint(p: subprocess.Popen, timeout: float = 120.0) -> tuple[float, str, str]:
    """Send SIGINT to ``p``, wait for it; return (CPU time [s] it spent after the signal, stdout,
    stderr).  The CPU time so far is read from ``/proc/<pid>/stat`` at the signal, the total
    from this process's children's resource usage once ``p`` is reaped (Linux)."""
    import resource
    import signal
    fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
    before = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=timeout)
    done = resource.getrusage(resource.RUSAGE_CHILDREN)
    total = (done.ru_utime + done.ru_stime) - (children.ru_utime + children.ru_stime)
    return total - before, out, err


# ---------------------------------------------------------------------------- the slow marker
#: Fixtures that build FMUs (several seconds each) or run co-simulations: a test using one
#: is slow.
FMU_FIXTURES = {"fmu_dir", "plant_fmu", "supervisor_fmu", "real_supervisor_fmu", "standin_fmu",
                "fault_source_fmu", "system_fmu", "all_fmus", "me_fmu", "axis_fmu", "system_fmus", "runs",
                "pair_runs"}
#: Modules whose every test runs a diagnosis, a campaign, another master or a compiler.
SLOW_MODULES = {"test_diagnose_apvsea", "test_diagnose_cost", "test_diagnose_axis", "test_diagnose_conventions", "test_campaign", "test_libcosim", "test_me_fmu",
                "test_fmu_compliance", "test_fmu_isolation", "test_scenarios", "test_calibrate", "test_effects",
                "test_axis_fmu", "test_plant_fmu", "test_system_fmu", "test_supervisor_fmu",
                "test_supervisor_c_core", "test_pyc", "test_supervisor_c_fmu"}


#: Single tests that run a closed loop for seconds, start interpreters, compile or run the generators.
SLOW_TESTS = {"test_run_time_imports_neither_codegen_nor_sympy", "test_generated_files_are_up_to_date",
              "test_held_link_no_alarm_without_fault", "test_compiled_plant_guid_is_stable_follows_its_sources_and_is_checked",
              "test_three_concurrent_simulates_after_a_source_change_build_once"}


def pytest_collection_modifyitems(config, items):
    """Mark as ``slow`` every test of :data:`SLOW_MODULES` and every test using an FMU fixture;
    ``pytest -m "not slow"`` then runs the unit tests of the cores (README)."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1]
        if (module in SLOW_MODULES or item.originalname in SLOW_TESTS
                or FMU_FIXTURES & set(getattr(item, "fixturenames", ()))):
            item.add_marker(pytest.mark.slow)
