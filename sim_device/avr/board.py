"""AvrBoard: the lockstep API of sim_device.board.Board on the avr tier (sim_device/avr/harness.h).

The harness library is the extension sim_device.avr._harness that `pip install` builds where the
simavr headers are (setup.py, build_config.py), else `make avr-sim`'s build/avr/libhbavr.so; the
ELFs are `make firmware-avr`'s, or any build of the sketch given as elf= (never built at import or
run time). HILBRIDGE_AVR_LIB and HILBRIDGE_AVR_ELF override where they are looked for.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
import math
import os
from collections.abc import Sequence
from ctypes import (
    POINTER,
    c_char_p,
    c_double,
    c_int,
    c_int32,
    c_int64,
    c_uint8,
    c_uint32,
    c_uint64,
    c_void_p,
)
from dataclasses import dataclass
from pathlib import Path

from motor_models.dc_motor import Drive
from sim_device.arm import ArmDrive, ArmParams
from sim_device.avr import build_config
from sim_device.avr.elf import elf_mcu
from sim_device.board import LockstepBoard
from sim_device.faults import Fault, FaultC, FaultEventC
from sim_device.native import PlantParams, ThermalC

ROOT = Path(__file__).resolve().parents[2]


def _harness_path() -> Path:
    """HILBRIDGE_AVR_LIB, else the installed extension beside this file, else make's build."""
    if env := os.environ.get("HILBRIDGE_AVR_LIB"):
        return Path(env)
    here = Path(__file__).resolve().parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        if (here / f"_harness{suffix}").is_file():
            return here / f"_harness{suffix}"
    return ROOT / "build" / "avr" / "libhbavr.so"


LIB_PATH = _harness_path()
ELF_PATH = Path(os.environ.get("HILBRIDGE_AVR_ELF", ROOT / "build" / "avr" / "hilbridge-mega.elf"))
AVR_MAX_AXES = 3
AVR_EEPROM_SIZE = 1024  # harness.h HB_AVR_EEPROM_SIZE (hal.h HAL_EEPROM_SIZE)
F_CPU_HZ = 16_000_000


@dataclass(frozen=True)
class Chip:
    """What probes and stack checks need to know of a board's chip: RAMEND and the interrupt
    vectors (avr-libc's iom2560.h / iom328p.h; 4 bytes per vector), and the cycles from an
    interrupt's flag to its vector (ATmega2560 datasheet 7.8: 5, ATmega328P 6.7: 4)."""

    name: str
    mcu: str  # avr-gcc's -mmcu name, as elf.elf_mcu reads it from an ELF
    elf: Path
    axes: int
    ram_end: int
    vectors: dict[str, int]
    int_response_cycles: int

    def vector_addr(self, name: str) -> int:
        """Flash byte address of a vector, for AvrBoard.probe."""
        return 4 * self.vectors[name]


# The boards `make firmware-avr` builds (firmware/arduino/avr.mk), by their build names.
BOARDS = {
    "mega": Chip("ATmega2560", "atmega2560", ELF_PATH, 3, 0x21FF,
                 {"INT0": 1, "USART0_RX": 25}, 5),
    "mega-1axis": Chip("ATmega2560", "atmega2560",
                       ELF_PATH.with_name("hilbridge-mega-1axis.elf"), 1, 0x21FF,
                       {"INT0": 1, "USART0_RX": 25}, 5),
    # the Mega build without the encoder guard (hal_avr.c): its watchdog the last line alone
    "mega-noguard": Chip("ATmega2560", "atmega2560",
                         ELF_PATH.with_name("hilbridge-mega-noguard.elf"), 3, 0x21FF,
                         {"INT0": 1, "USART0_RX": 25}, 5),
    "uno": Chip("ATmega328P", "atmega328p", ELF_PATH.with_name("hilbridge-uno.elf"), 2, 0x08FF,
                {"PCINT1": 4, "USART0_RX": 18}, 4),
}


class _Config(ctypes.Structure):
    _fields_ = [("n_axes", c_uint32), ("physics_dt_max_s", c_double), ("v_supply_V", c_double),
                ("eeprom", c_void_p)]


class _AxisStateC(ctypes.Structure):
    _fields_ = [("theta_rad", c_double), ("omega_rad_s", c_double), ("current_A", c_double),
                ("voltage_V", c_double), ("tau_load_Nm", c_double), ("count", c_int64),
                ("duty", c_int32), ("edges", c_uint64), ("winding_C", c_double),
                ("housing_C", c_double)]


class _ProbeStatsC(ctypes.Structure):
    _fields_ = [("count", c_uint64), ("total", c_uint64), ("min", c_uint64), ("max", c_uint64),
                ("last", c_uint64), ("stack_max", c_uint32)]


@dataclass(frozen=True)
class AvrAxisState:
    """One axis of the avr tier: the plant and the H-bridge as the harness sees its pins."""

    theta_rad: float
    omega_rad_s: float
    current_A: float
    voltage_V: float
    tau_load_Nm: float
    count: int  # the shaft's encoder position
    duty: int  # the bridge output as a duty in hal.h units (+-885)
    edges: int  # transitions the shaft made (on the pins unless an encoder fault lost them)
    winding_C: float = 25.0  # the thermal model, deg C
    housing_C: float = 25.0


@dataclass(frozen=True)
class ProbeStats:
    """Cycles of a probed routine (harness.h): entry to return, nested interrupts excluded; and
    stack_max, the bytes from the top of RAM its deepest call reached (nested interrupts
    included)."""

    count: int
    total: int
    min: int
    max: int
    last: int
    stack_max: int

    @property
    def mean(self) -> float:
        return self.total / self.count if self.count else math.nan


# The core (EF_AVR_MACH) a board's chip has, for an ELF without a device note (elf.py).
CORE_OF_MCU = {"atmega2560": "avr6", "atmega328p": "avr5"}


def harness_missing_reason(lib_path: Path | None = None,
                           lacking: list[tuple[str, str]] | None = None) -> str | None:
    """Why the harness library is not there (None if it is): the headers its build needs that
    this machine lacks, named with their Debian packages, or how to build it."""
    lib_path = LIB_PATH if lib_path is None else lib_path
    if lib_path.exists():
        return None
    lacking = build_config.missing() if lacking is None else lacking
    if lacking:
        return (f"the simavr harness is not built: {build_config.missing_text(lacking)}, then "
                "reinstall hilbridge (pip install .)")
    return ("the simavr harness is not built: reinstall hilbridge (pip install .; the headers "
            "are here now) or run `make avr-sim` in a checkout")


def board_of_elf(elf: str | os.PathLike, board: str | None = None) -> str:
    """The BOARDS name an ELF runs on: the board whose chip it was built for, which must be
    `board` when one is given. ValueError (one line naming the file) for anything else."""
    mcu = elf_mcu(elf)
    names = [n for n in ("mega", "uno") if mcu in (BOARDS[n].mcu, CORE_OF_MCU[BOARDS[n].mcu])]
    if not names:
        chips = ", ".join(f"{BOARDS[n].mcu} (--board {n})" for n in ("mega", "uno"))
        raise ValueError(f"{elf}: built for {mcu}; the avr tier runs {chips}")
    if board is not None and board not in names:
        raise ValueError(f"{elf}: built for {mcu}, but --board {board} is an "
                         f"{BOARDS[board].mcu}")
    return names[0]


def unavailable_reason(elf: str | os.PathLike | None = None) -> str | None:
    """Why the avr tier cannot run here (None if it can): the harness, or the ELF to run (the
    Mega build without `elf`)."""
    if (why := harness_missing_reason()) is not None:
        return why
    if elf is None and not ELF_PATH.exists():
        return (f"{ELF_PATH} not built (needs gcc-avr avr-libc arduino-core-avr; "
                "`make firmware-avr` in a checkout), or give --elf FILE")
    return None


def available() -> bool:
    return unavailable_reason() is None


_lib = None


def lib() -> ctypes.CDLL:
    global _lib
    if _lib is None:
        if (why := harness_missing_reason()) is not None:
            raise RuntimeError(f"avr tier unavailable: {why}")
        L = ctypes.CDLL(str(LIB_PATH))
        sigs = {
            "hb_avr_new": (c_void_p, [c_char_p, POINTER(_Config), POINTER(PlantParams),
                                      POINTER(c_char_p)]),
            "hb_avr_free": (None, [c_void_p]),
            "hb_avr_eeprom": (c_uint32, [c_void_p, c_char_p, c_uint32]),
            "hb_avr_step_s": (c_double, [c_void_p]),
            "hb_avr_cycles": (c_uint64, [c_void_p]),
            "hb_avr_resets": (c_uint32, [c_void_p]),
            "hb_avr_steps": (c_uint64, [c_void_p]),
            "hb_avr_time_s": (c_double, [c_void_p]),
            "hb_avr_run": (c_int, [c_void_p, c_uint64]),
            "hb_avr_rx": (None, [c_void_p, c_char_p, c_uint32]),
            "hb_avr_tx": (c_uint32, [c_void_p, c_char_p, c_uint32]),
            "hb_avr_baud": (c_uint32, [c_void_p]),
            "hb_avr_rx_overruns": (c_uint64, [c_void_p]),
            "hb_avr_stack_unused": (c_uint32, [c_void_p]),
            "hb_avr_axis_state": (c_int, [c_void_p, c_uint32, POINTER(_AxisStateC)]),
            "hb_avr_set_load_torque": (c_int, [c_void_p, c_uint32, c_double]),
            "hb_avr_encoder_drive": (c_int, [c_void_p, c_uint32, c_double]),
            "hb_avr_symbol": (c_int64, [c_void_p, c_char_p]),
            "hb_avr_peek": (c_int, [c_void_p, c_uint32, POINTER(c_uint8), c_uint32]),
            "hb_avr_probe": (c_int, [c_void_p, c_uint32, c_uint32]),
            "hb_avr_probe_stats": (c_int, [c_void_p, c_uint32, POINTER(_ProbeStatsC)]),
            "hb_avr_serve": (c_int, [c_void_p, c_int, POINTER(c_int32)]),
            "hb_avr_attach_arm": (c_int, [c_void_p, POINTER(ArmParams), POINTER(ArmDrive),
                                          c_uint32]),
            "hb_avr_set_arm_wrench": (c_int, [c_void_p, POINTER(c_double)]),
            "hb_avr_arm_joints": (c_int, [c_void_p, POINTER(c_double), POINTER(c_double)]),
            "hb_avr_arm_events": (c_uint64, [c_void_p]),
            "hb_avr_bench_bare_s": (c_double, [c_char_p, c_uint64]),
            "hb_avr_set_fault_seed": (c_int, [c_void_p, c_uint64]),
            "hb_avr_add_fault": (c_int, [c_void_p, POINTER(FaultC)]),
            "hb_avr_fault_event": (c_int, [c_void_p, POINTER(FaultEventC)]),
            "hb_avr_set_thermal": (c_int, [c_void_p, c_uint32, POINTER(ThermalC)]),
            "hb_avr_brownouts": (c_uint32, [c_void_p]),
        }
        for name, (res, args) in sigs.items():
            fn = getattr(L, name)
            fn.restype, fn.argtypes = res, args
        _lib = L
    return _lib


class AvrBoard(LockstepBoard):
    """The ELF on a simulated ATmega2560 (or ATmega328P: an Uno ELF, 2 axes) with `axes` drives
    attached (Dynamixel IDs 1..axes are answered for the firmware's 3 axes; axes without a plant
    see no encoder edges).

    Same wire and clock API as sim_device.board.Board (write/read/transact/step/run_steps,
    axis_state, set_load_torque), the same arm coupling (arm, arm_zero_rad, arm_update_steps,
    set_end_effector_wrench, arm_joints: the native tier's arm plant, csrc/arm.h), plus the CPU's
    view: cycles, symbol, peek, probe. physics_dt_s None: 50 us, or ARM_PHYSICS_STEP_S with an
    arm. faults, fault_seed, add_fault, fault_events: as Board's (sim_device/faults.py); resets
    (its watchdog's) and brownouts count the CPU's restarts."""

    def __init__(self, axes: int = 3, motor: str | Drive | Sequence[str | Drive] = "seed004",
                 physics_dt_s: float | None = None, elf: str | os.PathLike | None = None,
                 arm=None, arm_zero_rad: Sequence[float] | None = None,
                 arm_update_steps: int | None = None,
                 models: Sequence[str | None] | None = None, eeprom: bytes | None = None,
                 faults: Sequence[str | Fault] = (), fault_seed: int = 0) -> None:
        self._ptr = None
        if not isinstance(axes, int) or not 1 <= axes <= AVR_MAX_AXES:
            raise ValueError(f"axes must be 1..{AVR_MAX_AXES}, got {axes!r}")
        v_supply_V, physics_dt_s = self._take_drives(axes, motor, arm, physics_dt_s)
        L = lib()
        ee = self._power_on_eeprom(models, eeprom, AVR_EEPROM_SIZE)
        cfg = _Config(n_axes=axes, physics_dt_max_s=physics_dt_s, v_supply_V=v_supply_V,
                      eeprom=ctypes.cast(ee, c_void_p) if ee is not None else None)
        params = self._plant_params(self.drives, arm is not None)
        err = c_char_p()
        path = str(elf if elf is not None else ELF_PATH).encode()
        self._ptr = L.hb_avr_new(path, ctypes.byref(cfg), params, ctypes.byref(err))
        if not self._ptr:
            raise ValueError(err.value.decode())
        self.n_axes = axes
        if arm is not None:
            self._attach_arm(arm, arm_zero_rad, arm_update_steps)
        self._init_wire()
        self._set_thermal()
        self._init_faults(fault_seed)
        for f in faults:
            self.add_fault(f)

    def _free(self, ptr) -> None:
        lib().hb_avr_free(ptr)

    def _c(self, name: str):
        return getattr(lib(), "hb_avr_" + name)

    # -- clock --
    @property
    def time_s(self) -> float:
        return lib().hb_avr_time_s(self.ptr)

    @property
    def steps(self) -> int:
        return lib().hb_avr_steps(self.ptr)

    @property
    def step_s(self) -> float:
        return lib().hb_avr_step_s(self.ptr)

    @property
    def tick_s(self) -> float:
        """The firmware's control period (HB_CONTROL_HZ in hal_avr.h)."""
        return 1e-3

    @property
    def cycles(self) -> int:
        """CPU cycles since reset (boot included)."""
        return lib().hb_avr_cycles(self.ptr)

    @property
    def resets(self) -> int:
        """Resets the CPU did by itself since power-on (its hardware watchdog)."""
        return lib().hb_avr_resets(self.ptr)

    @property
    def brownouts(self) -> int:
        """Brown-outs the CPU went through (a supply fault below 6 V, then back)."""
        return lib().hb_avr_brownouts(self.ptr)

    def run_steps(self, n: int) -> None:
        if lib().hb_avr_run(self.ptr, n) != 0:
            raise RuntimeError("the simulated CPU crashed")

    # -- wire --
    def write(self, data: bytes) -> None:
        data = bytes(data)
        lib().hb_avr_rx(self.ptr, data, len(data))

    def _tx_into(self, buf, cap: int) -> int:
        return lib().hb_avr_tx(self.ptr, buf, cap)

    @property
    def baud(self) -> int:
        return lib().hb_avr_baud(self.ptr)

    _eeprom_size = AVR_EEPROM_SIZE

    def _eeprom_into(self, buf, cap: int) -> int:
        return lib().hb_avr_eeprom(self.ptr, buf, cap)

    @property
    def rx_overruns(self) -> int:
        """Received bytes the USART lost (both UDR0 places unread when the next one completed)."""
        return lib().hb_avr_rx_overruns(self.ptr)

    @property
    def stack_unused(self) -> int:
        """RAM bytes above .bss the stack has not reached since reset (its headroom so far)."""
        return lib().hb_avr_stack_unused(self.ptr)

    # -- test bench --
    def axis_state(self, i: int) -> AvrAxisState:
        s = _AxisStateC()
        lib().hb_avr_axis_state(self.ptr, self._axis(i), ctypes.byref(s))
        return AvrAxisState(**{name: getattr(s, name) for name, _ in _AxisStateC._fields_})

    def set_load_torque(self, i: int, tau_Nm: float) -> None:
        lib().hb_avr_set_load_torque(self.ptr, self._axis(i), tau_Nm)

    def encoder_drive(self, i: int, edges_per_s: float | None) -> None:
        """Drive axis i's encoder pins at a constant edge rate (None: back to the plant)."""
        rate = math.nan if edges_per_s is None else float(edges_per_s)
        lib().hb_avr_encoder_drive(self.ptr, self._axis(i), rate)

    # -- the CPU's view --
    def symbol(self, name: str) -> int:
        """Byte address of an ELF symbol (data symbols: 0x800000 + RAM address)."""
        addr = lib().hb_avr_symbol(self.ptr, name.encode())
        if addr < 0:
            raise KeyError(f"no symbol {name!r} in the firmware ELF")
        return addr

    def peek(self, addr: int, size: int) -> bytes:
        """size bytes of the data space (RAM/I-O) at addr (a data symbol's 0x800000 is removed)."""
        buf = (c_uint8 * size)()
        if lib().hb_avr_peek(self.ptr, addr & 0xFFFF, buf, size) != 0:
            raise ValueError(f"{size} bytes at {addr:#x} are outside the data space")
        return bytes(buf)

    def probe(self, slot: int, where: str | int | None) -> None:
        """Count the cycles of the routine at `where` (symbol or flash byte address; an interrupt
        vector n is at 4 * n) in probe slot 0..7; None switches the slot off."""
        addr = 0 if where is None else where if isinstance(where, int) else self.symbol(where)
        if lib().hb_avr_probe(self.ptr, slot, addr) != 0:
            raise IndexError(f"probe slot {slot} outside 0..7")

    def probe_stats(self, slot: int) -> ProbeStats:
        s = _ProbeStatsC()
        lib().hb_avr_probe_stats(self.ptr, slot, ctypes.byref(s))
        return ProbeStats(count=s.count, total=s.total, min=s.min, max=s.max, last=s.last,
                          stack_max=s.stack_max)
