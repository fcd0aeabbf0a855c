/* What the native controller FMUs (LongitudinalMPC, LateralMPC) share: a clock for solve_time,
 * clipping, the sampling grid of a controller inside an FMU's doStep, the verdict that
 * model_check reports, and OSQP's runtime settings. Header-only (static functions): each
 * controller's model.c includes it once; the export copies it into the FMU's sources/. */
#ifndef SAMPLED_CONTROLLER_H
#define SAMPLED_CONTROLLER_H

#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200112L /* clock_gettime under -std=c99 */
#endif
#include <math.h>
#include <stdio.h>
#include <string.h>
#ifdef _WIN32
#include <windows.h>
#else
#include <time.h>
#endif

#include "model.h"
#include "osqp.h"

enum { VERDICT_OK = 0, VERDICT_ERROR = 1 }; /* or MODEL_CHECK_WARNING (model.h) */

/* The verdict of the last doStep, as model_check returns it, and its message. */
typedef struct {
    int verdict;
    char message[256];
} Verdict;

/* The grid start + k sample_period in integer nanoseconds (as cosim and the Python controller
 * FMU count), fixed by the first doStep. */
typedef struct {
    int started;
    long long next_ns, sample_ns;
} SampleClock;

/* A monotonic clock [s] for the solve_time output (OSQP's generated code has no timers). */
static double wall_seconds(void) {
#ifdef _WIN32
    LARGE_INTEGER count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return (double)count.QuadPart / (double)frequency.QuadPart;
#else
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
#endif
}

static double clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

static void sample_clock_reset(SampleClock *clock, double sample_period) {
    clock->started = 0;
    clock->next_ns = 0;
    clock->sample_ns = llround(sample_period * 1e9);
}

/* 1 if the controller samples in the doStep from `time` (then the clock moves on), 0 if it holds
 * its outputs; -1 (with the verdict set) when the step does not divide the sample period. */
static int sample_due(SampleClock *clock, Verdict *verdict, double time, double h) {
    long long t_ns = llround(time * 1e9), h_ns = llround(h * 1e9);
    if (!clock->started) {
        if (h_ns <= 0 || h_ns > clock->sample_ns || clock->sample_ns % h_ns) {
            snprintf(verdict->message, sizeof verdict->message, "communication step %g s does not divide the "
                     "controller's sample_period %g s: the controller would sample off its grid", h,
                     (double)clock->sample_ns / 1e9);
            verdict->verdict = VERDICT_ERROR;
            return -1;
        }
        clock->next_ns = t_ns;
        clock->started = 1;
    }
    if (t_ns < clock->next_ns) return 0;
    clock->next_ns += clock->sample_ns;
    return 1;
}

static int verdict_report(const Verdict *verdict, char *message, size_t size) {
    if (verdict->verdict == VERDICT_OK) return 0;
    snprintf(message, size, "%s", verdict->message);
    return verdict->verdict;
}

/* The FMU's solver parameters into the generated solver (the rest stays as generated). */
static void apply_settings(OSQPSolver *solver, double eps_abs, double eps_rel, int max_iter, int check_termination,
                           int warm_start) {
    OSQPSettings settings = *solver->settings;
    settings.eps_abs = eps_abs;
    settings.eps_rel = eps_rel;
    settings.max_iter = max_iter;
    settings.check_termination = check_termination;
    settings.warm_starting = warm_start ? 1 : 0;
    osqp_update_settings(solver, &settings);
}

/* One solve and the failure policy of controllers/qp.py's QPSolver: the plan and the duals are
 * kept on success; a failure holds the caller's plan (it shifts it) with a warning, and fails
 * for good before any plan or after more than `limit` failures in a row. Writes the iterations,
 * the wall time of osqp_solve and OSQP's status. 1 solved, 0 hold the shifted plan, -1 error. */
static int solve_with_policy(OSQPSolver *solver, int n, int m, double *plan, double *duals, int *have_plan,
                             int *failures, int limit, int accept_inaccurate, Verdict *verdict,
                             double *iterations, double *solve_time, double *status_out) {
    double started = wall_seconds();
    OSQPInt status;
    int i;
    osqp_solve(solver);
    *solve_time = wall_seconds() - started;
    status = solver->info->status_val;
    *iterations = (double)solver->info->iter;
    *status_out = (double)status;
    if (status == OSQP_SOLVED || (accept_inaccurate && status == OSQP_SOLVED_INACCURATE)) {
        for (i = 0; i < n; i++) plan[i] = solver->solution->x[i];
        for (i = 0; i < m; i++) duals[i] = solver->solution->y[i];
        *have_plan = 1;
        *failures = 0;
        return 1;
    }
    (*failures)++;
    if (!*have_plan) {
        snprintf(verdict->message, sizeof verdict->message, "QP failed (OSQP status %d) and no feasible plan was "
                 "found since the start", (int)status);
        verdict->verdict = VERDICT_ERROR;
        return -1;
    }
    if (*failures > limit) {
        snprintf(verdict->message, sizeof verdict->message, "QP failed (OSQP status %d) %d times in a row "
                 "(max_consecutive_fallbacks = %d)", (int)status, *failures, limit);
        verdict->verdict = VERDICT_ERROR;
        return -1;
    }
    snprintf(verdict->message, sizeof verdict->message, "QP failed (OSQP status %d): holding the shifted previous "
             "plan (%d in a row)", (int)status, *failures);
    verdict->verdict = MODEL_CHECK_WARNING;
    return 0;
}

#endif /* SAMPLED_CONTROLLER_H */
