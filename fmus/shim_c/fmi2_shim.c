/* FMI 2.0 co-simulation shim in front of a pythonfmu binary (fmus/shim.py builds it).

   pythonfmu 0.7's C++ wrapper turns every Python exception into fmi2Fatal and has no path
   to fmi2Error; after an exception it keeps using Python objects it has released.  This
   library becomes binaries/linux64/<modelIdentifier>.so; it loads pythonfmu's library (renamed
   SHIM_ORIGINAL, next to this file: dladdr + dlopen RTLD_LOCAL), forwards every fmi2 function
   to it and enforces the FMI 2.0 co-simulation state machine itself:

   * setupExperiment / enterInitializationMode only in the instantiated state, exit only in
     initialization mode, terminate only in initialization or step mode;
   * doStep only in step mode, with a finite positive step from the current time
     (|t - now| <= SHIM_TIME_TOLERANCE (h + |now|), as common/slave_table.py);
   * set: inputs and non-constant parameters before initialization ends, inputs and tunable
     parameters in step mode, never outputs, locals or constants; get: known variables of the
     function's type (value references and kinds generated from the modelDescription);
   * after fmi2Error nothing but fmi2Reset, fmi2SetFMUstate (FMI 2.0 section 2.1.3),
     fmi2FreeInstance, state, logging and status functions and, for debugging, gets;
   * after fmi2Fatal nothing but fmi2FreeInstance (which then leaves pythonfmu's instance
     alone: its wrapper may hold released objects).

   An illegal call is answered fmi2Error, with a message naming the call and why through the
   host's logger, without calling Python.  A Python exception that still reaches the wrapper
   (the slave's own checks: a value out of range, a step the supervisor refuses) comes back
   as fmi2Fatal; it is answered fmi2Error when the slave logged an error during the call: the
   project's guard (common/slave_table.py FmiGuard) does so exactly when it has caught the
   exception and given the wrapper back the references it drops, so the instance is intact
   and fmi2Reset / fmi2SetFMUstate work.  Otherwise (an exception outside the guard, e.g. in
   the slave's constructor during fmi2Reset) the answer stays fmi2Fatal.

   Logging: pythonfmu's library runs with debug logging on; this shim filters its messages by
   the host's fmi2SetDebugLogging.  Messages of status fmi2Error or worse always reach the
   host.  Messages are passed as text ("%s"), never as a format string. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "shim_table.h"

enum Phase { INSTANTIATED, INIT, STEP, STEP_FAILED, TERMINATED, ERROR, FATAL, N_PHASES };
static const char *const PHASE_NAME[N_PHASES] = {
    "the instantiated state", "initialization mode", "step mode",
    "step mode after a discarded step", "the terminated state",
    "the error state (after a failed call)", "the fatal state"};

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;       /* the host's callbacks */
    fmi2CallbackFunctions to_inner;   /* given to pythonfmu: our logger, this shim as environment */
    char *name;
    int phase;
    double time;                      /* current communication point [s] */
    int logging;
    size_t n_categories;
    char **categories;
    int slave_error;                  /* the slave logged an fmi2Error during the current call */
    int may_map;                      /* the current call may turn a guarded fmi2Fatal into fmi2Error */
} Shim;

#define STATE_MAGIC 0x314d4853u        /* "SHM1" */
#define STATE_HEADER 16                /* serialized: magic, phase (int32 each), time (double) */

typedef struct {
    uint32_t magic;
    int32_t phase;
    double time;
    fmi2FMUstate inner;
} ShimState;

/* ------------------------------------------------------------------ pythonfmu's library */

static struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *getReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2GetStringTYPE *getString;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2SetStringTYPE *setString;
    fmi2GetFMUstateTYPE *getFMUstate;
    fmi2SetFMUstateTYPE *setFMUstate;
    fmi2FreeFMUstateTYPE *freeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *serializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *serializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *deSerializeFMUstate;
    fmi2DoStepTYPE *doStep;
    fmi2GetStatusTYPE *getStatus;
    fmi2GetRealStatusTYPE *getRealStatus;
    fmi2GetIntegerStatusTYPE *getIntegerStatus;
    fmi2GetBooleanStatusTYPE *getBooleanStatus;
    fmi2GetStringStatusTYPE *getStringStatus;
} F;

static void *library;
static char load_error[1200];

/* pythonfmu's library stays loaded until the process exits (the shim is linked -z nodelete,
   as pythonfmu's library, which starts a thread, effectively is).  At exit its destructor
   finalizePythonInterpreter runs after the static shared_ptr it resets has been destroyed: a
   use after free (seen with valgrind) that corrupted the heap at exit in about half the runs
   of tests/test_fmu_hostile.py's state script.  So the shim calls it first, from an atexit
   handler registered after pythonfmu's statics (exit runs handlers in reverse order); the
   later calls then find nothing to release. */
static void (*finalize_python)(void);

static void finalize_first(void)
{
    if (finalize_python) finalize_python();
}

__attribute__((constructor)) static void load_original(void)
{
    Dl_info info;
    if (!dladdr((void *)&load_original, &info) || !info.dli_fname) {
        snprintf(load_error, sizeof load_error, "the FMI shim cannot find its own path (dladdr)");
        return;
    }
    char path[1024];
    const char *slash = strrchr(info.dli_fname, '/');
    const int dir = slash ? (int)(slash - info.dli_fname + 1) : 0;
    if (snprintf(path, sizeof path, "%.*s%s", dir, info.dli_fname, SHIM_ORIGINAL) >= (int)sizeof path) {
        snprintf(load_error, sizeof load_error, "the FMI shim's path is too long: %s", info.dli_fname);
        return;
    }
    library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        snprintf(load_error, sizeof load_error, "cannot load %s: %s", path, dlerror());
        return;
    }
#define LOAD(field, symbol)                                                                     \
    if (!(*(void **)&F.field = dlsym(library, #symbol))) {                                      \
        snprintf(load_error, sizeof load_error, "%s lacks %s", path, #symbol);                  \
        dlclose(library);                                                                       \
        library = NULL;                                                                         \
        return;                                                                                 \
    }
    LOAD(instantiate, fmi2Instantiate) LOAD(freeInstance, fmi2FreeInstance)
    LOAD(setupExperiment, fmi2SetupExperiment) LOAD(enterInitializationMode, fmi2EnterInitializationMode)
    LOAD(exitInitializationMode, fmi2ExitInitializationMode) LOAD(terminate, fmi2Terminate)
    LOAD(reset, fmi2Reset) LOAD(getReal, fmi2GetReal) LOAD(getInteger, fmi2GetInteger)
    LOAD(getBoolean, fmi2GetBoolean) LOAD(getString, fmi2GetString) LOAD(setReal, fmi2SetReal)
    LOAD(setInteger, fmi2SetInteger) LOAD(setBoolean, fmi2SetBoolean) LOAD(setString, fmi2SetString)
    LOAD(getFMUstate, fmi2GetFMUstate) LOAD(setFMUstate, fmi2SetFMUstate) LOAD(freeFMUstate, fmi2FreeFMUstate)
    LOAD(serializedFMUstateSize, fmi2SerializedFMUstateSize) LOAD(serializeFMUstate, fmi2SerializeFMUstate)
    LOAD(deSerializeFMUstate, fmi2DeSerializeFMUstate) LOAD(doStep, fmi2DoStep)
    LOAD(getStatus, fmi2GetStatus) LOAD(getRealStatus, fmi2GetRealStatus)
    LOAD(getIntegerStatus, fmi2GetIntegerStatus) LOAD(getBooleanStatus, fmi2GetBooleanStatus)
    LOAD(getStringStatus, fmi2GetStringStatus)
#undef LOAD
    *(void **)&finalize_python = dlsym(library, "finalizePythonInterpreter");
    atexit(finalize_first);
}

/* ------------------------------------------------------------------ logging */

static int category_on(const Shim *s, const char *category)
{
    if (s->n_categories == 0) return 1;
    for (size_t i = 0; i < s->n_categories; i++)
        if (category && strcmp(s->categories[i], category) == 0) return 1;
    return 0;
}

static void emit(Shim *s, fmi2Status status, const char *category, const char *text)
{
    if (!s->host.logger) return;
    if (status >= fmi2Error || (s->logging && category_on(s, category)))
        s->host.logger(s->host.componentEnvironment, s->name, status, category, "%s", text);
}

/* pythonfmu's messages: the slave's log queue, then the wrapper's own (its text as the format) */
static void inner_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                         fmi2String category, fmi2String message, ...)
{
    (void)instanceName;
    Shim *s = env;
    if (!s) return;
    if (status == fmi2Error) s->slave_error = 1;
    if (status == fmi2Fatal && s->may_map && s->slave_error) {    /* the guard kept the instance intact */
        char text[1200];
        snprintf(text, sizeof text, "%s [answered fmi2Error by the FMU's FMI shim: the slave refused the call "
                 "and stays usable after fmi2Reset or fmi2SetFMUstate]", message ? message : "");
        emit(s, fmi2Error, "logStatusError", text);
        return;
    }
    emit(s, status, category, message ? message : "");
}

static fmi2Status refuse(Shim *s, const char *call, const char *fmt, ...)
{
    char reason[800], text[1000];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(reason, sizeof reason, fmt, ap);
    va_end(ap);
    snprintf(text, sizeof text, "%s: %s refused: %s", s->name, call, reason);
    if (s->phase != FATAL) s->phase = ERROR;
    emit(s, fmi2Error, "logStatusError", text);
    return fmi2Error;
}

static fmi2Status refuse_fatal(Shim *s, const char *call)
{
    char text[400];
    snprintf(text, sizeof text, "%s: %s refused: the instance had a fatal error; only fmi2FreeInstance "
             "is allowed", s->name, call);
    emit(s, fmi2Fatal, "logStatusFatal", text);
    return fmi2Fatal;
}

/* ------------------------------------------------------------------ forwarding */

static void begin(Shim *s, int may_map)
{
    s->slave_error = 0;
    s->may_map = may_map;
}

/* the status of a forwarded call, with the phase it leaves the instance in */
static fmi2Status end(Shim *s, fmi2Status status)
{
    if (status == fmi2Fatal && s->may_map && s->slave_error) status = fmi2Error;
    s->may_map = 0;
    if (status == fmi2Fatal) s->phase = FATAL;
    else if (status == fmi2Error) s->phase = ERROR;
    return status;
}

#define SHIM(c, call)                                                                           \
    Shim *s = (Shim *)(c);                                                                      \
    if (!s) return fmi2Error;                                                                   \
    if (s->phase == FATAL) return refuse_fatal(s, call);

static const char *const ONLY_AFTER_ERROR =
    "after an earlier error only fmi2Reset, fmi2SetFMUstate and fmi2FreeInstance are allowed "
    "(and gets, for debugging)";

static fmi2Status wrong_phase(Shim *s, const char *call, const char *allowed)
{
    if (s->phase == ERROR) return refuse(s, call, "%s", ONLY_AFTER_ERROR);
    return refuse(s, call, "allowed only %s; the instance is in %s", allowed, PHASE_NAME[s->phase]);
}

/* ------------------------------------------------------------------ instance */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                          fmi2Boolean loggingOn)
{
    const char *name = instanceName ? instanceName : "";
    if (!functions) return NULL;
    if (!library || fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "%s: fmi2Instantiate refused: %s", name,
                              library ? "this FMU supports co-simulation only (fmuType fmi2CoSimulation)"
                                      : load_error);
        return NULL;
    }
    Shim *s = calloc(1, sizeof *s);
    if (!s || !(s->name = strdup(name))) {
        free(s);
        return NULL;
    }
    memcpy(&s->host, functions, sizeof s->host);
    s->to_inner.logger = inner_logger;
    s->to_inner.allocateMemory = functions->allocateMemory;
    s->to_inner.freeMemory = functions->freeMemory;
    s->to_inner.stepFinished = NULL;
    s->to_inner.componentEnvironment = s;
    s->logging = loggingOn;
    s->inner = F.instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &s->to_inner, visible,
                             fmi2True);
    if (!s->inner) {
        free(s->name);
        free(s);
        return NULL;
    }
    s->phase = INSTANTIATED;
    return s;
}

static void clear_categories(Shim *s)
{
    for (size_t i = 0; i < s->n_categories; i++) free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->n_categories = 0;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    Shim *s = c;
    if (!s) return;
    if (s->phase != FATAL) F.freeInstance(s->inner);
    clear_categories(s);
    free(s->name);
    free(s);
}

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[])
{
    SHIM(c, "fmi2SetDebugLogging")
    if (nCategories > 0 && !categories) return refuse(s, "fmi2SetDebugLogging", "categories is NULL");
    clear_categories(s);
    s->logging = loggingOn;
    if (nCategories > 0) {
        s->categories = calloc(nCategories, sizeof *s->categories);
        if (!s->categories) return refuse(s, "fmi2SetDebugLogging", "out of memory");
        for (size_t i = 0; i < nCategories; i++)
            if (categories[i] && (s->categories[s->n_categories] = strdup(categories[i]))) s->n_categories++;
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ phases */

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    static const char *call = "fmi2SetupExperiment";
    SHIM(c, call)
    if (s->phase != INSTANTIATED) return wrong_phase(s, call, "before fmi2EnterInitializationMode");
    if (!isfinite(startTime)) return refuse(s, call, "start time %g s is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return refuse(s, call, "stop time %g s is not a number at or after the start time %g s", stopTime,
                      startTime);
    begin(s, 1);
    const fmi2Status st = end(s, F.setupExperiment(s->inner, toleranceDefined, tolerance, startTime,
                                                   stopTimeDefined, stopTime));
    if (st <= fmi2Warning) s->time = startTime;
    return st;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    static const char *call = "fmi2EnterInitializationMode";
    SHIM(c, call)
    if (s->phase != INSTANTIATED) return wrong_phase(s, call, "once, after fmi2Instantiate or fmi2Reset");
    begin(s, 1);
    const fmi2Status st = end(s, F.enterInitializationMode(s->inner));
    if (st <= fmi2Warning) s->phase = INIT;
    return st;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    static const char *call = "fmi2ExitInitializationMode";
    SHIM(c, call)
    if (s->phase != INIT) return wrong_phase(s, call, "in initialization mode");
    begin(s, 1);
    const fmi2Status st = end(s, F.exitInitializationMode(s->inner));
    if (st <= fmi2Warning) s->phase = STEP;
    return st;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c)
{
    static const char *call = "fmi2Terminate";
    SHIM(c, call)
    if (s->phase != INIT && s->phase != STEP && s->phase != STEP_FAILED)
        return wrong_phase(s, call, "once, in initialization or step mode");
    begin(s, 1);
    const fmi2Status st = end(s, F.terminate(s->inner));
    if (st <= fmi2Warning) s->phase = TERMINATED;
    return st;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c)
{
    SHIM(c, "fmi2Reset")
    begin(s, 0);              /* pythonfmu re-creates the slave: an exception there is unguarded */
    const fmi2Status st = end(s, F.reset(s->inner));
    if (st <= fmi2Warning) {
        s->phase = INSTANTIATED;
        s->time = 0.0;
    }
    return st;
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    static const char *call = "fmi2DoStep";
    SHIM(c, call)
    const double t = currentCommunicationPoint, h = communicationStepSize, now = s->time;
    if (s->phase != STEP) return wrong_phase(s, call, "in step mode (after fmi2ExitInitializationMode)");
    if (!(isfinite(h) && h > 0.0))
        return refuse(s, call, "at t = %.17g s: communication step %g s is not a finite positive number", t, h);
    if (!(fabs(t - now) <= SHIM_TIME_TOLERANCE * (h + fabs(now))))
        return refuse(s, call, "at t = %.17g s, but the instance is at t = %.17g s", t, now);
    begin(s, 1);
    const fmi2Status st = end(s, F.doStep(s->inner, t, h, noSetFMUStatePriorToCurrentPoint));
    if (st <= fmi2Warning) s->time = t + h;
    else if (st == fmi2Discard) s->phase = STEP_FAILED;
    return st;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c)
{
    SHIM(c, "fmi2CancelStep")
    return refuse(s, "fmi2CancelStep", "no step is pending (this FMU steps synchronously)");
}

/* ------------------------------------------------------------------ variables */

static const char *const TYPE_NAME[] = {"unknown", "Real", "Integer", "Boolean", "String"};

static fmi2Status check_get(Shim *s, const char *call, int type, const fmi2ValueReference vr[], size_t nvr,
                            const void *value)
{
    if (nvr > 0 && (!vr || !value)) return refuse(s, call, "value references or values NULL");
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= SHIM_N_VARS || SHIM_VARS[vr[i]].type == 0)
            return refuse(s, call, "value reference %u is not a variable of this FMU", vr[i]);
        const ShimVar *v = &SHIM_VARS[vr[i]];
        if (v->type != type)
            return refuse(s, call, "%s (value reference %u) is %s %s, not %s", v->name, vr[i],
                          v->type == 2 ? "an" : "a", TYPE_NAME[v->type], TYPE_NAME[type]);
    }
    return fmi2OK;
}

static fmi2Status check_set(Shim *s, const char *call, int type, const fmi2ValueReference vr[], size_t nvr,
                            const void *value)
{
    int need;
    if (s->phase == INSTANTIATED || s->phase == INIT) need = SET_BEFORE_START;
    else if (s->phase == STEP) need = SET_IN_STEP;
    else return wrong_phase(s, call, "before initialization ends and in step mode");
    if (check_get(s, call, type, vr, nvr, value) != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const ShimVar *v = &SHIM_VARS[vr[i]];
        if (!(v->flags & need)) {
            if (v->flags & SET_BEFORE_START)
                return refuse(s, call, "%s is a %s %s: it cannot be set after initialization (t = %g s)",
                              v->name, v->variability, v->causality, s->time);
            return refuse(s, call, "%s (%s, %s) cannot be set", v->name, v->causality, v->variability);
        }
    }
    return fmi2OK;
}

#define GETTER(Name, type, ctype, field)                                                        \
    FMI2_Export fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,      \
                                         ctype value[])                                         \
    {                                                                                           \
        SHIM(c, "fmi2Get" #Name)                                                                \
        if (check_get(s, "fmi2Get" #Name, type, vr, nvr, value) != fmi2OK) return fmi2Error;     \
        const int phase = s->phase;                                                             \
        begin(s, 1);                                                                            \
        const fmi2Status st = end(s, F.field(s->inner, vr, nvr, value));                        \
        if (phase == ERROR && s->phase != FATAL) s->phase = ERROR;                              \
        return st;                                                                              \
    }

#define SETTER(Name, type, ctype, field)                                                        \
    FMI2_Export fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,      \
                                         const ctype value[])                                   \
    {                                                                                           \
        SHIM(c, "fmi2Set" #Name)                                                                \
        if (check_set(s, "fmi2Set" #Name, type, vr, nvr, value) != fmi2OK) return fmi2Error;     \
        begin(s, 1);                                                                            \
        return end(s, F.field(s->inner, vr, nvr, value));                                       \
    }

GETTER(Real, 1, fmi2Real, getReal)
GETTER(Integer, 2, fmi2Integer, getInteger)
GETTER(Boolean, 3, fmi2Boolean, getBoolean)
GETTER(String, 4, fmi2String, getString)
SETTER(Real, 1, fmi2Real, setReal)
SETTER(Integer, 2, fmi2Integer, setInteger)
SETTER(Boolean, 3, fmi2Boolean, setBoolean)
SETTER(String, 4, fmi2String, setString)

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    SHIM(c, "fmi2SetRealInputDerivatives")
    return refuse(s, "fmi2SetRealInputDerivatives", "this FMU cannot interpolate inputs (canInterpolateInputs = false)");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    SHIM(c, "fmi2GetRealOutputDerivatives")
    return refuse(s, "fmi2GetRealOutputDerivatives", "this FMU gives no output derivatives (maxOutputDerivativeOrder = 0)");
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    SHIM(c, "fmi2GetDirectionalDerivative")
    return refuse(s, "fmi2GetDirectionalDerivative", "this FMU gives no directional derivatives "
                  "(providesDirectionalDerivative = false)");
}

/* ------------------------------------------------------------------ FMU state */

static fmi2Status check_can_state(Shim *s, const char *call, int serialize)
{
    if (!SHIM_CAN_GET_AND_SET_STATE)
        return refuse(s, call, "this FMU cannot save or restore its state (canGetAndSetFMUstate = false)");
    if (serialize && !SHIM_CAN_SERIALIZE_STATE)
        return refuse(s, call, "this FMU cannot serialize its state (canSerializeFMUstate = false)");
    return fmi2OK;
}

static ShimState *own_state(fmi2FMUstate state)
{
    ShimState *st = state;
    return st && st->magic == STATE_MAGIC ? st : NULL;
}

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    static const char *call = "fmi2GetFMUstate";
    SHIM(c, call)
    if (check_can_state(s, call, 0) != fmi2OK) return fmi2Error;
    if (!FMUstate) return refuse(s, call, "FMUstate is NULL");
    ShimState *st = NULL;
    if (*FMUstate) {                      /* overwrite a state of this instance */
        if (!(st = own_state(*FMUstate))) return refuse(s, call, "*FMUstate is not a state of this FMU");
        begin(s, 1);
        const fmi2Status freed = end(s, F.freeFMUstate(s->inner, &st->inner));
        if (freed > fmi2Warning) return freed;
        st->inner = NULL;
    } else if (!(st = calloc(1, sizeof *st))) {
        return refuse(s, call, "out of memory");
    }
    const int phase = s->phase;
    begin(s, 1);
    const fmi2Status status = end(s, F.getFMUstate(s->inner, &st->inner));
    if (status > fmi2Warning) {
        if (!*FMUstate) free(st);
        return status;
    }
    st->magic = STATE_MAGIC;
    st->phase = phase;
    st->time = s->time;
    *FMUstate = st;
    return status;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    static const char *call = "fmi2SetFMUstate";
    SHIM(c, call)
    if (check_can_state(s, call, 0) != fmi2OK) return fmi2Error;
    ShimState *st = own_state(FMUstate);
    if (!st) return refuse(s, call, "not a state of this FMU");
    begin(s, 1);
    const fmi2Status status = end(s, F.setFMUstate(s->inner, st->inner));
    if (status <= fmi2Warning) {
        s->phase = st->phase;
        s->time = st->time;
    }
    return status;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    static const char *call = "fmi2FreeFMUstate";
    SHIM(c, call)
    if (!FMUstate || !*FMUstate) return fmi2OK;
    ShimState *st = own_state(*FMUstate);
    if (!st) return refuse(s, call, "not a state of this FMU");
    const int phase = s->phase;
    begin(s, 1);
    const fmi2Status status = end(s, F.freeFMUstate(s->inner, &st->inner));
    if (phase == ERROR && s->phase != FATAL) s->phase = ERROR;
    st->magic = 0;
    free(st);
    *FMUstate = NULL;
    return status;
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    static const char *call = "fmi2SerializedFMUstateSize";
    SHIM(c, call)
    if (check_can_state(s, call, 1) != fmi2OK) return fmi2Error;
    ShimState *st = own_state(FMUstate);
    if (!st || !size) return refuse(s, call, "not a state of this FMU, or size NULL");
    size_t n = 0;
    begin(s, 1);
    const fmi2Status status = end(s, F.serializedFMUstateSize(s->inner, st->inner, &n));
    if (status <= fmi2Warning) *size = n + STATE_HEADER;
    return status;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size)
{
    static const char *call = "fmi2SerializeFMUstate";
    SHIM(c, call)
    if (check_can_state(s, call, 1) != fmi2OK) return fmi2Error;
    ShimState *st = own_state(FMUstate);
    if (!st || !serializedState) return refuse(s, call, "not a state of this FMU, or the buffer NULL");
    size_t n = 0;
    begin(s, 1);
    fmi2Status status = end(s, F.serializedFMUstateSize(s->inner, st->inner, &n));
    if (status > fmi2Warning) return status;
    if (size != n + STATE_HEADER)
        return refuse(s, call, "a buffer of %zu bytes for a state of %zu bytes (fmi2SerializedFMUstateSize)",
                      size, n + STATE_HEADER);
    const uint32_t magic = STATE_MAGIC;
    const int32_t phase = st->phase;
    memcpy(serializedState, &magic, 4);
    memcpy(serializedState + 4, &phase, 4);
    memcpy(serializedState + 8, &st->time, 8);
    begin(s, 1);
    return end(s, F.serializeFMUstate(s->inner, st->inner, serializedState + STATE_HEADER, n));
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate)
{
    static const char *call = "fmi2DeSerializeFMUstate";
    SHIM(c, call)
    if (check_can_state(s, call, 1) != fmi2OK) return fmi2Error;
    uint32_t magic = 0;
    int32_t phase = -1;
    double time = NAN;
    if (serializedState && size >= STATE_HEADER) {
        memcpy(&magic, serializedState, 4);
        memcpy(&phase, serializedState + 4, 4);
        memcpy(&time, serializedState + 8, 8);
    }
    if (!FMUstate || magic != STATE_MAGIC || phase < INSTANTIATED || phase > ERROR || !isfinite(time))
        return refuse(s, call, "not a serialized state of this FMU (%zu bytes)", size);
    ShimState *st = calloc(1, sizeof *st);
    if (!st) return refuse(s, call, "out of memory");
    begin(s, 1);
    const fmi2Status status = end(s, F.deSerializeFMUstate(s->inner, serializedState + STATE_HEADER,
                                                           size - STATE_HEADER, &st->inner));
    if (status > fmi2Warning) {
        free(st);
        return status;
    }
    st->magic = STATE_MAGIC;
    st->phase = phase;
    st->time = time;
    *FMUstate = st;
    return status;
}

/* ------------------------------------------------------------------ status inquiries (passed on) */

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Status *value)
{
    SHIM(c, "fmi2GetStatus")
    return F.getStatus(s->inner, s_, value);
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Real *value)
{
    SHIM(c, "fmi2GetRealStatus")
    return F.getRealStatus(s->inner, s_, value);
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Integer *value)
{
    SHIM(c, "fmi2GetIntegerStatus")
    return F.getIntegerStatus(s->inner, s_, value);
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Boolean *value)
{
    SHIM(c, "fmi2GetBooleanStatus")
    return F.getBooleanStatus(s->inner, s_, value);
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s_, fmi2String *value)
{
    SHIM(c, "fmi2GetStringStatus")
    return F.getStringStatus(s->inner, s_, value);
}
