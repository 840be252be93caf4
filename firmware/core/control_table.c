/* control_table.c -- the control table image, its write rules and its EEPROM copy.
 *
 * Item descriptors are expanded from control_table.def into code (a switch and straight-line
 * statements) rather than a const array: on the ATmega2560 const data is copied to RAM, and 41
 * descriptors of 15 bytes would cost ~600 B of its 8 KB.
 */
#include "control_table.h"

#include <string.h>

#include "crc16.h"
#include "hal.h"

#define CT_IS_SIGNED_U false
#define CT_IS_SIGNED_S true
#define CT_IS_EEPROM_EEPROM true
#define CT_IS_EEPROM_RAM false
#define CT_IS_WRITABLE_R false
#define CT_IS_WRITABLE_RW true

bool ct_item_at(uint16_t addr, ct_item_t *item)
{
    switch (addr) {
#define CT_ITEM(name, a, sz, sg, ar, ac, d, mn, mx)                                              \
    case (a):                                                                                   \
        item->addr = (a);                                                                       \
        item->size = (sz);                                                                      \
        item->is_signed = CT_IS_SIGNED_##sg;                                                    \
        item->eeprom = CT_IS_EEPROM_##ar;                                                       \
        item->writable = CT_IS_WRITABLE_##ac;                                                   \
        item->def = (int32_t)(d);                                                               \
        item->min = (int32_t)(mn);                                                              \
        item->max = (int32_t)(mx);                                                              \
        return true;
#include "control_table.def"
#undef CT_ITEM
    default:
        return false;
    }
}

/* The item that holds byte addr (items are at most 4 bytes wide). */
static bool item_covering(uint16_t addr, ct_item_t *item)
{
    for (uint16_t back = 0; back < 4u && back <= addr; back++) {
        if (ct_item_at((uint16_t)(addr - back), item))
            return item->addr + item->size > addr;
    }
    return false;
}

uint32_t ct_get(const ct_t *t, uint16_t addr, uint8_t size)
{
    uint32_t v = 0;
    for (uint8_t i = size; i > 0; i--)
        v = (v << 8) | t->image[addr + i - 1u];
    return v;
}

/* Two's complement of the low size bytes: v - 2^(8*size) when the top bit is set. */
static int32_t sign_extend(uint32_t v, uint8_t size)
{
    if (size >= 4u)
        return (int32_t)v;
    uint32_t sign = 1ul << (8u * size - 1u);
    return (int32_t)(v ^ sign) - (int32_t)sign;
}

int32_t ct_get_s(const ct_t *t, uint16_t addr, uint8_t size)
{
    return sign_extend(ct_get(t, addr, size), size);
}

void ct_put(ct_t *t, uint16_t addr, uint8_t size, uint32_t value)
{
    for (uint8_t i = 0; i < size; i++) {
        t->image[addr + i] = (uint8_t)value;
        value >>= 8;
    }
}

/* The table as a write would leave it: data laid over image at [addr, addr + len).  The rules are
 * judged on this view instead of a copy of the image (147 bytes of stack and two memcpy per
 * check, which the ATmega328P has neither the RAM nor the time for). */
typedef struct {
    const uint8_t *image;
    const uint8_t *data;
    uint16_t addr, len;
} ct_view_t;

static uint8_t view_byte(const ct_view_t *v, uint16_t a)
{
    uint16_t off = (uint16_t)(a - v->addr); /* wraps to >= len below addr */
    return off < v->len ? v->data[off] : v->image[a];
}

static int32_t item_value(const ct_view_t *v, const ct_item_t *it)
{
    uint32_t x = 0;
    for (uint8_t i = it->size; i > 0; i--)
        x = (x << 8) | view_byte(v, (uint16_t)(it->addr + i - 1u));
    return it->is_signed ? sign_extend(x, it->size) : (int32_t)x;
}

/* Unsigned items wider than 2^31-1 do not occur (the .def keeps every MAX within int32). */
static bool in_range(const ct_item_t *it, int32_t v)
{
    return v >= it->min && v <= it->max;
}

void ct_factory_defaults(ct_t *t, uint8_t k)
{
    memset(t, 0, sizeof *t);
#define CT_ITEM(name, a, sz, sg, ar, ac, d, mn, mx) ct_put(t, (a), (sz), (uint32_t)(int32_t)(d));
#include "control_table.def"
#undef CT_ITEM
    t->image[CT_ADDR_ID] = (uint8_t)(CT_DEFAULT_ID + k);
}

void ct_factory_reset(ct_t *t, uint8_t k, uint8_t option)
{
    uint8_t id = t->image[CT_ADDR_ID];
    uint8_t baud = t->image[CT_ADDR_BAUD_RATE];
    ct_factory_defaults(t, k);
    if (option == CT_RESET_KEEP_ID || option == CT_RESET_KEEP_ID_BAUD)
        t->image[CT_ADDR_ID] = id;
    if (option == CT_RESET_KEEP_ID_BAUD)
        t->image[CT_ADDR_BAUD_RATE] = baud;
}

void ct_ram_defaults(ct_t *t)
{
#define CT_ITEM(name, a, sz, sg, ar, ac, d, mn, mx)                                              \
    if (!CT_IS_EEPROM_##ar)                                                                     \
        ct_put(t, (a), (sz), (uint32_t)(int32_t)(d));
#include "control_table.def"
#undef CT_ITEM
    t->reg_len = 0;
}

ct_err_t ct_read_check(uint16_t addr, uint16_t len)
{
    if (len == 0)
        return CT_ERR_DATA_LENGTH;
    if ((uint32_t)addr + len > CT_SIZE)
        return CT_ERR_ACCESS;
    return CT_OK;
}

bool ct_range_touches(uint16_t addr, uint16_t len, uint16_t item_addr, uint8_t item_size)
{
    return (uint32_t)addr < (uint32_t)item_addr + item_size &&
           (uint32_t)item_addr < (uint32_t)addr + len;
}

/* Shape rules: every byte belongs to a whole, writable item; EEPROM locked under torque. */
static ct_err_t check_shape(const ct_t *t, uint16_t addr, uint16_t len)
{
    if (len == 0)
        return CT_ERR_DATA_LENGTH;
    if ((uint32_t)addr + len > CT_SIZE)
        return CT_ERR_ACCESS;
    uint16_t end = (uint16_t)(addr + len);
    for (uint16_t a = addr; a < end;) {
        ct_item_t it;
        if (!item_covering(a, &it))
            return CT_ERR_ACCESS;
        if (it.addr < a || it.addr + it.size > end)
            return CT_ERR_DATA_LENGTH;
        if (!it.writable)
            return CT_ERR_ACCESS;
        if (it.eeprom && t->image[CT_ADDR_TORQUE_ENABLE] != 0)
            return CT_ERR_ACCESS;
        a = (uint16_t)(a + it.size);
    }
    return CT_OK;
}

static bool is_goal(uint16_t addr)
{
    return addr == CT_ADDR_GOAL_PWM || addr == CT_ADDR_GOAL_CURRENT ||
           addr == CT_ADDR_GOAL_VELOCITY || addr == CT_ADDR_GOAL_POSITION;
}

static int32_t abs32(int32_t v)
{
    return v < 0 ? -v : v; /* items are within +-(2^31-1), so -v cannot overflow */
}

/* The value of the (limit) item at addr in the view. */
static int32_t limit_value(const ct_view_t *v, uint16_t addr)
{
    ct_item_t lim;
    ct_item_at(addr, &lim);
    return item_value(v, &lim);
}

/* The limit item that bounds |goal| for the goal at addr (0: none). */
static uint16_t magnitude_limit(uint16_t addr)
{
    switch (addr) {
    case CT_ADDR_GOAL_VELOCITY:
        return CT_ADDR_VELOCITY_LIMIT;
    case CT_ADDR_GOAL_PWM:
        return CT_ADDR_PWM_LIMIT;
    case CT_ADDR_GOAL_CURRENT:
        return CT_ADDR_CURRENT_LIMIT;
    default:
        return 0;
    }
}

/* Value rules of one item, judged on the table as it would be after the write. */
static ct_err_t check_value(const ct_view_t *cand, const ct_item_t *it, bool tripped)
{
    int32_t v = item_value(cand, it);
    if (!in_range(it, v))
        return CT_ERR_DATA_RANGE;
    if (tripped && is_goal(it->addr))
        return CT_ERR_DATA_RANGE;
    switch (it->addr) {
    case CT_ADDR_OPERATING_MODE: /* one of the Operating Modes this board runs (axis.h) */
        if (!axis_mode_available(v))
            return CT_ERR_DATA_RANGE;
        break;
    case CT_ADDR_BUS_WATCHDOG:
        /* -1 is the tripped state the firmware shows; the host writes 0..127, and once tripped
         * only 0 (which clears it) */
        if (v < 0 || (tripped && v != 0))
            return CT_ERR_DATA_RANGE;
        break;
    case CT_ADDR_GOAL_POSITION:
        if (view_byte(cand, CT_ADDR_OPERATING_MODE) == AXIS_MODE_POSITION &&
            (v < limit_value(cand, CT_ADDR_MIN_POSITION_LIMIT) ||
             v > limit_value(cand, CT_ADDR_MAX_POSITION_LIMIT)))
            return CT_ERR_DATA_LIMIT;
        break;
    default:
        break;
    }
    uint16_t lim = magnitude_limit(it->addr);
    if (lim != 0 && abs32(v) > limit_value(cand, lim))
        return CT_ERR_DATA_LIMIT;
    return CT_OK;
}

ct_err_t ct_check_write(const ct_t *t, uint16_t addr, const uint8_t *data, uint16_t len)
{
    ct_err_t err = check_shape(t, addr, len);
    if (err != CT_OK)
        return err;
    const ct_view_t cand = {.image = t->image, .data = data, .addr = addr, .len = len};
    bool tripped = t->image[CT_ADDR_BUS_WATCHDOG] == CT_BUS_WATCHDOG_TRIPPED;
    uint16_t end = (uint16_t)(addr + len);
    for (uint16_t a = addr; a < end;) {
        ct_item_t it;
        ct_item_at(a, &it); /* check_shape proved an item starts here */
        err = check_value(&cand, &it, tripped);
        if (err != CT_OK)
            return err;
        a = (uint16_t)(a + it.size);
    }
    return CT_OK;
}

void ct_store(ct_t *t, uint16_t addr, const uint8_t *data, uint16_t len)
{
    memcpy(t->image + addr, data, len);
}

ct_err_t ct_write(ct_t *t, uint16_t addr, const uint8_t *data, uint16_t len)
{
    ct_err_t err = ct_check_write(t, addr, data, len);
    if (err == CT_OK)
        ct_store(t, addr, data, len);
    return err;
}

void ct_axis_config(const ct_t *t, axis_config_t *cfg)
{
    /* Kp = P/128 PWM/count, Ki = I/16 PWM/(count*s), Kd = D/16384 PWM*s/count (position);
     * Kp = P/16384 PWM*s/count, Ki = I/1024 PWM/count (velocity) -- control_table.def */
    cfg->pos_kp = (float)ct_get(t, CT_ADDR_POSITION_P_GAIN, CT_LEN_POSITION_P_GAIN) / 128.0f;
    cfg->pos_ki = (float)ct_get(t, CT_ADDR_POSITION_I_GAIN, CT_LEN_POSITION_I_GAIN) / 16.0f;
    cfg->pos_kd = (float)ct_get(t, CT_ADDR_POSITION_D_GAIN, CT_LEN_POSITION_D_GAIN) / 16384.0f;
    cfg->vel_kp = (float)ct_get(t, CT_ADDR_VELOCITY_P_GAIN, CT_LEN_VELOCITY_P_GAIN) / 16384.0f;
    cfg->vel_ki = (float)ct_get(t, CT_ADDR_VELOCITY_I_GAIN, CT_LEN_VELOCITY_I_GAIN) / 1024.0f;
#ifndef FW_NO_CURRENT_SENSE
    /* Kp = P/8192 PWM/mA, Ki = I/8 PWM/(mA*s), Kff = B/2^20 PWM*s/count (current loop) */
    cfg->cur_kp = (float)ct_get(t, CT_ADDR_CURRENT_P_GAIN, CT_LEN_CURRENT_P_GAIN) / 8192.0f;
    cfg->cur_ki = (float)ct_get(t, CT_ADDR_CURRENT_I_GAIN, CT_LEN_CURRENT_I_GAIN) / 8.0f;
    cfg->bemf_kff = (float)ct_get(t, CT_ADDR_BACK_EMF_GAIN, CT_LEN_BACK_EMF_GAIN) / 1048576.0f;
    cfg->current_limit_mA = (int16_t)ct_get(t, CT_ADDR_CURRENT_LIMIT, CT_LEN_CURRENT_LIMIT);
#endif
    cfg->pwm_limit = (int16_t)ct_get(t, CT_ADDR_PWM_LIMIT, CT_LEN_PWM_LIMIT);
    cfg->vel_limit_cps = (int32_t)ct_get(t, CT_ADDR_VELOCITY_LIMIT, CT_LEN_VELOCITY_LIMIT);
    cfg->pos_max_counts = ct_get_s(t, CT_ADDR_MAX_POSITION_LIMIT, CT_LEN_MAX_POSITION_LIMIT);
    cfg->pos_min_counts = ct_get_s(t, CT_ADDR_MIN_POSITION_LIMIT, CT_LEN_MIN_POSITION_LIMIT);
    cfg->profile_vel_cps = ct_get(t, CT_ADDR_PROFILE_VELOCITY, CT_LEN_PROFILE_VELOCITY);
    cfg->profile_acc_cps2 = ct_get(t, CT_ADDR_PROFILE_ACCELERATION, CT_LEN_PROFILE_ACCELERATION);
    cfg->moving_threshold_cps = ct_get(t, CT_ADDR_MOVING_THRESHOLD, CT_LEN_MOVING_THRESHOLD);
    cfg->shutdown_mask = t->image[CT_ADDR_SHUTDOWN];
}

static const uint8_t ct_eeprom_magic[2] = {'H', 'B'};

static bool slot_fits(uint8_t k)
{
    return (uint32_t)(k + 1u) * CT_EEPROM_SLOT_SIZE <= HAL_EEPROM_SIZE;
}

bool ct_eeprom_save(const ct_t *t, uint8_t k)
{
    if (!slot_fits(k))
        return false;
    uint8_t head[3] = {ct_eeprom_magic[0], ct_eeprom_magic[1], CT_EEPROM_VERSION};
    uint16_t crc = crc16_update(0, head + 2, 1);
    crc = crc16_update(crc, t->image, CT_EEPROM_SIZE);
    uint8_t tail[2] = {(uint8_t)crc, (uint8_t)(crc >> 8)};
    uint16_t base = (uint16_t)(k * CT_EEPROM_SLOT_SIZE);
    hal_eeprom_write(base, head, sizeof head);
    hal_eeprom_write((uint16_t)(base + sizeof head), t->image, CT_EEPROM_SIZE);
    hal_eeprom_write((uint16_t)(base + sizeof head + CT_EEPROM_SIZE), tail, sizeof tail);
    return true;
}

/* The slot is checked where it lies, a few bytes at a time, instead of read whole into a buffer:
 * 69 bytes of stack on the deepest path the Uno has (FACTORY_RESET -> boot -> load).  Offsets in
 * the slot: magic 0..1, version 2, the EEPROM area 3..66, CRC 67..68. */
#define CT_SLOT_AREA 3u

static uint8_t slot_byte(uint16_t base, uint16_t off)
{
    uint8_t b;
    hal_eeprom_read((uint16_t)(base + off), &b, 1);
    return b;
}

/* CRC-16 over the slot's version byte and area, as ct_eeprom_save computed it. */
static uint16_t slot_crc(uint16_t base)
{
    uint16_t crc = 0;
    for (uint16_t off = 2; off < CT_SLOT_AREA + CT_EEPROM_SIZE; off++) {
        uint8_t b = slot_byte(base, off);
        crc = crc16_update(crc, &b, 1);
    }
    return crc;
}

/* A writable EEPROM item starts at addr: the slot's copy of it is taken on load. */
static bool stored_item_at(uint16_t addr, ct_item_t *it)
{
    return ct_item_at(addr, it) && it->eeprom && it->writable;
}

/* The value rules of the writable EEPROM item it as the slot stores it, laid over the table. */
static ct_err_t check_stored(const ct_t *t, uint16_t base, const ct_item_t *it)
{
    uint8_t raw[4];
    hal_eeprom_read((uint16_t)(base + CT_SLOT_AREA + it->addr), raw, it->size);
    const ct_view_t stored = {.image = t->image, .data = raw, .addr = it->addr, .len = it->size};
    return check_value(&stored, it, false);
}

bool ct_eeprom_load(ct_t *t, uint8_t k)
{
    if (!slot_fits(k))
        return false;
    uint16_t base = (uint16_t)(k * CT_EEPROM_SLOT_SIZE);
    if (slot_byte(base, 0) != ct_eeprom_magic[0] || slot_byte(base, 1) != ct_eeprom_magic[1] ||
        slot_byte(base, 2) != CT_EEPROM_VERSION)
        return false;
    uint16_t crc = slot_crc(base);
    if (slot_byte(base, CT_SLOT_AREA + CT_EEPROM_SIZE) != (uint8_t)crc ||
        slot_byte(base, CT_SLOT_AREA + CT_EEPROM_SIZE + 1u) != (uint8_t)(crc >> 8))
        return false;
    /* Writable items must pass their value rules (a slot written by another layout version could
     * pass the CRC); read-only ones (model number, firmware version) always come from this
     * firmware.  Nothing is taken unless every item passes. */
    ct_item_t it;
    for (uint16_t a = 0; a < CT_EEPROM_SIZE; a++) {
        if (stored_item_at(a, &it) && check_stored(t, base, &it) != CT_OK)
            return false;
    }
    for (uint16_t a = 0; a < CT_EEPROM_SIZE; a++) {
        if (stored_item_at(a, &it))
            hal_eeprom_read((uint16_t)(base + CT_SLOT_AREA + a), t->image + a, it.size);
    }
    return true;
}

uint32_t ct_baud_bps(uint8_t code)
{
    switch (code) {
    case 0: return 9600ul;
    case 1: return 57600ul;
    case 2: return 115200ul;
    case 3: return 1000000ul;
    case 4: return 2000000ul;
    case 5: return 3000000ul;
    case 6: return 4000000ul;
    case 7: return 4500000ul;
    default: return 0;
    }
}
