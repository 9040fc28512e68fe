/* fmi2_slave: the FMI 2.0 co-simulation plumbing shared by the hand-written FMUs (Reference-FMUs style).
 *
 * fmi2_slave.c implements all 44 FMI 2.0 functions once: instantiation and logging, the GUID check, the
 * co-simulation state machine, fmi2GetReal/fmi2SetReal over a table of Real variables, FMU state
 * get/set/free/serialize, reset, and the unsupported functions (model exchange, derivatives, asynchronous
 * steps), which fail with a message. A model provides one `Model` named MODEL: its variable table (names, start
 * values, which value references are outputs and initial-state parameters) and hooks for its checks, its step
 * and any outputs computed on read. The model reads and writes its variables as `in->r[vr]`.
 *
 * Variables: value references 0 .. n_vars-1, all Real. Outputs [first_output, first_output + n_outputs) cannot
 * be set. The first n_states outputs are the state; their start parameters [first_start, first_start +
 * n_states) are fixed (set only before fmi2ExitInitializationMode) and setting one sets its output too.
 * Everything else is settable in any mode but error and terminated.
 */
#ifndef FMI2_SLAVE_H
#define FMI2_SLAVE_H

#include <stddef.h>

#include "fmi2Functions.h"

/* The co-simulation states (bit flags, so a call can be allowed in several). */
typedef enum { MODE_INSTANTIATED = 1, MODE_INITIALIZATION = 2, MODE_STEP = 4, MODE_TERMINATED = 8, MODE_ERROR = 16 } Mode;

typedef struct {
    fmi2CallbackFunctions cb; /* a copy: the host's struct need not outlive fmi2Instantiate */
    char *name;
    fmi2Boolean log_events; /* debug category logEvents; errors are always logged */
    Mode mode;
    fmi2Real time;
    fmi2Real *r; /* the MODEL.n_vars variables by value reference (allocated with the instance) */
} Instance;

typedef struct {
    const char *identifier; /* the model identifier, in messages */
    const char *guid;       /* must equal modelDescription.xml's guid */
    unsigned state_magic;   /* tags this model's FMU states (fmi2SetFMUstate, fmi2DeSerializeFMUstate) */
    size_t n_vars;
    const char *const *names; /* [n_vars], by value reference */
    const fmi2Real *start;    /* [n_vars] start values; the state outputs start at their start parameters */
    fmi2ValueReference first_output, n_outputs, first_start, n_states;
    /* The parameters and the initial state can be run with; otherwise logs why (fail) and returns 0. */
    int (*initial_ok)(Instance *in);
    /* Advance the state from t to t + h (t, h finite, h >= 0): fmi2OK, or fmi2Error after logging why (the
     * state untouched; set in->mode = MODE_ERROR if the instance cannot go on). The caller sets in->time. */
    fmi2Status (*do_step)(Instance *in, fmi2Real t, fmi2Real h);
    /* Optional: overwrite the values of outputs computed on read (value[i] holds in->r[vr[i]]). */
    void (*computed)(const Instance *in, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]);
} Model;

#if defined(__GNUC__)
#define FMI2_SLAVE_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define FMI2_SLAVE_PRINTF(f, a)
#endif
#if defined(__GNUC__) && !defined(_WIN32)
#define FMI2_SLAVE_INTERNAL __attribute__((visibility("hidden"))) /* never exported, even without -fvisibility */
#else
#define FMI2_SLAVE_INTERNAL
#endif

extern FMI2_SLAVE_INTERNAL const Model MODEL; /* defined by the model */

/* Log an error (category logStatusError, always logged) and return fmi2Error; the mode is kept. */
FMI2_SLAVE_INTERNAL fmi2Status fail(Instance *in, const char *fmt, ...) FMI2_SLAVE_PRINTF(2, 3);

#endif
