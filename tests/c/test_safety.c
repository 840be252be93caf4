/* The firmware keeps control: Velocity Limit bounds every trajectory, a burst of encoder errors
 * stops the axis whatever Shutdown says, the board's faults (fw_fault) and slow checks
 * (fw_supervise) reach Hardware Error Status, torque and, on CAN, a CiA 402 FAULT with its EMCY;
 * a board that restarted on its own says so until REBOOT. */
#include "co_client.h"
#include "control_table.h"
#include "dxl_packet.h"
#include "dxl_slave.h"
#include "harness.h"

static fw_t fw;

/* Axis 0 of a booted one-axis board, torque on (over the Dynamixel face). */
static void boot_on(void)
{
    coc_boot(&fw, 1);
    fw_encoder_edge(&fw, 0, 0);
    coc_tick_ms(&fw, 1);
    uint8_t p[3] = {CT_ADDR_TORQUE_ENABLE, 0, 1}, pkt[16];
    uint16_t n = dxlp_build(pkt, 1, DXL_INST_WRITE, p, 3);
    for (uint16_t i = 0; i < n; i++)
        fw_uart_rx(&fw, pkt[i]);
    hal_test_tx_clear();
    CHECK(fw.axis[0].torque_on);
}

static void reboot(void)
{
    uint8_t pkt[16];
    uint16_t n = dxlp_build(pkt, 1, DXL_INST_REBOOT, NULL, 0);
    for (uint16_t i = 0; i < n; i++)
        fw_uart_rx(&fw, pkt[i]);
    hal_test_tx_clear();
}

static int32_t trajectory_velocity(void)
{
    return (int32_t)fw_table_read(&fw, 0, CT_ADDR_VELOCITY_TRAJECTORY, 4);
}

TEST(safety_a_step_goal_moves_at_the_velocity_limit)
{
    boot_on();
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_VELOCITY_LIMIT, 4), CT_VELOCITY_LIMIT);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_PROFILE_VELOCITY, 4), 0);
    axis_set_goal_position(&fw.axis[0], 20000); /* no profile: a step, once */
    int32_t peak = 0;
    int ticks = 0;
    while (!profile_done(&fw.axis[0].profile) && ticks < 2000) {
        coc_tick_ms(&fw, 1);
        int32_t v = trajectory_velocity();
        peak = v > peak ? v : peak;
        ticks++;
    }
    CHECK_EQ_INT(peak, CT_VELOCITY_LIMIT);
    /* 20000 counts at 40000 counts/s: half a second, to the tick */
    CHECK(abs(ticks - 20000 * 1000 / CT_VELOCITY_LIMIT) <= 1);
    CHECK_EQ_INT(axis_trajectory_position(&fw.axis[0]), 20000);
}

TEST(safety_profile_velocity_above_the_limit_plans_at_the_limit)
{
    boot_on();
    axis_config_t cfg = fw.axis[0].cfg;
    cfg.profile_vel_cps = 100000;
    cfg.profile_acc_cps2 = 400000;
    cfg.vel_limit_cps = 25000;
    axis_configure(&fw.axis[0], &cfg);
    axis_set_goal_position(&fw.axis[0], -15000); /* 0.66 s: within the overload's 1 s (no plant) */
    int32_t peak = 0;
    for (int k = 0; k < 800; k++) {
        coc_tick_ms(&fw, 1);
        int32_t v = -trajectory_velocity();
        peak = v > peak ? v : peak;
    }
    CHECK_EQ_INT(peak, 25000);
    CHECK_EQ_INT(axis_trajectory_position(&fw.axis[0]), -15000);
}

/* forward edges of axis 0 from count c (A leading B) */
static uint8_t ab_of(int c)
{
    static const uint8_t gray[4] = {0x0, 0x2, 0x3, 0x1};
    return gray[c & 3];
}

TEST(safety_an_encoder_glitch_is_a_warning_a_burst_stops_the_axis)
{
    boot_on();
    uint8_t ab = ab_of(0);
    /* one noise spike: both channels flip and back, two undecodable transitions */
    fw_encoder_edge(&fw, 0, ab ^ 3u);
    fw_encoder_edge(&fw, 0, ab);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(fw.axis[0].hw_error, AXIS_HW_ERR_ENCODER);
    CHECK(fw.axis[0].torque_on); /* the factory Shutdown (0x34) leaves the encoder bit out */
    /* a burst: edges faster than they are taken, AXIS_ENCODER_BURST transitions in one tick */
    for (unsigned k = 0; k < AXIS_ENCODER_BURST / 2u; k++) {
        fw_encoder_edge(&fw, 0, ab ^ 3u);
        fw_encoder_edge(&fw, 0, ab);
    }
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(fw.axis[0].hw_error, AXIS_HW_ERR_ENCODER | AXIS_HW_ERR_CONTROL_LOST);
    CHECK(!fw.axis[0].torque_on);
    CHECK_EQ_INT(hal_test_pwm[0], 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_TORQUE_ENABLE, 1), 0);
    /* torque is refused until REBOOT */
    axis_set_torque(&fw.axis[0], true);
    CHECK(!fw.axis[0].torque_on);
    reboot();
    CHECK_EQ_INT(fw.axis[0].hw_error, 0);
    CHECK_EQ_INT(hal_test_restarted, 1);
    axis_set_torque(&fw.axis[0], true);
    CHECK(fw.axis[0].torque_on);
}

/* n edges of channel A with B stuck (a dead B): the count steps +1, -1, +1, ... */
static void dead_b_edges(int n)
{
    static uint8_t a;
    for (int k = 0; k < n; k++) {
        a ^= 0x2u;
        fw_encoder_edge(&fw, 0, a);
    }
}

TEST(safety_a_dead_channel_stops_a_driven_axis_within_its_window)
{
    boot_on();
    axis_set_goal_position(&fw.axis[0], 20000); /* the drive goes to the PWM Limit ... */
    int ticks = 0;
    while (fw.axis[0].torque_on && ticks < 200) {
        dead_b_edges(ticks + 1); /* ... the shaft turns faster, the count stands */
        coc_tick_ms(&fw, 1);
        ticks++;
    }
    CHECK(!fw.axis[0].torque_on);
    CHECK_EQ_INT(fw.axis[0].hw_error, AXIS_HW_ERR_ENCODER | AXIS_HW_ERR_CONTROL_LOST);
    CHECK(ticks <= 40); /* the drive saturates, then at most a window of 16 ticks */
    CHECK_EQ_INT(hal_test_pwm[0], 0);
}

TEST(safety_a_locked_rotor_or_a_limit_cycle_is_not_a_dead_channel)
{
    boot_on();
    /* a locked rotor at the PWM Limit: the count stands still (the overload check's, after 1 s) */
    axis_set_goal_position(&fw.axis[0], 20000);
    coc_tick_ms(&fw, 200);
    CHECK(fw.axis[0].torque_on);
    CHECK_EQ_INT(fw.axis[0].hw_error, 0);
    reboot();
    boot_on();
    /* a limit cycle across an edge: the count toggles, the drive reverses with it */
    axis_config_t cfg = fw.axis[0].cfg;
    cfg.pos_kp = 2000.0f; /* PWM per count: one count saturates the drive */
    axis_configure(&fw.axis[0], &cfg);
    axis_set_goal_position(&fw.axis[0], 1);
    uint8_t ab = ab_of(0);
    int edges = 0, saturated = 0;
    for (int k = 0; k < 100; k++) {
        coc_tick_ms(&fw, 1);
        int16_t pwm = hal_test_pwm[0];
        saturated += pwm == fw.axis[0].cfg.pwm_limit || pwm == -fw.axis[0].cfg.pwm_limit;
        uint8_t next = pwm > 0 ? ab_of(1) : ab_of(0);
        edges += next != ab;
        if (next != ab)
            fw_encoder_edge(&fw, 0, next);
        ab = next;
    }
    CHECK(edges >= 20 && saturated >= 20); /* it cycled, driven hard both ways */
    CHECK(fw.axis[0].torque_on);
    CHECK_EQ_INT(fw.axis[0].hw_error & AXIS_HW_ERR_ENCODER, 0);
}

TEST(safety_control_lost_stops_the_axis_whatever_shutdown_says)
{
    boot_on();
    axis_config_t cfg = fw.axis[0].cfg;
    cfg.shutdown_mask = 0u;
    axis_configure(&fw.axis[0], &cfg);
    axis_set_goal_position(&fw.axis[0], 5000);
    coc_tick_ms(&fw, 3);
    CHECK(hal_test_pwm[0] != 0);
    fw_fault(&fw, 1u, AXIS_HW_ERR_CONTROL_LOST);
    CHECK(!fw.axis[0].torque_on);
    CHECK_EQ_INT(hal_test_pwm[0], 0); /* at once, not at the next tick */
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_HARDWARE_ERROR_STATUS, 1), AXIS_HW_ERR_CONTROL_LOST);
    coc_tick_ms(&fw, 5);
    CHECK_EQ_INT(hal_test_pwm[0], 0);
    /* a warning bit outside the mask leaves torque on */
    reboot();
    boot_on();
    fw_fault(&fw, 1u, AXIS_HW_ERR_ENCODER);
    CHECK(fw.axis[0].torque_on);
}

TEST(safety_supervision_voltage_temperature_bridge)
{
    boot_on();
    fw_supervise(&fw);
    CHECK_EQ_INT(fw.axis[0].hw_error, 0);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_PRESENT_TEMPERATURE, 1), 25);
    /* supply below Min Voltage Limit: a warning (not in the factory Shutdown), as the X series */
    hal_test_voltage_dV = (uint16_t)(fw_table_read(&fw, 0, CT_ADDR_MIN_VOLTAGE_LIMIT, 2) - 1u);
    fw_supervise(&fw);
    CHECK_EQ_INT(fw.axis[0].hw_error, AXIS_HW_ERR_INPUT_VOLTAGE);
    CHECK(fw.axis[0].torque_on);
    /* above Temperature Limit: overheating, in the factory Shutdown: torque off */
    hal_test_voltage_dV = 240;
    hal_test_temperature_C[0] = (int16_t)fw_table_read(&fw, 0, CT_ADDR_TEMPERATURE_LIMIT, 1);
    fw_supervise(&fw);
    CHECK(fw.axis[0].torque_on); /* at the limit is not above it */
    hal_test_temperature_C[0]++;
    fw_supervise(&fw);
    CHECK_EQ_INT(fw.axis[0].hw_error, AXIS_HW_ERR_INPUT_VOLTAGE | AXIS_HW_ERR_OVERHEATING);
    CHECK(!fw.axis[0].torque_on);
    CHECK_EQ_INT(fw_table_read(&fw, 0, CT_ADDR_PRESENT_TEMPERATURE, 1), 81);
    /* the bridge's fault line: electrical shock, torque off */
    reboot();
    hal_test_temperature_C[0] = 25;
    boot_on();
    hal_test_bridge_fault[0] = 1;
    fw_supervise(&fw);
    CHECK_EQ_INT(fw.axis[0].hw_error, AXIS_HW_ERR_ELECTRICAL_SHOCK);
    CHECK(!fw.axis[0].torque_on);
}

TEST(safety_a_watchdog_reset_is_reported_until_reboot)
{
    hal_test_reset();
    hal_test_reset_cause = HAL_RESET_WATCHDOG;
    fw_init(&fw, 2);
    for (uint8_t k = 0; k < 2; k++)
        CHECK_EQ_INT(fw_table_read(&fw, k, CT_ADDR_HARDWARE_ERROR_STATUS, 1),
                     AXIS_HW_ERR_CONTROL_LOST);
    axis_set_torque(&fw.axis[0], true);
    CHECK(!fw.axis[0].torque_on);
    hal_test_reset_cause = HAL_RESET_BROWN_OUT;
    fw_init(&fw, 1);
    CHECK_EQ_INT(fw.axis[0].hw_error, AXIS_HW_ERR_INPUT_VOLTAGE);
    axis_set_torque(&fw.axis[0], true);
    CHECK(fw.axis[0].torque_on); /* a warning: the factory Shutdown leaves it out */
}

#ifndef FW_NO_CAN
static int64_t sdo(uint16_t index)
{
    int64_t v = 0;
    CHECK_EQ_INT(coc_sdo_read(&fw, 1, index, 0, &v), 0);
    return v;
}

/* Operation enabled over CANopen, then a fault of the board: FAULT, EMCY with the code */
static void can_fault(uint8_t bits, uint16_t code)
{
    coc_boot(&fw, 1);
    coc_tick_ms(&fw, 1);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6040, 0, 0x06, 2), 0);
    CHECK_EQ_INT(coc_sdo_write(&fw, 1, 0x6040, 0, 0x0F, 2), 0);
    hal_test_can_clear();
    fw_fault(&fw, 1u, bits);
    coc_tick_ms(&fw, 2);
    CHECK_EQ_INT(coc_count(0x081), 1);
    const hal_test_can_frame_t *e = coc_last(0x081);
    CHECK(e != NULL && (e->data[0] | e->data[1] << 8) == code && e->data[3] == bits);
    CHECK_EQ_INT(coc_statusword(&fw, 1) & 0x4F, 0x08); /* FAULT (the SDO clears the frames) */
    CHECK_EQ_INT(sdo(0x603F), code);
}

TEST(safety_faults_are_cia402_faults_with_their_emcy)
{
    can_fault(AXIS_HW_ERR_ENCODER | AXIS_HW_ERR_CONTROL_LOST, 0x7305);
    can_fault(AXIS_HW_ERR_CONTROL_LOST, 0x6100);
    can_fault(AXIS_HW_ERR_OVERHEATING, 0x4310);
    can_fault(AXIS_HW_ERR_ELECTRICAL_SHOCK, 0x2320);
}
#endif
