"""`hilbridge tune --loop current`: the current loop's PI from R and L, mode 5's cascade on the
closed current loop, verified on the lockstep emulator (host.tuning.current, current_session)."""

import contextlib
import json
import math

import pytest
from test_tune_cli import tune

from host.cli import main
from host.cli.emulators import lockstep_emulator
from host.tuning import current as cur
from host.tuning.current_session import tune_current
from host.tuning.experiments import ExperimentError
from host.tuning.session import PlantSource, plant_source
from motor_models.presets import get_drive

SEED = get_drive("seed004")
RE65 = get_drive("maxon-re65-48v-tp050-220")


def test_the_rule_gives_the_factory_current_gains_and_cancels_the_re65s_pole():
    """Current I/P Gain and Back-EMF Gain as the firmware's factory values hold them for the seed
    motor (L/R = 37 us: I alone), and a P term for the RE 65 (L/R = 0.44 ms)."""
    assert cur.design_current(SEED).items() == {
        "CURRENT_I_GAIN": 1047, "CURRENT_P_GAIN": 0, "BACK_EMF_GAIN": 3093}
    re65 = cur.design_current(RE65)
    a = math.exp(-cur.TICK_S * RE65.motor.R_ohm / RE65.motor.L_H)
    # the PI's zero, Kip / (Kip + Kii T), on the electrical pole (within the items' rounding)
    zero = re65.kip / (re65.kip + re65.kii * cur.TICK_S)
    assert zero == pytest.approx(a, abs=0.03)


@pytest.mark.parametrize("drive", [SEED, RE65], ids=["seed004", "re65"])
def test_every_loop_of_the_cascade_keeps_its_margins(drive):
    gains = cur.design_current(drive)
    cascade = cur.design_cascade(drive, gains)
    m = cur.Loops(cur.SampledMotor(drive), gains, cascade).margins()
    assert m["current"].pm_deg > 60 and m["current"].gm > 2
    assert m["velocity"].pm_deg >= cur.DEFAULT_VELOCITY_PM_DEG - 1 and m["velocity"].gm > 2
    assert m["position"].pm_deg > 60 and m["position"].gm > 2
    # each outer loop crosses over below the loop inside it
    assert m["position"].wc_rad_s < m["velocity"].wc_rad_s < m["current"].wc_rad_s
    assert m["velocity"].wc_rad_s < cur.OBSERVER_W_RAD_S / 2
    assert cascade.dead_band_counts() < 5


def test_a_faster_current_loop_is_refused_past_deadbeat():
    with pytest.raises(ValueError, match="1047"):
        cur.pole_of_crossover(2000.0)
    assert cur.pole_of_crossover(cur.crossover_of_pole(0.3)) == pytest.approx(0.3)


def test_on_the_emulator_the_current_step_is_the_predicted_and_mode_5_reaches_its_goal():
    out = tune_current(plant_source(motor="seed004"), emulator=lockstep_emulator)
    assert out.ok, out.failures
    i, x = out.current_step, out.cascade_step
    assert i.measured is not None and x.measured is not None
    assert abs(i.measured.y[-1] - 300) < 10  # mA, where the step ends
    assert i.mismatch_pct() < 2.0
    assert abs(x.measured.y[-1] - 200) <= out.reach_tol_counts
    assert x.metrics(x.measured).overshoot_pct < 10


def test_a_design_for_the_wrong_motor_shows_on_the_emulator():
    """The seed motor's design, verified on a 1331 T 012 (2x R, 3.5x L/R): the measured current
    step is not the predicted one, and the session says so."""
    wrong = get_drive("faulhaber-1331t012sr")
    src = PlantSource(None, "seed004 on a 1331 T 012", [wrong], 1, SEED)
    out = tune_current(src, emulator=lockstep_emulator)
    assert not out.ok
    assert out.failures[0].startswith("current step:")


def test_an_axis_that_goes_to_its_safe_state_fails_the_session_naming_its_error():
    """A board whose H-bridge reports a fault (EN/DIAG low: Hardware Error 0x10, torque off)
    records the safe state, not the loop: the session stops with the bits named, rather than
    comparing that record with the prediction."""

    @contextlib.contextmanager
    def bridge_fault(drives):
        from host.dynamixel.client import DynamixelClient
        from host.dynamixel.device import DynamixelDevice
        from host.tuning.lockstep import LockstepTransport
        from sim_device.board import Board

        with Board(axes=len(drives), motor=drives, paced_uart=True,
                   faults=["bridge:1"]) as board:
            transport = LockstepTransport(board, baudrate=1_000_000)
            yield DynamixelDevice(DynamixelClient(transport, reply_timeout_s=0.01), ids=[1])

    with pytest.raises(ExperimentError, match=r"ID 1 stopped with Hardware Error 0x10 "
                                              r"\(electrical_shock\)"):
        tune_current(plant_source(motor="seed004"), emulator=bridge_fault)


def test_cli_model_only_json():
    proc = tune("--motor", "seed004", "--loop", "current", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["loop"] == "current" and out["device"] == "model only"
    assert out["current"]["CURRENT_I_GAIN"] == 1047
    assert out["margins"]["velocity"]["pm_deg"] > 40
    assert "measured" not in out["current_step"]


def test_cli_on_a_realtime_port_verifies_like_the_lockstep_emulator(emulator_factory, capsys):
    """`--port` on `hilbridge emulate` (a pty, the wall clock): each sample carries the device's
    tick (Realtime Tick), so the samples are placed by the board, and the current step and mode
    5 step match their predictions as in lockstep (measured: 0.00 % and 0.44 %). On a loaded
    machine the host's polls miss ticks, and the rise read off the sparser record is known only
    to the ticks missed (12-14 ms for 10 at load 5): the session's tolerance counts them."""
    emu = emulator_factory("--axes", "1", "--motor", "seed004")
    rc = main(["tune", "--motor", "seed004", "--loop", "current", "--port", emu.port, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["ok"], out["failures"]
    assert out["device"].endswith("(realtime)")
    assert out["current_step"]["mismatch_pct"] < 2.0
    assert abs(out["cascade_step"]["final"] - 200) <= out["cascade_step"]["reach_tol_counts"]


@pytest.mark.parametrize("argv, fragment", [
    (["--tf", "1", "1 1 0"], "R and L"),
    (["--motor", "seed004", "--wc", "5000"], "deadbeat"),
    (["--motor", "seed004", "--current-step", "4000"], "Current Limit"),
])
def test_cli_refusals_are_one_line(capsys, monkeypatch, argv, fragment):
    """In process (the subprocess path is the test above): exit 2, one line naming the limit."""
    monkeypatch.delenv("HILBRIDGE_PORT", raising=False)
    assert main(["tune", "--loop", "current", *argv]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hilbridge tune: error: "), lines
    assert fragment in lines[0]
