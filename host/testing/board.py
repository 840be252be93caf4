"""The lockstep board of a deterministic test, every wire byte it takes and gives recorded.

    board = TracedBoard(make_board(EmulatorConfig(axes=2)))
    status = board.transact(packet)            # the board's own API, traced
    board.step(0.5)                            # the test owns the clock
    board.axis_state(0).theta_rad              # the shaft; board.set_load_torque(0, 0.01) ...
    dev = board.device()                       # or talk to it as a host does, through its wire
    board.wire()                               # the packets so far, decoded, at virtual times

This is a test bench, as tests/conftest's `board`: it makes the virtual board itself (sim_device),
where the rest of the host reaches a device only through a port. What the test does to the wire
goes through write/read/transact, which TracedBoard records; everything else of the board
(step, axis_state, set_load_torque, inject_encoder_glitch, set_end_effector_wrench, table_read,
...) is the board's own.
"""

from __future__ import annotations

import inspect

from host.testing.emulator import EmulatorConfig, NotSupported
from host.wire.trace import Entry, SerialTap


def avr_unavailable() -> str | None:
    """Why the avr tier cannot run here, or None."""
    from sim_device.avr import unavailable_reason

    return unavailable_reason()


def _accepts(cls, name: str) -> bool:
    return name in inspect.signature(cls.__init__).parameters


def make_board(cfg: EmulatorConfig):
    """A fresh lockstep board as cfg asks: the native Board, or the AvrBoard (tier="avr"; check
    avr_unavailable() first). model=/faults= are passed to the board when its class takes them,
    else refused (NotSupported) as the emulator refuses them."""
    from motor_models.presets import get_preset

    if cfg.tier == "avr":
        from sim_device.avr import AvrBoard as cls
    else:
        from sim_device.board import Board as cls
    extra = {}
    for key, feature in (("model", "X-series compatibility profiles"),
                         ("faults", "fault injection")):
        if getattr(cfg, key):
            if not _accepts(cls, key):
                raise NotSupported(f"{key}= ({feature}) is not supported by this hilbridge's "
                                   f"lockstep board ({cls.__name__} takes no {key}=)")
            extra[key] = getattr(cfg, key)
    if cfg.robot is not None:
        from host.robot import load_description
        from sim_device.robot import robot_axes

        kwargs = robot_axes(load_description(cfg.robot).model())
    else:
        drive = get_preset(cfg.motor or "seed004").drive
        kwargs = {"axes": cfg.axes or 3, "motor": drive}
    return cls(**kwargs, **extra)


class TracedBoard:
    """A lockstep board whose wire traffic is recorded (wire()); every other attribute is the
    board's. Entry times are the board's virtual time."""

    wire_name = "the lockstep board"
    realtime = False

    def __init__(self, board) -> None:
        self.board = board
        self._entries: list[Entry] = []
        self._tap = SerialTap([self._entries.append], t0=0.0, clock=lambda: board.time_s)

    def __getattr__(self, name: str):
        return getattr(self.board, name)

    def __repr__(self) -> str:
        return f"<TracedBoard {type(self.board).__name__} axes={self.board.n_axes}>"

    def write(self, data: bytes) -> None:
        """Bytes into the board's UART (recorded as host -> device)."""
        self._tap.feed("tx", bytes(data))
        self.board.write(data)

    def read(self) -> bytes:
        """The bytes the board sent since the last read (recorded as device -> host)."""
        data = self.board.read()
        if data:
            self._tap.feed("rx", data)
        return data

    def transact(self, packet: bytes, timeout_s: float = 0.1) -> bytes:
        """Board.transact, recorded: the packet, then the status it returns."""
        self._tap.feed("tx", bytes(packet))
        status = self.board.transact(packet, timeout_s)
        self._tap.feed("rx", status)
        return status

    def wire(self) -> list[Entry]:
        """The packets that crossed the board's wire so far, decoded (a packet still partial is
        not among them)."""
        return list(self._entries)

    def client(self, reply_timeout_s: float = 0.01):
        """A host.dynamixel.client.DynamixelClient on this board's wire (lockstep: waiting for an
        answer steps the board)."""
        from host.dynamixel.client import DynamixelClient
        from host.tuning.lockstep import LockstepTransport

        return DynamixelClient(LockstepTransport(self, baudrate=self.board.baud),
                               reply_timeout_s=reply_timeout_s)

    def device(self, reply_timeout_s: float = 0.01):
        """A host.dynamixel.device.DynamixelDevice of the board's axes (IDs 1..n_axes) on its
        wire: the host API, in lockstep."""
        from host.dynamixel.device import DynamixelDevice

        return DynamixelDevice(self.client(reply_timeout_s), ids=range(1, self.n_axes + 1))

    def close(self) -> None:
        self.board.close()


__all__ = ["NotSupported", "TracedBoard", "avr_unavailable", "make_board"]
