"""host.dynamixel._codec (host/csrc/dxl_codec.c) against its pure-Python reference in
host/dynamixel/protocol.py, and the client's C fast paths against what the Python paths do.

Streams are drawn with FF FF FD patterns in parameters (stuffing), garbage, false headers, bad
CRCs, instruction packets and statuses of other IDs interleaved, and fed in random pieces."""

import dataclasses
import subprocess
import sys
from types import SimpleNamespace

import pytest
from host_fakes import ScriptedTransport
from hypothesis import example, given
from hypothesis import strategies as st

from host import control_table as ct
from host import errors
from host.dynamixel import client as client_module
from host.dynamixel import protocol as p
from host.dynamixel.client import DynamixelClient

# /work/shared/reference/dynamixel-protocol-2.md, "Test vectors (e-manual)": CRC_L CRC_H last
EMANUAL_PACKETS = [
    "FF FF FD 00 01 03 00 01 19 4E",
    "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D",
    "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15",
    "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89",
    "FF FF FD 00 01 04 00 55 00 A1 0C",
]

PATTERN = b"\xff\xff\xfd"
# bytes that make stuffing and false headers likely: the header's and the pattern's own
patterned = st.lists(
    st.one_of(st.sampled_from([PATTERN, b"\xff", b"\xfd", b"\x00", b"\xff\xff\xfd\x00"]),
              st.binary(max_size=4)),
    max_size=12,
).map(b"".join)


@pytest.mark.parametrize("hexes", EMANUAL_PACKETS)
def test_crc_of_the_emanual_packets_is_the_firmwares(hexes):
    packet = bytes.fromhex(hexes)
    assert p.crc16(packet[:-2]) == packet[-2] | packet[-1] << 8
    # a register continued over a split is the register over the whole
    assert p.crc16(packet[5:-2], p.crc16(packet[:5])) == p.crc16(packet[:-2])


def test_crc_register_and_arguments_are_checked():
    with pytest.raises(ValueError, match="0..0xFFFF"):
        p.crc16(b"x", 0x10000)
    with pytest.raises(TypeError):
        p.crc16("text")


@given(patterned, st.binary(min_size=2, max_size=2))
def test_stuff_and_unstuff_match_the_reference(body, before):
    assert p.stuff(body, before) == p.reference_stuff(body, before)
    assert p.unstuff(body) == p.reference_unstuff(body)
    assert p.unstuff(p.stuff(body, before)) == body


@given(st.integers(0, p.BROADCAST_ID), st.integers(0, 255), patterned)
@example(1, p.WRITE, bytes([0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00]))
@example(p.BROADCAST_ID, 0xFD, b"")
def test_build_packet_matches_the_reference(dxl_id, instruction, params):
    assert p.build_packet(dxl_id, instruction, params) == p.reference_build_packet(
        dxl_id, instruction, params
    )


def test_build_packet_refuses_what_the_packet_cannot_carry():
    with pytest.raises(ValueError, match="Dynamixel ID 255 outside 0..254"):
        p.build_packet(255, p.PING)
    with pytest.raises(ValueError, match="instruction 256"):
        p.build_packet(1, 256)
    with pytest.raises(ValueError, match="LEN"):
        p.build_packet(1, p.WRITE, bytes(0xFFFD))
    with pytest.raises(TypeError):
        p.build_packet(1.0, p.PING)


def _corrupt(packet: bytes) -> bytes:
    bad = bytearray(packet)
    bad[-1] ^= 0x5A
    return bytes(bad)


# one piece of a line: a status (maybe stuffed), an instruction packet, garbage, a false header,
# a status with a bad CRC, or one cut short
pieces = st.one_of(
    st.builds(p.build_status, st.integers(0, p.MAX_ID), st.integers(0, 255), patterned),
    st.builds(p.build_packet, st.integers(0, p.BROADCAST_ID), st.integers(0, 0x54), patterned),
    st.binary(max_size=8),
    st.just(bytes.fromhex("FF FF FD 00 01 FF FF")),
    st.builds(_corrupt, st.builds(p.build_status, st.integers(0, 252), st.just(0), patterned)),
    st.builds(lambda s, k: s[:k], st.builds(p.build_status, st.just(1), st.just(0), patterned),
              st.integers(0, 12)),
)


def _split(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    return [data[a:b] for a, b in zip([0, *points], [*points, len(data)], strict=True)]


def _parser_state(parser):
    return parser.dropped, parser.crc_errors, len(parser), parser.needed()


@given(st.lists(pieces, max_size=10).map(b"".join), st.lists(st.integers(0, 400), max_size=8))
def test_parser_matches_the_reference_on_any_stream_split_anywhere(stream, cuts):
    fast, ref = p.StatusParser(), p.ReferenceStatusParser()
    for chunk in _split(stream, cuts):
        fast.feed(chunk)
        ref.feed(chunk)
        assert list(fast.packets()) == list(ref.packets())
        assert _parser_state(fast) == _parser_state(ref)
    fast.clear()
    assert len(fast) == 0 and fast.next() is None


def _reference_collect(ref, ids, k, length, signed, alerts, out):
    """collect() written with the reference parser: take, for each ID in turn, the status the
    buffer begins with while it is that ID's, without an error and of `length` params."""
    while k < len(ids):
        buf = bytes(ref.buf)
        if not buf.startswith(p.HEADER) or len(buf) < 7:
            break
        total = 7 + (buf[5] | buf[6] << 8)
        probe = p.ReferenceStatusParser()
        probe.feed(buf[:total])
        status = probe.next()
        if (status is None or probe.dropped or len(probe) or status.id != ids[k]
                or status.code or len(status.params) != length):
            break
        assert ref.next() == status
        alerts[status.id] = status.alert
        out[status.id] = (status.params if signed is None
                          else int.from_bytes(status.params, "little", signed=signed))
        k += 1
    return k


answers = st.one_of(
    st.builds(lambda i, e, v: p.build_status(i, e, v), st.integers(1, 4), st.sampled_from(
        [0, 0, 0, 0x80, 0x01, 0x84]), st.sampled_from(
        [b"\x00\x00\x00\x00", b"\xff\xff\xfd\x00", b"\xfd\xff\xff\xfd", b"\x01\x02"])),
    pieces,
)


@given(st.lists(answers, max_size=8).map(b"".join), st.lists(st.integers(0, 300), max_size=4),
       st.sampled_from([None, True, False]))
@example(p.build_status(1, 0, b"\xff\xff\xfd\x80") + p.build_status(2, 0x80, bytes(4)), [], True)
def test_collect_takes_what_the_reference_loop_takes(stream, cuts, signed):
    ids = (1, 2, 3)
    fast, ref = p.StatusParser(), p.ReferenceStatusParser()
    fast_alerts, ref_alerts, fast_out, ref_out = {}, {}, {}, {}
    k = 0
    for chunk in _split(stream, cuts):
        fast.feed(chunk)
        ref.feed(chunk)
        taken = fast.collect(ids, k, 4, signed, fast_alerts, fast_out)
        assert taken == _reference_collect(ref, ids, k, 4, signed, ref_alerts, ref_out)
        k = taken
        assert (fast_out, fast_alerts) == (ref_out, ref_alerts)
        assert _parser_state(fast) == _parser_state(ref)
    assert list(fast.packets()) == list(ref.packets())  # what collect left, left as it was


@given(st.sampled_from([ct.GOAL_POSITION, ct.GOAL_PWM, ct.LED, ct.PROFILE_VELOCITY]),
       st.dictionaries(st.integers(0, 255), st.integers(-(2**31), 2**32), max_size=5),
       st.data())
def test_sync_write_packet_is_the_checked_and_encoded_python_packet(item, values, data):
    in_range = {i: max(item.min, min(item.max, v)) for i, v in values.items()}
    if values and data.draw(st.booleans()):  # make one out of range, or a float, or a bool
        i = data.draw(st.sampled_from(sorted(values)))
        in_range[i] = data.draw(st.sampled_from([item.max + 1, item.min - 1, 1.0, True]))
    fast = p.sync_write_packet(item.address, item.size, item.signed, item.min, item.max,
                               in_range)
    slow_ok = all(type(v) is int and item.min <= v <= item.max for v in in_range.values())
    if not slow_ok:
        assert fast is None  # the client then checks (and raises) in Python
        return
    params = bytes([item.address & 0xFF, item.address >> 8, item.size, 0]) + b"".join(
        bytes([i]) + item.encode(v) for i, v in in_range.items()
    )
    assert fast == p.reference_build_packet(p.BROADCAST_ID, p.SYNC_WRITE, params)


def test_sync_write_packet_leaves_unusual_ids_and_mappings_to_python():
    it = ct.GOAL_POSITION
    args = (it.address, it.size, it.signed, it.min, it.max)
    assert p.sync_write_packet(*args, {256: 0}) is None
    assert p.sync_write_packet(*args, {-1: 0}) is None
    assert p.sync_write_packet(*args, {"1": 0}) is None
    assert p.sync_write_packet(*args, dict.fromkeys(range(3), 0).items()) is None


# -- the client over the C paths -----------------------------------------------------------------


class ChunkedTransport(ScriptedTransport):
    """A ScriptedTransport whose reads return at most `chunk` bytes: a slow line."""

    def __init__(self, answers, chunk: int):
        super().__init__(answers)
        self.chunk = chunk

    def read(self, n: int) -> bytes:
        return super().read(min(n, self.chunk))


def _positions(values: dict[int, int]) -> bytes:
    return b"".join(p.build_status(i, 0, ct.PRESENT_POSITION.encode(v)) for i, v in values.items())


@given(st.binary(max_size=30), st.integers(1, 50),
       st.dictionaries(st.integers(1, 6), st.integers(-(2**31), 2**31 - 1), min_size=1,
                       max_size=4))
def test_sync_read_item_finds_every_answer_behind_garbage_on_a_slow_line(garbage, chunk, values):
    late = p.build_status(9, 0, bytes(4))  # an answer to an earlier request, then garbage
    transport = ChunkedTransport([late + garbage + _positions(values)], chunk)
    client = DynamixelClient(transport, reply_timeout_s=0.05)
    assert client.sync_read_item(list(values), "present_position") == values
    assert all(client.alerts[i] is False for i in values)


WIDE = dataclasses.replace(ct.PRESENT_POSITION, name="wide", size=10)  # wider than a C int64


@given(st.sampled_from([ct.PRESENT_POSITION, ct.PRESENT_PWM, ct.MOVING, ct.MODEL_NUMBER, WIDE]),
       st.lists(st.binary(min_size=10, max_size=10), min_size=1, max_size=3))
def test_sync_read_item_decodes_as_the_item_does(item, raws):
    raws = [r[: item.size] for r in raws]
    ids = list(range(1, len(raws) + 1))
    client = DynamixelClient(ScriptedTransport([b"".join(
        p.build_status(i, 0, r) for i, r in zip(ids, raws, strict=True))]))
    assert client.sync_read_item(ids, item) == {
        i: item.decode(r) for i, r in zip(ids, raws, strict=True)}


@pytest.mark.parametrize("bad", [1, 2, 3])
def test_sync_read_raises_the_error_of_the_id_that_reports_it(bad):
    statuses = [
        p.build_status(i, 0x80 | errors.DataRangeError.code if i == bad else 0x80, bytes(4))
        for i in (1, 2, 3)
    ]
    client = DynamixelClient(ScriptedTransport([b"".join(statuses)]))
    with pytest.raises(errors.DataRangeError) as info:
        client.sync_read_item([1, 2, 3], ct.PRESENT_POSITION)
    assert info.value.id == bad and info.value.instruction == "SYNC_READ"
    assert client.alerts == dict.fromkeys(range(1, bad + 1), True)  # up to the one that failed


def test_sync_read_of_a_short_answer_is_corrupt():
    answer = p.build_status(1, 0, bytes(4)) + p.build_status(2, 0, bytes(2))
    client = DynamixelClient(ScriptedTransport([answer]))
    with pytest.raises(errors.CorruptResponse, match="ID 2: SYNC_READ returned 2 bytes"):
        client.sync_read([1, 2], 132, 4)


def test_sync_read_of_a_corrupted_answer_is_corrupt_not_silent():
    answer = p.build_status(1, 0, bytes(4)) + _corrupt(p.build_status(2, 0, bytes(4)))
    client = DynamixelClient(ScriptedTransport([answer]), reply_timeout_s=0.02)
    with pytest.raises(errors.CorruptResponse, match="ID 2: SYNC_READ answer was corrupted"):
        client.sync_read_item([1, 2], ct.PRESENT_POSITION)


def test_sync_read_request_is_reused_and_stays_right_per_ids_and_item():
    transport = ScriptedTransport([_positions({1: 5, 2: 6})] * 2 + [_positions({2: 7})])
    client = DynamixelClient(transport)
    assert client.sync_read_item([1, 2], "present_position") == {1: 5, 2: 6}
    assert client.sync_read_item((1, 2), "present_position") == {1: 5, 2: 6}
    assert client.sync_read([2], 132, 4) == {2: (7).to_bytes(4, "little")}
    first = p.build_packet(p.BROADCAST_ID, p.SYNC_READ, bytes([132, 0, 4, 0, 1, 2]))
    second = p.build_packet(p.BROADCAST_ID, p.SYNC_READ, bytes([132, 0, 4, 0, 2]))
    assert transport.written == [first, first, second]


def test_sync_write_item_checks_and_encodes_anything_the_fast_path_leaves():
    transport = ScriptedTransport()
    client = DynamixelClient(transport)
    client.sync_write_item("goal_position", {1: 2.0, 2: True, 3: -5})  # a float, a bool: Python's
    params = bytes([116, 0, 4, 0]) + b"".join(
        bytes([i]) + ct.GOAL_POSITION.encode(v) for i, v in ((1, 2), (2, 1), (3, -5))
    )
    assert transport.written == [p.build_packet(p.BROADCAST_ID, p.SYNC_WRITE, params)]
    with pytest.raises(errors.UsageError, match="integer in device units"):
        client.sync_write_item("goal_position", {1: 2.5})
    with pytest.raises(errors.ValueOutOfRange, match="goal_position"):
        client.sync_write_item("goal_position", {300: 0, 1: ct.GOAL_POSITION.max + 1})
    with pytest.raises(ValueError, match="range"):
        client.sync_write_item("goal_position", {300: 0})
    assert len(transport.written) == 1


def test_garbage_before_a_missing_answer_makes_it_corrupt():
    # the bytes are lost while the client waits for ID 1: a corrupted answer, not a silent one
    client = DynamixelClient(ScriptedTransport([b"\x01\x02\x03" + bytes(12)]),
                             reply_timeout_s=0.02)
    with pytest.raises(errors.CorruptResponse, match="ID 1: PING answer was corrupted"):
        client.ping(1)


# -- batch(): the same packets in one write ------------------------------------------------------


def test_batch_sends_a_cycle_in_one_write_of_the_same_bytes():
    goals = {1: 100, 2: -200}
    alone = ScriptedTransport([b"", _positions({1: 5, 2: 6})])
    DynamixelClient(alone).sync_write_item("goal_position", goals)
    DynamixelClient(alone).sync_read_item([1, 2], "present_position")
    batched = ScriptedTransport([_positions({1: 5, 2: 6})])
    client = DynamixelClient(batched)
    with client.batch():
        client.sync_write_item("goal_position", goals)
        assert batched.written == []  # held until an answer is awaited
        assert client.sync_read_item([1, 2], "present_position") == {1: 5, 2: 6}
    assert batched.written == [b"".join(alone.written)]


def test_batch_sends_what_it_holds_at_the_end_even_after_an_error():
    transport = ScriptedTransport()
    client = DynamixelClient(transport)
    with pytest.raises(errors.ValueOutOfRange), client.batch():
        client.sync_write_item("goal_position", {1: 0})
        with client.batch():  # nested: the outer block sends
            client.action()
        client.write_item(1, "torque_enable", 2)  # refused before it is held
    assert transport.written == [
        p.build_packet(p.BROADCAST_ID, p.SYNC_WRITE, bytes([116, 0, 4, 0, 1, 0, 0, 0, 0]))
        + p.build_packet(p.BROADCAST_ID, p.ACTION)
    ]
    client.action()  # after the block, each call writes again
    assert len(transport.written) == 2


def test_scan_in_a_batch_sends_its_ping_before_listening():
    transport = ScriptedTransport([p.build_status(2, 0, b"\x42\x48\x01")])
    client = DynamixelClient(transport)
    with client.batch():
        assert [i.id for i in client.scan(0.01)] == [2]
    assert transport.written == [p.build_packet(p.BROADCAST_ID, p.PING)]


class ClockedTransport(ScriptedTransport):
    """A ScriptedTransport that, like a port, waits its timeout out when it has fewer bytes than
    asked for: on a clock of its own (`now_s`), which the client's clock reads too."""

    def __init__(self, answers=()):
        super().__init__(answers)
        self.now_s = 0.0

    def read(self, n: int) -> bytes:
        if len(self.input) < n:
            self.now_s += self.timeout_s
        return super().read(n)


@pytest.mark.parametrize(("answers", "error"), [
    ([], "no answer from ID 1"),  # nobody answers: one reply timeout
    ([_positions({1: 5})], "no answer from ID 2"),  # the short read's timeout, then ID 2's wait
    ([b"\x01\x02\x03"], "ID 1: SYNC_READ answer was corrupted"),  # garbage only: the same
])
def test_sync_read_gives_up_after_one_timeout_when_silent_two_when_partial(monkeypatch, answers,
                                                                          error):
    transport = ClockedTransport(answers)
    monkeypatch.setattr(client_module, "time", SimpleNamespace(monotonic=lambda: transport.now_s))
    client = DynamixelClient(transport, reply_timeout_s=0.05, retries=0)  # (one try's cost)
    with pytest.raises((errors.NoResponse, errors.CorruptResponse), match=error):
        client.sync_read_item([1, 2], "present_position")
    assert transport.now_s == pytest.approx(0.05 * (1 + bool(answers)))


def test_without_the_built_codec_the_import_says_how_to_build_it():
    code = ("import sys; sys.modules['host.dynamixel._codec'] = None\n"
            "try:\n    import host.dynamixel.protocol\n"
            "except ImportError as exc:\n    print(exc)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert "host.dynamixel._codec" in out and "pip install -e ." in out
