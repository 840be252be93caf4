"""Seed 002 dual arm over the wire: the relative impedance controller drives two emulated 6-axis
boards in Current mode through their wire bytes (host/studies/dualarm/wire.py, rig.py), and
the study's entry (OPTIONS, run, figures) as `hilbridge study dualarm` uses it."""

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from host.cli import main
from host.studies.dualarm import entry
from host.studies.dualarm.arms import load_setup
from host.studies.dualarm.controller import IMPEDANCE_SETS
from host.studies.dualarm.rig import joint_drives
from host.studies.dualarm.study import run_dualarm
from host.studies.dualarm.task import Line, Segment, WritingTask

SUMMARY_KEYS = {"realized_stiffness_n_m", "desired_stiffness_n_m", "rms_error_m", "rms_error_deg",
                "impedance_error_rms_n", "manipulability_min", "manipulability_max"}


@pytest.fixture(scope="module")
def setup():
    return load_setup()


def test_the_boards_drives_are_table_i_torque_sources(setup):
    """Each joint's drive gives k_v (Table I, N m/V) per command volt at the joint through its
    gear ratio: N Kt x 1 A/V = k_v, so 10 A is the 10 V torque."""
    drives = joint_drives(setup)
    assert [d.gearbox.ratio for d in drives] == list(setup.gear_ratio)
    joint_torque_per_A = np.array([d.gearbox.ratio * d.motor.Kt_Nm_per_A for d in drives])
    np.testing.assert_allclose(joint_torque_per_A, setup.torque_per_volt, rtol=1e-12)
    np.testing.assert_allclose(joint_torque_per_A[[0, 6]], [87.09, 25.45])


def test_over_the_wire_the_tool_reaches_the_plate_and_tracks(setup):
    """A short segment of set #1 over the wire: descend onto the plate, press, write 20 mm
    along X_R (1.2 s). The press settles at the force K_Rd in series with the plate gives, the
    pen stays down along the stroke, and X, Y follow within 0.2 mm."""
    z_up, z_down = setup.plate.surface_z_m + 0.01, setup.plate.surface_z_m - 0.01
    a, b, c = (0.0, 0.0, z_up), (0.0, 0.0, z_down), (0.02, 0.0, z_down)
    task = WritingTask([Segment(0.0, 0.3, Line(a, b), False), Segment(0.3, 0.7, Line(b, b), True),
                        Segment(0.7, 1.2, Line(b, c), True)])
    res = run_dualarm(1, setup=setup, task=task, settle_s=0.3, wire=True)
    rec = res.records
    t, f_z = rec["t"], rec["f_R"][:, 2]
    k_z = IMPEDANCE_SETS[1].K[2]
    expected = k_z * 0.01 * 8000.0 / (8000.0 + k_z)      # the plate in series with K_Rd: 5.6 N
    hold = (t >= 0.55) & (t <= 0.7)
    assert f_z[hold].mean() == pytest.approx(expected, rel=0.05)
    stroke = t >= 0.7
    assert np.all(rec["contact_n"][stroke] > 0.0)
    assert np.max(np.abs(rec["e"][:, :2])) < 2e-4
    assert rec["p"][-1, 0] == pytest.approx(0.02, abs=2e-4)
    assert res.wire and res.summary()["wire"] is True


@pytest.mark.parametrize("text", ["0", "-1", "67", "x"])
def test_the_study_refuses_a_duration_outside_the_task(text):
    with pytest.raises(argparse.ArgumentTypeError, match="66|seconds"):
        entry.duration_s(text)


def test_study_cli_json_report_and_bad_options(tmp_path, capsys):
    """`hilbridge study dualarm --set 2 --duration 0.05 --json --report DIR`: the issue's keys
    (no stiffness: no steady interval in 0.05 s, so that goal is not judged), the report's
    figures written; bad options are one line and exit 2."""
    rc = main(["study", "dualarm", "--set", "2", "--duration", "0.05", "--json", "--report",
               str(tmp_path)])
    text = capsys.readouterr().out
    out = json.loads(text)
    assert rc == 0 and out["wire"] is False and SUMMARY_KEYS <= set(out)
    assert out["desired_stiffness_n_m"] == 500.0
    assert out["realized_stiffness_n_m"] is None and '"realized_stiffness_n_m": null' in text
    assert out["goals"]["stiffness_within_0.5_pct"] is None
    assert out["goals"]["rms_errors_within_paper"]
    assert len(out["rms_error_m"]) == 3 and len(out["rms_error_deg"]) == 3
    assert out["rms_error_m"][2] < 1e-4                 # the first 0.05 s hold their pose
    assert sorted(Path(p).name for p in out["report"]) == [
        "report.md", "set2_errors.png", "set2_path.png", "z_force_sigma.png"]
    for args, expected in ((["--set", "4"], "invalid choice"), (["--duration", "70"], "66")):
        with pytest.raises(SystemExit) as stop:
            main(["study", "dualarm", *args])
        assert stop.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and expected in err[0]
