/*
 * fuzz_components.c - the render-model loader and step under AddressSanitizer and UBSan.
 *
 * Each input is a model of 0..9 components built from valid templates of every kind with a
 * few values mutated (any bit pattern: NaN, inf, denormals; or a nearby value), sometimes with
 * a wrong kind, length or count. cr_render_model_load must refuse it or build it; a model it
 * builds is stepped with random finite shaft motion, and every torque must be finite and
 * within the presentable torque the loader checked. Also each input goes through the firmware
 * as RENDER_MODEL frames after a valid RENDER_PARAMS. Prints one JSON line.
 *
 *   fuzz_components [inputs] [seed]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../core/components.h"
#include "../core/firmware.h"

struct cr_board {
    int unused;
};
int32_t hal_encoder_count(cr_board *b) { (void)b; return 0; }
float hal_measured_current(cr_board *b) { (void)b; return 0.0f; }
void hal_set_current(cr_board *b, float a) { (void)b; (void)a; }
void hal_set_output_enable(cr_board *b, bool e) { (void)b; (void)e; }
bool hal_estop_input(cr_board *b) { (void)b; return false; }
size_t hal_uart_read(cr_board *b, uint8_t *buf, size_t cap) { (void)b; (void)buf; (void)cap; return 0; }
size_t hal_uart_write(cr_board *b, const uint8_t *buf, size_t n) { (void)b; (void)buf; return n; }
void hal_watchdog_kick(cr_board *b) { (void)b; }
void hal_critical_enter(cr_board *b) { (void)b; }
void hal_critical_exit(cr_board *b) { (void)b; }

static uint64_t rng_state;

static uint32_t rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (uint32_t)(rng_state >> 11);
}

static float uniform(float lo, float hi) { return lo + (hi - lo) * (float)(rnd() % 100001u) / 100000.0f; }

static float mutant(float v)
{
    uint32_t pick = rnd() % 4u;
    if (pick == 0) {
        uint32_t bits = rnd();
        float f;
        memcpy(&f, &bits, sizeof(f));
        return f;
    }
    if (pick == 1) {
        return -v;
    }
    return v * uniform(0.0f, 3.0f);
}

static const float CREPITUS[CR_CREPITUS_VALUES] = {0.0025f, 100.0f, 0.1f, 0.8f, 1.0f, 0.5f, 1.3f,
                                                   0.1f, 1.0f, 0.05f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
static const float SPASTICITY[CR_SPASTICITY_VALUES] = {1.0f, 0.6f, 0.3f, 0.06f, 1.9f, 0.35f, 2.25f,
                                                       0.5f, 1.0f, 1.75f, 0.12f, 0.2f, 2.6f};
static const float RIGIDITY[CR_RIGIDITY_VALUES] = {0.8f, 40.0f, 1.0f, 0.6f, 6.0f, 0.12f};
static const float CONTRACTURE[CR_CONTRACTURE_VALUES] = {1.4f, 1.0f, 5.0f, 0.08f, 0.2f, 2.4f};

static uint32_t roughness_template(float *v)
{
    const float head[11] = {0.0025f, 100.0f, 0.1f, 0.8f, 8.0f, 0.5f, 0.0f, -0.6f, 0.00390625f,
                            821.0f, 0.23f};
    memcpy(v, head, sizeof(head));
    for (uint32_t k = 0; k < CR_ROUGHNESS_TERMS; k++) {
        v[11u + k] = uniform(2.0f, 8.0f);
        v[11u + CR_ROUGHNESS_TERMS + k] = uniform(0.5f, 1.0f);
        v[11u + 2u * CR_ROUGHNESS_TERMS + k] = uniform(0.0f, 6.28f);
    }
    return CR_ROUGHNESS_VALUES;
}

/* A valid vector of this kind into v; returns its length. */
static uint32_t template_of(uint8_t kind, float *v)
{
    switch (kind) {
    case CR_KIND_CREPITUS:
        memcpy(v, CREPITUS, sizeof(CREPITUS));
        v[4] = (float)(rnd() % 2u);
        v[8] = (float)((int)(rnd() % 3u) - 1);
        return CR_CREPITUS_VALUES;
    case CR_KIND_ROUGHNESS:
        return roughness_template(v);
    case CR_KIND_SLIP_TRANSIENT: {
        const float head[CR_SLIP_TRANSIENT_HEAD] = {1.0f, -1.0f, 0.2f, 0.01f, 90.0f, 0.3f};
        memcpy(v, head, sizeof(head));
        if (rnd() & 1u) {
            v[0] = (float)CR_KIND_ROUGHNESS;
            return CR_SLIP_TRANSIENT_HEAD + roughness_template(v + CR_SLIP_TRANSIENT_HEAD);
        }
        memcpy(v + CR_SLIP_TRANSIENT_HEAD, CREPITUS, sizeof(CREPITUS));
        return CR_SLIP_TRANSIENT_HEAD + CR_CREPITUS_VALUES;
    }
    case CR_KIND_SPASTICITY:
        memcpy(v, SPASTICITY, sizeof(SPASTICITY));
        return CR_SPASTICITY_VALUES;
    case CR_KIND_RIGIDITY:
        memcpy(v, RIGIDITY, sizeof(RIGIDITY));
        v[2] = (float)(rnd() % 3u);
        return CR_RIGIDITY_VALUES;
    default:
        memcpy(v, CONTRACTURE, sizeof(CONTRACTURE));
        return CR_CONTRACTURE_VALUES;
    }
}

static void feed(cr_fw *fw, const uint8_t *frame, size_t n)
{
    cr_decoder d;
    cr_decoder_init(&d);
    d.first = false;
    uint8_t payload[CR_MAX_PAYLOAD];
    for (size_t i = 0; i < n; i++) {
        size_t len = cr_decoder_feed(&d, frame[i], payload);
        if (len > 0) {
            cr_fw_handle_payload(fw, payload, len);
        }
    }
}

int main(int argc, char **argv)
{
    unsigned long count = argc > 1 ? strtoul(argv[1], 0, 10) : 100000ul;
    rng_state = argc > 2 ? strtoull(argv[2], 0, 10) | 1u : 88172645463325252ull;
    static cr_board board;
    static cr_fw fw;
    cr_config cfg = {"fuzz", 2000u, 86.0f, 1.5f, 20u, 10000u, 1000u, 2u, 0u};
    cr_fw_init(&fw, &cfg, &board, CR_RESET_POWER_ON);
    static const float render_values[CR_RENDER_FLOATS] = {
        0.0025f, 100.0f, 0.1f, 0.8f, 0.2f, 0.8f, 0.05f, 1.869984f, 2.80498f,
        3.6531e-5f, 0.0f, -0.35f, 2.4f, 12.0f, 0.3f, 50.0f, 20.0f};
    cr_msg_hello_request hello = {2u, 0u};
    uint8_t frame[CR_MAX_ENCODED + 1u];
    feed(&fw, frame, cr_msg_encode_hello_request(&hello, frame, sizeof(frame)));

    static float values[CR_MAX_COMPONENTS][CR_COMPONENT_VALUES];
    static cr_render_model model;
    static cr_render_state state;
    uint8_t kinds[CR_MAX_COMPONENTS];
    uint8_t lengths[CR_MAX_COMPONENTS];
    unsigned long accepted = 0, firmware_accepted = 0, steps = 0, bad = 0;
    for (unsigned long iter = 0; iter < count; iter++) {
        uint32_t n = 1u + rnd() % 3u; /* more than a few rarely fit the presentable torque */
        if (rnd() % 10u == 0) {
            n = 1u + rnd() % CR_MAX_COMPONENTS;
        } else if (rnd() % 50u == 0) {
            n = rnd() % 10u; /* 0 or too many */
        }
        memset(values, 0, sizeof(values));
        for (uint32_t i = 0; i < n && i < CR_MAX_COMPONENTS; i++) {
            uint8_t kind = (uint8_t)(1u + rnd() % 6u);
            uint32_t len = template_of(kind, values[i]);
            uint32_t mutations = rnd() % 3u;
            for (uint32_t m = 0; m < mutations; m++) {
                uint32_t at = rnd() % len;
                values[i][at] = mutant(values[i][at]);
            }
            if (kind == CR_KIND_SLIP_TRANSIENT && i > 0 && (rnd() & 1u)) {
                values[i][1] = (float)(rnd() % i); /* follows an earlier component (maybe wrong) */
            }
            if (rnd() % 40u == 0) {
                kind = (uint8_t)(rnd() % 8u);
            }
            if (rnd() % 40u == 0) {
                len = rnd() % CR_COMPONENT_VALUES;
            }
            kinds[i] = kind;
            lengths[i] = (uint8_t)len;
        }
        cr_render_limits limits = {(rnd() & 1u) ? 1e-4f : 1e-3f, 0.3f, 2.64f, -0.35f, 2.4f,
                                   1000.0f};
        cr_refusal why;
        uint8_t result = cr_render_model_load(&model, (uint8_t)n, kinds,
                                              (const float(*)[CR_COMPONENT_VALUES])values,
                                              lengths, &limits, &why);
        if (result == CR_OK) {
            accepted++;
            cr_render_init(&model, &state, uniform(-0.3f, 2.3f), 0.0f);
            cr_model_events events;
            for (int k = 0; k < 200; k++) {
                float phi = uniform(-0.35f, 2.4f);
                float v = uniform(-12.0f, 12.0f);
                float a = uniform(-200.0f, 200.0f);
                float t = cr_render_step(&model, &state, phi, v, a, limits.period, &events);
                steps++;
                if (!isfinite(t) || fabsf(t) > limits.presentable * 1.0001f) {
                    bad++;
                    fprintf(stderr, "torque %g out of bounds (presentable %g) at step %d\n",
                            (double)t, (double)limits.presentable, k);
                    for (uint32_t i = 0; i < n; i++) {
                        fprintf(stderr, "component %u kind %u part %g:", i, kinds[i],
                                (double)state.torque[i]);
                        for (uint32_t j = 0; j < lengths[i]; j++) {
                            fprintf(stderr, " %g", (double)values[i][j]);
                        }
                        fprintf(stderr, "\n");
                    }
                    return 1;
                }
            }
        }
        /* The same values through the firmware: RENDER_PARAMS, then RENDER_MODEL parts. */
        if (iter % 8u == 0) {
            cr_msg_render_params params;
            params.seq = (uint32_t)iter;
            memcpy(params.value, render_values, sizeof(render_values));
            params.motor_sign = 1;
            params.render_watchdog_ms = 0;
            feed(&fw, frame, cr_msg_encode_render_params(&params, frame, sizeof(frame)));
            cr_msg_render_model part;
            memset(&part, 0, sizeof(part));
            part.op = CR_MODEL_BEGIN;
            part.component = (uint8_t)n;
            part.count = 1;
            part.value[0] = 1000.0f;
            feed(&fw, frame, cr_msg_encode_render_model(&part, frame, sizeof(frame)));
            for (uint32_t i = 0; i < n && i < CR_MAX_COMPONENTS; i++) {
                for (uint32_t at = 0; at < lengths[i]; at += CR_MODEL_MAX_VALUES) {
                    part.op = (rnd() % 100u == 0) ? (uint8_t)(rnd() % 5u) : CR_MODEL_VALUES;
                    part.component = (uint8_t)i;
                    part.kind = kinds[i];
                    part.offset = (uint8_t)at;
                    uint32_t left = lengths[i] - at;
                    part.count = (uint8_t)(left < CR_MODEL_MAX_VALUES ? left : CR_MODEL_MAX_VALUES);
                    memcpy(part.value, &values[i][at], part.count * sizeof(float));
                    feed(&fw, frame, cr_msg_encode_render_model(&part, frame, sizeof(frame)));
                }
            }
            part.op = CR_MODEL_COMMIT;
            part.count = 0;
            feed(&fw, frame, cr_msg_encode_render_model(&part, frame, sizeof(frame)));
            firmware_accepted += fw.model_uploaded;
        }
    }
    printf("{\"inputs\": %lu, \"accepted\": %lu, \"firmware_accepted\": %lu, \"steps\": %lu, "
           "\"out_of_bounds\": %lu}\n",
           count, accepted, firmware_accepted, steps, bad);
    return 0;
}
