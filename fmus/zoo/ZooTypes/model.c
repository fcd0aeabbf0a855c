/* ZooTypes: every FMI type echoed, and counters at the ends of the integer ranges (model.yaml). */
#include <stdio.h>
#include <string.h>

#include "model.h"

static void write_label(ModelVariables *m) {
    snprintf(m->label, sizeof(m->label), "%s%d", m->prefix, (int)m->steps);
}

static void write_blob(ModelVariables *m) {
    m->blob[0] = (unsigned char)(m->steps & 0xff);
    m->blob[1] = 0;
    m->blob[2] = 255;
    m->blob_size = 3;
}

void model_initialize(ModelVariables *m) {
    m->steps = m->steps0;
    m->flag = m->flag0;
    m->mode = m->mode0;
    m->count = m->count0;
    m->ucount = m->ucount0;
    write_label(m);
    write_blob(m);
}

void model_outputs(ModelVariables *m, double time) {
    (void)time;
    m->real_out = m->scale * m->real_in;
    m->int_out = m->int_in;
    m->bool_out = m->bool_in;
    memcpy(m->string_out, m->string_in, sizeof(m->string_out));
    m->enum_out = m->enum_in;
    m->f32_out = m->f32_in;
    m->i8_out = m->i8_in;
    m->u8_out = m->u8_in;
    m->i16_out = m->i16_in;
    m->u16_out = m->u16_in;
    m->u32_out = m->u32_in;
    m->i64_out = m->i64_in;
    m->u64_out = m->u64_in;
    memcpy(m->binary_out, m->binary_in, m->binary_in_size);
    m->binary_out_size = m->binary_in_size;
}

void model_step(ModelVariables *m, double time, double h) {
    (void)time;
    (void)h;
    m->steps += 1;
    m->flag = !m->flag;
    m->mode = m->mode % 3 + 1;
    m->count += 1;
    m->ucount += 1u; /* unsigned: wraps to 0 after 2^64 - 1 */
    write_label(m);
    write_blob(m);
}
