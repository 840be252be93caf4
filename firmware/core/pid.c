#include "pid.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "numeric.h"

/* Output units (float) to Q16, inside the term range. */
static int32_t pid_q16(float x)
{
    float q = x * (float)PID_ONE;
    if (!(q > -(float)PID_TERM_MAX)) /* also NaN */
        return -PID_TERM_MAX;
    if (q > (float)PID_TERM_MAX)
        return PID_TERM_MAX;
    return (int32_t)lroundf(q);
}

static int32_t pid_sat(int32_t x)
{
    return clamp_i32(x, -PID_TERM_MAX, PID_TERM_MAX);
}

/* v*2^n, n < 32, by bytes as pid_asr */
static uint32_t pid_lsl(uint32_t v, uint8_t n)
{
    while (n >= 8u) {
        v <<= 8;
        n = (uint8_t)(n - 8u);
    }
    return v << n;
}

pid_coef_t pid_coef(float value)
{
    pid_coef_t c = {0, 16}; /* s = 16: the product is 0 without a saturation check */
    if (!(value > 0.0f))       /* 0, negative or NaN: no action */
        return c;
    /* value = mant * 2^(exp - 150) (IEEE single); m = value*2^s rounded, s = 141 - exp puts m in
     * [2^14, 2^15].  Integer work only: frexpf/ldexpf/lroundf cost ~500 AVR cycles. */
    uint32_t bits;
    memcpy(&bits, &value, sizeof bits);
    int16_t exp = (int16_t)((bits >> 23) & 0xFFu);
    if (exp == 0) /* subnormal: below 2^-126, rounds to m = 0 at any s */
        return c;
    uint32_t mant = (bits & 0x7FFFFFu) | 0x800000u;
    int16_t s = (int16_t)(141 - exp);
    s = s < PID_COEF_S_MIN ? PID_COEF_S_MIN : (s > PID_COEF_S_MAX ? PID_COEF_S_MAX : s);
    for (;;) {
        int16_t k = (int16_t)(exp - 150 + s); /* m = mant * 2^k rounded half up */
        uint32_t m = k >= 0 ? 0xFFFFFFFFu /* >= 2^23 */
                     : k < -31 ? 0u
                               : (uint32_t)pid_asr((int32_t)(mant + pid_lsl(1u, (uint8_t)(-k - 1))),
                                                   (uint8_t)-k);
        if (m <= 32767u || s == PID_COEF_S_MIN) {
            c.m = m > 32767u ? INT16_MAX : (int16_t)m;
            break;
        }
        s--; /* rounded up to 2^15 */
    }
    c.s = (int8_t)s;
    return c;
}

/* v*2^-n rounded down, n < 16, by bytes as pid_asr */
static int16_t pid_asr16(int16_t v, uint8_t n)
{
    if (n >= 8u) {
        v >>= 8;
        n = (uint8_t)(n - 8u);
    }
    return (int16_t)(v >> n);
}

/* floor(m*x / 2^16), |x| < 2^31, 0 <= m < 2^15: m*x = m*x_hi*2^16 + m*x_lo, where the low
 * product only contributes its carry above bit 16 (|result| < 2^30 + 2^15). */
static int32_t pid_mul_q16(int32_t x, int16_t m)
{
    uint32_t lo = (uint32_t)(uint16_t)m * (uint16_t)x;
    int16_t x_hi = (int16_t)((uint32_t)x >> 16); /* so avr-gcc sees 16-bit operands */
    return (int32_t)m * x_hi + (int32_t)(lo >> 16);
}

int32_t pid_mul_c(int32_t x, const pid_coef_t *c)
{
    if (x == (int16_t)x && c->s >= 2) /* |m*x| < 2^30, |c*x| < 2^28: one multiply, exact */
        return pid_asr((int32_t)c->m * (int16_t)x, (uint8_t)c->s);
    if (c->s >= 16) /* floor(floor(m*x / 2^16) / 2^(s - 16)) */
        return pid_sat(pid_asr(pid_mul_q16(x, c->m), (uint8_t)(c->s - 16)));
    /* s < 16 means m >= 2^14 (pid_coef), so |x| >= 2^(14 + s) is |c*x| >= 2^28: saturated.
     * Below that, x*2^(16 - s) fits in 30 bits and floor(m*x / 2^s) = floor(m*x*2^(16 - s) / 2^16).
     * floor(x / 2^(14 + s)) from x's upper half where s >= 2: a 16-bit shift is half the work. */
    int32_t top = c->s >= 2 ? pid_asr16((int16_t)((uint32_t)x >> 16), (uint8_t)(c->s - 2))
                            : pid_asr(x, (uint8_t)(14 + c->s));
    if (top > 0)
        return PID_TERM_MAX;
    if (top < -1)
        return -PID_TERM_MAX;
    return pid_sat(pid_mul_q16((int32_t)pid_lsl((uint32_t)x, (uint8_t)(16 - c->s)), c->m));
}

#ifndef FW_PORT_PID_MUL /* the port's own (pid.h) */
int32_t pid_mul(int32_t x, const pid_coef_t *c)
{
    return pid_mul_c(x, c);
}
#endif

/* Coefficients of the discrete terms for tick period dt (backward Euler, s -> (1 - z^-1)/dt):
 *   Kd*s/(1 + Tf*s)  ->  D[k] = a*D[k-1] - Kd/(Tf + dt) * (y[k] - y[k-1]),  a = Tf/(Tf + dt)
 *   Ki/s             ->  I[k] = I[k-1] + Ki*dt*e[k]                                          */
FW_COLD static void pid_coefficients(pid_ctrl_t *p, pid_dt_coefs_t *d, float dt_s)
{
    d->dt_s = dt_s;
    float inv = 1.0f / (p->tf_s + dt_s);
    d->c[PID_C_POLE] = pid_coef(p->tf_s * inv);
    d->c[PID_C_DG] = pid_coef(p->kd * inv * (float)PID_ONE);
    d->c[PID_C_IG] = pid_coef(p->ki * dt_s * (float)PID_ONE);
}

/* Gains or filter changed: the present period's coefficients anew, the other slot dropped. */
static void pid_recompute(pid_ctrl_t *p)
{
    pid_dt_coefs_t *d = &p->dtc.slot[0];
    for (uint8_t i = 1; i < PID_DT_SLOTS; i++)
        p->dtc.slot[i].dt_s = 0.0f;
    if (d->dt_s > 0.0f)
        pid_coefficients(p, d, d->dt_s);
}

/* slot[0] <- slot[1] <- ... <- slot[n - 1] <- slot[0] */
FW_COLD static void pid_dt_rotate(pid_dt_cache_t *k)
{
    pid_dt_coefs_t first = k->slot[0];
    memmove(&k->slot[0], &k->slot[1], (PID_DT_SLOTS - 1u) * sizeof k->slot[0]);
    k->slot[PID_DT_SLOTS - 1u] = first;
}

pid_dt_coefs_t *pid_dt_select(pid_dt_cache_t *k, float dt_s)
{
    if (PID_DT_SLOTS > 1u && !pid_same_dt(k->slot[0].dt_s, dt_s))
        pid_dt_rotate(k);
    return &k->slot[0];
}

void pid_init(pid_ctrl_t *p, float kp, float ki, float kd, float out_min, float out_max)
{
    *p = (pid_ctrl_t){0}; /* no previous measurement, coefficients not computed */
    p->kp = kp;
    p->ki = ki;
    p->kd = kd;
    p->c_kp = pid_coef(kp * (float)PID_ONE);
    p->tf_s = PID_DEFAULT_TF_S;
    p->out_min = p->i_min = pid_q16(out_min);
    p->out_max = p->i_max = pid_q16(out_max);
}

void pid_set_gains(pid_ctrl_t *p, float kp, float ki, float kd)
{
    if (kp == p->kp && ki == p->ki && kd == p->kd)
        return; /* a write of another setting reconfigures the axis: nothing to recompute */
    /* u = Kp*e + I + D is kept continuous: Kp_old*e + I_old = Kp_new*e + I_new, with the
     * products as pid_update forms them */
    pid_coef_t c_kp = pid_coef(kp * (float)PID_ONE);
    if (ki == 0.0f)
        p->integ = 0; /* without integral action nothing may hold an offset (or a bump) */
    else if (p->has_prev)
        p->integ = clamp_i32(p->integ + pid_mul(p->prev_err, &p->c_kp) -
                                 pid_mul(p->prev_err, &c_kp),
                             p->i_min, p->i_max);
    p->kp = kp;
    p->ki = ki;
    p->kd = kd;
    p->c_kp = c_kp;
    pid_recompute(p);
}

void pid_set_limits(pid_ctrl_t *p, float out_min, float out_max, float i_min, float i_max)
{
    p->out_min = pid_q16(out_min);
    p->out_max = pid_q16(out_max);
    p->i_min = pid_q16(i_min);
    p->i_max = pid_q16(i_max);
    p->integ = clamp_i32(p->integ, p->i_min, p->i_max);
}

void pid_clamp_q16(pid_ctrl_t *p, int32_t out_min, int32_t out_max)
{
    p->out_min = p->i_min = out_min;
    p->out_max = p->i_max = out_max;
    p->integ = clamp_i32(p->integ, out_min, out_max);
}

void pid_set_filter(pid_ctrl_t *p, float tf_s)
{
    p->tf_s = tf_s;
    pid_recompute(p);
}

void pid_reset(pid_ctrl_t *p, int32_t measurement, int32_t output)
{
    p->prev_meas = measurement;
    p->prev_err = 0;
    p->has_prev = true;
    p->deriv = 0;
    p->out = clamp_i32(output, p->out_min, p->out_max);
    /* The integrator carries the output over; a P/PD loop has no state to carry it, and a
     * preload it could never unwind would become a permanent offset. */
    p->integ = p->ki != 0.0f ? clamp_i32(p->out, p->i_min, p->i_max) : 0;
}

void pid_shift(pid_ctrl_t *p, int32_t shift)
{
    p->prev_meas -= shift;
}

/* u[k] from the terms, with conditional integration:
 *   I[k] = I[k-1] + Ki*dt*e[k], unless that pushes a saturated output further out */
static int32_t pid_output(pid_ctrl_t *p, int32_t e, int32_t prop, int32_t di)
{
    int32_t u_hold = prop + p->integ + p->deriv; /* each within +-2^28: no overflow */
    int32_t u = u_hold + di;
    bool windup = (u > p->out_max && e > 0) || (u < p->out_min && e < 0);
    if (windup) {
        u = u_hold;
    } else {
        int32_t integ = p->integ + di;
        if (integ > p->i_max || integ < p->i_min) {
            integ = clamp_i32(integ, p->i_min, p->i_max);
            u = prop + integ + p->deriv;
        }
        p->integ = integ;
    }
    p->out = clamp_i32(u, p->out_min, p->out_max);
    return p->out;
}

/* The state is stored as soon as it is formed, so that little stays live across the products'
 * calls (avr-gcc keeps what does in call-saved registers, saved in the prologue, and spills the
 * rest to the stack); firmware/arduino/pid_step_avr.S does the same steps on the AVR. */
int32_t pid_step_c(pid_ctrl_t *p, const pid_coef_t *c, int32_t measurement)
{
    int32_t e = p->prev_err;
    if (p->has_prev) {
        int32_t dy = measurement - p->prev_meas;
        p->prev_meas = measurement;
        // D[k] = a*D[k-1] - Kd/(Tf + dt)*(y[k] - y[k-1])
        int32_t pole = pid_mul(p->deriv, &c[PID_C_POLE]);
        p->deriv = pid_sat(pole - pid_mul(dy, &c[PID_C_DG]));
    } else {
        p->prev_meas = measurement;
        p->has_prev = true;
        p->deriv = 0; /* no previous measurement: no rate to differentiate */
    }
    int32_t di = pid_mul(e, &c[PID_C_IG]);
    return pid_output(p, e, pid_mul(e, &p->c_kp), di);
}

#ifndef FW_PORT_PID_STEP /* the port's own (pid.h) */
int32_t pid_step(pid_ctrl_t *p, const pid_coef_t *c, int32_t measurement)
{
    return pid_step_c(p, c, measurement);
}
#endif

/* A period no slot holds: its coefficients, then the step (out of pid_update, whose usual path
 * then needs no register saved). */
FW_COLD static int32_t pid_update_new_dt(pid_ctrl_t *p, pid_dt_coefs_t *d, int32_t measurement,
                                          float dt_s)
{
    pid_coefficients(p, d, dt_s);
    return pid_step(p, d->c, measurement);
}

int32_t pid_update(pid_ctrl_t *p, int32_t setpoint, int32_t measurement, float dt_s)
{
    p->prev_err = setpoint - measurement; /* e[k], pid_step's input */
    pid_dt_coefs_t *d = pid_dt_select(&p->dtc, dt_s);
    if (!pid_same_dt(d->dt_s, dt_s))
        return pid_update_new_dt(p, d, measurement, dt_s);
    return pid_step(p, d->c, measurement);
}

int32_t pid_update_to_clamp(pid_ctrl_t *p, int32_t setpoint, int32_t measurement, float dt_s)
{
    int32_t integ = p->integ;
    int32_t u = pid_update(p, setpoint, measurement, dt_s);
    int32_t e = p->prev_err;
    int32_t lim = e > 0 ? p->out_max : p->out_min;
    if (p->integ != integ || e == 0 || u == lim)
        return u; /* integrated, or nothing to integrate, or at the clamp already */
    /* held: this period's step (slot 0 after the update) was 0 or was refused */
    if (pid_mul(e, &p->dtc.slot[0].c[PID_C_IG]) == 0)
        return u;
    int32_t pd = pid_mul(e, &p->c_kp) + p->deriv;
    p->integ = clamp_i32(lim - pd, p->i_min, p->i_max);
    p->out = clamp_i32(pd + p->integ, p->out_min, p->out_max);
    return p->out;
}
