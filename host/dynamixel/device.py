"""The device API over Dynamixel Protocol 2.0: goals in one SYNC_WRITE, state in one SYNC_READ.

    import host
    with host.connect("/dev/pts/3") as dev:          # a DynamixelDevice (host.device.Device)
        dev.sync_goals({1: 2048, 2: -512})          # one SYNC_WRITE of Goal Position
        dev.read_state()                            # one SYNC_READ of Moving..Present Position
        dev.set_watchdog(0.1)                       # Bus Watchdog (98)
"""

from __future__ import annotations

import operator
import time
from collections.abc import Iterable, Mapping

from host import control_table as ct
from host.client import resolve_item
from host.device import AxisState, Device
from host.dynamixel.client import DEFAULT_REOPEN_TIMEOUT_S, DEFAULT_RETRIES, DynamixelClient
from host.errors import PortNotFound, UsageError
from host.transport import DEFAULT_BAUDRATE, open_transport

# Moving (122) .. Present Position (132..135): one contiguous block read per axis.
_STATE_ADDR = ct.MOVING.address
_STATE_LEN = ct.PRESENT_POSITION.address + ct.PRESENT_POSITION.size - _STATE_ADDR


def _decode_state(dxl_id: int, block: bytes, hw_error: int, t: float, joint) -> AxisState:
    def field(item) -> int:
        return item.decode(block[item.address - _STATE_ADDR :])

    return AxisState(
        id=dxl_id,
        position=field(ct.PRESENT_POSITION),
        velocity=field(ct.PRESENT_VELOCITY),
        pwm=field(ct.PRESENT_PWM),
        current=field(ct.PRESENT_CURRENT),
        moving=bool(field(ct.MOVING)),
        hardware_error=hw_error,
        t=t,
        joint=joint,
    )


def check_baudrate(baudrate: int) -> None:
    """UsageError for a baud rate that is not a positive integer."""
    try:
        if isinstance(baudrate, bool) or operator.index(baudrate) <= 0:
            raise TypeError
    except TypeError:
        raise UsageError(f"baudrate must be a positive integer, got {baudrate!r}") from None


class DynamixelDevice(Device):
    """A Dynamixel 2.0 bus seen through a DynamixelClient: the axes that answered the scan."""

    client: DynamixelClient
    scan_name = "broadcast PING"

    @classmethod
    def open_client(cls, port: str | None, *, timeout_s: float = 0.1, transport: str = "serial",
                    baudrate: int = DEFAULT_BAUDRATE, retries: int = DEFAULT_RETRIES,
                    reopen_timeout_s: float = DEFAULT_REOPEN_TIMEOUT_S) -> DynamixelClient:
        """A client on `port` (any pyserial port or URL) through the byte transport registered
        as `transport` (host.transport.TRANSPORTS); retries and reopen_timeout_s as
        DynamixelClient's."""
        check_baudrate(baudrate)
        if not port:
            raise PortNotFound("no port given")
        link = open_transport(port, transport, timeout_s=timeout_s, baudrate=baudrate)
        try:
            return DynamixelClient(link, reply_timeout_s=timeout_s, retries=retries,
                                   reopen_timeout_s=reopen_timeout_s)
        except ValueError as exc:
            link.close()
            raise UsageError(str(exc)) from None

    def _send_goals(self, counts: Mapping[int, int]) -> None:
        self.client.sync_write_item(ct.GOAL_POSITION, counts)

    def read_state(self, ids: Iterable[int] | None = None) -> dict[int, AxisState]:
        """One SYNC_READ of Moving..Present Position; Hardware Error Status is read only for axes
        whose status packet carried the alert bit."""
        ids = self._ids(ids)
        blocks = self.client.sync_read(ids, _STATE_ADDR, _STATE_LEN)
        t = time.monotonic()
        return {
            i: _decode_state(
                i,
                block,
                self.client.read_item(i, ct.HARDWARE_ERROR_STATUS) if self.client.alerts[i] else 0,
                t,
                self.axes[i].joint,
            )
            for i, block in blocks.items()
        }

    def set_watchdog(self, timeout_s: float, ids: Iterable[int] | None = None) -> None:
        """Bus Watchdog: stop the axes when no packet arrives for timeout_s (0 disables it and
        clears a tripped watchdog)."""
        raw = resolve_item("bus_watchdog").from_si(timeout_s)
        for i in self._ids(ids):
            self.client.write_item(i, "bus_watchdog", raw)
