/* model.h: what a hand-written model provides to the FMI front ends shared by our FMUs (Reference-FMUs style).
 *
 * One model, several front ends: a model file (e.g. barc/sources/barc.c) defines one `Model` named MODEL: its
 * variable table (names, start values, which value references are outputs and initial-state parameters) and
 * hooks for its checks, its co-simulation step and (for model exchange) its state derivatives. It reads and
 * writes its variables as `in->r[vr]`. slave.c implements everything that does not depend on the FMI version
 * (instances, the state machine, values, FMU states, the step, the model-exchange functions) and the front
 * ends map the standard's functions onto it: fmi2_slave.c (FMI 2.0) and fmi3_slave.c (FMI 3.0), each for
 * co-simulation and model exchange. The model is written in FMI 2.0's scalar types (fmi2Real is double,
 * fmi2ValueReference unsigned int, fmi2Status the status enum, whose values FMI 3.0 keeps), so a model file
 * compiles unchanged under either front end.
 *
 * Value references: 0 .. n_vars-1 are the model's Real variables. Outputs [first_output, first_output +
 * n_outputs) cannot be set. The first n_states outputs are the continuous state; their start parameters
 * [first_start, first_start + n_states) are fixed (set only before initialization ends) and setting one sets
 * its output too. Everything else is settable in any mode but error and terminated. With a `derivatives` hook
 * (model exchange), n_vars .. n_vars + n_states - 1 are the derivatives of the states (computed on read), and
 * n_vars + n_states is the time (FMI 3.0's independent variable).
 */
#ifndef MODEL_H
#define MODEL_H

#include <stddef.h>

#include "fmi2TypesPlatform.h"
#include "fmi2FunctionTypes.h"

/* The states of both interfaces (bit flags, so a call can be allowed in several). */
typedef enum {
    MODE_INSTANTIATED = 1, MODE_INITIALIZATION = 2, MODE_STEP = 4, MODE_EVENT = 8, MODE_CONTINUOUS = 16,
    MODE_TERMINATED = 32, MODE_ERROR = 64
} Mode;

typedef enum { KIND_CO_SIMULATION, KIND_MODEL_EXCHANGE } Kind;

struct Instance;

/* A front end's logger: forwards one message to the host's callback. */
typedef void (*HostLogger)(const struct Instance *in, fmi2Status status, const char *category, const char *message);

typedef struct Instance {
    HostLogger log;     /* set by the front end */
    void *host_env;     /* the host's componentEnvironment / instanceEnvironment */
    void (*host_fn)(void); /* the host's logger (the front end casts it back to its own type) */
    void *(*alloc)(size_t, size_t); /* the host's allocateMemory (FMI 2.0) or calloc (FMI 3.0) */
    void (*release)(void *);
    char *name;
    fmi2Boolean log_events; /* debug category logEvents; errors are always logged */
    Kind kind;
    Mode mode;
    fmi2Real time;
    fmi2Real *r; /* the MODEL.n_vars variables by value reference (allocated with the instance) */
} Instance;

typedef struct {
    const char *identifier; /* the model's name, in messages */
    const char *guid;       /* must equal the guid (FMI 2.0) / instantiationToken (FMI 3.0) of the description */
    unsigned state_magic;   /* tags this model's FMU states (set and deserialize refuse others) */
    size_t n_vars;
    const char *const *names; /* [n_vars], by value reference */
    const fmi2Real *start;    /* [n_vars] start values; the state outputs start at their start parameters */
    fmi2ValueReference first_output, n_outputs, first_start, n_states;
    /* The parameters and the initial state can be run with; otherwise logs why (fail) and returns 0. */
    int (*initial_ok)(Instance *in);
    /* Co-simulation: advance the state from t to t + h (t, h finite, h >= 0): fmi2OK, or fmi2Error after
     * logging why (the state untouched; set in->mode = MODE_ERROR if the instance cannot go on). The caller
     * sets in->time. */
    fmi2Status (*do_step)(Instance *in, fmi2Real t, fmi2Real h);
    /* Optional, for model exchange: the time derivatives of the n_states state outputs at the values in in->r
     * (inputs, parameters, state); returns 0 after logging why the state or inputs cannot be evaluated. */
    int (*derivatives)(Instance *in, fmi2Real dx[]);
    /* Optional: overwrite the values of outputs computed on read (value[i] holds in->r[vr[i]]). */
    void (*computed)(const Instance *in, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]);
} Model;

#if defined(__GNUC__)
#define MODEL_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define MODEL_PRINTF(f, a)
#endif
#if defined(__GNUC__) && !defined(_WIN32)
#define MODEL_INTERNAL __attribute__((visibility("hidden"))) /* never exported, even without -fvisibility */
#else
#define MODEL_INTERNAL
#endif

extern MODEL_INTERNAL const Model MODEL; /* defined by the model */

/* Log an error (category logStatusError, always logged) and return fmi2Error; the mode is kept. */
MODEL_INTERNAL fmi2Status fail(Instance *in, const char *fmt, ...) MODEL_PRINTF(2, 3);

#endif
