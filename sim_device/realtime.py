"""Serve a virtual board on a pseudo-terminal, paced to the wall clock.

The loop runs in C (sim_board_serve, csrc/serve.h): it sleeps in poll() until input or the next
control tick (a timerfd armed once per tick, not a poll timeout armed and cancelled at every
request), advances the virtual clock to the wall clock, feeds the received bytes and writes the
answer at once. Python only starts it in a thread (ctypes releases the GIL) and stops it.

The server keeps its own descriptor of the pty's slave side open for its whole life, so the master
never sees EIO/HUP when a client closes the port, and a client may open and close the port as often
as it likes. The slave is put in raw mode (no echo, no line discipline): a client that opens it
without configuring the terminal (socat, cat) still sees the bytes unchanged.

An `unplug@START+DURATION` fault (sim_device/faults.py) is the USB adapter vanishing and coming
back: at START (board time) the pty is closed -- a client's next read or write fails with EIO, as
on a /dev/ttyUSB0 unplugged -- and on_port(None) told (`hilbridge emulate` removes its --link);
the board runs on, on a new pty nobody knows of, and at START + DURATION on_port(new path) says
where it is (the link made again). Both are logged in `events`, in board time.
"""

from __future__ import annotations

import ctypes
import os
import threading
import tty
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from sim_device.board import Board
from sim_device.faults import ENDS, STARTS, Fault, FaultEvent
from sim_device.native import lib

if TYPE_CHECKING:
    from sim_device.can_bus import CanBus

# how often the unplug schedule looks at the board's clock while it waits (s of wall time)
_SCHEDULE_POLL_S = 0.002


class PtyServer:
    """`with PtyServer(board) as server: server.port` -- the board answers on server.port.

    unplugs: `unplug` Faults (module docstring); on_port(path or None) is called from the
    server's schedule thread when the pty vanishes (None) and when it is back (its new path)."""

    def __init__(self, board: Board, can: CanBus | None = None, unplugs: Sequence[Fault] = (),
                 on_port: Callable[[str | None], None] | None = None) -> None:
        self.board = board
        self.can = can  # the same C loop also serves this CAN bus (sim_board_serve_io)
        self.port: str | None = None
        self._master = self._slave = -1
        self._stop = ctypes.c_int32(0)
        self._thread: threading.Thread | None = None
        self._result = 0
        bad = [f.spec or f.kind for f in unplugs if f.kind != "unplug"]
        if bad:
            raise ValueError(f"fault {bad[0]}: not a fault of the pty server (unplug)")
        self.unplugs = sorted(unplugs, key=lambda f: f.start_s)
        self.on_port = on_port
        self.events: list[FaultEvent] = []  # the unplugs' log, board time
        self._lock = threading.Lock()  # the serve thread and the pty change under it
        self._quit = threading.Event()
        self._schedule: threading.Thread | None = None
        self._switching = False  # the pty being replaced: the server is still running

    def start(self) -> str:
        """Open the pty and start serving; returns the slave's path (e.g. /dev/pts/3)."""
        if self._thread is not None:
            raise RuntimeError("the server is already running")
        self._open_pty()
        self._run()
        if self.unplugs:
            self._quit.clear()
            self._schedule = threading.Thread(target=self._unplug_schedule, daemon=True,
                                              name=f"pty-unplugs {self.port}")
            self._schedule.start()
        return self.port

    def _open_pty(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)

    def _close_pty(self) -> None:
        for fd in (self._master, self._slave):
            os.close(fd)
        self._master = self._slave = -1

    def _run(self) -> None:
        self._stop.value = 0
        self._thread = threading.Thread(target=self._serve, name=f"pty-server {self.port}",
                                        daemon=True)
        self._thread.start()

    def _halt(self) -> None:
        """Stop the serve loop (within a control tick)."""
        self._stop.value = 1
        self._thread.join()
        self._thread = None

    # -- unplug / replug -----------------------------------------------------------------------

    def _unplug_schedule(self) -> None:
        for fault in self.unplugs:
            if not self._wait_board(fault.start_s):
                return
            old = self.port
            if not self._replace_pty():
                return
            self._log(STARTS, f"{old} closed, the board runs on")
            if self.on_port is not None:
                self.on_port(None)
            if not self._wait_board(fault.end_s):
                return
            self._log(ENDS, f"the pty back as {self.port}")
            if self.on_port is not None:
                self.on_port(self.port)

    def _wait_board(self, t_s: float) -> bool:
        """Wait until the board's clock reaches t_s (False: the server stops first). The clock
        is read while the serve thread advances it: one aligned 8-byte load, a value at most a
        step old."""
        while not self._quit.is_set():
            if self.board.time_s >= t_s:
                return True
            self._quit.wait(_SCHEDULE_POLL_S)
        return False

    def _replace_pty(self) -> bool:
        """The serve loop stopped, the pty closed and a new one served (False: stopping, or the
        loop had ended on an error)."""
        with self._lock:
            if self._quit.is_set() or not self.running:
                return False
            self._switching = True
            try:
                self._halt()
                if self._result < 0:
                    return False
                self._close_pty()
                self._open_pty()
                self._run()
            finally:
                self._switching = False
        return True

    def _log(self, what: int, note: str) -> None:
        self.events.append(FaultEvent(self.board.time_s, "unplug", None, what, 0.0, note))

    def _serve(self) -> None:
        can_fd = self.can.board_fd if self.can is not None else -1
        self._result = lib.sim_board_serve_io(self.board.ptr, self._master, can_fd,
                                              ctypes.byref(self._stop))

    def stop(self) -> None:
        """Stop the loop (within a control tick), close the pty. Raises OSError if the loop had
        stopped on a descriptor error."""
        self._quit.set()
        if self._schedule is not None:
            self._schedule.join()
            self._schedule = None
        with self._lock:
            if self._thread is None:
                return
            self._halt()
            self._close_pty()
        if self._result < 0:
            raise OSError(-self._result, f"serving {self.port}: {os.strerror(-self._result)}")

    @property
    def running(self) -> bool:
        return self._switching or (self._thread is not None and self._thread.is_alive())

    def __enter__(self) -> PtyServer:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
