"""Dual-arm study (seed 002, host/studies/dualarm): how fast the 66 s writing task runs, model
only and over the wire.

- dualarm_task_sim_per_wall: simulated seconds per wall second of run_dualarm(1) over the whole
  66 s task (plant at 0.5 ms, M(q) and bias every 4 ms, controller at 2 ms; the 1 s settle
  before t = 0 counts as simulated time), and its CPU-clock twin.
- dualarm_wire_task_sim_per_wall (and _cpu): the same task over the wire, run_dualarm(1,
  wire=True): two emulated 6-axis boards (firmware at 5 kHz, arm plants at 100 us, the
  plate's contact every 0.5 ms), the host's SYNC_READ / SYNC_WRITE through their wire bytes.
  The two runs go side by side in two processes of the same run (their ratio is the figure
  to read on a shared machine).
- baseline, same run: the plant alone replaying the torques the controller sent
  (dualarm_plant_sim_per_cpu), and the controller's share of the task's CPU time.
- dualarm_pair_dynamics_us: M(q) and C qd + G of both arms in one pass (pair.py) beside
  motor_models.dynamics (mass_matrix + inverse_dynamics per arm): the reason pair.py exists.
"""

from __future__ import annotations

import statistics

import numpy as np

from host.studies.dualarm.arms import load_setup
from host.studies.dualarm.controller import PERIOD_S
from host.studies.dualarm.plant import DualArmPlant
from host.studies.dualarm.report import run_beside
from host.studies.dualarm.study import initial_configuration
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


def task_runs(setup):
    """run_dualarm(1) model only and over the wire, side by side: [model, wire]."""
    return run_beside(1, setup=setup)


def run(results=None) -> list[tuple[str, float, str]]:
    setup = load_setup()
    figures = dynamics_figures(setup)
    model, wire = task_runs(setup) if results is None else results
    task = joy_task(setup.plate.surface_z_m)
    plant = DualArmPlant(setup, initial_configuration(setup, task))
    taus = model.records["tau"]
    settle_s = model.settle_s
    c0 = cpu_clock()
    for _ in range(int(round(settle_s / PERIOD_S))):     # the settle's share, first torques held
        plant.apply(taus[0])
        plant.advance(PERIOD_S)
    for tau in taus:
        plant.apply(tau)
        plant.advance(PERIOD_S)
        plant.encoders()
        plant.sensor()
    plant_cpu = cpu_clock() - c0
    sim_s = model.duration_s + settle_s
    figures += [
        ("dualarm_task_sim_per_wall", sim_s / model.wall_s, "sim s / wall s"),
        ("dualarm_task_sim_per_cpu", sim_s / model.cpu_s, "sim s / CPU s"),
        ("dualarm_wire_task_sim_per_wall", sim_s / wire.wall_s, "sim s / wall s"),
        ("dualarm_wire_task_sim_per_cpu", sim_s / wire.cpu_s, "sim s / CPU s"),
        ("dualarm_wire_over_model_cpu", wire.cpu_s / model.cpu_s, "x"),
        ("dualarm_plant_sim_per_cpu", sim_s / plant_cpu, "sim s / CPU s"),
        ("dualarm_controller_share", 1.0 - plant_cpu / model.cpu_s, "of the task's CPU time"),
        ("dualarm_task_wall_s", model.wall_s, "s"),
        ("dualarm_wire_task_wall_s", wire.wall_s, "s"),
    ]
    return figures


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"{name}: {value:.4g} {unit}")
