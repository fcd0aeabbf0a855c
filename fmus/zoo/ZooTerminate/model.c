/* ZooTerminate: asks to terminate the simulation at terminate_at (model.yaml). */
#include "model.h"

void model_initialize(ModelVariables *m) {
    (void)m;
}

void model_derivatives(ModelVariables *m, double time) {
    (void)time;
    m->der_x = 1.0;
}

void model_outputs(ModelVariables *m, double time) {
    (void)m;
    (void)time;
}

void model_event_update(ModelVariables *m, double time, EventInfo *event) {
    if (time >= m->terminate_at - 1e-12) {
        event->terminate = true;
        return;
    }
    event->next_time_defined = true;
    event->next_time = m->terminate_at;
}
