/* dxl_packet.h -- the host side of Dynamixel Protocol 2.0 for the C tests: build instruction
 * packets (stuffed, CRC) and split the firmware's UART output into checked status packets.
 * Written from the e-manual independently of dxl_slave.c (only the CRC, verified against the
 * e-manual vectors in test_crc.c, is shared).
 */
#ifndef DXL_PACKET_H
#define DXL_PACKET_H

#include <stdint.h>

/* hal_test's TX buffer: a profile's whole table, a fast read of every axis */
#define DXLP_MAX_PARAMS 4096

typedef struct {
    uint8_t id;
    uint8_t error;
    uint16_t n;                      /* unstuffed parameter bytes */
    uint8_t params[DXLP_MAX_PARAMS];
    uint16_t raw_len;                /* LEN field as sent (stuffed) */
} dxlp_status_t;

/* Instruction packet into out; returns its length in bytes. */
uint16_t dxlp_build(uint8_t *out, uint8_t id, uint8_t inst, const uint8_t *params, uint16_t n);
/* Split len bytes into status packets; returns how many, or -1 if anything is malformed (bad
 * header, instruction not 0x55, CRC mismatch, trailing bytes). */
int dxlp_parse(const uint8_t *buf, uint16_t len, dxlp_status_t *out, int max);
/* The status packets the recording HAL (hal_test.h) sent since the last call, into out; the
 * record is cleared.  -1: malformed output, or the record overflowed. */
int dxlp_replies(dxlp_status_t *out, int max);

/* Little-endian fields of size bytes. */
uint32_t dxlp_le(const uint8_t *p, int size);
void dxlp_put_le(uint8_t *p, uint32_t v, int size);

#endif
