"""Seed 004 reproduced (../shared/seeds/004_ed5c1e99e9a74ec1.txt, sections III and IV): its numbers,
recomputed, and what its gains do on its own motor with correct units.

What the seed gives and what holds:
  * Table 1 ("gain calculations using Z-N method") is coefficient matching to a second-order
    prototype, not Ziegler-Nichols (host.tuning.coefficient_match): Ki = Kp w / (2 zeta), Kd =
    Kp / (2 zeta w) with Kp = 1, zeta = 1, w = 0.16155 give its first row exactly (Kd cut to
    3.09501); its limits row's Ki = eps w / 2 = 0.00403875 exactly, its Kd = alpha / (2 w) =
    1.19467 against the printed 1.19671 (0.17 %). On the seed's motor the gains are unstable at
    1 kHz and their Ki is below the control table's step.
  * Table 2 (Ziegler-Nichols reaction curve, PID row Kp = 1.2 T/L, Ki = 0.6 T/L^2, Kd = 0.6 T) and
    its worked numbers L = 2.3, T = 5.7 -> 2.9739, 0.6465, 3.42 and L = 1.5, T = 3.2 -> 2.56, 0.853,
    1.92: the arithmetic holds for a process gain K = 1 (the table leaves K out; in general every
    gain divides by K).
  * Its motor transfer function theta/V = 0.0261 / (s [1.537e-8 s^2 + 4.125e-4 s + 0.020064])
    (section III) is not the motor of its own table: with J = 5.8 g cm^2 = 5.8e-7 kg m^2 the
    coefficients are J L = 1.537e-10, J R = 4.118e-6 and Kt Ke = 6.80e-4 (motor_models.lti).
  * The pole-placement example uses T.F = 1/(s^2 + 26834.23 s + 1305596.1277) (that quadratic
    normalised, without the integrator and with unit gain). Kp = 50, Ki = -2406.44, Kd = -1.012 on
    it: characteristic polynomial s D(s) + Kd s^2 + Kp s + Ki has a root at s = +0.00184 (unstable),
    and negative gains cannot be written to the control table (Position I/D Gain are 0..16383).
  * The reaction-curve L, T of seconds are not this motor's: its step response (IPDT fit on the
    model) has an apparent dead time of a few ms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from host.tuning import coefficient_match, discrete, fopdt, metrics, pole_placement, predict, zn
from host.tuning.gains import PID
from host.tuning.plant import drive_scale, from_drive

SEED_MOTOR = "seed004"
# section IV.i: (L, T) -> (Kp, Ki, Kd) as printed
ZN_CASES = (((2.3, 5.7), (2.9739, 0.6465, 3.42)), ((1.5, 3.2), (2.56, 0.853, 1.92)))
# section IV.ii: the plant of the example and the gains it reports for Kp = 50
POLE_PLANT = ([1.0], [1.0, 26834.23, 1305596.1277])
POLE_GAINS = (50.0, -2406.44, -1.012)
# section III as printed: theta/V = 0.0261 / (s [1.537e-8 s^2 + 4.125e-4 s + 0.020064])
SEED_THETA_V = ([0.0261], [1.537e-8, 4.125e-4, 0.020064, 0.0])


@dataclass
class GainRun:
    """A seed gain set on the seed motor: SI gains (V/rad ...), firmware units, what the loop
    does."""

    name: str
    si: PID
    fw: PID  # counts/PWM units
    table: dict | str  # raw table values, or why they cannot be written
    check: discrete.LoopCheck
    predicted: predict.Response
    measured: predict.Response | None = None
    note: str = ""

    def mismatch_pct(self, step_counts: float) -> float | None:
        """RMS(predicted - measured) as % of the step (None when not measured)."""
        from host.tuning.methods import compare

        return None if self.measured is None else compare(self.predicted, self.measured,
                                                          step_counts)

    @property
    def lost(self) -> list[str]:
        """The gains the control table rounds to 0 although the design has them."""
        if isinstance(self.table, str):
            return []
        held = PID.from_table(self.table)
        return [name for name, want, got in (("Kp", self.fw.kp, held.kp), ("Ki", self.fw.ki,
                held.ki), ("Kd", self.fw.kd, held.kd)) if want and not got]


@dataclass
class Findings:
    zn_rows: list  # (L, T, seed gains, recomputed PID)
    pole_poles: np.ndarray  # closed loop of the seed's pole example on its T.F
    pole_poles_motor: np.ndarray  # the same gains on the real motor model (theta/V, SI)
    seed_tf_poles: np.ndarray
    motor_tf: control.TransferFunction
    reaction: fopdt.IPDT  # reaction curve of the real motor (V -> rad)
    table1: coefficient_match.Table1 | None = None
    loop_plant: control.TransferFunction | None = None  # counts/PWM, the runs' plant
    runs: list = field(default_factory=list)
    step_counts: float = 200.0


def si_to_firmware(pid: PID, drive) -> PID:
    """Gains on theta/V (V/rad, V/(rad s), V s/rad) -> the firmware's PWM/count units: the loop
    plant is c theta/V with c = counts_per_rad V_supply / PWM_MAX (host.tuning.plant), so the same
    loop needs C_fw = C_si / c."""
    c = drive_scale(drive)
    return PID(pid.kp / c, pid.ki / c, pid.kd / c, pid.method)


def reproduce(step_counts: float = 200.0, t_end: float = 0.3, emulator=None) -> Findings:
    """Recompute the seed's numbers; simulate its gains on the seed004 model and, given an
    emulator factory (host.cli.emulators.lockstep_emulator), measure them on the emulated
    firmware."""
    from motor_models import lti, presets

    drive = presets.get_drive(SEED_MOTOR)
    theta_v = control.tf(lti.motor_tf_theta_v(drive))
    g = from_drive(drive)
    rows = [(L, T, seed, zn.open_loop(fopdt.FOPDT(1.0, L, T), "PID")) for (L, T), seed in ZN_CASES]
    pole_pid = PID(*POLE_GAINS, method="seed pole placement, Kp = 50")
    pole_tf = control.tf(*POLE_PLANT)
    found = Findings(
        zn_rows=rows,
        pole_poles=pole_placement.closed_loop_poles(pole_tf, pole_pid),
        pole_poles_motor=pole_placement.closed_loop_poles(theta_v, pole_pid),
        seed_tf_poles=control.tf(*SEED_THETA_V).poles(),
        motor_tf=theta_v,
        reaction=fopdt.reaction_curve_from_model(theta_v),
        table1=coefficient_match.table1(),
        loop_plant=g,
        step_counts=step_counts,
    )
    sets = [(f"ZN L={L:g} T={T:g}", pid) for L, T, _, pid in rows] + [("pole Kp=50", pole_pid)]
    sets += [(f"table 1 {row.name}", row.pid()) for row in found.table1.rows]
    for name, si in sets:
        fw = si_to_firmware(si, drive)
        try:
            table = fw.to_table()
            run_pid = PID.from_table(table)
        except ValueError as exc:
            table, run_pid = str(exc), fw
        resp = predict.step(g, run_pid, step_counts, t_end)
        found.runs.append(GainRun(name, si, fw, table, discrete.check(g, run_pid), resp))
    if emulator is not None:
        from host.tuning.experiments import DeviceExperiments

        for run in found.runs:
            if isinstance(run.table, str):
                run.note = "not run on the emulator: " + run.table
                continue
            # a fresh board per gain set: the shaft at rest at 0, as the prediction starts (an
            # unstable loop amplifies the sub-count angle a previous run leaves)
            with emulator([drive]) as dev:
                run.measured = DeviceExperiments(dev, 1).step(PID.from_table(run.table),
                                                              step_counts, t_end)
    return found


def figures(run: GainRun, step_counts: float) -> metrics.StepMetrics | None:
    """Step figures of what ran (measured if it was, else predicted)."""
    r = run.measured or run.predicted
    if not run.check.stable:
        return None
    try:
        return metrics.step_metrics(r.t, r.y, step_counts, r.u)
    except ValueError:
        return None
