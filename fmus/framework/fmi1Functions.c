/* The FMI 1.0 layer of the cosim FMU framework, over the version-neutral core (fmu_core.c).
 *
 * FMI 1.0 has separate Model Exchange and Co-Simulation FMUs: this file is compiled for one of
 * them (variables.h defines FMI1_CO_SIMULATION as 1 or 0). Every function carries the model
 * identifier as prefix (<Name>_fmiGetReal), as FMI 1.0 requires. FMI 1.0 knows no Event /
 * Continuous Time modes: after fmiInitialize the instance is in continuous time, and discrete
 * inputs may be set there (the core allows that for FMI 1.0). It cannot ask to terminate a
 * Co-Simulation: a step the model ends early is returned as fmiDiscard. */

#include <stdio.h>
#include <string.h>

#include "fmi1Functions.h"
#include "fmu_core.h"

#define FMI1_PASTE(a, b) a##_##b
#define FMI1_NAME(id, f) FMI1_PASTE(id, f)
#define FMI1(f) FMI1_NAME(MODEL_IDENTIFIER, f)
#ifdef __GNUC__
#define FMI1_EXPORT __attribute__((visibility("default")))
#else
#define FMI1_EXPORT
#endif

typedef struct {
    FmuInstance core; /* first member: an Fmi1Instance * is an FmuInstance * */
    fmi1CallbackFunctions callbacks;
} Fmi1Instance;

#define INST ((FmuInstance *)c)

/* FMI 1.0 loggers take a printf format: pass the formatted message with '%' escaped. */
static void logger1(const FmuInstance *inst, FmuStatus status, const char *category, const char *message) {
    const Fmi1Instance *i1 = (const Fmi1Instance *)(const void *)inst;
    char escaped[2048];
    size_t i, j = 0;
    if (!i1->callbacks.logger) return;
    for (i = 0; message[i] && j + 2 < sizeof(escaped); i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    i1->callbacks.logger((fmi1Component)(void *)inst, inst->name, (fmi1Status)status, category, escaped);
}

static fmi1Component instantiate(FmuInterface interface, fmi1String name, fmi1String guid,
                                 fmi1CallbackFunctions functions, fmi1Boolean loggingOn) {
    Fmi1Instance *i1 = (Fmi1Instance *)(void *)fmu_alloc(sizeof(Fmi1Instance));
    if (!i1) return NULL;
    i1->callbacks = functions;
    if (fmu_init(&i1->core, 1, interface, name, guid, loggingOn != fmi1False, logger1) != FMU_OK) {
        fmu_free(&i1->core);
        return NULL;
    }
    return i1;
}

/* ---- Common functions ------------------------------------------------------------------------ */

FMI1_EXPORT const char *FMI1(fmiGetVersion)(void) { return "1.0"; }

FMI1_EXPORT fmi1Status FMI1(fmiSetDebugLogging)(fmi1Component c, fmi1Boolean loggingOn) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_set_debug_logging(INST, "fmiSetDebugLogging", loggingOn != fmi1False, 0, NULL);
}

#define VALUES(T, CT, VT)                                                                                   \
    FMI1_EXPORT fmi1Status FMI1(fmiGet##T)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,     \
                                           CT value[]) {                                                    \
        if (!c) return fmi1Error;                                                                           \
        return (fmi1Status)fmu_get_values(INST, "fmiGet" #T, VT, vr, nvr, value, (size_t)-1);               \
    }                                                                                                       \
    FMI1_EXPORT fmi1Status FMI1(fmiSet##T)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,     \
                                           const CT value[]) {                                              \
        if (!c) return fmi1Error;                                                                           \
        return (fmi1Status)fmu_set_values(INST, "fmiSet" #T, VT, vr, nvr, value, (size_t)-1);              \
    }

VALUES(Real, fmi1Real, VT_FLOAT64)
VALUES(Integer, fmi1Integer, VT_INT32)
VALUES(Boolean, fmi1Boolean, VT_BOOLEAN)

FMI1_EXPORT fmi1Status FMI1(fmiGetString)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                          fmi1String value[]) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_get_strings(INST, "fmiGetString", vr, nvr, value, (size_t)-1);
}

FMI1_EXPORT fmi1Status FMI1(fmiSetString)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                          const fmi1String value[]) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_set_strings(INST, "fmiSetString", vr, nvr, value, (size_t)-1);
}

#if FMI1_CO_SIMULATION
/* ---- Co-Simulation --------------------------------------------------------------------------- */

FMI1_EXPORT const char *FMI1(fmiGetTypesPlatform)(void) { return "standard32"; }

FMI1_EXPORT fmi1Component FMI1(fmiInstantiateSlave)(fmi1String instanceName, fmi1String fmuGUID,
                                                    fmi1String fmuLocation, fmi1String mimeType, fmi1Real timeout,
                                                    fmi1Boolean visible, fmi1Boolean interactive,
                                                    fmi1CallbackFunctions functions, fmi1Boolean loggingOn) {
    (void)fmuLocation; (void)mimeType; (void)timeout; (void)visible; (void)interactive;
    return instantiate(FMU_CO_SIMULATION, instanceName, fmuGUID, functions, loggingOn);
}

FMI1_EXPORT fmi1Status FMI1(fmiInitializeSlave)(fmi1Component c, fmi1Real tStart, fmi1Boolean StopTimeDefined,
                                                fmi1Real tStop) {
    if (!fmu_allowed(INST, "fmiInitializeSlave", ST_INSTANTIATED)) return fmi1Error;
    if (fmu_setup_experiment(INST, "fmiInitializeSlave", false, 0.0, tStart, StopTimeDefined != fmi1False,
                             tStop) != FMU_OK) {
        return fmi1Error;
    }
    if (fmu_enter_initialization(INST, "fmiInitializeSlave") != FMU_OK) return fmi1Error;
    return (fmi1Status)fmu_exit_initialization(INST, "fmiInitializeSlave");
}

FMI1_EXPORT fmi1Status FMI1(fmiTerminateSlave)(fmi1Component c) {
    if (!fmu_allowed(INST, "fmiTerminateSlave", ST_STEP)) return fmi1Error;
    return (fmi1Status)fmu_terminate(INST, "fmiTerminateSlave");
}

FMI1_EXPORT fmi1Status FMI1(fmiResetSlave)(fmi1Component c) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_reset(INST, "fmiResetSlave");
}

FMI1_EXPORT void FMI1(fmiFreeSlaveInstance)(fmi1Component c) { fmu_free(INST); }

FMI1_EXPORT fmi1Status FMI1(fmiSetRealInputDerivatives)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                        const fmi1Integer order[], const fmi1Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi1Status)fmu_not_supported(INST, "fmiSetRealInputDerivatives", "canInterpolateInputs = false");
}

FMI1_EXPORT fmi1Status FMI1(fmiGetRealOutputDerivatives)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                         const fmi1Integer order[], fmi1Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi1Status)fmu_not_supported(INST, "fmiGetRealOutputDerivatives", "maxOutputDerivativeOrder = 0");
}

FMI1_EXPORT fmi1Status FMI1(fmiCancelStep)(fmi1Component c) {
    return (fmi1Status)fmu_not_supported(INST, "fmiCancelStep", "doStep always completes synchronously");
}

FMI1_EXPORT fmi1Status FMI1(fmiDoStep)(fmi1Component c, fmi1Real currentCommunicationPoint,
                                       fmi1Real communicationStepSize, fmi1Boolean newStep) {
    (void)newStep;
    if (!fmu_allowed(INST, "fmiDoStep", ST_STEP)) return fmi1Error;
    return (fmi1Status)fmu_do_step(INST, "fmiDoStep", currentCommunicationPoint, communicationStepSize);
}

FMI1_EXPORT fmi1Status FMI1(fmiGetStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Status *value) {
    if (!c || s != fmi1DoStepStatus || !value) return fmi1Discard;
    *value = fmu_terminate_requested(INST) ? fmi1Discard : fmi1OK;
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetRealStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Real *value) {
    if (!c || s != fmi1LastSuccessfulTime || !value) return fmi1Discard;
    *value = INST->d.time;
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetIntegerStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi1Discard;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetBooleanStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Boolean *value) {
    (void)c; (void)s; (void)value;
    return fmi1Discard;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetStringStatus)(fmi1Component c, const fmi1StatusKind s, fmi1String *value) {
    (void)c; (void)s; (void)value;
    return fmi1Discard;
}

#else
/* ---- Model Exchange -------------------------------------------------------------------------- */

FMI1_EXPORT const char *FMI1(fmiGetModelTypesPlatform)(void) { return "standard32"; }

FMI1_EXPORT fmi1Component FMI1(fmiInstantiateModel)(fmi1String instanceName, fmi1String GUID,
                                                    fmi1CallbackFunctions functions, fmi1Boolean loggingOn) {
    return instantiate(FMU_MODEL_EXCHANGE, instanceName, GUID, functions, loggingOn);
}

FMI1_EXPORT void FMI1(fmiFreeModelInstance)(fmi1Component c) { fmu_free(INST); }

FMI1_EXPORT fmi1Status FMI1(fmiSetTime)(fmi1Component c, fmi1Real time) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_set_time(INST, "fmiSetTime", time);
}

FMI1_EXPORT fmi1Status FMI1(fmiSetContinuousStates)(fmi1Component c, const fmi1Real x[], size_t nx) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_set_continuous_states(INST, "fmiSetContinuousStates", x, nx);
}

FMI1_EXPORT fmi1Status FMI1(fmiCompletedIntegratorStep)(fmi1Component c, fmi1Boolean *callEventUpdate) {
    if (!c || !callEventUpdate) return fmi1Error;
    *callEventUpdate = fmi1False;
    return fmi1OK;
}

static void event_info(const EventInfo *event, fmi1EventInfo *info) {
    info->iterationConverged = fmi1True; /* one update per event (model.h) */
    info->stateValueReferencesChanged = fmi1False;
    info->stateValuesChanged = event->states_changed ? fmi1True : fmi1False;
    info->terminateSimulation = event->terminate ? fmi1True : fmi1False;
    info->upcomingTimeEvent = event->next_time_defined ? fmi1True : fmi1False;
    info->nextEventTime = event->next_time_defined ? event->next_time : 0.0;
}

FMI1_EXPORT fmi1Status FMI1(fmiInitialize)(fmi1Component c, fmi1Boolean toleranceControlled, fmi1Real relativeTolerance,
                                           fmi1EventInfo *eventInfo) {
    EventInfo event;
    if (!fmu_allowed(INST, "fmiInitialize", ST_INSTANTIATED)) return fmi1Error;
    if (!eventInfo) return (fmi1Status)fmu_error(INST, "fmiInitialize: eventInfo is NULL");
    if (fmu_setup_experiment(INST, "fmiInitialize", toleranceControlled != fmi1False, relativeTolerance,
                             INST->d.time, false, 0.0) != FMU_OK ||
        fmu_enter_initialization(INST, "fmiInitialize") != FMU_OK ||
        fmu_exit_initialization(INST, "fmiInitialize") != FMU_OK ||
        fmu_update_discrete_states(INST, "fmiInitialize", &event) != FMU_OK) {
        return fmi1Error;
    }
    fmu_enter_continuous_time_mode(INST, "fmiInitialize");
    event_info(&event, eventInfo);
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetDerivatives)(fmi1Component c, fmi1Real derivatives[], size_t nx) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_get_derivatives(INST, "fmiGetDerivatives", derivatives, nx);
}

FMI1_EXPORT fmi1Status FMI1(fmiGetEventIndicators)(fmi1Component c, fmi1Real eventIndicators[], size_t ni) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_get_event_indicators(INST, "fmiGetEventIndicators", eventIndicators, ni);
}

FMI1_EXPORT fmi1Status FMI1(fmiEventUpdate)(fmi1Component c, fmi1Boolean intermediateResults, fmi1EventInfo *eventInfo) {
    EventInfo event;
    (void)intermediateResults;
    if (!fmu_allowed(INST, "fmiEventUpdate", ST_CONTINUOUS_TIME)) return fmi1Error;
    if (!eventInfo) return (fmi1Status)fmu_error(INST, "fmiEventUpdate: eventInfo is NULL");
    fmu_enter_event_mode(INST, "fmiEventUpdate");
    if (fmu_update_discrete_states(INST, "fmiEventUpdate", &event) != FMU_OK) return fmi1Error;
    fmu_enter_continuous_time_mode(INST, "fmiEventUpdate");
    event_info(&event, eventInfo);
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetContinuousStates)(fmi1Component c, fmi1Real states[], size_t nx) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_get_continuous_states(INST, "fmiGetContinuousStates", states, nx);
}

FMI1_EXPORT fmi1Status FMI1(fmiGetNominalContinuousStates)(fmi1Component c, fmi1Real x_nominal[], size_t nx) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_get_nominals(INST, "fmiGetNominalContinuousStates", x_nominal, nx);
}

FMI1_EXPORT fmi1Status FMI1(fmiGetStateValueReferences)(fmi1Component c, fmi1ValueReference vrx[], size_t nx) {
    size_t i;
    if (!c || (nx > 0 && !vrx)) return fmi1Error;
    if (nx != MODEL_NX) return (fmi1Status)fmu_error(INST, "fmiGetStateValueReferences: expected nx = %d", MODEL_NX);
    for (i = 0; i < nx; i++) vrx[i] = MODEL_STATE_VRS[i];
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiTerminate)(fmi1Component c) {
    if (!c) return fmi1Error;
    return (fmi1Status)fmu_terminate(INST, "fmiTerminate");
}
#endif
