"""Two serial arms in one world frame, computed side by side: kinematics, Jacobians and their
time derivatives, mass matrices and bias torques of both arms in one pass of array operations.

Why not motor_models.dynamics: its recursive Newton-Euler loops over the links with a few small
array operations each, ~5 ms for one 6-joint call on this machine, and the 66 s task needs M(q)
and the bias of both arms some 10^4 times. Here every quantity is a prefix or suffix sum over
the links (cumsum), so both arms and all joints go through a fixed number of array operations
(M and bias of both arms in 0.6 ms against 20 ms: benchmarks/bench_dualarm.py).
tests/test_dualarm_kinematics.py checks every function against motor_models.kinematics and
motor_models.dynamics.

All vectors in world components; joint i turns about the unit axis z_i through the point o_i
(z_{i-1}, o_{i-1} in the standard convention, z_i, o_i in Craig's); revolute joints only.
    angular velocity      w_i  = sum_{k<=i} z_k qd_k
    axis rate             dz_i = w_i x z_i
    point velocity        v(p) = w_i x p - u_i,    u_i = sum_{k<=i} qd_k z_k x o_k   (p on link i)
    (qdd = 0)             dw_i = sum_{k<=i} qd_k dz_k
                          a(c_i) = dw_i x c_i + w_i x v(c_i) - du_i,
                          du_i = sum_{k<=i} qd_k (dz_k x o_k + z_k x v(o_k))
    bias (C qd + G)       F_i = m_i (a(c_i) - g),  N_i = I_i dw_i + w_i x I_i w_i
                          tau_i = z_i . (n_i - o_i x f_i),  f_i = sum_{k>=i} F_k,
                          n_i = sum_{k>=i} (c_k x F_k + N_k)   (moments about the world origin)
    mass matrix (CRBA)    composite body j = links j..n-1 turned about joint j at unit rate:
                          F_j = z_j x (S_mc_j - S_m_j o_j),  N_j = S_Io_j z_j - S_mc_j x (z_j x o_j)
                          M_ij = z_i . (N_j - o_i x F_j)   (i <= j),  M_ji = M_ij
                          S_m, S_mc, S_Io: suffix sums of m, m c, I + m (|c|^2 I - c c^T)
    Jacobian at p         J_i = [z_i x (p - o_i); z_i]
                          dJ_i = [dz_i x (p - o_i) + z_i x (dp - v(o_i)); dz_i]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motor_models.kinematics import MODIFIED, SerialChain, _dh_matrices

_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis, through the Levi-Civita symbol (one einsum: 3x faster here
    than np.cross or a stack of components on small arrays)."""
    return np.einsum("ijk,...j,...k->...i", _EPS, a, b)


def _suffix_sum(x: np.ndarray) -> np.ndarray:
    """sum_{k >= i} x_k along the link axis (axis 1)."""
    return np.cumsum(x[:, ::-1], axis=1)[:, ::-1]


@dataclass(frozen=True)
class PairKinematics:
    """Both arms at one q, world frame: link frames (2, n+1, 4, 4), end effectors (2, 4, 4),
    joint axes z and points o (2, n, 3), link centres of mass c (2, n, 3) and inertias about
    them in world axes (2, n, 3, 3)."""

    q: np.ndarray
    frames: np.ndarray
    ee: np.ndarray
    z: np.ndarray
    o: np.ndarray
    c: np.ndarray
    inertia: np.ndarray
    zo: np.ndarray          # z x o, shared by the Jacobians, M and the bias


class ArmPair:
    """Arms A and B (same joint count, same DH convention, revolute) on bases placed in the
    world by `bases` (2, 4, 4); `armature` (2, n) adds each drive's reflected rotor inertia
    N^2 J_m to the diagonal of M; `gravity_m_s2` in world components."""

    def __init__(self, chains: tuple[SerialChain, SerialChain], bases, armature=None,
                 gravity_m_s2=(0.0, 0.0, -9.81)):
        a, b = chains
        if a.n != b.n or a.convention != b.convention:
            raise ValueError(
                f"an arm pair needs arms of one joint count and DH convention, got {a.name} "
                f"({a.n}, {a.convention}) and {b.name} ({b.n}, {b.convention})")
        if any(lk.prismatic for ch in chains for lk in ch.links):
            raise ValueError("an arm pair takes revolute joints only")
        self.chains = chains
        self.n = a.n
        self.modified = a.convention == MODIFIED
        self.bases = np.array(bases, dtype=float).reshape(2, 4, 4)
        dh = np.array([[[lk.a, lk.alpha, lk.d, lk.theta_offset] for lk in ch.links]
                       for ch in chains])
        self._a, self._alpha, self._d, self._offset = (dh[..., k] for k in range(4))
        self._tool = np.stack([ch.tool for ch in chains])
        self.mass = np.array([[lk.mass_kg for lk in ch.links] for ch in chains])
        self._com = np.array([[lk.com_m for lk in ch.links] for ch in chains])
        self._inertia = np.array([[lk.inertia_kg_m2 for lk in ch.links] for ch in chains])
        self.armature = np.zeros((2, self.n)) if armature is None else np.broadcast_to(
            np.asarray(armature, dtype=float), (2, self.n)).copy()
        self.gravity = np.asarray(gravity_m_s2, dtype=float)
        iu = np.triu_indices(self.n, 1)
        self._upper = (iu, (iu[1], iu[0]))
        self._diag = np.arange(self.n)

    def kinematics(self, q) -> PairKinematics:
        """Frames and per-link quantities at q (2, n)."""
        q = np.asarray(q, dtype=float).reshape(2, self.n)
        A = _dh_matrices("modified" if self.modified else "standard", self._a, self._alpha,
                         q + self._offset, self._d)
        frames = np.empty((2, self.n + 1, 4, 4))
        frames[:, 0] = self.bases
        for i in range(self.n):
            frames[:, i + 1] = frames[:, i] @ A[:, i]
        ee = frames[:, -1] @ self._tool
        axes = frames[:, 1:] if self.modified else frames[:, :-1]
        R = frames[:, 1:, :3, :3]
        c = frames[:, 1:, :3, 3] + np.einsum("alij,alj->ali", R, self._com)
        inertia = R @ self._inertia @ np.swapaxes(R, -1, -2)
        z, o = axes[..., :3, 2], axes[..., :3, 3]
        return PairKinematics(q, frames, ee, z, o, c, inertia, cross(z, o))

    def jacobians(self, kin: PairKinematics, point=None) -> np.ndarray:
        """Geometric Jacobians (2, 6, n) of the points `point` (2, 3; default each end effector)
        carried by each arm's last link: rows 0-2 linear, 3-5 angular velocity, world axes."""
        p = kin.ee[:, :3, 3] if point is None else np.asarray(point, dtype=float)
        J = np.empty((2, 6, self.n))
        J[:, :3] = np.swapaxes(cross(kin.z, p[:, None, :] - kin.o), 1, 2)
        J[:, 3:] = np.swapaxes(kin.z, 1, 2)
        return J

    def jacobian_rates(self, kin: PairKinematics, qd) -> np.ndarray:
        """dJ/dt (2, 6, n) of the end-effector Jacobians along qd (2, n)."""
        qd = np.asarray(qd, dtype=float).reshape(2, self.n)
        w = np.cumsum(kin.z * qd[..., None], axis=1)
        dz = cross(w, kin.z)
        u = np.cumsum(qd[..., None] * kin.zo, axis=1)
        v_o = cross(w, kin.o) - u
        p = kin.ee[:, :3, 3]
        J = self.jacobians(kin)
        dp = np.einsum("aij,aj->ai", J[:, :3], qd)
        dJ = np.empty((2, 6, self.n))
        dJ[:, :3] = np.swapaxes(cross(dz, p[:, None, :] - kin.o)
                                + cross(kin.z, dp[:, None, :] - v_o), 1, 2)
        dJ[:, 3:] = np.swapaxes(dz, 1, 2)
        return dJ

    def mass_matrices(self, kin: PairKinematics) -> np.ndarray:
        """M_A(q_A), M_B(q_B) with the armature, (2, n, n)."""
        m, c, z, o = self.mass, kin.c, kin.z, kin.o
        mc = m[..., None] * c
        # I + m (|c|^2 I - c c^T): the link's inertia about the world origin
        c2 = np.einsum("ali,ali->al", c, c)[..., None, None] * np.eye(3)
        I_o = kin.inertia + m[..., None, None] * (c2 - np.einsum("ali,alj->alij", c, c))
        S_m, S_mc, S_Io = _suffix_sum(m), _suffix_sum(mc), _suffix_sum(I_o)
        F, mczo = cross(np.stack([z, S_mc]), np.stack([S_mc - S_m[..., None] * o, kin.zo]))
        N = np.einsum("alij,alj->ali", S_Io, z) - mczo
        # M_ij = z_i . N_j - z_i . (o_i x F_j) = z_i . N_j - (z_i x o_i) . F_j
        P = np.einsum("aik,ajk->aij", z, N) - np.einsum("aik,ajk->aij", kin.zo, F)
        upper, lower = self._upper
        P[:, lower[0], lower[1]] = P[:, upper[0], upper[1]]
        P[:, self._diag, self._diag] += self.armature
        return P

    def bias(self, kin: PairKinematics, qd) -> np.ndarray:
        """C(q, qd) qd + G(q) of both arms (2, n): the joint torques at qdd = 0."""
        qd = np.asarray(qd, dtype=float).reshape(2, self.n)[..., None]
        z, o, c = kin.z, kin.o, kin.c
        w = np.cumsum(z * qd, axis=1)
        dz, wo, wc = cross(w, np.stack([z, o, c]))
        u = np.cumsum(qd * kin.zo, axis=1)
        dw = np.cumsum(dz * qd, axis=1)
        dzo, zvo, dwc, wvc = cross(np.stack([dz, z, dw, w]), np.stack([o, wo - u, c, wc - u]))
        a_c = dwc + wvc - np.cumsum(qd * (dzo + zvo), axis=1)
        F = self.mass[..., None] * (a_c - self.gravity)
        Iw, Idw = np.einsum("alij,salj->sali", kin.inertia, np.stack([w, dw]))
        cF, wIw = cross(np.stack([c, w]), np.stack([F, Iw]))
        f = _suffix_sum(F)
        n = _suffix_sum(cF + Idw + wIw)
        # tau_i = z_i . (n_i - o_i x f_i) = z_i . n_i - (z_i x o_i) . f_i
        return np.einsum("ali,ali->al", z, n) - np.einsum("ali,ali->al", kin.zo, f)
