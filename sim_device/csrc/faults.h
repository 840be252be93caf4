/* faults.h -- the world going wrong on purpose: a schedule of faults on the wire, the encoders,
 * the current sense, the motors, the bridges and the supply, every random draw from one seeded
 * generator (the same seed and schedule give the same run), every fault's start and end and every
 * event it causes logged in simulated time.  Shared by the native board (board.c) and the avr
 * tier (sim_device/avr/harness.c); each applies the active set where its wire and pins are.
 *
 * A fault is active in [start_s, end_s) of the board's time (end_s = INFINITY: to the end).
 * sim_faults_update(t) recomputes the active set; the board calls it every control period (the
 * schedule's resolution: 1 ms), then reads the fields below.  Several faults of one kind: the
 * last one added that is active wins.
 */
#ifndef SIM_FAULTS_H
#define SIM_FAULTS_H

#include <stdint.h>

#define SIM_FAULTS_MAX 32u
#define SIM_FAULTS_AXES 8u
#define SIM_FAULT_LOG_CAP 4096u

/* each kind's comment starts with its --fault spec name (sim_device/faults.py KINDS; a test
 * keeps the two in step) */
typedef enum {
    SIM_FAULT_BYTE_LOSS = 0,  /* loss: value: probability a byte is lost, each direction */
    SIM_FAULT_BIT_FLIP,       /* flip: value: probability a byte arrives with a bit flipped */
    SIM_FAULT_DELAY,          /* delay: value: delay added to every byte, s, each direction */
    SIM_FAULT_JITTER,         /* jitter: value: a further delay, uniform in [0, value) s */
    SIM_FAULT_ENCODER_NOISE,  /* noise: axis; value: pulses a second (Poisson), both channels */
    SIM_FAULT_ENCODER_DEAD,   /* dead: axis; value: 1 channel A, 2 channel B, stuck at its level */
    SIM_FAULT_ENCODER_MISSED, /* missed: axis; value: edges/s above which edges are missed */
    SIM_FAULT_CURRENT_STUCK,  /* current-stuck: axis: the current sense holds its reading */
    SIM_FAULT_CURRENT_NOISE,  /* current-noise: axis; value: RMS noise on the current sense, A */
    SIM_FAULT_STALL,          /* stall: axis: the rotor locked */
    SIM_FAULT_BRIDGE,         /* bridge: axis: the bridge's outputs off (winding open), DIAG low */
    SIM_FAULT_SUPPLY,         /* supply: value: the supply, V (below the brown-out: a reset) */
    SIM_FAULT_AMBIENT,        /* ambient: value: the motors' ambient temperature, deg C */
    SIM_FAULT_KINDS
} sim_fault_kind_t;

/* What a log entry records */
enum {
    SIM_FAULT_ENDS = 0,   /* the fault stopped being active */
    SIM_FAULT_STARTS = 1, /* ... became active */
    SIM_FAULT_EVENT = 2,  /* something it did: a byte lost (value: the byte; axis 0 host to
                           * board, 1 board to host), a bit flipped (value: the byte after),
                           * a noise pulse, edges missed in a step (value: how many), a reset */
};

typedef struct {
    uint32_t kind;  /* sim_fault_kind_t */
    uint32_t axis;  /* 0-based; ignored by the wire and supply faults */
    double value;
    double start_s, end_s;
} sim_fault_t;

typedef struct {
    double t_s;
    uint32_t kind, axis, what;
    double value;
} sim_fault_event_t;

typedef struct {
    sim_fault_t f[SIM_FAULTS_MAX];
    uint8_t on[SIM_FAULTS_MAX]; /* active at the last update */
    uint32_t n;
    uint64_t rng; /* xorshift64* state, never 0 */
    /* the active set, as the board reads it */
    uint32_t kinds;  /* bit per sim_fault_kind_t active (a quick "nothing to do") */
    double loss, flip, delay_s, jitter_s;
    double noise_hz[SIM_FAULTS_AXES];
    uint8_t dead[SIM_FAULTS_AXES];  /* bits of the dead channels: 2 = A, 1 = B (the ab bits) */
    double missed_above[SIM_FAULTS_AXES];
    uint8_t current_stuck[SIM_FAULTS_AXES];
    double current_noise_A[SIM_FAULTS_AXES];
    uint8_t stall[SIM_FAULTS_AXES], bridge[SIM_FAULTS_AXES];
    double supply_V, ambient_C; /* NAN: not set by a fault */
    /* the log, a ring the caller drains */
    sim_fault_event_t log[SIM_FAULT_LOG_CAP];
    uint32_t log_head, log_len, log_lost;
} sim_faults_t;

void sim_faults_init(sim_faults_t *s, uint64_t seed);
/* 0, or -1 (full, an unknown kind, an axis beyond SIM_FAULTS_AXES, end before start, a value out
 * of its kind's range: a probability outside [0, 1], a negative time, rate or voltage). */
int sim_faults_add(sim_faults_t *s, const sim_fault_t *f);
/* The active set at t (logging the starts and ends since the last update). */
void sim_faults_update(sim_faults_t *s, double t_s);

/* Draws: uniform in [0, 1), normal N(0, 1), a Bernoulli trial. */
double sim_faults_uniform(sim_faults_t *s);
double sim_faults_normal(sim_faults_t *s);
int sim_faults_chance(sim_faults_t *s, double p);

/* A byte crossing the wire now (dir 0: host to board, 1: board to host): -1 if it is lost, else
 * the byte as it arrives (a bit flipped maybe); and the delay it takes, s (>= 0). */
int sim_faults_wire_byte(sim_faults_t *s, double t_s, uint32_t dir, uint8_t byte);
double sim_faults_wire_delay_s(sim_faults_t *s);

void sim_faults_log(sim_faults_t *s, double t_s, uint32_t kind, uint32_t axis, uint32_t what,
                    double value);
/* The oldest log entry into *out: 1, or 0 if none. */
int sim_faults_log_take(sim_faults_t *s, sim_fault_event_t *out);

#endif
