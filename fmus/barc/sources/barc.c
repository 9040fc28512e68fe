/* BARC 1/10 race car: a hand-written FMI 2.0 co-simulation FMU (model identifier BARC).
 *
 * Dynamic bicycle model with Pacejka-like lateral tyre forces and a rolling-resistance deceleration
 * (SPEC.md section 1), integrated over each communication step by fixed-step RK4 with n equal sub-steps,
 * n = max(1, ceil(h / max_internal_step - 1e-9)): the same equations, operation order and integrator as
 * testbench/plant/barc.py, so both agree to round-off.
 *
 * Safe region: every sub-step must keep the state finite and vx >= vx_min (the tyre slip angles divide by
 * vx). Otherwise fmi2DoStep logs the reason, returns fmi2Error and leaves the state where it was; the
 * instance is then in the error state (getters, fmi2Reset, fmi2SetFMUstate, fmi2Terminate still work).
 * All data lives in the instance (any number of instances per process).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_GUID "{0a30563a-bbba-4007-9ae6-6d8f85ec59cc}"

/* Value references = indices into Instance.r (the order of modelDescription.xml). */
enum {
    VR_DELTA, VR_A,                                                     /* inputs */
    VR_VX, VR_VY, VR_OMEGA, VR_X, VR_Y, VR_PSI,                         /* outputs = the state */
    VR_M, VR_I, VR_LF, VR_LR, VR_B, VR_C, VR_D, VR_MU, VR_G,            /* tunable parameters */
    VR_MAX_INTERNAL_STEP, VR_VX_MIN,
    VR_VX0, VR_VY0, VR_OMEGA0, VR_X0, VR_Y0, VR_PSI0,                   /* fixed: initial state */
    N_VARS
};
#define N_STATES 6
#define MAX_SUBSTEPS 10000000.0 /* refuse steps that would take minutes (h / max_internal_step too large) */

static const char *const NAMES[N_VARS] = {
    "delta", "a", "vx", "vy", "omega", "X", "Y", "psi", "m", "I", "lf", "lr", "b", "c", "d", "mu", "g",
    "max_internal_step", "vx_min", "vx0", "vy0", "omega0", "X0", "Y0", "psi0"};

/* Start values; the outputs start at the initial state. */
static const fmi2Real START[N_VARS] = {
    0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.98, 0.03, 0.125, 0.125, 6.0, 1.6, 7.76, 0.1, 9.81,
    1e-3, 0.05, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0};

typedef enum { MODE_INSTANTIATED = 1, MODE_INITIALIZATION = 2, MODE_STEP = 4, MODE_TERMINATED = 8, MODE_ERROR = 16 } Mode;
#define ANY_MODE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP | MODE_TERMINATED | MODE_ERROR)
#define BEFORE_STEP (MODE_INSTANTIATED | MODE_INITIALIZATION)
#define SETTABLE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP)

typedef struct {
    fmi2CallbackFunctions cb; /* a copy: the host's struct need not outlive fmi2Instantiate */
    char *name;
    fmi2Boolean log_events; /* debug category logEvents; errors are always logged */
    Mode mode;
    fmi2Real time;
    fmi2Real r[N_VARS];
} Instance;

#define STATE_MAGIC 0x42415243u /* "BARC": guards fmi2SetFMUstate / fmi2DeSerializeFMUstate */

typedef struct {
    unsigned magic;
    Mode mode;
    fmi2Real time;
    fmi2Real r[N_VARS];
} State;

/* ---------------------------------------------------------------- logging */

static void log_to(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status, fmi2String category,
                   const char *fmt, va_list ap) {
    char message[512];
    if (cb == NULL || cb->logger == NULL) return;
    vsnprintf(message, sizeof message, fmt, ap);
    /* pass the text as an argument: a '%' in it never reaches the host's formatter */
    cb->logger(cb->componentEnvironment, name, status, category, "%s", message);
}

static void log_early(const fmi2CallbackFunctions *cb, fmi2String name, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_to(cb, name ? name : "BARC", fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

/* Log an error and return fmi2Error; the instance keeps its mode (the call had no effect). */
static fmi2Status fail(Instance *in, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_to(&in->cb, in->name, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
    return fmi2Error;
}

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

/* ---------------------------------------------------------------- model */

/* Time derivative of s = [vx, vy, omega, X, Y, psi] with the inputs held (cd, sd = cos, sin of delta). */
static void derivatives(const fmi2Real *r, fmi2Real cd, fmi2Real sd, const fmi2Real s[N_STATES],
                        fmi2Real ds[N_STATES]) {
    const fmi2Real vx = s[0], vy = s[1], om = s[2], psi = s[5];
    const fmi2Real alpha_f = r[VR_DELTA] - atan((vy + r[VR_LF] * om) / vx);
    const fmi2Real alpha_r = -atan((vy - r[VR_LR] * om) / vx);
    const fmi2Real fyf = r[VR_D] * sin(r[VR_C] * atan(r[VR_B] * alpha_f));
    const fmi2Real fyr = r[VR_D] * sin(r[VR_C] * atan(r[VR_B] * alpha_r));
    const fmi2Real cp = cos(psi), sp = sin(psi);
    ds[0] = r[VR_A] - fyf * sd / r[VR_M] - r[VR_MU] * r[VR_G] + om * vy;
    ds[1] = (fyf * cd + fyr) / r[VR_M] - om * vx;
    ds[2] = (fyf * r[VR_LF] * cd - fyr * r[VR_LR]) / r[VR_I];
    ds[3] = vx * cp - vy * sp;
    ds[4] = vx * sp + vy * cp;
    ds[5] = om;
}

/* Parameters the equations can run with; returns 0 after logging the first bad one. */
static int parameters_ok(Instance *in) {
    int i;
    for (i = VR_M; i <= VR_PSI0; i++)
        if (!isfinite(in->r[i])) {
            fail(in, "parameter %s=%g is not finite", NAMES[i], in->r[i]);
            return 0;
        }
    if (!(in->r[VR_M] > 0.0 && in->r[VR_I] > 0.0 && in->r[VR_MAX_INTERNAL_STEP] > 0.0 && in->r[VR_VX_MIN] > 0.0)) {
        fail(in, "m=%g, I=%g, max_internal_step=%g and vx_min=%g must be > 0", in->r[VR_M], in->r[VR_I],
             in->r[VR_MAX_INTERNAL_STEP], in->r[VR_VX_MIN]);
        return 0;
    }
    return 1;
}

/* The state s at time t is finite and vx >= vx_min; otherwise logs why and returns 0. */
static int state_ok(Instance *in, const fmi2Real s[N_STATES], fmi2Real t) {
    int i;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(s[i])) {
            fail(in, "non-finite state %s=%g at t=%.4f", NAMES[VR_VX + i], s[i], t);
            return 0;
        }
    if (s[0] < in->r[VR_VX_MIN]) {
        fail(in, "vx=%.4g m/s below vx_min=%g m/s at t=%.4f (the tyre model is singular at vx=0)", s[0],
             in->r[VR_VX_MIN], t);
        return 0;
    }
    return 1;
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
        log_early(functions, instanceName, "fmi2Instantiate: BARC is a co-simulation FMU (no model exchange)");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_early(functions, instanceName,
                  "fmi2Instantiate: GUID mismatch: modelDescription.xml has %s, the binary %s "
                  "(the FMU was not built from these sources)",
                  fmuGUID ? fmuGUID : "NULL", MODEL_GUID);
        return NULL;
    }
    if (functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        log_early(functions, instanceName, "fmi2Instantiate: allocateMemory and freeMemory are required");
        return NULL;
    }
    in = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (in == NULL) return NULL;
    in->name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    if (in->name == NULL) {
        functions->freeMemory(in);
        return NULL;
    }
    strcpy(in->name, instanceName);
    in->cb = *functions;
    in->log_events = loggingOn;
    in->mode = MODE_INSTANTIATED;
    in->time = 0.0;
    memcpy(in->r, START, sizeof START);
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in == NULL) return;
    in->cb.freeMemory(in->name);
    in->cb.freeMemory(in);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    GUARD("fmi2SetupExperiment", MODE_INSTANTIATED);
    (void)toleranceDefined, (void)tolerance; /* fixed-step integrator: max_internal_step sets the accuracy */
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
    GUARD("fmi2ExitInitializationMode", MODE_INITIALIZATION);
    if (!parameters_ok(in) || !state_ok(in, &in->r[VR_VX], in->time)) {
        in->mode = MODE_ERROR;
        return fmi2Error;
    }
    in->mode = MODE_STEP;
    log_event(in, "initialized at t=%g: vx=%g vy=%g omega=%g X=%g Y=%g psi=%g", in->time, in->r[VR_VX],
              in->r[VR_VY], in->r[VR_OMEGA], in->r[VR_X], in->r[VR_Y], in->r[VR_PSI]);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GUARD("fmi2Terminate", MODE_STEP | MODE_ERROR);
    in->mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    GUARD("fmi2Reset", ANY_MODE);
    in->mode = MODE_INSTANTIATED;
    in->time = 0.0;
    memcpy(in->r, START, sizeof START);
    log_event(in, "reset to the start values");
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMI: values */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    GUARD("fmi2GetReal", ANY_MODE);
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS) return fail(in, "fmi2GetReal: unknown value reference %u", vr[i]);
        value[i] = in->r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t i;
    GUARD("fmi2SetReal", SETTABLE);
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (v >= N_VARS) return fail(in, "fmi2SetReal: unknown value reference %u", v);
        if (v >= VR_VX && v <= VR_PSI) return fail(in, "fmi2SetReal: %s is an output", NAMES[v]);
        if (v >= VR_VX0 && !(in->mode & BEFORE_STEP))
            return fail(in, "fmi2SetReal: %s can only be set before fmi2ExitInitializationMode", NAMES[v]);
    }
    for (i = 0; i < nvr; i++) {
        in->r[vr[i]] = value[i];
        if (vr[i] >= VR_VX0) in->r[VR_VX + (vr[i] - VR_VX0)] = value[i]; /* outputs follow the initial state */
    }
    return fmi2OK;
}

#define NO_VARIABLES(fn, type)                                                                               \
    GUARD(fn, ANY_MODE);                                                                                      \
    (void)value;                                                                                              \
    return nvr == 0 ? fmi2OK : fail(in, fn ": BARC has no " type " variables (value reference %u)", vr[0])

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
        s = (State *)in->cb.allocateMemory(1, sizeof(State));
        if (s == NULL) return fail(in, "fmi2GetFMUstate: out of memory");
        *FMUstate = s;
    }
    s->magic = STATE_MAGIC;
    s->mode = in->mode;
    s->time = in->time;
    memcpy(s->r, in->r, sizeof in->r);
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    const State *s = (const State *)FMUstate;
    GUARD("fmi2SetFMUstate", ANY_MODE);
    if (s == NULL || s->magic != STATE_MAGIC) return fail(in, "fmi2SetFMUstate: not a BARC FMU state");
    in->mode = s->mode;
    in->time = s->time;
    memcpy(in->r, s->r, sizeof in->r);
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
    *size = sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    GUARD("fmi2SerializeFMUstate", ANY_MODE);
    if (FMUstate == NULL || ((const State *)FMUstate)->magic != STATE_MAGIC)
        return fail(in, "fmi2SerializeFMUstate: not a BARC FMU state");
    if (size < sizeof(State)) return fail(in, "fmi2SerializeFMUstate: buffer of %zu bytes is too small", size);
    memcpy(serializedState, FMUstate, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    State s;
    GUARD("fmi2DeSerializeFMUstate", ANY_MODE);
    if (size != sizeof(State)) return fail(in, "fmi2DeSerializeFMUstate: %zu bytes is not a BARC FMU state", size);
    memcpy(&s, serializedState, sizeof s);
    if (s.magic != STATE_MAGIC) return fail(in, "fmi2DeSerializeFMUstate: not a BARC FMU state");
    if (*FMUstate == NULL) {
        *FMUstate = in->cb.allocateMemory(1, sizeof(State));
        if (*FMUstate == NULL) return fail(in, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(*FMUstate, &s, sizeof s);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

/* ---------------------------------------------------------------- FMI: model exchange (not provided) */

#define ME_ONLY "BARC is a co-simulation FMU"

fmi2Status fmi2EnterEventMode(fmi2Component c) { return unsupported(c, "fmi2EnterEventMode", ME_ONLY); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    (void)fmi2eventInfo;
    return unsupported(c, "fmi2NewDiscreteStates", ME_ONLY);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return unsupported(c, "fmi2EnterContinuousTimeMode", ME_ONLY);
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return unsupported(c, "fmi2CompletedIntegratorStep", ME_ONLY);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    return unsupported(c, "fmi2SetTime", ME_ONLY);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x, (void)nx;
    return unsupported(c, "fmi2SetContinuousStates", ME_ONLY);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives, (void)nx;
    return unsupported(c, "fmi2GetDerivatives", ME_ONLY);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators, (void)ni;
    return unsupported(c, "fmi2GetEventIndicators", ME_ONLY);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x, (void)nx;
    return unsupported(c, "fmi2GetContinuousStates", ME_ONLY);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal, (void)nx;
    return unsupported(c, "fmi2GetNominalsOfContinuousStates", ME_ONLY);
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
    fmi2Real s[N_STATES], k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], tmp[N_STATES];
    fmi2Real cd, sd, dt, n_real;
    long n, k;
    int i;
    GUARD("fmi2DoStep", MODE_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!isfinite(t) || !isfinite(h) || h < 0.0)
        return fail(in, "fmi2DoStep: invalid communication point t=%g or step size h=%g", t, h);
    if (!isfinite(in->r[VR_DELTA]) || !isfinite(in->r[VR_A]))
        return fail(in, "non-finite input delta=%g, a=%g at t=%.4f; state not advanced", in->r[VR_DELTA],
                    in->r[VR_A], t);
    if (!parameters_ok(in)) return fmi2Error;
    n_real = ceil(h / in->r[VR_MAX_INTERNAL_STEP] - 1e-9);
    if (n_real > MAX_SUBSTEPS)
        return fail(in, "fmi2DoStep: h=%g needs %g sub-steps of max_internal_step=%g (limit %g)", h, n_real,
                    in->r[VR_MAX_INTERNAL_STEP], MAX_SUBSTEPS);
    n = n_real < 1.0 ? 1 : (long)n_real;
    dt = h / (fmi2Real)n;
    cd = cos(in->r[VR_DELTA]);
    sd = sin(in->r[VR_DELTA]);
    memcpy(s, &in->r[VR_VX], sizeof s);
    for (k = 0; k < n; k++) {
        derivatives(in->r, cd, sd, s, k1);
        for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + 0.5 * dt * k1[i];
        derivatives(in->r, cd, sd, tmp, k2);
        for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + 0.5 * dt * k2[i];
        derivatives(in->r, cd, sd, tmp, k3);
        for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + dt * k3[i];
        derivatives(in->r, cd, sd, tmp, k4);
        for (i = 0; i < N_STATES; i++) s[i] = s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        if (!state_ok(in, s, t + (fmi2Real)(k + 1) * dt)) {
            fail(in, "fmi2DoStep failed in sub-step %ld of %ld (t=%g, h=%g, delta=%g, a=%g); state not advanced",
                 k + 1, n, t, h, in->r[VR_DELTA], in->r[VR_A]);
            in->mode = MODE_ERROR;
            return fmi2Error;
        }
    }
    memcpy(&in->r[VR_VX], s, sizeof s);
    in->time = t + h;
    return fmi2OK;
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
