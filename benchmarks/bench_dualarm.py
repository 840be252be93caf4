"""Dual-arm study (seed 002, host/studies/dualarm): how fast the model-only 66 s writing task runs.

- dualarm_task_sim_per_wall: simulated seconds per wall second of run_dualarm(1) over the whole
  66 s task (plant at 0.5 ms, M(q) and bias every 4 ms, controller at 2 ms; the 1 s settle
  before t = 0 counts as simulated time), and its CPU-clock twin.
- baseline, same run: the plant alone replaying the torques the controller sent
  (dualarm_plant_sim_per_wall), and the controller's share of the task's time.
- dualarm_pair_dynamics_us: M(q) and C qd + G of both arms in one pass (pair.py) beside
  motor_models.dynamics (mass_matrix + inverse_dynamics per arm): the reason pair.py exists.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from host.studies.dualarm.arms import load_setup
from host.studies.dualarm.controller import PERIOD_S
from host.studies.dualarm.plant import DualArmPlant
from host.studies.dualarm.study import initial_configuration, run_dualarm
from host.studies.dualarm.task import joy_task
from motor_models.dynamics import inverse_dynamics, mass_matrix
from sim_device.bench import cpu_clock

REPEATS = 200


def _median_us(fn, repeats=REPEATS) -> float:
    """Median thread CPU time of one call (the wall clock counts the other processes' turns)."""
    times = []
    for _ in range(repeats):
        t0 = cpu_clock()
        fn()
        times.append(cpu_clock() - t0)
    return 1e6 * statistics.median(times)


def dynamics_figures(setup) -> list[tuple[str, float, str]]:
    pair = setup.pair
    rng = np.random.default_rng(0)
    q, qd = rng.uniform(-1, 1, (2, 6)), rng.normal(size=(2, 6))

    def ours():
        kin = pair.kinematics(q)
        pair.mass_matrices(kin)
        pair.bias(kin, qd)

    def reference():
        for i, chain in enumerate(pair.chains):
            mass_matrix(chain, q[i])
            inverse_dynamics(chain, q[i], qd[i], np.zeros(6))

    a, b = _median_us(ours), _median_us(reference, repeats=REPEATS // 10)
    return [("dualarm_pair_dynamics_us", a, "us"), ("dualarm_motor_models_dynamics_us", b, "us"),
            ("dualarm_pair_dynamics_speedup", b / a, "x")]


def run() -> list[tuple[str, float, str]]:
    setup = load_setup()
    figures = dynamics_figures(setup)
    settle_s = 1.0
    w0, c0 = time.perf_counter(), cpu_clock()
    res = run_dualarm(1, setup=setup, settle_s=settle_s)
    task_wall, task_cpu = time.perf_counter() - w0, cpu_clock() - c0
    sim_s = res.duration_s + settle_s
    task = joy_task(setup.plate.surface_z_m)
    plant = DualArmPlant(setup, initial_configuration(setup, task))
    taus = res.records["tau"]
    w0 = time.perf_counter()
    for _ in range(int(round(settle_s / PERIOD_S))):     # the settle's share, first torques held
        plant.apply(taus[0])
        plant.advance(PERIOD_S)
    for tau in taus:
        plant.apply(tau)
        plant.advance(PERIOD_S)
        plant.encoders()
        plant.sensor()
    plant_wall = time.perf_counter() - w0
    figures += [
        ("dualarm_task_sim_per_wall", sim_s / task_wall, "sim s / wall s"),
        ("dualarm_task_sim_per_cpu", sim_s / task_cpu, "sim s / CPU s"),
        ("dualarm_plant_sim_per_wall", sim_s / plant_wall, "sim s / wall s"),
        ("dualarm_controller_share", 1.0 - plant_wall / task_wall, "of the task's wall time"),
        ("dualarm_task_wall_s", task_wall, "s"),
    ]
    return figures


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"{name}: {value:.4g} {unit}")
