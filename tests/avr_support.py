"""The avr tier for tests: build it if the toolchain is here, else say why the tests skip.

The ELF and the harness library are made by `make firmware-avr avr-sim` (CI installs the Debian
packages: gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev); elsewhere the
avr tests skip with the reason.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
from contextlib import contextmanager
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ARDUINO_CORE = Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino")
SIMAVR_HEADER = Path("/usr/include/simavr/sim_avr.h")


@cache
def avr_unavailable() -> str | None:
    """None when the avr tier is built (building it now if it can be), else the reason."""
    missing = [what for what, ok in (("avr-gcc (gcc-avr)", shutil.which("avr-gcc")),
                                     ("the Arduino AVR core (arduino-core-avr)",
                                      ARDUINO_CORE.is_dir()),
                                     ("simavr headers (libsimavr-dev)", SIMAVR_HEADER.exists()))
               if not ok]
    if missing:
        return "avr tier not available: no " + ", no ".join(missing)
    build = subprocess.run(["make", "-s", "firmware-avr", "avr-sim"], cwd=ROOT,
                           capture_output=True, text=True)
    if build.returncode != 0:
        pytest.fail(f"make firmware-avr avr-sim failed:\n{build.stdout}\n{build.stderr}")
    from sim_device.avr import unavailable_reason

    return unavailable_reason()


def requires_avr():
    """A skipif mark: the test needs the avr tier."""
    reason = avr_unavailable()
    return pytest.mark.skipif(reason is not None, reason=reason or "")


def avr_board(name: str):
    """A lockstep AvrBoard running the build `name` of sim_device.avr.board.BOARDS (mega,
    mega-1axis, uno) with its axes."""
    from sim_device.avr import AvrBoard
    from sim_device.avr.board import BOARDS

    return AvrBoard(axes=BOARDS[name].axes, elf=BOARDS[name].elf)


def u32(board, name: str) -> int:
    """The uint32 global `name` of the program the board runs."""
    return struct.unpack("<I", board.peek(board.symbol(name), 4))[0]


@contextmanager
def check_program(tmp_path, source: str, sources, flags=(), max_s: float = 40.0):
    """A C check program for the ATmega2560 (source, with the firmware sources it needs) built with
    avr-gcc and run in the avr tier until it sets its hb_done; yields the board, to read its
    globals."""
    from sim_device.avr import AvrBoard

    src = tmp_path / "check.c"
    src.write_text(source)
    elf = tmp_path / "check.elf"
    subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-Os", "-std=c99", "-Wall", "-Wextra", "-Werror",
                    *flags, str(src), *map(str, sources), "-lm", "-o", str(elf)], check=True)
    with AvrBoard(axes=1, elf=elf) as board:
        for _ in range(round(max_s / 0.2)):
            if u32(board, "hb_done"):
                break
            board.step(0.2)
        assert u32(board, "hb_done") == 1
        yield board
