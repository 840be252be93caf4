/* canopen.c -- CiA 301 slave of one axis: object table, NMT, heartbeat, SDO server, PDOs, SYNC,
 * EMCY (see canopen.h; the objects are object_dictionary.def). */
/* A board without CAN (FW_NO_CAN, see fw.h) builds none of this. */
#ifndef FW_NO_CAN
#include "canopen.h"

#include <string.h>

#include "crc16.h"
#include "hal.h"

/* Object types: low 3 bits the size in bytes, CO_T_SIGNED for INTEGERn, CO_T_STR a string. */
#define CO_T_U8 0x01u
#define CO_T_U16 0x02u
#define CO_T_U32 0x04u
#define CO_T_I8 0x11u
#define CO_T_I16 0x12u
#define CO_T_I32 0x14u
#define CO_T_STR 0x20u
#define CO_T_SIGNED 0x10u
#define CO_T_SIZE(t) ((uint8_t)((t)&0x07u))

#define CO_ACC_RO 0x00u
#define CO_ACC_RW 0x80u

enum { CO_STORE_CONST, CO_STORE_VAR, CO_STORE_LIVE, CO_STORE_CT, CO_STORE_STR };

typedef struct {
    uint16_t index;
    uint8_t sub;
    uint8_t type;   /* CO_T_* */
    uint8_t attr;   /* CO_ACC_* | CO_PDO | CO_NODEID */
    uint8_t store;  /* CO_STORE_* */
    uint8_t slot;   /* VAR: var[] slot; CT: table address; STR: co_strings[] index */
    uint32_t def, min, max;
} co_object_t;

/* Row of each object in co_od[], named CO_OBJ_<NAME>. */
enum {
#define OD_ENTRY(index, sub, name, type, access, store, flags, def, min, max, pname) CO_OBJ_##name,
#define OD_CT(index, sub, name, type, flags, ct_name, pname) CO_OBJ_##name,
#define OD_STRING(index, name, pname, value) CO_OBJ_##name,
#define OD_RECORD(index, name, pname)
#define OD_ARRAY(index, name, pname)
#include "object_dictionary.def"
#undef OD_ENTRY
#undef OD_CT
#undef OD_STRING
    CO_N_OBJECTS
};

enum {
#define OD_ENTRY(index, sub, name, type, access, store, flags, def, min, max, pname)
#define OD_CT(index, sub, name, type, flags, ct_name, pname)
#define OD_STRING(index, name, pname, value) CO_STR_##name,
#include "object_dictionary.def"
#undef OD_ENTRY
#undef OD_CT
#undef OD_STRING
    CO_N_STRINGS
};

/* An OD_CT object has its table item's width. */
#define OD_ENTRY(index, sub, name, type, access, store, flags, def, min, max, pname)
#define OD_CT(index, sub, name, type, flags, ct_name, pname)                                      \
    typedef char co_ct_width_##name[(CT_LEN_##ct_name == CO_T_SIZE(CO_T_##type)) ? 1 : -1];
#define OD_STRING(index, name, pname, value)
#include "object_dictionary.def"
#undef OD_ENTRY
#undef OD_CT
#undef OD_STRING

#define CO_SLOT_VAR(name) CO_VAR_##name
#define CO_SLOT_CONST(name) 0u
#define CO_SLOT_LIVE(name) 0u

static const co_object_t co_od[CO_N_OBJECTS] = {
#define OD_ENTRY(index, sub, name, type, access, store, flags, def, min, max, pname)             \
    {(index), (sub), CO_T_##type, (uint8_t)(CO_ACC_##access | (flags)), CO_STORE_##store,       \
     (uint8_t)CO_SLOT_##store(name), (uint32_t)(def), (uint32_t)(min), (uint32_t)(max)},
#define OD_CT(index, sub, name, type, flags, ct_name, pname)                                      \
    {(index), (sub), CO_T_##type, (uint8_t)(flags), CO_STORE_CT, CT_ADDR_##ct_name, 0u, 0u, 0u},
#define OD_STRING(index, name, pname, value)                                                      \
    {(index), 0u, CO_T_STR, CO_ACC_RO, CO_STORE_STR, CO_STR_##name, 0u, 0u, 0u},
#include "object_dictionary.def"
#undef OD_ENTRY
#undef OD_CT
#undef OD_STRING
};

static const char *const co_strings[CO_N_STRINGS] = {
#define OD_ENTRY(index, sub, name, type, access, store, flags, def, min, max, pname)
#define OD_CT(index, sub, name, type, flags, ct_name, pname)
#define OD_STRING(index, name, pname, value) value,
#include "object_dictionary.def"
#undef OD_ENTRY
#undef OD_CT
#undef OD_STRING
#undef OD_RECORD
#undef OD_ARRAY
};

/* The PDOs' objects (CO_PDO_SLOTS, canopen.h). */
static const uint8_t rpdo_cob[CO_N_RPDO] = CO_PDO_SLOTS(RPDO, COB_ID);
static const uint8_t rpdo_type[CO_N_RPDO] = CO_PDO_SLOTS(RPDO, TYPE);
static const uint8_t rpdo_map[CO_N_RPDO] = CO_PDO_SLOTS(RPDO, MAP_N);
static const uint8_t tpdo_cob[CO_N_TPDO] = CO_PDO_SLOTS(TPDO, COB_ID);
static const uint8_t tpdo_type[CO_N_TPDO] = CO_PDO_SLOTS(TPDO, TYPE);
static const uint8_t tpdo_inhibit[CO_N_TPDO] = CO_PDO_SLOTS(TPDO, INHIBIT);
static const uint8_t tpdo_event[CO_N_TPDO] = CO_PDO_SLOTS(TPDO, EVENT_TIMER);
static const uint8_t tpdo_map[CO_N_TPDO] = CO_PDO_SLOTS(TPDO, MAP_N);
/* each mapping's entries follow its sub 0 in object_dictionary.def, so in var[] */
#define CO_MAP_FOLLOWS(P) (CO_VAR_##P##_MAP_8 - CO_VAR_##P##_MAP_N == CO_MAP_ENTRIES)
typedef char co_map_entries_follow[(CO_MAP_FOLLOWS(RPDO1) && CO_MAP_FOLLOWS(RPDO2) &&
                                    CO_MAP_FOLLOWS(RPDO3) && CO_MAP_FOLLOWS(RPDO4) &&
                                    CO_MAP_FOLLOWS(RPDO5) && CO_MAP_FOLLOWS(TPDO1) &&
                                    CO_MAP_FOLLOWS(TPDO2) && CO_MAP_FOLLOWS(TPDO3) &&
                                    CO_MAP_FOLLOWS(TPDO4) && CO_MAP_FOLLOWS(TPDO5))
                                       ? 1
                                       : -1];
/* a stored mapping entry is its object's row, one byte (0xFF: none) */
typedef char co_rows_fit_a_byte[CO_N_OBJECTS < 0xFF ? 1 : -1];
static const uint8_t hb_consumer_slot[CO_N_HB_CONSUMERS] = {
    CO_VAR_CONSUMER_HEARTBEAT_TIME_1, CO_VAR_CONSUMER_HEARTBEAT_TIME_2,
    CO_VAR_CONSUMER_HEARTBEAT_TIME_3, CO_VAR_CONSUMER_HEARTBEAT_TIME_4};

#define CO_SDO_NONE 0u
#define CO_SDO_UPLOAD 1u
#define CO_SDO_DOWNLOAD 2u

/* Byte 0 of an SDO frame (CiA 301 "SDO protocols"): the command specifier in bits 7..5, then
 * t the toggle bit, n the bytes that hold no data (of an expedited frame's 4, of a segment's 7),
 * e expedited, s size indicated, c the last segment. */
#define CO_SDO_CMD(cs) ((uint8_t)((cs) << 5))
#define CO_SDO_CS_OF(b) ((uint8_t)((b) >> 5))
/* client command specifiers (requests) */
#define CO_SDO_CCS_DOWNLOAD_SEGMENT 0u
#define CO_SDO_CCS_INITIATE_DOWNLOAD 1u
#define CO_SDO_CCS_INITIATE_UPLOAD 2u
#define CO_SDO_CCS_UPLOAD_SEGMENT 3u
/* server command specifiers (responses) */
#define CO_SDO_SCS_UPLOAD_SEGMENT 0u
#define CO_SDO_SCS_DOWNLOAD_SEGMENT 1u
#define CO_SDO_SCS_INITIATE_UPLOAD 2u
#define CO_SDO_SCS_INITIATE_DOWNLOAD 3u
/* abort, either way */
#define CO_SDO_CS_ABORT 4u
#define CO_SDO_TOGGLE 0x10u
#define CO_SDO_EXPEDITED 0x02u
#define CO_SDO_SIZE_INDICATED 0x01u
#define CO_SDO_LAST_SEGMENT 0x01u
#define CO_SDO_EXPEDITED_N(n) ((uint8_t)((n) << 2))
#define CO_SDO_EXPEDITED_N_OF(b) ((uint8_t)(((b) >> 2) & 0x03u))
#define CO_SDO_SEGMENT_N(n) ((uint8_t)((n) << 1))
#define CO_SDO_SEGMENT_N_OF(b) ((uint8_t)(((b) >> 1) & 0x07u))

/* Transmission types 241..253 are reserved. */
static bool type_valid(uint32_t t)
{
    return t <= 240u || t >= 254u;
}

static bool synchronous(uint32_t t)
{
    return t <= 240u;
}

static void put_le(uint8_t *p, uint32_t v, uint8_t size)
{
    for (uint8_t i = 0; i < size; i++)
        p[i] = (uint8_t)(v >> (8u * i));
}

static uint32_t get_le(const uint8_t *p, uint8_t size)
{
    uint32_t v = 0;
    for (uint8_t i = size; i > 0; i--)
        v = (v << 8) | p[i - 1u];
    return v;
}

static int32_t sign_extend(uint32_t v, uint8_t size)
{
    if (size == 1u)
        return (int8_t)(uint8_t)v;
    if (size == 2u)
        return (int16_t)(uint16_t)v;
    return (int32_t)v;
}

static uint16_t add_sat_u16(uint16_t a, uint16_t b)
{
    uint32_t s = (uint32_t)a + b;
    return s > 0xFFFFu ? 0xFFFFu : (uint16_t)s;
}

/* A 0x1016 entry: producer node-ID << 16 | time ms. */
static uint8_t hb_producer(uint32_t entry)
{
    return (uint8_t)(entry >> 16);
}

static uint16_t hb_time_ms(uint32_t entry)
{
    return (uint16_t)entry;
}

/* CiA 301: an entry with time 0 or a node-ID outside 1..127 is not used. */
static bool hb_used(uint32_t entry)
{
    uint8_t id = hb_producer(entry);
    return hb_time_ms(entry) != 0u && id >= 1u && id <= CO_NODE_ID_MAX;
}

/* Communication error: an entry in its heartbeat event, or the fault one left. */
static bool comm_error(const co_node_t *n)
{
    for (uint8_t k = 0; k < CO_N_HB_CONSUMERS; k++)
        if (n->hb_consumer[k].state == CO_HB_LOST)
            return true;
    return n->drive.error_code == CIA402_EMCY_HEARTBEAT;
}

/* 0x1001: the axis' error bits, and the communication bit (with the generic one) for a
 * communication error. */
static uint8_t error_register(const co_node_t *n)
{
    uint8_t r = cia402_error_register(n->ax);
    return comm_error(n) ? (uint8_t)(r | CO_ERR_REG_COMMUNICATION | CO_ERR_REG_GENERIC) : r;
}

/* Entry k out of its heartbeat event (re-armed or rewritten): the error reset EMCY once no
 * error is left (a fault's reset sends its own). */
static void hb_error_gone(co_node_t *n, uint8_t k)
{
    bool was_lost = n->hb_consumer[k].state == CO_HB_LOST;
    n->hb_consumer[k].state = CO_HB_ARMED;
    if (was_lost && !comm_error(n) && n->drive.error_code == CIA402_EMCY_NO_ERROR)
        cia402_emcy(&n->drive, CIA402_EMCY_NO_ERROR);
}

/* Row of (index, sub), or -1 with the abort code (no object / no sub-index) in *abort. */
static int find(uint16_t index, uint8_t sub, uint32_t *abort)
{
    bool index_seen = false;
    for (int i = 0; i < CO_N_OBJECTS; i++) {
        if (co_od[i].index != index)
            continue;
        index_seen = true;
        if (co_od[i].sub == sub)
            return i;
    }
    *abort = index_seen ? CO_SDO_ABORT_NO_SUB : CO_SDO_ABORT_NO_OBJECT;
    return -1;
}

static bool writable(const co_object_t *o)
{
    if (o->store == CO_STORE_CT) {
        ct_item_t item;
        return ct_item_at(o->slot, &item) && item.writable;
    }
    return o->store != CO_STORE_CONST && (o->attr & CO_ACC_RW);
}

static uint32_t read_live(const co_node_t *n, int row)
{
    const cia402_t *d = &n->drive;
    switch (row) {
    case CO_OBJ_ERROR_REGISTER:
        return error_register(n);
    case CO_OBJ_ERROR_CODE:
        return d->error_code;
    case CO_OBJ_CONTROLWORD:
        return d->controlword;
    case CO_OBJ_STATUSWORD:
        return cia402_statusword(d, n->ax);
    case CO_OBJ_MODES_OF_OPERATION:
        return (uint8_t)d->op_mode;
    case CO_OBJ_MODES_OF_OPERATION_DISPLAY:
        return (uint8_t)cia402_mode_display(d, n->ax);
    case CO_OBJ_TARGET_POSITION:
        return (uint32_t)d->target_position;
    case CO_OBJ_TARGET_VELOCITY:
        return (uint32_t)d->target_velocity;
    case CO_OBJ_TARGET_TORQUE:
        return (uint32_t)(int32_t)d->target_torque;
    case CO_OBJ_MOTOR_RATED_CURRENT:
        return ct_get(n->ct, CT_ADDR_CURRENT_LIMIT, CT_LEN_CURRENT_LIMIT);
    case CO_OBJ_TORQUE_ACTUAL_VALUE:
        return (uint32_t)(int32_t)cia402_torque_actual(n->ct);
    case CO_OBJ_STORE_ALL:
    case CO_OBJ_STORE_COMMUNICATION:
    case CO_OBJ_STORE_APPLICATION:
    case CO_OBJ_RESTORE_ALL:
    case CO_OBJ_RESTORE_COMMUNICATION:
    case CO_OBJ_RESTORE_APPLICATION:
        return 1u; /* bit 0: stores / restores on command */
    default:
        return 0u; /* every LIVE object has a case above */
    }
}

/* A numeric object's value as its size's unsigned bits. */
static uint32_t read_value(const co_node_t *n, int row)
{
    const co_object_t *o = &co_od[row];
    switch (o->store) {
    case CO_STORE_CONST:
        return o->def + ((o->attr & CO_NODEID) ? n->node_id : 0u);
    case CO_STORE_VAR:
        return n->var[o->slot];
    case CO_STORE_CT:
        return ct_get(n->ct, o->slot, CO_T_SIZE(o->type));
    default:
        return read_live(n, row);
    }
}

static bool in_range(const co_object_t *o, uint32_t v)
{
    uint8_t size = CO_T_SIZE(o->type);
    if (o->type & CO_T_SIGNED) {
        int32_t s = sign_extend(v, size);
        return s >= (int32_t)o->min && s <= (int32_t)o->max;
    }
    return v >= o->min && v <= o->max;
}

/* CiA 301's restricted CAN-IDs, kept for NMT, SDO, heartbeat and LSS: no PDO may use one (a
 * TPDO on 0x000 would send NMT commands to the whole bus, on 0x581 false SDO answers). */
static bool restricted_can_id(uint32_t id)
{
    return id <= 0x7Fu || (id >= 0x101u && id <= 0x180u) || (id >= 0x581u && id <= 0x5FFu) ||
           (id >= 0x601u && id <= 0x67Fu) || (id >= 0x6E0u && id <= 0x6FFu) || id >= 0x701u;
}

/* A PDO's COB-ID changes only while the PDO is not valid (CiA 301), only 11-bit IDs exist, and a
 * valid PDO's is no restricted CAN-ID. */
static uint32_t check_cob_id(uint32_t old, uint32_t v)
{
    bool both_valid = !(old & CO_PDO_COB_INVALID) && !(v & CO_PDO_COB_INVALID);
    uint32_t reserved = ~(CO_PDO_COB_INVALID | CO_PDO_COB_NO_RTR | CO_COB_ID_MASK);
    if ((v & reserved) != 0u || (both_valid && ((old ^ v) & CO_COB_ID_MASK)))
        return CO_SDO_ABORT_RANGE;
    if (!(v & CO_PDO_COB_INVALID) && restricted_can_id(v & CO_COB_ID_MASK))
        return CO_SDO_ABORT_RANGE;
    return 0u;
}

/* ---- PDO mapping (CiA 301 dynamic mapping, canopen.h) ------------------------------------ */

#define CO_MAP_BITS(entry) ((uint8_t)(entry))
#define CO_MAP_ENTRY(index, sub, bits) ((uint32_t)(index) << 16 | (uint32_t)(sub) << 8 | (bits))

/* The PDO (k, and whether an RPDO) whose mapping holds var slot `slot`; false for none. */
static bool map_of_slot(uint8_t slot, uint8_t *k, bool *rx)
{
    for (uint8_t j = 0; j < CO_N_RPDO; j++) {
        if (slot >= rpdo_map[j] && slot <= rpdo_map[j] + CO_MAP_ENTRIES) {
            *k = j;
            *rx = true;
            return true;
        }
    }
    for (uint8_t j = 0; j < CO_N_TPDO; j++) {
        if (slot >= tpdo_map[j] && slot <= tpdo_map[j] + CO_MAP_ENTRIES) {
            *k = j;
            *rx = false;
            return true;
        }
    }
    return false;
}

static bool map_entry_slot(uint8_t slot)
{
    uint8_t k;
    bool rx;
    return map_of_slot(slot, &k, &rx) && slot != (rx ? rpdo_map[k] : tpdo_map[k]);
}

/* The row of the object a mapping entry names in a PDO of direction rx, or -1 with the abort
 * code: an RPDO writes its objects, and an entry maps an object whole. */
static int mapped_row(uint32_t entry, bool rx, uint32_t *abort)
{
    int row = find((uint16_t)(entry >> 16), (uint8_t)(entry >> 8), abort);
    if (row < 0)
        return -1;
    const co_object_t *o = &co_od[row];
    if (!(o->attr & CO_PDO) || CO_MAP_BITS(entry) != 8u * CO_T_SIZE(o->type) ||
        (rx && !writable(o))) {
        *abort = CO_SDO_ABORT_NOT_MAPPABLE;
        return -1;
    }
    return row;
}

/* Sub 0 = count: entries 1..count all hold an object, and fit the 8 bytes of a frame. */
static uint32_t check_map_count(const co_node_t *n, uint8_t map, uint32_t count)
{
    uint32_t bits = 0;
    for (uint32_t i = 1; i <= count; i++) {
        uint8_t b = CO_MAP_BITS(n->var[map + i]);
        if (b == 0u)
            return CO_SDO_ABORT_MAP_LENGTH;
        bits += b;
    }
    return bits > 64u ? CO_SDO_ABORT_MAP_LENGTH : 0u;
}

/* A write of v to var slot `slot`: 0, or the abort code of the mapping procedure it breaks. */
static uint32_t check_map_write(const co_node_t *n, uint8_t slot, uint32_t v)
{
    uint8_t k;
    bool rx;
    if (!map_of_slot(slot, &k, &rx))
        return 0u;
    uint8_t map = rx ? rpdo_map[k] : tpdo_map[k];
    if (!(n->var[rx ? rpdo_cob[k] : tpdo_cob[k]] & CO_PDO_COB_INVALID))
        return CO_SDO_ABORT_STATE; /* step 1 first: the PDO not valid */
    if (slot == map)
        return check_map_count(n, map, v);
    if (n->var[map] != 0u)
        return CO_SDO_ABORT_STATE; /* step 2 first: sub 0 = 0 */
    uint32_t abort = 0u;
    return (v == 0u || mapped_row(v, rx, &abort) >= 0) ? 0u : abort;
}

static uint32_t write_var(co_node_t *n, uint8_t slot, uint32_t v)
{
    uint32_t map_abort = check_map_write(n, slot, v);
    if (map_abort)
        return map_abort;
    for (uint8_t k = 0; k < CO_N_RPDO; k++) {
        if (slot == rpdo_cob[k] && check_cob_id(n->var[slot], v))
            return CO_SDO_ABORT_RANGE;
        if (slot == rpdo_type[k] && !type_valid(v))
            return CO_SDO_ABORT_RANGE;
        if (slot == rpdo_cob[k] || slot == rpdo_type[k])
            n->rpdo[k].pending = false;
    }
    for (uint8_t k = 0; k < CO_N_TPDO; k++) {
        if (slot == tpdo_cob[k] && check_cob_id(n->var[slot], v))
            return CO_SDO_ABORT_RANGE;
        if (slot == tpdo_type[k] && !type_valid(v))
            return CO_SDO_ABORT_RANGE;
        if (slot == tpdo_cob[k] || slot == tpdo_type[k]) {
            n->tpdo[k].sent = false; /* a (re)configured PDO starts with a transmission */
            n->tpdo[k].sync_count = 0;
        }
    }
    for (uint8_t k = 0; k < CO_N_HB_CONSUMERS; k++) {
        if (slot != hb_consumer_slot[k])
            continue;
        for (uint8_t j = 0; j < CO_N_HB_CONSUMERS; j++) {
            uint32_t other = n->var[hb_consumer_slot[j]];
            if (j != k && hb_used(v) && hb_used(other) && hb_producer(other) == hb_producer(v))
                return CO_SDO_ABORT_PARAM_INCOMPATIBLE;
        }
        hb_error_gone(n, k);
        n->hb_consumer[k].state = CO_HB_WAITING; /* CiA 301: monitoring restarts */
        n->hb_consumer[k].since_ms = 0;
    }
    if (slot == CO_VAR_PRODUCER_HEARTBEAT_TIME)
        n->heartbeat_ms = 0;
    n->var[slot] = v;
    return 0u;
}

/* A control table refusal (control_table.h) as the SDO abort code: a value outside its range or
 * a limit is out of range; the rest is the device's state (an EEPROM item under torque: the
 * object is writable, and has its item's width, so neither a read-only item nor a part of one
 * reaches the table). */
static uint32_t sdo_abort_of(ct_err_t err)
{
    switch (err) {
    case CT_ERR_DATA_RANGE:
    case CT_ERR_DATA_LIMIT:
        return CO_SDO_ABORT_RANGE;
    default:
        return CO_SDO_ABORT_STATE;
    }
}

static uint32_t write_ct(co_node_t *n, const co_object_t *o, uint32_t v)
{
    uint8_t bytes[4];
    uint8_t size = CO_T_SIZE(o->type);
    put_le(bytes, v, size);
    ct_err_t err = ct_write(n->ct, o->slot, bytes, size);
    if (err != CT_OK)
        return sdo_abort_of(err);
    n->hooks->written(n->hooks_ctx, n->axis_index, o->slot, size);
    return 0u;
}

/* ---- store and restore (0x1010 / 0x1011, canopen.h) -------------------------------------- */

#define CO_GROUP_COMM 0x01u
#define CO_GROUP_APP 0x02u
#define CO_STORE_HEAD 5u         /* "CO", the group, the layout CRC */
#define CO_STORE_NO_ROW 0xFFu    /* a stored empty mapping entry */

static bool in_group(const co_object_t *o, uint8_t group)
{
    return group == CO_GROUP_COMM ? (o->index >= 0x1000u && o->index < 0x2000u)
                                  : (o->index >= 0x6000u && o->index < 0xA000u);
}

/* What a group stores: its VAR objects and its writable control-table objects of the RAM area
 * (the EEPROM area's are in the table's own EEPROM copy). */
static bool stored(const co_object_t *o, uint8_t group)
{
    if (!in_group(o, group))
        return false;
    if (o->store == CO_STORE_VAR)
        return true;
    return o->store == CO_STORE_CT && o->slot >= CT_EEPROM_SIZE && writable(o);
}

static uint8_t stored_size(const co_object_t *o)
{
    return (o->store == CO_STORE_VAR && map_entry_slot(o->slot)) ? 1u : CO_T_SIZE(o->type);
}

/* CRC-16 of the object table's shape: a record written by a firmware with another dictionary
 * (other rows, sizes or groups) is not taken. */
static uint16_t layout_crc(void)
{
    uint16_t crc = 0;
    for (int i = 0; i < CO_N_OBJECTS; i++) {
        const co_object_t *o = &co_od[i];
        uint8_t b[5] = {(uint8_t)o->index, (uint8_t)(o->index >> 8), o->sub, o->type, o->store};
        crc = crc16_update(crc, b, sizeof b);
    }
    return crc;
}

static uint16_t group_addr(const co_node_t *n, uint8_t group)
{
    return (uint16_t)(CO_STORE_BASE(n->axis_index) + (group == CO_GROUP_APP ? CO_STORE_COMM_SIZE : 0u));
}

static uint16_t group_capacity(uint8_t group)
{
    return group == CO_GROUP_APP ? CO_STORE_APP_SIZE : CO_STORE_COMM_SIZE;
}

/* The record's bytes without the trailing CRC; 0 if they do not fit the group's space. */
static uint16_t record_length(uint8_t group)
{
    uint16_t len = CO_STORE_HEAD;
    for (int i = 0; i < CO_N_OBJECTS; i++)
        if (stored(&co_od[i], group))
            len = (uint16_t)(len + stored_size(&co_od[i]));
    return len + 2u <= group_capacity(group) ? len : 0u;
}

static uint32_t store_group(const co_node_t *n, uint8_t group)
{
    uint8_t buf[CO_STORE_COMM_SIZE];
    uint16_t len = record_length(group);
    if (len == 0u)
        return CO_SDO_ABORT_HARDWARE;
    buf[0] = 'C';
    buf[1] = 'O';
    buf[2] = group;
    put_le(buf + 3, layout_crc(), 2);
    uint16_t off = CO_STORE_HEAD;
    for (int i = 0; i < CO_N_OBJECTS; i++) {
        const co_object_t *o = &co_od[i];
        if (!stored(o, group))
            continue;
        uint32_t v = read_value(n, i);
        uint8_t size = stored_size(o);
        if (size == 1u && map_entry_slot(o->slot)) {
            uint32_t abort;
            int row = v == 0u ? -1 : find((uint16_t)(v >> 16), (uint8_t)(v >> 8), &abort);
            v = row < 0 ? CO_STORE_NO_ROW : (uint32_t)row;
        }
        put_le(buf + off, v, size);
        off = (uint16_t)(off + size);
    }
    put_le(buf + len, crc16_update(0, buf + 2, (uint16_t)(len - 2u)), 2);
    hal_eeprom_write(group_addr(n, group), buf, (uint16_t)(len + 2u));
    return 0u;
}

/* The stored values of a group, if its record is whole and of this dictionary. */
static void load_group(co_node_t *n, uint8_t group)
{
    uint8_t buf[CO_STORE_COMM_SIZE];
    uint16_t len = record_length(group);
    if (len == 0u)
        return;
    hal_eeprom_read(group_addr(n, group), buf, (uint16_t)(len + 2u));
    if (buf[0] != 'C' || buf[1] != 'O' || buf[2] != group || get_le(buf + 3, 2) != layout_crc() ||
        get_le(buf + len, 2) != crc16_update(0, buf + 2, (uint16_t)(len - 2u)))
        return;
    uint16_t off = CO_STORE_HEAD;
    for (int i = 0; i < CO_N_OBJECTS; i++) {
        const co_object_t *o = &co_od[i];
        if (!stored(o, group))
            continue;
        uint8_t size = stored_size(o);
        uint32_t v = get_le(buf + off, size);
        off = (uint16_t)(off + size);
        if (o->store == CO_STORE_CT) {
            write_ct(n, o, v); /* through the table's rules */
        } else if (size == 1u && map_entry_slot(o->slot)) {
            const co_object_t *m = &co_od[v < CO_N_OBJECTS ? v : 0u];
            n->var[o->slot] = v < CO_N_OBJECTS ? CO_MAP_ENTRY(m->index, m->sub, 8u * CO_T_SIZE(m->type)) : 0u;
        } else {
            n->var[o->slot] = v;
        }
    }
}

/* 0x1010 / 0x1011 sub 1 (both groups), 2 (communication), 3 (application). */
static uint8_t groups_of(int row)
{
    if (row == CO_OBJ_STORE_COMMUNICATION || row == CO_OBJ_RESTORE_COMMUNICATION)
        return CO_GROUP_COMM;
    if (row == CO_OBJ_STORE_APPLICATION || row == CO_OBJ_RESTORE_APPLICATION)
        return CO_GROUP_APP;
    return CO_GROUP_COMM | CO_GROUP_APP;
}

static uint32_t store(const co_node_t *n, int row, uint32_t signature)
{
    if (signature != CO_SIGNATURE_SAVE)
        return CO_SDO_ABORT_STORE;
    uint8_t groups = groups_of(row);
    uint32_t abort = 0u;
    if (groups & CO_GROUP_COMM)
        abort = store_group(n, CO_GROUP_COMM);
    if (!abort && (groups & CO_GROUP_APP))
        abort = store_group(n, CO_GROUP_APP);
    return abort;
}

/* The defaults come back at the next reset: the records are made unreadable. */
static uint32_t restore(const co_node_t *n, int row, uint32_t signature)
{
    if (signature != CO_SIGNATURE_LOAD)
        return CO_SDO_ABORT_STORE;
    uint8_t groups = groups_of(row);
    const uint8_t blank = 0xFFu;
    for (uint8_t g = CO_GROUP_COMM; g <= CO_GROUP_APP; g = (uint8_t)(g << 1))
        if (groups & g)
            hal_eeprom_write(group_addr(n, g), &blank, 1);
    return 0u;
}

/* Position limits the axis applies (position mode; extended position has none). */
static bool outside_limits(const co_node_t *n, int32_t counts)
{
    const axis_t *ax = n->ax;
    return ax->mode == AXIS_MODE_POSITION &&
           (counts < ax->cfg.pos_min_counts || counts > ax->cfg.pos_max_counts);
}

static uint32_t write_live(co_node_t *n, int row, uint32_t v, bool from_sdo)
{
    cia402_t *d = &n->drive;
    switch (row) {
    case CO_OBJ_CONTROLWORD:
        cia402_controlword(d, n->ax, n->ct, (uint16_t)v);
        return 0u;
    case CO_OBJ_MODES_OF_OPERATION:
        return cia402_set_mode(d, n->ax, n->ct, (int8_t)(uint8_t)v);
    case CO_OBJ_TARGET_POSITION:
        /* an SDO is refused outside 0x607D; a PDO cannot be refused, the axis clamps it */
        if (from_sdo && outside_limits(n, (int32_t)v))
            return CO_SDO_ABORT_RANGE;
        cia402_set_target_position(d, n->ax, (int32_t)v);
        return 0u;
    case CO_OBJ_TARGET_VELOCITY:
        cia402_set_target_velocity(d, n->ax, (int32_t)v);
        return 0u;
    case CO_OBJ_TARGET_TORQUE:
        cia402_set_target_torque(d, n->ax, n->ct, (int16_t)(uint16_t)v);
        return 0u;
    case CO_OBJ_STORE_ALL:
    case CO_OBJ_STORE_COMMUNICATION:
    case CO_OBJ_STORE_APPLICATION:
        return store(n, row, v);
    case CO_OBJ_RESTORE_ALL:
    case CO_OBJ_RESTORE_COMMUNICATION:
    case CO_OBJ_RESTORE_APPLICATION:
        return restore(n, row, v);
    default:
        return CO_SDO_ABORT_READ_ONLY; /* every writable LIVE object has a case above */
    }
}

/* Write v (the object's size in unsigned bits): 0, or the SDO abort code. */
static uint32_t write_value(co_node_t *n, int row, uint32_t v, bool from_sdo)
{
    const co_object_t *o = &co_od[row];
    if (!writable(o))
        return CO_SDO_ABORT_READ_ONLY;
    if (o->store == CO_STORE_CT)
        return write_ct(n, o, v);
    if (!in_range(o, v))
        return CO_SDO_ABORT_RANGE;
    if (o->store == CO_STORE_VAR)
        return write_var(n, o->slot, v);
    return write_live(n, row, v, from_sdo);
}

static void send_emcy(co_node_t *n)
{
    if (!n->drive.emcy_pending)
        return;
    n->drive.emcy_pending = false;
    if (n->nmt_state == CO_NMT_STOPPED)
        return;
    uint8_t f[8] = {0};
    put_le(f, n->drive.emcy_code, 2);
    f[2] = error_register(n);
    f[3] = n->ax->hw_error; /* manufacturer-specific: the Hardware Error Status */
    hal_can_send((uint16_t)(CO_COB_EMCY + n->node_id), f, 8);
}

/* ---- SDO server ---------------------------------------------------------------------------- */

static void sdo_send(const co_node_t *n, const uint8_t *f)
{
    hal_can_send((uint16_t)(CO_COB_SDO_TX + n->node_id), f, 8);
}

static void sdo_abort(co_node_t *n, uint16_t index, uint8_t sub, uint32_t code)
{
    uint8_t f[8] = {CO_SDO_CMD(CO_SDO_CS_ABORT), (uint8_t)index, (uint8_t)(index >> 8), sub};
    put_le(f + 4, code, 4);
    n->sdo_mode = CO_SDO_NONE;
    sdo_send(n, f);
}

/* Abort of a segment request: the object of the transfer in progress, if any. */
static void sdo_abort_segment(co_node_t *n, uint32_t code)
{
    if (n->sdo_mode == CO_SDO_NONE) {
        sdo_abort(n, 0, 0, code);
        return;
    }
    const co_object_t *o = &co_od[n->sdo_entry];
    sdo_abort(n, o->index, o->sub, code);
}

static void sdo_begin(co_node_t *n, uint8_t mode, int row)
{
    n->sdo_mode = mode;
    n->sdo_entry = (uint8_t)row;
    n->sdo_offset = 0;
    n->sdo_toggle = 0;
}

/* A segment request belongs to a transfer of this mode and alternates the toggle bit; else the
 * transfer is aborted. */
static bool segment_ok(co_node_t *n, const uint8_t *r, uint8_t mode)
{
    if (n->sdo_mode != mode) {
        sdo_abort_segment(n, CO_SDO_ABORT_COMMAND);
        return false;
    }
    if ((r[0] & CO_SDO_TOGGLE) != n->sdo_toggle) {
        sdo_abort_segment(n, CO_SDO_ABORT_TOGGLE);
        return false;
    }
    return true;
}

/* The command byte of an expedited upload of size (1..4) bytes. */
static uint8_t expedited_upload(uint8_t size)
{
    return (uint8_t)(CO_SDO_CMD(CO_SDO_SCS_INITIATE_UPLOAD) | CO_SDO_EXPEDITED |
                     CO_SDO_SIZE_INDICATED | CO_SDO_EXPEDITED_N(4u - size));
}

static void sdo_upload(co_node_t *n, const uint8_t *r, int row)
{
    const co_object_t *o = &co_od[row];
    uint8_t f[8] = {0, r[1], r[2], r[3]};
    if (o->type == CO_T_STR) {
        const char *s = co_strings[o->slot];
        uint8_t len = (uint8_t)strlen(s);
        if (len <= 4u) {
            f[0] = expedited_upload(len);
            memcpy(f + 4, s, len);
        } else { /* segmented, the size in bytes 4..7 */
            f[0] = (uint8_t)(CO_SDO_CMD(CO_SDO_SCS_INITIATE_UPLOAD) | CO_SDO_SIZE_INDICATED);
            put_le(f + 4, len, 4);
            sdo_begin(n, CO_SDO_UPLOAD, row);
        }
        sdo_send(n, f);
        return;
    }
    uint8_t size = CO_T_SIZE(o->type);
    f[0] = expedited_upload(size);
    put_le(f + 4, read_value(n, row), size);
    sdo_send(n, f);
}

static void sdo_upload_segment(co_node_t *n, const uint8_t *r)
{
    if (!segment_ok(n, r, CO_SDO_UPLOAD))
        return;
    uint8_t toggle = r[0] & CO_SDO_TOGGLE;
    const char *s = co_strings[co_od[n->sdo_entry].slot];
    uint8_t left = (uint8_t)(strlen(s) - n->sdo_offset);
    uint8_t k = left > 7u ? 7u : left;
    bool last = left <= 7u;
    uint8_t f[8] = {(uint8_t)(CO_SDO_CMD(CO_SDO_SCS_UPLOAD_SEGMENT) | toggle |
                              CO_SDO_SEGMENT_N(7u - k) | (last ? CO_SDO_LAST_SEGMENT : 0u))};
    memcpy(f + 1, s + n->sdo_offset, k);
    n->sdo_offset = (uint8_t)(n->sdo_offset + k);
    n->sdo_toggle ^= CO_SDO_TOGGLE;
    if (last)
        n->sdo_mode = CO_SDO_NONE;
    sdo_send(n, f);
}

static void sdo_written(co_node_t *n, int row, uint32_t v)
{
    const co_object_t *o = &co_od[row];
    uint32_t abort = write_value(n, row, v, true);
    if (abort) {
        sdo_abort(n, o->index, o->sub, abort);
        return;
    }
    uint8_t f[8] = {CO_SDO_CMD(CO_SDO_SCS_INITIATE_DOWNLOAD), (uint8_t)o->index,
                    (uint8_t)(o->index >> 8), o->sub};
    sdo_send(n, f);
}

static void sdo_download(co_node_t *n, const uint8_t *r, uint16_t index, uint8_t sub, int row)
{
    const co_object_t *o = &co_od[row];
    if (!writable(o)) {
        sdo_abort(n, index, sub, CO_SDO_ABORT_READ_ONLY);
        return;
    }
    uint8_t size = CO_T_SIZE(o->type);
    bool expedited = (r[0] & CO_SDO_EXPEDITED) != 0u;
    bool size_indicated = (r[0] & CO_SDO_SIZE_INDICATED) != 0u;
    if (expedited) {
        uint8_t len = size_indicated ? (uint8_t)(4u - CO_SDO_EXPEDITED_N_OF(r[0])) : size;
        if (len != size) {
            sdo_abort(n, index, sub, CO_SDO_ABORT_LENGTH);
            return;
        }
        sdo_written(n, row, get_le(r + 4, size));
        return;
    }
    if (size_indicated && get_le(r + 4, 4) != size) {
        sdo_abort(n, index, sub, CO_SDO_ABORT_LENGTH);
        return;
    }
    sdo_begin(n, CO_SDO_DOWNLOAD, row);
    uint8_t f[8] = {CO_SDO_CMD(CO_SDO_SCS_INITIATE_DOWNLOAD), r[1], r[2], r[3]};
    sdo_send(n, f);
}

static void sdo_download_segment(co_node_t *n, const uint8_t *r)
{
    if (!segment_ok(n, r, CO_SDO_DOWNLOAD))
        return;
    uint8_t toggle = r[0] & CO_SDO_TOGGLE;
    int row = n->sdo_entry;
    uint8_t size = CO_T_SIZE(co_od[row].type);
    uint8_t k = (uint8_t)(7u - CO_SDO_SEGMENT_N_OF(r[0]));
    if (n->sdo_offset + k > size) {
        sdo_abort_segment(n, CO_SDO_ABORT_LENGTH);
        return;
    }
    memcpy(n->sdo_buf + n->sdo_offset, r + 1, k);
    n->sdo_offset = (uint8_t)(n->sdo_offset + k);
    n->sdo_toggle ^= CO_SDO_TOGGLE;
    uint8_t done[8] = {(uint8_t)(CO_SDO_CMD(CO_SDO_SCS_DOWNLOAD_SEGMENT) | toggle)};
    if (!(r[0] & CO_SDO_LAST_SEGMENT)) {
        sdo_send(n, done);
        return;
    }
    if (n->sdo_offset != size) {
        sdo_abort_segment(n, CO_SDO_ABORT_LENGTH);
        return;
    }
    n->sdo_mode = CO_SDO_NONE;
    uint32_t abort = write_value(n, row, get_le(n->sdo_buf, size), true);
    if (abort) {
        sdo_abort(n, co_od[row].index, co_od[row].sub, abort);
        return;
    }
    sdo_send(n, done);
}

static void sdo_rx(co_node_t *n, const uint8_t *r)
{
    uint16_t index = (uint16_t)(r[1] | (r[2] << 8));
    uint8_t sub = r[3];
    uint8_t ccs = CO_SDO_CS_OF(r[0]);
    if (ccs == CO_SDO_CCS_INITIATE_DOWNLOAD || ccs == CO_SDO_CCS_INITIATE_UPLOAD) {
        uint32_t abort = 0; /* the object must exist */
        int row = find(index, sub, &abort);
        if (row < 0)
            sdo_abort(n, index, sub, abort);
        else if (ccs == CO_SDO_CCS_INITIATE_DOWNLOAD)
            sdo_download(n, r, index, sub, row);
        else
            sdo_upload(n, r, row);
        return;
    }
    switch (ccs) {
    case CO_SDO_CCS_DOWNLOAD_SEGMENT:
        sdo_download_segment(n, r);
        break;
    case CO_SDO_CCS_UPLOAD_SEGMENT:
        sdo_upload_segment(n, r);
        break;
    case CO_SDO_CS_ABORT: /* from the client: no answer */
        n->sdo_mode = CO_SDO_NONE;
        break;
    default: /* block transfers and the rest */
        sdo_abort(n, index, sub, CO_SDO_ABORT_COMMAND);
        break;
    }
}

/* ---- PDOs ---------------------------------------------------------------------------------- */

/* The TPDO's bytes from its mapping (sub 0 at var slot map); their count. */
static uint8_t tpdo_pack(const co_node_t *n, uint8_t map, uint8_t *out)
{
    uint8_t len = 0;
    for (uint32_t i = 1; i <= n->var[map]; i++) {
        uint32_t m = n->var[map + i];
        uint32_t abort;
        int row = find((uint16_t)(m >> 16), (uint8_t)(m >> 8), &abort);
        uint8_t bytes = (uint8_t)(CO_MAP_BITS(m) / 8u);
        put_le(out + len, row < 0 ? 0u : read_value(n, row), bytes);
        len = (uint8_t)(len + bytes);
    }
    return len;
}

static uint8_t pdo_length(const co_node_t *n, uint8_t map)
{
    uint8_t len = 0;
    for (uint32_t i = 1; i <= n->var[map]; i++)
        len = (uint8_t)(len + CO_MAP_BITS(n->var[map + i]) / 8u);
    return len;
}

/* The RPDO's objects written as by SDO (without its refusals); the controlword last, so that a
 * new set-point in the same frame is taken with the target beside it. */
static void rpdo_apply(co_node_t *n, uint8_t map, const uint8_t *data)
{
    uint8_t off = 0;
    bool have_cw = false;
    uint32_t cw = 0;
    for (uint32_t i = 1; i <= n->var[map]; i++) {
        uint32_t m = n->var[map + i];
        uint32_t abort;
        int row = find((uint16_t)(m >> 16), (uint8_t)(m >> 8), &abort);
        uint8_t bytes = (uint8_t)(CO_MAP_BITS(m) / 8u);
        uint32_t v = get_le(data + off, bytes);
        off = (uint8_t)(off + bytes);
        if (row == CO_OBJ_CONTROLWORD) {
            have_cw = true;
            cw = v;
        } else if (row >= 0) {
            write_value(n, row, v, false);
        }
    }
    if (have_cw)
        write_value(n, CO_OBJ_CONTROLWORD, cw, false);
}

static void tpdo_send(co_node_t *n, uint8_t k, const uint8_t *data, uint8_t len)
{
    co_tpdo_t *t = &n->tpdo[k];
    hal_can_send((uint16_t)(n->var[tpdo_cob[k]] & CO_COB_ID_MASK), data, len);
    memcpy(t->last, data, len);
    t->sent = true;
    t->since_ms = 0;
}

static bool tpdo_valid(const co_node_t *n, uint8_t k)
{
    return !(n->var[tpdo_cob[k]] & CO_PDO_COB_INVALID);
}

static void sync_rx(co_node_t *n)
{
    for (uint8_t k = 0; k < CO_N_RPDO; k++) {
        if (n->rpdo[k].pending) {
            n->rpdo[k].pending = false;
            rpdo_apply(n, rpdo_map[k], n->rpdo[k].data);
        }
    }
    for (uint8_t k = 0; k < CO_N_TPDO; k++) {
        uint32_t type = n->var[tpdo_type[k]];
        if (!tpdo_valid(n, k) || !synchronous(type))
            continue;
        uint8_t buf[8];
        uint8_t len = tpdo_pack(n, tpdo_map[k], buf);
        co_tpdo_t *t = &n->tpdo[k];
        if (type == 0u) { /* acyclic: at a SYNC after a change */
            if (!t->sent || memcmp(buf, t->last, len) != 0)
                tpdo_send(n, k, buf, len);
        } else if (++t->sync_count >= type) {
            t->sync_count = 0;
            tpdo_send(n, k, buf, len);
        }
    }
}

static co_action_t rpdo_rx(co_node_t *n, uint16_t cob_id, const uint8_t *data, uint8_t len)
{
    for (uint8_t k = 0; k < CO_N_RPDO; k++) {
        uint32_t cob = n->var[rpdo_cob[k]];
        if ((cob & CO_PDO_COB_INVALID) || (cob & CO_COB_ID_MASK) != cob_id)
            continue;
        if (len < pdo_length(n, rpdo_map[k]))
            return CO_ACT_NONE; /* too short to hold the mapping: not processed */
        if (synchronous(n->var[rpdo_type[k]])) {
            memcpy(n->rpdo[k].data, data, len > 8u ? 8u : len);
            n->rpdo[k].pending = true;
            return CO_ACT_NONE;
        }
        rpdo_apply(n, rpdo_map[k], data);
        return CO_ACT_AXIS;
    }
    return CO_ACT_NONE;
}

/* ---- NMT ----------------------------------------------------------------------------------- */

static void send_bootup(const co_node_t *n)
{
    uint8_t b = CO_NMT_BOOTUP;
    hal_can_send((uint16_t)(CO_COB_HEARTBEAT + n->node_id), &b, 1);
}

/* The VAR objects below index `below` at their defaults. */
static void var_defaults(co_node_t *n, uint16_t below)
{
    for (int i = 0; i < CO_N_OBJECTS; i++) {
        const co_object_t *o = &co_od[i];
        if (o->store == CO_STORE_VAR && o->index < below)
            n->var[o->slot] = o->def + ((o->attr & CO_NODEID) ? n->node_id : 0u);
    }
}

/* Communication objects (0x1000..0x1FFF) as stored (else at their defaults), PDO, SDO and
 * heartbeat consumer state cleared, pre-operational, boot-up. */
static void reset_communication(co_node_t *n)
{
    var_defaults(n, 0x2000u);
    load_group(n, CO_GROUP_COMM);
    memset(n->tpdo, 0, sizeof n->tpdo);
    memset(n->rpdo, 0, sizeof n->rpdo);
    memset(n->hb_consumer, 0, sizeof n->hb_consumer);
    n->sdo_mode = CO_SDO_NONE;
    n->heartbeat_ms = 0;
    send_bootup(n);
    n->nmt_state = CO_NMT_PRE_OPERATIONAL;
}

static co_action_t nmt_rx(co_node_t *n, uint8_t cs)
{
    switch (cs) {
    case CO_NMT_CS_START:
        if (n->nmt_state != CO_NMT_OPERATIONAL)
            for (uint8_t k = 0; k < CO_N_TPDO; k++)
                n->tpdo[k].sent = false;
        n->nmt_state = CO_NMT_OPERATIONAL;
        break;
    case CO_NMT_CS_STOP:
        n->nmt_state = CO_NMT_STOPPED;
        n->sdo_mode = CO_SDO_NONE;
        break;
    case CO_NMT_CS_PRE_OPERATIONAL:
        n->nmt_state = CO_NMT_PRE_OPERATIONAL;
        break;
    case CO_NMT_CS_RESET_NODE:
        return CO_ACT_RESET_NODE;
    case CO_NMT_CS_RESET_COMMUNICATION:
        reset_communication(n);
        break;
    default:
        break;
    }
    return CO_ACT_NONE;
}

/* ---- heartbeat consumer -------------------------------------------------------------------- */

/* A heartbeat (or boot-up) of producer id: its entries (re-)arm with the time counted from now. */
static void hb_rx(co_node_t *n, uint8_t id)
{
    for (uint8_t k = 0; k < CO_N_HB_CONSUMERS; k++) {
        uint32_t entry = n->var[hb_consumer_slot[k]];
        if (!hb_used(entry) || hb_producer(entry) != id)
            continue;
        n->hb_consumer[k].since_ms = 0;
        hb_error_gone(n, k);
    }
}

/* The armed entries' time; one past its time without a heartbeat is the heartbeat event. */
static void hb_consume(co_node_t *n, uint16_t elapsed_ms)
{
    for (uint8_t k = 0; k < CO_N_HB_CONSUMERS; k++) {
        co_hb_consumer_t *c = &n->hb_consumer[k];
        if (c->state != CO_HB_ARMED)
            continue;
        c->since_ms = add_sat_u16(c->since_ms, elapsed_ms);
        if (c->since_ms <= hb_time_ms(n->var[hb_consumer_slot[k]]))
            continue;
        c->state = CO_HB_LOST;
        cia402_heartbeat_event(&n->drive, n->ax, n->ct,
                               (int16_t)n->var[CO_VAR_ABORT_CONNECTION_OPTION_CODE]);
    }
}

/* ---- canopen.h ----------------------------------------------------------------------------- */

void co_init(co_node_t *n, uint8_t node_id, axis_t *ax, ct_t *ct, const face_hooks_t *hooks,
             void *hooks_ctx)
{
    memset(n, 0, sizeof *n);
    n->node_id = node_id;
    n->axis_index = (uint8_t)(node_id - 1u);
    n->ax = ax;
    n->ct = ct;
    n->hooks = hooks;
    n->hooks_ctx = hooks_ctx;
    cia402_init(&n->drive, ax);
    var_defaults(n, 0xFFFFu);
    load_group(n, CO_GROUP_APP);
    reset_communication(n);
}

co_action_t co_rx(co_node_t *n, uint16_t cob_id, const uint8_t *data, uint8_t len)
{
    co_action_t act = CO_ACT_NONE;
    if (len > 8u)
        return act;
    if (cob_id == CO_COB_NMT) {
        if (len == 2u && (data[1] == 0u || data[1] == n->node_id))
            act = nmt_rx(n, data[0]);
        return act;
    }
    if (cob_id > CO_COB_HEARTBEAT && cob_id <= CO_COB_HEARTBEAT + CO_NODE_ID_MAX) {
        if (len == 1u) {
            hb_rx(n, (uint8_t)(cob_id - CO_COB_HEARTBEAT));
            send_emcy(n);
        }
        return act;
    }
    if (n->nmt_state == CO_NMT_STOPPED)
        return act;
    if (cob_id == CO_COB_SDO_RX + n->node_id) {
        if (len != 8u)
            return act; /* CiA 301: SDO frames are 8 bytes */
        sdo_rx(n, data);
        act = CO_ACT_AXIS;
    } else if (n->nmt_state != CO_NMT_OPERATIONAL) {
        return act;
    } else if (cob_id == CO_COB_SYNC) {
        if (len > 1u)
            return act; /* SYNC carries at most its counter */
        sync_rx(n);
        act = CO_ACT_AXIS;
    } else {
        act = rpdo_rx(n, cob_id, data, len);
    }
    send_emcy(n);
    return act;
}

co_action_t co_tick(co_node_t *n, uint16_t elapsed_ms)
{
    /* every drive-side stop (a fault reaction, a heartbeat event's) changes the 402 state */
    uint8_t state0 = n->drive.state;
    co_action_t act = CO_ACT_NONE;
    cia402_tick(&n->drive, n->ax, n->ct);
    send_emcy(n);
    hb_consume(n, elapsed_ms);
    send_emcy(n); /* apart: a fault's EMCY and a heartbeat event's in one tick both go out */
    if (n->drive.state != state0)
        act = CO_ACT_AXIS;

    uint16_t hb = (uint16_t)n->var[CO_VAR_PRODUCER_HEARTBEAT_TIME];
    if (hb != 0u) {
        n->heartbeat_ms = add_sat_u16(n->heartbeat_ms, elapsed_ms);
        if (n->heartbeat_ms >= hb) {
            uint8_t state = n->nmt_state;
            hal_can_send((uint16_t)(CO_COB_HEARTBEAT + n->node_id), &state, 1);
            /* keep the phase, but a long tick does not queue a burst */
            n->heartbeat_ms = (uint16_t)(n->heartbeat_ms - hb);
            if (n->heartbeat_ms >= hb)
                n->heartbeat_ms = 0;
        }
    }

    if (n->nmt_state != CO_NMT_OPERATIONAL)
        return act;
    for (uint8_t k = 0; k < CO_N_TPDO; k++) {
        co_tpdo_t *t = &n->tpdo[k];
        t->since_ms = add_sat_u16(t->since_ms, elapsed_ms);
        uint32_t type = n->var[tpdo_type[k]];
        if (!tpdo_valid(n, k) || synchronous(type))
            continue;
        uint8_t buf[8];
        uint8_t len = tpdo_pack(n, tpdo_map[k], buf);
        bool changed = !t->sent || memcmp(buf, t->last, len) != 0;
        /* inhibit time in 100 us, rounded up to the ms this clock counts */
        uint16_t inhibit_ms = (uint16_t)((n->var[tpdo_inhibit[k]] + 9u) / 10u);
        uint16_t event_ms = (uint16_t)n->var[tpdo_event[k]];
        if (!t->sent || (changed && t->since_ms >= inhibit_ms) ||
            (event_ms != 0u && t->since_ms >= event_ms))
            tpdo_send(n, k, buf, len);
    }
    return act;
}

#endif /* FW_NO_CAN */
