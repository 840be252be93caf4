"""`hilbridge emulate` as a user runs it: a pty any program can open, a --link symlink, a clean exit
on SIGINT/SIGTERM, the motor list, and one-line errors for bad arguments."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial

from host.dynamixel.protocol import PING, StatusParser, build_packet

ROOT = Path(__file__).resolve().parent.parent


def ping(port: str, dxl_id: int, timeout_s: float = 2.0):
    """PING over pyserial; the status, or AssertionError on timeout."""
    with serial.Serial(port, 1_000_000, timeout=0.05) as s:
        s.reset_input_buffer()
        s.write(build_packet(dxl_id, PING))
        parser = StatusParser()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            parser.feed(s.read(64))
            if (st := parser.next()) is not None:
                return st
    raise AssertionError(f"no answer to PING {dxl_id} on {port}")


def test_port_answers_ping_and_survives_reopening(emulator):
    assert emulator.port.startswith("/dev/pts/")
    for _ in range(3):  # the client opens and closes the port each time
        for dxl_id in range(1, emulator.axes + 1):
            st = ping(emulator.port, dxl_id)
            assert st.id == dxl_id and st.code == 0 and st.params[:2] == bytes([0x42, 0x48])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_link_is_made_and_removed_and_signals_exit_0(emulator_factory, tmp_path, sig):
    link = tmp_path / "hilbridge0"
    emu = emulator_factory("--axes", "1", "--link", str(link))
    try:
        assert link.is_symlink() and os.readlink(link) == emu.port
        assert ping(str(link), 1).id == 1
    finally:
        status = emu.stop(sig)
    assert status == 0, emu.proc.stderr.read().decode()
    assert not os.path.lexists(link)


def _hilbridge(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "host", "emulate", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)


def test_list_motors():
    run = _hilbridge("--list-motors")
    assert run.returncode == 0, run.stderr
    names = [line.split()[0] for line in run.stdout.splitlines()]
    assert names[0] == "seed004" and "faulhaber-1331t024sr" in names
    assert "2342L024CR" in run.stdout.splitlines()[0]


@pytest.mark.parametrize(("args", "expected"), [
    (["--axes", "0"], "1..6"),
    (["--axes", "7"], "1..6"),
    (["--axes", "two"], "--axes"),
    (["--motor", "no-such-motor"], "no-such-motor"),
    (["--physics-dt-us", "0"], "physics_dt"),
    (["--fault", "bogus"], "unknown kind 'bogus'"),
    (["--fault", "stall:5"], "ID 5"),
    (["--fault", "unplug@1"], "needs a duration"),
    (["--fault", "unplug:2@1+1"], "not an axis' fault"),
    (["--fault", "unplug@1+1", "--trace", "/nonexistent/t.jsonl"], "drop --trace"),
])
def test_bad_arguments_give_one_line(args, expected):
    run = _hilbridge(*args)
    assert run.returncode != 0
    assert run.stdout == ""
    lines = run.stderr.splitlines()
    assert len(lines) == 1 and expected in lines[0] and "Traceback" not in run.stderr


def test_link_over_a_regular_file_is_refused(tmp_path):
    target = tmp_path / "precious"
    target.write_text("keep me")
    run = _hilbridge("--link", str(target))
    assert run.returncode != 0 and "not a symlink" in run.stderr
    assert target.read_text() == "keep me"
