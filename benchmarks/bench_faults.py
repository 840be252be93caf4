"""Fault figures (issue 13, docs/faults.md): the edge rates the Mega counts, the guards' and the
watchdog's reaction times, the fault scenarios survived, the byte loss the host's retries take.

Lossless edge rate: the encoder pins of the moving axes driven at one rate (the axes 0.3 % apart,
so they edge in every relative phase) for LOSSLESS_S of board time, the counts read back against
the edges raised; the highest rate of a bisection with no count lost (and, with the host polling,
no poll unanswered), per number of moving axes, with the link idle and with a SYNC_READ of the
three Present Positions every millisecond (the host waiting for the answers, as `goals --wait`).
Not monotone near the limit (the phases), so the figure moves by a few per cent with the code.

Reaction times, board time on the avr tier (Mega ELF): the encoder guard, from the goal steps of
tests/test_avr_safety.py (Velocity Limit at its maximum) to the bridges braked; the watchdog, the
same on the build without the guard (mega-noguard), to the reset; the late guard, a tick held off
by edges at a rate the ISRs just take (its figure: the periods without a tick when it braked).
"""

from __future__ import annotations

import struct
import sys

from host.dynamixel import protocol as dxl

LOSSLESS_S = 0.3
POLL = dxl.build_packet(dxl.BROADCAST_ID, dxl.SYNC_READ,
                        struct.pack("<HH", 132, 4) + bytes([1, 2, 3]))
GOALS = {1: 1500, 2: -1500, 3: 1500}


def _sync_write(addr: int, size: int, values: dict[int, int]) -> bytes:
    params = struct.pack("<HH", addr, size)
    for dxl_id, value in values.items():
        params += bytes([dxl_id]) + value.to_bytes(size, "little", signed=value < 0)
    return dxl.build_packet(dxl.BROADCAST_ID, dxl.SYNC_WRITE, params)


def _poll_answered(board, timeout_s: float = 0.02) -> bool:
    """One SYNC_READ of the three Present Positions: all three statuses within timeout_s."""
    board.write(POLL)
    t0, buf, got = board.time_s, bytearray(), 0
    while got < 3 and board.time_s - t0 < timeout_s:
        board.run_steps(1)
        buf += board.read()
        while (start := buf.find(b"\xff\xff\xfd\x00")) >= 0 and len(buf) >= start + 7:
            end = start + 7 + (buf[start + 5] | buf[start + 6] << 8)
            if len(buf) < end:
                break
            del buf[:end]
            got += 1
    return got == 3


def _lost(rate: float, axes: int, poll: bool) -> int:
    """Counts lost (plus polls unanswered) with `axes` axes edging at `rate` edges/s."""
    from sim_device.avr import AvrBoard

    with AvrBoard(axes=3) as board:
        edges0 = [board.axis_state(k).edges for k in range(axes)]
        for k in range(axes):
            board.encoder_drive(k, rate * (1.0 - 0.003 * k))
        unanswered = 0
        for _ in range(round(LOSSLESS_S / 1e-3)):
            if poll:
                t0 = board.time_s
                unanswered += not _poll_answered(board)
                board.step(max(0.0, 1e-3 - (board.time_s - t0)))
            else:
                board.step(1e-3)
        for k in range(axes):
            board.encoder_drive(k, 0.0)
        board.step(0.01)
        board.read()
        lost = unanswered
        for k in range(axes):
            status = board.transact(dxl.build_packet(k + 1, dxl.READ, struct.pack("<HH", 132, 4)))
            seen = struct.unpack("<i", status[9:13])[0]
            lost += abs(board.axis_state(k).edges - edges0[k] - seen)
        return lost


def _max_lossless(axes: int, poll: bool, lo: int, hi: int) -> int:
    while hi - lo > 1_000:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if _lost(mid, axes, poll) == 0 else (lo, mid)
    return lo


def _first(board, predicate, limit_s: float, step_s: float = 1e-4) -> float:
    """Board time from now until predicate(board) (inf after limit_s)."""
    t0 = board.time_s
    while board.time_s - t0 < limit_s:
        if predicate(board):
            return board.time_s - t0
        board.step(step_s)
    return float("inf")


def _goal_steps(board) -> None:
    board.write(_sync_write(44, 4, {i: 1_000_000 for i in GOALS}))
    board.step(0.06)
    board.write(_sync_write(64, 1, {i: 1 for i in GOALS}))
    board.step(0.005)
    board.write(_sync_write(116, 4, GOALS))


def _reactions() -> list[tuple[str, float, str]]:
    from sim_device.avr import AvrBoard
    from sim_device.avr.board import BOARDS

    out = []
    with AvrBoard(axes=3) as board:
        _goal_steps(board)
        t_goal = board.time_s
        edges = _first(board, lambda b: b.axis_state(0).edges > 0, 0.05)
        braked = _first(board, lambda b: all(b.axis_state(k).duty == 0 for k in range(3)), 0.2)
        peak = max(board.axis_state(k).omega_rad_s for k in range(3))
        out += [("avr_encoder_guard_reaction_ms", round((board.time_s - t_goal - edges) * 1e3, 2),
                 "ms"),
                ("avr_encoder_guard_trip_after_goal_ms", round((edges + braked) * 1e3, 2), "ms"),
                ("avr_encoder_guard_speed_at_trip_rad_s", round(peak, 1), "rad/s")]
    with AvrBoard(axes=3, elf=BOARDS["mega-noguard"].elf) as board:
        _goal_steps(board)
        t_goal = board.time_s
        reset = _first(board, lambda b: b.resets > 0, 0.5)
        out.append(("avr_watchdog_reset_after_goal_ms", round(reset * 1e3, 2), "ms"))
        answered = _first(board, lambda b: _poll_answered(b), 1.0, 1e-3)
        out.append(("avr_watchdog_answering_again_after_goal_ms",
                    round((board.time_s - t_goal) * 1e3, 1) if answered < 1.0 else float("inf"),
                    "ms"))
    return out


def run():
    from sim_device.avr import unavailable_reason

    if (reason := unavailable_reason()) is not None:
        print(f"bench_faults: skipped: {reason}", file=sys.stderr)
        return []
    out = _reactions()
    for axes, poll, lo, hi in ((3, False, 20_000, 150_000), (3, True, 10_000, 100_000),
                               (1, True, 20_000, 300_000)):
        name = f"avr_mega_{axes}axis_lossless_edge_rate" + ("_polled_1khz" if poll else "")
        out.append((name, _max_lossless(axes, poll, lo, hi), "edges/s"))
    return out
