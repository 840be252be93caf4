"""The impedance controller over the wire, at a set rate: each period one SYNC_READ of the joints
(position, velocity) and one SYNC_WRITE of Goal Current, the controller's step in between.

    loop = WireLoop(dev, controller, rate_hz=500)        # dev: a connected host.device.Device
    loop.start()                                          # Current mode, watchdog, torque on
    res = loop.run(target, duration_s=5.0)                # target(t) -> (x_d, xd_d), m and m/s
    loop.hold()                                           # back to Position mode where it is
    res.period_p99_s, res.late

The pacing lives here, never in the controller: period k starts at t0 + k T on the loop's clock
(the wall clock for a real port, the device's virtual clock for a lockstep one:
host.tuning.lockstep.clock_of), a period that overran starts the next at once and is counted
late. The controller gets the time of its read. The bus watchdog (set by start) stops the axes
at 0 mA if the host goes silent: the loop stopping, for whatever reason, takes the torque off
within the watchdog's time unless hold() or stop() runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from host.arm.current_mode import enter_current_mode, hold_position, send_currents
from host.arm.impedance import Diverged, Guard, ImpedanceController
from host.device import Device
from host.errors import HilbridgeError, UsageError
from host.tuning.lockstep import clock_of

DEFAULT_RATE_HZ = 500.0
RATE_MAX_HZ = 2000.0
DEFAULT_WATCHDOG_S = 0.1

Target = Callable[[float], tuple]  # t (s since the run's start) -> (x_d, xd_d)


class LoopStalled(HilbridgeError):
    """The host was silent longer than the bus watchdog: the axes stopped."""


def target_of(traj) -> Target:
    """target(t) -> (x_d, xd_d) of a sampled host.arm.trajectory.Trajectory: the sample at or
    before t; after its end the last position, at rest."""
    def target(t: float):
        k = int(np.clip(np.searchsorted(traj.t, t, side="right") - 1, 0, len(traj.t) - 1))
        return traj.values[k], (traj.rates[k] if t <= traj.t[-1] else np.zeros(3))

    return target


@dataclass
class LoopRun:
    """One run: each period's start time (s since the run's start; the time of its read),
    joints, currents sent (mA), end effector and desired position, the Present Current (mA)
    and Present PWM (885 = 100 %) of its read (NaN where the face has none: CANopen); the period
    statistics."""

    t_s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    current_ma: np.ndarray
    x_m: np.ndarray
    x_desired_m: np.ndarray
    force_n: np.ndarray
    rate_hz: float
    present_current_ma: np.ndarray
    present_pwm: np.ndarray
    stopped: str = "done"  # "done", "stop" (the caller's stop()), "diverged", "stalled"
    diverged: str | None = None  # why the loop went unstable
    stalled: str | None = None  # how long the host was silent, past the watchdog

    def raise_for_stop(self) -> LoopRun:
        """self, or the error of a loop that went unstable (Diverged) or stalled (LoopStalled)."""
        if self.diverged:
            raise Diverged(self.diverged, float(self.t_s[-1]) if len(self.t_s) else 0.0)
        if self.stalled:
            raise LoopStalled(self.stalled)
        return self

    @property
    def periods_s(self) -> np.ndarray:
        return np.diff(self.t_s)

    @property
    def period_median_s(self) -> float:
        return float(np.median(self.periods_s)) if len(self.t_s) > 1 else math.nan

    @property
    def period_p99_s(self) -> float:
        return float(np.percentile(self.periods_s, 99)) if len(self.t_s) > 1 else math.nan

    @property
    def jitter_p99_s(self) -> float:
        """The 99th percentile of |period - T|."""
        if len(self.t_s) < 2:
            return math.nan
        return float(np.percentile(np.abs(self.periods_s - 1.0 / self.rate_hz), 99))

    @property
    def late(self) -> int:
        """Periods that took more than 1.5 T."""
        return int(np.sum(self.periods_s > 1.5 / self.rate_hz))

    @property
    def achieved_rate_hz(self) -> float:
        span = self.t_s[-1] - self.t_s[0] if len(self.t_s) > 1 else 0.0
        return (len(self.t_s) - 1) / span if span > 0 else math.nan

    @property
    def error_m(self) -> np.ndarray:
        return np.linalg.norm(self.x_desired_m - self.x_m, axis=-1)


def _nan(value: int | None) -> float:
    return math.nan if value is None else float(value)


@dataclass
class WireLoop:
    """The controller driving a device's axes over its wire. `dev` must carry the robot
    description whose arm the controller was made for (its joints' units: counts <-> rad)."""

    dev: Device
    controller: ImpedanceController
    rate_hz: float = DEFAULT_RATE_HZ
    watchdog_s: float | None = DEFAULT_WATCHDOG_S
    clock: object = None
    _stop: bool = field(default=False, init=False)
    last_states: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        if not (math.isfinite(self.rate_hz) and 0 < self.rate_hz <= RATE_MAX_HZ):
            raise UsageError(f"loop rate must be in (0, {RATE_MAX_HZ:g}] Hz, not "
                             f"{self.rate_hz:g}")
        robot = self.dev.robot
        if robot is None or len(robot.joints) != self.controller.chain.n:
            raise HilbridgeError("the device needs the robot description of the controller's "
                                 "arm (its joints' units)")
        self.ids = [j.id for j in robot.joints]
        missing = [i for i in self.ids if i not in self.dev.axes]
        if missing:
            raise HilbridgeError(f"no axis answers for joint ID(s) {missing}")
        if self.clock is None:
            self.clock = clock_of(self.dev.client.transport)

    def joints(self) -> tuple[np.ndarray, np.ndarray, float]:
        """q (rad), qd (rad/s) from one SYNC_READ, and the clock's time of it (the whole read
        kept as last_states)."""
        states = self.last_states = self.dev.read_state(self.ids)
        t = self.clock.now()
        q = np.array([states[i].position_rad for i in self.ids])
        qd = np.array([states[i].velocity_rad_s for i in self.ids])
        return q, qd, t

    def start(self, drives) -> None:
        """Current mode on every axis (drives: each joint's motor_models Drive, for the current
        loop's gains), the controller's Current Limits, the gravity currents where the arm is as
        the first Goal Current, the watchdog, torque on."""
        q, qd, _ = self.joints()
        x = self.controller.chain.position(q)
        first = self.controller.step(0.0, q, np.zeros_like(qd), x, np.zeros(3))
        self.controller.reset()
        limits = [d.current_limit_ma for d in self.controller.drives]
        enter_current_mode(self.dev, self.ids, drives, limits, first.current_ma, self.watchdog_s)

    def stop(self) -> None:
        """Ask a running run() to return after its present period (e.g. from a signal)."""
        self._stop = True

    def run(self, target: Target, duration_s: float = math.inf,
            on_period: Callable[[float, np.ndarray, object], None] | None = None) -> LoopRun:
        """Periods at rate_hz for duration_s (or until stop()): read, step towards target(t),
        write. on_period(t, q, step_output) sees every period. A loop gone unstable (Guard) or
        silent past the watchdog stops (LoopRun.stopped, .diverged, .stalled) with the last
        currents left in place: the caller holds or lets the watchdog act."""
        if not duration_s >= 0:  # inf: until stop()
            raise UsageError(f"duration must be >= 0 s, not {duration_s!r}")
        self._stop = False
        ctl = self.controller
        guard = Guard(ctl)
        period = 1.0 / self.rate_hz
        rows: dict[str, list] = {k: [] for k in ("t", "q", "qd", "i", "x", "xd", "f", "pc",
                                                  "pwm")}
        stopped, reason, stall = "done", None, None
        t0 = self.clock.now()
        last_write = t0
        k = 0
        while True:
            q, qd, t_abs = self.joints()
            t = t_abs - t0
            if t > duration_s + 0.5 * period or self._stop:
                stopped = "stop" if self._stop else "done"
                break
            x_d, xd_d = target(t)
            try:
                guard.check_state(t, q, qd)
                out = ctl.step(t, q, qd, x_d, xd_d)
                guard.check_currents(t, out.current_a)
            except HilbridgeError as exc:
                if guard.reason is None:
                    raise
                stopped, reason = "diverged", str(exc)
                break
            gap = self.clock.now() - last_write
            if self.watchdog_s is not None and gap > self.watchdog_s:
                stopped = "stalled"
                stall = (f"the host was silent for {gap * 1e3:.0f} ms at t = {t:.3f} s, longer "
                         f"than the bus watchdog's {self.watchdog_s * 1e3:.0f} ms: the axes "
                         "stopped (0 mA)")
                break
            send_currents(self.dev, dict(zip(self.ids, out.current_ma, strict=True)))
            last_write = self.clock.now()
            present = [self.last_states[i] for i in self.ids]
            for key, v in (("t", t), ("q", q), ("qd", qd), ("i", out.current_ma),
                           ("x", out.x_m), ("xd", np.asarray(x_d, dtype=float)),
                           ("f", out.force_n), ("pc", [_nan(s.current) for s in present]),
                           ("pwm", [_nan(s.pwm) for s in present])):
                rows[key].append(v)
            if on_period is not None:
                on_period(t, q, out)
            k += 1
            self.clock.sleep(t0 + k * period - self.clock.now())
        n = ctl.chain.n

        def arr(key, width):
            return np.array(rows[key], dtype=float).reshape(-1, width)

        return LoopRun(np.array(rows["t"], dtype=float), arr("q", n), arr("qd", n),
                       arr("i", n), arr("x", 3), arr("xd", 3), arr("f", 3), self.rate_hz,
                       arr("pc", n), arr("pwm", n),
                       stopped=stopped, diverged=reason, stalled=stall)

    def hold(self) -> dict[int, int]:
        """The axes back in Position mode where they are (the watchdog cleared)."""
        return hold_position(self.dev, self.ids)

    def release(self) -> None:
        """Torque off on every axis (an arm falls), the watchdog cleared."""
        self.dev.set_watchdog(0.0, self.ids)
        self.dev.disable(self.ids)
