/* ik.c -- Levenberg-Marquardt inverse kinematics of one target; see ik.h.
 *
 * Restarts (host/arm/ik.py solve_numerical): a start ends when it has taken max_iter steps, or stalls
 * (a step moves no joint by 1e-12, at a local minimum or against a limit), or its normal
 * equations are not positive definite (damping = 0 at a singular configuration).  The first
 * start's end, or its still running after HB_IK_SLOW_STEPS, brings HB_IK_RESTART_WIDTH random
 * starts; later ends are replaced one for one, up to opt->seeds starts in all.  The running starts
 * step side by side and the first (in start order) to reach |e| < tol wins.
 *
 * Written here, not taken from a library: roboticstoolbox-python's C++ ik_LM takes ~50 us a pose
 * on the 6-DOF arms and is a large optional dependency, scipy's least_squares (MINPACK LM) on the
 * numpy kinematics 3.4 ms, numpy batches 2 ms for one target; this loop, ~10 us with the call
 * (benchmarks/bench_ik.py). */
#include "ik.h"

#include <math.h>
#include <string.h>

#include "dh.h"
#include "spd.h"

#define N_MAX HB_IK_MAX_JOINTS
/* the first start and its siblings; later ends replace one for one */
#define ROWS_MAX (1 + HB_IK_RESTART_WIDTH)
#define PI 3.14159265358979323846
#define TWO_PI 6.28318530717958647692
#define STALL_RAD 1e-12

/* A start being iterated: q, its steps so far, and at q the residual e (m = 3 or 6 rows),
 * |e|^2 and the Jacobian. */
typedef struct {
    double q[N_MAX];
    int steps;
    double e[6];
    double e_sq;
    double J[6][N_MAX];
} start_t;

static void add_scaled(double out[3], double k, const double v[3])
{
    for (int r = 0; r < 3; r++) {
        out[r] += k * v[r];
    }
}

/* Joint axes z_j through points o_j (standard: joint j on frame j - 1, modified: on frame j), and
 * the end effector's rotation (columns) and position, base frame. */
static void kinematics(const hb_ik_chain_t *c, const double *q, double z[][3], double o[][3],
                       double R_cols[3][3], double p_e[3])
{
    double t[4][3] = {{1.0, 0.0, 0.0}, {0.0, 1.0, 0.0}, {0.0, 0.0, 1.0}, {0.0, 0.0, 0.0}};
    for (int j = 0; j < c->n; j++) { /* joint j's axis: the frame before its link (standard) */
        if (c->modified) {             /* or after it (modified) */
            dh_advance(t, 1, &c->link[j], q[j]);
        }
        memcpy(z[j], t[2], sizeof z[j]);
        memcpy(o[j], t[3], sizeof o[j]);
        if (!c->modified) {
            dh_advance(t, 0, &c->link[j], q[j]);
        }
    }
    memcpy(p_e, t[3], 3 * sizeof(double));
    for (int k = 0; k < 3; k++) {
        add_scaled(p_e, c->tool[k][3], t[k]);
        memset(R_cols[k], 0, sizeof R_cols[k]);
        for (int m = 0; m < 3; m++) {
            add_scaled(R_cols[k], c->tool[m][k], t[m]);
        }
    }
}

/* log(Re) as a rotation vector (axis * angle), as motor_models/kinematics.py rotation_error: from
 * the skew part v = 2 sin(angle) u, and near an angle of pi (sin ~ 0) the axis from the symmetric
 * part, sym(Re) = cos I + (1 - cos) u u^T, signed by v. */
static void rotation_vector(const double Re[3][3], double out[3])
{
    double v[3] = {Re[2][1] - Re[1][2], Re[0][2] - Re[2][0], Re[1][0] - Re[0][1]};
    double cs = fmin(fmax((Re[0][0] + Re[1][1] + Re[2][2] - 1.0) / 2.0, -1.0), 1.0);
    double sn = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / 2.0;
    double angle = atan2(sn, cs);
    if (angle <= PI - 1e-3) {
        double scale = angle < 1e-8 ? 0.5 : angle / (2.0 * sn);
        for (int r = 0; r < 3; r++) {
            out[r] = v[r] * scale;
        }
        return;
    }
    int k = 0;
    double uu[3][3];
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            uu[r][c] = ((Re[r][c] + Re[c][r]) / 2.0 - (r == c ? cs : 0.0)) / (1.0 - cs);
        }
        if (uu[r][r] > uu[k][k]) {
            k = r;
        }
    }
    double len = fmax(sqrt(uu[0][k] * uu[0][k] + uu[1][k] * uu[1][k] + uu[2][k] * uu[2][k]), 1e-300);
    double along = uu[0][k] * v[0] + uu[1][k] * v[1] + uu[2][k] * v[2];
    double scale = (along < 0.0 ? -angle : angle) / len;
    for (int r = 0; r < 3; r++) {
        out[r] = uu[r][k] * scale;
    }
}

/* e, |e|^2 and J at s->q.  Position: e = p_goal - p_e.  Pose (goal 4 x 4 row major): also
 * log(R_goal R_e^T).  J columns: revolute [z x (p_e - o); z], prismatic [z; 0]. */
static void evaluate(const hb_ik_chain_t *c, int pose, const double *goal, start_t *s)
{
    double z[N_MAX][3], o[N_MAX][3], R_cols[3][3], p_e[3];
    kinematics(c, s->q, z, o, R_cols, p_e);
    const double *p_goal = pose ? (const double[3]){goal[3], goal[7], goal[11]} : goal;
    for (int r = 0; r < 3; r++) {
        s->e[r] = p_goal[r] - p_e[r];
    }
    if (pose) {
        double Re[3][3]; /* R_goal R_e^T */
        for (int r = 0; r < 3; r++) {
            for (int col = 0; col < 3; col++) {
                Re[r][col] = goal[4 * r] * R_cols[0][col] + goal[4 * r + 1] * R_cols[1][col] +
                             goal[4 * r + 2] * R_cols[2][col];
            }
        }
        rotation_vector(Re, s->e + 3);
    }
    int m = pose ? 6 : 3;
    s->e_sq = 0.0;
    for (int r = 0; r < m; r++) {
        s->e_sq += s->e[r] * s->e[r];
    }
    for (int j = 0; j < c->n; j++) {
        double lin[3];
        if (c->link[j].prismatic) {
            memcpy(lin, z[j], sizeof lin);
        } else {
            double w[3] = {p_e[0] - o[j][0], p_e[1] - o[j][1], p_e[2] - o[j][2]};
            lin[0] = z[j][1] * w[2] - z[j][2] * w[1];
            lin[1] = z[j][2] * w[0] - z[j][0] * w[2];
            lin[2] = z[j][0] * w[1] - z[j][1] * w[0];
        }
        for (int r = 0; r < 3; r++) {
            s->J[r][j] = lin[r];
            if (pose) {
                s->J[r + 3][j] = c->link[j].prismatic ? 0.0 : z[j][r];
            }
        }
    }
}

/* One LM step of s (ik.h), clipped into the limits; 0 when the start ends here (a stall or a
 * matrix that is not positive definite). */
static int lm_step(const hb_ik_chain_t *c, const hb_ik_options_t *opt, start_t *s)
{
    int n = c->n, m = opt->pose ? 6 : 3;
    double A[N_MAX][N_MAX], b[N_MAX], dq[N_MAX];
    double lambda = HB_IK_E_WEIGHT * 0.5 * s->e_sq + opt->damping;
    for (int i = 0; i < n; i++) {
        b[i] = 0.0;
        for (int r = 0; r < m; r++) {
            b[i] += s->J[r][i] * s->e[r];
        }
        for (int j = 0; j <= i; j++) {
            double v = 0.0;
            for (int r = 0; r < m; r++) {
                v += s->J[r][i] * s->J[r][j];
            }
            A[i][j] = v;
        }
        A[i][i] += lambda;
    }
    if (!spd_cholesky(n, N_MAX, &A[0][0])) {
        return 0;
    }
    spd_solve(n, N_MAX, &A[0][0], b, dq);
    double moved = 0.0;
    for (int j = 0; j < n; j++) {
        double next = fmin(fmax(s->q[j] + dq[j], c->q_min[j]), c->q_max[j]);
        moved = fmax(moved, fabs(next - s->q[j]));
        s->q[j] = next;
    }
    return moved >= STALL_RAD;
}

/* splitmix64 (Steele, Lea, Flood, OOPSLA 2014): its output function, and a uniform double in
 * [0, 1) from the top 53 bits of the next output. */
static uint64_t mix64(uint64_t x)
{
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9u;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBu;
    return x ^ (x >> 31);
}

static double uniform01(uint64_t *state)
{
    return (double)(mix64(*state += 0x9E3779B97F4A7C15u) >> 11) * 0x1.0p-53;
}

/* The random starts' state from the seed and the goal's bits: a target draws the same starts
 * alone or in any batch, and different targets draw different ones (with one shared sequence a
 * batch's failures go together: its success rate would hang on a single draw of starts). */
static uint64_t start_state(uint64_t seed, const double *goal, int count)
{
    uint64_t state = mix64(seed);
    for (int k = 0; k < count; k++) {
        uint64_t bits;
        memcpy(&bits, &goal[k], sizeof bits);
        state = mix64(state ^ bits);
    }
    return state;
}

/* A random start inside the limits ([-pi, pi] where a joint has none). */
static void random_start(const hb_ik_chain_t *c, uint64_t *state, start_t *s)
{
    for (int j = 0; j < c->n; j++) {
        double lo = isfinite(c->q_min[j]) ? c->q_min[j] : -PI;
        double hi = isfinite(c->q_max[j]) ? c->q_max[j] : PI;
        s->q[j] = lo + (hi - lo) * uniform01(state);
    }
    s->steps = 0;
}

/* Revolute angles moved by whole turns into [min, min + 2 pi), or (-pi, pi] when unlimited. */
static void wrap_revolute(const hb_ik_chain_t *c, double *q)
{
    for (int j = 0; j < c->n; j++) {
        if (c->link[j].prismatic) {
            continue;
        }
        int limited = isfinite(c->q_min[j]);
        double lo = limited ? c->q_min[j] : -PI;
        if (limited ? (q[j] >= lo && q[j] < lo + TWO_PI) : (q[j] > -PI && q[j] <= PI)) {
            continue; /* already there: no rounding from the turns taken off and put back */
        }
        double turns = fmod(q[j] - lo, TWO_PI);
        q[j] = lo + (turns < 0.0 ? turns + TWO_PI : turns);
        if (!limited && q[j] == -PI) {
            q[j] = PI;
        }
    }
}

/* Starts a target may add when one of its starts ends (or its first is slow). */
static int restart_width(const hb_ik_options_t *opt, int *starts)
{
    int width = *starts == 1 ? HB_IK_RESTART_WIDTH : 1;
    int left = opt->seeds - *starts;
    width = width < left ? width : (left > 0 ? left : 0);
    *starts += width;
    return width;
}

hb_ik_result_t hb_ik_solve(const hb_ik_chain_t *c, const hb_ik_options_t *opt,
                           const double *goal, const double *q0, double *q_out)
{
    size_t q_bytes = (size_t)c->n * sizeof(double);
    start_t run[ROWS_MAX];
    int running = 1, fresh = 0, starts = 1;
    uint64_t state = start_state(opt->seed, goal, opt->pose ? 16 : 3);
    hb_ik_result_t res = {0, 0, INFINITY};
    memcpy(run[0].q, q0, q_bytes);
    run[0].steps = 0;
    memcpy(q_out, q0, q_bytes);
    for (;;) {
        for (int r = fresh; r < running; r++) {
            evaluate(c, opt->pose, goal, &run[r]);
        }
        for (int r = 0; r < running; r++) {
            double norm = sqrt(run[r].e_sq);
            if (norm < opt->tol) {
                memcpy(q_out, run[r].q, q_bytes);
                res.success = 1;
                res.error = norm;
                wrap_revolute(c, q_out);
                return res;
            }
        }
        /* ended starts leave (their end point is the answer if none does better); new starts
         * are evaluated before anyone steps again */
        int kept = 0, added = 0, changed = 0;
        for (int r = 0; r < running; r++) {
            if (run[r].steps >= opt->max_iter) {
                double norm = sqrt(run[r].e_sq);
                if (norm < res.error) {
                    res.error = norm;
                    memcpy(q_out, run[r].q, q_bytes);
                }
                added += restart_width(opt, &starts);
                changed = 1;
                continue;
            }
            if (run[r].steps == HB_IK_SLOW_STEPS && starts == 1 && opt->seeds > 1) {
                added += restart_width(opt, &starts);
                changed = 1;
            }
            if (kept != r) {
                run[kept] = run[r];
            }
            kept++;
        }
        if (changed) {
            for (int r = kept; r < kept + added; r++) {
                random_start(c, &state, &run[r]);
            }
            fresh = kept;
            running = kept + added;
            continue;
        }
        if (running == 0) {
            break;
        }
        for (int r = 0; r < running; r++) {
            run[r].steps++;
            res.iterations++;
            if (!lm_step(c, opt, &run[r])) {
                run[r].steps = opt->max_iter;
            }
        }
        fresh = 0;
    }
    wrap_revolute(c, q_out);
    return res;
}
