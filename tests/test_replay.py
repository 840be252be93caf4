"""A session recorded through `hilbridge proxy` in front of the emulator replays with no
difference (against a fresh emulator, and in lockstep); with the Position P Gain written
differently first, the replay names the packet and the item that moved."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import host
from host.cli import main
from host.testing.emulator import read_line
from host.wire.replay import BoardLink, Tolerances, replay
from host.wire.trace import read_trace
from sim_device.board import Board
from tests import dxl_wire

ROOT = Path(__file__).resolve().parent.parent
# The session sets Velocity Limit 0 (the goals are steps, as before the limit bounded every
# trajectory: at its 30 000 counts/s default a gain's effect is mostly ramped away), reads the
# positions 0.1 s after the goals (Position P Gain 64: settled near 2035 counts and creeping; 16:
# near its overshoot at ~2500 -- measured in lockstep), then everything
# once the axes rest (0.6 s: Moving and Moving Status are no longer at their thresholds).
GOALS = {1: 2000, 2: -1500}


def _session(port: str) -> None:
    with host.connect(port) as dev:
        for dxl_id in GOALS:  # the goals are steps, not moves at Velocity Limit
            dev.axis(dxl_id).write("velocity_limit", 0)
        dev.enable()
        dev.sync_goals(GOALS)
        time.sleep(0.1)
        for dxl_id in GOALS:
            dev.axis(dxl_id).read("present_position")
        time.sleep(0.5)
        dev.read_state()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The session, through `hilbridge proxy` in front of a fresh emulator."""
    from tests.conftest import start_emulator

    trace = tmp_path_factory.mktemp("replay") / "session.jsonl"
    emu = start_emulator("--axes", "2")
    proxy = subprocess.Popen([sys.executable, "-m", "host", "proxy", "--device", emu.port,
                              "--trace", str(trace)], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE)
    try:
        first = read_line(proxy, 20)
        assert first.startswith("serial: ")
        _session(first.split()[1])
    finally:
        proxy.send_signal(signal.SIGTERM)
        _, err = proxy.communicate(timeout=20)
        assert emu.stop() == 0
    assert proxy.returncode == 0, err.decode()
    return trace


def test_the_recording_holds_the_session(recorded):
    lines = [e.describe() for e in read_trace(recorded).entries]
    assert lines[0] == "PING broadcast"
    assert "SYNC_WRITE broadcast ID 1: goal_position=2000; ID 2: goal_position=-1500" in lines
    assert "READ ID 1 present_position" in lines
    assert sum(line.startswith("SYNC_READ") for line in lines) == 1


def test_it_replays_with_no_difference_on_a_fresh_emulator(recorded, emulator_factory, capsys):
    emu = emulator_factory("--axes", "2")
    assert main(["replay", str(recorded), "--port", emu.port]) == 0
    assert "replayed 9 packets, compared 10 replies: no difference" in capsys.readouterr().out


def test_it_replays_with_no_difference_in_lockstep(recorded, capsys):
    assert main(["replay", str(recorded), "--emulate", "--axes", "2"]) == 0
    assert "no difference" in capsys.readouterr().out


def test_a_changed_gain_shows_which_packet_and_item_differ(recorded):
    with Board(axes=2) as board:
        dxl_wire.write(board, 1, 84, (16).to_bytes(2, "little"))  # Position P Gain 64 -> 16
        result = replay(read_trace(recorded), BoardLink(board), Tolerances())
    assert not result.ok
    first = result.differences[0]
    assert first.request == "READ ID 1 present_position"  # the read 0.1 s after the goals
    assert first.what.startswith("ID 1 present_position ")
    assert "(tolerance 20 count)" in first.what
    moved = int(first.what.split()[3].rstrip(","))
    recorded_at = int(first.what.split("recorded ")[1].split()[0])
    assert moved - recorded_at > 200  # the softer loop is still far out on its overshoot
    assert all(d.what.startswith("ID 1") for d in result.differences)  # ID 2 kept its gain
    assert "packet" in result.report() and "trace line" in result.report()


def test_replay_refuses_in_one_line(capsys, tmp_path, recorded):
    not_a_trace = tmp_path / "x.jsonl"
    not_a_trace.write_text('{"t": 1}\n')
    cases = [
        ([str(recorded)], 2, "give --port PORT or --emulate"),
        ([str(recorded), "--emulate", "--tol", "nonsense=1"], 2, "unknown control-table item"),
        ([str(recorded), "--emulate", "--tol", "present_position"], 2, "must be ITEM=VALUE"),
        ([str(recorded), "--emulate", "--position-tol", "-1"], 2, "--position-tol"),
        ([str(not_a_trace), "--emulate"], 1, "not a hilbridge trace"),
        ([str(tmp_path / "none.jsonl"), "--emulate"], 1, "cannot read the trace"),
        ([str(recorded), "--port", str(tmp_path / "no-tty")], 1, "does not exist"),
    ]
    for argv, expected, text in cases:
        try:
            status = main(["replay", *argv])
        except SystemExit as exc:
            status = exc.code
        err = capsys.readouterr().err
        assert status == expected and text in err and len(err.splitlines()) == 1, (argv, err)
