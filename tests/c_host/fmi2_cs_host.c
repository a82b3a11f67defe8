/* A plain C host of an FMI 2.0 co-simulation FMU: dlopen + the FMI 2.0 C API, no Python.
 *
 *   fmi2_cs_host BINARY RESOURCE_URI GUID STEP STOP [r:VR=VALUE | i:VR=VALUE | o:VR] ...
 *
 * Instantiates the FMU in BINARY (binaries/<platform>/<modelIdentifier>.so of an unzipped
 * FMU), sets the Real (r:) and Integer (i:) start values in initialization mode, steps from
 * communication point k STEP to (k + 1) STEP [s] up to STOP [s] (fmpy's points: an FMU that
 * takes variable steps sees fmpy's step sizes to the last bit), and prints one CSV line per
 * communication point:
 * time, then the Real outputs o:VR in the order given, each with 17 significant digits
 * (exact round trip of a double).  Exit status 0 on success, 1 on any FMI error (logged on
 * stderr, with the FMU's own messages).  Used by tests/test_me_fmu.py.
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
    fprintf(stderr, "%s failed with status %d\n", #call, (int)s_); return 1; } } while (0)

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: %s BINARY RESOURCE_URI GUID STEP STOP [r:VR=V|i:VR=V|o:VR]...\n", argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen %s: %s\n", argv[1], dlerror());
        return 1;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init = (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)sym(lib, "fmi2SetReal");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)sym(lib, "fmi2SetInteger");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)sym(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance");

    double step = atof(argv[4]), stop = atof(argv[5]);
    fmi2ValueReference out[MAX_VARS];
    size_t n_out = 0;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate returned NULL\n");
        return 1;
    }
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2True, stop));
    CHECK(enter(c));
    for (int a = 6; a < argc; a++) {
        unsigned vr;
        double v;
        if (argv[a][0] == 'o' && sscanf(argv[a], "o:%u", &vr) == 1 && n_out < MAX_VARS) {
            out[n_out++] = vr;
        } else if (argv[a][0] == 'r' && sscanf(argv[a], "r:%u=%lf", &vr, &v) == 2) {
            fmi2ValueReference r = vr;
            fmi2Real x = v;
            CHECK(set_real(c, &r, 1, &x));
        } else if (argv[a][0] == 'i' && sscanf(argv[a], "i:%u=%lf", &vr, &v) == 2) {
            fmi2ValueReference r = vr;
            fmi2Integer x = (fmi2Integer)v;
            CHECK(set_integer(c, &r, 1, &x));
        } else {
            fprintf(stderr, "bad argument %s\n", argv[a]);
            return 2;
        }
    }
    CHECK(exit_init(c));
    fmi2Real values[MAX_VARS];
    long n = (long)(stop / step + 0.5);
    for (long k = 0; k <= n; k++) {
        double t = k * step;
        CHECK(get_real(c, out, n_out, values));
        printf("%.17g", t);
        for (size_t i = 0; i < n_out; i++)
            printf(",%.17g", values[i]);
        putchar('\n');
        if (k < n)      /* communication points k STEP, as fmpy's simulate_fmu steps */
            CHECK(do_step(c, t, (k + 1) * step - t, fmi2True));
    }
    CHECK(terminate(c));
    free_instance(c);
    dlclose(lib);
    return 0;
}
