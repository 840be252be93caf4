"""A current-loop tuning session as `hilbridge tune --loop current` runs it: the design from the
motor's R and L (host.tuning.current), its margins, its predicted steps and, on a device, the
measured ones.

    from host.tuning.session import plant_source
    from host.tuning.current_session import tune_current
    out = tune_current(plant_source(motor="seed004"), emulator=lockstep_emulator)
    out.current.items(), out.cascade.items(), out.ok

Verification (on a device): a Goal Current step in Operating Mode 0 from rest, its rise time
(10-90 %) and overshoot against the prediction (the firmware's loops on the sampled motor,
back-EMF and feed-forward included) within RISE_TOL_S and OVERSHOOT_TOL_PCT; a position step in
mode 5 with the cascade's gains, which must end within its reach tolerance of the goal.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from host import control_table as ct
from host.errors import UsageError
from host.tuning import current as cur
from host.tuning.metrics import StepMetrics, mismatch_pct, step_metrics

DEFAULT_CURRENT_STEP_MA = 300
CURRENT_RECORD_S = 0.03  # the free seed motor reaches half its supply's back-EMF in ~50 ms
CASCADE_RECORD_S = 1.0
# measured against predicted: a tick of the device's time base, and a tenth of the rise besides
RISE_TOL_S = cur.TICK_S
RISE_TOL_FRAC = 0.1
OVERSHOOT_TOL_PCT = 5.0
REACH_TOL_FRAC = 0.02  # of the step, or the dead band and a count if that is more


@dataclass
class Step:
    """A verification step: its prediction and (on a device) its measurement, with figures."""

    setpoint: float
    unit: str
    predicted: object  # host.tuning.predict.Response
    measured: object | None = None

    def metrics(self, resp) -> StepMetrics:
        return step_metrics(resp.t, resp.y, resp.setpoint, resp.u)

    def mismatch_pct(self) -> float:
        if self.measured is None:
            return math.nan
        idx = [round(t / cur.TICK_S) for t in self.measured.t]
        idx = [i for i in idx if i < self.predicted.y.size]
        pred = self.predicted.y[idx]
        return mismatch_pct(pred, self.measured.y[: len(idx)], self.setpoint)

    def as_dict(self) -> dict:
        out = {"setpoint": self.setpoint, "unit": self.unit,
               "predicted": self.metrics(self.predicted).as_dict()}
        if self.measured is not None:
            out["measured"] = self.metrics(self.measured).as_dict()
            out["mismatch_pct"] = self.mismatch_pct()
            out["final"] = float(self.measured.y[-1])
        return out


@dataclass
class CurrentOutcome:
    plant: str
    device: str
    pole: float
    current: cur.CurrentGains
    cascade: cur.CascadeGains
    margins: dict  # loop name -> host.tuning.sampled_margins.Margins
    current_step: Step
    cascade_step: Step
    reach_tol_counts: float

    @property
    def measured(self) -> bool:
        return self.current_step.measured is not None

    def rise_tol_s(self) -> float:
        """RISE_TOL_S + RISE_TOL_FRAC of the predicted rise, plus the ticks a realtime record
        missed around the rise: a rise read off samples 3 ticks apart is known to 3 ticks."""
        s = self.current_step
        p = s.metrics(s.predicted)
        t = np.asarray(s.measured.t)
        around = np.diff(t[t <= 2.0 * p.rise_s + RISE_TOL_S])
        missed = max(0.0, float(around.max()) - cur.TICK_S) if len(around) else 0.0
        return RISE_TOL_S + RISE_TOL_FRAC * p.rise_s + missed

    def current_within(self) -> bool:
        """The measured current step's rise and overshoot are the predicted ones (tolerances)."""
        s = self.current_step
        p, m = s.metrics(s.predicted), s.metrics(s.measured)
        rise_ok = abs(m.rise_s - p.rise_s) <= self.rise_tol_s()
        os_ok = abs(m.overshoot_pct - p.overshoot_pct) <= OVERSHOOT_TOL_PCT
        return bool(rise_ok and os_ok)

    def goal_reached(self) -> bool:
        s = self.cascade_step
        return bool(abs(s.measured.y[-1] - s.setpoint) <= self.reach_tol_counts)

    @property
    def failures(self) -> list[str]:
        if not self.measured:
            return []
        out = []
        if not self.current_within():
            s = self.current_step
            p, m = s.metrics(s.predicted), s.metrics(s.measured)
            out.append(f"current step: rise {_ms(m.rise_s)}, overshoot "
                       f"{_pct(m.overshoot_pct)}, predicted {_ms(p.rise_s)}, "
                       f"{_pct(p.overshoot_pct)} (tolerance {self.rise_tol_s() * 1e3:.3g} ms, "
                       f"{OVERSHOOT_TOL_PCT:g} %)")
        if not self.goal_reached():
            s = self.cascade_step
            out.append(f"mode 5 step: ended at {s.measured.y[-1]:.0f} counts, goal "
                       f"{s.setpoint:.0f} +- {self.reach_tol_counts:.0f}")
        return out

    @property
    def ok(self) -> bool:
        return not self.failures

    def as_dict(self) -> dict:
        return {
            "plant": self.plant,
            "device": self.device,
            "loop": "current",
            "pole": self.pole,
            "current": {**self.current.items(), "kii": self.current.kii, "kip": self.current.kip,
                        "kff": self.current.kff},
            "cascade": {**self.cascade.items(), "kpp": self.cascade.kpp,
                        "kvp": self.cascade.kvp, "kvi": self.cascade.kvi,
                        "dead_band_counts": self.cascade.dead_band_counts()},
            "margins": {name: {"pm_deg": m.pm_deg, "gm_db": _db(m.gm), "wc_rad_s": m.wc_rad_s,
                               "ms": m.ms} for name, m in self.margins.items()},
            "current_step": self.current_step.as_dict(),
            "cascade_step": {**self.cascade_step.as_dict(),
                             "reach_tol_counts": self.reach_tol_counts},
            "ok": self.ok,
            "failures": self.failures,
        }


def _ms(t_s: float) -> str:
    return "none (no 10-90 % crossing)" if math.isnan(t_s) else f"{t_s * 1e3:.1f} ms"


def _pct(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:.1f} %"


def _db(gm: float) -> float:
    return 20.0 * math.log10(gm) if gm > 0 else math.nan


def tune_current(
    source,
    pole: float = cur.DEFAULT_POLE,
    pm_deg: float = cur.DEFAULT_VELOCITY_PM_DEG,
    current_step_mA: int = DEFAULT_CURRENT_STEP_MA,
    step_counts: int = 200,
    device=None,
    device_label: str | None = None,
    emulator: Callable | None = None,
) -> CurrentOutcome:
    """Design the current loop and the cascade for source's drive (a host.tuning.session
    PlantSource), predict both verification steps and, on a device (or the emulator factory's),
    measure them. UsageError for a source without a motor model; ValueError when an item cannot
    hold a gain or no velocity crossover has pm_deg."""
    from host.tuning.current_experiments import CurrentExperiments, as_response

    drive = source.drive
    if drive is None:
        raise UsageError("--loop current needs the motor's R and L: a motor preset or a robot "
                         "joint (a transfer function has none)")
    if current_step_mA == 0 or step_counts == 0:
        raise UsageError("the current step and the position step must be non-zero")
    gains = cur.design_current(drive, pole)
    cascade = cur.design_cascade(drive, gains, pm_deg)
    margins = cur.Loops(cur.SampledMotor(drive), gains, cascade).margins()
    reach = max(REACH_TOL_FRAC * abs(step_counts), cascade.dead_band_counts() + 1.0)
    with contextlib.ExitStack() as stack:
        label = "model only"
        if emulator is not None:
            device = stack.enter_context(emulator(source.drives))
            label = "emulator (lockstep)"
        elif device is not None:
            label = f"{device.client.transport.channel} (realtime)"
        ex = None if device is None else CurrentExperiments(device, source.dxl_id)
        limit_mA = ex.current_limit_mA() if ex else ct.CURRENT_LIMIT.default
        if abs(current_step_mA) > limit_mA:
            raise UsageError(f"the current step {current_step_mA} mA is beyond the Current "
                             f"Limit (38) of {limit_mA} mA")
        ticks_i = round(CURRENT_RECORD_S / cur.TICK_S)
        ticks_x = round(CASCADE_RECORD_S / cur.TICK_S)
        run_i = cur.simulate(drive, ticks_i, gains, goal_current_mA=current_step_mA)
        run_x = cur.simulate(drive, ticks_x, gains, goal_current_mA=limit_mA, cascade=cascade,
                             goal_counts=step_counts)  # Velocity Limit 0 (cascade_step)
        i_step = Step(current_step_mA, "mA",
                      as_response(run_i.t, run_i.current_mA, run_i.pwm, current_step_mA))
        x_step = Step(step_counts, "counts",
                      as_response(run_x.t, run_x.counts, run_x.pwm, step_counts))
        if ex is not None:
            with ex.restored():
                i_step.measured = ex.current_step(gains, current_step_mA, CURRENT_RECORD_S)
                x_step.measured = ex.cascade_step(gains, cascade, step_counts, limit_mA,
                                                  CASCADE_RECORD_S)
    return CurrentOutcome(source.label, device_label or label, pole, gains, cascade, margins,
                          i_step, x_step, reach)
