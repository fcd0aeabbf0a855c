/* ZooBouncingBall: state events, a time event and settable initial states (model.yaml). */
#include "model.h"

void model_initialize(ModelVariables *m) {
    m->bounces = 0;
    m->resting = 0;
    m->kicked = 0;
}

void model_derivatives(ModelVariables *m, double time) {
    (void)time;
    m->der_h = m->resting ? 0.0 : m->v;
    m->der_v = m->resting ? 0.0 : -m->g;
}

void model_outputs(ModelVariables *m, double time) {
    (void)m;
    (void)time;
}

void model_event_update(ModelVariables *m, double time, EventInfo *event) {
    if (!m->kicked && time >= m->kick_at - 1e-12) { /* the time event */
        m->kicked = 1;
        m->resting = 0;
        m->v += m->kick;
        event->states_changed = true;
    }
    if (!m->resting && m->h <= 0.0 && m->v < 0.0) { /* the state event: a bounce */
        m->h = 0.0;
        m->v = -m->e * m->v;
        m->bounces += 1;
        if (m->v < m->v_min) {
            m->v = 0.0;
            m->resting = 1;
        }
        event->states_changed = true;
    }
    event->next_time_defined = !m->kicked;
    event->next_time = m->kick_at;
}
