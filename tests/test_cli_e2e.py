"""`hilbridge` end to end: subprocesses against the running emulator over its pty."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import host
from host.cli import main
from host.control_table import ITEMS

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ("ping", "state", "goal", "goals", "set", "get", "demo")


def _cmd(args, port):
    return [sys.executable, "-m", "host", *args, *(["--port", port] if port else [])]


# A loaded 2-core CI machine can deschedule the emulator for longer than the 0.1 s default, as a
# slow USB adapter would; the commands' tests wait as such a user would tell them to.
REPLY_TIMEOUT_S = "0.5"


def _env(extra=None):
    return ({k: v for k, v in os.environ.items() if k != "HILBRIDGE_PORT"}
            | {"HILBRIDGE_REPLY_TIMEOUT": REPLY_TIMEOUT_S} | (extra or {}))


def hb(*args, port=None, env=None, timeout=60):
    """Run `python -m host *args` (with --port when given); returns the CompletedProcess."""
    return subprocess.run(
        _cmd(args, port), cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=_env(env)
    )


def hb_parallel(argvs, timeout=120):
    """Several commands at once -- only ones that do not talk to the shared emulator (one bus,
    one master at a time). CompletedProcess objects, in order."""
    procs = [
        subprocess.Popen(
            _cmd(a, None),
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(),
        )
        for a in argvs
    ]
    results = []
    for argv, proc in zip(argvs, procs, strict=True):
        out, err = proc.communicate(timeout=timeout)
        results.append(subprocess.CompletedProcess(_cmd(argv, None), proc.returncode, out, err))
    return results


def ok(result) -> str:
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    return result.stdout


def fails(result, *needles) -> str:
    """A refused command: non-zero exit, no traceback, and the error as one line on stderr (the
    last; notes such as "torque enabled on ID 1" may precede it)."""
    assert result.returncode != 0, result.stdout
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    errors = [line for line in lines if "error:" in line]
    assert errors == lines[-1:], result.stderr
    assert lines[-1].startswith(f"hilbridge {result.args[3]}: error: "), lines[-1]
    for needle in needles:
        assert needle in lines[-1], lines[-1]
    return lines[-1]


@pytest.fixture
def home(emulator):
    """After the test (through the API: quicker than more subprocesses): no profile limit, all
    axes back at 0, torque off."""
    yield emulator.port
    with host.connect(emulator.port) as dev:
        for i in dev.axes:
            dev.client.write_item(i, "profile_velocity", 0)
        dev.enable()
        dev.sync_goals(dict.fromkeys(dev.axes, 0))
        dev.wait_reached(tol=40, timeout=10)
        dev.disable()


# -- commands that need no device: run together ---------------------------------------------------

OFFLINE = {
    "help": ("--help",),
    "list": ("get", "--list"),
    "no port": ("ping",),
    "bad pair": ("goals", "1:5", "--port", "loop://"),
    "item range": ("set", "--id", "1", "torque_enable", "2", "--port", "loop://"),
    "read-only": ("set", "--id", "1", "present_position", "2", "--port", "loop://"),
    "unknown item get": ("get", "--id", "1", "goal_postion", "--port", "loop://"),
    "unknown item set": ("set", "--id", "1", "speed", "3", "--port", "loop://"),
}


@pytest.fixture(scope="module")
def offline(tmp_path_factory):
    missing = str(tmp_path_factory.mktemp("ports") / "ttyNOPE")
    master, slave = os.openpty()  # a pty with nothing behind it
    cases = dict(OFFLINE)
    cases["missing port"] = ("state", "--port", missing)
    cases["no answer"] = ("ping", "--port", os.ttyname(slave))
    try:
        results = hb_parallel(list(cases.values()))
    finally:
        os.close(master)
        os.close(slave)
    return dict(zip(cases, results, strict=True))


def test_help_lists_the_commands(offline):
    out = ok(offline["help"])
    for command in ("emulate", *COMMANDS):
        assert command in out


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_explains_itself(command, capsys):
    # in-process: the same parser, without one more 1.5 s interpreter start per command
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: hilbridge " + command)
    assert "--port" in out


OFFLINE_COMMANDS = ("fk", "ik")  # no --port option
# Values refused before any port is opened, in-process: argparse's naming the option and what it
# must be, and the commands' own checks of their arguments (both exit 2: the command line).
REFUSED = [
    (("goal", "--id", "1", "--counts", "nan"), 2, ("argument --counts", "finite number, not nan")),
    (("goal", "--id", "1", "--deg", "inf"), 2, ("argument --deg", "a finite number, not inf")),
    (("goal", "--id", "1", "--counts", "5", "--wait", "--tol", "-5"), 2,
     ("argument --tol", "zero or more, not -5")),
    (("goals", "1=5", "--wait", "--timeout", "0"), 2, ("argument --timeout", "positive, not 0")),
    (("goals", "1=nan"), 2, ("the goal of ID 1 must be a finite number",)),
    (("goals", "1=5", "2=0", "1=6"), 2, ("ID 1 is given twice", "'1=6'")),
    (("state", "--watch", "0"), 2, ("argument --watch", "in [0.001, 1000], not 0")),
    (("state", "--watch", "1e-300"), 2, ("argument --watch", "in [0.001, 1000]")),
    (("state", "--watch", "10", "--count", "0"), 2, ("argument --count", "positive, not 0")),
    (("ping", "--reply-timeout", "nan"), 2, ("argument --reply-timeout", "in (0, 60], not nan")),
    (("ping", "--reply-timeout", "1e300"), 2, ("argument --reply-timeout", "in (0, 60]")),
    (("ping", "--baud", "fast"), 2, ("argument --baud", "an integer, not 'fast'")),
    (("ping", "--baud", "1e6"), 2, ("argument --baud", "an integer, not '1e6'")),
    (("ping",), 2, ("$HILBRIDGE_REPLY_TIMEOUT must be in (0, 60], not -1",)),  # (set below)
    (("set", "--id", "1", "profile_velocity", "inf", "--si"), 2, ("'inf' is not a number",)),
    (("move", "--rate", "1e-300", "0.1", "0", "0.1"), 2, ("argument --rate", "in [0.1, 1000]")),
    (("move", "--duration", "1e300", "0.1", "0", "0.1"), 2, ("argument --duration", "(0, 3600]")),
    (("move", "--tol", "-1", "0.1", "0", "0.1"), 2, ("argument --tol", "zero or more")),
    (("move", "--baud", "-9600", "0.1", "0", "0.1"), 2, ("argument --baud", "positive")),
    (("tune", "--motor", "seed004", "--reply-timeout", "0"), 2, ("argument --reply-timeout",)),
    (("move", "nan", "0", "0.1"), 2, ("argument X", "finite number, not nan")),
    (("ik", "--robot", "seed3dof", "0.5", "inf", "0.5"), 2, ("argument Y", "finite number")),
    (("fk", "--robot", "seed3dof", "0", "nan", "0"), 2, ("argument Q", "finite number")),
    (("fk", "--robot", "seed3dof", "0", "0"), 2, ("seed3dof has 3 joints; got 2 angle(s)",)),
]


@pytest.mark.parametrize("argv, code, needles", REFUSED, ids=[" ".join(a) for a, _, _ in REFUSED])
def test_bad_values_are_refused_in_one_line_naming_the_option(argv, code, needles, capsys,
                                                              monkeypatch):
    monkeypatch.setenv("HILBRIDGE_REPLY_TIMEOUT", "-1" if argv == ("ping",) else REPLY_TIMEOUT_S)
    try:
        status = main([*argv, *(() if argv[0] in OFFLINE_COMMANDS else ("--port", "loop://"))])
    except SystemExit as exit_:
        status = exit_.code
    assert status == code
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "\n".join(err)
    assert err[-1].startswith(f"hilbridge {argv[0]}: error: "), err
    for needle in needles:
        assert needle in err[-1], err[-1]


def test_a_bad_reply_timeout_variable_is_named_and_only_where_a_port_is_opened(capsys,
                                                                               monkeypatch):
    monkeypatch.setenv("HILBRIDGE_REPLY_TIMEOUT", "soon")
    assert main(["get", "--list"]) == 0
    assert main(["ping", "--port", "loop://"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["hilbridge ping: error: $HILBRIDGE_REPLY_TIMEOUT must be a number, not 'soon'"]


def test_get_list_needs_no_port(offline):
    out = ok(offline["list"])
    assert "goal_position @116 [4 B RAM RW]" in out
    assert "current_i_gain @92 [2 B RAM RW]" in out
    assert len(out.splitlines()) == len(ITEMS)  # one line an item


def test_error_no_port_given(offline):
    fails(offline["no port"], "no port", "HILBRIDGE_PORT")


def test_error_port_does_not_exist(offline):
    fails(offline["missing port"], "does not exist")


def test_error_no_answer(offline):
    fails(offline["no answer"], "no device answered")


def test_error_unknown_item(offline):
    fails(offline["unknown item get"], "unknown control-table item", "goal_postion")
    fails(offline["unknown item set"], "unknown control-table item", "speed")


def test_error_value_outside_item_range_names_it(offline):
    fails(offline["item range"], "torque_enable", "[0, 1]")
    fails(offline["read-only"], "present_position is read-only")


def test_error_bad_goal_syntax(offline):
    fails(offline["bad pair"], "expected ID=VALUE")


# -- against the emulator (one command at a time: one bus, one master) ---------------------------


def test_ping_lists_ids_model_firmware_mode(emulator):
    out = ok(hb("ping", port=emulator.port))
    assert out.splitlines()[1].split() == ["1", "18498", "1", "position"]
    data = json.loads(ok(hb("ping", "--json", env={"HILBRIDGE_PORT": emulator.port})))
    assert data == {
        "devices": [{"id": i, "model": 18498, "firmware": 1, "mode": "position"} for i in (1, 2, 3)]
    }


def test_state_json_shape(emulator):
    data = json.loads(ok(hb("state", "--json", port=emulator.port)))
    assert [a["id"] for a in data["axes"]] == [1, 2, 3]
    for a in data["axes"]:
        assert set(a) == {
            "id",
            "position",
            "velocity",
            "pwm",
            "hardware_error",
            "position_rad",
            "velocity_rad_s",
        }
        assert isinstance(a["position"], int) and a["hardware_error"] == 0


def test_state_watch_refreshes(emulator):
    out = ok(
        hb("state", "--id", "3", "--watch", "20", "--count", "3", "--json", port=emulator.port)
    )
    samples = [json.loads(line) for line in out.splitlines()]
    assert len(samples) == 3
    assert all([a["id"] for a in s["axes"]] == [3] for s in samples)
    assert samples[0]["t"] < samples[1]["t"] < samples[2]["t"]
    assert samples[2]["t"] - samples[0]["t"] == pytest.approx(0.1, abs=0.08)


def test_goal_in_degrees_waits_and_reports(home):
    data = json.loads(
        ok(hb("goal", "--id", "1", "--deg", "20", "--wait", "--tol", "0.05", "--json", port=home))
    )
    counts_per_deg = 2048 * 66 / 360
    assert data["goal"] == round(20 * counts_per_deg)
    assert abs(data["error"]) <= 0.05 * counts_per_deg
    assert data["position"] - data["goal"] == data["error"]
    with host.connect(home) as dev:
        assert dev.axis(1).state().position_rad == pytest.approx(0.349066, abs=2e-3)


def test_goals_sync_write_and_wait_with_progress(home):
    with host.connect(home) as dev:
        dev.client.write_item(3, "profile_velocity", 20_000)  # counts/s: ~1 s for 0.9 rad
    result = hb("goals", "1=0.1", "2=-0.1", "3=0.9", "--unit", "rad", "--wait", "--json", port=home)
    data = json.loads(ok(result))
    assert [g["id"] for g in data["goals"]] == [1, 2, 3]
    for g in data["goals"]:
        assert abs(g["error"]) <= 20  # the default tolerance, in counts
    assert "waiting for goal" in result.stderr


def test_goal_in_counts_text_output(home):
    out = ok(hb("goal", "--id", "2", "--counts", "3000", port=home))
    assert out.strip() == "ID 2: goal 3000 counts (0.1395 rad)"


def test_set_and_get_by_name(emulator):
    ok(hb("set", "--id", "1", "bus_watchdog", "0.1", "--si", port=emulator.port))
    try:
        out = ok(hb("get", "--id", "1", "bus-watchdog", port=emulator.port))
        assert out.strip() == "ID 1: bus_watchdog = 5 20ms (0.1 s)"
        data = json.loads(ok(hb("get", "--id", "1", "Bus Watchdog", "--json", port=emulator.port)))
        assert data == {"id": 1, "item": "bus_watchdog", "value": 5, "si": 0.1, "si_unit": "s"}
    finally:
        with host.connect(emulator.port) as dev:
            dev.set_watchdog(0)


def test_error_unknown_id(emulator):
    fails(hb("state", "--id", "9", port=emulator.port), "unknown ID 9", "1, 2, 3")
    fails(hb("goals", "1=0", "9=1", port=emulator.port), "unknown ID 9")


def test_error_value_outside_joint_limit_names_it(emulator):
    fails(
        hb("goal", "--id", "2", "--rad", "2", port=emulator.port),
        "joint shoulder (ID 2)",
        "[-1.5708, 1.5708] rad",
    )


def test_error_device_refusal_names_the_device_limit(emulator):
    line = fails(
        hb("set", "--id", "1", "goal_position", "2000000", "--no-check", port=emulator.port),
        "data limit error",
    )
    assert "max_position_limit 1048575" in line
    fails(
        hb("set", "--id", "1", "torque_enable", "9", "--no-check", port=emulator.port),
        "data range error",
        "[0, 1]",
    )


def test_error_wait_timeout(home):
    with host.connect(home) as dev:
        dev.client.write_item(1, "profile_velocity", 1000)
    fails(
        hb("goal", "--id", "1", "--counts", "20000", "--wait", "--timeout", "0.3", port=home),
        "not reached within 0.3 s",
    )


def test_json_output_is_strict_json_with_null_for_what_is_not_finite():
    """--json feeds other programs: NaN/Infinity (Python's default) is refused by strict JSON
    readers (JavaScript's JSON.parse, jq, Go); a rise time a step never reached is null."""
    from host.cli.command import json_text

    text = json_text({"rise_s": float("nan"), "gm_db": float("inf"), "kp": np.float64(0.5),
                      "rows": [np.int64(3), -float("inf")]})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}")) == {
        "rise_s": None, "gm_db": None, "kp": 0.5, "rows": [3, None]}
