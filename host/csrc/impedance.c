/* impedance.c -- the impedance controller's step (seed 001 eq. 12-15); see impedance.h. */
#include "impedance.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define N_MAX ARM_MAX_JOINTS

static int finite_nonneg(double v)
{
    return isfinite(v) && v >= 0.0;
}

int hb_imp_init(hb_imp_t *c, const hb_imp_params_t *p)
{
    memset(c, 0, sizeof *c);
    if (arm_model_init(&c->model, &p->arm) != 0) {
        return -1;
    }
    for (uint32_t k = 0; k < p->arm.n; k++) {
        if (!(p->ratio[k] > 0.0 && p->efficiency[k] > 0.0 && p->efficiency[k] <= 1.0 &&
              p->kt_Nm_A[k] > 0.0 && p->current_limit_A[k] > 0.0 &&
              finite_nonneg(p->tau_c_Nm[k]) && finite_nonneg(p->j_motor_kg_m2[k]))) {
            return -1;
        }
    }
    if (!(finite_nonneg(p->k_N_m) && finite_nonneg(p->b_N_s_m) && finite_nonneg(p->i_N_m_s) &&
          finite_nonneg(p->integral_force_N) &&
          finite_nonneg(p->friction_share) && p->friction_share <= 1.0 &&
          p->friction_speed_rad_s > 0.0 && finite_nonneg(p->assist) &&
          ((p->assist == 0.0 && p->friction_share == 0.0) ||
           (p->observer_gain_1_s > 0.0 && isfinite(p->observer_gain_1_s))) &&
          finite_nonneg(p->singular_w0) && finite_nonneg(p->singular_torque_Nm) &&
          finite_nonneg(p->singular_damping_Nm_s))) {
        return -1;
    }
    c->p = *p;
    c->n = p->arm.n;
    return 0;
}

hb_imp_t *hb_imp_new(const hb_imp_params_t *p)
{
    hb_imp_t *c = malloc(sizeof *c);
    if (c != NULL && hb_imp_init(c, p) != 0) {
        free(c);
        c = NULL;
    }
    return c;
}

void hb_imp_free(hb_imp_t *c)
{
    free(c);
}

void hb_imp_output(const hb_imp_t *c, hb_imp_out_t *out)
{
    memset(out, 0, sizeof *out);
    memcpy(out->x, c->x, sizeof out->x);
    memcpy(out->xdot, c->xdot, sizeof out->xdot);
    memcpy(out->e, c->e, sizeof out->e);
    memcpy(out->F, c->F, sizeof out->F);
    memcpy(out->integral, c->integral, sizeof out->integral);
    memcpy(out->external_Nm, c->r, c->n * sizeof *out->external_Nm);
    memcpy(out->singular_Nm, c->tau_singular_Nm, c->n * sizeof *out->singular_Nm);
    memcpy(out->tau_Nm, c->tau_Nm, c->n * sizeof *out->tau_Nm);
    memcpy(out->current_A, c->current_A, c->n * sizeof *out->current_A);
    out->manipulability = c->manipulability;
    out->objective_m2_s = c->objective_m2_s;
    out->saturated = c->saturated;
    out->steps = c->steps;
    out->saturated_steps = c->saturated_steps;
}

void hb_imp_reset(hb_imp_t *c)
{
    c->started = 0;
    c->objective_m2_s = 0.0;
    c->saturated = 0;
    c->steps = c->saturated_steps = 0;
    memset(c->integral, 0, sizeof c->integral);
    memset(c->r, 0, sizeof c->r);
}

void hb_imp_set_gains(hb_imp_t *c, double k_N_m, double b_N_s_m, double i_N_m_s)
{
    c->p.k_N_m = k_N_m;
    c->p.b_N_s_m = b_N_s_m;
    c->p.i_N_m_s = i_N_m_s;
}

/* sqrt(det(J J^T)) of the 3 x n linear Jacobian (Yoshikawa's manipulability). */
static double manipulability(uint32_t n, const double Jv[3][N_MAX])
{
    double A[3][3];
    for (int r = 0; r < 3; r++) {
        for (int s = 0; s < 3; s++) {
            double v = 0.0;
            for (uint32_t j = 0; j < n; j++) {
                v += Jv[r][j] * Jv[s][j];
            }
            A[r][s] = v;
        }
    }
    double det = A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1]) -
                 A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0]) +
                 A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]);
    return det > 0.0 ? sqrt(det) : 0.0;
}

static double manipulability_at(const hb_imp_t *c, const double *q)
{
    arm_kin_t kin;
    double Jv[3][N_MAX];
    arm_kinematics(&c->model, q, &kin);
    arm_jacobian_position(&c->model, &kin, Jv);
    return manipulability(c->n, Jv);
}

/* tau_s = (1 - w / w0) (K_s grad_q(w) / w0 - D_s (g . q') g), g = grad_q(w) / |grad_q(w)|,
 * below w0 (impedance.h), 0 above. */
static void singularity_barrier(const hb_imp_t *c, const double *q, const double *qd,
                                double *tau_s)
{
    const hb_imp_params_t *p = &c->p;
    const double h = 1e-6;
    memset(tau_s, 0, c->n * sizeof *tau_s);
    if (!(p->singular_w0 > 0.0 && p->singular_torque_Nm > 0.0 &&
          c->manipulability < p->singular_w0)) {
        return;
    }
    double qq[N_MAX];
    memcpy(qq, q, c->n * sizeof *qq);
    double grad[N_MAX], norm2 = 0.0, along = 0.0;
    for (uint32_t j = 0; j < c->n; j++) {
        qq[j] = q[j] + h;
        double wp = manipulability_at(c, qq);
        qq[j] = q[j] - h;
        double wm = manipulability_at(c, qq);
        qq[j] = q[j];
        grad[j] = (wp - wm) / (2.0 * h);
        norm2 += grad[j] * grad[j];
        along += grad[j] * qd[j];
    }
    double depth = 1.0 - c->manipulability / p->singular_w0;
    double damp = norm2 > 0.0 ? p->singular_damping_Nm_s * along / norm2 : 0.0;
    for (uint32_t j = 0; j < c->n; j++) {
        tau_s[j] = depth * (p->singular_torque_Nm / p->singular_w0 - damp) * grad[j];
    }
}

/* h_k of impedance.h: the share of joint j's Coulomb friction that the external torque r_Nm
 * (the observer's estimate, either way) matches. */
static double pushed_share(const hb_imp_params_t *p, uint32_t j, double r_Nm)
{
    double friction_Nm = p->efficiency[j] * p->ratio[j] * p->tau_c_Nm[j];
    return friction_Nm > 0.0 ? fmin(1.0, fabs(r_Nm) / friction_Nm) : 1.0;
}

/* The momentum observer's r at this step (impedance.h); g is G(q). */
static void observe(hb_imp_t *c, const arm_kin_t *kin, const double *qd, const double *g,
                    double dt)
{
    const hb_imp_params_t *p = &c->p;
    const uint32_t n = c->n;
    static const double no_gravity[3] = {0.0, 0.0, 0.0};
    double M[N_MAX][N_MAX], mom[N_MAX], cqd[N_MAX];
    arm_crba(&c->model, kin, M);
    for (uint32_t j = 0; j < n; j++) {
        M[j][j] += p->efficiency[j] * p->ratio[j] * p->ratio[j] * p->j_motor_kg_m2[j];
    }
    arm_rnea(&c->model, kin, qd, NULL, NULL, no_gravity, cqd);
    for (uint32_t i = 0; i < n; i++) {
        mom[i] = 0.0;
        for (uint32_t j = 0; j < n; j++) {
            mom[i] += M[i][j] * qd[j];
        }
    }
    if (!c->started) {
        memcpy(c->p0, mom, sizeof c->p0);
        memset(c->obs_sum, 0, sizeof c->obs_sum);
        memset(c->r, 0, sizeof c->r);
    } else if (dt > 0.0) {
        for (uint32_t i = 0; i < n; i++) {
            double mdot_qd = 0.0;
            for (uint32_t j = 0; j < n; j++) {
                mdot_qd += (M[i][j] - c->M_prev[i][j]) / dt * qd[j];
            }
            double beta = g[i] + cqd[i] - mdot_qd;
            c->obs_sum[i] += (c->tau_act_prev[i] - beta + c->r[i]) * dt;
            c->r[i] = p->observer_gain_1_s * (mom[i] - c->p0[i] - c->obs_sum[i]);
        }
    }
    memcpy(c->M_prev, M, sizeof c->M_prev);
}

void hb_imp_step(hb_imp_t *c, double t_s, const double *q, const double *qd, const double *x_d,
                 const double *xd_d, const double *tau_ff, double *current_A)
{
    const hb_imp_params_t *p = &c->p;
    const uint32_t n = c->n;
    double dt = c->started ? t_s - c->t_prev : 0.0;
    if (!(dt > 0.0)) {
        dt = 0.0; /* the first step, or time that did not advance: no integral, no differences */
    }
    arm_kin_t kin;
    arm_kinematics(&c->model, q, &kin);
    double Jv[3][N_MAX];
    arm_jacobian_position(&c->model, &kin, Jv);
    c->manipulability = manipulability(n, Jv);

    /* e = x_d - x, xdot = J q' (eq. 12-14) */
    for (int r = 0; r < 3; r++) {
        double v = 0.0;
        for (uint32_t j = 0; j < n; j++) {
            v += Jv[r][j] * qd[j];
        }
        c->x[r] = kin.p_e[r];
        c->xdot[r] = v;
        c->e[r] = x_d[r] - kin.p_e[r];
    }
    /* I[k] = I[k-1] + e[k] dt, held while a current was clamped; |i I| bounded */
    double e2 = 0.0;
    for (int r = 0; r < 3; r++) {
        e2 += c->e[r] * c->e[r];
        if (!c->saturated) {
            c->integral[r] += c->e[r] * dt;
        }
        if (p->integral_force_N > 0.0 && p->i_N_m_s > 0.0) {
            double lim = p->integral_force_N / p->i_N_m_s;
            c->integral[r] = fmin(lim, fmax(-lim, c->integral[r]));
        }
        /* F = k e + b (xdot_d - xdot) + i Int(e) dt   (eq. 12) */
        c->F[r] = p->k_N_m * c->e[r] + p->b_N_s_m * (xd_d[r] - c->xdot[r]) +
                  p->i_N_m_s * c->integral[r];
    }
    c->objective_m2_s += e2 * dt; /* eq. 20 */

    /* tau = J^T F (eq. 15) + G(q) + tau_ff (+ alpha r + tau_s: hand guiding) */
    double g[N_MAX] = {0.0}, tau_dyn[N_MAX] = {0.0};
    if (p->gravity || p->assist > 0.0 || p->friction_share > 0.0) {
        double zero[N_MAX] = {0.0};
        arm_rnea(&c->model, &kin, zero, NULL, NULL, p->arm.gravity_m_s2, g);
    }
    if (p->assist > 0.0 || p->friction_share > 0.0) {
        observe(c, &kin, qd, g, dt);
    }
    singularity_barrier(c, q, qd, c->tau_singular_Nm);
    for (uint32_t j = 0; j < n; j++) {
        tau_dyn[j] = (p->gravity ? g[j] : 0.0) + p->assist * c->r[j] + c->tau_singular_Nm[j];
    }
    uint32_t saturated = 0;
    for (uint32_t j = 0; j < n; j++) {
        double tau = Jv[0][j] * c->F[0] + Jv[1][j] * c->F[1] + Jv[2][j] * c->F[2] + tau_dyn[j] +
                     (tau_ff ? tau_ff[j] : 0.0);
        c->tau_Nm[j] = tau;
        double turning = tanh(p->ratio[j] * qd[j] / p->friction_speed_rad_s);
        double tau_m = tau / (p->efficiency[j] * p->ratio[j]) +
                       p->friction_share * pushed_share(p, j, c->r[j]) *
                           p->tau_c_Nm[j] * turning;
        double i = tau_m / p->kt_Nm_A[j], lim = p->current_limit_A[j];
        if (i > lim || i < -lim) {
            i = i > lim ? lim : -lim;
            saturated |= 1u << j;
        }
        c->current_A[j] = current_A[j] = i;
        /* what the drive applies at the joint, as the observer models it */
        c->tau_act_prev[j] =
            p->efficiency[j] * p->ratio[j] * (p->kt_Nm_A[j] * i - p->tau_c_Nm[j] * turning);
    }
    c->saturated = saturated;
    c->steps++;
    c->saturated_steps += saturated != 0;
    c->t_prev = t_s;
    c->started = 1;
}

/* ---- the model-only loop's controller ---- */

static int diverged(hb_imp_run_t *r, int reason, uint32_t joint)
{
    r->reason = reason;
    r->joint = joint;
    return reason;
}

int hb_imp_guard_state(hb_imp_run_t *r, const double *q, const double *qd)
{
    const hb_imp_t *c = r->c;
    for (uint32_t j = 0; j < c->n; j++) {
        if (!isfinite(q[j]) || !isfinite(qd[j])) {
            return diverged(r, HB_IMP_DIVERGED_NOT_FINITE, j);
        }
        if (q[j] < r->q_min[j] || q[j] > r->q_max[j]) {
            return diverged(r, HB_IMP_DIVERGED_JOINT_LIMIT, j);
        }
        if (fabs(qd[j] * c->p.ratio[j]) > r->speed_limit_rad_s[j]) {
            return diverged(r, HB_IMP_DIVERGED_SPEED, j);
        }
    }
    return HB_IMP_RUNNING;
}

int hb_imp_guard_currents(hb_imp_run_t *r, double t_s, const double *current_A)
{
    const hb_imp_t *c = r->c;
    for (uint32_t j = 0; j < c->n; j++) {
        if (!isfinite(current_A[j])) {
            return diverged(r, HB_IMP_DIVERGED_NOT_FINITE, j);
        }
        if (!(c->saturated & (1u << j))) {
            continue;
        }
        int sign = current_A[j] > 0.0 ? 1 : -1;
        if (sign == -r->clamp_sign[j]) { /* clamped at the other end than last time */
            if (r->chatter_since_s[j] < 0.0 || t_s - r->last_flip_s[j] > HB_IMP_FLIP_GAP_S) {
                r->chatter_since_s[j] = t_s;
            }
            r->last_flip_s[j] = t_s;
            if (t_s - r->chatter_since_s[j] > r->chatter_limit_s) {
                return diverged(r, HB_IMP_DIVERGED_CHATTER, j);
            }
        }
        r->clamp_sign[j] = sign;
    }
    return HB_IMP_RUNNING;
}

int hb_imp_controller(void *ctx, double t_s, const double *q, const double *qd, double *current_A)
{
    hb_imp_run_t *r = ctx;
    hb_imp_t *c = r->c;
    uint32_t k = r->k < r->samples ? r->k : r->samples - 1; /* past the end: hold the last */
    int reason = hb_imp_guard_state(r, q, qd);
    if (reason != HB_IMP_RUNNING) {
        return reason;
    }
    hb_imp_step(c, t_s, q, qd, &r->x_d[3 * k], &r->xd_d[3 * k],
                r->tau_ff ? &r->tau_ff[(size_t)c->n * k] : NULL, current_A);
    r->k++;
    return hb_imp_guard_currents(r, t_s, current_A);
}
