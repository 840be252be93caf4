"""Dynamixel Protocol 2.0 over the real pty of a running emulator (`hilbridge emulate --axes 3`).

Every instruction, every error code the firmware returns, byte stuffing both ways, the CRC vectors
of the ROBOTIS e-manual, resynchronisation after garbage / partial / other-ID / oversize packets,
and random bytes after which the device still answers. Packets are built and checked by the small
helpers in tests/dxl_wire.py, written from the e-manual and independent of the firmware and host/.
"""

from __future__ import annotations

import re
import struct
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import serial
from avr_support import requires_avr
from conftest import start_emulator
from dxl_wire import HEADER, crc16, packet
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from host.control_table import CT_FIRMWARE_VERSION, CT_MODEL_NUMBER, CT_POSITION_LIMIT

ROOT = Path(__file__).resolve().parent.parent
REPLY_TIMEOUT_S = 0.5  # far above the emulator's answer time (well under 1 ms)
SILENCE_S = 0.05  # how long "no answer" is listened for
RX_TIMEOUT_S = 0.010  # DXL_RX_TIMEOUT_MS: a partial packet is dropped after this gap

BROADCAST = 0xFE
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR = 1, 2, 3, 4, 5, 6, 8, 0x10
SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x82, 0x83, 0x92, 0x93
ERR_INSTRUCTION, ERR_CRC, ERR_RANGE, ERR_LENGTH, ERR_LIMIT, ERR_ACCESS = 2, 3, 4, 5, 6, 7

# control-table addresses (firmware/core/control_table.def)
MODEL_NUMBER, FIRMWARE_VERSION, ID, BAUD_RATE, RETURN_DELAY_TIME, OPERATING_MODE = 0, 6, 7, 8, 9, 11
MAX_POSITION_LIMIT, TORQUE_ENABLE, LED, STATUS_RETURN_LEVEL = 48, 64, 65, 68
REGISTERED_INSTRUCTION, BUS_WATCHDOG, GOAL_PWM, GOAL_VELOCITY = 69, 98, 100, 104
PROFILE_VELOCITY, GOAL_POSITION, PRESENT_POSITION, PRESENT_INPUT_VOLTAGE = 112, 116, 132, 144
MODE_VELOCITY, MODE_EXTENDED_POSITION = 1, 4


# generated from control_table.def (tests/test_host_control_table.py keeps it in step)
MODEL, FIRMWARE, POSITION_LIMIT = CT_MODEL_NUMBER, CT_FIRMWARE_VERSION, CT_POSITION_LIMIT


@dataclass
class Status:
    id: int
    error: int
    params: bytes
    raw: bytes


def parse_status(raw: bytes) -> Status:
    """One status packet; AssertionError unless it is well formed."""
    assert raw[:4] == HEADER, raw.hex(" ")
    length = struct.unpack_from("<H", raw, 5)[0]
    assert len(raw) == 7 + length
    assert struct.unpack_from("<H", raw, len(raw) - 2)[0] == crc16(raw[:-2]), raw.hex(" ")
    assert raw[7] == 0x55
    body = raw[7:-2]
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if out[-3:] == b"\xff\xff\xfd" and body[i + 1 : i + 2] == b"\xfd":
            i += 1
        i += 1
    return Status(raw[4], out[1], bytes(out[2:]), raw)


class Link:
    """A host on the pty: send packets, collect whole status packets."""

    def __init__(self, port: str):
        self.ser = serial.Serial(port, 1_000_000, timeout=0)
        self.buf = b""

    def close(self) -> None:
        self.ser.close()

    def send(self, raw: bytes) -> None:
        self.ser.write(raw)
        self.ser.flush()

    def _take(self) -> Status | None:
        """A complete status packet off the front of buf (garbage before a header is an error)."""
        if len(self.buf) < 7:
            return None
        assert self.buf.startswith(HEADER), f"device sent {self.buf.hex(' ')}"
        total = 7 + struct.unpack_from("<H", self.buf, 5)[0]
        if len(self.buf) < total:
            return None
        raw, self.buf = self.buf[:total], self.buf[total:]
        return parse_status(raw)

    def statuses(self, n: int, timeout_s: float = REPLY_TIMEOUT_S) -> list[Status]:
        """Exactly n status packets (fails on fewer within timeout_s, or on any extra byte)."""
        got: list[Status] = []
        end = time.monotonic() + timeout_s
        while len(got) < n:
            s = self._take()
            if s is not None:
                got.append(s)
                continue
            assert time.monotonic() < end, f"{len(got)} of {n} statuses, then {self.buf.hex(' ')}"
            self.buf += self.ser.read(4096)
            time.sleep(0.0005)
        self.silence(0.0 if n else SILENCE_S)
        return got

    def silence(self, wait_s: float = SILENCE_S) -> None:
        time.sleep(wait_s)
        self.buf += self.ser.read(4096)
        assert self.buf == b"", f"unexpected bytes {self.buf.hex(' ')}"

    def drain(self, wait_s: float = 0.03) -> None:
        time.sleep(wait_s)
        self.ser.read(65536)
        self.buf = b""

    def xfer(self, dxl_id: int, inst: int, params: bytes = b"") -> Status:
        self.send(packet(dxl_id, inst, params))
        (s,) = self.statuses(1)
        assert s.id == dxl_id
        return s

    def write(self, dxl_id: int, addr: int, value: int, size: int) -> int:
        data = value.to_bytes(size, "little", signed=value < 0)
        return self.xfer(dxl_id, WRITE, struct.pack("<H", addr) + data).error

    def read(self, dxl_id: int, addr: int, size: int, signed: bool = False) -> int:
        s = self.xfer(dxl_id, READ, struct.pack("<HH", addr, size))
        assert s.error == 0 and len(s.params) == size
        return int.from_bytes(s.params, "little", signed=signed)


def check_ping(s: Status, dxl_id: int) -> None:
    assert (s.id, s.error, s.params) == (dxl_id, 0, struct.pack("<HB", MODEL, FIRMWARE))


@pytest.fixture(scope="module", params=["native", pytest.param("avr", marks=requires_avr())])
def emu(request):
    """This module's own emulator on each device tier (native: the host build; avr: the Mega 2560
    ELF in simavr): its tests reboot and factory-reset the device."""
    e = start_emulator("--axes", "3", "--tier", request.param)
    yield e
    assert e.stop() == 0


@pytest.fixture
def link(emu):
    """A link to a device in its factory state: IDs 1..3 (tests that change an ID restore it),
    every other EEPROM item at its default (broadcast FACTORY_RESET 0x02), RAM reset (REBOOT)."""
    ln = Link(emu.port)
    ln.drain(RX_TIMEOUT_S * 2)  # also lets a partial packet of a previous test time out
    ln.send(packet(BROADCAST, FACTORY_RESET, b"\x02"))
    ln.send(packet(BROADCAST, REBOOT))
    ln.silence()
    yield ln
    ln.close()


# ---- CRC and the e-manual vectors --------------------------------------------------------------

EMANUAL_PACKETS = [
    "FF FF FD 00 01 03 00 01 19 4E",  # PING ID 1
    "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D",  # its status
    "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15",  # READ 132, 4 bytes
    "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89",  # WRITE 116 = 512
    "FF FF FD 00 01 04 00 55 00 A1 0C",  # status, no error, no params
    "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA",  # SYNC_READ
    "FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05",  # BULK_READ
]


@pytest.mark.parametrize("hexbytes", EMANUAL_PACKETS)
def test_crc_of_emanual_packets(hexbytes):
    raw = bytes.fromhex(hexbytes)
    assert struct.pack("<H", crc16(raw[:-2])) == raw[-2:]


def test_emanual_ping_vector(link):
    link.send(bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E"))
    (s,) = link.statuses(1)
    # the e-manual's status with hilbridge's model number and firmware version in place of the
    # XM430's (1030, 38)
    body = bytes.fromhex("FF FF FD 00 01 07 00 55 00") + struct.pack("<HB", MODEL, FIRMWARE)
    assert s.raw == body + struct.pack("<H", crc16(body))


def test_emanual_write_and_read_vectors(link):
    link.send(bytes.fromhex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"))
    (s,) = link.statuses(1)
    assert s.raw == bytes.fromhex("FF FF FD 00 01 04 00 55 00 A1 0C")
    assert link.read(1, GOAL_POSITION, 4) == 512
    link.send(bytes.fromhex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"))
    (s,) = link.statuses(1)
    assert (s.id, s.error, len(s.params)) == (1, 0, 4)


# ---- instructions --------------------------------------------------------------------------------


def test_ping_each_and_broadcast_in_id_order(link):
    for dxl_id in (1, 2, 3):
        check_ping(link.xfer(dxl_id, PING), dxl_id)
    link.send(packet(BROADCAST, PING))
    for s, dxl_id in zip(link.statuses(3), (1, 2, 3), strict=True):
        check_ping(s, dxl_id)
    link.send(packet(9, PING))  # nobody has ID 9
    link.silence()


def test_write_read_and_signed_values(link):
    assert link.write(2, GOAL_POSITION, -123456, 4) == 0
    assert link.read(2, GOAL_POSITION, 4, signed=True) == -123456
    assert link.read(2, MODEL_NUMBER, 2) == MODEL
    assert link.read(3, ID, 1) == 3
    voltage = link.read(1, PRESENT_INPUT_VOLTAGE, 2)
    assert 50 <= voltage <= 600  # 5..60 V in 0.1 V: the emulated supply


def test_broadcast_write_applies_without_status(link):
    link.send(packet(BROADCAST, WRITE, struct.pack("<HB", LED, 1)))
    link.silence()
    assert [link.read(i, LED, 1) for i in (1, 2, 3)] == [1, 1, 1]


def test_sync_write_and_sync_read_in_listed_order(link):
    values = {1: 1000, 2: -2000, 3: 3000}
    body = b"".join(bytes([i]) + struct.pack("<i", v) for i, v in values.items())
    link.send(packet(BROADCAST, SYNC_WRITE, struct.pack("<HH", GOAL_POSITION, 4) + body))
    link.silence()
    ask = struct.pack("<HH", GOAL_POSITION, 4) + bytes([3, 9, 1, 2])
    link.send(packet(BROADCAST, SYNC_READ, ask))
    got = link.statuses(3)
    assert [s.id for s in got] == [3, 1, 2]  # listed order; ID 9 absent
    assert [struct.unpack("<i", s.params)[0] for s in got] == [3000, 1000, -2000]


def test_bulk_write_and_bulk_read_in_listed_order(link):
    body = (
        bytes([2])
        + struct.pack("<HH", LED, 1)
        + b"\x01"
        + bytes([1])
        + struct.pack("<HHI", PROFILE_VELOCITY, 4, 4321)
    )
    link.send(packet(BROADCAST, BULK_WRITE, body))
    link.silence()
    ask = (
        bytes([2])
        + struct.pack("<HH", LED, 1)
        + bytes([1])
        + struct.pack("<HH", PROFILE_VELOCITY, 4)
        + bytes([3])
        + struct.pack("<HH", MODEL_NUMBER, 2)
    )
    link.send(packet(BROADCAST, BULK_READ, ask))
    a, b, c = link.statuses(3)
    assert (a.id, a.params) == (2, b"\x01")
    assert (b.id, b.params) == (1, struct.pack("<I", 4321))
    assert (c.id, c.params) == (3, struct.pack("<H", MODEL))


def test_reg_write_then_action(link):
    goal = struct.pack("<Hi", GOAL_POSITION, 777)
    assert link.xfer(1, REG_WRITE, goal).error == 0
    assert link.xfer(2, REG_WRITE, goal).error == 0
    assert link.read(1, GOAL_POSITION, 4) == 0
    assert link.read(1, REGISTERED_INSTRUCTION, 1) == 1
    assert link.xfer(1, ACTION).error == 0  # unicast: only ID 1
    assert (link.read(1, GOAL_POSITION, 4), link.read(2, GOAL_POSITION, 4)) == (777, 0)
    link.send(packet(BROADCAST, ACTION))
    link.silence()
    assert link.read(2, GOAL_POSITION, 4) == 777
    assert link.read(2, REGISTERED_INSTRUCTION, 1) == 0
    assert link.xfer(1, ACTION).error == ERR_INSTRUCTION  # nothing registered


def test_reboot_resets_ram_and_keeps_eeprom(link):
    assert link.write(3, RETURN_DELAY_TIME, 20, 1) == 0  # EEPROM
    assert link.write(3, LED, 1, 1) == 0  # RAM
    assert link.xfer(3, REBOOT).error == 0
    assert (link.read(3, RETURN_DELAY_TIME, 1), link.read(3, LED, 1)) == (20, 0)


def test_factory_reset_and_id_change(link):
    assert link.write(2, ID, 12, 1) == 0  # answered from the old ID
    link.send(packet(2, PING))
    link.silence()
    check_ping(link.xfer(12, PING), 12)
    assert link.write(12, RETURN_DELAY_TIME, 40, 1) == 0
    assert link.xfer(12, FACTORY_RESET, b"\x01").error == 0  # all but the ID
    assert (link.read(12, ID, 1), link.read(12, RETURN_DELAY_TIME, 1)) == (12, 0)
    assert link.xfer(12, FACTORY_RESET, b"\xff").error == 0  # all: back to its factory ID 2
    check_ping(link.xfer(2, PING), 2)
    assert link.xfer(2, FACTORY_RESET, b"\x07").error == ERR_RANGE


def test_status_return_level(link):
    assert link.write(1, STATUS_RETURN_LEVEL, 1, 1) == 0  # acked under the level it replaces
    link.send(packet(1, WRITE, struct.pack("<HB", LED, 1)))
    link.silence()  # level 1: no status for WRITE ...
    assert link.read(1, LED, 1) == 1  # ... but READ answers, and the write was done
    link.send(packet(1, WRITE, struct.pack("<HB", STATUS_RETURN_LEVEL, 0)))
    link.send(packet(1, READ, struct.pack("<HH", LED, 1)))
    link.silence()  # level 0: nothing but PING
    check_ping(link.xfer(1, PING), 1)


# ---- error codes ---------------------------------------------------------------------------------

ERROR_CASES = {
    "instruction: unknown": (0x7F, b"", ERR_INSTRUCTION),
    "instruction: CLEAR unsupported": (CLEAR, bytes.fromhex("01 44 58 4C 22"), ERR_INSTRUCTION),
    "range: operating mode 2": (WRITE, struct.pack("<HB", OPERATING_MODE, 2), ERR_RANGE),
    "range: ID 253": (WRITE, struct.pack("<HB", ID, 253), ERR_RANGE),
    "length: READ with 3 bytes": (READ, b"\x84\x00\x04", ERR_LENGTH),
    "length: half an item": (WRITE, struct.pack("<HH", GOAL_POSITION, 1), ERR_LENGTH),
    "length: PING with a parameter": (PING, b"\x00", ERR_LENGTH),
    "limit: goal beyond Max Position Limit": (
        WRITE,
        struct.pack("<Hi", GOAL_POSITION, POSITION_LIMIT + 1),
        ERR_LIMIT,
    ),
    "limit: goal velocity beyond Velocity Limit": (
        WRITE,
        struct.pack("<Hi", GOAL_VELOCITY, 300001),
        ERR_LIMIT,
    ),
    "range: goal PWM beyond its item": (WRITE, struct.pack("<Hh", GOAL_PWM, 886), ERR_RANGE),
    "access: read-only item": (WRITE, struct.pack("<HH", MODEL_NUMBER, 1), ERR_ACCESS),
    "access: no item there": (WRITE, struct.pack("<HB", 12, 0), ERR_ACCESS),
    "access: read beyond the table": (READ, struct.pack("<HH", 140, 10), ERR_ACCESS),
}


@pytest.mark.parametrize("inst, params, error", ERROR_CASES.values(), ids=ERROR_CASES.keys())
def test_error_codes(link, inst, params, error):
    s = link.xfer(2, inst, params)
    assert (s.error, s.params) == (error, b"")


def test_eeprom_locked_under_torque_is_access_error(link):
    assert link.write(1, TORQUE_ENABLE, 1, 1) == 0
    assert link.write(1, OPERATING_MODE, MODE_VELOCITY, 1) == ERR_ACCESS
    assert link.write(1, TORQUE_ENABLE, 0, 1) == 0
    assert link.write(1, OPERATING_MODE, MODE_VELOCITY, 1) == 0


def test_crc_error(link):
    bad = bytearray(packet(3, PING))
    bad[-1] ^= 0x10
    link.send(bytes(bad))
    (s,) = link.statuses(1)
    assert (s.id, s.error) == (3, ERR_CRC)
    bad = bytearray(packet(BROADCAST, PING))
    bad[-1] ^= 0x10
    link.send(bytes(bad))  # broadcast: nobody answers a CRC error
    link.silence()


def _silent_until_tripped(link, gaps_s=(0.2, 0.4, 0.8, 1.6)) -> int:
    """Bus Watchdog after silences of growing length: each read is a packet that restarts the
    watchdog, and the avr tier's simulated clock runs below wall time on a loaded machine, so one
    fixed wall-clock silence may be less than the 40 ms the board counts."""
    value = 0
    for gap_s in gaps_s:
        time.sleep(gap_s)
        value = link.read(1, BUS_WATCHDOG, 1, signed=True)
        if value == -1:
            break
    return value


def test_bus_watchdog_trips_and_is_cleared(link):
    assert link.write(1, OPERATING_MODE, MODE_VELOCITY, 1) == 0
    assert link.write(1, TORQUE_ENABLE, 1, 1) == 0
    assert link.write(1, GOAL_VELOCITY, 200, 4) == 0
    assert link.write(1, BUS_WATCHDOG, 2, 1) == 0  # 40 ms
    assert _silent_until_tripped(link) == -1
    assert link.read(1, GOAL_VELOCITY, 4) == 0  # stopped
    assert link.write(1, GOAL_VELOCITY, 200, 4) == ERR_RANGE
    assert link.write(1, BUS_WATCHDOG, 0, 1) == 0
    assert link.write(1, GOAL_VELOCITY, 200, 4) == 0


# ---- byte stuffing -------------------------------------------------------------------------------


def test_byte_stuffing_both_ways(link):
    assert link.write(1, OPERATING_MODE, MODE_EXTENDED_POSITION, 1) == 0
    pkt = packet(1, WRITE, struct.pack("<H", GOAL_POSITION) + b"\xff\xff\xfd\x00")
    assert b"\xff\xff\xfd\xfd\x00" in pkt and pkt[5] == 10  # stuffed: LEN counts the extra FD
    link.send(pkt)
    assert link.statuses(1)[0].error == 0
    link.send(packet(1, READ, struct.pack("<HH", GOAL_POSITION, 4)))
    (s,) = link.statuses(1)
    assert s.raw[7:14] == bytes.fromhex("55 00 FF FF FD FD 00")  # the device stuffs too
    assert struct.unpack_from("<H", s.raw, 5)[0] == 9
    assert s.params == b"\xff\xff\xfd\x00"


# ---- resynchronisation ---------------------------------------------------------------------------


def test_resync_after_garbage(link):
    link.send(bytes.fromhex("00 FF 12 FF FF FF FD 01 FD FF FF FD 00 FD 55 FF FF"))
    link.send(packet(1, PING))
    check_ping(link.statuses(1)[0], 1)


def test_resync_after_partial_packet(link):
    cut = packet(2, READ, struct.pack("<HH", PRESENT_POSITION, 4))[:9]
    link.send(cut + packet(1, PING))  # the PING completes the cut packet: CRC error, rescan
    crc_err, ping = link.statuses(2)
    assert (crc_err.id, crc_err.error) == (2, ERR_CRC)
    check_ping(ping, 1)
    link.send(cut)  # cut again, then silence: dropped after the inter-byte timeout
    # The timeout runs on the device's clock; a realtime emulator on a loaded machine (the avr
    # tier above all) can lag the wall clock, so allow it ten timeouts.
    time.sleep(RX_TIMEOUT_S * 10)
    link.send(packet(3, PING))
    check_ping(link.statuses(1)[0], 3)


def test_packets_for_other_ids_are_skipped_whole(link):
    inner = packet(1, WRITE, struct.pack("<HB", LED, 1))  # looks like a packet, inside data
    link.send(packet(9, WRITE, struct.pack("<H", GOAL_POSITION) + inner))
    link.send(packet(1, PING))
    check_ping(link.statuses(1)[0], 1)
    assert link.read(1, LED, 1) == 0


def test_oversize_packet_is_dropped(link):
    link.send(HEADER + bytes([1]) + struct.pack("<H", 600) + bytes([WRITE]) + bytes(40))
    link.send(packet(1, PING))
    check_ping(link.statuses(1)[0], 1)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    garbage=st.binary(max_size=300)
    | st.lists(
        st.sampled_from([b"\xff", b"\xfd", b"\x00", b"\x01", b"\x03", HEADER, HEADER + b"\x01"]),
        max_size=40,
    ).map(b"".join)
)
def test_random_bytes_then_ping_still_answers(link, garbage):
    """Whatever came before, a PING is answered correctly; the device sends nothing but
    well-formed status packets (CRC errors for the garbage that looked like our packets)."""
    link.send(garbage)
    link.send(packet(1, PING))
    deadline = time.monotonic() + REPLY_TIMEOUT_S + RX_TIMEOUT_S
    while True:
        s = link._take()
        if s is not None:
            if s.id == 1 and s.params:
                check_ping(s, 1)
                break
            assert s.id in (1, 2, 3) and s.error & 0x7F in (ERR_CRC, ERR_LENGTH, ERR_INSTRUCTION)
            continue
        assert time.monotonic() < deadline, f"no PING status; device sent {link.buf.hex(' ')}"
        link.buf += link.ser.read(4096)
        time.sleep(0.0005)
    link.drain(RX_TIMEOUT_S * 2)


# ---- one source of truth -------------------------------------------------------------------------


def _c_defines(header: str, prefix: str) -> dict[str, int]:
    text = (ROOT / "firmware" / "core" / header).read_text()
    pattern = rf"#define {prefix}(\w+) (0x[0-9A-F]+|\d+)u"
    return {m[1]: int(m[2], 0) for m in re.finditer(pattern, text)}


def test_c_protocol_constants_agree_with_dynamixel_sdk():
    sdk = pytest.importorskip("dynamixel_sdk")
    from dynamixel_sdk import protocol2_packet_handler as p2

    inst = _c_defines("dxl_slave.h", "DXL_INST_")
    assert inst and all(getattr(sdk, "INST_" + name) == v for name, v in inst.items())
    err = _c_defines("dxl_slave.h", "DXL_ERR_")
    err.pop("NONE"), err.pop("ALERT")
    assert len(err) == 7 and all(getattr(p2, "ERRNUM_" + n) == v for n, v in err.items())
    ids = _c_defines("dxl_slave.h", "DXL_ID_")
    assert ids == {"BROADCAST": sdk.BROADCAST_ID, "MAX": sdk.MAX_ID}
