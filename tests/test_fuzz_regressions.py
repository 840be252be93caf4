"""Every crash the fuzzers found, and their seed corpora, replayed through the same harness code.

The libFuzzer harnesses (fuzz/fuzz_dxl.c, fuzz/fuzz_canopen.c) are built here with gcc and the plain
driver (fuzz/driver.c) instead of libFuzzer, under ASan/UBSan as the C unit tests are: an input that
once broke an invariant or tripped a sanitizer must run through clean.  The host's status parser
harness (fuzz/fuzz_status_parser.py) replays its kept inputs in-process, and hypothesis draws more
inputs for its oracle (atheris, which `make fuzz` runs, is not needed here).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build" / "fuzz-replay"
FUZZ = ROOT / "fuzz"
CFLAGS = [
    "-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror",
    "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer",
]
HARNESSES = ["dxl", "canopen"]

sys.path.insert(0, str(FUZZ))
import fuzz_status_parser  # noqa: E402


def _inputs(harness: str) -> list[Path]:
    folders = [FUZZ / "regressions" / harness, FUZZ / "corpus" / harness]
    return sorted(p for f in folders if f.is_dir() for p in f.iterdir() if p.is_file())


def _stale(target: Path, sources: list[Path]) -> bool:
    return not target.exists() or any(p.stat().st_mtime > target.stat().st_mtime for p in sources)


@pytest.fixture(scope="module")
def replay_binaries() -> dict[str, Path]:
    """The harnesses with the plain driver; the core and the test HAL are compiled once into
    objects both link (rebuilt when a source or header is newer)."""
    BUILD.mkdir(parents=True, exist_ok=True)
    includes = [f"-I{ROOT / d}" for d in ("firmware/core", "firmware/hal", "tests/c", "fuzz")]
    shared = sorted((ROOT / "firmware" / "core").glob("*.c")) + [
        ROOT / "tests" / "c" / f for f in ("hal_test.c", "dxl_packet.c")] + [FUZZ / "driver.c"]
    headers = sorted((ROOT / "firmware" / "core").glob("*.[hd]*")) + sorted(
        (ROOT / "tests" / "c").glob("*.h")) + sorted(FUZZ.glob("*.h"))
    objects = [BUILD / f"{p.parent.name}_{p.stem}.o" for p in shared]
    if any(_stale(o, [src, *headers]) for o, src in zip(objects, shared, strict=True)):
        subprocess.run(["gcc", *CFLAGS, *includes, "-c", *map(str, shared)], cwd=BUILD,
                       check=True)
        for src, obj in zip(shared, objects, strict=True):
            (BUILD / f"{src.stem}.o").replace(obj)
    out = {}
    for h in HARNESSES:
        out[h] = BUILD / f"replay_{h}"
        harness = FUZZ / f"fuzz_{h}.c"
        if _stale(out[h], [harness, *objects, *headers]):
            subprocess.run(["gcc", *CFLAGS, *includes, str(harness), *map(str, objects), "-lm",
                            "-o", str(out[h])], check=True)
    return out


@pytest.mark.parametrize("harness", HARNESSES)
def test_kept_inputs_replay_clean(replay_binaries, harness):
    """Each regression input (a crash once, its fix since) and each seed runs through the harness's
    invariants with no sanitizer report."""
    inputs = _inputs(harness)
    assert inputs, f"no inputs for {harness}"
    run = subprocess.run([str(replay_binaries[harness]), *map(str, inputs)], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-4000:]
    assert run.stdout.split()[0] == str(len(inputs))


def test_status_parser_regressions_replay_clean():
    """The parser harness' kept inputs (plain bytes: fuzz_status_parser.decode) run clean."""
    kept = sorted((FUZZ / "regressions" / "status_parser").glob("*"))
    for path in kept:
        fuzz_status_parser.one_input(path.read_bytes())
    for path in sorted((FUZZ / "corpus" / "status_parser").glob("*")):
        fuzz_status_parser.one_input(path.read_bytes())


@settings(max_examples=300, deadline=None)
@given(garbage=st.binary(max_size=200), dxl_id=st.integers(0, 252), error=st.integers(0, 255),
       params=st.binary(max_size=80), sizes=st.lists(st.integers(1, 64), max_size=8),
       stuffing=st.booleans())
def test_status_parser_resynchronises(garbage, dxl_id, error, params, sizes, stuffing):
    """The oracle of the atheris harness on hypothesis' draws: every status yielded is a valid
    substring of the input, the valid packet after the garbage is found, chunking does not
    matter; `stuffing` puts FF FF FD (which the packet must stuff) in the parameters and a header
    prefix at the end of the garbage."""
    if stuffing:
        params = b"\xff\xff\xfd" + params
        garbage = garbage + b"\xff\xff\xfd"
    fuzz_status_parser.check_stream(garbage, dxl_id, error, params, sizes)
