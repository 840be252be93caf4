"""Motion streaming: joint samples sent to a device as goals at their times, the joints read back.

    res = stream(dev, robot, traj.t, traj.values, tol_counts=20, timeout_s=10)
    res.tracking_errors_m(chain)                  # FK(present) vs FK(commanded), per goal

stream sends one goal set per sample (Device.sync_goals_rad: one SYNC_WRITE on the serial face)
at host time t[k] after the first and reads the joints after each; the callers here make the
samples: a timed Cartesian point sequence (run_path, cartesian_samples, the IK of every sample
nearest the previous one) or a tour of points, each reached along a straight line
(through_points). Only the wire is used: `dev` is any connected host.device.Device whose robot
description gives the joints' units.

Every planned move keeps within the joints' Velocity Limit (44), read from the device: the
firmware bounds its trajectories by it (a faster stream would only lag), and its default keeps a
move within the edge rate an Arduino Mega counts (docs/faults.md). A plan that needs more --
a step between two samples faster than VELOCITY_LIMIT_SHARE of a joint's limit -- is stretched in
time by the factor that brings it there (limit_stretch), and the caller says so.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from host.arm.ik import Articulated3R, JointLimitError, ik_track, solve_position
from host.arm.trajectory import Trajectory, cartesian_line, sequence
from host.device import Device, axis_failures
from host.errors import HilbridgeError
from host.robot import Robot
from host.tuning.lockstep import clock_of
from motor_models.kinematics import SerialChain


@dataclass
class StreamResult:
    """Samples of a stream: host time t (s from the first goal), commanded and present joints."""

    t: np.ndarray
    q_cmd: np.ndarray
    q_meas: np.ndarray
    q_final: np.ndarray

    def tracking_errors_m(self, chain: SerialChain) -> np.ndarray:
        return np.linalg.norm(chain.position(self.q_meas) - chain.position(self.q_cmd), axis=-1)


# Of each joint's Velocity Limit a planned move uses at most: the firmware's position loop lags
# its trajectory a little, and a stream's samples are not exactly one period apart.
VELOCITY_LIMIT_SHARE = 0.9


def velocity_limits(dev: Device, robot: Robot) -> dict[int, int]:
    """Each joint's Velocity Limit (44), counts/s, read from the device (0: no bound)."""
    return {j.id: dev.axis(j.id).read("velocity_limit") for j in robot.joints}


def limit_stretch(robot: Robot, t: np.ndarray, q_samples: np.ndarray,
                  limits: dict[int, int]) -> tuple[float, str]:
    """The factor (>= 1) the times t of q_samples (rad) must be multiplied by so that no joint
    moves between two samples faster than VELOCITY_LIMIT_SHARE of its Velocity Limit, and the
    joint that sets it ("" when 1)."""
    if len(t) < 2:
        return 1.0, ""
    dt = np.diff(np.asarray(t, dtype=float))
    steps = np.abs(np.diff(np.asarray(q_samples, dtype=float), axis=0))
    factor, who = 1.0, ""
    for k, j in enumerate(robot.joints):
        limit = limits.get(j.id, 0)
        if limit <= 0:
            continue
        need_cps = float(np.max(steps[:, k] * j.counts_per_rad / dt))
        if need_cps > VELOCITY_LIMIT_SHARE * limit * factor:
            factor = need_cps / (VELOCITY_LIMIT_SHARE * limit)
            who = (f"joint {j.name} (ID {j.id}) needs {need_cps:.0f} counts/s, its Velocity "
                   f"Limit is {limit}")
    return factor, who


def present_q(dev: Device, robot: Robot) -> np.ndarray:
    """The joints of `robot` where the device says they are (rad)."""
    states = dev.read_state([j.id for j in robot.joints])
    return np.array([states[j.id].position_rad for j in robot.joints])


def stream(dev: Device, robot: Robot, traj_t: np.ndarray, q_samples: np.ndarray,
           tol_counts: float, timeout_s: float) -> StreamResult:
    """Send q_samples[k] (one goal set) at traj_t[k] after the first, reading the joints back
    after every goal; then wait until every joint is within tol_counts of the last goal. Times
    are the device's clock (host.tuning.lockstep.clock_of: a lockstep board's own). Torque is
    switched on first and left on (the arm would fall). It completes or raises: an axis that
    fails (no answer after the client's retries, a refusal, a hardware error) as AxisFailed
    naming it and the reason (host.device.axis_failures), a goal not reached as WaitTimeout."""
    return axis_failures(_stream, dev, robot, traj_t, q_samples, tol_counts, timeout_s)


def _stream(dev: Device, robot: Robot, traj_t: np.ndarray, q_samples: np.ndarray,
            tol_counts: float, timeout_s: float) -> StreamResult:
    ids = [j.id for j in robot.joints]
    clock = clock_of(dev.client.transport)  # a lockstep board runs only while the host waits
    dev.enable(ids)
    t_rec, cmd, meas = [], [], []
    start = clock.now()
    for t_k, q_k in zip(traj_t, q_samples, strict=True):
        delay = start + (t_k - traj_t[0]) - clock.now()
        if delay > 0:
            clock.sleep(delay)
        dev.sync_goals_rad({i: float(v) for i, v in zip(ids, q_k, strict=True)})
        t_rec.append(clock.now() - start)
        cmd.append(q_k)
        meas.append(present_q(dev, robot))
    goals = {i: dev.goals[i] for i in ids}
    final = dev.wait_reached(goals, tol=tol_counts, timeout=timeout_s)
    q_final = np.array([final[j.id].position_rad for j in robot.joints])
    return StreamResult(np.array(t_rec), np.array(cmd), np.array(meas), q_final)


def choose_solution(chain: SerialChain, xyz, q_now: np.ndarray, branch: str | None) -> np.ndarray:
    """The IK solution of `branch` ("front-up", ...: the seed 3-DOF form), else the one nearest
    q_now."""
    if branch is not None:
        closed = Articulated3R.from_chain(chain)
        for s in closed.solve(xyz, q1_ref=float(q_now[0])):
            if f"{s.shoulder}-{s.elbow}" == branch:
                return np.array(s.q)
        raise JointLimitError(
            f"branch {branch} has no solution for this point inside the joint limits")
    sols = solve_position(chain, xyz, all_solutions=True)
    return min(sols, key=lambda q: float(np.max(np.abs(q - q_now))))


def cartesian_samples(chain: SerialChain, q_now, times, points, profile: str,
                      rate_hz: float) -> tuple[Trajectory, np.ndarray]:
    """The Cartesian sequence through `points` at `times`, sampled at rate_hz along `profile`,
    and its joint samples, each the IK solution nearest the previous one (the arm keeps its
    branch); ValueError for a sample the arm cannot reach."""
    cart = sequence(profile, times, points, rate_hz)
    return cart, ik_track(chain, q_now, cart.values)


def run_path(dev: Device, chain: SerialChain, robot: Robot, times, points, *, profile: str,
             rate_hz: float, lead_in_s: float, tol_counts: float, timeout_s: float,
             log: Callable[[str], None] | None = None) -> tuple[StreamResult, float]:
    """Stream a timed point sequence from the present position (a first point at t = 0 is
    reached after lead_in_s), its times stretched to the joints' Velocity Limits (log says by
    how much); returns the samples and the sequence's duration."""
    q_now = present_q(dev, robot)
    times = np.asarray(times, dtype=float) + (lead_in_s if times[0] == 0.0 else 0.0)
    all_t = np.concatenate([[0.0], times])
    all_p = np.concatenate([chain.position(q_now)[None], points])
    limits = velocity_limits(dev, robot)
    try:
        cart, q_samples = cartesian_samples(chain, q_now, all_t, all_p, profile, rate_hz)
        factor, who = limit_stretch(robot, cart.t, q_samples, limits)
        if factor > 1.0 and profile != "step":  # (a step stays one: the firmware plans it)
            all_t = all_t * factor
            cart, q_samples = cartesian_samples(chain, q_now, all_t, all_p, profile, rate_hz)
            if log is not None:
                log(f"path: its times stretched x{factor:.2f}: {who}")
    except ValueError as exc:  # a sample the arm cannot reach
        raise HilbridgeError(f"path: {exc}") from None
    return stream(dev, robot, cart.t, q_samples, tol_counts, timeout_s), float(all_t[-1])


@dataclass(frozen=True)
class Reached:
    """One joint at the end of one step of a tour: the last goal and where it settled."""

    step: int
    id: int
    joint: str
    goal_counts: int
    position_counts: int
    goal_rad: float
    position_rad: float

    @property
    def error_counts(self) -> int:
        return self.position_counts - self.goal_counts

    @property
    def error_rad(self) -> float:
        return self.position_rad - self.goal_rad


@dataclass(frozen=True)
class PointReached:
    """The end effector at the end of one step of a tour."""

    step: int
    target_m: tuple[float, float, float]
    reached_m: tuple[float, float, float]
    peak_tracking_error_m: float

    @property
    def error_m(self) -> float:
        return float(np.linalg.norm(np.subtract(self.reached_m, self.target_m)))


# the columns of Tour.samples
SAMPLE_FIELDS = ("t_s", "step", "id", "joint", "goal_counts", "position_counts", "goal_rad",
                 "position_rad")


@dataclass
class Tour:
    """What through_points did: every joint at every streamed goal (rows of SAMPLE_FIELDS, the
    settled state after each step's last goal), the joints and the end effector per step, and
    the steps' streams joined on one time axis."""

    samples: list[tuple]
    reached: list[Reached]
    points: list[PointReached]
    stream: StreamResult


def _counts(joint, rad: float) -> int:
    return joint.zero_offset_counts + round(rad * joint.counts_per_rad)


def through_points(dev: Device, chain: SerialChain, points: Sequence, *, segment_s: float,
                   rate_hz: float, tol_counts: float, timeout_s: float,
                   log: Callable[[str], None] | None = None) -> Tour:
    """Move the end effector through points (m, base frame), each along a straight line from
    where the arm is (quintic profile over segment_s -- longer where a joint's Velocity Limit
    needs it, log says so -- streamed at rate_hz), settling within tol_counts after each."""
    robot = dev.robot
    if robot is None or len(robot.joints) != chain.n:
        raise HilbridgeError(f"the device needs the description of {chain.name}: give --robot")
    samples: list[tuple] = []
    reached: list[Reached] = []
    results: list[PointReached] = []
    streams: list[StreamResult] = []
    limits = velocity_limits(dev, robot)
    t_offset = 0.0
    for step, target in enumerate(points, start=1):
        if log is not None:
            log(f"step {step}: end effector -> ({', '.join(f'{v:g}' for v in target)}) m")
        q_now = present_q(dev, robot)
        try:
            line, q_samples = cartesian_line(chain, q_now, target, "quintic", segment_s, rate_hz)
            factor, who = limit_stretch(robot, line.t, q_samples, limits)
            if factor > 1.0:
                line, q_samples = cartesian_line(chain, q_now, target, "quintic",
                                                 segment_s * factor, rate_hz)
                if log is not None:
                    log(f"  its {segment_s:g} s stretched to {segment_s * factor:.2f} s: {who}")
        except ValueError as exc:
            raise HilbridgeError(f"point {step}: {exc}") from None
        res = stream(dev, robot, line.t, q_samples, tol_counts, timeout_s)
        streams.append(StreamResult(res.t + t_offset, res.q_cmd, res.q_meas, res.q_final))
        # every streamed goal, then the settled state against the last goal
        rows = [*zip(res.t, res.q_cmd, res.q_meas, strict=True),
                (res.t[-1] + 1e-3, res.q_cmd[-1], res.q_final)]
        for t, q_cmd, q_meas in rows:
            for j, qc, qm in zip(robot.joints, q_cmd, q_meas, strict=True):
                samples.append((t + t_offset, step, j.id, j.name, _counts(j, qc),
                                _counts(j, qm), qc, qm))
        for j, qc, qm in zip(robot.joints, res.q_cmd[-1], res.q_final, strict=True):
            reached.append(Reached(step, j.id, j.name, _counts(j, qc), _counts(j, qm), float(qc),
                                   float(qm)))
        results.append(PointReached(step, tuple(target), tuple(chain.position(res.q_final)),
                                    float(np.max(res.tracking_errors_m(chain)))))
        t_offset += res.t[-1] + 2e-3
    joined = StreamResult(np.concatenate([s.t for s in streams]),
                          np.concatenate([s.q_cmd for s in streams]),
                          np.concatenate([s.q_meas for s in streams]), streams[-1].q_final)
    return Tour(samples, reached, results, joined)
