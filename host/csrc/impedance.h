/* impedance.h -- the host's impedance controller, one step (host code, doubles): seed 001 eq. 12
 * and 15 with gravity compensation and an optional inverse-dynamics feed-forward, the joint
 * torques turned into motor currents through each joint's drive.  host/arm/impedance.py binds it
 * (ctypes); the same step runs in the model-only loop (sim_device's arm plant calls it through
 * hb_imp_controller, the arm_controller_fn of sim_device/csrc/arm.h) and in the loop over the wire.
 *
 * The law, at the end effector (base frame, m, N):
 *     e  = x_d - x,   x = FK(q)                                       (seed 001 eq. 13)
 *     F  = k e + b (xdot_d - J q') + i Int(e) dt                      (eq. 12)
 *     tau = J^T F + G(q) + tau_ff                                     (eq. 15; seed 000 eq. 4)
 * G(q) at the measured joints when `gravity` is on; tau_ff, when the caller gives one, is a
 * feed-forward of its own (host/arm/impedance.py: the inverse dynamics of the desired motion,
 * seed 001 Fig. 2, with the drives' rotor inertia as armature).  J is the linear part of the
 * geometric Jacobian (rigid_body.h: arm_jacobian_position), seed 001 eq. 14.
 *
 * Drives, per joint k (the arm plant's coupling, sim_device/csrc/arm.h, inverted):
 *     tau_motor = tau_k / (eta_k N_k) + f_k h_k tau_c,k tanh(N_k q'_k / w_f)
 *     h_k = min(1, |r_k| / (eta_k N_k tau_c,k))
 *     i_k = tau_motor / Kt_k,     clamped to +-current_limit_k
 * f_k (the friction share, 0..1) feeds the motor's Coulomb friction forward while the shaft
 * turns and something outside acts on the joint: h_k is the share of the joint's friction that
 * the observer's external torque r_k (below) matches, in either direction, so that a hand that
 * guides the arm feels no friction whether it drives or brakes.  At rest (|w| << w_f) it adds
 * nothing and the friction holds the arm as it would; with nothing acting (a hand that lets go,
 * an arm still moving when teach mode starts) it adds nothing and the friction stops the arm,
 * where a feed-forward whenever the shaft turned let it coast.
 *
 * Hand guiding (seed 000's teach mode, k = b = i = 0; both terms off by default):
 *  - assist: a momentum observer (De Luca & Mattone 2003) estimates the external joint torque,
 *        p = M_tot(q) q',   r[k] = K_O (p[k] - p[0] - sum_j (tau_act[j] - beta[j] + r[j-1]) T_j)
 *        beta = G(q) + C(q, q') q' - M_tot' q'     (M_tot' by the difference over the step)
 *        tau_act = eta N (Kt i - tau_c tanh(N q' / w_f))        (the drives' model)
 *    with M_tot = M(q) + diag(eta N^2 J_motor) (the rotor and gearbox inertia reflected to the
 *    joints); r -> K_O / (s + K_O) tau_ext, and the controller adds alpha r: the hand moves the
 *    arm as if it had 1 / (1 + alpha) of its inertia, the friction the friction share leaves.
 *    At rest under stiction r is 0 (friction balances the hand): breaking away takes what it
 *    takes without the assist.
 *  - singularity barrier: with w = sqrt(det(J J^T)) (manipulability, 0 at a singularity) below
 *    w0, the torque up its gradient of the potential V = K_s (1 - w / w0)^2 / 2, and a damping
 *    of the joints' motion along that gradient (g its unit vector), both faded in with depth:
 *        tau_s = (1 - w / w0) (K_s grad_q(w) / w0 - D_s (g . q') g)
 *    (grad by central differences, 1e-6 rad).  It keeps a hand from pulling the arm through the
 *    stretched (or folded, or over-the-axis) configuration, where the elbow flips branch and the
 *    apparent mass along the singular direction grows without bound (seed 000: forces "up to
 *    80 N" at P4, P5); the damping keeps
 *    an arm that starts at the singularity (the emulator's power-on pose, stretched out) from
 *    being flung out of it.
 *
 *
 * Integral: I[k] = I[k-1] + e[k] (t[k] - t[k-1]) (backward Euler, as the firmware's loops), not
 * while a current was clamped at the last step (anti-windup), and |i I| <= integral_force_N.
 * Objective: Int |e|^2 dt (seed 001 eq. 20) by the same rectangle rule, from the first step.
 */
#ifndef HOST_IMPEDANCE_H
#define HOST_IMPEDANCE_H

#include <stdint.h>

#include "rigid_body.h"

typedef struct {
    arm_params_t arm;                     /* the model: the robot description's arm */
    double ratio[ARM_MAX_JOINTS];         /* N_k, motor rev per joint rev */
    double efficiency[ARM_MAX_JOINTS];    /* eta_k */
    double kt_Nm_A[ARM_MAX_JOINTS];       /* Kt_k */
    double tau_c_Nm[ARM_MAX_JOINTS];      /* the motor's Coulomb friction, motor side */
    double current_limit_A[ARM_MAX_JOINTS];
    double k_N_m, b_N_s_m, i_N_m_s;       /* eq. 12 */
    double integral_force_N;              /* bound of |i Int(e)| per axis; 0: none */
    uint32_t gravity;                     /* 1: + G(q) */
    double friction_share;                /* f, 0..1 */
    double friction_speed_rad_s;          /* w_f, motor shaft */
    double j_motor_kg_m2[ARM_MAX_JOINTS]; /* rotor + gearbox input inertia, motor side */
    double assist;                        /* alpha >= 0 (0: no observer) */
    double observer_gain_1_s;             /* K_O > 0 */
    double singular_w0;                   /* w0 (m^3 for a 3-joint arm; 0: no barrier) */
    double singular_torque_Nm;            /* K_s >= 0 */
    double singular_damping_Nm_s;         /* D_s >= 0 */
} hb_imp_params_t;

typedef struct {
    hb_imp_params_t p;
    arm_model_t model;
    uint32_t n;
    int started;
    double t_prev;
    double integral[3];                   /* Int(e) dt, m s */
    double p0[ARM_MAX_JOINTS];            /* the observer: momentum at the first step */
    double obs_sum[ARM_MAX_JOINTS];       /* sum (tau_act - beta + r) T */
    double r[ARM_MAX_JOINTS];             /* estimated external joint torque, N m */
    double M_prev[ARM_MAX_JOINTS][ARM_MAX_JOINTS];
    double tau_act_prev[ARM_MAX_JOINTS];  /* the drives' torque held over the last step */
    double objective_m2_s;                /* Int |e|^2 dt since the first step */
    uint32_t saturated;                   /* bit k: joint k's current was clamped, last step */
    uint64_t steps;
    uint64_t saturated_steps;             /* steps with any current clamped */
    /* the last step */
    double x[3], xdot[3], e[3], F[3];
    double tau_Nm[ARM_MAX_JOINTS];        /* joint torques before the clamp */
    double current_A[ARM_MAX_JOINTS];     /* after it */
    double manipulability;                /* sqrt(det(J J^T)): 0 at a singularity */
    double tau_singular_Nm[ARM_MAX_JOINTS];
} hb_imp_t;

/* What the last step computed (hb_imp_output), for callers that do not see hb_imp_t. */
typedef struct {
    double x[3], xdot[3], e[3], F[3];     /* m, m/s, m, N */
    double tau_Nm[ARM_MAX_JOINTS];
    double current_A[ARM_MAX_JOINTS];
    double integral[3];
    double external_Nm[ARM_MAX_JOINTS];  /* the observer's r */
    double singular_Nm[ARM_MAX_JOINTS];  /* the barrier's torque */
    double manipulability;
    double objective_m2_s;
    uint32_t saturated;
    uint64_t steps, saturated_steps;
} hb_imp_out_t;

/* 0, or -1 if the parameters are not usable (the arm, a drive, a negative gain or limit). */
int hb_imp_init(hb_imp_t *c, const hb_imp_params_t *p);
/* hb_imp_init on the heap: NULL if not usable. */
hb_imp_t *hb_imp_new(const hb_imp_params_t *p);
void hb_imp_free(hb_imp_t *c);
void hb_imp_output(const hb_imp_t *c, hb_imp_out_t *out);
/* Forget the integral, the differences and the objective (a new run). */
void hb_imp_reset(hb_imp_t *c);
/* New gains (eq. 12) from now on; the integral is kept. */
void hb_imp_set_gains(hb_imp_t *c, double k_N_m, double b_N_s_m, double i_N_m_s);
/* One step at time t_s (s) with the joints at q, qd (rad, rad/s) towards x_d, xd_d (m, m/s),
 * plus the joint torques tau_ff (N m; NULL for none): the motor currents (A) to hold until the
 * next step. */
void hb_imp_step(hb_imp_t *c, double t_s, const double *q, const double *qd, const double *x_d,
                 const double *xd_d, const double *tau_ff, double *current_A);

/* ---- the controller in sim_device's model-only loop (arm.h: arm_controller_fn) ---- */

/* Flips of a clamped current further apart than this are not one oscillation. */
#define HB_IMP_FLIP_GAP_S 0.1

/* Why a run stopped before its end. */
enum {
    HB_IMP_RUNNING = 0,
    HB_IMP_DIVERGED_NOT_FINITE = 1,   /* a joint state or a current is not a number */
    HB_IMP_DIVERGED_JOINT_LIMIT = 2,  /* a joint left its range */
    HB_IMP_DIVERGED_SPEED = 3,        /* a motor above speed_limit_rad_s */
    HB_IMP_DIVERGED_CHATTER = 4,      /* a current clamped at alternate ends for chatter_limit_s */
};

typedef struct {
    hb_imp_t *c;
    const double *x_d;                    /* K x 3, the desired path at t0 + k T */
    const double *xd_d;                   /* K x 3 */
    const double *tau_ff;                 /* K x n, or NULL */
    uint32_t samples;                     /* K */
    double t0_s, period_s;
    double q_min[ARM_MAX_JOINTS], q_max[ARM_MAX_JOINTS];
    double speed_limit_rad_s[ARM_MAX_JOINTS]; /* motor shaft */
    double chatter_limit_s;
    /* out */
    uint32_t k;                           /* steps taken */
    int reason;                           /* HB_IMP_* */
    uint32_t joint;                       /* the joint the reason names */
    int clamp_sign[ARM_MAX_JOINTS];       /* the end joint k's current was last clamped at */
    double chatter_since_s[ARM_MAX_JOINTS]; /* the first flip of a run of flips; < 0: none */
    double last_flip_s[ARM_MAX_JOINTS];   /* flips further apart than HB_IMP_FLIP_GAP_S end a run */
} hb_imp_run_t;

/* The run's guards (any loop, one call each a period): the joints before the step, the currents
 * after it; HB_IMP_RUNNING, or the reason the loop diverged (r->reason, r->joint set). */
int hb_imp_guard_state(hb_imp_run_t *r, const double *q, const double *qd);
int hb_imp_guard_currents(hb_imp_run_t *r, double t_s, const double *current_A);
/* arm_controller_fn: guard, step k of run ctx (hb_imp_run_t) at t_s, guard; 0 to go on, a reason
 * to stop. */
int hb_imp_controller(void *ctx, double t_s, const double *q, const double *qd, double *current_A);

#endif
