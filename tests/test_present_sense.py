"""Present Current (126, mA) and Present Input Voltage (144, 0.1 V): what the board's sensors see.

The native board's HAL takes the plant's current and supply as they are (sim_device/csrc/board.c);
the avr tier's ELF converts the ADC samples simavr raises from the same plant: a 140 mV/A sense
output of |I| on A0..A2 signed by the bridge's DIR pin, and the supply through an 11:1 divider on A3
(firmware/arduino/hal_avr.c), simavr's conversion brought to the datasheet's by the harness
(sim_device/avr/harness.c raise_analog_mV). One ADC step is 5000/1024 mV: 34.9 mA and 0.54 dV.
The Uno build has no current sense wired: its Present Current reads 0.
"""

from __future__ import annotations

import dataclasses

import pytest
from avr_support import avr_board, requires_avr
from dxl_wire import read, write

from motor_models.presets import get_drive

TORQUE_ENABLE, PRESENT_CURRENT, PRESENT_INPUT_VOLTAGE = 64, 126, 144
DRIVE = get_drive("seed004")
HOLD_CURRENT_A = 0.5  # the load is chosen to need this much to hold the goal
LOAD_NM = DRIVE.motor.Kt_Nm_per_A * HOLD_CURRENT_A
SETTLE_S = 1.5  # the integrator takes up the load (the steps settle in ~1.2 s)
ADC_MV = 5000 / 1024
CURRENT_STEP_MA = ADC_MV / 140 * 1000  # one ADC step of the avr tier's current sense
VOLTAGE_STEP_DV = ADC_MV * 11 / 100


def native_board():
    from sim_device.board import Board

    return Board(axes=3)


# The held shaft slips within its friction band, so the current moves by up to ~7 mA between the
# tick that sampled it and the read.
CURRENT_DRIFT_MA = 10
# (board, tolerance in mA, tolerance in dV): the native HAL rounds to 1 mA and 1 dV; the avr
# firmware reads the middle of the ADC's step rounded to a unit (hal_avr.c adc_scale_q10), off by
# half a step and half a unit, and the harness raises whole millivolts (+-0.5 mV at the pin)
TIERS = {
    "native": (native_board, CURRENT_DRIFT_MA + 0.5, 0.5),
    "avr": (lambda: avr_board("mega"), CURRENT_DRIFT_MA + CURRENT_STEP_MA / 2 + 0.5 + 0.5 / 0.140,
            VOLTAGE_STEP_DV / 2 + 0.5 + 0.5 * 11 / 100),
}
TIER_PARAMS = [pytest.param("native"), pytest.param("avr", marks=requires_avr())]


@pytest.mark.parametrize("tier", TIER_PARAMS)
def test_present_current_follows_the_holding_current_and_its_sign(tier):
    make, tol_mA, _ = TIERS[tier]
    with make() as board:
        assert read(board, 1, PRESENT_CURRENT, 2) == 0  # torque off, at rest: no current
        write(board, 1, TORQUE_ENABLE, b"\x01")
        seen = {}
        for sign in (1, -1):  # a load against forward rotation, then against reverse
            board.set_load_torque(0, sign * LOAD_NM)
            board.step(SETTLE_S)
            i_A = board.axis_state(0).current_A
            assert abs(i_A - sign * HOLD_CURRENT_A) < 0.05 * HOLD_CURRENT_A, i_A
            seen[sign] = read(board, 1, PRESENT_CURRENT, 2)
            assert abs(seen[sign] - i_A * 1000) <= tol_mA, (sign, seen[sign], i_A)
        assert seen[1] > 0 > seen[-1]
        assert read(board, 2, PRESENT_CURRENT, 2) == 0  # the other axes carry nothing


@pytest.mark.parametrize("tier", TIER_PARAMS)
def test_present_input_voltage_is_the_supply(tier):
    make, _, tol_dV = TIERS[tier]
    with make() as board:
        board.step(0.01)  # the avr tier's first conversions
        for dxl_id in (1, 2, 3):
            dV = read(board, dxl_id, PRESENT_INPUT_VOLTAGE, 2)
            assert abs(dV - DRIVE.motor.V_supply_V * 10) <= tol_dV, dV


@requires_avr()
@pytest.mark.parametrize("supply_V", [6.0, 9.6, 12.0, 14.8, 24.0, 36.0, 48.0])
def test_avr_input_voltage_reads_the_middle_of_the_adc_step(supply_V):
    """The supply is static, so the reading's error is the conversion's alone: the middle of the
    ADC's step rounded to 0.1 V is within half a step and half a unit (flooring both, as before,
    read up to a step and a unit low: 24.0 V as 23.9)."""
    from sim_device.avr import AvrBoard

    motor = dataclasses.replace(DRIVE.motor, V_supply_V=supply_V)
    with AvrBoard(axes=3, motor=dataclasses.replace(DRIVE, motor=motor)) as board:
        board.step(0.01)
        dV = read(board, 1, PRESENT_INPUT_VOLTAGE, 2)
    assert abs(dV - supply_V * 10) <= TIERS["avr"][2], dV


@requires_avr()
def test_uno_has_no_current_sense_but_reads_its_supply():
    with avr_board("uno") as board:
        write(board, 1, TORQUE_ENABLE, b"\x01")
        board.set_load_torque(0, LOAD_NM)
        board.step(SETTLE_S)
        assert abs(board.axis_state(0).current_A) > 0.9 * HOLD_CURRENT_A
        assert read(board, 1, PRESENT_CURRENT, 2) == 0
        dV = read(board, 1, PRESENT_INPUT_VOLTAGE, 2)
        assert abs(dV - DRIVE.motor.V_supply_V * 10) <= TIERS["avr"][2], dV
