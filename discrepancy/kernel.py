"""The batched simulations of the replays compiled: APVSEA (a C loop around the plant's
generated sub-step) and the single axis (:func:`axis_run`).

:func:`discrepancy.apvsea.simulate` integrates a batch of columns (windows or parameter sets)
sample by sample.  In numpy every sample costs some 200 array operations, whatever the batch:
the interpreter's overhead, not the arithmetic, set the diagnosis's cost.  ``_batch.c`` runs
the same loop in C on the plant's generated sub-step (``fmus/me_c/apvsea_generated.h``, the
C twin of :mod:`plant_model._equations_np`: one bond graph, one set of operations), about
2-20 times faster per column-sample and without the per-sample overhead.  The axis replay
(:mod:`discrepancy.replay`) runs :meth:`plant_model.axis.Axis.run`'s loop the same way
(``axis_batch``: that loop's operations in C, in the same order).

The library is compiled on first use with the compiler the compiled plant FMU uses
(:func:`fmus.build_me.find_compiler`, its flags) into :func:`cache_dir`, named by a hash of
the sources and the command, so a changed source is never run stale; the file is written
under a temporary name and renamed (processes may build it at once).  Without a compiler,
or with ``APVSEA_REPLAY=numpy`` in the environment, :func:`load` returns ``None`` and the
numpy loop runs (same physics; results agree to rounding, ``tests/test_diagnose_cost.py``).
"""
from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import scipy.linalg  # noqa: F401  (loads scipy's own OpenBLAS, so that one_blas_thread finds it too)

from fmus.build_me import CFLAGS, SRC, BuildError, find_compiler

SOURCE = Path(__file__).resolve().parent / "_batch.c"
HEADER = SRC / "apvsea_generated.h"
#: ``V_rigid``, ``V_backlash`` of the generated header.
VARIANT = {"rigid": 0, "backlash": 2}
_LIB: dict[str, object] = {}
_D = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_I = np.ctypeslib.ndpointer(dtype=np.int64, flags="C_CONTIGUOUS")


def cache_dir() -> Path:
    """Folder of the compiled library: ``$APVSEA_CACHE``, else ``$XDG_CACHE_HOME/apvsea-rfdi``
    (default ``~/.cache/apvsea-rfdi``), else the temporary folder's ``apvsea-rfdi-<uid>``."""
    if os.environ.get("APVSEA_CACHE"):
        return Path(os.environ["APVSEA_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or (Path.home() / ".cache" if Path.home().is_dir() else None)
    if base is not None:
        return Path(base) / "apvsea-rfdi"
    return Path(tempfile.gettempdir()) / f"apvsea-rfdi-{os.getuid()}"


def build() -> Path:
    """The compiled library (built if missing); raises :class:`fmus.build_me.BuildError`."""
    cc = find_compiler()
    cmd = [cc, *CFLAGS, "-I", str(SRC)]
    key = hashlib.sha256("\0".join(cmd).encode() + SOURCE.read_bytes() + HEADER.read_bytes()).hexdigest()[:16]
    folder = cache_dir()
    lib = folder / f"apvsea_batch_{key}.so"
    if lib.exists():
        return lib
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".apvsea_batch_", suffix=".so", dir=folder)
    os.close(fd)
    try:
        r = subprocess.run([*cmd, "-o", tmp, str(SOURCE), "-lm"], capture_output=True, text=True)
        if r.returncode != 0:
            raise BuildError(f"compiling {SOURCE.name} failed:\n{r.stderr}")
        os.replace(tmp, lib)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib


def _library():
    """The compiled library (``ctypes.CDLL``), or ``None`` (no compiler, a failed build, or
    ``APVSEA_REPLAY=numpy``)."""
    if os.environ.get("APVSEA_REPLAY", "").lower() == "numpy":
        return None
    if "lib" not in _LIB:
        try:
            lib = ctypes.CDLL(str(build()))
        except (BuildError, OSError):
            lib = None
        else:
            lib.apvsea_batch.restype = None
            lib.apvsea_batch.argtypes = [ctypes.c_int, ctypes.c_long, ctypes.c_long, ctypes.c_int, _I, _D, _I, _D, _D,
                                         ctypes.c_void_p, ctypes.c_double, ctypes.c_double, _D]
            lib.axis_batch.restype = None
            lib.axis_batch.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_int, *[ctypes.c_double] * 4,
                                       ctypes.c_int, *[ctypes.c_double] * 3, ctypes.c_int, ctypes.c_double,
                                       ctypes.c_double, _D, _D, _D, _D, ctypes.c_double, _D, _D]
        _LIB["lib"] = lib
    return _LIB["lib"]


def load():
    """The library's ``apvsea_batch`` function, or ``None`` (numpy loop: no compiler, a failed
    build, or ``APVSEA_REPLAY=numpy``)."""
    lib = _library()
    return None if lib is None else lib.apvsea_batch


def load_axis():
    """The library's ``axis_batch`` function, or ``None`` (as :func:`load`)."""
    lib = _library()
    return None if lib is None else lib.axis_batch


def engine() -> str:
    """``"c"`` or ``"numpy"``: what :func:`discrepancy.apvsea.simulate` and
    :func:`axis_run` run on."""
    return "c" if load() is not None else "numpy"


def simulate(fn, variant: str, P: np.ndarray, col_model: np.ndarray, X0: np.ndarray, tau: np.ndarray,
             tau_h, dt: float, substeps: int, fine: np.ndarray) -> np.ndarray:
    """True ``(theta_m, theta_o, x)``, shape ``(3, B, L)``, of the batch (see ``_batch.c``);
    ``fine`` the contact sub-steps of each row of ``P``."""
    B, L = tau.shape
    out = np.empty((3, B, L))
    tau = np.ascontiguousarray(tau, dtype=np.float64)
    X0 = np.ascontiguousarray(X0, dtype=np.float64)
    if np.ndim(tau_h):
        th = np.ascontiguousarray(np.broadcast_to(np.asarray(tau_h, float), (B, L)))
        ptr, th0 = th.ctypes.data, 0.0
    else:
        ptr, th0 = None, float(tau_h)
    fn(VARIANT[variant], B, L, int(substeps), np.ascontiguousarray(fine, dtype=np.int64),
       np.ascontiguousarray(P, dtype=np.float64),
       np.ascontiguousarray(col_model, dtype=np.int64), X0, tau, ptr, th0, float(dt), out)
    return out


def axis_run(axis, u: np.ndarray, dt: float, y0, v0, out0=None, substeps: int = 1) -> np.ndarray:
    """:meth:`plant_model.axis.Axis.run` of a batch ``u`` ``(B, L)`` (already delayed) in C
    where the library is at hand (``_batch.c`` ``axis_batch``, the same operations: results
    agree to rounding, ``tests/test_diagnose_cost.py``), else :meth:`~plant_model.axis.Axis.run`
    itself.  Readings [m], shape ``(B, L)``."""
    fn = load_axis()
    u = np.asarray(u, dtype=float)
    if fn is None or u.ndim != 2:
        return axis.run(u, dt, y0=y0, v0=v0, substeps=substeps, out0=out0)
    B, L = u.shape
    p, e = axis.params, axis.effects
    sat = e.get("torque_saturation")
    force = np.ascontiguousarray(p["gain"] * (np.clip(u, -sat["u_max"], sat["u_max"]) if sat else u))
    cf, off, cub = e.get("coulomb_friction"), e.get("offset"), e.get("cubic_stiffness")

    def col(v):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=float), (B,)))
    y0 = col(y0)
    out = np.empty((B, L))
    state = np.empty((3, B))
    fn(B, L, int(substeps), p["m"], p["c"], p["k"], off["F0"] if off else 0.0,
       cf is not None, *((cf["Fc"], cf["dFc"], cf["v_s"]) if cf else (0.0, 0.0, 1.0)),
       cub is not None, cub["k3"] if cub else 0.0, e.get("backlash", {}).get("width", 0.0),
       force, y0, col(v0), y0 if out0 is None else col(out0), float(dt), out, state)
    return out


def _blas_libraries() -> list:
    """``(set, get)`` thread-count functions of every OpenBLAS loaded in this process (numpy's
    and scipy's each bundle one), found in ``/proc/self/maps`` (Linux); empty elsewhere."""
    if "blas" in _LIB:
        return _LIB["blas"]
    found, paths = [], set()
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line and line.rstrip().endswith(".so")}
    except OSError:
        pass
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for suffix in ("64_", "_64_", ""):
            setter = getattr(lib, f"scipy_openblas_set_num_threads{suffix}", None)
            getter = getattr(lib, f"scipy_openblas_get_num_threads{suffix}", None)
            if setter is None or getter is None:
                setter, getter = getattr(lib, "openblas_set_num_threads", None), getattr(lib, "openblas_get_num_threads", None)
            if setter is not None and getter is not None:
                setter.restype, setter.argtypes, getter.restype = None, [ctypes.c_int], ctypes.c_int
                found.append((setter, getter))
                break
    _LIB["blas"] = found
    return found


@contextlib.contextmanager
def one_blas_thread():
    """Run the block with every loaded OpenBLAS on one thread, restoring the counts after.

    The diagnosis's linear algebra is small (the fit's SVD of a 24000 x 8 Jacobian, 8 x 8
    solves): OpenBLAS's threads, two on a two-core machine, spin and wait more than they
    compute; measured on the shared machine, the SVD took 66 ms of CPU on two threads against
    10 ms on one.  One thread also makes the results independent of the machine's core count."""
    libs = _blas_libraries()
    before = [get() for _, get in libs]
    for setter, _ in libs:
        setter(1)
    try:
        yield
    finally:
        for (setter, _), n in zip(libs, before):
            setter(n)


def single_threaded(fn):
    """``fn`` run inside :func:`one_blas_thread`."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with one_blas_thread():
            return fn(*args, **kwargs)
    return wrapper
