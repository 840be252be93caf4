"""Impedance control (seed 001 eq. 12/15, host/arm/impedance.py) in its two loops.

- impedance_model_sim_per_wall: the model-only loop (host/studies/impedance_model.py) over the
  12-point path (48 s, sinusoidal, k = 25, b = 3, i = SEED001_I, 500 Hz, plant step 250 us):
  simulated seconds per second of the thread's CPU time (the wall clock counts the other
  processes' turns on a shared machine), median of REPEATS runs; the goal of issue 15 is >= 500x
  on one core. Baseline, same run: the same path with the period in Python (the plant's loop
  calls back into Python, which calls controller.step() and the guards: a ctypes call into each
  side a period), and the ratio. impedance_model_period_us: the C loop's cost of one period
  (the full path's time less that of a 0.5 s path, over the periods between them), and
  impedance_model_run_setup_ms: what a run costs besides its periods (the plant made, the start
  solved: fixed per objective() call).
- impedance_model_objective_step_50us_vs_250us: the objective at the 50 us physics step over
  that at 250 us (the step the studies use), the cost of the coarser step in the figure studies
  compare.
- impedance_wire_{500,1000}hz_*: the loop over the wire against the realtime emulator of the seed
  arm on the native tier (a pty in this process; the firmware's serve loop runs outside the
  GIL): k = b = i = 0 holding the arm in Current mode for WIRE_S, one SYNC_READ of the joints and
  one SYNC_WRITE of Goal Current a period; the rate achieved, the period's median and p99, and
  the periods later than 1.5 T.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from host.arm.impedance import Gains
from host.studies.impedance_model import ModelLoop, path_samples
from host.studies.paths import SEED001_I, SEED001_PATH, TimedPath
from sim_device.bench import cpu_clock

REPEATS = 5
WIRE_S = 4.0
GAINS = Gains(25.0, 3.0, SEED001_I)


def _model_run_s(loop: ModelLoop, desired, python_step: bool) -> tuple[float, float]:
    """CPU seconds of one run, and its objective."""
    controller = loop.controller(GAINS)
    try:
        t0 = cpu_clock()
        run = loop.run(controller, desired, log=False, python_step=python_step)
        return cpu_clock() - t0, run.objective_m2_s
    finally:
        controller.close()


def model_figures() -> list[tuple[str, float, str]]:
    loop = ModelLoop("seed3dof")
    desired = path_samples("sinusoidal", SEED001_PATH)
    sim_s = desired.t_s[-1] - desired.t_s[0]
    _model_run_s(loop, desired, False)  # warm-up: the plant, the library's pages
    c_times = [_model_run_s(loop, desired, False)[0] for _ in range(REPEATS)]
    py_times = [_model_run_s(loop, desired, True)[0] for _ in range(max(1, REPEATS // 2))]
    short = path_samples("sinusoidal", TimedPath("short", (0.0, 0.5), SEED001_PATH.points[:2]))
    short_med = statistics.median(_model_run_s(loop, short, False)[0] for _ in range(REPEATS))
    c_med, py_med = statistics.median(c_times), statistics.median(py_times)
    period_s = (c_med - short_med) / (len(desired.t_s) - len(short.t_s))
    setup_s = short_med - period_s * len(short.t_s)
    objective_250 = _model_run_s(loop, desired, False)[1]
    fine = ModelLoop("seed3dof", step_s=50e-6)
    objective_50 = _model_run_s(fine, desired, False)[1]
    return [
        ("impedance_model_sim_per_wall", round(sim_s / c_med), "x"),
        ("impedance_model_period_us", round(period_s * 1e6, 2), "us"),
        ("impedance_model_run_setup_ms", round(setup_s * 1e3, 2), "ms"),
        ("impedance_model_python_period_sim_per_wall", round(sim_s / py_med, 1), "x"),
        ("impedance_model_c_over_python_period", round(py_med / c_med, 1), "x"),
        ("impedance_model_objective_m2_s", round(objective_250, 4), "m^2 s"),
        ("impedance_model_objective_step_50us_vs_250us", round(objective_50 / objective_250, 4),
         "x"),
    ]


def wire_figures() -> list[tuple[str, float, str]]:
    from host.arm.impedance import ImpedanceController
    from host.arm.impedance_loop import WireLoop
    from host.cli.emulators import embedded_emulator
    from host.connect import connect
    from host.robot import load_description

    desc = load_description("seed3dof")
    drives = [j.drive for j in desc.model().joints]
    rows = []
    with embedded_emulator("seed3dof") as port:
        dev = connect(port, face="dynamixel", robot="seed3dof", timeout_s=0.1)
        try:
            for rate_hz in (500.0, 1000.0):
                controller = ImpedanceController.for_robot(desc, Gains.teach())
                loop = WireLoop(dev, controller, rate_hz=rate_hz, watchdog_s=0.5)
                loop.start(drives)
                x = controller.chain.position(loop.joints()[0])
                try:
                    run = loop.run(lambda t, x=x: (x, np.zeros(3)), WIRE_S)
                finally:
                    loop.hold()
                    controller.close()
                name = f"impedance_wire_{rate_hz:.0f}hz"
                rows += [
                    (f"{name}_rate", round(run.achieved_rate_hz, 1), "Hz"),
                    (f"{name}_period_median", round(run.period_median_s * 1e6, 1), "us"),
                    (f"{name}_period_p99", round(run.period_p99_s * 1e6, 1), "us"),
                    (f"{name}_late_share", round(run.late / max(1, len(run.t_s) - 1), 4), ""),
                ]
        finally:
            dev.close()
    return rows


def run() -> list[tuple[str, float, str]]:
    t0 = time.perf_counter()
    rows = model_figures() + wire_figures()
    return rows + [("impedance_bench_wall", round(time.perf_counter() - t0, 1), "s")]


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"{name}: {value} {unit}")
