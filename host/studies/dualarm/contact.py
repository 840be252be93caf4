"""The plate on arm A and the pen of arm B: contact force, the F/T sensor's reading and the
wrenches on both arms, from the arms' joint state. One model for the model-only plant
(plant.py) and for the emulated boards (rig.py).

Contact (seed 002 section III-A-3): a unilateral spring-damper along the plate's normal Z_R,
    f_n = max(0, k d - b dZ_R/dt),   d = z_surface - Z_R > 0 inside the 250 x 250 mm plate,
frictionless (a ball caster): the plate pushes the tool with f_n z_R. The geometry (p_R, J_R,
R_A) is evaluated at `refresh` and used linearly in between,
    p_R(q) = p_R(q_ref) + J_R,p (q - q_ref),   dZ_R/dt = J_R,Z qd,
exact to O(|q - q_ref|^2) ~ 1e-9 m over a few ms of this task.
"""

from __future__ import annotations

import numpy as np

from host.studies.dualarm.arms import DualArmSetup
from host.studies.dualarm.pair import PairKinematics, cross
from host.studies.dualarm.relative import RelativeKinematics, RelativeState


def quantize(x, step):
    """x rounded to whole multiples of step."""
    return np.round(np.asarray(x) / step) * step


class PlateContact:
    """The contact of the tool (arm B's end effector) with the plate on Sigma_R (arm A's)."""

    def __init__(self, setup: DualArmSetup, kinematics: RelativeKinematics | None = None):
        self.setup = setup
        self.plate = setup.plate
        self.rel = RelativeKinematics(setup.pair) if kinematics is None else kinematics

    def refresh(self, q, kin: PairKinematics | None = None) -> RelativeState:
        """Evaluate the geometry at q (12,) (kin: the pair's kinematics there, if computed)."""
        q = np.array(q, dtype=float)
        if kin is None:
            kin = self.setup.pair.kinematics(q.reshape(2, -1))
        st = self.rel.state_of(kin)
        self.q_ref, self.p_ref, self.J, self.kin = q, st.p, st.J, kin
        self.R_A = kin.ee[0, :3, :3]
        return st

    def point(self, q) -> np.ndarray:
        """p_R (Sigma_R), linear about the last refresh."""
        return self.p_ref + self.J[:3] @ (np.asarray(q) - self.q_ref)

    def normal_force(self, q, qd) -> float:
        """f_n (N) at the joint state q, qd."""
        plate = self.plate
        p = self.point(q)
        depth = plate.surface_z_m - p[2]
        if depth <= 0.0 or abs(p[0]) > plate.size_m[0] / 2 or abs(p[1]) > plate.size_m[1] / 2:
            return 0.0
        return max(0.0, plate.stiffness_N_m * depth - plate.damping_N_s_m * (self.J[2] @ qd))

    def sensor(self, q, f_n: float) -> np.ndarray:
        """F/T reading [F, M] in Sigma_R at its origin: the wrench the plate puts on the sensor
        (the tool's push and the plate's weight; the plate's own acceleration, ~0.01 m/s^2 on
        this task, is left out), rounded to the sensor's resolution. Orientation from the last
        refresh (to O(|q - q_ref|) ~ 1e-4 rad: 1e-3 N of weight)."""
        plate, s = self.plate, self.setup
        g_R = self.R_A.T @ s.pair.gravity
        p = self.point(q)
        push = np.array([0.0, 0.0, -f_n])      # the tool's force on the plate
        at = np.array([p[0], p[1], plate.surface_z_m])
        force = push + plate.mass_kg * g_R
        moment = cross(at, push) + cross(plate.com_m, plate.mass_kg * g_R)
        return np.concatenate([quantize(force, s.force_resolution_N),
                               quantize(moment, s.torque_resolution_Nm)])

    def end_effector_wrenches(self, f_n: float) -> np.ndarray:
        """(2, 6): the contact's wrench [F, M] on each arm's end effector, in its base's axes,
        the moment about its end-effector point (what a board's arm plant takes): f_n z_R on the
        tool, the reaction on arm A at the tool point."""
        kin = self.kin
        force_B = f_n * self.R_A[:, 2]
        r = kin.ee[1, :3, 3] - kin.ee[0, :3, 3]
        world = np.array([np.concatenate([-force_B, cross(r, -force_B)]),
                          np.concatenate([force_B, np.zeros(3)])])
        R_base = self.setup.pair.bases[:, :3, :3]
        return np.concatenate([np.einsum("aji,aj->ai", R_base, world[:, :3]),
                               np.einsum("aji,aj->ai", R_base, world[:, 3:])], axis=1)
