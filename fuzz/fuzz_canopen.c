/* fuzz_canopen.c -- the CANopen nodes (canopen.c, cia402.c) as the host build runs them (fw.c:
 * fw_can_rx, the control tick) under arbitrary frames, with ticks and encoder edges interleaved
 * from the fuzzer's bytes.
 *
 * Input: byte 0 picks the number of axes (nodes 1..n); then operations until the input ends:
 *   op & 7 = 0, 1  an SDO request (8 bytes; op & 8: another length) to a node, its command byte
 *                  and object mostly from CiA 301's commands and the object dictionary
 *            2     NMT [cs, node] (op & 8: another length)
 *            3     SYNC (0..2 bytes)
 *            4     an RPDO1/RPDO2 frame
 *            5     a heartbeat from a producer (0x700 + p)
 *            6     any frame: 11-bit COB-ID, 0..8 bytes
 *            7     control ticks (op & 8: encoder edges on one axis instead)
 * Invariants (a broken one aborts):
 *   - every SDO request of 8 bytes to a node that is not stopped gets exactly one answer on
 *     0x580 + node (none for the client's own abort); a stopped or absent node, or a frame of
 *     another length, none; and no SDO answer goes out unasked;
 *   - an answer to an initiate request names the request's object; an abort carries one of the
 *     codes canopen.h lists; an answer's command specifier is a server's;
 *   - NMT: the addressed nodes (node 0: all) go where CiA 301 says (start -> operational, stop
 *     -> stopped, enter pre-operational and both resets -> pre-operational, the resets with a
 *     boot-up message); any other command, length or node leaves the state alone; a boot-up
 *     goes out only on a reset; every heartbeat carries a valid NMT state;
 *   - no frame goes out on a CAN-ID CiA 301 restricts (NMT, SDO, heartbeat, LSS) but a node's own
 *     SDO answers and heartbeats (a TPDO configured onto 0x000 would command the whole bus);
 *   - frames out have 11-bit COB-IDs and at most 8 bytes, the CAN queue never overflows, the
 *     CiA 402 state is one of the profile's, and |PWM| <= PWM Limit (0 with torque off).
 */
#include <string.h>

#include "canopen.h"
#include "fuzz_board.h"
#include "fuzz_input.h"
#include "fw.h"
#include "hal_test.h"

static fw_t fw;

/* Every object of the dictionary, to aim the SDO requests at. */
static const struct {
    uint16_t index;
    uint8_t sub;
} objects[] = {
#define OD_ENTRY(index, sub, name, type, access, store, flags, def, min, max, pname) {index, sub},
#define OD_CT(index, sub, name, type, flags, ct_name, pname) {index, sub},
#define OD_STRING(index, name, pname, value) {index, 0},
#define OD_RECORD(index, name, pname)
#define OD_ARRAY(index, name, pname)
#include "object_dictionary.def"
#undef OD_ENTRY
#undef OD_CT
#undef OD_STRING
#undef OD_RECORD
#undef OD_ARRAY
};
#define N_OBJECTS (sizeof objects / sizeof objects[0])

/* Client command bytes (CiA 301): upload, expedited downloads of 1..4 bytes (size indicated) and
 * without size, segmented download, download and upload segments of either toggle, last download
 * segments, the client's abort, block transfers (refused). */
static const uint8_t sdo_commands[] = {0x40, 0x2F, 0x2B, 0x27, 0x23, 0x22, 0x21, 0x20, 0x00,
                                       0x10, 0x01, 0x11, 0x03, 0x13, 0x60, 0x70, 0x80, 0xC0, 0xA0};

static const uint32_t abort_codes[] = {
    CO_SDO_ABORT_TOGGLE,    CO_SDO_ABORT_COMMAND, CO_SDO_ABORT_READ_ONLY,
    CO_SDO_ABORT_NO_OBJECT, CO_SDO_ABORT_LENGTH,  CO_SDO_ABORT_NO_SUB,
    CO_SDO_ABORT_PARAM_INCOMPATIBLE, CO_SDO_ABORT_RANGE, CO_SDO_ABORT_STATE,
    CO_SDO_ABORT_NOT_MAPPABLE, CO_SDO_ABORT_MAP_LENGTH, CO_SDO_ABORT_HARDWARE,
    CO_SDO_ABORT_STORE,
};

static int valid_nmt_state(uint8_t s)
{
    return s == CO_NMT_STOPPED || s == CO_NMT_OPERATIONAL || s == CO_NMT_PRE_OPERATIONAL;
}

static uint32_t le32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* CiA 301's restricted CAN-IDs: kept for NMT, SDO, heartbeat and LSS, never a PDO's, SYNC's or
 * EMCY's. */
static int restricted_can_id(uint16_t id)
{
    return id <= 0x7Fu || (id >= 0x101u && id <= 0x180u) || (id >= 0x581u && id <= 0x5FFu) ||
           (id >= 0x601u && id <= 0x67Fu) || (id >= 0x6E0u && id <= 0x6FFu) || id >= 0x701u;
}

/* CiA 301 leaves the EMCY CAN-IDs (0x81..0xFF) free for PDOs: a frame there is a PDO when a node
 * has a valid TPDO on it. */
static int tpdo_can_id(uint16_t id)
{
    static const uint8_t cob[CO_N_TPDO] = CO_PDO_SLOTS(TPDO, COB_ID);
    for (uint8_t k = 0; k < fw.n_axes; k++)
        for (uint8_t i = 0; i < CO_N_TPDO; i++) {
            uint32_t v = fw.can[k].var[cob[i]];
            if (!(v & CO_PDO_COB_INVALID) && (v & CO_COB_ID_MASK) == id)
                return 1;
        }
    return 0;
}

/* What every frame the firmware sent since the clear must be; `resets`: bit k, node k + 1 was
 * reset (its boot-up is due); `sdo_asked`: bit k, node k + 1 got an SDO request. */
static void check_frames(uint8_t resets, uint8_t sdo_asked, const char *what)
{
    FUZZ_CHECK(!hal_test_can_overflow, "%s: CAN queue overflow", what);
    for (uint16_t i = 0; i < hal_test_can_len; i++) {
        const hal_test_can_frame_t *f = &hal_test_can[i];
        FUZZ_CHECK(f->cob_id <= CO_COB_ID_MASK && f->len <= 8u, "%s: frame 0x%X of %u bytes",
                   what, f->cob_id, f->len);
        int own = 0; /* a restricted CAN-ID only for a node's own SDO answer or heartbeat */
        for (uint8_t k = 0; k < fw.n_axes; k++)
            own |= f->cob_id == CO_COB_SDO_TX + k + 1u || f->cob_id == CO_COB_HEARTBEAT + k + 1u;
        FUZZ_CHECK(own || !restricted_can_id(f->cob_id), "%s: a frame on restricted CAN-ID 0x%X",
                   what, f->cob_id);
        for (uint8_t k = 0; k < fw.n_axes; k++) {
            uint8_t id = (uint8_t)(k + 1u);
            if (f->cob_id == CO_COB_HEARTBEAT + id) {
                FUZZ_CHECK(f->len == 1u, "%s: heartbeat of node %u with %u bytes", what, id,
                           f->len);
                FUZZ_CHECK(f->data[0] == CO_NMT_BOOTUP ? (int)((resets >> k) & 1u)
                                                       : valid_nmt_state(f->data[0]),
                           "%s: node %u heartbeat 0x%02X", what, id, f->data[0]);
            }
            if (f->cob_id == CO_COB_SDO_TX + id)
                FUZZ_CHECK((sdo_asked >> k) & 1u, "%s: an SDO answer of node %u unasked", what,
                           id);
            if (f->cob_id == CO_COB_EMCY + id && !tpdo_can_id(f->cob_id))
                FUZZ_CHECK(f->len == 8u, "%s: EMCY of node %u with %u bytes", what, id, f->len);
        }
    }
    for (uint8_t k = 0; k < fw.n_axes; k++) {
        FUZZ_CHECK(valid_nmt_state(fw.can[k].nmt_state), "%s: node %u in NMT state 0x%02X", what,
                   k + 1, fw.can[k].nmt_state);
        FUZZ_CHECK(fw.can[k].drive.state <= CIA402_FAULT, "%s: node %u in 402 state %u", what,
                   k + 1, fw.can[k].drive.state);
    }
}

/* One frame in; the frames out checked (nothing reset, no SDO asked). */
static void frame(uint16_t cob_id, const uint8_t *data, uint8_t len, const char *what)
{
    hal_test_can_clear();
    fw_can_rx(&fw, cob_id, data, len);
    check_frames(0, 0, what);
}

static int node_index(uint8_t node)
{
    return node >= 1u && node <= fw.n_axes ? node - 1 : -1;
}

static uint8_t pick_node(fuzz_input_t *in)
{
    uint8_t sel = fuzz_take(in);
    return sel >= 0xF0u ? (uint8_t)(fuzz_take(in) & 0x7Fu) : (uint8_t)(1u + sel % 4u);
}

static void sdo(fuzz_input_t *in, uint8_t op)
{
    uint8_t node = pick_node(in);
    uint8_t r[8];
    uint8_t sel = fuzz_take(in);
    r[0] = sel < 0xE0u ? sdo_commands[sel % sizeof sdo_commands] : fuzz_take(in);
    sel = fuzz_take(in);
    if (sel < 0xF0u) {
        uint8_t o = fuzz_take(in);
        r[1] = (uint8_t)objects[o % N_OBJECTS].index;
        r[2] = (uint8_t)(objects[o % N_OBJECTS].index >> 8);
        r[3] = objects[o % N_OBJECTS].sub;
    } else {
        r[1] = fuzz_take(in);
        r[2] = fuzz_take(in);
        r[3] = fuzz_take(in);
    }
    for (int i = 4; i < 8; i++)
        r[i] = fuzz_take(in);
    uint8_t len = (op & 8u) ? (uint8_t)(fuzz_take(in) % 9u) : 8u;
    int k = node_index(node);
    uint8_t state = k >= 0 ? fw.can[k].nmt_state : CO_NMT_STOPPED;

    hal_test_can_clear();
    fw_can_rx(&fw, (uint16_t)(CO_COB_SDO_RX + node), r, len);
    check_frames(0, k >= 0 ? (uint8_t)(1u << k) : 0u, "an SDO request");

    int expect = k >= 0 && state != CO_NMT_STOPPED && len == 8u && (r[0] >> 5) != 4u;
    int count = 0;
    const hal_test_can_frame_t *answer = NULL;
    for (uint16_t i = 0; i < hal_test_can_len; i++) {
        if (hal_test_can[i].cob_id == CO_COB_SDO_TX + node) {
            count++;
            answer = &hal_test_can[i];
        }
    }
    FUZZ_CHECK(count == expect, "SDO 0x%02X %02X%02X.%u to node %u (NMT 0x%02X, %u bytes): %d "
               "answers, %d expected", r[0], r[2], r[1], r[3], node, state, len, count, expect);
    if (answer == NULL)
        return;
    FUZZ_CHECK(answer->len == 8u, "an SDO answer of %u bytes", answer->len);
    uint8_t scs = answer->data[0] >> 5;
    FUZZ_CHECK(scs <= 4u, "SDO answer command 0x%02X", answer->data[0]);
    uint8_t ccs = r[0] >> 5;
    if (ccs == 1u || ccs == 2u)
        FUZZ_CHECK(memcmp(answer->data + 1, r + 1, 3) == 0,
                   "the answer to %02X%02X.%u names %02X%02X.%u", r[2], r[1], r[3],
                   answer->data[2], answer->data[1], answer->data[3]);
    if (scs == 4u) {
        uint32_t code = le32(answer->data + 4);
        int known = 0;
        for (size_t i = 0; i < sizeof abort_codes / sizeof abort_codes[0]; i++)
            known |= code == abort_codes[i];
        FUZZ_CHECK(known, "SDO abort code 0x%08X", code);
    }
}

static void nmt(fuzz_input_t *in, uint8_t op)
{
    static const uint8_t commands[] = {CO_NMT_CS_START, CO_NMT_CS_STOP, CO_NMT_CS_PRE_OPERATIONAL,
                                       CO_NMT_CS_RESET_NODE, CO_NMT_CS_RESET_COMMUNICATION};
    uint8_t sel = fuzz_take(in);
    uint8_t f[8] = {sel < 0xE0u ? commands[sel % sizeof commands] : fuzz_take(in)};
    sel = fuzz_take(in);
    f[1] = sel < 0xF0u ? (uint8_t)(sel % 4u) : fuzz_take(in);
    uint8_t len = (op & 8u) ? (uint8_t)(fuzz_take(in) % 9u) : 2u;
    uint8_t expect[FW_MAX_AXES];
    uint8_t resets = 0;
    for (uint8_t k = 0; k < fw.n_axes; k++) {
        expect[k] = fw.can[k].nmt_state;
        if (len != 2u || (f[1] != 0u && f[1] != k + 1u))
            continue;
        switch (f[0]) {
        case CO_NMT_CS_START:
            expect[k] = CO_NMT_OPERATIONAL;
            break;
        case CO_NMT_CS_STOP:
            expect[k] = CO_NMT_STOPPED;
            break;
        case CO_NMT_CS_PRE_OPERATIONAL:
            expect[k] = CO_NMT_PRE_OPERATIONAL;
            break;
        case CO_NMT_CS_RESET_NODE:
        case CO_NMT_CS_RESET_COMMUNICATION:
            expect[k] = CO_NMT_PRE_OPERATIONAL;
            resets |= (uint8_t)(1u << k);
            break;
        default:
            break;
        }
    }
    hal_test_can_clear();
    fw_can_rx(&fw, CO_COB_NMT, f, len);
    check_frames(resets, 0, "an NMT command");
    for (uint8_t k = 0; k < fw.n_axes; k++) {
        FUZZ_CHECK(fw.can[k].nmt_state == expect[k],
                   "NMT %02X %02X (%u bytes): node %u in 0x%02X, not 0x%02X", f[0], f[1], len,
                   k + 1, fw.can[k].nmt_state, expect[k]);
        int bootups = 0;
        for (uint16_t i = 0; i < hal_test_can_len; i++)
            bootups += hal_test_can[i].cob_id == CO_COB_HEARTBEAT + k + 1u &&
                       hal_test_can[i].data[0] == CO_NMT_BOOTUP;
        FUZZ_CHECK(bootups == (int)((resets >> k) & 1u), "node %u: %d boot-ups after NMT %02X",
                   k + 1, bootups, f[0]);
    }
}

static void ticks(fuzz_input_t *in)
{
    unsigned n = 1u + fuzz_take(in);
    static const float dts[] = {0.001f, 0.001f, 0.001f, 0.001f, 0.0005f, 0.0025f, 0.02f, 7.0f};
    float dt_s = dts[fuzz_take(in) & 7u];
    for (unsigned i = 0; i < n; i++) {
        hal_test_can_clear();
        fw_control_tick(&fw, dt_s);
        check_frames(0, 0, "a tick");
        fuzz_check_pwm(&fw);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_input_t in = {data, size, 0};
    hal_test_reset();
    fw_init(&fw, (uint8_t)(1u + fuzz_take(&in) % FW_MAX_AXES));
    check_frames(0xFFu, 0, "power-on"); /* the boot-ups */
    uint8_t f[8];
    while (fuzz_left(&in)) {
        uint8_t op = fuzz_take(&in);
        switch (op & 7u) {
        case 0:
        case 1:
            sdo(&in, op);
            break;
        case 2:
            nmt(&in, op);
            break;
        case 3: {
            uint8_t len = (uint8_t)(fuzz_take(&in) % 3u);
            f[0] = fuzz_take(&in);
            f[1] = fuzz_take(&in);
            frame(CO_COB_SYNC, f, len, "a SYNC");
            break;
        }
        case 4: {
            uint8_t node = pick_node(&in);
            uint16_t cob = (uint16_t)(((op & 8u) ? CO_COB_RPDO2 : CO_COB_RPDO1) + node);
            uint8_t len = (uint8_t)(fuzz_take(&in) % 9u);
            for (int i = 0; i < 8; i++)
                f[i] = fuzz_take(&in);
            frame(cob, f, len, "an RPDO");
            break;
        }
        case 5: {
            uint8_t p = (uint8_t)(fuzz_take(&in) & 0x7Fu);
            f[0] = fuzz_take(&in);
            frame((uint16_t)(CO_COB_HEARTBEAT + p), f, (op & 8u) ? fuzz_take(&in) % 3u : 1u,
                  "a heartbeat");
            break;
        }
        case 6: {
            uint16_t cob = (uint16_t)(fuzz_take16(&in) & CO_COB_ID_MASK);
            uint8_t len = (uint8_t)(fuzz_take(&in) % 9u);
            for (int i = 0; i < 8; i++)
                f[i] = fuzz_take(&in);
            /* an SDO request or an NMT reset is the other operations' (their answers are asked) */
            if ((cob & ~(uint16_t)0x7Fu) == CO_COB_SDO_RX || cob == CO_COB_NMT)
                break;
            frame(cob, f, len, "a frame");
            break;
        }
        default:
            if (op & 8u)
                fuzz_encoder(&fw, &in);
            else
                ticks(&in);
            break;
        }
    }
    return 0;
}
