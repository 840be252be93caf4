"""A robot description's board: one axis per joint with the joint's drive, coupled through the
arm's dynamics when the description has one.

    model = motor_models.robot.load_robot_model("seed3dof")
    with robot_board(model) as board:          # the native tier (sim_device.board.Board)
        ...
    AvrBoard(**robot_axes(model))              # the same arguments on the avr tier
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sim_device.board import Board

if TYPE_CHECKING:
    from motor_models.robot import RobotModel


def robot_axes(model: RobotModel, models=None) -> dict:
    """A robot description's (motor_models.robot.RobotModel) board arguments on either tier: one
    axis per joint with the joint's drive, coupled through the arm when the description has one.
    The firmware answers IDs 1..N, so the description's IDs must be those, in order; a joint's
    `model` is the Dynamixel model its axis presents (sim_device.compat), unless models (one
    per joint) is given."""
    ids = [j.id for j in model.joints]
    if ids != list(range(1, len(ids) + 1)):
        raise ValueError(f"the emulator serves IDs 1..N in order; {model.name} has IDs {ids}")
    if models is None:
        models = [j.model for j in model.joints]
    return {"axes": len(model.joints), "motor": [j.drive for j in model.joints],
            "arm": model.arm, "arm_zero_rad": [j.zero_rad for j in model.joints],
            "models": models if any(models) else None}


def robot_board(model: RobotModel, control_hz: float = 1000.0, physics_dt_s: float | None = None,
                paced_uart: bool = False, models=None, eeprom: bytes | None = None):
    """A native Board serving a robot description (robot_axes); models, when given, instead of
    the joints' (Board's models), eeprom the image it powers on with."""
    return Board(control_hz=control_hz, physics_dt_s=physics_dt_s, paced_uart=paced_uart,
                 **robot_axes(model, models), eeprom=eeprom)
