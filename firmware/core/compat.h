/* compat.h -- compatibility profiles: the board presents a Dynamixel X-series model to clients
 * that key on the model (dynamixel_easy_sdk, LeRobot, ROS 2 hardware interfaces).  This header
 * holds what needs no control table: the models (compat.def), the fixed-point scale the unit
 * conversions use, an axis' conversion state, and the board configuration that says which model
 * each axis presents.  The X-series table itself (items, units, indirect addressing) is
 * xseries.h; docs/compat.md says what each profile has and leaves out.
 *
 * Profile 0 (COMPAT_NATIVE) is hilbridge's own table (Model Number 18498, encoder counts) and
 * the default.  A build without room for the profiles (FW_NO_PROFILES: the Uno) serves only it.
 *
 * Which profile an axis presents, and its counts per output revolution (encoder counts x4 at the
 * motor shaft times the gear ratio: position 4096 per output revolution is that many counts), is
 * the board's configuration, not a control-table item: a record per axis at COMPAT_CONFIG_ADDR
 * of the EEPROM, written when the board is set up (the emulator writes it from --model), read at
 * power-on.  A blank or invalid record is the native profile.
 */
#ifndef COMPAT_H
#define COMPAT_H

#include <stdbool.h>
#include <stdint.h>

enum {
    COMPAT_NATIVE = 0,
#define COMPAT_MODEL(key, ...) COMPAT_##key,
#include "compat.def"
    COMPAT_COUNT
};

/* The board configuration record of axis k: at COMPAT_CONFIG_ADDR + k * COMPAT_CONFIG_STRIDE,
 *   0..1  magic 'H' 'X'
 *   2     profile (COMPAT_*)
 *   3..6  counts per output revolution, IEEE 754 single, little endian
 *   7     checksum: 0xFF - (sum of bytes 0..6 mod 256)
 * The first KB's last 64 bytes: eight axes, past the control-table slots (fw.c checks the layout). */
#define COMPAT_CONFIG_ADDR 960u
#define COMPAT_CONFIG_STRIDE 8u
#define COMPAT_CONFIG_SIZE 8u

typedef struct {
    uint8_t profile;
    float counts_per_rev; /* per output revolution */
} compat_config_t;

/* The record's bytes (pure: the emulator's harnesses encode with it too). */
static inline void compat_config_encode(const compat_config_t *c, uint8_t out[COMPAT_CONFIG_SIZE])
{
    union {
        float f;
        uint32_t u;
    } r = {.f = c->counts_per_rev};
    out[0] = 'H';
    out[1] = 'X';
    out[2] = c->profile;
    for (uint8_t i = 0; i < 4u; i++)
        out[3 + i] = (uint8_t)(r.u >> (8u * i));
    uint8_t sum = 0;
    for (uint8_t i = 0; i < 7u; i++)
        sum = (uint8_t)(sum + out[i]);
    out[7] = (uint8_t)(0xFFu - sum);
}

/* A record that is intact, of a known profile and a positive, finite count: true and *c. */
bool compat_config_decode(const uint8_t in[COMPAT_CONFIG_SIZE], compat_config_t *c);

/* A factor f = m * 2^(e - 32) (m in [2^31, 2^32), or m = 0 for f = 0): 32 significant bits, so a
 * conversion of any int32 is exact to its last unit.  Made once (floats, at boot or when the
 * configuration changes); applied in integers (a 32 x 32 -> 64-bit product and shifts). */
typedef struct {
    uint32_t m;
    int8_t e;
} compat_scale_t;

compat_scale_t compat_scale_of(float f);
/* round(x * f), half away from zero, saturated to +-(2^31 - 1). */
int32_t compat_scale(compat_scale_t s, int32_t x);
/* compat_scale, but a non-zero x never becomes 0 (a Profile Velocity of 1 stays a profile). */
int32_t compat_scale_nonzero(compat_scale_t s, int32_t x);

/* An axis' conversions between the profile's units and the axis' (counts, counts/s,
 * counts/s^2, mA), and the state its table keeps beyond the image. */
#define COMPAT_UNITS_PER_REV 4096
#define COMPAT_INDIRECT_MAX 56u

typedef struct {
    compat_scale_t pos_out, pos_in; /* counts -> position units (4096/rev), and back */
    compat_scale_t vel_out, vel_in; /* counts/s -> 0.229 rev/min, and back */
    compat_scale_t acc_in;          /* 214.577 rev/min^2 -> counts/s^2 */
    compat_scale_t cur_out, cur_in; /* mA -> the model's current unit, and back */
    float counts_per_rev; /* R: counts per output revolution */
    int32_t turn_offset; /* position units, whole turns: multi-turn reset (CLEAR, reboot) */
    /* a time-based profile's velocity and acceleration for the last goal (Drive Mode bit 2) */
    uint32_t time_vel_cps, time_acc_cps2;
    uint16_t indirect[COMPAT_INDIRECT_MAX]; /* Indirect Address 1..n (RAM) */
    /* the supply as the model sees it (xseries.h xs_supply_dV): board 0.1 V above its span's
     * floor, scaled, over the model's */
    compat_scale_t supply;
    uint16_t board_supply_min_dV, model_supply_min_dV;
} compat_axis_t;

/* The scales of an axis presenting profile with counts_per_rev counts per output revolution. */
void compat_axis_scales(compat_axis_t *c, uint8_t profile, float counts_per_rev);

#endif
