/* fuzz_dxl.c -- the Dynamixel slave as the host build runs it (fw.c: fw_uart_rx, the control
 * tick, the axes and their control tables) under arbitrary byte streams, with control ticks,
 * encoder edges and supply changes interleaved from the fuzzer's bytes.
 *
 * Input: byte 0 picks the number of axes (low nibble) and the X-series profiles they present
 * (high nibble, 0: hilbridge's own table on all; compat.h); then operations until the input ends
 * (fuzz_input.h):
 *   op & 7 = 0, 1, 6, 7  an instruction packet built from the input (tests/c/dxl_packet.c: stuffed,
 *                        valid CRC): ID, instruction, parameters; op & 8 splits it with ticks;
 *            2           raw bytes (garbage, partial and damaged packets)
 *            3           control ticks (1 ms mostly, some of other lengths)
 *            4           encoder edges on one axis (a walk in Gray code)
 *            5           a new supply voltage (the input voltage error)
 * Invariants (a broken one aborts):
 *   - no two axes share an ID (one of them would be unreachable);
 *   - the UART output is only whole status packets with a valid CRC (dxlp_parse), each from an ID
 *     an axis had (or 0xFE: a fast read's, on a board with a profile), with a protocol error number (0..7), and at most one status per axis for each
 *     packet framed (so what one received byte or tick sends is bounded, and hal_test's 4096-byte
 *     TX buffer never overflows);
 *   - a packet that reaches an empty receive buffer whole is consumed whole and answered as the
 *     e-manual says: unicast to an axis one status or none (Status Return Level), to no axis
 *     nothing; broadcast nothing except PING (every axis, ascending ID) and SYNC_READ/BULK_READ
 *     (each listed axis once, in the order listed), and FAST_SYNC_READ/FAST_BULK_READ one status
 *     (ID 0xFE) whose parts are the listed profile axes once each, in the order listed, with the
 *     length asked and the running CRC; a successful READ carries the bytes asked;
 *   - after every tick |PWM| <= PWM Limit (36) of its axis, and 0 with torque off.
 */
#include <string.h>

#include "compat.h"
#include "crc16.h"
#include "dxl_packet.h"
#include "xseries.h"
#include "fuzz_board.h"
#include "fuzz_input.h"
#include "fw.h"
#include "hal_test.h"

/* The longest status for a table of `size` bytes: header 4, ID, LEN 2, INST, ERROR, a
 * whole-table READ stuffed (one extra byte per FF FF FD, so at most a third more), CRC 2. */
#define STATUS_MAX_BYTES(size) (9u + (size) + (size) / 3u + 1u + 2u)
#define PACKET_MAX 600u

static fw_t fw;
static dxlp_status_t statuses[64];

static const uint8_t instructions[] = {
    DXL_INST_PING,      DXL_INST_READ,       DXL_INST_WRITE,      DXL_INST_REG_WRITE,
    DXL_INST_ACTION,    DXL_INST_FACTORY_RESET, DXL_INST_REBOOT,  DXL_INST_CLEAR,
    DXL_INST_SYNC_READ, DXL_INST_SYNC_WRITE, DXL_INST_BULK_READ,  DXL_INST_BULK_WRITE,
    DXL_INST_FAST_SYNC_READ, DXL_INST_FAST_BULK_READ,
};

typedef struct {
    uint8_t id[FW_MAX_AXES];
    uint8_t srl[FW_MAX_AXES];
    uint8_t profile[FW_MAX_AXES]; /* COMPAT_NATIVE or the X-series model the axis presents */
    uint32_t packets; /* the slave's count of packets it framed (CRC valid or not) */
} link_view_t;

static link_view_t view(void)
{
    link_view_t v;
    for (uint8_t k = 0; k < fw.n_axes; k++) {
        v.id[k] = fw.table[k].image[CT_ADDR_ID];
        v.srl[k] = fw.table[k].image[CT_ADDR_STATUS_RETURN_LEVEL];
        v.profile[k] = fw.table[k].profile;
    }
    v.packets = fw.dxl.packets + fw.dxl.crc_errors;
    return v;
}

static int axis_of(const link_view_t *v, uint8_t id)
{
    for (uint8_t k = 0; k < fw.n_axes; k++)
        if (v->id[k] == id)
            return k;
    return -1;
}

/* The e-manual's Status Return Level: 0 PING only, 1 PING and reads, 2 all. */
static int answers(uint8_t srl, uint8_t inst)
{
    if (inst == DXL_INST_PING || srl >= 2u)
        return 1;
    return srl == 1u &&
           (inst == DXL_INST_READ || inst == DXL_INST_SYNC_READ || inst == DXL_INST_BULK_READ ||
            inst == DXL_INST_FAST_SYNC_READ || inst == DXL_INST_FAST_BULK_READ);
}

static int has_profiles(void)
{
    for (uint8_t k = 0; k < fw.n_axes; k++)
        if (fw.table[k].profile != COMPAT_NATIVE)
            return 1;
    return 0;
}

/* The UART bytes since the last clear: whole, valid status packets from IDs some axis had
 * (before or after), protocol error numbers, at most one per axis for each packet the slave
 * framed meanwhile.  Their count. */
static int check_output(const link_view_t *before, const char *what)
{
    link_view_t after = view();
    uint32_t framed = after.packets - before->packets;
    FUZZ_CHECK(!hal_test_tx_overflow, "%s: TX overflow", what);
    uint32_t table = CT_SIZE; /* the longest table an axis has (a profile's reaches 662) */
    for (uint8_t k = 0; k < fw.n_axes; k++)
        if (fw.table[k].profile != COMPAT_NATIVE && xs_table_end(fw.table[k].profile) > table)
            table = xs_table_end(fw.table[k].profile);
    FUZZ_CHECK(hal_test_tx_len <= framed * fw.n_axes * STATUS_MAX_BYTES(table),
               "%s: %u bytes sent for %u packets to %u axes", what, hal_test_tx_len, framed,
               fw.n_axes);
    int n = dxlp_parse(hal_test_tx, hal_test_tx_len, statuses,
                       (int)(sizeof statuses / sizeof statuses[0]));
    FUZZ_CHECK(n >= 0, "%s: %u bytes that are not whole status packets", what, hal_test_tx_len);
    FUZZ_CHECK((uint32_t)n <= framed * fw.n_axes, "%s: %d statuses for %u packets to %u axes",
               what, n, framed, fw.n_axes);
    for (int i = 0; i < n; i++) {
        const dxlp_status_t *s = &statuses[i];
        /* a fast read's status: ID 0xFE, its first part's error where a status has its own */
        int fast = s->id == DXL_ID_BROADCAST && has_profiles();
        FUZZ_CHECK(fast || axis_of(before, s->id) >= 0 || axis_of(&after, s->id) >= 0,
                   "%s: a status from ID %u, no axis' ID", what, s->id);
        FUZZ_CHECK((s->error & 0x7Fu) <= DXL_ERR_ACCESS, "%s: error number %u", what,
                   s->error & 0x7Fu);
        FUZZ_CHECK(fast || (s->error & 0x7Fu ? s->n == 0 : 1),
                   "%s: an error status with %u params", what, s->n);
    }
    for (uint8_t k = 0; k < fw.n_axes; k++)
        for (uint8_t j = 0; j < k; j++)
            FUZZ_CHECK(after.id[j] != after.id[k], "%s: axes %u and %u both ID %u", what, j, k,
                       after.id[k]);
    return n;
}

static void rx_byte(uint8_t b)
{
    link_view_t before = view();
    hal_test_tx_clear();
    fw_uart_rx(&fw, b);
    check_output(&before, "a received byte");
}

static void ticks(fuzz_input_t *in)
{
    unsigned n = 1u + fuzz_take(in);
    uint8_t kind = fuzz_take(in);
    /* mostly the 1 kHz tick; some half, longer and very long ones (a stalled loop) */
    static const float dts[] = {0.001f, 0.001f, 0.001f, 0.001f, 0.0005f, 0.0025f, 0.02f, 7.0f};
    float dt_s = dts[kind & 7u];
    for (unsigned i = 0; i < n; i++) {
        link_view_t before = view();
        hal_test_tx_clear();
        fw_control_tick(&fw, dt_s);
        check_output(&before, "a tick"); /* an aged partial packet may run a packet behind it */
        fuzz_check_pwm(&fw);
    }
}

/* A fast read (p[0..n)) answered on an empty receive buffer with count statuses: one, ID 0xFE,
 * if a listed axis presents a profile and answers reads, else none; its parts (in hal_test_tx as
 * sent: the e-manual's fast reads stuff no bytes) are those axes at their first listing, each
 * ERR ID DATA[len asked] CRC, the CRC the running one of the packet so far. */
static void check_fast_read(const link_view_t *before, uint8_t inst, const uint8_t *p, uint16_t n,
                            int count)
{
    int bulk = inst == DXL_INST_FAST_BULK_READ;
    uint16_t entries = bulk ? (n != 0u && n % 5u == 0u ? n / 5u : 0u) : (n >= 5u ? n - 4u : 0u);
    uint32_t seen = 0, at = 8; /* header 4, ID, LEN 2, INST */
    int parts = 0;
    for (uint16_t i = 0; i < entries; i++) {
        const uint8_t *e = bulk ? p + 5u * i : p + 4u + i;
        int k = axis_of(before, e[0]);
        if (k < 0 || (seen >> k) & 1u || before->profile[k] == COMPAT_NATIVE ||
            !answers(before->srl[k], inst))
            continue;
        seen |= 1u << k;
        uint32_t len = bulk ? (uint32_t)(e[3] | e[4] << 8) : (uint32_t)(p[2] | p[3] << 8);
        if (len > xs_table_end(before->profile[k])) { /* beyond the whole table: unanswered */
            FUZZ_CHECK(count == 0, "fast read of %u bytes from ID %u answered", len, e[0]);
            return;
        }
        if (count != 1 || at + 4u + len > hal_test_tx_len)
            break; /* (the counts below fail) */
        FUZZ_CHECK((hal_test_tx[at] & 0x7Fu) <= DXL_ERR_ACCESS, "fast read: error number %u",
                   hal_test_tx[at] & 0x7Fu);
        FUZZ_CHECK(hal_test_tx[at + 1u] == e[0], "fast read part %d from ID %u, not %u", parts,
                   hal_test_tx[at + 1u], e[0]);
        uint16_t crc = crc16_update(0, hal_test_tx, (uint16_t)(at + 2u + len));
        FUZZ_CHECK((hal_test_tx[at + 2u + len] | hal_test_tx[at + 3u + len] << 8) == crc,
                   "fast read part %d: not the running CRC", parts);
        at += 4u + len;
        parts++;
    }
    FUZZ_CHECK(count == (parts > 0), "fast read 0x%02X: %d statuses for %d parts", inst, count,
               parts);
    FUZZ_CHECK(count == 0 || at == hal_test_tx_len, "fast read: %u bytes, its %d parts end at %u",
               hal_test_tx_len, parts, at);
}

/* What the e-manual says a whole, valid packet (id, inst, p[0..n)) gets, sent to an empty receive
 * buffer (before: the IDs and Status Return Levels as it arrived). */
static void check_answer(const link_view_t *before, uint8_t id, uint8_t inst, const uint8_t *p,
                         uint16_t n, int count)
{
    FUZZ_CHECK(fw.dxl.len == 0, "a whole packet left %u bytes in the receive buffer",
               fw.dxl.len);
    if (id == DXL_ID_BROADCAST) {
        int expect = 0;
        uint8_t listed[FW_MAX_AXES]; /* the answering axes in the order listed, each once */
        if (inst == DXL_INST_PING) { /* every axis, in ascending ID order */
            for (uint8_t k = 0; k < fw.n_axes; k++) {
                int at = expect++;
                for (; at > 0 && listed[at - 1] > before->id[k]; at--)
                    listed[at] = listed[at - 1];
                listed[at] = before->id[k];
            }
        } else if ((inst == DXL_INST_SYNC_READ && n >= 5u) ||
                   (inst == DXL_INST_BULK_READ && n > 0u && n % 5u == 0u)) {
            uint16_t first = inst == DXL_INST_SYNC_READ ? 4u : 0u;
            uint16_t stride = inst == DXL_INST_SYNC_READ ? 1u : 5u;
            for (uint16_t i = first; i < n; i = (uint16_t)(i + stride)) {
                int k = axis_of(before, p[i]);
                int seen = 0;
                for (int j = 0; j < expect; j++)
                    seen |= listed[j] == p[i];
                if (k >= 0 && !seen && answers(before->srl[k], inst))
                    listed[expect++] = p[i];
            }
        }
        if (inst == DXL_INST_FAST_SYNC_READ || inst == DXL_INST_FAST_BULK_READ) {
            check_fast_read(before, inst, p, n, count);
            return;
        }
        FUZZ_CHECK(count == expect, "broadcast instruction 0x%02X: %d statuses, %d axes answer",
                   inst, count, expect);
        for (int i = 0; i < count; i++)
            FUZZ_CHECK(statuses[i].id == listed[i], "broadcast 0x%02X: status %d from ID %u, not %u",
                       inst, i, statuses[i].id, listed[i]);
        return;
    }
    int k = axis_of(before, id);
    int expect = k >= 0 && answers(before->srl[k], inst);
    FUZZ_CHECK(count == expect, "instruction 0x%02X to ID %u: %d statuses, %d expected", inst, id,
               count, expect);
    if (count == 1) {
        FUZZ_CHECK(statuses[0].id == id, "the status of ID %u carries ID %u", id, statuses[0].id);
        if (inst == DXL_INST_READ && n == 4u && (statuses[0].error & 0x7Fu) == 0u)
            FUZZ_CHECK(statuses[0].n == (uint16_t)(p[2] | p[3] << 8),
                       "READ of %u bytes answered with %u", p[2] | p[3] << 8, statuses[0].n);
        if (inst == DXL_INST_PING && (statuses[0].error & 0x7Fu) == 0u)
            FUZZ_CHECK(statuses[0].n == 3u, "PING answered with %u params", statuses[0].n);
    }
}

static void packet(fuzz_input_t *in, uint8_t op)
{
    link_view_t before = view();
    uint8_t sel = fuzz_take(in);
    uint8_t id = sel >= 0xC0u       ? fuzz_take(in)
                 : sel % 4u == 3u   ? DXL_ID_BROADCAST
                                    : before.id[(sel % 4u) % fw.n_axes];
    sel = fuzz_take(in);
    uint8_t inst = sel >= 0xE0u ? fuzz_take(in)
                                : instructions[sel % (sizeof instructions / sizeof instructions[0])];
    uint16_t n = fuzz_take(in);
    uint8_t params[256];
    for (uint16_t i = 0; i < n; i++)
        params[i] = fuzz_take(in);
    static uint8_t bytes[PACKET_MAX];
    uint16_t total = dxlp_build(bytes, id, inst, params, n);
    uint16_t split = (op & 8u) ? (uint16_t)(fuzz_take(in) % total) : total;
    int clean = fw.dxl.len == 0 && split == total && total <= DXL_RX_BUF &&
                (id <= DXL_ID_MAX || id == DXL_ID_BROADCAST);
    int count = 0;
    for (uint16_t i = 0; i < total; i++) {
        if (i == split)
            ticks(in);
        link_view_t at = view();
        hal_test_tx_clear();
        fw_uart_rx(&fw, bytes[i]);
        int c = check_output(&at, "a packet's byte");
        if (clean && c > 0) {
            FUZZ_CHECK(i + 1u == total, "a status before the packet's last byte (%u of %u)", i,
                       total);
            count = c;
        }
    }
    if (clean)
        check_answer(&before, id, inst, params, n, count);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_input_t in = {data, size, 0};
    hal_test_reset();
    uint8_t board = fuzz_take(&in);
    uint8_t axes = (uint8_t)(1u + (board & 15u) % FW_MAX_AXES);
    for (uint8_t k = 0; board >> 4 && k < axes; k++) { /* mixed, as per-ID --model makes them */
        compat_config_t c = {(uint8_t)(((board >> 4) + k) % COMPAT_COUNT), 2048.0f * (1 + k)};
        compat_config_encode(&c, hal_test_eeprom + COMPAT_CONFIG_ADDR + k * COMPAT_CONFIG_STRIDE);
    }
    fw_init(&fw, axes);
    while (fuzz_left(&in)) {
        uint8_t op = fuzz_take(&in);
        switch (op & 7u) {
        case 2: {
            unsigned n = 1u + fuzz_take(&in);
            for (unsigned i = 0; i < n; i++)
                rx_byte(fuzz_take(&in));
            break;
        }
        case 3:
            ticks(&in);
            break;
        case 4:
            fuzz_encoder(&fw, &in);
            break;
        case 5:
            hal_test_voltage_dV = fuzz_take16(&in);
            break;
        default:
            packet(&in, op);
            break;
        }
    }
    return 0;
}
