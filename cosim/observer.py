"""Observers: record variables at every communication point into preallocated arrays.

:meth:`TimeSeriesObserver.result` gives a numpy structured array with a ``time`` field [s]
first and one field per variable, named ``"component.variable"`` (Real float64, Integer
int32, Boolean bool), the layout of ``fmpy.simulate_fmu`` results, so ``fmpy.util.write_csv``
and ``fmpy.util.plot_result`` take it as it is.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .execution import DTYPES, TYPES
from .native import OP_RECORD_GET, OP_RECORD_TAKE, OP_RECORD_TIME, Op, address

_RESULT_DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.bool_}
MAX_RECORD_BYTES = 2 * 2**30
"""Default bound of the memory a :class:`TimeSeriesObserver` may hold [bytes]."""


class RecordLimitError(ValueError):
    """A run would record more than the observer's memory bound: refused before it starts."""


class TimeSeriesObserver:
    """Records chosen variables (default: every output) after initialisation and after every
    communication step.

    Outputs are copied from the execution's shared output arrays (one ``numpy.take`` per type);
    other variables (inputs, parameters, locals) are read with one batched get per component
    and type. Storage grows by doubling only if a run was not announced with ``reserve``.

    Args:
        variables: ``"component.variable"`` names to record, or None for all outputs.
        capacity: rows preallocated before the first ``reserve``.
        max_bytes: bound of the recorded data [bytes]; a ``reserve`` beyond it raises
            :class:`RecordLimitError` with the memory the run would need (the run is refused,
            not started: results are kept in memory, not streamed).
    """

    def __init__(self, variables: Sequence[str] | None = None, capacity: int = 1024,
                 max_bytes: int = MAX_RECORD_BYTES):
        self.variables = list(variables) if variables is not None else None
        self.max_bytes = max_bytes
        self._capacity = max(1, int(capacity))
        self._n = 0

    def attach(self, execution):
        """Bind the variables to the execution's buffers and allocate storage.

        Per type, the columns hold first the outputs (copied from the shared output array),
        then the other variables, grouped per component (read from the FMU)."""
        names = self.variables if self.variables is not None else execution.output_names()
        if len(set(names)) != len(names):
            raise ValueError("variables to record must be unique")
        outputs: dict[str, list[tuple[str, int]]] = {t: [] for t in TYPES}
        others: dict[tuple[str, str], list[tuple[str, str]]] = {}
        for name in names:
            slave, v = execution.variable(name)
            if v.type not in TYPES:
                raise ValueError(f"{name}: only {TYPES} variables can be recorded, not {v.type}")
            found = execution.output_index(name)
            if found is not None:
                outputs[v.type].append((name, found[1]))
            else:
                others.setdefault((slave.name, v.type), []).append((name, v.name))
        self.names = list(names)
        self._where: dict[str, tuple[str, int]] = {}
        width = dict.fromkeys(TYPES, 0)
        self._out_plan = []
        self._native_plan = []                 # ("take", type, source array, index) / ("get", type, slave, names, first)
        for t in TYPES:
            for name, _ in outputs[t]:
                self._where[name] = (t, width[t])
                width[t] += 1
            if outputs[t]:
                self._out_plan.append((t, execution.outputs[t].take,
                                       np.array([i for _, i in outputs[t]], np.intp), width[t]))
                self._native_plan.append(("take", t, execution.outputs[t], self._out_plan[-1][2]))
        self._other_plan = []
        for (component, t), pairs in others.items():
            first = width[t]
            for name, _ in pairs:
                self._where[name] = (t, width[t])
                width[t] += 1
            self._other_plan.append((t, execution.slaves[component].reader(t, [v for _, v in pairs]),
                                     first, width[t]))
            self._native_plan.append(("get", t, execution.slaves[component], [v for _, v in pairs], first))
        self._data = {t: np.zeros((self._capacity, width[t]), DTYPES[t]) for t in TYPES if width[t]}
        self._time = np.zeros(self._capacity)
        self._n = 0

    def reserve(self, rows: int):
        """Make room for ``rows`` more communication points."""
        need = self._n + rows
        row_bytes = 8 + sum(a.shape[1] * a.itemsize for a in self._data.values())
        if need * row_bytes > self.max_bytes:
            raise RecordLimitError(
                f"recording {need} communication points x {len(self.names)} variables needs "
                f"{need * row_bytes / 2**30:.3g} GiB, more than the bound of {self.max_bytes / 2**30:.3g} GiB: "
                "shorten the run (stop time) or record fewer variables")
        if need > self._capacity:
            self._capacity = max(need, 2 * self._capacity)
            self._time = np.resize(self._time, self._capacity)
            for t, a in self._data.items():
                grown = np.zeros((self._capacity, a.shape[1]), a.dtype)
                grown[:self._n] = a[:self._n]
                self._data[t] = grown

    def observe(self, time: float):
        """Record the current values at ``time`` [s]."""
        i = self._n
        if i == self._capacity:
            self.reserve(1)
        self._time[i] = time
        data = self._data
        for t, take, index, n in self._out_plan:
            take(index, out=data[t][i, :n], mode="clip")
        for t, read, first, last in self._other_plan:
            data[t][i, first:last] = read()
        self._n = i + 1

    def native_records(self) -> list[tuple]:
        """What :meth:`observe` does, as operations of the C step loop (:mod:`cosim.native`)
        writing the rows from the current one on: ``(Op, FMI function name or None, slave or
        None, objects to keep alive)``.  Valid until the storage moves (:meth:`reserve`)."""
        ops = [(Op(kind=OP_RECORD_TIME, dst=address(self._time)), None, None, (self._time,))]
        for plan in self._native_plan:
            data = self._data[plan[1]]
            real = int(plan[1] == "Real")
            if plan[0] == "take":
                _, t, src, index = plan
                ops.append((Op(kind=OP_RECORD_TAKE, real=real, n=len(index), src=address(src),
                               index=address(index), dst=address(data), stride=data.shape[1]),
                            None, None, (src, index, data)))
            else:
                _, t, slave, names, first = plan
                fn, vrs = slave.native_read(t, names)
                ops.append((Op(kind=OP_RECORD_GET, real=real, fn=address(fn), component=slave._c.value,
                               vr=address(vrs), n=len(names), dst=address(data) + first * data.itemsize,
                               stride=data.shape[1]), f"fmi2Get{t}", slave, (vrs, data)))
        return ops

    def advance(self, rows: int):
        """Count ``rows`` rows written by the C step loop (:meth:`native_records`)."""
        self._n += rows

    def __len__(self):
        return self._n

    def result(self) -> np.ndarray:
        """The rows recorded so far as a structured array, ``time`` first, then the variables
        in the order asked for."""
        dtype = [("time", np.float64)] + [(n, _RESULT_DTYPES[self._where[n][0]]) for n in self.names]
        out = np.zeros(self._n, dtype=dtype)
        out["time"] = self._time[:self._n]
        for name in self.names:
            t, col = self._where[name]
            out[name] = self._data[t][:self._n, col]
        return out


def write_csv(filename, result: np.ndarray, columns: Sequence[str] | None = None) -> None:
    """Write a result as ``fmpy.util.write_csv`` does, byte for byte, in half its time.

    fmpy's writer indexes the structured array element by element (``result[i][name]``):
    about 5 us per value here, so a 10 s run's 0.6 million values took 3 s to write, also
    after a Ctrl-C.  Here each column is converted once (``str`` of its Python values: the
    same shortest round-trip text as numpy's scalars, ``nan``, ``inf``, ``True``) and the
    rows are joined; what is left (about 2.5 us per value) is the shortest round-trip
    formatting of a double itself.  A field with a shape (not produced by our observers)
    falls back to fmpy.

    Args:
        filename: path of the CSV file.
        result: structured array with a ``time`` field [s] first (:meth:`TimeSeriesObserver.result`).
        columns: names to write after ``time`` (None: every field).
    """
    if columns is not None:
        result = result[["time"] + list(columns)]
    names = result.dtype.names
    if any(result.dtype[n].shape for n in names):
        from fmpy.util import write_csv as fmpy_write_csv
        fmpy_write_csv(filename, result)
        return
    with open(filename, "w") as csv:
        csv.write(",".join(f'"{n}"' for n in names) + "\n")
        step = 65536                                   # bounded memory for the text of long runs
        for start in range(0, len(result), step):
            chunk = result[start:start + step]
            cols = [map(str, chunk[n].tolist()) for n in names]
            csv.writelines(",".join(row) + "\n" for row in zip(*cols))
