"""A byte transport to a device stepped in lockstep: its time is virtual and advances only when the
host waits for it.

    transport = LockstepTransport(board)            # board: write(bytes), read() -> bytes,
    dev = Device(DynamixelClient(transport))        #        step(seconds)
    transport.sleep(0.01)                           # 10 ms of the device's time, not the host's

The device behind it may be anything with those three methods (sim_device.board.Board has them);
nothing else of it is used, so the host talks to it through its wire bytes only, as to a real
board. Waiting for an answer (read) steps the device a quantum at a time until the bytes are there
or the reply timeout has passed in virtual time, so an exchange costs what the device's link makes
it cost (with a paced UART, 10 bit times per byte) and the host's own speed never shows: the
experiments run deterministically and as fast as the device can be stepped. Given the link's
baudrate, read skips the quanta in which the bytes it waits for cannot all have arrived (n more
bytes take at least n - 1 byte times after the first), in one step: the same quantum ends the
wait as when stepped one by one, so the same bytes arrive at the same virtual times.

`now()` and `sleep(s)` are the transport's clock; host code that must pace itself (the tuner's
experiments) uses them instead of time.monotonic/time.sleep (see WallClock for a realtime port).
"""

from __future__ import annotations

import errno
import math
import time

from host.errors import PortError, PortNotFound
from host.transport import Transport

DEFAULT_QUANTUM_S = 50e-6  # the emulator's physics step: the finest time a board steps by


class WallClock:
    """now()/sleep() of a realtime port: the host's monotonic clock."""

    realtime = True

    @staticmethod
    def now() -> float:
        return time.monotonic()

    @staticmethod
    def sleep(seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


def clock_of(transport: Transport):
    """The clock a device on this transport runs by: its own (lockstep) or the wall clock."""
    return transport if isinstance(transport, LockstepTransport) else WallClock()


class LockstepTransport(Transport):
    """Transport over an object with write(bytes), read() -> bytes and step(seconds).

    quantum_s: the step the device is advanced by while the host waits (a multiple of the board's
    physics step, so the transport's clock and the board's agree exactly). baudrate: the link's
    rate, bit/s, 10 bits a byte (None: the transport assumes nothing of it)."""

    name = "lockstep"
    realtime = False

    def __init__(
        self,
        board,
        timeout_s: float = 0.1,
        quantum_s: float = DEFAULT_QUANTUM_S,
        channel: str = "lockstep",
        baudrate: int | None = None,
    ):
        super().__init__(channel, timeout_s)
        for method in ("write", "read", "step"):
            if not callable(getattr(board, method, None)):
                raise TypeError(f"a lockstep device needs write/read/step; it has no {method}()")
        if not quantum_s > 0:
            raise ValueError(f"quantum_s must be > 0, got {quantum_s}")
        if baudrate is not None and not baudrate > 0:
            raise ValueError(f"baudrate must be > 0, got {baudrate}")
        self.board = board
        self.quantum_s = quantum_s
        self._byte_quanta = 10.0 / baudrate / quantum_s if baudrate else 0.0
        self._quanta = 0  # virtual time elapsed, in quanta (integer: no drift)
        self._rx = bytearray()

    @property
    def reopenable(self) -> bool:
        """A board that can unplug its link (sim_device's link_up) can be opened again."""
        return hasattr(self.board, "link_up")

    def _check_link(self) -> None:
        if not getattr(self.board, "link_up", True):
            raise PortError(f"{self.channel}: [Errno {errno.EIO}] the link is unplugged")

    def reopen(self) -> None:
        """The link again once the board's unplug fault has ended (PortNotFound before)."""
        if not getattr(self.board, "link_up", True):
            raise PortNotFound(f"port {self.channel} does not exist (unplugged)")

    def now(self) -> float:
        """Virtual time since the transport was opened, s."""
        return self._quanta * self.quantum_s

    def _advance(self, quanta: int) -> None:
        if quanta > 0:
            self.board.step(quanta * self.quantum_s)
            self._quanta += quanta

    def sleep(self, seconds: float) -> None:
        """Let the device run for `seconds` of its time (rounded to whole quanta)."""
        self._advance(round(seconds / self.quantum_s))

    def write(self, data: bytes) -> None:
        self._check_link()
        self.board.write(bytes(data))

    def read(self, n: int) -> bytes:
        """Up to n bytes; fewer only after timeout_s of virtual time."""
        self._check_link()
        deadline = self._quanta + math.ceil(self.timeout_s / self.quantum_s)
        while True:
            self._rx += self.board.read()
            if len(self._rx) >= n or self._quanta >= deadline:
                break
            # the last of the missing bytes leaves the device no sooner than (missing - 1) byte
            # times from now (the first may be all but sent): no quantum before that ends the wait
            skip = math.floor((n - len(self._rx) - 1) * self._byte_quanta)
            self._advance(max(1, min(skip, deadline - self._quanta)))
        out = bytes(self._rx[:n])
        del self._rx[:n]
        return out

    def reset_input(self) -> None:
        self.board.read()
        self._rx.clear()

    def close(self) -> None:
        """The device belongs to whoever made it (it may outlive the transport): nothing to do."""
