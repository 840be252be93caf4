"""Seed 002 dual arm over the wire: the relative impedance controller drives two emulated 6-axis
boards in Current mode through their wire bytes (host/studies/dualarm/wire.py, rig.py), and
the study's entry (OPTIONS, run, figures) as `hilbridge study dualarm` uses it."""

import argparse

import numpy as np
import pytest

from host.cli.command import json_text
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


def test_the_study_entry_gives_the_issue_s_json_keys():
    res = entry.run(set_no=2, duration_s=0.05)
    figures = res.figures
    assert SUMMARY_KEYS <= set(figures)
    assert figures["desired_stiffness_n_m"] == 500.0
    assert figures["realized_stiffness_n_m"] is None         # no steady interval in 0.05 s
    assert len(figures["rms_error_m"]) == 3 and len(figures["rms_error_deg"]) == 3
    assert figures["goals"]["stiffness_within_0.5_pct"] is None
    assert res.ok
    assert '"realized_stiffness_n_m": null' in json_text(figures)


@pytest.mark.parametrize("text", ["0", "-1", "67", "x"])
def test_the_study_refuses_a_duration_outside_the_task(text):
    with pytest.raises(argparse.ArgumentTypeError, match="66|seconds"):
        entry.duration_s(text)
