"""Relative impedance control with time-delay estimation and ideal-velocity feedback, seed 002
eq. 4-12, for the dual arm as one 12-joint manipulator (section II, III-C).

Every control period L (2 ms on the paper's system), from the joint angles q (encoders) and the
F/T reading alone:
    qd = (q_k - q_{k-1}) / L,   qdd = (qd_k - qd_{k-1}) / L        (numerical differentiation)
    h_hat = tau_{k-1} - M_bar qdd                                   (eq. 8: TDE)
    e = x_Rd - x_R,  de = dx_Rd - J_R qd                              (position; rotation vector)
    a_imp = ddx_Rd + M_Rd^-1 [B_Rd de + K_Rd e + f_R]               (eq. 10, first brace)
    dx_ideal = dx_ideal + L a_imp                                     (eq. 11)
    v_d = a_imp + Gamma (dx_ideal - J_R qd)                           (eq. 10)
    tau = h_hat + M_bar J_R^+ (v_d - dJ_R qd)                         (eq. 9 / 12, eq. 4, nu = 0)
    dJ_R = (J_R,k - J_R,k-1) / L     (section III-C; analytic_jdot=True: relative.py's closed form)
J_R^+ = J_R^T (J_R J_R^T)^-1, the minimum-norm inverse. f_R is the wrench the plate exerts on the
tool, at the tool point, in Sigma_R (the sign eq. 6 needs: in contact e_Z < 0 and f_R,Z > 0);
the sensor, on arm A, reads the reaction with the plate's weight, which `payload` removes.

Corrections to the printed equations (all implemented in their intended form):
  eq. 4, 9    J_R'' (second derivative) printed for dJ_R/dt
  eq. 8, 14   M (and t - l) printed for M_bar (and t - L)
  eq. 10      B_Rd and the bracket lost: M_Rd^-1 [B_Rd (dx_Rd - dx_R) + K_Rd e + f_R]
  eq. 11      B_Rd (dx - dx) printed for B_Rd (dx_Rd - dx_R)
  eq. 12      J_R qd printed for dJ_R qd
  eq. 17      "- f_R" printed; with f_R as in eq. 6 the impedance error is
              |M_Rd de' + B_Rd de + K_Rd e + f_R|
  III-C       Gamma printed with five entries for a 6 x 6 matrix: diag(50, ..., 50), six
The controller never touches the plant: it owns a kinematic model (RelativeKinematics) and takes
time, q and the sensor reading per step, so the same object can run against boards over a wire.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from host.studies.dualarm.pair import cross
from host.studies.dualarm.relative import RelativeKinematics, rotation_vector, rpy
from host.studies.dualarm.task import Reference

# seed 002 section III-C (kg m^2): the first six for arm A (AC2), the rest for arm B (AT2)
M_BAR = (6.62, 5.15, 1.90, 0.84, 0.17, 0.14, 0.99, 0.97, 0.45, 0.32, 0.05, 0.02)
GAMMA = (50.0,) * 6
PERIOD_S = 0.002


def time_delay_estimate(tau_prev, qdd_prev, m_bar) -> np.ndarray:
    """h_hat(t) = tau(t - L) - M_bar qdd(t - L) (eq. 8): the rest of the dynamics of eq. 7 as it
    was one period ago."""
    return np.asarray(tau_prev) - np.asarray(m_bar) * np.asarray(qdd_prev)


@dataclass(frozen=True)
class Impedance:
    """Desired relative impedance (diagonals of M_Rd, B_Rd, K_Rd; X, Y, Z, alpha, beta, gamma)."""

    M: tuple[float, ...]
    B: tuple[float, ...]
    K: tuple[float, ...]

    @property
    def damping_ratio(self) -> np.ndarray:
        return np.asarray(self.B) / (2.0 * np.sqrt(np.asarray(self.K) * np.asarray(self.M)))


def table_ii(b_z: float, k_z: float) -> Impedance:
    return Impedance((10.0,) * 6, (200.0, 200.0, b_z, 200.0, 200.0, 200.0),
                     (1000.0, 1000.0, k_z, 1000.0, 1000.0, 1000.0))


# seed 002 Table II
IMPEDANCE_SETS = {1: table_ii(620.0, 600.0), 2: table_ii(700.0, 500.0), 3: table_ii(760.0, 400.0)}


@dataclass(frozen=True)
class Payload:
    """What hangs on the sensor beyond the contact: mass and centre of mass in Sigma_R."""

    mass_kg: float
    com_m: tuple[float, float, float]


@dataclass(frozen=True)
class StepLog:
    """One step's measured quantities (for records and plots)."""

    p: np.ndarray          # X_R, Y_R, Z_R from the encoders
    rpy: np.ndarray        # alpha_R, beta_R, gamma_R
    e: np.ndarray          # x_Rd - x_R (position, rotation vector)
    f_R: np.ndarray        # wrench on the tool, Sigma_R, at the tool point
    h_hat: np.ndarray      # TDE estimate (eq. 8)
    J: np.ndarray          # J_R at q
    ref: Reference         # the desired motion at this step


class RelativeImpedanceController:
    """step(t, q, sensor) -> tau (N m, 12 joints). `reference(t)` gives the desired relative
    motion; `gravity_m_s2` (world) and `payload` compensate the sensor for the plate's weight;
    `tau_max_Nm` is the drives' range (commands are clipped to it, and the clipped value is the
    tau_{k-1} of the next TDE)."""

    def __init__(self, kinematics: RelativeKinematics, reference: Callable[[float], Reference],
                 impedance: Impedance, *, m_bar=M_BAR, gamma=GAMMA, tau_max_Nm=None,
                 payload: Payload | None = None, gravity_m_s2=(0.0, 0.0, -9.81),
                 analytic_jdot: bool = False):
        self.kin = kinematics
        self.reference = reference
        self.impedance = impedance
        self.m_bar = np.asarray(m_bar, dtype=float)
        if self.m_bar.shape != (kinematics.n,) or np.any(self.m_bar <= 0):
            raise ValueError(f"M_bar must hold {kinematics.n} positive inertias")
        self.gamma = np.asarray(gamma, dtype=float)
        self.tau_max = None if tau_max_Nm is None else np.asarray(tau_max_Nm, dtype=float)
        self.payload = payload
        self.gravity = np.asarray(gravity_m_s2, dtype=float)
        self.analytic_jdot = analytic_jdot
        self._M = np.asarray(impedance.M, dtype=float)
        self._B = np.asarray(impedance.B, dtype=float)
        self._K = np.asarray(impedance.K, dtype=float)
        self.last: StepLog | None = None
        self._t = None

    def reset(self, t: float, q, tau0=None) -> None:
        """Start at rest at time t with the arms at q; tau0 the torques already applied."""
        self._t = float(t)
        self._q = np.array(q, dtype=float)
        self._qd = np.zeros_like(self._q)
        self._tau = np.zeros_like(self._q) if tau0 is None else np.array(tau0, dtype=float)
        self._x_ideal = np.zeros(6)
        self._J = None

    def tool_wrench(self, sensor, st) -> np.ndarray:
        """f_R from a sensor reading: the plate's weight removed, the reaction taken, the moment
        moved from the sensor's origin to the tool point."""
        force, moment = np.array(sensor[:3], dtype=float), np.array(sensor[3:], dtype=float)
        if self.payload is not None:
            weight = self.payload.mass_kg * (st.kin.ee[0, :3, :3].T @ self.gravity)
            force -= weight
            moment -= cross(np.asarray(self.payload.com_m), weight)
        return np.concatenate([-force, -moment + cross(st.p, force)])

    def step(self, t: float, q, sensor) -> np.ndarray:
        """Joint torques for the next period from the time t (s), the encoders' q (rad, 12) and
        the F/T reading [F, M] (Sigma_R); L is t minus the previous step's time."""
        if self._t is None:
            raise RuntimeError("call reset(t, q) before the first step")
        dt = float(t) - self._t
        if not dt > 0:
            raise ValueError(f"control time must advance (t = {t:g} s after {self._t:g} s)")
        q = np.asarray(q, dtype=float)
        qd = (q - self._q) / dt
        qdd = (qd - self._qd) / dt
        st = self.kin.state(q, qd if self.analytic_jdot else None)
        J = st.J
        if self.analytic_jdot:
            dJ = st.dJ
        else:
            dJ = np.zeros_like(J) if self._J is None else (J - self._J) / dt
        ref = self.reference(t)
        e = np.concatenate([ref.p - st.p, rotation_vector(ref.R @ st.R.T)])
        xd = st.J @ qd
        f_R = self.tool_wrench(sensor, st)
        a_imp = ref.a + (self._B * (ref.v - xd) + self._K * e + f_R) / self._M   # eq. 10 / 11
        self._x_ideal = self._x_ideal + dt * a_imp                                # eq. 11
        v_d = a_imp + self.gamma * (self._x_ideal - xd)                           # eq. 10
        qdd_star = J.T @ np.linalg.solve(J @ J.T, v_d - dJ @ qd)                 # eq. 4
        h_hat = time_delay_estimate(self._tau, qdd, self.m_bar)                   # eq. 8
        tau = h_hat + self.m_bar * qdd_star                                       # eq. 12
        if self.tau_max is not None:
            tau = np.clip(tau, -self.tau_max, self.tau_max)
        self.last = StepLog(st.p, rpy(st.R), e, f_R, h_hat, J, ref)
        self._t, self._q, self._qd, self._tau, self._J = float(t), q, qd, tau, J
        return tau
