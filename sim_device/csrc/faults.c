/* faults.c -- the fault schedule, its generator and its log; see faults.h. */
#include "faults.h"

#include <math.h>
#include <string.h>

void sim_faults_init(sim_faults_t *s, uint64_t seed)
{
    memset(s, 0, sizeof *s);
    /* splitmix64 of the seed: any seed (0 too) gives a non-zero, well mixed state */
    uint64_t z = seed + 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    s->rng = z ? z : 0x2545F4914F6CDD1Dull;
    s->supply_V = NAN;
    s->ambient_C = NAN;
}

static int value_ok(const sim_fault_t *f)
{
    double v = f->value;
    switch (f->kind) {
    case SIM_FAULT_BYTE_LOSS:
    case SIM_FAULT_BIT_FLIP:
        return v >= 0.0 && v <= 1.0;
    case SIM_FAULT_ENCODER_DEAD:
        return v == 1.0 || v == 2.0;
    case SIM_FAULT_CURRENT_STUCK:
    case SIM_FAULT_STALL:
    case SIM_FAULT_BRIDGE:
        return 1;
    case SIM_FAULT_AMBIENT:
        return v > -273.15 && v < 1000.0;
    default: /* delays, rates, noise, the supply */
        return v >= 0.0 && isfinite(v);
    }
}

int sim_faults_add(sim_faults_t *s, const sim_fault_t *f)
{
    if (s->n == SIM_FAULTS_MAX || f->kind >= SIM_FAULT_KINDS || f->axis >= SIM_FAULTS_AXES ||
        !(f->start_s >= 0.0) || !(f->end_s > f->start_s) || !value_ok(f))
        return -1;
    s->f[s->n] = *f;
    s->on[s->n] = 0;
    s->n++;
    return 0;
}

void sim_faults_log(sim_faults_t *s, double t_s, uint32_t kind, uint32_t axis, uint32_t what,
                    double value)
{
    if (s->log_len == SIM_FAULT_LOG_CAP) {
        s->log_lost++;
        return;
    }
    s->log[(s->log_head + s->log_len) % SIM_FAULT_LOG_CAP] =
        (sim_fault_event_t){t_s, kind, axis, what, value};
    s->log_len++;
}

int sim_faults_log_take(sim_faults_t *s, sim_fault_event_t *out)
{
    if (s->log_len == 0)
        return 0;
    *out = s->log[s->log_head];
    s->log_head = (s->log_head + 1) % SIM_FAULT_LOG_CAP;
    s->log_len--;
    return 1;
}

/* One active fault into the set. */
static void apply(sim_faults_t *s, const sim_fault_t *f)
{
    uint32_t a = f->axis;
    s->kinds |= 1u << f->kind;
    switch (f->kind) {
    case SIM_FAULT_BYTE_LOSS: s->loss = f->value; break;
    case SIM_FAULT_BIT_FLIP: s->flip = f->value; break;
    case SIM_FAULT_DELAY: s->delay_s = f->value; break;
    case SIM_FAULT_JITTER: s->jitter_s = f->value; break;
    case SIM_FAULT_ENCODER_NOISE: s->noise_hz[a] = f->value; break;
    case SIM_FAULT_ENCODER_DEAD: s->dead[a] = f->value == 1.0 ? 2u : 1u; break;
    case SIM_FAULT_ENCODER_MISSED: s->missed_above[a] = f->value; break;
    case SIM_FAULT_CURRENT_STUCK: s->current_stuck[a] = 1u; break;
    case SIM_FAULT_CURRENT_NOISE: s->current_noise_A[a] = f->value; break;
    case SIM_FAULT_STALL: s->stall[a] = 1u; break;
    case SIM_FAULT_BRIDGE: s->bridge[a] = 1u; break;
    case SIM_FAULT_SUPPLY: s->supply_V = f->value; break;
    case SIM_FAULT_AMBIENT: s->ambient_C = f->value; break;
    default: break;
    }
}

void sim_faults_update(sim_faults_t *s, double t_s)
{
    s->kinds = 0;
    s->loss = s->flip = s->delay_s = s->jitter_s = 0.0;
    memset(s->noise_hz, 0, sizeof s->noise_hz);
    memset(s->dead, 0, sizeof s->dead);
    memset(s->missed_above, 0, sizeof s->missed_above);
    memset(s->current_stuck, 0, sizeof s->current_stuck);
    memset(s->current_noise_A, 0, sizeof s->current_noise_A);
    memset(s->stall, 0, sizeof s->stall);
    memset(s->bridge, 0, sizeof s->bridge);
    s->supply_V = NAN;
    s->ambient_C = NAN;
    for (uint32_t k = 0; k < s->n; k++) {
        const sim_fault_t *f = &s->f[k];
        uint8_t on = t_s >= f->start_s && t_s < f->end_s;
        if (on != s->on[k]) {
            sim_faults_log(s, t_s, f->kind, f->axis, on ? SIM_FAULT_STARTS : SIM_FAULT_ENDS,
                           f->value);
            s->on[k] = on;
        }
        if (on)
            apply(s, f);
    }
}

/* xorshift64* (Vigna 2016): the top 53 bits as a double in [0, 1). */
double sim_faults_uniform(sim_faults_t *s)
{
    uint64_t x = s->rng;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    s->rng = x;
    return (double)((x * 0x2545F4914F6CDD1Dull) >> 11) * 0x1.0p-53;
}

double sim_faults_normal(sim_faults_t *s)
{
    /* Box-Muller: u1 in (0, 1] */
    double u1 = 1.0 - sim_faults_uniform(s), u2 = sim_faults_uniform(s);
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

int sim_faults_chance(sim_faults_t *s, double p)
{
    return p > 0.0 && sim_faults_uniform(s) < p;
}

int sim_faults_wire_byte(sim_faults_t *s, double t_s, uint32_t dir, uint8_t byte)
{
    if (sim_faults_chance(s, s->loss)) {
        sim_faults_log(s, t_s, SIM_FAULT_BYTE_LOSS, dir, SIM_FAULT_EVENT, byte);
        return -1;
    }
    if (sim_faults_chance(s, s->flip)) {
        byte ^= (uint8_t)(1u << (uint32_t)(sim_faults_uniform(s) * 8.0));
        sim_faults_log(s, t_s, SIM_FAULT_BIT_FLIP, dir, SIM_FAULT_EVENT, byte);
    }
    return byte;
}

double sim_faults_wire_delay_s(sim_faults_t *s)
{
    return s->delay_s + (s->jitter_s > 0.0 ? s->jitter_s * sim_faults_uniform(s) : 0.0);
}
