"""The host's packets are byte-identical to dynamixel_sdk's for the same operations.

The SDK writes through a PortHandler whose serial port is replaced by a recorder; it never gets an
answer (its reply wait times out at once), which does not change what it sends."""

import pytest
from host_fakes import ScriptedTransport

dxl = pytest.importorskip("dynamixel_sdk")

from host.dynamixel import protocol as p  # noqa: E402
from host.dynamixel.client import DynamixelClient  # noqa: E402


class RecordingPort(dxl.PortHandler):
    def __init__(self):
        super().__init__("recording")
        self.is_open = True
        self.baudrate = 1_000_000
        self.tx_time_per_byte = 0.01
        self.written: list[bytes] = []

    def writePort(self, packet):
        self.written.append(bytes(packet))
        return len(packet)

    def readPort(self, length):
        return b""

    def clearPort(self):
        pass

    def getBytesAvailable(self):
        return 0

    def isPacketTimeout(self):
        return True


def sdk_bytes(op) -> list[bytes]:
    port = RecordingPort()
    op(port, dxl.PacketHandler(2.0))
    return port.written


def host_bytes(op) -> list[bytes]:
    transport = ScriptedTransport()
    client = DynamixelClient(transport, reply_timeout_s=0.0, retries=0)  # (one packet each)
    try:
        op(client)
    except Exception:  # no answer comes; only the bytes sent matter here
        pass
    return transport.written


def _sync_write(port, ph):
    group = dxl.GroupSyncWrite(port, ph, 116, 4)
    for i, v in ((1, 2048), (2, -512), (3, 0x00FDFFFF)):
        group.addParam(i, list(v.to_bytes(4, "little", signed=True)))
    group.txPacket()


def _sync_read(port, ph):
    group = dxl.GroupSyncRead(port, ph, 132, 4)
    for i in (1, 2, 3):
        group.addParam(i)
    group.txPacket()


def _bulk_read(port, ph):
    group = dxl.GroupBulkRead(port, ph)
    group.addParam(1, 132, 4)
    group.addParam(2, 122, 14)
    group.txPacket()


def _bulk_write(port, ph):
    group = dxl.GroupBulkWrite(port, ph)
    group.addParam(1, 116, 4, [0x00, 0x08, 0x00, 0x00])
    group.addParam(3, 64, 1, [1])
    group.txPacket()


def _s32(v):
    return v.to_bytes(4, "little", signed=True)


CASES = {
    "ping": (lambda port, ph: ph.ping(port, 1), lambda c: c.ping(1)),
    "broadcast ping": (lambda port, ph: ph.broadcastPing(port), lambda c: c.scan(0.0)),
    "read": (lambda port, ph: ph.read4ByteTxRx(port, 2, 132), lambda c: c.read(2, 132, 4)),
    "write 4": (
        lambda port, ph: ph.write4ByteTxRx(port, 1, 116, 512),
        lambda c: c.write_item(1, "goal_position", 512),
    ),
    "write 1": (
        lambda port, ph: ph.write1ByteTxRx(port, 3, 64, 1),
        lambda c: c.write_item(3, "torque_enable", 1),
    ),
    "write stuffed": (  # FF FF FD in the data must be stuffed identically
        lambda port, ph: ph.writeTxRx(port, 1, 116, 4, [0xFF, 0xFF, 0xFD, 0x00]),
        lambda c: c.write(1, 116, bytes([0xFF, 0xFF, 0xFD, 0x00])),
    ),
    "reg_write": (
        lambda port, ph: ph.regWriteTxRx(port, 1, 116, 4, list(_s32(-100))),
        lambda c: c.reg_write(1, 116, _s32(-100)),
    ),
    "action": (lambda port, ph: ph.action(port, 254), lambda c: c.action()),
    "reboot": (lambda port, ph: ph.reboot(port, 2), lambda c: c.reboot(2)),
    "factory reset": (
        lambda port, ph: ph.factoryReset(port, 1, 0x02),
        lambda c: c.factory_reset(1, 0x02),
    ),
    "sync write": (
        _sync_write,
        lambda c: c.sync_write_item("goal_position", {1: 2048, 2: -512, 3: 0x00FDFFFF}),
    ),
    "sync read": (_sync_read, lambda c: c.sync_read_item([1, 2, 3], "present_position")),
    "bulk read": (_bulk_read, lambda c: c.bulk_read([(1, 132, 4), (2, 122, 14)])),
    "bulk write": (
        _bulk_write,
        lambda c: c.bulk_write([(1, 116, bytes([0, 8, 0, 0])), (3, 64, b"\x01")]),
    ),
}


# dynamixel_sdk 4.1.0's Protocol2PacketHandler.txPacket calls addStuffing(txpacket) and drops its
# return value; when stuffing lengthens the packet, addStuffing builds a new list, so the SDK sends
# FF FF FD unstuffed. The host follows the e-manual; for these cases it must equal the SDK's packet
# put through the SDK's own addStuffing (and CRC) -- or the SDK's bytes, should the SDK be fixed.
NEEDS_STUFFING = {"write stuffed", "sync write"}


def sdk_stuffed(packet: bytes) -> bytes:
    ph = dxl.Protocol2PacketHandler()
    out = ph.addStuffing(list(packet))
    crc = ph.updateCRC(0, out, len(out) - 2)
    return bytes(out[:-2] + [crc & 0xFF, crc >> 8])


@pytest.mark.parametrize("name", CASES)
def test_packets_are_byte_identical_to_dynamixel_sdk(name):
    sdk_op, host_op = CASES[name]
    sdk = sdk_bytes(sdk_op)
    assert sdk, "the SDK sent nothing"
    host = host_bytes(host_op)
    if name in NEEDS_STUFFING:
        assert host in ([sdk_stuffed(b) for b in sdk], sdk)
    else:
        assert host == sdk


def test_sdk_parses_the_hosts_status_packets():
    # the other direction: a status built by the host codec passes the SDK's CRC and unstuffing
    status = list(p.build_status(1, 0, bytes([0xFF, 0xFF, 0xFD, 0x07])))
    ph = dxl.Protocol2PacketHandler()
    assert ph.updateCRC(0, status, len(status) - 2) == status[-2] | status[-1] << 8
    assert ph.removeStuffing(status)[9:13] == [0xFF, 0xFF, 0xFD, 0x07]
