/* dxl_slave.c -- Dynamixel Protocol 2.0 slave: framing, resynchronisation, instructions, status.
 * The rules are listed in dxl_slave.h; the write rules and error codes in control_table.h.
 */
#include "dxl_slave.h"

#include <stdbool.h>
#include <string.h>

#include "crc16.h"
#include "hal.h"
#include "xseries.h"

/* A packet's bytes: FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM... | CRC_L CRC_H, where LEN
 * counts INST, the (stuffed) parameters and the CRC; a status packet's INST is followed by its
 * ERROR byte, then its parameters. */
#define DXL_AT_ID 4u
#define DXL_AT_LEN 5u
#define DXL_AT_INST 7u
#define DXL_AT_PARAM 8u
#define DXL_HEADER_SIZE DXL_AT_INST /* FF FF FD 00 ID LEN_L LEN_H: LEN counts from there */
#define DXL_CRC_SIZE 2u
#define DXL_LEN_MIN (1u + DXL_CRC_SIZE) /* INST and the CRC */
/* FF FF FD inside a packet is followed by this extra byte (byte stuffing) */
#define DXL_STUFFING 0xFDu

static const uint8_t dxl_header[4] = {0xFF, 0xFF, 0xFD, 0x00};

/* The table's refusals (control_table.h) are numbered as the status packet's error numbers of the
 * same meaning: the slave reports them as they are (dxl_error). */
typedef char dxl_ct_errors_alike[(CT_OK == DXL_ERR_NONE &&
                                  CT_ERR_DATA_RANGE == DXL_ERR_DATA_RANGE &&
                                  CT_ERR_DATA_LENGTH == DXL_ERR_DATA_LENGTH &&
                                  CT_ERR_DATA_LIMIT == DXL_ERR_DATA_LIMIT &&
                                  CT_ERR_ACCESS == DXL_ERR_ACCESS)
                                     ? 1
                                     : -1];

static uint8_t dxl_error(ct_err_t err)
{
    return err;
}

void dxl_slave_init(dxl_slave_t *s)
{
    memset(s, 0, sizeof *s);
}

/* ---- transmit ---------------------------------------------------------------------------- */

/* Status bytes go out through a small chunk buffer, so a long READ needs no packet-sized copy. */
typedef struct {
    uint8_t buf[32];
    uint8_t n;
    uint16_t crc;
} dxl_tx_t;

static void tx_flush(dxl_tx_t *tx)
{
    tx->crc = crc16_update(tx->crc, tx->buf, tx->n);
    hal_uart_write(tx->buf, tx->n);
    tx->n = 0;
}

static void tx_byte(dxl_tx_t *tx, uint8_t b)
{
    tx->buf[tx->n++] = b;
    if (tx->n == sizeof tx->buf)
        tx_flush(tx);
}

/* Where a status packet's parameters come from: an array, or t's table from addr on
 * (ct_read_byte: a profile's table reaches beyond its image). */
typedef struct {
    const uint8_t *params;
    const ct_t *t;
    uint16_t addr;
} dxl_src_t;

/* Byte j of the unstuffed status body INST ERROR PARAM... */
static uint8_t body_byte(uint8_t error, const dxl_src_t *src, uint16_t j)
{
    if (j < 2u)
        return j == 0 ? DXL_INST_STATUS : error;
    return src->params ? src->params[j - 2u] : ct_read_byte(src->t, (uint16_t)(src->addr + j - 2u));
}

static bool ends_ff_ff_fd(uint8_t b2, uint8_t b1, uint8_t b0)
{
    return b2 == 0xFF && b1 == 0xFF && b0 == DXL_STUFFING;
}

static void send_status_from(uint8_t id, uint8_t error, const dxl_src_t *src, uint16_t n)
{
    /* Stuffing: after every FF FF FD of the body one extra FD; LEN counts them. */
    uint16_t body = (uint16_t)(n + 2u);
    uint16_t extra = 0;
    for (uint16_t j = 2; j < body; j++) {
        uint8_t b2 = body_byte(error, src, (uint16_t)(j - 2u));
        uint8_t b1 = body_byte(error, src, (uint16_t)(j - 1u));
        if (ends_ff_ff_fd(b2, b1, body_byte(error, src, j)))
            extra++;
    }
    uint16_t len = (uint16_t)(body + extra + DXL_CRC_SIZE);
    dxl_tx_t tx = {.n = 0, .crc = 0};
    for (uint8_t i = 0; i < sizeof dxl_header; i++)
        tx_byte(&tx, dxl_header[i]);
    tx_byte(&tx, id);
    tx_byte(&tx, (uint8_t)len);
    tx_byte(&tx, (uint8_t)(len >> 8));
    uint8_t b2 = 0, b1 = 0;
    for (uint16_t j = 0; j < body; j++) {
        uint8_t b0 = body_byte(error, src, j);
        tx_byte(&tx, b0);
        if (j >= 2u && ends_ff_ff_fd(b2, b1, b0))
            tx_byte(&tx, DXL_STUFFING);
        b2 = b1;
        b1 = b0;
    }
    if (tx.n > sizeof tx.buf - DXL_CRC_SIZE)
        tx_flush(&tx);
    tx.crc = crc16_update(tx.crc, tx.buf, tx.n);
    tx.buf[tx.n++] = (uint8_t)tx.crc;
    tx.buf[tx.n++] = (uint8_t)(tx.crc >> 8);
    hal_uart_write(tx.buf, tx.n);
}

void dxl_send_status(uint8_t id, uint8_t error, const uint8_t *params, uint16_t n)
{
    dxl_src_t src = {.params = params, .t = NULL, .addr = 0};
    send_status_from(id, error, &src, n);
}

#ifndef FW_NO_PROFILES
/* The CRC of everything the chunk buffer has seen so far. */
static uint16_t tx_crc_now(const dxl_tx_t *tx)
{
    return crc16_update(tx->crc, tx->buf, tx->n);
}
#endif

/* ---- axes by ID -------------------------------------------------------------------------- */

/* The axis answering to id (the lowest index if several share it), or -1. */
static int find_axis(const dxl_device_t *dev, uint8_t id)
{
    for (uint8_t k = 0; k < dev->n_axes; k++) {
        if (dev->table[k].image[CT_ADDR_ID] == id)
            return k;
    }
    return -1;
}

/* The axis listed at this place of a SYNC_READ / BULK_READ if this is its first place in the
 * list, else -1: an ID listed again gets no second status (a list of one ID 250 times would ask
 * 250 statuses of one packet, more than a TX buffer holds and, on the AVR, the loop stalled
 * while they drain).  answered: bit k for axis k, 0 before the list's first place. */
static int first_listing(const dxl_device_t *dev, uint8_t id, uint32_t *answered)
{
    int k = find_axis(dev, id);
    if (k < 0 || (*answered & (1ul << k)) != 0u)
        return -1;
    *answered |= 1ul << k;
    return k;
}

/* Status Return Level (68): 0 PING only, 1 PING and reads, 2 every instruction. */
static bool answers(const dxl_device_t *dev, uint8_t k, uint8_t inst)
{
    uint8_t srl = dev->table[k].image[CT_ADDR_STATUS_RETURN_LEVEL];
    if (inst == DXL_INST_PING || srl >= 2u)
        return true;
    return srl == 1u && (inst == DXL_INST_READ || inst == DXL_INST_SYNC_READ ||
                         inst == DXL_INST_BULK_READ || inst == DXL_INST_FAST_SYNC_READ ||
                         inst == DXL_INST_FAST_BULK_READ);
}

static uint8_t with_alert(const dxl_device_t *dev, uint8_t k, uint8_t err)
{
    return dev->table[k].image[CT_ADDR_HARDWARE_ERROR_STATUS] != 0 ? (uint8_t)(err | DXL_ERR_ALERT)
                                                              : err;
}

/* Return Delay Time (9) of axis k before its status (x 2 us; the board holds the reply). */
static void reply_delay(const dxl_device_t *dev, uint8_t k)
{
    hal_uart_reply_delay_us(2u * dev->table[k].image[CT_ADDR_RETURN_DELAY_TIME]);
}

static void send_ping_status(const dxl_device_t *dev, uint8_t k)
{
    reply_delay(dev, k);
    const uint8_t *im = dev->table[k].image;
    uint8_t p[3] = {im[CT_ADDR_MODEL_NUMBER], im[CT_ADDR_MODEL_NUMBER + 1],
                    im[CT_ADDR_FIRMWARE_VERSION]};
    dxl_send_status(im[CT_ADDR_ID], with_alert(dev, k, DXL_ERR_NONE), p, sizeof p);
}

/* A read's status: the data, or the error and no data. */
static void send_read_status(const dxl_device_t *dev, uint8_t k, uint16_t addr, uint16_t len)
{
    const ct_t *t = &dev->table[k];
    uint8_t err = dxl_error(ct_read_check_of(t, addr, len));
    reply_delay(dev, k);
    /* bytes beyond the image (a profile's) come through ct_read_byte */
    dxl_src_t src = {.params = (uint32_t)addr + len <= CT_SIZE ? t->image + addr : NULL,
                     .t = t,
                     .addr = addr};
    send_status_from(t->image[CT_ADDR_ID], with_alert(dev, k, err), &src,
                     err == DXL_ERR_NONE ? len : 0u);
}

/* Status with no parameters. */
static void send_plain_status(const dxl_device_t *dev, uint8_t k, uint8_t id, uint8_t err)
{
    reply_delay(dev, k);
    dxl_send_status(id, with_alert(dev, k, err), NULL, 0);
}

/* ---- writes ------------------------------------------------------------------------------ */

/* The table's rules plus one the table cannot see: an ID another axis of this board has would
 * make one of them unreachable. */
static ct_err_t check_run(const dxl_device_t *dev, uint8_t k, uint16_t addr, const uint8_t *data,
                          uint16_t len)
{
    ct_err_t err = ct_check_write(&dev->table[k], addr, data, len);
    if (err == CT_OK && ct_range_touches(addr, len, CT_ADDR_ID, CT_LEN_ID)) {
        uint8_t id = data[CT_ADDR_ID - addr];
        for (uint8_t j = 0; j < dev->n_axes; j++) {
            if (j != k && dev->table[j].image[CT_ADDR_ID] == id)
                return CT_ERR_DATA_RANGE;
        }
    }
    return err;
}

/* What is done to each run of a write. */
typedef enum { RUN_CHECK, RUN_STORE, RUN_WRITTEN } run_op_t;

static ct_err_t run(const dxl_device_t *dev, uint8_t k, run_op_t op, uint16_t addr,
                    const uint8_t *data, uint16_t len)
{
    switch (op) {
    case RUN_CHECK:
        return check_run(dev, k, addr, data, len);
    case RUN_STORE:
        ct_store(&dev->table[k], addr, data, len);
        return CT_OK;
    case RUN_WRITTEN:
    default:
        dev->hooks->written(dev->ctx, k, addr, len);
        return CT_OK;
    }
}

#ifndef FW_NO_PROFILES
/* The address byte addr of t stands for: Indirect Data's target, else itself. */
static uint16_t target_of(const ct_t *t, uint16_t addr)
{
    uint16_t target;
    return xs_indirect_target(t, addr, &target) ? target : addr;
}
#endif

/* A write as the table takes it: one run, or (a profile's write touching Indirect Data) the runs
 * of consecutive targets, each with its own item rules; op on each, the first refusal ends it.
 * A write of an Indirect Address and Indirect Data together is refused (Data Range): which
 * mapping would the data take? */
static ct_err_t for_runs(const dxl_device_t *dev, uint8_t k, run_op_t op, uint16_t addr,
                         const uint8_t *data, uint16_t len)
{
#ifndef FW_NO_PROFILES
    const ct_t *t = &dev->table[k];
    if (xs_active(t) && len != 0u && xs_touches_indirect_data(t, addr, len)) {
        if (xs_touches_indirect_address(t, addr, len))
            return CT_ERR_DATA_RANGE;
        for (uint16_t i = 0; i < len;) {
            uint16_t first = target_of(t, (uint16_t)(addr + i)), j = (uint16_t)(i + 1u);
            while (j < len && target_of(t, (uint16_t)(addr + j)) == (uint16_t)(first + j - i))
                j++;
            ct_err_t err = run(dev, k, op, first, data + i, (uint16_t)(j - i));
            if (err != CT_OK)
                return err;
            i = j;
        }
        return CT_OK;
    }
#endif
    return run(dev, k, op, addr, data, len);
}

static ct_err_t check_axis_write(const dxl_device_t *dev, uint8_t k, uint16_t addr,
                                 const uint8_t *data, uint16_t len)
{
    return for_runs(dev, k, RUN_CHECK, addr, data, len);
}

/* The write, stored if the rules let it through: the status packet's error. */
static uint8_t write_axis(const dxl_device_t *dev, uint8_t k, uint16_t addr, const uint8_t *data,
                          uint16_t len)
{
    ct_err_t err = check_axis_write(dev, k, addr, data, len);
    if (err == CT_OK)
        for_runs(dev, k, RUN_STORE, addr, data, len);
    return dxl_error(err);
}

/* A stored write applied to the axis (the hook per run). */
static void written(const dxl_device_t *dev, uint8_t k, uint16_t addr, const uint8_t *data,
                    uint16_t len)
{
    for_runs(dev, k, RUN_WRITTEN, addr, data, len);
}

static uint8_t reg_write(const dxl_device_t *dev, uint8_t k, uint16_t addr, const uint8_t *data,
                         uint16_t len)
{
    uint8_t err = dxl_error(check_axis_write(dev, k, addr, data, len));
    if (err == DXL_ERR_NONE && len > CT_REG_MAX)
        err = DXL_ERR_RESULT_FAIL; /* passes the rules, but more than reg_data holds */
    if (err == DXL_ERR_NONE) {
        ct_t *t = &dev->table[k];
        t->reg_addr = addr;
        t->reg_len = (uint8_t)len;
        memcpy(t->reg_data, data, len);
        t->image[CT_ADDR_REGISTERED_INSTRUCTION] = 1;
    }
    return err;
}

/* ACTION: run the registered write (re-checked: the table may have changed since). */
static uint8_t action(const dxl_device_t *dev, uint8_t k)
{
    ct_t *t = &dev->table[k];
    if (t->image[CT_ADDR_REGISTERED_INSTRUCTION] == 0)
        return DXL_ERR_INSTRUCTION;
    t->image[CT_ADDR_REGISTERED_INSTRUCTION] = 0;
    return write_axis(dev, k, t->reg_addr, t->reg_data, t->reg_len);
}

/* CLEAR's parameters: 0x01 (multi-turn) and the fixed 0x44 0x58 0x4C 0x22. */
static const uint8_t dxl_clear_params[XS_CLEAR_LEN] = {0x01, 0x44, 0x58, 0x4C, 0x22};

/* Whether axis k can take CLEAR now: the status packet's error.  Only a profile has it; the
 * X series answers Result Fail while the axis moves. */
static uint8_t clear_error(const dxl_device_t *dev, uint8_t k, const uint8_t *p, uint16_t n)
{
    const ct_t *t = &dev->table[k];
    if (!xs_active(t) || dev->hooks->clear == NULL)
        return DXL_ERR_INSTRUCTION;
    if (n != XS_CLEAR_LEN)
        return DXL_ERR_DATA_LENGTH;
    if (memcmp(p, dxl_clear_params, XS_CLEAR_LEN) != 0)
        return DXL_ERR_DATA_RANGE;
    if (t->image[CT_ADDR_MOVING] != 0u ||
        (t->image[CT_ADDR_MOVING_STATUS] & AXIS_MOVING_STATUS_PROFILE_ONGOING) != 0u)
        return DXL_ERR_RESULT_FAIL;
    return DXL_ERR_NONE;
}

static uint16_t le16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static bool valid_reset_option(uint8_t option)
{
    return option == CT_RESET_ALL || option == CT_RESET_KEEP_ID || option == CT_RESET_KEEP_ID_BAUD;
}

/* A Reset All gives axis k its factory ID (ct_factory_defaults): refused, as a WRITE of that ID
 * is (check_axis_write), when another axis of the board has it. */
static bool reset_id_taken(const dxl_device_t *dev, uint8_t k, uint8_t option)
{
    if (option != CT_RESET_ALL)
        return false;
    uint8_t id = (uint8_t)(CT_DEFAULT_ID + k);
    for (uint8_t j = 0; j < dev->n_axes; j++) {
        if (j != k && dev->table[j].image[CT_ADDR_ID] == id)
            return true;
    }
    return false;
}

/* ---- instructions ------------------------------------------------------------------------ */

/* Axis k answers to id as its Secondary ID (a profile's; no status, RAM writes only). */
static bool secondary_of(const dxl_device_t *dev, uint8_t k, uint8_t id)
{
#ifndef FW_NO_PROFILES
    const ct_t *t = &dev->table[k];
    return xs_active(t) && id < XS_SECONDARY_ID_OFF && t->image[XS_ADDR_SECONDARY_ID] == id &&
           t->image[CT_ADDR_ID] != id;
#else
    (void)dev;
    (void)k;
    (void)id;
    return false;
#endif
}

/* An instruction for axis k alone; primary: sent to its ID (else its Secondary ID: no status,
 * and the EEPROM area stays as it is). */
static void execute_unicast(const dxl_device_t *dev, uint8_t k, uint8_t inst, const uint8_t *p,
                            uint16_t n, bool primary)
{
    const face_hooks_t *h = dev->hooks;
    uint8_t id = dev->table[k].image[CT_ADDR_ID]; /* the status carries the ID it was sent to */
    bool reply = primary && answers(dev, k, inst); /* Status Return Level as the packet came */
    uint8_t err = DXL_ERR_NONE;
    /* what to do once the status is queued */
    enum { AFTER_NOTHING, AFTER_WRITTEN, AFTER_REBOOT, AFTER_RESET, AFTER_CLEAR } after =
        AFTER_NOTHING;
    uint16_t addr = 0, len = 0;
    const uint8_t *data = NULL;
    switch (inst) {
    case DXL_INST_PING:
        if (n != 0) {
            err = DXL_ERR_DATA_LENGTH;
            break;
        }
        if (primary)
            send_ping_status(dev, k);
        return;
    case DXL_INST_READ:
        if (n != 4) {
            err = DXL_ERR_DATA_LENGTH;
            break;
        }
        if (reply)
            send_read_status(dev, k, le16(p), le16(p + 2));
        return;
    case DXL_INST_WRITE:
    case DXL_INST_REG_WRITE:
        if (n < 3) {
            err = DXL_ERR_DATA_LENGTH;
            break;
        }
        addr = le16(p);
        len = (uint16_t)(n - 2u);
        data = p + 2;
        if (!primary && addr < CT_EEPROM_SIZE)
            err = DXL_ERR_ACCESS;
        else if (inst == DXL_INST_WRITE) {
            err = write_axis(dev, k, addr, data, len);
            after = AFTER_WRITTEN;
        } else {
            err = reg_write(dev, k, addr, data, len);
        }
        break;
    case DXL_INST_ACTION:
        if (n != 0) {
            err = DXL_ERR_DATA_LENGTH;
            break;
        }
        err = action(dev, k);
        addr = dev->table[k].reg_addr;
        len = dev->table[k].reg_len;
        data = dev->table[k].reg_data;
        after = AFTER_WRITTEN;
        break;
    case DXL_INST_REBOOT:
        err = n != 0 ? DXL_ERR_DATA_LENGTH : DXL_ERR_NONE;
        after = AFTER_REBOOT;
        break;
    case DXL_INST_FACTORY_RESET:
        err = n != 1                     ? DXL_ERR_DATA_LENGTH
              : !valid_reset_option(p[0]) ? DXL_ERR_DATA_RANGE
              : !primary                  ? DXL_ERR_ACCESS
              : reset_id_taken(dev, k, p[0]) ? DXL_ERR_DATA_RANGE
                                          : DXL_ERR_NONE;
        after = AFTER_RESET;
        break;
    case DXL_INST_CLEAR:
        err = clear_error(dev, k, p, n);
        after = AFTER_CLEAR;
        break;
    default:
        /* the fast reads, unknown codes; SYNC/BULK are broadcast-only instructions */
        err = DXL_ERR_INSTRUCTION;
        break;
    }
    if (reply)
        send_plain_status(dev, k, id, err);
    if (err != DXL_ERR_NONE)
        return;
    switch (after) {
    case AFTER_WRITTEN:
        written(dev, k, addr, data, len);
        break;
    case AFTER_REBOOT:
        h->reboot(dev->ctx, k);
        break;
    case AFTER_RESET:
        h->factory_reset(dev->ctx, k, p[0]);
        break;
    case AFTER_CLEAR:
        h->clear(dev->ctx, k);
        break;
    case AFTER_NOTHING:
        break;
    }
}

/* A read list's instruction lists (addr16 len16 id) per device, else (addr16 len16 id...). */
static bool bulk_list(uint8_t inst)
{
    return inst == DXL_INST_BULK_READ || inst == DXL_INST_FAST_BULK_READ;
}

/* The entries of a SYNC / BULK read list of n parameter bytes (the fast reads' alike); 0 if it
 * does not parse. */
static uint16_t read_list_entries(uint8_t inst, uint16_t n)
{
    if (bulk_list(inst))
        return n != 0u && n % 5u == 0u ? (uint16_t)(n / 5u) : 0u;
    return n >= 5u ? (uint16_t)(n - 4u) : 0u;
}

/* Entry i of a read list: the axis, if it is ours, listed here for the first time (first_listing)
 * and answers reads, and what it is to read; else -1. */
static int read_entry(const dxl_device_t *dev, uint8_t inst, const uint8_t *p, uint16_t i,
                      uint32_t *answered, uint16_t *addr, uint16_t *len)
{
    bool bulk = bulk_list(inst);
    const uint8_t *e = bulk ? p + 5u * i : p + 4u + i;
    int k = first_listing(dev, e[0], answered);
    if (k < 0 || !answers(dev, (uint8_t)k, inst))
        return -1;
    *addr = bulk ? le16(e + 1) : le16(p);
    *len = bulk ? le16(e + 3) : le16(p + 2);
    return k;
}

#ifndef FW_NO_PROFILES
/* Entry i of a fast read's list (read_entry): only an axis that presents a profile takes part. */
static int fast_entry(const dxl_device_t *dev, uint8_t inst, const uint8_t *p, uint16_t i,
                      uint32_t *answered, uint16_t *addr, uint16_t *len)
{
    int k = read_entry(dev, inst, p, i, answered, addr, len);
    return k >= 0 && xs_active(&dev->table[k]) ? k : -1;
}

/* FAST SYNC READ / FAST BULK READ: one status packet (ID 0xFE) for all listed axes, as if the
 * chain's devices each appended their part: ERR ID DATA CRC per axis, each CRC the running one of
 * the packet so far (so the last is the packet's), no byte stuffing (e-manual, protocol 2.0).  A
 * read refused (range, length) keeps its place: its error and zeros.  IDs not ours are left out,
 * and an ID listed again has its part at its first place only, as SYNC/BULK_READ answer it once;
 * a part longer than its axis' whole table leaves the request unanswered. */
static void send_fast_read(const dxl_device_t *dev, uint8_t inst, const uint8_t *p, uint16_t n)
{
    uint16_t count = read_list_entries(inst, n);
    uint32_t total = 1; /* LEN: INST, then the parts (the last part's CRC is the packet's) */
    int first = -1;
    uint16_t addr, len;
    uint32_t answered = 0;
    for (uint16_t i = 0; i < count; i++) {
        int k = fast_entry(dev, inst, p, i, &answered, &addr, &len);
        if (k >= 0 && len > xs_table_end(dev->table[k].profile))
            return; /* more than the whole table: a request no client makes (its zeros would
                     * be up to 64 KB), ignored as one that does not parse */
        if (k >= 0) {
            total += len + 4u;
            first = first < 0 ? k : first;
        }
    }
    if (first < 0 || total + DXL_HEADER_SIZE > 0xFFFFu)
        return;
    reply_delay(dev, (uint8_t)first);
    dxl_tx_t tx = {.n = 0, .crc = 0};
    for (uint8_t i = 0; i < sizeof dxl_header; i++)
        tx_byte(&tx, dxl_header[i]);
    tx_byte(&tx, DXL_ID_BROADCAST);
    tx_byte(&tx, (uint8_t)total);
    tx_byte(&tx, (uint8_t)(total >> 8));
    tx_byte(&tx, DXL_INST_STATUS);
    answered = 0;
    for (uint16_t i = 0; i < count; i++) {
        int k = fast_entry(dev, inst, p, i, &answered, &addr, &len);
        if (k < 0)
            continue;
        const ct_t *t = &dev->table[k];
        uint8_t err = dxl_error(ct_read_check_of(t, addr, len));
        tx_byte(&tx, with_alert(dev, (uint8_t)k, err));
        tx_byte(&tx, t->image[CT_ADDR_ID]);
        for (uint16_t j = 0; j < len; j++)
            tx_byte(&tx, err == DXL_ERR_NONE ? ct_read_byte(t, (uint16_t)(addr + j)) : 0u);
        uint16_t crc = tx_crc_now(&tx);
        tx_byte(&tx, (uint8_t)crc);
        tx_byte(&tx, (uint8_t)(crc >> 8));
    }
    tx_flush(&tx);
}
#endif

/* Broadcast: no status, except PING (every axis, ascending ID) and the SYNC/BULK reads. Packets
 * whose parameters do not parse are ignored (there is nobody to tell). */
static void execute_broadcast(const dxl_device_t *dev, uint8_t inst, const uint8_t *p, uint16_t n)
{
    const face_hooks_t *h = dev->hooks;
    switch (inst) {
    case DXL_INST_PING:
        for (uint16_t id = 0; id <= DXL_ID_MAX; id++) {
            for (uint8_t k = 0; k < dev->n_axes; k++) {
                if (dev->table[k].image[CT_ADDR_ID] == id)
                    send_ping_status(dev, k);
            }
        }
        break;
    case DXL_INST_WRITE:
        if (n < 3)
            break;
        for (uint8_t k = 0; k < dev->n_axes; k++) {
            if (write_axis(dev, k, le16(p), p + 2, (uint16_t)(n - 2u)) == DXL_ERR_NONE)
                written(dev, k, le16(p), p + 2, (uint16_t)(n - 2u));
        }
        break;
    case DXL_INST_REG_WRITE:
        if (n < 3)
            break;
        for (uint8_t k = 0; k < dev->n_axes; k++)
            reg_write(dev, k, le16(p), p + 2, (uint16_t)(n - 2u));
        break;
    case DXL_INST_ACTION:
        if (n != 0)
            break;
        for (uint8_t k = 0; k < dev->n_axes; k++) {
            const ct_t *t = &dev->table[k];
            if (t->image[CT_ADDR_REGISTERED_INSTRUCTION] != 0 && action(dev, k) == DXL_ERR_NONE)
                written(dev, k, t->reg_addr, t->reg_data, t->reg_len);
        }
        break;
    case DXL_INST_REBOOT:
        if (n != 0)
            break;
        for (uint8_t k = 0; k < dev->n_axes; k++)
            h->reboot(dev->ctx, k);
        break;
    case DXL_INST_FACTORY_RESET:
        /* a broadcast Reset All is ignored, as on X-series firmware >= 42: it would give every
         * device on the bus the same ID */
        if (n != 1 || !valid_reset_option(p[0]) || p[0] == CT_RESET_ALL)
            break;
        for (uint8_t k = 0; k < dev->n_axes; k++)
            h->factory_reset(dev->ctx, k, p[0]);
        break;
    case DXL_INST_CLEAR:
        for (uint8_t k = 0; k < dev->n_axes; k++) {
            if (clear_error(dev, k, p, n) == DXL_ERR_NONE)
                h->clear(dev->ctx, k);
        }
        break;
    case DXL_INST_SYNC_READ:
    case DXL_INST_BULK_READ: {
        /* addr16 len16 id... / (id addr16 len16) per device */
        uint32_t answered = 0;
        uint16_t addr, len;
        for (uint16_t i = 0; i < read_list_entries(inst, n); i++) {
            int k = read_entry(dev, inst, p, i, &answered, &addr, &len);
            if (k >= 0)
                send_read_status(dev, (uint8_t)k, addr, len);
        }
        break;
    }
    case DXL_INST_SYNC_WRITE: {
        /* addr16 len16 then (id data[len]) per device */
        if (n < 4)
            break;
        uint16_t addr = le16(p), len = le16(p + 2);
        if (len == 0 || (n - 4u) % (len + 1u) != 0)
            break;
        for (uint16_t i = 4; i < n; i = (uint16_t)(i + len + 1u)) {
            int k = find_axis(dev, p[i]);
            if (k >= 0 && write_axis(dev, (uint8_t)k, addr, p + i + 1, len) == DXL_ERR_NONE)
                written(dev, (uint8_t)k, addr, p + i + 1, len);
        }
        break;
    }
    case DXL_INST_BULK_WRITE:
        /* (id addr16 len16 data[len]) per device; a truncated entry ends the walk */
        for (uint16_t i = 0; n >= 5u && i <= n - 5u;) {
            uint16_t addr = le16(p + i + 1), len = le16(p + i + 3);
            if (len > n - 5u - i)
                break;
            int k = find_axis(dev, p[i]);
            if (k >= 0 && write_axis(dev, (uint8_t)k, addr, p + i + 5, len) == DXL_ERR_NONE)
                written(dev, (uint8_t)k, addr, p + i + 5, len);
            i = (uint16_t)(i + 5u + len);
        }
        break;
#ifndef FW_NO_PROFILES
    case DXL_INST_FAST_SYNC_READ:
    case DXL_INST_FAST_BULK_READ:
        send_fast_read(dev, inst, p, n);
        break;
#endif
    default:
        break;
    }
}

/* An instruction packet with this ID is for one of the board's axes (or all). */
static bool addressed(const dxl_device_t *dev, uint8_t id, uint8_t k)
{
    return id == DXL_ID_BROADCAST || dev->table[k].image[CT_ADDR_ID] == id ||
           secondary_of(dev, k, id);
}

static bool for_us(const dxl_device_t *dev, uint8_t id)
{
    for (uint8_t k = 0; k < dev->n_axes; k++) {
        if (addressed(dev, id, k))
            return true;
    }
    return false;
}

static void execute(const dxl_device_t *dev, uint8_t id, uint8_t inst, const uint8_t *p,
                    uint16_t n)
{
    /* Every instruction packet for an axis (its ID or broadcast, which SYNC/BULK packets carry)
     * is communication for its bus watchdog, whether or not it succeeds. */
    for (uint8_t k = 0; k < dev->n_axes; k++) {
        if (addressed(dev, id, k))
            dev->hooks->heard(dev->ctx, k);
    }
    if (id == DXL_ID_BROADCAST) {
        execute_broadcast(dev, inst, p, n);
        return;
    }
    int k = find_axis(dev, id);
    if (k >= 0)
        execute_unicast(dev, (uint8_t)k, inst, p, n, true);
    for (uint8_t j = 0; j < dev->n_axes; j++) {
        if (secondary_of(dev, j, id)) /* a group: every member runs it, none answers */
            execute_unicast(dev, j, inst, p, n, false);
    }
}

/* ---- receive ----------------------------------------------------------------------------- */

static void discard(dxl_slave_t *s, uint16_t n)
{
    memmove(s->buf, s->buf + n, (size_t)(s->len - n));
    s->len = (uint16_t)(s->len - n);
}

static void drop(dxl_slave_t *s, uint16_t n)
{
    discard(s, n);
    s->dropped += n;
}

/* Drop bytes until the buffer starts with (a prefix of) FF FF FD 00. */
static void align(dxl_slave_t *s)
{
    uint16_t i = 0;
    while (i < s->len) {
        uint16_t m = (uint16_t)(s->len - i);
        if (m > sizeof dxl_header)
            m = sizeof dxl_header;
        if (memcmp(s->buf + i, dxl_header, m) == 0)
            break;
        i++;
    }
    if (i > 0)
        drop(s, i);
}

/* Remove the stuffing FD after every FF FF FD, in place; returns the unstuffed length. */
static uint16_t destuff(uint8_t *p, uint16_t n)
{
    uint16_t o = 0;
    for (uint16_t i = 0; i < n; i++) {
        p[o++] = p[i];
        if (o >= 3u && ends_ff_ff_fd(p[o - 3u], p[o - 2u], p[o - 1u]) && i + 1u < n &&
            p[i + 1u] == DXL_STUFFING)
            i++;
    }
    return o;
}

/* Execute every complete packet at the start of the buffer; stop at a partial one. */
static void process(dxl_slave_t *s, const dxl_device_t *dev)
{
    for (;;) {
        align(s);
        if (s->len < DXL_HEADER_SIZE) {
            s->wait_len = (uint16_t)(s->len + 1u);
            return;
        }
        uint8_t id = s->buf[DXL_AT_ID];
        uint16_t len = le16(s->buf + DXL_AT_LEN);
        /* IDs 0xFD and 0xFF (beyond DXL_ID_MAX) are bytes of a header: this one is misaligned */
        if (id == 0xFDu || id == 0xFFu || len < DXL_LEN_MIN ||
            DXL_HEADER_SIZE + (uint32_t)len > DXL_RX_BUF) {
            drop(s, 1);
            continue;
        }
        uint16_t total = (uint16_t)(DXL_HEADER_SIZE + len);
        if (s->len < total) {
            s->wait_len = total;
            return;
        }
        uint16_t crc = crc16_update(0, s->buf, (uint16_t)(total - DXL_CRC_SIZE));
        if (crc != le16(s->buf + total - DXL_CRC_SIZE)) {
            s->crc_errors++;
            int k = id == DXL_ID_BROADCAST ? -1 : find_axis(dev, id);
            if (k >= 0 && answers(dev, (uint8_t)k, s->buf[DXL_AT_INST]))
                send_plain_status(dev, (uint8_t)k, id, DXL_ERR_CRC);
            drop(s, 1);
            continue;
        }
        s->packets++;
        if (for_us(dev, id)) {
            uint16_t n = destuff(s->buf + DXL_AT_PARAM, (uint16_t)(len - DXL_LEN_MIN));
            execute(dev, id, s->buf[DXL_AT_INST], s->buf + DXL_AT_PARAM, n);
        }
        discard(s, total);
    }
}

void dxl_slave_rx(dxl_slave_t *s, const dxl_device_t *dev, uint8_t byte)
{
    s->idle_ms = 0;
    if (s->len == 0 && byte != dxl_header[0]) { /* line noise, between packets: nothing to scan */
        s->dropped++;
        return;
    }
    /* process() leaves at most a partial packet of < DXL_RX_BUF bytes, so there is room */
    s->buf[s->len++] = byte;
    if (s->len >= s->wait_len)
        process(s, dev);
}

void dxl_slave_age(dxl_slave_t *s, const dxl_device_t *dev, uint16_t elapsed_ms)
{
    if (s->len == 0)
        return;
    uint32_t idle = (uint32_t)s->idle_ms + elapsed_ms;
    s->idle_ms = idle > 0xFFFFu ? 0xFFFFu : (uint16_t)idle;
    if (s->idle_ms < DXL_RX_TIMEOUT_MS)
        return;
    while (s->len > 0) {
        drop(s, 1);
        process(s, dev);
    }
    s->idle_ms = 0;
}
