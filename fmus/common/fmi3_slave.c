/* fmi3_slave.c: the FMI 3.0 front end (co-simulation and model exchange) of a model described by MODEL.
 *
 * Every FMI 3.0 function, each a thin mapping onto slave.c (the same model, checks and messages as the FMI 2.0
 * front end). Our models have Float64 variables only, no clocks, no events, no early return and no
 * intermediate update: the other getters and setters accept an empty list and refuse any value reference,
 * scheduled execution and the clock functions are refused, and a co-simulation instance never enters event
 * mode (eventModeUsed is ignored, as the standard allows when the FMU has no events). Memory comes from
 * calloc/free (FMI 3.0 has no memory callbacks).
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "slave.h"

static void to_host(const Instance *in, fmi2Status status, const char *category, const char *message) {
    const fmi3LogMessageCallback logger = (fmi3LogMessageCallback)in->host_fn;
    if (logger != NULL) logger(in->host_env, (fmi3Status)status, category, message);
}

static void log_early(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, const char *fmt, ...)
    MODEL_PRINTF(3, 4);

/* An error before there is an instance. */
static void log_early(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, const char *fmt, ...) {
    Instance tmp;
    va_list ap;
    if (logger == NULL) return;
    memset(&tmp, 0, sizeof tmp);
    tmp.log = to_host;
    tmp.host_env = env;
    tmp.host_fn = (void (*)(void))logger;
    tmp.name = (char *)MODEL.identifier;
    va_start(ap, fmt);
    log_message(&tmp, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

static fmi3Instance instantiate(const char *fn, fmi3String instanceName, Kind kind, fmi3String token,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback logger) {
    Instance *in;
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_early(logger, env, "%s: the instance name must not be empty", fn);
        return NULL;
    }
    if (kind == KIND_MODEL_EXCHANGE && MODEL.derivatives == NULL) {
        log_early(logger, env, "%s: %s is a co-simulation FMU (no model exchange)", fn, MODEL.identifier);
        return NULL;
    }
    if (token == NULL || strcmp(token, MODEL.guid) != 0) {
        log_early(logger, env,
                  "%s: instantiationToken mismatch: modelDescription.xml has %s, the binary %s "
                  "(the FMU was not built from these sources)",
                  fn, token ? token : "NULL", MODEL.guid);
        return NULL;
    }
    in = slave_instance_new(instanceName, kind, loggingOn ? fmi2True : fmi2False, calloc, free);
    if (in == NULL) return NULL;
    in->log = to_host;
    in->host_env = env;
    in->host_fn = (void (*)(void))logger;
    return in;
}

#define INSTANCE                                                                                             \
    Instance *in = (Instance *)instance;                                                                      \
    if (in == NULL) return fmi3Error

#define STATUS(call) ((fmi3Status)(call))

/* ---------------------------------------------------------------- common */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    INSTANCE;
    return STATUS(slave_set_debug_logging(in, "fmi3SetDebugLogging", loggingOn ? fmi2True : fmi2False, nCategories,
                                          categories));
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath, (void)visible;
    return instantiate("fmi3InstantiateModelExchange", instanceName, KIND_MODEL_EXCHANGE, instantiationToken,
                       loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath, (void)visible, (void)eventModeUsed, (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables, (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    return instantiate("fmi3InstantiateCoSimulation", instanceName, KIND_CO_SIMULATION, instantiationToken,
                       loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    log_early(logMessage, instanceEnvironment, "fmi3InstantiateScheduledExecution: %s has no scheduled execution",
              MODEL.identifier);
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { slave_instance_free((Instance *)instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE;
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (!allowed(in, "fmi3EnterInitializationMode", MODE_INSTANTIATED)) return fmi3Error;
    if (slave_set_start_time(in, "fmi3EnterInitializationMode", startTime) != fmi2OK) return fmi3Error;
    return STATUS(slave_enter_initialization(in, "fmi3EnterInitializationMode"));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INSTANCE;
    return STATUS(slave_exit_initialization(in, "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    INSTANCE;
    return STATUS(slave_enter_event_mode(in, "fmi3EnterEventMode"));
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE;
    return STATUS(slave_terminate(in, "fmi3Terminate"));
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE;
    return STATUS(slave_instance_reset(in, "fmi3Reset"));
}

/* ---------------------------------------------------------------- values */

static int scalars(Instance *in, const char *fn, size_t nvr, size_t nValues) {
    if (nvr == nValues) return 1;
    fail(in, "%s: %zu values for %zu value references (%s has no arrays)", fn, nValues, nvr, MODEL.identifier);
    return 0;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    INSTANCE;
    if (!scalars(in, "fmi3GetFloat64", nValueReferences, nValues)) return fmi3Error;
    return STATUS(slave_get_reals(in, "fmi3GetFloat64", valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    INSTANCE;
    if (!scalars(in, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    return STATUS(slave_set_reals(in, "fmi3SetFloat64", valueReferences, nValueReferences, values));
}

/* The types our models do not have. */
#define NO_VARIABLES(name, type, unused, ...)                                                                 \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                    __VA_ARGS__) {                                                                            \
        INSTANCE;                                                                                             \
        unused;                                                                                               \
        return STATUS(slave_no_variables(in, #name, type, valueReferences, nValueReferences));                \
    }

#define VALUES ((void)values, (void)nValues)
#define GETTER(name, type, ctype) NO_VARIABLES(name, type, VALUES, ctype values[], size_t nValues)
#define SETTER(name, type, ctype) NO_VARIABLES(name, type, VALUES, const ctype values[], size_t nValues)

GETTER(fmi3GetFloat32, "Float32", fmi3Float32)
GETTER(fmi3GetInt8, "Int8", fmi3Int8)
GETTER(fmi3GetUInt8, "UInt8", fmi3UInt8)
GETTER(fmi3GetInt16, "Int16", fmi3Int16)
GETTER(fmi3GetUInt16, "UInt16", fmi3UInt16)
GETTER(fmi3GetInt32, "Int32", fmi3Int32)
GETTER(fmi3GetUInt32, "UInt32", fmi3UInt32)
GETTER(fmi3GetInt64, "Int64", fmi3Int64)
GETTER(fmi3GetUInt64, "UInt64", fmi3UInt64)
GETTER(fmi3GetBoolean, "Boolean", fmi3Boolean)
GETTER(fmi3GetString, "String", fmi3String)
NO_VARIABLES(fmi3GetBinary, "Binary", ((void)valueSizes, VALUES), size_t valueSizes[], fmi3Binary values[], size_t nValues)
NO_VARIABLES(fmi3GetClock, "Clock", (void)values, fmi3Clock values[])
SETTER(fmi3SetFloat32, "Float32", fmi3Float32)
SETTER(fmi3SetInt8, "Int8", fmi3Int8)
SETTER(fmi3SetUInt8, "UInt8", fmi3UInt8)
SETTER(fmi3SetInt16, "Int16", fmi3Int16)
SETTER(fmi3SetUInt16, "UInt16", fmi3UInt16)
SETTER(fmi3SetInt32, "Int32", fmi3Int32)
SETTER(fmi3SetUInt32, "UInt32", fmi3UInt32)
SETTER(fmi3SetInt64, "Int64", fmi3Int64)
SETTER(fmi3SetUInt64, "UInt64", fmi3UInt64)
SETTER(fmi3SetBoolean, "Boolean", fmi3Boolean)
SETTER(fmi3SetString, "String", fmi3String)
NO_VARIABLES(fmi3SetBinary, "Binary", ((void)valueSizes, VALUES), const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
NO_VARIABLES(fmi3SetClock, "Clock", (void)values, const fmi3Clock values[])

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    INSTANCE;
    (void)valueReference, (void)nDependencies;
    return STATUS(unsupported(in, "fmi3GetNumberOfVariableDependencies", "the dependencies are in the model description"));
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    INSTANCE;
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return STATUS(unsupported(in, "fmi3GetVariableDependencies", "the dependencies are in the model description"));
}

/* ---------------------------------------------------------------- FMU states */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE;
    return STATUS(slave_get_state(in, "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    INSTANCE;
    return STATUS(slave_set_state(in, "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE;
    return STATUS(slave_free_state(in, "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    INSTANCE;
    (void)FMUState;
    if (!allowed(in, "fmi3SerializedFMUStateSize", ANY_MODE)) return fmi3Error;
    *size = slave_state_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    INSTANCE;
    return STATUS(slave_serialize_state(in, "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    INSTANCE;
    return STATUS(slave_deserialize_state(in, "fmi3DeserializeFMUState", serializedState, size, FMUState));
}

/* ---------------------------------------------------------------- derivatives, configuration, clocks */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    INSTANCE;
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return STATUS(unsupported(in, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false"));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    INSTANCE;
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return STATUS(unsupported(in, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false"));
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    INSTANCE;
    return STATUS(unsupported(in, "fmi3EnterConfigurationMode", "there are no structural parameters"));
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    INSTANCE;
    return STATUS(unsupported(in, "fmi3ExitConfigurationMode", "there are no structural parameters"));
}

#define NO_CLOCKS(name, unused, ...) NO_VARIABLES(name, "Clock", unused, __VA_ARGS__)

NO_CLOCKS(fmi3GetIntervalDecimal, ((void)intervals, (void)qualifiers), fmi3Float64 intervals[],
          fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetIntervalFraction, ((void)counters, (void)resolutions, (void)qualifiers), fmi3UInt64 counters[],
          fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetShiftDecimal, (void)shifts, fmi3Float64 shifts[])
NO_CLOCKS(fmi3GetShiftFraction, ((void)counters, (void)resolutions), fmi3UInt64 counters[], fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetIntervalDecimal, (void)intervals, const fmi3Float64 intervals[])
NO_CLOCKS(fmi3SetIntervalFraction, ((void)counters, (void)resolutions), const fmi3UInt64 counters[],
          const fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetShiftDecimal, (void)shifts, const fmi3Float64 shifts[])
NO_CLOCKS(fmi3SetShiftFraction, ((void)counters, (void)resolutions), const fmi3UInt64 counters[],
          const fmi3UInt64 resolutions[])

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    INSTANCE;
    return STATUS(unsupported(in, "fmi3EvaluateDiscreteStates", "there are no clocks"));
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    INSTANCE;
    if (slave_update_discrete_states(in, "fmi3UpdateDiscreteStates") != fmi2OK) return fmi3Error;
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---------------------------------------------------------------- model exchange */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    INSTANCE;
    return STATUS(slave_enter_continuous_time_mode(in, "fmi3EnterContinuousTimeMode"));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (slave_completed_integrator_step(in, "fmi3CompletedIntegratorStep") != fmi2OK) return fmi3Error;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    INSTANCE;
    return STATUS(slave_set_time(in, "fmi3SetTime", time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    INSTANCE;
    return STATUS(slave_set_continuous_states(in, "fmi3SetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    INSTANCE;
    return STATUS(slave_get_derivatives(in, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    INSTANCE;
    return STATUS(slave_get_event_indicators(in, "fmi3GetEventIndicators", eventIndicators, nEventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    INSTANCE;
    return STATUS(slave_get_continuous_states(in, "fmi3GetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    INSTANCE;
    return STATUS(slave_get_nominals(in, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    INSTANCE;
    if (!allowed(in, "fmi3GetNumberOfEventIndicators", ANY_MODE)) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    INSTANCE;
    if (!allowed(in, "fmi3GetNumberOfContinuousStates", ANY_MODE)) return fmi3Error;
    *nContinuousStates = MODEL.derivatives != NULL ? MODEL.n_states : 0;
    return fmi3OK;
}

/* ---------------------------------------------------------------- co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    INSTANCE;
    return STATUS(unsupported(in, "fmi3EnterStepMode", "the FMU has no event mode in co-simulation"));
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    INSTANCE;
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    return STATUS(unsupported(in, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0"));
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    fmi2Status status;
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    status = slave_do_step(in, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = in->time;
    return STATUS(status);
}

/* ---------------------------------------------------------------- scheduled execution */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    INSTANCE;
    (void)clockReference, (void)activationTime;
    return STATUS(unsupported(in, "fmi3ActivateModelPartition", "there is no scheduled execution"));
}
