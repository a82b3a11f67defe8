"""Measured logs: CSV reading with validation that names the column and the row at fault.

Formats (the project design notes, README "Measured data"): a header row, SI units, uniform sampling.

* axis log: ``time`` [s], ``u`` (input), ``y`` position [m];
* APVSEA log: ``time`` [s], ``tau_m`` [N m], ``theta_m`` [rad], ``theta_o`` [rad],
  ``x`` [m], optional ``theta_ref`` [rad].

``rename`` (the CLI's ``--map``) renames a file column to the expected name
(``COLUMN=NAME``) or computes a channel from a column (``NAME=EXPR``, a small affine grammar
parsed by :func:`parse_expr`, never evaluated as code).  The file is streamed row by row,
within :data:`MAX_LOG_BYTES`.  Rows are counted as in the file: line 1 is the header.
"""
from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from discrepancy import DataError

REQUIRED: dict[str, tuple[str, ...]] = {
    "axis": ("time", "u", "y"),
    "apvsea": ("time", "tau_m", "theta_m", "theta_o", "x"),
}
OPTIONAL: dict[str, tuple[str, ...]] = {"axis": (), "apvsea": ("theta_ref",)}

#: Relative tolerance on the sampling interval (clock jitter of real loggers is ~1e-5).
UNIFORM_RTOL = 0.01
MIN_ROWS = 100


@dataclass(frozen=True)
class Log:
    """A validated log: ``columns`` maps each name to a float array; ``dt`` [s] the step;
    ``lines`` the file line of each row; ``maps`` the channel expressions applied
    (``{"x": "-x"}``)."""

    path: str
    columns: dict[str, np.ndarray]
    dt: float
    lines: np.ndarray | None = None
    maps: dict = field(default_factory=dict)

    def line(self, row: int) -> int:
        """The file line of row ``row`` (line 1 is the header)."""
        return int(self.lines[row]) if self.lines is not None else row + 2

    def mapped(self, maps: Mapping[str, "Affine"]) -> "Log":
        """A copy with each channel ``name`` replaced by ``maps[name]`` applied to the channel
        ``maps[name].column`` (as read)."""
        cols = dict(self.columns)
        for name, a in maps.items():
            cols[name] = a.apply(self.columns[a.column])
        return Log(self.path, cols, self.dt, self.lines, {**self.maps, **{n: str(a) for n, a in maps.items()}})

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["time"])

    def segment(self, start: int, stop: int, label: str) -> "Log":
        """Rows ``start:stop`` as a new log named ``label``."""
        lines = self.lines[start:stop] if self.lines is not None else None
        return Log(label, {k: v[start:stop] for k, v in self.columns.items()}, self.dt, lines, dict(self.maps))


#: Largest log file read [bytes]: a 200 s APVSEA log at 1 kHz is about 20 MB.
MAX_LOG_BYTES = 256 * 1024 * 1024
#: Longest line read [characters]: a row of a few numbers is well under 1 kB.
MAX_LINE_CHARS = 64 * 1024

_NUM = r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
#: ``[-][number*]name[(*|/)number][(+|-)number]``: the only expressions ``--map`` accepts.
_EXPR = re.compile(rf"^(?P<sign>[+-])?(?:(?P<scale>{_NUM})\*)?(?P<name>{_NAME})"
                   rf"(?:(?P<op>[*/])(?P<scale2>{_NUM}))?(?:(?P<osign>[+-])(?P<offset>{_NUM}))?$")


@dataclass(frozen=True)
class Affine:
    """A channel computed from one file column: ``scale * column + offset``."""

    column: str
    scale: float = 1.0
    offset: float = 0.0

    def __str__(self) -> str:
        return format_affine(self.column, self.scale, self.offset)

    def apply(self, values: np.ndarray) -> np.ndarray:
        return self.scale * values + self.offset


def format_affine(column: str, scale: float, offset: float) -> str:
    """``-x``, ``0.001*x``, ``theta_o+0.12``: the ``--map`` expression of an affine map."""
    if scale == 1.0:
        head = column
    elif scale == -1.0:
        head = f"-{column}"
    else:
        head = f"{scale:.10g}*{column}"
    if offset:
        head += f"{offset:+.10g}"
    return head


def parse_expr(text: str) -> Affine | str:
    """A bare column name (a rename) or an :class:`Affine` expression; raises
    :class:`DataError` on anything else (no ``eval``: a fixed grammar)."""
    t = "".join(text.split())
    if re.fullmatch(_NAME, t):
        return t
    m = _EXPR.match(t)
    if not m:
        raise DataError(f"{text!r} is not an expression of the form [-][number*]COLUMN[+number] "
                        f"(for example -x, 0.001*x, theta_o-0.12)")
    scale = float(m["scale"] or 1.0)
    if m["scale2"]:
        s2 = float(m["scale2"])
        if m["op"] == "/" and s2 == 0.0:
            raise DataError(f"{text!r}: division by zero")
        scale = scale * s2 if m["op"] == "*" else scale / s2
    if m["sign"] == "-":
        scale = -scale
    offset = float(m["offset"] or 0.0) * (-1.0 if m["osign"] == "-" else 1.0)
    if not (math.isfinite(scale) and math.isfinite(offset)) or scale == 0.0:
        raise DataError(f"{text!r}: the scale must be finite and non-zero, the offset finite")
    return Affine(m["name"], scale, offset)


def parse_map(items: list[str] | None) -> dict[str, str | Affine]:
    """``--map`` items: ``COLUMN=NAME`` renames a file column (``{"pos": "y"}``);
    ``NAME=EXPR`` computes a channel from a column (``x=-x``, ``x=0.001*x``, ``theta_o=theta_o-0.1``:
    ``{"x": Affine("x", -1.0)}``).  Raises :class:`DataError` on a malformed item."""
    out: dict[str, str | Affine] = {}
    for item in items or []:
        col, sep, rhs = item.partition("=")
        if not sep or not col.strip() or not rhs.strip():
            raise DataError(f"--map {item!r}: expected COLUMN=NAME or NAME=EXPR, for example "
                            f"--map position=y or --map x=-x")
        if col.strip() in out:
            raise DataError(f"--map {item!r}: {col.strip()!r} is mapped twice")
        if not re.fullmatch(_NAME, col.strip()):
            raise DataError(f"--map {item!r}: {col.strip()!r} is not a column name")
        try:
            out[col.strip()] = parse_expr(rhs)
        except DataError as exc:
            raise DataError(f"--map {item!r}: {exc}") from None
    return out


class _Lines:
    """The file's lines, each at most :data:`MAX_LINE_CHARS` long (else :class:`DataError`);
    ``ended`` says whether the last line read ended with a line break."""

    def __init__(self, fh, path: Path):
        self.fh, self.path, self.n, self.ended = fh, path, 0, True

    def __iter__(self):
        return self

    def __next__(self) -> str:
        line = self.fh.readline(MAX_LINE_CHARS + 1)
        if not line:
            raise StopIteration
        self.n += 1
        self.ended = line.endswith(("\n", "\r"))
        if len(line) > MAX_LINE_CHARS and not self.ended:
            raise DataError(f"{self.path}: line {self.n} is longer than {MAX_LINE_CHARS} characters; "
                            f"expected a CSV log (a header row, then one row of numbers per line)")
        if "\0" in line:
            raise DataError(f"{self.path}: line {self.n} contains a NUL byte: a binary file, not a CSV log")
        return line


def read_log(path: str | Path, model: str = "axis", rename: Mapping[str, str | Affine] | None = None) -> Log:
    """Read and validate a CSV log for ``model`` (``axis`` or ``apvsea``), streamed row by row.

    ``rename`` is :func:`parse_map`'s result: renames of file columns and channel expressions
    (``x=-x``).  Raises :class:`DataError` for: a missing, binary or oversized
    (:data:`MAX_LOG_BYTES`) file, a missing header, duplicate or missing columns, a row with
    another number of fields than the header (by line), a last row without its line end (a
    truncated file), a cell that is not a number, a NaN/empty gap, time not strictly
    increasing or not uniform (relative tolerance :data:`UNIFORM_RTOL`), too few rows.  A
    UTF-8 byte-order mark is accepted.  Units are checked by :mod:`discrepancy.conventions`.
    """
    path = Path(path)
    if model not in REQUIRED:
        raise DataError(f"unknown model {model!r}; expected one of {', '.join(REQUIRED)}")
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise DataError(f"{path}: cannot read the log: {exc.strerror or exc}") from None
    if size > MAX_LOG_BYTES:
        raise DataError(f"{path}: {size / 2**20:.0f} MB, larger than the limit of "
                        f"{MAX_LOG_BYTES / 2**20:.0f} MB for a log; cut it into parts")
    rename = dict(rename or {})
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            lines = _Lines(fh, path)
            reader = csv.reader(lines)
            header = next(reader, None)
            if header is None:
                raise DataError(f"{path}: the file is empty; expected a header row {','.join(REQUIRED[model])}")
            header = [h.strip() for h in header]
            index, sources = _columns(path, header, model, rename)
            cells: dict[str, list[str]] = {c: [] for c in sources}
            line_of: list[int] = []
            blank_at = 0
            for row in reader:
                if not row or all(not c.strip() for c in row):
                    blank_at = blank_at or reader.line_num
                    continue
                if blank_at:
                    raise DataError(f"{path}: line {blank_at} is empty, between rows of data")
                if len(row) != len(header):
                    raise DataError(f"{path}: line {reader.line_num}: {len(row)} field(s), the header has "
                                    f"{len(header)}; a truncated or malformed row")
                line_of.append(reader.line_num)
                for c, j in sources.items():
                    cells[c].append(row[j])
            if line_of and not lines.ended and not blank_at:
                raise DataError(f"{path}: line {line_of[-1]}: the last row has no line end, the file looks "
                                f"truncated (end a complete file with a newline)")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not a UTF-8 text file (byte 0x{exc.object[exc.start]:02x} cannot be "
                        f"decoded): a binary file, not a CSV log") from None
    except csv.Error as exc:
        raise DataError(f"{path}: line {lines.n}: not readable as CSV ({exc})") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read the log: {exc.strerror or exc}") from None
    if len(line_of) < MIN_ROWS:
        raise DataError(f"{path}: only {len(line_of)} data rows; at least {MIN_ROWS} are needed")
    lines_arr = np.asarray(line_of)
    raw = {c: _column(path, v, c, lines_arr) for c, v in cells.items()}
    del cells
    columns = {}
    for name, src in index.items():
        columns[name] = src.apply(raw[src.column]) if isinstance(src, Affine) else raw[src]
    dt = _check_time(path, columns["time"], lines_arr)
    applied = {n: str(a) for n, a in rename.items() if isinstance(a, Affine)}
    return Log(str(path), columns, dt, lines_arr, applied)


def _columns(path: Path, header: list[str], model: str, rename: Mapping[str, str | Affine]):
    """``{channel: file column name or Affine}`` and ``{file column: position}`` to read."""
    seen: dict[str, int] = {}
    for j, h in enumerate(header):
        if h in seen:
            raise DataError(f"{path}: line 1: column {h!r} appears twice (columns {seen[h] + 1} and {j + 1}); "
                            f"which one is meant is not clear")
        seen[h] = j
    renames = {c: n for c, n in rename.items() if isinstance(n, str)}
    exprs = {n: a for n, a in rename.items() if isinstance(a, Affine)}
    for col in renames:
        if col not in header:
            raise DataError(f"{path}: --map {col}={renames[col]}: the file has no column {col!r} "
                            f"(columns: {', '.join(header)})")
    names = [renames.get(h, h) for h in header]
    for n in set(names):
        if names.count(n) > 1:
            cols = [header[j] for j, m in enumerate(names) if m == n]
            raise DataError(f"{path}: columns {', '.join(repr(c) for c in cols)} would all be {n!r} after --map")
    by_name = {n: header[j] for j, n in enumerate(names)}
    index: dict[str, str | Affine] = {}
    for name in REQUIRED[model] + OPTIONAL[model]:
        if name in exprs:
            a = exprs[name]
            col = a.column if a.column in header else by_name.get(a.column)
            if col is None:
                raise DataError(f"{path}: --map {name}={a}: the file has no column {a.column!r} "
                                f"(columns: {', '.join(header)})")
            index[name] = Affine(col, a.scale, a.offset)
        elif name in by_name:
            index[name] = by_name[name]
    for name in exprs:
        if name not in REQUIRED[model] + OPTIONAL[model]:
            raise DataError(f"--map {name}={exprs[name]}: {name!r} is not a channel of the {model} model "
                            f"({', '.join(REQUIRED[model] + OPTIONAL[model])})")
    missing = [c for c in REQUIRED[model] if c not in index]
    if missing:
        raise DataError(
            f"{path}: missing column(s) {', '.join(repr(c) for c in missing)} for the {model} model "
            f"(found: {', '.join(header)}); rename with --map COLUMN=NAME")
    sources = {}
    for src in index.values():
        col = src.column if isinstance(src, Affine) else src
        sources[col] = header.index(col)
    return index, sources


def _column(path: Path, cells: list[str], name: str, lines: np.ndarray) -> np.ndarray:
    values = np.empty(len(cells))
    for r, cell in enumerate(cells):
        cell = cell.strip()
        if cell == "" or cell.lower() == "nan":
            values[r] = np.nan
            continue
        try:
            values[r] = float(cell)
        except ValueError:
            raise DataError(f"{path}: column {name!r}, line {lines[r]}: {cell!r} is not a number") from None
        if not math.isfinite(values[r]):
            raise DataError(f"{path}: column {name!r}, line {lines[r]}: {cell!r} is not finite")
    gaps = np.flatnonzero(np.isnan(values))
    if gaps.size:
        first = int(gaps[0])
        run = first
        while run + 1 < len(values) and np.isnan(values[run + 1]):
            run += 1
        raise DataError(
            f"{path}: column {name!r} has a gap (empty or NaN) at lines {lines[first]}"
            f"-{lines[run]} ({gaps.size} missing value(s) in all); fill or cut the gap")
    return values


def _check_time(path: Path, t: np.ndarray, lines: np.ndarray) -> float:
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0.0)
    if bad.size:
        r = int(bad[0]) + 1
        raise DataError(f"{path}: column 'time' is not increasing at line {lines[r]}: "
                        f"{t[r]:g} s follows {t[r - 1]:g} s")
    dt = float(np.median(d))
    off = np.flatnonzero(np.abs(d - dt) > UNIFORM_RTOL * dt)
    if off.size:
        r = int(off[0]) + 1
        raise DataError(
            f"{path}: column 'time' is not uniformly sampled at line {lines[r]}: step "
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
