"""Gravity compensation on the seed 3-DOF arm (the board `hilbridge emulate --robot seed3dof`
serves): every joint in Current mode with Goal Current = its gravity torque's current,
    i_k = G_k(q) / (eta_k N_k Kt_k)          (motor_models.dynamics.gravity_torque; the drives)
and the arm holds still where it is, here stretched out horizontally (the largest load: 98.1 N m
at the shoulder, 3.94 A). The current gains are the design rule's for the maxon RE 65
(current_mode_support.current_pi_items), the back-EMF gain its Ke's: what the host writes."""

from __future__ import annotations

import numpy as np
from current_mode_support import (
    BACK_EMF_GAIN,
    CURRENT_I_GAIN,
    CURRENT_LIMIT,
    CURRENT_P_GAIN,
    GOAL_CURRENT,
    MODE_CURRENT,
    OPERATING_MODE,
    TORQUE_ENABLE,
    bemf_gain_item,
    current_pi_items,
    put,
)
from dxl_wire import sync_write

from motor_models.dynamics import gravity_torque
from motor_models.robot import load_robot_model
from sim_device.robot import robot_board

DRIFT_S = 10.0


def _hold(share: float) -> np.ndarray:
    """|q(t) - q0| of each joint over DRIFT_S with share x the gravity currents, sampled every
    0.1 s (rad)."""
    model = load_robot_model("seed3dof")
    ids = [j.id for j in model.joints]
    with robot_board(model) as board:
        q0 = np.array(board.arm_joints()[0])
        currents = {}
        for dxl_id, joint, g in zip(ids, model.joints, gravity_torque(model.arm, q0),
                                    strict=True):
            d = joint.drive
            ki, kp = current_pi_items(d)
            for addr, value, size in ((OPERATING_MODE, MODE_CURRENT, 1), (CURRENT_LIMIT, 6000, 2),
                                      (CURRENT_I_GAIN, ki, 2), (CURRENT_P_GAIN, kp, 2),
                                      (BACK_EMF_GAIN, bemf_gain_item(d), 2)):
                put(board, addr, value, size, dxl_id)
            currents[dxl_id] = round(share * 1000.0 * g / (d.gearbox.efficiency * d.gearbox.ratio
                                                           * d.motor.Kt_Nm_per_A))
        # (the lockstep wire takes no virtual time: the arm has not moved since q0)
        board.write(sync_write(GOAL_CURRENT, 2, currents))
        board.write(sync_write(TORQUE_ENABLE, 1, dict.fromkeys(ids, 1)))
        drift = []
        for _ in range(round(DRIFT_S / 0.1)):
            board.step(0.1)
            drift.append(np.abs(np.array(board.arm_joints()[0]) - q0))
    print(f"goal currents {currents} mA")
    return np.max(drift, axis=0)


def test_gravity_compensation_in_current_mode_holds_the_arm():
    held = _hold(1.0)
    print(f"drift over {DRIFT_S} s simulated with the gravity currents: {held} rad")
    assert held.max() < 1e-3  # measured: 3.0e-5 rad at the shoulder, 2.6e-5 at the elbow
    fallen = _hold(0.0)  # the same with 0 mA: the arm falls (the current loop holds 0 A)
    print(f"... and with 0 mA: {fallen} rad")
    assert fallen[1] > 0.5
