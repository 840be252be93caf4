/* cia402.c -- the CiA 402 power state machine and modes on an axis_t (see cia402.h). */
/* A board without CAN (FW_NO_CAN, see fw.h) builds none of this. */
#ifndef FW_NO_CAN
#include "cia402.h"

#include <string.h>

#include "canopen.h"

#ifdef FW_NO_CURRENT_SENSE
#error "a CAN board without a current sense would list the torque modes in 0x6502 (enums.def)"
#endif

/* Statusword bits 0..3, 5, 6 of each state (CiA 402 table; bit 5 is "x" where it is 0 here). */
static const uint16_t state_bits[] = {
    [CIA402_NOT_READY_TO_SWITCH_ON] = 0x0000u,
    [CIA402_SWITCH_ON_DISABLED] = 0x0040u,
    [CIA402_READY_TO_SWITCH_ON] = 0x0021u,
    [CIA402_SWITCHED_ON] = 0x0023u,
    [CIA402_OPERATION_ENABLED] = 0x0027u,
    [CIA402_QUICK_STOP_ACTIVE] = 0x0007u,
    [CIA402_FAULT_REACTION_ACTIVE] = 0x000Fu,
    [CIA402_FAULT] = 0x0008u,
};

static bool fault_condition(const axis_t *ax)
{
    return (ax->hw_error & ax->cfg.shutdown_mask) != 0u;
}

/* The EMCY code of the bits that stopped the axis, the first of this order; a lost control
 * (CONTROL_LOST, in every Shutdown mask) names its cause when another bit gives one (the
 * encoder's burst: 0x7305), else itself. */
static uint16_t emcy_code_of(const axis_t *ax)
{
    uint8_t err = ax->hw_error & ax->cfg.shutdown_mask;
    if (err & AXIS_HW_ERR_CONTROL_LOST)
        err = ax->hw_error;
    if (err & AXIS_HW_ERR_OVERLOAD)
        return CIA402_EMCY_OVERLOAD;
    if (err & AXIS_HW_ERR_ELECTRICAL_SHOCK)
        return CIA402_EMCY_ELECTRICAL_SHOCK;
    if (err & AXIS_HW_ERR_INPUT_VOLTAGE)
        return CIA402_EMCY_INPUT_VOLTAGE;
    if (err & AXIS_HW_ERR_OVERHEATING)
        return CIA402_EMCY_OVERHEATING;
    if (err & AXIS_HW_ERR_ENCODER)
        return CIA402_EMCY_ENCODER;
    return CIA402_EMCY_CONTROL_LOST;
}

static bool torque_state(uint8_t s)
{
    return s == CIA402_OPERATION_ENABLED || s == CIA402_QUICK_STOP_ACTIVE;
}

void cia402_emcy(cia402_t *d, uint16_t code)
{
    d->emcy_pending = true;
    d->emcy_code = code;
}

/* Leaving QUICK STOP ACTIVE or FAULT REACTION ACTIVE (the states that stop the axis): it takes
 * goals again, unless the bus watchdog holds it. */
static void end_stop(const cia402_t *d, axis_t *ax, const ct_t *ct)
{
    if ((d->state == CIA402_QUICK_STOP_ACTIVE || d->state == CIA402_FAULT_REACTION_ACTIVE) &&
        ct->image[CT_ADDR_BUS_WATCHDOG] != CT_BUS_WATCHDOG_TRIPPED)
        axis_release_stop(ax);
}

/* 0x6071 per mille of the Current Limit as mA, rounded half away from zero (|t| * limit fits:
 * 32768 * 10000 < 2^31). */
static int32_t torque_to_mA(int16_t permille, int32_t limit_mA)
{
    int32_t p = (int32_t)permille * limit_mA;
    return p >= 0 ? (p + 500) / 1000 : -((500 - p) / 1000);
}

/* CST while enabled: the axis' Goal Current is 0x6071's (bit 11 if the limit clamped it). */
static void follow_target_torque(cia402_t *d, axis_t *ax, const ct_t *ct)
{
    if (d->state != CIA402_OPERATION_ENABLED || d->op_mode != CIA402_MODE_CYCLIC_SYNC_TORQUE)
        return;
    int32_t mA = torque_to_mA(d->target_torque,
                              (int32_t)ct_get(ct, CT_ADDR_CURRENT_LIMIT, CT_LEN_CURRENT_LIMIT));
    int16_t sat = (int16_t)(mA > INT16_MAX ? INT16_MAX : (mA < -INT16_MAX ? -INT16_MAX : mA));
    axis_set_goal_current(ax, sat);
    d->limit_active = ax->goal_current_mA != mA;
}

static void enter(cia402_t *d, axis_t *ax, const ct_t *ct, uint8_t state)
{
    end_stop(d, ax, ct);
    if (state == CIA402_OPERATION_ENABLED && !ax->torque_on) {
        axis_set_torque(ax, true); /* goal = present position: the drive holds where it is */
        if (d->op_mode == CIA402_MODE_PROFILE_VELOCITY)
            axis_set_goal_velocity(ax, d->target_velocity);
        d->set_point = ax->goal_position;
        d->limit_active = false;
        d->state = state; /* (CST follows 0x6071 only while enabled) */
        follow_target_torque(d, ax, ct);
    } else if (state == CIA402_QUICK_STOP_ACTIVE) {
        axis_stop(ax);
    } else if (!torque_state(state)) {
        axis_set_torque(ax, false);
    }
    d->state = state;
}

/* The Operating Mode the 402 mode `mode` runs the axis in (enums.def); false for a mode
 * hilbridge lacks. */
static bool runs_in(int8_t mode, axis_mode_t *am)
{
    switch (mode) {
#define CIA402_MODE(name, value, axis_mode)                                                        \
    case (value):                                                                                  \
        *am = AXIS_MODE_##axis_mode;                                                               \
        return true;
#include "enums.def"
    default:
        return false;
    }
}

/* The mode an axis in Operating Mode am shows while no mode of its loop is chosen: the first of
 * enums.def's that runs that loop (extended position's is position's), none for PWM. */
static int8_t mode_shown(axis_mode_t am)
{
    if (axis_position_mode(am))
        am = AXIS_MODE_POSITION;
#define CIA402_MODE(name, value, axis_mode)                                                        \
    if (am == AXIS_MODE_##axis_mode)                                                               \
        return (value);
#include "enums.def"
    return CIA402_MODE_NONE;
}

void cia402_init(cia402_t *d, const axis_t *ax)
{
    memset(d, 0, sizeof *d);
    d->state = CIA402_NOT_READY_TO_SWITCH_ON;
    d->op_mode = mode_shown(ax->mode);
}

/* The command of a controlword (bit 7 = 0) in the present state: the next state, or the present
 * one where the command has no transition. */
static uint8_t command(uint8_t s, uint16_t cw)
{
    bool enable_voltage = (cw & CIA402_CW_ENABLE_VOLTAGE) != 0u;
    bool no_quick_stop = (cw & CIA402_CW_QUICK_STOP) != 0u;
    bool switch_on = (cw & CIA402_CW_SWITCH_ON) != 0u;
    bool enable_op = (cw & CIA402_CW_ENABLE_OPERATION) != 0u;
    bool active = s == CIA402_READY_TO_SWITCH_ON || s == CIA402_SWITCHED_ON ||
                  s == CIA402_OPERATION_ENABLED || s == CIA402_QUICK_STOP_ACTIVE;
    if (!enable_voltage) /* disable voltage: 7, 9, 10, 12 */
        return active ? CIA402_SWITCH_ON_DISABLED : s;
    if (!no_quick_stop) { /* quick stop: 7, 10, 11 */
        if (s == CIA402_OPERATION_ENABLED)
            return CIA402_QUICK_STOP_ACTIVE;
        return (s == CIA402_READY_TO_SWITCH_ON || s == CIA402_SWITCHED_ON)
                   ? CIA402_SWITCH_ON_DISABLED
                   : s;
    }
    if (!switch_on) /* shutdown: 2, 6, 8 */
        return (s == CIA402_SWITCH_ON_DISABLED || s == CIA402_SWITCHED_ON ||
                s == CIA402_OPERATION_ENABLED)
                   ? CIA402_READY_TO_SWITCH_ON
                   : s;
    if (!enable_op) /* switch on: 3; disable operation: 5 */
        return (s == CIA402_READY_TO_SWITCH_ON || s == CIA402_OPERATION_ENABLED)
                   ? CIA402_SWITCHED_ON
                   : s;
    /* switch on + enable operation: 3+4, 4, 16 */
    return (s == CIA402_READY_TO_SWITCH_ON || s == CIA402_SWITCHED_ON ||
            s == CIA402_QUICK_STOP_ACTIVE)
               ? CIA402_OPERATION_ENABLED
               : s;
}

/* Profile position: a new set-point on the 0->1 edge of bit 4, its acknowledge until bit 4 is 0. */
static void set_point_handshake(cia402_t *d, axis_t *ax, uint16_t prev, uint16_t cw)
{
    bool rise = (cw & CIA402_CW_NEW_SET_POINT) && !(prev & CIA402_CW_NEW_SET_POINT);
    if (!(cw & CIA402_CW_NEW_SET_POINT)) {
        d->set_point_ack = false;
        return;
    }
    if (!rise || d->state != CIA402_OPERATION_ENABLED ||
        d->op_mode != CIA402_MODE_PROFILE_POSITION)
        return;
    /* relative: to the last set-point, wrapping like the counts do */
    int32_t target = (cw & CIA402_CW_RELATIVE)
                         ? (int32_t)((uint32_t)d->set_point + (uint32_t)d->target_position)
                         : d->target_position;
    axis_set_goal_position(ax, target);
    d->set_point = target;
    d->limit_active = ax->goal_position != target;
    d->set_point_ack = true;
}

void cia402_controlword(cia402_t *d, axis_t *ax, const ct_t *ct, uint16_t cw)
{
    uint16_t prev = d->controlword;
    d->controlword = cw;
    if (d->state == CIA402_FAULT) {
        if ((cw & CIA402_CW_FAULT_RESET) && !(prev & CIA402_CW_FAULT_RESET)) { /* 15 */
            axis_clear_errors(ax);
            d->error_code = CIA402_EMCY_NO_ERROR;
            cia402_emcy(d, CIA402_EMCY_NO_ERROR);
            d->state = CIA402_SWITCH_ON_DISABLED;
        }
        return;
    }
    if (d->state == CIA402_NOT_READY_TO_SWITCH_ON || d->state == CIA402_FAULT_REACTION_ACTIVE ||
        (cw & CIA402_CW_FAULT_RESET))
        return;
    uint8_t next = command(d->state, cw);
    if (next != d->state)
        enter(d, ax, ct, next);
    set_point_handshake(d, ax, prev, cw);
}

void cia402_axis_config(const cia402_t *d, const ct_t *ct, axis_config_t *cfg)
{
    ct_axis_config(ct, cfg);
    if (d->op_mode == CIA402_MODE_CYCLIC_SYNC_POSITION) {
        /* the host's targets are the trajectory: no profile, and no bound on it (axis.h) */
        cfg->profile_vel_cps = 0u;
        cfg->profile_acc_cps2 = 0u;
        cfg->vel_limit_cps = 0;
    }
}

uint32_t cia402_set_mode(cia402_t *d, axis_t *ax, ct_t *ct, int8_t mode)
{
    axis_mode_t am;
    if (!runs_in(mode, &am))
        return CO_SDO_ABORT_RANGE;
    d->op_mode = mode;
    if (ax->mode != am) {
        axis_set_mode(ax, am); /* bumpless: an enabled axis holds its present state */
        ct->image[CT_ADDR_OPERATING_MODE] = (uint8_t)am;
    }
    axis_config_t cfg;
    cia402_axis_config(d, ct, &cfg);
    axis_configure(ax, &cfg);
    if (torque_state(d->state) && mode == CIA402_MODE_PROFILE_VELOCITY)
        axis_set_goal_velocity(ax, d->target_velocity);
    d->set_point = ax->goal_position;
    d->set_point_ack = false;
    d->limit_active = false;
    follow_target_torque(d, ax, ct);
    return 0u;
}

void cia402_set_target_position(cia402_t *d, axis_t *ax, int32_t counts)
{
    d->target_position = counts;
    if (d->state == CIA402_OPERATION_ENABLED && d->op_mode == CIA402_MODE_CYCLIC_SYNC_POSITION) {
        axis_set_goal_position(ax, counts);
        d->limit_active = ax->goal_position != counts;
    }
}

void cia402_set_target_velocity(cia402_t *d, axis_t *ax, int32_t cps)
{
    d->target_velocity = cps;
    if (d->state == CIA402_OPERATION_ENABLED && d->op_mode == CIA402_MODE_PROFILE_VELOCITY) {
        axis_set_goal_velocity(ax, cps);
        d->limit_active = ax->goal_velocity_cps != cps;
    }
}

void cia402_set_target_torque(cia402_t *d, axis_t *ax, const ct_t *ct, int16_t permille)
{
    d->target_torque = permille;
    follow_target_torque(d, ax, ct);
}

int16_t cia402_torque_actual(const ct_t *ct)
{
    int32_t limit = (int32_t)ct_get(ct, CT_ADDR_CURRENT_LIMIT, CT_LEN_CURRENT_LIMIT);
    if (limit == 0)
        return 0;
    int32_t p = ct_get_s(ct, CT_ADDR_PRESENT_CURRENT, CT_LEN_PRESENT_CURRENT) * 1000;
    int32_t half = limit / 2; /* rounded half away from zero */
    int32_t t = p >= 0 ? (p + half) / limit : -((half - p) / limit);
    return (int16_t)(t > INT16_MAX ? INT16_MAX : (t < INT16_MIN ? INT16_MIN : t));
}

/* The fault reaction's stop is over: no torque, or the axis stands (axis_stop's braking done;
 * PWM and Current mode stop at once). */
static bool stands(const axis_t *ax)
{
    if (!ax->torque_on || ax->mode == AXIS_MODE_PWM || ax->mode == AXIS_MODE_CURRENT)
        return true;
    if (ax->mode == AXIS_MODE_VELOCITY)
        return vel_ramp_done(&ax->vel_ramp);
    return profile_done(&ax->profile);
}

void cia402_heartbeat_event(cia402_t *d, axis_t *ax, const ct_t *ct, int16_t option)
{
    cia402_emcy(d, CIA402_EMCY_HEARTBEAT);
    uint8_t s = d->state;
    if (option == CIA402_ABORT_FAULT && s != CIA402_NOT_READY_TO_SWITCH_ON &&
        s != CIA402_FAULT_REACTION_ACTIVE && s != CIA402_FAULT) { /* 13 */
        if (torque_state(s))
            axis_stop(ax); /* the bus watchdog's stop; torque off once it stands */
        d->error_code = CIA402_EMCY_HEARTBEAT;
        d->state = CIA402_FAULT_REACTION_ACTIVE;
    } else if (option == CIA402_ABORT_DISABLE_VOLTAGE && torque_state(s)) {
        enter(d, ax, ct, CIA402_SWITCH_ON_DISABLED);
    } else if (option == CIA402_ABORT_QUICK_STOP && s == CIA402_OPERATION_ENABLED) {
        enter(d, ax, ct, CIA402_QUICK_STOP_ACTIVE);
    }
}

void cia402_tick(cia402_t *d, axis_t *ax, const ct_t *ct)
{
    if (d->state == CIA402_NOT_READY_TO_SWITCH_ON) { /* 1: initialisation done */
        d->state = CIA402_SWITCH_ON_DISABLED;
    } else if (d->state == CIA402_FAULT_REACTION_ACTIVE && stands(ax)) { /* 14 */
        end_stop(d, ax, ct);
        axis_set_torque(ax, false);
        d->state = CIA402_FAULT;
    }
    if (d->state == CIA402_FAULT || d->state == CIA402_FAULT_REACTION_ACTIVE)
        return;
    if (fault_condition(ax)) { /* 13 */
        end_stop(d, ax, ct);
        axis_set_torque(ax, false);
        d->error_code = emcy_code_of(ax);
        cia402_emcy(d, d->error_code);
        d->state = CIA402_FAULT_REACTION_ACTIVE;
        return;
    }
    /* the Dynamixel face switched torque */
    if (torque_state(d->state) && !ax->torque_on) {
        end_stop(d, ax, ct);
        d->state = CIA402_SWITCH_ON_DISABLED;
    } else if (!torque_state(d->state) && ax->torque_on) {
        d->set_point = ax->goal_position;
        d->state = CIA402_OPERATION_ENABLED;
    }
}

static bool target_reached(const cia402_t *d, const axis_t *ax)
{
    if (d->op_mode == CIA402_MODE_PROFILE_VELOCITY && ax->mode == AXIS_MODE_VELOCITY)
        return vel_ramp_done(&ax->vel_ramp);
    if (ax->mode == AXIS_MODE_CURRENT)
        return false; /* (CST has no target to reach: bit 10 is not used) */
    int32_t err = qdec_delta(ax->goal_position, ax->present_position);
    return profile_done(&ax->profile) && err <= AXIS_IN_POSITION_COUNTS &&
           err >= -AXIS_IN_POSITION_COUNTS;
}

uint16_t cia402_statusword(const cia402_t *d, const axis_t *ax)
{
    uint16_t sw = (uint16_t)(state_bits[d->state] | CIA402_SW_REMOTE);
    if (d->state == CIA402_SWITCHED_ON || torque_state(d->state))
        sw |= CIA402_SW_VOLTAGE_ENABLED;
    if (ax->hw_error & (uint8_t)~ax->cfg.shutdown_mask)
        sw |= CIA402_SW_WARNING;
    if (!torque_state(d->state))
        return sw;
    if (target_reached(d, ax))
        sw |= CIA402_SW_TARGET_REACHED;
    if (d->limit_active)
        sw |= CIA402_SW_INTERNAL_LIMIT;
    if (d->state != CIA402_OPERATION_ENABLED)
        return sw;
    switch (cia402_mode_display(d, ax)) {
    case CIA402_MODE_PROFILE_POSITION:
        if (d->set_point_ack)
            sw |= CIA402_SW_OP_MODE_12;
        break;
    case CIA402_MODE_PROFILE_VELOCITY: {
        int32_t v = axis_present_velocity_cps(ax);
        uint32_t speed = (uint32_t)(v < 0 ? -v : v);
        if (speed <= ax->cfg.moving_threshold_cps)
            sw |= CIA402_SW_OP_MODE_12;
        break;
    }
    case CIA402_MODE_CYCLIC_SYNC_POSITION:
    case CIA402_MODE_CYCLIC_SYNC_TORQUE:
        sw |= CIA402_SW_OP_MODE_12;
        break;
    default:
        break;
    }
    return sw;
}

int8_t cia402_mode_display(const cia402_t *d, const axis_t *ax)
{
    /* the mode chosen while the axis runs its loop (the Dynamixel face may have switched it) */
    int8_t shown = mode_shown(ax->mode);
    axis_mode_t am;
    if (shown != CIA402_MODE_NONE && runs_in(d->op_mode, &am) && mode_shown(am) == shown)
        return d->op_mode;
    return shown;
}

uint8_t cia402_error_register(const axis_t *ax)
{
    uint8_t e = ax->hw_error;
    uint8_t r = 0u;
    if (e)
        r |= CO_ERR_REG_GENERIC;
    if (e & (AXIS_HW_ERR_OVERLOAD | AXIS_HW_ERR_ELECTRICAL_SHOCK))
        r |= CO_ERR_REG_CURRENT;
    if (e & AXIS_HW_ERR_INPUT_VOLTAGE)
        r |= CO_ERR_REG_VOLTAGE;
    if (e & AXIS_HW_ERR_OVERHEATING)
        r |= CO_ERR_REG_TEMPERATURE;
    if (e & (AXIS_HW_ERR_ENCODER | AXIS_HW_ERR_CONTROL_LOST))
        r |= CO_ERR_REG_MANUFACTURER;
    return r;
}

#endif /* FW_NO_CAN */
