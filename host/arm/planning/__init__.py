"""Path planning (seed 004 section VII): RRT, RRT-Connect, RRT*, PRM and A* on 2-D occupancy maps
and, except A*, in the arm's joint space among workspace obstacles; smoothing; the seed's map
class with its exact shortest path; timed joint samples for streaming. docs/planning.md is the
manual.

    plan(space, start, goal, planner="rrt-connect", seed=0, ...) -> PlanResult
    load_map(FILE, resolution=1, inflate_radius=0) -> OccupancyMap      (image, .npy, text)
    plan_arm(robot, obstacles, target_xyz | q_goal=..., q_start=..., planner=..., seed=...)
        -> ArmPlan                          (hilbridge plan --robot R --obstacles FILE X Y Z)
    joint_trajectory(arm_plan.path, rate_hz, profile, ...) -> host.arm.trajectory.Trajectory
                                            (hilbridge move --avoid FILE)
    plot_map_plan(FILE, grid, [results]) / plot_arm_plan(FILE, arm_plan)      (--plot FILE)
"""

from host.arm.planning.arm import ArmPlan, ArmSpace, joint_trajectory, plan_arm
from host.arm.planning.astar import CONNECTIONS, load_connections, moves_from_matrix
from host.arm.planning.errors import (
    BudgetExhausted,
    InvalidEndpoint,
    IterationBudgetExhausted,
    NodeBudgetExhausted,
    NoPath,
    PlanningError,
    PlanningInputError,
    TimeBudgetExhausted,
)
from host.arm.planning.grid import OccupancyMap
from host.arm.planning.maps import DiscMap, SeedMaps, random_disc_map
from host.arm.planning.obstacles import Obstacles, load_obstacles
from host.arm.planning.planners import PLANNERS, plan, planner_parameters
from host.arm.planning.plot import plot_arm_plan, plot_map_plan
from host.arm.planning.result import PlanResult


def load_map(source, resolution: float = 1.0, inflate_radius: float = 0.0,
             **image_options) -> OccupancyMap:
    """The occupancy map of an image or array file, obstacles grown by inflate_radius (map
    units; a round robot's radius)."""
    grid = OccupancyMap.load(source, resolution, **image_options)
    return grid.inflate(inflate_radius) if inflate_radius else grid


__all__ = [
    "CONNECTIONS",
    "PLANNERS",
    "ArmPlan",
    "ArmSpace",
    "BudgetExhausted",
    "DiscMap",
    "InvalidEndpoint",
    "IterationBudgetExhausted",
    "NoPath",
    "NodeBudgetExhausted",
    "Obstacles",
    "OccupancyMap",
    "PlanResult",
    "PlanningError",
    "PlanningInputError",
    "SeedMaps",
    "TimeBudgetExhausted",
    "joint_trajectory",
    "load_connections",
    "load_map",
    "load_obstacles",
    "moves_from_matrix",
    "plan",
    "plan_arm",
    "planner_parameters",
    "plot_arm_plan",
    "plot_map_plan",
    "random_disc_map",
]
