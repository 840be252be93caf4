"""`hilbridge sniff`: every packet between a program and a device, decoded, as it passes.

    $ hilbridge sniff --port /dev/pts/7            # the emulator's (or a board's) port
    serial: /dev/pts/9                             # point the program here
      0.011340  tx  PING broadcast
      0.012348  rx  STATUS ID 1 ok model_number=18498 firmware_version=1 (+1.01 ms)
      0.081693  tx  SYNC_WRITE broadcast ID 1: goal_position=2000; ID 2: goal_position=-1000

A serial --port is opened as the device side of a transparent pty proxy: the first stdout line
(`serial: PTY`) names the new pty the program should open instead, then one line per packet
(time s, direction tx host -> device / rx device -> host, instruction, ID, items by name with
values, error bits, reply time). A CAN URL (socketcand://HOST:PORT/CHANNEL, as `hilbridge
emulate --can` announces it; any python-can URL) is joined as one more bus member (first line
`can: URL` once it has), and every CANopen frame on it is printed (NMT, SYNC, EMCY, PDO, SDO,
heartbeat). --file prints a recorded trace (e.g. the emulator's --trace), --follow keeps printing
it as it grows. --trace FILE also records what is sniffed; --json prints the trace's JSON lines
instead of text. Runs until SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import logging
import os

from host.cli.command import Command
from host.cli.proxy import add_device_options, one_line_errors, run_proxy, stop_on_signals
from host.errors import UsageError

PROG = "hilbridge sniff"


def _printer(as_json: bool):
    def show(entry) -> None:
        print(entry.to_json() if as_json else entry.line(), flush=True)

    return show


def _sniff_file(args) -> int:
    from host.wire.trace import follow_trace, read_trace

    show = _printer(args.json)
    entries = (follow_trace(args.file, stop_on_signals()) if args.follow
               else read_trace(args.file).entries)
    for entry in entries:
        show(entry)
    return 0


def _sniff_can(args) -> int:
    from host.canopen.bus import open_can_bus
    from host.errors import PortError
    from host.wire.trace import CanTap, TraceWriter

    # python-can's socketcand client warns whenever a frame spans two TCP reads: routine here
    logging.getLogger("can.interfaces.socketcand").setLevel(logging.ERROR)
    stop = stop_on_signals()
    bus = open_can_bus(args.port)
    writer = TraceWriter(args.trace, source=PROG, device=args.port) if args.trace else None
    tap = CanTap([_printer(args.json), *([writer] if writer else [])])
    try:
        tap.watch(bus)
        print(f"can: {args.port}", flush=True)
        while not stop.wait(0.2):
            if not tap.running:
                break
    finally:
        tap.stop()
        bus.shutdown()
        if writer is not None:
            writer.close()
    if tap.error is not None:
        raise PortError(f"{tap.error} (the sniffer stopped)")
    return 0


class Sniff(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        one_line_errors(p, PROG)
        src = p.add_mutually_exclusive_group()
        src.add_argument("--port", default=os.environ.get("HILBRIDGE_PORT"),
                         help="the device's serial port (default $HILBRIDGE_PORT), or a CAN URL "
                              "(socketcand://HOST:PORT/CHANNEL)")
        src.add_argument("--file", metavar="TRACE", help="print a recorded trace instead")
        p.add_argument("--follow", action="store_true",
                       help="with --file: keep printing what is appended (tail -f)")
        p.add_argument("--trace", metavar="FILE",
                       help="also record what is sniffed, as JSON lines in FILE")
        p.add_argument("--json", action="store_true",
                       help="print the trace's JSON lines instead of one text line a packet")
        add_device_options(p)

    def run(self, args) -> int:
        from host.canopen.bus import is_can_url

        if args.follow and not args.file:
            raise UsageError("--follow needs --file TRACE")
        if args.file:
            if args.trace:
                raise UsageError("--trace records a live session; --file reads one")
            return _sniff_file(args)
        if not args.port:
            raise UsageError("give --port (or $HILBRIDGE_PORT) or --file")
        if is_can_url(args.port):
            if args.link:
                raise UsageError("--link is for a serial port: a CAN bus has no pty to link")
            return _sniff_can(args)
        return run_proxy(args.port, args, PROG, sinks=[_printer(args.json)], trace=args.trace)

