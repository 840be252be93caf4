"""The arm plant (sim_device/csrc/arm.h): motors and gearboxes coupled to the arm's rigid-body
dynamics, against the solve_ivp reference of the same coupled system (motor_models.arm_plant), and
what a user sees of it on the board: gravity pulls an unpowered arm down, the firmware holds a
powered one, a hand on the end effector pushes it, friction holds a shaft below breakaway.

Stated accuracy (50 us step, voltages held, no Coulomb friction in the reference runs):
- arm terms evaluated every step: joint angles within 1e-5 rad, rates within 5e-5 and currents
  within 5e-5 of their peaks (the current is exact for a speed linear over a step, the mechanics
  trapezoidal);
- every 2 ms (the board's default, sim_device.arm.ARM_UPDATE_S): within 1e-4 rad, 5e-4 and 5e-4,
  over 0.2 s of a fast move (joint rates up to 2.6 rad/s), at a 50 us and at a 100 us step.
The seed 004 motor's electrical time constant (37 us) is below the step: the plant must be stable
and as accurate there (the current is integrated exactly, not by an explicit rule).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from dxl_wire import sync_write

from motor_models.arm_plant import simulate_arm_reference
from motor_models.dc_motor import Gearbox
from motor_models.dynamics import gravity_torque
from motor_models.kinematics import Link, SerialChain
from motor_models.presets import get_drive
from motor_models.robot import load_arm, load_robot_model
from sim_device.arm import ARM_PHYSICS_STEP_S, ArmPlant, default_update_steps
from sim_device.robot import robot_board

STEP_S = 50e-6
SEED_ARM = load_arm("seed3dof")
SEED_DRIVES = [j.drive for j in load_robot_model("seed3dof").joints]


def _frictionless(drive, b=1e-4):
    return dataclasses.replace(drive, motor=dataclasses.replace(drive.motor, tau_c_Nm=0.0,
                                                                b_Nm_s_per_rad=b))


def _compare(chain, drives, V, q0, t_end_s, update_steps, step_s=STEP_S):
    steps = round(t_end_s / step_s)
    every = round(5e-3 / step_s)
    t = np.arange(1, steps + 1) * step_s
    q_ref, qd_ref, i_ref = simulate_arm_reference(chain, drives, V, t[every - 1::every], q0=q0)
    plant = ArmPlant(chain, drives, step_s, update_steps, q0)
    q, qd, i = (a[every - 1::every] for a in plant.run(V, steps))
    return (np.max(np.abs(q - q_ref)), np.max(np.abs(qd - qd_ref)) / np.max(np.abs(qd_ref)),
            np.max(np.abs(i - i_ref)) / np.max(np.abs(i_ref)), qd_ref)


@pytest.fixture(scope="module")
def fast_move():
    drives = [_frictionless(d) for d in SEED_DRIVES]
    V, q0 = [30.0, 36.0, -20.0], [0.0, 0.3, -0.5]
    return {(h, u): _compare(SEED_ARM, drives, V, q0, 0.2, u, h)
            for h, u in ((STEP_S, 1), (STEP_S, default_update_steps(STEP_S)),
                         (100e-6, default_update_steps(100e-6)))}


def test_coupled_plant_matches_solve_ivp_when_evaluated_every_step(fast_move):
    dq, dqd, di, qd_ref = fast_move[STEP_S, 1]
    assert np.max(np.abs(qd_ref)) > 2.0  # a fast move: the coupling terms matter
    assert dq < 1e-5 and dqd < 5e-5 and di < 5e-5


@pytest.mark.parametrize("step_s", [STEP_S, 100e-6])
def test_coupled_plant_matches_solve_ivp_at_the_default_update_interval(fast_move, step_s):
    dq, dqd, di, _ = fast_move[step_s, default_update_steps(step_s)]
    assert dq < 1e-4 and dqd < 5e-4 and di < 5e-4


def test_stable_and_accurate_with_the_37us_electrical_time_constant():
    """A light two-link arm on seed 004 motors (L/R = 37 us < the 50 us step) behind 66:1."""
    link = Link(a=0.15, mass_kg=0.2, com_m=(-0.075, 0.0, 0.0),
                inertia_kg_m2=((0.0, 0.0, 0.0), (0.0, 4e-4, 0.0), (0.0, 0.0, 4e-4)))
    chain = SerialChain(links=(link, link), gravity_m_s2=(0.0, -9.81, 0.0), name="planar2")
    seed = get_drive("seed004")
    assert seed.motor.tau_e_s < STEP_S
    drive = _frictionless(dataclasses.replace(seed, gearbox=Gearbox(ratio=66.0, efficiency=0.9)),
                          b=1e-6)
    dq, dqd, di, qd_ref = _compare(chain, [drive, drive], [6.0, -4.0], [0.2, 0.4], 0.2, 1)
    assert np.max(np.abs(qd_ref)) > 1.0
    assert dq < 1e-5 and dqd < 5e-5 and di < 5e-5


def test_a_hand_balancing_gravity_holds_an_unpowered_arm():
    """f_ext with J_v^T f_ext = G(q): the wrench the end effector needs to float still."""
    q0 = np.array([0.4, 0.5, -0.9])
    Jv = SEED_ARM.jacobian(q0)[:3]
    G = gravity_torque(SEED_ARM, q0)
    force = np.linalg.lstsq(Jv.T, G, rcond=None)[0]
    assert np.allclose(Jv.T @ force, G)
    steps = round(0.5 / STEP_S)
    free = ArmPlant(SEED_ARM, SEED_DRIVES, STEP_S, q0=q0)
    q_free, _, _ = free.run([0.0, 0.0, 0.0], steps)
    held = ArmPlant(SEED_ARM, SEED_DRIVES, STEP_S, q0=q0)
    held.set_wrench([*force, 0.0, 0.0, 0.0])
    q_held, _, _ = held.run([0.0, 0.0, 0.0], steps)
    assert q_free[-1, 1] < q0[1] - 5e-3  # the shoulder sinks (braked by the shorted bridge)
    assert np.max(np.abs(q_held - q0)) < 1e-9


def test_friction_holds_a_shaft_below_breakaway_and_lets_it_go_above():
    """The base joint carries no gravity: its motor starts when Kt V / R exceeds tau_c."""
    motor = SEED_DRIVES[0].motor
    v_break = motor.tau_c_Nm * motor.R_ohm / motor.Kt_Nm_per_A
    q0 = [0.0, 0.6, -1.2]
    below = ArmPlant(SEED_ARM, SEED_DRIVES, STEP_S, q0=q0)
    q, qd, _ = below.run([0.9 * v_break, 0.0, 0.0], 4000)
    assert np.all(q[:, 0] == 0.0) and np.all(qd[:, 0] == 0.0)
    above = ArmPlant(SEED_ARM, SEED_DRIVES, STEP_S, q0=q0)
    q, qd, _ = above.run([1.2 * v_break, 0.0, 0.0], 4000)
    assert q[-1, 0] > 1e-5 and qd[-1, 0] > 0.0


def test_on_the_board_gravity_pulls_an_unpowered_arm_down_and_the_firmware_holds_it():
    model = load_robot_model("seed3dof")
    with robot_board(model) as board:
        board.step(1.0)
        q, qd = board.arm_joints()
        assert q[1] < -5e-3 and q[2] < -5e-3  # shoulder and elbow fall
        assert qd[1] < 0.0
        assert q[0] == 0.0  # the base axis is vertical: nothing pulls it
        assert board.axis_state(1).present_position < -50  # the firmware saw it go
    with robot_board(model) as board:
        board.write(sync_write(64, 1, {1: 1, 2: 1, 3: 1}))  # torque on, position mode at 0
        board.step(3.0)
        q, _ = board.arm_joints()
        assert np.max(np.abs(q)) < 2e-4  # back at the goal within a few counts
        for k in (1, 2):  # the motor current carries the gravity torque at the motor shaft
            drive = model.joints[k].drive
            g = gravity_torque(SEED_ARM, np.array(q))[k]
            tau_motor = drive.motor.Kt_Nm_per_A * board.axis_state(k).current_A
            assert tau_motor == pytest.approx(drive.load_torque_at_motor_Nm(g),
                                              abs=drive.motor.tau_c_Nm + 0.01)
            assert board.axis_state(k).tau_load_Nm == pytest.approx(
                drive.load_torque_at_motor_Nm(g), rel=1e-3)


def test_on_the_board_a_push_on_the_end_effector_moves_the_unpowered_arm():
    with robot_board(load_robot_model("seed3dof")) as board:
        board.set_end_effector_wrench([0.0, 200.0, 0.0, 0.0, 0.0, 0.0])  # sideways, +y
        board.step(0.5)
        q, qd = board.arm_joints()
        assert q[0] > 1e-3 and qd[0] > 0.0  # the base turns towards +y
        with pytest.raises(ValueError, match="6 components"):
            board.set_end_effector_wrench([1.0, 2.0])


def _closed_loop_move(physics_dt_s: float) -> np.ndarray:
    """Present Position of each joint every ms of a profile move against gravity and its hold."""
    model = load_robot_model("seed3dof")
    samples = []
    with robot_board(model, physics_dt_s=physics_dt_s) as board:
        # Velocity Limit up to the profile's 50 000 counts/s (the default bounds it lower)
        board.write(sync_write(44, 4, dict.fromkeys((1, 2, 3), 50_000)))
        board.write(sync_write(108, 4, dict.fromkeys((1, 2, 3), 200_000)))
        board.write(sync_write(112, 4, dict.fromkeys((1, 2, 3), 50_000)))
        board.write(sync_write(64, 1, dict.fromkeys((1, 2, 3), 1)))
        board.write(sync_write(116, 4, {1: 20_000, 2: 60_000, 3: -40_000}))
        for _ in range(1500):
            board.step(1e-3)
            samples.append([board.axis_state(k).present_position for k in range(3)])
    return np.array(samples)


def test_the_arm_boards_default_step_moves_the_firmware_as_the_50us_step_does():
    """sim_device.arm.ARM_PHYSICS_STEP_S (100 us) against 50 us, under the firmware's loops."""
    coarse, fine = _closed_loop_move(ARM_PHYSICS_STEP_S), _closed_loop_move(STEP_S)
    assert np.max(np.abs(fine[:, 1])) > 50_000  # the shoulder travelled against gravity
    assert np.max(np.abs(coarse - fine)) <= 1  # counts, at every ms of the move and hold
    assert np.array_equal(coarse[-1], fine[-1])
    with robot_board(load_robot_model("seed3dof")) as board:
        assert board.step_s == ARM_PHYSICS_STEP_S
