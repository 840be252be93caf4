"""`hilbridge plan`: a collision-free path on a 2-D map, or for the arm among obstacles.

    hilbridge plan --seed-map [N] [--planner rrt-connect] [--seed S] [--json] [--plot F]
    hilbridge plan --map FILE [--start X Y] [--goal X Y] [--map-resolution R] [--inflate R]
                   [--planner astar --cell-size 5 --connections 8|4|16|MATRIX_FILE] ...
    hilbridge plan --robot R --obstacles FILE X Y Z [--start Q1 Q2 ... | --port P]
                   [--link-radius 0.05] [--clearance 0] [--json] [--plot F]

Planners (host.arm.planning, docs/planning.md): rrt, rrt-connect, rrt-star, prm and, on maps
only, astar (rrtconnect, rrtstar are accepted too). Their parameters: --step (rrt, rrt-connect,
rrt-star; map units or rad, default 4 % of the space's diagonal), --goal-bias (rrt, rrt-star),
--iterations (rrt-star), --samples, --k, --no-lazy (prm), --cell-size (astar: the seed's reduced
resolution, map units) and --connections (astar: 4, 8, 16 or a connection-matrix file, one row a
line, '2' the robot's cell, top row +y). Every run has a time, a node and an iteration budget
(--time-budget, --max-nodes, --max-iterations): the first to run out is an error naming it.
--seed fixes the random draws: the same seed and options give the same path.

Maps. --seed-map N draws map N of the seed 004 setting (section VII: 500 x 500, start [10, 10],
goal [490, 490], discs grown by a robot radius of 5) and prints its exact shortest path's bounds
beside the planner's. --map reads an image (dark obstacles; --light-obstacles for the reverse,
--threshold on luminance) or an array file (.npy, text; non-zero = obstacle, row 0 at y = 0);
--map-resolution is map units per cell, --inflate grows the obstacles by a round robot's radius.
Without --start/--goal a map's are 2 % in from its lower-left and upper-right corners (the seed's
[10, 10] and [490, 490] on its 500 x 500 map).

The arm. --robot R (built-in name or description file) plans in joint space from --start (rad,
default zeros clipped into the limits), or, with --port P, from the joints the device reports,
to the end-effector position X Y Z (m, base frame; the path ends at one of its collision-free IK
solutions) or to --goal Q1 Q2 ... (rad), round the spheres and boxes of --obstacles (TOML, docs/
planning.md), links as capsules of --link-radius m kept --clearance m from every obstacle.

Prints the planner, time, length, nodes and waypoints; --json: {"planner", "time_s", "length",
"nodes", "path" (points: map units, or rad), ...}; --plot F writes a figure (PNG). Errors are one
line: exit status 1 for a plan refused by what it met (a start or goal in an obstacle or outside,
an unreachable point, a budget exhausted, no path, a bad map/obstacle/matrix/robot file, no
device), 2 for a command line that makes no sense.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from host.cli.command import Command, json_text
from host.cli.options import add_link_options, finite, non_negative, positive
from host.errors import UsageError

PLANNER_NAMES = ("rrt", "rrt-connect", "rrt-star", "prm", "astar")
ALIASES = {"rrtconnect": "rrt-connect", "rrtstar": "rrt-star", "rrt*": "rrt-star",
           "a*": "astar", "a-star": "astar"}
MAP_INSET = 0.02  # default start/goal: this fraction of the map in from two corners
# option -> planner parameter (host.arm.planning.planner_parameters), given only when set
PARAM_OPTIONS = {"--step": "step", "--goal-bias": "goal_bias", "--iterations": "iterations",
                 "--samples": "samples", "--k": "k", "--no-lazy": "lazy",
                 "--cell-size": "cell_size", "--connections": "connections"}
MAP_OPTIONS = ("--map-resolution", "--inflate", "--threshold", "--light-obstacles")
ARM_OPTIONS = ("--obstacles", "--link-radius", "--clearance", "--check-step", "--port")


def planner_name(text: str) -> str:
    """A planner's name as the library spells it (rrtconnect -> rrt-connect, ...)."""
    name = text.strip().lower().replace("_", "-")
    return ALIASES.get(name, name)


def _dest(option: str) -> str:
    return option.lstrip("-").replace("-", "_")


def _given(args, options) -> list[str]:
    return [o for o in options if getattr(args, _dest(o)) not in (None, False)]


def _unit_interval(text: str) -> float:
    value = finite(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], not {text}")
    return value


def _connections(text: str):
    """4, 8, 16 (built-in sets) or the path of a matrix file."""
    return int(text) if text.strip() in ("4", "8", "16") else Path(text)


def planner_options(args) -> dict:
    """The planner parameters and budgets the command line sets, checked against the planner:
    an option the planner does not take is a UsageError naming the planners that do."""
    from host.arm.planning import load_connections, planner_parameters

    params = {}
    for option, name in PARAM_OPTIONS.items():
        value = getattr(args, _dest(option))
        if value in (None, False):
            continue
        if name not in planner_parameters(args.planner):
            takers = [p for p in PLANNER_NAMES if name in planner_parameters(p)]
            raise UsageError(f"{option} applies to {', '.join(takers)}, not {args.planner}")
        params[name] = False if option == "--no-lazy" else value
    if isinstance(params.get("connections"), Path):
        params["connections"] = load_connections(params["connections"])
    budgets = {"time_budget_s": args.time_budget, "max_nodes": args.max_nodes,
               "max_iterations": args.max_iterations}
    params.update({k: v for k, v in budgets.items() if v is not None})
    return params | {"smooth": not args.no_smooth}


def _points(values, n: int, option: str, what: str) -> np.ndarray | None:
    if values is None:
        return None
    if len(values) != n:
        raise UsageError(f"{option} takes {n} numbers ({what}), not {len(values)}")
    return np.array(values, dtype=float)


# -- on a map -------------------------------------------------------------------------------------

def _load_map(args):
    """(grid, start, goal, seed problem or None) from --map / --seed-map."""
    from host.arm.planning import SeedMaps, load_map
    from host.arm.planning.grid import IMAGE_SUFFIXES

    if args.seed_map is not None:
        given = _given(args, MAP_OPTIONS)
        if given:
            raise UsageError(f"{', '.join(given)}: the seed's map class fixes its own map; "
                             "these apply to --map FILE")
        problem = SeedMaps().generate(args.seed_map)
        grid, start, goal = problem.map, problem.start, problem.goal
    else:
        image_options = {}
        if args.threshold is not None:
            image_options["threshold"] = args.threshold
        if args.light_obstacles:
            image_options["dark_obstacles"] = False
        if image_options and Path(args.map).suffix.lower() not in IMAGE_SUFFIXES:
            raise UsageError("--threshold and --light-obstacles apply to images, not "
                             f"{Path(args.map).name}")
        grid = load_map(args.map, args.map_resolution or 1.0, args.inflate or 0.0,
                        **image_options)
        span = grid.upper - grid.lower
        start, goal = grid.lower + MAP_INSET * span, grid.upper - MAP_INSET * span
        problem = None
    start = _or(_points(args.start, 2, "--start", "x y, map units"), start)
    goal = _or(_points(args.goal, 2, "--goal", "x y, map units"), goal)
    return grid, start, goal, problem


def _or(value, default):
    return default if value is None else value


def _plan_map(args, params: dict) -> tuple[dict, str]:
    from host.arm.planning import plan, plot_map_plan

    if args.xyz:
        raise UsageError("X Y Z is the arm's target (with --robot); on a map give --goal X Y")
    given = _given(args, ARM_OPTIONS)
    if given:
        raise UsageError(f"{', '.join(given)} apply to the arm (--robot), not to a map")
    grid, start, goal, problem = _load_map(args)
    result = plan(grid, start, goal, args.planner, seed=args.seed, **params)
    out = result.to_json() | {
        "start": start.tolist(),
        "goal": goal.tolist(),
        "map": {"name": grid.name, "shape_cells": list(grid.shape),
                "resolution": grid.resolution,
                "occupied_pct": 100.0 * float(np.mean(grid.occupied))},
    }
    text = (f"{result.planner} on {grid.name} ({grid.shape[1]} x {grid.shape[0]} cells): length "
            f"{result.length:.2f} ({result.raw_length:.2f} unsmoothed) in "
            f"{result.time_s * 1e3:.1f} ms, {result.nodes} nodes, {len(result.path)} waypoints")
    reference = None
    if problem is not None:
        sp = problem.shortest
        reference = sp.path
        out.update({"seed_map": args.seed_map, "shortest_lower": sp.lower,
                    "shortest_upper": sp.upper, "straight_length": problem.straight_length})
        text += (f"; shortest path {sp.lower:.2f}..{sp.upper:.2f} ({result.length / sp.lower:.3f}"
                 f" x its lower bound)")
    if args.plot:
        plot_map_plan(args.plot, grid, [result], reference=reference)
    return out, text


# -- for the arm ----------------------------------------------------------------------------------

def _plan_arm(args, params: dict) -> tuple[dict, str]:
    from host.arm.planning import joint_trajectory, plan_arm, plot_arm_plan

    given = _given(args, MAP_OPTIONS)
    if given:
        raise UsageError(f"{', '.join(given)} apply to --map, not to the arm")
    if args.planner == "astar":
        raise UsageError("astar plans on 2-D maps only; for the arm use rrt, rrt-connect, "
                         "rrt-star or prm")
    if not args.obstacles:
        raise UsageError("--robot needs --obstacles FILE (spheres and boxes, TOML)")
    if (len(args.xyz) == 3) == (args.goal is not None) or len(args.xyz) not in (0, 3):
        raise UsageError("give the target as X Y Z (m) or --goal Q1 Q2 ... (rad), one of them")
    if args.port and args.start is not None:
        raise UsageError("--start and --port both give the start; choose one")
    chain, q_start, source = _arm_start(args)
    q_goal = _points(args.goal, chain.n, "--goal", f"{chain.n} joint angles, rad")
    target = np.array(args.xyz, dtype=float) if args.xyz else None
    arm_plan = plan_arm(chain, args.obstacles, target, q_goal=q_goal, q_start=q_start,
                        planner=args.planner, seed=args.seed,
                        link_radius_m=_or(args.link_radius, 0.05),
                        clearance_m=_or(args.clearance, 0.0),
                        check_step_m=_or(args.check_step, 0.01), **params)
    out = arm_plan.to_json() | {"start_from": source}
    r = arm_plan.result
    q = ", ".join(f"{v:.4f}" for v in arm_plan.q_goal)
    xyz = ", ".join(f"{v:.4f}" for v in out["reached_m"])
    text = (f"{r.planner} for {chain.name} from {source}: {len(r.path)} waypoints, "
            f"{r.length:.3f} rad ({r.raw_length:.3f} unsmoothed) in {r.time_s * 1e3:.1f} ms, "
            f"{r.nodes} nodes; ends at q ({q}) rad, end effector ({xyz}) m; min clearance "
            f"{out['min_clearance_m'] * 1e3:.1f} mm")
    if args.plot:
        plot_arm_plan(args.plot, arm_plan, joint_trajectory(arm_plan.path))
    return out, text


def _arm_start(args):
    """(chain, q_start or None, where it came from)."""
    from host.robot import load_arm

    if not args.port:
        chain = load_arm(args.robot)
        q_start = _points(args.start, chain.n, "--start", f"{chain.n} joint angles, rad")
        return chain, q_start, "the given start" if q_start is not None else "zeros"
    from host.arm.motion import present_q
    from host.cli.move import _connect, _load  # the move command's device and description

    chain, desc = _load(args.robot)
    with _connect(args, desc) as dev:
        return chain, present_q(dev, desc), f"the joints {args.port} reports"


class Plan(Command):
    description = __doc__
    raw_description = True

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        src = p.add_mutually_exclusive_group(required=True)
        src.add_argument("--map", metavar="FILE", help="an image or array file (occupancy map)")
        src.add_argument("--seed-map", nargs="?", const=0, type=non_negative(int), metavar="N",
                         help="map N (default 0) of the seed 004 setting")
        src.add_argument("--robot", metavar="R", help="plan for this arm (built-in name or file)")
        p.add_argument("xyz", nargs="*", type=finite, metavar="X Y Z",
                       help="with --robot: the end effector's target, m (base frame)")
        p.add_argument("--planner", type=planner_name, choices=PLANNER_NAMES,
                       default="rrt-connect", help="default rrt-connect")
        p.add_argument("--seed", type=non_negative(int), default=0,
                       help="random seed of the planner's draws (default 0)")
        p.add_argument("--start", nargs="+", type=finite, metavar="V",
                       help="map: X Y; arm: joint angles, rad (default zeros)")
        p.add_argument("--goal", nargs="+", type=finite, metavar="V",
                       help="map: X Y; arm: joint angles, rad (instead of X Y Z)")
        p.add_argument("--json", action="store_true", help="print the result as JSON")
        p.add_argument("--plot", metavar="PNG", help="write a figure of the plan")
        par = p.add_argument_group("planner parameters (default: the planner's)")
        par.add_argument("--step", type=positive(float), metavar="S",
                         help="rrt, rrt-connect, rrt-star: extension step (map units or rad)")
        par.add_argument("--goal-bias", type=_unit_interval, metavar="P",
                         help="rrt, rrt-star: probability of sampling the goal")
        par.add_argument("--iterations", type=positive(int), metavar="N",
                         help="rrt-star: samples drawn before it returns its cheapest path")
        par.add_argument("--samples", type=positive(int), metavar="N", help="prm: roadmap size")
        par.add_argument("--k", type=positive(int), metavar="K", help="prm: neighbours joined")
        par.add_argument("--no-lazy", action="store_true",
                         help="prm: check every roadmap edge up front")
        par.add_argument("--cell-size", type=positive(float), metavar="UNITS",
                         help="astar: lattice cell (the seed's reduced resolution), map units")
        par.add_argument("--connections", type=_connections, metavar="4|8|16|FILE",
                         help="astar: built-in move set or a connection-matrix file")
        par.add_argument("--no-smooth", action="store_true", help="keep the search's raw path")
        bud = p.add_argument_group("budgets (defaults 5 s, 20000 nodes, 200000 iterations)")
        bud.add_argument("--time-budget", type=positive(float, at_most=3600), metavar="S")
        bud.add_argument("--max-nodes", type=positive(int), metavar="N")
        bud.add_argument("--max-iterations", type=positive(int), metavar="N")
        mp = p.add_argument_group("maps (--map FILE)")
        mp.add_argument("--map-resolution", type=positive(float), metavar="UNITS",
                        help="map units per cell (default 1)")
        mp.add_argument("--inflate", type=non_negative(float), metavar="R",
                        help="grow obstacles by a round robot's radius, map units")
        mp.add_argument("--threshold", type=_unit_interval, metavar="L",
                        help="image: obstacle below this luminance, 0..1 (default 0.5)")
        mp.add_argument("--light-obstacles", action="store_true",
                        help="image: light obstacles on a dark floor")
        arm = p.add_argument_group("the arm (--robot R)")
        arm.add_argument("--obstacles", metavar="FILE", help="spheres and boxes (TOML)")
        arm.add_argument("--link-radius", type=non_negative(float), metavar="M",
                         help="links' capsule radius (default 0.05)")
        arm.add_argument("--clearance", type=non_negative(float), metavar="M",
                         help="kept between capsules and obstacles (default 0)")
        arm.add_argument("--check-step", type=positive(float), metavar="M",
                         help="largest link motion between collision checks (default 0.01)")
        add_link_options(arm, port_help="start from the joints this device reports (no "
                                        "default: plan is offline unless asked)")
        p.set_defaults(port=None)  # not $HILBRIDGE_PORT: a plan reads a device only when asked

    def run(self, args) -> int:
        params = planner_options(args)
        out, text = _plan_arm(args, params) if args.robot else _plan_map(args, params)
        if args.plot:
            out["plot"] = args.plot
            text += f"; wrote {args.plot}"
        print(json_text(out) if args.json else text)
        return 0
