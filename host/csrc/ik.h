/* ik.h -- numerical inverse kinematics of a serial chain (host code, doubles): the
 * Levenberg-Marquardt loop of host/arm/ik.py solve_numerical, one target at a time.
 *
 * Kinematics as motor_models/kinematics.py (motor_models/csrc/dh.h): standard or Craig's modified
 * DH, revolute or prismatic joints, then the fixed tool transform.  Geometric Jacobian,
 * base-frame components.
 *
 * A step (Sugihara, IEEE T-RO 27(5), 2011, with the weight HB_IK_E_WEIGHT on E):
 *     (J^T J + (w E + damping) I) dq = J^T e,   E = |e|^2 / 2
 * solved by Cholesky (the matrix is symmetric positive definite for w E + damping > 0), then
 * q + dq is clipped into the joint limits.  e is the position error (m) for a position target,
 * position and rotation vector log(R_goal R^T) (m, rad) for a pose.
 */
#ifndef HOST_IK_H
#define HOST_IK_H

#include <stdint.h>

#include "dh.h"

#define HB_IK_MAX_JOINTS 32
/* Random starts tried side by side when a target's first start fails. */
#define HB_IK_RESTART_WIDTH 4
/* A first start not converged after this many steps (most converge in under 15 on the 6-DOF
 * arms) gets HB_IK_RESTART_WIDTH random siblings at once, while it keeps running. */
#define HB_IK_SLOW_STEPS 20
/* The weight on E in the damping: 1 (Sugihara) takes ~50 % more steps on the 6-DOF arms. */
#define HB_IK_E_WEIGHT 0.1

typedef struct {
    int n;                              /* joints, 1..HB_IK_MAX_JOINTS */
    int modified;                       /* 0: standard DH, 1: Craig's modified DH */
    dh_link_t link[HB_IK_MAX_JOINTS];
    double q_min[HB_IK_MAX_JOINTS];     /* rad or m; -inf when unlimited */
    double q_max[HB_IK_MAX_JOINTS];     /* +inf when unlimited */
    double tool[3][4];                  /* frame n -> end effector, the top three rows */
} hb_ik_chain_t;

typedef struct {
    int pose;           /* 1: the goal is a pose (4 x 4, row major), 0: a position (3) */
    int seeds;          /* starts in all per target, the first one included */
    int max_iter;       /* LM steps per start */
    double tol;         /* converged when |e| < tol */
    double damping;     /* added to w E on the diagonal */
    uint64_t seed;      /* of the random starts, mixed with the goal's bits per target */
} hb_ik_options_t;

typedef struct {
    int success;
    int iterations;     /* LM steps over all starts */
    double error;       /* |e| of q: of the converged start, else the smallest of the end points */
} hb_ik_result_t;

/* Solves one target from q0 (n values): q_out (n values, revolute joints wrapped into
 * [min, min + 2 pi), or (-pi, pi] when unlimited) and the result. */
hb_ik_result_t hb_ik_solve(const hb_ik_chain_t *chain, const hb_ik_options_t *opt,
                           const double *goal, const double *q0, double *q_out);

#endif
