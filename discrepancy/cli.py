"""``diagnose DATA.csv [--validation DATA2.csv] [--model apvsea|axis] [--params RIG.json]
[--map COLUMN=NAME | NAME=EXPR ...] [--fix-conventions] --out DIR``.

Before any fit, the options and the log are checked (:mod:`discrepancy.checks`) and so are
the channels' signs, units and offsets (:mod:`discrepancy.conventions`): a plain convention
error ends with one line per channel naming the ``--map`` fix (exit 2), or with
``--fix-conventions`` the fix is applied and reported; an isolated one-sample glitch of a
measured position likewise ends it naming the line, or with ``--despike`` is replaced by its
neighbours' trend and reported.

``main(["diagnose", ...])`` runs it stand-alone; a host CLI (``apvsea diagnose``) can instead
call :func:`add_arguments` on its own sub-parser and :func:`run` with the parsed namespace.
Bad input ends with a one-line message on stderr and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from plant_model.axis import Axis, AxisParameterError, load_axis
from plant_model.parameters import ParameterError
from discrepancy import DataError, checks, conventions
from discrepancy.diagnose import diagnose_apvsea, diagnose_axis
from discrepancy.report import write
from discrepancy.apvsea import Model, load_rig
from discrepancy.data import parse_map, read_log
from discrepancy.replay import WINDOW_S


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``diagnose`` arguments, on a parser or sub-parser."""
    p.add_argument("data", metavar="DATA.csv", help="measured log (header row, SI units, uniform sampling)")
    p.add_argument("--validation", metavar="DATA2.csv",
                   help="held-out log for the gain (default: the final 30 %% of DATA.csv)")
    p.add_argument("--model", choices=("apvsea", "axis"), default="apvsea",
                   help="apvsea: time,tau_m,theta_m,theta_o,x[,theta_ref]; axis: time,u,y")
    p.add_argument("--params", metavar="RIG.json", help="the rig's nominal parameters (default: defaults)")
    p.add_argument("--map", metavar="COL=EXPR", action="append", default=[],
                   help="rename a file column (pos=y) or compute a channel from a column: "
                        "x=-x, x=0.001*x, theta_o=theta_o-0.12 (repeatable)")
    p.add_argument("--fix-conventions", action="store_true",
                   help="apply the sign, unit and offset fixes the conventions check finds "
                        "(reported) instead of stopping")
    p.add_argument("--despike", action="store_true",
                   help="replace isolated one-sample glitches of a measured position by their neighbours' "
                        "trend (reported) instead of stopping")
    p.add_argument("--window", type=float, default=WINDOW_S, metavar="SECONDS",
                   help=f"replay window [s] (default {WINDOW_S})")
    p.add_argument("--no-fmu", action="store_true",
                   help="skip re-running the extended model through its FMU (plant or axis)")
    p.add_argument("--out", metavar="DIR", required=True, help="output directory")


def run(args: argparse.Namespace) -> int:
    """Diagnose as ``args`` says; 0 on success, 2 on unusable input (message on stderr)."""
    try:
        if not math.isfinite(args.window) or args.window <= 0:
            raise DataError(f"--window {args.window:g}: the replay window must be a finite number of seconds > 0")
        check_out(args.out)
        rename = parse_map(args.map)
        log = read_log(args.data, args.model, rename)
        validation = read_log(args.validation, args.model, rename) if args.validation else None
        if args.model == "apvsea":
            nominal, rig = load_rig(args.params) if args.params else (Model.from_dict(), {})
        else:
            nominal, rig = (load_axis(args.params) if args.params else Axis.from_dict()), {}
        log, validation, fixed = prepare(log, validation, args.model, nominal.params, args.window,
                                         args.fix_conventions, getattr(args, "despike", False),
                                         rig_given=bool(args.params))
        if args.model == "apvsea":
            diag = diagnose_apvsea(log, nominal, validation, args.window, rig=rig, confirm=not args.no_fmu)
        else:
            diag = diagnose_axis(log, nominal, validation, args.window, confirm=not args.no_fmu)
        diag.report["conventions"] = fixed
        paths = write(diag, args.out)
    except (DataError, AxisParameterError, ParameterError) as exc:
        for line in str(exc).splitlines():
            print(f"diagnose: error: {line}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"diagnose: error: cannot write to {args.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    r = diag.report
    causes = ", ".join(f"{c['effect']} ({c['location']})" for c in r["causes"]) or "-"
    unit = "m" if r["model"] == "axis" else "x noise"
    print(f"verdict: {r['verdict']}; causes: {causes}; RMSE {r['gain']['rmse_baseline']:.4g} {unit} -> "
          f"{r['gain']['rmse_extended']:.4g} {unit} ({r['gain']['rmse_reduction_pct']:.1f} %) on {r['gain']['on']}")
    if "fmu" in r:
        print(f"extended model through {r['fmu']['fmu']}: {'confirmed' if r['fmu']['confirmed'] else 'NOT confirmed'}")
    print(f"report: {paths['report.md']}")
    return 0


def check_out(out: str) -> None:
    """Refuse, before any computation, an output directory that cannot be made or written."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise DataError(f"--out {out}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DataError(f"--out {out}: cannot create the directory ({exc.strerror or exc})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise DataError(f"--out {out}: the directory is not writable")


def prepare(log, validation, model: str, params: dict, window_s: float, fix: bool, repair: bool = False,
            rig_given: bool = True):
    """The logs checked (:mod:`discrepancy.checks`) and their conventions checked, fixed if
    ``fix`` (else refused); glitches refused, or replaced if ``repair``; returns them and the
    report's ``conventions`` entry.

    A scale measured against the rig's parameters (``kind == "scale"``, the axis) is refused
    whatever ``fix`` when ``rig_given`` is false: against the default parameters it cannot
    tell a unit from another rig's mass (EMPS, 95 kg, read as ``u`` 0.005 times too large).
    When both logs are found scaled on one channel, the validation log gets the data log's
    factor (each log's own estimate differed by 1 % on EMPS, and the held-out gain was then
    measured on input scaled unlike the fit's)."""
    logs = {"data": log, "validation": validation}
    despiked: dict[str, list] = {}
    for key, lg in logs.items():        # a glitch first: it would spoil every later check
        if lg is not None:
            g = checks.find_glitches(lg, model)
            if g and not repair:
                checks.refuse_glitches(lg, g)
            if g:
                despiked[lg.path] = [{k: v for k, v in x.items() if k != "row"} for x in g]
                logs[key] = checks.despike(lg, g)
    log, validation = logs["data"], logs["validation"]
    found: dict[str, list] = {}
    for key, lg in logs.items():        # units first: a log in degrees is refused as such, however short
        if lg is not None:
            found[key] = conventions.check_units(lg, model)
            if found[key] and not fix:
                conventions.refuse(lg, found[key])
    length = checks.window_samples(window_s, log.dt)
    fixed_logs = {k: conventions.fix(lg, found[k]) if lg is not None else None for k, lg in logs.items()}
    checks.check_length(fixed_logs["data"], fixed_logs["validation"], length, window_s)
    for key, lg in fixed_logs.items():
        if lg is None:
            continue
        checks.check_usable(lg, model, params)
        more = conventions.check(lg, model, params)
        if not rig_given and any(f.kind == "scale" for f in more):
            raise conventions.ConventionError("\n".join(
                f"{lg.path}: column {f.channel!r}: {f.reason}, with the default parameters "
                f"({', '.join(f'{k} = {v:g}' for k, v in params.items())}): without a rig file a unit "
                f"cannot be told from another rig's mass and friction; give the rig's parameters with "
                f"--params RIG.json (or fix the unit with --map)" for f in more if f.kind == "scale"))
        if key == "validation":
            more = [_same_scale(f, found["data"], log.path) for f in more]
        if more and not fix:
            conventions.refuse(lg, more)
        found[key] += more
        fixed_logs[key] = conventions.fix(lg, more)
    report = {"checked": conventions.CHECKS[model], "fix_conventions": fix,
              "maps": dict(log.maps), "despike": repair, "despiked": despiked,
              "applied": {logs[k].path: [f.to_json() for f in v] for k, v in found.items() if v}}
    return fixed_logs["data"], fixed_logs["validation"], report


def _same_scale(f: conventions.Finding, data: list, data_path: str) -> conventions.Finding:
    """``f`` (of the validation log) with the factor the data log's finding on its channel
    gives, if both are scales: one scale for the fit and the held-out gain."""
    for d in data:
        if f.kind == "scale" and d.kind == "scale" and d.channel == f.channel and d.fix != f.fix:
            return conventions.Finding(f.channel, d.fix, f"{f.reason}; the factor of {data_path} is used for "
                                                         f"both logs (this log alone: {f.fix})", f.kind)
    return f


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``argv`` is ``["diagnose", "DATA.csv", ...]`` (default ``sys.argv[1:]``)."""
    parser = argparse.ArgumentParser(prog="apvsea", description="measured-data diagnosis")
    sub = parser.add_subparsers(dest="command", required=True)
    add_arguments(sub.add_parser("diagnose", help="show what the model gets wrong, name the cause, measure the gain"))
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
