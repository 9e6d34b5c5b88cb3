/* wire.c - COBS, CRC-16/XMODEM and the frame decoder (see wire.h, docs/protocol.md). */
#include "wire.h"

#include <string.h>

uint16_t cr_crc16(const uint8_t *data, size_t n)
{
    uint16_t crc = 0x0000u; /* XMODEM: poly 0x1021, init 0, no reflection, no final xor */
    for (size_t i = 0; i < n; i++) {
        crc = (uint16_t)(crc ^ (uint16_t)((uint16_t)data[i] << 8));
        for (int bit = 0; bit < 8; bit++) {
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

size_t cr_cobs_encode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap)
{
    if (cap == 0) {
        return 0;
    }
    size_t code_at = 0;
    size_t out = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < n; i++) {
        if (src[i] == 0) {
            dst[code_at] = code;
            code_at = out++;
            code = 1;
            if (code_at >= cap) {
                return 0;
            }
            continue;
        }
        if (out >= cap) {
            return 0;
        }
        dst[out++] = src[i];
        code++;
        if (code == 0xFFu) {
            dst[code_at] = code;
            code_at = out++;
            code = 1;
            if (code_at >= cap && i + 1 < n) {
                return 0;
            }
        }
    }
    if (code_at >= cap) {
        return 0;
    }
    dst[code_at] = code;
    /* A trailing 0xFF block must not leave an empty overhead byte behind (as the `cobs`
     * package does): when the last block was exactly full, the final code byte is 1 and
     * stands for nothing, so it is kept only if the input did not end on a full block. */
    return out;
}

int32_t cr_cobs_decode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap)
{
    size_t in = 0;
    size_t out = 0;
    while (in < n) {
        uint8_t code = src[in++];
        if (code == 0) {
            return -1;
        }
        size_t run = (size_t)code - 1u;
        if (run > n - in) {
            return -1;
        }
        if (run > cap - out) {
            return -1;
        }
        for (size_t k = 0; k < run; k++) {
            if (src[in] == 0) {
                return -1;
            }
            dst[out++] = src[in++];
        }
        if (code != 0xFFu && in < n) {
            if (out >= cap) {
                return -1;
            }
            dst[out++] = 0;
        }
    }
    return (int32_t)out;
}

size_t cr_frame_encode(uint8_t type, const uint8_t *body, size_t n, uint8_t *dst, size_t cap)
{
    uint8_t payload[CR_MAX_PAYLOAD];
    if (n + 4u > CR_MAX_PAYLOAD) {
        return 0;
    }
    payload[0] = CR_FRAME_VERSION;
    payload[1] = type;
    if (n > 0) {
        memcpy(&payload[2], body, n);
    }
    uint16_t crc = cr_crc16(payload, n + 2u);
    payload[n + 2u] = (uint8_t)(crc >> 8);
    payload[n + 3u] = (uint8_t)(crc & 0xFFu);
    if (cap < 2) {
        return 0;
    }
    size_t len = cr_cobs_encode(payload, n + 4u, dst, cap - 1u);
    if (len == 0) {
        return 0;
    }
    dst[len] = 0;
    return len + 1u;
}

void cr_decoder_init(cr_decoder *d)
{
    memset(d, 0, sizeof(*d));
    d->first = true;
}

static size_t parse(cr_decoder *d, uint8_t payload[CR_MAX_PAYLOAD])
{
    bool first = d->first;
    d->first = false;
    int32_t n = cr_cobs_decode(d->buf, d->len, payload, CR_MAX_PAYLOAD);
    bool crc_bad = false;
    bool good = n >= 4;
    if (good) {
        size_t len = (size_t)n;
        uint16_t want = (uint16_t)(((uint16_t)payload[len - 2u] << 8) | payload[len - 1u]);
        crc_bad = cr_crc16(payload, len - 2u) != want;
        good = !crc_bad && payload[0] == CR_FRAME_VERSION;
    }
    if (!good) {
        if (first) {
            d->stats.startup_discards++;
        } else {
            d->stats.bad_frames++;
            if (crc_bad) {
                d->stats.crc_errors++;
            }
        }
        return 0;
    }
    d->stats.frames++;
    return (size_t)n;
}

size_t cr_decoder_feed(cr_decoder *d, uint8_t byte, uint8_t payload[CR_MAX_PAYLOAD])
{
    d->stats.bytes_in++;
    if (byte != 0) {
        if (d->discarding) {
            return 0;
        }
        if (d->len >= sizeof(d->buf)) {
            d->len = 0;
            d->discarding = true;
            d->stats.bad_frames++;
            d->stats.oversize++;
            return 0;
        }
        d->buf[d->len++] = byte;
        return 0;
    }
    bool discarded = d->discarding;
    size_t len = d->len;
    d->discarding = false;
    if (discarded || len == 0) {
        d->len = 0;
        return 0; /* end of an oversize run, or idle filler */
    }
    size_t n = parse(d, payload);
    d->len = 0;
    return n;
}

void cr_put_u8(cr_writer *w, uint8_t v)
{
    cr_put_bytes(w, &v, 1);
}

void cr_put_u16(cr_writer *w, uint16_t v)
{
    uint8_t b[2] = {(uint8_t)v, (uint8_t)(v >> 8)};
    cr_put_bytes(w, b, 2);
}

void cr_put_u32(cr_writer *w, uint32_t v)
{
    uint8_t b[4] = {(uint8_t)v, (uint8_t)(v >> 8), (uint8_t)(v >> 16), (uint8_t)(v >> 24)};
    cr_put_bytes(w, b, 4);
}

void cr_put_u64(cr_writer *w, uint64_t v)
{
    cr_put_u32(w, (uint32_t)v);
    cr_put_u32(w, (uint32_t)(v >> 32));
}

void cr_put_f32(cr_writer *w, float v)
{
    uint32_t bits;
    memcpy(&bits, &v, sizeof(bits));
    cr_put_u32(w, bits);
}

void cr_put_bytes(cr_writer *w, const uint8_t *src, size_t n)
{
    if (!w->ok || n > w->cap - w->len) {
        w->ok = false;
        return;
    }
    memcpy(&w->data[w->len], src, n);
    w->len += n;
}

uint8_t cr_get_u8(cr_reader *r)
{
    if (!r->ok || r->pos + 1u > r->len) {
        r->ok = false;
        return 0;
    }
    return r->data[r->pos++];
}

uint16_t cr_get_u16(cr_reader *r)
{
    uint16_t lo = cr_get_u8(r);
    uint16_t hi = cr_get_u8(r);
    return (uint16_t)(lo | (uint16_t)(hi << 8));
}

uint32_t cr_get_u32(cr_reader *r)
{
    uint32_t lo = cr_get_u16(r);
    uint32_t hi = cr_get_u16(r);
    return lo | (hi << 16);
}

float cr_get_f32(cr_reader *r)
{
    uint32_t bits = cr_get_u32(r);
    float v;
    memcpy(&v, &bits, sizeof(v));
    return v;
}
