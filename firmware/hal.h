/*
 * hal.h - the few functions a board must provide to run the crepitus firmware core.
 *
 * Every function takes the board handle given to cr_fw_init(); a single-board port may ignore
 * it. The core calls these from cr_fw_tick() (the periodic tick, an interrupt on a real board)
 * and from cr_fw_poll() (the main loop). None of them may block.
 *
 * Units: encoder counts are raw motor-side quadrature counts (signed, wrapping is the board's
 * job: it must extend a 16-bit timer to 32 bits); currents in A; times in us.
 */
#ifndef CR_HAL_H
#define CR_HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef struct cr_board cr_board;

/* Raw motor encoder count (signed, 32-bit extended). */
int32_t hal_encoder_count(cr_board *board);
/* Measured motor current [A] (0 if the board cannot measure it). */
float hal_measured_current(cr_board *board);
/* Current set-point for the amplifier [A], already clamped by the core. */
void hal_set_current(cr_board *board, float current_a);
/* Amplifier output enable; false must force zero current in hardware. */
void hal_set_output_enable(cr_board *board, bool enable);
/* True while the hardware e-stop input is active (button pressed or loop open). */
bool hal_estop_input(cr_board *board);
/* Read up to cap received UART bytes into buf; returns how many (0 if none). */
size_t hal_uart_read(cr_board *board, uint8_t *buf, size_t cap);
/* Queue n bytes for transmission, all of them or none (so a full buffer never cuts a
 * frame); returns n or 0. Never blocks. */
size_t hal_uart_write(cr_board *board, const uint8_t *buf, size_t n);
/* Kick the independent hardware watchdog. */
void hal_watchdog_kick(cr_board *board);
/* Critical section around message handling: the tick must not run inside it. */
void hal_critical_enter(cr_board *board);
void hal_critical_exit(cr_board *board);

#endif
