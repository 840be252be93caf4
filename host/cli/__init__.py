"""hilbridge: drive a Dynamixel 2.0 or CANopen device (emulated or real) from the shell.

The port is any pyserial port or URL (/dev/ttyUSB0, /dev/pts/3, socket://host:port); --port or the
HILBRIDGE_PORT environment variable gives it. Over CAN (CANopen CiA 402, node IDs = axis IDs):
`--transport can --can-interface I --can-channel C [--can-host H --can-port P]` for any python-can
interface, or a URL as the port: socketcand://127.0.0.1:29536/can0, virtual://NAME, socketcan://can0.
Positions are encoder counts at the motor shaft unless a joint description applies (the built-in
one for hilbridge devices, or --robot FILE).

Exit status: 0 done; 2 the command line is wrong (argparse refused it, or the command's own checks
did: an option value or combination that makes no sense, an unknown item, preset or method name);
1 a well-formed command was refused by what it reached (the port or the device, a limit, a file or
a robot description) or a tuning method failed; 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass

from host.errors import HilbridgeError, UnknownItem, UsageError

EXIT_OK, EXIT_REFUSED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


@dataclass(frozen=True)
class CommandInfo:
    """Where a command lives: its module (imported only when the command runs) and class."""

    module: str
    cls: str
    summary: str


# pip's commands_dict: name -> (module, class, summary); `hilbridge ping` imports host.cli.axes
# only, never python-control (host.cli.tune) or the emulator (host.cli.emulate).
COMMANDS: dict[str, CommandInfo] = {
    "ping": CommandInfo("host.cli.axes", "Ping", "list the devices on the port"),
    "state": CommandInfo("host.cli.axes", "State", "positions, velocities, PWM, hardware errors"),
    "goal": CommandInfo("host.cli.axes", "Goal", "send one joint goal"),
    "goals": CommandInfo("host.cli.axes", "Goals",
                         "send several joint goals at once (SYNC_WRITE)"),
    "set": CommandInfo("host.cli.axes", "Set", "write a control-table item"),
    "get": CommandInfo("host.cli.axes", "Get", "read a control-table item"),
    "move": CommandInfo("host.cli.move", "Move", "move the end effector to a Cartesian point"),
    "path": CommandInfo("host.cli.move", "FollowPath",
                        "run a timed sequence of Cartesian points and plot it"),
    "fk": CommandInfo("host.cli.kinematics", "Fk",
                      "forward kinematics: joint angles (rad) -> end-effector xyz (m)"),
    "ik": CommandInfo("host.cli.kinematics", "Ik",
                      "inverse kinematics: end-effector xyz (m) -> joint angles (rad)"),
    "plan": CommandInfo("host.cli.plan", "Plan",
                        "plan a collision-free path on a map or for the arm (RRT, PRM, A*)"),
    "demo": CommandInfo("host.cli.demo", "Demo",
                        "move the emulated arm through a few Cartesian points"),
    "tune": CommandInfo("host.cli.tune", "Tune", "design position-loop gains (ZN, relay, pole "
                                                 "placement, margin), verify on a device"),
    "emulate": CommandInfo("host.cli.emulate", "Emulate", "serve the virtual board on a pty"),
    "eds": CommandInfo("host.cli.eds", "Eds",
                       "write the axis' CANopen EDS (CiA 306) to stdout or a file"),
    "sniff": CommandInfo("host.cli.sniff", "Sniff",
                         "decode every packet and CAN frame between a program and a device"),
    "proxy": CommandInfo("host.cli.proxy", "Proxy",
                         "a pty in front of a device that records its traffic to a trace"),
    "replay": CommandInfo("host.cli.replay", "Replay",
                          "replay a recorded trace and compare the answers"),
    "impedance": CommandInfo("host.cli.impedance", "Impedance",
                             "move the end effector under impedance control (Current mode)"),
    "teach": CommandInfo("host.cli.teach", "Teach",
                         "teach by hand: record points where the arm rests, play them back"),
    "study": CommandInfo("host.cli.study", "Study",
                         "run a study (teach, bees, energy, montecarlo): its figures, plots"),
}


def _chosen(argv: list[str]) -> str | None:
    """The command argv names (its first word that is not an option), if it is one."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in COMMANDS else None


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """The parser for argv: every command listed with its summary, only the chosen one's module
    imported and its arguments added."""
    parser = argparse.ArgumentParser(
        prog="hilbridge", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    chosen = _chosen(argv)
    for name, info in COMMANDS.items():
        if name != chosen:
            sub.add_parser(name, help=info.summary)
            continue
        command = getattr(importlib.import_module(info.module), info.cls)()
        p = sub.add_parser(
            name, help=info.summary, description=command.description or info.summary,
            formatter_class=(argparse.RawDescriptionHelpFormatter if command.raw_description
                             else argparse.HelpFormatter),
        )
        command.add_arguments(p)
        p.set_defaults(run=command.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)  # refused: argparse's line, exit 2
    try:
        return int(args.run(args) or EXIT_OK)
    except BrokenPipeError:  # output piped into head & co.
        return EXIT_OK
    except (UsageError, UnknownItem) as exc:
        _error(args, exc)
        return EXIT_USAGE
    except (HilbridgeError, OSError) as exc:
        _error(args, exc)
        return EXIT_REFUSED
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


def _error(args: argparse.Namespace, exc: BaseException) -> None:
    print(f"hilbridge {args.command}: error: {exc}", file=sys.stderr)
