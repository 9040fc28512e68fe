/* BARC_HiFi: a higher-fidelity BARC 1/10 race car, hand-written FMI 2.0 co-simulation FMU.
 *
 * The BARC dynamic bicycle model (SPEC.md section 1) plus
 *   - a first-order steering servo with a rate limit (tau_steer, steer_rate_max),
 *   - a first-order motor lag on the acceleration command (tau_motor),
 *   - longitudinal load transfer (h_cg): the normal loads follow the longitudinal acceleration and the tyre
 *     peak force scales with the normal load (tyre_d at the static load),
 *   - a combined-slip limit (friction ellipse): traction is limited to the peak force and the lateral force
 *     is scaled by sqrt(1 - (Fx/D)^2).
 * The equations are in ../README.md. The commands are held over a communication step, so the actuator
 * positions have a closed form over the step (a ramp at the rate limit, then an exponential), evaluated
 * exactly at the stage times of the RK4 integrator of the vehicle states. RK4 takes n = max(1, ceil(h /
 * max_internal_step - 1e-9)) equal sub-steps, except where an actuator moves faster than a sub-step resolves:
 * a sub-step then ends on the ramp's end and the exponential is followed with sub-steps that start at its
 * time constant and double. A lag of 0 means none, and a tiny lag is neither stiff nor under-resolved, so
 * with tau -> 0 the plant converges to BARC's instantaneous actuators.
 *
 * Safe region: every sub-step must keep the state finite, v_long >= v_long_min (the slip angles divide by
 * v_long) and both normal loads > 0 (no wheel lift). Otherwise fmi2DoStep logs the reason, returns fmi2Error
 * and leaves the state where it was; the instance is then in the error state (getters, fmi2Reset,
 * fmi2SetFMUstate, fmi2Terminate still work). All data lives in the instance.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_GUID "{47eef3eb-2668-411d-b333-e3d885a62a3f}"

/* Value references = indices into Instance.r (the order of modelDescription.xml). */
enum {
    VR_STEERING_CMD, VR_ACCEL_CMD,                                              /* inputs */
    VR_V_LONG, VR_V_LAT, VR_YAW_RATE, VR_POS_X, VR_POS_Y, VR_HEADING,           /* outputs = the state */
    VR_STEERING_ACTUAL, VR_ACCEL_ACTUAL,
    VR_LOAD_FRONT, VR_LOAD_REAR,                                                /* outputs computed on read */
    VR_MASS, VR_YAW_INERTIA, VR_L_FRONT, VR_L_REAR, VR_TYRE_B, VR_TYRE_C, VR_TYRE_D, /* tunable parameters */
    VR_ROLLING_RESISTANCE, VR_GRAVITY, VR_H_CG, VR_TAU_STEER, VR_STEER_RATE_MAX, VR_TAU_MOTOR,
    VR_DRIVE_SPLIT, VR_COMBINED_SLIP, VR_MAX_INTERNAL_STEP, VR_V_LONG_MIN,
    VR_V_LONG_0, VR_V_LAT_0, VR_YAW_RATE_0, VR_POS_X_0, VR_POS_Y_0, VR_HEADING_0, /* fixed: initial state */
    VR_STEERING_ACTUAL_0, VR_ACCEL_ACTUAL_0,
    N_VARS
};
#define N_STATES 8  /* v_long .. accel_actual */
#define N_VEHICLE 6 /* v_long .. heading: integrated by RK4; the actuators have a closed form */
#define MAX_SUBSTEPS 10000000.0 /* refuse steps that would take minutes (h / max_internal_step too large) */
#define MIN_SUBSTEP_FRACTION 1e-9 /* shortest sub-step (fast actuator transients), relative to the nominal */

static const char *const NAMES[N_VARS] = {
    "steering_cmd", "accel_cmd", "v_long", "v_lat", "yaw_rate", "pos_x", "pos_y", "heading", "steering_actual",
    "accel_actual", "load_front", "load_rear", "mass", "yaw_inertia", "l_front", "l_rear", "tyre_b", "tyre_c",
    "tyre_d", "rolling_resistance", "gravity", "h_cg", "tau_steer", "steer_rate_max", "tau_motor", "drive_split",
    "combined_slip", "max_internal_step", "v_long_min", "v_long_0", "v_lat_0", "yaw_rate_0", "pos_x_0",
    "pos_y_0", "heading_0", "steering_actual_0", "accel_actual_0"};

/* Start values; the state outputs start at the initial state (the loads are computed when read). */
static const fmi2Real START[N_VARS] = {
    0.0, 0.0,                                    /* inputs */
    1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,      /* state */
    0.0, 0.0,                                    /* loads (unused) */
    1.98, 0.03, 0.125, 0.125, 6.0, 1.6, 7.76,    /* vehicle and tyre */
    0.1, 9.81, 0.05, 0.05, 3.0, 0.1, 0.5, 1.0,   /* rolling resistance .. combined_slip */
    1e-3, 0.05,                                  /* integrator, safe region */
    1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};     /* initial state */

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

#define STATE_MAGIC 0x48694669u /* "HiFi": guards fmi2SetFMUstate / fmi2DeSerializeFMUstate */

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
    log_to(cb, name ? name : "BARC_HiFi", fmi2Error, "logStatusError", fmt, ap);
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

/* An actuator over one communication step: x' = clip((u - x)/tau, -rate, rate) from x(0) = x0 with the
 * command u held. Closed form: a ramp at the rate limit until |u - x| = rate*tau (time t_ramp), then
 * x = u -/+ rate*tau exp(-(t - t_ramp)/tau). tau = 0: no lag (only the ramp); rate = HUGE_VAL: no rate limit. */
typedef struct {
    fmi2Real x0, u, tau, rate, t_ramp;
} Actuator;

static Actuator actuator(fmi2Real x0, fmi2Real u, fmi2Real tau, fmi2Real rate) {
    const fmi2Real e = fabs(u - x0), band = rate * tau; /* band is NaN for rate = inf, tau = 0: no ramp */
    Actuator a;
    a.x0 = x0, a.u = u, a.tau = tau, a.rate = rate;
    a.t_ramp = e > band ? (e - band) / rate : 0.0;
    return a;
}

/* Position at time t >= 0 into the step. */
static fmi2Real actuator_at(const Actuator *a, fmi2Real t) {
    const fmi2Real e0 = a->u - a->x0;
    fmi2Real e = fabs(e0);
    if (a->t_ramp > 0.0) {
        if (t <= a->t_ramp) return a->x0 + copysign(a->rate * t, e0);
        e = a->rate * a->tau;
    }
    if (a->tau <= 0.0) return a->u;
    return a->u - copysign(e * exp(-(t - a->t_ramp) / a->tau), e0);
}

/* The longest sub-step from t (at most dt) that resolves the actuator's motion for RK4: it lands on the end
 * of the ramp (a kink), then starts at tau and doubles (a transient faster than a sub-step is followed). */
static fmi2Real actuator_substep(const Actuator *a, fmi2Real t, fmi2Real dt) {
    if (a->u == a->x0) return dt;
    if (t < a->t_ramp) return fmin(dt, a->t_ramp - t);
    if (a->tau > 0.0) return fmin(dt, fmax(a->tau, t - a->t_ramp));
    return dt;
}

/* Normal loads [N] under the longitudinal specific force ax = accel - rolling_resistance*gravity. */
static void normal_loads(const fmi2Real *r, fmi2Real accel, fmi2Real *fz_front, fmi2Real *fz_rear) {
    const fmi2Real wheelbase = r[VR_L_FRONT] + r[VR_L_REAR];
    const fmi2Real ax = accel - r[VR_ROLLING_RESISTANCE] * r[VR_GRAVITY];
    *fz_front = r[VR_MASS] * (r[VR_GRAVITY] * r[VR_L_REAR] - ax * r[VR_H_CG]) / wheelbase;
    *fz_rear = r[VR_MASS] * (r[VR_GRAVITY] * r[VR_L_FRONT] + ax * r[VR_H_CG]) / wheelbase;
}

/* Drive force fx of one axle limited to its peak force |peak|, and the lateral peak left (friction ellipse). */
static fmi2Real lateral_peak(const fmi2Real *r, fmi2Real peak, fmi2Real *fx) {
    if (r[VR_COMBINED_SLIP] == 0.0) return peak;
    peak = fabs(peak);
    if (*fx > peak) *fx = peak;
    if (*fx < -peak) *fx = -peak;
    return sqrt(peak * peak - *fx * *fx);
}

/* Time derivative of the vehicle state s = [v_long, v_lat, yaw_rate, pos_x, pos_y, heading] at the actual
 * steering angle delta and acceleration accel. */
static void derivatives(const fmi2Real *r, fmi2Real delta, fmi2Real accel, const fmi2Real s[N_VEHICLE],
                        fmi2Real ds[N_VEHICLE]) {
    const fmi2Real vx = s[0], vy = s[1], om = s[2], psi = s[5];
    const fmi2Real m = r[VR_MASS], lf = r[VR_L_FRONT], lr = r[VR_L_REAR], wheelbase = lf + lr;
    const fmi2Real cd = cos(delta), sd = sin(delta), cp = cos(psi), sp = sin(psi);
    fmi2Real fzf, fzr, fxf = r[VR_DRIVE_SPLIT] * m * accel, fxr = (1.0 - r[VR_DRIVE_SPLIT]) * m * accel;
    fmi2Real dyf, dyr, alpha_f, alpha_r, fyf, fyr;
    normal_loads(r, accel, &fzf, &fzr);
    /* peak force per axle, tyre_d at the static load m g l_{r,f} / L */
    dyf = lateral_peak(r, r[VR_TYRE_D] * fzf * wheelbase / (m * r[VR_GRAVITY] * lr), &fxf);
    dyr = lateral_peak(r, r[VR_TYRE_D] * fzr * wheelbase / (m * r[VR_GRAVITY] * lf), &fxr);
    alpha_f = delta - atan((vy + lf * om) / vx);
    alpha_r = -atan((vy - lr * om) / vx);
    fyf = dyf * sin(r[VR_TYRE_C] * atan(r[VR_TYRE_B] * alpha_f));
    fyr = dyr * sin(r[VR_TYRE_C] * atan(r[VR_TYRE_B] * alpha_r));
    ds[0] = (fxf + fxr - fyf * sd) / m - r[VR_ROLLING_RESISTANCE] * r[VR_GRAVITY] + om * vy;
    ds[1] = (fyf * cd + fyr) / m - om * vx;
    ds[2] = (fyf * lf * cd - fyr * lr) / r[VR_YAW_INERTIA];
    ds[3] = vx * cp - vy * sp;
    ds[4] = vx * sp + vy * cp;
    ds[5] = om;
}

/* Parameters the equations can run with; returns 0 after logging the first bad one. */
static int parameters_ok(Instance *in) {
    const fmi2Real *r = in->r;
    int i;
    for (i = VR_MASS; i < N_VARS; i++)
        if (!isfinite(r[i])) {
            fail(in, "parameter %s=%g is not finite", NAMES[i], r[i]);
            return 0;
        }
    for (i = VR_MASS; i <= VR_V_LONG_MIN; i++) {
        const int positive = i == VR_MASS || i == VR_YAW_INERTIA || i == VR_L_FRONT || i == VR_L_REAR ||
                             i == VR_GRAVITY || i == VR_STEER_RATE_MAX || i == VR_MAX_INTERNAL_STEP ||
                             i == VR_V_LONG_MIN;
        const int non_negative = i == VR_H_CG || i == VR_TAU_STEER || i == VR_TAU_MOTOR;
        if ((positive && !(r[i] > 0.0)) || (non_negative && !(r[i] >= 0.0))) {
            fail(in, "parameter %s=%g must be %s", NAMES[i], r[i], positive ? "> 0" : ">= 0");
            return 0;
        }
    }
    if (!(r[VR_DRIVE_SPLIT] >= 0.0 && r[VR_DRIVE_SPLIT] <= 1.0)) {
        fail(in, "parameter drive_split=%g must be in [0, 1] (front share of the drive force)", r[VR_DRIVE_SPLIT]);
        return 0;
    }
    if (r[VR_COMBINED_SLIP] != 0.0 && r[VR_COMBINED_SLIP] != 1.0) {
        fail(in, "parameter combined_slip=%g must be 0 (off) or 1 (friction ellipse)", r[VR_COMBINED_SLIP]);
        return 0;
    }
    return 1;
}

/* The state s at time t is finite, v_long >= v_long_min and both normal loads > 0; else logs why, returns 0. */
static int state_ok(Instance *in, const fmi2Real s[N_STATES], fmi2Real t) {
    fmi2Real fzf, fzr;
    int i;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(s[i])) {
            fail(in, "non-finite state %s=%g at t=%.4f", NAMES[VR_V_LONG + i], s[i], t);
            return 0;
        }
    if (s[0] < in->r[VR_V_LONG_MIN]) {
        fail(in, "v_long=%.4g m/s below v_long_min=%g m/s at t=%.4f (the tyre model is singular at v_long=0)",
             s[0], in->r[VR_V_LONG_MIN], t);
        return 0;
    }
    normal_loads(in->r, s[VR_ACCEL_ACTUAL - VR_V_LONG], &fzf, &fzr);
    if (!(fzf > 0.0 && fzr > 0.0)) {
        fail(in, "wheel lift at t=%.4f: normal loads front %.4g N, rear %.4g N at accel_actual=%g m/s2 "
                 "(h_cg=%g m)", t, fzf, fzr, s[VR_ACCEL_ACTUAL - VR_V_LONG], in->r[VR_H_CG]);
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
        log_early(functions, instanceName, "fmi2Instantiate: BARC_HiFi is a co-simulation FMU (no model exchange)");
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
    if (!parameters_ok(in) || !state_ok(in, &in->r[VR_V_LONG], in->time)) {
        in->mode = MODE_ERROR;
        return fmi2Error;
    }
    in->mode = MODE_STEP;
    log_event(in, "initialized at t=%g: v_long=%g v_lat=%g yaw_rate=%g pos_x=%g pos_y=%g heading=%g "
                  "steering_actual=%g accel_actual=%g", in->time, in->r[VR_V_LONG], in->r[VR_V_LAT],
              in->r[VR_YAW_RATE], in->r[VR_POS_X], in->r[VR_POS_Y], in->r[VR_HEADING], in->r[VR_STEERING_ACTUAL],
              in->r[VR_ACCEL_ACTUAL]);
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
    fmi2Real fz[2];
    size_t i;
    GUARD("fmi2GetReal", ANY_MODE);
    for (i = 0; i < nvr; i++)
        if (vr[i] >= N_VARS) return fail(in, "fmi2GetReal: unknown value reference %u", vr[i]);
    normal_loads(in->r, in->r[VR_ACCEL_ACTUAL], &fz[0], &fz[1]);
    for (i = 0; i < nvr; i++)
        value[i] = (vr[i] == VR_LOAD_FRONT || vr[i] == VR_LOAD_REAR) ? fz[vr[i] - VR_LOAD_FRONT] : in->r[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t i;
    GUARD("fmi2SetReal", SETTABLE);
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (v >= N_VARS) return fail(in, "fmi2SetReal: unknown value reference %u", v);
        if (v >= VR_V_LONG && v <= VR_LOAD_REAR) return fail(in, "fmi2SetReal: %s is an output", NAMES[v]);
        if (v >= VR_V_LONG_0 && !(in->mode & BEFORE_STEP))
            return fail(in, "fmi2SetReal: %s can only be set before fmi2ExitInitializationMode", NAMES[v]);
    }
    for (i = 0; i < nvr; i++) {
        in->r[vr[i]] = value[i];
        if (vr[i] >= VR_V_LONG_0) in->r[VR_V_LONG + (vr[i] - VR_V_LONG_0)] = value[i]; /* outputs follow */
    }
    return fmi2OK;
}

#define NO_VARIABLES(fn, type)                                                                               \
    GUARD(fn, ANY_MODE);                                                                                      \
    (void)value;                                                                                              \
    return nvr == 0 ? fmi2OK : fail(in, fn ": BARC_HiFi has no " type " variables (value reference %u)", vr[0])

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
    if (s == NULL || s->magic != STATE_MAGIC) return fail(in, "fmi2SetFMUstate: not a BARC_HiFi FMU state");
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
        return fail(in, "fmi2SerializeFMUstate: not a BARC_HiFi FMU state");
    if (size < sizeof(State)) return fail(in, "fmi2SerializeFMUstate: buffer of %zu bytes is too small", size);
    memcpy(serializedState, FMUstate, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    State s;
    GUARD("fmi2DeSerializeFMUstate", ANY_MODE);
    if (size != sizeof(State))
        return fail(in, "fmi2DeSerializeFMUstate: %zu bytes is not a BARC_HiFi FMU state", size);
    memcpy(&s, serializedState, sizeof s);
    if (s.magic != STATE_MAGIC) return fail(in, "fmi2DeSerializeFMUstate: not a BARC_HiFi FMU state");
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

#define ME_ONLY "BARC_HiFi is a co-simulation FMU"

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
    fmi2Real s[N_STATES], k1[N_VEHICLE], k2[N_VEHICLE], k3[N_VEHICLE], k4[N_VEHICLE], tmp[N_VEHICLE];
    fmi2Real nominal, shortest, tau, dt, n_real, d_mid, a_mid, d_end, a_end;
    Actuator steer, motor;
    long k;
    int i;
    GUARD("fmi2DoStep", MODE_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!isfinite(t) || !isfinite(h) || h < 0.0)
        return fail(in, "fmi2DoStep: invalid communication point t=%g or step size h=%g", t, h);
    if (!isfinite(in->r[VR_STEERING_CMD]) || !isfinite(in->r[VR_ACCEL_CMD]))
        return fail(in, "non-finite input steering_cmd=%g, accel_cmd=%g at t=%.4f; state not advanced",
                    in->r[VR_STEERING_CMD], in->r[VR_ACCEL_CMD], t);
    if (!parameters_ok(in)) return fmi2Error;
    if (!state_ok(in, &in->r[VR_V_LONG], t)) return fmi2Error; /* a tunable parameter may have changed */
    n_real = ceil(h / in->r[VR_MAX_INTERNAL_STEP] - 1e-9);
    if (n_real > MAX_SUBSTEPS)
        return fail(in, "fmi2DoStep: h=%g needs %g sub-steps of max_internal_step=%g (limit %g)", h, n_real,
                    in->r[VR_MAX_INTERNAL_STEP], MAX_SUBSTEPS);
    nominal = h / (n_real < 1.0 ? 1.0 : n_real);
    shortest = MIN_SUBSTEP_FRACTION * nominal;
    memcpy(s, &in->r[VR_V_LONG], sizeof s);
    steer = actuator(s[VR_STEERING_ACTUAL - VR_V_LONG], in->r[VR_STEERING_CMD], in->r[VR_TAU_STEER],
                     in->r[VR_STEER_RATE_MAX]);
    motor = actuator(s[VR_ACCEL_ACTUAL - VR_V_LONG], in->r[VR_ACCEL_CMD], in->r[VR_TAU_MOTOR], HUGE_VAL);
    d_end = actuator_at(&steer, 0.0), a_end = actuator_at(&motor, 0.0);
    for (tau = 0.0, k = 1; tau < h; k++) {
        const fmi2Real d_start = d_end, a_start = a_end;
        dt = fmax(actuator_substep(&motor, tau, actuator_substep(&steer, tau, nominal)), shortest);
        if (h - (tau + dt) < shortest) dt = h - tau; /* the last sub-step ends exactly at h */
        d_mid = actuator_at(&steer, tau + 0.5 * dt), a_mid = actuator_at(&motor, tau + 0.5 * dt);
        d_end = actuator_at(&steer, tau + dt), a_end = actuator_at(&motor, tau + dt);
        derivatives(in->r, d_start, a_start, s, k1);
        for (i = 0; i < N_VEHICLE; i++) tmp[i] = s[i] + 0.5 * dt * k1[i];
        derivatives(in->r, d_mid, a_mid, tmp, k2);
        for (i = 0; i < N_VEHICLE; i++) tmp[i] = s[i] + 0.5 * dt * k2[i];
        derivatives(in->r, d_mid, a_mid, tmp, k3);
        for (i = 0; i < N_VEHICLE; i++) tmp[i] = s[i] + dt * k3[i];
        derivatives(in->r, d_end, a_end, tmp, k4);
        for (i = 0; i < N_VEHICLE; i++) s[i] = s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        s[VR_STEERING_ACTUAL - VR_V_LONG] = d_end;
        s[VR_ACCEL_ACTUAL - VR_V_LONG] = a_end;
        tau = dt == h - tau ? h : tau + dt;
        if (!state_ok(in, s, t + tau)) {
            fail(in, "fmi2DoStep failed in sub-step %ld (t=%g, h=%g, steering_cmd=%g, accel_cmd=%g); "
                     "state not advanced", k, t, h, steer.u, motor.u);
            in->mode = MODE_ERROR;
            return fmi2Error;
        }
    }
    memcpy(&in->r[VR_V_LONG], s, sizeof s);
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
