/* The FMI 2.0 layer of the cosim FMU framework: call-sequence masks and argument translation
 * over the version-neutral core (fmu_core.c). Exports exactly the FMI 2.0 API. */

#include <string.h>

#include "fmi2Functions.h"
#include "fmu_core.h"

/* Masks: the states in which each function may be called (FMI 2.0, sections 3.2.3 and 4.2.4). */
#define MASK_fmi2SetDebugLogging          ST_ANY
#define MASK_fmi2SetupExperiment          ST_INSTANTIATED
#define MASK_fmi2EnterInitializationMode  ST_INSTANTIATED
#define MASK_fmi2ExitInitializationMode   ST_INITIALIZATION
#define MASK_fmi2Terminate                (ST_EVENT | ST_CONTINUOUS_TIME | ST_STEP)
#define MASK_fmi2Reset                    ST_ANY
#define MASK_GET                          (ST_INITIALIZATION | ST_EVENT | ST_CONTINUOUS_TIME | ST_STEP | ST_TERMINATED | ST_ERROR)
#define MASK_fmi2SetReal                  (ST_INSTANTIATED | ST_INITIALIZATION | ST_EVENT | ST_CONTINUOUS_TIME | ST_STEP)
#define MASK_SET_DISCRETE                 (ST_INSTANTIATED | ST_INITIALIZATION | ST_EVENT | ST_STEP)
#define MASK_FMU_STATE                    ST_ANY
#define MASK_fmi2EnterEventMode           (ST_EVENT | ST_CONTINUOUS_TIME)
#define MASK_fmi2NewDiscreteStates        ST_EVENT
#define MASK_fmi2EnterContinuousTimeMode  ST_EVENT
#define MASK_fmi2CompletedIntegratorStep  ST_CONTINUOUS_TIME
#define MASK_fmi2SetTime                  (ST_EVENT | ST_CONTINUOUS_TIME)
#define MASK_fmi2SetContinuousStates      ST_CONTINUOUS_TIME
#define MASK_ME_EVAL                      (ST_INITIALIZATION | ST_EVENT | ST_CONTINUOUS_TIME | ST_TERMINATED | ST_ERROR)
#define MASK_fmi2DoStep                   ST_STEP
#define MASK_STATUS                       (ST_STEP | ST_TERMINATED)

typedef struct {
    FmuInstance core; /* first member: an Fmi2Instance * is an FmuInstance * */
    fmi2CallbackFunctions callbacks;
} Fmi2Instance;

#define INST ((FmuInstance *)c)
#define CHECK(fn, mask) \
    if (!fmu_allowed(INST, #fn, (mask))) return fmi2Error;
#define CHECK_INTERFACE(fn, kind) \
    if (INST->interface != (kind)) return (fmi2Status)fmu_error(INST, #fn " is not available in a %s instance", \
        INST->interface == FMU_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation");

/* FMI 2.0 loggers take a printf format: pass the formatted message with '%' escaped. */
static void logger2(const FmuInstance *inst, FmuStatus status, const char *category, const char *message) {
    const Fmi2Instance *i2 = (const Fmi2Instance *)(const void *)inst;
    char escaped[2048];
    size_t i, j = 0;
    if (!i2->callbacks.logger) return;
    for (i = 0; message[i] && j + 2 < sizeof(escaped); i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    i2->callbacks.logger(i2->callbacks.componentEnvironment, inst->name, (fmi2Status)status, category, escaped);
}

/* ---- Common functions ------------------------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    CHECK(fmi2SetDebugLogging, MASK_fmi2SetDebugLogging)
    return (fmi2Status)fmu_set_debug_logging(INST, "fmi2SetDebugLogging", loggingOn != fmi2False, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Fmi2Instance *i2;
    FmuInterface interface = fmuType == fmi2ModelExchange ? FMU_MODEL_EXCHANGE : FMU_CO_SIMULATION;
    (void)fmuResourceLocation;
    (void)visible;
    i2 = (Fmi2Instance *)(void *)fmu_alloc(sizeof(Fmi2Instance));
    if (!i2) return NULL;
    if (functions) i2->callbacks = *functions;
    if (fmu_init(&i2->core, 2, interface, instanceName, fmuGUID, loggingOn != fmi2False, logger2) != FMU_OK) {
        fmu_free(&i2->core);
        return NULL;
    }
    return i2;
}

void fmi2FreeInstance(fmi2Component c) { fmu_free(INST); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    CHECK(fmi2SetupExperiment, MASK_fmi2SetupExperiment)
    return (fmi2Status)fmu_setup_experiment(INST, "fmi2SetupExperiment", toleranceDefined != fmi2False, tolerance,
                                            startTime, stopTimeDefined != fmi2False, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(fmi2EnterInitializationMode, MASK_fmi2EnterInitializationMode)
    return (fmi2Status)fmu_enter_initialization(INST, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(fmi2ExitInitializationMode, MASK_fmi2ExitInitializationMode)
    return (fmi2Status)fmu_exit_initialization(INST, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(fmi2Terminate, MASK_fmi2Terminate)
    return (fmi2Status)fmu_terminate(INST, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(fmi2Reset, MASK_fmi2Reset)
    return (fmi2Status)fmu_reset(INST, "fmi2Reset");
}

/* ---- Values ---------------------------------------------------------------------------------- */
/* FMI 2.0 variables are scalars: (size_t)-1 tells the core "one value per value reference". */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK(fmi2GetReal, MASK_GET)
    return (fmi2Status)fmu_get_values(INST, "fmi2GetReal", VT_FLOAT64, vr, nvr, value, (size_t)-1);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    CHECK(fmi2GetInteger, MASK_GET)
    return (fmi2Status)fmu_get_values(INST, "fmi2GetInteger", VT_INT32, vr, nvr, value, (size_t)-1);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    CHECK(fmi2GetBoolean, MASK_GET)
    return (fmi2Status)fmu_get_values(INST, "fmi2GetBoolean", VT_BOOLEAN, vr, nvr, value, (size_t)-1);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    CHECK(fmi2GetString, MASK_GET)
    return (fmi2Status)fmu_get_strings(INST, "fmi2GetString", vr, nvr, value, (size_t)-1);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK(fmi2SetReal, MASK_fmi2SetReal)
    return (fmi2Status)fmu_set_values(INST, "fmi2SetReal", VT_FLOAT64, vr, nvr, value, (size_t)-1);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    CHECK(fmi2SetInteger, MASK_SET_DISCRETE)
    return (fmi2Status)fmu_set_values(INST, "fmi2SetInteger", VT_INT32, vr, nvr, value, (size_t)-1);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    CHECK(fmi2SetBoolean, MASK_SET_DISCRETE)
    return (fmi2Status)fmu_set_values(INST, "fmi2SetBoolean", VT_BOOLEAN, vr, nvr, value, (size_t)-1);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    CHECK(fmi2SetString, MASK_SET_DISCRETE)
    return (fmi2Status)fmu_set_strings(INST, "fmi2SetString", vr, nvr, value, (size_t)-1);
}

/* ---- FMU state ------------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2GetFMUstate, MASK_FMU_STATE)
    return (fmi2Status)fmu_get_state(INST, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK(fmi2SetFMUstate, MASK_FMU_STATE)
    return (fmi2Status)fmu_set_state(INST, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2FreeFMUstate, MASK_FMU_STATE)
    return (fmi2Status)fmu_free_state(INST, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    CHECK(fmi2SerializedFMUstateSize, MASK_FMU_STATE)
    if (!size) return (fmi2Status)fmu_error(INST, "fmi2SerializedFMUstateSize: size is NULL");
    *size = fmu_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    CHECK(fmi2SerializeFMUstate, MASK_FMU_STATE)
    return (fmi2Status)fmu_serialize(INST, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate) {
    CHECK(fmi2DeSerializeFMUstate, MASK_FMU_STATE)
    return (fmi2Status)fmu_deserialize(INST, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return (fmi2Status)fmu_not_supported(INST, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative = false");
}

/* ---- Model Exchange -------------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK(fmi2EnterEventMode, MASK_fmi2EnterEventMode)
    CHECK_INTERFACE(fmi2EnterEventMode, FMU_MODEL_EXCHANGE)
    fmu_enter_event_mode(INST, "fmi2EnterEventMode");
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    CHECK(fmi2NewDiscreteStates, MASK_fmi2NewDiscreteStates)
    CHECK_INTERFACE(fmi2NewDiscreteStates, FMU_MODEL_EXCHANGE)
    EventInfo event;
    if (!eventInfo) return (fmi2Status)fmu_error(INST, "fmi2NewDiscreteStates: eventInfo is NULL");
    if (fmu_update_discrete_states(INST, "fmi2NewDiscreteStates", &event) != FMU_OK) return fmi2Error;
    eventInfo->newDiscreteStatesNeeded = fmi2False; /* one update per event (model.h) */
    eventInfo->terminateSimulation = event.terminate ? fmi2True : fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = event.states_changed ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = event.next_time_defined ? fmi2True : fmi2False;
    eventInfo->nextEventTime = event.next_time_defined ? event.next_time : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    CHECK(fmi2EnterContinuousTimeMode, MASK_fmi2EnterContinuousTimeMode)
    CHECK_INTERFACE(fmi2EnterContinuousTimeMode, FMU_MODEL_EXCHANGE)
    fmu_enter_continuous_time_mode(INST, "fmi2EnterContinuousTimeMode");
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi2CompletedIntegratorStep, MASK_fmi2CompletedIntegratorStep)
    CHECK_INTERFACE(fmi2CompletedIntegratorStep, FMU_MODEL_EXCHANGE)
    if (!enterEventMode || !terminateSimulation) {
        return (fmi2Status)fmu_error(INST, "fmi2CompletedIntegratorStep: NULL output argument");
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    CHECK(fmi2SetTime, MASK_fmi2SetTime)
    CHECK_INTERFACE(fmi2SetTime, FMU_MODEL_EXCHANGE)
    return (fmi2Status)fmu_set_time(INST, "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK(fmi2SetContinuousStates, MASK_fmi2SetContinuousStates)
    CHECK_INTERFACE(fmi2SetContinuousStates, FMU_MODEL_EXCHANGE)
    return (fmi2Status)fmu_set_continuous_states(INST, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    CHECK(fmi2GetDerivatives, MASK_ME_EVAL)
    CHECK_INTERFACE(fmi2GetDerivatives, FMU_MODEL_EXCHANGE)
    return (fmi2Status)fmu_get_derivatives(INST, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    CHECK(fmi2GetEventIndicators, MASK_ME_EVAL)
    CHECK_INTERFACE(fmi2GetEventIndicators, FMU_MODEL_EXCHANGE)
    return (fmi2Status)fmu_get_event_indicators(INST, "fmi2GetEventIndicators", eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK(fmi2GetContinuousStates, MASK_ME_EVAL)
    CHECK_INTERFACE(fmi2GetContinuousStates, FMU_MODEL_EXCHANGE)
    return (fmi2Status)fmu_get_continuous_states(INST, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    CHECK(fmi2GetNominalsOfContinuousStates, MASK_ME_EVAL)
    CHECK_INTERFACE(fmi2GetNominalsOfContinuousStates, FMU_MODEL_EXCHANGE)
    return (fmi2Status)fmu_get_nominals(INST, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}

/* ---- Co-Simulation --------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)fmu_not_supported(INST, "fmi2SetRealInputDerivatives", "canInterpolateInputs = false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)fmu_not_supported(INST, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder = 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi2DoStep, MASK_fmi2DoStep)
    return (fmi2Status)fmu_do_step(INST, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return (fmi2Status)fmu_not_supported(INST, "fmi2CancelStep", "doStep always completes synchronously");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    CHECK(fmi2GetStatus, MASK_STATUS)
    if (s != fmi2DoStepStatus || !value) return fmi2Discard;
    *value = fmu_terminate_requested(INST) ? fmi2Discard : fmi2OK; /* doStep is synchronous */
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK(fmi2GetRealStatus, MASK_STATUS)
    if (s != fmi2LastSuccessfulTime || !value) return fmi2Discard;
    *value = INST->d.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    CHECK(fmi2GetIntegerStatus, MASK_STATUS)
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK(fmi2GetBooleanStatus, MASK_STATUS)
    if (s != fmi2Terminated || !value) return fmi2Discard;
    *value = fmu_terminate_requested(INST) ? fmi2True : fmi2False; /* after doStep returned Discard */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    CHECK(fmi2GetStringStatus, MASK_STATUS)
    return fmi2Discard;
}
