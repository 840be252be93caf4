/* Axis controller: modes, limits, torque, watchdog stop, hardware errors, and the factory gains
 * closing the loops on a model of the seed-004 motor (Faulhaber 2342L024CR, 512-line encoder). */
#include "axis.h"
#include "control_table.h"
#include "hal.h"
#include "harness.h"

#define DT 0.001f
#define SUBSTEPS 20 /* 50 us plant steps */

/* Seed-004 motor: 24 V, R 7.1 ohm, Kt 26.1 mNm/A, Ke 2.73 mV/rpm, J 5.8 g cm^2, 2048 counts/rev.
 * The electrical time constant L/R = 37 us is far below the tick, so the current is taken as
 * settled: i = (V - Ke*w)/R.  blocked = the shaft is held. */
typedef struct {
    double theta, omega; /* rad, rad/s */
    int32_t count;       /* counts fed to the axis */
    bool blocked;
    double load_Nm;
    double i_A; /* the current at the end of the last tick (settled: (V - Ke w) / R) */
} plant_t;

#define V_SUPPLY 24.0
#define R_OHM 7.1
#define KT 0.0261
#define TWO_PI 6.283185307179586
#define KE (2.73e-3 * 60.0 / TWO_PI) /* V*s/rad */
#define J_KGM2 5.8e-7
#define COUNTS_PER_RAD (2048.0 / TWO_PI)

static const uint8_t gray[4] = {0x0u, 0x2u, 0x3u, 0x1u};

/* Advance one control tick with duty pwm, delivering every encoder edge in order. */
static void plant_tick(plant_t *pl, axis_t *ax, int16_t pwm)
{
    double v = V_SUPPLY * pwm / HAL_PWM_MAX, h = DT / SUBSTEPS;
    for (int s = 0; s < SUBSTEPS; s++) {
        if (pl->blocked) {
            pl->omega = 0.0;
        } else {
            double i = (v - KE * pl->omega) / R_OHM;
            pl->omega += (KT * i - pl->load_Nm) / J_KGM2 * h;
            pl->theta += pl->omega * h;
        }
        pl->i_A = (v - KE * pl->omega) / R_OHM;
        int32_t target = (int32_t)floor(pl->theta * COUNTS_PER_RAD);
        while (pl->count != target) {
            pl->count += target > pl->count ? 1 : -1;
            axis_encoder_edge(ax, gray[(uint32_t)pl->count & 3u]);
        }
    }
}

/* Factory settings from the control table, PWM and velocity limits as given. */
static void factory_axis(axis_t *ax, axis_mode_t mode)
{
    ct_t t;
    axis_config_t cfg;
    ct_factory_defaults(&t, 0);
    ct_axis_config(&t, &cfg);
    axis_init(ax);
    axis_configure(ax, &cfg);
    axis_set_mode(ax, mode);
}

/* Factory axis with its Velocity Limit as given (0: no trajectory bound, a goal with no profile
 * is a step), torque off. */
static void limited_axis(axis_t *ax, axis_mode_t mode, int32_t vel_limit_cps)
{
    factory_axis(ax, mode);
    axis_config_t cfg = ax->cfg;
    cfg.vel_limit_cps = vel_limit_cps;
    axis_configure(ax, &cfg);
}

/* Factory axis with Profile Velocity / Acceleration set, torque on, Velocity Limit at the item's
 * maximum (the profile as given). */
static void profiled_axis(axis_t *ax, axis_mode_t mode, uint32_t vel_cps, uint32_t acc_cps2)
{
    factory_axis(ax, mode);
    axis_config_t cfg = ax->cfg;
    cfg.profile_vel_cps = vel_cps;
    cfg.profile_acc_cps2 = acc_cps2;
    cfg.vel_limit_cps = 1000000;
    axis_configure(ax, &cfg);
    axis_set_torque(ax, true);
}

/* n ticks of axis + plant; returns the last PWM. */
static int16_t run(axis_t *ax, plant_t *pl, int n)
{
    int16_t pwm = 0;
    for (int k = 0; k < n; k++) {
        ax->sensed_fresh = true; /* (a current mode sees a 0 mA sense) */
        pwm = axis_tick(ax, DT);
        plant_tick(pl, ax, pwm);
    }
    return pwm;
}

TEST(axis_pwm_mode_follows_goal_within_pwm_limit)
{
    axis_t ax;
    factory_axis(&ax, AXIS_MODE_PWM);
    axis_set_torque(&ax, true);
    axis_set_goal_pwm(&ax, 400);
    CHECK_EQ_INT(axis_tick(&ax, DT), 400);
    axis_set_goal_pwm(&ax, -400);
    CHECK_EQ_INT(axis_tick(&ax, DT), -400);
    axis_config_t cfg = ax.cfg;
    cfg.pwm_limit = 300;
    axis_configure(&ax, &cfg);
    CHECK_EQ_INT(axis_tick(&ax, DT), -300);
    axis_set_goal_pwm(&ax, 885);
    CHECK_EQ_INT(axis_tick(&ax, DT), 300);
    CHECK_EQ_INT(ax.present_pwm, 300);
}

TEST(axis_pwm_limit_beyond_hal_range_is_clamped)
{
    axis_t ax;
    factory_axis(&ax, AXIS_MODE_PWM);
    axis_config_t cfg = ax.cfg;
    cfg.pwm_limit = 2000;
    axis_configure(&ax, &cfg);
    axis_set_torque(&ax, true);
    axis_set_goal_pwm(&ax, 1500);
    CHECK_EQ_INT(axis_tick(&ax, DT), HAL_PWM_MAX);
}

TEST(axis_torque_off_gives_zero_in_every_mode)
{
    static const axis_mode_t modes[] = {AXIS_MODE_PWM, AXIS_MODE_VELOCITY, AXIS_MODE_POSITION,
                                        AXIS_MODE_EXTENDED_POSITION, AXIS_MODE_CURRENT,
                                        AXIS_MODE_CURRENT_BASED_POSITION};
    for (unsigned m = 0; m < 6; m++) {
        axis_t ax;
        plant_t pl = {0};
        factory_axis(&ax, modes[m]);
        axis_set_torque(&ax, true);
        axis_set_goal_pwm(&ax, 500);
        axis_set_goal_velocity(&ax, 50000);
        axis_set_goal_current(&ax, 500);
        axis_set_goal_position(&ax, 5000);
        CHECK(run(&ax, &pl, 20) != 0);
        axis_set_torque(&ax, false);
        CHECK_EQ_INT(run(&ax, &pl, 1), 0);
        CHECK_EQ_INT(ax.present_pwm, 0);
        CHECK_EQ_INT(axis_moving_status(&ax), 0);
    }
}

TEST(axis_position_mode_reaches_goal_with_factory_gains)
{
    /* a step (no profile, no trajectory bound), 2048 counts (one motor turn): the PWM saturates
     * positive, then the loop settles inside the in-position window */
    axis_t ax;
    plant_t pl = {0};
    limited_axis(&ax, AXIS_MODE_POSITION, 0);
    axis_set_torque(&ax, true);
    axis_set_goal_position(&ax, 2048);
    CHECK_EQ_INT(axis_tick(&ax, DT), ax.cfg.pwm_limit);
    plant_tick(&pl, &ax, ax.cfg.pwm_limit);
    int32_t peak = 0;
    for (int k = 0; k < 500; k++) {
        plant_tick(&pl, &ax, axis_tick(&ax, DT));
        peak = ax.present_position > peak ? ax.present_position : peak;
    }
    CHECK(peak - 2048 < 100); /* overshoot under 5 % */
    CHECK(abs(ax.present_position - 2048) <= AXIS_IN_POSITION_COUNTS);
    CHECK(axis_moving_status(&ax) & AXIS_MOVING_STATUS_IN_POSITION);
    CHECK(!axis_moving(&ax));
}

TEST(axis_position_profile_tracks_trapezoid)
{
    axis_t ax;
    plant_t pl = {0};
    profiled_axis(&ax, AXIS_MODE_POSITION, 40000, 400000);
    axis_set_goal_position(&ax, -20000); /* profile 0.5 + 0.1 s */
    run(&ax, &pl, 300);
    CHECK(axis_moving_status(&ax) & AXIS_MOVING_STATUS_PROFILE_ONGOING);
    CHECK(axis_moving(&ax));
    CHECK_NEAR(axis_trajectory_velocity_cps(&ax), -40000, 1);
    CHECK(abs(ax.present_position - axis_trajectory_position(&ax)) < 400); /* lag under 10 ms of travel */
    CHECK_NEAR(axis_present_velocity_cps(&ax), -40000, 1000);
    run(&ax, &pl, 310);
    CHECK_EQ_INT(axis_trajectory_position(&ax), -20000);
    CHECK(!(axis_moving_status(&ax) & AXIS_MOVING_STATUS_PROFILE_ONGOING));
    /* the factory Ki = 2 PWM/(count*s) has carried the cruise PWM and unwinds through an
     * overshoot of ~260 counts; inside the window 1.44 s after the start (measured) */
    run(&ax, &pl, 1000);
    CHECK(abs(ax.present_position + 20000) <= AXIS_IN_POSITION_COUNTS);
    CHECK_EQ_INT(axis_moving_status(&ax), AXIS_MOVING_STATUS_IN_POSITION);
}

TEST(axis_position_goal_clamped_to_limits_extended_ignores_them)
{
    axis_t ax;
    factory_axis(&ax, AXIS_MODE_POSITION);
    axis_config_t cfg = ax.cfg;
    cfg.pos_max_counts = 1000;
    cfg.pos_min_counts = -500;
    axis_configure(&ax, &cfg);
    axis_set_torque(&ax, true);
    axis_set_goal_position(&ax, 5000);
    CHECK_EQ_INT(ax.goal_position, 1000);
    axis_set_goal_position(&ax, -5000);
    CHECK_EQ_INT(ax.goal_position, -500);
    axis_set_mode(&ax, AXIS_MODE_EXTENDED_POSITION);
    axis_set_goal_position(&ax, 5000000);
    CHECK_EQ_INT(ax.goal_position, 5000000);
}

TEST(axis_extended_position_multi_turn_across_pid_rebase)
{
    /* 100 motor turns (204800 counts): the PID origin moves several times on the way */
    axis_t ax;
    plant_t pl = {0};
    profiled_axis(&ax, AXIS_MODE_EXTENDED_POSITION, 200000, 1000000);
    axis_set_goal_position(&ax, 204800); /* profile 1.024 + 0.2 s */
    int32_t worst_lag = 0;
    for (int k = 0; k < 4000; k++) {
        plant_tick(&pl, &ax, axis_tick(&ax, DT));
        int32_t lag = abs(axis_trajectory_position(&ax) - ax.present_position);
        worst_lag = lag > worst_lag ? lag : worst_lag;
    }
    CHECK(worst_lag < 2000);
    CHECK(abs(ax.present_position - 204800) <= AXIS_IN_POSITION_COUNTS);
}

TEST(axis_velocity_mode_reaches_goal_and_clamps_to_limit)
{
    axis_t ax;
    plant_t pl = {0};
    profiled_axis(&ax, AXIS_MODE_VELOCITY, 0, 200000);
    axis_set_goal_velocity(&ax, 20000); /* ramp 0.1 s */
    CHECK(run(&ax, &pl, 50) > 0);
    CHECK(axis_moving_status(&ax) & AXIS_MOVING_STATUS_PROFILE_ONGOING);
    CHECK_NEAR(axis_trajectory_velocity_cps(&ax), 10000, 300);
    run(&ax, &pl, 450);
    CHECK_NEAR(axis_present_velocity_cps(&ax), 20000, 400);
    CHECK_NEAR(pl.omega * COUNTS_PER_RAD, 20000, 400);
    CHECK(!(axis_moving_status(&ax) & AXIS_MOVING_STATUS_PROFILE_ONGOING));
    axis_set_goal_velocity(&ax, -1000000);
    CHECK_EQ_INT(ax.goal_velocity_cps, -ax.cfg.vel_limit_cps);
    CHECK(run(&ax, &pl, 200) < 0); /* through zero at Profile Acceleration: 0.1 s */
}

TEST(axis_velocity_mode_low_speed_50cps)
{
    /* 50 counts/s (1.5 rpm): the loop holds it, shaft speed within 10 % over a 2 s window */
    axis_t ax;
    plant_t pl = {0};
    factory_axis(&ax, AXIS_MODE_VELOCITY);
    axis_set_torque(&ax, true);
    axis_set_goal_velocity(&ax, 50);
    run(&ax, &pl, 1000);
    int32_t start = pl.count;
    run(&ax, &pl, 2000);
    CHECK_NEAR((pl.count - start) / 2.0, 50.0, 5.0);
}

TEST(axis_torque_on_starts_from_present_position_without_jump)
{
    axis_t ax;
    plant_t pl = {0};
    factory_axis(&ax, AXIS_MODE_POSITION);
    pl.theta = 1234.4 / COUNTS_PER_RAD; /* the shaft was turned by hand while torque was off */
    run(&ax, &pl, 5);
    CHECK_EQ_INT(ax.present_position, 1234);
    axis_set_torque(&ax, true);
    CHECK_EQ_INT(ax.goal_position, 1234);
    int16_t worst = 0;
    for (int k = 0; k < 200; k++) {
        int16_t pwm = run(&ax, &pl, 1);
        worst = (int16_t)(abs(pwm) > worst ? abs(pwm) : worst);
    }
    CHECK(worst < 10);
    CHECK(abs(ax.present_position - 1234) <= 1);
}

TEST(axis_mode_change_resets_loops_bumplessly)
{
    axis_t ax;
    plant_t pl = {0};
    factory_axis(&ax, AXIS_MODE_PWM);
    axis_set_torque(&ax, true);
    axis_set_goal_pwm(&ax, 200);
    run(&ax, &pl, 100);
    /* switch to position mode while turning at PWM 200: the first output is still 200 */
    axis_set_mode(&ax, AXIS_MODE_POSITION);
    int16_t first = axis_tick(&ax, DT);
    CHECK(abs(first - 200) <= 2);
    plant_tick(&pl, &ax, first);
    run(&ax, &pl, 2000);
    CHECK(abs(ax.present_position - ax.goal_position) <= AXIS_IN_POSITION_COUNTS);
}

TEST(axis_watchdog_stop_velocity_mode_ramps_to_zero_and_ignores_goals)
{
    axis_t ax;
    plant_t pl = {0};
    profiled_axis(&ax, AXIS_MODE_VELOCITY, 0, 100000);
    axis_set_goal_velocity(&ax, 30000);
    run(&ax, &pl, 600);
    axis_stop(&ax);
    CHECK(ax.stopped);
    CHECK_EQ_INT(ax.goal_velocity_cps, 0);
    run(&ax, &pl, 100); /* 30000 at 100000/s^2: 0.3 s to stop */
    CHECK_NEAR(axis_trajectory_velocity_cps(&ax), 20000, 200);
    axis_set_goal_velocity(&ax, 30000); /* ignored while stopped */
    CHECK_EQ_INT(ax.goal_velocity_cps, 0);
    run(&ax, &pl, 400);
    CHECK(abs(axis_present_velocity_cps(&ax)) < 200);
    axis_release_stop(&ax);
    CHECK_EQ_INT(ax.goal_velocity_cps, 0); /* no old goal resumes */
    axis_set_goal_velocity(&ax, 1000);
    CHECK_EQ_INT(ax.goal_velocity_cps, 1000);
}

TEST(axis_watchdog_stop_position_mode_brakes_profile_and_holds)
{
    axis_t ax;
    plant_t pl = {0};
    profiled_axis(&ax, AXIS_MODE_POSITION, 40000, 400000);
    axis_set_goal_position(&ax, 100000);
    run(&ax, &pl, 300); /* cruising at 40000: trajectory at 2000 + 40000*0.2 = 10000 */
    axis_stop(&ax);
    /* braking distance 40000^2 / (2*400000) = 2000 */
    CHECK_NEAR(ax.goal_position, 12000, 50);
    axis_set_goal_position(&ax, 100000);
    CHECK_NEAR(ax.goal_position, 12000, 50);
    run(&ax, &pl, 2000);
    CHECK_EQ_INT(axis_trajectory_position(&ax), ax.goal_position);
    CHECK(abs(ax.present_position - ax.goal_position) <= AXIS_IN_POSITION_COUNTS);
}

TEST(axis_watchdog_stop_pwm_mode_is_immediate)
{
    axis_t ax;
    plant_t pl = {0};
    factory_axis(&ax, AXIS_MODE_PWM);
    axis_set_torque(&ax, true);
    axis_set_goal_pwm(&ax, 600);
    run(&ax, &pl, 10);
    axis_stop(&ax);
    CHECK_EQ_INT(run(&ax, &pl, 1), 0);
    axis_set_goal_pwm(&ax, 600);
    CHECK_EQ_INT(run(&ax, &pl, 1), 0);
}

TEST(axis_overload_after_more_than_one_second_stalled_at_limit)
{
    axis_t ax;
    plant_t pl = {.blocked = true};
    factory_axis(&ax, AXIS_MODE_PWM);
    axis_config_t cfg = ax.cfg;
    cfg.shutdown_mask = 0; /* flag only */
    axis_configure(&ax, &cfg);
    axis_set_torque(&ax, true);
    axis_set_goal_pwm(&ax, 885);
    run(&ax, &pl, 1000);
    CHECK_EQ_INT(ax.hw_error & AXIS_HW_ERR_OVERLOAD, 0); /* exactly 1 s: not yet */
    run(&ax, &pl, 2);
    CHECK(ax.hw_error & AXIS_HW_ERR_OVERLOAD);
    CHECK(ax.torque_on);
    CHECK_EQ_INT(run(&ax, &pl, 1), 885);
}

TEST(axis_no_overload_below_limit_or_when_turning)
{
    axis_t ax;
    plant_t pl = {.blocked = true};
    factory_axis(&ax, AXIS_MODE_PWM);
    axis_set_torque(&ax, true);
    axis_set_goal_pwm(&ax, 884); /* held, but not at the limit */
    run(&ax, &pl, 3000);
    CHECK_EQ_INT(ax.hw_error, 0);
    pl.blocked = false;
    axis_set_goal_pwm(&ax, 885); /* at the limit, but turning */
    run(&ax, &pl, 3000);
    CHECK_EQ_INT(ax.hw_error, 0);
    /* a stall that is interrupted starts counting again */
    pl.blocked = true;
    run(&ax, &pl, 900);
    pl.blocked = false;
    run(&ax, &pl, 50);
    pl.blocked = true;
    run(&ax, &pl, 900);
    CHECK_EQ_INT(ax.hw_error, 0);
}

TEST(axis_overload_in_shutdown_mask_switches_torque_off_until_reboot)
{
    axis_t ax;
    plant_t pl = {.blocked = true};
    factory_axis(&ax, AXIS_MODE_POSITION); /* factory Shutdown 0x34 includes overload */
    CHECK(ax.cfg.shutdown_mask & AXIS_HW_ERR_OVERLOAD);
    axis_set_torque(&ax, true);
    axis_set_goal_position(&ax, 100000);
    run(&ax, &pl, 1100);
    CHECK(ax.hw_error & AXIS_HW_ERR_OVERLOAD);
    CHECK(!ax.torque_on);
    CHECK_EQ_INT(ax.present_pwm, 0);
    axis_set_torque(&ax, true); /* refused */
    CHECK(!ax.torque_on);
    CHECK_EQ_INT(run(&ax, &pl, 1), 0);
    factory_axis(&ax, AXIS_MODE_POSITION); /* reboot */
    CHECK_EQ_INT(ax.hw_error, 0);
    axis_set_torque(&ax, true);
    CHECK(ax.torque_on);
}

TEST(axis_encoder_error_bit_and_its_shutdown)
{
    axis_t ax;
    factory_axis(&ax, AXIS_MODE_PWM);
    axis_set_torque(&ax, true);
    axis_set_goal_pwm(&ax, 100);
    axis_encoder_edge(&ax, 0x2u);
    axis_encoder_edge(&ax, 0x1u); /* both channels changed */
    CHECK_EQ_INT(axis_tick(&ax, DT), 100); /* factory Shutdown 0x34 leaves encoder errors on */
    CHECK_EQ_INT(ax.hw_error, AXIS_HW_ERR_ENCODER);
    CHECK_EQ_INT(ax.present_position, 1);

    factory_axis(&ax, AXIS_MODE_PWM);
    axis_config_t cfg = ax.cfg;
    cfg.shutdown_mask |= AXIS_HW_ERR_ENCODER;
    axis_configure(&ax, &cfg);
    axis_set_torque(&ax, true);
    axis_set_goal_pwm(&ax, 100);
    CHECK_EQ_INT(axis_tick(&ax, DT), 100);
    axis_encoder_edge(&ax, 0x3u); /* first edge: sync only (levels were unknown) */
    axis_encoder_edge(&ax, 0x0u); /* both changed: error */
    CHECK_EQ_INT(axis_tick(&ax, DT), 0);
    CHECK(!ax.torque_on);
    CHECK(ax.hw_error & AXIS_HW_ERR_ENCODER);
}

TEST(axis_moving_flag_follows_threshold)
{
    axis_t ax;
    plant_t pl = {0};
    factory_axis(&ax, AXIS_MODE_VELOCITY);
    axis_set_torque(&ax, true);
    run(&ax, &pl, 100);
    CHECK(!axis_moving(&ax));
    axis_set_goal_velocity(&ax, 60); /* below the factory threshold of 80 */
    run(&ax, &pl, 1500);
    CHECK(!axis_moving(&ax));
    axis_set_goal_velocity(&ax, 400);
    run(&ax, &pl, 500);
    CHECK(axis_moving(&ax));
}

/* ---- the current loop (modes 0 and 5) ---------------------------------------------------- */

/* run() with the current sense: the plant's current at the tick, rounded to 1 mA (the native
 * board's), as fw_control_tick gives it to an axis in a current mode. */
static int16_t run_sensed(axis_t *ax, plant_t *pl, int n)
{
    int16_t pwm = 0;
    for (int k = 0; k < n; k++) {
        ax->sensed_current_mA = (int16_t)lround(pl->i_A * 1000.0);
        ax->sensed_fresh = true;
        pwm = axis_tick(ax, DT);
        plant_tick(pl, ax, pwm);
    }
    return pwm;
}

TEST(axis_current_mode_holds_the_goal_current)
{
    axis_t ax;
    plant_t pl = {.blocked = true};
    factory_axis(&ax, AXIS_MODE_CURRENT);
    axis_set_torque(&ax, true);
    axis_set_goal_current(&ax, 300);
    run_sensed(&ax, &pl, 20);
    CHECK_NEAR(pl.i_A * 1000.0, 300.0, 4.0); /* one PWM step at stall is 3.8 mA */
    axis_set_goal_current(&ax, -5000); /* beyond the factory Current Limit: clamped to it */
    CHECK_EQ_INT(ax.goal_current_mA, -3000);
    run_sensed(&ax, &pl, 20);
    CHECK_NEAR(pl.i_A * 1000.0, -3000.0, 4.0);
    CHECK_EQ_INT(axis_moving_status(&ax), 0); /* no profile, no in-position */
}

/* A goal the PWM limit cannot drive: the output goes to the limit (not held at 0 by conditional
 * integration, pid_update_to_clamp) and leaves it at the first tick after a reachable goal: the
 * integrator did not wind up beyond the clamp. */
TEST(axis_current_loop_saturates_without_winding_up)
{
    axis_t ax;
    plant_t pl = {.blocked = true};
    factory_axis(&ax, AXIS_MODE_CURRENT);
    axis_config_t cfg = ax.cfg;
    cfg.pwm_limit = 100; /* 2.7 V: 383 mA at stall */
    axis_configure(&ax, &cfg);
    axis_set_torque(&ax, true);
    axis_set_goal_current(&ax, 2000);
    CHECK_EQ_INT(run_sensed(&ax, &pl, 2), 100);
    CHECK_EQ_INT(run_sensed(&ax, &pl, 500), 100);
    axis_set_goal_current(&ax, 100);
    CHECK(run_sensed(&ax, &pl, 1) < 100);
    run_sensed(&ax, &pl, 20);
    CHECK_NEAR(pl.i_A * 1000.0, 100.0, 4.0);
}

/* The back-EMF feed-forward: on a shaft that turns fast the sum stays within the PWM limit
 * (the PI's clamp is shifted by it), and the current follows the goal as the speed changes
 * with the back-EMF taken out by Kff*v, where the integrator alone lags by Ke*a/Ki. */
TEST(axis_back_emf_feed_forward_tracks_an_accelerating_shaft)
{
    double lag_mA[2];
    for (int ff = 0; ff < 2; ff++) {
        axis_t ax;
        plant_t pl = {0};
        factory_axis(&ax, AXIS_MODE_CURRENT);
        axis_config_t cfg = ax.cfg;
        if (!ff)
            cfg.bemf_kff = 0.0f;
        axis_configure(&ax, &cfg);
        axis_set_torque(&ax, true);
        axis_set_goal_current(&ax, 100);
        run_sensed(&ax, &pl, 60); /* 4500 rad/s^2: the back-EMF rises 0.12 V each ms */
        lag_mA[ff] = 100.0 - pl.i_A * 1000.0;
        /* from here a current the limit cannot give at this speed: the sum at the limit */
        axis_set_goal_current(&ax, 3000);
        for (int k = 0; k < 200; k++) {
            int16_t pwm = run_sensed(&ax, &pl, 1);
            CHECK(pwm <= HAL_PWM_MAX && pwm >= -HAL_PWM_MAX);
        }
        CHECK_EQ_INT(ax.present_pwm, HAL_PWM_MAX);
    }
    CHECK(lag_mA[0] > 25.0); /* 4320 PWM/s / 131 PWM/(mA s) = 33 mA */
    CHECK(fabs(lag_mA[1]) < 6.0);
}

/* Mode 5: the velocity loop's current set-point never leaves +-|Goal Current|, the current
 * follows, and the axis ends in position. */
TEST(axis_current_based_position_clamps_the_current_set_point)
{
    axis_t ax;
    plant_t pl = {0};
    limited_axis(&ax, AXIS_MODE_CURRENT_BASED_POSITION, 1000000); /* the goal all but a step */
    axis_set_torque(&ax, true);
    axis_set_goal_current(&ax, -150); /* its magnitude is the clamp */
    axis_set_goal_position(&ax, -6000);
    double peak_mA = 0.0;
    for (int k = 0; k < 1500; k++) {
        run_sensed(&ax, &pl, 1);
        int32_t i_sp = ax.vel_pid.out; /* Q16 of 256 mA = Q8 mA */
        CHECK(i_sp <= 150 * 256 && i_sp >= -150 * 256);
        peak_mA = fmax(peak_mA, fabs(pl.i_A * 1000.0));
    }
    CHECK(peak_mA > 140.0 && peak_mA < 156.0);
    CHECK(axis_moving_status(&ax) & AXIS_MOVING_STATUS_IN_POSITION);
    CHECK(!ax.fast); /* the AVR's assembly tick is for modes 3 and 4 */
}

/* Bumpless in and out of the current modes, the shaft turning: the first PWM after the switch
 * is within 5 (0.6 %) of the last one's: the new loops start from the present PWM and current
 * (the sensed current moves a few mA a tick here, KiT = 0.13 PWM per mA). */
TEST(axis_mode_changes_with_the_current_loop_are_bumpless)
{
    axis_t ax;
    plant_t pl = {.load_Nm = 0.003};
    profiled_axis(&ax, AXIS_MODE_POSITION, 20000, 200000);
    axis_set_goal_position(&ax, 100000);
    run_sensed(&ax, &pl, 400);
    static const axis_mode_t next[] = {AXIS_MODE_CURRENT_BASED_POSITION, AXIS_MODE_CURRENT,
                                       AXIS_MODE_CURRENT_BASED_POSITION, AXIS_MODE_POSITION};
    for (unsigned m = 0; m < 4; m++) {
        int16_t before = ax.present_pwm;
        CHECK(m != 0 || before > 50); /* the first switch: cruising at 20000 counts/s */
        /* the master holds the torque into Current mode; mode 5's clamp is not in the way */
        axis_set_goal_current(&ax, next[m] == AXIS_MODE_CURRENT ? ax.sensed_current_mA : 1000);
        axis_set_mode(&ax, next[m]);
        int16_t after = run_sensed(&ax, &pl, 1);
        CHECK(abs(after - before) <= 5);
        run_sensed(&ax, &pl, 30);
    }
}

TEST(axis_watchdog_stop_current_mode_is_zero_current_and_current_based_position_holds)
{
    axis_t ax;
    plant_t pl = {.blocked = true};
    factory_axis(&ax, AXIS_MODE_CURRENT);
    axis_set_torque(&ax, true);
    axis_set_goal_current(&ax, 500);
    run_sensed(&ax, &pl, 20);
    axis_stop(&ax);
    CHECK_EQ_INT(ax.goal_current_mA, 0);
    axis_set_goal_current(&ax, 500); /* refused while stopped */
    CHECK_EQ_INT(ax.goal_current_mA, 0);
    run_sensed(&ax, &pl, 20);
    CHECK_NEAR(pl.i_A * 1000.0, 0.0, 4.0);

    plant_t free_pl = {0};
    profiled_axis(&ax, AXIS_MODE_CURRENT_BASED_POSITION, 20000, 200000);
    axis_set_goal_current(&ax, 500);
    axis_set_goal_position(&ax, 50000);
    run_sensed(&ax, &free_pl, 300);
    axis_stop(&ax);
    CHECK_EQ_INT(ax.goal_current_mA, 500); /* the clamp stays: the brake needs current */
    run_sensed(&ax, &free_pl, 1000);
    CHECK_EQ_INT(axis_trajectory_position(&ax), ax.goal_position);
    CHECK(abs(ax.present_position - ax.goal_position) <= AXIS_IN_POSITION_COUNTS);
}

/* A tick without a new current sample (a late loop's periods run back to back share one) holds
 * the current PI's output: integrating the same error again would carry the current past its
 * goal. */
TEST(axis_current_loop_holds_without_a_new_sample)
{
    axis_t ax;
    plant_t pl = {.blocked = true};
    factory_axis(&ax, AXIS_MODE_CURRENT);
    axis_set_torque(&ax, true);
    axis_set_goal_current(&ax, 300);
    int16_t first = run_sensed(&ax, &pl, 1);
    for (int k = 0; k < 3; k++) { /* three more periods on the same sample */
        ax.sensed_fresh = false;
        CHECK_EQ_INT(axis_tick(&ax, DT), first);
    }
    /* the next sample: the step the pole at 0.5 gives, half the first one */
    CHECK(abs(run_sensed(&ax, &pl, 1) - (first + first / 2)) <= 1);
}
