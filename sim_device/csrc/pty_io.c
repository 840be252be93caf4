/* pty_io.c -- see pty_io.h. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include "pty_io.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

int pty_set_nonblock(int fd)
{
    int flags = fcntl(fd, F_GETFL);
    return (flags < 0 || fcntl(fd, F_SETFL, flags | O_NONBLOCK) < 0) ? -errno : 0;
}

int pty_drain(int fd, pty_rx_fn rx, void *board, int *err)
{
    uint8_t buf[4096];
    for (;;) {
        ssize_t r = read(fd, buf, sizeof buf);
        if (r > 0) {
            rx(board, buf, (uint32_t)r);
            if ((size_t)r < sizeof buf) {
                return 0; /* the pty held no more: a second read would only say EAGAIN */
            }
        } else if (r < 0 && errno == EINTR) {
            continue;
        } else if (r < 0 && errno == EIO) {
            return 1;
        } else {
            if (r < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
                *err = -errno;
            }
            return 0;
        }
    }
}

int pty_flush(int fd, pty_out_t *out, pty_tx_fn tx, void *board)
{
    for (;;) {
        if (out->off == out->len) {
            out->off = 0;
            out->len = tx(board, out->buf, sizeof out->buf);
            if (out->len == 0) {
                return 0;
            }
        }
        ssize_t w = write(fd, out->buf + out->off, out->len - out->off);
        if (w > 0) {
            out->off += (uint32_t)w;
        } else if (w < 0 && errno == EINTR) {
            continue;
        } else if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
            return 0;
        } else if (w < 0 && errno == EIO) {
            out->off = out->len; /* nobody on the other side: the bytes are lost, as on a wire */
        } else {
            return w < 0 ? -errno : 0;
        }
    }
}

double pty_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void pty_pace_start(pty_pace_t *p, uint64_t steps)
{
    p->t0_s = pty_now_s();
    p->steps0 = steps;
}

uint64_t pty_pace_target(pty_pace_t *p, uint64_t steps, double h_s, double max_lag_s)
{
    double elapsed = pty_now_s() - p->t0_s;
    double lag = elapsed - (double)(steps - p->steps0) * h_s;
    if (lag > max_lag_s) {
        p->t0_s += lag - max_lag_s;
        elapsed -= lag - max_lag_s;
    }
    return p->steps0 + (uint64_t)(elapsed / h_s);
}

double pty_pace_wait_s(const pty_pace_t *p, uint64_t step, double h_s, double max_s)
{
    double wait = (double)(step - p->steps0) * h_s - (pty_now_s() - p->t0_s);
    return wait < 0.0 ? 0.0 : (wait > max_s ? max_s : wait);
}

double pty_pace_due_s(const pty_pace_t *p, uint64_t step, double h_s)
{
    return p->t0_s + (double)(step - p->steps0) * h_s;
}

int pty_alarm_open(pty_alarm_t *a)
{
    a->armed_s = -1.0;
    a->fd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    return a->fd < 0 ? -errno : 0;
}

int pty_alarm_before(pty_alarm_t *a, double at_s, double now_s, double max_s, int fired)
{
    if (at_s > now_s + max_s) {
        at_s = now_s + max_s;
    }
    if (!fired && a->armed_s > now_s && a->armed_s <= at_s) {
        return 0; /* a wake-up no later than at_s is pending */
    }
    /* A deadline already past fires at once; setting it also clears the fd's expiry.  (A zero
     * it_value would disarm it instead: the monotonic clock is never there.) */
    double whole_s = floor(at_s);
    struct itimerspec spec = {{0, 0}, {(time_t)whole_s, (long)((at_s - whole_s) * 1e9)}};
    if (timerfd_settime(a->fd, TFD_TIMER_ABSTIME, &spec, NULL) < 0) {
        return -errno;
    }
    a->armed_s = at_s;
    return 0;
}

void pty_alarm_close(pty_alarm_t *a)
{
    if (a->fd >= 0) {
        close(a->fd);
    }
    a->fd = -1;
}
