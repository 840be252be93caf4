"""A transparent pty in front of a device node: a program opens the pty, the proxy opens the
device, every byte goes through unchanged and a tap (host.wire.trace.SerialTap) sees it.

    with PtyProxy("/dev/ttyUSB0", tap=tap) as proxy:   # or the emulator's /dev/pts/N
        run_my_program(proxy.port)                     # e.g. /dev/pts/9

As sim_device.realtime.PtyServer, the proxy keeps its own descriptor of the pty's slave side
open, so a program may open and close the port as often as it likes, and the slave is raw (no
echo, no line discipline). The device is opened as host.transport opens a port (pyserial, an
exclusive lock on the node: one master on a bus) at the link's baud rate; the pty side has no
baud rate. A program that changes the link's rate (Baud Rate, 8) leaves the proxy behind: restart
it with the new --baud.
"""

from __future__ import annotations

import errno
import os
import select
import threading
import time
import tty

from host.errors import PortError
from host.transport import DEFAULT_BAUDRATE, SerialTransport

# bytes the device sent that the program on the pty has not read: past this the oldest go (a
# program that never reads its port must not make the proxy grow without bound)
PTY_BACKLOG_MAX = 1 << 20
_CHUNK = 4096
_IDLE_POLL_S = 0.01  # the loop wakes this often without bytes, to give up partial packets


class PtyProxy:
    """A pty whose traffic goes to and from `device` (a tty or pty path), seen by `tap`."""

    def __init__(self, device: str, tap=None, baudrate: int = DEFAULT_BAUDRATE) -> None:
        if "://" in device:
            raise PortError(f"the proxy needs a device node (a tty or pty), not the URL {device}")
        self.device = device
        self.tap = tap
        self.baudrate = baudrate
        self.port: str | None = None
        self.error: str | None = None  # why the loop stopped, if the device failed
        self.dropped = 0  # bytes for the pty dropped past PTY_BACKLOG_MAX
        self._transport: SerialTransport | None = None
        self._master = self._slave = self._dev = -1
        self._wake_r = self._wake_w = -1
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> str:
        """Open the device and the pty and start forwarding; returns the pty's path."""
        if self._thread is not None:
            raise RuntimeError("the proxy is already running")
        self._transport = SerialTransport(self.device, timeout_s=0, baudrate=self.baudrate)
        try:
            self._dev = self._transport.serial.fileno()
            os.set_blocking(self._dev, False)
            self._master, self._slave = os.openpty()
            tty.setraw(self._slave)
            os.set_blocking(self._master, False)
            self.port = os.ttyname(self._slave)
            self._wake_r, self._wake_w = os.pipe()
        except OSError as exc:
            self._close()
            raise PortError(f"cannot proxy {self.device}: {exc.strerror or exc}") from None
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, daemon=True,
                                        name=f"pty proxy {self.port} -> {self.device}")
        self._thread.start()
        return self.port

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self) -> None:
        """Stop forwarding, hand the tap what is buffered, close everything."""
        if self._thread is None:
            return
        self._stop.set()
        os.write(self._wake_w, b"\0")
        self._thread.join()
        self._thread = None
        if self.tap is not None:
            self.tap.close()
        self._close()

    def _close(self) -> None:
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = self._wake_r = self._wake_w = -1
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    def __enter__(self) -> PtyProxy:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- the loop --
    def _loop(self) -> None:
        to_dev, to_pty = bytearray(), bytearray()
        try:
            while not self._stop.is_set():
                writers = ([self._dev] if to_dev else []) + ([self._master] if to_pty else [])
                ready, writable, _ = select.select([self._master, self._dev, self._wake_r],
                                                   writers, [], _IDLE_POLL_S)
                now = time.monotonic()
                # bytes first go on, then the tap sees them: decoding adds no latency
                seen = []
                if self._master in ready:
                    seen.append(("tx", self._pass(self._master, to_dev)))
                if self._dev in ready:
                    seen.append(("rx", self._pass(self._dev, to_pty)))
                self._flush(self._dev, to_dev)
                self._flush(self._master, to_pty)
                if self.tap is not None:
                    for direction, data in seen:
                        if data:
                            self.tap.feed(direction, data, now)
                if len(to_pty) > PTY_BACKLOG_MAX:
                    excess = len(to_pty) - PTY_BACKLOG_MAX
                    del to_pty[:excess]
                    self.dropped += excess
                if self.tap is not None:
                    self.tap.idle(now)
        except OSError as exc:
            self.error = f"{self.device}: {exc.strerror or exc}"

    def _pass(self, fd: int, out: bytearray) -> bytes:
        """What fd has, queued on out for the other side (returned, for the tap)."""
        try:
            data = os.read(fd, _CHUNK)
        except BlockingIOError:
            return b""
        except OSError as exc:
            if fd == self._master and exc.errno == errno.EIO:
                return b""  # cannot happen while the slave is held open; never fatal
            raise
        if not data:
            raise OSError(errno.ENODEV, "the device closed")
        out += data
        return data

    @staticmethod
    def _flush(fd: int, out: bytearray) -> None:
        while out:
            try:
                n = os.write(fd, out)
            except BlockingIOError:
                return
            del out[:n]


class RecordingProxy:
    """A PtyProxy whose traffic goes to sinks (a printer, a ring of entries) and, with `trace`,
    to a trace file; CAN buses can be watched into the same trace and sinks (watch_can).

    with RecordingProxy("/dev/ttyUSB0", trace="session.jsonl") as rec:
        run_my_program(rec.port)
    """

    def __init__(self, device: str, trace=None, sinks=(), baudrate: int = DEFAULT_BAUDRATE,
                 **header) -> None:
        from host.wire.trace import SerialTap, TraceWriter

        self.t0 = time.monotonic()
        self.writer = TraceWriter(trace, device=device, **header) if trace else None
        self.sinks = [*sinks, *([self.writer] if self.writer else [])]
        self.proxy = PtyProxy(device, SerialTap(self.sinks, t0=self.t0), baudrate)
        self._can: list = []  # (CanTap, bus) pairs

    @property
    def port(self) -> str | None:
        return self.proxy.port

    @property
    def error(self) -> str | None:
        return self.proxy.error or next((tap.error for tap, _ in self._can if tap.error), None)

    @property
    def running(self) -> bool:
        return self.proxy.running and all(tap.running for tap, _ in self._can)

    def start(self) -> str:
        try:
            return self.proxy.start()
        except BaseException:
            self.stop()
            raise

    def watch_can(self, bus, own: bool = False, batch_s: float = 0.0) -> None:
        """Record the frames python-can `bus` receives; own: stop() shuts the bus down;
        batch_s: host.wire.trace.CanTap's."""
        from host.wire.trace import CanTap

        tap = CanTap(self.sinks, t0=self.t0, batch_s=batch_s)
        tap.watch(bus)
        self._can.append((tap, bus if own else None))

    def stop(self) -> None:
        self.proxy.stop()
        for tap, owned in self._can:
            tap.stop()
            if owned is not None:
                owned.shutdown()
        self._can.clear()
        if self.writer is not None:
            self.writer.close()

    def __enter__(self) -> RecordingProxy:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
