"""Faults on purpose: the spec a user writes, the C schedule it becomes, the log it leaves.

    board.add_fault("loss=0.01")              # 1 % of the bytes lost, both ways, from t = 0
    board.add_fault("noise:2=200@0.5+1")      # axis 2's encoder: 200 noise pulses/s, 0.5..1.5 s
    for e in board.fault_events(): print(e)   # "t=0.512341 s noise ID 2: pulse"

SPEC is KIND[:ID][=VALUE][@START[+DURATION]]: ID the axis' Dynamixel ID (1..n), START and DURATION
in seconds of board time (default from 0, to the end). Kinds and their VALUE:

    loss=P  flip=P            a byte lost / one bit flipped with probability P, each direction
    delay=S  jitter=S         every byte S later / a further uniform 0..S later (order kept)
    noise:ID=HZ               noise pulses on both encoder channels, HZ a second (Poisson)
    dead:ID=A|B               an encoder channel stuck at its level
    missed:ID=RATE            the encoder loses edges above RATE edges/s
    current-stuck:ID          the current sense holds its reading
    current-noise:ID=A        RMS noise A on the current sense
    stall:ID                  the rotor locked
    bridge:ID                 the H-bridge's outputs off, its fault line low
    supply=V                  the supply at V (a sag; below 6 V the board browns out and resets)
    brownout                  the supply at 0 V (then back: the board starts again)
    ambient=C                 the motors' ambient temperature, deg C (the thermal model's)
    unplug@START+DURATION     the pty closed at START, a new one after DURATION (the USB adapter
                              unplugged and back: sim_device.realtime.PtyServer, `hilbridge
                              emulate --link`); the board runs on. In lockstep: board.link_up
                              False meanwhile (the lockstep link fails with an I/O error)

Every random draw comes from one generator seeded with the board's fault seed: the same seed, specs
and host traffic give the same faults. The C side is sim_device/csrc/faults.h.
"""

from __future__ import annotations

import ctypes
import math
import re
from dataclasses import dataclass

# sim_fault_kind_t (csrc/faults.h), by spec name: (number, takes an axis, value: required / flag)
KINDS = {
    "loss": (0, False, True),
    "flip": (1, False, True),
    "delay": (2, False, True),
    "jitter": (3, False, True),
    "noise": (4, True, True),
    "dead": (5, True, True),
    "missed": (6, True, True),
    "current-stuck": (7, True, False),
    "current-noise": (8, True, True),
    "stall": (9, True, False),
    "bridge": (10, True, False),
    "supply": (11, False, True),
    "ambient": (12, False, True),
}
# spelled with another kind's number
ALIASES = {"brownout": ("supply", 0.0)}
# a fault of the pty server, not of the board
PTY_KINDS = ("unplug",)
KIND_NAMES = {number: name for name, (number, _, _) in KINDS.items()}
UNITS = {"loss": "", "flip": "", "delay": " s", "jitter": " s", "noise": " /s",
         "missed": " edges/s", "current-noise": " A", "supply": " V", "ambient": " degC"}
STARTS, ENDS, EVENT = 1, 0, 2  # sim_fault_event_t.what

_SPEC_RE = re.compile(r"^(?P<kind>[a-z-]+)(?::(?P<id>\d+))?(?:=(?P<value>[^@]+))?"
                      r"(?:@(?P<start>[^+]+)(?:\+(?P<duration>.+))?)?$")


class FaultC(ctypes.Structure):
    """sim_fault_t."""

    _fields_ = [("kind", ctypes.c_uint32), ("axis", ctypes.c_uint32), ("value", ctypes.c_double),
                ("start_s", ctypes.c_double), ("end_s", ctypes.c_double)]


class FaultEventC(ctypes.Structure):
    """sim_fault_event_t."""

    _fields_ = [("t_s", ctypes.c_double), ("kind", ctypes.c_uint32), ("axis", ctypes.c_uint32),
                ("what", ctypes.c_uint32), ("value", ctypes.c_double)]


@dataclass(frozen=True)
class Fault:
    """One fault of the schedule: kind (a KINDS or PTY_KINDS name), the axis' Dynamixel ID (None
    for the wire, the supply, the ambient), value, and the time it is active, s of board time."""

    kind: str
    id: int | None
    value: float
    start_s: float = 0.0
    duration_s: float = math.inf
    spec: str = ""

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    def to_c(self, n_axes: int) -> FaultC:
        """The sim_fault_t; ValueError for a pty fault or an ID the board does not have."""
        if self.kind in PTY_KINDS:
            raise ValueError(f"fault {self.spec or self.kind}: {self.kind} is the pty server's "
                             "(hilbridge emulate --fault), not the board's")
        number, has_axis, _ = KINDS[self.kind]
        if has_axis and not 1 <= self.id <= n_axes:
            raise ValueError(f"fault {self.spec}: ID {self.id} is not one of the board's "
                             f"1..{n_axes}")
        axis = self.id - 1 if has_axis else 0
        return FaultC(number, axis, self.value, self.start_s, self.end_s)


def _number(text: str, what: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"fault {spec}: {what} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"fault {spec}: {what} must be finite, got {text}")
    return value


def parse_fault(spec: str) -> Fault:
    """The Fault a SPEC names (module docstring); ValueError naming what is wrong."""
    m = _SPEC_RE.match(spec.strip())
    if m is None:
        raise ValueError(f"fault {spec!r}: expected KIND[:ID][=VALUE][@START[+DURATION]]")
    kind, value_text = m["kind"], m["value"]
    if kind in ALIASES:
        kind, fixed = ALIASES[kind]
        if value_text is not None:
            raise ValueError(f"fault {spec}: {m['kind']} takes no value")
        value_text = str(fixed)
    known = sorted([*KINDS, *ALIASES, *PTY_KINDS])
    if kind not in KINDS and kind not in PTY_KINDS:
        raise ValueError(f"fault {spec}: unknown kind {kind!r} (known: {', '.join(known)})")
    has_axis, needs_value = KINDS[kind][1:] if kind in KINDS else (False, False)
    if has_axis and m["id"] is None:
        raise ValueError(f"fault {spec}: {kind} needs an axis: {kind}:ID")
    if not has_axis and m["id"] is not None:
        raise ValueError(f"fault {spec}: {kind} is not an axis' fault (no :ID)")
    if needs_value and value_text is None:
        raise ValueError(f"fault {spec}: {kind} needs a value: {kind}=VALUE")
    if not needs_value and value_text is not None and m["kind"] not in ALIASES:
        raise ValueError(f"fault {spec}: {kind} takes no value")
    if kind == "dead":
        if value_text.upper() not in ("A", "B"):
            raise ValueError(f"fault {spec}: dead takes the channel, A or B")
        value = 1.0 if value_text.upper() == "A" else 2.0
    else:
        value = _number(value_text, "the value", spec) if value_text is not None else 0.0
    start = _number(m["start"], "the start", spec) if m["start"] is not None else 0.0
    duration = (_number(m["duration"], "the duration", spec) if m["duration"] is not None
                else math.inf)
    if start < 0 or not duration > 0:
        raise ValueError(f"fault {spec}: the start must be >= 0 s and the duration > 0 s")
    if kind in PTY_KINDS and math.isinf(duration):
        raise ValueError(f"fault {spec}: {kind} needs a duration (@START+DURATION): the pty "
                         "comes back after it")
    if kind in ("loss", "flip") and not 0 <= value <= 1:
        raise ValueError(f"fault {spec}: {kind} is a probability, 0..1")
    if kind not in ("ambient",) and value < 0:
        raise ValueError(f"fault {spec}: {kind} must be >= 0")
    return Fault(kind, None if m["id"] is None else int(m["id"]), value, start, duration,
                 spec.strip())


@dataclass(frozen=True)
class FaultEvent:
    """A fault log entry: t_s board time; what STARTS, ENDS or EVENT (something it did)."""

    t_s: float
    kind: str
    id: int | None
    what: int
    value: float
    note: str = ""  # what happened, in words (the pty server's events)

    def __str__(self) -> str:
        wire = self.kind in ("loss", "flip")  # (their id is the direction)
        who = f" ID {self.id}" if self.id is not None and not wire else ""
        if self.note:
            text = {STARTS: "starts, ", ENDS: "ends, "}.get(self.what, "") + self.note
        elif self.what == STARTS:
            text = f"starts ({self._value()})" if self._value() else "starts"
        elif self.what == ENDS:
            text = "ends"
        else:
            text = self._event()
        return f"t={self.t_s:.6f} s {self.kind}{who}: {text}"

    def _value(self) -> str:
        if self.kind == "dead":
            return "channel " + ("A" if self.value == 1.0 else "B")
        if self.kind in UNITS:
            return f"{self.value:g}{UNITS[self.kind]}"
        return ""

    def _event(self) -> str:
        if self.kind in ("loss", "flip"):
            way = "board to host" if self.id == 1 else "host to board"
            done = "lost" if self.kind == "loss" else "arrived with a bit flipped as"
            return f"byte {done} 0x{int(self.value):02x} ({way})"
        if self.kind == "missed":
            return f"{int(self.value)} edges missed"
        if self.kind == "noise":
            return "noise pulse"
        if self.kind == "supply":
            return f"supply {self.value:g} V: " + ("board held in reset" if self.value < 6
                                                   else "board starts again")
        return f"{self.value:g}"

    @classmethod
    def from_c(cls, e: FaultEventC) -> FaultEvent:
        kind = KIND_NAMES.get(e.kind, str(e.kind))
        wire = kind in ("loss", "flip")
        has_axis = KINDS.get(kind, (0, False, False))[1]
        ident = e.axis if wire and e.what == EVENT else (e.axis + 1 if has_axis else None)
        return cls(e.t_s, kind, ident, e.what, e.value)


__all__ = ["Fault", "FaultEvent", "KINDS", "PTY_KINDS", "parse_fault"]
