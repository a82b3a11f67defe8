"""The C model of the APVSEA plant FMU (``fmus/me_c/apvsea_generated.h``, ``modelDescription.xml``) from the bond graph.

Everything physical in the compiled FMU comes from :func:`plant_model.bondgraph.derive` of
each belt variant, printed by :class:`codegen.printer.Printer` (C flavour) after common-subexpression elimination:

* ``rhs_<variant>``: dX/dt for Model Exchange.  Every ``Max(0, a)`` / ``Min(0, a)`` of the
  graph's laws (the backlash dead zone) is replaced by ``m_i * a`` with a discrete contact
  mode ``m_i`` in {0, 1}, and ``a`` becomes event indicator ``z_i``: the importer's solver
  stops at each contact edge and the FMU switches ``m_i`` there (state events), so the
  integrated right-hand side is smooth between events.
* ``substep_<variant>``: one linearly implicit midpoint sub-step (straight-line LU of
  ``I - h/2 J`` on the Jacobian's sparsity pattern) for the FMU's Co-Simulation interface,
  from the same :func:`codegen.plant.substep` as the Python plant's, so both
  plants do the same floating-point operations.  Max/Min are evaluated live here, as in Python.
* ``force_<variant>`` (effort of bond 6, the spring force), ``energy_<variant>`` (sum of the
  storages' energies, integral of each C law and 1/2 I f^2, plus the potential of every
  source modulated by a displacement: gravity), ``indicators_<variant>``, ``equilibrium``
  (Newton on the rigid graph's link rate at rest; theta_m from the x rate's kinematics).
* the sensor laws of :mod:`plant_model.sensors` and the torque saturation of
  :meth:`plant_model.plant.APVSEAPlant.applied_torque`, as expressions (:func:`sensor_laws`);
* tables: parameters (:mod:`plant_model.parameters`: names, units, defaults, ranges), fault
  inputs and their modes (:mod:`plant_model.faults`), and the FMU variables with their value
  references (:func:`variables`, also written as ``modelDescription.xml``), the outputs from
  :data:`plant_model.outputs.OUTPUTS`.

The hand-written glue ``fmus/me_c/apvsea_fmi2.c`` holds only FMI plumbing and the discrete
logic (latching fault inputs, sensor hold/zero modes, the potentiometer's delay line and
noise generator, variant selection).  ``tests/test_codegen.py`` regenerates these files and
compares.  Run ``python -m codegen`` after changing the graph.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.sax import saxutils

import sympy as sp

from plant_model.bondgraph import BELT_VARIANTS, SPRING_BOND, derived
from plant_model.faults import FAULT_INPUTS
from plant_model.outputs import OUTPUTS
from plant_model.parameters import PARAMETERS
from plant_model.plant import NEWTON_ITERATIONS

from .plant import INPUTS, STATES, static_equations, storage_energy, substep, symbols_of
from .printer import Printer, ldexp, rint

TARGET_DIR = Path(__file__).resolve().parent.parent / "fmus" / "me_c"
MODEL_IDENTIFIER = "APVSEA_Plant_ME"
STATE_VARS = ("theta_m_true", "omega_m_true", "theta_o_true", "omega_o_true", "x_true", "delta_true")
"""FMU variable of each state in :data:`codegen.plant.STATES` order (the first five are outputs)."""
STATE_NOMINAL = (1.0, 10.0, 1.0, 1.0, 1e-3, 1e-5)
"""Nominal magnitudes [SI] of the states for the importer's error control: rad, rad/s (the
motor turns alpha/beta = 47 times the link), rad, rad/s, m (mm-scale spring compression),
m (belt contact stretch, about F / k_belt)."""
SAMPLE_PERIOD = 1e-3
"""Default sensor sampling period [s] of the ME interface (the CS interface samples at every
communication point, as the pythonfmu plant does)."""

_MAX_SIDE = {sp.Max: 1, sp.Min: -1}


def sensor_laws() -> dict:
    """The sensor laws of :mod:`plant_model.sensors` and the torque saturation of
    :meth:`plant_model.plant.APVSEAPlant.applied_torque`: name -> (arguments, auxiliary
    definitions, value, doc).  The auxiliary quantisation step ``_q`` is computed first, as in
    Python, so C does the same floating-point operations."""
    theta, cpr, xn, rng, bits, tau, tmax, q = sp.symbols("theta cpr xn rng bits tau_m tau_max _q", real=True)
    return {
        "encoder": ((theta, cpr), {q: 2 * sp.pi / cpr}, sp.floor(theta / q) * q,
                    "Encoder reading floor(theta / q) q, q = 2 pi / cpr [rad] (plant_model.sensors.Encoder)."),
        "potentiometer": ((xn, rng, bits), {q: 2 * rng / ldexp(sp.Float(1.0), bits)},
                          sp.Min(sp.Max(rint(xn / q) * q, -rng), rng),
                          "ADC reading clip(round(xn / q) q, -rng, rng), q = 2 rng / 2^bits [m] "
                          "(plant_model.sensors.Potentiometer; xn = delayed x + noise)."),
        "saturation": ((tau, tmax), {}, sp.Piecewise((sp.Min(sp.Max(tau, -tmax), tmax), tmax > 0), (tau, True)),
                       "Motor torque after saturation [N m] (APVSEAPlant.applied_torque, cable healthy)."),
    }


_PR = Printer("c")


def _c(e) -> str:
    return _PR.doprint(e)


# ----------------------------------------------------------------------------- the FMU variables

@dataclass(frozen=True)
class Variable:
    """One FMU variable; ``vr`` is its value reference, ``kind``/``index`` tell the C glue
    where the value lives."""

    vr: int
    name: str
    type: str            # Real | Integer
    causality: str
    variability: str
    initial: str | None  # None: the default for causality and variability
    start: float | int | None
    description: str
    unit: str = ""
    kind: str = ""
    index: int = 0
    low: float | None = None
    high: float | None = None
    derivative_of: int | None = None   # vr of the state this variable is the derivative of


def variables() -> list[Variable]:
    """Every FMU variable, in value-reference order (the modelDescription's order)."""
    out: list[Variable] = []

    def add(**kw):
        out.append(Variable(vr=len(out), **kw))

    for i, q in enumerate(PARAMETERS):
        add(name=q.name, type="Integer" if q.integer else "Real", causality="parameter", variability="fixed",
            initial="exact", start=int(q.default) if q.integer else float(q.default),
            description=q.description, unit=q.unit, kind="PARAM", index=i, low=q.low, high=q.high)
    add(name="theta_o_start", type="Real", causality="parameter", variability="fixed", initial="exact",
        start=0.0, description="initial output-link angle, at static equilibrium", unit="rad", kind="THETA_O_START")
    add(name="sample_period", type="Real", causality="parameter", variability="fixed", initial="exact",
        start=SAMPLE_PERIOD, description="sensor sampling period of the Model Exchange interface (time events); "
        "Co-Simulation samples at every communication point", unit="s", kind="SAMPLE_PERIOD", low=1e-6, high=1.0)
    for i, (name, desc) in enumerate((("tau_m", "motor-01 torque command"),
                                      ("tau_h", "human torque on the output link"),
                                      ("tau_ext", "unexpected external torque on the output link"))):
        add(name=name, type="Real", causality="input", variability="continuous", initial=None, start=0.0,
            description=desc, unit="N m", kind="INPUT", index=i)
    add(name="brake", type="Integer", causality="input", variability="discrete", initial=None, start=0,
        description="holding brake on motor 01: 0 released, 1 engaged (spring-applied, power-off)",
        kind="INPUT", index=INPUTS.index("brake"), low=0, high=1)
    for i, f in enumerate(FAULT_INPUTS):
        modes = "; ".join(f"{k} {m}" for k, m in f.modes.items())
        add(name=f.name, type="Integer", causality="input", variability="discrete", initial=None, start=0,
            description=f"fault mode of {f.component}: {modes}", kind="FAULT", index=i,
            low=min(f.modes), high=max(f.modes))
    desc = {n: d for n, _, d in OUTPUTS}
    units = {n: u for n, u, _ in OUTPUTS}
    for i, name in enumerate(("theta_m", "theta_o", "x")):
        add(name=name, type="Real", causality="output", variability="discrete", initial="calculated", start=None,
            description=desc[name], unit=units[name], kind="READING", index=i)
    for i, name in enumerate(STATE_VARS):
        if name in desc:
            add(name=name, type="Real", causality="output", variability="continuous", initial="calculated",
                start=None, description=desc[name], unit=units[name],
                kind="STATE", index=i)
        else:
            add(name=name, type="Real", causality="local", variability="continuous", initial="calculated",
                start=None, description="true belt-02 contact stretch (backlash variant)", unit="m",
                kind="STATE", index=i)
    for kind, name in (("FORCE", "F_true"), ("TAU_ACT", "tau_act_true"), ("ENERGY", "energy_true")):
        add(name=name, type="Real", causality="output", variability="continuous", initial="calculated",
            start=None, description=desc[name], unit=units[name], kind=kind)
    state_vr = {v.index: v.vr for v in out if v.kind == "STATE"}
    state_units = {v.index: v.unit for v in out if v.kind == "STATE"}
    for i, name in enumerate(STATE_VARS):
        add(name=f"der({name})", type="Real", causality="local", variability="continuous", initial="calculated",
            start=None, description=f"time derivative of {name}", unit=f"{state_units[i]}/s", kind="DER", index=i,
            derivative_of=state_vr[i])
    return out


# ----------------------------------------------------------------------------- the physics

def _header_args(with_modes: bool = False) -> str:
    extra = ", const int *m" if with_modes else ""
    return f"const double *X, const double *u, const double *p{extra}"


def _unpack(used: set, arrays: str = "Xup") -> list[str]:
    """``const double name = X[i];`` for each used state, input and parameter; ``(void)`` the
    arrays of ``arrays`` that nothing uses."""
    lines = [f"    (void){a};" for a, names in (("X", STATES), ("u", INPUTS), ("p", [q.name for q in PARAMETERS]))
             if a in arrays and not used & set(names)]
    for i, s in enumerate(STATES):
        if s in used:
            lines.append(f"    const double {s} = X[{i}];")
    for i, s in enumerate(INPUTS):
        if s in used:
            lines.append(f"    const double {s} = u[{i}];")
    for i, q in enumerate(PARAMETERS):
        if q.name in used:
            lines.append(f"    const double {q.name} = p[{i}];")
    return lines


def _used(exprs) -> set:
    return {s.name for e in exprs for s in sp.sympify(e).free_symbols}


def _body(exprs, outs: list[str], prefix="_c") -> list[str]:
    reps, red = sp.cse(exprs, symbols=sp.numbered_symbols(prefix), optimizations="basic")
    lines = [f"    const double {a} = {_c(e)};" for a, e in reps]
    lines += [f"    {o} = {_c(e)};" for o, e in zip(outs, red)]
    return lines


def _function(signature: str, doc: str, exprs, outs) -> str:
    lines = [f"/* {doc} */", f"static {signature}", "{"]
    lines += _unpack(_used(exprs))
    lines += _body(exprs, outs)
    if signature.startswith("double"):
        lines.append("    return r;")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _contact_modes(rates):
    """Max(0, a) / Min(0, a) atoms of the rates, in a fixed order: [(atom, a, side)]."""
    atoms = sorted({a for r in rates for a in sp.sympify(r).atoms(sp.Max, sp.Min)}, key=sp.default_sort_key)
    out = []
    for a in atoms:
        args = [x for x in a.args if x != 0]
        if len(a.args) != 2 or len(args) != 1:
            raise ValueError(f"{a}: only Max(0, a) / Min(0, a) can become a state event")
        out.append((a, args[0], _MAX_SIDE[a.func]))
    return out


def _substep(name: str, rates, jac) -> str:
    """:func:`codegen.plant.substep` as C, updating X in place."""
    st = substep(rates, jac)
    used = _used(list(rates) + [e for e in jac if e != 0 and not e.is_Number]) | set(STATES)
    lines = [f"/* X after one sub-step h [s] of the linearly implicit midpoint rule ({name} belt), in place. */",
             f"static void substep_{name}(double *X, const double *u, const double *p, double h)", "{"]
    lines += _unpack(used)
    lines += [f"    const double {a} = {_c(e)};" for a, e in st.pre]
    lines += [f"    const double {b} = h*({_c(e)});" for b, e in st.b]
    lines += [f"    const double {j} = {_c(e)};" for j, e in st.J]
    lines += [f"    const double {a} = {_c(e)};" for a, e in st.solve]
    lines += [f"    X[{i}] = {x} + {_c(e)};" for i, (x, e) in enumerate(zip(STATES, st.k))]
    lines.append("}")
    return "\n".join(lines) + "\n"


def _variant(variant: str, n_z: int) -> str:
    eq = derived(variant)
    sym = symbols_of(eq)
    rates = [eq.rates.get(s, sp.Integer(0)) for s in STATES]
    X = [sym[s] for s in STATES]
    jac = sp.Matrix(rates).jacobian(X)
    modes = _contact_modes(rates)
    msyms = [sp.Symbol(f"m{i}") for i in range(len(modes))]
    frozen = [sp.sympify(r).xreplace({a: m * inner for (a, inner, _), m in zip(modes, msyms)}) for r in rates]
    parts = []
    # ME right-hand side with frozen contact modes
    lines = [f"/* dX/dt [SI] of the {variant}-belt APVSEA for Model Exchange; contact modes m[] frozen between events. */",
             f"static void rhs_{variant}({_header_args(True)}, double *dX)", "{"]
    lines += _unpack(_used(frozen))
    lines += [f"    const double m{i} = (double)m[{i}];" for i in range(len(modes))]
    if not modes:
        lines.append("    (void)m;")
    lines += _body(frozen, [f"dX[{i}]" for i in range(len(STATES))])
    lines.append("}")
    parts.append("\n".join(lines) + "\n")
    # event indicators and the mode each side of them
    lines = [f"/* Event indicators of the {variant} belt: the argument a of each Max(0, a) (side +1: contact "
             "when a > 0) / Min(0, a) (side -1: contact when a < 0); 1 where the variant has none. */",
             f"static void indicators_{variant}({_header_args()}, double *z)", "{"]
    inner = [a for _, a, _ in modes]
    lines += _unpack(_used(inner))
    lines += _body(inner, [f"z[{i}]" for i in range(len(modes))]) if modes else []
    lines += [f"    z[{i}] = 1.0;" for i in range(len(modes), n_z)]
    lines.append("}")
    parts.append("\n".join(lines) + "\n")
    sides = [s for _, _, s in modes] + [0] * (n_z - len(modes))
    parts.append(f"static const int Z_SIDE_{variant}[N_Z] = {{{', '.join(map(str, sides))}}};\n")
    parts.append(_substep(variant, rates, jac))
    parts.append(_function(f"double force_{variant}({_header_args()})",
                           "Spring force F = effort of bond 6 [N].", [eq.effort[SPRING_BOND]], ["const double r"]))
    parts.append(_function(f"double energy_{variant}({_header_args()})",
                           "Stored energy [J]: I and C storages, gravity potential (0 hanging down).",
                           [storage_energy(eq)], ["const double r"]))
    return "\n".join(parts)


def _equilibrium() -> str:
    """Static state at theta_o: Newton on the rigid graph's link rate at rest in x, theta_m from x."""
    g, dg, x0, theta_m = static_equations()
    lines = [f"/* Static state at link angle theta_o [rad]: the link's rate vanishes at rest ({NEWTON_ITERATIONS} Newton steps",
             "   in x from its linearisation, as APVSEAPlant.equilibrium); theta_m from x = beta theta_m - alpha theta_o. */",
             "static void equilibrium(double theta_o, const double *p, double *X)", "{"]
    used = _used([g, dg, x0, theta_m]) - {"x", "theta_o"}
    lines += _unpack(used, arrays="p")
    lines += [f"    double x = {_c(x0)};", f"    for (int i = 0; i < {NEWTON_ITERATIONS}; i++) {{",
              f"        const double g = {_c(g)};", f"        const double dg = {_c(dg)};",
              "        x -= g / dg;", "    }",
              f"    X[0] = {_c(theta_m)};", "    X[1] = 0.0;", "    X[2] = theta_o;", "    X[3] = 0.0;",
              "    X[4] = x;", "    X[5] = 0.0;", "}"]
    return "\n".join(lines) + "\n"


def _sensors() -> str:
    parts = []
    for name, (args, aux, law, doc) in sensor_laws().items():
        lines = [f"/* {doc} */", f"static double {name}_law({', '.join('double ' + a.name for a in args)})", "{"]
        lines += [f"    const double {a} = {_c(e)};" for a, e in aux.items()]
        lines += [f"    return {_c(law)};", "}"]
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def _tables() -> str:
    vs = variables()
    L = [f"#define N_X {len(STATES)}", f"#define N_P {len(PARAMETERS)}", f"#define N_U {len(INPUTS)}",
         f"#define N_FAULTS {len(FAULT_INPUTS)}", f"#define N_VARS {len(vs)}"]
    L += [f"#define P_{q.name} {i}" for i, q in enumerate(PARAMETERS)]
    L += [f"#define F_{f.component} {i}" for i, f in enumerate(FAULT_INPUTS)]
    L += [f"#define X_{s} {i}" for i, s in enumerate(STATES)]
    L += [f"#define U_{s} {i}" for i, s in enumerate(INPUTS)]

    def arr(ctype, name, vals):
        return f"static const {ctype} {name}[] = {{{', '.join(vals)}}};"

    L.append(arr("char *const", "PARAM_NAME", [f'"{q.name}"' for q in PARAMETERS]))
    L.append(arr("char *const", "PARAM_UNIT", [f'"{q.unit}"' for q in PARAMETERS]))
    L.append(arr("char *const", "PARAM_DESC", ['"' + q.description.replace('"', "'") + '"' for q in PARAMETERS]))
    L.append(arr("double", "PARAM_DEFAULT", [repr(float(q.default)) for q in PARAMETERS]))
    L.append(arr("double", "PARAM_LOW", [repr(float(q.low)) for q in PARAMETERS]))
    L.append(arr("double", "PARAM_HIGH", [repr(float(q.high)) for q in PARAMETERS]))
    L.append(arr("int", "PARAM_LOW_OPEN", [str(int(q.low_open)) for q in PARAMETERS]))
    L.append(arr("int", "PARAM_INTEGER", [str(int(q.integer)) for q in PARAMETERS]))
    L.append(arr("char *const", "FAULT_NAME", [f'"{f.name}"' for f in FAULT_INPUTS]))
    L.append(arr("int", "FAULT_MAX_MODE", [str(max(f.modes)) for f in FAULT_INPUTS]))
    L.append(arr("double", "STATE_NOMINAL", [repr(v) for v in STATE_NOMINAL]))
    L.append(f"#define SAMPLE_PERIOD_DEFAULT {SAMPLE_PERIOD!r}")
    L.append("enum VarKind { " + ", ".join(f"K_{k}" for k in ("PARAM", "THETA_O_START", "SAMPLE_PERIOD", "INPUT",
                                                              "FAULT", "READING", "STATE", "FORCE", "TAU_ACT",
                                                              "ENERGY", "DER")) + " };")
    L.append("typedef struct { const char *name; int integer; int kind; int index; } VarInfo;")
    L.append("/* indexed by value reference */")
    L.append("static const VarInfo VARS[N_VARS] = {")
    L += [f'    {{"{v.name}", {int(v.type == "Integer")}, K_{v.kind}, {v.index}}},' for v in vs]
    L.append("};")
    return "\n".join(L) + "\n"


def _n_z() -> int:
    return max(len(_contact_modes([derived(v).rates.get(s, 0) for s in STATES])) for v in BELT_VARIANTS)


def _header() -> str:
    n_z = _n_z()
    parts = ["/* GENERATED by codegen/plant_c.py from the bond graph and the parameter, fault and",
             "   output declarations -- do not edit.  Included once by apvsea_fmi2.c. */",
             "#include <math.h>", "", _tables(), f"#define N_Z {n_z}",
             f"#define N_VARIANTS {len(BELT_VARIANTS)}"]
    parts += [f"#define V_{v} {i}" for i, v in enumerate(BELT_VARIANTS)]
    parts.append("")
    for v in BELT_VARIANTS:
        parts.append(_variant(v, n_z))
    parts.append(_equilibrium())
    parts.append(_sensors())
    parts.append("typedef void (*RhsFn)(const double *, const double *, const double *, const int *, double *);")
    parts.append("typedef void (*SubstepFn)(double *, const double *, const double *, double);")
    parts.append("typedef double (*ScalarFn)(const double *, const double *, const double *);")
    parts.append("typedef void (*IndicatorFn)(const double *, const double *, const double *, double *);")
    for kind, typ in (("rhs", "RhsFn"), ("substep", "SubstepFn"), ("force", "ScalarFn"),
                      ("energy", "ScalarFn"), ("indicators", "IndicatorFn")):
        parts.append(f"static const {typ} {kind.upper()}[N_VARIANTS] = "
                     f"{{{', '.join(f'{kind}_{v}' for v in BELT_VARIANTS)}}};")
    parts.append(f"static const int *const Z_SIDE[N_VARIANTS] = {{{', '.join(f'Z_SIDE_{v}' for v in BELT_VARIANTS)}}};")
    return "\n".join(parts) + "\n"


GUID_PLACEHOLDER = "{content-hash: set by fmus.metadata at build time}"
"""The committed description's guid: the build replaces it by the content GUID of the FMU
(:func:`fmus.metadata.content_guid`) and writes the same into ``sources/apvsea_guid.h``."""


def _fmt(v) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def output_dependencies(vs: list[Variable]) -> dict[int, list[int]]:
    """Per output's value reference: the value references of the knowns it depends on
    directly (FMI 2.0 section 2.2.8: inputs and, for Model Exchange, continuous states).

    A true state is that state; a sensor reading is sampled (held between time events) from
    the state it measures; the spring force and the stored energy are functions of the states
    only (``(void)u`` in ``force_*`` / ``energy_*``; the variant changes at events), listed
    as every state; the applied torque is the command in ME and, in CS before the first step,
    the command through the cable fault."""
    by_name = {v.name: v.vr for v in vs}
    states = [v.vr for v in vs if v.kind == "STATE"]
    sampled = {"theta_m": "theta_m_true", "theta_o": "theta_o_true", "x": "x_true"}
    out = {}
    for v in vs:
        if v.causality != "output":
            continue
        if v.kind == "STATE":
            out[v.vr] = [v.vr]
        elif v.kind == "READING":
            out[v.vr] = [by_name[sampled[v.name]]]
        elif v.kind in ("FORCE", "ENERGY"):
            out[v.vr] = states
        elif v.kind == "TAU_ACT":
            out[v.vr] = [by_name["tau_m"], by_name["fault_cable"]]
        else:
            raise ValueError(f"output {v.name}: no dependency rule for kind {v.kind}")
    return out


def model_description(guid: str = GUID_PLACEHOLDER) -> str:
    """modelDescription.xml of the compiled plant (ME and CS, one binary), from :func:`variables`;
    the build (:mod:`fmus.build_me`) adds BaseUnits, SourceFiles, the generation tool and the GUID."""
    vs = variables()
    esc = lambda t: saxutils.quoteattr(t)
    units = sorted({v.unit for v in vs if v.type == "Real" and v.unit})
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         '<fmiModelDescription fmiVersion="2.0" modelName="APVSEA_Plant_ME" guid=' + esc(guid),
         '  description="APVSEA actuator (Cheng &amp; Huang), compiled from its bond graph: Model Exchange '
         '(sensors sampled at time events, backlash contact edges as state events) and Co-Simulation '
         '(linearly implicit midpoint rule). SI units."',
         '  generationTool="apvsea-rfdi codegen/plant_c.py" variableNamingConvention="structured"',
         f'  numberOfEventIndicators="{_n_z()}">',
         f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" canGetAndSetFMUstate="true" '
         'canNotUseMemoryManagementFunctions="true"/>',
         f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" '
         'canGetAndSetFMUstate="true" canNotUseMemoryManagementFunctions="true"/>',
         '  <UnitDefinitions>']
    L += [f'    <Unit name={esc(u)}/>' for u in units]
    L += ['  </UnitDefinitions>',
          '  <DefaultExperiment startTime="0.0" stopTime="6.0" stepSize="0.001" tolerance="1e-06"/>',
          '  <ModelVariables>']
    for v in vs:
        attrs = [f'name={esc(v.name)}', f'valueReference="{v.vr}"', f'description={esc(v.description)}',
                 f'causality="{v.causality}"', f'variability="{v.variability}"']
        if v.initial:
            attrs.append(f'initial="{v.initial}"')
        inner = []
        if v.type == "Real" and v.unit:
            inner.append(f'unit={esc(v.unit)}')
        if v.low is not None:
            inner += [f'min="{_fmt(int(v.low) if v.type == "Integer" else float(v.low))}"',
                      f'max="{_fmt(int(v.high) if v.type == "Integer" else float(v.high))}"']
        if v.derivative_of is not None:
            inner.append(f'derivative="{v.derivative_of + 1}"')
        if v.start is not None:
            inner.append(f'start="{_fmt(v.start)}"')
        L.append(f'    <ScalarVariable {" ".join(attrs)}>')
        L.append(f'      <{v.type} {" ".join(inner)}/>')
        L.append('    </ScalarVariable>')
    index = {v.vr: v.vr + 1 for v in vs}
    outputs = [v for v in vs if v.causality == "output"]
    ders = [v for v in vs if v.derivative_of is not None]
    initial = [v for v in vs if v.initial == "calculated"]
    L += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>']
    deps = output_dependencies(vs)
    L += [f'      <Unknown index="{index[v.vr]}" dependencies="{" ".join(str(index[d]) for d in deps[v.vr])}"/>'
          for v in outputs]
    L += ['    </Outputs>', '    <Derivatives>']
    L += [f'      <Unknown index="{index[v.vr]}"/>' for v in ders]
    L += ['    </Derivatives>', '    <InitialUnknowns>']
    L += [f'      <Unknown index="{index[v.vr]}"/>' for v in initial]
    L += ['    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>']
    return "\n".join(L) + "\n"


def generate() -> dict[str, str]:
    """Generated file name -> text: ``apvsea_generated.h`` and ``modelDescription.xml``."""
    return {"apvsea_generated.h": _header(), "modelDescription.xml": model_description()}


def files(folder: Path = TARGET_DIR) -> dict[Path, str]:
    """Generated path -> text."""
    return {folder / name: text for name, text in generate().items()}
