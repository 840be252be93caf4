"""Byte transports, python-can style: a small base class and implementations chosen by name.

with open_transport("/dev/pts/3") as t:          # or "socket://127.0.0.1:5000", "loop://"
    t.write(packet); data = t.read(11)
"""

from __future__ import annotations

import errno
import fcntl
import os
import select
import termios
import time

import serial

from host.errors import PortError, PortNotFound

DEFAULT_BAUDRATE = 1_000_000  # Baud Rate (8) default 3 = 1 Mbps


class Transport:
    """A byte stream to a device. read() returns at most n bytes, fewer only after `timeout_s`."""

    name = "base"
    reopenable = False  # reopen() can open the channel again

    def __init__(self, channel: str, timeout_s: float):
        self.channel = channel
        self.timeout_s = timeout_s

    def write(self, data: bytes) -> None:
        raise NotImplementedError

    def read(self, n: int) -> bytes:
        raise NotImplementedError

    def reset_input(self) -> None:
        """Drop bytes already received (stale answers) before a new request."""
        raise NotImplementedError

    def reopen(self) -> None:
        """Close the link and open the same channel again with the same options (after an I/O
        error: a USB adapter unplugged and back); TransportError while it is not there."""
        raise PortError(f"{self.channel}: the {self.name} transport cannot be reopened")

    def set_timeout(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.channel!r})"


class SerialTransport(Transport):
    """Any pyserial port or URL: /dev/ttyUSB0, /dev/pts/N, socket://host:port, loop://, rfc2217://.

    On a POSIX device node (a tty, a pty) pyserial opens and configures the port, and the bytes
    move through its non-blocking descriptor directly: a write is one write(2) (pyserial follows
    each one with a select(2) for room in the buffer, a second system call and often a context
    switch, before it returns), a read tries read(2) first and waits in select(2) only when nothing
    is there yet. Same results and errors as pyserial's read/write; URLs go through pyserial."""

    name = "serial"
    reopenable = True

    def __init__(self, channel: str, timeout_s: float = 0.1, baudrate: int = DEFAULT_BAUDRATE):
        super().__init__(channel, timeout_s)
        self.baudrate = baudrate
        self._open()

    def _open(self) -> None:
        channel, timeout_s, baudrate = self.channel, self.timeout_s, self.baudrate
        if "://" not in channel and not os.path.exists(channel):
            raise PortNotFound(f"port {channel} does not exist")
        # a bus has one master: lock device nodes (flock) so a second host fails clearly
        # instead of interleaving its packets with ours
        lock = {} if "://" in channel else {"exclusive": True}
        try:
            self.serial = serial.serial_for_url(
                channel,
                baudrate=baudrate,
                timeout=timeout_s,
                write_timeout=max(timeout_s, 1.0),
                **lock,
            )
        except serial.SerialException as exc:
            if "exclusively lock" in str(exc):
                raise PortError(f"port {channel} is in use by another program") from exc
            cause = exc.__cause__ or exc.__context__
            if isinstance(cause, OSError) and cause.errno in (errno.ENOENT, errno.ENXIO):
                raise PortNotFound(f"port {channel} does not exist") from exc
            if isinstance(cause, ConnectionRefusedError) or "refused" in str(exc).lower():
                raise PortNotFound(f"nothing listens at {channel}") from exc
            raise PortError(f"cannot open {channel}: {exc}") from exc
        except (ValueError, OSError) as exc:
            raise PortError(f"cannot open {channel}: {exc}") from exc
        self._fd = self._nonblocking_fd()

    def _nonblocking_fd(self) -> int | None:
        """The port's descriptor when it is a POSIX serial port left non-blocking, else None."""
        fd = getattr(self.serial, "fd", None)
        if not isinstance(self.serial, serial.Serial) or not isinstance(fd, int):
            return None
        return fd if fcntl.fcntl(fd, fcntl.F_GETFL) & os.O_NONBLOCK else None

    def write(self, data: bytes) -> None:
        try:
            if self._fd is None:
                self.serial.write(data)
            else:
                self._write_fd(memoryview(data))
        except (serial.SerialException, OSError) as exc:
            raise PortError(f"write to {self.channel} failed: {exc}") from exc

    def _write_fd(self, data: memoryview) -> None:
        deadline = None
        while data:
            try:
                data = data[os.write(self._fd, data):]
                continue
            except BlockingIOError:
                pass  # the output buffer is full: wait for room, within the write timeout
            now = time.monotonic()
            if deadline is None:
                deadline = now + self.serial.write_timeout
            if now >= deadline or not select.select([], [self._fd], [], deadline - now)[1]:
                raise serial.SerialTimeoutException("Write timeout")

    def read(self, n: int) -> bytes:
        try:
            return self.serial.read(n) if self._fd is None else self._read_fd(n)
        except (serial.SerialException, OSError) as exc:
            raise PortError(f"read from {self.channel} failed: {exc}") from exc

    def _read_fd(self, n: int) -> bytes:
        # pyserial leaves VMIN = VTIME = 0: read(2) returns b"" (or EAGAIN) when nothing is there
        got = b""
        deadline = None
        polled = False  # select(2) said readable since the last read
        while len(got) < n:
            try:
                chunk = os.read(self._fd, n - len(got))
            except BlockingIOError:
                chunk = b""
            if chunk:
                got += chunk
                polled = False
                continue
            if polled:  # pyserial's words for it
                raise serial.SerialException(
                    "device reports readiness to read but returned no data "
                    "(device disconnected or multiple access on port?)"
                )
            now = time.monotonic()
            if deadline is None:
                deadline = now + self.timeout_s
            if now >= deadline or not select.select([self._fd], [], [], deadline - now)[0]:
                break
            polled = True
        return got

    def reset_input(self) -> None:
        try:
            self.serial.reset_input_buffer()
        except (serial.SerialException, OSError, termios.error) as exc:  # (a vanished tty)
            raise PortError(f"flushing {self.channel} failed: {exc}") from exc

    def reopen(self) -> None:
        try:
            self.serial.close()
        except (serial.SerialException, OSError):
            pass  # the device has gone already: its descriptor is closed all the same
        self._fd = None  # (until opened again: the number may be another file's by then)
        self._open()

    def set_timeout(self, timeout_s: float) -> None:
        # pyserial reconfigures the tty on every assignment: only assign on change
        if timeout_s != self.timeout_s:
            self.serial.timeout = timeout_s
            self.timeout_s = timeout_s

    def close(self) -> None:
        self.serial.close()


TRANSPORTS: dict[str, type[Transport]] = {SerialTransport.name: SerialTransport}


def open_transport(channel: str, interface: str = "serial", **options) -> Transport:
    """Open `channel` with the transport registered as `interface` (see TRANSPORTS)."""
    try:
        cls = TRANSPORTS[interface]
    except KeyError:
        raise PortError(
            f"unknown interface {interface!r} (known: {', '.join(sorted(TRANSPORTS))})"
        ) from None
    return cls(channel, **options)
