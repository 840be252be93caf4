"""Generate sim_device/compat_models.py from firmware/core/compat.def and compat.h: the X-series
models the board can present (compatibility profiles) and where their configuration record lies.

    python -m host.tools.gen_compat            # rewrite the module
    python -m host.tools.gen_compat --check    # exit 1 if the checked-in one is stale

The emulator reads the module (an installed wheel has no firmware/); tests/test_compat.py asserts
that the checked-in file is what this writes.
"""

from __future__ import annotations

import re
import sys
import textwrap
from pathlib import Path

from host.tools import generated_file_main

ROOT = Path(__file__).resolve().parents[2]
DEF_PATH = ROOT / "firmware" / "core" / "compat.def"
HEADER_PATH = ROOT / "firmware" / "core" / "compat.h"
OUT_PATH = ROOT / "sim_device" / "compat_models.py"

ROW_RE = re.compile(r"^COMPAT_MODEL\((?P<args>[^)]*)\)", re.M)
DEFINE_RE = re.compile(r"^#define (COMPAT_CONFIG_\w+|COMPAT_UNITS_PER_REV) (\d+)u?\b", re.M)
FIELDS = ("key", "name", "number", "firmware", "current_uA", "current_limit", "velocity_limit",
          "velocity_max", "voltage_max", "voltage_min", "voltage_lo", "voltage_hi", "shutdown",
          "baud_max", "pwm_slope", "indirect_n", "indirect_blocks")


def parse_models(text: str) -> list[dict]:
    """The COMPAT_MODEL rows of a compat.def text, in profile order (profile = row + 1)."""
    rows = []
    for m in ROW_RE.finditer(text):
        args = [a.strip() for a in m.group("args").split(",")]
        if len(args) != len(FIELDS):
            raise ValueError(f"COMPAT_MODEL needs {len(FIELDS)} arguments: {m.group(0)}")
        row = dict(zip(FIELDS, args, strict=True))
        row["name"] = row["name"].strip('"')
        rows.append({k: v if k in ("key", "name") else int(v) for k, v in row.items()})
    return rows


def generate() -> str:
    models = parse_models(DEF_PATH.read_text())
    defines = dict(DEFINE_RE.findall(HEADER_PATH.read_text()))
    lines = [
        '"""The X-series models the board can present (compatibility profiles), generated from',
        "firmware/core/compat.def and compat.h -- do not edit.",
        "",
        "Regenerate with `python -m host.tools.gen_compat`; units: compat.def's header.",
        '"""',
        "",
        "from typing import NamedTuple",
        "",
        "",
        "class CompatModel(NamedTuple):",
        '    """One row of compat.def; profile is its index in the board configuration record."""',
        "",
        "    profile: int",
        *(f"    {f}: {'str' if f in ('key', 'name') else 'int'}" for f in FIELDS),
        "",
        "",
        "# fmt: off",
        "MODELS = (",
    ]
    for k, row in enumerate(models):
        values = ", ".join(repr(row[f]) for f in FIELDS)
        lines += textwrap.wrap(f"CompatModel({k + 1}, {values}),", 96, initial_indent="    ",
                               subsequent_indent=" " * 16)
    lines += [")", "# fmt: on", ""]
    for name in ("COMPAT_CONFIG_ADDR", "COMPAT_CONFIG_STRIDE", "COMPAT_CONFIG_SIZE",
                 "COMPAT_UNITS_PER_REV"):
        lines.append(f"{name.removeprefix('COMPAT_')} = {defines[name]}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    return generated_file_main(argv, __doc__, {OUT_PATH: generate}, "host.tools.gen_compat")


if __name__ == "__main__":
    sys.exit(main())
