/* fw.c -- the firmware as a board sees it: N axes, their control tables, one Dynamixel link.
 *
 * Bus watchdog (98), as on the X series: a value v in 1..127 arms it while Torque Enable = 1;
 * when no instruction packet has reached the axis (its ID or broadcast, so SYNC/BULK packets
 * count) for more than v x 20 ms, the axis stops (axis_stop: decelerate and hold), Bus Watchdog
 * reads -1, and goal writes get Data Range Error until the host writes 0 (axis_release_stop).
 * Time is the sum of the dt of fw_control_tick, in whole ms.
 *
 * The Baud Rate (8) is the link's, not an axis': a write to one axis' Baud Rate is copied into
 * every axis' table and EEPROM, and the link changes after that write's status went out.
 */
#include "fw.h"

#include <string.h>

#include "hal.h"
#include "numeric.h"
#include "xseries.h"

/* The EEPROM's layout (hal.h HAL_EEPROM_SIZE), the same on every tier for up to eight axes:
 *      0 ..  551  the control tables' slots, CT_EEPROM_SLOT_SIZE (69) apart (control_table.h)
 *    960 .. 1023  the profiles' configuration records, 8 apart (compat.h)
 *   1024 .. 2751  the CANopen nodes' stored parameters, 216 apart (canopen.h; builds with CAN)
 * Checked here for this build's FW_MAX_AXES, in whole numbers (no unsigned difference to wrap). */
#define FW_EEPROM_CHECK(name, cond) typedef char fw_eeprom_##name[(cond) ? 1 : -1]
FW_EEPROM_CHECK(at_most_eight_axes, FW_MAX_AXES >= 1 && FW_MAX_AXES <= 8);
#ifndef FW_NO_PROFILES
FW_EEPROM_CHECK(slots_below_config, FW_MAX_AXES * CT_EEPROM_SLOT_SIZE <= COMPAT_CONFIG_ADDR);
FW_EEPROM_CHECK(config_in_first_kb,
                COMPAT_CONFIG_ADDR + FW_MAX_AXES * COMPAT_CONFIG_STRIDE <= 1024u &&
                    COMPAT_CONFIG_STRIDE >= COMPAT_CONFIG_SIZE && 1024u <= HAL_EEPROM_SIZE);
#else
FW_EEPROM_CHECK(slots_fit, FW_MAX_AXES * CT_EEPROM_SLOT_SIZE <= HAL_EEPROM_SIZE);
#endif
#ifndef FW_NO_CAN
FW_EEPROM_CHECK(can_above_first_kb, CO_STORE_ORIGIN >= 1024u &&
                                        FW_MAX_AXES * CT_EEPROM_SLOT_SIZE <= CO_STORE_ORIGIN);
FW_EEPROM_CHECK(can_fits, CO_STORE_BASE(FW_MAX_AXES) <= HAL_EEPROM_SIZE);
#endif

/* The link clock counts a tick of at most this (its ms sum is 16 bits; time_us_rem + dt_us
 * stays inside 32). */
#define FW_LINK_DT_MAX_US 60000000u

/* The table shows the goals the axis actually holds (torque-on and mode changes, the watchdog
 * stop and a reboot may replace the host's). */
static void mirror_goals(fw_t *fw, uint8_t k)
{
    const axis_t *ax = &fw->axis[k];
    ct_t *t = &fw->table[k];
    ct_put(t, CT_ADDR_GOAL_POSITION, CT_LEN_GOAL_POSITION, (uint32_t)ax->goal_position);
    ct_put(t, CT_ADDR_GOAL_VELOCITY, CT_LEN_GOAL_VELOCITY, (uint32_t)ax->goal_velocity_cps);
    ct_put(t, CT_ADDR_GOAL_PWM, CT_LEN_GOAL_PWM, (uint32_t)(int32_t)ax->goal_pwm);
#ifndef FW_NO_CURRENT_SENSE
    ct_put(t, CT_ADDR_GOAL_CURRENT, CT_LEN_GOAL_CURRENT, (uint32_t)(int32_t)ax->goal_current_mA);
#endif
#ifndef FW_NO_PROFILES
    if (xs_active(t))
        xs_goals(t); /* into the profile's units */
#endif
}

/* Axis k's temperature sense as the one byte of Present Temperature (below 0 degrees C: 0). */
static uint8_t present_temperature(uint8_t k)
{
    return (uint8_t)clamp_i32(hal_temperature_read_C(k), 0, 255);
}

/* Present values and axis state of the last tick (or applied write) into t, axis k's table or a
 * copy of it; the sensed current and supply voltage as the HAL has them now (its last
 * conversions). */
static void put_present(const fw_t *fw, uint8_t k, ct_t *t)
{
    const axis_t *ax = &fw->axis[k];
    t->image[CT_ADDR_TORQUE_ENABLE] = ax->torque_on ? 1u : 0u; /* a shutdown switches it off */
    t->image[CT_ADDR_HARDWARE_ERROR_STATUS] = ax->hw_error;
    /* Realtime Tick: ms mod 32768 */
    ct_put(t, CT_ADDR_REALTIME_TICK, CT_LEN_REALTIME_TICK, fw->time_ms & 0x7FFFu);
    t->image[CT_ADDR_MOVING] = axis_moving(ax) ? 1u : 0u;
    t->image[CT_ADDR_MOVING_STATUS] = axis_moving_status(ax);
    ct_put(t, CT_ADDR_PRESENT_PWM, CT_LEN_PRESENT_PWM, (uint32_t)(int32_t)ax->present_pwm);
    ct_put(t, CT_ADDR_PRESENT_CURRENT, CT_LEN_PRESENT_CURRENT,
           (uint32_t)(int32_t)hal_current_read_mA(k));
    ct_put(t, CT_ADDR_PRESENT_VELOCITY, CT_LEN_PRESENT_VELOCITY,
           (uint32_t)axis_present_velocity_cps(ax));
    ct_put(t, CT_ADDR_PRESENT_POSITION, CT_LEN_PRESENT_POSITION, (uint32_t)ax->present_position);
    ct_put(t, CT_ADDR_VELOCITY_TRAJECTORY, CT_LEN_VELOCITY_TRAJECTORY,
           (uint32_t)axis_trajectory_velocity_cps(ax));
    ct_put(t, CT_ADDR_POSITION_TRAJECTORY, CT_LEN_POSITION_TRAJECTORY,
           (uint32_t)axis_trajectory_position(ax));
    ct_put(t, CT_ADDR_PRESENT_INPUT_VOLTAGE, CT_LEN_PRESENT_INPUT_VOLTAGE,
           hal_input_voltage_read_dV());
    t->image[CT_ADDR_PRESENT_TEMPERATURE] = present_temperature(k);
    ct_put(t, CT_ADDR_LINK_RX_OVERRUNS, CT_LEN_LINK_RX_OVERRUNS, hal_uart_rx_overruns());
    ct_put(t, CT_ADDR_LINK_CRC_ERRORS, CT_LEN_LINK_CRC_ERRORS, (uint16_t)fw->dxl.crc_errors);
    ct_put(t, CT_ADDR_LINK_DROPPED_BYTES, CT_LEN_LINK_DROPPED_BYTES, (uint16_t)fw->dxl.dropped);
#ifndef FW_NO_PROFILES
    if (xs_active(t))
        xs_present(t); /* into the profile's units */
#endif
}

/* Axis k's table after an applied write: its present values now; and whether its tick needs
 * the current sense (fw->sensed: every mode change comes through here). */
static void refresh(fw_t *fw, uint8_t k)
{
    put_present(fw, k, &fw->table[k]);
#ifndef FW_NO_CURRENT_SENSE
    uint8_t bit = (uint8_t)(1u << k);
    if (axis_current_mode(fw->axis[k].mode))
        fw->sensed |= bit;
    else
        fw->sensed &= (uint8_t)~bit;
#endif
}

/* The tick leaves the present values in the axes (fw->stale) and they go into the tables only
 * before something reads them: the next protocol byte or CAN frame, a TPDO, fw_table_read.  The
 * tick and the protocol never run nested, so every read sees all values of one tick (a
 * SYNC_READ's items of an axis are consistent), and a tick saves ~390 AVR cycles per axis. */
static void freshen(fw_t *fw)
{
    if (!fw->stale)
        return;
    for (uint8_t k = 0; k < fw->n_axes; k++)
        put_present(fw, k, &fw->table[k]);
    fw->stale = false;
}

/* The settings of axis k's table into the axis (CiA 402 cyclic synchronous position runs without
 * the profile, see cia402.h). */
static void configure_axis(fw_t *fw, uint8_t k)
{
    axis_config_t cfg;
#ifndef FW_NO_CAN
    cia402_axis_config(&fw->can[k].drive, &fw->table[k], &cfg);
#else
    ct_axis_config(&fw->table[k], &cfg);
#endif
    axis_configure(&fw->axis[k], &cfg);
}

/* Axis k's Bus Watchdog (its table) into watchdog_set; its timer from 0. */
static void watchdog_armed(fw_t *fw, uint8_t k)
{
    uint8_t bit = (uint8_t)(1u << k);
    if (fw->table[k].image[CT_ADDR_BUS_WATCHDOG] != 0)
        fw->watchdog_set |= bit;
    else
        fw->watchdog_set &= (uint8_t)~bit;
    fw->watchdog_ms[k] = 0;
}

/* Start axis k from its table, as after power-up: controller state cleared, torque off. */
static void start_axis(fw_t *fw, uint8_t k)
{
    axis_t *ax = &fw->axis[k];
    axis_init(ax);
    configure_axis(fw, k);
    axis_set_mode(ax, (axis_mode_t)fw->table[k].image[CT_ADDR_OPERATING_MODE]);
    watchdog_armed(fw, k);
    mirror_goals(fw, k);
    refresh(fw, k);
}

/* Power-up / REBOOT of axis k: EEPROM area from the EEPROM (factory values if the slot is blank
 * or invalid), RAM area at its defaults, and what the board's guards cut off back in service. */
static void boot_axis(fw_t *fw, uint8_t k)
{
#ifndef FW_NO_PROFILES
    ct_factory_defaults_as(&fw->table[k], k, &fw->config[k]);
#else
    ct_factory_defaults(&fw->table[k], k);
#endif
    ct_eeprom_load(&fw->table[k], k);
    start_axis(fw, k);
    hal_axis_restart(k);
}

/* REBOOT / FACTORY_RESET of axis k.  An X-series servo's encoder is absolute: a profile's axis
 * keeps the shaft's count and reads within one turn of it afterwards (the multi-turn reset). */
static void reboot_axis(fw_t *fw, uint8_t k)
{
    axis_t *ax = &fw->axis[k];
    qdec_t q = ax->qdec;
    boot_axis(fw, k);
#ifndef FW_NO_PROFILES
    ct_t *t = &fw->table[k];
    if (xs_active(t)) {
        ax->qdec = q;
        ax->present_position = ax->goal_position = qdec_read(&ax->qdec);
        xs_clear_turns(t, ax->present_position);
        configure_axis(fw, k); /* the position limits moved with the turns */
        mirror_goals(fw, k);
        refresh(fw, k);
    }
#else
    (void)q;
#endif
}

/* Make code the link's baud rate: every axis' Baud Rate item (and EEPROM) and the UART. */
static void set_link_baud(fw_t *fw, uint8_t code)
{
    for (uint8_t j = 0; j < fw->n_axes; j++) {
        if (fw->table[j].image[CT_ADDR_BAUD_RATE] != code) {
            fw->table[j].image[CT_ADDR_BAUD_RATE] = code;
            ct_eeprom_save(&fw->table[j], j);
        }
    }
    if (code != fw->baud) {
        fw->baud = code;
        hal_uart_set_baud(ct_baud_bps(code));
    }
}

/* ---- the protocol faces' hooks (face_hooks.h) -------------------------------------------- */

/* Does the write [addr, addr+len) touch item NAME, or the items FIRST..LAST? */
#define TOUCHES(NAME) ct_range_touches(addr, len, CT_ADDR_##NAME, CT_LEN_##NAME)
#define TOUCHES_SPAN(FIRST, LAST)                                                                 \
    ct_range_touches(addr, len, CT_ADDR_##FIRST,                                                  \
                     (uint8_t)(CT_ADDR_##LAST + CT_LEN_##LAST - CT_ADDR_##FIRST))

/* A goal item of t as the axis takes it (a profile's in its units). */
static int32_t goal_of(const ct_t *t, uint16_t addr, uint8_t size)
{
#ifndef FW_NO_PROFILES
    if (xs_active(t))
        return xs_goal_in(t, addr);
#endif
    return ct_get_s(t, addr, size);
}

/* Apply a successful write of [addr, addr+len) of axis k to the axis and the EEPROM. */
static void on_written(void *ctx, uint8_t k, uint16_t addr, uint16_t len)
{
    fw_t *fw = ctx;
    axis_t *ax = &fw->axis[k];
    ct_t *t = &fw->table[k];
    if (addr < CT_EEPROM_SIZE) {
        ct_eeprom_save(t, k);
        if (TOUCHES(BAUD_RATE))
            set_link_baud(fw, t->image[CT_ADDR_BAUD_RATE]);
    }
    if (TOUCHES_SPAN(MOVING_THRESHOLD, SHUTDOWN) ||
        TOUCHES_SPAN(VELOCITY_I_GAIN, POSITION_P_GAIN) ||
        TOUCHES_SPAN(CURRENT_I_GAIN, BACK_EMF_GAIN) ||
        TOUCHES_SPAN(PROFILE_ACCELERATION, PROFILE_VELOCITY) ||
        (xs_active(t) && addr < CT_EEPROM_SIZE)) /* Drive Mode, Homing Offset: the units */
        configure_axis(fw, k);
    bool goals_replaced = false;
    if (TOUCHES(OPERATING_MODE)) {
        axis_set_mode(ax, (axis_mode_t)t->image[CT_ADDR_OPERATING_MODE]);
        goals_replaced = true;
    }
    bool torque_by_goal = false;
#ifndef FW_NO_PROFILES
    torque_by_goal = xs_active(t) && TOUCHES_SPAN(GOAL_PWM, GOAL_POSITION) && xs_torque_by_goal(t);
    if (torque_by_goal) /* Drive Mode bit 3 */
        t->image[CT_ADDR_TORQUE_ENABLE] = 1;
#endif
    if (TOUCHES(TORQUE_ENABLE) || torque_by_goal) {
        axis_set_torque(ax, t->image[CT_ADDR_TORQUE_ENABLE] != 0);
        goals_replaced = true;
    }
    if (TOUCHES(BUS_WATCHDOG)) {
        watchdog_armed(fw, k);
        if (t->image[CT_ADDR_BUS_WATCHDOG] == 0 && ax->stopped)
            axis_release_stop(ax);
    }
    if (TOUCHES(GOAL_PWM))
        axis_set_goal_pwm(ax, (int16_t)goal_of(t, CT_ADDR_GOAL_PWM, CT_LEN_GOAL_PWM));
    if (TOUCHES(GOAL_CURRENT))
        axis_set_goal_current(ax, (int16_t)goal_of(t, CT_ADDR_GOAL_CURRENT, CT_LEN_GOAL_CURRENT));
    if (TOUCHES(GOAL_VELOCITY)) {
        int32_t v = goal_of(t, CT_ADDR_GOAL_VELOCITY, CT_LEN_GOAL_VELOCITY);
#ifndef FW_NO_PROFILES
        if (xs_active(t) && ax->mode == AXIS_MODE_VELOCITY)
            xs_time_profile(t, ax, v);
#endif
        axis_set_goal_velocity(ax, v);
    }
    if (TOUCHES(GOAL_POSITION)) {
        int32_t c = goal_of(t, CT_ADDR_GOAL_POSITION, CT_LEN_GOAL_POSITION);
#ifndef FW_NO_PROFILES
        if (xs_active(t) && axis_position_mode(ax->mode))
            xs_time_profile(t, ax, c);
#endif
        axis_set_goal_position(ax, c);
    }
    if (goals_replaced)
        mirror_goals(fw, k);
    refresh(fw, k);
}

static void on_reboot(void *ctx, uint8_t k)
{
    reboot_axis(ctx, k);
}

static void on_factory_reset(void *ctx, uint8_t k, uint8_t option)
{
    fw_t *fw = ctx;
    ct_factory_reset(&fw->table[k], k, option);
    ct_eeprom_save(&fw->table[k], k);
    reboot_axis(fw, k);
    set_link_baud(fw, fw->table[k].image[CT_ADDR_BAUD_RATE]);
}

#ifndef FW_NO_PROFILES
/* CLEAR of axis k (a profile's; the face checked that it is at rest). */
static void on_clear(void *ctx, uint8_t k)
{
    fw_t *fw = ctx;
    xs_clear_turns(&fw->table[k], fw->axis[k].present_position);
    configure_axis(fw, k);
    mirror_goals(fw, k);
    refresh(fw, k);
}
#endif

static void on_heard(void *ctx, uint8_t k)
{
    fw_t *fw = ctx;
    fw->watchdog_ms[k] = 0;
}

static const face_hooks_t fw_hooks = {
    .written = on_written,
    .reboot = on_reboot,
    .factory_reset = on_factory_reset,
    .heard = on_heard,
#ifndef FW_NO_PROFILES
    .clear = on_clear,
#endif
};

static dxl_device_t device(fw_t *fw)
{
    dxl_device_t dev = {.table = fw->table, .n_axes = fw->n_axes, .hooks = &fw_hooks, .ctx = fw};
    return dev;
}

#ifndef FW_NO_PROFILES
/* The board configuration of axis k (compat.h): the profile it presents, native if none.  Out of
 * line: its buffer would give fw_init, inlined into the sketch's main(), a stack frame. */
FW_OUTLINE static void load_config(fw_t *fw, uint8_t k)
{
    uint8_t rec[COMPAT_CONFIG_SIZE];
    hal_eeprom_read((uint16_t)(COMPAT_CONFIG_ADDR + k * COMPAT_CONFIG_STRIDE), rec, sizeof rec);
    if (!compat_config_decode(rec, &fw->config[k]))
        fw->config[k].profile = COMPAT_NATIVE;
}
#endif

/* ---- fw.h -------------------------------------------------------------------------------- */

void fw_init(fw_t *fw, uint8_t n_axes)
{
    memset(fw, 0, sizeof *fw);
    fw->n_axes = n_axes < 1u ? 1u : n_axes > FW_MAX_AXES ? FW_MAX_AXES : n_axes;
    dxl_slave_init(&fw->dxl);
#ifndef FW_NO_PROFILES
    for (uint8_t k = 0; k < fw->n_axes; k++)
        load_config(fw, k);
#endif
    for (uint8_t k = 0; k < fw->n_axes; k++)
        boot_axis(fw, k);
    fw->baud = fw->table[0].image[CT_ADDR_BAUD_RATE];
    hal_uart_set_baud(ct_baud_bps(fw->baud));
    set_link_baud(fw, fw->baud); /* axes stored with another baud follow axis 0 */
#ifndef FW_NO_CAN
    for (uint8_t k = 0; k < fw->n_axes; k++)
        co_init(&fw->can[k], (uint8_t)(k + 1u), &fw->axis[k], &fw->table[k], &fw_hooks, fw);
#endif
    /* a board that restarted on its own says so until REBOOT: its axes' counts start from 0 */
    uint8_t all = (uint8_t)((1u << fw->n_axes) - 1u);
    uint8_t cause = hal_reset_cause();
    if (cause == HAL_RESET_WATCHDOG)
        fw_fault(fw, all, AXIS_HW_ERR_CONTROL_LOST);
    else if (cause == HAL_RESET_BROWN_OUT)
        fw_fault(fw, all, AXIS_HW_ERR_INPUT_VOLTAGE);
}

void fw_fault(fw_t *fw, uint8_t axes, uint8_t bits)
{
    freshen(fw);
    axis_t *ax = fw->axis;
    for (uint8_t k = 0; k < fw->n_axes; k++, ax++) {
        if (!(axes & (1u << k)))
            continue;
        axis_fault(ax, bits);
        if (!ax->torque_on)
            hal_pwm_write(k, 0);
        refresh(fw, k);
    }
}

/* Whether the supply dV is outside axis table t's Min/Max Voltage Limit (32, 34).  A profile's
 * limits are its model's (factory values the e-manual's) and so is the supply it checks: the
 * board's as the model sees it (xs_supply_dV). */
static bool supply_out_of_limits(const ct_t *t, uint16_t dV)
{
#ifndef FW_NO_PROFILES
    if (xs_active(t))
        dV = xs_supply_dV(t, dV);
#endif
    return dV < ct_get(t, CT_ADDR_MIN_VOLTAGE_LIMIT, CT_LEN_MIN_VOLTAGE_LIMIT) ||
           dV > ct_get(t, CT_ADDR_MAX_VOLTAGE_LIMIT, CT_LEN_MAX_VOLTAGE_LIMIT);
}

void fw_supervise(fw_t *fw)
{
    uint16_t dV = hal_input_voltage_read_dV();
    for (uint8_t k = 0; k < fw->n_axes; k++) {
        const ct_t *t = &fw->table[k];
        uint8_t bits = 0u;
        if (supply_out_of_limits(t, dV))
            bits |= AXIS_HW_ERR_INPUT_VOLTAGE;
        if (hal_temperature_read_C(k) > (int16_t)t->image[CT_ADDR_TEMPERATURE_LIMIT])
            bits |= AXIS_HW_ERR_OVERHEATING;
        if (hal_bridge_fault(k))
            bits |= AXIS_HW_ERR_ELECTRICAL_SHOCK;
        /* (bits already set need no fault again: that would refresh the table for nothing) */
        if ((bits & (uint8_t)~fw->axis[k].hw_error) != 0u)
            fw_fault(fw, (uint8_t)(1u << k), bits);
    }
}

void fw_encoder_edge(fw_t *fw, uint8_t axis, uint8_t ab)
{
    if (axis < fw->n_axes)
        axis_encoder_edge(&fw->axis[axis], ab);
}

void fw_uart_rx(fw_t *fw, uint8_t byte)
{
    freshen(fw);
    dxl_device_t dev = device(fw);
    dxl_slave_rx(&fw->dxl, &dev, byte);
}

#ifndef FW_NO_CAN
void fw_can_rx(fw_t *fw, uint16_t cob_id, const uint8_t *data, uint8_t len)
{
    freshen(fw);
    for (uint8_t k = 0; k < fw->n_axes; k++) {
        co_node_t *n = &fw->can[k];
        co_action_t act = co_rx(n, cob_id, data, len);
        if (act == CO_ACT_RESET_NODE) {
            boot_axis(fw, k);
            co_init(n, n->node_id, &fw->axis[k], &fw->table[k], &fw_hooks, fw);
        } else if (act == CO_ACT_AXIS) {
            mirror_goals(fw, k);
            refresh(fw, k);
        }
    }
}
#endif

/* The watchdog's stop of axis k (rare: out of the tick's frame). */
FW_COLD static void watchdog_trip(fw_t *fw, uint8_t k)
{
    axis_stop(&fw->axis[k]);
    fw->table[k].image[CT_ADDR_BUS_WATCHDOG] = CT_BUS_WATCHDOG_TRIPPED;
    mirror_goals(fw, k);
}

/* Axis k's bus watchdog (t, ax, wd_ms: its table, axis and timer, walked by the caller rather
 * than indexed: an index is a multiply by the structure's size on the AVR, per access). */
static void watchdog(fw_t *fw, uint8_t k, const ct_t *t, const axis_t *ax, uint16_t *wd_ms,
                     uint16_t elapsed_ms)
{
    uint8_t v = t->image[CT_ADDR_BUS_WATCHDOG];
    if (v == 0 || v == CT_BUS_WATCHDOG_TRIPPED || !ax->torque_on) {
        *wd_ms = 0;
        return;
    }
    uint32_t ms = (uint32_t)*wd_ms + elapsed_ms;
    *wd_ms = ms > 0xFFFFu ? 0xFFFFu : (uint16_t)ms;
    if (ms > (uint32_t)v * CT_BUS_WATCHDOG_UNIT_MS)
        watchdog_trip(fw, k);
}

#ifndef FW_NO_CURRENT_SENSE
/* The current loops' measurement: the sense as the HAL has it now (the native board sets it from
 * the plant just before the tick; the AVR's ADC converted it late in the last period,
 * hal_avr.c), and whether it is new: periods run back to back after a late loop share one. */
static void sense_currents(fw_t *fw)
{
    uint8_t rounds = hal_current_rounds();
    bool fresh = rounds != fw->current_rounds;
    fw->current_rounds = rounds;
    axis_t *ax = fw->axis;
    for (uint8_t k = 0; k < fw->n_axes; k++, ax++) {
        if (fw->sensed & (1u << k)) {
            ax->sensed_current_mA = hal_current_read_mA(k);
            ax->sensed_fresh = fresh;
        }
    }
}
#endif

void fw_control_tick(fw_t *fw, float dt_s)
{
    /* whole ms of link time; dt beyond a minute is taken as a minute */
    if (!pid_same_dt(dt_s, fw->dt_s)) { /* the tick period rarely changes: convert it once */
        uint32_t dt_us = us_from_s(dt_s);
        fw->dt_s = dt_s;
        fw->dt_us = dt_us < FW_LINK_DT_MAX_US ? dt_us : FW_LINK_DT_MAX_US;
    }
    uint32_t us = fw->time_us_rem + fw->dt_us;
    uint16_t elapsed_ms;
    if (fw->dt_us == 1000u) { /* the usual tick: a whole ms, the remainder stays */
        elapsed_ms = 1u;
    } else if (us < 2000u) { /* no 32-bit division (~600 cycles on the AVR) */
        elapsed_ms = us >= 1000u ? 1u : 0u;
        fw->time_us_rem = (uint16_t)(us - 1000u * elapsed_ms);
    } else {
        elapsed_ms = (uint16_t)(us / 1000u);
        fw->time_us_rem = (uint16_t)(us % 1000u);
    }
    fw->time_ms = (uint16_t)(fw->time_ms + elapsed_ms);

    if (dxl_slave_receiving(&fw->dxl)) {
        dxl_device_t dev = device(fw);
        dxl_slave_age(&fw->dxl, &dev, elapsed_ms);
    }

    uint8_t n = fw->n_axes;
    const axis_t *ax = fw->axis;
    if (fw->watchdog_set != 0) { /* (the others' timers are 0: watchdog_armed) */
        const ct_t *t = fw->table;
        uint16_t *wd_ms = fw->watchdog_ms;
        for (uint8_t k = 0; k < n; k++, t++, ax++, wd_ms++)
            watchdog(fw, k, t, ax, wd_ms, elapsed_ms);
    }
#ifndef FW_NO_CURRENT_SENSE
    if (fw->sensed != 0)
        sense_currents(fw);
#endif
    axis_tick_all(fw->axis, n, dt_s);
    for (uint8_t k = 0; k < n; k++) {
        axis_check_dead_channel(&fw->axis[k]);
        hal_pwm_write(k, fw->axis[k].present_pwm);
    }
    fw->stale = true;
#ifndef FW_NO_CAN
    for (uint8_t k = 0; k < fw->n_axes; k++) {
        if (fw->can[k].nmt_state == CO_NMT_OPERATIONAL)
            freshen(fw); /* its TPDOs may map present values */
        if (co_tick(&fw->can[k], elapsed_ms) == CO_ACT_AXIS)
            mirror_goals(fw, k);
    }
#endif
}

uint32_t fw_table_read(const fw_t *fw, uint8_t axis, uint16_t addr, uint8_t size)
{
    if (axis >= fw->n_axes || size == 0 || size > 4u || (uint32_t)addr + size > CT_SIZE)
        return 0;
    if (!fw->stale)
        return ct_get(&fw->table[axis], addr, size);
    ct_t t = fw->table[axis]; /* const: the last tick's values into a copy */
    put_present(fw, axis, &t);
    return ct_get(&t, addr, size);
}
