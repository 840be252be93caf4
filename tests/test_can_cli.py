"""`hilbridge` over CAN end to end: subprocesses against `hilbridge emulate --can 0` through its
socketcand server, with the same commands and error paths as over serial; and the device API
(host.connect(..., interface="can")) through python-can's socketcand client."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import can
import pytest

import host
from host.canopen.client import ITEM_OBJECTS
from host.canopen.device import CanDevice
from tests.test_cli_e2e import ROOT, _env, fails, ok


def hbc(emu, *args, timeout=60):
    """`python -m host *args --port socketcand://...` against the CAN emulator."""
    cmd = [sys.executable, "-m", "host", *args, "--port", emu.can]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout,
                          env=_env())


def test_emulate_prints_the_can_line(can_emulator):
    assert can_emulator.can.startswith("socketcand://127.0.0.1:")
    assert can_emulator.can.endswith("/can0")


def test_ping_lists_the_nodes(can_emulator):
    data = json.loads(ok(hbc(can_emulator, "ping", "--json")))
    assert [d["id"] for d in data["devices"]] == [1, 2, 3]
    assert {d["model"] for d in data["devices"]} == {host.control_table.CT_MODEL_NUMBER}
    assert {d["mode"] for d in data["devices"]} == {"position"}


def test_options_form_equals_url_form(can_emulator):
    hostport = can_emulator.can.removeprefix("socketcand://").split("/")[0]
    h, p = hostport.split(":")
    cmd = [sys.executable, "-m", "host", "ping", "--transport", "can", "--can-interface",
           "socketcand", "--can-channel", "can0", "--can-host", h, "--can-port", p, "--id", "2"]
    out = ok(subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60,
                            env=_env()))
    assert out.splitlines()[1].split()[0] == "2"


def test_goal_wait_state_and_back(can_emulator):
    out = ok(hbc(can_emulator, "goal", "--id", "1", "--counts", "1500", "--wait", "--json"))
    data = json.loads(out)
    assert abs(data["error"]) <= 20
    state = json.loads(ok(hbc(can_emulator, "state", "--id", "1", "--json")))["axes"][0]
    assert abs(state["position"] - 1500) <= 20
    assert state["pwm"] is None  # no 402 object for it
    ok(hbc(can_emulator, "goal", "--id", "1", "--counts", "0", "--wait"))
    ok(hbc(can_emulator, "set", "--id", "1", "torque_enable", "0"))


def test_goals_by_rpdo(can_emulator):
    out = ok(hbc(can_emulator, "goals", "1=-800", "2=600", "3=1200", "--wait", "--json"))
    rows = json.loads(out)["goals"]
    assert all(abs(r["error"]) <= 20 for r in rows)
    ok(hbc(can_emulator, "goals", "1=0", "2=0", "3=0", "--wait"))
    for i in (1, 2, 3):
        ok(hbc(can_emulator, "set", "--id", str(i), "torque_enable", "0"))


def test_set_get_mapped_items(can_emulator):
    ok(hbc(can_emulator, "set", "--id", "2", "profile_velocity", "12345"))
    out = ok(hbc(can_emulator, "get", "--id", "2", "profile_velocity"))
    assert "profile_velocity = 12345" in out
    out = ok(hbc(can_emulator, "get", "--id", "3", "model_number", "--json"))
    assert json.loads(out)["value"] == host.control_table.CT_MODEL_NUMBER
    ok(hbc(can_emulator, "set", "--id", "2", "profile_velocity", "0"))


def test_item_without_object_is_one_line_error(can_emulator):
    err = fails(hbc(can_emulator, "get", "--id", "1", "return_delay_time"),
                "return_delay_time has no CANopen object")
    assert len(err.strip().splitlines()) == 1


def test_goal_outside_the_limits_is_refused(can_emulator):
    hi = json.loads(ok(hbc(can_emulator, "get", "--id", "1", "max_position_limit", "--json")))
    beyond = str(hi["value"] + 100)
    fails(hbc(can_emulator, "goal", "--id", "1", "--counts", beyond), "outside")
    # past the host's checks, the drive itself aborts the SDO download of 0x607A
    err = fails(hbc(can_emulator, "set", "--id", "1", "--no-check", "goal_position", beyond),
                "0x06090030", "max_position_limit")
    assert len(err.strip().splitlines()) == 1
    ok(hbc(can_emulator, "set", "--id", "1", "torque_enable", "0"))


def test_read_only_and_unknown(can_emulator):
    fails(hbc(can_emulator, "set", "--id", "1", "present_position", "5"), "read-only")
    fails(hbc(can_emulator, "get", "--id", "9", "present_position"), "unknown ID 9")
    fails(hbc(can_emulator, "get", "--id", "1", "no_such_item"), "unknown control-table item")
    fails(hbc(can_emulator, "set", "--id", "1", "operating_mode", "16"),
          "operating_mode 16 (pwm) has no 402 mode")


def test_nothing_listening():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cmd = [sys.executable, "-m", "host", "ping", "--port", f"socketcand://127.0.0.1:{port}/can0"]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=30, env=_env())
    fails(r, "nothing listens at socketcand://127.0.0.1:")


def test_can_options_need_can_transport():
    cmd = [sys.executable, "-m", "host", "ping", "--transport", "serial", "--can-port", "1",
           "--port", "/dev/null"]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=30, env=_env())
    fails(r, "--can-* options need --transport can")


def test_device_api_over_socketcand_and_a_second_listener(can_emulator):
    """host.connect over CAN; meanwhile a plain python-can client on the same server sees the
    goals go out (RPDO3 0x401..: controlword + target) and the positions come back (TPDO3
    0x381..: statusword + position), beside the statusword's TPDO1 (0x181..)."""
    hostport, channel = can_emulator.can.removeprefix("socketcand://").split("/")
    h, p = hostport.split(":")
    spy = can.Bus(interface="socketcand", channel=channel, host=h, port=int(p))
    try:
        with host.connect(can_emulator.can, interface="can") as dev:
            assert isinstance(dev, CanDevice) and list(dev.axes) == [1, 2, 3]
            dev.enable()
            dev.sync_goals({1: 400, 2: -400, 3: 800})
            states = dev.wait_reached(tol=20, timeout=5)
            assert all(abs(states[i].position - g) <= 20 for i, g in dev.goals.items())
            dev.sync_goals({1: 0, 2: 0, 3: 0})
            dev.wait_reached(tol=20, timeout=5)
            dev.disable()
        ids = set()
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            m = spy.recv(0.05)
            if m is not None:
                ids.add(m.arbitration_id)
        assert {0x401, 0x402, 0x403, 0x381, 0x382, 0x383, 0x181, 0x182, 0x183} <= ids
    finally:
        spy.shutdown()


def test_mapping_names_real_items():
    for name in ITEM_OBJECTS:
        assert host.client.resolve_item(name).name == name


@pytest.mark.parametrize("bad", ["99999", "x", "1.2.3.4:5"])
def test_emulate_can_bad_address(bad):
    cmd = [sys.executable, "-m", "host", "emulate", "--can", bad]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=30, env=_env())
    assert r.returncode == 2 and "--can" in r.stderr and len(r.stderr.strip().splitlines()) == 1
