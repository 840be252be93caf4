/* dxl_codec.h -- Dynamixel Protocol 2.0 framing for the host: byte stuffing, instruction packets,
 * and an incremental status-packet scanner that resynchronises on garbage.
 *
 * The CRC is the firmware's own (firmware/core/crc16.c, compiled into host._codec), so the host
 * and the board cannot disagree on it.  host/dynamixel/protocol.py holds the pure-Python
 * reference these functions are property-tested against (tests/test_host_codec.py).
 *
 * Packet (ROBOTIS e-manual, protocol2):  FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM... | CRC
 * LEN = stuffed INST..PARAM bytes + 2 (CRC). */
#ifndef DXL_CODEC_H
#define DXL_CODEC_H

#include <stddef.h>
#include <stdint.h>

#define DXL_HEADER_LEN 4
#define DXL_BROADCAST_ID 0xFEu
#define DXL_MAX_ID 252u
#define DXL_STATUS 0x55u
#define DXL_SYNC_WRITE 0x83u
/* Largest LEN the host accepts in a status: longer ones are taken as a false header. */
#define DXL_MAX_STATUS_LEN 1024u
/* The shortest status: header, ID, LEN, INST, ERR, CRC. */
#define DXL_MIN_STATUS 11u

/* The firmware's crc16_update over n bytes of any length (it counts in 16 bits). */
uint16_t dxl_crc16(uint16_t crc, const uint8_t *data, size_t n);

/* Room for n bytes once stuffed: at most one extra FD per three bytes. */
#define DXL_STUFFED_CAP(n) ((n) + (n) / 3u + 1u)

/* Copy body (the INST and PARAM fields) to out with an extra FD after every FF FF FD; b0 b1 are
 * the two bytes before body in the packet (LEN_L LEN_H), where a pattern may start (the e-manual,
 * dynamixel_sdk).  Matched on the unstuffed bytes.  out holds DXL_STUFFED_CAP(n); returns its
 * length. */
size_t dxl_stuff(uint8_t b0, uint8_t b1, const uint8_t *body, size_t n, uint8_t *out);

/* Copy body to out without the FD that follows every FF FF FD (out holds n); returns its length. */
size_t dxl_unstuff(const uint8_t *body, size_t n, uint8_t *out);

/* The stuffed instruction packet with its CRC into out (which holds 10 + DXL_STUFFED_CAP(n + 1)
 * bytes); returns its length, or 0 when LEN would not fit its 16 bits. */
size_t dxl_build(uint8_t id, uint8_t instruction, const uint8_t *params, size_t n, uint8_t *out);

/* v in size bytes, little endian (two's complement for a negative raw value); returns out + size. */
uint8_t *dxl_put_le(uint8_t *out, uint64_t v, size_t size);

/* The bytes received and not yet taken, and what the scan has thrown away. */
typedef struct {
    uint8_t *buf;
    size_t off, len, cap; /* the held bytes are buf[off .. off + len) */
    size_t front;         /* the length of the valid status in front, once found; else 0 */
    uint64_t dropped;     /* bytes skipped as garbage (not valid instruction packets) */
    uint64_t crc_errors;  /* packets rejected for their CRC */
} dxl_scan_t;

/* Find the next status packet among the held bytes.  Returns its length (the packet, stuffed, is
 * held at s->buf + s->off; the caller takes it with dxl_scan_take), or 0 when more bytes are
 * needed.  Bytes before a header, packets with a bad CRC, implausible lengths and IDs are skipped
 * one byte past the false header (counted in dropped); valid non-status packets (an instruction
 * echoed on a half-duplex bus, another master's) are removed whole and not counted. */
size_t dxl_scan_next(dxl_scan_t *s);

/* The length of the status packet the held bytes begin with (complete, valid), or 0: nothing is
 * skipped, so the bytes dropped are the ones dxl_scan_next drops. */
size_t dxl_scan_front(dxl_scan_t *s);

/* Remove n held bytes from the front. */
void dxl_scan_take(dxl_scan_t *s, size_t n);

/* How many bytes to read next: never more than the packet at the front still lacks (after
 * dxl_scan_next returned 0), so that a blocking read returns once that packet is complete. */
size_t dxl_scan_needed(const dxl_scan_t *s);

#endif
