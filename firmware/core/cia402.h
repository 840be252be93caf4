/* cia402.h -- the CiA 402 drive profile on an axis_t: the power state machine (controlword 0x6040,
 * statusword 0x6041), modes of operation (0x6060/0x6061) and the targets (0x607A, 0x60FF,
 * 0x6071).
 *
 * States and the axis: OPERATION ENABLED and QUICK STOP ACTIVE have torque on, every other state
 * torque off.  Transitions (CiA 402 numbering; controlword commands with bit 7 = 0):
 *   NOT READY TO SWITCH ON -> SWITCH ON DISABLED   1, at the first tick after init
 *   shutdown    xxxx x110  2 (SOD->RTSO), 6 (SO->RTSO), 8 (OE->RTSO, torque off)
 *   switch on   xxxx 0111  3 (RTSO->SO), 5 (OE->SO, torque off)
 *   enable op   xxxx 1111  3+4 (RTSO->OE), 4 (SO->OE, torque on), 16 (QSA->OE)
 *   disable V   xxxx xx0x  7, 9, 10, 12 (-> SOD, torque off)
 *   quick stop  xxxx x01x  7, 10 (RTSO/SO -> SOD), 11 (OE->QSA: decelerate at Profile
 *                          Acceleration and hold; quick stop option code 6, stays in QSA)
 *   fault reset 0->1 edge of bit 7 in FAULT: 15 (-> SOD), clears the Hardware Error Status
 *   a Hardware Error bit in the Shutdown mask (axis torque off) -> FAULT REACTION ACTIVE (13)
 *   -> FAULT (14) at the next tick; other error bits only set the warning bit 7.
 *   a heartbeat event (canopen.h, 0x1016) reacts as 0x6007 abort connection option code says:
 *   0 nothing, 1 fault (13: 0x603F = 0x8130, from any state but FAULT), 2 disable voltage (a
 *   torque state -> SOD), 3 quick stop (OE -> QSA).  Its fault reaction stops the axis as the
 *   Dynamixel bus watchdog does (axis_stop: decelerate at Profile Acceleration) and FAULT (14,
 *   torque off) follows once it stands (profile or velocity ramp done; PWM mode at once).
 * The Dynamixel face drives the same axis, and the statusword tells the truth about it: torque
 * switched on over Dynamixel shows OPERATION ENABLED, switched off SWITCH ON DISABLED (FAULT
 * stays until its reset).  Bit 8 (halt) and bit 5 (change set immediately: a new set-point
 * always replaces the running one) are not used.
 *
 * Modes (enums.def CIA402_MODE; 0x6502 = 0x285):
 *   1 profile position: the set-point is 0x607A, taken on the 0->1 edge of controlword bit 4
 *     (bit 6 = relative to the last set-point), acknowledged in statusword bit 12 while bit 4
 *     stays 1; moves at 0x6081/0x6083 (Profile Velocity/Acceleration); bit 10 target reached =
 *     profile done and within 8 counts (AXIS_IN_POSITION_COUNTS).
 *   3 profile velocity: 0x60FF is followed while enabled, ramped at 0x6083; bit 10 = ramp done,
 *     bit 12 = speed at most the Moving Threshold.
 *   8 cyclic synchronous position: every 0x607A is the position goal at once (no profile);
 *     bit 12 = following the target.
 *   10 cyclic synchronous torque: every 0x6071 (per mille of the rated torque, whose current
 *     0x6075 is the Current Limit) is the current set-point at once: Goal Current = 0x6071 x
 *     Current Limit / 1000, rounded, within +-Current Limit (beyond: bit 11); the axis runs in
 *     Dynamixel Current mode (0).  Bit 12 = following the target; bit 10 is not used.  0x6077
 *     is Present Current in the same per mille.
 * PP and CSP run the axis in Dynamixel position mode (3), so 0x607D (= Min/Max Position Limit)
 * applies; PV in velocity mode (1), CST in current mode (0) (enums.def).  0x6061 shows the mode chosen while the axis
 * runs that mode's loop, else the first one of the axis' loop (position for extended position
 * too): the Dynamixel face may have changed the Operating Mode.  A target the limits clamp sets bit 11 (internal limit).
 * The mode switch is the axis' (bumpless); the table's Operating Mode reads the new mode but its
 * EEPROM copy is not rewritten (a reboot comes back in the stored mode).
 */
#ifndef CIA402_H
#define CIA402_H

#include <stdbool.h>
#include <stdint.h>

#include "axis.h"
#include "control_table.h"

typedef enum {
    CIA402_NOT_READY_TO_SWITCH_ON = 0,
    CIA402_SWITCH_ON_DISABLED,
    CIA402_READY_TO_SWITCH_ON,
    CIA402_SWITCHED_ON,
    CIA402_OPERATION_ENABLED,
    CIA402_QUICK_STOP_ACTIVE,
    CIA402_FAULT_REACTION_ACTIVE,
    CIA402_FAULT,
} cia402_state_t;

/* Modes of operation: CIA402_MODE_PROFILE_POSITION, _PROFILE_VELOCITY, _CYCLIC_SYNC_POSITION,
 * _CYCLIC_SYNC_TORQUE (enums.def), and 0x6061's "no mode" (an axis in PWM mode). */
#define CIA402_MODE_NONE 0
enum {
#define CIA402_MODE(name, value, axis_mode) CIA402_MODE_##name = (value),
#include "enums.def"
};
/* 0x6502: bit (mode - 1) of each mode (CiA 402) */
enum {
    CIA402_SUPPORTED_DRIVE_MODES = 0
#define CIA402_MODE(name, value, axis_mode) | (1 << ((value) - 1))
#include "enums.def"
};

/* Controlword bits */
#define CIA402_CW_SWITCH_ON 0x0001u
#define CIA402_CW_ENABLE_VOLTAGE 0x0002u
#define CIA402_CW_QUICK_STOP 0x0004u     /* 0 = quick stop */
#define CIA402_CW_ENABLE_OPERATION 0x0008u
#define CIA402_CW_NEW_SET_POINT 0x0010u
#define CIA402_CW_RELATIVE 0x0040u
#define CIA402_CW_FAULT_RESET 0x0080u

/* Statusword bits */
#define CIA402_SW_READY_TO_SWITCH_ON 0x0001u
#define CIA402_SW_SWITCHED_ON 0x0002u
#define CIA402_SW_OPERATION_ENABLED 0x0004u
#define CIA402_SW_FAULT 0x0008u
#define CIA402_SW_VOLTAGE_ENABLED 0x0010u
#define CIA402_SW_QUICK_STOP 0x0020u      /* 0 = quick stop active */
#define CIA402_SW_SWITCH_ON_DISABLED 0x0040u
#define CIA402_SW_WARNING 0x0080u
#define CIA402_SW_REMOTE 0x0200u
#define CIA402_SW_TARGET_REACHED 0x0400u
#define CIA402_SW_INTERNAL_LIMIT 0x0800u
#define CIA402_SW_OP_MODE_12 0x1000u      /* PP set-point acknowledge, PV speed 0, CSP following */

/* EMCY error codes (CiA 301 / 402) per Hardware Error Status bit. */
#define CIA402_EMCY_NO_ERROR 0x0000u
#define CIA402_EMCY_OVERLOAD 0x2310u          /* continuous over-current */
#define CIA402_EMCY_ELECTRICAL_SHOCK 0x2320u  /* short circuit */
#define CIA402_EMCY_INPUT_VOLTAGE 0x3200u     /* DC link voltage */
#define CIA402_EMCY_OVERHEATING 0x4310u       /* drive temperature */
#define CIA402_EMCY_ENCODER 0x7305u           /* incremental sensor 1 */
#define CIA402_EMCY_CONTROL_LOST 0x6100u      /* internal software: the control tick was lost */
#define CIA402_EMCY_HEARTBEAT 0x8130u         /* life guard error or heartbeat error */

/* 0x6007 abort connection option code */
#define CIA402_ABORT_NO_ACTION 0
#define CIA402_ABORT_FAULT 1
#define CIA402_ABORT_DISABLE_VOLTAGE 2
#define CIA402_ABORT_QUICK_STOP 3

typedef struct {
    uint8_t state;             /* cia402_state_t */
    uint16_t controlword;      /* last written (edges of bits 4 and 7) */
    int8_t op_mode;            /* 0x6060 as last written (or taken from the axis at init) */
    int32_t target_position;   /* 0x607A, counts */
    int32_t target_velocity;   /* 0x60FF, counts/s */
    int16_t target_torque;     /* 0x6071, per mille of the rated torque */
    int32_t set_point;         /* the last profile-position set-point taken */
    bool set_point_ack;        /* statusword bit 12 in PP */
    bool limit_active;         /* the last target was clamped by the position limits */
    uint16_t error_code;       /* 0x603F: EMCY code of the present fault, 0 without */
    bool emcy_pending;         /* an EMCY (emcy_code) is to be sent */
    uint16_t emcy_code;
} cia402_t;

/* NOT READY TO SWITCH ON, targets 0, the mode taken from the axis (position -> PP, velocity ->
 * PV, PWM -> 0 "no mode"). */
void cia402_init(cia402_t *d, const axis_t *ax);

/* A controlword from SDO or RPDO: state transitions and the PP set-point handshake (ct: to see
 * whether the Dynamixel bus watchdog holds the axis stopped when a quick stop ends). */
void cia402_controlword(cia402_t *d, axis_t *ax, const ct_t *ct, uint16_t cw);

/* 0x6060 write: 0 if taken, else the SDO abort code (CO_SDO_ABORT_RANGE for a mode not in
 * 0x6502). */
uint32_t cia402_set_mode(cia402_t *d, axis_t *ax, ct_t *ct, int8_t mode);

/* 0x607A / 0x60FF writes: stored; CSP / PV follow them at once while enabled. */
void cia402_set_target_position(cia402_t *d, axis_t *ax, int32_t counts);
void cia402_set_target_velocity(cia402_t *d, axis_t *ax, int32_t cps);
/* 0x6071 write: stored; CST follows it at once while enabled (ct: its Current Limit). */
void cia402_set_target_torque(cia402_t *d, axis_t *ax, const ct_t *ct, int16_t permille);
/* 0x6077: Present Current in per mille of the Current Limit (0 with a limit of 0). */
int16_t cia402_torque_actual(const ct_t *ct);

/* An EMCY with this error code is to be sent (the last one set before co_tick/co_rx sends). */
void cia402_emcy(cia402_t *d, uint16_t code);

/* A heartbeat event: EMCY 0x8130 and the reaction of option (0x6007, CIA402_ABORT_*). */
void cia402_heartbeat_event(cia402_t *d, axis_t *ax, const ct_t *ct, int16_t option);

/* After the axis tick: fault detection, the end of a fault reaction, and the Dynamixel face's
 * torque changes. */
void cia402_tick(cia402_t *d, axis_t *ax, const ct_t *ct);

uint16_t cia402_statusword(const cia402_t *d, const axis_t *ax);
int8_t cia402_mode_display(const cia402_t *d, const axis_t *ax);
/* 0x1001 from the Hardware Error Status: bit 0 generic, 1 current, 2 voltage, 3 temperature,
 * 7 manufacturer (encoder). */
uint8_t cia402_error_register(const axis_t *ax);

/* The axis settings the control table gives (ct_axis_config), adjusted for the mode: cyclic
 * synchronous position has no profile and no trajectory bound (the host interpolates). */
void cia402_axis_config(const cia402_t *d, const ct_t *ct, axis_config_t *cfg);

#endif
