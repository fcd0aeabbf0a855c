/* ZooModelExchange: a Model Exchange only damped oscillator (model.yaml). */
#include "model.h"

void model_initialize(ModelVariables *m) {
    (void)m;
}

void model_derivatives(ModelVariables *m, double time) {
    (void)time;
    m->der_x = m->v;
    m->der_v = -m->k * m->x - m->c * m->v + m->F;
}

void model_outputs(ModelVariables *m, double time) {
    (void)time;
    m->a = m->der_v;
}
