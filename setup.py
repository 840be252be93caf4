"""Build the host build of firmware/ and the C plant into one extension, sim_device._native, the
numerical IK solver into host._ik, the host's controllers (impedance) into host._control, and the
host's Dynamixel codec into host.dynamixel._codec.

All four are ordinary CPython modules (so `pip install .` compiles them and nothing is compiled at
run time); sim_device/native.py loads _native's C entry points with ctypes from the module's own
file, host/arm/ik.py calls host._ik's functions directly, host/dynamixel/protocol.py
host.dynamixel._codec's.

Where the simavr and libelf headers are present, also the avr tier's harness,
sim_device.avr._harness (a library for ctypes, sim_device/avr/board.py); where they are not, the
install goes on without it and the avr tier's error names the missing Debian packages
(sim_device/avr/build_config.py decides both).
"""

import importlib.util
import sys
from glob import glob
from pathlib import Path

from setuptools import Extension, setup

ROOT = Path(__file__).resolve().parent

# motor_models/csrc: the DH step and the Cholesky solve that the arm plant and the IK share
sources = sorted(
    glob("firmware/core/*.c") + glob("firmware/hal/sim/*.c") + glob("sim_device/csrc/*.c")
    + glob("motor_models/csrc/*.c")
)

native = Extension(
    "sim_device._native",
    sources=sources,
    include_dirs=["firmware/core", "firmware/hal", "firmware/hal/sim", "sim_device/csrc",
                  "motor_models/csrc"],
    # the virtual board hosts up to six axes: one 6-joint arm per board (the dual-arm study's
    # boards, docs/dualarm.md); the AVR builds keep their own (board_config.h)
    define_macros=[("FW_MAX_AXES", "6")],
    # -O3 -flto: the board's hot path crosses translation units (encoder edge -> fw.c -> axis.c ->
    # quadrature.c, tick -> pid.c ...); whole-program inlining is 1.3x the lockstep real-time
    # factor (benchmarks/bench_arm.py). -fno-semantic-interposition: calls inside the module are
    # direct, not through the PLT (every symbol stays exported for ctypes).
    extra_compile_args=["-std=c99", "-O3", "-flto=auto", "-fno-semantic-interposition",
                        "-Wall", "-Wextra", "-Werror", "-fvisibility=default"],
    extra_link_args=["-O3", "-flto=auto"],
    depends=sorted(glob("firmware/core/*.h") + glob("firmware/core/*.def")
                   + glob("sim_device/csrc/*.h") + glob("motor_models/csrc/*.h")),
)

# host._ik: the numerical IK loop (host/csrc/ik.c, called by host/arm/ik.py), same flags.
ik = Extension(
    "host._ik",
    sources=sorted(glob("host/csrc/ik*.c") + glob("motor_models/csrc/*.c")),
    include_dirs=["host/csrc", "motor_models/csrc"],
    extra_compile_args=["-std=c99", "-O3", "-flto=auto", "-fno-semantic-interposition",
                        "-Wall", "-Wextra", "-Werror"],
    extra_link_args=["-O3", "-flto=auto"],
    depends=sorted(glob("host/csrc/ik*.h") + glob("motor_models/csrc/*.h")),
)

# host.dynamixel._codec (beside the protocol module that wraps it, so importing it does not import
# the package host and its Dynamixel client back): Dynamixel 2.0 packets for the host
# (host/csrc/dxl_codec*.c), with the firmware's own
# CRC compiled in (firmware/core/crc16.c): one CRC for the board and the host, same flags.
codec = Extension(
    "host.dynamixel._codec",
    sources=sorted(glob("host/csrc/dxl_codec*.c")) + ["firmware/core/crc16.c"],
    include_dirs=["host/csrc", "firmware/core"],
    extra_compile_args=["-std=c99", "-O3", "-flto=auto", "-fno-semantic-interposition",
                        "-Wall", "-Wextra", "-Werror"],
    extra_link_args=["-O3", "-flto=auto"],
    depends=sorted(glob("host/csrc/dxl_codec*.h")) + ["firmware/core/crc16.h"],
)

# host._control: the impedance controller's step (host/csrc/impedance.c; host/arm/impedance.py
# binds it with ctypes, as sim_device/native.py binds _native), same flags.
control = Extension(
    "host._control",
    sources=sorted(glob("host/csrc/impedance*.c") + ["host/csrc/control_module.c"]
                   + glob("motor_models/csrc/*.c")),
    include_dirs=["host/csrc", "motor_models/csrc"],
    extra_compile_args=["-std=c99", "-O3", "-flto=auto", "-fno-semantic-interposition",
                        "-Wall", "-Wextra", "-Werror", "-fvisibility=default"],
    extra_link_args=["-O3", "-flto=auto"],
    depends=sorted(glob("host/csrc/*.h") + glob("motor_models/csrc/*.h")),
)



def _build_config():
    """sim_device/avr/build_config.py by its path: the package is not importable yet."""
    spec = importlib.util.spec_from_file_location(
        "hilbridge_avr_build_config", ROOT / "sim_device" / "avr" / "build_config.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def avr_harness(lacking=None):
    """The harness extension, or None (and a note why on stderr) without simavr's headers
    (lacking: the (header, package) pairs build_config.missing() finds, by default)."""
    cfg = _build_config()
    lacking = cfg.missing() if lacking is None else lacking
    if lacking:
        print(f"hilbridge: the avr tier's harness is not built: {cfg.missing_text(lacking)}",
              file=sys.stderr)
        return None
    return Extension(
        "sim_device.avr._harness",
        sources=cfg.sources(ROOT),
        include_dirs=list(cfg.INCLUDE_DIRS),
        libraries=list(cfg.LIBRARIES),
        extra_compile_args=list(cfg.COMPILE_ARGS),
        depends=sorted(glob("sim_device/avr/*.h") + glob("sim_device/csrc/*.h")
                       + glob("motor_models/csrc/*.h")),
    )


# setuptools runs this file as __main__ (build_meta, pip); tests load it to call avr_harness()
if __name__ == "__main__":
    setup(ext_modules=[native, ik, control, codec]
          + [e for e in (avr_harness(),) if e is not None])
