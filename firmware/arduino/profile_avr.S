/* profile_avr.S -- profile.h's profile_advance for the AVR: the progression's next term,
 *   x += dx, dx += ddx (counts + Q32 fraction: 64-bit adds, the counts wrapping modulo 2^32),
 *   v += dv (Q8),
 * as profile_advance_c (profile.c).  avr-gcc's code for the C form holds both 64-bit values in
 * call-saved registers (14 pushed and popped, ~220 cycles); here dx stays in the clobbered ones
 * for both adds, and ldd/std between adc's leave the carry.  tests/test_avr_tier.py runs it on
 * random states against profile_advance_c in the avr tier.
 *
 * avr-gcc's ABI: p in r25:r24; r18..r27, r30, r31, r0 clobbered.
 */
#include "profile_avr.h"

    .text
    .global profile_advance
    .type profile_advance, @function
profile_advance:
    movw r30, r24
    PROFILE_X_PLUS_DX          ; x += dx, dx in r25:r18
    ldd r26, Z + (PR_DDX + PR_Q32_FRAC)    ; dx += ddx
    add r18, r26
    ldd r26, Z + (PR_DDX + PR_Q32_FRAC) + 1
    adc r19, r26
    ldd r26, Z + (PR_DDX + PR_Q32_FRAC) + 2
    adc r20, r26
    ldd r26, Z + (PR_DDX + PR_Q32_FRAC) + 3
    adc r21, r26
    ldd r26, Z + PR_DDX
    adc r22, r26
    ldd r26, Z + PR_DDX + 1
    adc r23, r26
    ldd r26, Z + PR_DDX + 2
    adc r24, r26
    ldd r26, Z + PR_DDX + 3
    adc r25, r26
    std Z + (PR_DX + PR_Q32_FRAC), r18
    std Z + (PR_DX + PR_Q32_FRAC) + 1, r19
    std Z + (PR_DX + PR_Q32_FRAC) + 2, r20
    std Z + (PR_DX + PR_Q32_FRAC) + 3, r21
    std Z + PR_DX, r22
    std Z + PR_DX + 1, r23
    std Z + PR_DX + 2, r24
    std Z + PR_DX + 3, r25
    ldd r18, Z + PR_DV_Q8       ; v += dv
    ldd r19, Z + PR_DV_Q8 + 1
    ldd r20, Z + PR_DV_Q8 + 2
    ldd r21, Z + PR_DV_Q8 + 3
    ACC add, PR_VEL_Q8, r18
    ACC adc, PR_VEL_Q8 + 1, r19
    ACC adc, PR_VEL_Q8 + 2, r20
    ACC adc, PR_VEL_Q8 + 3, r21
    ret
    .size profile_advance, . - profile_advance
