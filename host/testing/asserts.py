"""The assertions a protocol test needs; when one fails, its message shows the last packets on
the wire, decoded.

    assert_reached(dev, {1: 4000}, tol=20, within_s=2)     # a host Device, or a lockstep board
    with assert_device_error(DataRangeError):              # the device must refuse this
        dev.axis(1).goal_position(100)
    assert_status(board.transact(packet), error=4)         # a raw status packet's ERROR field
    assert_all_answered()                                  # no request left without its answer
    assert_replays("golden.jsonl", hilbridge_emulator)     # a recorded session still holds

wire= names where the packets come from: anything with .wire() -> list of host.wire.trace.Entry
(the hilbridge_emulator and hilbridge_board fixtures), or a list of entries. By default it is the
wires the running test's hilbridge fixtures registered (watch()).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass

from host.dynamixel.protocol import StatusParser
from host.errors import DeviceError, HilbridgeError, WaitTimeout
from host.wire.dynamixel import ERROR_NAMES
from host.wire.trace import Entry, format_entries

TAIL_PACKETS = 12  # packets a failure message shows
_WATCHED: list = []


class WireAssertionError(AssertionError):
    """An assertion of this module failed; its message already shows the wire."""


def watch(source) -> None:
    """Make source (an object with .wire()) a default wire of the helpers until unwatch()."""
    _WATCHED.append(source)


def unwatch(source) -> None:
    if source in _WATCHED:
        _WATCHED.remove(source)


def _sources(wire) -> list[tuple[str, list[Entry]]]:
    if wire is None:
        return [(getattr(s, "wire_name", "the wire"), s.wire()) for s in _WATCHED]
    if hasattr(wire, "wire"):
        return [(getattr(wire, "wire_name", "the wire"), wire.wire())]
    return [("the wire", list(wire))]


def last_packets(n: int = TAIL_PACKETS, wire=None) -> str:
    """The last n packets of each wire, one decoded line each."""
    parts = []
    for name, entries in _sources(wire):
        tail = entries[-n:] if n else []
        head = (f"last {len(tail)} of {len(entries)} packets on {name}:" if entries
                else f"no packets on {name}")
        parts.append("\n".join([head, format_entries(tail)]).rstrip())
    return "\n\n".join(parts) or "(no hilbridge wire is watched: pass wire=)"


def _fail(message: str, wire) -> WireAssertionError:
    return WireAssertionError(f"{message}\n\n{last_packets(wire=wire)}")


# -- goals --
def _is_board(target) -> bool:
    return callable(getattr(target, "step", None)) and callable(getattr(target, "axis_state",
                                                                        None))


def assert_reached(target, goals: Mapping[int, int] | None = None,
                   tol: float | Mapping[int, float] = 20, within_s: float = 2.0, wire=None):
    """Every axis within tol counts of its goal within within_s seconds.

    target: a host Device (host.connect; realtime: Device.wait_reached polls it, goals default
    to the goals it last sent) or a lockstep board (the test's clock: the board is stepped a
    control tick at a time and the shaft's encoder count checked; goals default to the Goal
    Position each axis holds). Returns the final states (the Device's AxisStates, or the board's
    {id: axis_state})."""
    if _is_board(target):
        return _board_reached(target, goals, tol, within_s, wire)
    try:
        return target.wait_reached(goals, tol=tol, timeout=within_s)
    except WaitTimeout as exc:
        raise _fail(str(exc), wire) from None


def _board_reached(board, goals, tol, within_s, wire) -> dict:
    if goals is None:
        if not callable(getattr(board, "table_read", None)):
            raise ValueError("this board cannot show its goals: pass goals=")
        from host import control_table as ct

        goal = ct.GOAL_POSITION
        goals = {i + 1: board.table_read(i, goal.address, goal.size, signed=goal.signed)
                 for i in range(board.n_axes)}
    tols = tol if isinstance(tol, Mapping) else dict.fromkeys(goals, tol)
    deadline = board.time_s + within_s
    while True:
        states = {i: board.axis_state(i - 1) for i in goals}
        errors = {i: abs(states[i].count - g) for i, g in goals.items()}
        if all(e <= tols[i] for i, e in errors.items()):
            return states
        if board.time_s >= deadline:
            worst = max(errors, key=errors.get)
            raise _fail(f"goal not reached within {within_s:g} s of board time: ID {worst} is at "
                        f"{states[worst].count} counts, {errors[worst]} from its goal "
                        f"{goals[worst]} (tolerance {tols[worst]:g})", wire)
        board.step(board.tick_s)


# -- errors --
def _code(expected) -> int:
    if isinstance(expected, int):
        return expected
    if isinstance(expected, type) and issubclass(expected, DeviceError):
        return expected.code
    raise TypeError(f"expected a DeviceError subclass or an error code, got {expected!r}")


@dataclass
class Caught:
    """What assert_device_error caught: `error` (the DeviceError), once the block has run."""

    error: DeviceError | None = None


@contextlib.contextmanager
def assert_device_error(expected, wire=None):
    """The block must raise the device error `expected` (a host.errors.DeviceError subclass
    such as DataRangeError, or the status ERROR code, e.g. 4): the device answered with that
    error status. Yields a Caught whose .error is the exception."""
    code = _code(expected)
    want = f"a {ERROR_NAMES.get(code, f'error {code}')} status"
    caught = Caught()
    try:
        yield caught
    except DeviceError as exc:
        if exc.code != code:
            raise _fail(f"expected {want}, got: {exc}", wire) from None
        caught.error = exc
        return
    except HilbridgeError as exc:
        raise _fail(f"expected {want}, got: {exc}", wire) from None
    raise _fail(f"expected {want}, but the device accepted the request", wire)


def assert_status(status: bytes, error: int | type = 0, alert: bool | None = None, wire=None):
    """A raw status packet (e.g. what board.transact returned) with the given ERROR code (0: no
    error) and, if given, alert bit; returns it parsed (host.dynamixel.protocol.Status)."""
    parser = StatusParser()
    parser.feed(status)
    parsed = parser.next()
    if parsed is None:
        raise _fail(f"not a status packet: {bytes(status).hex(' ')}", wire)
    code = _code(error)
    problems = []
    if parsed.code != code:
        got = ERROR_NAMES.get(parsed.code, f"error {parsed.code}") if parsed.code else "no error"
        problems.append(f"{got}, expected " +
                        (ERROR_NAMES.get(code, f"error {code}") if code else "no error"))
    if alert is not None and parsed.alert != alert:
        problems.append(f"alert bit {int(parsed.alert)}, expected {int(alert)}")
    if problems:
        raise _fail(f"status of ID {parsed.id}: {'; '.join(problems)}", wire)
    return parsed


# -- the conversation --
SETTLE_S = 0.05  # how long a realtime wire is given for answers in flight (the tap's IDLE_S x2.5)


def unanswered(entries: list[Entry], ignore_ids=()) -> list[str]:
    """What a conversation left open: instructions an ID that should have answered did not
    answer (before the next instruction), statuses nothing asked for, and bytes that are no
    packet (noise, a bad CRC) in either direction."""
    problems: list[str] = []
    ignore = set(ignore_ids)
    request, waiting = None, set()

    def close_request() -> None:
        if request is not None and waiting - ignore:
            ids = ", ".join(map(str, sorted(waiting - ignore)))
            problems.append(f"no answer from ID {ids} to: {request.line()}")

    for e in entries:
        if e.dir == "can":
            continue
        if e.kind == "instruction":
            close_request()
            request = e
            expect = e.decoded.get("expect", [])
            waiting = set() if expect == "all" else set(expect)
        elif e.kind == "status":
            dxl_id = e.decoded["id"]
            if dxl_id in waiting:
                waiting.discard(dxl_id)
            elif request is None or request.decoded.get("expect") != "all":
                problems.append(f"a status nothing asked for: {e.line()}")
        else:
            problems.append(f"bytes that are no packet: {e.line()} [{e.data.hex(' ')}]")
    close_request()
    return problems


def assert_all_answered(wire=None, ignore_ids=(), settle_s: float | None = None) -> None:
    """Nothing on the wire left unanswered (unanswered()): every request an ID should answer
    got its status, nothing answered what was not asked, no stray bytes. A realtime wire is
    given settle_s (default SETTLE_S) for the answers still in flight first."""
    sources = _WATCHED if wire is None else [wire]
    if any(getattr(s, "realtime", False) for s in sources):
        time.sleep(SETTLE_S if settle_s is None else settle_s)
    problems = [p for _, entries in _sources(wire) for p in unanswered(entries, ignore_ids)]
    if problems:
        shown = problems[:10] + ([f"... and {len(problems) - 10} more"] if len(problems) > 10
                                 else [])
        raise _fail("left unanswered on the wire:\n  " + "\n  ".join(shown), wire)


# -- golden traces --
def assert_replays(trace, target, tol=None, wire=None, **tolerances):
    """The recorded session `trace` (a path or a host.wire.trace.Trace) replays against target
    with no difference beyond the tolerances (host.wire.replay.Tolerances, or its fields as
    keywords: position_counts=, velocity_counts_s=, pwm=, current_mA=, timing_s=, items=).
    target: a lockstep board (exact, in board time), a port, or anything with .port (the
    hilbridge_emulator fixture). Returns the ReplayResult."""
    from host.wire.replay import BoardLink, SerialLink, Tolerances, replay
    from host.wire.trace import read_trace

    if isinstance(trace, (str, os.PathLike)):
        trace = read_trace(trace)
    if tol is None:
        tol = Tolerances(**tolerances)
    link = BoardLink(target) if _is_board(target) else SerialLink(getattr(target, "port", target))
    try:
        result = replay(trace, link, tol)
    finally:
        link.close()
    if not result.ok:
        raise _fail(result.report(), wire)
    return result
