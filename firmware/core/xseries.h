/* xseries.h -- the control table of a compatibility profile (compat.h): a Dynamixel X-series
 * model's layout and units over hilbridge's axis.  docs/compat.md has the table of what each
 * profile serves.
 *
 * The table keeps the X series' units on the wire and in its image; the axis keeps its own
 * (counts at the motor shaft, counts/s, counts/s^2, mA).  The conversions run when values are
 * read or written, never in the control tick:
 *   position   4096 per output revolution:  P = s * round(c * 4096 / R) + Homing Offset + T
 *              (c counts, R counts per output revolution, s = -1 with Drive Mode bit 0 (reverse),
 *              T whole turns the multi-turn reset took away: CLEAR, reboot)
 *   velocity   0.229 rev/min of the output:   v = s * round(v_cps * 60 / (R * 0.229))
 *   profile    acceleration 214.577 rev/min^2, velocity 0.229 rev/min; with Drive Mode bit 2
 *              (time-based) Profile Velocity is the move's time t3 and Profile Acceleration its
 *              acceleration time t1 <= t3/2, both ms: v = d / (t3 - t1), a = v / t1 for the
 *              distance d of each new goal
 *   current    the model's unit (XM430 2.69 mA, XL330 1 mA); XL430 has none: Present Load (126)
 *              is s * Present PWM * 1000 / 885, 0.1 %
 *   PWM        885 = 100 %, as hilbridge's, with the sign s;  voltage 0.1 V as hilbridge's
 * Homing Offset is not reversed with Drive Mode (as on the X series).  The gain items keep
 * hilbridge's scaling and factory values (docs/protocol.md): they are the loops of this drive,
 * not of an X-series motor.
 *
 * Indirect Address n (RAM, 2 bytes, 64 .. table end - 1, factory value its own Indirect Data's
 * address) makes Indirect Data n the byte at that address: reads and writes of Indirect Data go
 * to the targets, a run of consecutive targets as one access with that item's rules (so a
 * 4-byte item needs 4 consecutive entries, else Data Length Error).
 */
#ifndef XSERIES_H
#define XSERIES_H

#include <stdbool.h>
#include <stdint.h>

#include "axis.h"
#include "compat.h"
#include "control_table.h"

/* X-series item addresses hilbridge's own table has not (control_table.def has the rest). */
#define XS_ADDR_MODEL_INFORMATION 2u
#define XS_ADDR_DRIVE_MODE 10u
#define XS_ADDR_SECONDARY_ID 12u
#define XS_ADDR_PROTOCOL_TYPE 13u
#define XS_ADDR_HOMING_OFFSET 20u
#define XS_ADDR_MAX_VOLTAGE_LIMIT 32u
#define XS_ADDR_MIN_VOLTAGE_LIMIT 34u
#define XS_ADDR_PWM_SLOPE 62u
#define XS_ADDR_FEEDFORWARD_2ND_GAIN 88u
#define XS_ADDR_FEEDFORWARD_1ST_GAIN 90u
#define XS_ADDR_INDIRECT_ADDRESS_1 168u
#define XS_ADDR_INDIRECT_DATA_1 224u
#define XS_ADDR_INDIRECT_ADDRESS_29 578u
#define XS_ADDR_INDIRECT_DATA_29 634u

/* Drive Mode (10) bits, as on the X series. */
#define XS_DRIVE_REVERSE 0x01u
#define XS_DRIVE_TIME_BASED 0x04u
#define XS_DRIVE_TORQUE_ON_BY_GOAL 0x08u
#define XS_DRIVE_BITS (XS_DRIVE_REVERSE | XS_DRIVE_TIME_BASED | XS_DRIVE_TORQUE_ON_BY_GOAL)

/* Secondary ID (12) values from this on switch it off. */
#define XS_SECONDARY_ID_OFF 253u

/* CLEAR (0x10) parameters: P1 0x01 (multi-turn) then the fixed 0x44 0x58 0x4C 0x22. */
#define XS_CLEAR_LEN 5u

/* t presents an X-series profile (false in a build without profiles). */
static inline bool xs_active(const ct_t *t)
{
#ifndef FW_NO_PROFILES
    return t->profile != COMPAT_NATIVE;
#else
    (void)t;
    return false;
#endif
}

#ifndef FW_NO_PROFILES

/* Make t present config's profile: its conversions and its items at their factory values over
 * the native factory image (ct_factory_defaults_as). */
void xs_select(ct_t *t, const compat_config_t *config);

/* One past the profile's last address: 662 with Indirect Data 29..56 (X430), 244 (XL330). */
uint16_t xs_table_end(uint8_t profile);
/* The profile's item starting at addr (hilbridge's own, adjusted to the model, or the X
 * series'); false if none starts there.  Indirect Data is no item (xs_indirect_target). */
bool xs_item_at(uint8_t profile, uint16_t addr, ct_item_t *it);
/* The rules of the profile's items beyond their ranges (Operating Modes the model has, Drive Mode
 * bits): CT_OK or CT_ERR_DATA_RANGE. */
ct_err_t xs_check_value(uint8_t profile, uint16_t addr, int32_t v);

/* The byte at addr of t's table beyond the image (Indirect Address, Indirect Data; 0 elsewhere). */
uint8_t xs_read_byte(const ct_t *t, uint16_t addr);
/* Store a byte of an Indirect Address item (addr beyond the image). */
void xs_store_byte(ct_t *t, uint16_t addr, uint8_t b);
/* Is addr an Indirect Data byte?  Then *target is the address it stands for. */
bool xs_indirect_target(const ct_t *t, uint16_t addr, uint16_t *target);
/* Does [addr, addr+len) touch Indirect Data, or Indirect Address items? */
bool xs_touches_indirect_data(const ct_t *t, uint16_t addr, uint16_t len);
bool xs_touches_indirect_address(const ct_t *t, uint16_t addr, uint16_t len);

/* The present items fw.c has just stored in the axis' units, converted in place. */
void xs_present(ct_t *t);
/* The board's supply board_dV (0.1 V) as the presented model sees it: hilbridge's factory span
 * (its Min/Max Voltage Limit defaults, 6..55 V: what its bridges take) mapped linearly onto the
 * model's (the e-manual's defaults: an XM430-W350's 9.5..16 V, an XL330's 3.5..7 V), so a board
 * on a supply it takes presents one its model takes (24 V: an XM430's 11.9 V) and a sag or surge
 * beyond the board's span is one beyond the model's.  Present Input Voltage (144) shows it, and
 * the supervision checks it against the axis' Min/Max Voltage Limit (32, 34). */
uint16_t xs_supply_dV(const ct_t *t, uint16_t board_dV);
/* The goal items fw.c has just stored from the axis (counts, counts/s, PWM, mA), converted in
 * place. */
void xs_goals(ct_t *t);
/* The goal item at addr (GOAL_POSITION, _VELOCITY, _PWM, _CURRENT) as the axis takes it. */
int32_t xs_goal_in(const ct_t *t, uint16_t addr);
/* The settings in the axis' units (ct_axis_config calls it for a profile's table). */
void xs_axis_config(const ct_t *t, axis_config_t *cfg);
/* Drive Mode bit 2: the profile of a new goal (position modes: goal in counts, from the axis'
 * trajectory point; velocity mode: goal in counts/s, from rest) into t's state and ax's
 * settings. */
void xs_time_profile(ct_t *t, axis_t *ax, int32_t goal);
/* Drive Mode bit 3: a goal written with torque off switches torque on. */
bool xs_torque_by_goal(const ct_t *t);
/* Multi-turn reset: the whole turns of Present Position less Homing Offset are taken away, so
 * it reads within 0..4095 + Homing Offset (CLEAR; a reboot, where the count survives). */
void xs_clear_turns(ct_t *t, int32_t count);

#endif
#endif
