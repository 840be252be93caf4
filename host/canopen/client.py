"""CANopen master for hilbridge's CiA 402 drives, on the `canopen` package: SDO access to items by
their Dynamixel names, the 402 state machine, profile position set-points.

    client = open_client("socketcand://127.0.0.1:29536/can0")
    client.ping(1)                               # PingInfo from the identity object 0x1018
    client.write_item(1, "torque_enable", 1)     # 402 state machine to OPERATION ENABLED
    client.read_item(1, "present_position")      # SDO upload of 0x6064

Axes are CANopen node IDs, the same numbers as the Dynamixel IDs of the serial face. Control-table
items keep their Dynamixel names; ITEM_OBJECTS maps each to its CiA 402 / CiA 301 object where
one exists, and an item without one raises UnsupportedOverCan. The units are the firmware's on
both faces (encoder counts at the motor shaft, counts/s, counts/s^2), so values pass unconverted,
except the currents: Goal Current (102) is 0x6071 target torque and Present Current (126) 0x6077
torque actual value, both in per mille of 0x6075 motor rated current, which the drive reports as
its Current Limit (38) in mA (docs/current-mode.md): the client converts, mA = per mille x 0x6075
/ 1000 rounded (3 mA steps at the factory 3000 mA), and refuses a goal beyond 0x6075 before
sending it, as the serial face's firmware does with a Data Limit Error (the drive would clamp
it, statusword bit 11).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import canopen
from canopen.objectdictionary import ODArray, ODRecord

from host import control_table as ct
from host import enums
from host.canopen.bus import CanTransport
from host.canopen.eds import EDS_PATH
from host.client import PingInfo, check_read_back, resolve_item
from host.device import MODE_NAMES
from host.errors import (
    AccessError,
    DataLengthError,
    DataLimitError,
    DeviceError,
    HilbridgeError,
    InstructionError,
    NoResponse,
    UsageError,
    ValueOutOfRange,
)
from host.items import Item


class _SdoFallbackFilter(logging.Filter):
    """canopen's BaseNode402 warns on every statusword/controlword access that is not set up as a
    PDO; this client reads them by SDO on purpose (a one-shot command does not pay for reading
    the PDO configuration), so that one warning is noise."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "fallback to SDO" not in record.getMessage()


logging.getLogger("canopen.profiles.p402").addFilter(_SdoFallbackFilter())

# controlword (0x6040) commands and bits, statusword (0x6041) bits -- CiA 402 tables 27/30
CW_ENABLE_OPERATION = 0x000F
CW_NEW_SET_POINT = 0x0010
SW_FAULT = 0x0008
SW_WARNING = 0x0080
SW_TARGET_REACHED = 0x0400
SW_SET_POINT_ACK = 0x1000
STATE_OPERATION_ENABLED = "OPERATION ENABLED"
STATE_SWITCH_ON_DISABLED = "SWITCH ON DISABLED"

# Operating Mode (11) <-> modes of operation (0x6060), firmware/core/enums.def: position <->
# profile position (1), velocity <-> profile velocity (3). Cyclic synchronous position (8) runs the
# axis in position mode too; extended position and PWM cannot be chosen through 0x6060.
MODE_TO_402 = enums.AXIS_MODE_CIA402
MODE_FROM_402 = enums.CIA402_AXIS_MODE


@dataclass(frozen=True)
class ItemObject:
    """Where a control-table item lives in the object dictionary."""

    index: int
    subindex: int = 0
    note: str = ""


ITEM_OBJECTS: dict[str, ItemObject] = {
    "model_number": ItemObject(0x1018, 2, "identity: product code"),
    "firmware_version": ItemObject(0x1018, 3, "identity: revision number"),
    "id": ItemObject(0x1018, 0, "read-only here: the node ID is the axis ID"),
    "operating_mode": ItemObject(0x6060, 0, "modes of operation, see MODE_TO_402"),
    "max_position_limit": ItemObject(0x607D, 2, "software position limit: max"),
    "min_position_limit": ItemObject(0x607D, 1, "software position limit: min"),
    "torque_enable": ItemObject(0x6041, 0, "402 state: 1 = OPERATION ENABLED"),
    "hardware_error_status": ItemObject(0x1001, 0, "error register (CiA 301 bits)"),
    "goal_velocity": ItemObject(0x60FF, 0, "target velocity"),
    "profile_acceleration": ItemObject(0x6083, 0, "profile acceleration"),
    "profile_velocity": ItemObject(0x6081, 0, "profile velocity"),
    "goal_position": ItemObject(0x607A, 0, "target position (+ new set-point handshake)"),
    "moving": ItemObject(0x6041, 0, "statusword: not target reached"),
    "present_velocity": ItemObject(0x606C, 0, "velocity actual value"),
    "present_position": ItemObject(0x6064, 0, "position actual value"),
    "goal_current": ItemObject(0x6071, 0, "target torque, per mille of 0x6075 (mA here)"),
    "present_current": ItemObject(0x6077, 0, "torque actual value, per mille of 0x6075 (mA here)"),
}
# the items in per mille of the rated current over CAN, mA on the serial face
PER_MILLE_ITEMS = frozenset({"goal_current", "present_current"})
RATED_CURRENT = 0x6075  # motor rated current, mA: the axis' Current Limit


class UnsupportedOverCan(HilbridgeError, KeyError):
    def __init__(self, item: Item):
        self.item = item
        super().__init__(item.name)

    def __str__(self) -> str:
        return (f"{self.item.name} has no CANopen object on this device (items over CAN: "
                f"{', '.join(ITEM_OBJECTS)})")


class SdoAbort(DeviceError):
    """The drive aborted an SDO transfer; `abort_code` is the CiA 301 abort code."""

    meaning = "SDO abort"

    def __init__(self, node_id: int, what: str, abort_code: int):
        self.id = node_id
        self.instruction = what
        self.alert = False
        self.abort_code = abort_code
        text = canopen.SdoAbortedError.CODES.get(abort_code, "unknown abort code")
        Exception.__init__(self, f"node {node_id} aborted {what}: 0x{abort_code:08X} {text}")


# abort codes in the classes the rest of the host (and the CLI's explanations) already handle
class SdoValueError(SdoAbort, DataLimitError):
    pass


class SdoAccessError(SdoAbort, AccessError):
    pass


class SdoLengthError(SdoAbort, DataLengthError):
    pass


class SdoNoObject(SdoAbort, InstructionError):
    pass


_ABORT_CLASSES = {
    0x06090030: SdoValueError, 0x06090031: SdoValueError, 0x06090032: SdoValueError,
    0x06090036: SdoValueError, 0x06010000: SdoAccessError, 0x06010001: SdoAccessError,
    0x06010002: SdoAccessError, 0x08000022: SdoAccessError, 0x06070010: SdoLengthError,
    0x06070012: SdoLengthError, 0x06070013: SdoLengthError, 0x06020000: SdoNoObject,
    0x06090011: SdoNoObject,
}


def sdo_abort(node_id: int, what: str, code: int) -> SdoAbort:
    return _ABORT_CLASSES.get(code, SdoAbort)(node_id, what, code)


class CanopenClient:
    """CANopen master for hilbridge drives: canopen.Network on the transport's bus, one
    canopen.BaseNode402 per node with the shipped EDS. Item access by Dynamixel name (read_item,
    write_item) goes through ITEM_OBJECTS by SDO; errors are the host's (NoResponse, SdoAbort)."""

    def __init__(self, transport: CanTransport, reply_timeout_s: float = 0.1,
                 eds: str | Path = EDS_PATH, retries: int = 1):
        self.transport = transport
        self.reply_timeout_s = reply_timeout_s
        self.retries = retries  # an SDO request sent again after a timeout (canopen MAX_RETRIES)
        self.eds = str(eds)
        self.network = canopen.Network(transport.bus)
        self.network.connect()
        self.nodes: dict[int, canopen.BaseNode402] = {}
        self.alerts: dict[int, bool] = {}

    # -- nodes --
    def node(self, node_id: int) -> canopen.BaseNode402:
        if node_id not in self.nodes:
            node = canopen.BaseNode402(node_id, self.eds)
            node.sdo.RESPONSE_TIMEOUT = self.reply_timeout_s
            node.sdo.MAX_RETRIES = self.retries
            self.network.add_node(node)
            self.nodes[node_id] = node
            self.alerts[node_id] = False
        return self.nodes[node_id]

    def ping(self, node_id: int) -> PingInfo:
        """The identity object of one node (SDO); NoResponse if it does not answer."""
        return PingInfo(id=node_id, model=self.upload(node_id, 0x1018, 2),
                        firmware=self.upload(node_id, 0x1018, 3))

    def scan(self, timeout_s: float = 0.1) -> list[PingInfo]:
        """Nodes heard so far (boot-up, heartbeat) plus those answering an SDO to 0x1000 from
        every node ID, within timeout_s; then their identity."""
        scanner = self.network.scanner
        scanner.search()
        deadline = time.monotonic() + max(timeout_s, 0.02)
        while time.monotonic() < deadline:
            time.sleep(0.005)
        found = sorted(n for n in scanner.nodes if 1 <= n <= 127)
        return [self.ping(n) for n in found]

    def start(self, node_id: int) -> None:
        """NMT start: the node's PDOs flow (TPDOs on change and cyclically, RPDOs accepted)."""
        self.node(node_id).nmt.state = "OPERATIONAL"

    # -- SDO --
    def _var(self, node_id: int, index: int, subindex: int):
        obj = self.node(node_id).sdo[index]
        od = obj.od
        return obj[subindex] if isinstance(od, (ODRecord, ODArray)) else obj

    def _sdo(self, node_id: int, what: str, fn):
        try:
            return fn()
        except canopen.SdoAbortedError as exc:
            raise sdo_abort(node_id, what, exc.code) from None
        except canopen.SdoCommunicationError:
            raise NoResponse(node_id, what, self.reply_timeout_s) from None
        except KeyError:
            raise UsageError(f"{what}: not in the EDS ({self.eds})") from None

    def upload(self, node_id: int, index: int, subindex: int = 0) -> int:
        what = f"SDO upload 0x{index:04X}:{subindex}"
        return self._sdo(node_id, what, lambda: self._var(node_id, index, subindex).raw)

    def download(self, node_id: int, index: int, subindex: int, value: int) -> None:
        what = f"SDO download 0x{index:04X}:{subindex} = {value}"

        def write():
            self._var(node_id, index, subindex).raw = value

        self._sdo(node_id, what, write)

    # -- 402 --
    def statusword(self, node_id: int) -> int:
        return self.upload(node_id, 0x6041)

    def set_state(self, node_id: int, state: str) -> None:
        """Walk the 402 state machine to `state` (canopen's BaseNode402.state)."""
        node = self.node(node_id)
        what = f"402 state {state}"
        try:
            self._sdo(node_id, what, lambda: setattr(node, "state", state))
        except RuntimeError as exc:  # canopen: the transition was not confirmed in time
            raise NoResponse(node_id, f"{what} ({exc})", node.TIMEOUT_SWITCH_STATE_FINAL) from None

    def new_set_point(self, node_id: int, target: int) -> None:
        """Profile position by SDO: target, controlword bit 4 low then high (each write
        confirmed), and the statusword's set-point acknowledge checked."""
        self.download(node_id, 0x607A, 0, target)
        self.download(node_id, 0x6040, 0, CW_ENABLE_OPERATION)
        self.download(node_id, 0x6040, 0, CW_ENABLE_OPERATION | CW_NEW_SET_POINT)
        if not self.statusword(node_id) & SW_SET_POINT_ACK:
            raise UsageError(f"node {node_id} did not take the set-point (is it OPERATION "
                             f"ENABLED in profile position mode?)")

    # -- by control-table item --
    def _object(self, item: str | Item) -> tuple[Item, ItemObject]:
        it = resolve_item(item)
        try:
            return it, ITEM_OBJECTS[it.name]
        except KeyError:
            raise UnsupportedOverCan(it) from None

    def read_item(self, node_id: int, item: str | Item) -> int:
        it, obj = self._object(item)
        if it.name == "id":
            return node_id
        raw = self.upload(node_id, obj.index, obj.subindex)
        if it.name == "torque_enable":
            return int(self.node(node_id).state == STATE_OPERATION_ENABLED)
        if it.name == "moving":
            return int(not raw & SW_TARGET_REACHED)
        if it.name == "operating_mode":
            return MODE_FROM_402.get(raw, raw)
        if it.name in PER_MILLE_ITEMS:
            return round(raw * self.rated_current_ma(node_id) / 1000)  # INTEGER16: signed
        return raw

    def rated_current_ma(self, node_id: int) -> int:
        """0x6075 motor rated current: the axis' Current Limit (38), mA."""
        return self.upload(node_id, RATED_CURRENT)

    def write_item(self, node_id: int, item: str | Item, value: int, verify: bool = False
                   ) -> None:
        """Write a raw value; outside the item's range it is refused before sending. verify:
        read it back (SDO), VerifyError when it differs."""
        it, obj = self._object(item)
        self._write(node_id, it, obj, it.check(value))
        if verify:
            check_read_back(node_id, it, value, self.read_item(node_id, it))

    def write(self, node_id: int, address: int, data: bytes, verify: bool = False) -> None:
        """The Dynamixel-style raw write (`hilbridge set --no-check`): the item at `address`,
        sent to the drive without the host's range check; verify as write_item's."""
        it = ct.BY_ADDRESS[address] if hasattr(ct, "BY_ADDRESS") else next(
            i for i in ct.ITEMS if i.address == address)
        _, obj = self._object(it)
        self._write(node_id, it, obj, it.decode(data))
        if verify:
            check_read_back(node_id, it, it.decode(data), self.read_item(node_id, it))

    def _write(self, node_id: int, it: Item, obj: ItemObject, value: int) -> None:
        if not it.writable or it.name == "id":
            raise UsageError(f"{it.name} is read-only")
        if it.name == "torque_enable":
            self.set_state(node_id, STATE_OPERATION_ENABLED if value else
                           STATE_SWITCH_ON_DISABLED)
        elif it.name == "goal_position":
            self.new_set_point(node_id, value)
        elif it.name in PER_MILLE_ITEMS:
            rated = self.rated_current_ma(node_id)
            if abs(value) > rated:
                raise ValueOutOfRange(f"node {node_id} {it.name} (Current Limit, 0x6075)", value,
                                      -rated, rated, "mA")
            self.download(node_id, obj.index, obj.subindex, round(value * 1000 / rated))
        elif it.name == "operating_mode":
            if value not in MODE_TO_402:
                raise UsageError(f"operating_mode {value} ({MODE_NAMES.get(value, '?')}) has no "
                                 f"402 mode here (known: {sorted(MODE_TO_402)})")
            self.download(node_id, obj.index, obj.subindex, MODE_TO_402[value])
        else:
            self.download(node_id, obj.index, obj.subindex, value)

    def close(self) -> None:
        for node in self.nodes.values():
            node.pdo.stop()
        self.network.disconnect()  # also shuts the bus down


def open_client(url: str | None = None, *, timeout_s: float = 0.1, can_interface=None,
                can_channel=None, can_host=None, can_port=None, retries: int = 1,
                reopen_timeout_s: float = 0.0) -> CanopenClient:
    """A client on the CAN bus of `url` and/or the python-can interface options (see
    host.canopen.bus.can_config); retries: SDO requests sent again after a timeout (the canopen
    package's MAX_RETRIES; its SDO client repeats only its segment requests, reads and writes
    alike). reopen_timeout_s is the serial face's: a CAN socket is not reopened here."""
    del reopen_timeout_s
    transport = CanTransport(url, interface=can_interface, channel=can_channel, host=can_host,
                             port=can_port)
    try:
        return CanopenClient(transport, reply_timeout_s=timeout_s, retries=retries)
    except BaseException:
        transport.close()
        raise
