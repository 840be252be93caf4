/* Compatibility profiles (compat.h, xseries.h): the board presents an X-series model, driven
 * over the wire as an X-series client drives it.  Figures are the e-manual's. */
#include <string.h>

#include "compat.h"
#include "crc16.h"
#include "dxl_packet.h"
#include "fw.h"
#include "hal_test.h"
#include "harness.h"
#include "xseries.h"

static fw_t fw;
static dxlp_status_t st[8];

/* 2048 counts per motor revolution through a 35:1 gear: 71680 counts per output revolution. */
#define R_GEARED 71680.0f

static void configure(uint8_t axis, uint8_t profile, float counts_per_rev)
{
    compat_config_t c = {profile, counts_per_rev};
    compat_config_encode(&c, hal_test_eeprom + COMPAT_CONFIG_ADDR + axis * COMPAT_CONFIG_STRIDE);
}

/* A blank board whose axes present profile with counts_per_rev, then powered on. */
static void boot_as(uint8_t n_axes, uint8_t profile, float counts_per_rev)
{
    hal_test_reset();
    for (uint8_t k = 0; k < n_axes; k++)
        configure(k, profile, counts_per_rev);
    fw_init(&fw, n_axes);
    hal_test_tx_clear();
}

static void send(uint8_t id, uint8_t inst, const uint8_t *params, uint16_t n)
{
    uint8_t pkt[600];
    uint16_t len = dxlp_build(pkt, id, inst, params, n);
    for (uint16_t i = 0; i < len; i++)
        fw_uart_rx(&fw, pkt[i]);
}

static int replies(void)
{
    return dxlp_replies(st, 8);
}

static void tick_ms(unsigned ms)
{
    for (unsigned i = 0; i < ms; i++)
        fw_control_tick(&fw, 0.001f);
}

/* WRITE of size bytes of v at addr to id: the status's error. */
static int write(uint8_t id, uint16_t addr, uint32_t v, int size)
{
    uint8_t p[6] = {(uint8_t)addr, (uint8_t)(addr >> 8)};
    for (int i = 0; i < size; i++)
        p[2 + i] = (uint8_t)(v >> (8 * i));
    send(id, DXL_INST_WRITE, p, (uint16_t)(2 + size));
    return replies() == 1 ? st[0].error : -1;
}

/* READ of size bytes at addr of id (signed); -999999 if no single good status came. */
static int32_t read_s(uint8_t id, uint16_t addr, int size)
{
    uint8_t p[4] = {(uint8_t)addr, (uint8_t)(addr >> 8), (uint8_t)size, 0};
    send(id, DXL_INST_READ, p, 4);
    if (replies() != 1 || st[0].error != 0 || st[0].n != size)
        return -999999;
    uint32_t v = dxlp_le(st[0].params, size);
    if (size < 4 && (v >> (8 * size - 1)))
        v |= ~0u << (8 * size);
    return (int32_t)v;
}

/* The same, unsigned. */
static int32_t read_u(uint8_t id, uint16_t addr, int size)
{
    uint8_t p[4] = {(uint8_t)addr, (uint8_t)(addr >> 8), (uint8_t)size, 0};
    send(id, DXL_INST_READ, p, 4);
    if (replies() != 1 || st[0].error != 0 || st[0].n != size)
        return -999999;
    return (int32_t)dxlp_le(st[0].params, size);
}

/* The shaft at count c on axis k (as the decoder would have it after the edges). */
static void shaft(uint8_t k, int32_t c)
{
    fw.axis[k].qdec.count = c;
    tick_ms(1);
}

TEST(xs_config_record_round_trips_and_refuses_damage)
{
    compat_config_t c = {COMPAT_XM430_W350, R_GEARED}, d;
    uint8_t rec[COMPAT_CONFIG_SIZE];
    compat_config_encode(&c, rec);
    CHECK(compat_config_decode(rec, &d));
    CHECK_EQ_INT(d.profile, COMPAT_XM430_W350);
    CHECK(d.counts_per_rev == R_GEARED);
    rec[4] ^= 1u;
    CHECK(!compat_config_decode(rec, &d)); /* checksum */
    c.profile = COMPAT_COUNT;
    compat_config_encode(&c, rec);
    CHECK(!compat_config_decode(rec, &d)); /* unknown profile */
    memset(rec, 0xFF, sizeof rec);
    CHECK(!compat_config_decode(rec, &d)); /* blank EEPROM */
}

TEST(xs_scale_rounds_like_the_exact_product)
{
    const float factors[] = {4096.0f / 71680.0f, 71680.0f / 4096.0f, 2.0f, 0.5f, 1.0f / 2.69f,
                             2.69f, 60.0f / (2048.0f * 0.229f), 1.0e-6f, 123456.0f};
    const int32_t xs[] = {0, 1, -1, 7, -7, 1000, -1000, 65535, 1048575, -1048575, 123456789,
                          -2147483647};
    for (unsigned i = 0; i < sizeof factors / sizeof factors[0]; i++) {
        compat_scale_t s = compat_scale_of(factors[i]);
        for (unsigned j = 0; j < sizeof xs / sizeof xs[0]; j++) {
            double exact = (double)xs[j] * (double)factors[i];
            double want = exact >= 0 ? floor(exact + 0.5) : -floor(-exact + 0.5);
            if (want > 2147483647.0)
                want = 2147483647.0;
            if (want < -2147483647.0)
                want = -2147483647.0;
            CHECK_NEAR(compat_scale(s, xs[j]), want, 1.0);
        }
    }
    compat_scale_t tiny = compat_scale_of(1.0e-6f);
    CHECK_EQ_INT(compat_scale(tiny, 3), 0);
    CHECK_EQ_INT(compat_scale_nonzero(tiny, 3), 1);
    CHECK_EQ_INT(compat_scale_nonzero(tiny, -3), -1);
}

TEST(xs_ping_presents_the_model)
{
    boot_as(3, COMPAT_XM430_W350, R_GEARED);
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].n, 3);
    CHECK_EQ_INT(dxlp_le(st[0].params, 2), 1020);
    CHECK_EQ_INT(st[0].params[2], 48);
    CHECK_EQ_INT(hal_test_reply_delay_us, 500); /* Return Delay Time 250 x 2 us */
    CHECK_EQ_INT(hal_test_baud, 57600);        /* Baud Rate 1 */
    /* the X-series factory values */
    CHECK_EQ_INT(read_u(1, XS_ADDR_SECONDARY_ID, 1), 255);
    CHECK_EQ_INT(read_s(1, XS_ADDR_PROTOCOL_TYPE, 1), 2);
    CHECK_EQ_INT(read_s(1, CT_ADDR_CURRENT_LIMIT, 2), 1193);
    CHECK_EQ_INT(read_s(1, CT_ADDR_VELOCITY_LIMIT, 4), 200);
    CHECK_EQ_INT(read_s(1, CT_ADDR_MAX_POSITION_LIMIT, 4), 4095);
    CHECK_EQ_INT(read_s(1, CT_ADDR_MIN_POSITION_LIMIT, 4), 0);
    CHECK_EQ_INT(read_s(1, XS_ADDR_MAX_VOLTAGE_LIMIT, 2), 160);
    CHECK_EQ_INT(read_s(1, XS_ADDR_INDIRECT_ADDRESS_1, 2), 224);
    CHECK_EQ_INT(read_s(1, XS_ADDR_INDIRECT_ADDRESS_29 + 2, 2), 635);
    /* the whole table reads, to its last Indirect Data */
    CHECK_EQ_INT(read_s(1, 661, 1), 0);
    uint8_t beyond[4] = {0x95, 0x02, 2, 0}; /* 661, 2 bytes */
    send(1, DXL_INST_READ, beyond, 4);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_ACCESS);
}

TEST(xs_native_board_is_unchanged_by_a_blank_configuration)
{
    hal_test_reset();
    fw_init(&fw, 1);
    hal_test_tx_clear();
    send(1, DXL_INST_PING, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(dxlp_le(st[0].params, 2), CT_MODEL_NUMBER);
    CHECK_EQ_INT(hal_test_reply_delay_us, 0);
    CHECK_EQ_INT(write(1, XS_ADDR_DRIVE_MODE, 1, 1), DXL_ERR_ACCESS); /* no such item */
    uint8_t clear[5] = {0x01, 0x44, 0x58, 0x4C, 0x22};
    send(1, DXL_INST_CLEAR, clear, 5);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_INSTRUCTION);
}

TEST(xs_xl430_has_no_current_items_or_modes)
{
    boot_as(1, COMPAT_XL430_W250, 4096.0f);
    CHECK_EQ_INT(read_s(1, CT_ADDR_MODEL_NUMBER, 2), 1060);
    CHECK_EQ_INT(write(1, CT_ADDR_CURRENT_LIMIT, 100, 2), DXL_ERR_ACCESS);
    CHECK_EQ_INT(write(1, CT_ADDR_GOAL_CURRENT, 10, 2), DXL_ERR_ACCESS);
    CHECK_EQ_INT(write(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_CURRENT, 1), DXL_ERR_DATA_RANGE);
    CHECK_EQ_INT(write(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_CURRENT_BASED_POSITION, 1),
                 DXL_ERR_DATA_RANGE);
    CHECK_EQ_INT(write(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_EXTENDED_POSITION, 1), DXL_ERR_NONE);
    CHECK_EQ_INT(read_s(1, CT_ADDR_CURRENT_LIMIT, 2), 0); /* no item reads 0 */
    /* Present Load: the PWM as 0.1 % of 885 */
    CHECK_EQ_INT(write(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_PWM, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_GOAL_PWM, 442, 2), 0);
    tick_ms(1);
    CHECK_EQ_INT(read_s(1, CT_ADDR_PRESENT_CURRENT, 2), 499);
}

TEST(xs_position_is_4096_per_output_turn_plus_homing_offset)
{
    boot_as(1, COMPAT_XM430_W350, R_GEARED);
    shaft(0, 71680 / 4); /* a quarter of an output turn */
    CHECK_EQ_INT(read_s(1, CT_ADDR_PRESENT_POSITION, 4), 1024);
    CHECK_EQ_INT(write(1, XS_ADDR_HOMING_OFFSET, 100, 4), 0);
    tick_ms(1);
    CHECK_EQ_INT(read_s(1, CT_ADDR_PRESENT_POSITION, 4), 1124);
    /* reverse: the direction turns, the offset does not */
    CHECK_EQ_INT(write(1, XS_ADDR_DRIVE_MODE, XS_DRIVE_REVERSE, 1), 0);
    tick_ms(1);
    CHECK_EQ_INT(read_s(1, CT_ADDR_PRESENT_POSITION, 4), -924);
    /* a goal in units lands where the same units are read back */
    CHECK_EQ_INT(write(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_EXTENDED_POSITION, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_GOAL_POSITION, (uint32_t)-2972, 4), 0); /* half a turn on */
    CHECK_EQ_INT(fw.axis[0].goal_position, 71680 / 4 + 71680 / 2);
    CHECK_EQ_INT(read_s(1, CT_ADDR_GOAL_POSITION, 4), -2972);
    /* velocity in 0.229 rev/min: 1 output turn per second is 60 rev/min = 262 units */
    fw.axis[0].torque_on = false;
    CHECK_EQ_INT(write(1, CT_ADDR_TORQUE_ENABLE, 0, 1), 0);
    CHECK_EQ_INT(write(1, XS_ADDR_DRIVE_MODE, 0, 1), 0);
    for (int i = 1; i <= 400; i++)
        shaft(0, 71680 / 4 + i * 71680 / 1000);
    int32_t v = read_s(1, CT_ADDR_PRESENT_VELOCITY, 4);
    CHECK_NEAR(v, 60.0 / 0.229, 1.0);
}

TEST(xs_limits_and_profile_take_the_models_units)
{
    boot_as(1, COMPAT_XM430_W350, R_GEARED);
    axis_config_t *c = &fw.axis[0].cfg;
    /* Velocity Limit 200 x 0.229 rev/min of 71680 counts */
    CHECK_NEAR(c->vel_limit_cps, 200 * 0.229 / 60.0 * 71680, 1.0);
    CHECK_EQ_INT(c->pos_min_counts, 0);
    CHECK_NEAR(c->pos_max_counts, 4095 * 71680.0 / 4096, 1.0);
    CHECK_EQ_INT(write(1, CT_ADDR_PROFILE_VELOCITY, 100, 4), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_PROFILE_ACCELERATION, 10, 4), 0);
    CHECK_NEAR(c->profile_vel_cps, 100 * 0.229 / 60.0 * 71680, 1.0);
    CHECK_NEAR(c->profile_acc_cps2, 10 * 214.577 / 3600.0 * 71680, 1.0);
    /* Goal Current in 2.69 mA */
    CHECK_EQ_INT(write(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_CURRENT, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_GOAL_CURRENT, 100, 2), 0);
    CHECK_EQ_INT(fw.axis[0].goal_current_mA, 269);
    CHECK_EQ_INT(write(1, CT_ADDR_GOAL_CURRENT, 1194, 2), DXL_ERR_DATA_RANGE);
    /* Operating Mode 3's goal within Min/Max Position Limit */
    CHECK_EQ_INT(write(1, CT_ADDR_TORQUE_ENABLE, 0, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_OPERATING_MODE, AXIS_MODE_POSITION, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_GOAL_POSITION, 4096, 4), DXL_ERR_DATA_LIMIT);
}

TEST(xs_time_based_profile_moves_in_the_given_time)
{
    boot_as(1, COMPAT_XM430_W350, 4096.0f);
    CHECK_EQ_INT(write(1, CT_ADDR_VELOCITY_LIMIT, 1023, 4), 0); /* 16 000 counts/s: no bound */
    CHECK_EQ_INT(write(1, XS_ADDR_DRIVE_MODE, XS_DRIVE_TIME_BASED, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_PROFILE_VELOCITY, 1000, 4), 0);   /* t3 = 1 s */
    CHECK_EQ_INT(write(1, CT_ADDR_PROFILE_ACCELERATION, 800, 4), 0); /* t1 = 0.5 s at most */
    CHECK_EQ_INT(write(1, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_GOAL_POSITION, 2000, 4), 0);
    /* v = d / (t3 - t1) = 2000 / 0.5 s, a = v / t1 */
    CHECK_EQ_INT(fw.axis[0].cfg.profile_vel_cps, 4000);
    CHECK_EQ_INT(fw.axis[0].cfg.profile_acc_cps2, 8000);
    unsigned ms = 0;
    while (fw.axis[0].profile.pos_counts != 2000 && ms < 2000) {
        tick_ms(1);
        ms++;
    }
    CHECK_NEAR(ms, 1000, 5);
    /* a configuration write keeps the goal's profile */
    CHECK_EQ_INT(write(1, CT_ADDR_VELOCITY_I_GAIN, 600, 2), 0);
    CHECK_EQ_INT(fw.axis[0].cfg.profile_vel_cps, 4000);
}

TEST(xs_torque_on_by_goal_update)
{
    boot_as(1, COMPAT_XM430_W350, 4096.0f);
    CHECK_EQ_INT(write(1, XS_ADDR_DRIVE_MODE, XS_DRIVE_TORQUE_ON_BY_GOAL, 1), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_GOAL_POSITION, 1000, 4), 0);
    CHECK(fw.axis[0].torque_on);
    CHECK_EQ_INT(read_s(1, CT_ADDR_TORQUE_ENABLE, 1), 1);
    CHECK_EQ_INT(fw.axis[0].goal_position, 1000);
}

TEST(xs_indirect_address_maps_goal_and_present_items)
{
    boot_as(1, COMPAT_XM430_W350, 4096.0f);
    /* as ROBOTIS' indirect_address example: Goal Position + LED for writing, Present Position +
     * Moving for reading */
    for (int i = 0; i < 4; i++) {
        CHECK_EQ_INT(write(1, (uint16_t)(168 + 2 * i), (uint32_t)(CT_ADDR_GOAL_POSITION + i), 2), 0);
        CHECK_EQ_INT(write(1, (uint16_t)(178 + 2 * i), (uint32_t)(CT_ADDR_PRESENT_POSITION + i), 2),
                     0);
    }
    CHECK_EQ_INT(write(1, 176, CT_ADDR_LED, 2), 0);
    CHECK_EQ_INT(write(1, 186, CT_ADDR_MOVING, 2), 0);
    CHECK_EQ_INT(write(1, 168, 10, 2), DXL_ERR_DATA_RANGE); /* EEPROM is not mappable */
    CHECK_EQ_INT(write(1, CT_ADDR_TORQUE_ENABLE, 1, 1), 0);
    uint8_t w[7] = {224, 0, 0xE8, 0x03, 0, 0, 1}; /* Goal Position 1000, LED 1 */
    send(1, DXL_INST_WRITE, w, sizeof w);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, 0);
    CHECK_EQ_INT(fw.axis[0].goal_position, 1000);
    CHECK_EQ_INT(read_s(1, CT_ADDR_LED, 1), 1);
    shaft(0, 321);
    CHECK_EQ_INT(read_s(1, 229, 4), 321);
    /* a partial item through the map is refused, and nothing of the write is stored */
    CHECK_EQ_INT(write(1, 168, CT_ADDR_GOAL_POSITION + 1, 2), DXL_ERR_NONE);
    CHECK_EQ_INT(write(1, CT_ADDR_LED, 0, 1), 0);
    send(1, DXL_INST_WRITE, w, sizeof w);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_DATA_LENGTH);
    CHECK_EQ_INT(read_s(1, CT_ADDR_LED, 1), 0);
    CHECK_EQ_INT(fw.axis[0].goal_position, 1000);
    /* block 2 (578/634): the ROS 2 hardware interface's read block */
    CHECK_EQ_INT(write(1, 578, CT_ADDR_PRESENT_INPUT_VOLTAGE, 2), 0);
    CHECK_EQ_INT(write(1, 580, CT_ADDR_PRESENT_INPUT_VOLTAGE + 1, 2), 0);
    CHECK_EQ_INT(read_s(1, 634, 2), 119); /* the board's 24 V as the XM430 sees it: 11.9 V */
}

TEST(xs_clear_resets_the_multi_turn_count)
{
    boot_as(1, COMPAT_XM430_W350, R_GEARED);
    shaft(0, 71680 * 3 + 71680 / 8); /* three turns and an eighth */
    tick_ms(200);                    /* at rest: the velocity estimate has settled */
    CHECK_EQ_INT(read_s(1, CT_ADDR_PRESENT_POSITION, 4), 3 * 4096 + 512);
    uint8_t clear[5] = {0x01, 0x44, 0x58, 0x4C, 0x22};
    send(1, DXL_INST_CLEAR, clear, 5);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, 0);
    tick_ms(1);
    CHECK_EQ_INT(read_s(1, CT_ADDR_PRESENT_POSITION, 4), 512);
    uint8_t wrong[5] = {0x02, 0x44, 0x58, 0x4C, 0x22};
    send(1, DXL_INST_CLEAR, wrong, 5);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_DATA_RANGE);
    /* moving: Result Fail */
    for (int i = 1; i <= 20; i++)
        shaft(0, 71680 * 3 + 71680 / 8 + i * 200);
    send(1, DXL_INST_CLEAR, clear, 5);
    CHECK_EQ_INT(replies(), 1);
    CHECK_EQ_INT(st[0].error, DXL_ERR_RESULT_FAIL);
    /* a reboot keeps the shaft's angle within one turn */
    shaft(0, -71680 * 2 - 71680 / 4);
    tick_ms(100);
    send(1, DXL_INST_REBOOT, NULL, 0);
    CHECK_EQ_INT(replies(), 1);
    tick_ms(1);
    CHECK_EQ_INT(read_s(1, CT_ADDR_PRESENT_POSITION, 4), 3072);
}

TEST(xs_fast_sync_read_is_one_packet_with_running_crcs)
{
    boot_as(3, COMPAT_XM430_W350, 4096.0f);
    shaft(0, 166);
    shaft(1, 2079);
    shaft(2, 1023);
    uint8_t p[7] = {132, 0, 4, 0, 3, 1, 2}; /* Present Position of IDs 3, 1, 2 */
    send(DXL_ID_BROADCAST, DXL_INST_FAST_SYNC_READ, p, sizeof p);
    CHECK(!hal_test_tx_overflow);
    const uint8_t *b = hal_test_tx;
    CHECK_EQ_INT(hal_test_tx_len, 8 + 3 * 8);
    static const uint8_t head[8] = {0xFF, 0xFF, 0xFD, 0x00, 0xFE, 25, 0, 0x55};
    CHECK(memcmp(b, head, 8) == 0);
    const uint8_t ids[3] = {3, 1, 2};
    const int32_t pos[3] = {1023, 166, 2079};
    for (int i = 0; i < 3; i++) {
        const uint8_t *part = b + 8 + 8 * i;
        CHECK_EQ_INT(part[0], 0);
        CHECK_EQ_INT(part[1], ids[i]);
        CHECK_EQ_INT((int32_t)dxlp_le(part + 2, 4), pos[i]);
        uint16_t crc = crc16_update(0, b, (uint16_t)(8 + 8 * i + 6));
        CHECK_EQ_INT(dxlp_le(part + 6, 2), crc);
    }
    hal_test_tx_clear();
    /* fast bulk read: ID 1 position, ID 2 LED */
    uint8_t q[10] = {1, 132, 0, 4, 0, 2, 65, 0, 1, 0};
    send(DXL_ID_BROADCAST, DXL_INST_FAST_BULK_READ, q, sizeof q);
    CHECK_EQ_INT(hal_test_tx_len, 8 + 8 + 5);
    CHECK_EQ_INT(hal_test_tx[5], 1 + 8 + 5);
    CHECK_EQ_INT(dxlp_le(hal_test_tx + 10, 4), 166);
    CHECK_EQ_INT(hal_test_tx[16], 0);   /* ERR of ID 2 */
    CHECK_EQ_INT(hal_test_tx[17], 2);   /* its ID */
    uint16_t crc = crc16_update(0, hal_test_tx, (uint16_t)(hal_test_tx_len - 2));
    CHECK_EQ_INT(dxlp_le(hal_test_tx + hal_test_tx_len - 2, 2), crc);
}

TEST(xs_supply_is_the_models_view_of_the_boards)
{
    /* 24 V on hilbridge's 6..55 V span is 11.9 V on an XM430-W350's 9.5..16 V, 4.8 V on an
     * XL330's 3.5..7 V: inside their Min/Max Voltage Limit (32, 34), no alert */
    boot_as(2, COMPAT_XM430_W350, 4096.0f);
    configure(1, COMPAT_XL330_M288, 4096.0f);
    fw_init(&fw, 2);
    fw_supervise(&fw);
    tick_ms(1);
    CHECK_EQ_INT(read_s(1, CT_ADDR_PRESENT_INPUT_VOLTAGE, 2), 119);
    CHECK_EQ_INT(read_s(2, CT_ADDR_PRESENT_INPUT_VOLTAGE, 2), 48);
    CHECK_EQ_INT(fw.axis[0].hw_error | fw.axis[1].hw_error, 0);
    /* 5.0 V, below the board's 6 V: below the models' floors too (9.4 V, 3.4 V) */
    hal_test_voltage_dV = 50;
    fw_supervise(&fw);
    CHECK_EQ_INT(fw.axis[0].hw_error, AXIS_HW_ERR_INPUT_VOLTAGE);
    CHECK_EQ_INT(fw.axis[1].hw_error, AXIS_HW_ERR_INPUT_VOLTAGE);
    /* the limits are the model's items: 11.0 V as an XM430's minimum trips at the board's 24 V */
    boot_as(1, COMPAT_XM430_W350, 4096.0f);
    CHECK_EQ_INT(read_s(1, CT_ADDR_MIN_VOLTAGE_LIMIT, 2), 95);
    CHECK_EQ_INT(read_s(1, CT_ADDR_MAX_VOLTAGE_LIMIT, 2), 160);
    CHECK_EQ_INT(write(1, CT_ADDR_MIN_VOLTAGE_LIMIT, 120, 2), 0);
    fw_supervise(&fw);
    CHECK_EQ_INT(fw.axis[0].hw_error, AXIS_HW_ERR_INPUT_VOLTAGE);
}

TEST(xs_fast_reads_answer_a_repeated_id_once)
{
    boot_as(3, COMPAT_XM430_W350, 4096.0f);
    shaft(0, 166);
    shaft(1, 2079);
    /* Present Position of IDs 2, 1, 2, 2, 1: a part for 2 then 1, at their first places, as
     * SYNC_READ answers each listed ID once */
    uint8_t p[9] = {132, 0, 4, 0, 2, 1, 2, 2, 1};
    send(DXL_ID_BROADCAST, DXL_INST_FAST_SYNC_READ, p, sizeof p);
    CHECK_EQ_INT(hal_test_tx_len, 8 + 2 * 8);
    CHECK_EQ_INT(dxlp_le(hal_test_tx + 5, 2), 1 + 2 * 8);
    CHECK_EQ_INT(hal_test_tx[9], 2);
    CHECK_EQ_INT((int32_t)dxlp_le(hal_test_tx + 10, 4), 2079);
    CHECK_EQ_INT(hal_test_tx[17], 1);
    CHECK_EQ_INT((int32_t)dxlp_le(hal_test_tx + 18, 4), 166);
    uint16_t crc = crc16_update(0, hal_test_tx, (uint16_t)(hal_test_tx_len - 2));
    CHECK_EQ_INT(dxlp_le(hal_test_tx + hal_test_tx_len - 2, 2), crc);
    hal_test_tx_clear();
    /* fast bulk read: ID 1's position, then ID 1 again (its LED: left out), then ID 2's LED */
    uint8_t q[15] = {1, 132, 0, 4, 0, 1, 65, 0, 1, 0, 2, 65, 0, 1, 0};
    send(DXL_ID_BROADCAST, DXL_INST_FAST_BULK_READ, q, sizeof q);
    CHECK_EQ_INT(hal_test_tx_len, 8 + 8 + 5);
    CHECK_EQ_INT(hal_test_tx[9], 1);
    CHECK_EQ_INT((int32_t)dxlp_le(hal_test_tx + 10, 4), 166);
    CHECK_EQ_INT(hal_test_tx[17], 2);
    /* and one ID listed 200 times asks one part, not a 1.6 KB status */
    hal_test_tx_clear();
    uint8_t many[4 + 200] = {132, 0, 4, 0};
    memset(many + 4, 1, 200);
    send(DXL_ID_BROADCAST, DXL_INST_FAST_SYNC_READ, many, sizeof many);
    CHECK_EQ_INT(hal_test_tx_len, 8 + 8);
}

TEST(xs_secondary_id_runs_a_group_without_status)
{
    boot_as(3, COMPAT_XM430_W350, 4096.0f);
    for (uint8_t id = 1; id <= 3; id++)
        CHECK_EQ_INT(write(id, XS_ADDR_SECONDARY_ID, 3, 1), 0);
    /* ID 3: its own axis answers, the other two run it as their secondary ID, silently */
    CHECK_EQ_INT(write(3, CT_ADDR_LED, 1, 1), 0);
    for (uint8_t k = 0; k < 3; k++)
        CHECK_EQ_INT(fw_table_read(&fw, k, CT_ADDR_LED, 1), 1);
    for (uint8_t id = 1; id <= 3; id++)
        CHECK_EQ_INT(write(id, XS_ADDR_SECONDARY_ID, 100, 1), 0);
    uint8_t led_off[3] = {CT_ADDR_LED, 0, 0};
    send(100, DXL_INST_WRITE, led_off, 3);
    CHECK_EQ_INT(replies(), 0);
    for (uint8_t k = 0; k < 3; k++)
        CHECK_EQ_INT(fw_table_read(&fw, k, CT_ADDR_LED, 1), 0);
    uint8_t id_write[3] = {CT_ADDR_ID, 0, 9}; /* the EEPROM area through it: not taken */
    send(100, DXL_INST_WRITE, id_write, 3);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_ID, 1), 1);
}

TEST(xs_eeprom_keeps_a_profiles_settings_and_not_anothers)
{
    boot_as(1, COMPAT_XL330_M288, 4096.0f);
    CHECK_EQ_INT(write(1, XS_ADDR_HOMING_OFFSET, (uint32_t)-1500, 4), 0);
    CHECK_EQ_INT(write(1, CT_ADDR_ID, 7, 1), 0);
    fw_init(&fw, 1); /* power cycle */
    hal_test_tx_clear();
    CHECK_EQ_INT(read_s(7, XS_ADDR_HOMING_OFFSET, 4), -1500);
    CHECK_EQ_INT(read_u(7, XS_ADDR_PWM_SLOPE, 1), 140);
    /* the same EEPROM with another model: its slot is not this one's layout */
    configure(0, COMPAT_XM430_W350, 4096.0f);
    fw_init(&fw, 1);
    hal_test_tx_clear();
    CHECK_EQ_INT(read_s(1, CT_ADDR_MODEL_NUMBER, 2), 1020);
    CHECK_EQ_INT(read_s(1, XS_ADDR_HOMING_OFFSET, 4), 0);
    /* XL330: 20 indirect entries, Indirect Data 1 at 224, the table ends at 244 */
    configure(0, COMPAT_XL330_M288, 4096.0f);
    fw_init(&fw, 1);
    hal_test_tx_clear();
    CHECK_EQ_INT(read_s(7, 206, 2), 243);
    CHECK_EQ_INT(read_s(7, 243, 1), 0);
    CHECK_EQ_INT(read_s(7, 244, 1), -999999);
}
