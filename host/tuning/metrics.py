"""Step-response figures from recorded or predicted (t, y, u): what the tuner reports per method.

Rise time (10-90 %), overshoot, settling time (2 % band) and peak come from control.step_info on the
samples; steady-state error is setpoint - mean of y over the last 10 % of the record; control
effort is
the peak |u|, the RMS u and the fraction of samples at the PWM limit. A response that never
crosses 10 % and 90 % of the step (an unstable loop running away, a stalled one) has no rise,
overshoot or settling figure: they are NaN, the others hold. The mismatch between a
prediction
and a measurement is their RMS difference as a percentage of the step (issue 4's <= 2 % goal).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import control
import numpy as np


@dataclass(frozen=True)
class StepMetrics:
    rise_s: float
    overshoot_pct: float
    settling_s: float
    peak: float
    steady_state_error: float
    u_peak: float
    u_rms: float
    saturated_frac: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def step_metrics(
    t,
    y,
    setpoint: float,
    u=None,
    y0: float = 0.0,
    u_limit: float = 885.0,
    settling_band: float = 0.02,
) -> StepMetrics:
    """Figures of a step from y0 to setpoint (measured in the same units as y)."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size < 3:
        raise ValueError("t and y must be 1-D arrays of the same length (at least 3 samples)")
    step = setpoint - y0
    if step == 0:
        raise ValueError("setpoint equals the starting value: there is no step to measure")
    rel = (y - y0) / step
    try:
        info = control.step_info(rel, T=t - t[0], yfinal=1.0, SettlingTimeThreshold=settling_band)
    except IndexError:  # python-control finds no 10 %/90 % crossing
        far = int(np.argmax(np.abs(rel)))
        info = {"RiseTime": math.nan, "Overshoot": math.nan, "SettlingTime": math.nan,
                "Peak": rel[far]}
    tail = y[-max(1, y.size // 10) :]
    if u is None:
        u_peak = u_rms = sat = math.nan
    else:
        u = np.asarray(u, dtype=float)
        if u.shape != y.shape:
            raise ValueError("u must have the same length as y")
        u_peak, u_rms = float(np.max(np.abs(u))), float(np.sqrt(np.mean(u**2)))
        sat = float(np.mean(np.abs(u) >= u_limit))
    return StepMetrics(
        rise_s=float(info["RiseTime"]),
        overshoot_pct=float(info["Overshoot"]),
        settling_s=float(info["SettlingTime"]),
        peak=float(y0 + step * info["Peak"]),
        steady_state_error=float(setpoint - np.mean(tail)),
        u_peak=u_peak,
        u_rms=u_rms,
        saturated_frac=sat,
    )


def mismatch_pct(y_predicted, y_measured, step: float) -> float:
    """RMS(y_predicted - y_measured) as a percentage of |step|."""
    a, b = np.asarray(y_predicted, dtype=float), np.asarray(y_measured, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"predicted and measured responses differ in length: {a.size} vs {b.size}")
    if step == 0:
        raise ValueError("step must be non-zero")
    return float(100.0 * np.sqrt(np.mean((a - b) ** 2)) / abs(step))
