"""Generate host/control_table.py from firmware/core/control_table.def, and host/enums.py and
sim_device/enums.py from firmware/core/enums.def (the one sources of truth).

    python -m host.tools.gen_control_table            # rewrite the three modules
    python -m host.tools.gen_control_table --check    # exit 1 if a checked-in one is stale

The host never reads firmware/ at run time (an installed wheel has no firmware/), so the table
and the enumerations (Operating Modes, Hardware Error bits, the CiA 402 modes) are generated into
checked-in modules; tests/test_host_control_table.py regenerates them and asserts that the
checked-in files are identical. The gain scalings come from the .def header's "gains" lines; the
other units follow the header's "Units" paragraph (UNITS below). The enumerations go to two
modules of the same text because the host and the virtual board never import each other.
"""

from __future__ import annotations

import ast
import operator
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from host.tools import generated_file_main

ROOT = Path(__file__).resolve().parents[2]
DEF_PATH = ROOT / "firmware" / "core" / "control_table.def"
OUT_PATH = ROOT / "host" / "control_table.py"
ENUMS_PATH = ROOT / "firmware" / "core" / "enums.def"
ENUMS_OUT_PATHS = (ROOT / "host" / "enums.py", ROOT / "sim_device" / "enums.py")

ITEM_RE = re.compile(r"^\s*CT_ITEM\((?P<args>[^)]*)\)", re.M)
DEFINE_RE = re.compile(r"^\s*#define\s+(?P<name>[A-Z_][A-Z0-9_]*)\s+(?P<value>[^/\n]+)", re.M)
# "Position P: Kp = value/128 PWM/count" -> POSITION_P_GAIN, scale 1/128, unit PWM/count;
# "Back-EMF: Kff = value/1048576 PWM*s/count" -> BACK_EMF_GAIN
GAIN_RE = re.compile(r"(Position|Velocity|Current) ([PID]): K[pid] = value/(\d+) (\S+)")
BACK_EMF_RE = re.compile(r"Back-EMF: Kff = value/(\d+) (\S+)")

# Raw unit, SI scale and SI unit per item, from the .def header's "Units" paragraph
# (PWM 885 = 100 %, current mA, voltage 0.1 V) and the X-series manual (watchdog x20 ms,
# return delay x2 us, realtime tick 1 ms).
_COUNTS = ("count", 1.0, "count")
_CPS = ("count/s", 1.0, "count/s")
_PWM = ("pwm", 100.0 / 885.0, "%")
_MA = ("mA", 1e-3, "A")
_DV = ("0.1V", 0.1, "V")
_DEG_C = ("degC", 1.0, "degC")
UNITS = {
    "MOVING_THRESHOLD": _CPS,
    "PWM_LIMIT": _PWM,
    "CURRENT_LIMIT": _MA,
    "VELOCITY_LIMIT": _CPS,
    "MAX_POSITION_LIMIT": _COUNTS,
    "MIN_POSITION_LIMIT": _COUNTS,
    "RETURN_DELAY_TIME": ("2us", 2e-6, "s"),
    "BUS_WATCHDOG": ("20ms", 0.02, "s"),
    "GOAL_PWM": _PWM,
    "GOAL_CURRENT": _MA,
    "GOAL_VELOCITY": _CPS,
    "PROFILE_ACCELERATION": ("count/s^2", 1.0, "count/s^2"),
    "PROFILE_VELOCITY": _CPS,
    "GOAL_POSITION": _COUNTS,
    "REALTIME_TICK": ("ms", 1e-3, "s"),
    "PRESENT_PWM": _PWM,
    "PRESENT_CURRENT": _MA,
    "PRESENT_VELOCITY": _CPS,
    "PRESENT_POSITION": _COUNTS,
    "VELOCITY_TRAJECTORY": _CPS,
    "POSITION_TRAJECTORY": _COUNTS,
    "PRESENT_INPUT_VOLTAGE": _DV,
    "MAX_VOLTAGE_LIMIT": _DV,
    "MIN_VOLTAGE_LIMIT": _DV,
    "TEMPERATURE_LIMIT": _DEG_C,
    "PRESENT_TEMPERATURE": _DEG_C,
}

_OPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.FloorDiv: operator.floordiv,
    ast.LShift: operator.lshift,
    ast.USub: operator.neg,
    ast.UAdd: operator.pos,
}


def _eval_int(expr: str, macros: dict[str, int]) -> int:
    """Evaluate a C integer constant expression made of literals, macros and + - * << ."""
    expr = re.sub(r"(?<=\d)[uUlL]+\b", "", expr.strip()).replace("/", "//")

    def ev(node: ast.AST) -> int:
        if isinstance(node, ast.Constant) and isinstance(node.value, int):
            return node.value
        if isinstance(node, ast.Name):
            if node.id not in macros:
                raise ValueError(f"unknown macro {node.id} in {expr!r}")
            return macros[node.id]
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.operand))
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.left), ev(node.right))
        raise ValueError(f"unsupported expression {expr!r}")

    return ev(ast.parse(expr, mode="eval").body)


def parse_def(text: str) -> tuple[dict[str, int], list[dict]]:
    """Macros and items of a control_table.def text."""
    macros: dict[str, int] = {}
    for m in DEFINE_RE.finditer(text):
        value = m.group("value").strip()
        if value:
            macros[m.group("name")] = _eval_int(value, macros)
    gains = {
        f"{kind.upper()}_{term}_GAIN": (int(div), unit)
        for kind, term, div, unit in GAIN_RE.findall(text)
    }
    if m := BACK_EMF_RE.search(text):
        gains["BACK_EMF_GAIN"] = (int(m.group(1)), m.group(2))
    items = []
    for m in ITEM_RE.finditer(text):
        args = [a.strip() for a in m.group("args").split(",")]
        if len(args) != 9:
            raise ValueError(f"CT_ITEM needs 9 arguments: {m.group(0)}")
        name, addr, size, sign, area, access, default, lo, hi = args
        if name in gains:
            div, unit = gains[name]
            raw_unit, scale, si_unit = "", 1.0 / div, unit
        else:
            raw_unit, scale, si_unit = UNITS.get(name, ("", 1.0, ""))
        items.append(
            dict(
                const=name,
                name=name.lower(),
                address=_eval_int(addr, macros),
                size=_eval_int(size, macros),
                signed={"S": True, "U": False}[sign],
                area=area,
                access=access,
                default=_eval_int(default, macros),
                min=_eval_int(lo, macros),
                max=_eval_int(hi, macros),
                unit=raw_unit,
                scale=scale,
                si_unit=si_unit,
            )
        )
    return macros, items


_LINES = (
    ("name", "address", "size", "signed"),
    ("area", "access", "default", "min", "max"),
    ("unit", "scale", "si_unit"),
)


def _lit(value: object) -> str:
    return f'"{value}"' if isinstance(value, str) else repr(value)


def render(text: str) -> str:
    macros, items = parse_def(text)
    out = [
        '"""The control table, generated from firmware/core/control_table.def -- do not edit.',
        "",
        "Regenerate with `python -m host.tools.gen_control_table`.",
        '"""',
        "",
        "# fmt: off",
        "from host.items import Item",
        "",
    ]
    for name, value in macros.items():
        out.append(f"{name} = {value}")
    out.append("")
    for it in items:
        out.append(f"{it['const']} = Item(")
        for group in _LINES:
            out.append("    " + " ".join(f"{k}={_lit(it[k])}," for k in group))
        out.append(")")
    out.append("")
    out.append("ITEMS = (")
    out.extend(f"    {it['const']}," for it in items)
    out.append(")")
    out.append("BY_NAME = {item.name: item for item in ITEMS}")
    out.append("BY_ADDRESS = {item.address: item for item in ITEMS}")
    out.append("")
    return "\n".join(out)


ENUM_RE = re.compile(r"^\s*(?P<kind>AXIS_MODE|AXIS_HW_ERR|CIA402_MODE)\((?P<args>[^)]*)\)", re.M)
ENUM_ARGS = {"AXIS_MODE": 2, "AXIS_HW_ERR": 2, "CIA402_MODE": 3}


@dataclass(frozen=True)
class Enums:
    """The rows of an enums.def, in their order: NAME -> value."""

    axis_modes: dict[str, int]
    hw_errors: dict[str, int]
    cia402_modes: dict[str, int]
    cia402_axis_mode: dict[str, str]  # 402 mode NAME -> the Operating Mode NAME it runs in

    @property
    def supported_drive_modes(self) -> int:
        """0x6502: bit (mode - 1) of each 402 mode (CiA 402), as cia402.h forms it."""
        return sum(1 << (value - 1) for value in self.cia402_modes.values())


def parse_enums(text: str) -> Enums:
    """The enumerations of an enums.def text; a malformed row is a ValueError naming it."""
    rows: dict[str, dict[str, list[str]]] = {kind: {} for kind in ENUM_ARGS}
    for m in ENUM_RE.finditer(text):
        kind, args = m.group("kind"), [a.strip() for a in m.group("args").split(",")]
        if len(args) != ENUM_ARGS[kind]:
            raise ValueError(f"{kind} needs {ENUM_ARGS[kind]} arguments: {m.group(0)}")
        if args[0] in rows[kind]:
            raise ValueError(f"{kind} {args[0]} defined twice")
        rows[kind][args[0]] = args[1:]

    def values(kind: str) -> dict[str, int]:
        out = {name: _eval_int(args[0], {}) for name, args in rows[kind].items()}
        if len(set(out.values())) != len(out):
            raise ValueError(f"two {kind} rows have one value: {out}")
        return out

    enums = Enums(values("AXIS_MODE"), values("AXIS_HW_ERR"), values("CIA402_MODE"),
                  {name: args[1] for name, args in rows["CIA402_MODE"].items()})
    for name, bit in enums.hw_errors.items():
        if bit <= 0 or bit & (bit - 1) or bit > 0x80:
            raise ValueError(f"AXIS_HW_ERR {name} = {bit:#x} is not one bit of a byte")
    for name, value in enums.cia402_modes.items():
        if not 1 <= value <= 32:
            raise ValueError(f"CIA402_MODE {name} = {value}: 0x6502 has bits for modes 1..32")
        if enums.cia402_axis_mode[name] not in enums.axis_modes:
            raise ValueError(f"CIA402_MODE {name} runs in {enums.cia402_axis_mode[name]}, "
                             "which is no AXIS_MODE")
    return enums


def _dict(name: str, pairs: list[tuple[str, str]]) -> list[str]:
    return [f"{name} = {{", *(f"    {k}: {v}," for k, v in pairs), "}"]


def render_enums(text: str) -> str:
    e = parse_enums(text)
    out = [
        '"""The enumerations the firmware and the host share, generated from',
        "firmware/core/enums.def -- do not edit.",
        "",
        "Regenerate with `python -m host.tools.gen_control_table`. host/enums.py and",
        "sim_device/enums.py are this one text: the host and the virtual board never import each",
        "other.",
        '"""',
        "",
        "# fmt: off",
        "",
        "# Operating Mode (11) values",
    ]
    out += [f"AXIS_MODE_{name} = {v}" for name, v in e.axis_modes.items()]
    out += _dict("AXIS_MODES", [(f'"{n.lower()}"', f"AXIS_MODE_{n}") for n in e.axis_modes])
    out += ["", "# Hardware Error Status (70) bits"]
    out += [f"AXIS_HW_ERR_{name} = 0x{bit:02X}" for name, bit in e.hw_errors.items()]
    out += _dict("AXIS_HW_ERRORS", [(f"AXIS_HW_ERR_{n}", f'"{n.lower()}"') for n in e.hw_errors])
    out += ["", "# CiA 402 modes of operation (0x6060), and the Operating Mode each runs the axis"]
    out += [f"CIA402_MODE_{name} = {v}" for name, v in e.cia402_modes.items()]
    out += _dict("CIA402_MODES", [(f'"{n.lower()}"', f"CIA402_MODE_{n}") for n in e.cia402_modes])
    out += _dict("CIA402_AXIS_MODE", [(f"CIA402_MODE_{n}", f"AXIS_MODE_{a}")
                                      for n, a in e.cia402_axis_mode.items()])
    out.append("# the 402 mode that selects an Operating Mode: the first that runs it")
    first: dict[str, str] = {}
    for n, a in e.cia402_axis_mode.items():
        first.setdefault(a, n)
    out += _dict("AXIS_MODE_CIA402", [(f"AXIS_MODE_{a}", f"CIA402_MODE_{n}")
                                      for a, n in first.items()])
    out.append(f"CIA402_SUPPORTED_DRIVE_MODES = 0x{e.supported_drive_modes:02X}  # 0x6502")
    out.append("")
    return "\n".join(out)


def outputs() -> dict[Path, Callable[[], str]]:
    """Each generated module and how to make it."""
    enums = ENUMS_PATH.read_text
    return {OUT_PATH: lambda: render(DEF_PATH.read_text()),
            **{path: lambda: render_enums(enums()) for path in ENUMS_OUT_PATHS}}


def main(argv: list[str] | None = None) -> int:
    return generated_file_main(argv, __doc__, outputs(), "host.tools.gen_control_table")


if __name__ == "__main__":
    sys.exit(main())
