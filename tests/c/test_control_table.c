/* The control table: defaults from control_table.def, the protocol's write rules and error
 * codes, scaling to the axis settings, and the EEPROM copy. */
#include <string.h>

#include "control_table.h"
#include "hal_test.h"
#include "harness.h"

static ct_t t;

static void fresh(void)
{
    hal_test_reset();
    ct_factory_defaults(&t, 0);
}

static uint8_t write_u(uint16_t addr, uint8_t size, uint32_t v)
{
    uint8_t d[4];
    for (int i = 0; i < size; i++)
        d[i] = (uint8_t)(v >> (8 * i));
    return ct_write(&t, addr, d, size);
}

#define TEST_SIGNED_U 0
#define TEST_SIGNED_S 1

static long long value_at(uint16_t addr, uint8_t size, int is_signed)
{
    return is_signed ? (long long)ct_get_s(&t, addr, size) : (long long)ct_get(&t, addr, size);
}

TEST(ct_defaults_follow_the_def_file)
{
    fresh();
#define CT_ITEM(name, a, sz, sg, ar, ac, d, mn, mx)                                              \
    if ((a) != CT_ADDR_ID)                                                                      \
        CHECK_EQ_INT(value_at((a), (sz), TEST_SIGNED_##sg), (long long)(d));
#include "control_table.def"
#undef CT_ITEM
    CHECK_EQ_INT(ct_get(&t, CT_ADDR_MODEL_NUMBER, 2), CT_MODEL_NUMBER);
    CHECK_EQ_INT(t.image[CT_ADDR_ID], CT_DEFAULT_ID);
    ct_factory_defaults(&t, 2);
    CHECK_EQ_INT(t.image[CT_ADDR_ID], CT_DEFAULT_ID + 2); /* axis k is ID 1 + k */
}

TEST(ct_items_are_disjoint_and_inside_their_areas)
{
    uint8_t owner[CT_SIZE];
    memset(owner, 0, sizeof owner);
    int items = 0;
#define CT_ITEM(name, a, sz, sg, ar, ac, d, mn, mx)                                              \
    items++;                                                                                    \
    CHECK((a) + (sz) <= (int)CT_SIZE);                                                          \
    CHECK((sz) == 1 || (sz) == 2 || (sz) == 4);                                                 \
    CHECK(CT_ITEM_IS_EEPROM_##ar ? (a) + (sz) <= (int)CT_EEPROM_SIZE : (a) >= (int)CT_EEPROM_SIZE); \
    CHECK((mn) <= (d) && (d) <= (mx));                                                          \
    for (int i = 0; i < (sz); i++) {                                                            \
        CHECK(owner[(a) + i] == 0);                                                             \
        owner[(a) + i] = 1;                                                                     \
    }
#define CT_ITEM_IS_EEPROM_EEPROM 1
#define CT_ITEM_IS_EEPROM_RAM 0
#include "control_table.def"
#undef CT_ITEM
    CHECK(items > 30);
}

TEST(ct_read_rules)
{
    fresh();
    CHECK_EQ_INT(ct_read_check(0, CT_SIZE), CT_OK);       /* the whole table */
    CHECK_EQ_INT(ct_read_check(146, 1), CT_OK);
    CHECK_EQ_INT(ct_read_check(146, 2), CT_ERR_ACCESS);         /* beyond the table */
    CHECK_EQ_INT(ct_read_check(500, 1), CT_ERR_ACCESS);
    CHECK_EQ_INT(ct_read_check(10, 0), CT_ERR_DATA_LENGTH);
    CHECK_EQ_INT(t.image[2] | t.image[3] | t.image[10] | t.image[66], 0); /* unused addresses */
}

TEST(ct_write_access_errors)
{
    fresh();
    CHECK_EQ_INT(write_u(CT_ADDR_MODEL_NUMBER, 2, 7), CT_ERR_ACCESS);         /* read-only */
    CHECK_EQ_INT(write_u(CT_ADDR_PRESENT_POSITION, 4, 7), CT_ERR_ACCESS);
    CHECK_EQ_INT(write_u(CT_ADDR_REGISTERED_INSTRUCTION, 1, 1), CT_ERR_ACCESS);
    CHECK_EQ_INT(write_u(10, 1, 0), CT_ERR_ACCESS);                           /* no item */
    CHECK_EQ_INT(write_u(146, 1, 0), CT_ERR_ACCESS);
    CHECK_EQ_INT(write_u(145, 4, 0), CT_ERR_ACCESS);                          /* beyond */
    CHECK_EQ_INT(write_u(CT_ADDR_TORQUE_ENABLE, 4, 0), CT_ERR_ACCESS);        /* spans gap 66 */
    CHECK_EQ_INT(write_u(CT_ADDR_TORQUE_ENABLE, 1, 1), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_ID, 1, 5), CT_ERR_ACCESS);                   /* EEPROM locked */
    CHECK_EQ_INT(write_u(CT_ADDR_OPERATING_MODE, 1, 1), CT_ERR_ACCESS);
    CHECK_EQ_INT(t.image[CT_ADDR_ID], 1);
    CHECK_EQ_INT(write_u(CT_ADDR_TORQUE_ENABLE, 1, 0), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_ID, 1, 5), CT_OK);
    CHECK_EQ_INT(t.image[CT_ADDR_ID], 5);
}

TEST(ct_write_length_errors)
{
    fresh();
    uint8_t d[4] = {1, 2, 3, 4};
    CHECK_EQ_INT(ct_write(&t, CT_ADDR_GOAL_POSITION, d, 2), CT_ERR_DATA_LENGTH); /* half item */
    CHECK_EQ_INT(ct_write(&t, CT_ADDR_GOAL_POSITION + 1, d, 3), CT_ERR_DATA_LENGTH);
    CHECK_EQ_INT(ct_write(&t, CT_ADDR_GOAL_POSITION, d, 0), CT_ERR_DATA_LENGTH);
    CHECK_EQ_INT(ct_get(&t, CT_ADDR_GOAL_POSITION, 4), 0);
}

TEST(ct_write_range_errors)
{
    fresh();
    CHECK_EQ_INT(write_u(CT_ADDR_BAUD_RATE, 1, 8), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_ID, 1, 253), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_TORQUE_ENABLE, 1, 2), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_STATUS_RETURN_LEVEL, 1, 3), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_PWM, 2, (uint32_t)-886), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_BUS_WATCHDOG, 1, 128), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_BUS_WATCHDOG, 1, 0xFF), CT_ERR_DATA_RANGE); /* -1: not by host */
    /* Operating Mode: only the modes the axis has (current, velocity, position, extended,
     * current-based position, PWM: this build has a current sense) */
    static const uint8_t bad_modes[] = {2, 6, 7, 15};
    for (unsigned i = 0; i < sizeof bad_modes; i++)
        CHECK_EQ_INT(write_u(CT_ADDR_OPERATING_MODE, 1, bad_modes[i]), CT_ERR_DATA_RANGE);
    static const uint8_t good_modes[] = {0, 1, 3, 4, 5, 16};
    for (unsigned i = 0; i < sizeof good_modes; i++)
        CHECK_EQ_INT(write_u(CT_ADDR_OPERATING_MODE, 1, good_modes[i]), CT_OK);
}

TEST(ct_write_limit_errors)
{
    fresh();
    CHECK_EQ_INT(write_u(CT_ADDR_MAX_POSITION_LIMIT, 4, 4000), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_MIN_POSITION_LIMIT, 4, (uint32_t)-100), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_POSITION, 4, 4000), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_POSITION, 4, 4001), CT_ERR_DATA_LIMIT);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_POSITION, 4, (uint32_t)-101), CT_ERR_DATA_LIMIT);
    CHECK_EQ_INT(ct_get_s(&t, CT_ADDR_GOAL_POSITION, 4), 4000);
    /* extended position mode has no position limits */
    CHECK_EQ_INT(write_u(CT_ADDR_OPERATING_MODE, 1, AXIS_MODE_EXTENDED_POSITION), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_POSITION, 4, 5000000), CT_OK);

    CHECK_EQ_INT(write_u(CT_ADDR_VELOCITY_LIMIT, 4, 1000), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_VELOCITY, 4, (uint32_t)-1000), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_VELOCITY, 4, 1001), CT_ERR_DATA_LIMIT);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_VELOCITY, 4, (uint32_t)-1001), CT_ERR_DATA_LIMIT);
    CHECK_EQ_INT(write_u(CT_ADDR_PWM_LIMIT, 2, 400), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_PWM, 2, (uint32_t)-400), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_PWM, 2, 401), CT_ERR_DATA_LIMIT);
    CHECK_EQ_INT(write_u(CT_ADDR_CURRENT_LIMIT, 2, 500), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_CURRENT, 2, 501), CT_ERR_DATA_LIMIT);
}

TEST(ct_write_is_all_or_nothing)
{
    fresh();
    /* Goal PWM .. Goal Position in one write: the last item is out of its limit */
    uint8_t d[20];
    memset(d, 0, sizeof d);
    d[0] = 100;                                  /* Goal PWM 100 */
    d[4] = 50;                                   /* Goal Velocity 50 */
    d[16] = 0xFF, d[17] = 0xFF, d[18] = 0xFF, d[19] = 0x7F; /* Goal Position 2^31-1 */
    CHECK_EQ_INT(ct_write(&t, CT_ADDR_GOAL_PWM, d, sizeof d), CT_ERR_DATA_LIMIT);
    CHECK_EQ_INT(ct_get(&t, CT_ADDR_GOAL_PWM, 2), 0);
    CHECK_EQ_INT(ct_get(&t, CT_ADDR_GOAL_VELOCITY, 4), 0);
    d[19] = 0, d[18] = 0, d[17] = 0x01, d[16] = 0x00; /* Goal Position 256 */
    CHECK_EQ_INT(ct_write(&t, CT_ADDR_GOAL_PWM, d, sizeof d), CT_OK);
    CHECK_EQ_INT(ct_get(&t, CT_ADDR_GOAL_PWM, 2), 100);
    CHECK_EQ_INT(ct_get(&t, CT_ADDR_GOAL_VELOCITY, 4), 50);
    CHECK_EQ_INT(ct_get(&t, CT_ADDR_GOAL_POSITION, 4), 256);
    /* ct_check_write never changes the table */
    d[0] = 7;
    CHECK_EQ_INT(ct_check_write(&t, CT_ADDR_GOAL_PWM, d, sizeof d), CT_OK);
    CHECK_EQ_INT(ct_get(&t, CT_ADDR_GOAL_PWM, 2), 100);
}

TEST(ct_tripped_watchdog_refuses_goals_until_cleared)
{
    fresh();
    t.image[CT_ADDR_BUS_WATCHDOG] = CT_BUS_WATCHDOG_TRIPPED;
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_POSITION, 4, 10), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_VELOCITY, 4, 10), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_PWM, 2, 10), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_CURRENT, 2, 10), CT_ERR_DATA_RANGE);
    CHECK_EQ_INT(write_u(CT_ADDR_BUS_WATCHDOG, 1, 10), CT_ERR_DATA_RANGE); /* only 0 clears */
    CHECK_EQ_INT(write_u(CT_ADDR_PROFILE_VELOCITY, 4, 10), CT_OK);   /* not a goal */
    CHECK_EQ_INT(write_u(CT_ADDR_BUS_WATCHDOG, 1, 0), CT_OK);
    CHECK_EQ_INT(write_u(CT_ADDR_GOAL_POSITION, 4, 10), CT_OK);
}

TEST(ct_signed_items_round_trip)
{
    fresh();
    ct_put(&t, CT_ADDR_PRESENT_PWM, 2, (uint32_t)-885);
    CHECK_EQ_INT(ct_get_s(&t, CT_ADDR_PRESENT_PWM, 2), -885);
    CHECK_EQ_INT(ct_get(&t, CT_ADDR_PRESENT_PWM, 2), 65536 - 885);
    ct_put(&t, CT_ADDR_PRESENT_POSITION, 4, (uint32_t)-123456789);
    CHECK_EQ_INT(ct_get_s(&t, CT_ADDR_PRESENT_POSITION, 4), -123456789);
    CHECK_EQ_INT(t.image[CT_ADDR_PRESENT_POSITION], (uint8_t)(-123456789 & 0xFF)); /* LE */
    t.image[CT_ADDR_BUS_WATCHDOG] = 0xFF;
    CHECK_EQ_INT(ct_get_s(&t, CT_ADDR_BUS_WATCHDOG, 1), -1);
}

TEST(ct_axis_config_scaling)
{
    fresh();
    write_u(CT_ADDR_POSITION_P_GAIN, 2, 256);
    write_u(CT_ADDR_POSITION_I_GAIN, 2, 48);
    write_u(CT_ADDR_POSITION_D_GAIN, 2, 8192);
    write_u(CT_ADDR_VELOCITY_P_GAIN, 2, 4096);
    write_u(CT_ADDR_VELOCITY_I_GAIN, 2, 512);
    write_u(CT_ADDR_PWM_LIMIT, 2, 600);
    write_u(CT_ADDR_VELOCITY_LIMIT, 4, 12345);
    write_u(CT_ADDR_MAX_POSITION_LIMIT, 4, 9000);
    write_u(CT_ADDR_MIN_POSITION_LIMIT, 4, (uint32_t)-9000);
    write_u(CT_ADDR_PROFILE_VELOCITY, 4, 3000);
    write_u(CT_ADDR_PROFILE_ACCELERATION, 4, 70000);
    write_u(CT_ADDR_MOVING_THRESHOLD, 4, 33);
    write_u(CT_ADDR_SHUTDOWN, 1, 0x08);
    axis_config_t c;
    ct_axis_config(&t, &c);
    CHECK_NEAR(c.pos_kp, 2.0, 1e-6);      /* 256/128 */
    CHECK_NEAR(c.pos_ki, 3.0, 1e-6);      /* 48/16 */
    CHECK_NEAR(c.pos_kd, 0.5, 1e-6);      /* 8192/16384 */
    CHECK_NEAR(c.vel_kp, 0.25, 1e-6);     /* 4096/16384 */
    CHECK_NEAR(c.vel_ki, 0.5, 1e-6);      /* 512/1024 */
    CHECK_EQ_INT(c.pwm_limit, 600);
    CHECK_EQ_INT(c.vel_limit_cps, 12345);
    CHECK_EQ_INT(c.pos_max_counts, 9000);
    CHECK_EQ_INT(c.pos_min_counts, -9000);
    CHECK_EQ_INT(c.profile_vel_cps, 3000);
    CHECK_EQ_INT(c.profile_acc_cps2, 70000);
    CHECK_EQ_INT(c.moving_threshold_cps, 33);
    CHECK_EQ_INT(c.shutdown_mask, 0x08);
}

TEST(ct_eeprom_round_trip_and_refusals)
{
    fresh();
    CHECK(!ct_eeprom_load(&t, 0)); /* blank EEPROM */
    write_u(CT_ADDR_ID, 1, 42);
    write_u(CT_ADDR_OPERATING_MODE, 1, AXIS_MODE_PWM);
    write_u(CT_ADDR_MIN_POSITION_LIMIT, 4, (uint32_t)-77);
    write_u(CT_ADDR_LED, 1, 1); /* RAM: not persisted */
    CHECK(ct_eeprom_save(&t, 1));
    ct_t u;
    ct_factory_defaults(&u, 1);
    CHECK(!ct_eeprom_load(&u, 0)); /* slot 0 is still blank */
    CHECK(ct_eeprom_load(&u, 1));
    CHECK_EQ_INT(u.image[CT_ADDR_ID], 42);
    CHECK_EQ_INT(u.image[CT_ADDR_OPERATING_MODE], AXIS_MODE_PWM);
    CHECK_EQ_INT(ct_get_s(&u, CT_ADDR_MIN_POSITION_LIMIT, 4), -77);
    CHECK_EQ_INT(u.image[CT_ADDR_LED], 0);
    CHECK(!hal_test_eeprom_out_of_range);

    /* a flipped bit fails the CRC; the table is left as it was */
    uint16_t base = CT_EEPROM_SLOT_SIZE;
    hal_test_eeprom[base + 3 + CT_ADDR_ID] ^= 0x01;
    ct_factory_defaults(&u, 1);
    CHECK(!ct_eeprom_load(&u, 1));
    CHECK_EQ_INT(u.image[CT_ADDR_ID], 2);
    hal_test_eeprom[base + 3 + CT_ADDR_ID] ^= 0x01;
    CHECK(ct_eeprom_load(&u, 1));

    /* a slot with a valid CRC but an impossible value (another layout) is refused too */
    t.image[CT_ADDR_OPERATING_MODE] = 2;
    CHECK(ct_eeprom_save(&t, 1));
    ct_factory_defaults(&u, 1);
    CHECK(!ct_eeprom_load(&u, 1));
    CHECK_EQ_INT(u.image[CT_ADDR_OPERATING_MODE], AXIS_MODE_POSITION);

    /* slots beyond the EEPROM are refused, not written */
    uint8_t beyond = (uint8_t)(HAL_EEPROM_SIZE / CT_EEPROM_SLOT_SIZE);
    CHECK(!ct_eeprom_save(&t, beyond));
    CHECK(!ct_eeprom_load(&u, beyond));
    CHECK(!hal_test_eeprom_out_of_range);
}

TEST(ct_factory_reset_options)
{
    fresh();
    write_u(CT_ADDR_ID, 1, 9);
    write_u(CT_ADDR_BAUD_RATE, 1, 1);
    write_u(CT_ADDR_RETURN_DELAY_TIME, 1, 100);
    ct_t u = t;
    ct_factory_reset(&u, 0, CT_RESET_ALL);
    CHECK_EQ_INT(u.image[CT_ADDR_ID], 1);
    CHECK_EQ_INT(u.image[CT_ADDR_BAUD_RATE], 3);
    CHECK_EQ_INT(u.image[CT_ADDR_RETURN_DELAY_TIME], 0);
    u = t;
    ct_factory_reset(&u, 0, CT_RESET_KEEP_ID);
    CHECK_EQ_INT(u.image[CT_ADDR_ID], 9);
    CHECK_EQ_INT(u.image[CT_ADDR_BAUD_RATE], 3);
    CHECK_EQ_INT(u.image[CT_ADDR_RETURN_DELAY_TIME], 0);
    u = t;
    ct_factory_reset(&u, 0, CT_RESET_KEEP_ID_BAUD);
    CHECK_EQ_INT(u.image[CT_ADDR_ID], 9);
    CHECK_EQ_INT(u.image[CT_ADDR_BAUD_RATE], 1);
    CHECK_EQ_INT(u.image[CT_ADDR_RETURN_DELAY_TIME], 0);
}

TEST(ct_baud_codes)
{
    static const uint32_t bps[] = {9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000,
                                   4500000};
    for (uint8_t c = 0; c < 8; c++)
        CHECK_EQ_INT(ct_baud_bps(c), bps[c]);
    CHECK_EQ_INT(ct_baud_bps(8), 0);
}
