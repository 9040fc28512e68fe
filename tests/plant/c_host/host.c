/* A minimal non-Python FMI 2.0 co-simulation master: proves the BARC binary loads and runs with only dlopen.
 *
 * usage: host LIBRARY GUID STEPS H DELTA A VX0
 * Instantiates the FMU, sets vx0, initializes, runs STEPS steps of size H with the inputs held and prints
 * "vx vy omega X Y psi" (%.17g) after the last step. Exit 1 on any FMI error (the FMU's messages on stderr).
 * The host itself does not link libm: the library must bring its own dependencies (it is built with -lm).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %s status %d: ", category, name, (int)status);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void *load(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (f == NULL) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(1);
    }
    return f;
}

#define CHECK(call)                                                                                          \
    do {                                                                                                     \
        if ((call) > fmi2Warning) {                                                                          \
            fprintf(stderr, "%s failed\n", #call);                                                           \
            return 1;                                                                                        \
        }                                                                                                    \
    } while (0)

int main(int argc, char **argv) {
    const fmi2ValueReference vr_in[2] = {0, 1}, vr_out[6] = {2, 3, 4, 5, 6, 7}, vr_vx0 = 19;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Real u[2], y[6], vx0, h;
    fmi2Component c;
    long steps, k;
    void *lib;
    if (argc != 8) {
        fprintf(stderr, "usage: %s LIBRARY GUID STEPS H DELTA A VX0\n", argv[0]);
        return 2;
    }
    steps = atol(argv[3]);
    h = atof(argv[4]);
    u[0] = atof(argv[5]);
    u[1] = atof(argv[6]);
    vx0 = atof(argv[7]);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 1;
    }
    {
        fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)load(lib, "fmi2Instantiate");
        fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)load(lib, "fmi2SetReal");
        fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)load(lib, "fmi2GetReal");
        fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)load(lib, "fmi2SetupExperiment");
        fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)load(lib, "fmi2EnterInitializationMode");
        fmi2ExitInitializationModeTYPE *exit_init = (fmi2ExitInitializationModeTYPE *)load(lib, "fmi2ExitInitializationMode");
        fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)load(lib, "fmi2DoStep");
        fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)load(lib, "fmi2Terminate");
        fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)load(lib, "fmi2FreeInstance");

        c = instantiate("host", fmi2CoSimulation, argv[2], NULL, &cb, fmi2False, fmi2False);
        if (c == NULL) {
            fprintf(stderr, "fmi2Instantiate returned NULL\n");
            return 1;
        }
        CHECK(set_real(c, &vr_vx0, 1, &vx0));
        CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK(enter(c));
        CHECK(exit_init(c));
        CHECK(set_real(c, vr_in, 2, u));
        for (k = 0; k < steps; k++) CHECK(do_step(c, (fmi2Real)k * h, h, fmi2True));
        CHECK(get_real(c, vr_out, 6, y));
        printf("%.17g %.17g %.17g %.17g %.17g %.17g\n", y[0], y[1], y[2], y[3], y[4], y[5]);
        CHECK(terminate(c));
        free_instance(c);
    }
    dlclose(lib);
    return 0;
}
