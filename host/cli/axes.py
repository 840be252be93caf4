"""The device commands: ping, state, goal, goals, set, get (`hilbridge COMMAND --help`).

Each opens the port (host.connect: a serial port or pyserial URL is the Dynamixel face, a CAN URL
or --transport can the CANopen face), does one thing through the Device API and prints it, as text
or with --json as one JSON object.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from host import control_table as ct
from host.cli.command import Command, json_text
from host.cli.options import add_link_options, finite, link_kwargs, non_negative, positive
from host.client import resolve_item
from host.connect import connect
from host.device import MODE_NAMES, AxisState, Device
from host.errors import (
    DataLimitError,
    DataRangeError,
    DeviceError,
    HilbridgeError,
    PortNotFound,
    UsageError,
)

PROGRESS_PERIOD_S = 0.5
DEFAULT_TOL_COUNTS = 20


# -- helpers -------------------------------------------------------------------------------------


def add_port_options(p: argparse.ArgumentParser) -> None:
    add_link_options(p)
    p.add_argument(
        "--robot",
        metavar="FILE",
        help="robot description TOML for joint units (default: built-in, hilbridge devices)",
    )
    p.add_argument("--json", action="store_true", help="print data as JSON")
    can = p.add_argument_group("CAN (CANopen CiA 402)")
    can.add_argument("--transport", choices=("serial", "can"),
                     help="serial (Dynamixel 2.0) or can (default: can for a CAN URL as --port)")
    can.add_argument("--can-interface", metavar="I",
                     help="python-can interface: socketcand (default), socketcan, virtual, ...")
    can.add_argument("--can-channel", metavar="C", help="CAN channel (default can0)")
    can.add_argument("--can-host", metavar="H", help="socketcand server (default 127.0.0.1)")
    can.add_argument("--can-port", type=int, metavar="P", help="socketcand port (default 29536)")


def connect_args(args) -> Device:
    """host.connect with the port options of add_port_options (--transport serial|can picks
    the face; default: can for a CAN URL or --can-* options)."""
    from host.canopen.bus import is_can_url

    can_options = {f"can_{k}": getattr(args, f"can_{k}")
                   for k in ("interface", "channel", "host", "port")}
    can_given = any(v is not None for v in can_options.values())
    transport = args.transport or ("can" if is_can_url(args.port) or can_given else "serial")
    if transport == "can":
        return connect(
            args.port if is_can_url(args.port) else None,  # not a serial $HILBRIDGE_PORT
            face="canopen",
            robot=args.robot or "default",
            **link_kwargs(args),
            **can_options,
        )
    if can_given:
        raise UsageError("--can-* options need --transport can")
    if not args.port:
        raise PortNotFound("no port: give --port or set HILBRIDGE_PORT")
    return connect(
        args.port,
        face="dynamixel",
        robot=args.robot or "default",
        baudrate=args.baud,
        **link_kwargs(args),
    )


def _emit(args, data: dict, text: str) -> None:
    print(json_text(data) if args.json else text)


class Progress:
    """Progress lines on stderr for waits longer than PROGRESS_PERIOD_S."""

    def __init__(self, what: str, goals: dict[int, int]):
        self.what = what
        self.goals = goals
        self.next_t = PROGRESS_PERIOD_S

    def __call__(self, states: dict[int, AxisState], elapsed: float) -> None:
        if elapsed < self.next_t:
            return
        self.next_t = elapsed + PROGRESS_PERIOD_S
        errs = ", ".join(
            f"ID {i} {abs(states[i].position - g)} counts off" for i, g in self.goals.items()
        )
        print(f"{self.what}: {elapsed:.1f} s, {errs}", file=sys.stderr, flush=True)


def _tolerance_counts(dev: Device, dxl_id: int, tol: float | None, unit: str) -> float:
    if tol is None:
        return DEFAULT_TOL_COUNTS
    if unit == "counts":
        return tol
    joint = dev.axis(dxl_id).joint
    rad = math.radians(tol) if unit == "deg" else tol
    return rad * joint.counts_per_rad


def _goal_counts(dev: Device, dxl_id: int, value: float, unit: str) -> int:
    if unit == "counts":
        return dev.goal_counts(dxl_id, value)
    return dev.goal_counts(dxl_id, rad=math.radians(value) if unit == "deg" else value)


def _explain(dev: Device, dxl_id: int, item, value: int, exc: DeviceError) -> HilbridgeError:
    """The device's refusal of a write (Data Limit / Data Range), naming the limit it ran into."""
    if item is ct.GOAL_POSITION:
        lo = dev.client.read_item(dxl_id, ct.MIN_POSITION_LIMIT)
        hi = dev.client.read_item(dxl_id, ct.MAX_POSITION_LIMIT)
        if not lo <= value <= hi:
            return HilbridgeError(
                f"{exc}: goal_position {value} is outside [min_position_limit {lo}, "
                f"max_position_limit {hi}]"
            )
    return HilbridgeError(f"{exc}: {item.name} = {value}, its range is [{item.min}, {item.max}]")


def _ensure_torque(dev: Device, ids) -> None:
    for i in ids:
        if not dev.axis(i).read("torque_enable"):
            dev.axis(i).enable()
            print(f"torque enabled on ID {i}", file=sys.stderr)


def _wait(dev: Device, args, goals: dict[int, int], tol_counts: dict[int, float]) -> dict:
    progress = Progress("waiting for goal", goals)
    return dev.wait_reached(goals, tol=tol_counts, timeout=args.timeout, on_poll=progress)


def _add_verify_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--verify", action="store_true",
                   help=f"read {what} back after writing: an error naming the item, the value "
                        "written and the value read when they differ")


def _add_wait_options(p: argparse.ArgumentParser) -> None:
    _add_verify_option(p, "Goal Position")
    p.add_argument("--wait", action="store_true", help="wait until the goal is reached")
    p.add_argument(
        "--tol",
        type=non_negative(float),
        help="tolerance for --wait, in the goal's unit (default: 20 counts)",
    )
    p.add_argument(
        "--timeout",
        type=positive(float),
        default=10.0,
        metavar="S",
        help="with --wait: give up after S seconds (default 10)",
    )


# -- commands ------------------------------------------------------------------------------------


class Ping(Command):
    description = (
        "Broadcast PING: every axis' ID, model number, firmware version and operating mode."
    )

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        add_port_options(p)
        p.add_argument("--id", type=int, help="only this ID")

    def run(self, args) -> int:
        with connect_args(args) as dev:
            rows = []
            for i, axis in dev.axes.items():
                if args.id is not None and i != args.id:
                    continue
                rows.append(
                    {
                        "id": i,
                        "model": axis.info.model,
                        "firmware": axis.info.firmware,
                        "mode": axis.mode(),
                    }
                )
            if args.id is not None and not rows:
                dev.axis(args.id)  # raises UnknownAxis
            text = "\n".join(
                [f"{'ID':>3} {'model':>6} {'firmware':>8}  mode"]
                + [f"{r['id']:>3} {r['model']:>6} {r['firmware']:>8}  {r['mode']}" for r in rows]
            )
            _emit(args, {"devices": rows}, text)
        return 0


def _or_dash(value) -> str:
    return "-" if value is None else str(value)


def _state_text(states: dict[int, AxisState]) -> str:
    lines = [f"{'ID':>3} {'position':>10} {'velocity':>10} {'pwm':>5} {'hw_err':>6} {'rad':>9}"]
    for s in states.values():
        rad = f"{s.position_rad:9.4f}" if s.joint is not None else f"{'-':>9}"
        lines.append(
            f"{s.id:>3} {s.position:>10} {s.velocity:>10} {_or_dash(s.pwm):>5} "
            f"{s.hardware_error:>#6x} {rad}"
        )
    return "\n".join(lines)


class State(Command):
    description = (
        "Present position (counts, and rad where a joint description applies), velocity "
        "(counts/s), PWM (885 = 100 %%) and Hardware Error Status of the axes (one SYNC_READ)."
    )

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        add_port_options(p)
        p.add_argument("--id", type=int, help="only this ID")
        p.add_argument("--watch", type=positive(float, at_least=0.001, at_most=1000),
                       metavar="HZ", help="refresh HZ times a second")
        p.add_argument("--count", type=positive(int), metavar="N",
                       help="with --watch: stop after N samples")

    def run(self, args) -> int:
        with connect_args(args) as dev:
            ids = None if args.id is None else [args.id]
            if args.watch is None:
                states = dev.read_state(ids)
                _emit(args, {"axes": [s.as_dict() for s in states.values()]},
                      _state_text(states))
                return 0
            period = 1.0 / args.watch
            n = 0
            next_t = time.monotonic()
            while args.count is None or n < args.count:
                states = dev.read_state(ids)
                if args.json:
                    print(
                        json_text(
                            {
                                "t": states[next(iter(states))].t,
                                "axes": [s.as_dict() for s in states.values()],
                            }
                        ),
                        flush=True,
                    )
                else:
                    print(_state_text(states) + "\n", flush=True)
                n += 1
                next_t += period
                time.sleep(max(0.0, next_t - time.monotonic()))
        return 0


def _goal_unit(args) -> tuple[float, str]:
    for unit in ("counts", "rad", "deg"):
        value = getattr(args, unit, None)
        if value is not None:
            return value, unit
    return 0.0, "counts"


class Goal(Command):
    description = (
        "Write Goal Position of one axis (switching torque on if it is off). Values outside "
        "the joint's limits are refused before sending; outside the device's position limits "
        "the device refuses them."
    )

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        add_port_options(p)
        p.add_argument("--id", type=int, required=True, help="axis ID")
        unit = p.add_mutually_exclusive_group(required=True)
        unit.add_argument("--counts", type=finite, help="goal in encoder counts")
        unit.add_argument("--rad", type=finite, help="goal in joint radians")
        unit.add_argument("--deg", type=finite, help="goal in joint degrees")
        _add_wait_options(p)

    def run(self, args) -> int:
        value, unit = _goal_unit(args)
        with connect_args(args) as dev:
            axis = dev.axis(args.id)
            counts = _goal_counts(dev, args.id, value, unit)
            _ensure_torque(dev, [args.id])
            try:
                axis.goal_position(counts, verify=args.verify)
            except (DataLimitError, DataRangeError) as exc:
                raise _explain(dev, args.id, ct.GOAL_POSITION, counts, exc) from None
            result = {"id": args.id, "goal": counts}
            if axis.joint is not None:
                result["goal_rad"] = axis.joint.to_rad(counts)
            text = f"ID {args.id}: goal {counts} counts" + (
                f" ({result['goal_rad']:.4f} rad)" if "goal_rad" in result else ""
            )
            if args.wait:
                tol = _tolerance_counts(dev, args.id, args.tol, unit)
                t0 = time.monotonic()
                state = _wait(dev, args, {args.id: counts}, {args.id: tol})[args.id]
                result.update(
                    position=state.position,
                    error=state.position - counts,
                    elapsed_s=round(time.monotonic() - t0, 3),
                )
                text += (
                    f"\nreached {state.position} counts (error {result['error']}) "
                    f"in {result['elapsed_s']:.2f} s"
                )
            _emit(args, result, text)
        return 0


def _parse_pairs(pairs: list[str]) -> dict[int, float]:
    goals = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        try:
            if not sep:
                raise ValueError
            dxl_id, goal = int(key), float(value)
        except ValueError:
            raise UsageError(f"expected ID=VALUE, got {pair!r}") from None
        if not math.isfinite(goal):
            raise UsageError(f"the goal of ID {dxl_id} must be a finite number, got {value}")
        if dxl_id in goals:
            raise UsageError(f"ID {dxl_id} is given twice ({pair!r})")
        goals[dxl_id] = goal
    return goals


class Goals(Command):
    description = "Goal Position of several axes in one SYNC_WRITE packet."

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        add_port_options(p)
        p.add_argument("pairs", nargs="+", metavar="ID=VALUE", help="e.g. 1=2048 2=-1024")
        p.add_argument(
            "--unit",
            choices=("counts", "rad", "deg"),
            default="counts",
            help="unit of the values (default counts)",
        )
        _add_wait_options(p)

    def run(self, args) -> int:
        goals_in = _parse_pairs(args.pairs)
        with connect_args(args) as dev:
            goals = {i: _goal_counts(dev, i, v, args.unit) for i, v in goals_in.items()}
            _ensure_torque(dev, goals)
            dev.sync_goals(goals, verify=args.verify)
            rows = [{"id": i, "goal": c} for i, c in goals.items()]
            text = "SYNC_WRITE goal_position: " + ", ".join(
                f"ID {i} = {c}" for i, c in goals.items())
            if args.wait:
                tols = {i: _tolerance_counts(dev, i, args.tol, args.unit) for i in goals}
                states = _wait(dev, args, goals, tols)
                for r in rows:
                    s = states[r["id"]]
                    r.update(position=s.position, error=s.position - r["goal"])
                text += "\n" + "\n".join(
                    f"ID {r['id']}: reached {r['position']} (error {r['error']})" for r in rows
                )
            _emit(args, {"goals": rows}, text)
        return 0


def _item_value(item, text: str, si: bool) -> int:
    try:
        if si:
            return item.from_si(float(text))
        return int(text, 0)
    except (ValueError, OverflowError):  # (OverflowError: an infinite SI value)
        kind = "a number" if si else "an integer (device units; --si for SI units)"
        raise UsageError(f"{item.name}: value {text!r} is not {kind}") from None


class Set(Command):
    description = (
        "Write any control-table item by name (see `hilbridge get --list`). VALUE is in device "
        "units, or SI units with --si. Values outside the item's range are refused before "
        "sending unless --no-check."
    )

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        add_port_options(p)
        p.add_argument("--id", type=int, required=True, help="axis ID")
        p.add_argument("name", metavar="NAME", help="item name, e.g. profile_velocity")
        p.add_argument("value", metavar="VALUE")
        p.add_argument("--si", action="store_true", help="VALUE is in SI units")
        p.add_argument("--no-check", action="store_true",
                       help="send without the host-side checks")
        _add_verify_option(p, "the item")

    def run(self, args) -> int:
        item = resolve_item(args.name)
        value = _item_value(item, args.value, args.si)
        if not args.no_check:
            if not item.writable:
                raise UsageError(f"{item.name} is read-only")
            item.check(value)
        with connect_args(args) as dev:
            dev.axis(args.id)
            try:
                dev.client.write(args.id, item.address, item.encode(value), verify=args.verify)
            except (DataLimitError, DataRangeError) as exc:
                raise _explain(dev, args.id, item, value, exc) from None
            _emit(
                args,
                {"id": args.id, "item": item.name, "value": value},
                f"ID {args.id}: {item.name} = {value}",
            )
        return 0


def _item_dict(item) -> dict:
    return {
        k: getattr(item, k)
        for k in ("name", "address", "size", "signed", "area", "access", "default", "min", "max")
    } | {"unit": item.unit, "scale": item.scale, "si_unit": item.si_unit}


class Get(Command):
    description = (
        "Read any control-table item by name; --list prints the table (no port needed)."
    )

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        add_port_options(p)
        p.add_argument("--id", type=int, default=1, help="axis ID (default 1)")
        p.add_argument("name", metavar="NAME", nargs="?", help="item name, e.g. present_position")
        p.add_argument("--list", action="store_true", help="list the control table")

    def run(self, args) -> int:
        if args.list:
            if args.json:
                print(json_text({"items": [_item_dict(i) for i in ct.ITEMS]}))
            else:
                print("\n".join(i.describe() for i in ct.ITEMS))
            return 0
        if args.name is None:
            raise UsageError("give an item NAME (or --list)")
        item = resolve_item(args.name)
        with connect_args(args) as dev:
            dev.axis(args.id)
            value = dev.client.read_item(args.id, item)
            data = {"id": args.id, "item": item.name, "value": value}
            text = f"ID {args.id}: {item.name} = {value}" + (f" {item.unit}" if item.unit else "")
            if item.si_unit and item.scale != 1.0:
                data.update(si=item.to_si(value), si_unit=item.si_unit)
                text += f" ({item.to_si(value):g} {item.si_unit})"
            if item is ct.OPERATING_MODE:
                text += f" ({MODE_NAMES.get(value, 'unknown')})"
            _emit(args, data, text)
        return 0
