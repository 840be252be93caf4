"""The sniffer's decoding (host.wire) against the packets of the ROBOTIS e-manual (protocol2, its
instruction examples) and CiA 301 frames, and `hilbridge sniff` on a serial port and on the
emulator's socketcand bus."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

import host
from host.cli import main
from host.testing.emulator import read_line
from host.wire.canopen import CanDecoder
from host.wire.canopen import describe as describe_can
from host.wire.dynamixel import Decoder, Framer, describe
from host.wire.trace import read_trace
from tests import dxl_wire

ROOT = Path(__file__).resolve().parent.parent

# e-manual protocol2, "Example" of each instruction (XM430-W210), request then status
EMANUAL = {
    "ping": ("FF FF FD 00 01 03 00 01 19 4E", "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"),
    "read": ("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15", None),
    "write": ("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89",
              "FF FF FD 00 01 04 00 55 00 A1 0C"),
    "reg_write": ("FF FF FD 00 01 09 00 04 68 00 C8 00 00 00 AE 8E",
                  "FF FF FD 00 01 04 00 55 00 A1 0C"),
    "action": ("FF FF FD 00 01 03 00 05 02 CE", "FF FF FD 00 01 04 00 55 00 A1 0C"),
    "factory_reset": ("FF FF FD 00 01 04 00 06 01 A1 E6", "FF FF FD 00 01 04 00 55 00 A1 0C"),
    "reboot": ("FF FF FD 00 01 03 00 08 2F 4E", "FF FF FD 00 01 04 00 55 00 A1 0C"),
    "sync_read": ("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA",
                  "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"
                  " FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE"),
    "sync_write": ("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87",
                   None),
    "bulk_read": ("FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05",
                  "FF FF FD 00 01 06 00 55 00 77 00 C3 69 FF FF FD 00 02 05 00 55 00 24 8B A9"),
}


def decode_all(*hex_chunks: str) -> list[dict]:
    """Every piece of the byte stream, decoded as the tap decodes it (one Decoder)."""
    framer, decoder, out = Framer(), Decoder(), []
    for chunk in hex_chunks:
        for kind, data in framer.feed(bytes.fromhex(chunk)):
            out.append(decoder.decode(data) if kind == "packet" else {"type": kind})
    for kind, data in framer.flush():
        out.append({"type": kind, "data": data})
    return out


def exchange(name: str) -> list[dict]:
    request, status = EMANUAL[name]
    return decode_all(request, *([status] if status else []))


def test_ping_and_its_status_name_model_and_firmware():
    ping, status = exchange("ping")
    assert (ping["inst"], ping["id"], ping["expect"]) == ("PING", 1, [1])
    assert status["items"] == {"model_number": 1030, "firmware_version": 0x26}
    assert status["answers"] == "PING" and status["error"] == 0


def test_read_and_write_name_their_items_with_values():
    (read,) = exchange("read")
    assert (read["inst"], read["address"], read["size"], read["items"]) == (
        "READ", 132, 4, ["present_position"])
    write, status = exchange("write")
    assert write["items"] == {"goal_position": 512}
    assert describe(write) == "WRITE ID 1 goal_position=512"
    assert describe(status).startswith("STATUS ID 1 ok") and status["answers"] == "WRITE"
    reg_write, _ = exchange("reg_write")
    assert (reg_write["inst"], reg_write["items"]) == ("REG_WRITE", {"goal_velocity": 200})


def test_sync_and_bulk_answers_are_read_by_the_request_they_answer():
    sync, one, two = exchange("sync_read")
    assert (sync["ids"], sync["expect"]) == ([1, 2], [1, 2])
    assert (one["id"], one["items"]) == (1, {"present_position": 166})
    assert (two["id"], two["items"]) == (2, {"present_position": 2079})
    (sync_write,) = exchange("sync_write")
    assert sync_write["expect"] == []  # a broadcast write gets no status
    assert [(w["id"], w["items"]) for w in sync_write["writes"]] == [
        (1, {"goal_position": 150}), (2, {"goal_position": 170})]
    bulk, voltage, temperature = exchange("bulk_read")
    assert [(r["id"], r["address"], r["size"]) for r in bulk["reads"]] == [(1, 144, 2),
                                                                           (2, 146, 1)]
    assert voltage["items"] == {"present_input_voltage": 119}
    # Present Temperature (146) is an item of the table since `safety`: the e-manual's 0x24, 36 C
    assert temperature["items"] == {"present_temperature": 36} and "raw" not in temperature
    # a byte no item of hilbridge's table covers (147, past Present Temperature): by address
    ask = dxl_wire.packet(0xFE, 0x92, bytes([2, 147, 0, 1, 0]))
    (_, reserved) = decode_all(ask.hex(), dxl_wire.packet(2, 0x55, bytes([0, 0x24])).hex())
    assert reserved["raw"] == {"147": "24"} and "@147=[24]" in describe(reserved)


def test_the_other_instructions_are_named():
    assert exchange("action")[0]["inst"] == "ACTION"
    reset = exchange("factory_reset")[0]
    assert (reset["option"], reset["option_name"]) == (0x01, "all but ID")
    assert exchange("reboot")[0]["inst"] == "REBOOT"


def test_error_bits_are_named():
    status = bytes.fromhex(dxl_wire.packet(1, 0x55, b"\x84").hex())  # alert + data range
    (d,) = decode_all(status.hex())
    assert (d["error_name"], d["alert"]) == ("data range error", True)
    assert "[data range error, alert]" in describe(d) and d["answers"] is None


def test_stuffed_parameters_are_decoded_unstuffed():
    value = 0x00FDFFFF  # little-endian FF FF FD 00: stuffed on the wire
    packet = dxl_wire.packet(1, 0x03, bytes([116, 0]) + value.to_bytes(4, "little"))
    assert b"\xff\xff\xfd\xfd" in packet
    (d,) = decode_all(packet.hex())
    assert d["items"] == {"goal_position": value}


def test_framer_keeps_noise_bad_crcs_and_packets_apart_across_chunks():
    ping = EMANUAL["ping"][0].replace(" ", "")
    damaged = ping[:-2] + "00"  # last CRC byte wrong
    stream = "0011" + damaged + ping + "ff"  # noise, a bad packet, a good one, a stray byte
    cut = 2 * 11  # split inside the bad packet (byte 11 of 23)
    pieces = decode_all(stream[:cut], stream[cut:])
    assert [p["type"] for p in pieces] == ["noise", "bad_crc", "instruction", "noise"]
    assert pieces[-1]["data"] == b"\xff"  # given up only when flushed


def test_a_valid_packet_inside_a_damaged_one_is_still_found():
    ping = EMANUAL["ping"][0].replace(" ", "")
    # a header whose LEN claims 12 bytes, followed at once by a real packet: the false packet
    # ends where the real header starts
    false_start = "fffffd0001" + "0c00"
    pieces = decode_all(false_start + ping + "00" * 5)
    assert [p["type"] for p in pieces[:2]] == ["bad_crc", "instruction"]


def test_status_return_level_decides_what_is_expected():
    level0 = dxl_wire.packet(1, 0x03, bytes([68, 0, 0]))  # WRITE Status Return Level = 0
    read = dxl_wire.packet(1, 0x02, bytes([132, 0, 4, 0]))
    ping = dxl_wire.packet(1, 0x01)
    write, read_d, ping_d = decode_all(level0.hex(), read.hex(), ping.hex())
    assert write["expect"] == [1]  # the write itself is answered at the old level
    assert read_d["expect"] == [] and ping_d["expect"] == [1]


# -- CANopen --
@pytest.fixture(scope="module")
def can_decoder():
    return CanDecoder()


@pytest.mark.parametrize("cob_id, data, text", [
    (0x000, "01 00", "NMT start (all nodes)"),
    (0x000, "81 02", "NMT reset node (node 2)"),
    (0x080, "", "SYNC"),
    (0x701, "00", "heartbeat node 1 boot-up"),
    (0x703, "05", "heartbeat node 3 operational"),
    (0x081, "10 81 11 00 00 00 00 00",
     "EMCY node 1 0x8110 Monitoring, error register 0x11 (generic, communication)"),
    (0x601, "40 41 60 00 00 00 00 00", "SDO node 1 upload request 0x6041:0 Statusword"),
    (0x581, "4b 41 60 00 37 02 00 00",
     "SDO node 1 upload response 0x6041:0 Statusword = 0x0237"),
    (0x601, "23 7a 60 00 e8 03 00 00",
     "SDO node 1 download request 0x607A:0 Target position (goal_position) = 1000"),
    (0x581, "80 00 20 00 00 00 02 06",
     "SDO node 1 abort 0x2000:0: 0x06020000 Object does not exist"),
    # CiA 301 expedited download of one byte (command 0x2F) and its confirmation (0x60)
    (0x605, "2f 00 14 02 fd 00 00 00",
     "SDO node 5 download request 0x1400:2 RPDO1 communication parameter: Transmission type"),
    (0x181, "37 02", "TPDO1 node 1 Statusword=0x0237"),  # CiA 402's predefined set
    (0x381, "37 02 d2 04 00 00", "TPDO3 node 1 Statusword=0x0237 Position actual value=1234"),
])
def test_canopen_frames_are_named(can_decoder, cob_id, data, text):
    assert describe_can(can_decoder.decode(cob_id, bytes.fromhex(data))).startswith(text)


def test_a_confirmed_remap_changes_how_the_pdo_is_read():
    dec = CanDecoder()
    # TPDO3 entry 2 := Velocity actual value (0x606C, 32 bits), confirmed by the drive
    dec.decode(0x601, bytes.fromhex("23 02 1a 02 20 00 6c 60"))
    assert dec.decode(0x381, bytes.fromhex("37 02 10 00 00 00"))["values"] == {
        "Statusword": 0x237, "Position actual value": 16}  # not confirmed yet
    dec.decode(0x581, bytes.fromhex("60 02 1a 02 00 00 00 00"))
    assert dec.decode(0x381, bytes.fromhex("37 02 10 00 00 00"))["values"] == {
        "Statusword": 0x237, "Velocity actual value": 16}


# -- the command --
def _sniff(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "host", "sniff", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _stop(proc: subprocess.Popen) -> tuple[int, str, str]:
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=20)
    return proc.returncode, out.decode(), err.decode()


def test_sniff_sits_between_a_program_and_the_emulator(emulator, tmp_path):
    trace = tmp_path / "sniffed.jsonl"
    proc = _sniff("--port", emulator.port, "--trace", str(trace))
    try:
        first = read_line(proc, 20)
        assert first.startswith("serial: /dev/pts/")
        with host.connect(first.split()[1]) as dev:  # the program opens the sniffer's pty
            assert sorted(dev.axes) == [1, 2, 3]
            dev.axis(2).write("led", 1)
            dev.axis(2).write("led", 0)  # the shared emulator as it was
            dev.axis(3).read("profile_velocity")
    finally:
        status, out, err = _stop(proc)
    assert status == 0, err
    assert "tx  PING broadcast" in out
    assert "rx  STATUS ID 2 ok model_number=18498 firmware_version=1" in out
    assert "tx  WRITE ID 2 led=1" in out
    assert "tx  READ ID 3 profile_velocity" in out
    assert "rx  STATUS ID 3 ok profile_velocity=" in out
    recorded = read_trace(trace)
    assert [e.line() for e in recorded.entries] == out.splitlines()  # what it printed


def _sdo_upload(can_url: str, request: bytes) -> None:
    """One SDO request from a socketcand client of its own; AssertionError without an answer."""
    host_part, channel = can_url.removeprefix("socketcand://").split("/")
    address, port = host_part.split(":")
    with can.Bus(interface="socketcand", host=address, port=int(port), channel=channel) as bus:
        bus.send(can.Message(arbitration_id=0x601, is_extended_id=False, data=request))
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            msg = bus.recv(0.5)
            if msg is not None and msg.arbitration_id == 0x581:
                return
    raise AssertionError("the drive did not answer the SDO request")


def test_sniff_on_the_emulators_can_bus_and_its_trace(emulator_factory, tmp_path):
    trace = tmp_path / "emulator.jsonl"
    emu = emulator_factory("--axes", "1", "--can", "0", "--trace", str(trace))
    proc = _sniff("--port", emu.can, "--json")
    texts = []
    try:
        assert read_line(proc, 20) == f"can: {emu.can}\n"  # the sniffer is on the bus
        _sdo_upload(emu.can, bytes.fromhex("40 41 60 00 00 00 00 00"))
        while not (any(t.startswith("SDO node 1 upload response") for t in texts)
                   and "heartbeat node 1 pre-operational" in texts):
            texts.append(describe_can(json.loads(read_line(proc, 10))["decoded"]))
    finally:
        status, out, err = _stop(proc)
    assert status == 0, err
    texts += [describe_can(json.loads(line)["decoded"]) for line in out.splitlines()]
    assert "SDO node 1 upload request 0x6041:0 Statusword" in texts
    assert any(t.startswith("SDO node 1 upload response 0x6041:0 Statusword = ") for t in texts)
    assert "heartbeat node 1 pre-operational" in texts
    assert emu.stop() == 0
    recorded = [e.describe() for e in read_trace(trace).entries if e.dir == "can"]
    assert "SDO node 1 upload request 0x6041:0 Statusword" in recorded


def test_sniff_and_proxy_refuse_in_one_line(capsys, tmp_path):
    cases = [
        (["sniff"], 2, "give --port"),
        (["sniff", "--follow", "--port", "/dev/null"], 2, "--follow needs --file"),
        (["sniff", "--port", str(tmp_path / "no-tty")], 1, "does not exist"),
        (["sniff", "--file", str(tmp_path / "none.jsonl")], 1, "cannot read the trace"),
        (["proxy", "--device", str(tmp_path / "no-tty"), "--trace", str(tmp_path / "t")], 1,
         "does not exist"),
        (["proxy", "--trace", "t"], 2, "the following arguments are required: --device"),
    ]
    for argv, expected, text in cases:
        try:
            status = main(argv)
        except SystemExit as exc:
            status = exc.code
        err = capsys.readouterr().err
        assert status == expected and text in err and len(err.splitlines()) == 1, (argv, err)
