"""The impedance controller against the model alone: the C arm plant and its drives (motor,
gearbox, Coulomb friction; sim_device/csrc/arm.h), no firmware, no wire. Fast and batchable: the
Bees and energy studies call objective() thousands of times.

    run = ModelLoop("seed3dof").run(controller, path_samples("sinusoidal", SEED001_PATH))
    run.objective_m2_s                                  # seed 001 eq. 20
    objective(25, 3, 1, "sinusoidal")                   # the same, on the 12-point path

Where the arithmetic runs: a period is one call of the controller's C step (host/csrc/impedance.c)
made by the plant's own loop (sim_arm_plant_run_controlled) through a function pointer, so a run
is one ctypes call; a Python loop at 500 Hz (a ctypes call into each side per period) ran the
12-point path at a fraction of that speed (benchmarks/bench_impedance.py measures both).

The drive is the plant's ideal current drive (the current reaches the set-point within one
physics step, within the supply; the firmware's current loop takes about two ticks): the model of
a current-mode axis, the firmware's own loop left out (the emulated firmware is the wire loop's,
host/arm/impedance_loop.py).
"""

from __future__ import annotations

import ctypes
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from host.arm.ik import Articulated3R
from host.arm.impedance import (
    CONTROLLER_FN,
    Diverged,
    Gains,
    Guard,
    ImpedanceController,
    ImpedanceError,
)
from host.arm.trajectory import profile_shape
from host.robot import load_description
from host.studies.paths import SEED001_PATH, TimedPath

DEFAULT_RATE_HZ = 500.0
# The plant's physics step in the model-only loop: 4 steps a 2 ms period. The current is
# integrated exactly and the arm terms are evaluated every 2 ms whatever the step (arm.h); the
# 12-point path's objectives at 250 us are within 0.3 % of those at 50 us (benchmarks/bench_
# impedance.py), at a fourth of the cost.
MODEL_STEP_S = 500e-6 / 2
@dataclass(frozen=True)
class DesiredPath:
    """The desired end-effector path sampled at the controller's rate: t (K,), x_d, xd_d (K, 3)."""

    t_s: np.ndarray
    x_m: np.ndarray
    xd_m_s: np.ndarray

    @property
    def period_s(self) -> float:
        return float(self.t_s[1] - self.t_s[0]) if len(self.t_s) > 1 else 0.0


def path_samples(trajectory: str | Callable, path: TimedPath = SEED001_PATH,
                 rate_hz: float = DEFAULT_RATE_HZ) -> DesiredPath:
    """The path's desired samples at rate_hz from its first time to its last (included):
    each segment along `trajectory` (a host.arm.trajectory profile name, e.g. "step",
    "sinusoidal", "sigmoid" of seed 001 eq. 16-18, or a shape tm -> (s, ds/dtm) on eq. 19's
    scaled time)."""
    shape = profile_shape(trajectory) if isinstance(trajectory, str) else trajectory
    times, points = path.times_s, path.points_m
    period = 1.0 / rate_hz
    k = np.arange(int(math.floor((times[-1] - times[0]) / period + 1e-9)) + 1)
    t = times[0] + k * period
    seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    t0, t1 = times[seg], times[seg + 1]
    tm = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    s, ds = shape(tm)
    s, ds = np.asarray(s, dtype=float), np.asarray(ds, dtype=float)
    delta = points[seg + 1] - points[seg]
    x = points[seg] + delta * s[:, None]
    xd = delta * (ds / (t1 - t0))[:, None]
    return DesiredPath(t, x, xd)


@dataclass(frozen=True)
class ModelRun:
    """One model-only run: each period's time, joints, motor currents and voltages (at its
    start), the end effector and its desired position; the objective Int |e|^2 dt (seed 001
    eq. 20), each motor's electrical energy, the share of periods with a current clamped, and,
    if the loop went unstable, why and when (diverged None otherwise)."""

    t_s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    current_a: np.ndarray
    voltage_v: np.ndarray
    x_m: np.ndarray
    x_desired_m: np.ndarray
    objective_m2_s: float
    energy_j: np.ndarray
    saturated_share: float
    diverged: str | None = None
    diverged_at_s: float | None = None

    @property
    def error_m(self) -> np.ndarray:
        """|x_d - x| at each period (K,)."""
        return np.linalg.norm(self.x_desired_m - self.x_m, axis=-1)


@dataclass
class ModelLoop:
    """The plant of a robot description (its arm and each joint's drive, as the emulator builds
    it) for model-only runs at rate_hz, physics step step_s."""

    robot: str = "seed3dof"
    rate_hz: float = DEFAULT_RATE_HZ
    step_s: float = MODEL_STEP_S
    _desc: object = field(default=None, init=False, repr=False)

    def __post_init__(self):
        from sim_device.arm import ArmPlant  # the studies run the model (host/studies/__init__)

        self._plant_cls = ArmPlant
        self._desc = load_description(self.robot)
        self.chain = self._desc.chain()
        self.model = self._desc.model()
        self.drives = [j.drive for j in self.model.joints]
        self.period_steps = round(1.0 / (self.rate_hz * self.step_s))
        if self.period_steps < 1 or not math.isclose(self.period_steps * self.step_s,
                                                     1.0 / self.rate_hz, rel_tol=1e-9):
            raise ImpedanceError(f"the physics step {self.step_s * 1e6:g} us must divide the "
                                 f"control period {1e3 / self.rate_hz:g} ms")
        supplies = {d.motor.V_supply_V for d in self.drives}
        self.v_supply_v = supplies.pop()

    def controller(self, gains: Gains, **options) -> ImpedanceController:
        """A controller for this plant's robot (ImpedanceController.for_robot)."""
        return ImpedanceController.for_robot(self._desc, gains, **options)

    def start_q(self, xyz) -> np.ndarray:
        """The joints with the end effector at xyz: the seed arm's front, elbow-up solution
        (the closed form), else the numerical IK's first."""
        from host.arm.ik import solve_position

        try:
            closed = Articulated3R.from_chain(self.chain)
        except ValueError:
            return np.asarray(solve_position(self.chain, xyz), dtype=float)
        return np.array(closed.solve(xyz)[0].q)

    def check_path(self, path: TimedPath) -> None:
        """Unreachable (host.arm.ik, with the distance) for the first point of path the arm
        cannot reach, JointLimitError for one outside the joint ranges."""
        from host.arm.ik import solve_position

        for p in path.points_m:
            solve_position(self.chain, p)

    def plant(self, q0):
        return self._plant_cls(self.chain, self.drives, step_s=self.step_s, q0=q0)

    def run(self, controller: ImpedanceController, desired: DesiredPath, q0=None, *,
            tau_ff=None, log: bool = True, hand=None, plant=None,
            python_step: bool = False) -> ModelRun:
        """The controller (reset first) drives the plant along `desired` from q0 (default: at
        rest at the path's first point, start_q) to the path's last sample, with the joint
        torques tau_ff (K, n) added at each sample (host.arm.impedance.feedforward) if given;
        with `hand` (a sim_device.hand.VirtualHand) the hand is attached at the start. The run
        stops early when the loop goes unstable (ModelRun.diverged). python_step: the plant's
        loop calls back into Python each period, which calls controller.step() and the guards
        (the same arithmetic; what a loop at the controller's rate in Python costs)."""
        if len(desired.t_s) < 2:
            raise ImpedanceError("a path needs at least two samples (a duration of at least one "
                                 "control period)")
        if not math.isclose(desired.period_s, 1.0 / self.rate_hz, rel_tol=1e-9) \
                and len(desired.t_s) > 1:
            raise ImpedanceError(f"the path is sampled every {desired.period_s * 1e3:g} ms, the "
                                 f"loop runs every {1e3 / self.rate_hz:g} ms")
        q0 = self.start_q(desired.x_m[0]) if q0 is None else np.asarray(q0, dtype=float)
        plant = self.plant(q0) if plant is None else plant
        if hand is not None:
            plant.attach_hand(hand)
        controller.reset()
        x = np.ascontiguousarray(desired.x_m)
        xd = np.ascontiguousarray(desired.xd_m_s)
        guard = Guard(controller)
        ctx = guard.ctx
        ctx.x_d = x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        ctx.xd_d = xd.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        ctx.samples, ctx.t0_s, ctx.period_s = len(desired.t_s), float(desired.t_s[0]), \
            1.0 / self.rate_hz
        if tau_ff is not None:
            ff = np.ascontiguousarray(tau_ff, dtype=float)
            if ff.shape != (len(desired.t_s), self.chain.n):
                raise ImpedanceError(f"tau_ff needs one row of {self.chain.n} torques per "
                                     f"sample ({len(desired.t_s)}), got {ff.shape}")
            ctx.tau_ff = ff.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        periods = len(desired.t_s)
        fn, arg = CONTROLLER_FN, ctypes.addressof(ctx)
        if python_step:  # the callback object lives until the (synchronous) run returns
            callback = _python_controller(guard, x, xd, ff if tau_ff is not None else None)
            fn, arg = ctypes.cast(callback, ctypes.c_void_p).value, None
        res = plant.run_controlled(fn, arg, self.v_supply_v, self.period_steps, periods,
                                   log=log)
        reason = guard.reason
        q = res.q if log else np.empty((0, self.chain.n))
        return ModelRun(
            t_s=desired.t_s[:len(q)], q=q, qd=res.qd if log else q,
            current_a=res.current_A if log else q, voltage_v=res.voltage_V if log else q,
            x_m=self.chain.position(q) if log else np.empty((0, 3)),
            x_desired_m=desired.x_m[:len(q)],
            objective_m2_s=controller.objective_m2_s, energy_j=res.energy_J,
            saturated_share=controller.saturated_share,
            diverged=reason,
            diverged_at_s=None if reason is None else float(desired.t_s[min(ctx.k,
                                                                            periods - 1)]))


_CONTROLLER_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double,
                                  ctypes.POINTER(ctypes.c_double),
                                  ctypes.POINTER(ctypes.c_double),
                                  ctypes.POINTER(ctypes.c_double))


def _python_controller(guard: Guard, x, xd, tau_ff):
    """An arm_controller_fn that runs the period in Python: the guards and controller.step(),
    as hb_imp_controller does in C."""
    controller, n = guard.controller, guard.controller.chain.n
    state = {"k": 0}

    def period(_ctx, t_s, q_ptr, qd_ptr, out_ptr):
        k = min(state["k"], len(x) - 1)
        q = np.ctypeslib.as_array(q_ptr, (n,)).copy()
        qd = np.ctypeslib.as_array(qd_ptr, (n,)).copy()
        try:
            guard.check_state(t_s, q, qd)
            out = controller.step(t_s, q, qd, x[k], xd[k],
                                  None if tau_ff is None else tau_ff[k])
            guard.check_currents(t_s, out.current_a)
        except Diverged:
            return guard.ctx.reason
        state["k"] += 1
        guard.ctx.k = state["k"]
        for j in range(n):
            out_ptr[j] = out.current_a[j]
        return 0

    return _CONTROLLER_FN(period)


@lru_cache(maxsize=8)
def _loop(robot: str, rate_hz: float) -> ModelLoop:
    return ModelLoop(robot, rate_hz)


@lru_cache(maxsize=32)
def _desired(trajectory, path: TimedPath, rate_hz: float, robot: str) -> DesiredPath:
    _loop(robot, rate_hz).check_path(path)
    return path_samples(trajectory, path, rate_hz)


def objective(k: float, b: float, i: float, trajectory_fn: str | Callable = "sinusoidal",
              path: TimedPath = SEED001_PATH, *, robot: str = "seed3dof",
              rate_hz: float = DEFAULT_RATE_HZ, diverged: float = math.inf, **options) -> float:
    """Seed 001 eq. 20, Int |x_d - x|^2 dt (m^2 s), of one model-only run of `path` (default
    the 12-point path, host/studies/paths.py) along `trajectory_fn` with gains k (N/m), b
    (N s/m), i (N/(m s)); `diverged` (default inf) for a run that went unstable. options go to
    the controller (ImpedanceController: friction_share, ...). The plant, the samples of the
    path and the start are made once per (robot, rate, trajectory, path), the controller once
    per (robot, rate, options) and thread, its gains set for each call (its Current Limits
    from the arm's gravity loads: a third of a call's time made anew); a point the arm cannot
    reach is refused (host.arm.ik.Unreachable, with its distance)."""
    loop = _loop(robot, float(rate_hz))
    controller = _controller(loop, tuple(sorted(options.items())))
    controller.set_gains(Gains(k, b, i))
    run = loop.run(controller, _desired(trajectory_fn, path, float(rate_hz), robot), log=False)
    return diverged if run.diverged else run.objective_m2_s


_controllers = threading.local()  # a controller is C state: one per thread


def _controller(loop: ModelLoop, options: tuple) -> ImpedanceController:
    cache = _controllers.__dict__.setdefault("by_key", {})
    key = (loop.robot, loop.rate_hz, options)
    if key not in cache:
        cache[key] = loop.controller(Gains(0.0, 0.0, 0.0), **dict(options))
    return cache[key]


def check_run(run: ModelRun, gains: Gains) -> ModelRun:
    """run, or Diverged naming the gains and what went wrong."""
    if run.diverged:
        raise Diverged(f"the loop went unstable at t = {run.diverged_at_s:.3f} s with k = "
                       f"{gains.k_n_m:g}, b = {gains.b_n_s_m:g}, i = {gains.i_n_m_s:g}: "
                       f"{run.diverged}", run.diverged_at_s)
    return run


__all__ = ["DesiredPath", "Diverged", "ModelLoop", "ModelRun", "check_run", "objective",
           "path_samples"]
