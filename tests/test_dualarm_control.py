"""Seed 002 dual arm: time-delay estimation against the plant's true h, the sensor's wrench
conventions, the realized-stiffness fit, the task, and a short closed loop that loses and
regains contact."""

import numpy as np
import pytest

from host.studies.dualarm.arms import load_setup
from host.studies.dualarm.controller import (
    IMPEDANCE_SETS,
    M_BAR,
    Payload,
    RelativeImpedanceController,
    time_delay_estimate,
)
from host.studies.dualarm.plant import DualArmPlant
from host.studies.dualarm.relative import RelativeKinematics
from host.studies.dualarm.study import initial_configuration, realized_stiffness, run_dualarm
from host.studies.dualarm.task import (
    STEADY_WINDOWS_S,
    Line,
    Segment,
    WritingTask,
    joy_task,
)


@pytest.fixture(scope="module")
def setup():
    return load_setup()


def _known_motion(q0, t):
    """A smooth joint path with no rate reversal (so friction stays on its sliding branch)."""
    k = np.arange(12)
    w = 1.0 + 0.1 * k
    q = q0 + 0.05 * t + 0.02 * np.sin(w * t)
    qd = 0.05 + 0.02 * w * np.cos(w * t)
    qdd = -0.02 * w * w * np.sin(w * t)
    return q, qd, qdd


def _tde_error(setup, q0, L, t_end=0.2):
    """max |h_hat - h| over a known motion sampled at L: tau from the plant's model, h_hat from
    eq. 8 with qdd(t - L) the backward second difference of the sampled q (as the controller)."""
    plant = DualArmPlant(setup, q0)
    m_bar = np.array(M_BAR)
    t = np.arange(0.0, t_end + 1e-12, L)
    err, scale = 0.0, 0.0
    samples = []
    for tk in t:
        q, qd, qdd = _known_motion(q0, tk)
        plant.q, plant.qd = q, qd
        h = plant.h_true(qdd, m_bar)
        samples.append((q, h + m_bar * qdd, h))       # tau = M_bar qdd + h (eq. 7)
    for k in range(2, len(t)):
        q2, q1, q0_ = samples[k][0], samples[k - 1][0], samples[k - 2][0]
        qdd_fd = (q2 - 2 * q1 + q0_) / L**2
        h_hat = time_delay_estimate(samples[k - 1][1], qdd_fd, m_bar)
        err = max(err, float(np.max(np.abs(h_hat - samples[k][2]))))
        scale = max(scale, float(np.max(np.abs(samples[k][2]))))
    return err, scale


def test_tde_tracks_the_true_h_to_first_order_in_L(setup):
    """Eq. 8 estimates h(q, qd, qdd) one period late: at L = 2 ms within 1 % of |h| on a known
    motion, and the error halves with L (it is O(L))."""
    q0 = initial_configuration(setup, joy_task(setup.plate.surface_z_m))
    err2, scale = _tde_error(setup, q0, 2e-3)
    err1, _ = _tde_error(setup, q0, 1e-3)
    assert err2 < 0.01 * scale
    assert 1.6 < err2 / err1 < 2.5


def test_sensor_wrench_gives_the_push_on_the_tool(setup):
    """A plate pushed by the tool: the sensor reads the push (and the plate's weight); the
    controller's f_R is the reaction on the tool along +Z_R, with no moment about the tool."""
    task = joy_task(setup.plate.surface_z_m)
    q0 = initial_configuration(setup, task)
    plant = DualArmPlant(setup, q0)
    plant.contact_N = 8.0
    ctrl = RelativeImpedanceController(
        RelativeKinematics(setup.pair), task, IMPEDANCE_SETS[1],
        payload=Payload(setup.plate.mass_kg, tuple(setup.plate.com_m)))
    st = RelativeKinematics(setup.pair).state(q0)
    f_R = ctrl.tool_wrench(plant.sensor(), st)
    np.testing.assert_allclose(f_R[:3], [0.0, 0.0, 8.0], atol=0.02)
    np.testing.assert_allclose(f_R[3:], 0.0, atol=5e-4)


def test_realized_stiffness_from_a_synthetic_record():
    """The least-squares fit over the steady windows recovers K from f = -K e with noise, and
    ignores what happens outside the windows (impacts, free flight)."""
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 66.0, 0.002)
    e = np.where(rng.random(t.size) < 0.5, -0.014, -0.012) + rng.normal(0, 1e-4, t.size)
    f = -597.0 * e + rng.normal(0, 0.05, t.size)
    outside = np.ones(t.size, dtype=bool)
    for a, b in STEADY_WINDOWS_S:
        outside &= ~((t >= a) & (t <= b))
    f[outside] = 50.0
    assert realized_stiffness(t, f, e) == pytest.approx(597.0, rel=1e-3)
    with pytest.raises(ValueError, match="no samples"):
        realized_stiffness(t, f, e, windows=[(70.0, 80.0)])


def test_joy_task_is_continuous_and_its_windows_are_pen_down():
    task = joy_task(0.008)
    assert len(task.segments) == 22 and task.duration_s == 66.0
    t = np.arange(0.0, 66.0, 5e-3)
    refs = [task(ti) for ti in t]
    p = np.array([r.p for r in refs])
    v = np.array([r.v[:3] for r in refs])
    a = np.array([r.a[:3] for r in refs])
    # central differences, O(dt^2) away from the knots (where the quintic's jerk steps)
    knots = np.array([s.t0 for s in task.segments] + [66.0])
    away = np.min(np.abs(t[:, None] - knots[None, :]), axis=1) > 2.5e-3
    away[[0, -1]] = False
    np.testing.assert_allclose(np.gradient(p, t, axis=0)[away], v[away], atol=1e-5)
    np.testing.assert_allclose(np.gradient(v, t, axis=0)[away], a[away], atol=1e-4)
    for a_, b_ in STEADY_WINDOWS_S:
        assert all(task.in_contact(x) for x in np.linspace(a_, b_, 20))
    transitions = np.count_nonzero(np.diff(p[:, 2] < 0.008))
    assert transitions == 10


def test_contact_lost_and_regained_keeps_the_loop_stable(setup):
    """Press, lift clear of the plate, press again (2.2 s): the force settles near the target
    stiffness' value both times, drops to zero in between, and X, Y stay within 0.5 mm."""
    z_up, z_down = setup.plate.surface_z_m + 0.01, setup.plate.surface_z_m - 0.01
    a, b = (0.0, 0.0, z_up), (0.0, 0.0, z_down)
    task = WritingTask([Segment(0.0, 0.4, Line(a, b), False), Segment(0.4, 1.0, Line(b, b), True),
                        Segment(1.0, 1.2, Line(b, a), False), Segment(1.2, 1.6, Line(a, b), False),
                        Segment(1.6, 2.2, Line(b, b), True)])
    res = run_dualarm(1, setup=setup, task=task, settle_s=0.2)
    rec = res.records
    t, f_z, contact = rec["t"], rec["f_R"][:, 2], rec["contact_n"]
    k_z = IMPEDANCE_SETS[1].K[2]
    expected = k_z * 0.01 * 8000.0 / (8000.0 + k_z)     # the plate in series with K_Rd
    for lo, hi in ((0.85, 1.0), (2.05, 2.2)):
        m = (t >= lo) & (t <= hi)
        assert f_z[m].mean() == pytest.approx(expected, rel=0.05)
    m = (t >= 1.15) & (t <= 1.25)
    assert np.all(contact[m] == 0.0)
    assert np.max(np.abs(rec["e"][:, :2])) < 5e-4
    assert np.all(np.isfinite(rec["q"])) and np.max(np.abs(np.diff(rec["q"], axis=0))) < 1e-3
