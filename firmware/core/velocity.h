/* velocity.h -- shaft velocity from the encoder count by a second-order tracking loop (a PLL-style
 * observer) that knows the count is quantised, so it is usable at low speed.
 *
 * Why not differencing: at a 1 kHz tick the count difference is an integer, so (count[k] -
 * count[k-1]) / dt can only take steps of 1000 counts/s; at 50 counts/s it reads 0 for 19 ticks
 * and 1000 for one.  The loop below integrates a model of the shaft (x, v) and pulls it towards the
 * encoder; between edges it coasts on v, so a slow but steady edge rate gives a steady v.
 *
 * A count c says only that the shaft lies between edge c and edge c+1, i.e. in [c, c+1) (the same
 * in both directions of travel).  The loop is pulled by the distance from x to that cell and by
 * nothing while x is inside it:
 *   d[k] = count[k] - x[k-1]
 *   e[k] = d[k] if d[k] > 0;  d[k] + 1 if d[k] < -1;  0 otherwise
 *   x[k] = x[k-1] + (v[k-1] + k1*e[k]) * dt
 *   v[k] = v[k-1] + k2*e[k] * dt
 * Pulling towards the integer itself (e = d) would kick v at every edge and let it sag in between:
 * at 50 counts/s with the bandwidth below that is 2..140 counts/s; with the cell it is 50 +- 0.2.
 *
 * Outside the cell the error dynamics are s^2 + k1*s + k2 = s^2 + 2*zeta*w*s + w^2.  With
 * VEL_EST_BANDWIDTH_RAD_S w = 2*pi*50 Hz and zeta = 1 (k1 = 2w, k2 = w^2) the continuous loop is
 * critically damped; the forward-Euler step has a double pole at z = 1 - w*dt (0.69 at 1 kHz),
 * stable for w*dt < 1.  w is a compromise: its phase lag must stay small at the velocity loop's
 * crossover (about 60 Hz with the default gains on the seed-004 motor), and the estimate locks onto
 * an edge rate above roughly w/6 counts/s (50 counts/s here; below it the mean is still right but
 * the estimate pulses at each edge).  Constant velocity is tracked without steady-state error.
 *
 * Fixed point (pid.h's products): x is kept relative to the count, r = x - count in Q16 (the
 * count of the last update, count_ref), so a multi-turn count loses no precision and x needs no
 * carrying into an integer part; the velocity state is w = v*dt, the travel of one tick, in Q18 counts, so that
 *   x[k] = x[k-1] + w[k-1] + k1*dt*e[k],   w[k] = w[k-1] + k2*dt^2*e[k]
 * takes no product while the count is inside the cell (e = 0, most ticks when locked) and two
 * otherwise; v = w/dt in Q8 counts/s (the velocity loop's input format, axis.h AXIS_PID_Q) is a
 * product taken when it is asked for (vel_est_v_q8).  e is Q16 counts (d from a count difference
 * clamped to +-VEL_EST_D_MAX_COUNTS); the three gains k1*dt, k2*dt^2 and 1/(1024*dt) are
 * pid_coef_t, within 2^-15 of their value, recomputed when dt changes (and w rescaled to the new
 * period).  Each product rounds down to its LSB: x moves by whole 1/65536 counts (w/4 rounded
 * down), w by 1/262144 counts per tick (0.004 counts/s at 1 kHz, as fine as the Q8 velocity; at
 * Q16, 0.015 counts/s, the estimate at 50 counts/s wandered by 1 count/s), a bias far below the
 * quantisation of the count itself.
 */
#ifndef VELOCITY_H
#define VELOCITY_H

#include <stdint.h>

#include "pid.h"

#define VEL_EST_BANDWIDTH_RAD_S 314.159265f /* w = 2*pi*50 Hz */
#define VEL_EST_ZETA 1.0f

/* A count more than 2^14 counts off the estimate (only after a glitch) pulls no harder than one
 * 2^14 off: d*2^16 stays inside int32.  The products saturate at PID_TERM_MAX and w at
 * VEL_EST_W_MAX_Q18, the same: 1024 counts of travel per tick (a million counts/s at 1 kHz, three
 * times the seed motor's no-load speed). */
#define VEL_EST_D_MAX_COUNTS ((int32_t)1 << 14)
#define VEL_EST_W_MAX_Q18 ((int32_t)1 << 28)
/* x stays within 8192 counts of count_ref (a glitch's farther estimate is brought in): d and r
 * stay inside int32 */
#define VEL_EST_R_MAX_Q16 ((int32_t)1 << 29)

typedef struct {
    int32_t count_ref; /* the count of the last update (a jump past VEL_EST_D_MAX_COUNTS: less) */
    int32_t r_q16;     /* estimated position - count_ref, Q16 counts */
    int32_t w_q18;    /* estimated travel per tick, v*dt, Q18 counts */
    float k1, k2;     /* 1/s, 1/s^2 */
    /* c[VEL_C_K1DT] e[Q16 counts] * k1*dt -> Q16 counts, c[VEL_C_K2DT2] e * 4*k2*dt^2 -> Q18
     * counts per tick, c[VEL_C_V] w * 1/(1024*dt) -> Q8 counts/s (pid.h pid_dt_cache_t) */
    pid_dt_cache_t dtc;
} vel_est_t;

enum { VEL_C_K1DT, VEL_C_K2DT2, VEL_C_V };

/* Start tracking at count, at rest, with bandwidth w_rad_s and damping zeta. */
void vel_est_init(vel_est_t *v, int32_t count, float w_rad_s, float zeta);
/* Restart at rest in the middle of count's cell (keeps the gains). */
void vel_est_reset(vel_est_t *v, int32_t count);
/* One tick with the present count; returns the velocity estimate in counts/s, Q8. */
int32_t vel_est_update(vel_est_t *v, int32_t count, float dt_s);
/* The tick of vel_est_update, without the velocity in counts/s: the state after is the same. */
void vel_est_step(vel_est_t *v, int32_t count, float dt_s);
/* The estimate in counts/s, Q8, at the period of the last update (0 before the first). */
int32_t vel_est_v_q8(const vel_est_t *v);

#endif
