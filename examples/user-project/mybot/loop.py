"""A goal loop that keeps the arm's bus watchdog armed, and recovers when it trips.

The firmware stops an axis when no packet reaches it for the watchdog time (Bus Watchdog, 98:
x 20 ms); Bus Watchdog then reads -1 and every goal write gets a Data Range Error until the host
writes 0. A host that stalls (a GC pause, a blocked thread) must notice and recover, not stop.
"""

from __future__ import annotations

from host.errors import DataRangeError


class GoalLoop:
    """Sends each cycle's goals as answered WRITEs, so a tripped watchdog is seen at once."""

    def __init__(self, dev, watchdog_s: float = 0.1):
        self.dev = dev
        self.watchdog_s = watchdog_s
        self.trips = 0  # watchdog trips the loop recovered from

    def start(self) -> None:
        self.dev.enable()
        self.dev.set_watchdog(self.watchdog_s)

    def step(self, goals: dict[int, int]) -> None:
        """One cycle: every goal sent; a tripped watchdog is cleared, re-armed, the goal resent."""
        for dxl_id, counts in goals.items():
            axis = self.dev.axis(dxl_id)
            try:
                axis.goal_position(counts)
            except DataRangeError:
                if axis.read("bus_watchdog") != -1:
                    raise  # a goal out of range, not the watchdog
                self.trips += 1
                self.dev.set_watchdog(0, ids=[dxl_id])  # clears the trip
                self.dev.set_watchdog(self.watchdog_s, ids=[dxl_id])
                axis.goal_position(counts)
