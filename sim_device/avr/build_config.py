"""Can this machine build the avr tier's harness (harness.c: simavr + the plant, a library ctypes
loads), and if not, what is missing: one decision for setup.py (build the extension
sim_device.avr._harness or leave it out, so `pip install .` works everywhere) and for the tier's
error message.

setup.py loads this file by its path (it imports nothing of the package, which is not installed
yet when setup.py runs).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

# What harness.c includes, and the Debian package that ships it (libsimavr-dev also pulls in the
# simavr library itself; libelf-dev is libelf's, which simavr loads ELF files with).
HEADERS = (("simavr/sim_avr.h", "libsimavr-dev"), ("gelf.h", "libelf-dev"))
LIBRARIES = ("simavr", "elf", "m")
SYSTEM_INCLUDE_DIRS = ("/usr/include", "/usr/local/include")

# The harness and the plant it shares with the native tier, relative to the source tree's root.
SOURCES = ("sim_device/avr/harness.c", "sim_device/csrc/plant.c", "sim_device/csrc/arm.c",
           "sim_device/csrc/pty_io.c", "sim_device/csrc/faults.c")
SOURCE_GLOBS = ("motor_models/csrc/*.c",)
INCLUDE_DIRS = ("sim_device/csrc", "motor_models/csrc")
COMPILE_ARGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror")


def include_dirs(env: dict[str, str] | None = None) -> list[Path]:
    """Where the C compiler looks for headers: CPATH / C_INCLUDE_PATH, then the system's."""
    env = os.environ if env is None else env
    extra = [d for var in ("CPATH", "C_INCLUDE_PATH") for d in env.get(var, "").split(":") if d]
    return [Path(d) for d in (*extra, *SYSTEM_INCLUDE_DIRS)]


def missing(dirs: Iterable[Path] | None = None) -> list[tuple[str, str]]:
    """(header, Debian package) of every header the harness needs that none of dirs has."""
    dirs = include_dirs() if dirs is None else list(dirs)
    return [(h, pkg) for h, pkg in HEADERS if not any((d / h).is_file() for d in dirs)]


def missing_text(lacking: Sequence[tuple[str, str]]) -> str:
    """What to install, in one line: 'no simavr/sim_avr.h, gelf.h (Debian: apt install
    libsimavr-dev libelf-dev)'."""
    headers = ", ".join(h for h, _ in lacking)
    packages = " ".join(pkg for _, pkg in lacking)
    return f"no {headers} (Debian: apt install {packages})"


def sources(root: Path) -> list[str]:
    """The harness's C sources, relative to root, in a stable order."""
    globbed = sorted(str(p.relative_to(root)) for g in SOURCE_GLOBS for p in root.glob(g))
    return [*SOURCES, *globbed]


if __name__ == "__main__":  # the Makefile's avr-sim target takes its source list from here
    print(" ".join(sources(Path(__file__).resolve().parents[2])))
