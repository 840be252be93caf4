"""What every face's protocol client offers the device API: the small surface host.device.Device
is typed against, the identity an axis answers a scan with, and control-table items by name.

    host.dynamixel.client.DynamixelClient   Dynamixel 2.0 over a byte transport (pyserial)
    host.canopen.client.CanopenClient       CANopen CiA 402 over a python-can bus

Both address axes by ID (Dynamixel ID = CANopen node ID) and items by their Dynamixel names.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

from host import control_table
from host.errors import UnknownItem, VerifyError
from host.items import Item


@dataclass(frozen=True)
class PingInfo:
    """An axis as a scan finds it: its ID, Model Number and firmware version."""

    id: int
    model: int
    firmware: int


def resolve_item(item: str | Item) -> Item:
    """The control-table item for a name: "goal_position", "GOAL_POSITION", "goal-position" or
    "Goal Position" all name the same item."""
    if isinstance(item, Item):
        return item
    key = re.sub(r"[\s\-]+", "_", item.strip()).lower()
    try:
        return control_table.BY_NAME[key]
    except KeyError:
        raise UnknownItem(item) from None


def check_read_back(axis_id: int, item: Item, written: int, read: int) -> None:
    """VerifyError naming the item when the value read back after a write is not the one
    written (the device clamped, refused or never got it)."""
    if read != written:
        raise VerifyError(axis_id, item.name, item.address, written, read)


class Link(Protocol):
    """The client's link (a byte transport, a CAN bus): named by `channel` in messages."""

    channel: str


class Client(Protocol):
    """The protocol client a Device drives: axes by ID, items by name, raw writes by address."""

    transport: Link
    alerts: dict[int, bool]  # per ID: did the axis last report a hardware error (alert)

    def ping(self, axis_id: int) -> PingInfo: ...

    def scan(self, timeout_s: float) -> Iterable[PingInfo]: ...

    def read_item(self, axis_id: int, item: str | Item) -> int: ...

    def write_item(self, axis_id: int, item: str | Item, value: int,
                   verify: bool = False) -> None: ...

    def write(self, axis_id: int, address: int, data: bytes, verify: bool = False) -> None: ...

    def close(self) -> None: ...
