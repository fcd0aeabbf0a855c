/* The FMI-version-neutral core of the cosim FMU framework (see fmu_core.h, docs/fmus.md). */

#include "fmu_core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MESSAGE_SIZE 1024

/* A communication point may differ from the instance time by this much (relative to max(1, |t|))
 * and still be taken as equal: importers compute points as start + n * h, we store tc + h. */
#define TIME_TOLERANCE 1e-9

/* doStep refuses to take more integrator steps than this in one call. */
#define MAX_SUBSTEPS 1e9

/* Helpers that some configurations of the framework (integrator, events) do not call. */
#ifdef __GNUC__
#define MAYBE_UNUSED __attribute__((unused))
#else
#define MAYBE_UNUSED
#endif

/* -------------------------------------------------------------------------------------------- */
/* Logging                                                                                      */
/* -------------------------------------------------------------------------------------------- */

static const struct {
    const char *name;
    unsigned int bits;
} CATEGORIES[] = {
    {"logEvents", LOG_EVENTS},
    {"logStatusWarning", LOG_STATUS_WARNING},
    {"logStatusDiscard", LOG_STATUS_DISCARD},
    {"logStatusError", LOG_STATUS_ERROR},
    {"logStatusFatal", LOG_STATUS_FATAL},
    {"logAll", LOG_ALL},
};
#define N_CATEGORIES (sizeof(CATEGORIES) / sizeof(CATEGORIES[0]))

static const char *category_name(unsigned int category) {
    size_t i;
    for (i = 0; i < N_CATEGORIES; i++) {
        if (CATEGORIES[i].bits == category) return CATEGORIES[i].name;
    }
    return "logAll";
}

static void vlog(const FmuInstance *inst, FmuStatus status, unsigned int category, const char *fmt, va_list args) {
    char message[MESSAGE_SIZE];
    if (!inst || !inst->logger || !inst->logging_on || !(inst->categories & category)) return;
    vsnprintf(message, sizeof(message), fmt, args);
    inst->logger(inst, status, category_name(category), message);
}

void fmu_log(const FmuInstance *inst, FmuStatus status, unsigned int category, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vlog(inst, status, category, fmt, args);
    va_end(args);
}

FmuStatus fmu_error(FmuInstance *inst, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vlog(inst, FMU_ERROR, LOG_STATUS_ERROR, fmt, args);
    va_end(args);
    if (inst) inst->d.state = ST_ERROR;
    return FMU_ERROR;
}

FmuStatus fmu_set_debug_logging(FmuInstance *inst, const char *fn, bool logging_on,
                                size_t n_categories, const char *const categories[]) {
    size_t i, j;
    unsigned int selected = 0;
    if (n_categories > 0 && !categories) return fmu_error(inst, "%s: categories[] is NULL", fn);
    for (i = 0; i < n_categories; i++) {
        for (j = 0; j < N_CATEGORIES; j++) {
            if (categories[i] && strcmp(categories[i], CATEGORIES[j].name) == 0) break;
        }
        if (j == N_CATEGORIES) {
            return fmu_error(inst, "%s: unknown log category \"%s\" (known: logEvents, logStatusWarning, "
                             "logStatusDiscard, logStatusError, logStatusFatal, logAll)",
                             fn, categories[i] ? categories[i] : "(null)");
        }
        selected |= CATEGORIES[j].bits;
    }
    /* FMI 2.0 / 3.0: loggingOn = false switches all logging off; with loggingOn = true, no
     * categories means all of them, otherwise exactly the given ones. */
    inst->logging_on = logging_on;
    inst->categories = n_categories == 0 ? (unsigned int)LOG_ALL : selected;
    return FMU_OK;
}

/* -------------------------------------------------------------------------------------------- */
/* State machine                                                                                */
/* -------------------------------------------------------------------------------------------- */

const char *fmu_state_name(const FmuInstance *inst, FmuState state) {
    switch (state) {
    case ST_INSTANTIATED: return "Instantiated";
    case ST_INITIALIZATION: return "InitializationMode";
    case ST_EVENT: return "EventMode";
    case ST_CONTINUOUS_TIME: return "ContinuousTimeMode";
    case ST_STEP: return inst->fmi_version < 3 ? "StepComplete" : "StepMode";
    case ST_TERMINATED: return "Terminated";
    case ST_ERROR: return "Error";
    case ST_CONFIGURATION: return "ConfigurationMode";
    }
    return "Unknown";
}

bool fmu_allowed(FmuInstance *inst, const char *fn, unsigned int mask) {
    if (!inst) return false;
    if (inst->d.state & mask) return true;
    fmu_error(inst, "Illegal call sequence: %s is not allowed in state %s", fn,
              fmu_state_name(inst, inst->d.state));
    return false;
}

static void enter_state(FmuInstance *inst, const char *fn, FmuState state) {
    fmu_log(inst, FMU_OK, LOG_EVENTS, "%s: %s -> %s", fn, fmu_state_name(inst, inst->d.state),
            fmu_state_name(inst, state));
    inst->d.state = state;
}

/* -------------------------------------------------------------------------------------------- */
/* Creation                                                                                     */
/* -------------------------------------------------------------------------------------------- */

FmuInstance *fmu_alloc(size_t size) {
    return (FmuInstance *)calloc(1, size);
}

FmuStatus fmu_init(FmuInstance *inst, int fmi_version, FmuInterface interface, const char *name,
                   const char *token, bool logging_on, FmuLogger logger) {
    const char *kind = interface == FMU_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation";
    inst->fmi_version = fmi_version;
    inst->interface = interface;
    inst->logger = logger;
    inst->logging_on = logging_on;
    inst->categories = LOG_ALL;
    inst->d.state = ST_INSTANTIATED;
    if (!name || !*name) name = MODEL_IDENTIFIER_STRING;
    inst->name = (char *)malloc(strlen(name) + 1);
    if (!inst->name) return FMU_ERROR;
    strcpy(inst->name, name);
    if (!token || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        return fmu_error(inst, "%s: instantiation token \"%s\" does not match \"%s\" of this FMU",
                         fmi_version == 1 ? "fmiInstantiate" : fmi_version == 2 ? "fmi2Instantiate" : "fmi3Instantiate",
                         token ? token : "(null)", INSTANTIATION_TOKEN);
    }
    if ((interface == FMU_MODEL_EXCHANGE && !MODEL_HAS_MODEL_EXCHANGE) ||
        (interface == FMU_CO_SIMULATION && !MODEL_HAS_CO_SIMULATION)) {
        return fmu_error(inst, "%s does not support %s", MODEL_IDENTIFIER_STRING, kind);
    }
    model_set_start_values(&inst->d.v);
    inst->d.tolerance = MODEL_DEFAULT_TOLERANCE;
    inst->d.dirty = 1;
    fmu_log(inst, FMU_OK, LOG_EVENTS, "Instantiated %s (%s, FMI %d)", inst->name, kind, fmi_version);
    return FMU_OK;
}

void fmu_free(FmuInstance *inst) {
    if (!inst) return;
#if MODEL_HAS_RELEASE
    model_release(&inst->d.v);
#endif
    free(inst->name);
    free(inst);
}

/* -------------------------------------------------------------------------------------------- */
/* Fields, sizes and evaluation                                                                 */
/* -------------------------------------------------------------------------------------------- */

static void *field(FmuInstance *inst, const VariableInfo *var) {
    return (void *)((char *)&inst->d.v + var->offset);
}

static size_t element_size(VarType type) {
    switch (type) {
    case VT_FLOAT64: return sizeof(double);
    case VT_FLOAT32: return sizeof(float);
    case VT_INT8: return sizeof(int8_t);
    case VT_UINT8: return sizeof(uint8_t);
    case VT_INT16: return sizeof(int16_t);
    case VT_UINT16: return sizeof(uint16_t);
    case VT_INT32: return sizeof(int32_t);
    case VT_UINT32: return sizeof(uint32_t);
    case VT_INT64: return sizeof(int64_t);
    case VT_UINT64: return sizeof(uint64_t);
    case VT_BOOLEAN: return sizeof(FMU_BOOLEAN_TYPE);
    case VT_ENUMERATION: return sizeof(FMU_ENUMERATION_TYPE);
    case VT_STRING:
    case VT_BINARY: return 1;
    }
    return 1;
}

/* Element count of a variable now: the product of its dimensions (structural parameters included). */
static size_t variable_size(FmuInstance *inst, const VariableInfo *var) {
    size_t n = 1;
    int k;
    for (k = 0; k < var->n_dims; k++) {
        size_t extent = var->dims[k];
        if (var->dim_index[k] >= 0) extent = (size_t)*(const uint64_t *)field(inst, &MODEL_VARIABLES[var->dim_index[k]]);
        n *= extent;
    }
    return n;
}

/* Element i of a numeric field as a double (bounds checks and messages). */
MAYBE_UNUSED static double element_as_double(FmuInstance *inst, const VariableInfo *var, size_t i) {
    const void *p = field(inst, var);
    switch (var->type) {
    case VT_FLOAT64: return ((const double *)p)[i];
    case VT_FLOAT32: return (double)((const float *)p)[i];
    case VT_INT8: return (double)((const int8_t *)p)[i];
    case VT_UINT8: return (double)((const uint8_t *)p)[i];
    case VT_INT16: return (double)((const int16_t *)p)[i];
    case VT_UINT16: return (double)((const uint16_t *)p)[i];
    case VT_INT32: return (double)((const int32_t *)p)[i];
    case VT_UINT32: return (double)((const uint32_t *)p)[i];
    case VT_INT64: return (double)((const int64_t *)p)[i];
    case VT_UINT64: return (double)((const uint64_t *)p)[i];
    case VT_BOOLEAN: return ((const FMU_BOOLEAN_TYPE *)p)[i] ? 1.0 : 0.0;
    case VT_ENUMERATION: return (double)((const FMU_ENUMERATION_TYPE *)p)[i];
    default: return 0.0;
    }
}

static bool is_numeric(VarType type) {
    return type != VT_STRING && type != VT_BINARY;
}

/* Bring outputs and derivatives up to date with the inputs, parameters and states. */
static void update(FmuInstance *inst) {
    if (!inst->d.dirty) return;
    if (inst->d.state & (ST_INSTANTIATED | ST_INITIALIZATION | ST_CONFIGURATION)) model_initialize(&inst->d.v);
#if MODEL_NX > 0
    model_derivatives(&inst->d.v, inst->d.time);
#endif
    model_outputs(&inst->d.v, inst->d.time);
    inst->d.dirty = 0;
}

/* Check one parameter value against the bounds of model.yaml; log and return false if invalid. */
static bool check_value(FmuInstance *inst, const char *fn, const VariableInfo *var, double value) {
    const char *what = var->causality == CAUSALITY_INPUT ? "input" : "parameter";
    if ((var->type == VT_FLOAT64 || var->type == VT_FLOAT32) && !isfinite(value)) {
        fmu_error(inst, "%s: %s %s = %.15g is out of range: must be finite", fn, what, var->name, value);
        return false;
    }
    if ((var->checks & CHECK_GREATER_THAN) && !(value > var->greater_than)) {
        fmu_error(inst, "%s: %s %s = %.15g is out of range: must be > %.15g", fn, what, var->name, value, var->greater_than);
        return false;
    }
    if ((var->checks & CHECK_MIN) && !(value >= var->min)) {
        fmu_error(inst, "%s: %s %s = %.15g is out of range: must be >= %.15g", fn, what, var->name, value, var->min);
        return false;
    }
    if ((var->checks & CHECK_MAX) && !(value <= var->max)) {
        fmu_error(inst, "%s: %s %s = %.15g is out of range: must be <= %.15g", fn, what, var->name, value, var->max);
        return false;
    }
    return true;
}

static bool variable_valid(FmuInstance *inst, const char *fn, const VariableInfo *var) {
    size_t i, n;
    if (!is_numeric(var->type)) return true;
    n = variable_size(inst, var);
    for (i = 0; i < n; i++) {
        if (!check_value(inst, fn, var, element_as_double(inst, var, i))) return false;
    }
    return true;
}

static bool parameters_valid(FmuInstance *inst, const char *fn) {
    size_t i;
    for (i = 0; i < MODEL_N_VARIABLES; i++) {
        const VariableInfo *var = &MODEL_VARIABLES[i];
        if (var->causality != CAUSALITY_PARAMETER && var->causality != CAUSALITY_STRUCTURAL_PARAMETER) continue;
        if (!variable_valid(inst, fn, var)) return false;
    }
#if MODEL_HAS_VALIDATE
    {
        char message[MESSAGE_SIZE];
        if (model_validate(&inst->d.v, message, sizeof(message)) != 0) {
            fmu_error(inst, "%s: %s", fn, message);
            return false;
        }
    }
#endif
    return true;
}

/* -------------------------------------------------------------------------------------------- */
/* Events                                                                                       */
/* -------------------------------------------------------------------------------------------- */

#if MODEL_NZ > 0
/* Event indicators at the current states and time (derivatives and outputs evaluated first). */
static void indicators(FmuInstance *inst, double t, double z[]) {
#if MODEL_NX > 0
    model_derivatives(&inst->d.v, t);
#endif
    model_outputs(&inst->d.v, t);
    model_get_event_indicators(&inst->d.v, z);
}

/* A sign change that counts as a crossing: strictly positive to non-positive or strictly negative
 * to non-negative (an indicator that starts at exactly 0 has not crossed). */
static bool crossed(const double z0[], const double z1[]) {
    size_t j;
    for (j = 0; j < MODEL_NZ; j++) {
        if ((z0[j] > 0.0 && z1[j] <= 0.0) || (z0[j] < 0.0 && z1[j] >= 0.0)) return true;
    }
    return false;
}
#endif

/* One event: the model's update hook at the instance time. */
static void event_update(FmuInstance *inst, EventInfo *event) {
    memset(event, 0, sizeof(*event));
#if MODEL_HAS_EVENT_UPDATE
    model_event_update(&inst->d.v, inst->d.time, event);
#endif
    inst->d.next_event_defined = event->next_time_defined;
    inst->d.next_event_time = event->next_time_defined ? event->next_time : 0.0;
    if (event->terminate) inst->d.terminated = 1;
    inst->d.dirty = 1;
    fmu_log(inst, FMU_OK, LOG_EVENTS, "event at t = %.16g%s%s", inst->d.time,
            event->terminate ? ": the model asks to terminate" : "",
            event->next_time_defined ? " (next time event scheduled)" : "");
#if MODEL_NZ > 0
    indicators(inst, inst->d.time, inst->d.z_previous);
#endif
}

/* -------------------------------------------------------------------------------------------- */
/* Life cycle                                                                                   */
/* -------------------------------------------------------------------------------------------- */

FmuStatus fmu_setup_experiment(FmuInstance *inst, const char *fn, bool tolerance_defined, double tolerance,
                               double start_time, bool stop_time_defined, double stop_time) {
    if (!isfinite(start_time)) return fmu_error(inst, "%s: startTime = %g must be finite", fn, start_time);
    if (stop_time_defined && !isfinite(stop_time)) {
        return fmu_error(inst, "%s: stopTime = %g must be finite (or not defined)", fn, stop_time);
    }
    if (tolerance_defined && !(isfinite(tolerance) && tolerance > 0.0)) {
        return fmu_error(inst, "%s: tolerance = %g must be a finite number > 0 (or not defined)", fn, tolerance);
    }
    inst->d.start_time = start_time;
    inst->d.time = start_time;
    inst->d.stop_time_defined = stop_time_defined;
    inst->d.stop_time = stop_time_defined ? stop_time : 0.0;
    inst->d.tolerance_defined = tolerance_defined;
    inst->d.tolerance = tolerance_defined ? tolerance : MODEL_DEFAULT_TOLERANCE;
    return FMU_OK;
}

FmuStatus fmu_enter_initialization(FmuInstance *inst, const char *fn) {
    if (inst->d.stop_time_defined && inst->d.stop_time < inst->d.start_time) {
        return fmu_error(inst, "%s: stopTime = %.16g is before startTime = %.16g", fn, inst->d.stop_time,
                         inst->d.start_time);
    }
    enter_state(inst, fn, ST_INITIALIZATION);
    inst->d.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_exit_initialization(FmuInstance *inst, const char *fn) {
    if (!parameters_valid(inst, fn)) return FMU_ERROR;
    inst->d.dirty = 1;
    update(inst); /* still in InitializationMode: computes the initial states */
    if (inst->interface == FMU_CO_SIMULATION) {
        enter_state(inst, fn, ST_STEP);
#if MODEL_HAS_EVENT_UPDATE || MODEL_NZ > 0
        {
            EventInfo event; /* the initial event: Co-Simulation handles its events inside doStep */
            event_update(inst, &event);
            update(inst);
        }
#endif
    } else {
        enter_state(inst, fn, ST_EVENT);
    }
    return FMU_OK;
}

FmuStatus fmu_enter_configuration(FmuInstance *inst, const char *fn) {
    enter_state(inst, fn, ST_CONFIGURATION);
    return FMU_OK;
}

FmuStatus fmu_exit_configuration(FmuInstance *inst, const char *fn) {
    size_t i;
    for (i = 0; i < MODEL_N_VARIABLES; i++) {
        const VariableInfo *var = &MODEL_VARIABLES[i];
        if (var->causality == CAUSALITY_STRUCTURAL_PARAMETER && !variable_valid(inst, fn, var)) return FMU_ERROR;
    }
    enter_state(inst, fn, ST_INSTANTIATED);
    inst->d.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_terminate(FmuInstance *inst, const char *fn) {
    update(inst);
    enter_state(inst, fn, ST_TERMINATED);
    return FMU_OK;
}

FmuStatus fmu_reset(FmuInstance *inst, const char *fn) {
    enter_state(inst, fn, ST_INSTANTIATED);
    memset(&inst->d, 0, sizeof(inst->d));
    inst->d.state = ST_INSTANTIATED;
    inst->d.tolerance = MODEL_DEFAULT_TOLERANCE;
    model_set_start_values(&inst->d.v);
    inst->d.dirty = 1;
    return FMU_OK;
}

/* -------------------------------------------------------------------------------------------- */
/* Values                                                                                       */
/* -------------------------------------------------------------------------------------------- */

static const char *causality_name(Causality c) {
    switch (c) {
    case CAUSALITY_PARAMETER: return "parameter";
    case CAUSALITY_CALCULATED_PARAMETER: return "calculatedParameter";
    case CAUSALITY_INPUT: return "input";
    case CAUSALITY_OUTPUT: return "output";
    case CAUSALITY_LOCAL: return "local";
    case CAUSALITY_INDEPENDENT: return "independent";
    case CAUSALITY_STRUCTURAL_PARAMETER: return "structuralParameter";
    }
    return "?";
}

static const char *variability_name(Variability v) {
    switch (v) {
    case VARIABILITY_CONSTANT: return "constant";
    case VARIABILITY_FIXED: return "fixed";
    case VARIABILITY_TUNABLE: return "tunable";
    case VARIABILITY_DISCRETE: return "discrete";
    case VARIABILITY_CONTINUOUS: return "continuous";
    }
    return "?";
}

static const char *type_name(const FmuInstance *inst, VarType type) {
    static const char *const FMI3[] = {"Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32",
                                       "UInt32", "Int64", "UInt64", "Boolean", "String", "Binary", "Enumeration"};
    if (inst->fmi_version < 3) {
        switch (type) {
        case VT_FLOAT64: return "Real";
        case VT_INT32: return "Integer";
        default: break;
        }
    }
    return (size_t)type < sizeof(FMI3) / sizeof(FMI3[0]) ? FMI3[type] : "?";
}

/* May `var` be set in the current state? (FMI 2.0 section 3.2.3 / 4.2.4, FMI 3.0 section 2.3) */
static bool settable(const FmuInstance *inst, const VariableInfo *var) {
    bool input = var->causality == CAUSALITY_INPUT;
    bool tunable = var->causality == CAUSALITY_PARAMETER && var->variability == VARIABILITY_TUNABLE;
    if (var->variability == VARIABILITY_CONSTANT || var->causality == CAUSALITY_INDEPENDENT) return false;
    if (var->causality == CAUSALITY_STRUCTURAL_PARAMETER) return inst->d.state == ST_CONFIGURATION;
    switch (inst->d.state) {
    case ST_INSTANTIATED: return input || var->initial == INITIAL_EXACT || var->initial == INITIAL_APPROX;
    case ST_INITIALIZATION: return input || var->initial == INITIAL_EXACT;
    case ST_EVENT:
    case ST_STEP: return input || tunable;
    /* FMI 1.0 has no Event Mode: discrete inputs and tunable parameters are set in continuous time */
    case ST_CONTINUOUS_TIME: return inst->fmi_version == 1 ? input || tunable
                                                            : input && var->variability == VARIABILITY_CONTINUOUS;
    default: return false;
    }
}

static bool type_matches(const FmuInstance *inst, const VariableInfo *var, VarType type) {
    if (var->type == type) return true;
    /* FMI 2.0 accesses enumerations with the Integer functions, FMI 3.0 with the Int64 ones */
    return var->type == VT_ENUMERATION && type == (inst->fmi_version < 3 ? VT_INT32 : VT_INT64);
}

static const VariableInfo *lookup(FmuInstance *inst, const char *fn, unsigned int vr, VarType type) {
    const VariableInfo *var = model_variable(vr);
    if (!var) {
        fmu_error(inst, "%s: unknown value reference %u", fn, vr);
        return NULL;
    }
    if (!type_matches(inst, var, type)) {
        fmu_error(inst, "%s: variable %s (value reference %u) is of type %s, not %s", fn, var->name, vr,
                  type_name(inst, var->type), type_name(inst, type));
        return NULL;
    }
    return var;
}

static const VariableInfo *lookup_for_set(FmuInstance *inst, const char *fn, unsigned int vr, VarType type) {
    const VariableInfo *var = lookup(inst, fn, vr, type);
    if (var && !settable(inst, var)) {
        fmu_error(inst, "%s: variable %s (value reference %u, causality %s, variability %s) cannot be set in state %s",
                  fn, var->name, vr, causality_name(var->causality), variability_name(var->variability),
                  fmu_state_name(inst, inst->d.state));
        return NULL;
    }
    return var;
}

static FmuStatus check_arrays(FmuInstance *inst, const char *fn, const void *vr, size_t nvr, const void *values) {
    if (nvr > 0 && !vr) return fmu_error(inst, "%s: valueReferences[] is NULL", fn);
    if (nvr > 0 && !values) return fmu_error(inst, "%s: values[] is NULL", fn);
    return FMU_OK;
}

/* Look up every value reference and check that their sizes add up to n_values ((size_t)-1: one
 * value per reference, FMI 2.0). Returns the total, or (size_t)-1 after logging an error. */
static size_t total_size(FmuInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t nvr,
                         size_t n_values, bool for_set) {
    size_t i, total = 0;
    for (i = 0; i < nvr; i++) {
        const VariableInfo *var = for_set ? lookup_for_set(inst, fn, vr[i], type) : lookup(inst, fn, vr[i], type);
        if (!var) return (size_t)-1;
        total += variable_size(inst, var);
    }
    if (n_values == (size_t)-1 ? total != nvr : total != n_values) {
        fmu_error(inst, "%s: wrong number of values: expected nValues = %lu (the sizes of the %lu variables) but got %lu",
                  fn, (unsigned long)total, (unsigned long)nvr, (unsigned long)(n_values == (size_t)-1 ? nvr : n_values));
        return (size_t)-1;
    }
    return total;
}

FmuStatus fmu_get_values(FmuInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t nvr,
                         void *values, size_t n_values) {
    size_t i, k = 0, esize = element_size(type);
    if (check_arrays(inst, fn, vr, nvr, values) != FMU_OK) return FMU_ERROR;
    if (total_size(inst, fn, type, vr, nvr, n_values, false) == (size_t)-1) return FMU_ERROR;
    update(inst);
    for (i = 0; i < nvr; i++) {
        const VariableInfo *var = model_variable(vr[i]);
        size_t n = variable_size(inst, var);
        if (var->causality == CAUSALITY_INDEPENDENT) {
            ((double *)values)[k] = inst->d.time;
        } else {
            memcpy((char *)values + k * esize, field(inst, var), n * esize);
        }
        k += n;
    }
#if MODEL_HAS_FAULTS
    {
        /* A deliberately broken FMU (tests): write past the values the importer gave room for. */
        size_t extra = 0;
        for (i = 0; i < nvr; i++) extra += model_fault_overrun(&inst->d.v, vr[i]);
        for (i = 0; i < extra; i++) memset((char *)values + (k + i) * esize, 0x5A, esize);
    }
#endif
    return FMU_OK;
}

/* After initialization a tunable parameter is checked as soon as it is set; a structural parameter
 * is checked when Configuration Mode ends. */
static bool check_on_set(FmuInstance *inst, const char *fn, const VariableInfo *var) {
    if (var->causality != CAUSALITY_PARAMETER) return true;
    if (inst->d.state & (ST_INSTANTIATED | ST_INITIALIZATION)) return true; /* checked at exit */
    return variable_valid(inst, fn, var);
}

FmuStatus fmu_set_values(FmuInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t nvr,
                         const void *values, size_t n_values) {
    size_t i, j, k = 0, esize = element_size(type);
    if (check_arrays(inst, fn, vr, nvr, values) != FMU_OK) return FMU_ERROR;
    if (total_size(inst, fn, type, vr, nvr, n_values, true) == (size_t)-1) return FMU_ERROR;
    for (i = 0; i < nvr; i++) {
        const VariableInfo *var = model_variable(vr[i]);
        size_t n = variable_size(inst, var);
        void *target = field(inst, var);
        if (var->causality == CAUSALITY_PARAMETER && !(inst->d.state & (ST_INSTANTIATED | ST_INITIALIZATION))) {
            /* a tunable parameter: validate the new values before they replace the old ones */
            unsigned char saved[sizeof(ModelVariables)];
            memcpy(saved, &inst->d.v, sizeof(ModelVariables));
            memcpy(target, (const char *)values + k * esize, n * esize);
            if (!check_on_set(inst, fn, var)) {
                memcpy(&inst->d.v, saved, sizeof(ModelVariables));
                return FMU_ERROR;
            }
        } else {
            memcpy(target, (const char *)values + k * esize, n * esize);
        }
        if (var->type == VT_BOOLEAN) {
            FMU_BOOLEAN_TYPE *b = (FMU_BOOLEAN_TYPE *)target;
            for (j = 0; j < n; j++) b[j] = b[j] ? 1 : 0;
        }
        k += n;
    }
    if (nvr > 0) inst->d.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_get_strings(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                          const char *values[], size_t n_values) {
    size_t i;
    if (check_arrays(inst, fn, vr, nvr, values) != FMU_OK) return FMU_ERROR;
    if (total_size(inst, fn, VT_STRING, vr, nvr, n_values, false) == (size_t)-1) return FMU_ERROR;
    update(inst);
    for (i = 0; i < nvr; i++) values[i] = (const char *)field(inst, model_variable(vr[i]));
    return FMU_OK;
}

FmuStatus fmu_set_strings(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                          const char *const values[], size_t n_values) {
    size_t i;
    if (check_arrays(inst, fn, vr, nvr, values) != FMU_OK) return FMU_ERROR;
    if (total_size(inst, fn, VT_STRING, vr, nvr, n_values, true) == (size_t)-1) return FMU_ERROR;
    for (i = 0; i < nvr; i++) {
        const VariableInfo *var = model_variable(vr[i]);
        size_t length;
        if (!values[i]) return fmu_error(inst, "%s: values[%lu] of %s is NULL", fn, (unsigned long)i, var->name);
        length = strlen(values[i]);
        if (length > var->capacity) {
            return fmu_error(inst, "%s: the value of %s has %lu bytes, more than its capacity of %lu bytes", fn,
                             var->name, (unsigned long)length, (unsigned long)var->capacity);
        }
        memcpy(field(inst, var), values[i], length + 1);
    }
    if (nvr > 0) inst->d.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_get_binaries(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                           size_t sizes[], const unsigned char *values[], size_t n_values) {
    size_t i;
    if (check_arrays(inst, fn, vr, nvr, values) != FMU_OK) return FMU_ERROR;
    if (nvr > 0 && !sizes) return fmu_error(inst, "%s: valueSizes[] is NULL", fn);
    if (total_size(inst, fn, VT_BINARY, vr, nvr, n_values, false) == (size_t)-1) return FMU_ERROR;
    update(inst);
    for (i = 0; i < nvr; i++) {
        const VariableInfo *var = model_variable(vr[i]);
        values[i] = (const unsigned char *)field(inst, var);
        sizes[i] = *(const size_t *)(const void *)((const char *)&inst->d.v + var->size_offset);
    }
    return FMU_OK;
}

FmuStatus fmu_set_binaries(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                           const size_t sizes[], const unsigned char *const values[], size_t n_values) {
    size_t i;
    if (check_arrays(inst, fn, vr, nvr, values) != FMU_OK) return FMU_ERROR;
    if (nvr > 0 && !sizes) return fmu_error(inst, "%s: valueSizes[] is NULL", fn);
    if (total_size(inst, fn, VT_BINARY, vr, nvr, n_values, true) == (size_t)-1) return FMU_ERROR;
    for (i = 0; i < nvr; i++) {
        const VariableInfo *var = model_variable(vr[i]);
        if (sizes[i] > var->capacity) {
            return fmu_error(inst, "%s: the value of %s has %lu bytes, more than its capacity of %lu bytes", fn,
                             var->name, (unsigned long)sizes[i], (unsigned long)var->capacity);
        }
        if (sizes[i] > 0 && !values[i]) return fmu_error(inst, "%s: values[%lu] of %s is NULL", fn, (unsigned long)i, var->name);
        if (sizes[i] > 0) memcpy(field(inst, var), values[i], sizes[i]);
        *(size_t *)(void *)((char *)&inst->d.v + var->size_offset) = sizes[i];
    }
    if (nvr > 0) inst->d.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_not_supported(FmuInstance *inst, const char *fn, const char *why) {
    return fmu_error(inst, "%s is not supported by %s: %s", fn, MODEL_IDENTIFIER_STRING, why);
}

FmuStatus fmu_no_clocks(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr) {
    const VariableInfo *var;
    if (nvr == 0) return FMU_OK;
    if (!vr) return fmu_error(inst, "%s: valueReferences[] is NULL", fn);
    var = model_variable(vr[0]);
    if (!var) return fmu_error(inst, "%s: unknown value reference %u", fn, vr[0]);
    return fmu_error(inst, "%s: variable %s (value reference %u) is of type %s, not Clock", fn, var->name, vr[0],
                     type_name(inst, var->type));
}

/* -------------------------------------------------------------------------------------------- */
/* Co-Simulation: the integrators                                                               */
/* -------------------------------------------------------------------------------------------- */

#if MODEL_NX > 0
/* One classical Runge-Kutta step of length dt from time t; inputs are held constant. */
MAYBE_UNUSED static void rk4_step(ModelVariables *m, double t, double dt) {
    double x0[MODEL_NX], xt[MODEL_NX], k1[MODEL_NX], k2[MODEL_NX], k3[MODEL_NX], k4[MODEL_NX];
    size_t j;
    model_get_states(m, x0);
    model_derivatives(m, t);
    model_get_derivatives(m, k1);
    for (j = 0; j < MODEL_NX; j++) xt[j] = x0[j] + 0.5 * dt * k1[j];
    model_set_states(m, xt);
    model_derivatives(m, t + 0.5 * dt);
    model_get_derivatives(m, k2);
    for (j = 0; j < MODEL_NX; j++) xt[j] = x0[j] + 0.5 * dt * k2[j];
    model_set_states(m, xt);
    model_derivatives(m, t + 0.5 * dt);
    model_get_derivatives(m, k3);
    for (j = 0; j < MODEL_NX; j++) xt[j] = x0[j] + dt * k3[j];
    model_set_states(m, xt);
    model_derivatives(m, t + dt);
    model_get_derivatives(m, k4);
    for (j = 0; j < MODEL_NX; j++) xt[j] = x0[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    model_set_states(m, xt);
}

#if MODEL_INTEGRATOR_RK45
/* Dormand-Prince 5(4): one trial step of length dt from the current states; writes the 5th-order
 * solution to x5 and returns the error norm max_j |x5 - x4| / (atol + rtol max(|x0|, |x5|)) with
 * atol = rtol (states of order one). The states are left at x0. */
static double dopri_trial(ModelVariables *m, double t, double dt, double rtol, double x5[]) {
    static const double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
    static const double a21 = 1.0 / 5;
    static const double a31 = 3.0 / 40, a32 = 9.0 / 40;
    static const double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
    static const double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729;
    static const double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
                        a65 = -5103.0 / 18656;
    static const double b1 = 35.0 / 384, b3 = 500.0 / 1113, b4 = 125.0 / 192, b5 = -2187.0 / 6784, b6 = 11.0 / 84;
    static const double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
                        e6 = 22.0 / 525, e7 = -1.0 / 40;
    double x0[MODEL_NX], xt[MODEL_NX], k1[MODEL_NX], k2[MODEL_NX], k3[MODEL_NX], k4[MODEL_NX], k5[MODEL_NX],
        k6[MODEL_NX], k7[MODEL_NX], err = 0.0;
    size_t j;
    model_get_states(m, x0);
#define STAGE(K, C, EXPR)                                                   \
    for (j = 0; j < MODEL_NX; j++) xt[j] = x0[j] + dt * (EXPR);            \
    model_set_states(m, xt);                                                \
    model_derivatives(m, t + (C) * dt);                                     \
    model_get_derivatives(m, K);
    model_derivatives(m, t);
    model_get_derivatives(m, k1);
    STAGE(k2, c2, a21 * k1[j])
    STAGE(k3, c3, a31 * k1[j] + a32 * k2[j])
    STAGE(k4, c4, a41 * k1[j] + a42 * k2[j] + a43 * k3[j])
    STAGE(k5, c5, a51 * k1[j] + a52 * k2[j] + a53 * k3[j] + a54 * k4[j])
    STAGE(k6, 1.0, a61 * k1[j] + a62 * k2[j] + a63 * k3[j] + a64 * k4[j] + a65 * k5[j])
    for (j = 0; j < MODEL_NX; j++) x5[j] = x0[j] + dt * (b1 * k1[j] + b3 * k3[j] + b4 * k4[j] + b5 * k5[j] + b6 * k6[j]);
    model_set_states(m, x5);
    model_derivatives(m, t + dt);
    model_get_derivatives(m, k7);
#undef STAGE
    for (j = 0; j < MODEL_NX; j++) {
        double e = dt * (e1 * k1[j] + e3 * k3[j] + e4 * k4[j] + e5 * k5[j] + e6 * k6[j] + e7 * k7[j]);
        double scale = rtol + rtol * fmax(fabs(x0[j]), fabs(x5[j]));
        err = fmax(err, fabs(e) / scale);
    }
    model_set_states(m, x0);
    return err;
}

/* Integrate adaptively from t to t_end (inputs held); the last step ends exactly on t_end. The
 * step size proposal is kept between calls (inst->d.step_guess); integrator_step caps it. */
static FmuStatus rk45_advance(FmuInstance *inst, const char *fn, double t, double t_end) {
    ModelVariables *m = &inst->d.v;
    double rtol = inst->d.tolerance, max_step = m->integrator_step, x5[MODEL_NX];
    double h = inst->d.step_guess > 0.0 ? inst->d.step_guess : fmin(max_step, 1e-3 * fmax(t_end - t, 1e-12));
    unsigned long tries = 0;
    while (t_end - t > 1e-12 * fmax(1.0, fabs(t_end))) {
        double dt = fmin(fmin(h, max_step), t_end - t), err, factor;
        if (t_end - (t + dt) <= 1e-12 * fmax(1.0, fabs(t_end))) dt = t_end - t;
        err = dopri_trial(m, t, dt, rtol, x5);
        factor = err == 0.0 ? 5.0 : fmin(5.0, fmax(0.2, 0.9 * pow(err, -0.2)));
        if (!isfinite(err)) factor = 0.2;
        if (err <= 1.0) {
            model_set_states(m, x5);
            t = (t_end - (t + dt) <= 1e-12 * fmax(1.0, fabs(t_end))) ? t_end : t + dt;
            if (dt >= h * (1.0 - 1e-9)) h = dt * factor; /* a step shortened to hit t_end keeps its proposal */
        } else {
            h = dt * factor;
        }
        if (++tries > (unsigned long)MAX_SUBSTEPS || !(h > 1e-14 * fmax(1.0, fabs(t)))) {
            return fmu_error(inst, "%s: the adaptive integrator cannot meet the tolerance %g at t = %.16g "
                             "(step size %g)", fn, rtol, t, h);
        }
    }
    inst->d.step_guess = fmin(h, max_step);
    return FMU_OK;
}
#endif

/* Integrate with fixed RK4 substeps over [tc, tc + h]: substep i starts at tc + i * step (never
 * accumulated) and the last one is shortened (or, within 1e-9 of a step, stretched) so that it
 * ends exactly at tc + h. */
MAYBE_UNUSED static FmuStatus rk4_advance(FmuInstance *inst, const char *fn, double tc, double h) {
    double step = inst->d.v.integrator_step;
    double ratio = h / step;
    unsigned long i, n;
    if (ratio > MAX_SUBSTEPS) {
        return fmu_error(inst, "%s: communicationStepSize / integrator_step = %g / %g needs more than %g substeps",
                         fn, h, step, MAX_SUBSTEPS);
    }
    n = ratio <= 1.0 ? 1UL : (unsigned long)ceil(ratio - 1e-9);
    for (i = 0; i < n; i++) {
        double t0 = tc + (double)i * step;
        double t1 = i + 1 == n ? tc + h : tc + (double)(i + 1) * step;
        rk4_step(&inst->d.v, t0, t1 - t0);
    }
    return FMU_OK;
}

MAYBE_UNUSED static FmuStatus advance(FmuInstance *inst, const char *fn, double t0, double t1) {
#if MODEL_INTEGRATOR_RK45
    return rk45_advance(inst, fn, t0, t1);
#else
    return rk4_advance(inst, fn, t0, t1 - t0);
#endif
}

#if MODEL_NZ > 0 && !MODEL_INTEGRATOR_RK45
/* RK4 over [t0, t1] in substeps; after each substep the event indicators are compared with those
 * of the previous point, and at a crossing the event time is found by bisection (each trial
 * integrates one RK4 step from the substep's start) to 1e-12 relative. Returns in *reached the
 * time where integration stopped: t1, or the time of the first state event (*state_event). */
static FmuStatus rk4_advance_with_events(FmuInstance *inst, const char *fn, double t0, double t1, double *reached,
                                         bool *state_event) {
    ModelVariables *m = &inst->d.v;
    double step = m->integrator_step, ratio = (t1 - t0) / step, x0[MODEL_NX], z[MODEL_NZ];
    unsigned long i, n;
    *state_event = false;
    if (ratio > MAX_SUBSTEPS) {
        return fmu_error(inst, "%s: the step / integrator_step = %g / %g needs more than %g substeps", fn,
                         t1 - t0, step, MAX_SUBSTEPS);
    }
    n = ratio <= 1.0 ? 1UL : (unsigned long)ceil(ratio - 1e-9);
    for (i = 0; i < n; i++) {
        double a = t0 + (double)i * step, b = i + 1 == n ? t1 : t0 + (double)(i + 1) * step;
        model_get_states(m, x0);
        rk4_step(m, a, b - a);
        indicators(inst, b, z);
        if (crossed(inst->d.z_previous, z)) {
            double lo = a, hi = b;
            int k;
            for (k = 0; k < 200 && hi - lo > 1e-12 * fmax(1.0, fabs(hi)); k++) {
                double mid = 0.5 * (lo + hi);
                model_set_states(m, x0);
                rk4_step(m, a, mid - a);
                indicators(inst, mid, z);
                if (crossed(inst->d.z_previous, z)) hi = mid; else lo = mid;
            }
            model_set_states(m, x0);
            rk4_step(m, a, hi - a);
            *reached = hi;
            *state_event = true;
            return FMU_OK;
        }
        memcpy(inst->d.z_previous, z, sizeof(z));
    }
    *reached = t1;
    return FMU_OK;
}
#endif

/* Integrate [tc, t_end], stopping at time events and state events to run the model's event
 * update; stops early (with *terminated) when the model asks to terminate. */
static FmuStatus integrate(FmuInstance *inst, const char *fn, double tc, double t_end, bool *terminated) {
#if MODEL_HAS_EVENT_UPDATE || MODEL_NZ > 0
    double t = tc, tol = TIME_TOLERANCE * fmax(1.0, fabs(t_end));
    *terminated = false;
#if MODEL_NZ > 0
    indicators(inst, tc, inst->d.z_previous); /* the inputs may have changed since the last step */
#endif
    while (t_end - t > tol) {
        double target = t_end, reached = t_end;
        bool time_event = false, state_event = false;
        EventInfo event;
        if (inst->d.next_event_defined && inst->d.next_event_time <= t_end + tol) {
            target = inst->d.next_event_time > t + tol ? inst->d.next_event_time : t;
            time_event = true;
        }
        if (target > t) {
#if MODEL_NZ > 0 && !MODEL_INTEGRATOR_RK45
            if (rk4_advance_with_events(inst, fn, t, target, &reached, &state_event) != FMU_OK) return FMU_ERROR;
#else
            if (advance(inst, fn, t, target) != FMU_OK) return FMU_ERROR;
            reached = target;
#endif
        } else {
            reached = t;
        }
        if (t_end - reached <= tol && !state_event) reached = t_end;
        t = reached;
        inst->d.time = t;
        inst->d.dirty = 1;
        if (state_event || (time_event && fabs(t - target) <= tol)) {
            event_update(inst, &event);
            if (event.terminate) {
                *terminated = true;
                return FMU_OK;
            }
            if (inst->d.next_event_defined && inst->d.next_event_time <= t + tol) {
                fmu_log(inst, FMU_WARNING, LOG_STATUS_WARNING, "%s: the next time event %.16g is not after the "
                        "current time %.16g: ignored", fn, inst->d.next_event_time, t);
                inst->d.next_event_defined = 0;
            }
        }
    }
    inst->d.time = t_end;
    return FMU_OK;
#else
    *terminated = false;
    if (advance(inst, fn, tc, t_end) != FMU_OK) return FMU_ERROR;
    inst->d.time = t_end;
    return FMU_OK;
#endif
}
#endif

bool fmu_terminate_requested(const FmuInstance *inst) {
    return inst->d.terminated != 0;
}

FmuStatus fmu_do_step(FmuInstance *inst, const char *fn, double tc, double h) {
    double tol = TIME_TOLERANCE * fmax(1.0, fabs(inst->d.time));
    bool terminated = false;
    if (!isfinite(h)) return fmu_error(inst, "%s: communicationStepSize = %g must be finite", fn, h);
    if (!(h > 0.0)) return fmu_error(inst, "%s: communicationStepSize = %g must be > 0", fn, h);
    /* Written so that NaN fails: NaN compares false with everything. */
    if (!isfinite(tc) || !(fabs(tc - inst->d.time) <= tol)) {
        return fmu_error(inst, "%s: currentCommunicationPoint = %.16g does not match the current time %.16g",
                         fn, tc, inst->d.time);
    }
    if (inst->d.stop_time_defined && tc + h > inst->d.stop_time + tol) {
        return fmu_error(inst, "%s: cannot step past stopTime: currentCommunicationPoint + communicationStepSize "
                         "= %.16g > stopTime = %.16g", fn, tc + h, inst->d.stop_time);
    }
    if (inst->d.terminated) {
        return fmu_error(inst, "%s: the model asked to terminate at t = %.16g; it cannot step on", fn, inst->d.time);
    }
#if MODEL_NX > 0
    if (integrate(inst, fn, tc, tc + h, &terminated) != FMU_OK) return FMU_ERROR;
#endif
#if MODEL_HAS_STEP_UPDATE
    model_step(&inst->d.v, tc, h);
    inst->d.time = tc + h;
#endif
    inst->d.dirty = 1;
    if (terminated) {
        fmu_log(inst, FMU_DISCARD, LOG_STATUS_DISCARD, "%s: the model asks to terminate at t = %.16g", fn,
                inst->d.time);
        return FMU_DISCARD;
    }
#if MODEL_HAS_CHECK
    {
        char message[MESSAGE_SIZE];
        int verdict = model_check(&inst->d.v, inst->d.time, message, sizeof(message));
        if (verdict == MODEL_CHECK_WARNING) {
            fmu_log(inst, FMU_WARNING, LOG_STATUS_WARNING, "%s: at t = %.16g: %s", fn, inst->d.time, message);
        } else if (verdict != 0) {
            return fmu_error(inst, "%s: at t = %.16g: %s", fn, inst->d.time, message);
        }
    }
#endif
    return FMU_OK;
}

/* -------------------------------------------------------------------------------------------- */
/* Model Exchange                                                                               */
/* -------------------------------------------------------------------------------------------- */

static FmuStatus check_nx(FmuInstance *inst, const char *fn, const char *what, const void *array, size_t n, size_t expected) {
    if (n != expected) {
        return fmu_error(inst, "%s: wrong number of values: expected %s = %lu but got %lu", fn, what,
                         (unsigned long)expected, (unsigned long)n);
    }
    if (n > 0 && !array) return fmu_error(inst, "%s: array argument is NULL", fn);
    return FMU_OK;
}

FmuStatus fmu_set_time(FmuInstance *inst, const char *fn, double time) {
    if (!isfinite(time)) return fmu_error(inst, "%s: time = %g must be finite", fn, time);
    inst->d.time = time;
    inst->d.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_set_continuous_states(FmuInstance *inst, const char *fn, const double x[], size_t nx) {
    if (check_nx(inst, fn, "nx", x, nx, MODEL_NX) != FMU_OK) return FMU_ERROR;
#if MODEL_NX > 0
    model_set_states(&inst->d.v, x);
#endif
    inst->d.dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_get_continuous_states(FmuInstance *inst, const char *fn, double x[], size_t nx) {
    if (check_nx(inst, fn, "nx", x, nx, MODEL_NX) != FMU_OK) return FMU_ERROR;
    update(inst);
#if MODEL_NX > 0
    model_get_states(&inst->d.v, x);
#endif
    return FMU_OK;
}

FmuStatus fmu_get_derivatives(FmuInstance *inst, const char *fn, double dx[], size_t nx) {
    if (check_nx(inst, fn, "nx", dx, nx, MODEL_NX) != FMU_OK) return FMU_ERROR;
    update(inst);
#if MODEL_NX > 0
    model_get_derivatives(&inst->d.v, dx);
#endif
    return FMU_OK;
}

FmuStatus fmu_get_nominals(FmuInstance *inst, const char *fn, double nominals[], size_t nx) {
    size_t i;
    if (check_nx(inst, fn, "nx", nominals, nx, MODEL_NX) != FMU_OK) return FMU_ERROR;
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return FMU_OK;
}

FmuStatus fmu_get_event_indicators(FmuInstance *inst, const char *fn, double z[], size_t nz) {
    if (check_nx(inst, fn, "nz", z, nz, MODEL_NZ) != FMU_OK) return FMU_ERROR;
#if MODEL_NZ > 0
    update(inst);
    model_get_event_indicators(&inst->d.v, z);
#endif
    return FMU_OK;
}

void fmu_enter_event_mode(FmuInstance *inst, const char *fn) {
    enter_state(inst, fn, ST_EVENT);
}

void fmu_enter_continuous_time_mode(FmuInstance *inst, const char *fn) {
    enter_state(inst, fn, ST_CONTINUOUS_TIME);
}

FmuStatus fmu_update_discrete_states(FmuInstance *inst, const char *fn, EventInfo *event) {
    (void)fn;
    update(inst);
    event_update(inst, event);
    return FMU_OK;
}

/* -------------------------------------------------------------------------------------------- */
/* FMU state snapshots and their serialised form                                                */
/* -------------------------------------------------------------------------------------------- */

#define SNAPSHOT_MAGIC 0x636f7331u /* "cos1" */
#define SERIAL_MAGIC "cosimFMU"
#define SERIAL_FORMAT 1u
#define TOKEN_SIZE 48

typedef struct {
    unsigned int magic;
    int fmi_version;
    FmuInterface interface;
    FmuData d;
} Snapshot;

typedef struct {
    char magic[8];
    unsigned int format;
    unsigned int fmi_version;
    unsigned int interface;
    unsigned int data_size;
    char token[TOKEN_SIZE];
} SerialHeader;

static const Snapshot *valid_snapshot(FmuInstance *inst, const char *fn, const void *state) {
    const Snapshot *s = (const Snapshot *)state;
    if (!s) {
        fmu_error(inst, "%s: FMU state is NULL", fn);
        return NULL;
    }
    if (s->magic != SNAPSHOT_MAGIC || s->fmi_version != inst->fmi_version) {
        fmu_error(inst, "%s: the FMU state was not created by this FMU", fn);
        return NULL;
    }
    if (s->interface != inst->interface) {
        fmu_error(inst, "%s: the FMU state was taken from a %s instance, this is a %s instance", fn,
                  s->interface == FMU_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation",
                  inst->interface == FMU_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation");
        return NULL;
    }
    return s;
}

FmuStatus fmu_get_state(FmuInstance *inst, const char *fn, void **state) {
    Snapshot *s;
#if !MODEL_HAS_FMU_STATE
    (void)state;
    return fmu_error(inst, "%s: this FMU cannot save its state (canGetAndSetFMUstate is false: part of its "
                     "state lives outside the model variables)", fn);
#endif
    if (!state) return fmu_error(inst, "%s: FMUstate pointer is NULL", fn);
    s = (Snapshot *)*state;
    if (s && !valid_snapshot(inst, fn, s)) return FMU_ERROR;
    if (!s) s = (Snapshot *)calloc(1, sizeof(Snapshot));
    if (!s) return fmu_error(inst, "%s: out of memory", fn);
    s->magic = SNAPSHOT_MAGIC;
    s->fmi_version = inst->fmi_version;
    s->interface = inst->interface;
    s->d = inst->d;
    *state = s;
    return FMU_OK;
}

FmuStatus fmu_set_state(FmuInstance *inst, const char *fn, const void *state) {
    const Snapshot *s = valid_snapshot(inst, fn, state);
    if (!s) return FMU_ERROR;
    fmu_log(inst, FMU_OK, LOG_EVENTS, "%s: restoring state %s at t = %.16g", fn, fmu_state_name(inst, s->d.state),
            s->d.time);
    inst->d = s->d;
    return FMU_OK;
}

FmuStatus fmu_free_state(FmuInstance *inst, const char *fn, void **state) {
    if (!state) return fmu_error(inst, "%s: FMUstate pointer is NULL", fn);
    if (*state && !valid_snapshot(inst, fn, *state)) return FMU_ERROR;
    free(*state);
    *state = NULL;
    return FMU_OK;
}

size_t fmu_serialized_size(void) {
    return sizeof(SerialHeader) + sizeof(FmuData);
}

static void make_header(const FmuInstance *inst, SerialHeader *h) {
    memset(h, 0, sizeof(*h));
    memcpy(h->magic, SERIAL_MAGIC, sizeof(h->magic));
    h->format = SERIAL_FORMAT;
    h->fmi_version = (unsigned int)inst->fmi_version;
    h->interface = (unsigned int)inst->interface;
    h->data_size = (unsigned int)sizeof(FmuData);
    memcpy(h->token, INSTANTIATION_TOKEN, strlen(INSTANTIATION_TOKEN) < TOKEN_SIZE ? strlen(INSTANTIATION_TOKEN) : TOKEN_SIZE - 1);
}

FmuStatus fmu_serialize(FmuInstance *inst, const char *fn, const void *state, unsigned char buffer[], size_t size) {
    const Snapshot *s = valid_snapshot(inst, fn, state);
    SerialHeader header;
    if (!s) return FMU_ERROR;
    if (!buffer) return fmu_error(inst, "%s: serializedState[] is NULL", fn);
    if (size != fmu_serialized_size()) {
        return fmu_error(inst, "%s: wrong buffer size: expected %lu bytes but got %lu", fn,
                         (unsigned long)fmu_serialized_size(), (unsigned long)size);
    }
    make_header(inst, &header);
    memcpy(buffer, &header, sizeof(header));
    memcpy(buffer + sizeof(header), &s->d, sizeof(FmuData));
    return FMU_OK;
}

FmuStatus fmu_deserialize(FmuInstance *inst, const char *fn, const unsigned char buffer[], size_t size, void **state) {
#if !MODEL_HAS_FMU_STATE
    (void)buffer;
    (void)size;
    (void)state;
    return fmu_error(inst, "%s: this FMU cannot restore a state (canGetAndSetFMUstate is false)", fn);
#endif
    SerialHeader expected, actual;
    Snapshot *s;
    if (!buffer || !state) return fmu_error(inst, "%s: NULL argument", fn);
    if (size != fmu_serialized_size()) {
        return fmu_error(inst, "%s: wrong size of the serialized state: expected %lu bytes but got %lu", fn,
                         (unsigned long)fmu_serialized_size(), (unsigned long)size);
    }
    make_header(inst, &expected);
    memcpy(&actual, buffer, sizeof(actual));
    if (memcmp(&expected, &actual, sizeof(actual)) != 0) {
        return fmu_error(inst, "%s: the serialized state does not belong to this FMU (%s, FMI %d, %s)", fn,
                         MODEL_IDENTIFIER_STRING, inst->fmi_version,
                         inst->interface == FMU_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation");
    }
    {
        /* The state-machine state is used as a bit mask (fmu_allowed): it must be exactly one of
         * the states an instance of this interface can be in, or every later call would be
         * allowed or refused at random. (The variable values are taken as they are.) */
        FmuData data;
        unsigned int st, valid = ST_INSTANTIATED | ST_INITIALIZATION | ST_TERMINATED | ST_ERROR |
                                 (inst->interface == FMU_CO_SIMULATION ? ST_STEP : ST_EVENT | ST_CONTINUOUS_TIME);
        memcpy(&data, buffer + sizeof(SerialHeader), sizeof(FmuData));
        st = (unsigned int)data.state;
        if (st == 0 || (st & (st - 1)) != 0 || !(st & valid)) {
            return fmu_error(inst, "%s: the serialized state is damaged: state-machine state 0x%x is not a "
                             "state of a %s instance", fn, st,
                             inst->interface == FMU_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation");
        }
    }
    s = (Snapshot *)*state;
    if (s && !valid_snapshot(inst, fn, s)) return FMU_ERROR;
    if (!s) s = (Snapshot *)calloc(1, sizeof(Snapshot));
    if (!s) return fmu_error(inst, "%s: out of memory", fn);
    s->magic = SNAPSHOT_MAGIC;
    s->fmi_version = inst->fmi_version;
    s->interface = inst->interface;
    memcpy(&s->d, buffer + sizeof(SerialHeader), sizeof(FmuData));
    *state = s;
    return FMU_OK;
}
