/* pid_step_avr.S -- pid.h's pid_step for the AVR: pid_step_c's steps (pid.c), in its order.
 *
 *   D[k] = sat(a*D[k-1] - Kd/(Tf + dt)*(y[k] - y[k-1]))      (D[k] = 0 without a y[k-1])
 *   u*   = Kp*e + I[k-1] + D[k] + Ki*dt*e
 *   I[k] = I[k-1] + Ki*dt*e, clamped to [i_min, i_max], unless u* is beyond an output limit in
 *          the direction of e (then u* = Kp*e + I[k-1] + D[k]);  u[k] = clamp(u*, out_min, out_max)
 *
 * Why assembly: avr-gcc keeps the terms in call-saved registers across the four pid_mul calls
 * and spills the rest to the stack (~560 cycles a call besides the products).  Here the terms
 * wait in the state itself (y[k-1] and D are written before they are final, u[k] holds the
 * products until it is formed), the state
 * pointer stays in Y (every field within ldd's 63 bytes: pid.c checks the offsets), and a
 * compare or add with a field takes its bytes one by one through r0 (ldd leaves the flags).
 * tests/test_avr_tier.py runs it on random states against pid_step_c in the avr tier.
 *
 * avr-gcc's ABI: p in r25:r24, c in r23:r22, y in r21:r18 (e is in p->prev_err), result in
 * r25:r22.
 */
#include "avr_fields.h"

#define P_OUT_MIN 16 /* offsets in pid_ctrl_t (pid.c's pid_step_avr_layout) */
#define P_OUT_MAX 20
#define P_I_MIN 24
#define P_I_MAX 28
#define P_INTEG 32
#define P_DERIV 36
#define P_PREV_MEAS 40
#define P_PREV_ERR 44
#define P_HAS_PREV 48
#define P_OUT 49
#define P_C_KP 53
#define C_POLE 0 /* pid_coef_t c[3], 3 bytes each */
#define C_DG 3
#define C_IG 6

    .text
    .global pid_step
    .type pid_step, @function
pid_step:
    push r12
    push r13
    push r28
    push r29
    movw r28, r24              ; Y = p
    movw r12, r22              ; c
    ldd r24, Y + P_HAS_PREV
    tst r24
    brne 1f
    ST32 Y, P_DERIV, r1, r1, r1, r1 ; no y[k-1]: no rate to differentiate
    ldi r24, 1
    std Y + P_HAS_PREV, r24
    ST32 Y, P_PREV_MEAS, r18, r19, r20, r21
    rjmp 3f

1:  movw r22, r18              ; dy = y - y[k-1]; y[k-1] = y
    movw r24, r20
    SUB32 r22, r23, r24, r25, Y, P_PREV_MEAS
    ST32 Y, P_PREV_MEAS, r18, r19, r20, r21
    movw r20, r12
    subi r20, lo8(-C_DG)
    sbci r21, hi8(-C_DG)
    call pid_mul
    ST32 Y, P_OUT, r22, r23, r24, r25 ; dg = Kd/(Tf + dt)*dy, for now
    LD32 r22, r23, r24, r25, Y, P_DERIV
    movw r20, r12              ; + C_POLE
    call pid_mul
    SUB32 r22, r23, r24, r25, Y, P_OUT ; a*D[k-1] - dg (each within +-2^28)
    cpi r22, 1                 ; > 2^28?
    cpc r23, r1
    cpc r24, r1
    ldi r26, 0x10
    cpc r25, r26
    brlt 21f
    ldi r22, 0
    ldi r23, 0
    ldi r24, 0
    ldi r25, 0x10
    rjmp 2f
21: cp r22, r1                 ; < -2^28?
    cpc r23, r1
    cpc r24, r1
    ldi r26, 0xF0
    cpc r25, r26
    brge 2f
    ldi r22, 0
    ldi r23, 0
    ldi r24, 0
    ldi r25, 0xF0
2:  ST32 Y, P_DERIV, r22, r23, r24, r25

3:  LD32 r22, r23, r24, r25, Y, P_PREV_ERR
    movw r20, r12
    subi r20, lo8(-C_IG)
    sbci r21, hi8(-C_IG)
    call pid_mul
    ST32 Y, P_OUT, r22, r23, r24, r25 ; di = Ki*dt*e, for now
    LD32 r22, r23, r24, r25, Y, P_PREV_ERR
    movw r20, r28
    subi r20, lo8(-P_C_KP)
    sbci r21, hi8(-P_C_KP)
    call pid_mul               ; Kp*e
    ADD32 r22, r23, r24, r25, Y, P_INTEG ; u_hold = Kp*e + I[k-1] + D[k] in r25:r22
    ADD32 r22, r23, r24, r25, Y, P_DERIV
    LD32 r26, r27, r30, r31, Y, P_OUT
    add r26, r22               ; u* = u_hold + di in r31:r30:r27:r26
    adc r27, r23
    adc r30, r24
    adc r31, r25
    ldd r18, Y + P_PREV_ERR + 3 ; e's sign
    RCP32 r26, r27, r30, r31, Y, P_OUT_MAX
    brge 4f                    ; u* <= out_max
    sbrc r18, 7
    rjmp 4f
    ldd r19, Y + P_PREV_ERR    ; e > 0?
    ldd r20, Y + P_PREV_ERR + 1
    ldd r21, Y + P_PREV_ERR + 2
    or r19, r20
    or r19, r21
    or r19, r18
    breq 4f
    rjmp .Lwindup
4:  CP32 r26, r27, r30, r31, Y, P_OUT_MIN
    brge 5f                    ; u* >= out_min
    sbrc r18, 7
    rjmp .Lwindup              ; and e < 0
5:  movw r18, r26              ; I[k] = I[k-1] + (u* - u_hold)
    movw r20, r30
    sub r18, r22
    sbc r19, r23
    sbc r20, r24
    sbc r21, r25
    ADD32 r18, r19, r20, r21, Y, P_INTEG
    CP32 r18, r19, r20, r21, Y, P_I_MIN
    brlt 6f
    RCP32 r18, r19, r20, r21, Y, P_I_MAX
    brge 8f                    ; inside the clamp: u* stands
    LD32 r18, r19, r20, r21, Y, P_I_MAX
    rjmp 7f
6:  LD32 r18, r19, r20, r21, Y, P_I_MIN
7:  movw r26, r22              ; u* = Kp*e + I[k] + D[k] = u_hold - I[k-1] + I[k]
    movw r30, r24
    SUB32 r26, r27, r30, r31, Y, P_INTEG
    add r26, r18
    adc r27, r19
    adc r30, r20
    adc r31, r21
8:  ST32 Y, P_INTEG, r18, r19, r20, r21
    rjmp .Lclamp
.Lwindup:
    movw r26, r22              ; u* = u_hold, I[k] = I[k-1]
    movw r30, r24
.Lclamp:                       ; u[k] = u* < out_min ? out_min : u* > out_max ? out_max : u*
    CP32 r26, r27, r30, r31, Y, P_OUT_MIN
    brge 9f
    LD32 r26, r27, r30, r31, Y, P_OUT_MIN
    rjmp 10f
9:  RCP32 r26, r27, r30, r31, Y, P_OUT_MAX
    brge 10f
    LD32 r26, r27, r30, r31, Y, P_OUT_MAX
10: ST32 Y, P_OUT, r26, r27, r30, r31
    movw r22, r26
    movw r24, r30
    pop r29
    pop r28
    pop r13
    pop r12
    ret
    .size pid_step, . - pid_step
