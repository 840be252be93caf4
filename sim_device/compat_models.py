"""The X-series models the board can present (compatibility profiles), generated from
firmware/core/compat.def and compat.h -- do not edit.

Regenerate with `python -m host.tools.gen_compat`; units: compat.def's header.
"""

from typing import NamedTuple


class CompatModel(NamedTuple):
    """One row of compat.def; profile is its index in the board configuration record."""

    profile: int
    key: str
    name: str
    number: int
    firmware: int
    current_uA: int
    current_limit: int
    velocity_limit: int
    velocity_max: int
    voltage_max: int
    voltage_min: int
    voltage_lo: int
    voltage_hi: int
    shutdown: int
    baud_max: int
    pwm_slope: int
    indirect_n: int
    indirect_blocks: int


# fmt: off
MODELS = (
    CompatModel(1, 'XM430_W350', 'xm430-w350', 1020, 48, 2690, 1193, 200, 1023, 160, 95, 95,
                160, 52, 7, 0, 28, 2),
    CompatModel(2, 'XL430_W250', 'xl430-w250', 1060, 48, 0, 0, 265, 1023, 140, 60, 60, 140, 52,
                7, 0, 28, 2),
    CompatModel(3, 'XL330_M288', 'xl330-m288', 1200, 46, 1000, 1750, 445, 2047, 70, 35, 31, 70,
                53, 6, 140, 20, 1),
    CompatModel(4, 'XL330_M077', 'xl330-m077', 1190, 46, 1000, 1750, 1620, 2047, 70, 35, 31, 70,
                53, 6, 140, 20, 1),
)
# fmt: on

CONFIG_ADDR = 960
CONFIG_STRIDE = 8
CONFIG_SIZE = 8
UNITS_PER_REV = 4096
