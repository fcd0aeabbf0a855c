/* Types shared by the framework and the generated variable table (variables.h / variables.c).
 *
 * Part of the cosim FMU framework: see docs/fmus.md. Nothing in here is model specific.
 */
#ifndef FMU_TYPES_H
#define FMU_TYPES_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* The FMI 3.0 variable types; FMI 2.0 has Real (= Float64), Integer (= Int32), Boolean, String and
 * Enumeration. The C type of a field is fixed per FMI version by the generated variables.h, so that
 * each getter and setter copies values without conversion:
 *   Float64 double, Float32 float, IntN/UIntN intN_t/uintN_t, Boolean bool (FMI 3) / int (FMI 2),
 *   Enumeration int64_t (FMI 3) / int (FMI 2), String char[capacity + 1], Binary unsigned char[capacity]
 *   with a size_t <name>_size field beside it. */
typedef enum {
    VT_FLOAT64,
    VT_FLOAT32,
    VT_INT8,
    VT_UINT8,
    VT_INT16,
    VT_UINT16,
    VT_INT32,
    VT_UINT32,
    VT_INT64,
    VT_UINT64,
    VT_BOOLEAN,
    VT_STRING,
    VT_BINARY,
    VT_ENUMERATION
} VarType;

#define VT_REAL VT_FLOAT64
#define VT_INTEGER VT_INT32

typedef enum {
    CAUSALITY_PARAMETER,
    CAUSALITY_CALCULATED_PARAMETER,
    CAUSALITY_INPUT,
    CAUSALITY_OUTPUT,
    CAUSALITY_LOCAL,
    CAUSALITY_INDEPENDENT,
    CAUSALITY_STRUCTURAL_PARAMETER
} Causality;

typedef enum {
    VARIABILITY_CONSTANT,
    VARIABILITY_FIXED,
    VARIABILITY_TUNABLE,
    VARIABILITY_DISCRETE,
    VARIABILITY_CONTINUOUS
} Variability;

typedef enum { INITIAL_NONE, INITIAL_EXACT, INITIAL_APPROX, INITIAL_CALCULATED } Initial;

/* Checks that the framework applies to a parameter when initialization ends (and when a tunable
 * parameter is set later). min/max are inclusive (they are also written to modelDescription.xml);
 * greater_than is strict (FMI cannot express it, so it lives only here and in the description). */
enum { CHECK_MIN = 1, CHECK_MAX = 2, CHECK_GREATER_THAN = 4 };

/* Arrays (FMI 3.0) have up to this many dimensions. */
#define FMU_MAX_DIMS 2

typedef struct {
    const char *name;
    unsigned int vr;
    VarType type;
    Causality causality;
    Variability variability;
    Initial initial;
    size_t offset;          /* offsetof(ModelVariables, field); unused for the independent variable */
    unsigned int checks;    /* CHECK_* bits */
    double min;
    double max;
    double greater_than;
    size_t capacity;        /* elements the field holds (1 for a scalar); String / Binary: bytes */
    int n_dims;             /* 0 for a scalar */
    size_t dims[FMU_MAX_DIMS];  /* fixed extent of each dimension, 0 where a structural parameter gives it */
    int dim_index[FMU_MAX_DIMS]; /* index into MODEL_VARIABLES of that structural parameter, else -1 */
    size_t size_offset;     /* Binary: offsetof(ModelVariables, <name>_size) */
} VariableInfo;

/* What an event update reports (model_event_update, docs/fmus.md "Events"). */
typedef struct {
    bool terminate;          /* the model asks the importer to end the simulation now */
    bool next_time_defined;  /* a time event is due at next_time */
    double next_time;
    bool states_changed;     /* continuous states were re-initialised */
} EventInfo;

#endif /* FMU_TYPES_H */
