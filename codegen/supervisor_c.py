"""The supervisor as C: ``fmus/sup_c/rfdi_core_generated.h`` (its per-sample code, stage a of issue 13
item 1) and ``rfdi_vars_generated.h`` (the compiled FMU's variable table, the pythonfmu slave's
own, stage b).

Printed from the same sources as the Python supervisor, so that the compiled supervisor does
the same IEEE operations in the same order:

* the residual filter, residuals and adaptive thresholds (``Fdi_*``): from the ARR terms of
  :func:`codegen.arrs.fused_model`, the derivation ``rfdi_fmu/_arrs.py``'s ``fused_fdi`` is
  printed from, statement for statement (coefficients through the one sympy printer);
* the decision (``Decision_update_<policy>``) and the controllers' rate filter
  (``Rates_step``): the statements of :mod:`codegen.unrolled`'s ``rfdi_fmu/_decision.py`` and
  ``rfdi_fmu/_differentiator.py``, printed as C;
* the controllers (``SineReference``, ``CompressionPID``, ``CompressionReference``): translated
  from the source of :mod:`rfdi_fmu.controllers` by :mod:`codegen.pyc`;
* the supervisor's FTC control step and its helpers (:data:`SUPERVISOR_METHODS`: sensor
  substitution eqs. 20-21, speed supervision, nominal / ZGC / stop, the readings' check and
  hold, the monitor-mode torque check), translated from
  :class:`rfdi_fmu.supervisor.Supervisor`'s source, with ``Supervisor_load`` / ``_store`` (the
  struct as an array of doubles, for tests and FMU state).

* the filters' discretisation and noise gains (``Discretisation``): translated from
  :mod:`rfdi_fmu.startup`, which ``differentiator.discretise`` and ``l1_gain`` use (no BLAS in
  the supervisor: docs/rfdi.md).

Not yet here (fmus/sup_c/README.md): the rest of the supervisor's step and the multiple-model
isolation.
"""
from __future__ import annotations

from pathlib import Path

import sympy as sp

from rfdi_fmu import controllers
from rfdi_fmu.rfdi_supervisor_slave import RFDI_Supervisor
from rfdi_fmu.settings import PARAMETERS, POLICIES
from rfdi_fmu.startup import Discretisation
from rfdi_fmu.supervisor import Supervisor

from . import arrs
from .printer import Printer
from .pyc import PRELUDE, ClassTranslator, c_float, params_struct
from .unrolled import DECISION_SIZES, STEPPERS

ROOT = Path(__file__).resolve().parent.parent
TARGET = ROOT / "fmus" / "sup_c" / "rfdi_core_generated.h"
CONTROLLER_CLASSES = (controllers.SineReference, controllers.CompressionPID, controllers.CompressionReference)

_PC = Printer("c")


def _coef_c(expr) -> str:
    expr = sp.simplify(expr.subs(sp.Symbol(arrs.TORQUE_GAIN, real=True), 1))
    return _PC.doprint(expr)


def fdi() -> list[str]:
    """C of ``fused_fdi``: struct ``Fdi``, ``Fdi_init``, ``Fdi_load``, ``Fdi_step``."""
    names, arr_names, filtered, terms, unc, _ = arrs.fused_model()
    n, ch = arrs.FILTER_ORDER, arrs.CHANNELS
    consts = [f"f{j}_{i}" for j in range(n) for i in range(n)]
    consts += [f"gp{j}_{c}" for j in range(n) for c in ch] + [f"gn{j}_{c}" for j in range(n) for c in ch]
    consts += [f"floor_{i}" for i in range(len(arr_names))]
    coef_lines = []
    for i, tt in enumerate(terms):
        for k, (_, _, c) in enumerate(tt):
            consts.append(f"c{i}_{k}")
            coef_lines.append(f"    s->c{i}_{k} = (double)({_coef_c(c)});")
        for m, (name, zt) in enumerate(unc[i]):
            consts.append(f"d{i}_{m}")
            coef_lines.append(f"    s->d{i}_{m} = p->delta_{name};")
            for k, (_, _, c) in enumerate(zt):
                consts.append(f"c{i}_{m}_{k}")
                coef_lines.append(f"    s->c{i}_{m}_{k} = (double)({_coef_c(c)});")
    state = [f"h{j}_{c}" for c in ch for j in range(n)] + [f"u_{c}" for c in ch]
    out = ["typedef struct {  /* rfdi_fmu._arrs.fused_fdi: constants, then the filter state */"]
    out += [f"    double {v};" for v in consts + state]
    out += ["} Fdi;", "",
            "static void Fdi_init(Fdi *s, const Params *p, const double phi[%d][%d], const double g_prev[%d][%d],"
            % (n, n, n, len(ch)),
            "                     const double g_now[%d][%d], const double floor_[%d])" % (n, len(ch), len(arr_names)),
            "{"]
    out += [f"    const double {v} = p->{v};" for v in names]
    out += [f"    s->f{j}_{i} = phi[{j}][{i}];" for j in range(n) for i in range(n)]
    out += [f"    s->gp{j}_{c} = g_prev[{j}][{k}];" for j in range(n) for k, c in enumerate(ch)]
    out += [f"    s->gn{j}_{c} = g_now[{j}][{k}];" for j in range(n) for k, c in enumerate(ch)]
    out += [f"    s->floor_{i} = floor_[{i}];" for i in range(len(arr_names))]
    out += coef_lines
    out += [f"    (void){v};" for v in names]
    out += [f"    s->{v} = 0.0;" for v in state]
    out += ["}", "", f"static void Fdi_load(Fdi *s, const double z[{n}][{len(ch)}], const double u_prev[{len(ch)}])", "{"]
    out += [f"    s->h{j}_{c} = z[{j}][{k}];" for k, c in enumerate(ch) for j in range(n)]
    out += [f"    s->u_{c} = u_prev[{k}];" for k, c in enumerate(ch)]
    out += ["}", "",
            "/* one sample: out = (r_1..r_n, a_1..a_n) */",
            "static void Fdi_step(Fdi *s, double theta_m, double theta_o, double x, double tau_cmd, double *out)",
            "{", "    const double sin_theta_o = sin(theta_o);"]

    def v(name):
        return name if name in ch else f"s->{name}"

    for c in ch:
        for j in range(n):
            rhs = " + ".join(f"s->f{j}_{i} * s->h{i}_{c}" for i in range(n)) + f" + s->gp{j}_{c} * s->u_{c} + s->gn{j}_{c} * {c}"
            out.append(f"    const double n{j}_{c} = {rhs};")
        out += [f"    s->h{j}_{c} = n{j}_{c};" for j in range(n)]
        out.append(f"    s->u_{c} = {c};")

    def value(i, c, o):
        return f"s->h{o}_{ch[c]}" if filtered[i] else ch[c]

    def linear(i, tt, prefix):
        return " + ".join(f"s->{prefix}_{k} * {value(i, c, o)}" for k, (c, o, _) in enumerate(tt)) or "0.0"

    for i in range(len(arr_names)):
        out.append(f"    out[{i}] = {linear(i, terms[i], f'c{i}')};")
        parts = [f"s->d{i}_{m} * fabs({linear(i, zt, f'c{i}_{m}')})" for m, (_, zt) in enumerate(unc[i])]
        out.append(f"    out[{len(arr_names) + i}] = {' + '.join(parts + [f's->floor_{i}'])};")
    out += ["}", ""]
    return out


def decision() -> list[str]:
    """C of ``rfdi_fmu._decision.update_<n>_<policy>``."""
    (n,) = DECISION_SIZES
    idx = range(n)
    out = ["typedef struct {  /* rfdi_fmu.decision.Decision (plain-float state) */",
           "    double nu, doubt_limit, h, cap;",
           f"    double doubt_state[{n}], cusum_state[{n}];",
           f"    int alarm_state[{n}];",
           "} Decision;", ""]
    alarm = {0: "m{i} > constant[{i}]", 1: "m{i} > a{i}", 2: "d{i} >= s->doubt_limit", 3: "g{i} >= s->h"}
    for policy in range(len(POLICIES)):
        out += [f"/* Decision.update for {n} ARRs, policy {policy} ({POLICIES[policy]}) */",
                f"static void Decision_update_{policy}(Decision *s, const double *r, const double *adaptive, "
                "const double *constant)", "{"]
        out += [f"    const double m{i} = fabs(r[{i}]), a{i} = adaptive[{i}];" for i in idx]
        out += [f"    const double d{i} = m{i} > a{i} ? s->doubt_state[{i}] + 1.0 : 0.0;" for i in idx]
        out += [f"    const double z{i} = m{i} / (a{i} < 1e-300 ? 1e-300 : a{i});" for i in idx]
        out += [f"    double g{i} = s->cusum_state[{i}] + (z{i} > s->cap ? s->cap : z{i}) - s->nu;" for i in idx]
        out += [f"    g{i} = g{i} <= 0.0 ? 0.0 : g{i};" for i in idx]
        out += [f"    s->doubt_state[{i}] = d{i};" for i in idx]
        out += [f"    s->cusum_state[{i}] = g{i};" for i in idx]
        out += [f"    s->alarm_state[{i}] = {alarm[policy].format(i=i)};" for i in idx]
        out += ["    (void)constant;", "}", ""]
    return out


def rates() -> list[str]:
    """C of ``rfdi_fmu._differentiator.make_<order>_<channels>_<output>``."""
    ((n, m, output),) = STEPPERS
    out = ["typedef struct {  /* Differentiator.scalar_stepper: constants, started, state */",
           f"    double F[{n}][{n}], GP[{n}][{m}], GN[{n}][{m}];",
           "    int started;",
           f"    double z[{n}][{m}], p[{m}];",
           "} Rates;", "",
           f"/* one sample of the order-{n} filter over {m} channels: out[c] = s^{output} H u_c */",
           f"static void Rates_step(Rates *s, const double *u, double *out)", "{",
           "    int c;",
           "    if (!s->started) {",
           "        s->started = 1;",
           f"        for (c = 0; c < {m}; c++) {{",
           "            s->z[0][c] = s->p[c] = u[c];"]
    out += [f"            s->z[{j}][c] = 0.0;" for j in range(1, n)]
    out += [f"            out[c] = s->z[{output}][c];", "        }", "        return;", "    }",
            f"    for (c = 0; c < {m}; c++) {{"]
    for j in range(n):
        rhs = " + ".join(f"s->F[{j}][{i}] * s->z[{i}][c]" for i in range(n)) + f" + s->GP[{j}][c] * s->p[c] + s->GN[{j}][c] * u[c]"
        out.append(f"        const double n{j} = {rhs};")
    out += [f"        s->z[{j}][c] = n{j};" for j in range(n)]
    out += ["        s->p[c] = u[c];", f"        out[c] = s->z[{output}][c];", "    }", "}", ""]
    return out


SUPERVISOR_METHODS = ("time", "_check_sensors", "brake", "_control", "_applied", "_readings")
"""Methods of :class:`rfdi_fmu.supervisor.Supervisor` translated so far (the rest: README)."""


def supervisor_translator(subs=None) -> ClassTranslator:
    """The translator of the supervisor's methods in :data:`SUPERVISOR_METHODS` (attribute types
    from a default instance)."""
    if subs is None:
        subs = {cls: ClassTranslator(cls) for cls in CONTROLLER_CLASSES}
    return ClassTranslator(Supervisor, instance=Supervisor(), methods=SUPERVISOR_METHODS,
                           arg_types={("_control", "rates"): ("double", 4), ("_readings", "values"): ("double", 3)},
                           subs=subs)


def generate() -> str:
    parts = ["/* GENERATED by codegen/supervisor_c.py from the Python supervisor's sources -- do not edit.",
             " * Compile with -ffp-contract=off: every operation rounded as in Python. */",
             "#ifndef RFDI_CORE_GENERATED_H", "#define RFDI_CORE_GENERATED_H", "#include <math.h>", "#include <stdlib.h>", "",
             PRELUDE, params_struct([p.name for p in PARAMETERS]), ""]
    subs = {}
    for cls in CONTROLLER_CLASSES:
        subs[cls] = t = ClassTranslator(cls)
        parts += [t.struct(), "", t.functions(), ""]
    disc = ClassTranslator(Discretisation)
    parts += [disc.struct(), "", disc.functions(), ""]
    parts += fdi() + decision() + rates()
    sup = supervisor_translator(subs)
    parts += [sup.struct(), "", sup.functions(), "", sup.state_functions(), ""]
    parts.append("#endif")
    return "\n".join(parts) + "\n"




# ---------------------------------------------------------------------- FMU variables (stage b)
VARIABLES = ROOT / "fmus" / "sup_c" / "rfdi_vars_generated.h"


def _slave_xml():
    return RFDI_Supervisor(instance_name="codegen", resources="", visible=False).to_xml()


def variables_header() -> str:
    """``rfdi_vars_generated.h``: per variable of the pythonfmu slave (its own declarations, so the
    same names and value references) the value reference, type, causality and, for a
    parameter, its offset in ``Params``; and ``PARAMS_DEFAULT``, every parameter's default
    (``rfdi_fmu.settings``, the slave's start values) -- the compiled FMU's tables.  Its
    modelDescription is not generated here: it is the slave's ``to_xml()`` finished at build
    time like every FMU's (``fmus/metadata.py`` on main), see fmus/sup_c/README.md."""
    root = _slave_xml()
    names = {p.name for p in PARAMETERS}
    rows, defines = [], []
    for v in root.find("ModelVariables"):
        name, vr, caus = v.get("name"), int(v.get("valueReference")), v.get("causality")
        kind = v[0].tag[0]
        offset = f"offsetof(Params, {name})" if caus == "parameter" and name in names else "-1"
        if caus == "parameter" and name not in names:
            raise ValueError(f"parameter {name} of the slave is not in rfdi_fmu.settings.PARAMETERS")
        defines.append(f"#define VR_{name} {vr}")
        rows.append(f'    {{{vr}, \'{kind}\', CAUS_{caus.upper()}, {offset}, "{name}"}},')
    return "\n".join([
        "/* GENERATED by codegen/supervisor_c.py from the pythonfmu slave's declarations -- do not edit. */",
        "#ifndef RFDI_VARS_GENERATED_H", "#define RFDI_VARS_GENERATED_H", "#include <stddef.h>", "",
        "enum { CAUS_PARAMETER, CAUS_INPUT, CAUS_OUTPUT };", "",
        "typedef struct { unsigned vr; char type; int causality; long param_offset; const char *name; } VarInfo;", "",
        *defines, "", f"#define N_VARS {len(rows)}", "static const VarInfo VARS[N_VARS] = {", *rows, "};", "",
        "/* every parameter's default (rfdi_fmu.settings), in Params order */",
        "static const Params PARAMS_DEFAULT = {",
        *[f"    {c_float(float(p.default))},  /* {p.name} [{p.unit}] */" for p in PARAMETERS], "};", "#endif", ""])


def files() -> dict[Path, str]:
    """Generated path -> text."""
    return {TARGET: generate(), VARIABLES: variables_header()}
