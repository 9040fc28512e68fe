/* slave.c: the FMI-version-independent functions of a model described by MODEL (see model.h and slave.h).
 *
 * A call in the wrong mode, an unknown value reference or setting an output fails with a message and has no
 * effect. After a failed step the instance is in the error state: getters, FMU state get/set, reset,
 * terminate and free still work. All data lives in the instance (any number of instances per process);
 * messages reach the front end's logger already formatted, so a '%' in one never reaches a host's formatter.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "slave.h"

/* An FMU state: a fixed-size record (same build and platform only), followed by the MODEL.n_vars values. */
typedef struct {
    unsigned magic;
    Mode mode;
    fmi2Real time;
    fmi2Real r[];
} State;

#define STATE_SIZE (sizeof(State) + MODEL.n_vars * sizeof(fmi2Real))
#define N_DERIVATIVES (MODEL.derivatives != NULL ? MODEL.n_states : 0)
#define VR_TIME ((fmi2ValueReference)(MODEL.n_vars + MODEL.n_states))

/* ---------------------------------------------------------------- logging and modes */

void log_message(const Instance *in, fmi2Status status, const char *category, const char *fmt, va_list ap) {
    char message[512];
    if (in == NULL || in->log == NULL) return;
    vsnprintf(message, sizeof message, fmt, ap);
    in->log(in, status, category, message);
}

fmi2Status fail(Instance *in, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_message(in, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
    return fmi2Error;
}

void log_event(Instance *in, const char *fmt, ...) {
    va_list ap;
    if (!in->log_events) return;
    va_start(ap, fmt);
    log_message(in, fmi2OK, "logEvents", fmt, ap);
    va_end(ap);
}

static const char *mode_name(Mode mode) {
    switch (mode) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "initialization mode";
    case MODE_STEP: return "step mode";
    case MODE_EVENT: return "event mode";
    case MODE_CONTINUOUS: return "continuous-time mode";
    case MODE_TERMINATED: return "terminated";
    default: return "error";
    }
}

int allowed(Instance *in, const char *fn, unsigned mask) {
    const unsigned other = in->kind == KIND_CO_SIMULATION ? (MODE_EVENT | MODE_CONTINUOUS) : MODE_STEP;
    if (in->mode & mask) return 1;
    if ((mask & RUNNING) != 0 && (mask & RUNNING & ~other) == 0) /* a function of the other interface */
        fail(in, "%s is not allowed: this is a %s instance", fn,
             in->kind == KIND_CO_SIMULATION ? "co-simulation" : "model-exchange");
    else
        fail(in, "%s is not allowed in %s", fn, mode_name(in->mode));
    return 0;
}

int in_range(fmi2ValueReference v, fmi2ValueReference first, fmi2ValueReference n) {
    return v >= first && v - first < n;
}

fmi2Status unsupported(Instance *in, const char *fn, const char *why) {
    return fail(in, "%s is not supported: %s", fn, why);
}

/* ---------------------------------------------------------------- instances */

static void set_start_values(Instance *in) {
    in->mode = MODE_INSTANTIATED;
    in->time = 0.0;
    memcpy(in->r, MODEL.start, MODEL.n_vars * sizeof(fmi2Real));
}

Instance *slave_instance_new(const char *name, Kind kind, fmi2Boolean log_events, void *(*alloc)(size_t, size_t),
                             void (*release)(void *)) {
    Instance *in = (Instance *)alloc(1, sizeof(Instance));
    if (in == NULL) return NULL;
    in->name = (char *)alloc(strlen(name) + 1, 1);
    in->r = (fmi2Real *)alloc(MODEL.n_vars, sizeof(fmi2Real));
    if (in->name == NULL || in->r == NULL) {
        release(in->name);
        release(in->r);
        release(in);
        return NULL;
    }
    strcpy(in->name, name);
    in->alloc = alloc;
    in->release = release;
    in->log_events = log_events;
    in->kind = kind;
    set_start_values(in);
    return in;
}

void slave_instance_free(Instance *in) {
    if (in == NULL) return;
    in->release(in->r);
    in->release(in->name);
    in->release(in);
}

fmi2Status slave_instance_reset(Instance *in, const char *fn) {
    if (!allowed(in, fn, ANY_MODE)) return fmi2Error;
    set_start_values(in);
    log_event(in, "reset to the start values");
    return fmi2OK;
}

fmi2Status slave_set_debug_logging(Instance *in, const char *fn, fmi2Boolean on, size_t n,
                                   const char *const categories[]) {
    size_t i;
    if (!allowed(in, fn, ANY_MODE)) return fmi2Error;
    for (i = 0; i < n; i++)
        if (categories[i] == NULL ||
            (strcmp(categories[i], "logEvents") != 0 && strcmp(categories[i], "logStatusError") != 0))
            return fail(in, "%s: unknown log category %s (known: logEvents, logStatusError)", fn,
                        categories[i] ? categories[i] : "NULL");
    for (i = 0; i < n; i++)
        if (strcmp(categories[i], "logEvents") == 0) in->log_events = on;
    if (n == 0) in->log_events = on;
    return fmi2OK;
}

/* ---------------------------------------------------------------- initialization */

fmi2Status slave_set_start_time(Instance *in, const char *fn, fmi2Real start) {
    if (!allowed(in, fn, BEFORE_RUN)) return fmi2Error;
    if (!isfinite(start)) return fail(in, "%s: startTime=%g is not finite", fn, start);
    in->time = start;
    return fmi2OK;
}

fmi2Status slave_enter_initialization(Instance *in, const char *fn) {
    if (!allowed(in, fn, MODE_INSTANTIATED)) return fmi2Error;
    in->mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status slave_exit_initialization(Instance *in, const char *fn) {
    char state[400];
    size_t i, used = 0;
    if (!allowed(in, fn, MODE_INITIALIZATION)) return fmi2Error;
    if (!MODEL.initial_ok(in)) {
        in->mode = MODE_ERROR;
        return fmi2Error;
    }
    in->mode = in->kind == KIND_CO_SIMULATION ? MODE_STEP : MODE_EVENT;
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

fmi2Status slave_terminate(Instance *in, const char *fn) {
    if (!allowed(in, fn, RUNNING | MODE_ERROR)) return fmi2Error;
    in->mode = MODE_TERMINATED;
    return fmi2OK;
}

/* ---------------------------------------------------------------- values */

/* A value reference get_reals can read: a variable, a state derivative (model exchange) or the time. */
static int readable(fmi2ValueReference v) { return v < MODEL.n_vars + N_DERIVATIVES || v == VR_TIME; }

fmi2Status slave_get_reals(Instance *in, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                           fmi2Real value[]) {
    fmi2Real dx[64];
    int have_dx = 0;
    size_t i;
    if (!allowed(in, fn, ANY_MODE)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (!readable(vr[i])) return fail(in, "%s: unknown value reference %u", fn, vr[i]);
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (v < MODEL.n_vars) {
            value[i] = in->r[v];
        } else if (v == VR_TIME) {
            value[i] = in->time;
        } else {
            if (!have_dx) {
                if (MODEL.n_states > sizeof dx / sizeof dx[0]) return fail(in, "%s: too many states", fn);
                if (!MODEL.derivatives(in, dx)) return fmi2Error;
                have_dx = 1;
            }
            value[i] = dx[v - MODEL.n_vars];
        }
    }
    if (MODEL.computed != NULL) MODEL.computed(in, vr, nvr, value);
    return fmi2OK;
}

fmi2Status slave_set_reals(Instance *in, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                           const fmi2Real value[]) {
    size_t i;
    if (!allowed(in, fn, SETTABLE)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (v >= MODEL.n_vars) {
            if (readable(v)) return fail(in, "%s: value reference %u is computed, it cannot be set", fn, v);
            return fail(in, "%s: unknown value reference %u", fn, v);
        }
        if (in_range(v, MODEL.first_output, MODEL.n_outputs)) return fail(in, "%s: %s is an output", fn, MODEL.names[v]);
        if (in_range(v, MODEL.first_start, MODEL.n_states) && !(in->mode & BEFORE_RUN))
            return fail(in, "%s: %s can only be set before initialization ends", fn, MODEL.names[v]);
    }
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        in->r[v] = value[i];
        if (in_range(v, MODEL.first_start, MODEL.n_states)) /* the state outputs follow their start values */
            in->r[MODEL.first_output + (v - MODEL.first_start)] = value[i];
    }
    return fmi2OK;
}

fmi2Status slave_no_variables(Instance *in, const char *fn, const char *type, const fmi2ValueReference vr[],
                              size_t nvr) {
    if (!allowed(in, fn, ANY_MODE)) return fmi2Error;
    return nvr == 0 ? fmi2OK : fail(in, "%s: %s has no %s variables (value reference %u)", fn, MODEL.identifier,
                                    type, vr[0]);
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status slave_do_step(Instance *in, const char *fn, fmi2Real t, fmi2Real h) {
    fmi2Status status;
    if (!allowed(in, fn, MODE_STEP)) return fmi2Error;
    if (!isfinite(t) || !isfinite(h) || h < 0.0)
        return fail(in, "%s: invalid communication point t=%g or step size h=%g", fn, t, h);
    status = MODEL.do_step(in, t, h);
    if (status == fmi2OK) in->time = t + h;
    return status;
}

/* ---------------------------------------------------------------- FMU states */

fmi2Status slave_get_state(Instance *in, const char *fn, void **state) {
    State *s;
    if (!allowed(in, fn, ANY_MODE)) return fmi2Error;
    if (state == NULL) return fail(in, "%s: no place for the state (NULL)", fn);
    s = (State *)*state;
    if (s == NULL) {
        s = (State *)in->alloc(1, STATE_SIZE);
        if (s == NULL) return fail(in, "%s: out of memory", fn);
    } else if (s->magic != MODEL.state_magic) {
        return fail(in, "%s: not a %s FMU state", fn, MODEL.identifier);
    }
    s->magic = MODEL.state_magic;
    s->mode = in->mode;
    s->time = in->time;
    memcpy(s->r, in->r, MODEL.n_vars * sizeof(fmi2Real));
    *state = s;
    return fmi2OK;
}

fmi2Status slave_set_state(Instance *in, const char *fn, const void *state) {
    const State *s = (const State *)state;
    if (!allowed(in, fn, ANY_MODE)) return fmi2Error;
    if (s == NULL || s->magic != MODEL.state_magic) return fail(in, "%s: not a %s FMU state", fn, MODEL.identifier);
    in->mode = s->mode;
    in->time = s->time;
    memcpy(in->r, s->r, MODEL.n_vars * sizeof(fmi2Real));
    return fmi2OK;
}

fmi2Status slave_free_state(Instance *in, const char *fn, void **state) {
    if (!allowed(in, fn, ANY_MODE)) return fmi2Error;
    if (state == NULL || *state == NULL) return fmi2OK;
    in->release(*state);
    *state = NULL;
    return fmi2OK;
}

size_t slave_state_size(void) { return STATE_SIZE; }

fmi2Status slave_serialize_state(Instance *in, const char *fn, const void *state, unsigned char buffer[],
                                 size_t size) {
    if (!allowed(in, fn, ANY_MODE)) return fmi2Error;
    if (state == NULL || ((const State *)state)->magic != MODEL.state_magic)
        return fail(in, "%s: not a %s FMU state", fn, MODEL.identifier);
    if (size < STATE_SIZE) return fail(in, "%s: buffer of %zu bytes is too small", fn, size);
    memcpy(buffer, state, STATE_SIZE);
    return fmi2OK;
}

fmi2Status slave_deserialize_state(Instance *in, const char *fn, const unsigned char buffer[], size_t size,
                                   void **state) {
    State head;
    if (!allowed(in, fn, ANY_MODE)) return fmi2Error;
    if (size != STATE_SIZE) return fail(in, "%s: %zu bytes is not a %s FMU state", fn, size, MODEL.identifier);
    memcpy(&head, buffer, sizeof head);
    if (head.magic != MODEL.state_magic) return fail(in, "%s: not a %s FMU state", fn, MODEL.identifier);
    if (*state == NULL) {
        *state = in->alloc(1, STATE_SIZE);
        if (*state == NULL) return fail(in, "%s: out of memory", fn);
    }
    memcpy(*state, buffer, STATE_SIZE);
    return fmi2OK;
}

/* ---------------------------------------------------------------- model exchange */

/* The model-exchange functions are for model-exchange instances only. */
static int exchanging(Instance *in, const char *fn) {
    if (in->kind == KIND_MODEL_EXCHANGE) return 1;
    fail(in, "%s is not allowed: this is a co-simulation instance", fn);
    return 0;
}

fmi2Status slave_enter_event_mode(Instance *in, const char *fn) {
    if (!exchanging(in, fn) || !allowed(in, fn, MODE_EVENT | MODE_CONTINUOUS)) return fmi2Error;
    in->mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status slave_update_discrete_states(Instance *in, const char *fn) {
    return exchanging(in, fn) && allowed(in, fn, MODE_EVENT) ? fmi2OK : fmi2Error; /* no discrete states */
}

fmi2Status slave_enter_continuous_time_mode(Instance *in, const char *fn) {
    if (!exchanging(in, fn) || !allowed(in, fn, MODE_EVENT)) return fmi2Error;
    in->mode = MODE_CONTINUOUS;
    return fmi2OK;
}

fmi2Status slave_completed_integrator_step(Instance *in, const char *fn) {
    return exchanging(in, fn) && allowed(in, fn, MODE_CONTINUOUS) ? fmi2OK : fmi2Error; /* no step events */
}

fmi2Status slave_set_time(Instance *in, const char *fn, fmi2Real t) {
    if (!exchanging(in, fn) || !allowed(in, fn, MODE_EVENT | MODE_CONTINUOUS)) return fmi2Error;
    if (!isfinite(t)) return fail(in, "%s: time=%g is not finite", fn, t);
    in->time = t;
    return fmi2OK;
}

static int states_match(Instance *in, const char *fn, size_t nx) {
    if (nx == MODEL.n_states) return 1;
    fail(in, "%s: %s has %u continuous states, not %zu", fn, MODEL.identifier, (unsigned)MODEL.n_states, nx);
    return 0;
}

fmi2Status slave_set_continuous_states(Instance *in, const char *fn, const fmi2Real x[], size_t nx) {
    if (!exchanging(in, fn) || !allowed(in, fn, MODE_EVENT | MODE_CONTINUOUS) || !states_match(in, fn, nx)) return fmi2Error;
    memcpy(&in->r[MODEL.first_output], x, nx * sizeof(fmi2Real));
    return fmi2OK;
}

fmi2Status slave_get_continuous_states(Instance *in, const char *fn, fmi2Real x[], size_t nx) {
    if (!exchanging(in, fn) || !allowed(in, fn, ANY_MODE) || !states_match(in, fn, nx)) return fmi2Error;
    memcpy(x, &in->r[MODEL.first_output], nx * sizeof(fmi2Real));
    return fmi2OK;
}

fmi2Status slave_get_derivatives(Instance *in, const char *fn, fmi2Real dx[], size_t nx) {
    if (!exchanging(in, fn) || !allowed(in, fn, ANY_MODE & ~MODE_INSTANTIATED) || !states_match(in, fn, nx)) return fmi2Error;
    return MODEL.derivatives(in, dx) ? fmi2OK : fmi2Error;
}

fmi2Status slave_get_nominals(Instance *in, const char *fn, fmi2Real x[], size_t nx) {
    size_t i;
    if (!exchanging(in, fn) || !allowed(in, fn, ANY_MODE) || !states_match(in, fn, nx)) return fmi2Error;
    for (i = 0; i < nx; i++) x[i] = 1.0;
    return fmi2OK;
}

fmi2Status slave_get_event_indicators(Instance *in, const char *fn, fmi2Real z[], size_t nz) {
    (void)z;
    if (!exchanging(in, fn) || !allowed(in, fn, ANY_MODE)) return fmi2Error;
    return nz == 0 ? fmi2OK : fail(in, "%s: %s has no event indicators, not %zu", fn, MODEL.identifier, nz);
}
