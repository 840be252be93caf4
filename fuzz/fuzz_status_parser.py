"""The host's status decoder (host/dynamixel/protocol.py: StatusParser, unstuff) under atheris.

    python fuzz/fuzz_status_parser.py -max_total_time=60 CORPUS_DIR    # libFuzzer's flags
    python fuzz/fuzz_status_parser.py FILE...                          # replay inputs

An input is garbage, then one valid status packet (ID, error, parameters from the input, built with
host's build_status, stuffed where its parameters need it), then zeros enough to complete any false
header in the garbage, fed to a StatusParser in chunks whose sizes the input also picks.
Invariants (a broken one raises, which atheris reports with the input):
  - feeding never raises, and needed() asks for at least one byte;
  - every status yielded is a substring of the input, in order and without overlap: a header, its
    ID, a LEN inside the stream, a CRC-16 that checks (tests/dxl_wire.py's, bit by bit, not the
    parser's tables), INST 0x55, and the parser's error and parameters are that packet's body
    destuffed (here, independently of protocol.unstuff);
  - it resynchronises: the valid packet after the garbage is yielded, unless a packet with a
    valid CRC that the garbage began reaches into it (a status or an instruction packet the
    parser takes whole);
  - chunking does not matter: the statuses are the same when the stream is fed at once.
check_stream() is the oracle; tests/test_fuzz_regressions.py replays fuzz/regressions/status_parser/
through it (and hypothesis drives it when atheris is not installed).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from dxl_wire import crc16  # noqa: E402  (the e-manual's CRC, bit by bit, apart from host/)

HEADER = b"\xff\xff\xfd\x00"
PAD = 1024 + 16  # protocol.MAX_STATUS_LEN and a header: any LEN the parser waits for is reached


def destuff(body: bytes) -> bytes:
    """The e-manual's byte stuffing undone: FF FF FD FD -> FF FF FD."""
    out = bytearray()
    skip = False
    for i, b in enumerate(body):
        if skip:
            skip = False
            continue
        out.append(b)
        if out[-3:] == b"\xff\xff\xfd" and i + 1 < len(body) and body[i + 1] == 0xFD:
            skip = True
    return bytes(out)


def packet_at(stream: bytes, pos: int) -> tuple[int, int, int, bytes] | None:
    """The packet starting at pos if it is one with a valid CRC: (end, id, inst, body)."""
    if stream[pos:pos + 4] != HEADER or pos + 7 > len(stream):
        return None
    length = stream[pos + 5] | stream[pos + 6] << 8
    end = pos + 7 + length
    if length < 3 or end > len(stream):
        return None
    if crc16(stream[pos:end - 2]) != (stream[end - 2] | stream[end - 1] << 8):
        return None
    return end, stream[pos + 4], stream[pos + 7], stream[pos + 7:end - 2]


def spans_of(statuses, stream: bytes) -> list[tuple[int, int]]:
    """Where each yielded status lies in stream, in order and apart; AssertionError if one of them
    is no substring there."""
    spans = []
    at = 0
    for st in statuses:
        for pos in range(at, len(stream)):
            found = packet_at(stream, pos)
            if found is None or found[2] != 0x55 or len(found[3]) < 2:
                continue
            end, dxl_id, _, body = found
            plain = destuff(body)
            if dxl_id == st.id and plain[1] == st.error and plain[2:] == st.params:
                spans.append((pos, end))
                at = end
                break
        else:
            raise AssertionError(f"status {st} after byte {at} is no status packet of the input")
    return spans


def feed_chunks(stream: bytes, sizes: list[int]):
    """The statuses of stream fed to one StatusParser in chunks of sizes (the rest at once)."""
    from host.dynamixel.protocol import StatusParser

    parser = StatusParser()
    out = []
    at = 0
    for size in [*sizes, len(stream)]:
        parser.feed(stream[at:at + size])
        at += size
        out.extend(parser.packets())
        assert parser.needed() >= 1, parser.needed()
        if at >= len(stream):
            break
    return out


def check_stream(garbage: bytes, dxl_id: int, error: int, params: bytes,
                 sizes: list[int]) -> int:
    """The invariants above for one input; the statuses yielded."""
    from host.dynamixel.protocol import build_status

    packet = build_status(dxl_id, error, params)
    stream = garbage + packet + bytes(PAD)
    chunked = feed_chunks(stream, sizes)
    assert chunked == feed_chunks(stream, []), "chunking changed the statuses"
    spans = spans_of(chunked, stream)
    p0, p1 = len(garbage), len(garbage) + len(packet)
    swallowed = any((f := packet_at(stream, pos)) is not None and f[0] > p0
                    for pos in range(p0))
    assert swallowed or (p0, p1) in spans, (
        f"the valid packet at {p0}..{p1} was not found (statuses at {spans})")
    return len(chunked)


def decode(data: bytes) -> tuple[bytes, int, int, bytes, list[int]]:
    """An input as check_stream's arguments: ID (byte 0 mod 253), error (byte 1), the parameter
    count (bytes 2..3 mod 301) and the parameters, a chunk count (mod 17) and the chunk sizes
    (1..64), the rest garbage.  Plain bytes, so a kept input replays without atheris."""
    dxl_id = data[0] % 253 if data else 0
    error = data[1] if len(data) > 1 else 0
    n = int.from_bytes(data[2:4], "little") % 301
    params = data[4:4 + n]
    at = 4 + n
    count = data[at] % 17 if len(data) > at else 0
    sizes = [b % 64 + 1 for b in data[at + 1:at + 1 + count]]
    garbage = data[at + 1 + count:]
    return garbage, dxl_id, error, params, sizes


def one_input(data: bytes) -> None:
    check_stream(*decode(data))


def main() -> None:
    import atheris

    with atheris.instrument_imports(include=["host.dynamixel.protocol"]):
        import host.dynamixel.protocol  # noqa: F401
    atheris.Setup(sys.argv, one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
