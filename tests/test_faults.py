"""Faults on purpose on the lockstep board (sim_device/faults.py, docs/faults.md): a SPEC names
one, the schedule applies it in board time, the log says when, the same seed gives the same run,
and the firmware answers each as the docs' table says."""

import re
import struct
from pathlib import Path

import pytest
from dxl_wire import packet, read, write

from sim_device.board import Board
from sim_device.faults import KINDS, parse_fault

PING = packet(1, 0x01)
TEMPERATURE_LIMIT, OPERATING_MODE, TORQUE_ENABLE, HARDWARE_ERROR = 31, 11, 64, 70
GOAL_PWM, PRESENT_TEMPERATURE = 100, 146
OVERHEATING = 0x04


def test_the_spec_names_number_the_kinds_as_the_board_does():
    """sim_device/faults.py's KINDS numbers each --fault kind as csrc/faults.h's sim_fault_kind_t
    does (its comments start with the spec name): a kind numbered differently would inject
    another fault than the one asked for."""
    root = Path(__file__).resolve().parent.parent
    header = (root / "sim_device" / "csrc" / "faults.h").read_text()
    enum = header[header.index("typedef enum {"):header.index("} sim_fault_kind_t;")]
    in_c = re.findall(r"^\s+SIM_FAULT_\w+(?: = 0)?,\s*/\* ([a-z-]+):", enum, re.M)
    in_py = [name for name, _ in sorted(KINDS.items(), key=lambda kv: kv[1][0])]
    assert in_c == in_py
    assert [KINDS[name][0] for name in in_py] == list(range(len(in_py)))


@pytest.mark.parametrize("spec, words", [
    ("bogus", "unknown kind"), ("loss=2", "probability"), ("stall", "needs an axis"),
    ("loss:1=0.1", "not an axis"), ("noise:1", "needs a value"), ("dead:1=C", "A or B"),
    ("supply=5@-1", "start must be"),
])
def test_a_bad_spec_is_refused_naming_the_problem(spec, words):
    with pytest.raises(ValueError, match=words):
        parse_fault(spec)


def test_byte_loss_for_a_while_then_answers_and_the_log_has_its_times():
    with Board(axes=1, faults=["loss=1@0+0.01"], fault_seed=3) as board:
        with pytest.raises(TimeoutError):
            board.transact(PING, timeout_s=0.005)
        board.step(0.006)
        assert board.transact(PING)[8] == 0  # after 10 ms: answered again
        events = board.fault_events()
    starts = [e for e in events if e.what == 1]
    ends = [e for e in events if e.what == 0]
    lost = [e for e in events if e.what == 2]
    assert [e.t_s for e in starts] == [0.0] and abs(ends[0].t_s - 0.01) <= 1e-3
    assert len(lost) == len(PING) and all(0.0 <= e.t_s < 0.01 for e in lost)
    assert "byte lost" in str(lost[0])


def test_the_same_seed_gives_the_same_faults():
    def run(seed):
        with Board(axes=1, faults=["flip=0.3", "jitter=0.0002"], fault_seed=seed) as board:
            for _ in range(20):
                board.write(PING)
                board.step(0.002)
                board.read()
            return [(e.t_s, e.kind, e.value) for e in board.fault_events()]
    assert run(7) == run(7)
    assert run(7) != run(8)


def test_a_stalled_winding_heats_past_the_temperature_limit_and_the_axis_stops():
    with Board(axes=1) as board:  # seed004: its (estimated) thermal model
        write(board, 1, TEMPERATURE_LIMIT, bytes([30]))
        write(board, 1, OPERATING_MODE, bytes([16]))  # PWM
        write(board, 1, TORQUE_ENABLE, b"\x01")
        board.add_fault("stall:1")
        write(board, 1, GOAL_PWM, struct.pack("<h", 885))
        assert read(board, 1, PRESENT_TEMPERATURE, 1, signed=False) == 25
        board.step(0.6)  # (before the stall's 1 s overload)
        assert read(board, 1, HARDWARE_ERROR, 1, signed=False) & OVERHEATING
        assert read(board, 1, TORQUE_ENABLE, 1) == 0
        assert read(board, 1, PRESENT_TEMPERATURE, 1, signed=False) >= 30  # (cooling since)
        assert board.axis_state(0).duty == 0
