/* plant.h -- one axis of the virtual board's physics: H-bridge voltage in, brushed DC motor with
 * gearbox load, shaft angle and encoder count out.  Host code (doubles are fine, this is not firmware).
 *
 * Model (../shared/seeds/004_ed5c1e99e9a74ec1.txt, section III, eq. (1)-(4); all at the motor shaft):
 *   L di/dt  = V - R i - Ke w                                   (4)
 *   J dw/dt  = Kt i - b w - tau_c sign(w) - tau_load            (1), (3) + Coulomb friction and load
 *   dtheta/dt = w
 * J is the total inertia reflected to the motor shaft (motor_models.Drive.J_total_kg_m2) and tau_load a
 * torque at the motor shaft (a joint-side torque divided by efficiency * ratio).
 *
 * Discretisation: the linear part of (i, w, theta) with the inputs u = (V, tau_ext), held constant over
 * a step (zero-order hold), is integrated exactly:
 *   x[k+1] = Phi x[k] + Gam u[k],   [Phi Gam; 0 I] = expm([A B; 0 0] h)
 * computed once per step size.  Coulomb friction is a piecewise-constant input: while the shaft turns
 * tau_ext = -tau_c sign(w) - tau_load; a step in which w crosses zero is split at the crossing, where
 * the shaft sticks (w = 0, the current still follows L di/dt = V - R i) unless |Kt i - tau_load| > tau_c.
 */
#ifndef PLANT_H
#define PLANT_H

#include <stdint.h>

typedef struct {
    double R_ohm;
    double L_H;
    double Kt_Nm_per_A;
    double Ke_V_s_per_rad;
    double J_kg_m2;        /* total, reflected to the motor shaft */
    double b_Nm_s_per_rad;
    double tau_c_Nm;       /* Coulomb (and stiction) friction torque */
    uint32_t counts_per_rev; /* encoder counts per motor revolution, x4 decoding (4 * lines) */
} plant_params_t;

typedef struct {
    plant_params_t p;
    double h_s;              /* step */
    double phi[3][3];        /* exact ZOH transition of (i, w, theta) over h_s */
    double gam[3][2];        /* input matrix for (V, tau_ext) over h_s */
    double stuck_decay;      /* exp(-R h / L): the current while the shaft sticks */
    double counts_per_rad;
    /* state */
    double i_A;
    double omega_rad_s;
    double theta_rad;
    double tau_load_Nm;
    int64_t count;           /* floor(theta * counts_per_rad): the encoder position of the shaft */
    uint8_t locked;          /* the rotor is held (a stall fault): w = 0, the current as stuck */
} plant_t;

/* Gray sequence of the encoder channels (bit 1 = A, bit 0 = B) indexed by count mod 4: A leads B when
 * the shaft turns forward (positive w, positive duty), and count 0 reads A = B = 0. */
extern const uint8_t plant_encoder_ab[4];

static inline uint8_t plant_ab_of_count(int64_t count)
{
    return plant_encoder_ab[(uint64_t)count & 3u];
}

/* Set up the axis for step h_s, at rest at theta = 0.  Returns 0, or -1 if a parameter is not
 * physical (R, L, Kt, Ke, J, h must be > 0; b, tau_c >= 0; counts_per_rev > 0). */
int plant_init(plant_t *pl, const plant_params_t *p, double h_s);

/* x' = Phi x + Gam (V, tau_ext): the linear flow over the step the matrices were made for. */
static inline void plant_advance(const double phi[3][3], const double gam[3][2], const double x[3],
                                 double V, double tau_ext, double out[3])
{
    for (int r = 0; r < 3; r++) {
        out[r] = phi[r][0] * x[0] + phi[r][1] * x[1] + phi[r][2] * x[2] + gam[r][0] * V +
                 gam[r][1] * tau_ext;
    }
}

static inline void plant_store(plant_t *pl, const double x[3])
{
    pl->i_A = x[0];
    pl->omega_rad_s = x[1];
    pl->theta_rad = x[2];
    /* floor() without the libm call: truncate, then step down for negative non-integers */
    double c = x[2] * pl->counts_per_rad;
    int64_t count = (int64_t)c;
    pl->count = count - (c < (double)count);
}

/* The step's speed if friction kept its present direction (w != 0). */
static inline double plant_free_omega(const plant_t *pl, double V)
{
    double tau_ext = -(pl->omega_rad_s > 0.0 ? pl->p.tau_c_Nm : -pl->p.tau_c_Nm) - pl->tau_load_Nm;
    return pl->phi[1][0] * pl->i_A + pl->phi[1][1] * pl->omega_rad_s +
           pl->phi[1][2] * pl->theta_rad + pl->gam[1][0] * V + pl->gam[1][1] * tau_ext;
}

/* A step at rest or one in which w reaches 0 (stiction, reversal): the rare, costly case. */
void plant_step_event(plant_t *pl, double V);

/* A step with the rotor locked: w = 0, L di/dt = V - R i exactly. */
void plant_step_locked(plant_t *pl, double V);

/* Advance one step h_s with terminal voltage V held constant.  Inline: the turning shaft (friction
 * direction unchanged over the step) is the board's hot path, a few multiply-adds per axis. */
static inline void plant_step(plant_t *pl, double V)
{
    if (pl->locked) {
        plant_step_locked(pl, V);
        return;
    }
    double w0 = pl->omega_rad_s;
    if (w0 != 0.0) {
        const double x0[3] = {pl->i_A, w0, pl->theta_rad};
        double s = w0 > 0.0 ? 1.0 : -1.0;
        double x1[3];
        plant_advance(pl->phi, pl->gam, x0, V, -s * pl->p.tau_c_Nm - pl->tau_load_Nm, x1);
        if (x1[1] * s > 0.0) {
            plant_store(pl, x1);
            return;
        }
    }
    plant_step_event(pl, V);
}

/* The winding's temperature: the two-body thermal model motor datasheets give (Faulhaber's
 * Rth1 winding-housing, Rth2 housing-ambient, tau_w1 the winding's and tau_w2 the motor's time
 * constants; maxon's the same):
 *   C_w dT_w/dt = P - (T_w - T_h)/Rth1,    C_h dT_h/dt = (T_w - T_h)/Rth1 - (T_h - T_a)/Rth2,
 *   C_w = tau_w1/Rth1, C_h = tau_w2/Rth2, P = i^2 R (the copper loss; R at its datasheet value,
 * its rise with temperature left out).  Rth1 = 0: no model, the winding is at the ambient. */
typedef struct {
    double Rth1_K_per_W, Rth2_K_per_W, tau_w1_s, tau_w2_s;
} plant_thermal_params_t;

typedef struct {
    plant_thermal_params_t p;
    double T_w_C, T_h_C; /* winding, housing */
} plant_thermal_t;

/* At rest at T_C (winding and housing).  -1 if a parameter is negative or only some are 0. */
int plant_thermal_init(plant_thermal_t *th, const plant_thermal_params_t *p, double T_C);
/* dt_s at copper loss P_W and ambient T_amb_C: forward Euler (dt a control period, the time
 * constants seconds: dt/tau < 1e-3). */
void plant_thermal_step(plant_thermal_t *th, double P_W, double T_amb_C, double dt_s);

/* The bare plant, for plant tests: a heap copy set up for step h_s (NULL if not physical). */
plant_t *sim_plant_new(const plant_params_t *p, double h_s);
void sim_plant_free(plant_t *pl);
void sim_plant_set_load_torque(plant_t *pl, double tau_Nm);
/* n steps at voltage V; the state after each step goes to the arrays that are not NULL. */
void sim_plant_run(plant_t *pl, double V, uint32_t n, double *i_A, double *omega_rad_s,
                   double *theta_rad);

#endif
