/* ZooVanDerPol: Van der Pol, integrated by fixed-step RK4 (model.yaml). */
#include "model.h"

void model_initialize(ModelVariables *m) {
    (void)m;
}

void model_derivatives(ModelVariables *m, double time) {
    (void)time;
    m->der_x0 = m->x1;
    m->der_x1 = m->mu * (1.0 - m->x0 * m->x0) * m->x1 - m->x0 + m->u;
}

void model_outputs(ModelVariables *m, double time) {
    (void)m;
    (void)time;
}
