"""Compatibility profiles on the virtual board: the Dynamixel X-series model each axis presents
(firmware/core/compat.h; docs/compat.md says what each profile has and leaves out).

    eeprom = power_on_eeprom(["xm430-w350", None], drives)    # axis 1 an XM430, axis 2 native
    Board(axes=2, motor=drives, eeprom=eeprom)

The firmware reads which profile an axis presents, and its counts per output revolution, from a
configuration record per axis in its EEPROM at power-on; a blank record is hilbridge's own table
(Model Number 18498), the default.  The counts per output revolution are the drive's: encoder
counts x4 at the motor shaft times the gear ratio (position 4096 per output revolution).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

from motor_models.dc_motor import Drive
from sim_device.compat_models import (
    CONFIG_ADDR,
    CONFIG_SIZE,
    CONFIG_STRIDE,
    MODELS,
    CompatModel,
)

NATIVE = "native"  # what --model calls hilbridge's own table
BY_NAME = {m.name: m for m in MODELS}
_BLANK_RECORD = b"\xff" * CONFIG_SIZE


def model_names() -> list[str]:
    return [NATIVE, *BY_NAME]


def get_model(name: str) -> CompatModel | None:
    """The model called name (None: the native profile); ValueError naming the known ones."""
    if name == NATIVE:
        return None
    if name not in BY_NAME:
        raise ValueError(f"unknown model {name!r} (known: {', '.join(model_names())})")
    return BY_NAME[name]


def counts_per_output_rev(drive: Drive) -> float:
    """R: encoder counts per revolution of the gearbox's output."""
    return drive.encoder.counts_per_rev * drive.gearbox.ratio


def config_record(model: CompatModel, counts_per_rev: float) -> bytes:
    """compat.h's record: 'H' 'X', profile, R as a little-endian float, checksum."""
    if not (counts_per_rev > 0 and math.isfinite(counts_per_rev)):
        raise ValueError(f"counts per output revolution must be positive, got {counts_per_rev}")
    body = b"HX" + bytes([model.profile]) + struct.pack("<f", counts_per_rev)
    return body + bytes([0xFF - sum(body) % 256])


def parse_model_spec(text: str, n_axes: int) -> list[str | None]:
    """--model: one name for every axis ("xm430-w350"), or ID=NAME pairs ("1=xl430-w250,3=
    xl330-m288", the other IDs native).  One entry per axis (ID k + 1): a model name, or None
    for the native profile.  ValueError naming what is wrong."""
    text = text.strip()
    if "=" not in text:
        get_model(text)
        return [None if text == NATIVE else text] * n_axes
    out: list[str | None] = [None] * n_axes
    for part in text.split(","):
        ident, sep, name = part.partition("=")
        if not sep or not ident.strip().isdigit():
            raise ValueError(f"{part!r}: give ID=MODEL (e.g. 1=xm430-w350)")
        k = int(ident) - 1
        if not 0 <= k < n_axes:
            raise ValueError(f"{part!r}: ID {int(ident)} is not one of the board's IDs "
                             f"1..{n_axes}")
        get_model(name.strip())
        out[k] = None if name.strip() == NATIVE else name.strip()
    return out


def power_on_eeprom(models: Sequence[str | None] | None, drives: Sequence[Drive],
                    image: bytes | None = None, size: int = 1024) -> bytes | None:
    """The EEPROM a board powers on with: image (a saved one; None: erased) with each axis'
    configuration record set from models (one name or None per axis; None: the records image
    holds stay).  None if there is neither (the board's own erased EEPROM)."""
    if models is None and image is None:
        return None
    if image is not None and len(image) != size:
        raise ValueError(f"an EEPROM image holds {size} bytes, got {len(image)}")
    buf = bytearray(image if image is not None else b"\xff" * size)
    if models is not None:
        if len(models) != len(drives):
            raise ValueError(f"{len(drives)} axes but {len(models)} models given")
        for k, (name, drive) in enumerate(zip(models, drives, strict=True)):
            model = get_model(name) if name is not None else None
            record = _BLANK_RECORD if model is None else config_record(
                model, counts_per_output_rev(drive))
            at = CONFIG_ADDR + k * CONFIG_STRIDE
            buf[at:at + CONFIG_SIZE] = record
    return bytes(buf)


def decode_record(record: bytes) -> tuple[CompatModel, float] | None:
    """A configuration record's model and counts per output revolution; None for a blank or
    damaged one (the firmware's compat_config_decode: the native profile)."""
    if len(record) != CONFIG_SIZE or record[:2] != b"HX" or sum(record) % 256 != 0xFF:
        return None
    if not 1 <= record[2] <= len(MODELS):
        return None
    (counts_per_rev,) = struct.unpack("<f", record[3:7])
    if not (counts_per_rev > 0 and math.isfinite(counts_per_rev)):
        return None
    return MODELS[record[2] - 1], counts_per_rev


def config_models(image: bytes, n_axes: int) -> list[str | None]:
    """The model each of n_axes axes presents by the EEPROM image's records (None: native)."""
    out = []
    for k in range(n_axes):
        at = CONFIG_ADDR + k * CONFIG_STRIDE
        decoded = decode_record(image[at:at + CONFIG_SIZE])
        out.append(None if decoded is None else decoded[0].name)
    return out
