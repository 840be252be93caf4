"""Dynamixel Protocol 2.0 as a sniffer sees it: both directions cut into packets, each decoded.

    framer = Framer()
    for kind, data in framer.feed(chunk):        # ("packet" | "bad_crc" | "noise", bytes)
        decoded = decoder.decode(data, t) if kind == "packet" else {"type": kind}

A host parser (host.dynamixel.protocol.StatusParser) keeps statuses and drops the rest; a sniffer
must show everything that crossed the line, so Framer keeps instruction packets, packets with a
bad CRC and the bytes between packets too, resynchronising as the firmware does
(firmware/core/dxl_slave.h): a header with an impossible ID or LEN is noise from its first byte
on, and a packet with a bad CRC ends where the next header inside it starts.

Decoder reads each packet as the ROBOTIS e-manual (protocol2) lays it out and names the bytes by
the control table (host/control_table.py, or any table of the same shape): a WRITE is items with
values, a READ the items it asks for, and a status the items it returns, which needs the request
it answers; so the Decoder follows the conversation (the last instruction, and each ID's Status
Return Level, which decides which instructions get a status at all).
"""

from __future__ import annotations

from collections.abc import Mapping

from host import control_table as ct
from host.dynamixel import protocol as p
from host.enums import AXIS_HW_ERRORS, AXIS_MODES
from host.errors import DEVICE_ERRORS
from host.items import Item

# The longest LEN a candidate packet may claim: more is taken as a false header (a 4-byte
# SYNC_WRITE to every ID 0..252 is 1273 bytes).
MAX_LEN = 2048

FAST_SYNC_READ = 0x8A
FAST_BULK_READ = 0x9A
INSTRUCTION_NAMES = {**p.INSTRUCTION_NAMES, FAST_SYNC_READ: "FAST_SYNC_READ",
                     FAST_BULK_READ: "FAST_BULK_READ"}
# the status ERROR field's low 7 bits (e-manual "Error"), named as host.errors names them
ERROR_NAMES = {code: cls.meaning.split(" (")[0] for code, cls in DEVICE_ERRORS.items()}
FACTORY_RESET_OPTIONS = {0xFF: "all", 0x01: "all but ID", 0x02: "all but ID and baud rate"}
_MODE_NAMES = {v: k for k, v in AXIS_MODES.items()}

# Status Return Level (68): 0 answers PING only, 1 PING and reads, 2 every instruction
_SRL = ct.STATUS_RETURN_LEVEL
_READS = {p.READ, p.SYNC_READ, p.BULK_READ, FAST_SYNC_READ, FAST_BULK_READ}


class Framer:
    """Cuts one direction's byte stream into ("packet" | "bad_crc" | "noise", bytes) pieces.

    feed() returns every piece complete so far; a packet still arriving stays buffered. flush()
    (the line went idle, or the session ended) gives up on it as the firmware does after
    DXL_RX_TIMEOUT_MS: its first header byte is noise and the rest is scanned again."""

    def __init__(self) -> None:
        self.buf = bytearray()

    @property
    def pending(self) -> bool:
        return bool(self.buf)

    def feed(self, data: bytes) -> list[tuple[str, bytes]]:
        self.buf += data
        return self._cut(final=False)

    def flush(self) -> list[tuple[str, bytes]]:
        return self._cut(final=True)

    def _cut(self, final: bool) -> list[tuple[str, bytes]]:
        buf, out, noise = self.buf, [], bytearray()

        def emit(kind: str, data: bytes) -> None:
            if noise:
                out.append(("noise", bytes(noise)))
                noise.clear()
            out.append((kind, data))

        while buf:
            start = buf.find(p.HEADER)
            if start < 0:
                keep = 0 if final else next(
                    (k for k in (3, 2, 1) if buf.endswith(p.HEADER[:k])), 0)
                noise += buf[:len(buf) - keep]
                del buf[:len(buf) - keep]
                break
            noise += buf[:start]
            del buf[:start]
            if len(buf) >= 7:
                length = buf[5] | buf[6] << 8
                if length < 3 or length > MAX_LEN or buf[4] in (0xFD, 0xFF):
                    noise.append(buf.pop(0))  # a false header
                    continue
                total = 7 + length
                if len(buf) >= total:
                    packet = bytes(buf[:total])
                    if p.crc16(packet[:-2]) == (packet[-2] | packet[-1] << 8):
                        emit("packet", packet)
                        del buf[:total]
                        continue
                    inner = packet.find(p.HEADER, 1)
                    cut = inner if inner > 0 else total
                    emit("bad_crc", packet[:cut])
                    del buf[:cut]
                    continue
            if not final:
                break  # a packet still arriving
            noise.append(buf.pop(0))  # abandoned: rescan after its first header byte
        if noise:
            out.append(("noise", bytes(noise)))
        return out


def _u16(data: bytes, at: int) -> int:
    return data[at] | data[at + 1] << 8


def span_items(address: int, data: bytes, table: Mapping[int, Item] = ct.BY_ADDRESS
               ) -> tuple[dict[str, int], dict[str, str]]:
    """The items wholly inside data (which starts at address) with their values, and the bytes
    that are no whole item: {str(address): hex} runs (reserved addresses, half an item)."""
    items: dict[str, int] = {}
    raw: dict[str, str] = {}
    run_at, run = None, bytearray()
    a, end = address, address + len(data)
    while a < end:
        it = table.get(a)
        if it is not None and a + it.size <= end:
            if run:
                raw[str(run_at)] = run.hex(" ")
                run_at, run = None, bytearray()
            items[it.name] = it.decode(data[a - address:])
            a += it.size
            continue
        if not run:
            run_at = a
        run.append(data[a - address])
        a += 1
    if run:
        raw[str(run_at)] = run.hex(" ")
    return items, raw


def span_names(address: int, size: int, table: Mapping[int, Item] = ct.BY_ADDRESS) -> list[str]:
    """The names of the items a read of size bytes at address covers ("@ADDR+N" for the bytes
    no item covers whole)."""
    items, raw = span_items(address, bytes(size), table)
    return list(items) + [f"@{a}+{len(h.split())}" for a, h in raw.items()]


class Decoder:
    """Decodes the packets of one conversation (a master and its devices on one line).

    decode(packet, t) takes one complete packet (Framer's "packet") and the time it ended on the
    wire, and returns a JSON-ready dict: "type" "instruction" or "status", "id", and what the
    packet says. An instruction carries "expect": the IDs that will answer it ("all" for a
    broadcast PING), from what the e-manual and each ID's Status Return Level say; a status
    carries "answers" (the instruction it answers, or None when nothing asked for it) and
    "reply_s", the time since that instruction."""

    def __init__(self, table: Mapping[int, Item] = ct.BY_ADDRESS) -> None:
        self.table = table
        self._srl: dict[int, int] = {}  # Status Return Level per ID, as last written
        self._srl_all = _SRL.default  # ... and for the IDs not in _srl (a broadcast write)
        self._pending: list[dict] = []  # the answers the last instruction asked for
        self._request_t = 0.0

    def decode(self, packet: bytes, t: float = 0.0) -> dict:
        dxl_id = packet[4]
        body = p.unstuff(packet[7:-2])
        if not body:
            return {"proto": "dxl", "type": "malformed", "id": dxl_id}
        if body[0] == p.STATUS:
            return self._status(dxl_id, body[1:], t)
        return self._instruction(dxl_id, body[0], body[1:], t)

    # -- instructions --
    def _instruction(self, dxl_id: int, inst: int, prm: bytes, t: float) -> dict:
        d = {"proto": "dxl", "type": "instruction", "id": dxl_id,
             "inst": INSTRUCTION_NAMES.get(inst, f"0x{inst:02X}")}
        try:
            asks = self._layout(inst, dxl_id, prm, d)
        except IndexError:
            asks = []
            d["malformed"] = f"{d['inst']} parameters too short ({len(prm)} bytes)"
        if "malformed" in d or inst not in INSTRUCTION_NAMES:
            d["params"] = prm.hex(" ")
        d["expect"] = self._expect(inst, dxl_id, asks, d)
        self._pending = [{**a, "inst": d["inst"]} for a in asks if self._answers(inst, a["id"])]
        if dxl_id == p.BROADCAST_ID and inst == p.PING:
            self._pending = [{"id": None, "ping": True, "inst": "PING"}]
        self._request_t = t
        self._track_srl(inst, dxl_id, d)
        return d

    def _layout(self, inst: int, dxl_id: int, prm: bytes, d: dict) -> list[dict]:
        """Fill d with what the parameters say; the answers the instruction asks for (one per
        ID that may answer: {"id", "address", "size"} or {"id", "ping"})."""
        if inst == p.PING:
            return [{"id": dxl_id, "ping": True}]
        if inst == p.READ:
            address, size = _u16(prm, 0), _u16(prm, 2)
            d.update(address=address, size=size, items=span_names(address, size, self.table))
            return [{"id": dxl_id, "address": address, "size": size}]
        if inst in (p.WRITE, p.REG_WRITE):
            address = _u16(prm, 0)
            items, raw = span_items(address, prm[2:], self.table)
            d.update(address=address, items=items, **({"raw": raw} if raw else {}))
        elif inst in (p.SYNC_READ, FAST_SYNC_READ):
            address, size = _u16(prm, 0), _u16(prm, 2)
            ids = list(prm[4:])
            d.update(address=address, size=size, ids=ids,
                     items=span_names(address, size, self.table))
            return [{"id": i, "address": address, "size": size} for i in ids]
        elif inst == p.SYNC_WRITE:
            address, size = _u16(prm, 0), _u16(prm, 2)
            block = 1 + size
            if size == 0 or (len(prm) - 4) % block:
                d["malformed"] = f"SYNC_WRITE data is not whole blocks of ID + {size} bytes"
                return []
            d.update(address=address, size=size, writes=[
                self._write_block(prm[k], address, prm[k + 1:k + block])
                for k in range(4, len(prm), block)])
        elif inst in (p.BULK_READ, FAST_BULK_READ):
            if len(prm) % 5:
                d["malformed"] = "BULK_READ parameters are not whole blocks of 5 bytes"
                return []
            reads = [{"id": prm[k], "address": _u16(prm, k + 1), "size": _u16(prm, k + 3)}
                     for k in range(0, len(prm), 5)]
            d["reads"] = [{**r, "items": span_names(r["address"], r["size"], self.table)}
                          for r in reads]
            return reads
        elif inst == p.BULK_WRITE:
            writes, k = [], 0
            while k < len(prm):
                size = _u16(prm, k + 3)
                if k + 5 + size > len(prm):
                    d["malformed"] = "BULK_WRITE block runs past the packet"
                    return []
                writes.append(self._write_block(prm[k], _u16(prm, k + 1),
                                                prm[k + 5:k + 5 + size]))
                k += 5 + size
            d["writes"] = writes
        elif inst == p.FACTORY_RESET:
            d["option"] = prm[0]
            d["option_name"] = FACTORY_RESET_OPTIONS.get(prm[0], "unknown")
        elif inst == p.CLEAR:
            d["params"] = prm.hex(" ")
        return [{"id": dxl_id}]

    def _write_block(self, dxl_id: int, address: int, data: bytes) -> dict:
        items, raw = span_items(address, data, self.table)
        return {"id": dxl_id, "address": address, "items": items, **({"raw": raw} if raw else {})}

    def _answers(self, inst: int, dxl_id: int | None) -> bool:
        """Does dxl_id answer inst (firmware/core/dxl_slave.h, e-manual Status Return Level)?"""
        if inst == p.PING:
            return True
        level = self._srl.get(dxl_id, self._srl_all)
        return level >= 1 if inst in _READS else level >= 2

    def _expect(self, inst: int, dxl_id: int, asks: list[dict], d: dict) -> list[int] | str:
        if "malformed" in d:
            return []
        if dxl_id == p.BROADCAST_ID:
            if inst == p.PING:
                return "all"
            if inst not in (p.SYNC_READ, p.BULK_READ, FAST_SYNC_READ, FAST_BULK_READ):
                return []  # broadcast WRITE, SYNC_WRITE, BULK_WRITE, ACTION: no status
        return [a["id"] for a in asks if self._answers(inst, a["id"])]

    def _track_srl(self, inst: int, dxl_id: int, d: dict) -> None:
        """Status Return Level as the packet leaves it: a status follows the level the packet
        found (dxl_slave.h), so this runs after _expect."""
        if inst == p.FACTORY_RESET:
            self._srl.pop(dxl_id, None)
        writes = d.get("writes", [{"id": dxl_id, "items": d.get("items", {})}]
                       if inst == p.WRITE and "malformed" not in d else [])
        for w in writes:
            level = w["items"].get(_SRL.name)
            if level is None:
                continue
            if w["id"] == p.BROADCAST_ID:
                self._srl.clear()
                self._srl_all = level
            else:
                self._srl[w["id"]] = level

    # -- statuses --
    def _status(self, dxl_id: int, body: bytes, t: float) -> dict:
        error = body[0] if body else 0
        prm = body[1:]
        d = {"proto": "dxl", "type": "status", "id": dxl_id, "error": error,
             "alert": bool(error & p.ERROR_ALERT),
             "error_name": ERROR_NAMES.get(error & 0x7F) if error & 0x7F else None}
        ask = self._take(dxl_id)
        d["answers"] = ask.get("inst") if ask else None
        d["reply_s"] = round(t - self._request_t, 6) if ask else None
        if ask and ask.get("ping") and len(prm) == 3:
            d["items"] = {ct.MODEL_NUMBER.name: _u16(prm, 0), ct.FIRMWARE_VERSION.name: prm[2]}
        elif ask and "address" in ask and len(prm) == ask["size"]:
            items, raw = span_items(ask["address"], prm, self.table)
            d["address"] = ask["address"]
            d["items"] = items
            if raw:
                d["raw"] = raw
        elif prm:
            d["params"] = prm.hex(" ")
        return d

    def _take(self, dxl_id: int) -> dict | None:
        for k, ask in enumerate(self._pending):
            if ask["id"] in (dxl_id, None):
                if ask["id"] is not None:
                    del self._pending[k]
                return ask
        return None


def format_value(name: str, value: int) -> str:
    """An item's value as the sniffer prints it: bits and modes by name, units beside."""
    if name == ct.HARDWARE_ERROR_STATUS.name:
        bits = [n for bit, n in AXIS_HW_ERRORS.items() if value & bit]
        return f"0x{value:02X}" + (f" ({', '.join(bits)})" if bits else "")
    if name == ct.OPERATING_MODE.name:
        return f"{value} ({_MODE_NAMES.get(value, '?')})"
    return str(value)


def _items_text(items, raw: Mapping[str, str] | None = None) -> str:
    if isinstance(items, list):
        parts = list(items)
    else:
        parts = [f"{k}={format_value(k, v)}" for k, v in items.items()]
    parts += [f"@{a}=[{h}]" for a, h in (raw or {}).items()]
    return " ".join(parts)


def describe(d: Mapping) -> str:
    """One line for a decoded packet (Decoder.decode's dict, or a Framer piece's kind)."""
    kind = d.get("type")
    if kind == "instruction":
        return _describe_instruction(d)
    if kind == "status":
        return _describe_status(d)
    if kind == "bad_crc":
        return "packet with a bad CRC (dropped by the receiver)"
    if kind == "noise":
        return "bytes outside any packet"
    return f"malformed packet (ID {d.get('id')})"


def _who(dxl_id: int) -> str:
    return "broadcast" if dxl_id == p.BROADCAST_ID else f"ID {dxl_id}"


def _describe_instruction(d: Mapping) -> str:
    head = f"{d['inst']} {_who(d['id'])}"
    if "malformed" in d:
        return f"{head}: malformed: {d['malformed']} [{d.get('params', '')}]"
    inst = d["inst"]
    if "writes" in d:
        body = "; ".join(f"ID {w['id']}: {_items_text(w['items'], w.get('raw'))}"
                         for w in d["writes"])
    elif "reads" in d:
        body = "; ".join(f"ID {r['id']}: {_items_text(r['items'])}" for r in d["reads"])
    elif "ids" in d:
        body = f"IDs {','.join(map(str, d['ids']))}: {_items_text(d['items'])}"
    elif "items" in d:
        body = _items_text(d["items"], d.get("raw"))
    elif inst == "FACTORY_RESET":
        body = f"reset {d['option_name']} (0x{d['option']:02X})"
    else:
        body = d.get("params", "")
    return f"{head} {body}".rstrip()


def _describe_status(d: Mapping) -> str:
    flags = [d["error_name"]] if d.get("error_name") else []
    if d.get("alert"):
        flags.append("alert")
    text = f"STATUS ID {d['id']} " + (f"[{', '.join(flags)}]" if flags else "ok")
    if d.get("items") or d.get("raw"):
        text += " " + _items_text(d.get("items", {}), d.get("raw"))
    elif d.get("params"):
        text += f" params [{d['params']}]"
    if d.get("answers") is None:
        text += " (unsolicited)"
    elif d.get("reply_s") is not None:
        text += f" (+{d['reply_s'] * 1e3:.2f} ms)"
    return text
