/* hal_sim.h -- hal.h on the virtual board (sim_device): the state a board's "hardware" holds.
 *
 * The HAL functions of hal.h take no board argument, yet several virtual boards may live in one
 * process (and serve ports from different threads).  So the HAL reaches its board through a
 * thread-local "current" pointer: the board calls sim_hal_select(&its_hal) on the thread that is about
 * to call into fw_* (fw_init, fw_encoder_edge, fw_uart_rx, fw_control_tick), and every hal_* call made
 * from inside the firmware on that thread lands in that board's sim_hal_t.  A hal_* call with no board
 * selected is a bug in the board and aborts with a message.
 */
#ifndef HAL_SIM_H
#define HAL_SIM_H

#include <stdint.h>

#include "hal.h"

#define SIM_HAL_MAX_AXES 8
#define SIM_HAL_TX_CAP 8192u
#define SIM_HAL_CAN_TX_CAP 256u /* frames: the TX mailboxes plus a software queue */

/* One classic CAN frame as the firmware sent it (11-bit identifier, 0..8 data bytes). */
typedef struct {
    uint16_t cob_id;
    uint8_t len;
    uint8_t data[8];
} sim_can_frame_t;

typedef struct {
    int16_t pwm[SIM_HAL_MAX_AXES];        /* last duty written by the firmware, clamped to +-HAL_PWM_MAX */
    int16_t current_mA[SIM_HAL_MAX_AXES]; /* current sense, set by the board from the plant */
    uint8_t current_rounds;               /* the board's samplings of current_mA, mod 256 */
    uint16_t input_voltage_dV;            /* supply sense, set by the board */
    int16_t temperature_C[SIM_HAL_MAX_AXES]; /* winding temperature sense, set by the board */
    uint8_t bridge_fault[SIM_HAL_MAX_AXES];  /* the bridges' fault lines, set by the board */
    uint8_t reset_cause;                     /* HAL_RESET_*, set by the board before fw_init */
    uint32_t baud;                        /* link rate the firmware configured (bit/s) */
    /* UART TX queue (FIFO ring); the board drains it */
    uint8_t tx[SIM_HAL_TX_CAP];
    uint32_t tx_head;                     /* index of the oldest byte */
    uint32_t tx_len;
    uint32_t tx_written;                  /* bytes ever queued (wraps; the board counts new bytes) */
    uint32_t tx_dropped;                  /* bytes lost because the queue was full */
    /* Return Delay Time asked for (hal_uart_reply_delay_us) and not yet taken by the board: the
     * bytes from tx_written = reply_delay_at on wait reply_delay_us */
    uint32_t rx_overruns; /* received bytes the board's receive queue had no room for */
    uint32_t reply_delay_us;
    uint32_t reply_delay_at;
    uint8_t eeprom[HAL_EEPROM_SIZE];
    /* CAN TX queue (FIFO ring of frames); the board drains it */
    sim_can_frame_t can_tx[SIM_HAL_CAN_TX_CAP];
    uint32_t can_tx_head;
    uint32_t can_tx_len;
    uint32_t can_tx_dropped;              /* frames lost because the queue was full */
} sim_hal_t;

/* Power-on state: PWM 0, erased EEPROM (0xFF as on the AVR), link at 1 Mbit/s (Baud Rate 3). */
void sim_hal_init(sim_hal_t *hal);

/* Make hal the target of hal_* calls made on this thread (see above); NULL deselects. */
void sim_hal_select(sim_hal_t *hal);

/* Move up to cap of the oldest queued TX bytes to out; returns how many. */
uint32_t sim_hal_tx_take(sim_hal_t *hal, uint8_t *out, uint32_t cap);

/* Move the oldest queued CAN frame to out; returns 1, or 0 if none is queued. */
int sim_hal_can_take(sim_hal_t *hal, sim_can_frame_t *out);

#endif
