"""Shared fixtures: the virtual board in lockstep (`board`) and the realtime emulator on a pty
(`emulator`), started exactly as a user starts it: `python -m host emulate`."""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parent.parent

# Property tests explore new random inputs on every local run (that is how they find cases); in
# CI (.ci/run sets HYPOTHESIS_PROFILE=ci) they draw the same inputs every time, so a submission's
# result is its code's, not the draw's. A case a local run finds goes into the test as an @example
# or into an issue.
settings.register_profile("ci", derandomize=True, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
EMULATOR_START_TIMEOUT_S = 20.0


@dataclass
class Emulator:
    """A running `hilbridge emulate`: open `port` with pyserial, dynamixel_sdk or any tool."""

    port: str
    proc: subprocess.Popen
    axes: int
    can: str | None = None  # with --can: the socketcand URL, socketcand://HOST:PORT/CHANNEL

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 10.0) -> int:
        """Send sig, wait for the exit, return the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise


def read_line(proc: subprocess.Popen, timeout_s: float) -> str:
    """One line of proc's stdout, or AssertionError (with its stderr) after timeout_s."""
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        line = b""
        while not line.endswith(b"\n"):
            if not sel.select(timeout_s):
                raise AssertionError(f"no line from {proc.args} within {timeout_s} s")
            chunk = os.read(proc.stdout.fileno(), 1)
            if not chunk:
                err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
                raise AssertionError(f"{proc.args} ended before a full line ({line!r}): {err}")
            line += chunk
    return line.decode()


def start_emulator(*args: str) -> Emulator:
    """`python -m host emulate *args`, up and serving once the `serial:` line has arrived."""
    cmd = [sys.executable, "-m", "host", "emulate", *args]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        first = read_line(proc, EMULATOR_START_TIMEOUT_S)
    except AssertionError:
        proc.kill()
        proc.wait()
        raise
    assert first.startswith("serial: "), f"first stdout line is {first!r}"
    axes = int(args[args.index("--axes") + 1]) if "--axes" in args else 3
    emu = Emulator(port=first.removeprefix("serial: ").strip(), proc=proc, axes=axes)
    if "--can" in args:
        # `can: socketcand HOST:PORT channel NAME`
        words = read_line(proc, EMULATOR_START_TIMEOUT_S).split()
        assert words[:2] == ["can:", "socketcand"] and words[3] == "channel", words
        emu.can = f"socketcand://{words[2]}/{words[4]}"
    return emu


@pytest.fixture(scope="session")
def emulator():
    """A 3-axis emulator (IDs 1..3, seed004 motors) shared by the session; it must exit 0 on
    SIGTERM. Tests that change persistent settings (ID, baud rate) must restore them."""
    emu = start_emulator("--axes", "3")
    try:
        yield emu
    finally:
        status = emu.stop()
        assert status == 0, emu.proc.stderr.read().decode(errors="replace")


@pytest.fixture(scope="session")
def can_emulator():
    """A 3-axis emulator also serving its CANopen bus as socketcand (`--can 0`): .can is the URL;
    it must exit 0 on SIGTERM. Tests leave the drives disabled and in profile position mode."""
    emu = start_emulator("--axes", "3", "--can", "0")
    try:
        yield emu
    finally:
        status = emu.stop()
        assert status == 0, emu.proc.stderr.read().decode(errors="replace")


@pytest.fixture
def emulator_factory():
    """start_emulator for tests that need their own emulator (arguments, signals); any still
    running at the end of the test is killed."""
    started: list[Emulator] = []

    def start(*args: str) -> Emulator:
        emu = start_emulator(*args)
        started.append(emu)
        return emu

    yield start
    for emu in started:
        if emu.proc.poll() is None:
            emu.proc.kill()
            emu.proc.wait()


@pytest.fixture
def board():
    """A fresh 3-axis lockstep board (seed004 motors, 1 kHz control, 50 us physics step)."""
    from sim_device.board import Board

    with Board(axes=3) as b:
        yield b


@pytest.fixture
def sdk_latency(monkeypatch):
    """dynamixel_sdk allows LATENCY_TIMER (16 ms, a USB adapter's latency setting) twice per reply.
    A pty has no USB latency but a loaded 2-core CI machine can deschedule the emulator for longer,
    so the SDK's tests set the allowance as a user of a slow adapter would (its only knob): 250 ms
    a reply, as the CLI's tests allow (tests/test_cli_e2e.py REPLY_TIMEOUT_S)."""
    import dynamixel_sdk.port_handler

    monkeypatch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", 125)
