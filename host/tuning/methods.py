"""All design methods on one plant, as `hilbridge tune` runs them: gains, sampled-loop figures, the
predicted step and its metrics, per method.

Experiments are an interface: `ModelExperiments` runs the open-loop PWM step and the relay test on
the
sampled plant (the ZOH model at the firmware tick, encoder counts floored); a device transport
supplies
the same two methods (`open_loop_step`, `relay`) from measurements, and nothing else changes.

What each method trades (the report's paragraph per method):
  zn-open    reaction curve (FOPDT/IPDT fit of a PWM step), ZN table: one cheap experiment,
  aggressive
             (quarter-decay) tuning, poor margins on a lag-dominated plant.
  zn-closed  ZN ultimate-gain rule on the sampled model's gain margin: needs the model, aggressive.
  relay      Astrom-Hagglund relay -> Ku, Tu -> Tyreus-Luyben (rule configurable): a short
  closed-loop
             experiment, no model, gentler than ZN; Ku has the describing function's error.
  pole       dominant pole pair from (overshoot, settling), seed 004 IV.ii: response shape by
  design,
             needs a model, may ask for large gains.
  margin     phase margin at the largest robust crossover on the sampled loop: robustness by design,
             response shape follows.
  coefficient-match  seed 004 table 1 (coefficient_match): the PID's zeros at the poles of a
             second-order prototype (w, zeta), Kp given; the plant enters only through the
             seed's choice of w. Run when named, not by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import control
import numpy as np

from host.tuning import (
    ALL_METHODS,
    METHODS,
    coefficient_match,
    fopdt,
    margin,
    metrics,
    pole_placement,
    predict,
    relay,
    zn,
)
from host.tuning.discrete import FirmwareLoop, LoopCheck, check, sampled_plant
from host.tuning.gains import PID
from host.tuning.plant import validate


class ModelExperiments:
    """The tuner's experiments run on the sampled model (what a device would return)."""

    def __init__(self, g: control.LTI, fw: FirmwareLoop):
        self.gz = sampled_plant(g, fw)
        self.fw = fw

    def open_loop_step(self, pwm: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
        """(t, counts) after a PWM step at t = 0, floored to encoder counts."""
        t = np.arange(int(math.ceil(t_end / self.fw.dt_s)) + 1) * self.fw.dt_s
        y = np.squeeze(control.forced_response(self.gz, t, np.full(t.size, float(pwm))).outputs)
        return t, np.floor(y)

    def relay(self, d: float, eps: float = 0.0) -> relay.RelayResult:
        return relay.simulate(self.gz, d, eps)


@dataclass(frozen=True)
class MethodResult:
    """One method's design, its sampled-loop check and predicted step and, when run on a device,
    the measured step, its figures and the predicted-vs-measured mismatch (% of the step)."""

    method: str
    pid: PID | None
    loop: LoopCheck | None
    response: predict.Response | None
    step: metrics.StepMetrics | None
    error: str = ""  # why the method gave no design (one line)
    measured: predict.Response | None = None
    measured_step: metrics.StepMetrics | None = None
    mismatch_pct: float | None = None
    measure_error: str = ""  # why the design could not be run on the device (one line)

    @property
    def saturated(self) -> bool:
        """The predicted or the measured step reached the PWM limit."""
        return any(m is not None and m.saturated_frac > 0 for m in (self.step, self.measured_step))

    def as_dict(self) -> dict:
        if self.pid is None:
            return {"method": self.method, "error": self.error}
        try:
            table = self.pid.to_table()
        except ValueError as exc:
            table = {"error": str(exc)}
        out = {
            "method": self.method,
            "rule": self.pid.method,
            **self.pid.as_dict(),
            "table": table,
            **self.loop.as_dict(),
            **{f"predicted_{k}": v for k, v in self.step.as_dict().items()},
        }
        if self.measured_step is not None:
            out.update({f"measured_{k}": v for k, v in self.measured_step.as_dict().items()})
            out["mismatch_pct"] = self.mismatch_pct
            out["saturated"] = self.saturated
        if self.measure_error:
            out["measure_error"] = self.measure_error
        return out


@dataclass(frozen=True)
class TuneSpec:
    """What the user asks for (the CLI's --type, --pm, --wc, --overshoot, --settling) and the
    experiments' sizes (PWM units)."""

    kind: str = "PID"
    pm_deg: float = 60.0
    wc: float | None = None
    overshoot_pct: float = 5.0
    settling_s: float | None = None
    relay_rule: str = "tyreus-luyben"
    relay_pwm: float = 100.0
    step_pwm: float = 100.0
    # coefficient-match: Kp (plant units; None: 1) and the prototype's w (rad/s; None: the
    # seed's choice, which needs the motor: session.tune fills both from the plant's drive)
    match_kp: float | None = None
    match_wn_rad_s: float | None = None
    match_zeta: float = 1.0


def _margin_design(g, pm_deg, wc, kind, fw, memo: dict) -> PID:
    """margin.design, once per (pm, wc, kind) in a run: the pole method's default speed is the
    margin method's PID crossover."""
    key = (pm_deg, wc, kind)
    if key not in memo:
        memo[key] = margin.design(g, pm_deg, wc, kind, fw)
    return memo[key]


def _design(method: str, g, fw: FirmwareLoop, experiments, spec: TuneSpec, memo: dict) -> PID:
    kind, pm_deg, wc = spec.kind, spec.pm_deg, spec.wc
    overshoot_pct, settling_s = spec.overshoot_pct, spec.settling_s
    relay_rule, relay_pwm, step_pwm = spec.relay_rule, spec.relay_pwm, spec.step_pwm
    if method == "zn-open":
        t, y = experiments.open_loop_step(step_pwm, t_end=_settle_time(g))
        return zn.open_loop(
            fopdt.ipdt_fit(t, y, step_pwm) if _integrating(g) else fopdt.fopdt_fit(t, y, step_pwm),
            kind,
        )
    if method == "zn-closed":
        return zn.closed_loop(*zn.ultimate_from_model(sampled_plant(g, fw)), kind)
    if method == "relay":
        r = experiments.relay(relay_pwm)
        return zn.closed_loop(r.Ku, r.Tu, kind, relay_rule)
    if method == "margin":
        return _margin_design(g, pm_deg, wc, kind if kind != "P" else "PI", fw, memo)
    if method == "pole":
        if settling_s is None:
            # default speed: wn = a quarter of the robust crossover the margin design finds on the
            # sampled loop (the continuous design then survives the 1 kHz sampling)
            speed = check(g, _margin_design(g, pm_deg, None, "PID", fw, memo), fw).wc_rad_s / 4.0
            settling_s = 4.0 / (speed * pole_placement.damping_from_overshoot(overshoot_pct))
        rho = pole_placement.dominant_pole(overshoot_pct=overshoot_pct, settling_s=settling_s)
        if fw is not None and abs(rho) >= math.pi / fw.dt_s:
            raise ValueError(
                f"a {settling_s:.4g} s settling time puts the poles at {abs(rho):.4g} rad/s, "
                f"beyond the Nyquist frequency {math.pi / fw.dt_s:.4g}"
            )
        return pole_placement.pid_place(g, rho)
    if method == "coefficient-match":
        if spec.match_wn_rad_s is None:
            raise ValueError("give the prototype's w (match_wn_rad_s, --match-wn): the seed's "
                             "w = sqrt(K) needs a motor, not a transfer function")
        kp = 1.0 if spec.match_kp is None else spec.match_kp
        return coefficient_match.design(kp, spec.match_wn_rad_s, spec.match_zeta)
    raise ValueError(f"unknown method {method!r}; methods are {', '.join(ALL_METHODS)}")


def _integrating(g) -> bool:
    from host.tuning.plant import integrator_count

    return integrator_count(g) > 0


def _settle_time(g) -> float:
    """Long enough for the slowest non-integrating pole to settle (open-loop experiment length)."""
    slow = [abs(p.real) for p in g.poles() if abs(p) > 1e-9]
    return min(10.0 / min(slow), 10.0) if slow else 1.0


def device_gains(pid: PID) -> PID:
    """The gains the device will run: pid as the control table holds them (pid itself when a gain
    does not fit; the device step then reports that)."""
    try:
        return pid.quantised()
    except ValueError:
        return pid


def compare(predicted: predict.Response, measured: predict.Response, step_counts: float) -> float:
    """Mismatch (% of the step) of the predicted response at the ticks the device was sampled."""
    dt = predicted.t[1] - predicted.t[0]
    idx = np.round(measured.t / dt).astype(int)
    ok = idx < predicted.y.size
    return metrics.mismatch_pct(predicted.y[idx[ok]], measured.y[ok], step_counts)


def run(
    g: control.LTI,
    methods=METHODS,
    spec: TuneSpec | None = None,
    step_counts: float = 200.0,
    t_end: float | None = None,
    fw: FirmwareLoop | None = None,
    experiments=None,
    measure: bool | None = None,
) -> list[MethodResult]:
    """Each method's gains, sampled-loop check and predicted step (step_counts, t_end seconds).

    The prediction runs the gains the control table can hold (device_gains), the ones a device
    runs. measure (default: when the experiments have a step(), i.e. a device): run each design's
    step on the device too (experiments.DeviceExperiments.step) and compare."""
    fw = FirmwareLoop() if fw is None else fw
    spec = TuneSpec() if spec is None else spec
    g = validate(g)
    experiments = ModelExperiments(g, fw) if experiments is None else experiments
    if measure is None:
        measure = callable(getattr(experiments, "step", None))
    results = []
    memo = {}
    for method in methods:
        try:
            pid = _design(method, g, fw, experiments, spec, memo)
        except ValueError as exc:
            results.append(MethodResult(method, None, None, None, None, str(exc)))
            continue
        loop = check(g, pid, fw)
        horizon = (
            t_end if t_end is not None else min(max(100.0 / max(loop.wc_rad_s, 1e-3), 0.05), 10.0)
        )
        run_pid = device_gains(pid)
        resp = predict.step(g, run_pid, step_counts, horizon, fw)
        step = metrics.step_metrics(resp.t, resp.y, step_counts, resp.u, u_limit=fw.pwm_limit)
        result = MethodResult(method, pid, loop, resp, step)
        if measure:
            result = _measure(result, experiments, step_counts, horizon, fw)
        results.append(result)
    return results


def _measure(result: MethodResult, experiments, step_counts, horizon, fw) -> MethodResult:
    try:
        meas = experiments.step(result.pid, step_counts, horizon)
    except ValueError as exc:
        return replace(result, measure_error=str(exc))
    m = metrics.step_metrics(meas.t, meas.y, step_counts, meas.u, u_limit=fw.pwm_limit)
    return replace(
        result,
        measured=meas,
        measured_step=m,
        mismatch_pct=compare(result.response, meas, step_counts),
    )
