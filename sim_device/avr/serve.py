"""`hilbridge emulate --tier avr`: the avr board on a pty, paced to the wall clock.

    board = avr_board(axes=3, motor=get_drive("seed004"))     # or avr_robot_board(model)
    with AvrPtyServer(board) as server:
        print(server.port)
"""

from __future__ import annotations

import ctypes

from motor_models.dc_motor import Drive
from sim_device.avr.board import AVR_MAX_AXES, AvrBoard, lib
from sim_device.realtime import PtyServer
from sim_device.robot import robot_axes

AVR_CONTROL_HZ = 1000.0  # HB_CONTROL_HZ of firmware/arduino/hal_avr.h: fixed in the ELF


def _step(physics_dt_s: float | None) -> dict:
    return {} if physics_dt_s is None else {"physics_dt_s": physics_dt_s}


def avr_board(axes: int, motor: Drive, physics_dt_s: float | None = None, models=None,
              eeprom: bytes | None = None) -> AvrBoard:
    """The Mega 2560 ELF in simavr driving `axes` axes of one drive (AvrBoard's models and
    eeprom); ValueError beyond the Mega's axes. (sim_device.avr.unavailable_reason says first
    whether the avr tier is built.)"""
    if not 1 <= axes <= AVR_MAX_AXES:
        raise ValueError(f"--axes must be 1..{AVR_MAX_AXES} on the Mega, got {axes}")
    return AvrBoard(axes=axes, motor=motor, models=models, eeprom=eeprom, **_step(physics_dt_s))


def avr_robot_board(model, physics_dt_s: float | None = None, models=None,
                    eeprom: bytes | None = None) -> AvrBoard:
    """The AvrBoard serving a robot description (sim_device.robot.robot_axes) on the
    Mega; ValueError for more joints than the Mega has axes."""
    if len(model.joints) > AVR_MAX_AXES:
        raise ValueError(f"{model.name} has {len(model.joints)} joints; the Mega build serves "
                         f"at most {AVR_MAX_AXES} axes")
    return AvrBoard(**robot_axes(model, models), eeprom=eeprom, **_step(physics_dt_s))


class AvrPtyServer(PtyServer):
    """PtyServer for an AvrBoard: the same pty handling, the loop is hb_avr_serve."""

    def _serve(self) -> None:
        self._result = lib().hb_avr_serve(self.board.ptr, self._master, ctypes.byref(self._stop))
