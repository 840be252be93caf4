"""Dynamixel Protocol 2.0 packets: CRC-16, byte stuffing, instruction building, status parsing.

Written here rather than taken from dynamixel_sdk because the SDK couples its codec to its own
port handler (busy flags, latency-timer waits, fixed baud tables) and returns error codes instead of
raising; tests/test_host_dynamixel_sdk.py shows the packets are byte-identical to the SDK's.

Packet (ROBOTIS e-manual, protocol2):
    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM... | CRC_L CRC_H
LEN = stuffed parameter bytes + 3. Status packets have INST 0x55 followed by the ERROR byte.

The codec is C (host.dynamixel._codec: host/csrc/dxl_codec.c, with the firmware's own CRC,
firmware/core/crc16.c, so board and host share one): interpreted loops over bytes were most of the
host's cost of a control cycle (benchmarks/bench_protocol.py). The pure-Python reference at the end
of this module is its specification: tests/test_host_codec.py property-tests one against the other.
"""

from __future__ import annotations

from typing import NamedTuple

try:
    from host.dynamixel import _codec
except ImportError as exc:  # no pure-Python fallback: the extension is built with the package
    raise ImportError(
        "host.dynamixel._codec, the C Dynamixel codec (host/csrc/dxl_codec.c), is not built: "
        "install the checkout with `pip install -e .` (or `make install`)"
    ) from exc

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 252
STATUS = 0x55
# Largest LEN the host accepts in a status: longer ones are taken as a false header and skipped.
MAX_STATUS_LEN = _codec.MAX_STATUS_LEN

PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
REBOOT = 0x08
CLEAR = 0x10
SYNC_READ = 0x82
SYNC_WRITE = 0x83
BULK_READ = 0x92
BULK_WRITE = 0x93

INSTRUCTION_NAMES = {
    PING: "PING",
    READ: "READ",
    WRITE: "WRITE",
    REG_WRITE: "REG_WRITE",
    ACTION: "ACTION",
    FACTORY_RESET: "FACTORY_RESET",
    REBOOT: "REBOOT",
    CLEAR: "CLEAR",
    SYNC_READ: "SYNC_READ",
    SYNC_WRITE: "SYNC_WRITE",
    BULK_READ: "BULK_READ",
    BULK_WRITE: "BULK_WRITE",
}

ERROR_ALERT = 0x80

# crc16(data, crc=0): CRC-16/BUYPASS, polynomial 0x8005 (x^16 + x^15 + x^2 + 1), init 0, MSB first,
# no reflection, over header .. last stuffed parameter; `crc` continues a register.
crc16 = _codec.crc16
# stuff(body, before=b"\0\0"): an extra FD after every FF FF FD in body (INST and PARAM); `before`
# is LEN_L LEN_H, where a pattern may begin (e-manual, dynamixel_sdk); matched on unstuffed bytes.
stuff = _codec.stuff
# unstuff(body): without the FD that follows every FF FF FD in a received INST..PARAM field.
unstuff = _codec.unstuff
# build_packet(dxl_id, instruction, params=b""): a complete instruction packet, stuffed, with CRC.
build_packet = _codec.build_packet
# sync_write_packet(address, size, signed, lo, hi, values): the SYNC_WRITE of an item's raw values
# {id: raw} when all are ints in lo..hi by IDs 0..255, else None (check and encode them in Python).
sync_write_packet = _codec.sync_write_packet


def build_status(dxl_id: int, error: int = 0, params: bytes = b"") -> bytes:
    """A status packet (what a device sends); used by tests and the echo benchmark."""
    return build_packet(dxl_id, STATUS, bytes([error]) + params)


class Status(NamedTuple):
    """One received status packet, unstuffed (a named tuple: made for every answer)."""

    id: int
    error: int  # low 7 bits: error number; bit 7: alert
    params: bytes

    @property
    def code(self) -> int:
        return self.error & 0x7F

    @property
    def alert(self) -> bool:
        return bool(self.error & ERROR_ALERT)


class StatusParser(_codec.StatusParser):
    """Incremental status-packet parser that resynchronises on garbage.

    feed() takes whatever bytes arrived; next() returns the next complete Status or None, and
    packets() yields every complete status. Bytes before a header, packets with a bad CRC,
    non-status packets and implausible lengths are dropped by skipping one byte past the false
    header and searching again; `dropped` counts the bytes lost and `crc_errors` the packets
    rejected for their CRC; len() is the number of bytes held. needed() is how many bytes to
    read next: never more than the packet at the head still lacks, so a blocking read returns as
    soon as that packet is complete (after next() returned None)."""

    __slots__ = ()

    def __init__(self) -> None:
        super().__init__(Status)

    def packets(self):
        while (status := self.next()) is not None:
            yield status


# -- the pure-Python reference of host.dynamixel._codec ------------------------------------------


def reference_stuff(body: bytes, before: bytes = b"\x00\x00") -> bytes:
    """stuff() in Python: src = before + body, an FD after each FF FF FD of src past `before`."""
    src = before + body
    if b"\xff\xff\xfd" not in src:
        return bytes(body)
    out = bytearray()
    for i in range(2, len(src)):
        b = src[i]
        out.append(b)
        if b == 0xFD and src[i - 1] == 0xFF and src[i - 2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def reference_unstuff(body: bytes) -> bytes:
    """unstuff() in Python."""
    if b"\xff\xff\xfd\xfd" not in body:
        return bytes(body)
    out = bytearray()
    i = 0
    while i < len(body):
        b = body[i]
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            if i + 1 < len(body) and body[i + 1] == 0xFD:
                i += 1
        i += 1
    return bytes(out)


def reference_build_packet(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """build_packet() in Python."""
    if not 0 <= dxl_id <= BROADCAST_ID:
        raise ValueError(f"Dynamixel ID {dxl_id} outside 0..{BROADCAST_ID}")
    raw_len = len(params) + 3
    fields = bytes((raw_len & 0xFF, raw_len >> 8, instruction)) + params  # LEN, INST, PARAM
    if b"\xff\xff\xfd" in fields:
        body = reference_stuff(fields[2:], fields[:2])
        length = len(body) + 2
        fields = bytes((length & 0xFF, length >> 8)) + body
    head = HEADER + bytes((dxl_id,)) + fields
    crc = crc16(head)
    return head + bytes((crc & 0xFF, crc >> 8))


class ReferenceStatusParser:
    """StatusParser in Python (its buffer a bytearray, `buf`); the CRC is the same crc16."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.dropped = 0
        self.crc_errors = 0

    def feed(self, data: bytes) -> None:
        self.buf += data

    def clear(self) -> None:
        self.buf.clear()

    def __len__(self) -> int:
        return len(self.buf)

    def needed(self) -> int:
        if len(self.buf) < 7:
            return 11 - len(self.buf)  # the shortest status: header, ID, LEN, INST, ERR, CRC
        length = self.buf[5] | (self.buf[6] << 8)
        return max(1, 7 + length - len(self.buf))

    def _skip(self, n: int) -> None:
        del self.buf[:n]
        self.dropped += n

    def next(self) -> Status | None:
        buf = self.buf
        while buf:
            start = buf.find(HEADER)
            if start < 0:
                # keep a possible header prefix at the end of the buffer
                keep = next((k for k in (3, 2, 1) if buf.endswith(HEADER[:k])), 0)
                self._skip(len(buf) - keep)
                return None
            if start:
                self._skip(start)
            if len(buf) < 7:
                return None
            length = buf[5] | (buf[6] << 8)
            if length < 3 or length > MAX_STATUS_LEN or buf[4] > BROADCAST_ID:
                self._skip(1)
                continue
            total = 7 + length
            if len(buf) < total:
                return None
            crc = buf[total - 2] | (buf[total - 1] << 8)
            if crc16(buf[: total - 2]) != crc:
                self.crc_errors += 1
                self._skip(1)
                continue
            if buf[7] != STATUS:
                # a valid instruction packet (our own echo on a half-duplex bus, or another
                # master's): not garbage, so not counted in `dropped`
                del buf[:total]
                continue
            if length < 4 or buf[4] > MAX_ID:  # a status has an ERROR byte and a real ID
                self._skip(1)
                continue
            dxl_id = buf[4]
            body = bytes(buf[7 : total - 2])
            del buf[:total]
            body = reference_unstuff(body)
            return Status(dxl_id, body[1], body[2:])
        return None

    def packets(self):
        while (status := self.next()) is not None:
            yield status
