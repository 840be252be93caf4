"""The argparse value types and the link options every `hilbridge` command that talks to a device
shares. A value refused here names the option and what it must be: argparse prints
`hilbridge CMD: error: argument --opt: must be positive, not 0` and exits with 2."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable

DEFAULT_REPLY_TIMEOUT_S = 0.1
DEFAULT_BAUD = 1_000_000


def _number(kind: type, ok: Callable[[float], bool], what: str) -> Callable[[str], float]:
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, not {text!r}") from None
        if not math.isfinite(value) or not ok(value):
            raise argparse.ArgumentTypeError(f"must be {what}, not {text}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its own messages
    return parse


def positive(kind: type) -> Callable[[str], float]:
    """A finite value > 0 of kind (int or float)."""
    return _number(kind, lambda v: v > 0, "positive")


def non_negative(kind: type) -> Callable[[str], float]:
    """A finite value >= 0 of kind."""
    return _number(kind, lambda v: v >= 0, "zero or more")


finite = _number(float, lambda v: True, "a finite number")


def add_link_options(p: argparse.ArgumentParser, port_group=None, port_help: str | None = None
                     ) -> None:
    """--port (default $HILBRIDGE_PORT; in port_group when given, e.g. one exclusive of another
    device option), --reply-timeout and --baud."""
    (port_group or p).add_argument("--port", default=os.environ.get("HILBRIDGE_PORT"),
                   help=port_help or "serial port or pyserial URL (default: $HILBRIDGE_PORT)")
    # a string default goes through the type too: a bad $HILBRIDGE_REPLY_TIMEOUT is refused alike
    p.add_argument("--reply-timeout", type=positive(float), metavar="S",
                   default=os.environ.get("HILBRIDGE_REPLY_TIMEOUT", str(DEFAULT_REPLY_TIMEOUT_S)),
                   help="how long to wait for each answer packet, seconds (default "
                        f"$HILBRIDGE_REPLY_TIMEOUT or {DEFAULT_REPLY_TIMEOUT_S}: a slow USB "
                        "adapter or a loaded machine may need more)")
    p.add_argument("--baud", type=positive(int), default=DEFAULT_BAUD,
                   help=f"baud rate (default {DEFAULT_BAUD})")
