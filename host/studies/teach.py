"""Seed 000's teach-by-hand scenario as a study: a virtual hand (sim_device/hands/seed000.toml)
takes the end effector of the seed arm in teach mode (k = b = i = 0, gravity compensated,
host/arm/teach.py) and moves it through the eight points; the study reports the reaction force
on the hand and the position error (hand target - end effector) over the scenario, seed 000
Fig. 4-6, and the points a Recorder saved where the arm rested.

    res = run_model()                  # the model alone: the C arm plant + drives + hand
    res = run_wire()                   # the emulated firmware in lockstep, the loop over its wire
    res = run_wire(realtime=True)      # ... served in realtime on a pty, the loop on the wall
    res.figures["reaction_force_median_n"], res.write_report(Path("report"))

Seed 000 reports ~10 N typical, up to 80 N just before the singular points P4 and P5, position
errors 0-0.05 m, up to 0.15 m. The goals here: GOALS.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from host.arm.impedance import Gains
from host.arm.teach import Recorder, TaughtPoint, teach_options
from host.errors import HilbridgeError, UsageError
from host.robot import load_description

DEFAULT_ROBOT = "seed3dof"
DEFAULT_HAND = "seed000"
# the arm at rest here before the hand takes hold (front, elbow up)
START_M = (1.0, 0.8, 1.0)
GOALS = {"reaction_force_median_n": 5.0, "reaction_force_peak_n": 20.0,
         "position_error_median_m": 0.02}
SEED000_REPORTED = {"reaction_force_typical_n": 10.0, "reaction_force_peak_n": 80.0,
                    "position_error_typical_max_m": 0.05, "position_error_peak_m": 0.15}
# the model: the hand takes hold after this (hand.start_s is replaced by it)
MODEL_START_S = 1.0
# --wire: the host's time to connect, move the arm to START_M and enter teach mode before the
# hand takes hold (hand.start_s is replaced by this), on the board's clock in lockstep, on the
# wall clock in realtime (a loaded machine's imports and connect included). In lockstep the host
# is in teach mode 5.6 s in (connect, the 3 s move to START_M and its settling, the switch to
# Current mode, during which the arm sags with the torque off); the friction then stops what
# moves, as teach mode feeds it forward only while the observer sees something act on a joint.
WIRE_PREP_S = {"lockstep": 8.0, "realtime": 12.0}
WIRE_RATE_HZ = 500.0
# --wire: the bus watchdog; longer than the CLI's 0.1 s, so that a host stalled by a loaded
# machine stops the study with its reason (LoopStalled) rather than the arm
WIRE_WATCHDOG_S = 0.5


@dataclass
class TeachResult:
    """A run of the scenario: the hand's log (sim_device.hand.HandLog), the points saved, the
    hand, where it ran ("model" or "wire") and, for the wire, the loop's period figures."""

    mode: str
    log: object
    hand: object
    taught: list[TaughtPoint]
    terms: str
    loop: dict = field(default_factory=dict)

    @property
    def figures(self) -> dict:
        F, E = self.log.reaction_force_n, self.log.position_error_m
        taught = _match(self.hand.points_m, self.taught)
        fig = {
            "study": "teach",
            "mode": self.mode,
            "terms": self.terms,
            "reaction_force_median_n": float(np.median(F)),
            "reaction_force_peak_n": float(np.max(F)),
            "reaction_force_peak_t_s": float(self.log.t_s[int(np.argmax(F))]),
            "position_error_median_m": float(np.median(E)),
            "position_error_max_m": float(np.max(E)),
            "duration_s": float(self.log.t_s[-1] - self.log.t_s[0]),
            "points_taught": len(self.taught),
            "taught_error_max_m": taught,
            "goals": GOALS,
            "seed000_reported": SEED000_REPORTED,
        }
        fig["goals_met"] = bool(all(fig[k] <= v for k, v in GOALS.items()))
        fig.update(self.loop)
        return fig

    @property
    def ok(self) -> bool:
        return self.figures["goals_met"]

    def lines(self) -> list[str]:
        f = self.figures
        out = [f"teach-by-hand, {f['mode']} ({f['terms']}): {f['duration_s']:.1f} s, "
               f"{f['points_taught']} points taught",
               f"reaction force: median {f['reaction_force_median_n']:.2f} N, peak "
               f"{f['reaction_force_peak_n']:.2f} N at {f['reaction_force_peak_t_s']:.2f} s "
               f"(seed 000: ~10 N, up to 80 N; goal <= {GOALS['reaction_force_median_n']:g} / "
               f"{GOALS['reaction_force_peak_n']:g} N)",
               f"position error: median {f['position_error_median_m'] * 1e3:.1f} mm, max "
               f"{f['position_error_max_m'] * 1e3:.1f} mm (seed 000: 0-50 mm, up to 150 mm; "
               f"goal median <= {GOALS['position_error_median_m'] * 1e3:g} mm)"]
        if f["taught_error_max_m"] is not None:
            out.append(f"taught points: within {f['taught_error_max_m'] * 1e3:.1f} mm of the "
                       "hand's points")
        if "period_p99_s" in f:
            out.append(f"loop: {f['rate_hz']:g} Hz, period median {f['period_median_s'] * 1e3:.3f}"
                       f" ms, p99 {f['period_p99_s'] * 1e3:.3f} ms, {f['late']} late")
        out.append("goals met" if f["goals_met"] else "goals NOT met")
        return out

    def write_report(self, directory: Path) -> list[Path]:
        """Seed 000 Fig. 4-6: force and error against time, the end-effector path."""
        from host.studies.teach_plots import plot_force_error, plot_path

        directory.mkdir(parents=True, exist_ok=True)
        return [plot_force_error(self, directory / "teach_force_error.png"),
                plot_path(self, directory / "teach_path.png")]


def _match(points_m, taught: list[TaughtPoint]) -> float | None:
    """The largest distance from a hand point to the nearest taught point (None if none was
    taught, or fewer than the hand's points)."""
    if len(taught) < len(points_m):
        return None
    saved = np.array([p.xyz_m for p in taught])
    d = np.linalg.norm(np.asarray(points_m)[:, None, :] - saved[None], axis=-1)
    return float(np.max(np.min(d, axis=1)))


def _terms(plain: bool) -> tuple[str, dict]:
    if plain:
        return "gravity compensation only", {"assist": 0.0, "friction_share": 0.0,
                                             "singular_torque_nm": 0.0}
    return "gravity, friction feed-forward, assist, singularity barrier", {}


def run_model(robot: str = DEFAULT_ROBOT, hand: str = DEFAULT_HAND, *, plain: bool = False,
              rate_hz: float = 500.0) -> TeachResult:
    """The scenario against the model alone (host/studies/impedance_model.py's loop, the hand
    on the C arm plant); plain: gravity compensation only (the seed's teach mode)."""
    from host.studies.impedance_model import DesiredPath, ModelLoop
    from sim_device.hand import load_hand

    vhand = replace(load_hand(hand), start_s=MODEL_START_S)
    loop = ModelLoop(robot, rate_hz)
    terms, overrides = _terms(plain)
    controller = loop.controller(Gains.teach(), **teach_options(loop.chain, **overrides))
    q0 = loop.start_q(START_M)
    samples = int(math.ceil(vhand.duration_s * rate_hz)) + 1
    x0 = loop.chain.position(q0)
    # k = b = i = 0: the desired path does not act; it is the start, held
    desired = DesiredPath(np.arange(samples) / rate_hz, np.tile(x0, (samples, 1)),
                          np.zeros((samples, 3)))
    plant = loop.plant(q0)
    run = loop.run(controller, desired, q0=q0, hand=vhand, plant=plant)
    controller.close()
    if run.diverged:
        raise HilbridgeError(f"teach mode went unstable at {run.diverged_at_s:.3f} s: "
                             f"{run.diverged}")
    recorder = Recorder(origin_m=tuple(x0))
    _replay(recorder, run)
    return TeachResult("model", plant.hand_log(), vhand, recorder.points, terms)


def _replay(recorder: Recorder, run) -> None:
    """The recorder over a model run's periods (as the wire loop would have called it)."""
    from types import SimpleNamespace

    xdot = np.gradient(run.x_m, run.t_s, axis=0)
    for t, x, v, q in zip(run.t_s, run.x_m, xdot, run.q, strict=True):
        recorder.on_period(t, q, SimpleNamespace(x_m=x, xdot_m_s=v))


def run_wire(robot: str = DEFAULT_ROBOT, hand: str = DEFAULT_HAND, *, plain: bool = False,
             rate_hz: float = WIRE_RATE_HZ, prep_s: float | None = None,
             watchdog_s: float = WIRE_WATCHDOG_S, realtime: bool = False) -> TeachResult:
    """The scenario against the emulated firmware, the teach loop over its wire at rate_hz:
    connect, move to START_M in Position mode, teach mode, record; the hand takes hold prep_s
    (default WIRE_PREP_S) after the board starts. By default the board runs in lockstep with
    the host (its UART paced at 1 Mbit/s, the loop's clock the board's: every period on time,
    whatever else the machine runs); realtime: the board served on a pty in realtime, as
    `hilbridge emulate --robot seed3dof --hand seed000` serves it, the loop on the wall
    clock."""
    from sim_device.hand import load_hand
    from sim_device.robot import robot_board

    desc = load_description(robot)
    if prep_s is None:
        prep_s = WIRE_PREP_S["realtime" if realtime else "lockstep"]
    vhand = replace(load_hand(hand), start_s=prep_s)
    _, overrides = _terms(plain)
    with robot_board(desc.model(), paced_uart=not realtime) as board:
        board.attach_hand(vhand)
        if realtime:
            run, recorder = _realtime_teach(board, desc, vhand, rate_hz, watchdog_s, overrides)
        else:
            run, recorder = _lockstep_teach(board, desc, vhand, rate_hz, watchdog_s, overrides)
        log = board.hand_log()
    figures = {"clock": "wall (realtime pty)" if realtime else "board (lockstep)",
               "rate_hz": rate_hz, "period_median_s": run.period_median_s,
               "period_p99_s": run.period_p99_s, "late": run.late}
    run.raise_for_stop()
    return TeachResult("wire", log, vhand, recorder.points, _terms(plain)[0], figures)


def _teach_on(dev, desc, vhand, rate_hz, watchdog_s, overrides, elapsed_s):
    """On a connected device: to START_M in Position mode, teach mode, record until the hand's
    script ends (elapsed_s() is the time since the board started); the run and the recorder."""
    from host.arm.impedance_loop import WireLoop
    from host.arm.motion import through_points
    from host.arm.teach import teach_controller

    model = desc.model()
    through_points(dev, desc.chain(), [START_M], segment_s=3.0, rate_hz=50.0,
                   tol_counts=200, timeout_s=10.0)
    controller = teach_controller(desc, **overrides)
    loop = WireLoop(dev, controller, rate_hz=rate_hz, watchdog_s=watchdog_s)
    loop.start([j.drive for j in model.joints])
    ready = elapsed_s()
    if ready > vhand.start_s:
        raise HilbridgeError(f"the host took {ready:.1f} s to enter teach mode, after the hand "
                             f"took hold at {vhand.start_s:g} s")
    x_hold = controller.chain.position(loop.joints()[0])
    recorder = Recorder(origin_m=tuple(x_hold))
    try:
        run = loop.run(lambda t: (x_hold, np.zeros(3)), vhand.duration_s - elapsed_s(),
                       on_period=recorder.on_period)
        loop.hold()
    finally:
        controller.close()
    return run, recorder


def _lockstep_teach(board, desc, vhand, rate_hz, watchdog_s, overrides):
    from host.dynamixel.client import DynamixelClient
    from host.dynamixel.device import DynamixelDevice
    from host.robot import Robot
    from host.tuning.lockstep import LockstepTransport

    transport = LockstepTransport(board, baudrate=1_000_000, quantum_s=board.step_s)
    dev = DynamixelDevice(DynamixelClient(transport, reply_timeout_s=0.01),
                          robot=Robot.of(desc), ids=[j.id for j in desc.joints])
    return _teach_on(dev, desc, vhand, rate_hz, watchdog_s, overrides,
                     lambda: board.time_s)


def _realtime_teach(board, desc, vhand, rate_hz, watchdog_s, overrides):
    from host.connect import connect
    from host.robot import Robot
    from sim_device.realtime import PtyServer

    with PtyServer(board) as server:
        started = time.monotonic()
        dev = connect(server.port, face="dynamixel", robot=Robot.of(desc), timeout_s=0.1)
        try:
            return _teach_on(dev, desc, vhand, rate_hz, watchdog_s, overrides,
                             lambda: time.monotonic() - started)
        finally:
            dev.close()


# `hilbridge study teach` (host/cli/study.py): its options and its run, keyword arguments only
OPTIONS = (
    (("--wire",), {"action": "store_true",
                   "help": "run against the emulated firmware, the teach loop over its wire, the "
                           "board in lockstep (about 1.5 min); default: the model alone"}),
    (("--realtime",), {"action": "store_true",
                       "help": "with --wire: the board served in realtime on a pty, the loop on "
                               "the wall clock (needs a machine that keeps the loop's rate)"}),
    (("--plain",), {"action": "store_true",
                    "help": "gravity compensation only (seed 000's teach mode, no hand-guiding "
                            "terms)"}),
    (("--hand",), {"default": DEFAULT_HAND, "metavar": "NAME|FILE",
                   "help": f"the virtual hand's script (default {DEFAULT_HAND})"}),
    (("--robot",), {"default": DEFAULT_ROBOT, "help": f"robot (default {DEFAULT_ROBOT})"}),
)


def run(*, wire: bool = False, realtime: bool = False, plain: bool = False,
        hand: str = DEFAULT_HAND, robot: str = DEFAULT_ROBOT) -> TeachResult:
    """The study as `hilbridge study teach` runs it."""
    from sim_device.hand import HandError

    try:
        if realtime and not wire:
            raise UsageError("--realtime goes with --wire")
        if wire:
            return run_wire(robot, hand, plain=plain, realtime=realtime)
        return run_model(robot, hand, plain=plain)
    except HandError as exc:
        raise HilbridgeError(str(exc)) from None


__all__ = ["GOALS", "OPTIONS", "TeachResult", "run", "run_model", "run_wire"]
