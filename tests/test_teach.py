"""Teach by hand (seed 000): the virtual hand on the arm plant (sim_device/csrc/arm.h), the
recorder's rules, the taught-points file, the study's figures against the seed's and the goals,
and `hilbridge teach record` / `play` on the realtime emulator with a hand."""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from host.arm.impedance import Gains
from host.arm.points import PointsFileError
from host.arm.teach import Recorder, TaughtPoint, read_taught, write_points
from host.cli import main
from host.studies.teach import GOALS, run_model
from motor_models.robot import load_description
from sim_device.arm import ArmPlant
from sim_device.hand import HandError, VirtualHand, load_hand, parse_hand

DESC = load_description("seed3dof")
DRIVES = [j.drive for j in DESC.model().joints]


def _period(rec, t, x, v):
    rec.on_period(t, (0.1, 0.2, 0.3), SimpleNamespace(x_m=np.array(x), xdot_m_s=np.array(v)))


def test_a_point_is_saved_after_the_arm_rests_for_the_rest_time():
    """Moving, then still for 1.2 s at 2 ms periods: one point, at 1 s into the rest; a second
    rest 3 cm away is not a new point; ask() saves at once, wherever the arm is. The start
    (origin) is not a point."""
    saved = []
    rec = Recorder(rest_s=1.0, origin_m=(0.0, 0.0, 0.0), on_point=saved.append)
    t = 0.0
    for _ in range(600):  # at rest where it started
        _period(rec, t, (0, 0, 0), (0, 0, 0))
        t += 0.002
    for _ in range(100):
        _period(rec, t, (0.5, 0, 0), (0.3, 0, 0))
        t += 0.002
    rest_start = t
    for _ in range(600):
        _period(rec, t, (0.5, 0.0, 0.0), (0.001, 0, 0))
        t += 0.002
    for _ in range(10):
        _period(rec, t, (0.5, 0.03, 0.0), (0, 0.2, 0))
        t += 0.002
    for _ in range(600):
        _period(rec, t, (0.5, 0.03, 0.0), (0, 0, 0))
        t += 0.002
    assert [p.why for p in rec.points] == ["rest"] and saved == rec.points
    assert rec.points[0].t_s == pytest.approx(rest_start + 1.0, abs=0.003)
    assert rec.points[0].q_rad == (0.1, 0.2, 0.3)
    rec.ask()
    _period(rec, t, (0.7, 0.1, 0.2), (0.4, 0, 0))
    assert rec.points[-1].why == "asked" and rec.points[-1].xyz_m == (0.7, 0.1, 0.2)


def test_taught_points_round_trip_through_their_file(tmp_path):
    pts = [TaughtPoint(3.5, (0.5, 1.5, 0.25), (1.25, 0.6, -1.3), "rest"),
           TaughtPoint(9.0, (1.5, 0.5, 0.25), (0.32, 0.65, -1.3), "asked")]
    path = tmp_path / "taught.csv"
    write_points(path, pts)
    assert path.read_text().splitlines()[0] == "t,x,y,z,q1,q2,q3"
    np.testing.assert_allclose(read_taught(path), [p.xyz_m for p in pts])
    write_points(path, [])
    with pytest.raises(PointsFileError, match="no points"):
        read_taught(path)


def test_the_hand_takes_hold_then_moves_along_minimum_jerk():
    """On the bare arm plant (no controller: the unpowered arm sags, braked by its shorted
    motors): the hand exerts nothing before start_s (no rows logged), takes hold where the end
    effector is then (x0), and its target follows x0 + (p - x0)(10 s^3 - 15 s^4 + 6 s^5), then
    rests at the point; the force it logs is k (x_h - x_e) + b (xdot_h - xdot_e)."""
    q0 = np.array([0.5, 0.8, -1.2])
    hand = VirtualHand(((1.2, 0.5, 1.0),), (2.0,), (1.0,), start_s=0.5, stiffness_n_m=400.0,
                       damping_n_s_m=0.0)
    plant = ArmPlant(DESC.chain(), DRIVES, step_s=250e-6, q0=q0)
    plant.attach_hand(hand)
    plant.run([0.0, 0.0, 0.0], steps=int(3.6 / 250e-6))
    log = plant.hand_log()
    assert log.t_s[0] == pytest.approx(0.5, abs=1e-9) and log.t_s[-1] > 3.5
    x0 = log.ee_m[0]
    assert np.linalg.norm(x0 - DESC.chain().position(q0)) > 0.01  # it sagged before
    np.testing.assert_allclose(log.target_m[0], x0, atol=1e-12)
    tm = np.clip((log.t_s - 0.5) / 2.0, 0.0, 1.0)
    s = tm ** 3 * (10 - 15 * tm + 6 * tm ** 2)
    np.testing.assert_allclose(log.target_m, x0 + np.outer(s, np.subtract((1.2, 0.5, 1.0), x0)),
                               atol=1e-12)
    np.testing.assert_allclose(log.force_n, 400.0 * (log.target_m - log.ee_m), atol=1e-9)
    assert np.max(log.reaction_force_n) > 100  # the unpowered arm resists (gravity, friction)


@pytest.mark.parametrize("text, message", [
    ("[[point]]\nxyz = [1, 0, 1]\n", "no move_s"),
    ("[hand]\nmove_s = 1.0\nrest_s = 0\n[[point]]\nxyz = [1, 0]\n", "xyz must be a list of 3"),
    ("[hand]\nmove_s = -1.0\nrest_s = 0\n[[point]]\nxyz = [1, 0, 1]\n", "move_s must be > 0"),
    ("[hand]\nstiff = 3\n", "unknown key"),
    ("[hand]\nmove_s = 1.0\n", "no \\[\\[point\\]\\] tables"),
])
def test_a_bad_hand_file_is_refused_naming_the_field(text, message):
    with pytest.raises(HandError, match=message):
        parse_hand(text, "bad.toml")


def test_seed000_hand_has_the_readable_table_2_values():
    """Seed 000 Table 2: X5..8 = -1.2, -0.2, -1.2, -0.2, Z5..8 = 1.55, 0.55, 0.55, 1.55 m."""
    hand = load_hand("seed000")
    pts = np.array(hand.points_m)
    np.testing.assert_allclose(pts[4:, 0], [-1.2, -0.2, -1.2, -0.2])
    np.testing.assert_allclose(pts[4:, 2], [1.55, 0.55, 0.55, 1.55])
    reach = np.linalg.norm(pts - [0, 0, 0.2625], axis=1)
    assert 1.9 < reach[3] < 2.0 and 1.9 < reach[4] < 2.0  # P4, P5: near the stretched arm


@pytest.fixture(scope="module")
def studies():
    return {"teach": run_model(), "plain": run_model(plain=True)}


def test_teach_mode_meets_the_goals_where_gravity_compensation_alone_does_not(studies):
    """The scenario on the model: with only gravity compensated (seed 000's teach mode) the hand
    feels the drives' friction and reflected inertia, most near the singular P4/P5 (measured:
    median 6.2 N, peak 89 N, error median 13 mm / max 172 mm, near the seed's ~10 N, 80 N, 0.05
    and 0.15 m); with the hand-guiding terms the goals hold (measured 3.6 N, 14.4 N, 6.9 mm) and
    every hand point is taught within 2 cm."""
    teach, plain = studies["teach"].figures, studies["plain"].figures
    for f in (teach, plain):
        print({k: round(f[k], 4) for k in ("reaction_force_median_n", "reaction_force_peak_n",
                                          "position_error_median_m", "position_error_max_m")})
    assert teach["goals_met"] and all(teach[k] <= v for k, v in GOALS.items())
    assert teach["points_taught"] == 8 and teach["taught_error_max_m"] < 0.03
    assert not plain["goals_met"] and plain["reaction_force_peak_n"] > 40
    assert plain["reaction_force_peak_n"] > 3 * teach["reaction_force_peak_n"]


def _held(x, seconds, rate_hz=500.0):
    from host.studies.impedance_model import DesiredPath

    n = int(seconds * rate_hz) + 1
    return DesiredPath(np.arange(n) / rate_hz, np.tile(x, (n, 1)), np.zeros((n, 3)))


def _release_into(options):
    """A stiff pull sets the arm moving (0.49 m/s at the end effector), then the teach
    controller with `options` takes over with nothing pushing: (time until the end effector
    is last faster than the recorder's rest speed, distance it travelled), 3 s of teach mode."""
    from host.arm.teach import REST_SPEED_M_S, teach_options
    from host.studies.impedance_model import ModelLoop
    from host.studies.teach import START_M

    loop = ModelLoop("seed3dof")
    q0 = loop.start_q(START_M)
    plant, x0 = loop.plant(q0), loop.chain.position(q0)
    loop.run(loop.controller(Gains(400.0, 20.0, 0.0)), _held(x0 + [0.0, 0.0, 0.3], 0.4),
             plant=plant)
    run = loop.run(loop.controller(Gains.teach(), **teach_options(loop.chain, **options)),
                   _held(x0, 3.0), plant=plant)
    J = loop.chain.jacobian(run.q)[:, :3, :]
    speed = np.linalg.norm(np.einsum("kij,kj->ki", J, run.qd), axis=1)
    assert speed[0] > 0.3  # the arm was moving when teach mode started
    moving = np.flatnonzero(speed > REST_SPEED_M_S)
    travel = np.linalg.norm(loop.chain.position(run.q[-1]) - loop.chain.position(run.q[0]))
    return float(run.t_s[moving[-1]]), float(travel)


def test_teach_mode_lets_an_arm_that_nothing_pushes_come_to_rest():
    """The friction feed-forward acts only while the observer sees a push along the motion: an
    arm still moving when teach mode starts (or that the hand lets go of) stops no later and no
    farther than with gravity compensation alone (measured: 0.57 s, 0.12 m against 0.71 s,
    0.14 m; a feed-forward whenever the shaft turned let it coast 1.06 s, 0.29 m)."""
    teach_s, teach_m = _release_into({})
    plain_s, plain_m = _release_into({"friction_share": 0.0, "assist": 0.0,
                                      "singular_torque_nm": 0.0})
    assert teach_s < 3.0 - 1.0  # at rest, and for the last second
    assert teach_s <= plain_s and teach_m <= plain_m


def test_study_cli_json_report_and_exit_status(tmp_path, capsys):
    rc = main(["study", "teach", "--json", "--report", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["goals_met"]
    for key in ("reaction_force_median_n", "reaction_force_peak_n", "position_error_median_m",
                "position_error_max_m"):
        assert isinstance(out[key], float)
    assert sorted(Path(p).name for p in out["report"]) == ["teach_force_error.png",
                                                           "teach_path.png"]
    assert all(Path(p).stat().st_size > 10_000 for p in out["report"])
    assert main(["study", "teach", "--plain"]) == 1  # a goal missed
    assert "goals NOT met" in capsys.readouterr().out
    assert main(["study", "teach", "--hand", "nope"]) == 1
    assert "no hand 'nope'" in capsys.readouterr().err
    assert main(["study", "teach", "--realtime"]) == 2
    assert "--realtime goes with --wire" in capsys.readouterr().err


def test_teach_record_and_play_on_the_emulator(emulator_factory, tmp_path, capsys):
    """`hilbridge emulate --robot seed3dof --hand FILE`: the hand takes hold 4 s after the start
    and moves the end effector to (1.3, 0.4, 0.9) m, rests there; `teach record` saves it (and a
    point asked for by SIGUSR1), `teach play` goes back to it. The watchdog is 1 s: the machine
    running the suite is shared, and a host stalled for a few hundred ms is not what this tests
    (tests/test_impedance_wire.py tests the watchdog)."""
    hand = tmp_path / "hand.toml"
    hand.write_text("[hand]\nstart_s = 4.0\nrest_s = 2.5\n[[point]]\nxyz = [1.3, 0.4, 0.9]\n"
                    "move_s = 2.5\n")
    emu = emulator_factory("--robot", "seed3dof", "--hand", str(hand))
    out = tmp_path / "taught.csv"
    default = signal.getsignal(signal.SIGUSR1)
    done = threading.Event()

    def ask_once_recording():  # SIGUSR1 once `teach record` has its handler in place
        while not done.wait(0.05):
            if signal.getsignal(signal.SIGUSR1) is not default:
                os.kill(os.getpid(), signal.SIGUSR1)
                return

    asker = threading.Thread(target=ask_once_recording)
    asker.start()
    try:
        rc = main(["teach", "record", "--port", emu.port, "--out", str(out), "--duration", "8",
                   "--reply-timeout", "0.25", "--watchdog", "1.0", "--json"])
    finally:
        done.set()
        asker.join()
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    res = json.loads(cap.out)
    whys = [p["why"] for p in res["points"]]
    assert "asked" in whys and "rest" in whys
    rest = [p for p in res["points"] if p["why"] == "rest"][-1]
    assert np.linalg.norm(np.subtract(rest["xyz_m"], (1.3, 0.4, 0.9))) < 0.03
    assert len(read_taught(out)) == len(res["points"])
    out.write_text("t,x,y,z\n0,1.3,0.4,0.9\n")  # play the rest point only
    rc = main(["teach", "play", str(out), "--port", emu.port, "--segment", "1.5", "--dwell",
               "1", "--reply-timeout", "0.25", "--watchdog", "1.0", "--json"])
    played = json.loads(capsys.readouterr().out)
    assert rc == 0 and played["error_max_m"] < 0.05
