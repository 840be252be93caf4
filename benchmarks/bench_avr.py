"""avr-tier figures (issue 7): cycle counts of the Mega 2560 build in simavr, encoder limit, RTF.

Cycle counts come from the harness' probes (sim_device/avr/harness.h): from a routine's first
instruction to its return, interrupts nested in it excluded; they are exact and repeatable.  The
tick is measured during the move of bench_board (Profile Velocity 20000 counts/s, Profile
Acceleration 200000 counts/s^2, goals +-8192 counts alternating every 0.5 s), on the 1-axis ELF
(make firmware-avr: hilbridge-mega-1axis.elf) and the 3-axis one, as cycles per control period:
hb_control_tick's cycles over the periods it ran (a call after a late loop runs the missed ones,
so the call maximum is of several periods); the routines of the 3-axis
tick (TICK_ROUTINES) in the same move, each with the routines it calls.  The encoder ISR figure is
vector to RETI plus the 5-cycle interrupt response of the ATmega2560 (datasheet 7.8); the Uno's
(one pin-change vector for both axes) the same with the 328P's 4 cycles, both axes driven at
4000 edges/s, 1/256 apart, so that they edge in every relative phase. RTF: simulated seconds per
wall second, during the move and at rest.
Skipped (no figures) when the avr tier is not built.
"""

from __future__ import annotations

import struct
import sys
import time

from host.dynamixel import protocol as dxl
from sim_device.avr.board import BOARDS

F_CPU = 16_000_000
TICK_CYCLES = F_CPU // 1000


def _sync_write(addr: int, size: int, values: dict[int, int]) -> bytes:
    params = struct.pack("<HH", addr, size)
    for dxl_id, value in values.items():
        params += bytes([dxl_id]) + value.to_bytes(size, "little", signed=value < 0)
    return dxl.build_packet(dxl.BROADCAST_ID, dxl.SYNC_WRITE, params)


def _setup(board, axes: int) -> None:
    ids = range(1, axes + 1)
    # one packet at a time, as a host waiting out each one's handling, so that the packet figures
    # below are of one packet alone (back to back they are buffered: tests/test_avr_link.py)
    for addr, size, value in ((108, 4, 200_000), (112, 4, 20_000), (64, 1, 1)):
        board.write(_sync_write(addr, size, {i: value for i in ids}))
        board.step(0.005)
    board.step(0.02)


def _move(board, axes: int, seconds: float) -> None:
    for k in range(round(seconds / 0.5)):
        goal = 8192 if k % 2 == 0 else -8192
        board.write(_sync_write(116, 4, {i: goal for i in range(1, axes + 1)}))
        board.step(0.5)


def _tick_cycles(elf: str, axes: int):
    from sim_device.avr import AvrBoard

    with AvrBoard(axes=axes, elf=elf) as board:
        _setup(board, axes)
        board.probe(0, "hb_control_tick")
        board.probe(1, BOARDS["mega"].vector_addr("INT0"))
        late0 = _ticks_late(board)
        t0 = time.perf_counter()
        _move(board, axes, 2.0)
        wall = time.perf_counter() - t0
        tick = board.probe_stats(0)
        periods = tick.count + _ticks_late(board) - late0
        return tick, tick.total / periods, board.probe_stats(1), 2.0 / wall


def _ticks_late(board) -> int:
    """Control periods the loop ran late (hal_avr.c): hb_control_tick ran them in a later call."""
    return struct.unpack("<H", board.peek(board.symbol("hb_ticks_late"), 2))[0]


# the tick's routines, one probe at a time (a probe counts the calls it makes): where its cycles go
TICK_ROUTINES = ("axis_tick_all", "profile_advance")  # (the PID step and products: inline)


def _routine_cycles(elf: str, axes: int, routine: str):
    from sim_device.avr import AvrBoard

    with AvrBoard(axes=axes, elf=elf) as board:
        _setup(board, axes)
        board.probe(0, routine)
        _move(board, axes, 2.0)
        return board.probe_stats(0)


def _packet_cycles(board, packet: bytes):
    board.probe(2, "hb_link_rx")
    board.write(packet)
    board.step(0.005)
    st = board.probe_stats(2)
    board.probe(2, None)
    return st


def _lost(rate: float) -> int:
    from sim_device.avr import AvrBoard

    with AvrBoard(axes=3) as board:
        edges0 = board.axis_state(0).edges
        board.encoder_drive(0, rate)
        board.step(0.05)
        board.encoder_drive(0, 0.0)
        board.step(0.005)
        raised = board.axis_state(0).edges - edges0
        status = board.transact(dxl.build_packet(1, dxl.READ, struct.pack("<HH", 132, 4)))
        seen = struct.unpack("<i", status[9:13])[0]
        return raised - seen


def run():
    from sim_device.avr import AvrBoard, unavailable_reason

    if (reason := unavailable_reason()) is not None:
        print(f"bench_avr: skipped: {reason}", file=sys.stderr)
        return []
    out = []
    for chip in (BOARDS["mega-1axis"], BOARDS["mega"]):
        axes, elf = chip.axes, str(chip.elf)
        tick, per_period, isr, rtf = _tick_cycles(elf, axes)
        out += [(f"avr_tick_{axes}axis_cycles_min", tick.min, "cycles"),
                (f"avr_tick_{axes}axis_cycles_mean", round(per_period), "cycles"),
                (f"avr_tick_{axes}axis_call_cycles_max", tick.max, "cycles"),
                (f"avr_tick_{axes}axis_cpu_share_1khz", round(100 * per_period / TICK_CYCLES, 1),
                 "%"),
                (f"avr_rtf_{axes}axis_moving", round(rtf, 2), "x")]
        if axes == 3:
            out += [("avr_encoder_isr_cycles", isr.max + BOARDS["mega"].int_response_cycles,
                     "cycles")]
            for routine in TICK_ROUTINES:
                st = _routine_cycles(elf, axes, routine)
                out += [(f"avr_{routine}_3axis_cycles_mean", round(st.mean), "cycles"),
                        (f"avr_{routine}_3axis_calls_per_tick", round(st.count / tick.count, 1),
                         "calls")]
    with AvrBoard(axes=3) as board:
        _setup(board, 3)
        sw = _packet_cycles(board, _sync_write(116, 4, {1: 100, 2: 200, 3: 300}))
        sr = _packet_cycles(board, dxl.build_packet(
            dxl.BROADCAST_ID, dxl.SYNC_READ, struct.pack("<HH", 132, 4) + bytes([1, 2, 3])))
    out += [("avr_sync_write_3axis_cycles", sw.total, "cycles"),
            ("avr_sync_write_3axis_last_byte_cycles", sw.last, "cycles"),
            ("avr_sync_read_3axis_cycles", sr.total, "cycles"),
            ("avr_sync_read_3axis_last_byte_cycles", sr.last, "cycles")]
    with AvrBoard(axes=3) as board:  # at rest: the loop polling, no edges
        board.step(0.05)
        t0 = time.perf_counter()
        board.step(1.0)
        out.append(("avr_rtf_3axis_idle", round(1.0 / (time.perf_counter() - t0), 2), "x"))
    uno = BOARDS["uno"]
    with AvrBoard(axes=uno.axes, elf=uno.elf) as board:
        board.step(0.01)
        board.probe(0, uno.vector_addr("PCINT1"))
        for k, rate in enumerate((4000.0, 4000.0 * 255 / 256)):  # every relative phase
            board.encoder_drive(k, rate)
        board.step(0.5)
        st = board.probe_stats(0)
    out += [("avr_uno_encoder_isr_cycles_min", st.min + uno.int_response_cycles, "cycles"),
            ("avr_uno_encoder_isr_cycles_max", st.max + uno.int_response_cycles, "cycles")]
    lo, hi = 50_000, 300_000  # edges/s: lossless / lossy (tests/test_avr_tier.py RATES)
    while hi - lo > 1_000:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if _lost(mid) == 0 else (lo, mid)
    out.append(("avr_encoder_max_lossless_edge_rate", lo, "edges/s"))
    return out
