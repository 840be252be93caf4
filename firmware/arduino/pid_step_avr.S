/* pid_step_avr.S -- pid.h's pid_step for the AVR: pid_step_c's steps (pid.c), in its order.
 *
 *   D[k] = sat(a*D[k-1] - Kd/(Tf + dt)*(y[k] - y[k-1]))      (D[k] = 0 without a y[k-1])
 *   u*   = Kp*e + I[k-1] + D[k] + Ki*dt*e
 *   I[k] = I[k-1] + Ki*dt*e, clamped to [i_min, i_max], unless u* is beyond an output limit in
 *          the direction of e (then u* = Kp*e + I[k-1] + D[k]);  u[k] = clamp(u*, out_min, out_max)
 *
 * Why assembly: avr-gcc keeps the terms in call-saved registers across the four pid_mul calls
 * and spills the rest to the stack (~560 cycles a call besides the products).  Here e and the
 * term waiting for the next product stay in call-saved registers, the state and coefficient
 * pointers in two more, the state is reached through Z after each product (every field within
 * ldd's 63 bytes: pid.c checks the offsets), and a compare or add with a field takes its bytes
 * one by one through r0 (ldd leaves the flags).  tests/test_avr_tier.py runs it on random
 * states against pid_step_c in the avr tier.
 *
 * Two entries:
 *   pid_step, avr-gcc's ABI: p in r25:r24, c in r23:r22, y in r21:r18 (e is in p->prev_err),
 *     result in r25:r22; it saves the registers the step uses;
 *   hb_pid_step, for assembly callers that have saved them (axis_tick_avr.S): p in r17:r16, c in
 *     r15:r14, y in r21:r18, e in r5:r2 (and in p->prev_err); result in r25:r22; r10..r13 and the
 *     call-clobbered registers are clobbered, r2..r5 and r14..r17 kept.
 */
#include "avr_fields.h"
#include "pid_mul_avr.h"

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
    PUSHN r2, r3, r4, r5, r10, r11, r12, r13, r14, r15, r16, r17
    movw r16, r24
    movw r14, r22
    movw r30, r24
    LD32 r2, r3, r4, r5, Z, P_PREV_ERR
    rcall hb_pid_step
    POPN r17, r16, r15, r14, r13, r12, r11, r10, r5, r4, r3, r2
    ret
    .size pid_step, . - pid_step

    .global hb_pid_step
    .type hb_pid_step, @function
hb_pid_step:
    movw r30, r16
    ldd r24, Z + P_HAS_PREV
    tst r24
    brne 1f
    ST32 Z, P_DERIV, r1, r1, r1, r1 ; no y[k-1]: no rate to differentiate
    ldi r24, 1
    std Z + P_HAS_PREV, r24
    ST32 Z, P_PREV_MEAS, r18, r19, r20, r21
    rjmp 3f

1:  movw r22, r18              ; dy = y - y[k-1]; y[k-1] = y
    movw r24, r20
    SUB32 r22, r23, r24, r25, Z, P_PREV_MEAS
    ST32 Z, P_PREV_MEAS, r18, r19, r20, r21
    movw r20, r14
    subi r20, lo8(-C_DG)
    sbci r21, hi8(-C_DG)
    PID_MUL
    movw r10, r22              ; dg = Kd/(Tf + dt)*dy
    movw r12, r24
    movw r30, r16
    LD32 r22, r23, r24, r25, Z, P_DERIV
    movw r20, r14              ; + C_POLE
    PID_MUL
    sub r22, r10               ; a*D[k-1] - dg (each within +-2^28), saturated
    sbc r23, r11
    sbc r24, r12
    sbc r25, r13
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
2:  movw r30, r16
    ST32 Z, P_DERIV, r22, r23, r24, r25

3:  movw r22, r2               ; di = Ki*dt*e, in r13:r10
    movw r24, r4
    movw r20, r14
    subi r20, lo8(-C_IG)
    sbci r21, hi8(-C_IG)
    PID_MUL
    movw r10, r22
    movw r12, r24
    movw r22, r2               ; Kp*e
    movw r24, r4
    movw r20, r16
    subi r20, lo8(-P_C_KP)
    sbci r21, hi8(-P_C_KP)
    PID_MUL
    movw r30, r16
    ADD32 r22, r23, r24, r25, Z, P_INTEG ; u_hold = Kp*e + I[k-1] + D[k] in r25:r22
    ADD32 r22, r23, r24, r25, Z, P_DERIV
    movw r18, r22              ; u* = u_hold + di in r21:r18
    movw r20, r24
    add r18, r10
    adc r19, r11
    adc r20, r12
    adc r21, r13
    tst r5                     ; windup: u* > out_max with e > 0, or u* < out_min with e < 0
    brmi 4f
    mov r0, r2
    or r0, r3
    or r0, r4
    or r0, r5
    breq 5f                    ; e = 0
    RCP32 r18, r19, r20, r21, Z, P_OUT_MAX
    brge 5f                    ; u* <= out_max
    rjmp .Lwindup
4:  CP32 r18, r19, r20, r21, Z, P_OUT_MIN
    brlt .Lwindup
5:  ADD32 r10, r11, r12, r13, Z, P_INTEG ; I[k] = I[k-1] + di
    CP32 r10, r11, r12, r13, Z, P_I_MIN
    brlt 6f
    RCP32 r10, r11, r12, r13, Z, P_I_MAX
    brge 8f                    ; inside the clamp: u* stands
    LD32 r10, r11, r12, r13, Z, P_I_MAX
    rjmp 7f
6:  LD32 r10, r11, r12, r13, Z, P_I_MIN
7:  movw r18, r22              ; u* = Kp*e + I[k] + D[k] = u_hold - I[k-1] + I[k]
    movw r20, r24
    SUB32 r18, r19, r20, r21, Z, P_INTEG
    add r18, r10
    adc r19, r11
    adc r20, r12
    adc r21, r13
8:  ST32 Z, P_INTEG, r10, r11, r12, r13
    rjmp .Lclamp
.Lwindup:
    movw r18, r22              ; u* = u_hold, I[k] = I[k-1]
    movw r20, r24
.Lclamp:                       ; u[k] = u* < out_min ? out_min : u* > out_max ? out_max : u*
    CP32 r18, r19, r20, r21, Z, P_OUT_MIN
    brge 9f
    LD32 r18, r19, r20, r21, Z, P_OUT_MIN
    rjmp 10f
9:  RCP32 r18, r19, r20, r21, Z, P_OUT_MAX
    brge 10f
    LD32 r18, r19, r20, r21, Z, P_OUT_MAX
10: ST32 Z, P_OUT, r18, r19, r20, r21
    movw r22, r18
    movw r24, r20
    ret
    .size hb_pid_step, . - hb_pid_step
