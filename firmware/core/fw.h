/* fw.h -- the firmware as a board sees it: one instance per board, N axes as Dynamixel IDs.
 *
 * A board (firmware/hal/sim for the virtual board, firmware/arduino for the ATmega2560) owns one fw_t,
 * calls fw_init() once, and then:
 *   - fw_encoder_edge() from the encoder pin-change ISR with the new A/B levels of that axis,
 *   - fw_uart_rx() for every received byte of the Dynamixel link (from the RX ISR or its drain loop),
 *   - fw_can_rx() for every received CAN data frame (unless built with FW_NO_CAN),
 *   - fw_control_tick() from the control timer, with the tick period passed in.
 * The firmware answers through hal.h only (PWM, UART bytes, CAN frames, EEPROM, current/voltage
 * sense).  Axis k is Dynamixel ID 1 + k by default and CANopen node-ID 1 + k (canopen.h).
 * No heap; all state lives in fw_t.
 */
#ifndef FW_H
#define FW_H

#include <stdbool.h>
#include <stdint.h>

#include "axis.h"
#include "dxl_slave.h"
#ifndef FW_NO_CAN
#include "canopen.h"
#endif

#ifndef FW_MAX_AXES
#define FW_MAX_AXES 3
#endif

typedef struct {
    uint8_t n_axes;
    axis_t axis[FW_MAX_AXES];
    ct_t table[FW_MAX_AXES]; /* control table image per axis, see control_table.h */
    dxl_slave_t dxl;
    uint16_t time_ms;          /* ms since fw_init, mod 65536: Realtime Tick and the link timers */
    uint16_t time_us_rem;      /* us of tick time not yet counted into time_ms */
    float dt_s;                /* the last tick period and ... */
    uint32_t dt_us;            /* ... it in whole us, at most a minute (0 before the first tick) */
    uint16_t watchdog_ms[FW_MAX_AXES]; /* since the last instruction packet for that axis */
    uint8_t watchdog_set; /* bit k: axis k's Bus Watchdog is not 0 (the tick times only those) */
#ifndef FW_NO_CURRENT_SENSE
    uint8_t sensed; /* bit k: axis k runs a current loop (the tick reads only those senses) */
    uint8_t current_rounds; /* hal_current_rounds at the last tick that read the senses */
#endif
    bool stale; /* the tables' present values are older than the axes' (fw.c freshen) */
#ifndef FW_NO_PROFILES
    compat_config_t config[FW_MAX_AXES]; /* the profile each axis presents (compat.h) */
#endif
    uint8_t baud;              /* Baud Rate (8) code of the link, shared by all axes */
#ifndef FW_NO_CAN
    co_node_t can[FW_MAX_AXES]; /* CANopen node k + 1 of axis k */
#endif
} fw_t;

/* Initialise n_axes (1..FW_MAX_AXES; clamped to that range) axes: load EEPROM (or factory
 * defaults), torque off, and set the link to the stored baud rate (hal_uart_set_baud); each
 * CANopen node sends its boot-up message (hal_can_send) and is pre-operational. */
void fw_init(fw_t *fw, uint8_t n_axes);

/* Encoder ISR body: the new levels of axis' channels, bit 1 = A, bit 0 = B. Does only the edge. */
void fw_encoder_edge(fw_t *fw, uint8_t axis, uint8_t ab);

/* One received byte of the Dynamixel link; a complete packet is executed and answered at once. */
void fw_uart_rx(fw_t *fw, uint8_t byte);

#ifndef FW_NO_CAN
/* One received CAN data frame (11-bit cob_id, len 0..8): NMT/SYNC reach every node, the rest
 * the node it addresses; answers go out through hal_can_send at once.  Boards drop remote
 * (RTR) and 29-bit frames before calling this. */
void fw_can_rx(fw_t *fw, uint16_t cob_id, const uint8_t *data, uint8_t len);
#endif

/* The control tick: velocity estimate, profile, PID, PWM out for every axis, then the
 * CANopen nodes' heartbeats and TPDOs; dt_s is the tick period. */
void fw_control_tick(fw_t *fw, float dt_s);

/* A fault a board's own guards detected (the AVR's encoder-interrupt guard, a late tick, the
 * watchdog): the Hardware Error bits into every axis of the mask (bit k: axis k); an axis whose
 * bits are in its Shutdown mask (CONTROL_LOST always is, axis.h) has torque switched off and its
 * bridge at PWM 0 at once.  On CAN its drive goes to FAULT with an EMCY (cia402.h). */
void fw_fault(fw_t *fw, uint8_t axes, uint8_t bits);

/* The slow checks, out of the control tick: the board calls it every FW_SUPERVISE_MS of its
 * time.  Present Input Voltage outside [Min, Max Voltage Limit] (34, 32) sets INPUT_VOLTAGE,
 * Present Temperature above Temperature Limit (31) OVERHEATING, a bridge's fault line
 * (hal_bridge_fault) ELECTRICAL_SHOCK, on the axes concerned (as fw_fault). */
#define FW_SUPERVISE_MS 16u
void fw_supervise(fw_t *fw);

/* Read-only view for the board and its tests: an item of axis' control table as an unsigned
 * little-endian value of `size` bytes (sign-extend at the caller for signed items). */
uint32_t fw_table_read(const fw_t *fw, uint8_t axis, uint16_t addr, uint8_t size);

#endif
