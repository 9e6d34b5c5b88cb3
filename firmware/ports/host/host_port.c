/*
 * host_port.c - the firmware core as a shared library for the Python side (ctypes).
 *
 * The "board" is a struct the caller owns (cr_host_size() bytes, no allocation here): the
 * caller sets the encoder count, the measured current and the e-stop input, feeds received
 * bytes, runs ticks and polls, and collects the bytes to send and the applied output. A model
 * of the STM32's independent watchdog (IWDG) lives here too: cr_host_elapse() lets board time
 * pass without running the core (a hung MCU); once it passes the IWDG time since the last kick,
 * the core is reset and the output comes up off, with RESET latched.
 *
 * Also exported for tests and benchmarks: batch runs of the model (cr_model_run) and the wire
 * layer (cr_wire_*), so the same C code is checked against the Python oracle.
 */
#include <string.h>

#include "../../core/firmware.h"
#include "host_knee.h"

#define CR_EXPORT __attribute__((visibility("default")))
#define RX_CAP 8192u
#define TX_CAP 16384u

struct cr_board {
    int32_t encoder;
    float measured;
    bool estop;
    float current;     /* the set-point at the HAL [A] */
    bool enable;
    uint8_t rx[RX_CAP];
    size_t rx_head, rx_tail;
    uint8_t tx[TX_CAP];
    size_t tx_len;
    uint32_t rx_overflows;
    uint64_t board_us;       /* board time, runs even while the core is hung */
    uint64_t last_kick_us;
    uint32_t iwdg_us;        /* 0: no IWDG */
    uint32_t resets;
};

typedef struct {
    cr_board board;
    cr_fw fw;
    cr_config cfg;
} cr_host;

CR_EXPORT size_t cr_host_size(void) { return sizeof(cr_host); }

CR_EXPORT void cr_host_init(cr_host *h, const cr_config *cfg, uint32_t iwdg_us)
{
    memset(h, 0, sizeof(*h));
    h->cfg = *cfg;
    h->board.iwdg_us = iwdg_us;
    if (iwdg_us > 0) {
        h->cfg.capabilities |= CR_CAP_IWDG;
    }
    cr_fw_init(&h->fw, &h->cfg, &h->board, CR_RESET_POWER_ON);
}

CR_EXPORT void cr_host_set_inputs(cr_host *h, int32_t encoder, float measured, bool estop)
{
    h->board.encoder = encoder;
    h->board.measured = measured;
    h->board.estop = estop;
}

CR_EXPORT size_t cr_host_rx(cr_host *h, const uint8_t *data, size_t n)
{
    cr_board *b = &h->board;
    size_t accepted = 0;
    for (; accepted < n; accepted++) {
        size_t next = (b->rx_head + 1u) % RX_CAP;
        if (next == b->rx_tail) {
            b->rx_overflows += (uint32_t)(n - accepted);
            break;
        }
        b->rx[b->rx_head] = data[accepted];
        b->rx_head = next;
    }
    return accepted;
}

CR_EXPORT size_t cr_host_tx(cr_host *h, uint8_t *out, size_t cap)
{
    cr_board *b = &h->board;
    size_t n = b->tx_len < cap ? b->tx_len : cap;
    memcpy(out, b->tx, n);
    memmove(b->tx, b->tx + n, b->tx_len - n);
    b->tx_len -= n;
    return n;
}

CR_EXPORT void cr_host_tick(cr_host *h)
{
    h->board.board_us += h->fw.tick_us;
    cr_fw_tick(&h->fw);
}

CR_EXPORT void cr_host_poll(cr_host *h) { cr_fw_poll(&h->fw); }

/* Board time passes with the core hung (no tick, no poll). Returns 1 if the IWDG reset it. */
CR_EXPORT int cr_host_elapse(cr_host *h, uint32_t us)
{
    cr_board *b = &h->board;
    b->board_us += us;
    if (b->iwdg_us > 0 && b->board_us - b->last_kick_us > b->iwdg_us) {
        b->resets++;
        b->last_kick_us = b->board_us;
        b->tx_len = 0; /* a reset loses what the UART had not sent */
        b->rx_head = b->rx_tail = 0;
        cr_fw_init(&h->fw, &h->cfg, b, CR_RESET_WATCHDOG);
        return 1;
    }
    return 0;
}

typedef struct {
    uint64_t time_us;
    float current;       /* applied set-point [A] */
    uint8_t enable;
    uint8_t rendering;
    uint8_t phase;
    uint8_t watchdog_armed;
    uint16_t faults;
    uint16_t status;
    float torque, phi, phi_dot, theta;
    uint32_t slip_events;
    uint32_t commands_received;
    uint32_t samples_sent;
    uint32_t output_overflows;
    uint32_t rx_overflows;
    uint32_t resets;
    uint32_t tick_hz;
    cr_decoder_stats decoder;
    int32_t encoder_count;
    float measured;
    uint32_t last_command_seq;
    uint64_t last_command_us;
    uint16_t watchdog_ms;
    uint16_t render_watchdog_ms;
    uint8_t enabled;
    uint8_t protocol;
    uint32_t sample_seq;
} cr_host_status;

CR_EXPORT void cr_host_status_get(const cr_host *h, cr_host_status *s)
{
    const cr_fw *fw = &h->fw;
    s->time_us = fw->time_us;
    s->current = h->board.enable ? h->board.current : 0.0f;
    s->enable = h->board.enable;
    s->rendering = fw->rendering;
    s->phase = fw->phase;
    s->watchdog_armed = fw->watchdog_armed;
    s->faults = fw->faults;
    s->status = cr_fw_status_word(fw);
    s->torque = fw->rendering ? fw->torque : 0.0f;
    s->phi = fw->phi;
    s->phi_dot = fw->estimator.velocity;
    s->theta = fw->theta;
    s->slip_events = fw->slip_events;
    s->commands_received = fw->commands_received;
    s->samples_sent = fw->samples_sent;
    s->output_overflows = fw->output_overflows;
    s->rx_overflows = h->board.rx_overflows;
    s->resets = h->board.resets;
    s->tick_hz = fw->cfg.tick_hz;
    s->decoder = fw->decoder.stats;
    s->encoder_count = h->board.encoder;
    s->measured = h->board.measured;
    s->last_command_seq = fw->last_command_seq;
    s->last_command_us = fw->last_command_us;
    s->watchdog_ms = fw->watchdog_ms;
    s->render_watchdog_ms = fw->params.render_watchdog_ms;
    s->enabled = fw->enabled;
    s->protocol = fw->protocol;
    s->sample_seq = fw->sample_seq;
}

/* One tick with its inputs, then the main loop's poll; returns the applied current [A]. */
CR_EXPORT float cr_host_step(cr_host *h, int32_t encoder, float measured, bool estop)
{
    h->board.encoder = encoder;
    h->board.measured = measured;
    h->board.estop = estop;
    cr_fw_poll(&h->fw);
    h->board.board_us += h->fw.tick_us;
    cr_fw_tick(&h->fw);
    return h->board.enable ? h->board.current : 0.0f;
}

/* A COMMAND frame arriving, encoded here (the in-process simulated device's heartbeat), then
 * the main loop's poll, which decodes and handles it as any received frame. Returns the
 * applied current [A]. */
CR_EXPORT float cr_host_command(cr_host *h, uint32_t seq, float current_setpoint, uint8_t flags,
                                uint32_t sample_seq)
{
    cr_msg_command c = {seq, current_setpoint, flags, sample_seq};
    uint8_t frame[64];
    size_t n = cr_msg_encode_command(&c, frame, sizeof(frame));
    (void)cr_host_rx(h, frame, n);
    cr_fw_poll(&h->fw);
    return h->board.enable ? h->board.current : 0.0f;
}

/* ticks board periods with the host knee (host_knee.c): the plant with the applied current,
 * then the core's poll and tick with the plant's encoder count and current, as
 * FirmwareBoard.advance does with a Python plant. Returns the applied current [A]. */
CR_EXPORT float cr_knee_run(cr_host *h, cr_knee *k, uint32_t ticks, float current, bool estop)
{
    for (uint32_t i = 0; i < ticks; i++) {
        cr_knee_step(k, (double)current);
        current = cr_host_step(h, cr_knee_encoder(k), (float)cr_knee_measured(k), estop);
    }
    return current;
}

/* What the in-process simulated device reads after a run of ticks, in one call: the plant's
 * encoder count and measured current, the core's status word, latched faults and last applied
 * command, and how many bytes wait in the UART buffer (the caller drains them when many). */
typedef struct {
    double measured;           /* the plant's measured motor current [A] */
    float applied;             /* the set-point at the amplifier after the last tick [A] */
    int32_t encoder_count;
    uint32_t last_command_seq;
    uint32_t tx_pending;       /* bytes queued on the UART, not yet collected */
    uint16_t status;
    uint16_t faults;
} cr_knee_reading;

/* cr_knee_run, then the reading the simulated device's sample is made of. */
CR_EXPORT void cr_knee_read(cr_host *h, cr_knee *k, uint32_t ticks, float current, bool estop,
                            cr_knee_reading *r)
{
    r->applied = cr_knee_run(h, k, ticks, current, estop);
    r->measured = cr_knee_measured(k);
    r->encoder_count = cr_knee_encoder(k);
    r->last_command_seq = h->fw.last_command_seq;
    r->tx_pending = (uint32_t)h->board.tx_len;
    r->status = cr_fw_status_word(&h->fw);
    r->faults = h->fw.faults;
}

/* The in-process simulated device's exchange block (backend/hardware/native_knee.py,
 * SimExchange): the caller writes the inputs in place and calls cr_sim_read or cr_sim_command
 * with the block's address as the only argument, then reads the outputs in place, so a call
 * converts one argument instead of six. */
typedef struct {
    cr_host *host;
    cr_knee *knee;
    uint32_t ticks;            /* in: board ticks to run first (plant, then poll and tick) */
    float current;             /* in: the applied current [A] the ticks start with; out: after */
    uint8_t estop;             /* in: the e-stop input */
    uint8_t flags;             /* in (command): the COMMAND flags */
    uint16_t pad;
    uint32_t seq;              /* in (command): the command's sequence number */
    float setpoint;            /* in (command): the current set-point [A] */
    uint32_t sample_seq;       /* in (command) */
    uint32_t read_ticks;       /* in (command, then read): ticks between the two */
    uint16_t status;           /* out (read): the core's status word */
    uint16_t faults;           /* out (read): latched faults */
    int32_t encoder_count;     /* out (read): the plant's encoder count */
    uint32_t last_command_seq; /* out (read) */
    uint32_t tx_pending;       /* out: bytes queued on the UART, not yet collected */
    uint32_t pad2;
    double measured;           /* out (read): the plant's measured motor current [A] */
} cr_sim_io;

CR_EXPORT size_t cr_sim_io_size(void) { return sizeof(cr_sim_io); }

/* cr_knee_read through the exchange block. */
CR_EXPORT void cr_sim_read(cr_sim_io *io)
{
    cr_knee_reading r;
    cr_knee_read(io->host, io->knee, io->ticks, io->current, io->estop != 0, &r);
    io->current = r.applied;
    io->status = r.status;
    io->faults = r.faults;
    io->encoder_count = r.encoder_count;
    io->last_command_seq = r.last_command_seq;
    io->tx_pending = r.tx_pending;
    io->measured = r.measured;
}

/* The ticks up to the command's time (cr_knee_run), then the COMMAND (cr_host_command). */
CR_EXPORT void cr_sim_command(cr_sim_io *io)
{
    float current = cr_knee_run(io->host, io->knee, io->ticks, io->current, io->estop != 0);
    (void)current; /* the command's poll sets the applied current anew */
    io->current = cr_host_command(io->host, io->seq, io->setpoint, io->flags, io->sample_seq);
    io->tx_pending = (uint32_t)io->host->board.tx_len;
}

/* cr_sim_command, then read_ticks more ticks and the reading (cr_sim_read): a command and the
 * next read in one call, as the two calls one after the other. */
CR_EXPORT void cr_sim_command_read(cr_sim_io *io)
{
    cr_sim_command(io);
    io->ticks = io->read_ticks;
    cr_sim_read(io);
}

/* The simulated device's read (backend/hardware/firmware_board.py, command_read_at): the
 * command written at command_us and the reading at now_us, with the board's clock kept here
 * too. From the board time time_us [µs], in ticks of tick_us [µs] (floor divisions, as the
 * Python board computes them): the ticks up to the command (none if it is older), then those
 * up to now_us; each run at most max_ticks, else nothing is done and ok is 0 (the caller
 * takes the two-call path, which drains the UART between runs). Otherwise cr_sim_command_read
 * with those ticks, time_us moves on by them, sample_seq counts the sample (mod 2^32) and ok
 * is 1. */
typedef struct {
    uint32_t tick_us;          /* in: the board tick [µs] */
    uint32_t max_ticks;        /* in: the longest run of ticks done in one call */
    cr_sim_io io;              /* the exchange (its ticks and read_ticks are set here) */
    int64_t command_us;        /* in: device time the command was written at [µs] */
    int64_t now_us;            /* in: device time of the read [µs] */
    int64_t time_us;           /* in/out: the board's clock [µs] */
    uint32_t sample_seq;       /* in/out: the last sample's sequence number */
    uint32_t ok;               /* out: 1 done, 0 nothing done */
} cr_sim_step_io;

CR_EXPORT size_t cr_sim_step_io_size(void) { return sizeof(cr_sim_step_io); }

static int64_t floor_div(int64_t a, int64_t b)
{
    int64_t q = a / b;
    return (a % b != 0 && (a < 0) != (b < 0)) ? q - 1 : q;
}

CR_EXPORT void cr_sim_step(cr_sim_step_io *s)
{
    int64_t tick_us = (int64_t)s->tick_us;
    int64_t ticks = floor_div(s->command_us - s->time_us, tick_us);
    if (ticks < 0) {
        ticks = 0;
    }
    int64_t read_ticks = floor_div(s->now_us - s->time_us, tick_us) - ticks;
    if (ticks > (int64_t)s->max_ticks || read_ticks > (int64_t)s->max_ticks || read_ticks < 0) {
        s->ok = 0u;
        return;
    }
    s->io.ticks = (uint32_t)ticks;
    s->io.read_ticks = (uint32_t)read_ticks;
    cr_sim_command_read(&s->io);
    s->time_us += (ticks + read_ticks) * tick_us;
    s->sample_seq += 1u;
    s->ok = 1u;
}

/* -- HAL ---------------------------------------------------------------------------------- */

int32_t hal_encoder_count(cr_board *b) { return b->encoder; }
float hal_measured_current(cr_board *b) { return b->measured; }
void hal_set_current(cr_board *b, float current_a) { b->current = current_a; }
void hal_set_output_enable(cr_board *b, bool enable) { b->enable = enable; }
bool hal_estop_input(cr_board *b) { return b->estop; }
void hal_watchdog_kick(cr_board *b) { b->last_kick_us = b->board_us; }
void hal_critical_enter(cr_board *b) { (void)b; }
void hal_critical_exit(cr_board *b) { (void)b; }

size_t hal_uart_read(cr_board *b, uint8_t *buf, size_t cap)
{
    size_t n = 0;
    while (n < cap && b->rx_tail != b->rx_head) {
        buf[n++] = b->rx[b->rx_tail];
        b->rx_tail = (b->rx_tail + 1u) % RX_CAP;
    }
    return n;
}

size_t hal_uart_write(cr_board *b, const uint8_t *buf, size_t n)
{
    size_t room = TX_CAP - b->tx_len;
    size_t k = n <= room ? n : 0; /* the whole frame or nothing */
    memcpy(b->tx + b->tx_len, buf, k);
    b->tx_len += k;
    return k;
}

/* -- the model, in batches (parity tests, benchmarks, `simulate --renderer firmware`) ------- */

typedef struct {
    uint32_t step;  /* index of the step (0-based) the event fell in */
    float offset;   /* [s] into that step */
    uint8_t phase;
} cr_event_out;

/* Steps the model over n given shaft samples; outputs may be NULL. Returns events written. */
CR_EXPORT size_t cr_model_run(const cr_model_params *params, cr_model_state *state, size_t n,
                              const float *phi, const float *phi_dot, const float *phi_ddot,
                              float dt, float *torque, uint8_t *phase, float *theta,
                              cr_event_out *events, size_t events_cap, uint32_t *event_total)
{
    size_t written = 0;
    uint32_t total = 0;
    cr_model_events ev;
    for (size_t i = 0; i < n; i++) {
        float t = cr_model_step(params, state, phi[i], phi_dot[i], phi_ddot[i], dt, &ev);
        if (torque != 0) {
            torque[i] = t;
        }
        if (phase != 0) {
            phase[i] = state->phase;
        }
        if (theta != 0) {
            theta[i] = state->theta;
        }
        total += ev.count;
        for (uint32_t k = 0; k < ev.count && k < CR_MAX_EVENTS; k++) {
            if (events != 0 && written < events_cap) {
                events[written].step = (uint32_t)i;
                events[written].offset = ev.offset[k];
                events[written].phase = ev.phase[k];
                written++;
            }
        }
    }
    if (event_total != 0) {
        *event_total = total;
    }
    return written;
}

CR_EXPORT float cr_model_step_export(const cr_model_params *params, cr_model_state *state,
                                     float phi, float phi_dot, float phi_ddot, float dt)
{
    return cr_model_step(params, state, phi, phi_dot, phi_ddot, dt, 0);
}

CR_EXPORT float cr_actuator_current_export(const cr_actuator *a, float presented, float velocity)
{
    return cr_actuator_current(a, presented, velocity, 0);
}

/* -- the wire layer ----------------------------------------------------------------------- */

CR_EXPORT uint16_t cr_wire_crc16(const uint8_t *data, size_t n) { return cr_crc16(data, n); }

/* Decode a byte stream into payloads laid end to end in out; lengths[i] per payload. Only
 * the payloads of message type `type` (the payload's second byte) are kept, or all when it is
 * negative; the counters cover every frame. */
CR_EXPORT size_t cr_wire_decode_stream_of(const uint8_t *data, size_t n, uint8_t *out,
                                          size_t cap, uint32_t *lengths, size_t max_frames,
                                          cr_decoder_stats *stats, int type)
{
    cr_decoder d;
    cr_decoder_init(&d);
    d.first = false; /* a transcript starts at a frame boundary */
    uint8_t payload[CR_MAX_PAYLOAD];
    size_t frames = 0;
    size_t used = 0;
    for (size_t i = 0; i < n; i++) {
        size_t len = cr_decoder_feed(&d, data[i], payload);
        bool wanted = type < 0 || (len > 1 && payload[1] == (uint8_t)type);
        if (len > 0 && wanted && frames < max_frames && len <= cap - used) {
            memcpy(out + used, payload, len);
            lengths[frames++] = (uint32_t)len;
            used += len;
        }
    }
    if (stats != 0) {
        *stats = d.stats;
    }
    return frames;
}

/* Decode a byte stream into payloads laid end to end in out; lengths[i] per payload. */
CR_EXPORT size_t cr_wire_decode_stream(const uint8_t *data, size_t n, uint8_t *out, size_t cap,
                                       uint32_t *lengths, size_t max_frames,
                                       cr_decoder_stats *stats)
{
    return cr_wire_decode_stream_of(data, n, out, cap, lengths, max_frames, stats, -1);
}

CR_EXPORT size_t cr_wire_encode_hello(const cr_msg_hello *m, uint8_t *out, size_t cap)
{
    return cr_msg_encode_hello(m, out, cap);
}
CR_EXPORT size_t cr_wire_encode_sample(const cr_msg_sample *m, uint8_t type, uint8_t *out,
                                       size_t cap)
{
    return cr_msg_encode_sample(m, type, out, cap);
}
CR_EXPORT size_t cr_wire_encode_fault(const cr_msg_fault *m, uint8_t *out, size_t cap)
{
    return cr_msg_encode_fault(m, out, cap);
}
CR_EXPORT size_t cr_wire_encode_reply(const cr_msg_reply *m, uint8_t *out, size_t cap)
{
    return cr_msg_encode_reply(m, out, cap);
}
CR_EXPORT size_t cr_wire_encode_hello_request(const cr_msg_hello_request *m, uint8_t *out,
                                              size_t cap)
{
    return cr_msg_encode_hello_request(m, out, cap);
}
CR_EXPORT size_t cr_wire_encode_command(const cr_msg_command *m, uint8_t *out, size_t cap)
{
    return cr_msg_encode_command(m, out, cap);
}
CR_EXPORT size_t cr_wire_encode_render_params(const cr_msg_render_params *m, uint8_t *out,
                                              size_t cap)
{
    return cr_msg_encode_render_params(m, out, cap);
}
CR_EXPORT size_t cr_wire_encode_render_control(const cr_msg_render_control *m, uint8_t *out,
                                               size_t cap)
{
    return cr_msg_encode_render_control(m, out, cap);
}
CR_EXPORT int cr_wire_decode_command(const uint8_t *body, size_t n, cr_msg_command *m)
{
    return cr_msg_decode_command(body, n, m);
}
CR_EXPORT int cr_wire_decode_hello_request(const uint8_t *body, size_t n, cr_msg_hello_request *m)
{
    return cr_msg_decode_hello_request(body, n, m);
}
CR_EXPORT int cr_wire_decode_render_params(const uint8_t *body, size_t n, cr_msg_render_params *m)
{
    return cr_msg_decode_render_params(body, n, m);
}
CR_EXPORT int cr_wire_decode_render_control(const uint8_t *body, size_t n,
                                            cr_msg_render_control *m)
{
    return cr_msg_decode_render_control(body, n, m);
}

/* -- the render model (components.h), for firmware_components.py ------------------------- */

CR_EXPORT size_t cr_components_model_size(void) { return sizeof(cr_render_model); }
CR_EXPORT size_t cr_components_state_size(void) { return sizeof(cr_render_state); }

/* Check and build a model from count value vectors of CR_COMPONENT_VALUES floats each. */
CR_EXPORT uint8_t cr_components_load(cr_render_model *model, uint8_t count, const uint8_t *kinds,
                                     const float *values, const uint8_t *lengths,
                                     const cr_render_limits *limits, cr_refusal *why)
{
    return cr_render_model_load(model, count, kinds, (const float(*)[CR_COMPONENT_VALUES])values,
                                lengths, limits, why);
}

CR_EXPORT void cr_components_init(const cr_render_model *model, cr_render_state *state,
                                  float phi, float phi_dot)
{
    cr_render_init(model, state, phi, phi_dot);
}

/* Steps the model over n shaft samples. torque[i] = T; parts[i * count + k] = T_k (may be
 * NULL); phase/theta of the first stick-slip object (may be NULL); slips counted. */
CR_EXPORT uint32_t cr_components_run(const cr_render_model *model, cr_render_state *state,
                                     size_t n, const float *phi, const float *phi_dot,
                                     const float *phi_ddot, float dt, float *torque,
                                     float *parts, uint8_t *phase, float *theta)
{
    uint32_t slips = 0;
    cr_model_events ev;
    for (size_t i = 0; i < n; i++) {
        float t = cr_render_step(model, state, phi[i], phi_dot[i], phi_ddot[i], dt, &ev);
        for (uint32_t k = 0; k < ev.count && k < CR_MAX_EVENTS; k++) {
            slips += ev.phase[k] == CR_PHASE_SLIP;
        }
        if (torque != 0) {
            torque[i] = t;
        }
        if (parts != 0) {
            for (uint8_t k = 0; k < model->count; k++) {
                parts[i * model->count + k] = state->torque[k];
            }
        }
        if (phase != 0 || theta != 0) {
            float th;
            uint8_t ph;
            cr_render_theta_phase(model, state, &th, &ph);
            if (phase != 0) {
                phase[i] = ph;
            }
            if (theta != 0) {
                theta[i] = th;
            }
        }
    }
    return slips;
}

CR_EXPORT float cr_components_roughness_factor(const cr_render_model *model, uint8_t component,
                                              float phi)
{
    return cr_render_roughness_factor(model, component, phi);
}

CR_EXPORT size_t cr_wire_encode_render_model(const cr_msg_render_model *m, uint8_t *out,
                                             size_t cap)
{
    return cr_msg_encode_render_model(m, out, cap);
}
CR_EXPORT size_t cr_wire_encode_model_reply(const cr_msg_model_reply *m, uint8_t *out, size_t cap)
{
    return cr_msg_encode_model_reply(m, out, cap);
}
CR_EXPORT int cr_wire_decode_render_model(const uint8_t *body, size_t n, cr_msg_render_model *m)
{
    return cr_msg_decode_render_model(body, n, m);
}
