"""Current (0) and Current-based Position (5) on the native tier, driven over the Dynamixel wire:
the current loop against the motor's model, the cascade's current clamp, the limits and errors a
user relies on, the bus watchdog and the overload detection in the new modes.

The plant is the seed 004 motor (motor_models preset seed004: L/R = 37 us, so at the 1 kHz tick
the loop sees a static 1/R plus the back-EMF) unless a test says otherwise."""

from __future__ import annotations

import numpy as np
import pytest
from current_mode_support import (
    BACK_EMF_GAIN,
    BUS_WATCHDOG,
    CURRENT_LIMIT,
    GOAL_CURRENT,
    GOAL_POSITION,
    MODE_CBP,
    MODE_CURRENT,
    OPERATING_MODE,
    PRESENT_CURRENT,
    PRESENT_POSITION,
    PWM_LIMIT,
    TORQUE_ENABLE,
    bemf_gain_item,
    current_pi_items,
    predict_current_step,
    put,
)
from dxl_wire import WRITE, packet, read

from motor_models.presets import get_drive
from sim_device.board import Board
from sim_device.enums import AXIS_HW_ERR_OVERLOAD

SEED = get_drive("seed004")
FACTORY_KI = 1047  # Current I Gain's factory value (control_table.def)
ERR_RANGE, ERR_LIMIT = 4, 6
HARDWARE_ERROR_STATUS, MOVING_STATUS = 70, 123
VELOCITY_LIMIT = 44


def _steps_per_tick(board) -> int:
    return round(board.tick_s / board.step_s)


def _to_tick(board) -> None:
    """Step to the next tick boundary: the next physics step runs the control tick first."""
    spt = _steps_per_tick(board)
    board.run_steps(-board.steps % spt)


def _status_error(board, addr: int, value: int, size: int) -> int:
    data = int(value).to_bytes(size, "little", signed=value < 0)
    return board.transact(packet(1, WRITE, addr.to_bytes(2, "little") + data))[8] & 0x7F


@pytest.mark.parametrize("load_Nm", [0.0, 0.0261 * 0.3], ids=["free shaft", "load of 300 mA"])
def test_a_current_step_is_the_models(load_Nm):
    """Goal Current 300 mA, factory I gain, no feed-forward: the plant current at every tick is
    the prediction's (the motor's ZOH model closed by the firmware's PI written in Python) within
    one PWM step's current at stall (24 V / 885 / 7.1 ohm = 3.8 mA). The free shaft's back-EMF
    is the integrator's to follow: 220 mA of the 300 while the shaft accelerates; a load of 300 mA
    of torque holds it still and the current reaches the goal."""
    with Board(axes=1, motor=SEED) as board:
        put(board, OPERATING_MODE, MODE_CURRENT, 1)
        put(board, BACK_EMF_GAIN, 0, 2)
        put(board, GOAL_CURRENT, 300, 2)
        _to_tick(board)
        board.set_load_torque(0, load_Nm)
        put(board, TORQUE_ENABLE, 1, 1)  # (the lockstep wire takes no time: still at the tick)
        measured = []
        for _ in range(40):
            board.run_steps(_steps_per_tick(board))
            measured.append(board.axis_state(0).current_A * 1000.0)
    predicted = predict_current_step(SEED, 300, 40, ki_item=FACTORY_KI, load_Nm=load_Nm)
    error = np.abs(np.array(measured) - predicted)
    print(f"load {load_Nm} N m: max |measured - predicted| {error.max():.2e} mA; "
          f"measured {np.round(measured[:8])} ...")
    assert error.max() < 3.8
    final = np.mean(measured[-10:])
    assert final == pytest.approx(220 if load_Nm == 0.0 else 300, abs=5)


def test_factory_gains_reach_the_goal_current_and_present_current_is_the_plants():
    """With the factory gains (the back-EMF feed-forward on) a step to 300 mA is within 10 mA of
    it from 20 ms on while the free shaft speeds up; Present Current reads the plant's current
    at the last tick rounded to 1 mA (the native board's sense)."""
    with Board(axes=1, motor=SEED) as board:
        put(board, OPERATING_MODE, MODE_CURRENT, 1)
        put(board, GOAL_CURRENT, 300, 2)
        put(board, TORQUE_ENABLE, 1, 1)
        board.step(0.020)
        currents = []
        for _ in range(20):
            _to_tick(board)
            at_tick = board.axis_state(0).current_A * 1000.0
            board.run_steps(1)  # the tick senses the current
            assert read(board, 1, PRESENT_CURRENT, 2) == round(at_tick)
            currents.append(at_tick)
        assert board.axis_state(0).omega_rad_s > 200.0  # (the shaft is far from rest)
    assert max(abs(i - 300.0) for i in currents) <= 10.0


def test_goal_current_beyond_the_current_limit_is_a_data_limit_error():
    """As the X series: |Goal Current| above Current Limit (38) is refused with Data Limit Error
    and the item keeps its value; a lowered limit bounds it from then on."""
    with Board(axes=1, motor=SEED) as board:
        put(board, GOAL_CURRENT, 3000, 2)  # the factory limit itself
        assert _status_error(board, GOAL_CURRENT, 3001, 2) == ERR_LIMIT
        assert _status_error(board, GOAL_CURRENT, -3001, 2) == ERR_LIMIT
        assert read(board, 1, GOAL_CURRENT, 2) == 3000
        put(board, CURRENT_LIMIT, 500, 2)
        assert _status_error(board, GOAL_CURRENT, 501, 2) == ERR_LIMIT
        put(board, GOAL_CURRENT, -500, 2)
        assert read(board, 1, GOAL_CURRENT, 2) == -500
        assert _status_error(board, GOAL_CURRENT, 10001, 2) == ERR_RANGE  # the item's own range


@pytest.mark.parametrize("goal_mA, load_Nm", [(100, 0.0), (200, 0.002)],
                         ids=["100 mA, free", "200 mA, 2 mN m load"])
def test_current_based_position_reaches_the_goal_with_the_current_clamped(goal_mA, load_Nm):
    """Mode 5, a step of 2 revolutions without a profile: the cascade's current set-point is
    clamped at Goal Current, so |plant current| stays within it (+ 6 mA: the current loop's
    tracking, below two PWM steps) on the whole way; the axis ends in position (Moving Status
    bit 0) within 1.2 s, against the load too (the velocity loop's integrator)."""
    with Board(axes=1, motor=SEED) as board:
        board.set_load_torque(0, load_Nm)
        put(board, VELOCITY_LIMIT, 300_000, 4)  # the step's trajectory unbounded by it
        put(board, OPERATING_MODE, MODE_CBP, 1)
        put(board, GOAL_CURRENT, goal_mA, 2)
        put(board, TORQUE_ENABLE, 1, 1)
        put(board, GOAL_POSITION, 4096, 4)
        peak_mA, settled_at = 0.0, None
        for k in range(1200):
            board.step(0.001)
            peak_mA = max(peak_mA, abs(board.axis_state(0).current_A) * 1000.0)
            if k % 20 == 0 and read(board, 1, MOVING_STATUS, 1) & 1 and settled_at is None:
                settled_at = k
        final = read(board, 1, PRESENT_POSITION, 4)
    print(f"peak {peak_mA:.1f} mA of {goal_mA}; in position at {settled_at} ms; end {final}")
    assert peak_mA >= 0.9 * goal_mA  # the clamp was reached: it is what limited the move
    assert peak_mA <= goal_mA + 6.0
    assert settled_at is not None and abs(final - 4096) <= 8


def test_the_bus_watchdog_stops_current_mode_at_zero_current():
    """Bus Watchdog 5 (100 ms) in Current mode: the host goes silent, the axis goes to 0 mA at
    once (torque-free), Goal Current reads 0, the watchdog -1, and goals are refused until the
    host writes 0."""
    with Board(axes=1, motor=SEED) as board:
        board.set_load_torque(0, 0.0261 * 0.2)
        put(board, OPERATING_MODE, MODE_CURRENT, 1)
        put(board, GOAL_CURRENT, 200, 2)
        put(board, TORQUE_ENABLE, 1, 1)
        put(board, BUS_WATCHDOG, 5, 1)
        board.step(0.090)
        assert board.axis_state(0).current_A == pytest.approx(0.2, abs=0.01)
        board.step(0.030)  # silent for 120 ms
        assert abs(board.axis_state(0).current_A) < 0.010
        assert read(board, 1, GOAL_CURRENT, 2) == 0
        assert read(board, 1, BUS_WATCHDOG, 1) == -1
        assert _status_error(board, GOAL_CURRENT, 100, 2) == ERR_RANGE
        put(board, BUS_WATCHDOG, 0, 1)
        put(board, GOAL_CURRENT, 100, 2)
        board.step(0.030)
        assert board.axis_state(0).current_A == pytest.approx(0.1, abs=0.01)


def test_overload_trips_in_current_mode():
    """Goal Current beyond what PWM Limit can drive into a held shaft: the PWM stays at its limit
    with the shaft still, and after 1 s the Overload bit is set and torque goes off (Shutdown's
    factory mask has it)."""
    limit = 100  # PWM: 2.7 V, 383 mA into the resistance at stall
    stall_A = SEED.motor.V_supply_V * limit / 885 / SEED.motor.R_ohm
    with Board(axes=1, motor=SEED) as board:
        put(board, OPERATING_MODE, MODE_CURRENT, 1)
        put(board, PWM_LIMIT, limit, 2)
        put(board, GOAL_CURRENT, 2000, 2)
        board.set_load_torque(0, SEED.motor.Kt_Nm_per_A * stall_A)  # balances the stall torque
        put(board, TORQUE_ENABLE, 1, 1)
        board.step(0.9)
        assert board.axis_state(0).duty == limit
        assert read(board, 1, HARDWARE_ERROR_STATUS, 1) & AXIS_HW_ERR_OVERLOAD == 0
        board.step(0.2)
        assert read(board, 1, HARDWARE_ERROR_STATUS, 1) & AXIS_HW_ERR_OVERLOAD
        assert read(board, 1, TORQUE_ENABLE, 1) == 0
        assert board.axis_state(0).duty == 0


def test_the_back_emf_gain_is_the_motors():
    """Back-EMF Gain's factory value is the seed 004 motor's Ke as PWM per count/s (the formula
    the host uses for another motor: current_mode_support.bemf_gain_item)."""
    assert bemf_gain_item(SEED) == 3093


def test_the_factory_current_gains_are_the_seed_motors_design():
    """Current I Gain's factory value is the design rule's (current_mode_support.current_pi_items:
    one closed-loop pole at 0.5 a tick) for the seed 004 motor; the maxon RE 65 of the seed arm
    (L/R = 0.44 ms, comparable to the tick) gets a P term from the same rule."""
    assert current_pi_items(SEED) == (FACTORY_KI, 0)
    assert current_pi_items(get_drive("maxon-re65-48v-tp050-220")) == (27, 3)
