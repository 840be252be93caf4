"""The seed 002 writing experiment in simulation: run_dualarm(set_no) drives the plant with the
relative impedance controller over the "JOY" task and measures what section III-D reports.

Measures (all over 0 .. duration, sampled every control period):
  rms_error_m, rms_error_deg   RMS of x_Rd - x_R per axis (Table III); orientation as
                               roll-pitch-yaw differences (alpha wrapped about pi)
  impedance_error_rms_n        RMS of sigma_Z = M ddot(e_Z) + B dot(e_Z) + K e_Z + f_R,Z (eq. 17
                               along Z_R, corrected sign); e from the encoders, its rates from the
                               plant's true relative velocity (the encoders' second difference is
                               quantisation noise of ~10 m/s^2 at 2 ms), low-passed at
                               SIGMA_BAND_HZ (zero-phase Butterworth, order 2, Gustafsson's
                               edges): the target impedance lives below B/M = 62 rad/s (10 Hz);
                               above the band sigma is the loop's jitter from differentiating the
                               encoders, which impedance_error_rms_raw_n keeps
  realized_stiffness_n_m       least squares f_R,Z = -K e_Z through the origin over the steady
                               intervals (section III-D: t = 8-10, 16-22, 30-40, 48-52, 58-60 s)
  manipulability_min/max       sqrt(det(J_R J_R^T)) along the task
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, filtfilt

from host.arm.ik import solve_numerical
from host.studies.dualarm.arms import DualArmSetup, load_setup
from host.studies.dualarm.controller import (
    IMPEDANCE_SETS,
    PERIOD_S,
    Payload,
    RelativeImpedanceController,
)
from host.studies.dualarm.pair import ArmPair
from host.studies.dualarm.plant import DualArmPlant
from host.studies.dualarm.relative import RelativeKinematics, manipulability
from host.studies.dualarm.task import ORIENTATION_RPY, STEADY_WINDOWS_S, WritingTask, joy_task

# seed 002 Table III and section III-D, per impedance set
PAPER = {
    "rms_error_m": (0.0009, 0.0001, 0.0160),
    "rms_error_deg": (0.0015, 0.0034, 0.0007),
    "impedance_error_rms_n": {1: 0.397, 2: 0.419, 3: 0.441},
    "realized_stiffness_n_m": {1: 595.62, 2: 505.10, 3: 405.4},
    "manipulability": (3.733, 4.456),
}
MANIPULABILITY_EVERY_S = 0.05
# The IVF gain of this study. Section III-C sets Gamma "at the highest values where no control
# chatter occurs" on the real arms (50 there). On this plant the loop's jitter above 50 Hz (the
# raw impedance error) doubles from its least value at Gamma ~ 450 (docs/dualarm.md, the sweeps);
# 300 stays a factor 1.5 below that onset. gamma=GAMMA runs the printed value.
STUDY_GAMMA = (300.0,) * 6
# The same rule over the wire (docs/dualarm.md): the bus's exchange puts ~0.5 ms between the
# encoders' sample and the torque, and the loop chatters from Gamma ~ 250 (raw jitter doubled at
# 200); 120 is where it is least, 2x below the onset.
WIRE_GAMMA = (120.0,) * 6
SIGMA_BAND_HZ = 20.0
# arm B's IK start towards the task's first pose (elbow up, wrist flipped: the branch the
# placement in arms.toml was chosen on)
Q_B_GUESS = (-0.258, 0.495, -0.021, 2.904, 1.101, -1.314)


@dataclass
class DualArmResult:
    """Scalar results (the fields `hilbridge study dualarm --json` prints) and the records."""

    set_no: int
    duration_s: float
    desired_stiffness_n_m: float
    realized_stiffness_n_m: float
    stiffness_error_pct: float
    rms_error_m: tuple[float, float, float]
    rms_error_deg: tuple[float, float, float]
    impedance_error_rms_n: float
    impedance_error_rms_raw_n: float
    manipulability_min: float
    manipulability_max: float
    contact_force_mean_n: float
    wire: bool = False
    settle_s: float = 0.0
    wall_s: float = 0.0       # the run's loop, wall clock and this thread's CPU (not in summary())
    cpu_s: float = 0.0
    records: dict = field(repr=False, default_factory=dict)

    def summary(self) -> dict:
        """The scalar fields, JSON-ready (a stiffness not measured, as in a run that ends before
        the first steady interval, is None)."""
        keys = ("set_no", "wire", "duration_s", "desired_stiffness_n_m", "realized_stiffness_n_m",
                "stiffness_error_pct", "rms_error_m", "rms_error_deg", "impedance_error_rms_n",
                "impedance_error_rms_raw_n",
                "manipulability_min", "manipulability_max", "contact_force_mean_n")
        out = {}
        for k in keys:
            v = getattr(self, k)
            out[k] = [float(x) for x in v] if isinstance(v, tuple) else v
            if isinstance(out[k], float) and not np.isfinite(out[k]):
                out[k] = None
        return out


def initial_configuration(setup: DualArmSetup, task: WritingTask) -> np.ndarray:
    """q0 (12,): arm A as arms.toml sets it, arm B by IK onto the task's pose at t = 0."""
    pair = setup.pair
    kin = pair.kinematics(np.stack([setup.q0_A, np.zeros(pair.n)]))
    ref = task(0.0)
    T_R = np.eye(4)
    T_R[:3, :3], T_R[:3, 3] = ref.R, ref.p
    goal = np.linalg.inv(pair.bases[1]) @ kin.ee[0] @ T_R
    res = solve_numerical(pair.chains[1], goal, q0=np.array(Q_B_GUESS), seeds=1)
    if not res.success:
        raise ValueError(f"arm B cannot reach the task's start (IK residual {res.error:.3g})")
    return np.concatenate([setup.q0_A, res.q])


def realized_stiffness(t, f_z, e_z, windows=STEADY_WINDOWS_S) -> float:
    """K of f_Z = -K e_Z, least squares through the origin over the samples inside `windows`."""
    t, f_z, e_z = (np.asarray(x, dtype=float) for x in (t, f_z, e_z))
    mask = np.zeros(t.shape, dtype=bool)
    for a, b in windows:
        mask |= (t >= a) & (t <= b)
    if not mask.any():
        raise ValueError("no samples inside the steady windows")
    den = float(e_z[mask] @ e_z[mask])
    if den == 0.0:
        raise ValueError("no deflection inside the steady windows (was there contact?)")
    return -float(f_z[mask] @ e_z[mask]) / den


def impedance_error(impedance, axis: int, e, de, dde, f):
    """sigma along one axis: M dde + B de + K e + f (eq. 17, corrected sign)."""
    return (impedance.M[axis] * np.asarray(dde) + impedance.B[axis] * np.asarray(de)
            + impedance.K[axis] * np.asarray(e) + np.asarray(f))


def _rms(x, axis=0):
    return np.sqrt(np.mean(np.square(x), axis=axis))


class ModelArms:
    """The model-only arms for run_dualarm's loop: the plant stepped a period per sample."""

    def __init__(self, plant: DualArmPlant, period_s: float):
        self.plant, self.period_s = plant, period_s

    def start(self) -> np.ndarray:
        return self.plant.encoders()

    def sample(self) -> tuple[np.ndarray, np.ndarray]:
        """The encoders and the F/T reading one period on."""
        self.plant.advance(self.period_s)
        return self.plant.encoders(), self.plant.sensor()

    def apply(self, tau) -> None:
        self.plant.apply(tau)

    def truth(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """True q, the drives' torques, the true relative twist and the contact force."""
        p = self.plant
        return p.q, p.tau, p.relative_twist(), p.contact_N

    def close(self) -> None:
        pass


def run_dualarm(set_no: int = 1, duration_s: float | None = None, *, wire: bool = False,
                plant_step_s: float = 0.5e-3, refresh_steps: int = 8, settle_s: float = 1.0,
                setup: DualArmSetup | None = None, task: WritingTask | None = None,
                **controller_options) -> DualArmResult:
    """Seed 002's writing experiment with impedance set `set_no` (Table II) for duration_s
    (default the whole 66 s task). The controller takes over the arms at rest (tau = 0) at
    t = -settle_s and holds the task's first pose until the task clock starts at t = 0 (the
    paper's record starts with the arms under control); only 0 .. duration_s is recorded.
    wire: the controller drives two emulated 6-axis boards in Current mode through their wires
    (wire.py, rig.py) instead of the model-only plant (plant_step_s and refresh_steps are the
    model's), with WIRE_GAMMA unless gamma is given. controller_options go to
    RelativeImpedanceController (m_bar, gamma, analytic_jdot)."""
    if set_no not in IMPEDANCE_SETS:
        raise ValueError(f"impedance set {set_no} is not one of Table II's "
                         f"{', '.join(map(str, IMPEDANCE_SETS))}")
    setup = load_setup() if setup is None else setup
    task = joy_task(setup.plate.surface_z_m) if task is None else task
    duration_s = task.duration_s if duration_s is None else float(duration_s)
    if not 0 < duration_s <= task.duration_s:
        raise ValueError(f"duration must be in (0, {task.duration_s:g}] s")
    if settle_s < 0:
        raise ValueError(f"settle time must not be negative, not {settle_s:g} s")
    impedance = IMPEDANCE_SETS[set_no]
    q0 = initial_configuration(setup, task)
    L = PERIOD_S
    if wire:
        from host.studies.dualarm.wire import wired_arms

        arms = wired_arms(setup, q0, L)
    else:
        arms = ModelArms(DualArmPlant(setup, q0, step_s=plant_step_s,
                                      refresh_steps=refresh_steps), L)
    model = RelativeKinematics(ArmPair(setup.pair.chains, setup.pair.bases,
                                       gravity_m_s2=setup.pair.gravity))
    ctrl = RelativeImpedanceController(
        model, task, impedance, tau_max_Nm=setup.tau_max_Nm,
        payload=Payload(setup.plate.mass_kg, tuple(setup.plate.com_m)),
        gravity_m_s2=setup.pair.gravity,
        **{"gamma": WIRE_GAMMA if wire else STUDY_GAMMA, **controller_options})
    pre, steps = int(round(settle_s / L)), int(round(duration_s / L))
    rec = {k: np.empty((steps, n)) for k, n in
           (("p", 3), ("p_d", 3), ("v_d", 6), ("rpy", 3), ("e", 6), ("f_R", 6), ("xd_true", 6),
            ("q", 12), ("tau", 12))}
    rec["t"] = np.arange(1, steps + 1) * L
    rec["contact_n"] = np.empty(steps)
    wall0, cpu0 = time.perf_counter(), time.thread_time()
    try:
        ctrl.reset(-pre * L, arms.start())
        for j in range(-pre, steps):
            t = (j + 1) * L
            arms.apply(ctrl.step(t, *arms.sample()))
            if j < 0:
                continue
            log = ctrl.last
            rec["p"][j], rec["rpy"][j], rec["e"][j], rec["f_R"][j] = (log.p, log.rpy, log.e,
                                                                      log.f_R)
            rec["p_d"][j], rec["v_d"][j] = log.ref.p, log.ref.v
            rec["q"][j], rec["tau"][j], rec["xd_true"][j], rec["contact_n"][j] = arms.truth()
    finally:
        arms.close()
    wall_s, cpu_s = time.perf_counter() - wall0, time.thread_time() - cpu0
    res = _measure(set_no, impedance, setup, rec, duration_s)
    res.wire, res.settle_s, res.wall_s, res.cpu_s = wire, pre * L, wall_s, cpu_s
    return res


def _measure(set_no, impedance, setup, rec, duration_s) -> DualArmResult:
    t = rec["t"]
    e = rec["e"]
    rpy_err = rec["rpy"] - np.array(ORIENTATION_RPY)
    rpy_err = np.angle(np.exp(1j * rpy_err))
    de = rec["v_d"] - rec["xd_true"]
    dde = np.gradient(de[:, 2], t)
    sigma_raw = impedance_error(impedance, 2, e[:, 2], de[:, 2], dde, rec["f_R"][:, 2])
    b, a = butter(2, SIGMA_BAND_HZ / (0.5 / PERIOD_S))
    # Gustafsson's initial conditions: no start-up transient at either end of the record
    sigma = filtfilt(b, a, sigma_raw, method="gust") if sigma_raw.size > 3 * len(a) else sigma_raw
    stride = max(1, int(round(MANIPULABILITY_EVERY_S / PERIOD_S)))
    rel = RelativeKinematics(setup.pair)
    manip = np.array([manipulability(rel.state(q).J) for q in rec["q"][::stride]])
    k_d = impedance.K[2]
    windows = [w for w in STEADY_WINDOWS_S if w[1] <= duration_s]
    k_real = realized_stiffness(t, rec["f_R"][:, 2], e[:, 2], windows) if windows else np.nan
    rec.update(sigma_z=sigma, sigma_z_raw=sigma_raw, manipulability=manip,
               t_manipulability=t[::stride], rpy_err=rpy_err)
    in_contact = rec["contact_n"] > 0
    return DualArmResult(
        set_no=set_no, duration_s=duration_s, desired_stiffness_n_m=k_d,
        realized_stiffness_n_m=k_real, stiffness_error_pct=100.0 * (k_real - k_d) / k_d,
        rms_error_m=tuple(_rms(e[:, :3])), rms_error_deg=tuple(np.degrees(_rms(rpy_err))),
        impedance_error_rms_n=float(_rms(sigma)),
        impedance_error_rms_raw_n=float(_rms(sigma_raw)), manipulability_min=float(manip.min()),
        manipulability_max=float(manip.max()),
        contact_force_mean_n=float(rec["f_R"][in_contact, 2].mean()) if in_contact.any()
        else 0.0,
        records=rec)
