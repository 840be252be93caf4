"""The tuner's experiments on a device, through the wire only (a host.device.Device: Dynamixel 2.0).

Every sample is one READ of Realtime Tick (120) .. Present Position (132..135): the device's own ms
tick, its Present PWM and Present Position, read back to back, so the record's time base is the
firmware's control tick (1 ms) whatever the link's latency, and the samples line up tick for tick
with host.tuning.predict. A tick the host did not manage to sample is missing from the record
(never invented); the open-loop step and the relay test, which want uniform samples, interpolate
the position linearly between sampled ticks and hold the PWM.

    open_loop_step(pwm, t_end)   Operating Mode 16: Goal PWM 0 -> pwm at t = 0, Present Position
                                 recorded for t_end s  ->  (t, counts)        (methods.zn-open)
    relay(d, eps)                the relay runs on the host: read the position, write Goal PWM +-d
                                 when the error leaves +-eps (hysteresis)  ->  RelayResult (relay)
    step(pid, step_counts, t_end)  gains to the table (gains.PID.to_table), Operating Mode 3 with
                                 no profile (Profile Velocity 0), a position step  ->  Response

The relay loop passes through the link, so it contains the host's sampling delay (a lockstep
device: the link's byte times; a realtime port: also the host's own latency), which the limit
cycle includes: Ku and Tu are those of the plant plus that delay, gentler than the plant's own.
When the host cannot sample the limit cycle often enough (MIN_SAMPLES_PER_PERIOD) relay() says so
and asks for the lockstep emulator.

Before each experiment the axis is brought to rest (torque off: the H-bridge brakes at 0 V) and
switched on in the experiment's mode, so it starts as the prediction assumes: at rest, the PID's
integrator and derivative cleared (firmware/core/axis.c axis_restart). `restored()` puts the
device's operating mode, gains, profile, Goal PWM and torque back afterwards (the shaft stays
where the last experiment left it).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from host import control_table as ct
from host.errors import HilbridgeError, hardware_error_text
from host.tuning import relay as relay_mod
from host.tuning.discrete import FirmwareLoop
from host.tuning.gains import PID, POSITION_GAIN_ITEMS
from host.tuning.lockstep import clock_of
from host.tuning.predict import Response

_ADDR = ct.REALTIME_TICK.address
_LEN = ct.PRESENT_POSITION.address + ct.PRESENT_POSITION.size - _ADDR
_TICK_WRAP = 1 << 15  # Realtime Tick counts ms modulo 32768

MODE_POSITION, MODE_PWM = 3, 16
REST_TIMEOUT_S = 5.0
REST_TICKS = 20  # the position has not changed for this many ticks: at rest
IDLE_TICKS = 5  # PID running with zero error before the step (predict.step's start)
MIN_SAMPLES_PER_PERIOD = 10
RELAY_MAX_S = 10.0

# what an experiment changes, put back by restored() (Torque Enable last)
_SAVED = (
    "OPERATING_MODE",
    *POSITION_GAIN_ITEMS,
    "PROFILE_VELOCITY",
    "PROFILE_ACCELERATION",
    "VELOCITY_LIMIT",
    "GOAL_PWM",
)

# A goal step stays a step: no profile, and Velocity Limit 0 (the firmware would make the step a
# move at the limit and, in mode 5, bound v* by it; docs/protocol.md). restored() puts them back.
UNBOUNDED_STEP = {"PROFILE_VELOCITY": 0, "PROFILE_ACCELERATION": 0, "VELOCITY_LIMIT": 0}


class ExperimentError(HilbridgeError, ValueError):
    """An experiment on the device could not give its result (one line, says why)."""


@dataclass(frozen=True)
class Record:
    """Samples of one axis: device tick (ms, unwrapped, from the experiment's start), PWM,
    position (counts, relative to the start; or a column per item an experiment sampled)."""

    tick: np.ndarray
    u: np.ndarray
    y: np.ndarray
    host_period_s: float  # mean host time between samples

    def uniform(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ticks, y, u) on every tick from the first sampled to the last: y interpolated, u held
        (the firmware holds its PWM for the tick)."""
        ticks = np.arange(self.tick[0], self.tick[-1] + 1)
        y = np.interp(ticks, self.tick, self.y)
        u = self.u[np.searchsorted(self.tick, ticks, side="right") - 1]
        return ticks, y, u


def _first_acting_tick(rec: Record, tick_before: int, acted: np.ndarray) -> int:
    """The tick that first applied a write sent after the sample at tick_before: the write is
    processed when its bytes have arrived, which may be after the next tick, so it is found in the
    record (the first later sample whose PWM shows it), else taken as the next tick."""
    hit = (rec.tick > tick_before) & acted
    return int(rec.tick[hit][0]) if hit.any() else tick_before + 1


# A realtime record whose start the host did not sample tick by tick (descheduled right after the
# write that starts it) is run again: its t = 0 could lie that many ticks earlier than found,
# which shows as a mismatch with the prediction (or a wrong delay in a fit) the device did not make.
START_ATTEMPTS = 3


def _start_unsampled_ticks(rec: Record, tick_before: int, first: int) -> int:
    """Ticks before `first` that no sample saw, back to the last sample (or tick_before): how many
    ticks earlier than found the start could be (0 when the tick before it was sampled)."""
    seen = rec.tick[(rec.tick >= tick_before) & (rec.tick < first)]
    return first - 1 - (int(seen[-1]) if seen.size else tick_before)


class DeviceExperiments:
    """The experiments of host.tuning.methods (open_loop_step, relay) and the verification step,
    run on axis dxl_id of a connected Device. The clock is the transport's own for a lockstep
    device, the wall clock otherwise."""

    def __init__(self, device, dxl_id: int, fw: FirmwareLoop | None = None, relay_eps: float = 2.0):
        self.device = device
        self.client = device.client
        self.id = dxl_id
        device.axis(dxl_id)  # UnknownAxis if the bus has no such ID
        self.fw = FirmwareLoop() if fw is None else fw
        self.clock = clock_of(self.client.transport)
        self.relay_eps = relay_eps
        self.tick_s = 1e-3  # Realtime Tick's unit

    @property
    def realtime(self) -> bool:
        return bool(getattr(self.clock, "realtime", False))

    # -- wire ------------------------------------------------------------------------------------

    def _read(self, item: str) -> int:
        return self.client.read_item(self.id, item)

    def _write(self, item: str, value: int) -> None:
        self.client.write_item(self.id, item, int(value))

    def _sample(self) -> tuple[int, int, int]:
        """(tick ms mod 32768, Present PWM, Present Position) in one READ."""
        block = self.client.read(self.id, _ADDR, _LEN)

        def field(item):
            return item.decode(block[item.address - _ADDR :])

        return field(ct.REALTIME_TICK), field(ct.PRESENT_PWM), field(ct.PRESENT_POSITION)

    def _record(self, n_ticks: int, on_sample=None, tick0: int | None = None,
                sample=None) -> Record:
        """Sample as fast as the link allows until n_ticks device ticks have passed since tick0
        (default: the first sample). on_sample(tick, u, y) may act on each new tick's sample.
        sample: what one sample reads, (tick, u, y) (default _sample; a tuple y gives Record.y
        a column per value)."""
        sample = self._sample if sample is None else sample
        ticks, us, ys = [], [], []
        last = None
        unwrapped = 0
        t_start = self.clock.now()
        polls = 0
        while True:
            raw, u, y = sample()
            polls += 1
            if last is None:
                unwrapped = raw if tick0 is None else tick0
                if tick0 is not None:
                    unwrapped += (raw - tick0) % _TICK_WRAP
            else:
                unwrapped += (raw - last) % _TICK_WRAP
            if last is None or raw != last:
                ticks.append(unwrapped)
                us.append(u)
                ys.append(y)
                if on_sample is not None:
                    on_sample(unwrapped, u, y)
            last = raw
            start = ticks[0] if tick0 is None else tick0
            if unwrapped - start >= n_ticks:
                break
        period = (self.clock.now() - t_start) / max(polls, 1)
        return Record(np.array(ticks), np.array(us, float), np.array(ys, float), period)

    # -- state -----------------------------------------------------------------------------------

    saved_items = _SAVED  # what restored() puts back (Torque Enable besides)

    @contextlib.contextmanager
    def restored(self):
        """Run experiments inside: the axis' settings and torque come back as they were."""
        saved = {name: self._read(name) for name in self.saved_items}
        torque = self._read("TORQUE_ENABLE")
        try:
            yield self
        finally:
            self._write("TORQUE_ENABLE", 0)
            for name, value in saved.items():
                self._write(name, value)
            if torque:
                self._write("TORQUE_ENABLE", 1)

    def _to_rest(self) -> int:
        """Torque off, wait until the position has not changed for REST_TICKS ticks; returns it."""
        self._write("TORQUE_ENABLE", 0)
        deadline = self.clock.now() + REST_TIMEOUT_S
        still, last_pos, last_tick = 0, None, None
        while True:
            tick, _, pos = self._sample()
            if tick != last_tick:
                still = still + 1 if pos == last_pos else 0
                last_pos, last_tick = pos, tick
            if still >= REST_TICKS:
                return pos
            if self.clock.now() > deadline:
                raise ExperimentError(
                    f"ID {self.id} did not come to rest within {REST_TIMEOUT_S:g} s with torque "
                    "off (is something driving the joint?)"
                )
            self.clock.sleep(self.tick_s / 2)

    def _start(self, mode: int) -> None:
        self._to_rest()
        if self._read("OPERATING_MODE") != mode:
            self._write("OPERATING_MODE", mode)
        if mode == MODE_PWM:
            self._write("GOAL_PWM", 0)
        self._write("TORQUE_ENABLE", 1)
        self.clock.sleep(IDLE_TICKS * self.tick_s)

    def _check_no_hardware_error(self) -> None:
        """ExperimentError naming the bits when the axis went to its safe state during the
        record (docs/faults.md): what it recorded after that is the safe state's, not the loop's."""
        status = self._read("HARDWARE_ERROR_STATUS")
        if status:
            raise ExperimentError(
                f"ID {self.id} stopped with {hardware_error_text(status)} during the experiment: "
                "its record is the safe state's (docs/faults.md); REBOOT clears it"
            )

    def _response(self, prepare, write, t_end: float, acted, after=None, sample=None):
        """Inside restored(): prepare(), then write(y0) the input that starts the experiment at the
        sampled position y0, record t_end s, after(). (record, the tick that first applied the
        write, found by acted(record), y0); run again (START_ATTEMPTS) when realtime sampling
        missed ticks just before that tick. sample: as _record's (y0 is then its y)."""
        for _ in range(START_ATTEMPTS):
            with self.restored():
                prepare()
                tick_before, _, y0 = (self._sample if sample is None else sample)()
                write(y0)
                rec = self._record(int(math.ceil(t_end / self.tick_s)) + 1, tick0=tick_before,
                                   sample=sample)
                self._check_no_hardware_error()
                if after is not None:
                    after()
            first = _first_acting_tick(rec, tick_before, acted(rec))
            if not self.realtime or _start_unsampled_ticks(rec, tick_before, first) == 0:
                break
        return rec, first, y0

    # -- experiments -----------------------------------------------------------------------------

    def open_loop_step(self, pwm: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
        """(t, counts) of a Goal PWM step 0 -> pwm at t = 0 in Operating Mode 16, one value per
        tick (t = 0: the tick that first applies it)."""
        pwm = int(round(pwm))
        rec, first, y0 = self._response(
            lambda: self._start(MODE_PWM),
            lambda y0: self._write("GOAL_PWM", pwm),
            t_end,
            lambda rec: rec.u == pwm,
            after=lambda: self._write("GOAL_PWM", 0),
        )
        ticks, y, _ = rec.uniform()
        keep = ticks >= first
        return (ticks[keep] - first) * self.tick_s, y[keep] - y0

    def relay(self, d: float, eps: float | None = None) -> relay_mod.RelayResult:
        """Relay feedback from the host around the start position: Goal PWM +d while the error
        r - y > eps, -d once it is < -eps (Operating Mode 16); 2 x 12 periods, the last 12
        analysed (relay.analyse)."""
        eps = self.relay_eps if eps is None else float(eps)
        d = int(round(d))
        if d <= 0:
            raise ExperimentError(f"relay amplitude must be a positive PWM, got {d}")
        periods = 12
        with self.restored():
            self._start(MODE_PWM)
            _, _, r = self._sample()
            state = {"u": d, "rising": 0}
            switched = []  # ticks of the samples that decided a switch
            self._write("GOAL_PWM", d)
            t0 = self.clock.now()

            def act(_tick, _u, y):
                e = r - y
                if e > eps and state["u"] < 0:
                    state["u"] = d
                    state["rising"] += 1
                elif e < -eps and state["u"] > 0:
                    state["u"] = -d
                else:
                    return
                switched.append(_tick)
                self.client.sync_write_item(ct.GOAL_PWM, {self.id: state["u"]})

            recs = []
            while state["rising"] <= 2 * periods:
                if self.clock.now() - t0 > RELAY_MAX_S:
                    raise ExperimentError(
                        f"relay: no limit cycle within {RELAY_MAX_S:g} s "
                        f"({state['rising']} periods)"
                    )
                recs.append(self._record(50, on_sample=act))
            self._write("GOAL_PWM", 0)
        tick = np.concatenate([rc.tick for rc in recs])
        rec = Record(
            tick,
            np.concatenate([rc.u for rc in recs]),
            np.concatenate([rc.y for rc in recs]),
            float(np.mean([rc.host_period_s for rc in recs])),
        )
        ticks, y, u = rec.uniform()
        result = relay_mod.analyse(
            (ticks - ticks[0]) * self.tick_s, y - r, u, d, eps, periods=periods
        )
        applied = [
            _first_acting_tick(rec, k, np.sign(rec.u) != np.sign(rec.u[rec.tick == k][0]))
            for k in switched
        ]
        delay = float(np.mean(np.subtract(applied, switched))) * self.tick_s if switched else 0.0
        result = dataclasses.replace(result, loop_delay_s=delay)
        per_period = result.Tu / max(rec.host_period_s, 1e-9)
        if per_period < MIN_SAMPLES_PER_PERIOD:
            raise ExperimentError(
                f"relay: the host samples every {rec.host_period_s * 1e3:.2f} ms, the limit cycle "
                f"lasts {result.Tu * 1e3:.1f} ms ({per_period:.1f} samples a period, need "
                f"{MIN_SAMPLES_PER_PERIOD}): too slow in realtime; run it in lockstep (--emulate)"
            )
        return result

    def step(self, pid: PID, step_counts: float, t_end: float) -> Response:
        """Write pid's gains (to_table: ValueError naming the item and its limit if one does not
        fit), step the position by step_counts in Operating Mode 3 with no profile and no
        trajectory bound (Velocity Limit 0: the firmware would make the step a move at the limit;
        restored after) and record t_end s. The Response's t = 0 is the tick that first acts on
        the new goal."""
        raw = pid.to_table()
        step_counts = int(round(step_counts))

        def prepare() -> None:
            self._to_rest()
            self._write("OPERATING_MODE", MODE_POSITION)
            for name, value in {**UNBOUNDED_STEP, **raw}.items():
                self._write(name, value)
            self._write("TORQUE_ENABLE", 1)
            self.clock.sleep(IDLE_TICKS * self.tick_s)

        # a step through a non-zero gain moves the PWM at the first tick that sees the goal
        rec, first, y0 = self._response(
            prepare, lambda y0: self._write("GOAL_POSITION", y0 + step_counts), t_end,
            lambda rec: rec.u != 0,
        )
        keep = rec.tick >= first
        t = (rec.tick[keep] - first) * self.tick_s
        y = rec.y[keep] - y0
        return Response(t=t, y=y, u=rec.u[keep], theta=y.copy(), setpoint=float(step_counts))
