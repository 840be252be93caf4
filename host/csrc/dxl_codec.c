/* dxl_codec.c -- see dxl_codec.h. */
#include "dxl_codec.h"

#include <string.h>

#include "crc16.h"

size_t dxl_stuff(uint8_t b0, uint8_t b1, const uint8_t *body, size_t n, uint8_t *out)
{
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        uint8_t b = body[i];
        out[k++] = b;
        if (b == 0xFD && b1 == 0xFF && b0 == 0xFF) {
            out[k++] = 0xFD;
        }
        b0 = b1;
        b1 = b;
    }
    return k;
}

size_t dxl_unstuff(const uint8_t *body, size_t n, uint8_t *out)
{
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        uint8_t b = body[i];
        out[k++] = b;
        /* the pattern on the bytes kept: a removed FD never starts one */
        if (b == 0xFD && k >= 3 && out[k - 3] == 0xFF && out[k - 2] == 0xFF && i + 1 < n &&
            body[i + 1] == 0xFD) {
            i++;
        }
    }
    return k;
}

uint16_t dxl_crc16(uint16_t crc, const uint8_t *data, size_t n)
{
    while (n > 0xFFFFu) {
        crc = crc16_update(crc, data, 0xFFFFu);
        data += 0xFFFFu;
        n -= 0xFFFFu;
    }
    return crc16_update(crc, data, (uint16_t)n);
}

size_t dxl_build(uint8_t id, uint8_t instruction, const uint8_t *params, size_t n, uint8_t *out)
{
    size_t raw_len = n + 3; /* INST, PARAM, CRC */
    if (raw_len > 0xFFFFu) {
        return 0;
    }
    static const uint8_t header[DXL_HEADER_LEN] = {0xFF, 0xFF, 0xFD, 0x00};
    memcpy(out, header, DXL_HEADER_LEN);
    out[4] = id;
    uint8_t len_l = (uint8_t)(raw_len & 0xFFu), len_h = (uint8_t)(raw_len >> 8);
    uint8_t *body = out + 7;
    /* the pattern runs on over the unstuffed bytes: LEN, INST, then PARAM */
    size_t k = dxl_stuff(len_l, len_h, &instruction, 1, body);
    k += dxl_stuff(len_h, instruction, params, n, body + k);
    size_t length = k + 2;
    if (length > 0xFFFFu) {
        return 0;
    }
    out[5] = (uint8_t)(length & 0xFFu);
    out[6] = (uint8_t)(length >> 8);
    size_t total = 7 + k;
    uint16_t crc = dxl_crc16(0, out, total);
    out[total] = (uint8_t)(crc & 0xFFu);
    out[total + 1] = (uint8_t)(crc >> 8);
    return total + 2;
}

void dxl_scan_take(dxl_scan_t *s, size_t n)
{
    s->front = 0;
    s->off += n;
    s->len -= n;
    if (s->len == 0) {
        s->off = 0;
    }
}

static void skip(dxl_scan_t *s, size_t n)
{
    dxl_scan_take(s, n);
    s->dropped += n;
}

/* The offset of the first FF FF FD 00 in p[0 .. n), or n. */
static size_t find_header(const uint8_t *p, size_t n)
{
    size_t i = 0;
    while (n - i >= DXL_HEADER_LEN) {
        const uint8_t *q = memchr(p + i, 0xFF, n - i - (DXL_HEADER_LEN - 1));
        if (q == NULL) {
            return n;
        }
        size_t k = (size_t)(q - p);
        if (p[k + 1] == 0xFF && p[k + 2] == 0xFD && p[k + 3] == 0x00) {
            return k;
        }
        i = k + 1;
    }
    return n;
}

/* The longest tail of p[0 .. n) that begins a header (FF FF FD, FF FF, FF), to keep. */
static size_t header_prefix_tail(const uint8_t *p, size_t n)
{
    if (n >= 3 && p[n - 3] == 0xFF && p[n - 2] == 0xFF && p[n - 1] == 0xFD) {
        return 3;
    }
    if (n >= 2 && p[n - 2] == 0xFF && p[n - 1] == 0xFF) {
        return 2;
    }
    return n >= 1 && p[n - 1] == 0xFF;
}

/* What a packet whose header is at p (n bytes held from p) is. */
typedef enum {
    FRONT_INCOMPLETE, /* more bytes are needed to tell */
    FRONT_FALSE,      /* an implausible length or ID: a false header */
    FRONT_BAD_CRC,
    FRONT_INSTRUCTION, /* a valid packet that is not a status: *total bytes */
    FRONT_STATUS,      /* a valid status: *total bytes */
} front_t;

static front_t front(const uint8_t *p, size_t n, size_t *total)
{
    if (n < 7) {
        return FRONT_INCOMPLETE;
    }
    size_t length = (size_t)p[5] | ((size_t)p[6] << 8);
    if (length < 3 || length > DXL_MAX_STATUS_LEN || p[4] > DXL_BROADCAST_ID) {
        return FRONT_FALSE;
    }
    *total = 7 + length;
    if (n < *total) {
        return FRONT_INCOMPLETE;
    }
    uint16_t crc = (uint16_t)(p[*total - 2] | (p[*total - 1] << 8));
    if (crc16_update(0, p, (uint16_t)(*total - 2)) != crc) {
        return FRONT_BAD_CRC;
    }
    if (p[7] != DXL_STATUS) {
        return FRONT_INSTRUCTION;
    }
    /* a status has an ERROR byte and a real ID */
    return length < 4 || p[4] > DXL_MAX_ID ? FRONT_FALSE : FRONT_STATUS;
}

size_t dxl_scan_next(dxl_scan_t *s)
{
    if (s->front) { /* found and checked before (peek_id, then next or collect): not again */
        return s->front;
    }
    while (s->len) {
        const uint8_t *p = s->buf + s->off;
        size_t start = find_header(p, s->len);
        if (start == s->len) {
            skip(s, s->len - header_prefix_tail(p, s->len));
            return 0;
        }
        if (start) {
            skip(s, start);
            p = s->buf + s->off;
        }
        size_t total = 0;
        switch (front(p, s->len, &total)) {
        case FRONT_INCOMPLETE:
            return 0;
        case FRONT_BAD_CRC:
            s->crc_errors++;
            skip(s, 1);
            break;
        case FRONT_FALSE:
            skip(s, 1);
            break;
        case FRONT_INSTRUCTION:
            dxl_scan_take(s, total); /* our own echo on a half-duplex bus, another master's */
            break;
        case FRONT_STATUS:
            return s->front = total;
        }
    }
    return 0;
}

size_t dxl_scan_front(dxl_scan_t *s)
{
    const uint8_t *p = s->buf + s->off;
    size_t total = 0;
    if (s->front) {
        return s->front;
    }
    if (s->len < DXL_HEADER_LEN || p[0] != 0xFF || p[1] != 0xFF || p[2] != 0xFD || p[3] != 0) {
        return 0;
    }
    return front(p, s->len, &total) == FRONT_STATUS ? (s->front = total) : 0;
}

size_t dxl_scan_needed(const dxl_scan_t *s)
{
    if (s->len < 7) {
        return DXL_MIN_STATUS - s->len;
    }
    const uint8_t *p = s->buf + s->off;
    size_t total = 7 + ((size_t)p[5] | ((size_t)p[6] << 8));
    return total > s->len ? total - s->len : 1;
}

uint8_t *dxl_put_le(uint8_t *out, uint64_t v, size_t size)
{
    for (size_t i = 0; i < size; i++, v >>= 8) {
        *out++ = (uint8_t)(v & 0xFFu);
    }
    return out;
}
