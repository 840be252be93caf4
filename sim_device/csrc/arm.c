/* arm.c -- the arm plant coupled to the motors (and the virtual hand); see arm.h.  The rigid-body
 * dynamics it evaluates are motor_models/csrc/rigid_body.c. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include "arm.h"

#include "spd.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define N_MAX ARM_MAX_JOINTS

/* ---- the coupled plant ---- */

/* A^{-1} of the SPD matrix A into inv, column by column from A's Cholesky factor (A is
 * overwritten).  0, or -1 if A is not positive definite. */
static int spd_inverse(uint32_t n, double A[N_MAX][N_MAX], double inv[N_MAX][N_MAX])
{
    if (!spd_cholesky((int)n, N_MAX, &A[0][0])) {
        return -1;
    }
    for (uint32_t c = 0; c < n; c++) {
        double e[N_MAX] = {0.0}, x[N_MAX];
        e[c] = 1.0;
        spd_solve((int)n, N_MAX, &A[0][0], e, x);
        for (uint32_t i = 0; i < n; i++) {
            inv[i][c] = x[i];
        }
    }
    return 0;
}

static void joints_of(const arm_plant_t *ap, const plant_t *axes, double *q, double *qd)
{
    for (uint32_t k = 0; k < ap->n; k++) {
        q[k] = (axes[k].theta_rad - ap->drive[k].theta_zero_rad) / ap->drive[k].ratio;
        qd[k] = axes[k].omega_rad_s / ap->drive[k].ratio;
    }
}

/* ---- the virtual hand (arm.h) ---- */

void arm_hand_target(const arm_hand_t *h, double t_s, double x[3], double v[3])
{
    const arm_hand_params_t *p = &h->p;
    const double *from = h->grasp_m;
    double t = t_s - p->start_s;
    for (uint32_t k = 0; k < p->n_points; k++) {
        const double *to = p->xyz_m[k];
        if (t < p->move_s[k]) {
            /* minimum jerk: s = 10 tm^3 - 15 tm^4 + 6 tm^5 */
            double tm = t > 0.0 ? t / p->move_s[k] : 0.0;
            double s = tm * tm * tm * (10.0 - 15.0 * tm + 6.0 * tm * tm);
            double ds = t > 0.0 ? 30.0 * tm * tm * (1.0 - tm) * (1.0 - tm) / p->move_s[k] : 0.0;
            for (int r = 0; r < 3; r++) {
                x[r] = from[r] + (to[r] - from[r]) * s;
                v[r] = (to[r] - from[r]) * ds;
            }
            return;
        }
        t -= p->move_s[k] + p->rest_s[k];
        from = to;
        if (t < 0.0) {
            break; /* resting at point k */
        }
    }
    for (int r = 0; r < 3; r++) {
        x[r] = from[r];
        v[r] = 0.0;
    }
}

/* The hand's force at the present state into ap->f_ext, and its log row. */
static void hand_update(arm_plant_t *ap, const arm_kin_t *k, const double *qd)
{
    arm_hand_t *h = &ap->hand;
    double t = (double)(ap->steps - h->start_step) * ap->h_s;
    if (!h->holding) {
        if (t < h->p.start_s) {
            memset(ap->f_ext, 0, sizeof ap->f_ext); /* not holding the arm yet */
            return;
        }
        memcpy(h->grasp_m, k->p_e, sizeof h->grasp_m);
        h->holding = 1;
    }
    double Jv[3][N_MAX];
    arm_jacobian_position(&ap->m, k, Jv);
    arm_hand_target(h, t, h->target_m, h->target_m_s);
    for (int r = 0; r < 3; r++) {
        double v = 0.0;
        for (uint32_t j = 0; j < ap->n; j++) {
            v += Jv[r][j] * qd[j];
        }
        h->ee_m[r] = k->p_e[r];
        /* F = k_h (x_h - x_e) + b_h (xdot_h - xdot_e) */
        h->force_N[r] = h->p.stiffness_N_m * (h->target_m[r] - k->p_e[r]) +
                        h->p.damping_N_s_m * (h->target_m_s[r] - v);
        ap->f_ext[r] = h->force_N[r];
        ap->f_ext[3 + r] = 0.0;
    }
    if (h->log != NULL && h->log_len < h->log_cap) {
        double *row = &h->log[(size_t)h->log_len * ARM_HAND_LOG_COLUMNS];
        row[0] = t;
        for (int r = 0; r < 3; r++) {
            row[1 + r] = h->target_m[r];
            row[4 + r] = h->ee_m[r];
            row[7 + r] = h->force_N[r];
        }
        h->log_len++;
    }
}

/* M(q) and the bias at the present state -> hG and l (arm.h). */
static int evaluate(arm_plant_t *ap, const plant_t *axes)
{
    uint32_t n = ap->n;
    double q[N_MAX], qd[N_MAX], bias[N_MAX], M[N_MAX][N_MAX];
    joints_of(ap, axes, q, qd);
    arm_kin_t k;
    arm_kinematics(&ap->m, q, &k);
    arm_crba(&ap->m, &k, M);
    if (ap->hand.active) {
        hand_update(ap, &k, qd);
    }
    arm_rnea(&ap->m, &k, qd, NULL, ap->f_ext, ap->m.p.gravity_m_s2, bias);
    double H = ap->h_s * ap->update_steps;
    for (uint32_t i = 0; i < n; i++) {
        const arm_drive_t *di = &ap->drive[i];
        double l = bias[i] / (di->efficiency * di->ratio);
        ap->load_rate[i] = ap->have_load ? (l - ap->load_eval[i]) / H : 0.0;
        ap->load_step[i] = ap->load_rate[i] * ap->h_s;
        ap->load_eval[i] = ap->load[i] = l;
        /* K = diag(eta) (M_m - h D) = diag(eta (J - h D)) + U M U, symmetric positive definite */
        for (uint32_t j = 0; j < n; j++) {
            M[i][j] /= di->ratio * ap->drive[j].ratio;
        }
        M[i][i] += di->efficiency * (axes[i].p.J_kg_m2 - ap->h_s * ap->Dw[i]);
    }
    ap->have_load = 1;
    ap->proj_valid = 0;
    double inv[N_MAX][N_MAX];
    if (spd_inverse(n, M, inv) != 0) {
        return -1;
    }
    for (uint32_t i = 0; i < n; i++) { /* G = K^{-1} diag(eta) */
        for (uint32_t j = 0; j < n; j++) {
            ap->hG[i][j] = ap->h_s * inv[i][j] * ap->drive[j].efficiency;
        }
    }
    return 0;
}

int arm_plant_init(arm_plant_t *ap, const arm_params_t *p, const arm_drive_t *drive,
                   const plant_t *axes, uint32_t update_steps)
{
    memset(ap, 0, sizeof *ap);
    if (arm_model_init(&ap->m, p) != 0 || update_steps < 1) {
        return -1;
    }
    ap->n = p->n;
    ap->h_s = axes[0].h_s;
    ap->update_steps = update_steps;
    for (uint32_t k = 0; k < ap->n; k++) {
        const plant_params_t *m = &axes[k].p;
        const arm_drive_t *dk = &drive[k];
        if (!(dk->ratio > 0.0 && dk->efficiency > 0.0 && dk->efficiency <= 1.0 &&
              isfinite(dk->theta_zero_rad)) || axes[k].h_s != ap->h_s) {
            return -1;
        }
        ap->drive[k] = *dk;
        double h = ap->h_s, a = m->R_ohm / m->L_H, d = exp(-a * h);
        double c1 = (1.0 - d) / a;                  /* int_0^h e^{-a (h - s)} ds */
        double c2 = 1.0 / a - (1.0 - d) / (a * a * h); /* int_0^h e^{-a (h - s)} s / h ds */
        ap->e_d[k] = d;
        ap->e_v[k] = (1.0 - d) / m->R_ohm;
        ap->ke0[k] = m->Ke_V_s_per_rad / m->L_H * (c1 - c2);
        ap->ke1[k] = m->Ke_V_s_per_rad / m->L_H * c2;
        ap->lrh[k] = m->L_H / (m->R_ohm * h);
        ap->beta[k] = -m->Ke_V_s_per_rad / (2.0 * m->R_ohm) + ap->lrh[k] * ap->ke1[k];
        ap->Dw[k] = m->Kt_Nm_per_A * ap->beta[k] - 0.5 * m->b_Nm_s_per_rad;
        /* the step's per-axis factors, divisions done once */
        ap->inv_R[k] = 1.0 / m->R_ohm;
        ap->ke_2R[k] = 0.5 * m->Ke_V_s_per_rad / m->R_ohm;
        ap->cw[k] = ap->Dw[k] - 0.5 * m->b_Nm_s_per_rad;
        ap->J_h[k] = m->J_kg_m2 / h;
    }
    ap->to_update = update_steps;
    return evaluate(ap, axes);
}

arm_plant_t *arm_plant_new(const arm_params_t *p, const arm_drive_t *drive, const plant_t *axes,
                           uint32_t n_axes, uint32_t update_steps)
{
    if (p->n != n_axes) {
        return NULL;
    }
    arm_plant_t *ap = malloc(sizeof *ap);
    if (ap != NULL && arm_plant_init(ap, p, drive, axes, update_steps) != 0) {
        free(ap);
        ap = NULL;
    }
    return ap;
}

void arm_plant_joints(const arm_plant_t *ap, const plant_t *axes, double *q, double *qd)
{
    joints_of(ap, axes, q, qd);
}

void arm_plant_set_wrench(arm_plant_t *ap, const plant_t *axes, const double f_ext[6])
{
    memcpy(ap->f_ext, f_ext, sizeof ap->f_ext);
    ap->have_load = 0; /* a jump, not a trend: no extrapolation across it */
    evaluate(ap, axes);
    ap->to_update = ap->update_steps;
}

static int hand_params_ok(const arm_hand_params_t *p)
{
    if (p->n_points < 1 || p->n_points > ARM_HAND_MAX_POINTS || !(p->start_s >= 0.0) ||
        !isfinite(p->start_s) || !(p->stiffness_N_m > 0.0) || !isfinite(p->stiffness_N_m) ||
        !(p->damping_N_s_m >= 0.0) || !isfinite(p->damping_N_s_m)) {
        return 0;
    }
    for (uint32_t k = 0; k < p->n_points; k++) {
        if (!(p->move_s[k] > 0.0) || !isfinite(p->move_s[k]) || !(p->rest_s[k] >= 0.0) ||
            !isfinite(p->rest_s[k]) || !isfinite(p->xyz_m[k][0]) || !isfinite(p->xyz_m[k][1]) ||
            !isfinite(p->xyz_m[k][2])) {
            return 0;
        }
    }
    return 1;
}

int arm_plant_attach_hand(arm_plant_t *ap, const plant_t *axes, const arm_hand_params_t *p,
                          double *log, uint32_t log_cap)
{
    if (!hand_params_ok(p)) {
        return -1;
    }
    arm_hand_t *h = &ap->hand;
    memset(h, 0, sizeof *h);
    h->p = *p;
    h->start_step = ap->steps;
    h->log = log;
    h->log_cap = log ? log_cap : 0;
    h->active = 1;
    ap->have_load = 0;
    evaluate(ap, axes);
    ap->to_update = ap->update_steps;
    return 0;
}

void arm_plant_release_hand(arm_plant_t *ap, const plant_t *axes)
{
    static const double none[6] = {0.0};
    ap->hand.active = 0;
    ap->hand.log = NULL;
    arm_plant_set_wrench(ap, axes, none);
}

static double sgn0(double v)
{
    return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0);
}

/* Solve the |S| x |S| system A x = b in place (Gaussian elimination, partial pivoting). */
static void small_solve(uint32_t m, double A[N_MAX][N_MAX], double *b)
{
    for (uint32_t c = 0; c < m; c++) {
        uint32_t piv = c;
        for (uint32_t r = c + 1; r < m; r++) {
            piv = fabs(A[r][c]) > fabs(A[piv][c]) ? r : piv;
        }
        if (piv != c) {
            for (uint32_t k = 0; k < m; k++) {
                double t = A[c][k];
                A[c][k] = A[piv][k];
                A[piv][k] = t;
            }
            double t = b[c];
            b[c] = b[piv];
            b[piv] = t;
        }
        for (uint32_t r = c + 1; r < m; r++) {
            double f = A[r][c] / A[c][c];
            for (uint32_t k = c; k < m; k++) {
                A[r][k] -= f * A[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    for (uint32_t c = m; c-- > 0;) {
        for (uint32_t k = c + 1; k < m; k++) {
            b[c] -= A[c][k] * b[k];
        }
        b[c] /= A[c][c];
    }
}

/* With the shafts of `mask` held (w1 = w0 = 0 there), the holding torques and the others' change:
 *     f_S = (hG_SS)^{-1} (hG b)_S = Cs b,   dw = hG b - hG_{:S} f_S = Geff b,   b = y - f. */
static void project(arm_plant_t *ap, uint32_t mask)
{
    uint32_t n = ap->n, idx[N_MAX], m = 0;
    ap->proj_mask = mask;
    ap->proj_valid = 1;
    if (mask == 0) {
        memcpy(ap->Geff, ap->hG, sizeof ap->Geff);
        return;
    }
    for (uint32_t k = 0; k < n; k++) {
        if (mask & (1u << k)) {
            idx[m++] = k;
        }
    }
    for (uint32_t col = 0; col < n; col++) {
        double A[N_MAX][N_MAX], x[N_MAX];
        for (uint32_t a = 0; a < m; a++) {
            x[a] = ap->hG[idx[a]][col];
            for (uint32_t b = 0; b < m; b++) {
                A[a][b] = ap->hG[idx[a]][idx[b]];
            }
        }
        small_solve(m, A, x);
        for (uint32_t a = 0; a < m; a++) {
            ap->Cs[a][col] = x[a];
        }
        for (uint32_t i = 0; i < n; i++) {
            double s = ap->hG[i][col];
            for (uint32_t a = 0; a < m; a++) {
                s -= ap->hG[i][idx[a]] * x[a];
            }
            ap->Geff[i][col] = (mask & (1u << i)) ? 0.0 : s;
        }
    }
}

/* The friction event step: shafts at rest or reversing within the step (set S) are held at w1 = 0
 * by the friction torques f_S that the coupled solve needs,
 *     (h G)_SS f_S = w0_S + (h G (y - f_free))_S,
 * a shaft whose |f| would exceed tau_c breaks away (friction tau_c against the direction it is
 * pushed), and a turning shaft that the others' release makes reverse joins S.  Returns dw. */
static void event_step(arm_plant_t *ap, const plant_t *axes, const double *y, double *f,
                       double *dw)
{
    uint32_t n = ap->n;
    int in_s[N_MAX] = {0};
    for (uint32_t k = 0; k < n; k++) {
        double w0 = axes[k].omega_rad_s, tc = axes[k].p.tau_c_Nm;
        if (tc > 0.0 && (w0 == 0.0 || (w0 + dw[k]) * w0 < 0.0)) {
            in_s[k] = 1;
        }
    }
    for (uint32_t round = 0; round <= 2 * n; round++) {
        uint32_t idx[N_MAX], m = 0;
        double base[N_MAX];
        for (uint32_t k = 0; k < n; k++) {
            if (in_s[k]) {
                idx[m++] = k;
                f[k] = 0.0;
            }
            base[k] = y[k] - f[k];
        }
        for (uint32_t i = 0; i < n; i++) {
            double s = 0.0;
            for (uint32_t j = 0; j < n; j++) {
                s += ap->hG[i][j] * base[j];
            }
            dw[i] = s;
        }
        double A[N_MAX][N_MAX], x[N_MAX];
        for (uint32_t a = 0; a < m; a++) {
            x[a] = axes[idx[a]].omega_rad_s + dw[idx[a]];
            for (uint32_t b = 0; b < m; b++) {
                A[a][b] = ap->hG[idx[a]][idx[b]];
            }
        }
        small_solve(m, A, x);
        for (uint32_t i = 0; i < n; i++) {
            for (uint32_t b = 0; b < m; b++) {
                dw[i] -= ap->hG[i][idx[b]] * x[b];
            }
        }
        /* the shaft pushed hardest beyond its friction breaks away first */
        int worst = -1;
        double worst_ratio = 1.0;
        for (uint32_t a = 0; a < m; a++) {
            double tc = axes[idx[a]].p.tau_c_Nm;
            f[idx[a]] = x[a];
            if (fabs(x[a]) > worst_ratio * tc) {
                worst_ratio = fabs(x[a]) / tc;
                worst = (int)idx[a];
            }
        }
        if (worst >= 0) {
            in_s[worst] = 0;
            f[worst] = axes[worst].p.tau_c_Nm * sgn0(f[worst]);
            continue;
        }
        int joined = 0;
        for (uint32_t k = 0; k < n; k++) {
            double w0 = axes[k].omega_rad_s;
            if (!in_s[k] && axes[k].p.tau_c_Nm > 0.0 && w0 != 0.0 && (w0 + dw[k]) * w0 < 0.0) {
                in_s[k] = joined = 1;
            }
        }
        if (!joined) {
            break;
        }
    }
    for (uint32_t k = 0; k < n; k++) {
        if (in_s[k]) {
            dw[k] = -axes[k].omega_rad_s; /* exactly at rest, not a rounding residue away */
        }
    }
}

/* The step for n joints; always inlined with a constant n (arm_plant_step), so that the loops over
 * the axes unroll: this is the board's hot path. */
static inline __attribute__((always_inline)) void step_n(arm_plant_t *ap, plant_t *axes,
                                                         const double *V, const uint32_t n)
{
    double A[N_MAX], alpha[N_MAX], y[N_MAX], f[N_MAX], dw[N_MAX];
    uint32_t mask = ap->stuck;
    int event = 0;
    #pragma GCC unroll 6
    for (uint32_t k = 0; k < n; k++) {
        const plant_t *pl = &axes[k];
        const plant_params_t *m = &pl->p;
        double w0 = pl->omega_rad_s, i0 = pl->i_A;
        /* i1 = d i0 + e V - ke0 w0 - ke1 w1 = A - ke1 w1;  ibar = alpha + beta w1 */
        A[k] = ap->e_d[k] * i0 + ap->e_v[k] * V[k] - ap->ke0[k] * w0;
        alpha[k] = ap->inv_R[k] * V[k] - ap->ke_2R[k] * w0 - ap->lrh[k] * (A[k] - i0);
        y[k] = m->Kt_Nm_per_A * alpha[k] + ap->cw[k] * w0 - ap->load[k];
        f[k] = m->tau_c_Nm * sgn0(w0);
        event |= m->tau_c_Nm > 0.0 && w0 == 0.0 && !(mask & (1u << k));
    }
    if (!ap->proj_valid || ap->proj_mask != mask) {
        project(ap, mask);
    }
    /* dw = h G (D w0 + r) with the held shafts' friction from the solve */
    uint32_t a = 0;
    #pragma GCC unroll 6
    for (uint32_t i = 0; i < n; i++) {
        double s = 0.0;
        #pragma GCC unroll 6
        for (uint32_t j = 0; j < n; j++) {
            s += ap->Geff[i][j] * (y[j] - f[j]);
        }
        dw[i] = s;
        double w0 = axes[i].omega_rad_s;
        if (mask & (1u << i)) {
            double x = 0.0;
            #pragma GCC unroll 6
            for (uint32_t j = 0; j < n; j++) {
                x += ap->Cs[a][j] * (y[j] - f[j]);
            }
            a++;
            event |= fabs(x) > axes[i].p.tau_c_Nm;
            f[i] = x;
        } else {
            event |= axes[i].p.tau_c_Nm > 0.0 && (w0 + s) * w0 < 0.0;
        }
    }
    if (event) {
        #pragma GCC unroll 6
        for (uint32_t k = 0; k < n; k++) {
            f[k] = axes[k].p.tau_c_Nm * sgn0(axes[k].omega_rad_s);
        }
        event_step(ap, axes, y, f, dw);
        ap->events++;
        mask = 0;
        #pragma GCC unroll 6
        for (uint32_t k = 0; k < n; k++) {
            if (axes[k].p.tau_c_Nm > 0.0 && axes[k].omega_rad_s + dw[k] == 0.0) {
                mask |= 1u << k;
            }
        }
        ap->stuck = mask;
    }
    #pragma GCC unroll 6
    for (uint32_t k = 0; k < n; k++) {
        plant_t *pl = &axes[k];
        const plant_params_t *m = &pl->p;
        double w0 = pl->omega_rad_s, w1 = w0 + dw[k];
        double x[3] = {A[k] - ap->ke1[k] * w1, w1, pl->theta_rad + 0.5 * ap->h_s * (w0 + w1)};
        double ibar = alpha[k] + ap->beta[k] * w1;
        /* the arm's torque at the motor shaft: what the motor's torque did not accelerate */
        pl->tau_load_Nm = m->Kt_Nm_per_A * ibar - 0.5 * m->b_Nm_s_per_rad * (w0 + w1) - f[k] -
                          ap->J_h[k] * dw[k];
        plant_store(pl, x);
        ap->load[k] += ap->load_step[k];
    }
}

void arm_plant_step(arm_plant_t *ap, plant_t *axes, const double *V)
{
    if (ap->to_update == 0) {
        evaluate(ap, axes);
        ap->to_update = ap->update_steps;
    }
    ap->to_update--;
    switch (ap->n) {
    case 1: step_n(ap, axes, V, 1); break;
    case 2: step_n(ap, axes, V, 2); break;
    case 3: step_n(ap, axes, V, 3); break;
    case 4: step_n(ap, axes, V, 4); break;
    case 5: step_n(ap, axes, V, 5); break;
    default: step_n(ap, axes, V, N_MAX); break;
    }
    ap->steps++;
}

/* ---- for tests and tools ---- */

int sim_arm_inverse_dynamics(const arm_params_t *p, const double *q, const double *qd,
                             const double *qdd, const double *f_ext, double *tau)
{
    arm_model_t m;
    if (arm_model_init(&m, p) != 0) {
        return -1;
    }
    arm_kin_t k;
    arm_kinematics(&m, q, &k);
    arm_rnea(&m, &k, qd, qdd, f_ext, p->gravity_m_s2, tau);
    return 0;
}

int sim_arm_mass_matrix(const arm_params_t *p, const double *q, double *M)
{
    arm_model_t m;
    if (arm_model_init(&m, p) != 0) {
        return -1;
    }
    arm_kin_t k;
    double Mf[N_MAX][N_MAX];
    arm_kinematics(&m, q, &k);
    arm_crba(&m, &k, Mf);
    for (uint32_t i = 0; i < p->n; i++) {
        for (uint32_t j = 0; j < p->n; j++) {
            M[i * p->n + j] = Mf[i][j];
        }
    }
    return 0;
}

double sim_arm_bench_eval_ns(const arm_params_t *p, const double *q, const double *qd, uint32_t n)
{
    arm_model_t m;
    if (n == 0 || arm_model_init(&m, p) != 0) {
        return 0.0;
    }
    double acc = 0.0, qq[N_MAX];
    memcpy(qq, q, p->n * sizeof *q);
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (uint32_t r = 0; r < n; r++) {
        arm_kin_t k;
        double M[N_MAX][N_MAX], tau[N_MAX];
        qq[0] += 1e-9; /* a new configuration each time: nothing to hoist out of the loop */
        arm_kinematics(&m, qq, &k);
        arm_crba(&m, &k, M);
        arm_rnea(&m, &k, qd, NULL, NULL, p->gravity_m_s2, tau);
        acc += M[0][0] + tau[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    volatile double sink = acc;
    (void)sink;
    return ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / n;
}

struct sim_arm_plant {
    arm_plant_t ap;
    plant_t axes[N_MAX];
};

sim_arm_plant_t *sim_arm_plant_new(const arm_params_t *p, const arm_drive_t *drive,
                                   const plant_params_t *motors, double h_s, uint32_t update_steps,
                                   const double *q0)
{
    if (p->n < 1 || p->n > N_MAX) {
        return NULL;
    }
    sim_arm_plant_t *s = calloc(1, sizeof *s);
    int ok = s != NULL;
    for (uint32_t k = 0; ok && k < p->n; k++) {
        ok = plant_init(&s->axes[k], &motors[k], h_s) == 0;
        if (ok) {
            double x[3] = {0.0, 0.0, drive[k].ratio * (q0 ? q0[k] : 0.0) + drive[k].theta_zero_rad};
            plant_store(&s->axes[k], x);
        }
    }
    if (!ok || arm_plant_init(&s->ap, p, drive, s->axes, update_steps) != 0) {
        free(s);
        return NULL;
    }
    return s;
}

void sim_arm_plant_free(sim_arm_plant_t *s)
{
    free(s);
}

void sim_arm_plant_set_wrench(sim_arm_plant_t *s, const double *f_ext)
{
    arm_plant_set_wrench(&s->ap, s->axes, f_ext);
}

void sim_arm_plant_run(sim_arm_plant_t *s, const double *V, uint32_t steps, double *q_out,
                       double *qd_out, double *i_out)
{
    uint32_t n = s->ap.n;
    for (uint32_t k = 0; k < steps; k++) {
        arm_plant_step(&s->ap, s->axes, V);
        double q[N_MAX], qd[N_MAX];
        joints_of(&s->ap, s->axes, q, qd);
        for (uint32_t j = 0; j < n; j++) {
            if (q_out) {
                q_out[k * n + j] = q[j];
            }
            if (qd_out) {
                qd_out[k * n + j] = qd[j];
            }
            if (i_out) {
                i_out[k * n + j] = s->axes[j].i_A;
            }
        }
    }
}

uint64_t sim_arm_plant_events(const sim_arm_plant_t *s)
{
    return s->ap.events;
}

double sim_arm_plant_time_s(const sim_arm_plant_t *s)
{
    return (double)s->ap.steps * s->ap.h_s;
}

int sim_arm_plant_attach_hand(sim_arm_plant_t *s, const arm_hand_params_t *p, double *log,
                              uint32_t log_cap)
{
    return arm_plant_attach_hand(&s->ap, s->axes, p, log, log_cap);
}

uint32_t sim_arm_plant_hand_log_rows(const sim_arm_plant_t *s)
{
    return s->ap.hand.active ? s->ap.hand.log_len : 0;
}

uint32_t sim_arm_plant_run_controlled(sim_arm_plant_t *s, double v_supply_V,
                                      arm_controller_fn ctrl, void *ctx, uint32_t period_steps,
                                      uint32_t periods, double *q_out, double *qd_out,
                                      double *i_out, double *V_out, double *energy_J)
{
    arm_plant_t *ap = &s->ap;
    const uint32_t n = ap->n;
    double i_set[N_MAX] = {0.0}, V[N_MAX] = {0.0}, energy[N_MAX] = {0.0};
    uint32_t done = 0;
    for (; done < periods; done++) {
        double q[N_MAX], qd[N_MAX];
        joints_of(ap, s->axes, q, qd);
        size_t row = (size_t)done * n;
        for (uint32_t j = 0; j < n; j++) {
            if (q_out) {
                q_out[row + j] = q[j];
            }
            if (qd_out) {
                qd_out[row + j] = qd[j];
            }
            if (i_out) {
                i_out[row + j] = s->axes[j].i_A;
            }
            if (V_out) {
                V_out[row + j] = V[j];
            }
        }
        if (ctrl(ctx, sim_arm_plant_time_s(s), q, qd, i_set) != 0) {
            break;
        }
        for (uint32_t step = 0; step < period_steps; step++) {
            for (uint32_t j = 0; j < n; j++) {
                /* the ideal current drive: i1 = d i0 + e V - (ke0 + ke1) w0 = i* */
                const plant_t *pl = &s->axes[j];
                double v = (i_set[j] - ap->e_d[j] * pl->i_A + (ap->ke0[j] + ap->ke1[j]) *
                            pl->omega_rad_s) / ap->e_v[j];
                V[j] = v > v_supply_V ? v_supply_V : (v < -v_supply_V ? -v_supply_V : v);
            }
            double i0[N_MAX];
            for (uint32_t j = 0; j < n; j++) {
                i0[j] = s->axes[j].i_A;
            }
            arm_plant_step(ap, s->axes, V);
            for (uint32_t j = 0; j < n; j++) {
                energy[j] += V[j] * 0.5 * (i0[j] + s->axes[j].i_A) * ap->h_s;
            }
        }
    }
    if (energy_J) {
        for (uint32_t j = 0; j < n; j++) {
            energy_J[j] += energy[j];
        }
    }
    return done;
}
