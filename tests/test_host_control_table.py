"""host/control_table.py is generated from firmware/core/control_table.def, host/enums.py and
sim_device/enums.py from firmware/core/enums.def, and none may drift."""

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from host import control_table as ct
from host import enums
from host.errors import decode_hardware_error
from host.tools import gen_control_table as gen

ROOT = Path(__file__).resolve().parents[1]


def test_checked_in_table_is_what_the_generator_writes():
    generated = gen.render((ROOT / "firmware/core/control_table.def").read_text())
    assert (ROOT / "host/control_table.py").read_text() == generated, (
        "host/control_table.py is stale: run python -m host.tools.gen_control_table"
    )


def test_generator_check_mode_passes_on_the_checked_in_file():
    result = subprocess.run(
        [sys.executable, "-m", "host.tools.gen_control_table", "--check"], cwd=ROOT
    )
    assert result.returncode == 0


def test_every_def_item_is_in_the_table_with_its_layout():
    text = (ROOT / "firmware/core/control_table.def").read_text()
    names = [
        line.split("(")[1].split(",")[0]
        for line in text.splitlines()
        if line.startswith("CT_ITEM(")
    ]
    assert [i.name for i in ct.ITEMS] == [n.lower() for n in names]
    assert ct.GOAL_POSITION.address == 116 and ct.GOAL_POSITION.size == 4
    assert ct.GOAL_POSITION.signed and not ct.MODEL_NUMBER.signed
    assert ct.MIN_POSITION_LIMIT.default == -ct.CT_POSITION_LIMIT
    assert ct.MODEL_NUMBER.default == ct.CT_MODEL_NUMBER


def test_items_do_not_overlap():
    spans = sorted((i.address, i.address + i.size, i.name) for i in ct.ITEMS)
    for (_, end, a), (start, _, b) in zip(spans, spans[1:], strict=False):
        assert end <= start, f"{a} overlaps {b}"


def test_gain_scalings_come_from_the_def_header():
    # header: Position P Kp = value/128, Position I Ki = value/16, Position D Kd = value/16384,
    # Velocity P Kp = value/16384, Velocity I Ki = value/1024
    assert math.isclose(ct.POSITION_P_GAIN.to_si(128), 1.0)
    assert math.isclose(ct.POSITION_I_GAIN.to_si(16), 1.0)
    assert math.isclose(ct.POSITION_D_GAIN.to_si(16384), 1.0)
    assert math.isclose(ct.VELOCITY_P_GAIN.to_si(16384), 1.0)
    assert math.isclose(ct.VELOCITY_I_GAIN.to_si(1024), 1.0)
    assert ct.POSITION_P_GAIN.si_unit == "PWM/count"


def test_unit_conversions_round_trip():
    assert ct.BUS_WATCHDOG.from_si(0.1) == 5
    assert math.isclose(ct.GOAL_PWM.to_si(885), 100.0)
    assert math.isclose(ct.PRESENT_INPUT_VOLTAGE.to_si(120), 12.0)
    assert ct.PRESENT_POSITION.decode((-3).to_bytes(4, "little", signed=True)) == -3


def test_checked_in_enums_are_what_the_generator_writes():
    generated = gen.render_enums((ROOT / "firmware/core/enums.def").read_text())
    for path in gen.ENUMS_OUT_PATHS:
        assert path.read_text() == generated, (
            f"{path} is stale: run python -m host.tools.gen_control_table"
        )


ENUMS_PROGRAM = r"""
#include <stdio.h>

#include "cia402.h"

int main(void)
{
#define AXIS_MODE(name, value) printf("AXIS_MODE_%s %d\n", #name, AXIS_MODE_##name);
#define AXIS_HW_ERR(name, bit) printf("AXIS_HW_ERR_%s %d\n", #name, AXIS_HW_ERR_##name);
#define CIA402_MODE(name, value, axis_mode) \
    printf("CIA402_MODE_%s %d\n", #name, CIA402_MODE_##name);
#include "enums.def"
    printf("CIA402_SUPPORTED_DRIVE_MODES %d\n", CIA402_SUPPORTED_DRIVE_MODES);
    return 0;
}
"""


def test_generated_enums_are_the_constants_the_firmware_compiles(tmp_path):
    """Every constant of the generated module is the C's (as gcc sees axis.h and cia402.h)."""
    src, exe = tmp_path / "enums.c", tmp_path / "enums"
    src.write_text(ENUMS_PROGRAM)
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror",
                    f"-I{ROOT / 'firmware/core'}", str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    c = {name: int(value) for name, value in (line.split() for line in out.splitlines())}
    py = {name: value for name, value in vars(enums).items()
          if re.fullmatch(r"[A-Z0-9_]+", name) and isinstance(value, int)}
    assert c == py


def test_enum_maps_are_the_wire_values():
    # Dynamixel X series Operating Mode and Hardware Error Status; CiA 402 modes and 0x6502
    assert enums.AXIS_MODES == {"current": 0, "velocity": 1, "position": 3,
                                "extended_position": 4, "current_based_position": 5, "pwm": 16}
    assert decode_hardware_error(0x28) == ["encoder", "overload"]
    # PP, CSP: position; PV: velocity; CST: current
    assert enums.CIA402_AXIS_MODE == {1: 3, 3: 1, 8: 3, 10: 0}
    assert enums.AXIS_MODE_CIA402 == {3: 1, 1: 3, 0: 10}  # ext./current-based position, PWM: none
    assert enums.CIA402_SUPPORTED_DRIVE_MODES == 0x285


@pytest.mark.parametrize("row, why", [
    ("AXIS_MODE(A, 1, 2)", "needs 2 arguments"),
    ("AXIS_MODE(A, 1)\nAXIS_MODE(B, 1)", "one value"),
    ("AXIS_HW_ERR(A, 0x03)", "not one bit"),
    ("AXIS_MODE(A, 1)\nCIA402_MODE(PP, 1, B)", "no AXIS_MODE"),
    ("AXIS_MODE(A, 1)\nCIA402_MODE(PP, 33, A)", "modes 1..32"),
])
def test_a_malformed_enums_row_is_named(row, why):
    with pytest.raises(ValueError, match=why):
        gen.parse_enums(row + "\n")
