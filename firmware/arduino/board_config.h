/* board_config.h -- the build settings of the AVR boards, seen first by every firmware source.
 *
 * avr.mk gives it to each source with -include; the Arduino IDE passes no project flags, so the
 * folder `make arduino-sketch` makes has `#include "board_config.h"` at the top of each source
 * instead.  The board is the one the sources are compiled for (-mmcu, the IDE's board menu).
 * A -D on the command line still wins (avr.mk's mega-1axis build: -DHB_AXES=1, hal_avr.h).
 */
#ifndef BOARD_CONFIG_H
#define BOARD_CONFIG_H

/* Neither board has a CAN controller: the Dynamixel link is the only bus (fw.h). */
#ifndef FW_NO_CAN
#define FW_NO_CAN
#endif

/* ... so the firmware's EEPROM layout is the first KB (hal.h): the Uno's whole EEPROM, a quarter
 * of the Mega's (hal_avr.c checks it against the part's E2END). */
#ifndef HAL_EEPROM_SIZE
#define HAL_EEPROM_SIZE 1024u
#endif

/* qdec_read() (quadrature.h) copies the ISR's 32-bit count with interrupts off: four loads, and
 * an edge between them would give a torn count (a carry across bytes: off by 256 or more).  In
 * assembly, so that no header is needed here. */
#define QDEC_ATOMIC_BEGIN()                                                                        \
    uint8_t qdec_sreg_;                                                                            \
    __asm__ __volatile__("in %0, __SREG__\n\tcli" : "=r"(qdec_sreg_)::"memory")
#define QDEC_ATOMIC_END() __asm__ __volatile__("out __SREG__, %0" ::"r"(qdec_sreg_) : "memory")

/* The encoder ISR counts the bursts of undecodable transitions itself and stops the board
 * (hal_avr.c: the interrupts may leave no tick to run); the tick does not (axis.c). */
#define FW_PORT_EDGE_GUARD

/* A tick stage stays out of line (compiler.h FW_OUTLINE): inlined into the tick it would share
 * one frame with everything else live there, and avr-gcc spills to the stack. */
#define FW_OUTLINE __attribute__((noinline))

/* The routines this port brings in assembly (*.S here, each checked against the C form in the
 * avr tier); the core then leaves out its C default (axis.h, pid.h, profile.h). */
#define FW_PORT_AXIS_TICK
#define FW_PORT_PID_MUL
#define FW_PORT_PID_STEP
#define FW_PORT_PROFILE_ADVANCE

/* The Mega's current sense (a VNH5019's CS output, hal_avr.h) gives |I|; the HAL signs it with
 * the bridge's direction, and the current loop takes the sign of the winding's voltage instead
 * (axis.c axis_current_q8): the direction is wrong while the shaft drives the current. */
#if defined(__AVR_ATmega2560__) && !defined(FW_CURRENT_SENSE_MAGNITUDE)
#define FW_CURRENT_SENSE_MAGNITUDE
#endif

#if defined(__AVR_ATmega328P__)
/* No current sense wired on the Uno (hal_avr.h): no current loop, and Operating Mode refuses
 * Current (0) and Current-based Position (5) with Data Range Error (axis.h). */
#ifndef FW_NO_CURRENT_SENSE
#define FW_NO_CURRENT_SENSE
#endif
/* The compatibility profiles (compat.h) do not fit the Uno's 32 KB of flash: it serves
 * hilbridge's own table only (docs/compat.md). */
#ifndef FW_NO_PROFILES
#define FW_NO_PROFILES
#endif
/* Uno, 2 KB of RAM: room for two axes, and one PID dt slot per loop (pid.h) */
#ifndef FW_MAX_AXES
#define FW_MAX_AXES 2
#endif
#ifndef PID_DT_SLOTS
#define PID_DT_SLOTS 1
#endif
/* the longest packet taken: a WRITE of the whole writable table (ID .. Goal Position, 126 bytes)
 * fits, as does a 4-byte SYNC_WRITE to 23 IDs; the Mega takes 256 (dxl_slave.h) */
#ifndef DXL_RX_BUF
#define DXL_RX_BUF 128u
#endif
#endif

#endif
