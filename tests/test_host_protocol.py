"""Dynamixel 2.0 codec and client: e-manual vectors, stuffing, resync, error decoding."""

import pytest
from host_fakes import ScriptedTransport
from hypothesis import given
from hypothesis import strategies as st

from host import errors
from host.client import PingInfo, resolve_item
from host.dynamixel import protocol as p
from host.dynamixel.client import DynamixelClient

# e-manual test vectors (/work/shared/reference/dynamixel-protocol-2.md)
VECTORS = [
    ((1, p.PING, b""), "FF FF FD 00 01 03 00 01 19 4E"),
    ((1, p.READ, bytes([0x84, 0, 4, 0])), "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"),
    ((1, p.WRITE, bytes([0x74, 0, 0, 2, 0, 0])), "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"),
    ((1, p.STATUS, bytes([0, 6, 4, 0x26])), "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"),
    ((1, p.STATUS, bytes([0])), "FF FF FD 00 01 04 00 55 00 A1 0C"),
]


@pytest.mark.parametrize("args,expected", VECTORS)
def test_packets_match_emanual_vectors(args, expected):
    packet = p.build_packet(*args)
    assert packet == bytes.fromhex(expected)
    assert p.crc16(packet[:-2]) == packet[-2] | packet[-1] << 8


def test_crc_is_msb_first_poly_8005():
    # CRC-16/BUYPASS check value over "123456789"
    assert p.crc16(b"123456789") == 0xFEE8


def _crc16_bitwise(data: bytes, crc: int = 0) -> int:
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


@given(st.binary(max_size=300), st.integers(0, 0xFFFF))
def test_crc_two_bytes_a_step_is_the_bitwise_crc(data, start):
    # odd and even lengths, a running register, and the parser's bytearray slices
    assert p.crc16(data, start) == _crc16_bitwise(data, start)
    assert p.crc16(bytearray(data)) == _crc16_bitwise(data)


def test_stuffing_inserts_fd_and_counts_it_in_len():
    params = bytes([0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00])
    packet = p.build_packet(1, p.WRITE, params)
    assert packet[7:-2] == bytes([p.WRITE, 0x74, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x00])
    assert packet[5] | packet[6] << 8 == len(params) + 1 + 3
    assert p.crc16(packet[:-2]) == packet[-2] | packet[-1] << 8


def test_stuffing_matches_on_unstuffed_bytes():
    body = bytes([0xFF, 0xFF, 0xFD, 0xFF, 0xFF, 0xFD])
    assert p.stuff(body) == bytes([0xFF, 0xFF, 0xFD, 0xFD, 0xFF, 0xFF, 0xFD, 0xFD])


@given(st.binary(max_size=64))
def test_unstuff_inverts_stuff(body):
    assert p.unstuff(p.stuff(body)) == body


@given(st.binary(max_size=40), st.integers(0, 252), st.integers(0, 255))
def test_parser_recovers_status_after_any_garbage(garbage, dxl_id, err):
    status = p.build_status(dxl_id, err, b"\xff\xff\xfd\x01\x02")
    parser = p.StatusParser()
    for b in garbage + status:  # byte by byte, as a slow line delivers it
        parser.feed(bytes([b]))
    found = list(parser.packets())
    assert found[-1] == p.Status(dxl_id, err, b"\xff\xff\xfd\x01\x02")


def test_parser_drops_bad_crc_and_resyncs():
    bad = bytearray(p.build_status(1, 0, b"\x01\x02"))
    bad[-1] ^= 0xFF
    good = p.build_status(2, 0, b"\x03")
    parser = p.StatusParser()
    parser.feed(bytes(bad) + good)
    assert list(parser.packets()) == [p.Status(2, 0, b"\x03")]
    assert parser.crc_errors == 1


def test_parser_skips_instruction_packets_and_false_headers():
    echo = p.build_packet(1, p.READ, bytes([0x84, 0, 4, 0]))
    false_header = bytes.fromhex("FF FF FD 00 01 FF FF")  # implausible length
    good = p.build_status(1, 0, b"\x10\x00\x00\x00")
    parser = p.StatusParser()
    parser.feed(echo + false_header + good)
    assert list(parser.packets()) == [p.Status(1, 0, b"\x10\x00\x00\x00")]


def test_parser_waits_for_the_rest_of_a_packet():
    good = p.build_status(3, 0, bytes(range(10)))
    parser = p.StatusParser()
    parser.feed(good[:9])
    assert parser.next() is None
    assert parser.needed() == len(good) - 9
    parser.feed(good[9:])
    assert parser.next().params == bytes(range(10))


@pytest.mark.parametrize("code", sorted(errors.DEVICE_ERRORS))
def test_error_status_raises_precise_exception(code):
    # (retries=0: a CRC Error status is sent again by default, test_crc_error_status_is_resent)
    client = DynamixelClient(ScriptedTransport([p.build_status(1, code | 0x80)]), retries=0)
    with pytest.raises(errors.DEVICE_ERRORS[code]) as info:
        client.write_item(1, "goal_position", 10)
    assert info.value.id == 1 and info.value.instruction == "WRITE" and info.value.alert
    assert isinstance(info.value, errors.DeviceError)


def test_alert_without_error_is_recorded_not_raised():
    client = DynamixelClient(ScriptedTransport([p.build_status(2, 0x80, b"\x05\x00\x00\x00")]))
    assert client.read_item(2, "present_position") == 5
    assert client.alerts[2] is True


def test_no_answer_raises_no_response():
    client = DynamixelClient(ScriptedTransport(), reply_timeout_s=0.02)
    with pytest.raises(errors.NoResponse, match="no answer from ID 7 to PING"):
        client.ping(7)


def test_garbled_answer_raises_corrupt_response():
    bad = bytearray(p.build_status(1, 0, b"\x06\x04\x26"))
    bad[-2] ^= 1
    client = DynamixelClient(ScriptedTransport([bytes(bad)]), reply_timeout_s=0.02)
    with pytest.raises(errors.CorruptResponse):
        client.ping(1)


def test_stale_bytes_are_flushed_before_the_next_request():
    bad = p.build_status(1, 4)
    transport = ScriptedTransport([bad, p.build_status(1, 0, b"\x06\x04\x26")])
    client = DynamixelClient(transport)
    with pytest.raises(errors.DataRangeError):
        client.write_item(1, "goal_position", 1)
    assert client.ping(1) == PingInfo(1, 0x0406, 0x26)
    assert transport.resets == 1


def test_sync_read_collects_answers_in_order_and_decodes_signed():
    answers = p.build_status(1, 0, (-5).to_bytes(4, "little", signed=True)) + p.build_status(
        2, 0, (70000).to_bytes(4, "little")
    )
    transport = ScriptedTransport([answers])
    client = DynamixelClient(transport)
    assert client.sync_read_item([1, 2], "present_position") == {1: -5, 2: 70000}
    assert transport.written[0] == p.build_packet(
        p.BROADCAST_ID, p.SYNC_READ, bytes([132, 0, 4, 0, 1, 2])
    )


def test_sync_read_names_the_silent_id():
    transport = ScriptedTransport([p.build_status(1, 0, b"\x00\x00\x00\x00")])
    client = DynamixelClient(transport, reply_timeout_s=0.02)
    with pytest.raises(errors.NoResponse, match="ID 2 to SYNC_READ"):
        client.sync_read_item([1, 2], "present_position")


def test_scan_returns_every_answer_sorted():
    answers = p.build_status(3, 0, b"\x42\x48\x01") + p.build_status(1, 0, b"\x42\x48\x01")
    client = DynamixelClient(ScriptedTransport([answers]))
    assert [i.id for i in client.scan(0.01)] == [1, 3]
    assert client.scan(0.01) == []


def test_write_item_refuses_values_outside_the_item_range_before_sending():
    transport = ScriptedTransport()
    client = DynamixelClient(transport)
    with pytest.raises(errors.ValueOutOfRange, match=r"torque_enable = 2 .*\[0, 1\]"):
        client.write_item(1, "torque_enable", 2)
    assert transport.written == []


def test_item_names_are_forgiving_but_unknown_ones_are_errors():
    assert resolve_item("Goal Position") is resolve_item("GOAL_POSITION")
    assert resolve_item("goal-position").address == 116
    with pytest.raises(errors.UnknownItem, match="goal_postion"):
        resolve_item("goal_postion")


def test_alert_bit_makes_read_state_fetch_the_hardware_error():
    from host.dynamixel.device import _STATE_LEN, DynamixelDevice

    ping = p.build_status(1, 0, b"\x42\x48\x01") + p.build_status(2, 0, b"\x42\x48\x01")
    block = bytes(_STATE_LEN)
    sync = p.build_status(1, 0, block) + p.build_status(2, 0x80, block)
    hw = p.build_status(2, 0x80, bytes([0x20]))  # overload
    transport = ScriptedTransport([ping, sync, hw])
    dev = DynamixelDevice(DynamixelClient(transport))
    states = dev.read_state()
    assert states[1].hardware_error == 0 and states[2].hardware_error == 0x20
    assert errors.decode_hardware_error(states[2].hardware_error) == ["overload"]
    assert transport.written[-1] == p.build_packet(2, p.READ, bytes([70, 0, 1, 0]))
