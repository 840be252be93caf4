"""Which chip an AVR ELF was built for, read from the file (before simavr is asked to run it).

    elf_mcu("build/avr/hilbridge-uno.elf")    # -> "atmega328p"

The device name is avr-gcc's `.note.gnu.avr.deviceinfo` note (avr-libc writes it into every
program: flash/RAM/EEPROM start and size, then a string table with the `-mmcu` name); an ELF
without it (older toolchains) is named by its core architecture in e_flags (EF_AVR_MACH: avr5,
avr6), which is all simavr's harness (harness.c board_of_elf) goes by. ValueError, with a message
naming the file and what it is, for anything that is not an AVR ELF.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

EM_AVR = 83
SHT_NOTE = 7
NT_AVR_DEVICEINFO = 1
DEVICEINFO_SECTION = b".note.gnu.avr.deviceinfo"
# EF_AVR_MACH (e_flags & 0x7F) of the cores the harness runs
ARCH_NAMES = {5: "avr5", 6: "avr6"}


def _read(path: str | os.PathLike) -> bytes:
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such file")
    try:
        return p.read_bytes()
    except OSError as exc:
        raise ValueError(f"{p}: cannot read it ({exc.strerror})") from None


def _section_notes(data: bytes) -> bytes | None:
    """The bytes of the deviceinfo note section, or None."""
    shoff, = struct.unpack_from("<I", data, 32)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 46)
    if not shoff or shentsize < 40 or shstrndx >= shnum or shoff + shnum * shentsize > len(data):
        return None
    sections = [struct.unpack_from("<IIIIII", data, shoff + k * shentsize) for k in range(shnum)]
    strtab_off = sections[shstrndx][4]
    for name, kind, _flags, _addr, off, size in sections:
        end = data.find(b"\0", strtab_off + name)
        if kind == SHT_NOTE and data[strtab_off + name:end] == DEVICEINFO_SECTION:
            return data[off:off + size]
    return None


def _device_name(note: bytes) -> str | None:
    """The -mmcu name in a deviceinfo note: namesz, descsz, type, "AVR\\0", then six u32
    (flash, RAM, EEPROM start and size), the string offset table (its length in bytes, itself
    included, then the offsets: the device name's first), then the string table."""
    if len(note) < 16:
        return None
    namesz, descsz, kind = struct.unpack_from("<III", note, 0)
    desc = note[12 + (namesz + 3) // 4 * 4:][:descsz]
    if kind != NT_AVR_DEVICEINFO or len(desc) < 32:
        return None
    table_len, = struct.unpack_from("<I", desc, 24)
    if table_len < 8 or 24 + table_len > len(desc):
        return None
    name_off, = struct.unpack_from("<I", desc, 28)
    strtab = desc[24 + table_len:]
    name = strtab[name_off:].split(b"\0", 1)[0]
    return name.decode("ascii", "replace") or None


def elf_mcu(path: str | os.PathLike) -> str:
    """The chip the ELF at path was built for ("atmega2560", "atmega328p", ...; or its core
    "avr5" / "avr6" when the ELF carries no device note). ValueError if it is not an AVR ELF."""
    data = _read(path)
    if data[:4] != b"\x7fELF":
        raise ValueError(f"{path}: not an ELF file")
    if len(data) < 52 or data[4] != 1 or data[5] != 1:  # ELFCLASS32, ELFDATA2LSB
        raise ValueError(f"{path}: not a 32-bit little-endian ELF, so not an AVR program")
    machine, = struct.unpack_from("<H", data, 18)
    if machine != EM_AVR:
        raise ValueError(f"{path}: an ELF for another processor (e_machine {machine}), "
                         "not an AVR")
    note = _section_notes(data)
    name = _device_name(note) if note is not None else None
    if name is not None:
        return name.lower()
    flags, = struct.unpack_from("<I", data, 36)
    arch = flags & 0x7F
    return ARCH_NAMES.get(arch, f"avr core {arch}")
