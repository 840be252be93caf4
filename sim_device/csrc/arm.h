/* arm.h -- the arm plant: every joint's motor + gearbox coupled to a serial arm (n <= ARM_MAX_JOINTS),
 * stepped with the board's physics step.  Host code (doubles).
 *
 * Dynamics: motor_models/csrc/rigid_body.h (the model and symbols of motor_models/dynamics.py,
 * seed 000/001 eq. 4):
 *     M(q) qdd + C(q, qd) qd + G(q) = tau_joint + J(q)^T f_ext
 *
 * Coupling (all at the motor shafts, theta_k = N_k q_k + theta_zero_k):
 *     L_k di_k/dt = V_k - R_k i_k - Ke_k w_k                                 (seed 004 eq. 4)
 *     J_k dw_k/dt = Kt_k i_k - b_k w_k - tau_c,k sign(w_k) - tau_joint,k / (eta_k N_k)   (eq. 1, 3)
 * with J_k the rotor + gearbox inertia.  Eliminating tau_joint = M U dw + bias (U = diag(1/N)):
 *     M_m dw = tau_m - l,   M_m = diag(J) + diag(1/eta) U M(q) U,   l = bias / (eta N)
 * where bias = C qd + G - J^T f_ext (the RNEA at qdd = 0) and tau_m the motor torques after friction.
 *
 * Step h (the board's physics step):
 *  - current: exact for V held and w linear over the step (w0 -> w1); the electrical time constant
 *    (37 us for the seed 004 motor, below h = 50 us) sets no step-size limit;
 *        i1 = d i0 + e V - ke0 w0 - ke1 w1,   d = exp(-h R / L)
 *        mean current over the step  ibar = (V - Ke (w0 + w1) / 2) / R - L (i1 - i0) / (R h)
 *  - mechanics: trapezoidal (A-stable, second order), implicit in w1 through ibar and b:
 *        M_m (w1 - w0) / h = Kt ibar - b (w0 + w1) / 2 - f - l
 *    which, as ibar = alpha + beta w1, is the linear solve
 *        w1 = w0 + h G (D w0 + r),   G = (M_m - h D)^{-1},   D = diag(Kt beta - b / 2)
 *        theta1 = theta0 + h (w0 + w1) / 2
 *  - M(q) and bias are evaluated every update_steps steps (G, l held between; l extrapolated
 *    linearly from the last two evaluations): the arm moves on a time scale of ms, the step is
 *    tens of us.
 *  - Coulomb friction: a turning shaft sees -tau_c sign(w0); a shaft at rest, or one whose w would
 *    change sign within the step, is held (w1 = 0) by a friction torque from the coupled solve, and
 *    breaks away when that torque would exceed tau_c (arm.c: event_step).
 */
#ifndef SIM_ARM_H
#define SIM_ARM_H

#include <stdint.h>

#include "plant.h"
#include "rigid_body.h"

/* Per joint, the drive's gearbox and the motor angle at q = 0 (a description's zero offset). */
typedef struct {
    double ratio;               /* N: motor revolutions per joint revolution (or per m, prismatic) */
    double efficiency;          /* eta, 0 < eta <= 1 */
    double theta_zero_rad;      /* motor shaft angle at joint position 0 */
} arm_drive_t;

/* ---- the virtual hand: a person's hand holding the end effector ----
 *
 * The hand takes hold of the end effector start_s after it is attached (until then it exerts
 * nothing: the operator reaches for the arm), where the end effector is then (the grasp point).
 * From then on a spring-damper pulls the end effector towards the hand's own target x_h(t), which
 * starts at the grasp point, moves to point 1 in move_s[0] along a minimum-jerk profile (the
 * shape of human point-to-point hand motion, Flash & Hogan 1985: s = 10 tm^3 - 15 tm^4 +
 * 6 tm^5, the quintic of host/arm/trajectory.py), rests there
 * rest_s[0], moves on to point 2, ... and stays at the last point.  The force on the arm,
 *     F = k_h (x_h - x_e) + b_h (xdot_h - xdot_e),     xdot_e = J(q) q'
 * is the end-effector wrench of the dynamics (moments 0), evaluated with the arm terms (every
 * update_steps steps, the bias extrapolated between as for any wrench); the hand feels -F (the
 * reaction force).  Hand time t runs with the plant from the moment the hand is attached; it
 * holds on at t = start_s.  A caller-owned log takes one row per evaluation from then on,
 * ARM_HAND_LOG_COLUMNS doubles:
 *     t_s (hand time), x_h (3), x_e (3), F (3)
 * until it is full. */
#define ARM_HAND_MAX_POINTS 64
#define ARM_HAND_LOG_COLUMNS 10

typedef struct {
    uint32_t n_points;                       /* 1..ARM_HAND_MAX_POINTS */
    double xyz_m[ARM_HAND_MAX_POINTS][3];    /* base frame */
    double move_s[ARM_HAND_MAX_POINTS];      /* > 0: the move to point k */
    double rest_s[ARM_HAND_MAX_POINTS];      /* >= 0: the rest at point k */
    double start_s;                          /* >= 0: when the hand takes hold */
    double stiffness_N_m;                    /* k_h > 0 */
    double damping_N_s_m;                    /* b_h >= 0 */
} arm_hand_params_t;

typedef struct {
    arm_hand_params_t p;
    int active;
    int holding;                             /* 1 from start_s on */
    uint64_t start_step;                     /* the plant's step count at attach */
    double grasp_m[3];
    double target_m[3], target_m_s[3];       /* x_h, xdot_h at the last evaluation */
    double ee_m[3];                          /* x_e at the last evaluation */
    double force_N[3];                       /* F on the arm at the last evaluation */
    double *log;                             /* caller-owned, log_cap rows (may be NULL) */
    uint32_t log_cap, log_len;
} arm_hand_t;

/* The hand's target and its rate at hand time t_s >= start_s (the schedule above). */
void arm_hand_target(const arm_hand_t *h, double t_s, double x[3], double v[3]);

/* A controller in the loop of sim_arm_plant_run_controlled: at time t_s with the joints at q, qd,
 * the motor currents (A) to hold over the next period; 0 to go on, non-zero to stop the run. */
typedef int (*arm_controller_fn)(void *ctx, double t_s, const double *q, const double *qd,
                                 double *current_A);


typedef struct {
    arm_model_t m;
    uint32_t n;
    double h_s;
    uint32_t update_steps;      /* steps between evaluations of M(q) and the bias */
    uint32_t to_update;         /* steps left until the next evaluation */
    arm_drive_t drive[ARM_MAX_JOINTS];
    /* per axis, constant for h (header comment) */
    double e_d[ARM_MAX_JOINTS], e_v[ARM_MAX_JOINTS], ke0[ARM_MAX_JOINTS], ke1[ARM_MAX_JOINTS];
    double lrh[ARM_MAX_JOINTS], beta[ARM_MAX_JOINTS], Dw[ARM_MAX_JOINTS];
    double inv_R[ARM_MAX_JOINTS], ke_2R[ARM_MAX_JOINTS], cw[ARM_MAX_JOINTS], J_h[ARM_MAX_JOINTS];
    /* held between evaluations */
    double hG[ARM_MAX_JOINTS][ARM_MAX_JOINTS];    /* h (M_m - h D)^{-1} */
    double load[ARM_MAX_JOINTS];                  /* l, motor side, N m */
    double load_eval[ARM_MAX_JOINTS];             /* l at the last evaluation */
    double load_rate[ARM_MAX_JOINTS];             /* dl/dt from the last two evaluations */
    double load_step[ARM_MAX_JOINTS];             /* load_rate * h: l's change per step */
    int have_load;                                /* an earlier evaluation exists for load_rate */
    /* shafts held at rest by friction (bit k), and the step matrices with them held:
     * dw = Geff (y - f),  f_S = Cs (y - f)   (f = 0 on S; arm.c: project) */
    uint32_t stuck;
    uint32_t proj_mask;                           /* the set Geff, Cs were made for */
    int proj_valid;
    double Geff[ARM_MAX_JOINTS][ARM_MAX_JOINTS];
    double Cs[ARM_MAX_JOINTS][ARM_MAX_JOINTS];
    double f_ext[6];                              /* end-effector wrench, base frame */
    uint64_t events;                              /* steps that took the friction event path */
    uint64_t steps;                               /* steps taken since init */
    arm_hand_t hand;                              /* the virtual hand, when hand.active */
} arm_plant_t;

/* Set up the coupled plant over the axes' motor plants (their J = rotor + gearbox, not the arm),
 * at rest at the axes' present motor angles.  update_steps >= 1.  0, or -1 if not usable. */
int arm_plant_init(arm_plant_t *ap, const arm_params_t *p, const arm_drive_t *drive,
                   const plant_t *axes, uint32_t update_steps);
/* arm_plant_init on the heap, for a board of n_axes axes: NULL if the arm does not fit them. */
arm_plant_t *arm_plant_new(const arm_params_t *p, const arm_drive_t *drive, const plant_t *axes,
                           uint32_t n_axes, uint32_t update_steps);
/* One step h of all axes with terminal voltages V[k]; updates the plants' state and count. */
void arm_plant_step(arm_plant_t *ap, plant_t *axes, const double *V);
/* Joint positions and rates from the motor states. */
void arm_plant_joints(const arm_plant_t *ap, const plant_t *axes, double *q, double *qd);
/* The external wrench on the end effector from now on (re-evaluates the arm terms at once); while
 * a hand holds the arm its force replaces the wrench's at the next evaluation. */
void arm_plant_set_wrench(arm_plant_t *ap, const plant_t *axes, const double f_ext[6]);
/* The hand is attached (hand time 0; it holds on start_s later); log: log_cap rows of
 * ARM_HAND_LOG_COLUMNS (NULL for none), owned by the caller while the hand holds on.  0, or -1
 * for parameters that are not usable (nothing changes then). */
int arm_plant_attach_hand(arm_plant_t *ap, const plant_t *axes, const arm_hand_params_t *p,
                          double *log, uint32_t log_cap);
/* The hand lets go: no wrench from now on. */
void arm_plant_release_hand(arm_plant_t *ap, const plant_t *axes);

/* ---- for tests and tools (ctypes) ---- */
int sim_arm_inverse_dynamics(const arm_params_t *p, const double *q, const double *qd,
                             const double *qdd, const double *f_ext, double *tau);
int sim_arm_mass_matrix(const arm_params_t *p, const double *q, double *M);
/* Mean wall time (ns) of one evaluation of the arm terms (kinematics + M + bias) at q, qd. */
double sim_arm_bench_eval_ns(const arm_params_t *p, const double *q, const double *qd, uint32_t n);

/* A bare arm plant (no firmware) on n motor plants, for tests: NULL if not usable. */
typedef struct sim_arm_plant sim_arm_plant_t;
sim_arm_plant_t *sim_arm_plant_new(const arm_params_t *p, const arm_drive_t *drive,
                                   const plant_params_t *motors, double h_s, uint32_t update_steps,
                                   const double *q0);
void sim_arm_plant_free(sim_arm_plant_t *s);
void sim_arm_plant_set_wrench(sim_arm_plant_t *s, const double *f_ext);
/* steps steps at voltages V[n]; after each step k, q and qd (joint) go to q_out[k n + j],
 * qd_out[k n + j] and the currents to i_out (arrays may be NULL). */
void sim_arm_plant_run(sim_arm_plant_t *s, const double *V, uint32_t steps, double *q_out,
                       double *qd_out, double *i_out);
uint64_t sim_arm_plant_events(const sim_arm_plant_t *s);
/* The plant's time since it was made, s. */
double sim_arm_plant_time_s(const sim_arm_plant_t *s);
int sim_arm_plant_attach_hand(sim_arm_plant_t *s, const arm_hand_params_t *p, double *log,
                              uint32_t log_cap);
/* Rows the hand has logged so far (0 without a hand). */
uint32_t sim_arm_plant_hand_log_rows(const sim_arm_plant_t *s);
/* The plant under a controller: every period_steps steps ctrl(ctx, t, q, qd, i*) sets the motor
 * current set-points, which an ideal current drive holds: at each step the terminal voltage that
 * brings the current to i* at the step's end (the current's exact update with w held at w0),
 *     V = (i* - d i0 + (ke0 + ke1) w0) / e,        clamped to +-v_supply_V.
 * (The firmware's current loop takes about two 1 ms ticks to do the same, docs/current-mode.md.)
 * Before each controller call, period k's q, qd, currents and the last step's voltages go to
 * row k of q_out, qd_out, i_out, V_out (n each; NULL for none); energy_J[n] (NULL for none) gets
 * each motor's electrical energy Int V i dt added.  Runs `periods` periods or until ctrl returns
 * non-zero; returns the periods completed. */
uint32_t sim_arm_plant_run_controlled(sim_arm_plant_t *s, double v_supply_V,
                                      arm_controller_fn ctrl, void *ctx, uint32_t period_steps,
                                      uint32_t periods, double *q_out, double *qd_out,
                                      double *i_out, double *V_out, double *energy_J);

#endif
