"""dynamixel-sdk 3.8 (the release LeRobot and ROS 2 Humble's packages were written against), in a
venv of its own (`make sdk38-venv`; .venv holds 4.1), drives `--model xm430-w350` as it drives an
XM430: a smoke test of PING, broadcast PING, a write, a move read back with GroupSyncRead, and
REBOOT."""

from __future__ import annotations

import json
import subprocess

import pytest

from tests.conftest import ROOT, start_emulator

SDK38_PYTHON = ROOT / "build" / "sdk38-venv" / "bin" / "python"

# The client: plain SDK 3.8 calls, the results as one JSON line.
SMOKE = r"""
import json, sys, time
import dynamixel_sdk as dxl
import dynamixel_sdk.port_handler
dynamixel_sdk.port_handler.LATENCY_TIMER = 125  # a loaded CI machine (conftest.sdk_latency)
port, ph = dxl.PortHandler(sys.argv[1]), dxl.PacketHandler(2.0)
assert port.openPort() and port.setBaudRate(57600)
out = {}
out["ping"] = ph.ping(port, 1)
out["broadcast"] = sorted(ph.broadcastPing(port)[0].items())
out["torque"] = ph.write1ByteTxRx(port, 1, 64, 1)
out["goal"] = ph.write4ByteTxRx(port, 1, 116, 3072)
group = dxl.GroupSyncRead(port, ph, 132, 4)
for i in (1, 2):
    group.addParam(i)
deadline = time.monotonic() + 10
while True:
    comm = group.txRxPacket()
    present = [group.getData(i, 132, 4) for i in (1, 2)]
    if comm == dxl.COMM_SUCCESS and abs(present[0] - 3072) <= 20 or time.monotonic() > deadline:
        break
out["sync_read"] = [comm, present]
out["reboot"] = ph.reboot(port, 1)
out["torque_after_reboot"] = ph.read1ByteTxRx(port, 1, 64)
port.closePort()
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def sdk38_python():
    if not SDK38_PYTHON.exists():
        subprocess.run(["make", "-s", "sdk38-venv"], cwd=ROOT, check=True, timeout=300)
    return SDK38_PYTHON


def test_sdk38_smoke(sdk38_python):
    emu = start_emulator("--axes", "2", "--model", "xm430-w350", "--motor",
                         "maxon-re65-48v-tp050-66")
    try:
        run = subprocess.run([str(sdk38_python), "-c", SMOKE, emu.port], capture_output=True,
                             text=True, timeout=60)
    finally:
        emu.stop()
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["ping"] == [1020, 0, 0]  # model, COMM_SUCCESS, no error
    assert out["broadcast"] == [[1, [1020, 48]], [2, [1020, 48]]]
    assert out["torque"] == [0, 0] and out["goal"] == [0, 0]
    comm, present = out["sync_read"]
    assert comm == 0 and abs(present[0] - 3072) <= 20 and abs(present[1]) <= 20
    assert out["reboot"] == [0, 0] and out["torque_after_reboot"] == [0, 0, 0]
