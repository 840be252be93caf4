"""Run the firmware core's C unit tests (tests/c/*.c) built with AddressSanitizer and UBSan.

The firmware sources and the tests are compiled once per session with the project's warning flags;
each C TEST() is one pytest case.
"""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "tests" / "c" / "build"
BINARY = BUILD / "core_tests"
CFLAGS = [
    "-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror",
    "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer",
]


def _sources() -> list[Path]:
    core = sorted((ROOT / "firmware" / "core").glob("*.c"))
    return core + sorted((ROOT / "tests" / "c").glob("*.c"))


def _build() -> Path:
    """Build into a file of this process's own and rename it over the binary: pytest-xdist's
    workers each collect this module, and one may be running the binary while another builds."""
    BUILD.mkdir(parents=True, exist_ok=True)
    includes = [f"-I{ROOT / d}" for d in ("firmware/core", "firmware/hal", "tests/c")]
    fresh = BUILD / f"core_tests.{os.getpid()}"
    cmd = ["gcc", *CFLAGS, *includes, *map(str, _sources()), "-lm", "-o", str(fresh)]
    subprocess.run(cmd, check=True)
    os.replace(fresh, BINARY)
    return BINARY


def _names() -> list[str]:
    binary = _build()
    out = subprocess.run([str(binary), "--list"], check=True, capture_output=True, text=True)
    return out.stdout.split()


@pytest.mark.parametrize("name", _names())
def test_core(name: str) -> None:
    run = subprocess.run([str(BINARY), name], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
