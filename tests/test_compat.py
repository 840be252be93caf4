"""Compatibility profiles from the host side: the generated model list matches compat.def, --model
parses as documented, the board presents the model on the wire (PING, units), and `--eeprom FILE`
keeps a board's settings across emulator runs (ID and profile)."""

from __future__ import annotations

import struct
import subprocess
import sys

import pytest

from host.tools import gen_compat
from sim_device.board import NATIVE_EEPROM_SIZE, Board
from sim_device.compat import (
    config_models,
    config_record,
    decode_record,
    get_model,
    parse_model_spec,
    power_on_eeprom,
)
from tests.conftest import ROOT, start_emulator
from tests.dxl_wire import packet

PING, READ, WRITE = 0x01, 0x02, 0x03
GOAL_POSITION, PRESENT_POSITION, TORQUE_ENABLE, ID = 116, 132, 64, 7


def test_generated_models_are_current():
    assert (ROOT / "sim_device" / "compat_models.py").read_text() == gen_compat.generate()
    assert gen_compat.main(["--check"]) == 0


def test_model_spec_one_for_all_or_per_id():
    assert parse_model_spec("xm430-w350", 3) == ["xm430-w350"] * 3
    assert parse_model_spec("1=xl430-w250,3=xl330-m288", 3) == ["xl430-w250", None, "xl330-m288"]
    assert parse_model_spec("native", 2) == [None, None]
    for bad, says in [("xm999", "unknown model 'xm999'"), ("4=xm430-w350", "1..3"),
                      ("a=xm430-w350", "ID=MODEL")]:
        with pytest.raises(ValueError, match=says):
            parse_model_spec(bad, 3)


def test_config_record_round_trips_and_damage_is_native():
    record = config_record(get_model("xl330-m288"), 71680.0)
    assert decode_record(record) == (get_model("xl330-m288"), 71680.0)
    assert decode_record(record[:7] + bytes([record[7] ^ 1])) is None
    image = power_on_eeprom(["xm430-w350", None], [Board(axes=1).drives[0]] * 2)
    assert config_models(image, 2) == ["xm430-w350", None]


def _read(board, dxl_id, addr, size, signed=False) -> int:
    st = board.transact(packet(dxl_id, READ, struct.pack("<HH", addr, size)))
    assert st[8] == 0, st
    return int.from_bytes(st[9:9 + size], "little", signed=signed)


def test_board_presents_the_model_per_axis_and_native_elsewhere():
    with Board(axes=2, models=["xm430-w350", None]) as board:
        xm = board.transact(packet(1, PING))
        native = board.transact(packet(2, PING))
        assert xm[9:12] == bytes([0xFC, 0x03, 48])  # 1020, firmware 48
        assert native[9:11] == struct.pack("<H", 18498)


def test_position_is_4096_per_output_revolution():
    """A goal of a quarter turn (1024) moves the shaft a quarter of its counts per revolution
    (seed004: 2048 counts, 1:1): 512 counts; Present Position reads it back in 4096ths."""
    with Board(axes=1, models=["xm430-w350"]) as board:
        board.transact(packet(1, WRITE, struct.pack("<HB", TORQUE_ENABLE, 1)))
        board.transact(packet(1, WRITE, struct.pack("<Hi", GOAL_POSITION, 1024)))
        board.step(2.0)
        assert abs(board.axis_state(0).count - 512) <= 2
        assert abs(_read(board, 1, PRESENT_POSITION, 4, signed=True) - 1024) <= 4


def _hilbridge(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "host", "emulate", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=30)


@pytest.mark.parametrize(("args", "expected"), [
    (["--model", "xm999"], "unknown model 'xm999'"),
    (["--axes", "2", "--model", "3=xm430-w350"], "ID 3"),
])
def test_bad_model_gives_one_line(args, expected):
    run = _hilbridge(*args)
    assert run.returncode == 2 and run.stdout == ""
    lines = run.stderr.splitlines()
    assert len(lines) == 1 and expected in lines[0], run.stderr


def test_eeprom_of_the_wrong_size_is_refused(tmp_path):
    bad = tmp_path / "board.eeprom"
    bad.write_bytes(b"\xff" * 100)
    run = _hilbridge("--eeprom", str(bad))
    assert run.returncode == 2 and "holds 100 bytes" in run.stderr and len(
        run.stderr.splitlines()) == 1
    assert bad.read_bytes() == b"\xff" * 100  # not overwritten


def _transact(port: str, pkt: bytes) -> bytes:
    import serial

    from host.dynamixel.protocol import StatusParser

    with serial.Serial(port, 57600, timeout=0.05) as s:
        s.write(pkt)
        parser = StatusParser()
        for _ in range(40):
            parser.feed(s.read(64))
            if (st := parser.next()) is not None:
                return st
    raise AssertionError(f"no status on {port}")


def test_eeprom_file_keeps_id_and_profile_across_runs(tmp_path):
    saved = tmp_path / "board.eeprom"
    emu = start_emulator("--axes", "1", "--model", "xl430-w250", "--eeprom", str(saved))
    try:
        st = _transact(emu.port, packet(1, WRITE, struct.pack("<HB", ID, 9)))
        assert st.code == 0
    finally:
        assert emu.stop() == 0
    assert len(saved.read_bytes()) == NATIVE_EEPROM_SIZE  # 4 KB: the CANopen records above 1 KB
    first_kb = tmp_path / "first-kb.eeprom"  # an avr tier's image, or one saved before they moved
    first_kb.write_bytes(saved.read_bytes()[:1024])
    for image in (saved, first_kb):
        emu = start_emulator("--axes", "1", "--eeprom", str(image))  # no --model: the saved one
        try:
            st = _transact(emu.port, packet(9, PING))
            assert st.id == 9 and st.params[:2] == struct.pack("<H", 1060)  # XL430-W250
        finally:
            emu.stop()


DXL_RATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000)
BROADCAST = 0xFE


def _scan(port: str) -> list[int]:
    """The rates at which a broadcast PING gets an answer, as a client's baud scan finds them."""
    import serial

    from host.dynamixel.protocol import StatusParser

    found = []
    for rate in DXL_RATES:
        with serial.Serial(port, rate, timeout=0.05) as s:
            s.reset_input_buffer()
            s.write(packet(BROADCAST, PING))
            parser = StatusParser()
            for _ in range(4):
                parser.feed(s.read(64))
            if parser.next() is not None:
                found.append(rate)
    return found


def test_baud_scan_finds_the_board_at_its_baud_rate_only():
    """The emulator hears a client only at the speed its Baud Rate item says (the client's
    termios speed on the pty): the X series' factory 57 600, then 1 Mbit/s once written."""
    emu = start_emulator("--axes", "1", "--model", "xm430-w350")
    try:
        assert _scan(emu.port) == [57600]
        assert _transact(emu.port, packet(1, WRITE, struct.pack("<HB", 8, 3))).code == 0
        assert _scan(emu.port) == [1_000_000]
    finally:
        emu.stop()


@pytest.mark.parametrize("tier", ["native", "avr"])
def test_saved_eeprom_brings_back_id_and_profile_on_either_tier(tier):
    """Board.eeprom_settled() is what --eeprom saves (the avr tier's queue programmed); a board
    powered on with it answers to the ID and as the model it was left with."""
    if tier == "avr":
        from sim_device.avr.board import AvrBoard as make
        from sim_device.avr.board import unavailable_reason

        if (why := unavailable_reason()) is not None:
            pytest.skip(why)
    else:
        make = Board
    with make(axes=2, models=["xm430-w350", "xl330-m288"]) as board:
        assert board.transact(packet(1, WRITE, struct.pack("<HB", ID, 5)), 0.5)[8] == 0
        image = board.eeprom_settled()
    with make(axes=2, eeprom=image) as board:
        assert board.transact(packet(5, PING), 0.5)[9:12] == bytes([0xFC, 0x03, 48])
        assert board.transact(packet(2, PING), 0.5)[9:11] == struct.pack("<H", 1200)
