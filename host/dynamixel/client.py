"""Dynamixel Protocol 2.0 master over a Transport: one method per instruction, errors raised.

client = DynamixelClient(open_transport("/dev/pts/3"))
client.ping(1)                                   # PingInfo(id=1, model=18498, firmware=1)
client.write_item(1, "torque_enable", 1)
client.sync_write_item("goal_position", {1: 2048, 2: -512})
client.sync_read_item([1, 2], "present_position")   # {1: 2040, 2: -509}
with client.batch():                                # both packets in one write
    client.sync_write_item("goal_position", {1: 2048, 2: -512})
    client.sync_read_item([1, 2], "present_position")
client.write_item(1, "profile_velocity", 300, verify=True)   # VerifyError if it reads otherwise

A request whose answer is lost, cut short or corrupted is sent again (`retries` more times, the
parser resynchronised and stale bytes flushed first) when a second execution leaves the device as
one does (RETRY_SAFE); after an I/O error (the port vanished: a USB adapter unplugged) the client
reopens the same path for up to `reopen_timeout_s` and carries on (docs/faults.md).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping

from host import control_table
from host.client import PingInfo, check_read_back, resolve_item
from host.dynamixel import protocol as p
from host.errors import (
    CorruptResponse,
    CRCError,
    NoResponse,
    PortError,
    TransportError,
    VerifyError,
    device_error,
)
from host.items import Item
from host.transport import Transport
from host.tuning.lockstep import clock_of

_STATUS_LEN = 11  # a status packet without parameters: header, ID, LEN, INST, ERR, CRC
# SYNC_READ packets kept for reuse (a control loop asks the same IDs for the same items)
_SYNC_READ_CACHE = 32

DEFAULT_RETRIES = 3
DEFAULT_REOPEN_TIMEOUT_S = 5.0
REOPEN_PERIOD_S = 0.1  # between two attempts to open a vanished port again

# Sent again when the answer is lost or corrupted, or the port failed under them: executed twice
# they leave the device as once. PING and the reads change nothing; a WRITE (SYNC_WRITE,
# BULK_WRITE) of a value leaves the item holding it either way (a Goal Position written twice
# plans the same move to the same goal). REG_WRITE, ACTION, REBOOT, FACTORY_RESET and CLEAR act
# again when repeated (a second ACTION starts the registered move again, a second REBOOT cuts the
# first's start short): never repeated, the error raised. A CRC Error status is the exception:
# the device did not execute the packet, so any instruction is sent again.
RETRY_SAFE = frozenset({p.PING, p.READ, p.WRITE, p.SYNC_READ, p.BULK_READ, p.SYNC_WRITE,
                        p.BULK_WRITE})
_RETRY_ON = (NoResponse, CorruptResponse, CRCError, PortError)


def _u16(value: int) -> bytes:
    return bytes([value & 0xFF, (value >> 8) & 0xFF])


class DynamixelClient:
    """Protocol 2.0 master. Unicast instructions wait for the status packet and raise NoResponse,
    CorruptResponse or a DeviceError subclass; broadcast and SYNC/BULK_WRITE get no answer.

    reply_timeout_s bounds the wait for each expected status packet; retries: how often a
    request of RETRY_SAFE is sent again after a lost, short or corrupted answer (0: never);
    reopen_timeout_s: how long a vanished port is tried again (0: not at all)."""

    def __init__(self, transport: Transport, reply_timeout_s: float = 0.1,
                 retries: int = DEFAULT_RETRIES,
                 reopen_timeout_s: float = DEFAULT_REOPEN_TIMEOUT_S):
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
        if not reopen_timeout_s >= 0:
            raise ValueError(f"reopen_timeout_s must be >= 0 s, got {reopen_timeout_s!r}")
        self.transport = transport
        self.reply_timeout_s = reply_timeout_s
        # the reply timeout in the transport's time: a lockstep board's own, where the wall
        # clock would make the number of timed-out reads depend on the host's speed
        clock = clock_of(transport)
        self._now = time.monotonic if clock.realtime else clock.now
        self.retries = retries
        self.reopen_timeout_s = reopen_timeout_s
        self.resent = 0  # requests sent again (retries taken), since the client was made
        self.reopened = 0  # times the port was opened again after an I/O error
        transport.set_timeout(reply_timeout_s)
        self.parser = p.StatusParser()
        self.alerts: dict[int, bool] = {}  # per ID: alert bit of its last status
        self._dirty = False  # a failed exchange may have left bytes on the line
        self._sync_reads: dict[tuple, bytes] = {}  # (address, length, ids) -> SYNC_READ packet
        self._held: bytearray | None = None  # inside batch(): the packets not written yet
        self._batch = _Batch(self)

    # -- packet exchange ------------------------------------------------------------------------

    def _send(self, dxl_id: int, instruction: int, params: bytes = b"") -> None:
        self._write(p.build_packet(dxl_id, instruction, params))

    def _write(self, packet: bytes) -> None:
        if self._dirty or len(self.parser):
            self.transport.reset_input()
            self.parser.clear()
            self._dirty = False
        if self._held is None:
            self.transport.write(packet)
        else:
            self._held += packet

    def _flush(self) -> None:
        """Write the packets a batch() holds."""
        if self._held:
            held = bytes(self._held)
            self._held.clear()
            self.transport.write(held)

    def batch(self) -> _Batch:
        """Send the packets of the calls in the block as one write: when an answer is first
        awaited, and at the end of the block (an exception too: what returned was sent).

        with client.batch():                       # one write(2) of both packets
            client.sync_write_item("goal_position", goals)
            present = client.sync_read_item(ids, "present_position")

        The bytes on the wire are the same; one write is one USB transfer on a serial adapter,
        one wake-up of an emulator, instead of one per packet. Outside a batch each packet is
        written by its own call (dynamixel_sdk's way). A block inside a block: the outer one
        sends."""
        return self._batch

    def _receive(self, dxl_id: int, instruction: int, expect: int = 0) -> p.Status:
        """The status of dxl_id. expect: the bytes the answers still to come should take (unstuffed,
        no errors); asking for them in one read saves a system call per packet, and a shorter
        answer (an error status) costs nothing but the reply timeout."""
        parser = self.parser
        lost_before = parser.dropped
        if parser.peek_id() != dxl_id:  # answers already parsed cost no read and no clock read
            self._wait(dxl_id, instruction, expect, lost_before)
        status = parser.next()
        error = status[1]
        self.alerts[dxl_id] = error > 0x7F  # ERROR bit 7
        if error & 0x7F:
            self._dirty = True
            raise device_error(error & 0x7F, dxl_id, self._name(instruction), error > 0x7F)
        return status

    def _wait(self, dxl_id: int, instruction: int, expect: int, lost_before: int) -> None:
        """Read until the next status in the buffer is dxl_id's (statuses of other IDs, late
        answers to earlier requests, are dropped), or raise NoResponse, or CorruptResponse when
        bytes were lost since `lost_before` (parser.dropped), after reply_timeout_s."""
        parser = self.parser
        deadline = None
        while True:
            front = parser.peek_id()
            if front == dxl_id:
                return
            if front is not None:
                parser.next()
                continue
            if deadline is None:
                if self._held:
                    self._flush()
                deadline = self._now() + self.reply_timeout_s
            n = expect - len(parser)  # not max(): its keyword parsing costs more than this
            needed = parser.needed()
            data = self.transport.read(n if n > needed else needed)
            if data:
                parser.feed(data)
            elif self._now() >= deadline:
                raise self._timed_out(dxl_id, instruction, lost_before)

    def _timed_out(self, dxl_id: int, instruction: int, lost_before: int) -> Exception:
        """The error of a wait for dxl_id's answer that timed out: CorruptResponse when bytes
        were lost since `lost_before` (parser.dropped) or are left incomplete, else NoResponse."""
        self._dirty = True
        parser, name = self.parser, self._name(instruction)
        if parser.dropped > lost_before or len(parser):
            return CorruptResponse(
                f"ID {dxl_id}: {name} answer was corrupted ({parser.crc_errors} CRC errors so far)",
                dxl_id,
            )
        return NoResponse(dxl_id, name, self.reply_timeout_s)

    @staticmethod
    def _name(instruction: int) -> str:
        return p.INSTRUCTION_NAMES.get(instruction, hex(instruction))

    # -- retries and reopening ------------------------------------------------------------------

    def _again(self, exc: Exception, instruction: int, attempt):
        """attempt() again after its first try failed with exc (one of _RETRY_ON), while that is
        safe (RETRY_SAFE, or a CRC Error status) and retries are left; a PortError reopens the
        port first. Raised when they run out: the first answer that arrived broken (a device
        that answers, if badly, is not a silent one), else the last error, saying how often the
        request was sent."""
        tries, broken = 1, None
        while True:
            if broken is None and not isinstance(exc, (NoResponse, PortError)):
                broken = exc
            safe = instruction in RETRY_SAFE or isinstance(exc, CRCError)
            if isinstance(exc, PortError):
                self._reopen(exc)
                if not safe:
                    raise PortError(f"{exc}; the port was opened again, but "
                                    f"{self._name(instruction)} is not repeated (it acts again "
                                    "when executed twice)") from exc
            if not safe:  # (a REBOOT sent again after a CRC Error status, now unanswered)
                raise self._gave_up(exc, tries) from None
            if tries > self.retries:
                raise self._gave_up(broken or exc, tries) from (None if tries == 1 else exc)
            tries += 1
            self.resent += 1
            try:
                self._resync()  # (on a port that has just vanished: a PortError, reopened next)
                return attempt()
            except _RETRY_ON as e:
                exc = e

    def _gave_up(self, exc: Exception, tries: int) -> Exception:
        if tries == 1:
            return exc
        if isinstance(exc, NoResponse):
            return NoResponse(exc.id, exc.instruction, exc.timeout_s, tries)
        if isinstance(exc, CorruptResponse):
            return CorruptResponse(f"{exc}, {tries} tries", exc.id)
        return exc

    def _resync(self) -> None:
        """Drop what the line and the parser hold (a late or broken answer) before a retry."""
        self.transport.reset_input()
        self.parser.clear()
        self._dirty = False

    def _reopen(self, exc: PortError) -> None:
        """Open the vanished port again, every REOPEN_PERIOD_S for reopen_timeout_s of the
        transport's clock; exc is raised when that is not asked for or not possible, a
        PortError naming the budget when the port did not come back within it."""
        transport = self.transport
        if not self.reopen_timeout_s or not transport.reopenable:
            raise exc
        clock = clock_of(transport)
        deadline = clock.now() + self.reopen_timeout_s
        attempts = 0
        while True:
            attempts += 1
            try:
                transport.reopen()
                break
            except TransportError as again:
                if clock.now() >= deadline:
                    raise PortError(f"{exc}; not back within {self.reopen_timeout_s:g} s "
                                    f"({attempts} attempts to open it again: {again})") from exc
                clock.sleep(REOPEN_PERIOD_S)
        transport.set_timeout(self.reply_timeout_s)
        self.reopened += 1
        self._held = None if self._held is None else bytearray()
        self._resync()

    def _transact(
        self, dxl_id: int, instruction: int, params: bytes = b"", answer_len: int = 0
    ) -> p.Status | None:
        try:
            return self._exchange(dxl_id, instruction, params, answer_len)
        except _RETRY_ON as exc:
            return self._again(exc, instruction,
                               lambda: self._exchange(dxl_id, instruction, params, answer_len))

    def _exchange(
        self, dxl_id: int, instruction: int, params: bytes, answer_len: int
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
            raise CorruptResponse(f"ID {status.id}: PING status has {len(status.params)} params",
                                  status.id)
        prm = status.params
        return PingInfo(status.id, prm[0] | (prm[1] << 8), prm[2])

    def scan(self, timeout_s: float = 0.1) -> list[PingInfo]:
        """Broadcast PING: every device answers; collect answers until the line is quiet for
        timeout_s. Sorted by ID."""
        self._send(p.BROADCAST_ID, p.PING)
        self._flush()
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
        if len(self.parser):
            self._dirty = True
        return [found[k] for k in sorted(found)]

    def read(self, dxl_id: int, address: int, length: int) -> bytes:
        status = self._transact(dxl_id, p.READ, _u16(address) + _u16(length), length)
        return self._check_length(status, length, "READ")

    @staticmethod
    def _check_length(status: p.Status, length: int, name: str) -> bytes:
        if len(status.params) != length:
            raise CorruptResponse(
                f"ID {status.id}: {name} returned {len(status.params)} bytes, expected {length}",
                status.id,
            )
        return status.params

    def write(self, dxl_id: int, address: int, data: bytes, verify: bool = False) -> None:
        """WRITE data at address; verify: read the bytes back, VerifyError if they differ."""
        self._transact(dxl_id, p.WRITE, _u16(address) + bytes(data))
        if not verify:
            return
        item = control_table.BY_ADDRESS.get(address)
        if item is not None and item.size == len(data):
            self._verify(item, {dxl_id: item.decode(data)})
        elif (got := self.read(dxl_id, address, len(data))) != bytes(data):
            raise VerifyError(dxl_id, f"{len(data)} bytes", address,
                              int.from_bytes(data, "little"), int.from_bytes(got, "little"))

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
        return self._sync_read(tuple(ids), address, length, None)

    def sync_read_request(self, ids: Iterable[int], address: int, length: int) -> None:
        """The SYNC_READ instruction alone; sync_read_answers collects its answers. A host on
        several buses sends each bus its request before waiting for any answer, so the buses'
        exchanges overlap as they do on separate wires."""
        self._sync_read_send(tuple(ids), address, length)

    def sync_read_answers(self, ids: Iterable[int], length: int) -> dict[int, bytes]:
        """The answers to the last sync_read_request, in the order of ids. Not sent again (the
        request is the caller's, apart): a lost answer raises, the caller asks again."""
        return self._sync_read_collect(tuple(ids), length, None)

    def _sync_read(
        self, ids: tuple[int, ...], address: int, length: int, signed: bool | None
    ) -> dict:
        """The SYNC_READ of ids: {id: its `length` bytes}, or the int they hold (little endian)
        unless signed is None. Every answer is asked for in one read; a retry asks only the IDs
        whose answers did not arrive."""
        out: dict = {}
        try:
            self._sync_read_send(ids, address, length)
            return self._sync_read_collect(ids, length, signed, out)
        except _RETRY_ON as exc:
            def again() -> dict:
                missing = tuple(i for i in ids if i not in out)
                self._sync_read_send(missing, address, length)
                self._sync_read_gather(missing, length, signed, out)
                return {i: out[i] for i in ids}

            return self._again(exc, p.SYNC_READ, again)

    def _sync_read_send(self, ids: tuple[int, ...], address: int, length: int) -> None:
        key = (address, length, ids)
        packet = self._sync_reads.get(key)
        if packet is None:  # a control loop asks the same IDs for the same bytes: built once
            packet = p.build_packet(
                p.BROADCAST_ID, p.SYNC_READ, _u16(address) + _u16(length) + bytes(ids)
            )
            if len(self._sync_reads) >= _SYNC_READ_CACHE:
                self._sync_reads.clear()
            self._sync_reads[key] = packet
        self._write(packet)  # which leaves the parser empty
        if self._held:
            self._flush()

    def _sync_read_collect(self, ids: tuple[int, ...], length: int, signed: bool | None,
                           out: dict | None = None) -> dict:
        """The answers of ids into out (a new dict by default), in their order."""
        parser, n = self.parser, len(ids)
        out = {} if out is None else out
        # the answers of all, asked for in one read (fewer bytes only after the reply timeout);
        # C takes them while they are fine; the loop below has the waits, the late and the errors
        lost_before = parser.dropped
        data = self.transport.read((_STATUS_LEN + length) * n)
        if not data and n:
            raise self._timed_out(ids[0], p.SYNC_READ, lost_before)
        parser.feed(data)
        k = parser.collect(ids, 0, length, signed, self.alerts, out)
        while k < n:
            self._wait(ids[k], p.SYNC_READ, (_STATUS_LEN + length) * (n - k), parser.dropped)
            taken = parser.collect(ids, k, length, signed, self.alerts, out)
            if taken == k:
                # an answer collect leaves: an error status, a wrong length, an ID not an int
                status = self._receive(ids[k], p.SYNC_READ)
                params = self._check_length(status, length, "SYNC_READ")
                out[ids[k]] = params if signed is None else int.from_bytes(params, "little",
                                                                           signed=signed)
                taken += 1
            k = taken
        return out

    def _sync_read_gather(self, ids: tuple[int, ...], length: int, signed: bool | None,
                          out: dict) -> None:
        """A retry's collector: the answers of ids in whatever order they come into out (one
        lost does not cost those behind it, which the in-order collector drops), within the
        reply timeout; NoResponse or CorruptResponse naming the first still missing."""
        parser, want = self.parser, list(ids)
        lost_before, deadline = parser.dropped, None
        while want:
            front = parser.peek_id()
            if front in want:
                params = self._check_length(self._receive(front, p.SYNC_READ), length,
                                            "SYNC_READ")
                out[front] = params if signed is None else int.from_bytes(params, "little",
                                                                          signed=signed)
                want.remove(front)
                continue
            if front is not None:  # another ID's, or a late answer to an earlier request
                parser.next()
                continue
            if deadline is None:
                deadline = self._now() + self.reply_timeout_s
            data = self.transport.read(parser.needed())
            if data:
                parser.feed(data)
            elif self._now() >= deadline:
                raise self._timed_out(want[0], p.SYNC_READ, lost_before)

    def sync_write(self, address: int, length: int, data: Mapping[int, bytes]) -> None:
        params = bytearray(_u16(address) + _u16(length))
        for dxl_id, value in data.items():
            if len(value) != length:
                raise ValueError(f"SYNC_WRITE data for ID {dxl_id} is not {length} bytes")
            params += bytes([dxl_id]) + value
        self._transact(p.BROADCAST_ID, p.SYNC_WRITE, bytes(params))

    def bulk_read(self, requests: Iterable[tuple[int, int, int]]) -> dict[int, bytes]:
        """BULK_READ of (id, address, length) blocks; one block per ID."""
        requests = list(requests)
        params = b"".join(bytes([i]) + _u16(a) + _u16(n) for i, a, n in requests)
        lens = [_STATUS_LEN + n for _, _, n in requests]

        def attempt() -> dict[int, bytes]:
            self._send(p.BROADCAST_ID, p.BULK_READ, params)
            return {
                i: self._check_length(self._receive(i, p.BULK_READ, sum(lens[k:])), n,
                                      "BULK_READ")
                for k, (i, _, n) in enumerate(requests)
            }

        try:
            return attempt()
        except _RETRY_ON as exc:
            return self._again(exc, p.BULK_READ, attempt)

    def bulk_write(self, blocks: Iterable[tuple[int, int, bytes]]) -> None:
        """BULK_WRITE of (id, address, data) blocks."""
        params = b"".join(bytes([i]) + _u16(a) + _u16(len(d)) + bytes(d) for i, a, d in blocks)
        self._transact(p.BROADCAST_ID, p.BULK_WRITE, params)

    # -- by control-table item ------------------------------------------------------------------

    def read_item(self, dxl_id: int, item: str | Item) -> int:
        it = resolve_item(item)
        return it.decode(self.read(dxl_id, it.address, it.size))

    def write_item(self, dxl_id: int, item: str | Item, value: int, verify: bool = False) -> None:
        """Write a raw value; outside the item's range it is refused before sending
        (ValueOutOfRange). verify: read it back, VerifyError naming the item, the value written
        and the value read when they differ (the device clamped or ignored it)."""
        it = resolve_item(item)
        self.write(dxl_id, it.address, it.encode(it.check(value)))
        if verify:
            self._verify(it, {dxl_id: value})

    def _verify(self, it: Item, written: Mapping[int, int]) -> None:
        """VerifyError for the first ID whose item does not read back as written."""
        ids = list(written)
        got = ({ids[0]: self.read_item(ids[0], it)} if len(ids) == 1
               else self.sync_read_item(ids, it))
        for i, value in written.items():
            check_read_back(i, it, value, got[i])

    def read_item_si(self, dxl_id: int, item: str | Item) -> float:
        it = resolve_item(item)
        return it.to_si(self.read_item(dxl_id, it))

    def write_item_si(self, dxl_id: int, item: str | Item, value: float) -> None:
        it = resolve_item(item)
        self.write_item(dxl_id, it, it.from_si(value))

    def sync_read_item(self, ids: Iterable[int], item: str | Item) -> dict[int, int]:
        it = resolve_item(item)
        # decoded as it.decode does (each answer is it.size bytes)
        return self._sync_read(tuple(ids), it.address, it.size, it.signed)

    def sync_write_item(self, item: str | Item, values: Mapping[int, int],
                        verify: bool = False) -> None:
        """One SYNC_WRITE of the item's raw values by ID; verify: read them back (one
        SYNC_READ), VerifyError for the first that differs."""
        it = resolve_item(item)
        # ints inside the item's range, by ID 0..255, are checked and encoded in C; the rest here
        packet = p.sync_write_packet(it.address, it.size, it.signed, it.min, it.max, values)
        if packet is None:
            encoded = {i: it.encode(it.check(v)) for i, v in values.items()}
            self.sync_write(it.address, it.size, encoded)
        else:
            try:
                self._write(packet)
            except PortError as exc:  # (no answer to lose: only the port can fail)
                self._again(exc, p.SYNC_WRITE, lambda: self._write(packet))
        if verify:
            self._verify(it, values)

    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> DynamixelClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Batch:
    """DynamixelClient.batch()'s context manager (a class: a cycle's cost, not a generator's)."""

    __slots__ = ("client", "depth")

    def __init__(self, client: DynamixelClient):
        self.client = client
        self.depth = 0

    def __enter__(self) -> DynamixelClient:
        if self.depth == 0:
            self.client._held = bytearray()
        self.depth += 1
        return self.client

    def __exit__(self, exc_type, exc, tb) -> None:
        self.depth -= 1
        if self.depth == 0:
            client = self.client
            try:
                if client._held:  # an awaited answer sent the rest already
                    client._flush()
            finally:
                client._held = None
