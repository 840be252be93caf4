"""firmware/arduino/axis_tick_avr.S against axis.c's axis_tick_c, in simavr: from the same random
axis state both leave the same state, byte for byte, and return the same PWM.

The states are what a running axis can hold (a mode, torque, the period's coefficients of the
observer and the PID, a profile inside a phase with t1 <= t2 <= t3, limits the axis sets), drawn so
that about half take the assembly's path and the rest each of its ways out (another period, mode,
torque off, no previous measurement, a phase ending, the shaft past the PID's rebase distance);
within the path every branch is taken: positive and negative errors, windup, the integrator
clamped, the output clamped, overload counting and tripping, the shutdown. Then the same for three
axes in one axis_tick_all, whose loop leaves and re-enters the assembly axis by axis: all three on
the path, some, and another period."""

from __future__ import annotations

import re
import struct

from avr_support import ROOT, check_program, requires_avr
from avr_support import u32 as read_u32
from dxl_wire import sync_write

pytestmark = requires_avr()

N = 3000

AXIS_TICK_CHECK_C = r"""
#include <stdint.h>
#include <string.h>
#include "axis.h"

#define N @N@u
volatile uint32_t hb_checked, hb_bad, hb_fast, hb_done, hb_windup, hb_iclamp, hb_oclamp,
    hb_overload, hb_tripped, hb_neg_e, hb_pull, hb_done_profile, hb_all_checked, hb_all_bad,
    hb_all_mixed, hb_all_fast, hb_all_period;
volatile uint16_t hb_bad_k, hb_bad_off;

static uint32_t rnd = 2024u;
static uint32_t next(void)
{
    rnd = rnd * 1103515245u + 12345u;
    return rnd ^ (rnd >> 16);
}
static int32_t span(uint8_t bits) /* a signed value of up to bits bits */
{
    return (int32_t)next() >> (31u - bits % 31u);
}
static uint32_t pick(uint32_t n)
{
    return next() % n;
}

static void random_axis(axis_t *ax, float dt)
{
    /* random bytes up to the current loop's part (modes 0 and 5 only, which neither form of
     * these ticks reads or writes: it stays as the copies have it) */
    for (uint8_t *b = (uint8_t *)ax; b < (uint8_t *)&ax->cur_pid; b++)
        *b = (uint8_t)next();
    ax->qdec.count = (int32_t)next();
    ax->qdec.error = pick(8) == 0;
    ax->hw_error = pick(4) == 0 ? (uint8_t)next() : 0u;
    ax->cfg.shutdown_mask = pick(2) ? 0x34u : 0u;
    ax->torque_on = pick(16) != 0;
    static const axis_mode_t modes[] = {AXIS_MODE_POSITION, AXIS_MODE_EXTENDED_POSITION,
                                        AXIS_MODE_POSITION, AXIS_MODE_VELOCITY, AXIS_MODE_PWM};
    ax->mode = modes[pick(5)];
    ax->dt_s = dt;
    ax->dt_us = 1000u;
    ax->cfg.pwm_limit = (int16_t)pick(886);
    ax->overload_us = pick(4) == 0 ? 999000u + pick(3000) : pick(2) ? 0u : next() >> 8;
    /* the shaft within the rebase distance of the origin, mostly */
    static const int32_t meas_edge[] = {65536, 65537, -65536, -65537, 65535, -65535, 0, 1};
    int32_t meas = pick(8) == 0 ? meas_edge[pick(8)] : pick(16) == 0 ? span(24) : span(17) / 2;
    ax->pid_origin = (int32_t)((uint32_t)ax->qdec.count - (uint32_t)meas);

    vel_est_t *v = &ax->vel;
    v->count_ref = (int32_t)((uint32_t)ax->qdec.count - (uint32_t)span(pick(2) ? 4 : 16));
    static const int32_t delta_edge[] = {16384, 16385, -16384, -16385, 65536, -65536, 16383,
                                         -16383};
    if (pick(8) == 0) /* the clamp's edges, count - count_ref */
        v->count_ref = (int32_t)((uint32_t)ax->qdec.count - (uint32_t)delta_edge[pick(8)]);
    v->r_q16 = pick(8) == 0 ? span(29) : span(17);
    v->w_q18 = pick(8) == 0 ? span(29) : span(22);
    ax->stall_w_q18 = pick(4) == 0 ? (int32_t)(next() >> 1) : 536739; /* 2047.5 counts/s at 1 ms */
    v->dtc.slot[0].dt_s = pick(32) == 0 ? 0.002f : dt; /* = ax->dt_s after any tick ... */
    if (v->dtc.slot[0].dt_s != dt)
        ax->dt_s = v->dtc.slot[0].dt_s; /* ... (the observer runs on every tick) */
    for (uint8_t i = 0; i < 3; i++)
        v->dtc.slot[0].c[i] = pid_coef((float)(next() >> 8) / (float)(1L << (20u + pick(8))));

    profile_t *p = &ax->profile;
    p->done = pick(4) == 0;
    /* the trajectory near the shaft, mostly: an error of a few counts */
    p->pos_counts = (int32_t)((uint32_t)ax->qdec.count + (uint32_t)span(pick(4) ? 4 : 30));
    static const int32_t sp_edge[] = {0x3FFFFF, 0x400000, -0x3FFFFF, -0x400000, -0x400001,
                                      0x3FFFFE, -0x3FFFFE, 0x7FFFFFFF};
    if (pick(8) == 0) /* the setpoint's clamp edges, x_profile - origin */
        p->pos_counts = (int32_t)((uint32_t)ax->pid_origin + (uint32_t)sp_edge[pick(8)]);
    p->vel_q8 = span(24);
    p->t1_us = next() >> 12;
    p->t2_us = p->t1_us + (next() >> (12 + pick(8)));
    p->t3_us = p->t2_us + (next() >> (12 + pick(8)));
    p->inc_dt_us = pick(16) == 0 ? 500u : 1000u;
    uint8_t phase = (uint8_t)(PROFILE_PHASE_RAMP + pick(3)); /* ramp, cruise or brake */
    uint32_t lo = phase == PROFILE_PHASE_RAMP ? 0u : phase == PROFILE_PHASE_CRUISE ? p->t1_us
                                                                                  : p->t2_us;
    uint32_t hi = phase == PROFILE_PHASE_RAMP ? p->t1_us : phase == PROFILE_PHASE_CRUISE ? p->t2_us
                                                                                        : p->t3_us;
    p->t_us = lo + (hi > lo ? pick(hi - lo) : 0u);
    if (pick(8) == 0)
        p->t_us = hi - 1000u + pick(2); /* the phase ends at this tick, or one us later */
    p->phase = pick(32) == 0 ? (uint8_t)pick(PROFILE_PHASE_DONE + 1u) : phase;
    /* the usual ticks left in the phase (profile.c profile_run), at times none or any */
    p->run = hi > p->t_us && p->inc_dt_us != 0u ? (uint16_t)((hi - p->t_us - 1u) / p->inc_dt_us)
                                                 : 0u;
    if (pick(16) == 0)
        p->run = (uint16_t)next();
    p->run0 = (uint16_t)(p->run + pick(200));
    p->dx.counts = span(6);
    p->ddx.counts = span(1);
    p->dv_q8 = span(14);
    if (p->phase == 2u) { /* cruise: profile_enter's increments of a = 0 */
        p->ddx = (profile_q32_t){0, 0u};
        p->dv_q8 = 0;
    }

    pid_ctrl_t *c = &ax->pos_pid;
    int32_t lim = (int32_t)ax->cfg.pwm_limit << 16;
    c->out_min = -lim;
    c->out_max = lim;
    c->i_min = -lim;
    c->i_max = lim;
    c->integ = pick(4) == 0 ? (pick(2) ? lim : -lim) - span(14) /* near its clamp */
                            : (int32_t)(((int64_t)span(16) * lim) >> 15);
    c->deriv = span(pick(2) ? 16 : 28);
    c->prev_meas = meas * 256 - span(pick(2) ? 12 : 20);
    c->has_prev = pick(16) != 0;
    c->c_kp = pid_coef((float)(next() >> 8) / (float)(1L << (12u + pick(16))));
    c->dtc.slot[0].dt_s = pick(32) == 0 ? 0.0005f : dt;
    for (uint8_t i = 0; i < 3; i++)
        c->dtc.slot[0].c[i] = pid_coef((float)(next() >> 8) / (float)(1L << (10u + pick(18))));
    /* as the last tick leaves it: it ran the position loop (at the observer's period) */
    ax->fast = ax->torque_on &&
               (ax->mode == AXIS_MODE_POSITION || ax->mode == AXIS_MODE_EXTENDED_POSITION) &&
               c->has_prev && pid_same_dt(c->dtc.slot[0].dt_s, ax->vel.dtc.slot[0].dt_s);
}

/* the assembly's path, as its header states it */
static int fast(const axis_t *ax, float dt)
{
    const profile_t *p = &ax->profile;
    int32_t meas = (int32_t)((uint32_t)ax->qdec.count - (uint32_t)ax->pid_origin);
    return ax->fast && pid_same_dt(ax->vel.dtc.slot[0].dt_s, dt) && meas <= 65536 &&
           meas >= -65536 &&
           (p->done || (p->run != 0u && p->inc_dt_us == 1000u));
}

int main(void)
{
    const float dt = 0.001f;
    for (uint32_t k = 0; k < N; k++) {
        static axis_t a, b, s0;
        random_axis(&a, dt);
        b = s0 = a;
        int is_fast = fast(&a, dt);
        int16_t ua = axis_tick(&a, dt), ub = axis_tick_c(&b, dt);
        hb_fast += (uint32_t)is_fast;
        if (is_fast) {
            const pid_ctrl_t *c = &a.pos_pid;
            int at_limit = c->out == c->out_max || c->out == c->out_min;
            hb_windup += at_limit && c->integ == s0.pos_pid.integ;
            hb_iclamp += c->integ == c->i_max || c->integ == c->i_min;
            hb_oclamp += at_limit;
            hb_overload += a.overload_us != 0u;
            hb_tripped += (s0.hw_error & 0x20u) == 0u && (a.hw_error & 0x20u) != 0u && !a.torque_on;
            hb_neg_e += c->prev_err < 0;
            hb_pull += a.vel.w_q18 != s0.vel.w_q18;
            hb_done_profile += a.profile.done;
        }
        if (ua != ub || memcmp(&a, &b, sizeof a) != 0) {
            hb_bad++;
            hb_bad_k = (uint16_t)k;
            for (uint16_t i = 0; i < sizeof a; i++)
                if (((uint8_t *)&a)[i] != ((uint8_t *)&b)[i]) {
                    hb_bad_off = i;
                    break;
                }
        }
        hb_checked++;
    }
    /* axis_tick_all: the axes' ticks are one loop that goes in and out of axis_tick_c axis by
     * axis. Every axis's observer ran at the last call, so their slot 0 periods agree. */
    for (uint32_t k = 0; k < N / 3u; k++) {
        static axis_t a[3], b[3];
        uint8_t n_fast = 0;
        for (uint8_t j = 0; j < 3u; j++) {
            random_axis(&a[j], dt);
            a[j].vel.dtc.slot[0].dt_s = a[0].vel.dtc.slot[0].dt_s;
            a[j].dt_s = a[0].dt_s;
            n_fast += (uint8_t)fast(&a[j], dt);
        }
        memcpy(b, a, sizeof a);
        hb_all_period += a[0].vel.dtc.slot[0].dt_s != dt;
        axis_tick_all(a, 3u, dt);
        for (uint8_t j = 0; j < 3u; j++)
            axis_tick_c(&b[j], dt);
        hb_all_fast += n_fast == 3u;
        hb_all_mixed += n_fast != 0u && n_fast != 3u;
        hb_all_bad += memcmp(a, b, sizeof a) != 0;
        hb_all_checked++;
    }
    hb_done = 1u;
    for (;;) {
    }
}
""".replace("@N@", str(N))


def test_axis_tick_assembly_leaves_the_state_axis_tick_c_leaves(tmp_path):
    core = ROOT / "firmware" / "core"
    flags = ["-include", str(ROOT / "firmware" / "arduino" / "board_config.h"), f"-I{core}",
             f"-I{ROOT}/firmware/hal", f"-I{ROOT}/firmware/arduino"]
    sources = [*(core / f for f in ("axis.c", "pid.c", "profile.c", "velocity.c", "quadrature.c",
                                    "numeric.c")),
               *sorted((ROOT / "firmware" / "arduino").glob("*.S"))]
    # (39.6 s of the chip's time before the current loop came, 41.4 s with it: its axis_t is
    # larger to copy and compare)
    with check_program(tmp_path, AXIS_TICK_CHECK_C, sources, flags, max_s=60.0) as board:
        def u32(name: str) -> int:
            return read_u32(board, name)

        assert u32("hb_checked") == N
        bad = u32("hb_bad")
        k, off = struct.unpack("<HH", board.peek(board.symbol("hb_bad_k"), 2)
                               + board.peek(board.symbol("hb_bad_off"), 2))
        assert bad == 0, f"{bad} states differ, e.g. state {k} at byte {off} of axis_t"
        counts = {name: u32(f"hb_{name}") for name in (
            "fast", "windup", "iclamp", "oclamp", "overload", "tripped", "neg_e", "pull",
            "done_profile")}
        print(counts)
        assert 0.3 * N < counts["fast"] < 0.8 * N
        assert all(v >= 10 for v in counts.values()), counts
        # three axes in one axis_tick_all: the same states as axis_tick_c on each
        assert u32("hb_all_checked") == N // 3
        assert u32("hb_all_bad") == 0
        calls = {name: u32(f"hb_all_{name}") for name in ("fast", "mixed", "period")}
        print(calls)
        assert all(v >= 10 for v in calls.values()), calls


# the offsets the assembly uses (plain numbers; the Mega keeps two dt slots)
LAYOUT = {m[1]: int(m[2]) for m in re.finditer(
    r"#define (\w+) (\d+)\b", (ROOT / "firmware/arduino/axis_avr_layout.h").read_text())}


def test_a_late_loop_runs_the_missed_periods_one_by_one():
    """A 3-axis SYNC_WRITE of goals takes the Mega's loop ~2.5 ms: the control periods it missed
    run after it, each of one period (hilbridge.ino), so the loops keep their period's
    coefficients: while goals stream, none is computed again (pid_coef is not called; a tick of
    n periods recomputed them and ran late again), the observer's slot 0 stays 1 ms, and
    Realtime Tick counts every ms."""
    from host.dynamixel import protocol as dxl
    from sim_device.avr import AvrBoard

    def realtime_ms(b) -> int:
        status = b.transact(dxl.build_packet(1, dxl.READ, struct.pack("<HH", 120, 2)))
        return struct.unpack("<H", status[9:11])[0]

    ids = (1, 2, 3)
    with AvrBoard(axes=3) as b:
        for addr, size, value in ((108, 4, 200_000), (112, 4, 20_000), (64, 1, 1)):
            b.write(sync_write(addr, size, {i: value for i in ids}))
            b.step(0.005)
        b.step(0.02)
        late0 = struct.unpack("<H", b.peek(b.symbol("hb_ticks_late"), 2))[0]
        ms0 = realtime_ms(b)
        b.probe(0, "pid_coef")  # (one probe at a time: an active one hides the others' calls)
        for k in range(8):
            b.write(sync_write(116, 4, {i: (4000 if k % 2 == 0 else -4000) * i for i in ids}))
            b.step(0.05)
        coefs = b.probe_stats(0)
        b.probe(0, None)
        ms = realtime_ms(b) - ms0
        late = struct.unpack("<H", b.peek(b.symbol("hb_ticks_late"), 2))[0] - late0
        axis0 = b.symbol("hb_fw") + 1  # fw_t: n_axes, then axis[0]
        slot0_dt = b.peek(axis0 + LAYOUT["AX_VEL"] + LAYOUT["VEL_SLOT0_DT"], 4)
    print(f"8 goal SYNC_WRITEs in 0.4 s: {late} periods ran late; pid_coef calls {coefs.count}; "
          f"Realtime Tick +{ms} ms")
    assert late >= 8  # each packet made the loop late
    assert coefs.count == 0
    assert slot0_dt == struct.pack("<f", 0.001)
    assert 400 <= ms <= 402  # (the reads themselves take a little time)
