"""The user's main path as a whole process: ``fmpy simulate APVSEA_System.fmu --stop-time 10
--output-interval 0.001`` against a libcosim process driving the two pythonfmu FMUs.

Rows (each one OS process, timed from ``fork`` to exit: interpreter start-up, imports, FMU
extraction, instantiation, the 10 000 steps of 1 ms and recording included):

- ``fmpy_system_compiled``: the command above on the System FMU as ``apvsea build`` makes it
  (the compiled pair inside: ``APVSEA_Plant_ME.fmu`` + ``RFDI_Supervisor_C.fmu``);
- ``fmpy_system_pythonfmu``: the same command on a System FMU with the pythonfmu pair inside
  (``APVSEA_Plant.fmu`` + ``RFDI_Supervisor.fmu``; the fallback without a C compiler);
- ``libcosim_pythonfmu_pair``: a Python process running libcosim (libcosimpy, as
  ``tests/test_libcosim.py`` does: :func:`cosim.libcosim.simulate_libcosim`) on the
  pythonfmu pair for 10 s at 1 ms, a time-series observer on every output;
- ``fmpy_system_compiled_10ms``: the first command with ``--output-interval 0.01``: 1000 host
  doSteps of 10 inner steps each (the inner steps of one doStep are one call of the C step
  loop: :meth:`cosim.Execution.advance`);
- ``*_startup``: the same processes for one step of 1 ms (what is not the steps);
- ``baseline_*`` (with ``--baseline DIR``): the two compiled-pair commands on ``DIR``'s
  ``APVSEA_System.fmu`` (built by another commit), in the same rounds, for a before / after;
- ``python_fmpy_imports``: ``python -c "import fmpy.cli, fmpy.simulation"``, the floor of any
  ``fmpy`` process.

Wall time and CPU time (user + system, of the process and its children, from ``wait4``),
best of N interleaved rounds (default 5; each round in its own shuffled order, seeded by its
number), so that the machine's other load hits every row alike; the ratios come from the same run.  Before timing, one untimed run of each System FMU
(fmpy's API) checks that the compiled pair inside gives the pythonfmu pair's outputs bit for
bit.

Run: ``python benchmarks/bench_system_fmu.py [--repeat N] [--fmus DIR] [--baseline DIR]`` (default: build
everything into a temporary folder); writes ``benchmarks/results_system_fmu.json``.  Never
a timed test.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import random
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

STOP, H = 10.0, 1e-3
N = round(STOP / H)

LIBCOSIM = """
import sys
from apvsea.system import coupled_system, defaults_for
from cosim.libcosim import simulate_libcosim
plant, sup, stop = sys.argv[1], sys.argv[2], float(sys.argv[3])
result = simulate_libcosim(coupled_system(plant, sup, parameters=defaults_for(sup)), stop)
assert len(result) == round(stop / 1e-3) + 1, len(result)
"""


def fmpy_command() -> str:
    """The ``fmpy`` console script of this interpreter's environment."""
    here = Path(sys.executable).parent / "fmpy"
    found = str(here) if here.exists() else shutil.which("fmpy")
    if not found:
        raise SystemExit("no `fmpy` command next to this interpreter or on PATH")
    return found


def timed(cmd: list[str], env=None) -> tuple[float, float]:
    """(wall [s], CPU user + system [s]) of one process ``cmd``; SystemExit if it fails."""
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited with {proc.returncode}:\n{err[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime


def build(dest: Path) -> dict[str, Path]:
    """Every FMU into ``dest`` (``apvsea build``), and a System FMU with the pythonfmu pair
    inside into ``dest/pythonfmu_inside``."""
    from fmpy import read_model_description
    from apvsea.build import build_all
    from apvsea.system import build_apvsea_system_fmu
    build_all(dest)
    description = read_model_description(str(dest / "APVSEA_System.fmu")).description or ""
    if "(compiled)" not in description:
        raise SystemExit(f"the System FMU does not run the compiled pair: {description}")
    build_apvsea_system_fmu(dest / "pythonfmu_inside", dest / "APVSEA_Plant.fmu", dest / "RFDI_Supervisor.fmu")
    return paths(dest)


def paths(d: Path) -> dict[str, Path]:
    return {"compiled": d / "APVSEA_System.fmu", "pythonfmu": d / "pythonfmu_inside" / "APVSEA_System.fmu",
            "plant": d / "APVSEA_Plant.fmu", "supervisor": d / "RFDI_Supervisor.fmu"}


def check_same_outputs(fmus: dict) -> int:
    """Untimed: the System FMUs' results through fmpy's API (the CLI's code path, in this
    process) equal bit for bit, every output: the pythonfmu pair inside and the baseline's
    build (if any) against the compiled pair inside; returns the number of rows."""
    from fmpy import simulate_fmu
    a = simulate_fmu(str(fmus["compiled"]), stop_time=STOP, output_interval=H)
    assert len(a) == N + 1
    for other in ("pythonfmu", "baseline"):
        if other not in fmus:
            continue
        b = simulate_fmu(str(fmus[other]), stop_time=STOP, output_interval=H)
        assert a.dtype.names == b.dtype.names and len(a) == len(b)
        for name in a.dtype.names:
            x, y = np.asarray(a[name]), np.asarray(b[name])
            same = (np.array_equal(x.view(np.uint64), y.view(np.uint64)) if x.dtype == np.float64
                    else np.array_equal(x, y))
            assert same, f"{name}: the System FMU with the {other} differs from the compiled pair inside"
    return len(a)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--fmus", type=Path, default=None, help="a folder built by this benchmark before (reused)")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="a folder with an APVSEA_System.fmu built by another commit, timed in the same rounds")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results_system_fmu.json")
    args = ap.parse_args(argv)
    fmpy = fmpy_command()
    with tempfile.TemporaryDirectory(prefix="bench_system_fmu_") as tmp:
        tmp = Path(tmp)
        if args.fmus is not None and (args.fmus / "pythonfmu_inside" / "APVSEA_System.fmu").exists():
            fmus = paths(args.fmus)
        else:
            d = args.fmus or tmp / "fmus"
            fmus = build(d)
        if args.baseline is not None:
            fmus["baseline"] = args.baseline / "APVSEA_System.fmu"
            if not fmus["baseline"].exists():
                raise SystemExit(f"--baseline: no {fmus['baseline']}")
        rows_checked = check_same_outputs(fmus)
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))

        def fmpy_run(kind, stop, interval=H):
            return [fmpy, "simulate", str(fmus[kind]), "--stop-time", repr(stop), "--output-interval", repr(interval)]

        def libcosim_run(stop):
            return [sys.executable, "-c", LIBCOSIM, str(fmus["plant"]), str(fmus["supervisor"]), repr(stop)]

        runs = {
            "fmpy_system_compiled": fmpy_run("compiled", STOP),
            "fmpy_system_pythonfmu": fmpy_run("pythonfmu", STOP),
            "libcosim_pythonfmu_pair": libcosim_run(STOP),
            "fmpy_system_compiled_10ms": fmpy_run("compiled", STOP, 10 * H),
            "fmpy_system_compiled_startup": fmpy_run("compiled", H),
            "fmpy_system_pythonfmu_startup": fmpy_run("pythonfmu", H),
            "libcosim_pythonfmu_pair_startup": libcosim_run(H),
            "python_fmpy_imports": [sys.executable, "-c", "import fmpy.cli, fmpy.simulation"],
        }
        if args.baseline is not None:
            runs["baseline_fmpy_system_compiled"] = fmpy_run("baseline", STOP)
            runs["baseline_fmpy_system_compiled_10ms"] = fmpy_run("baseline", STOP, 10 * H)
        wall = {k: float("inf") for k in runs}
        cpu = {k: float("inf") for k in runs}
        loads = []
        for r in range(args.repeat):
            order = list(runs)
            random.Random(r).shuffle(order)    # no row always first after another's load
            for name in order:
                w, c = timed(runs[name], env)
                wall[name], cpu[name] = min(wall[name], w), min(cpu[name], c)
            loads.append(os.getloadavg()[0])
    lib = "libcosim_pythonfmu_pair"
    ratios = {f"{k} / {lib}": {"wall": wall[k] / wall[lib], "cpu": cpu[k] / cpu[lib]}
              for k in ("fmpy_system_compiled", "fmpy_system_pythonfmu")}
    per_step = {k: {"wall": (wall[k] - wall[f"{k}_startup"]) / (N - 1), "cpu": (cpu[k] - cpu[f"{k}_startup"]) / (N - 1)}
                for k in ("fmpy_system_compiled", "fmpy_system_pythonfmu", lib)}
    for k in ("fmpy_system_compiled", "fmpy_system_compiled_10ms"):
        if f"baseline_{k}" in wall:
            ratios[f"{k} / baseline_{k}"] = {"wall": wall[k] / wall[f"baseline_{k}"], "cpu": cpu[k] / cpu[f"baseline_{k}"]}
    per_step["fmpy_system_compiled_10ms"] = {      # per inner step; the start-up of the 1 ms command
        x: (d["fmpy_system_compiled_10ms"] - d["fmpy_system_compiled_startup"]) / (N - 1)
        for x, d in (("wall", wall), ("cpu", cpu))}
    result = {"command": "fmpy simulate APVSEA_System.fmu --stop-time 10 --output-interval 0.001",
              "stop_time_s": STOP, "step_s": H, "steps": N, "repeat": args.repeat,
              "load_average_1min_per_round": loads, "cpus": os.cpu_count(),
              "python": platform.python_version(), "machine": platform.machine(),
              "outputs_bit_equal_rows": rows_checked,
              "best_wall_s": wall, "best_cpu_s": cpu, "seconds_per_step_after_startup": per_step,
              "ratios": ratios, "target": {"fmpy_system_compiled / libcosim_pythonfmu_pair <=": 0.5}}
    print(f"{'process':<34}{'wall s':>9}{'cpu s':>9}")
    for k in runs:
        print(f"{k:<34}{wall[k]:>9.3f}{cpu[k]:>9.3f}")
    for k, v in per_step.items():
        print(f"{'  per step ' + k:<34}{v['wall'] * 1e6:>8.1f}u{v['cpu'] * 1e6:>8.1f}u")
    for k, v in ratios.items():
        print(f"{k:<58} wall {v['wall']:.3f}  cpu {v['cpu']:.3f}")
    print(f"load average (1 min) per round: {', '.join(f'{x:.1f}' for x in loads)}")
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
