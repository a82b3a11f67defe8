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
* the supervisor's step (:data:`SUPERVISOR_METHODS`: ``_step`` -- ``step`` on numbers --, the
  readings' check and hold, the FTC switch, the residuals with the first sample, the
  torque-delay detection, sensor substitution eqs. 20-21, speed supervision, nominal / ZGC /
  stop, the monitor-mode torque check, the delay line), translated from
  :class:`rfdi_fmu.supervisor.Supervisor`'s source, the generated closures it calls mapped to
  their C (:data:`EXTERNS`), with ``Supervisor_load`` / ``_store`` (its attributes as an array
  of doubles, for tests);
* the multiple-model isolation (``MultipleModel``): translated from :mod:`rfdi_fmu.isolation`;
* the filters' discretisation and noise gains (``Discretisation``): translated from
  :mod:`rfdi_fmu.startup`, which ``differentiator.discretise`` and ``l1_gain`` use (no BLAS in
  the supervisor: docs/rfdi.md);
* the interface (:data:`IFACE_DOC`, at the top of the header): ``Supervisor_init`` (every
  attribute's value after ``Supervisor.__init__``, the start-up constants printed from the ARR
  derivation as ``Thresholds`` / ``MultipleModel.__init__`` compute them: :func:`startup`,
  :func:`_field_init`, :func:`_iso_init`; codegen fails on an attribute without a start value),
  ``Supervisor_step``, ``Supervisor_outputs``.
"""
from __future__ import annotations

import math
from pathlib import Path

import sympy as sp

from rfdi_fmu import controllers
from rfdi_fmu.change_test import LAG_MAX, ChangeTest
from rfdi_fmu.align import Align
from rfdi_fmu.force_test import ForceTest
from rfdi_fmu.rfdi_supervisor_slave import RFDI_Supervisor
from rfdi_fmu.settings import PARAMETERS, POLICIES
from rfdi_fmu.startup import Discretisation
from rfdi_fmu.isolation import GRID_FIRST_S, GRID_STEP_S, STILL_NEVER, STILL_PROBABILITY, LOOKBACK_MAX, R1, R4, MultipleModel
from rfdi_fmu.supervisor import ARRS as _A, TAU, Supervisor

from . import arrs
from .printer import Printer
from .pyc import PRELUDE, ClassTranslator, Extern, c_float, params_struct
from .unrolled import DECISION_SIZES, STEPPERS

ROOT = Path(__file__).resolve().parent.parent
TARGET = ROOT / "fmus" / "sup_c" / "rfdi_core_generated.h"
CONTROLLER_CLASSES = (controllers.SineReference, controllers.CompressionPID, controllers.CompressionReference,
                      ChangeTest, ForceTest, Align)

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

    tail = []
    for i in range(len(arr_names)):
        tail.append(f"    out[{i}] = {linear(i, terms[i], f'c{i}')};")
        parts = [f"s->d{i}_{m} * fabs({linear(i, zt, f'c{i}_{m}')})" for m, (_, zt) in enumerate(unc[i])]
        tail.append(f"    out[{len(arr_names) + i}] = {' + '.join(parts + [f's->floor_{i}'])};")
    out += tail + ["}", ""]
    raw = {ch[c] for i in range(len(arr_names)) if not filtered[i] for c, _, _ in terms[i]}
    if not raw <= {"theta_m", "theta_o", "x"}:
        raise ValueError(f"an unfiltered ARR on {sorted(raw)}: Fdi_evaluate takes theta_m, theta_o, x")
    out += ["/* the fused code's evaluate: residuals and thresholds of the state as it is (the first sample) */",
            "static void Fdi_evaluate(Fdi *s, double theta_m, double theta_o, double x, double *out)", "{",
            "    (void)theta_m; (void)theta_o; (void)x;", *tail, "}", "",
            "/* Supervisor._fdi_start: the filter in steady state at u (derivatives 0) */",
            "static void Fdi_start(Fdi *s, double theta_m, double theta_o, double x, double sin_theta_o, double tau_cmd)",
            "{", f"    const double u[{len(ch)}] = {{{', '.join(ch)}}};",
            f"    double z[{n}][{len(ch)}] = {{{{0.0}}}};", "    int c;",
            f"    for (c = 0; c < {len(ch)}; c++) z[0][c] = u[c];",
            f"    Fdi_load(s, (const double (*)[{len(ch)}])z, u);", "}", ""]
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
    out += ["/* Decision.update of the policy; out[i]: the alarms (0/1) */",
            "static void Decision_update(Decision *s, int policy, const double *r, const double *adaptive,",
            "                            const double *constant, double *out)", "{", "    int i;", "    switch (policy) {"]
    out += [f"    case {k}: Decision_update_{k}(s, r, adaptive, constant); break;" for k in range(len(POLICIES) - 1)]
    out += [f"    default: Decision_update_{len(POLICIES) - 1}(s, r, adaptive, constant); break;", "    }",
            f"    for (i = 0; i < {n}; i++) out[i] = (double)s->alarm_state[i];", "}", ""]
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
    if m == 4:
        out += ["static void Rates_step4(Rates *s, double u0, double u1, double u2, double u3, double *out)",
                "{", "    const double u[4] = {u0, u1, u2, u3};", "    Rates_step(s, u, out);", "}", ""]
    return out



SUPERVISOR_METHODS = ("time", "_check_sensors", "brake", "_control", "_applied", "_readings", "_switch",
                      "_residuals", "_delay_step", "_step")
"""Methods of :class:`rfdi_fmu.supervisor.Supervisor` translated (``_step`` is ``step`` on numbers)."""
EXTERNS = {
    "_fdi_step": Extern("Fdi_step(&s->fdi_{sep}{args}, {out})", 8),
    "_fdi_evaluate": Extern("Fdi_evaluate(&s->fdi_{sep}{args}, {out})", 8),
    "_fdi_start": Extern("Fdi_start(&s->fdi_{sep}{args})"),
    "_rates": Extern("Rates_step4(&s->rates_{sep}{args}, {out})", 4),
    "_decide": Extern("Decision_update(&s->decision_, s->_policy{sep}{args}, {out})", 4),
    # Supervisor._iso_*: the isolator's methods with the supervisor's per-sample arrays
    "_iso_active": Extern("s->iso_.active", returns="int"),
    "_iso_update": Extern("MultipleModel_update(&s->iso_{sep}{args}, s->r_values, s->_thr, s->decision_.cusum_state, "
                          "s->unchanged, s->alarm_values)", returns="int"),
    "_iso_record": Extern("MultipleModel_record(&s->iso_{sep}{args}, s->r_values, s->_thr, s->decision_.cusum_state, "
                          "s->unchanged)"),
    "_iso_start": Extern("MultipleModel_start(&s->iso_, s->alarm_values)"),
    "_iso_decide": Extern("MultipleModel_decide_external(&s->iso_{sep}{args})"),
}
"""The supervisor's callables that are generated code in Python too (closures of rfdi_fmu._arrs,
_decision, _differentiator) -> their C; the isolator's wrappers -> the translated MultipleModel."""
EXTRA_FIELDS = ("Fdi fdi_;", "Decision decision_;", "Rates rates_;", "MultipleModel iso_;")
ISOLATION_METHODS = ("candidates", "decide_external", "record", "_row", "start", "_cusum_z", "_cusum_g", "_filter",
                     "_dot", "_advance", "update", "_decide")
"""Methods of :class:`rfdi_fmu.isolation.MultipleModel` translated (all but ``__init__``, ``reset``, ``name``)."""


def isolation_translator() -> ClassTranslator:
    arr = {("record", "r"): ("double", 4), ("record", "thr"): ("double", 4), ("record", "cusum"): ("double", 4),
           ("record", "unchanged"): ("int", 3), ("start", "alarms"): ("int", 4),
           ("_advance", "r"): ("double", 4), ("_advance", "thr"): ("double", 4), ("_advance", "unchanged"): ("int", 3),
           ("update", "r"): ("double", 4), ("update", "thr"): ("double", 4), ("update", "cusum"): ("double", 4),
           ("update", "unchanged"): ("int", 3), ("update", "alarms"): ("int", 4)}
    return ClassTranslator(MultipleModel, instance=Supervisor().isolator, methods=ISOLATION_METHODS, arg_types=arr)


def supervisor_translator(subs=None) -> ClassTranslator:
    """The translator of the supervisor's methods in :data:`SUPERVISOR_METHODS` (attribute types
    from a default instance)."""
    if subs is None:
        subs = {cls: ClassTranslator(cls) for cls in CONTROLLER_CLASSES}
    return ClassTranslator(Supervisor, instance=Supervisor(), methods=SUPERVISOR_METHODS,
                           arg_types={("_control", "rates"): ("double", 4), ("_readings", "values"): ("double", 3)},
                           subs=subs, externs=EXTERNS, extra_fields=EXTRA_FIELDS)


def generate() -> str:
    parts = ["/* GENERATED by codegen/supervisor_c.py from the Python supervisor's sources -- do not edit.",
             " * Compile with -ffp-contract=off: every operation rounded as in Python. */",
             IFACE_DOC,
             "#ifndef RFDI_CORE_GENERATED_H", "#define RFDI_CORE_GENERATED_H", "#include <math.h>", "#include <stdlib.h>",
             "#include <string.h>", "", f"#define M_PI_ {c_float(math.pi)}  /* math.pi */", "",
             PRELUDE, "/* Python's round() of a float to an int: ties to even (rint, default rounding mode) */",
             "static inline int py_round(double x) { return (int)rint(x); }", "",
             params_struct([p.name for p in PARAMETERS]), ""]
    subs = {}
    for cls in CONTROLLER_CLASSES:
        subs[cls] = t = ClassTranslator(cls)
        parts += [t.struct(), "", t.functions(), ""]
    disc = ClassTranslator(Discretisation)
    parts += [disc.struct(), "", disc.functions(), ""]
    parts += fdi() + decision() + rates()
    iso = isolation_translator()
    parts += [iso.struct(), "", iso.functions(), ""]
    sup = supervisor_translator(subs)
    parts += [sup.struct(), "", sup.functions(), "", sup.state_functions(), ""]
    parts += startup() + interface(sup, iso)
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


# ---------------------------------------------------------------------- the interface (stage b's core)
IFACE_DOC = """\
/* ======================================================================================
 * The compiled supervisor's interface (issue 13 item 1), at the end of this header:
 *
 *   typedef struct { ... } Supervisor;     plain data, no pointers: memcpy = the FMU state
 *   static int  Supervisor_init(Supervisor *s, const Params *p, double period);
 *       0 ok; SUP_ERR_PERIOD (period not > 0), SUP_ERR_POLICY (policy not 0..3),
 *       SUP_ERR_LOOKBACK (10 / (fdi_cutoff period) + 40 beyond the isolation's 1024-sample
 *       buffer), SUP_ERR_LAG (pot_delay beyond 63 control periods): the ValueErrors of
 *       rfdi_fmu.supervisor.Supervisor.__init__.  Every start-up constant
 *       (filters' discretisation, l1 noise gains, threshold floors, the isolation's extra
 *       bands, controllers) computed here from the parameters, as the Python supervisor does
 *       (no BLAS on either side: docs/rfdi.md, "No BLAS in the supervisor").
 *   static void Supervisor_step(Supervisor *s, double t_comm_start, const double *inputs);
 *       inputs[SUP_IN_<name>]: the slave's input variables in rfdi_vars_generated.h order
 *       (theta_m, theta_o, x, theta_ref, tau_applied, command as an exact double).
 *   static void Supervisor_outputs(const Supervisor *s, double *outputs);
 *       outputs[SUP_OUT_<name>]: every output of the slave in rfdi_vars_generated.h order,
 *       Integers as exact doubles: what rfdi_supervisor_slave.py's getters read after do_step.
 *
 * The FMI wrapper's job (what the pythonfmu slave does outside Supervisor.step):
 *   - parameters: the range check of each value when it is set (rfdi_fmu.settings
 *     Parameter.check: refused with fmi2Error naming it), then Supervisor_init again with
 *     the new Params (the slave rebuilds its supervisor after any parameter change);
 *   - the input `command` (0, 1, 2; else fmi2Error naming it) -- passed as inputs[SUP_IN_command];
 *   - doStep: the communication step must equal the period (|h - period| <= 1e-9 period,
 *     else fmi2Error with the slave's message); then Supervisor_step(s, t, inputs);
 *   - monitor_only outside {0, 1} is refused by the parameter check (not here);
 *   - Supervisor_init(s, &params, params.control_period) at exitInitializationMode (the slave's
 *     supervisor() / exit_initialization_mode), and after a parameter change before the next step.
 *
 * The struct is about 160 kB (the isolation's replay buffer): allocate it, do not put it on a
 * small stack.  State: SUPERVISOR_STEP_COMPLETE below; tests/test_supervisor_c_core.py.
 * ====================================================================================== */"""


def _io_tables():
    """(inputs, outputs): names of the slave's input and output variables, in order."""
    root = _slave_xml()
    ins, outs = [], []
    for v in root.find("ModelVariables"):
        if v.get("causality") == "input":
            ins.append(v.get("name"))
        elif v.get("causality") == "output":
            outs.append(v.get("name"))
    return ins, outs


def _pc(expr) -> str:
    """A coefficient of the ARR derivation as C (the printer of ``Fdi_init``)."""
    return f"(double)({_coef_c(expr)})"


def _channel_coefs(terms, channel) -> list[str]:
    """C statements ``c[o] = c[o] + coef`` over the terms on ``channel`` (as ``_coefs`` and
    ``Thresholds._noise_bounds`` accumulate them), after ``c[] = 0``."""
    return [f"c[{o}] = c[{o}] + {_pc(k)};" for ch, o, k in terms if ch == channel]


def startup() -> list[str]:
    """``Supervisor_constants``: the start-up numbers of the Python supervisor (thresholds' floor,
    the isolation's extra bands) from the ARR derivation, in its operation order."""
    names, arr_names, filtered, terms, unc, bounds = arrs.fused_model()
    ch = arrs.CHANNELS
    eps = {"theta_m": "M_PI_ / p->enc_m_cpr", "theta_o": "M_PI_ / p->enc_o_cpr",
           "x": "p->pot_range / (double)(1 << (int)p->pot_bits) + p->noise_sigmas * p->pot_noise",
           "sin_theta_o": "M_PI_ / p->enc_o_cpr", "tau_cmd": "0.0"}
    out = ["/* thresholds' floor (rfdi_fmu.thresholds: noise + bounds) and the isolation's extra bands",
           " * (rfdi_fmu.isolation.MultipleModel.__init__), from the ARR derivation */",
           "static void Supervisor_constants(const Params *p, double period, double floor_[4], double extra[4])",
           "{"]
    out += [f"    const double {v} = p->{v};" for v in names]
    out += ["    const double wc = p->fdi_cutoff;",
            "    const int samples = (int)(40.0 * 3 / (wc * period)) + 10;",
            "    Discretisation foh, zoh;",
            "    double c[3], noise, bound, gain, eps;",
            "    Discretisation_init(&foh, 3, wc, period, 1);",
            "    Discretisation_init(&zoh, 3, wc, period, 0);"]
    for i in range(len(arr_names)):
        out.append(f"    noise = 0.0;  /* {arr_names[i]} */")
        for c, name in enumerate(ch):
            lines = _channel_coefs(terms[i], c)
            if not lines:
                continue
            hold = "zoh" if name == "tau_cmd" else "foh"
            out += ["    c[0] = c[1] = c[2] = 0.0;", *[f"    {x}" for x in lines], f"    eps = {eps[name]};",
                    "    if ((c[0] != 0.0 || c[1] != 0.0 || c[2] != 0.0) && eps != 0.0) {"]
            if filtered[i]:
                out.append(f"        gain = Discretisation_l1_gain(&{hold}, c[0], c[1], c[2], samples);")
            else:
                out.append("        gain = fabs(c[0]);")
            out += ["        noise = noise + gain * eps;", "    }"]
        out.append("    bound = 0.0;")
        for bname, g in bounds[i].items():
            prm = {"tau_h": "tau_h_max", "x_max": "x_max"}[bname]
            out.append(f"    bound = bound + fabs({_pc(g)}) * p->{prm};")
            if bname == "tau_h":
                out.append(f"    bound = bound + fabs({_pc(g)}) * p->tau_f_max;")
        out.append(f"    floor_[{i}] = noise + bound;")
    # the isolation's extra bands: l1 gain of the substitute's coefficients x its error bound
    r1, r4 = 0, 3
    idx = {n: k for k, n in enumerate(ch)}
    out += ["    {",
            "        const double eps_m = M_PI_ / p->enc_m_cpr, eps_o = M_PI_ / p->enc_o_cpr;",
            "        const double lsb = 2.0 * p->pot_range / (double)(1 << (int)p->pot_bits);",
            "        const double eps_x = lsb / 2 + p->noise_sigmas * p->pot_noise;",
            "        const double e_m = (eps_x + p->alpha * eps_o) / p->beta;",
            "        const double e_o = (p->beta * eps_m + eps_x) / p->alpha;",
            "        const double e_x = p->beta * eps_m + p->alpha * eps_o;",
            "        double l1[6];"]
    for k, (arr, name) in enumerate(((r4, "theta_m"), (r1, "theta_o"), (r1, "sin_theta_o"), (r1, "x"), (r4, "x"))):
        out += ["        c[0] = c[1] = c[2] = 0.0;", *[f"        {x}" for x in _channel_coefs(terms[arr], idx[name])],
                f"        l1[{k}] = Discretisation_l1_gain(&foh, c[0], c[1], c[2], samples);"]
    out += ["        extra[0] = l1[0] * e_m;          /* motor encoder, r4 */",
            "        extra[1] = l1[1] * e_o + l1[2] * e_o;   /* link encoder, r1 */",
            "        extra[2] = l1[3] * e_x;          /* potentiometer, r1 */",
            "        extra[3] = l1[4] * e_x;          /* potentiometer, r4 */",
            "    }"]
    out += [f"    (void){v};" for v in names] + ["    (void)zoh;", "}", ""]
    return out


def _field_init(core: ClassTranslator) -> list[str]:
    """``Supervisor_init``'s statements per attribute of the translated struct: its value after
    ``Supervisor.__init__`` (every attribute listed: a new one fails here until it is)."""
    _, _, _, terms, _, _ = arrs.fused_model()
    tau_coef = next(k for c, o, k in terms[len(_A) - 1] if c == TAU and o == 0)
    zero = "memset-0"
    stop = [int(v) for v in Supervisor()._stop_code]
    init = {
        "k": zero, "mode": zero, "failed": zero, "command": zero, "_overspeed": zero, "torque_failed": zero,
        "isolated": zero, "tau_applied": zero, "held": zero, "unchanged": zero, "_fdi_started": zero,
        "r_values": zero, "commands": zero, "_dz": zero, "delay_locked": zero, "delay_rr": zero,
        "delay_rh": zero, "delay_hh": zero, "delay_n": zero, "_raw": zero, "theta_ref": zero,
        "alarm_values": zero, "tau": zero,
        "period": ["s->period = period;"],
        "_beta": ["s->_beta = p->beta;"], "_alpha": ["s->_alpha = p->alpha;"],
        "_omega_stop": ["s->_omega_stop = p->omega_stop;"],
        "_overspeed_samples": ["s->_overspeed_samples = py_round(p->overspeed_time / period);"],
        "overspeed_time": ["s->overspeed_time = NAN;"], "switch_time": ["s->switch_time = NAN;"],
        "first_alarm_time": ["s->first_alarm_time = NAN;"],
        "_ref_internal": ["s->_ref_internal = p->ref_internal != 0.0;"],
        "reference": ["SineReference_init(&s->reference, p->ref_amplitude, p->ref_frequency, p->ref_ramp);"],
        "_x_ref": ["CompressionReference_init(&s->_x_ref, p, period);"],
        "pid": ["CompressionPID_init(&s->pid, p, period);"],
        "_tau_limit": ["s->_tau_limit = p->tau_limit;"],
        "last_raw": ["for (i = 0; i < 3; i++) s->last_raw[i] = NAN;"],
        "limits": ["s->limits[0] = 2147483648.0 * 2 * M_PI_ / p->enc_m_cpr;",
                   "s->limits[1] = 2147483648.0 * 2 * M_PI_ / p->enc_o_cpr;",
                   "s->limits[2] = p->pot_range * (1.0 + 2.0 / (double)(1 << (int)p->pot_bits));"],
        "half_count": ["s->half_count[0] = M_PI_ / p->enc_m_cpr;", "s->half_count[1] = M_PI_ / p->enc_o_cpr;",
                       "s->half_count[2] = 0.0;"],
        "_stop_code": [f"s->_stop_code[{i}] = {v};" for i, v in enumerate(stop)],
        "_tau_coef": [f"s->_tau_coef = {_pc(tau_coef)};"],
        "_floor": ["for (i = 0; i < 4; i++) s->_floor[i] = floor_[i];"],
        "_thr": ["for (i = 0; i < 4; i++) s->_thr[i] = floor_[i];"],
        "_constant": [f"s->_constant[{i}] = p->thr_const{i + 1};" for i in range(4)],
        "_policy": ["s->_policy = (int)p->policy;"],
        "active_values": ["for (i = 0; i < 4; i++) s->active_values[i] = s->_policy == 0 ? s->_constant[i] : s->_thr[i];"],
        "_dphi": ["for (i = 0; i < 9; i++) s->_dphi[i] = zoh.phi[i];"],
        "_dgn": ["for (i = 0; i < 3; i++) s->_dgn[i] = zoh.g_now[i];"],
        "warmup": ["s->warmup = py_round(10.0 / p->fdi_cutoff / period);"],
        "delay_auto": ["s->delay_auto = (int)p->torque_delay < 0;"],
        "torque_delay": ["s->torque_delay = s->delay_auto ? 0 : (int)p->torque_delay;"],
        "n_commands": ["s->n_commands = s->delay_auto ? 2 : (int)p->torque_delay + 1;"],
        "_dg_tau": ["s->_dg_tau = p->delta_g_tau;"],
        "monitor_only": ["s->monitor_only = p->monitor_only != 0.0;"],
        "_change_on": ["s->_change_on = p->change_test != 0.0;"],
        "change": ["ChangeTest_init(&s->change, p, period);"],
        "align": ["Align_init(&s->align, p, period);"],
        "_align_on": ["s->_align_on = floor(p->pot_delay / period + 0.5) > 0;"],
        "change_alarm": zero, "change_time": ["s->change_time = NAN;"],
        "_force_on": ["s->_force_on = p->force_test != 0.0;"],
        "force": ["ForceTest_init(&s->force, p, period);",
                  "for (i = 0; i < 9; i++) s->force.phi[i] = s->iso_.phi[i];",
                  "for (i = 0; i < 3; i++) s->force.gp[i] = s->iso_.gp_foh[i];",
                  "for (i = 0; i < 3; i++) s->force.gn[i] = s->iso_.gn_foh[i];",
                  "ForceTest_prepare(&s->force);"],
        "force_alarm": zero, "force_time": ["s->force_time = NAN;"],
    }
    missing = [f for f in core.fields if f not in init]
    if missing:
        raise ValueError(f"Supervisor_init: no start value for the translated attributes {missing}")
    order = ["_policy", "_floor", "_thr", "_constant", "delay_auto"]
    fields = order + [f for f in core.fields if f not in order]
    return [f"    {x}" for f in fields if init[f] != zero for x in init[f]]


def _iso_init(iso: ClassTranslator) -> list[str]:
    """``Supervisor_init``'s statements for the translated ``MultipleModel`` (``s->iso_``): its
    values after ``MultipleModel.__init__`` (every attribute listed)."""
    _, _, _, terms, _, _ = arrs.fused_model()
    ch = {n: k for k, n in enumerate(arrs.CHANNELS)}
    zero = "memset-0"
    m = "s->iso_."

    def coefs(name, arr, channel):
        return ([f"for (i = 0; i < 3; i++) {m}{name}[i] = 0.0;"]
                + [f"{m}{name}[{o}] = {m}{name}[{o}] + {_pc(k)};" for c, o, k in terms[arr] if c == ch[channel]])

    stop = Supervisor().isolator.stop
    init = {
        "buf": zero, "buf_head": zero, "buf_n": zero, "grid": zero, "n_grid": zero, "g_cable": zero,
        "score_cable": zero, "g": zero, "z": zero, "u_prev": zero, "u": zero, "f_started": zero, "row_r": zero,
        "row_thr": zero, "row_unchanged": zero, "alarmed": zero, "onset": zero, "k_alarm": zero, "rejected": zero,
        "score": zero, "active": zero, "samples": zero, "decided": zero,
        "k": [f"{m}k = -1;"], "elapsed": [f"{m}elapsed = -1;"],
        "stop": [f"{m}stop[{i}] = {v};" for i, v in enumerate(stop)],
        "min_wait": [f"{m}min_wait = py_round(p->isolation_window / period);"],
        "max_wait": [f"{m}max_wait = py_max_i(1, py_round(p->isolation_wait / period));"],
        "lookback": [f"{m}lookback = lookback;"],
        "nu": [f"{m}nu = p->cusum_drift;"], "h": [f"{m}h = p->cusum_h;"],
        "cap": [f"{m}cap = p->cusum_cap > 0.0 ? p->cusum_cap : INFINITY;"],
        "beta": [f"{m}beta = p->beta;"], "alpha": [f"{m}alpha = p->alpha;"],
        "c_m4": coefs("c_m4", R4, "theta_m"), "c_o1": coefs("c_o1", R1, "theta_o"),
        "c_s1": coefs("c_s1", R1, "sin_theta_o"), "c_x1": coefs("c_x1", R1, "x"), "c_x4": coefs("c_x4", R4, "x"),
        "c_t4": coefs("c_t4", R4, "tau_cmd"),
        "eps_x": [f"{m}eps_x = 2.0 * p->pot_range / (double)(1 << (int)p->pot_bits) / 2 + p->noise_sigmas * p->pot_noise;"],
        "pot_noisy": [f"{m}pot_noisy = pot_stay < 1.0;"],
        "still_samples": [f"{m}still_samples = py_max_i((int)p->frozen_samples, pot_still);"],
        "x_rail": [f"{m}x_rail = p->pot_range;"],
        "grid_first": [f"{m}grid_first = py_round({GRID_FIRST_S!r} / period);"],
        "grid_step": [f"{m}grid_step = py_max_i(1, py_round({GRID_STEP_S!r} / period));"],
        "extra": [f"for (i = 0; i < 4; i++) {m}extra[i] = extra[i];"],
        "relax": [f"{m}relax = p->k > 0 ? py_max_i(1, py_round(5.0 * p->b / p->k / period)) + 2 : 2;"],
        "phi": [f"for (i = 0; i < 9; i++) {m}phi[i] = d.phi[i];"],
        "gp_foh": [f"for (i = 0; i < 3; i++) {m}gp_foh[i] = d.g_prev[i];"],
        "gn_foh": [f"for (i = 0; i < 3; i++) {m}gn_foh[i] = d.g_now[i];"],
        "gp_zoh": [f"for (i = 0; i < 3; i++) {m}gp_zoh[i] = zoh.g_prev[i];"],
        "gn_zoh": [f"for (i = 0; i < 3; i++) {m}gn_zoh[i] = zoh.g_now[i];"],
    }
    missing = [f for f in iso.fields if f not in init]
    if missing:
        raise ValueError(f"Supervisor_init: no start value for the isolator's attributes {missing}")
    return [f"    {x}" for f in iso.fields if init[f] != zero for x in init[f]]


def interface(core: ClassTranslator, iso: ClassTranslator) -> list[str]:
    """``Supervisor_init``, ``Supervisor_step``, ``Supervisor_outputs`` on the translated struct (IFACE_DOC)."""
    ins, outs = _io_tables()
    if int(next(p for p in PARAMETERS if p.name == "torque_delay").high) + 1 > core.fields["commands"][2]:
        raise ValueError("the delay line is shorter than torque_delay's range")
    out = [f"#define SUP_N_INPUTS {len(ins)}"] + [f"#define SUP_IN_{n} {i}" for i, n in enumerate(ins)]
    out += [f"#define SUP_N_OUTPUTS {len(outs)}"] + [f"#define SUP_OUT_{n} {i}" for i, n in enumerate(outs)]
    out += ["enum { SUP_OK = 0, SUP_ERR_PERIOD = 1, SUP_ERR_POLICY = 2, SUP_ERR_LOOKBACK = 3, SUP_ERR_LAG = 4 };",
            "#define SUPERVISOR_STEP_COMPLETE 1",
            "/* 1: Supervisor_step is the Python supervisor's step, isolation included, translated",
            " * (Supervisor._step, MultipleModel); bit for bit: tests/test_supervisor_c_core.py. */", "",
            "static int Supervisor_init(Supervisor *s, const Params *p, double period)",
            "{",
            "    Discretisation d, zoh;",
            "    int i, j, lookback, pot_still;",
            "    double phi[3][3], gp[3][5], gn[3][5], floor_[4], extra[4], pot_stay;",
            "    if (!(period > 0.0)) return SUP_ERR_PERIOD;",
            "    if (!((int)p->policy >= 0 && (int)p->policy < 4)) return SUP_ERR_POLICY;",
            "    lookback = py_round(10.0 / p->fdi_cutoff / period) + 40;",
            f"    if (!(lookback >= 1 && lookback <= {LOOKBACK_MAX})) return SUP_ERR_LOOKBACK;",
            f"    if (!(floor(p->pot_delay / period + 0.5) <= {LAG_MAX})) return SUP_ERR_LAG;",
            "    memset(s, 0, sizeof *s);",
            "    /* residual filter: order 3 at fdi_cutoff, foh for the sensors, zoh for the torque */",
            "    Discretisation_init(&d, 3, p->fdi_cutoff, period, 1);",
            "    Discretisation_init(&zoh, 3, p->fdi_cutoff, period, 0);",
            "    for (i = 0; i < 3; i++) {",
            "        for (j = 0; j < 3; j++) phi[i][j] = d.phi[i * 3 + j];",
            "        for (j = 0; j < 4; j++) { gp[i][j] = d.g_prev[i]; gn[i][j] = d.g_now[i]; }",
            "        gp[i][4] = zoh.g_prev[i];",
            "        gn[i][4] = zoh.g_now[i];",
            "    }",
            "    Supervisor_constants(p, period, floor_, extra);",
            "    /* MultipleModel: a healthy noisy potentiometer reading still (isolation.STILL_PROBABILITY) */",
            "    pot_stay = p->pot_noise > 0.0 ? erf(2.0 * p->pot_range / (double)(1 << (int)p->pot_bits)"
            " / (2.0 * sqrt(2.0) * p->pot_noise)) : 1.0;",
            f"    pot_still = {STILL_NEVER};",
            "    if (pot_stay < 1.0) {",
            f"        double n = ceil(log({STILL_PROBABILITY!r}) / log(pot_stay));",
            f"        pot_still = n < {STILL_NEVER}.0 ? (int)n : {STILL_NEVER};",
            "    }",
            "    /* the isolator (MultipleModel.__init__; d: the foh discretisation, zoh: the zoh one) */",
            "    {",
            *[f"        const double {v} = p->{v};" for v in arrs.fused_model()[0]],
            *[f"    {x}" for x in _iso_init(iso)],
            *[f"        (void){v};" for v in arrs.fused_model()[0]],
            "    }",
            "    Fdi_init(&s->fdi_, p, (const double (*)[3])phi, (const double (*)[5])gp, (const double (*)[5])gn, floor_);",
            "    /* controllers' rate filter: order 2 at ctrl_cutoff, foh, 4 channels, not started */",
            "    Discretisation_init(&d, 2, p->ctrl_cutoff, period, 1);",
            "    for (i = 0; i < 2; i++) {",
            "        for (j = 0; j < 2; j++) s->rates_.F[i][j] = d.phi[i * 2 + j];",
            "        for (j = 0; j < 4; j++) { s->rates_.GP[i][j] = d.g_prev[i]; s->rates_.GN[i][j] = d.g_now[i]; }",
            "    }",
            "    s->decision_.nu = p->cusum_drift;",
            "    s->decision_.doubt_limit = p->doubt_limit;",
            "    s->decision_.h = p->cusum_h;",
            "    s->decision_.cap = p->cusum_cap > 0.0 ? p->cusum_cap : INFINITY;",
            "    /* the translated attributes: their values after Supervisor.__init__ (the rest: 0) */",
            *_field_init(core),
            "    return SUP_OK;",
            "}", "",
            "static void Supervisor_step(Supervisor *s, double t_comm_start, const double *inputs)", "{",
            "    s->command = (int)inputs[SUP_IN_command];",
            "    s->_raw[0] = inputs[SUP_IN_theta_m];",
            "    s->_raw[1] = inputs[SUP_IN_theta_o];",
            "    s->_raw[2] = inputs[SUP_IN_x];",
            "    Supervisor__step(s, inputs[SUP_IN_theta_ref], t_comm_start, inputs[SUP_IN_tau_applied]);",
            "}", ""]
    out += ["static void Supervisor_outputs(const Supervisor *s, double *o)", "{"]
    get = {"tau_m": "s->tau", "theta_ref_used": "s->theta_ref", "mode": "(double)s->mode",
           "isolated": "(double)s->isolated", "candidates": "(double)MultipleModel_candidates((MultipleModel *)&s->iso_)",
           "brake": "(double)Supervisor_brake((Supervisor *)s)"}
    for i in range(4):
        get[f"r{i + 1}"] = f"s->r_values[{i}]"
        get[f"thr{i + 1}"] = f"s->active_values[{i}]"
        get[f"alarm{i + 1}"] = f"(double)s->alarm_values[{i}]"
        get[f"doubt{i + 1}"] = f"s->decision_.doubt_state[{i}]"
        get[f"cusum{i + 1}"] = f"s->decision_.cusum_state[{i}]"
    missing = [n for n in outs if n not in get]
    if missing:
        raise ValueError(f"outputs of the slave without a C value: {missing}")
    out += [f"    o[SUP_OUT_{n}] = {get[n]};" for n in outs] + ["}", ""]
    return out
