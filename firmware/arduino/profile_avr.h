/* profile_avr.h -- the progression's x += dx as a macro for profile_avr.S and axis_tick_avr.S
 * (the offsets: axis_avr_layout.h). */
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

/* x += dx, Z the profile; dx stays in r21:r18 (fraction) and r25:r22 (counts); r26 clobbered */
.macro PROFILE_X_PLUS_DX
    ldd r18, Z + PR_DX + PR_Q32_FRAC
    ldd r19, Z + PR_DX + PR_Q32_FRAC + 1
    ldd r20, Z + PR_DX + PR_Q32_FRAC + 2
    ldd r21, Z + PR_DX + PR_Q32_FRAC + 3
    ldd r22, Z + PR_DX
    ldd r23, Z + PR_DX + 1
    ldd r24, Z + PR_DX + 2
    ldd r25, Z + PR_DX + 3
    ACC add, PR_POS_FRAC, r18
    ACC adc, PR_POS_FRAC + 1, r19
    ACC adc, PR_POS_FRAC + 2, r20
    ACC adc, PR_POS_FRAC + 3, r21
    ACC adc, PR_POS_COUNTS, r22
    ACC adc, PR_POS_COUNTS + 1, r23
    ACC adc, PR_POS_COUNTS + 2, r24
    ACC adc, PR_POS_COUNTS + 3, r25
.endm

#endif
#endif
