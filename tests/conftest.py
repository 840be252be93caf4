"""Shared fixtures: the virtual board in lockstep (`board`) and the realtime emulator on a pty
(`emulator`), started exactly as a user starts it: `python -m host emulate` (through
host.testing.emulator, which the pytest plugin users load starts it with too)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from host.testing.emulator import Emulator
from host.testing.emulator import start_emulator as _start_emulator

ROOT = Path(__file__).resolve().parent.parent

# Property tests explore new random inputs on every local run (that is how they find cases); in
# CI (.ci/run sets HYPOTHESIS_PROFILE=ci) they draw the same inputs every time, so a submission's
# result is its code's, not the draw's. A case a local run finds goes into the test as an @example
# or into an issue.
settings.register_profile("ci", derandomize=True, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


def start_emulator(*args: str) -> Emulator:
    """`python -m host emulate *args` from the checkout, up once its `serial:` line arrived
    (host.testing.emulator.start_emulator, the plugin's own)."""
    return _start_emulator(*args, cwd=ROOT)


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


def pytest_configure(config):
    """Under pytest-xdist, build the avr tier once in the controller before the workers start:
    every worker's first avr test runs `make firmware-avr avr-sim` (tests/avr_support.py), and two
    makes at once on a fresh clone write the same objects (build/avr/*/core.a)."""
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        from avr_support import avr_unavailable

        avr_unavailable()
