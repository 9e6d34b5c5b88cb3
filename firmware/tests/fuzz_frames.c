/*
 * fuzz_frames.c - random-frame driver for the frame parser and the message handling, built
 * with -fsanitize=address,undefined (make -C firmware fuzz). Usage: fuzz_frames N SEED.
 *
 * Each input is one of: a valid frame of a random type with random fields; the same with bit
 * flips, dropped or inserted bytes; a truncated frame; random bytes; an over-long run without a
 * delimiter. Every input goes through the decoder byte by byte, and every payload it yields
 * into the firmware core. Checks: each yielded payload has a valid CRC and fits the maximum;
 * an unmangled valid frame is always decoded. A sanitizer report aborts with a non-zero status.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../core/firmware.h"

struct cr_board {
    int32_t encoder;
    size_t written;
};

int32_t hal_encoder_count(cr_board *b) { return b->encoder; }
float hal_measured_current(cr_board *b) { (void)b; return 0.0f; }
void hal_set_current(cr_board *b, float current_a) { (void)b; (void)current_a; }
void hal_set_output_enable(cr_board *b, bool enable) { (void)b; (void)enable; }
bool hal_estop_input(cr_board *b) { (void)b; return false; }
size_t hal_uart_read(cr_board *b, uint8_t *buf, size_t cap) { (void)b; (void)buf; (void)cap; return 0; }
size_t hal_uart_write(cr_board *b, const uint8_t *buf, size_t n) { (void)buf; b->written += n; return n; }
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

static float rnd_float(void)
{
    uint32_t pick = rnd() % 8u;
    if (pick == 0) {
        uint32_t bits = rnd();
        float f;
        memcpy(&f, &bits, sizeof(f)); /* any bit pattern: NaN, inf, denormals */
        return f;
    }
    return ((float)(rnd() % 20001u) - 10000.0f) / 1000.0f;
}

static size_t valid_frame(uint8_t *out, size_t cap)
{
    static const uint8_t types[] = {CR_MSG_HELLO_REQUEST, CR_MSG_COMMAND, CR_MSG_RENDER_PARAMS,
                                    CR_MSG_RENDER_CONTROL, CR_MSG_SAMPLE, CR_MSG_HELLO, 0x77};
    uint8_t type = types[rnd() % sizeof(types)];
    switch (type) {
    case CR_MSG_HELLO_REQUEST: {
        cr_msg_hello_request m = {(uint8_t)(rnd() % 4u), (uint16_t)rnd()};
        return cr_msg_encode_hello_request(&m, out, cap);
    }
    case CR_MSG_COMMAND: {
        cr_msg_command m = {rnd(), rnd_float(), (uint8_t)rnd(), rnd()};
        return cr_msg_encode_command(&m, out, cap);
    }
    case CR_MSG_RENDER_PARAMS: {
        cr_msg_render_params m;
        m.seq = rnd();
        for (size_t i = 0; i < CR_RENDER_FLOATS; i++) {
            m.value[i] = rnd_float();
        }
        m.motor_sign = (int8_t)(rnd() % 3u) - 1;
        m.render_watchdog_ms = (uint16_t)(rnd() % 1200u);
        return cr_msg_encode_render_params(&m, out, cap);
    }
    case CR_MSG_RENDER_CONTROL: {
        cr_msg_render_control m = {rnd(), (uint8_t)(rnd() % 3u)};
        return cr_msg_encode_render_control(&m, out, cap);
    }
    case CR_MSG_SAMPLE: {
        cr_msg_sample m;
        memset(&m, 0, sizeof(m));
        m.seq = rnd();
        m.current = rnd_float();
        return cr_msg_encode_sample(&m, (rnd() & 1u) ? CR_MSG_SAMPLE : CR_MSG_RENDER_SAMPLE, out,
                                    cap);
    }
    default: {
        uint8_t body[CR_MAX_PAYLOAD];
        size_t n = rnd() % (CR_MAX_PAYLOAD - 3u);
        for (size_t i = 0; i < n; i++) {
            body[i] = (uint8_t)rnd();
        }
        return cr_frame_encode((uint8_t)rnd(), body, n, out, cap);
    }
    }
}

int main(int argc, char **argv)
{
    unsigned long count = argc > 1 ? strtoul(argv[1], 0, 10) : 1000000ul;
    rng_state = argc > 2 ? strtoull(argv[2], 0, 10) | 1u : 88172645463325252ull;
    static cr_board board;
    static cr_fw fw;
    cr_config cfg = {"fuzz", 2000u, 86.0f, 1.5f, 20u, 10000u, 1000u, 2u, 0u};
    cr_fw_init(&fw, &cfg, &board, CR_RESET_POWER_ON);
    cr_decoder dec;
    cr_decoder_init(&dec);
    dec.first = false;
    uint8_t input[600];
    uint8_t payload[CR_MAX_PAYLOAD];
    unsigned long clean = 0, clean_decoded = 0, yielded = 0;
    for (unsigned long iter = 0; iter < count; iter++) {
        size_t n = valid_frame(input, sizeof(input));
        uint32_t mode = rnd() % 6u;
        int intact = 0;
        if (mode == 0 || n == 0) {
            intact = n > 0;
        } else if (mode == 1) {
            uint32_t flips = 1u + rnd() % 4u;
            for (uint32_t k = 0; k < flips; k++) {
                input[rnd() % n] ^= (uint8_t)(1u << (rnd() % 8u));
            }
        } else if (mode == 2 && n > 2) {
            size_t at = rnd() % (n - 1u);
            memmove(&input[at], &input[at + 1u], n - at - 1u); /* drop a byte */
            n--;
        } else if (mode == 3) {
            n = rnd() % (n + 1u); /* truncated, maybe no delimiter */
        } else if (mode == 4) {
            n = rnd() % 64u;
            for (size_t i = 0; i < n; i++) {
                input[i] = (uint8_t)rnd();
            }
        } else {
            n = CR_MAX_ENCODED + rnd() % 300u; /* over-long run */
            for (size_t i = 0; i < n; i++) {
                input[i] = (uint8_t)(1u + rnd() % 255u);
            }
            input[n++] = 0;
        }
        if (intact) {
            /* A clean frame after a delimiter must decode whatever came before. */
            size_t before = dec.stats.frames;
            (void)cr_decoder_feed(&dec, 0, payload);
            before = dec.stats.frames;
            clean++;
            for (size_t i = 0; i < n; i++) {
                size_t len = cr_decoder_feed(&dec, input[i], payload);
                if (len > 0) {
                    clean_decoded++;
                    cr_fw_handle_payload(&fw, payload, len);
                }
            }
            if (dec.stats.frames != before + 1u) {
                fprintf(stderr, "a clean frame was not decoded at input %lu\n", iter);
                return 2;
            }
            continue;
        }
        for (size_t i = 0; i < n; i++) {
            size_t len = cr_decoder_feed(&dec, input[i], payload);
            if (len == 0) {
                continue;
            }
            yielded++;
            uint16_t want = (uint16_t)((payload[len - 2u] << 8) | payload[len - 1u]);
            if (len > CR_MAX_PAYLOAD || len < 4 || cr_crc16(payload, len - 2u) != want) {
                fprintf(stderr, "decoder yielded a bad payload at input %lu\n", iter);
                return 3;
            }
            cr_fw_handle_payload(&fw, payload, len);
        }
        if ((iter & 63u) == 0) {
            cr_fw_tick(&fw);
        }
    }
    printf("{\"inputs\": %lu, \"clean\": %lu, \"clean_decoded\": %lu, \"mangled_yielded\": %lu, "
           "\"bad_frames\": %u, \"crc_errors\": %u, \"oversize\": %u}\n",
           count, clean, clean_decoded, yielded, dec.stats.bad_frames, dec.stats.crc_errors,
           dec.stats.oversize);
    return clean == clean_decoded ? 0 : 4;
}
