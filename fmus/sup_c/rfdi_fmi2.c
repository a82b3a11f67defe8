/* FMI 2.0 Co-Simulation glue of the compiled RFDI + FTC supervisor (RFDI_Supervisor_C.fmu).
 *
 * The supervisor itself is rfdi_core_generated.h (generated from the Python supervisor by
 * codegen/supervisor_c.py: Params, Supervisor, Supervisor_init / _step / _outputs); the
 * variable table (value references, types, causalities, Params offsets) and the parameters'
 * defaults are rfdi_vars_generated.h (from the pythonfmu slave's declarations); the
 * parameters' ranges are rfdi_params.h (written by fmus/build_sup_c.py from
 * rfdi_fmu.settings).  This file holds only FMI plumbing, and does what the pythonfmu slave
 * (rfdi_fmu/rfdi_supervisor_slave.py) with its guard and shim (common/slave_table.py,
 * fmus/shim_c/fmi2_shim.c) does:
 *
 *  - parameters are fixed: set before fmi2ExitInitializationMode only, each checked against
 *    its physical range (the message of plant_model.parameters.Parameter.check); the
 *    supervisor is (re)built from them when first needed (an output read, the first step);
 *  - inputs are taken at fmi2DoStep(t, h); the step leaves the outputs computed from them;
 *    a communication step other than control_period is refused (fmi2Error, logged with the
 *    step and the period), as is a step not from the current time;
 *  - the FMI 2.0 state machine: an illegal call is answered fmi2Error with a message naming
 *    the call and why; after fmi2Error only gets, fmi2Reset, fmi2SetFMUstate and
 *    fmi2FreeInstance are accepted;
 *  - FMU state: a copy of State (plain data, no pointers), serialised as its bytes behind a
 *    header (magic, size, GUID) that a restore checks.
 *
 * MODEL_GUID comes from rfdi_guid.h, written into the FMU's sources/ by fmus/build_sup_c.py.
 * Compile with -ffp-contract=off (the generated core is rounded operation by operation as in
 * Python).
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* no fused multiply-add: every operation rounded as in Python, whatever the compiler's default
   (gcc's is -ffp-contract=fast; fmpy compile passes no such flag) */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#elif defined(_MSC_VER)
#pragma fp_contract(off)
#endif

#include "fmi2Functions.h"
#include "rfdi_core_generated.h"
#include "rfdi_vars_generated.h"
#include "rfdi_params.h"
#include "rfdi_guid.h"

#if !SUPERVISOR_STEP_COMPLETE && !defined(RFDI_ALLOW_INCOMPLETE_CORE)
#error "rfdi_core_generated.h: Supervisor_step is a placeholder (SUPERVISOR_STEP_COMPLETE 0): no FMU on it"
#endif

#define TIME_TOLERANCE 1e-9          /* |t - now| <= this (h + |now|), as common/slave_table.py */

enum Phase { PH_INSTANTIATED, PH_INIT, PH_STEP, PH_TERMINATED, PH_ERROR, N_PHASES };
static const char *const PHASE_NAME[N_PHASES] = {
    "the instantiated state", "initialization mode", "step mode", "the terminated state",
    "the error state (after a failed call)"};
static const char *const ONLY_AFTER_ERROR =
    "after an error only fmi2Get*, fmi2Reset, fmi2SetFMUstate and fmi2FreeInstance are allowed";

/* the first value reference of each causality, in rfdi_vars_generated.h's order */
#define N_PARAMS ((int)(sizeof(Params) / sizeof(double)))
#define FIRST_INPUT VR_theta_m
#define N_INPUTS (VR_command - VR_theta_m + 1)
#define FIRST_OUTPUT VR_tau_m
#define N_OUTPUTS (N_VARS - FIRST_OUTPUT)

/* everything an FMU state holds: plain data */
typedef struct {
    int phase;
    double start_time, time;
    Params p;                   /* the parameters as set */
    double in[N_INPUTS];        /* the inputs as set (command as a double) */
    int ready;                  /* s was built from p */
    Supervisor s;
    double out[N_OUTPUTS];      /* the outputs of s (Supervisor_outputs) */
    int warned;                 /* bit i: the non-finite input SUP_IN i was logged */
} State;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
    State st;
} Instance;

/* ------------------------------------------------------------------ logging */

static void emit(Instance *m, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!m->cb.logger || (status < fmi2Warning && !m->logging)) return;
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    m->cb.logger(m->cb.componentEnvironment, m->name, status, category, "%s", buf);
}

/* an illegal or failed call: logged, and the instance in the error state */
static fmi2Status refuse(Instance *m, const char *call, const char *fmt, ...)
{
    char reason[900];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(reason, sizeof reason, fmt, ap);
    va_end(ap);
    emit(m, fmi2Error, "logStatusError", "%s: %s refused: %s", m->name, call, reason);
    m->st.phase = PH_ERROR;
    return fmi2Error;
}

static fmi2Status wrong_phase(Instance *m, const char *call, const char *allowed)
{
    if (m->st.phase == PH_ERROR) return refuse(m, call, "%s", ONLY_AFTER_ERROR);
    return refuse(m, call, "allowed only %s; the instance is in %s", allowed, PHASE_NAME[m->st.phase]);
}

/* ------------------------------------------------------------------ the supervisor */

static double *param(Params *p, const VarInfo *v) { return (double *)((char *)p + v->param_offset); }

/* rfdi_fmu.settings._static_compression [m]: gravity at 90 deg, the hand and the friction bound */
static double static_compression(const Params *p)
{
    return (p->W * p->l_c + p->tau_h_max + p->tau_f_max) / (p->alpha * p->k);
}

static fmi2Status build(Instance *m, const char *call)
{
    if (m->st.ready) return fmi2OK;
    /* rfdi_fmu.settings.resolve: x_max = 0 is taken from the rig (x_max_auto, X_MAX_REF = 4 mm);
     * the parameter itself keeps the value set */
    Params q = m->st.p;
    if (q.x_max == 0.0) q.x_max = 4.0e-3 * (static_compression(&q) / static_compression(&PARAMS_DEFAULT));
    const int code = Supervisor_init(&m->st.s, &q, q.control_period);
    if (code != 0)
        return refuse(m, call, "the supervisor cannot be built from these parameters: %s (Supervisor_init error %d)",
                      code == SUP_ERR_PERIOD ? "control_period is not > 0" :
                      code == SUP_ERR_POLICY ? "policy is not 0..3" :
                      code == SUP_ERR_LAG ? "pot_delay spans more than 63 control periods (lower pot_delay "
                                            "or raise control_period)" : "unknown error", code);
    Supervisor_outputs(&m->st.s, m->st.out);
    m->st.ready = 1;
    return fmi2OK;
}

static void defaults(Instance *m)
{
    memset(&m->st, 0, sizeof m->st);
    m->st.p = PARAMS_DEFAULT;
    m->st.phase = PH_INSTANTIATED;
}

/* plant_model.parameters.Parameter.check, same message */
static fmi2Status check_param(Instance *m, const char *call, int i, double v)
{
    const ParamLimits *q = &PARAM_LIMITS[i];
    if (!isfinite(v)) return refuse(m, call, "parameter '%s' [%s]: %g is not finite", VARS[i].name, q->unit, v);
    const int too_low = q->low_open ? v <= q->low : v < q->low;
    if (too_low || v > q->high)
        return refuse(m, call, "parameter '%s' [%s] = %g is outside its physical range %s%g, %g]: %s", VARS[i].name,
                      q->unit, v, q->low_open ? "(" : "[", q->low, q->high, q->description);
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMI: common */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation; (void)visible;
    Instance *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    if (functions) m->cb = *functions;
    snprintf(m->name, sizeof m->name, "%s", instanceName ? instanceName : "supervisor");
    m->logging = loggingOn;
    defaults(m);
    if (fmuType != fmi2CoSimulation) {
        refuse(m, "fmi2Instantiate", "this FMU is Co-Simulation only (fmuType %d)", (int)fmuType);
        free(m);
        return NULL;
    }
    if (fmuGUID && strcmp(fmuGUID, MODEL_GUID) != 0) {
        refuse(m, "fmi2Instantiate", "wrong GUID %s, expected %s", fmuGUID, MODEL_GUID);
        free(m);
        return NULL;
    }
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cats[])
{
    (void)n; (void)cats;
    ((Instance *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real startTime,
                               fmi2Boolean stopDefined, fmi2Real stopTime)
{
    static const char *call = "fmi2SetupExperiment";
    (void)tolDefined; (void)tol;
    Instance *m = c;
    if (m->st.phase != PH_INSTANTIATED) return wrong_phase(m, call, "before fmi2EnterInitializationMode");
    if (!isfinite(startTime)) return refuse(m, call, "start time %g s is not finite", startTime);
    if (stopDefined && !(stopTime >= startTime))
        return refuse(m, call, "stop time %g s is not a number at or after the start time %g s", stopTime, startTime);
    m->st.start_time = m->st.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *m = c;
    if (m->st.phase != PH_INSTANTIATED)
        return wrong_phase(m, "fmi2EnterInitializationMode", "once, after fmi2Instantiate or fmi2Reset");
    m->st.phase = PH_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    static const char *call = "fmi2ExitInitializationMode";
    Instance *m = c;
    if (m->st.phase != PH_INIT) return wrong_phase(m, call, "in initialization mode");
    if (build(m, call) != fmi2OK) return fmi2Error;
    m->st.phase = PH_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *m = c;
    if (m->st.phase != PH_INIT && m->st.phase != PH_STEP)
        return wrong_phase(m, "fmi2Terminate", "once, in initialization or step mode");
    m->st.phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    defaults(c);
    return fmi2OK;
}

/* ------------------------------------------------------------------ variables */

static const char *const TYPE_NAME[] = {"Real", "Integer"};

static fmi2Status check_vrs(Instance *m, const char *call, char type, const fmi2ValueReference vr[], size_t n,
                            const void *value)
{
    if (n > 0 && (!vr || !value)) return refuse(m, call, "value references or values NULL");
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VARS) return refuse(m, call, "value reference %u is not a variable of this FMU", vr[i]);
        if (VARS[vr[i]].type != type)
            return refuse(m, call, "%s (value reference %u) is %s %s, not %s", VARS[vr[i]].name, vr[i],
                          VARS[vr[i]].type == 'I' ? "an" : "a", TYPE_NAME[VARS[vr[i]].type == 'I'],
                          TYPE_NAME[type == 'I']);
    }
    return fmi2OK;
}

/* the value of variable vr as a double; the supervisor is built if an output is asked */
static fmi2Status get_value(Instance *m, const char *call, fmi2ValueReference vr, double *v)
{
    const VarInfo *var = &VARS[vr];
    if (var->causality == CAUS_PARAMETER) {
        *v = *param(&m->st.p, var);
    } else if (var->causality == CAUS_INPUT) {
        *v = m->st.in[vr - FIRST_INPUT];
    } else {
        if (!m->st.ready) {
            const int phase = m->st.phase;
            if (build(m, call) != fmi2OK) return fmi2Error;
            m->st.phase = phase;
        }
        *v = m->st.out[vr - FIRST_OUTPUT];
    }
    return fmi2OK;
}

static fmi2Status set_value(Instance *m, const char *call, fmi2ValueReference vr, double v)
{
    const VarInfo *var = &VARS[vr];
    const int before_start = m->st.phase == PH_INSTANTIATED || m->st.phase == PH_INIT;
    switch (var->causality) {
    case CAUS_PARAMETER:
        if (!before_start) {
            if (m->st.phase != PH_STEP) return wrong_phase(m, call, "before initialization ends and in step mode");
            return refuse(m, call, "%s is a fixed parameter: it cannot be set after initialization (t = %g s)",
                          var->name, m->st.time);
        }
        if (check_param(m, call, (int)vr, v) != fmi2OK) return fmi2Error;
        *param(&m->st.p, var) = v;
        m->st.ready = 0;
        return fmi2OK;
    case CAUS_INPUT:
        if (!before_start && m->st.phase != PH_STEP)
            return wrong_phase(m, call, "before initialization ends and in step mode");
        if (vr == VR_command && v != 0.0 && v != 1.0 && v != 2.0)
            return refuse(m, call, "input command: %g is not 0 (task), 1 (motor off) or 2 (hand guiding)", v);
        m->st.in[vr - FIRST_INPUT] = v;
        return fmi2OK;
    default:
        if (!before_start && m->st.phase != PH_STEP)
            return wrong_phase(m, call, "before initialization ends and in step mode");
        return refuse(m, call, "%s (output, %s) cannot be set", var->name, var->type == 'I' ? "discrete" : "continuous");
    }
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    static const char *call = "fmi2GetReal";
    Instance *m = c;
    if (check_vrs(m, call, 'R', vr, n, value) != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < n; i++)
        if (get_value(m, call, vr[i], &value[i]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[])
{
    static const char *call = "fmi2GetInteger";
    Instance *m = c;
    if (check_vrs(m, call, 'I', vr, n, value) != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < n; i++) {
        double v;
        if (get_value(m, call, vr[i], &v) != fmi2OK) return fmi2Error;
        value[i] = (fmi2Integer)v;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    static const char *call = "fmi2SetReal";
    Instance *m = c;
    if (m->st.phase == PH_ERROR) return refuse(m, call, "%s", ONLY_AFTER_ERROR);
    if (check_vrs(m, call, 'R', vr, n, value) != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < n; i++)
        if (set_value(m, call, vr[i], value[i]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[])
{
    static const char *call = "fmi2SetInteger";
    Instance *m = c;
    if (m->st.phase == PH_ERROR) return refuse(m, call, "%s", ONLY_AFTER_ERROR);
    if (check_vrs(m, call, 'I', vr, n, value) != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < n; i++)
        if (set_value(m, call, vr[i], (double)value[i]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[])
{
    (void)vr; (void)value;
    return n ? refuse(c, "fmi2GetBoolean", "the supervisor has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[])
{
    (void)vr; (void)value;
    return n ? refuse(c, "fmi2SetBoolean", "the supervisor has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[])
{
    (void)vr; (void)value;
    return n ? refuse(c, "fmi2GetString", "the supervisor has no String variables") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[])
{
    (void)vr; (void)value;
    return n ? refuse(c, "fmi2SetString", "the supervisor has no String variables") : fmi2OK;
}

/* ------------------------------------------------------------------ FMU state */

#define STATE_MAGIC 0x31435352u           /* "RSC1" */
typedef struct {
    uint32_t magic;
    uint32_t size;                         /* sizeof(State) */
    char guid[40];
} StateHeader;

typedef struct {
    StateHeader h;
    State st;
} Saved;

static void header(StateHeader *h)
{
    memset(h, 0, sizeof *h);
    h->magic = STATE_MAGIC;
    h->size = (uint32_t)sizeof(State);
    snprintf(h->guid, sizeof h->guid, "%s", MODEL_GUID);
}

static int own_state(const Saved *s)
{
    StateHeader h;
    header(&h);
    return s && memcmp(&s->h, &h, sizeof h) == 0;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    static const char *call = "fmi2GetFMUstate";
    Instance *m = c;
    if (!state) return refuse(m, call, "FMUstate is NULL");
    Saved *s = *state;
    if (s && !own_state(s)) return refuse(m, call, "*FMUstate is not a state of this FMU");
    if (!s && !(s = malloc(sizeof *s))) return refuse(m, call, "out of memory");
    header(&s->h);
    s->st = m->st;
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Instance *m = c;
    if (!own_state(state)) return refuse(m, "fmi2SetFMUstate", "not a state of this FMU");
    m->st = ((const Saved *)state)->st;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    Instance *m = c;
    if (!own_state(state)) return refuse(m, "fmi2SerializedFMUstateSize", "not a state of this FMU");
    if (!size) return refuse(m, "fmi2SerializedFMUstateSize", "size is NULL");
    *size = sizeof(Saved);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte b[], size_t size)
{
    static const char *call = "fmi2SerializeFMUstate";
    Instance *m = c;
    if (!own_state(state)) return refuse(m, call, "not a state of this FMU");
    if (!b || size < sizeof(Saved)) return refuse(m, call, "buffer of %zu bytes, %zu needed", size, sizeof(Saved));
    memcpy(b, state, sizeof(Saved));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *state)
{
    static const char *call = "fmi2DeSerializeFMUstate";
    Instance *m = c;
    Saved tmp;
    if (!b || !state) return refuse(m, call, "bytes or FMUstate NULL");
    if (size != sizeof(Saved)) return refuse(m, call, "%zu bytes, a state of this FMU has %zu", size, sizeof(Saved));
    memcpy(&tmp, b, sizeof tmp);
    if (!own_state(&tmp)) return refuse(m, call, "the bytes are not a state of this FMU (magic, size or GUID differ)");
    Saved *s = *state;
    if (s && !own_state(s)) return refuse(m, call, "*FMUstate is not a state of this FMU");
    if (!s && !(s = malloc(sizeof *s))) return refuse(m, call, "out of memory");
    *s = tmp;
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return refuse(c, "fmi2GetDirectionalDerivative", "this FMU gives no directional derivatives "
                  "(providesDirectionalDerivative = false)");
}

/* ------------------------------------------------------------------ FMI: Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)n; (void)order; (void)value;
    return refuse(c, "fmi2SetRealInputDerivatives", "this FMU cannot interpolate inputs (canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)n; (void)order; (void)value;
    return refuse(c, "fmi2GetRealOutputDerivatives", "this FMU gives no output derivatives (maxOutputDerivativeOrder = 0)");
}

/* a non-finite input, once per input: what the supervisor makes of it (rfdi_fmu.rfdi_supervisor_slave
 * INPUT_WARNINGS, docs/rfdi.md section 7) */
static void warn_inputs(Instance *m, double t)
{
    static const struct { int index; const char *name, *what; } checked[] = {
        {SUP_IN_theta_m, "theta_m", "the motor encoder's reading is taken as failed (latched, the last valid value held)"},
        {SUP_IN_theta_o, "theta_o", "the link encoder's reading is taken as failed (latched, the last valid value held)"},
        {SUP_IN_x, "x", "the potentiometer's reading is taken as failed (latched, the last valid value held)"},
        {SUP_IN_theta_ref, "theta_ref", "ignored: the previous reference is kept"},
        {SUP_IN_tau_applied, "tau_applied", "in monitor mode the host's torque is lost (latched): the recommendation "
                                            "is the stop"},
    };
    for (size_t k = 0; k < sizeof checked / sizeof checked[0]; k++) {
        const int i = checked[k].index;
        const double v = m->st.in[i];
        if (!isfinite(v) && !(m->st.warned & (1 << i))) {
            m->st.warned |= 1 << i;
            if (i == SUP_IN_tau_applied && m->st.p.monitor_only == 0.0) continue;
            emit(m, fmi2Warning, "logStatusWarning", "%s: t = %.6f s: input '%s' is %g: %s", m->name, t,
                 checked[k].name, v, checked[k].what);
        }
    }
}

/* rfdi_fmu.rfdi_supervisor_slave.RFDI_Supervisor.do_step */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    static const char *call = "fmi2DoStep";
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *m = c;
    const double now = m->st.time;
    if (m->st.phase != PH_STEP) return wrong_phase(m, call, "in step mode (after fmi2ExitInitializationMode)");
    if (!(isfinite(h) && h > 0.0))
        return refuse(m, call, "at t = %.17g s: communication step %g s is not a finite positive number", t, h);
    if (!(fabs(t - now) <= TIME_TOLERANCE * (h + fabs(now))))
        return refuse(m, call, "at t = %.17g s, but the instance is at t = %.17g s", t, now);
    if (build(m, call) != fmi2OK) return fmi2Error;
    const double period = m->st.p.control_period;
    if (fabs(period - h) > 1e-9 * period)
        return refuse(m, call, "t = %.6f s: communication step %.17g s: the supervisor is made for its "
                      "control_period %.17g s (filters, thresholds and gains); step at %.17g s or set control_period",
                      t, h, period, period);
    warn_inputs(m, t);
    Supervisor_step(&m->st.s, t, m->st.in);
    Supervisor_outputs(&m->st.s, m->st.out);
    m->st.time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return refuse(c, "fmi2CancelStep", "no step is pending (this FMU steps synchronously)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return refuse(c, "fmi2GetStatus", "fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *m = c;
    if (s == fmi2LastSuccessfulTime && value) {
        *value = m->st.time;
        return fmi2OK;
    }
    return refuse(m, "fmi2GetRealStatus", "unsupported status kind %d", (int)s);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return refuse(c, "fmi2GetIntegerStatus", "no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s; (void)value;
    return refuse(c, "fmi2GetBooleanStatus", "no boolean status");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return refuse(c, "fmi2GetStringStatus", "no string status");
}
