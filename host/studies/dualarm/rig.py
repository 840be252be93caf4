"""The emulated rig of the over-the-wire run: two virtual 6-axis boards (sim_device), each
carrying one arm, and the plate between them. This is the test bench, the world the host's
controller meets through the wire (wire.py); nothing of it is the host's.

    rig = DualArmRig(setup, q0)
    port = rig.port(0)          # write(bytes), read() -> bytes, step(s): a LockstepTransport's
    rig.sensor()                # the F/T reading (the sensor is not on the boards)

Why the boards carry the arms: the house's picture of an emulated board is firmware + motor +
gearbox + arm joint (+ gravity, coupling) in sim_device (docs/virtual-board.md), and the board's
arm plant (csrc/arm.h) is that picture in C: each board's firmware runs the current loops
(Operating Mode 0) on its six motors, the motors drive the arm's coupled rigid-body dynamics, the
encoders count the motor shafts. What couples the two boards is the environment, the plate's
contact (contact.py), applied to each arm's end effector as a wrench (Board.
set_end_effector_wrench) every COUPLING_S from the boards' joint states.

The drives as torque sources (seed 002 section III-A: servo amplifiers in torque mode, tau =
k_v V at the joint): a DC motor per joint behind its Table I gear ratio N, driven by the
firmware's current loop, with
    Kt = k_v / (N * AMP_A_PER_V),   Ke = Kt (SI),   efficiency 1,
so a Goal Current of i mA is the torque k_v V of a command V = i / AMP_A_PER_V / 1000 volts; the
+-10 V range is +-10 A, the Current Limit. The winding (R, L, supply) is assumed: L/R = 0.1 ms,
half the boards' 5 kHz tick (CONTROL_HZ), which the current PI's zero cancels by the design rule
of docs/current-mode.md; the loop then settles in about two ticks. At 1 or 2 kHz the TDE loop
chatters over the wire (docs/dualarm.md, the sweep). Rotor inertia, viscous and Coulomb friction
are the study's (arms.toml), moved to the motor shaft (b / N^2, F_c / N); the board's plant has no
stiction above Coulomb nor a Stribeck curve (csrc/arm.h: a held shaft breaks away at F_c).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from host.studies.dualarm.arms import DualArmSetup
from host.studies.dualarm.contact import PlateContact
from motor_models.dc_motor import DCMotor, Drive, Encoder, Gearbox

AMP_A_PER_V = 1.0          # the drives' current per command volt: +-10 V is +-10 A
WINDING_R_OHM = 2.0        # assumed: 20 V at 10 A, back-EMF below 20 V on this task
WINDING_L_H = 0.2e-3       # assumed: L/R = 0.1 ms
SUPPLY_V = 48.0
CONTROL_HZ = 5000.0        # the firmware's control tick, its current loop (docs/dualarm.md: why)
COUPLING_S = 0.5e-3        # the contact wrench is updated at this period (the plant's step)
REFRESH_EVERY = 8          # contact geometry evaluated every 8 couplings (4 ms, as plant.py)


def joint_drives(setup: DualArmSetup) -> list[Drive]:
    """The 12 joints' drives (module docstring): arm A's then arm B's."""
    n = setup.pair.n
    drives = []
    for j in range(2 * n):
        N = float(setup.gear_ratio[j])
        kt = setup.torque_per_volt[j] / (N * AMP_A_PER_V)
        motor = DCMotor(
            name=f"{'AB'[j // n]}{j % n + 1} torque-source equivalent", R_ohm=WINDING_R_OHM,
            L_H=WINDING_L_H, Kt_Nm_per_A=kt, Ke_V_s_per_rad=kt,
            J_kg_m2=setup.pair.armature[j // n, j % n] / N**2,
            b_Nm_s_per_rad=setup.viscous_Nm_s_rad[j] / N**2, tau_c_Nm=setup.coulomb_Nm[j] / N,
            V_supply_V=SUPPLY_V, source="seed 002 section III-A (k_v, N); winding assumed")
        drives.append(Drive(motor=motor, encoder=Encoder(int(setup.counts_per_rev[j]) // 4),
                            gearbox=Gearbox(ratio=N, efficiency=1.0)))
    return drives


def current_limit_mA(setup: DualArmSetup) -> int:
    """The Current Limit of every axis: the +-10 V range in mA."""
    return round(setup.dac_range_V * AMP_A_PER_V * 1000.0)


class _Port:
    """One board's wire for a LockstepTransport: its UART bytes, and the whole rig's clock."""

    def __init__(self, rig: DualArmRig, k: int):
        self._rig, self._board = rig, rig.boards[k]

    def write(self, data: bytes) -> None:
        self._board.write(data)

    def read(self) -> bytes:
        return self._board.read()

    def step(self, seconds: float) -> None:
        self._rig.step(seconds)


class DualArmRig:
    """Two boards (IDs 1..6 each; board 0 arm A, board 1 arm B) powered on with the arms at rest
    at q0 (12,): the incremental encoders count from there. paced_uart: bytes move at the
    firmware's link rate (csrc/board.h)."""

    def __init__(self, setup: DualArmSetup, q0, *, paced_uart: bool = True,
                 control_hz: float | None = None):
        from sim_device.board import Board

        self.setup = setup
        self.drives = joint_drives(setup)
        self.q0 = np.array(q0, dtype=float)
        n, pair = setup.pair.n, setup.pair
        self.boards = []
        for k in range(2):
            g_base = pair.bases[k, :3, :3].T @ pair.gravity
            chain = replace(pair.chains[k], gravity_m_s2=tuple(g_base))
            zero = -setup.gear_ratio[k * n:(k + 1) * n] * self.q0[k * n:(k + 1) * n]
            self.boards.append(Board(axes=n, motor=self.drives[k * n:(k + 1) * n], arm=chain,
                                     arm_zero_rad=list(zero), paced_uart=paced_uart,
                                     control_hz=control_hz or CONTROL_HZ))
        self.step_s = self.boards[0].step_s
        self._per_coupling = max(1, round(COUPLING_S / self.step_s))
        self._steps = 0
        self.contact = PlateContact(setup)
        self.contact_N = 0.0
        self.q, self.qd = self.q0.copy(), np.zeros(2 * n)
        self._couplings = 0
        self.contact.refresh(self.q)

    def close(self) -> None:
        for b in self.boards:
            b.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def now(self) -> float:
        """The rig's virtual time, s (the lockstep clock a host on it runs by)."""
        return self._steps * self.step_s

    def sleep(self, seconds: float) -> None:
        """Let the rig run for seconds (a lockstep host's wait)."""
        self.step(seconds)

    def port(self, k: int) -> _Port:
        return _Port(self, k)

    def step(self, seconds: float) -> None:
        """Advance both boards by seconds (whole physics steps), the contact updated every
        COUPLING_S of the rig's clock."""
        left = round(seconds / self.step_s)
        while left > 0:
            run = min(left, self._per_coupling - self._steps % self._per_coupling)
            for b in self.boards:
                b.run_steps(run)
            self._steps += run
            left -= run
            if self._steps % self._per_coupling == 0:
                self._couple()

    def _couple(self) -> None:
        self._read_joints()
        self._couplings += 1
        if self._couplings % REFRESH_EVERY == 0:
            self.contact.refresh(self.q)
        f_n = self.contact.normal_force(self.q, self.qd)
        if f_n != self.contact_N:
            for b, w in zip(self.boards, self.contact.end_effector_wrenches(f_n), strict=True):
                b.set_end_effector_wrench(w)
        self.contact_N = f_n

    def _read_joints(self) -> None:
        q, qd = zip(*(b.arm_joints() for b in self.boards), strict=True)
        self.q, self.qd = np.concatenate(q), np.concatenate(qd)

    # ---- the test bench: what the world is, for the sensor and the records -------------------
    def sensor(self) -> np.ndarray:
        """The F/T reading now (contact.PlateContact.sensor)."""
        self._read_joints()
        return self.contact.sensor(self.q, self.contact_N)

    def relative_twist(self) -> np.ndarray:
        """The true J_R qd (Sigma_R), J_R from the last refresh."""
        return self.contact.J @ self.qd

    def joint_torques(self) -> np.ndarray:
        """The motors' torques at the joints now (N m): N Kt i."""
        i = np.array([b.axis_state(k).current_A for b in self.boards
                      for k in range(b.n_axes)])
        return np.array([d.gearbox.ratio * d.motor.Kt_Nm_per_A for d in self.drives]) * i

