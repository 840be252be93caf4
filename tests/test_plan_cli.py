"""`hilbridge plan` (maps and the arm) and `hilbridge move --avoid` (on `hilbridge emulate --robot
seed3dof` over its pty): what a user gets from the command line.

Planning runs in process (host.cli.main, its stdout and exit status); the device commands run as
subprocesses against the emulator, as a user runs them. Map 3 of the seed's class is used: it is
drawn in one try (map 0 takes five)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_cli_e2e import REPLY_TIMEOUT_S, hb, ok
from test_move_cli import FINAL_TOL_M, arm_emulator  # noqa: F401  (a fixture)
from test_planning_arm import ARM, link_gaps

from host.arm.motion import choose_solution
from host.arm.planning import Obstacles, SeedMaps, load_map
from host.arm.planning.space import polyline_length
from host.cli import main

SEED_MAP = "3"
LINK_RADIUS_M = 0.05


def run(capsys, monkeypatch, *argv) -> tuple[int, str, str]:
    monkeypatch.delenv("HILBRIDGE_PORT", raising=False)
    capsys.readouterr()  # what came before
    status = main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def planned(capsys, monkeypatch, *argv) -> dict:
    status, out, err = run(capsys, monkeypatch, "plan", *argv, "--json")
    assert status == 0 and not err, err
    return json.loads(out)


def refused(capsys, monkeypatch, status: int, *argv) -> str:
    """Exit `status`, one line on stderr naming the problem, nothing on stdout."""
    got, out, err = run(capsys, monkeypatch, "plan", *argv)
    lines = err.strip().splitlines()
    assert got == status and not out, (got, out, err)
    assert len(lines) == 1 and lines[0].startswith("hilbridge plan: error: "), err
    return lines[0]


def assert_free_on(grid, path) -> None:
    path = np.asarray(path)
    assert grid.free(path).all()
    assert grid.motion_free(path[:-1], path[1:]).all()


@pytest.fixture(scope="module")
def seed_map():
    return SeedMaps().generate(int(SEED_MAP))


@pytest.mark.parametrize("planner", ["rrt", "rrtconnect", "rrtstar", "prm", "astar"])
def test_every_planner_on_the_seed_map(planner, seed_map, capsys, monkeypatch):
    out = planned(capsys, monkeypatch, "--seed-map", SEED_MAP, "--planner", planner)
    assert out["planner"] == {"rrtconnect": "rrt-connect", "rrtstar": "rrt-star"}.get(planner,
                                                                                      planner)
    path = np.array(out["path"])
    assert path[0] == pytest.approx([10, 10]) and path[-1] == pytest.approx([490, 490])
    assert_free_on(seed_map.map, path)
    assert out["length"] == pytest.approx(polyline_length(path), rel=1e-12)
    # no path is shorter than the exact shortest one; the smoothed ones come close to it
    assert out["shortest_lower"] - 1e-9 <= out["length"] <= 1.3 * out["shortest_upper"]
    assert out["nodes"] > 0 and out["time_s"] > 0


def test_the_same_seed_gives_the_same_path(capsys, monkeypatch):
    a, b, c = (planned(capsys, monkeypatch, "--seed-map", SEED_MAP, "--planner", "prm",
                       "--seed", s, "--samples", "150", "--k", "8") for s in ("4", "4", "5"))
    assert a["path"] == b["path"] and a["params"] == b["params"] == {"samples": 150, "k": 8}
    assert c["path"] != a["path"]


def test_text_output_names_the_figures(capsys, monkeypatch):
    status, out, err = run(capsys, monkeypatch, "plan", "--seed-map", SEED_MAP)
    assert status == 0 and not err
    assert out.startswith("rrt-connect on discs-3 (500 x 500 cells): length ")
    for word in ("unsmoothed", " ms, ", " nodes, ", " waypoints; shortest path "):
        assert word in out


@pytest.fixture
def walled_map(tmp_path):
    """40 x 40 cells, a wall in column 20 over rows 0-29; start and goal either side of it."""
    grid = np.zeros((40, 40), dtype=int)
    grid[:30, 20] = 1
    path = tmp_path / "wall.txt"
    np.savetxt(path, grid, fmt="%d")
    return path


def test_astar_with_a_connection_matrix_file_on_a_map_file(walled_map, tmp_path, capsys,
                                                           monkeypatch):
    """4-connected moves on a lattice of single cells, unsmoothed: the path is the Manhattan
    detour round the wall, 29 across plus 25 up and 25 down."""
    matrix = tmp_path / "four.txt"
    matrix.write_text("# the seed's notation: 2 = the robot, 1 = a move\n0 1 0\n1 2 1\n0 1 0\n")
    png = tmp_path / "map.png"
    ends = ("--start", "5.5", "5.5", "--goal", "34.5", "5.5")
    out = planned(capsys, monkeypatch, "--map", str(walled_map), *ends, "--planner", "astar",
                  "--cell-size", "1", "--connections", str(matrix), "--no-smooth",
                  "--plot", str(png))
    assert out["length"] == pytest.approx(79.0, abs=1e-9)
    path = np.array(out["path"])
    assert np.all((np.diff(path, axis=0) == 0).any(axis=1))  # every move along an axis
    assert_free_on(load_map(walled_map), path)
    assert out["plot"] == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    eight = planned(capsys, monkeypatch, "--map", str(walled_map), *ends, "--planner", "astar",
                    "--cell-size", "1", "--connections", "8", "--no-smooth")
    assert eight["length"] < 79.0 - 10  # diagonal moves cut the detour's corners


def test_map_defaults_start_and_goal_near_the_corners(walled_map, capsys, monkeypatch):
    out = planned(capsys, monkeypatch, "--map", str(walled_map), "--planner", "rrt")
    assert out["start"] == pytest.approx([0.8, 0.8]) and out["goal"] == pytest.approx([39.2,
                                                                                        39.2])
    assert out["map"]["shape_cells"] == [40, 40] and out["map"]["occupied_pct"] == pytest.approx(
        100 * 30 / 1600)


def test_refused_plans_are_one_line_with_status_1(walled_map, tmp_path, capsys, monkeypatch):
    def no(*argv) -> str:
        return refused(capsys, monkeypatch, 1, *argv)

    assert "goal (20.5, 10.5) is inside an obstacle" in no("--map", str(walled_map), "--goal",
                                                           "20.5", "10.5")
    assert "node budget exhausted (30 of 30 nodes)" in no("--map", str(walled_map),
                                                          "--planner", "rrt", "--max-nodes",
                                                          "30", "--step", "0.5")
    bad = tmp_path / "bad.txt"
    bad.write_text("0 1\n1\n")
    assert "cannot read map" in no("--map", str(bad))
    matrix = tmp_path / "m.txt"
    matrix.write_text("1 1 1\n1 1 1\n1 1 1\n")
    assert "one 2" in no("--map", str(walled_map), "--planner", "astar", "--connections",
                         str(matrix))
    assert "cannot read connection matrix" in no("--map", str(walled_map), "--planner", "astar",
                                                 "--connections", str(tmp_path / "none.txt"))


def test_a_walled_in_goal_is_proved_unreachable_by_astar(tmp_path, capsys, monkeypatch):
    grid = np.zeros((30, 30), dtype=int)
    grid[10:20, 10] = grid[10:20, 19] = grid[10, 10:20] = grid[19, 10:20] = 1
    path = tmp_path / "box.npy"
    np.save(path, grid)
    line = refused(capsys, monkeypatch, 1, "--map", str(path), "--goal", "15", "15",
                   "--planner", "astar", "--cell-size", "1")
    assert "A*: no path" in line and "the goal is not among them" in line


@pytest.mark.parametrize(("argv", "needle"), [
    (("--seed-map", "--k", "5"), "--k applies to prm, not rrt-connect"),
    (("--seed-map", "--planner", "rrt", "--cell-size", "2"), "--cell-size applies to astar"),
    (("--seed-map", "--obstacles", "o.toml"), "apply to the arm"),
    (("--seed-map", "--inflate", "3"), "fixes its own map"),
    (("--seed-map", "1", "0", "1"), "X Y Z is the arm's target"),
    (("--seed-map", "--start", "1", "2", "3"), "--start takes 2 numbers"),
    (("--robot", "seed3dof", "1", "0", "1"), "needs --obstacles"),
    (("--robot", "seed3dof", "--obstacles", "o.toml", "--planner", "astar", "1", "0", "1"),
     "2-D maps only"),
    (("--robot", "seed3dof", "--obstacles", "o.toml", "1", "0"), "X Y Z (m) or --goal"),
    (("--robot", "seed3dof", "--obstacles", "o.toml", "--map-resolution", "2", "1", "0", "1"),
     "apply to --map"),
])
def test_commands_that_make_no_sense_exit_2(argv, needle, capsys, monkeypatch):
    assert needle in refused(capsys, monkeypatch, 2, *argv)


def test_argparse_refuses_bad_values(capsys, monkeypatch):
    for argv in (("--seed-map", "--goal-bias", "1.5"), ("--seed-map", "--planner", "dijkstra"),
                 ("--seed-map", "--step", "0")):
        with pytest.raises(SystemExit) as exc:
            main(["plan", *argv])
        assert exc.value.code == 2
    capsys.readouterr()


# -- the arm --------------------------------------------------------------------------------------

def sphere_file(path, centre, radius) -> Obstacles:
    c = ", ".join(f"{v:.9g}" for v in centre)
    path.write_text(f'[[sphere]]\nname = "post"\ncenter_m = [{c}]\nradius_m = {radius}\n')
    return Obstacles.of([(np.asarray(centre), radius)])


def blocking_sphere(q_a, q_b, radius=0.15):
    """A sphere on the forearm of the straight joint move's midpoint."""
    o = ARM.frames((np.asarray(q_a) + q_b) / 2)[:, :3, 3]
    return o[2] + 0.75 * (o[3] - o[2]), radius


def test_the_arm_plans_round_an_obstacle_offline(tmp_path, capsys, monkeypatch):
    q_start = np.array([0.4, 1.18, -1.58])
    target = np.array([1.2, -0.5, 0.8])
    q_goal = choose_solution(ARM, target, q_start, "front-up")
    obs_file = tmp_path / "obstacles.toml"
    obs = sphere_file(obs_file, *blocking_sphere(q_start, q_goal))
    assert link_gaps([q_start, q_goal], obs)[0] < 0.0  # the straight move would hit it
    png = tmp_path / "arm.png"
    out = planned(capsys, monkeypatch, "--robot", "seed3dof", "--obstacles", str(obs_file),
                  *map(str, target), "--start", *map(str, q_start), "--plot", str(png))
    path = np.array(out["path"])
    assert out["path_unit"] == "rad" and out["start_from"] == "the given start"
    assert path[0] == pytest.approx(q_start, abs=1e-12)
    assert ARM.position(path[-1]) == pytest.approx(target, abs=1e-9)
    assert link_gaps(path, obs)[0] >= LINK_RADIUS_M  # links (their axes) outside the capsule
    assert out["min_clearance_m"] >= 0.0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    to_q = planned(capsys, monkeypatch, "--robot", "seed3dof", "--obstacles", str(obs_file),
                   "--start", *map(str, q_start), "--goal", *map(str, q_goal), "--planner",
                   "rrt")
    assert to_q["path"][-1] == pytest.approx(q_goal.tolist(), abs=1e-12)


def test_arm_plans_refused_with_status_1(tmp_path, capsys, monkeypatch):
    obs_file = tmp_path / "obstacles.toml"
    sphere_file(obs_file, [1.2, -0.5, 0.8], 0.1)
    arm = ("--robot", "seed3dof", "--obstacles", str(obs_file))
    assert "no collision-free IK solution" in refused(capsys, monkeypatch, 1, *arm, "1.2",
                                                      "-0.5", "0.8")
    assert "outside the workspace" in refused(capsys, monkeypatch, 1, *arm, "5", "0", "0")
    assert "no robot 'nosuch'" in refused(capsys, monkeypatch, 1, "--robot", "nosuch",
                                          "--obstacles", str(obs_file), "1", "0", "1")
    assert "cannot read obstacle file" in refused(capsys, monkeypatch, 1, "--robot", "seed3dof",
                                                  "--obstacles", str(tmp_path / "no.toml"),
                                                  "1", "0", "1")
    assert "/dev/no-hilbridge" in refused(capsys, monkeypatch, 1, *arm, "1", "0", "1", "--port",
                                          "/dev/no-hilbridge")


# -- on the emulated arm --------------------------------------------------------------------------

def test_plan_from_the_device_and_move_round_the_obstacle(arm_emulator, tmp_path, capsys,  # noqa: F811
                                                         monkeypatch):
    """The moves as subprocesses (a user's run); the plan and the refusal in process."""
    port = arm_emulator.port
    monkeypatch.setenv("HILBRIDGE_REPLY_TIMEOUT", REPLY_TIMEOUT_S)
    a, b = [1.2, 0.5, 0.8], [1.2, -0.5, 0.8]
    start = json.loads(ok(hb("move", *map(str, a), "--branch", "front-up", "--json", port=port)))
    q_a = np.array(start["q_reached_rad"])
    q_b = choose_solution(ARM, np.array(b), q_a, "front-up")
    obs_file = tmp_path / "obstacles.toml"
    obs = sphere_file(obs_file, *blocking_sphere(q_a, q_b))
    assert link_gaps([q_a, q_b], obs)[0] < 0.0  # the plain joint move would hit it

    out = planned(capsys, monkeypatch, "--robot", "seed3dof", "--obstacles", str(obs_file),
                  *map(str, b), "--port", port)
    assert out["start_from"] == f"the joints {port} reports"
    assert out["q_start_rad"] == pytest.approx(q_a.tolist(), abs=2e-3)  # settled, 20 counts

    moved = json.loads(ok(hb("move", *map(str, b), "--avoid", str(obs_file), "--branch",
                             "front-up", "--vel-limit", "1.2", "--json", port=port)))
    assert moved["final_error_m"] < FINAL_TOL_M
    reported = np.array(moved["q_reported_rad"])
    assert len(reported) == moved["samples"] + 1
    assert link_gaps(reported, obs)[0] >= LINK_RADIUS_M  # what the device reported kept clear
    assert moved["measured_min_clearance_m"] >= 0.0 and moved["waypoints"] > 2
    assert moved["q_goal_rad"] == pytest.approx(q_b.tolist(), abs=1e-9)

    sphere_file(obs_file, b, 0.1)  # on the target: refused before anything moves
    status, out, err = run(capsys, monkeypatch, "move", *map(str, b), "--avoid", str(obs_file),
                           "--port", port)
    assert status == 1 and not out and "no collision-free IK solution" in err
    assert err.strip().splitlines()[-1].startswith("hilbridge move: error: ")


@pytest.mark.parametrize(("argv", "needle"), [
    (("--clearance", "0.1"), "--clearance apply to --avoid FILE"),
    (("--avoid", "o.toml", "--line"), "--line"),
    (("--avoid", "o.toml", "--profile", "step"), "continuous profile"),
    (("--avoid", "o.toml", "--vel-limit", "1", "--duration", "2"), "give one"),
])
def test_move_avoid_options_that_make_no_sense_exit_2(argv, needle, capsys, monkeypatch):
    monkeypatch.delenv("HILBRIDGE_PORT", raising=False)
    assert main(["move", "1.2", "0.5", "0.8", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
