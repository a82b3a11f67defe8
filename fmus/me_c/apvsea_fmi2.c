/* FMI 2.0 glue of the compiled APVSEA plant: Model Exchange and Co-Simulation in one binary.
 *
 * The physics (state rates, implicit sub-step, spring force, energy, equilibrium, event
 * indicators) and the sensor laws are generated from the bond graph into
 * apvsea_generated.h by codegen/plant_c.py; this file holds only FMI plumbing and the
 * discrete logic that mirrors plant_model/plant.py and plant_model/sensors.py:
 *
 *  - fault inputs are latched: a value set in Event Mode (ME) or before fmi2DoStep (CS) acts
 *    from then on; a sensor sample taken at the same instant still uses the previous mode
 *    (CS: "from the next step"; ME: the pre() value at the sample event);
 *  - timing belt 02 broken selects the "broken" graph, backlash > 0 the "backlash" graph;
 *  - a broken cable makes the applied torque 0, else it is saturated (tau_max > 0);
 *  - ME: the sensors are sampled at time events every sample_period [s]; the backlash
 *    contact edges are state events (event indicators, contact modes frozen in between);
 *  - CS: fixed sub-steps h <= h_int of the generated linearly implicit midpoint rule (the
 *    Python plant's integrator), sensors sampled at every communication point;
 *  - the potentiometer's noise is pot_noise times Box-Muller on consecutive pairs of the
 *    splitmix64 stream seeded with `seed` (plant_model.sensors.noise_uniforms / box_muller:
 *    the Python plant's numbers, the same bits with the same libm), its spikes come from a
 *    xoshiro256** stream, the same as plant_model.sensors.Xoshiro's (same spikes as the
 *    Python plant), its delay line is that of plant_model.sensors.Potentiometer.
 *
 * MODEL_GUID comes from apvsea_guid.h, written into the FMU's sources/ by fmus/build_me.py:
 * the content hash of the FMU (fmus/metadata.py), checked by fmi2Instantiate.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "apvsea_generated.h"
#include "apvsea_guid.h"

enum Phase { PH_INSTANTIATED, PH_INIT, PH_EVENT, PH_CONTINUOUS, PH_STEP, PH_TERMINATED, PH_ERROR };

typedef struct {
    fmi2Type type;
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
    int phase;
    double p[N_P];
    double theta_o_start, sample_period;
    double u[N_U];
    int fault_in[N_FAULTS];     /* as set by the importer */
    int fault[N_FAULTS];        /* in effect */
    double X[N_X];
    double start_time, time;
    int mode[N_Z];
    double z_prev[N_Z];
    double readings[3];
    double tau_act;             /* CS: torque applied over the last step */
    long steps;                 /* CS: steps taken */
    long samples;               /* ME: sample events since the start */
    int ready;                  /* initial state computed for the current parameters */
    uint64_t rng;               /* potentiometer noise: splitmix64 state (seed + j GAMMA) */
    uint64_t rng_spike[4];      /* potentiometer spikes (plant_model.sensors.Xoshiro) */
    double *hist;               /* potentiometer delay line */
    int n_hist, cap_hist;
} Model;

/* ------------------------------------------------------------------ logging */

static void logf_(Model *m, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!m->cb.logger || (status == fmi2OK && !m->logging))
        return;
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    m->cb.logger(m->cb.componentEnvironment, m->name, status, category, "%s", buf);
}

static fmi2Status fail(Model *m, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    logf_(m, fmi2Error, "logStatusError", "%s", buf);
    m->phase = PH_ERROR;          /* FMI 2.0: after fmi2Error only gets, fmi2Reset and fmi2FreeInstance */
    return fmi2Error;
}

/* ------------------------------------------------------------------ noise */

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

static void seed_state(uint64_t *state, uint64_t seed)
{
    for (int i = 0; i < 4; i++) {          /* splitmix64 */
        uint64_t z = (seed += 0x9e3779b97f4a7c15ULL);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        state[i] = z ^ (z >> 31);
    }
}

/* offset of the spike generator's seed (plant_model.sensors.SPIKE_SEED, "SPIKE") */
#define SPIKE_SEED 0x5350494B45ULL

static void seed_rng(Model *m, uint64_t seed)
{
    m->rng = seed;
    seed_state(m->rng_spike, seed ^ SPIKE_SEED);
}

static double uniform_of(uint64_t *s)     /* xoshiro256**, in (0, 1] */
{
    const uint64_t r = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t; s[3] = rotl(s[3], 45);
    return ((r >> 11) + 1) * 0x1.0p-53;
}

/* the noise stream's next uniform in (0, 1]: splitmix64 (plant_model.sensors.noise_uniforms) */
static double uniform(Model *m)
{
    uint64_t z = (m->rng += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return ((z >> 11) + 1) * 0x1.0p-53;
}

/* plant_model.sensors.box_muller, same order of operations */
static double gaussian(Model *m)
{
    const double u1 = uniform(m), u2 = uniform(m);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

/* a potentiometer spike: +-pot_spike_amp with probability pot_spike_rate * step
   (plant_model.sensors.Potentiometer._spike, the same stream) */
static double spike(Model *m, double step)
{
    const double rate = m->p[P_pot_spike_rate], amp = m->p[P_pot_spike_amp];
    if (!(rate > 0.0 && amp > 0.0)) return 0.0;
    const double u = uniform_of(m->rng_spike);
    double prob = rate * step;
    if (prob > 1.0) prob = 1.0;
    return u <= 0.5 * prob ? amp : (u <= prob ? -amp : 0.0);
}

/* ------------------------------------------------------------------ plant logic */

static int variant(const Model *m)
{
    if (m->fault[F_timing_belt]) return V_broken;
    return m->p[P_backlash] > 0.0 ? V_backlash : V_rigid;
}

/* fixed sub-steps of a communication step h: h / n <= h_int (plant_model.plant.substeps) */
static long substep_count(const Model *m, double h)
{
    const double ratio = ceil(h / m->p[P_h_int] - 1e-9);
    return ratio < 1.0 ? 1 : (long)ratio;
}

/* sub-steps of a step across an edge of belt 02's play: also h / n <= CONTACT_STEP b / (k + k_belt)
   (plant_model.plant.contact_substeps) */
#define CONTACT_STEP 2.0
static long contact_substep_count(const Model *m, double h)
{
    long n = substep_count(m, h);
    if (m->p[P_b] > 0.0) {
        const double hc = CONTACT_STEP * m->p[P_b] / (m->p[P_k] + m->p[P_k_belt]);
        const double ratio = ceil(h / hc - 1e-9);
        if (ratio > (double)n) n = (long)ratio;
    }
    return n;
}

static int contact_mode(double delta, double half)
{
    return (delta > half) - (delta < -half);
}

/* parameters as the equations see them: broken belt without damper sheds the force at once */
static void effective_params(const Model *m, double *p)
{
    memcpy(p, m->p, sizeof m->p);
    if (variant(m) == V_broken && m->p[P_b] <= 0.0) p[P_b] = 1.0;
}

static double applied_torque(const Model *m, const int *fault)
{
    return fault[F_cable] ? 0.0 : saturation_law(m->u[0], m->p[P_tau_max]);
}

static void inputs(const Model *m, double *u)
{
    u[0] = (m->type == fmi2CoSimulation && m->steps > 0) ? m->tau_act : applied_torque(m, m->fault);
    for (int i = 1; i < N_U; i++) u[i] = m->u[i];
}

/* the brake's anchor after a sub-step (plant_model.plant.APVSEAPlant._slip): released it
   follows the motor; engaged it slides only to keep k_brake (theta_m - anchor) within tau_brake */
static void slip(Model *m, double *u)
{
    const double th = m->X[X_theta_m];
    if (m->u[U_brake] == 0.0) {
        m->u[U_theta_brake] = th;
    } else {
        const double e = m->p[P_k_brake] * (th - m->u[U_theta_brake]);
        if (e > m->p[P_tau_brake]) m->u[U_theta_brake] = th - m->p[P_tau_brake] / m->p[P_k_brake];
        else if (e < -m->p[P_tau_brake]) m->u[U_theta_brake] = th + m->p[P_tau_brake] / m->p[P_k_brake];
    }
    if (u) u[U_theta_brake] = m->u[U_theta_brake];
}

/* plant_model.sensors.Potentiometer._delayed */
static double delayed(Model *m, double x, double step)
{
    const double delay = m->p[P_pot_delay];
    if (delay <= 0.0) return x;
    if (m->n_hist == m->cap_hist) {
        int cap = m->cap_hist ? 2 * m->cap_hist : 64;
        double *h = realloc(m->hist, cap * sizeof *h);
        if (!h) return x;
        m->hist = h;
        m->cap_hist = cap;
    }
    m->hist[m->n_hist++] = x;
    const double lag = delay / step;
    int n = m->n_hist;
    const int keep = (int)lag + 2;
    if (n > keep) {
        memmove(m->hist, m->hist + (n - keep), keep * sizeof *m->hist);
        m->n_hist = n = keep;
    }
    const double pos = fmax(n - 1 - lag, 0.0);
    const int i = (int)pos;
    const double frac = pos - i;
    return i + 1 >= n ? m->hist[i] : (1 - frac) * m->hist[i] + frac * m->hist[i + 1];
}

/* plant_model.plant.APVSEAPlant._sample with the sensor laws of apvsea_generated.h */
static void sample(Model *m, double step)
{
    const double cpr[2] = {m->p[P_enc_m_cpr], m->p[P_enc_o_cpr]};
    const double theta[2] = {m->X[X_theta_m], m->X[X_theta_o]};
    const int fault[2] = {m->fault[F_motor_encoder], m->fault[F_link_encoder]};
    /* "+ 0.0": Python's floor() and round() return ints, so a reading of zero is +0.0 there;
       C's floor(-0.0) and rint(-0.4) are -0.0 (the same number, other bits) */
    for (int i = 0; i < 2; i++) {
        if (fault[i] == 0) m->readings[i] = encoder_law(theta[i], cpr[i]) + 0.0;
        else if (fault[i] == 2) m->readings[i] = 0.0;
    }
    const double xd = delayed(m, m->X[X_x], step);
    const double n = gaussian(m) * m->p[P_pot_noise];
    const double s = spike(m, step);
    const int f = m->fault[F_potentiometer];
    if (f == 0) m->readings[2] = potentiometer_law(xd + n + s, m->p[P_pot_range], m->p[P_pot_bits]) + 0.0;
    else if (f == 1) m->readings[2] = -m->p[P_pot_range];
}

/* contact modes from the event indicators' signs; at z == 0 the crossing direction decides */
static void update_modes(Model *m)
{
    double p[N_P], u[N_U], z[N_Z];
    effective_params(m, p);
    inputs(m, u);
    INDICATORS[variant(m)](m->X, u, p, z);
    const int *side = Z_SIDE[variant(m)];
    for (int i = 0; i < N_Z; i++) {
        if (side[i] > 0) m->mode[i] = z[i] > 0 || (z[i] == 0 && m->z_prev[i] < 0);
        else if (side[i] < 0) m->mode[i] = z[i] < 0 || (z[i] == 0 && m->z_prev[i] > 0);
        else m->mode[i] = 0;
        m->z_prev[i] = z[i];
    }
}

/* fault inputs take effect; returns 1 if a state was reset */
static int latch_faults(Model *m)
{
    memcpy(m->fault, m->fault_in, sizeof m->fault);
    if (variant(m) == V_broken && m->p[P_b] <= 0.0 && m->X[X_x] != 0.0) {
        m->X[X_x] = 0.0;
        return 1;
    }
    return 0;
}

static fmi2Status check_params(Model *m)
{
    for (int i = 0; i < N_P; i++) {
        const double v = m->p[i];
        const int low = PARAM_LOW_OPEN[i] ? v <= PARAM_LOW[i] : v < PARAM_LOW[i];
        if (!isfinite(v) || low || v > PARAM_HIGH[i])
            return fail(m, "parameter '%s' [%s] = %g is outside its physical range %s%g, %g]: %s", PARAM_NAME[i],
                        PARAM_UNIT[i], v, PARAM_LOW_OPEN[i] ? "(" : "[", PARAM_LOW[i], PARAM_HIGH[i], PARAM_DESC[i]);
    }
    if (m->p[P_backlash] > 0.0 && m->p[P_b] <= 0.0)
        return fail(m, "parameter 'b' must be > 0 when 'backlash' > 0: the moving plant is massless, so within "
                       "the gap only the damper sets its speed");
    if (!(m->sample_period >= 1e-6 && m->sample_period <= 1.0))
        return fail(m, "parameter 'sample_period' [s] = %g is outside [1e-06, 1]", m->sample_period);
    return fmi2OK;
}

/* the initial state for the current parameters: equilibrium, sensors sampled once, healthy */
static void prepare(Model *m)
{
    equilibrium(m->theta_o_start, m->p, m->X);
    if (m->p[P_backlash] > 0.0) {
        /* belt 02 carries the spring force at rest, the play taken up on the loaded side
           (plant_model.plant.belt_stretch_at_rest); the motor angle follows */
        const double F = m->p[P_k] * m->X[4] + m->p[P_k3] * m->X[4] * m->X[4] * m->X[4];
        if (F != 0.0) {
            const double d = copysign(0.5 * m->p[P_alpha] * m->p[P_backlash] + fabs(F) / m->p[P_k_belt], F);
            m->X[5] = d;
            m->X[0] = (m->X[4] + d + m->p[P_alpha] * m->X[2]) / m->p[P_beta];
        }
    }
    m->u[U_theta_brake] = m->X[X_theta_m];
    memset(m->fault, 0, sizeof m->fault);
    seed_rng(m, (uint64_t)m->p[P_seed]);
    m->n_hist = 0;
    m->readings[0] = m->readings[1] = m->readings[2] = 0.0;
    sample(m, m->type == fmi2ModelExchange ? m->sample_period : 1e-3);
    m->time = m->start_time;
    m->steps = m->samples = 0;
    m->tau_act = 0.0;
    for (int i = 0; i < N_Z; i++) m->z_prev[i] = 0.0;
    update_modes(m);
    m->ready = 1;
}

static void ensure_ready(Model *m)
{
    if (!m->ready) prepare(m);
}

static void defaults(Model *m)
{
    memcpy(m->p, PARAM_DEFAULT, sizeof m->p);
    m->theta_o_start = 0.0;
    m->sample_period = SAMPLE_PERIOD_DEFAULT;
    memset(m->u, 0, sizeof m->u);
    memset(m->fault_in, 0, sizeof m->fault_in);
    memset(m->fault, 0, sizeof m->fault);
    m->start_time = m->time = 0.0;
    m->ready = 0;
}

/* ------------------------------------------------------------------ FMI: common */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation; (void)visible;
    Model *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    if (functions) m->cb = *functions;
    snprintf(m->name, sizeof m->name, "%s", instanceName ? instanceName : "plant");
    m->logging = loggingOn;
    m->type = fmuType;
    if (fmuGUID && strcmp(fmuGUID, MODEL_GUID) != 0) {
        fail(m, "wrong GUID %s, expected %s", fmuGUID, MODEL_GUID);
        free(m);
        return NULL;
    }
    defaults(m);
    m->phase = PH_INSTANTIATED;
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    Model *m = c;
    if (!m) return;
    free(m->hist);
    free(m);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cats[])
{
    (void)n; (void)cats;
    ((Model *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real startTime,
                               fmi2Boolean stopDefined, fmi2Real stopTime)
{
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stopTime;
    Model *m = c;
    if (m->phase != PH_INSTANTIATED) return fail(m, "fmi2SetupExperiment is only allowed once, before initialization");
    m->start_time = m->time = startTime;
    m->ready = 0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Model *m = c;
    if (m->phase != PH_INSTANTIATED) return fail(m, "fmi2EnterInitializationMode is only allowed once, after instantiation");
    m->phase = PH_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Model *m = c;
    if (m->phase != PH_INIT) return fail(m, "fmi2ExitInitializationMode is only allowed in initialization mode");
    if (check_params(m) != fmi2OK) {
        m->phase = PH_ERROR;
        return fmi2Error;
    }
    prepare(m);
    m->phase = m->type == fmi2ModelExchange ? PH_EVENT : PH_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Model *m = c;
    if (m->phase == PH_TERMINATED || m->phase == PH_ERROR || m->phase == PH_INSTANTIATED)
        return fail(m, "fmi2Terminate is only allowed after fmi2EnterInitializationMode, once, and after no error");
    m->phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Model *m = c;
    defaults(m);
    m->phase = PH_INSTANTIATED;
    return fmi2OK;
}

static fmi2Status check_vr(Model *m, fmi2ValueReference vr, int integer)
{
    if (vr >= N_VARS) return fail(m, "unknown value reference %u", vr);
    if (VARS[vr].integer != integer)
        return fail(m, "variable %s is %s", VARS[vr].name, integer ? "Real, not Integer" : "Integer, not Real");
    return fmi2OK;
}

static double get_value(Model *m, const VarInfo *v)
{
    double p[N_P], u[N_U], dX[N_X];
    switch (v->kind) {
    case K_PARAM: return m->p[v->index];
    case K_THETA_O_START: return m->theta_o_start;
    case K_SAMPLE_PERIOD: return m->sample_period;
    case K_INPUT: return m->u[v->index];
    case K_FAULT: return m->fault_in[v->index];
    }
    ensure_ready(m);
    effective_params(m, p);
    inputs(m, u);
    switch (v->kind) {
    case K_READING: return m->readings[v->index];
    case K_STATE: return m->X[v->index];
    case K_FORCE: return FORCE[variant(m)](m->X, u, p);
    case K_ENERGY: return ENERGY[variant(m)](m->X, u, p);
    case K_TAU_ACT:
        if (m->type == fmi2CoSimulation)
            return m->steps > 0 ? m->tau_act : applied_torque(m, m->fault_in);
        return u[0];
    case K_DER:
        RHS[variant(m)](m->X, u, p, m->mode, dX);
        return dX[v->index];
    }
    return 0.0;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (check_vr(m, vr[i], 0) != fmi2OK) return fmi2Error;
        value[i] = get_value(m, &VARS[vr[i]]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[])
{
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (check_vr(m, vr[i], 1) != fmi2OK) return fmi2Error;
        value[i] = (fmi2Integer)get_value(m, &VARS[vr[i]]);
    }
    return fmi2OK;
}

static fmi2Status set_value(Model *m, fmi2ValueReference r, double v)
{
    const VarInfo *var = &VARS[r];
    const int before_start = m->phase == PH_INSTANTIATED || m->phase == PH_INIT;
    if (m->phase == PH_ERROR || m->phase == PH_TERMINATED)
        return fail(m, "%s cannot be set after fmi2Terminate or an error (only fmi2Reset)", var->name);
    switch (var->kind) {
    case K_PARAM:
    case K_THETA_O_START:
    case K_SAMPLE_PERIOD:
        if (!before_start) return fail(m, "parameter %s is fixed after initialization", var->name);
        if (var->kind == K_PARAM) {
            const int i = var->index;
            const int low = PARAM_LOW_OPEN[i] ? v <= PARAM_LOW[i] : v < PARAM_LOW[i];
            if (!isfinite(v) || low || v > PARAM_HIGH[i])
                return fail(m, "parameter '%s' [%s] = %g is outside its physical range %s%g, %g]: %s",
                            PARAM_NAME[i], PARAM_UNIT[i], v, PARAM_LOW_OPEN[i] ? "(" : "[", PARAM_LOW[i],
                            PARAM_HIGH[i], PARAM_DESC[i]);
            m->p[i] = v;
        } else if (var->kind == K_THETA_O_START) {
            m->theta_o_start = v;
        } else {
            m->sample_period = v;
        }
        m->ready = 0;
        return fmi2OK;
    case K_INPUT:
        if (var->index == U_brake && v != 0.0 && v != 1.0)
            return fail(m, "input brake: %g is not 0 (released) or 1 (engaged)", v);
        m->u[var->index] = v;
        return fmi2OK;
    case K_FAULT:
        if (v != (int)v || v < 0 || v > FAULT_MAX_MODE[var->index])
            return fail(m, "input %s: %g is not a fault mode (0..%d, see the variable's description)",
                        var->name, v, FAULT_MAX_MODE[var->index]);
        m->fault_in[var->index] = (int)v;
        return fmi2OK;
    }
    return fail(m, "variable %s cannot be set", var->name);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    Model *m = c;
    for (size_t i = 0; i < n; i++)
        if (check_vr(m, vr[i], 0) != fmi2OK || set_value(m, vr[i], value[i]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[])
{
    Model *m = c;
    for (size_t i = 0; i < n; i++)
        if (check_vr(m, vr[i], 1) != fmi2OK || set_value(m, vr[i], value[i]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[])
{
    (void)vr; (void)value;
    return n ? fail(c, "the plant has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[])
{
    (void)vr; (void)value;
    return n ? fail(c, "the plant has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[])
{
    (void)vr; (void)value;
    return n ? fail(c, "the plant has no String variables") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[])
{
    (void)vr; (void)value;
    return n ? fail(c, "the plant has no String variables") : fmi2OK;
}

/* FMU state: a copy of the instance and its delay line */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Model *m = c, *s = *state ? (Model *)*state : calloc(1, sizeof *s);
    if (!s) return fail(m, "out of memory");
    double *hist = s->hist;
    int cap = s->cap_hist;
    *s = *m;
    s->hist = hist;
    s->cap_hist = cap;
    if (m->n_hist > s->cap_hist) {
        double *h = realloc(s->hist, m->cap_hist * sizeof *h);
        if (!h) return fail(m, "out of memory");
        s->hist = h;
        s->cap_hist = m->cap_hist;
    }
    if (m->n_hist) memcpy(s->hist, m->hist, m->n_hist * sizeof *m->hist);
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Model *m = c, *s = state;
    double *hist = m->hist;
    int cap = m->cap_hist;
    fmi2CallbackFunctions cb = m->cb;
    char name[sizeof m->name];
    memcpy(name, m->name, sizeof name);
    *m = *s;
    m->cb = cb;
    memcpy(m->name, name, sizeof name);
    m->hist = hist;
    m->cap_hist = cap;
    if (s->n_hist > m->cap_hist) {
        double *h = realloc(m->hist, s->cap_hist * sizeof *h);
        if (!h) return fail(m, "out of memory");
        m->hist = h;
        m->cap_hist = s->cap_hist;
    }
    if (s->n_hist) memcpy(m->hist, s->hist, s->n_hist * sizeof *s->hist);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    if (state && *state) {
        free(((Model *)*state)->hist);
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{
    (void)s; (void)size;
    return fail(c, "FMU state serialization is not supported");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size)
{
    (void)s; (void)b; (void)size;
    return fail(c, "FMU state serialization is not supported");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s)
{
    (void)s; (void)b; (void)size;
    return fail(c, "FMU state serialization is not supported");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return fail(c, "directional derivatives are not provided");
}

/* ------------------------------------------------------------------ FMI: Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    ((Model *)c)->phase = PH_EVENT;
    return fmi2OK;
}

static double next_sample_time(const Model *m)
{
    return m->start_time + (m->samples + 1) * m->sample_period;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    Model *m = c;
    ensure_ready(m);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    if (m->time >= next_sample_time(m) - 1e-9 * m->sample_period) {
        sample(m, m->sample_period);         /* with the fault modes in effect until now */
        m->samples++;
    }
    if (latch_faults(m)) info->valuesOfContinuousStatesChanged = fmi2True;
    slip(m, NULL);
    update_modes(m);
    info->nextEventTimeDefined = fmi2True;
    info->nextEventTime = next_sample_time(m);
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    ((Model *)c)->phase = PH_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    slip((Model *)c, NULL);   /* the brake's anchor slides between integrator steps (ME) */
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    ((Model *)c)->time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    Model *m = c;
    if (nx != N_X) return fail(m, "%zu continuous states given, the plant has %d", nx, N_X);
    ensure_ready(m);
    memcpy(m->X, x, sizeof m->X);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    Model *m = c;
    double p[N_P], u[N_U];
    if (nx != N_X) return fail(m, "%zu derivatives asked, the plant has %d states", nx, N_X);
    ensure_ready(m);
    effective_params(m, p);
    inputs(m, u);
    RHS[variant(m)](m->X, u, p, m->mode, dx);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    Model *m = c;
    double p[N_P], u[N_U], zz[N_Z];
    if (nz != N_Z) return fail(m, "%zu event indicators asked, the plant has %d", nz, N_Z);
    ensure_ready(m);
    effective_params(m, p);
    inputs(m, u);
    INDICATORS[variant(m)](m->X, u, p, zz);
    memcpy(z, zz, sizeof zz);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    Model *m = c;
    if (nx != N_X) return fail(m, "%zu continuous states asked, the plant has %d", nx, N_X);
    ensure_ready(m);
    memcpy(x, m->X, sizeof m->X);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    Model *m = c;
    if (nx != N_X) return fail(m, "%zu nominals asked, the plant has %d states", nx, N_X);
    memcpy(x_nominal, STATE_NOMINAL, sizeof STATE_NOMINAL);
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMI: Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    return n ? fail(c, "input derivatives are not used (canInterpolateInputs = false)") : fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    return n ? fail(c, "output derivatives are not provided") : fmi2OK;
}

static const char *const INPUT_NAME[N_U] = {"tau_m", "tau_h", "tau_ext", "brake", "theta_brake"};

/* plant_model.plant.APVSEAPlant.step */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Model *m = c;
    double p[N_P], u[N_U];
    if (m->phase != PH_STEP)
        return fail(m, "t = %.6f s: fmi2DoStep is only allowed after initialization, before fmi2Terminate "
                    "and after no error (phase %d)", t, m->phase);
    if (!(h > 0.0 && isfinite(h))) {
        m->phase = PH_ERROR;
        return fail(m, "t = %.6f s: communication step %g s is not a finite positive number", t, h);
    }
    if (!(fabs(t - m->time) <= 1e-9 * (h + fabs(m->time)))) {
        m->phase = PH_ERROR;
        return fail(m, "fmi2DoStep at t = %.9g s, but the instance is at t = %.9g s", t, m->time);
    }
    ensure_ready(m);
    for (int i = 0; i < N_U; i++)
        if (!isfinite(m->u[i]))
            return fail(m, "t = %.6f s: input %s = %g [N m] is not finite; the step was not taken", t,
                        INPUT_NAME[i], m->u[i]);
    if (!(h > 0.0)) return fail(m, "t = %.6f s: communication step %g s is not positive", t, h);
    latch_faults(m);
    const int v = variant(m);
    effective_params(m, p);
    m->tau_act = applied_torque(m, m->fault);
    u[0] = m->tau_act;
    for (int i = 1; i < N_U; i++) u[i] = m->u[i];
    const double anchor = m->u[U_theta_brake];
    const long n = substep_count(m, h);
    if (v == V_backlash) {
        /* a step across an edge of the play is retaken with contact sub-steps
           (plant_model.plant.APVSEAPlant._backlash_step) */
        double X0[N_X];
        memcpy(X0, m->X, sizeof X0);
        const double half = 0.5 * m->p[P_alpha] * m->p[P_backlash];
        const int mode = contact_mode(X0[5], half);
        int switched = 0;
        for (long i = 0; i < n; i++) {
            SUBSTEP[v](m->X, u, p, h / n);
            slip(m, u);
            switched = switched || contact_mode(m->X[5], half) != mode;
        }
        const long nf = contact_substep_count(m, h);
        if (switched && nf > n) {
            memcpy(m->X, X0, sizeof X0);
            m->u[U_theta_brake] = u[U_theta_brake] = anchor;
            for (long i = 0; i < nf; i++) {
                SUBSTEP[v](m->X, u, p, h / nf);
                slip(m, u);
            }
        }
    } else {
        const double hs = h / n;
        for (long i = 0; i < n; i++) {
            SUBSTEP[v](m->X, u, p, hs);
            slip(m, u);
        }
    }
    for (int i = 0; i < N_X; i++)
        if (!isfinite(m->X[i])) {
            m->phase = PH_ERROR;
            return fail(m, "plant state not finite at t = %.6f s", t + h);
        }
    m->time = t + h;
    m->steps++;
    sample(m, h);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return fail(c, "fmi2DoStep is synchronous, there is nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return fail(c, "fmi2GetStatus: fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Model *m = c;
    if (s == fmi2LastSuccessfulTime) {
        *value = m->time;
        return fmi2OK;
    }
    return fail(m, "fmi2GetRealStatus: unsupported status kind %d", (int)s);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return fail(c, "fmi2GetIntegerStatus: no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s; (void)value;
    return fail(c, "fmi2GetBooleanStatus: no boolean status");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return fail(c, "fmi2GetStringStatus: no string status");
}
