"""`hilbridge move` and `hilbridge path` end to end: subprocesses against `hilbridge emulate
--robot seed3dof` (the arm plant coupled to the firmware's joints) over its real pty; and
`emulate --robot` with the plain 3-axis description.

Stated accuracy: with the default settling tolerance (20 counts on every joint: 0.3-1 mrad) the
end effector ends within 3 mm of the target; a 2 s quintic joint move keeps the tracking error
(FK of the present joints vs FK of the goal just sent) under 0.25 m on this arm.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import start_emulator
from test_cli_e2e import fails, hb, ok

from host.cli import main
from motor_models.robot import load_arm

ARM = load_arm("seed3dof")
FINAL_TOL_M = 3e-3


@pytest.fixture(scope="module")
def arm_emulator():
    emu = start_emulator("--robot", "seed3dof")
    try:
        yield emu
    finally:
        assert emu.stop() == 0, emu.proc.stderr.read().decode(errors="replace")


def test_move_reaches_the_point(arm_emulator):
    target = [1.2, 0.5, 0.8]
    out = json.loads(ok(hb("move", *map(str, target), "--json", port=arm_emulator.port)))
    assert out["final_error_m"] < FINAL_TOL_M
    assert 0.0 < out["peak_tracking_error_m"] < 0.25
    # 2 s at 50 Hz, both ends -- or longer, stretched to the joints' Velocity Limit
    assert out["duration_s"] >= 2.0
    assert out["samples"] == round(out["duration_s"] * 50) + 1
    reached = ARM.position(np.array(out["q_reached_rad"]))
    assert np.linalg.norm(reached - target) == pytest.approx(out["final_error_m"], abs=1e-9)
    assert ARM.position(np.array(out["q_goal_rad"])) == pytest.approx(target, abs=1e-9)


def test_move_along_a_line_with_a_chosen_branch_and_profile(arm_emulator):
    target = [1.0, -0.6, 1.4]
    text = ok(hb("move", *map(str, target), "--profile", "trapezoidal", "--line", "--rate",
                 "40", "--duration", "1.5", "--branch", "front-up", port=arm_emulator.port))
    assert text.startswith("reached (") and "final error" in text
    state = json.loads(ok(hb("state", "--json", "--robot", "seed3dof",
                             port=arm_emulator.port)))
    q = np.array([s["position_rad"] for s in sorted(state["axes"], key=lambda s: s["id"])])
    assert np.linalg.norm(ARM.position(q) - target) < FINAL_TOL_M
    assert q[2] < 0.0  # front-up: the elbow above the shoulder-wrist line


def test_path_writes_its_plot(arm_emulator, tmp_path):
    points = tmp_path / "points.csv"
    points.write_text("t,x,y,z\n0.0,1.1,0.0,1.0\n1.0,1.1,0.4,1.0\n2.0,0.9,0.4,0.7\n")
    png = tmp_path / "path.png"
    out = json.loads(ok(hb("path", str(points), "--out", str(png), "--lead-in", "1.5",
                           "--json", port=arm_emulator.port)))
    assert out["final_error_m"] < FINAL_TOL_M and out["plot"] == str(png)
    assert out["duration_s"] >= 3.5  # the points' times, stretched if a joint needs it
    assert out["samples"] == round(out["duration_s"] * 50) + 1
    import matplotlib.image

    image = matplotlib.image.imread(png)
    assert image.shape[0] > 400 and image.shape[1] > 800 and image.std() > 0.05


def test_path_from_toml(arm_emulator, tmp_path):
    points = tmp_path / "points.toml"
    points.write_text("[[point]]\nt = 1.0\nxyz = [1.0, 0.3, 1.1]\n")
    out = json.loads(ok(hb("path", str(points), "--out", str(tmp_path / "p.png"), "--json",
                           "--profile", "sinusoidal", port=arm_emulator.port)))
    assert out["target_m"] == [1.0, 0.3, 1.1] and out["final_error_m"] < FINAL_TOL_M


def test_unreachable_point_is_one_line_with_its_distance(arm_emulator):
    err = fails(hb("move", "3", "0", "0", port=arm_emulator.port), "outside the workspace")
    assert "1.011 m" in err


def refused(capsys, monkeypatch, *argv) -> str:
    """In process (the subprocess path is tested above): exit 1, one line on stderr."""
    monkeypatch.delenv("HILBRIDGE_PORT", raising=False)
    assert main(list(argv)) == 1
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"hilbridge {argv[0]}: error: "), captured.err
    return lines[0]


def test_no_device_is_one_line(capsys, monkeypatch):
    assert "no port" in refused(capsys, monkeypatch, "move", "1.2", "0.5", "0.8")
    refused(capsys, monkeypatch, "move", "1.2", "0.5", "0.8", "--port", "/dev/no-hilbridge")


def test_bad_point_files(tmp_path, capsys, monkeypatch):
    bad = tmp_path / "bad.csv"
    cases = [
        ("time,a,b,c\n1,2,3,4\n", "header must be t,x,y,z"),
        ("t,x,y,z\n1,1.0,0.0,1.0\n0.5,1.0,0.2,1.0\n", "increase"),
        ("t,x,y,z\n1,1.0,zero,1.0\n", "not four numbers"),
        ("t,x,y,z\n1,5.0,0.0,1.0\n", "outside the workspace"),
    ]
    for text, needle in cases:
        bad.write_text(text)
        assert needle in refused(capsys, monkeypatch, "path", str(bad), "--port", "/dev/null")
    missing = str(tmp_path / "missing.csv")
    assert "cannot read" in refused(capsys, monkeypatch, "path", missing, "--port", "/dev/null")


def test_emulate_robot_plain_description_agrees_with_the_host(emulator_factory):
    """`emulate --robot hilbridge-3axis`: 66:1 gearheads as the host's default description, so a
    goal in rad lands where the host says it is."""
    emu = emulator_factory("--robot", "hilbridge-3axis")
    ok(hb("goal", "--id", "2", "--rad", "0.5", "--wait", port=emu.port))
    state = json.loads(ok(hb("state", "--json", "--id", "2", port=emu.port)))
    assert state["axes"][0]["position_rad"] == pytest.approx(0.5, abs=2e-3)
    assert emu.stop() == 0


def test_emulate_robot_errors():
    result = hb("emulate", "--robot", "no-such-arm")
    assert result.returncode == 1 and "no robot 'no-such-arm'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
