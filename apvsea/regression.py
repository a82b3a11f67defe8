"""Co-simulation regression references: small CSV files per scenario, compared within bands.

    python -m apvsea.regression --regenerate [--fmus DIR]

rewrites ``tests/reference/<scenario>.csv`` on purpose (after a deliberate change of the
model or the supervisor); ``tests/test_scenarios.py`` compares fresh runs against them.
A reference keeps every 10th communication point of a few signals.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .build import build_all
from .run import run
from .scenarios import PAPER_SCENARIOS

REFERENCE_DIR = Path(__file__).resolve().parent.parent / "tests" / "reference"
COLUMNS = ("plant.theta_o_true", "plant.x_true", "supervisor.tau_m", "supervisor.mode", "supervisor.isolated",
           "supervisor.r1", "supervisor.r2", "supervisor.r3", "supervisor.r4")
DECIMATE = 10
REL_BAND = 1e-6
"""Band per signal: REL_BAND times the signal's range in the reference (plus 1e-12)."""


def extract(result: np.ndarray) -> np.ndarray:
    """The reference columns at every DECIMATE-th row, as a float array (time first)."""
    rows = slice(0, None, DECIMATE)
    return np.column_stack([result["time"][rows]] + [result[c][rows].astype(float) for c in COLUMNS])


def write_reference(result: np.ndarray, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, extract(result), delimiter=",", header=",".join(("time",) + COLUMNS), comments="",
               fmt="%.10g")


def read_reference(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1)


def compare(result: np.ndarray, reference: np.ndarray) -> list[str]:
    """Differences beyond the bands, one line per offending column (empty: agreement)."""
    fresh = extract(result)
    if fresh.shape != reference.shape:
        return [f"shape {fresh.shape} differs from the reference {reference.shape}"]
    problems = []
    for j, name in enumerate(("time",) + COLUMNS):
        band = REL_BAND * np.ptp(reference[:, j]) + 1e-12
        dev = np.abs(fresh[:, j] - reference[:, j])
        if dev.max() > band:
            i = int(dev.argmax())
            problems.append(f"{name}: |diff| {dev.max():.3g} > band {band:.3g} at t = {reference[i, 0]:.3f} s")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m apvsea.regression")
    ap.add_argument("--regenerate", action="store_true", required=True)
    ap.add_argument("--fmus", default="fmus")
    args = ap.parse_args(argv)
    fmu_dir = Path(args.fmus)
    build_all(fmu_dir)
    for sc in PAPER_SCENARIOS:
        write_reference(run(sc, fmu_dir, progress=False), REFERENCE_DIR / f"{sc.name}.csv")
        print(f"wrote {REFERENCE_DIR / (sc.name + '.csv')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
