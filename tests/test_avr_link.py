"""The Dynamixel link of the AVR builds at 1 Mbit/s in the avr tier: bytes as the wire delivers
them (the harness paces the USART itself, sim_device/avr/harness.h), packets back to back, a
flood beyond what the receive ring holds, REG_WRITE's storage, and the stack's deepest point on the
Uno's 2 KB.
"""

from __future__ import annotations

import re
import struct

import pytest
from avr_support import ROOT, requires_avr
from avr_support import avr_board as board
from dxl_wire import BROADCAST, packet, read, sync_write

from host.control_table import ITEMS
from sim_device.avr.board import BOARDS, AvrBoard

pytestmark = requires_avr()

PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT = 1, 2, 3, 4, 5, 6, 8
SYNC_READ, BULK_READ, BULK_WRITE = 0x82, 0x92, 0x93
F_CPU = 16_000_000
BYTE_S = 10 / 1_000_000  # 8N1 at the default 1 Mbit/s


def statuses(b, pkt: bytes, n: int) -> list[bytes]:
    """The n status packets pkt is answered with (a broadcast PING, SYNC_READ, BULK_READ)."""
    return [b.transact(pkt)] + [b.transact(b"") for _ in range(n - 1)]


def lost_bytes(b) -> int:
    """The firmware's count of received bytes it lost (hal_avr.c hb_rx_overruns)."""
    return struct.unpack("<H", b.peek(b.symbol("hb_rx_overruns"), 2))[0]


@pytest.mark.parametrize("name", ["mega", "uno"])
def test_harness_delivers_bytes_one_frame_apart(name):
    """100 bytes at 1 Mbit/s are all delivered within 105 byte times, one receive interrupt each
    (simavr's own receiver, 11 bit times a byte and paced by the firmware's reads, would have
    given ~95 by then). The 5 byte times past the last frame leave room for the interrupt's
    latency (the USART holds two bytes): the count does not depend on what the firmware ran when
    the last byte came."""
    with board(name) as b:
        b.probe(0, BOARDS[name].vector_addr("USART0_RX"))
        b.write(bytes(100))  # zeros: no header, the slave drops them
        b.run_steps(round(105 * BYTE_S / b.step_s))
        assert b.probe_stats(0).count == 100
        assert b.rx_overruns == 0 and lost_bytes(b) == 0


# Items a host sets in one go before a move, each a SYNC_WRITE to every axis (the costliest to
# apply: each one re-plans the profile or re-derives the controller's coefficients).
SETUP = ((108, 4, 200_000), (112, 4, 20_000), (64, 1, 1))  # acceleration, velocity, torque on
BACK_TO_BACK = {"mega": SETUP + ((84, 2, 700), (82, 2, 40), (80, 2, 30)),  # P, I, D gains
                "uno": SETUP}


@pytest.mark.parametrize("name", ["mega", "uno"])
def test_back_to_back_sync_writes_all_take_effect(name):
    """The packets a host sends before a move, back to back at 1 Mbit/s with no pause: every one is
    applied to every axis, no byte is lost (Mega: six, Uno: three -- RX_RING in hal_avr.c)."""
    writes = BACK_TO_BACK[name]
    with board(name) as b:
        ids = range(1, BOARDS[name].axes + 1)
        b.write(b"".join(sync_write(a, s, {i: v for i in ids}) for a, s, v in writes))
        b.step(0.1)
        assert (b.rx_overruns, lost_bytes(b)) == (0, 0)
        for i in ids:
            assert [read(b, i, a, s) for a, s, _ in writes] == [v for _, _, v in writes], i


@pytest.mark.parametrize("name", ["mega", "uno"])
def test_a_flood_is_counted_and_the_link_resynchronises(name):
    """Forty Profile Velocity SYNC_WRITEs back to back are more than either ring holds: bytes are
    lost, the firmware counts them, a damaged packet is dropped whole (the value read back is
    one that was sent, never a mix), and the next packet after the flood is understood."""
    sent = [1000 + 37 * k for k in range(40)]
    with board(name) as b:
        ids = range(1, BOARDS[name].axes + 1)
        b.write(b"".join(sync_write(112, 4, {i: v + i for i in ids}) for v in sent))
        b.step(len(sent) * 30 * BYTE_S + 0.05)
        lost = lost_bytes(b)
        print(f"{name}: flood of {len(sent)} packets: {lost} bytes lost, USART overruns "
              f"{b.rx_overruns}")
        assert lost > 0 and b.rx_overruns == 0  # the ring overflows, the ISR always keeps up
        for i in ids:
            assert read(b, i, 112, 4) - i in sent
        assert b.transact(packet(1, PING))[8] == 0
        b.write(sync_write(112, 4, {i: 4321 for i in ids}))
        b.step(0.02)
        assert [read(b, i, 112, 4) for i in ids] == [4321] * len(ids)


RETURN_DELAY_TIME, OPERATING_MODE, GOAL_POSITION = 9, 11, 116


@pytest.mark.parametrize("name", ["mega", "uno"])
def test_packets_during_an_eeprom_save_lose_no_byte(name):
    """A packet arriving while the firmware saves a slot (an EEPROM item's write: into the Mega's
    mirror and queue, or programmed in place on the Uno) is received whole, whenever it comes in
    the save's first 3.5 ms: the save never holds the receive ISR off for the two frames the USART
    buffers (the queue's append once took ~300 cycles with interrupts off: overruns 1.6-3 ms
    after the write)."""
    with board(name) as b:
        mode = 4
        for gap_us in range(0, 3500, 150):
            mode = 3 if mode == 4 else 4
            b.write(packet(1, WRITE, struct.pack("<HB", OPERATING_MODE, mode)))
            b.step(gap_us * 1e-6)
            b.write(packet(1, WRITE, struct.pack("<Hi", GOAL_POSITION, gap_us)))
            b.step(0.02)
            assert b.read().count(b"\xff\xff\xfd\x00") == 2, gap_us
            assert (b.rx_overruns, lost_bytes(b)) == (0, 0), gap_us


def test_reboot_reads_the_queued_eeprom_bytes():
    """The Mega's queue programs a byte each 3.4 ms; a REBOOT before the bytes are programmed loads
    them all the same, and one after a broadcast FACTORY_RESET of a blank EEPROM (every axis' slot
    queued: 207 bytes, 0.7 s of programming) is served without a watchdog reset (the slots' load
    once looked for each byte among all those queued, past the watchdog's 30 ms)."""
    with board("mega") as b:
        b.write(packet(BROADCAST, FACTORY_RESET, b"\x02") + packet(BROADCAST, REBOOT))
        assert b.transact(packet(1, PING), 0.1)[8] == 0
        assert b.resets == 0
        b.transact(packet(2, WRITE, struct.pack("<HB", RETURN_DELAY_TIME, 20)))
        b.transact(packet(2, REBOOT))
        assert read(b, 2, RETURN_DELAY_TIME, 1) == 20
        queued = b.eeprom()
        b.step(1.0)
        assert b.eeprom() != queued  # the queue was still programming: now it is in the cells
        assert b.resets == 0 and (b.rx_overruns, lost_bytes(b)) == (0, 0)
        programmed = b.eeprom()
    with AvrBoard(axes=3, elf=BOARDS["mega"].elf, eeprom=programmed) as again:  # power cycle
        assert [read(again, i, RETURN_DELAY_TIME, 1) for i in (1, 2, 3)] == [0, 20, 0]


def worst_cases(b, axes: int) -> None:
    """Every instruction, the longest packets the Uno takes, EEPROM writes, and the control loop
    moving every axis while the link is busy."""
    ids = list(range(1, axes + 1))
    statuses(b, packet(BROADCAST, PING), axes)
    for i in ids:
        read(b, i, 0, 147)  # the whole table
        b.transact(packet(i, WRITE, struct.pack("<HB", 24, 0) + struct.pack("<I", 90)))  # EEPROM
    b.transact(packet(1, WRITE, struct.pack("<H", 7) + bytes(113)))  # ID .. Goal Position: refused
    b.write(sync_write(108, 4, {i: 100_000 for i in ids}))
    # 1000 counts/s: the stack's depth does not depend on the speed (both Uno axes at speed while
    # the link streams: test_avr_uno.py)
    b.write(sync_write(112, 4, {i: 1_000 for i in ids}))
    b.write(sync_write(64, 1, {i: 1 for i in ids}))
    b.step(0.01)
    for i in ids:
        b.transact(packet(i, REG_WRITE, struct.pack("<Hi", 116, 3000 * i)))
    b.write(packet(BROADCAST, ACTION))
    for _ in range(10):  # moving: ticks and status packets interleave
        b.step(0.02)
        statuses(b, packet(BROADCAST, SYNC_READ, struct.pack("<HH", 124, 20) + bytes(ids)), axes)
        statuses(b, packet(BROADCAST, BULK_READ, b"".join(
            bytes([i]) + struct.pack("<HH", 132, 4) for i in ids)), axes)
    b.write(packet(BROADCAST, BULK_WRITE, b"".join(
        bytes([i]) + struct.pack("<HHi", 116, 4, -2000) for i in ids)))
    b.step(0.1)
    b.transact(packet(1, 0x10))  # CLEAR: not supported, an Instruction Error status
    bad = bytearray(packet(1, PING))
    bad[-1] ^= 0xFF
    b.transact(bytes(bad))  # a CRC Error status
    b.write(sync_write(64, 1, {i: 0 for i in ids}))
    b.step(0.01)
    b.transact(packet(1, FACTORY_RESET, b"\x02"))  # the deepest path: reset, then boot the axis
    b.transact(packet(2, REBOOT))
    b.step(0.05)


@pytest.mark.parametrize("name", ["mega", "uno"])
def test_stack_headroom(name):
    """The stack's deepest point over boot and the worst cases (RAM painted before reset, read
    back): at least STACK_MARGIN bytes above .bss were never touched, and no byte was lost on the
    way (a lost byte would leave a packet, and the path it takes, out of the run)."""
    with board(name) as b:
        boot = b.stack_unused
        b.probe(0, "hb_link_rx")  # the loop's two paths (hilbridge.ino)
        b.probe(1, "hb_control_tick")
        worst_cases(b, BOARDS[name].axes)
        assert b.transact(packet(1, PING))[8] == 0
        free = b.stack_unused
        assert (b.rx_overruns, lost_bytes(b)) == (0, 0)
        link, tick = b.probe_stats(0).stack_max, b.probe_stats(1).stack_max
        stack_room = BOARDS[name].ram_end + 1 - (b.symbol("_end") & 0xFFFF)  # above .bss
    print(f"{name}: stack never reached {free} bytes above .bss (after boot: {boot}); deepest "
          f"from the top of RAM: {link} bytes (a packet), {tick} (the control tick)")
    assert free >= STACK_MARGIN
    # the painted RAM's deepest written byte lies on one of the paths the probes measured
    assert stack_room - free <= max(stack_room - boot, link, tick)


# Room left below the deepest point the run reached, for what the run may have missed there: an
# interrupt arriving at that very point (on the Uno the UART's receive ISR takes 12 bytes, the
# others less, the pin-change ISR 3; they do not nest) and a deeper float routine on the way,
# three times over.
STACK_MARGIN = 64


def longest_write() -> int:
    """The longest write the table's rules let through: a run of adjacent writable items."""
    best = run = end = 0
    for it in sorted(ITEMS, key=lambda it: it.address):
        if it.access != "RW":
            run = 0
            continue
        run = run + it.size if it.address == end else it.size
        end = it.address + it.size
        best = max(best, run)
    return best


def test_reg_write_holds_the_longest_write_the_rules_allow():
    """reg_data (control_table.h: CT_REG_MAX bytes per axis) is sized for the longest run of
    writable items in control_table.def, not for the whole writable span (113 bytes)."""
    header = (ROOT / "firmware" / "core" / "control_table.h").read_text()
    (reg_max,) = re.findall(r"#define CT_REG_MAX (\d+)u", header)
    assert longest_write() == int(reg_max) == 20


@pytest.mark.parametrize("name", ["mega", "uno"])
def test_reg_write_of_the_longest_run_is_applied_by_action(name):
    """Goal PWM .. Goal Position in one REG_WRITE (20 bytes): held, then applied by ACTION."""
    values = struct.pack("<hhiIIi", 0, 0, 0, 50_000, 2_000, 1234)  # 100, 102, 104, 108, 112, 116
    with board(name) as b:
        assert b.transact(packet(1, REG_WRITE, struct.pack("<H", 100) + values))[8] == 0
        assert read(b, 1, 69, 1) == 1 and read(b, 1, 116, 4) == 0  # registered, not applied
        assert b.transact(packet(1, ACTION))[8] == 0
        assert [read(b, 1, a, 4) for a in (108, 112, 116)] == [50_000, 2_000, 1234]
        assert read(b, 1, 69, 1) == 0
