/* hal_avr.h -- hal.h on the ATmega2560 (Arduino Mega 2560, 3 axes) and the ATmega328P (Arduino Uno,
 * 2 axes), and what the sketch needs to run the firmware on it.  16 MHz clock.
 *
 * The HAL owns the firmware instance (hb_fw): the encoder ISRs reach their decoder at a link-time
 * constant address, which is what keeps them short (see hal_avr.c).
 *
 * Pins (Arduino numbers)                 Mega 2560                    Uno
 *   encoder axis 1 A / B                 20 (INT1) / 21 (INT0)        A1 / A0   (PCINT9 / PCINT8)
 *   encoder axis 2 A / B                 18 (INT3) / 19 (INT2)        A3 / A2   (PCINT11 / PCINT10)
 *   encoder axis 3 A / B                  3 (INT5) /  2 (INT4)        -
 *   H-bridge PWM axis 1 / 2 / 3           6 (OC4A) / 7 (OC4B) / 8 (OC4C)   9 (OC1A) / 10 (OC1B)
 *   H-bridge DIR axis 1 / 2 / 3          22 / 23 / 24                  7 / 8
 *   current sense axis 1 / 2 / 3         A0 / A1 / A2                 -  (reads 0 mA)
 *   supply voltage (divider)             A3                           A4
 *   temperature sense axis 1 / 2 / 3     A4 / A5 / A6                 -  (reads 0 degrees C)
 *   H-bridge EN/DIAG axis 1 / 2 / 3      37 / 36 / 35 (PC0..PC2)      4 / 5 (PD4, PD5)
 *   Dynamixel link                       USART0 (USB serial, pins 0/1)
 * PWM: fast PWM, TOP = 799, no prescaler: 16 MHz / 800 = 20 kHz, 800 steps.  Control tick: Timer5
 * (Mega) / Timer2 (Uno) compare match A, 1 kHz.  Timer0 stays Arduino's millis().
 */
#ifndef HAL_AVR_H
#define HAL_AVR_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" { /* the sketch is C++; the firmware and this HAL are C */
#endif

#include "board_config.h" /* before fw.h: FW_NO_CAN, the Uno's FW_MAX_AXES */
#include "fw.h"
#include "hal.h"

#if !defined(__AVR_ATmega2560__) && !defined(__AVR_ATmega328P__)
#error "hal_avr: build for the ATmega2560 (Arduino Mega 2560) or the ATmega328P (Arduino Uno)"
#endif
/* Axes driven (Dynamixel IDs 1..HB_AXES): all the board has pins for, unless -DHB_AXES=n. */
#ifndef HB_AXES
#if defined(__AVR_ATmega2560__)
#define HB_AXES 3
#else
#define HB_AXES 2
#endif
#endif

#if FW_MAX_AXES < HB_AXES
#error "FW_MAX_AXES is below the board's axis count"
#endif

#define HB_CONTROL_HZ 1000u
#define HB_TICK_S 0.001f

/* Current-sense gain of the H-bridge's CS output, mV per A (VNH5019: 140), and the supply
 * divider's ratio Vin / V_adc (e.g. 10 k + 1 k: 11); override with -D for other hardware. */
#ifndef HB_CS_MV_PER_A
#define HB_CS_MV_PER_A 140u
#endif
#ifndef HB_VIN_DIVIDER
#define HB_VIN_DIVIDER 11u
#endif
/* The temperature sense of each motor (Mega: A4..A6), mV per degree C from 0 degrees C (an LM35
 * on the motor's can: 10). */
#ifndef HB_TEMP_MV_PER_C
#define HB_TEMP_MV_PER_C 10u
#endif
/* A control tick this many periods late with a bridge driven is a lost control: the tick
 * timer's ISR brakes every bridge and the loop stops every axis (CONTROL_LOST; hal_avr.c).  The
 * loop takes packets only while no tick is due, so it is late by one packet's execution and a
 * tick of new coefficients at most (~7 ms, docs/faults.md); the watchdog (32 ms) comes after. */
#define HB_LATE_PERIODS 20u

/* What the board's guards cut off (hal_avr.c), set by their ISRs; the loop takes it. */
#define HB_TRIP_ENCODER 1u /* edges beyond what the ISRs count: PWM braked, encoders masked */
#define HB_TRIP_LATE 2u    /* no tick for HB_LATE_PERIODS: PWM braked */
extern volatile uint8_t hb_guard_tripped;

extern fw_t hb_fw;

/* Pins, PWM timer (outputs off), UART, ADC.  Call before fw_init (which sets the baud rate). */
void hal_avr_init(void);
/* Encoder interrupts and the control-tick timer on; call after fw_init. */
void hal_avr_start(void);
/* Control-tick periods elapsed since the last call (0: no tick due).  More than 1 means the loop
 * overran a period; the tick then covers all of them (dt = n periods), so firmware time stays true. */
uint8_t hal_avr_ticks_take(void);
/* A tick period has elapsed that hal_avr_ticks_take has not taken yet. */
bool hal_avr_tick_due(void);
/* The next received byte of the Dynamixel link, or -1 if none. */
int16_t hal_avr_rx_take(void);

#ifdef __cplusplus
}
#endif

#endif
