/* fmi2_slave: the FMI 2.0 co-simulation functions of a model described by MODEL (see fmi2_slave.h).
 *
 * A call in the wrong state, an unknown value reference or setting an output returns fmi2Error with a message
 * and has no effect. After a failed step the instance is in the error state: getters, FMU state get/set,
 * fmi2Reset, fmi2Terminate and fmi2FreeInstance still work. All data lives in the instance (any number of
 * instances per process); messages reach the logger as "%s", text, so a '%' in one never reaches the host's
 * formatter.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2_slave.h"

#define ANY_MODE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP | MODE_TERMINATED | MODE_ERROR)
#define BEFORE_STEP (MODE_INSTANTIATED | MODE_INITIALIZATION)
#define SETTABLE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP)

/* An FMU state: a fixed-size record (same build and platform only), followed by the MODEL.n_vars values. */
typedef struct {
    unsigned magic;
    Mode mode;
    fmi2Real time;
    fmi2Real r[];
} State;

#define STATE_SIZE (sizeof(State) + MODEL.n_vars * sizeof(fmi2Real))

/* ---------------------------------------------------------------- logging */

static void log_to(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status, fmi2String category,
                   const char *fmt, va_list ap) FMI2_SLAVE_PRINTF(5, 0);

static void log_to(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status, fmi2String category,
                   const char *fmt, va_list ap) {
    char message[512];
    if (cb == NULL || cb->logger == NULL) return;
    vsnprintf(message, sizeof message, fmt, ap);
    cb->logger(cb->componentEnvironment, name, status, category, "%s", message);
}

static void log_early(const fmi2CallbackFunctions *cb, fmi2String name, const char *fmt, ...) FMI2_SLAVE_PRINTF(3, 4);

static void log_early(const fmi2CallbackFunctions *cb, fmi2String name, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_to(cb, name ? name : MODEL.identifier, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

fmi2Status fail(Instance *in, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_to(&in->cb, in->name, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
    return fmi2Error;
}

static void log_event(Instance *in, const char *fmt, ...) FMI2_SLAVE_PRINTF(2, 3);

static void log_event(Instance *in, const char *fmt, ...) {
    va_list ap;
    if (!in->log_events) return;
    va_start(ap, fmt);
    log_to(&in->cb, in->name, fmi2OK, "logEvents", fmt, ap);
    va_end(ap);
}

static const char *mode_name(Mode mode) {
    switch (mode) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "initialization mode";
    case MODE_STEP: return "step mode";
    case MODE_TERMINATED: return "terminated";
    default: return "error";
    }
}

/* The call `fn` is allowed in the modes of `mask` (FMI 2.0 co-simulation state machine). */
static int allowed(Instance *in, const char *fn, unsigned mask) {
    if (in->mode & mask) return 1;
    fail(in, "%s is not allowed in %s", fn, mode_name(in->mode));
    return 0;
}

#define GUARD(fn, mask)                                                                                      \
    Instance *in = (Instance *)c;                                                                             \
    if (in == NULL) return fmi2Error;                                                                         \
    if (!allowed(in, fn, mask)) return fmi2Error

static fmi2Status unsupported(fmi2Component c, const char *fn, const char *why) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    return fail(in, "%s is not supported: %s", fn, why);
}

static fmi2Status model_exchange_only(fmi2Component c, const char *fn) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    return fail(in, "%s is not supported: %s is a co-simulation FMU", fn, MODEL.identifier);
}

/* first <= v < first + n */
static int in_range(fmi2ValueReference v, fmi2ValueReference first, fmi2ValueReference n) {
    return v >= first && v - first < n;
}

static void set_start_values(Instance *in) {
    in->mode = MODE_INSTANTIATED;
    in->time = 0.0;
    memcpy(in->r, MODEL.start, MODEL.n_vars * sizeof(fmi2Real));
}

/* ---------------------------------------------------------------- FMI: common */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    size_t i;
    GUARD("fmi2SetDebugLogging", ANY_MODE);
    for (i = 0; i < nCategories; i++)
        if (categories[i] == NULL ||
            (strcmp(categories[i], "logEvents") != 0 && strcmp(categories[i], "logStatusError") != 0))
            return fail(in, "fmi2SetDebugLogging: unknown log category %s (known: logEvents, logStatusError)",
                        categories[i] ? categories[i] : "NULL");
    for (i = 0; i < nCategories; i++)
        if (strcmp(categories[i], "logEvents") == 0) in->log_events = loggingOn;
    if (nCategories == 0) in->log_events = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *in;
    (void)fmuResourceLocation; /* no resources */
    (void)visible;             /* no user interface */
    if (functions == NULL) return NULL;
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_early(functions, instanceName, "fmi2Instantiate: the instance name must not be empty");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        log_early(functions, instanceName, "fmi2Instantiate: %s is a co-simulation FMU (no model exchange)",
                  MODEL.identifier);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL.guid) != 0) {
        log_early(functions, instanceName,
                  "fmi2Instantiate: GUID mismatch: modelDescription.xml has %s, the binary %s "
                  "(the FMU was not built from these sources)",
                  fmuGUID ? fmuGUID : "NULL", MODEL.guid);
        return NULL;
    }
    if (functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        log_early(functions, instanceName, "fmi2Instantiate: allocateMemory and freeMemory are required");
        return NULL;
    }
    in = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (in == NULL) return NULL;
    in->name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    in->r = (fmi2Real *)functions->allocateMemory(MODEL.n_vars, sizeof(fmi2Real));
    if (in->name == NULL || in->r == NULL) {
        functions->freeMemory(in->name);
        functions->freeMemory(in->r);
        functions->freeMemory(in);
        return NULL;
    }
    strcpy(in->name, instanceName);
    in->cb = *functions;
    in->log_events = loggingOn;
    set_start_values(in);
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in == NULL) return;
    in->cb.freeMemory(in->r);
    in->cb.freeMemory(in->name);
    in->cb.freeMemory(in);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    GUARD("fmi2SetupExperiment", MODE_INSTANTIATED);
    (void)toleranceDefined, (void)tolerance; /* the model's own integrator settings set the accuracy */
    (void)stopTimeDefined, (void)stopTime;
    if (!isfinite(startTime)) return fail(in, "fmi2SetupExperiment: startTime=%g is not finite", startTime);
    in->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GUARD("fmi2EnterInitializationMode", MODE_INSTANTIATED);
    in->mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    char state[400];
    size_t i, used = 0;
    GUARD("fmi2ExitInitializationMode", MODE_INITIALIZATION);
    if (!MODEL.initial_ok(in)) {
        in->mode = MODE_ERROR;
        return fmi2Error;
    }
    in->mode = MODE_STEP;
    state[0] = '\0';
    for (i = 0; i < MODEL.n_states && used < sizeof state; i++) {
        const fmi2ValueReference vr = MODEL.first_output + (fmi2ValueReference)i;
        const int n = snprintf(state + used, sizeof state - used, " %s=%g", MODEL.names[vr], in->r[vr]);
        if (n < 0) break;
        used += (size_t)n;
    }
    log_event(in, "initialized at t=%g:%s", in->time, state);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GUARD("fmi2Terminate", MODE_STEP | MODE_ERROR);
    in->mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    GUARD("fmi2Reset", ANY_MODE);
    set_start_values(in);
    log_event(in, "reset to the start values");
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMI: values */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    GUARD("fmi2GetReal", ANY_MODE);
    for (i = 0; i < nvr; i++)
        if (vr[i] >= MODEL.n_vars) return fail(in, "fmi2GetReal: unknown value reference %u", vr[i]);
    for (i = 0; i < nvr; i++) value[i] = in->r[vr[i]];
    if (MODEL.computed != NULL) MODEL.computed(in, vr, nvr, value);
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t i;
    GUARD("fmi2SetReal", SETTABLE);
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (v >= MODEL.n_vars) return fail(in, "fmi2SetReal: unknown value reference %u", v);
        if (in_range(v, MODEL.first_output, MODEL.n_outputs))
            return fail(in, "fmi2SetReal: %s is an output", MODEL.names[v]);
        if (in_range(v, MODEL.first_start, MODEL.n_states) && !(in->mode & BEFORE_STEP))
            return fail(in, "fmi2SetReal: %s can only be set before fmi2ExitInitializationMode", MODEL.names[v]);
    }
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        in->r[v] = value[i];
        if (in_range(v, MODEL.first_start, MODEL.n_states)) /* the state outputs follow their start values */
            in->r[MODEL.first_output + (v - MODEL.first_start)] = value[i];
    }
    return fmi2OK;
}

#define NO_VARIABLES(fn, type)                                                                               \
    GUARD(fn, ANY_MODE);                                                                                      \
    (void)value;                                                                                              \
    return nvr == 0 ? fmi2OK                                                                                  \
                    : fail(in, fn ": %s has no " type " variables (value reference %u)", MODEL.identifier, vr[0])

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    NO_VARIABLES("fmi2GetInteger", "Integer");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    NO_VARIABLES("fmi2GetBoolean", "Boolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    NO_VARIABLES("fmi2GetString", "String");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    NO_VARIABLES("fmi2SetInteger", "Integer");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    NO_VARIABLES("fmi2SetBoolean", "Boolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    NO_VARIABLES("fmi2SetString", "String");
}

/* ---------------------------------------------------------------- FMI: FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    State *s;
    GUARD("fmi2GetFMUstate", ANY_MODE);
    s = (State *)*FMUstate;
    if (s == NULL) {
        s = (State *)in->cb.allocateMemory(1, STATE_SIZE);
        if (s == NULL) return fail(in, "fmi2GetFMUstate: out of memory");
        *FMUstate = s;
    }
    s->magic = MODEL.state_magic;
    s->mode = in->mode;
    s->time = in->time;
    memcpy(s->r, in->r, MODEL.n_vars * sizeof(fmi2Real));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    const State *s = (const State *)FMUstate;
    GUARD("fmi2SetFMUstate", ANY_MODE);
    if (s == NULL || s->magic != MODEL.state_magic)
        return fail(in, "fmi2SetFMUstate: not a %s FMU state", MODEL.identifier);
    in->mode = s->mode;
    in->time = s->time;
    memcpy(in->r, s->r, MODEL.n_vars * sizeof(fmi2Real));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    GUARD("fmi2FreeFMUstate", ANY_MODE);
    if (FMUstate != NULL && *FMUstate != NULL) {
        in->cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    GUARD("fmi2SerializedFMUstateSize", ANY_MODE);
    (void)FMUstate;
    *size = STATE_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    GUARD("fmi2SerializeFMUstate", ANY_MODE);
    if (FMUstate == NULL || ((const State *)FMUstate)->magic != MODEL.state_magic)
        return fail(in, "fmi2SerializeFMUstate: not a %s FMU state", MODEL.identifier);
    if (size < STATE_SIZE) return fail(in, "fmi2SerializeFMUstate: buffer of %zu bytes is too small", size);
    memcpy(serializedState, FMUstate, STATE_SIZE);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    State head;
    GUARD("fmi2DeSerializeFMUstate", ANY_MODE);
    if (size != STATE_SIZE)
        return fail(in, "fmi2DeSerializeFMUstate: %zu bytes is not a %s FMU state", size, MODEL.identifier);
    memcpy(&head, serializedState, sizeof head);
    if (head.magic != MODEL.state_magic)
        return fail(in, "fmi2DeSerializeFMUstate: not a %s FMU state", MODEL.identifier);
    if (*FMUstate == NULL) {
        *FMUstate = in->cb.allocateMemory(1, STATE_SIZE);
        if (*FMUstate == NULL) return fail(in, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(*FMUstate, serializedState, STATE_SIZE);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

/* ---------------------------------------------------------------- FMI: model exchange (not provided) */

fmi2Status fmi2EnterEventMode(fmi2Component c) { return model_exchange_only(c, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    (void)fmi2eventInfo;
    return model_exchange_only(c, "fmi2NewDiscreteStates");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return model_exchange_only(c, "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return model_exchange_only(c, "fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    return model_exchange_only(c, "fmi2SetTime");
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x, (void)nx;
    return model_exchange_only(c, "fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives, (void)nx;
    return model_exchange_only(c, "fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators, (void)ni;
    return model_exchange_only(c, "fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x, (void)nx;
    return model_exchange_only(c, "fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal, (void)nx;
    return model_exchange_only(c, "fmi2GetNominalsOfContinuousStates");
}

/* ---------------------------------------------------------------- FMI: co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false (inputs are held)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    const fmi2Real t = currentCommunicationPoint, h = communicationStepSize;
    fmi2Status status;
    GUARD("fmi2DoStep", MODE_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!isfinite(t) || !isfinite(h) || h < 0.0)
        return fail(in, "fmi2DoStep: invalid communication point t=%g or step size h=%g", t, h);
    status = MODEL.do_step(in, t, h);
    if (status == fmi2OK) in->time = t + h;
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep is synchronous (canRunAsynchronuously is false)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    GUARD("fmi2GetStatus", ANY_MODE);
    (void)s, (void)value;
    return fmi2Discard; /* no asynchronous step: no pending status */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    GUARD("fmi2GetRealStatus", ANY_MODE);
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = in->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    GUARD("fmi2GetIntegerStatus", ANY_MODE);
    (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    GUARD("fmi2GetBooleanStatus", ANY_MODE);
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False; /* the FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    GUARD("fmi2GetStringStatus", ANY_MODE);
    (void)s, (void)value;
    return fmi2Discard;
}
