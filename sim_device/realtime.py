"""Serve a virtual board on a pseudo-terminal, paced to the wall clock.

The loop runs in C (sim_board_serve, csrc/serve.h): it sleeps in poll() until input or the next
control tick (a timerfd armed once per tick, not a poll timeout armed and cancelled at every
request), advances the virtual clock to the wall clock, feeds the received bytes and writes the
answer at once. Python only starts it in a thread (ctypes releases the GIL) and stops it.

The server keeps its own descriptor of the pty's slave side open for its whole life, so the master
never sees EIO/HUP when a client closes the port, and a client may open and close the port as often
as it likes. The slave is put in raw mode (no echo, no line discipline): a client that opens it
without configuring the terminal (socat, cat) still sees the bytes unchanged.
"""

from __future__ import annotations

import ctypes
import os
import threading
import tty
from typing import TYPE_CHECKING

from sim_device.board import Board
from sim_device.native import lib

if TYPE_CHECKING:
    from sim_device.can_bus import CanBus


class PtyServer:
    """`with PtyServer(board) as server: server.port` -- the board answers on server.port."""

    def __init__(self, board: Board, can: CanBus | None = None) -> None:
        self.board = board
        self.can = can  # the same C loop also serves this CAN bus (sim_board_serve_io)
        self.port: str | None = None
        self._master = self._slave = -1
        self._stop = ctypes.c_int32(0)
        self._thread: threading.Thread | None = None
        self._result = 0

    def start(self) -> str:
        """Open the pty and start serving; returns the slave's path (e.g. /dev/pts/3)."""
        if self._thread is not None:
            raise RuntimeError("the server is already running")
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._stop.value = 0
        self._thread = threading.Thread(target=self._serve, name=f"pty-server {self.port}",
                                        daemon=True)
        self._thread.start()
        return self.port

    def _serve(self) -> None:
        can_fd = self.can.board_fd if self.can is not None else -1
        self._result = lib.sim_board_serve_io(self.board.ptr, self._master, can_fd,
                                              ctypes.byref(self._stop))

    def stop(self) -> None:
        """Stop the loop (within a control tick), close the pty. Raises OSError if the loop had
        stopped on a descriptor error."""
        if self._thread is None:
            return
        self._stop.value = 1
        self._thread.join()
        self._thread = None
        for fd in (self._master, self._slave):
            os.close(fd)
        self._master = self._slave = -1
        if self._result < 0:
            raise OSError(-self._result, f"serving {self.port}: {os.strerror(-self._result)}")

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> PtyServer:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
