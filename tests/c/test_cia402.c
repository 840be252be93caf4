/* CiA 402 face of the firmware: the power state machine on the axis, fault and fault reset with
 * EMCY, the profile-position handshake, modes, and agreement with the Dynamixel face. */
#include <string.h>

#include "co_client.h"
#include "dxl_packet.h"
#include "dxl_slave.h"
#include "harness.h"

static fw_t fw;

#define SW_STATE_MASK 0x6F
#define SW_NOT_READY 0x00
#define SW_SOD 0x40
#define SW_RTSO 0x21
#define SW_SO 0x23
#define SW_OE 0x27
#define SW_QSA 0x07
#define SW_FAULT 0x08

static uint32_t cw(uint16_t value)
{
    return coc_sdo_write(&fw, 1, 0x6040, 0, value, 2);
}

static long state(void)
{
    return coc_statusword(&fw, 1) & SW_STATE_MASK;
}

static long sw(void)
{
    return coc_statusword(&fw, 1);
}

static int64_t sdo_value(uint16_t index, uint8_t sub)
{
    int64_t v = 0;
    CHECK_EQ_INT(coc_sdo_read(&fw, 1, index, sub, &v), 0);
    return v;
}

static void dxl_write(uint16_t addr, uint32_t value, int size)
{
    uint8_t p[6], pkt[32];
    p[0] = (uint8_t)addr;
    p[1] = (uint8_t)(addr >> 8);
    for (int i = 0; i < size; i++)
        p[2 + i] = (uint8_t)(value >> (8 * i));
    uint16_t n = dxlp_build(pkt, 1, DXL_INST_WRITE, p, (uint16_t)(2 + size));
    for (uint16_t i = 0; i < n; i++)
        fw_uart_rx(&fw, pkt[i]);
    hal_test_tx_clear();
}

/* count edges of axis 0's encoder forward (A leading B) */
static void move_encoder(int counts)
{
    static const uint8_t up[4] = {2, 3, 1, 0};
    static int phase = 0;
    for (int i = 0; i < counts; i++) {
        fw_encoder_edge(&fw, 0, up[phase]);
        phase = (phase + 1) % 4;
    }
}

static void boot(void)
{
    coc_boot(&fw, 1);
    move_encoder(0);
}

TEST(cia402_power_state_walk)
{
    boot();
    CHECK_EQ_INT(state(), SW_NOT_READY);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(state(), SW_SOD); /* 1 */
    CHECK_EQ_INT(sw() & 0x0200, 0x0200); /* remote */
    cw(0x06);
    CHECK_EQ_INT(state(), SW_RTSO); /* 2 */
    cw(0x07);
    CHECK_EQ_INT(state(), SW_SO); /* 3 */
    CHECK(!fw.axis[0].torque_on);
    CHECK_EQ_INT(sw() & 0x10, 0x10); /* voltage enabled */
    cw(0x0F);
    CHECK_EQ_INT(state(), SW_OE); /* 4 */
    CHECK(fw.axis[0].torque_on);
    CHECK_EQ_INT(fw_table_read(&fw, 0, 64, 1), 1); /* the Dynamixel face's Torque Enable */
    cw(0x07);
    CHECK_EQ_INT(state(), SW_SO); /* 5 */
    CHECK(!fw.axis[0].torque_on);
    CHECK_EQ_INT(fw_table_read(&fw, 0, 64, 1), 0);
    cw(0x06);
    CHECK_EQ_INT(state(), SW_RTSO); /* 6 */
    cw(0x00);
    CHECK_EQ_INT(state(), SW_SOD); /* 7 */
    cw(0x06);
    cw(0x0F);
    CHECK_EQ_INT(state(), SW_OE); /* 3 + 4 */
    cw(0x06);
    CHECK_EQ_INT(state(), SW_RTSO); /* 8 */
    CHECK(!fw.axis[0].torque_on);
    cw(0x0F);
    cw(0x00);
    CHECK_EQ_INT(state(), SW_SOD); /* 9 */
    CHECK(!fw.axis[0].torque_on);
    cw(0x06);
    cw(0x07);
    cw(0x02);
    CHECK_EQ_INT(state(), SW_SOD); /* 10: quick stop from SWITCHED ON */
    /* commands without a transition from the present state change nothing */
    cw(0x07);
    CHECK_EQ_INT(state(), SW_SOD);
    cw(0x0F);
    CHECK_EQ_INT(state(), SW_SOD);
}

TEST(cia402_quick_stop_holds_then_resumes)
{
    boot();
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6083, 0, 100000, 4), 0);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6081, 0, 10000, 4), 0);
    cw(0x06);
    cw(0x0F);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x607A, 0, 50000, 4), 0);
    cw(0x1F);
    coc_tick_ms(&fw, 100);
    CHECK(axis_trajectory_velocity_cps(&fw.axis[0]) > 5000);
    cw(0x02);
    CHECK_EQ_INT(state(), SW_QSA); /* 11 */
    CHECK(fw.axis[0].torque_on);
    CHECK(fw.axis[0].stopped);
    coc_tick_ms(&fw, 200); /* 10000 counts/s at 100000 counts/s^2: stopped after 0.1 s */
    CHECK_EQ_INT(axis_trajectory_velocity_cps(&fw.axis[0]), 0);
    CHECK(fw.axis[0].goal_position < 50000);
    cw(0x0F);
    CHECK_EQ_INT(state(), SW_OE); /* 16 */
    CHECK(!fw.axis[0].stopped);
    cw(0x02);
    cw(0x00);
    CHECK_EQ_INT(state(), SW_SOD); /* 12 */
    CHECK(!fw.axis[0].torque_on);
    CHECK(!fw.axis[0].stopped);
}

TEST(cia402_fault_emcy_and_fault_reset)
{
    boot();
    coc_tick_ms(&fw, 1);
    cw(0x06);
    cw(0x0F);
    /* a goal the shaft cannot reach (no plant): PWM at its limit, shaft still -> Overload */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x607A, 0, 100000, 4), 0);
    cw(0x1F);
    hal_test_can_clear();
    coc_tick_ms(&fw, 1200);
    CHECK(fw.axis[0].hw_error & AXIS_HW_ERR_OVERLOAD);
    CHECK(!fw.axis[0].torque_on);
    CHECK_EQ_INT(coc_count(0x081), 1);
    const hal_test_can_frame_t *e = coc_last(0x081);
    CHECK_EQ_INT(e->len, 8);
    CHECK_EQ_INT(e->data[0] | e->data[1] << 8, 0x2310);
    CHECK_EQ_INT(e->data[2], 0x03); /* generic + current */
    CHECK_EQ_INT(e->data[3], AXIS_HW_ERR_OVERLOAD);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, SW_FAULT);
    CHECK_EQ_INT(sdo_value(0x603F, 0), 0x2310);
    CHECK_EQ_INT(sdo_value(0x1001, 0), 0x03);
    /* no command leaves FAULT but the fault reset edge */
    cw(0x0F);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, SW_FAULT);
    CHECK(!fw.axis[0].torque_on);
    hal_test_can_clear();
    fw_can_rx(&fw, 0x601, (const uint8_t[]){0x2B, 0x40, 0x60, 0x00, 0x80, 0x00, 0, 0}, 8);
    CHECK_EQ_INT(coc_count(0x081), 1); /* EMCY "error reset" */
    CHECK_EQ_INT(coc_last(0x081)->data[0] | coc_last(0x081)->data[1] << 8, 0x0000);
    CHECK_EQ_INT(coc_last(0x081)->data[2], 0x00);
    CHECK_EQ_INT(state(), SW_SOD); /* 15 */
    CHECK_EQ_INT(fw.axis[0].hw_error, 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, 70, 1), 0); /* Hardware Error Status */
    CHECK_EQ_INT(sdo_value(0x603F, 0), 0);
    CHECK_EQ_INT(sdo_value(0x1001, 0), 0);
    cw(0x06);
    cw(0x0F);
    CHECK_EQ_INT(state(), SW_OE);
}

TEST(cia402_fault_reset_needs_a_rising_edge)
{
    boot();
    coc_tick_ms(&fw, 1);
    cw(0x86);
    CHECK_EQ_INT(state(), SW_SOD); /* commands with bit 7 set are not taken */
    cw(0x06);
    cw(0x0F);
    cw(0x80); /* bit 7 already set when the fault comes */
    CHECK_EQ_INT(state(), SW_OE);
    fw.axis[0].hw_error |= AXIS_HW_ERR_OVERHEATING; /* as the axis latches a fault */
    coc_tick_ms(&fw, 1);
    CHECK(!fw.axis[0].torque_on);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, 0x0F); /* FAULT REACTION ACTIVE */
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, SW_FAULT);
    CHECK_EQ_INT(sdo_value(0x603F, 0), 0x4310);
    cw(0x80);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, SW_FAULT); /* no edge */
    cw(0x00);
    cw(0x80);
    CHECK_EQ_INT(state(), SW_SOD);
    /* an error bit outside the Shutdown mask is a warning, not a fault */
    fw.axis[0].hw_error |= AXIS_HW_ERR_ENCODER;
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(state(), SW_SOD);
    CHECK_EQ_INT(sw() & 0x0080, 0x0080);
    CHECK_EQ_INT(sdo_value(0x1001, 0), 0x81);
}

TEST(cia402_profile_position_handshake)
{
    boot();
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sdo_value(0x6061, 0), 1);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6081, 0, 10000, 4), 0);
    cw(0x06);
    cw(0x0F);
    CHECK_EQ_INT(sw() & 0x1400, 0x0400); /* holding: reached, no set-point */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x607A, 0, 1000, 4), 0);
    CHECK_EQ_INT(fw.axis[0].goal_position, 0); /* not before the set-point bit */
    cw(0x1F);
    CHECK_EQ_INT(fw.axis[0].goal_position, 1000);
    CHECK_EQ_INT(sw() & 0x1400, 0x1000); /* acknowledged, moving */
    cw(0x0F);
    CHECK_EQ_INT(sw() & 0x1000, 0);
    coc_tick_ms(&fw, 150); /* 1000 counts at 10000 counts/s */
    CHECK_EQ_INT(sw() & 0x0400, 0); /* the profile is done, the shaft is not there */
    move_encoder(997);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sw() & 0x0400, 0x0400);
    /* relative: to the last set-point */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x607A, 0, 500, 4), 0);
    cw(0x5F);
    CHECK_EQ_INT(fw.axis[0].goal_position, 1500);
    cw(0x4F);
    /* holding bit 4 does not take a second set-point */
    cw(0x1F);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x607A, 0, 3000, 4), 0);
    cw(0x1F);
    CHECK_EQ_INT(fw.axis[0].goal_position, 500);
    cw(0x0F);
    /* a PDO target beyond 0x607D is clamped, and says so in bit 11 */
    coc_nmt(&fw, 0x01, 1);
    uint8_t rpdo[6] = {0x1F, 0x00, 0x00, 0x00, 0x20, 0x00}; /* 0x200000 counts */
    coc_send(&fw, 0x401, rpdo, 6); /* RPDO3: controlword + target */
    CHECK_EQ_INT(fw.axis[0].goal_position, 1048575);
    CHECK_EQ_INT(sw() & 0x0800, 0x0800);
    CHECK_EQ_INT((int32_t)fw_table_read(&fw, 0, 116, 4), 1048575);
}

TEST(cia402_modes_velocity_and_cyclic_position)
{
    boot();
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6060, 0, 3, 1), 0);
    CHECK_EQ_INT(sdo_value(0x6061, 0), 3);
    CHECK_EQ_INT(fw_table_read(&fw, 0, 11, 1), 1); /* Operating Mode: velocity */
    CHECK_EQ_INT(fw.axis[0].mode, AXIS_MODE_VELOCITY);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x60FF, 0, 500, 4), 0);
    CHECK_EQ_INT(fw.axis[0].goal_velocity_cps, 0); /* not enabled yet */
    cw(0x06);
    cw(0x0F);
    CHECK_EQ_INT(fw.axis[0].goal_velocity_cps, 500);
    CHECK_EQ_INT((int32_t)fw_table_read(&fw, 0, 104, 4), 500); /* Goal Velocity */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x60FF, 0, (uint32_t)-700, 4), 0);
    CHECK_EQ_INT(fw.axis[0].goal_velocity_cps, -700);
    /* cyclic synchronous position: every target at once, no profile */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6081, 0, 10000, 4), 0);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6060, 0, 8, 1), 0);
    CHECK_EQ_INT(sdo_value(0x6061, 0), 8);
    CHECK_EQ_INT(fw.axis[0].mode, AXIS_MODE_POSITION);
    CHECK_EQ_INT(fw.axis[0].cfg.profile_vel_cps, 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, 112, 4), 10000); /* the table keeps the host's value */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x607A, 0, 1234, 4), 0);
    CHECK_EQ_INT(fw.axis[0].goal_position, 1234);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(axis_trajectory_position(&fw.axis[0]), 1234);
    CHECK_EQ_INT(sw() & 0x1000, 0x1000);
    /* back to profile position: the profile is back */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6060, 0, 1, 1), 0);
    CHECK_EQ_INT(fw.axis[0].cfg.profile_vel_cps, 10000);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6060, 0, 4, 1), 0x06090030);
}

/* 0x6061 shows the mode chosen while the axis runs that mode's loop, else the first 402 mode of
 * the loop its Operating Mode (set over Dynamixel) runs: extended position is the position loop,
 * PWM has no mode. */
TEST(cia402_mode_display_follows_the_dynamixel_operating_mode)
{
    boot();
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sdo_value(0x6061, 0), 1);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6060, 0, 8, 1), 0);
    dxl_write(11, 4, 1); /* extended position */
    CHECK_EQ_INT(sdo_value(0x6061, 0), 8);
    dxl_write(11, 1, 1); /* velocity */
    CHECK_EQ_INT(sdo_value(0x6061, 0), 3);
    dxl_write(11, 16, 1); /* PWM */
    CHECK_EQ_INT(sdo_value(0x6061, 0), 0);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6060, 0, 1, 1), 0); /* back to position mode */
    CHECK_EQ_INT(fw.axis[0].mode, AXIS_MODE_POSITION);
    dxl_write(11, 4, 1);
    CHECK_EQ_INT(sdo_value(0x6061, 0), 1);
    CHECK_EQ_INT(sdo_value(0x6060, 0), 1);
}

TEST(cia402_follows_the_dynamixel_face)
{
    boot();
    coc_tick_ms(&fw, 1);
    dxl_write(64, 1, 1); /* Torque Enable over Dynamixel */
    CHECK(fw.axis[0].torque_on);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(state(), SW_OE);
    dxl_write(64, 0, 1);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(state(), SW_SOD);
    /* Profile Velocity written over Dynamixel reads back over CANopen */
    dxl_write(112, 4321, 4);
    CHECK_EQ_INT(sdo_value(0x6081, 0), 4321);
    /* a goal set over CANopen reads back over Dynamixel */
    cw(0x06);
    cw(0x0F);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x607A, 0, 777, 4), 0);
    cw(0x1F);
    CHECK_EQ_INT((int32_t)fw_table_read(&fw, 0, 116, 4), 777);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sdo_value(0x6064, 0), fw_table_read(&fw, 0, 132, 4));
}

/* Cyclic synchronous torque: 0x6071 (per mille of the rated torque, whose current 0x6075 is the
 * Current Limit) is Goal Current at once while enabled, clamped to the limit (bit 11); 0x6077 is
 * Present Current in the same per mille; the axis runs in Dynamixel Current mode. */
TEST(cia402_cyclic_synchronous_torque)
{
    boot();
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(sdo_value(0x6075, 0), 3000);          /* the factory Current Limit, mA */
    CHECK_EQ_INT(sdo_value(0x6076, 0), 78);            /* 26.1 mN m/A x 3 A */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6060, 0, 10, 1), 0);
    CHECK_EQ_INT(sdo_value(0x6061, 0), 10);
    CHECK_EQ_INT(fw.axis[0].mode, AXIS_MODE_CURRENT);
    CHECK_EQ_INT(fw_table_read(&fw, 0, 11, 1), 0);     /* Operating Mode: current */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6071, 0, 500, 2), 0);
    CHECK_EQ_INT(fw.axis[0].goal_current_mA, 0);       /* not enabled yet */
    cw(0x06);
    cw(0x0F);
    CHECK_EQ_INT(state(), SW_OE);
    CHECK_EQ_INT(fw.axis[0].goal_current_mA, 1500);    /* 500 per mille of 3000 mA */
    CHECK_EQ_INT((int16_t)fw_table_read(&fw, 0, 102, 2), 1500); /* Goal Current */
    CHECK_EQ_INT(sw() & 0x1800, 0x1000);               /* following, no limit */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6071, 0, (uint16_t)-333, 2), 0);
    CHECK_EQ_INT(fw.axis[0].goal_current_mA, -999);    /* -333 x 3 = -999 mA */
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6071, 0, 1200, 2), 0);
    CHECK_EQ_INT(fw.axis[0].goal_current_mA, 3000);    /* beyond the rated torque: the limit */
    CHECK_EQ_INT(sw() & 0x0800, 0x0800);
    /* 0x6077 from the sensed current: 750 mA of 3000 is 250 per mille, -1 mA rounds to 0 */
    hal_test_current_mA[0] = 750;
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT((int16_t)sdo_value(0x6077, 0), 250);
    hal_test_current_mA[0] = -1502;
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT((int16_t)sdo_value(0x6077, 0), -501);
    /* a quick stop in CST is 0 mA at once, and a fault reaction's stop is over at once too */
    cw(0x02);
    CHECK_EQ_INT(state(), SW_QSA);
    CHECK_EQ_INT(fw.axis[0].goal_current_mA, 0);
    cw(0x0F);
    CHECK_EQ_INT(state(), SW_OE);
    /* Current mode chosen over Dynamixel shows CST; current-based position shows PP (its loop
     * is the position loop's) */
    cw(0x00);
    dxl_write(11, 1, 1);
    CHECK_EQ_INT(sdo_value(0x6061, 0), 3);
    dxl_write(11, 0, 1);
    CHECK_EQ_INT(sdo_value(0x6061, 0), 10);
    dxl_write(11, 5, 1);
    CHECK_EQ_INT(sdo_value(0x6061, 0), 1);
    hal_test_current_mA[0] = 0;
}
