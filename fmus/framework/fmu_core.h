/* The FMI-version-neutral core of the cosim FMU framework.
 *
 * fmi2Functions.c and fmi3Functions.c are thin layers over this core: they check the call
 * sequence against a mask per function, translate argument types and forward here. The core
 * owns the instance data, value access with causality/variability checks, parameter validation,
 * the integrator of doStep (fixed-step RK4 or adaptive Dormand-Prince) with event location, Model
 * Exchange evaluation and events, and FMU state snapshots.
 */
#ifndef FMU_CORE_H
#define FMU_CORE_H

#include <stdbool.h>
#include <stddef.h>

#include "model.h"

/* Same numeric values as fmi2Status and fmi3Status. */
typedef enum { FMU_OK = 0, FMU_WARNING = 1, FMU_DISCARD = 2, FMU_ERROR = 3, FMU_FATAL = 4 } FmuStatus;

typedef enum { FMU_MODEL_EXCHANGE = 0, FMU_CO_SIMULATION = 1 } FmuInterface;

/* The states of the FMI 2.0 / 3.0 state machines that this framework can be in, as bit flags, so
 * that each FMI function has a mask of the states in which it may be called. ST_STEP is called
 * StepComplete in FMI 2.0 and StepMode in FMI 3.0. ST_CONFIGURATION is FMI 3.0's Configuration Mode
 * (structural parameters). ST_ERROR is entered whenever a function returns Error; from there only
 * getters, FMU state restore, reset and free are allowed. */
typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INITIALIZATION = 1 << 1,
    ST_EVENT = 1 << 2,
    ST_CONTINUOUS_TIME = 1 << 3,
    ST_STEP = 1 << 4,
    ST_TERMINATED = 1 << 5,
    ST_ERROR = 1 << 6,
    ST_CONFIGURATION = 1 << 7
} FmuState;

#define ST_ANY (ST_INSTANTIATED | ST_INITIALIZATION | ST_EVENT | ST_CONTINUOUS_TIME | ST_STEP | \
                ST_TERMINATED | ST_ERROR | ST_CONFIGURATION)

/* Log categories (bit flags); "logAll" selects all of them. */
enum {
    LOG_EVENTS = 1 << 0,
    LOG_STATUS_WARNING = 1 << 1,
    LOG_STATUS_DISCARD = 1 << 2,
    LOG_STATUS_ERROR = 1 << 3,
    LOG_STATUS_FATAL = 1 << 4,
    LOG_ALL = (1 << 5) - 1
};

struct FmuInstance;

/* Delivers one formatted message to the importer; provided by the FMI version layer. */
typedef void (*FmuLogger)(const struct FmuInstance *instance, FmuStatus status,
                          const char *category, const char *message);

/* Everything that an FMU state snapshot saves and restores (plain data: snapshots are copies). */
typedef struct {
    FmuState state;
    double time;
    double start_time;
    double stop_time;
    int stop_time_defined;
    int tolerance_defined;
    double tolerance;        /* relative tolerance of the adaptive integrator */
    double step_guess;       /* the adaptive integrator's next step size (0: not yet chosen) */
    int dirty;               /* outputs / derivatives must be recomputed before the next get */
    int terminated;          /* the model asked to end the simulation (EventInfo.terminate) */
    int next_event_defined;  /* a time event is scheduled at next_event_time */
    double next_event_time;
    double z_previous[MODEL_NZ > 0 ? MODEL_NZ : 1]; /* event indicators at the last accepted point */
    ModelVariables v;
} FmuData;

typedef struct FmuInstance {
    int fmi_version;         /* 2 or 3 */
    FmuInterface interface;
    char *name;
    FmuLogger logger;
    int logging_on;
    unsigned int categories; /* LOG_* bits */
    FmuData d;
} FmuInstance;

/* Creation. The layer allocates `size` bytes (its own struct, whose first member is an
 * FmuInstance), stores its callbacks, then calls fmu_init; on error it calls fmu_free. */
FmuInstance *fmu_alloc(size_t size);
FmuStatus fmu_init(FmuInstance *inst, int fmi_version, FmuInterface interface, const char *name,
                   const char *token, bool logging_on, FmuLogger logger);
void fmu_free(FmuInstance *inst);

/* Logging. fmu_error logs under logStatusError, moves the instance to ST_ERROR and returns
 * FMU_ERROR, so that `return fmu_error(...)` is the one way to fail. */
void fmu_log(const FmuInstance *inst, FmuStatus status, unsigned int category, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 4, 5)))
#endif
    ;
FmuStatus fmu_error(FmuInstance *inst, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 2, 3)))
#endif
    ;
FmuStatus fmu_set_debug_logging(FmuInstance *inst, const char *fn, bool logging_on,
                                size_t n_categories, const char *const categories[]);
const char *fmu_state_name(const FmuInstance *inst, FmuState state);

/* The call-sequence check: false (after logging "Illegal call sequence: ...") when the instance
 * is not in one of the states in `mask`. */
bool fmu_allowed(FmuInstance *inst, const char *fn, unsigned int mask);

/* Life cycle. */
/* Stores start and stop time and the tolerance; Error unless startTime (and a defined stopTime and
 * tolerance) is finite. */
FmuStatus fmu_setup_experiment(FmuInstance *inst, const char *fn, bool tolerance_defined, double tolerance,
                               double start_time, bool stop_time_defined, double stop_time);
FmuStatus fmu_enter_initialization(FmuInstance *inst, const char *fn);
FmuStatus fmu_exit_initialization(FmuInstance *inst, const char *fn);
FmuStatus fmu_enter_configuration(FmuInstance *inst, const char *fn);
FmuStatus fmu_exit_configuration(FmuInstance *inst, const char *fn);
FmuStatus fmu_terminate(FmuInstance *inst, const char *fn);
FmuStatus fmu_reset(FmuInstance *inst, const char *fn);

/* Values. `type` is the type the caller's function is for (fmi3GetInt64 -> VT_INT64); an
 * Enumeration variable is accessed with VT_INT64 (FMI 3) or VT_INT32 (FMI 2). The values of all
 * value references are packed one after the other (an array variable contributes all its
 * elements, row-major); `n_values` must be their total, or (size_t)-1 for FMI 2.0, where every
 * variable is a scalar. Values are copied as they are stored: the field's C type is that of the
 * FMI version's API (fmu_types.h). */
FmuStatus fmu_get_values(FmuInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t nvr,
                         void *values, size_t n_values);
FmuStatus fmu_set_values(FmuInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t nvr,
                         const void *values, size_t n_values);
/* Strings: pointers into the instance, valid until the next call; set copies (at most the
 * variable's capacity in bytes, else Error). */
FmuStatus fmu_get_strings(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                          const char *values[], size_t n_values);
FmuStatus fmu_set_strings(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                          const char *const values[], size_t n_values);
FmuStatus fmu_get_binaries(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                           size_t sizes[], const unsigned char *values[], size_t n_values);
FmuStatus fmu_set_binaries(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                           const size_t sizes[], const unsigned char *const values[], size_t n_values);
FmuStatus fmu_not_supported(FmuInstance *inst, const char *fn, const char *why);
/* The Clock functions: no variable of ours is a Clock; an empty request is fine. */
FmuStatus fmu_no_clocks(FmuInstance *inst, const char *fn, const unsigned int vr[], size_t nvr);

/* Co-Simulation. doStep returns FMU_DISCARD when the model asked to terminate during the step;
 * the instance time is then the time of that request (fmu_terminate_requested). */
FmuStatus fmu_do_step(FmuInstance *inst, const char *fn, double current_point, double step_size);
bool fmu_terminate_requested(const FmuInstance *inst);

/* Model Exchange. */
FmuStatus fmu_set_time(FmuInstance *inst, const char *fn, double time);
FmuStatus fmu_set_continuous_states(FmuInstance *inst, const char *fn, const double x[], size_t nx);
FmuStatus fmu_get_continuous_states(FmuInstance *inst, const char *fn, double x[], size_t nx);
FmuStatus fmu_get_derivatives(FmuInstance *inst, const char *fn, double dx[], size_t nx);
FmuStatus fmu_get_nominals(FmuInstance *inst, const char *fn, double nominals[], size_t nx);
FmuStatus fmu_get_event_indicators(FmuInstance *inst, const char *fn, double z[], size_t nz);
void fmu_enter_event_mode(FmuInstance *inst, const char *fn);
void fmu_enter_continuous_time_mode(FmuInstance *inst, const char *fn);
/* One event update (the model's hook) in Event Mode: fills *event. */
FmuStatus fmu_update_discrete_states(FmuInstance *inst, const char *fn, EventInfo *event);

/* FMU state snapshots (opaque pointers owned by the FMU). */
FmuStatus fmu_get_state(FmuInstance *inst, const char *fn, void **state);
FmuStatus fmu_set_state(FmuInstance *inst, const char *fn, const void *state);
FmuStatus fmu_free_state(FmuInstance *inst, const char *fn, void **state);
size_t fmu_serialized_size(void);
FmuStatus fmu_serialize(FmuInstance *inst, const char *fn, const void *state, unsigned char buffer[], size_t size);
FmuStatus fmu_deserialize(FmuInstance *inst, const char *fn, const unsigned char buffer[], size_t size, void **state);

#endif /* FMU_CORE_H */
