"""ROBOTIS's own DynamixelSDK example programs (python/tests/protocol2_0, kept unmodified in
tests/vendor/dynamixel_sdk_protocol2_0) run against `hilbridge emulate --model xm430-w350` as
they run against XM430 servos on a U2D2: only the port name is patched in.  They are interactive
(getch on a terminal): each runs with a pty as its stdin, and the test presses the keys a user
would.  A run passes when the program ends by itself, printed none of the SDK's error strings
([TxRxResult] ..., [RxPacketError] ...) nor a "failed", and every move it waited for reached its
goal within the program's own threshold."""

from __future__ import annotations

import os
import re
import select
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

from tests.conftest import start_emulator

pytest.importorskip("dynamixel_sdk")

EXAMPLES = Path(__file__).resolve().parent / "vendor" / "dynamixel_sdk_protocol2_0"
PORT_NAMES = ("/dev/ttyUSB0", "/dev/ttyUSB1")
RUN_TIMEOUT_S = 60.0
ESC, SPACE = b"\x1b", b" "
MOVES = 2  # keys pressed at "Press any key to continue": to the minimum, to the maximum; then ESC
MOVING_THRESHOLD = 20  # the examples' DXL_MOVING_STATUS_THRESHOLD, position units
GOAL_LINE = re.compile(rb"GoalPos:(\d+)\s+PresPos:(-?\d+)")
ERRORS = re.compile(rb"\[TxRxResult\]|\[RxPacketError\]|failed|unavailable", re.I)


# The profile is the wire; the motion is the drive's. The examples wait for a servo: 0.3 s after
# a stop command clear_multi_turn sends CLEAR, which an X-series servo refuses while it still
# moves (Result Fail). The RE 65 behind a 66:1 planetary runs 56 rev/min at the output (the
# XM430-W350: 46) and stops within 0.1 s; seed004's bare 1:1 motor runs 145 rev/s and does not.
XM430 = ("--axes", "2", "--model", "xm430-w350", "--motor", "maxon-re65-48v-tp050-66")


@pytest.fixture(scope="module")
def xm430():
    emu = start_emulator(*XM430)
    yield emu
    emu.stop()


# The example as __main__, its SDK allowing a reply as the other SDK tests do (conftest.py
# sdk_latency: a loaded 2-core machine can deschedule the emulator for longer than a U2D2's 16 ms).
RUN_WITH_SLOW_ADAPTER = ("import runpy, sys, dynamixel_sdk.port_handler as p; "
                         "p.LATENCY_TIMER = 125; runpy.run_path(sys.argv[1], run_name='__main__')")
PROMPTS = {b"Press any key to continue": None, b"Press SPACE key": SPACE,
           b"Press any key to reboot": SPACE, b"Press any key to terminate": SPACE}


def _keys_for(out: bytearray, seen: dict[bytes, int]) -> list[bytes]:
    """The keys the new prompts in out ask for."""
    keys = []
    for prompt, key in PROMPTS.items():
        while seen.get(prompt, 0) < out.count(prompt):
            seen[prompt] = seen.get(prompt, 0) + 1
            keys.append(key if key is not None else SPACE if seen[prompt] <= MOVES else ESC)
    return keys


def _reading_keys(slave: int) -> bool:
    """The example's getch() has its terminal out of canonical mode: a key pressed now is read
    (tty.setraw flushes the input it finds, so a key pressed before would be lost)."""
    return not termios.tcgetattr(slave)[3] & termios.ICANON


def run_example(name: str, ports: list[str], tmp_path: Path) -> bytes:
    """The example's whole output; AssertionError if it does not end within RUN_TIMEOUT_S or
    exits non-zero."""
    text = (EXAMPLES / name).read_text()
    for old, new in zip(PORT_NAMES, ports, strict=False):
        text = text.replace(f"'{old}'", f"'{new}'")
    script = tmp_path / name
    script.write_text(text)
    master, slave = os.openpty()
    env = dict(os.environ, PYTHONUNBUFFERED="1")  # its prompts come before getch() blocks
    proc = subprocess.Popen([sys.executable, "-c", RUN_WITH_SLOW_ADAPTER, str(script)],
                            stdin=slave, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            cwd=tmp_path, env=env)
    out, seen, pending = bytearray(), {}, []
    deadline = time.monotonic() + RUN_TIMEOUT_S
    try:
        while True:
            ready, _, _ = select.select([proc.stdout], [], [], 0.01)
            if ready:
                chunk = os.read(proc.stdout.fileno(), 65536)
                if not chunk:
                    break
                out += chunk
                pending += _keys_for(out, seen)
            if pending and (pending[0] == SPACE and b"Press SPACE" in out or
                            _reading_keys(slave)):
                os.write(master, pending.pop(0))
            if time.monotonic() > deadline:
                proc.kill()
                raise AssertionError(f"{name} still running after {RUN_TIMEOUT_S} s: "
                                     f"{bytes(out[-2000:])!r}")
        assert proc.wait(10) == 0, bytes(out[-2000:])
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        os.close(master)
        os.close(slave)
    return bytes(out)


def check_clean(out: bytes) -> None:
    bad = [line for line in out.splitlines() if ERRORS.search(line)]
    assert not bad, bad


def check_goals_reached(out: bytes) -> None:
    """Every goal the example waited on was reached as it judges: the last reading of each goal
    (the one it left its wait loop on) within its threshold -- for the examples that move two
    servos, of one of them (their loops end when either is there)."""
    last: dict[int, list[tuple[int, int]]] = {}
    for line in re.split(rb"[\r\n]+", out):
        if pairs := GOAL_LINE.findall(line):
            last[len(last)] = [(int(g), int(p)) for g, p in pairs]
    readings = list(last.values())
    assert readings, out[-2000:]
    moves = [readings[i] for i in range(len(readings))
             if i + 1 == len(readings) or readings[i + 1][0][0] != readings[i][0][0]]
    assert len(moves) >= MOVES, moves
    for move in moves:
        assert min(abs(goal - present) for goal, present in move) <= MOVING_THRESHOLD, moves


@pytest.mark.parametrize("name", ["ping.py", "broadcast_ping.py", "reboot.py"])
def test_ping_and_reboot(name, xm430, tmp_path):
    out = run_example(name, [xm430.port], tmp_path)
    check_clean(out)
    if name == "ping.py":
        assert b"Dynamixel model number : 1020" in out  # the XM430-W350's Model Number
    if name == "broadcast_ping.py":
        for dxl_id in (1, 2):
            assert f"[ID:{dxl_id:03d}] model version : 1020 | firmware version : 48".encode() in out
    if name == "reboot.py":
        assert b"reboot Succeeded" in out


def set_baud(port: str, from_bps: int, code: int) -> None:
    """Baud Rate (8) of the servos, written at the rate they answer at, as a user sets up the bus
    an example expects (the fast read examples open it at 1 Mbit/s, the X series' factory rate is
    57 600): the emulator hears a client only at its Baud Rate's speed."""
    import dynamixel_sdk as dxl

    handler = dxl.PortHandler(port)
    assert handler.openPort() and handler.setBaudRate(from_bps)
    assert dxl.PacketHandler(2.0).write1ByteTxRx(handler, 1, 8, code) == (dxl.COMM_SUCCESS, 0)
    handler.closePort()


@pytest.fixture
def at_1mbps(xm430, sdk_latency):
    set_baud(xm430.port, 57_600, 3)  # code 3: 1 Mbit/s, the whole link
    yield
    set_baud(xm430.port, 1_000_000, 1)


@pytest.mark.parametrize("name", ["read_write.py", "sync_read_write.py", "indirect_address.py"])
def test_moves_reach_their_goals(name, xm430, tmp_path):
    out = run_example(name, [xm430.port], tmp_path)
    check_clean(out)
    check_goals_reached(out)


def test_fast_sync_read(xm430, at_1mbps, tmp_path):
    out = run_example("fast_sync_read.py", [xm430.port], tmp_path)
    check_clean(out)
    check_goals_reached(out)


@pytest.mark.parametrize("name", ["bulk_read_write.py", "fast_bulk_read.py"])
def test_bulk_reads(name, xm430, tmp_path, request):
    if name == "fast_bulk_read.py":
        request.getfixturevalue("at_1mbps")
    out = run_example(name, [xm430.port], tmp_path)
    check_clean(out)
    assert re.search(rb"\[ID:001\] Present Position\s*: *\d+\s+\[ID:002\] LED Value: *[01]", out)


def test_clear_multi_turn(xm430, tmp_path):
    out = run_example("clear_multi_turn.py", [xm430.port], tmp_path)
    check_clean(out)
    resets = [int(v) for v in re.findall(rb"Present Position has been reset. : (-?\d+)", out)]
    assert resets and all(0 <= v < 4096 for v in resets), resets


def test_factory_reset(xm430, tmp_path):
    out = run_example("factory_reset.py", [xm430.port], tmp_path)
    check_clean(out)
    assert b"factoryReset Success!" in out
    assert b"DXL baudnum is now : 1" in out  # the X series' factory 57 600 bit/s


def test_multi_port(xm430, tmp_path):
    second = start_emulator(*XM430)
    try:
        out = run_example("multi_port.py", [xm430.port, second.port], tmp_path)
    finally:
        second.stop()
    check_clean(out)
    check_goals_reached(out)
