/* serve.c -- the realtime serve loop of the virtual board (pty + CAN socket); see serve.h.  The
 * lockstep loop it paces is board.c, reached only through board.h. */
#include "serve.h"

#include <errno.h>
#include <math.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "pty_io.h"

/* Behind the wall clock by more than this (a stopped process, an overloaded host): let time slip
 * instead of racing through the backlog. */
#define SERVE_MAX_LAG_S 0.1
#define SERVE_MAX_WAIT_S 0.01

static void uart_in(void *b, const uint8_t *data, uint32_t len)
{
    sim_board_rx(b, data, len);
}

static uint32_t uart_out(void *b, uint8_t *out, uint32_t cap)
{
    return sim_board_tx(b, out, cap);
}

#define SIM_CAN_EFF_FLAG 0x80000000u
#define SIM_CAN_RTR_FLAG 0x40000000u
#define SIM_CAN_ERR_FLAG 0x20000000u

typedef struct {
    int fd;             /* -1: no CAN socket, or its peer has gone */
    sim_can_wire_t out; /* a frame taken from the board that the socket has not accepted yet */
    int out_pending;
} can_io_t;

/* Every frame the socket holds, fed at the current virtual time. */
static void can_drain(sim_board_t *b, can_io_t *can, int *err)
{
    for (;;) {
        sim_can_wire_t f;
        ssize_t r = recv(can->fd, &f, sizeof f, 0);
        if (r == (ssize_t)sizeof f) {
            if (!(f.can_id & (SIM_CAN_EFF_FLAG | SIM_CAN_RTR_FLAG | SIM_CAN_ERR_FLAG))) {
                sim_board_can_rx(b, f.can_id, f.data, f.len);
            }
        } else if (r > 0) {
            continue; /* not a can_frame (a CAN FD frame on CAN_RAW): not for this controller */
        } else if (r < 0 && errno == EINTR) {
            continue;
        } else if (r < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
            return;
        } else if (r == 0 || errno == ECONNRESET) {
            can->fd = -1; /* the peer closed: nobody left to hear the board */
            return;
        } else {
            *err = -errno;
            return;
        }
    }
}

/* Write the frames the firmware sent until the socket would block. */
static int can_flush(sim_board_t *b, can_io_t *can)
{
    for (;;) {
        if (!can->out_pending) {
            uint32_t id;
            int len = sim_board_can_tx(b, &id, can->out.data);
            if (len < 0) {
                return 0;
            }
            can->out.can_id = id;
            can->out.len = (uint8_t)len;
            can->out_pending = 1;
        }
        if (can->fd < 0) {
            can->out_pending = 0; /* no listener: the frame is lost, as on a bus with no peer */
            continue;
        }
        ssize_t w = send(can->fd, &can->out, sizeof can->out, MSG_NOSIGNAL);
        if (w == (ssize_t)sizeof can->out) {
            can->out_pending = 0;
        } else if (w < 0 && errno == EINTR) {
            continue;
        } else if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) {
            return 0;
        } else if (w < 0 && (errno == EPIPE || errno == ECONNRESET)) {
            can->fd = -1;
        } else {
            return w < 0 ? -errno : -EIO;
        }
    }
}

/* The earlier of wake (a step) and due_step (INFINITY: none), if due_step is still ahead of
 * now. */
static uint64_t wake_before(uint64_t wake, uint64_t now, double due_step)
{
    return due_step < (double)wake && due_step > (double)now ? (uint64_t)due_step : wake;
}

int sim_board_serve(sim_board_t *b, int fd, const volatile int32_t *stop)
{
    return sim_board_serve_io(b, fd, -1, stop);
}

int sim_board_serve_io(sim_board_t *b, int uart_fd, int can_fd, const volatile int32_t *stop)
{
    int err = 0;
    if ((uart_fd >= 0 && (err = pty_set_nonblock(uart_fd)) != 0) ||
        (can_fd >= 0 && (err = pty_set_nonblock(can_fd)) != 0)) {
        return err;
    }
    pty_alarm_t alarm; /* the next tick's wake-up, armed once per tick (pty_io.h) */
    if ((err = pty_alarm_open(&alarm)) != 0) {
        return err;
    }
    static __thread pty_out_t out; /* 8 KB: kept off the stack of the serving thread */
    out.off = out.len = 0;
    can_io_t can = {.fd = can_fd, .out_pending = 0};
    const double h_s = sim_board_step_s(b);
    const uint64_t steps_per_tick = sim_board_steps_per_tick(b);
    pty_pace_t pace;
    pty_pace_start(&pace, sim_board_steps(b));
    short revents = 0, can_revents = 0, alarm_revents = 0;
    while (!*stop && err == 0) {
        uint64_t steps = sim_board_steps(b);
        uint64_t target = pty_pace_target(&pace, steps, h_s, SERVE_MAX_LAG_S);
        if (target % steps_per_tick == 0) {
            /* The tick of a boundary runs with the step that starts there (sim_board_run): up to
             * the boundary only, a loop that woke for the tick within a step of it would leave the
             * tick for the next wake, a whole period late. */
            target++;
        }
        if (target > steps) {
            sim_board_run(b, target - steps);
        }
        int hup = 0;
        if (revents & POLLIN) {
            hup = pty_drain(uart_fd, pty_rx_at(uart_fd, sim_board_baud(b), uart_in), b, &err);
        }
        hup |= (revents & (POLLHUP | POLLERR)) != 0;
        if (can_revents & (POLLIN | POLLHUP | POLLERR)) {
            can_drain(b, &can, &err);
        }
        if (err == 0 && uart_fd >= 0) {
            err = pty_flush(uart_fd, &out, uart_out, b);
        }
        if (err == 0) {
            err = can_flush(b, &can);
        }
        uint64_t now_steps = sim_board_steps(b);
        uint64_t next_tick = (now_steps / steps_per_tick + 1) * steps_per_tick;
        /* a paced or delayed answer becomes readable between ticks, a paced or delayed request
         * reaches the firmware (delivered as the step after its boundary starts): wake for it */
        next_tick = wake_before(next_tick, now_steps, ceil(sim_board_tx_due_s(b) / h_s));
        next_tick = wake_before(next_tick, now_steps, ceil(sim_board_rx_due_s(b) / h_s) + 1.0);
        if (err == 0) {
            err = pty_alarm_before(&alarm, pty_pace_due_s(&pace, next_tick, h_s), pty_now_s(),
                                   SERVE_MAX_WAIT_S, alarm_revents != 0);
        }
        /* No client on the pty: poll would report HUP at once, so leave it out for one wait
         * instead of spinning (a negative fd is skipped by poll). */
        struct pollfd pfd[3] = {
            {hup ? -1 : uart_fd, POLLIN, 0}, {can.fd, POLLIN, 0}, {alarm.fd, POLLIN, 0}};
        if (out.off != out.len) {
            pfd[0].events |= POLLOUT;
        }
        if (can.out_pending) {
            pfd[1].events |= POLLOUT;
        }
        revents = can_revents = alarm_revents = 0;
        int n = err == 0 ? poll(pfd, 3, -1) : 0;
        if (n < 0 && errno != EINTR) {
            err = -errno;
        } else if (n > 0) {
            revents = pfd[0].revents;
            can_revents = pfd[1].revents;
            alarm_revents = pfd[2].revents;
        }
    }
    pty_alarm_close(&alarm);
    return err;
}

