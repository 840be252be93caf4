"""The energy study of seed 001 (section 5, Table 5, Fig. 7-8): the energy each trajectory
function costs on the 12-point path with its optimised impedance gains, the model alone and on
the emulated firmware over the wire.

    run = model_energy(EnergyCase("sinusoidal", (245.37, 44.91, 19.44)))
    run.energy_mech_j, run.energy_elec_j, run.power_mech_w       # J, J, W per period
    wire = wire_energy(EnergyCase("sinusoidal", gains), segments=1)   # lockstep firmware
    savings({"step": e_step, "sinusoidal": e_sin})                    # % against the step

Two energies, per run:
- mechanical, the seed's measure: E_mech = Int sum_j |tau_j qdot_j| dt, tau_j = eta_j N_j Kt_j
  i_j the torque joint j's motor puts on its joint through the gearbox (the controller's own
  torque-to-current map, host.arm.impedance.JointDrive), qdot_j the joint rate; each period's
  power held over the period.
- electrical, what the motors take from their H-bridges: E_elec = Int sum_j V_j i_j dt, the
  plant's own integral over every physics step (sim_device arm.c, the terminal voltage V_j and
  current i_j of each motor); energy a motor returns while braking counts against it. Over the
  wire it is measured from what the firmware reports each period: Present Current (mA), Present
  PWM (885 = 100 %) and Present Input Voltage (0.1 V), P_j = V_in (PWM_j / 885) I_j, the terminal
  voltage the bridge applies times the motor's current. (V_in x I_j alone, without the duty,
  would be the power of a bridge that is always fully on: 48 V x 3.4 A = 163 W for the elbow
  holding against gravity at a duty of 4 %, where the motor takes 6 W.)

The saving of a function is 100 (1 - E_f / E_step) %, as Table 5's "energy saving ratio (ref.
step)".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from host.errors import HilbridgeError

PWM_FULL = 885  # Present PWM at 100 % duty (firmware/core/control_table.def)
INPUT_VOLTAGE_V_PER_UNIT = 0.1
ROBOT = "seed3dof"
WIRE_RATE_HZ = 500.0
WIRE_WATCHDOG_S = 0.5  # a loaded machine's stall is reported by the loop, not met by the arm
WIRE_PREP_SEGMENT_S = 3.0  # Position mode to the path's first point before the run (as teach)
# within this of it (counts; the shoulder's 600: 9 mrad, 10 mm at the end effector): Position
# mode's PID leaves the shoulder a few hundred counts under the arm's weight after the move
WIRE_PREP_TOL = 600


@dataclass(frozen=True)
class EnergyCase:
    """One trajectory function and its gains (k N/m, b N s/m, i N/(m s))."""

    trajectory: str
    gains: tuple[float, float, float]


@dataclass
class EnergyRun:
    """One run's power over time and its energies (module docstring), where it ran ("model" or
    "wire"), its objective (seed 001 eq. 20, m^2 s) and, over the wire, the loop's figures."""

    case: EnergyCase
    source: str
    t_s: np.ndarray
    power_mech_w: np.ndarray
    power_elec_w: np.ndarray
    energy_mech_j: float
    energy_elec_j: float
    objective_m2_s: float
    duration_s: float
    loop: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        k, b, i = self.case.gains
        return {"source": self.source, "objective": self.objective_m2_s, "k": k, "b": b, "i": i,
                "energy_mech_j": self.energy_mech_j, "energy_elec_j": self.energy_elec_j,
                "peak_power_mech_w": float(np.max(self.power_mech_w)),
                "peak_power_elec_w": float(np.max(self.power_elec_w)),
                "duration_s": self.duration_s, **self.loop}


def joint_torque_nm(drives, current_a: np.ndarray) -> np.ndarray:
    """tau_j = eta_j N_j Kt_j i_j for each row of motor currents (K, n), N m at the joints."""
    scale = np.array([d.gearbox.efficiency * d.gearbox.ratio * d.motor.Kt_Nm_per_A
                      for d in drives])
    return np.asarray(current_a, dtype=float) * scale


def mechanical_power_w(drives, current_a, qd_rad_s) -> np.ndarray:
    """sum_j |tau_j qdot_j| per row (W)."""
    return np.sum(np.abs(joint_torque_nm(drives, current_a) * np.asarray(qd_rad_s)), axis=1)


@lru_cache(maxsize=2)
def _model_loop(robot: str):
    from host.studies.impedance_model import ModelLoop

    return ModelLoop(robot)


def _path(segments: int | None):
    """The 12-point path (host.studies.paths.SEED001_PATH), or its first `segments` segments."""
    from host.studies.paths import SEED001_PATH, TimedPath

    if segments is None or segments >= len(SEED001_PATH.times) - 1:
        return SEED001_PATH
    if segments < 1:
        raise HilbridgeError(f"a path of {segments} segments: at least one")
    return TimedPath(f"{SEED001_PATH.name}[:{segments}]", SEED001_PATH.times[:segments + 1],
                     SEED001_PATH.points[:segments + 1], SEED001_PATH.source)


def _diverged(case: EnergyCase, where: str, reason: str, t_s: float) -> HilbridgeError:
    k, b, i = case.gains
    return HilbridgeError(f"{case.trajectory} ({where}): the loop went unstable at t = "
                          f"{t_s:.3f} s with k = {k:g}, b = {b:g}, i = {i:g}: {reason}")


def model_energy(case: EnergyCase, segments: int | None = None) -> EnergyRun:
    """The case on the model alone (host.studies.impedance_model.ModelLoop): the path from
    rest at its first point; HilbridgeError if the loop goes unstable."""
    from host.arm.impedance import Gains
    from host.studies.impedance_model import path_samples

    loop = _model_loop(ROBOT)
    desired = path_samples(case.trajectory, _path(segments), loop.rate_hz)
    controller = loop.controller(Gains(*case.gains))
    try:
        run = loop.run(controller, desired)
    finally:
        controller.close()
    if run.diverged:
        raise _diverged(case, "model", run.diverged, run.diverged_at_s)
    p_mech = mechanical_power_w(loop.drives, run.current_a, run.qd)
    p_elec = np.sum(run.voltage_v * run.current_a, axis=1)
    period = 1.0 / loop.rate_hz
    return EnergyRun(case, "model", run.t_s, p_mech, p_elec, float(np.sum(p_mech) * period),
                     float(np.sum(run.energy_j)), run.objective_m2_s,
                     float(run.t_s[-1] - run.t_s[0]) + period)


def wire_energy(case: EnergyCase, segments: int | None = None, rate_hz: float = WIRE_RATE_HZ
                ) -> EnergyRun:
    """The case on the emulated firmware of the seed arm (`hilbridge emulate --robot seed3dof`)
    in lockstep, through its wire only: Position mode to the path's first point, then every axis
    in Current mode under the impedance loop (host.arm.impedance_loop.WireLoop) along the path;
    the energies from what the firmware reports each period (module docstring)."""
    from host.arm.impedance import Gains, ImpedanceController
    from host.arm.impedance_loop import WireLoop
    from host.arm.motion import through_points
    from host.dynamixel.client import DynamixelClient
    from host.dynamixel.device import DynamixelDevice
    from host.robot import Robot, load_description
    from host.studies.impedance_model import path_samples
    from host.tuning.lockstep import LockstepTransport
    from sim_device.robot import robot_board

    desc = load_description(ROBOT)
    model = desc.model()
    drives = [j.drive for j in model.joints]
    desired = path_samples(case.trajectory, _path(segments), rate_hz)
    with robot_board(model, paced_uart=True) as board:
        transport = LockstepTransport(board, baudrate=1_000_000, quantum_s=board.step_s)
        ids = [j.id for j in Robot.of(desc).joints]
        dev = DynamixelDevice(DynamixelClient(transport, reply_timeout_s=0.01),
                              robot=Robot.of(desc), ids=ids)
        try:
            through_points(dev, desc.chain(), [tuple(desired.x_m[0])],
                           segment_s=WIRE_PREP_SEGMENT_S, rate_hz=50.0, tol_counts=WIRE_PREP_TOL,
                           timeout_s=10.0)
            controller = ImpedanceController.for_robot(desc, Gains(*case.gains))
            loop = WireLoop(dev, controller, rate_hz=rate_hz, watchdog_s=WIRE_WATCHDOG_S)
            loop.start(drives)
            v_in = [dev.axis(i).read("present_input_voltage") * INPUT_VOLTAGE_V_PER_UNIT
                    for i in ids]
            run = loop.run(_sampled(desired), float(desired.t_s[-1] - desired.t_s[0]))
            loop.hold()
        finally:
            dev.close()
    if run.diverged or run.stalled:
        raise _diverged(case, "wire", run.diverged or run.stalled,
                        float(run.t_s[-1]) if len(run.t_s) else 0.0)
    current_a = run.present_current_ma / 1000.0
    duty = run.present_pwm / PWM_FULL
    p_mech = mechanical_power_w(drives, current_a, run.qd)
    p_elec = np.sum(np.asarray(v_in) * duty * current_a, axis=1)
    dt = np.diff(run.t_s, append=run.t_s[-1] + 1.0 / rate_hz)  # each period held to the next
    objective = float(np.sum(run.error_m ** 2 * dt))
    return EnergyRun(case, "wire", run.t_s, p_mech, p_elec, float(np.sum(p_mech * dt)),
                     float(np.sum(p_elec * dt)), objective, float(np.sum(dt)),
                     {"rate_hz": rate_hz, "period_median_s": run.period_median_s,
                      "period_p99_s": run.period_p99_s, "late": run.late,
                      "input_voltage_v": v_in})


def _sampled(desired):
    """target(t) of the WireLoop: the desired sample at or before t (the path's last after)."""
    period = desired.period_s

    def target(t: float):
        k = int(np.clip(math.floor(t / period + 1e-9), 0, len(desired.t_s) - 1))
        return desired.x_m[k], desired.xd_m_s[k]

    return target


def savings(energies: dict[str, float], reference: str = "step") -> dict[str, float | None]:
    """100 (1 - E_f / E_ref) % per function (Table 5's saving ratio); None without the
    reference."""
    e_ref = energies.get(reference)
    if e_ref is None or not e_ref > 0:
        return dict.fromkeys(energies)
    return {f: 100.0 * (1.0 - e / e_ref) for f, e in energies.items()}


def power_figure(runs: list[EnergyRun], path, title: str):
    """Mechanical and electrical power over time, one line per run (seed 001 Fig. 7; with the
    step function left out, Fig. 8)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for r in runs:
        label = f"{r.case.trajectory} ({r.source})"
        top.plot(r.t_s, r.power_mech_w, lw=0.8, label=f"{label}: {r.energy_mech_j:.4g} J")
        bottom.plot(r.t_s, r.power_elec_w, lw=0.8, label=f"{label}: {r.energy_elec_j:.4g} J")
    top.set_ylabel("mechanical sum |tau qdot| (W)")
    bottom.set_ylabel("electrical sum V i (W)")
    bottom.set_xlabel("t (s)")
    top.set_title(title)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
