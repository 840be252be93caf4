"""Dynamixel Protocol 2.0 master over a Transport: one method per instruction, errors raised.

client = DynamixelClient(open_transport("/dev/pts/3"))
client.ping(1)                                   # PingInfo(id=1, model=18498, firmware=1)
client.write_item(1, "torque_enable", 1)
client.sync_write_item("goal_position", {1: 2048, 2: -512})
client.sync_read_item([1, 2], "present_position")   # {1: 2040, 2: -509}
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping

from host.client import PingInfo, resolve_item
from host.dynamixel import protocol as p
from host.errors import CorruptResponse, NoResponse, device_error
from host.items import Item
from host.transport import Transport

_STATUS_LEN = 11  # a status packet without parameters: header, ID, LEN, INST, ERR, CRC


def _u16(value: int) -> bytes:
    return bytes([value & 0xFF, (value >> 8) & 0xFF])


class DynamixelClient:
    """Protocol 2.0 master. Unicast instructions wait for the status packet and raise NoResponse,
    CorruptResponse or a DeviceError subclass; broadcast and SYNC/BULK_WRITE get no answer.

    reply_timeout_s bounds the wait for each expected status packet."""

    def __init__(self, transport: Transport, reply_timeout_s: float = 0.1):
        self.transport = transport
        self.reply_timeout_s = reply_timeout_s
        transport.set_timeout(reply_timeout_s)
        self.parser = p.StatusParser()
        self.alerts: dict[int, bool] = {}  # per ID: alert bit of its last status
        self._dirty = False  # a failed exchange may have left bytes on the line

    # -- packet exchange ------------------------------------------------------------------------

    def _send(self, dxl_id: int, instruction: int, params: bytes = b"") -> None:
        if self._dirty or self.parser.buf:
            self.transport.reset_input()
            self.parser.clear()
            self._dirty = False
        self.transport.write(p.build_packet(dxl_id, instruction, params))

    def _receive(self, dxl_id: int, instruction: int, expect: int = 0) -> p.Status:
        """The status of dxl_id. expect: the bytes the answers still to come should take (unstuffed,
        no errors); asking for them in one read saves a system call per packet, and a shorter
        answer (an error status) costs nothing but the reply timeout."""
        parser = self.parser
        lost_before = parser.dropped
        deadline = None  # set before the first read: answers already parsed cost no clock read
        while True:
            status = parser.next()
            if status is not None:
                if status.id != dxl_id:  # a late answer to an earlier request
                    continue
                self.alerts[dxl_id] = status.alert
                if status.code:
                    self._dirty = True
                    raise device_error(status.code, dxl_id, self._name(instruction), status.alert)
                return status
            if deadline is None:
                deadline = time.monotonic() + self.reply_timeout_s
            data = self.transport.read(max(parser.needed(), expect - len(parser.buf)))
            if data:
                parser.feed(data)
            elif time.monotonic() >= deadline:
                self._dirty = True
                name = self._name(instruction)
                if parser.dropped > lost_before or parser.buf:
                    raise CorruptResponse(
                        f"ID {dxl_id}: {name} answer was corrupted "
                        f"({parser.crc_errors} CRC errors so far)"
                    )
                raise NoResponse(dxl_id, name, self.reply_timeout_s)

    @staticmethod
    def _name(instruction: int) -> str:
        return p.INSTRUCTION_NAMES.get(instruction, hex(instruction))

    def _transact(
        self, dxl_id: int, instruction: int, params: bytes = b"", answer_len: int = 0
    ) -> p.Status | None:
        self._send(dxl_id, instruction, params)
        if dxl_id == p.BROADCAST_ID:
            return None
        return self._receive(dxl_id, instruction, _STATUS_LEN + answer_len)

    # -- instructions ---------------------------------------------------------------------------

    def ping(self, dxl_id: int) -> PingInfo:
        status = self._transact(dxl_id, p.PING, answer_len=3)
        if status is None:
            raise ValueError("ping the broadcast ID with scan()")
        return self._ping_info(status)

    @staticmethod
    def _ping_info(status: p.Status) -> PingInfo:
        if len(status.params) < 3:
            raise CorruptResponse(f"ID {status.id}: PING status has {len(status.params)} params")
        prm = status.params
        return PingInfo(status.id, prm[0] | (prm[1] << 8), prm[2])

    def scan(self, timeout_s: float = 0.1) -> list[PingInfo]:
        """Broadcast PING: every device answers; collect answers until the line is quiet for
        timeout_s. Sorted by ID."""
        self._send(p.BROADCAST_ID, p.PING)
        found: dict[int, PingInfo] = {}
        self.transport.set_timeout(timeout_s)
        try:
            while True:
                status = self.parser.next()
                if status is not None:
                    found[status.id] = self._ping_info(status)
                    continue
                data = self.transport.read(self.parser.needed())
                if not data:
                    break
                self.parser.feed(data)
        finally:
            self.transport.set_timeout(self.reply_timeout_s)
        if self.parser.buf:
            self._dirty = True
        return [found[k] for k in sorted(found)]

    def read(self, dxl_id: int, address: int, length: int) -> bytes:
        status = self._transact(dxl_id, p.READ, _u16(address) + _u16(length), length)
        return self._check_length(status, length, "READ")

    @staticmethod
    def _check_length(status: p.Status, length: int, name: str) -> bytes:
        if len(status.params) != length:
            raise CorruptResponse(
                f"ID {status.id}: {name} returned {len(status.params)} bytes, expected {length}"
            )
        return status.params

    def write(self, dxl_id: int, address: int, data: bytes) -> None:
        self._transact(dxl_id, p.WRITE, _u16(address) + bytes(data))

    def reg_write(self, dxl_id: int, address: int, data: bytes) -> None:
        """Register a write, executed on ACTION."""
        self._transact(dxl_id, p.REG_WRITE, _u16(address) + bytes(data))

    def action(self, dxl_id: int = p.BROADCAST_ID) -> None:
        self._transact(dxl_id, p.ACTION)

    def reboot(self, dxl_id: int) -> None:
        self._transact(dxl_id, p.REBOOT)

    def factory_reset(self, dxl_id: int, option: int = 0xFF) -> None:
        """option 0xFF: everything; 0x01: all but ID; 0x02: all but ID and baud rate."""
        self._transact(dxl_id, p.FACTORY_RESET, bytes([option]))

    def sync_read(self, ids: Iterable[int], address: int, length: int) -> dict[int, bytes]:
        """One SYNC_READ; the devices answer in the order of ids."""
        ids = list(ids)
        self.sync_read_request(ids, address, length)
        return self.sync_read_answers(ids, length)

    def sync_read_request(self, ids: Iterable[int], address: int, length: int) -> None:
        """The SYNC_READ instruction alone; sync_read_answers collects its answers. A host on
        several buses sends each bus its request before waiting for any answer, so the buses'
        exchanges overlap as they do on separate wires."""
        self._send(p.BROADCAST_ID, p.SYNC_READ, _u16(address) + _u16(length) + bytes(list(ids)))

    def sync_read_answers(self, ids: Iterable[int], length: int) -> dict[int, bytes]:
        """The answers to the last sync_read_request, in the order of ids."""
        ids = list(ids)
        each = _STATUS_LEN + length
        return {
            i: self._check_length(
                self._receive(i, p.SYNC_READ, each * (len(ids) - k)), length, "SYNC_READ"
            )
            for k, i in enumerate(ids)
        }

    def sync_write(self, address: int, length: int, data: Mapping[int, bytes]) -> None:
        params = bytearray(_u16(address) + _u16(length))
        for dxl_id, value in data.items():
            if len(value) != length:
                raise ValueError(f"SYNC_WRITE data for ID {dxl_id} is not {length} bytes")
            params += bytes([dxl_id]) + value
        self._send(p.BROADCAST_ID, p.SYNC_WRITE, bytes(params))

    def bulk_read(self, requests: Iterable[tuple[int, int, int]]) -> dict[int, bytes]:
        """BULK_READ of (id, address, length) blocks; one block per ID."""
        requests = list(requests)
        params = b"".join(bytes([i]) + _u16(a) + _u16(n) for i, a, n in requests)
        self._send(p.BROADCAST_ID, p.BULK_READ, params)
        lens = [_STATUS_LEN + n for _, _, n in requests]
        return {
            i: self._check_length(self._receive(i, p.BULK_READ, sum(lens[k:])), n, "BULK_READ")
            for k, (i, _, n) in enumerate(requests)
        }

    def bulk_write(self, blocks: Iterable[tuple[int, int, bytes]]) -> None:
        """BULK_WRITE of (id, address, data) blocks."""
        params = b"".join(bytes([i]) + _u16(a) + _u16(len(d)) + bytes(d) for i, a, d in blocks)
        self._send(p.BROADCAST_ID, p.BULK_WRITE, params)

    # -- by control-table item ------------------------------------------------------------------

    def read_item(self, dxl_id: int, item: str | Item) -> int:
        it = resolve_item(item)
        return it.decode(self.read(dxl_id, it.address, it.size))

    def write_item(self, dxl_id: int, item: str | Item, value: int) -> None:
        """Write a raw value; outside the item's range it is refused before sending
        (ValueOutOfRange)."""
        it = resolve_item(item)
        self.write(dxl_id, it.address, it.encode(it.check(value)))

    def read_item_si(self, dxl_id: int, item: str | Item) -> float:
        it = resolve_item(item)
        return it.to_si(self.read_item(dxl_id, it))

    def write_item_si(self, dxl_id: int, item: str | Item, value: float) -> None:
        it = resolve_item(item)
        self.write_item(dxl_id, it, it.from_si(value))

    def sync_read_item(self, ids: Iterable[int], item: str | Item) -> dict[int, int]:
        it = resolve_item(item)
        return {i: it.decode(d) for i, d in self.sync_read(ids, it.address, it.size).items()}

    def sync_write_item(self, item: str | Item, values: Mapping[int, int]) -> None:
        it = resolve_item(item)
        self.sync_write(it.address, it.size, {i: it.encode(it.check(v)) for i, v in values.items()})

    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> DynamixelClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
