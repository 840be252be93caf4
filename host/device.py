"""The device API, python-can style: connect, use as a context manager, talk to axes by ID.

import host
with host.connect("/dev/pts/3") as dev:           # scans the bus; joint units from the
    dev.enable()                                   # built-in robot description
    dev.sync_goals_rad({1: 0.5, 2: -0.25, 3: 1.0})
    dev.wait_reached(tol=20, timeout=5)
    print(dev.read_state())                        # {1: AxisState(id=1, position=10757, ...)}

This module is the face-neutral base, as python-can's BusABC: Device holds the axes a scan found,
checks goals against the joints' limits and waits for them; each protocol face implements how
goals are sent and state is read (host.dynamixel.device.DynamixelDevice: SYNC_WRITE / SYNC_READ;
host.canopen.device.CanDevice: RPDO / TPDO), over a client of the small surface host.client.Client
names. host.connect picks the face.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from host import control_table as ct
from host import enums
from host.client import Client, PingInfo, check_read_back
from host.errors import (
    ANY_ID,
    AxisFailed,
    CorruptResponse,
    DeviceError,
    NoResponse,
    UnknownAxis,
    UsageError,
    ValueOutOfRange,
    VerifyError,
    WaitTimeout,
    hardware_error_text,
)
from host.robot import Joint, Robot
from host.tuning.lockstep import clock_of

# Operating Mode (11) values (firmware/core/enums.def).
MODES = enums.AXIS_MODES
MODE_NAMES = {v: k for k, v in MODES.items()}


@dataclass(frozen=True)
class AxisState:
    """One axis sampled at host time `t` (time.monotonic()); device units unless named."""

    id: int
    position: int  # counts
    velocity: int  # counts/s
    pwm: int | None  # 885 = 100 %; None over CAN (no 402 object)
    current: int | None  # mA; None over CAN
    moving: bool
    hardware_error: int  # Hardware Error Status bits (0 unless the status' alert bit was set)
    t: float
    joint: Joint | None = None

    @property
    def position_rad(self) -> float | None:
        return None if self.joint is None else self.joint.to_rad(self.position)

    @property
    def velocity_rad_s(self) -> float | None:
        return None if self.joint is None else self.joint.velocity_to_rad_s(self.velocity)

    def as_dict(self) -> dict:
        """The `hilbridge state --json` shape of one axis."""
        d = {
            "id": self.id,
            "position": self.position,
            "velocity": self.velocity,
            "pwm": self.pwm,
            "hardware_error": self.hardware_error,
        }
        if self.joint is not None:
            d["position_rad"] = self.position_rad
            d["velocity_rad_s"] = self.velocity_rad_s
        return d


class Axis:
    """One axis (Dynamixel ID) of a Device; `joint` converts radians when a description applies."""

    def __init__(self, device: Device, dxl_id: int, info: PingInfo, joint: Joint | None):
        self.device = device
        self.id = dxl_id
        self.info = info
        self.joint = joint

    def __repr__(self) -> str:
        joint = f" joint={self.joint.name}" if self.joint else ""
        return f"<Axis {self.id}{joint}>"

    @property
    def _client(self) -> Client:
        return self.device.client

    def read(self, item: str) -> int:
        return self._client.read_item(self.id, item)

    def write(self, item: str, value: int, verify: bool = False) -> None:
        """Write an item (raw units); verify: read it back, VerifyError when it differs."""
        self._client.write_item(self.id, item, value, verify=verify)

    def enable(self) -> None:
        self.write("torque_enable", 1)

    def disable(self) -> None:
        self.write("torque_enable", 0)

    def mode(self) -> str:
        value = self.read("operating_mode")
        return MODE_NAMES.get(value, str(value))

    def set_mode(self, mode: str | int) -> None:
        """Operating Mode is an EEPROM item: torque is switched off for the write and then
        restored to what it was."""
        value = MODES.get(mode, mode) if isinstance(mode, str) else mode
        if value not in MODE_NAMES:
            raise UsageError(f"unknown mode {mode!r} (known: {', '.join(MODES)})")
        torque = self.read("torque_enable")
        if torque:
            self.disable()
        self.write("operating_mode", value)
        if torque:
            self.enable()

    def goal_position(self, counts: int | None = None, *, rad: float | None = None,
                      verify: bool = False) -> int:
        """Send one Goal Position (WRITE, answered) in counts or joint radians; returns counts.
        verify: read it back (VerifyError when the axis holds another)."""
        counts = self.device.goal_counts(self.id, counts, rad=rad)
        self.write("goal_position", counts, verify=verify)
        self.device.goals[self.id] = counts
        return counts

    def goal_velocity(self, counts_per_s: int) -> None:
        self.write("goal_velocity", counts_per_s)

    def state(self) -> AxisState:
        return self.device.read_state([self.id])[self.id]

    def hardware_error(self) -> int:
        return self.read("hardware_error_status")

    def wait_reached(self, tol: float = 20, timeout: float = 5.0, **kw) -> AxisState:
        return self.device.wait_reached(ids=[self.id], tol=tol, timeout=timeout, **kw)[self.id]


@dataclass
class _Checked:
    """What a wait has read back of its axes: the hardware error values whose torque was read,
    the axes whose held goal was."""

    errors: dict[int, int] = field(default_factory=dict)
    goals: set[int] = field(default_factory=set)


def axis_failures(call: Callable, *args):
    """call(*args), an error of one axis (no answer after the client's retries, a broken one,
    a refusal in its status) raised as AxisFailed naming the axis and the reason: what a goal
    sequence reports."""
    try:
        return call(*args)
    except (NoResponse, CorruptResponse, DeviceError) as exc:
        dxl_id = getattr(exc, "id", None)
        if dxl_id is None or dxl_id == ANY_ID:
            raise
        raise AxisFailed(dxl_id, failure_reason(exc)) from exc


def failure_reason(exc: Exception) -> str:
    """What went wrong with an axis, in the words of a goal sequence's error."""
    if isinstance(exc, NoResponse):
        tries = f"after {exc.tries} tries" if exc.tries > 1 else (
            f"within {exc.timeout_s * 1000:.0f} ms")
        return f"no status to {exc.instruction} {tries}"
    if isinstance(exc, DeviceError):
        return f"{exc.instruction} refused: {exc.meaning}" + (
            " (alert: hardware error status set)" if exc.alert else "")
    text = str(exc)
    return text.split(": ", 1)[1] if text.startswith("ID ") else text


class Device:
    """The axes of one bus that answered the scan (or were pinged by `ids`), seen through a
    protocol client. A face subclasses it and implements _send_goals, read_state and
    set_watchdog; everything else is the same on every face."""

    #: how the face's scan is named when no axis answers it
    scan_name = "scan"

    def __init__(
        self,
        client: Client,
        robot: Robot | None = None,
        ids: Iterable[int] | None = None,
        scan_timeout_s: float = 0.05,
    ):
        self.client = client
        infos = [client.ping(i) for i in ids] if ids is not None else client.scan(scan_timeout_s)
        if not infos:
            channel = client.transport.channel
            raise NoResponse(ANY_ID, f"{self.scan_name} on {channel}", scan_timeout_s)
        self.robot = robot
        self.axes: dict[int, Axis] = {
            info.id: Axis(self, info.id, info, robot.get(info.id) if robot else None)
            for info in infos
        }
        self.goals: dict[int, int] = {}  # last Goal Position sent per ID (counts)

    def __repr__(self) -> str:
        return f"<Device {self.client.transport.channel} axes={list(self.axes)}>"

    @classmethod
    def open_client(cls, port: str | None, *, timeout_s: float, **link_options) -> Client:
        """The face's client on `port`, its link opened with the face's link options (what
        host.connect hands a face)."""
        raise NotImplementedError

    def axis(self, dxl_id: int) -> Axis:
        try:
            return self.axes[dxl_id]
        except KeyError:
            raise UnknownAxis(dxl_id, list(self.axes)) from None

    def _ids(self, ids: Iterable[int] | None) -> list[int]:
        if ids is None:
            return list(self.axes)
        ids = list(ids)
        for i in ids:
            self.axis(i)
        return ids

    def goal_counts(self, dxl_id: int, counts: int | None = None, *,
                    rad: float | None = None) -> int:
        """Goal Position counts of a goal given in counts or in joint radians (one of them),
        refused (ValueOutOfRange) outside the joint's limits and the item's range; nothing is
        sent."""
        joint = self.axis(dxl_id).joint
        if (counts is None) == (rad is None):
            raise UsageError("give the goal in counts or in rad, not both")
        if rad is not None:
            if joint is None:
                raise UsageError(f"ID {dxl_id} has no joint description: give counts")
            return joint.to_counts(rad)
        counts = ct.GOAL_POSITION.check(counts)
        if joint is not None and joint.min_rad is not None:
            lo, hi = joint.to_counts(joint.min_rad), joint.to_counts(joint.max_rad)
            if not lo <= counts <= hi:
                raise ValueOutOfRange(
                    f"joint {joint.name} (ID {dxl_id}) goal", counts, lo, hi, "counts"
                )
        return counts

    def enable(self, ids: Iterable[int] | None = None) -> None:
        for i in self._ids(ids):
            self.axes[i].enable()

    def disable(self, ids: Iterable[int] | None = None) -> None:
        for i in self._ids(ids):
            self.axes[i].disable()

    def sync_goals(self, goals: Mapping[int, int], verify: bool = False) -> None:
        """Goal Position (counts) for several axes at once, without an answer: limits are
        checked here, before anything is sent. verify: read the goals back, VerifyError naming
        the first axis whose Goal Position holds another value (lost, clamped or refused)."""
        counts = {i: self.goal_counts(i, c) for i, c in goals.items()}
        self._send_goals(counts)
        self.goals.update(counts)
        if verify:
            held = self.read_goals(counts)
            for i, c in counts.items():
                check_read_back(i, ct.GOAL_POSITION, c, held[i])

    def read_goals(self, ids: Iterable[int]) -> dict[int, int]:
        """The Goal Position each axis holds (counts)."""
        return {i: self.client.read_item(i, ct.GOAL_POSITION) for i in ids}

    def sync_goals_rad(self, goals: Mapping[int, float]) -> dict[int, int]:
        """sync_goals of joint angles (rad); returns the counts sent."""
        counts = {i: self.goal_counts(i, rad=r) for i, r in goals.items()}
        self._send_goals(counts)
        self.goals.update(counts)
        return counts

    def _send_goals(self, counts: Mapping[int, int]) -> None:
        """The face's goal-sending step: counts, already checked, to their axes at once."""
        raise NotImplementedError

    def read_state(self, ids: Iterable[int] | None = None) -> dict[int, AxisState]:
        """The state of the axes (default: all), sampled together."""
        raise NotImplementedError

    def set_watchdog(self, timeout_s: float, ids: Iterable[int] | None = None) -> None:
        """Stop the axes when the host is silent for timeout_s (0 disables it and clears a
        tripped watchdog)."""
        raise NotImplementedError

    def wait_reached(
        self,
        goals: Mapping[int, int] | None = None,
        tol: float | Mapping[int, float] = 20,
        timeout: float = 5.0,
        ids: Iterable[int] | None = None,
        poll_s: float = 0.01,
        on_poll: Callable[[dict[int, AxisState], float], None] | None = None,
    ) -> dict[int, AxisState]:
        """Poll read_state until every axis is within tol counts (one for all, or per ID) of its
        goal (default: the goals last sent), sleeping poll_s between polls. on_poll(states,
        elapsed_s) sees every poll. Raises WaitTimeout after timeout seconds -- of the device's
        own time on a lockstep board (host.tuning.lockstep.clock_of): there the host's time says
        nothing of how far the board has run.

        An axis that cannot get there fails the wait at once with AxisFailed naming it and the
        reason: a hardware error that switched its torque off, a goal this device sent that the
        axis does not hold (lost on the wire: sent once more as an answered WRITE, then read
        back) or refuses, an axis that no longer answers (after the client's retries)."""
        if goals is None:
            ids = self._ids(ids if ids is not None else self.goals)
            missing = [i for i in ids if i not in self.goals]
            if missing:
                raise UsageError(f"no goal sent to ID(s) {missing}: pass goals=")
            goals = {i: self.goals[i] for i in ids}
        tols = tol if isinstance(tol, Mapping) else dict.fromkeys(goals, tol)
        bad = {i: t for i, t in tols.items() if not t >= 0}
        if bad:
            raise UsageError(f"tol must be zero or more counts, got {bad}")
        if not timeout >= 0:
            raise UsageError(f"timeout must be zero or more seconds, got {timeout!r}")
        clock = clock_of(self.client.transport)  # a lockstep board's time, or the wall's
        start = clock.now()
        checked = _Checked()
        while True:
            states = axis_failures(self.read_state, goals)
            elapsed = clock.now() - start
            if on_poll is not None:
                on_poll(states, elapsed)
            errors = {i: abs(states[i].position - g) for i, g in goals.items()}
            if all(e <= tols[i] for i, e in errors.items()):
                return states
            for i, g in goals.items():
                if errors[i] > tols[i]:
                    axis_failures(self._check_axis, i, g, states[i], checked)
            if elapsed >= timeout:
                worst = max(errors, key=errors.get)
                hw = states[worst].hardware_error
                raise WaitTimeout(
                    f"goal not reached within {timeout:g} s: ID {worst} is {errors[worst]} counts "
                    f"from {goals[worst]} (tolerance {tols[worst]:g})"
                    + (f"; {self.hardware_error_text(hw)}" if hw else "")
                )
            clock.sleep(poll_s)

    def _check_axis(self, i: int, goal: int, state: AxisState, checked: _Checked) -> None:
        """AxisFailed when axis i, not at `goal`, cannot get there: a hardware error with its
        torque off, or a goal it does not take. A goal this device sent that the axis, at rest,
        does not hold (its SYNC_WRITE lost) is sent again once, answered and read back. Each
        costs a read once a wait (the torque again when the error bits change)."""
        hw = state.hardware_error
        if hw and checked.errors.get(i) != hw:
            checked.errors[i] = hw  # (a bit in Shutdown switches torque off in the same tick)
            if not self.client.read_item(i, ct.TORQUE_ENABLE):
                raise AxisFailed(i, f"{self.hardware_error_text(hw)}, torque off: stopped at "
                                    f"{state.position}, goal {goal}")
        if state.moving or i in checked.goals or self.goals.get(i) != goal:
            return
        checked.goals.add(i)
        held = self.read_goals([i])[i]
        if held != goal:
            try:
                self.axes[i].write(ct.GOAL_POSITION.name, goal, verify=True)
            except VerifyError as exc:
                raise AxisFailed(i, f"goal {goal} not taken: Goal Position reads {exc.read}"
                                 ) from None

    @staticmethod
    def hardware_error_text(status: int) -> str:
        """The face's words for an axis' hardware error value (AxisState.hardware_error)."""
        return hardware_error_text(status)

    def close(self) -> None:
        self.client.close()

    def __enter__(self) -> Device:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
