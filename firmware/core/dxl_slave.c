/* dxl_slave.c -- Dynamixel Protocol 2.0 slave: framing, resynchronisation, instructions, status.
 * The rules are listed in dxl_slave.h; the write rules and error codes in control_table.h.
 */
#include "dxl_slave.h"

#include <stdbool.h>
#include <string.h>

#include "crc16.h"
#include "hal.h"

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

/* Byte j of the unstuffed status body INST ERROR PARAM... */
static uint8_t body_byte(uint8_t error, const uint8_t *params, uint16_t j)
{
    return j == 0 ? DXL_INST_STATUS : j == 1 ? error : params[j - 2u];
}

static bool ends_ff_ff_fd(uint8_t b2, uint8_t b1, uint8_t b0)
{
    return b2 == 0xFF && b1 == 0xFF && b0 == DXL_STUFFING;
}

void dxl_send_status(uint8_t id, uint8_t error, const uint8_t *params, uint16_t n)
{
    /* Stuffing: after every FF FF FD of the body one extra FD; LEN counts them. */
    uint16_t body = (uint16_t)(n + 2u);
    uint16_t extra = 0;
    for (uint16_t j = 2; j < body; j++) {
        uint8_t b2 = body_byte(error, params, (uint16_t)(j - 2u));
        uint8_t b1 = body_byte(error, params, (uint16_t)(j - 1u));
        if (ends_ff_ff_fd(b2, b1, body_byte(error, params, j)))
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
        uint8_t b0 = body_byte(error, params, j);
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
    return srl == 1u &&
           (inst == DXL_INST_READ || inst == DXL_INST_SYNC_READ || inst == DXL_INST_BULK_READ);
}

static uint8_t with_alert(const dxl_device_t *dev, uint8_t k, uint8_t err)
{
    return dev->table[k].image[CT_ADDR_HARDWARE_ERROR_STATUS] != 0 ? (uint8_t)(err | DXL_ERR_ALERT)
                                                              : err;
}

static void send_ping_status(const dxl_device_t *dev, uint8_t k)
{
    const uint8_t *im = dev->table[k].image;
    uint8_t p[3] = {im[CT_ADDR_MODEL_NUMBER], im[CT_ADDR_MODEL_NUMBER + 1],
                    im[CT_ADDR_FIRMWARE_VERSION]};
    dxl_send_status(im[CT_ADDR_ID], with_alert(dev, k, DXL_ERR_NONE), p, sizeof p);
}

/* A read's status: the data, or the error and no data. */
static void send_read_status(const dxl_device_t *dev, uint8_t k, uint16_t addr, uint16_t len)
{
    uint8_t err = dxl_error(ct_read_check(addr, len));
    const ct_t *t = &dev->table[k];
    if (err == DXL_ERR_NONE)
        dxl_send_status(t->image[CT_ADDR_ID], with_alert(dev, k, err), t->image + addr, len);
    else
        dxl_send_status(t->image[CT_ADDR_ID], with_alert(dev, k, err), NULL, 0);
}

/* ---- writes ------------------------------------------------------------------------------ */

/* The table's rules plus one the table cannot see: an ID another axis of this board has would
 * make one of them unreachable. */
static ct_err_t check_axis_write(const dxl_device_t *dev, uint8_t k, uint16_t addr,
                                 const uint8_t *data, uint16_t len)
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

/* The write, stored if the rules let it through: the status packet's error. */
static uint8_t write_axis(const dxl_device_t *dev, uint8_t k, uint16_t addr, const uint8_t *data,
                          uint16_t len)
{
    ct_err_t err = check_axis_write(dev, k, addr, data, len);
    if (err == CT_OK)
        ct_store(&dev->table[k], addr, data, len);
    return dxl_error(err);
}

static uint8_t reg_write(const dxl_device_t *dev, uint8_t k, uint16_t addr, const uint8_t *data,
                         uint16_t len)
{
    uint8_t err = dxl_error(check_axis_write(dev, k, addr, data, len));
    if (err == DXL_ERR_NONE && len > CT_REG_MAX)
        err = DXL_ERR_RESULT_FAIL; /* passes the rules, but more than reg_data holds */
    if (err == DXL_ERR_NONE) {
        ct_t *t = &dev->table[k];
        t->reg_addr = (uint8_t)addr;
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

static void execute_unicast(const dxl_device_t *dev, uint8_t k, uint8_t inst, const uint8_t *p,
                            uint16_t n)
{
    const face_hooks_t *h = dev->hooks;
    uint8_t id = dev->table[k].image[CT_ADDR_ID]; /* the status carries the ID it was sent to */
    bool reply = answers(dev, k, inst);           /* Status Return Level as the packet arrived */
    uint8_t err = DXL_ERR_NONE;
    /* what to do once the status is queued */
    enum { AFTER_NOTHING, AFTER_WRITTEN, AFTER_REBOOT, AFTER_RESET } after = AFTER_NOTHING;
    uint16_t addr = 0, len = 0;
    switch (inst) {
    case DXL_INST_PING:
        if (n != 0) {
            err = DXL_ERR_DATA_LENGTH;
            break;
        }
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
        if (inst == DXL_INST_WRITE) {
            err = write_axis(dev, k, addr, p + 2, len);
            after = AFTER_WRITTEN;
        } else {
            err = reg_write(dev, k, addr, p + 2, len);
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
        after = AFTER_WRITTEN;
        break;
    case DXL_INST_REBOOT:
        err = n != 0 ? DXL_ERR_DATA_LENGTH : DXL_ERR_NONE;
        after = AFTER_REBOOT;
        break;
    case DXL_INST_FACTORY_RESET:
        err = n != 1                     ? DXL_ERR_DATA_LENGTH
              : !valid_reset_option(p[0]) ? DXL_ERR_DATA_RANGE
              : reset_id_taken(dev, k, p[0]) ? DXL_ERR_DATA_RANGE
                                          : DXL_ERR_NONE;
        after = AFTER_RESET;
        break;
    default:
        /* CLEAR, the fast reads, unknown codes; SYNC/BULK are broadcast-only instructions */
        err = DXL_ERR_INSTRUCTION;
        break;
    }
    if (reply)
        dxl_send_status(id, with_alert(dev, k, err), NULL, 0);
    if (err != DXL_ERR_NONE)
        return;
    switch (after) {
    case AFTER_WRITTEN:
        h->written(dev->ctx, k, addr, len);
        break;
    case AFTER_REBOOT:
        h->reboot(dev->ctx, k);
        break;
    case AFTER_RESET:
        h->factory_reset(dev->ctx, k, p[0]);
        break;
    case AFTER_NOTHING:
        break;
    }
}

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
                h->written(dev->ctx, k, le16(p), (uint16_t)(n - 2u));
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
            if (dev->table[k].image[CT_ADDR_REGISTERED_INSTRUCTION] != 0 &&
                action(dev, k) == DXL_ERR_NONE)
                h->written(dev->ctx, k, dev->table[k].reg_addr, dev->table[k].reg_len);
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
    case DXL_INST_SYNC_READ: {
        /* addr16 len16 id... */
        uint32_t answered = 0;
        for (uint16_t i = 4; n >= 5u && i < n; i++) {
            int k = first_listing(dev, p[i], &answered);
            if (k >= 0 && answers(dev, (uint8_t)k, inst))
                send_read_status(dev, (uint8_t)k, le16(p), le16(p + 2));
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
                h->written(dev->ctx, (uint8_t)k, addr, len);
        }
        break;
    }
    case DXL_INST_BULK_READ: {
        /* (id addr16 len16) per device */
        if (n == 0 || n % 5u != 0)
            break;
        uint32_t answered = 0;
        for (uint16_t i = 0; i < n; i = (uint16_t)(i + 5u)) {
            int k = first_listing(dev, p[i], &answered);
            if (k >= 0 && answers(dev, (uint8_t)k, inst))
                send_read_status(dev, (uint8_t)k, le16(p + i + 1), le16(p + i + 3));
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
                h->written(dev->ctx, (uint8_t)k, addr, len);
            i = (uint16_t)(i + 5u + len);
        }
        break;
    default:
        break;
    }
}

static void execute(const dxl_device_t *dev, uint8_t id, uint8_t inst, const uint8_t *p,
                    uint16_t n)
{
    /* Every instruction packet for an axis (its ID or broadcast, which SYNC/BULK packets carry)
     * is communication for its bus watchdog, whether or not it succeeds. */
    for (uint8_t k = 0; k < dev->n_axes; k++) {
        if (id == DXL_ID_BROADCAST || dev->table[k].image[CT_ADDR_ID] == id)
            dev->hooks->heard(dev->ctx, k);
    }
    if (id == DXL_ID_BROADCAST) {
        execute_broadcast(dev, inst, p, n);
    } else {
        int k = find_axis(dev, id);
        if (k >= 0)
            execute_unicast(dev, (uint8_t)k, inst, p, n);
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
                dxl_send_status(id, with_alert(dev, (uint8_t)k, DXL_ERR_CRC), NULL, 0);
            drop(s, 1);
            continue;
        }
        s->packets++;
        if (id == DXL_ID_BROADCAST || find_axis(dev, id) >= 0) {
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
