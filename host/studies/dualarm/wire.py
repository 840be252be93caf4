"""The host's side of the over-the-wire run: the relative impedance controller's joint
torques go to two 6-axis boards as Goal Currents, their encoders come back as Present
Positions, through each board's wire bytes only (Dynamixel 2.0; host.dynamixel.client over a
host.tuning.lockstep.LockstepTransport).

Every control period L (2 ms) the host
  1. sends each board a SYNC_READ of Present Position (132) and then collects both answers
     (the two boards are two buses: their exchanges overlap),
  2. reads the F/T sensor, runs the controller (no virtual time passes: the host is fast),
  3. sends each board one SYNC_WRITE of Goal Current (102),
  4. waits for the next period.
Goal Current = tau / (N Kt) in mA (rig.py: Kt = k_v / (N AMP_A_PER_V), so 1000 AMP_A_PER_V / k_v
mA per N m), rounded to 1 mA (0.087 N m on AC2 joint 1, five times finer than the model's 12-bit
DAC) and within the Current Limit (+-10 A = +-10 V). The link runs at LINK_BAUD: at the
factory 1 Mbit/s one period's exchange (32 + 20 + 90 bytes per bus) takes 1.4 of the 2 ms.
"""

from __future__ import annotations

import math

import numpy as np

from host import control_table as ct
from host.arm.current_mode import enter_current_mode, send_currents
from host.dynamixel.client import DynamixelClient
from host.dynamixel.device import DynamixelDevice
from host.studies.dualarm.arms import DualArmSetup
from host.studies.dualarm.rig import AMP_A_PER_V
from host.tuning.lockstep import LockstepTransport

LINK_BAUD = 4_000_000          # Baud Rate (8) = 6; 0.36 ms of a period's exchange per bus
BAUD_ITEM = 6
CURRENT_LOOP_POLE = 0.25       # per tick: 94 % of a step within two ticks (docs/current-mode.md)
REPLY_TIMEOUT_S = 0.01
WATCHDOG_S = 0.1               # the boards stop their motors when the host is silent this long


class WireArms:
    """Arms A and B behind two buses (ports with write/read/step, e.g. rig.DualArmRig.port(k)),
    IDs 1..6 on each. q0: the joint angles the encoders were powered on at (their zero);
    drives: the 12 joints' drives (their current-loop gains), limit_mA the Current Limit;
    clock: now() and sleep(s) of the time the boards run by (the lockstep rig's virtual clock;
    host.tuning.lockstep.WallClock for boards in real time), quantum_s the step a transport
    advances the boards by while it waits."""

    def __init__(self, ports, setup: DualArmSetup, q0, drives, limit_mA: int, clock,
                 quantum_s: float, tick_s: float):
        self.n = setup.pair.n
        self.ids = list(range(1, self.n + 1))
        self.clients = [DynamixelClient(LockstepTransport(port, quantum_s=quantum_s,
                                                          baudrate=LINK_BAUD),
                                        reply_timeout_s=REPLY_TIMEOUT_S) for port in ports]
        self.clock = clock
        self.q0 = np.array(q0, dtype=float)
        self.rad_per_count = setup.encoder_rad
        self.mA_per_Nm = 1000.0 * AMP_A_PER_V / setup.torque_per_volt
        self.limit_mA = int(limit_mA)
        self.drives = list(drives)
        self.tick_s = tick_s
        self.exchange_s = 0.0      # the last encoder exchange's duration (virtual time)

    def configure(self) -> None:
        """Each board to LINK_BAUD, its axes to Current mode (Operating Mode 0) with their
        drive's current-loop gains (host.arm.current_mode) and the Current Limit, Goal Current
        0, the bus watchdog, torque on. The arms are unpowered for the few ms this takes."""
        self.devices = []
        for b, c in enumerate(self.clients):
            c.write_item(self.ids[0], ct.BAUD_RATE, BAUD_ITEM)
            dev = DynamixelDevice(c, ids=self.ids)
            enter_current_mode(dev, self.ids, self.drives[b * self.n:(b + 1) * self.n],
                               [self.limit_mA] * self.n, [0] * self.n, watchdog_s=WATCHDOG_S,
                               pole=CURRENT_LOOP_POLE, tick_s=self.tick_s)
            self.devices.append(dev)

    def now(self) -> float:
        return self.clock.now()

    def wait_until(self, t_s: float) -> None:
        """Let the boards run until the host's clock reads t_s."""
        self.clock.sleep(t_s - self.clock.now())

    def encoders(self) -> np.ndarray:
        """q (12,) from both boards' Present Position (counts at the motor shafts)."""
        t0 = self.now()
        item = ct.PRESENT_POSITION
        for c in self.clients:
            c.sync_read_request(self.ids, item.address, item.size)
        counts = []
        for c in self.clients:
            answers = c.sync_read_answers(self.ids, item.size)
            counts += [item.decode(answers[i]) for i in self.ids]
        self.exchange_s = self.now() - t0
        return self.q0 + np.array(counts, dtype=float) * self.rad_per_count

    def send(self, tau) -> np.ndarray:
        """Goal Currents for the torques tau (N m, 12); returns the torques they command."""
        mA = np.clip(np.round(np.asarray(tau) * self.mA_per_Nm), -self.limit_mA, self.limit_mA)
        for b, dev in enumerate(self.devices):
            send_currents(dev, {i: int(mA[b * self.n + i - 1]) for i in self.ids})
        return mA / self.mA_per_Nm


class WiredArms:
    """run_dualarm's arms over the wire: the host's WireArms on the emulated rig, sampled on the
    host's schedule (every period_s from the first period boundary after the configuration)."""

    def __init__(self, rig, wire: WireArms, period_s: float):
        self.rig, self.wire, self.period_s = rig, wire, period_s
        self._tau = np.zeros(2 * wire.n)
        self._k = 0
        self._t0 = 0.0

    def start(self) -> np.ndarray:
        self.wire.configure()
        self._t0 = math.ceil(self.wire.now() / self.period_s) * self.period_s
        self.wire.wait_until(self._t0)
        return self.wire.encoders()

    def sample(self) -> tuple[np.ndarray, np.ndarray]:
        """The encoders over the wire and the F/T reading, at the next period."""
        self._k += 1
        self.wire.wait_until(self._t0 + self._k * self.period_s)
        q = self.wire.encoders()
        return q, self.rig.sensor()

    def apply(self, tau) -> None:
        self._tau = self.wire.send(tau)

    def truth(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """True q (the boards' arms), the commanded torques, the true relative twist and the
        contact force."""
        rig = self.rig
        return rig.q, self._tau, rig.relative_twist(), rig.contact_N

    def close(self) -> None:
        self.rig.close()


def wired_arms(setup: DualArmSetup, q0, period_s: float) -> WiredArms:
    """The emulated rig (rig.py) with the arms at q0 and the host's WireArms on its two wires."""
    from host.studies.dualarm.rig import DualArmRig, current_limit_mA

    rig = DualArmRig(setup, q0)
    wire = WireArms([rig.port(0), rig.port(1)], setup, q0, rig.drives, current_limit_mA(setup),
                    clock=rig, quantum_s=rig.step_s, tick_s=rig.boards[0].tick_s)
    return WiredArms(rig, wire, period_s)
