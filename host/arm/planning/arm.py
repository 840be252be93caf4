"""Planning in the arm's joint space: the links as capsules around the segments of the DH chain
(motor_models.kinematics.SerialChain), obstacles in the workspace (obstacles.py), edges checked
finely enough that no link point moves more than check_step_m between two checks; and the plan
turned into timed joint samples for streaming (host/trajectory.py).

Links. For each joint i the chain's frames give the DH path from frame i-1 to frame i: standard
convention o_{i-1} -> o_{i-1} + d_i z_{i-1} -> o_i (Tz(d) then Tx(a), seed 004 section V),
modified (Craig) o_{i-1} -> o_{i-1} + a_{i-1} x_{i-1} -> o_i; pieces of length 0 are dropped,
and a tool offset adds o_n -> tool point. Each piece is a capsule of radius link_radius_m. (No
self-collision test: the seeds' arms cannot fold onto themselves within their limits.)

Edges. Moving q by dq moves any link point by at most sum_i R_i |dq_i| (arc length about each
joint's axis, R_i bounding the distance of the links beyond joint i from its axis: the sum of
their piece lengths, counted from a point on the axis; 1 for a prismatic joint). An edge is
checked at n = ceil(sum_i R_i |dq_i| / check_step_m) + 1 configurations evenly spaced, so a link
point moves at most check_step_m between two, and each check asks for a clearance of
clearance_m + check_step_m / 2: between checks every capsule then stays clearance_m away from
every obstacle. An edge shorter than the clearance at one of its ends (sum_i R_i |dq_i| <
clearance(q_end) - clearance_m) needs no more checks. Joint limits bound the space's box, so an
edge between two configurations inside the limits stays inside them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from host.arm import trajectory
from host.arm.planning.errors import InvalidEndpoint, PlanningInputError
from host.arm.planning.obstacles import Obstacles, load_obstacles
from host.arm.planning.planners import plan
from host.arm.planning.result import PlanResult
from host.arm.planning.space import Space
from motor_models.kinematics import STANDARD, SerialChain

DEFAULT_LINK_RADIUS_M = 0.05
DEFAULT_CHECK_STEP_M = 0.01
CHUNK_CONFIGS = 20000  # configurations per forward-kinematics batch


class LinkModel:
    """The chain's link pieces: points(q) (B, P, 3); piece k runs from point starts[k] to
    starts[k] + 1, belongs to owners[k] ("link i (name)" or "tool") and is lengths[k] long (the
    longest within the limits for a prismatic joint's); lever_m (n,) the R_i of the module
    docstring."""

    def __init__(self, chain: SerialChain):
        self.chain = chain
        standard = chain.convention == STANDARD
        starts, lengths, owners, axis_point = [], [], [], []
        for i, lk in enumerate(chain.links):  # joint i + 1; points o_i at 2i, m_{i+1} at 2i + 1
            name = f"link {i + 1}" + (f" ({lk.name})" if lk.name else "")
            d_len = max(abs(lk.min_q + lk.d), abs(lk.max_q + lk.d)) if lk.prismatic else abs(lk.d)
            if lk.prismatic and not math.isfinite(d_len):
                raise PlanningInputError(f"{chain.name}: prismatic joint {i + 1} needs limits")
            first, second = (d_len, abs(lk.a)) if standard else (abs(lk.a), d_len)
            for k, length in ((2 * i, first), (2 * i + 1, second)):
                if length > 0 or (lk.prismatic and (k == 2 * i) == standard):
                    starts.append(k)
                    lengths.append(length)
                    owners.append(name)
            # a point on joint i + 1's axis from which the rest of the arm hangs
            axis_point.append(2 * i + 1 if standard else 2 * i + 2)
        tool_len = float(np.linalg.norm(chain.tool[:3, 3]))
        if tool_len > 0:
            starts.append(2 * chain.n)
            lengths.append(tool_len)
            owners.append("tool")
        self.starts = np.array(starts, dtype=np.int64)
        self.owners = tuple(owners)
        self.lengths = np.array(lengths)
        self.has_tool = tool_len > 0
        self.lever_m = np.array([
            1.0 if lk.prismatic else float(self.lengths[self.starts >= p].sum())
            for lk, p in zip(chain.links, axis_point, strict=True)])

    def points(self, q) -> np.ndarray:
        """(B, 2n + 1 (+1 with a tool), 3): o_0, m_1, o_1, ..., m_n, o_n (, tool point)."""
        chain = self.chain
        q = np.asarray(q, dtype=float).reshape(-1, chain.n)
        frames = chain.frames(q)
        o = frames[..., :3, 3]
        pts = np.empty((len(q), 2 * chain.n + 1 + self.has_tool, 3))
        pts[:, 0::2][:, : chain.n + 1] = o
        for i, lk in enumerate(chain.links):
            if chain.convention == STANDARD:
                d = lk.d + (q[:, i] if lk.prismatic else 0.0)
                pts[:, 2 * i + 1] = o[:, i] + np.asarray(d)[..., None] * frames[:, i, :3, 2]
            else:
                pts[:, 2 * i + 1] = o[:, i] + lk.a * frames[:, i, :3, 0]
        if self.has_tool:
            pts[:, -1] = (frames[:, -1] @ chain.tool)[:, :3, 3]
        return pts


class ArmSpace(Space):
    """The joint space of `chain` among `obstacles` (see the module docstring)."""

    def __init__(self, chain: SerialChain, obstacles: Obstacles,
                 link_radius_m: float = DEFAULT_LINK_RADIUS_M, clearance_m: float = 0.0,
                 check_step_m: float = DEFAULT_CHECK_STEP_M):
        for name, value, low in (("link_radius_m", link_radius_m, 0.0),
                                 ("clearance_m", clearance_m, 0.0)):
            if not (math.isfinite(value) and value >= low):
                raise PlanningInputError(f"{name} must be >= {low:g} m, not {value!r}")
        if not (math.isfinite(check_step_m) and check_step_m > 0):
            raise PlanningInputError(f"check_step_m must be > 0 m, not {check_step_m!r}")
        self.chain, self.obstacles = chain, obstacles
        self.links = LinkModel(chain)
        self.link_radius_m, self.clearance_m, self.check_step_m = (
            float(link_radius_m), float(clearance_m), float(check_step_m))
        lo, hi = chain.q_min.copy(), chain.q_max.copy()
        lo[~np.isfinite(lo)], hi[~np.isfinite(hi)] = -math.pi, math.pi
        self.lower, self.upper = lo, hi
        self.name = f"{chain.name or 'the arm'}'s joint space"

    @property
    def required_m(self) -> float:
        """The clearance each checked configuration needs (capsule surface to obstacle)."""
        return self.clearance_m + self.check_step_m / 2.0

    def piece_clearances(self, q) -> np.ndarray:
        """(B, pieces, obstacles): distance from each capsule's surface to each obstacle."""
        pts = self.links.points(q)
        a, b = pts[:, self.links.starts], pts[:, self.links.starts + 1]
        return self.obstacles.distances(a, b) - self.link_radius_m

    def clearance(self, q) -> np.ndarray:
        """(B,): the smallest capsule-to-obstacle distance (inf without obstacles)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.dim)
        out = np.empty(len(q))
        for k in range(0, len(q), CHUNK_CONFIGS):
            d = self.piece_clearances(q[k: k + CHUNK_CONFIGS])
            out[k: k + CHUNK_CONFIGS] = d.min(axis=(1, 2)) if d.size else np.inf
        return out

    def within_limits(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1, self.dim)
        return np.all((q >= self.lower - 1e-12) & (q <= self.upper + 1e-12), axis=1)

    def free(self, points) -> np.ndarray:
        q = np.asarray(points, dtype=float).reshape(-1, self.dim)
        ok = self.within_limits(q)
        ok[ok] = self.clearance(q[ok]) >= self.required_m
        return ok

    def edge_checks(self, a, b) -> np.ndarray:
        """(B,) configurations an edge's full check takes (module docstring)."""
        lever = np.abs(np.asarray(b) - np.asarray(a)) @ self.links.lever_m
        return np.ceil(lever / self.check_step_m).astype(np.int64) + 1

    def motion_free(self, a, b) -> np.ndarray:
        a = np.asarray(a, dtype=float).reshape(-1, self.dim)
        b = np.asarray(b, dtype=float).reshape(-1, self.dim)
        ok = self.within_limits(a) & self.within_limits(b)
        ends = self.clearance(np.vstack([a, b]))
        ca, cb = ends[: len(a)], ends[len(a):]
        ok &= np.minimum(ca, cb) >= self.required_m
        lever = np.abs(b - a) @ self.links.lever_m
        todo = np.flatnonzero(ok & (lever > np.maximum(ca, cb) - self.clearance_m))
        if len(todo):
            n = self.edge_checks(a[todo], b[todo]) - 2  # inside points (the ends are done)
            owner = np.repeat(np.arange(len(todo)), n)
            first = np.cumsum(n) - n
            k = np.arange(int(n.sum())) - np.repeat(first, n) + 1
            frac = k / np.repeat(n + 1, n)
            q = a[todo][owner] + frac[:, None] * (b[todo] - a[todo])[owner]
            bad = self.clearance(q) < self.required_m
            hit = np.bincount(owner[bad], minlength=len(todo)) > 0
            ok[todo[hit]] = False
        return ok

    def why_not_free(self, point) -> str:
        q = np.asarray(point, dtype=float)
        for j, (v, lo, hi) in enumerate(zip(q, self.lower, self.upper, strict=True)):
            if not lo - 1e-12 <= v <= hi + 1e-12:
                lk = self.chain.links[j]
                return (f"puts q{j + 1}{f' ({lk.name})' if lk.name else ''} = {v:.4g} outside "
                        f"its limits [{lo:.4g}, {hi:.4g}]")
        d = self.piece_clearances(q)[0]
        piece, obstacle = np.unravel_index(np.argmin(d), d.shape)
        gap = float(d[piece, obstacle])
        where = "inside" if gap < -self.link_radius_m else f"{gap:.4g} m from"
        return (f"puts {self.links.owners[piece]} (radius {self.link_radius_m:g} m) {where} "
                f"obstacle {self.obstacles.names[obstacle]!r} of {self.obstacles.source}; a "
                f"plan needs {self.required_m:g} m (clearance {self.clearance_m:g} + half the "
                f"check step {self.check_step_m:g})")


@dataclass(frozen=True)
class ArmPlan:
    """A joint-space plan: result.path (K, n) in rad from q_start to q_goal (an IK solution of
    target_m when a target was given), and the figures `hilbridge plan --json` prints."""

    result: PlanResult
    space: ArmSpace
    q_start: np.ndarray
    q_goal: np.ndarray
    target_m: np.ndarray | None

    @property
    def path(self) -> np.ndarray:
        return self.result.path

    def min_clearance_m(self) -> float:
        """The smallest capsule-to-obstacle distance at the path's checked configurations."""
        p = self.path
        n = self.space.edge_checks(p[:-1], p[1:])
        samples = [p[:1]] + [a + (b - a) * (np.arange(1, k + 1) / k)[:, None]
                             for a, b, k in zip(p[:-1], p[1:], n - 1, strict=True)]
        return float(self.space.clearance(np.vstack(samples)).min())

    def to_json(self) -> dict:
        chain = self.space.chain
        out = self.result.to_json()
        out.update({
            "robot": chain.name,
            "path_unit": "rad",
            "q_start_rad": self.q_start.tolist(),
            "q_goal_rad": self.q_goal.tolist(),
            "target_m": None if self.target_m is None else self.target_m.tolist(),
            "reached_m": chain.position(self.q_goal).tolist(),
            "end_effector_m": chain.position(self.path).tolist(),
            "min_clearance_m": self.min_clearance_m(),
            "link_radius_m": self.space.link_radius_m,
            "clearance_m": self.space.clearance_m,
            "check_step_m": self.space.check_step_m,
        })
        return out


def load_chain(robot) -> SerialChain:
    """A SerialChain as it is, or the arm of a built-in robot name or a description file."""
    if isinstance(robot, SerialChain):
        return robot
    from motor_models.robot import load_arm

    return load_arm(robot)


def plan_arm(robot, obstacles, target_xyz=None, *, q_goal=None, q_start=None,
             planner: str = "rrt-connect", seed: int | None = 0,
             link_radius_m: float = DEFAULT_LINK_RADIUS_M, clearance_m: float = 0.0,
             check_step_m: float = DEFAULT_CHECK_STEP_M, **options) -> ArmPlan:
    """A collision-free joint-space path for `robot` (a built-in name, a description file or a
    SerialChain) among `obstacles` (an obstacle TOML file or an Obstacles), from q_start (rad;
    default: 0 clipped into the limits) to q_goal, or to an end-effector position target_xyz
    (m, base frame): then every IK solution (host.arm.ik.solve_position) that is collision-free is
    a goal and the path ends at one of them. options go to planners.plan (step, samples, k,
    time_budget_s, max_nodes, ...). Raises InvalidEndpoint, BudgetExhausted,
    PlanningInputError, and host.arm.ik's Unreachable / JointLimitError / NoConvergence."""
    from host.arm.ik import solve_position

    chain = load_chain(robot)
    obs = obstacles if isinstance(obstacles, Obstacles) else load_obstacles(Path(obstacles))
    space = ArmSpace(chain, obs, link_radius_m, clearance_m, check_step_m)
    if (target_xyz is None) == (q_goal is None):
        raise PlanningInputError("plan_arm: give either target_xyz or q_goal")
    start = (np.clip(np.zeros(chain.n), space.lower, space.upper) if q_start is None
             else np.asarray(q_start, dtype=float))
    target = None
    if target_xyz is not None:
        target = np.asarray(target_xyz, dtype=float).reshape(3)
        solutions = np.array(solve_position(chain, target, all_solutions=True))
        free = space.free(solutions)
        if not free.any():
            why = [space.why_not_free(q) for q in solutions]  # one line each, said once
            reasons = "; ".join(r if why.count(r) == 1 else f"{why.count(r)} x: {r}"
                                for r in dict.fromkeys(why))
            raise InvalidEndpoint("goal", target, f"has no collision-free IK solution "
                                                  f"({len(solutions)} tried: {reasons})")
        goals = solutions[free]
    else:
        goals = np.asarray(q_goal, dtype=float).reshape(1, chain.n)
    result = plan(space, start, goals, planner, seed=seed, **options)
    return ArmPlan(result, space, start, result.path[-1].copy(), target)


def _peak_rate(profile: str, ramp: float) -> float:
    """max s'(tm) of a profile: its peak speed over its mean speed."""
    _, ds = trajectory.profile_shape(profile, ramp)(np.linspace(0.0, 1.0, 4001))
    return float(np.max(ds))


def joint_trajectory(path, rate_hz: float = 50.0, profile: str = "quintic", *,
                     duration_s: float | None = None, vel_limit_rad_s=1.0,
                     ramp: float = 0.25) -> trajectory.Trajectory:
    """Timed joint samples along a joint-space path (K, n), for streaming at rate_hz.

    The path is walked by its knots u_k = sum over segments of max_j |dq_j| / v_j (the time each
    segment takes at the speed limit v, rad/s, a number or one per joint), and u runs from 0 to
    u_K along `profile` (host.arm.trajectory.segment: rest at both ends), so every sample lies on a
    planned, checked segment and |dq_j/dt| <= v_j (du/dt) <= v_j: the move takes
    T = u_K max s'(tm) (1.875 u_K for the quintic). With duration_s, T = duration_s instead.
    The speed is continuous along the path; only its direction turns at the waypoints (gently:
    the smoothed corners are cut)."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or len(path) < 1 or not np.all(np.isfinite(path)):
        raise PlanningInputError("a joint path is a (K, n) array of finite waypoints (rad)")
    v = np.broadcast_to(np.asarray(vel_limit_rad_s, dtype=float), (path.shape[1],))
    if not np.all(np.isfinite(v) & (v > 0)):
        raise PlanningInputError(f"vel_limit_rad_s must be positive, not {vel_limit_rad_s}")
    if profile == "step" and len(path) > 2:
        raise PlanningInputError("profile 'step' jumps to the goal, off the planned path; "
                                 "choose a continuous one")
    knots = np.concatenate([[0.0], np.cumsum(np.max(np.abs(np.diff(path, axis=0)) / v, axis=1))])
    total = float(knots[-1])
    if duration_s is not None:
        if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s)
                and duration_s > 0):
            raise PlanningInputError(f"duration_s must be positive, not {duration_s!r}")
        t_end = float(duration_s)
    elif total == 0.0:
        t_end = 1.0 / rate_hz
    else:
        peak = _peak_rate(profile, ramp)
        if not peak > 0:
            raise PlanningInputError(f"profile {profile!r} has no speed to limit; give "
                                     f"duration_s")
        t_end = total * peak
    t = trajectory.sample_times(0.0, t_end, rate_hz)
    u, du = trajectory.segment(profile, t, 0.0, t_end, 0.0, total, ramp)
    u[-1], du[-1] = total, 0.0  # the end is the goal (eq. 18's sigmoid reaches 0.9975 there)
    seg = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, max(len(path) - 2, 0))
    if len(path) == 1:
        return trajectory.Trajectory(t, np.repeat(path, len(t), axis=0), np.zeros((len(t),
                                                                                   path.shape[1])))
    span = np.diff(knots)
    slope = np.diff(path, axis=0) / np.where(span > 0, span, 1.0)[:, None]  # dq/du per segment
    values = path[seg] + slope[seg] * (u - knots[seg])[:, None]
    return trajectory.Trajectory(t, values, slope[seg] * du[:, None])
