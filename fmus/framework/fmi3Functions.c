/* The FMI 3.0 layer of the cosim FMU framework: call-sequence masks and argument translation
 * over the version-neutral core (fmu_core.c). Exports exactly the FMI 3.0 API. */

#include <string.h>

#include "fmi3Functions.h"
#include "fmu_core.h"

/* Masks: the states in which each function may be called (FMI 3.0, sections 2.3, 3.2 and 4.2). */
#define MASK_fmi3SetDebugLogging          ST_ANY
#define MASK_fmi3EnterInitializationMode  ST_INSTANTIATED
#define MASK_fmi3ExitInitializationMode   ST_INITIALIZATION
#define MASK_fmi3EnterEventMode           (ST_CONTINUOUS_TIME | ST_STEP)
#define MASK_fmi3Terminate                (ST_EVENT | ST_CONTINUOUS_TIME | ST_STEP)
#define MASK_fmi3Reset                    ST_ANY
#define MASK_GET                          (ST_INITIALIZATION | ST_EVENT | ST_CONTINUOUS_TIME | ST_STEP | ST_TERMINATED | ST_ERROR)
#define MASK_SET_FLOAT                    (ST_CONFIGURATION | ST_INSTANTIATED | ST_INITIALIZATION | ST_EVENT | ST_CONTINUOUS_TIME | ST_STEP)
#define MASK_SET_DISCRETE                 (ST_CONFIGURATION | ST_INSTANTIATED | ST_INITIALIZATION | ST_EVENT | ST_STEP)
#define MASK_FMU_STATE                    (ST_ANY & ~ST_CONFIGURATION)
#define MASK_fmi3UpdateDiscreteStates     ST_EVENT
#define MASK_fmi3EnterContinuousTimeMode  ST_EVENT
#define MASK_fmi3CompletedIntegratorStep  ST_CONTINUOUS_TIME
#define MASK_fmi3SetTime                  (ST_EVENT | ST_CONTINUOUS_TIME)
#define MASK_fmi3SetContinuousStates      ST_CONTINUOUS_TIME
#define MASK_ME_EVAL                      (ST_INITIALIZATION | ST_EVENT | ST_CONTINUOUS_TIME | ST_TERMINATED | ST_ERROR)
#define MASK_fmi3EnterStepMode            (ST_INITIALIZATION | ST_EVENT)
#define MASK_fmi3DoStep                   ST_STEP
/* Configuration Mode is entered from Instantiated only (Reconfiguration Mode is not supported). */
#define MASK_fmi3EnterConfigurationMode   ST_INSTANTIATED
#define MASK_fmi3ExitConfigurationMode    ST_CONFIGURATION

typedef struct {
    FmuInstance core; /* first member: an Fmi3Instance * is an FmuInstance * */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
} Fmi3Instance;

#define INST ((FmuInstance *)instance)
#define CHECK(fn, mask) \
    if (!fmu_allowed(INST, #fn, (mask))) return fmi3Error;
#define CHECK_INTERFACE(fn, kind) \
    if (INST->interface != (kind)) return (fmi3Status)fmu_error(INST, #fn " is not available in a %s instance", \
        INST->interface == FMU_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation");

static void logger3(const FmuInstance *inst, FmuStatus status, const char *category, const char *message) {
    const Fmi3Instance *i3 = (const Fmi3Instance *)(const void *)inst;
    if (i3->log_message) i3->log_message(i3->environment, (fmi3Status)status, category, message);
}

static fmi3Instance instantiate(FmuInterface interface, fmi3String instanceName, fmi3String token,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment environment,
                                fmi3LogMessageCallback logMessage, bool event_mode_used) {
    Fmi3Instance *i3 = (Fmi3Instance *)(void *)fmu_alloc(sizeof(Fmi3Instance));
    if (!i3) return NULL;
    i3->environment = environment;
    i3->log_message = logMessage;
    if (fmu_init(&i3->core, 3, interface, instanceName, token, loggingOn != fmi3False, logger3) != FMU_OK) {
        fmu_free(&i3->core);
        return NULL;
    }
    if (event_mode_used) {
        fmu_error(&i3->core, "fmi3InstantiateCoSimulation: eventModeUsed = true but hasEventMode = false");
        fmu_free(&i3->core);
        return NULL;
    }
    return i3;
}

/* ---- Common functions ------------------------------------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]) {
    CHECK(fmi3SetDebugLogging, MASK_fmi3SetDebugLogging)
    return (fmi3Status)fmu_set_debug_logging(INST, "fmi3SetDebugLogging", loggingOn != fmi3False, nCategories, categories);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate(FMU_MODEL_EXCHANGE, instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, false);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    return instantiate(FMU_CO_SIMULATION, instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, eventModeUsed != fmi3False);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: " MODEL_IDENTIFIER_STRING " does not support Scheduled Execution");
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { fmu_free(INST); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    CHECK(fmi3EnterInitializationMode, MASK_fmi3EnterInitializationMode)
    if (fmu_setup_experiment(INST, "fmi3EnterInitializationMode", toleranceDefined != fmi3False, tolerance,
                             startTime, stopTimeDefined != fmi3False, stopTime) != FMU_OK) {
        return fmi3Error;
    }
    return (fmi3Status)fmu_enter_initialization(INST, "fmi3EnterInitializationMode");
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECK(fmi3ExitInitializationMode, MASK_fmi3ExitInitializationMode)
    return (fmi3Status)fmu_exit_initialization(INST, "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    CHECK(fmi3EnterEventMode, MASK_fmi3EnterEventMode)
    CHECK_INTERFACE(fmi3EnterEventMode, FMU_MODEL_EXCHANGE)
    fmu_enter_event_mode(INST, "fmi3EnterEventMode");
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    CHECK(fmi3Terminate, MASK_fmi3Terminate)
    return (fmi3Status)fmu_terminate(INST, "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    CHECK(fmi3Reset, MASK_fmi3Reset)
    return (fmi3Status)fmu_reset(INST, "fmi3Reset");
}

/* ---- Values ---------------------------------------------------------------------------------- */
/* Every getter and setter passes nValues on: the core checks that it equals the total size of the
 * variables (arrays contribute all their elements). */

#define GET_SET(T, CT, VT, SET_MASK)                                                                     \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],            \
                          size_t nValueReferences, CT values[], size_t nValues) {                       \
        CHECK(fmi3Get##T, MASK_GET)                                                                     \
        return (fmi3Status)fmu_get_values(INST, "fmi3Get" #T, VT, valueReferences, nValueReferences,   \
                                          values, nValues);                                             \
    }                                                                                                   \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],            \
                          size_t nValueReferences, const CT values[], size_t nValues) {                 \
        CHECK(fmi3Set##T, SET_MASK)                                                                     \
        return (fmi3Status)fmu_set_values(INST, "fmi3Set" #T, VT, valueReferences, nValueReferences,   \
                                          values, nValues);                                             \
    }

GET_SET(Float64, fmi3Float64, VT_FLOAT64, MASK_SET_FLOAT)
GET_SET(Float32, fmi3Float32, VT_FLOAT32, MASK_SET_FLOAT)
GET_SET(Int8, fmi3Int8, VT_INT8, MASK_SET_DISCRETE)
GET_SET(UInt8, fmi3UInt8, VT_UINT8, MASK_SET_DISCRETE)
GET_SET(Int16, fmi3Int16, VT_INT16, MASK_SET_DISCRETE)
GET_SET(UInt16, fmi3UInt16, VT_UINT16, MASK_SET_DISCRETE)
GET_SET(Int32, fmi3Int32, VT_INT32, MASK_SET_DISCRETE)
GET_SET(UInt32, fmi3UInt32, VT_UINT32, MASK_SET_DISCRETE)
GET_SET(Int64, fmi3Int64, VT_INT64, MASK_SET_DISCRETE)
GET_SET(UInt64, fmi3UInt64, VT_UINT64, MASK_SET_DISCRETE)
GET_SET(Boolean, fmi3Boolean, VT_BOOLEAN, MASK_SET_DISCRETE)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         fmi3String values[], size_t nValues) {
    CHECK(fmi3GetString, MASK_GET)
    return (fmi3Status)fmu_get_strings(INST, "fmi3GetString", valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const fmi3String values[], size_t nValues) {
    CHECK(fmi3SetString, MASK_SET_DISCRETE)
    return (fmi3Status)fmu_set_strings(INST, "fmi3SetString", valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    CHECK(fmi3GetBinary, MASK_GET)
    return (fmi3Status)fmu_get_binaries(INST, "fmi3GetBinary", valueReferences, nValueReferences, valueSizes,
                                        values, nValues);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    CHECK(fmi3SetBinary, MASK_SET_DISCRETE)
    return (fmi3Status)fmu_set_binaries(INST, "fmi3SetBinary", valueReferences, nValueReferences, valueSizes,
                                        values, nValues);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)values;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3GetClock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)values;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3SetClock", valueReferences, nValueReferences);
}

/* ---- Dependencies, FMU state, derivatives, configuration, clocks ----------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return (fmi3Status)fmu_not_supported(INST, "fmi3GetNumberOfVariableDependencies",
                                         "the dependencies are in ModelStructure of modelDescription.xml");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return (fmi3Status)fmu_not_supported(INST, "fmi3GetVariableDependencies",
                                         "the dependencies are in ModelStructure of modelDescription.xml");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(fmi3GetFMUState, MASK_FMU_STATE)
    return (fmi3Status)fmu_get_state(INST, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CHECK(fmi3SetFMUState, MASK_FMU_STATE)
    return (fmi3Status)fmu_set_state(INST, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(fmi3FreeFMUState, MASK_FMU_STATE)
    return (fmi3Status)fmu_free_state(INST, "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    CHECK(fmi3SerializedFMUStateSize, MASK_FMU_STATE)
    if (!size) return (fmi3Status)fmu_error(INST, "fmi3SerializedFMUStateSize: size is NULL");
    *size = fmu_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    CHECK(fmi3SerializeFMUState, MASK_FMU_STATE)
    return (fmi3Status)fmu_serialize(INST, "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    CHECK(fmi3DeserializeFMUState, MASK_FMU_STATE)
    return (fmi3Status)fmu_deserialize(INST, "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return (fmi3Status)fmu_not_supported(INST, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives = false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return (fmi3Status)fmu_not_supported(INST, "fmi3GetAdjointDerivative", "providesAdjointDerivatives = false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    CHECK(fmi3EnterConfigurationMode, MASK_fmi3EnterConfigurationMode)
    return (fmi3Status)fmu_enter_configuration(INST, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    CHECK(fmi3ExitConfigurationMode, MASK_fmi3ExitConfigurationMode)
    return (fmi3Status)fmu_exit_configuration(INST, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)intervals; (void)qualifiers;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3GetIntervalDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)counters; (void)resolutions; (void)qualifiers;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3GetIntervalFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)shifts;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3GetShiftDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)counters; (void)resolutions;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3GetShiftFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)intervals;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3SetIntervalDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)counters; (void)resolutions;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3SetIntervalFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)shifts;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3SetShiftDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters; (void)resolutions;
    return (fmi3Status)fmu_no_clocks(INST, "fmi3SetShiftFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return (fmi3Status)fmu_not_supported(INST, "fmi3EvaluateDiscreteStates", "providesEvaluateDiscreteStates = false");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    EventInfo event;
    CHECK(fmi3UpdateDiscreteStates, MASK_fmi3UpdateDiscreteStates)
    CHECK_INTERFACE(fmi3UpdateDiscreteStates, FMU_MODEL_EXCHANGE)
    if (fmu_update_discrete_states(INST, "fmi3UpdateDiscreteStates", &event) != FMU_OK) return fmi3Error;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False; /* one update per event (model.h) */
    if (terminateSimulation) *terminateSimulation = event.terminate ? fmi3True : fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = event.states_changed ? fmi3True : fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = event.next_time_defined ? fmi3True : fmi3False;
    if (nextEventTime) *nextEventTime = event.next_time_defined ? event.next_time : 0.0;
    return fmi3OK;
}

/* ---- Model Exchange -------------------------------------------------------------------------- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    CHECK(fmi3EnterContinuousTimeMode, MASK_fmi3EnterContinuousTimeMode)
    CHECK_INTERFACE(fmi3EnterContinuousTimeMode, FMU_MODEL_EXCHANGE)
    fmu_enter_continuous_time_mode(INST, "fmi3EnterContinuousTimeMode");
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi3CompletedIntegratorStep, MASK_fmi3CompletedIntegratorStep)
    CHECK_INTERFACE(fmi3CompletedIntegratorStep, FMU_MODEL_EXCHANGE)
    if (!enterEventMode || !terminateSimulation) {
        return (fmi3Status)fmu_error(INST, "fmi3CompletedIntegratorStep: NULL output argument");
    }
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    CHECK(fmi3SetTime, MASK_fmi3SetTime)
    CHECK_INTERFACE(fmi3SetTime, FMU_MODEL_EXCHANGE)
    return (fmi3Status)fmu_set_time(INST, "fmi3SetTime", time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    CHECK(fmi3SetContinuousStates, MASK_fmi3SetContinuousStates)
    CHECK_INTERFACE(fmi3SetContinuousStates, FMU_MODEL_EXCHANGE)
    return (fmi3Status)fmu_set_continuous_states(INST, "fmi3SetContinuousStates", continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates) {
    CHECK(fmi3GetContinuousStateDerivatives, MASK_ME_EVAL)
    CHECK_INTERFACE(fmi3GetContinuousStateDerivatives, FMU_MODEL_EXCHANGE)
    return (fmi3Status)fmu_get_derivatives(INST, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    CHECK(fmi3GetEventIndicators, MASK_ME_EVAL)
    CHECK_INTERFACE(fmi3GetEventIndicators, FMU_MODEL_EXCHANGE)
    return (fmi3Status)fmu_get_event_indicators(INST, "fmi3GetEventIndicators", eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    CHECK(fmi3GetContinuousStates, MASK_ME_EVAL)
    CHECK_INTERFACE(fmi3GetContinuousStates, FMU_MODEL_EXCHANGE)
    return (fmi3Status)fmu_get_continuous_states(INST, "fmi3GetContinuousStates", continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    CHECK(fmi3GetNominalsOfContinuousStates, MASK_ME_EVAL)
    CHECK_INTERFACE(fmi3GetNominalsOfContinuousStates, FMU_MODEL_EXCHANGE)
    return (fmi3Status)fmu_get_nominals(INST, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    CHECK(fmi3GetNumberOfEventIndicators, ST_ANY)
    if (!nEventIndicators) return (fmi3Status)fmu_error(INST, "fmi3GetNumberOfEventIndicators: NULL argument");
    *nEventIndicators = MODEL_NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    CHECK(fmi3GetNumberOfContinuousStates, ST_ANY)
    if (!nContinuousStates) return (fmi3Status)fmu_error(INST, "fmi3GetNumberOfContinuousStates: NULL argument");
    *nContinuousStates = MODEL_NX;
    return fmi3OK;
}

/* ---- Co-Simulation --------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    CHECK(fmi3EnterStepMode, MASK_fmi3EnterStepMode)
    return (fmi3Status)fmu_not_supported(INST, "fmi3EnterStepMode", "hasEventMode = false (initialization ends in Step Mode)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return (fmi3Status)fmu_not_supported(INST, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder = 0");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    FmuStatus status;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi3DoStep, MASK_fmi3DoStep)
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        return (fmi3Status)fmu_error(INST, "fmi3DoStep: NULL output argument");
    }
    status = fmu_do_step(INST, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmu_terminate_requested(INST) ? fmi3True : fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = INST->d.time;
    /* FMI 3.0 reports a request to terminate with terminateSimulation = true and status OK */
    return status == FMU_DISCARD && fmu_terminate_requested(INST) ? fmi3OK : (fmi3Status)status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return (fmi3Status)fmu_not_supported(INST, "fmi3ActivateModelPartition", "it is not a Scheduled Execution FMU");
}
