"""The winding's temperature: the two-body thermal model of a motor datasheet.

Faulhaber and maxon give two thermal resistances and two time constants: Rth1 winding to housing,
Rth2 housing to ambient, tau_w1 the winding's and tau_w2 the motor's (housing's) time constant.
With the copper loss P = R i^2 and the heat capacities C_w = tau_w1 / Rth1, C_h = tau_w2 / Rth2:

    C_w dT_w/dt = P - (T_w - T_h) / Rth1
    C_h dT_h/dt = (T_w - T_h) / Rth1 - (T_h - T_a) / Rth2

so at a constant loss T_w settles at T_a + P (Rth1 + Rth2). R is taken at its datasheet value (the
copper's rise of 0.39 %/K is left out). sim_device/csrc/plant.h steps the same model at the
control tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ThermalParams:
    """A motor's thermal data (SI, deg C); `source` names the datasheet, `estimated` says when
    the figures are not the motor's own."""

    Rth1_K_per_W: float  # winding - housing
    Rth2_K_per_W: float  # housing - ambient
    tau_w1_s: float  # winding
    tau_w2_s: float  # motor (housing)
    T_winding_max_C: float  # the winding's (rotor's) max. permissible temperature
    source: str = ""
    estimated: bool = False

    def __post_init__(self) -> None:
        for name in ("Rth1_K_per_W", "Rth2_K_per_W", "tau_w1_s", "tau_w2_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ThermalParams: {name} must be > 0, got {value}")
