/* serve.h -- the virtual board served in realtime: its lockstep loop (board.h) paced to the wall
 * clock, on a pty master and a CAN socket, in one C loop that sim_device/realtime.py runs in a
 * thread (ctypes releases the GIL). */
#ifndef SIM_SERVE_H
#define SIM_SERVE_H

#include <stdint.h>

#include "board.h"

/* Realtime: serve the board on fd (a pty master), paced to CLOCK_MONOTONIC: the virtual clock is
 * advanced to the wall clock whenever the loop wakes (input, or the next control tick; at a tick
 * boundary one step further, the step its tick runs with), received bytes are fed at that time
 * and transmitted bytes written as soon as they are readable (a paced board, board.h: the loop
 * also wakes when a request's last byte is in and when the answer's last byte has left).  Returns 0 when *stop becomes
 * non-zero (checked at least every control tick and every 10 ms), or -errno on a fatal fd error.
 * EIO/HUP (no client on the slave side) is tolerated: the board keeps running. */
int sim_board_serve(sim_board_t *b, int fd, const volatile int32_t *stop);

/* A frame on sim_board_serve_io's CAN descriptor, one per datagram: the layout of Linux's
 * struct can_frame, so can_fd may be an AF_UNIX SOCK_SEQPACKET socket (sim_device/can_bus.py holds
 * the other end) or a CAN_RAW socket bound to a SocketCAN interface. */
typedef struct {
    uint32_t can_id; /* 11-bit identifier; bit 31 extended, bit 30 remote, bit 29 error frame */
    uint8_t len;     /* 0..8 */
    uint8_t pad, res0, len8_dlc;
    uint8_t data[8];
} sim_can_wire_t;

/* sim_board_serve on a UART fd and a CAN socket at once (either may be -1): received frames are fed
 * to the firmware when they arrive (extended, remote and error frames are not for it: dropped),
 * frames the firmware sent are written at once.  A CAN peer that goes away (EOF, EPIPE) leaves the
 * bus without a listener; the board keeps running. */
int sim_board_serve_io(sim_board_t *b, int uart_fd, int can_fd, const volatile int32_t *stop);

#endif
