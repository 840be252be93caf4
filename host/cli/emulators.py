"""The CLI's embedded default: the only place host code starts a sim_device (`hilbridge demo`
without --port, `hilbridge tune --emulate`; `hilbridge emulate` serves one for other programs).
Even then the host reaches it only through its wire: a pty, or the board's UART bytes.

    with embedded_emulator("seed3dof") as port:      # a realtime pty server
        dev = host.connect(port)
    with lockstep_emulator(drives) as dev:           # a Device on a board stepped in lockstep
        ...
    with lockstep_robot(robot, faults=["loss=0.003"]) as dev:   # a robot's, with faults
        ...
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from host.errors import HilbridgeError
from host.robot import Robot, load_description


@contextlib.contextmanager
def embedded_emulator(robot: Robot | str | Path):
    """A realtime emulator serving a pty, built from the robot description (a built-in name, a
    file, or a Robot): each joint's drive, coupled through the arm when the description has one;
    yields the pty's path. Nothing else of the emulator is touched: the caller talks to it
    through its pty."""
    from sim_device.realtime import PtyServer
    from sim_device.robot import robot_board

    if isinstance(robot, Robot):
        desc = robot.description or load_description(robot.name)
    else:
        desc = load_description(robot)
    try:
        board = robot_board(desc.model())
    except ValueError as exc:
        raise HilbridgeError(f"cannot emulate {desc.name}: {exc}") from None
    with board, PtyServer(board) as server:
        yield server.port


@contextlib.contextmanager
def lockstep_robot(robot: Robot, faults=(), fault_seed: int = 0, retries: int | None = None):
    """The robot description's board (sim_device.robot.robot_board: its drives, coupled through
    its arm) in lockstep, paced UART at the firmware's 1 Mbit/s, `faults` (sim_device/faults.py
    SPECs) drawn from fault_seed; yields a host.device.Device with the robot's joints that
    reaches it only through its wire bytes. retries: the client's (None: its default)."""
    from host.cli.options import DEFAULT_BAUD
    from host.dynamixel.client import DynamixelClient
    from host.dynamixel.device import DynamixelDevice
    from host.tuning.lockstep import LockstepTransport
    from sim_device.robot import robot_board

    desc = robot.description or load_description(robot.name)
    with robot_board(desc.model(), paced_uart=True) as board:
        board.set_fault_seed(fault_seed)
        for spec in faults:
            board.add_fault(spec)
        transport = LockstepTransport(board, baudrate=DEFAULT_BAUD, quantum_s=board.step_s)
        options = {} if retries is None else {"retries": retries}
        client = DynamixelClient(transport, reply_timeout_s=0.01, **options)
        yield DynamixelDevice(client, robot, ids=[j.id for j in robot.joints])


@contextlib.contextmanager
def lockstep_emulator(drives):
    """The emulated firmware on a virtual board in lockstep, one axis per drive (IDs 1..n), paced
    UART at the firmware's 1 Mbit/s; yields a host.device.Device that reaches it only through
    its wire bytes (host.tuning.lockstep.LockstepTransport)."""
    from host.cli.options import DEFAULT_BAUD
    from host.dynamixel.client import DynamixelClient
    from host.dynamixel.device import DynamixelDevice
    from host.tuning.lockstep import LockstepTransport
    from sim_device.board import Board

    with Board(axes=len(drives), motor=drives, paced_uart=True) as board:
        # the firmware's power-on link rate
        transport = LockstepTransport(board, baudrate=DEFAULT_BAUD)
        client = DynamixelClient(transport, reply_timeout_s=0.01)
        yield DynamixelDevice(client, ids=range(1, len(drives) + 1))
