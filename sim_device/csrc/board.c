/* board.c -- the virtual board's lockstep loop: clock, control ticks, plants, encoder edges, UART,
 * CAN; see board.h.  The realtime serve loop that paces it to the wall clock is serve.c. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include "board.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "arm.h"
#include "fw.h"
#include "hal_sim.h"

#if FW_MAX_AXES > SIM_HAL_MAX_AXES
#error "the simulated HAL holds fewer axes than the firmware"
#endif

#define RX_CAP 8192u
#define BITS_PER_BYTE 10.0 /* 8N1: start + 8 data + stop */

struct sim_board {
    fw_t fw;
    sim_hal_t hal;
    plant_t plant[FW_MAX_AXES];
    arm_plant_t *arm; /* the axes coupled through an arm's dynamics, or NULL: independent axes */
    int64_t fw_count[FW_MAX_AXES]; /* encoder position whose A/B levels the firmware last saw */
    uint64_t edges[FW_MAX_AXES];
    uint64_t glitches[FW_MAX_AXES];
    double voltage_V[FW_MAX_AXES];
    uint8_t n_axes;
    double v_supply_V;
    double h_s;
    float tick_s;
    uint32_t steps_per_tick;
    uint64_t steps;
    int paced;
    /* paced RX: bytes waiting to be received, the next one complete at rx_due_s */
    uint8_t rx[RX_CAP];
    uint32_t rx_head, rx_len;
    double rx_due_s;       /* completion time of the oldest queued byte */
    double rx_free_s;      /* the wire is idle from here on */
    /* paced TX: the last tx_pending bytes of the HAL queue are still on the wire */
    uint32_t tx_seen;      /* hal.tx_written when last accounted */
    uint32_t tx_pending;
    double tx_due_s;       /* completion time of the oldest pending byte */
    double tx_free_s;
};

static double now_s(const sim_board_t *b)
{
    return (double)b->steps * b->h_s;
}

static double byte_s(const sim_board_t *b)
{
    return BITS_PER_BYTE / (double)(b->hal.baud ? b->hal.baud : 1u);
}

/* Bytes the firmware queued since the last call start their way on the wire (paced mode). */
static void tx_account(sim_board_t *b)
{
    uint32_t fresh = b->hal.tx_written - b->tx_seen;
    b->tx_seen = b->hal.tx_written;
    if (!b->paced || fresh == 0) {
        return;
    }
    if (b->tx_pending == 0) {
        b->tx_due_s = fmax(now_s(b), b->tx_free_s) + byte_s(b);
    }
    b->tx_pending += fresh;
    if (b->tx_pending > b->hal.tx_len) {
        b->tx_pending = b->hal.tx_len; /* the queue overflowed: only queued bytes can be pending */
    }
}

static void feed(sim_board_t *b, uint8_t byte)
{
    fw_uart_rx(&b->fw, byte);
    tx_account(b);
}

/* Paced mode, at a step boundary: receive the bytes whose last bit has arrived, release the
 * transmitted bytes whose last bit has left. */
static void uart_due(sim_board_t *b)
{
    double t = now_s(b);
    while (b->rx_len > 0 && b->rx_due_s <= t) {
        uint8_t byte = b->rx[b->rx_head];
        b->rx_head = (b->rx_head + 1) % RX_CAP;
        b->rx_len--;
        b->rx_free_s = b->rx_due_s;
        feed(b, byte);
        b->rx_due_s = b->rx_free_s + byte_s(b);
    }
    while (b->tx_pending > 0 && b->tx_due_s <= t) {
        b->tx_pending--;
        b->tx_free_s = b->tx_due_s;
        b->tx_due_s = b->tx_free_s + byte_s(b);
    }
}

static int16_t current_sense_mA(double i_A)
{
    double mA = nearbyint(i_A * 1000.0);
    return (int16_t)(mA > 32767.0 ? 32767.0 : (mA < -32768.0 ? -32768.0 : mA));
}

static void control_tick(sim_board_t *b)
{
    for (uint8_t a = 0; a < b->n_axes; a++) {
        b->hal.current_mA[a] = current_sense_mA(b->plant[a].i_A);
    }
    b->hal.current_rounds++; /* a new sample at every tick */
    fw_control_tick(&b->fw, b->tick_s);
    tx_account(b);
}

/* Every transition between the levels the firmware saw and the shaft's, one channel at a time. */
static void deliver_edges(sim_board_t *b, uint8_t a)
{
    int64_t target = b->plant[a].count;
    int64_t c = b->fw_count[a];
    if (c == target) {
        return;
    }
    int64_t dir = c < target ? 1 : -1;
    b->edges[a] += (uint64_t)(dir > 0 ? target - c : c - target);
    while (c != target) {
        c += dir;
        fw_encoder_edge(&b->fw, a, plant_ab_of_count(c));
    }
    b->fw_count[a] = c;
}

static void physics_step(sim_board_t *b)
{
    const double volts_per_duty = b->v_supply_V / HAL_PWM_MAX;
    if (b->arm) {
        for (uint8_t a = 0; a < b->n_axes; a++) {
            b->voltage_V[a] = b->hal.pwm[a] * volts_per_duty;
        }
        arm_plant_step(b->arm, b->plant, b->voltage_V);
        for (uint8_t a = 0; a < b->n_axes; a++) {
            deliver_edges(b, a);
        }
        return;
    }
    for (uint8_t a = 0; a < b->n_axes; a++) {
        double V = b->hal.pwm[a] * volts_per_duty;
        b->voltage_V[a] = V;
        plant_step(&b->plant[a], V);
        deliver_edges(b, a);
    }
}

void sim_board_run(sim_board_t *b, uint64_t steps)
{
    sim_hal_select(&b->hal);
    /* steps to the next tick, without a 64-bit division per step */
    uint32_t to_tick = (uint32_t)((b->steps_per_tick - b->steps % b->steps_per_tick) %
                                  b->steps_per_tick);
    for (uint64_t k = 0; k < steps; k++) {
        if (b->paced) {
            uart_due(b);
        }
        if (to_tick == 0) {
            control_tick(b);
            to_tick = b->steps_per_tick;
        }
        to_tick--;
        physics_step(b);
        b->steps++;
    }
    sim_hal_select(NULL);
}

uint64_t sim_board_step(sim_board_t *b, double seconds)
{
    if (!(seconds > 0.0)) {
        return 0;
    }
    uint64_t n = (uint64_t)llround(seconds / b->h_s);
    sim_board_run(b, n);
    return n;
}

uint32_t sim_board_max_axes(void)
{
    return FW_MAX_AXES;
}

static const char *check_config(const sim_board_config_t *cfg)
{
    if (cfg->n_axes < 1 || cfg->n_axes > FW_MAX_AXES) {
        return "n_axes must be 1..FW_MAX_AXES";
    }
    if (!(cfg->control_hz > 0.0 && cfg->control_hz <= 1e6)) {
        return "control_hz must be in (0, 1e6]";
    }
    if (!(cfg->physics_dt_max_s > 0.0 && cfg->physics_dt_max_s <= 1.0 / cfg->control_hz)) {
        return "physics_dt must be > 0 and at most the control period";
    }
    if (!(cfg->v_supply_V > 0.0)) {
        return "the supply voltage must be > 0";
    }
    return NULL;
}

sim_board_t *sim_board_new(const sim_board_config_t *cfg, const plant_params_t *axes,
                           const char **err)
{
    const char *msg = check_config(cfg);
    sim_board_t *b = NULL;
    if (msg == NULL) {
        b = calloc(1, sizeof *b);
        msg = b ? NULL : "out of memory";
    }
    if (msg == NULL) {
        double period = 1.0 / cfg->control_hz;
        b->steps_per_tick = (uint32_t)ceil(period / cfg->physics_dt_max_s - 1e-9);
        b->h_s = period / b->steps_per_tick;
        b->tick_s = (float)period;
        b->n_axes = (uint8_t)cfg->n_axes;
        b->v_supply_V = cfg->v_supply_V;
        b->paced = cfg->paced_uart != 0;
        for (uint8_t a = 0; a < b->n_axes && msg == NULL; a++) {
            if (plant_init(&b->plant[a], &axes[a], b->h_s) != 0) {
                msg = "a motor parameter is not physical (R, L, Kt, Ke, J > 0; b, tau_c >= 0)";
            }
        }
    }
    if (msg != NULL) {
        free(b);
        if (err) {
            *err = msg;
        }
        return NULL;
    }
    sim_hal_init(&b->hal);
    double dV = nearbyint(b->v_supply_V * 10.0);
    b->hal.input_voltage_dV = (uint16_t)(dV > 65535.0 ? 65535.0 : dV);
    sim_hal_select(&b->hal);
    fw_init(&b->fw, b->n_axes);
    tx_account(b);
    sim_hal_select(NULL);
    return b;
}

void sim_board_free(sim_board_t *b)
{
    if (b) {
        free(b->arm);
    }
    free(b);
}

int sim_board_attach_arm(sim_board_t *b, const arm_params_t *arm, const arm_drive_t *drive,
                         uint32_t update_steps)
{
    arm_plant_t *ap = arm_plant_new(arm, drive, b->plant, b->n_axes, update_steps);
    if (ap == NULL) {
        return -1;
    }
    free(b->arm);
    b->arm = ap;
    return 0;
}

int sim_board_attach_hand(sim_board_t *b, const arm_hand_params_t *p, double *log,
                          uint32_t log_cap)
{
    return b->arm == NULL ? -1 : arm_plant_attach_hand(b->arm, b->plant, p, log, log_cap);
}

int sim_board_release_hand(sim_board_t *b)
{
    if (b->arm == NULL) {
        return -1;
    }
    arm_plant_release_hand(b->arm, b->plant);
    return 0;
}

uint32_t sim_board_hand_log_rows(const sim_board_t *b)
{
    return b->arm != NULL && b->arm->hand.active ? b->arm->hand.log_len : 0;
}

int sim_board_set_arm_wrench(sim_board_t *b, const double f_ext[6])
{
    if (b->arm == NULL) {
        return -1;
    }
    arm_plant_set_wrench(b->arm, b->plant, f_ext);
    return 0;
}

uint64_t sim_board_arm_events(const sim_board_t *b)
{
    return b->arm ? b->arm->events : 0;
}

int sim_board_arm_joints(const sim_board_t *b, double *q, double *qd)
{
    if (b->arm == NULL) {
        return -1;
    }
    arm_plant_joints(b->arm, b->plant, q, qd);
    return 0;
}

double sim_board_step_s(const sim_board_t *b)
{
    return b->h_s;
}

double sim_board_tick_s(const sim_board_t *b)
{
    return b->h_s * b->steps_per_tick;
}

uint32_t sim_board_steps_per_tick(const sim_board_t *b)
{
    return b->steps_per_tick;
}

uint64_t sim_board_steps(const sim_board_t *b)
{
    return b->steps;
}

double sim_board_time_s(const sim_board_t *b)
{
    return now_s(b);
}

void sim_board_rx(sim_board_t *b, const uint8_t *data, uint32_t len)
{
    if (!b->paced) {
        sim_hal_select(&b->hal);
        for (uint32_t k = 0; k < len; k++) {
            feed(b, data[k]);
        }
        sim_hal_select(NULL);
        return;
    }
    for (uint32_t k = 0; k < len && b->rx_len < RX_CAP; k++) {
        if (b->rx_len == 0) {
            b->rx_due_s = fmax(now_s(b), b->rx_free_s) + byte_s(b);
        }
        b->rx[(b->rx_head + b->rx_len) % RX_CAP] = data[k];
        b->rx_len++;
    }
}

uint32_t sim_board_tx(sim_board_t *b, uint8_t *out, uint32_t cap)
{
    uint32_t ready = b->hal.tx_len - b->tx_pending;
    return sim_hal_tx_take(&b->hal, out, ready < cap ? ready : cap);
}

uint32_t sim_board_tx_dropped(const sim_board_t *b)
{
    return b->hal.tx_dropped;
}

uint32_t sim_board_baud(const sim_board_t *b)
{
    return b->hal.baud;
}

int sim_board_can_rx(sim_board_t *b, uint32_t cob_id, const uint8_t *data, uint32_t len)
{
    if (cob_id > 0x7FFu || len > 8u) {
        return -1;
    }
    sim_hal_select(&b->hal);
    fw_can_rx(&b->fw, (uint16_t)cob_id, data, (uint8_t)len);
    sim_hal_select(NULL);
    return 0;
}

int sim_board_can_tx(sim_board_t *b, uint32_t *cob_id, uint8_t *data)
{
    sim_can_frame_t f;
    if (!sim_hal_can_take(&b->hal, &f)) {
        return -1;
    }
    *cob_id = f.cob_id;
    memcpy(data, f.data, f.len);
    return f.len;
}

uint32_t sim_board_can_tx_dropped(const sim_board_t *b)
{
    return b->hal.can_tx_dropped;
}

/* fw_table_read with this board's HAL selected: the present values read the sensed current and
 * supply voltage from it (reads only: the const is kept in effect) */
static uint32_t table_read(const sim_board_t *b, uint8_t axis, uint16_t addr, uint8_t size)
{
    sim_hal_select((sim_hal_t *)&b->hal);
    uint32_t v = fw_table_read(&b->fw, axis, addr, size);
    sim_hal_select(NULL);
    return v;
}

int sim_board_axis_state(const sim_board_t *b, uint32_t axis, sim_axis_state_t *out)
{
    if (axis >= b->n_axes) {
        return -1;
    }
    const plant_t *pl = &b->plant[axis];
    memset(out, 0, sizeof *out);
    out->theta_rad = pl->theta_rad;
    out->omega_rad_s = pl->omega_rad_s;
    out->current_A = pl->i_A;
    out->voltage_V = b->voltage_V[axis];
    out->tau_load_Nm = pl->tau_load_Nm;
    out->count = pl->count;
    out->duty = b->hal.pwm[axis];
    out->present_position = (int32_t)table_read(b, (uint8_t)axis, CT_ADDR_PRESENT_POSITION,
                                                CT_LEN_PRESENT_POSITION);
    out->hardware_error_status = table_read(b, (uint8_t)axis, CT_ADDR_HARDWARE_ERROR_STATUS,
                                            CT_LEN_HARDWARE_ERROR_STATUS);
    out->edges = b->edges[axis];
    out->glitches = b->glitches[axis];
    return 0;
}

int sim_board_set_load_torque(sim_board_t *b, uint32_t axis, double tau_Nm)
{
    if (axis >= b->n_axes) {
        return -1;
    }
    b->plant[axis].tau_load_Nm = tau_Nm;
    return 0;
}

uint32_t sim_board_table_read(const sim_board_t *b, uint32_t axis, uint32_t addr, uint32_t size)
{
    if (axis >= b->n_axes) {
        return 0;
    }
    return table_read(b, (uint8_t)axis, (uint16_t)addr, (uint8_t)size);
}

int sim_board_inject_encoder_glitch(sim_board_t *b, uint32_t axis)
{
    if (axis >= b->n_axes) {
        return -1;
    }
    uint8_t ab = plant_ab_of_count(b->fw_count[axis]);
    sim_hal_select(&b->hal);
    fw_encoder_edge(&b->fw, (uint8_t)axis, ab ^ 0x3u);
    fw_encoder_edge(&b->fw, (uint8_t)axis, ab);
    sim_hal_select(NULL);
    b->glitches[axis]++;
    return 0;
}

double sim_board_bench_control_tick_ns(sim_board_t *b, uint32_t n)
{
    if (n == 0) {
        return 0.0;
    }
    sim_hal_select(&b->hal);
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (uint32_t k = 0; k < n; k++) {
        fw_control_tick(&b->fw, b->tick_s);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    tx_account(b);
    sim_hal_select(NULL);
    return ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / n;
}
