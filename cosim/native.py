"""The step loop in C: a run's per-step FMI calls, time tables and recording without Python.

Per communication step our master makes a fixed sequence of calls: time tables set inputs
(:class:`cosim.manipulator.TimeTable`), the algorithm's set / doStep / get calls on the shared
output arrays (:mod:`cosim.slave`), the observers' copies and reads into their preallocated
rows (:mod:`cosim.observer`).  Every one of them is a call of an FMU's C function with
arguments fixed for the whole run, so :class:`Execution` lays them out once as an array of
operations and a small C function runs that program for a block of steps: no Python object,
no ctypes call per step.  Between blocks (every :data:`cosim.execution.INTERRUPT_EVERY` steps
and at the grid indices Python hooks ask for) control is back in Python: scenario events,
progress, the interrupt flag.  The arithmetic is the Python loop's: ``t = t0 + k h`` in
IEEE double (compiled with ``-ffp-contract=off``), the same values passed to the same FMI
functions in the same order, so the results are bit for bit those of the Python loop
(tests/test_master.py compares them).

The C source below is compiled once per machine with the system's C compiler (``cc``, or
``$CC``) into a cache (``$XDG_CACHE_HOME/apvsea-cosim``, else ``~/.cache/apvsea-cosim``, else
the temporary folder), named by the hash of the source.  Without a compiler, or with
``COSIM_NATIVE=0`` in the environment, the execution runs its Python loop
(:func:`available` says which).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from ctypes import POINTER, Structure, c_double, c_int, c_long, c_size_t, c_void_p
from pathlib import Path

SOURCE = r"""
#include <stddef.h>
typedef int (*set_real_t)(void *, const unsigned *, size_t, const double *);
typedef int (*set_int_t)(void *, const unsigned *, size_t, const int *);
typedef int (*get_real_t)(void *, const unsigned *, size_t, double *);
typedef int (*get_int_t)(void *, const unsigned *, size_t, int *);
typedef int (*do_step_t)(void *, double, double, int);

enum { OP_TABLE = 0, OP_SET = 1, OP_STEP = 2, OP_GET = 3, OP_RECORD_TIME = 4, OP_RECORD_TAKE = 5,
       OP_RECORD_GET = 6 };

typedef struct {
    int kind;            /* OP_* */
    int real;            /* 1: fmi2Real (double), 0: fmi2Integer / fmi2Boolean (int) */
    void *fn;            /* the FMI function */
    void *component;     /* fmi2Component */
    const unsigned *vr;  /* value references */
    size_t n;            /* number of values */
    void *src;           /* OP_SET, OP_RECORD_TAKE: shared outputs; OP_TABLE: the table */
    const ptrdiff_t *index; /* OP_SET, OP_RECORD_TAKE: gather indices into src */
    void *dst;           /* OP_SET: buffer; OP_GET: destination; OP_RECORD_*: row 0, first column */
    long stride;         /* OP_RECORD_*: elements per row */
    long first;          /* OP_TABLE: grid index of the table's first row */
} op_t;

/* Steps k0 .. k1-1.  Returns -1, or the index of the op that returned a status > Warning
   (*status), with *done the steps completed before the failing one. */
int cosim_run(const op_t *ops, int nops, long k0, long k1, double t0, double h, long row0,
              long *done, int *status)
{
    for (long k = k0; k < k1; k++) {
        double t = t0 + (double)k * h;
        double t_next = t0 + (double)(k + 1) * h;
        long row = row0 + (k - k0);
        for (int i = 0; i < nops; i++) {
            const op_t *o = &ops[i];
            int s = 0;
            size_t j;
            switch (o->kind) {
            case OP_TABLE:
                if (o->real)
                    s = ((set_real_t)o->fn)(o->component, o->vr, o->n,
                                            (const double *)o->src + (k - o->first) * (long)o->n);
                else
                    s = ((set_int_t)o->fn)(o->component, o->vr, o->n,
                                           (const int *)o->src + (k - o->first) * (long)o->n);
                break;
            case OP_SET:
                if (o->real) {
                    double *b = (double *)o->dst; const double *y = (const double *)o->src;
                    for (j = 0; j < o->n; j++) b[j] = y[o->index[j]];
                    s = ((set_real_t)o->fn)(o->component, o->vr, o->n, b);
                } else {
                    int *b = (int *)o->dst; const int *y = (const int *)o->src;
                    for (j = 0; j < o->n; j++) b[j] = y[o->index[j]];
                    s = ((set_int_t)o->fn)(o->component, o->vr, o->n, b);
                }
                break;
            case OP_STEP:
                s = ((do_step_t)o->fn)(o->component, t, h, 1);
                break;
            case OP_GET:
                if (o->real) s = ((get_real_t)o->fn)(o->component, o->vr, o->n, (double *)o->dst);
                else s = ((get_int_t)o->fn)(o->component, o->vr, o->n, (int *)o->dst);
                break;
            case OP_RECORD_TIME:
                ((double *)o->dst)[row] = t_next;
                break;
            case OP_RECORD_TAKE:
                if (o->real) {
                    double *b = (double *)o->dst + row * o->stride; const double *y = (const double *)o->src;
                    for (j = 0; j < o->n; j++) b[j] = y[o->index[j]];
                } else {
                    int *b = (int *)o->dst + row * o->stride; const int *y = (const int *)o->src;
                    for (j = 0; j < o->n; j++) b[j] = y[o->index[j]];
                }
                break;
            case OP_RECORD_GET:
                if (o->real) s = ((get_real_t)o->fn)(o->component, o->vr, o->n, (double *)o->dst + row * o->stride);
                else s = ((get_int_t)o->fn)(o->component, o->vr, o->n, (int *)o->dst + row * o->stride);
                break;
            }
            if (s > 1) {
                *done = k - k0;
                *status = s;
                return i;
            }
        }
    }
    *done = k1 - k0;
    return -1;
}
"""

OP_TABLE, OP_SET, OP_STEP, OP_GET, OP_RECORD_TIME, OP_RECORD_TAKE, OP_RECORD_GET = range(7)
RECORD_KINDS = (OP_RECORD_TIME, OP_RECORD_TAKE, OP_RECORD_GET)


class Op(Structure):
    """One operation of the step program (the C struct ``op_t``)."""

    _fields_ = [("kind", c_int), ("real", c_int), ("fn", c_void_p), ("component", c_void_p),
                ("vr", c_void_p), ("n", c_size_t), ("src", c_void_p), ("index", c_void_p),
                ("dst", c_void_p), ("stride", c_long), ("first", c_long)]


_lib: list = []          # [CDLL or None] once tried


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "apvsea-cosim"


def _compile() -> ctypes.CDLL | None:
    tag = hashlib.sha256(SOURCE.encode()).hexdigest()[:16]
    for folder in (_cache_dir(), Path(tempfile.gettempdir()) / f"apvsea-cosim-{os.getuid()}"):
        path = folder / f"loop-{tag}.so"
        if path.exists():
            try:
                return ctypes.CDLL(str(path))
            except OSError:
                pass
        cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
        if cc is None:
            return None
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=folder) as tmp:
                src, out = Path(tmp) / "loop.c", Path(tmp) / "loop.so"
                src.write_text(SOURCE)
                subprocess.run([cc, "-O2", "-shared", "-fPIC", "-ffp-contract=off", "-o", str(out), str(src)],
                               check=True, capture_output=True, timeout=120)
                os.replace(out, path)          # atomic: concurrent workers may compile alike
            return ctypes.CDLL(str(path))
        except (OSError, subprocess.SubprocessError):
            continue
    return None


def library() -> ctypes.CDLL | None:
    """The compiled step loop (compiled on first use), or None: no compiler, or
    ``COSIM_NATIVE=0``."""
    if os.environ.get("COSIM_NATIVE", "1") == "0":
        return None
    if not _lib:
        lib = _compile()
        if lib is not None:
            lib.cosim_run.restype = c_int
            lib.cosim_run.argtypes = [POINTER(Op), c_int, c_long, c_long, c_double, c_double, c_long,
                                      POINTER(c_long), POINTER(c_int)]
        _lib.append(lib)
    return _lib[0]


def available() -> bool:
    """Whether executions run their steps in C (:func:`library`)."""
    return library() is not None


def address(obj) -> int:
    """The address of a ctypes function, array or pointer, or of a numpy array's data."""
    if hasattr(obj, "ctypes") and hasattr(obj, "dtype"):
        return obj.ctypes.data
    return ctypes.cast(obj, c_void_p).value
