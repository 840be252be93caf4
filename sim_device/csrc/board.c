/* board.c -- the virtual board's lockstep loop: clock, control ticks, plants, encoder edges, UART,
 * CAN; see board.h.  The realtime serve loop that paces it to the wall clock is serve.c. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include "board.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "arm.h"
#include "faults.h"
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
    int64_t fw_count[FW_MAX_AXES]; /* encoder position the edges delivered so far lead to */
    uint8_t ab_seen[FW_MAX_AXES];  /* levels the firmware last saw (faulty encoders: faults.h) */
    uint8_t ab_seen_valid[FW_MAX_AXES]; /* ... kept up to date (else: those of fw_count) */
    uint8_t dead_ab[FW_MAX_AXES];  /* the levels a dead channel is stuck at */
    uint8_t dead_mask[FW_MAX_AXES];
    uint64_t edges[FW_MAX_AXES];
    uint64_t glitches[FW_MAX_AXES];
    double voltage_V[FW_MAX_AXES];
    double i2_sum[FW_MAX_AXES];    /* sum of i^2 over the steps since the last tick (heating) */
    plant_thermal_t thermal[FW_MAX_AXES];
    uint8_t n_axes;
    double v_nominal_V;            /* the supply the board was made with */
    double v_supply_V;             /* the supply now (a sag fault lowers it) */
    int in_reset;                  /* browned out: the firmware held in reset */
    uint32_t resets;               /* the firmware's restarts since power-on (brown-outs) */
    double h_s;
    float tick_s;
    uint32_t steps_per_tick;
    uint64_t steps;
    int paced;
    sim_faults_t faults;
    /* RX: bytes on their way to the UART, each with the time it may start on the wire (the
     * host's send plus a delay fault; 0: right after the byte before it) */
    uint8_t rx[RX_CAP];
    double rx_ready_s[RX_CAP];
    uint32_t rx_head, rx_len;
    double rx_free_s;      /* the wire is idle from here on (paced) */
    double rx_last_ready_s; /* the latest ready time queued (bytes keep their order) */
    /* TX: bytes of the HAL queue become readable at tx_ready_s (their last bit out, paced, plus
     * a delay fault), indexed as the HAL ring */
    uint32_t tx_seen;      /* hal.tx_written when last accounted */
    double tx_ready_s[SIM_HAL_TX_CAP];
    double tx_free_s;
    /* Return Delay Time: the bytes from hal.tx_written = tx_hold_from on wait till tx_hold_s */
    int tx_hold;
    uint32_t tx_hold_from;
    double tx_hold_s;
    double tx_last_ready_s;
    uint32_t supervise_ticks, supervise_every; /* fw_supervise every FW_SUPERVISE_MS */
};

static double now_s(const sim_board_t *b)
{
    return (double)b->steps * b->h_s;
}

static double byte_s(const sim_board_t *b)
{
    return BITS_PER_BYTE / (double)(b->hal.baud ? b->hal.baud : 1u);
}

/* Whether the status the firmware queued as byte seq on (hal.tx_written count) is from an axis
 * that presents an X-series profile (its ID, the fifth byte: FF FF FD 00 ID). */
static int status_of_profile(const sim_board_t *b, uint32_t seq)
{
    uint32_t oldest = b->hal.tx_written - b->hal.tx_len, id_seq = seq + 4u;
    if ((int32_t)(id_seq - oldest) < 0 || (int32_t)(b->hal.tx_written - id_seq) <= 0)
        return 0;
    uint8_t id = b->hal.tx[(b->hal.tx_head + (id_seq - oldest)) % SIM_HAL_TX_CAP];
    for (uint8_t k = 0; k < b->n_axes; k++) {
        if (b->fw.table[k].image[CT_ADDR_ID] == id)
            return b->fw.table[k].profile != COMPAT_NATIVE;
    }
    return 0;
}

/* A Return Delay Time the firmware asked for since the last call: the status waits from now --
 * with byte timing (paced), or from an axis presenting a profile, which keeps an X-series
 * servo's Return Delay Time always (compat.md); else the native board answers at once. */
static void take_reply_delay(sim_board_t *b)
{
    if (b->hal.reply_delay_us == 0u)
        return;
    if (!b->paced && !status_of_profile(b, b->hal.reply_delay_at)) {
        b->hal.reply_delay_us = 0;
        return;
    }
    if (!b->tx_hold)
        b->tx_hold_from = b->hal.reply_delay_at;
    b->tx_hold = 1;
    b->tx_hold_s = now_s(b) + 1e-6 * b->hal.reply_delay_us;
    b->hal.reply_delay_us = 0;
}

/* The earliest a byte the firmware queued as the seq-th (hal.tx_written count) may start out:
 * after the Return Delay Time if it belongs to a held status, else now. */
static double tx_start_s(sim_board_t *b, uint32_t seq, double t)
{
    if (b->tx_hold && t >= b->tx_hold_s)
        b->tx_hold = 0;
    if (!b->tx_hold || (int32_t)(seq - b->tx_hold_from) < 0)
        return t;
    return b->tx_hold_s;
}

/* Bytes the firmware queued since the last call start their way out: readable when their last
 * bit has left (paced: one byte time apart; unpaced: at once), a status held for its Return
 * Delay Time (hal_uart_reply_delay_us) that long after the instruction, plus a delay fault. */
static void tx_account(sim_board_t *b)
{
    take_reply_delay(b);
    uint32_t fresh = b->hal.tx_written - b->tx_seen;
    b->tx_seen = b->hal.tx_written;
    if (fresh == 0)
        return;
    if (fresh > b->hal.tx_len)
        fresh = b->hal.tx_len; /* the queue overflowed: only queued bytes go out */
    double t = now_s(b);
    uint32_t first = (b->hal.tx_head + b->hal.tx_len - fresh) % SIM_HAL_TX_CAP;
    for (uint32_t j = 0; j < fresh; j++) {
        double out = tx_start_s(b, b->hal.tx_written - fresh + j, t);
        if (b->paced) {
            out = fmax(out, b->tx_free_s) + byte_s(b);
            b->tx_free_s = out;
        }
        if (b->faults.kinds)
            out += sim_faults_wire_delay_s(&b->faults);
        out = fmax(out, b->tx_last_ready_s);
        b->tx_last_ready_s = out;
        b->tx_ready_s[(first + j) % SIM_HAL_TX_CAP] = out;
    }
}

static void feed(sim_board_t *b, uint8_t byte)
{
    fw_uart_rx(&b->fw, byte);
    tx_account(b);
}

/* At a step boundary: receive the bytes whose last bit has arrived (paced: one byte time after
 * the later of its ready time and the byte before it; unpaced: at its ready time). */
static void uart_due(sim_board_t *b)
{
    double t = now_s(b);
    while (b->rx_len > 0) {
        double ready = b->rx_ready_s[b->rx_head];
        double done = b->paced ? fmax(ready, b->rx_free_s) + byte_s(b) : ready;
        if (done > t)
            break;
        uint8_t byte = b->rx[b->rx_head];
        b->rx_head = (b->rx_head + 1) % RX_CAP;
        b->rx_len--;
        b->rx_free_s = done;
        if (!b->in_reset)
            feed(b, byte);
    }
}

static int16_t current_sense_mA(double i_A)
{
    double mA = nearbyint(i_A * 1000.0);
    return (int16_t)(mA > 32767.0 ? 32767.0 : (mA < -32768.0 ? -32768.0 : mA));
}

#define AMBIENT_C 25.0
/* The board's logic runs off the motor supply through a 5 V regulator: below this it resets and
 * stays in reset until the supply is back above it plus the hysteresis. */
#define BROWN_OUT_V 6.0
#define BROWN_OUT_HYSTERESIS_V 0.5

/* The supply as the faults make it; below BROWN_OUT_V the firmware is held in reset (PWM 0, the
 * UART deaf), and starts again from power-on when the supply is back, its reset cause
 * HAL_RESET_BROWN_OUT. */
static void supply(sim_board_t *b)
{
    double v = isnan(b->faults.supply_V) ? b->v_nominal_V : b->faults.supply_V;
    b->v_supply_V = v;
    double dV = nearbyint(v * 10.0);
    b->hal.input_voltage_dV = (uint16_t)(dV > 65535.0 ? 65535.0 : dV);
    double t = now_s(b);
    if (!b->in_reset && v < BROWN_OUT_V) {
        b->in_reset = 1;
        for (uint8_t a = 0; a < b->n_axes; a++)
            b->hal.pwm[a] = 0;
        sim_faults_log(&b->faults, t, SIM_FAULT_SUPPLY, 0, SIM_FAULT_EVENT, v);
    } else if (b->in_reset && v >= BROWN_OUT_V + BROWN_OUT_HYSTERESIS_V) {
        b->in_reset = 0;
        b->resets++;
        b->hal.reset_cause = HAL_RESET_BROWN_OUT;
        fw_init(&b->fw, b->n_axes);
        tx_account(b);
        for (uint8_t a = 0; a < b->n_axes; a++)
            b->ab_seen_valid[a] = 0; /* the decoder starts unsynced (qdec_init_unknown) */
        sim_faults_log(&b->faults, t, SIM_FAULT_SUPPLY, 0, SIM_FAULT_EVENT, v);
    }
}

/* The sensed values the firmware reads at the tick: currents (faults: held, noisy), the
 * winding temperatures (thermal model over the last period), the bridges' fault lines. */
static void sense(sim_board_t *b)
{
    sim_faults_t *fs = &b->faults;
    double ambient = isnan(fs->ambient_C) ? AMBIENT_C : fs->ambient_C;
    for (uint8_t a = 0; a < b->n_axes; a++) {
        if (!fs->current_stuck[a]) {
            double i = b->plant[a].i_A;
            if (fs->current_noise_A[a] > 0.0)
                i += fs->current_noise_A[a] * sim_faults_normal(fs);
            b->hal.current_mA[a] = current_sense_mA(i);
        }
        double P_W = b->i2_sum[a] / b->steps_per_tick * b->plant[a].p.R_ohm;
        b->i2_sum[a] = 0.0;
        plant_thermal_step(&b->thermal[a], P_W, ambient, b->tick_s);
        b->hal.temperature_C[a] = (int16_t)lround(b->thermal[a].T_w_C);
        b->hal.bridge_fault[a] = fs->bridge[a];
        b->plant[a].locked = fs->stall[a];
    }
}

static void control_tick(sim_board_t *b)
{
    sim_faults_update(&b->faults, now_s(b));
    supply(b);
    sense(b);
    if (b->in_reset)
        return;
    b->hal.current_rounds++; /* a new sample at every tick */
    fw_control_tick(&b->fw, b->tick_s);
    if (++b->supervise_ticks >= b->supervise_every) {
        b->supervise_ticks = 0;
        fw_supervise(&b->fw);
    }
    tx_account(b);
}

#define ENCODER_FAULTS                                                                             \
    ((1u << SIM_FAULT_ENCODER_NOISE) | (1u << SIM_FAULT_ENCODER_DEAD) |                            \
     (1u << SIM_FAULT_ENCODER_MISSED))

/* The encoder with its faults (faults.h): a dead channel keeps the level it had when it died (its
 * edges never reach the pins), above the missed-edge rate an edge is lost with the probability
 * that leaves that rate (the next one the firmware sees may then be a double change), and noise
 * pulses flip both channels and back (two undecodable transitions). */
static void deliver_faulty_edges(sim_board_t *b, uint8_t a, int64_t target)
{
    sim_faults_t *fs = &b->faults;
    int64_t c = b->fw_count[a];
    uint8_t seen = b->ab_seen_valid[a] ? b->ab_seen[a] : plant_ab_of_count(c);
    uint8_t dead = fs->dead[a];
    if (dead != b->dead_mask[a]) { /* a channel died (or came back) now: it keeps this level */
        b->dead_mask[a] = dead;
        b->dead_ab[a] = seen;
    }
    uint64_t n = (uint64_t)(c < target ? target - c : c - target);
    b->edges[a] += n;
    double rate = (double)n / b->h_s, above = fs->missed_above[a];
    double p_miss = above > 0.0 && rate > above ? 1.0 - above / rate : 0.0;
    uint32_t missed = 0;
    int64_t dir = c < target ? 1 : -1;
    while (c != target) {
        c += dir;
        uint8_t ab = (uint8_t)((plant_ab_of_count(c) & ~dead) | (b->dead_ab[a] & dead));
        if (ab == seen)
            continue; /* a dead channel's edge: nothing changes on the pins */
        if (p_miss > 0.0 && sim_faults_chance(fs, p_miss)) {
            missed++;
            continue;
        }
        fw_encoder_edge(&b->fw, a, ab);
        seen = ab;
    }
    b->fw_count[a] = c;
    double t = now_s(b);
    if (missed)
        sim_faults_log(fs, t, SIM_FAULT_ENCODER_MISSED, a, SIM_FAULT_EVENT, missed);
    if (sim_faults_chance(fs, fs->noise_hz[a] * b->h_s)) {
        fw_encoder_edge(&b->fw, a, seen ^ 0x3u);
        fw_encoder_edge(&b->fw, a, seen);
        b->glitches[a]++;
        sim_faults_log(fs, t, SIM_FAULT_ENCODER_NOISE, a, SIM_FAULT_EVENT, 1.0);
    }
    b->ab_seen[a] = seen;
    b->ab_seen_valid[a] = 1;
}

/* Every transition between the levels the firmware saw and the shaft's, one channel at a time. */
static void deliver_edges(sim_board_t *b, uint8_t a)
{
    int64_t target = b->plant[a].count;
    if (b->faults.kinds & ENCODER_FAULTS) {
        deliver_faulty_edges(b, a, target);
        return;
    }
    int64_t c = b->fw_count[a];
    if (c == target) {
        return;
    }
    if (b->ab_seen_valid[a]) { /* from a faulty stretch: the firmware's levels, not fw_count's */
        b->ab_seen_valid[a] = 0;
        b->dead_mask[a] = 0;
        deliver_faulty_edges(b, a, target);
        b->ab_seen_valid[a] = 0;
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

/* The bridge's output: the PWM's average of the supply; with its outputs off (a bridge fault)
 * the winding is open, its terminals at the back-EMF, so the current dies out through L/R and
 * the shaft coasts. */
static double bridge_V(const sim_board_t *b, uint8_t a, double volts_per_duty)
{
    if (b->faults.bridge[a])
        return b->plant[a].p.Ke_V_s_per_rad * b->plant[a].omega_rad_s;
    return b->hal.pwm[a] * volts_per_duty;
}

static void physics_step(sim_board_t *b)
{
    const double volts_per_duty = b->v_supply_V / HAL_PWM_MAX;
    if (b->arm) {
        for (uint8_t a = 0; a < b->n_axes; a++) {
            b->voltage_V[a] = bridge_V(b, a, volts_per_duty);
        }
        arm_plant_step(b->arm, b->plant, b->voltage_V);
        for (uint8_t a = 0; a < b->n_axes; a++) {
            b->i2_sum[a] += b->plant[a].i_A * b->plant[a].i_A;
            deliver_edges(b, a);
        }
        return;
    }
    for (uint8_t a = 0; a < b->n_axes; a++) {
        double V = bridge_V(b, a, volts_per_duty);
        b->voltage_V[a] = V;
        plant_step(&b->plant[a], V);
        b->i2_sum[a] += b->plant[a].i_A * b->plant[a].i_A;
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
        if (b->rx_len > 0) {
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
        b->v_nominal_V = b->v_supply_V = cfg->v_supply_V;
        b->paced = cfg->paced_uart != 0;
        double every = nearbyint(FW_SUPERVISE_MS * 1e-3 / period);
        b->supervise_every = every < 1.0 ? 1u : (uint32_t)every;
        sim_faults_init(&b->faults, 0);
        for (uint8_t a = 0; a < b->n_axes; a++)
            plant_thermal_init(&b->thermal[a], &(plant_thermal_params_t){0}, AMBIENT_C);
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
    if (cfg->eeprom != NULL) {
        memcpy(b->hal.eeprom, cfg->eeprom, sizeof b->hal.eeprom);
    }
    for (uint8_t a = 0; a < b->n_axes; a++)
        b->hal.temperature_C[a] = (int16_t)AMBIENT_C;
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
    double t = now_s(b);
    sim_faults_t *fs = &b->faults;
    for (uint32_t k = 0; k < len; k++) {
        int byte = fs->kinds ? sim_faults_wire_byte(fs, t, 0, data[k]) : data[k];
        if (byte < 0)
            continue;
        double delay = fs->kinds ? sim_faults_wire_delay_s(fs) : 0.0;
        if (!b->paced && delay == 0.0 && b->rx_len == 0) { /* at once: the answer is readable */
            if (!b->in_reset) {
                sim_hal_select(&b->hal);
                feed(b, (uint8_t)byte);
                sim_hal_select(NULL);
            }
            continue;
        }
        if (b->rx_len == RX_CAP) {
            b->hal.rx_overruns += len - k; /* the queue is full: those are lost */
            break;
        }
        /* a byte behind others follows them back to back, unless a delay holds it longer */
        double ready = b->rx_len == 0 || delay > 0.0 ? t + delay : 0.0;
        ready = fmax(ready, b->rx_last_ready_s);
        b->rx_last_ready_s = ready;
        uint32_t at = (b->rx_head + b->rx_len) % RX_CAP;
        b->rx[at] = (uint8_t)byte;
        b->rx_ready_s[at] = ready;
        b->rx_len++;
    }
    if (b->rx_len > 0 && !b->paced) { /* delayed bytes already due (delay 0 behind a queue) */
        sim_hal_select(&b->hal);
        uart_due(b);
        sim_hal_select(NULL);
    }
}

uint32_t sim_board_tx(sim_board_t *b, uint8_t *out, uint32_t cap)
{
    double t = now_s(b);
    uint32_t ready = 0;
    while (ready < b->hal.tx_len && ready < cap &&
           b->tx_ready_s[(b->hal.tx_head + ready) % SIM_HAL_TX_CAP] <= t)
        ready++;
    uint32_t n = sim_hal_tx_take(&b->hal, out, ready);
    if (!b->faults.kinds)
        return n;
    uint32_t kept = 0;
    for (uint32_t k = 0; k < n; k++) {
        int byte = sim_faults_wire_byte(&b->faults, t, 1, out[k]);
        if (byte >= 0)
            out[kept++] = (uint8_t)byte;
    }
    return kept;
}

double sim_board_tx_due_s(const sim_board_t *b)
{
    return b->hal.tx_len ? b->tx_ready_s[b->hal.tx_head] : INFINITY;
}

double sim_board_rx_due_s(const sim_board_t *b)
{
    /* the queue's bytes follow each other on the wire: walk it as uart_due will */
    double free_s = b->rx_free_s, done = INFINITY;
    for (uint32_t j = 0; j < b->rx_len; j++) {
        double ready = b->rx_ready_s[(b->rx_head + j) % RX_CAP];
        done = b->paced ? fmax(ready, free_s) + byte_s(b) : ready;
        free_s = done;
    }
    return done;
}

uint32_t sim_board_tx_dropped(const sim_board_t *b)
{
    return b->hal.tx_dropped;
}

uint32_t sim_board_baud(const sim_board_t *b)
{
    return b->hal.baud;
}

uint32_t sim_board_eeprom_size(void)
{
    return HAL_EEPROM_SIZE;
}

uint32_t sim_board_eeprom(const sim_board_t *b, uint8_t *out, uint32_t cap)
{
    uint32_t n = cap < HAL_EEPROM_SIZE ? cap : HAL_EEPROM_SIZE;
    memcpy(out, b->hal.eeprom, n);
    return n;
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
    out->winding_C = b->thermal[axis].T_w_C;
    out->housing_C = b->thermal[axis].T_h_C;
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

int sim_board_set_fault_seed(sim_board_t *b, uint64_t seed)
{
    if (b->faults.n != 0)
        return -1; /* the generator's draws depend on the schedule from the start */
    sim_faults_init(&b->faults, seed);
    return 0;
}

int sim_board_add_fault(sim_board_t *b, const sim_fault_t *f)
{
    if (f->axis >= b->n_axes && f->kind >= SIM_FAULT_ENCODER_NOISE && f->kind <= SIM_FAULT_BRIDGE)
        return -1;
    if (b->arm && f->kind == SIM_FAULT_STALL)
        return -2; /* the arm's joints move together: csrc/arm.h has no locked joint */
    int err = sim_faults_add(&b->faults, f);
    if (err == 0) /* a fault from now on acts now, not at the next tick */
        sim_faults_update(&b->faults, now_s(b));
    return err;
}

int sim_board_fault_event(sim_board_t *b, sim_fault_event_t *out)
{
    return sim_faults_log_take(&b->faults, out);
}

uint32_t sim_board_fault_events_lost(const sim_board_t *b)
{
    return b->faults.log_lost;
}

int sim_board_set_thermal(sim_board_t *b, uint32_t axis, const plant_thermal_params_t *p)
{
    if (axis >= b->n_axes)
        return -1;
    double T = b->thermal[axis].T_w_C;
    return plant_thermal_init(&b->thermal[axis], p, T);
}

uint32_t sim_board_resets(const sim_board_t *b)
{
    return b->resets;
}

int sim_board_inject_encoder_glitch(sim_board_t *b, uint32_t axis)
{
    if (axis >= b->n_axes) {
        return -1;
    }
    uint8_t ab = b->ab_seen_valid[axis] ? b->ab_seen[axis] : plant_ab_of_count(b->fw_count[axis]);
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
