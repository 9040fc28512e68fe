/* BARC_faulty: the BARC plant FMU with injectable faults, for the tests of how the bench handles bad FMUs.
 *
 * Built from fmus/barc/sources/barc.c (the BARC model, copied beside it by tests/fmus/__init__.py), the shared
 * fmus/common/slave.c and this file, which compiles the FMI 2.0 front end (fmus/common/fmi2_slave.c) in with five
 * of its functions renamed and wraps those (co-simulation only): the same variables as BARC plus two tunable parameters,
 *   fault_time [s]  the first fmi2DoStep at a communication point >= fault_time (1e-9 s slack) is faulty;
 *   fault_mode      0 none, 1 fmi2DoStep returns fmi2Error with a logged message, 2 the step runs but every
 *                   output reads NaN from then on (fmi2OK: a silent fault), 3 fmi2DoStep hangs (sleeps for an
 *                   hour), 4 segmentation fault (write through a NULL pointer), 5 fmi2DoStep returns fmi2Fatal.
 * The fault parameters are per instance, back to 0 on fmi2Reset, and not part of the FMU state.
 */
#define _POSIX_C_SOURCE 200809L /* nanosleep */
#include <math.h>
#include <string.h>
#ifdef _WIN32
#include <windows.h>
#else
#include <time.h>
#endif

#include "fmi2Functions.h" /* first: the exported declarations keep the standard names */

#undef fmi2Instantiate
#undef fmi2Reset
#undef fmi2GetReal
#undef fmi2SetReal
#undef fmi2DoStep
#define fmi2Instantiate barc_Instantiate
#define fmi2Reset barc_Reset
#define fmi2GetReal barc_GetReal
#define fmi2SetReal barc_SetReal
#define fmi2DoStep barc_DoStep
#include "fmi2_slave.c"
#undef fmi2Instantiate
#undef fmi2Reset
#undef fmi2GetReal
#undef fmi2SetReal
#undef fmi2DoStep

#define FAULTY_GUID "{1affad92-6f38-4b13-83d6-41c1758ee2cf}"

#define VR_FAULT_TIME ((fmi2ValueReference)MODEL.n_vars) /* after BARC's variables */
#define VR_FAULT_MODE (VR_FAULT_TIME + 1)
enum { FAULT_NONE, FAULT_ERROR, FAULT_NAN, FAULT_HANG, FAULT_SEGFAULT, FAULT_FATAL, N_FAULTS };

/* A BARC instance with the fault settings (the BARC functions see the first member). */
typedef struct {
    Instance base;
    fmi2Real fault_time, fault_mode;
    int nan_outputs;
} Faulty;

static int is_fault_vr(fmi2ValueReference v) { return v == VR_FAULT_TIME || v == VR_FAULT_MODE; }

static void log_fatal(Instance *in, const char *fmt, ...) MODEL_PRINTF(2, 3);

static void log_fatal(Instance *in, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_message(in, fmi2Fatal, "logStatusError", fmt, ap);
    va_end(ap);
}

static void sleep_one_second(void) {
#ifdef _WIN32
    Sleep(1000);
#else
    const struct timespec second = {1, 0};
    nanosleep(&second, NULL);
#endif
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *base;
    Faulty *f;
    if (functions == NULL) return NULL;
    if (fmuGUID == NULL || strcmp(fmuGUID, FAULTY_GUID) != 0) {
        log_early(functions, instanceName, "fmi2Instantiate: GUID mismatch: modelDescription.xml has %s, the "
                  "binary %s", fmuGUID ? fmuGUID : "NULL", FAULTY_GUID);
        return NULL;
    }
    base = (Instance *)barc_Instantiate(instanceName, fmuType, MODEL.guid, fmuResourceLocation, functions,
                                        visible, loggingOn);
    if (base == NULL) return NULL;
    f = (Faulty *)functions->allocateMemory(1, sizeof(Faulty));
    if (f == NULL) {
        fmi2FreeInstance(base);
        return NULL;
    }
    f->base = *base; /* takes over the name and values; fmi2FreeInstance frees f through &f->base */
    functions->freeMemory(base);
    f->fault_time = f->fault_mode = 0.0;
    f->nan_outputs = 0;
    return f;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Faulty *f = (Faulty *)c;
    const fmi2Status status = barc_Reset(c);
    if (status == fmi2OK) f->fault_time = f->fault_mode = 0.0, f->nan_outputs = 0;
    return status;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Faulty *f = (Faulty *)c;
    size_t i;
    if (f == NULL) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (is_fault_vr(vr[i])) {
            value[i] = vr[i] == VR_FAULT_TIME ? f->fault_time : f->fault_mode;
            continue;
        }
        if (barc_GetReal(c, &vr[i], 1, &value[i]) != fmi2OK) return fmi2Error;
        if (f->nan_outputs && in_range(vr[i], MODEL.first_output, MODEL.n_outputs)) value[i] = NAN;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Faulty *f = (Faulty *)c;
    size_t i, faults = 0;
    if (f == NULL) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!is_fault_vr(vr[i])) continue;
        faults++;
        if (!allowed(&f->base, "fmi2SetReal", SETTABLE)) return fmi2Error;
        if (vr[i] == VR_FAULT_TIME ? !isfinite(value[i])
                                   : !(value[i] >= 0.0 && value[i] < N_FAULTS && value[i] == floor(value[i])))
            return fail(&f->base, "fmi2SetReal: %s=%g is not valid (fault_mode: 0..%d)",
                        vr[i] == VR_FAULT_TIME ? "fault_time" : "fault_mode", value[i], N_FAULTS - 1);
    }
    if (faults == 0) return barc_SetReal(c, vr, nvr, value); /* the per-step path */
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_FAULT_TIME) f->fault_time = value[i];
        else if (vr[i] == VR_FAULT_MODE) f->fault_mode = value[i];
        else if (barc_SetReal(c, &vr[i], 1, &value[i]) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Faulty *f = (Faulty *)c;
    const fmi2Real t = currentCommunicationPoint;
    int i;
    if (f == NULL) return fmi2Error;
    if (f->base.mode == MODE_STEP && t >= f->fault_time - 1e-9) {
        switch ((int)f->fault_mode) {
        case FAULT_ERROR:
            f->base.mode = MODE_ERROR;
            return fail(&f->base, "injected fault: fmi2DoStep fails at t=%.4f (fault_time=%g)", t, f->fault_time);
        case FAULT_NAN:
            f->nan_outputs = 1;
            break;
        case FAULT_HANG:
            for (i = 0; i < 3600; i++) sleep_one_second();
            f->base.mode = MODE_ERROR;
            return fail(&f->base, "injected fault: fmi2DoStep hung for an hour at t=%.4f", t);
        case FAULT_SEGFAULT: {
            volatile int *volatile null = NULL; /* volatile: the compiler cannot prove it NULL and drop the write */
            *null = 1;
            break;
        }
        case FAULT_FATAL:
            f->base.mode = MODE_ERROR;
            log_fatal(&f->base, "injected fault: fmi2DoStep fatal at t=%.4f (fault_time=%g)", t, f->fault_time);
            return fmi2Fatal;
        default:
            break;
        }
    }
    return barc_DoStep(c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
}
