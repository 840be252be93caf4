"""CiA 402 cyclic synchronous torque on the lockstep native board, by SDO frames: 0x6071 drives the
current loop (per mille of the rated torque, whose current 0x6075 is the Current Limit), 0x6077
reads the current back, and a mode switch while the drive is enabled is bumpless (the loops of the
new mode continue from the PWM the old one gave)."""

from __future__ import annotations

import pytest

from motor_models.presets import get_drive
from sim_device.board import Board

SEED = get_drive("seed004")
PP, CST = 1, 10
BUMP_PWM = 10  # the largest PWM change a switch may make in the tick after it (1.1 % of 885)


def _sdo_write(board, index: int, sub: int, value: int, size: int) -> None:
    cs = {1: 0x2F, 2: 0x2B, 4: 0x23}[size]
    req = bytes([cs, index & 0xFF, index >> 8, sub]) + (value & 0xFFFFFFFF).to_bytes(4, "little")
    board.can_write(0x601, req)
    (answer,) = [f for f in board.can_read() if f[0] == 0x581]
    assert answer[1][0] == 0x60, answer[1].hex()


def _sdo_read(board, index: int, sub: int = 0, size: int = 4, signed: bool = True) -> int:
    board.can_write(0x601, bytes([0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0]))
    (answer,) = [f for f in board.can_read() if f[0] == 0x581]
    assert answer[1][0] & 0xF0 == 0x40, answer[1].hex()
    return int.from_bytes(answer[1][4:4 + size], "little", signed=signed)


def _enabled(board, mode: int) -> None:
    board.step(board.tick_s)  # NOT READY TO SWITCH ON -> SWITCH ON DISABLED
    _sdo_write(board, 0x6060, 0, mode, 1)
    for cw in (0x06, 0x07, 0x0F):
        _sdo_write(board, 0x6040, 0, cw, 2)
    assert _sdo_read(board, 0x6041, size=2) & 0x6F == 0x27  # OPERATION ENABLED


def test_cyclic_synchronous_torque_drives_the_current():
    """0x6071 = 100 per mille of the factory 3000 mA is 300 mA in the motor; 0x6077 reads it
    back; statusword bit 12 (following); 0x6502 lists CST (bit 9)."""
    with Board(axes=1, motor=SEED) as board:
        assert _sdo_read(board, 0x6502) & (1 << 9)
        assert _sdo_read(board, 0x6075) == 3000
        board.set_load_torque(0, SEED.motor.Kt_Nm_per_A * 0.3)  # holds the shaft near rest
        _enabled(board, CST)
        _sdo_write(board, 0x6071, 0, 100, 2)
        board.step(0.030)
        assert board.axis_state(0).current_A == pytest.approx(0.300, abs=0.010)
        assert _sdo_read(board, 0x6077, size=2) == pytest.approx(100, abs=3)
        assert _sdo_read(board, 0x6041, size=2) & 0x1000
        _sdo_write(board, 0x6071, 0, -50, 2)
        board.step(0.030)
        assert board.axis_state(0).current_A == pytest.approx(-0.150, abs=0.010)


def _duty_after_tick(board) -> int:
    board.step(board.tick_s)
    return board.axis_state(0).duty


def test_switching_between_position_and_torque_mid_move_is_bumpless():
    """A profile-position move at 20000 counts/s; mid-move the master sets 0x6071 to the torque
    actual value and switches to CST: the PWM of the next tick is within BUMP_PWM of the last
    one's; later, the shaft turning under that current, back to PP: again within BUMP_PWM. (The
    current loop starts from the present PWM, the position PID's integrator from the PWM the
    current loop gave.)"""
    with Board(axes=1, motor=SEED) as board:
        board.set_load_torque(0, 0.003)  # a load to drive against: the PWM is far from 0
        _enabled(board, PP)
        _sdo_write(board, 0x6081, 0, 20000, 4)
        _sdo_write(board, 0x6083, 0, 200000, 4)
        _sdo_write(board, 0x607A, 0, 40000, 4)
        _sdo_write(board, 0x6040, 0, 0x1F, 2)  # new set-point
        board.step(0.5)
        assert board.axis_state(0).omega_rad_s == pytest.approx(20000 / 326, rel=0.1)
        before = _duty_after_tick(board)
        _sdo_write(board, 0x6071, 0, _sdo_read(board, 0x6077, size=2), 2)
        _sdo_write(board, 0x6060, 0, CST, 1)
        after = _duty_after_tick(board)
        print(f"PP -> CST: PWM {before} -> {after}")
        assert abs(before) > 50 and abs(after - before) <= BUMP_PWM
        board.step(0.050)
        before = _duty_after_tick(board)
        _sdo_write(board, 0x6060, 0, PP, 1)
        after = _duty_after_tick(board)
        print(f"CST -> PP: PWM {before} -> {after}")
        assert abs(before) > 50 and abs(after - before) <= BUMP_PWM
