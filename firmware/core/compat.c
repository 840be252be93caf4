/* compat.c -- the compatibility profiles' models, scales and board configuration; compat.h. */
#include "compat.h"

#ifndef FW_NO_PROFILES

/* The current unit of each profile, uA (compat.def): 0 for a model without current items. */
static uint16_t current_unit_uA(uint8_t profile)
{
    switch (profile) {
#define COMPAT_MODEL(key, name, number, firmware, current_uA, ...)                               \
    case COMPAT_##key:                                                                          \
        return (current_uA);
#include "compat.def"
    default:
        return 0;
    }
}

bool compat_config_decode(const uint8_t in[COMPAT_CONFIG_SIZE], compat_config_t *c)
{
    uint8_t sum = 0;
    for (uint8_t i = 0; i < COMPAT_CONFIG_SIZE; i++)
        sum = (uint8_t)(sum + in[i]);
    if (in[0] != 'H' || in[1] != 'X' || sum != 0xFFu || in[2] >= COMPAT_COUNT)
        return false;
    union {
        float f;
        uint32_t u;
    } r;
    r.u = 0;
    for (uint8_t i = 4; i > 0; i--)
        r.u = (r.u << 8) | in[2 + i];
    if (!(r.f > 0.0f && r.f < 3.0e38f)) /* positive and finite (NaN fails the first) */
        return false;
    c->profile = in[2];
    c->counts_per_rev = r.f;
    return true;
}

compat_scale_t compat_scale_of(float f)
{
    compat_scale_t s = {0, 0};
    if (!(f > 0.0f && f < 1.0e9f))
        return s;
    /* f = fr * 2^e with fr in [0.5, 1): m = fr * 2^32 (fr has 24 significant bits: exact) */
    int8_t e = 0;
    while (f >= 1.0f) {
        f *= 0.5f;
        e++;
    }
    while (f < 0.5f && e > -60) {
        f *= 2.0f;
        e--;
    }
    s.m = (uint32_t)(f * 4294967296.0f);
    s.e = e;
    return s;
}

#define COMPAT_INT_MAX 2147483647u

/* round(a * m * 2^(e - 32)) for a = |x|, saturated to COMPAT_INT_MAX.  The product's upper and
 * lower words are taken as they are (a 32 x 32 -> 64-bit multiply, no 64-bit shift): the result
 * is the upper word shifted, and the rounding bit the one below it. */
static uint32_t scale_abs(compat_scale_t s, uint32_t a)
{
    uint64_t p = (uint64_t)a * s.m;
    uint32_t hi = (uint32_t)(p >> 32), lo = (uint32_t)p;
    uint32_t r;
    if (s.e <= 0) { /* p / 2^(32 - e): hi >> -e, rounding on the bit below */
        uint8_t sh = (uint8_t)-s.e;
        if (sh >= 32u)
            return sh == 32u ? (hi >> 31) : 0u;
        r = sh == 0u ? hi + (lo >> 31) : (hi >> sh) + ((hi >> (sh - 1u)) & 1u);
    } else if (s.e < 32) { /* (hi:lo) >> (32 - e) */
        uint8_t sh = (uint8_t)(32 - s.e);
        if ((hi >> sh) != 0u)
            return COMPAT_INT_MAX;
        r = (hi << s.e) | (lo >> sh);
        uint32_t round = (lo >> (sh - 1u)) & 1u;
        if (r + round < r)
            return COMPAT_INT_MAX;
        r += round;
    } else {
        return a == 0u ? 0u : COMPAT_INT_MAX;
    }
    return r > COMPAT_INT_MAX ? COMPAT_INT_MAX : r;
}

int32_t compat_scale(compat_scale_t s, int32_t x)
{
    uint32_t a = x < 0 ? 0u - (uint32_t)x : (uint32_t)x;
    int32_t r = (int32_t)scale_abs(s, a);
    return x < 0 ? -r : r;
}

int32_t compat_scale_nonzero(compat_scale_t s, int32_t x)
{
    int32_t r = compat_scale(s, x);
    return (r == 0 && x != 0) ? (x < 0 ? -1 : 1) : r;
}

/* X-series units: 0.229 rev/min (velocity), 214.577 rev/min^2 (Profile Acceleration). */
#define COMPAT_RPM_PER_UNIT 0.229f
#define COMPAT_RPM2_PER_UNIT 214.577f

void compat_axis_scales(compat_axis_t *c, uint8_t profile, float counts_per_rev)
{
    float R = counts_per_rev;
    /* P = c * 4096 / R;  v = v_cps * 60 / (R * 0.229);  a_cps2 = a * R * 214.577 / 3600 */
    c->pos_out = compat_scale_of((float)COMPAT_UNITS_PER_REV / R);
    c->pos_in = compat_scale_of(R / (float)COMPAT_UNITS_PER_REV);
    c->vel_out = compat_scale_of(60.0f / (R * COMPAT_RPM_PER_UNIT));
    c->vel_in = compat_scale_of(R * COMPAT_RPM_PER_UNIT / 60.0f);
    c->acc_in = compat_scale_of(R * COMPAT_RPM2_PER_UNIT / 3600.0f);
    uint16_t uA = current_unit_uA(profile);
    c->cur_out = compat_scale_of(uA ? 1000.0f / (float)uA : 0.0f);
    c->cur_in = compat_scale_of((float)uA / 1000.0f);
    c->counts_per_rev = counts_per_rev;
}

#endif
