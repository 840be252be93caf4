"""One control-table item as the host sees it: layout, range, and unit conversion.

The instances live in host/control_table.py, generated from firmware/core/control_table.def.
"""

from __future__ import annotations

from dataclasses import dataclass

from host.errors import UsageError, ValueOutOfRange


@dataclass(frozen=True)
class Item:
    """A control-table item. Raw values are the integers on the wire (device units, `unit`);
    `scale` converts them to SI: si = raw * scale, in `si_unit`."""

    name: str  # snake_case, e.g. "goal_position"
    address: int
    size: int  # bytes, little endian on the wire
    signed: bool
    area: str  # "EEPROM" or "RAM"
    access: str  # "R" or "RW"
    default: int
    min: int
    max: int
    unit: str = ""
    scale: float = 1.0
    si_unit: str = ""

    @property
    def writable(self) -> bool:
        return self.access == "RW"

    def check(self, raw: int) -> int:
        """raw as an int if it is one inside the item's own range, else raise ValueOutOfRange
        naming it (or UsageError for a fraction: the wire carries whole device units, and a
        1.5 silently sent as 1 is a goal nobody asked for)."""
        if not self.min <= raw <= self.max:
            raise ValueOutOfRange(self.name, raw, self.min, self.max)
        if raw != int(raw):
            raise UsageError(f"{self.name} takes an integer in device units, got {raw!r}")
        return int(raw)

    def encode(self, raw: int) -> bytes:
        return int(raw).to_bytes(self.size, "little", signed=self.signed)

    def decode(self, data: bytes) -> int:
        return int.from_bytes(data[: self.size], "little", signed=self.signed)

    def to_si(self, raw: int) -> float:
        return raw * self.scale

    def from_si(self, value: float) -> int:
        return round(value / self.scale)

    def describe(self) -> str:
        rng = f"{self.min}..{self.max}"
        unit = f" {self.unit}" if self.unit else ""
        si = f" (x{self.scale:g} = {self.si_unit})" if self.si_unit and self.scale != 1.0 else ""
        layout = f"[{self.size} B {self.area} {self.access}]"
        return f"{self.name} @{self.address} {layout} {rng}{unit}{si}"
