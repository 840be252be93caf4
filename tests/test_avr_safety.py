"""The firmware keeps control on the real target (issue 13, docs/faults.md), on the Mega ELF in
simavr: three bare seed 004 motors, goals 1500 / -1500 / 1500 counts, the host polling Present
Position with a SYNC_READ every millisecond as `hilbridge goals --wait` does.

- At the defaults the move stays within Velocity Limit (44), so within the edge rate the Mega
  counts: every poll is answered, the goals are reached, no Hardware Error bit.
- With Velocity Limit at its maximum the goals are steps, the bare motors run up towards
  270 000 edges/s and the encoder interrupts outrank the control tick: the encoder guard brakes
  the bridges and the axes stop with ENCODER | CONTROL_LOST -- while every poll is still
  answered. REBOOT gives the axes back.
- In the build without the encoder guard the watchdog is the last line: the starved board
  resets itself and comes back with CONTROL_LOST and torque off.
"""

from __future__ import annotations

import struct

import pytest
from avr_support import requires_avr
from dxl_wire import BROADCAST, packet, read, sync_write, write

from host.control_table import CT_VELOCITY_LIMIT

pytestmark = requires_avr()

GOALS = {1: 1500, 2: -1500, 3: 1500}
IDS = tuple(GOALS)
SYNC_READ, REBOOT = 0x82, 0x08
VELOCITY_LIMIT, TORQUE_ENABLE, HARDWARE_ERROR = 44, 64, 70
GOAL_POSITION, PRESENT_POSITION = 116, 132
ENCODER, CONTROL_LOST = 0x08, 0x40
VELOCITY_LIMIT_MAX = 1_000_000
# Board time within which each poll's three answers are in: the worst measured is 10 ms, the poll
# behind the goals' SYNC_WRITE and the first ticks of the move (docs/faults.md); the host's read
# timeout is 0.1 s.
REPLY_S = 0.020
POLL = packet(BROADCAST, SYNC_READ, struct.pack("<HH", PRESENT_POSITION, 4) + bytes(IDS))


def _statuses(buf: bytearray) -> list[bytes]:
    """The complete status packets at the front of buf, taken out of it."""
    out = []
    while (start := buf.find(b"\xff\xff\xfd\x00")) >= 0 and len(buf) >= start + 7:
        end = start + 7 + (buf[start + 5] | buf[start + 6] << 8)
        if len(buf) < end:
            break
        out.append(bytes(buf[start:end]))
        del buf[:end]
    return out


def _poll(board, seconds: float) -> list[float]:
    """SYNC_READs of Present Position every millisecond for `seconds`: the time each took until
    its three statuses were in (inf: not within REPLY_S)."""
    waits, buf = [], bytearray()
    for _ in range(round(seconds / 1e-3)):
        t0, got = board.time_s, 0
        board.write(POLL)
        while got < len(IDS) and board.time_s - t0 < REPLY_S:
            board.run_steps(1)
            buf += board.read()
            got += len(_statuses(buf))
        waits.append(board.time_s - t0 if got == len(IDS) else float("inf"))
        board.step(max(0.0, 1e-3 - (board.time_s - t0)))
    return waits


def _start(board, velocity_limit: int | None) -> None:
    if velocity_limit is not None:
        board.write(sync_write(VELOCITY_LIMIT, 4, {i: velocity_limit for i in IDS}))
        board.step(0.06)  # an EEPROM item: 3.4 ms a changed byte
    board.write(sync_write(TORQUE_ENABLE, 1, {i: 1 for i in IDS}))
    board.step(0.005)
    board.write(sync_write(GOAL_POSITION, 4, GOALS))


def _errors(board) -> list[int]:
    return [read(board, i, HARDWARE_ERROR, 1, signed=False) for i in IDS]


def test_a_default_move_stays_countable_and_every_poll_is_answered():
    from sim_device.avr import AvrBoard

    with AvrBoard(axes=3) as board:
        _start(board, None)
        waits = _poll(board, 0.25)
        assert max(waits) <= REPLY_S
        assert _errors(board) == [0, 0, 0]
        for i, goal in GOALS.items():
            assert abs(read(board, i, PRESENT_POSITION, 4) - goal) <= 16, i
            assert abs(board.axis_state(i - 1).count - goal) <= 16, i


def test_edges_beyond_count_stop_the_axes_and_the_board_answers_throughout():
    from sim_device.avr import AvrBoard

    with AvrBoard(axes=3) as board:
        _start(board, VELOCITY_LIMIT_MAX)
        waits = _poll(board, 0.2)
        assert max(waits) <= REPLY_S, f"a poll unanswered at {waits.index(max(waits))} ms"
        assert all(e & (ENCODER | CONTROL_LOST) == ENCODER | CONTROL_LOST for e in _errors(board))
        for i in IDS:
            state = board.axis_state(i - 1)
            assert read(board, i, TORQUE_ENABLE, 1) == 0
            assert state.duty == 0 and abs(state.omega_rad_s) < 1.0, i  # braked to rest
            # short of the goal: it was stopped, not left to arrive
            assert abs(state.count) < abs(GOALS[i]), i
        # REBOOT: the error bits gone, the guard's pins back; at the default limit a move again
        for i in IDS:
            assert board.transact(packet(i, REBOOT))[8] & 0x7F == 0
        board.step(0.02)
        assert _errors(board) == [0, 0, 0]
        start = {i: board.axis_state(i - 1).count for i in IDS}
        for i in IDS:
            write(board, i, VELOCITY_LIMIT, struct.pack("<I", CT_VELOCITY_LIMIT))
        board.step(0.06)
        board.write(sync_write(TORQUE_ENABLE, 1, {i: 1 for i in IDS}))
        board.step(0.005)
        targets = {i: read(board, i, PRESENT_POSITION, 4) + 1000 for i in IDS}
        board.write(sync_write(GOAL_POSITION, 4, targets))
        assert max(_poll(board, 0.15)) <= REPLY_S
        assert _errors(board) == [0, 0, 0]
        for i in IDS:
            moved = board.axis_state(i - 1).count - start[i]
            assert abs(moved - 1000) <= 16, (i, moved)


@pytest.mark.parametrize("name", ["mega-noguard"])
def test_without_the_guard_the_watchdog_resets_a_starved_board(name):
    from sim_device.avr import AvrBoard
    from sim_device.avr.board import BOARDS

    with AvrBoard(axes=3, elf=BOARDS[name].elf) as board:
        _start(board, VELOCITY_LIMIT_MAX)
        board.step(0.2)
        assert board.resets >= 1
        board.read()
        assert max(_poll(board, 0.02)) <= REPLY_S  # back, and answering
        for e, i in zip(_errors(board), IDS, strict=True):
            assert e & CONTROL_LOST, i
            assert read(board, i, TORQUE_ENABLE, 1) == 0
            assert abs(board.axis_state(i - 1).omega_rad_s) < 1.0, i
