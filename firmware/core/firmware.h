/*
 * firmware.h - the crepitus firmware core: session, commands, watchdog, safety latches, and
 * device-side rendering (estimator -> stick-slip model -> actuator chain) at the tick rate.
 *
 * A board calls cr_fw_init() once at reset, cr_fw_tick() from its periodic tick (interrupt)
 * and cr_fw_poll() from its main loop. Everything is in the cr_fw struct: no allocation.
 */
#ifndef CR_FIRMWARE_H
#define CR_FIRMWARE_H

#include <stdbool.h>
#include <stdint.h>

#include "../hal.h"
#include "actuator.h"
#include "components.h"
#include "messages.h"
#include "model.h"
#include "wire.h"

#define CR_FIRMWARE_MAJOR 2u
#define CR_FIRMWARE_MINOR 0u
#define CR_FIRMWARE_PATCH 0u
#define CR_PROTOCOL_VERSION 2u
#define CR_DEFAULT_WATCHDOG_MS 20u
#define CR_DEFAULT_RENDER_WATCHDOG_MS 250u
#define CR_MAX_WATCHDOG_MS 1000u
#define CR_OVERCURRENT_FACTOR 1.25f

/* Status bits (SAMPLE.status) */
#define CR_ST_ENABLED (1u << 0)
#define CR_ST_ESTOPPED (1u << 1)
#define CR_ST_FAULTED (1u << 2)
#define CR_ST_CURRENT_LIMITED (1u << 3)
#define CR_ST_WATCHDOG_ARMED (1u << 4)
#define CR_ST_RENDERING (1u << 5)

/* Fault bits (SAMPLE.faults) */
#define CR_F_WATCHDOG (1u << 0)
#define CR_F_ESTOP (1u << 1)
#define CR_F_OVERCURRENT (1u << 2)
#define CR_F_ENCODER (1u << 3)
#define CR_F_COMMAND_INVALID (1u << 4)
#define CR_F_JOINT_RANGE (1u << 5)
#define CR_F_VELOCITY (1u << 6)
#define CR_F_RESET (1u << 7)
#define CR_F_INTERNAL (1u << 15)

/* Command flags */
#define CR_CMD_ENABLE (1u << 0)
#define CR_CMD_ESTOP (1u << 1)
#define CR_CMD_CLEAR_FAULTS (1u << 2)

/* HELLO capabilities */
#define CR_CAP_RENDER (1u << 0)   /* device-side rendering (RENDER_PARAMS, RENDER_CONTROL) */
#define CR_CAP_IWDG (1u << 1)     /* an independent hardware watchdog resets a hung core */
#define CR_CAP_COMPONENTS (1u << 2) /* renders component models (RENDER_MODEL, components.h) */
/* cr_config.capabilities only, never sent: answer as firmware 2.0 without component models
 * (no COMPONENTS bit, RENDER_MODEL ignored), so hosts can be tested against it. */
#define CR_CAP_WITHHOLD_COMPONENTS (1u << 31)

typedef enum { CR_RESET_POWER_ON = 0, CR_RESET_WATCHDOG = 1 } cr_reset_cause;

typedef struct {
    char device_id[16];
    uint32_t counts_per_rev;
    float gear_ratio;
    float current_limit;       /* [A] */
    uint16_t watchdog_ms;      /* default host-rendering watchdog [ms] */
    uint32_t tick_hz;          /* tick (and render) rate [Hz] */
    uint32_t sample_hz;        /* sample report rate [Hz]; tick_hz must be a multiple */
    uint8_t max_protocol;      /* 2; 1 makes the core answer as version-1 firmware */
    uint32_t capabilities;     /* CR_CAP_ bits the board supports (RENDER is added by v2) */
} cr_config;

#define CR_MAX_REPORTS 4u

typedef struct {
    float inertia, stiffness, kinetic, max_static;
    cr_actuator actuator;
    float rad_per_count, joint_zero, joint_min, joint_max, velocity_limit, damping;
    float velocity_cutoff_hz, acceleration_cutoff_hz;
    float motor_sign;
    uint16_t render_watchdog_ms;
} cr_render_params;

typedef struct {
    cr_config cfg;
    cr_board *board;
    /* clock */
    uint64_t time_us;
    uint32_t tick_us;
    uint32_t tick_count;
    uint32_t last_kicked_tick;
    uint32_t sample_div;
    uint32_t sample_phase;
    /* session and safety */
    uint8_t protocol;          /* negotiated protocol version */
    uint16_t watchdog_ms;
    uint16_t faults;
    bool enabled;
    bool current_limited;
    bool watchdog_armed;
    uint64_t last_command_us;
    uint32_t last_command_seq;
    uint32_t commands_received;
    float setpoint;            /* host set-point [A], clamped */
    float applied;             /* current sent to the HAL [A] */
    bool output_on;
    /* rendering */
    bool params_valid;
    bool rendering;
    cr_render_params params;
    cr_model_params model;
    cr_render_model render_model;  /* what start_render renders (RENDER_PARAMS: its stick-slip) */
    cr_render_state render_state;
    float theta;               /* theta [rad] and phase of the first stick-slip object */
    uint8_t phase;
    bool model_uploaded;       /* render_model came from RENDER_MODEL, not RENDER_PARAMS */
    /* RENDER_MODEL staging (BEGIN, VALUES..., COMMIT) */
    bool stage_open;
    uint8_t stage_count;
    float stage_bandwidth_hz;
    uint8_t stage_kind[CR_MAX_COMPONENTS];
    uint8_t stage_len[CR_MAX_COMPONENTS];
    float stage_values[CR_MAX_COMPONENTS][CR_COMPONENT_VALUES];
    /* The last COMMIT's answer, repeated to a retry of it (its reply was lost). */
    bool commit_answered;
    uint32_t commit_seq;
    uint8_t commit_result;
    cr_refusal commit_why;
    cr_estimator estimator;
    float torque;              /* presented T [N m] */
    float phi;                 /* [rad] */
    uint32_t slip_events;
    /* I/O */
    cr_decoder decoder;
    uint32_t sample_seq;
    uint32_t samples_sent;
    uint32_t output_overflows;
    bool resync;
    uint32_t report_count;
    uint64_t report_time[CR_MAX_REPORTS];
    uint16_t report_faults[CR_MAX_REPORTS];
    const char *report_reason[CR_MAX_REPORTS];
} cr_fw;

void cr_fw_init(cr_fw *fw, const cr_config *cfg, cr_board *board, cr_reset_cause cause);
/* One period of the tick: watchdog, safety, rendering, output, sample. (Interrupt context.) */
void cr_fw_tick(cr_fw *fw);
/* Handle one complete payload (version..crc). Used by cr_fw_poll and by tests. */
void cr_fw_handle_payload(cr_fw *fw, const uint8_t *payload, size_t n);
/* The SAMPLE status word now (CR_ST_ bits). */
uint16_t cr_fw_status_word(const cr_fw *fw);
/* Main loop: read UART bytes, handle frames, kick the hardware watchdog if ticks advance. */
void cr_fw_poll(cr_fw *fw);

#endif
