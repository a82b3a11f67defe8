"""Measured logs: CSV reading with validation that names the column and the row at fault.

Formats (the project design notes, README "Measured data"): a header row, SI units, uniform sampling.

* axis log: ``time`` [s], ``u`` (input), ``y`` position [m];
* APVSEA log: ``time`` [s], ``tau_m`` [N m], ``theta_m`` [rad], ``theta_o`` [rad],
  ``x`` [m], optional ``theta_ref`` [rad].

``rename`` (the CLI's ``--map COLUMN=NAME``) renames a file column to the expected name.
Rows are counted as in the file: line 1 is the header, the first data row is line 2.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from discrepancy import DataError

REQUIRED: dict[str, tuple[str, ...]] = {
    "axis": ("time", "u", "y"),
    "apvsea": ("time", "tau_m", "theta_m", "theta_o", "x"),
}
OPTIONAL: dict[str, tuple[str, ...]] = {"axis": (), "apvsea": ("theta_ref",)}

#: Largest plausible magnitude of a channel in its SI unit; beyond it the unit is suspect.
#: A link angle beyond one turn suggests degrees, a spring deflection beyond 0.1 m millimetres.
UNIT_LIMITS: dict[str, tuple[float, str]] = {
    "theta_o": (2.0 * math.pi, "rad; the values suggest degrees (multiply by pi/180)"),
    "theta_ref": (2.0 * math.pi, "rad; the values suggest degrees (multiply by pi/180)"),
    "x": (0.1, "m; the values suggest millimetres (divide by 1000)"),
}
#: Relative tolerance on the sampling interval (clock jitter of real loggers is ~1e-5).
UNIFORM_RTOL = 0.01
MIN_ROWS = 100
FIRST_DATA_LINE = 2


@dataclass(frozen=True)
class Log:
    """A validated log: ``columns`` maps each name to a float array; ``dt`` [s] the step."""

    path: str
    columns: dict[str, np.ndarray]
    dt: float

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["time"])

    def segment(self, start: int, stop: int, label: str) -> "Log":
        """Rows ``start:stop`` as a new log named ``label``."""
        return Log(label, {k: v[start:stop] for k, v in self.columns.items()}, self.dt)


def parse_map(items: list[str] | None) -> dict[str, str]:
    """``["pos=y", ...]`` -> ``{"pos": "y"}``; raises :class:`DataError` on a malformed item."""
    out: dict[str, str] = {}
    for item in items or []:
        col, sep, name = item.partition("=")
        if not sep or not col.strip() or not name.strip():
            raise DataError(f"--map {item!r}: expected COLUMN=NAME, for example --map position=y")
        out[col.strip()] = name.strip()
    return out


def read_log(path: str | Path, model: str = "axis", rename: Mapping[str, str] | None = None) -> Log:
    """Read and validate a CSV log for ``model`` (``axis`` or ``apvsea``).

    Raises :class:`DataError` for: a missing file or header, missing required columns, a
    cell that is not a number, a NaN/empty gap, time not strictly increasing or not uniform
    (relative tolerance :data:`UNIFORM_RTOL`), an implausible unit, too few rows.
    """
    path = Path(path)
    if model not in REQUIRED:
        raise DataError(f"unknown model {model!r}; expected one of {', '.join(REQUIRED)}")
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise DataError(f"{path}: cannot read the log: {exc.strerror or exc}") from None
    if not rows:
        raise DataError(f"{path}: the file is empty; expected a header row "
                        f"{','.join(REQUIRED[model])}")
    header = [h.strip() for h in rows[0]]
    rename = dict(rename or {})
    for col in rename:
        if col not in header:
            raise DataError(f"{path}: --map {col}={rename[col]}: the file has no column {col!r} "
                            f"(columns: {', '.join(header)})")
    names = [rename.get(h, h) for h in header]
    missing = [c for c in REQUIRED[model] if c not in names]
    if missing:
        raise DataError(
            f"{path}: missing column(s) {', '.join(repr(c) for c in missing)} for the {model} model "
            f"(found: {', '.join(header)}); rename with --map COLUMN=NAME")
    wanted = REQUIRED[model] + tuple(c for c in OPTIONAL[model] if c in names)
    index = {name: names.index(name) for name in wanted}
    body = rows[1:]
    if len(body) < MIN_ROWS:
        raise DataError(f"{path}: only {len(body)} data rows; at least {MIN_ROWS} are needed")
    columns = {name: _column(path, body, name, j) for name, j in index.items()}
    dt = _check_time(path, columns["time"])
    for name, (limit, hint) in UNIT_LIMITS.items():
        if name in columns:
            big = np.flatnonzero(np.abs(columns[name]) > limit)
            if big.size:
                r = int(big[0])
                raise DataError(
                    f"{path}: column {name!r}, line {r + FIRST_DATA_LINE}: |{columns[name][r]:g}| "
                    f"exceeds {limit:g}, implausible in {hint}")
    return Log(str(path), columns, dt)


def _column(path: Path, body: list[list[str]], name: str, j: int) -> np.ndarray:
    values = np.empty(len(body))
    for r, row in enumerate(body):
        cell = row[j].strip() if j < len(row) else ""
        if cell == "" or cell.lower() == "nan":
            values[r] = np.nan
            continue
        try:
            values[r] = float(cell)
        except ValueError:
            raise DataError(f"{path}: column {name!r}, line {r + FIRST_DATA_LINE}: "
                            f"{cell!r} is not a number") from None
        if not math.isfinite(values[r]):
            raise DataError(f"{path}: column {name!r}, line {r + FIRST_DATA_LINE}: {cell!r} is not finite")
    gaps = np.flatnonzero(np.isnan(values))
    if gaps.size:
        first = int(gaps[0])
        run = first
        while run + 1 < len(values) and np.isnan(values[run + 1]):
            run += 1
        raise DataError(
            f"{path}: column {name!r} has a gap (empty or NaN) at lines {first + FIRST_DATA_LINE}"
            f"-{run + FIRST_DATA_LINE} ({gaps.size} missing value(s) in all); fill or cut the gap")
    return values


def _check_time(path: Path, t: np.ndarray) -> float:
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0.0)
    if bad.size:
        r = int(bad[0]) + 1
        raise DataError(f"{path}: column 'time' is not increasing at line {r + FIRST_DATA_LINE}: "
                        f"{t[r]:g} s follows {t[r - 1]:g} s")
    dt = float(np.median(d))
    off = np.flatnonzero(np.abs(d - dt) > UNIFORM_RTOL * dt)
    if off.size:
        r = int(off[0]) + 1
        raise DataError(
            f"{path}: column 'time' is not uniformly sampled at line {r + FIRST_DATA_LINE}: step "
            f"{d[r - 1]:g} s against the median {dt:g} s ({off.size} irregular step(s)); "
            f"resample to a uniform grid")
    return dt


def write_log(path: str | Path, columns: Mapping[str, np.ndarray]) -> None:
    """Write ``columns`` (equal-length arrays) as a CSV log with a header row."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with Path(path).open("w", newline="") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.12g")
