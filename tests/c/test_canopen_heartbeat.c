/* Heartbeat consumer 0x1016 and the drive's reaction 0x6007 (CiA 301 / 402), driven as a master
 * would: SDO configuration, heartbeats of producer 0x7F into fw_can_rx, then silence. */
#include <string.h>

#include "co_client.h"
#include "harness.h"

static fw_t fw;

#define MASTER 0x7Fu
#define WATCH(id, ms) (((uint32_t)(id) << 16) | (ms))

static uint32_t sdo_write(uint16_t index, uint8_t sub, uint32_t value, uint8_t size)
{
    return coc_sdo_write(&fw, 1, index, sub, value, size);
}

static int64_t sdo_value(uint16_t index, uint8_t sub)
{
    int64_t v = -1;
    CHECK_EQ_INT(coc_sdo_read(&fw, 1, index, sub, &v), 0);
    return v;
}

static void heartbeat(uint8_t id)
{
    uint8_t state = 0x05;
    coc_send(&fw, (uint16_t)(0x700 + id), &state, 1);
}

/* The EMCY error codes node 1 sent since the last clear, in order; their count. */
static int emcy_codes(uint16_t *codes, int cap)
{
    int n = 0;
    for (uint16_t i = 0; i < hal_test_can_len && n < cap; i++)
        if (hal_test_can[i].cob_id == 0x081)
            codes[n++] = (uint16_t)coc_le(hal_test_can[i].data, 2);
    return n;
}

/* Ticks of 1 ms until node 1 sends an EMCY (at most limit): their count, limit + 1 if none. */
static unsigned ms_to_emcy(unsigned limit)
{
    hal_test_can_clear();
    for (unsigned ms = 1; ms <= limit; ms++) {
        coc_tick_ms(&fw, 1);
        if (coc_count(0x081) > 0)
            return ms;
    }
    return limit + 1u;
}

/* Controlword 0x80 by SDO; its answer comes with the fault reset's EMCY (coc_sdo_write wants
 * the answer alone). */
static void fault_reset(void)
{
    uint8_t req[8] = {0x2B, 0x40, 0x60, 0x00, 0x80, 0x00};
    coc_send(&fw, 0x601, req, 8);
    const hal_test_can_frame_t *r = coc_last(0x581);
    CHECK(r != NULL);
    CHECK_EQ_INT(r->data[0], 0x60);
}

static void boot_enabled(void)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sdo_write(0x6040, 0, 0x06, 2), 0);
    CHECK_EQ_INT(sdo_write(0x6040, 0, 0x0F, 2), 0);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x6F, 0x27); /* OPERATION ENABLED */
}

TEST(canopen_heartbeat_event_one_tick_after_the_consumer_time)
{
    boot_enabled();
    CHECK_EQ_INT(sdo_write(0x1016, 1, WATCH(MASTER, 50), 4), 0);
    /* no heartbeat yet: monitoring has not started */
    CHECK_EQ_INT(ms_to_emcy(500), 501);
    /* heartbeats every 50 ms are in time; the consumer's time counts from the last one */
    for (int k = 0; k < 20; k++) {
        heartbeat(MASTER);
        CHECK_EQ_INT(ms_to_emcy(50), 51);
    }
    heartbeat(MASTER);
    CHECK_EQ_INT(ms_to_emcy(100), 51); /* 50 ms in time, the event at the next tick */
    uint16_t codes[4];
    CHECK_EQ_INT(emcy_codes(codes, 4), 1);
    CHECK_EQ_INT(codes[0], 0x8130);
    const hal_test_can_frame_t *e = coc_last(0x081);
    CHECK_EQ_INT(e->len, 8);
    CHECK_EQ_INT(e->data[2], 0x11); /* error register: generic + communication */
    /* fault (0x6007 default 1): the axis stood, so FAULT and torque off at the next tick */
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, 0x08);
    CHECK_EQ_INT(sdo_value(0x603F, 0), 0x8130);
    CHECK_EQ_INT(sdo_value(0x1001, 0), 0x11);
    CHECK(!fw.axis[0].torque_on);
    CHECK_EQ_INT(hal_test_pwm[0], 0);
    /* one event per silence */
    CHECK_EQ_INT(ms_to_emcy(500), 501);
    /* heartbeats again: no error reset EMCY while the fault stands; its reset clears it */
    heartbeat(MASTER);
    CHECK_EQ_INT(ms_to_emcy(10), 11);
    hal_test_can_clear();
    fault_reset();
    CHECK_EQ_INT(emcy_codes(codes, 4), 1);
    CHECK_EQ_INT(codes[0], 0x0000);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, 0x40); /* SWITCH ON DISABLED */
    CHECK_EQ_INT(sdo_value(0x603F, 0), 0);
    CHECK_EQ_INT(sdo_value(0x1001, 0), 0);
    /* the heartbeat after the event re-armed monitoring: 10 ms ago */
    CHECK_EQ_INT(ms_to_emcy(100), 41);
}

TEST(canopen_heartbeat_only_the_watched_producer_counts)
{
    boot_enabled();
    CHECK_EQ_INT(sdo_write(0x1016, 2, WATCH(5, 30), 4), 0);
    heartbeat(5);
    for (int k = 0; k < 10; k++) {
        heartbeat(6);       /* another node's */
        coc_send(&fw, 0x705, (const uint8_t *)"\x05\x00", 2); /* not a heartbeat: 2 bytes */
        coc_tick_ms(&fw, 3);
    }
    CHECK_EQ_INT(ms_to_emcy(10), 1); /* 31 ms after node 5's only heartbeat */
}

TEST(canopen_heartbeat_unused_entries_watch_nothing)
{
    boot_enabled();
    CHECK_EQ_INT(sdo_value(0x1016, 0), 4);
    for (uint8_t sub = 1; sub <= 4; sub++)
        CHECK_EQ_INT(sdo_value(0x1016, sub), 0);
    CHECK_EQ_INT(sdo_write(0x1016, 1, WATCH(MASTER, 0), 4), 0); /* time 0 */
    CHECK_EQ_INT(sdo_write(0x1016, 2, WATCH(0, 20), 4), 0);      /* node-ID 0 */
    CHECK_EQ_INT(sdo_write(0x1016, 3, WATCH(200, 20), 4), 0);    /* node-ID > 127 */
    heartbeat(MASTER);
    heartbeat(0);
    CHECK_EQ_INT(ms_to_emcy(1000), 1001);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x6F, 0x27);
}

TEST(canopen_heartbeat_sdo_refusals)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    int64_t v;
    CHECK_EQ_INT(sdo_write(0x1016, 1, WATCH(MASTER, 50), 2), 0x06070010); /* U32 */
    CHECK_EQ_INT(sdo_write(0x1016, 1, WATCH(MASTER, 50), 1), 0x06070010);
    CHECK_EQ_INT(sdo_write(0x1016, 5, WATCH(MASTER, 50), 4), 0x06090011);
    CHECK_EQ_INT(coc_sdo_read(&fw, 1, 0x1016, 5, &v), 0x06090011);
    CHECK_EQ_INT(sdo_write(0x1016, 0, 2, 1), 0x06010002);
    CHECK_EQ_INT(sdo_write(0x1016, 1, 0x01000000u | WATCH(MASTER, 50), 4), 0x06090030);
    CHECK_EQ_INT(sdo_write(0x1016, 1, WATCH(MASTER, 50), 4), 0);
    /* one producer, one entry: a second used entry for it is refused, an unused one is not */
    CHECK_EQ_INT(sdo_write(0x1016, 3, WATCH(MASTER, 80), 4), 0x06040043);
    CHECK_EQ_INT(sdo_write(0x1016, 3, WATCH(MASTER, 0), 4), 0);
    CHECK_EQ_INT(sdo_write(0x1016, 1, WATCH(MASTER, 70), 4), 0); /* itself: no conflict */
    CHECK_EQ_INT(sdo_value(0x1016, 1), WATCH(MASTER, 70));
    CHECK_EQ_INT(sdo_value(0x1016, 3), WATCH(MASTER, 0));
    CHECK_EQ_INT(sdo_write(0x6007, 0, 4, 2), 0x06090030);
    CHECK_EQ_INT(sdo_write(0x6007, 0, (uint16_t)-1, 2), 0x06090030);
    CHECK_EQ_INT(sdo_write(0x6007, 0, 3, 1), 0x06070010);
    CHECK_EQ_INT(sdo_value(0x6007, 0), 1);
    /* reset communication restores 0x1016 (a communication object), not 0x6007 */
    CHECK_EQ_INT(sdo_write(0x6007, 0, 3, 2), 0);
    coc_nmt(&fw, 0x82, 1);
    CHECK_EQ_INT(sdo_value(0x1016, 1), 0);
    CHECK_EQ_INT(sdo_value(0x6007, 0), 3);
    coc_nmt(&fw, 0x81, 1); /* reset node: both */
    CHECK_EQ_INT(sdo_value(0x6007, 0), 1);
}

/* A moving axis: the fault reaction brakes it as the bus watchdog would, then takes torque off. */
TEST(canopen_heartbeat_fault_reaction_brakes_then_torque_off)
{
    boot_enabled();
    CHECK_EQ_INT(sdo_write(0x6081, 0, 20000, 4), 0); /* counts/s */
    CHECK_EQ_INT(sdo_write(0x6083, 0, 100000, 4), 0); /* counts/s^2 */
    CHECK_EQ_INT(sdo_write(0x607A, 0, 100000, 4), 0);
    CHECK_EQ_INT(sdo_write(0x6040, 0, 0x1F, 2), 0);
    CHECK_EQ_INT(sdo_write(0x1016, 1, WATCH(MASTER, 20), 4), 0);
    heartbeat(MASTER);
    CHECK_EQ_INT(ms_to_emcy(100), 21);
    axis_t *ax = &fw.axis[0];
    CHECK(ax->stopped);
    CHECK(ax->torque_on);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, 0x0F); /* FAULT REACTION ACTIVE */
    int32_t v0 = axis_trajectory_velocity_cps(ax);
    CHECK(v0 > 1000); /* 100000 counts/s^2 x 21 ms */
    int32_t stop_point = ax->goal_position;
    CHECK(stop_point < 100000);
    unsigned ms = 0;
    while (ax->torque_on && ms < 1000) {
        coc_tick_ms(&fw, 1);
        ms++;
    }
    /* the braking time v0 / a, and the profile's last steps onto the stop point */
    double brake_ms = 1000.0 * v0 / 100000.0;
    CHECK(ms >= brake_ms && ms <= brake_ms + 4.0);
    /* torque off now: the trajectory reads the present position; the profile ended on the stop */
    CHECK_EQ_INT(ax->profile.vel_q8, 0);
    CHECK_EQ_INT(profile_position(&ax->profile), stop_point);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, 0x08);
    coc_tick_ms(&fw, 1); /* the torque went off after this tick's PWM write */
    CHECK_EQ_INT(hal_test_pwm[0], 0);
    CHECK(!ax->stopped); /* fault reset and enable take goals again */
    heartbeat(MASTER);
    fault_reset();
    CHECK_EQ_INT(sdo_write(0x6040, 0, 0x06, 2), 0);
    CHECK_EQ_INT(sdo_write(0x6040, 0, 0x0F, 2), 0);
    CHECK_EQ_INT(sdo_write(0x607A, 0, 5000, 4), 0);
    CHECK_EQ_INT(sdo_write(0x6040, 0, 0x1F, 2), 0);
    CHECK_EQ_INT(ax->goal_position, 5000);
}

TEST(canopen_heartbeat_abort_connection_options)
{
    static const struct {
        uint16_t option;
        uint16_t state_mask, state; /* statusword after the event */
        bool torque;
    } cases[] = {
        {0, 0x6F, 0x27, true},  /* no action: OPERATION ENABLED */
        {2, 0x4F, 0x40, false}, /* disable voltage: SWITCH ON DISABLED */
        {3, 0x6F, 0x07, true},  /* quick stop: QUICK STOP ACTIVE, holding */
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        boot_enabled();
        CHECK_EQ_INT(sdo_write(0x6007, 0, cases[i].option, 2), 0);
        CHECK_EQ_INT(sdo_write(0x1016, 4, WATCH(MASTER, 10), 4), 0);
        heartbeat(MASTER);
        CHECK_EQ_INT(ms_to_emcy(100), 11);
        coc_tick_ms(&fw, 1);
        CHECK_EQ_INT(coc_statusword(&fw, 1) & cases[i].state_mask, cases[i].state);
        CHECK_EQ_INT(fw.axis[0].torque_on, cases[i].torque);
        CHECK_EQ_INT(fw.axis[0].stopped, cases[i].option == 3);
        CHECK_EQ_INT(sdo_value(0x603F, 0), 0); /* no fault */
        CHECK_EQ_INT(sdo_value(0x1001, 0), 0x11);
        /* the producer is back: the error is gone (EMCY 0x0000) */
        hal_test_can_clear();
        heartbeat(MASTER);
        uint16_t codes[4];
        CHECK_EQ_INT(emcy_codes(codes, 4), 1);
        CHECK_EQ_INT(codes[0], 0x0000);
        CHECK_EQ_INT(coc_last(0x081)->data[2], 0x00);
        CHECK_EQ_INT(sdo_value(0x1001, 0), 0);
    }
}
