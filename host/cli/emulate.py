"""`hilbridge emulate`: the virtual board on a serial port (a pty) that any program can open.

    $ hilbridge emulate --axes 3 --link /tmp/hilbridge0
    serial: /dev/pts/7
    ...
Prints `serial: <path>` as its first stdout line, makes --link a symlink to it, and serves the
firmware (Dynamixel Protocol 2.0, IDs 1..N) in real time until SIGINT or SIGTERM; then it removes
the link and exits 0.

With --robot and --hand NAME|FILE a virtual hand (sim_device/hand.py; built-in: seed000, seed 000's
teach scenario) takes hold of the arm's end effector its start_s after the emulator starts and
moves it through its points, in step with the plant: run `hilbridge teach record` against it.

With --can [HOST:]PORT the same firmware is also a CANopen CiA 402 bus (node IDs 1..N) served as a
socketcand server on loopback HOST (default 127.0.0.1; PORT 0 picks a free one), announced as the
second line `can: socketcand HOST:PORT channel NAME`; python-can's `socketcand` interface connects
to it unmodified, several clients at once, each seeing every frame the others and the board send.

With --model the axes present a Dynamixel X-series model instead of hilbridge's own table (Model
Number 18498): `--model xm430-w350` for every axis, `--model 1=xl430-w250,3=xl330-m288` per ID
(the others native); a robot description's joints can name theirs (`model = "xm430-w350"`).
docs/compat.md lists what each profile serves.  With --eeprom FILE the board powers on with the
EEPROM saved in FILE (if it exists) and saves its EEPROM there when it stops.

With --trace FILE every packet on the pty (and every frame on the CAN bus) is recorded, decoded,
as JSON lines (`hilbridge sniff --file FILE` prints it, `hilbridge replay FILE` sends it again);
the `serial:` pty is then a recording proxy's, in front of the emulator's own.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import types

from host.cli.command import Command
from host.errors import HilbridgeError, RobotDescriptionError, UsageError
from host.robot import load_description

PROG = "hilbridge emulate"
# the native board's default: the three-joint arm most users drive (the board hosts up to
# FW_MAX_AXES, 6 since the dual-arm study's 6-axis boards)
DEFAULT_AXES = 3


def _one_line_error(self: argparse.ArgumentParser, message: str) -> None:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    sys.exit(2)


def _list_motors() -> int:
    from motor_models.presets import list_presets

    for preset in list_presets():
        aliases = f" (also: {', '.join(preset.aliases)})" if preset.aliases else ""
        print(f"{preset.name}{aliases}: {preset.description}")
    return 0


def _physics_dt_s(args) -> float | None:
    return None if args.physics_dt_us is None else args.physics_dt_us * 1e-6


def _check_avr(args) -> None:
    """What --tier avr cannot do, refused before a board is made: an --elf that is no AVR build
    for a board the tier has (or not --board's chip), a harness or ELF not built here."""
    from sim_device.avr import unavailable_reason
    from sim_device.avr.board import board_of_elf
    from sim_device.avr.serve import AVR_CONTROL_HZ

    if args.elf is not None:
        try:
            board_of_elf(args.elf, args.board)
        except ValueError as exc:
            raise UsageError(f"--elf {exc}") from None
    if (why := unavailable_reason(args.elf)) is not None:
        raise HilbridgeError(f"--tier avr: {why}")
    if args.can is not None:
        raise UsageError("--tier avr: the Mega build has no CAN bus (FW_NO_CAN); drop --can")
    if args.control_hz != AVR_CONTROL_HZ:
        raise UsageError(f"--tier avr: the ELF's control tick is {AVR_CONTROL_HZ:g} Hz "
                         f"(hal_avr.h HB_CONTROL_HZ), got --control-hz {args.control_hz:g}")


def _models(args, n_axes: int) -> list[str | None] | None:
    """--model as one entry per axis (None: native), or None without it."""
    if args.model is None:
        return None
    from sim_device.compat import parse_model_spec

    try:
        return parse_model_spec(args.model, n_axes)
    except ValueError as exc:
        raise UsageError(f"--model {args.model}: {exc}") from None


FIRST_KB = 1024  # the control tables' slots and the profiles' records (fw.c: the layout)


def _saved_eeprom(args) -> bytes | None:
    """The image --eeprom FILE holds; None without --eeprom or before FILE exists."""
    if args.eeprom is None or not os.path.exists(args.eeprom):
        return None
    try:
        with open(args.eeprom, "rb") as f:
            image = f.read()
    except OSError as exc:
        raise HilbridgeError(f"--eeprom {args.eeprom}: {exc.strerror}") from None
    if args.tier == "avr":
        from sim_device.avr.board import AVR_EEPROM_SIZE as size
    else:
        from sim_device.board import NATIVE_EEPROM_SIZE as size
    if len(image) == FIRST_KB < size:  # an avr tier's image, or one saved before the CANopen
        return image + b"\xff" * (size - FIRST_KB)  # records moved above it: the rest erased
    if len(image) != size:
        raise UsageError(f"--eeprom {args.eeprom}: holds {len(image)} bytes, an EEPROM image of "
                         f"the {args.tier} tier is {size} (HAL_EEPROM_SIZE)")
    return image


def _save_eeprom(args, board) -> None:
    if args.eeprom is None:
        return
    try:
        with open(args.eeprom, "wb") as f:
            f.write(board.eeprom_settled())
    except OSError as exc:
        raise HilbridgeError(f"--eeprom {args.eeprom}: {exc.strerror}") from None


def _robot_board(args):
    """The board serving --robot, and what to call it; a description the emulator cannot serve
    is refused as the description's fault (exit 1)."""
    try:
        model = load_description(args.robot).model()
    except ValueError as exc:
        raise RobotDescriptionError(f"--robot {args.robot}: {exc}") from None
    memory = {"models": _models(args, len(model.joints)), "eeprom": _saved_eeprom(args)}
    try:
        if args.tier == "avr":  # the Mega 2560 ELF in simavr, the same arm plant on its pins
            from sim_device.avr.serve import avr_robot_board

            board = avr_robot_board(model, _physics_dt_s(args), elf=args.elf, board=args.board,
                                    **memory)
        else:
            from sim_device.robot import robot_board

            board = robot_board(model, control_hz=args.control_hz,
                                physics_dt_s=_physics_dt_s(args), paced_uart=args.byte_timing,
                                **memory)
    except ValueError as exc:  # either RobotDescriptionError, or what the board refuses
        raise RobotDescriptionError(f"--robot {args.robot}: {exc}") from None
    arm = f"arm {model.arm.name} coupled" if model.arm is not None else "no arm"
    drives = ", ".join(j.drive.motor.name + f" {j.drive.gearbox.ratio:g}:1" for j in model.joints)
    return board, f"robot {model.name} ({drives}; {arm})"


def _axes_board(args):
    """The board of --axes axes of the --motor preset; every refusal is an option's (exit 2)."""
    from motor_models.presets import get_preset

    try:
        preset = get_preset(args.motor)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.tier == "avr":  # the Mega 2560 ELF (or --elf) in simavr (sim_device/avr)
        from sim_device.avr.board import BOARDS
        from sim_device.avr.serve import avr_board, avr_elf

        name, _ = avr_elf(args.elf, args.board)
        axes = args.axes if args.axes is not None else BOARDS[name].axes

        def make():
            return avr_board(axes, preset.drive, _physics_dt_s(args), elf=args.elf,
                             board=args.board, **memory)
    else:
        # The native extension is loaded only when a board is made: other commands need not
        # load it.
        from sim_device.board import Board
        from sim_device.native import FW_MAX_AXES

        axes = args.axes if args.axes is not None else DEFAULT_AXES
        if not 1 <= axes <= FW_MAX_AXES:
            raise UsageError(f"--axes must be 1..{FW_MAX_AXES} (FW_MAX_AXES), got {axes}")

        def make():
            return Board(axes=axes, motor=preset.drive, control_hz=args.control_hz,
                         physics_dt_s=_physics_dt_s(args), paced_uart=args.byte_timing,
                         **memory)
    memory = {"models": _models(args, axes), "eeprom": _saved_eeprom(args)}
    try:
        return make(), preset.name
    except ValueError as exc:  # the axes, rate or step the board's config refuses
        raise UsageError(str(exc)) from None


def _add_faults(board, args) -> list:
    """--fault-seed, then each --fault into the board's schedule (sim_device/faults.py); the
    pty server's own faults (unplug) are returned for it."""
    if not args.fault:
        return []
    from sim_device.faults import PTY_KINDS, parse_fault

    board.set_fault_seed(args.fault_seed)
    served = []
    for spec in args.fault:
        try:
            fault = parse_fault(spec)
            if fault.kind not in PTY_KINDS:
                board.add_fault(fault)
            elif args.trace:
                raise ValueError(f"fault {spec}: --trace's recording proxy keeps its pty; "
                                 f"{fault.kind} needs the emulator's own (drop --trace)")
            else:
                served.append(fault)
        except ValueError as exc:
            board.close()
            raise UsageError(f"--fault: {exc}") from None
    return served


def _on_port(link: str | None):
    """What the server calls when an unplug closes its pty (None) and when a new one is served:
    --link removed and made again, the new path printed as a `serial:` line."""

    def on_port(port: str | None) -> None:
        if port is None:
            if link and os.path.islink(link):
                os.unlink(link)
            return
        if link:
            try:
                _make_link(link, port)
            except HilbridgeError as exc:
                print(f"{PROG}: {exc}", file=sys.stderr, flush=True)
        print(f"serial: {port}", flush=True)

    return on_port


def _make_board(args):
    if args.tier == "avr":
        _check_avr(args)
    elif args.elf is not None or args.board is not None:
        raise UsageError("--elf and --board are for --tier avr")
    if args.hand is not None and (not args.robot or args.tier != "native"):
        raise UsageError("--hand needs --robot with an arm on the native tier")
    board, label = _robot_board(args) if args.robot else _axes_board(args)
    if args.hand is not None:
        try:
            label += _attach_hand(board, args.hand)
        except BaseException:
            board.close()
            raise
    return board, label


def _attach_hand(board, name: str) -> str:
    """The virtual hand of --hand on the board; what to say of it."""
    from sim_device.hand import HandError, load_hand

    try:
        hand = load_hand(name)
        board.attach_hand(hand)
    except (HandError, ValueError) as exc:
        raise HilbridgeError(f"--hand {name}: {exc}") from None
    return (f"; hand {hand.name}: takes hold at {hand.start_s:g} s, {len(hand.points_m)} "
            f"points, done at {hand.duration_s:g} s")


def _can_address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    try:
        number = int(port)
    except ValueError:
        raise UsageError(f"--can {text}: PORT must be a number") from None
    if not 0 <= number < 65536:
        raise UsageError(f"--can {text}: PORT must be 0..65535")
    return (host if sep and host else "127.0.0.1"), number


def _start_can(args):
    """The CAN bus with its socketcand listener, or None without --can."""
    if args.can is None:
        return None
    from sim_device.can_bus import CanBus

    host, port = _can_address(args.can)
    bus = CanBus(channel=args.can_channel)
    try:
        bus.serve_socketcand(host, port)
    except ValueError as exc:  # not a loopback address
        bus.stop()
        raise UsageError(f"--can {args.can}: {exc}") from None
    except OSError as exc:  # the port is taken
        bus.stop()
        raise HilbridgeError(f"--can {args.can}: {exc}") from None
    return bus.start()


def _make_link(link: str, port: str) -> None:
    if os.path.islink(link):
        os.unlink(link)  # a stale link from an earlier run
    elif os.path.lexists(link):
        raise HilbridgeError(f"--link {link}: exists and is not a symlink")
    try:
        os.symlink(port, link)
    except OSError as exc:
        raise HilbridgeError(f"--link {link}: {exc.strerror}") from None


def _remove_link(link: str, port: str) -> None:
    try:
        if os.path.islink(link) and os.readlink(link) == port:
            os.unlink(link)
    except OSError:
        pass


def _shutdown(server, board, args, port: str, can_bus=None) -> None:
    try:
        server.stop()
    except OSError as exc:
        raise HilbridgeError(f"{exc.strerror}: {port}") from None
    finally:
        if can_bus is not None:
            can_bus.stop()
        if args.link:
            _remove_link(args.link, server.port or port)
        if args.fault:  # the server has stopped: the log is the board's alone now
            events = sorted([*board.fault_events(), *server.events], key=lambda e: e.t_s)
            for event in events:
                print(f"fault: {event}", file=sys.stderr)
        try:
            _save_eeprom(args, board)
        finally:
            board.close()


def _models_label(board) -> str:
    """What the axes present, for the banner."""
    from sim_device.compat import NATIVE, config_models

    names = config_models(board.eeprom(), board.n_axes)
    if not any(names):
        return ""
    return ", models: " + ", ".join(f"{k + 1}={n or NATIVE}" for k, n in enumerate(names))


# the CAN tap shares the interpreter with the CAN hub: it takes its frames in batches
# (host.wire.trace.CanTap)
TRACE_CAN_BATCH_S = 0.02


def _start_trace(path: str, port: str, can_bus):
    """A recording proxy in front of the emulator's pty (and a tap on its CAN bus) writing the
    trace at path; (the recorder, the proxy's pty)."""
    from host.wire.proxy import RecordingProxy

    recorder = RecordingProxy(port, trace=path, source=PROG)
    proxy_port = recorder.start()
    if can_bus is not None:  # the hub relays every frame to a joined virtual bus: tap its channel
        import can

        channel = f"hilbridge-trace-{os.getpid()}"
        can_bus.join_virtual(channel)
        tap_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        recorder.watch_can(tap_bus, own=True, batch_s=TRACE_CAN_BATCH_S)
    return recorder, proxy_port


class Emulate(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        # argparse's own errors print the usage too; this command promises one line.
        p.error = types.MethodType(_one_line_error, p)
        p.add_argument("--axes", type=int,
                       help=f"axes = Dynamixel IDs 1..N (default {DEFAULT_AXES}, most the "
                            "firmware's FW_MAX_AXES, 6; on --tier avr the board's: Mega 3, Uno 2)")
        p.add_argument("--motor", default="seed004", help="drive preset (see --list-motors)")
        p.add_argument("--robot", metavar="NAME|FILE",
                       help="serve a robot description instead of --axes/--motor: its joints' "
                            "drives (IDs 1..N), coupled through its arm's dynamics when it has DH "
                            "rows (built-ins: seed3dof, faraman-ac2, faraman-at2, "
                            "hilbridge-3axis)")
        p.add_argument("--hand", metavar="NAME|FILE",
                       help="with --robot: a virtual hand moves the arm's end effector (built-in: "
                            "seed000)")
        p.add_argument("--list-motors", action="store_true",
                       help="list the drive presets and exit")
        p.add_argument("--link", help="also make this path a symlink to the pty")
        p.add_argument("--control-hz", type=float, default=1000.0,
                       help="firmware control-tick rate")
        p.add_argument("--physics-dt-us", type=float,
                       help="physics step upper bound, us (default 50; 100 for a robot with an "
                            "arm)")
        p.add_argument("--tier", choices=("native", "avr"), default="native",
                       help="native: the host build; avr: the Mega 2560 ELF run in simavr "
                            "(make firmware-avr avr-sim)")
        p.add_argument("--elf", metavar="FILE",
                       help="--tier avr: run this build of the sketch (an ATmega2560 or "
                            "ATmega328P ELF; default: the checkout's build/avr/hilbridge-mega.elf)")
        p.add_argument("--board", choices=("mega", "uno"),
                       help="--tier avr: the board the ELF is for (default: the ELF's chip; "
                            "without --elf the checkout's build for it)")
        p.add_argument("--can", metavar="[HOST:]PORT",
                       help="also serve the CANopen bus as socketcand on loopback HOST:PORT "
                            "(0: free)")
        p.add_argument("--can-channel", default="can0", metavar="NAME",
                       help="the socketcand channel (bus name) clients open (default can0)")
        p.add_argument("--model", metavar="NAME|ID=NAME,...",
                       help="present a Dynamixel X-series model (xm430-w350, xl430-w250, "
                            "xl330-m288, xl330-m077; native: hilbridge's own) on every axis, "
                            "or per ID (docs/compat.md)")
        p.add_argument("--eeprom", metavar="FILE",
                       help="power on with the EEPROM saved in FILE (if it exists), save it "
                            "there on exit")
        p.add_argument("--byte-timing", action="store_true",
                       help="native tier: bytes take their wire time both ways at the Baud Rate "
                            "item's speed (10 bits a byte, 8N1) and a status waits Return Delay "
                            "Time (default: at once; the avr tier always times them)")
        p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                       help="a fault on purpose, KIND[:ID][=VALUE][@START[+DURATION]] (repeat; "
                            "docs/faults.md), e.g. loss=0.01, stall:2@1+0.5, supply=5@2+0.1, "
                            "unplug@2+1 (with --link)")
        p.add_argument("--fault-seed", type=int, default=0, metavar="N",
                       help="the faults' random draws from this seed (default 0)")
        p.add_argument("--trace", metavar="FILE",
                       help="record every packet (and, with --can, every CAN frame) decoded, as "
                            "JSON lines in FILE (see `hilbridge sniff`); the pty printed is then "
                            "a recording proxy's in front of the emulator's own")

    def run(self, args) -> int:
        if args.list_motors:
            return _list_motors()
        from sim_device.realtime import PtyServer

        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        board, label = _make_board(args)
        label += _models_label(board)  # read before the serving thread owns the board
        try:
            unplugs = _add_faults(board, args)
            can_bus = _start_can(args)
        except BaseException:
            board.close()
            raise
        if args.tier == "avr":
            from sim_device.avr.serve import AvrPtyServer as PtyServer
        server = PtyServer(board, can=can_bus,
                           unplugs=unplugs, on_port=_on_port(args.link))
        port = server.start()
        recorder = None
        try:
            if args.trace:
                recorder, port = _start_trace(args.trace, port, can_bus)
            if args.link:
                _make_link(args.link, port)
            print(f"serial: {port}", flush=True)
            if can_bus is not None:
                host, can_port = can_bus.address
                print(f"can: socketcand {host}:{can_port} channel {can_bus.channel}", flush=True)
            print(f"axes: {board.n_axes} (Dynamixel IDs 1..{board.n_axes}), motor: {label}, "
                  f"control {1.0 / board.tick_s:g} Hz, physics step {board.step_s * 1e6:g} us",
                  flush=True)
            while not stop.wait(0.5):
                if not server.running or (recorder is not None and not recorder.running):
                    break
        finally:
            if recorder is not None:
                recorder.stop()
            _shutdown(server, board, args, port, can_bus)
        if recorder is not None and recorder.error is not None:
            raise HilbridgeError(f"--trace {args.trace}: {recorder.error}")
        return 0
