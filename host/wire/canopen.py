"""CAN frames as CANopen (CiA 301, the CiA 402 drive profile) as a sniffer sees them.

    decoder = CanDecoder()                         # object names from the shipped EDS
    d = decoder.decode(0x601, bytes.fromhex("40 41 60 00 00 00 00 00"))
    describe(d)   # 'SDO node 1 upload request 0x6041:0 Statusword'

The COB-ID says what a frame is under the predefined connection set (CiA 301 7.3.5): its
function code (bits 10..7) and node ID (bits 6..0): NMT 0x000, SYNC 0x080, EMCY 0x080 + node,
TIME 0x100, TPDO1..4 0x180/0x280/0x380/0x480 + node, RPDO1..4 0x200/0x300/0x400/0x500 + node,
SDO server -> client 0x580 + node, client -> server 0x600 + node, NMT error control (heartbeat,
boot-up) 0x700 + node, LSS 0x7E4/0x7E5. SDO frames are read by their command specifier (CiA 301
7.2.4.3): initiate, segment, block and abort, expedited values decoded by the object's data type.
PDO data is decoded by the PDO's mapping: the EDS default, updated from every mapping-parameter
SDO download the drive confirms (dynamic mapping), so a master that remaps is followed. PDOs
whose COB-ID a master has moved off the predefined set are not recognised (shown as frames).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from pathlib import Path

NMT_COMMANDS = {0x01: "start", 0x02: "stop", 0x80: "enter pre-operational",
                0x81: "reset node", 0x82: "reset communication"}
NMT_STATES = {0x00: "boot-up", 0x04: "stopped", 0x05: "operational", 0x7F: "pre-operational"}
# CiA 301 error register (0x1001) bits
ERROR_REGISTER_BITS = {0x01: "generic", 0x02: "current", 0x04: "voltage", 0x08: "temperature",
                       0x10: "communication", 0x20: "device profile", 0x80: "manufacturer"}
LSS_IDS = {0x7E4: "LSS response", 0x7E5: "LSS request"}
# function code -> (PDO kind, number) of the predefined connection set
_PDO_FUNCTIONS = {3: ("TPDO", 1), 4: ("RPDO", 1), 5: ("TPDO", 2), 6: ("RPDO", 2),
                  7: ("TPDO", 3), 8: ("RPDO", 3), 9: ("TPDO", 4), 10: ("RPDO", 4)}
_MAPPING_BASE = {"RPDO": 0x1600, "TPDO": 0x1A00}
_SDO_TX, _SDO_RX, _HEARTBEAT = 11, 12, 14  # function codes
# SDO command specifiers by direction (CiA 301 7.2.4.3)
_CLIENT_CS = {0: "download segment request", 1: "download request", 2: "upload request",
              3: "upload segment request", 4: "abort", 5: "block upload", 6: "block download"}
_SERVER_CS = {0: "upload segment response", 1: "download segment response",
              2: "upload response", 3: "download response", 4: "abort", 5: "block download",
              6: "block upload"}


def _abort_text(code: int) -> str:
    from canopen import SdoAbortedError

    return SdoAbortedError.CODES.get(code, "unknown abort code")


def _emcy_text(code: int) -> str:
    from canopen.emcy import EmcyError

    return EmcyError(code, 0, b"", 0.0).get_desc()


def _register_bits(register: int) -> list[str]:
    return [name for bit, name in ERROR_REGISTER_BITS.items() if register & bit]


class CanDecoder:
    """Decodes the CANopen frames of one bus. eds: the object dictionary the nodes share
    (default: the EDS hilbridge ships, host/hilbridge.eds), read on the first frame that needs
    an object's name or type."""

    def __init__(self, eds: str | Path | None = None) -> None:
        self._eds = eds
        self._od = None
        self._maps: dict[tuple[int, str, int], dict[int, int]] = {}  # (node, kind, n) -> subs
        self._downloads: dict[int, tuple[int, int, bytes]] = {}  # node -> awaiting confirm
        self._item_of: dict[tuple[int, int], str] | None = None
        self._names: dict[tuple[int, int], str | None] = {}

    @property
    def od(self):
        if self._od is None:
            import canopen

            from host.canopen.eds import EDS_PATH

            self._od = canopen.import_od(str(self._eds or EDS_PATH))
        return self._od

    def _var(self, index: int, sub: int):
        try:
            obj = self.od[index]
        except KeyError:
            return None
        if hasattr(obj, "subindices"):
            return obj.subindices.get(sub)
        return obj if sub == 0 else None

    def object_name(self, index: int, sub: int) -> str | None:
        key = (index, sub)
        if key not in self._names:
            var = self._var(index, sub)
            parent = None if var is None else self.od[index]
            self._names[key] = (None if var is None else
                                var.name if var is parent else f"{parent.name}: {var.name}")
        return self._names[key]

    def item_name(self, index: int, sub: int) -> str | None:
        """The control-table item an object stands for, when exactly one does (the host's
        host.canopen.client.ITEM_OBJECTS)."""
        if self._item_of is None:
            from host.canopen.client import ITEM_OBJECTS

            seen: dict[tuple[int, int], list[str]] = {}
            for name, obj in ITEM_OBJECTS.items():
                seen.setdefault((obj.index, obj.subindex), []).append(name)
            self._item_of = {k: v[0] for k, v in seen.items() if len(v) == 1}
        return self._item_of.get((index, sub))

    def _value(self, index: int, sub: int, data: bytes):
        var = self._var(index, sub)
        if var is None:
            return data.hex(" ")
        try:
            return var.decode_raw(data)
        except (struct.error, ValueError, UnicodeDecodeError):
            return data.hex(" ")

    # -- frames --
    def decode(self, cob_id: int, data: bytes, rtr: bool = False) -> dict:
        """A JSON-ready dict of what the frame is: "type" (NMT, SYNC, EMCY, TIME, TPDO, RPDO,
        SDO, heartbeat, LSS, frame) and its fields."""
        data = bytes(data)
        d = {"proto": "can", "cob_id": cob_id}
        if rtr:
            d["rtr"] = True
        function, node = cob_id >> 7, cob_id & 0x7F
        if cob_id in LSS_IDS:
            d.update(type="LSS", what=LSS_IDS[cob_id])
        elif cob_id == 0x000:
            self._nmt(d, data)
        elif cob_id == 0x080:
            d.update(type="SYNC", **({"counter": data[0]} if data else {}))
        elif function == 1:
            self._emcy(d, node, data)
        elif cob_id == 0x100:
            d.update(type="TIME")
        elif function in _PDO_FUNCTIONS and node:
            kind, n = _PDO_FUNCTIONS[function]
            d.update(type=kind, n=n, node=node, values=self._pdo_values(node, kind, n, data))
        elif function in (_SDO_TX, _SDO_RX) and node and not rtr:
            self._sdo(d, node, data, from_server=function == _SDO_TX)
        elif function == _HEARTBEAT and node:
            self._heartbeat(d, node, data, rtr)
        else:
            d["type"] = "frame"
        if d["type"] in ("frame", "TIME", "LSS") or "malformed" in d:
            d["data"] = data.hex(" ")
        return d

    @staticmethod
    def _nmt(d: dict, data: bytes) -> None:
        d["type"] = "NMT"
        if len(data) != 2:
            d["malformed"] = f"NMT frame of {len(data)} bytes (2 expected)"
            return
        d.update(command=NMT_COMMANDS.get(data[0], f"0x{data[0]:02X}"), node=data[1])

    @staticmethod
    def _emcy(d: dict, node: int, data: bytes) -> None:
        d.update(type="EMCY", node=node)
        if len(data) < 3:
            d["malformed"] = f"EMCY frame of {len(data)} bytes (8 expected)"
            return
        code = data[0] | data[1] << 8
        d.update(code=code, meaning=_emcy_text(code), register=data[2],
                 register_bits=_register_bits(data[2]), vendor=data[3:].hex(" "))

    @staticmethod
    def _heartbeat(d: dict, node: int, data: bytes, rtr: bool) -> None:
        d.update(type="heartbeat", node=node)
        if rtr:
            d["state"] = "node guarding request"
        elif len(data) != 1:
            d["malformed"] = f"heartbeat of {len(data)} bytes (1 expected)"
        else:
            d["state"] = NMT_STATES.get(data[0] & 0x7F, f"0x{data[0] & 0x7F:02X}")
            if data[0] & 0x80:
                d["toggle"] = 1  # node guarding's toggle bit

    # -- PDO --
    def _mapping(self, node: int, kind: str, n: int) -> list[tuple[int, int, int]]:
        """(index, sub, bits) of each object the PDO carries, in order."""
        key = (node, kind, n)
        if key not in self._maps:
            param = self.od.get(_MAPPING_BASE[kind] + n - 1)
            subs = {} if param is None else {s: v.default or 0
                                             for s, v in param.subindices.items()}
            self._maps[key] = subs
        subs = self._maps[key]
        count = subs.get(0, 0)
        return [((v >> 16) & 0xFFFF, (v >> 8) & 0xFF, v & 0xFF)
                for v in (subs.get(s, 0) for s in range(1, count + 1))]

    def _pdo_values(self, node: int, kind: str, n: int, data: bytes) -> dict:
        values, at = {}, 0
        for index, sub, bits in self._mapping(node, kind, n):
            size = bits // 8
            if at + size > len(data):
                return {"data": data.hex(" ")}  # not the mapping this decoder knows
            name = self.object_name(index, sub) or f"0x{index:04X}:{sub}"
            values[name] = self._value(index, sub, data[at:at + size])
            at += size
        if at < len(data) or not values:
            values["data"] = data[at:].hex(" ") if values else data.hex(" ")
        return values

    def _remap(self, node: int, index: int, sub: int, value: bytes) -> None:
        for kind, base in _MAPPING_BASE.items():
            if base <= index < base + 0x200:
                n = index - base + 1
                self._mapping(node, kind, n)  # the defaults first
                self._maps[(node, kind, n)][sub] = int.from_bytes(value, "little")

    # -- SDO --
    def _sdo(self, d: dict, node: int, data: bytes, from_server: bool) -> None:
        d.update(type="SDO", node=node, direction="response" if from_server else "request")
        if len(data) != 8:
            d["malformed"] = f"SDO frame of {len(data)} bytes (8 expected)"
            return
        cs = data[0] >> 5
        what = (_SERVER_CS if from_server else _CLIENT_CS).get(cs, f"command {cs}")
        d["what"] = what
        if "segment" in what:
            d["toggle"] = (data[0] >> 4) & 1
            if what in ("download segment request", "upload segment response"):
                d.update(last=bool(data[0] & 1), data=data[1:8 - ((data[0] >> 1) & 7)].hex(" "))
            return
        if what.startswith("block"):
            return  # block transfers: named, not followed
        index, sub = data[1] | data[2] << 8, data[3]
        d.update(index=index, subindex=sub)
        if (name := self.object_name(index, sub)) is not None:
            d["object"] = name
        if (item := self.item_name(index, sub)) is not None:
            d["item"] = item
        if what == "abort":
            code = int.from_bytes(data[4:8], "little")
            d.update(abort_code=code, abort=_abort_text(code))
            self._downloads.pop(node, None)
            return
        carries = what == "download request" if not from_server else what == "upload response"
        if carries:
            self._initiate_value(d, index, sub, data)
        if what == "download request" and d.get("expedited"):
            self._downloads[node] = (index, sub, data[4:4 + d["size"]])
        if what == "download response" and self._downloads.get(node, (None, None))[:2] == (
                index, sub):
            self._remap(node, *self._downloads.pop(node))

    def _initiate_value(self, d: dict, index: int, sub: int, data: bytes) -> None:
        expedited, sized = bool(data[0] & 0x02), bool(data[0] & 0x01)
        if expedited:
            size = 4 - ((data[0] >> 2) & 3) if sized else 4
            d.update(expedited=True, size=size, value=self._value(index, sub, data[4:4 + size]))
        else:
            d.update(expedited=False, size=int.from_bytes(data[4:8], "little") if sized else None)


_HEX_NAMES = ("Statusword", "Controlword")


def _shown(value, hex_: bool) -> str:
    return f"0x{value:04X}" if hex_ and isinstance(value, int) else str(value)


def _values_text(values: Mapping) -> str:
    return " ".join(f"{k}={_shown(v, k in _HEX_NAMES)}" for k, v in values.items())


def describe(d: Mapping) -> str:
    """One line for a decoded frame (CanDecoder.decode's dict)."""
    kind = d["type"]
    rtr = " (remote request)" if d.get("rtr") and kind != "heartbeat" else ""
    if "malformed" in d:
        return f"{kind} 0x{d['cob_id']:03X}: malformed: {d['malformed']} [{d.get('data', '')}]"
    if kind == "NMT":
        return f"NMT {d['command']} " + (f"(node {d['node']})" if d["node"] else "(all nodes)")
    if kind == "SYNC":
        return "SYNC" + (f" counter {d['counter']}" if "counter" in d else "")
    if kind == "EMCY":
        bits = f" ({', '.join(d['register_bits'])})" if d["register_bits"] else ""
        meaning = f" {d['meaning']}" if d["meaning"] else ""
        return (f"EMCY node {d['node']} 0x{d['code']:04X}{meaning}, error register "
                f"0x{d['register']:02X}{bits} [{d['vendor']}]")
    if kind in ("TPDO", "RPDO"):
        return f"{kind}{d['n']} node {d['node']} {_values_text(d['values'])}{rtr}"
    if kind == "heartbeat":
        return f"heartbeat node {d['node']} {d['state']}"
    if kind == "SDO":
        return _describe_sdo(d)
    return f"{kind} 0x{d['cob_id']:03X} [{d.get('data', '')}]{rtr}"


def _describe_sdo(d: Mapping) -> str:
    text = f"SDO node {d['node']} {d['what']}"
    if "index" in d:
        text += f" 0x{d['index']:04X}:{d['subindex']}"
        if "object" in d:
            text += f" {d['object']}"
        if "item" in d:
            text += f" ({d['item']})"
    if "abort_code" in d:
        text += f": 0x{d['abort_code']:08X} {d['abort']}"
    elif "value" in d:
        # words, COB-IDs and mapping entries (communication and mapping objects) read as hex
        hex_ = d.get("object") in _HEX_NAMES or 0x1400 <= d["index"] < 0x1C00
        text += f" = {_shown(d['value'], hex_)}"
    elif d.get("expedited") is False:
        text += f", segmented, {d['size']} bytes" if d["size"] is not None else ", segmented"
    elif "data" in d:
        text += f" [{d['data']}]" + (" last" if d.get("last") else "")
    return text
