/* profile_avr.h -- the progression's sums (x += dx, v += dv) as macros for profile_avr.S and
 * axis_tick_avr.S (the offsets: axis_avr_layout.h). */
#ifndef PROFILE_AVR_H
#define PROFILE_AVR_H

#include "axis_avr_layout.h" /* the offsets in profile_t (PR_...) */

#ifdef __ASSEMBLER__

/* the field at Z + dst += r (op: add for the first byte, then adc: ldd/std leave the carry) */
.macro ACC op, dst, r
    ldd r26, Z + \dst
    \op r26, \r
    std Z + \dst, r26
.endm

/* the 4-byte field at Z + dst += the one at Z + src, which stays in a..d (op1: add for a sum's
 * low bytes, adc to go on with a carry: ldd and std leave it) */
.macro FIELD_PLUS op1, dst, src, a, b, c, d
    ldd \a, Z + \src
    ldd \b, Z + \src + 1
    ldd \c, Z + \src + 2
    ldd \d, Z + \src + 3
    ACC \op1, \dst, \a
    ACC adc, \dst + 1, \b
    ACC adc, \dst + 2, \c
    ACC adc, \dst + 3, \d
.endm

/* x += dx, Z the profile; dx stays in r21:r18 (fraction) and r25:r22 (counts); r26 clobbered */
.macro PROFILE_X_PLUS_DX
    FIELD_PLUS add, PR_POS_FRAC, PR_DX + PR_Q32_FRAC, r18, r19, r20, r21
    FIELD_PLUS adc, PR_POS_COUNTS, PR_DX, r22, r23, r24, r25
.endm

#endif
#endif
