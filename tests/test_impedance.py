"""The impedance controller's step (host/arm/impedance.py, its C in host/csrc/impedance.c)
against cases computed by hand from the seed's closed forms: seed 001 eq. 12 (the force), eq.
14-15 (J^T F for the 3-DOF arm), the seed arm's gravity torques, and each joint's drive (the
current that gives a joint torque: tau / (eta N Kt))."""

from __future__ import annotations

import math

import numpy as np
import pytest

from host.arm.impedance import (
    DEFAULT_FRICTION_SPEED_RAD_S,
    Gains,
    ImpedanceController,
    ImpedanceError,
    JointDrive,
    dls_rates,
    feedforward,
    gravity_current_limits_ma,
)
from host.errors import UsageError
from motor_models.dynamics import inverse_dynamics
from motor_models.robot import load_description

D1, L2, L3, M, G = 0.2625, 1.0, 1.0, 5.0, 9.81
DESC = load_description("seed3dof")
CHAIN = DESC.chain()
DRIVES = [j.drive for j in DESC.model().joints]


def fk(q):
    """Seed 001 eq. 13."""
    q1, q2, q3 = q
    r = L2 * math.cos(q2) + L3 * math.cos(q2 + q3)
    return np.array([r * math.cos(q1), r * math.sin(q1),
                     L2 * math.sin(q2) + L3 * math.sin(q2 + q3) + D1])


def jacobian(q):
    """Seed 001 eq. 14."""
    q1, q2, q3 = q
    r = L2 * math.cos(q2) + L3 * math.cos(q2 + q3)
    h = L2 * math.sin(q2) + L3 * math.sin(q2 + q3)
    s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
    return np.array([[-r * math.sin(q1), -h * math.cos(q1), -L3 * s23 * math.cos(q1)],
                     [r * math.cos(q1), -h * math.sin(q1), -L3 * s23 * math.sin(q1)],
                     [0.0, r, L3 * c23]])


def gravity(q):
    """The seed arm's weight at its joints (links 2 and 3 uniform rods, link 1's mass on the
    base axis's line of action): G1 = 0, G3 = g m3 L3/2 cos(q2+q3),
    G2 = g (m2 L2/2 cos q2 + m3 (L2 cos q2 + L3/2 cos(q2+q3)))."""
    _, q2, q3 = q
    c2, c23 = math.cos(q2), math.cos(q2 + q3)
    return np.array([0.0, G * (M * L2 / 2 * c2 + M * (L2 * c2 + L3 / 2 * c23)),
                     G * M * L3 / 2 * c23])


def amps(tau):
    return np.array([t / (d.gearbox.efficiency * d.gearbox.ratio * d.motor.Kt_Nm_per_A)
                     for t, d in zip(tau, DRIVES, strict=True)])


def controller(gains, limits=(10000, 10000, 10000), **options):
    return ImpedanceController.for_robot(DESC, gains, current_limits_ma=limits, **options)


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0), (0.4, 0.7, -1.1), (-2.0, 1.2, 0.6),
                               (2.9, -0.3, -2.5)])
def test_torques_are_jt_f_plus_gravity_and_the_currents_the_drives(q):
    """F = k e + b (xdot_d - xdot) (eq. 12) at rest, tau = J^T F (eq. 15) + G(q), i = tau /
    (eta N Kt): a desired point 0.1 m off in each axis, moving at (0.2, -0.1, 0.05) m/s."""
    ctl = controller(Gains(25.0, 3.0, 0.0))
    x_d = fk(q) + [0.1, -0.1, 0.1]
    xd_d = np.array([0.2, -0.1, 0.05])
    out = ctl.step(0.0, q, [0, 0, 0], x_d, xd_d)
    F = 25.0 * np.array([0.1, -0.1, 0.1]) + 3.0 * xd_d
    tau = jacobian(q).T @ F + gravity(q)
    np.testing.assert_allclose(out.force_n, F, atol=1e-12)
    np.testing.assert_allclose(out.tau_nm, tau, atol=1e-9)
    np.testing.assert_allclose(out.current_a, amps(tau), atol=1e-12)
    np.testing.assert_allclose(out.x_m, fk(q), atol=1e-12)
    assert out.current_ma == [round(v * 1000) for v in amps(tau)]


def test_the_damping_acts_on_the_end_effector_velocity():
    """With the joints moving, xdot = J q': F = b (xdot_d - J q')."""
    q, qd = (0.3, 0.5, -0.9), np.array([0.2, -0.4, 0.7])
    ctl = controller(Gains(0.0, 10.0, 0.0), gravity=False)
    out = ctl.step(0.0, q, qd, fk(q), [0, 0, 0])
    v = jacobian(q) @ qd
    np.testing.assert_allclose(out.xdot_m_s, v, atol=1e-12)
    np.testing.assert_allclose(out.force_n, -10.0 * v, atol=1e-12)
    np.testing.assert_allclose(out.tau_nm, jacobian(q).T @ (-10.0 * v), atol=1e-9)


def test_stretched_out_the_arm_carries_98_n_m_at_the_shoulder():
    """q = 0: the arm horizontal along x. Only gravity: 98.1 N m and 24.5 N m, 3.94 A at the
    shoulder (220:1, 98.1 / (0.92 220 0.123)) and 3.28 A at the elbow (66:1); a force along the
    arm (x) gives no torque: the stretched arm is singular (manipulability 0)."""
    ctl = controller(Gains(25.0, 0.0, 0.0))
    out = ctl.step(0.0, [0, 0, 0], [0, 0, 0], [2.4, 0.0, D1], [0, 0, 0])
    np.testing.assert_allclose(out.tau_nm, [0.0, 98.1, 24.525], atol=1e-9)
    np.testing.assert_allclose(out.current_a, [0.0, 3.9405, 3.2838], atol=1e-4)
    assert out.manipulability == pytest.approx(0.0, abs=1e-12)


def test_the_integral_is_backward_euler_in_the_time_passed_in():
    """I[k] = I[k-1] + e[k] dt: two steps 0.1 s apart with the same error give i e 0.1 s;
    a step at the same time again adds nothing; the objective is Int |e|^2 dt the same way."""
    q = (0.2, 0.6, -1.0)
    e = np.array([0.05, 0.02, -0.04])
    ctl = controller(Gains(0.0, 0.0, 40.0), gravity=False)
    ctl.step(1.0, q, [0, 0, 0], fk(q) + e, [0, 0, 0])  # first step: dt = 0
    out = ctl.step(1.1, q, [0, 0, 0], fk(q) + e, [0, 0, 0])
    np.testing.assert_allclose(out.force_n, 40.0 * e * 0.1, atol=1e-12)
    again = ctl.step(1.1, q, [0, 0, 0], fk(q) + e, [0, 0, 0])
    np.testing.assert_allclose(again.force_n, out.force_n, atol=1e-15)
    assert ctl.objective_m2_s == pytest.approx(float(e @ e) * 0.1, rel=1e-12)
    ctl.reset()
    assert ctl.objective_m2_s == 0.0
    np.testing.assert_allclose(ctl.step(2.0, q, [0, 0, 0], fk(q) + e, [0, 0, 0]).force_n, 0.0)


def test_currents_are_clamped_at_the_current_limit_and_the_integral_held():
    """A 1 m error with k = 1000: the shoulder's current clamps at its limit, flagged; while
    clamped the integral does not grow (anti-windup)."""
    q = (0.0, 0.5, -1.0)
    ctl = controller(Gains(1000.0, 0.0, 10.0), limits=(3000, 6000, 5000))
    x_d = fk(q) + [0.0, 0.0, 1.0]
    ctl.step(0.0, q, [0, 0, 0], x_d, [0, 0, 0])
    out = ctl.step(0.5, q, [0, 0, 0], x_d, [0, 0, 0])
    assert out.saturated[1] and out.current_a[1] == pytest.approx(6.0)
    assert out.current_ma[1] == 6000
    assert np.all(np.abs(out.current_a) <= [3.0, 6.0, 5.0])
    np.testing.assert_allclose(out.force_n, 1000.0 * np.array([0.0, 0.0, 1.0]))  # I = 0


def test_friction_feed_forward_only_while_something_acts_on_a_turning_shaft():
    """f h tau_c tanh(N q' / w_f) at the motor (host/csrc/impedance.h): nothing at rest, nothing
    on a turning shaft that nothing acts on (the observer's first step: r = 0), the motor's
    Coulomb friction (35.5 mN m, 0.289 A) on a joint that a push sets turning (the momentum
    observer sees more motion than the drives explain) and on one a hand brakes, nothing on the
    joints that do not turn."""
    q = (0.1, 0.4, -0.8)
    coasting = controller(Gains.teach(), gravity=False, friction_share=1.0)
    first = coasting.step(0.0, q, [0.5, 0, 0], fk(q), [0, 0, 0])
    assert first.external_nm[0] == 0.0
    np.testing.assert_allclose(first.current_a, 0.0, atol=1e-15)
    ctl = controller(Gains.teach(), gravity=False, friction_share=1.0)
    at_rest = ctl.step(0.0, q, [0, 0, 0], fk(q), [0, 0, 0])
    np.testing.assert_allclose(at_rest.current_a, 0.0, atol=1e-15)
    pushed = ctl.step(0.002, q, [0.5, 0, 0], fk(q), [0, 0, 0])
    assert pushed.external_nm[0] > 1.0
    np.testing.assert_allclose(pushed.current_a, [0.289, 0.0, 0.0], atol=1e-4)
    braked = ctl.step(0.004, q, [0.02, 0, 0], fk(q), [0, 0, 0])  # still turning
    assert braked.external_nm[0] < -1.0
    turning = math.tanh(ctl.drives[0].ratio * 0.02 / DEFAULT_FRICTION_SPEED_RAD_S)
    assert braked.current_a[0] == pytest.approx(0.289 * turning, rel=1e-3)


def test_the_feed_forward_is_the_inverse_dynamics_with_the_rotor_inertia():
    """feedforward(): M(q_d) q''_d + C q'_d + G(q_d) + eta N^2 J_motor q''_d along a desired
    joint motion, its rates from the end-effector rates (DLS, equal to J^-1 x' away from a
    singularity), its accelerations by central differences."""
    t = np.arange(0.0, 0.2, 0.002)
    q_d = np.stack([0.3 + 0.5 * t, 0.6 - 0.2 * t ** 2, -1.0 + t], axis=1)
    qd_d = np.stack([0.5 + 0 * t, -0.4 * t, 1.0 + 0 * t], axis=1)
    xd = np.einsum("kij,kj->ki", np.array([jacobian(q) for q in q_d]), qd_d)
    np.testing.assert_allclose(dls_rates(CHAIN, q_d, xd, 1e-6), qd_d, atol=1e-9)
    ctl = controller(Gains.teach())
    tau = feedforward(CHAIN, ctl.drives, q_d, xd, 0.002, lambda_m=1e-6)
    qdd = np.stack([0 * t, -0.4 + 0 * t, 0 * t], axis=1)
    arm = [d.efficiency * d.ratio ** 2 * d.j_motor_kg_m2 for d in ctl.drives]
    want = inverse_dynamics(CHAIN, q_d, qd_d, qdd, armature=arm)
    np.testing.assert_allclose(tau[1:-1], want[1:-1], atol=1e-4)


def test_damped_least_squares_keeps_rates_bounded_at_the_stretched_arm():
    """At q3 = 1e-4 rad the arm is nearly stretched: J^-1 of a radial 0.1 m/s asks thousands of
    rad/s of the elbow, DLS (lambda 0.05 m) a bounded rate."""
    q = np.array([0.0, 0.0, 1e-4])
    radial = np.array([0.1, 0.0, 0.0])
    exact = np.linalg.solve(jacobian(q), radial)
    assert np.max(np.abs(exact)) > 1e3
    assert np.max(np.abs(dls_rates(CHAIN, q, radial))) < 5.0


def test_gravity_current_limits_raise_the_shoulder_above_the_factory_3000_ma():
    """The seed arm's shoulder needs 3.94 A stretched out: with the 1.5 margin its Current
    Limit is 6000 mA (the factory 3000 would not carry the arm); the elbow's 3.28 A: 5000."""
    assert gravity_current_limits_ma(CHAIN, DRIVES) == [3000, 6000, 5000]


@pytest.mark.parametrize("gains", [(-1.0, 3.0, 0.0), (25.0, float("nan"), 0.0),
                                   (25.0, 3.0, float("inf"))])
def test_gains_must_be_finite_and_not_negative(gains):
    with pytest.raises(UsageError, match="must be a finite number >= 0"):
        Gains(*gains)


def test_a_controller_that_cannot_be_made_says_why():
    with pytest.raises(ImpedanceError, match="3 joints but 2 drives"):
        ImpedanceController(CHAIN, [JointDrive.of(DRIVES[0], 3000)] * 2, Gains.teach())
    with pytest.raises(ImpedanceError, match="Current Limit 20000 mA outside"):
        controller(Gains.teach(), limits=(3000, 20000, 3000))
    with pytest.raises(ImpedanceError, match="friction_share"):
        controller(Gains.teach(), friction_share=1.5)
    with pytest.raises(UsageError, match="q needs 3 values"):
        controller(Gains.teach()).step(0.0, [0, 0], [0, 0, 0], [1, 0, 1], [0, 0, 0])
