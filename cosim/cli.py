"""The ``apvsea`` command line.

    apvsea build [--out DIR]                 build the FMUs into fmus/ (or DIR)
    apvsea plant [--stop-time T] --out DIR   run the plant FMU alone on an open-loop test input
    apvsea diagnose DATA.csv ... --out DIR   measured data: what the simulation gets wrong

Every failure the user can cause (bad parameter, bad file, FMU error) ends with a one-line
message on stderr and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


class UserError(Exception):
    """A problem with what the user asked for; printed as one line."""


def _cmd_build(args) -> int:
    from fmus import build
    for path in build.build_all(Path(args.out)):
        print(f"wrote {path}")
    return 0


def _cmd_plant(args) -> int:
    from cosim import plant_run
    out = Path(args.out)
    params = json.loads(Path(args.params).read_text()) if args.params else {}
    result = plant_run.run_plant_fmu(Path(args.fmu), stop_time=args.stop_time, params=params,
                                     fault=args.fault, fault_time=args.fault_time)
    for path in plant_run.write_outputs(result, out):
        print(f"wrote {path}")
    return 0


def _cmd_diagnose(argv: list[str]) -> int:
    try:
        from discrepancy import cli as dcli
    except ImportError as e:
        raise UserError(f"diagnose is not available: {e}") from None
    return dcli.main(argv)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="apvsea", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="build the FMUs")
    b.add_argument("--out", default="fmus", help="destination folder (default: fmus/)")
    b.set_defaults(func=_cmd_build)
    p = sub.add_parser("plant", help="simulate the plant FMU alone on an open-loop test input")
    p.add_argument("--fmu", default="fmus/APVSEA_Plant.fmu", help="the plant FMU (apvsea build)")
    p.add_argument("--stop-time", type=float, default=4.0, help="[s]")
    p.add_argument("--params", help="JSON file of plant parameters (rig file)")
    p.add_argument("--fault", default="timing_belt", help="component to fail, or none")
    p.add_argument("--fault-time", type=float, default=2.5, help="[s]")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_plant)
    sub.add_parser("diagnose", help="diagnose measured data (see apvsea diagnose --help)", add_help=False)
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv and argv[0] == "diagnose":
            return _cmd_diagnose(argv[1:])
        args = _parser().parse_args(argv)
        return args.func(args)
    except UserError as e:
        print(f"apvsea: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, OSError, RuntimeError) as e:   # ParameterError, InputError, FMI errors, files
        print(f"apvsea: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
