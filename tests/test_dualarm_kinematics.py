"""Seed 002 dual arm: the side-by-side arm pair against motor_models, and the relative Jacobian
and its derivative against finite differences of the relative pose."""

from dataclasses import replace

import numpy as np
import pytest

from host.studies.dualarm.arms import load_setup
from host.studies.dualarm.pair import ArmPair
from host.studies.dualarm.relative import (
    RelativeKinematics,
    manipulability,
    relative_jacobian,
    relative_pose,
    rotation_vector,
    rpy,
    rpy_matrix,
)
from motor_models.dynamics import inverse_dynamics, mass_matrix
from motor_models.robot import load_arm


def _random_inertias(chain, rng):
    links = []
    for lk in chain.links:
        A = rng.normal(size=(3, 3))
        links.append(replace(lk, mass_kg=rng.uniform(0.5, 5.0),
                             com_m=tuple(rng.normal(size=3) * 0.1),
                             inertia_kg_m2=tuple(map(tuple, 0.05 * A @ A.T))))
    return replace(chain, links=tuple(links))


@pytest.fixture(scope="module")
def chains():
    rng = np.random.default_rng(7)
    return tuple(_random_inertias(load_arm(name), rng) for name in ("faraman-ac2", "faraman-at2"))


def test_pair_matches_motor_models_dynamics(chains):
    """M(q), C qd + G and the Jacobians of both arms at once equal motor_models' per arm."""
    pair = ArmPair(chains, np.stack([np.eye(4)] * 2))
    rng = np.random.default_rng(1)
    for _ in range(3):
        q, qd = rng.uniform(-2, 2, (2, 6)), rng.normal(size=(2, 6))
        kin = pair.kinematics(q)
        M, bias, J = pair.mass_matrices(kin), pair.bias(kin, qd), pair.jacobians(kin)
        for i, chain in enumerate(chains):
            np.testing.assert_allclose(M[i], mass_matrix(chain, q[i]), atol=1e-10)
            np.testing.assert_allclose(bias[i], inverse_dynamics(chain, q[i], qd[i], np.zeros(6)),
                                       atol=1e-9)
            np.testing.assert_allclose(J[i], chain.jacobian(q[i]), atol=1e-12)


def test_pair_jacobian_rate_is_the_derivative_of_the_jacobian(chains):
    pair = ArmPair(chains, load_setup().pair.bases)
    rng = np.random.default_rng(2)
    q, qd = rng.uniform(-2, 2, (2, 6)), rng.normal(size=(2, 6))
    eps = 1e-6
    fd = (pair.jacobians(pair.kinematics(q + eps * qd))
          - pair.jacobians(pair.kinematics(q - eps * qd))) / (2 * eps)
    np.testing.assert_allclose(pair.jacobian_rates(pair.kinematics(q), qd), fd, atol=1e-7)


@pytest.fixture(scope="module")
def rel():
    return RelativeKinematics(load_setup().pair)


def _pose(rel, q):
    st = rel.state(q)
    return st.p, st.R


def test_relative_jacobian_against_the_relative_pose(rel):
    """J_R qd is the rate of Sigma_T's origin in Sigma_R and the angular velocity of Sigma_T
    relative to Sigma_R (Sigma_R components): central differences of the pose along qd."""
    rng = np.random.default_rng(3)
    for _ in range(4):
        q, qd = rng.uniform(-2, 2, 12), rng.normal(size=12)
        eps = 1e-6
        (p1, R1), (p0, R0) = _pose(rel, q + eps * qd), _pose(rel, q - eps * qd)
        twist = rel.state(q).J @ qd
        np.testing.assert_allclose(twist[:3], (p1 - p0) / (2 * eps), atol=1e-7)
        np.testing.assert_allclose(twist[3:], rotation_vector(R1 @ R0.T) / (2 * eps), atol=1e-7)


def test_relative_jacobian_is_not_the_inertial_form(rel):
    """[-J_A J_B] (eq. 3) misses the rotation into Sigma_R and arm A's [r x] term: away from
    R_A = I and r = 0 it gives another twist; at R_A = I, r = 0 Lewis' form reduces to it."""
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-2, 2, 12), rng.normal(size=12)
    st = rel.state(q)
    J = rel.pair.jacobians(st.kin)
    inertial = np.hstack([-J[0], J[1]])
    assert np.linalg.norm((st.J - inertial) @ qd) > 0.1 * np.linalg.norm(st.J @ qd)
    same = relative_jacobian(np.eye(4), np.eye(4), J[0], J[1])
    np.testing.assert_allclose(same, inertial, atol=1e-15)


def test_relative_jacobian_rate_against_finite_differences(rel):
    """dJ_R/dt along qd: against central differences of J_R, and dJ_R qd against the second
    difference of the relative position along the straight joint path q + s qd."""
    rng = np.random.default_rng(5)
    q, qd = rng.uniform(-2, 2, 12), rng.normal(size=12)
    eps = 1e-5
    dJ = rel.state(q, qd).dJ
    fd = (rel.state(q + eps * qd).J - rel.state(q - eps * qd).J) / (2 * eps)
    np.testing.assert_allclose(dJ, fd, atol=1e-6)
    p1, p0, pm = (_pose(rel, q + s * qd)[0] for s in (eps, 0.0, -eps))
    np.testing.assert_allclose((dJ @ qd)[:3], (p1 - 2 * p0 + pm) / eps**2, atol=1e-3)


def test_manipulability_is_the_product_of_singular_values(rel):
    J = rel.state(np.random.default_rng(6).uniform(-2, 2, 12)).J
    assert manipulability(J) == pytest.approx(np.prod(np.linalg.svd(J, compute_uv=False)))
    lost = J.copy()
    lost[2] = 0.0                        # no joint moves Z_R: a singular relative Jacobian
    assert manipulability(lost) == 0.0


def test_relative_pose_and_rpy():
    """Sigma_T in Sigma_R, and the roll-pitch-yaw round trip (the task's [pi, 0, 0] too)."""
    T_A, T_B = np.eye(4), np.eye(4)
    T_A[:3, :3], T_A[:3, 3] = rpy_matrix((0.3, -0.2, 1.0)), (0.5, 0.1, 0.2)
    T_B[:3, :3], T_B[:3, 3] = rpy_matrix((0.1, 0.4, -0.5)), (0.9, -0.1, 0.4)
    p, R = relative_pose(T_A, T_B)
    np.testing.assert_allclose(T_A[:3, :3] @ p + T_A[:3, 3], T_B[:3, 3], atol=1e-15)
    np.testing.assert_allclose(T_A[:3, :3] @ R, T_B[:3, :3], atol=1e-15)
    for angles in ((np.pi, 0.0, 0.0), (0.3, -0.4, 2.0)):
        np.testing.assert_allclose(rpy(rpy_matrix(angles)), angles, atol=1e-12)
