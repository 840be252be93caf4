/* dxl_slave.h -- Dynamixel Protocol 2.0 slave for the N axes of one board, each an ID on one link.
 *
 * Receive: bytes are collected raw (still stuffed) in a fixed buffer; a packet is
 *   FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM... | CRC_L CRC_H,  LEN = stuffed params + 3,
 * CRC-16 (crc16.h) over header .. last stuffed parameter.  Resynchronisation rules:
 *   - bytes that cannot start a header are dropped;
 *   - ID 253/255 (parts of a header), LEN < 3, or a packet longer than DXL_RX_BUF: drop the first
 *     header byte and rescan what is buffered;
 *   - CRC mismatch: a CRC Error status if the ID is one of ours (never for broadcast), then drop
 *     the first header byte and rescan (a valid packet inside the damaged one is still found);
 *   - a packet for another ID (CRC valid) is skipped whole;
 *   - a partial packet is abandoned after DXL_RX_TIMEOUT_MS without a byte (dxl_slave_age):
 *     its first header byte is dropped and the rest rescanned, so complete packets behind it run.
 * Status packets: INST 0x55, ERROR (bit 7 = alert while Hardware Error Status != 0), params;
 * stuffed on transmit (LEN counts stuffed bytes, CRC over the stuffed packet).  They follow
 * Status Return Level (68) as it was when the packet arrived: 0 PING only, 1 PING + reads, 2 all.
 * Broadcast packets get no status except PING (every axis answers, in ascending ID order);
 * SYNC_READ / BULK_READ (broadcast ID) get one status per listed axis in the listed order (an ID
 * listed again is answered once, at its first place, as a device answers once on a real bus).
 * Instructions: PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, SYNC_READ,
 * SYNC_WRITE, BULK_READ, BULK_WRITE.  CLEAR and the fast sync/bulk reads are not supported
 * (Instruction Error), as is any other instruction.  Wrong parameter length: Data Length Error.
 * A Reset All (FACTORY_RESET 0xFF) of an axis whose factory ID another axis of the board has gets
 * Data Range Error and resets nothing: it would make one of the two unreachable.
 */
#ifndef DXL_SLAVE_H
#define DXL_SLAVE_H

#include <stdint.h>

#include "control_table.h"
#include "face_hooks.h"

#define DXL_INST_PING 0x01u
#define DXL_INST_READ 0x02u
#define DXL_INST_WRITE 0x03u
#define DXL_INST_REG_WRITE 0x04u
#define DXL_INST_ACTION 0x05u
#define DXL_INST_FACTORY_RESET 0x06u
#define DXL_INST_REBOOT 0x08u
#define DXL_INST_CLEAR 0x10u
#define DXL_INST_STATUS 0x55u
#define DXL_INST_SYNC_READ 0x82u
#define DXL_INST_SYNC_WRITE 0x83u
#define DXL_INST_FAST_SYNC_READ 0x8Au
#define DXL_INST_BULK_READ 0x92u
#define DXL_INST_BULK_WRITE 0x93u
#define DXL_INST_FAST_BULK_READ 0x9Au

/* Protocol error numbers (status packet ERROR bits 0..6) and the alert bit. */
#define DXL_ERR_NONE 0u
#define DXL_ERR_RESULT_FAIL 1u
#define DXL_ERR_INSTRUCTION 2u
#define DXL_ERR_CRC 3u
#define DXL_ERR_DATA_RANGE 4u
#define DXL_ERR_DATA_LENGTH 5u
#define DXL_ERR_DATA_LIMIT 6u
#define DXL_ERR_ACCESS 7u
#define DXL_ERR_ALERT 0x80u

#define DXL_ID_BROADCAST 0xFEu
#define DXL_ID_MAX 252u

/* Raw (stuffed) bytes of the longest packet accepted: a 4-byte SYNC_WRITE to 50 axes fits.  A
 * board short of RAM may accept less (the Uno: firmware/arduino/board_config.h). */
#ifndef DXL_RX_BUF
#define DXL_RX_BUF 256u
#endif
/* A partial packet is dropped after this long without a byte. At 9600 baud a byte takes ~1 ms,
 * so a sender that writes a packet in one go never pauses this long inside it. */
#define DXL_RX_TIMEOUT_MS 10u

/* The board the slave serves: its tables, and the hooks (face_hooks.h) that apply WRITE (and
 * REG_WRITE's ACTION, SYNC_WRITE, BULK_WRITE), REBOOT and FACTORY_RESET once their status is
 * queued; heard is called for every CRC-valid instruction packet addressed to an axis (its ID or
 * broadcast). */
typedef struct {
    ct_t *table;      /* n_axes control tables; the ID item of each is its address on the link */
    uint8_t n_axes;
    const face_hooks_t *hooks;
    void *ctx;
} dxl_device_t;

typedef struct {
    uint8_t buf[DXL_RX_BUF];
    uint16_t len;
    /* len at which the buffered bytes can next change anything: the end of the packet whose
     * header is in, else the next header byte.  Bytes before it are only stored: at 1 Mbit/s a
     * byte comes every 160 cycles of a 16 MHz AVR, less than rescanning the buffer costs. */
    uint16_t wait_len;
    uint16_t idle_ms;     /* since the last received byte, saturating */
    /* diagnostics */
    uint32_t packets;     /* CRC-valid packets (any ID) */
    uint32_t crc_errors;
    uint32_t dropped;     /* bytes discarded while resynchronising */
} dxl_slave_t;

void dxl_slave_init(dxl_slave_t *s);
/* One received byte; complete packets are executed and answered (hal_uart_write) at once. */
void dxl_slave_rx(dxl_slave_t *s, const dxl_device_t *dev, uint8_t byte);
/* elapsed_ms more of link time without (or since) the last byte: abandons stale partial packets. */
void dxl_slave_age(dxl_slave_t *s, const dxl_device_t *dev, uint16_t elapsed_ms);
/* Is a packet partly received (something for dxl_slave_age to age)? */
static inline bool dxl_slave_receiving(const dxl_slave_t *s)
{
    return s->len != 0;
}
/* Send one status packet (stuffed) with the given ID, error byte and parameters. */
void dxl_send_status(uint8_t id, uint8_t error, const uint8_t *params, uint16_t n);

#endif
