/* messages.c - message layouts (see messages.h and docs/protocol.md). */
#include "messages.h"

#include <string.h>

#define BODY_CAP CR_MAX_PAYLOAD

static size_t finish(uint8_t type, const cr_writer *w, uint8_t *out, size_t cap)
{
    if (!w->ok) {
        return 0;
    }
    return cr_frame_encode(type, w->data, w->len, out, cap);
}

#define WRITER(name, buf) cr_writer name = {buf, sizeof(buf), 0, true}

size_t cr_msg_encode_hello_request(const cr_msg_hello_request *m, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    cr_put_u8(&w, m->protocol_version);
    cr_put_u16(&w, m->watchdog_ms);
    return finish(CR_MSG_HELLO_REQUEST, &w, out, cap);
}

size_t cr_msg_encode_hello(const cr_msg_hello *m, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    cr_put_bytes(&w, (const uint8_t *)m->device_id, sizeof(m->device_id));
    cr_put_bytes(&w, m->firmware, 3);
    cr_put_u32(&w, m->counts_per_rev);
    cr_put_f32(&w, m->gear_ratio);
    cr_put_f32(&w, m->current_limit);
    cr_put_u8(&w, m->protocol_version);
    cr_put_u16(&w, m->watchdog_ms);
    if (m->protocol_version >= 2) {
        cr_put_u32(&w, m->capabilities);
        cr_put_u16(&w, m->render_rate_hz);
        cr_put_u16(&w, m->sample_rate_hz);
    }
    return finish(CR_MSG_HELLO, &w, out, cap);
}

size_t cr_msg_encode_sample(const cr_msg_sample *m, uint8_t type, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    cr_put_u32(&w, m->seq);
    cr_put_u64(&w, m->time_us);
    cr_put_u32(&w, (uint32_t)m->encoder_count);
    cr_put_f32(&w, m->current);
    cr_put_u16(&w, m->status);
    cr_put_u16(&w, m->faults);
    cr_put_u32(&w, m->last_command_seq);
    if (type == CR_MSG_RENDER_SAMPLE) {
        cr_put_f32(&w, m->phi);
        cr_put_f32(&w, m->phi_dot);
        cr_put_f32(&w, m->theta);
        cr_put_f32(&w, m->torque);
        cr_put_u8(&w, m->phase);
        cr_put_u32(&w, m->slip_events);
    } else if (type != CR_MSG_SAMPLE) {
        return 0;
    }
    return finish(type, &w, out, cap);
}

size_t cr_msg_encode_command(const cr_msg_command *m, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    cr_put_u32(&w, m->seq);
    cr_put_f32(&w, m->current_setpoint);
    cr_put_u8(&w, m->flags);
    cr_put_u32(&w, m->sample_seq);
    return finish(CR_MSG_COMMAND, &w, out, cap);
}

size_t cr_msg_encode_fault(const cr_msg_fault *m, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    cr_put_u64(&w, m->time_us);
    cr_put_u16(&w, m->faults);
    size_t n = 0;
    while (n < CR_MAX_REASON && m->reason[n] != 0) {
        n++;
    }
    cr_put_bytes(&w, (const uint8_t *)m->reason, n);
    return finish(CR_MSG_FAULT, &w, out, cap);
}

size_t cr_msg_encode_render_params(const cr_msg_render_params *m, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    cr_put_u32(&w, m->seq);
    for (size_t i = 0; i < CR_RENDER_FLOATS; i++) {
        cr_put_f32(&w, m->value[i]);
    }
    cr_put_u8(&w, (uint8_t)m->motor_sign);
    cr_put_u16(&w, m->render_watchdog_ms);
    return finish(CR_MSG_RENDER_PARAMS, &w, out, cap);
}

size_t cr_msg_encode_reply(const cr_msg_reply *m, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    cr_put_u32(&w, m->seq);
    cr_put_u8(&w, m->request);
    cr_put_u8(&w, m->result);
    cr_put_u8(&w, m->field);
    cr_put_f32(&w, m->bound);
    return finish(CR_MSG_REPLY, &w, out, cap);
}

size_t cr_msg_encode_render_control(const cr_msg_render_control *m, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    cr_put_u32(&w, m->seq);
    cr_put_u8(&w, m->start);
    return finish(CR_MSG_RENDER_CONTROL, &w, out, cap);
}

size_t cr_msg_encode_render_model(const cr_msg_render_model *m, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    if (m->count > CR_MODEL_MAX_VALUES) {
        return 0;
    }
    cr_put_u32(&w, m->seq);
    cr_put_u8(&w, m->op);
    cr_put_u8(&w, m->component);
    cr_put_u8(&w, m->kind);
    cr_put_u8(&w, m->offset);
    for (size_t i = 0; i < m->count; i++) {
        cr_put_f32(&w, m->value[i]);
    }
    return finish(CR_MSG_RENDER_MODEL, &w, out, cap);
}

size_t cr_msg_encode_model_reply(const cr_msg_model_reply *m, uint8_t *out, size_t cap)
{
    uint8_t body[BODY_CAP];
    WRITER(w, body);
    cr_put_u32(&w, m->seq);
    cr_put_u8(&w, m->op);
    cr_put_u8(&w, m->result);
    cr_put_u8(&w, m->component);
    cr_put_u8(&w, m->field);
    cr_put_f32(&w, m->bound);
    return finish(CR_MSG_MODEL_REPLY, &w, out, cap);
}

#define READER(name, body, n) cr_reader name = {body, n, 0, true}

int cr_msg_decode_hello_request(const uint8_t *body, size_t n, cr_msg_hello_request *m)
{
    READER(r, body, n);
    m->protocol_version = cr_get_u8(&r);
    m->watchdog_ms = cr_get_u16(&r);
    return r.ok && r.pos == n;
}

int cr_msg_decode_command(const uint8_t *body, size_t n, cr_msg_command *m)
{
    READER(r, body, n);
    m->seq = cr_get_u32(&r);
    m->current_setpoint = cr_get_f32(&r);
    m->flags = cr_get_u8(&r);
    m->sample_seq = cr_get_u32(&r);
    return r.ok && r.pos == n;
}

int cr_msg_decode_render_params(const uint8_t *body, size_t n, cr_msg_render_params *m)
{
    READER(r, body, n);
    m->seq = cr_get_u32(&r);
    for (size_t i = 0; i < CR_RENDER_FLOATS; i++) {
        m->value[i] = cr_get_f32(&r);
    }
    m->motor_sign = (int8_t)cr_get_u8(&r);
    m->render_watchdog_ms = cr_get_u16(&r);
    return r.ok && r.pos == n;
}

int cr_msg_decode_render_control(const uint8_t *body, size_t n, cr_msg_render_control *m)
{
    READER(r, body, n);
    m->seq = cr_get_u32(&r);
    m->start = cr_get_u8(&r);
    return r.ok && r.pos == n;
}

int cr_msg_decode_render_model(const uint8_t *body, size_t n, cr_msg_render_model *m)
{
    if (n < 8u || (n - 8u) % 4u != 0u || (n - 8u) / 4u > CR_MODEL_MAX_VALUES) {
        return 0;
    }
    READER(r, body, n);
    m->seq = cr_get_u32(&r);
    m->op = cr_get_u8(&r);
    m->component = cr_get_u8(&r);
    m->kind = cr_get_u8(&r);
    m->offset = cr_get_u8(&r);
    m->count = (uint8_t)((n - 8u) / 4u);
    for (size_t i = 0; i < m->count; i++) {
        m->value[i] = cr_get_f32(&r);
    }
    return r.ok && r.pos == n;
}
