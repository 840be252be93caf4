/* pty_io.h -- what the realtime loops of both tiers share (csrc/serve.c sim_board_serve_io,
 * avr/harness.c hb_avr_serve): the wall clock their virtual clock is paced to, and the bytes of the
 * pty.  The loops keep their own poll logic (the native one also serves a CAN socket). */
#ifndef SIM_PTY_IO_H
#define SIM_PTY_IO_H

#include <stdint.h>

#define PTY_IO_CAP 8192u

/* A board's byte taps: rx feeds bytes at the current virtual time, tx takes up to cap sent ones. */
typedef void (*pty_rx_fn)(void *board, const uint8_t *data, uint32_t len);
typedef uint32_t (*pty_tx_fn)(void *board, uint8_t *out, uint32_t cap);

typedef struct {
    uint8_t buf[PTY_IO_CAP];
    uint32_t off, len; /* bytes taken from the board, not yet accepted by the fd */
} pty_out_t;

/* Set fd non-blocking: 0, or -errno. */
int pty_set_nonblock(int fd);
/* Everything fd holds, into rx (a read that returns less than asked for ends it: the loops poll
 * again before they sleep).  1 if fd reported EIO (no client on the pty), else 0; *err is set to
 * -errno on an error other than "would block". */
int pty_drain(int fd, pty_rx_fn rx, void *board, int *err);
/* What tx gives, written until fd would block.  0, or -errno; with no client (EIO) the bytes are
 * lost, as on a wire. */
int pty_flush(int fd, pty_out_t *out, pty_tx_fn tx, void *board);

/* The virtual clock's step count against CLOCK_MONOTONIC from a start. */
typedef struct {
    double t0_s;
    uint64_t steps0;
} pty_pace_t;

void pty_pace_start(pty_pace_t *p, uint64_t steps);
/* The step count due now, steps of h_s; when the clock is behind by more than max_lag_s (a stopped
 * process, an overloaded host) time slips instead of racing through the backlog. */
uint64_t pty_pace_target(pty_pace_t *p, uint64_t steps, double h_s, double max_lag_s);
/* Seconds until step `step` is due, within [0, max_s]. */
double pty_pace_wait_s(const pty_pace_t *p, uint64_t step, double h_s, double max_s);
/* When step `step` is due, on CLOCK_MONOTONIC in seconds. */
double pty_pace_due_s(const pty_pace_t *p, uint64_t step, double h_s);
/* CLOCK_MONOTONIC in seconds. */
double pty_now_s(void);

/* A wake-up at an absolute time: a timerfd the loop polls beside its descriptors, instead of a
 * poll timeout.  A timeout is armed and cancelled at every wake (a request answered between two
 * ticks too), each a reprogramming of the CPU's timer, costly in a virtual machine; the alarm is
 * armed once per deadline. */
typedef struct {
    int fd;
    double armed_s; /* the deadline it is armed for; a past or negative one: none pending */
} pty_alarm_t;

/* 0, or -errno. */
int pty_alarm_open(pty_alarm_t *a);
/* Wake no later than at_s (and not later than now_s + max_s): re-armed only when no deadline is
 * pending before at_s, or fired (poll reported the fd readable).  0, or -errno. */
int pty_alarm_before(pty_alarm_t *a, double at_s, double now_s, double max_s, int fired);
void pty_alarm_close(pty_alarm_t *a);

#endif
