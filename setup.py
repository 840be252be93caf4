"""Build the host build of firmware/ and the C plant into one extension, sim_device._native, the
numerical IK solver into host._ik, the host's controllers (impedance) into host._control, and the
host's Dynamixel codec into host._codec.

All four are ordinary CPython modules (so `pip install .` compiles them and nothing is compiled at
run time); sim_device/native.py loads _native's C entry points with ctypes from the module's own
file, host/arm/ik.py calls host._ik's functions directly, host/dynamixel/protocol.py host._codec's.
"""

from glob import glob

from setuptools import Extension, setup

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

# host._codec: Dynamixel 2.0 packets for the host (host/csrc/dxl_codec*.c), with the firmware's own
# CRC compiled in (firmware/core/crc16.c): one CRC for the board and the host, same flags.
codec = Extension(
    "host._codec",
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

setup(ext_modules=[native, ik, control, codec])
