"""Relative kinematics of a dual arm (seed 002 section II-A, eq. 1-3, with the relative Jacobian of
its ref. [2], Lewis): the tool frame Sigma_T (arm B's end effector) seen from the relative
reference frame Sigma_R (arm A's end effector), both arms treated as one 12-joint manipulator.

With world poses (R_A, p_A) of Sigma_R and (R_B, p_B) of Sigma_T and r = p_B - p_A:
    p_R = R_A^T r,   R_R = R_A^T R_B                                  (relative pose, in Sigma_R)
    dp_R/dt = R_A^T (v_B - v_A - w_A x r),   w_R = R_A^T (w_B - w_A)
so, with J_A, J_B the arms' geometric Jacobians (world axes, each at its own end effector),
    J_R = Omega [ -Psi J_A , J_B ],   Omega = diag(R_A^T, R_A^T),   Psi = [[I, -[r x]], [0, I]]
(the [r x] term moves arm A's end-effector velocity to the point p_B, Omega rotates into
Sigma_R). Eq. 3's [-J_A J_B] is the special case r = 0, R_A = I (inertial-frame expression).
Its derivative along qd, with W = diag([w_A x], [w_A x]) and dPsi = [[0, -[dr x]], [0, 0]]:
    dJ_R/dt = Omega ( [ -dPsi J_A - Psi dJ_A , dJ_B ] - W [ -Psi J_A , J_B ] )
because d(R_A^T)/dt = -R_A^T [w_A x]. Rows 0-2 of J_R qd are dp_R/dt, rows 3-5 the angular
velocity of Sigma_T relative to Sigma_R, both in Sigma_R components.

Orientation as the paper states it: roll-pitch-yaw [alpha, beta, gamma] ("Euler angle system II"),
R = Rz(gamma) Ry(beta) Rx(alpha); the writing task holds [pi, 0, 0].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from host.studies.dualarm.pair import ArmPair, PairKinematics


def skew(v) -> np.ndarray:
    """[v x], so that skew(v) @ b = v x b."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rpy(R: np.ndarray) -> np.ndarray:
    """[alpha, beta, gamma] of R = Rz(gamma) Ry(beta) Rx(alpha); alpha in (-pi, pi]."""
    beta = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    return np.array([np.arctan2(R[2, 1], R[2, 2]), beta, np.arctan2(R[1, 0], R[0, 0])])


def rpy_matrix(angles) -> np.ndarray:
    """Rz(gamma) Ry(beta) Rx(alpha)."""
    a, b, g = angles
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    return np.array([[cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa],
                     [sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa],
                     [-sb, cb * sa, cb * ca]])


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """log(R) as axis * angle, for angles below pi - 1e-6 (the controller's orientation error
    R_d R^T stays within a degree of I here; motor_models.kinematics.rotation_error is the
    general form, 10x slower on one matrix)."""
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * np.sqrt(v @ v)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    angle = np.arctan2(s, c)
    return v * (0.5 if s < 1e-12 else angle / (2.0 * s))


def relative_pose(T_A: np.ndarray, T_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p_R, R_R): Sigma_T's origin and axes in Sigma_R."""
    R_At = T_A[:3, :3].T
    return R_At @ (T_B[:3, 3] - T_A[:3, 3]), R_At @ T_B[:3, :3]


def _psi(r) -> np.ndarray:
    psi = np.eye(6)
    psi[:3, 3:] = -skew(r)
    return psi


def relative_jacobian(T_A, T_B, J_A, J_B) -> np.ndarray:
    """J_R (6, n_A + n_B) in Sigma_R (module docstring)."""
    R_At = T_A[:3, :3].T
    X = np.hstack([-_psi(T_B[:3, 3] - T_A[:3, 3]) @ J_A, J_B])
    return np.vstack([R_At @ X[:3], R_At @ X[3:]])


def relative_jacobian_rate(T_A, T_B, J_A, J_B, dJ_A, dJ_B, qd) -> np.ndarray:
    """dJ_R/dt along qd = [qd_A, qd_B] (module docstring)."""
    n_A = J_A.shape[1]
    twist_A, twist_B = J_A @ qd[:n_A], J_B @ qd[n_A:]
    psi = _psi(T_B[:3, 3] - T_A[:3, 3])
    dpsi = np.zeros((6, 6))
    dpsi[:3, 3:] = -skew(twist_B[:3] - twist_A[:3])
    X = np.hstack([-psi @ J_A, J_B])
    dX = np.hstack([-dpsi @ J_A - psi @ dJ_A, dJ_B])
    Wa = skew(twist_A[3:])
    Y = dX - np.vstack([Wa @ X[:3], Wa @ X[3:]])
    R_At = T_A[:3, :3].T
    return np.vstack([R_At @ Y[:3], R_At @ Y[3:]])


def manipulability(J_R: np.ndarray) -> float:
    """Yoshikawa's measure sqrt(det(J_R J_R^T)) (seed 002 section III-D: 3.733 .. 4.456)."""
    return float(np.sqrt(max(np.linalg.det(J_R @ J_R.T), 0.0)))


@dataclass(frozen=True)
class RelativeState:
    """Relative pose, Jacobian (and, when asked, its rate) of a dual arm at one instant."""

    kin: PairKinematics
    p: np.ndarray
    R: np.ndarray
    J: np.ndarray
    dJ: np.ndarray | None = None


class RelativeKinematics:
    """Sigma_T relative to Sigma_R for an ArmPair (arm 0 = A, reference; arm 1 = B, tool)."""

    def __init__(self, pair: ArmPair):
        self.pair = pair
        self.n = 2 * pair.n

    def state(self, q, qd=None) -> RelativeState:
        """At q (12,): pose and J_R; with qd also dJ_R/dt."""
        return self.state_of(self.pair.kinematics(np.asarray(q, dtype=float).reshape(2, -1)), qd)

    def state_of(self, kin: PairKinematics, qd=None) -> RelativeState:
        """As state(), from the pair's kinematics already computed at q."""
        T_A, T_B = kin.ee
        J = self.pair.jacobians(kin)
        p, R = relative_pose(T_A, T_B)
        J_R = relative_jacobian(T_A, T_B, J[0], J[1])
        dJ_R = None
        if qd is not None:
            qd = np.asarray(qd, dtype=float)
            dJ = self.pair.jacobian_rates(kin, qd.reshape(2, -1))
            dJ_R = relative_jacobian_rate(T_A, T_B, J[0], J[1], dJ[0], dJ[1], qd)
        return RelativeState(kin, p, R, J_R, dJ_R)
