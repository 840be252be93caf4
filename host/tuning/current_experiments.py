"""The current loop's and the cascade's verification steps on a device, through the wire only.

    current_step(gains, goal_mA, t_end)     Operating Mode 0: the current gains (92/94/96) to the
                                            table, Goal Current 0 -> goal_mA at t = 0, Present
                                            Current recorded  ->  Response (y in mA)
    cascade_step(gains, cascade, step, clamp_mA, t_end)
                                            Operating Mode 5, no profile, Velocity Limit 0,
                                            Goal Current clamp_mA:
                                            a position step  ->  Response (y in counts)

Each sample is one READ of Realtime Tick (120) .. Present Position (132): the device's tick, its
PWM, current and position; t = 0 is the first tick whose PWM acts on the new goal, as in
host.tuning.experiments (whose rest, restore and start logic these share).
"""

from __future__ import annotations

import numpy as np

from host import control_table as ct
from host.tuning.current import CascadeGains, CurrentGains
from host.tuning.experiments import _SAVED, IDLE_TICKS, UNBOUNDED_STEP, DeviceExperiments
from host.tuning.predict import Response

MODE_CURRENT, MODE_CBP = 0, 5
_ADDR = ct.REALTIME_TICK.address
_LEN = ct.PRESENT_POSITION.address + ct.PRESENT_POSITION.size - _ADDR


class CurrentExperiments(DeviceExperiments):
    saved_items = (*_SAVED, "CURRENT_I_GAIN", "CURRENT_P_GAIN", "BACK_EMF_GAIN",
                   "VELOCITY_P_GAIN", "VELOCITY_I_GAIN", "GOAL_CURRENT")

    def _sample_current(self) -> tuple[int, int, tuple[int, int]]:
        """(tick, Present PWM, (Present Current mA, Present Position)) in one READ."""
        block = self.client.read(self.id, _ADDR, _LEN)

        def field(item):
            return item.decode(block[item.address - _ADDR :])

        return (field(ct.REALTIME_TICK), field(ct.PRESENT_PWM),
                (field(ct.PRESENT_CURRENT), field(ct.PRESENT_POSITION)))

    def _prepare(self, mode: int, items: dict[str, int], goal_current_mA: int) -> None:
        self._to_rest()
        self._write("OPERATING_MODE", mode)
        for name, value in items.items():
            self._write(name, value)
        self._write("GOAL_CURRENT", goal_current_mA)
        self._write("TORQUE_ENABLE", 1)
        self.clock.sleep(IDLE_TICKS * self.tick_s)

    def _run(self, prepare, write, t_end: float, column: int, setpoint: float) -> Response:
        rec, first, y0 = self._response(prepare, write, t_end, lambda rec: rec.u != 0,
                                         sample=self._sample_current)
        keep = rec.tick >= first
        y = rec.y[keep, column] - (0.0 if column == 0 else y0[1])
        return Response(t=(rec.tick[keep] - first) * self.tick_s, y=y, u=rec.u[keep],
                        theta=y.copy(), setpoint=float(setpoint))

    def current_step(self, gains: CurrentGains, goal_mA: int, t_end: float) -> Response:
        """Mode 0 from rest with gains, a Goal Current step 0 -> goal_mA (within the device's
        Current Limit, else its Data Limit Error), recorded t_end s; y is Present Current."""
        items = gains.items()
        return self._run(lambda: self._prepare(MODE_CURRENT, items, 0),
                         lambda _y0: self._write("GOAL_CURRENT", goal_mA), t_end, 0, goal_mA)

    def cascade_step(self, gains: CurrentGains, cascade: CascadeGains, step_counts: int,
                     clamp_mA: int, t_end: float) -> Response:
        """Mode 5 from rest with both loops' gains, no profile and Velocity Limit 0 (v* unbounded,
        the step a step), Goal Current clamp_mA (the current set-point's bound): a position step
        of step_counts, recorded t_end s."""
        items = {**gains.items(), **cascade.items(), **UNBOUNDED_STEP}
        return self._run(lambda: self._prepare(MODE_CBP, items, clamp_mA),
                         lambda y0: self._write("GOAL_POSITION", y0[1] + step_counts), t_end,
                         1, step_counts)

    def current_limit_mA(self) -> int:
        return int(self._read("CURRENT_LIMIT"))


def as_response(t, y, u, setpoint: float) -> Response:
    """A predicted run's samples as a Response (the report's and metrics' form)."""
    y = np.asarray(y, float)
    return Response(t=np.asarray(t, float), y=y, u=np.asarray(u, float), theta=y.copy(),
                    setpoint=float(setpoint))
