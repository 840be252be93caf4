/* PID: the three terms, derivative on measurement and its filter, clamps, anti-windup, bumpless
 * reset and gain changes; the fixed-point products.
 *
 * Tolerances: a coefficient is quantised to 2^-15 relative (pid.h) and every product is rounded
 * down to the Q16 LSB, so a sum of n products is within n LSB (plus 2^-15 of its size) of the
 * real-number result; QTOL(n, size) is that bound. */
#include "harness.h"
#include "pid.h"

#define BIG 4000.0f
#define LSB (1.0 / PID_ONE)
#define QTOL(n, size) ((n) * LSB + (size) / 32768.0)

static double out(int32_t u)
{
    return (double)u / PID_ONE;
}

TEST(pid_coefficient_quantisation_and_exact_product)
{
    /* m in [2^14, 2^15): 2^-15 relative at most; powers of two are exact */
    pid_coef_t c = pid_coef(3.0f);
    CHECK_EQ_INT(c.m, 24576);
    CHECK_EQ_INT(c.s, 13);
    c = pid_coef(0.1f);
    CHECK(c.m >= 16384 && c.s == 18);
    CHECK_NEAR((double)c.m / (1 << 18), 0.1, 0.1 / 32768.0);
    /* floor(m*x / 2^s) exactly, both signs, across the 16-bit split of x */
    CHECK_EQ_INT(pid_mul(100000, &c), (int32_t)((int64_t)c.m * 100000 >> 18));
    CHECK_EQ_INT(pid_mul(-100000, &c), (int32_t)((int64_t)c.m * -100000 >> 18));
    CHECK_EQ_INT(pid_mul(-1, &c), -1);
    /* every shift the coefficients take, x across its range: the 64-bit product's floor */
    uint32_t rnd = 12345u;
    for (int k = 0; k < 20000; k++) {
        rnd = rnd * 1103515245u + 12345u;
        float value = ldexpf(1.0f + (float)(rnd >> 16) / 65536.0f, (int)(rnd % 70u) - 40);
        pid_coef_t r = pid_coef(value);
        rnd = rnd * 1103515245u + 12345u;
        int32_t x = (int32_t)rnd >> (rnd % 31u);
        int64_t p = (int64_t)r.m * x;
        int64_t want = r.s >= 0 ? p >> r.s : p * ((int64_t)1 << -r.s);
        want = want > PID_TERM_MAX ? PID_TERM_MAX : want < -PID_TERM_MAX ? -PID_TERM_MAX : want;
        CHECK_EQ_INT(pid_mul(x, &r), (int32_t)want);
    }
    /* large coefficients scale up; the product saturates at the term limit */
    c = pid_coef(70000.0f);
    CHECK(c.s < 0);
    CHECK_EQ_INT(pid_mul(1000, &c), 70000000);
    CHECK_EQ_INT(pid_mul(-1000, &c), -70000000);
    CHECK_EQ_INT(pid_mul(1 << 20, &c), PID_TERM_MAX);
    CHECK_EQ_INT(pid_mul(-(1 << 20), &c), -PID_TERM_MAX);
    pid_coef_t one = pid_coef(1.0f), zero = pid_coef(0.0f), neg = pid_coef(-1.0f);
    CHECK_EQ_INT(pid_mul(INT32_MAX, &one), PID_TERM_MAX);
    /* zero, negative and NaN values give no action */
    CHECK_EQ_INT(pid_mul(12345, &zero), 0);
    CHECK_EQ_INT(pid_mul(12345, &neg), 0);
}

TEST(pid_proportional_term)
{
    pid_ctrl_t p;
    pid_init(&p, 2.0f, 0.0f, 0.0f, -BIG, BIG);
    CHECK_NEAR(out(pid_update(&p, 10, 4, 0.001f)), 12.0, 0.0);
    CHECK_NEAR(out(pid_update(&p, -1, 4, 0.001f)), -10.0, 0.0);
}

TEST(pid_integral_term_backward_euler)
{
    /* e = 256 (one count in Q8) */
    pid_ctrl_t p;
    pid_init(&p, 0.0f, 5.0f / 256.0f, 0.0f, -BIG, BIG);
    double u = 0.0;
    for (int k = 1; k <= 100; k++) {
        u = out(pid_update(&p, 256, 0, 0.01f));
        if (k == 1)
            CHECK_NEAR(u, 0.05, QTOL(1, 0.05)); /* I[1] = Ki*dt*e[1] */
    }
    CHECK_NEAR(u, 5.0, QTOL(100, 5.0)); /* Ki * integral of e = 5 * 1 s */
}

TEST(pid_derivative_on_measurement_is_filtered)
{
    /* y ramps at 100/s: D -> -Kd*dy/dt = -10; with Tf = dt the first step gives half of that */
    pid_ctrl_t p;
    pid_init(&p, 0.0f, 0.0f, 0.1f / 256.0f, -BIG, BIG);
    pid_set_filter(&p, 0.001f);
    int32_t y = 0;
    double u = 0.0;
    pid_update(&p, 0, y, 0.001f);
    for (int k = 1; k <= 50; k++) {
        y += 26; /* 0.1 in Q8, near enough: 0.1015625 */
        u = out(pid_update(&p, 0, y, 0.001f));
        if (k == 1)
            CHECK_NEAR(u, -5.078125, QTOL(2, 5.0));
        if (k == 2)
            CHECK_NEAR(u, -7.6171875, QTOL(4, 7.6)); /* a = Tf/(Tf + dt) = 0.5 */
    }
    CHECK_NEAR(u, -10.15625, 1e-3);
}

TEST(pid_setpoint_step_gives_no_derivative_kick)
{
    pid_ctrl_t p;
    pid_init(&p, 0.0f, 0.0f, 1.0f, -BIG, BIG);
    pid_update(&p, 0, 3, 0.001f);
    CHECK_EQ_INT(pid_update(&p, 1000, 3, 0.001f), 0);
    CHECK_EQ_INT(pid_update(&p, -1000, 3, 0.001f), 0);
}

TEST(pid_first_update_has_no_previous_measurement)
{
    /* "unset" is a flag: a first measurement far from 0 is not a rate */
    pid_ctrl_t p;
    pid_init(&p, 0.0f, 0.0f, 1.0f, -BIG, BIG);
    CHECK(!p.has_prev);
    CHECK_EQ_INT(pid_update(&p, 0, 123456, 0.001f), 0);
    CHECK(p.has_prev);
}

TEST(pid_output_clamp)
{
    pid_ctrl_t p;
    pid_init(&p, 10.0f, 0.0f, 0.0f, -885.0f, 885.0f);
    CHECK_NEAR(out(pid_update(&p, 1000, 0, 0.001f)), 885.0, 0.0);
    CHECK_NEAR(out(pid_update(&p, -1000, 0, 0.001f)), -885.0, 0.0);
    CHECK_NEAR(out(pid_update(&p, 10, 0, 0.001f)), 100.0, QTOL(1, 100.0));
    /* far beyond the term range: still the clamp, with the sign of the error */
    CHECK_NEAR(out(pid_update(&p, 1 << 30, 0, 0.001f)), 885.0, 0.0);
    CHECK_NEAR(out(pid_update(&p, -(1 << 30), 0, 0.001f)), -885.0, 0.0);
}

/* A saturating drive on an integrating plant, y' = u: setpoint 100 from 0 with |u| <= 10 takes
 * ~10 s at the limit.  Returns the overshoot of y past 100.  naive = integrate regardless.
 * The PID sees y in Q8 (gains per 1/256 unit), as the axis feeds it. */
static double windup_overshoot(bool naive)
{
    const float kp = 1.0f, ki = 0.2f, dt = 0.01f, lim = 10.0f;
    pid_ctrl_t p;
    pid_init(&p, kp / 256.0f, ki / 256.0f, 0.0f, -lim, lim);
    pid_set_limits(&p, -lim, lim, -BIG, BIG); /* only conditional integration stops windup here */
    double y = 0.0, integ = 0.0, peak = 0.0;
    for (int k = 0; k < 6000; k++) {
        double u;
        if (naive) {
            double e = 100.0 - y;
            integ += ki * dt * e;
            u = kp * e + integ;
            u = u > lim ? lim : (u < -lim ? -lim : u);
        } else {
            u = out(pid_update(&p, 100 * 256, (int32_t)(y * 256.0), dt));
        }
        y += u * dt;
        peak = y > peak ? y : peak;
    }
    CHECK_NEAR(y, 100.0, 0.5); /* both settle */
    return peak - 100.0;
}

TEST(pid_conditional_integration_bounds_overshoot_after_saturation)
{
    double with = windup_overshoot(false), without = windup_overshoot(true);
    CHECK(without > 50.0); /* the naive integrator winds up over the ~10 s at the limit (60) */
    CHECK(with < 5.0); /* 1.2 */
    CHECK(with < 0.1 * without);
}

TEST(pid_integrator_clamp)
{
    /* output not saturated, so only the integrator clamp stops I */
    pid_ctrl_t p;
    pid_init(&p, 1.0f, 100.0f, 0.0f, -885.0f, 885.0f);
    pid_set_limits(&p, -885.0f, 885.0f, -50.0f, 50.0f);
    double u = 0.0;
    for (int k = 0; k < 1000; k++)
        u = out(pid_update(&p, 1, 0, 0.01f));
    CHECK_NEAR(out(p.integ), 50.0, 0.0);
    CHECK_NEAR(u, 51.0, 0.0);
    for (int k = 0; k < 1000; k++)
        u = out(pid_update(&p, -1, 0, 0.01f));
    CHECK_NEAR(out(p.integ), -50.0, 0.0);
    CHECK_NEAR(u, -51.0, 0.0);
}

TEST(pid_lowering_limits_clamps_integrator_at_once)
{
    pid_ctrl_t p;
    pid_init(&p, 0.0f, 100.0f, 0.0f, -885.0f, 885.0f);
    for (int k = 0; k < 100; k++)
        pid_update(&p, 1, 0, 0.01f);
    CHECK_NEAR(out(p.integ), 100.0, QTOL(100, 100.0));
    pid_set_limits(&p, -30.0f, 30.0f, -30.0f, 30.0f);
    CHECK_NEAR(out(p.integ), 30.0, 0.0);
    CHECK_NEAR(out(pid_update(&p, 0, 0, 0.01f)), 30.0, 0.0);
}

TEST(pid_bumpless_reset)
{
    pid_ctrl_t p;
    pid_init(&p, 2.0f, 10.0f, 0.5f, -885.0f, 885.0f);
    for (int k = 0; k < 50; k++)
        pid_update(&p, 100, k, 0.001f);
    /* take over at y = 5 from an output of 37.5, setpoint at the measurement: no bump */
    pid_reset(&p, 5, (int32_t)(37.5 * PID_ONE));
    CHECK_NEAR(out(pid_update(&p, 5, 5, 0.001f)), 37.5, 0.0);
    /* a setpoint step after that acts through P and I only (y did not move: no D) */
    CHECK_NEAR(out(pid_update(&p, 13, 5, 0.001f)), 37.5 + 2.0 * 8.0 + 10.0 * 0.001 * 8.0,
               QTOL(1, 0.08));
}

TEST(pid_without_integral_action_keeps_no_offset)
{
    /* A PD loop cannot carry a take-over output: a preload it never unwinds would hold the axis
     * off its setpoint for good. */
    pid_ctrl_t p;
    pid_init(&p, 2.0f, 0.0f, 0.0f, -885.0f, 885.0f);
    pid_reset(&p, 5, 200 * PID_ONE);
    CHECK_EQ_INT(pid_update(&p, 5, 5, 0.001f), 0);
    /* switching integral action off drops what the integrator held */
    pid_set_gains(&p, 2.0f, 10.0f, 0.0f);
    for (int k = 0; k < 100; k++)
        pid_update(&p, 10, 5, 0.001f);
    pid_set_gains(&p, 2.0f, 0.0f, 0.0f);
    CHECK_EQ_INT(pid_update(&p, 5, 5, 0.001f), 0);
}

TEST(pid_reset_output_is_clamped)
{
    pid_ctrl_t p;
    pid_init(&p, 1.0f, 1.0f, 0.0f, -100.0f, 100.0f);
    pid_reset(&p, 0, 500 * PID_ONE);
    CHECK_NEAR(out(pid_update(&p, 0, 0, 0.001f)), 100.0, 0.0);
}

TEST(pid_gain_change_without_bump)
{
    pid_ctrl_t p;
    pid_init(&p, 1.0f, 10.0f, 0.0f, -885.0f, 885.0f);
    double u = 0.0;
    for (int k = 0; k < 200; k++)
        u = out(pid_update(&p, 2, 0, 0.01f)); /* e = 2: I = 10 * 2 * 2 s = 40, u = 42 */
    CHECK_NEAR(u, 42.0, QTOL(200, 42.0));
    /* Ki x5 and Kp x3 mid-run: the output moves by one new integration step only */
    pid_set_gains(&p, 3.0f, 50.0f, 0.0f);
    double u2 = out(pid_update(&p, 2, 0, 0.01f));
    CHECK_NEAR(u2 - u, 50.0 * 0.01 * 2.0, QTOL(3, 1.0));
    /* an error change after that acts with the new Kp */
    double u3 = out(pid_update(&p, 3, 0, 0.01f));
    CHECK_NEAR(u3 - u2, 3.0 * 1.0 + 50.0 * 0.01 * 3.0, QTOL(3, 4.5));
}

TEST(pid_dt_change_recomputes_coefficients)
{
    pid_ctrl_t p;
    pid_init(&p, 0.0f, 1.0f, 0.0f, -BIG, BIG);
    pid_update(&p, 256, 0, 0.001f);
    CHECK_NEAR(out(p.integ), 0.256, QTOL(1, 0.256));
    pid_update(&p, 256, 0, 0.004f);
    CHECK_NEAR(out(p.integ), 1.28, QTOL(2, 1.28));
    /* back and forth (an overrunning board): each period's own coefficients, none stale */
    pid_update(&p, 256, 0, 0.001f);
    CHECK_NEAR(out(p.integ), 1.536, QTOL(3, 1.536));
    pid_update(&p, 256, 0, 0.004f);
    CHECK_NEAR(out(p.integ), 2.56, QTOL(4, 2.56));
    pid_set_gains(&p, 0.0f, 2.0f, 0.0f); /* a gain change reaches the period in use next */
    pid_update(&p, 256, 0, 0.001f);
    CHECK_NEAR(out(p.integ), 2.56 + 0.512, QTOL(5, 3.1));
}

/* An I-only loop whose one step, Ki*dt*e, is beyond the clamp: pid_update holds the integrator
 * (and the output, at 0) for as long as e stays; pid_update_to_clamp takes the output to the
 * clamp and the integrator with it, and leaves it there while e keeps its sign. */
TEST(pid_update_to_clamp_reaches_the_clamp_where_one_step_would_pass_it)
{
    pid_ctrl_t held, to_clamp;
    pid_init(&held, 0.0f, 1000.0f, 0.0f, -100.0f, 100.0f);
    to_clamp = held;
    for (int k = 0; k < 5; k++) {
        CHECK_NEAR(out(pid_update(&held, 500, 0, 0.001f)), 0.0, 0.0); /* 500 per step */
        CHECK_NEAR(out(pid_update_to_clamp(&to_clamp, 500, 0, 0.001f)), 100.0, 0.0);
    }
    CHECK_NEAR(out(to_clamp.integ), 100.0, 0.0);
    /* the error reverses: the integrator steps down from the clamp, no wound-up excess */
    CHECK_NEAR(out(pid_update_to_clamp(&to_clamp, -20, 0, 0.001f)), 80.0, QTOL(1, 20.0));
    /* a step inside the range is pid_update's */
    pid_ctrl_t a, b;
    pid_init(&a, 0.5f, 50.0f, 0.0f, -100.0f, 100.0f);
    b = a;
    for (int k = 0; k < 20; k++)
        CHECK_EQ_INT(pid_update_to_clamp(&a, 30, k, 0.001f), pid_update(&b, 30, k, 0.001f));
    /* with Kp the integrator takes what the P term leaves to the clamp */
    pid_init(&a, 0.05f, 1000.0f, 0.0f, -100.0f, 100.0f);
    CHECK_NEAR(out(pid_update_to_clamp(&a, 500, 0, 0.001f)), 100.0, 0.0);
    CHECK_NEAR(out(a.integ), 75.0, QTOL(1, 25.0));
}

TEST(pid_clamp_q16_moves_both_clamps_and_the_integrator_into_them)
{
    pid_ctrl_t p;
    pid_init(&p, 0.0f, 100.0f, 0.0f, -885.0f, 885.0f);
    for (int k = 0; k < 100; k++)
        pid_update(&p, 1, 0, 0.01f);
    CHECK_NEAR(out(p.integ), 100.0, QTOL(100, 100.0));
    pid_clamp_q16(&p, -40 * PID_ONE, 60 * PID_ONE); /* a clamp shifted off zero */
    CHECK_NEAR(out(p.integ), 60.0, 0.0);
    CHECK_NEAR(out(pid_update(&p, 1, 0, 0.01f)), 60.0, 0.0);
    CHECK_NEAR(out(pid_update_to_clamp(&p, -1000, 0, 0.01f)), -40.0, 0.0);
    CHECK_EQ_INT(p.i_min, -40 * PID_ONE);
    CHECK_EQ_INT(p.i_max, 60 * PID_ONE);
}
