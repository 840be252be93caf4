/* pid_mul_avr.S -- pid.h's pid_mul for the AVR: floor(m*x / 2^s) saturated to +-PID_TERM_MAX,
 * exact for any m < 2^15 and s in [PID_COEF_S_MIN, PID_COEF_S_MAX]: so pid.c's pid_mul_c on the
 * coefficients pid_coef makes (pid_mul_c takes m >= 2^14 where s < 16).
 *
 * Why assembly: avr-gcc builds the product from __umulhisi3-style library calls and shifts it a
 * bit per loop pass of all 32 bits, with ten registers saved around it (219 cycles a call on
 * average in the 3-axis tick, ~18 calls a tick; this 47, benchmarks/bench_avr.py).  Here the
 * product is the hardware MUL's partial products, and only call-clobbered registers are used
 * (callers keep values in the call-saved ones across calls).
 *
 * Why these paths: at the defaults (1 kHz tick) s is 7, 15 or 16 and x fits in 16 or 24 bits,
 * so those take straight code, without shifts by a count:
 *  - m = 2^14 at s = 7 or 15 (the factory Kp 128; the D filter's a = 0.5 when Tf = dt): no
 *    multiply, x*2^7 or x/2, saturated where that can pass 2^28;
 *  - any other m at s = 7 or 15 is 2m*x / 2^(s+1) (2m < 2^16): a whole number of bytes, as s = 16;
 *  - x in [-2^16, 2^16) at s = 7 (4 partial products), in [-2^24, 2^24) at s = 15 and 16 (6):
 *    the result's bytes only, no saturation test (|result| <= 2^24).
 * Any other s or x: the product (4 or 8 partial products) then whole bytes by the bits of s,
 * then bits: right by r = s mod 8 up to 4, else left by 8 - r and a byte down.  A 32-bit x's
 * product (|P| < 2^47) is saturated if it passes 40 bits after the bytes, then if
 * floor(result / 2^28) is not -1 or 0 (2^28 itself saturates to itself); a 16-bit x's
 * (|P| < 2^30) cannot pass 2^28 from s = 2 on.  s < 2 (coefficients of 2^12 and more, off the
 * defaults' range): s = 0 and 1 as for a 32-bit x; s < 0 as x*2^-s (saturated if that
 * overflows, m >= 1) at s = 0.
 * tests/test_avr_tier.py runs it on random inputs and the edges, every path, in the avr tier
 * against the 64-bit product.
 *
 * The product of the unsigned bytes of x and m is corrected for a negative x (two's complement:
 * x = x_u - 2^n for x < 0, so m*x = m*x_u - m*2^n), the AVR's signed multiplies taking only
 * r16..r23.  In the straight paths the byte above the product is x's sign byte, already in
 * place (0 or 0xFF): the correction's borrow makes it the product's.
 *
 * avr-gcc's ABI: x in r25:r22, c in r21:r20, result in r25:r22; r18..r27, r30, r31 and r0 may be
 * clobbered, r1 is zero on return.
 */
#include "pid_mul_avr.h"

    .text
    .global pid_mul
    .type pid_mul, @function
pid_mul:
    PID_MUL_INLINE
    ret
    .size pid_mul, . - pid_mul
