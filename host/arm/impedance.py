"""Impedance control of an arm's end effector (seed 001 eq. 12-15), gravity compensated, each
joint's torque turned into its motor's current: one controller object for every loop.

    ctl = ImpedanceController.for_robot("seed3dof", Gains(k_n_m=25, b_n_s_m=3, i_n_m_s=1))
    out = ctl.step(t_s, q, qd, x_desired, xd_desired)      # time passed in, never read
    out.current_ma                                           # -> Goal Current (102), mA

The law (host/csrc/impedance.h, where the step runs: the model-only loop calls the same C step
from sim_device's arm plant without a Python call per period, host/studies/impedance_model.py):

    e   = x_d - x,            x = FK(q)                       seed 001 eq. 13
    F   = k e + b (xdot_d - J q') + i Int(e) dt                eq. 12 (N; k N/m, b N s/m, i N/(m s))
    tau = J^T F + G(q) + tau_ff                                eq. 15 + seed 000 eq. 4's G
    i_k = (tau_k / (eta_k N_k) + f tau_c,k tanh(N_k q'_k / w_f)) / Kt_k

each current clamped to the joint's Current Limit (what the firmware would refuse beyond it), the
integral held while one is clamped. tau_ff is optional: feedforward() gives the inverse dynamics
of a desired motion (seed 001 Fig. 2), M(q_d) q''_d + C q'_d + G(q_d) with the drives' rotor
inertia, q'_d by damped least squares (dls_rates), to be used with gravity off. With k = b = i = 0
the arm only carries its own weight: the teach-by-hand mode of seed 000 section 3
(host/arm/teach.py).

The drives come from the robot description (gear ratio, efficiency and Kt of each joint's motor
preset, motor_models.robot): the same numbers the emulator builds its plant from.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from ctypes import POINTER, c_double, c_int, c_uint32, c_uint64, c_void_p
from dataclasses import dataclass, field

import numpy as np

import host._control as _control_module
from host.errors import HilbridgeError, UsageError
from motor_models.dc_motor import Drive
from motor_models.dynamics import gravity_torque
from motor_models.kinematics import SerialChain
from motor_models.rigid_body_c import ARM_MAX_JOINTS, ArmParams

# Current Limit (38) item bounds (firmware/core/control_table.def) and the factory value
CURRENT_LIMIT_MAX_MA = 10000
FACTORY_CURRENT_LIMIT_MA = 3000
# The Current Limit the host raises an axis to: this margin over the largest gravity current of
# its joint anywhere in the joint ranges (the seed arm's shoulder: 3.94 A stretched out -> 6 A,
# within the RE 65's 6.8 A continuous), never below the factory value.
GRAVITY_CURRENT_MARGIN = 1.5
DEFAULT_DLS_LAMBDA_M = 0.05
DEFAULT_INTEGRAL_FORCE_N = 50.0
DEFAULT_FRICTION_SPEED_RAD_S = 5.0  # motor shaft: 48 rpm, 1.3 % of the RE 65's no-load speed
DEFAULT_OBSERVER_GAIN_1_S = 50.0  # the momentum observer's bandwidth: 20 ms

_lib = ctypes.CDLL(_control_module.__file__)


class ImpedanceError(HilbridgeError, ValueError):
    """The controller cannot be made as asked (a gain, a drive, a limit); the message names it."""


@dataclass(frozen=True)
class Gains:
    """Seed 001 eq. 12: stiffness k (N/m), damping b (N s/m), integral gain i (N/(m s))."""

    k_n_m: float
    b_n_s_m: float
    i_n_m_s: float = 0.0

    def __post_init__(self):
        for name in ("k_n_m", "b_n_s_m", "i_n_m_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise UsageError(f"impedance gain {name.split('_')[0]} = {v!r}: must be a "
                                 "finite number >= 0")

    @classmethod
    def teach(cls) -> Gains:
        """k = b = i = 0: the arm carries its own weight and follows the hand (seed 000)."""
        return cls(0.0, 0.0, 0.0)


# What `hilbridge impedance` and `teach play` move with unless told: seed 001 Table 4's Bees
# result for the sinusoidal trajectory (k = 245.37, b = 44.91, i = 19.44), rounded.
SEED001_BEES_GAINS = Gains(245.0, 45.0, 19.0)


@dataclass(frozen=True)
class JointDrive:
    """What the controller needs of one joint's drive: its gearbox, its motor's Kt, the motor-side
    inertia (rotor + gearbox input) and Coulomb friction, and the joint's Current Limit."""

    ratio: float
    efficiency: float
    kt_nm_a: float
    j_motor_kg_m2: float
    tau_c_nm: float
    current_limit_ma: int
    no_load_speed_rad_s: float  # motor shaft, at the supply

    @classmethod
    def of(cls, drive: Drive, current_limit_ma: int) -> JointDrive:
        m, g = drive.motor, drive.gearbox
        return cls(ratio=g.ratio, efficiency=g.efficiency, kt_nm_a=m.Kt_Nm_per_A,
                   j_motor_kg_m2=m.J_kg_m2 + g.J_input_kg_m2, tau_c_nm=m.tau_c_Nm,
                   current_limit_ma=int(current_limit_ma),
                   no_load_speed_rad_s=m.V_supply_V / m.Ke_V_s_per_rad)

    def current_a(self, tau_joint_nm):
        """The motor current whose torque gives tau_joint at the joint, at rest (A)."""
        return np.asarray(tau_joint_nm) / (self.efficiency * self.ratio * self.kt_nm_a)


def gravity_current_limits_ma(chain: SerialChain, drives: Sequence[Drive],
                              samples: int = 4096) -> list[int]:
    """Per joint, the Current Limit to give the axis: GRAVITY_CURRENT_MARGIN over the largest
    gravity current over the joint ranges (sampled, the zero configuration included), rounded up
    to 100 mA, at least the factory 3000 mA; ImpedanceError beyond the item's 10000 mA."""
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(chain.q_min), chain.q_min, -math.pi)
    hi = np.where(np.isfinite(chain.q_max), chain.q_max, math.pi)
    q = np.vstack([np.zeros(chain.n), rng.uniform(lo, hi, (samples, chain.n))])
    g_max = np.max(np.abs(gravity_torque(chain, q)), axis=0)
    out = []
    for j, (g, d) in enumerate(zip(g_max, drives, strict=True)):
        need = GRAVITY_CURRENT_MARGIN * 1000.0 * g / (d.gearbox.efficiency * d.gearbox.ratio
                                                        * d.motor.Kt_Nm_per_A)
        ma = max(FACTORY_CURRENT_LIMIT_MA, int(math.ceil(need / 100.0)) * 100)
        if ma > CURRENT_LIMIT_MAX_MA:
            raise ImpedanceError(
                f"joint {j + 1} needs {need:.0f} mA to carry the arm with margin "
                f"{GRAVITY_CURRENT_MARGIN:g}, above the Current Limit's {CURRENT_LIMIT_MAX_MA} mA")
        out.append(ma)
    return out


def dls_rates(chain: SerialChain, q, xd_m_s, lambda_m: float = DEFAULT_DLS_LAMBDA_M):
    """Joint rates of end-effector rates by damped least squares, q' = J^T (J J^T + lambda^2 I)^-1
    x' (J the linear Jacobian at q; batches (..., n), (..., 3)): near a singularity (det J -> 0,
    e.g. the seed arm stretched out) the rates stay bounded where J^-1 x' grows without bound;
    away from it (singular values >> lambda) they are J^-1 x'."""
    J = chain.jacobian(q)[..., :3, :]
    A = J @ np.swapaxes(J, -1, -2) + lambda_m**2 * np.eye(3)
    y = np.linalg.solve(A, np.asarray(xd_m_s, dtype=float)[..., None])
    return (np.swapaxes(J, -1, -2) @ y)[..., 0]


def feedforward(chain: SerialChain, drives: Sequence[JointDrive], q_d, xd_m_s, period_s: float,
                lambda_m: float = DEFAULT_DLS_LAMBDA_M) -> np.ndarray:
    """The inverse dynamics of a desired motion sampled every period_s (seed 001 Fig. 2's
    "inverse dynamics" torques): q_d (K, n) the joints of the desired positions (IK), their
    rates by damped least squares from the desired end-effector rates (dls_rates), the
    accelerations by central differences, and each drive's rotor + gearbox inertia reflected to
    its joint, eta N^2 J_motor (the arm plant's coupling), as armature:
        tau_ff = M(q_d) q''_d + C(q_d, q'_d) q'_d + G(q_d) + eta N^2 J_motor q''_d
    (K, n), N m; give it to step() (or the model-only run) with gravity off, or G counts twice."""
    from motor_models.dynamics import inverse_dynamics

    q_d = np.asarray(q_d, dtype=float)
    qd_d = dls_rates(chain, q_d, xd_m_s, lambda_m)
    qdd_d = np.gradient(qd_d, period_s, axis=0) if len(q_d) > 1 else np.zeros_like(q_d)
    armature = [d.efficiency * d.ratio**2 * d.j_motor_kg_m2 for d in drives]
    return inverse_dynamics(chain, q_d, qd_d, qdd_d, armature=armature)


# ---- the C step (host/csrc/impedance.h) ----

_VJ = c_double * ARM_MAX_JOINTS


class _Params(ctypes.Structure):
    """hb_imp_params_t."""

    _fields_ = [
        ("arm", ArmParams),
        ("ratio", _VJ),
        ("efficiency", _VJ),
        ("kt_Nm_A", _VJ),
        ("tau_c_Nm", _VJ),
        ("current_limit_A", _VJ),
        ("k_N_m", c_double),
        ("b_N_s_m", c_double),
        ("i_N_m_s", c_double),
        ("integral_force_N", c_double),
        ("gravity", c_uint32),
        ("friction_share", c_double),
        ("friction_speed_rad_s", c_double),
        ("j_motor_kg_m2", _VJ),
        ("assist", c_double),
        ("observer_gain_1_s", c_double),
        ("singular_w0", c_double),
        ("singular_torque_Nm", c_double),
        ("singular_damping_Nm_s", c_double),
    ]


class _Output(ctypes.Structure):
    """hb_imp_out_t."""

    _fields_ = [
        ("x", c_double * 3),
        ("xdot", c_double * 3),
        ("e", c_double * 3),
        ("F", c_double * 3),
        ("tau_Nm", _VJ),
        ("current_A", _VJ),
        ("integral", c_double * 3),
        ("external_Nm", _VJ),
        ("singular_Nm", _VJ),
        ("manipulability", c_double),
        ("objective_m2_s", c_double),
        ("saturated", c_uint32),
        ("steps", c_uint64),
        ("saturated_steps", c_uint64),
    ]


class RunContext(ctypes.Structure):
    """hb_imp_run_t: the controller in sim_device's model-only loop (host/studies)."""

    _fields_ = [
        ("c", c_void_p),
        ("x_d", POINTER(c_double)),
        ("xd_d", POINTER(c_double)),
        ("tau_ff", POINTER(c_double)),
        ("samples", c_uint32),
        ("t0_s", c_double),
        ("period_s", c_double),
        ("q_min", _VJ),
        ("q_max", _VJ),
        ("speed_limit_rad_s", _VJ),
        ("chatter_limit_s", c_double),
        ("k", c_uint32),
        ("reason", c_int),
        ("joint", c_uint32),
        ("clamp_sign", c_int * ARM_MAX_JOINTS),
        ("chatter_since_s", _VJ),
        ("last_flip_s", _VJ),
    ]


_P3 = POINTER(c_double)
for _name, _restype, _argtypes in (
    ("hb_imp_new", c_void_p, [POINTER(_Params)]),
    ("hb_imp_free", None, [c_void_p]),
    ("hb_imp_reset", None, [c_void_p]),
    ("hb_imp_set_gains", None, [c_void_p, c_double, c_double, c_double]),
    ("hb_imp_step", None, [c_void_p, c_double, _P3, _P3, _P3, _P3, _P3, _P3]),
    ("hb_imp_output", None, [c_void_p, POINTER(_Output)]),
    ("hb_imp_guard_state", c_int, [POINTER(RunContext), _P3, _P3]),
    ("hb_imp_guard_currents", c_int, [POINTER(RunContext), c_double, _P3]),
):
    _fn = getattr(_lib, _name)
    _fn.restype, _fn.argtypes = _restype, _argtypes

# the address sim_device's loop calls (arm.h: arm_controller_fn)
CONTROLLER_FN = ctypes.cast(_lib.hb_imp_controller, c_void_p).value

# HB_IMP_* reasons a loop diverged
DIVERGED = {1: "a joint state or current is not a number", 2: "a joint left its range",
            3: "a motor turned faster than its no-load speed allows",
            4: "a current chattered between its limits"}
# A motor above this multiple of its no-load speed is a loop gone unstable: in current mode only
# an external torque drives a motor that fast, and gravity is compensated.
SPEED_LIMIT_SHARE = 1.25
# A current clamped at alternating ends for this long is an unstable loop (a chattering one).
CHATTER_LIMIT_S = 0.5


class Diverged(HilbridgeError):
    """The loop went unstable; `t_s` says when and the message why (the gains named)."""

    def __init__(self, message: str, t_s: float):
        self.t_s = t_s
        super().__init__(message)


class Guard:
    """A loop's divergence checks (host/csrc/impedance.c hb_imp_guard_*) for one run of
    `controller`: a joint state that is not finite, a joint out of its range, a motor beyond
    SPEED_LIMIT_SHARE of its no-load speed, a current clamped at alternating ends for
    CHATTER_LIMIT_S. The model-only loop runs them in C; a loop over the wire calls check()."""

    def __init__(self, controller: ImpedanceController):
        self.controller = controller
        ctx = RunContext(c=controller.pointer, chatter_limit_s=CHATTER_LIMIT_S)
        for j, (d, lk) in enumerate(zip(controller.drives, controller.chain.links, strict=True)):
            ctx.q_min[j] = lk.min_q if math.isfinite(lk.min_q) else -1e300
            ctx.q_max[j] = lk.max_q if math.isfinite(lk.max_q) else 1e300
            ctx.speed_limit_rad_s[j] = SPEED_LIMIT_SHARE * d.no_load_speed_rad_s
            ctx.chatter_since_s[j] = ctx.last_flip_s[j] = -1.0
        self.ctx = ctx

    @property
    def reason(self) -> str | None:
        """Why the loop diverged (the joint named), None while it has not."""
        why = DIVERGED.get(self.ctx.reason)
        return None if why is None else f"joint {self.ctx.joint + 1}: {why}"

    def error(self, t_s: float) -> Diverged:
        g = self.controller.gains
        return Diverged(f"the loop went unstable at t = {t_s:.3f} s with k = {g.k_n_m:g}, b = "
                        f"{g.b_n_s_m:g}, i = {g.i_n_m_s:g}: {self.reason}", t_s)

    def check_state(self, t_s: float, q, qd) -> None:
        """Diverged if the joints (before a step) show an unstable loop."""
        n = self.controller.chain.n
        if _lib.hb_imp_guard_state(ctypes.byref(self.ctx), _ptr(_dvec(q, n, "q")),
                                   _ptr(_dvec(qd, n, "qd"))):
            raise self.error(t_s)

    def check_currents(self, t_s: float, current_a) -> None:
        """Diverged if the step's currents show an unstable loop."""
        n = self.controller.chain.n
        if _lib.hb_imp_guard_currents(ctypes.byref(self.ctx), float(t_s),
                                      _ptr(_dvec(current_a, n, "current_a"))):
            raise self.error(t_s)


def _dvec(values, n: int, what: str) -> np.ndarray:
    a = np.ascontiguousarray(np.asarray(values, dtype=float).reshape(-1))
    if a.shape != (n,):
        raise UsageError(f"{what} needs {n} values, got shape {np.shape(values)}")
    return a


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(POINTER(c_double))


@dataclass(frozen=True)
class StepOutput:
    """One step: joint torques (N m, before the clamp), motor currents (A, after it), the
    end effector x and its rate, the error e = x_d - x (m), the force F of eq. 12 (N), which
    joints' currents were clamped, and sqrt(det(J J^T)) (0 at a singularity)."""

    tau_nm: np.ndarray
    current_a: np.ndarray
    x_m: np.ndarray
    xdot_m_s: np.ndarray
    error_m: np.ndarray
    force_n: np.ndarray
    saturated: tuple[bool, ...]
    manipulability: float
    external_nm: np.ndarray  # the momentum observer's estimate of the external joint torques
    singular_nm: np.ndarray  # the singularity barrier's torques

    @property
    def current_ma(self) -> list[int]:
        """Goal Current (102) of each axis, mA (rounded; within the clamp by construction)."""
        return [int(round(v * 1000.0)) for v in self.current_a]


@dataclass
class ImpedanceController:
    """The impedance law for `chain` driven by `drives` (one JointDrive per joint). Options:
    gravity (G(q) at the measured joints, default on), friction_share (0..1 of each motor's
    Coulomb friction fed forward while it turns), integral_force_n (the bound of |i Int(e)| per
    axis); the hand-guiding terms of teach mode (host/arm/teach.py): assist (alpha of the
    momentum observer, 0 off) with observer_gain_1_s, singular_w0, singular_torque_nm and
    singular_damping_nm_s (the manipulability barrier, 0 off). host/csrc/impedance.h has the
    equations."""

    chain: SerialChain
    drives: Sequence[JointDrive]
    gains: Gains
    gravity: bool = True
    friction_share: float = 0.0
    friction_speed_rad_s: float = DEFAULT_FRICTION_SPEED_RAD_S
    integral_force_n: float = DEFAULT_INTEGRAL_FORCE_N
    assist: float = 0.0
    observer_gain_1_s: float = DEFAULT_OBSERVER_GAIN_1_S
    singular_w0: float = 0.0
    singular_torque_nm: float = 0.0
    singular_damping_nm_s: float = 0.0
    _ptr: int | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        n = self.chain.n
        if len(self.drives) != n:
            raise ImpedanceError(f"{self.chain.name or 'the arm'} has {n} joints but "
                                 f"{len(self.drives)} drives")
        if n > ARM_MAX_JOINTS:
            raise ImpedanceError(f"the controller holds at most {ARM_MAX_JOINTS} joints, not {n}")
        if not 0.0 <= self.friction_share <= 1.0:
            raise ImpedanceError(f"friction_share must be in [0, 1], not {self.friction_share}")
        for k, d in enumerate(self.drives, start=1):
            if not 0 < d.current_limit_ma <= CURRENT_LIMIT_MAX_MA:
                raise ImpedanceError(f"joint {k}: Current Limit {d.current_limit_ma} mA outside "
                                     f"1..{CURRENT_LIMIT_MAX_MA}")
        self._params = self._make_params()
        self._ptr = _lib.hb_imp_new(ctypes.byref(self._params))
        if not self._ptr:
            raise ImpedanceError("the controller's parameters are not usable (drives, limits, "
                                 "gains, friction speed)")

    @classmethod
    def for_robot(cls, robot, gains: Gains, current_limits_ma: Sequence[int] | None = None,
                  **options) -> ImpedanceController:
        """The controller of a robot description (a built-in name, a file, or a parsed
        motor_models RobotDescription); current limits default to gravity_current_limits_ma."""
        from host.robot import load_description

        desc = robot if hasattr(robot, "model") else load_description(robot)
        chain, model = desc.chain(), desc.model()
        drives = [j.drive for j in model.joints]
        limits = (gravity_current_limits_ma(chain, drives) if current_limits_ma is None
                  else list(current_limits_ma))
        return cls(chain, [JointDrive.of(d, lim) for d, lim in zip(drives, limits, strict=True)],
                   gains, **options)

    def _make_params(self) -> _Params:
        p = _Params(arm=ArmParams.from_chain(self.chain), k_N_m=self.gains.k_n_m,
                    b_N_s_m=self.gains.b_n_s_m, i_N_m_s=self.gains.i_n_m_s,
                    integral_force_N=self.integral_force_n, gravity=int(self.gravity),
                    friction_share=self.friction_share,
                    friction_speed_rad_s=self.friction_speed_rad_s, assist=self.assist,
                    observer_gain_1_s=self.observer_gain_1_s, singular_w0=self.singular_w0,
                    singular_torque_Nm=self.singular_torque_nm,
                    singular_damping_Nm_s=self.singular_damping_nm_s)
        for k, d in enumerate(self.drives):
            p.ratio[k], p.efficiency[k], p.kt_Nm_A[k] = d.ratio, d.efficiency, d.kt_nm_a
            p.tau_c_Nm[k], p.j_motor_kg_m2[k] = d.tau_c_nm, d.j_motor_kg_m2
            p.current_limit_A[k] = d.current_limit_ma / 1000.0
        return p

    def close(self) -> None:
        if self._ptr:
            _lib.hb_imp_free(self._ptr)
            self._ptr = None

    def __del__(self) -> None:
        self.close()

    @property
    def pointer(self) -> int:
        """The C state (hb_imp_t *), for the model-only loop."""
        if not self._ptr:
            raise ValueError("the controller is closed")
        return self._ptr

    def reset(self) -> None:
        """Forget the integral, the differences and the objective: a new run."""
        _lib.hb_imp_reset(self.pointer)

    def set_gains(self, gains: Gains) -> None:
        """New gains from the next step on (the integral is kept)."""
        _lib.hb_imp_set_gains(self.pointer, gains.k_n_m, gains.b_n_s_m, gains.i_n_m_s)
        self.gains = gains

    def step(self, t_s: float, q, qd, x_desired, xd_desired, tau_ff=None) -> StepOutput:
        """One step at time t_s (s) with the joints at q (rad) and qd (rad/s), towards x_desired
        (m) moving at xd_desired (m/s), plus the joint torques tau_ff (N m, e.g. a row of
        feedforward()): the torques and the currents to hold until the next step."""
        n = self.chain.n
        q, qd = _dvec(q, n, "q"), _dvec(qd, n, "qd")
        xd, xdd = _dvec(x_desired, 3, "x_desired"), _dvec(xd_desired, 3, "xd_desired")
        ff = None if tau_ff is None else _ptr(_dvec(tau_ff, n, "tau_ff"))
        current = np.empty(n)
        _lib.hb_imp_step(self.pointer, float(t_s), _ptr(q), _ptr(qd), _ptr(xd), _ptr(xdd), ff,
                         _ptr(current))
        return self._output(current)

    def _last(self) -> _Output:
        out = _Output()
        _lib.hb_imp_output(self.pointer, ctypes.byref(out))
        return out

    def _output(self, current: np.ndarray) -> StepOutput:
        o, n = self._last(), self.chain.n
        return StepOutput(tau_nm=np.array(o.tau_Nm[:n]), current_a=current,
                          x_m=np.array(o.x), xdot_m_s=np.array(o.xdot), error_m=np.array(o.e),
                          force_n=np.array(o.F),
                          saturated=tuple(bool(o.saturated >> k & 1) for k in range(n)),
                          manipulability=o.manipulability,
                          external_nm=np.array(o.external_Nm[:n]),
                          singular_nm=np.array(o.singular_Nm[:n]))

    @property
    def objective_m2_s(self) -> float:
        """Int |x_d - x|^2 dt since the last reset (seed 001 eq. 20), at the steps taken."""
        return self._last().objective_m2_s

    @property
    def saturated_share(self) -> float:
        """The share of the steps since the last reset with a current clamped."""
        o = self._last()
        return o.saturated_steps / o.steps if o.steps else 0.0
