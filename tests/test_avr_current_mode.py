"""The current loop on the avr tier: the Mega 2560 ELF in simavr measures the motor current with
its ADC (140 mV/A on A0: 34.9 mA a step, |I| with the DIR pin's sign, converted late in every
control period) and closes the same loop as the native tier; the Uno, which has no current
sense, refuses the current modes."""

from __future__ import annotations

import numpy as np
import pytest
from avr_support import avr_board, requires_avr
from current_mode_support import (
    BACK_EMF_GAIN,
    GOAL_CURRENT,
    GOAL_POSITION,
    MODE_CBP,
    MODE_CURRENT,
    MODE_POSITION,
    OPERATING_MODE,
    TORQUE_ENABLE,
    predict_current_step,
    put,
)
from dxl_wire import WRITE, packet, read

from motor_models.presets import get_drive

pytestmark = requires_avr()

SEED = get_drive("seed004")
ADC_STEP_MA = 5000.0 / 1024 / 140 * 1000  # 34.9 mA
TICKS = 40


def _fine_currents(board, seconds: float) -> np.ndarray:
    """The plant current (mA) at every physics step for `seconds`."""
    out = []
    for _ in range(round(seconds / board.step_s)):
        board.run_steps(1)
        out.append(board.axis_state(0).current_A * 1000.0)
    return np.array(out)


def test_a_current_step_on_the_mega_is_the_models():
    """Goal Current 300 mA against a load of 300 mA's torque, factory I gain, no feed-forward:
    the first tick's PWM write starts the step (the load with it, so the shaft is at rest at
    that tick as the prediction has it). The board's timer phase is not the test's, so the plant
    current is compared with the prediction at the phase within the period that fits best: RMS
    within half an ADC step, no tick off by more than one; then the steady current's mean and
    ripple (the loop dithers between ADC steps)."""
    load_Nm = SEED.motor.Kt_Nm_per_A * 0.3
    with avr_board("mega-1axis") as board:
        put(board, OPERATING_MODE, MODE_CURRENT, 1)
        put(board, BACK_EMF_GAIN, 0, 2)
        put(board, GOAL_CURRENT, 300, 2)
        board.step(0.010)
        put(board, TORQUE_ENABLE, 1, 1)
        while board.axis_state(0).duty == 0:
            board.run_steps(1)
        board.set_load_torque(0, load_Nm)
        fine = _fine_currents(board, (TICKS + 2) * 1e-3)
        per_tick = round(1e-3 / board.step_s)
    predicted = predict_current_step(SEED, 300, TICKS, ki_item=1047, load_Nm=load_Nm)
    fits = [fine[phase:phase + TICKS * per_tick:per_tick] for phase in range(per_tick)]
    rms = [np.sqrt(np.mean((m - predicted) ** 2)) for m in fits]
    best = fits[int(np.argmin(rms))]
    worst_tick = np.max(np.abs(best - predicted))
    steady = fine[20 * per_tick:]
    print(f"RMS {min(rms):.1f} mA, worst tick {worst_tick:.1f} mA; steady {steady.mean():.1f} mA "
          f"mean, {steady.std():.1f} mA std, {np.ptp(steady):.1f} mA peak to peak "
          f"(ADC step {ADC_STEP_MA:.1f} mA)")
    assert min(rms) <= ADC_STEP_MA / 2
    assert worst_tick <= ADC_STEP_MA
    assert steady.mean() == pytest.approx(300.0, abs=ADC_STEP_MA / 2)
    assert np.ptp(steady) <= ADC_STEP_MA


# Mode 5 hunts around its goal on the Mega with the seed 004 motor: the sense reads 0 below one
# ADC step (35 mA) where this unloaded motor needs a few mA to turn, so the current loop steps
# by whole ADC steps there (native tier: within the 8-count in-position window)
HUNT_COUNTS = 96


def test_current_based_position_on_the_mega():
    """Mode 5 on the Mega: a step of 2 revolutions with Goal Current 200 mA; the current within
    the clamp plus one ADC step all the way, also while braking (the sense's |I| takes the sign
    of the winding's voltage, axis.c axis_current_q8: with the bridge's direction it was 2.3
    times the clamp); after 0.5 s the shaft stays within HUNT_COUNTS of the goal."""
    with avr_board("mega-1axis") as board:
        put(board, OPERATING_MODE, MODE_CBP, 1)
        put(board, GOAL_CURRENT, 200, 2)
        put(board, TORQUE_ENABLE, 1, 1)
        put(board, GOAL_POSITION, 4096, 4)
        peak, errors = 0.0, []
        for k in range(150):
            peak = max(peak, np.abs(_fine_currents(board, 0.01)).max())
            if k >= 50:
                errors.append(board.axis_state(0).count - 4096)
    print(f"peak {peak:.1f} mA of 200; error after 0.5 s {min(errors)} .. {max(errors)} counts")
    assert 180.0 <= peak <= 200.0 + ADC_STEP_MA
    assert max(abs(e) for e in errors) <= HUNT_COUNTS


def test_the_uno_refuses_the_current_modes():
    """No current sense on the Uno: Operating Mode 0 and 5 are Data Range Error (and the mode
    stays), the other modes are taken."""
    with avr_board("uno") as board:
        for mode in (MODE_CURRENT, MODE_CBP):
            status = board.transact(packet(1, WRITE, bytes([OPERATING_MODE, 0, mode])))
            assert status[8] & 0x7F == 4, status.hex(" ")
        assert read(board, 1, OPERATING_MODE, 1) == MODE_POSITION
        put(board, OPERATING_MODE, 1, 1)
        assert read(board, 1, OPERATING_MODE, 1) == 1
        put(board, GOAL_CURRENT, 100, 2)  # a value of the table, no loop reads it
        assert read(board, 1, GOAL_CURRENT, 2) == 100
        put(board, TORQUE_ENABLE, 1, 1)
