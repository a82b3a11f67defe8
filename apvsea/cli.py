"""The ``apvsea`` command line.

    apvsea build [--out DIR]                 build the FMUs into fmus/ (or DIR)
    apvsea plant [--stop-time T] --out DIR   run the plant FMU alone on an open-loop test input
    apvsea scenarios                         list the paper's fault scenarios
    apvsea simulate --scenario NAME|all [--stop-time T] [--out DIR] [--params RIG.json] [--compiled]
                                             co-simulate plant + supervisor with our master
    apvsea campaign --runs N [--workers K] [--seed S] [--dask ADDRESS] [--conditions A,B] [--compiled] --out DIR
                                             Monte Carlo fault campaign, metrics per policy and condition
    apvsea soak --hours H [--run-length L] [--workers K] [--seed S] [--compiled] --out DIR
                                             fault-free runs: false alarms per hour and their 95 % bound
    apvsea diagnose DATA.csv ... --out DIR   measured data: what the simulation gets wrong

Every failure the user can cause (bad option, bad parameter, bad file, FMU error: the
project's own error types, :data:`USER_ERRORS`) ends with a one-line message on stderr and
exit status 2; anything else is a bug and shows its traceback.  Numeric options are checked
(finite, in range) when parsed.  A run that would record more than the observer's memory
bound is refused before it starts, with the memory it would need (results are kept in
memory, not streamed).  SIGINT stops any command within a second and keeps what was
computed: ``simulate`` writes the rows until then, ``campaign`` and ``soak`` keep their completed runs
for ``--resume``; exit status 130.  Subcommands import what they need when they run (lazy
dispatch).
"""
from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
from pathlib import Path


from cosim import (Interrupted, RecordLimitError, SimulationError, clear_interrupt, interrupt_watched,
                   request_interrupt)
from fmus.isolate import CorruptFMUError
from discrepancy import DataError
from fmus.build_me import BuildError
from plant_model.parameters import ParameterError
from plant_model.plant import InputError


class UserError(Exception):
    """A problem with what the user asked for; printed as one line."""


USER_ERRORS = (UserError, ParameterError, InputError, DataError, SimulationError, BuildError,
               RecordLimitError, CorruptFMUError, FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError)
"""What a user can cause: reported in one line with exit status 2."""


MAX_RUNS = 10**7
MAX_WORKERS = 1024
MAX_SOAK_HOURS = 1e5
INTERRUPTED = 130
"""Exit status after SIGINT (128 + 2, as shells report it)."""


def _number(low: float, high: float = math.inf, low_open: bool = False, integer: bool = False, unit: str = ""):
    """argparse type: a finite number (an integer if ``integer``) in ``[low, high]``
    (``(low, high]`` if ``low_open``)."""
    def parse(text: str):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if integer else 'a number'}") from None
        if not math.isfinite(value) or value < low or (low_open and value == low) or value > high:
            lo = "(" if low_open else "["
            u = f" {unit}" if unit else ""
            raise argparse.ArgumentTypeError(f"{text} is not a finite number in {lo}{low:g}, {high:g}]{u}")
        return value
    return parse


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line (``apvsea: error: argument --x: ...``), exit status 2."""

    def error(self, message):
        self.exit(2, f"apvsea: error: {message} (see `{self.prog} --help`)\n")


def _check_fmus(folder: Path, names) -> None:
    """:class:`CorruptFMUError` naming the first FMU of ``names`` in ``folder`` that is not a
    complete archive (a truncated or foreign file)."""
    from fmus.isolate import check_fmu_file
    for n in names:
        if (Path(folder) / n).exists():
            check_fmu_file(Path(folder) / n)


def _cmd_build(args) -> int:
    from apvsea.build import build_all
    for path in build_all(Path(args.out)):
        print(f"wrote {path}")
    return 0


def _cmd_plant(args) -> int:
    from apvsea import plant_run
    out = Path(args.out)
    if Path(args.fmu).exists():
        from fmus.isolate import check_fmu_file
        check_fmu_file(Path(args.fmu))
    from cosim.observer import MAX_RECORD_BYTES
    need = (args.stop_time / 1e-3 + 1) * 8 * 32        # input and result rows of fmpy's run
    if need > MAX_RECORD_BYTES:
        raise RecordLimitError(f"--stop-time {args.stop_time:g} s needs about {need / 2**30:.3g} GiB of "
                               f"results, more than the bound of {MAX_RECORD_BYTES / 2**30:.3g} GiB")
    params = _read_params(args.params)
    result = plant_run.run_plant_fmu(Path(args.fmu), stop_time=args.stop_time, params=params,
                                     fault=args.fault, fault_time=args.fault_time)
    for path in plant_run.write_outputs(result, out):
        print(f"wrote {path}")
    return 0


def _fmu_dir(path: str, compiled: bool = False) -> Path:
    """The FMU folder, (re)building the FMUs first if one is missing or was built from other
    sources than these (an old FMU runs its own old code: its packages are bundled under
    tagged names, :mod:`fmus.isolate`, and the tag is read back from the FMU; a compiled one
    carries the content hash of its sources as its GUID).  ``compiled``: the compiled pair
    is needed too; :class:`UserError` if it cannot be built, saying why."""
    from apvsea.build import build_all
    from apvsea.system import COMPILED_PAIR, PAIR
    from fmus.build import stale
    from fmus.build_sup_c import core_complete
    from fmus.isolate import build_lock
    if compiled and not core_complete():
        raise UserError("--compiled: RFDI_Supervisor_C.fmu cannot be built yet: the generated supervisor core's "
                        "Supervisor_step is a placeholder (SUPERVISOR_STEP_COMPLETE 0 in "
                        "fmus/sup_c/rfdi_core_generated.h, see fmus/sup_c/README.md); run without --compiled "
                        "for the pythonfmu pair")
    d = Path(path)
    names = PAIR + (COMPILED_PAIR if compiled else ())
    with build_lock(d):                  # concurrent commands: one builds, the others wait
        old = stale(d, names)
        if old:
            print(f"building the FMUs into {d} ({', '.join(old)} missing or built from other sources)",
                  file=sys.stderr)
            build_all(d)
        missing = stale(d, names)
    if missing:
        raise UserError(f"{', '.join(missing)} could not be built (see the warnings above)"
                        + ("; run without --compiled for the pythonfmu pair" if compiled else ""))
    _check_fmus(d, names)
    return d


def _cmd_scenarios(args) -> int:
    from apvsea.scenarios import all_scenarios
    for s in all_scenarios():
        print(f"{s.name:24s} {s.description}  [{s.paper}]")
    return 0


def _cmd_simulate(args) -> int:
    from apvsea import run as run_scenario
    from apvsea.scenarios import all_scenarios
    catalog = {s.name: s for s in all_scenarios()}
    names = list(catalog) if args.scenario == "all" else [args.scenario]
    for n in names:
        if n not in catalog:
            raise UserError(f"unknown scenario {n!r}; `apvsea scenarios` lists them")
    params = _read_params(args.params)
    fmu_dir = _fmu_dir(args.fmus, args.compiled)
    out = Path(args.out)
    rows, fig14 = [], {}
    for n in names:
        where = out / n if len(names) > 1 else out
        try:
            result = run_scenario.run(catalog[n], fmu_dir, args.stop_time, rig=params, compiled=args.compiled)
        except Interrupted as e:
            if e.result is not None and len(e.result):
                # the rows only: drawing the figures would take seconds the user did not ask for
                _, paths = run_scenario.write(e.result, catalog[n], where, figures=False)
                print(f"apvsea: interrupted at t = {e.time:.3f} s; the rows until then: "
                      + ", ".join(map(str, paths)) + " (no figures)", file=sys.stderr)
            else:
                print("apvsea: interrupted before the first step", file=sys.stderr)
            return INTERRUPTED
        summary, paths = run_scenario.write(result, catalog[n], where)
        rows.append(summary)
        if n.startswith("fig14_"):
            fig14[n[len("fig14_"):]] = result
        if len(names) == 1:
            for p in paths:
                print(f"wrote {p}")
    if len(names) > 1:
        keys = ("scenario", "fault", "fault_time", "detected_at", "isolated", "mode", "mode_switch_at",
                "false_alarms")
        print(" | ".join(keys))
        for r in rows:
            print(" | ".join("-" if r[k] is None else f"{r[k]:.3f}" if isinstance(r[k], float) else str(r[k])
                             for k in keys))
        print(f"results in {out}/<scenario>/")
    if len(fig14) > 1:
        from apvsea.figures import plot_figure14
        print(f"wrote {plot_figure14(fig14, catalog['fig14_constant'].fault_time, out)}")
    return 0


def _run_checkpointed(specs, request: dict, args, fmu_dir: Path, policies: tuple, dask: str | None):
    """Run ``specs`` (campaign or soak) under the checkpoint of ``args.out`` (``--resume``
    continues it), with a progress line on stderr; ``(checkpoint, results)``, results None
    if interrupted (the completed runs stay in the checkpoint, a line says how to resume)."""
    import time
    from apvsea import campaign
    try:
        checkpoint = campaign.Checkpoint(Path(args.out), request, resume=args.resume)
    except ValueError as e:
        raise UserError(str(e)) from None
    if checkpoint.done:
        print(f"resuming: {len(checkpoint.done)} of {len(specs)} runs done", file=sys.stderr)
    t0 = time.monotonic()

    def progress(done, total):
        # a live bar on a terminal; otherwise a line every 10 % (logs of long runs)
        if sys.stderr.isatty() or done == total or done % max(1, total // 10) == 0:
            rate = done / max(time.monotonic() - t0, 1e-9)
            print(f"\r[{'#' * (30 * done // total):30s}] {done}/{total} runs, {rate:.2f} runs/s",
                  end="" if sys.stderr.isatty() and done < total else "\n", file=sys.stderr, flush=True)
    try:
        return checkpoint, campaign.run_campaign(specs, fmu_dir, policies, args.workers, dask, progress, checkpoint,
                                                 compiled=args.compiled)
    except Interrupted:
        checkpoint.close()
        print(f"\napvsea: interrupted; {len(checkpoint.done)} of {len(specs)} runs completed and kept in "
              f"{args.out}/checkpoint.jsonl: the same command with --resume continues", file=sys.stderr)
        return checkpoint, None


def _cmd_campaign(args) -> int:
    import time
    from apvsea import campaign
    from rfdi_fmu.settings import POLICIES
    policies = tuple(args.policies.split(",")) if args.policies else POLICIES
    for p in policies:
        if p not in POLICIES:
            raise UserError(f"unknown policy {p!r}; known: {', '.join(POLICIES)}")
    fmu_dir = _fmu_dir(args.fmus, args.compiled).resolve()
    plant = {}
    if args.pot_spikes:
        rate, amp = args.pot_spikes
        plant = {"pot_spike_rate": rate, "pot_spike_amp": amp}
    conditions = tuple(args.conditions.split(",")) if args.conditions else campaign.CONDITIONS
    masters = tuple(args.masters.split(",")) if args.masters else campaign.MASTERS
    for c in conditions:
        if c not in campaign.CONDITIONS:
            raise UserError(f"unknown operating condition {c!r}; known: {', '.join(campaign.CONDITIONS)}")
    for a in masters:
        if a not in campaign.MASTERS:
            raise UserError(f"unknown master {a!r}; known: {', '.join(campaign.MASTERS)}")
    specs = campaign.sample_runs(args.runs, args.seed, args.mismatch, plant, conditions, masters)
    request = {"runs": args.runs, "seed": args.seed, "mismatch": args.mismatch, "plant": plant,
               "policies": list(policies), "conditions": list(conditions),
               "masters": list(masters), "fmus": str(fmu_dir)} | ({"compiled": True} if args.compiled else {})
    t0 = time.monotonic()
    checkpoint, results = _run_checkpointed(specs, request, args, fmu_dir, policies, args.dask)
    if results is None:
        return INTERRUPTED
    m = campaign.metrics(results, policies)
    meta = {"runs": args.runs, "seed": args.seed, "workers": args.workers, "mismatch": args.mismatch, "plant": plant,
            "policies": list(policies), "conditions": list(conditions), "masters": list(masters),
            "compiled": args.compiled,
            "default_policy": POLICIES[3] if POLICIES[3] in policies else policies[0],
            "wall_s": time.monotonic() - t0}
    paths = campaign.write_report(results, m, Path(args.out), meta)
    checkpoint.finish()
    print(campaign.table(m))
    print(campaign.condition_table(m[meta["default_policy"]]))
    for p in paths:
        print(f"wrote {p}")
    return 0


def _cmd_soak(args) -> int:
    import time
    from apvsea import campaign, soak
    from rfdi_fmu.settings import POLICIES
    policy = POLICIES[3]
    fmu_dir = _fmu_dir(args.fmus, args.compiled).resolve()
    try:
        specs = soak.soak_runs(args.hours, args.seed, args.run_length)
    except ValueError as e:
        raise UserError(str(e)) from None
    request = {"soak": True, "hours": args.hours, "seed": args.seed, "run_length": args.run_length,
               "policy": policy, "fmus": str(fmu_dir)} | ({"compiled": True} if args.compiled else {})
    t0 = time.monotonic()
    checkpoint, results = _run_checkpointed(specs, request, args, fmu_dir, (policy,), None)
    if results is None:
        return INTERRUPTED
    meta = dict(request, runs=len(specs), workers=args.workers, wall_s=time.monotonic() - t0,
                command=soak.command_line([a for a in args.argv if a != "--resume"]))
    paths = soak.write(results, policy, Path(args.out), meta)
    checkpoint.finish()
    s = json.loads(paths[0].read_text())["summary"]
    lo, hi = s["false_alarms_per_hour_ci95"]
    print(f"false alarms: {s['false_alarms']} in {s['hours']:.3g} h ({s['false_alarms_per_hour']:.3g} per hour, "
          f"95 % interval [{lo:.3g}, {hi:.3g}]); fault-free runs stopped: {s['unsafe']}")
    for p in paths:
        print(f"wrote {p}")
    return 0


def _read_params(path: str | None) -> dict:
    if not path:
        return {}
    from plant_model.parameters import read_parameter_file, resolve
    try:
        data = read_parameter_file(path)
    except ParameterError as e:
        raise UserError(str(e)) from None
    resolve(data)          # refuses unknown or out-of-range parameters by name
    from rfdi_fmu.supervisor import Supervisor
    try:                   # and the supervisor's own limits (e.g. pot_delay beyond its delay line)
        Supervisor(data)
    except ValueError as e:
        raise UserError(f"{path}: the supervisor cannot be built from this rig: {e}") from None
    return data


COMPILED_HELP = ("the compiled pair: APVSEA_Plant_ME.fmu (its Co-Simulation interface) and RFDI_Supervisor_C.fmu "
                 "(no Python inside), the same results bit for bit as the pythonfmu pair")


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="apvsea", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="build the FMUs")
    b.add_argument("--out", default="fmus", help="destination folder (default: fmus/)")
    b.set_defaults(func=_cmd_build)
    p = sub.add_parser("plant", help="simulate the plant FMU alone on an open-loop test input")
    p.add_argument("--fmu", default="fmus/APVSEA_Plant.fmu", help="the plant FMU (apvsea build)")
    p.add_argument("--stop-time", type=_number(0.0, low_open=True, unit="s"), default=4.0, help="[s]")
    p.add_argument("--params", help="JSON file of plant parameters (rig file)")
    p.add_argument("--fault", default="timing_belt", help="component to fail, or none")
    p.add_argument("--fault-time", type=_number(0.0, unit="s"), default=2.5, help="[s]")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_plant)
    sc = sub.add_parser("scenarios", help="list the paper's fault scenarios")
    sc.set_defaults(func=_cmd_scenarios)
    si = sub.add_parser("simulate", help="co-simulate plant + supervisor on a scenario")
    si.add_argument("--scenario", required=True, help="scenario name, or all")
    si.add_argument("--stop-time", type=_number(0.0, low_open=True, unit="s"), default=None, help="[s] (default: the scenario's)")
    si.add_argument("--out", default="out", help="output folder (default: out/)")
    si.add_argument("--params", help="JSON rig file of plant parameters (plant and supervisor model)")
    si.add_argument("--fmus", default="fmus", help="folder of the built FMUs (built if missing)")
    si.add_argument("--compiled", action="store_true", help=COMPILED_HELP)
    si.set_defaults(func=_cmd_simulate)
    ca = sub.add_parser("campaign", help="Monte Carlo fault campaign")
    ca.add_argument("--runs", type=_number(1, MAX_RUNS, integer=True), required=True)
    ca.add_argument("--workers", type=_number(1, MAX_WORKERS, integer=True), default=1, help="local worker processes")
    ca.add_argument("--seed", type=_number(0, 2**63 - 1, integer=True), default=0)
    ca.add_argument("--dask", default=None, metavar="ADDRESS", help="run on a Dask distributed scheduler")
    ca.add_argument("--mismatch", type=_number(0.0, 0.5), default=0.10,
                    help="relative plant/model mismatch bound, 0 to 0.5")
    ca.add_argument("--policies", default=None, help="comma-separated subset of the decision policies")
    ca.add_argument("--conditions", default=None,
                    help="comma-separated subset of the operating conditions (default: all; apvsea.campaign.CONDITIONS)")
    ca.add_argument("--masters", default=None, help="comma-separated subset of gauss-seidel,jacobi (default: both)")
    ca.add_argument("--pot-spikes", type=_number(0.0), nargs=2, metavar=("RATE", "AMP"), default=None,
                    help="potentiometer spikes in every run: rate [1/s] and size [m] (pot_spike_rate, pot_spike_amp)")
    ca.add_argument("--fmus", default="fmus", help="folder of the built FMUs (built if missing)")
    ca.add_argument("--out", required=True)
    ca.add_argument("--resume", action="store_true",
                    help="continue the interrupted campaign in --out (same options): only the missing runs")
    ca.add_argument("--compiled", action="store_true", help=COMPILED_HELP)
    ca.set_defaults(func=_cmd_campaign)
    so = sub.add_parser("soak", help="fault-free runs for hours: false alarms per hour and their 95 % bound")
    so.add_argument("--hours", type=_number(0.0, MAX_SOAK_HOURS, low_open=True, unit="h"), required=True,
                    help="hours of simulated operation")
    so.add_argument("--run-length", type=_number(1.0, 3600.0, unit="s"), default=60.0,
                    help="[s] length of each run (default 60)")
    so.add_argument("--workers", type=_number(1, MAX_WORKERS, integer=True), default=1, help="local worker processes")
    so.add_argument("--seed", type=_number(0, 2**63 - 1, integer=True), default=0)
    so.add_argument("--fmus", default="fmus", help="folder of the built FMUs (built if missing)")
    so.add_argument("--out", required=True)
    so.add_argument("--resume", action="store_true", help="continue the interrupted soak in --out (same options)")
    so.add_argument("--compiled", action="store_true", help=COMPILED_HELP)
    so.set_defaults(func=_cmd_soak)
    from discrepancy import cli as dcli
    d = sub.add_parser("diagnose", help="measured data: what the simulation gets wrong, why, and the gain")
    dcli.add_arguments(d)
    d.set_defaults(func=dcli.run)
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    previous = signal.signal(signal.SIGINT, _on_sigint) if threading.current_thread() is threading.main_thread() else None
    try:
        args = _parser().parse_args(argv)
        args.argv = list(argv)
        return args.func(args)
    except KeyboardInterrupt:
        print("apvsea: interrupted", file=sys.stderr)
        return INTERRUPTED
    except UserError as e:
        print(f"apvsea: error: {e}", file=sys.stderr)
        return 2
    except USER_ERRORS as e:
        print(f"apvsea: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        clear_interrupt()


def _on_sigint(signum, frame):
    """SIGINT: a step loop or a campaign that watches the flag stops at its next check and
    keeps what it computed; anything else stops at once (KeyboardInterrupt)."""
    request_interrupt()
    if not interrupt_watched():
        raise KeyboardInterrupt


if __name__ == "__main__":
    sys.exit(main())
