"""The argparse value types and the link options every `hilbridge` command that talks to a device
shares. A value refused here names the option and what it must be: argparse prints
`hilbridge CMD: error: argument --opt: must be positive, not 0` and exits with 2."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable

from host.errors import UsageError

DEFAULT_REPLY_TIMEOUT_S = 0.1
DEFAULT_BAUD = 1_000_000


def _number(kind: type, ok: Callable[[float], bool], what: str) -> Callable[[str], float]:
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            noun = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"must be {noun}, not {text!r}") from None
        if not math.isfinite(value) or not ok(value):
            raise argparse.ArgumentTypeError(f"must be {what}, not {text}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its own messages
    return parse


def positive(kind: type, at_most: float | None = None, at_least: float | None = None
             ) -> Callable[[str], float]:
    """A finite value > 0 of kind (int or float), within [at_least, at_most] when given (bounds
    that keep a period, a wait or a count within what the machine can hold)."""
    if at_most is None and at_least is None:
        return _number(kind, lambda v: v > 0, "positive")
    lo, hi = (at_least, "[") if at_least is not None else (0, "(")
    top = math.inf if at_most is None else at_most
    return _number(kind, lambda v: v > 0 and lo <= v <= top,
                   f"in {hi}{lo:g}, {top:g}]" if at_most is not None else f"at least {lo:g}")


def non_negative(kind: type) -> Callable[[str], float]:
    """A finite value >= 0 of kind."""
    return _number(kind, lambda v: v >= 0, "zero or more")


finite = _number(float, lambda v: True, "a finite number")

REPLY_TIMEOUT_MAX_S = 60.0
REPLY_TIMEOUT_ENV = "HILBRIDGE_REPLY_TIMEOUT"
_reply_timeout = positive(float, REPLY_TIMEOUT_MAX_S)


def reply_timeout_s(args: argparse.Namespace) -> float:
    """--reply-timeout, else $HILBRIDGE_REPLY_TIMEOUT, else the default; a bad variable is
    refused naming it (read only by the commands that open a port)."""
    if args.reply_timeout is not None:
        return args.reply_timeout
    text = os.environ.get(REPLY_TIMEOUT_ENV)
    if text is None:
        return DEFAULT_REPLY_TIMEOUT_S
    try:
        return _reply_timeout(text)
    except argparse.ArgumentTypeError as exc:
        raise UsageError(f"${REPLY_TIMEOUT_ENV} {exc}") from None


def link_kwargs(args: argparse.Namespace) -> dict:
    """host.connect's keywords for the options of add_link_options: the reply timeout, the
    retries and the reopen budget."""
    return {"timeout_s": reply_timeout_s(args), "retries": args.retries,
            "reopen_timeout_s": args.reopen_timeout}


def add_link_options(p: argparse.ArgumentParser, port_group=None, port_help: str | None = None
                     ) -> None:
    """--port (default $HILBRIDGE_PORT; in port_group when given, e.g. one exclusive of another
    device option), --reply-timeout, --retries, --reopen-timeout and --baud."""
    from host.dynamixel.client import DEFAULT_REOPEN_TIMEOUT_S, DEFAULT_RETRIES

    (port_group or p).add_argument("--port", default=os.environ.get("HILBRIDGE_PORT"),
                   help=port_help or "serial port or pyserial URL (default: $HILBRIDGE_PORT)")
    p.add_argument("--reply-timeout", type=_reply_timeout, metavar="S",
                   help="how long to wait for each answer packet, seconds (default "
                        f"${REPLY_TIMEOUT_ENV} or {DEFAULT_REPLY_TIMEOUT_S}: a slow USB adapter "
                        "or a loaded machine may need more; reply_timeout_s)")
    p.add_argument("--retries", type=non_negative(int), default=DEFAULT_RETRIES, metavar="N",
                   help="send a read (a PING, a WRITE of a value) again up to N times when its "
                        f"answer is lost or corrupted (default {DEFAULT_RETRIES}; 0: never; "
                        "REG_WRITE, ACTION, REBOOT, FACTORY_RESET and CLEAR never)")
    p.add_argument("--reopen-timeout", type=non_negative(float), default=DEFAULT_REOPEN_TIMEOUT_S,
                   metavar="S",
                   help="after an I/O error (the adapter unplugged) open the port again for up "
                        f"to S seconds (default {DEFAULT_REOPEN_TIMEOUT_S:g}; 0: give up at once)")
    p.add_argument("--baud", type=positive(int), default=DEFAULT_BAUD,
                   help=f"baud rate (default {DEFAULT_BAUD})")
