"""Build-time code generation: the project's generated modules, from the bond graph and the
declarations, through one sympy printer (:mod:`codegen.printer`).

Modules, one per target (each has ``files() -> {path: text}``):

* :mod:`codegen.plant`: ``plant_model/_equations.py`` (math) and ``_equations_np.py`` (numpy);
* :mod:`codegen.plant_c`: ``fmus/me_c/apvsea_generated.h`` and ``modelDescription.xml``;
* :mod:`codegen.arrs`: ``rfdi_fmu/_arrs.py``;
* :mod:`codegen.unrolled`: ``rfdi_fmu/_decision.py``, ``rfdi_fmu/_differentiator.py``;
* :mod:`codegen.supervisor_c`: ``fmus/sup_c/rfdi_core_generated.h`` (the supervisor's per-sample
  code as C, partly through the Python-subset translator :mod:`codegen.pyc`).

The generated files are committed and imported; nothing at run time imports this package or
sympy.  ``python -m codegen`` rewrites them all; ``tests/test_codegen.py`` checks them fresh.
"""
from __future__ import annotations

from pathlib import Path

from . import arrs, plant, plant_c, supervisor_c, unrolled

GENERATORS = (plant, plant_c, arrs, unrolled, supervisor_c)


def files() -> dict[Path, str]:
    """Every generated path -> its text today."""
    out: dict[Path, str] = {}
    for g in GENERATORS:
        out.update(g.files())
    return out
