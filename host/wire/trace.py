"""A session on the wire as JSON lines, and the taps that turn passing bytes into its entries.

A trace file is one header line, then one line per packet (or CAN frame, or run of stray bytes):

    {"format": "hilbridge-trace", "version": 1, "started": "2025-01-01T12:00:00+00:00", ...}
    {"t": 0.012031, "dir": "tx", "hex": "ff ff fd 00 01 03 00 01 19 4e", "decoded": {...}}
    {"t": 0.012310, "dir": "rx", "hex": "ff ff fd 00 01 07 00 55 00 42 48 01 ...", "decoded": ...}

t: seconds since the trace began (the time the packet's last byte passed the tap); dir: "tx" host
-> device, "rx" device -> host (the host's view, as a bus analyser's Tx/Rx), "can" a frame on the
CAN bus (who sent it is in its COB-ID); hex: the bytes as they crossed (a CAN frame's data; its
COB-ID is in decoded); decoded: host.wire.dynamixel.Decoder's or host.wire.canopen.CanDecoder's
dict. Lines are flushed as written, so `hilbridge sniff --file F --follow` shows a live session.
"""

from __future__ import annotations

import datetime
import json
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from host.errors import HilbridgeError
from host.wire import canopen as wcan
from host.wire import dynamixel as wdxl

TRACE_FORMAT = "hilbridge-trace"
TRACE_VERSION = 1
# A partial packet is given up (its bytes shown as what they are) after the line has been quiet
# this long: twice the firmware's DXL_RX_TIMEOUT_MS, so the tap never cuts what the device took.
IDLE_S = 0.02
DIRECTIONS = ("tx", "rx", "can")
# a CAN frame's own timestamp is trusted when it is at most this old on arrival at the tap
ARRIVAL_SKEW_MAX_S = 1.0
# one encoder for every line: json.dumps with separators= builds a new one per call, and a tap
# in the emulator writes a line per packet and frame
_ENCODER = json.JSONEncoder(separators=(",", ":"))


class TraceError(HilbridgeError):
    """A trace file that cannot be read: not there, not a trace, or a line that is no entry."""


@dataclass(frozen=True)
class Entry:
    """One packet, frame or run of stray bytes of a trace."""

    t: float  # seconds since the trace began
    dir: str  # "tx" host -> device, "rx" device -> host, "can" a CAN frame
    data: bytes
    decoded: dict

    def to_json(self) -> str:
        return _ENCODER.encode({"t": round(self.t, 6), "dir": self.dir,
                                "hex": self.data.hex(" "), "decoded": self.decoded})

    @classmethod
    def from_json(cls, obj: dict) -> Entry:
        if obj.get("dir") not in DIRECTIONS:
            raise ValueError(f"dir must be one of {', '.join(DIRECTIONS)}, got {obj.get('dir')!r}")
        return cls(t=float(obj["t"]), dir=obj["dir"], data=bytes.fromhex(obj["hex"]),
                   decoded=dict(obj.get("decoded") or {}))

    @property
    def kind(self) -> str:
        """"instruction", "status", "bad_crc", "noise", "malformed", or a CANopen frame type."""
        return self.decoded.get("type", "noise")

    def describe(self) -> str:
        if self.dir == "can":
            return wcan.describe(self.decoded)
        return wdxl.describe(self.decoded)

    def line(self) -> str:
        """The sniffer's line: time, direction, what the packet says."""
        return f"{self.t:10.6f} {self.dir:>3}  {self.describe()}"


def format_entries(entries: Iterable[Entry]) -> str:
    return "\n".join(e.line() for e in entries)


class TraceWriter:
    """Appends entries to a trace file as JSON lines (thread-safe: a serial tap and a CAN tap
    may share one). `with TraceWriter(path, source="...") as w: w(entry)`."""

    def __init__(self, path: str | Path, **header) -> None:
        self.path = Path(path)
        try:
            self._file = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 -- closed by close()
        except OSError as exc:
            raise TraceError(f"cannot write the trace {path}: {exc.strerror}") from None
        self._lock = threading.Lock()
        started = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        self._line(json.dumps({"format": TRACE_FORMAT, "version": TRACE_VERSION,
                               "started": started, **header}))

    def _line(self, text: str) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.write(text + "\n")
                self._file.flush()

    def __call__(self, entry: Entry) -> None:
        self._line(entry.to_json())

    def close(self) -> None:
        with self._lock:
            self._file.close()

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass
class Trace:
    header: dict
    entries: list[Entry]
    path: Path | None = None

    def packets(self, *directions: str) -> list[Entry]:
        """The entries of the given directions (all by default) that are whole packets."""
        return [e for e in self.entries if (not directions or e.dir in directions)
                and e.kind not in ("noise", "bad_crc")]


def _header(line: str, where: str) -> dict:
    try:
        header = json.loads(line)
    except json.JSONDecodeError:
        header = None
    if not isinstance(header, dict) or header.get("format") != TRACE_FORMAT:
        raise TraceError(f"{where}: not a hilbridge trace (the first line has no "
                         f'"format": "{TRACE_FORMAT}")')
    if header.get("version") != TRACE_VERSION:
        raise TraceError(f"{where}: trace version {header.get('version')!r}; this hilbridge "
                         f"reads version {TRACE_VERSION}")
    return header


def _entry(line: str, where: str) -> Entry:
    try:
        return Entry.from_json(json.loads(line))
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise TraceError(f"{where}: not a trace entry ({exc})") from None


def read_trace(path: str | Path, live: bool = False) -> Trace:
    """The trace in a file; TraceError naming the file and line of what is wrong. live: the file
    is still being written, so a last line without its newline is not read yet."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        if live and lines and not text.endswith("\n"):
            lines.pop()
    except OSError as exc:
        raise TraceError(f"cannot read the trace {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise TraceError(f"{path}: not a hilbridge trace (not UTF-8 text)") from None
    if not lines:
        raise TraceError(f"{path}: empty file, not a hilbridge trace")
    header = _header(lines[0], f"{path}:1")
    entries = [_entry(text, f"{path}:{n}") for n, text in enumerate(lines[1:], 2) if text.strip()]
    return Trace(header, entries, path)


def follow_trace(path: str | Path, stop: threading.Event, poll_s: float = 0.05
                 ) -> Iterator[Entry]:
    """The entries of a trace file, and those appended to it until stop is set (tail -f)."""
    path = Path(path)
    try:
        f = open(path, encoding="utf-8")  # noqa: SIM115 -- closed below
    except OSError as exc:
        raise TraceError(f"cannot read the trace {path}: {exc.strerror}") from None
    with f:
        partial, n = "", 0
        while not stop.is_set():
            chunk = f.readline()
            if not chunk:
                stop.wait(poll_s)
                continue
            partial += chunk
            if not partial.endswith("\n"):
                continue  # the writer is mid-line
            line, partial = partial, ""
            n += 1
            where = f"{path}:{n}"
            if n == 1:
                _header(line, where)
            elif line.strip():
                yield _entry(line, where)


Sink = Callable[[Entry], None]


class SerialTap:
    """Bytes passing a serial line in either direction -> trace entries, handed to every sink.

    feed(direction, data, now) as bytes pass; idle(now) whenever the caller wakes without
    bytes (a partial packet quiet for IDLE_S is given up); close() at the end. t0 is the
    trace's time zero on the clock `now` is read from (time.monotonic by default)."""

    def __init__(self, sinks: Iterable[Sink], t0: float | None = None,
                 clock: Callable[[], float] = time.monotonic, table=None) -> None:
        self.sinks = list(sinks)
        self.clock = clock
        self.t0 = clock() if t0 is None else t0
        self.decoder = wdxl.Decoder() if table is None else wdxl.Decoder(table)
        self._framers = {"tx": wdxl.Framer(), "rx": wdxl.Framer()}
        self._last = {"tx": 0.0, "rx": 0.0}

    def feed(self, direction: str, data: bytes, now: float | None = None) -> None:
        now = self.clock() if now is None else now
        self._last[direction] = now
        self._emit(direction, self._framers[direction].feed(data), now)

    def idle(self, now: float | None = None) -> None:
        now = self.clock() if now is None else now
        for direction, framer in self._framers.items():
            if framer.pending and now - self._last[direction] >= IDLE_S:
                self._emit(direction, framer.flush(), self._last[direction])

    def close(self) -> None:
        for direction, framer in self._framers.items():
            self._emit(direction, framer.flush(), self._last[direction])

    def _emit(self, direction: str, pieces, now: float) -> None:
        t = now - self.t0
        for kind, data in pieces:
            decoded = (self.decoder.decode(data, t) if kind == "packet"
                       else {"proto": "dxl", "type": kind})
            entry = Entry(t, direction, data, decoded)
            for sink in self.sinks:
                sink(entry)


class CanTap:
    """CAN frames -> trace entries ("can"), handed to every sink; watch(bus) follows a
    python-can bus in a thread until stop(). A frame's time is its arrival (the Message's
    timestamp: python-can's, or the socketcand server's), not when the tap got to it.

    batch_s > 0: the thread wakes that often and takes what has come, rather than once a frame
    -- for a tap inside the emulator, whose CAN hub shares the interpreter: a thread woken per
    frame holds the GIL the hub needs next, and on a loaded machine is preempted holding it
    (a socketcand SDO round trip of `hilbridge emulate --can --trace` went from 0.3 ms to 5-12
    ms median with a per-frame tap)."""

    def __init__(self, sinks: Iterable[Sink], t0: float | None = None,
                 clock: Callable[[], float] = time.monotonic, eds=None,
                 batch_s: float = 0.0) -> None:
        self.sinks = list(sinks)
        self.clock = clock
        self.t0 = clock() if t0 is None else t0
        self.batch_s = batch_s
        # a wall-clock timestamp on the tap's clock (time.monotonic: the default)
        self._wall_offset = time.time() - time.monotonic() if clock is time.monotonic else None
        self.decoder = wcan.CanDecoder(eds)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.error: str | None = None  # why a watched bus stopped, if it failed

    def feed(self, cob_id: int, data: bytes, rtr: bool = False, now: float | None = None) -> None:
        now = self.clock() if now is None else now
        entry = Entry(now - self.t0, "can", bytes(data), self.decoder.decode(cob_id, data, rtr))
        for sink in self.sinks:
            sink(entry)

    def feed_message(self, msg) -> None:
        """A python-can Message (error frames are skipped: no CANopen in them)."""
        if msg.is_error_frame:
            return
        now = self.clock()
        if msg.timestamp and self._wall_offset is not None:
            arrived = msg.timestamp - self._wall_offset
            # some interfaces stamp frames on their own clock (time since boot): then the tap's
            if abs(now - arrived) <= ARRIVAL_SKEW_MAX_S:
                now = min(arrived, now)  # never later than the tap saw it
        self.feed(msg.arbitration_id, bytes(msg.data), msg.is_remote_frame, now)

    def watch(self, bus) -> None:
        t = threading.Thread(target=self._loop, args=(bus,), daemon=True,
                             name=f"can tap {bus.channel_info}")
        self._threads.append(t)
        t.start()

    def _loop(self, bus) -> None:
        import can

        while True:
            stopping = self._stop.is_set()  # then only what has arrived already
            try:
                msg = bus.recv(timeout=0 if stopping or self.batch_s else 0.05)
            except (can.CanError, OSError) as exc:
                self.error = f"{bus.channel_info}: {exc}"
                return
            if msg is not None:
                self.feed_message(msg)
            elif stopping:
                return
            elif self.batch_s:
                self._stop.wait(self.batch_s)

    @property
    def running(self) -> bool:
        return any(t.is_alive() for t in self._threads)

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join()
        self._threads.clear()
