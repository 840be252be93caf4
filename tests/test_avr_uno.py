"""The Uno's encoders (firmware/arduino/hal_avr.c, PCINT1_vect): one pin-change interrupt serves
both axes, so when both move it runs for each axis's edges, back to back when they come close
together.  Its cycles, and both axes moving while the host streams SYNC_WRITE/SYNC_READ at
1 Mbit/s: no byte lost, no reply missing, no count lost.
"""

from __future__ import annotations

import math
import struct

import pytest
from avr_support import avr_board as board
from avr_support import requires_avr
from dxl_wire import BROADCAST, crc16, packet, read, sync_write
from test_avr_link import BYTE_S, F_CPU, SYNC_READ, lost_bytes

from sim_device.avr.board import BOARDS

pytestmark = requires_avr()

UNO = BOARDS["uno"]
ENCODER_ISR_BUDGET_CYCLES = 80  # issue 7
FRAME_CYCLES = round(BYTE_S * F_CPU)  # 160: 8N1 at 1 Mbit/s
GOAL_POSITION, PRESENT_POSITION, HARDWARE_ERROR_STATUS = 116, 132, 70
ENCODER_ERROR = 0x08
IDS = (1, 2)
COUNTS_PER_RAD = 2048 / (2 * math.pi)  # seed004's encoder, x4


def isr_cycles(rates: tuple[float, float], edges: int) -> tuple[int, int]:
    """(min, max) cycles of the pin-change ISR, vector to RETI plus the interrupt response, while
    the axes are driven from count 0 at rates (edges/s, negative: backwards) for `edges` edges of
    the faster one, then back to 0.  Both axes at one rate edge in the same cycle."""
    with board("uno") as b:
        b.step(0.01)
        b.probe(0, UNO.vector_addr("PCINT1"))
        seconds = edges / max(abs(r) for r in rates)
        for k, r in enumerate(rates):
            b.encoder_drive(k, r)
        b.step(seconds)
        for k, r in enumerate(rates):
            b.encoder_drive(k, -r)
        b.step(seconds)
        st = b.probe_stats(0)
        assert st.count >= edges
        return st.min + UNO.int_response_cycles, st.max + UNO.int_response_cycles


@pytest.mark.parametrize("rates", [(4000, 0), (0, 4000), (4000, 4000)],
                         ids=["axis1", "axis2", "both"])
def test_pin_change_isr_within_the_encoder_budget(rates):
    """One run of the ISR decodes both axes (the one whose levels did not change steps by 0): with
    one or both axes changing it stays within the issue's 80 cycles, +1 and -1 steps (200 edges
    out and back: no count byte carries)."""
    lo, hi = isr_cycles(rates, 200)
    print(f"uno pin-change ISR, {rates}: {lo}..{hi} cycles")
    assert hi <= ENCODER_ISR_BUDGET_CYCLES


def test_pin_change_isr_twice_fits_in_the_two_frames_udr0_holds():
    """The ISR's longest path -- both axes stepping back from 0 and forward again, every count byte
    borrowing, then carrying -- twice back to back is shorter than two frames at 1 Mbit/s, the time
    UDR0's FIFO of two covers: a byte that completes as the first run begins is read before the
    byte after next overruns it.  (The compiler's version took 2 x 168 cycles and lost bytes.)"""
    _, longest = isr_cycles((-4000, -4000), 2)
    print(f"uno pin-change ISR, longest path: {longest} cycles")
    runs, fifo_bytes = 2, 2
    assert runs * longest < fifo_bytes * FRAME_CYCLES


def goals(rounds: int, goal0: int) -> list[int]:
    return [goal0 + rounds * i for i in IDS]


def stream(b, seconds: float, goal0: int = 0) -> tuple[int, list[str]]:
    """The host's loop for seconds of simulated time: a SYNC_WRITE of Goal Position (goals()),
    then a SYNC_READ of Present Position, back to back, and both status packets awaited.  Returns
    the rounds sent and what was wrong with the replies (missing, damaged, out of order, counts
    going backwards)."""
    wrong: list[str] = []
    last = [-(2**31)] * len(IDS)
    rounds = 0
    t_end = b.time_s + seconds
    while b.time_s < t_end:
        rounds += 1
        b.write(sync_write(GOAL_POSITION, 4, dict(zip(IDS, goals(rounds, goal0), strict=True))))
        b.write(packet(BROADCAST, SYNC_READ, struct.pack("<HH", PRESENT_POSITION, 4) + bytes(IDS)))
        for k, i in enumerate(IDS):
            try:
                st = b.transact(b"", timeout_s=0.02)
            except TimeoutError:
                wrong.append(f"round {rounds}: no status from ID {i}")
                continue
            if (len(st) != 15 or crc16(st[:-2]) != struct.unpack("<H", st[-2:])[0]
                    or st[4] != i or st[8] & 0x7F):
                wrong.append(f"round {rounds}: ID {i}: {st.hex()}")
                continue
            pos = struct.unpack("<i", st[9:13])[0]
            if pos < last[k]:
                wrong.append(f"round {rounds}: ID {i} went back {last[k]} -> {pos}")
            last[k] = pos
    return rounds, wrong


# 1/256 apart: the axes' edges drift through every relative phase, both in one run of the ISR and
# each in a run of its own, back to back (the case that lost bytes before the ISR was written in
# assembly: 2 x 168 cycles).
DETUNE = 1 + 1 / 256
STREAM_S = 0.25


@pytest.mark.parametrize("rate", [8_000, 20_000, 40_000])
def test_both_axes_moving_while_the_link_streams_lose_nothing(rate):
    """Both encoders driven at rate (edges/s per axis) for STREAM_S while the host streams: every
    reply arrives whole and in order, no received byte is lost (the USART's DOR0 and the ring:
    hb_rx_overruns 0), every SYNC_WRITE took effect, and each axis's count equals the edges the
    harness raised, with no encoder error."""
    with board("uno") as b:
        b.step(0.01)
        before = [read(b, i, PRESENT_POSITION, 4) for i in IDS]
        edges0 = [b.axis_state(k).edges for k in range(len(IDS))]
        for k, r in enumerate((rate, rate * DETUNE)):
            b.encoder_drive(k, r)
        rounds, wrong = stream(b, STREAM_S)
        for k in range(len(IDS)):
            b.encoder_drive(k, 0.0)  # hold the pins where they are
        b.step(0.01)
        b.read()
        raised = [b.axis_state(k).edges - edges0[k] for k in range(len(IDS))]
        seen = [read(b, i, PRESENT_POSITION, 4) - before[k] for k, i in enumerate(IDS)]
        print(f"uno, both axes at {rate} edges/s: {rounds} rounds, edges {raised}, counted "
              f"{seen}, bytes lost {lost_bytes(b)}, USART overruns {b.rx_overruns}")
        assert wrong == []
        assert (b.rx_overruns, lost_bytes(b)) == (0, 0)
        assert [read(b, i, GOAL_POSITION, 4) for i in IDS] == goals(rounds, 0)
        assert seen == raised and min(raised) >= 0.99 * rate * STREAM_S
        assert all(not read(b, i, HARDWARE_ERROR_STATUS, 1) & ENCODER_ERROR for i in IDS)


@pytest.mark.parametrize("speed", [8_000, 20_000])
def test_both_axes_moving_under_control_while_the_link_streams_lose_nothing(speed):
    """The firmware drives both motors towards a far goal at Profile Velocity speed (counts/s)
    while the host streams (the measurement that found the loss: 1 packet in 300 at 3000 counts/s
    with the compiler's ISR): no reply missing, no byte lost, and once the motors are at rest with
    torque off each axis's count is the shaft's encoder position."""
    with board("uno") as b:
        for addr, size, value in ((108, 4, 200_000), (112, 4, speed), (64, 1, 1)):
            b.write(sync_write(addr, size, {i: value for i in IDS}))
            b.step(0.005)
        rounds, wrong = stream(b, STREAM_S, goal0=10**6)
        # the speed once cruising: the stream ends ~0.15 s after the 0.1 s acceleration, in the
        # loop's overshoot of up to ~20 % (its instant decides the reading); 0.1 s on it has settled
        b.step(0.1)
        cps = [round(b.axis_state(k).omega_rad_s * COUNTS_PER_RAD) for k in range(len(IDS))]
        b.write(sync_write(64, 1, {i: 0 for i in IDS}))
        b.step(0.3)
        print(f"uno, both axes under control at {speed} counts/s (now {cps}): {rounds} rounds, "
              f"bytes lost {lost_bytes(b)}, USART overruns {b.rx_overruns}")
        assert wrong == []
        assert (b.rx_overruns, lost_bytes(b)) == (0, 0)
        assert all(abs(c - speed) < 0.1 * speed for c in cps)
        assert [read(b, i, PRESENT_POSITION, 4) for i in IDS] == [
            b.axis_state(k).count for k in range(len(IDS))]
