"""Exceptions of the host, one class per thing a caller may want to handle on its own.

HilbridgeError
├── TransportError ── PortNotFound, PortError
├── NoResponse (also TimeoutError)        the device did not answer in time
├── CorruptResponse                       an answer arrived but was not a valid status packet
├── VerifyError                           an item read back after a write holds another value
├── AxisFailed                            an axis of a goal sequence cannot reach its goal
├── DeviceError                           the status packet's ERROR field was non-zero
│   ├── ResultFail, InstructionError, CRCError, DataRangeError,
│   └── DataLengthError, DataLimitError, AccessError
├── UnknownItem (also KeyError), UnknownAxis (also KeyError)
├── ValueOutOfRange (also ValueError)     refused on the host before anything was sent
├── RobotDescriptionError (also ValueError)
└── WaitTimeout (also TimeoutError)       a goal was not reached in time
"""

from __future__ import annotations

from host.enums import AXIS_HW_ERRORS


class HilbridgeError(Exception):
    """Base class of every error the host raises on purpose."""


class TransportError(HilbridgeError):
    """The port could not be opened or used."""


class PortNotFound(TransportError):
    """No such port (device node, pty or URL target)."""


class PortError(TransportError):
    """The port exists but opening, reading or writing it failed."""


# NoResponse's ID for a scan nobody answered (the Dynamixel broadcast ID)
ANY_ID = 0xFE


class NoResponse(HilbridgeError, TimeoutError):
    """No (complete) status packet arrived within the reply timeout."""

    def __init__(self, dxl_id: int, instruction: str, timeout_s: float, tries: int = 1):
        self.id = dxl_id
        self.instruction = instruction
        self.timeout_s = timeout_s
        self.tries = tries  # the request was sent this often (1 + the client's retries)
        who = "no device answered" if dxl_id == ANY_ID else f"no answer from ID {dxl_id} to"
        text = f"{who} {instruction} within {timeout_s * 1000:.0f} ms"
        super().__init__(text + (f", {tries} tries" if tries > 1 else ""))


class CorruptResponse(HilbridgeError):
    """Bytes arrived, but no valid status packet for the request could be recovered; `id` the
    axis that was asked (None when not known)."""

    def __init__(self, message: str, dxl_id: int | None = None):
        self.id = dxl_id
        super().__init__(message)


class VerifyError(HilbridgeError):
    """A write verified by read-back: the item holds another value than the one written (the
    device clamped or ignored it)."""

    def __init__(self, dxl_id: int, item: str, address: int, written: int, read: int):
        self.id, self.item, self.address = dxl_id, item, address
        self.written, self.read = written, read
        super().__init__(f"ID {dxl_id}: {item} ({address}) reads {read} after writing {written}")


class AxisFailed(HilbridgeError):
    """An axis of a goal sequence (a wait, a stream, a tour) stopped short of its goal for a
    reason the device gave or its silence: `reason` says which."""

    def __init__(self, dxl_id: int, reason: str):
        self.id = dxl_id
        self.reason = reason
        super().__init__(f"axis {dxl_id}: {reason}")


# Hardware Error Status (70) bits (firmware/core/enums.def).
HARDWARE_ERROR_BITS = AXIS_HW_ERRORS


def decode_hardware_error(status: int) -> list[str]:
    """Names of the bits set in a Hardware Error Status value."""
    return [name for bit, name in HARDWARE_ERROR_BITS.items() if status & bit]


def hardware_error_text(status: int) -> str:
    """"Hardware Error 0x48 (encoder, control lost)": a Hardware Error Status value, its bits
    named."""
    names = ", ".join(decode_hardware_error(status)) or "no bit known"
    return f"Hardware Error 0x{status:02x} ({names})"


class DeviceError(HilbridgeError):
    """The device answered with a non-zero error in its status packet."""

    code = 0
    meaning = "device error"

    def __init__(self, dxl_id: int, instruction: str, alert: bool = False):
        self.id = dxl_id
        self.instruction = instruction
        self.alert = alert  # the alert bit: the axis' Hardware Error Status is non-zero
        text = f"ID {dxl_id} refused {instruction}: {self.meaning}"
        if alert:
            text += " (alert: hardware error status set)"
        super().__init__(text)


class ResultFail(DeviceError):
    code, meaning = 1, "result fail (the instruction could not be processed)"


class InstructionError(DeviceError):
    code, meaning = 2, "instruction error (undefined instruction, or ACTION without REG_WRITE)"


class CRCError(DeviceError):
    code, meaning = 3, "CRC error (the device saw a corrupted packet)"


class DataRangeError(DeviceError):
    code, meaning = 4, "data range error (value outside the item's range, or goals refused)"


class DataLengthError(DeviceError):
    code, meaning = 5, "data length error (too short for the item)"


class DataLimitError(DeviceError):
    code, meaning = 6, "data limit error (value outside a configured limit)"


class AccessError(DeviceError):
    code, meaning = 7, "access error (read-only item, or EEPROM write with torque on)"


DEVICE_ERRORS: dict[int, type[DeviceError]] = {
    cls.code: cls
    for cls in (
        ResultFail,
        InstructionError,
        CRCError,
        DataRangeError,
        DataLengthError,
        DataLimitError,
        AccessError,
    )
}


def device_error(code: int, dxl_id: int, instruction: str, alert: bool) -> DeviceError:
    """The exception for a status packet's ERROR low 7 bits."""
    cls = DEVICE_ERRORS.get(code)
    if cls is None:
        err = DeviceError(dxl_id, instruction, alert)
        err.code = code
        err.args = (f"ID {dxl_id} refused {instruction}: unknown error code {code}",)
        return err
    return cls(dxl_id, instruction, alert)


class UnknownItem(HilbridgeError, KeyError):
    def __init__(self, name: str):
        self.name = name
        super().__init__(name)

    def __str__(self) -> str:
        return f"unknown control-table item {self.name!r} (see `hilbridge get --list`)"


class UnknownAxis(HilbridgeError, KeyError):
    def __init__(self, dxl_id: int, known: list[int]):
        self.id = dxl_id
        self.known = known
        super().__init__(dxl_id)

    def __str__(self) -> str:
        return f"unknown ID {self.id} (device has IDs {', '.join(map(str, self.known)) or 'none'})"


class ValueOutOfRange(HilbridgeError, ValueError):
    """A value outside an item's range or a joint's limit, refused before sending."""

    def __init__(self, what: str, value: float, low: float, high: float, unit: str = ""):
        self.what, self.value, self.low, self.high = what, value, low, high
        u = f" {unit}" if unit else ""
        super().__init__(f"{what} = {value:g}{u} is outside its limit [{low:g}, {high:g}]{u}")


class UsageError(HilbridgeError, ValueError):
    """An API call or command line that does not make sense (e.g. a goal in rad without a joint)."""


class RobotDescriptionError(HilbridgeError, ValueError):
    """A robot description file is missing a field or holds a wrong one."""


class WaitTimeout(HilbridgeError, TimeoutError):
    """wait_reached() gave up: the axes were not within tolerance in time."""
