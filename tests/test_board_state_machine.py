"""The limits hold under any command sequence: a hypothesis state machine drives the lockstep board.

Commands (sim_device.board.Board over its wire, as a host sends them): WRITEs of every writable
control-table item with valid and out-of-range values, goals, mode and torque changes, REBOOT,
FACTORY_RESET, broadcast PING and SYNC_READ, garbage bytes, and time stepped between them.
Invariants, checked on every command and every millisecond of virtual time:
  - every packet addressed to the board gets its answer: one status per addressed axis (broadcast:
    only PING and SYNC_READ, each listed axis once), none where Status Return Level says none;
    a WRITE's error is the protocol's for that write (control_table.h's rules, modelled here from
    the device's state), a refused write changes nothing, an accepted one is stored;
  - |PWM| never exceeds PWM Limit (36), and is 0 with torque off;
  - in position mode with the factory position gains, the shaft never leaves Min..Max Position
    Limit by more than OVERSHOOT_COUNTS (below), once it entered the mode inside them.
The examples run are counted for the figures (benchmarks/bench_fuzz.py, docs/robustness.md).
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from host.dynamixel.protocol import (
    BROADCAST_ID,
    FACTORY_RESET,
    PING,
    READ,
    REBOOT,
    SYNC_READ,
    WRITE,
    StatusParser,
    build_packet,
)
from host.tools.gen_control_table import parse_def
from motor_models.presets import get_drive
from sim_device.board import Board
from sim_device.enums import AXIS_MODE_POSITION, AXIS_MODES

ROOT = Path(__file__).resolve().parent.parent
_, ITEM_LIST = parse_def((ROOT / "firmware/core/control_table.def").read_text())
ITEMS = {it["const"]: it for it in ITEM_LIST}
WRITABLE = [it for it in ITEM_LIST if it["access"] == "RW"]
GOAL_ITEMS = {"GOAL_PWM", "GOAL_CURRENT", "GOAL_VELOCITY", "GOAL_POSITION"}
MAGNITUDE_LIMIT = {"GOAL_PWM": "PWM_LIMIT", "GOAL_CURRENT": "CURRENT_LIMIT",
                   "GOAL_VELOCITY": "VELOCITY_LIMIT"}
# what the firmware itself may change after an accepted write (the axis' state, not the host's)
LIVE_ITEMS = GOAL_ITEMS | {"TORQUE_ENABLE", "BUS_WATCHDOG", "BAUD_RATE"}
POSITION_GAINS = ("POSITION_P_GAIN", "POSITION_I_GAIN", "POSITION_D_GAIN")
ERR_NONE, ERR_DATA_RANGE, ERR_DATA_LIMIT, ERR_ACCESS = 0, 4, 6, 7
WATCHDOG_TRIPPED = -1
AXES = 3
TICK_S = 1e-3

# Overshoot bound: the travel of a shaft at the motor's no-load speed w0 = V / Ke during one tick
# (the loop sees the crossing a tick late), plus its braking distance w0^2 / (2 alpha) with the
# full reverse voltage, whose torque is at least the stall torque Kt V / R (back-EMF adds to it
# while the shaft still turns forward): alpha = Kt V / (R J).  With the factory gains the loop
# reverses at the crossing (the D term alone is ~half the PWM range at w0), so this is a ceiling:
# the worst seen from full-speed steps and profiles was 180 counts (docs/robustness.md).
_DRIVE = get_drive("seed004")
_M = _DRIVE.motor
_W0_RAD_S = _M.V_supply_V / _M.Ke_V_s_per_rad
_ALPHA_RAD_S2 = _M.Kt_Nm_per_A * _M.V_supply_V / (_M.R_ohm * _M.J_kg_m2)
_COUNTS_PER_RAD = 4 * _DRIVE.encoder.lines_per_rev / (2 * math.pi)
OVERSHOOT_COUNTS = math.ceil(
    (_W0_RAD_S * TICK_S + _W0_RAD_S**2 / (2 * _ALPHA_RAD_S2)) * _COUNTS_PER_RAD)

EXAMPLES = {"run": 0, "steps": 0}  # counted for benchmarks/bench_fuzz.py


def _fits(it: dict, v: int) -> bool:
    bits = 8 * it["size"]
    return (-(1 << bits - 1) <= v < 1 << bits - 1) if it["signed"] else 0 <= v < 1 << bits


def _value_strategy(it: dict):
    """Valid values (the range's ends, inside it, small ones) and invalid ones the width holds."""
    lo, hi = it["min"], it["max"]
    choices = [st.sampled_from(sorted({lo, hi, it["default"]})), st.integers(lo, hi)]
    if it["size"] == 4:
        choices.append(st.integers(max(lo, -30_000), min(hi, 30_000)))  # limits a move reaches
    if it["const"] == "ID":
        choices.append(st.integers(0, AXES + 1))  # the board's own IDs: moving them around
    outside = [v for v in (lo - 1, hi + 1, hi + 1000, lo - 1000, -(1 << 31), (1 << 32) - 1)
               if _fits(it, v) and not lo <= v <= hi]
    if outside:
        choices.append(st.sampled_from(outside))
    return st.one_of(*choices)


ITEM_VALUES = st.sampled_from(WRITABLE).flatmap(
    lambda it: st.tuples(st.just(it), _value_strategy(it)))


class BoardMachine(RuleBasedStateMachine):
    @initialize()
    def power_on(self):
        self.board = Board(axes=AXES)
        self.parser = StatusParser()
        self.guard: list[bool | None] = [None] * AXES
        EXAMPLES["run"] += 1

    def teardown(self):
        if hasattr(self, "board"):
            self.board.close()

    # -- the device's state, from the test bench (not the wire) --
    def item(self, k: int, name: str) -> int:
        it = ITEMS[name]
        return self.board.table_read(k, it["address"], it["size"], signed=it["signed"])

    def ids(self) -> list[int]:
        return [self.item(k, "ID") for k in range(AXES)]

    # -- the wire --
    def exchange(self, packet: bytes, expect: int) -> list:
        """Send packet; the statuses it got, which must be `expect` many (a millisecond of waiting
        at most: the unpaced board answers at once, Return Delay Time is < 0.51 ms)."""
        EXAMPLES["steps"] += 1
        self.board.write(packet)
        self.parser.feed(self.board.read())
        out = list(self.parser.packets())
        if len(out) < expect:
            self.step_checked(1)
            self.parser.feed(self.board.read())
            out += list(self.parser.packets())
        assert len(out) == expect, f"{packet.hex(' ')}: {len(out)} statuses, {expect} expected"
        return out

    def expected_write_error(self, k: int, it: dict, v: int) -> int:
        """control_table.h's rules for a write of one item, first match wins."""
        if it["area"] == "EEPROM" and self.item(k, "TORQUE_ENABLE"):
            return ERR_ACCESS
        if not it["min"] <= v <= it["max"]:
            return ERR_DATA_RANGE
        name = it["const"]
        tripped = self.item(k, "BUS_WATCHDOG") == WATCHDOG_TRIPPED
        if name in GOAL_ITEMS and tripped:
            return ERR_DATA_RANGE
        if name == "OPERATING_MODE" and v not in AXIS_MODES.values():
            return ERR_DATA_RANGE
        if name == "BUS_WATCHDOG" and (v < 0 or (tripped and v != 0)):
            return ERR_DATA_RANGE
        if name == "ID" and v in [self.item(j, "ID") for j in range(AXES) if j != k]:
            return ERR_DATA_RANGE
        position_mode = self.item(k, "OPERATING_MODE") == AXIS_MODE_POSITION
        if name == "GOAL_POSITION" and position_mode and not (
                self.item(k, "MIN_POSITION_LIMIT") <= v <= self.item(k, "MAX_POSITION_LIMIT")):
            return ERR_DATA_LIMIT
        if name in MAGNITUDE_LIMIT and abs(v) > self.item(k, MAGNITUDE_LIMIT[name]):
            return ERR_DATA_LIMIT
        return ERR_NONE

    def write_item(self, k: int, it: dict, v: int) -> int:
        """WRITE v into axis k's item over the wire; the error, checked against the model."""
        dxl_id, srl = self.item(k, "ID"), self.item(k, "STATUS_RETURN_LEVEL")
        expect = self.expected_write_error(k, it, v)
        before = self.item(k, it["const"])
        data = v.to_bytes(it["size"], "little", signed=v < 0)
        statuses = self.exchange(
            build_packet(dxl_id, WRITE, struct.pack("<H", it["address"]) + data), int(srl == 2))
        for s in statuses:
            assert (s.id, s.code) == (dxl_id, expect), (it["const"], v, s)
        if expect != ERR_NONE:
            assert self.item(k, it["const"]) == before, f"refused {it['const']} = {v} changed it"
        elif it["const"] not in LIVE_ITEMS:
            # an ID write moves the axis; the value is stored either way
            assert self.item(k, it["const"]) == v, (it["const"], v)
        return expect

    # -- time --
    def step_checked(self, ms: int) -> None:
        for _ in range(ms):
            self.board.step(TICK_S)
            for k in range(AXES):
                self.check_axis(k)

    def check_axis(self, k: int) -> None:
        s = self.board.axis_state(k)
        lim = self.item(k, "PWM_LIMIT")
        torque = self.item(k, "TORQUE_ENABLE")
        assert abs(s.duty) <= lim, f"axis {k}: PWM {s.duty} beyond PWM Limit {lim}"
        assert torque or s.duty == 0, f"axis {k}: PWM {s.duty} with torque off"
        lo, hi = self.item(k, "MIN_POSITION_LIMIT"), self.item(k, "MAX_POSITION_LIMIT")
        guarded = (torque and self.item(k, "OPERATING_MODE") == AXIS_MODE_POSITION and lo <= hi
                   and all(self.item(k, g) == ITEMS[g]["default"] for g in POSITION_GAINS))
        if not guarded:
            self.guard[k] = None
            return
        if self.guard[k] is None:  # the period starts: held to the limits if it starts inside
            self.guard[k] = lo <= s.count <= hi
        if self.guard[k]:
            assert lo - OVERSHOOT_COUNTS <= s.count <= hi + OVERSHOOT_COUNTS, (
                f"axis {k} at {s.count}, limits {lo}..{hi} (+-{OVERSHOOT_COUNTS})")

    # -- rules --
    @rule(k=st.integers(0, AXES - 1), item_value=ITEM_VALUES)
    def write(self, k, item_value):
        it, v = item_value
        self.write_item(k, it, v)

    @rule(k=st.integers(0, AXES - 1), mode=st.sampled_from(sorted(AXIS_MODES.values())),
          fraction=st.floats(-1.2, 1.2))
    def move(self, k, mode, fraction):
        """Torque off, a mode, torque on, and a goal: a fraction of the limit that goal has
        (beyond +-1: refused with Data Limit in position mode, clamped nowhere else)."""
        self.write_item(k, ITEMS["TORQUE_ENABLE"], 0)
        self.write_item(k, ITEMS["OPERATING_MODE"], mode)
        self.write_item(k, ITEMS["TORQUE_ENABLE"], 1)
        mode = self.item(k, "OPERATING_MODE")
        if mode in (AXIS_MODE_POSITION, AXIS_MODES["extended_position"]):
            lo, hi = self.item(k, "MIN_POSITION_LIMIT"), self.item(k, "MAX_POSITION_LIMIT")
            span = min(max(abs(lo), abs(hi)), 40_000)
            goal, it = round(fraction * span), ITEMS["GOAL_POSITION"]
        elif mode == AXIS_MODES["velocity"]:
            goal, it = round(fraction * self.item(k, "VELOCITY_LIMIT")), ITEMS["GOAL_VELOCITY"]
        else:
            goal, it = round(fraction * self.item(k, "PWM_LIMIT")), ITEMS["GOAL_PWM"]
        if _fits(it, goal):
            self.write_item(k, it, goal)

    @rule(k=st.integers(0, AXES - 1), new_id=st.integers(0, AXES + 2))
    def renumber(self, k, new_id):
        """A user renumbering the axes (torque off: ID is an EEPROM item)."""
        self.write_item(k, ITEMS["TORQUE_ENABLE"], 0)
        self.write_item(k, ITEMS["ID"], new_id)

    @rule(ms=st.integers(1, 300))
    def wait(self, ms):
        self.step_checked(ms)

    @rule(k=st.integers(0, AXES - 1), broadcast=st.booleans())
    def reboot(self, k, broadcast):
        if broadcast:
            self.exchange(build_packet(BROADCAST_ID, REBOOT), 0)
            return
        srl = self.item(k, "STATUS_RETURN_LEVEL")
        for s in self.exchange(build_packet(self.item(k, "ID"), REBOOT), int(srl == 2)):
            assert s.code == ERR_NONE
        assert self.item(k, "TORQUE_ENABLE") == 0

    @rule(k=st.integers(0, AXES - 1), option=st.sampled_from([0x01, 0x02, 0xFF, 0x00]))
    def factory_reset(self, k, option):
        srl = self.item(k, "STATUS_RETURN_LEVEL")
        dxl_id = self.item(k, "ID")
        factory_id_taken = 1 + k in [i for j, i in enumerate(self.ids()) if j != k]
        refused = option not in (0x01, 0x02, 0xFF) or (option == 0xFF and factory_id_taken)
        expect = ERR_DATA_RANGE if refused else ERR_NONE
        for s in self.exchange(build_packet(dxl_id, FACTORY_RESET, bytes([option])),
                               int(srl == 2)):
            assert (s.id, s.code) == (dxl_id, expect)

    @rule()
    def ping_all(self):
        ids = self.ids()
        statuses = self.exchange(build_packet(BROADCAST_ID, PING), AXES)
        assert [s.id for s in statuses] == sorted(ids)

    @rule(listed=st.lists(st.integers(0, AXES + 1), min_size=1, max_size=8))
    def sync_read(self, listed):
        """SYNC_READ of Present Position; indices beyond the axes are IDs nobody has."""
        ids = self.ids()
        wire_ids = [ids[i] if i < AXES else 200 + i for i in listed]
        answering = []
        for i in wire_ids:
            if i in ids and i not in answering and self.item(ids.index(i), "STATUS_RETURN_LEVEL"):
                answering.append(i)
        packet = build_packet(BROADCAST_ID, SYNC_READ, struct.pack("<HH", 132, 4) + bytes(wire_ids))
        statuses = self.exchange(packet, len(answering))
        assert [s.id for s in statuses] == answering
        assert all(s.code == ERR_NONE and len(s.params) == 4 for s in statuses)

    @rule(k=st.integers(0, AXES - 1))
    def read_position(self, k):
        srl = self.item(k, "STATUS_RETURN_LEVEL")
        statuses = self.exchange(
            build_packet(self.item(k, "ID"), READ, struct.pack("<HH", 132, 4)), int(srl >= 1))
        for s in statuses:
            assert s.code == ERR_NONE and len(s.params) == 4

    @rule(garbage=st.binary(min_size=1, max_size=40))
    def garbage(self, garbage):
        """Noise on the line, then a pause (the slave drops a partial packet after 10 ms): any
        status it causes is a whole one, and the board still answers a PING afterwards."""
        self.board.write(garbage)
        self.step_checked(12)
        self.parser.feed(self.board.read())
        list(self.parser.packets())
        self.parser.clear()
        self.exchange(build_packet(self.item(0, "ID"), PING), 1)

    @invariant()
    def every_axis_reachable(self):
        """No two axes share an ID: a packet to it would reach only one of them."""
        if hasattr(self, "board"):
            ids = self.ids()
            assert len(set(ids)) == AXES, f"IDs {ids}"

    @invariant()
    def tx_never_overflows(self):
        if hasattr(self, "board"):
            assert self.board.tx_dropped == 0


BoardMachine.TestCase.settings = settings(max_examples=40, stateful_step_count=30, deadline=None)
test_board_state_machine = BoardMachine.TestCase


def test_factory_reset_never_gives_two_axes_one_id():
    """Found by the machine above (shrunk): axis 0 renumbered to ID 0, axis 1 to ID 1, then a
    Reset All of axis 0 gave it its factory ID 1 again -- two axes on ID 1, axis 1 unreachable,
    a broadcast PING answered twice from ID 1.  The reset is refused (Data Range Error), as a
    WRITE of that ID is, and changes nothing; one that keeps the ID goes through."""
    with Board(axes=3) as board:
        def status(dxl_id, inst, params=b""):
            board.write(build_packet(dxl_id, inst, params))
            parser = StatusParser()
            parser.feed(board.read())
            (only,) = parser.packets()
            return only
        assert status(1, WRITE, struct.pack("<HB", 7, 0)).code == ERR_NONE
        assert status(2, WRITE, struct.pack("<HB", 7, 1)).code == ERR_NONE
        assert status(0, FACTORY_RESET, b"\xff").code == ERR_DATA_RANGE
        assert [board.table_read(k, 7, 1) for k in range(3)] == [0, 1, 3]
        assert status(0, FACTORY_RESET, b"\x01").code == ERR_NONE
        assert [board.table_read(k, 7, 1) for k in range(3)] == [0, 1, 3]


def test_lowering_the_acceleration_while_moving_brakes_inside_the_limits():
    """Found by the soak (fuzz/soak.py, seed 1): Profile Acceleration lowered from 500000 to
    10000 counts/s^2 while the axis ran at 15000 counts/s towards Min Position Limit (-5000), then
    a goal inside the limits: the plan braked at the new acceleration (11250 counts) and the shaft
    went to -11497.  The plan now brakes harder where it must, and the shaft stays within the
    limit but for the loop's own overshoot."""
    with Board(axes=1) as board:
        def write(address, fmt, value):
            packet = build_packet(1, WRITE, struct.pack("<H" + fmt, address, value))
            assert board.transact(packet)[8] == ERR_NONE
        for address, fmt, value in ((52, "i", -5000), (48, "i", 5000), (112, "I", 60_000),
                                    (108, "I", 500_000), (64, "B", 1), (116, "i", -4000)):
            write(address, fmt, value)
        board.step(0.03)
        write(108, "I", 10_000)
        write(116, "i", -4000)
        lowest = 0
        for _ in range(3000):
            board.step(TICK_S)
            lowest = min(lowest, board.axis_state(0).count)
        assert lowest >= -5000 - OVERSHOOT_COUNTS
        assert abs(board.axis_state(0).count + 4000) <= 2
