/* axis.h -- one motor axis: quadrature decoder, velocity estimate, trajectory profile, PID loops,
 * operating modes, limits and hardware-error flags.  The contract between the control code
 * (quadrature.c, velocity.c, pid.c, profile.c, axis.c) and the protocol side (control_table.c, fw.c).
 *
 * Units: positions in encoder counts at the motor shaft (x4 decoding), velocities in counts/s,
 * accelerations in counts/s^2, PWM in hal.h units (+-HAL_PWM_MAX = +-100 %).
 */
#ifndef AXIS_H
#define AXIS_H

#include <stdbool.h>
#include <stdint.h>

#include "pid.h"
#include "profile.h"
#include "quadrature.h"
#include "velocity.h"

/* Operating Mode (11) values, as on the Dynamixel X series: AXIS_MODE_CURRENT, _VELOCITY,
 * _POSITION, _EXTENDED_POSITION, _CURRENT_BASED_POSITION, _PWM (enums.def, which the host's enums
 * are generated from). */
typedef enum {
#define AXIS_MODE(name, value) AXIS_MODE_##name = (value),
#include "enums.def"
} axis_mode_t;

/* Hardware Error Status (70) bits, as on the Dynamixel X series: AXIS_HW_ERR_INPUT_VOLTAGE,
 * _OVERHEATING, _ENCODER, _ELECTRICAL_SHOCK, _OVERLOAD, and hilbridge's _CONTROL_LOST (0x40:
 * the firmware could not keep control -- encoder errors in a burst, a starved or late control
 * tick, a watchdog reset; enums.def, docs/faults.md).  CONTROL_LOST is in every axis' effective
 * Shutdown mask (axis_configure adds it): such an axis has its torque switched off, whatever the
 * Shutdown item says, until REBOOT or a CiA 402 fault reset. */
enum {
#define AXIS_HW_ERR(name, bit) AXIS_HW_ERR_##name = (bit),
#include "enums.def"
};

/* Moving Status (123) bits, as on the Dynamixel X series. */
#define AXIS_MOVING_STATUS_IN_POSITION 0x01u
#define AXIS_MOVING_STATUS_PROFILE_ONGOING 0x02u

/* Moving Status bit 0 (position modes): the profile is done and |goal - present| is within this. */
#define AXIS_IN_POSITION_COUNTS 8
/* Overload: |PWM| at the PWM limit while |present velocity| stays below AXIS_STALL_CPS (1 rev/s of
 * a 2048-count encoder, under 1 % of the seed motor's no-load speed) for more than
 * AXIS_OVERLOAD_TIME_US of accumulated tick time. */
#define AXIS_STALL_CPS 2048
#define AXIS_OVERLOAD_TIME_US 1000000u
/* A dead encoder channel (A or B stuck): the other channel's edges step the count +1, -1, +1, ...
 * so the shaft turns while the count stays on two neighbouring values, and nothing else sees it
 * until the overload check (1 s, the shaft running away meanwhile).  Driven in one direction at
 * half the PWM Limit or more for AXIS_DEAD_CHANNEL_WINDOW ticks, the count within one count of
 * where the window began and toggling by one count in AXIS_DEAD_CHANNEL_TOGGLES of them: ENCODER
 * + CONTROL_LOST (torque off).  A locked rotor's count stands still (the overload check's case);
 * a PID's limit cycle across an edge reverses the drive; a turning shaft's count leaves.  Run by
 * fw_control_tick after the ticks, on the tick's outputs, so that every port's tick (the AVR's is
 * assembly) has it. */
#define AXIS_DEAD_CHANNEL_WINDOW 16u
#define AXIS_DEAD_CHANNEL_TOGGLES 4u
/* Undecodable encoder transitions in one control tick that are taken as a burst (edges faster
 * than the decoder takes them, or a garbage signal), not noise: the axis stops (axis_fault,
 * ENCODER | CONTROL_LOST).  A single glitch (two transitions) only sets the ENCODER bit. */
#define AXIS_ENCODER_BURST 4u
/* The position PID works on counts relative to an origin near the shaft so its Q8 inputs stay
 * inside int32 in multi-turn use; the origin moves when the shaft is this far from it. */
#define AXIS_PID_REBASE_COUNTS 65536
/* The loops' PID inputs (pid.h) are Q8: 1/256 count (position) or count/s (velocity), within
 * +-2^30 (4.2 million counts of position error, 4.2 million counts/s). */
#define AXIS_PID_Q 8
#define AXIS_PID_IN_MAX ((int32_t)1 << 30)

/* The current loop (modes 0 and 5): a PI on the sensed current, Q8 mA in, PWM out (Q16), with
 * the back-EMF feed-forward u_ff = Kff*v added to its output (its clamp shifted by u_ff, so
 * that the sum stays within the PWM limit and the integrator winds up at neither end).
 *
 * Current-based Position (5) is the cascade of seed 004 Fig. 3: position -> velocity -> current.
 *   v* = Kpp*(x_profile - x) + v_profile           clamped to +-Velocity Limit (0: unbounded)
 *   i* = Kvp*(v* - v) + Kvi*integral(v* - v)       clamped to +-|Goal Current|
 *   u  = Kip*(i* - i) + Kii*integral(i* - i) + Kff*v   clamped to +-PWM Limit
 * The loops' outputs are Q16 of 256 of the next loop's unit, so each one's output is the next
 * one's Q8 input as it is.  The gain items keep their factory numbers and mean, in mode 5:
 *   Position P Gain: Kpp = value * 5/8    (counts/s) per count = 1/s   (factory 64: 40 /s)
 *   Velocity P Gain: Kvp = value / 8192   mA per count/s                (58: 7.1e-3)
 *   Velocity I Gain: Kvi = value / 4096   mA per count                  (600: 0.146)
 * i.e. mode 3's and 1's numbers times AXIS_CBP_POS_KP, _VEL_KP and _VEL_KI.  The factory numbers
 * close the cascade on the seed 004 motor: velocity crossover ~100 rad/s (below the observer's
 * 314), the PI's zero at 21 rad/s, the position loop at 40 /s (docs/current-mode.md).
 * Position I and D Gain are not used in mode 5 (the velocity loop's integrator takes out a
 * steady load). */
#define AXIS_CBP_POS_KP 80.0f
#define AXIS_CBP_VEL_KP 2.0f
#define AXIS_CBP_VEL_KI 0.25f

/* Settings the control table feeds in, already converted from table scaling to these units.
 * (The two the tick reads come first: see axis_t.) */
typedef struct {
    int16_t pwm_limit;                /* 0..HAL_PWM_MAX */
    uint8_t shutdown_mask;            /* Hardware Error bits that switch torque off */
    float pos_kp;  /* PWM per count */
    float pos_ki;  /* PWM per count*s */
    float pos_kd;  /* PWM*s per count */
    float vel_kp;  /* PWM*s per count */
    float vel_ki;  /* PWM per count */
    int32_t vel_limit_cps;            /* counts/s */
    int32_t pos_max_counts, pos_min_counts; /* ignored in extended-position mode */
    uint32_t profile_vel_cps;         /* 0 = no velocity limit (step), as Dynamixel */
    uint32_t profile_acc_cps2;        /* 0 = no acceleration limit, as Dynamixel */
    uint32_t moving_threshold_cps;
#ifndef FW_NO_CURRENT_SENSE
    float cur_kp;   /* PWM per mA */
    float cur_ki;   /* PWM per mA*s */
    float bemf_kff; /* PWM*s per count: the back-EMF Ke*w as PWM */
    int16_t current_limit_mA; /* |Goal Current| within it */
#endif
} axis_config_t;

/* What the tick reads and writes on every call comes first, each part together: the AVR reaches
 * a field at most 63 bytes past its pointer in one instruction, and the position tick's assembly
 * (firmware/arduino/axis_tick_avr.S, offsets in axis_avr_layout.h) relies on this order. */
typedef struct axis {
    qdec_t qdec;          /* written by the encoder ISR only */
    /* outputs of the last tick (the others are derived when read: axis_present_velocity_cps ...) */
    int32_t present_position;      /* counts: consistent copy of the ISR count taken at the tick */
    int16_t present_pwm;
    uint8_t hw_error;              /* accumulates; cleared by axis_init (reboot) and axis_clear_errors */
    bool torque_on;
    /* the last tick ran the position loop (torque on, a position mode: the PID has its previous
     * measurement and its period's coefficients); cleared by a mode or torque change.  The AVR's
     * assembly tick (axis_tick_avr.S) tests it instead of those. */
    bool fast;
    axis_mode_t mode;
    int32_t pid_origin;     /* counts: the position PID's zero (see AXIS_PID_REBASE_COUNTS) */
    uint32_t overload_us;          /* time spent at the PWM limit while stalled */
    float dt_s;                    /* the last tick period and ... */
    uint32_t dt_us;                /* ... it in whole us, converted when it changes */
    int32_t stall_w_q18;           /* AXIS_STALL_CPS as the observer's travel per tick, Q18 */
    axis_config_t cfg;
    vel_est_t vel;
    profile_t profile;      /* position modes */
    pid_ctrl_t pos_pid;
    pid_ctrl_t vel_pid;
    vel_ramp_t vel_ramp;    /* velocity mode */
    bool stopped;            /* watchdog stop: hold still, refuse new goals (fw enforces refusal) */
    int32_t goal_position;   /* counts */
    int32_t goal_velocity_cps;
    int16_t goal_pwm;
#ifndef FW_NO_CURRENT_SENSE
    /* the current loop (modes 0, 5), after what the assembly reaches */
    pid_ctrl_t cur_pid;          /* Q8 mA in, PWM out */
    pid_coef_t c_bemf;           /* Kff: Q16 PWM per Q8 count/s */
    int16_t goal_current_mA;     /* mode 0's set-point, mode 5's clamp (its magnitude) */
    int16_t sensed_current_mA;   /* the current sense as the tick found it (fw sets it) */
    bool sensed_fresh; /* ... and it is a new sample: else the current loop holds its output */
    bool cbp_preload; /* mode 5 restarted: its velocity loop continues at the next sensed current */
#endif
#ifndef FW_PORT_EDGE_GUARD
    uint16_t errors_seen; /* qdec.error_count at the last tick (the burst check, axis.c) */
#endif
    /* the dead-channel check (axis_check_dead_channel): the count's low 16 bits at the window's
     * start and at the last tick (it looks at steps of one count only), the window's ticks,
     * those in which the count toggled by one, the drive's sign */
    uint16_t dead_ref, dead_last;
    uint8_t dead_window, dead_toggles;
    int8_t dead_dir;
} axis_t;

/* The modes that run the position loop and the profile: Position, Extended Position and
 * Current-based Position. */
static inline bool axis_position_mode(axis_mode_t mode)
{
    return mode == AXIS_MODE_POSITION || mode == AXIS_MODE_EXTENDED_POSITION ||
           mode == AXIS_MODE_CURRENT_BASED_POSITION;
}

/* The modes whose position PID drives the PWM itself (the AVR's assembly tick takes these). */
static inline bool axis_pwm_position_mode(axis_mode_t mode)
{
    return mode == AXIS_MODE_POSITION || mode == AXIS_MODE_EXTENDED_POSITION;
}

/* The modes that run the current loop: Current and Current-based Position. */
static inline bool axis_current_mode(axis_mode_t mode)
{
    return mode == AXIS_MODE_CURRENT || mode == AXIS_MODE_CURRENT_BASED_POSITION;
}

/* An Operating Mode this build runs: one of enums.def's, and none of the current loop's on a
 * board without a current sense (FW_NO_CURRENT_SENSE: the Uno). */
static inline bool axis_mode_available(int32_t v)
{
#ifdef FW_NO_CURRENT_SENSE
    if (axis_current_mode((axis_mode_t)v))
        return false;
#endif
    return false
#define AXIS_MODE(name, value) || v == (value)
#include "enums.def"
        ;
}

/* Reboot state: torque off, position mode, count 0 (encoder levels unknown until the first edge),
 * no hardware error, not stopped.  The settings are zero (PWM limit 0): call axis_configure(). */
void axis_init(axis_t *ax);
/* Replace the settings while running (gains, limits, profile); keeps controller state. */
void axis_configure(axis_t *ax, const axis_config_t *cfg);
/* Change operating mode: resets the loops and the profile to the present state (bumpless). */
void axis_set_mode(axis_t *ax, axis_mode_t mode);
/* Torque on: the loops start from the present position/velocity (no jump) and, as on Dynamixel,
 * goal_position becomes the present position; off: PWM 0.  Refused while a Hardware Error bit
 * in cfg.shutdown_mask is set (until axis_init). */
void axis_set_torque(axis_t *ax, bool on);
/* Goals are ignored while stopped.  Position mode clamps the goal to [pos_min, pos_max], and its
 * plans (and axis_stop's) brake harder than Profile Acceleration where braking at it from the
 * present velocity would carry the trajectory past a limit.  In the position modes every
 * trajectory stays within Velocity Limit (the X series' "upper maximum on the speed of generated
 * trajectories"): Profile Velocity above it, or 0 (no profile), plans at Velocity Limit, so a
 * goal step becomes a move at Velocity Limit (at Profile Acceleration, rectangular if 0);
 * Velocity Limit 0 bounds nothing. */
void axis_set_goal_position(axis_t *ax, int32_t counts);
void axis_set_goal_velocity(axis_t *ax, int32_t cps);
void axis_set_goal_pwm(axis_t *ax, int16_t pwm);
/* Goal Current, clamped to +-Current Limit: the set-point in Current mode, the current clamp
 * (its magnitude) in Current-based Position mode. */
void axis_set_goal_current(axis_t *ax, int16_t mA);
/* Bus-watchdog stop: decelerate to zero velocity and hold (position modes hold the stop point).
 * Velocity mode ramps to 0 at Profile Acceleration (at once if 0) and goal_velocity becomes 0;
 * PWM mode goes to 0 at once, Current mode to 0 mA at once (the shaft is torque-free); position
 * modes (Current-based Position too, its current still clamped at |Goal Current|) brake the
 * profile at Profile Acceleration (a step profile holds the present position) and goal_position
 * becomes the stop point. */
void axis_stop(axis_t *ax);
void axis_release_stop(axis_t *ax);
/* Fault reset (CiA 402): forget the Hardware Error bits and the encoder's error latch, keeping the
 * position; a cause still present sets its bit again at the next tick.  Torque stays off. */
void axis_clear_errors(axis_t *ax);
/* A fault detected outside the tick (fw_fault: the board's guards, the supervision): the bits
 * into Hardware Error Status; one in the Shutdown mask switches torque off and the PWM to 0 at
 * once (the next tick writes it). */
void axis_fault(axis_t *ax, uint8_t bits);

/* AXIS_DEAD_CHANNEL_*: after the axis' tick, on its Present Position and PWM. */
void axis_check_dead_channel(axis_t *ax);
/* Encoder ISR: new A/B levels (bit 1 = A, bit 0 = B). */
void axis_encoder_edge(axis_t *ax, uint8_t ab);
/* Control tick: returns the PWM duty to write to the H-bridge.  axis_tick_c is the C form;
 * axis_tick (and axis_tick_all) is it unless the port defines FW_PORT_AXIS_TICK: the AVR's is
 * firmware/arduino/axis_tick_avr.S, which does the usual tick of a position mode itself (the
 * same state after, byte for byte) and leaves every other tick to axis_tick_c. */
int16_t axis_tick(axis_t *ax, float dt_s);
int16_t axis_tick_c(axis_t *ax, float dt_s);
/* axis_tick of axes[0..n-1], each one's PWM left in its present_pwm (on the AVR one call: the
 * registers are saved once for all). */
void axis_tick_all(axis_t *axes, uint8_t n, float dt_s);

/* Present values derived from the state the last tick left (and the goals written since), when
 * they are read rather than on every tick: the tick computes only what control needs.
 *   Present Velocity: the observer's estimate rounded to counts/s;
 *   Moving: |Present Velocity| above Moving Threshold;
 *   Moving Status (123): bit 0 in position (position modes), bit 1 profile ongoing;
 *   Velocity / Position Trajectory: the profile (position modes) or the ramp (velocity mode)
 *   with torque on, else the present position at rest. */
int32_t axis_present_velocity_cps(const axis_t *ax);
bool axis_moving(const axis_t *ax);
uint8_t axis_moving_status(const axis_t *ax);
int32_t axis_trajectory_position(const axis_t *ax);
int32_t axis_trajectory_velocity_cps(const axis_t *ax);

#endif
