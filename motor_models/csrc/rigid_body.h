/* rigid_body.h -- kinematics and rigid-body dynamics of a serial arm (n <= ARM_MAX_JOINTS), for
 * the host-side C (doubles): the arm plant (sim_device/csrc/arm.h) and the host's impedance
 * controller (host/csrc/impedance.h) evaluate the same model.
 *
 * The same model and symbols as motor_models/dynamics.py (seed 000/001 eq. 4):
 *     M(q) qdd + C(q, qd) qd + G(q) = tau_joint + J(q)^T f_ext
 * computed in base-frame coordinates with moments about the base origin (no frame-to-frame
 * rotations): arm_rnea is the recursive Newton-Euler algorithm of dynamics.py, arm_crba the
 * composite-rigid-body algorithm.  Standard or Craig's modified DH (motor_models/csrc/dh.h).
 */
#ifndef MOTOR_MODELS_RIGID_BODY_H
#define MOTOR_MODELS_RIGID_BODY_H

#include <stdint.h>

#include "dh.h"

#define ARM_MAX_JOINTS 6

typedef struct {
    uint32_t n;                 /* joints, 1..ARM_MAX_JOINTS */
    uint32_t modified;          /* 0: standard DH (joint i on z_{i-1}), 1: Craig (joint i on z_i) */
    double a[ARM_MAX_JOINTS];
    double alpha[ARM_MAX_JOINTS];
    double d[ARM_MAX_JOINTS];
    double theta_offset[ARM_MAX_JOINTS];
    uint32_t prismatic[ARM_MAX_JOINTS];
    double mass_kg[ARM_MAX_JOINTS];
    double com_m[ARM_MAX_JOINTS][3];              /* in frame i */
    double inertia_kg_m2[ARM_MAX_JOINTS][3][3];   /* about the centre of mass, frame i axes */
    double tool[4][4];                            /* frame n -> end effector */
    double gravity_m_s2[3];                       /* base frame */
} arm_params_t;

/* Kinematics at q, base frame: the joint axes z, o (per convention), centres of mass c, link
 * inertias about their centres in base axes, end-effector point. */
typedef struct {
    double z[ARM_MAX_JOINTS][3];
    double o[ARM_MAX_JOINTS][3];
    double c[ARM_MAX_JOINTS][3];
    double I[ARM_MAX_JOINTS][3][3];
    double p_e[3];
} arm_kin_t;

/* The parameters with cos/sin alpha cached (the kinematics need them at every evaluation). */
enum { INERTIA_ZERO, INERTIA_DIAGONAL, INERTIA_FULL };

typedef struct {
    arm_params_t p;
    dh_link_t link[ARM_MAX_JOINTS]; /* p's DH rows for dh_advance (motor_models/csrc/dh.h) */
    int inertia_kind[ARM_MAX_JOINTS]; /* INERTIA_*: the work rotating Ic into base axes needs */
} arm_model_t;

/* 0, or -1 if the parameters are not usable (n out of range, negative or non-finite mass). */
int arm_model_init(arm_model_t *m, const arm_params_t *p);
void arm_kinematics(const arm_model_t *m, const double *q, arm_kin_t *k);

/* tau = M qdd + C qd + G - J^T f_ext (f_ext = [F; moment] at the end effector, base frame; NULL
 * for none; qdd NULL for 0), with gravity g (base frame). */
void arm_rnea(const arm_model_t *m, const arm_kin_t *k, const double *qd, const double *qdd,
              const double *f_ext, const double g[3], double *tau);
/* M(q), n x n. */
void arm_crba(const arm_model_t *m, const arm_kin_t *k, double M[ARM_MAX_JOINTS][ARM_MAX_JOINTS]);
/* The linear rows of the geometric Jacobian at the end effector, Jv (3 x n):
 * revolute column z_i x (p_e - o_i), prismatic column z_i (motor_models/kinematics.py). */
void arm_jacobian_position(const arm_model_t *m, const arm_kin_t *k,
                           double Jv[3][ARM_MAX_JOINTS]);

#endif
