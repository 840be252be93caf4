"""`hilbridge proxy`: a transparent pty in front of a device, recording what crosses it.

    $ hilbridge proxy --device /dev/ttyUSB0 --trace session.jsonl --link /tmp/arm
    serial: /dev/pts/9
Prints `serial: <path>` as its first stdout line (--link makes a symlink to it): point the program
at that pty instead of the device. Every byte goes through unchanged; each packet is written to
the trace (JSON lines: time, direction, bytes, decoded; `hilbridge sniff --file` prints it,
`hilbridge replay` sends it again) until SIGINT or SIGTERM, then the proxy exits 0. A device that
fails (unplugged) ends it with exit 1. The proxy holds the device's lock: one master on a bus.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from host.cli.command import Command
from host.cli.options import DEFAULT_BAUD, positive
from host.errors import HilbridgeError

PROG = "hilbridge proxy"


def one_line_errors(p: argparse.ArgumentParser, prog: str) -> None:
    """argparse's refusals as one line on stderr (exit 2), without the usage."""
    def error(message: str) -> None:
        print(f"{prog}: error: {message}", file=sys.stderr)
        sys.exit(2)

    p.error = error


def stop_on_signals() -> threading.Event:
    """An event SIGINT and SIGTERM set (the commands that run until stopped wait on it)."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def add_device_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--baud", type=positive(int), default=DEFAULT_BAUD,
                   help=f"the device's link rate (default {DEFAULT_BAUD}); the pty has none")
    p.add_argument("--link", metavar="PATH", help="also make this path a symlink to the pty")


def run_proxy(device: str, args, prog: str, sinks=(), trace: str | None = None) -> int:
    """Serve a recording proxy in front of device until a signal (0) or the device fails
    (HilbridgeError: exit 1); prints `serial: <pty>` first."""
    from host.cli.emulate import _make_link, _remove_link
    from host.wire.proxy import RecordingProxy

    stop = stop_on_signals()
    recorder = RecordingProxy(device, trace=trace, sinks=sinks, baudrate=args.baud, source=prog)
    port = recorder.start()
    try:
        if args.link:
            _make_link(args.link, port)
        print(f"serial: {port}", flush=True)
        while not stop.wait(0.2):
            if not recorder.running:
                break
    finally:
        recorder.stop()
        if args.link:
            _remove_link(args.link, port)
    if recorder.error is not None:
        raise HilbridgeError(f"{recorder.error} (the proxy stopped)")
    if recorder.proxy.dropped:
        print(f"{prog}: {recorder.proxy.dropped} bytes for the pty were dropped: nothing read "
              "them", file=sys.stderr)
    return 0


class Proxy(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        one_line_errors(p, PROG)
        p.add_argument("--device", required=True,
                       help="the device node the program would open (/dev/ttyUSB0, a pty)")
        p.add_argument("--trace", required=True, metavar="FILE",
                       help="write every packet, decoded, as JSON lines to FILE")
        add_device_options(p)

    def run(self, args) -> int:
        return run_proxy(args.device, args, PROG, trace=args.trace)
