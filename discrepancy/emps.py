"""EMPS benchmark (Janot, Gautier, Brunot 2019) to the axis log format.

``python -m discrepancy.emps DATA_DIR OUT_DIR`` writes ``emps_estimation.csv`` (from
``DATA_EMPS.mat``), ``emps_validation.csv`` (from ``DATA_EMPS_PULSES.mat``) and
``emps_rig.json``.  Columns: ``time`` = ``t`` [s], ``u`` = ``gtau * clip(vir, -10, 10)``
[N] (the motor force, with the 10 V saturation of the official ``Simulation_EMPS.m``),
``y`` = ``qm`` [m] (motor position expressed on the load side).

The rig file holds the axis model ``m y'' + c y' + k y = gain u`` with round nominal values
of the order of the benchmark's published rigid-body model (``EMPS_Description.pdf``,
IDIM-LS: M = 95.1 kg, Fv = 203.5 N s/m): ``m`` = 100 kg, ``c`` = 200 N s/m, ``k`` = 0 (no
spring: the axis is a pure integrator), ``gain`` = 1 (``u`` is already a force).  They are
deliberately not the published estimates: the diagnosis calibrates them.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.io

from plant_model.axis import Axis, save_axis
from discrepancy import DataError
from discrepancy.data import write_log

VIR_LIMIT = 10.0           # [V], the official scripts' ``viradm``
NOMINAL = {"m": 100.0, "c": 200.0, "k": 0.0, "gain": 1.0}
FILES = {"DATA_EMPS.mat": "emps_estimation.csv", "DATA_EMPS_PULSES.mat": "emps_validation.csv"}


def load_mat(path: str | Path) -> dict[str, np.ndarray]:
    """``time`` [s], ``u`` [N], ``y`` [m] from one EMPS ``.mat`` file."""
    try:
        d = scipy.io.loadmat(str(path))
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: cannot read the EMPS .mat file: {exc}") from None
    for key in ("t", "qm", "vir", "gtau"):
        if key not in d:
            raise DataError(f"{path}: no variable {key!r} (an EMPS file has t, qm, vir, gtau)")
    gtau = float(np.asarray(d["gtau"]).ravel()[0])
    vir = np.clip(np.asarray(d["vir"], dtype=float).ravel(), -VIR_LIMIT, VIR_LIMIT)
    return {"time": np.asarray(d["t"], dtype=float).ravel(), "u": gtau * vir,
            "y": np.asarray(d["qm"], dtype=float).ravel()}


def convert(data_dir: str | Path, out_dir: str | Path) -> dict[str, Path]:
    """Write the two CSV logs and the rig file into ``out_dir``; return their paths."""
    data_dir, out_dir = Path(data_dir), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for mat, csv_name in FILES.items():
        write_log(out_dir / csv_name, load_mat(data_dir / mat))
        paths[csv_name] = out_dir / csv_name
    save_axis(Axis.from_dict(NOMINAL), out_dir / "emps_rig.json")
    paths["emps_rig.json"] = out_dir / "emps_rig.json"
    return paths


def main(argv: list[str] | None = None) -> int:
    """``python -m discrepancy.emps DATA_DIR OUT_DIR``."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m discrepancy.emps DATA_DIR OUT_DIR", file=sys.stderr)
        return 2
    try:
        for path in convert(*argv).values():
            print(path)
    except DataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
