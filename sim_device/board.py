"""The virtual board in lockstep: the host build of the firmware on simulated drives, exactly.

    with Board(axes=3, motor="seed004") as board:
        status = board.transact(packet)   # Dynamixel 2.0 bytes in, the status packet's bytes out
        board.step(0.5)                   # 0.5 s of virtual time
        board.axis_state(0).theta_rad

The board talks to the world only through its wire bytes (write/read), as a real one; everything
else here (axis_state, set_load_torque, inject_encoder_glitch, table_read) is the test bench.
See sim_device/csrc/board.h for the clock, the order of events at a step and the UART pacing.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from dataclasses import dataclass

from motor_models.dc_motor import Drive
from motor_models.presets import get_drive
from sim_device import native
from sim_device.enums import AXIS_HW_ERR_ENCODER
from sim_device.faults import (
    ENDS,
    PTY_KINDS,
    STARTS,
    Fault,
    FaultEvent,
    FaultEventC,
    parse_fault,
)
from sim_device.native import FW_MAX_AXES, AxisStateC, BoardConfig, PlantParams, ThermalC, lib

FAULTS_MAX = 32  # csrc/faults.h SIM_FAULTS_MAX

_HEADER = b"\xff\xff\xfd\x00"
_TX_CHUNK = 65536


@dataclass(frozen=True)
class AxisState:
    """One axis as the test bench sees it: the plant in SI units and counts, the firmware's view."""

    theta_rad: float  # motor shaft
    omega_rad_s: float
    current_A: float
    voltage_V: float  # H-bridge output over the last physics step
    tau_load_Nm: float  # at the motor shaft
    count: int  # the shaft's encoder position, floor(theta * counts_per_rev / 2 pi)
    duty: int  # last PWM the firmware wrote, +-885 = +-100 %
    edges: int  # encoder transitions delivered to the firmware
    glitches: int  # double transitions injected
    present_position: int  # firmware's Present Position (132), counts
    hardware_error_status: int  # firmware's Hardware Error Status (70)
    winding_C: float = 25.0  # the thermal model's winding (the ambient without one), deg C
    housing_C: float = 25.0

    @property
    def encoder_error(self) -> bool:
        return bool(self.hardware_error_status & AXIS_HW_ERR_ENCODER)


def _drives(axes: int, motor: str | Drive | Sequence[str | Drive]) -> list[Drive]:
    if isinstance(motor, (str, Drive)):
        motor = [motor] * axes
    motor = list(motor)
    if len(motor) != axes:
        raise ValueError(f"{axes} axes but {len(motor)} motors given")
    return [get_drive(m) if isinstance(m, str) else m for m in motor]


class LockstepBoard:
    """What every lockstep board shares: its lifetime, the wire bytes it sent, and transact().

    A subclass owns a C board at self._ptr and supplies _free(ptr), _tx_into(buf, cap) -> bytes
    taken, write(data), run_steps(n), time_s and step_s."""

    _ptr = None
    n_axes = 0

    def _init_wire(self) -> None:
        self._rx = bytearray()  # bytes the board sent that the caller has not read yet
        self._txbuf = ctypes.create_string_buffer(_TX_CHUNK)

    # -- lifetime --
    def close(self) -> None:
        if self._ptr:
            self._free(self._ptr)
            self._ptr = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

    @property
    def ptr(self) -> int:
        """The board's pointer for its C API."""
        if not self._ptr:
            raise ValueError("the board is closed")
        return self._ptr

    def step(self, seconds: float) -> None:
        """Advance the virtual clock by seconds (rounded to whole physics steps)."""
        if seconds < 0:
            raise ValueError(f"cannot step back in time ({seconds} s)")
        self.run_steps(round(seconds / self.step_s))

    # -- wire --
    def _pull(self) -> None:
        while n := self._tx_into(self._txbuf, _TX_CHUNK):
            self._rx += self._txbuf.raw[:n]

    def read(self) -> bytes:
        """Every byte the board has transmitted and the caller not read yet."""
        self._pull()
        out = bytes(self._rx)
        self._rx.clear()
        return out

    def _take_packet(self) -> bytes | None:
        start = self._rx.find(_HEADER)
        if start < 0 or len(self._rx) < start + 7:
            return None
        total = 7 + (self._rx[start + 5] | self._rx[start + 6] << 8)
        if len(self._rx) < start + total:
            return None
        packet = bytes(self._rx[start:start + total])
        del self._rx[:start + total]
        return packet

    def transact(self, packet: bytes, timeout_s: float = 0.1) -> bytes:
        """Write packet, then step the clock a physics step at a time until the board has sent one
        complete status packet, and return its bytes (unparsed: framing by header and LEN only).
        Bytes before the packet are dropped; bytes after it stay for read(). TimeoutError after
        timeout_s of virtual time without a complete packet (e.g. a broadcast WRITE)."""
        self.write(packet)
        deadline = self.time_s + timeout_s
        while True:
            self._pull()
            if (status := self._take_packet()) is not None:
                return status
            if self.time_s >= deadline:
                raise TimeoutError(f"no status packet within {timeout_s} s of virtual time")
            self.run_steps(1)

    # -- faults (sim_device/faults.py), on either tier --
    def _init_faults(self, seed: int) -> None:
        self.faults: list[Fault] = []
        self._unplugs: list[Fault] = []  # the link's faults: link_up
        self._unplug_events: list[FaultEvent] = []  # their log, not yet read
        if self._c("set_fault_seed")(self.ptr, seed) != 0:
            raise RuntimeError("the fault seed is set before the first fault")
        self.fault_seed = seed

    def set_fault_seed(self, seed: int) -> None:
        """Every fault's random draws from seed; before the first fault is added."""
        if self.faults:
            raise ValueError("the fault seed is set before the first fault")
        self._init_faults(seed)

    def add_fault(self, fault: str | Fault) -> Fault:
        """Schedule a fault (a SPEC string or a Fault; sim_device/faults.py) from now on;
        ValueError naming what the board cannot take."""
        f = parse_fault(fault) if isinstance(fault, str) else fault
        if f.kind in PTY_KINDS:  # the link's, not the firmware's: link_up says, the link obeys
            self._unplugs.append(f)
            self.faults.append(f)
            self._unplug_events += [FaultEvent(f.start_s, f.kind, None, STARTS, 0.0, "link down"),
                                    FaultEvent(f.end_s, f.kind, None, ENDS, 0.0, "link up")]
            return f
        code = self._c("add_fault")(self.ptr, ctypes.byref(f.to_c(self.n_axes)))
        if code == -2:
            raise ValueError(f"fault {f.spec or f.kind}: {f.kind} needs independent axes (the "
                             "arm plant has no locked joint)")
        if code != 0:
            raise ValueError(f"fault {f.spec or f.kind}: not taken (at most {FAULTS_MAX} "
                             "faults a board, each a value within its kind's range)")
        self.faults.append(f)
        return f

    def fault_events(self) -> list[FaultEvent]:
        """The fault log since the last call: starts, ends and what each fault did, in board
        time (sim_device/faults.py FaultEvent)."""
        out, e = [], FaultEventC()
        while self._c("fault_event")(self.ptr, ctypes.byref(e)):
            out.append(FaultEvent.from_c(e))
        if self._unplug_events:
            now = self.time_s
            out += [u for u in self._unplug_events if u.t_s <= now]
            self._unplug_events = [u for u in self._unplug_events if u.t_s > now]
            out.sort(key=lambda ev: ev.t_s)
        return out

    @property
    def link_up(self) -> bool:
        """False while an `unplug` fault holds the link down (lockstep: the USB adapter gone).
        The lockstep link (host.tuning.lockstep.LockstepTransport) then fails every read and
        write with an I/O error, and opening it again fails until the fault ends."""
        if not self._unplugs:
            return True
        t = self.time_s
        return not any(f.start_s <= t < f.end_s for f in self._unplugs)

    def _set_thermal(self) -> None:
        for k, drive in enumerate(self.drives):
            self._c("set_thermal")(self.ptr, k, ctypes.byref(ThermalC.from_drive(drive)))

    def _axis(self, i: int) -> int:
        if not 0 <= i < self.n_axes:
            raise IndexError(f"axis {i} outside 0..{self.n_axes - 1}")
        return i

    def _take_drives(self, axes: int, motor, arm, physics_dt_s: float | None):
        """Set self.drives from `motor` (a preset name, a Drive, or one of either per axis) and
        check them against the arm; (their shared supply voltage, the physics step bound: None
        is DEFAULT_PHYSICS_DT_S, or sim_device.arm.ARM_PHYSICS_STEP_S with an arm)."""
        self.drives = _drives(axes, motor)
        supplies = {d.motor.V_supply_V for d in self.drives}
        if len(supplies) != 1:
            raise ValueError("the drives of one board need one supply voltage, got "
                             f"{sorted(supplies)}")
        if arm is not None and arm.n != axes:
            raise ValueError(f"the arm has {arm.n} joints but the board {axes} axes")
        if physics_dt_s is None:
            from sim_device.arm import ARM_PHYSICS_STEP_S

            physics_dt_s = DEFAULT_PHYSICS_DT_S if arm is None else ARM_PHYSICS_STEP_S
        return supplies.pop(), physics_dt_s

    # -- the arm (csrc/arm.h), on either tier: the subclass names its C functions by _c(name) --
    arm = None

    def _c(self, name: str):
        raise NotImplementedError

    @staticmethod
    def _plant_params(drives: Sequence[Drive], coupled: bool):
        """plant_params_t[] of the drives; coupled through an arm, J is the rotor + gearbox
        inertia only (sim_device.arm.arm_motor_params): the arm adds its own."""
        if coupled:
            from sim_device.arm import arm_motor_params as make
        else:
            make = PlantParams.from_drive
        return (PlantParams * len(drives))(*(make(d) for d in drives))

    def _attach_arm(self, arm, zero_rad, update_steps: int | None) -> None:
        """Couple the board's axes through arm (a SerialChain) from now on."""
        from sim_device import arm as carm

        steps = carm.default_update_steps(self.step_s) if update_steps is None else update_steps
        self.arm_update_steps = steps
        if self._c("attach_arm")(self.ptr, ctypes.byref(carm.ArmParams.from_chain(arm)),
                                 carm.arm_drives(self.drives, zero_rad), steps) != 0:
            self.close()
            raise ValueError(f"arm {arm.name or ''} cannot be coupled to these drives "
                             "(masses, gear ratios, efficiencies, update steps)")
        self.arm = arm

    def set_end_effector_wrench(self, wrench) -> None:
        """The wrench [Fx, Fy, Fz (N), Mx, My, Mz (N m)] the environment applies to the arm's end
        effector (base frame, moments about the end-effector point) from now on; zeros to let
        go. Only with an arm."""
        if self.arm is None:
            raise ValueError("this board has no arm")
        if len(wrench) != 6:
            raise ValueError(f"a wrench has 6 components, got {len(wrench)}")
        w = (ctypes.c_double * 6)(*[float(v) for v in wrench])
        self._c("set_arm_wrench")(self.ptr, w)

    def arm_joints(self) -> tuple[list[float], list[float]]:
        """The arm's joint positions and rates (rad, rad/s), from the motor shafts."""
        if self.arm is None:
            raise ValueError("this board has no arm")
        q, qd = (ctypes.c_double * self.n_axes)(), (ctypes.c_double * self.n_axes)()
        self._c("arm_joints")(self.ptr, q, qd)
        return list(q), list(qd)

    @property
    def arm_events(self) -> int:
        """Physics steps that took the arm plant's friction event path (csrc/arm.h)."""
        return self._c("arm_events")(self.ptr)


# The physics step bound of a board of uncoupled drives: 20 steps per 1 kHz tick, so an encoder
# edge reaches the firmware within 50 us of the shaft crossing it.
DEFAULT_PHYSICS_DT_S = 50e-6


class Board(LockstepBoard):
    """A virtual board hosting `axes` drives as Dynamixel IDs 1..axes (firmware defaults).

    motor: a preset name (motor_models.presets), a Drive, or one of either per axis; all drives
    share the board's supply, so their V_supply_V must agree. The physics step is the largest step
    <= physics_dt_s that divides the control period; physics_dt_s None: DEFAULT_PHYSICS_DT_S, or
    sim_device.arm.ARM_PHYSICS_STEP_S with an arm. paced_uart: move wire bytes at the link's baud
    rate instead of delivering them at once (csrc/board.h).

    arm: a SerialChain whose joint k axis k drives: the axes are then coupled through the arm's
    rigid-body dynamics (gravity, inertia coupling, Coriolis; csrc/arm.h), each drive's gearbox
    between its motor and its joint; arm_zero_rad[k] is motor k's shaft angle at joint position 0
    (the power-on shaft angle is 0), arm_update_steps the physics steps between evaluations of
    M(q) and the bias (default: every sim_device.arm.ARM_UPDATE_S).

    faults: SPEC strings or Faults (sim_device/faults.py) scheduled from power-on, every random
    draw from fault_seed; add_fault schedules more, fault_events reads the log. The winding
    temperatures follow each motor's thermal data (motor_models.thermal; none: 25 deg C).
    """

    def __init__(self, axes: int = 3, motor: str | Drive | Sequence[str | Drive] = "seed004",
                 control_hz: float = 1000.0, physics_dt_s: float | None = None,
                 paced_uart: bool = False, arm=None, arm_zero_rad: Sequence[float] | None = None,
                 arm_update_steps: int | None = None, faults: Sequence[str | Fault] = (),
                 fault_seed: int = 0) -> None:
        self._ptr = None
        if not isinstance(axes, int) or not 1 <= axes <= FW_MAX_AXES:
            raise ValueError(f"axes must be 1..{FW_MAX_AXES} (FW_MAX_AXES), got {axes!r}")
        v_supply_V, physics_dt_s = self._take_drives(axes, motor, arm, physics_dt_s)
        cfg = BoardConfig(n_axes=axes, control_hz=control_hz, physics_dt_max_s=physics_dt_s,
                          v_supply_V=v_supply_V, paced_uart=int(paced_uart))
        params = self._plant_params(self.drives, arm is not None)
        err = ctypes.c_char_p()
        self._ptr = lib.sim_board_new(ctypes.byref(cfg), params, ctypes.byref(err))
        if not self._ptr:
            raise ValueError(err.value.decode())
        if arm is not None:
            self._attach_arm(arm, arm_zero_rad, arm_update_steps)
        self.n_axes = axes
        self._init_wire()
        self._set_thermal()
        self._init_faults(fault_seed)
        for f in faults:
            self.add_fault(f)

    def _free(self, ptr) -> None:
        lib.sim_board_free(ptr)

    def _c(self, name: str):
        return getattr(lib, "sim_board_" + name)

    # -- clock --
    @property
    def time_s(self) -> float:
        return lib.sim_board_time_s(self.ptr)

    @property
    def steps(self) -> int:
        return lib.sim_board_steps(self.ptr)

    @property
    def step_s(self) -> float:
        """The physics step h."""
        return lib.sim_board_step_s(self.ptr)

    @property
    def tick_s(self) -> float:
        """The control period (firmware tick)."""
        return lib.sim_board_tick_s(self.ptr)

    def run_steps(self, n: int) -> None:
        lib.sim_board_run(self.ptr, n)

    # -- wire --
    def write(self, data: bytes) -> None:
        """Bytes into the board's UART at the current virtual time."""
        data = bytes(data)
        lib.sim_board_rx(self.ptr, data, len(data))

    def _tx_into(self, buf, cap: int) -> int:
        return lib.sim_board_tx(self.ptr, buf, cap)

    @property
    def baud(self) -> int:
        """The link rate the firmware configured, bit/s."""
        return lib.sim_board_baud(self.ptr)

    @property
    def resets(self) -> int:
        """The firmware's restarts since power-on (a brown-out's)."""
        return lib.sim_board_resets(self.ptr)

    @property
    def tx_dropped(self) -> int:
        """Bytes the firmware sent while the board's TX queue was full."""
        return lib.sim_board_tx_dropped(self.ptr)

    # -- CAN --
    def can_write(self, cob_id: int, data: bytes = b"") -> None:
        """One CAN frame (11-bit identifier, 0..8 bytes) into the firmware at the current virtual
        time."""
        data = bytes(data)
        if lib.sim_board_can_rx(self.ptr, cob_id, data, len(data)) != 0:
            raise ValueError(f"not a classic CAN frame: id {cob_id:#x}, {len(data)} bytes")

    def can_read(self) -> list[tuple[int, bytes]]:
        """Every CAN frame the firmware has sent and the caller not read yet: (cob_id, data)."""
        frames = []
        cob_id = ctypes.c_uint32()
        while (n := lib.sim_board_can_tx(self.ptr, ctypes.byref(cob_id), self._txbuf)) >= 0:
            frames.append((cob_id.value, self._txbuf.raw[:n]))
        return frames

    @property
    def can_tx_dropped(self) -> int:
        """CAN frames the firmware sent while the board's CAN TX queue was full."""
        return lib.sim_board_can_tx_dropped(self.ptr)

    # -- test bench --
    def axis_state(self, i: int) -> AxisState:
        s = AxisStateC()
        lib.sim_board_axis_state(self.ptr, self._axis(i), ctypes.byref(s))
        return AxisState(theta_rad=s.theta_rad, omega_rad_s=s.omega_rad_s, current_A=s.current_A,
                         voltage_V=s.voltage_V, tau_load_Nm=s.tau_load_Nm, count=s.count,
                         duty=s.duty, edges=s.edges, glitches=s.glitches,
                         present_position=s.present_position,
                         hardware_error_status=s.hardware_error_status, winding_C=s.winding_C,
                         housing_C=s.housing_C)

    def table_read(self, i: int, address: int, size: int, signed: bool = False) -> int:
        """An item of axis i's control table, straight from the firmware (not over the wire)."""
        raw = lib.sim_board_table_read(self.ptr, self._axis(i), address, size)
        if signed and raw >= 1 << (8 * size - 1):
            raw -= 1 << (8 * size)
        return raw

    def set_load_torque(self, i: int, tau_Nm: float) -> None:
        """Constant load torque at axis i's motor shaft (N m; positive opposes forward rotation)."""
        lib.sim_board_set_load_torque(self.ptr, self._axis(i), tau_Nm)

    def inject_encoder_glitch(self, i: int) -> None:
        """A noise spike on axis i's encoder: both channels flip and flip back (csrc/board.h)."""
        lib.sim_board_inject_encoder_glitch(self.ptr, self._axis(i))

    # -- the virtual hand (sim_device.hand, csrc/arm.h) --
    _hand = None

    def attach_hand(self, hand) -> None:
        """The virtual hand (a sim_device.hand.VirtualHand) is attached: it takes hold of the
        arm's end effector hand.start_s later, where it is then, and moves it along its script,
        in step with the plant, also while the board is served in realtime; hand_log() reads
        what it did. Only with an arm."""
        from sim_device import arm as carm  # noqa: F401  (binds the hand's C functions)
        from sim_device.hand import HandRecorder

        if self.arm is None:
            raise ValueError("this board has no arm for a hand to hold")
        recorder = HandRecorder(hand, self.step_s, self.arm_update_steps)
        if lib.sim_board_attach_hand(self.ptr, ctypes.byref(recorder.params), recorder.pointer,
                                     recorder.capacity) != 0:
            raise ValueError("the hand's parameters are not usable")
        self._hand = recorder  # its log buffer lives as long as the hand holds on
        self._released_rows = 0

    def release_hand(self) -> None:
        """The hand lets go of the arm (no force from now on); its log stays readable."""
        if self._hand is not None:
            self._released_rows = self._hand_rows()
            lib.sim_board_release_hand(self.ptr)

    def _hand_rows(self) -> int:
        return lib.sim_board_hand_log_rows(self.ptr)

    def hand_log(self):
        """The hand's log so far (sim_device.hand.HandLog); ValueError without a hand."""
        if self._hand is None:
            raise ValueError("no hand holds this arm")
        rows = self._hand_rows() or self._released_rows
        return self._hand.log(rows)

    def bench_control_tick_ns(self, n: int = 100_000) -> float:
        """Mean native cost of one fw_control_tick (all axes) over n ticks in ns, timed in C with
        CLOCK_MONOTONIC. Runs n extra ticks on the firmware state without advancing the clock or
        the plant."""
        return lib.sim_board_bench_control_tick_ns(self.ptr, n)


__all__ = ["AxisState", "Board", "FW_MAX_AXES", "native"]
