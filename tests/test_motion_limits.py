"""A planned move keeps within each joint's Velocity Limit (44): host.arm.motion.limit_stretch
gives the factor a plan's times must stretch by (docs/faults.md), and the stretched plan needs no
more."""

import numpy as np
import pytest

from host.arm.motion import VELOCITY_LIMIT_SHARE, limit_stretch
from host.robot import load_robot


def test_the_stretch_brings_the_fastest_joint_to_its_share_of_the_limit():
    robot = load_robot("seed3dof")
    t = np.linspace(0.0, 1.0, 51)
    q = np.stack([0.2 * np.sin(np.pi * t), 0.5 * t, np.zeros_like(t)], axis=1)  # rad
    j0, j1 = robot.joints[0], robot.joints[1]
    need0 = np.max(np.abs(np.diff(q[:, 0])) * j0.counts_per_rad / np.diff(t))
    need1 = 0.5 * j1.counts_per_rad  # constant speed
    limits = {j.id: 10_000 for j in robot.joints}
    factor, who = limit_stretch(robot, t, q, limits)
    expected = max(need0, need1) / (VELOCITY_LIMIT_SHARE * 10_000)
    assert factor == pytest.approx(expected, rel=1e-9)
    assert f"ID {(j0 if need0 > need1 else j1).id}" in who and "10000" in who
    assert limit_stretch(robot, t * factor, q, limits)[0] == pytest.approx(1.0, abs=1e-9)


def test_a_plan_within_the_limits_or_unbounded_joints_are_left_alone():
    robot = load_robot("seed3dof")
    t = np.linspace(0.0, 2.0, 101)
    q = np.stack([1e-3 * t] * 3, axis=1)
    assert limit_stretch(robot, t, q, {j.id: 1_000_000 for j in robot.joints}) == (1.0, "")
    assert limit_stretch(robot, t, 100 * q, {j.id: 0 for j in robot.joints}) == (1.0, "")
