/* Faulty: a test FMU that fails on purpose (see model.yaml). Not a plant. */
#define _POSIX_C_SOURCE 200809L /* pause() */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <unistd.h>

#include "model.h"

void model_initialize(ModelVariables *mv) { mv->integral = 0.0; }

void model_outputs(ModelVariables *mv, double time) {
    mv->y = time >= mv->nan_at - 1e-12 ? NAN : mv->integral;
    mv->arr[0] = mv->integral;
    mv->arr[1] = 2.0 * mv->integral;
    mv->arr[2] = 3.0 * mv->integral;
}

size_t model_fault_overrun(const ModelVariables *mv, unsigned int vr) {
    return vr == VR_arr && mv->overrun > 0 ? (size_t)mv->overrun : 0;
}

void model_step(ModelVariables *mv, double time, double h) {
    if (time + h >= mv->abort_at - 1e-12) abort(); /* a crashing FMU, on purpose */
    if (time + h >= mv->segfault_at - 1e-12) *(volatile int *)0 = 1; /* a segfault, on purpose */
    if (time + h >= mv->exit_at - 1e-12) exit(3);
    while (time + h >= mv->hang_at - 1e-12) pause(); /* a call that never returns */
    mv->integral += h * mv->u;
}

int model_check(const ModelVariables *mv, double time, char *message, size_t size) {
    if (time >= mv->fail_at - 1e-12) {
        snprintf(message, size, "failing on purpose (fail_at = %g s)", mv->fail_at);
        return 1;
    }
    return 0;
}
