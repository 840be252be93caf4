"""Write the seed corpora of the fuzz harnesses: fuzz/corpus/dxl/, canopen/ and status_parser/.

    python fuzz/gen_corpus.py          # rewrites the folders (the files are committed)

Each seed is a script in its harness's input format (fuzz/fuzz_dxl.c, fuzz/fuzz_canopen.c: a byte
for the axis count, then operations): the packets and frames a host sends in normal use, from the
ROBOTIS e-manual (every instruction, a READ and a WRITE of every item, the e-manual's test
vectors, stuffing, a CRC error, a packet cut by a pause) and from CiA 301/402 (an upload of every
object, expedited and segmented downloads, segmented upload of the device name, the 402 power-up
sequence, PDOs with SYNC, heartbeat producer and consumer, every NMT command); for the host's
status parser, replies with and without stuffing behind garbage, false headers and bad CRCs.
The fuzzer starts from these and mutates them; a seed only has to reach the code, the harness
checks the answers.
"""

from __future__ import annotations

import re
import struct
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

sys.path.insert(0, str(ROOT / "tests"))

import dxl_wire  # noqa: E402

from host.tools.gen_control_table import parse_def  # noqa: E402

CORPUS = ROOT / "fuzz" / "corpus"

# -- fuzz_dxl.c's script ------------------------------------------------------------------------
# its instruction table, in order (an index below 0xE0 picks one)
DXL_INSTRUCTIONS = [0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10, 0x82, 0x83, 0x92, 0x93]
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR = range(8)
SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = range(8, 12)
BROADCAST_SEL = 3  # an ID selector: k % 4 == 3 is the broadcast ID, 0..2 axis k's ID


def dxl_packet(axis_sel: int, inst: int, params: bytes = b"") -> bytes:
    """Operation 0: an instruction packet to axis axis_sel's ID (BROADCAST_SEL: broadcast)."""
    return bytes([0x00, axis_sel, inst, len(params)]) + params


def dxl_packet_any(dxl_id: int, inst_code: int, params: bytes = b"") -> bytes:
    """Operation 0 with the ID and the instruction code given as bytes."""
    return bytes([0x00, 0xC0, dxl_id, 0xE0, inst_code, len(params)]) + params


def dxl_split(axis_sel: int, inst: int, params: bytes, at: int, ms: int) -> bytes:
    """Operation 8: the packet with ms 1-ms ticks after its first `at` bytes."""
    return bytes([0x08, axis_sel, inst, len(params)]) + params + bytes([at, ms - 1, 0])


def dxl_raw(data: bytes) -> bytes:
    """Operation 2: raw bytes (up to 256)."""
    return bytes([0x02, len(data) - 1]) + data


def dxl_ticks(n: int, kind: int = 0) -> bytes:
    """Operation 3: n ticks (kind 0..3: 1 ms, 4: 0.5 ms, 5: 2.5 ms, 6: 20 ms, 7: 7 s)."""
    return bytes([0x03, n - 1, kind])


def dxl_edges(axis: int, steps: int) -> bytes:
    """Operation 4: `steps` encoder edges on axis (negative: backwards)."""
    return bytes([0x04, axis, steps & 0xFF])


def dxl_seeds() -> dict[str, bytes]:
    _, items = parse_def((ROOT / "firmware/core/control_table.def").read_text())
    addr = {it["const"]: it["address"] for it in items}
    three = b"\x02"  # byte 0: 1 + 2 % 3 = 3 axes
    seeds: dict[str, bytes] = {}
    seeds["ping-each"] = three + b"".join(dxl_packet(k, PING) for k in range(3))
    seeds["ping-broadcast"] = three + dxl_packet(BROADCAST_SEL, PING)
    for it in items:
        a, n = it["address"], it["size"]
        seeds[f"read-{it['name']}"] = b"\x00" + dxl_packet(0, READ, struct.pack("<HH", a, n))
        if it["access"] != "RW":
            continue
        fmt = {1: "b", 2: "h", 4: "i"}[n] if it["signed"] else {1: "B", 2: "H", 4: "I"}[n]
        value = struct.pack("<" + fmt, it["max"])
        seeds[f"write-{it['name']}"] = b"\x00" + dxl_packet(0, WRITE, struct.pack("<H", a) + value)
        over = (it["max"] + 1) & ((1 << 8 * n) - 1)
        seeds[f"write-{it['name']}-over"] = b"\x00" + dxl_packet(
            0, WRITE, struct.pack("<H", a) + over.to_bytes(n, "little"))
    seeds["read-whole-table"] = b"\x00" + dxl_packet(0, READ, struct.pack("<HH", 0, 147))
    seeds["write-part-of-item"] = b"\x00" + dxl_packet(
        0, WRITE, struct.pack("<H", addr["GOAL_POSITION"] + 1) + b"\x01\x02")
    move = (dxl_packet(0, WRITE, struct.pack("<HI", addr["PROFILE_ACCELERATION"], 100_000))
            + dxl_packet(0, WRITE, struct.pack("<HI", addr["PROFILE_VELOCITY"], 20_000))
            + dxl_packet(0, WRITE, struct.pack("<HB", addr["TORQUE_ENABLE"], 1))
            + dxl_packet(0, WRITE, struct.pack("<Hi", addr["GOAL_POSITION"], 4000)))
    seeds["move-position"] = b"\x00" + move + b"".join(
        dxl_ticks(200) + dxl_edges(0, 100) for _ in range(5))
    for mode, goal_item, goal in ((1, "GOAL_VELOCITY", struct.pack("<i", -5000)),
                                  (16, "GOAL_PWM", struct.pack("<h", 400)),
                                  (4, "GOAL_POSITION", struct.pack("<i", -200_000))):
        seeds[f"mode-{mode}"] = b"\x00" + (
            dxl_packet(0, WRITE, struct.pack("<HB", addr["OPERATING_MODE"], mode))
            + dxl_packet(0, WRITE, struct.pack("<HB", addr["TORQUE_ENABLE"], 1))
            + dxl_packet(0, WRITE, struct.pack("<H", addr[goal_item]) + goal)
            + dxl_ticks(100) + dxl_edges(0, -50) + dxl_ticks(100))
    seeds["watchdog-trip"] = b"\x00" + (
        dxl_packet(0, WRITE, struct.pack("<HB", addr["TORQUE_ENABLE"], 1))
        + dxl_packet(0, WRITE, struct.pack("<Hb", addr["BUS_WATCHDOG"], 5))
        + dxl_ticks(200) + dxl_packet(0, WRITE, struct.pack("<Hi", addr["GOAL_POSITION"], 10))
        + dxl_packet(0, WRITE, struct.pack("<Hb", addr["BUS_WATCHDOG"], 0)))
    seeds["reg-write-action"] = three + (
        b"".join(dxl_packet(k, REG_WRITE, struct.pack("<Hi", addr["GOAL_POSITION"], 100 * k))
                 for k in range(3)) + dxl_packet(BROADCAST_SEL, ACTION) + dxl_packet(0, ACTION))
    for option in (0x01, 0x02, 0xFF):
        seeds[f"factory-reset-{option:02x}"] = three + (
            dxl_packet(1, WRITE, struct.pack("<HB", addr["ID"], 9))
            + dxl_packet(1, FACTORY_RESET, bytes([option]))
            + dxl_packet(BROADCAST_SEL, FACTORY_RESET, bytes([option])))
    seeds["reboot"] = three + dxl_packet(2, REBOOT) + dxl_packet(BROADCAST_SEL, REBOOT)
    seeds["clear"] = b"\x00" + dxl_packet(0, CLEAR, b"\x01\x44\x58\x4c\x22")
    ids = bytes([1, 2, 3])
    seeds["sync-read"] = three + dxl_packet(
        BROADCAST_SEL, SYNC_READ, struct.pack("<HH", addr["PRESENT_POSITION"], 4) + ids)
    seeds["sync-write"] = three + dxl_packet(
        BROADCAST_SEL, SYNC_WRITE, struct.pack("<HH", addr["GOAL_POSITION"], 4)
        + b"".join(bytes([i]) + struct.pack("<i", 1000 * i) for i in ids))
    seeds["bulk-read"] = three + dxl_packet(BROADCAST_SEL, BULK_READ, b"".join(
        bytes([i]) + struct.pack("<HH", addr["PRESENT_PWM"], 2 * i) for i in ids))
    seeds["bulk-write"] = three + dxl_packet(BROADCAST_SEL, BULK_WRITE, b"".join(
        bytes([i]) + struct.pack("<HHB", addr["LED"], 1, 1) for i in ids))
    seeds["status-return-level"] = three + b"".join(
        dxl_packet(k, WRITE, struct.pack("<HB", addr["STATUS_RETURN_LEVEL"], k))
        + dxl_packet(k, READ, struct.pack("<HH", addr["ID"], 1))
        + dxl_packet(k, WRITE, struct.pack("<HB", addr["LED"], 1))
        for k in range(3))
    seeds["change-id-and-baud"] = b"\x00" + (
        dxl_packet(0, WRITE, struct.pack("<HB", addr["ID"], 200))
        + dxl_packet(0, WRITE, struct.pack("<HB", addr["BAUD_RATE"], 1)) + dxl_packet(0, PING))
    seeds["stuffed-params"] = b"\x00" + dxl_packet(
        0, WRITE, struct.pack("<H", addr["GOAL_POSITION"]) + b"\xff\xff\xfd\x00")
    seeds["unknown-instruction"] = b"\x00" + dxl_packet_any(1, 0x55, b"\x00") + dxl_packet_any(
        1, 0x8A, struct.pack("<HH", 132, 4) + b"\x01")
    seeds["other-id"] = b"\x00" + dxl_packet_any(77, 0x01)
    # the e-manual's test vectors, as raw bytes on the wire
    vectors = [bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E"),
               bytes.fromhex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"),
               bytes.fromhex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")]
    seeds["emanual-vectors"] = b"\x00" + b"".join(dxl_raw(v) for v in vectors)
    bad = bytearray(vectors[0])
    bad[-1] ^= 0xFF
    seeds["crc-error"] = b"\x00" + dxl_raw(bytes(bad)) + dxl_raw(vectors[0])
    noise = b"\x00\xff\xff\xfd\xff\xfd\x00\x01"
    seeds["garbage-then-packet"] = b"\x00" + dxl_raw(noise + vectors[0])
    head = b"\xff\xff\xfd\x00\x01\xff\x00\x03"  # a LEN that swallows what follows
    seeds["false-header-timeout"] = b"\x00" + dxl_raw(head) + dxl_ticks(20) + dxl_raw(vectors[0])
    seeds["split-packet"] = b"\x00" + dxl_split(0, READ, struct.pack("<HH", 132, 4), 5, 3)
    seeds["split-packet-timeout"] = b"\x00" + dxl_split(0, READ, struct.pack("<HH", 132, 4), 5, 30)
    seeds["status-echo"] = b"\x00" + dxl_raw(dxl_wire.packet(1, 0x55, b"\x00"))  # a status in
    seeds["supply-drop"] = b"\x00" + dxl_packet(0, WRITE, struct.pack("<HB", 64, 1)) + bytes(
        [0x05, 40, 0]) + dxl_ticks(10)
    seeds["long-tick"] = b"\x00" + move + dxl_ticks(3, 7) + dxl_ticks(5, 6)
    return seeds


# -- fuzz_canopen.c's script --------------------------------------------------------------------
SDO_COMMANDS = [0x40, 0x2F, 0x2B, 0x27, 0x23, 0x22, 0x21, 0x20, 0x00, 0x10, 0x01, 0x11, 0x03,
                0x13, 0x60, 0x70, 0x80, 0xC0, 0xA0]  # fuzz_canopen.c's table, in order
OD_LINE = re.compile(r"^OD_(ENTRY|CT|STRING)\((0x[0-9A-Fa-f]+),\s*(\w+)", re.M)


def od_objects() -> list[tuple[int, int]]:
    """(index, sub) of every object, from object_dictionary.def (strings are at sub 0)."""
    text = (ROOT / "firmware/core/object_dictionary.def").read_text()
    out = []
    for kind, index, sub in OD_LINE.findall(text):
        out.append((int(index, 16), 0 if kind == "STRING" else int(sub, 0)))
    return out


def sdo(node_sel: int, command: int, index: int, sub: int, data: bytes = b"\0\0\0\0") -> bytes:
    """Operation 0: an SDO request (8 bytes) to node 1 + node_sel."""
    if command in SDO_COMMANDS:
        cmd = bytes([SDO_COMMANDS.index(command)])
    else:
        cmd = bytes([0xE0, command])
    return bytes([0x00, node_sel]) + cmd + bytes([0xF0, index & 0xFF, index >> 8, sub]) + data


def sdo_segment(node_sel: int, command: int, data: bytes = b"\0\0\0") -> bytes:
    """A segment request: command byte, then bytes 1..7 (index/sub fields are data here)."""
    data = data.ljust(7, b"\0")
    return (bytes([0x00, node_sel]) + bytes([0xE0, command]) + bytes([0xF0]) + data[:3]
            + data[3:7])


def nmt(cs: int, node: int) -> bytes:
    return bytes([0x02, 0xE0, cs, 0xF0, node])


def co_ticks(n: int, kind: int = 0) -> bytes:
    return bytes([0x07, n - 1, kind])


def co_frame(cob_id: int, data: bytes) -> bytes:
    return bytes([0x06]) + struct.pack("<H", cob_id) + bytes([len(data)]) + data.ljust(8, b"\0")


def canopen_seeds() -> dict[str, bytes]:
    seeds: dict[str, bytes] = {}
    three = b"\x02"
    seeds["upload-every-object"] = b"\x00" + b"".join(
        sdo(0, 0x40, i, s) for i, s in od_objects())
    seeds["upload-device-name-segmented"] = b"\x00" + sdo(0, 0x40, 0x1008, 0) + b"".join(
        sdo_segment(0, 0x60 | (0x10 * (k & 1))) for k in range(4))
    seeds["upload-segment-toggle-wrong"] = b"\x00" + sdo(0, 0x40, 0x1008, 0) + sdo_segment(0, 0x70)
    seeds["download-expedited"] = b"\x00" + (
        sdo(0, 0x2B, 0x1017, 0, struct.pack("<HH", 50, 0))
        + sdo(0, 0x23, 0x607A, 0, struct.pack("<i", 1000))
        + sdo(0, 0x2F, 0x6060, 0, b"\x03\0\0\0") + sdo(0, 0x22, 0x6081, 0, struct.pack("<I", 500)))
    seeds["download-segmented"] = b"\x00" + (
        sdo(0, 0x21, 0x1017, 0, struct.pack("<I", 2))
        + sdo_segment(0, 0x0B, struct.pack("<H", 200)))
    seeds["download-segmented-too-long"] = b"\x00" + (
        sdo(0, 0x21, 0x1800, 1, struct.pack("<I", 4)) + sdo_segment(0, 0x00, b"\x81\x01\0\0\0\0\0")
        + sdo_segment(0, 0x11, b"\0\0\0\0\0\0\0"))
    seeds["download-read-only"] = b"\x00" + sdo(0, 0x2B, 0x6041, 0, b"\x0f\0\0\0")
    seeds["download-wrong-size"] = b"\x00" + sdo(0, 0x2F, 0x607A, 0)
    seeds["no-object"] = b"\x00" + sdo(0, 0x40, 0x2345, 0) + sdo(0, 0x40, 0x1018, 9)
    seeds["block-transfer"] = b"\x00" + sdo(0, 0xC0, 0x1008, 0) + sdo(0, 0xA0, 0x1008, 0)
    seeds["client-abort"] = b"\x00" + sdo(0, 0x40, 0x1008, 0) + sdo(0, 0x80, 0x1008, 0)
    power_up = b"".join(sdo(0, 0x2B, 0x6040, 0, struct.pack("<HH", cw, 0)) for cw in (6, 7, 15))
    seeds["cia402-power-up-move"] = b"\x00" + power_up + (
        sdo(0, 0x23, 0x607A, 0, struct.pack("<i", 5000))
        + sdo(0, 0x2B, 0x6040, 0, struct.pack("<HH", 0x1F, 0)) + co_ticks(200)
        + bytes([0x0F, 0, 60]) + co_ticks(200))
    seeds["cia402-fault-reset"] = b"\x00" + power_up + sdo(0, 0x2B, 0x6040, 0, b"\x80\0\0\0")
    seeds["pdo-sync"] = b"\x00" + power_up + nmt(0x01, 0) + (
        bytes([0x04, 0]) + bytes([6]) + struct.pack("<Hi", 0x1F, 3000) + b"\0\0"
        + bytes([0x03, 1, 0, 0]) + co_ticks(50) + bytes([0x03, 0, 0, 0]))
    seeds["rpdo2-velocity"] = b"\x00" + (
        sdo(0, 0x2F, 0x6060, 0, b"\x03\0\0\0") + sdo(0, 0x23, 0x1401, 1, struct.pack("<I", 0x301))
        + power_up + nmt(0x01, 1) + bytes([0x0C, 0, 6]) + struct.pack("<Hi", 0x0F, 800) + b"\0\0"
        + co_ticks(100))
    seeds["tpdo-config"] = b"\x00" + (
        sdo(0, 0x23, 0x1800, 1, struct.pack("<I", 0x80000181))
        + sdo(0, 0x2F, 0x1800, 2, b"\x01\0\0\0") + sdo(0, 0x23, 0x1800, 1, struct.pack("<I", 0x181))
        + nmt(0x01, 0) + b"".join(bytes([0x03, 0, 0, 0]) for _ in range(3)) + co_ticks(30))
    seeds["heartbeat-consumer"] = three + (
        sdo(0, 0x23, 0x1016, 1, struct.pack("<I", (2 << 16) | 50))
        + sdo(0, 0x23, 0x1016, 2, struct.pack("<I", (2 << 16) | 60))
        + power_up + bytes([0x05, 2, 0x05]) + co_ticks(100) + bytes([0x05, 2, 0x05]))
    seeds["heartbeat-producer"] = three + sdo(1, 0x2B, 0x1017, 0, b"\x0a\0\0\0") + co_ticks(50)
    seeds["nmt-every-command"] = three + b"".join(
        nmt(cs, node) for cs in (0x01, 0x02, 0x80, 0x81, 0x82) for node in (0, 1, 2, 3))
    seeds["stopped-node"] = b"\x00" + nmt(0x02, 1) + sdo(0, 0x40, 0x1000, 0) + nmt(0x01, 1)
    seeds["reset-node-under-motion"] = b"\x00" + power_up + co_ticks(10) + nmt(0x81, 1)
    seeds["short-frames"] = b"\x00" + b"".join(
        co_frame(cob, b"\x01" * n) for cob in (0x181, 0x201, 0x080, 0x701) for n in (0, 1, 3, 8))
    return seeds


# -- fuzz_status_parser.py's input (its decode()) -------------------------------------------------
def parser_input(garbage: bytes, dxl_id: int, error: int, params: bytes,
                 sizes: list[int]) -> bytes:
    return (bytes([dxl_id, error]) + struct.pack("<H", len(params)) + params
            + bytes([len(sizes)]) + bytes(s - 1 for s in sizes) + garbage)


def status_parser_seeds() -> dict[str, bytes]:
    header = b"\xff\xff\xfd\x00"
    return {
        "clean": parser_input(b"", 1, 0, b"", []),
        "read-reply": parser_input(b"", 3, 0, struct.pack("<i", -4096), [1, 2, 3]),
        "stuffed": parser_input(b"", 2, 0x80, b"\xff\xff\xfd\x01", [5]),
        "garbage-before": parser_input(b"\x00\x13\xff\xff\xfd", 1, 4, b"", [2, 2]),
        "false-header": parser_input(header + b"\x01\xff\x03\x55", 1, 0, b"\x01", [8] * 4),
        "bad-crc-before": parser_input(header + b"\x01\x04\x00\x55\x00\x00\x00", 1, 0, b"", []),
        "instruction-echo": parser_input(
            bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E"), 1, 0, b"BH\x01", [10]),
        "long-params": parser_input(b"", 252, 0, bytes(range(256)) + b"\xff\xff\xfd" * 10, []),
    }


def main() -> None:
    for name, seeds in (("dxl", dxl_seeds()), ("canopen", canopen_seeds()),
                        ("status_parser", status_parser_seeds())):
        folder = CORPUS / name
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.iterdir():
            old.unlink()
        for seed, data in seeds.items():
            (folder / seed).write_bytes(data)
        print(f"{folder.relative_to(ROOT)}: {len(seeds)} seeds")


if __name__ == "__main__":
    main()
