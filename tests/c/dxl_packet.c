#include "dxl_packet.h"

#include <string.h>

#include "crc16.h"
#include "hal_test.h"

uint16_t dxlp_build(uint8_t *out, uint8_t id, uint8_t inst, const uint8_t *params, uint16_t n)
{
    uint16_t o = 0;
    out[o++] = 0xFF;
    out[o++] = 0xFF;
    out[o++] = 0xFD;
    out[o++] = 0x00;
    out[o++] = id;
    o += 2; /* LEN, below */
    uint16_t body_start = o;
    out[o++] = inst;
    for (uint16_t i = 0; i < n; i++) {
        out[o++] = params[i];
        /* e-manual: every FF FF FD in INST..PARAM becomes FF FF FD FD */
        if (o - body_start >= 3 && out[o - 3] == 0xFF && out[o - 2] == 0xFF && out[o - 1] == 0xFD)
            out[o++] = 0xFD;
    }
    uint16_t len = (uint16_t)(o - body_start + 2);
    out[5] = (uint8_t)len;
    out[6] = (uint8_t)(len >> 8);
    uint16_t crc = crc16_update(0, out, o);
    out[o++] = (uint8_t)crc;
    out[o++] = (uint8_t)(crc >> 8);
    return o;
}

int dxlp_parse(const uint8_t *buf, uint16_t len, dxlp_status_t *out, int max)
{
    int count = 0;
    uint16_t at = 0;
    while (at < len) {
        if (count == max || len - at < 11)
            return -1;
        const uint8_t *p = buf + at;
        if (p[0] != 0xFF || p[1] != 0xFF || p[2] != 0xFD || p[3] != 0x00)
            return -1;
        uint16_t plen = (uint16_t)(p[5] | (p[6] << 8));
        if (plen < 4 || at + 7u + plen > len)
            return -1;
        uint16_t crc = crc16_update(0, p, (uint16_t)(7 + plen - 2));
        if (p[7 + plen - 2] != (uint8_t)crc || p[7 + plen - 1] != (uint8_t)(crc >> 8))
            return -1;
        if (p[7] != 0x55)
            return -1;
        dxlp_status_t *s = &out[count++];
        s->id = p[4];
        s->error = p[8];
        s->raw_len = plen;
        s->n = 0;
        /* destuff the parameters, remembering INST and ERROR as the first two body bytes */
        uint8_t prev2 = p[7], prev1 = p[8];
        uint16_t end = (uint16_t)(7 + plen - 2);
        for (uint16_t i = 9; i < end; i++) {
            uint8_t b = p[i];
            if (s->n == DXLP_MAX_PARAMS)
                return -1; /* longer than any status the board sends */
            s->params[s->n++] = b;
            /* FF FF FD FD is FF FF FD with one stuffing byte */
            if (prev2 == 0xFF && prev1 == 0xFF && b == 0xFD && i + 1 < end && p[i + 1] == 0xFD)
                i++;
            prev2 = prev1;
            prev1 = b;
        }
        at = (uint16_t)(at + 7 + plen);
    }
    return count;
}

int dxlp_replies(dxlp_status_t *out, int max)
{
    int n = hal_test_tx_overflow ? -1 : dxlp_parse(hal_test_tx, hal_test_tx_len, out, max);
    hal_test_tx_clear();
    return n;
}

uint32_t dxlp_le(const uint8_t *p, int size)
{
    uint32_t v = 0;
    for (int i = size - 1; i >= 0; i--)
        v = (v << 8) | p[i];
    return v;
}

void dxlp_put_le(uint8_t *p, uint32_t v, int size)
{
    for (int i = 0; i < size; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}
