/*
 * wire.h - framing of docs/protocol.md: COBS, CRC-16/XMODEM, the frame decoder, and
 * little-endian field packing. Every function is bound-checked against the caller's capacity.
 */
#ifndef CR_WIRE_H
#define CR_WIRE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define CR_FRAME_VERSION 1u   /* first payload byte of every frame */
#define CR_MAX_PAYLOAD 128u   /* longest decoded payload (version..crc) */
/* Longest COBS-encoded payload, without the delimiter. */
#define CR_MAX_ENCODED (CR_MAX_PAYLOAD + CR_MAX_PAYLOAD / 254u + 2u)

uint16_t cr_crc16(const uint8_t *data, size_t n);
/* COBS-encode n bytes into dst (no delimiter); returns the length, 0 if dst is too small. */
size_t cr_cobs_encode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap);
/* COBS-decode; returns the decoded length, or -1 for an invalid encoding or a full dst. */
int32_t cr_cobs_decode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap);
/* A full frame (COBS(version type body crc) 0x00) into dst; returns its length or 0. */
size_t cr_frame_encode(uint8_t type, const uint8_t *body, size_t n, uint8_t *dst, size_t cap);

typedef struct {
    uint32_t frames;          /* valid payloads delivered */
    uint32_t bad_frames;      /* dropped: COBS, CRC, version or length error */
    uint32_t crc_errors;      /* of which CRC mismatches */
    uint32_t oversize;        /* of which longer than the maximum */
    uint32_t bytes_in;
    uint32_t startup_discards;/* a bad first frame (joined mid-frame) */
} cr_decoder_stats;

typedef struct {
    uint8_t buf[CR_MAX_ENCODED];
    size_t len;
    bool discarding;
    bool first;
    cr_decoder_stats stats;
} cr_decoder;

void cr_decoder_init(cr_decoder *d);
/*
 * Feed one byte. Returns the payload length (>= 4: version, type, body, crc, CRC checked and
 * version checked) written to payload (capacity CR_MAX_PAYLOAD) when a frame completes, else 0.
 */
size_t cr_decoder_feed(cr_decoder *d, uint8_t byte, uint8_t payload[CR_MAX_PAYLOAD]);

/* Little-endian packing into a cursor; put/get fail (set ok = false) past the end. */
typedef struct {
    uint8_t *data;
    size_t cap;
    size_t len;
    bool ok;
} cr_writer;

typedef struct {
    const uint8_t *data;
    size_t len;
    size_t pos;
    bool ok;
} cr_reader;

void cr_put_u8(cr_writer *w, uint8_t v);
void cr_put_u16(cr_writer *w, uint16_t v);
void cr_put_u32(cr_writer *w, uint32_t v);
void cr_put_u64(cr_writer *w, uint64_t v);
void cr_put_f32(cr_writer *w, float v);
void cr_put_bytes(cr_writer *w, const uint8_t *src, size_t n);
uint8_t cr_get_u8(cr_reader *r);
uint16_t cr_get_u16(cr_reader *r);
uint32_t cr_get_u32(cr_reader *r);
float cr_get_f32(cr_reader *r);

#endif
