/* ZooFeedthrough: direct feedthrough for algebraic-loop tests (model.yaml). */
#include "model.h"

void model_initialize(ModelVariables *m) { m->integral = 0.0; }

void model_outputs(ModelVariables *m, double time) {
    (void)time;
    m->y1 = m->k * m->u1 + m->c;
    m->y2 = m->u2;
    m->z = m->integral;
}

void model_step(ModelVariables *m, double time, double h) {
    (void)time;
    m->integral += h * (m->k * m->u1 + m->c); /* y1 over [t, t + h] with the inputs held */
}
