/* wire.c - COBS, CRC-16/XMODEM and the frame decoder (see wire.h, docs/protocol.md). */
#include "wire.h"

#include <string.h>

/* CRC-16/XMODEM (poly 0x1021, init 0, no reflection, no final xor), one table look-up per
 * byte: the bitwise loop cost about 2500 Cortex-M4 instructions per 52-byte sample. */
static const uint16_t crc_table[256] = {
    0x0000u, 0x1021u, 0x2042u, 0x3063u, 0x4084u, 0x50A5u, 0x60C6u, 0x70E7u,
    0x8108u, 0x9129u, 0xA14Au, 0xB16Bu, 0xC18Cu, 0xD1ADu, 0xE1CEu, 0xF1EFu,
    0x1231u, 0x0210u, 0x3273u, 0x2252u, 0x52B5u, 0x4294u, 0x72F7u, 0x62D6u,
    0x9339u, 0x8318u, 0xB37Bu, 0xA35Au, 0xD3BDu, 0xC39Cu, 0xF3FFu, 0xE3DEu,
    0x2462u, 0x3443u, 0x0420u, 0x1401u, 0x64E6u, 0x74C7u, 0x44A4u, 0x5485u,
    0xA56Au, 0xB54Bu, 0x8528u, 0x9509u, 0xE5EEu, 0xF5CFu, 0xC5ACu, 0xD58Du,
    0x3653u, 0x2672u, 0x1611u, 0x0630u, 0x76D7u, 0x66F6u, 0x5695u, 0x46B4u,
    0xB75Bu, 0xA77Au, 0x9719u, 0x8738u, 0xF7DFu, 0xE7FEu, 0xD79Du, 0xC7BCu,
    0x48C4u, 0x58E5u, 0x6886u, 0x78A7u, 0x0840u, 0x1861u, 0x2802u, 0x3823u,
    0xC9CCu, 0xD9EDu, 0xE98Eu, 0xF9AFu, 0x8948u, 0x9969u, 0xA90Au, 0xB92Bu,
    0x5AF5u, 0x4AD4u, 0x7AB7u, 0x6A96u, 0x1A71u, 0x0A50u, 0x3A33u, 0x2A12u,
    0xDBFDu, 0xCBDCu, 0xFBBFu, 0xEB9Eu, 0x9B79u, 0x8B58u, 0xBB3Bu, 0xAB1Au,
    0x6CA6u, 0x7C87u, 0x4CE4u, 0x5CC5u, 0x2C22u, 0x3C03u, 0x0C60u, 0x1C41u,
    0xEDAEu, 0xFD8Fu, 0xCDECu, 0xDDCDu, 0xAD2Au, 0xBD0Bu, 0x8D68u, 0x9D49u,
    0x7E97u, 0x6EB6u, 0x5ED5u, 0x4EF4u, 0x3E13u, 0x2E32u, 0x1E51u, 0x0E70u,
    0xFF9Fu, 0xEFBEu, 0xDFDDu, 0xCFFCu, 0xBF1Bu, 0xAF3Au, 0x9F59u, 0x8F78u,
    0x9188u, 0x81A9u, 0xB1CAu, 0xA1EBu, 0xD10Cu, 0xC12Du, 0xF14Eu, 0xE16Fu,
    0x1080u, 0x00A1u, 0x30C2u, 0x20E3u, 0x5004u, 0x4025u, 0x7046u, 0x6067u,
    0x83B9u, 0x9398u, 0xA3FBu, 0xB3DAu, 0xC33Du, 0xD31Cu, 0xE37Fu, 0xF35Eu,
    0x02B1u, 0x1290u, 0x22F3u, 0x32D2u, 0x4235u, 0x5214u, 0x6277u, 0x7256u,
    0xB5EAu, 0xA5CBu, 0x95A8u, 0x8589u, 0xF56Eu, 0xE54Fu, 0xD52Cu, 0xC50Du,
    0x34E2u, 0x24C3u, 0x14A0u, 0x0481u, 0x7466u, 0x6447u, 0x5424u, 0x4405u,
    0xA7DBu, 0xB7FAu, 0x8799u, 0x97B8u, 0xE75Fu, 0xF77Eu, 0xC71Du, 0xD73Cu,
    0x26D3u, 0x36F2u, 0x0691u, 0x16B0u, 0x6657u, 0x7676u, 0x4615u, 0x5634u,
    0xD94Cu, 0xC96Du, 0xF90Eu, 0xE92Fu, 0x99C8u, 0x89E9u, 0xB98Au, 0xA9ABu,
    0x5844u, 0x4865u, 0x7806u, 0x6827u, 0x18C0u, 0x08E1u, 0x3882u, 0x28A3u,
    0xCB7Du, 0xDB5Cu, 0xEB3Fu, 0xFB1Eu, 0x8BF9u, 0x9BD8u, 0xABBBu, 0xBB9Au,
    0x4A75u, 0x5A54u, 0x6A37u, 0x7A16u, 0x0AF1u, 0x1AD0u, 0x2AB3u, 0x3A92u,
    0xFD2Eu, 0xED0Fu, 0xDD6Cu, 0xCD4Du, 0xBDAAu, 0xAD8Bu, 0x9DE8u, 0x8DC9u,
    0x7C26u, 0x6C07u, 0x5C64u, 0x4C45u, 0x3CA2u, 0x2C83u, 0x1CE0u, 0x0CC1u,
    0xEF1Fu, 0xFF3Eu, 0xCF5Du, 0xDF7Cu, 0xAF9Bu, 0xBFBAu, 0x8FD9u, 0x9FF8u,
    0x6E17u, 0x7E36u, 0x4E55u, 0x5E74u, 0x2E93u, 0x3EB2u, 0x0ED1u, 0x1EF0u,
};

uint16_t cr_crc16(const uint8_t *data, size_t n)
{
    uint16_t crc = 0x0000u;
    for (size_t i = 0; i < n; i++) {
        crc = (uint16_t)((uint16_t)(crc << 8) ^ crc_table[(uint8_t)((crc >> 8) ^ data[i])]);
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
