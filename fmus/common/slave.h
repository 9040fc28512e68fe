/* slave.h: the FMI-version-independent half of our FMUs (slave.c), used by the front ends fmi2_slave.c and
 * fmi3_slave.c. Each function takes the name of the standard function it serves (`fn`, for messages), checks
 * that the call is allowed in the instance's mode, logs why it fails and returns fmi2OK or fmi2Error (FMI 3.0
 * has the same status values). See model.h for the model side and the value references.
 */
#ifndef SLAVE_H
#define SLAVE_H

#include <stdarg.h>

#include "model.h"

#define ANY_MODE                                                                                              \
    (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP | MODE_EVENT | MODE_CONTINUOUS | MODE_TERMINATED |       \
     MODE_ERROR)
#define BEFORE_RUN (MODE_INSTANTIATED | MODE_INITIALIZATION)
#define SETTABLE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP | MODE_EVENT | MODE_CONTINUOUS)
#define RUNNING (MODE_STEP | MODE_EVENT | MODE_CONTINUOUS)

/* Format a message and hand it to the instance's front-end logger. */
MODEL_INTERNAL void log_message(const Instance *in, fmi2Status status, const char *category, const char *fmt,
                                va_list ap) MODEL_PRINTF(4, 0);
/* A debug message of category logEvents (only when enabled). */
MODEL_INTERNAL void log_event(Instance *in, const char *fmt, ...) MODEL_PRINTF(2, 3);
/* The call `fn` is allowed in the modes of `mask`; otherwise logs why and returns 0. */
MODEL_INTERNAL int allowed(Instance *in, const char *fn, unsigned mask);
/* first <= v < first + n */
MODEL_INTERNAL int in_range(fmi2ValueReference v, fmi2ValueReference first, fmi2ValueReference n);
MODEL_INTERNAL fmi2Status unsupported(Instance *in, const char *fn, const char *why);

/* A new instance at the start values (NULL when out of memory); the front end then sets its logger. */
MODEL_INTERNAL Instance *slave_instance_new(const char *name, Kind kind, fmi2Boolean log_events,
                                      void *(*alloc)(size_t, size_t), void (*release)(void *));
MODEL_INTERNAL void slave_instance_free(Instance *in);
MODEL_INTERNAL fmi2Status slave_instance_reset(Instance *in, const char *fn);
MODEL_INTERNAL fmi2Status slave_set_debug_logging(Instance *in, const char *fn, fmi2Boolean on, size_t n,
                                            const char *const categories[]);

MODEL_INTERNAL fmi2Status slave_set_start_time(Instance *in, const char *fn, fmi2Real start);
MODEL_INTERNAL fmi2Status slave_enter_initialization(Instance *in, const char *fn);
MODEL_INTERNAL fmi2Status slave_exit_initialization(Instance *in, const char *fn);
MODEL_INTERNAL fmi2Status slave_terminate(Instance *in, const char *fn);

MODEL_INTERNAL fmi2Status slave_get_reals(Instance *in, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                                    fmi2Real value[]);
MODEL_INTERNAL fmi2Status slave_set_reals(Instance *in, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                                    const fmi2Real value[]);
/* For the types the models do not have: fine for no value references, an error naming the first otherwise. */
MODEL_INTERNAL fmi2Status slave_no_variables(Instance *in, const char *fn, const char *type,
                                       const fmi2ValueReference vr[], size_t nvr);

MODEL_INTERNAL fmi2Status slave_do_step(Instance *in, const char *fn, fmi2Real t, fmi2Real h);

/* FMU states: a copy of the instance's mode, time and variables (same build and platform only). */
MODEL_INTERNAL fmi2Status slave_get_state(Instance *in, const char *fn, void **state);
MODEL_INTERNAL fmi2Status slave_set_state(Instance *in, const char *fn, const void *state);
MODEL_INTERNAL fmi2Status slave_free_state(Instance *in, const char *fn, void **state);
MODEL_INTERNAL size_t slave_state_size(void);
MODEL_INTERNAL fmi2Status slave_serialize_state(Instance *in, const char *fn, const void *state, unsigned char buffer[],
                                          size_t size);
MODEL_INTERNAL fmi2Status slave_deserialize_state(Instance *in, const char *fn, const unsigned char buffer[], size_t size,
                                            void **state);

/* Model exchange (our models have no events: no event indicators, no time events, no discrete states). */
MODEL_INTERNAL fmi2Status slave_enter_event_mode(Instance *in, const char *fn);
MODEL_INTERNAL fmi2Status slave_update_discrete_states(Instance *in, const char *fn);
MODEL_INTERNAL fmi2Status slave_enter_continuous_time_mode(Instance *in, const char *fn);
MODEL_INTERNAL fmi2Status slave_completed_integrator_step(Instance *in, const char *fn);
MODEL_INTERNAL fmi2Status slave_set_time(Instance *in, const char *fn, fmi2Real t);
MODEL_INTERNAL fmi2Status slave_set_continuous_states(Instance *in, const char *fn, const fmi2Real x[], size_t nx);
MODEL_INTERNAL fmi2Status slave_get_continuous_states(Instance *in, const char *fn, fmi2Real x[], size_t nx);
MODEL_INTERNAL fmi2Status slave_get_derivatives(Instance *in, const char *fn, fmi2Real dx[], size_t nx);
MODEL_INTERNAL fmi2Status slave_get_nominals(Instance *in, const char *fn, fmi2Real x[], size_t nx);
MODEL_INTERNAL fmi2Status slave_get_event_indicators(Instance *in, const char *fn, fmi2Real z[], size_t nz);

#endif
