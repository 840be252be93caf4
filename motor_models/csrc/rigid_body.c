/* rigid_body.c -- serial-arm kinematics and dynamics (RNEA, CRBA); see rigid_body.h. */
#include "rigid_body.h"

#include <math.h>
#include <string.h>

#define N_MAX ARM_MAX_JOINTS

static void cross(const double a[3], const double b[3], double out[3])
{
    double x = a[1] * b[2] - a[2] * b[1];
    double y = a[2] * b[0] - a[0] * b[2];
    double z = a[0] * b[1] - a[1] * b[0];
    out[0] = x;
    out[1] = y;
    out[2] = z;
}

static double dot(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void mat_vec(const double m[3][3], const double v[3], double out[3])
{
    for (int r = 0; r < 3; r++) {
        out[r] = m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2];
    }
}

int arm_model_init(arm_model_t *m, const arm_params_t *p)
{
    if (p->n < 1 || p->n > N_MAX) {
        return -1;
    }
    for (uint32_t i = 0; i < p->n; i++) {
        if (!(p->mass_kg[i] >= 0.0) || !isfinite(p->mass_kg[i])) {
            return -1;
        }
    }
    memset(m, 0, sizeof *m);
    m->p = *p;
    for (uint32_t i = 0; i < p->n; i++) {
        m->link[i] = (dh_link_t){.a = p->a[i], .ca = cos(p->alpha[i]), .sa = sin(p->alpha[i]),
                                 .d = p->d[i], .theta_offset = p->theta_offset[i],
                                 .prismatic = p->prismatic[i] != 0};
        const double(*I)[3] = p->inertia_kg_m2[i];
        int off = I[0][1] != 0.0 || I[0][2] != 0.0 || I[1][2] != 0.0 || I[1][0] != 0.0 ||
                  I[2][0] != 0.0 || I[2][1] != 0.0;
        int diag = I[0][0] != 0.0 || I[1][1] != 0.0 || I[2][2] != 0.0;
        m->inertia_kind[i] = off ? INERTIA_FULL : (diag ? INERTIA_DIAGONAL : INERTIA_ZERO);
    }
    return 0;
}

/* I = R Ic R^T (symmetric: the upper triangle, mirrored); a diagonal Ic is sum_k Ic_kk r_k r_k^T
 * with r_k the columns of R. */
static void rotate_inertia(int kind, const double Ic[3][3], const double R[3][3], double I[3][3])
{
    if (kind == INERTIA_ZERO) {
        memset(I, 0, 9 * sizeof(double));
        return;
    }
    double RI[3][3];
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            RI[r][c] = (kind == INERTIA_DIAGONAL)
                           ? R[r][c] * Ic[c][c]
                           : R[r][0] * Ic[0][c] + R[r][1] * Ic[1][c] + R[r][2] * Ic[2][c];
        }
    }
    for (int r = 0; r < 3; r++) {
        for (int c = r; c < 3; c++) {
            I[r][c] = I[c][r] = RI[r][0] * R[c][0] + RI[r][1] * R[c][1] + RI[r][2] * R[c][2];
        }
    }
}

/* ^0T_i = ^0T_{i-1} ^{i-1}T_i with (motor_models/kinematics.py)
 *   standard  Rz(theta) Tz(d) Tx(a) Rx(alpha):  R = [ct -ca st  sa st; st ca ct -sa ct; 0 sa ca],
 *                                               p = [a ct, a st, d]
 *   modified  Rx(alpha) Tx(a) Rz(theta) Tz(d):  R = [ct -st 0; st ca ct ca -sa; st sa ct sa ca],
 *                                               p = [a, -sa d, ca d] */
void arm_kinematics(const arm_model_t *m, const double *q, arm_kin_t *k)
{
    const arm_params_t *p = &m->p;
    /* frame i as its columns (dh.h): t[0..2] the axes, t[3] the origin */
    double t[4][3] = {{1.0, 0.0, 0.0}, {0.0, 1.0, 0.0}, {0.0, 0.0, 1.0}, {0.0, 0.0, 0.0}};
    double R[3][3];
    for (uint32_t i = 0; i < p->n; i++) {
        if (!p->modified) { /* joint i turns about z_{i-1}: the frame before the link */
            memcpy(k->z[i], t[2], sizeof k->z[i]);
            memcpy(k->o[i], t[3], sizeof k->o[i]);
        }
        dh_advance(t, (int)p->modified, &m->link[i], q[i]);
        if (p->modified) {
            memcpy(k->z[i], t[2], sizeof k->z[i]);
            memcpy(k->o[i], t[3], sizeof k->o[i]);
        }
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 3; c++) {
                R[r][c] = t[c][r];
            }
        }
        double rc[3];
        mat_vec(R, p->com_m[i], rc);
        for (int r = 0; r < 3; r++) {
            k->c[i][r] = t[3][r] + rc[r];
        }
        rotate_inertia(m->inertia_kind[i], p->inertia_kg_m2[i], R, k->I[i]);
    }
    for (int r = 0; r < 3; r++) {
        k->p_e[r] = t[3][r] + t[0][r] * p->tool[0][3] + t[1][r] * p->tool[1][3] +
                    t[2][r] * p->tool[2][3];
    }
}

/* Recursive Newton-Euler in base-frame coordinates, moments about the base origin (dynamics.py):
 *   forward   w_i = w_{i-1} + z_i qd_i,  dw_i = dw_{i-1} + z_i qdd_i + w_{i-1} x z_i qd_i  (revolute)
 *             a(o_i) = a(o_{i-1}) + dw_{i-1} x r + w_{i-1} x (w_{i-1} x r),  r = o_i - o_{i-1}
 *             (prismatic: a(o_i) += z_i qdd_i + 2 w_{i-1} x z_i qd_i)
 *   backward  F_i = m_i (a(c_i) - g),  N_i = I_i dw_i + w_i x I_i w_i
 *             f_i = f_{i+1} + F_i,  n_i = n_{i+1} + c_i x F_i + N_i
 *             tau_i = z_i . (n_i - o_i x f_i)   (revolute),   z_i . f_i   (prismatic) */
void arm_rnea(const arm_model_t *m, const arm_kin_t *k, const double *qd, const double *qdd,
              const double *f_ext, const double g[3], double *tau)
{
    const arm_params_t *p = &m->p;
    double w[3] = {0.0, 0.0, 0.0}, dw[3] = {0.0, 0.0, 0.0}, a_o[3] = {0.0, 0.0, 0.0};
    double o_prev[3] = {0.0, 0.0, 0.0};
    double F[N_MAX][3], Nm[N_MAX][3];
    for (uint32_t i = 0; i < p->n; i++) {
        const double *zi = k->z[i], *oi = k->o[i];
        double r[3] = {oi[0] - o_prev[0], oi[1] - o_prev[1], oi[2] - o_prev[2]};
        double t1[3], t2[3];
        cross(dw, r, t1);
        cross(w, r, t2);
        cross(w, t2, t2);
        double wz[3];
        cross(w, zi, wz);
        double qddi = qdd ? qdd[i] : 0.0;
        for (int c = 0; c < 3; c++) {
            a_o[c] += t1[c] + t2[c];
        }
        if (p->prismatic[i]) {
            for (int c = 0; c < 3; c++) {
                a_o[c] += zi[c] * qddi + 2.0 * wz[c] * qd[i];
            }
        } else {
            for (int c = 0; c < 3; c++) {
                dw[c] += zi[c] * qddi + wz[c] * qd[i];
                w[c] += zi[c] * qd[i];
            }
        }
        double rc[3] = {k->c[i][0] - oi[0], k->c[i][1] - oi[1], k->c[i][2] - oi[2]};
        cross(dw, rc, t1);
        cross(w, rc, t2);
        cross(w, t2, t2);
        double Iw[3], Idw[3], wIw[3];
        mat_vec(k->I[i], w, Iw);
        mat_vec(k->I[i], dw, Idw);
        cross(w, Iw, wIw);
        for (int c = 0; c < 3; c++) {
            F[i][c] = p->mass_kg[i] * (a_o[c] + t1[c] + t2[c] - g[c]);
            Nm[i][c] = Idw[c] + wIw[c];
        }
        memcpy(o_prev, oi, sizeof o_prev);
    }
    double f[3] = {0.0, 0.0, 0.0}, n[3] = {0.0, 0.0, 0.0};
    if (f_ext) {
        double pf[3];
        cross(k->p_e, f_ext, pf);
        for (int c = 0; c < 3; c++) {
            f[c] = -f_ext[c];
            n[c] = -(f_ext[3 + c] + pf[c]);
        }
    }
    for (uint32_t j = p->n; j-- > 0;) {
        double cF[3];
        cross(k->c[j], F[j], cF);
        for (int c = 0; c < 3; c++) {
            f[c] += F[j][c];
            n[c] += cF[c] + Nm[j][c];
        }
        if (p->prismatic[j]) {
            tau[j] = dot(k->z[j], f);
        } else {
            double of[3];
            cross(k->o[j], f, of);
            double t[3] = {n[0] - of[0], n[1] - of[1], n[2] - of[2]};
            tau[j] = dot(k->z[j], t);
        }
    }
}

/* Composite-rigid-body algorithm, base frame, about the origin.  Joint i's unit motion is the twist
 * s_i = (w, v_O): revolute (z_i, o_i x z_i), prismatic (0, z_i).  Links j..n-1, moved by joint j,
 * form a composite of mass m, first moment h = sum m c and inertia about the origin
 * I_O = sum I_c + m (|c|^2 E - c c^T); its momentum under s_j is f = m v + w x h, n = h x v + I_O w,
 * and M_ij = s_i . (f, n) = w_i . n + v_i . f for i <= j. */
void arm_crba(const arm_model_t *m, const arm_kin_t *k, double M[ARM_MAX_JOINTS][ARM_MAX_JOINTS])
{
    const arm_params_t *p = &m->p;
    double sw[N_MAX][3], sv[N_MAX][3];
    for (uint32_t i = 0; i < p->n; i++) {
        if (p->prismatic[i]) {
            memset(sw[i], 0, sizeof sw[i]);
            memcpy(sv[i], k->z[i], sizeof sv[i]);
        } else {
            memcpy(sw[i], k->z[i], sizeof sw[i]);
            cross(k->o[i], k->z[i], sv[i]);
        }
    }
    double mc = 0.0, hc[3] = {0.0, 0.0, 0.0}, Ic[3][3] = {{0.0}};
    for (uint32_t j = p->n; j-- > 0;) {
        double mj = p->mass_kg[j];
        const double *c = k->c[j];
        double cc = dot(c, c);
        mc += mj;
        for (int r = 0; r < 3; r++) {
            hc[r] += mj * c[r];
            for (int s = 0; s < 3; s++) {
                Ic[r][s] += k->I[j][r][s] + mj * ((r == s ? cc : 0.0) - c[r] * c[s]);
            }
        }
        double f[3], n[3], wh[3], hv[3], Iw[3];
        cross(sw[j], hc, wh);
        cross(hc, sv[j], hv);
        mat_vec(Ic, sw[j], Iw);
        for (int r = 0; r < 3; r++) {
            f[r] = mc * sv[j][r] + wh[r];
            n[r] = hv[r] + Iw[r];
        }
        for (uint32_t i = 0; i <= j; i++) {
            M[i][j] = M[j][i] = dot(sw[i], n) + dot(sv[i], f);
        }
    }
}

void arm_jacobian_position(const arm_model_t *m, const arm_kin_t *k,
                           double Jv[3][ARM_MAX_JOINTS])
{
    for (uint32_t i = 0; i < m->p.n; i++) {
        double col[3];
        if (m->p.prismatic[i]) {
            memcpy(col, k->z[i], sizeof col);
        } else {
            double r[3] = {k->p_e[0] - k->o[i][0], k->p_e[1] - k->o[i][1], k->p_e[2] - k->o[i][2]};
            cross(k->z[i], r, col);
        }
        for (int r = 0; r < 3; r++) {
            Jv[r][i] = col[r];
        }
    }
}
