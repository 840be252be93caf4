"""connect(): open a device on any face, python-can's Bus(interface=...) style.

    import host
    dev = host.connect("/dev/pts/3")                              # Dynamixel 2.0 (pyserial)
    dev = host.connect("socketcand://127.0.0.1:29536/can0")       # CANopen CiA 402 (python-can)
    dev = host.connect(None, face="canopen", can_interface="socketcan", can_channel="can0")

FACES names each face's Device class as "module:Class", imported only when the face is used (as
python-can's BACKENDS), so a serial session never loads python-can or canopen. Two words keep
the two meanings apart: the *face* is the protocol (dynamixel, canopen), the link options say
how the link is opened (the Dynamixel face's byte `transport` and `baudrate`; the CANopen face's
python-can `can_interface`, `can_channel`, `can_host`, `can_port`).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Iterable
from pathlib import Path

from host import control_table as ct
from host.canopen.bus import is_can_url
from host.device import Device
from host.errors import UsageError
from host.robot import Robot, default_robot, load_robot

FACES: dict[str, str] = {
    "dynamixel": "host.dynamixel.device:DynamixelDevice",
    "canopen": "host.canopen.device:CanDevice",
}


def face_class(face: str) -> type[Device]:
    """The Device class of a face (FACES), imported now."""
    try:
        module, cls = FACES[face].split(":")
    except KeyError:
        raise UsageError(f"unknown face {face!r} (known: {', '.join(FACES)})") from None
    return getattr(importlib.import_module(module), cls)


def face_of(port: str | None, link_options: dict) -> str:
    """The face a port names: canopen for a CAN URL (socketcand://, virtual://, socketcan://...)
    or CAN link options, dynamixel for anything else (a serial port, a pyserial URL)."""
    if is_can_url(port) or any(k.startswith("can_") for k in link_options):
        return "canopen"
    return "dynamixel"


def connect(
    port: str | None = None,
    *,
    face: str | None = None,
    robot: Robot | str | Path | None = "default",
    ids: Iterable[int] | None = None,
    timeout_s: float = 0.1,
    interface: str | None = None,
    retries: int | None = None,
    **link_options,
) -> Device:
    """Open `port` on `face` (default: the face the port names, face_of) and find its axes
    (a scan, or a ping of each of `ids`).

    Dynamixel (port: any pyserial port or URL): link options transport="serial" (a name in
    host.transport.TRANSPORTS) and baudrate. CANopen (port: a CAN URL, socketcand://HOST:PORT/
    CHANNEL, virtual://NAME, socketcan://can0, or None): can_interface, can_channel, can_host,
    can_port fill in or override the URL. `interface` is the older spelling: interface="can" is
    face="canopen", any other value the Dynamixel face's transport.

    robot: a Robot, a robot description (a path or a built-in name), "default" (the built-in
    3-axis description, applied when the device reports hilbridge's model number) or None
    (counts only).

    retries: how often a request whose answer is lost is sent again where that is safe (None:
    the face's default; host.dynamixel.client.RETRY_SAFE, docs/faults.md); the Dynamixel face
    also reopens a vanished port for reopen_timeout_s (a link option, default 5 s).
    """
    if interface == "can":
        face = face or "canopen"
    elif interface is not None:
        link_options.setdefault("transport", interface)
    if not timeout_s > 0 or not math.isfinite(timeout_s):
        raise UsageError(f"timeout_s must be a positive number of seconds, got {timeout_s!r}")
    if retries is not None:
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise UsageError(f"retries must be an integer >= 0, got {retries!r}")
        link_options["retries"] = retries
    device_cls = face_class(face or face_of(port, link_options))
    client = device_cls.open_client(port, timeout_s=timeout_s, **link_options)
    try:
        desc = None
        if isinstance(robot, Robot):
            desc = robot
        elif robot is not None and robot != "default":
            desc = load_robot(robot)
        device = device_cls(client, desc, ids=ids)
        if robot == "default" and all(
            a.info.model == ct.CT_MODEL_NUMBER for a in device.axes.values()
        ):
            device.robot = default_robot()
            for a in device.axes.values():
                a.joint = device.robot.get(a.id)
        return device
    except BaseException:
        client.close()
        raise
