/* hal.h -- the only door from firmware/core to hardware.
 *
 * One implementation per board:
 *   firmware/hal/sim/   the virtual board on the host (sim_device drives it)
 *   firmware/arduino/   the ATmega2560 (Arduino Mega 2560)
 *
 * Nothing here reads a clock: time reaches the core as the dt of fw_control_tick().
 * Inputs that a real board raises as interrupts (encoder edges, received UART bytes, CAN frames)
 * are delivered by the board calling fw_encoder_edge() / fw_uart_rx() / fw_can_rx() (see fw.h),
 * not polled here.
 */
#ifndef HAL_H
#define HAL_H

#include <stdint.h>

/* PWM duty in Dynamixel PWM units: -HAL_PWM_MAX..HAL_PWM_MAX is -100 %..+100 % of the supply
 * (0.113 % per unit, as Goal/Present PWM on the X series). The sign is the H-bridge direction. */
#define HAL_PWM_MAX 885

void hal_pwm_write(uint8_t axis, int16_t duty);

/* Motor current measured by the H-bridge's current sense, mA, signed like the duty. */
int16_t hal_current_read_mA(uint8_t axis);

/* Rounds of current conversions completed so far, mod 256 (every axis' sense in one round): a
 * control tick that finds the count of the last one has no new current to act on -- a board
 * running control periods it missed back to back gets one sample for all of them. */
uint8_t hal_current_rounds(void);

/* Supply (H-bridge) voltage, units of 0.1 V. */
uint16_t hal_input_voltage_read_dV(void);

/* Winding temperature of axis' motor, whole degrees C: the board's temperature sense (Present
 * Temperature, 146; a board without one reads 0). */
int16_t hal_temperature_read_C(uint8_t axis);

/* Non-zero while the H-bridge channel of axis reports a fault (a VNH5019's EN/DIAG line pulled
 * low: thermal shutdown, short circuit, under-voltage; its outputs are then off). */
uint8_t hal_bridge_fault(uint8_t axis);

/* Why the board last started (fw_init reports it): */
#define HAL_RESET_POWER_ON 0u /* power-up, the reset pin, a programmer */
#define HAL_RESET_WATCHDOG 1u /* its hardware watchdog: the main loop had stopped */
#define HAL_RESET_BROWN_OUT 2u /* its supply fell below what it runs on */
uint8_t hal_reset_cause(void);

/* Axis starts again (power-up, REBOOT): what the board's own guards had cut off of it (the AVR's
 * encoder-interrupt guard, firmware/arduino/hal_avr.c) goes back into service. */
void hal_axis_restart(uint8_t axis);

/* Bytes out on the Dynamixel link; the board queues them (a UART TX buffer). */
void hal_uart_write(const uint8_t *data, uint16_t len);

/* Received bytes the board lost before hal_uart_read returned them (since power-on, mod 65536). */
uint16_t hal_uart_rx_overruns(void);

/* Reconfigure the link after a Baud Rate (8) write; called after the status packet is queued. */
void hal_uart_set_baud(uint32_t baud);

/* Return Delay Time: the bytes written from now on (a status packet) leave no sooner than us
 * after the instruction packet that asked for them arrived.  Called before each status; a board
 * takes the first call of a burst (a SYNC_READ's statuses follow the first at once). */
void hal_uart_reply_delay_us(uint32_t us);

/* One CAN 2.0A data frame out on the bus: 11-bit cob_id, len 0..8 bytes (CANopen uses no RTR and
 * no 29-bit IDs).  The board queues it; received frames come in through fw_can_rx() (fw.h).
 * A build with FW_NO_CAN defined (a board without a CAN controller) never calls it. */
void hal_can_send(uint16_t cob_id, const uint8_t *data, uint8_t len);

/* Non-volatile configuration memory (AVR EEPROM; a byte array on the virtual board), of which
 * the firmware uses HAL_EEPROM_SIZE bytes: 4 KB by default, an ATmega2560's, where the CANopen
 * nodes' records lie above the first KB (canopen.h); a board's build may take less (the AVR
 * builds, without CAN: 1 KB, the Uno's whole EEPROM; board_config.h) -- fw.c checks that the
 * layout of FW_MAX_AXES axes fits it, the HAL that it fits the part. */
#ifndef HAL_EEPROM_SIZE
#define HAL_EEPROM_SIZE 4096u
#endif
void hal_eeprom_read(uint16_t addr, uint8_t *data, uint16_t len);
void hal_eeprom_write(uint16_t addr, const uint8_t *data, uint16_t len);

#endif
