"""`hilbridge emulate --tier avr`: the avr board on a pty, paced to the wall clock.

    board = avr_board(axes=3, motor=get_drive("seed004"))     # or avr_robot_board(model)
    board = avr_board(2, motor, elf="my-uno-build.elf")        # a user's build of the sketch
    with AvrPtyServer(board) as server:
        print(server.port)
"""

from __future__ import annotations

import ctypes

from motor_models.dc_motor import Drive
from sim_device.avr.board import BOARDS, AvrBoard, board_of_elf, lib
from sim_device.realtime import PtyServer
from sim_device.robot import robot_axes

AVR_CONTROL_HZ = 1000.0  # HB_CONTROL_HZ of firmware/arduino/hal_avr.h: fixed in the ELF


def _step(physics_dt_s: float | None) -> dict:
    return {} if physics_dt_s is None else {"physics_dt_s": physics_dt_s}


def avr_elf(elf=None, board: str | None = None) -> tuple[str, object]:
    """The (board name, ELF path) to run: `elf` (a user's build; its chip must be `board`'s when
    one is given), else the checkout's build for `board` (default the Mega). ValueError, one line,
    for an ELF that is no build for a board the tier has."""
    if elf is None:
        name = board or "mega"
        return name, BOARDS[name].elf
    return board_of_elf(elf, board), elf


def avr_board(axes: int, motor: Drive, physics_dt_s: float | None = None, elf=None,
              board: str | None = None, models=None, eeprom: bytes | None = None) -> AvrBoard:
    """The ELF (avr_elf: `elf`, else the checkout's Mega or `board` build) in simavr driving
    `axes` axes of one drive; ValueError beyond the board's axes or for an ELF it cannot run.
    models and eeprom as AvrBoard's. (sim_device.avr.unavailable_reason says first whether the
    avr tier is built.)"""
    name, path = avr_elf(elf, board)
    chip = BOARDS[name]
    if not 1 <= axes <= chip.axes:
        raise ValueError(f"--axes must be 1..{chip.axes} on the {name.capitalize()} "
                         f"({chip.name}), got {axes}")
    return AvrBoard(axes=axes, motor=motor, elf=path, models=models, eeprom=eeprom,
                    **_step(physics_dt_s))


def avr_robot_board(model, physics_dt_s: float | None = None, elf=None,
                    board: str | None = None, models=None,
                    eeprom: bytes | None = None) -> AvrBoard:
    """The AvrBoard serving a robot description (sim_device.robot.robot_axes) on the ELF
    (avr_elf); ValueError for more joints than its board has axes."""
    name, path = avr_elf(elf, board)
    axes = BOARDS[name].axes
    if len(model.joints) > axes:
        raise ValueError(f"{model.name} has {len(model.joints)} joints; the "
                         f"{name.capitalize()} build serves at most {axes} axes")
    return AvrBoard(**robot_axes(model, models), elf=path, eeprom=eeprom, **_step(physics_dt_s))


class AvrPtyServer(PtyServer):
    """PtyServer for an AvrBoard: the same pty handling, the loop is hb_avr_serve."""

    def _serve(self) -> None:
        self._result = lib().hb_avr_serve(self.board.ptr, self._master, ctypes.byref(self._stop))
