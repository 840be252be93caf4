"""The tuner on a device: the emulated firmware in lockstep, reached only through its wire bytes
(host.tuning.lockstep), as `hilbridge tune --emulate` runs it."""

import numpy as np
import pytest

from host import control_table as ct
from host.cli.emulators import lockstep_emulator
from host.dynamixel.client import DynamixelClient
from host.dynamixel.device import DynamixelDevice
from host.tuning import methods
from host.tuning.experiments import DeviceExperiments, Record, _start_unsampled_ticks
from host.tuning.gains import PID
from host.tuning.lockstep import LockstepTransport
from host.tuning.plant import from_preset
from motor_models.presets import get_drive
from sim_device.board import Board

# Tolerances for measured vs predicted figures on the emulator. The emulator runs the same
# firmware and plant the prediction mirrors, so what differs is float32 (C) vs float64, the
# shaft's sub-count start position and the host's sampling: the mismatch goal, 2 % of the
# step; overshoot within 2 points; settling within 25 % (+ 10 ms), because the 2 % band of a
# 200-count step is 4 counts and a single count crossing it moves the settling time by a ripple.
MISMATCH_PCT = 2.0
OVERSHOOT_PTS = 2.0
SETTLING_REL, SETTLING_ABS_S = 0.25, 0.010


@pytest.fixture(scope="module")
def seed_device():
    with lockstep_emulator([get_drive("seed004")]) as dev:
        yield dev


@pytest.fixture(scope="module")
def results(seed_device):
    g = from_preset("seed004")
    return methods.run(g, experiments=DeviceExperiments(seed_device, 1))


def test_every_unsaturated_method_matches_its_prediction_on_the_emulator(results):
    assert [r.method for r in results] == list(methods.METHODS)
    for r in results:
        assert r.measure_error == "" and r.measured is not None, r.method
        assert not r.saturated, r.method
        assert r.mismatch_pct <= MISMATCH_PCT, (r.method, r.mismatch_pct)
        p, m = r.step, r.measured_step
        assert abs(m.overshoot_pct - p.overshoot_pct) <= OVERSHOOT_PTS, r.method
        assert abs(m.settling_s - p.settling_s) <= SETTLING_REL * p.settling_s + SETTLING_ABS_S
        assert abs(m.steady_state_error) <= 1.0, r.method
        d = r.as_dict()
        assert {"measured_rise_s", "measured_overshoot_pct", "measured_settling_s"} <= d.keys()
        assert d["table"] == r.pid.to_table()


def test_experiments_leave_the_device_as_they_found_it(seed_device):
    ex = DeviceExperiments(seed_device, 1)
    items = (
        "operating_mode",
        "position_p_gain",
        "position_i_gain",
        "position_d_gain",
        "profile_velocity",
        "torque_enable",
    )
    before = {i: seed_device.axis(1).read(i) for i in items}
    ex.step(PID(0.5, 10.0, 0.005), 100, 0.05)
    ex.open_loop_step(50, 0.02)
    assert {i: seed_device.axis(1).read(i) for i in items} == before


def test_open_loop_step_on_the_device_is_the_models(seed_device):
    g = from_preset("seed004")
    t, y = DeviceExperiments(seed_device, 1).open_loop_step(100, 0.06)
    tm, ym = methods.ModelExperiments(g, methods.FirmwareLoop()).open_loop_step(100, 0.06)
    n = min(t.size, tm.size)
    np.testing.assert_allclose(t[:n], tm[:n])
    assert np.max(np.abs(y[:n] - ym[:n])) <= 0.01 * ym[n - 1]


def test_relay_from_the_host_identifies_the_plant_at_its_frequency(seed_device):
    """The host's relay loop has the link's delay (so its Ku, Tu are not the plant's own), but the
    ratio of the first harmonics of position and applied PWM is the plant's frequency response."""
    g = from_preset("seed004")
    r = DeviceExperiments(seed_device, 1).relay(100)
    assert 0.5e-3 <= r.loop_delay_s <= 2.5e-3
    gz = methods.sampled_plant(g, methods.FirmwareLoop())
    expected = complex(gz(np.exp(1j * r.wu * 1e-3)))
    assert abs(r.G_fourier / expected - 1) < 0.03
    ku_model, tu_model = methods.zn.ultimate_from_model(gz)
    assert r.Tu > tu_model and r.Ku < ku_model  # the delay slows and weakens the limit cycle


def test_lockstep_runs_are_deterministic():
    def once():
        with lockstep_emulator([get_drive("seed004")]) as dev:
            return DeviceExperiments(dev, 1).step(PID(0.6, 12.0, 0.0077), 200, 0.1)

    a, b = once(), once()
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.u, b.u)


def test_a_transport_that_knows_the_baud_rate_sees_the_same_bytes_at_the_same_times():
    """Given the link's rate, LockstepTransport steps over the quanta in which an answer cannot
    have arrived yet: the device is stepped differently, the host sees exactly the same."""

    def once(baudrate):
        with Board(axes=1, motor="seed004", paced_uart=True) as board:
            transport = LockstepTransport(board, baudrate=baudrate)
            dev = DynamixelDevice(DynamixelClient(transport, reply_timeout_s=0.01), ids=[1])
            r = DeviceExperiments(dev, 1).step(PID(0.6, 12.0, 0.0077), 200, 0.05)
            return r, transport.now(), board.steps

    (a, t_a, steps_a), (b, t_b, steps_b) = once(None), once(1_000_000)
    for field in ("t", "y", "u"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert t_a == t_b and steps_a == steps_b


def test_a_gain_the_table_cannot_hold_is_refused_before_anything_moves(seed_device):
    ex = DeviceExperiments(seed_device, 1)
    with pytest.raises(ValueError, match=r"POSITION_P_GAIN: gain 500 .* outside the table's 0\.\."):
        ex.step(PID(500.0), 100, 0.05)
    assert seed_device.client.read_item(1, ct.POSITION_P_GAIN) == ct.POSITION_P_GAIN.default


class _LateStartHost(DeviceExperiments):
    """A realtime host descheduled right after its first goal write: the first record misses the
    ten ticks after the write (as if the sampler slept through them), later ones are complete."""

    realtime = True
    records = 0

    def _record(self, n_ticks, on_sample=None, tick0=None, sample=None):
        rec = super()._record(n_ticks, on_sample, tick0, sample)
        self.records += 1
        if self.records > 1:
            return rec
        late = rec.tick >= rec.tick[0] + 10
        return Record(rec.tick[late], rec.u[late], rec.y[late], rec.host_period_s)


@pytest.mark.parametrize("experiment", [
    lambda ex: (lambda r: (r.t, r.y))(ex.step(PID(0.6, 12.0, 0.0077), 200, 0.1)),
    lambda ex: ex.open_loop_step(100, 0.06),
], ids=["step", "open_loop_step"])
def test_a_realtime_record_whose_start_went_unsampled_is_run_again(experiment):
    """t = 0 is the first tick that shows the input acting; a start the host did not sample could
    lie earlier, so the experiment is run again rather than compared or fitted shifted."""
    with lockstep_emulator([get_drive("seed004")]) as dev:
        t_clean, y_clean = experiment(DeviceExperiments(dev, 1))
    with lockstep_emulator([get_drive("seed004")]) as dev:
        host = _LateStartHost(dev, 1)
        t_again, y_again = experiment(host)
    assert host.records == 2
    # (the record ends n ticks after the write, so a tick more or less may follow t = 0; and the
    # second run starts where the first left the shaft: within a count of the first start)
    n = min(len(t_again), len(t_clean))
    assert abs(len(t_again) - len(t_clean)) <= 1 and n > 50
    np.testing.assert_array_equal(t_again[:n], t_clean[:n])
    assert np.max(np.abs(y_again[:n] - y_clean[:n])) <= 2


@pytest.mark.parametrize("ticks, tick_before, first, unsampled", [
    ((10, 11, 12), 10, 11, 0),   # the tick before the start was sampled
    ((10, 15, 16), 10, 15, 4),   # 11..14 unseen
    ((14, 15), 10, 14, 3),       # nothing sampled after the write until 14: 11..13 unseen
])
def test_start_unsampled_ticks(ticks, tick_before, first, unsampled):
    rec = Record(np.array(ticks), np.zeros(len(ticks)), np.zeros(len(ticks)), 1e-4)
    assert _start_unsampled_ticks(rec, tick_before, first) == unsampled
