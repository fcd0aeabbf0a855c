/*
 * cosim_host: a co-simulation master in C99 with no Python, for checking FMUs where Python is not.
 *
 *     cosim_host PLAN OUT.csv
 *
 * steps FMI 2.0 Co-Simulation FMUs (unpacked folders) with a Jacobi master: every input takes the
 * outputs of the previous communication point, then every FMU steps by h; the rows of OUT.csv are
 * the recorded outputs at t_0 (after initialisation) and after every step, printed with 17
 * significant digits. It is what `cosim run --algorithm jacobi` does with the same FMUs, written
 * here so that the comparison needs no Python in the process, and cross-compiled like the FMUs
 * (Windows binaries run under wine, aarch64 Linux ones under qemu-user).
 *
 * PLAN is a text file of lines (# starts a comment; names and paths contain no spaces):
 *
 *     time START STOP STEP                        in integer nanoseconds, as cosim counts time
 *     fmu NAME FOLDER MODEL_IDENTIFIER GUID       an FMU unpacked into FOLDER
 *     real NAME VR VALUE                          a Real start value, set before initialisation
 *     integer NAME VR VALUE                       an Integer (or Enumeration) start value
 *     boolean NAME VR 0|1                         a Boolean start value
 *     connect NAME VR NAME VR SCALE OFFSET        Real output -> Real input, u = SCALE y + OFFSET
 *     record NAME VR COLUMN                       a Real variable as a column of OUT.csv
 *     timing NAME COLUMN                          the wall time of NAME's fmi2DoStep [s] as a column
 *
 * Initialisation follows cosim's: start values, fmi2SetupExperiment (start, stop), initialisation
 * mode, as many rounds of the connections as there are FMUs, fmi2ExitInitializationMode.
 * Exit code 0 on success; 1 with a message naming the FMU, the call and the time on any error.
 */

#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200112L /* clock_gettime under -std=c99 */
#endif
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
#define LIBRARY_EXTENSION ".dll"
#define PLATFORM_FOLDER "win64"
typedef HMODULE Library;
static Library open_library(const char *path) { return LoadLibraryA(path); }
static void *library_symbol(Library lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static void close_library(Library lib) { FreeLibrary(lib); }
static double wall_seconds(void) {
    LARGE_INTEGER count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return (double)count.QuadPart / (double)frequency.QuadPart;
}
#else
#include <dlfcn.h>
#include <time.h>
static double wall_seconds(void) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
}
typedef void *Library;
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *library_symbol(Library lib, const char *name) { return dlsym(lib, name); }
static void close_library(Library lib) { dlclose(lib); }
#if defined(__APPLE__)
#define LIBRARY_EXTENSION ".dylib"
#define PLATFORM_FOLDER "darwin64"
#else
#define LIBRARY_EXTENSION ".so"
#if defined(__aarch64__)
#define PLATFORM_FOLDER "aarch64-linux"
#else
#define PLATFORM_FOLDER "linux64"
#endif
#endif
#endif

#define MAX_FMUS 16
#define MAX_ITEMS 256
#define MAX_TEXT 1024

typedef struct {
    char name[64];
    char folder[MAX_TEXT];
    char identifier[128];
    char guid[128];
    Library library;
    fmi2Component component;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2DoStepTYPE *do_step;
} Fmu;

typedef struct { int fmu; fmi2ValueReference vr; char kind; double value; } StartValue;
typedef struct { int from; fmi2ValueReference out; int to; fmi2ValueReference in; double scale, offset; } Connection;
typedef struct { int fmu; fmi2ValueReference vr; char column[128]; int timing; } Column;

static Fmu fmus[MAX_FMUS];
static int n_fmus;
static StartValue starts[MAX_ITEMS];
static int n_starts;
static Connection connections[MAX_ITEMS];
static int n_connections;
static Column columns[MAX_ITEMS];
static int n_columns;
static long long start_ns, stop_ns, step_ns = -1;
static double current_time;
static double step_seconds[MAX_FMUS]; /* wall time of each FMU's last fmi2DoStep */

/* t_k = ticks / 10^9, correctly rounded, as cosim.master.time.to_seconds */
static double seconds(long long ticks) { return (double)ticks / 1e9; }

static void fail(const char *format, ...) {
    va_list args;
    va_start(args, format);
    fprintf(stderr, "cosim_host: ");
    vfprintf(stderr, format, args);
    fprintf(stderr, "\n");
    va_end(args);
    exit(1);
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list args;
    (void)env;
    va_start(args, message);
    fprintf(stderr, "[%s] %s (status %d): ", instance ? instance : "?", category ? category : "", (int)status);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static void check(const Fmu *fmu, const char *call, fmi2Status status) {
    if (status != fmi2OK && status != fmi2Warning)
        fail("FMU '%s': %s returned status %d at t = %.17g s", fmu->name, call, (int)status, current_time);
}

static int fmu_index(const char *name, int line) {
    for (int i = 0; i < n_fmus; i++)
        if (strcmp(fmus[i].name, name) == 0) return i;
    fail("plan line %d: no FMU named '%s' (declare it with an 'fmu' line first)", line, name);
    return -1;
}

static void *function(Fmu *fmu, const char *name) {
    void *f = library_symbol(fmu->library, name);
    if (!f) fail("FMU '%s': its library does not export %s", fmu->name, name);
    return f;
}

/* ISO C has no cast from an object pointer to a function pointer: copy the bits (POSIX and
 * Windows both guarantee they are the same size) */
#define BIND(field, symbol)                         \
    do {                                            \
        void *found_ = function(fmu, symbol);       \
        memcpy(&fmu->field, &found_, sizeof found_); \
    } while (0)

static void load(Fmu *fmu) {
    char path[MAX_TEXT * 2];
    snprintf(path, sizeof path, "%s/binaries/%s/%s%s", fmu->folder, PLATFORM_FOLDER, fmu->identifier,
             LIBRARY_EXTENSION);
    fmu->library = open_library(path);
    if (!fmu->library) fail("FMU '%s': cannot load %s", fmu->name, path);
    BIND(instantiate, "fmi2Instantiate");
    BIND(free_instance, "fmi2FreeInstance");
    BIND(setup_experiment, "fmi2SetupExperiment");
    BIND(enter_initialization, "fmi2EnterInitializationMode");
    BIND(exit_initialization, "fmi2ExitInitializationMode");
    BIND(terminate, "fmi2Terminate");
    BIND(set_real, "fmi2SetReal");
    BIND(get_real, "fmi2GetReal");
    BIND(set_integer, "fmi2SetInteger");
    BIND(set_boolean, "fmi2SetBoolean");
    BIND(do_step, "fmi2DoStep");
}

static void instantiate(Fmu *fmu, const fmi2CallbackFunctions *callbacks) {
    char uri[MAX_TEXT * 2];
    const char *folder = fmu->folder;
    /* file:///C:/x/resources on Windows, file:///tmp/x/resources elsewhere */
    snprintf(uri, sizeof uri, "file://%s%s/resources", folder[0] == '/' ? "" : "/", folder);
    for (char *c = uri; *c; c++)
        if (*c == '\\') *c = '/';
    fmu->component = fmu->instantiate(fmu->name, fmi2CoSimulation, fmu->guid, uri, callbacks, fmi2False, fmi2False);
    if (!fmu->component) fail("FMU '%s': fmi2Instantiate failed", fmu->name);
}

static void read_plan(const char *path) {
    FILE *file = fopen(path, "r");
    char text[MAX_TEXT * 3];
    int line = 0;
    if (!file) fail("cannot open the plan %s", path);
    while (fgets(text, sizeof text, file)) {
        char word[32], a[MAX_TEXT], b[MAX_TEXT], c[MAX_TEXT];
        unsigned vr, vr2;
        double value, scale, offset;
        line++;
        if (sscanf(text, "%31s", word) != 1 || word[0] == '#') continue;
        if (n_fmus >= MAX_FMUS || n_starts >= MAX_ITEMS || n_connections >= MAX_ITEMS || n_columns >= MAX_ITEMS)
            fail("plan line %d: too many items (at most %d FMUs, %d of each kind)", line, MAX_FMUS, MAX_ITEMS);
        if (strcmp(word, "time") == 0) {
            if (sscanf(text, "%*s %lld %lld %lld", &start_ns, &stop_ns, &step_ns) != 3 || step_ns <= 0)
                fail("plan line %d: expected 'time START STOP STEP' in nanoseconds with STEP > 0", line);
        } else if (strcmp(word, "fmu") == 0) {
            Fmu *fmu = &fmus[n_fmus];
            if (sscanf(text, "%*s %63s %1023s %127s %127s", fmu->name, fmu->folder, fmu->identifier, fmu->guid) != 4)
                fail("plan line %d: expected 'fmu NAME FOLDER MODEL_IDENTIFIER GUID'", line);
            n_fmus++;
        } else if (strcmp(word, "real") == 0 || strcmp(word, "integer") == 0 || strcmp(word, "boolean") == 0) {
            if (sscanf(text, "%*s %1023s %u %lf", a, &vr, &value) != 3)
                fail("plan line %d: expected '%s NAME VR VALUE'", line, word);
            starts[n_starts].fmu = fmu_index(a, line);
            starts[n_starts].vr = vr;
            starts[n_starts].kind = word[0];
            starts[n_starts].value = value;
            n_starts++;
        } else if (strcmp(word, "connect") == 0) {
            if (sscanf(text, "%*s %1023s %u %1023s %u %lf %lf", a, &vr, b, &vr2, &scale, &offset) != 6)
                fail("plan line %d: expected 'connect NAME VR NAME VR SCALE OFFSET'", line);
            connections[n_connections] = (Connection){fmu_index(a, line), vr, fmu_index(b, line), vr2, scale, offset};
            n_connections++;
        } else if (strcmp(word, "timing") == 0) {
            if (sscanf(text, "%*s %1023s %127s", a, c) != 2) fail("plan line %d: expected 'timing NAME COLUMN'", line);
            columns[n_columns].fmu = fmu_index(a, line);
            columns[n_columns].timing = 1;
            strcpy(columns[n_columns].column, c);
            n_columns++;
        } else if (strcmp(word, "record") == 0) {
            if (sscanf(text, "%*s %1023s %u %127s", a, &vr, c) != 3)
                fail("plan line %d: expected 'record NAME VR COLUMN'", line);
            columns[n_columns].fmu = fmu_index(a, line);
            columns[n_columns].vr = vr;
            strcpy(columns[n_columns].column, c);
            n_columns++;
        } else {
            fail("plan line %d: unknown keyword '%s'", line, word);
        }
    }
    fclose(file);
    if (step_ns <= 0) fail("the plan has no 'time START STOP STEP' line");
    if (n_fmus == 0) fail("the plan names no FMU");
}

static double *values_now;  /* the connected outputs at the current communication point */

static void read_outputs(void) {
    for (int i = 0; i < n_connections; i++) {
        Connection *c = &connections[i];
        check(&fmus[c->from], "fmi2GetReal", fmus[c->from].get_real(fmus[c->from].component, &c->out, 1, &values_now[i]));
        if (!isfinite(values_now[i]))
            fail("FMU '%s': output vr %u is not finite at t = %.17g s", fmus[c->from].name, c->out, current_time);
    }
}

static void write_inputs(void) {
    for (int i = 0; i < n_connections; i++) {
        Connection *c = &connections[i];
        double u = c->scale * values_now[i] + c->offset;
        check(&fmus[c->to], "fmi2SetReal", fmus[c->to].set_real(fmus[c->to].component, &c->in, 1, &u));
    }
}

static void record_row(FILE *out) {
    fprintf(out, "%.17g", current_time);
    for (int i = 0; i < n_columns; i++) {
        double y;
        Fmu *fmu = &fmus[columns[i].fmu];
        if (columns[i].timing) {
            fprintf(out, ",%.9g", step_seconds[columns[i].fmu]);
            continue;
        }
        check(fmu, "fmi2GetReal", fmu->get_real(fmu->component, &columns[i].vr, 1, &y));
        fprintf(out, ",%.17g", y);
    }
    fprintf(out, "\n");
}

int main(int argc, char **argv) {
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    FILE *out;
    long steps;
    if (argc != 3) {
        fprintf(stderr, "usage: cosim_host PLAN OUT.csv   (see the comment at the top of cosim_host.c)\n");
        return 2;
    }
    read_plan(argv[1]);
    values_now = calloc((size_t)(n_connections > 0 ? n_connections : 1), sizeof(double));
    current_time = seconds(start_ns);
    for (int i = 0; i < n_fmus; i++) {
        load(&fmus[i]);
        instantiate(&fmus[i], &callbacks);
    }
    for (int i = 0; i < n_starts; i++) {
        StartValue *s = &starts[i];
        Fmu *fmu = &fmus[s->fmu];
        if (s->kind == 'r') {
            check(fmu, "fmi2SetReal", fmu->set_real(fmu->component, &s->vr, 1, &s->value));
        } else if (s->kind == 'i') {
            fmi2Integer v = (fmi2Integer)s->value;
            check(fmu, "fmi2SetInteger", fmu->set_integer(fmu->component, &s->vr, 1, &v));
        } else {
            fmi2Boolean v = s->value != 0.0 ? fmi2True : fmi2False;
            check(fmu, "fmi2SetBoolean", fmu->set_boolean(fmu->component, &s->vr, 1, &v));
        }
    }
    for (int i = 0; i < n_fmus; i++) {
        check(&fmus[i], "fmi2SetupExperiment",
              fmus[i].setup_experiment(fmus[i].component, fmi2False, 0.0, seconds(start_ns), fmi2True,
                                       seconds(stop_ns)));
        check(&fmus[i], "fmi2EnterInitializationMode", fmus[i].enter_initialization(fmus[i].component));
    }
    for (int round = 0; round < n_fmus; round++) {
        read_outputs();
        write_inputs();
    }
    for (int i = 0; i < n_fmus; i++)
        check(&fmus[i], "fmi2ExitInitializationMode", fmus[i].exit_initialization(fmus[i].component));
    out = fopen(argv[2], "w");
    if (!out) fail("cannot write %s", argv[2]);
    fprintf(out, "time");
    for (int i = 0; i < n_columns; i++) fprintf(out, ",%s", columns[i].column);
    fprintf(out, "\n");
    record_row(out);
    steps = (long)((stop_ns - start_ns) / step_ns);
    for (long k = 0; k < steps; k++) {
        double t = seconds(start_ns + k * step_ns);  /* the grid of integer steps, not a running sum */
        double h = seconds(start_ns + (k + 1) * step_ns) - t;
        current_time = t;
        read_outputs();
        write_inputs();
        for (int i = 0; i < n_fmus; i++) {
            double started = wall_seconds();
            check(&fmus[i], "fmi2DoStep", fmus[i].do_step(fmus[i].component, t, h, fmi2True));
            step_seconds[i] = wall_seconds() - started;
        }
        current_time = seconds(start_ns + (k + 1) * step_ns);
        record_row(out);
    }
    fclose(out);
    for (int i = 0; i < n_fmus; i++) {
        fmus[i].terminate(fmus[i].component);
        fmus[i].free_instance(fmus[i].component);
        close_library(fmus[i].library);
    }
    free(values_now);
    return 0;
}
