"""Teach by hand (seed 000): the impedance controller with k = b = i = 0 carries the arm's weight
and the operator moves the end effector; points are saved where the arm rests (or when asked),
then visited under impedance control.

    ctl = teach_controller("seed3dof")                   # gravity + hand-guiding terms
    rec = Recorder(rest_s=1.0)                            # saves a point after 1 s at rest
    loop.run(hold_here, duration_s, on_period=rec.on_period)
    write_points(path, rec.points)                        # CSV t,x,y,z,q1..qn (host.arm.points)
    play(loop, read_taught(path), segment_s=3.0)          # visit them with impedance control

Hand guiding. With only gravity compensated the hand feels the drives' friction (breakaway
included) and their reflected rotor inertia: with the seed arm's RE 65 and 220:1 gearbox at the
shoulder, 16.6 kg m^2 at the joint. The teach controller adds (host/csrc/impedance.h) the
friction feed-forward while a shaft turns, a momentum observer's assist TEACH_ASSIST (the arm
moves as if it had 1/(1 + alpha) of its inertia) and a barrier up the manipulability gradient
below TEACH_SINGULAR_SHARE of the arm's largest manipulability: near the stretched arm (seed 000's
P4 and P5) J^T turns the hand's radial force into little joint torque and the hand would stretch
the arm through the singularity, flipping the elbow. docs/impedance.md has the figures of each.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from host.arm.impedance import Gains, ImpedanceController
from host.arm.impedance_loop import target_of
from host.arm.points import PointsFileError, read_points
from host.arm.trajectory import sequence
from host.errors import HilbridgeError, UsageError
from motor_models.kinematics import SerialChain

TEACH_FRICTION_SHARE = 1.0
TEACH_ASSIST = 4.0
TEACH_SINGULAR_SHARE = 0.7  # of the largest manipulability over the joint ranges
TEACH_SINGULAR_TORQUE_NM = 40.0
TEACH_SINGULAR_DAMPING_NM_S = 30.0
# Saving a point at rest: the end effector slower than this for REST_S, and this far from the
# last point saved.
REST_SPEED_M_S = 0.01
REST_S = 1.0
MIN_SPACING_M = 0.05


def max_manipulability(chain: SerialChain, samples: int = 4096) -> float:
    """The largest sqrt(det(J J^T)) (linear Jacobian) over the joint ranges, sampled."""
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(chain.q_min), chain.q_min, -math.pi)
    hi = np.where(np.isfinite(chain.q_max), chain.q_max, math.pi)
    q = rng.uniform(lo, hi, (samples, chain.n))
    J = chain.jacobian(q)[:, :3, :]
    det = np.linalg.det(J @ np.swapaxes(J, -1, -2))
    return float(np.sqrt(np.max(np.maximum(det, 0.0))))


def teach_options(chain: SerialChain, *, assist: float = TEACH_ASSIST,
                  friction_share: float = TEACH_FRICTION_SHARE,
                  singular_share: float = TEACH_SINGULAR_SHARE,
                  singular_torque_nm: float = TEACH_SINGULAR_TORQUE_NM,
                  singular_damping_nm_s: float = TEACH_SINGULAR_DAMPING_NM_S) -> dict:
    """The ImpedanceController options of hand guiding for `chain` (module docstring); 0 for
    assist, friction_share or singular_torque_nm switches that term off."""
    return {"friction_share": friction_share, "assist": assist,
            "singular_w0": singular_share * max_manipulability(chain) if singular_torque_nm
            else 0.0, "singular_torque_nm": singular_torque_nm,
            "singular_damping_nm_s": singular_damping_nm_s}


def teach_controller(robot, current_limits_ma=None, **options) -> ImpedanceController:
    """The teach-mode controller of a robot description: k = b = i = 0, gravity compensated,
    the hand-guiding terms of teach_options (overridden by options)."""
    from host.robot import load_description

    desc = robot if hasattr(robot, "model") else load_description(robot)
    opts = teach_options(desc.chain(), **options)
    return ImpedanceController.for_robot(desc, Gains.teach(), current_limits_ma, **opts)


@dataclass(frozen=True)
class TaughtPoint:
    t_s: float
    xyz_m: tuple[float, float, float]
    q_rad: tuple[float, ...]
    why: str  # "rest" or "asked"


@dataclass
class Recorder:
    """Saves the end effector as a taught point when it has rested (slower than speed_m_s) for
    rest_s and is min_spacing_m from the last point saved (or from origin_m, where the arm
    started, before the first), or at once when ask() was called (a signal, a key); on_period
    is a WireLoop callback. Time is passed in."""

    rest_s: float = REST_S
    speed_m_s: float = REST_SPEED_M_S
    min_spacing_m: float = MIN_SPACING_M
    on_point: Callable[[TaughtPoint], None] | None = None
    origin_m: tuple[float, float, float] | None = None
    points: list[TaughtPoint] = field(default_factory=list)
    _rest_since: float | None = field(default=None, init=False)
    _asked: bool = field(default=False, init=False)
    _saved_this_rest: bool = field(default=False, init=False)

    def __post_init__(self):
        if not (self.rest_s > 0 and self.speed_m_s > 0 and self.min_spacing_m >= 0):
            raise UsageError("rest time and rest speed must be > 0, the spacing >= 0")

    def ask(self) -> None:
        """Save the next period's position (callable from a signal handler)."""
        self._asked = True

    def on_period(self, t_s: float, q, out) -> None:
        """One period: its time, the joints and the controller's step output (x_m, xdot_m_s)."""
        speed = float(np.linalg.norm(out.xdot_m_s))
        if speed >= self.speed_m_s:
            self._rest_since, self._saved_this_rest = None, False
        elif self._rest_since is None:
            self._rest_since = t_s
        why = None
        if self._asked:
            why, self._asked = "asked", False
        elif (self._rest_since is not None and not self._saved_this_rest
              and t_s - self._rest_since >= self.rest_s):
            self._saved_this_rest = True
            last = self.points[-1].xyz_m if self.points else self.origin_m
            if last is None or np.linalg.norm(np.subtract(out.x_m, last)) >= self.min_spacing_m:
                why = "rest"
        if why is not None:
            point = TaughtPoint(float(t_s), tuple(float(v) for v in out.x_m),
                                tuple(float(v) for v in q), why)
            self.points.append(point)
            if self.on_point is not None:
                self.on_point(point)


def write_points(path: Path, points: list[TaughtPoint]) -> None:
    """The taught points as CSV t,x,y,z[,q1..qn] (s, m, rad): host.arm.points.read_points (and
    `hilbridge path`) read it."""
    n = max((len(p.q_rad) for p in points), default=0)
    try:
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "x", "y", "z", *(f"q{k + 1}" for k in range(n))])
            for p in points:
                w.writerow([f"{p.t_s:.4f}", *(f"{v:.6f}" for v in p.xyz_m),
                            *(f"{v:.6f}" for v in p.q_rad)])
    except OSError as exc:
        raise HilbridgeError(f"cannot write {path}: {exc.strerror}") from None


def read_taught(path: Path) -> np.ndarray:
    """The points (m) of a taught-points file (or any host.arm.points file), in order."""
    _, points = read_points(Path(path))
    if len(points) == 0:
        raise PointsFileError(f"{path}: no points")
    return points


@dataclass(frozen=True)
class Visit:
    """One taught point visited: where the arm was at the end of its dwell there."""

    point_m: tuple[float, float, float]
    reached_m: tuple[float, float, float]
    t_s: float

    @property
    def error_m(self) -> float:
        return float(np.linalg.norm(np.subtract(self.reached_m, self.point_m)))


def visit_schedule(start_m, points_m, segment_s: float, dwell_s: float):
    """Times and points of a tour: from start to each point in segment_s, dwell_s there."""
    if not (math.isfinite(segment_s) and segment_s > 0):
        raise UsageError(f"a segment needs a duration > 0 s, not {segment_s!r}")
    if not (math.isfinite(dwell_s) and dwell_s >= 0):
        raise UsageError(f"the dwell must be >= 0 s, not {dwell_s!r}")
    points_m = np.asarray(points_m, dtype=float).reshape(-1, 3)
    if len(points_m) == 0:
        raise UsageError("no points to visit")
    times, pts, ends = [0.0], [np.asarray(start_m, dtype=float)], []
    for p in points_m:
        times.append(times[-1] + segment_s)
        pts.append(p)
        if dwell_s > 0:
            times.append(times[-1] + dwell_s)
            pts.append(p)
        ends.append(times[-1])
    return np.array(times), np.array(pts), np.array(ends)


def play(loop, points_m, *, segment_s: float = 3.0, dwell_s: float = 1.0,
         profile: str = "sinusoidal") -> tuple[list[Visit], object]:
    """Visit the points (m) with the loop's impedance controller (a host.arm.impedance_loop
    WireLoop already started): a tour from where the arm is along `profile`, segment_s a point,
    dwell_s at each. Returns each visit (the position at the end of its dwell) and the run.
    Unreachable points are refused before anything moves (host.arm.ik.Unreachable)."""
    from host.arm.ik import solve_position

    chain = loop.controller.chain
    for p in np.asarray(points_m, dtype=float).reshape(-1, 3):
        solve_position(chain, p)  # Unreachable / JointLimitError, with the distance
    q, _, _ = loop.joints()
    times, pts, ends = visit_schedule(chain.position(q), points_m, segment_s, dwell_s)
    traj = sequence(profile, times, pts, loop.rate_hz)
    run = loop.run(target_of(traj), float(times[-1]))
    visits = []
    for p, t_end in zip(np.asarray(points_m, dtype=float).reshape(-1, 3), ends, strict=True):
        k = int(np.clip(np.searchsorted(run.t_s, t_end) - 1, 0, len(run.t_s) - 1))
        visits.append(Visit(tuple(float(v) for v in p), tuple(float(v) for v in run.x_m[k]),
                            float(run.t_s[k])))
    return visits, run
