"""The pytest plugin as users load it: the example project (examples/user-project) run through
pytester, on the emulator and on a "real board" (--hilbridge-port), failures that show the wire,
and what the plugin refuses or skips, with the reason."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from host.testing.emulator import EmulatorConfig, NotSupported, emulate_options

pytest_plugins = ["pytester"]

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "user-project"


@pytest.fixture
def project(pytester, monkeypatch):
    """A pytester directory holding a copy of the example project, no board in the environment."""
    monkeypatch.delenv("HILBRIDGE_PORT", raising=False)
    shutil.copytree(EXAMPLE, pytester.path, dirs_exist_ok=True)
    return pytester


def test_the_example_project_passes_as_users_run_it(project):
    # a fresh interpreter: pytest finds the plugin through its pytest11 entry point
    result = project.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=5)


def test_with_a_port_given_the_emulator_tests_run_on_it_and_lockstep_ones_skip(
        project, emulator_factory):
    board = emulator_factory("--axes", "3")  # stands in for a real board on a serial port
    # PORT joined by "=": pytest takes a separate value that exists as a path for a rootdir
    result = project.runpytest(f"--hilbridge-port={board.port}", "-rs")
    result.assert_outcomes(passed=2, skipped=3)
    result.stdout.fnmatch_lines(["SKIPPED *hilbridge_board is the lockstep emulator, and "
                                 "--hilbridge-port runs on a real board*"])


FAILING = '''
import host
import pytest
from host.errors import DataRangeError
from host.testing import assert_all_answered, assert_device_error, assert_reached
from tests_support import packet

def test_goal_not_reached_in_time(hilbridge_emulator):
    with host.connect(hilbridge_emulator.port) as dev:
        dev.enable([1])
        dev.sync_goals({1: 3000})
        assert_reached(dev, {1: 3000}, tol=0, within_s=0.05)

@pytest.mark.hilbridge(axes=1)
def test_board_goal_not_reached(hilbridge_board):
    dev = hilbridge_board.device()
    dev.enable()
    dev.sync_goals({1: 4000})
    assert_reached(hilbridge_board, tol=0, within_s=0.01)

@pytest.mark.hilbridge(axes=1)
def test_the_device_accepts(hilbridge_board):
    with assert_device_error(DataRangeError):
        hilbridge_board.device().axis(1).goal_position(100)

@pytest.mark.hilbridge(axes=1)
def test_stray_bytes_and_an_absent_id(hilbridge_board):
    hilbridge_board.write(b"\\x00\\x13")
    hilbridge_board.write(packet(7, 0x01))  # PING an ID nobody has
    hilbridge_board.step(0.01)
    hilbridge_board.read()
    assert_all_answered()

@pytest.mark.hilbridge(axes=1)
def test_a_plain_assert(hilbridge_board):
    hilbridge_board.device().axis(1).read("present_position")
    assert hilbridge_board.time_s > 1
'''


def test_failures_show_the_last_packets_decoded(pytester, monkeypatch):
    monkeypatch.delenv("HILBRIDGE_PORT", raising=False)
    shutil.copy(Path(__file__).parent / "dxl_wire.py", pytester.path / "tests_support.py")
    pytester.makepyfile(test_failing=FAILING)
    result = pytester.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(failed=5)
    result.stdout.fnmatch_lines([
        "*goal not reached within 0.05 s: ID 1 is * counts from 3000 (tolerance 0)",
        "*last 12 of * packets on the emulator at /dev/pts/*",
        "*rx  STATUS ID 1 ok moving=1 * present_position=*",
    ], consecutive=False)
    out = result.stdout.str()
    assert "goal not reached within 0.01 s of board time: ID 1 is at" in out
    assert "tx  SYNC_WRITE broadcast ID 1: goal_position=4000" in out
    assert "expected a data range error status, but the device accepted the request" in out
    assert "bytes that are no packet:" in out and "[00 13]" in out
    assert "no answer from ID 7 to:" in out and "tx  PING ID 7" in out
    # a plain assert: the report's own section shows the board's wire
    result.stdout.fnmatch_lines(["*hilbridge wire: the lockstep board*",
                                 "*tx  READ ID 1 present_position",
                                 "*rx  STATUS ID 1 ok present_position=0*"])


REFUSED = '''
import pytest

@pytest.mark.hilbridge(model="XM430-W350")
def test_model(hilbridge_emulator):
    pass

@pytest.mark.hilbridge(colour="red")
def test_unknown_key(hilbridge_board):
    pass

@pytest.mark.hilbridge(tier="avr")
def test_avr(hilbridge_board):
    pass

@pytest.mark.hilbridge(robot="no-such-robot")
def test_unknown_robot(hilbridge_board):
    pass
'''


def test_what_cannot_be_emulated_fails_or_skips_with_the_reason(pytester, monkeypatch):
    import sim_device.avr

    monkeypatch.delenv("HILBRIDGE_PORT", raising=False)
    monkeypatch.setattr(sim_device.avr, "unavailable_reason", lambda: "no simavr on this host")
    pytester.makepyfile(test_refused=REFUSED)
    # where the emulator has --model, model= is passed on (tested below), not refused
    has_model = "--model" in emulate_options()
    result = pytester.runpytest("-p", "no:cacheprovider", "-rs",
                                *(["-k", "not test_model"] if has_model else []))
    result.assert_outcomes(errors=2 if has_model else 3, skipped=1)
    out = result.stdout.str()
    assert has_model or ("model= (X-series compatibility profiles) is not supported by this "
                         "hilbridge: `hilbridge emulate` has no --model option") in out
    assert "@pytest.mark.hilbridge: unknown key(s) colour (known: axes, robot" in out
    assert "tier='avr': no simavr on this host" in out
    assert "no robot 'no-such-robot': not a file, nor a built-in" in out


def test_faults_skip_on_a_real_board_and_a_missing_one_fails(pytester, monkeypatch, tmp_path):
    monkeypatch.delenv("HILBRIDGE_PORT", raising=False)
    pytester.makepyfile(test_hw='''
import pytest

@pytest.mark.hilbridge(faults=["encoder:1"])
def test_fault(hilbridge_emulator):
    pass

def test_plain(hilbridge_emulator):
    pass
''')
    missing = tmp_path / "ttyUSB9"
    result = pytester.runpytest("-p", "no:cacheprovider", "-rs", f"--hilbridge-port={missing}")
    result.assert_outcomes(skipped=1, errors=1)
    out = result.stdout.str()
    assert "faults= needs the emulator: --hilbridge-port runs on a real board" in out
    assert f"--hilbridge-port {missing}: port {missing} does not exist" in out


def test_model_and_faults_pass_through_where_the_emulator_has_them():
    cfg = EmulatorConfig(axes=2, model="XM430-W350", faults=("encoder:1", "overload:2"))
    assert cfg.emulate_args(frozenset({"--model", "--fault"})) == [
        "--axes", "2", "--model", "XM430-W350", "--fault", "encoder:1", "--fault", "overload:2"]
    with pytest.raises(NotSupported, match=r"faults= \(fault injection\) is not supported"):
        cfg.emulate_args(frozenset({"--model"}))


def test_the_marker_overrides_the_options():
    options = EmulatorConfig.from_mapping({"axes": 2, "motor": "seed004", "tier": "native"},
                                          "--hilbridge-* options")
    marker = EmulatorConfig.from_mapping({"robot": "seed3dof"}, "@pytest.mark.hilbridge")
    merged = options.merged(marker, {"robot"})
    assert (merged.robot, merged.axes, merged.motor) == ("seed3dof", None, None)
    assert merged.emulate_args(frozenset()) == ["--robot", "seed3dof"]
    with pytest.raises(ValueError, match="tier must be one of native, avr"):
        EmulatorConfig.from_mapping({"tier": "fpga"}, "@pytest.mark.hilbridge")
