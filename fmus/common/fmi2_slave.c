/* fmi2_slave.c: the FMI 2.0 front end (co-simulation and model exchange) of a model described by MODEL.
 *
 * All 44 FMI 2.0 functions, each a thin mapping onto slave.c. A model without a `derivatives` hook is
 * co-simulation only: fmi2Instantiate(fmi2ModelExchange) refuses it. Messages reach the host's logger as "%s",
 * text, so a '%' in one never reaches the host's formatter. Memory comes from the host's allocateMemory.
 */
#include <string.h>

#include "fmi2Functions.h"
#include "slave.h"

static void to_host(const Instance *in, fmi2Status status, const char *category, const char *message) {
    const fmi2CallbackLogger logger = (fmi2CallbackLogger)in->host_fn;
    if (logger != NULL) logger(in->host_env, in->name, status, category, "%s", message);
}

static void log_early(const fmi2CallbackFunctions *cb, fmi2String name, const char *fmt, ...) MODEL_PRINTF(3, 4);

/* An error before there is an instance (it cannot go through the instance's logger). */
static void log_early(const fmi2CallbackFunctions *cb, fmi2String name, const char *fmt, ...) {
    Instance tmp;
    va_list ap;
    if (cb == NULL || cb->logger == NULL) return;
    memset(&tmp, 0, sizeof tmp);
    tmp.log = to_host;
    tmp.host_env = cb->componentEnvironment;
    tmp.host_fn = (void (*)(void))cb->logger;
    tmp.name = (char *)(name && name[0] ? name : MODEL.identifier);
    va_start(ap, fmt);
    log_message(&tmp, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

#define INSTANCE                                                                                             \
    Instance *in = (Instance *)c;                                                                             \
    if (in == NULL) return fmi2Error

/* ---------------------------------------------------------------- common */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    INSTANCE;
    return slave_set_debug_logging(in, "fmi2SetDebugLogging", loggingOn, nCategories, categories);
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
    if (fmuType == fmi2ModelExchange && MODEL.derivatives == NULL) {
        log_early(functions, instanceName, "fmi2Instantiate: %s is a co-simulation FMU (no model exchange)",
                  MODEL.identifier);
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        log_early(functions, instanceName, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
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
    in = slave_instance_new(instanceName, fmuType == fmi2CoSimulation ? KIND_CO_SIMULATION : KIND_MODEL_EXCHANGE,
                            loggingOn, functions->allocateMemory, functions->freeMemory);
    if (in == NULL) return NULL;
    in->log = to_host;
    in->host_env = functions->componentEnvironment;
    in->host_fn = (void (*)(void))functions->logger;
    return in;
}

void fmi2FreeInstance(fmi2Component c) { slave_instance_free((Instance *)c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    INSTANCE;
    (void)toleranceDefined, (void)tolerance; /* the model's own integrator settings set the accuracy */
    (void)stopTimeDefined, (void)stopTime;
    if (!allowed(in, "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    return slave_set_start_time(in, "fmi2SetupExperiment", startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    INSTANCE;
    return slave_enter_initialization(in, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    INSTANCE;
    return slave_exit_initialization(in, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    INSTANCE;
    return slave_terminate(in, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    INSTANCE;
    return slave_instance_reset(in, "fmi2Reset");
}

/* ---------------------------------------------------------------- values */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    INSTANCE;
    return slave_get_reals(in, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    INSTANCE;
    return slave_set_reals(in, "fmi2SetReal", vr, nvr, value);
}

#define NO_VARIABLES(fn, type)                                                                               \
    INSTANCE;                                                                                                 \
    (void)value;                                                                                              \
    return slave_no_variables(in, fn, type, vr, nvr)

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

/* ---------------------------------------------------------------- FMU states */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    INSTANCE;
    return slave_get_state(in, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    INSTANCE;
    return slave_set_state(in, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    INSTANCE;
    return slave_free_state(in, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    INSTANCE;
    (void)FMUstate;
    if (!allowed(in, "fmi2SerializedFMUstateSize", ANY_MODE)) return fmi2Error;
    *size = slave_state_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    INSTANCE;
    return slave_serialize_state(in, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    INSTANCE;
    return slave_deserialize_state(in, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size,
                                   FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    INSTANCE;
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(in, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

/* ---------------------------------------------------------------- model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    INSTANCE;
    return slave_enter_event_mode(in, "fmi2EnterEventMode");
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    INSTANCE;
    if (slave_update_discrete_states(in, "fmi2NewDiscreteStates") != fmi2OK) return fmi2Error;
    fmi2eventInfo->newDiscreteStatesNeeded = fmi2False;
    fmi2eventInfo->terminateSimulation = fmi2False;
    fmi2eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    fmi2eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    fmi2eventInfo->nextEventTimeDefined = fmi2False;
    fmi2eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    INSTANCE;
    return slave_enter_continuous_time_mode(in, "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (slave_completed_integrator_step(in, "fmi2CompletedIntegratorStep") != fmi2OK) return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    INSTANCE;
    return slave_set_time(in, "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    INSTANCE;
    return slave_set_continuous_states(in, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    INSTANCE;
    return slave_get_derivatives(in, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    INSTANCE;
    return slave_get_event_indicators(in, "fmi2GetEventIndicators", eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    INSTANCE;
    return slave_get_continuous_states(in, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    INSTANCE;
    return slave_get_nominals(in, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    INSTANCE;
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(in, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false (inputs are held)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    INSTANCE;
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(in, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    return slave_do_step(in, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    INSTANCE;
    return unsupported(in, "fmi2CancelStep", "fmi2DoStep is synchronous (canRunAsynchronuously is false)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    INSTANCE;
    (void)s, (void)value;
    if (!allowed(in, "fmi2GetStatus", ANY_MODE)) return fmi2Error;
    return fmi2Discard; /* no asynchronous step: no pending status */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    INSTANCE;
    if (!allowed(in, "fmi2GetRealStatus", ANY_MODE)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = in->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    INSTANCE;
    (void)s, (void)value;
    if (!allowed(in, "fmi2GetIntegerStatus", ANY_MODE)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    INSTANCE;
    if (!allowed(in, "fmi2GetBooleanStatus", ANY_MODE)) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False; /* the FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    INSTANCE;
    (void)s, (void)value;
    if (!allowed(in, "fmi2GetStringStatus", ANY_MODE)) return fmi2Error;
    return fmi2Discard;
}
