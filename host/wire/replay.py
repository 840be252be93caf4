"""A recorded Dynamixel session sent again, its answers compared with the recorded ones.

    result = replay(read_trace("golden.jsonl"), SerialLink("/dev/pts/4"), Tolerances())
    result.ok, result.differences    # [Difference(packet=7, ..., what="present_position 10342,
                                     #   recorded 8012 (tolerance 20 count)")]

Every host -> device packet of the trace ("tx") is sent at its recorded time after the first (the
device sees the same instructions at the same intervals, so what depends on time -- a profile, a
watchdog -- happens alike), and the statuses that follow it are compared with those recorded
after it, in order: the ID, the error field (code and alert), every item by name (within its
tolerance: Tolerances says which items get one) and the reply time. A golden trace recorded on
the emulator or a board (`hilbridge proxy`, `hilbridge emulate --trace`) thus becomes a
regression test for a firmware change: the comparison names the packet and the item that moved.

The link is a serial port (SerialLink: wall-clock pacing) or a lockstep board (BoardLink: the
recorded gaps become board.step() calls, so the replay is exact and takes no wall time).
CAN entries of a trace are not replayed.
"""

from __future__ import annotations

import math
import os
import select
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

from host import control_table as ct
from host.wire import dynamixel as wdxl
from host.wire.trace import Entry, Trace

# How long the replay waits for an answer a recorded status says will come, beyond its recorded
# reply time: the host's own reply timeout (host.cli.options.DEFAULT_REPLY_TIMEOUT_S).
REPLY_WINDOW_S = 0.1


_COMPARED_ON_REQUEST = (ct.REALTIME_TICK.name, ct.MOVING.name)


@dataclass(frozen=True)
class Tolerances:
    """How far a replayed value may be from the recorded one and still count as the same.

    By the item's unit (host/control_table.py): positions (count) position_counts, velocities
    (count/s) velocity_counts_s, PWM pwm, currents (mA) current_mA; every other item must match
    exactly, except two compared only when `items` gives them a tolerance: Realtime Tick (120)
    counts from power-on, and Moving (122) is the velocity estimate against Moving Threshold,
    which an axis creeping to rest crosses whenever an encoder edge comes (the example project's
    golden trace, its reads shifted by 0..20 ms in lockstep: Moving differed in 12 of 40 replays,
    the positions by at most 1 count) -- its velocity is compared instead. `items` sets any
    item's tolerance by name (math.inf: not compared). timing_s: how much later or earlier than
    recorded a reply may come."""

    position_counts: float = 20.0
    velocity_counts_s: float = 1000.0
    pwm: float = 50.0
    current_mA: float = 100.0
    timing_s: float = 0.05
    items: Mapping[str, float] = field(default_factory=dict)

    def of(self, name: str) -> float:
        if name in self.items:
            return self.items[name]
        if name in _COMPARED_ON_REQUEST:
            return math.inf
        unit = ct.BY_NAME[name].unit if name in ct.BY_NAME else ""
        return {"count": self.position_counts, "count/s": self.velocity_counts_s,
                "pwm": self.pwm, "mA": self.current_mA}.get(unit, 0.0)

    def unit(self, name: str) -> str:
        return ct.BY_NAME[name].unit if name in ct.BY_NAME else ""


@dataclass(frozen=True)
class Difference:
    """One way the replay's answer to a packet differs from the recorded one."""

    packet: int  # the instruction's number among the trace's host -> device packets, from 1
    line: int  # its line in the trace file
    t: float  # its recorded time, s
    request: str  # what the instruction was (host.wire.dynamixel.describe)
    what: str

    def __str__(self) -> str:
        return f"packet {self.packet} (line {self.line}, t={self.t:.3f} s, {self.request}): " \
               f"{self.what}"


@dataclass
class ReplayResult:
    sent: int = 0  # instruction packets sent
    compared: int = 0  # statuses compared with recorded ones
    differences: list[Difference] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.differences

    def summary(self) -> str:
        verdict = ("no difference" if self.ok else
                   f"{len(self.differences)} difference{'s' * (len(self.differences) != 1)}")
        return f"replayed {self.sent} packets, compared {self.compared} replies: {verdict}"

    def report(self, limit: int = 20) -> str:
        """The summary, then the differences under the packet each belongs to (the first
        `limit` packets with differences)."""
        lines, packets = [self.summary()], {}
        for d in self.differences:
            packets.setdefault(d.packet, []).append(d)
        for k, (packet, diffs) in enumerate(packets.items()):
            if k == limit:
                lines.append(f"... and {len(packets) - limit} more packets with differences")
                break
            d = diffs[0]
            lines.append(f"packet {packet} (trace line {d.line}, t={d.t:.3f} s): {d.request}")
            lines += [f"  {x.what}" for x in diffs]
        return "\n".join(lines)


# -- links --
class SerialLink:
    """A serial port (any pyserial port or URL), paced by the wall clock."""

    def __init__(self, port: str, baudrate: int | None = None) -> None:
        import serial

        from host.transport import DEFAULT_BAUDRATE, SerialTransport

        self.transport = SerialTransport(port, timeout_s=0.01,
                                         baudrate=baudrate or DEFAULT_BAUDRATE)
        self.serial = self.transport.serial
        # a device node is read straight from its (non-blocking) descriptor; a URL by pyserial
        self._fd = self.serial.fileno() if isinstance(self.serial, serial.Serial) else None
        if self._fd is not None:
            os.set_blocking(self._fd, False)

    def now(self) -> float:
        return time.monotonic()

    def wait_until(self, t: float) -> None:
        if (dt := t - time.monotonic()) > 0:
            time.sleep(dt)

    def write(self, data: bytes) -> None:
        self.transport.write(data)

    def read(self, wait_s: float) -> bytes:
        """What arrives within wait_s (returning as soon as anything has)."""
        if self._fd is not None:
            if not select.select([self._fd], [], [], max(wait_s, 0.0))[0]:
                return b""
            try:
                return os.read(self._fd, 4096)
            except BlockingIOError:
                return b""
        self.serial.timeout = max(wait_s, 0.0)
        data = self.serial.read(1)
        if data and (more := self.serial.in_waiting):
            data += self.serial.read(more)
        return data

    def close(self) -> None:
        self.transport.close()


class BoardLink:
    """A lockstep board (sim_device.board.Board or anything with write/read/step/time_s):
    waiting is board.step(), so the replay is exact and costs no wall time."""

    def __init__(self, board) -> None:
        self.board = board

    def now(self) -> float:
        return self.board.time_s

    def wait_until(self, t: float) -> None:
        if (dt := t - self.board.time_s) > 0:
            self.board.step(dt)

    def write(self, data: bytes) -> None:
        self.board.write(data)

    def read(self, wait_s: float) -> bytes:
        deadline = self.board.time_s + wait_s
        while not (data := self.board.read()) and self.board.time_s < deadline:
            self.board.run_steps(1)
        return data

    def close(self) -> None:
        pass


# -- the replay --
@dataclass
class _Exchange:
    index: int  # of the instruction in the trace's entries
    tx: Entry
    replies: list[Entry]  # the statuses recorded after it


def _exchanges(trace: Trace) -> list[_Exchange]:
    out: list[_Exchange] = []
    for k, e in enumerate(trace.entries):
        if e.dir == "tx" and e.kind == "instruction":
            out.append(_Exchange(k, e, []))
        elif e.dir == "rx" and e.kind == "status" and out:
            out[-1].replies.append(e)
    return out


def replay(trace: Trace, link, tol: Tolerances | None = None) -> ReplayResult:
    """Send the trace's instructions through link at their recorded times, compare the answers."""
    tol = tol or Tolerances()
    exchanges = _exchanges(trace)
    result = ReplayResult()
    if not exchanges:
        return result
    decoder = wdxl.Decoder()
    t_first = exchanges[0].tx.t
    start = link.now()
    for n, ex in enumerate(exchanges, 1):
        link.wait_until(start + ex.tx.t - t_first)
        next_t = (start + exchanges[n].tx.t - t_first) if n < len(exchanges) else math.inf
        sent_at = link.now()
        link.write(ex.tx.data)
        decoder.decode(ex.tx.data, sent_at - start)
        got = _answers(link, decoder, ex, sent_at, start, next_t, tol)
        result.sent += 1
        where = Difference(n, ex.index + 2, ex.tx.t, wdxl.describe(ex.tx.decoded), "")
        result.compared += min(len(got), len(ex.replies))
        result.differences += [
            Difference(where.packet, where.line, where.t, where.request, what)
            for what in _compare(ex.replies, got, tol)]
    return result


def _answers(link, decoder: wdxl.Decoder, ex: _Exchange, sent_at: float, start: float,
             next_t: float, tol: Tolerances) -> list[dict]:
    """The statuses that answer ex's instruction now: as many as were recorded, waiting for each
    up to its recorded reply time + timing tolerance + REPLY_WINDOW_S; with none recorded, what
    comes before the next instruction is due (at most REPLY_WINDOW_S)."""
    framer, got = wdxl.Framer(), []
    if ex.replies:
        latest = max(r.decoded.get("reply_s") or 0.0 for r in ex.replies)
        deadline = sent_at + latest + tol.timing_s + REPLY_WINDOW_S
    else:
        deadline = min(next_t, sent_at + REPLY_WINDOW_S)
    while len(got) < len(ex.replies) or not ex.replies:
        wait = deadline - link.now()
        if wait <= 0:
            break
        data = link.read(wait)
        now = link.now()
        for kind, packet in framer.feed(data):
            if kind == "packet":
                d = decoder.decode(packet, now - start)
                if d["type"] == "status":
                    d["reply_s"] = now - sent_at
                    got.append(d)
    return got


def _compare(recorded: list[Entry], got: list[dict], tol: Tolerances) -> list[str]:
    out = []
    for rec, new in zip(recorded, got, strict=False):
        out += _compare_status(rec.decoded, new, tol)
    for rec in recorded[len(got):]:
        out.append(f"no answer from ID {rec.decoded['id']} (recorded: {rec.describe()})")
    for new in got[len(recorded):]:
        out.append(f"an answer the recording does not have: {wdxl.describe(new)}")
    return out


def _error_text(d: Mapping) -> str:
    flags = [d["error_name"]] if d.get("error_name") else []
    if d.get("alert"):
        flags.append("alert")
    return ", ".join(flags) or "ok"


def _compare_status(rec: Mapping, new: Mapping, tol: Tolerances) -> list[str]:
    if rec["id"] != new["id"]:
        return [f"answer from ID {new['id']}, recorded ID {rec['id']}"]
    out = []
    if rec.get("error") != new.get("error"):
        out.append(f"ID {new['id']} error: {_error_text(new)}, recorded {_error_text(rec)}")
    rec_items, new_items = rec.get("items") or {}, new.get("items") or {}
    for name, value in rec_items.items():
        if name not in new_items:
            out.append(f"ID {new['id']} {name}: missing from the answer")
            continue
        limit = tol.of(name)
        if abs(new_items[name] - value) > limit:
            unit = f" {tol.unit(name)}" if tol.unit(name) else ""
            shown = f" (tolerance {limit:g}{unit})" if limit else ""
            out.append(f"ID {new['id']} {name} {wdxl.format_value(name, new_items[name])}, "
                       f"recorded {wdxl.format_value(name, value)}{shown}")
    for key in ("raw", "params"):
        if rec.get(key) != new.get(key):
            out.append(f"ID {new['id']} {key} {new.get(key)}, recorded {rec.get(key)}")
    rec_s, new_s = rec.get("reply_s"), new.get("reply_s")
    if rec_s is not None and new_s is not None and abs(new_s - rec_s) > tol.timing_s:
        out.append(f"ID {new['id']} answered after {new_s * 1e3:.1f} ms, recorded "
                   f"{rec_s * 1e3:.1f} ms (tolerance {tol.timing_s * 1e3:g} ms)")
    return out
