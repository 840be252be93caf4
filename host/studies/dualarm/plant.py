"""The dual-arm plant of seed 002 eq. 5, model only: both arms' rigid-body dynamics, joint
friction, torque-source drives behind a DAC, encoders, the plate's contact and the F/T sensor.

    M(q) qdd + c(q, qd) + g(q) + f(qd) = tau + J_R^T f_T                       (eq. 5)
f_T = [0, 0, f_n, 0, 0, 0]: the plate pushes the tool along its normal Z_R (a frictionless ball
caster), f_n = max(0, k d - b dZ_R/dt) for the penetration d = z_surface - Z_R > 0 inside the
plate (unilateral spring-damper); J_R^T f_T puts f_T on arm B and its reaction on arm A.

Friction at each joint: viscous b qd plus a Coulomb / stiction / Stribeck part
    F(qd) = F_c + (F_s - F_c) exp(-(qd / v_s)^2)
that opposes sliding; a joint at rest (or one whose rate would change sign within the step) is
held by whatever torque up to F_s keeps it there, found from the coupled equations (below).

Step h, tau held (zero-order hold over the control period, after the DAC's 12-bit rounding):
    (M / h + diag(b)) qd1 = M qd0 / h + tau - bias + J_R^T f_T + f_fric,   q1 = q0 + h qd1
(semi-implicit Euler, implicit in the viscous term). Held joints j: qd1_j = 0 and their friction
torques lambda solve A^-1_SS lambda = -(A^-1 r)_S; a joint whose |lambda| exceeds F_s breaks away
(friction F_s sign(lambda)) and the solve repeats. M(q), the bias c + g and the contact geometry
(Z_R, J_R) are evaluated every `refresh_steps` steps (as sim_device/csrc/arm.c does for M(q)):
in between the contact uses Z_R + J_R (q - q_ref), exact to O(|q - q_ref|^2) ~ 1e-9 m here.
"""

from __future__ import annotations

import numpy as np

from host.studies.dualarm.arms import DualArmSetup
from host.studies.dualarm.contact import PlateContact, quantize


class DualArmPlant:
    """Both arms from q0 (12,) at rest; `step_s` the integration step, `refresh_steps` how often
    M(q), bias and contact geometry are evaluated. Time in s, angles in rad, torques in N m."""

    def __init__(self, setup: DualArmSetup, q0, step_s: float = 0.5e-3, refresh_steps: int = 8):
        if not step_s > 0 or refresh_steps < 1:
            raise ValueError("plant step must be positive and refresh_steps at least 1")
        self.setup = setup
        self.contact = PlateContact(setup)
        self.h = float(step_s)
        self.refresh_steps = int(refresh_steps)
        self.t = 0.0
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.tau = np.zeros_like(self.q)
        self.contact_N = 0.0
        self._steps = 0
        self._dac_Nm = setup.torque_per_volt * setup.dac_range_V / 2 ** (setup.dac_bits - 1)
        self._refresh()

    # ---- inputs -------------------------------------------------------------------------
    def apply(self, tau_cmd) -> np.ndarray:
        """The drives' torques for a command: clipped to +-10 V and rounded by the DAC."""
        tau = np.clip(np.asarray(tau_cmd, dtype=float), -self.setup.tau_max_Nm,
                      self.setup.tau_max_Nm)
        self.tau = quantize(tau, self._dac_Nm)
        self._hold()
        return self.tau

    def advance(self, duration_s: float) -> None:
        """Integrate for duration_s with the applied torques held."""
        for _ in range(max(1, int(round(duration_s / self.h)))):
            self._step()
            self._steps += 1
            self.t += self.h
            if self._steps % self.refresh_steps == 0:
                self._refresh()

    # ---- outputs ------------------------------------------------------------------------
    def encoders(self) -> np.ndarray:
        """Joint angles as the encoders count them (floor to whole counts)."""
        e = self.setup.encoder_rad
        return np.floor(self.q / e) * e

    def relative_twist(self) -> np.ndarray:
        """The true relative twist J_R qd (Sigma_R), J_R from the last refresh."""
        return self.contact.J @ self.qd

    def sensor(self) -> np.ndarray:
        """F/T reading [F, M] in Sigma_R at its origin (contact.PlateContact.sensor)."""
        return self.contact.sensor(self.q, self.contact_N)

    def h_true(self, qdd, m_bar) -> np.ndarray:
        """h(q, qd, qdd) of eq. 7 at the present state: tau - M_bar qdd for the qdd given, i.e.
        (M - M_bar) qdd + c + g + f + tau_e with the friction a sliding joint would have."""
        kin = self.setup.pair.kinematics(self.q.reshape(2, -1))
        M = self.setup.pair.mass_matrices(kin)
        bias = self.setup.pair.bias(kin, self.qd.reshape(2, -1)).ravel()
        Mq = np.concatenate([M[0] @ qdd[:6], M[1] @ qdd[6:]])
        return Mq - np.asarray(m_bar) * qdd + bias + self.friction_sliding(self.qd)

    def friction_sliding(self, qd) -> np.ndarray:
        """f(qd) for moving joints: viscous + Stribeck curve, opposing qd."""
        s = self.setup
        level = s.coulomb_Nm + (s.stiction_Nm - s.coulomb_Nm) * np.exp(-(qd / s.stribeck_rad_s)
                                                                        ** 2)
        return s.viscous_Nm_s_rad * qd + level * np.sign(qd)

    # ---- internals ----------------------------------------------------------------------
    def _refresh(self) -> None:
        pair, n = self.setup.pair, self.setup.pair.n
        kin = pair.kinematics(self.q.reshape(2, -1))
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n], M[n:, n:] = pair.mass_matrices(kin)
        A_inv = np.linalg.inv(M / self.h + np.diag(self.setup.viscous_Nm_s_rad))
        st = self.contact.refresh(self.q, kin)
        self._A_inv = A_inv
        self._held_cache = {}
        self._P = A_inv @ M / self.h                  # qd1 = P qd0 + A^-1 (forces)
        self._bias = pair.bias(kin, self.qd.reshape(2, -1)).ravel()
        self._g_contact = A_inv @ st.J[2]             # A^-1 J_R,Z^T per newton of f_n
        self._hold()

    def _hold(self) -> None:
        """A^-1 (tau - bias), constant while tau and the refresh hold."""
        self._u = self._A_inv @ (self.tau - self._bias)

    def _step(self) -> None:
        s, v, A_inv = self.setup, self.qd, self._A_inv
        self.contact_N = self.contact.normal_force(self.q, v)
        base = self._P @ v + self._u + self.contact_N * self._g_contact
        held = v == 0.0
        level = s.coulomb_Nm + (s.stiction_Nm - s.coulomb_Nm) * np.exp(-(v / s.stribeck_rad_s)
                                                                        ** 2)
        f = np.where(held, 0.0, -level * np.sign(v))
        v1 = base + A_inv @ f
        crossing = ~held & (np.sign(v1) != np.sign(v))
        if crossing.any() or held.any():
            held |= crossing
            f[crossing] = 0.0
            v1 = self._stick(base, f, held)
        self.q = self.q + self.h * v1
        self.qd = v1

    def _held(self, held) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(S, (A^-1_SS)^-1, A^-1_:S) for the held set S: a set stays the same over many steps,
        and A^-1 over a refresh, so each set's inverse is formed once per refresh."""
        key = held.tobytes()
        entry = self._held_cache.get(key)
        if entry is None:
            S = np.flatnonzero(held)
            entry = (S, np.linalg.inv(self._A_inv[np.ix_(S, S)]), self._A_inv[:, S])
            self._held_cache[key] = entry
        return entry

    def _stick(self, base, f, held) -> np.ndarray:
        """qd1 with the joints in `held` stopped by friction up to F_s; those that need more break
        away (module docstring)."""
        A_inv, fs = self._A_inv, self.setup.stiction_Nm
        while True:  # each pass stops or frees at least one joint
            free = base + A_inv @ f
            if not held.any():
                return free
            S, inv_SS, A_S = self._held(held)
            lam = -(inv_SS @ free[S])
            slip = np.abs(lam) > fs[S]
            if not slip.any():
                v1 = free + A_S @ lam
                v1[S] = 0.0
                return v1
            go = S[slip]
            f[go] = fs[go] * np.sign(lam[slip])
            held[go] = False
