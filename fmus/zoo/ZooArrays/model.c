/* ZooArrays: fixed and structural FMI 3.0 arrays (model.yaml). Fields are flat, row-major. */
#include "model.h"

static void counters(ModelVariables *m) {
    size_t i;
    for (i = 0; i < (size_t)m->n; i++) m->counts[i] = m->steps * (int32_t)(i + 1);
    m->bits[0] = m->steps % 2 == 0;
    m->bits[1] = m->steps % 2 != 0;
}

void model_initialize(ModelVariables *m) {
    m->steps = 0;
    counters(m);
}

void model_outputs(ModelVariables *m, double time) {
    size_t i, j;
    (void)time;
    for (i = 0; i < 2; i++) {
        m->y[i] = 0.0;
        for (j = 0; j < 3; j++) m->y[i] += m->K[i * 3 + j] * m->u[j];
    }
    for (i = 0; i < (size_t)m->n; i++) m->z[i] = m->gain * m->w[i] + (double)(i + 1);
}

void model_step(ModelVariables *m, double time, double h) {
    (void)time;
    (void)h;
    m->steps += 1;
    counters(m);
}
