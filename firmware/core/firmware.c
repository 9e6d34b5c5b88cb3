/*
 * firmware.c - the firmware core (see firmware.h, docs/protocol.md, docs/firmware.md).
 *
 * Safety rules (the device protects itself whatever the host does):
 *  - output off at reset and after every handshake; after a watchdog reset RESET is latched;
 *  - output on only while the last command asked for ENABLE and no fault is latched;
 *    the set-point is clamped to the current limit;
 *  - a watchdog re-armed by every valid COMMAND latches WATCHDOG if the host falls silent while
 *    the output is on (watchdog_ms while the host renders, render_watchdog_ms while the device
 *    renders); with the output off a lapse only disarms it;
 *  - e-stop (command or input), over-current, joint range and velocity limit (while the output
 *    is on) latch; everything latched stays until CLEAR_FAULTS without ESTOP.
 */
#include "firmware.h"

#include <math.h>
#include <string.h>

static void send_frame(cr_fw *fw, const uint8_t *frame, size_t n)
{
    if (n == 0) {
        return;
    }
    if (fw->resync) {
        const uint8_t zero = 0; /* close the frame cut by the last partial write */
        if (hal_uart_write(fw->board, &zero, 1) == 1) {
            fw->resync = false;
        }
    }
    size_t written = hal_uart_write(fw->board, frame, n);
    if (written < n) {
        fw->output_overflows++;
        fw->resync = fw->resync || written > 0;
    }
}

static void output_off(cr_fw *fw)
{
    fw->enabled = false;
    fw->rendering = false;
    fw->setpoint = 0.0f;
    fw->applied = 0.0f;
    fw->output_on = false;
    hal_set_current(fw->board, 0.0f);
    hal_set_output_enable(fw->board, false);
}

static void latch(cr_fw *fw, uint16_t fault, const char *reason)
{
    bool fresh = (fw->faults & fault) == 0;
    fw->faults = (uint16_t)(fw->faults | fault);
    output_off(fw);
    if (fresh && fw->report_count < CR_MAX_REPORTS) {
        fw->report_time[fw->report_count] = fw->time_us;
        fw->report_faults[fw->report_count] = fw->faults;
        fw->report_reason[fw->report_count] = reason;
        fw->report_count++;
    }
}

static void flush_reports(cr_fw *fw)
{
    for (uint32_t i = 0; i < fw->report_count; i++) {
        cr_msg_fault m;
        memset(&m, 0, sizeof(m));
        m.time_us = fw->report_time[i];
        m.faults = fw->report_faults[i];
        strncpy(m.reason, fw->report_reason[i], CR_MAX_REASON);
        uint8_t frame[CR_MAX_ENCODED + 1u];
        send_frame(fw, frame, cr_msg_encode_fault(&m, frame, sizeof(frame)));
    }
    fw->report_count = 0;
}

void cr_fw_init(cr_fw *fw, const cr_config *cfg, cr_board *board, cr_reset_cause cause)
{
    memset(fw, 0, sizeof(*fw));
    fw->cfg = *cfg;
    if (fw->cfg.tick_hz == 0) {
        fw->cfg.tick_hz = 10000u;
    }
    if (fw->cfg.sample_hz == 0 || fw->cfg.sample_hz > fw->cfg.tick_hz) {
        fw->cfg.sample_hz = fw->cfg.tick_hz < 1000u ? fw->cfg.tick_hz : 1000u;
    }
    if (fw->cfg.max_protocol == 0 || fw->cfg.max_protocol > CR_PROTOCOL_VERSION) {
        fw->cfg.max_protocol = CR_PROTOCOL_VERSION;
    }
    if (fw->cfg.watchdog_ms == 0 || fw->cfg.watchdog_ms > CR_MAX_WATCHDOG_MS) {
        fw->cfg.watchdog_ms = CR_DEFAULT_WATCHDOG_MS;
    }
    fw->board = board;
    fw->tick_us = 1000000u / fw->cfg.tick_hz;
    fw->sample_div = fw->cfg.tick_hz / fw->cfg.sample_hz;
    fw->protocol = 1;
    fw->watchdog_ms = fw->cfg.watchdog_ms;
    cr_decoder_init(&fw->decoder);
    output_off(fw);
    if (cause == CR_RESET_WATCHDOG) {
        latch(fw, CR_F_RESET, "reset by the independent watchdog");
    }
}

static float clampf(float v, float limit)
{
    return v > limit ? limit : (v < -limit ? -limit : v);
}

uint16_t cr_fw_status_word(const cr_fw *fw)
{
    uint16_t status = 0;
    if (fw->output_on) {
        status |= CR_ST_ENABLED;
    }
    if (fw->faults & CR_F_ESTOP) {
        status |= CR_ST_ESTOPPED;
    }
    if (fw->faults) {
        status |= CR_ST_FAULTED;
    }
    if (fw->current_limited) {
        status |= CR_ST_CURRENT_LIMITED;
    }
    if (fw->watchdog_armed) {
        status |= CR_ST_WATCHDOG_ARMED;
    }
    if (fw->rendering) {
        status |= CR_ST_RENDERING;
    }
    return status;
}

static void send_sample(cr_fw *fw, int32_t count, float measured)
{
    cr_msg_sample m;
    fw->sample_seq++;
    m.seq = fw->sample_seq;
    m.time_us = fw->time_us;
    m.encoder_count = count;
    m.current = measured;
    m.status = cr_fw_status_word(fw);
    m.faults = fw->faults;
    m.last_command_seq = fw->last_command_seq;
    m.phi = fw->phi;
    m.phi_dot = fw->estimator.velocity;
    m.theta = fw->theta;
    m.torque = fw->rendering ? fw->torque : 0.0f;
    m.phase = fw->phase;
    m.slip_events = fw->slip_events;
    uint8_t type = fw->protocol >= 2 ? CR_MSG_RENDER_SAMPLE : CR_MSG_SAMPLE;
    uint8_t frame[CR_MAX_ENCODED + 1u];
    send_frame(fw, frame, cr_msg_encode_sample(&m, type, frame, sizeof(frame)));
    fw->samples_sent++;
}

static void check_watchdog(cr_fw *fw)
{
    uint32_t ms = fw->rendering ? fw->params.render_watchdog_ms : fw->watchdog_ms;
    if (fw->watchdog_armed && fw->time_us - fw->last_command_us > (uint64_t)ms * 1000u) {
        fw->watchdog_armed = false;
        if (fw->enabled) {
            latch(fw, CR_F_WATCHDOG, fw->rendering ? "no heartbeat while rendering"
                                                   : "no command within the watchdog time");
        } else {
            fw->setpoint = 0.0f; /* output already off: nothing to protect */
        }
    }
}

static float render(cr_fw *fw, int32_t count)
{
    const cr_render_params *p = &fw->params;
    float phi = p->rad_per_count * (float)count - p->joint_zero;
    fw->phi = phi;
    cr_estimator_update(&fw->estimator, phi);
    float v = fw->estimator.velocity;
    float a = fw->estimator.acceleration;
    cr_model_events events;
    fw->torque = cr_render_step(&fw->render_model, &fw->render_state, phi, v, a,
                                fw->estimator.dt, &events);
    cr_render_theta_phase(&fw->render_model, &fw->render_state, &fw->theta, &fw->phase);
    for (uint32_t i = 0; i < events.count && i < CR_MAX_EVENTS; i++) {
        if (events.phase[i] == CR_PHASE_SLIP) {
            fw->slip_events++;
        }
    }
    if (events.count > CR_MAX_EVENTS) {
        fw->slip_events += (events.count - CR_MAX_EVENTS) / 2u;
    }
    if (phi < p->joint_min || phi > p->joint_max) {
        latch(fw, CR_F_JOINT_RANGE, "joint angle outside the allowed range");
        return 0.0f;
    }
    if (fabsf(v) > p->velocity_limit) {
        latch(fw, CR_F_VELOCITY, "joint velocity over the limit");
        return 0.0f;
    }
    bool saturated = false;
    float current = p->motor_sign * cr_actuator_current(&p->actuator, fw->torque, v, &saturated);
    if (!isfinite(current)) {
        latch(fw, CR_F_INTERNAL, "non-finite rendered current");
        return 0.0f;
    }
    fw->current_limited = saturated || fabsf(current) > fw->cfg.current_limit;
    return clampf(current, fw->cfg.current_limit);
}

void cr_fw_tick(cr_fw *fw)
{
    fw->time_us += fw->tick_us;
    fw->tick_count++;
    if (hal_estop_input(fw->board)) {
        latch(fw, CR_F_ESTOP, "e-stop input");
    }
    check_watchdog(fw);
    int32_t count = hal_encoder_count(fw->board);
    float measured = hal_measured_current(fw->board);
    float out = 0.0f;
    if (fw->rendering) {
        out = render(fw, count);
    } else {
        out = fw->setpoint;
        if (fw->params_valid) {
            fw->phi = fw->params.rad_per_count * (float)count - fw->params.joint_zero;
        }
    }
    bool on = fw->enabled && fw->faults == 0;
    fw->output_on = on;
    fw->applied = on ? out : 0.0f;
    hal_set_current(fw->board, fw->applied);
    hal_set_output_enable(fw->board, on);
    if (fabsf(measured) > CR_OVERCURRENT_FACTOR * fw->cfg.current_limit) {
        latch(fw, CR_F_OVERCURRENT, "measured current over the limit");
    }
    if (++fw->sample_phase >= fw->sample_div) {
        fw->sample_phase = 0;
        send_sample(fw, count, measured);
    }
    flush_reports(fw);
}

static void send_reply(cr_fw *fw, uint32_t seq, uint8_t request, uint8_t result, uint8_t field,
                       float bound)
{
    cr_msg_reply m = {seq, request, result, field, bound};
    uint8_t frame[CR_MAX_ENCODED + 1u];
    send_frame(fw, frame, cr_msg_encode_reply(&m, frame, sizeof(frame)));
}

static void handle_hello_request(cr_fw *fw, const cr_msg_hello_request *req)
{
    fw->watchdog_ms = req->watchdog_ms > 0 && req->watchdog_ms <= CR_MAX_WATCHDOG_MS
                          ? req->watchdog_ms
                          : fw->cfg.watchdog_ms;
    output_off(fw);
    fw->watchdog_armed = false;
    fw->params_valid = false;
    fw->model_uploaded = false;
    fw->stage_open = false;
    fw->commit_answered = false;
    uint8_t version = req->protocol_version >= 2 ? 2u : 1u;
    fw->protocol = version < fw->cfg.max_protocol ? version : fw->cfg.max_protocol;
    cr_msg_hello m;
    memset(&m, 0, sizeof(m));
    memcpy(m.device_id, fw->cfg.device_id, sizeof(m.device_id));
    m.firmware[0] = CR_FIRMWARE_MAJOR;
    m.firmware[1] = CR_FIRMWARE_MINOR;
    m.firmware[2] = CR_FIRMWARE_PATCH;
    m.counts_per_rev = fw->cfg.counts_per_rev;
    m.gear_ratio = fw->cfg.gear_ratio;
    m.current_limit = fw->cfg.current_limit;
    m.protocol_version = fw->protocol;
    m.watchdog_ms = fw->watchdog_ms;
    bool withhold = (fw->cfg.capabilities & CR_CAP_WITHHOLD_COMPONENTS) != 0;
    m.capabilities = (fw->cfg.capabilities & ~CR_CAP_WITHHOLD_COMPONENTS) | CR_CAP_RENDER |
                     (withhold ? 0u : CR_CAP_COMPONENTS);
    m.render_rate_hz = (uint16_t)(fw->cfg.tick_hz > 65535u ? 65535u : fw->cfg.tick_hz);
    m.sample_rate_hz = (uint16_t)fw->cfg.sample_hz;
    uint8_t frame[CR_MAX_ENCODED + 1u];
    send_frame(fw, frame, cr_msg_encode_hello(&m, frame, sizeof(frame)));
}

static void handle_command(cr_fw *fw, const cr_msg_command *c)
{
    fw->commands_received++;
    fw->last_command_us = fw->time_us;
    fw->last_command_seq = c->seq;
    fw->watchdog_armed = true;
    if (c->flags & CR_CMD_ESTOP) {
        latch(fw, CR_F_ESTOP, "e-stop requested by the host");
    } else if (c->flags & CR_CMD_CLEAR_FAULTS) {
        fw->faults = 0;
        output_off(fw);
        return;
    }
    if (!isfinite(c->current_setpoint)) {
        latch(fw, CR_F_COMMAND_INVALID, "non-finite current setpoint");
    }
    bool enable = (c->flags & CR_CMD_ENABLE) != 0 && fw->faults == 0;
    if (fw->rendering) {
        /* A heartbeat: ENABLE keeps the rendered output on, its absence ends rendering. */
        if (!enable) {
            output_off(fw);
        }
        return;
    }
    fw->enabled = enable;
    float setpoint = enable ? c->current_setpoint : 0.0f;
    fw->current_limited = fabsf(setpoint) > fw->cfg.current_limit;
    fw->setpoint = clampf(setpoint, fw->cfg.current_limit);
    /* The new set-point reaches the amplifier now, not at the next tick. */
    fw->applied = fw->setpoint;
    fw->output_on = enable;
    hal_set_current(fw->board, fw->applied);
    hal_set_output_enable(fw->board, enable);
}

/* Validate uploaded parameters; returns CR_OK or an error with the field and bound set. */
static uint8_t validate(const cr_fw *fw, const cr_msg_render_params *m, uint8_t *field,
                        float *bound)
{
    const float *v = m->value;
    for (uint8_t i = 0; i < CR_RENDER_FLOATS; i++) {
        if (!isfinite(v[i])) {
            *field = i;
            *bound = 0.0f;
            return CR_ERR_RANGE;
        }
    }
#define REQUIRE(index, ok, limit)                                                                 \
    do {                                                                                         \
        if (!(ok)) {                                                                             \
            *field = (index);                                                                    \
            *bound = (limit);                                                                    \
            return CR_ERR_RANGE;                                                                 \
        }                                                                                        \
    } while (0)
    REQUIRE(CR_P_INERTIA, v[CR_P_INERTIA] >= 1e-6f && v[CR_P_INERTIA] <= 1.0f, 1e-6f);
    REQUIRE(CR_P_STIFFNESS, v[CR_P_STIFFNESS] > 0.0f && v[CR_P_STIFFNESS] <= 1e4f, 1e4f);
    REQUIRE(CR_P_MAX_STATIC, v[CR_P_MAX_STATIC] > 0.0f, 0.0f);
    REQUIRE(CR_P_KINETIC, v[CR_P_KINETIC] >= 0.0f && v[CR_P_KINETIC] < v[CR_P_MAX_STATIC],
            v[CR_P_MAX_STATIC]);
    REQUIRE(CR_P_GEAR_FRICTION, v[CR_P_GEAR_FRICTION] >= 0.0f && v[CR_P_GEAR_FRICTION] <= 10.0f,
            10.0f);
    REQUIRE(CR_P_COMPENSATION_GAIN,
            v[CR_P_COMPENSATION_GAIN] >= 0.0f && v[CR_P_COMPENSATION_GAIN] <= 1.0f, 1.0f);
    REQUIRE(CR_P_SMOOTHING_VELOCITY, v[CR_P_SMOOTHING_VELOCITY] > 0.0f, 0.0f);
    REQUIRE(CR_P_TORQUE_PER_AMP, v[CR_P_TORQUE_PER_AMP] > 0.0f, 0.0f);
    float device_torque = fw->cfg.current_limit * v[CR_P_TORQUE_PER_AMP];
    if (!(v[CR_P_TORQUE_LIMIT] > 0.0f && v[CR_P_TORQUE_LIMIT] <= device_torque * 1.0001f)) {
        *field = CR_P_TORQUE_LIMIT;
        *bound = device_torque;
        return CR_ERR_DELIVERABLE;
    }
    REQUIRE(CR_P_RAD_PER_COUNT, v[CR_P_RAD_PER_COUNT] != 0.0f, 0.0f);
    REQUIRE(CR_P_JOINT_MIN, v[CR_P_JOINT_MIN] < v[CR_P_JOINT_MAX], v[CR_P_JOINT_MAX]);
    REQUIRE(CR_P_VELOCITY_LIMIT, v[CR_P_VELOCITY_LIMIT] > 0.0f, 0.0f);
    REQUIRE(CR_P_DAMPING, v[CR_P_DAMPING] >= 0.0f, 0.0f);
    float nyquist = 0.5f * (float)fw->cfg.tick_hz;
    REQUIRE(CR_P_VELOCITY_CUTOFF,
            v[CR_P_VELOCITY_CUTOFF] > 0.0f && v[CR_P_VELOCITY_CUTOFF] < nyquist, nyquist);
    REQUIRE(CR_P_ACCELERATION_CUTOFF,
            v[CR_P_ACCELERATION_CUTOFF] > 0.0f && v[CR_P_ACCELERATION_CUTOFF] < nyquist, nyquist);
    REQUIRE(CR_P_MOTOR_SIGN, m->motor_sign == 1 || m->motor_sign == -1, 1.0f);
    REQUIRE(CR_P_RENDER_WATCHDOG, m->render_watchdog_ms <= CR_MAX_WATCHDOG_MS,
            (float)CR_MAX_WATCHDOG_MS);
#undef REQUIRE
    /* Passivity of the rendered spring at this device's period (Colgate & Schenkel):
     * b > K T / 2, so K < 2 b / T. */
    float period = 1.0f / (float)fw->cfg.tick_hz;
    float k_max = 2.0f * v[CR_P_DAMPING] / period;
    if (!(v[CR_P_STIFFNESS] < k_max)) {
        *field = CR_P_STIFFNESS;
        *bound = k_max;
        return CR_ERR_PASSIVITY;
    }
    /* The peak of the rendering must be deliverable: T_smax + compensation <= torque limit. */
    float headroom = v[CR_P_TORQUE_LIMIT] - v[CR_P_COMPENSATION_GAIN] * v[CR_P_GEAR_FRICTION];
    if (!(v[CR_P_MAX_STATIC] <= headroom)) {
        *field = CR_P_MAX_STATIC;
        *bound = headroom;
        return CR_ERR_DELIVERABLE;
    }
    return CR_OK;
}

static void handle_render_params(cr_fw *fw, const cr_msg_render_params *m)
{
    uint8_t field = CR_P_NONE;
    float bound = 0.0f;
    uint8_t result = fw->rendering ? (uint8_t)CR_ERR_BUSY : validate(fw, m, &field, &bound);
    if (result == CR_OK) {
        const float *v = m->value;
        cr_render_params *p = &fw->params;
        p->inertia = v[CR_P_INERTIA];
        p->stiffness = v[CR_P_STIFFNESS];
        p->kinetic = v[CR_P_KINETIC];
        p->max_static = v[CR_P_MAX_STATIC];
        p->actuator.gear_friction = v[CR_P_GEAR_FRICTION];
        p->actuator.compensation_gain = v[CR_P_COMPENSATION_GAIN];
        p->actuator.smoothing_velocity = v[CR_P_SMOOTHING_VELOCITY];
        p->actuator.torque_per_amp = v[CR_P_TORQUE_PER_AMP];
        p->actuator.torque_limit = v[CR_P_TORQUE_LIMIT];
        p->rad_per_count = v[CR_P_RAD_PER_COUNT];
        p->joint_zero = v[CR_P_JOINT_ZERO];
        p->joint_min = v[CR_P_JOINT_MIN];
        p->joint_max = v[CR_P_JOINT_MAX];
        p->velocity_limit = v[CR_P_VELOCITY_LIMIT];
        p->damping = v[CR_P_DAMPING];
        p->velocity_cutoff_hz = v[CR_P_VELOCITY_CUTOFF];
        p->acceleration_cutoff_hz = v[CR_P_ACCELERATION_CUTOFF];
        p->motor_sign = (float)m->motor_sign;
        p->render_watchdog_ms =
            m->render_watchdog_ms ? m->render_watchdog_ms : (uint16_t)CR_DEFAULT_RENDER_WATCHDOG_MS;
        fw->model.inertia = p->inertia;
        fw->model.stiffness = p->stiffness;
        fw->model.kinetic = p->kinetic;
        fw->model.max_static = p->max_static;
        /* New parameters render the paper model until a RENDER_MODEL replaces it. */
        cr_render_model_stick_slip(&fw->render_model, &fw->model);
        fw->model_uploaded = false;
        fw->stage_open = false;
        fw->commit_answered = false;
        fw->params_valid = true;
    }
    send_reply(fw, m->seq, CR_MSG_RENDER_PARAMS, result, field, bound);
}

static void handle_render_control(cr_fw *fw, const cr_msg_render_control *m)
{
    uint8_t result = CR_OK;
    if (!m->start) {
        output_off(fw);
    } else if (!fw->params_valid || fw->stage_open) {
        /* Nothing accepted, or a RENDER_MODEL upload begun and not committed: rendering the
         * model it is replacing would not be what the host asked for. */
        result = CR_ERR_NO_PARAMS;
    } else if (fw->faults) {
        result = CR_ERR_FAULTED;
    } else {
        const cr_render_params *p = &fw->params;
        float phi = p->rad_per_count * (float)hal_encoder_count(fw->board) - p->joint_zero;
        cr_estimator_init(&fw->estimator, p->velocity_cutoff_hz, p->acceleration_cutoff_hz,
                          1.0f / (float)fw->cfg.tick_hz);
        cr_estimator_reset(&fw->estimator, phi);
        cr_render_init(&fw->render_model, &fw->render_state, phi, 0.0f);
        cr_render_theta_phase(&fw->render_model, &fw->render_state, &fw->theta, &fw->phase);
        fw->phi = phi;
        fw->torque = 0.0f;
        fw->slip_events = 0;
        fw->rendering = true;
        fw->enabled = true;
        fw->watchdog_armed = true;
        fw->last_command_us = fw->time_us;
    }
    send_reply(fw, m->seq, CR_MSG_RENDER_CONTROL, result, CR_P_NONE, 0.0f);
}

static void send_model_reply(cr_fw *fw, const cr_msg_render_model *m, uint8_t result,
                             const cr_refusal *why)
{
    cr_msg_model_reply r = {m->seq, m->op, result, why->component, why->field, why->bound};
    uint8_t frame[CR_MAX_ENCODED + 1u];
    send_frame(fw, frame, cr_msg_encode_model_reply(&r, frame, sizeof(frame)));
}

/* The limits a component model is checked against: RENDER_PARAMS and this device's period. */
static cr_render_limits model_limits(const cr_fw *fw)
{
    const cr_render_params *p = &fw->params;
    cr_render_limits limits;
    limits.period = 1.0f / (float)fw->cfg.tick_hz;
    limits.damping = p->damping;
    limits.presentable =
        p->actuator.torque_limit - p->actuator.compensation_gain * p->actuator.gear_friction;
    limits.joint_min = p->joint_min;
    limits.joint_max = p->joint_max;
    limits.bandwidth_hz = fw->stage_bandwidth_hz;
    return limits;
}

/* RENDER_MODEL: BEGIN opens the staging area, VALUES fill it, COMMIT checks the whole model
 * (components.c) and makes it the one start_render renders. Every part gets a MODEL_REPLY. */
static void handle_render_model(cr_fw *fw, const cr_msg_render_model *m)
{
    cr_refusal why = {CR_OK, 255u, 255u, 0.0f};
    uint8_t result = CR_OK;
    if (fw->rendering) {
        result = CR_ERR_BUSY;
    } else if (!fw->params_valid) {
        result = CR_ERR_NO_PARAMS; /* the limits come with RENDER_PARAMS */
    } else if (m->op == CR_MODEL_BEGIN) {
        if (m->component == 0u || m->component > CR_MAX_COMPONENTS || m->count != 1u) {
            result = CR_ERR_MALFORMED;
            why.bound = (float)CR_MAX_COMPONENTS;
        } else if (!(m->value[0] > 0.0f) || !isfinite(m->value[0])) {
            result = CR_ERR_RANGE;
            why.field = 0u; /* the bandwidth */
        } else {
            memset(fw->stage_kind, 0, sizeof(fw->stage_kind));
            memset(fw->stage_len, 0, sizeof(fw->stage_len));
            memset(fw->stage_values, 0, sizeof(fw->stage_values));
            fw->stage_count = m->component;
            fw->stage_bandwidth_hz = m->value[0];
            fw->stage_open = true;
        }
    } else if (m->op == CR_MODEL_VALUES) {
        if (!fw->stage_open || m->component >= fw->stage_count || m->kind == CR_KIND_NONE ||
            m->kind >= CR_KIND_COUNT || (uint32_t)m->offset + m->count > CR_COMPONENT_VALUES ||
            (fw->stage_kind[m->component] != 0u && fw->stage_kind[m->component] != m->kind)) {
            result = CR_ERR_MALFORMED;
            why.component = m->component;
        } else {
            uint8_t c = m->component;
            fw->stage_kind[c] = m->kind;
            memcpy(&fw->stage_values[c][m->offset], m->value, m->count * sizeof(float));
            uint8_t end = (uint8_t)(m->offset + m->count);
            if (end > fw->stage_len[c]) {
                fw->stage_len[c] = end;
            }
        }
    } else if (m->op == CR_MODEL_COMMIT) {
        if (!fw->stage_open && fw->commit_answered && m->seq == fw->commit_seq) {
            result = fw->commit_result; /* a retry: the same answer */
            why = fw->commit_why;
        } else if (!fw->stage_open) {
            result = CR_ERR_MALFORMED;
        } else {
            cr_render_limits limits = model_limits(fw);
            result = cr_render_model_load(&fw->render_model, fw->stage_count, fw->stage_kind,
                                          (const float(*)[CR_COMPONENT_VALUES])fw->stage_values,
                                          fw->stage_len, &limits, &why);
            fw->stage_open = false;
            fw->model_uploaded = result == CR_OK;
            /* A refused model renders nothing: start_render is refused (no parameters) until
             * RENDER_PARAMS (and a model) are uploaded again. */
            fw->params_valid = result == CR_OK;
            fw->commit_answered = true;
            fw->commit_seq = m->seq;
            fw->commit_result = result;
            fw->commit_why = why;
        }
    } else {
        result = CR_ERR_MALFORMED;
    }
    send_model_reply(fw, m, result, &why);
}

void cr_fw_handle_payload(cr_fw *fw, const uint8_t *payload, size_t n)
{
    if (n < 4) {
        return;
    }
    const uint8_t type = payload[1];
    const uint8_t *body = &payload[2];
    const size_t len = n - 4u;
    union {
        cr_msg_hello_request hello;
        cr_msg_command command;
        cr_msg_render_params params;
        cr_msg_render_control control;
        cr_msg_render_model model;
    } m;
    switch (type) {
    case CR_MSG_HELLO_REQUEST:
        if (cr_msg_decode_hello_request(body, len, &m.hello)) {
            handle_hello_request(fw, &m.hello);
        }
        break;
    case CR_MSG_COMMAND:
        if (cr_msg_decode_command(body, len, &m.command)) {
            handle_command(fw, &m.command);
        }
        break;
    case CR_MSG_RENDER_PARAMS:
        if (fw->protocol < 2) {
            break; /* a version-1 session knows no rendering */
        }
        if (cr_msg_decode_render_params(body, len, &m.params)) {
            handle_render_params(fw, &m.params);
        } else {
            send_reply(fw, 0, CR_MSG_RENDER_PARAMS, CR_ERR_MALFORMED, CR_P_NONE, 0.0f);
        }
        break;
    case CR_MSG_RENDER_CONTROL:
        if (fw->protocol < 2) {
            break;
        }
        if (cr_msg_decode_render_control(body, len, &m.control)) {
            handle_render_control(fw, &m.control);
        } else {
            send_reply(fw, 0, CR_MSG_RENDER_CONTROL, CR_ERR_MALFORMED, CR_P_NONE, 0.0f);
        }
        break;
    case CR_MSG_RENDER_MODEL:
        if (fw->protocol < 2 || (fw->cfg.capabilities & CR_CAP_WITHHOLD_COMPONENTS)) {
            break; /* firmware without component models knows no such message */
        }
        if (cr_msg_decode_render_model(body, len, &m.model)) {
            handle_render_model(fw, &m.model);
        } else {
            cr_msg_render_model bad;
            memset(&bad, 0, sizeof(bad));
            cr_refusal none = {CR_OK, 255u, 255u, 0.0f};
            send_model_reply(fw, &bad, CR_ERR_MALFORMED, &none);
        }
        break;
    default:
        break; /* unknown or device-to-host types are ignored */
    }
    flush_reports(fw);
}

void cr_fw_poll(cr_fw *fw)
{
    uint8_t chunk[64];
    uint8_t payload[CR_MAX_PAYLOAD];
    size_t n;
    while ((n = hal_uart_read(fw->board, chunk, sizeof(chunk))) > 0) {
        for (size_t i = 0; i < n; i++) {
            size_t len = cr_decoder_feed(&fw->decoder, chunk[i], payload);
            if (len > 0) {
                hal_critical_enter(fw->board);
                cr_fw_handle_payload(fw, payload, len);
                hal_critical_exit(fw->board);
            }
        }
    }
    /* Kick the hardware watchdog only while the tick makes progress: a hung tick or a hung
     * main loop both let the IWDG reset the core, and the output comes up off. */
    if (fw->tick_count != fw->last_kicked_tick) {
        fw->last_kicked_tick = fw->tick_count;
        hal_watchdog_kick(fw->board);
    }
}
