/* pid.h -- PID controller for the position and velocity loops of an axis, in fixed point.
 *
 *   C(s) = Kp + Ki/s + Kd*s/(1 + Tf*s)       (seed 004, "PID general formula" G1 = Kp + Ki/s + Kd*s,
 *                                             with the derivative filtered)
 *
 *   u = Kp*e + I + D,  e = r - y,  clamped to [out_min, out_max]
 *   - derivative on the measurement y, not on e: a setpoint step gives no derivative kick;
 *   - first-order derivative filter with time constant tf_s (PID_DEFAULT_TF_S = 1 ms: at a 1 kHz
 *     tick this averages the one-count steps of the encoder over about two ticks, and the filter
 *     pole, 1000 rad/s, stays three times above the Kp/Kd zero of the default position gains,
 *     0.5/0.0015 = 333 rad/s, so the phase lead is kept);
 *   - anti-windup: the integrator is not advanced while the output is saturated in the direction
 *     of the error (conditional integration), and it is clamped to [i_min, i_max];
 *   - I holds Ki*integral(e) (not integral(e)), so a change of Ki does not move the output, and a
 *     change of Kp moves I by (Kp_old - Kp_new)*e so the output is continuous (bumpless change);
 *   - pid_reset() preloads I so the output continues from a given value (bumpless transfer);
 *   - dt is passed in to every update; coefficients depending on dt are recomputed only when it
 *     changes.
 * The discretisation is backward Euler for both I and D (see pid.c).
 *
 * Number formats (an 8-bit AVR has no FPU: a float operation costs 50..150 cycles there, an
 * int16 x int16 -> int32 multiply about 20):
 *   - setpoint and measurement: int32 in the caller's input unit (axis.c: Q8 counts or Q8
 *     counts/s), |value| <= 2^30 so that e and y[k] - y[k-1] stay inside int32;
 *   - output, I, D and the limits: Q16 of the output unit (PID_ONE = one PWM unit);
 *   - each coefficient c (Kp, Ki*dt, Kd/(Tf + dt) in Q16 output per input unit, a = Tf/(Tf + dt)
 *     plain) is m * 2^-s with an int16 mantissa m in [2^14, 2^15) where the range allows, i.e.
 *     a relative quantisation of at most 2^-15 (pid_coef_t); the product c*x is exact,
 *     floor(m*x / 2^s), then saturated to +-PID_TERM_MAX;
 *   - every term (Kp*e, Ki*dt*e, D and its two parts) saturates at +-PID_TERM_MAX = 4096 output
 *     units, 4.6 times the whole PWM range: u differs from the unsaturated sum only when a term
 *     alone is more than 4.6 times past the output limit, where u is at its limit anyway unless
 *     another term of the same size cancels it.
 * The floats of the gains and the filter are used only to compute the coefficients (off the
 * control tick).  host/tuning/predict.py mirrors this arithmetic bit for bit.
 */
#ifndef PID_H
#define PID_H

#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "compiler.h"

#define PID_DEFAULT_TF_S 0.001f
#define PID_Q 16
#define PID_ONE ((int32_t)1 << PID_Q)
#define PID_TERM_MAX ((int32_t)1 << 28)
/* shift range of a coefficient: s < 0 scales up (2^12 covers Kd/(Tf + dt) of a Q8 input) */
#define PID_COEF_S_MIN (-12)
#define PID_COEF_S_MAX 46

typedef struct {
    int16_t m; /* mantissa, >= 0 */
    int8_t s;  /* value = m * 2^-s */
} pid_coef_t;

/* Coefficients that depend on the tick period, kept for the last two periods seen: a board
 * whose tick overruns passes 2*dt once and dt again after, and a recomputation costs thousands
 * of AVR cycles per axis (enough to make the next tick overrun too); with two slots ticks that
 * alternate between two periods compute neither again. */
typedef struct {
    float dt_s; /* 0: empty */
    pid_coef_t c[3];
} pid_dt_coefs_t;

/* Two slots (an ATmega328P build, short of RAM, may set 1: 13 bytes per loop) */
#ifndef PID_DT_SLOTS
#define PID_DT_SLOTS 2
#endif

/* slot[0] is the last tick period's: the usual tick finds its coefficients at a fixed offset
 * (an index would cost a multiply and a pointer adjustment on the AVR, per loop and tick) */
typedef struct {
    pid_dt_coefs_t slot[PID_DT_SLOTS];
} pid_dt_cache_t;

/* The slot for dt_s: the present one, slot[0], else the next one, slot[1], which becomes the
 * present one (the slots rotate by one).  If its dt_s is not dt_s (pid_same_dt), no slot held
 * it: the caller computes its coefficients and sets its dt_s (with two slots the period used
 * least recently is the one replaced). */
pid_dt_coefs_t *pid_dt_select(pid_dt_cache_t *k, float dt_s);

/* Is a the same period as b, bit for bit?  The coefficients are a function of dt's bits; an
 * integer compare of them is a few cycles, a float compare a library call (~50 AVR cycles). */
static inline bool pid_same_dt(float a, float b)
{
    uint32_t ua, ub;
    memcpy(&ua, &a, sizeof ua);
    memcpy(&ub, &b, sizeof ub);
    return ua == ub;
}

typedef struct {
    float kp, ki, kd; /* output per input unit, per input unit*s, output*s per input unit */
    float tf_s;       /* derivative filter time constant, s */
    int32_t out_min, out_max; /* Q16 */
    int32_t i_min, i_max;     /* integrator clamp, Q16 */
    /* state */
    int32_t integ;     /* I[k], Q16 */
    int32_t deriv;     /* D[k], Q16 */
    int32_t prev_meas; /* y[k-1]; meaningful only if has_prev */
    int32_t prev_err;  /* e[k-1], for bumpless Kp changes */
    bool has_prev;
    int32_t out; /* u[k], Q16 */
    pid_coef_t c_kp; /* Kp */
    /* dt-dependent coefficients: c[PID_C_POLE] a = Tf/(Tf + dt), c[PID_C_DG] Kd/(Tf + dt),
     * c[PID_C_IG] Ki*dt */
    pid_dt_cache_t dtc;
} pid_ctrl_t;

enum { PID_C_POLE, PID_C_DG, PID_C_IG };

/* Gains (per input unit) and output clamp (output units; the integrator clamp starts equal to
 * it), filter PID_DEFAULT_TF_S; state cleared, no previous measurement. */
void pid_init(pid_ctrl_t *p, float kp, float ki, float kd, float out_min, float out_max);
/* Change the gains while running without a bump in the output. */
void pid_set_gains(pid_ctrl_t *p, float kp, float ki, float kd);
/* Change the output clamp and the integrator clamp (output units) while running; I is brought
 * into the new clamp. */
void pid_set_limits(pid_ctrl_t *p, float out_min, float out_max, float i_min, float i_max);
/* The output clamp and the integrator clamp at once, Q16 (out_min <= out_max): integer work
 * only, for a clamp that follows a signal on every tick (axis.c: the current loop's, shifted by
 * the feed-forward added to its output; the cascade's current clamp, |Goal Current|). */
void pid_clamp_q16(pid_ctrl_t *p, int32_t out_min, int32_t out_max);
/* Change the derivative filter time constant (s). */
void pid_set_filter(pid_ctrl_t *p, float tf_s);
/* Bumpless transfer: y[k-1] := measurement, D := 0, I := output (Q16, clamped).  The caller takes
 * over with the setpoint at the measurement, so the first output is `output` (e = 0 gives no P
 * term); a setpoint change after that acts through P and I as usual. */
void pid_reset(pid_ctrl_t *p, int32_t measurement, int32_t output);
/* Subtract shift from the stored measurement, after the caller moved its origin by shift. */
void pid_shift(pid_ctrl_t *p, int32_t shift);
/* One control step; returns u[k] in [out_min, out_max], Q16. */
int32_t pid_update(pid_ctrl_t *p, int32_t setpoint, int32_t measurement, float dt_s);
/* pid_update for a loop whose integral term carries it (little or no Kp, axis.c's current
 * loop): where conditional integration holds the integrator because this step, Ki*dt*e, would
 * carry the output past its clamp, the integrator goes as far as the clamp instead.  pid_update
 * would hold the output where it is, short of the clamp, for as long as e stays: with Kp = 0 an
 * error whose one step is beyond the range (a goal current beyond what the PWM limit can drive)
 * would never move the output at all. */
int32_t pid_update_to_clamp(pid_ctrl_t *p, int32_t setpoint, int32_t measurement, float dt_s);
/* A coefficient from its value in output LSB per input LSB (>= 0; m saturates at 2^15 - 1
 * with s = PID_COEF_S_MIN). */
pid_coef_t pid_coef(float value);

/* floor(c*x) = floor(m*x / 2^s), exact, saturated to +-PID_TERM_MAX (also velocity.c's product).
 * pid_mul_c is the C form: one 16 x 16 -> 32 multiply for a 16-bit x, two for a wider one (no
 * 64-bit arithmetic, which avr-gcc does in ~350-cycle library loops), and shifts of a variable
 * count by bytes, then bits; 150..280 AVR cycles, call included.  pid_mul is pid_mul_c unless
 * the port defines FW_PORT_PID_MUL and brings its own: the AVR's is
 * firmware/arduino/pid_mul_avr.S (the same results for every coefficient pid_coef makes, 47
 * cycles a call on average in the 3-axis tick, a power of two as a shift). */
int32_t pid_mul(int32_t x, const pid_coef_t *c);
int32_t pid_mul_c(int32_t x, const pid_coef_t *c);
/* pid_update once the coefficients c of the period are chosen and e[k] = setpoint - measurement
 * is in p->prev_err (three arguments: all in registers the callee may clobber, so pid_update
 * saves none).  pid_step_c is the C form; pid_step is it unless the port defines
 * FW_PORT_PID_STEP: the AVR's is firmware/arduino/pid_step_avr.S (avr-gcc's code for it spills
 * the terms to the stack: ~560 cycles besides the products, against ~300). */
int32_t pid_step(pid_ctrl_t *p, const pid_coef_t *c, int32_t measurement);
int32_t pid_step_c(pid_ctrl_t *p, const pid_coef_t *c, int32_t measurement);

/* v*2^-n rounded down, n < 32: shifts by a constant 8 are register moves on an 8-bit CPU, a
 * variable shift is a loop of one bit per pass. */
FW_INLINE int32_t pid_asr(int32_t v, uint8_t n)
{
    while (n >= 8u) {
        v >>= 8;
        n = (uint8_t)(n - 8u);
    }
    return v >> n;
}

#endif
