"""Real byte timing on the native tier (issue 13; docs/faults.md): with it on (`Board(paced_uart=
True)`, `hilbridge emulate --byte-timing`) a byte takes 10 bit times (8N1) at the speed the Baud
Rate item (8) sets, both ways, and a status starts Return Delay Time (9, 2 us a unit) after the
instruction packet's last byte; off (the default) the answer is there at once."""

from __future__ import annotations

import time

import pytest
import serial
from dxl_wire import packet, write

from host.dynamixel.protocol import StatusParser
from sim_device.board import Board

PING, BAUD_RATE, RETURN_DELAY_TIME = 0x01, 8, 9
BAUD_BPS = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000}
PING_BYTES, PING_STATUS_BYTES = 10, 14


def wire_time_s(baud_code: int, return_delay: int) -> float:
    """A PING's round trip: both packets' bytes at 10 bit times each, plus the return delay."""
    return (PING_BYTES + PING_STATUS_BYTES) * 10 / BAUD_BPS[baud_code] + 2e-6 * return_delay


def configure(board: Board, baud_code: int, return_delay: int) -> None:
    write(board, 1, RETURN_DELAY_TIME, bytes([return_delay]))
    board.write(packet(1, 0x03, bytes([BAUD_RATE, 0, baud_code])))  # answered at the new speed
    board.step(0.05)
    board.read()


@pytest.mark.parametrize(("baud_code", "return_delay"), [(1, 0), (2, 250), (3, 254)])
def test_a_ping_takes_its_wire_time_on_the_board_clock(baud_code, return_delay):
    with Board(axes=1, paced_uart=True) as board:
        configure(board, baud_code, return_delay)
        t0 = board.time_s
        status = board.transact(packet(1, PING))
        elapsed = board.time_s - t0
        assert status[4] == 1 and len(status) == PING_STATUS_BYTES
        # the request is taken, and the answer readable, at step boundaries: up to 2 steps later
        expected = wire_time_s(baud_code, return_delay)
        assert expected <= elapsed + 1e-9 <= expected + 2 * board.step_s


def test_without_byte_timing_the_answer_is_there_at_once():
    with Board(axes=1) as board:
        configure(board, 1, 254)  # 57600 baud and 508 us: none of it is taken
        t0 = board.time_s
        board.write(packet(1, PING))
        assert len(board.read()) == PING_STATUS_BYTES and board.time_s == t0


def test_emulate_byte_timing_paces_the_pty(emulator_factory):
    """The realtime board with the flag: at 9600 baud and the longest return delay a PING takes
    at least its 25.5 ms on the wall clock (a lower bound only: a loaded machine adds to it)."""
    emu = emulator_factory("--axes", "1", "--byte-timing")
    with serial.Serial(emu.port, 1_000_000, timeout=0.05) as port:
        for request in (packet(1, 0x03, bytes([RETURN_DELAY_TIME, 0, 254])),
                        packet(1, 0x03, bytes([BAUD_RATE, 0, 0]))):
            port.write(request)
            time.sleep(0.2)
        port.baudrate = 9600  # the board hears a client at its Baud Rate only (compat.md)
        port.reset_input_buffer()
        rounds = []
        for _ in range(3):
            parser, t0 = StatusParser(), time.monotonic()
            port.write(packet(1, PING))
            while (status := parser.next()) is None and time.monotonic() - t0 < 5.0:
                parser.feed(port.read(max(1, port.in_waiting)))
            rounds.append(time.monotonic() - t0)
            assert status is not None and status.id == 1 and status.code == 0
    assert min(rounds) >= wire_time_s(0, 254)
