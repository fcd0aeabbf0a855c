/*
 * cosim_loop: the macro-step loop of cosim's fixed-step master, compiled.
 *
 * cosim/master/compiled.py describes a run as a cl_loop (the layout below, mirrored there with
 * ctypes) and calls cosim_loop_run(); this file steps the FMU participants through the FMI
 * functions that fmpy loaded (their addresses), with the very arithmetic of the Python loop in
 * cosim/master/algorithm.py, so both give bit-identical results:
 *
 *   step k, from t_k = (start + k * step) / 1e9 [s] (integer nanoseconds, as cosim counts time):
 *     1. the snapshot transfers  u = scale * y + offset  (values at t_k)
 *     2. each unit in stepping order whose step multiple n divides k (an FMU; a signal source of
 *        Real profiles is evaluated at t_k + h instead, as cosim/participants/sources.py does):
 *          inputs checked finite (where a connection's scale or offset could overflow them),
 *          set inputs, doStep(t_k, t_{k+n} - t_k), get outputs (every numeric FMI type),
 *          guard zones checked, outputs checked finite, the immediate transfers out of it
 *     3. outputs of units with n > 1 published when t_{k+n} is reached (after step k + n - 1)
 *     4. a row of the recorded columns at t_{k+1} into the chunk buffer
 *
 * It returns to Python when the chunk is full, where a Python participant (a controller, a
 * source, a Model Exchange FMU) is due (Python takes that participant's step, then the loop goes
 * on with the next one), and at anything Python must decide or report: an FMI error status, a discarded step or a request to
 * terminate, a value that is not finite, a buffer overrun. Python then resumes the loop where
 * it stopped (pos, stage), so a warning (nan_policy: warn) costs one return.
 *
 * Compiled with -ffp-contract=off: scale * y + offset must be rounded twice, as in Python.
 */

#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200112L /* sigaction under -std=c99 */
#endif

#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#if !defined(_WIN32)
#include <signal.h>
#include <unistd.h>
#endif

#if defined(_WIN32)
#define CL_EXPORT __declspec(dllexport)
#else
#define CL_EXPORT __attribute__((visibility("default")))
#endif

#define CL_ABI_VERSION 4

/* The C type of a group's buffer. */
enum { CL_F64, CL_F32, CL_I8, CL_U8, CL_I16, CL_U16, CL_I32, CL_U32, CL_I64, CL_U64, CL_BOOL8, CL_BOOL32 };

/* Why cosim_loop_run returned. */
enum {
    CL_DONE = 0,            /* k reached k_end */
    CL_CHUNK_FULL = 1,      /* the chunk buffer is full: Python writes it out */
    CL_PYTHON_UNIT = 2,     /* unit is a Python participant due at step k: Python steps it (resume: stage 1) */
    CL_ERROR = 3,           /* an FMI call returned Error or Fatal (unit, call, group, status) */
    CL_NONFINITE_INPUT = 4, /* an input of unit is NaN or inf (resume: stage 1) */
    CL_NONFINITE_OUTPUT = 5,/* an output of unit is NaN or inf (resume: stage 3) */
    CL_DISCARD = 6,         /* fmi2DoStep returned Discard (resume: stage 2) */
    CL_TERMINATE = 7,       /* fmi3DoStep set terminateSimulation (resume: stage 2) */
    CL_STEP_UNRECORDED = 8, /* step k ended after a termination request: Python decides its row */
    CL_OVERRUN = 9,         /* a getter wrote past its buffer (unit, group) */
    CL_STOP = 10            /* the run guard asked for a stop before step k (Python raises it) */
};

enum { CL_CALL_NONE = 0, CL_CALL_SET = 1, CL_CALL_DO_STEP = 2, CL_CALL_GET = 3 };

typedef void (*cl_function)(void); /* any FMI function, cast to its type at the call */
typedef int (*fmi2_exchange)(void *, const unsigned int *, size_t, void *);
typedef int (*fmi3_exchange)(void *, const unsigned int *, size_t, void *, size_t);
typedef int (*fmi2_do_step)(void *, double, double, int);
typedef int (*fmi3_do_step)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    cl_function function;    /* fmi2Get/SetReal|Integer|Boolean, fmi3Get/SetFloat64|Int8|... */
    const unsigned int *vrs; /* value references */
    size_t n_vr;
    void *values;            /* n values of ctype, then guard_bytes of guard zone */
    size_t n;
    int32_t ctype;
    int32_t guard_bytes;     /* 0: no guard zone to check */
    uint8_t guard_byte;
    uint8_t pad[7];
} cl_group;

typedef struct {
    int32_t group;      /* index into the unit's get or set groups */
    int32_t index;      /* element of the group's buffer */
    int32_t lane_index; /* element of the unit's real lane (inputs or outputs) */
    int32_t pad;
} cl_map;

typedef struct {
    const double *source;
    double *target;
    double scale;
    double offset;
} cl_transfer;

typedef struct {
    const double *times;     /* breakpoints [s], non-decreasing (a repeated time is a step) */
    const double *values;
    int64_t n;
    int32_t step;            /* 1: hold the left value; 0: linear interpolation */
    int32_t lane_index;      /* element of the unit's real outputs */
} cl_profile;

typedef struct {
    int32_t python;          /* 1: a Python participant (Python takes its steps) */
    int32_t fmi_version;     /* 2 or 3 */
    int64_t factor;          /* step multiple n */
    int32_t check_inputs;
    int32_t check_outputs;
    void *component;
    cl_function do_step;
    bool *event_needed;      /* fmi3DoStep's out-arguments (the participant's own) */
    bool *terminate;
    bool *early_return;
    double *last_time;
    int32_t n_set, n_get, n_in_map, n_out_map;
    cl_group *set, *get;
    cl_map *in_map;          /* real lane -> set group (none when the lane is the buffer) */
    cl_map *out_map;         /* get group -> real lane (none when the lane is the buffer) */
    double *inputs;
    double *outputs;
    int32_t n_inputs, n_outputs;
    double *published;       /* n > 1: consumers read this copy, updated when t_{k+n} is reached */
    int32_t n_after, pad;
    cl_transfer *after;      /* immediate transfers out of this unit */
    const char *labels[4];   /* per call code: "fmi2DoStep of participant 'plant'", for a crash note */
    int32_t n_profiles, pad2;
    cl_profile *profiles;    /* a signal source (fmi_version 0): its Real profiles, no FMU */
} cl_unit;

typedef struct {
    int32_t abi_version;
    int32_t n_units;
    cl_unit *units;          /* in stepping order */
    int32_t n_snapshot, pad0;
    cl_transfer *snapshot;
    int64_t start_ticks, step_ticks, k, k_end;
    /* recording: column 0 is time, then n_real real sources, n_value typed sources */
    int32_t n_real, n_value;
    const double **real_sources;
    const void **value_sources;
    const int32_t *value_ctypes;
    double *real_chunk;      /* chunk_rows x (1 + n_real); NULL: no recorder */
    int64_t *value_chunk;    /* chunk_rows x n_value; UInt64 as its bit pattern, Booleans 0 / 1 */
    int64_t fill, chunk_rows;
    /* where step k stands: unit pos, stage 0 check inputs, 1 set + doStep, 2 get, 3 transfers */
    int32_t pos, stage;
    int32_t terminated;      /* a termination request was made in step k */
    /* what stopped the loop */
    int32_t unit, call, group, status;
    /* what runs now (read by the run guard's thread while a call hangs) */
    volatile int32_t current_unit, current_call;
    /* NULL, or where the completed steps are stored after every step (the progress record of
     * cosim run --isolate, which must be exact when the process dies in the next step) */
    int64_t *progress;
    /* NULL, or a flag the run guard sets to stop the loop before its next step (cosim/master/shield.py) */
    const int32_t *stop;
} cl_loop;

CL_EXPORT int cosim_loop_abi_version(void) { return CL_ABI_VERSION; }

/*
 * The crash note. Python's faulthandler names the labelled Python call that crashed; inside this
 * loop there is none, so on a fatal signal the loop first writes the call it was making, in
 * faulthandler's line format (cosim/runtime/isolate.py reads it from the dump):
 *     File "cosim_loop.c", line 0 in fmi2DoStep of participant 'plant'
 * then gives the signal to the handler that was there before (faulthandler's).
 */
static cl_loop *volatile active_loop = NULL;
static volatile int crash_fd = -1;

#if !defined(_WIN32)
static const int crash_signals[] = {SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL};
#define N_CRASH_SIGNALS ((int)(sizeof crash_signals / sizeof crash_signals[0]))
static struct sigaction previous_actions[N_CRASH_SIGNALS];
static int handlers_installed = 0;

static void write_text(int fd, const char *text) {
    size_t n = strlen(text);
    while (n > 0) {
        ssize_t written = write(fd, text, n);
        if (written <= 0) return;
        text += written;
        n -= (size_t)written;
    }
}

static void on_crash(int signum) {
    const cl_loop *L = active_loop;
    if (L != NULL && crash_fd >= 0 && L->current_unit >= 0 && L->current_unit < L->n_units
        && L->current_call > 0 && L->current_call < 4) {
        const char *label = L->units[L->current_unit].labels[L->current_call];
        if (label != NULL) {
            write_text(crash_fd, "Fatal error in the compiled stepping loop:\n  File \"cosim_loop.c\", line 0 in ");
            write_text(crash_fd, label);
            write_text(crash_fd, "\n");
        }
    }
    for (int i = 0; i < N_CRASH_SIGNALS; i++) {
        if (crash_signals[i] == signum) sigaction(signum, &previous_actions[i], NULL);
    }
    raise(signum); /* delivered to the previous handler once this one returns */
}
#endif

/* Write the crash note to fd (-1: no note). Installs the handlers once, over the current ones. */
CL_EXPORT void cosim_loop_crash_note(int fd) {
    crash_fd = fd;
#if !defined(_WIN32)
    if (fd >= 0 && !handlers_installed) {
        struct sigaction action;
        memset(&action, 0, sizeof action);
        action.sa_handler = on_crash;
        sigemptyset(&action.sa_mask);
        for (int i = 0; i < N_CRASH_SIGNALS; i++) sigaction(crash_signals[i], &action, &previous_actions[i]);
        handlers_installed = 1;
    }
#endif
}

/*
 * Exits from inside an FMU (cosim/participants/exit_hook.py points an FMU library's bindings of
 * exit, _exit, _Exit and quick_exit here). In cosim's own process the call goes to the handler
 * Python registered (it keeps the rows, writes run.json and ends the process with exit code 1);
 * in a child the FMU forked, where running Python could deadlock (the GIL may be held by a thread
 * the child does not have), the call does what the FMU asked, in C. The process never returns
 * into the FMU's noreturn call: if the handler returns, it ends with exit code 1.
 */
#if defined(__linux__)
typedef void (*cl_exit_handler)(int kind, int status);
static volatile cl_exit_handler exit_handler = NULL;
static volatile pid_t exit_owner = 0;

static void exit_through(int kind, int status) {
    if (getpid() != exit_owner) {
        if (kind == 0) exit(status);
        _exit(status); /* _exit, _Exit, quick_exit: no handlers of the parent's run the child */
    }
    if (exit_handler != NULL) exit_handler(kind, status);
    _exit(1);
}

static void redirected_exit(int status) { exit_through(0, status); }
static void redirected__exit(int status) { exit_through(1, status); }
static void redirected__Exit(int status) { exit_through(2, status); }
static void redirected_quick_exit(int status) { exit_through(3, status); }

typedef void (*cl_exit_function)(int status);

/* The function an FMU's binding of exit (kind 0), _exit (1), _Exit (2) or quick_exit (3) is pointed at. */
CL_EXPORT cl_exit_function cosim_exit_redirect(int kind) {
    switch (kind) {
    case 0: return redirected_exit;
    case 1: return redirected__exit;
    case 2: return redirected__Exit;
    case 3: return redirected_quick_exit;
    default: return NULL;
    }
}

/* The handler of this process (its pid is the one whose exits go to the handler). */
CL_EXPORT void cosim_exit_handler(cl_exit_handler handler) {
    exit_owner = getpid();
    exit_handler = handler;
}
#endif

CL_EXPORT size_t cosim_loop_sizeof(int which) {
    switch (which) {
    case 0: return sizeof(cl_group);
    case 1: return sizeof(cl_map);
    case 2: return sizeof(cl_transfer);
    case 3: return sizeof(cl_unit);
    case 4: return sizeof(cl_loop);
    case 5: return sizeof(cl_profile);
    default: return 0;
    }
}

static double time_of(const cl_loop *L, int64_t k) {
    return (double)(L->start_ticks + k * L->step_ticks) / 1e9;
}

static void apply(const cl_transfer *transfers, int32_t n) {
    for (int32_t i = 0; i < n; i++) {
        *transfers[i].target = transfers[i].scale * *transfers[i].source + transfers[i].offset;
    }
}

static bool all_finite(const double *values, int32_t n) {
    for (int32_t i = 0; i < n; i++) {
        if (!isfinite(values[i])) return false;
    }
    return true;
}

static double real_of(const void *values, int32_t ctype, size_t i) {
    return ctype == CL_F32 ? (double)((const float *)values)[i] : ((const double *)values)[i];
}

static void store_real(void *values, int32_t ctype, size_t i, double x) {
    if (ctype == CL_F32) ((float *)values)[i] = (float)x;
    else ((double *)values)[i] = x;
}

static int64_t integer_of(const void *values, int32_t ctype, size_t i) {
    switch (ctype) {
    case CL_I8: return ((const int8_t *)values)[i];
    case CL_U8: return ((const uint8_t *)values)[i];
    case CL_I16: return ((const int16_t *)values)[i];
    case CL_U16: return ((const uint16_t *)values)[i];
    case CL_I32: return ((const int32_t *)values)[i];
    case CL_U32: return ((const uint32_t *)values)[i];
    case CL_I64: return ((const int64_t *)values)[i];
    case CL_U64: { int64_t bits; memcpy(&bits, (const uint64_t *)values + i, sizeof bits); return bits; }
    case CL_BOOL8: return ((const uint8_t *)values)[i] != 0;
    case CL_BOOL32: return ((const int32_t *)values)[i] != 0;
    default: return 0;
    }
}

static size_t size_of(int32_t ctype) {
    switch (ctype) {
    case CL_F64: case CL_I64: case CL_U64: return 8;
    case CL_F32: case CL_I32: case CL_U32: case CL_BOOL32: return 4;
    case CL_I16: case CL_U16: return 2;
    default: return 1;
    }
}

static bool guard_intact(const cl_group *g) {
    const uint8_t *zone = (const uint8_t *)g->values + g->n * size_of(g->ctype);
    for (int32_t i = 0; i < g->guard_bytes; i++) {
        if (zone[i] != g->guard_byte) return false;
    }
    return true;
}

static int exchange(const cl_unit *u, const cl_group *g) {
    if (u->fmi_version == 3) return ((fmi3_exchange)g->function)(u->component, g->vrs, g->n_vr, g->values, g->n);
    return ((fmi2_exchange)g->function)(u->component, g->vrs, g->n_vr, g->values);
}

static int fail(cl_loop *L, int code, int32_t call, int32_t group, int status) {
    L->unit = L->pos;
    L->call = call;
    L->group = group;
    L->status = status;
    return code;
}

/* A profile at time t, as cosim.participants.sources.Profile.__call__ computes it. */
static double profile_at(const cl_profile *p, double t) {
    const double *times = p->times, *values = p->values;
    const int64_t n = p->n;
    if (n == 1 || t <= times[0]) return values[0];
    if (t >= times[n - 1]) return values[n - 1];
    int64_t lo = 0, hi = n; /* bisect_right: the first i with times[i] > t */
    while (lo < hi) {
        const int64_t mid = lo + (hi - lo) / 2;
        if (t < times[mid]) hi = mid;
        else lo = mid + 1;
    }
    const int64_t i = lo;
    if (p->step) return values[i - 1];
    const double t0 = times[i - 1], t1 = times[i];
    return values[i - 1] + (values[i] - values[i - 1]) * ((t - t0) / (t1 - t0));
}

/* A source's step: its profiles at t + h, snapped to the nanosecond grid as Python does. */
static void step_source(cl_unit *u, double t, double h) {
    const double at = (double)(llrint(t * 1e9) + llrint(h * 1e9)) / 1e9;
    for (int32_t i = 0; i < u->n_profiles; i++) {
        u->outputs[u->profiles[i].lane_index] = profile_at(&u->profiles[i], at);
    }
    apply(u->after, u->n_after);
}

/* One unit's step from stage L->stage on (see the header); 0 when it is done. */
static int step_unit(cl_loop *L, cl_unit *u, double t, double h) {
    int status;
    L->current_unit = L->pos;
    switch (L->stage) {
    case 0:
        if (u->check_inputs && !all_finite(u->inputs, u->n_inputs)) {
            L->stage = 1;
            return fail(L, CL_NONFINITE_INPUT, CL_CALL_NONE, -1, 0);
        }
        /* fall through */
    case 1:
        for (int32_t i = 0; i < u->n_in_map; i++) {
            const cl_map *m = &u->in_map[i];
            const cl_group *g = &u->set[m->group];
            store_real(g->values, g->ctype, (size_t)m->index, u->inputs[m->lane_index]);
        }
        L->current_call = CL_CALL_SET;
        for (int32_t i = 0; i < u->n_set; i++) {
            status = exchange(u, &u->set[i]);
            if (status > 1) return fail(L, CL_ERROR, CL_CALL_SET, i, status);
        }
        L->current_call = CL_CALL_DO_STEP;
        if (u->fmi_version == 3) {
            status = ((fmi3_do_step)u->do_step)(u->component, t, h, true, u->event_needed, u->terminate,
                                                  u->early_return, u->last_time);
            if (status > 1) return fail(L, CL_ERROR, CL_CALL_DO_STEP, -1, status);
            if (*u->terminate) {
                L->stage = 2;
                return fail(L, CL_TERMINATE, CL_CALL_DO_STEP, -1, status);
            }
        } else {
            status = ((fmi2_do_step)u->do_step)(u->component, t, h, 1);
            if (status == 2) {
                L->stage = 2;
                return fail(L, CL_DISCARD, CL_CALL_DO_STEP, -1, status);
            }
            if (status > 1) return fail(L, CL_ERROR, CL_CALL_DO_STEP, -1, status);
        }
        /* fall through */
    case 2:
        L->current_call = CL_CALL_GET;
        for (int32_t i = 0; i < u->n_get; i++) {
            const cl_group *g = &u->get[i];
            status = exchange(u, g);
            if (status > 1) return fail(L, CL_ERROR, CL_CALL_GET, i, status);
            if (g->guard_bytes && !guard_intact(g)) return fail(L, CL_OVERRUN, CL_CALL_GET, i, status);
        }
        L->current_call = CL_CALL_NONE;
        for (int32_t i = 0; i < u->n_out_map; i++) {
            const cl_map *m = &u->out_map[i];
            const cl_group *g = &u->get[m->group];
            u->outputs[m->lane_index] = real_of(g->values, g->ctype, (size_t)m->index);
        }
        if (u->check_outputs && !all_finite(u->outputs, u->n_outputs)) {
            L->stage = 3;
            return fail(L, CL_NONFINITE_OUTPUT, CL_CALL_NONE, -1, 0);
        }
        /* fall through */
    default:
        apply(u->after, u->n_after);
    }
    L->current_call = CL_CALL_NONE;
    return 0;
}

static void record(cl_loop *L, double time) {
    if (L->real_chunk == NULL) return; /* nothing is recorded */
    double *row = L->real_chunk + L->fill * (1 + L->n_real);
    row[0] = time;
    for (int32_t j = 0; j < L->n_real; j++) row[1 + j] = *L->real_sources[j];
    int64_t *values = L->value_chunk + L->fill * L->n_value;
    for (int32_t j = 0; j < L->n_value; j++) values[j] = integer_of(L->value_sources[j], L->value_ctypes[j], 0);
    L->fill++;
}

static int run(cl_loop *L) {
    while (L->k < L->k_end) {
        const int64_t k = L->k;
        const double t = time_of(L, k);
        if (L->pos == 0 && L->stage == 0) {
            if (L->stop != NULL && *(const volatile int32_t *)L->stop) return CL_STOP;
            if (L->fill >= L->chunk_rows) return CL_CHUNK_FULL;
            apply(L->snapshot, L->n_snapshot);
        }
        for (; L->pos < L->n_units; L->pos++, L->stage = 0) {
            cl_unit *u = &L->units[L->pos];
            if (k % u->factor) continue;
            if (u->python) {
                if (L->stage == 0) {
                    L->stage = 1;
                    return fail(L, CL_PYTHON_UNIT, CL_CALL_NONE, -1, 0);
                }
                continue; /* Python has taken its step */
            }
            const double h = time_of(L, k + u->factor) - t;
            if (u->fmi_version == 0) {
                step_source(u, t, h);
                continue;
            }
            const int rc = step_unit(L, u, t, h);
            if (rc) return rc;
        }
        for (int32_t i = 0; i < L->n_units; i++) {
            cl_unit *u = &L->units[i];
            if (u->published && (k + 1) % u->factor == 0) {
                memcpy(u->published, u->outputs, (size_t)u->n_outputs * sizeof(double));
            }
        }
        L->pos = 0;
        L->stage = 0;
        L->current_unit = -1;
        if (L->terminated) return CL_STEP_UNRECORDED;
        record(L, time_of(L, k + 1));
        L->k = k + 1;
        if (L->progress != NULL) *(volatile int64_t *)L->progress = k + 1;
    }
    return CL_DONE;
}

CL_EXPORT int cosim_loop_run(cl_loop *L) {
    active_loop = L;
    const int rc = run(L);
    active_loop = NULL;
    return rc;
}
