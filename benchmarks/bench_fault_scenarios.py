"""Fault scenarios survived, and the firmware's reaction time to each (issue 13, docs/faults.md).

Every kind of `--fault` (sim_device/faults.py) in turn on a lockstep board of three seed 004 axes,
moving (position mode, a new random goal for each axis every GOAL_EVERY_S inside +-LIMIT_COUNTS),
the host's random valid traffic every CYCLE_S (a SYNC_READ of Present Position and of Hardware
Error Status from every axis, then a PING, a READ of some item or a WRITE of LED to a random axis),
the fault from FAULT_AT_S (plus 0..16 ms from the seed) for its scenario's duration, then a
REBOOT of every axis and a move.
A scenario is survived when:

- every packet addressed to the board got its statuses, unless the fault log shows a byte of that
  cycle lost or flipped on the wire, or the board was held in reset (a brown-out);
- the axes the fault calls for stopped with its Hardware Error Status bit (docs/faults.md's table),
  their PWM stayed off until the REBOOT, and an axis with 0x40 (control lost) is stopped whatever
  the fault; a fault that calls for no bit raised none;
- Present Position, and the shaft itself, stayed within the position limits plus OVERSHOOT_COUNTS
  (the drive's bound, docs/robustness.md);
- after the REBOOT no bit is left, and every axis reaches a goal.

The reaction time is board time, from the fault's start in the log (overheating: from the winding
crossing Temperature Limit) to the bridge off (the affected axes' PWM at 0 and staying there; a
fault whose safe state is none: to the bit set), sampled every physics step.

    python benchmarks/bench_fault_scenarios.py [--seeds N] [--tier native|avr] [SCENARIO ...]
    python benchmarks/run.py fault_scenarios      # every scenario, SEEDS seeds, native
"""

from __future__ import annotations

import argparse
import random
import statistics
import struct
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

from host import control_table as ct
from host.dynamixel import protocol as dxl
from host.enums import AXIS_HW_ERR_CONTROL_LOST as CONTROL_LOST
from host.enums import AXIS_HW_ERR_ELECTRICAL_SHOCK as BRIDGE
from host.enums import AXIS_HW_ERR_ENCODER as ENCODER
from host.enums import AXIS_HW_ERR_INPUT_VOLTAGE as VOLTAGE
from host.enums import AXIS_HW_ERR_OVERHEATING as OVERHEATING
from host.enums import AXIS_HW_ERR_OVERLOAD as OVERLOAD
from host.enums import AXIS_MODE_POSITION as POSITION_MODE

AXES = 3
IDS = tuple(range(1, AXES + 1))
LIMIT_COUNTS = 5000
GOAL_COUNTS = 4000
OVERSHOOT_COUNTS = 1209  # docs/robustness.md: one tick at the no-load speed, then the braking
CYCLE_S = 0.005
# the Mega answers the cycle's three requests in about 5 ms idle (a SYNC_READ ~1.5 ms, then 0.25
# ms a status; measured), up to ~20 ms with three axes moving: its host polls at 25 Hz
AVR_CYCLE_S = 0.04
GOAL_EVERY_S = 0.25
FAULT_AT_S = 0.3
AFTER_S = 0.1  # from the fault's end to the REBOOT
RECOVER_S = 1.0
REACHED_COUNTS = 20
SEEDS = 20
RESYNC_S = 0.012  # past the slave's 10 ms receive timeout (docs/robustness.md)
ACTING = ("noise", "missed")  # faults whose log says when they first acted

MIN_POSITION, MAX_POSITION = ct.MIN_POSITION_LIMIT.address, ct.MAX_POSITION_LIMIT.address
MIN_VOLTAGE, TEMPERATURE_LIMIT = ct.MIN_VOLTAGE_LIMIT.address, ct.TEMPERATURE_LIMIT.address
OPERATING_MODE, TORQUE_ENABLE = ct.OPERATING_MODE.address, ct.TORQUE_ENABLE.address
LED, HARDWARE_ERROR = ct.LED.address, ct.HARDWARE_ERROR_STATUS.address
GOAL_POSITION, PRESENT_POSITION = ct.GOAL_POSITION.address, ct.PRESENT_POSITION.address
# items a random READ asks for: (address, size)
READ_ITEMS = tuple((it.address, it.size) for it in (
    ct.MODEL_NUMBER, ct.ID, ct.OPERATING_MODE, ct.TORQUE_ENABLE, ct.HARDWARE_ERROR_STATUS,
    ct.POSITION_P_GAIN, ct.PROFILE_VELOCITY, ct.PRESENT_PWM, ct.PRESENT_VELOCITY,
    ct.PRESENT_POSITION, ct.PRESENT_INPUT_VOLTAGE, ct.PRESENT_TEMPERATURE))


@dataclass(frozen=True)
class Scenario:
    """A fault (its specs, the time from FAULT_AT_S) and what the firmware must do about it: bit
    set on axes (0-based; all: every axis), stop: their PWM off until REBOOT. setup: WRITEs
    (address, size, value, factory value) to every axis before the fault (the factory value
    written back before the REBOOT)."""

    name: str
    faults: tuple[str, ...]
    duration_s: float
    bit: int = 0
    axes: tuple[int, ...] = (0,)
    stop: bool = False
    setup: tuple[tuple[int, int, int], ...] = ()
    from_limit: bool = False  # the reaction from the winding crossing Temperature Limit
    deaf: bool = False  # the board held in reset while the fault lasts: nothing is answered
    # the fault opens the winding: the shaft coasts (no drive can brake it), its limits are not
    # held; the avr tier's pins show the bridge off at once, so its reaction is the bit's
    coasts: bool = False
    or_bit: int = 0  # another answer the docs allow (a tier's guard that acts first)


ALL = tuple(range(AXES))
SCENARIOS = (
    Scenario("loss", ("loss=0.02",), 1.0),
    Scenario("flip", ("flip=0.02",), 1.0),
    Scenario("delay", ("delay=0.002",), 1.0),
    Scenario("jitter", ("jitter=0.002",), 1.0),
    Scenario("noise-burst", ("noise:1=3000",), 0.5, CONTROL_LOST | ENCODER, stop=True),
    Scenario("noise-glitch", ("noise:1=10",), 0.5, ENCODER),
    Scenario("dead", ("dead:1=A",), 1.5, OVERLOAD, or_bit=CONTROL_LOST | ENCODER, stop=True),
    Scenario("missed", ("missed:1=20000",), 1.0, CONTROL_LOST | ENCODER, stop=True),
    Scenario("unplug", ("unplug",), 0.3),
    Scenario("current-stuck", ("current-stuck:1",), 1.0),
    Scenario("current-noise", ("current-noise:1=0.5",), 1.0),
    Scenario("stall", ("stall:1",), 1.5, OVERLOAD, stop=True),
    Scenario("bridge", ("bridge:1",), 0.3, BRIDGE, stop=True, coasts=True),
    Scenario("supply-sag", ("supply=12",), 0.3, VOLTAGE, ALL,
             setup=((MIN_VOLTAGE, 2, 200, 60),)),
    Scenario("brownout", ("brownout",), 0.05, VOLTAGE, ALL, stop=True, deaf=True),
    Scenario("overheating", ("stall:1",), 0.8, OVERHEATING, stop=True,
             setup=((TEMPERATURE_LIMIT, 1, 26, 80),), from_limit=True),
    Scenario("ambient", ("ambient=60",), 1.0),
)
BY_NAME = {s.name: s for s in SCENARIOS}


@dataclass
class Result:
    scenario: str
    seed: int
    reaction_s: float | None
    failures: list[str] = field(default_factory=list)

    @property
    def survived(self) -> bool:
        return not self.failures


def _write(dxl_id: int, address: int, size: int, value: int) -> bytes:
    return dxl.build_packet(dxl_id, dxl.WRITE, struct.pack("<H", address)
                            + value.to_bytes(size, "little", signed=value < 0))


def _sync_read(address: int, size: int) -> bytes:
    return dxl.build_packet(dxl.BROADCAST_ID, dxl.SYNC_READ,
                            struct.pack("<HH", address, size) + bytes(IDS))


def _sync_write_goals(goals: list[int]) -> bytes:
    params = struct.pack("<HH", GOAL_POSITION, 4)
    for dxl_id, goal in zip(IDS, goals, strict=True):
        params += bytes([dxl_id]) + struct.pack("<i", goal)
    return dxl.build_packet(dxl.BROADCAST_ID, dxl.SYNC_WRITE, params)


def _random_request(rng: random.Random) -> tuple[bytes, int]:
    """A valid unicast request and the ID that must answer it."""
    dxl_id = rng.choice(IDS)
    kind = rng.randrange(3)
    if kind == 0:
        return dxl.build_packet(dxl_id, dxl.PING), dxl_id
    if kind == 1:
        address, size = rng.choice(READ_ITEMS)
        return dxl.build_packet(dxl_id, dxl.READ, struct.pack("<HH", address, size)), dxl_id
    return _write(dxl_id, LED, 1, rng.randrange(2)), dxl_id


class _Run:
    """One scenario on one board: the host's side (traffic, checks) and the watch on the axes."""

    def __init__(self, board, scenario: Scenario, seed: int, cycle_s: float = CYCLE_S) -> None:
        self.cycle_s = cycle_s
        self.board, self.sc, self.rng = board, scenario, random.Random(seed)
        self.parser = dxl.StatusParser()
        self.failures: list[str] = []
        self.next_cycle_s = self.next_goal_s = 0.0
        # the start within a supervision period (FW_SUPERVISE_MS) drawn from the seed: the
        # reactions of the 16 ms checks spread over their phase
        self.start_s = FAULT_AT_S + self.rng.uniform(0.0, 0.016)
        self.end_s = self.start_s + scenario.duration_s
        self.zero = [0] * AXES  # shaft count at the firmware's count 0 (taken again on a restart)
        self.restarts = board.resets
        self.off_since_s: float | None = None  # the affected axes' PWM at 0 since (in the fault)
        self.bit_at_s: float | None = None
        self.limit_at_s: float | None = None
        self.bits_seen = [0] * AXES
        self.pending: list[tuple[float, list[int], bool]] = []  # (sent, IDs to answer, deaf)
        self.held_goal = [0] * AXES
        self.resync = False
        self.shaft_peak = [0] * AXES  # the farthest each shaft went from the firmware's 0
        self.lost_at: list[float | None] = [None] * AXES  # 0x40 first seen

    # -- the host --
    def transact(self, packet: bytes) -> dxl.Status | None:
        """One request and its status (None: unanswered within 50 ms)."""
        try:
            raw = self.board.transact(packet, timeout_s=0.05)
        except TimeoutError:
            return None
        parser = dxl.StatusParser()
        parser.feed(raw)
        return parser.next()

    def setup(self) -> None:
        for dxl_id in IDS:
            for address, size, value in ((MIN_POSITION, 4, -LIMIT_COUNTS),
                                         (MAX_POSITION, 4, LIMIT_COUNTS),
                                         (OPERATING_MODE, 1, POSITION_MODE),
                                         *(w[:3] for w in self.sc.setup), (TORQUE_ENABLE, 1, 1)):
                st = self.transact(_write(dxl_id, address, size, value))
                if st is None or st.code != 0:
                    raise RuntimeError(f"setup WRITE {address} of ID {dxl_id}: {st}")
        self.retake_zero()

    def retake_zero(self) -> None:
        for k in range(AXES):
            s = self.board.axis_state(k)
            self.zero[k] = s.count - self._present(k, s)

    def _present(self, k: int, s) -> int:
        present = getattr(s, "present_position", None)
        if present is None:  # the avr tier: the firmware's count from its table over the wire
            present = self.read_position(k + 1)
        return s.count if present is None else present

    def read_position(self, dxl_id: int) -> int | None:
        """Present Position over the wire (a late status of something else skipped)."""
        for _ in range(3):
            st = self.transact(dxl.build_packet(dxl_id, dxl.READ,
                                                struct.pack("<HH", PRESENT_POSITION, 4)))
            if st is not None and st.id == dxl_id and len(st.params) == 4:
                return struct.unpack("<i", st.params)[0]
        return None

    def cycle(self, t: float) -> float:
        """The host's requests of this cycle (the statuses are checked at the next); the time
        to the next cycle."""
        if not getattr(self.board, "link_up", True):  # unplugged: the port is gone, nothing
            self.board.read()  # goes out or comes in, what was under way is lost with it
            self.pending, self.resync = [], True
            return self.cycle_s
        if self.resync:  # what came since is the damaged cycle's (answered after the slave's
            self.board.read()  # receive timeout): dropped, as the host's input buffer
            self.events += self.board.fault_events()
            self.parser, self.resync = dxl.StatusParser(), False
        elif self.check_answers(t):  # as a host does after an answer missed: wait for the
            self.resync = True  # slave's receive timeout
            return RESYNC_S
        if t >= self.next_goal_s:
            goals = [self.rng.randint(-GOAL_COUNTS, GOAL_COUNTS) for _ in IDS]
            for k in self.sc.axes if self.start_s <= t < self.end_s else ():
                goals[k] = self.held_goal[k]
            self.board.write(_sync_write_goals(goals))
            self.next_goal_s += GOAL_EVERY_S
        request, dxl_id = _random_request(self.rng)
        self.board.write(_sync_read(PRESENT_POSITION, 4) + _sync_read(HARDWARE_ERROR, 1)
                         + request)
        deaf = self.sc.deaf and self.start_s - self.cycle_s <= t < self.end_s + 0.01
        self.pending.append((t, [*IDS, *IDS, dxl_id], deaf))
        return self.cycle_s

    def hold_goals(self) -> None:
        """At the fault's start: each faulty axis a goal at the far end from where it is, held
        while the fault lasts (a stall or overload guard times a drive that keeps pushing)."""
        for k in self.sc.axes:
            here = self.board.axis_state(k).count - self.zero[k]
            self.held_goal[k] = -GOAL_COUNTS if here > 0 else GOAL_COUNTS
        self.next_goal_s = self.board.time_s

    def check_answers(self, t: float) -> bool:
        """The statuses of the cycles pending checked; whether a byte of theirs was lost or
        flipped (or the board deaf)."""
        self.parser.feed(self.board.read())
        self.events += self.board.fault_events()  # (the bytes read just now among them)
        got = list(self.parser.packets())
        any_touched = False
        for sent, ids, deaf in self.pending:
            answers, got = got[:len(ids)], got[len(ids):]
            touched = deaf or self._wire_touched(sent)
            any_touched |= touched
            if [a.id for a in answers] != ids and not touched:
                self.fail(f"t={sent:.3f} s: statuses from {[a.id for a in answers]}, "
                          f"expected {ids}")
            if touched:
                continue  # (statuses may be missing: the values cannot be told apart)
            for k, a in enumerate(answers[:2 * AXES]):
                if len(a.params) != (4 if k < AXES else 1):
                    self.fail(f"t={sent:.3f} s: ID {a.id} answered {a}")
                    continue
                if k < AXES:
                    self._check_position(a.id, struct.unpack("<i", a.params)[0], sent)
                else:
                    self.bits_seen[a.id - 1] |= a.params[0]
        self.pending = []
        if got and not any_touched:
            self.fail(f"t={t:.3f} s: {len(got)} statuses nobody asked for")
        return any_touched

    def _wire_touched(self, t0: float) -> bool:
        """A byte lost or flipped since t0, up to the read just made (the avr tier logs it at
        the CPU's cycle, a little past the step the host reads at)."""
        return any(e.kind in ("loss", "flip") and e.what == 2 and t0 <= e.t_s
                   for e in self.events)

    def _check_position(self, dxl_id: int, position: int, t: float) -> None:
        coasting = self.sc.coasts and dxl_id - 1 in self.sc.axes and t >= self.start_s
        if abs(position) > LIMIT_COUNTS + OVERSHOOT_COUNTS and not coasting:
            self.fail(f"t={t:.3f} s: ID {dxl_id} reports Present Position {position}")

    def fail(self, why: str) -> None:
        if len(self.failures) < 5:
            self.failures.append(why)

    # -- the board --
    def watch(self, t: float) -> None:
        """Every physics step in the fault: the affected axes' PWM and bits, the shafts."""
        states = [self.board.axis_state(k) for k in range(AXES)]
        if self.board.resets != self.restarts:  # restarted: its counts start from 0 again
            self.restarts = self.board.resets
            self.retake_zero()
        for k, s in enumerate(states):
            if not (self.sc.coasts and k in self.sc.axes and t >= self.start_s):
                self.shaft_peak[k] = max(self.shaft_peak[k], abs(s.count - self.zero[k]))
            bits = getattr(s, "hardware_error_status", None)
            if bits is not None:
                self.bits_seen[k] |= bits
            if self.bits_seen[k] & CONTROL_LOST:
                if self.lost_at[k] is None:
                    self.lost_at[k] = t
                elif s.duty != 0 and t - self.lost_at[k] > self.board.tick_s:
                    self.fail(f"t={t:.3f} s: axis {k + 1} PWM {s.duty} with 0x40 set")
        if self.sc.from_limit and self.limit_at_s is None:
            limit = {a: v for a, _, v, _ in self.sc.setup}[TEMPERATURE_LIMIT]
            if any(round(states[k].winding_C) > limit for k in self.sc.axes):
                self.limit_at_s = t
        if t < self.start_s:
            return
        if self.sc.stop:
            off = all(states[k].duty == 0 for k in self.sc.axes)
            if not off:
                self.off_since_s = None
            elif self.off_since_s is None:
                self.off_since_s = t
        if self.sc.bit and self.bit_at_s is None and all(self._has_bit(k) for k in self.sc.axes):
            self.bit_at_s = t

    def _has_bit(self, k: int) -> bool:
        seen = self.bits_seen[k]
        return any(bit and seen & bit == bit for bit in (self.sc.bit, self.sc.or_bit))

    def reaction_s(self) -> float | None:
        pins_only = self.sc.coasts and not hasattr(self.board.axis_state(0),
                                                   "hardware_error_status")
        at = self.off_since_s if self.sc.stop and not pins_only else self.bit_at_s
        if at is None:
            return None
        start = self.limit_at_s if self.sc.from_limit else self.fault_start_s()
        return None if start is None else max(0.0, at - start)

    def fault_start_s(self) -> float | None:
        """When the fault began to act: the first thing it did (a noise pulse, edges missed),
        else its start."""
        for what in (2, 1):
            if times := [e.t_s for e in self.events
                         if e.what == what and (what == 1 or e.kind in ACTING)]:
                return min(times)
        return None

    # -- the run --
    def play(self, until_s: float, watch: bool) -> None:
        board = self.board
        while board.time_s < until_s - 1e-9:
            t = board.time_s
            if t >= self.next_cycle_s - 1e-9:
                self.next_cycle_s += self.cycle(t)
            if watch:
                board.run_steps(1)
                self.watch(board.time_s)
            else:
                board.run_steps(max(1, round(min(self.cycle_s, until_s - t) / board.step_s)))
            self.events += board.fault_events()

    def judge(self) -> None:
        sc = self.sc
        for k in sc.axes:
            if sc.bit and not self._has_bit(k):
                self.fail(f"axis {k + 1}: bits 0x{self.bits_seen[k]:02x}, expected 0x{sc.bit:02x}")
        for k, peak in enumerate(self.shaft_peak):
            if peak > LIMIT_COUNTS + OVERSHOOT_COUNTS:
                self.fail(f"axis {k + 1}'s shaft {peak} counts from 0, the limits +-"
                          f"{LIMIT_COUNTS} (+{OVERSHOOT_COUNTS})")
        if sc.stop and self.off_since_s is None:
            self.fail("the PWM of the faulty axes was not off at the REBOOT")
        for k in range(AXES):
            stray = self.bits_seen[k] & ~(sc.bit | sc.or_bit if k in sc.axes else 0) & ~CONTROL_LOST
            if stray and not sc.bit:
                self.fail(f"axis {k + 1}: bits 0x{self.bits_seen[k]:02x} for a fault that "
                          "calls for none")

    def recover(self) -> None:
        """REBOOT every axis: no bit left, torque on again, a goal reached (the scenario's
        EEPROM items back at their factory values first)."""
        for dxl_id in IDS:
            for address, size, _, factory in self.sc.setup:
                self.board.write(_write(dxl_id, TORQUE_ENABLE, 1, 0)
                                 + _write(dxl_id, address, size, factory))
                self.board.step(0.05)
        for dxl_id in IDS:
            self.board.write(dxl.build_packet(dxl_id, dxl.REBOOT))
            self.board.step(0.01)
        self.board.step(0.05)
        self.board.read()
        self.parser = dxl.StatusParser()
        self.retake_zero()
        goals = [self.rng.randint(-GOAL_COUNTS, GOAL_COUNTS) for _ in IDS]
        for dxl_id, goal in zip(IDS, goals, strict=True):
            st = self.transact(dxl.build_packet(dxl_id, dxl.READ,
                                                struct.pack("<HH", HARDWARE_ERROR, 1)))
            if st is None or st.params != b"\x00":
                self.fail(f"ID {dxl_id} after REBOOT: Hardware Error Status "
                          f"{st.params.hex() if st else 'unanswered'}")
            for address, size, value in ((TORQUE_ENABLE, 1, 1), (GOAL_POSITION, 4, goal)):
                st = self.transact(_write(dxl_id, address, size, value))
                if st is None or st.code != 0:
                    self.fail(f"ID {dxl_id} after REBOOT: WRITE {address} answered {st}")
        self.board.step(RECOVER_S)
        self.board.read()
        for k, goal in enumerate(goals):
            at = self.read_position(k + 1)
            if at is None or abs(at - goal) > REACHED_COUNTS:
                self.fail(f"ID {k + 1} after REBOOT: at {at}, goal {goal}")

    def run(self) -> Result:
        self.events = []
        self.setup()
        self.next_cycle_s = self.next_goal_s = self.board.time_s
        self.start_s += self.board.time_s
        self.end_s += self.board.time_s
        for spec in self.sc.faults:
            self.board.add_fault(f"{spec}@{self.start_s:.6f}+{self.sc.duration_s:g}")
        self.play(self.start_s, watch=False)
        self.hold_goals()
        self.play(self.end_s + AFTER_S, watch=True)
        self.board.step(RESYNC_S)  # the last cycle's answers all out
        self.check_answers(self.board.time_s)
        self.judge()
        self.recover()
        return Result(self.sc.name, -1, self.reaction_s(), self.failures)


def native_board(seed: int):
    from sim_device.board import Board

    return Board(axes=AXES, fault_seed=seed)


def avr_board(seed: int):
    from sim_device.avr import AvrBoard

    return AvrBoard(axes=AXES, fault_seed=seed)


def run_scenario(scenario: Scenario, seed: int, make: Callable = native_board) -> Result:
    cycle_s = AVR_CYCLE_S if make is avr_board else CYCLE_S
    with make(seed) as board:
        result = _Run(board, scenario, seed, cycle_s).run()
    result.seed = seed
    return result


def _p99(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(0.99 * (len(ordered) - 1)))]


def table(results: list[Result]) -> list[str]:
    """One row a scenario: survived (by every seed), reaction median / p99 over the seeds."""
    rows = ["scenario        survived  seeds  reaction median  p99       first failure"]
    for sc in SCENARIOS:
        mine = [r for r in results if r.scenario == sc.name]
        if not mine:
            continue
        reactions = [r.reaction_s * 1e3 for r in mine if r.reaction_s is not None]
        survived = sum(r.survived for r in mine)
        median = f"{statistics.median(reactions):.2f} ms" if reactions else "-"
        p99 = f"{_p99(reactions):.2f} ms" if reactions else "-"
        first = next((r.failures[0] for r in mine if r.failures), "")
        rows.append(f"{sc.name:<15} {'yes' if survived == len(mine) else 'NO':<9} "
                    f"{survived}/{len(mine):<4} {median:<16} {p99:<9} {first}")
    return rows


def run_all(seeds: int, names=None, make: Callable = native_board) -> list[Result]:
    chosen = [BY_NAME[n] for n in names] if names else SCENARIOS
    return [run_scenario(sc, seed, make) for sc in chosen for seed in range(seeds)]


def run():
    results = run_all(SEEDS)
    for line in table(results):
        print(f"# {line}", flush=True)
    out = [("fault_scenarios_survived", sum(r.survived for r in results), f"of {len(results)}")]
    for sc in SCENARIOS:
        reactions = [r.reaction_s * 1e3 for r in results
                     if r.scenario == sc.name and r.reaction_s is not None]
        if reactions:
            out.append((f"fault_{sc.name}_reaction_ms_median", statistics.median(reactions), "ms"))
            out.append((f"fault_{sc.name}_reaction_ms_p99", _p99(reactions), "ms"))
    return out


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=SEEDS)
    p.add_argument("--tier", choices=("native", "avr"), default="native")
    p.add_argument("scenario", nargs="*", metavar="SCENARIO",
                   help=f"of {', '.join(BY_NAME)} (default: all)")
    args = p.parse_args(argv)
    if unknown := [n for n in args.scenario if n not in BY_NAME]:
        p.error(f"unknown scenario {unknown[0]!r} (known: {', '.join(BY_NAME)})")
    make = native_board if args.tier == "native" else avr_board
    results = run_all(args.seeds, args.scenario or None, make)
    print("\n".join(table(results)))
    for r in results:
        for why in r.failures:
            print(f"{r.scenario} seed {r.seed}: {why}")
    return 0 if all(r.survived for r in results) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
