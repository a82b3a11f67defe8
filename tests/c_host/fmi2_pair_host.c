/* A plain C host of the compiled pair (issue 13 item 7): two FMI 2.0 co-simulation FMUs, a
 * supervisor and a plant, coupled by dlopen + the FMI 2.0 C API, no Python in the process.
 *
 *   fmi2_pair_host STEP STOP SUP_BINARY SUP_URI SUP_GUID PLANT_BINARY PLANT_URI PLANT_GUID ARG...
 *
 * ARG: start values  sr:VR=V si:VR=V (supervisor Real / Integer)  pr:VR=V pi:VR=V (plant);
 *      connections   ps:VR>VR (plant Real output -> supervisor Real input)
 *                    sp:VR>VR (supervisor Real output -> plant Real input)
 *                    spi:VR>VR (supervisor Integer output -> plant Integer input);
 *      printed       so:VR soi:VR po:VR poi:VR (supervisor / plant, Real / Integer outputs).
 *
 * It does what our master does (cosim/execution.py, cosim/algorithm.py) for the APVSEA
 * system: both instances set up, in initialization mode, start values set, then the initial
 * exchange (get outputs, set the connected inputs, get outputs; repeated until the outputs
 * settle, at most 3 passes), exit initialization mode; then Gauss-Seidel steps from
 * t_k = k STEP with h = STEP: the supervisor (inputs from the plant's outputs at t_k, step),
 * then the plant (inputs from the supervisor's new outputs, step).  One CSV line per
 * communication point: time, then the printed outputs (17 significant digits).  Exit status
 * 0 on success, 1 on an FMI error (logged on stderr with the FMUs' messages).
 * Used by tests/test_supervisor_c_fmu.py.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_VARS 256

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", instance ? instance : "?", (int)status, category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

typedef struct {
    void *lib;
    fmi2Component c;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetRealTYPE *get_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
    /* connected inputs of this FMU: from the other one's outputs */
    fmi2ValueReference src_r[MAX_VARS], dst_r[MAX_VARS], src_i[MAX_VARS], dst_i[MAX_VARS];
    size_t n_r, n_i;
    /* every output the host reads of this FMU (connections and printing) */
    fmi2ValueReference out_r[MAX_VARS], out_i[MAX_VARS];
    fmi2Real val_r[MAX_VARS];
    fmi2Integer val_i[MAX_VARS];
    size_t n_out_r, n_out_i;
} Fmu;

static void *sym(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing FMI function %s: %s\n", name, dlerror());
        exit(1);
    }
    return f;
}

#define CHECK(call) do { fmi2Status s_ = (call); if (s_ > fmi2Warning) { \
    fprintf(stderr, "%s failed with status %d\n", #call, (int)s_); exit(1); } } while (0)

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void load(Fmu *f, const char *binary, const char *uri, const char *guid, const char *name)
{
    memset(f, 0, sizeof *f);
    if (!(f->lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL))) {
        fprintf(stderr, "dlopen %s: %s\n", binary, dlerror());
        exit(1);
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)sym(f->lib, "fmi2Instantiate");
    f->setup = (fmi2SetupExperimentTYPE *)sym(f->lib, "fmi2SetupExperiment");
    f->enter = (fmi2EnterInitializationModeTYPE *)sym(f->lib, "fmi2EnterInitializationMode");
    f->exit_init = (fmi2ExitInitializationModeTYPE *)sym(f->lib, "fmi2ExitInitializationMode");
    f->set_real = (fmi2SetRealTYPE *)sym(f->lib, "fmi2SetReal");
    f->set_integer = (fmi2SetIntegerTYPE *)sym(f->lib, "fmi2SetInteger");
    f->get_real = (fmi2GetRealTYPE *)sym(f->lib, "fmi2GetReal");
    f->get_integer = (fmi2GetIntegerTYPE *)sym(f->lib, "fmi2GetInteger");
    f->do_step = (fmi2DoStepTYPE *)sym(f->lib, "fmi2DoStep");
    f->terminate = (fmi2TerminateTYPE *)sym(f->lib, "fmi2Terminate");
    f->free_instance = (fmi2FreeInstanceTYPE *)sym(f->lib, "fmi2FreeInstance");
    f->c = instantiate(name, fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (!f->c) {
        fprintf(stderr, "fmi2Instantiate of %s returned NULL\n", binary);
        exit(1);
    }
}

/* index of vr among f's read outputs of that type (added if new) */
static size_t output(Fmu *f, unsigned vr, int integer)
{
    fmi2ValueReference *list = integer ? f->out_i : f->out_r;
    size_t *n = integer ? &f->n_out_i : &f->n_out_r;
    for (size_t i = 0; i < *n; i++)
        if (list[i] == vr) return i;
    list[*n] = vr;
    return (*n)++;
}

static void get_outputs(Fmu *f)
{
    CHECK(f->get_real(f->c, f->out_r, f->n_out_r, f->val_r));
    CHECK(f->get_integer(f->c, f->out_i, f->n_out_i, f->val_i));
}

/* the connected inputs of `to` from the outputs of `from` (as last read) */
static void set_inputs(Fmu *to, const Fmu *from)
{
    fmi2Real r[MAX_VARS];
    fmi2Integer v[MAX_VARS];
    for (size_t i = 0; i < to->n_r; i++) r[i] = from->val_r[to->src_r[i]];
    for (size_t i = 0; i < to->n_i; i++) v[i] = from->val_i[to->src_i[i]];
    CHECK(to->set_real(to->c, to->dst_r, to->n_r, r));
    CHECK(to->set_integer(to->c, to->dst_i, to->n_i, v));
}

typedef struct { Fmu *f; size_t index; int integer; } Printed;

int main(int argc, char **argv)
{
    if (argc < 9) {
        fprintf(stderr, "usage: %s STEP STOP SUP_BINARY SUP_URI SUP_GUID PLANT_BINARY PLANT_URI PLANT_GUID ARG...\n",
                argv[0]);
        return 2;
    }
    const double step = atof(argv[1]), stop = atof(argv[2]);
    static Fmu sup, plant;
    load(&sup, argv[3], argv[4], argv[5], "supervisor");
    load(&plant, argv[6], argv[7], argv[8], "plant");
    Fmu *both[2] = {&sup, &plant};
    for (int i = 0; i < 2; i++) {
        CHECK(both[i]->setup(both[i]->c, fmi2False, 0.0, 0.0, fmi2True, stop));
        CHECK(both[i]->enter(both[i]->c));
    }
    Printed printed[MAX_VARS];
    size_t n_printed = 0;
    for (int a = 9; a < argc; a++) {
        char kind[4];
        unsigned vr, dst;
        double v;
        const char *arg = argv[a];
        if (sscanf(arg, "%3[a-z]:%u=%lf", kind, &vr, &v) == 3 && strlen(kind) == 2 && strchr("sp", kind[0])) {
            Fmu *f = kind[0] == 's' ? &sup : &plant;
            fmi2ValueReference r = vr;
            if (kind[1] == 'r') {
                fmi2Real x = v;
                CHECK(f->set_real(f->c, &r, 1, &x));
            } else {
                fmi2Integer x = (fmi2Integer)v;
                CHECK(f->set_integer(f->c, &r, 1, &x));
            }
        } else if (sscanf(arg, "%3[a-z]:%u>%u", kind, &vr, &dst) == 3) {
            Fmu *from = kind[0] == 'p' ? &plant : &sup, *to = kind[0] == 'p' ? &sup : &plant;
            const int integer = kind[2] == 'i';
            if (integer) {
                to->src_i[to->n_i] = output(from, vr, 1);
                to->dst_i[to->n_i++] = dst;
            } else {
                to->src_r[to->n_r] = output(from, vr, 0);
                to->dst_r[to->n_r++] = dst;
            }
        } else if (sscanf(arg, "%3[a-z]:%u", kind, &vr) == 2 && kind[1] == 'o' && n_printed < MAX_VARS) {
            Fmu *f = kind[0] == 's' ? &sup : &plant;
            const int integer = kind[2] == 'i';
            printed[n_printed].f = f;
            printed[n_printed].integer = integer;
            printed[n_printed++].index = output(f, vr, integer);
        } else {
            fprintf(stderr, "bad argument %s\n", arg);
            return 2;
        }
    }
    /* initial exchange (cosim.execution.Execution.initialize) */
    for (int i = 0; i < 2; i++) get_outputs(both[i]);
    for (int pass = 0; pass < 3; pass++) {
        fmi2Real before_r[2][MAX_VARS];
        fmi2Integer before_i[2][MAX_VARS];
        for (int i = 0; i < 2; i++) {
            memcpy(before_r[i], both[i]->val_r, sizeof before_r[i]);
            memcpy(before_i[i], both[i]->val_i, sizeof before_i[i]);
        }
        set_inputs(&sup, &plant);
        set_inputs(&plant, &sup);
        for (int i = 0; i < 2; i++) get_outputs(both[i]);
        int same = 1;
        for (int i = 0; i < 2; i++)
            same = same && !memcmp(before_r[i], both[i]->val_r, sizeof before_r[i])
                        && !memcmp(before_i[i], both[i]->val_i, sizeof before_i[i]);
        if (same) break;
    }
    for (int i = 0; i < 2; i++) CHECK(both[i]->exit_init(both[i]->c));
    for (int i = 0; i < 2; i++) get_outputs(both[i]);
    const long n = (long)(stop / step + 0.5);
    for (long k = 0; k <= n; k++) {
        const double t = k * step;
        printf("%.17g", t);
        for (size_t i = 0; i < n_printed; i++) {
            if (printed[i].integer) printf(",%d", (int)printed[i].f->val_i[printed[i].index]);
            else printf(",%.17g", printed[i].f->val_r[printed[i].index]);
        }
        putchar('\n');
        if (k == n) break;
        set_inputs(&sup, &plant);                    /* Gauss-Seidel: the supervisor first */
        CHECK(sup.do_step(sup.c, t, step, fmi2True));
        get_outputs(&sup);
        set_inputs(&plant, &sup);
        CHECK(plant.do_step(plant.c, t, step, fmi2True));
        get_outputs(&plant);
    }
    for (int i = 0; i < 2; i++) {
        CHECK(both[i]->terminate(both[i]->c));
        both[i]->free_instance(both[i]->c);
        dlclose(both[i]->lib);
    }
    return 0;
}
