"""Soak: a lockstep board under random valid and invalid traffic while its axes move.

    python fuzz/soak.py --seconds 3600               # native tier, one simulated hour
    python fuzz/soak.py --tier avr --seconds 60      # the Mega build in simavr (stack probes)
    python fuzz/soak.py --tier avr --avr-build uno --seconds 60   # the Uno: 2 KB of RAM

A host cycle every 10 ms of virtual time, as a streaming host runs one: a SYNC_WRITE of Goal
Position (each axis on its own sine inside its limits, position mode, a trapezoid profile), a
SYNC_READ of Present Position, one random valid request (PING, a READ of any item, a WRITE of a
value inside an item's range), and, every other cycle, one random invalid request (a WRITE
outside the range or a limit, an EEPROM item under torque, a READ past the table, an unknown
instruction, a damaged CRC) whose error status is known beforehand; now and then noise bytes on
the line, followed by a pause longer than the slave's 10 ms receive timeout.
Checked throughout: every request gets exactly the statuses the protocol gives it (a broadcast
SYNC_WRITE none, a SYNC_READ one per axis) with the expected error, nothing else is sent, no TX
byte is lost; sampled every `sample_s` of virtual time: the process' resident set (/proc) and
the Python heap (tracemalloc), which must stay bounded; on the avr tier the stack's deepest point
(the firmware's loop paths probed, and the painted RAM never reached).
Results go to build/fuzz/soak-native.json / soak-avr-<build>.json for benchmarks/bench_fuzz.py.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import struct
import sys
import time
import tracemalloc
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from host.dynamixel.protocol import (  # noqa: E402
    BROADCAST_ID,
    PING,
    READ,
    SYNC_READ,
    SYNC_WRITE,
    WRITE,
    StatusParser,
    build_packet,
)
from host.tools.gen_control_table import parse_def  # noqa: E402

_, ITEM_LIST = parse_def((ROOT / "firmware/core/control_table.def").read_text())
ITEMS = {it["const"]: it for it in ITEM_LIST}
# RAM items a host writes while axes move, and values that keep the moves going
SAFE_WRITES = {"LED": (0, 1), "PROFILE_VELOCITY": (1_000, 60_000),
               "PROFILE_ACCELERATION": (10_000, 500_000)}
ERR_NONE, ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE, ERR_DATA_LIMIT, ERR_ACCESS = 0, 2, 3, 4, 6, 7
CYCLE_S = 0.010
# Virtual time a request may wait for its statuses: the native board answers at once; the AVR
# after its loop gets to the packet (a SYNC_WRITE's three profile plans take ~2 ms of its CPU,
# the ticks that were due run first), measured up to ~7 ms.
REPLY_TIMEOUT_S = {"native": 0.005, "avr": 0.030}
AMPLITUDE_COUNTS = 3000
LIMIT_COUNTS = 5000
CT_SIZE = 147


@dataclass
class SoakReport:
    tier: str
    simulated_s: float = 0.0
    wall_s: float = 0.0
    requests: int = 0          # packets sent that the protocol answers
    invalid_requests: int = 0  # of them, the ones answered with an error
    broadcasts: int = 0        # SYNC_WRITEs (no answer)
    cycles: int = 0            # host cycles (SYNC_WRITE, SYNC_READ, requests, a pause)
    noise_bursts: int = 0
    noise_bytes: int = 0
    statuses: int = 0          # statuses received, all expected
    samples: list = field(default_factory=list)  # (t_s, rss_kB, py_heap_B, py_peak_B)
    stack: dict = field(default_factory=dict)    # avr: deepest points, bytes never reached

    @property
    def packets(self) -> int:
        return self.requests + self.broadcasts

    def _warm(self) -> tuple:
        """The second sample: the board, its buffers, the parser and the caches in use."""
        return self.samples[1] if len(self.samples) > 2 else self.samples[0]

    def rss_growth_kB(self) -> int:
        """Resident set from the warm sample to the last."""
        return self.samples[-1][1] - self._warm()[1]

    def py_growth_B(self) -> int:
        """Python heap (tracemalloc) from the warm sample to the last."""
        return self.samples[-1][2] - self._warm()[2]


def py_heap_B() -> tuple[int, int]:
    """The Python heap tracemalloc sees, less what this module allocated (its report's samples
    grow by one a minute), and tracemalloc's peak."""
    snapshot = tracemalloc.take_snapshot().filter_traces(
        [tracemalloc.Filter(False, __file__), tracemalloc.Filter(False, tracemalloc.__file__)])
    return sum(stat.size for stat in snapshot.statistics("filename")), \
        tracemalloc.get_traced_memory()[1]


def rss_kB() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


class Host:
    """The soak's host: packets out, statuses in, every one accounted for."""

    def __init__(self, board, report: SoakReport) -> None:
        self.board = board
        self.report = report
        self.parser = StatusParser()
        self.timeout_s = REPLY_TIMEOUT_S[report.tier]

    def exchange(self, packet: bytes, expect: list[tuple[int, int]]) -> list:
        """Send packet; its statuses, which must be `expect` ((id, error) each) in order, within
        the tier's REPLY_TIMEOUT_S of virtual time."""
        b = self.board
        b.write(packet)
        got = []
        deadline = b.time_s + self.timeout_s
        while True:
            self.parser.feed(b.read())
            got += self.parser.packets()
            if len(got) >= len(expect) or b.time_s >= deadline:
                break
            b.run_steps(1)
        answered = [(s.id, s.code) for s in got]
        if answered != expect:
            raise AssertionError(f"t={b.time_s:.3f} s: {packet.hex(' ')} answered {answered}, "
                                 f"expected {expect}")
        self.report.statuses += len(got)
        return got


def random_valid(rng: random.Random, ids: list[int]) -> tuple[bytes, list]:
    dxl_id = rng.choice(ids)
    kind = rng.randrange(3)
    if kind == 0:
        return build_packet(dxl_id, PING), [(dxl_id, ERR_NONE)]
    if kind == 1:
        it = rng.choice(ITEM_LIST)
        return (build_packet(dxl_id, READ, struct.pack("<HH", it["address"], it["size"])),
                [(dxl_id, ERR_NONE)])
    name = rng.choice(sorted(SAFE_WRITES))
    it = ITEMS[name]
    v = rng.randint(*SAFE_WRITES[name])
    data = struct.pack("<H", it["address"]) + v.to_bytes(it["size"], "little")
    return build_packet(dxl_id, WRITE, data), [(dxl_id, ERR_NONE)]


def random_invalid(rng: random.Random, ids: list[int]) -> tuple[bytes, list]:
    dxl_id = rng.choice(ids)
    kind = rng.randrange(6)
    if kind == 0:  # Goal Position beyond Max Position Limit (position mode)
        goal = LIMIT_COUNTS + rng.randint(1, 10**6)
        return (build_packet(dxl_id, WRITE, struct.pack("<Hi", 116, goal)),
                [(dxl_id, ERR_DATA_LIMIT)])
    if kind == 1:  # LED outside 0..1
        return (build_packet(dxl_id, WRITE, struct.pack("<HB", 65, rng.randint(2, 255))),
                [(dxl_id, ERR_DATA_RANGE)])
    if kind == 2:  # an EEPROM item under torque
        return (build_packet(dxl_id, WRITE, struct.pack("<HI", 24, 10)), [(dxl_id, ERR_ACCESS)])
    if kind == 3:  # a READ past the table
        addr = rng.randint(0, CT_SIZE)
        return (build_packet(dxl_id, READ, struct.pack("<HH", addr, CT_SIZE - addr + 1)),
                [(dxl_id, ERR_ACCESS)])
    if kind == 4:  # CLEAR and the fast reads are not supported
        return build_packet(dxl_id, rng.choice([0x10, 0x8A, 0x9A, 0x07])), [
            (dxl_id, ERR_INSTRUCTION)]
    bad = bytearray(build_packet(dxl_id, PING))  # a damaged CRC
    bad[-rng.randint(1, 2)] ^= 1 << rng.randrange(8)
    return bytes(bad), [(dxl_id, ERR_CRC)]


def noise(rng: random.Random) -> bytes:
    """Line noise, sometimes a header's start (a partial packet the slave must drop)."""
    junk = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
    return junk + (b"\xff\xff\xfd\x00\x01\x40" if rng.random() < 0.5 else b"")


def setup_motion(host: Host, ids: list[int]) -> None:
    """Position mode inside +-LIMIT_COUNTS, a trapezoid profile, torque on."""
    for i in ids:
        for addr, fmt, v in ((52, "i", -LIMIT_COUNTS), (48, "i", LIMIT_COUNTS),
                             (108, "I", 200_000), (112, "I", 30_000), (64, "B", 1)):
            host.exchange(build_packet(i, WRITE, struct.pack("<H" + fmt, addr, v)),
                          [(i, ERR_NONE)])


def soak(board, seconds: float, seed: int = 1, sample_s: float = 60.0, tier: str = "native",
         probes=None) -> SoakReport:
    """Run the soak on board for `seconds` of virtual time; the report (AssertionError at the
    first request not answered as the protocol says)."""
    rng = random.Random(seed)
    report = SoakReport(tier=tier)
    host = Host(board, report)
    ids = list(range(1, board.n_axes + 1))
    tracemalloc.start()
    wall0 = time.perf_counter()
    setup_motion(host, ids)
    report.statuses = 0  # the traffic's from here on
    phases = [rng.uniform(0, 2 * math.pi) for _ in ids]
    freqs = [rng.uniform(0.2, 1.0) for _ in ids]
    t0 = board.time_s
    next_sample = t0
    cycle = 0
    while (t := board.time_s - t0) < seconds:
        if board.time_s >= next_sample:
            current, peak = py_heap_B()
            report.samples.append((round(t, 3), rss_kB(), current, peak))
            next_sample += sample_s
        goals = [round(AMPLITUDE_COUNTS * math.sin(2 * math.pi * f * t + p))
                 for f, p in zip(freqs, phases, strict=True)]
        params = struct.pack("<HH", 116, 4) + b"".join(
            bytes([i]) + struct.pack("<i", g) for i, g in zip(ids, goals, strict=True))
        host.exchange(build_packet(BROADCAST_ID, SYNC_WRITE, params), [])
        report.broadcasts += 1
        statuses = host.exchange(
            build_packet(BROADCAST_ID, SYNC_READ, struct.pack("<HH", 132, 4) + bytes(ids)),
            [(i, ERR_NONE) for i in ids])
        for s in statuses:
            pos = int.from_bytes(s.params, "little", signed=True)
            assert abs(pos) <= LIMIT_COUNTS + 200, f"axis {s.id} at {pos}"
        packet, expect = random_valid(rng, ids)
        host.exchange(packet, expect)
        report.requests += 2
        if cycle % 2:
            packet, expect = random_invalid(rng, ids)
            host.exchange(packet, expect)
            report.requests += 1
            report.invalid_requests += 1
        pause_s = CYCLE_S
        if rng.random() < 0.02:
            junk = noise(rng)
            board.write(junk)
            report.noise_bursts += 1
            report.noise_bytes += len(junk)
            pause_s += 0.012  # the slave drops a partial packet after 10 ms without a byte
        board.step(pause_s)
        host.parser.feed(board.read())
        # noise may complete no packet; a status it caused would be a whole one: none is expected
        # from garbage that holds no valid packet, and any other status is a failure
        stray = list(host.parser.packets())
        assert not stray, f"t={board.time_s:.3f} s: statuses nobody asked for: {stray}"
        host.parser.clear()
        lost = getattr(board, "tx_dropped", 0)  # the native board counts them
        assert lost == 0, f"t={board.time_s:.3f} s: {lost} TX bytes dropped"
        cycle += 1
        report.cycles = cycle
    current, peak = py_heap_B()
    report.samples.append((round(board.time_s - t0, 3), rss_kB(), current, peak))
    tracemalloc.stop()
    report.simulated_s = round(board.time_s - t0, 3)
    report.wall_s = round(time.perf_counter() - wall0, 2)
    if probes is not None:
        report.stack = probes(board)
    return report


def avr_probes(board) -> dict:
    """The deepest stack of the loop's two paths (hilbridge.ino) and the RAM never reached."""
    return {"link_stack_max_B": board.probe_stats(0).stack_max,
            "tick_stack_max_B": board.probe_stats(1).stack_max,
            "stack_unused_B": board.stack_unused,
            "rx_overruns": board.rx_overruns}


def run(tier: str, seconds: float, seed: int = 1, sample_s: float = 60.0,
        avr_build: str = "mega") -> SoakReport:
    """The soak on a fresh board: native (3 axes), or avr_build of sim_device.avr.board.BOARDS
    (mega: 3 axes, uno: 2 axes on 2 KB of RAM)."""
    if tier == "avr":
        from sim_device.avr import AvrBoard
        from sim_device.avr.board import BOARDS

        board = AvrBoard(axes=BOARDS[avr_build].axes, elf=BOARDS[avr_build].elf)
        board.probe(0, "hb_link_rx")
        board.probe(1, "hb_control_tick")
        probes = avr_probes
    else:
        from sim_device.board import Board

        board = Board(axes=3)
        probes = None
    with board:
        return soak(board, seconds, seed, sample_s, tier, probes)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tier", choices=["native", "avr"], default="native")
    ap.add_argument("--seconds", type=float, default=3600.0, help="simulated seconds")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--sample", type=float, default=60.0, help="memory sample period, sim s")
    ap.add_argument("--avr-build", choices=["mega", "uno"], default="mega")
    args = ap.parse_args(argv)
    report = run(args.tier, args.seconds, args.seed, args.sample, args.avr_build)
    name = args.tier if args.tier == "native" else f"avr-{args.avr_build}"
    out = ROOT / "build" / "fuzz" / f"soak-{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({**asdict(report), "packets": report.packets,
                               "rss_growth_kB": report.rss_growth_kB(),
                               "py_growth_B": report.py_growth_B()}, indent=1))
    print(f"soak {name}: {report.simulated_s:.0f} simulated s in {report.wall_s:.0f} s, "
          f"{report.packets} packets ({report.invalid_requests} invalid, {report.noise_bursts} "
          f"noise bursts of {report.noise_bytes} bytes), every request answered; RSS "
          f"{report.samples[0][1]} -> {report.samples[-1][1]} kB, Python heap "
          f"{report.samples[0][2]} -> {report.samples[-1][2]} B {report.stack or ''} ({out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
