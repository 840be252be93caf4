"""Dynamixel 2.0 packets for the protocol tests, written from the ROBOTIS e-manual, independent of
the firmware and of host/ (so the tests check both against the specification, not each other)."""

from __future__ import annotations

import struct

HEADER = b"\xff\xff\xfd\x00"


def crc16(data: bytes) -> int:
    """CRC-16 of the e-manual: polynomial 0x8005, initial 0, MSB first."""
    crc = 0
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    out = bytearray()
    for b in body:
        out.append(b)
        if out[-3:] == b"\xff\xff\xfd":
            out.append(0xFD)
    return bytes(out)


def packet(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    body = stuff(bytes([inst]) + params)
    head = HEADER + bytes([dxl_id]) + struct.pack("<H", len(body) + 2) + body
    return head + struct.pack("<H", crc16(head))


BROADCAST = 0xFE
SYNC_WRITE = 0x83


def sync_write(addr: int, size: int, values: dict[int, int]) -> bytes:
    """A SYNC_WRITE of one item to several IDs, each value little-endian in size bytes."""
    params = struct.pack("<HH", addr, size)
    for dxl_id, value in values.items():
        params += bytes([dxl_id]) + value.to_bytes(size, "little", signed=value < 0)
    return packet(BROADCAST, SYNC_WRITE, params)


READ, WRITE = 0x02, 0x03


def read(board, dxl_id: int, addr: int, size: int, signed: bool = True) -> int:
    """An item read over a lockstep board's wire (board.transact): its value; AssertionError on
    an error status (0x80, the alert bit, is not one: a Hardware Error Status bit is set)."""
    status = board.transact(packet(dxl_id, READ, struct.pack("<HH", addr, size)))
    assert status[8] & 0x7F == 0, status.hex(" ")
    return int.from_bytes(status[9:9 + size], "little", signed=signed)


def write(board, dxl_id: int, addr: int, data: bytes) -> None:
    """A WRITE over a lockstep board's wire; AssertionError unless the status has no error."""
    status = board.transact(packet(dxl_id, WRITE, struct.pack("<H", addr) + data))
    assert status[8] == 0, f"WRITE {addr} to ID {dxl_id}: error {status[8]:#x}"
