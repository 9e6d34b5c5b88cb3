/*
 * messages.h - the typed messages of docs/protocol.md (protocol version 2) and their
 * little-endian layouts. Encoders return the frame length (0 if the buffer is too small);
 * the decoder checks the body length of each type exactly.
 */
#ifndef CR_MESSAGES_H
#define CR_MESSAGES_H

#include <stddef.h>
#include <stdint.h>

#include "wire.h"

enum {
    CR_MSG_HELLO_REQUEST = 0x01,
    CR_MSG_HELLO = 0x02,
    CR_MSG_SAMPLE = 0x10,
    CR_MSG_RENDER_SAMPLE = 0x11,
    CR_MSG_COMMAND = 0x20,
    CR_MSG_FAULT = 0x30,
    CR_MSG_RENDER_PARAMS = 0x40,
    CR_MSG_REPLY = 0x41,
    CR_MSG_RENDER_CONTROL = 0x42,
    CR_MSG_RENDER_MODEL = 0x43,  /* host -> device: a component model, in parts (v2) */
    CR_MSG_MODEL_REPLY = 0x44,   /* device -> host: the answer to each RENDER_MODEL part */
};

#define CR_MAX_REASON 48u
#define CR_RENDER_FLOATS 17u

typedef struct {
    uint8_t protocol_version;
    uint16_t watchdog_ms;
} cr_msg_hello_request;

typedef struct {
    char device_id[16];
    uint8_t firmware[3];
    uint32_t counts_per_rev;
    float gear_ratio;
    float current_limit;
    uint8_t protocol_version;
    uint16_t watchdog_ms;
    /* version 2 only */
    uint32_t capabilities;
    uint16_t render_rate_hz;
    uint16_t sample_rate_hz;
} cr_msg_hello;

typedef struct {
    uint32_t seq;
    uint64_t time_us;
    int32_t encoder_count;
    float current;
    uint16_t status;
    uint16_t faults;
    uint32_t last_command_seq;
    /* RENDER_SAMPLE only */
    float phi, phi_dot, theta, torque;
    uint8_t phase;
    uint32_t slip_events;
} cr_msg_sample;

typedef struct {
    uint32_t seq;
    float current_setpoint;
    uint8_t flags;
    uint32_t sample_seq;
} cr_msg_command;

typedef struct {
    uint64_t time_us;
    uint16_t faults;
    char reason[CR_MAX_REASON + 1u];
} cr_msg_fault;

/* Field order of RENDER_PARAMS; the REPLY names a refused field by this index. */
enum {
    CR_P_INERTIA, CR_P_STIFFNESS, CR_P_KINETIC, CR_P_MAX_STATIC, CR_P_GEAR_FRICTION,
    CR_P_COMPENSATION_GAIN, CR_P_SMOOTHING_VELOCITY, CR_P_TORQUE_PER_AMP, CR_P_TORQUE_LIMIT,
    CR_P_RAD_PER_COUNT, CR_P_JOINT_ZERO, CR_P_JOINT_MIN, CR_P_JOINT_MAX, CR_P_VELOCITY_LIMIT,
    CR_P_DAMPING, CR_P_VELOCITY_CUTOFF, CR_P_ACCELERATION_CUTOFF, CR_P_MOTOR_SIGN,
    CR_P_RENDER_WATCHDOG, CR_P_NONE = 0xFF
};

typedef struct {
    uint32_t seq;
    float value[CR_RENDER_FLOATS]; /* in the order of the CR_P_ enum */
    int8_t motor_sign;
    uint16_t render_watchdog_ms;
} cr_msg_render_params;

typedef struct {
    uint32_t seq;
    uint8_t start; /* 1 start rendering, 0 stop */
} cr_msg_render_control;

/* RENDER_MODEL operations and layout: <IBBBB> seq, op, component, kind, offset, then up to
 * CR_MODEL_MAX_VALUES float32 values. BEGIN: component = the number of components, values[0]
 * = the current-loop bandwidth [Hz]; VALUES: component's kind and values[offset...]; COMMIT:
 * validate the whole model and make it the one start_render renders. */
enum { CR_MODEL_BEGIN = 0, CR_MODEL_VALUES = 1, CR_MODEL_COMMIT = 2 };
#define CR_MODEL_MAX_VALUES 28u

typedef struct {
    uint32_t seq;
    uint8_t op;
    uint8_t component;
    uint8_t kind;
    uint8_t offset;
    uint8_t count; /* values carried */
    float value[CR_MODEL_MAX_VALUES];
} cr_msg_render_model;

/* MODEL_REPLY: <IBBBBf> seq, op, result, component (255 none), field (255 none), bound. */
typedef struct {
    uint32_t seq;
    uint8_t op;
    uint8_t result;
    uint8_t component;
    uint8_t field;
    float bound;
} cr_msg_model_reply;

/* REPLY result codes */
enum {
    CR_OK = 0,
    CR_ERR_RANGE = 1,        /* a field out of its accepted range */
    CR_ERR_PASSIVITY = 2,    /* k_r above the Colgate-Schenkel bound 2 b / T */
    CR_ERR_DELIVERABLE = 3,  /* more torque than the device can deliver */
    CR_ERR_BUSY = 4,         /* parameters sent while rendering */
    CR_ERR_NO_PARAMS = 5,    /* start without accepted parameters */
    CR_ERR_FAULTED = 6,      /* start while a fault or e-stop is latched */
    CR_ERR_MALFORMED = 7,    /* a body of the wrong length */
};

typedef struct {
    uint32_t seq;
    uint8_t request;
    uint8_t result;
    uint8_t field;
    float bound;
} cr_msg_reply;

size_t cr_msg_encode_hello_request(const cr_msg_hello_request *m, uint8_t *out, size_t cap);
size_t cr_msg_encode_hello(const cr_msg_hello *m, uint8_t *out, size_t cap);
size_t cr_msg_encode_sample(const cr_msg_sample *m, uint8_t type, uint8_t *out, size_t cap);
size_t cr_msg_encode_command(const cr_msg_command *m, uint8_t *out, size_t cap);
size_t cr_msg_encode_fault(const cr_msg_fault *m, uint8_t *out, size_t cap);
size_t cr_msg_encode_render_params(const cr_msg_render_params *m, uint8_t *out, size_t cap);
size_t cr_msg_encode_reply(const cr_msg_reply *m, uint8_t *out, size_t cap);
size_t cr_msg_encode_render_control(const cr_msg_render_control *m, uint8_t *out, size_t cap);

size_t cr_msg_encode_render_model(const cr_msg_render_model *m, uint8_t *out, size_t cap);
size_t cr_msg_encode_model_reply(const cr_msg_model_reply *m, uint8_t *out, size_t cap);

/* Body decoders: return 1 when the body has the exact layout, else 0. */
int cr_msg_decode_hello_request(const uint8_t *body, size_t n, cr_msg_hello_request *m);
int cr_msg_decode_command(const uint8_t *body, size_t n, cr_msg_command *m);
int cr_msg_decode_render_params(const uint8_t *body, size_t n, cr_msg_render_params *m);
int cr_msg_decode_render_control(const uint8_t *body, size_t n, cr_msg_render_control *m);
int cr_msg_decode_render_model(const uint8_t *body, size_t n, cr_msg_render_model *m);

#endif
