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
#include "avr_fields.h"
#include "profile_avr.h"

    .text
    .global profile_advance
    .type profile_advance, @function
profile_advance:
    movw r30, r24
    PROFILE_X_PLUS_DX          ; x += dx, dx in r25:r18
    OP32 add, adc, r18, r19, r20, r21, Z, PR_DDX + PR_Q32_FRAC ; dx += ddx
    OP32 adc, adc, r22, r23, r24, r25, Z, PR_DDX
    ST32 Z, PR_DX + PR_Q32_FRAC, r18, r19, r20, r21
    ST32 Z, PR_DX, r22, r23, r24, r25
    FIELD_PLUS add, PR_VEL_Q8, PR_DV_Q8, r18, r19, r20, r21 ; v += dv
    ret
    .size profile_advance, . - profile_advance
