"""The avr tier for installed users and their own firmware: `emulate --tier avr --elf FILE
[--board mega|uno]`, the ELF's chip read from the file, and the install-time decision whether the
simavr harness can be built (setup.py + sim_device/avr/build_config.py) with the error that names
what is missing when it was not.

A non-editable `pip install .` into a fresh venv takes minutes here, so the suite tests the
decision and the messages; the real install was measured by hand (docs/avr.md).
"""

from __future__ import annotations

import runpy
import shutil
import struct
import sys
from pathlib import Path

import pytest
from avr_support import requires_avr
from conftest import ROOT, start_emulator

from host import cli
from sim_device.avr import build_config
from sim_device.avr.board import BOARDS, board_of_elf, harness_missing_reason
from sim_device.avr.elf import elf_mcu


def _elf32(path: Path, machine: int, flags: int = 0) -> Path:
    """A 52-byte ELF32 little-endian header with no sections: enough to name its processor."""
    ident = b"\x7fELF" + bytes([1, 1, 1]) + bytes(9)
    header = ident + struct.pack("<HHIIIIIHHHHHH", 2, machine, 1, 0, 0, 0, flags, 52, 0, 0, 40,
                                 0, 0)
    path.write_bytes(header)
    return path


def test_the_elf_names_its_chip(tmp_path):
    assert elf_mcu(_elf32(tmp_path / "a.elf", 83, flags=6)) == "avr6"  # no device note: the core
    assert board_of_elf(_elf32(tmp_path / "b.elf", 83, flags=5)) == "uno"
    with pytest.raises(ValueError, match=r"b\.elf: built for avr5, but --board mega is an "
                                         r"atmega2560"):
        board_of_elf(tmp_path / "b.elf", "mega")
    with pytest.raises(ValueError, match=r"built for avr core 2; the avr tier runs atmega2560 "
                                         r"\(--board mega\), atmega328p \(--board uno\)"):
        board_of_elf(_elf32(tmp_path / "tiny.elf", 83, flags=2))
    with pytest.raises(ValueError, match="another processor .e_machine 40., not an AVR"):
        elf_mcu(_elf32(tmp_path / "arm.elf", 40))
    (tmp_path / "fw.hex").write_text(":00000001FF\n")
    with pytest.raises(ValueError, match=r"fw\.hex: not an ELF file"):
        elf_mcu(tmp_path / "fw.hex")
    with pytest.raises(ValueError, match=r"gone\.elf: no such file"):
        elf_mcu(tmp_path / "gone.elf")


@pytest.mark.parametrize("name", ["mega", "uno"])
def test_the_builds_device_note_names_the_mcu(name):
    if not BOARDS[name].elf.exists():
        pytest.skip(f"{BOARDS[name].elf} not built (make firmware-avr)")
    assert elf_mcu(BOARDS[name].elf) == BOARDS[name].mcu
    assert board_of_elf(BOARDS[name].elf) == name


def test_harness_build_decision_follows_the_headers(tmp_path, monkeypatch):
    lacking = build_config.missing([tmp_path])
    assert lacking == [("simavr/sim_avr.h", "libsimavr-dev"), ("gelf.h", "libelf-dev")]
    assert build_config.missing_text(lacking) == (
        "no simavr/sim_avr.h, gelf.h (Debian: apt install libsimavr-dev libelf-dev)")
    (tmp_path / "simavr").mkdir()
    (tmp_path / "simavr" / "sim_avr.h").touch()
    assert build_config.missing([tmp_path]) == [("gelf.h", "libelf-dev")]
    (tmp_path / "gelf.h").touch()
    assert build_config.missing([tmp_path]) == []
    monkeypatch.setenv("CPATH", f"/nowhere:{tmp_path}")
    assert build_config.include_dirs()[:2] == [Path("/nowhere"), tmp_path]
    assert all((ROOT / src).is_file() for src in build_config.sources(ROOT))


def test_setup_builds_the_harness_only_with_the_headers(capsys):
    setup_py = runpy.run_path(str(ROOT / "setup.py"), run_name="hilbridge_setup")
    ext = setup_py["avr_harness"](lacking=[])
    assert ext.name == "sim_device.avr._harness"
    assert {"simavr", "elf"} <= set(ext.libraries) and "-Werror" in ext.extra_compile_args
    assert setup_py["avr_harness"](lacking=[("gelf.h", "libelf-dev")]) is None
    assert capsys.readouterr().err == ("hilbridge: the avr tier's harness is not built: no "
                                       "gelf.h (Debian: apt install libelf-dev)\n")


def test_a_missing_harness_names_what_to_install(tmp_path):
    lib = tmp_path / "_harness.so"
    why = harness_missing_reason(lib, [("simavr/sim_avr.h", "libsimavr-dev")])
    assert why == ("the simavr harness is not built: no simavr/sim_avr.h (Debian: apt install "
                   "libsimavr-dev), then reinstall hilbridge (pip install .)")
    assert "reinstall hilbridge" in harness_missing_reason(lib, [])
    lib.touch()
    assert harness_missing_reason(lib, []) is None


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--elf", "{tmp}/none.elf"], "--elf {tmp}/none.elf: no such file"),
        (["--elf", sys.executable], f"--elf {sys.executable}: not a 32-bit little-endian ELF"),
        (["--elf", "{tmp}/avr5.elf", "--board", "mega"],
         "--elf {tmp}/avr5.elf: built for avr5, but --board mega is an atmega2560"),
    ],
)
def test_emulate_refuses_an_elf_in_one_line(tmp_path, capsys, args, message):
    _elf32(tmp_path / "avr5.elf", 83, flags=5)
    argv = ["emulate", "--tier", "avr", *(a.format(tmp=tmp_path) for a in args)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"hilbridge emulate: error: {message.format(tmp=tmp_path)}")
    assert err.count("\n") == 1


def test_elf_and_board_need_the_avr_tier(capsys):
    assert cli.main(["emulate", "--board", "uno"]) == 2
    assert capsys.readouterr().err == "hilbridge emulate: error: --elf and --board are for " \
                                      "--tier avr\n"


@requires_avr()
def test_a_users_uno_build_runs_from_anywhere(tmp_path):
    """An Uno ELF outside the checkout: the emulator takes the board from the ELF, serves its 2
    axes (the Uno's), and answers pings as the Mega build does."""
    import dynamixel_sdk as dxl

    elf = shutil.copy(BOARDS["uno"].elf, tmp_path / "my-sketch.ino.elf")
    emu = start_emulator("--tier", "avr", "--elf", str(elf))
    try:
        assert "axes: 2 (Dynamixel IDs 1..2)" in emu.proc.stdout.readline().decode()
        port = dxl.PortHandler(emu.port)
        assert port.openPort() and port.setBaudRate(1_000_000)
        ph = dxl.PacketHandler(2.0)
        for dxl_id in (1, 2):
            model, comm, err = ph.ping(port, dxl_id)
            assert (model, comm, err) == (18498, dxl.COMM_SUCCESS, 0)
        assert ph.ping(port, 3)[1] == dxl.COMM_RX_TIMEOUT
        port.closePort()
    finally:
        assert emu.stop() == 0
