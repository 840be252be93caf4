/* plant.c -- exact (zero-order-hold) discretisation of the DC motor, with stiction; see plant.h. */
#include "plant.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PLANT_PI 3.14159265358979323846

const uint8_t plant_encoder_ab[4] = {0x0u, 0x2u, 0x3u, 0x1u};

/* n = 5: states (i, w, theta) and inputs (V, tau_ext) of the augmented system [A B; 0 0]. */
#define NZ 5

static void mat_mul(const double a[NZ][NZ], const double b[NZ][NZ], double out[NZ][NZ])
{
    double r[NZ][NZ];
    for (int i = 0; i < NZ; i++) {
        for (int j = 0; j < NZ; j++) {
            double s = 0.0;
            for (int k = 0; k < NZ; k++) {
                s += a[i][k] * b[k][j];
            }
            r[i][j] = s;
        }
    }
    memcpy(out, r, sizeof r);
}

/* expm(M) by scaling and squaring: Taylor series of M / 2^s with ||M / 2^s||_inf <= 1/2, where 18
 * terms leave a truncation error below 0.5^19 / 19! (far under double rounding). */
static void expm(const double m[NZ][NZ], double out[NZ][NZ])
{
    double norm = 0.0;
    for (int i = 0; i < NZ; i++) {
        double row = 0.0;
        for (int j = 0; j < NZ; j++) {
            row += fabs(m[i][j]);
        }
        norm = row > norm ? row : norm;
    }
    int squarings = 0;
    double scale = 1.0;
    while (norm * scale > 0.5) {
        scale *= 0.5;
        squarings++;
    }
    double a[NZ][NZ], term[NZ][NZ], sum[NZ][NZ];
    for (int i = 0; i < NZ; i++) {
        for (int j = 0; j < NZ; j++) {
            a[i][j] = m[i][j] * scale;
            term[i][j] = (i == j) ? 1.0 : 0.0;
            sum[i][j] = term[i][j];
        }
    }
    for (int k = 1; k <= 18; k++) {
        mat_mul(term, a, term);
        for (int i = 0; i < NZ; i++) {
            for (int j = 0; j < NZ; j++) {
                term[i][j] /= k;
                sum[i][j] += term[i][j];
            }
        }
    }
    for (int s = 0; s < squarings; s++) {
        mat_mul(sum, sum, sum);
    }
    memcpy(out, sum, sizeof sum);
}

/* [Phi Gam; 0 I] = expm([A B; 0 0] t) with
 *   A = [-R/L  -Ke/L  0;  Kt/J  -b/J  0;  0  1  0],   B = [1/L  0;  0  1/J;  0  0]. */
static void zoh(const plant_params_t *p, double t, double phi[3][3], double gam[3][2])
{
    double m[NZ][NZ] = {{0.0}};
    m[0][0] = -p->R_ohm / p->L_H * t;
    m[0][1] = -p->Ke_V_s_per_rad / p->L_H * t;
    m[0][3] = 1.0 / p->L_H * t;
    m[1][0] = p->Kt_Nm_per_A / p->J_kg_m2 * t;
    m[1][1] = -p->b_Nm_s_per_rad / p->J_kg_m2 * t;
    m[1][4] = 1.0 / p->J_kg_m2 * t;
    m[2][1] = t;
    double e[NZ][NZ];
    expm(m, e);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            phi[i][j] = e[i][j];
        }
        gam[i][0] = e[i][3];
        gam[i][1] = e[i][4];
    }
}

static void advance_for(const plant_params_t *p, double t, const double x[3], double V,
                        double tau_ext, double out[3])
{
    double phi[3][3], gam[3][2];
    zoh(p, t, phi, gam);
    plant_advance(phi, gam, x, V, tau_ext, out);
}

/* Shaft stuck (w = 0): L di/dt = V - R i exactly, i(t) = i e^{-Rt/L} + (1 - e^{-Rt/L}) V / R. */
static double stuck_current(const plant_params_t *p, double decay, double i_A, double V)
{
    return i_A * decay + (1.0 - decay) * V / p->R_ohm;
}

/* Time in (0, h] at which w, starting at x0 (w != 0) under the constant inputs, reaches 0: Newton on
 * w(t) with dw/dt = (Kt i - b w + tau_ext) / J, from the linear interpolation of the end points. */
static double zero_crossing(const plant_params_t *p, double h, const double x0[3], double w1,
                            double V, double tau_ext)
{
    double t = h * x0[1] / (x0[1] - w1);
    for (int it = 0; it < 6; it++) {
        double x[3];
        advance_for(p, t, x0, V, tau_ext, x);
        double dw = (p->Kt_Nm_per_A * x[0] - p->b_Nm_s_per_rad * x[1] + tau_ext) / p->J_kg_m2;
        if (dw == 0.0) {
            break;
        }
        double dt = x[1] / dw;
        t -= dt;
        t = t < 0.0 ? 0.0 : (t > h ? h : t);
        if (fabs(dt) < 1e-13) {
            break;
        }
    }
    return t;
}

static double sgn(double v)
{
    return v > 0.0 ? 1.0 : -1.0;
}

int plant_init(plant_t *pl, const plant_params_t *p, double h_s)
{
    if (!(p->R_ohm > 0.0 && p->L_H > 0.0 && p->Kt_Nm_per_A > 0.0 && p->Ke_V_s_per_rad > 0.0 &&
          p->J_kg_m2 > 0.0 && p->b_Nm_s_per_rad >= 0.0 && p->tau_c_Nm >= 0.0 &&
          p->counts_per_rev > 0 && h_s > 0.0)) {
        return -1;
    }
    memset(pl, 0, sizeof *pl);
    pl->p = *p;
    pl->h_s = h_s;
    zoh(p, h_s, pl->phi, pl->gam);
    pl->stuck_decay = exp(-p->R_ohm / p->L_H * h_s);
    pl->counts_per_rad = p->counts_per_rev / (2.0 * PLANT_PI);
    return 0;
}

/* The rest r of a step from state x at rest (w = 0).  The shaft sticks while the drive torque
 * Kt i - tau_load stays within +-tau_c; as the current then follows a single exponential towards V/R,
 * the instant t_b it reaches the breakaway current i_b = (tau_load +- tau_c) / Kt is exact:
 *   t_b = -(L/R) ln((i_b - V/R) / (i - V/R)),
 * after which the shaft turns with friction opposing the breakaway direction. */
static void from_rest(plant_t *pl, double r, const double x[3], double V, double out[3])
{
    const plant_params_t *p = &pl->p;
    double tau_drive = p->Kt_Nm_per_A * x[0] - pl->tau_load_Nm;
    double s = sgn(tau_drive);
    double t_b = 0.0;
    double xb[3] = {x[0], 0.0, x[2]};
    if (fabs(tau_drive) <= p->tau_c_Nm) {
        double decay = (r == pl->h_s) ? pl->stuck_decay : exp(-p->R_ohm / p->L_H * r);
        double i_end = stuck_current(p, decay, x[0], V);
        double tau_end = p->Kt_Nm_per_A * i_end - pl->tau_load_Nm;
        if (fabs(tau_end) <= p->tau_c_Nm) {
            out[0] = i_end;
            out[1] = 0.0;
            out[2] = x[2];
            return;
        }
        s = sgn(tau_end);
        double i_inf = V / p->R_ohm;
        xb[0] = (s * p->tau_c_Nm + pl->tau_load_Nm) / p->Kt_Nm_per_A;
        t_b = -p->L_H / p->R_ohm * log((xb[0] - i_inf) / (x[0] - i_inf));
        /* A current already at the breakaway value (load = stall torque, no friction) makes the
         * ratio 0/0: the shaft breaks away at once. NaN fails every comparison, so test for > 0. */
        t_b = t_b > 0.0 ? (t_b > r ? r : t_b) : 0.0;
    }
    double tau_ext = -s * p->tau_c_Nm - pl->tau_load_Nm;
    if (t_b == 0.0 && r == pl->h_s) {
        plant_advance(pl->phi, pl->gam, xb, V, tau_ext, out);
    } else {
        advance_for(p, r - t_b, xb, V, tau_ext, out);
    }
    /* Friction cannot drive the shaft backwards: a remainder that would reverse it ends at rest. */
    if (out[1] * s < 0.0) {
        out[1] = 0.0;
        out[2] = xb[2];
    }
}

void plant_step_locked(plant_t *pl, double V)
{
    pl->i_A = stuck_current(&pl->p, pl->stuck_decay, pl->i_A, V);
    pl->omega_rad_s = 0.0;
}

int plant_thermal_init(plant_thermal_t *th, const plant_thermal_params_t *p, double T_C)
{
    int none = p->Rth1_K_per_W == 0.0 && p->Rth2_K_per_W == 0.0 && p->tau_w1_s == 0.0 &&
               p->tau_w2_s == 0.0;
    int all = p->Rth1_K_per_W > 0.0 && p->Rth2_K_per_W > 0.0 && p->tau_w1_s > 0.0 &&
              p->tau_w2_s > 0.0;
    if (!none && !all)
        return -1;
    th->p = *p;
    th->T_w_C = th->T_h_C = T_C;
    return 0;
}

void plant_thermal_step(plant_thermal_t *th, double P_W, double T_amb_C, double dt_s)
{
    const plant_thermal_params_t *p = &th->p;
    if (p->Rth1_K_per_W == 0.0) {
        th->T_w_C = th->T_h_C = T_amb_C;
        return;
    }
    double q_wh = (th->T_w_C - th->T_h_C) / p->Rth1_K_per_W; /* W, winding to housing */
    double q_ha = (th->T_h_C - T_amb_C) / p->Rth2_K_per_W;   /* W, housing to ambient */
    th->T_w_C += dt_s * (P_W - q_wh) * p->Rth1_K_per_W / p->tau_w1_s; /* / C_w */
    th->T_h_C += dt_s * (q_wh - q_ha) * p->Rth2_K_per_W / p->tau_w2_s; /* / C_h */
}

void plant_step_event(plant_t *pl, double V)
{
    const plant_params_t *p = &pl->p;
    const double x0[3] = {pl->i_A, pl->omega_rad_s, pl->theta_rad};
    double x1[3];
    if (x0[1] == 0.0) {
        from_rest(pl, pl->h_s, x0, V, x1);
    } else {
        double tau_ext = -sgn(x0[1]) * p->tau_c_Nm - pl->tau_load_Nm;
        double t = zero_crossing(p, pl->h_s, x0, plant_free_omega(pl, V), V, tau_ext);
        double xc[3];
        advance_for(p, t, x0, V, tau_ext, xc);
        xc[1] = 0.0;
        from_rest(pl, pl->h_s - t, xc, V, x1);
    }
    plant_store(pl, x1);
}

/* ---- the bare plant for tests (ctypes) ---- */

plant_t *sim_plant_new(const plant_params_t *p, double h_s)
{
    plant_t *pl = malloc(sizeof *pl);
    if (pl != NULL && plant_init(pl, p, h_s) != 0) {
        free(pl);
        pl = NULL;
    }
    return pl;
}

void sim_plant_free(plant_t *pl)
{
    free(pl);
}

void sim_plant_set_load_torque(plant_t *pl, double tau_Nm)
{
    pl->tau_load_Nm = tau_Nm;
}

void sim_plant_run(plant_t *pl, double V, uint32_t n, double *i_A, double *omega_rad_s,
                   double *theta_rad)
{
    for (uint32_t k = 0; k < n; k++) {
        plant_step(pl, V);
        if (i_A) {
            i_A[k] = pl->i_A;
        }
        if (omega_rad_s) {
            omega_rad_s[k] = pl->omega_rad_s;
        }
        if (theta_rad) {
            theta_rad[k] = pl->theta_rad;
        }
    }
}
