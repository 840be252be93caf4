"""The arm in C (sim_device/csrc/arm.h): rigid-body dynamics of a SerialChain and the arm plant that
couples every joint's motor and gearbox to it.

    tau = inverse_dynamics(chain, q, qd, qdd, f_ext)      # the C RNEA (checked against
    M = mass_matrix(chain, q)                             #   motor_models.dynamics)
    plant = ArmPlant(chain, drives, step_s=50e-6)         # no firmware: the caller holds V
    q, qd, i = plant.run([2.0, 3.0, 1.0], steps=2000)
    plant.attach_hand(load_hand("seed000"))               # the virtual hand (sim_device.hand)
    run = plant.run_controlled(fn, ctx, v_supply_V=48.0, period_steps=20, periods=500)

The board uses the same plant when it is given an arm (Board(..., arm=chain)); see arm.h for the
coupling and its discretisation. This module binds the C and knows no board; sim_device.robot
assembles a board from a robot description.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from ctypes import POINTER, c_double, c_int, c_uint32, c_uint64, c_void_p
from dataclasses import dataclass

import numpy as np

from motor_models.dc_motor import Drive
from motor_models.kinematics import SerialChain
from motor_models.rigid_body_c import ARM_MAX_JOINTS, ArmParams  # noqa: F401 (re-exported)
from sim_device.hand import HandLog, HandParams, HandRecorder, VirtualHand
from sim_device.native import PlantParams, lib

# M(q) and the bias are evaluated every ARM_UPDATE_S (40 physics steps at 50 us): the arm moves on
# a time scale of tens of ms. tests/test_arm_plant.py states the accuracy, benchmarks/bench_arm.py
# the cost (an evaluation costs about as much as 20 physics steps of three axes).
ARM_UPDATE_S = 2e-3

# The coupled plant's physics step by default (a board without an arm keeps Board's 50 us). The
# error of the coupled scheme is set by ARM_UPDATE_S, not by the step: against solve_ivp over the
# fast move of tests/test_arm_plant.py the joint error is 3.93e-5 rad at 50 us, 4.09e-5 at 100 us
# (+4 %), 4.42e-5 at 200 us (+12 %); the current is integrated exactly for any step (so the motors'
# electrical time constants set no bound); under the firmware a profile move at 50 and at 100 us
# ends on the same counts and differs by at most one count on the way (tests/test_arm_plant.py).
# Half the steps is 1.4 times the arm emulator's real-time factor (benchmarks/bench_arm.py).
ARM_PHYSICS_STEP_S = 100e-6


def default_update_steps(step_s: float, update_s: float = ARM_UPDATE_S) -> int:
    """Physics steps between evaluations of the arm terms."""
    return max(1, round(update_s / step_s))

class ArmDrive(ctypes.Structure):
    """arm_drive_t: a joint's gearbox and the motor angle at q = 0."""

    _fields_ = [("ratio", c_double), ("efficiency", c_double), ("theta_zero_rad", c_double)]


_SIGNATURES = {
    "sim_arm_inverse_dynamics": (c_int, [POINTER(ArmParams), POINTER(c_double), POINTER(c_double),
                                         POINTER(c_double), POINTER(c_double), POINTER(c_double)]),
    "sim_arm_mass_matrix": (c_int, [POINTER(ArmParams), POINTER(c_double), POINTER(c_double)]),
    "sim_arm_bench_eval_ns": (c_double, [POINTER(ArmParams), POINTER(c_double), POINTER(c_double),
                                         c_uint32]),
    "sim_arm_plant_new": (c_void_p, [POINTER(ArmParams), POINTER(ArmDrive), POINTER(PlantParams),
                                     c_double, c_uint32, POINTER(c_double)]),
    "sim_arm_plant_free": (None, [c_void_p]),
    "sim_arm_plant_set_wrench": (None, [c_void_p, POINTER(c_double)]),
    "sim_arm_plant_run": (None, [c_void_p, POINTER(c_double), c_uint32, POINTER(c_double),
                                 POINTER(c_double), POINTER(c_double)]),
    "sim_arm_plant_events": (c_uint64, [c_void_p]),
    "sim_arm_plant_time_s": (c_double, [c_void_p]),
    "sim_arm_plant_attach_hand": (c_int, [c_void_p, POINTER(HandParams), POINTER(c_double),
                                          c_uint32]),
    "sim_arm_plant_hand_log_rows": (c_uint32, [c_void_p]),
    "sim_arm_plant_run_controlled": (c_uint32, [c_void_p, c_double, c_void_p, c_void_p, c_uint32,
                                                c_uint32, POINTER(c_double), POINTER(c_double),
                                                POINTER(c_double), POINTER(c_double),
                                                POINTER(c_double)]),
    "sim_board_attach_hand": (c_int, [c_void_p, POINTER(HandParams), POINTER(c_double),
                                      c_uint32]),
    "sim_board_release_hand": (c_int, [c_void_p]),
    "sim_board_hand_log_rows": (c_uint32, [c_void_p]),
    "sim_board_attach_arm": (c_int, [c_void_p, POINTER(ArmParams), POINTER(ArmDrive), c_uint32]),
    "sim_board_set_arm_wrench": (c_int, [c_void_p, POINTER(c_double)]),
    "sim_board_arm_joints": (c_int, [c_void_p, POINTER(c_double), POINTER(c_double)]),
    "sim_board_arm_events": (c_uint64, [c_void_p]),
}
for _name, (_restype, _argtypes) in _SIGNATURES.items():
    _fn = getattr(lib, _name)
    _fn.restype = _restype
    _fn.argtypes = _argtypes


def _vec(values, n: int, what: str):
    a = np.ascontiguousarray(np.asarray(values, dtype=float).reshape(-1))
    if a.shape != (n,):
        raise ValueError(f"{what} needs {n} values, got shape {np.shape(values)}")
    return a, a.ctypes.data_as(POINTER(c_double))


def arm_motor_params(drive: Drive) -> PlantParams:
    """A drive's motor for the arm plant: J is the rotor + gearbox inertia; the arm adds its own."""
    p = PlantParams.from_drive(drive)
    p.J_kg_m2 = drive.motor.J_kg_m2 + drive.gearbox.J_input_kg_m2
    return p


def arm_drives(drives: Sequence[Drive], zero_rad: Sequence[float] | None = None):
    """arm_drive_t[] of the drives; zero_rad[k]: motor shaft angle at joint position 0."""
    zero = [0.0] * len(drives) if zero_rad is None else list(zero_rad)
    return (ArmDrive * len(drives))(
        *(ArmDrive(d.gearbox.ratio, d.gearbox.efficiency, z) for d, z in zip(drives, zero,
                                                                             strict=True)))


def inverse_dynamics(chain: SerialChain, q, qd, qdd, f_ext=None) -> np.ndarray:
    """tau = M qdd + C qd + G - J^T f_ext of one configuration, computed in C."""
    n = chain.n
    params = ArmParams.from_chain(chain)
    tau = np.empty(n)
    (_, pq), (_, pqd), (_, pqdd) = (_vec(v, n, name) for v, name in
                                    ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    pf = None if f_ext is None else _vec(f_ext, 6, "f_ext")[1]
    lib.sim_arm_inverse_dynamics(ctypes.byref(params), pq, pqd, pqdd, pf,
                                 tau.ctypes.data_as(POINTER(c_double)))
    return tau


def mass_matrix(chain: SerialChain, q) -> np.ndarray:
    """M(q) of one configuration, computed in C (composite-rigid-body algorithm)."""
    n = chain.n
    params = ArmParams.from_chain(chain)
    M = np.empty((n, n))
    lib.sim_arm_mass_matrix(ctypes.byref(params), _vec(q, n, "q")[1],
                            M.ctypes.data_as(POINTER(c_double)))
    return M


def bench_eval_ns(chain: SerialChain, n: int = 200_000) -> float:
    """Mean cost (ns) of one evaluation of the arm terms in C: kinematics, M(q) and the bias."""
    params = ArmParams.from_chain(chain)
    q = np.full(chain.n, 0.3)
    qd = np.full(chain.n, 0.1)
    return lib.sim_arm_bench_eval_ns(ctypes.byref(params), q.ctypes.data_as(POINTER(c_double)),
                                     qd.ctypes.data_as(POINTER(c_double)), n)


@dataclass(frozen=True)
class ControlledRun:
    """What ArmPlant.run_controlled did: the periods completed and, when logged, each period's
    joints q, qd (rad, rad/s), motor currents (A) and terminal voltages (V) at its start, (K, n)
    each; energy_J: each motor's electrical energy Int V i dt over the run."""

    periods: int
    q: np.ndarray | None
    qd: np.ndarray | None
    current_A: np.ndarray | None
    voltage_V: np.ndarray | None
    energy_J: np.ndarray


class ArmPlant:
    """The coupled arm plant on its own (no firmware): the caller holds the terminal voltages.
    drives[k] drives joint k; the arm starts at rest at q0 (default 0)."""

    def __init__(self, chain: SerialChain, drives: Sequence[Drive], step_s: float = 50e-6,
                 update_steps: int | None = None, q0=None) -> None:
        self._ptr = None
        if len(drives) != chain.n:
            raise ValueError(f"{chain.n} joints but {len(drives)} drives")
        self.chain, self.drives, self.step_s = chain, list(drives), step_s
        self.n = chain.n
        self._hand = None
        params = ArmParams.from_chain(chain)
        motors = (PlantParams * self.n)(*(arm_motor_params(d) for d in drives))
        q0p = None if q0 is None else _vec(q0, self.n, "q0")[1]
        if update_steps is None:
            update_steps = default_update_steps(step_s)
        self.update_steps = update_steps
        self._ptr = lib.sim_arm_plant_new(ctypes.byref(params), arm_drives(drives), motors,
                                          step_s, update_steps, q0p)
        if not self._ptr:
            raise ValueError("the arm plant's parameters are not usable (masses, drives, step)")

    def close(self) -> None:
        if self._ptr:
            lib.sim_arm_plant_free(self._ptr)
            self._ptr = None

    def __del__(self) -> None:
        self.close()

    def set_wrench(self, f_ext) -> None:
        """The wrench [F; moment] on the end effector (base frame, N and N m) from now on."""
        lib.sim_arm_plant_set_wrench(self._ptr, _vec(f_ext, 6, "f_ext")[1])

    @property
    def events(self) -> int:
        """Steps that took the friction event path (stiction, reversals)."""
        return lib.sim_arm_plant_events(self._ptr)

    @property
    def time_s(self) -> float:
        """The plant's time since it was made."""
        return lib.sim_arm_plant_time_s(self._ptr)

    def attach_hand(self, hand: VirtualHand) -> None:
        """The virtual hand is attached: it takes hold of the end effector hand.start_s later and
        moves it along its script (csrc/arm.h); hand_log() reads what it did."""
        recorder = HandRecorder(hand, self.step_s, self.update_steps)
        if lib.sim_arm_plant_attach_hand(self._ptr, ctypes.byref(recorder.params),
                                         recorder.pointer, recorder.capacity) != 0:
            raise ValueError("the hand's parameters are not usable")
        self._hand = recorder

    def hand_log(self) -> HandLog:
        """The hand's log so far; ValueError without a hand."""
        if getattr(self, "_hand", None) is None:
            raise ValueError("no hand holds this arm")
        return self._hand.log(lib.sim_arm_plant_hand_log_rows(self._ptr))

    def run_controlled(self, controller, ctx, v_supply_V: float, period_steps: int,
                       periods: int, log: bool = True) -> ControlledRun:
        """periods periods of period_steps steps under the C controller `controller` (the
        address of an arm_controller_fn, csrc/arm.h) with its context `ctx` (an address), the
        motors' currents held by the ideal current drive within +-v_supply_V. The run stops
        early when the controller says so. With log, each period's joints, currents and
        voltages (before the controller's call) are returned."""
        n = self.n
        out = [np.empty((periods, n)) for _ in range(4)] if log else [None] * 4
        energy = np.zeros(n)
        ptrs = [None if a is None else a.ctypes.data_as(POINTER(c_double)) for a in out]
        done = lib.sim_arm_plant_run_controlled(self._ptr, v_supply_V, controller, ctx,
                                                period_steps, periods, *ptrs,
                                                energy.ctypes.data_as(POINTER(c_double)))
        if log:
            out = [a[:done] for a in out]
        return ControlledRun(done, *out, energy_J=energy)

    def run(self, V, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """steps steps at terminal voltages V (n); q, qd (joint) and motor currents after each
        step, each (steps, n)."""
        Va, pV = _vec(V, self.n, "V")
        out = [np.empty((steps, self.n)) for _ in range(3)]
        lib.sim_arm_plant_run(self._ptr, pV, steps,
                              *(a.ctypes.data_as(POINTER(c_double)) for a in out))
        return out[0], out[1], out[2]
