/* xseries.c -- a compatibility profile's X-series control table; xseries.h. */
#include "xseries.h"

#ifndef FW_NO_PROFILES

#include "hal.h"

/* One model of compat.def, as the table needs it. */
typedef struct {
    uint16_t number, current_uA, current_limit, velocity_limit, velocity_max;
    uint8_t firmware, voltage_max, voltage_min, voltage_lo, voltage_hi, shutdown, baud_max;
    uint8_t pwm_slope, indirect_n, indirect_blocks;
} xs_model_t;

static const xs_model_t xs_models[COMPAT_COUNT - 1] = {
#define COMPAT_MODEL(key, name, number, firmware, current_uA, current_limit, velocity_limit,     \
                     velocity_max, voltage_max, voltage_min, voltage_lo, voltage_hi, shutdown,  \
                     baud_max, pwm_slope, indirect_n, indirect_blocks)                          \
    {(number),       (current_uA), (current_limit), (velocity_limit), (velocity_max),            \
     (firmware),     (voltage_max), (voltage_min),  (voltage_lo),     (voltage_hi),              \
     (shutdown),     (baud_max),    (pwm_slope),    (indirect_n),     (indirect_blocks)},
#include "compat.def"
};

/* profile >= 1: the tables only ever hold COMPAT_NATIVE or a decoded configuration's profile */
static const xs_model_t *model(uint8_t profile)
{
    return &xs_models[profile - 1u];
}

#define XS_POSITION_LIMIT_MAX 4095
#define XS_GOAL_POSITION_MAX 1048575    /* extended position mode: +-256 turns */
#define XS_HOMING_OFFSET_MAX 1044479    /* +-255 turns */
#define XS_PROFILE_MAX 32767
#define XS_MOVING_THRESHOLD_MAX 1023
#define XS_GAIN_MAX 16383
#define XS_LOAD_MAX 1000 /* Present Load, 0.1 % */
#define XS_RETURN_DELAY_DEFAULT 250u /* x 2 us */
#define XS_BAUD_DEFAULT 1u           /* 57 600 bit/s */
#define XS_SECONDARY_ID_DEFAULT 255u
#define XS_PROTOCOL_2 2u

/* ---- Indirect Address / Data ----------------------------------------------------------------
 * Block 0: Indirect Address 1..n at 168, Indirect Data 1..n at 224; block 1 (X430): n+1..2n at
 * 578 and 634. */
static const uint16_t xs_address_base[2] = {XS_ADDR_INDIRECT_ADDRESS_1, XS_ADDR_INDIRECT_ADDRESS_29};
static const uint16_t xs_data_base[2] = {XS_ADDR_INDIRECT_DATA_1, XS_ADDR_INDIRECT_DATA_29};

/* The entry whose Indirect Address item holds byte addr (and which byte of it). */
static bool address_entry(const xs_model_t *m, uint16_t addr, uint8_t *entry, uint8_t *byte)
{
    for (uint8_t b = 0; b < m->indirect_blocks; b++) {
        uint16_t off = (uint16_t)(addr - xs_address_base[b]); /* wraps below the base */
        if (off < 2u * m->indirect_n) {
            *entry = (uint8_t)(b * m->indirect_n + off / 2u);
            *byte = (uint8_t)(off & 1u);
            return true;
        }
    }
    return false;
}

/* The entry whose Indirect Data is byte addr. */
static bool data_entry(const xs_model_t *m, uint16_t addr, uint8_t *entry)
{
    for (uint8_t b = 0; b < m->indirect_blocks; b++) {
        uint16_t off = (uint16_t)(addr - xs_data_base[b]);
        if (off < m->indirect_n) {
            *entry = (uint8_t)(b * m->indirect_n + off);
            return true;
        }
    }
    return false;
}

/* Indirect Data's address of entry i: Indirect Address i's factory value. */
static uint16_t data_address(const xs_model_t *m, uint8_t i)
{
    uint8_t b = (uint8_t)(i / m->indirect_n);
    return (uint16_t)(xs_data_base[b] + i % m->indirect_n);
}

uint16_t xs_table_end(uint8_t profile)
{
    const xs_model_t *m = model(profile);
    return (uint16_t)(xs_data_base[m->indirect_blocks - 1u] + m->indirect_n);
}

static bool range_touches_blocks(uint16_t addr, uint16_t len, const uint16_t base[2],
                                 uint16_t block_len, uint8_t blocks)
{
    for (uint8_t b = 0; b < blocks; b++) {
        if ((uint32_t)addr < (uint32_t)base[b] + block_len &&
            (uint32_t)base[b] < (uint32_t)addr + len)
            return true;
    }
    return false;
}

bool xs_touches_indirect_data(const ct_t *t, uint16_t addr, uint16_t len)
{
    const xs_model_t *m = model(t->profile);
    return range_touches_blocks(addr, len, xs_data_base, m->indirect_n, m->indirect_blocks);
}

bool xs_touches_indirect_address(const ct_t *t, uint16_t addr, uint16_t len)
{
    const xs_model_t *m = model(t->profile);
    return range_touches_blocks(addr, len, xs_address_base, (uint16_t)(2u * m->indirect_n),
                                m->indirect_blocks);
}

bool xs_indirect_target(const ct_t *t, uint16_t addr, uint16_t *target)
{
    uint8_t i;
    if (!data_entry(model(t->profile), addr, &i))
        return false;
    *target = t->compat.indirect[i];
    return true;
}

static uint8_t address_byte(const ct_t *t, uint16_t addr, bool *found)
{
    uint8_t i, byte;
    *found = address_entry(model(t->profile), addr, &i, &byte);
    return *found ? (uint8_t)(t->compat.indirect[i] >> (8u * byte)) : 0u;
}

uint8_t xs_read_byte(const ct_t *t, uint16_t addr)
{
    bool found;
    uint8_t v = address_byte(t, addr, &found);
    uint16_t target;
    if (found || !xs_indirect_target(t, addr, &target))
        return v;
    if (target < CT_SIZE)
        return t->image[target];
    return address_byte(t, target, &found); /* an Indirect Address; Indirect Data reads 0 */
}

void xs_store_byte(ct_t *t, uint16_t addr, uint8_t b)
{
    uint8_t i, byte;
    if (!address_entry(model(t->profile), addr, &i, &byte))
        return;
    uint16_t *v = &t->compat.indirect[i];
    *v = byte ? (uint16_t)((*v & 0x00FFu) | ((uint16_t)b << 8)) : (uint16_t)((*v & 0xFF00u) | b);
}

/* ---- items ---------------------------------------------------------------------------------- */

static bool item(ct_item_t *it, uint16_t addr, uint8_t size, bool is_signed, bool eeprom,
                 bool writable, int32_t def, int32_t min, int32_t max)
{
    it->addr = addr;
    it->size = size;
    it->is_signed = is_signed;
    it->eeprom = eeprom;
    it->writable = writable;
    it->def = def;
    it->min = min;
    it->max = max;
    return true;
}

#define U false
#define S true
#define EE true
#define RAM false
#define R false
#define RW true

/* The X series' items hilbridge's own table has not. */
static bool x_only_item(const xs_model_t *m, uint16_t addr, ct_item_t *it)
{
    switch (addr) {
    case XS_ADDR_MODEL_INFORMATION:
        return item(it, addr, 4, U, EE, R, 0, 0, 2147483647);
    case XS_ADDR_DRIVE_MODE:
        return item(it, addr, 1, U, EE, RW, 0, 0, XS_DRIVE_BITS);
    case XS_ADDR_SECONDARY_ID:
        return item(it, addr, 1, U, EE, RW, XS_SECONDARY_ID_DEFAULT, 0, 255);
    case XS_ADDR_PROTOCOL_TYPE: /* Protocol 1.0 is not served */
        return item(it, addr, 1, U, EE, RW, XS_PROTOCOL_2, XS_PROTOCOL_2, XS_PROTOCOL_2);
    case XS_ADDR_HOMING_OFFSET:
        return item(it, addr, 4, S, EE, RW, 0, -XS_HOMING_OFFSET_MAX, XS_HOMING_OFFSET_MAX);
    case XS_ADDR_MAX_VOLTAGE_LIMIT:
        return item(it, addr, 2, U, EE, RW, m->voltage_max, m->voltage_lo, m->voltage_hi);
    case XS_ADDR_MIN_VOLTAGE_LIMIT:
        return item(it, addr, 2, U, EE, RW, m->voltage_min, m->voltage_lo, m->voltage_hi);
    case XS_ADDR_PWM_SLOPE:
        return m->pwm_slope != 0u && item(it, addr, 1, U, EE, RW, m->pwm_slope, 1, 255);
    case XS_ADDR_FEEDFORWARD_2ND_GAIN:
    case XS_ADDR_FEEDFORWARD_1ST_GAIN:
        return item(it, addr, 2, U, RAM, RW, 0, 0, XS_GAIN_MAX);
    default:
        return false;
    }
}

/* hilbridge's item it, as the model has it; false if the model has none there. */
static bool adjust_native_item(const xs_model_t *m, ct_item_t *it)
{
    bool current = m->current_uA != 0u;
    switch (it->addr) {
    case CT_ADDR_MODEL_NUMBER:
        it->def = m->number;
        break;
    case CT_ADDR_FIRMWARE_VERSION:
        it->def = m->firmware;
        break;
    case CT_ADDR_BAUD_RATE:
        it->def = XS_BAUD_DEFAULT;
        it->max = m->baud_max;
        break;
    case CT_ADDR_RETURN_DELAY_TIME:
        it->def = XS_RETURN_DELAY_DEFAULT;
        break;
    case CT_ADDR_MOVING_THRESHOLD:
        it->def = 10;
        it->max = XS_MOVING_THRESHOLD_MAX;
        break;
    case CT_ADDR_CURRENT_LIMIT:
        it->def = it->max = m->current_limit;
        return current;
    case CT_ADDR_VELOCITY_LIMIT:
        it->def = m->velocity_limit;
        it->max = m->velocity_max;
        break;
    case CT_ADDR_MAX_POSITION_LIMIT:
    case CT_ADDR_MIN_POSITION_LIMIT:
        it->def = it->addr == CT_ADDR_MAX_POSITION_LIMIT ? XS_POSITION_LIMIT_MAX : 0;
        it->min = 0;
        it->max = XS_POSITION_LIMIT_MAX;
        break;
    case CT_ADDR_SHUTDOWN:
        it->def = m->shutdown;
        break;
    case CT_ADDR_CURRENT_I_GAIN: /* hilbridge's current loop: only a model with current modes */
    case CT_ADDR_CURRENT_P_GAIN:
    case CT_ADDR_BACK_EMF_GAIN:
        return current;
    case CT_ADDR_GOAL_CURRENT:
        it->min = -(int32_t)m->current_limit;
        it->max = m->current_limit;
        return current;
    case CT_ADDR_GOAL_VELOCITY:
        it->min = -(int32_t)m->velocity_max;
        it->max = m->velocity_max;
        break;
    case CT_ADDR_PROFILE_ACCELERATION:
    case CT_ADDR_PROFILE_VELOCITY:
        it->max = XS_PROFILE_MAX;
        break;
    case CT_ADDR_GOAL_POSITION:
        it->min = -XS_GOAL_POSITION_MAX;
        it->max = XS_GOAL_POSITION_MAX;
        break;
    case CT_ADDR_PRESENT_CURRENT: /* XL430: Present Load */
        if (!current) {
            it->min = -XS_LOAD_MAX;
            it->max = XS_LOAD_MAX;
        }
        break;
    default:
        break;
    }
    return true;
}

bool xs_item_at(uint8_t profile, uint16_t addr, ct_item_t *it)
{
    const xs_model_t *m = model(profile);
    uint8_t i, byte;
    if (address_entry(m, addr, &i, &byte)) {
        if (byte != 0u)
            return false;
        return item(it, addr, 2, U, RAM, RW, data_address(m, i), CT_EEPROM_SIZE,
                    xs_table_end(profile) - 1);
    }
    if (x_only_item(m, addr, it))
        return true;
    return ct_item_at(addr, it) && adjust_native_item(m, it);
}

#undef U
#undef S
#undef EE
#undef RAM
#undef R
#undef RW

ct_err_t xs_check_value(uint8_t profile, uint16_t addr, int32_t v)
{
    switch (addr) {
    case CT_ADDR_OPERATING_MODE: /* a model without current items has no current modes */
        return model(profile)->current_uA == 0u && axis_current_mode((axis_mode_t)v)
                   ? CT_ERR_DATA_RANGE
                   : CT_OK;
    case XS_ADDR_DRIVE_MODE:
        return ((uint32_t)v & ~(uint32_t)XS_DRIVE_BITS) != 0u ? CT_ERR_DATA_RANGE : CT_OK;
    default:
        return CT_OK;
    }
}

void xs_select(ct_t *t, const compat_config_t *config)
{
    t->profile = config->profile;
    compat_axis_scales(&t->compat, config->profile, config->counts_per_rev);
    t->compat.turn_offset = 0;
    t->compat.time_vel_cps = t->compat.time_acc_cps2 = 0;
    for (uint16_t a = 0; a < CT_SIZE; a++) {
        ct_item_t it;
        if (xs_item_at(t->profile, a, &it))
            ct_put(t, a, it.size, (uint32_t)it.def);
        else if (ct_item_at(a, &it)) /* hilbridge's, not the model's: no item, reads 0 */
            ct_put(t, a, it.size, 0);
    }
    const xs_model_t *m = model(t->profile);
    for (uint8_t i = 0; i < COMPAT_INDIRECT_MAX; i++)
        t->compat.indirect[i] = i < m->indirect_n * m->indirect_blocks ? data_address(m, i) : 0u;
    /* hilbridge's factory Min/Max Voltage Limit: the span its bridges take */
    ct_item_t lo, hi;
    bool span = ct_item_at(CT_ADDR_MIN_VOLTAGE_LIMIT, &lo) &&
                ct_item_at(CT_ADDR_MAX_VOLTAGE_LIMIT, &hi) && hi.def > lo.def;
    t->compat.board_supply_min_dV = span ? (uint16_t)lo.def : 0u;
    t->compat.model_supply_min_dV = span ? m->voltage_min : 0u;
    t->compat.supply = compat_scale_of(
        span ? (float)(m->voltage_max - m->voltage_min) / (float)(hi.def - lo.def) : 1.0f);
}

uint16_t xs_supply_dV(const ct_t *t, uint16_t board_dV)
{
    const compat_axis_t *c = &t->compat;
    int32_t v = c->model_supply_min_dV +
                compat_scale(c->supply, (int32_t)board_dV - (int32_t)c->board_supply_min_dV);
    return (uint16_t)(v < 0 ? 0 : v > 0xFFFF ? 0xFFFF : v);
}

/* ---- units ---------------------------------------------------------------------------------- */

static bool reversed(const ct_t *t)
{
    return (t->image[XS_ADDR_DRIVE_MODE] & XS_DRIVE_REVERSE) != 0u;
}

static int32_t with_sign(const ct_t *t, int32_t v)
{
    return reversed(t) ? -v : v;
}

static int32_t sat_i32(int64_t v)
{
    return v > 2147483647 ? 2147483647 : v < -2147483647 ? -2147483647 : (int32_t)v;
}

static int32_t homing_offset(const ct_t *t)
{
    return ct_get_s(t, XS_ADDR_HOMING_OFFSET, 4);
}

/* P = s * round(c * 4096 / R) + Homing Offset + T */
static int32_t position_out(const ct_t *t, int32_t counts)
{
    int32_t p = with_sign(t, compat_scale(t->compat.pos_out, counts));
    return sat_i32((int64_t)p + homing_offset(t) + t->compat.turn_offset);
}

/* c = round(s * (P - Homing Offset - T) * R / 4096) */
static int32_t position_in(const ct_t *t, int32_t units)
{
    int32_t u = sat_i32((int64_t)units - homing_offset(t) - t->compat.turn_offset);
    return compat_scale(t->compat.pos_in, with_sign(t, u));
}

static bool has_current(const ct_t *t)
{
    return model(t->profile)->current_uA != 0u;
}

static int32_t get_s(const ct_t *t, uint16_t addr, uint8_t size)
{
    return ct_get_s(t, addr, size);
}

static void put_s(ct_t *t, uint16_t addr, uint8_t size, int32_t v)
{
    ct_put(t, addr, size, (uint32_t)v);
}

#define GET(NAME) get_s(t, CT_ADDR_##NAME, CT_LEN_##NAME)
#define PUT(NAME, v) put_s(t, CT_ADDR_##NAME, CT_LEN_##NAME, (v))

void xs_present(ct_t *t)
{
    const compat_axis_t *c = &t->compat;
    PUT(PRESENT_POSITION, position_out(t, GET(PRESENT_POSITION)));
    PUT(POSITION_TRAJECTORY, position_out(t, GET(POSITION_TRAJECTORY)));
    PUT(PRESENT_VELOCITY, with_sign(t, compat_scale(c->vel_out, GET(PRESENT_VELOCITY))));
    PUT(VELOCITY_TRAJECTORY, with_sign(t, compat_scale(c->vel_out, GET(VELOCITY_TRAJECTORY))));
    PUT(PRESENT_INPUT_VOLTAGE, xs_supply_dV(t, (uint16_t)GET(PRESENT_INPUT_VOLTAGE)));
    int32_t pwm = with_sign(t, GET(PRESENT_PWM));
    PUT(PRESENT_PWM, pwm);
    if (has_current(t)) {
        PUT(PRESENT_CURRENT, with_sign(t, compat_scale(c->cur_out, GET(PRESENT_CURRENT))));
    } else { /* Present Load, 0.1 %: round(pwm * 1000 / 885) */
        int32_t mag = ((pwm < 0 ? -pwm : pwm) * XS_LOAD_MAX + HAL_PWM_MAX / 2) / HAL_PWM_MAX;
        PUT(PRESENT_CURRENT, pwm < 0 ? -mag : mag);
    }
}

void xs_goals(ct_t *t)
{
    const compat_axis_t *c = &t->compat;
    PUT(GOAL_POSITION, position_out(t, GET(GOAL_POSITION)));
    PUT(GOAL_VELOCITY, with_sign(t, compat_scale(c->vel_out, GET(GOAL_VELOCITY))));
    PUT(GOAL_PWM, with_sign(t, GET(GOAL_PWM)));
    PUT(GOAL_CURRENT, has_current(t) ? with_sign(t, compat_scale(c->cur_out, GET(GOAL_CURRENT)))
                                     : 0);
}

int32_t xs_goal_in(const ct_t *t, uint16_t addr)
{
    const compat_axis_t *c = &t->compat;
    switch (addr) {
    case CT_ADDR_GOAL_POSITION:
        return position_in(t, GET(GOAL_POSITION));
    case CT_ADDR_GOAL_VELOCITY:
        return with_sign(t, compat_scale_nonzero(c->vel_in, GET(GOAL_VELOCITY)));
    case CT_ADDR_GOAL_PWM:
        return with_sign(t, GET(GOAL_PWM));
    case CT_ADDR_GOAL_CURRENT:
        return has_current(t) ? with_sign(t, compat_scale(c->cur_in, GET(GOAL_CURRENT))) : 0;
    default:
        return 0;
    }
}

static bool time_based(const ct_t *t)
{
    return (t->image[XS_ADDR_DRIVE_MODE] & XS_DRIVE_TIME_BASED) != 0u;
}

void xs_axis_config(const ct_t *t, axis_config_t *cfg)
{
    const compat_axis_t *c = &t->compat;
    cfg->vel_limit_cps = compat_scale_nonzero(c->vel_in, GET(VELOCITY_LIMIT));
    cfg->moving_threshold_cps = (uint32_t)compat_scale(c->vel_in, GET(MOVING_THRESHOLD));
    if (time_based(t)) {
        cfg->profile_vel_cps = c->time_vel_cps;
        cfg->profile_acc_cps2 = c->time_acc_cps2;
    } else {
        cfg->profile_vel_cps = (uint32_t)compat_scale_nonzero(c->vel_in, GET(PROFILE_VELOCITY));
        cfg->profile_acc_cps2 =
            (uint32_t)compat_scale_nonzero(c->acc_in, GET(PROFILE_ACCELERATION));
    }
    int32_t lo = position_in(t, GET(MIN_POSITION_LIMIT));
    int32_t hi = position_in(t, GET(MAX_POSITION_LIMIT));
    cfg->pos_min_counts = reversed(t) ? hi : lo;
    cfg->pos_max_counts = reversed(t) ? lo : hi;
#ifndef FW_NO_CURRENT_SENSE
    if (has_current(t)) {
        int32_t mA = compat_scale(c->cur_in, GET(CURRENT_LIMIT));
        cfg->current_limit_mA = (int16_t)(mA > 32767 ? 32767 : mA);
    }
#endif
}

/* x per ms as per s: x * 1000 / ms, saturated (no 64-bit division). */
static uint32_t per_s(uint32_t x, uint32_t ms)
{
    uint32_t q = x / ms, r = x % ms;
    if (q > 4294967u)
        return 0xFFFFFFFFu;
    return q * 1000u + r * 1000u / ms;
}

void xs_time_profile(ct_t *t, axis_t *ax, int32_t goal)
{
    if (!time_based(t))
        return;
    uint32_t t3 = (uint32_t)GET(PROFILE_VELOCITY), t1 = (uint32_t)GET(PROFILE_ACCELERATION);
    if (t1 > t3 / 2u)
        t1 = t3 / 2u; /* the acceleration time is at most half the move's */
    uint32_t v = 0, a = 0;
    if (axis_position_mode(ax->mode)) {
        int32_t from = axis_trajectory_position(ax);
        uint32_t d = goal >= from ? (uint32_t)goal - (uint32_t)from : (uint32_t)from - (uint32_t)goal;
        if (t3 != 0u && d != 0u) {
            v = per_s(d, t3 - t1); /* v = d / (t3 - t1), a = v / t1 */
            v = v == 0u ? 1u : v;
            a = t1 != 0u ? per_s(v, t1) : 0u;
        }
    } else if (t1 != 0u) { /* velocity mode: Goal Velocity from rest in t1 */
        a = per_s(goal < 0 ? 0u - (uint32_t)goal : (uint32_t)goal, t1);
        a = a == 0u ? 1u : a;
    }
    t->compat.time_vel_cps = v;
    t->compat.time_acc_cps2 = a;
    ax->cfg.profile_vel_cps = v;
    ax->cfg.profile_acc_cps2 = a;
}

bool xs_torque_by_goal(const ct_t *t)
{
    return (t->image[XS_ADDR_DRIVE_MODE] & XS_DRIVE_TORQUE_ON_BY_GOAL) != 0u &&
           t->image[CT_ADDR_TORQUE_ENABLE] == 0u;
}

void xs_clear_turns(ct_t *t, int32_t count)
{
    int32_t u = with_sign(t, compat_scale(t->compat.pos_out, count));
    int32_t turns = u / COMPAT_UNITS_PER_REV;
    if (u % COMPAT_UNITS_PER_REV < 0)
        turns--; /* floor */
    t->compat.turn_offset = -turns * COMPAT_UNITS_PER_REV;
}

#undef GET
#undef PUT

#endif
