#include "axis.h"

#include <string.h>

#include "hal.h"
#include "numeric.h"

static int32_t round_to_i32(float x)
{
    return (int32_t)(x >= 0.0f ? x + 0.5f : x - 0.5f);
}

/* A PID input in Q8 (AXIS_PID_Q) from counts or counts/s, within +-AXIS_PID_IN_MAX. */
static int32_t pid_in(float x)
{
    float q = x * (float)(1L << AXIS_PID_Q);
    return !(q > -(float)AXIS_PID_IN_MAX) ? -AXIS_PID_IN_MAX
           : q > (float)AXIS_PID_IN_MAX  ? AXIS_PID_IN_MAX
                                          : (int32_t)q;
}

/* x / 2^q rounded half away from zero (|x| < 2^30). */
static int32_t q_round(int32_t x, uint8_t q)
{
    int32_t half = (int32_t)1 << (q - 1);
    return x >= 0 ? (x + half) >> q : -((half - x) >> q);
}

/* PID output (Q16) to PWM. */
static int16_t pid_pwm(int32_t u)
{
    return (int16_t)q_round(u, PID_Q);
}

/* The trajectory's velocity bound (axis.h): Profile Velocity within Velocity Limit, and Velocity
 * Limit itself for Profile Velocity 0 -- a goal step becomes a move at Velocity Limit.  Velocity
 * Limit 0 bounds nothing (a step stays a step). */
static uint32_t axis_profile_vmax(const axis_config_t *c)
{
    uint32_t limit = c->vel_limit_cps > 0 ? (uint32_t)c->vel_limit_cps : 0u;
    uint32_t v = c->profile_vel_cps;
    return limit > 0u && (v == 0u || v > limit) ? limit : v;
}

#ifndef FW_NO_CURRENT_SENSE
/* Q8 of mA (the current loop's inputs). */
static int32_t ma_q8(int16_t mA)
{
    return (int32_t)mA * (1L << AXIS_PID_Q);
}

/* u_ff = Kff*v, the back-EMF Ke*w as PWM (Q16; v in Q8 counts/s), within the PWM limit; the
 * current PI's clamp becomes [-lim - u_ff, lim - u_ff] so that u_ff + its output stays within
 * +-lim. */
static int32_t axis_bemf_ff(axis_t *ax, int32_t v_q8)
{
    int32_t lim = (int32_t)ax->cfg.pwm_limit * PID_ONE;
    int32_t ff = clamp_i32(pid_mul(v_q8, &ax->c_bemf), -lim, lim);
    pid_clamp_q16(&ax->cur_pid, -lim - ff, lim - ff);
    return ff;
}

/* The sensed current as the loops take it (Q8 mA).  A sense that gives |I| signed by the
 * bridge's direction (FW_CURRENT_SENSE_MAGNITUDE: the VNH5019's on the Mega) reads a current
 * the shaft drives against the bridge (braking: the back-EMF above the PWM's voltage) with the
 * wrong sign, and the loop would push it further the wrong way; its sign is then the one of
 * the voltage across the winding's resistance, u - Kff*v, the last PWM (applied while the
 * current was sampled) less the back-EMF (ff, Q16 PWM). */
static int32_t axis_current_q8(const axis_t *ax, int32_t ff)
{
#ifdef FW_CURRENT_SENSE_MAGNITUDE
    int32_t mag = ma_q8(ax->sensed_current_mA < 0 ? (int16_t)-ax->sensed_current_mA
                                                  : ax->sensed_current_mA);
    int32_t v_r = (int32_t)ax->present_pwm * PID_ONE - ff;
    return v_r < 0 || (v_r == 0 && ax->present_pwm < 0) ? -mag : mag;
#else
    (void)ff;
    return ma_q8(ax->sensed_current_mA);
#endif
}

/* Mode 5's velocity loop gives the current set-point within +-|Goal Current| (Q16 of 256 mA is
 * Q8 mA: mA * 2^8). */
static void axis_cbp_current_clamp(axis_t *ax)
{
    int32_t g = ax->goal_current_mA < 0 ? -(int32_t)ax->goal_current_mA : ax->goal_current_mA;
    pid_clamp_q16(&ax->vel_pid, -g * (1L << 8), g * (1L << 8));
}
#endif

/* The loops' gains and clamps for the mode (axis.h: mode 5 reads the same gains in its
 * cascade's units). */
static void axis_loop_gains(axis_t *ax)
{
    const axis_config_t *c = &ax->cfg;
    float lim = (float)c->pwm_limit;
    /* gains per count (count/s, mA) to per Q8 input unit */
    const float in = 1.0f / (float)(1L << AXIS_PID_Q);
#ifndef FW_NO_CURRENT_SENSE
    pid_set_gains(&ax->cur_pid, c->cur_kp * in, c->cur_ki * in, 0.0f);
    ax->c_bemf = pid_coef(c->bemf_kff * (float)PID_ONE * in);
    if (ax->mode == AXIS_MODE_CURRENT_BASED_POSITION) {
        /* outputs in 256 counts/s and 256 mA: the gains / 2^8 once more */
        const float out = in / 256.0f;
        pid_set_gains(&ax->pos_pid, c->pos_kp * AXIS_CBP_POS_KP * out, 0.0f, 0.0f);
        pid_set_gains(&ax->vel_pid, c->vel_kp * AXIS_CBP_VEL_KP * out,
                      c->vel_ki * AXIS_CBP_VEL_KI * out, 0.0f);
        /* v* is clamped after the profile's velocity is added */
        float vmax = (float)PID_TERM_MAX / (float)PID_ONE;
        pid_set_limits(&ax->pos_pid, -vmax, vmax, -vmax, vmax);
        axis_cbp_current_clamp(ax);
        return;
    }
#endif
    pid_set_gains(&ax->pos_pid, c->pos_kp * in, c->pos_ki * in, c->pos_kd * in);
    pid_set_gains(&ax->vel_pid, c->vel_kp * in, c->vel_ki * in, 0.0f);
    /* the integrator alone may hold the output anywhere in the PWM range, no further */
    pid_set_limits(&ax->pos_pid, -lim, lim, -lim, lim);
    pid_set_limits(&ax->vel_pid, -lim, lim, -lim, lim);
}

/* Every loop, the profile and the ramp restart from the present state, the next output being
 * pwm: whichever loops the mode uses take over without a jump (in mode 5 the velocity loop's
 * output continues at the current the next tick senses -- the axis' last reading may be old:
 * fw senses only the axes in a current mode -- and the current loop's at pwm). */
static void axis_restart(axis_t *ax, int16_t pwm)
{
    int32_t pos = qdec_read(&ax->qdec);
    ax->present_position = pos;
    ax->pid_origin = pos;
    ax->goal_position = pos;
    profile_reset(&ax->profile, pos);
    int32_t v_q8 = vel_est_v_q8(&ax->vel);
    vel_ramp_reset(&ax->vel_ramp, (float)v_q8 * (1.0f / (1L << AXIS_PID_Q)));
    int32_t u = (int32_t)pwm * PID_ONE;
#ifndef FW_NO_CURRENT_SENSE
    bool cascade = ax->mode == AXIS_MODE_CURRENT_BASED_POSITION;
    pid_reset(&ax->pos_pid, 0, cascade ? 0 : u);
    pid_reset(&ax->vel_pid, v_q8, cascade ? 0 : u);
    int32_t ff = axis_bemf_ff(ax, v_q8);
    pid_reset(&ax->cur_pid, axis_current_q8(ax, ff), u - ff);
    ax->cbp_preload = cascade;
#else
    pid_reset(&ax->pos_pid, 0, u);
    pid_reset(&ax->vel_pid, v_q8, u);
#endif
    ax->overload_us = 0u;
}

void axis_init(axis_t *ax)
{
    memset(ax, 0, sizeof *ax);
    /* A REBOOT runs this from the loop while the AVR's encoder ISR writes the decoder: an edge
     * between the count's bytes tears the clear (a count 65 536 off after the REBOOT of a
     * turning shaft).  The decoder restarts in one piece after it: a few stores with interrupts
     * off, not the whole clear (edges held off that long come two to a pin, undecodable). */
    QDEC_ATOMIC_BEGIN();
    qdec_init_unknown(&ax->qdec);
    QDEC_ATOMIC_END();
    vel_est_init(&ax->vel, 0, VEL_EST_BANDWIDTH_RAD_S, VEL_EST_ZETA);
    pid_init(&ax->pos_pid, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
    pid_init(&ax->vel_pid, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
#ifndef FW_NO_CURRENT_SENSE
    pid_init(&ax->cur_pid, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
#endif
    profile_reset(&ax->profile, 0);
    vel_ramp_reset(&ax->vel_ramp, 0.0f);
    ax->mode = AXIS_MODE_POSITION;
    ax->torque_on = false;
    ax->stopped = false;
}

void axis_configure(axis_t *ax, const axis_config_t *cfg)
{
    ax->cfg = *cfg;
    ax->cfg.pwm_limit = (int16_t)clamp_i32(cfg->pwm_limit, 0, HAL_PWM_MAX);
    /* a lost control stops the axis whatever Shutdown says (axis.h) */
    ax->cfg.shutdown_mask = (uint8_t)(cfg->shutdown_mask | AXIS_HW_ERR_CONTROL_LOST);
#ifndef FW_NO_CURRENT_SENSE
    ax->cfg.current_limit_mA = (int16_t)clamp_i32(cfg->current_limit_mA, 0, INT16_MAX);
    int16_t lim = ax->cfg.current_limit_mA; /* the goal within a lowered limit */
    ax->goal_current_mA = (int16_t)clamp_i32(ax->goal_current_mA, -lim, lim);
#endif
    axis_loop_gains(ax);
}

void axis_set_mode(axis_t *ax, axis_mode_t mode)
{
    ax->mode = mode;
    ax->fast = false;
    axis_loop_gains(ax);
    axis_restart(ax, ax->present_pwm);
}

void axis_set_torque(axis_t *ax, bool on)
{
    if (on && (ax->hw_error & ax->cfg.shutdown_mask) != 0u)
        return;
    if (on && !ax->torque_on)
        axis_restart(ax, 0); /* the bridge was off: the motor was seeing 0 */
    ax->torque_on = on;
    ax->fast = false;
    if (!on)
        ax->present_pwm = 0;
}

/* Position mode keeps the trajectory inside Min..Max Position Limit.  A plan from the present
 * trajectory state (position x, velocity v) at Profile Acceleration a first brakes to rest at
 *   x_stop = x + v|v| / (2a),
 * which lies past the limit ahead when a was lowered while the axis moved fast; that plan then
 * brakes at a' = v^2 / (2 room) instead, room being the distance from x to that limit, and at
 * once (0: no acceleration limit) when no room is left.  The usual plan (x_stop inside the
 * limits) costs three multiplications here, no division. */
static uint32_t axis_braking_acc(const axis_t *ax, uint32_t acc_cps2)
{
    const profile_t *p = &ax->profile;
    if (ax->mode != AXIS_MODE_POSITION || acc_cps2 == 0u || p->vel_q8 == 0)
        return acc_cps2;
    float v = (float)p->vel_q8 * (1.0f / 256.0f);
    float x = (float)p->pos_counts + (float)p->pos_frac * (1.0f / 4294967296.0f);
    float room = v > 0.0f ? (float)ax->cfg.pos_max_counts - x : x - (float)ax->cfg.pos_min_counts;
    float v2 = v * v;
    if (v2 <= 2.0f * (float)acc_cps2 * room)
        return acc_cps2;
    if (room < 1.0f)
        return 0u;
    float need = 0.5f * v2 / room;
    return need >= 4.0e9f ? 0u : (uint32_t)need + 1u;
}

void axis_set_goal_position(axis_t *ax, int32_t counts)
{
    if (ax->stopped)
        return;
    if (ax->mode == AXIS_MODE_POSITION)
        counts = clamp_i32(counts, ax->cfg.pos_min_counts, ax->cfg.pos_max_counts);
    ax->goal_position = counts;
    if (axis_position_mode(ax->mode) && ax->torque_on)
        profile_set_goal(&ax->profile, counts, axis_profile_vmax(&ax->cfg),
                         axis_braking_acc(ax, ax->cfg.profile_acc_cps2));
}

void axis_set_goal_velocity(axis_t *ax, int32_t cps)
{
    if (ax->stopped)
        return;
    ax->goal_velocity_cps = clamp_i32(cps, -ax->cfg.vel_limit_cps, ax->cfg.vel_limit_cps);
}

void axis_set_goal_pwm(axis_t *ax, int16_t pwm)
{
    if (ax->stopped)
        return;
    ax->goal_pwm = pwm;
}

void axis_set_goal_current(axis_t *ax, int16_t mA)
{
#ifndef FW_NO_CURRENT_SENSE
    if (ax->stopped)
        return;
    int16_t lim = ax->cfg.current_limit_mA;
    ax->goal_current_mA = mA < -lim ? (int16_t)-lim : (mA > lim ? lim : mA);
    if (ax->mode == AXIS_MODE_CURRENT_BASED_POSITION)
        axis_cbp_current_clamp(ax);
#else
    (void)ax;
    (void)mA; /* no current loop: Goal Current stays a table value */
#endif
}

void axis_stop(axis_t *ax)
{
    ax->stopped = true;
    ax->goal_velocity_cps = 0;
    ax->goal_pwm = 0;
#ifndef FW_NO_CURRENT_SENSE
    if (ax->mode == AXIS_MODE_CURRENT)
        ax->goal_current_mA = 0;
#endif
    if (axis_position_mode(ax->mode)) {
        /* a step profile's trajectory is already at the goal: brake at the shaft instead */
        if (axis_profile_vmax(&ax->cfg) == 0u)
            profile_reset(&ax->profile, ax->present_position);
        else
            profile_stop(&ax->profile, axis_braking_acc(ax, ax->cfg.profile_acc_cps2));
        ax->goal_position = ax->profile.goal_counts;
    }
}

void axis_release_stop(axis_t *ax)
{
    ax->stopped = false;
}

void axis_clear_errors(axis_t *ax)
{
    ax->hw_error = 0u;
    ax->qdec.error = 0u;
    ax->overload_us = 0u;
}

void axis_fault(axis_t *ax, uint8_t bits)
{
    ax->hw_error |= bits;
    if ((ax->hw_error & ax->cfg.shutdown_mask) != 0u) {
        ax->torque_on = false;
        ax->fast = false;
        ax->present_pwm = 0;
    }
}

/* A window restarts whenever the drive eases or reverses or the count leaves its two values.
 * Cheap when the drive is below half the PWM Limit, as it is most of the time: it runs on every
 * axis every tick. */
void axis_check_dead_channel(axis_t *ax)
{
    int16_t pwm = ax->present_pwm;
    int16_t mag = (int16_t)(pwm < 0 ? -pwm : pwm);
    if (ax->cfg.pwm_limit <= 0 || 2 * mag < ax->cfg.pwm_limit) { /* |PWM| <= 885: no overflow */
        ax->dead_dir = 0; /* the next driven tick starts a window */
        return;
    }
    /* 16-bit differences (wrapping): the check asks only whether they are within one count,
     * and on the AVR a 32-bit one costs twice the instructions */
    uint16_t pos = (uint16_t)ax->present_position;
    int8_t dir = (int8_t)(pwm > 0 ? 1 : -1);
    int16_t toggle = (int16_t)(uint16_t)(pos - ax->dead_last);
    int16_t from_ref = (int16_t)(uint16_t)(pos - ax->dead_ref);
    ax->dead_last = pos;
    if (dir != ax->dead_dir || from_ref > 1 || from_ref < -1 ||
        ax->dead_window >= AXIS_DEAD_CHANNEL_WINDOW) {
        ax->dead_ref = pos;
        ax->dead_dir = dir;
        ax->dead_window = 0u;
        ax->dead_toggles = 0u;
        return;
    }
    ax->dead_window++;
    if (toggle == 1 || toggle == -1)
        ax->dead_toggles++;
    if (ax->dead_toggles >= AXIS_DEAD_CHANNEL_TOGGLES)
        axis_fault(ax, AXIS_HW_ERR_ENCODER | AXIS_HW_ERR_CONTROL_LOST);
}

#ifndef FW_PORT_EDGE_GUARD
/* Encoder errors in a burst: more undecodable transitions in one tick than noise makes, i.e.
 * edges come faster than they are taken (or the signal is garbage): the count no longer follows
 * the shaft, and a loop closed on it may run away.  (The AVR's encoder ISR does this itself,
 * firmware/arduino/hal_avr.c, where the interrupts may leave no tick to run.) */
static void axis_check_error_burst(axis_t *ax)
{
    uint16_t n = ax->qdec.error_count;
    uint16_t burst = (uint16_t)(n - ax->errors_seen);
    ax->errors_seen = n;
    if (burst >= AXIS_ENCODER_BURST)
        axis_fault(ax, AXIS_HW_ERR_ENCODER | AXIS_HW_ERR_CONTROL_LOST);
}
#endif

void axis_encoder_edge(axis_t *ax, uint8_t ab)
{
    qdec_edge(&ax->qdec, ab);
}

uint8_t axis_moving_status(const axis_t *ax)
{
    if (!ax->torque_on)
        return 0u;
    uint8_t status = 0u;
    if (axis_position_mode(ax->mode)) {
        if (!profile_done(&ax->profile))
            status |= AXIS_MOVING_STATUS_PROFILE_ONGOING;
        else if (qdec_delta(ax->goal_position, ax->present_position) <= AXIS_IN_POSITION_COUNTS &&
                 qdec_delta(ax->present_position, ax->goal_position) <= AXIS_IN_POSITION_COUNTS)
            status |= AXIS_MOVING_STATUS_IN_POSITION;
    } else if (ax->mode == AXIS_MODE_VELOCITY && !vel_ramp_done(&ax->vel_ramp)) {
        status |= AXIS_MOVING_STATUS_PROFILE_ONGOING;
    }
    return status;
}

/* The profile's next point, the set-point of the position loop, and (*meas) the shaft: Q8 counts
 * from the position PID's origin. */
static int32_t axis_position_setpoint(axis_t *ax, int32_t *meas_q8)
{
    profile_step(&ax->profile, ax->dt_us);
    int32_t meas = qdec_delta(ax->present_position, ax->pid_origin);
    if (meas > AXIS_PID_REBASE_COUNTS || meas < -AXIS_PID_REBASE_COUNTS) {
        pid_shift(&ax->pos_pid, meas * (1L << AXIS_PID_Q));
        ax->pid_origin = ax->present_position;
        meas = 0;
    }
    /* a goal further than AXIS_PID_IN_MAX away saturates the error (and the output) */
    int32_t sp = clamp_i32(qdec_delta(ax->profile.pos_counts, ax->pid_origin),
                           -(AXIS_PID_IN_MAX >> AXIS_PID_Q) + 1, (AXIS_PID_IN_MAX >> AXIS_PID_Q) - 1);
    *meas_q8 = meas * (1L << AXIS_PID_Q);
    return sp * (1L << AXIS_PID_Q) + (int32_t)(ax->profile.pos_frac >> (32 - AXIS_PID_Q));
}

/* Modes 3 and 4: the position PID's output, PWM (Q16). */
static int32_t axis_position_loop(axis_t *ax, float dt_s)
{
    int32_t meas;
    int32_t setpoint = axis_position_setpoint(ax, &meas);
    return pid_update(&ax->pos_pid, setpoint, meas, dt_s);
}

static int32_t axis_velocity_loop(axis_t *ax, float dt_s)
{
    vel_ramp_set_goal(&ax->vel_ramp, (float)ax->goal_velocity_cps);
    float ref = vel_ramp_step(&ax->vel_ramp, ax->cfg.profile_acc_cps2, dt_s);
    return pid_update(&ax->vel_pid, pid_in(ref), vel_est_v_q8(&ax->vel), dt_s);
}

#ifndef FW_NO_CURRENT_SENSE
/* u = PI(i* - i) + u_ff  (Q16 PWM; i* and i in Q8 mA, u_ff from axis_bemf_ff).  Without a new
 * sample the PI keeps its output: integrating the same error again for each period a late loop
 * runs back to back carried the current past its goal (2.3 times a 200 mA clamp, after boot). */
static int32_t axis_current_loop(axis_t *ax, int32_t i_sp_q8, int32_t i_q8, int32_t ff,
                                 float dt_s)
{
    if (!ax->sensed_fresh)
        return ff + ax->cur_pid.out;
    return ff + pid_update_to_clamp(&ax->cur_pid, i_sp_q8, i_q8, dt_s);
}

/* Mode 0: the current loop on Goal Current. */
static int32_t axis_goal_current_loop(axis_t *ax, float dt_s)
{
    int32_t ff = axis_bemf_ff(ax, vel_est_v_q8(&ax->vel));
    return axis_current_loop(ax, ma_q8(ax->goal_current_mA), axis_current_q8(ax, ff), ff, dt_s);
}

/* Mode 5, the cascade (axis.h): v* in Q8 counts/s, i* in Q8 mA, then the current loop.  The
 * position loop is the position PID's P term alone (its Kp coefficient times the error: one
 * product, where pid_update would also form the zero I and D terms). */
static int32_t axis_cascade(axis_t *ax, float dt_s)
{
    int32_t v_q8 = vel_est_v_q8(&ax->vel);
    int32_t ff = axis_bemf_ff(ax, v_q8);
    int32_t i_q8 = axis_current_q8(ax, ff);
    int32_t meas;
    int32_t e = axis_position_setpoint(ax, &meas) - meas;
    /* Velocity Limit 0 bounds nothing, as in the profile (axis_profile_vmax); else <= 2^28 */
    int32_t lim = ax->cfg.vel_limit_cps;
    int32_t v_max = lim > 0 ? lim * (1L << AXIS_PID_Q) : INT32_MAX;
    int32_t v_sp = clamp_i32(pid_mul(e, &ax->pos_pid.c_kp) + ax->profile.vel_q8, -v_max, v_max);
    if (ax->cbp_preload) {
        /* the first tick after a restart: i* starts at the sensed i.  The shaft may be turning
         * while v* starts from the profile at rest: the integrator takes the P term's share
         * (I = i - Kvp*(v* - v)), the usual bumpless transfer of a PI */
        int32_t prop = pid_mul(v_sp - v_q8, &ax->vel_pid.c_kp);
        pid_reset(&ax->vel_pid, v_q8, i_q8 - prop);
        ax->cbp_preload = false;
    }
    int32_t i_sp = pid_update(&ax->vel_pid, v_sp, v_q8, dt_s);
    return axis_current_loop(ax, i_sp, i_q8, ff, dt_s);
}
#endif

/* Overload: the drive gives all it may and the shaft does not turn, for AXIS_OVERLOAD_TIME_US. */
static void axis_check_overload(axis_t *ax, int16_t pwm)
{
    int16_t mag = (int16_t)(pwm < 0 ? -pwm : pwm);
    /* |Present Velocity| < AXIS_STALL_CPS, on the observer's travel per tick */
    bool stalled = ax->vel.w_q18 < ax->stall_w_q18 && ax->vel.w_q18 > -ax->stall_w_q18;
    if (ax->cfg.pwm_limit > 0 && mag >= ax->cfg.pwm_limit && stalled) {
        uint32_t t_us = ax->overload_us + ax->dt_us;
        ax->overload_us = t_us < ax->overload_us ? UINT32_MAX : t_us;
        if (ax->overload_us > AXIS_OVERLOAD_TIME_US)
            ax->hw_error |= AXIS_HW_ERR_OVERLOAD;
    } else {
        ax->overload_us = 0u;
    }
}

/* The tick period in whole us (profile clock, overload time); and the stall speed as travel per
 * tick (round(v) < 2048 is v < 2047.5: Present Velocity rounds half away). */
static void axis_set_dt(axis_t *ax, float dt_s)
{
    ax->dt_s = dt_s;
    ax->dt_us = us_from_s(dt_s);
    float w = ((float)AXIS_STALL_CPS - 0.5f) * dt_s * 262144.0f;
    ax->stall_w_q18 = !(w > 0.0f) ? 0 : w >= 2.0e9f ? 2000000000 : (int32_t)w;
}

int16_t axis_tick_c(axis_t *ax, float dt_s)
{
    if (!pid_same_dt(dt_s, ax->dt_s))
        axis_set_dt(ax, dt_s);
    int32_t pos = qdec_read(&ax->qdec);
    ax->present_position = pos;
    if (ax->qdec.error)
        ax->hw_error |= AXIS_HW_ERR_ENCODER;
#ifndef FW_PORT_EDGE_GUARD
    axis_check_error_burst(ax);
#endif
    vel_est_step(&ax->vel, pos, dt_s);

    int16_t pwm = 0;
    if (ax->torque_on) {
        if (axis_pwm_position_mode(ax->mode))
            pwm = pid_pwm(axis_position_loop(ax, dt_s));
        else if (ax->mode == AXIS_MODE_VELOCITY)
            pwm = pid_pwm(axis_velocity_loop(ax, dt_s));
#ifndef FW_NO_CURRENT_SENSE
        else if (ax->mode == AXIS_MODE_CURRENT)
            pwm = pid_pwm(axis_goal_current_loop(ax, dt_s));
        else if (ax->mode == AXIS_MODE_CURRENT_BASED_POSITION)
            pwm = pid_pwm(axis_cascade(ax, dt_s));
#endif
        else if (ax->mode == AXIS_MODE_PWM)
            pwm = ax->goal_pwm;
        int16_t lim = ax->cfg.pwm_limit; /* 0..HAL_PWM_MAX: 16-bit compares */
        pwm = pwm < -lim ? (int16_t)-lim : (pwm > lim ? lim : pwm);
        axis_check_overload(ax, pwm);
        if ((ax->hw_error & ax->cfg.shutdown_mask) != 0u) {
            ax->torque_on = false;
            pwm = 0;
        }
    } else {
        ax->overload_us = 0u;
    }
    ax->present_pwm = pwm;
    ax->fast = ax->torque_on && axis_pwm_position_mode(ax->mode);
    return pwm;
}

#ifndef FW_PORT_AXIS_TICK /* the port's own (axis.h) */
int16_t axis_tick(axis_t *ax, float dt_s)
{
    return axis_tick_c(ax, dt_s);
}

void axis_tick_all(axis_t *axes, uint8_t n, float dt_s)
{
    for (uint8_t k = 0; k < n; k++)
        axis_tick(&axes[k], dt_s);
}
#endif

int32_t axis_present_velocity_cps(const axis_t *ax)
{
    return q_round(vel_est_v_q8(&ax->vel), AXIS_PID_Q);
}

bool axis_moving(const axis_t *ax)
{
    int32_t v = axis_present_velocity_cps(ax);
    return (uint32_t)(v < 0 ? -v : v) > ax->cfg.moving_threshold_cps;
}

int32_t axis_trajectory_position(const axis_t *ax)
{
    if (ax->torque_on && axis_position_mode(ax->mode))
        return profile_position(&ax->profile);
    return ax->present_position;
}

int32_t axis_trajectory_velocity_cps(const axis_t *ax)
{
    if (!ax->torque_on)
        return 0;
    if (axis_position_mode(ax->mode))
        return q_round(ax->profile.vel_q8, 8);
    if (ax->mode == AXIS_MODE_VELOCITY)
        return round_to_i32(ax->vel_ramp.vel_cps);
    return 0;
}
