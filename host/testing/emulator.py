"""`hilbridge emulate` started for a test, exactly as a user starts it, and what it is asked for.

    emu = start_emulator("--axes", "3", "--trace", "wire.jsonl")   # up once `serial:` is printed
    ... open emu.port ...
    assert emu.stop() == 0

EmulatorConfig is what a test asks of its emulator (the plugin's marker and --hilbridge-*
options); args() turns it into `hilbridge emulate` options, refusing (NotSupported) what this
hilbridge's emulator has no option for, rather than running the test on something else.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import selectors
import signal
import subprocess
import sys
from dataclasses import dataclass, field, fields
from functools import cache
from pathlib import Path

from host.errors import HilbridgeError, UsageError

EMULATOR_START_TIMEOUT_S = 20.0
TIERS = ("native", "avr")


class NotSupported(HilbridgeError):
    """A test asks the emulator for something this hilbridge cannot emulate."""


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
                proc.wait()
                raise AssertionError(f"{proc.args} ended before a full line ({line!r}): "
                                     f"{_stderr(proc)}")
            line += chunk
    return line.decode()


def _stderr(proc: subprocess.Popen) -> str:
    """What proc wrote to its stderr pipe (nothing when its stderr went elsewhere)."""
    return proc.stderr.read().decode(errors="replace") if proc.stderr else ""


_PR_SET_PDEATHSIG = 1


@cache
def _prctl():
    return ctypes.CDLL(None).prctl  # resolved before any fork: the child only calls it


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the process that started it ends (Linux
    prctl PR_SET_PDEATHSIG), so a test run killed before its teardown leaves no emulator."""
    _prctl()(_PR_SET_PDEATHSIG, signal.SIGTERM)


def start_emulator(*args: str, cwd: str | Path | None = None, stderr=subprocess.PIPE
                   ) -> Emulator:
    """`python -m host emulate *args`, up and serving once the `serial:` line has arrived.
    stderr: where the emulator's stderr goes (a pipe, or an open file for a long run). The
    emulator ends with the thread that started it (on Linux) if nobody stopped it before."""
    cmd = [sys.executable, "-m", "host", "emulate", *args]
    linux = sys.platform == "linux"
    if linux:
        _prctl()
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=stderr,
                            preexec_fn=_die_with_parent if linux else None)
    try:
        first = read_line(proc, EMULATOR_START_TIMEOUT_S)
        if not first.startswith("serial: "):
            raise AssertionError(f"first stdout line is {first!r}")
        axes = int(args[args.index("--axes") + 1]) if "--axes" in args else 3
        emu = Emulator(port=first.removeprefix("serial: ").strip(), proc=proc, axes=axes)
        if "--can" in args:
            # `can: socketcand HOST:PORT channel NAME`
            words = read_line(proc, EMULATOR_START_TIMEOUT_S).split()
            if words[:2] != ["can:", "socketcand"] or words[3] != "channel":
                raise AssertionError(f"second stdout line is {' '.join(words)!r}")
            emu.can = f"socketcand://{words[2]}/{words[4]}"
    except BaseException:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        raise
    return emu


@cache
def emulate_options() -> frozenset[str]:
    """The option strings `hilbridge emulate` of this hilbridge accepts."""
    from host.cli.emulate import Emulate

    parser = argparse.ArgumentParser()
    Emulate().add_arguments(parser)
    return frozenset(parser._option_string_actions)


# what the features other hilbridge versions may have are called, for the refusal
_FEATURES = {"model": ("--model", "X-series compatibility profiles"),
             "faults": ("--fault", "fault injection")}


@dataclass(frozen=True)
class EmulatorConfig:
    """What a test asks of its emulator or board. None: the emulator's own default."""

    axes: int | None = None
    robot: str | None = None
    motor: str | None = None
    model: str | None = None
    faults: tuple[str, ...] = field(default=())
    tier: str = "native"
    can: bool = False

    @classmethod
    def keys(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    @classmethod
    def from_mapping(cls, values: dict, where: str) -> EmulatorConfig:
        """A config from marker keyword arguments or options; UsageError naming `where` for an
        unknown key or a wrong value."""
        unknown = sorted(set(values) - set(cls.keys()))
        if unknown:
            raise UsageError(f"{where}: unknown key(s) {', '.join(unknown)} (known: "
                             f"{', '.join(cls.keys())})")
        values = dict(values)
        faults = values.get("faults") or ()
        values["faults"] = (faults,) if isinstance(faults, str) else tuple(map(str, faults))
        cfg = cls(**{k: v for k, v in values.items() if v is not None})
        if cfg.tier not in TIERS:
            raise UsageError(f"{where}: tier must be one of {', '.join(TIERS)}, got {cfg.tier!r}")
        if cfg.axes is not None and (not isinstance(cfg.axes, int) or cfg.axes < 1):
            raise UsageError(f"{where}: axes must be a positive integer, got {cfg.axes!r}")
        if cfg.robot is not None and (cfg.axes is not None or cfg.motor is not None):
            raise UsageError(f"{where}: robot= describes the axes and their motors; drop "
                             "axes=/motor=")
        return cfg

    def merged(self, override: EmulatorConfig, given: set[str]) -> EmulatorConfig:
        """This config (the options) with override's (the marker's) `given` keys taken over: a
        marker's robot= drops the options' axes/motor, its axes=/motor= the options' robot."""
        values = {k: getattr(self, k) for k in self.keys()}
        values.update({k: getattr(override, k) for k in given})
        if "robot" in given:
            values.update({k: None for k in ("axes", "motor") if k not in given})
        elif given & {"axes", "motor"}:
            values["robot"] = None
        return EmulatorConfig(**values)

    def unsupported(self, options: frozenset[str]) -> str | None:
        """Why `hilbridge emulate` (its option strings: options) cannot serve this, or None."""
        for key, (option, feature) in _FEATURES.items():
            if getattr(self, key) and option not in options:
                return (f"{key}= ({feature}) is not supported by this hilbridge: "
                        f"`hilbridge emulate` has no {option} option")
        return None

    def emulate_args(self, options: frozenset[str] | None = None) -> list[str]:
        """The `hilbridge emulate` options; NotSupported for what it has no option for."""
        if (why := self.unsupported(emulate_options() if options is None else options)):
            raise NotSupported(why)
        args: list[str] = []
        if self.robot is not None:
            args += ["--robot", self.robot]
        if self.axes is not None:
            args += ["--axes", str(self.axes)]
        if self.motor is not None:
            args += ["--motor", self.motor]
        if self.model is not None:
            args += ["--model", self.model]
        for fault in self.faults:
            args += ["--fault", fault]
        if self.tier != "native":
            args += ["--tier", self.tier]
        if self.can:
            args += ["--can", "0"]
        return args
